//! Covariance companion: the linearised error-state model of the INS, propagated exactly
//! over each step. It predicts the mean and covariance of the navigation errors that the
//! nonlinear Monte Carlo ([`crate::Run`]) produces — per source and in total — and the
//! probability that the horizontal error exceeds an alert limit.
//!
//! # Error state (NED, SI units)
//! `[δr (3), δv (3), ε (3) | sensor blocks]`, with
//! - δr: position error north, east, down (m), exactly as [`crate::run::NavErrors::between`]
//!   defines it (latitude/longitude/height differences times the true radii);
//! - δv: velocity error (m/s);
//! - ε: attitude error, the small rotation with C_ins = (I + [ε×]) C_true, i.e.
//!   q_ins ⊗ q_true⁻¹ ≈ (1, ε/2). The outputs' roll/pitch/yaw errors are the Euler angles of
//!   that error rotation, equal to ε to first order whatever the true attitude;
//! - sensor blocks (three states each, body axes), only those of active sources: gyro and
//!   accelerometer Gauss–Markov bias; gyro and accelerometer random constant (turn-on bias,
//!   plus scale factor and misalignment folded in as the equivalent constant bias for the
//!   initial true angular rate / specific force, plus the deterministic bias as its mean);
//!   gyro and accelerometer rate random walk. White noise needs no state. The study
//!   configuration has 15 states.
//!
//! # Dynamics (derived for this code's mechanization; ω's and radii at the true point)
//! - δṙ_N = δv_N + (v_N δr_D − v_D δr_N)/(R_N+h), δṙ_D = δv_D, and δṙ_E = δv_E plus the
//!   corresponding v-terms (exact first-order derivatives of the lat/lon/height metric);
//! - δv̇ = −[f^n×] ε + C_b^n δf − (2ω_ie + ω_en) × δv − (2δω_ie + δω_en) × v + δg;
//! - ε̇ = −ω_in × ε + C_b^n δω − δω_in,
//!
//! with δω_ie from the latitude error, δω_en from δv and the position error, and δg the
//! gradient of the model's own gravity (vertical: +2g/R δr_D, the unstable height channel).
//! Note that the horizontal "−g/R δr" gravity terms of the ψ-angle formulation do not
//! appear: with ε measured against each mechanization's own local frame, the Schuler loop
//! closes through δω_en in the attitude equation instead (adding both would double ω_s²).
//! The linearisation is of the INS as configured (`cfg.terms`); the truth–INS model
//! mismatch of a reduced [`Terms`](crate::earth::Terms) and the seeded defects
//! (verification builds) are deliberately not modelled — the companion is the reference
//! they are detected against. (The noise σ come from `cfg`, so a `DoubledSigma`
//! configuration doubles them here too.)
//!
//! Sensor errors: δω, δf = sum of the bias states + white noise, in body axes, rotated by the
//! true C_b^n. Gauss–Markov ḃ = −b/τ + w with density `gm_density` (τ = ∞: F entry 0, a
//! random walk); white density `white_density` = σ_sample √dt; rate random walk density
//! `rrw_density`.
//!
//! # Discretisation
//! Exact for a constant F ([`discretise()`]): Φ = e^(F h), Q_d = ∫ e^(F s) Q_c e^(Fᵀ s) ds. For
//! a stationary truth F is constant and (Φ, Q_d) are computed once per step size. For a
//! moving truth F is re-evaluated each step at the step's mid-point (midpoint rule: second
//! order in the step, so the only approximation is F's variation within one IMU sample).
//! The folded scale-factor/misalignment bias is exact for a stationary truth and for the
//! level coordinated turn (constant body specific force and nearly constant body rate);
//! for an external truth whose body-axis rates/forces change it is the value for the
//! initial sample.
//!
//! # Limits of a first-order model
//! Horizontal errors, and the vertical error of position, velocity and accelerometer
//! sources, are first order and agree with the nonlinear model. The vertical error of
//! tilt-type sources (initial attitude, every gyro error) is not: tilts act across the
//! specific force, so their first-order vertical effect is tiny and the nonlinear model's
//! vertical error is dominated by the second-order term ½ g (ε_N² + ε_E²) of the specific
//! force projection — non-Gaussian, with a positive mean ¼ g t² (σ_roll² + σ_pitch²) for a
//! constant tilt. Measured at 20 s (initial attitude alone, study σ): vertical RMS 2.2 mm
//! here, 14 mm in the Monte Carlo, as the second-order form predicts. Both stay two orders
//! below the horizontal error (the study's geometric argument). A Monte Carlo check of
//! those sources' vertical axis against this companion is therefore expected to fail; check
//! their horizontal axes, and the vertical axis of the other sources.
//!
//! The white sampling noise of the Monte Carlo is held over each sample; its continuous
//! equivalent here differs in the position variance by O((dt/t)²) and the discrete
//! Gauss–Markov by O((dt/τ)²) — below 1e-3 for the study's numbers.
//!
//! # Layout
//! `model.rs` holds the state layout and F, Q; `companion.rs` the [`Companion`], which
//! propagates them; `prediction.rs` the outputs ([`NavMoments`]) and [`predict`];
//! `discretise.rs`, `exceedance.rs` and `shared.rs` the matrix exponential, the Gaussian
//! tail probabilities and the process-wide step memo; `transition.rs` the products with Φ,
//! in one fixed order (the same bits on every CPU).

mod companion;
mod discretise;
mod exceedance;
mod model;
mod prediction;
mod shared;
mod transition;

pub use companion::{Companion, CompanionStateError, HORIZON_S};
pub use discretise::discretise;
pub use exceedance::prob_outside_circle;
pub use model::{NAV_STATES, TruthPoint, midpoint};
pub use prediction::{NavMoments, Prediction, predict};
pub use shared::{MAX_BYTES as SHARED_MAX_BYTES, held_bytes as shared_held_bytes};

use companion::Persistent;

#[cfg(test)]
use {
    crate::config::{ModelConfig, Trajectory},
    crate::earth::{Local, OMEGA_IE_RPS, Terms},
    crate::source::{Source, SourceSet},
    model::{E, R, V, skew},
    nalgebra::{DMatrix, DVector},
    prediction::propagate_turn,
};

/// Switches on the sensor blocks the study leaves out (turn-on biases, rate random walks),
/// so that the companion carries all 27 states.
#[cfg(test)]
fn with_every_block(p: &mut model_description::Parameters) {
    p.gyro_turnon_sigma_dps = 0.01;
    p.accel_turnon_sigma_g = 1e-3;
    p.gyro_rrw_dps_per_rts = 1e-3;
    p.accel_rrw_g_per_rts = 1e-4;
}

#[cfg(test)]
mod tests;
