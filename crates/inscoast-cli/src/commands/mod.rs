//! One module per subcommand, and what they share: the common flags, the parameter set they
//! start from, the worker pool, the progress bar and the campaign loop over scenarios.

pub mod calibrate;
pub mod campaign;
pub mod covariance;
pub mod design;
pub mod imu;
pub mod integrity;
pub mod partial;
pub mod reproduce;

use crate::report::ScenarioResult;
use crate::{params, study};
use anyhow::{Context as _, Result, anyhow};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use inscoast::campaign::{CampaignSpec, Scenario, run_campaign, scenario_config};
use inscoast::{Parameters, Value};
use std::io::IsTerminal;

/// Per-run values kept for figures, per scenario and error component: beyond this many
/// (runs × output times) the figures show the first runs only, so memory stays bounded.
pub const MAX_RECORDED_VALUES: u64 = 2_000_000;
/// Final N/E/D errors kept for histograms (24 bytes each).
pub const MAX_RECORDED_FINALS: u64 = 1_000_000;

pub fn runs_parser(s: &str) -> Result<u64, String> {
    match s.parse::<u64>() {
        Ok(0) => Err("must be at least 1 (number of Monte Carlo runs)".into()),
        Ok(n) => Ok(n),
        Err(_) => Err("must be a whole number >= 1 (number of Monte Carlo runs)".into()),
    }
}

pub fn threads_parser(s: &str) -> Result<usize, String> {
    match s.parse::<usize>() {
        Ok(0) | Err(_) => Err("must be a whole number >= 1 (worker threads)".into()),
        Ok(n) => Ok(n),
    }
}

pub fn seconds_parser(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        _ => Err("must be a finite number of seconds > 0".into()),
    }
}

#[derive(Args)]
pub struct Common {
    /// Random seed (the FMU parameter `seed`); default: the table's.
    #[arg(long, value_name = "S")]
    pub seed: Option<u32>,
    /// Worker threads (default: all cores). The numbers do not depend on it.
    #[arg(long, value_name = "N", value_parser = threads_parser)]
    pub threads: Option<usize>,
    /// Set a parameter of the variable table, in its unit, e.g. `--set gyro_gm_tau_s=3`
    /// (s) or `--set init_yaw_sigma_deg=0.1` (deg). Repeatable; `inscoast params` lists them.
    #[arg(long = "set", value_name = "NAME=VALUE", value_parser = params::assignment)]
    pub set: Vec<params::Assignment>,
    /// Start from an IMU preset (`inscoast imu list`), applied before any --set.
    #[arg(long, value_name = "NAME")]
    pub imu: Option<String>,
}

pub fn base_parameters(c: &Common) -> Result<Parameters> {
    let mut p = Parameters::default();
    if let Some(name) = &c.imu {
        imu::apply(name, &mut p)?;
    }
    params::apply(&mut p, &c.set)?;
    if let Some(s) = c.seed {
        let s =
            i32::try_from(s).map_err(|_| anyhow!("--seed {s}: must be at most {}", i32::MAX))?;
        p.set("seed", Value::Integer(s))?;
    }
    Ok(p)
}

pub fn pool(c: &Common) -> Result<rayon::ThreadPool> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(n) = c.threads {
        b = b.num_threads(n);
    }
    b.build().context("--threads")
}

pub fn progress(total: u64) -> ProgressBar {
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(total);
    if let Ok(style) =
        ProgressStyle::with_template("{spinner} {msg:<18} [{bar:40}] {pos}/{len} runs ({eta})")
    {
        pb.set_style(style.progress_chars("=> "));
    }
    pb
}

pub fn spec(runs: u64, duration_s: f64, interval_s: f64) -> CampaignSpec {
    let mut s = CampaignSpec::new(runs, duration_s);
    s.output_interval_s = interval_s;
    s.horizontal_limits_m = study::HORIZONTAL_LIMITS_M.to_vec();
    s.vertical_limits_m = study::VERTICAL_LIMITS_M.to_vec();
    s
}

pub fn run_scenarios(
    p: &Parameters,
    scenarios: Vec<Scenario>,
    spec: &CampaignSpec,
    pool: &rayon::ThreadPool,
) -> Result<Vec<ScenarioResult>> {
    // Every configuration is checked before the first run.
    let cfgs = scenarios
        .iter()
        .map(|s| scenario_config(p, s))
        .collect::<Result<Vec<_>, _>>()?;
    let pb = progress(spec.runs * scenarios.len() as u64);
    pb.set_message(format!("{} scenarios", scenarios.len()));
    // The scenarios run side by side in the pool: each campaign's numbers do not depend on
    // the threads, and one campaign's serial folds and tail chunks leave no core idle.
    let stats = pool.install(|| {
        use rayon::prelude::*;
        cfgs.par_iter()
            .map(|cfg| run_campaign(cfg, spec, &|k| pb.inc(k)))
            .collect::<Vec<_>>()
    });
    let mut out = Vec::new();
    for ((scenario, cfg), stats) in scenarios.into_iter().zip(cfgs).zip(stats) {
        let stats = stats.map_err(|e| match p.likely_culprit() {
            Some(c) if e.rule.starts_with("must be finite") => {
                anyhow!("{e}; likely parameter: {c}")
            }
            _ => e.into(),
        })?;
        out.push(ScenarioResult {
            scenario,
            cfg,
            stats,
        });
    }
    pb.finish_and_clear();
    Ok(out)
}

/// The SIMD path the campaigns took (`INSCOAST_SIMD` or the widest the CPU has; a bad
/// value has already stopped the campaign with its own message).
pub fn simd_name() -> &'static str {
    inscoast::simd::process_path().map_or("?", |p| p.name())
}

pub fn command_line() -> String {
    std::env::args().collect::<Vec<_>>().join(" ")
}
