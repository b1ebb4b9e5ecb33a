//! Integrity at aviation risk levels: probabilities of the full nonlinear model's error
//! exceeding an alert limit down to 1e-9 and below, by importance sampling; coast time at a
//! given integrity risk; protection levels from the covariance companion.
//!
//! - [`linearisation`]: the full model linearised in its standard normal draws, by impulse
//!   responses of the model itself;
//! - [`proposal`]: the closed-form design points and the mixture proposal built on them;
//! - [`tilt`]: a run's change of measure and its exact likelihood ratio, applied at the
//!   random streams' one seam ([`crate::rng::Tilt`]);
//! - [`estimate`]: the streamed, thread-count-independent estimator (p̂, standard error,
//!   effective sample size) for P_at and P_by;
//! - [`coast`]: the coast time at a risk, read off a P_by series;
//! - [`protection`]: HPL/VPL (RTCA DO-229, Appendix J) with K from the risk.
//!
//! Why importance sampling with a linearisation-derived mixture (and not cross-entropy or
//! subset simulation): the model is linear in its Gaussian inputs to a very good first
//! order, so the design points are known in closed form and no adaptation stage (with its
//! own random error and non-reproducibility across run counts) is needed; the mixture plus
//! defensive share keeps weights bounded by 1/α₀, so the variance is finite whatever the
//! nonlinearity, and where the linearisation is poor the effective sample size says so.

pub mod coast;
pub mod estimate;
pub mod linearisation;
pub mod proposal;
pub mod protection;
pub mod tilt;

pub use coast::{CoastTime, coast_time_at_risk};
pub use estimate::{
    ChunkSums, Estimate, Event, IsSpec, MAX_TIMES, RunSet, chunk_range, reduce, run_chunks, run_set,
};
pub use linearisation::Linearisation;
pub use proposal::{Proposal, ProposalOptions};
pub use protection::{
    KOverride, ProtectionLevel, VplMethod, protection_levels, protection_levels_with,
    second_order_down_bound_m,
};
pub use tilt::IsTilt;

use crate::campaign::Axis;
use crate::config::ModelConfig;
use model_description::ValueError;
use std::sync::Arc;

/// Mixture settings of [`estimate_limits`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MixtureOptions {
    /// Directions J of the horizontal mixture.
    pub directions: usize,
    /// Share α₀ of unshifted runs.
    pub defensive: f64,
    /// At most this many crossing times, spread evenly over the estimate times at which
    /// the linearised P_at is above about 1e-13 (β ≤ [`TARGET_BETA_MAX`]).
    pub max_crossing_times: usize,
}

/// Estimate times whose linearised reliability index exceeds this (P below about 1e-13)
/// are not crossing times of the mixture: no risk of interest lies there.
pub const TARGET_BETA_MAX: f64 = 7.5;

impl Default for MixtureOptions {
    /// 16 directions, 10 % defensive, up to 8 crossing times.
    fn default() -> Self {
        Self {
            directions: 16,
            defensive: 0.1,
            max_crossing_times: 8,
        }
    }
}

/// Up to `max` of `times` (ascending), evenly spread, always including the last.
pub fn spread(times: &[u64], max: usize) -> Vec<u64> {
    let n = times.len();
    if n <= max {
        return times.to_vec();
    }
    let mut out: Vec<u64> = (1..=max)
        .map(|i| times[(i * n).div_ceil(max) - 1])
        .collect();
    out.dedup();
    out
}

/// The importance-sampling estimate for one (axis, limit).
#[derive(Debug, Clone)]
pub struct LimitEstimate {
    /// Which error the limit bounds.
    pub axis: Axis,
    /// The alert limit (m).
    pub limit_m: f64,
    /// Crossing times the mixture targets (s).
    pub crossing_times_s: Vec<f64>,
    /// Number of mixture components in the proposal (crossing times × directions).
    pub n_components: usize,
    /// The runs of this limit's proposal, with the estimates of this limit only.
    pub set: RunSet,
}

