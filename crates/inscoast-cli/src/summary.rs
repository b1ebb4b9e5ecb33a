//! `summary.json` of `reproduce` and `campaign`.

use crate::report::ScenarioResult;
use crate::{params, report, study};
use anyhow::{Context as _, Result};
use inscoast::Parameters;
use serde_json::json;

pub fn to_json(
    p: &Parameters,
    command: &str,
    results: &[ScenarioResult],
    elapsed_s: f64,
    threads: usize,
) -> Result<Vec<u8>> {
    let r0 = &results[0];
    let simd = inscoast::simd::process_path()?;
    let doc = json!({
        "tool": format!("inscoast {}", env!("CARGO_PKG_VERSION")),
        "command": command,
        "simd_path": simd.name(),
        "simd_lanes": simd.lanes(),
        "seed": r0.stats.seed,
        "runs_per_scenario": r0.stats.runs,
        "duration_s": r0.stats.final_time_s(),
        "imu_rate_hz": p.imu_rate_hz,
        "threads": threads,
        "compute_time_s": elapsed_s,
        "alert_limits_m": {"horizontal": study::HORIZONTAL_LIMITS_M, "vertical": study::VERTICAL_LIMITS_M},
        "jarque_bera_alpha": report::JB_ALPHA,
        "parameters": params::as_json(p),
        "scenarios": results.iter().map(ScenarioResult::summary).collect::<Vec<_>>(),
    });
    serde_json::to_vec_pretty(&doc).context("summary.json")
}
