//! The estimator: runs of the full nonlinear model under a [`Proposal`] (or the nominal
//! measure), streamed in fixed chunks, reduced to weighted exceedance sums.
//!
//! For each run i with likelihood ratio w_i = p(x_i)/q(x_i) and event indicator 1_i,
//! p̂ = Σ w_i 1_i / N, its standard error is the sample standard deviation of w_i 1_i over
//! √N, and the effective sample size is Kish's (Σ w_i 1_i)² / Σ (w_i 1_i)² — the number of
//! equally weighted hits the estimate is worth (for plain Monte Carlo, the hit count).
//! Events: P_at(L, t) = P(|e(t)| > L) at an estimate time, P_by(L, t) = P(|e(t_k)| > L for
//! some IMU sample t_k ≤ t). Horizontal |e| is √(N² + E²), vertical |D|; "exceeds" is strict,
//! as the FMU's latches test it.
//!
//! Determinism: runs are cut into chunks of [`CHUNK_RUNS`] consecutive indices, each chunk
//! sums in run order and chunks merge in index order, so every bit is independent of the
//! thread count; a run's draws come from its own (seed, run, source) streams and its
//! mixture component from a stream of its own. Memory is flat in the number of runs.

use super::proposal::Proposal;
use crate::campaign::{Axis, CHUNK_RUNS, MAX_MEMORY_BYTES, TruthScales, samples_in};
use crate::config::{ModelConfig, Trajectory};
use crate::math;
use crate::rng::Streams;
use crate::run::{Run, RunBatch};
use crate::simd::{Kernel, LaneCount, SimdPath, SupportedLanes, dispatch};
use model_description::ValueError;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Which exceedance event.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Event {
    /// The error exceeds the limit at the time.
    At,
    /// The error has exceeded the limit at some IMU sample up to the time (first crossing).
    By,
}

/// The most estimate times a run set observes. Every chunk keeps sums per limit and time,
/// and the proposal a mixture component per direction and time; 3000 times over 30 s took
/// 1.7 s and 37 MB here, 30 000 over 300 s 106 s and 300 MB, so ten thousand keeps a run
/// set within minutes and a few hundred MB.
pub const MAX_TIMES: usize = 10_000;

/// What a run set observes.
#[derive(Debug, Clone, PartialEq)]
pub struct IsSpec {
    /// Number of runs; run indices `0..runs`.
    pub runs: u64,
    /// Estimate times (s), ascending, > 0, each rounded to whole IMU samples; the runs last
    /// until the last one.
    pub times_s: Vec<f64>,
    /// Horizontal alert limits (m), each estimated at every time.
    pub horizontal_limits_m: Vec<f64>,
    /// Vertical alert limits (m), each estimated at every time.
    pub vertical_limits_m: Vec<f64>,
}

impl IsSpec {
    /// Bytes (about) that one chunk's sums take in memory and in a partial file: a run range
    /// keeps one such set per [`CHUNK_RUNS`] runs, so that parts merge in index order.
    pub fn chunk_sums_bytes(&self) -> u64 {
        let limits = self.horizontal_limits_m.len() + self.vertical_limits_m.len();
        let n_sums = limits * self.times_s.len() * 2;
        (n_sums * std::mem::size_of::<Sums>() + std::mem::size_of::<ChunkSums>()) as u64
    }

