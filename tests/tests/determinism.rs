//! Determinism: same seed → identical numbers with 1, 2 and 8
//! threads and however a run is stepped or checkpointed; switching a source off leaves the
//! other sources' draws unchanged; different seeds (and different runs) → independent.
//!
//! α: ALPHA_SEEDS = 5e-5 over the correlation tests (Bonferroni); the rest is exact.

use inscoast::{ModelConfig, NavErrors, Parameters, Run, Source, SourceSet};
use inscoast_verification::mc::{self, monte_carlo};
use inscoast_verification::{ALPHA_SEEDS, Verdict};
use std::sync::Arc;

fn full(p: &Parameters) -> Arc<ModelConfig> {
    Arc::new(ModelConfig::new(p).expect("defaults are valid"))
}

/// Every source on, along the coordinated turn.
fn turn() -> Arc<ModelConfig> {
    full(&Parameters {
        truth_trajectory: 1,
        ..Parameters::default()
    })
}

/// Every source on, 96 runs to 1, 5 and 20 s, in pools of 1, 2 and 8 threads: bit-identical.
#[test]
fn same_seed_gives_identical_numbers_with_1_2_and_8_threads() {
    let cfg = full(&Parameters::default());
    let times = [1.0, 5.0, 20.0];
    let results: Vec<Vec<Vec<NavErrors>>> = [1, 2, 8]
        .iter()
        .map(|&threads| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("pool");
            pool.install(|| monte_carlo(&cfg, 0, 96, &times).at)
        })
        .collect();
    assert!(results[0] == results[1], "1 vs 2 threads differ");
    assert!(results[0] == results[2], "1 vs 8 threads differ");
    // And not trivially: the runs differ from each other.
    assert_ne!(results[0][2][0], results[0][2][1]);
}

/// The batched Monte Carlo the statistical checks use gives each run's bits alone: runs
/// 5..42 (a range that starts and ends inside a batch) against `mc::one_run`, every source
/// on, the coordinated turn.
#[test]
fn batched_monte_carlo_is_the_lone_runs_bit_for_bit() {
    let cfg = turn();
    let times = [0.01, 3.0, 20.0];
    let batched = monte_carlo(&cfg, 5, 37, &times);
    for (j, run) in (5..42).enumerate() {
        let alone = mc::one_run(&cfg, run, &times);
        for (k, e) in alone.iter().enumerate() {
            assert!(
                batched.at[k][j] == *e,
                "run {run} at {} s differs",
                times[k]
            );
        }
    }
}

/// One run stepped sample by sample, in one call, in uneven chunks, and through a
/// save/restore in the middle: identical errors, bit for bit.
#[test]
fn a_run_does_not_depend_on_how_it_is_stepped_or_checkpointed() {
    let cfg = turn();
    let mut a = Run::new(cfg.clone(), 7);
    for _ in 0..2000 {
        a.step();
    }
    let mut b = Run::new(cfg.clone(), 7);
    b.step_n(2000);
    let mut c = Run::new(cfg.clone(), 7);
    for chunk in [1, 13, 486, 1000, 500] {
        c.step_n(chunk);
    }
    let mut d = Run::new(cfg.clone(), 7);
    d.step_n(777);
    let saved = d.save();
    let mut d = Run::restore(cfg.clone(), &saved).expect("valid state");
    d.step_n(2000 - 777);
    assert_eq!(a.errors(), b.errors());
    assert_eq!(a.errors(), c.errors());
    assert_eq!(a.errors(), d.errors());
    assert_eq!(a.imu_errors(), d.imu_errors());
}

/// Per-source streams: the gyro Gauss–Markov bias of a run is the same whether the other 16
/// sources are on or off.
#[test]
fn switching_a_source_off_leaves_the_others_draws_unchanged() {
    let p = Parameters::default();
    let all = full(&p);
    let only = mc::config(&p, &[Source::GyroGaussMarkov]);
    let without_white = Arc::new(
        ModelConfig::with_options(
            &p,
            SourceSet::ALL.without(Source::GyroWhite),
            Default::default(),
        )
        .expect("valid"),
    );
    let mut runs: Vec<Run> = [all, only, without_white]
        .into_iter()
        .map(|c| Run::new(c, 3))
        .collect();
    for r in &mut runs {
        r.step_n(1234);
    }
    let gm: Vec<_> = runs
        .iter()
        .map(|r| r.imu_errors().gyro.gauss_markov)
        .collect();
    assert_ne!(gm[0], nalgebra::Vector3::zeros());
    assert_eq!(gm[0], gm[1]);
    assert_eq!(gm[0], gm[2]);
}

/// Different seeds → independent: the N, E, D errors at 20 s of run i under seed 1 and of
/// run i under seeds 2 and 3, and of runs i and i + 1 under the same seed, are uncorrelated
/// (Pearson r, exact t test under bivariate normality, two-sided). 12 comparisons, each at
/// α = ALPHA_SEEDS / 12 ≈ 4.2e-6. A shared stream would give r ≈ 1.
#[test]
fn different_seeds_and_runs_are_independent() {
    let n = 1000u64;
    let times = [20.0];
    let samples = |seed: i32, first: u64| {
        let p = Parameters {
            seed,
            ..Parameters::default()
        };
        monte_carlo(&full(&p), first, n, &times)
    };
    let base = samples(1, 0);
    let others = [
        ("seed 2", samples(2, 0)),
        ("seed 3", samples(3, 0)),
        ("seed 1, run i + 1", samples(1, 1)),
    ];
    let alpha = ALPHA_SEEDS / 12.0;
    let mut v = Verdict::new("independence of seeds and runs");
    for (label, o) in &others {
        for axis in 0..3 {
            let (r, p) = inscoast::stats::pearson_correlation(&base.pos(0, axis), &o.pos(0, axis))
                .expect("n ≥ 3");
            v.check(
                p >= alpha,
                format!(
                    "seed 1 vs {label}, axis {}: r = {r:+.4}, p = {p:.3} ≥ α = {alpha:.1e}",
                    ["N", "E", "D"][axis]
                ),
            );
        }
    }
    // Horizontal magnitudes too (not Gaussian, so the t test is approximate there; α still
    // applies in the large-n limit).
    for (label, o) in others.iter().take(3) {
        let (r, p) = inscoast::stats::pearson_correlation(&base.horizontal(0), &o.horizontal(0))
            .expect("n ≥ 3");
        v.check(
            p >= alpha,
            format!("seed 1 vs {label}, horizontal: r = {r:+.4}, p = {p:.3}"),
        );
    }
    v.assert_passed();
}
