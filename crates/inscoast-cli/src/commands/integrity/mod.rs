//! `inscoast integrity`: exceedance probabilities of the full model at aviation risk levels
//! by importance sampling ([`inscoast::integrity`]), the coast time at a given integrity
//! risk, protection levels from the covariance companion with their IS check, the printed
//! report, `integrity.json` and the two figures.

//!
//! - [`args`]: the command line and the [`Settings`] the results depend on;
//! - [`plan`]: the run sets those settings give, before any run;
//! - [`doc`]: `integrity.json` from the run sets;
//! - [`report`](mod@report): the printed text;
//! - [`figures`]: the two figures;
//! - [`split`]: one command spread over machines (`--run-range`/`--partial`, `--merge`).
//!
//! This module runs the command on one machine and writes its outputs.

mod args;
mod doc;
pub mod figures;
mod plan;
mod report;
mod split;

pub use args::{IntegrityArgs, Settings};
pub use doc::{IntegrityDoc, RunRecord};

use crate::commands::{command_line, pool, progress};
use crate::output::{Staging, say};
use anyhow::{Context as _, Result};
use doc::assemble;
use inscoast::ModelConfig;
use inscoast::integrity::run_set;
use plan::prepare;
use report::{markdown_table, report};
use std::time::Instant;

/// z of the two-sided 95 % intervals (estimates, coast times).
pub const Z95: f64 = 1.959_963_984_540_054;

/// Writes integrity.json, integrity_run.json and (unless `no_figures`) the figures, and
/// prints the report (or the README table).
pub fn write_outputs(
    doc: &IntegrityDoc,
    record: &RunRecord,
    cfg: &ModelConfig,
    staging: Option<Staging>,
    figures: bool,
    readme_table: bool,
) -> Result<()> {
    if readme_table {
        say(&markdown_table(doc));
    } else {
        say(&report(doc, cfg, record));
    }
    if let Some(st) = staging {
        let bytes = serde_json::to_vec_pretty(doc).context("integrity.json")?;
        st.write("integrity.json", &bytes)?;
        let bytes = serde_json::to_vec_pretty(record).context("integrity_run.json")?;
        st.write("integrity_run.json", &bytes)?;
        let mut n = 2;
        if figures {
            n += figures::draw(&st.path(""), doc)?.len();
        }
        let dir = st.commit()?;
        say(&format!("\nwrote {n} files to {}\n", dir.display()));
    }
    Ok(())
}

pub fn run(a: IntegrityArgs) -> Result<()> {
    if !a.merge.is_empty() {
        let out = a.out.as_deref().context("--merge: needs --out DIR")?;
        return split::merge(&a.merge, out, a.no_figures, &a.common);
    }
    let settings = Settings::of(&a);
    if let (Some(range), Some(path)) = (a.run_range.as_deref(), a.partial.as_deref()) {
        return split::partial(&settings, range, path, &a.common);
    }
    let figures = a.out.is_some() && !a.no_figures && !a.readme_table;
    if figures {
        crate::figures::init_font()?;
    }
    let staging = a.out.as_deref().map(Staging::new).transpose()?;
    let pool = pool(&a.common)?;
    let t0 = Instant::now();
    let prep = prepare(&settings)?;
    let pb = progress(prep.jobs.iter().map(|j| j.spec.runs).sum());
    let mut sets = Vec::with_capacity(prep.jobs.len());
    for job in &prep.jobs {
        pb.set_message(job.label.clone());
        sets.push(
            pool.install(|| run_set(&prep.cfg, &job.spec, job.proposal.as_ref(), &|k| pb.inc(k)))
                .with_context(|| job.label.clone())?,
        );
    }
    pb.finish_and_clear();
    let record = RunRecord {
        tool: crate::commands::tool_name(),
        command: command_line(),
        threads: pool.current_num_threads(),
        compute_time_s: t0.elapsed().as_secs_f64(),
        partials: Vec::new(),
    };
    let doc = assemble(&prep, &sets)?;
    write_outputs(&doc, &record, &prep.cfg, staging, figures, a.readme_table)
}
