//! `inscoast design`: the inverse question — which sensor buys a coast time.
//!
//! - **Coast time of a configuration** at an alert limit L and a risk p: the first time t at
//!   which the covariance companion's probability that the horizontal error exceeds L, with
//!   every active source together, rises above p (a 1 s grid, then bisection to 1 ms). This
//!   is the probability *at* t; the share of runs that crossed L at some sample *by* t, which
//!   the study reports, can only be larger — the Monte Carlo confirmation prints it.
//! - **Largest scale of a source group** (gyros, accelerometers, initial attitude) at a coast
//!   time T: every σ of the group multiplied by k, the other sources kept. In the linearised
//!   model the group's moments scale exactly (means by k, covariances by k²), so one
//!   prediction at T per source gives P(k) for every k, and k is found by bisection; P grows
//!   with k for zero-mean errors (Anderson's inequality), so the root is unique.
//! - **Confirmation**: the nonlinear model at the solution, through a [`RiskEstimator`]:
//!   plain Monte Carlo counting first crossings today; an importance-sampling estimator can
//!   take its place without changing the search.

use anyhow::{Result, anyhow};
use inscoast::campaign::{CampaignSpec, run_campaign};
use inscoast::covariance::{NavMoments, Prediction, predict};
use inscoast::{ModelConfig, Parameters, Source, SourceSet, Value};
use std::sync::Arc;

/// A source group whose σ the inverse search scales.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Group {
    Gyros,
    Accelerometers,
    InitialAttitude,
}

impl Group {
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "gyros" => Ok(Self::Gyros),
            "accelerometers" => Ok(Self::Accelerometers),
            "init_attitude" => Ok(Self::InitialAttitude),
            _ => Err(anyhow!(
                "--group {s}: unknown source group (known: gyros, accelerometers, init_attitude)"
            )),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Gyros => "gyros",
            Self::Accelerometers => "accelerometers",
            Self::InitialAttitude => "init_attitude",
        }
    }

    /// The group's sources.
    pub fn sources(self) -> SourceSet {
        let prefix = match self {
            Self::Gyros => "gyro_",
            Self::Accelerometers => "accel_",
            Self::InitialAttitude => return SourceSet::of(&[Source::InitAttitude]),
        };
        SourceSet::of(
            &Source::ALL
                .iter()
                .copied()
                .filter(|s| s.name().starts_with(prefix))
                .collect::<Vec<_>>(),
        )
    }

    /// The table's parameters that carry the group's σ (all scale linearly into the model's
    /// processes), for the noise model in use.
    pub fn parameters(self, noise_model: i32) -> Vec<&'static str> {
        let mut v: Vec<&'static str> = match (self, noise_model) {
            (Self::InitialAttitude, _) => {
                return vec![
                    "init_roll_sigma_deg",
                    "init_pitch_sigma_deg",
                    "init_yaw_sigma_deg",
                ];
            }
            (Self::Gyros, 0) => vec![
                "gyro_gm_drive_dps",
                "gyro_white_dps",
                "gyro_rrw_dps_per_rts",
            ],
            (Self::Gyros, _) => vec![
                "gyro_arw_deg_rth",
                "gyro_bias_instability_dph",
                "gyro_rrw_deg_h_rth",
            ],
            (Self::Accelerometers, 0) => vec!["accel_gm_drive_g", "accel_white_g"],
            (Self::Accelerometers, _) => vec!["accel_vrw_mps_rth", "accel_bias_instability_ug"],
        };
        let p = if self == Self::Gyros { "gyro" } else { "accel" };
        let rest: &[&'static str] = if p == "gyro" {
            &[
                "gyro_turnon_sigma_dps",
                "gyro_scale_sigma_ppm",
                "gyro_misalign_sigma_mrad",
                "gyro_bias_x_dps",
                "gyro_bias_y_dps",
                "gyro_bias_z_dps",
            ]
        } else {
            &[
                "accel_rrw_g_per_rts",
                "accel_turnon_sigma_g",
                "accel_scale_sigma_ppm",
                "accel_misalign_sigma_mrad",
                "accel_bias_x_g",
                "accel_bias_y_g",
                "accel_bias_z_g",
            ]
        };
        v.extend_from_slice(rest);
        v
    }
}

/// `p` with every σ of `group` multiplied by `k`; the error names a parameter whose scaled
/// value leaves its range.
pub fn scaled(p: &Parameters, group: Group, k: f64) -> Result<Parameters> {
    let mut q = p.clone();
    for name in group.parameters(p.noise_model) {
        if let Some(Value::Real(x)) = p.get(name) {
            q.set(name, Value::Real(x * k))
                .map_err(|e| anyhow!("scaling {} by {k:.4}: {e}", group.name()))?;
        }
    }
    Ok(q)
}

/// Moments of all sources at prediction index `i`, the sources of `group` scaled by `k`.
fn combined(pred: &Prediction, i: usize, group: SourceSet, k: f64) -> NavMoments {
    let t = pred.times_s[i];
    pred.sources
        .iter()
        .zip(&pred.per_source)
        .fold(NavMoments::zero(t), |acc, (s, ms)| {
            let m = ms[i];
            if group.contains(*s) {
                acc + NavMoments {
                    time_s: t,
                    mean: m.mean * k,
                    cov: m.cov * (k * k),
                }
            } else {
                acc + m
            }
        })
}

