//! The Monte Carlo campaign engine: many [`Run`]s of one configuration, spread over rayon,
//! reduced to streaming statistics.
//!
//! This module owns the study's scenarios (all sources, and each study source alone), the
//! output time grid, the per-time statistics (moments per error component, log-binned
//! histograms for percentile bands), the first time each alert limit is crossed and the
//! optional bounded record of example runs.
//!
//! - **Same physics**: every run is the library's [`Run`], stepped with [`Run::step`]; the
//!   engine only observes it. Run `i` of a campaign under seed `s` is the FMU with
//!   `seed = s`, `run_index = i`.
//! - **Thread-count independence**: runs are cut into fixed chunks of [`CHUNK_RUNS`]
//!   consecutive indices; each chunk accumulates its own moments, and chunks are merged
//!   strictly in index order. Histogram counts and crossing minima are exact integers and
//!   merge in any order. The numbers therefore do not depend on the thread count.
//! - **Flat memory**: chunks are computed in waves of a bounded number and merged as each
//!   wave ends, so memory depends on the output grid, not on the number of runs. Per-run
//!   values are kept only for the first `record_*` runs the caller asks for.
//! - **Crossings** are checked at every IMU sample, not only at output times.

use crate::config::{ModelConfig, Trajectory};
use crate::earth::{meridian_radius_m, transverse_radius_m};
use crate::mechanization::NavState;
use crate::run::RunBatch;
use crate::simd::{Kernel, LaneArray, Lanes, SimdPath, dispatch};
use crate::source::{Source, SourceSet};
use crate::stats::{JarqueBera, Moments, jarque_bera_moments};
use model_description::ValueError;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::any::Any;
use std::sync::Arc;

/// Runs per chunk: the unit of parallel work and of ordered merging. A constant, so the
/// partition of runs (and with it every floating-point sum) is the same for any thread count.
pub const CHUNK_RUNS: u64 = 16;

/// Runs per block: the second level of the fixed reduction tree. Chunks are folded in index
/// order into their block, blocks in index order into the campaign, so a range of whole
/// blocks run elsewhere ([`run_partial`]) merges into the same bits ([`merge_partials`]).
/// A campaign of at most one block folds exactly as a flat fold over its chunks.
pub const BLOCK_RUNS: u64 = 1024;

/// Default output interval (s).
pub const DEFAULT_OUTPUT_INTERVAL_S: f64 = 0.1;

/// A named set of error sources simulated together.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Scenario {
    /// Stable snake-case name (CLI, file names).
    pub name: String,
    /// Human-readable label (tables, figure legends).
    pub label: String,
    pub sources: SourceSet,
}

impl Scenario {
    pub fn new(name: &str, label: &str, sources: SourceSet) -> Self {
        Self {
            name: name.into(),
            label: label.into(),
            sources,
        }
    }

    /// The study's six scenarios: all sources together, then each study source alone
    /// (initial velocity, accelerometers = Gauss–Markov + white, initial attitude, gyros =
    /// Gauss–Markov + white, initial position).
    pub fn study() -> Vec<Scenario> {
        use Source::*;
        vec![
            Scenario::new("all", "all sources", SourceSet::ALL),
            Scenario::new(
                "init_velocity",
                "initial velocity",
                SourceSet::of(&[InitVelocity]),
            ),
            Scenario::new(
                "accelerometers",
                "accelerometers",
                SourceSet::of(&[AccelGaussMarkov, AccelWhite]),
            ),
            Scenario::new(
                "init_attitude",
                "initial attitude",
                SourceSet::of(&[InitAttitude]),
            ),
            Scenario::new(
                "gyros",
                "gyros",
                SourceSet::of(&[GyroGaussMarkov, GyroWhite]),
            ),
            Scenario::new(
                "init_position",
                "initial position",
                SourceSet::of(&[InitPosition]),
            ),
        ]
    }

    /// A scenario by name: one of [`Scenario::study`]'s names, or a [`Source`] name.
    pub fn by_name(name: &str) -> Option<Scenario> {
        Scenario::study()
            .into_iter()
            .find(|s| s.name == name)
            .or_else(|| {
                Source::from_name(name)
                    .map(|s| Scenario::new(s.name(), s.name(), SourceSet::of(&[s])))
            })
    }
}

/// What to run and what to observe.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CampaignSpec {
    /// Number of runs; run indices are `0..runs`.
    pub runs: u64,
    /// Coasting time (s); rounded to whole IMU samples as the FMU does (see
    /// [`samples_in`]).
    pub duration_s: f64,
    /// Interval between output times (s), rounded to a whole number (≥ 1) of IMU samples.
    /// The final sample is always an output time.
    pub output_interval_s: f64,
    /// Horizontal alert limits (m) whose first crossing is tracked.
    pub horizontal_limits_m: Vec<f64>,
    /// Vertical alert limits (m), on |down error|.
    pub vertical_limits_m: Vec<f64>,
    /// Keep the horizontal and vertical error at every output time of the first this many
    /// runs (for figures). Bounded by the caller.
    pub record_trajectories: u64,
    /// Keep the final north/east/down error of the first this many runs.
    pub record_finals: u64,
}

impl CampaignSpec {
    /// `runs` runs of `duration_s`, output every 0.1 s, no limits, nothing recorded.
    pub fn new(runs: u64, duration_s: f64) -> Self {
        Self {
            runs,
            duration_s,
            output_interval_s: DEFAULT_OUTPUT_INTERVAL_S,
            horizontal_limits_m: Vec::new(),
            vertical_limits_m: Vec::new(),
            record_trajectories: 0,
            record_finals: 0,
        }
    }
}

