//! Monte Carlo against the covariance companion: per axis and per source, and for
//! all sources together, the Monte Carlo variance at several times lies inside the χ²
//! confidence interval around the companion's predicted σ² — stationary and in the
//! coordinated turn; and the same check, fed a configuration with a √dt mistake in a noise
//! term (Gauss–Markov drive, white noise, rate random walk), fails.
//!
//! The check: for n runs with errors x_i on one axis and the companion's mean μ and variance
//! σ², S = Σ (x_i − μ)² / σ² ~ χ²(n) exactly when the errors are Gaussian with those
//! moments; the MC variance S σ²/n must lie in σ² [χ²_{a/2}(n), χ²_{1−a/2}(n)] / n. Axes
//! on which a source acts nonlinearly (the vertical of tilt and gyro sources, g δθ²/2, which a
//! linear companion predicts as ≈ 0) are left out and listed.
//!
//! The companion's noise magnitudes come from the table's parameters by the tests' own
//! reading of the conventions (`mc::independent_noise`), not from the library's conversion,
//! so a conversion mistake moves the Monte Carlo and not the prediction.
//!
//! α: ALPHA_COVARIANCE = 1.5e-4, split evenly over the verdicts below (per-source set, total,
//! turn), then over each one's (time, axis) comparisons (Bonferroni). The mis-scaled checks
//! use exactly the α of the corresponding pass check.

use inscoast::covariance::predict;
use inscoast::mutation::Defect;
use inscoast::stats::chi2_quantile;
use inscoast::{ModelConfig, Parameters, SensorNoise, Source, SourceSet};
use inscoast_verification::checks::{self, chi2_two_sided_p};
use inscoast_verification::mc::{config_with, independent_noise, monte_carlo};
use inscoast_verification::{ALPHA_COVARIANCE, Verdict};
use std::sync::Arc;

const RUNS: u64 = 1000;
/// Latitude and longitude are stored in radians: one ulp is 7e-10 m on the ground, so an
/// axis whose predicted σ is below 1e-6 m (e.g. the north error of a gyro scale factor at
/// rest, driven by Ω sin L × 1e-3) is resolution noise, not a test; such axes are listed.
const RESOLUTION_FLOOR_M: f64 = 1e-6;
const TIMES: [f64; 4] = [2.0, 5.0, 10.0, 20.0];
/// Verdict families sharing ALPHA_COVARIANCE: per-source, total, turn.
const FAMILIES: f64 = 3.0;

/// Sources checked one at a time: the study's six and the extensions, with magnitudes from
/// `checks::per_source_parameters` (scale factor and misalignment added here).
const SOURCES: [Source; 15] = [
    Source::InitPosition,
    Source::InitVelocity,
    Source::InitAttitude,
    Source::GyroGaussMarkov,
    Source::GyroWhite,
    Source::AccelGaussMarkov,
    Source::AccelWhite,
    Source::GyroTurnOn,
    Source::AccelTurnOn,
    Source::GyroRateRandomWalk,
    Source::AccelRateRandomWalk,
    Source::AccelScaleFactor,
    Source::AccelMisalignment,
    Source::GyroScaleFactor,
    Source::GyroMisalignment,
];

fn params() -> Parameters {
    let mut p = checks::per_source_parameters();
    p.accel_scale_sigma_ppm = 1000.0;
    p.accel_misalign_sigma_mrad = 1.0;
    p.gyro_scale_sigma_ppm = 1000.0;
    p.gyro_misalign_sigma_mrad = 1.0;
    p
}

/// Whether the vertical error of `source` is a linear function of its random draws.
fn vertical_is_linear(source: Source) -> bool {
    !matches!(
        source,
        Source::InitAttitude
            | Source::GyroGaussMarkov
            | Source::GyroWhite
            | Source::GyroTurnOn
            | Source::GyroRateRandomWalk
            | Source::GyroScaleFactor
            | Source::GyroMisalignment
            | Source::AccelMisalignment
    )
}

/// The detector: Monte Carlo of `mc_cfg` (runs 0..RUNS) against the companion of
/// `pred_cfg` for the sources in `sources` together, at `TIMES`, on `axes`; each comparison
/// two-sided at `alpha / comparisons`.
fn mc_vs_companion(
    mc_cfg: &Arc<ModelConfig>,
    pred_cfg: &ModelConfig,
    sources: SourceSet,
    axes: &[usize],
    label: &str,
    alpha: f64,
) -> Verdict {
    let mut v = Verdict::new(format!("Monte Carlo vs companion: {label}"));
    let pred = match predict(pred_cfg, &TIMES, sources) {
        Ok(p) => p,
        Err(e) => {
            v.check(false, format!("companion refused: {e}"));
            return v;
        }
    };
    let mc = monte_carlo(mc_cfg, 0, RUNS, &TIMES);
    let a = alpha / (TIMES.len() * axes.len()) as f64;
    let n = RUNS as f64;
    let (lo_q, hi_q) = (
        chi2_quantile(a / 2.0, n) / n,
        chi2_quantile(1.0 - a / 2.0, n) / n,
    );
    for (k, &t) in TIMES.iter().enumerate() {
        let m = &pred.total()[k];
        let mean = m.position_mean_m();
        for &axis in axes {
            let var = m.cov[(axis, axis)];
            if var.sqrt() < RESOLUTION_FLOOR_M {
                v.note(format!(
                    "t = {t:>4} s {}: predicted σ {:.1e} m below the {RESOLUTION_FLOOR_M:.0e} m resolution floor, not tested",
                    ["N", "E", "D"][axis],
                    var.sqrt()
                ));
                continue;
            }
            let x = mc.pos(k, axis);
            let s: f64 = x.iter().map(|e| (e - mean[axis]).powi(2)).sum::<f64>() / var;
            let p = chi2_two_sided_p(s, n);
            v.check(
                p >= a && var > 0.0,
                format!(
                    "t = {t:>4} s {}: σ_MC/σ_pred = {:.4} (χ² interval [{:.4}, {:.4}]), p = {p:.2e}, α = {a:.1e}",
                    ["N", "E", "D"][axis],
                    (s / n).sqrt(),
                    lo_q.sqrt(),
                    hi_q.sqrt()
                ),
            );
        }
    }
    v
}

