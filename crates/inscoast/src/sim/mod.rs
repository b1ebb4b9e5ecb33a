//! The stepped simulation an FMI master drives: one run plus its covariance companion, the
//! GNSS availability logic, latched alert-limit flags and the table's outputs.
//! This module owns the stepping and the outputs; [`SimState`] (save and restore) is in
//! `state`; the physics lives in `run` and `covariance`.
//!
//! Stepping is on the fixed IMU grid: `advance_to(t)` performs every sample that ends at or
//! before `t` (to within 1e-9 of a sample), so the state at a given time does not depend on
//! how the master chose its communication steps. The INS outputs are those of the last
//! sample.
//!
//! The companion moves on a coarser grid of [`Simulation::grid_samples`] IMU samples
//! (about [`COMPANION_GRID_S`], counted from the coast's start), each interval in one exact
//! step (Φ = e^(FΔ), Q_d by [`crate::covariance::discretise`]) with F held at the truth of
//! the interval's middle; its outputs are those of the last grid point. The stationary truth
//! has a constant F, so this is exact there; a moving truth changes F within the interval,
//! and holding its middle value is the midpoint rule, second order in the interval: the
//! coordinated turn's interval is shortened so that its heading turns at most
//! [`MAX_TURN_PER_INTERVAL_DEG`] within one, which keeps σ within 1e-3 of the per-sample
//! companion (tested). Grid steps are shared through the process-wide memo
//! ([`crate::covariance::Companion::shared`]), so instances of one configuration along one
//! truth pay for each step once. The exceedance probabilities and protection levels are
//! evaluated on demand ([`Simulation::deferred_outputs`]) and kept until the next grid point.

use crate::campaign::PositionError;
use crate::config::{ConfigError, ModelConfig, Trajectory};
use crate::covariance::{Companion, HORIZON_S, TruthPoint};
use crate::earth::{meridian_radius_m, transverse_radius_m};
use crate::integrity::protection;
use crate::math;
use crate::mechanization::ImuSample;
use crate::run::{NavErrors, Run};
use crate::source::SourceSet;
use model_description::{Inputs, Outputs, Parameters, ValueError};
use nalgebra::Vector3;
use std::sync::{Arc, OnceLock};

mod state;

pub use state::SimState;

/// Target spacing of the companion's grid (s): its outputs refer to the last grid point.
pub const COMPANION_GRID_S: f64 = 1.0;

/// Largest heading change (deg) of the coordinated turn within one companion interval.
pub const MAX_TURN_PER_INTERVAL_DEG: f64 = 3.0;

/// The companion outputs of one grid point, derived once when first read.
#[derive(Debug, Clone, Copy)]
struct Deferred {
    sigma_h_m: f64,
    sigma_v_m: f64,
    p_hal_exceeded: f64,
    p_val_exceeded: f64,
    hpl_m: f64,
    vpl_m: f64,
}

/// The companion outputs evaluated only when read (each costs microseconds).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeferredOutputs {
    /// Probability that the horizontal error exceeds `hal_m`.
    pub p_hal_exceeded: f64,
    /// Probability that the vertical error exceeds `val_m`.
    pub p_val_exceeded: f64,
    /// Horizontal protection level (m).
    pub hpl_m: f64,
    /// Vertical protection level (m).
    pub vpl_m: f64,
}

/// One FMU instance's model.
#[derive(Debug, Clone)]
pub struct Simulation {
    cfg: Arc<ModelConfig>,
    run: Run,
    companion: Companion,
    coast_start_samples: u64,
    hal_exceeded: bool,
    val_exceeded: bool,
    gnss_available: bool,
    truth_sample: [f64; 6],
    hal_m: f64,
    val_m: f64,
    integrity_risk: f64,
    /// IMU samples per companion interval.
    grid_samples: u64,
    grid_start_samples: u64,
    grid_mid: [Option<TruthPoint>; 2],
    deferred: OnceLock<Deferred>,
    /// The position error, with the stationary truth's radii formed once: a read of the
    /// errors then needs no trigonometry.
    position: PositionError,
}

/// IMU samples per companion interval for `cfg`: the whole number of samples nearest
/// below [`COMPANION_GRID_S`] (at least one), shortened for the coordinated turn so that the
/// heading changes at most [`MAX_TURN_PER_INTERVAL_DEG`] within an interval.
fn grid_samples(cfg: &ModelConfig) -> u64 {
    let mut span_s = COMPANION_GRID_S;
    if let Trajectory::CoordinatedTurn { rate_rps, .. } = cfg.trajectory
        && rate_rps != 0.0
    {
        span_s = span_s.min(MAX_TURN_PER_INTERVAL_DEG.to_radians() / rate_rps.abs());
    }
    let n = (span_s / cfg.dt_s * (1.0 + 1e-9)).floor();
    if n >= 1.0 { n as u64 } else { 1 }
}