    /// The estimate times as IMU sample indices, checked.
    pub fn samples(&self, dt_s: f64) -> Result<Vec<u64>, ValueError> {
        if self.runs < 2 {
            return Err(ValueError::new("runs", self.runs, "must be at least 2"));
        }
        if self.times_s.is_empty() {
            return Err(ValueError::new(
                "times",
                "(none)",
                "needs at least one time (s)",
            ));
        }
        if self.times_s.len() > MAX_TIMES {
            return Err(ValueError::new(
                "times",
                format!("({} times)", self.times_s.len()),
                format!("must be at most {MAX_TIMES} estimate times"),
            ));
        }
        let mut out = Vec::with_capacity(self.times_s.len());
        for &t in &self.times_s {
            if !(t.is_finite() && t > 0.0) {
                return Err(ValueError::new("times", t, "must be finite and > 0 (s)"));
            }
            let k = samples_in(t, dt_s);
            if k == 0 {
                return Err(ValueError::new(
                    "times",
                    t,
                    "is shorter than one IMU sample",
                ));
            }
            if out.last().is_some_and(|&l| k <= l) {
                return Err(ValueError::new(
                    "times",
                    t,
                    "must be ascending, at least one IMU sample apart",
                ));
            }
            out.push(k);
        }
        for (name, ls) in [
            ("limit_m", &self.horizontal_limits_m),
            ("vertical_limit_m", &self.vertical_limits_m),
        ] {
            if let Some(l) = ls.iter().find(|l| !(l.is_finite() && **l > 0.0)) {
                return Err(ValueError::new(name, l, "must be a finite number > 0 (m)"));
            }
        }
        Ok(out)
    }

    fn limits(&self) -> Vec<(Axis, f64)> {
        self.horizontal_limits_m
            .iter()
            .map(|&l| (Axis::Horizontal, l))
            .chain(self.vertical_limits_m.iter().map(|&l| (Axis::Vertical, l)))
            .collect()
    }
}

/// One estimated probability with its error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    /// Which error the limit bounds.
    pub axis: Axis,
    /// The alert limit (m).
    pub limit_m: f64,
    /// Estimate time (s) since the start of the coast.
    pub time_s: f64,
    /// Whether the probability is of exceeding at `time_s` or at any sample by it.
    pub event: Event,
    /// Estimated probability.
    pub p: f64,
    /// Its standard error.
    pub se: f64,
    /// Kish effective sample size of the contributing runs.
    pub ess: f64,
    /// Runs in which the event happened.
    pub hits: u64,
    /// Runs that contributed.
    pub runs: u64,
}

impl Estimate {
    /// se / p; `None` when no run hit (p̂ = 0).
    pub fn rel_se(&self) -> Option<f64> {
        (self.p > 0.0).then(|| self.se / self.p)
    }

    /// The normal-theory interval p̂ ± z·se, floored at 0.
    pub fn interval(&self, z: f64) -> (f64, f64) {
        ((self.p - z * self.se).max(0.0), self.p + z * self.se)
    }
}

/// Weighted sums of one event.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
struct Sums {
    s1: f64,
    s2: f64,
    hits: u64,
}

impl Sums {
    #[inline]
    fn add(&mut self, w: f64) {
        self.s1 += w;
        self.s2 += w * w;
        self.hits += 1;
    }
    fn merge(&mut self, o: &Sums) {
        self.s1 += o.s1;
        self.s2 += o.s2;
        self.hits += o.hits;
    }
}

/// Everything one run set yields.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSet {
    /// Number of runs in the set.
    pub runs: u64,
    /// Every (limit, time, event): limits as in the spec (horizontal, then vertical), times
    /// ascending, `at` before `by`.
    pub estimates: Vec<Estimate>,
    /// Mean likelihood ratio over all runs (1 in expectation under the proposal).
    pub weight_mean: f64,
    /// Its standard error.
    pub weight_se: f64,
    /// Largest weight seen (at most 1/α₀).
    pub weight_max: f64,
    /// Runs that drew from a shifted component.
    pub shifted_runs: u64,
}

impl RunSet {
    /// The estimates of one (axis, limit) and event, in time order.
    pub fn series(&self, axis: Axis, limit_m: f64, event: Event) -> Vec<Estimate> {
        self.estimates
            .iter()
            .filter(|e| e.axis == axis && e.limit_m == limit_m && e.event == event)
            .copied()
            .collect()
    }
}

