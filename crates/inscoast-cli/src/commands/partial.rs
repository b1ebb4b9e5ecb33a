//! The `campaign` command's streamed time series and its scale-out over machines.
//!
//! - **Streamed series**: `timeseries.csv` is written row by row as each output time
//!   finishes (into the staging directory, so a campaign that stops leaves no file), and
//!   only the rows of the printed time table are kept; memory follows the engine's plan
//!   ([`inscoast::campaign::memory_plan`]), whatever the duration.
//! - **Partials**: `--run-range A..B --partial FILE` runs only runs `A..B` and writes their
//!   statistics (moments per block of runs, histograms, crossings) with the inputs that
//!   define the campaign; `--merge FILE… --out DIR` checks that the partials belong to one
//!   campaign and cover its runs exactly, and writes the summary and time series one machine
//!   would have written, bit for bit (only `command`, `threads` and `compute_time_s` of
//!   `summary.json` describe the merging invocation).

use super::partial_file::PartialKind;
use super::{ModelInputs, progress};
use crate::output::{StagedFile, Staging, say};
use crate::report::{self, ScenarioResult};
use crate::{params, summary};
use anyhow::{Result, anyhow};
use inscoast::Parameters;
use inscoast::campaign::{
    BLOCK_RUNS, CampaignPartial, CampaignSpec, Scenario, StreamError, TimeStats, memory_plan,
    merge_partials, run_campaign_streamed, run_partial, scenario_config,
};
use serde::{Deserialize, Serialize};
use std::io::Write as _;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The campaign's partial files.
const CAMPAIGN_PARTIAL: PartialKind = PartialKind {
    format: "inscoast campaign partial, format 1",
    writer: "`inscoast campaign --run-range`",
};

/// The command-line inputs that define a campaign, as the partial's runner gave them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CampaignInputs {
    /// The parameters and the sources.
    pub model: ModelInputs,
    /// `--duration-s` (s).
    pub duration_s: f64,
    /// `--output-interval-s` (s).
    pub output_interval_s: f64,
}

/// What a campaign's partial file holds: the campaign's inputs, the resolved parameters (to
/// check that every partial ran the same model) and the statistics of its runs.
#[derive(Serialize, Deserialize)]
struct PartialContents {
    inputs: CampaignInputs,
    /// The resolved parameter table as JSON text.
    parameters: String,
    scenario: Scenario,
    partial: CampaignPartial,
}

/// Parses `A..B` (half-open run indices, A < B).
pub fn run_range_parser(s: &str) -> Result<Range<u64>, String> {
    let rule = "must be A..B with whole numbers A < B (half-open run indices)";
    let (a, b) = s.split_once("..").ok_or_else(|| rule.to_string())?;
    let (a, b) = match (a.trim().parse::<u64>(), b.trim().parse::<u64>()) {
        (Ok(a), Ok(b)) if a < b => (a, b),
        _ => return Err(rule.into()),
    };
    if !a.is_multiple_of(BLOCK_RUNS) {
        return Err(format!(
            "start {a} must be a multiple of {BLOCK_RUNS} (the block of runs whose statistics merge exactly)"
        ));
    }
    Ok(a..b)
}

/// Rows of the printed time table among `len` output times (about `rows`, first and last
/// included): the same rows [`report::time_table`] picks from a whole series.
fn table_row(j: usize, len: usize, rows: usize) -> bool {
    let step = (len / rows.max(1)).max(1);
    j.is_multiple_of(step) || j + 1 == len
}