impl Simulation {
    /// A simulation from the parameters, checked; the error names the first bad one.
    pub fn new(p: &Parameters) -> Result<Self, ConfigError> {
        let cfg = Arc::new(ModelConfig::new(p)?);
        let run = Run::new(cfg.clone(), p.run_index as u64);
        let position = PositionError::new(&cfg, run.truth().state());
        let companion = Companion::new(&cfg, SourceSet::ALL).shared();
        let d = Inputs::default();
        let mut sim = Self {
            run,
            companion,
            coast_start_samples: 0,
            hal_exceeded: false,
            val_exceeded: false,
            gnss_available: d.gnss_available,
            truth_sample: [0.0; 6],
            hal_m: cfg.hal_m,
            val_m: cfg.val_m,
            integrity_risk: p.integrity_risk,
            grid_samples: grid_samples(&cfg),
            grid_start_samples: 0,
            grid_mid: [None; 2],
            deferred: OnceLock::new(),
            position,
            cfg,
        };
        sim.set_inputs(&d);
        sim.update_latches(&sim.position_error_m());
        Ok(sim)
    }

    /// The checked configuration.
    pub fn config(&self) -> &ModelConfig {
        &self.cfg
    }

    /// The run being stepped.
    pub fn run(&self) -> &Run {
        &self.run
    }

    /// The companion, at the last grid point.
    pub fn companion(&self) -> &Companion {
        &self.companion
    }

    /// IMU samples per companion interval (its grid spacing is this times the IMU period).
    pub fn grid_samples(&self) -> u64 {
        self.grid_samples
    }

    /// Changes the tunable alert limits (m).
    pub fn set_alert_limits(&mut self, hal_m: f64, val_m: f64) {
        self.hal_m = hal_m;
        self.val_m = val_m;
        self.deferred = OnceLock::new();
    }

    /// Takes the tunable parameters (the table's `Tunable` rows: the alert limits) from `p`;
    /// fixed ones are ignored, they are the configuration's. Lets the FMU apply a change
    /// after initialization without knowing which parameter does what.
    pub fn set_tunable(&mut self, p: &Parameters) {
        self.set_alert_limits(p.hal_m, p.val_m);
        self.integrity_risk = p.integrity_risk;
        self.deferred = OnceLock::new();
    }

    /// Takes the inputs for the coming step. The truth sample is used only when the truth
    /// comes from inputs.
    pub fn set_inputs(&mut self, i: &Inputs) {
        self.gnss_available = i.gnss_available;
        self.truth_sample = [
            i.truth_fx_mps2,
            i.truth_fy_mps2,
            i.truth_fz_mps2,
            i.truth_wx_dps,
            i.truth_wy_dps,
            i.truth_wz_dps,
        ];
        if self.cfg.trajectory == Trajectory::External {
            let s = &self.truth_sample;
            self.run.set_external_sample(ImuSample {
                f_b_mps2: Vector3::new(s[0], s[1], s[2]),
                w_ib_b_rps: Vector3::new(s[3], s[4], s[5]).map(f64::to_radians),
            });
        }
    }

    /// Number of whole IMU samples that end at or before `t_s` (the campaign's rule,
    /// [`crate::campaign::samples_in`]).
    #[inline]
    pub fn samples_at(&self, t_s: f64) -> u64 {
        crate::campaign::samples_in(t_s, self.cfg.dt_s)
    }

    /// Communication step from the current time to `t_end_s`: GNSS logic at the start, then
    /// the IMU samples up to `t_end_s`.
    pub fn advance_to(&mut self, t_end_s: f64) -> Result<(), ValueError> {
        if !t_end_s.is_finite() {
            return Err(ValueError::new(
                "communication point",
                t_end_s,
                "must be finite",
            ));
        }
        self.advance_to_sample(self.samples_at(t_end_s))
    }

