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
use std::sync::Arc;

/// Runs per chunk: the unit of parallel work and of ordered merging. A constant, so the
/// partition of runs (and with it every floating-point sum) is the same for any thread count.
pub const CHUNK_RUNS: u64 = 16;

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

/// Memory a campaign may use for its statistics (bytes): the per-output-time statistics
/// (two percentile histograms and five streamed moments) and the chunk results in flight.
/// Runs are streamed, so nothing else grows with the number of runs or the duration.
pub const MAX_MEMORY_BYTES: u64 = 2_000_000_000;

/// Estimated statistics memory (bytes) of a campaign with `n_out` output times and `runs`
/// runs on the current rayon pool: the series, plus one chunk's moments and histogram bins
/// per chunk of a wave in flight.
pub fn memory_bytes(n_out: u64, runs: u64) -> u64 {
    let per_time = (std::mem::size_of::<TimeStats>() + 2 * N_BINS * 8) as u64;
    let chunks = runs
        .div_ceil(CHUNK_RUNS)
        .min(8 * rayon::current_num_threads() as u64);
    let per_chunk_time =
        (N_COMPONENTS * std::mem::size_of::<Moments>()) as u64 + CHUNK_RUNS.min(runs) * 4;
    n_out.saturating_mul(per_time.saturating_add(chunks.saturating_mul(per_chunk_time)))
}

/// The output grid: sample indices at which statistics are taken.
fn output_samples(spec: &CampaignSpec, dt_s: f64) -> Result<Vec<u64>, ValueError> {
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
    let every = ((spec.output_interval_s / dt_s).round() as u64).max(1);
    let n_out = n / every + 2;
    let need = memory_bytes(n_out, spec.runs);
    if need > MAX_MEMORY_BYTES {
        // Smallest interval (whole samples) that fits, for the message.
        let per = memory_bytes(1, spec.runs).max(1);
        let fits = (MAX_MEMORY_BYTES / per).saturating_sub(2).max(1);
        let min_interval_s = (n.div_ceil(fits)) as f64 * dt_s;
        return Err(reject(
            "output_interval_s",
            spec.output_interval_s,
            &format!(
                "gives {n_out} output times over duration_s = {} s, whose statistics need about {:.1} GB, more than the {:.1} GB a campaign may use: use an interval of at least {min_interval_s} s",
                spec.duration_s,
                need as f64 / 1e9,
                MAX_MEMORY_BYTES as f64 / 1e9
            ),
        ));
    }
    let mut out: Vec<u64> = (0..=n / every).map(|j| j * every).collect();
    if *out.last().expect("grid starts at 0") != n {
        out.push(n);
    }
    Ok(out)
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
struct Gauge {
    fixed: Option<Scales>,
}

#[derive(Clone, Copy)]
struct Scales {
    lat: f64,
    lon: f64,
    h: f64,
    rn_h: f64,
    re_h: f64,
    cos_lat: f64,
}

impl Scales {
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

impl Gauge {
    fn new(cfg: &ModelConfig, truth: &NavState) -> Self {
        let fixed = matches!(cfg.trajectory, Trajectory::Stationary).then(|| Scales::of(truth));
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
            None => Scales::of(truth).error_at(lat_rad, lon_rad, height_m),
        }
    }
}

/// Per-run tracker of which limits have been crossed (limits sorted ascending, squared).
struct Limits {
    /// (limit, limit², index into the crossing list), ascending.
    sorted: Vec<(f64, f64, usize)>,
    next: usize,
    /// l²·(1 − 10⁻¹²) of the next limit (∞ when all are crossed): the per-sample test.
    next_l2: f64,
}

impl Limits {
    fn new(limits: &[f64], offset: usize) -> Self {
        let mut sorted: Vec<_> = limits
            .iter()
            .enumerate()
            .map(|(i, &l)| (l, l * l, i + offset))
            .collect();
        sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut l = Self {
            sorted,
            next: 0,
            next_l2: f64::INFINITY,
        };
        l.set_next_l2();
        l
    }

    fn set_next_l2(&mut self) {
        self.next_l2 = self
            .sorted
            .get(self.next)
            .map_or(f64::INFINITY, |&(_, l2, _)| l2 * (1.0 - 1e-12));
    }

    /// Records in `hits` every limit newly exceeded by a magnitude whose square is `m2` and
    /// value `exact()` (computed only near a limit, so that "exceeds" means exactly
    /// `magnitude > limit` as the FMU's latches test it).
    #[inline]
    fn check(&mut self, m2: f64, exact: impl Fn() -> f64, mut hit: impl FnMut(usize)) {
        if m2 < self.next_l2 {
            return;
        }
        while let Some(&(l, l2, idx)) = self.sorted.get(self.next) {
            if m2 < l2 * (1.0 - 1e-12) || exact() <= l {
                break;
            }
            hit(idx);
            self.next += 1;
        }
        self.set_next_l2();
    }
}

/// Statistics of one chunk of runs, merged into the campaign in chunk order.
struct ChunkStats {
    moments: Vec<[Moments; N_COMPONENTS]>,
    /// Bin indices, `[(run * n_out + j) * 2 + {0: horizontal, 1: vertical}]`.
    bins: Vec<u16>,
    crossings: Vec<Crossing>,
    recorded: Recorded,
}

struct Plan<'a> {
    cfg: &'a Arc<ModelConfig>,
    spec: &'a CampaignSpec,
    out: Vec<u64>,
    template: Vec<Crossing>,
}