/// Runs `scenario`'s campaign on `pool`, writing `timeseries.csv` into `staging` (if any)
/// as each output time finishes. The result's series holds the time table's rows (the
/// first and the final time among them), enough for the printed report and `summary.json`.
pub fn streamed(
    p: &Parameters,
    scenario: Scenario,
    spec: &CampaignSpec,
    pool: &rayon::ThreadPool,
    staging: Option<&Staging>,
    table_rows: usize,
) -> Result<ScenarioResult> {
    let cfg = scenario_config(p, &scenario).map_err(|e| anyhow!("{e}"))?;
    let plan = pool
        .install(|| memory_plan(spec, cfg.dt_s, false))
        .map_err(|e| anyhow!("{e}"))?;
    let len = plan.output_times as usize;
    let mut csv = match staging {
        Some(st) => {
            let f = std::fs::File::create(st.path("timeseries.csv"))
                .map_err(|e| anyhow!("writing timeseries.csv: {e}"))?;
            let mut w = std::io::BufWriter::new(f);
            w.write_all(report::CSV_HEADER.as_bytes())
                .map_err(|e| anyhow!("writing timeseries.csv: {e}"))?;
            Some(w)
        }
        None => None,
    };
    let mut rows: Vec<TimeStats> = Vec::new();
    let mut j = 0usize;
    let pb = progress(spec.runs);
    pb.set_message(scenario.label.clone());
    let mut sink = |t: &TimeStats| -> Result<(), String> {
        if let Some(w) = csv.as_mut() {
            w.write_all(report::csv_row(t).as_bytes())
                .map_err(|e| format!("writing timeseries.csv: {e}"))?;
        }
        if table_row(j, len, table_rows) {
            rows.push(t.clone());
        }
        j += 1;
        Ok(())
    };
    let result = pool.install(|| run_campaign_streamed(&cfg, spec, &|k| pb.inc(k), &mut sink));
    pb.finish_and_clear();
    let (mut stats, _) = result.map_err(|e| match (&e, p.likely_culprit()) {
        (StreamError::Campaign(v), Some(c)) if v.rule.starts_with("must be finite") => {
            anyhow!("{e}; likely parameter: {c}")
        }
        _ => anyhow!("{e}"),
    })?;
    if let Some(w) = csv {
        w.into_inner()
            .map_err(|e| anyhow!("writing timeseries.csv: {e}"))?
            .sync_all()
            .map_err(|e| anyhow!("writing timeseries.csv: {e}"))?;
    }
    stats.series = rows;
    Ok(ScenarioResult {
        scenario,
        cfg,
        stats,
    })
}

/// `campaign --run-range A..B --partial FILE`: runs `runs` of the campaign and writes its
/// partial statistics to `file` (all or nothing).
pub fn write(
    inputs: CampaignInputs,
    p: &Parameters,
    scenario: Scenario,
    spec: &CampaignSpec,
    runs: Range<u64>,
    file: &Path,
    pool: &rayon::ThreadPool,
) -> Result<()> {
    let out = StagedFile::new(file, "--partial")?;
    let cfg = scenario_config(p, &scenario).map_err(|e| anyhow!("{e}"))?;
    let spec = CampaignSpec {
        runs: runs.end,
        ..spec.clone()
    };
    let t0 = Instant::now();
    let pb = progress(runs.end - runs.start);
    let partial = pool
        .install(|| run_partial(&cfg, &spec, runs.clone(), &|k| pb.inc(k)))
        .map_err(|e| match p.likely_culprit() {
            Some(c) if e.rule.starts_with("must be finite") => {
                anyhow!("{e}; likely parameter: {c}")
            }
            _ => anyhow!("{e}"),
        })?;
    pb.finish_and_clear();
    let elapsed = t0.elapsed().as_secs_f64();
    let doc = PartialContents {
        inputs,
        parameters: params::as_json(p).to_string(),
        scenario,
        partial,
    };
    let bytes = CAMPAIGN_PARTIAL.encode(&doc)?;
    out.commit(&bytes)?;
    say(&format!(
        "inscoast campaign: runs {}..{} of {} × {} s: {elapsed:.3} s on {} threads; partial statistics in {} ({} bytes)\n",
        runs.start,
        runs.end,
        doc.scenario.name,
        doc.partial.samples as f64 * doc.partial.dt_s,
        pool.current_num_threads(),
        file.display(),
        bytes.len()
    ));
    Ok(())
}