/// The weighted sums of one chunk of [`CHUNK_RUNS`] consecutive runs (chunk `index`: runs
/// `index·CHUNK_RUNS ..`): the unit the estimator reduces over, in index order. Chunks
/// computed on different machines and reduced by [`reduce`] give the same bits as one
/// [`run_set`], which is what lets a run set be split over machines (serialised with exact
/// float round trips).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChunkSums {
    /// Chunk index.
    pub index: u64,
    /// `[(limit * n_times + j) * 2 + event]`: Σw, Σw², hits.
    sums: Vec<Sums>,
    w: Sums,
    w_max: f64,
    shifted: u64,
}

/// The in-order reduction of chunks.
struct Acc {
    sums: Vec<Sums>,
    w: Sums,
    w_max: f64,
    shifted: u64,
    next: u64,
}

impl Acc {
    fn new(n: usize) -> Self {
        Self {
            sums: vec![Sums::default(); n],
            w: Sums::default(),
            w_max: 0.0,
            shifted: 0,
            next: 0,
        }
    }

    fn push(&mut self, ch: &ChunkSums) -> Result<(), ValueError> {
        if ch.index != self.next {
            return Err(ValueError::new(
                "chunk",
                ch.index,
                format!("out of order: chunk {} expected next", self.next),
            ));
        }
        if ch.sums.len() != self.sums.len() {
            return Err(ValueError::new(
                "chunk",
                ch.index,
                "has sums of another set of limits and times",
            ));
        }
        for (a, b) in self.sums.iter_mut().zip(&ch.sums) {
            a.merge(b);
        }
        self.w.merge(&ch.w);
        self.w_max = self.w_max.max(ch.w_max);
        self.shifted += ch.shifted;
        self.next += 1;
        Ok(())
    }
}

/// What an importance-sampling estimate runs: the configuration, the run set, its estimate
/// times as IMU sample counts, its limits and the proposal the runs are drawn under (none:
/// the nominal measure). It runs chunks of runs and reduces each to its exceedance sums.
struct ExceedanceRunner<'a> {
    cfg: &'a Arc<ModelConfig>,
    spec: &'a IsSpec,
    times: Vec<u64>,
    limits: Vec<(Axis, f64)>,
    proposal: Option<&'a Arc<Proposal>>,
    /// The SIMD path the runs are stepped on (the bits do not depend on it).
    path: SimdPath,
}

/// One chunk of runs on the lanes of the dispatched path.
struct ChunkKernel<'r, 'a> {
    runner: &'r ExceedanceRunner<'a>,
    chunk: u64,
    progress: &'r (dyn Fn(u64) + Sync),
}

impl Kernel for ChunkKernel<'_, '_> {
    type Output = ChunkSums;

    #[inline(always)]
    fn run<const N: usize>(self) -> ChunkSums
    where
        LaneCount<N>: SupportedLanes<N>,
    {
        self.runner.run_chunk_on::<N>(self.chunk, self.progress)
    }
}

