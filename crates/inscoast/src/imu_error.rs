//! The IMU error model: turns a perfect sample into the one the INS sees.
//!
//! Per axis, gyros and accelerometers alike: s̃ = (I + S + M) s + b_c + b_t + b_gm + b_rrw + n,
//! with S the scale-factor diagonal, M the off-diagonal misalignment, b_c the deterministic
//! bias, b_t the random turn-on bias, b_gm the first-order Gauss–Markov bias, b_rrw the
//! random-walk bias and n the white sampling noise. Random constants are drawn when the run
//! starts; processes advance once per sample, using their value at the sample's start.

use crate::config::{ModelConfig, SensorNoise};
use crate::earth::LaneF64;
use crate::mechanization::ImuSample;
use crate::rng::{LaneStreams, Normals3, Streams};
use crate::simd::{LaneCount, Lanes, SupportedLanes};
use crate::source::Source;
use nalgebra::{Matrix3, SimdValue, Vector3};
use serde::{Deserialize, Serialize};

/// Error state of one sensor triad.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TriadErrors {
    /// Deterministic + turn-on bias.
    pub constant: Vector3<f64>,
    /// Scale factor and misalignment, I + S + M − I.
    pub matrix: Matrix3<f64>,
    /// Whether `matrix` is non-zero, so that the common case skips the 3×3 product.
    pub has_matrix: bool,
    /// First-order Gauss–Markov bias, in the triad's unit (rad/s gyro, m/s² accel).
    pub gauss_markov: Vector3<f64>,
    /// Random-walk bias (rate or acceleration random walk integrated), in the triad's unit.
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

    /// A view of the triad for the per-sample code.
    #[inline(always)]
    fn view(&mut self) -> TriadView<'_, f64> {
        TriadView {
            constant: &self.constant,
            matrix: &self.matrix,
            has_matrix: self.has_matrix,
            any_matrix: self.has_matrix,
            gauss_markov: &mut self.gauss_markov,
            random_walk: &mut self.random_walk,
        }
    }
}

/// The per-sample state of a triad in the lanes of `T` (`f64`: one run). `has_matrix` is
/// per lane; `any_matrix` is whether any lane has one.
struct TriadView<'a, T: LaneF64> {
    constant: &'a Vector3<T>,
    matrix: &'a Matrix3<T>,
    has_matrix: T::SimdBool,
    any_matrix: bool,
    gauss_markov: &'a mut Vector3<T>,
    random_walk: &'a mut Vector3<T>,
}

/// The corrupted value of `truth` for this sample, lane by lane; then advances the
/// processes. `constant` is per lane (whether the lane has any constant error); `streams`
/// gives three standard normals per lane from a source's streams. One function for one run
/// and for N lanes, so that a lane computes exactly what a lone run does.
#[inline(always)]
fn corrupt_triad<T: LaneF64>(
    t: TriadView<'_, T>,
    truth: &Vector3<T>,
    n: &SensorNoise,
    s: &TriadSources,
    a: Active,
    constant: (T::SimdBool, bool),
    streams: &mut impl Normals3<T>,
) -> Vector3<T> {
    let c = |x: f64| T::splat(x);
    let process = a.gm || a.white || a.rrw;
    if !process && !constant.1 {
        // Nothing random and no constant error: the perfect sample passes unchanged.
        return *truth;
    }
    let mut out = truth + t.constant + *t.gauss_markov + *t.random_walk;
    if t.any_matrix {
        // M t row by row, in nalgebra's order for `Matrix3 * Vector3` (column by column).
        let m = t.matrix;
        let mt = Vector3::from_fn(|r, _| {
            m[(r, 0)] * truth.x + m[(r, 1)] * truth.y + m[(r, 2)] * truth.z
        });
        let with = out + mt;
        out = with.zip_map(&out, |w, o| w.select(t.has_matrix, o));
    }
    if !process {
        out = out.zip_map(truth, |o, p| o.select(constant.0, p));
        return out;
    }
    if a.white {
        out += streams.normals3(s.white) * c(n.white_sigma_per_sample);
    }
    if a.gm {
        *t.gauss_markov =
            *t.gauss_markov * c(n.gm_phi) + streams.normals3(s.gm) * c(n.gm_step_sigma);
    }
    if a.rrw {
        *t.random_walk += streams.normals3(s.rrw) * c(n.rrw_step_sigma);
    }
    out
}

/// The error state of the whole IMU for one run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ImuErrors {
    /// Gyro triad errors (rad/s).
    pub gyro: TriadErrors,
    /// Accelerometer triad errors (m/s²).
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
        let (ga, aa) = (self.gyro_active, self.accel_active);
        ImuSample {
            w_ib_b_rps: corrupt_triad(
                self.gyro.view(),
                &truth.w_ib_b_rps,
                &cfg.gyro,
                &GYRO,
                ga,
                (ga.constant, ga.constant),
                streams,
            ),
            f_b_mps2: corrupt_triad(
                self.accel.view(),
                &truth.f_b_mps2,
                &cfg.accel,
                &ACCEL,
                aa,
                (aa.constant, aa.constant),
                streams,
            ),
        }
    }
}

