//! `summary.json` of `reproduce` and `campaign`: the settings of the campaign and, per
//! scenario, its statistics. The field docs of [`Summary`] and of the report types it holds
//! ([`crate::report::ScenarioSummary`] and below) are the file's schema; the README's
//! "summary.json" section lists it. Keys are written in alphabetical order at every level.

use crate::commands::command_line;
use crate::output::Staging;
use crate::report::{ScenarioResult, ScenarioSummary};
use crate::{params, report, study};
use anyhow::{Context as _, Result};
use inscoast::Parameters;
use serde::Serialize;

/// The whole file.
#[derive(Serialize)]
pub struct Summary<'a> {
    /// The tool and its version, e.g. `inscoast 0.1.0`.
    pub tool: String,
    /// The command line that wrote the file.
    pub command: &'a str,
    /// The SIMD path the runs took (`scalar`, `avx2`, `avx512`, …); the numbers do not depend on it.
    pub simd_path: &'static str,
    /// Runs stepped side by side on that path.
    pub simd_lanes: usize,
    /// The campaign's seed (the FMU parameter `seed`).
    pub seed: u64,
    /// Monte Carlo runs of each scenario (run indices 0..N).
    pub runs_per_scenario: u64,
    /// Coasting time of each run (s), as the engine reached it in whole IMU samples.
    pub duration_s: f64,
    /// IMU sample rate (Hz).
    pub imu_rate_hz: f64,
    /// Worker threads; the numbers do not depend on it.
    pub threads: usize,
    /// Wall time of the runs (s), figures and files excluded.
    pub compute_time_s: f64,
    /// The alert limits the crossings are counted against (m).
    pub alert_limits_m: AlertLimits,
    /// Significance level of the `reject_at_5_percent` decisions of `jarque_bera_final`.
    pub jarque_bera_alpha: f64,
    /// Every parameter of the variable table by name, in the table's unit.
    pub parameters: serde_json::Value,
    /// One entry per scenario, in the order printed.
    pub scenarios: Vec<ScenarioSummary>,
}

/// The study's alert limits (m).
#[derive(Serialize)]
pub struct AlertLimits {
    /// Horizontal alert limits (m).
    pub horizontal: &'static [f64],
    /// Vertical alert limits (m).
    pub vertical: &'static [f64],
}

/// Writes `summary.json` of `results` (at least one) into the staging directory, with the
/// command line of this process.
pub fn write(
    st: &Staging,
    p: &Parameters,
    results: &[ScenarioResult],
    elapsed_s: f64,
    threads: usize,
) -> Result<()> {
    st.write(
        "summary.json",
        &to_json(p, &command_line(), results, elapsed_s, threads)?,
    )
}

/// `summary.json` of `results` (at least one) as pretty-printed bytes.
pub fn to_json(
    p: &Parameters,
    command: &str,
    results: &[ScenarioResult],
    elapsed_s: f64,
    threads: usize,
) -> Result<Vec<u8>> {
    let r0 = &results[0];
    let simd = inscoast::simd::process_path()?;
    let doc = Summary {
        tool: crate::commands::tool_name(),
        command,
        simd_path: simd.name(),
        simd_lanes: simd.lanes(),
        seed: r0.stats.seed,
        runs_per_scenario: r0.stats.runs,
        duration_s: r0.stats.final_time_s(),
        imu_rate_hz: p.imu_rate_hz,
        threads,
        compute_time_s: elapsed_s,
        alert_limits_m: AlertLimits {
            horizontal: &study::HORIZONTAL_LIMITS_M,
            vertical: &study::VERTICAL_LIMITS_M,
        },
        jarque_bera_alpha: report::JB_ALPHA,
        parameters: params::as_json(p),
        scenarios: results.iter().map(ScenarioResult::summary).collect(),
    };
    // Through `Value` (a sorted map): the keys come out in alphabetical order at every level.
    let value = serde_json::to_value(&doc).context("summary.json")?;
    serde_json::to_vec_pretty(&value).context("summary.json")
}
