//! One strapdown navigation step in the local-level NED frame.
//!
//! The same code serves the truth (perfect samples) and the INS (corrupted samples):
//! - attitude: q ← exp(−ω_in dt) ⊗ q ⊗ exp(ω_ib dt), both exponentials exact;
//! - velocity: v̇ = C_b^n f − (2 ω_ie + ω_en) × v + g, explicit midpoint (second order), the
//!   specific force averaged over the body's rotation during the step, rates at the
//!   mid-step velocity;
//! - position (latitude, longitude, height): corrected trapezoid on the velocity, with the radii,
//!   gravity and rates evaluated once per step at the predicted mid-point.

use crate::attitude::{compose, cross, exp_rotation_lanes, renormalize, rotate, rotate_inverse};
use crate::config::ModelConfig;
use crate::earth::{A_M, E2, LaneF64, Local, Terms};
use crate::math;
use nalgebra::SimdBool;
use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// A navigation state: geodetic position, NED velocity and body→NED attitude.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NavState {
    /// Geodetic latitude (rad).
    pub lat_rad: f64,
    /// Longitude (rad).
    pub lon_rad: f64,
    /// Height above the ellipsoid (m).
    pub height_m: f64,
    /// Velocity in north, east, down (m/s).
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
    /// The latitude (rad) `sin` and `cos` belong to; a mismatch marks the cache stale.
    pub lat_rad: f64,
    /// sin(`lat_rad`).
    pub sin: f64,
    /// cos(`lat_rad`).
    pub cos: f64,
    /// 1 / (R_N + h) (1/m) of the last step's mid-point: predicts the next half step,
    /// where a relative change of 1e-9 between steps does not matter.
    pub inv_rn_h: f64,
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
        let mut s = Self {
            lat_rad,
            lon_rad,
            height_m,
            vel_ned_mps,
            q_nb,
            lat_trig: LatTrig::default(),
        };
        s.lat_trig = s.fresh_trig();
        s
    }

    fn fresh_trig(&self) -> LatTrig {
        let (sin, cos) = math::sin_cos(self.lat_rad);
        let w2 = 1.0 - E2 * sin * sin;
        LatTrig {
            lat_rad: self.lat_rad,
            sin,
            cos,
            inv_rn_h: 1.0 / (A_M * (1.0 - E2) / (w2 * w2.sqrt()) + self.height_m),
        }
    }

    /// The latitude cache, recomputed when `lat_rad` was moved from outside.
    #[inline]
    pub fn lat_trig(&self) -> LatTrig {
        if self.lat_trig.lat_rad == self.lat_rad {
            self.lat_trig
        } else {
            self.fresh_trig()
        }
    }
}

/// sin and cos of a small angle `d` (rad): series where every lane has |d| < 1e-4 (exact to
/// rounding there), else each lane by the scalar rule. The step multiplies by reciprocals
/// of constants (and of `dt_s`) instead of dividing: divisions are the slowest operation a
/// step has.
#[inline(always)]
fn small_sin_cos<T: LaneF64>(d: T) -> (T, T) {
    #[inline(always)]
    fn series<T: LaneF64>(d: T) -> (T, T) {
        let d2 = d * d;
        (
            d * (T::splat(1.0) - d2 * T::splat(1.0 / 6.0)),
            T::splat(1.0) - T::splat(0.5) * d2 * (T::splat(1.0) - d2 * T::splat(1.0 / 12.0)),
        )
    }
    if d.simd_abs().simd_lt(T::splat(1e-4)).all() {
        return series(d);
    }
    let (mut s, mut c) = (T::splat(0.0), T::splat(0.0));
    for i in 0..T::LANES {
        let di = d.extract(i);
        let (si, ci) = if di.abs() < 1e-4 {
            series(T::splat(di))
        } else {
            let (a, b) = math::sin_cos(di);
            (T::splat(a), T::splat(b))
        };
        s.replace(i, si.extract(0));
        c.replace(i, ci.extract(0));
    }
    (s, c)
}

/// sin and cos of a + d from those of a and the small angle d.
#[inline(always)]
fn add_angle<T: LaneF64>(s: T, c: T, d: T) -> (T, T) {
    let (sd, cd) = small_sin_cos(d);
    (s * cd + c * sd, c * cd - s * sd)
}

/// Navigation states of one or several runs, one per lane of `T` (`f64`: one run), with the
/// latitude's sine and cosine and the half-step radius carried along.
#[derive(Debug, Clone, Copy)]
pub struct NavLanes<T> {
    /// Geodetic latitude (rad) per lane.
    pub lat_rad: T,
    /// Longitude (rad) per lane.
    pub lon_rad: T,
    /// Height above the ellipsoid (m) per lane.
    pub height_m: T,
    /// Velocity in north, east, down (m/s) per lane.
    pub vel_ned_mps: Vector3<T>,
    /// Body→NED attitude per lane.
    pub q_nb: UnitQuaternion<T>,
    /// sin of `lat_rad`, carried along.
    pub sin_lat: T,
    /// cos of `lat_rad`, carried along.
    pub cos_lat: T,
    /// 1 / (R_N + h) (1/m) of the last mid-point, predicting the next half step.
    pub inv_rn_h: T,
}

