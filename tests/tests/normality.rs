//! Normality: Jarque–Bera (plain and Urzúa, implemented once in
//! `inscoast::stats`, p-values from statrs χ²(2)) on the signed north/east/down errors of each
//! linear source at 20 s; the rejection rate over many independent seeds; the horizontal
//! magnitude rejected; uniform and skewed samples rejected (the test has power).
//!
//! α budget (ALPHA_NORMALITY = 1e-4, see the crate header), split in six equal parts: the
//! plain-JB rejection count, the Urzúa rejection count, the Bonferroni floor on every single
//! p-value, the many-seed binomial test, the power checks, and the all-source rejection rate
//! (whose table the README shows).

use inscoast::campaign::{CampaignSpec, Component, run_campaign};
use inscoast::stats::{
    Moments, binomial_two_sided_p, binomial_upper_critical, chi2_sf, jarque_bera,
};
use inscoast::{Parameters, Source};
use inscoast_verification::mc::{config, monte_carlo};
use inscoast_verification::{ALPHA_NORMALITY, Verdict, checks, readme};
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Exp, LogNormal, Uniform};
use std::sync::Arc;

const PART: f64 = ALPHA_NORMALITY / 6.0;
const RUNS: u64 = 1000;

/// Linear sources and the axes on which their error is a linear function of Gaussian draws:
/// all three for position, velocity and accelerometer sources; north and east for tilt and
/// gyro sources (their vertical error is g δθ²/2, a quadratic form — not Gaussian by
/// construction, so not a fair test of the model).
fn linear_cases() -> Vec<(Source, Vec<usize>)> {
    let all = vec![0, 1, 2];
    let h = vec![0, 1];
    vec![
        (Source::InitPosition, all.clone()),
        (Source::InitVelocity, all.clone()),
        (Source::AccelWhite, all.clone()),
        (Source::AccelGaussMarkov, all.clone()),
        (Source::AccelTurnOn, all.clone()),
        (Source::AccelRateRandomWalk, all),
        (Source::InitAttitude, h.clone()),
        (Source::GyroWhite, h.clone()),
        (Source::GyroGaussMarkov, h.clone()),
        (Source::GyroTurnOn, h.clone()),
        (Source::GyroRateRandomWalk, h),
    ]
}

/// Each linear source alone, signed N/E/D at 20 s, 1000 runs (the study's size): the
/// per-axis JB test at 5 %. Under normality each rejects with probability 5 %, so asserting
/// that none of K ≈ 28 rejects would fail a correct model with probability 1 − 0.95^K ≈ 76 %
/// for a fresh seed. Instead: (a) the number of 5 % rejections, plain and Urzúa, must not
/// exceed the Binomial(K, 0.05) critical count at α = 2e-5 each; (b) no single p-value may
/// fall below 2e-5 / K (Bonferroni: a blatant non-normality on any one axis fails). The
/// fixed-seed outcome of every 5 % test is listed in the output.
#[test]
fn signed_errors_of_linear_sources_are_gaussian_at_20_s() {
    let p = checks::per_source_parameters();
    let mut v = Verdict::new("Jarque–Bera, linear sources alone, signed N/E/D at 20 s");
    let mut k_total = 0u64;
    let (mut rej_plain, mut rej_urzua) = (0u64, 0u64);
    let mut pvals = Vec::new();
    for (s, axes) in linear_cases() {
        let cfg = config(&p, &[s]);
        let m = monte_carlo(&cfg, 0, RUNS, &[20.0]);
        for axis in axes {
            let jb = jarque_bera(&m.pos(0, axis));
            k_total += 1;
            rej_plain += u64::from(jb.p_value < 0.05);
            rej_urzua += u64::from(jb.p_value_urzua < 0.05);
            pvals.push((s, axis, jb.p_value, jb.p_value_urzua));
            v.note(format!(
                "{} {}: JB {:.2} p {:.3} | Urzúa {:.2} p {:.3} → {} at 5 %",
                s.name(),
                ["N", "E", "D"][axis],
                jb.statistic,
                jb.p_value,
                jb.statistic_urzua,
                jb.p_value_urzua,
                if jb.p_value < 0.05 || jb.p_value_urzua < 0.05 {
                    "rejected"
                } else {
                    "not rejected"
                }
            ));
        }
    }
    let k_max = binomial_upper_critical(k_total, 0.05, PART);
    v.check(rej_plain <= k_max, format!("plain JB: {rej_plain} of {k_total} rejected at 5 %, ≤ {k_max} (Binomial critical count, α = {PART:.0e})"));
    v.check(
        rej_urzua <= k_max,
        format!("Urzúa JB: {rej_urzua} of {k_total} rejected at 5 %, ≤ {k_max} (α = {PART:.0e})"),
    );
    let floor = PART / (2 * k_total) as f64;
    let min_p = pvals.iter().map(|x| x.2.min(x.3)).fold(1.0, f64::min);
    v.check(
        min_p >= floor,
        format!(
            "smallest p-value {min_p:.2e} ≥ {floor:.1e} (Bonferroni over {} tests)",
            2 * k_total
        ),
    );
    v.assert_passed();
}