fn reject(variable: &str, value: impl ToString, rule: &str) -> ValueError {
    ValueError {
        variable: variable.into(),
        value: value.to_string(),
        rule: rule.into(),
    }
}

/// Number of whole IMU samples of period `dt_s` in `t_s`: the nearest integer when within
/// 1e-9 of it, else the floor (the FMU's rule for communication points).
pub fn samples_in(t_s: f64, dt_s: f64) -> u64 {
    let x = t_s / dt_s;
    let r = x.round();
    let n = if (x - r).abs() <= 1e-9 * r.max(1.0) {
        r
    } else {
        x.floor()
    };
    n.max(0.0) as u64
}

/// Memory a campaign may use at most (bytes), whichever layout it takes.
pub const MAX_MEMORY_BYTES: u64 = 2_000_000_000;

/// Above this estimate (bytes) a streamed campaign holds every run's state and advances all
/// runs window by window ([`SeriesLayout::TimeMajor`]) instead of holding the whole series.
pub const RUN_MAJOR_MAX_BYTES: u64 = 256_000_000;

/// Memory (bytes) a time-major campaign gives its window of output times in flight.
pub const WINDOW_BYTES: u64 = 32_000_000;

/// Heap a run's state may own beyond its inline size (bytes): the per-source generator
/// streams and their boxed tilt. A generous bound; the estimate is what is stated.
const RUN_HEAP_BYTES: u64 = 512;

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
/// open block's moments.
fn per_time_bytes() -> u64 {
    (std::mem::size_of::<TimeAccumulator>() + 2 * N_BINS * 8) as u64
}

/// Chunks computed at once (a wave) on the current rayon pool.
fn wave_chunks(runs: u64) -> u64 {
    runs.div_ceil(CHUNK_RUNS)
        .clamp(1, 8 * rayon::current_num_threads() as u64)
}

/// Bytes of one chunk's statistics at one output time while its wave is in flight.
fn per_chunk_time_bytes(runs: u64) -> u64 {
    (N_COMPONENTS * std::mem::size_of::<Moments>()) as u64 + CHUNK_RUNS.min(runs) * 4
}

