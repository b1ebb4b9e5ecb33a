//! One module per subcommand, and what they share: the common flags, the parameter set they
//! start from, the worker pool, the progress bar and the campaign loop over scenarios.

pub mod calibrate;
pub mod campaign;
pub mod covariance;
pub mod design;
pub mod imu;
pub mod integrity;
pub mod partial;
pub mod partial_file;
pub mod reproduce;

use crate::report::ScenarioResult;
use crate::{params, study};
use anyhow::{Context as _, Result, anyhow};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use inscoast::campaign::{CampaignSpec, Scenario, run_campaign, scenario_config};
use inscoast::covariance::HORIZON_S;
use inscoast::{Parameters, Value};
use serde::{Deserialize, Serialize};
use std::io::IsTerminal;

/// Per-run values kept for figures, per scenario and error component: beyond this many
/// (runs × output times) the figures show the first runs only, so memory stays bounded.
pub const MAX_RECORDED_VALUES: u64 = 2_000_000;
/// Final N/E/D errors kept for histograms (24 bytes each).
pub const MAX_RECORDED_FINALS: u64 = 1_000_000;

/// The value parser of a numeric flag: `s` parsed as a `T` that `allowed` accepts, else
/// `Err(rule)` (clap's contract; clap puts the flag and the value in front of the rule).
pub fn checked<T: std::str::FromStr>(
    s: &str,
    allowed: impl Fn(&T) -> bool,
    rule: &str,
) -> Result<T, String> {
    s.parse::<T>()
        .ok()
        .filter(|x| allowed(x))
        .ok_or_else(|| rule.to_string())
}

/// `--runs` of the Monte Carlo commands: a whole number ≥ 1.
pub fn runs_parser(s: &str) -> Result<u64, String> {
    if s.parse::<u64>() == Ok(0) {
        return Err("must be at least 1 (number of Monte Carlo runs)".into());
    }
    checked(
        s,
        |_| true,
        "must be a whole number >= 1 (number of Monte Carlo runs)",
    )
}

/// The most worker threads `--threads` accepts. The numbers do not depend on the count, so
/// more threads than cores only cost: each is an OS thread with its own stack, and here 4096
/// took 9 s and 120 MB to start before any run (1024: 0.4 s, 32 MB).
pub const MAX_THREADS: usize = 1024;

/// `--threads`: a whole number from 1 to [`MAX_THREADS`].
pub fn threads_parser(s: &str) -> Result<usize, String> {
    checked(
        s,
        |&n| (1..=MAX_THREADS).contains(&n),
        &format!("must be a whole number from 1 to {MAX_THREADS} (worker threads)"),
    )
}

/// `--seed`: the table's `seed`, an FMI Integer (32 bits, signed) of at least 0.
pub fn seed_parser(s: &str) -> Result<u32, String> {
    checked(
        s,
        |&n: &u32| i32::try_from(n).is_ok(),
        "must be a whole number from 0 to 2147483647 (the FMU's Integer seed)",
    )
}

/// A time the covariance companion must reach (`--duration-s`, `--times`): at most its
/// horizon, refused naming the flag before the companion is asked.
pub fn within_horizon(flag: &str, t_s: f64) -> Result<()> {
    if t_s > HORIZON_S {
        return Err(anyhow!(
            "{flag} {}: must be at most {HORIZON_S} s, the covariance companion's horizon (its linearised variance overflows beyond about 55 h)",
            Value::Real(t_s)
        ));
    }
    Ok(())
}

/// A duration or an interval (s): finite and > 0.
pub fn seconds_parser(s: &str) -> Result<f64, String> {
    checked(
        s,
        |x: &f64| x.is_finite() && *x > 0.0,
        "must be a finite number of seconds > 0",
    )
}

#[derive(Args)]
pub struct CommonArgs {
    /// Random seed (the FMU parameter `seed`), 0 to 2147483647; default: the table's.
    #[arg(long, value_name = "S", value_parser = seed_parser, allow_negative_numbers = true)]
    pub seed: Option<u32>,
    /// Worker threads, 1 to 1024 (default: all cores). The numbers do not depend on it.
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

/// The inputs that define a command's model, as given on its command line: the parameters
/// (`--seed`, `--set`, `--imu`) and the source selection (`--only`, `--off`). A partial file
/// records them, so that `--merge` rebuilds the same model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelInputs {
    /// `--seed`.
    pub seed: Option<u32>,
    /// `--set NAME=VALUE`, in order.
    pub set: Vec<String>,
    /// `--imu`.
    pub imu: Option<String>,
    /// `--only`.
    pub only: Option<String>,
    /// `--off`.
    pub off: Option<String>,
}

impl ModelInputs {
    /// The inputs of a command line.
    pub fn of(
        common: &CommonArgs,
        only: Option<&params::SourceList>,
        off: Option<&params::SourceList>,
    ) -> Self {
        Self {
            seed: common.seed,
            set: common.set.iter().map(ToString::to_string).collect(),
            imu: common.imu.clone(),
            only: only.map(ToString::to_string),
            off: off.map(ToString::to_string),
        }
    }

    /// The parameters these inputs give, as [`base_parameters`] of their command line; a
    /// `--set` this build refuses is named after `set_flag` (e.g. "--merge: --set").
    pub fn parameters(&self, set_flag: &str) -> Result<Parameters> {
        let set = self
            .set
            .iter()
            .map(|a| params::assignment(a).map_err(|e| anyhow!("{set_flag} {a}: {e}")))
            .collect::<Result<Vec<_>>>()?;
        base_parameters(&CommonArgs {
            seed: self.seed,
            threads: None,
            set,
            imu: self.imu.clone(),
        })
    }
}

pub fn base_parameters(c: &CommonArgs) -> Result<Parameters> {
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

pub fn pool(c: &CommonArgs) -> Result<rayon::ThreadPool> {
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

/// Name and version of this binary, as every file it writes records it.
pub fn tool_name() -> String {
    format!("inscoast {}", env!("CARGO_PKG_VERSION"))
}

/// The command line of this invocation, as the run records keep it.
pub fn command_line() -> String {
    std::env::args().collect::<Vec<_>>().join(" ")
}
