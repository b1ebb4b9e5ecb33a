//! One strapdown navigation step in the local-level NED frame.
//!
//! The same code serves the truth (perfect samples) and the INS (corrupted samples):
//! - attitude: q ← exp(−ω_in dt) ⊗ q ⊗ exp(ω_ib dt), both exponentials exact;
//! - velocity: v̇ = C_b^n f − (2 ω_ie + ω_en) × v + g, explicit midpoint (second order), the
//!   specific force resolved with the mean of the start and end attitudes;
//! - position (latitude, longitude, height): trapezoid on the velocity, with the radii,
//!   gravity and rates evaluated once per step at the predicted mid-point.

use crate::attitude::{exp_rotation, renormalize};
use crate::earth::{Local, Terms};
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
        // Mid-point position predicted with the start velocity: O(dt²) accurate, which is
        // all the slowly varying Earth quantities need.
        let here = Local::new(self.lat_rad, self.height_m, terms);
        let (dlat0, _, dh0) = here.position_rates(&v0);
        let lat_mid = self.lat_rad + 0.5 * dt_s * dlat0;
        let h_mid = self.height_m + 0.5 * dt_s * dh0;
        let mid = Local::new(lat_mid, h_mid, terms);

        let mut g = mid.gravity_ned_mps2;
        if defect == Defect::WrongGravity {
            g *= 1.01;
        }
        let w_ie = mid.earth_rate_ned_rps;
        // (2 ω_ie + ω_en): the rate whose cross product with v is the Coriolis and
        // transport-rate acceleration.
        let coriolis_scale = match (terms.coriolis, defect) {
            (false, _) => 0.0,
            (true, Defect::CoriolisSign) => -2.0,
            (true, _) => 2.0,
        };
        let coriolis_rate = |v: &Vector3<f64>| -> Vector3<f64> {
            let w_en = if terms.transport_rate {
                mid.transport_rate(v)
            } else {
                Vector3::zeros()
            };
            coriolis_scale * w_ie + w_en
        };
        let resolve = |q: &UnitQuaternion<f64>| -> Vector3<f64> {
            if defect == Defect::TransposedAttitude {
                q.inverse_transform_vector(&s.f_b_mps2)
            } else {
                q.transform_vector(&s.f_b_mps2)
            }
        };

        // Half-step velocity for the rates, then the attitude with ω_in at the mid-point.
        let f0 = resolve(&self.q_nb);
        let v_half = v0 + 0.5 * dt_s * (f0 + g - coriolis_rate(&v0).cross(&v0));
        let w_in = w_ie
            + if terms.transport_rate {
                mid.transport_rate(&v_half)
            } else {
                Vector3::zeros()
            };
        let q1 = renormalize(
            &(exp_rotation(&(-dt_s * w_in)) * self.q_nb * exp_rotation(&(dt_s * s.w_ib_b_rps))),
        );
        let f_mean = 0.5 * (f0 + resolve(&q1));
        let v_mid = v0 + 0.5 * dt_s * (f_mean + g - coriolis_rate(&v0).cross(&v0));
        let v1 = v0 + dt_s * (f_mean + g - coriolis_rate(&v_mid).cross(&v_mid));

        let v_avg = 0.5 * (v0 + v1);
        let (dlat, dlon, dh) = mid.position_rates(&v_avg);
        self.lat_rad += dt_s * dlat;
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
