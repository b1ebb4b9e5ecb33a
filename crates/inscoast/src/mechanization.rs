//! One strapdown navigation step in the local-level NED frame.
//!
//! The same code serves the truth (perfect samples) and the INS (corrupted samples):
//! - attitude: q ← exp(−ω_in dt) ⊗ q ⊗ exp(ω_ib dt), both exponentials exact;
//! - velocity: v̇ = C_b^n f − (2 ω_ie + ω_en) × v + g, explicit midpoint (second order), the
//!   specific force averaged over the body's rotation during the step, rates at the
//!   mid-step velocity;
//! - position (latitude, longitude, height): corrected trapezoid on the velocity, with the radii,
//!   gravity and rates evaluated once per step at the predicted mid-point.

use crate::attitude::{exp_rotation, renormalize};
use crate::earth::{A_M, E2, Local, Terms};
use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// A navigation state: geodetic position, NED velocity and body→NED attitude.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NavState {
    pub lat_rad: f64,
    pub lon_rad: f64,
    pub height_m: f64,
    pub vel_ned_mps: Vector3<f64>,
    /// Body→NED attitude.
    pub q_nb: UnitQuaternion<f64>,
    /// sin and cos of `lat_rad`, carried from step to step so that no step needs a trig
    /// call; valid only while `lat_rad` equals the latitude they were made for, checked on
    /// use, so code that moves `lat_rad` directly stays correct.
    #[serde(default)]
    pub lat_trig: LatTrig,
}

/// Cached sine and cosine of a latitude.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct LatTrig {
    pub lat_rad: f64,
    pub sin: f64,
    pub cos: f64,
}

impl NavState {
    /// A state at rest or moving, with the trig cache filled.
    pub fn new(
        lat_rad: f64,
        lon_rad: f64,
        height_m: f64,
        vel_ned_mps: Vector3<f64>,
        q_nb: UnitQuaternion<f64>,
    ) -> Self {
        let (sin, cos) = lat_rad.sin_cos();
        Self {
            lat_rad,
            lon_rad,
            height_m,
            vel_ned_mps,
            q_nb,
            lat_trig: LatTrig { lat_rad, sin, cos },
        }
    }

    /// sin and cos of the latitude, from the cache when it is current.
    #[inline]
    pub fn sin_cos_lat(&self) -> (f64, f64) {
        if self.lat_trig.lat_rad == self.lat_rad {
            (self.lat_trig.sin, self.lat_trig.cos)
        } else {
            self.lat_rad.sin_cos()
        }
    }
}

/// sin and cos of a small angle `d` (rad) by series when |d| < 1e-4 (exact to rounding).
#[inline]
fn small_sin_cos(d: f64) -> (f64, f64) {
    if d.abs() < 1e-4 {
        let d2 = d * d;
        (d * (1.0 - d2 / 6.0), 1.0 - 0.5 * d2 * (1.0 - d2 / 12.0))
    } else {
        d.sin_cos()
    }
}

/// sin and cos of a + d from those of a and the small angle d.
#[inline]
fn add_angle(s: f64, c: f64, d: f64) -> (f64, f64) {
    let (sd, cd) = small_sin_cos(d);
    (s * cd + c * sd, c * cd - s * sd)
}

/// One IMU sample: the mean specific force and angular rate over the sample interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ImuSample {
    /// Specific force in body axes (m/s²).
    pub f_b_mps2: Vector3<f64>,
    /// Angular rate of the body w.r.t. inertial space, body axes (rad/s).
    pub w_ib_b_rps: Vector3<f64>,
}

/// Seeded model defects, used only by the verification suite to show that its detectors
/// trip. `None` is the model.
#[doc(hidden)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Defect {
    #[default]
    None,
    /// Coriolis term with the wrong sign.
    CoriolisSign,
    /// Gravity 1 % too strong.
    WrongGravity,
    /// Specific force resolved with C_n^b instead of C_b^n.
    TransposedAttitude,
    /// White noise drawn without its 1/√dt (density convention) scaling.
    MissingSqrtDt,
    /// Every random σ doubled.
    DoubledSigma,
}

