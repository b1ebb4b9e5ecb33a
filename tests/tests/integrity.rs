//! The integrity estimator (importance sampling of the full model) against independent
//! references:
//! 1. plain Monte Carlo of 10⁵ runs where it is affordable (P_by of 40 m by 20 s and of
//!    15.3 m by 14 s, study configuration, P ≈ 1e-3);
//! 2. the covariance companion's exact 2-D Gaussian probability in the linear regime
//!    (horizontal error at 20 s, study sources) at P = 1e-3, 1e-5, 1e-7 and 1e-9;
//! 3. a closed form — initial position alone, whose horizontal error is the initial offset,
//!    P(|d| > L) = exp(−L²/2σ²) — over many seeds: no bias, stated standard errors of the
//!    right size, 95 % intervals that cover;
//! 4. the likelihood ratios' mean 1 under the proposal (E_q[p/q] = ∫p = 1);
//! 5. the second-order VPL bounds the full model's down error at its risk (plain Monte
//!    Carlo: 20 000 runs of 30 s, risk 1e-3, one-sided binomial test of P ≤ 1e-3).
//!
//! α: ALPHA_INTEGRITY = 5e-5, split over the 13 comparisons below (Bonferroni, 5e-5/13 ≈
//! 3.8e-6 each, z = 4.6): 2 in (1), 4 in (2), 3 in (3), 3 in (4), 1 in (5). Intervals are
//! normal-theory (p̂ ± z·se); the estimators are means of bounded weights (w ≤ 1/α₀ = 10) over
//! thousands of runs, so the CLT holds at these sizes.
//!
//! Power against named defects: (2) at 1e-9 detects a 2 % error in the model's σ (it moves
//! P by ≈ β²·2 % ≈ 70 %) or a likelihood ratio that drops one source's draws; (3) detects a
//! 2 % bias of the weights, a standard error off by a factor √2 either way (coverage falls
//! below 84 % or rises above 99.5 %); (4) detects a wrong sign or a missing ½|μ|² term in
//! the ratio (weights off by factors e^(β²)); (5) rejects a VPL whose true risk is 3e-3
//! with probability 0.98 and the linear companion's VPL (true risk ≈ 2e-2, the defect the
//! second-order term repairs) with certainty — the test shows that too.

use inscoast::campaign::Axis;
use inscoast::covariance::predict;
use inscoast::integrity::{
    Event, IsSpec, Linearisation, MixtureOptions, Proposal, ProposalOptions, RunSet,
    estimate_limits, run_set,
};
use inscoast::{ModelConfig, Parameters, Source, SourceSet};
use inscoast_verification::{ALPHA_INTEGRITY, Verdict};
use statrs::distribution::{ContinuousCDF, Normal};
use std::sync::Arc;

const COMPARISONS: f64 = 13.0;

fn z() -> f64 {
    Normal::standard().inverse_cdf(1.0 - ALPHA_INTEGRITY / COMPARISONS / 2.0)
}

fn study() -> Arc<ModelConfig> {
    Arc::new(ModelConfig::new(&Parameters::default()).unwrap())
}

/// A run set of `runs` runs for the horizontal limit `limit_m` at the one time `t_s`, under
/// the mixture of 16 directions and a defensive share of 0.1 aimed at the linearisation's
/// last sample.
fn horizontal_run_set(
    cfg: &Arc<ModelConfig>,
    lin: &Linearisation,
    limit_m: f64,
    runs: u64,
    t_s: f64,
) -> RunSet {
    let prop = Arc::new(
        Proposal::new(
            lin,
            Axis::Horizontal,
            limit_m,
            &ProposalOptions {
                directions: 16,
                defensive: 0.1,
                crossing_samples: vec![lin.samples],
            },
        )
        .unwrap(),
    );
    run_set(
        cfg,
        &IsSpec {
            runs,
            times_s: vec![t_s],
            horizontal_limits_m: vec![limit_m],
            vertical_limits_m: vec![],
        },
        Some(&prop),
        &|_| {},
    )
    .unwrap()
}

fn every_second(t_end: u32) -> Vec<f64> {
    (1..=t_end).map(f64::from).collect()
}