/// `campaign --merge FILE… [--out DIR]`: the summary and time series of the whole campaign
/// from its partials. `configured`: the command line also set the model or the sources,
/// which a merge takes from its partials and therefore refuses.
pub fn merge(
    files: &[PathBuf],
    out: Option<&Path>,
    configured: bool,
    pool: &rayon::ThreadPool,
) -> Result<()> {
    if configured {
        return Err(anyhow!(
            "--merge: the configuration comes from the partials; drop --seed, --set, --imu, --only, --off, --duration-s, --output-interval-s and --runs"
        ));
    }
    let staging = out.map(Staging::new).transpose()?;
    let t0 = Instant::now();
    let docs = files
        .iter()
        .map(|f| CAMPAIGN_PARTIAL.read::<PartialContents>(f))
        .collect::<Result<Vec<_>>>()?;
    let (head, head_tool) = (&docs[0].body, &docs[0].tool);
    for (f, d) in files.iter().zip(&docs).skip(1) {
        let (tool, d) = (&d.tool, &d.body);
        let differs = if d.parameters != head.parameters {
            Some("parameters")
        } else if d.scenario != head.scenario {
            Some("sources (--only/--off)")
        } else if d.inputs.duration_s.to_bits() != head.inputs.duration_s.to_bits() {
            Some("--duration-s")
        } else if d.inputs.output_interval_s.to_bits() != head.inputs.output_interval_s.to_bits() {
            Some("--output-interval-s")
        } else if tool != head_tool {
            Some("tool version")
        } else {
            None
        };
        if let Some(what) = differs {
            return Err(anyhow!(
                "--merge {}: its {what} differ from those of {} (partials of one campaign only)",
                f.display(),
                files[0].display()
            ));
        }
    }
    let inputs = head.inputs.clone();
    let scenario = head.scenario.clone();
    let p = inputs.model.parameters("--merge: --set")?;
    let resolved = params::as_json(&p).to_string();
    if resolved != head.parameters {
        return Err(anyhow!(
            "--merge {}: its parameters do not follow from its inputs in this build",
            files[0].display()
        ));
    }
    let cfg = scenario_config(&p, &scenario).map_err(|e| anyhow!("{e}"))?;
    let n = docs.len();
    let stats = pool
        .install(|| merge_partials(docs.into_iter().map(|d| d.body.partial).collect()))
        .map_err(|e| anyhow!("--merge: {e}"))?;
    let elapsed = t0.elapsed().as_secs_f64();
    let r = ScenarioResult {
        scenario,
        cfg,
        stats,
    };
    say(&format!(
        "inscoast campaign --merge: {} × {} runs × {} s from {n} partials, seed {}: {elapsed:.3} s\n\n{}\n{}",
        r.scenario.name,
        r.stats.runs,
        r.stats.final_time_s(),
        r.stats.seed,
        report::time_table(&r, 10),
        report::final_details(&r)
    ));
    if let Some(st) = staging {
        let results = vec![r];
        summary::write(&st, &p, &results, elapsed, pool.current_num_threads())?;
        st.write("timeseries.csv", results[0].csv().as_bytes())?;
        let dir = st.commit()?;
        say(&format!(
            "\nwrote summary.json and timeseries.csv to {}\n",
            dir.display()
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_ranges_are_parsed_and_checked() {
        assert_eq!(run_range_parser("0..50"), Ok(0..50));
        assert_eq!(run_range_parser("1024..3000"), Ok(1024..3000));
        assert!(
            run_range_parser("5..50")
                .unwrap_err()
                .contains("multiple of 1024")
        );
        for bad in ["50..50", "a..b", "10", "-1..5"] {
            assert!(run_range_parser(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn table_rows_are_those_of_the_time_table() {
        for len in [1, 5, 15, 201, 10_000_001] {
            let picked: Vec<usize> = (0..len).filter(|&j| table_row(j, len, 10)).collect();
            assert_eq!(picked[0], 0);
            assert_eq!(*picked.last().unwrap(), len - 1);
            assert!(picked.len() < 20, "{len}: {}", picked.len());
        }
    }
}
