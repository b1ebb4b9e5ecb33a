//! The test step of `cargo xtask test`: one cargo build of every target, then every test
//! binary that build made, run by this process two at a time instead of one after another by
//! `cargo test` (the doc tests follow in `check`).
//!
//! Many binaries hold one long test (a property test, a single campaign) that keeps one core
//! busy; two of them side by side keep both cores of the CI machine busy. Each binary still
//! runs its own tests on as many threads as it likes, in its package folder, with the
//! environment `cargo test` would give it; its output is printed whole when it ends, under a
//! line that names it, and every binary runs even when one fails.

use anyhow::{Context as _, Result, anyhow};
use std::fs::{self, File};
use std::io::{BufRead as _, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use crate::check::banner;
use crate::{cargo, root, target_dir};

/// Binaries that took longest on the 2-core CI machine, started first so that the short ones
/// fill in around them (longest-first keeps the last binary from running alone).
const LONGEST_FIRST: &[&str] = &[
    "inscoast-verification/integrity",
    "inscoast-cli/integrity",
    "inscoast-fmu/fmi2",
    "inscoast-verification/normality",
    "inscoast-verification/growth_laws",
    "inscoast-verification/noise_model",
    "inscoast-verification/power",
    "inscoast-verification/mc_vs_covariance",
    "inscoast-verification/mutations",
];

/// One test executable of the build and where `cargo test` would run it.
pub(crate) struct TestBinary {
    /// `package/target`, as the log names it.
    label: String,
    executable: PathBuf,
    package_dir: PathBuf,
}

/// Builds every target of the workspace (`cargo test --no-run --all-targets`) with `env`, and
/// returns the test executables it made, in the order they are to run.
pub(crate) fn build(env: &[(String, String)]) -> Result<Vec<TestBinary>> {
    let title = "cargo test --workspace --release --all-targets --no-run";
    banner(title);
    let mut child = cargo()
        .args([
            "test",
            "--workspace",
            "--release",
            "--all-targets",
            "--no-run",
            "--message-format=json-render-diagnostics",
        ])
        .envs(env.iter().map(|(k, v)| (k, v)))
        .current_dir(root())
        .stdout(Stdio::piped())
        .spawn()
        .with_context(|| format!("{title}: cannot start"))?;
    let stdout = child.stdout.take().context("cargo's stdout")?;
    let mut bins = Vec::new();
    for line in BufReader::new(stdout).lines() {
        let line = line.context("reading cargo's messages")?;
        let Ok(msg) = serde_json::from_str::<serde_json::Value>(&line) else {
            println!("{line}");
            continue;
        };
        // The binaries `cargo test` runs: libraries', binaries' and integration tests (the
        // benches and examples of `--all-targets` are built for their lints, not run).
        let kind = msg["target"]["kind"][0].as_str().unwrap_or("");
        if msg["reason"] != "compiler-artifact"
            || msg["profile"]["test"] != true
            || !matches!(kind, "lib" | "bin" | "test")
        {
            continue;
        }
        let (Some(exe), Some(manifest)) =
            (msg["executable"].as_str(), msg["manifest_path"].as_str())
        else {
            continue;
        };
        let package_dir = Path::new(manifest)
            .parent()
            .context("a manifest path has a folder")?
            .to_path_buf();
        let package = package_name(&msg);
        let target = msg["target"]["name"].as_str().unwrap_or("?");
        let label = match kind {
            "lib" => format!("{package}/{target} (unit tests)"),
            "bin" => format!("{package}/{target} (binary's unit tests)"),
            _ => format!("{package}/{target}"),
        };
        bins.push(TestBinary {
            label,
            executable: PathBuf::from(exe),
            package_dir,
        });
    }
    let status = child.wait().context("waiting for cargo")?;
    if !status.success() {
        return Err(anyhow!("{title} FAILED ({status})"));
    }
    bins.sort_by_key(|b| {
        LONGEST_FIRST
            .iter()
            .position(|l| *l == b.label)
            .unwrap_or(LONGEST_FIRST.len())
    });
    println!("{} test binaries built", bins.len());
    Ok(bins)
}

/// The package's name from an artifact message (`package_id` is `path+file:///…/dir#name@v`
/// or `…/name#v`; the manifest's folder name is the fallback).
fn package_name(msg: &serde_json::Value) -> String {
    let id = msg["package_id"].as_str().unwrap_or("");
    let after_hash = id.rsplit_once('#').map_or("", |(_, t)| t);
    match after_hash.split_once('@') {
        Some((name, _)) => name.to_string(),
        None => {
            let path = id.split_once('#').map_or(id, |(p, _)| p);
            path.rsplit('/').next().unwrap_or("?").to_string()
        }
    }
}

/// Runs `bins` on `jobs` threads, each in its package folder with `env`; prints each log when
/// it ends. `Err` names every binary that failed.
pub(crate) fn run_all(bins: &[TestBinary], env: &[(String, String)], jobs: usize) -> Result<()> {
    banner(&format!(
        "{} test binaries, {jobs} at a time (output of each when it ends)",
        bins.len()
    ));
    let logs = target_dir().join("xtask-test-logs");
    fs::create_dir_all(&logs).with_context(|| format!("cannot create {}", logs.display()))?;
    let deps = target_dir().join("release").join("deps");
    let library_path = match std::env::var_os("LD_LIBRARY_PATH") {
        Some(p) => format!("{}:{}", deps.display(), p.to_string_lossy()),
        None => deps.display().to_string(),
    };
    let next = AtomicUsize::new(0);
    let failed = Mutex::new(Vec::new());
    let print = Mutex::new(());
    std::thread::scope(|scope| {
        for _ in 0..jobs.max(1) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(bin) = bins.get(i) else { break };
                    let log = logs.join(format!("{i:02}.log"));
                    let start = Instant::now();
                    let outcome = run_one(bin, env, &library_path, &log);
                    let s = start.elapsed().as_secs_f64();
                    let text = fs::read_to_string(&log).unwrap_or_default();
                    let _guard = print.lock().unwrap_or_else(|e| e.into_inner());
                    let verdict = match &outcome {
                        Ok(()) => "ok".to_string(),
                        Err(e) => format!("FAILED: {e}"),
                    };
                    println!("\n---- {} ({s:.1} s): {verdict}", bin.label);
                    print!("{text}");
                    if outcome.is_err() {
                        failed
                            .lock()
                            .unwrap_or_else(|e| e.into_inner())
                            .push(bin.label.clone());
                    }
                }
            });
        }
    });
    let failed = failed.into_inner().unwrap_or_else(|e| e.into_inner());
    if failed.is_empty() {
        println!("\nall {} test binaries passed", bins.len());
        Ok(())
    } else {
        Err(anyhow!(
            "{} of {} test binaries FAILED: {}",
            failed.len(),
            bins.len(),
            failed.join(", ")
        ))
    }
}

/// One binary, its stdout and stderr both into `log`.
fn run_one(
    bin: &TestBinary,
    env: &[(String, String)],
    library_path: &str,
    log: &Path,
) -> Result<()> {
    let out = File::create(log).with_context(|| format!("cannot create {}", log.display()))?;
    let err = out.try_clone().context("log file handle")?;
    let status = Command::new(&bin.executable)
        .current_dir(&bin.package_dir)
        .envs(env.iter().map(|(k, v)| (k, v)))
        .env("CARGO_MANIFEST_DIR", &bin.package_dir)
        .env("LD_LIBRARY_PATH", library_path)
        .stdin(Stdio::null())
        .stdout(out)
        .stderr(err)
        .status()
        .with_context(|| format!("cannot start {}", bin.executable.display()))?;
    if status.success() {
        Ok(())
    } else {
        Err(anyhow!("{status}"))
    }
}
