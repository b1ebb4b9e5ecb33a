//! Tests of the campaign engine: against plain runs, across thread counts, SIMD paths,
//! layouts and splits into partials, and of the memory plan.

use super::*;
use crate::run::Run;
use model_description::Parameters;

fn cfg(sources: SourceSet) -> Arc<ModelConfig> {
    Arc::new(
        ModelConfig::with_options(&Parameters::default(), sources, Default::default()).unwrap(),
    )
}

#[test]
fn position_error_is_bit_identical_to_run_errors() {
    let mut p = Parameters::default();
    for traj in [0, 1] {
        p.truth_trajectory = traj;
        let cfg = Arc::new(ModelConfig::new(&p).unwrap());
        let mut run = Run::new(cfg.clone(), 3);
        let g = PositionError::new(&cfg, run.truth().state());
        for _ in 0..300 {
            run.step();
            let e = run.errors().pos_ned_m;
            assert_eq!(g.error(run.truth().state(), run.ins()), [e.x, e.y, e.z]);
        }
    }
}

#[test]
fn engine_reproduces_the_runs_it_observes() {
    // The campaign's statistics are those of plain `Run`s stepped by hand.
    let cfg = cfg(SourceSet::ALL);
    let mut spec = CampaignSpec::new(37, 2.0);
    spec.horizontal_limits_m = vec![0.5, 1.0, 1e6];
    spec.vertical_limits_m = vec![0.3];
    spec.record_finals = 37;
    spec.record_trajectories = 5;
    let st = run_campaign(&cfg, &spec, &|_| {}).unwrap();
    assert_eq!(st.samples, 200);
    assert_eq!(st.series.len(), 21);
    let mut hm = Moments::new();
    let mut first = [None::<(u64, u64)>; 4];
    let mut count = [0u64; 4];
    let limits = [0.5, 1.0, 1e6, 0.3];
    for r in 0..37 {
        let mut run = Run::new(cfg.clone(), r);
        let mut crossed = [false; 4];
        for k in 1..=200 {
            run.step();
            let e = run.errors();
            for (i, &l) in limits.iter().enumerate() {
                let m = if i < 3 {
                    e.horizontal_m()
                } else {
                    e.pos_ned_m.z.abs()
                };
                if !crossed[i] && m > l {
                    crossed[i] = true;
                    count[i] += 1;
                    if first[i].is_none_or(|f| (k, r) < f) {
                        first[i] = Some((k, r));
                    }
                }
            }
        }
        let e = run.errors();
        assert_eq!(
            st.recorded.finals_ned_m[r as usize],
            [e.pos_ned_m.x, e.pos_ned_m.y, e.pos_ned_m.z]
        );
        hm.push(e.horizontal_m());
    }
    let fin = st.final_stats().get(Component::Horizontal);
    assert_eq!((fin.n, fin.min, fin.max), (hm.n, hm.min, hm.max));
    assert!((fin.mean - hm.mean).abs() <= 1e-12 * hm.mean);
    for i in 0..4 {
        assert_eq!(st.crossings[i].first, first[i], "limit {}", limits[i]);
        assert_eq!(st.crossings[i].runs_crossed, count[i]);
    }
    assert!(st.crossings[0].first.is_some() && st.crossings[2].first.is_none());
    assert_eq!(st.recorded.horizontal_m.len(), 5);
    assert_eq!(st.recorded.horizontal_m[0].len(), 21);
    assert_eq!(st.series[20].horizontal_hist.total(), 37);
}

#[test]
fn thread_count_does_not_change_any_number() {
    let cfg = cfg(SourceSet::ALL);
    let mut spec = CampaignSpec::new(70, 1.0);
    spec.horizontal_limits_m = vec![0.8];
    spec.vertical_limits_m = vec![0.5];
    spec.record_finals = 70;
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| run_campaign(&cfg, &spec, &|_| {}).unwrap())
    };
    let one = run(1);
    for t in [2, 3, 4] {
        // Bitwise: compare the JSON (round-trip floats) as well as the structs.
        let other = run(t);
        assert_eq!(
            serde_json::to_string(&one).unwrap(),
            serde_json::to_string(&other).unwrap()
        );
        assert_eq!(one, other, "{t} threads");
    }
}

