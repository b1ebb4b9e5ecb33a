//! One integrity command spread over machines: `--run-range A..B --partial FILE` computes
//! the chunk sums of runs A..B of every run set (each run's likelihood ratio summed with its
//! events, chunk by chunk); `--merge FILE... --out DIR` checks that the partials are of one
//! configuration, seed and proposal and cover every run exactly once, then reduces the
//! chunks in index order, which gives the bits of one run: the same integrity.json.
//!
//! Ranges are aligned to the estimator's chunks of [`CHUNK_RUNS`] runs (the unit its sums
//! are reduced over), so that no chunk is split between machines. A partial holds one
//! record per chunk: its size grows with B − A / 16, the merge reads them all.

use super::doc::assemble;
use super::plan::prepare;
use super::{RunRecord, Settings, write_outputs};
use crate::commands::partial_file::PartialKind;
use crate::commands::{CommonArgs, command_line, pool, progress};
use crate::output::{StagedFile, Staging, say};
use crate::params;
use anyhow::{Context as _, Result, anyhow, bail};
use inscoast::campaign::{CHUNK_RUNS, MAX_MEMORY_BYTES};
use inscoast::integrity::{ChunkSums, chunk_range, reduce, run_chunks};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The integrity command's partial files.
const INTEGRITY_PARTIAL: PartialKind = PartialKind {
    format: "inscoast integrity partial 2",
    writer: "inscoast integrity --run-range",
};

/// What an integrity partial file holds.
#[derive(Serialize, Deserialize)]
struct PartialContents {
    settings: Settings,
    /// The parameters the settings gave on the machine that ran the range, as JSON text.
    parameters: String,
    /// Run indices of the whole command: `0..total_runs`.
    total_runs: u64,
    run_range: [u64; 2],
    jobs: Vec<PartialJob>,
    command: String,
    compute_time_s: f64,
}

/// One run set's chunks of the range.
#[derive(Serialize, Deserialize)]
struct PartialJob {
    label: String,
    runs: u64,
    proposal_sha256: Option<String>,
    chunks: Vec<ChunkSums>,
}

/// `A..B` with A < B.
fn parse_range(s: &str) -> Result<(u64, u64)> {
    let bad = || anyhow!("--run-range {s}: expected A..B, whole numbers with A < B");
    let (a, b) = s.split_once("..").ok_or_else(bad)?;
    let a: u64 = a.trim().parse().map_err(|_| bad())?;
    let b: u64 = b.trim().parse().map_err(|_| bad())?;
    if a >= b {
        return Err(bad());
    }
    Ok((a, b))
}

fn check_range(s: &str, a: u64, b: u64, total: u64) -> Result<()> {
    if b > total {
        bail!(
            "--run-range {s}: B = {b} is beyond the last run ({total}, the larger of --runs and --plain-runs)"
        );
    }
    if !a.is_multiple_of(CHUNK_RUNS) {
        bail!(
            "--run-range {s}: A = {a} must be a multiple of {CHUNK_RUNS} (runs are summed in chunks of {CHUNK_RUNS}; a range must not split one)"
        );
    }
    if !b.is_multiple_of(CHUNK_RUNS) && b != total {
        bail!(
            "--run-range {s}: B = {b} must be a multiple of {CHUNK_RUNS} or the last run ({total})"
        );
    }
    Ok(())
}