/// Over 40 independent seeds (1000 runs each, accelerometer white noise alone, signed N, E, D
/// at 20 s: 120 tests per variant) the 5 % rejection rate is near nominal: exact two-sided
/// binomial test against p = 0.05 at α = 1e-5 per variant (plain, Urzúa).
#[test]
fn jb_rejection_rate_over_independent_seeds_is_nominal() {
    let seeds = 40u64;
    let mut v = Verdict::new("JB rejection rate over independent seeds");
    let (mut n, mut rp, mut ru) = (0u64, 0u64, 0u64);
    for seed in 0..seeds {
        let p = Parameters {
            seed: 1000 + seed as i32,
            ..Parameters::default()
        };
        let cfg = config(&p, &[Source::AccelWhite]);
        let m = monte_carlo(&cfg, 0, RUNS, &[20.0]);
        for axis in 0..3 {
            let jb = jarque_bera(&m.pos(0, axis));
            n += 1;
            rp += u64::from(jb.p_value < 0.05);
            ru += u64::from(jb.p_value_urzua < 0.05);
        }
    }
    let a = PART / 2.0;
    for (label, r) in [("plain", rp), ("Urzúa", ru)] {
        let pv = binomial_two_sided_p(r, n, 0.05);
        v.check(
            pv >= a,
            format!(
                "{label}: {r} of {n} rejected at 5 % ({:.1} %), binomial p = {pv:.3} ≥ α = {a:.0e}",
                100.0 * r as f64 / n as f64
            ),
        );
    }
    v.assert_passed();
}

/// The horizontal magnitude √(N² + E²) is Rayleigh-like (skewness 0.63) and is rejected;
/// a uniform and two skewed samples of the same size are rejected too. Rejection at 5 %
/// asserted; the chance that a sample of 1000 from these laws is *not* rejected (the false
/// failure here) is below 1e-6 for each (their expected JB statistics are ≥ 60 against the
/// 5.99 critical value), within the 2e-5 share.
#[test]
fn jarque_bera_has_power_against_non_gaussian_samples() {
    let p = checks::per_source_parameters();
    let mut v = Verdict::new("Jarque–Bera rejects what is not Gaussian");
    for s in [Source::AccelWhite, Source::InitVelocity, Source::GyroWhite] {
        let m = monte_carlo(&config(&p, &[s]), 0, RUNS, &[20.0]);
        let jb = jarque_bera(&m.horizontal(0));
        v.check(
            jb.p_value < 0.05 && jb.p_value_urzua < 0.05,
            format!(
                "{} horizontal magnitude: JB {:.1} (p {:.1e}), Urzúa {:.1} (p {:.1e})",
                s.name(),
                jb.statistic,
                jb.p_value,
                jb.statistic_urzua,
                jb.p_value_urzua
            ),
        );
    }
    let mut rng = StdRng::seed_from_u64(20);
    let n = RUNS as usize;
    let uniform: Vec<f64> = Uniform::new(-1.0, 1.0)
        .expect("range")
        .sample_iter(&mut rng)
        .take(n)
        .collect();
    let exp: Vec<f64> = Exp::new(1.0)
        .expect("rate")
        .sample_iter(&mut rng)
        .take(n)
        .collect();
    let lognormal: Vec<f64> = LogNormal::new(0.0, 0.5)
        .expect("σ")
        .sample_iter(&mut rng)
        .take(n)
        .collect();
    for (label, xs) in [
        ("uniform", uniform),
        ("exponential", exp),
        ("lognormal σ = 0.5", lognormal),
    ] {
        let jb = jarque_bera(&xs);
        v.check(
            jb.p_value < 0.05 && jb.p_value_urzua < 0.05,
            format!(
                "{label} sample of {n}: JB {:.1} (p {:.1e}), Urzúa {:.1} (p {:.1e})",
                jb.statistic, jb.p_value, jb.statistic_urzua, jb.p_value_urzua
            ),
        );
    }
    v.assert_passed();
}