/// What one run of a chunk tracks while it is stepped.
struct Lane {
    run: u64,
    hl: Limits,
    vl: Limits,
    record: bool,
    rec_h: Vec<f64>,
    rec_d: Vec<f64>,
    e: [f64; 3],
}

/// One chunk on one SIMD path.
struct ChunkKernel<'a, 'p> {
    plan: &'a Plan<'p>,
    chunk: u64,
    progress: &'a (dyn Fn(u64) + Sync),
}

impl Kernel for ChunkKernel<'_, '_> {
    type Output = ChunkStats;
    #[inline(always)]
    fn run<const N: usize>(self) -> ChunkStats
    where
        Lanes<N>: LaneArray<N>,
    {
        self.plan.run_chunk::<N>(self.chunk, self.progress)
    }
}

impl Plan<'_> {
    #[inline(always)]
    fn run_chunk<const N: usize>(&self, chunk: u64, progress: &(dyn Fn(u64) + Sync)) -> ChunkStats
    where
        Lanes<N>: LaneArray<N>,
    {
        let n_out = self.out.len();
        let first = chunk * CHUNK_RUNS;
        let last = (first + CHUNK_RUNS).min(self.spec.runs);
        let mut st = ChunkStats {
            moments: vec![[Moments::new(); N_COMPONENTS]; n_out],
            bins: vec![0; (last - first) as usize * n_out * 2],
            crossings: self.template.clone(),
            recorded: Recorded::default(),
        };
        let n_h = self.spec.horizontal_limits_m.len();
        // Runs go through the model N at a time in SIMD lanes (RunBatch: bit-identical to
        // Run); a short last group repeats its last run in the spare lanes, which are ignored.
        let mut g0 = first;
        while g0 < last {
            let n_lanes = ((last - g0) as usize).min(N);
            let idx: [u64; N] = std::array::from_fn(|i| g0 + i.min(n_lanes - 1) as u64);
            let mut batch = RunBatch::<N>::new(self.cfg.clone(), idx);
            let gauge = Gauge::new(self.cfg, batch.truth().state());
            let mut lanes: Vec<Lane> = (0..n_lanes)
                .map(|i| {
                    let r = idx[i];
                    let record = r < self.spec.record_trajectories;
                    let cap = if record { n_out } else { 0 };
                    Lane {
                        run: r,
                        hl: Limits::new(&self.spec.horizontal_limits_m, 0),
                        vl: Limits::new(&self.spec.vertical_limits_m, n_h),
                        record,
                        rec_h: Vec::with_capacity(cap),
                        rec_d: Vec::with_capacity(cap),
                        e: gauge.error(batch.truth().state(), &batch.ins(i)),
                    }
                })
                .collect();
            let mut k = 0u64;
            for (j, &target) in self.out.iter().enumerate() {
                while k < target {
                    batch.step();
                    k += 1;
                    let truth = batch.truth().state();
                    let [lat, lon, h] = batch.positions();
                    for (i, lane) in lanes.iter_mut().enumerate() {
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
                        lane.hl.check(n * n + ea * ea, || n.hypot(ea), &mut hit);
                        lane.vl.check(d * d, || d.abs(), &mut hit);
                    }
                }
                for lane in lanes.iter_mut() {
                    let e = lane.e;
                    let h = e[0].hypot(e[1]);
                    let v = e[2].abs();
                    let m = &mut st.moments[j];
                    m[Component::North as usize].push(e[0]);
                    m[Component::East as usize].push(e[1]);
                    m[Component::Down as usize].push(e[2]);
                    m[Component::Horizontal as usize].push(h);
                    m[Component::Vertical as usize].push(v);
                    let at = ((lane.run - first) as usize * n_out + j) * 2;
                    st.bins[at] = LogHistogram::bin(h) as u16;
                    st.bins[at + 1] = LogHistogram::bin(v) as u16;
                    if lane.record {
                        lane.rec_h.push(h);
                        lane.rec_d.push(e[2]);
                    }
                }
            }
            for lane in lanes {
                if lane.record {
                    st.recorded.runs.push(lane.run);
                    st.recorded.horizontal_m.push(lane.rec_h);
                    st.recorded.down_m.push(lane.rec_d);
                }
                if lane.run < self.spec.record_finals {
                    st.recorded.finals_ned_m.push(lane.e);
                }
                progress(1);
            }
            g0 += n_lanes as u64;
        }
        st
    }
}