/// Every SIMD path this CPU has gives the same bits: statistics, crossings and every
/// recorded final error (compared as bit patterns), with sources that exercise the
/// constant-error masks and the per-lane fallbacks, 8-lane batches cut by a chunk edge
/// and a short last batch (43 runs).
#[test]
fn every_simd_path_gives_the_same_bits() {
    let p = Parameters {
        gyro_turnon_sigma_dps: 0.01,
        accel_scale_sigma_ppm: 300.0,
        gyro_misalign_sigma_mrad: 1.0,
        accel_rrw_g_per_rts: 1e-4,
        ..Default::default()
    };
    for traj in [0, 1] {
        let p = Parameters {
            truth_trajectory: traj,
            ..p.clone()
        };
        let cfg = Arc::new(ModelConfig::new(&p).unwrap());
        let mut spec = CampaignSpec::new(43, 1.5);
        spec.horizontal_limits_m = vec![0.8];
        spec.vertical_limits_m = vec![0.05];
        spec.record_finals = 43;
        let paths: Vec<SimdPath> = SimdPath::ALL
            .into_iter()
            .filter(|p| p.is_available())
            .collect();
        let base = run_campaign_on(SimdPath::Sse2, &cfg, &spec, &|_| {}).unwrap();
        let bits = |s: &CampaignStats| -> Vec<u64> {
            s.recorded
                .finals_ned_m
                .iter()
                .flatten()
                .map(|x| x.to_bits())
                .collect()
        };
        for &path in &paths {
            let other = run_campaign_on(path, &cfg, &spec, &|_| {}).unwrap();
            assert_eq!(bits(&base), bits(&other), "{path}, trajectory {traj}");
            assert_eq!(
                serde_json::to_string(&base).unwrap(),
                serde_json::to_string(&other).unwrap(),
                "{path}, trajectory {traj}"
            );
        }
        // The recorded finals are the lone runs' (the FMU's) bits too.
        for r in [0, 17, 42] {
            let mut run = Run::new(cfg.clone(), r);
            run.step_n(base.samples);
            let e = run.errors().pos_ned_m;
            assert_eq!(base.recorded.finals_ned_m[r as usize], [e.x, e.y, e.z]);
        }
        eprintln!("paths compared: {paths:?}");
    }
}

#[test]
fn bad_specs_are_named() {
    let cfg = cfg(SourceSet::ALL);
    let e = run_campaign(&cfg, &CampaignSpec::new(0, 1.0), &|_| {}).unwrap_err();
    assert_eq!(e.variable, "runs");
    let e = run_campaign(&cfg, &CampaignSpec::new(3, -1.0), &|_| {}).unwrap_err();
    assert_eq!(e.variable, "duration_s");
    let e = run_campaign(&cfg, &CampaignSpec::new(3, 0.001), &|_| {}).unwrap_err();
    assert!(e.rule.contains("shorter than one IMU sample"), "{e}");
    let mut s = CampaignSpec::new(3, 1.0);
    s.output_interval_s = f64::NAN;
    assert_eq!(
        run_campaign(&cfg, &s, &|_| {}).unwrap_err().variable,
        "output_interval_s"
    );
}

#[test]
fn output_grid_rounds_to_samples_and_ends_at_the_final_sample() {
    let mut s = CampaignSpec::new(1, 1.05);
    s.output_interval_s = 0.1;
    assert_eq!(
        output_samples(&s, 0.01).unwrap().to_vec(),
        vec![0, 10, 20, 30, 40, 50, 60, 70, 80, 90, 100, 105]
    );
    s.duration_s = 20.0;
    assert_eq!(output_samples(&s, 0.01).unwrap().len(), 201);
    // 0.6 of a sample rounds to one; 0.4 would round to none and is refused.
    s.output_interval_s = 0.006;
    assert_eq!(output_samples(&s, 0.01).unwrap().len(), 2001);
    s.output_interval_s = 0.004;
    let e = output_samples(&s, 0.01).unwrap_err();
    assert_eq!(e.variable, "output_interval_s");
    assert!(e.rule.contains("half an IMU sample"), "{e}");
}