/// P(noncentral χ²(2, λ) > x): the Poisson mixture of central χ²(2 + 2j).
fn noncentral_chi2_2_sf(x: f64, lambda: f64) -> f64 {
    let mut w = (-0.5 * lambda).exp();
    let mut sum = 0.0;
    for j in 0..400 {
        sum += w * chi2_sf(x, 2.0 + 2.0 * j as f64);
        w *= 0.5 * lambda / (j + 1) as f64;
    }
    sum
}

/// Seeds of the all-source normality study.
const ALL_SOURCE_SEEDS: u64 = 20;

/// The study's configuration, every source on, 1000 runs at 20 s on each of 20 seeds
/// (batched engine): Jarque–Bera at 10 % on the signed N, E, D errors of each seed, and the
/// pooled skewness and excess kurtosis over the 20 000 runs. The power of a 1000-run JB
/// against the model's own non-Gaussianity follows from the pooled moments: JB ≈
/// n (S²/6 + K²/24) with S, K ≈ Gaussian around the population γ₁, γ₂, a noncentral χ²(2)
/// with λ = n (γ₁²/6 + γ₂²/24); the table gives it at the upper end of λ (γ's at 3 standard
/// errors from 0 beyond the estimate). Asserted (α = PART, split over two counts): the
/// rejection counts are not above the binomial critical count for the nominal 10 % — the
/// model's horizontal errors are linear in Gaussian draws, so it must not look non-Gaussian.
#[test]
fn all_source_errors_are_gaussian_and_jarque_bera_has_little_power_against_them() {
    let p = Parameters::default();
    let mut v = Verdict::new("all sources: Jarque–Bera at 10 %, 1000 runs, 20 seeds");
    let mut rejected = [0u64; 3];
    let mut pooled = [Moments::new(); 3];
    let comps = [Component::North, Component::East, Component::Down];
    for j in 0..ALL_SOURCE_SEEDS {
        let q = Parameters {
            seed: 2000 + j as i32,
            ..p.clone()
        };
        let cfg = Arc::new(inscoast::ModelConfig::new(&q).expect("defaults"));
        let mut spec = CampaignSpec::new(RUNS, 20.0);
        spec.output_interval_s = 20.0;
        let st = run_campaign(&cfg, &spec, &|_| {}).expect("valid");
        for (a, jb) in st.final_jarque_bera().iter().enumerate() {
            rejected[a] += u64::from(jb.p_value < 0.10);
            pooled[a] = pooled[a].merge(st.final_stats().get(comps[a]));
        }
    }
    let n_pool = (RUNS * ALL_SOURCE_SEEDS) as f64;
    let (se_s, se_k) = ((6.0 / n_pool).sqrt(), (24.0 / n_pool).sqrt());
    let crit = -2.0 * 0.10f64.ln(); // χ²(2) 10 % critical value, 4.605
    let mut table = String::from(
        "| axis | seeds rejecting at 10 % (1000 runs each) | pooled skewness (20 000 runs) | pooled excess kurtosis | JB power at 1000 runs, 10 % (upper bound) |\n|---|---|---|---|---|\n",
    );
    for a in 0..3 {
        let (g1, g2) = (pooled[a].skewness(), pooled[a].kurtosis() - 3.0);
        let (s_up, k_up) = (g1.abs() + 3.0 * se_s, g2.abs() + 3.0 * se_k);
        let lambda = RUNS as f64 * (s_up * s_up / 6.0 + k_up * k_up / 24.0);
        let power = noncentral_chi2_2_sf(crit, lambda);
        table.push_str(&format!(
            "| {} | {}/{ALL_SOURCE_SEEDS} | {g1:+.3} ± {se_s:.3} | {g2:+.3} ± {se_k:.3} | {power:.2} |\n",
            ["north", "east", "down"][a],
            rejected[a]
        ));
    }
    let horizontal = ALL_SOURCE_SEEDS * 2;
    let k_h = binomial_upper_critical(horizontal, 0.10, PART / 2.0);
    let k_d = binomial_upper_critical(ALL_SOURCE_SEEDS, 0.10, PART / 2.0);
    v.check(
        rejected[0] + rejected[1] <= k_h,
        format!(
            "N + E: {} of {horizontal} rejected at 10 %, ≤ {k_h} (binomial critical count, α = {:.1e})",
            rejected[0] + rejected[1],
            PART / 2.0
        ),
    );
    v.check(
        rejected[2] <= k_d,
        format!(
            "D: {} of {ALL_SOURCE_SEEDS} rejected at 10 %, ≤ {k_d} (α = {:.1e})",
            rejected[2],
            PART / 2.0
        ),
    );
    println!("{table}");
    v.assert_passed();
    readme::check_or_write("normality-table", &table);
}
