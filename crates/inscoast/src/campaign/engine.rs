//! The chunk scheduler: runs in SIMD batches, chunks in waves over rayon, windows of output
//! times, and the fixed reduction tree (chunks into blocks, blocks into the campaign) that
//! makes the numbers independent of thread count, layout and how the runs were split.

use super::*;

/// Position error (m) N/E/D of the INS against the truth, bit-identical to
/// [`Run::errors`]`().pos_ned_m`, with the truth's radii computed once when it is stationary.
pub(super) struct PositionError {
    fixed: Option<TruthScales>,
}

#[derive(Clone, Copy)]
pub(super) struct TruthScales {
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
    pub(super) fn new(cfg: &ModelConfig, truth: &NavState) -> Self {
        let fixed =
            matches!(cfg.trajectory, Trajectory::Stationary).then(|| TruthScales::of(truth));
        Self { fixed }
    }

    #[inline]
    pub(super) fn error(&self, truth: &NavState, ins: &NavState) -> [f64; 3] {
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
pub(super) struct Limits {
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

/// What one run of a chunk tracks while it is stepped.
pub(super) struct RunTracker {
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
pub(super) struct ChunkState<const N: usize>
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
pub(super) struct ChunkWindow {
    /// `moments[j]`: the chunk's moments at output time `j0 + j`.
    moments: Vec<[Moments; N_COMPONENTS]>,
    /// Bin indices, `[(run * w + j) * 2 + {0: horizontal, 1: vertical}]`.
    bins: Vec<u16>,
    finished: Option<(Vec<Crossing>, Recorded)>,
}

/// One output time's statistics while the campaign runs: the total so far, the open block's
/// moments and, for a partial, every closed block's moments.
pub(super) struct TimeAccumulator {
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
pub(super) struct Engine<'a> {
    cfg: &'a Arc<ModelConfig>,
    spec: &'a CampaignSpec,
    grid: Grid,
    template: Vec<Crossing>,
    /// First run index (a multiple of [`BLOCK_RUNS`]) and one past the last.
    first_run: u64,
    end_run: u64,
}

/// One chunk advanced through one window on one SIMD path.
pub(super) struct AdvanceKernel<'a, 'e> {
    engine: &'a Engine<'e>,
    slot: &'a mut Option<Box<AnyChunk>>,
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

    fn state_mut<const N: usize>(&mut self) -> Option<&mut ChunkState<N>>
    where
        Lanes<N>: LaneArray<N>,
    {
        let any: &mut dyn Any = match self {
            AnyChunk::Four(s) => s,
            AnyChunk::Eight(s) => s,
        };
        any.downcast_mut::<ChunkState<N>>()
    }

    fn into_state<const N: usize>(self) -> Option<ChunkState<N>>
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
        // One pointer a chunk while idle, so the list stays small for millions of runs.
        let mut states: Vec<Option<Box<AnyChunk>>> = Vec::new();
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
pub(super) struct Driven {
    series: Vec<TimeAccumulator>,
    crossings: Vec<Crossing>,
    recorded: Recorded,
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
            return Err(reject(
                &format!("{} position error {what} at t = {time_s} s", NAMES[c]),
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
