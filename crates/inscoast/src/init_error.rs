//! Initial-value errors (Table 1): the INS starts from truth plus a position, velocity and
//! attitude error, drawn from their own streams. GNSS re-initialisation draws fresh ones.

use crate::attitude::{from_euler_rad, to_euler_rad};
use crate::config::ModelConfig;
use crate::earth::{meridian_radius_m, transverse_radius_m};
use crate::math;
use crate::mechanization::NavState;
use crate::rng::Streams;
use crate::source::Source;
use nalgebra::Vector3;

/// Moves `state` by a NED offset `d_ned_m` (m), converting to latitude/longitude/height.
pub fn offset_position(state: &mut NavState, d_ned_m: &Vector3<f64>) {
    let s = math::sin(state.lat_rad);
    let rn = meridian_radius_m(s) + state.height_m;
    let re = transverse_radius_m(s) + state.height_m;
    state.lat_rad += d_ned_m.x / rn;
    state.lon_rad += d_ned_m.y / (re * math::cos(state.lat_rad));
    state.height_m -= d_ned_m.z;
}

/// The INS initial state: `truth` plus errors from the active Table 1 sources.
pub fn initial_ins_state(truth: &NavState, cfg: &ModelConfig, streams: &mut Streams) -> NavState {
    let mut ins = *truth;
    if cfg.active(Source::InitPosition) {
        let d = cfg
            .init_pos_sigma_m
            .component_mul(&streams.normal3(Source::InitPosition));
        offset_position(&mut ins, &d);
    }
    if cfg.active(Source::InitVelocity) {
        ins.vel_ned_mps += cfg
            .init_vel_sigma_mps
            .component_mul(&streams.normal3(Source::InitVelocity));
    }
    if cfg.active(Source::InitAttitude) {
        // Roll, pitch and yaw each perturbed by its σ: Table 1's errors are errors of the
        // Euler angles the three-antenna attitude solution delivers.
        let d = cfg
            .init_att_sigma_rad
            .component_mul(&streams.normal3(Source::InitAttitude));
        let e = to_euler_rad(&truth.q_nb) + d;
        ins.q_nb = from_euler_rad(e.x, e.y, e.z);
    }
    ins
}
