use super::*;
use crate::campaign::{CampaignSpec, run_campaign};
use crate::source::{Source, SourceSet};
use model_description::Parameters;

fn cfg(sources: SourceSet) -> Arc<ModelConfig> {
    Arc::new(
        ModelConfig::with_options(&Parameters::default(), sources, Default::default()).unwrap(),
    )
}

/// An importance-sampling spec: `runs` runs estimated at `times_s` against the horizontal
/// limits `h_m` and the vertical limits `v_m`.
fn is_spec(runs: u64, times_s: &[f64], h_m: &[f64], v_m: &[f64]) -> IsSpec {
    IsSpec {
        runs,
        times_s: times_s.to_vec(),
        horizontal_limits_m: h_m.to_vec(),
        vertical_limits_m: v_m.to_vec(),
    }
}

#[test]
fn plain_run_set_counts_the_campaigns_crossings() {
    // Under the nominal measure the run set is the campaign's runs: same first crossings.
    let cfg = cfg(SourceSet::ALL);
    let mut cs = CampaignSpec::new(40, 2.0);
    cs.horizontal_limits_m = vec![0.6, 1.0];
    cs.vertical_limits_m = vec![0.4];
    let camp = run_campaign(&cfg, &cs, &|_| {}).unwrap();
    let set = run_set(
        &cfg,
        &is_spec(40, &[1.0, 2.0], &[0.6, 1.0], &[0.4]),
        None,
        &|_| {},
    )
    .unwrap();
    for c in &camp.crossings {
        let e = set.series(c.axis, c.limit_m, Event::By)[1];
        assert_eq!(e.hits, c.runs_crossed, "{:?} {}", c.axis, c.limit_m);
        assert_eq!(e.p, c.runs_crossed as f64 / 40.0);
    }
    assert!(camp.crossings.iter().any(|c| c.runs_crossed > 0));
    assert_eq!((set.weight_mean, set.weight_max), (1.0, 1.0));
}

#[test]
fn importance_sampling_is_the_same_bits_for_any_thread_count() {
    let cfg = cfg(SourceSet::ALL);
    let lin = Linearisation::new(&cfg, 150).unwrap();
    let spec = is_spec(45, &[0.5, 1.0, 1.5], &[1.2], &[0.9]);
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| estimate_limits(&cfg, &lin, &spec, &MixtureOptions::default(), &|_| {}))
            .unwrap()
    };
    let one = run(1);
    for t in [2, 3] {
        let other = run(t);
        for (a, b) in one.iter().zip(&other) {
            assert_eq!(a.set, b.set, "{t} threads");
        }
    }
    assert!(one[0].set.shifted_runs > 30 && one[0].n_components > 0);
}

#[test]
fn coast_time_interpolates_and_orders_its_interval() {
    let mk = |t: f64, p: f64, se: f64| Estimate {
        axis: Axis::Horizontal,
        limit_m: 15.3,
        time_s: t,
        event: Event::By,
        p,
        se,
        ess: 100.0,
        hits: 100,
        runs: 1000,
    };
    let s = [mk(1.0, 0.0, 0.0), mk(2.0, 1e-8, 1e-9), mk(3.0, 1e-6, 1e-7)];
    let c = coast_time_at_risk(&s, 1e-7, 1.96);
    // log-linear between 1e-8 at 2 s and 1e-6 at 3 s: 1e-7 at 2.5 s.
    assert!((c.time_s.unwrap() - 2.5).abs() < 1e-12);
    let (lo, hi) = (c.time_lo_s.unwrap(), c.time_hi_s.unwrap());
    assert!(lo < 2.5 && hi > 2.5, "{lo} {hi}");
    // Not reached: None; reached at the first time: 0.
    assert_eq!(coast_time_at_risk(&s, 1e-3, 1.96).time_s, None);
    assert_eq!(coast_time_at_risk(&s[1..], 1e-9, 1.96).time_s, Some(0.0));
}

#[test]
fn bad_specs_are_named() {
    let cfg = cfg(SourceSet::of(&[Source::InitPosition]));
    let mut spec = is_spec(1, &[1.0], &[1.0], &[]);
    assert_eq!(
        run_set(&cfg, &spec, None, &|_| {}).unwrap_err().variable,
        "runs"
    );
    spec.runs = 10;
    spec.times_s = vec![2.0, 1.0];
    assert_eq!(
        run_set(&cfg, &spec, None, &|_| {}).unwrap_err().variable,
        "times"
    );
    spec.times_s = vec![1.0];
    spec.horizontal_limits_m = vec![f64::NAN];
    assert_eq!(
        run_set(&cfg, &spec, None, &|_| {}).unwrap_err().variable,
        "limit_m"
    );
    let lin = Linearisation::new(&cfg, 10).unwrap();
    let bad = ProposalOptions {
        directions: 16,
        defensive: 0.0,
        crossing_samples: vec![10],
    };
    let e = Proposal::new(&lin, Axis::Horizontal, 1.0, &bad).unwrap_err();
    assert_eq!(e.variable, "defensive");
}

