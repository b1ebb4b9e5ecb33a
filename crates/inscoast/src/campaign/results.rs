//! What a campaign yields: statistics per output time, alert-limit crossings, the bounded
//! record of runs, the partial statistics of a range of runs, and why a streamed campaign
//! stopped.

use super::*;

/// Error components tracked at every output time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Component {
    /// North error (m).
    North = 0,
    /// East error (m).
    East = 1,
    /// Down error (m), signed.
    Down = 2,
    /// Horizontal magnitude √(N² + E²).
    Horizontal = 3,
    /// Vertical magnitude |D|.
    Vertical = 4,
}

/// Number of [`Component`]s: the length of [`TimeStats::moments`].
pub const N_COMPONENTS: usize = 5;

/// Statistics of all runs at one output time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TimeStats {
    /// Output time (s) since the start of the coast.
    pub time_s: f64,
    /// Indexed by [`Component`].
    pub moments: [Moments; N_COMPONENTS],
    /// Log-spaced histogram of the horizontal error (m), for quantiles.
    pub horizontal_hist: LogHistogram,
    /// Log-spaced histogram of the vertical error |D| (m), for quantiles.
    pub vertical_hist: LogHistogram,
}

impl TimeStats {
    /// Moments of one error component (m) over all runs.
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
    /// The horizontal error √(N² + E²) (m), bounded by the HAL.
    Horizontal,
    /// The vertical error |D| (m), bounded by the VAL.
    Vertical,
}

/// The first crossing of one alert limit over all runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Crossing {
    /// Which error the limit bounds.
    pub axis: Axis,
    /// The alert limit (m).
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

    pub(super) fn merge(&mut self, o: &Crossing) {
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
    /// Number of Monte Carlo runs; run indices `0..runs`.
    pub runs: u64,
    /// Campaign seed; with the run index it fixes every draw of a run.
    pub seed: u64,
    /// IMU sample period (s).
    pub dt_s: f64,
    /// IMU samples per run; the final time is `samples · dt_s`.
    pub samples: u64,
    /// Per output time, ascending; the last is the final time.
    pub series: Vec<TimeStats>,
    /// Horizontal limits first, then vertical, each in the order given.
    pub crossings: Vec<Crossing>,
    /// Per-run traces of the first runs, bounded by the spec.
    pub recorded: Recorded,
}

impl CampaignStats {
    /// Final time (s).
    pub fn final_time_s(&self) -> f64 {
        self.samples as f64 * self.dt_s
    }

    /// Statistics at the final output time.
    pub fn final_stats(&self) -> &TimeStats {
        self.series.last().expect("at least one output time")
    }

    /// Jarque–Bera test of the signed north, east and down errors at the final time.
    pub fn final_jarque_bera(&self) -> [JarqueBera; 3] {
        let f = self.final_stats();
        [Component::North, Component::East, Component::Down].map(|c| jarque_bera_moments(f.get(c)))
    }
}

/// Why a streamed campaign stopped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StreamError {
    /// A bad specification, or statistics that left the range of f64 (naming the time and
    /// the statistic).
    #[error(transparent)]
    Campaign(#[from] ValueError),
    /// The sink refused a time (for example a write failed); its message. The sink is the
    /// caller's, so its error stays the caller's text.
    #[error("{0}")]
    Sink(String),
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