/// Estimated memory (bytes) of `runs` runs over `n_out` output times in `layout`, holding
/// the whole series (`keep_series`) or streaming it, with `blocks` blocks of moments kept
/// per output time (a partial) and the caller's bounded record of runs.
fn estimate_bytes(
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

fn plan_for(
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
        return Err(reject(
            "output_interval_s",
            spec.output_interval_s,
            &format!(
                "gives {n_out} output times over duration_s = {} s, whose statistics need about {:.1} GB held at once, more than the {:.1} GB a campaign may use: use a longer interval (the campaign command streams its series and has no such limit)",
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
    Err(reject(
        "runs",
        runs,
        &format!(
            "over {n_out} output times needs about {:.1} GB holding the series or {:.1} GB holding every run's state ({} bytes a run), more than the {:.1} GB a campaign may use: run fewer runs per process (--run-range, then --merge) or a longer output_interval_s",
            run_major as f64 / 1e9,
            time_major as f64 / 1e9,
            run_state_bytes(),
            MAX_MEMORY_BYTES as f64 / 1e9
        ),
    ))
}

/// The output grid: sample indices at which statistics are taken.
fn output_samples(spec: &CampaignSpec, dt_s: f64) -> Result<Grid, ValueError> {
    if spec.runs == 0 {
        return Err(reject("runs", 0, "must be at least 1"));
    }
    if !(spec.duration_s.is_finite() && spec.duration_s > 0.0) {
        return Err(reject(
            "duration_s",
            spec.duration_s,
            "must be a finite number > 0 (s)",
        ));
    }
    if !(spec.output_interval_s.is_finite() && spec.output_interval_s > 0.0) {
        return Err(reject(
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
            return Err(reject(name, l, "must be a finite number > 0"));
        }
    }
    let n = samples_in(spec.duration_s, dt_s);
    if n == 0 {
        return Err(reject(
            "duration_s",
            spec.duration_s,
            &format!("is shorter than one IMU sample ({dt_s} s)"),
        ));
    }
    if n > 1 << 53 {
        return Err(reject(
            "duration_s",
            spec.duration_s,
            &format!(
                "gives {n} IMU samples, more than 2^53 (the sample count must stay exact in f64)"
            ),
        ));
    }
    let every = ((spec.output_interval_s / dt_s).round() as u64).max(1);
    Ok(Grid { every, samples: n })
}

/// The output times as IMU sample indices: `0, every, 2·every, …` and the final sample,
/// computed on demand so that a long coast needs no table of them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Grid {
    every: u64,
    samples: u64,
}

impl Grid {
    fn len(&self) -> usize {
        (self.samples / self.every + 1 + u64::from(!self.samples.is_multiple_of(self.every)))
            as usize
    }

    /// Sample index of output time `j`.
    fn sample(&self, j: usize) -> u64 {
        (j as u64 * self.every).min(self.samples)
    }

    #[cfg(test)]
    fn to_vec(self) -> Vec<u64> {
        (0..self.len()).map(|j| self.sample(j)).collect()
    }
}

/// Error components tracked at every output time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Component {
    North = 0,
    East = 1,
    Down = 2,
    /// Horizontal magnitude √(N² + E²).
    Horizontal = 3,
    /// Vertical magnitude |D|.
    Vertical = 4,
}

pub const N_COMPONENTS: usize = 5;

/// Log-binned histogram of non-negative magnitudes (m), for percentile bands that merge
/// exactly: bins are 1/32 of an octave (relative width 1.6–3.1 %) from 2⁻¹⁶ m (15 µm) to
/// 2¹⁶ m (65 km), with an underflow bin (which also holds zeros) and an overflow bin.
/// The bin of a value comes from its floating-point exponent and top mantissa bits, so it is
/// exact and cheap.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct LogHistogram {
    pub counts: Vec<u64>,
}

const OCT_LO: i32 = -16;
const OCT_HI: i32 = 16;
const SUB_BITS: u32 = 5;
const SUB: usize = 1 << SUB_BITS;
/// Interior bins plus underflow (index 0) and overflow (last).
const N_BINS: usize = (OCT_HI - OCT_LO) as usize * SUB + 2;

impl Default for LogHistogram {
    fn default() -> Self {
        Self {
            counts: vec![0; N_BINS],
        }
    }
}

impl LogHistogram {
    /// Bin index of `x` (m): 0 below 2⁻¹⁶ (and for zero, negatives or NaN), last above 2¹⁶.
    #[inline]
    pub fn bin(x: f64) -> usize {
        if x.is_nan() || x < f64::powi(2.0, OCT_LO) {
            return 0;
        }
        if x >= f64::powi(2.0, OCT_HI) {
            return N_BINS - 1;
        }
        let bits = x.to_bits();
        let exp = ((bits >> 52) & 0x7ff) as i32 - 1023;
        let sub = ((bits >> (52 - SUB_BITS)) & (SUB as u64 - 1)) as usize;
        1 + (exp - OCT_LO) as usize * SUB + sub
    }

    /// Lower and upper edge (m) of interior bin `i` (1..N_BINS−1).
    pub fn edges(i: usize) -> (f64, f64) {
        let k = i - 1;
        let octave = f64::powi(2.0, OCT_LO + (k / SUB) as i32);
        let sub = (k % SUB) as f64;
        (
            octave * (1.0 + sub / SUB as f64),
            octave * (1.0 + (sub + 1.0) / SUB as f64),
        )
    }

    #[inline]
    pub fn push(&mut self, x: f64) {
        self.counts[Self::bin(x)] += 1;
    }

    pub fn total(&self) -> u64 {
        self.counts.iter().sum()
    }

    pub fn merge(&mut self, o: &LogHistogram) {
        for (a, b) in self.counts.iter_mut().zip(&o.counts) {
            *a += b;
        }
    }

    /// The `p`-quantile (0 ≤ p ≤ 1): linear interpolation inside the bin where the
    /// cumulative count reaches p·n, clamped to the exact `min`/`max` of the values. Its
    /// error is below the bin's relative width (≤ 3.1 %).
    pub fn quantile(&self, p: f64, min: f64, max: f64) -> f64 {
        let n = self.total();
        if n == 0 || min.partial_cmp(&max).is_none_or(|o| o.is_gt()) {
            return f64::NAN;
        }
        let target = p.clamp(0.0, 1.0) * n as f64;
        let mut below = 0u64;
        for (i, &c) in self.counts.iter().enumerate() {
            if c == 0 {
                continue;
            }
            if (below + c) as f64 >= target {
                let (lo, hi) = if i == 0 {
                    (min, min)
                } else if i == N_BINS - 1 {
                    (max, max)
                } else {
                    let (lo, hi) = Self::edges(i);
                    (lo.max(min), hi.min(max))
                };
                let frac = ((target - below as f64) / c as f64).clamp(0.0, 1.0);
                return (lo + (hi - lo) * frac).clamp(min, max);
            }
            below += c;
        }
        max
    }
}

/// Statistics of all runs at one output time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TimeStats {
    pub time_s: f64,
    /// Indexed by [`Component`].
    pub moments: [Moments; N_COMPONENTS],
    pub horizontal_hist: LogHistogram,
    pub vertical_hist: LogHistogram,
}

impl TimeStats {
    pub fn get(&self, c: Component) -> &Moments {
        &self.moments[c as usize]
    }

    /// `p`-quantile of the horizontal error (m), from the histogram.
    pub fn horizontal_quantile_m(&self, p: f64) -> f64 {
        let m = self.get(Component::Horizontal);
        self.horizontal_hist.quantile(p, m.min, m.max)
    }

    /// `p`-quantile of the vertical error |D| (m), from the histogram.
    pub fn vertical_quantile_m(&self, p: f64) -> f64 {
        let m = self.get(Component::Vertical);
        self.vertical_hist.quantile(p, m.min, m.max)
    }
}

/// Which error an alert limit bounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Axis {
    Horizontal,
    Vertical,
}

/// The first crossing of one alert limit over all runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Crossing {
    pub axis: Axis,
    pub limit_m: f64,
    /// Earliest (IMU sample, run index) at which any run's error exceeded the limit; ties
    /// go to the lower run index. `None`: no run crossed.
    pub first: Option<(u64, u64)>,
    /// Number of runs whose error exceeded the limit at some sample.
    pub runs_crossed: u64,
    /// IMU period (s), to turn the sample into a time.
    pub dt_s: f64,
}

impl Crossing {
    /// Time (s) at the end of the first sample at which some run exceeded the limit.
    pub fn first_time_s(&self) -> Option<f64> {
        self.first.map(|(k, _)| k as f64 * self.dt_s)
    }

