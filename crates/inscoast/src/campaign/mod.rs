//! The Monte Carlo campaign engine: many [`Run`](crate::Run)s of one configuration, spread
//! over rayon, reduced to streaming statistics.
//!
//! - [`scenarios`]: the study's scenarios (all sources, and each study source alone);
//! - [`memory`]: the output grid and the memory plan (run-major or time-major layout);
//! - [`api`]: the entry points (whole, streamed and partial campaigns);
//! - `engine.rs`: the chunk scheduler and the fixed reduction tree; `tracker.rs`: what each
//!   run observes while it is stepped (position error, crossed limits, record);
//! - [`results`]: per-time statistics (moments per error component, log-binned histograms
//!   for percentile bands), first crossings of alert limits, the bounded record of runs and
//!   the partial statistics of a range of runs.
//!
//! - **Same physics**: every run is the library's [`Run`](crate::Run), stepped with
//!   [`Run::step`](crate::Run::step); the engine only observes it. Run `i` of a campaign
//!   under seed `s` is the FMU with `seed = s`, `run_index = i`.
//! - **Thread-count independence**: runs are cut into fixed chunks of [`CHUNK_RUNS`]
//!   consecutive indices; each chunk accumulates its own moments; chunks are folded strictly
//!   in index order into blocks of [`BLOCK_RUNS`] runs and blocks in index order into the
//!   campaign. Histogram counts and crossing minima are exact integers and merge in any order.
//!   The numbers therefore depend neither on the thread count, nor on the layout, nor on how
//!   the runs were split into partials.
//! - **Bounded memory**: chunks are computed in waves of a bounded number; the series is held
//!   whole (run-major) or streamed window by window with every run's state held (time-major),
//!   whichever the memory plan picks. Per-run values are kept only for the first `record_*`
//!   runs the caller asks for.
//! - **Crossings** are checked at every IMU sample, not only at output times.

use crate::config::{ModelConfig, Trajectory};
use crate::earth::{meridian_radius_m, transverse_radius_m};
use crate::math;
use crate::mechanization::NavState;
use crate::run::RunBatch;
use crate::simd::{Kernel, LaneArray, LaneCount, Lanes, SimdPath, SupportedLanes, dispatch};
use crate::source::{Source, SourceSet};
use crate::stats::{JarqueBera, Moments, MomentsK, N_BINS, jarque_bera_moments};
use model_description::{Value, ValueError};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::any::Any;
use std::sync::Arc;

pub mod api;
mod engine;
pub mod memory;
pub mod results;
pub mod scenarios;
#[cfg(test)]
mod tests;
mod tracker;

pub use crate::stats::LogHistogram;
pub use api::*;
use engine::*;
pub use memory::*;
pub use results::*;
pub use scenarios::*;
use tracker::*;
pub(crate) use tracker::{PositionError, TruthScales};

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

/// What to run and what to observe.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CampaignSpec {
    /// Number of runs; run indices are `0..runs`.
    pub runs: u64,
    /// Coasting time (s); rounded to whole IMU samples as the FMU does (see
    /// [`samples_in`]).
    pub duration_s: f64,
    /// Interval between output times (s), rounded to a whole number of IMU samples; at least
    /// half an IMU sample, so that it rounds to one or more.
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

/// Number of whole IMU samples of period `dt_s` in `t_s`: the nearest integer when within
/// 1e-9 of it, else the floor (the FMU's rule for communication points; it runs at every
/// FMU step, hence [`math::round`]).
#[inline]
pub fn samples_in(t_s: f64, dt_s: f64) -> u64 {
    let x = t_s / dt_s;
    let r = math::round(x);
    let n = if (x - r).abs() <= 1e-9 * r.max(1.0) {
        r
    } else {
        x.floor()
    };
    n.max(0.0) as u64
}