impl ExceedanceRunner<'_> {
    /// The exceedance sums of one chunk, its runs stepped `N` at a time on the process's SIMD
    /// path (4 lanes on SSE2, 8 on AVX2, 16 on AVX-512). Each lane is its run alone, bit for
    /// bit, and lanes are summed in run order, so the sums do not depend on the path.
    fn run_chunk(&self, chunk: u64, progress: &(dyn Fn(u64) + Sync)) -> ChunkSums {
        dispatch(
            self.path,
            ChunkKernel {
                runner: self,
                chunk,
                progress,
            },
        )
    }

    #[inline(always)]
    fn run_chunk_on<const N: usize>(&self, chunk: u64, progress: &(dyn Fn(u64) + Sync)) -> ChunkSums
    where
        LaneCount<N>: SupportedLanes<N>,
    {
        let nt = self.times.len();
        let nl = self.limits.len();
        let mut st = ChunkSums {
            index: chunk,
            sums: vec![Sums::default(); nl * nt * 2],
            w: Sums::default(),
            w_max: 0.0,
            shifted: 0,
        };
        let first = chunk * CHUNK_RUNS;
        let last = (first + CHUNK_RUNS).min(self.spec.runs);
        let k_end = *self.times.last().expect("times checked non-empty");
        let fixed = matches!(self.cfg.trajectory, Trajectory::Stationary);
        let mut g0 = first;
        while g0 < last {
            let n_lanes = ((last - g0) as usize).min(N);
            let idx: [u64; N] = std::array::from_fn(|i| g0 + i.min(n_lanes - 1) as u64);
            let runs = idx.map(|r| {
                let mut streams = Streams::new(self.cfg.seed, r);
                if let Some(p) = self.proposal {
                    streams.set_tilt(Box::new(p.tilt(self.cfg.seed, r)));
                }
                Run::with_streams(self.cfg.clone(), streams)
            });
            let mut batch = RunBatch::<N>::from_runs(self.cfg.clone(), runs);
            let mut scales = TruthScales::of(batch.truth().state());
            // Per lane: first crossing sample per limit, and the "at" flags per limit × time.
            let mut first_cross = vec![[u64::MAX; N]; nl];
            let mut at = vec![[false; N]; nl * nt];
            let sq: Vec<(f64, f64, Axis)> =
                self.limits.iter().map(|&(a, l)| (l, l * l, a)).collect();
            let mut j = 0usize;
            for k in 1..=k_end {
                batch.step();
                if !fixed {
                    scales = TruthScales::of(batch.truth().state());
                }
                let [lat, lon, h] = batch.positions();
                let is_time = self.times[j] == k;
                for lane in 0..n_lanes {
                    let e = scales.error_at(lat[lane], lon[lane], h[lane]);
                    let h2 = e[0] * e[0] + e[1] * e[1];
                    for (li, &(l, l2, axis)) in sq.iter().enumerate() {
                        let over = match axis {
                            Axis::Horizontal => {
                                h2 > l2 * (1.0 - 1e-12) && math::hypot(e[0], e[1]) > l
                            }
                            Axis::Vertical => e[2].abs() > l,
                        };
                        if over {
                            if first_cross[li][lane] == u64::MAX {
                                first_cross[li][lane] = k;
                            }
                            if is_time {
                                at[li * nt + j][lane] = true;
                            }
                        }
                    }
                }
                if is_time {
                    j += 1;
                }
            }
            for lane in 0..n_lanes {
                let w = match batch.take_tilt(lane) {
                    Some(t) => {
                        let t = t
                            .into_any()
                            .downcast::<super::tilt::IsTilt>()
                            .expect("the tilt installed above");
                        if t.shifted() {
                            st.shifted += 1;
                        }
                        t.weight()
                    }
                    None => 1.0,
                };
                st.w.add(w);
                st.w_max = st.w_max.max(w);
                for li in 0..nl {
                    for (jj, &kj) in self.times.iter().enumerate() {
                        let base = (li * nt + jj) * 2;
                        if at[li * nt + jj][lane] {
                            st.sums[base].add(w);
                        }
                        if first_cross[li][lane] <= kj {
                            st.sums[base + 1].add(w);
                        }
                    }
                }
                progress(1);
            }
            g0 += n_lanes as u64;
        }
        st
    }
}

impl<'a> ExceedanceRunner<'a> {
    fn new(
        cfg: &'a Arc<ModelConfig>,
        spec: &'a IsSpec,
        proposal: Option<&'a Arc<Proposal>>,
    ) -> Result<Self, ValueError> {
        let times = spec.samples(cfg.dt_s)?;
        if let Some(p) = proposal
            && p.crossing_samples
                .last()
                .is_some_and(|&k| k > *times.last().expect("checked"))
        {
            return Err(ValueError::new(
                "times",
                *spec.times_s.last().expect("checked"),
                "must reach the proposal's last crossing time",
            ));
        }
        Ok(ExceedanceRunner {
            cfg,
            spec,
            times,
            limits: spec.limits(),
            proposal,
            path: crate::simd::process_path()?,
        })
    }