    /// The run that crossed first.
    pub fn first_run(&self) -> Option<u64> {
        self.first.map(|(_, r)| r)
    }

    fn merge(&mut self, o: &Crossing) {
        self.first = match (self.first, o.first) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
        self.runs_crossed += o.runs_crossed;
    }
}

/// The bounded per-run record, for figures and cross-checks.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Recorded {
    /// Run indices recorded, ascending (`0..k`).
    pub runs: Vec<u64>,
    /// `horizontal_m[r][j]`: horizontal error (m) of recorded run r at output time j.
    pub horizontal_m: Vec<Vec<f64>>,
    /// `vertical_m[r][j]`: signed down error (m).
    pub down_m: Vec<Vec<f64>>,
    /// Final north, east, down error (m) of the first `record_finals` runs.
    pub finals_ned_m: Vec<[f64; 3]>,
}

/// Everything a campaign yields.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CampaignStats {
    pub runs: u64,
    pub seed: u64,
    pub dt_s: f64,
    pub samples: u64,
    /// Per output time, ascending; the last is the final time.
    pub series: Vec<TimeStats>,
    /// Horizontal limits first, then vertical, each in the order given.
    pub crossings: Vec<Crossing>,
    pub recorded: Recorded,
}

impl CampaignStats {
    /// Final time (s).
    pub fn final_time_s(&self) -> f64 {
        self.samples as f64 * self.dt_s
    }

    pub fn final_stats(&self) -> &TimeStats {
        self.series.last().expect("at least one output time")
    }

    /// Jarque–Bera test of the signed north, east and down errors at the final time.
    pub fn final_jarque_bera(&self) -> [JarqueBera; 3] {
        let f = self.final_stats();
        [Component::North, Component::East, Component::Down].map(|c| jarque_bera_moments(f.get(c)))
    }
}

/// Position error (m) N/E/D of the INS against the truth, bit-identical to
/// [`Run::errors`]`().pos_ned_m`, with the truth's radii computed once when it is stationary.
struct PositionError {
    fixed: Option<TruthScales>,
}

#[derive(Clone, Copy)]
struct TruthScales {
    lat: f64,
    lon: f64,
    h: f64,
    rn_h: f64,
    re_h: f64,
    cos_lat: f64,
}

impl TruthScales {
    #[inline]
    fn of(t: &NavState) -> Self {
        let s = t.lat_rad.sin();
        Self {
            lat: t.lat_rad,
            lon: t.lon_rad,
            h: t.height_m,
            rn_h: meridian_radius_m(s) + t.height_m,
            re_h: transverse_radius_m(s) + t.height_m,
            cos_lat: t.lat_rad.cos(),
        }
    }

    /// The same expression, in the same order, as [`crate::run::NavErrors::between`].
    #[inline]
    fn error_at(&self, lat_rad: f64, lon_rad: f64, height_m: f64) -> [f64; 3] {
        [
            (lat_rad - self.lat) * self.rn_h,
            (lon_rad - self.lon) * self.re_h * self.cos_lat,
            -(height_m - self.h),
        ]
    }
}

impl PositionError {
    fn new(cfg: &ModelConfig, truth: &NavState) -> Self {
        let fixed =
            matches!(cfg.trajectory, Trajectory::Stationary).then(|| TruthScales::of(truth));
        Self { fixed }
    }

    #[inline]
    fn error(&self, truth: &NavState, ins: &NavState) -> [f64; 3] {
        self.error_at(truth, ins.lat_rad, ins.lon_rad, ins.height_m)
    }

    #[inline]
    fn error_at(&self, truth: &NavState, lat_rad: f64, lon_rad: f64, height_m: f64) -> [f64; 3] {
        match &self.fixed {
            Some(s) => s.error_at(lat_rad, lon_rad, height_m),
            None => TruthScales::of(truth).error_at(lat_rad, lon_rad, height_m),
        }
    }
}

/// Per-run tracker of which limits have been crossed (limits sorted ascending, squared).
struct Limits {
    /// (limit, limit², index into the crossing list), ascending.
    sorted: Vec<(f64, f64, usize)>,
    next: usize,
}

impl Limits {
    fn new(limits: &[f64], offset: usize) -> Self {
        let mut sorted: Vec<_> = limits
            .iter()
            .enumerate()
            .map(|(i, &l)| (l, l * l, i + offset))
            .collect();
        sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
        Self { sorted, next: 0 }
    }

    /// Records in `hits` every limit newly exceeded by a magnitude whose square is `m2` and
    /// value `exact()` (computed only near a limit, so that "exceeds" means exactly
    /// `magnitude > limit` as the FMU's latches test it).
    #[inline]
    fn check(&mut self, m2: f64, exact: impl Fn() -> f64, mut hit: impl FnMut(usize)) {
        while let Some(&(l, l2, idx)) = self.sorted.get(self.next) {
            if m2 < l2 * (1.0 - 1e-12) || exact() <= l {
                break;
            }
            hit(idx);
            self.next += 1;
        }
    }
}

/// What one run of a chunk tracks while it is stepped.
struct RunTracker {
    run: u64,
    horizontal: Limits,
    vertical: Limits,
    record: bool,
    rec_h: Vec<f64>,
    rec_d: Vec<f64>,
    /// The run's latest N/E/D position error (m).
    e: [f64; 3],
}