    /// [`Simulation::advance_to`] the end of IMU sample `target` (counted from the start, as
    /// [`Simulation::samples_at`] counts them), for a caller that has counted them already.
    pub fn advance_to_sample(&mut self, target: u64) -> Result<(), ValueError> {
        let coast_from = if self.gnss_available {
            self.run.samples_done()
        } else {
            self.coast_start_samples
        };
        let coast_s = target.saturating_sub(coast_from) as f64 * self.cfg.dt_s;
        if coast_s > HORIZON_S {
            return Err(ValueError::new(
                "coast_time_s",
                coast_s,
                format!(
                    "must stay <= {HORIZON_S} s, the covariance companion's horizon (its linearised variance overflows beyond about 55 h)"
                ),
            ));
        }
        if self.gnss_available {
            self.run.reinitialise();
            let now = self.run.samples_done();
            let h_s = (now - self.grid_start_samples) as f64 * self.cfg.dt_s;
            let here = self.truth_point();
            self.companion.reinitialise_at(h_s, &here);
            self.grid_start_samples = now;
            self.grid_mid = [None; 2];
            self.deferred = OnceLock::new();
            self.coast_start_samples = now;
            self.hal_exceeded = false;
            self.val_exceeded = false;
        }
        let k = self.grid_samples;
        while self.run.samples_done() < target {
            self.run.step();
            // Only the alert checks: the errors (Euler angles included) are derived when
            // the outputs are read.
            self.latch_sample();
            let n = self.run.samples_done() - self.grid_start_samples;
            // The interval's middle: one sample for even k, the two around it for odd k.
            if n == k / 2 || n == k.div_ceil(2) || n == k {
                let here = self.truth_point();
                if n == k / 2 {
                    self.grid_mid[0] = Some(here);
                }
                if n == k.div_ceil(2) {
                    self.grid_mid[1] = Some(here);
                }
                if n == k {
                    let lo = self.grid_mid[0].unwrap_or_else(|| self.companion.last_point());
                    let hi = self.grid_mid[1].unwrap_or(here);
                    let mid = crate::covariance::midpoint(&lo, &hi);
                    self.companion
                        .propagate_held(k as f64 * self.cfg.dt_s, &mid, &here);
                    self.grid_start_samples += k;
                    self.grid_mid = [None; 2];
                    self.deferred = OnceLock::new();
                }
            }
        }
        Ok(())
    }

    /// The INS position error now (N, E, D, m), as [`NavErrors::pos_ned_m`].
    fn position_error_m(&self) -> Vector3<f64> {
        Vector3::from(
            self.position
                .error(self.run.truth().state(), self.run.ins()),
        )
    }

    fn truth_point(&self) -> TruthPoint {
        TruthPoint {
            state: *self.run.truth().state(),
            f_n_mps2: self.true_specific_force_ned(),
        }
    }

    fn true_specific_force_ned(&self) -> Vector3<f64> {
        let truth = self.run.truth().state();
        let here = crate::earth::Local::new(truth.lat_rad, truth.height_m, &Default::default());
        match self.run.truth() {
            crate::truth::Truth::Stationary { .. } => -here.gravity_ned_mps2,
            crate::truth::Truth::Turn { turn, .. } => {
                // f = v̇ + (2 ω_ie + ω_en) × v − g, as the turn's generator makes it.
                let (s, c) = math::sin_cos(turn.heading0_rad + turn.rate_rps * turn.time_s);
                let v = turn.velocity_ned_mps(turn.time_s);
                let rate = 2.0 * here.earth_rate_ned_rps + here.transport_rate(&v);
                Vector3::new(-s, c, 0.0) * (turn.speed_mps * turn.rate_rps) + rate.cross(&v)
                    - here.gravity_ned_mps2
            }
            crate::truth::Truth::External { state, sample } => {
                state.q_nb.transform_vector(&sample.f_b_mps2)
            }
        }
    }

    /// Latches the alert flags for this sample, as [`Simulation::update_latches`] with the
    /// exact position error would, bit for bit, but cheaper: a flag already latched needs no
    /// check, and the horizontal error is first formed from the truth's cached latitude
    /// sine and cosine with a plain square root (a few ulps from the exact one); only when
    /// that lies within a relative 1e-9 of the limit, or where squaring could underflow or
    /// overflow, is the exact error computed. The vertical error needs no trigonometry.
    fn latch_sample(&mut self) {
        if self.hal_exceeded && self.val_exceeded {
            return;
        }
        let ins = self.run.ins();
        let truth = self.run.truth().state();
        self.val_exceeded |= (-(ins.height_m - truth.height_m)).abs() > self.val_m;
        if self.hal_exceeded {
            return;
        }
        let t = truth.lat_trig();
        let h = truth.height_m;
        let n = (ins.lat_rad - truth.lat_rad) * (meridian_radius_m(t.sin) + h);
        let e = (ins.lon_rad - truth.lon_rad) * (transverse_radius_m(t.sin) + h) * t.cos;
        let approx = (n * n + e * e).sqrt();
        self.hal_exceeded = if (1e-150..1e150).contains(&approx)
            && (approx - self.hal_m).abs() > 1e-9 * self.hal_m
        {
            approx > self.hal_m
        } else {
            let pos = self.position_error_m();
            math::hypot(pos.x, pos.y) > self.hal_m
        };
    }

