//! `cargo xtask scaling`: the campaign engine's scaling table. Builds the CLI in release,
//! then runs `inscoast campaign` with 10³ to 10⁶ runs on 1 and 2 threads under
//! `/usr/bin/time` and prints a Markdown table of wall time, runs per second and maximum
//! resident memory. The coast is short (1 s at the default 100 Hz, 100 IMU samples a run)
//! so that 10⁶ runs stay affordable; memory should stay flat in the runs, time linear.

use crate::{cargo, target_dir};
use std::process::Command;
use std::time::Instant;

/// Runs per row.
const RUNS: [u64; 4] = [1_000, 10_000, 100_000, 1_000_000];
/// Worker threads per row.
const THREADS: [usize; 2] = [1, 2];
/// Coasting time per run (s).
const DURATION_S: &str = "1";

pub fn scaling() -> anyhow::Result<()> {
    let st = cargo()
        .args(["build", "--release", "--quiet", "-p", "inscoast-cli"])
        .status()
        .map_err(|e| anyhow::anyhow!("cargo build: {e}"))?;
    if !st.success() {
        return Err(anyhow::anyhow!("cargo build -p inscoast-cli failed"));
    }
    let exe = target_dir().join("release").join("inscoast");
    let time = std::path::Path::new("/usr/bin/time");
    if !time.exists() {
        return Err(anyhow::anyhow!(
            "/usr/bin/time is needed for the maximum resident memory (GNU time)"
        ));
    }
    let mut rows = vec![
        format!(
            "`cargo xtask scaling`: `inscoast campaign --runs N --threads T --duration-s {DURATION_S}` (all sources, 100 IMU samples a run), whole process, one run each.\n"
        ),
        "| runs | threads | wall (s) | runs/s | run-samples/s | max RSS (MB) |".into(),
        "|---:|---:|---:|---:|---:|---:|".into(),
    ];
    for runs in RUNS {
        for threads in THREADS {
            let t0 = Instant::now();
            let o = Command::new(time)
                .args(["-f", "maxrss_kb=%M"])
                .arg(&exe)
                .args(["campaign", "--runs", &runs.to_string()])
                .args([
                    "--threads",
                    &threads.to_string(),
                    "--duration-s",
                    DURATION_S,
                ])
                .output()
                .map_err(|e| anyhow::anyhow!("{}: {e}", exe.display()))?;
            let wall = t0.elapsed().as_secs_f64();
            let err = String::from_utf8_lossy(&o.stderr);
            if !o.status.success() {
                return Err(anyhow::anyhow!("{runs} runs on {threads} threads: {err}"));
            }
            let kb: f64 = err
                .lines()
                .find_map(|l| l.strip_prefix("maxrss_kb="))
                .and_then(|v| v.trim().parse().ok())
                .ok_or_else(|| {
                    anyhow::anyhow!("no maximum RSS in /usr/bin/time's output: {err}")
                })?;
            let row = format!(
                "| {runs} | {threads} | {wall:.2} | {:.0} | {:.3e} | {:.1} |",
                runs as f64 / wall,
                runs as f64 * 100.0 / wall,
                kb / 1024.0
            );
            eprintln!("{row}");
            rows.push(row);
        }
    }
    println!("{}", rows.join("\n"));
    Ok(())
}
