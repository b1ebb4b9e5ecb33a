//! The chunk scheduler: runs in SIMD batches, chunks in waves over rayon, windows of output
//! times, and the fixed reduction tree (chunks into blocks, blocks into the campaign) that
//! makes the numbers independent of thread count, layout and how the runs were split.

use super::*;
use crate::math;
use simba::simd::{SimdBool, SimdPartialOrd, SimdValue};

/// The live state of one chunk's runs: its batches of `N` lanes, their trackers and the
/// chunk's crossings, kept across windows of output times.
pub(super) struct ChunkState<const N: usize>
where
    LaneCount<N>: SupportedLanes<N>,
{
    pub(super) groups: Vec<(RunBatch<N>, PositionError, Vec<RunTracker>)>,
    /// IMU samples every run of the chunk has done.
    pub(super) samples: u64,
    pub(super) crossings: Vec<Crossing>,
}

/// One chunk's statistics over one window of output times, folded into the campaign in
/// chunk order; at the chunk's last window also its crossings and record.
pub(super) struct ChunkWindow {
    /// `moments[j]`: the chunk's moments at output time `j0 + j`.
    pub(super) moments: Vec<[Moments; N_COMPONENTS]>,
    /// Bin indices, `[(axis * w + j) * runs + run]` for axis 0 (horizontal) and 1 (vertical)
    /// and output time `j0 + j`: one time's bins of one axis side by side.
    pub(super) bins: Vec<u16>,
    pub(super) finished: Option<(Vec<Crossing>, Recorded)>,
}

/// One output time's statistics while the campaign runs: the total so far, the open block's
/// moments and, for a partial, every closed block's moments.
pub(super) struct TimeAccumulator {
    pub(super) stats: TimeStats,
    pub(super) block: [Moments; N_COMPONENTS],
    pub(super) blocks: Vec<[Moments; N_COMPONENTS]>,
}

