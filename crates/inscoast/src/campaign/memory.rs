//! The memory plan of a campaign: its output grid, the layout its series takes
//! (run-major or time-major) and the bytes that layout needs, stated before the first run.

use super::*;

/// Memory a campaign may use at most (bytes), whichever layout it takes.
pub const MAX_MEMORY_BYTES: u64 = 2_000_000_000;

/// Above this estimate (bytes) a streamed campaign holds every run's state and advances all
/// runs window by window ([`SeriesLayout::TimeMajor`]) instead of holding the whole series.
pub const RUN_MAJOR_MAX_BYTES: u64 = 256_000_000;

/// Memory (bytes) a time-major campaign gives its window of output times in flight.
pub const WINDOW_BYTES: u64 = 32_000_000;

/// Heap a run's state may own beyond its inline size (bytes): the per-source generator
/// streams and their boxed tilt. A generous bound; the estimate is what is stated.
pub(super) const RUN_HEAP_BYTES: u64 = 512;

/// How a campaign holds its time series while it runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SeriesLayout {
    /// Each chunk of runs is stepped through the whole coast in turn, and the statistics of
    /// every output time are held until the end: memory grows with the output times, not
    /// with the runs.
    RunMajor,
    /// Every run's state is held and all runs advance together through windows of `window`
    /// output times; each finished time is handed on and dropped: memory grows with the
    /// runs, not with the duration.
    TimeMajor {
        /// Output times per window (≥ 1).
        window: usize,
    },
}

/// A campaign's memory plan: its layout and the memory it is estimated to need.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MemoryPlan {
    /// The layout the campaign takes.
    pub layout: SeriesLayout,
    /// Estimated peak memory of the statistics and run states (bytes).
    pub bytes: u64,
    /// Number of output times.
    pub output_times: u64,
}

/// Bytes one run's state takes in a time-major campaign (inline batch state, its trackers
/// and a bound on its heap).
pub fn run_state_bytes() -> u64 {
    (std::mem::size_of::<RunBatch<8>>() / 8 + std::mem::size_of::<RunTracker>()) as u64
        + RUN_HEAP_BYTES
}

/// Bytes of one output time's accumulated statistics: two histograms, the total and the
/// open block's moments. The histograms are counted at their full width of bins, a bound:
/// they hold only the span of bins their values fall in.
pub(super) fn per_time_bytes() -> u64 {
    (std::mem::size_of::<TimeAccumulator>() + 2 * N_BINS * 8) as u64
}

/// Chunks computed at once (a wave) on the current rayon pool.
pub(super) fn wave_chunks(runs: u64) -> u64 {
    runs.div_ceil(CHUNK_RUNS)
        .clamp(1, 8 * rayon::current_num_threads() as u64)
}

/// Bytes of one chunk's statistics at one output time while its wave is in flight.
pub(super) fn per_chunk_time_bytes(runs: u64) -> u64 {
    (N_COMPONENTS * std::mem::size_of::<Moments>()) as u64 + CHUNK_RUNS.min(runs) * 4
}

/// Estimated memory (bytes) of `runs` runs over `n_out` output times in `layout`, holding
/// the whole series (`keep_series`) or streaming it, with `blocks` blocks of moments kept
/// per output time (a partial) and the caller's bounded record of runs.
pub(super) fn estimate_bytes(
    layout: SeriesLayout,
    n_out: u64,
    runs: u64,
    keep_series: bool,
    blocks: u64,
    recorded: u64,
) -> u64 {
    let wave = wave_chunks(runs);
    let in_flight =
        per_time_bytes().saturating_add(wave.saturating_mul(per_chunk_time_bytes(runs)));
    let kept_block = (N_COMPONENTS * std::mem::size_of::<Moments>()) as u64;
    let kept = if keep_series {
        n_out.saturating_mul(per_time_bytes().saturating_add(blocks.saturating_mul(kept_block)))
    } else {
        0
    };
    let states = match layout {
        SeriesLayout::RunMajor => wave.saturating_mul(CHUNK_RUNS.min(runs)),
        SeriesLayout::TimeMajor { .. } => runs,
    }
    .saturating_mul(run_state_bytes());
    let window = match layout {
        SeriesLayout::RunMajor => n_out,
        SeriesLayout::TimeMajor { window } => window as u64,
    };
    window
        .saturating_mul(in_flight)
        .saturating_add(kept)
        .saturating_add(states)
        .saturating_add(recorded)
}

/// The memory plan of campaign `spec` at IMU period `dt_s` on the current rayon pool:
/// run-major when the whole series is wanted (`keep_series`) or needs at most
/// [`RUN_MAJOR_MAX_BYTES`], else time-major with a window of [`WINDOW_BYTES`]. Refused, with
/// the memory either layout would need, when neither fits in [`MAX_MEMORY_BYTES`].
pub fn memory_plan(
    spec: &CampaignSpec,
    dt_s: f64,
    keep_series: bool,
) -> Result<MemoryPlan, ValueError> {
    let n_out = output_samples(spec, dt_s)?.len() as u64;
    plan_for(spec, n_out, keep_series, 0)
}