    /// Latches the alert flags for the position error `pos` (N, E, D, m) of this sample.
    fn update_latches(&mut self, pos: &Vector3<f64>) {
        self.hal_exceeded |= math::hypot(pos.x, pos.y) > self.hal_m;
        self.val_exceeded |= pos.z.abs() > self.val_m;
    }

    fn derived(&self) -> &Deferred {
        self.deferred.get_or_init(|| {
            let nav = self.companion.nav_moments();
            let sig = nav.position_sigma_m();
            let risk = self.integrity_risk;
            Deferred {
                sigma_h_m: nav.horizontal_rms_m(),
                sigma_v_m: sig.z,
                p_hal_exceeded: nav.prob_horizontal_exceeds(self.hal_m),
                p_val_exceeded: nav.prob_vertical_exceeds(self.val_m),
                hpl_m: protection::k_horizontal(risk) * protection::d_major(&nav.horizontal().1),
                vpl_m: protection::k_vertical(risk) * sig.z,
            }
        })
    }

    /// The companion outputs evaluated on demand, at the last grid point: computed on the
    /// first call after the companion or a tunable parameter changed, then kept.
    pub fn deferred_outputs(&self) -> DeferredOutputs {
        let d = self.derived();
        DeferredOutputs {
            p_hal_exceeded: d.p_hal_exceeded,
            p_val_exceeded: d.p_val_exceeded,
            hpl_m: d.hpl_m,
            vpl_m: d.vpl_m,
        }
    }

    /// The table's outputs now, all of them.
    pub fn outputs(&self) -> Outputs {
        let d = self.deferred_outputs();
        Outputs {
            p_hal_exceeded: d.p_hal_exceeded,
            p_val_exceeded: d.p_val_exceeded,
            hpl_m: d.hpl_m,
            vpl_m: d.vpl_m,
            ..self.immediate_outputs()
        }
    }

    /// The table's outputs now except the [`DeferredOutputs`], which are NaN here: what an
    /// FMU computes on the first read after a step, taking the others from
    /// [`Simulation::deferred_outputs`] only when they are read.
    pub fn immediate_outputs(&self) -> Outputs {
        let ins = self.run.ins();
        let truth = self.run.truth().state();
        let e = NavErrors::with_position(self.position_error_m(), ins, truth);
        let (sigma_h_m, sigma_v_m) = self.derived_sigmas();
        Outputs {
            pos_err_n_m: e.pos_ned_m.x,
            pos_err_e_m: e.pos_ned_m.y,
            pos_err_d_m: e.pos_ned_m.z,
            pos_err_h_m: e.horizontal_m(),
            vel_err_n_mps: e.vel_ned_mps.x,
            vel_err_e_mps: e.vel_ned_mps.y,
            vel_err_d_mps: e.vel_ned_mps.z,
            att_err_roll_deg: e.att_rpy_rad.x.to_degrees(),
            att_err_pitch_deg: e.att_rpy_rad.y.to_degrees(),
            att_err_yaw_deg: e.att_rpy_rad.z.to_degrees(),
            coast_time_s: (self.run.samples_done() - self.coast_start_samples) as f64
                * self.cfg.dt_s,
            sigma_h_m,
            sigma_v_m,
            p_hal_exceeded: f64::NAN,
            ins_latitude_deg: ins.lat_rad.to_degrees(),
            ins_longitude_deg: ins.lon_rad.to_degrees(),
            ins_height_m: ins.height_m,
            hal_exceeded: self.hal_exceeded,
            val_exceeded: self.val_exceeded,
            hpl_m: f64::NAN,
            vpl_m: f64::NAN,
            p_val_exceeded: f64::NAN,
        }
    }

    /// σ_h and σ_v at the last grid point, from the per-grid cache when it is filled (so a
    /// step that does not reach a grid point recomputes nothing), else directly.
    fn derived_sigmas(&self) -> (f64, f64) {
        match self.deferred.get() {
            Some(d) => (d.sigma_h_m, d.sigma_v_m),
            None => {
                let p = self.companion.covariance();
                let m = self.companion.mean();
                let h = (p[(0, 0)] + p[(1, 1)] + m[0] * m[0] + m[1] * m[1])
                    .max(0.0)
                    .sqrt();
                (h, p[(2, 2)].max(0.0).sqrt())
            }
        }
    }
}

#[cfg(test)]
mod tests;