#[test]
fn is_agrees_with_plain_monte_carlo_where_it_is_affordable() {
    let cfg = study();
    let z = z();
    let times = every_second(20);
    let plain = run_set(
        &cfg,
        &IsSpec {
            runs: 100_000,
            times_s: times.clone(),
            horizontal_limits_m: vec![15.3, 40.0],
            vertical_limits_m: vec![],
        },
        None,
        &|_| {},
    )
    .unwrap();
    let lin = Linearisation::new(&cfg, 2000).unwrap();
    let is = estimate_limits(
        &cfg,
        &lin,
        &IsSpec {
            runs: 4000,
            times_s: times,
            horizontal_limits_m: vec![15.3, 40.0],
            vertical_limits_m: vec![],
        },
        &MixtureOptions::default(),
        &|_| {},
    )
    .unwrap();
    let mut v = Verdict::new(format!(
        "IS vs 1e5 plain runs, P_by, |Δ| ≤ {z:.2}·√(se_IS² + se_MC²)"
    ));
    for (li, (limit, t)) in [(15.3, 14.0), (40.0, 20.0)].into_iter().enumerate() {
        let pick = |s: &[inscoast::integrity::Estimate]| {
            *s.iter().find(|e| (e.time_s - t).abs() < 1e-9).unwrap()
        };
        let mc = pick(&plain.series(Axis::Horizontal, limit, Event::By));
        let e = pick(&is[li].set.series(Axis::Horizontal, limit, Event::By));
        let tol = z * (e.se.powi(2) + mc.se.powi(2)).sqrt();
        v.check(
            (e.p - mc.p).abs() <= tol,
            format!(
                "{limit} m by {t} s: IS {:.4e} (rel se {:.3}, ESS {:.0}) vs MC {:.4e} ({} hits), tol {tol:.2e}",
                e.p,
                e.rel_se().unwrap_or(f64::NAN),
                e.ess,
                mc.p,
                mc.hits
            ),
        );
        // Enough data for the comparison to mean something.
        assert!(mc.hits >= 20 && e.ess >= 100.0, "{v}");
    }
    v.assert_passed();
}

