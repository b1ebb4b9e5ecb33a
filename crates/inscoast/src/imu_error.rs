//! The IMU error model: turns a perfect sample into the one the INS sees.
//!
//! Per axis, gyros and accelerometers alike: s̃ = (I + S + M) s + b_c + b_t + b_gm + b_rrw + n,
//! with S the scale-factor diagonal, M the off-diagonal misalignment, b_c the deterministic
//! bias, b_t the random turn-on bias, b_gm the first-order Gauss–Markov bias, b_rrw the
//! random-walk bias and n the white sampling noise. Random constants are drawn when the run
//! starts; processes advance once per sample, using their value at the sample's start.

use crate::config::{ModelConfig, SensorNoise};
use crate::mechanization::ImuSample;
use crate::rng::Streams;
use crate::source::Source;
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// Error state of one sensor triad.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TriadErrors {
    /// Deterministic + turn-on bias.
    pub constant: Vector3<f64>,
    /// Scale factor and misalignment, I + S + M − I.
    pub matrix: Matrix3<f64>,
    pub has_matrix: bool,
    pub gauss_markov: Vector3<f64>,
    pub random_walk: Vector3<f64>,
}

/// Which stream each part of a triad draws from.
struct TriadSources {
    gm: Source,
    white: Source,
    constant: Source,
    turn_on: Source,
    scale: Source,
    misalign: Source,
    rrw: Source,
}

const GYRO: TriadSources = TriadSources {
    gm: Source::GyroGaussMarkov,
    white: Source::GyroWhite,
    constant: Source::GyroConstBias,
    turn_on: Source::GyroTurnOn,
    scale: Source::GyroScaleFactor,
    misalign: Source::GyroMisalignment,
    rrw: Source::GyroRateRandomWalk,
};

const ACCEL: TriadSources = TriadSources {
    gm: Source::AccelGaussMarkov,
    white: Source::AccelWhite,
    constant: Source::AccelConstBias,
    turn_on: Source::AccelTurnOn,
    scale: Source::AccelScaleFactor,
    misalign: Source::AccelMisalignment,
    rrw: Source::AccelRateRandomWalk,
};

/// Which processes of a triad are active (decided once per run, not per sample).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
struct Active {
    gm: bool,
    white: bool,
    rrw: bool,
    /// Any constant error (bias, scale factor, misalignment, steady-state GM start).
    constant: bool,
}

impl TriadErrors {
    fn new(cfg: &ModelConfig, n: &SensorNoise, s: &TriadSources, streams: &mut Streams) -> Self {
        let mut constant = Vector3::zeros();
        if cfg.active(s.constant) {
            constant += n.const_bias;
        }
        if cfg.active(s.turn_on) {
            constant += n.turn_on_sigma * streams.normal3(s.turn_on);
        }
        let mut matrix = Matrix3::zeros();
        if cfg.active(s.scale) {
            matrix += Matrix3::from_diagonal(&(n.scale_sigma * streams.normal3(s.scale)));
        }
        if cfg.active(s.misalign) {
            for (i, j) in [(0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1)] {
                matrix[(i, j)] += n.misalign_sigma * streams.normal(s.misalign);
            }
        }
        let gauss_markov = if cfg.active(s.gm) && cfg.gm_start_steady {
            n.gm_steady_sigma * streams.normal3(s.gm)
        } else {
            Vector3::zeros()
        };
        Self {
            constant,
            has_matrix: matrix != Matrix3::zeros(),
            matrix,
            gauss_markov,
            random_walk: Vector3::zeros(),
        }
    }

    /// The corrupted value of `truth` for this sample; then advances the processes.
    #[inline]
    fn corrupt(
        &mut self,
        truth: &Vector3<f64>,
        n: &SensorNoise,
        s: &TriadSources,
        a: Active,
        streams: &mut Streams,
    ) -> Vector3<f64> {
        if !(a.gm || a.white || a.rrw || a.constant) {
            // Nothing random and no constant error: the perfect sample passes unchanged.
            return *truth;
        }
        let mut out = truth + self.constant + self.gauss_markov + self.random_walk;
        if self.has_matrix {
            out += self.matrix * truth;
        }
        if a.white {
            out += n.white_sigma_per_sample * streams.normal3(s.white);
        }
        if a.gm {
            self.gauss_markov =
                n.gm_phi * self.gauss_markov + n.gm_step_sigma * streams.normal3(s.gm);
        }
        if a.rrw {
            self.random_walk += n.rrw_step_sigma * streams.normal3(s.rrw);
        }
        out
    }
}

/// The error state of the whole IMU for one run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ImuErrors {
    pub gyro: TriadErrors,
    pub accel: TriadErrors,
    gyro_active: Active,
    accel_active: Active,
}

impl ImuErrors {
    /// Draws the run's random constants (turn-on bias, scale factor, misalignment and, if
    /// asked, the Gauss–Markov start values).
    pub fn new(cfg: &ModelConfig, streams: &mut Streams) -> Self {
        let gyro = TriadErrors::new(cfg, &cfg.gyro, &GYRO, streams);
        let accel = TriadErrors::new(cfg, &cfg.accel, &ACCEL, streams);
        let active = |s: &TriadSources, e: &TriadErrors| Active {
            gm: cfg.active(s.gm),
            white: cfg.active(s.white),
            rrw: cfg.active(s.rrw),
            constant: e.has_matrix
                || e.constant != Vector3::zeros()
                || e.gauss_markov != Vector3::zeros(),
        };
        Self {
            gyro_active: active(&GYRO, &gyro),
            accel_active: active(&ACCEL, &accel),
            gyro,
            accel,
        }
    }

    /// The sample the INS sees for the perfect sample `truth`.
    #[inline]
    pub fn corrupt(
        &mut self,
        truth: &ImuSample,
        cfg: &ModelConfig,
        streams: &mut Streams,
    ) -> ImuSample {
        ImuSample {
            w_ib_b_rps: self.gyro.corrupt(
                &truth.w_ib_b_rps,
                &cfg.gyro,
                &GYRO,
                self.gyro_active,
                streams,
            ),
            f_b_mps2: self.accel.corrupt(
                &truth.f_b_mps2,
                &cfg.accel,
                &ACCEL,
                self.accel_active,
                streams,
            ),
        }
    }
}
