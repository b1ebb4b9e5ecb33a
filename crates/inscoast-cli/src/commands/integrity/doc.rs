//! `integrity.json` and `integrity_run.json`: their serialised rows (the field docs are the
//! schema) and [`assemble`], which forms the document from the run sets of a [`IntegrityPlan`].

use super::Z95;
use super::plan::{IntegrityPlan, JobKind};
use crate::params;
use anyhow::Result;
use inscoast::SourceSet;
use inscoast::campaign::Axis;
use inscoast::covariance::predict;
use inscoast::integrity::{
    CoastTime, Estimate, Event, ProtectionLevel, RunSet, VplMethod, coast_time_at_risk,
};
use serde::Serialize;

pub(super) fn axis_name(a: Axis) -> &'static str {
    match a {
        Axis::Horizontal => "horizontal",
        Axis::Vertical => "vertical",
    }
}

/// One estimated probability (integrity.json `estimates`).
#[derive(Debug, Clone, Serialize)]
pub struct EstimateRow {
    /// "horizontal" (√(N² + E²)) or "vertical" (|D|).
    pub axis: &'static str,
    /// Alert limit (m).
    pub limit_m: f64,
    /// Coast time (s).
    pub time_s: f64,
    /// "at": error above the limit at time_s; "by": above it at some IMU sample up to time_s.
    pub event: &'static str,
    /// Estimated probability.
    pub p: f64,
    /// Relative standard error se/p (null when no run hit: p = 0).
    pub rel_se: Option<f64>,
    /// Kish effective sample size of the runs that hit.
    pub ess: f64,
    /// "importance_sampling" or "plain_monte_carlo".
    pub method: &'static str,
    /// Standard error.
    pub se: f64,
    /// Runs that hit.
    pub hits: u64,
    /// Runs.
    pub runs: u64,
}

impl EstimateRow {
    fn of(e: &Estimate, method: &'static str) -> Self {
        Self {
            axis: axis_name(e.axis),
            limit_m: e.limit_m,
            time_s: e.time_s,
            event: match e.event {
                Event::At => "at",
                Event::By => "by",
            },
            p: e.p,
            rel_se: e.rel_se(),
            ess: e.ess,
            method,
            se: e.se,
            hits: e.hits,
            runs: e.runs,
        }
    }
}

/// The coast time at a risk (integrity.json `coast_time_at_risk`).
#[derive(Debug, Clone, Serialize)]
pub struct CoastRow {
    pub axis: &'static str,
    pub limit_m: f64,
    /// Integrity risk: the largest tolerated P_by.
    pub risk: f64,
    /// Longest coast time (s) with P_by(limit, t) ≤ risk (log-linear interpolation between
    /// estimate times); null: not reached by the last time (the coast time is longer).
    pub time_s: Option<f64>,
    /// Lower end of its 95 % interval (from the upper bound of P_by); null as for time_s.
    pub time_lo_s: Option<f64>,
    /// Upper end (from the lower bound of P_by); null: beyond the last time.
    pub time_hi_s: Option<f64>,
}

impl CoastRow {
    fn of(c: &CoastTime) -> Self {
        Self {
            axis: axis_name(c.axis),
            limit_m: c.limit_m,
            risk: c.risk,
            time_s: c.time_s,
            time_lo_s: c.time_lo_s,
            time_hi_s: c.time_hi_s,
        }
    }
}

/// The companion's Gaussian P_at (integrity.json `companion`).
#[derive(Debug, Clone, Serialize)]
pub struct CompanionRow {
    pub axis: &'static str,
    pub limit_m: f64,
    pub time_s: f64,
    /// P(error > limit at time_s) of the linearised model's Gaussian error.
    pub p: f64,
}