/// The limit (m) at which the companion's P(horizontal error > L) at `t` is `p`.
fn companion_limit(cfg: &ModelConfig, t: f64, p: f64) -> f64 {
    let m = predict(cfg, &[t], SourceSet::ALL).unwrap().total()[0];
    let (mut lo, mut hi) = (1.0, 500.0);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if m.prob_horizontal_exceeds(mid) > p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[test]
fn is_agrees_with_the_companion_in_the_linear_regime_down_to_1e9() {
    // The companion's σ differ from the full model's by the held-vs-continuous white noise
    // and the first-order linearisation: 0.12 % in variance at 20 s, which moves P at
    // β ≈ 6 by ≈ β²·0.06 % ≈ 2 %. MODEL_TOL bounds that difference (stated, not statistical).
    const MODEL_TOL: f64 = 0.05;
    let cfg = study();
    let z = z();
    let k = 2000;
    let lin = Linearisation::new(&cfg, k).unwrap();
    let mut v = Verdict::new(format!(
        "IS (P_at, 20 s) vs companion: |Δ| ≤ {z:.2}·se + {MODEL_TOL}·p"
    ));
    let mut weights = Vec::new();
    for p_target in [1e-3, 1e-5, 1e-7, 1e-9] {
        let limit = companion_limit(&cfg, 20.0, p_target);
        let set = horizontal_run_set(&cfg, &lin, limit, 6000, 20.0);
        let e = set.series(Axis::Horizontal, limit, Event::At)[0];
        let tol = z * e.se + MODEL_TOL * p_target;
        v.check(
            (e.p - p_target).abs() <= tol,
            format!(
                "L = {limit:.2} m: companion {p_target:.1e}, IS {:.4e} (rel se {:.3}, ESS {:.0})",
                e.p,
                e.rel_se().unwrap_or(f64::NAN),
                e.ess
            ),
        );
        weights.push((limit, set.weight_mean, set.weight_se, set.weight_max));
    }
    v.assert_passed();
    // (4) The likelihood ratios have mean 1 under the proposal; three of the four sets.
    let mut w = Verdict::new(format!(
        "mean likelihood ratio under q: |w̄ − 1| ≤ {z:.2}·se"
    ));
    for (limit, mean, se, max) in weights.into_iter().skip(1) {
        w.check(
            (mean - 1.0).abs() <= z * se && max <= 10.0 + 1e-9,
            format!("L = {limit:.2} m: w̄ = {mean:.4} ± {se:.4}, max {max:.3} (≤ 1/α₀ = 10)"),
        );
    }
    w.assert_passed();
}

#[test]
fn estimator_is_unbiased_with_the_right_error_on_a_closed_form() {
    // Initial position alone: over 5 samples at rest the horizontal error is the initial
    // offset (N, E) ~ N(0, σ² I), σ = 0.5 m, to within 1e-9 m, so P(|e| > L) = exp(−L²/2σ²)
    // (relative error below 1e-8 at L = 2.63 m, far below the test's resolution).
    let sigma = Parameters::default().init_pos_sigma_m;
    let p_exact = 1e-6_f64;
    let limit = sigma * (-2.0 * p_exact.ln()).sqrt();
    let seeds = 400u64;
    let runs = 500u64;
    let z = z();
    let mut sum = 0.0;
    let mut sum2 = 0.0;
    let mut se2 = 0.0;
    let mut covered = 0u64;
    for seed in 0..seeds {
        let p = Parameters {
            seed: seed as i32 + 1,
            ..Default::default()
        };
        let cfg = Arc::new(
            ModelConfig::with_options(
                &p,
                SourceSet::of(&[Source::InitPosition]),
                Default::default(),
            )
            .unwrap(),
        );
        let lin = Linearisation::new(&cfg, 5).unwrap();
        let set = horizontal_run_set(&cfg, &lin, limit, runs, 0.05);
        let e = set.series(Axis::Horizontal, limit, Event::At)[0];
        sum += e.p;
        sum2 += e.p * e.p;
        se2 += e.se * e.se;
        let (lo, hi) = e.interval(1.959_963_984_540_054);
        covered += u64::from(lo <= p_exact && p_exact <= hi);
    }
    let n = seeds as f64;
    let mean = sum / n;
    let var = (sum2 / n - mean * mean) * n / (n - 1.0);
    let mut v = Verdict::new(format!(
        "closed form P = {p_exact:.0e} (L = {limit:.3} m), {seeds} seeds × {runs} runs"
    ));
    // Unbiased: the mean over seeds against the exact value (CLT over 400 seeds).
    let se_mean = (var / n).sqrt();
    v.check(
        (mean - p_exact).abs() <= z * se_mean,
        format!("mean p̂ {mean:.5e} vs {p_exact:.1e}, se {se_mean:.2e}"),
    );
    // The stated se² averages to the true variance: the ratio of the spread over seeds to
    // the mean stated se² is χ²(n−1)/(n−1) (normal approximation, sd √(2/(n−1))).
    let ratio = var / (se2 / n);
    let sd = (2.0 / (n - 1.0)).sqrt();
    v.check(
        (ratio - 1.0).abs() <= z * sd,
        format!("spread²/stated se² = {ratio:.3} (tolerance ±{:.3})", z * sd),
    );
    // Coverage of the 95 % intervals: binomial(400, 0.95).
    let (c, sdc) = (0.95 * n, (n * 0.95 * 0.05).sqrt());
    v.check(
        (covered as f64 - c).abs() <= z * sdc,
        format!("95 % intervals cover in {covered}/{seeds} (expected {c:.0} ± {sdc:.1})"),
    );
    v.assert_passed();
}

#[test]
fn second_order_vpl_bounds_the_full_models_down_error_at_its_risk() {
    use inscoast::integrity::{KOverride, VplMethod, protection_levels_with};
    use statrs::distribution::{Binomial, DiscreteCDF};
    let cfg = study();
    let (risk, t, n) = (1e-3, 30.0, 20_000u64);
    let vpl =
        |m| protection_levels_with(&cfg, &[t], risk, KOverride::default(), m).unwrap()[0].vpl_m;
    let (linear, second) = (vpl(VplMethod::Linear), vpl(VplMethod::SecondOrder));
    let set = run_set(
        &cfg,
        &IsSpec {
            runs: n,
            times_s: vec![t],
            horizontal_limits_m: vec![],
            vertical_limits_m: vec![linear, second],
        },
        None,
        &|_| {},
    )
    .unwrap();
    let hits = |l: f64| set.series(Axis::Vertical, l, Event::At)[0].hits;
    // Largest count with P(X > k | P = risk) ≤ α_i: more hits reject P ≤ risk.
    let alpha = ALPHA_INTEGRITY / COMPARISONS;
    let b = Binomial::new(risk, n).unwrap();
    let k = (0..n).find(|&k| b.sf(k) <= alpha).unwrap();
    let mut v = Verdict::new(format!(
        "VPL({risk:e}) at {t} s against {n} plain runs: hits ≤ {k} (one-sided binomial, α {alpha:.1e})"
    ));
    v.check(
        hits(second) <= k,
        format!("second-order {second:.2} m: {} hits", hits(second)),
    );
    v.assert_passed();
    // The defect the second-order term repairs: the linear VPL fails the same test.
    let mut d = Verdict::new("linear VPL, the same test");
    d.check(
        hits(linear) <= k,
        format!("linear {linear:.2} m: {} hits", hits(linear)),
    );
    d.assert_tripped();
    // The README states these numbers.
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../README.md"))
        .expect("README.md at the workspace root");
    let shown = format!(
        "VPL(1e-3) at 30 s: second-order {second:.2} m, exceeded in {} of {n} plain runs; linear {linear:.2} m, in {}",
        hits(second),
        hits(linear)
    );
    assert!(readme.contains(&shown), "README must state: {shown}");
}