/// One limit's proposal and the spec of its run set (that limit only, `spec.runs` runs).
#[derive(Debug, Clone)]
pub struct LimitPlan {
    /// Axis of the limit.
    pub axis: Axis,
    /// Alert limit (m).
    pub limit_m: f64,
    /// The limit's mixture proposal.
    pub proposal: Arc<Proposal>,
    /// Its run set: the estimate times of the whole spec, this limit only.
    pub spec: IsSpec,
}

/// The proposal of every limit of `spec` (horizontal, then vertical), derived from `lin`
/// alone: deterministic for the configuration, whatever runs are later drawn under it.
/// `lin` must cover the last time of `spec` (see [`Linearisation::new`]).
pub fn limit_plans(
    cfg: &Arc<ModelConfig>,
    lin: &Linearisation,
    spec: &IsSpec,
    opt: &MixtureOptions,
) -> Result<Vec<LimitPlan>, ValueError> {
    let times = spec.samples(cfg.dt_s)?;
    if *times.last().expect("checked") > lin.samples {
        return Err(ValueError::new(
            "times",
            spec.times_s.last().expect("checked"),
            "beyond the linearised duration",
        ));
    }
    let targets: Vec<(Axis, f64)> = spec
        .horizontal_limits_m
        .iter()
        .map(|&l| (Axis::Horizontal, l))
        .chain(spec.vertical_limits_m.iter().map(|&l| (Axis::Vertical, l)))
        .collect();
    let mut out = Vec::new();
    for (axis, limit_m) in targets {
        let reachable: Vec<u64> = times
            .iter()
            .copied()
            .filter(|&k| lin.best_beta(axis, limit_m, k) <= TARGET_BETA_MAX)
            .collect();
        let pool = if reachable.is_empty() {
            &times[times.len() - 1..]
        } else {
            &reachable[..]
        };
        let crossing_samples = spread(pool, opt.max_crossing_times.max(1));
        let proposal = Arc::new(Proposal::new(
            lin,
            axis,
            limit_m,
            &ProposalOptions {
                directions: opt.directions,
                defensive: opt.defensive,
                crossing_samples,
            },
        )?);
        let one = IsSpec {
            runs: spec.runs,
            times_s: spec.times_s.clone(),
            horizontal_limits_m: if axis == Axis::Horizontal {
                vec![limit_m]
            } else {
                vec![]
            },
            vertical_limits_m: if axis == Axis::Vertical {
                vec![limit_m]
            } else {
                vec![]
            },
        };
        out.push(LimitPlan {
            axis,
            limit_m,
            proposal,
            spec: one,
        });
    }
    Ok(out)
}

impl LimitPlan {
    /// The estimate of this limit from its run set.
    pub fn estimate(&self, cfg: &ModelConfig, set: RunSet) -> LimitEstimate {
        LimitEstimate {
            axis: self.axis,
            limit_m: self.limit_m,
            crossing_times_s: self
                .proposal
                .crossing_samples
                .iter()
                .map(|&k| k as f64 * cfg.dt_s)
                .collect(),
            n_components: self.proposal.n_components(),
            set,
        }
    }
}

/// Estimates P_at and P_by for every limit of `spec`, each limit with its own proposal and
/// `spec.runs` runs (run indices 0..runs under each proposal). `lin` must cover the last
/// time of `spec` (see [`Linearisation::new`]).
pub fn estimate_limits(
    cfg: &Arc<ModelConfig>,
    lin: &Linearisation,
    spec: &IsSpec,
    opt: &MixtureOptions,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Vec<LimitEstimate>, ValueError> {
    limit_plans(cfg, lin, spec, opt)?
        .into_iter()
        .map(|lp| {
            let set = run_set(cfg, &lp.spec, Some(&lp.proposal), progress)?;
            Ok(lp.estimate(cfg, set))
        })
        .collect()
}

#[cfg(test)]
mod tests;
