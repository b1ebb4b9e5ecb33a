//! The campaign's entry points: a whole campaign held or streamed, on the process's or a
//! given SIMD path, and partial campaigns of a range of runs with their merge. Each checks
//! the spec, drives the engine (`engine.rs`) and checks the results are finite.

use super::*;

/// Runs the campaign `spec` of configuration `cfg` on the current rayon pool and the
/// process's SIMD path ([`crate::simd::process_path`]), holding the whole series (run-major),
/// calling `progress(k)` as k more runs finish (from worker threads).
///
/// Errors name the offending field of `spec` (runs = 0, non-positive duration, interval or
/// limit, a series beyond [`MAX_MEMORY_BYTES`]), a bad `INSCOAST_SIMD`, or the first output
/// time and statistic that left the range of f64.
pub fn run_campaign(
    cfg: &Arc<ModelConfig>,
    spec: &CampaignSpec,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<CampaignStats, ValueError> {
    run_campaign_on(crate::simd::process_path()?, cfg, spec, progress)
}

/// [`run_campaign`] on a given SIMD path (which must be available on this CPU); every path
/// gives the same bits.
pub fn run_campaign_on(
    path: SimdPath,
    cfg: &Arc<ModelConfig>,
    spec: &CampaignSpec,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<CampaignStats, ValueError> {
    memory_plan(spec, cfg.dt_s, true)?;
    run_campaign_in(
        path,
        cfg,
        spec,
        SeriesLayout::RunMajor,
        true,
        progress,
        &mut |_| Ok(()),
    )
    .map_err(accepting_sink)
}

/// The campaign's error of a run whose sink accepts every time (so cannot be the sink's).
fn accepting_sink(e: StreamError) -> ValueError {
    match e {
        StreamError::Campaign(e) => e,
        StreamError::Sink(_) => unreachable!("the sink accepts every time"),
    }
}

/// A campaign whose series streams: each output time, once every run has reached it, is
/// checked and handed to `sink` in time order, then dropped. The layout comes from
/// [`memory_plan`] (run-major when the series fits in [`RUN_MAJOR_MAX_BYTES`], else
/// time-major), so memory stays bounded for any duration; the returned
/// [`CampaignStats::series`] holds the first and the final time only.
///
/// A statistic that leaves the range of f64 stops the campaign at that output time, before
/// the sink sees it (the free-inertial vertical channel diverges with an e-folding time of
/// about √(R/2g) ≈ 570 s, so any nonzero error overflows f64 on a coast of days).
pub fn run_campaign_streamed(
    cfg: &Arc<ModelConfig>,
    spec: &CampaignSpec,
    progress: &(dyn Fn(u64) + Sync),
    sink: &mut dyn FnMut(&TimeStats) -> Result<(), String>,
) -> Result<(CampaignStats, MemoryPlan), StreamError> {
    let path = crate::simd::process_path()?;
    let plan = memory_plan(spec, cfg.dt_s, false)?;
    let stats = run_campaign_in(path, cfg, spec, plan.layout, false, progress, sink)?;
    Ok((stats, plan))
}

/// The engine under an explicit layout (for tests and benchmarks: every layout gives the
/// same bits). `keep_series`: hold every output time in the result, else the first and last.
/// No memory plan is made: the caller chooses.
pub fn run_campaign_in(
    path: SimdPath,
    cfg: &Arc<ModelConfig>,
    spec: &CampaignSpec,
    layout: SeriesLayout,
    keep_series: bool,
    progress: &(dyn Fn(u64) + Sync),
    sink: &mut dyn FnMut(&TimeStats) -> Result<(), String>,
) -> Result<CampaignStats, StreamError> {
    let e = engine(path, cfg, spec, 0..spec.runs)?;
    let d = e.drive(path, layout, keep_series, false, progress, sink)?;
    Ok(CampaignStats {
        runs: spec.runs,
        seed: cfg.seed,
        dt_s: cfg.dt_s,
        samples: e.grid.samples,
        series: d.series.into_iter().map(|a| a.stats).collect(),
        crossings: d.crossings,
        recorded: d.recorded,
    })
}

/// A campaign whose moments left the range of f64 (a parameter set at the far end of the
/// table, or a long coast) is refused, naming the output time and component, rather than
/// reported with NaN or inf statistics.
pub(super) fn check_finite(
    time_s: f64,
    moments: &[Moments; N_COMPONENTS],
) -> Result<(), ValueError> {
    const NAMES: [&str; N_COMPONENTS] = ["north", "east", "down", "horizontal", "vertical"];
    for (c, m) in moments.iter().enumerate() {
        if m.n == 0 {
            continue;
        }
        let named = [
            ("mean", m.mean),
            ("second central moment", m.m2),
            ("third central moment", m.m3),
            ("fourth central moment", m.m4),
            ("minimum", m.min),
            ("maximum", m.max),
        ];
        if let Some((what, x)) = named.into_iter().find(|(_, x)| !x.is_finite()) {
            return Err(ValueError::new(
                format!("{} position error {what} at t = {time_s} s", NAMES[c]),
                x,
                "must be finite: the error outgrew f64 (the free-inertial vertical channel e-folds every ~570 s; shorten duration_s, or bring the largest σ or bias nearer the study's values)",
            ));
        }
    }
    Ok(())
}

/// Runs `runs` (half-open; the start a multiple of [`BLOCK_RUNS`], the end at most
/// `spec.runs`) of campaign `spec` and keeps what [`merge_partials`] needs. `spec.runs` is
/// the whole campaign's size; records of runs are not kept.
pub fn run_partial(
    cfg: &Arc<ModelConfig>,
    spec: &CampaignSpec,
    runs: std::ops::Range<u64>,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<CampaignPartial, ValueError> {
    if !runs.start.is_multiple_of(BLOCK_RUNS) {
        return Err(ValueError::new(
            "run range start",
            runs.start,
            format!(
                "must be a multiple of {BLOCK_RUNS} (the block of runs the engine reduces in a fixed order)"
            ),
        ));
    }
    if runs.start >= runs.end || runs.end > spec.runs {
        return Err(ValueError::new(
            "run range",
            format!("{}..{}", runs.start, runs.end),
            format!(
                "must be a non-empty half-open range within 0..{} (the campaign's runs)",
                spec.runs
            ),
        ));
    }
    if spec.record_trajectories > 0 || spec.record_finals > 0 {
        return Err(ValueError::new(
            "record_trajectories/record_finals",
            spec.record_trajectories.max(spec.record_finals),
            "must be 0 for a partial (records of runs are not merged)",
        ));
    }
    let path = crate::simd::process_path()?;
    let e = engine(path, cfg, spec, runs.clone())?;
    let n_out = e.grid.len() as u64;
    let blocks = (runs.end - runs.start).div_ceil(BLOCK_RUNS);
    let sub = CampaignSpec {
        runs: runs.end - runs.start,
        ..spec.clone()
    };
    plan_for(&sub, n_out, true, blocks)?;
    let d = e
        .drive(
            path,
            SeriesLayout::RunMajor,
            true,
            true,
            progress,
            &mut |_| Ok(()),
        )
        .map_err(accepting_sink)?;
    let mut p = CampaignPartial {
        first_run: runs.start,
        end_run: runs.end,
        seed: cfg.seed,
        dt_s: cfg.dt_s,
        samples: e.grid.samples,
        times_s: Vec::with_capacity(d.series.len()),
        blocks: Vec::with_capacity(d.series.len()),
        histograms: Vec::with_capacity(d.series.len()),
        crossings: d.crossings,
    };
    for a in d.series {
        p.times_s.push(a.stats.time_s);
        p.blocks.push(a.blocks);
        p.histograms
            .push((a.stats.horizontal_hist, a.stats.vertical_hist));
    }
    Ok(p)
}

/// Merges the partials of one campaign into the [`CampaignStats`] one machine computes, bit
/// for bit (records of runs are empty). The partials may come in any order; they must cover
/// `0..N` without gap or overlap and agree on seed, IMU period, samples, output times and
/// alert limits. Errors name what disagrees.
pub fn merge_partials(mut parts: Vec<CampaignPartial>) -> Result<CampaignStats, ValueError> {
    if parts.is_empty() {
        return Err(ValueError::new("partials", 0, "at least one is needed"));
    }
    parts.sort_by_key(|p| p.first_run);
    let head = &parts[0];
    if head.first_run != 0 {
        return Err(ValueError::new(
            "run ranges",
            format!("{}..{}", head.first_run, head.end_run),
            "must start at run 0 (a range is missing)",
        ));
    }
    for w in parts.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        let ranges = format!(
            "{}..{} and {}..{}",
            a.first_run, a.end_run, b.first_run, b.end_run
        );
        if b.first_run < a.end_run {
            return Err(ValueError::new("run ranges", ranges, "must not overlap"));
        }
        if b.first_run > a.end_run {
            return Err(ValueError::new(
                "run ranges",
                ranges,
                "leave a gap: every run 0..N must be covered",
            ));
        }
        let limits = |p: &CampaignPartial| -> Vec<(Axis, u64)> {
            p.crossings
                .iter()
                .map(|c| (c.axis, c.limit_m.to_bits()))
                .collect()
        };
        for (what, same) in [
            ("seed", a.seed == b.seed),
            ("dt_s", a.dt_s.to_bits() == b.dt_s.to_bits()),
            ("samples", a.samples == b.samples),
            ("output times", a.times_s == b.times_s),
            ("alert limits", limits(a) == limits(b)),
        ] {
            if !same {
                return Err(ValueError::new(
                    what,
                    ranges,
                    "must be the same in every partial of a campaign",
                ));
            }
        }
    }
    for p in &parts {
        let n_blocks = (p.end_run - p.first_run).div_ceil(BLOCK_RUNS) as usize;
        let shape_ok = p.blocks.len() == p.times_s.len()
            && p.histograms.len() == p.times_s.len()
            && p.blocks.iter().all(|b| b.len() == n_blocks)
            && p.histograms.iter().all(|(h, v)| {
                h.total() == p.end_run - p.first_run && v.total() == p.end_run - p.first_run
            });
        if !shape_ok || !p.first_run.is_multiple_of(BLOCK_RUNS) {
            return Err(ValueError::new(
                "partial",
                format!("{}..{}", p.first_run, p.end_run),
                "is malformed (its blocks or histograms do not match its run range: each histogram counts every run once)",
            ));
        }
    }
    let head = &parts[0];
    let mut series: Vec<TimeAccumulator> = head
        .times_s
        .iter()
        .map(|&t| TimeAccumulator::new(t))
        .collect();
    let mut crossings = head.crossings.clone();
    for c in &mut crossings {
        c.first = None;
        c.runs_crossed = 0;
    }
    for p in &parts {
        for (a, (blocks, (h, v))) in series.iter_mut().zip(p.blocks.iter().zip(&p.histograms)) {
            for b in blocks {
                a.block = *b;
                a.close_block(false);
            }
            a.stats.horizontal_hist.merge(h);
            a.stats.vertical_hist.merge(v);
        }
        for (a, b) in crossings.iter_mut().zip(&p.crossings) {
            a.merge(b);
        }
    }
    for a in &series {
        check_finite(a.stats.time_s, &a.stats.moments)?;
    }
    let last = parts.last().expect("not empty");
    Ok(CampaignStats {
        runs: last.end_run,
        seed: head.seed,
        dt_s: head.dt_s,
        samples: head.samples,
        series: series.into_iter().map(|a| a.stats).collect(),
        crossings,
        recorded: Recorded::default(),
    })
}