/// The live state of one chunk's runs: its batches of `N` lanes, their trackers and the
/// chunk's crossings, kept across windows of output times.
struct ChunkState<const N: usize>
where
    Lanes<N>: LaneArray<N>,
{
    groups: Vec<(RunBatch<N>, PositionError, Vec<RunTracker>)>,
    /// IMU samples every run of the chunk has done.
    samples: u64,
    crossings: Vec<Crossing>,
}

/// One chunk's statistics over one window of output times, folded into the campaign in
/// chunk order; at the chunk's last window also its crossings and record.
struct ChunkWindow {
    /// `moments[j]`: the chunk's moments at output time `j0 + j`.
    moments: Vec<[Moments; N_COMPONENTS]>,
    /// Bin indices, `[(run * w + j) * 2 + {0: horizontal, 1: vertical}]`.
    bins: Vec<u16>,
    finished: Option<(Vec<Crossing>, Recorded)>,
}

/// One output time's statistics while the campaign runs: the total so far, the open block's
/// moments and, for a partial, every closed block's moments.
struct TimeAccumulator {
    stats: TimeStats,
    block: [Moments; N_COMPONENTS],
    blocks: Vec<[Moments; N_COMPONENTS]>,
}

impl TimeAccumulator {
    fn new(time_s: f64) -> Self {
        Self {
            stats: TimeStats {
                time_s,
                moments: [Moments::new(); N_COMPONENTS],
                horizontal_hist: LogHistogram::default(),
                vertical_hist: LogHistogram::default(),
            },
            block: [Moments::new(); N_COMPONENTS],
            blocks: Vec::new(),
        }
    }

    /// Ends the open block: into the total (one machine) or kept apart (a partial).
    fn close_block(&mut self, keep_blocks: bool) {
        let block = std::mem::replace(&mut self.block, [Moments::new(); N_COMPONENTS]);
        if keep_blocks {
            self.blocks.push(block);
        } else {
            for (a, b) in self.stats.moments.iter_mut().zip(&block) {
                *a = a.merge(b);
            }
        }
    }
}

/// The campaign being run: its configuration, grid and run range.
struct Engine<'a> {
    cfg: &'a Arc<ModelConfig>,
    spec: &'a CampaignSpec,
    grid: Grid,
    template: Vec<Crossing>,
    /// First run index (a multiple of [`BLOCK_RUNS`]) and one past the last.
    first_run: u64,
    end_run: u64,
}

/// One chunk advanced through one window on one SIMD path.
struct AdvanceKernel<'a, 'e> {
    engine: &'a Engine<'e>,
    slot: &'a mut Option<AnyChunk>,
    chunk: u64,
    window: std::ops::Range<usize>,
    progress: &'a (dyn Fn(u64) + Sync),
}

impl Kernel for AdvanceKernel<'_, '_> {
    type Output = ChunkWindow;
    #[inline(always)]
    fn run<const N: usize>(self) -> ChunkWindow
    where
        Lanes<N>: LaneArray<N>,
    {
        if self.slot.is_none() {
            *self.slot = Some(AnyChunk::wrap(self.engine.chunk_state::<N>(self.chunk)));
        }
        let state = self.slot.as_mut().and_then(AnyChunk::get::<N>);
        let Some(state) = state else {
            unreachable!("a campaign keeps one SIMD path, so one lane count, from start to end")
        };
        let mut w = self.engine.advance(state, self.chunk, self.window.clone());
        if self.window.end == self.engine.grid.len() {
            let done = self.slot.take().and_then(AnyChunk::into::<N>);
            let Some(done) = done else {
                unreachable!("the state was created above")
            };
            w.finished = Some(self.engine.finish(done, self.progress));
        }
        w
    }
}

/// A chunk's state kept between windows, for the lane counts the SIMD paths use (a concrete
/// type, so that it moves between worker threads).
enum AnyChunk {
    Four(ChunkState<4>),
    Eight(ChunkState<8>),
}

impl AnyChunk {
    fn wrap<const N: usize>(st: ChunkState<N>) -> Self
    where
        Lanes<N>: LaneArray<N>,
    {
        let b: Box<dyn Any> = Box::new(st);
        match b.downcast::<ChunkState<4>>() {
            Ok(s) => AnyChunk::Four(*s),
            Err(b) => match b.downcast::<ChunkState<8>>() {
                Ok(s) => AnyChunk::Eight(*s),
                Err(_) => unreachable!("the SIMD paths use 4 or 8 lanes"),
            },
        }
    }

    fn get<const N: usize>(&mut self) -> Option<&mut ChunkState<N>>
    where
        Lanes<N>: LaneArray<N>,
    {
        let any: &mut dyn Any = match self {
            AnyChunk::Four(s) => s,
            AnyChunk::Eight(s) => s,
        };
        any.downcast_mut::<ChunkState<N>>()
    }

    fn into<const N: usize>(self) -> Option<ChunkState<N>>
    where
        Lanes<N>: LaneArray<N>,
    {
        let any: Box<dyn Any> = match self {
            AnyChunk::Four(s) => Box::new(s),
            AnyChunk::Eight(s) => Box::new(s),
        };
        any.downcast::<ChunkState<N>>().ok().map(|b| *b)
    }
}