impl NavState {
    /// Advances the state by one sample of duration `dt_s`.
    #[inline]
    pub fn step(&mut self, s: &ImuSample, dt_s: f64, terms: &Terms, defect: Defect) {
        let v0 = self.vel_ned_mps;
        // Mid-point of the step predicted with the start velocity (O(dt²), all the slowly
        // varying Earth quantities need). Its sine and cosine follow from the start's by the
        // angle-addition series, exact to rounding for the ~1e-9 rad half-step.
        let (s0, c0) = self.sin_cos_lat();
        let w2 = 1.0 - E2 * s0 * s0;
        let r_n0 = A_M * (1.0 - E2) / (w2 * w2.sqrt());
        let d = 0.5 * dt_s * v0.x / (r_n0 + self.height_m);
        let (s_mid, c_mid) = add_angle(s0, c0, d);
        let h_mid = self.height_m - 0.5 * dt_s * v0.z;
        let mid = Local::from_sin_cos(s_mid, c_mid, h_mid, terms);

        let mut g = mid.gravity_ned_mps2;
        if defect == Defect::WrongGravity {
            g *= 1.01;
        }
        let w_ie = mid.earth_rate_ned_rps;
        // (2 ω_ie + ω_en): the rate whose cross product with v gives the Coriolis and
        // transport-rate acceleration.
        let coriolis_scale = match (terms.coriolis, defect) {
            (false, _) => 0.0,
            (true, Defect::CoriolisSign) => -2.0,
            (true, _) => 2.0,
        };
        let transport = |v: &Vector3<f64>| -> Vector3<f64> {
            if terms.transport_rate {
                mid.transport_rate(v)
            } else {
                Vector3::zeros()
            }
        };
        let resolve = |q: &UnitQuaternion<f64>, x: &Vector3<f64>| -> Vector3<f64> {
            if defect == Defect::TransposedAttitude {
                q.inverse_transform_vector(x)
            } else {
                q.transform_vector(x)
            }
        };

        // Mid-step velocity (Euler half step), then the attitude with ω_in at the mid-point,
        // then the full velocity step with the mean specific force and mid-point rates.
        let f0 = resolve(&self.q_nb, &s.f_b_mps2);
        let w_en0 = transport(&v0);
        let a0 = f0 + g - (coriolis_scale * w_ie + w_en0).cross(&v0);
        let v_mid = v0 + 0.5 * dt_s * a0;
        let w_en_mid = transport(&v_mid);
        let w_in = w_ie + w_en_mid;
        let q1 = renormalize(
            &(exp_rotation(&(-dt_s * w_in)) * self.q_nb * exp_rotation(&(dt_s * s.w_ib_b_rps))),
        );
        // Mean specific force over the step: the body turns by θ relative to NED, so
        // (1/dt)∫ C(t) f dt = C₀ (f + θ×f/2 + θ×(θ×f)/6), exact to O(θ³) for constant rates
        // (the rotation-compensation term of sculling algorithms).
        let theta = dt_s * (s.w_ib_b_rps - self.q_nb.inverse_transform_vector(&w_in));
        let tf = theta.cross(&s.f_b_mps2);
        let f_body_mean = s.f_b_mps2 + 0.5 * tf + theta.cross(&tf) / 6.0;
        let f_mean = resolve(&self.q_nb, &f_body_mean);
        let v1_pred = v0 + dt_s * (f_mean + g - (coriolis_scale * w_ie + w_en_mid).cross(&v_mid));
        // The Euler half step overshoots a turning velocity by (ω dt)²/8 and the chord mean
        // ½(v₀ + v₁) falls short by as much: their mean is right to O(dt⁴), which keeps the
        // Coriolis and transport terms from feeding the unstable vertical channel.
        let v_c = 0.5 * (v_mid + 0.5 * (v0 + v1_pred));
        let v1 = v0 + dt_s * (f_mean + g - (coriolis_scale * w_ie + transport(&v_c)).cross(&v_c));

        // Position: trapezoid plus its end-point correction −dt²(a₁ − a₀)/12, with
        // a₁ − a₀ ≈ 2(ā − a₀): fourth-order for a velocity that turns at a constant rate.
        let a_mean = (v1 - v0) / dt_s;
        let v_avg = 0.5 * (v0 + v1) - dt_s / 6.0 * (a_mean - a0);
        let (dlat, dlon, dh) = mid.position_rates(&v_avg);
        let (s1, c1) = add_angle(s_mid, c_mid, dt_s * dlat - d);
        self.lat_rad += dt_s * dlat;
        self.lat_trig = LatTrig {
            lat_rad: self.lat_rad,
            sin: s1,
            cos: c1,
        };
        self.lon_rad += dt_s * dlon;
        self.height_m += dt_s * dh;
        self.vel_ned_mps = v1;
        self.q_nb = q1;
    }
}

/// The perfect IMU sample that holds a body at rest on the rotating Earth with attitude
/// `q_nb` at the given point: f = −g, ω_ib = ω_ie, both resolved in body axes.
pub fn stationary_sample(
    lat_rad: f64,
    height_m: f64,
    q_nb: &UnitQuaternion<f64>,
    terms: &Terms,
) -> ImuSample {
    let here = Local::new(lat_rad, height_m, terms);
    ImuSample {
        f_b_mps2: q_nb.inverse_transform_vector(&(-here.gravity_ned_mps2)),
        w_ib_b_rps: q_nb.inverse_transform_vector(&here.earth_rate_ned_rps),
    }
}