/// `--run-range A..B --partial FILE`.
pub fn partial(settings: &Settings, range: &str, path: &Path, common: &CommonArgs) -> Result<()> {
    let (a, b) = parse_range(range)?;
    let file = StagedFile::new(path, "--partial")?;
    let pool = pool(common)?;
    let t0 = Instant::now();
    let prep = pool.install(|| prepare(settings))?;
    let total = prep.total_runs();
    check_range(range, a, b, total)?;
    // Every run set's chunk sums are held until the file is written: bounded before any run.
    let per_chunk: u64 = prep.jobs.iter().map(|j| j.spec.chunk_sums_bytes()).sum();
    let bytes: u64 = prep
        .jobs
        .iter()
        .map(|j| {
            let chunks = chunk_range(&(a..b.min(j.spec.runs)));
            chunks
                .end
                .saturating_sub(chunks.start)
                .saturating_mul(j.spec.chunk_sums_bytes())
        })
        .fold(0, u64::saturating_add);
    if bytes > MAX_MEMORY_BYTES {
        bail!(
            "--run-range {range}: its partial would hold about {:.1} GB of chunk sums ({} run sets), more than {:.1} GB; use ranges of at most {} runs",
            bytes as f64 / 1e9,
            prep.jobs.len(),
            MAX_MEMORY_BYTES as f64 / 1e9,
            MAX_MEMORY_BYTES / per_chunk.max(1) * CHUNK_RUNS
        );
    }
    // The seed as it takes effect, so that a default and an explicit equal seed merge.
    let mut settings = settings.clone();
    settings.model.seed = u32::try_from(prep.cfg.seed).ok();
    let pb = progress(
        prep.jobs
            .iter()
            .map(|j| b.min(j.spec.runs).saturating_sub(a))
            .sum(),
    );
    let mut jobs = Vec::with_capacity(prep.jobs.len());
    for job in &prep.jobs {
        pb.set_message(job.label.clone());
        let chunks = if a >= job.spec.runs {
            Vec::new()
        } else {
            let r = a..b.min(job.spec.runs);
            pool.install(|| {
                run_chunks(&prep.cfg, &job.spec, job.proposal.as_ref(), r, &|k| {
                    pb.inc(k)
                })
            })
            .with_context(|| job.label.clone())?
        };
        jobs.push(PartialJob {
            label: job.label.clone(),
            runs: job.spec.runs,
            proposal_sha256: job.proposal.as_ref().map(|p| p.fingerprint()),
            chunks,
        });
    }
    pb.finish_and_clear();
    let doc = PartialContents {
        settings,
        parameters: params::as_json(&prep.params).to_string(),
        total_runs: total,
        run_range: [a, b],
        jobs,
        command: command_line(),
        compute_time_s: t0.elapsed().as_secs_f64(),
    };
    file.commit(&INTEGRITY_PARTIAL.encode(&doc)?)?;
    say(&format!(
        "runs {a}..{b} of {total} ({} run sets) in {:.2} s: wrote {}\n",
        doc.jobs.len(),
        doc.compute_time_s,
        path.display()
    ));
    Ok(())
}

/// The first field in which two settings differ, with both values (a field of a nested
/// group, such as the model inputs, by its own name).
fn first_difference(a: &Settings, b: &Settings) -> Option<(String, String, String)> {
    fn first(a: &serde_json::Value, b: &serde_json::Value) -> Option<(String, String, String)> {
        let (ma, mb) = (a.as_object()?, b.as_object()?);
        let (k, v) = ma.iter().find(|(k, v)| mb.get(*k) != Some(*v))?;
        let other = &mb[k];
        first(v, other).or_else(|| Some((k.clone(), v.to_string(), other.to_string())))
    }
    first(
        &serde_json::to_value(a).ok()?,
        &serde_json::to_value(b).ok()?,
    )
}

