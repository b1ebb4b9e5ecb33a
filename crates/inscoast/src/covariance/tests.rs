//! Tests of the companion against the closed-form laws of PAPER.md ("Analytic short-term
//! growth"), exact Gauss–Markov variances, the Schuler forms, the nonlinear model itself
//! (deterministic errors through [`crate::run::Run`]) and its own consistency. One concern,
//! the companion's unit tests, in one file.
//!
//! Tolerances. Over 20 s at the study site the single-axis laws hold up to physics the
//! laws leave out: Schuler feedback, relative size (ω_s t)²/10 ≈ 6e-5 at 20 s
//! (ω_s² = g/R = 1.54e-6 s⁻²); the vertical gravity gradient, which the vertical laws below
//! include; and Earth-rate cross-coupling (Coriolis, −ω_ie × ε), which rotates errors
//! between axes at ≤ 2Ω sin φ = 1.1e-4 rad/s and so changes a per-axis variance at second
//! order, (Ω t)² ~ 1e-5. The short-term laws are therefore held to 1e-3 (the 0.1 % of the
//! verification issue) with an order of magnitude to spare; where the Schuler form is used
//! (no Earth-rate coupling at the equator, east channel) the check is 1e-8.

// Each test states its parameters as "the study's defaults, changed here": clearer than a
// struct literal with `..Default::default()` at the end.
#![allow(clippy::field_reassign_with_default)]

use super::*;
use crate::earth::{A_M, F as FLATTENING, G0_MPS2, M_RATIO, gravity_ellipsoid_mps2};
use crate::math;
use crate::run::Run;
use crate::sim::Simulation;
use model_description::Parameters;
use std::sync::Arc;

fn config(p: &Parameters, only: &[Source]) -> ModelConfig {
    ModelConfig::with_options(p, SourceSet::of(only), Terms::default()).unwrap()
}

/// The companion's moments of `cfg`'s active sources at `t_s` (stationary truth).
fn at(cfg: &ModelConfig, t_s: f64) -> NavMoments {
    predict(cfg, &[t_s], SourceSet::ALL).unwrap().total[0]
}

/// Local gravity magnitude g, and ω_v² = −∂g/∂h from TR8350.2 eq. 4-3 (independent of the
/// companion, which differentiates the gravity model numerically).
fn site(cfg: &ModelConfig) -> (f64, f64) {
    let here = Local::new(cfg.lat0_rad, cfg.height0_m, &Terms::default());
    let g = here.gravity_ned_mps2.norm();
    let s2 = here.sin_lat * here.sin_lat;
    let g0 = gravity_ellipsoid_mps2(here.sin_lat);
    let h = cfg.height0_m;
    let wv2 = 2.0 * g0 / A_M * (1.0 + FLATTENING + M_RATIO - 2.0 * FLATTENING * s2)
        - 6.0 * g0 * h / (A_M * A_M);
    (g, wv2)
}

/// σ(t) of one axis.
type Law1D = Box<dyn Fn(f64) -> f64>;

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// Both horizontal axes' predicted variance at `t_s` within 1e-3 of `expected_m2` (m²).
fn assert_horizontal_variance(m: &NavMoments, t_s: f64, expected_m2: f64) {
    let s = m.position_sigma_m();
    for axis in 0..2 {
        assert!(
            rel(s[axis].powi(2), expected_m2) < 1e-3,
            "t {t_s} axis {axis}: {} vs {expected_m2}",
            s[axis].powi(2)
        );
    }
}

const TIMES: [f64; 4] = [2.0, 5.0, 10.0, 20.0];

#[test]
fn the_study_configuration_has_fifteen_states_and_every_block_fits_twenty_seven() {
    let p = Parameters::default();
    let cfg = ModelConfig::new(&p).unwrap();
    assert_eq!(Companion::new(&cfg, SourceSet::ALL).state_dimension(), 15);
    assert_eq!(
        Companion::new(&cfg, SourceSet::of(&[Source::InitAttitude])).state_dimension(),
        9
    );
    let mut q = p.clone();
    q.gyro_turnon_sigma_dps = 0.01;
    q.accel_scale_sigma_ppm = 100.0;
    q.gyro_rrw_dps_per_rts = 1e-3;
    q.accel_rrw_g_per_rts = 1e-4;
    let cfg = ModelConfig::new(&q).unwrap();
    assert_eq!(Companion::new(&cfg, SourceSet::ALL).state_dimension(), 27);
    // Inactive (σ = 0) and excluded sources add nothing.
    let none = Companion::new(&cfg, SourceSet::NONE);
    assert_eq!(none.state_dimension(), 9);
    assert_eq!(none.covariance().abs().max(), 0.0);
}

#[test]
fn initial_position_stays_constant_horizontally_and_grows_as_cosh_vertically() {
    let p = Parameters::default();
    let cfg = config(&p, &[Source::InitPosition]);
    let (_, wv2) = site(&cfg);
    for t in TIMES {
        let s = at(&cfg, t).position_sigma_m();
        // Latitude error → Earth-rate error → tilt: ~2e-7 m at 20 s.
        assert!(rel(s.x, 0.5) < 1e-6 && rel(s.y, 0.5) < 1e-6, "t {t}: {s:?}");
        let d = 0.5 * math::cosh(wv2.sqrt() * t);
        assert!(rel(s.z, d) < 1e-5, "t {t}: {} vs {d}", s.z);
    }
}