impl Engine<'_> {
    fn chunk_runs(&self, chunk: u64) -> std::ops::Range<u64> {
        let first = self.first_run + chunk * CHUNK_RUNS;
        first..(first + CHUNK_RUNS).min(self.end_run)
    }

    fn chunk_state<const N: usize>(&self, chunk: u64) -> ChunkState<N>
    where
        Lanes<N>: LaneArray<N>,
    {
        let runs = self.chunk_runs(chunk);
        let n_h = self.spec.horizontal_limits_m.len();
        let cap = self.grid.len();
        // Runs go through the model N at a time in SIMD lanes (RunBatch: bit-identical to
        // Run); a short last group repeats its last run in the spare lanes, which are ignored.
        let mut groups = Vec::new();
        let mut g0 = runs.start;
        while g0 < runs.end {
            let n_lanes = ((runs.end - g0) as usize).min(N);
            let idx: [u64; N] = std::array::from_fn(|i| g0 + i.min(n_lanes - 1) as u64);
            let batch = RunBatch::<N>::new(self.cfg.clone(), idx);
            let gauge = PositionError::new(self.cfg, batch.truth().state());
            let trackers = (0..n_lanes)
                .map(|i| {
                    let r = idx[i];
                    let record = r < self.spec.record_trajectories;
                    let cap = if record { cap } else { 0 };
                    RunTracker {
                        run: r,
                        horizontal: Limits::new(&self.spec.horizontal_limits_m, 0),
                        vertical: Limits::new(&self.spec.vertical_limits_m, n_h),
                        record,
                        rec_h: Vec::with_capacity(cap),
                        rec_d: Vec::with_capacity(cap),
                        e: gauge.error(batch.truth().state(), &batch.ins(i)),
                    }
                })
                .collect();
            groups.push((batch, gauge, trackers));
            g0 += n_lanes as u64;
        }
        ChunkState {
            groups,
            samples: 0,
            crossings: self.template.clone(),
        }
    }

    /// Steps the chunk's runs through the output times `window`, group after group, and
    /// takes the chunk's statistics at each (runs in index order at every time).
    #[inline(always)]
    fn advance<const N: usize>(
        &self,
        st: &mut ChunkState<N>,
        chunk: u64,
        window: std::ops::Range<usize>,
    ) -> ChunkWindow
    where
        Lanes<N>: LaneArray<N>,
    {
        let w = window.len();
        let runs = self.chunk_runs(chunk);
        let mut out = ChunkWindow {
            moments: vec![[Moments::new(); N_COMPONENTS]; w],
            bins: vec![0; (runs.end - runs.start) as usize * w * 2],
            finished: None,
        };
        let start = st.samples;
        for (batch, gauge, trackers) in &mut st.groups {
            let mut k = start;
            for (jj, j) in window.clone().enumerate() {
                let target = self.grid.sample(j);
                while k < target {
                    batch.step();
                    k += 1;
                    let truth = batch.truth().state();
                    let [lat, lon, h] = batch.positions();
                    for (i, lane) in trackers.iter_mut().enumerate() {
                        let e = gauge.error_at(truth, lat[i], lon[i], h[i]);
                        lane.e = e;
                        let r = lane.run;
                        let crossings = &mut st.crossings;
                        let mut hit = |idx: usize| {
                            let c = &mut crossings[idx];
                            c.runs_crossed += 1;
                            if c.first.is_none_or(|f| (k, r) < f) {
                                c.first = Some((k, r));
                            }
                        };
                        let (n, ea, d) = (e[0], e[1], e[2]);
                        lane.horizontal
                            .check(n * n + ea * ea, || n.hypot(ea), &mut hit);
                        lane.vertical.check(d * d, || d.abs(), &mut hit);
                    }
                }
                for lane in trackers.iter_mut() {
                    let e = lane.e;
                    let h = e[0].hypot(e[1]);
                    let v = e[2].abs();
                    let m = &mut out.moments[jj];
                    m[Component::North as usize].push(e[0]);
                    m[Component::East as usize].push(e[1]);
                    m[Component::Down as usize].push(e[2]);
                    m[Component::Horizontal as usize].push(h);
                    m[Component::Vertical as usize].push(v);
                    let at = ((lane.run - runs.start) as usize * w + jj) * 2;
                    out.bins[at] = LogHistogram::bin(h) as u16;
                    out.bins[at + 1] = LogHistogram::bin(v) as u16;
                    if lane.record {
                        lane.rec_h.push(h);
                        lane.rec_d.push(e[2]);
                    }
                }
            }
            st.samples = k;
        }
        out
    }

    /// The chunk's crossings and record once its runs have reached the final sample.
    fn finish<const N: usize>(
        &self,
        st: ChunkState<N>,
        progress: &(dyn Fn(u64) + Sync),
    ) -> (Vec<Crossing>, Recorded)
    where
        Lanes<N>: LaneArray<N>,
    {
        let mut rec = Recorded::default();
        for (_, _, trackers) in st.groups {
            for lane in trackers {
                if lane.record {
                    rec.runs.push(lane.run);
                    rec.horizontal_m.push(lane.rec_h);
                    rec.down_m.push(lane.rec_d);
                }
                if lane.run < self.spec.record_finals {
                    rec.finals_ned_m.push(lane.e);
                }
                progress(1);
            }
        }
        (st.crossings, rec)
    }

    /// Runs every chunk of the range in `layout` on `path` and folds the statistics in the
    /// fixed tree: chunks in index order into their block, blocks in index order into the
    /// total (or kept apart when `keep_blocks`). Each finished output time is checked,
    /// handed to `sink` and kept if `keep_series` (else only the first and last are kept).
    #[allow(clippy::too_many_arguments)]
    fn drive(
        &self,
        path: SimdPath,
        layout: SeriesLayout,
        keep_series: bool,
        keep_blocks: bool,
        progress: &(dyn Fn(u64) + Sync),
        sink: &mut dyn FnMut(&TimeStats) -> Result<(), String>,
    ) -> Result<Driven, StreamError> {
        let n_out = self.grid.len();
        let window = match layout {
            SeriesLayout::RunMajor => n_out,
            SeriesLayout::TimeMajor { window } => window.max(1),
        };
        let n_chunks = (self.end_run - self.first_run).div_ceil(CHUNK_RUNS);
        let chunks_per_block = BLOCK_RUNS / CHUNK_RUNS;
        // A wave bounds how many chunk results exist at once; its size does not change the
        // results (the fold is the same over chunks in index order).
        let wave = wave_chunks(self.end_run - self.first_run);
        let mut states: Vec<Option<AnyChunk>> = Vec::new();
        states.resize_with(n_chunks as usize, || None);
        let mut driven = Driven {
            series: Vec::new(),
            crossings: self.template.clone(),
            recorded: Recorded::default(),
        };
        let mut last = None;
        let mut j0 = 0;
        while j0 < n_out {
            let j1 = (j0 + window).min(n_out);
            let mut acc: Vec<TimeAccumulator> = (j0..j1)
                .map(|j| TimeAccumulator::new(self.grid.sample(j) as f64 * self.cfg.dt_s))
                .collect();
            let mut c0 = 0;
            while c0 < n_chunks {
                let c1 = (c0 + wave).min(n_chunks);
                let results: Vec<ChunkWindow> = states[c0 as usize..c1 as usize]
                    .par_iter_mut()
                    .enumerate()
                    .map(|(i, slot)| {
                        let k = AdvanceKernel {
                            engine: self,
                            slot,
                            chunk: c0 + i as u64,
                            window: j0..j1,
                            progress,
                        };
                        dispatch(path, k)
                    })
                    .collect();
                for (i, ch) in results.into_iter().enumerate() {
                    let c = c0 + i as u64;
                    for (a, m) in acc.iter_mut().zip(&ch.moments) {
                        for (x, y) in a.block.iter_mut().zip(m) {
                            *x = x.merge(y);
                        }
                    }
                    let w = j1 - j0;
                    for (i, pair) in ch.bins.chunks_exact(2).enumerate() {
                        let s = &mut acc[i % w].stats;
                        s.horizontal_hist.counts[pair[0] as usize] += 1;
                        s.vertical_hist.counts[pair[1] as usize] += 1;
                    }
                    if (c + 1).is_multiple_of(chunks_per_block) || c + 1 == n_chunks {
                        for a in &mut acc {
                            a.close_block(keep_blocks);
                        }
                    }
                    if let Some((crossings, rec)) = ch.finished {
                        for (a, b) in driven.crossings.iter_mut().zip(&crossings) {
                            a.merge(b);
                        }
                        let r = &mut driven.recorded;
                        r.runs.extend(rec.runs);
                        r.horizontal_m.extend(rec.horizontal_m);
                        r.down_m.extend(rec.down_m);
                        r.finals_ned_m.extend(rec.finals_ned_m);
                    }
                }
                c0 = c1;
            }
            for a in acc {
                if keep_blocks {
                    for b in &a.blocks {
                        check_finite(a.stats.time_s, b).map_err(StreamError::Campaign)?;
                    }
                } else {
                    check_finite(a.stats.time_s, &a.stats.moments)
                        .map_err(StreamError::Campaign)?;
                }
                sink(&a.stats).map_err(StreamError::Sink)?;
                if keep_series || driven.series.is_empty() {
                    driven.series.push(a);
                } else {
                    last = Some(a);
                }
            }
            j0 = j1;
        }
        driven.series.extend(last);
        Ok(driven)
    }
}