impl NavLanes<f64> {
    fn from_state(s: &NavState) -> Self {
        let t = s.lat_trig();
        Self {
            lat_rad: s.lat_rad,
            lon_rad: s.lon_rad,
            height_m: s.height_m,
            vel_ned_mps: s.vel_ned_mps,
            q_nb: s.q_nb,
            sin_lat: t.sin,
            cos_lat: t.cos,
            inv_rn_h: t.inv_rn_h,
        }
    }

    fn to_state(self) -> NavState {
        NavState {
            lat_rad: self.lat_rad,
            lon_rad: self.lon_rad,
            height_m: self.height_m,
            vel_ned_mps: self.vel_ned_mps,
            q_nb: self.q_nb,
            lat_trig: LatTrig {
                lat_rad: self.lat_rad,
                sin: self.sin_lat,
                cos: self.cos_lat,
                inv_rn_h: self.inv_rn_h,
            },
        }
    }
}

/// One IMU sample: the mean specific force and angular rate over the sample interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ImuSample {
    /// Specific force in body axes (m/s²).
    pub f_b_mps2: Vector3<f64>,
    /// Angular rate of the body w.r.t. inertial space, body axes (rad/s).
    pub w_ib_b_rps: Vector3<f64>,
}

impl NavState {
    /// Advances the state by one sample of duration `dt_s`.
    #[inline]
    pub fn step(&mut self, s: &ImuSample, dt_s: f64, terms: &Terms) {
        let mut lanes = NavLanes::from_state(self);
        step_lanes(&mut lanes, &s.f_b_mps2, &s.w_ib_b_rps, dt_s, terms);
        *self = lanes.to_state();
    }
}

/// What the INS step may do differently from the model: nothing, unless the verification
/// suite seeded a defect (feature `mutations`).
#[derive(Clone, Copy)]
struct Faults {
    /// Factor of ω_ie in the Coriolis rate (2 in the model).
    coriolis: f64,
    /// Factor on gravity (1 in the model).
    gravity: f64,
    /// Resolve the specific force with C_n^b instead of C_b^n.
    transposed: bool,
}

const MODEL: Faults = Faults {
    coriolis: 2.0,
    gravity: 1.0,
    transposed: false,
};

#[cfg(feature = "mutations")]
fn faults(cfg: &ModelConfig) -> Faults {
    use crate::mutation::Defect;
    match cfg.defect {
        Defect::CoriolisSign => Faults {
            coriolis: -2.0,
            ..MODEL
        },
        Defect::CoriolisHalved => Faults {
            coriolis: 1.0,
            ..MODEL
        },
        Defect::WrongGravity => Faults {
            gravity: 1.01,
            ..MODEL
        },
        Defect::TransposedAttitude => Faults {
            transposed: true,
            ..MODEL
        },
        _ => MODEL,
    }
}

#[cfg(not(feature = "mutations"))]
#[inline(always)]
fn faults(_: &ModelConfig) -> Faults {
    MODEL
}

/// The INS's step of configuration `cfg` for every lane (its terms, and a seeded defect in
/// verification builds). Always inlined, so that it is compiled with the vector features of
/// the SIMD path that calls it: a call out of a `#[target_feature]` function would run the
/// baseline SSE2 code (the verification build's larger step was not inlined otherwise).
#[inline(always)]
pub(crate) fn ins_step_lanes<T: LaneF64>(
    st: &mut NavLanes<T>,
    f_b: &Vector3<T>,
    w_b: &Vector3<T>,
    cfg: &ModelConfig,
) {
    step_with(st, f_b, w_b, cfg.dt_s, &cfg.terms, faults(cfg));
}

/// As [`ins_step_lanes`] for one state.
#[inline]
pub(crate) fn ins_step(state: &mut NavState, s: &ImuSample, cfg: &ModelConfig) {
    let mut lanes = NavLanes::from_state(state);
    ins_step_lanes(&mut lanes, &s.f_b_mps2, &s.w_ib_b_rps, cfg);
    *state = lanes.to_state();
}

/// One mechanization step for every lane: specific force `f_b` (m/s²) and angular rate
/// `w_b` (rad/s) in body axes, held over `dt_s`.
#[inline(always)]
pub fn step_lanes<T: LaneF64>(
    st: &mut NavLanes<T>,
    f_b: &Vector3<T>,
    w_b: &Vector3<T>,
    dt_s: f64,
    terms: &Terms,
) {
    step_with(st, f_b, w_b, dt_s, terms, MODEL);
}