/// `--merge FILE... --out DIR`.
pub fn merge(files: &[PathBuf], out: &Path, no_figures: bool, common: &CommonArgs) -> Result<()> {
    if !no_figures {
        crate::figures::init_font()?;
    }
    let staging = Staging::new(out)?;
    let mut parts = Vec::with_capacity(files.len());
    for f in files {
        parts.push((
            f.display().to_string(),
            INTEGRITY_PARTIAL.read::<PartialContents>(f)?,
        ));
    }
    parts.sort_by_key(|(_, p)| p.body.run_range[0]);
    let (f0, p0) = &parts[0];
    for (f, p) in &parts[1..] {
        if p.tool != p0.tool {
            bail!("--merge {f}: made by {}, {f0} by {}", p.tool, p0.tool);
        }
        if p.body.settings.model.seed != p0.body.settings.model.seed {
            let s = |x: Option<u32>| x.map_or("(default)".into(), |s| s.to_string());
            bail!(
                "--merge {f}: seed {} differs from {f0}'s seed {}",
                s(p.body.settings.model.seed),
                s(p0.body.settings.model.seed)
            );
        }
        if let Some((k, v0, v)) = first_difference(&p0.body.settings, &p.body.settings) {
            bail!("--merge {f}: configuration differs from {f0}'s: {k} = {v} against {v0}");
        }
        if p.body.parameters != p0.body.parameters {
            bail!("--merge {f}: its parameters differ from {f0}'s for the same settings");
        }
    }
    let pool = pool(common)?;
    let prep = pool.install(|| prepare(&p0.body.settings))?;
    let derived = params::as_json(&prep.params).to_string();
    if derived != p0.body.parameters {
        bail!(
            "--merge {f0}: its parameters differ from those this binary derives from its settings"
        );
    }
    let total = prep.total_runs();
    for (f, p) in &parts {
        if p.body.total_runs != total || p.body.jobs.len() != prep.jobs.len() {
            bail!(
                "--merge {f}: {} run sets of {} runs, this configuration has {} of {total}",
                p.body.jobs.len(),
                p.body.total_runs,
                prep.jobs.len()
            );
        }
        for (pj, job) in p.body.jobs.iter().zip(&prep.jobs) {
            let digest = job.proposal.as_ref().map(|x| x.fingerprint());
            if pj.label != job.label || pj.runs != job.spec.runs {
                bail!(
                    "--merge {f}: run set {:?} of {} runs where this configuration has {:?} of {}",
                    pj.label,
                    pj.runs,
                    job.label,
                    job.spec.runs
                );
            }
            if pj.proposal_sha256 != digest {
                let short = |d: &Option<String>| {
                    d.as_deref()
                        .map_or("none".to_string(), |s| s[..s.len().min(12)].to_string())
                };
                bail!(
                    "--merge {f}: the proposal of {:?} (sha256 {}…) differs from the one this configuration gives here ({}…): another build or CPU",
                    pj.label,
                    short(&pj.proposal_sha256),
                    short(&digest)
                );
            }
        }
    }
    let mut next = 0u64;
    let mut prev = "";
    for (f, p) in &parts {
        let [a, b] = p.body.run_range;
        if a > next {
            bail!("--merge: runs {next}..{a} are in no partial (a gap before {f})");
        }
        if a < next {
            bail!(
                "--merge {f}: runs {a}..{} are also in {prev} (ranges overlap)",
                next.min(b)
            );
        }
        next = b;
        prev = f;
    }
    if next != total {
        bail!("--merge: runs {next}..{total} are in no partial (a gap at the end)");
    }
    let mut sets = Vec::with_capacity(prep.jobs.len());
    for (j, job) in prep.jobs.iter().enumerate() {
        let chunks: Vec<ChunkSums> = parts
            .iter()
            .flat_map(|(_, p)| p.body.jobs[j].chunks.iter().cloned())
            .collect();
        sets.push(
            reduce(&prep.cfg, &job.spec, &chunks)
                .with_context(|| format!("--merge: {}", job.label))?,
        );
    }
    let record = RunRecord {
        tool: p0.tool.clone(),
        command: command_line(),
        threads: pool.current_num_threads(),
        compute_time_s: parts.iter().map(|(_, p)| p.body.compute_time_s).sum(),
        partials: parts
            .iter()
            .map(|(f, p)| {
                serde_json::json!({
                    "file": f,
                    "run_range": p.body.run_range,
                    "command": p.body.command,
                    "compute_time_s": p.body.compute_time_s,
                })
            })
            .collect(),
    };
    let doc = assemble(&prep, &sets)?;
    write_outputs(&doc, &record, &prep.cfg, Some(staging), !no_figures, false)
}
