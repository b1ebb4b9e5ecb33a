//! From [`Settings`] to the run sets of one integrity command, before any run: the
//! parameters, the model configuration, the estimate times and limits, the protection levels,
//! the linearisation and each run set's proposal. Deterministic for its settings.

use super::Settings;
use super::doc::axis_name;
use crate::commands::within_horizon;
use crate::params;
use anyhow::{Result, anyhow, bail};
use inscoast::campaign::{Axis, scenario_config};
use inscoast::integrity::{
    self, IsSpec, KOverride, Linearisation, MixtureOptions, Proposal, ProposalOptions,
    ProtectionLevel, VplMethod, protection_levels_with,
};
use inscoast::{ModelConfig, Parameters, Value};
use std::sync::Arc;

pub(super) fn parse_list(flag: &str, s: &str, allow_none: bool) -> Result<Vec<f64>> {
    if allow_none && s.trim() == "none" {
        return Ok(Vec::new());
    }
    let mut out = Vec::new();
    for item in s.split(',').map(str::trim).filter(|x| !x.is_empty()) {
        match item.parse::<f64>() {
            Ok(x) if x.is_finite() && x > 0.0 => out.push(x),
            _ => bail!("{flag} {item}: must be a finite number > 0"),
        }
    }
    if out.is_empty() && !allow_none {
        bail!("{flag} {s:?}: needs at least one value");
    }
    Ok(out)
}

pub(super) fn k_override(s: Option<&str>) -> Result<KOverride> {
    let Some(s) = s else {
        return Ok(KOverride::default());
    };
    let v = parse_list("--k-factor", s, false)?;
    match v.as_slice() {
        [k] => Ok(KOverride {
            k_h: Some(*k),
            k_v: Some(*k),
        }),
        [h, v] => Ok(KOverride {
            k_h: Some(*h),
            k_v: Some(*v),
        }),
        _ => bail!("--k-factor {s}: expected KH,KV or one value for both"),
    }
}

/// Every `interval_s` to `duration_s`, ending exactly at it.
pub(super) fn default_times(duration_s: f64, interval_s: f64) -> Vec<f64> {
    let mut t: Vec<f64> = (1u32..)
        .map(|k| f64::from(k) * interval_s)
        .take_while(|&t| t < duration_s - 1e-9)
        .collect();
    t.push(duration_s);
    t
}

/// What a job is for.
#[derive(Debug, Clone)]
pub enum JobKind {
    /// The estimates of one alert limit.
    Limit,
    /// Plain Monte Carlo of every limit.
    Plain,
    /// The IS check of a protection level (m) at the last time, for an integrity risk.
    Check {
        /// The level checked (m).
        level_m: f64,
        /// Its integrity risk.
        risk: f64,
    },
}

/// One run set of the command.
#[derive(Debug, Clone)]
pub struct Job {
    /// Shown in the progress bar and in partial files.
    pub label: String,
    /// What its estimates are for.
    pub kind: JobKind,
    /// Axis of its limit (plain Monte Carlo: every limit; the field is unused).
    pub axis: Axis,
    /// Its runs, times and limits.
    pub spec: IsSpec,
    /// `None`: the nominal measure (plain Monte Carlo).
    pub proposal: Option<Arc<Proposal>>,
}

/// The configuration, derived quantities and run sets of one integrity command, before
/// any run: deterministic for its [`Settings`].
pub struct IntegrityPlan {
    /// The parameters after `--imu`, `--set` and `--seed`.
    pub params: Parameters,
    /// The model configuration of the source selection.
    pub cfg: Arc<ModelConfig>,
    /// Estimate times (s).
    pub times: Vec<f64>,
    /// Horizontal alert limits (m).
    pub horizontal_limits_m: Vec<f64>,
    /// Vertical alert limits (m).
    pub vertical_limits_m: Vec<f64>,
    /// Integrity risks, descending.
    pub risks: Vec<f64>,
    /// Protection levels at every time and risk.
    pub protection_levels: Vec<ProtectionLevel>,
    /// Mixture settings.
    pub mixture: MixtureOptions,
    /// How the VPL is formed.
    pub vpl_method: VplMethod,
    /// The run sets: the limits, then plain Monte Carlo, then the protection-level checks.
    pub jobs: Vec<Job>,
}

impl IntegrityPlan {
    /// Run indices span `0..total_runs()` over every job.
    pub fn total_runs(&self) -> u64 {
        self.jobs.iter().map(|j| j.spec.runs).max().unwrap_or(0)
    }
}