fn stats_json(s: &CampaignStats) -> String {
    serde_json::to_string(s).unwrap()
}

/// The time-major layout (every run's state held, all runs advanced window by window)
/// gives the same bits as the run-major one, for several windows and thread counts, with
/// more than one block of runs, a short last chunk, crossings and records; the streamed
/// times are the series' times, in order.
#[test]
fn time_major_is_bit_identical_to_run_major() {
    let cfg = cfg(SourceSet::ALL);
    let mut spec = CampaignSpec::new(BLOCK_RUNS + 77, 0.7);
    spec.output_interval_s = 0.05;
    spec.horizontal_limits_m = vec![0.05, 0.3];
    spec.vertical_limits_m = vec![0.02];
    spec.record_trajectories = 3;
    spec.record_finals = 40;
    let path = crate::simd::process_path().unwrap();
    let run = |threads: usize, layout: SeriesLayout| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                let mut seen = Vec::new();
                let st = run_campaign_in(path, &cfg, &spec, layout, true, &|_| {}, &mut |t| {
                    seen.push(t.clone());
                    Ok(())
                })
                .unwrap();
                assert_eq!(seen, st.series);
                st
            })
    };
    let base = run(1, SeriesLayout::RunMajor);
    assert_eq!(base.series.len(), 15);
    assert_eq!(base.final_stats().horizontal_hist.total(), BLOCK_RUNS + 77);
    for threads in [1, 2, 3] {
        for layout in [
            SeriesLayout::RunMajor,
            SeriesLayout::TimeMajor { window: 1 },
            SeriesLayout::TimeMajor { window: 4 },
            SeriesLayout::TimeMajor { window: 100 },
        ] {
            let other = run(threads, layout);
            assert_eq!(
                stats_json(&base),
                stats_json(&other),
                "{layout:?}, {threads} threads"
            );
            assert_eq!(base, other, "{layout:?}, {threads} threads");
        }
    }
    // Streamed: the same first and final time, the same crossings.
    let (st, plan) = run_campaign_streamed(&cfg, &spec, &|_| {}, &mut |_| Ok(())).unwrap();
    assert_eq!(plan.layout, SeriesLayout::RunMajor);
    assert_eq!(
        st.series,
        vec![base.series[0].clone(), base.final_stats().clone()]
    );
    assert_eq!(st.crossings, base.crossings);
}