/// One triad of `N` runs in the lanes of `L`.
#[derive(Clone, Copy)]
struct TriadLanes<L: LaneF64> {
    constant: Vector3<L>,
    matrix: Matrix3<L>,
    has_matrix: L::SimdBool,
    any_matrix: bool,
    /// Per lane: whether the lane has any constant error (see [`Active::constant`]).
    has_constant: L::SimdBool,
    any_constant: bool,
    gauss_markov: Vector3<L>,
    random_walk: Vector3<L>,
}

impl<L: LaneF64> TriadLanes<L> {
    fn new(runs: &[(&TriadErrors, Active)]) -> Self {
        let lane = |f: &dyn Fn(&TriadErrors) -> f64| {
            let mut v = L::splat(0.0);
            for (i, (t, _)) in runs.iter().enumerate() {
                v.replace(i, f(t));
            }
            v
        };
        let mask = |f: &dyn Fn(&TriadErrors, Active) -> bool| {
            let mut v = L::splat(0.0);
            for (i, (t, a)) in runs.iter().enumerate() {
                v.replace(i, if f(t, *a) { 1.0 } else { 0.0 });
            }
            (v.simd_gt(L::splat(0.5)), runs.iter().any(|(t, a)| f(t, *a)))
        };
        let (has_matrix, any_matrix) = mask(&|t, _| t.has_matrix);
        let (has_constant, any_constant) = mask(&|_, a| a.constant);
        Self {
            constant: Vector3::from_fn(|k, _| lane(&|t| t.constant[k])),
            matrix: Matrix3::from_fn(|r, c| lane(&|t| t.matrix[(r, c)])),
            has_matrix,
            any_matrix,
            has_constant,
            any_constant,
            gauss_markov: Vector3::from_fn(|k, _| lane(&|t| t.gauss_markov[k])),
            random_walk: Vector3::from_fn(|k, _| lane(&|t| t.random_walk[k])),
        }
    }

    #[inline(always)]
    fn view(&mut self) -> TriadView<'_, L> {
        TriadView {
            constant: &self.constant,
            matrix: &self.matrix,
            has_matrix: self.has_matrix,
            any_matrix: self.any_matrix,
            gauss_markov: &mut self.gauss_markov,
            random_walk: &mut self.random_walk,
        }
    }
}

/// The IMU error state of `N` runs, lane `i` being run `i`'s [`ImuErrors`]: each lane yields
/// exactly the samples its run would alone.
#[derive(Clone, Copy)]
pub struct ImuLanes<const N: usize>
where
    LaneCount<N>: SupportedLanes<N>,
{
    gyro: TriadLanes<Lanes<N>>,
    accel: TriadLanes<Lanes<N>>,
    gyro_active: Active,
    accel_active: Active,
}

impl<const N: usize> ImuLanes<N>
where
    LaneCount<N>: SupportedLanes<N>,
{
    /// The lanes of `runs`, all of one configuration (so the per-source switches agree).
    pub fn new(runs: &[ImuErrors; N]) -> Self {
        let g: Vec<_> = runs.iter().map(|r| (&r.gyro, r.gyro_active)).collect();
        let a: Vec<_> = runs.iter().map(|r| (&r.accel, r.accel_active)).collect();
        Self {
            gyro: TriadLanes::new(&g),
            accel: TriadLanes::new(&a),
            gyro_active: runs[0].gyro_active,
            accel_active: runs[0].accel_active,
        }
    }

    /// Specific force (m/s²) and angular rate (rad/s) every lane's INS sees for the perfect
    /// sample `truth`.
    #[inline(always)]
    pub fn corrupt(
        &mut self,
        truth: &ImuSample,
        cfg: &ModelConfig,
        streams: &mut LaneStreams<N>,
    ) -> (Vector3<Lanes<N>>, Vector3<Lanes<N>>) {
        let splat = |v: &Vector3<f64>| v.map(Lanes::<N>::splat);
        let (ga, aa) = (self.gyro_active, self.accel_active);
        let gc = (self.gyro.has_constant, self.gyro.any_constant);
        let ac = (self.accel.has_constant, self.accel.any_constant);
        let w = corrupt_triad(
            self.gyro.view(),
            &splat(&truth.w_ib_b_rps),
            &cfg.gyro,
            &GYRO,
            ga,
            gc,
            streams,
        );
        let f = corrupt_triad(
            self.accel.view(),
            &splat(&truth.f_b_mps2),
            &cfg.accel,
            &ACCEL,
            aa,
            ac,
            streams,
        );
        (f, w)
    }
}