/// Protection levels at one time (integrity.json `protection_levels`).
#[derive(Debug, Clone, Serialize)]
pub struct ProtectionLevelRow {
    pub time_s: f64,
    pub risk: f64,
    /// K_H · d_major (m).
    pub hpl_m: f64,
    /// K_V · σ_D (m), plus the second-order tilt bound with `vpl_method` second-order.
    pub vpl_m: f64,
    pub k_h: f64,
    pub k_v: f64,
    /// Semi-major axis of the 1σ horizontal ellipse (m).
    pub d_major_m: f64,
    /// Down error 1σ (m).
    pub sigma_d_m: f64,
}

impl ProtectionLevelRow {
    fn of(p: &ProtectionLevel) -> Self {
        Self {
            time_s: p.time_s,
            risk: p.risk,
            hpl_m: p.hpl_m,
            vpl_m: p.vpl_m,
            k_h: p.k_h,
            k_v: p.k_v,
            d_major_m: p.d_major_m,
            sigma_d_m: p.sigma_d_m,
        }
    }
}

/// The IS check of a protection level: P(error > PL) for the full model.
#[derive(Debug, Clone, Serialize)]
pub struct ProtectionLevelCheckRow {
    pub axis: &'static str,
    pub time_s: f64,
    pub risk: f64,
    /// The protection level checked (m).
    pub level_m: f64,
    /// P(error > level at time_s), importance sampling of the full model.
    pub p: f64,
    pub rel_se: Option<f64>,
    pub ess: f64,
    /// Upper end of the 95 % interval of p.
    pub p_hi: f64,
    /// p_hi ≤ risk: the level bounds the full model's error at the risk.
    pub holds: bool,
}

/// Proposal settings, for the record.
#[derive(Debug, Clone, Serialize)]
pub struct ProposalRow {
    pub axis: &'static str,
    pub limit_m: f64,
    pub crossing_times_s: Vec<f64>,
    pub components: usize,
    pub directions: usize,
    pub defensive: f64,
    /// Mean likelihood ratio over the runs (1 in expectation) and its standard error.
    pub weight_mean: f64,
    pub weight_se: f64,
    pub weight_max: f64,
}

/// integrity.json: the results alone, the same bytes for a configuration and seed however
/// the runs were computed (threads, machines, run ranges merged); how they were computed
/// is in [`RunRecord`].
#[derive(Debug, Clone, Serialize)]
pub struct IntegrityDoc {
    pub tool: String,
    pub seed: u64,
    /// Importance-sampling runs per limit.
    pub runs: u64,
    pub plain_runs: u64,
    pub duration_s: f64,
    pub imu_rate_hz: f64,
    /// "linear" (VPL = K_V·σ_D) or "second-order" (VPL = K_V(r/2)·σ_D + b(r/2)).
    pub vpl_method: &'static str,
    pub active_sources: Vec<&'static str>,
    pub estimates: Vec<EstimateRow>,
    pub coast_time_at_risk: Vec<CoastRow>,
    pub companion: Vec<CompanionRow>,
    pub protection_levels: Vec<ProtectionLevelRow>,
    pub protection_level_checks: Vec<ProtectionLevelCheckRow>,
    pub proposals: Vec<ProposalRow>,
    pub parameters: serde_json::Value,
}