#[test]
fn short_term_laws_of_the_paper_hold_per_source() {
    let mut p = Parameters::default();
    p.accel_turnon_sigma_g = 1e-3;
    p.gyro_turnon_sigma_dps = 1e-3;
    p.gyro_rrw_dps_per_rts = 1e-3;
    p.accel_rrw_g_per_rts = 1e-4;
    type Law = Box<dyn Fn(f64) -> [Option<f64>; 3]>;
    let base = ModelConfig::new(&p).unwrap();
    let (g, wv2) = site(&base);
    let wv = wv2.sqrt();
    let (sv_h, sv_v) = (p.init_vel_sigma_h_mps, p.init_vel_sigma_v_mps);
    let ba = 1e-3 * G0_MPS2;
    let bg = 1e-3f64.to_radians();
    let (roll, pitch) = (
        p.init_roll_sigma_deg.to_radians(),
        p.init_pitch_sigma_deg.to_radians(),
    );
    let na = base.accel.white_density;
    let ng = base.gyro.white_density;
    let kg = 1e-3f64.to_radians();
    let ka = 1e-4 * G0_MPS2;
    let cases: Vec<(Source, Law)> = vec![
        (
            Source::InitVelocity,
            Box::new(move |t| {
                [
                    Some(sv_h * t),
                    Some(sv_h * t),
                    Some(sv_v * math::sinh(wv * t) / wv),
                ]
            }),
        ),
        (
            Source::AccelTurnOn,
            Box::new(move |t| {
                let h = 0.5 * ba * t * t;
                [
                    Some(h),
                    Some(h),
                    Some(ba * (math::cosh(wv * t) - 1.0) / wv2),
                ]
            }),
        ),
        (
            // Pitch (about east) tilts the north channel, roll the east one.
            Source::InitAttitude,
            Box::new(move |t| {
                [
                    Some(0.5 * g * pitch * t * t),
                    Some(0.5 * g * roll * t * t),
                    None,
                ]
            }),
        ),
        (
            Source::GyroTurnOn,
            Box::new(move |t| {
                [
                    Some(g * bg * t.powi(3) / 6.0),
                    Some(g * bg * t.powi(3) / 6.0),
                    None,
                ]
            }),
        ),
        (
            Source::AccelWhite,
            Box::new(move |t| {
                let h = na * (t.powi(3) / 3.0).sqrt();
                // ∫₀ᵗ (sinh(ω s)/ω)² ds.
                let v = na * ((math::sinh(2.0 * wv * t) - 2.0 * wv * t) / (4.0 * wv2 * wv)).sqrt();
                [Some(h), Some(h), Some(v)]
            }),
        ),
        (
            Source::GyroWhite,
            Box::new(move |t| {
                let h = g * ng * (t.powi(5) / 20.0).sqrt();
                [Some(h), Some(h), None]
            }),
        ),
        (
            Source::GyroRateRandomWalk,
            Box::new(move |t| {
                let h = g * kg * (t.powi(7) / 252.0).sqrt();
                [Some(h), Some(h), None]
            }),
        ),
        (
            Source::AccelRateRandomWalk,
            Box::new(move |t| {
                let h = ka * (t.powi(5) / 20.0).sqrt();
                [Some(h), Some(h), None]
            }),
        ),
    ];
    for (source, law) in cases {
        let cfg = config(&p, &[source]);
        let pr = predict(&cfg, &TIMES, SourceSet::ALL).unwrap();
        for (k, &t) in TIMES.iter().enumerate() {
            let s = pr.total[k].position_sigma_m();
            for (axis, want) in law(t).into_iter().enumerate() {
                if let Some(want) = want {
                    let d = rel(s[axis], want);
                    assert!(
                        d < 1e-3,
                        "{} axis {axis} t {t}: {} vs {want} ({d:.1e})",
                        source.name(),
                        s[axis]
                    );
                }
            }
        }
    }
}

#[test]
fn tilt_and_gyro_errors_stay_two_orders_below_horizontally_in_the_vertical() {
    let p = Parameters::default();
    for s in [
        Source::InitAttitude,
        Source::GyroGaussMarkov,
        Source::GyroWhite,
    ] {
        let m = at(&config(&p, &[s]), 20.0);
        let sig = m.position_sigma_m();
        assert!(sig.z < 1e-2 * sig.x.min(sig.y), "{}: {sig:?}", s.name());
    }
}