/// Runs the campaign `spec` of configuration `cfg` on the current rayon pool and the
/// process's SIMD path ([`crate::simd::process_path`]), calling `progress(k)` as k more runs
/// finish (from worker threads).
///
/// Errors name the offending field of `spec` (runs = 0, non-positive duration, interval or
/// limit) or a bad `INSCOAST_SIMD`.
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
    if !path.is_available() {
        return Err(reject("simd path", path, "is not available on this CPU"));
    }
    let out = output_samples(spec, cfg.dt_s)?;
    let dt_s = cfg.dt_s;
    let template: Vec<Crossing> = spec
        .horizontal_limits_m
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
        .collect();
    let n_out = out.len();
    let mut stats = CampaignStats {
        runs: spec.runs,
        seed: cfg.seed,
        dt_s,
        samples: *out.last().expect("grid is not empty"),
        series: out
            .iter()
            .map(|&k| TimeStats {
                time_s: k as f64 * dt_s,
                moments: [Moments::new(); N_COMPONENTS],
                horizontal_hist: LogHistogram::default(),
                vertical_hist: LogHistogram::default(),
            })
            .collect(),
        crossings: template.clone(),
        recorded: Recorded::default(),
    };
    let plan = Plan {
        cfg,
        spec,
        out,
        template,
    };
    let n_chunks = spec.runs.div_ceil(CHUNK_RUNS);
    // A wave bounds how many chunk results exist at once; its size does not change the
    // results (the merge is the same left fold over chunks in index order).
    let wave = (8 * rayon::current_num_threads() as u64).max(1);
    let mut c0 = 0;
    while c0 < n_chunks {
        let c1 = (c0 + wave).min(n_chunks);
        let chunks: Vec<ChunkStats> = (c0..c1)
            .into_par_iter()
            .map(|chunk| {
                let k = ChunkKernel {
                    plan: &plan,
                    chunk,
                    progress,
                };
                dispatch(path, k)
            })
            .collect();
        for ch in chunks {
            for (s, m) in stats.series.iter_mut().zip(&ch.moments) {
                for (a, b) in s.moments.iter_mut().zip(m) {
                    *a = a.merge(b);
                }
            }
            for (i, pair) in ch.bins.chunks_exact(2).enumerate() {
                let s = &mut stats.series[i % n_out];
                s.horizontal_hist.counts[pair[0] as usize] += 1;
                s.vertical_hist.counts[pair[1] as usize] += 1;
            }
            for (a, b) in stats.crossings.iter_mut().zip(&ch.crossings) {
                a.merge(b);
            }
            let rec = &mut stats.recorded;
            rec.runs.extend(ch.recorded.runs);
            rec.horizontal_m.extend(ch.recorded.horizontal_m);
            rec.down_m.extend(ch.recorded.down_m);
            rec.finals_ned_m.extend(ch.recorded.finals_ned_m);
        }
        c0 = c1;
    }
    check_finite(&stats)?;
    Ok(stats)
}

/// A campaign whose errors left the range of f64 (a parameter set at the far end of the
/// table over a long coast) is refused, naming the first output time and component, rather
/// than reported with NaN or inf statistics.
fn check_finite(stats: &CampaignStats) -> Result<(), ValueError> {
    const NAMES: [&str; N_COMPONENTS] = ["north", "east", "down", "horizontal", "vertical"];
    for s in &stats.series {
        for (c, m) in s.moments.iter().enumerate() {
            if let Some(x) = [m.mean, m.m2, m.m3, m.m4, m.min, m.max]
                .into_iter()
                .find(|x| !x.is_finite())
            {
                return Err(reject(
                    &format!(
                        "{} position error statistics at t = {} s",
                        NAMES[c], s.time_s
                    ),
                    x,
                    "must be finite: the error outgrew f64 (shorten duration_s, or bring the largest σ or bias nearer the study's values)",
                ));
            }
        }
    }
    Ok(())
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
            let g = Gauge::new(&cfg, run.truth().state());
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
            output_samples(&s, 0.01).unwrap(),
            vec![0, 10, 20, 30, 40, 50, 60, 70, 80, 90, 100, 105]
        );
        s.duration_s = 20.0;
        assert_eq!(output_samples(&s, 0.01).unwrap().len(), 201);
    }
}