/// Derives the configuration, protection levels, linearisation and every job's proposal.
pub fn prepare(s: &Settings) -> Result<IntegrityPlan> {
    let p = s.model.parameters("--set")?;
    let list = |flag: &str, v: &Option<String>| {
        v.as_deref()
            .map(params::source_list)
            .transpose()
            .map_err(|e| anyhow!("{flag}: {e}"))
    };
    let (only, off) = (list("--only", &s.model.only)?, list("--off", &s.model.off)?);
    let scenario = params::selection(only.as_ref(), off.as_ref());
    let cfg = scenario_config(&p, &scenario)?;
    let horizontal_limits_m = parse_list("--limit-m", &s.limit_m, true)?;
    let vertical_limits_m = parse_list("--vertical-limit-m", &s.vertical_limit_m, true)?;
    if horizontal_limits_m.is_empty() && vertical_limits_m.is_empty() {
        bail!("--limit-m and --vertical-limit-m: at least one alert limit is needed");
    }
    // The proposal and the protection levels come from the covariance companion.
    let times = match &s.times {
        Some(t) => {
            let times = parse_list("--times", t, false)?;
            for &t in &times {
                within_horizon("--times", t)?;
            }
            times
        }
        None => {
            within_horizon("--duration-s", s.duration_s)?;
            // Checked before the list is made: a tiny interval would fill the memory first.
            let n = s.duration_s / s.interval_s;
            if n > integrity::MAX_TIMES as f64 {
                bail!(
                    "--interval-s {}: gives {} estimate times over {} s, more than {}; use at least {} s",
                    Value::Real(s.interval_s),
                    Value::Real(n.ceil()),
                    Value::Real(s.duration_s),
                    integrity::MAX_TIMES,
                    Value::Real(s.duration_s / integrity::MAX_TIMES as f64),
                );
            }
            default_times(s.duration_s, s.interval_s)
        }
    };
    let k = k_override(s.k_factor.as_deref())?;
    let mut risks = s.risk.clone();
    risks.sort_by(|x, y| y.total_cmp(x));
    risks.dedup();
    let mixture = MixtureOptions {
        directions: s.directions,
        defensive: s.defensive,
        ..Default::default()
    };
    let spec = IsSpec {
        runs: s.runs,
        times_s: times.clone(),
        horizontal_limits_m: horizontal_limits_m.clone(),
        vertical_limits_m: vertical_limits_m.clone(),
    };
    let samples = spec.samples(cfg.dt_s)?;
    // Protection levels first: they check the K override before the linearisation.
    let mut protection_levels = Vec::new();
    for &r in &risks {
        protection_levels.extend(protection_levels_with(&cfg, &times, r, k, s.vpl_method)?);
    }
    let last = *samples.last().expect("checked");
    let linearisation = Linearisation::new(&cfg, last)?;
    let mut jobs: Vec<Job> = integrity::limit_plans(&cfg, &linearisation, &spec, &mixture)?
        .into_iter()
        .map(|lp| Job {
            label: format!("{} {} m", axis_name(lp.axis), lp.limit_m),
            kind: JobKind::Limit,
            axis: lp.axis,
            spec: lp.spec,
            proposal: Some(lp.proposal),
        })
        .collect();
    if s.plain_runs > 0 {
        jobs.push(Job {
            label: "plain Monte Carlo".into(),
            kind: JobKind::Plain,
            axis: Axis::Horizontal,
            spec: IsSpec {
                runs: s.plain_runs,
                ..spec.clone()
            },
            proposal: None,
        });
    }
    if !s.no_pl_check {
        let t_last = *times.last().expect("checked");
        for pl in protection_levels
            .iter()
            .filter(|x| (x.time_s - t_last).abs() < 1e-9)
        {
            for (axis, level) in [(Axis::Horizontal, pl.hpl_m), (Axis::Vertical, pl.vpl_m)] {
                if level.is_nan() || level <= 0.0 {
                    continue;
                }
                let proposal = Proposal::new(
                    &linearisation,
                    axis,
                    level,
                    &ProposalOptions {
                        directions: mixture.directions,
                        defensive: mixture.defensive,
                        crossing_samples: vec![last],
                    },
                )?;
                let (h, v) = match axis {
                    Axis::Horizontal => (vec![level], vec![]),
                    Axis::Vertical => (vec![], vec![level]),
                };
                jobs.push(Job {
                    label: format!(
                        "{} protection level {level} m, risk {}",
                        axis_name(axis),
                        pl.risk
                    ),
                    kind: JobKind::Check {
                        level_m: level,
                        risk: pl.risk,
                    },
                    axis,
                    spec: IsSpec {
                        runs: s.runs,
                        times_s: vec![t_last],
                        horizontal_limits_m: h,
                        vertical_limits_m: v,
                    },
                    proposal: Some(Arc::new(proposal)),
                });
            }
        }
    }
    Ok(IntegrityPlan {
        params: p,
        cfg,
        times,
        horizontal_limits_m,
        vertical_limits_m,
        risks,
        protection_levels,
        mixture,
        vpl_method: s.vpl_method,
        jobs,
    })
}