pub(super) fn plan_for(
    spec: &CampaignSpec,
    n_out: u64,
    keep_series: bool,
    blocks: u64,
) -> Result<MemoryPlan, ValueError> {
    let runs = spec.runs;
    let recorded = spec
        .record_trajectories
        .min(runs)
        .saturating_mul(n_out.saturating_mul(16))
        .saturating_add(spec.record_finals.min(runs).saturating_mul(24));
    let est = |layout| estimate_bytes(layout, n_out, runs, keep_series, blocks, recorded);
    let run_major = est(SeriesLayout::RunMajor);
    let plan = |layout, bytes| MemoryPlan {
        layout,
        bytes,
        output_times: n_out,
    };
    if keep_series || run_major <= RUN_MAJOR_MAX_BYTES {
        if run_major <= MAX_MEMORY_BYTES {
            return Ok(plan(SeriesLayout::RunMajor, run_major));
        }
        // A partial keeps every block's statistics, so its runs count as much as its times.
        let advice = if blocks > 0 {
            "use a longer interval or a shorter run range (--run-range: a partial keeps the statistics of every block of runs)"
        } else {
            "use a longer interval (the campaign command streams its series and has no such limit)"
        };
        return Err(ValueError::new(
            "output_interval_s",
            spec.output_interval_s,
            format!(
                "gives {n_out} output times over duration_s = {} s, whose statistics need about {:.1} GB held at once, more than the {:.1} GB a campaign may use: {advice}",
                spec.duration_s,
                run_major as f64 / 1e9,
                MAX_MEMORY_BYTES as f64 / 1e9
            ),
        ));
    }
    let per_window_time = per_time_bytes() + wave_chunks(runs) * per_chunk_time_bytes(runs);
    let window = (WINDOW_BYTES / per_window_time).clamp(1, n_out) as usize;
    let layout = SeriesLayout::TimeMajor { window };
    let time_major = est(layout);
    if time_major <= MAX_MEMORY_BYTES {
        return Ok(plan(layout, time_major));
    }
    Err(ValueError::new(
        "runs",
        runs,
        format!(
            "over {n_out} output times needs about {:.1} GB holding the series or {:.1} GB holding every run's state ({} bytes a run), more than the {:.1} GB a campaign may use: run fewer runs per process (--run-range, then --merge) or a longer output_interval_s",
            run_major as f64 / 1e9,
            time_major as f64 / 1e9,
            run_state_bytes(),
            MAX_MEMORY_BYTES as f64 / 1e9
        ),
    ))
}

/// The output grid: sample indices at which statistics are taken.
pub(super) fn output_samples(spec: &CampaignSpec, dt_s: f64) -> Result<Grid, ValueError> {
    if spec.runs == 0 {
        return Err(ValueError::new("runs", 0, "must be at least 1"));
    }
    if !(spec.duration_s.is_finite() && spec.duration_s > 0.0) {
        return Err(ValueError::new(
            "duration_s",
            spec.duration_s,
            "must be a finite number > 0 (s)",
        ));
    }
    if !(spec.output_interval_s.is_finite() && spec.output_interval_s > 0.0) {
        return Err(ValueError::new(
            "output_interval_s",
            spec.output_interval_s,
            "must be a finite number > 0 (s)",
        ));
    }
    for (name, limits) in [
        ("horizontal limit (m)", &spec.horizontal_limits_m),
        ("vertical limit (m)", &spec.vertical_limits_m),
    ] {
        if let Some(l) = limits.iter().find(|l| !(l.is_finite() && **l > 0.0)) {
            return Err(ValueError::new(name, l, "must be a finite number > 0"));
        }
    }
    let n = samples_in(spec.duration_s, dt_s);
    if n == 0 {
        return Err(ValueError::new(
            "duration_s",
            spec.duration_s,
            format!("is shorter than one IMU sample ({dt_s} s)"),
        ));
    }
    if n > 1 << 53 {
        // The count as a real: beyond u64 the integer count saturates and would be wrong.
        let count = Value::Real((spec.duration_s / dt_s).floor());
        return Err(ValueError::new(
            "duration_s",
            spec.duration_s,
            format!(
                "gives {count} IMU samples, more than 2^53 (the sample count must stay exact in f64)"
            ),
        ));
    }
    let every = (spec.output_interval_s / dt_s).round();
    if every < 1.0 {
        // Output times fall on IMU samples: a shorter interval would silently become one.
        return Err(ValueError::new(
            "output_interval_s",
            spec.output_interval_s,
            format!("is shorter than half an IMU sample ({dt_s} s): outputs fall on IMU samples"),
        ));
    }
    Ok(Grid {
        every: every as u64,
        samples: n,
    })
}

/// The output times as IMU sample indices: `0, every, 2·every, …` and the final sample,
/// computed on demand so that a long coast needs no table of them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Grid {
    pub(super) every: u64,
    pub(super) samples: u64,
}

impl Grid {
    pub(super) fn len(&self) -> usize {
        (self.samples / self.every + 1 + u64::from(!self.samples.is_multiple_of(self.every)))
            as usize
    }

    /// Sample index of output time `j`.
    pub(super) fn sample(&self, j: usize) -> u64 {
        (j as u64 * self.every).min(self.samples)
    }

    #[cfg(test)]
    pub(super) fn to_vec(self) -> Vec<u64> {
        (0..self.len()).map(|j| self.sample(j)).collect()
    }
}