    fn n_sums(&self) -> usize {
        self.limits.len() * self.times.len() * 2
    }

    /// Runs chunks `c0..c1` in waves on the current rayon pool, handing each to `sink` in
    /// index order (memory: one wave).
    fn drive(
        &self,
        c0: u64,
        c1: u64,
        progress: &(dyn Fn(u64) + Sync),
        sink: &mut dyn FnMut(ChunkSums) -> Result<(), ValueError>,
    ) -> Result<(), ValueError> {
        let wave = (8 * rayon::current_num_threads() as u64).max(1);
        let mut a = c0;
        while a < c1 {
            let b = (a + wave).min(c1);
            let chunks: Vec<ChunkSums> = (a..b)
                .into_par_iter()
                .map(|c| self.run_chunk(c, progress))
                .collect();
            for ch in chunks {
                sink(ch)?;
            }
            a = b;
        }
        Ok(())
    }

    fn finish(&self, acc: &Acc) -> RunSet {
        let nt = self.times.len();
        let n = self.spec.runs as f64;
        let mean_se = |s: &Sums| {
            let p = s.s1 / n;
            let var = ((s.s2 / n - p * p) * n / (n - 1.0)).max(0.0);
            (p, (var / n).sqrt())
        };
        let mut estimates = Vec::with_capacity(acc.sums.len());
        for (li, &(axis, limit_m)) in self.limits.iter().enumerate() {
            for (j, &k) in self.times.iter().enumerate() {
                for (ei, event) in [Event::At, Event::By].into_iter().enumerate() {
                    let s = &acc.sums[(li * nt + j) * 2 + ei];
                    let (p, se) = mean_se(s);
                    estimates.push(Estimate {
                        axis,
                        limit_m,
                        time_s: k as f64 * self.cfg.dt_s,
                        event,
                        p,
                        se,
                        ess: if s.s2 > 0.0 { s.s1 * s.s1 / s.s2 } else { 0.0 },
                        hits: s.hits,
                        runs: self.spec.runs,
                    });
                }
            }
        }
        let (weight_mean, weight_se) = mean_se(&acc.w);
        RunSet {
            runs: self.spec.runs,
            estimates,
            weight_mean,
            weight_se,
            weight_max: acc.w_max,
            shifted_runs: acc.shifted,
        }
    }
}