fn p_exceed(cfg: &ModelConfig, t: f64, limit_m: f64) -> Result<f64> {
    let pred = predict(cfg, &[t], cfg.sources)?;
    Ok(combined(&pred, 0, SourceSet::NONE, 1.0).prob_horizontal_exceeds(limit_m))
}

/// First time (s, to 1 ms) at which P(horizontal error > `limit_m`) exceeds `risk`, all
/// active sources of `cfg`; `None` if not within `max_s`.
pub fn coast_time_s(cfg: &ModelConfig, limit_m: f64, risk: f64, max_s: f64) -> Result<Option<f64>> {
    // 1 s steps to 120 s, then 5 % steps (the probability rises monotonically over the
    // first quarter Schuler period, 21 min, so a coarser grid there misses no crossing).
    let mut grid: Vec<f64> = Vec::new();
    let mut t = 0.0;
    while t < max_s {
        t = if t < 120.0 { t + 1.0 } else { t * 1.05 };
        grid.push(t.min(max_s));
    }
    let pred = predict(cfg, &grid, cfg.sources)?;
    let Some(j) = (0..grid.len()).find(|&i| {
        combined(&pred, i, SourceSet::NONE, 1.0).prob_horizontal_exceeds(limit_m) > risk
    }) else {
        return Ok(None);
    };
    let (mut lo, mut hi) = (if j == 0 { 0.0 } else { grid[j - 1] }, grid[j]);
    while hi - lo > 1e-3 {
        let mid = 0.5 * (lo + hi);
        if p_exceed(cfg, mid, limit_m)? > risk {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Ok(Some(lo))
}

/// The outcome of the inverse search for one group.
#[derive(Debug, Clone, PartialEq)]
pub enum ScaleOutcome {
    /// The largest k, and the companion's probability there.
    Found { k: f64, p: f64 },
    /// Even k = 0 (the group removed) leaves P above the risk: the other sources alone fail.
    Unreachable { p_without_group: f64 },
    /// k = `k_max` still meets the risk.
    AtLeast { k_max: f64, p: f64 },
}

/// Largest scale k ∈ [0, k_max] of `group`'s σ with P(h > L at T) ≤ risk (relative
/// resolution 1e-4).
pub fn largest_scale(
    cfg: &ModelConfig,
    group: Group,
    limit_m: f64,
    coast_s: f64,
    risk: f64,
    k_max: f64,
) -> Result<ScaleOutcome> {
    let pred = predict(cfg, &[coast_s], cfg.sources)?;
    let g = group.sources();
    let p = |k: f64| combined(&pred, 0, g, k).prob_horizontal_exceeds(limit_m);
    let p0 = p(0.0);
    if p0 > risk {
        return Ok(ScaleOutcome::Unreachable {
            p_without_group: p0,
        });
    }
    if p(k_max) <= risk {
        return Ok(ScaleOutcome::AtLeast { k_max, p: p(k_max) });
    }
    let (mut lo, mut hi) = (0.0, k_max);
    while hi - lo > 1e-4 * hi.max(1e-6) {
        let mid = 0.5 * (lo + hi);
        if p(mid) > risk {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Ok(ScaleOutcome::Found { k: lo, p: p(lo) })
}

/// An estimate of P(the horizontal error crosses L by T) from the nonlinear model.
#[derive(Debug, Clone, PartialEq)]
pub struct RiskEstimate {
    pub estimator: String,
    pub p: f64,
    /// Two-sided 95 % interval.
    pub interval: (f64, f64),
    pub detail: String,
}

/// Something that estimates the crossing probability of a configuration (plain Monte Carlo
/// now; importance sampling plugs in here).
pub trait RiskEstimator {
    fn estimate(&self, cfg: &Arc<ModelConfig>, limit_m: f64, coast_s: f64) -> Result<RiskEstimate>;
}

/// Plain Monte Carlo: the share of runs whose horizontal error exceeded L at some IMU sample
/// up to T (the study's "first crossing"), with its Clopper–Pearson interval.
pub struct MonteCarlo {
    pub runs: u64,
}

/// Clopper–Pearson interval of k successes in n at confidence 1 − α.
pub fn clopper_pearson(k: u64, n: u64, alpha: f64) -> (f64, f64) {
    use statrs::distribution::{Beta, ContinuousCDF};
    let (kf, nf) = (k as f64, n as f64);
    let lo = if k == 0 {
        0.0
    } else {
        Beta::new(kf, nf - kf + 1.0)
            .map(|b| b.inverse_cdf(alpha / 2.0))
            .unwrap_or(0.0)
    };
    let hi = if k == n {
        1.0
    } else {
        Beta::new(kf + 1.0, nf - kf)
            .map(|b| b.inverse_cdf(1.0 - alpha / 2.0))
            .unwrap_or(1.0)
    };
    (lo, hi)
}

impl RiskEstimator for MonteCarlo {
    fn estimate(&self, cfg: &Arc<ModelConfig>, limit_m: f64, coast_s: f64) -> Result<RiskEstimate> {
        let mut spec = CampaignSpec::new(self.runs, coast_s);
        spec.output_interval_s = coast_s;
        spec.horizontal_limits_m = vec![limit_m];
        let stats = run_campaign(cfg, &spec, &|_| {})?;
        let k = stats.crossings[0].runs_crossed;
        Ok(RiskEstimate {
            estimator: "Monte Carlo (first crossings)".into(),
            p: k as f64 / self.runs as f64,
            interval: clopper_pearson(k, self.runs, 0.05),
            detail: format!(
                "{k} of {} runs crossed {limit_m} m by {coast_s} s",
                self.runs
            ),
        })
    }
}