/// ∫₀ᵗ ds₁ ∫₀ᵗ ds₂ k(s₁) k(s₂) R(s₁, s₂) by symmetry over the triangle s₂ < s₁ (where the
/// integrand is smooth), composite Simpson in both directions.
fn double_integral(t: f64, n: usize, k: impl Fn(f64) -> f64, r: impl Fn(f64, f64) -> f64) -> f64 {
    let simpson = |a: f64, b: f64, f: &dyn Fn(f64) -> f64| {
        let h = (b - a) / n as f64;
        let mut s = f(a) + f(b);
        for i in 1..n {
            s += f(a + i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
        }
        s * h / 3.0
    };
    let inner = |s1: f64| k(s1) * simpson(0.0, s1, &|s2| k(s2) * r(s1, s2));
    2.0 * simpson(0.0, t, &inner)
}

/// Autocovariance of a Gauss–Markov process of density q, time constant τ, started at 0.
fn gm_autocovariance(q2: f64, tau: f64) -> impl Fn(f64, f64) -> f64 {
    move |s1, s2| 0.5 * q2 * tau * (math::exp(-(s1 - s2).abs() / tau) - math::exp(-(s1 + s2) / tau))
}

/// Exact σ_r²(t) of r'' = b, ḃ = −b/τ + w (density q), b(0) = r(0) = r'(0) = 0.
fn accel_gm_variance(q2: f64, tau: f64, t: f64) -> f64 {
    let e1 = math::exp(-t / tau);
    let e2 = math::exp(-2.0 * t / tau);
    q2 * (tau.powi(2) * t.powi(3) / 3.0 - tau.powi(3) * t * t
        + tau.powi(4) * t
        + 0.5 * tau.powi(5) * (1.0 - e2)
        - 2.0 * tau.powi(4) * t * e1)
}

#[test]
fn accelerometer_gauss_markov_matches_its_exact_variance() {
    let p = Parameters::default();
    let cfg = config(&p, &[Source::AccelGaussMarkov]);
    let (tau, q2) = (cfg.accel.gm_tau_s, cfg.accel.gm_density.powi(2));
    let pr = predict(&cfg, &TIMES, SourceSet::ALL).unwrap();
    for (k, &t) in TIMES.iter().enumerate() {
        let exact = accel_gm_variance(q2, tau, t);
        // The closed form itself, against the autocovariance integrated by brute force.
        let brute = double_integral(t, 1000, |s| t - s, gm_autocovariance(q2, tau));
        assert!(
            rel(brute, exact) < 1e-6,
            "t {t}: closed form {exact} vs integral {brute}"
        );
        assert_horizontal_variance(&pr.total[k], t, exact);
    }
}

#[test]
fn gyro_gauss_markov_matches_the_integrated_autocovariance() {
    let p = Parameters::default();
    let cfg = config(&p, &[Source::GyroGaussMarkov]);
    let (g, _) = site(&cfg);
    let (tau, q2) = (cfg.gyro.gm_tau_s, cfg.gyro.gm_density.powi(2));
    let pr = predict(&cfg, &TIMES, SourceSet::ALL).unwrap();
    for (k, &t) in TIMES.iter().enumerate() {
        // r''' = g b: kernel g (t − s)²/2.
        let brute = double_integral(
            t,
            1000,
            |s| 0.5 * g * (t - s).powi(2),
            gm_autocovariance(q2, tau),
        );
        assert_horizontal_variance(&pr.total[k], t, brute);
    }
}

#[test]
fn gauss_markov_steady_start_and_infinite_tau() {
    // Steady start adds σ_ss² K(t)², K(t) = ∫₀ᵗ (t − s) e^(−s/τ) ds = τ t − τ² (1 − e^(−t/τ)).
    let mut p = Parameters::default();
    let zero = config(&p, &[Source::AccelGaussMarkov]);
    p.gm_start_steady = true;
    let steady = config(&p, &[Source::AccelGaussMarkov]);
    let tau = steady.accel.gm_tau_s;
    let ss2 = steady.accel.gm_steady_sigma.powi(2);
    for t in TIMES {
        let kt = tau * t + tau * tau * math::expm1(-t / tau);
        let extra = at(&steady, t).cov[(0, 0)] - at(&zero, t).cov[(0, 0)];
        assert!(
            rel(extra, ss2 * kt * kt) < 1e-3,
            "t {t}: {extra} vs {}",
            ss2 * kt * kt
        );
    }
    // τ = ∞ is a random walk of the bias: σ_r² = q² t⁵/20, not white noise.
    p.gm_start_steady = false;
    p.accel_gm_tau_s = f64::INFINITY;
    let rw = config(&p, &[Source::AccelGaussMarkov]);
    let q2 = rw.accel.gm_density.powi(2);
    for t in TIMES {
        let want = q2 * t.powi(5) / 20.0;
        assert!(rel(at(&rw, t).cov[(1, 1)], want) < 1e-3, "t {t}");
    }
    // And a steady start with no steady state is refused by the configuration.
    p.gm_start_steady = true;
    let e = ModelConfig::new(&p).expect_err("steady start with τ = ∞");
    assert_eq!(e.variable, "accel_gm_tau_s");
}

/// Schuler forms of PAPER.md, exactly: on the equator the east channel (east velocity,
/// roll, y accelerometer, x gyro) meets no Earth-rate attitude coupling, and with the INS's
/// Coriolis term off (exact for a stationary truth, where the INS's velocity is all error)
/// no vertical coupling either (2Ω δv_D, a 4Ω²/ω_s² = 1.4 % shift of ω² otherwise). What
/// is left is the pure Schuler loop with R = R_E + h: held to 1e-8 of the amplitude.
#[test]
fn schuler_forms_hold_exactly_on_the_equator_over_one_hour() {
    let mut p = Parameters::default();
    p.latitude_deg = 0.0;
    p.accel_turnon_sigma_g = 1e-4;
    p.gyro_turnon_sigma_dps = 1e-5;
    let base = ModelConfig::new(&p).unwrap();
    let here = Local::new(0.0, base.height0_m, &Terms::default());
    let (g, r) = (here.gravity_ned_mps2.norm(), here.r_e_m + base.height0_m);
    let w = (g / r).sqrt();
    let times = [60.0, 600.0, 1234.5, 2400.0, 3600.0];
    let (sv, roll) = (p.init_vel_sigma_h_mps, p.init_roll_sigma_deg.to_radians());
    let cases: [(Source, Law1D); 4] = [
        (
            Source::InitVelocity,
            Box::new(move |t| sv * math::sin(w * t) / w),
        ),
        (
            Source::InitAttitude,
            Box::new(move |t| g * roll * (1.0 - math::cos(w * t)) / (w * w)),
        ),
        (
            Source::AccelTurnOn,
            Box::new(move |t| 1e-4 * G0_MPS2 * (1.0 - math::cos(w * t)) / (w * w)),
        ),
        (
            Source::GyroTurnOn,
            Box::new(move |t| r * 1e-5f64.to_radians() * (t - math::sin(w * t) / w)),
        ),
    ];
    let no_coriolis = Terms {
        coriolis: false,
        ..Terms::default()
    };
    for (source, law) in cases {
        let cfg = ModelConfig::with_options(&p, SourceSet::of(&[source]), no_coriolis).unwrap();
        let mut c = Companion::new(&cfg, SourceSet::ALL);
        let pr: Vec<NavMoments> = times
            .iter()
            .scan(0.0, |t_prev, &t| {
                c.advance_invariant(t - *t_prev);
                *t_prev = t;
                Some(c.nav_moments())
            })
            .collect();
        let amplitude = times.iter().map(|&t| law(t).abs()).fold(0.0, f64::max);
        for (k, &t) in times.iter().enumerate() {
            let e = pr[k].position_sigma_m().y;
            let want = law(t).abs();
            assert!(
                (e - want).abs() < 1e-8 * amplitude,
                "{} t {t}: {e} vs {want}",
                source.name()
            );
        }
    }
}

/// At the study site over one hour the paper's Schuler form leaves out the Earth-rate
/// couplings (Coriolis, −ω_ie × ε: Foucault rotation, gyrocompass coupling of tilt and
/// azimuth), whose relative effect after t is second order, ~(Ω t)² (7 % at one hour). The
/// horizontal magnitude of a one-axis error (rotation-invariant, so Foucault's first-order
/// part cancels) is held to (Ω t)²/2 of the form's amplitude; it is measured at ≈ 0.3 (Ω t)².
/// That the companion is right there, not just close to the form, is checked against the
/// nonlinear model over the same hour (`..._over_one_hour_too`).
#[test]
fn schuler_forms_hold_for_the_horizontal_magnitude_at_the_study_site_over_one_hour() {
    let mut p = Parameters::default();
    p.init_roll_sigma_deg = 0.0;
    p.init_yaw_sigma_deg = 0.0;
    p.gyro_turnon_sigma_dps = 1e-5;
    let base = ModelConfig::new(&p).unwrap();
    let here = Local::new(base.lat0_rad, base.height0_m, &Terms::default());
    let g = here.gravity_ned_mps2.norm();
    let r = ((here.r_n_m + base.height0_m) * (here.r_e_m + base.height0_m)).sqrt();
    let w = (g / r).sqrt();
    let times = [300.0, 600.0, 1200.0, 1800.0, 2400.0, 3600.0];
    let bound = |t: f64, amplitude: f64| 0.5 * (OMEGA_IE_RPS * t).powi(2) * amplitude;
    // One-axis sources: north velocity only, pitch only, y-gyro only (north channel).
    let mut pv = p.clone();
    pv.init_vel_sigma_v_mps = 0.0;
    let pitch = p.init_pitch_sigma_deg.to_radians();
    let cases: [(Source, Law1D); 2] = [
        (
            Source::InitAttitude,
            Box::new(move |t| g * pitch * (1.0 - math::cos(w * t)) / (w * w)),
        ),
        (
            Source::GyroTurnOn,
            Box::new(move |t| r * 1e-5f64.to_radians() * (t - math::sin(w * t) / w)),
        ),
    ];
    for (source, law) in cases {
        let cfg = config(&p, &[source]);
        let mut c = Companion::new(&cfg, SourceSet::ALL);
        // Keep one axis of the source: pitch (ε_E) or the body-y gyro.
        let keep = if source == Source::InitAttitude {
            E + 1
        } else {
            10
        };
        let v = c.s.p[(keep, keep)];
        c.s.p.fill(0.0);
        c.s.p[(keep, keep)] = v;
        let mut t_prev = 0.0;
        for &t in &times {
            c.advance_invariant(t - t_prev);
            t_prev = t;
            let h = c.nav_moments().horizontal_rms_m();
            let want = law(t).abs();
            let amplitude = (0..=100)
                .map(|i| law(t * i as f64 / 100.0).abs())
                .fold(0.0, f64::max);
            assert!(
                (h - want).abs() < bound(t, amplitude),
                "{} t {t}: {h} vs {want}",
                source.name()
            );
        }
    }
    // Initial north velocity alone.
    let cfg = config(&pv, &[Source::InitVelocity]);
    let mut c = Companion::new(&cfg, SourceSet::ALL);
    c.s.p[(V + 1, V + 1)] = 0.0;
    for (i, &t) in times.iter().enumerate() {
        c.advance_invariant(t - if i == 0 { 0.0 } else { times[i - 1] });
        let want = (pv.init_vel_sigma_h_mps * math::sin(w * t) / w).abs();
        let amplitude = pv.init_vel_sigma_h_mps / w;
        let h = c.nav_moments().horizontal_rms_m();
        assert!(
            (h - want).abs() < bound(t, amplitude),
            "velocity t {t}: {h} vs {want}"
        );
    }
}

/// The nonlinear model's error for deterministic constant biases against the companion's
/// mean, stationary (20 s and one hour) and in the coordinated turn (20 s). Tolerance: the
/// neglected second-order terms are ~ the error's relative size (ε ~ 1e-4 rad, δr/R ~ 1e-6),
/// so 1e-3 of the error plus the integrator's own floor (1e-6 m).
#[test]
fn the_mean_follows_the_nonlinear_model_for_constant_biases() {
    let mut p = Parameters::default();
    let set = |p: &mut Parameters, g: f64, a: f64| {
        (p.gyro_bias_x_dps, p.gyro_bias_y_dps, p.gyro_bias_z_dps) = (g, -0.5 * g, 2.0 * g);
        (p.accel_bias_x_g, p.accel_bias_y_g, p.accel_bias_z_g) = (-a, 2.0 * a, 0.5 * a);
    };
    let only = [Source::GyroConstBias, Source::AccelConstBias];
    // Over an hour the (unstable) vertical channel amplifies everything by e^(ω_v t) ≈ 500:
    // tiny biases there keep the second-order terms below the tolerance.
    for (trajectory, g, a, t) in [
        (0, 1e-3, 1e-4, 20.0),
        (0, 1e-7, 1e-8, 3600.0),
        (1, 1e-3, 1e-4, 20.0),
    ] {
        set(&mut p, g, a);
        p.truth_trajectory = trajectory;
        let cfg = Arc::new(config(&p, &only));
        let mut run = Run::new(cfg.clone(), 0);
        run.step_n((t / cfg.dt_s).round() as u64);
        let nonlinear = run.errors();
        let m = at_any(&cfg, t);
        let (lin, nl) = (m.position_mean_m(), nonlinear.pos_ned_m);
        let tol = 1e-3 * nl.norm() + 1e-6;
        assert!(
            (lin - nl).norm() < tol,
            "trajectory {trajectory}, t {t}: {lin:?} vs {nl:?}"
        );
        let (lv, nv) = (m.velocity_mean_mps(), nonlinear.vel_ned_mps);
        assert!(
            (lv - nv).norm() < 1e-3 * nv.norm() + 1e-7,
            "velocity {lv:?} vs {nv:?}"
        );
        let (la, na) = (m.attitude_mean_rad(), nonlinear.att_rpy_rad);
        assert!(
            (la - na).norm() < 1e-3 * na.norm() + 1e-9,
            "attitude {la:?} vs {na:?}"
        );
        assert_eq!(
            m.cov.abs().max(),
            0.0,
            "deterministic sources have no covariance"
        );
    }
}

/// The companion's moments at `t_s` along `cfg`'s built-in trajectory.
fn at_any(cfg: &ModelConfig, t_s: f64) -> NavMoments {
    predict(cfg, &[t_s], SourceSet::ALL).unwrap().total[0]
}

/// Linear response: drawn initial velocity and attitude errors of a few runs, mapped through
/// the companion's Φ (as a mean), against the nonlinear runs. Errors scaled down so that the
/// second-order terms (relative ~ε) stay below the 1e-3 tolerance.
#[test]
fn the_transition_matrix_follows_the_nonlinear_model_for_initial_errors_over_one_hour_too() {
    // Over the hour the errors are made 100× smaller again (the vertical channel grows
    // e^(ω_v t) ≈ 500-fold and would otherwise bring second-order terms to the 1e-3 level).
    for (trajectory, scale, t) in [(0, 1.0, 20.0), (1, 1.0, 20.0), (0, 0.01, 3600.0)] {
        let mut p = Parameters::default();
        p.init_vel_sigma_h_mps = 0.01 * scale;
        p.init_vel_sigma_v_mps = 0.01 * scale;
        p.init_roll_sigma_deg = 0.01 * scale;
        p.init_pitch_sigma_deg = 0.015 * scale;
        p.init_yaw_sigma_deg = 0.02 * scale;
        p.truth_trajectory = trajectory;
        let cfg = Arc::new(config(&p, &[Source::InitVelocity, Source::InitAttitude]));
        for run_index in 0..3 {
            let mut run = Run::new(cfg.clone(), run_index);
            let e0 = run.errors();
            let q_err = run.ins().q_nb * run.truth().state().q_nb.inverse();
            let mut c = Companion::new(&cfg, SourceSet::NONE);
            c.s.mean.fixed_rows_mut::<3>(V).copy_from(&e0.vel_ned_mps);
            c.s.mean
                .fixed_rows_mut::<3>(E)
                .copy_from(&crate::attitude::scaled_axis_rad(&q_err));
            run.step_n((t / cfg.dt_s).round() as u64);
            if trajectory == 0 {
                c.advance_invariant(t);
            } else {
                let Trajectory::CoordinatedTurn {
                    speed_mps,
                    rate_rps,
                    heading0_rad,
                } = cfg.trajectory
                else {
                    unreachable!()
                };
                let mut turn =
                    crate::truth::CoordinatedTurn::new(&cfg, speed_mps, rate_rps, heading0_rad);
                propagate_turn(&mut turn, std::slice::from_mut(&mut c), t, cfg.dt_s);
            }
            let nl = run.errors().pos_ned_m;
            let lin = c.nav_moments().position_mean_m();
            assert!(
                (lin - nl).norm() < 1e-3 * nl.norm() + 1e-6,
                "trajectory {trajectory} run {run_index}: {lin:?} vs {nl:?}"
            );
        }
    }
}

#[test]
fn one_long_step_equals_many_short_ones() {
    let mut p = Parameters::default();
    p.gyro_bias_x_dps = 1e-3;
    p.accel_turnon_sigma_g = 1e-3;
    p.gyro_rrw_dps_per_rts = 1e-3;
    let cfg = ModelConfig::new(&p).unwrap();
    let mut one = Companion::new(&cfg, SourceSet::ALL);
    let mut many = one.clone();
    let (truth, f) = (one.s.last.state, one.s.last.f_n_mps2);
    one.propagate(1.0, &truth, &f);
    for _ in 0..100 {
        many.propagate(0.01, &truth, &f);
    }
    let (a, b) = (one.covariance(), many.covariance());
    for i in 0..a.nrows() {
        for j in 0..a.ncols() {
            let scale = (a[(i, i)] * a[(j, j)]).sqrt();
            assert!(
                (a[(i, j)] - b[(i, j)]).abs() <= 1e-9 * scale,
                "P[{i},{j}] {} vs {}",
                a[(i, j)],
                b[(i, j)]
            );
        }
    }
    for (x, y) in one.mean().iter().zip(many.mean().iter()) {
        assert!((x - y).abs() <= 1e-9 * y.abs() + 1e-300, "mean {x} vs {y}");
    }
    assert!(rel(one.time_s(), many.time_s()) < 1e-12);
}

#[test]
fn the_total_is_the_sum_of_the_sources_and_equals_one_combined_companion() {
    let mut p = Parameters::default();
    p.accel_bias_y_g = 2e-4;
    p.gyro_turnon_sigma_dps = 1e-3;
    for trajectory in [0, 1] {
        p.truth_trajectory = trajectory;
        let cfg = ModelConfig::new(&p).unwrap();
        let times = [3.0, 20.0];
        let pr = predict(&cfg, &times, SourceSet::ALL).unwrap();
        assert_eq!(pr.sources.len(), 9);
        let mut all = vec![Companion::new(&cfg, SourceSet::ALL)];
        if let Trajectory::CoordinatedTurn {
            speed_mps,
            rate_rps,
            heading0_rad,
        } = cfg.trajectory
        {
            let mut turn =
                crate::truth::CoordinatedTurn::new(&cfg, speed_mps, rate_rps, heading0_rad);
            propagate_turn(&mut turn, &mut all, 20.0, cfg.dt_s);
        } else {
            all[0].advance_invariant(20.0);
        }
        let (sum, joint) = (pr.total[1], all[0].nav_moments());
        for i in 0..9 {
            for j in 0..9 {
                let scale = (joint.cov[(i, i)] * joint.cov[(j, j)]).sqrt();
                assert!(
                    (sum.cov[(i, j)] - joint.cov[(i, j)]).abs() <= 1e-9 * scale,
                    "[{i},{j}]"
                );
            }
            assert!((sum.mean[i] - joint.mean[i]).abs() <= 1e-9 * joint.mean.norm() + 1e-300);
        }
        let parts: f64 = pr
            .per_source
            .iter()
            .map(|s| s[1].horizontal_rms_m().powi(2))
            .sum();
        assert!(rel(parts.sqrt(), sum.horizontal_rms_m()) < 1e-12);
        assert!(
            pr.source(Source::AccelConstBias).is_some() && pr.source(Source::GyroWhite).is_some()
        );
        assert!(pr.source(Source::GyroScaleFactor).is_none());
    }
}

#[test]
fn reset_restores_the_navigation_block_and_keeps_the_sensor_block() {
    let mut p = Parameters::default();
    p.accel_bias_x_g = 1e-3;
    let cfg = ModelConfig::new(&p).unwrap();
    let fresh = Companion::new(&cfg, SourceSet::ALL);
    let mut c = fresh.clone();
    c.advance_invariant(10.0);
    let before = c.covariance().clone();
    let mean_before = c.mean().clone();
    c.reset_navigation();
    let n = c.state_dimension();
    for i in 0..n {
        for j in 0..n {
            let want = match (i < NAV_STATES, j < NAV_STATES) {
                (true, true) => fresh.covariance()[(i, j)],
                (false, false) => before[(i, j)],
                _ => 0.0,
            };
            assert_eq!(c.covariance()[(i, j)], want, "[{i},{j}]");
        }
        let want = if i < NAV_STATES { 0.0 } else { mean_before[i] };
        assert_eq!(c.mean()[i], want);
    }
    assert_eq!(c.time_s(), 10.0);
    assert!(c.mean().iter().skip(NAV_STATES).any(|&x| x != 0.0));
}

#[test]
fn saved_state_round_trips_and_a_malformed_one_is_refused() {
    let cfg = ModelConfig::new(&Parameters::default()).unwrap();
    let mut c = Companion::new(&cfg, SourceSet::ALL);
    let (truth, f) = (c.s.last.state, c.s.last.f_n_mps2);
    for _ in 0..50 {
        c.propagate(cfg.dt_s, &truth, &f);
    }
    let json = serde_json::to_string(&c).unwrap();
    let mut back: Companion = serde_json::from_str(&json).unwrap();
    assert_eq!(back, c);
    for _ in 0..50 {
        c.propagate(cfg.dt_s, &truth, &f);
        back.propagate(cfg.dt_s, &truth, &f);
    }
    assert_eq!(
        back.covariance(),
        c.covariance(),
        "bit-identical after restore"
    );
    // A well-formed blob whose matrices do not fit the layout is refused, not trusted.
    let mut bad = c.s.clone();
    bad.mean = DVector::zeros(3);
    let e = serde_json::from_str::<Companion>(&serde_json::to_string(&bad).unwrap())
        .expect_err("shape");
    assert!(e.to_string().contains("do not fit"), "{e}");
    let blob = serde_json::to_string(&c.s).unwrap();
    let bad = blob.replacen("\"gyro_rrw\":false", "\"gyro_rrw\":true", 1);
    assert_ne!(bad, blob, "the blob switches the rate-random-walk block on");
    assert!(serde_json::from_str::<Companion>(&bad).is_err());
}

#[test]
fn the_simulation_reports_the_companion_sigma_and_exceedance() {
    let p = Parameters::default();
    let mut sim = Simulation::new(&p).unwrap();
    sim.advance_to(20.0).unwrap();
    let out = sim.outputs();
    let cfg = ModelConfig::new(&p).unwrap();
    let want = at(&cfg, 20.0);
    assert!(
        rel(out.sigma_h_m, want.horizontal_rms_m()) < 1e-6,
        "{} vs {}",
        out.sigma_h_m,
        want.horizontal_rms_m()
    );
    assert!(rel(out.sigma_v_m, want.position_sigma_m().z) < 1e-6);
    let ph = want.prob_horizontal_exceeds(p.hal_m);
    assert!(
        rel(out.p_hal_exceeded, ph) < 1e-6,
        "{} vs {ph}",
        out.p_hal_exceeded
    );
    assert!(out.sigma_h_m > 1.0 && out.sigma_h_m < 100.0);
}

/// In the turn the simulation feeds the companion the truth mechanization's states, F held
/// at each grid interval's middle (3° of heading per interval), `predict` the generator's
/// exact mid-points of every IMU sample: two second-order routes to the same σ, which must
/// agree far below the 1e-3 of the checks (measured: 9.4e-5 at 20 s).
#[test]
fn the_simulation_and_predict_agree_in_the_turn() {
    let mut p = Parameters::default();
    p.truth_trajectory = 1;
    let mut sim = Simulation::new(&p).unwrap();
    sim.advance_to(20.0).unwrap();
    let out = sim.outputs();
    let want = at_any(&ModelConfig::new(&p).unwrap(), 20.0);
    let d = rel(out.sigma_h_m, want.horizontal_rms_m());
    assert!(
        d < 2e-4,
        "{} vs {} ({d:.1e})",
        out.sigma_h_m,
        want.horizontal_rms_m()
    );
    // And the turn is not the stationary answer (the moving F matters).
    let still = at(&ModelConfig::new(&Parameters::default()).unwrap(), 20.0);
    assert!(rel(out.sigma_h_m, still.horizontal_rms_m()) > 1e-3);
}

#[test]
fn gnss_reinitialisation_resets_the_simulation_companion() {
    let p = Parameters::default();
    let mut sim = Simulation::new(&p).unwrap();
    let mut i = model_description::Inputs::default();
    i.gnss_available = true;
    sim.set_inputs(&i);
    sim.advance_to(5.0).unwrap();
    sim.advance_to(10.0).unwrap();
    i.gnss_available = false;
    sim.set_inputs(&i);
    sim.advance_to(20.0).unwrap();
    // 10 s of coasting after a reset: smaller than 20 s from the start, larger than at 0.
    let cfg = ModelConfig::new(&p).unwrap();
    let s = sim.outputs().sigma_h_m;
    assert!(
        s < at(&cfg, 20.0).horizontal_rms_m() && s > at(&cfg, 0.0).horizontal_rms_m(),
        "{s}"
    );
    // The sensor errors kept running: larger than a fresh start coasting 10 s.
    assert!(s > at(&cfg, 10.0).horizontal_rms_m(), "{s}");
}

#[test]
fn bad_requests_are_refused_with_the_variable_named() {
    let cfg = ModelConfig::new(&Parameters::default()).unwrap();
    let e = predict(&cfg, &[1.0, 0.5], SourceSet::ALL).unwrap_err();
    assert_eq!(e.variable, "times_s[1]");
    let e = predict(&cfg, &[f64::NAN], SourceSet::ALL).unwrap_err();
    assert_eq!(e.variable, "times_s[0]");
    let mut p = Parameters::default();
    p.truth_from_inputs = true;
    let e = predict(&ModelConfig::new(&p).unwrap(), &[1.0], SourceSet::ALL).unwrap_err();
    assert_eq!(e.variable, "truth_from_inputs");
    // Nothing active: zero error, zero probability of exceeding any positive limit.
    let pr = predict(&cfg, &[0.0, 20.0], SourceSet::NONE).unwrap();
    assert!(pr.sources.is_empty());
    assert_eq!(pr.total[1].horizontal_rms_m(), 0.0);
    assert_eq!(pr.total[1].prob_horizontal_exceeds(1.0), 0.0);
    // A non-positive step propagates nothing.
    let mut c = Companion::new(&cfg, SourceSet::ALL);
    let (t, f) = (c.s.last.state, c.s.last.f_n_mps2);
    c.propagate(-1.0, &t, &f);
    c.propagate(f64::NAN, &t, &f);
    assert_eq!(c.time_s(), 0.0);
}

#[test]
fn non_level_attitude_maps_euler_errors_into_epsilon() {
    // In the turn (roll ≠ 0, heading ≠ 0) the initial ε covariance is J diag(σ²) Jᵀ; its
    // trace is not the Euler variances' sum, but the yaw σ maps to ε_D exactly.
    let mut p = Parameters::default();
    p.truth_trajectory = 1;
    p.turn_heading_deg = 40.0;
    p.init_roll_sigma_deg = 0.0;
    p.init_pitch_sigma_deg = 0.0;
    let cfg = ModelConfig::new(&p).unwrap();
    let c = Companion::new(&cfg, SourceSet::of(&[Source::InitAttitude]));
    let s = c.nav_moments().attitude_sigma_rad();
    assert!(rel(s.z, p.init_yaw_sigma_deg.to_radians()) < 1e-12 && s.x == 0.0 && s.y == 0.0);
    // A roll error at heading 40°: ε = R_z(ψ) R_y(θ) e_x dφ, split between north and east.
    p.init_roll_sigma_deg = 0.1;
    p.init_yaw_sigma_deg = 0.0;
    let cfg = ModelConfig::new(&p).unwrap();
    let s = Companion::new(&cfg, SourceSet::of(&[Source::InitAttitude]))
        .nav_moments()
        .attitude_sigma_rad();
    let r = 0.1f64.to_radians();
    let h = 40f64.to_radians();
    assert!(
        rel(s.x, r * math::cos(h)) < 1e-12 && rel(s.y, r * math::sin(h)) < 1e-12,
        "{s:?}"
    );
}

/// The nonlinear comparisons above have power: the same check with a plausibly mis-derived
/// F (each a classic slip) fails, while the companion's own F passes. One hour, stationary,
/// initial velocity and attitude errors, Φ = e^(F t) applied to the run's initial error.
#[test]
fn the_nonlinear_check_rejects_plausible_derivation_mistakes() {
    let mut p = Parameters::default();
    for x in [&mut p.init_vel_sigma_h_mps, &mut p.init_vel_sigma_v_mps] {
        *x *= 0.01;
    }
    for x in [
        &mut p.init_roll_sigma_deg,
        &mut p.init_pitch_sigma_deg,
        &mut p.init_yaw_sigma_deg,
    ] {
        *x *= 0.001;
    }
    let cfg = Arc::new(config(&p, &[Source::InitVelocity, Source::InitAttitude]));
    let t = 3600.0;
    let mut run = Run::new(cfg.clone(), 7);
    let e0 = run.errors();
    let q_err = run.ins().q_nb * run.truth().state().q_nb.inverse();
    let mut x0 = DVector::zeros(NAV_STATES);
    x0.fixed_rows_mut::<3>(V).copy_from(&e0.vel_ned_mps);
    x0.fixed_rows_mut::<3>(E)
        .copy_from(&crate::attitude::scaled_axis_rad(&q_err));
    run.step_n((t / cfg.dt_s).round() as u64);
    let nl = run.errors().pos_ned_m.fixed_rows::<2>(0).into_owned();
    let c = Companion::new(&cfg, SourceSet::NONE);
    let f0 = c.s.model.dynamics(&c.s.last);
    let here = Local::new(cfg.lat0_rad, cfg.height0_m, &Terms::default());
    let (g, rn) = (here.gravity_ned_mps2.z, here.r_n_m + cfg.height0_m);
    let w_ie = here.earth_rate_ned_rps;
    let agrees = |f: &DMatrix<f64>| {
        let (phi, _) = discretise(f, &DMatrix::zeros(NAV_STATES, NAV_STATES), t);
        let lin = (&phi * &x0).fixed_rows::<2>(0).into_owned();
        (lin - nl).norm() < 1e-3 * nl.norm() + 1e-6
    };
    assert!(agrees(&f0), "the companion's own F must pass");
    type Mutation = (&'static str, Box<dyn Fn(&mut DMatrix<f64>)>);
    let mutations: [Mutation; 5] = [
        (
            // ψ-angle gravity terms added to the φ-angle model: ω_s² doubled.
            "horizontal gravity gradient −g/R δr",
            Box::new(move |f| {
                f[(V, R)] -= g / rn;
                f[(V + 1, R + 1)] -= g / rn;
            }),
        ),
        (
            "−[f×] with the wrong sign",
            Box::new(|f| f.view_mut((V, E), (3, 3)).neg_mut()),
        ),
        (
            "Coriolis sign",
            Box::new(move |f| {
                // −[(2ω_ie)×] becomes +[(2ω_ie)×].
                let d = 4.0 * skew(&w_ie);
                let mut b = f.view_mut((V, V), (3, 3));
                b += d;
            }),
        ),
        (
            "transport rate missing from the attitude equation",
            Box::new(|f| f.view_mut((E, V), (3, 3)).fill(0.0)),
        ),
        (
            "attitude equation with +ω_in × ε",
            Box::new(|f| f.view_mut((E, E), (3, 3)).neg_mut()),
        ),
    ];
    for (name, mutate) in mutations {
        let mut f = f0.clone();
        mutate(&mut f);
        assert!(!agrees(&f), "mutation not detected: {name}");
    }
}