/// Partials of whole blocks, in any split and order, merge into the one-machine
/// statistics bit for bit; bad sets of partials are refused by name.
#[test]
fn partials_merge_into_the_one_machine_bits() {
    let cfg = cfg(SourceSet::ALL);
    let mut spec = CampaignSpec::new(2 * BLOCK_RUNS + 50, 0.5);
    spec.horizontal_limits_m = vec![0.05];
    spec.vertical_limits_m = vec![0.02, 1e6];
    let one = run_campaign(&cfg, &spec, &|_| {}).unwrap();
    let part = |a, b| run_partial(&cfg, &spec, a..b, &|_| {}).unwrap();
    let n = spec.runs;
    let (p0, p1, p2) = (
        part(0, BLOCK_RUNS),
        part(BLOCK_RUNS, 2 * BLOCK_RUNS),
        part(2 * BLOCK_RUNS, n),
    );
    let whole = part(0, n);
    for parts in [
        vec![whole.clone()],
        vec![p2.clone(), p0.clone(), p1.clone()],
        vec![part(0, 2 * BLOCK_RUNS), p2.clone()],
    ] {
        let merged = merge_partials(parts).unwrap();
        assert_eq!(stats_json(&one), stats_json(&merged));
        assert_eq!(one, merged);
    }
    let e = merge_partials(vec![p0.clone(), p2.clone()]).unwrap_err();
    assert!(e.rule.contains("gap"), "{e}");
    let e = merge_partials(vec![whole.clone(), p1.clone()]).unwrap_err();
    assert!(e.rule.contains("overlap"), "{e}");
    let e = merge_partials(vec![p1.clone(), p2.clone()]).unwrap_err();
    assert!(e.rule.contains("start at run 0"), "{e}");
    let mut other_seed = p1.clone();
    other_seed.seed += 1;
    let e = merge_partials(vec![p0.clone(), other_seed, p2.clone()]).unwrap_err();
    assert_eq!(e.variable, "seed");
    let e = run_partial(&cfg, &spec, 16..BLOCK_RUNS, &|_| {}).unwrap_err();
    assert!(e.rule.contains("multiple of"), "{e}");
    let e = run_partial(&cfg, &spec, 0..n + 1, &|_| {}).unwrap_err();
    assert_eq!(e.variable, "run range");
}

/// The memory plan: the study's campaign holds its series; a 10⁶ s coast at the default
/// interval streams time-major within 200 MB for one run; a coast whose states and series
/// both exceed the cap is refused with both figures.
#[test]
fn memory_plan_streams_long_coasts_and_refuses_what_cannot_fit() {
    let dt = 0.01;
    let study = CampaignSpec::new(1000, 20.0);
    let p = memory_plan(&study, dt, false).unwrap();
    assert_eq!((p.layout, p.output_times), (SeriesLayout::RunMajor, 201));
    assert!(p.bytes < 10_000_000, "{}", p.bytes);
    let long = CampaignSpec::new(1, 1e6);
    let p = memory_plan(&long, dt, false).unwrap();
    assert!(
        matches!(p.layout, SeriesLayout::TimeMajor { window } if window > 100),
        "{p:?}"
    );
    assert_eq!(p.output_times, 10_000_001);
    assert!(p.bytes <= 100_000_000, "{}", p.bytes);
    // Holding that series is refused, naming the interval.
    let e = memory_plan(&long, dt, true).unwrap_err();
    assert_eq!(e.variable, "output_interval_s");
    // 10⁷ runs over 10⁷ times: neither layout fits.
    let huge = CampaignSpec::new(10_000_000, 1e6);
    let e = memory_plan(&huge, dt, false).unwrap_err();
    assert!(e.rule.contains("GB holding every run's state"), "{e}");
    // Run-state estimate covers the batch's inline size.
    assert!(run_state_bytes() as usize >= std::mem::size_of::<RunBatch<8>>() / 8);
}

/// A coast on which the vertical channel overflows f64 stops at the first non-finite
/// statistic, naming it, and the sink never sees that time.
#[test]
fn a_streamed_campaign_stops_at_the_first_non_finite_time() {
    let p = Parameters {
        imu_rate_hz: 1.0,
        ..Default::default()
    };
    let cfg = Arc::new(ModelConfig::new(&p).unwrap());
    let mut spec = CampaignSpec::new(3, 1e6);
    spec.output_interval_s = 100.0;
    let mut last = 0.0;
    let e = run_campaign_streamed(&cfg, &spec, &|_| {}, &mut |t| {
        assert!(t.moments.iter().all(|m| m.m4.is_finite()));
        last = t.time_s;
        Ok(())
    })
    .unwrap_err();
    let StreamError::Campaign(e) = e else {
        panic!("{e}")
    };
    assert!(e.rule.starts_with("must be finite"), "{e}");
    let at = format!("at t = {} s", last + 100.0);
    assert!(e.variable.contains(&at), "{e} (last streamed {last} s)");
    // The overflow comes days into the coast, not at the start.
    assert!(last > 86_400.0, "{last}");
}