#[inline(always)]
fn step_with<T: LaneF64>(
    st: &mut NavLanes<T>,
    f_b: &Vector3<T>,
    w_b: &Vector3<T>,
    dt_s: f64,
    terms: &Terms,
    faults: Faults,
) {
    let c = |x: f64| T::splat(x);
    let v0 = st.vel_ned_mps;
    // Mid-point of the step predicted with the start velocity (O(dt²), all the slowly
    // varying Earth quantities need). Its sine and cosine follow from the start's by the
    // angle-addition series, exact to rounding for the ~1e-9 rad half-step.
    let (s0, c0) = (st.sin_lat, st.cos_lat);
    let d = c(0.5 * dt_s) * v0.x * st.inv_rn_h;
    let (s_mid, c_mid) = add_angle(s0, c0, d);
    let h_mid = st.height_m - c(0.5 * dt_s) * v0.z;
    let mid = Local::from_sin_cos(s_mid, c_mid, h_mid, terms);

    let mut g = mid.gravity_ned_mps2;
    if faults.gravity != 1.0 {
        g *= c(faults.gravity);
    }
    let w_ie = mid.earth_rate_ned_rps;
    // (2 ω_ie + ω_en): the rate whose cross product with v gives the Coriolis and
    // transport-rate acceleration.
    let coriolis = w_ie * c(if terms.coriolis { faults.coriolis } else { 0.0 });
    // Functions, not closures, so that they can be forced inline: a closure left out of line
    // is compiled for the x86-64 baseline, and the AVX paths would run its rotations as SSE2.
    #[inline(always)]
    fn transport<T: LaneF64>(mid: &Local<T>, terms: &Terms, v: &Vector3<T>) -> Vector3<T> {
        if terms.transport_rate {
            mid.transport_rate(v)
        } else {
            Vector3::zeros()
        }
    }
    #[inline(always)]
    fn resolve<T: LaneF64>(faults: &Faults, q: &UnitQuaternion<T>, x: &Vector3<T>) -> Vector3<T> {
        if faults.transposed {
            rotate_inverse(q, x)
        } else {
            rotate(q, x)
        }
    }
    let transport = |v: &Vector3<T>| transport(&mid, terms, v);
    let resolve = |q: &UnitQuaternion<T>, x: &Vector3<T>| resolve(&faults, q, x);

    // Mid-step velocity (Euler half step), then the attitude with ω_in at the mid-point,
    // then the full velocity step with the mean specific force and mid-point rates.
    let f0 = resolve(&st.q_nb, f_b);
    let w_en0 = transport(&v0);
    let a0 = f0 + g - cross(&(coriolis + w_en0), &v0);
    let v_mid = v0 + a0 * c(0.5 * dt_s);
    let w_en_mid = transport(&v_mid);
    let w_in = w_ie + w_en_mid;
    let q1 = renormalize(&compose(
        &compose(&exp_rotation_lanes(&(w_in * c(-dt_s))), &st.q_nb),
        &exp_rotation_lanes(&(w_b * c(dt_s))),
    ));
    // Mean specific force over the step: the body turns by θ relative to NED, so
    // (1/dt)∫ C(t) f dt = C₀ (f + θ×f/2 + θ×(θ×f)/6), exact to O(θ³) for constant rates
    // (the rotation-compensation term of sculling algorithms).
    let theta = (w_b - rotate_inverse(&st.q_nb, &w_in)) * c(dt_s);
    let tf = cross(&theta, f_b);
    let f_body_mean = f_b + tf * c(0.5) + cross(&theta, &tf) * c(1.0 / 6.0);
    let f_mean = resolve(&st.q_nb, &f_body_mean);
    let v1_pred = v0 + (f_mean + g - cross(&(coriolis + w_en_mid), &v_mid)) * c(dt_s);
    // The Euler half step overshoots a turning velocity by (ω dt)²/8 and the chord mean
    // ½(v₀ + v₁) falls short by as much: their mean is right to O(dt⁴), which keeps the
    // Coriolis and transport terms from feeding the unstable vertical channel.
    let v_c = (v_mid + (v0 + v1_pred) * c(0.5)) * c(0.5);
    let v1 = v0 + (f_mean + g - cross(&(coriolis + transport(&v_c)), &v_c)) * c(dt_s);

    // Position: trapezoid plus its end-point correction −dt²(a₁ − a₀)/12, with
    // a₁ − a₀ ≈ 2(ā − a₀): fourth-order for a velocity that turns at a constant rate.
    let a_mean = (v1 - v0) * c(1.0 / dt_s);
    let v_avg = (v0 + v1) * c(0.5) - (a_mean - a0) * c(dt_s / 6.0);
    let (dlat, dlon, dh) = mid.position_rates(&v_avg);
    let (s1, c1) = add_angle(s_mid, c_mid, c(dt_s) * dlat - d);
    st.lat_rad += c(dt_s) * dlat;
    st.sin_lat = s1;
    st.cos_lat = c1;
    st.inv_rn_h = mid.inv_rn_h;
    st.lon_rad += c(dt_s) * dlon;
    st.height_m += c(dt_s) * dh;
    st.vel_ned_mps = v1;
    st.q_nb = q1;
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