#[test]
fn chunks_of_ranges_reduce_to_the_bits_of_one_run_set() {
    let cfg = cfg(SourceSet::ALL);
    let lin = Linearisation::new(&cfg, 200).unwrap();
    let spec = is_spec(50, &[1.0, 2.0], &[1.0], &[]);
    let lp = limit_plans(&cfg, &lin, &spec, &MixtureOptions::default())
        .unwrap()
        .remove(0);
    let one = run_set(&cfg, &lp.spec, Some(&lp.proposal), &|_| {}).unwrap();
    assert!(one.estimates.iter().any(|e| e.p > 0.0));
    let mut chunks = Vec::new();
    for r in [0..16, 16..48, 48..50] {
        chunks.extend(run_chunks(&cfg, &lp.spec, Some(&lp.proposal), r, &|_| {}).unwrap());
    }
    assert_eq!(reduce(&cfg, &lp.spec, &chunks).unwrap(), one);
    // Misaligned, missing or repeated chunks are refused.
    assert!(run_chunks(&cfg, &lp.spec, Some(&lp.proposal), 8..16, &|_| {}).is_err());
    assert!(run_chunks(&cfg, &lp.spec, Some(&lp.proposal), 0..20, &|_| {}).is_err());
    assert!(reduce(&cfg, &lp.spec, &chunks[1..]).is_err());
    let mut twice = chunks.clone();
    twice.insert(1, chunks[0].clone());
    assert!(reduce(&cfg, &lp.spec, &twice).is_err());
    assert!(reduce(&cfg, &lp.spec, &chunks[..chunks.len() - 1]).is_err());
}

#[test]
fn every_simd_path_gives_the_same_chunk_sums() {
    use crate::simd::SimdPath;
    let cfg = cfg(SourceSet::ALL);
    let lin = Linearisation::new(&cfg, 200).unwrap();
    // 50 runs: three whole chunks and one of two runs (a batch with idle lanes on every path).
    let spec = is_spec(50, &[1.0, 2.0], &[1.0], &[0.5]);
    let lp = limit_plans(&cfg, &lin, &spec, &MixtureOptions::default())
        .unwrap()
        .remove(0);
    for proposal in [None, Some(&lp.proposal)] {
        let spec = if proposal.is_some() { &lp.spec } else { &spec };
        let base = estimate::run_chunks_on_path(SimdPath::Sse2, &cfg, spec, proposal).unwrap();
        assert_eq!(base.len(), 4);
        let set = reduce(&cfg, spec, &base).unwrap();
        assert!(set.estimates.iter().any(|e| e.p > 0.0), "some runs cross");
        for path in SimdPath::ALL.into_iter().filter(|p| p.is_available()) {
            let other = estimate::run_chunks_on_path(path, &cfg, spec, proposal).unwrap();
            assert_eq!(other, base, "{path:?}, proposal {}", proposal.is_some());
        }
    }
}

#[test]
fn more_estimate_times_than_the_bound_are_refused_before_any_run() {
    let times = |n: usize| (1..=n).map(|k| k as f64 * 0.01).collect::<Vec<_>>();
    let at_bound = is_spec(2, &times(MAX_TIMES), &[1.0], &[]);
    assert_eq!(at_bound.samples(0.01).unwrap().len(), MAX_TIMES);
    let over = is_spec(2, &times(MAX_TIMES + 1), &[1.0], &[]);
    let e = over.samples(0.01).unwrap_err();
    assert_eq!(e.variable, "times");
    assert!(e.rule.contains("at most 10000"), "{e}");
}

#[test]
fn a_run_range_whose_chunk_sums_outgrow_the_memory_bound_is_refused_before_any_run() {
    let cfg = cfg(SourceSet::ALL);
    let spec = is_spec(1 << 40, &[1.0, 2.0], &[15.3], &[5.3]);
    // 2 limits × 2 times × 2 events of 24 bytes, plus the chunk's own fields.
    assert!(spec.chunk_sums_bytes() >= 192);
    let e = run_chunks(&cfg, &spec, None, 0..1 << 40, &|_| {}).unwrap_err();
    assert_eq!(e.variable, "run range");
    assert!(e.rule.contains("GB a run range may hold"), "{e}");
    // A range within the bound runs (nothing is refused for its size).
    assert_eq!(
        run_chunks(&cfg, &spec, None, 0..32, &|_| {}).unwrap().len(),
        2
    );
}