impl TimeAccumulator {
    pub(super) fn new(time_s: f64) -> Self {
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
    pub(super) fn close_block(&mut self, keep_blocks: bool) {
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
pub(super) struct Engine<'a> {
    pub(super) cfg: &'a Arc<ModelConfig>,
    pub(super) spec: &'a CampaignSpec,
    pub(super) grid: Grid,
    pub(super) template: Vec<Crossing>,
    /// First run index (a multiple of [`BLOCK_RUNS`]) and one past the last.
    pub(super) first_run: u64,
    pub(super) end_run: u64,
}

/// One chunk advanced through one window on one SIMD path.
pub(super) struct AdvanceKernel<'a, 'e> {
    pub(super) engine: &'a Engine<'e>,
    pub(super) slot: &'a mut Option<Box<AnyChunk>>,
    pub(super) chunk: u64,
    pub(super) window: std::ops::Range<usize>,
    pub(super) progress: &'a (dyn Fn(u64) + Sync),
}

impl Kernel for AdvanceKernel<'_, '_> {
    type Output = ChunkWindow;
    #[inline(always)]
    fn run<const N: usize>(self) -> ChunkWindow
    where
        LaneCount<N>: SupportedLanes<N>,
    {
        if self.slot.is_none() {
            *self.slot = Some(Box::new(AnyChunk::wrap(
                self.engine.chunk_state::<N>(self.chunk),
            )));
        }
        let state = self.slot.as_mut().and_then(|b| b.state_mut::<N>());
        let Some(state) = state else {
            unreachable!("a campaign keeps one SIMD path, so one lane count, from start to end")
        };
        let mut w = self.engine.advance(state, self.chunk, self.window.clone());
        if self.window.end == self.engine.grid.len() {
            let done = self.slot.take().and_then(|b| b.into_state::<N>());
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
pub(super) enum AnyChunk {
    Four(ChunkState<4>),
    Eight(ChunkState<8>),
    Sixteen(ChunkState<16>),
}

impl AnyChunk {
    pub(super) fn wrap<const N: usize>(st: ChunkState<N>) -> Self
    where
        LaneCount<N>: SupportedLanes<N>,
    {
        let b: Box<dyn Any> = Box::new(st);
        match b.downcast::<ChunkState<4>>() {
            Ok(s) => AnyChunk::Four(*s),
            Err(b) => match b.downcast::<ChunkState<8>>() {
                Ok(s) => AnyChunk::Eight(*s),
                Err(b) => match b.downcast::<ChunkState<16>>() {
                    Ok(s) => AnyChunk::Sixteen(*s),
                    Err(_) => unreachable!("the SIMD paths use 4, 8 or 16 lanes"),
                },
            },
        }
    }

    pub(super) fn state_mut<const N: usize>(&mut self) -> Option<&mut ChunkState<N>>
    where
        LaneCount<N>: SupportedLanes<N>,
    {
        let any: &mut dyn Any = match self {
            AnyChunk::Four(s) => s,
            AnyChunk::Eight(s) => s,
            AnyChunk::Sixteen(s) => s,
        };
        any.downcast_mut::<ChunkState<N>>()
    }

    pub(super) fn into_state<const N: usize>(self) -> Option<ChunkState<N>>
    where
        LaneCount<N>: SupportedLanes<N>,
    {
        let any: Box<dyn Any> = match self {
            AnyChunk::Four(s) => Box::new(s),
            AnyChunk::Eight(s) => Box::new(s),
            AnyChunk::Sixteen(s) => Box::new(s),
        };
        any.downcast::<ChunkState<N>>().ok().map(|b| *b)
    }
}

impl Engine<'_> {
    pub(super) fn chunk_runs(&self, chunk: u64) -> std::ops::Range<u64> {
        let first = self.first_run + chunk * CHUNK_RUNS;
        first..(first + CHUNK_RUNS).min(self.end_run)
    }

    pub(super) fn chunk_state<const N: usize>(&self, chunk: u64) -> ChunkState<N>
    where
        LaneCount<N>: SupportedLanes<N>,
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
    pub(super) fn advance<const N: usize>(
        &self,
        st: &mut ChunkState<N>,
        chunk: u64,
        window: std::ops::Range<usize>,
    ) -> ChunkWindow
    where
        LaneCount<N>: SupportedLanes<N>,
    {
        let w = window.len();
        let runs = self.chunk_runs(chunk);
        let n_runs = (runs.end - runs.start) as usize;
        // The five components of a run at a time are pushed together (field by field, in
        // vector lanes, padded to eight so that the fields fill whole vectors), then the five
        // are handed on as `Moments`.
        const PADDED: usize = 8;
        let mut moments = vec![MomentsK::<PADDED>::default(); w];
        let mut out = ChunkWindow {
            moments: Vec::new(),
            bins: vec![0; n_runs * w * 2],
            finished: None,
        };
        let start = st.samples;
        for (batch, gauge, trackers) in &mut st.groups {
            let mut k = start;
            // Each lane's next limit squares as vectors, so that a sample in which no lane
            // comes near a limit costs two compares for all lanes (spare lanes never cross).
            let fixed = gauge.fixed_lanes::<Lanes<N>>();
            let mut next_h = next_l2_lanes::<N>(trackers, |t| &t.horizontal);
            let mut next_v = next_l2_lanes::<N>(trackers, |t| &t.vertical);
            for (jj, j) in window.clone().enumerate() {
                let target = self.grid.sample(j);
                let stepped = k < target;
                let mut e_lanes = [Lanes::<N>::splat(0.0); 3];
                while k < target {
                    batch.step();
                    k += 1;
                    let scales = PositionError::lanes_at(fixed.as_ref(), batch.truth().state());
                    let [lat, lon, h] = batch.positions().map(Lanes::<N>::from_array);
                    e_lanes = scales.error_at(lat, lon, h);
                    let [n, ea, d] = e_lanes;
                    let m2h = n * n + ea * ea;
                    let m2v = d * d;
                    if (m2h.simd_lt(next_h) & m2v.simd_lt(next_v)).all() {
                        continue;
                    }
                    let (m2h, m2v) = (m2h.to_array(), m2v.to_array());
                    let [n, ea, d] = e_lanes.map(|x| x.to_array());
                    for (i, lane) in trackers.iter_mut().enumerate() {
                        let r = lane.run;
                        let crossings = &mut st.crossings;
                        let mut hit = |idx: usize| {
                            let c = &mut crossings[idx];
                            c.runs_crossed += 1;
                            if c.first.is_none_or(|f| (k, r) < f) {
                                c.first = Some((k, r));
                            }
                        };
                        let (n, ea, d) = (n[i], ea[i], d[i]);
                        lane.horizontal
                            .check(m2h[i], || math::hypot(n, ea), &mut hit);
                        lane.vertical.check(m2v[i], || d.abs(), &mut hit);
                    }
                    next_h = next_l2_lanes::<N>(trackers, |t| &t.horizontal);
                    next_v = next_l2_lanes::<N>(trackers, |t| &t.vertical);
                }
                // The magnitudes in the lanes when the runs moved to this time, else (the
                // first time, at the start) from the errors kept.
                let (hs, vs) = if stepped {
                    let [n, ea, d] = e_lanes;
                    let h = math::hypot_lanes(n, ea).to_array();
                    let [n, ea, d] = [n, ea, d].map(|x| x.to_array());
                    for (i, lane) in trackers.iter_mut().enumerate() {
                        lane.e = [n[i], ea[i], d[i]];
                    }
                    (h, d.map(f64::abs))
                } else {
                    let at = |i: usize| trackers.get(i).map_or([0.0; 3], |t| t.e);
                    (
                        std::array::from_fn(|i| math::hypot(at(i)[0], at(i)[1])),
                        std::array::from_fn(|i| at(i)[2].abs()),
                    )
                };
                for (i, lane) in trackers.iter_mut().enumerate() {
                    let e = lane.e;
                    let (h, v) = (hs[i], vs[i]);
                    let mut x = [0.0; PADDED];
                    x[Component::North as usize] = e[0];
                    x[Component::East as usize] = e[1];
                    x[Component::Down as usize] = e[2];
                    x[Component::Horizontal as usize] = h;
                    x[Component::Vertical as usize] = v;
                    moments[jj].push(x);
                    let at = jj * n_runs + (lane.run - runs.start) as usize;
                    out.bins[at] = LogHistogram::bin(h) as u16;
                    out.bins[at + w * n_runs] = LogHistogram::bin(v) as u16;
                    if lane.record {
                        lane.rec_h.push(h);
                        lane.rec_d.push(e[2]);
                    }
                }
            }
            st.samples = k;
        }
        out.moments = moments
            .iter()
            .map(|m| {
                let all = m.to_moments();
                std::array::from_fn(|k| all[k])
            })
            .collect();
        out
    }

    /// The chunk's crossings and record once its runs have reached the final sample.
    pub(super) fn finish<const N: usize>(
        &self,
        st: ChunkState<N>,
        progress: &(dyn Fn(u64) + Sync),
    ) -> (Vec<Crossing>, Recorded)
    where
        LaneCount<N>: SupportedLanes<N>,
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
    pub(super) fn drive(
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
        // Time-major holds every chunk's state between windows: one pointer a chunk while
        // idle, so the list stays small for millions of runs. A single window (run-major)
        // holds only the wave's, so that the memory does not grow with the runs at all.
        let single_window = window >= n_out;
        let mut states: Vec<Option<Box<AnyChunk>>> = Vec::new();
        if !single_window {
            states.resize_with(n_chunks as usize, || None);
        }
        let mut wave_states: Vec<Option<Box<AnyChunk>>> = Vec::new();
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
                let slots = if single_window {
                    wave_states.clear();
                    wave_states.resize_with((c1 - c0) as usize, || None);
                    &mut wave_states[..]
                } else {
                    &mut states[c0 as usize..c1 as usize]
                };
                let results: Vec<ChunkWindow> = slots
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
                // Time by time, each over the wave's chunks in index order: a time's two
                // histograms take the counts of every run of the wave while they are in
                // cache, and each time's moments see the same merges and block ends in the
                // same order as chunk by chunk.
                let ends_block =
                    |c: u64| (c + 1).is_multiple_of(chunks_per_block) || c + 1 == n_chunks;
                for (jj, a) in acc.iter_mut().enumerate() {
                    for (i, ch) in results.iter().enumerate() {
                        for (x, y) in a.block.iter_mut().zip(&ch.moments[jj]) {
                            *x = x.merge(y);
                        }
                        let w = ch.moments.len();
                        let n_runs = ch.bins.len() / (2 * w);
                        let s = &mut a.stats;
                        let at = |axis: usize| (axis * w + jj) * n_runs;
                        s.horizontal_hist.add_all(&ch.bins[at(0)..at(0) + n_runs]);
                        s.vertical_hist.add_all(&ch.bins[at(1)..at(1) + n_runs]);
                        if ends_block(c0 + i as u64) {
                            a.close_block(keep_blocks);
                        }
                    }
                }
                for ch in results {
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

/// Each lane's next limit square on one axis as a vector (∞ in spare lanes, which never
/// cross).
#[inline(always)]
fn next_l2_lanes<const N: usize>(
    trackers: &[RunTracker],
    axis: impl Fn(&RunTracker) -> &Limits,
) -> Lanes<N>
where
    LaneCount<N>: SupportedLanes<N>,
{
    Lanes::<N>::from_array(std::array::from_fn(|i| {
        trackers.get(i).map_or(f64::INFINITY, |t| axis(t).next_l2)
    }))
}

/// What [`Engine::drive`] yields.
pub(super) struct Driven {
    pub(super) series: Vec<TimeAccumulator>,
    pub(super) crossings: Vec<Crossing>,
    pub(super) recorded: Recorded,
}

pub(super) fn crossing_template(spec: &CampaignSpec, dt_s: f64) -> Vec<Crossing> {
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

pub(super) fn engine<'a>(
    path: SimdPath,
    cfg: &'a Arc<ModelConfig>,
    spec: &'a CampaignSpec,
    runs: std::ops::Range<u64>,
) -> Result<Engine<'a>, ValueError> {
    if !path.is_available() {
        return Err(ValueError::new(
            "simd path",
            path.name(),
            "is not available on this CPU",
        ));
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
