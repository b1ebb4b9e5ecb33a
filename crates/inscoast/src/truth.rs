//! The true trajectory and the perfect IMU samples that produce it.
//!
//! - Stationary (the study): the state is constant and exact, so it is not integrated.
//! - Level coordinated turn: speed V, heading rate ω, roll atan(Vω/g), pitch 0. Its
//!   reference position is integrated with RK4 from the analytic velocity; the perfect
//!   samples come from the analytic kinematics (specific force at each interval's mid-point,
//!   the rate as the exact inertial rotation over the interval), and the truth
//!   mechanization integrates them (so the integrator can be checked against the reference).
//! - External: samples from outside (FMU inputs), held over the step; the truth mechanization
//!   integrates them.
//!
//! The truth always uses the full Earth model ([`Terms::default`]); only the INS can be
//! given a reduced one.

use crate::attitude::from_euler_rad;
use crate::config::{ModelConfig, Trajectory};
use crate::earth::{Local, Terms};
use crate::math;
use crate::mechanization::{ImuSample, NavState, stationary_sample};
use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// Analytic level coordinated turn with an RK4-integrated reference position.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CoordinatedTurn {
    /// Ground speed (m/s).
    pub speed_mps: f64,
    /// Heading rate (rad/s).
    pub rate_rps: f64,
    /// Heading at t = 0 (rad).
    pub heading0_rad: f64,
    /// Bank angle of the coordinated turn (rad).
    pub roll_rad: f64,
    /// Reference latitude, longitude (rad) and height (m) at `time_s`.
    pub lat_rad: f64,
    /// Reference longitude (rad).
    pub lon_rad: f64,
    /// Reference height (m).
    pub height_m: f64,
    /// Time of the reference point (s).
    pub time_s: f64,
    /// Earth-model terms of the reference integration.
    pub terms: Terms,
}

impl CoordinatedTurn {
    /// The turn from the initial point of `cfg` at `speed_mps` (m/s), `rate_rps` (rad/s) and `heading0_rad` (rad).
    pub fn new(cfg: &ModelConfig, speed_mps: f64, rate_rps: f64, heading0_rad: f64) -> Self {
        let terms = Terms::default();
        let g = Local::new(cfg.lat0_rad, cfg.height0_m, &terms)
            .gravity_ned_mps2
            .z;
        Self {
            speed_mps,
            rate_rps,
            heading0_rad,
            roll_rad: math::atan(speed_mps * rate_rps / g),
            lat_rad: cfg.lat0_rad,
            lon_rad: cfg.lon0_rad,
            height_m: cfg.height0_m,
            time_s: 0.0,
            terms,
        }
    }

    fn heading(&self, t_s: f64) -> f64 {
        self.heading0_rad + self.rate_rps * t_s
    }

    /// True velocity in NED at `t_s` (m/s).
    pub fn velocity_ned_mps(&self, t_s: f64) -> Vector3<f64> {
        let (s, c) = math::sin_cos(self.heading(t_s));
        Vector3::new(self.speed_mps * c, self.speed_mps * s, 0.0)
    }

    /// True attitude (body to NED) at `t_s`.
    pub fn attitude(&self, t_s: f64) -> UnitQuaternion<f64> {
        from_euler_rad(self.roll_rad, 0.0, self.heading(t_s))
    }

    /// The reference state at `time_s`.
    pub fn state(&self) -> NavState {
        NavState::new(
            self.lat_rad,
            self.lon_rad,
            self.height_m,
            self.velocity_ned_mps(self.time_s),
            self.attitude(self.time_s),
        )
    }

    fn position_rate(&self, lat: f64, t: f64) -> (f64, f64) {
        let here = Local::new(lat, self.height_m, &self.terms);
        let (dlat, dlon, _) = here.position_rates(&self.velocity_ned_mps(t));
        (dlat, dlon)
    }