impl IntegrityDoc {
    /// (axis, alert limit in m) of each importance-sampled run set, in the order of the
    /// estimates.
    pub fn importance_sampled_limits(&self) -> Vec<(&'static str, f64)> {
        let mut keys: Vec<(&'static str, f64)> = self
            .estimates
            .iter()
            .filter(|e| e.method == "importance_sampling")
            .map(|e| (e.axis, e.limit_m))
            .collect();
        keys.dedup();
        keys
    }
}

/// integrity_run.json: how integrity.json was computed.
#[derive(Debug, Clone, Serialize)]
pub struct RunRecord {
    /// Name and version of the binary.
    pub tool: String,
    /// The command line (for a merge: the merge's; the partials' are in `partials`).
    pub command: String,
    /// Worker threads.
    pub threads: usize,
    /// Wall time of the runs (s); for a merge, the sum over its partials.
    pub compute_time_s: f64,
    /// For a merge: each partial's run range, command and compute time.
    pub partials: Vec<serde_json::Value>,
}

/// integrity.json from the run sets of `prep.jobs` (same order).
pub fn assemble(prep: &IntegrityPlan, sets: &[RunSet]) -> Result<IntegrityDoc> {
    let cfg = &prep.cfg;
    let times = &prep.times;
    let pred = predict(cfg, times, SourceSet::ALL)?;
    let mut companion = Vec::new();
    for m in pred.total() {
        for &l in &prep.horizontal_limits_m {
            companion.push(CompanionRow {
                axis: "horizontal",
                limit_m: l,
                time_s: m.time_s,
                p: m.prob_horizontal_exceeds(l),
            });
        }
        for &l in &prep.vertical_limits_m {
            companion.push(CompanionRow {
                axis: "vertical",
                limit_m: l,
                time_s: m.time_s,
                p: m.prob_vertical_exceeds(l),
            });
        }
    }
    let mut estimates = Vec::new();
    let mut plain_rows = Vec::new();
    let mut coast = Vec::new();
    let mut proposals = Vec::new();
    let mut checks = Vec::new();
    for (job, set) in prep.jobs.iter().zip(sets) {
        match job.kind {
            JobKind::Limit => {
                let prop = job.proposal.as_ref().expect("limit jobs have a proposal");
                let limit_m = prop.limit_m;
                estimates.extend(
                    set.estimates
                        .iter()
                        .map(|e| EstimateRow::of(e, "importance_sampling")),
                );
                let by = set.series(job.axis, limit_m, Event::By);
                for &r in &prep.risks {
                    coast.push(CoastRow::of(&coast_time_at_risk(&by, r, Z95)));
                }
                proposals.push(ProposalRow {
                    axis: axis_name(job.axis),
                    limit_m,
                    crossing_times_s: prop
                        .crossing_samples
                        .iter()
                        .map(|&k| k as f64 * cfg.dt_s)
                        .collect(),
                    components: prop.n_components(),
                    directions: prep.mixture.directions,
                    defensive: prep.mixture.defensive,
                    weight_mean: set.weight_mean,
                    weight_se: set.weight_se,
                    weight_max: set.weight_max,
                });
            }
            JobKind::Plain => plain_rows.extend(
                set.estimates
                    .iter()
                    .map(|e| EstimateRow::of(e, "plain_monte_carlo")),
            ),
            JobKind::Check { level_m, risk, .. } => {
                let e = set.series(job.axis, level_m, Event::At)[0];
                let p_hi = e.interval(Z95).1;
                checks.push(ProtectionLevelCheckRow {
                    axis: axis_name(job.axis),
                    time_s: e.time_s,
                    risk,
                    level_m,
                    p: e.p,
                    rel_se: e.rel_se(),
                    ess: e.ess,
                    p_hi,
                    holds: p_hi <= risk,
                });
            }
        }
    }
    estimates.extend(plain_rows);
    Ok(IntegrityDoc {
        tool: crate::commands::tool_name(),
        seed: cfg.seed,
        runs: prep.jobs.first().map_or(0, |j| j.spec.runs),
        plain_runs: prep
            .jobs
            .iter()
            .find(|j| matches!(j.kind, JobKind::Plain))
            .map_or(0, |j| j.spec.runs),
        duration_s: *times.last().expect("checked"),
        imu_rate_hz: prep.params.imu_rate_hz,
        vpl_method: match prep.vpl_method {
            VplMethod::Linear => "linear",
            VplMethod::SecondOrder => "second-order",
        },
        active_sources: inscoast::Source::ALL
            .iter()
            .filter(|s| cfg.active(**s))
            .map(|s| s.name())
            .collect(),
        estimates,
        coast_time_at_risk: coast,
        companion,
        protection_levels: prep
            .protection_levels
            .iter()
            .map(ProtectionLevelRow::of)
            .collect(),
        protection_level_checks: checks,
        proposals,
        parameters: params::as_json(&prep.params),
    })
}