/// Runs `spec.runs` runs of `cfg` under `proposal` (`None`: the nominal measure, i.e. plain
/// Monte Carlo, the same runs as a campaign) on the current rayon pool.
pub fn run_set(
    cfg: &Arc<ModelConfig>,
    spec: &IsSpec,
    proposal: Option<&Arc<Proposal>>,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<RunSet, ValueError> {
    let runner = ExceedanceRunner::new(cfg, spec, proposal)?;
    let mut acc = Acc::new(runner.n_sums());
    runner.drive(0, spec.runs.div_ceil(CHUNK_RUNS), progress, &mut |ch| {
        acc.push(&ch)
    })?;
    Ok(runner.finish(&acc))
}

/// The chunks of runs `runs` (a part of `0..spec.runs`) of the run set [`run_set`] would
/// compute, for [`reduce`] to combine with the other parts. The range must start at a
/// multiple of [`CHUNK_RUNS`] and end at one or at `spec.runs`, so that its chunks are the
/// whole run set's.
pub fn run_chunks(
    cfg: &Arc<ModelConfig>,
    spec: &IsSpec,
    proposal: Option<&Arc<Proposal>>,
    runs: std::ops::Range<u64>,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Vec<ChunkSums>, ValueError> {
    let runner = ExceedanceRunner::new(cfg, spec, proposal)?;
    let shown = format!("{}..{}", runs.start, runs.end);
    if runs.start > runs.end || runs.end > spec.runs {
        return Err(ValueError::new(
            "run range",
            shown,
            format!("must lie within 0..{} (the runs)", spec.runs),
        ));
    }
    if !runs.start.is_multiple_of(CHUNK_RUNS)
        || (!runs.end.is_multiple_of(CHUNK_RUNS) && runs.end != spec.runs)
    {
        return Err(ValueError::new(
            "run range",
            shown,
            format!(
                "must start at a multiple of {CHUNK_RUNS} and end at one or at {} (the chunks the sums are reduced over)",
                spec.runs
            ),
        ));
    }
    let covered = chunk_range(&runs);
    let chunks = covered.end - covered.start;
    let bytes = chunks.saturating_mul(spec.chunk_sums_bytes());
    if bytes > MAX_MEMORY_BYTES {
        return Err(ValueError::new(
            "run range",
            shown,
            format!(
                "keeps {chunks} chunks' sums, about {:.1} GB, more than the {:.1} GB a run range may hold: use ranges of at most {} runs",
                bytes as f64 / 1e9,
                MAX_MEMORY_BYTES as f64 / 1e9,
                MAX_MEMORY_BYTES / spec.chunk_sums_bytes() * CHUNK_RUNS
            ),
        ));
    }
    chunks_of(&runner, runs, progress)
}

/// The indices of the chunks of [`CHUNK_RUNS`] runs that cover the run range `runs`.
pub fn chunk_range(runs: &std::ops::Range<u64>) -> std::ops::Range<u64> {
    runs.start / CHUNK_RUNS..runs.end.div_ceil(CHUNK_RUNS)
}

/// The chunks `runner` computes for the (checked) run range `runs`, in index order.
fn chunks_of(
    runner: &ExceedanceRunner,
    runs: std::ops::Range<u64>,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Vec<ChunkSums>, ValueError> {
    let mut out = Vec::new();
    let chunks = chunk_range(&runs);
    runner.drive(chunks.start, chunks.end, progress, &mut |ch| {
        out.push(ch);
        Ok(())
    })?;
    Ok(out)
}

/// All chunks of the run set, as [`run_chunks`] computes them, on `path` instead of the
/// process's path (the tests compare the paths).
#[cfg(test)]
pub(crate) fn run_chunks_on_path(
    path: SimdPath,
    cfg: &Arc<ModelConfig>,
    spec: &IsSpec,
    proposal: Option<&Arc<Proposal>>,
) -> Result<Vec<ChunkSums>, ValueError> {
    let mut runner = ExceedanceRunner::new(cfg, spec, proposal)?;
    runner.path = path;
    chunks_of(&runner, 0..spec.runs, &|_| {})
}

/// The run set from all its chunks, in index order (`0..⌈runs/CHUNK_RUNS⌉`, each once):
/// the same bits as [`run_set`].
pub fn reduce(
    cfg: &Arc<ModelConfig>,
    spec: &IsSpec,
    chunks: &[ChunkSums],
) -> Result<RunSet, ValueError> {
    let runner = ExceedanceRunner::new(cfg, spec, None)?;
    let mut acc = Acc::new(runner.n_sums());
    for ch in chunks {
        let first = ch.index.saturating_mul(CHUNK_RUNS);
        let size = CHUNK_RUNS.min(spec.runs.saturating_sub(first));
        if ch.w.hits != size {
            return Err(ValueError::new(
                "chunk",
                ch.index,
                format!(
                    "holds {} runs, {size} expected for {} runs",
                    ch.w.hits, spec.runs
                ),
            ));
        }
        acc.push(ch)?;
    }
    let n_chunks = spec.runs.div_ceil(CHUNK_RUNS);
    if acc.next != n_chunks {
        return Err(ValueError::new(
            "chunks",
            acc.next,
            format!("{n_chunks} chunks are needed for {} runs", spec.runs),
        ));
    }
    Ok(runner.finish(&acc))
}