    /// RK4 of latitude/longitude from (lat, lon) at t over h.
    fn rk4(&self, lat: f64, lon: f64, t: f64, h: f64) -> (f64, f64) {
        let k1 = self.position_rate(lat, t);
        let k2 = self.position_rate(lat + 0.5 * h * k1.0, t + 0.5 * h);
        let k3 = self.position_rate(lat + 0.5 * h * k2.0, t + 0.5 * h);
        let k4 = self.position_rate(lat + h * k3.0, t + h);
        (
            lat + h / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0),
            lon + h / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1),
        )
    }

    /// The perfect sample for [time_s, time_s + dt], then advances the reference by dt.
    pub fn next_sample(&mut self, dt_s: f64) -> ImuSample {
        let t_mid = self.time_s + 0.5 * dt_s;
        let (lat_mid, _) = self.rk4(self.lat_rad, self.lon_rad, self.time_s, 0.5 * dt_s);
        let here = Local::new(lat_mid, self.height_m, &self.terms);
        let v = self.velocity_ned_mps(t_mid);
        let (s, c) = math::sin_cos(self.heading(t_mid));
        let v_dot = Vector3::new(-s, c, 0.0) * (self.speed_mps * self.rate_rps);
        let w_ie = here.earth_rate_ned_rps;
        let w_en = if self.terms.transport_rate {
            here.transport_rate(&v)
        } else {
            Vector3::zeros()
        };
        let cor = if self.terms.coriolis {
            2.0 * w_ie
        } else {
            Vector3::zeros()
        };
        let f_n = v_dot + (cor + w_en).cross(&v) - here.gravity_ned_mps2;
        let q = self.attitude(t_mid);
        // The ideal gyro measures the body's inertial rotation over the interval:
        // q_b(t₀)⁻¹ · exp(ω_in dt) · q_b(t₁) with the navigation frame's own turn exp(ω_in dt);
        // its rotation vector / dt is the perfect rate sample (coning included).
        let w_in = w_ie + w_en;
        let inc = self.attitude(self.time_s).inverse()
            * crate::attitude::exp_rotation(&(dt_s * w_in))
            * self.attitude(self.time_s + dt_s);
        let sample = ImuSample {
            f_b_mps2: q.inverse_transform_vector(&f_n),
            w_ib_b_rps: crate::attitude::scaled_axis_rad(&inc) / dt_s,
        };
        let (lat, lon) = self.rk4(self.lat_rad, self.lon_rad, self.time_s, dt_s);
        self.lat_rad = lat;
        self.lon_rad = lon;
        self.time_s += dt_s;
        sample
    }
}

/// Where the true samples come from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Truth {
    /// Constant exact state and its constant perfect sample.
    Stationary {
        /// The state.
        state: NavState,
        /// The sample that keeps it.
        sample: ImuSample,
    },
    /// Coordinated turn: generator plus the truth mechanization of its samples.
    Turn {
        /// The generator.
        turn: CoordinatedTurn,
        /// The truth mechanization's state.
        state: NavState,
    },
    /// Held external sample plus the truth mechanization.
    External {
        /// The truth mechanization's state.
        state: NavState,
        /// The sample held since it was set.
        sample: ImuSample,
    },
}

impl Truth {
    /// The truth `cfg.trajectory` asks for, at the initial point of `cfg`.
    pub fn new(cfg: &ModelConfig) -> Self {
        let level = NavState::new(
            cfg.lat0_rad,
            cfg.lon0_rad,
            cfg.height0_m,
            Vector3::zeros(),
            UnitQuaternion::identity(),
        );
        // What a level body at rest senses: the stationary truth's held sample, and the
        // external truth's until its first input arrives.
        let at_rest =
            || stationary_sample(cfg.lat0_rad, cfg.height0_m, &level.q_nb, &Terms::default());
        match cfg.trajectory {
            Trajectory::Stationary => Truth::Stationary {
                state: level,
                sample: at_rest(),
            },
            Trajectory::CoordinatedTurn {
                speed_mps,
                rate_rps,
                heading0_rad,
            } => {
                let turn = CoordinatedTurn::new(cfg, speed_mps, rate_rps, heading0_rad);
                Truth::Turn {
                    turn,
                    state: turn.state(),
                }
            }
            Trajectory::External => Truth::External {
                state: level,
                sample: at_rest(),
            },
        }
    }

    /// The true state now.
    pub fn state(&self) -> &NavState {
        match self {
            Truth::Stationary { state, .. }
            | Truth::Turn { state, .. }
            | Truth::External { state, .. } => state,
        }
    }

    /// Produces the perfect sample of the next interval and advances the truth over it.
    /// The stationary truth's held sample is returned inline (no call on the per-sample
    /// path); the moving truths step out of line.
    #[inline(always)]
    pub fn advance(&mut self, dt_s: f64) -> ImuSample {
        match self {
            Truth::Stationary { sample, .. } => *sample,
            _ => self.advance_moving(dt_s),
        }
    }

    /// [`Truth::advance`] of the turn and of the truth from inputs.
    #[inline(never)]
    fn advance_moving(&mut self, dt_s: f64) -> ImuSample {
        let terms = &Terms::default();
        match self {
            Truth::Stationary { sample, .. } => *sample,
            Truth::Turn { turn, state } => {
                let s = turn.next_sample(dt_s);
                state.step(&s, dt_s, terms);
                s
            }
            Truth::External { state, sample } => {
                state.step(sample, dt_s, terms);
                *sample
            }
        }
    }

    /// Sets the held external sample (no effect on built-in trajectories).
    pub fn set_external_sample(&mut self, s: ImuSample) -> bool {
        if let Truth::External { sample, .. } = self {
            *sample = s;
            true
        } else {
            false
        }
    }
}
