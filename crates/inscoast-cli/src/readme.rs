//! The README's tables as this tool produces them: `reproduce --readme FILE` and
//! `calibrate --readme FILE` rewrite the text between `<!-- NAME:begin … -->` and
//! `<!-- NAME:end -->` in FILE (`cargo xtask readme` runs both on the workspace README, and a
//! test fails when the README differs from what they write).

use crate::calibrate::{Fit, TAU_MAX_S, TAU_MIN_S};
use crate::report::{ScenarioResult, rms_3d};
use crate::study;
use anyhow::{Context as _, Result};
use inscoast::Parameters;
use inscoast::campaign::{Axis, Component};
use model_description::replace_block;
use std::fmt::Write as _;
use std::path::Path;

/// Scenarios whose mean is a calibration target (so not out of sample).
const FITTED: [&str; 2] = ["gyros", "accelerometers"];

/// Fails unless `file` is readable and has block `name` (checked before any work).
pub fn check_markers(file: &Path, name: &str) -> Result<()> {
    let shown = file.display();
    let text = std::fs::read_to_string(file).with_context(|| format!("--readme {shown}"))?;
    replace_block(&text, name, "").map(|_| ()).with_context(|| {
        format!("--readme {shown}: no <!-- {name}:begin --> … <!-- {name}:end --> markers")
    })
}

/// Rewrites block `name` of `file` (a no-op when it is already `body`).
pub fn write_block(file: &Path, name: &str, body: &str) -> Result<()> {
    let shown = file.display();
    let text = std::fs::read_to_string(file).with_context(|| format!("--readme {shown}"))?;
    let new = replace_block(&text, name, body).with_context(|| {
        format!("--readme {shown}: no <!-- {name}:begin --> … <!-- {name}:end --> markers")
    })?;
    if new != text {
        std::fs::write(file, new).with_context(|| format!("--readme {shown}"))?;
    }
    Ok(())
}

/// Decimals for a metre value in the table: centimetres from 1 m up, millimetres below.
fn digits(x: f64) -> usize {
    if x >= 1.0 { 2 } else { 3 }
}

/// The reproduced table of `inscoast reproduce`.
pub fn reproduced(p: &Parameters, results: &[ScenarioResult]) -> String {
    let mut o = String::new();
    let r0 = &results[0];
    let t = r0.stats.final_time_s();
    let _ = writeln!(
        o,
        "`inscoast reproduce`: {} runs of {t} s per scenario, each study source alone and all together, seed {}, IMU {} Hz, `gyro_gm_tau_s` = {} s, `accel_gm_tau_s` = {} s (the calibrated defaults, below). Horizontal error at {t} s, metres:\n",
        r0.stats.runs, r0.stats.seed, p.imu_rate_hz, p.gyro_gm_tau_s, p.accel_gm_tau_s
    );
    let limits: Vec<f64> = r0
        .stats
        .crossings
        .iter()
        .filter(|c| c.axis == Axis::Horizontal)
        .map(|c| c.limit_m)
        .collect();
    let _ = write!(
        o,
        "| scenario | study mean | inscoast mean | study max | inscoast max |"
    );
    for l in &limits {
        let _ = write!(o, " first run > {l} m |");
    }
    let _ = writeln!(o);
    let _ = writeln!(o, "|---|---|---|---|---|{}", "---|".repeat(limits.len()));
    for r in results {
        let f = r.stats.final_stats();
        let h = f.get(Component::Horizontal);
        let row = study::row(&r.scenario.name);
        let fitted = if FITTED.contains(&r.scenario.name.as_str()) {
            " (fitted)"
        } else {
            ""
        };
        let note = row.map(|r| r.note).filter(|n| !n.is_empty());
        let (study_mean, mean) = match note {
            Some(n) => (
                n.to_string(),
                format!(
                    "3-D RMS {:.2} m at 0 s, {:.2} m at {t} s",
                    rms_3d(&r.stats.series[0]),
                    rms_3d(f)
                ),
            ),
            None => (
                crate::report::optional_number(row.and_then(|r| r.mean_h_m), 2),
                format!("{:.*}{fitted}", digits(h.mean), h.mean),
            ),
        };
        let _ = write!(
            o,
            "| {} | {study_mean} | {mean} | {} | {:.*} |",
            r.scenario.label,
            crate::report::optional_number(row.and_then(|r| r.max_h_m), 2),
            digits(h.max),
            h.max,
        );
        for c in r
            .stats
            .crossings
            .iter()
            .filter(|c| c.axis == Axis::Horizontal)
        {
            let _ = match c.first_time_s() {
                Some(s) => write!(o, " {s:.2} s |"),
                None => write!(o, " never |"),
            };
        }
        let _ = writeln!(o);
    }
    let _ = writeln!(o);
    for c in r0
        .stats
        .crossings
        .iter()
        .filter(|c| c.axis == Axis::Vertical)
    {
        let crossed: u64 = results
            .iter()
            .flat_map(|r| r.stats.crossings.iter())
            .filter(|x| x.axis == Axis::Vertical && x.limit_m == c.limit_m)
            .map(|x| x.runs_crossed)
            .sum();
        let _ = writeln!(
            o,
            "Runs whose vertical error crosses {} m, over all scenarios: {crossed}.",
            c.limit_m
        );
    }
    o
}

/// The calibration table of `inscoast calibrate`.
pub fn calibration(p: &Parameters, runs: u64, fits: &[Fit]) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "`inscoast calibrate`: {runs} runs per campaign, seed {}, IMU {} Hz.\n",
        p.seed, p.imu_rate_hz
    );
    let _ = writeln!(
        o,
        "| parameter | fitted τ | τ range (target ± 2·SE_tot) | mean at the fit | max over {} runs | study max | default in the table |",
        study::RUNS
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|---|");
    for f in fits {
        let r = |x: Option<f64>, edge: String| x.map_or(edge, |v| format!("{v:.3}"));
        let default = match Parameters::default().get(f.parameter) {
            Some(inscoast::Value::Real(x)) => x.to_string(),
            other => format!("{other:?}"),
        };
        let _ = writeln!(
            o,
            "| `{}` | {:.4} s | {} – {} s | {:.4} m (target {} m) | {:.3} m | {} m | {default} s |",
            f.parameter,
            f.tau_s,
            r(f.tau_range_s.0, format!("<{TAU_MIN_S}")),
            r(f.tau_range_s.1, format!(">{TAU_MAX_S}")),
            f.mean_h_m,
            f.target_mean_h_m,
            f.max_h_m,
            f.study_max_h_m,
        );
    }
    o
}