fn source_axes(s: Source) -> Vec<usize> {
    if vertical_is_linear(s) {
        vec![0, 1, 2]
    } else {
        vec![0, 1]
    }
}

#[test]
fn monte_carlo_matches_the_companion_per_source_and_axis() {
    let p = params();
    let alpha = ALPHA_COVARIANCE / FAMILIES / SOURCES.len() as f64;
    let mut all = Verdict::new("per source");
    for s in SOURCES {
        let cfg = config_with(&p, &[s], Default::default(), Defect::None);
        all.merge(mc_vs_companion(
            &cfg,
            &independent_noise(&p, &cfg),
            SourceSet::of(&[s]),
            &source_axes(s),
            s.name(),
            alpha,
        ));
    }
    all.assert_passed();
}

/// Every source of `p` on, north and east against the companion (the vertical mixes in the
/// tilt sources' quadratic term), at the all-sources family's α.
fn all_sources_match_the_companion(p: &Parameters, what: &str) {
    let cfg = Arc::new(ModelConfig::new(p).expect("defaults"));
    mc_vs_companion(
        &cfg,
        &independent_noise(p, &cfg),
        SourceSet::ALL,
        &[0, 1],
        what,
        ALPHA_COVARIANCE / FAMILIES,
    )
    .assert_passed();
}

#[test]
fn monte_carlo_matches_the_companion_for_all_sources_together() {
    // The study's configuration, every source on: N and E (the vertical mixes in the tilt
    // sources' quadratic term).
    all_sources_match_the_companion(&Parameters::default(), "study, all sources");
}

#[test]
fn monte_carlo_matches_the_companion_in_the_coordinated_turn() {
    let p = Parameters {
        truth_trajectory: 1,
        ..Default::default()
    };
    all_sources_match_the_companion(&p, "coordinated turn, all sources");
}

/// A factor-√dt mistake in each kind of noise term, fed through the per-source check with
/// the companion of the correct configuration: the check fails.
#[test]
fn the_check_catches_a_sqrt_dt_mistake_in_any_noise_term() {
    let p = params();
    let alpha = ALPHA_COVARIANCE / FAMILIES / SOURCES.len() as f64;
    let tripped = |s: Source, good: &Arc<ModelConfig>, bad: &Arc<ModelConfig>, what: &str| {
        mc_vs_companion(
            bad,
            &independent_noise(&p, good),
            SourceSet::of(&[s]),
            &source_axes(s),
            &format!("{} {what}", s.name()),
            alpha,
        )
        .assert_tripped();
    };
    // The sensor noise of `s` in a copy of `good`, changed by `mistake`.
    let mistaken = |s: Source, good: &Arc<ModelConfig>, mistake: fn(&mut SensorNoise)| {
        let mut bad = (**good).clone();
        let gyro = matches!(s, Source::GyroWhite | Source::GyroRateRandomWalk);
        mistake(if gyro { &mut bad.gyro } else { &mut bad.accel });
        Arc::new(bad)
    };
    let good = |s: Source| config_with(&p, &[s], Default::default(), Defect::None);
    // Gauss–Markov drive without √dt: the seeded defect.
    for s in [Source::GyroGaussMarkov, Source::AccelGaussMarkov] {
        let bad = config_with(&p, &[s], Default::default(), Defect::MissingSqrtDt);
        tripped(s, &good(s), &bad, "without √dt");
    }
    // White noise given as a density but drawn per sample without 1/√dt.
    for s in [Source::GyroWhite, Source::AccelWhite] {
        let bad = mistaken(s, &good(s), |n| n.white_sigma_per_sample = n.white_density);
        tripped(s, &good(s), &bad, "σ = density");
    }
    // Rate random walk stepped without √dt.
    for s in [Source::GyroRateRandomWalk, Source::AccelRateRandomWalk] {
        let bad = mistaken(s, &good(s), |n| n.rrw_step_sigma = n.rrw_density);
        tripped(s, &good(s), &bad, "step without √dt");
    }
}

/// A convention mistake made consistently in the library's conversion — white noise read as
/// a density (σ per sample = value/√dt and density = value) — moves the Monte Carlo and the
/// companion fed from the same configuration together, so that comparison cannot see it (it
/// is printed, not asserted, so it spends no α); the companion fed by the independent
/// reading of the parameters catches it.
#[test]
fn a_consistent_conversion_mistake_is_caught_only_by_the_independent_path() {
    let p = params();
    let alpha = ALPHA_COVARIANCE / FAMILIES / SOURCES.len() as f64;
    let s = Source::AccelWhite;
    let good = config_with(&p, &[s], Default::default(), Defect::None);
    let mut bad = (*good).clone();
    bad.accel.white_density = p.accel_white_g * inscoast::earth::G0_MPS2;
    bad.accel.white_sigma_per_sample = bad.accel.white_density / bad.dt_s.sqrt();
    let bad = Arc::new(bad);
    let axes = source_axes(s);
    let shared = mc_vs_companion(&bad, &bad, SourceSet::of(&[s]), &axes, "shared path", alpha);
    println!("{shared}");
    mc_vs_companion(
        &bad,
        &independent_noise(&p, &bad),
        SourceSet::of(&[s]),
        &axes,
        "independent path",
        alpha,
    )
    .assert_tripped();
}