/// What [`Engine::drive`] yields.
struct Driven {
    series: Vec<TimeAccumulator>,
    crossings: Vec<Crossing>,
    recorded: Recorded,
}

/// Why a streamed campaign stopped.
#[derive(Debug, Clone, PartialEq)]
pub enum StreamError {
    /// A bad specification, or statistics that left the range of f64 (naming the time and
    /// the statistic).
    Campaign(ValueError),
    /// The sink refused a time (for example a write failed); its message.
    Sink(String),
}

impl std::fmt::Display for StreamError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StreamError::Campaign(e) => e.fmt(f),
            StreamError::Sink(s) => f.write_str(s),
        }
    }
}

impl std::error::Error for StreamError {}

impl From<ValueError> for StreamError {
    fn from(e: ValueError) -> Self {
        StreamError::Campaign(e)
    }
}

fn crossing_template(spec: &CampaignSpec, dt_s: f64) -> Vec<Crossing> {
    spec.horizontal_limits_m
        .iter()
        .map(|&l| (Axis::Horizontal, l))
        .chain(spec.vertical_limits_m.iter().map(|&l| (Axis::Vertical, l)))
        .map(|(axis, limit_m)| Crossing {
            axis,
            limit_m,
            first: None,
            runs_crossed: 0,
            dt_s,
        })
        .collect()
}

fn engine<'a>(
    path: SimdPath,
    cfg: &'a Arc<ModelConfig>,
    spec: &'a CampaignSpec,
    runs: std::ops::Range<u64>,
) -> Result<Engine<'a>, ValueError> {
    if !path.is_available() {
        return Err(reject("simd path", path, "is not available on this CPU"));
    }
    let grid = output_samples(spec, cfg.dt_s)?;
    Ok(Engine {
        cfg,
        spec,
        grid,
        template: crossing_template(spec, cfg.dt_s),
        first_run: runs.start,
        end_run: runs.end,
    })
}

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
    .map_err(|e| match e {
        StreamError::Campaign(e) => e,
        StreamError::Sink(_) => unreachable!("the sink above accepts every time"),
    })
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
fn check_finite(time_s: f64, moments: &[Moments; N_COMPONENTS]) -> Result<(), ValueError> {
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
            return Err(reject(
                &format!("{} position error {what} at t = {time_s} s", NAMES[c]),
                x,
                "must be finite: the error outgrew f64 (the free-inertial vertical channel e-folds every ~570 s; shorten duration_s, or bring the largest σ or bias nearer the study's values)",
            ));
        }
    }
    Ok(())
}

/// The statistics of a range of runs, to be merged with the other ranges' into exactly the
/// [`CampaignStats`] one machine computes (see [`merge_partials`]). The moments are kept per
/// block of [`BLOCK_RUNS`] runs, because the engine folds blocks in index order and a fold
/// of floating-point merges is only reproduced by the same fold; histograms and crossings
/// are integers and minima, summed as they come.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CampaignPartial {
    /// First run index (a multiple of [`BLOCK_RUNS`]).
    pub first_run: u64,
    /// One past the last run index.
    pub end_run: u64,
    /// The configuration's seed.
    pub seed: u64,
    /// IMU period (s).
    pub dt_s: f64,
    /// IMU samples per run.
    pub samples: u64,
    /// Output times (s), ascending.
    pub times_s: Vec<f64>,
    /// `blocks[j][b]`: the moments of block `b` of the range at output time `j`.
    pub blocks: Vec<Vec<[Moments; N_COMPONENTS]>>,
    /// Horizontal and vertical histograms of the range, per output time.
    pub histograms: Vec<(LogHistogram, LogHistogram)>,
    /// The range's crossings, as [`CampaignStats::crossings`].
    pub crossings: Vec<Crossing>,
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
        return Err(reject(
            "run range start",
            runs.start,
            &format!(
                "must be a multiple of {BLOCK_RUNS} (the block of runs the engine reduces in a fixed order)"
            ),
        ));
    }
    if runs.start >= runs.end || runs.end > spec.runs {
        return Err(reject(
            "run range",
            format!("{}..{}", runs.start, runs.end),
            &format!(
                "must be a non-empty half-open range within 0..{} (the campaign's runs)",
                spec.runs
            ),
        ));
    }
    if spec.record_trajectories > 0 || spec.record_finals > 0 {
        return Err(reject(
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
        .map_err(|e| match e {
            StreamError::Campaign(e) => e,
            StreamError::Sink(_) => unreachable!("the sink above accepts every time"),
        })?;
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
        return Err(reject("partials", 0, "at least one is needed"));
    }
    parts.sort_by_key(|p| p.first_run);
    let head = &parts[0];
    if head.first_run != 0 {
        return Err(reject(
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
            return Err(reject("run ranges", ranges, "must not overlap"));
        }
        if b.first_run > a.end_run {
            return Err(reject(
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
                return Err(reject(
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
            && p.histograms
                .iter()
                .all(|(h, v)| h.counts.len() == N_BINS && v.counts.len() == N_BINS);
        if !shape_ok || !p.first_run.is_multiple_of(BLOCK_RUNS) {
            return Err(reject(
                "partial",
                format!("{}..{}", p.first_run, p.end_run),
                "is malformed (its blocks or histograms do not match its run range)",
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

/// A [`ModelConfig`] of `p` restricted to `scenario`'s sources (full Earth model, no defect).
pub fn scenario_config(
    p: &model_description::Parameters,
    scenario: &Scenario,
) -> Result<Arc<ModelConfig>, ValueError> {
    ModelConfig::with_options(p, scenario.sources, Default::default()).map(Arc::new)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run::Run;
    use model_description::Parameters;

    fn cfg(sources: SourceSet) -> Arc<ModelConfig> {
        Arc::new(
            ModelConfig::with_options(&Parameters::default(), sources, Default::default()).unwrap(),
        )
    }

    #[test]
    fn histogram_bins_are_ordered_and_quantiles_close() {
        let mut last = 0;
        let mut x = 1e-6;
        while x < 1e6 {
            let b = LogHistogram::bin(x);
            assert!(b >= last, "bins must not decrease: {x}");
            if b > 0 && b < N_BINS - 1 {
                let (lo, hi) = LogHistogram::edges(b);
                assert!(lo <= x && x < hi, "{x} not in [{lo}, {hi})");
            }
            last = b;
            x *= 1.001;
        }
        assert_eq!(LogHistogram::bin(0.0), 0);
        assert_eq!(LogHistogram::bin(f64::NAN), 0);
        assert_eq!(LogHistogram::bin(1e9), N_BINS - 1);
        // Quantiles of 1..=1000 against the exact order statistics.
        let mut h = LogHistogram::default();
        (1..=1000).for_each(|i| h.push(i as f64));
        for (p, exact) in [(0.05, 50.0), (0.5, 500.0), (0.95, 950.0)] {
            let q = h.quantile(p, 1.0, 1000.0);
            assert!((q - exact).abs() / exact < 0.031, "p = {p}: {q} vs {exact}");
        }
    }

    #[test]
    fn gauge_is_bit_identical_to_run_errors() {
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
}
