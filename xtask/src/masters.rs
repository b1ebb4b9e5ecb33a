//! The external FMI masters of `cargo xtask test` and `cargo xtask masters`, on the packaged
//! FMU: each master's run is compared value by value with the packaged FMU run through the
//! project's own loader (`import_run`), and the Dask campaign run by run with the native CLI.

use anyhow::{Context as _, Result, anyhow};
use std::fs;
use std::path::Path;
use std::process::Command;

use crate::check::{Clock, banner, capture, text};
use crate::import_run::{self, Record};
use crate::{root, target_dir};

/// Seed of the master comparisons: not the default, so start values are exercised too.
const SEED: i32 = 7;

/// Largest difference accepted between a master's value and the Rust import's, relative to
/// max(1, |value|). The same binary on the same grid should agree bit for bit; the margin
/// only admits a master that rounds on output.
const TOLERANCE: f64 = 1e-12;

/// Pass/fail bookkeeping of the external checks, each timed.
struct Tally<'a> {
    passed: usize,
    failed: Vec<String>,
    clock: &'a mut Clock,
}

impl Tally<'_> {
    fn check(&mut self, name: &str, f: impl FnOnce() -> Result<String>) {
        banner(name);
        match self.clock.time(name, f) {
            Ok(detail) => {
                self.passed += 1;
                println!("PASS {name}: {detail}");
            }
            Err(why) => {
                println!("FAIL {name}: {why:#}");
                self.failed.push(name.to_string());
            }
        }
    }
}

pub(crate) fn external(fmu: &Path, bin: &Path, clock: &mut Clock) -> Result<()> {
    let mut tally = Tally {
        passed: 0,
        failed: Vec::new(),
        clock,
    };
    let out_dir = target_dir().join("masters");
    fs::create_dir_all(&out_dir)
        .map_err(|e| anyhow!("cannot create {}: {e}", out_dir.display()))?;
    let py = bin.join("python");

    tally.check("fmpy validate", || {
        let o = capture(Command::new(bin.join("fmpy")).arg("validate").arg(fmu))?;
        let t = text(&o);
        if o.status.success() {
            Ok(format!("no problems ({})", t.trim()))
        } else {
            Err(anyhow!(
                "{} problem(s):\n{t}",
                o.status.code().unwrap_or(-1)
            ))
        }
    });

    tally.check("fmutool -check", || {
        let o = capture(
            Command::new(bin.join("fmutool"))
                .arg("-input")
                .arg(fmu)
                .arg("-check"),
        )?;
        let t = text(&o);
        fmutool_verdict(o.status.success(), &t)
    });

    // The reference: the packaged FMU through the own loader, 0.01 s steps, outputs every 0.1 s.
    let reference = import_run::run(fmu, Some(SEED), 0.01, 2000, 10);

    tally.check("fmpy simulate vs own loader", || {
        let reference = reference
            .as_ref()
            .map_err(|e| anyhow!("reference run: {e:#}"))?;
        let csv = out_dir.join("fmpy_simulate.csv");
        let o = capture(
            Command::new(bin.join("fmpy"))
                .arg("simulate")
                .arg(fmu)
                .args(["--interface-type", "CoSimulation", "--stop-time", "20"])
                .args(["--output-interval", "0.1", "--start-values", "seed"])
                .arg(SEED.to_string())
                .arg("--output-file")
                .arg(&csv),
        )?;
        if !o.status.success() {
            return Err(anyhow!("fmpy simulate failed:\n{}", text(&o)));
        }
        compare(&csv, reference, &grid(0.1, 0, 200))
    });

    // Two masters of `xtask/masters.py`: (check, master, CSV, step, stop time, every n-th grid
    // point, the times compared). 0.037 s steps meet the 0.1 s grid every 3.7 s: 3.7, 7.4,
    // 11.1, 14.8, 18.5.
    for (name, master, csv, step, stop, every, expected) in [
        (
            "fmpy FMU2Slave, 0.037 s steps vs own loader",
            "fmpy",
            "fmpy_0037.csv",
            "0.037",
            "18.5",
            "100",
            grid(3.7, 1, 5),
        ),
        (
            "libcosimpy vs own loader",
            "libcosim",
            "libcosim.csv",
            "0.01",
            "20",
            "10",
            grid(0.1, 1, 200),
        ),
    ] {
        tally.check(name, || {
            let reference = reference
                .as_ref()
                .map_err(|e| anyhow!("reference run: {e:#}"))?;
            let csv = out_dir.join(csv);
            masters_py(&py, master, fmu, &csv, step, stop, every)?;
            compare(&csv, reference, &expected)
        });
    }

    tally.check("examples/fmpy_single_run.py", || {
        let o = capture(
            Command::new(&py)
                .arg(root().join("examples").join("fmpy_single_run.py"))
                .arg(fmu),
        )?;
        let t = text(&o);
        if o.status.success() && t.contains("horizontal") {
            Ok(t.lines().nth(1).unwrap_or("").trim().to_string())
        } else {
            Err(anyhow!("failed ({}):\n{t}", o.status))
        }
    });

    tally.check(
        "Dask campaign (2 workers; FMU 50 runs, native 2100 runs) vs native CLI",
        || dask_check(&py, fmu, &out_dir),
    );

    tally.check(
        "Dask integrity (IS run ranges on 2 workers) vs one machine",
        || {
            let exe = target_dir().join("release").join("inscoast");
            let o = capture(
                Command::new(&py)
                    .arg(root().join("examples").join("dask_campaign.py"))
                    .arg("integrity-check")
                    .arg("--inscoast")
                    .arg(&exe),
            )?;
            let t = text(&o);
            if o.status.success() && t.contains("equals the one-machine run") {
                Ok(t.trim().to_string())
            } else {
                Err(anyhow!("failed ({}):\n{t}", o.status))
            }
        },
    );

    tally.clock.report();
    println!(
        "\nexternal FMI checks (fmpy, fmutool, libcosimpy, Dask):\nmasters: {} passed, {} failed",
        tally.passed,
        tally.failed.len()
    );
    if tally.failed.is_empty() {
        Ok(())
    } else {
        Err(anyhow!(
            "external checks failed: {}",
            tally.failed.join(", ")
        ))
    }
}

/// Runs of the Dask check: 50 runs over 2 workers (the campaign issue's figure).
const DASK_RUNS: &str = "50";
/// Runs of the Dask check's native path: three tasks of whole blocks (1024, 1024, 52), so
/// that the merge folds several partials, one of them ending off a block edge.
const DASK_NATIVE_RUNS: &str = "2100";

/// Runs `xtask/masters.py MASTER` on `fmu` with the test seed, stepping `step` s up to
/// `stop` s and writing every `every`-th IMU-grid point to `csv`.
fn masters_py(
    py: &Path,
    master: &str,
    fmu: &Path,
    csv: &Path,
    step: &str,
    stop: &str,
    every: &str,
) -> Result<()> {
    let o = capture(
        Command::new(py)
            .arg(root().join("xtask").join("masters.py"))
            .arg(master)
            .arg(fmu)
            .arg(csv)
            .args(["--seed", &SEED.to_string(), "--step", step, "--stop", stop])
            .args(["--every", every]),
    )?;
    if o.status.success() {
        Ok(())
    } else {
        Err(anyhow!("masters.py {master} failed:\n{}", text(&o)))
    }
}

/// The distributed path, proven: the same 50 runs by the native CLI (`inscoast campaign
/// --dump-final`) and by `examples/dask_campaign.py` (fmpy on 2 Dask workers), compared run
/// by run by `examples/check_final_errors.py` to 1e-12 m; and 2100 runs of the native path
/// (run ranges on the workers, partials merged) against one machine's files.
fn dask_check(py: &Path, fmu: &Path, out_dir: &Path) -> Result<String> {
    let examples = root().join("examples");
    for script in ["dask_campaign.py", "check_final_errors.py"] {
        let path = examples.join(script);
        if !path.exists() {
            return Err(anyhow!("{} is missing", path.display()));
        }
    }
    let checker = examples.join("check_final_errors.py");
    let native_final = out_dir.join("native_final.json");
    let dask = out_dir.join("dask_final.json");
    let _ = fs::remove_file(&native_final);
    let _ = fs::remove_file(&dask);
    let common = ["--seed", "1", "--runs", DASK_RUNS, "--duration-s", "20"];
    cli_campaign(
        &common,
        &["--dump-final".as_ref(), native_final.as_os_str()],
    )?;
    let one = out_dir.join("native_one_machine");
    let merged = out_dir.join("dask_native");
    let _ = fs::remove_dir_all(&one);
    let _ = fs::remove_dir_all(&merged);
    cli_campaign(
        &[
            "--seed",
            "1",
            "--runs",
            DASK_NATIVE_RUNS,
            "--duration-s",
            "20",
        ],
        &["--out".as_ref(), one.as_os_str()],
    )?;
    let exe = target_dir().join("release").join("inscoast");
    let o = capture(
        Command::new(py)
            .arg(examples.join("dask_campaign.py"))
            .arg("--fmu")
            .arg(fmu)
            .args(common)
            .args(["--workers", "2", "--out"])
            .arg(&dask)
            .arg("--native")
            .arg(&exe)
            .args(["--native-runs", DASK_NATIVE_RUNS, "--native-out"])
            .arg(&merged),
    )?;
    if !o.status.success() {
        return Err(anyhow!("dask_campaign.py failed:\n{}", text(&o)));
    }
    let speeds: Vec<String> = text(&o)
        .lines()
        .filter_map(|l| {
            let path = if l.starts_with("native:") {
                "native path"
            } else if l.starts_with("fmu:") {
                "FMU path"
            } else {
                return None;
            };
            Some(format!(
                "{path} {}",
                l.split(": ").last().unwrap_or(l).trim()
            ))
        })
        .collect();
    let native = native_merge_matches(&one, &merged)?;
    let o = capture(
        Command::new(py)
            .arg(&checker)
            .arg(&native_final)
            .arg(&dask)
            .args(["--tol", "1e-12"]),
    )?;
    let t = text(&o);
    if o.status.success() {
        let lines: Vec<&str> = t.lines().map(str::trim).filter(|l| !l.is_empty()).collect();
        Ok(format!(
            "{}; {native}; {}",
            lines.join("; "),
            speeds.join("; ")
        ))
    } else {
        Err(anyhow!("native and Dask runs differ:\n{t}"))
    }
}

/// Runs `inscoast campaign ARGS EXTRA` with the release binary the test step built (a
/// `cargo run -p inscoast-cli` here would rebuild the library: the workspace test build
/// unifies the verification suite's features into it).
fn cli_campaign(args: &[&str], extra: &[&std::ffi::OsStr]) -> Result<()> {
    let exe = target_dir().join("release").join("inscoast");
    let o = capture(Command::new(&exe).arg("campaign").args(args).args(extra))?;
    if o.status.success() {
        Ok(())
    } else {
        Err(anyhow!("inscoast campaign failed:\n{}", text(&o)))
    }
}

/// The native Dask path's merged files against the one-machine CLI's: `timeseries.csv`
/// byte for byte, `summary.json` equal but for the three fields that describe the
/// invocation (command, threads, compute time).
fn native_merge_matches(one: &Path, merged: &Path) -> Result<String> {
    let read = |d: &Path, f: &str| {
        fs::read(d.join(f)).map_err(|e| anyhow!("{}: {e}", d.join(f).display()))
    };
    let (a, b) = (
        read(one, "timeseries.csv")?,
        read(merged, "timeseries.csv")?,
    );
    if a != b {
        return Err(anyhow!(
            "native Dask merge: timeseries.csv differs from the one-machine run"
        ));
    }
    let summary = |d: &Path| -> Result<serde_json::Value> {
        let mut v: serde_json::Value = serde_json::from_slice(&read(d, "summary.json")?)
            .map_err(|e| anyhow!("summary.json: {e}"))?;
        if let Some(m) = v.as_object_mut() {
            for k in ["command", "threads", "compute_time_s"] {
                m.remove(k);
            }
        }
        Ok(v)
    };
    if summary(one)? != summary(merged)? {
        return Err(anyhow!(
            "native Dask merge: summary.json differs from the one-machine run"
        ));
    }
    Ok(format!(
        "native merge of {DASK_NATIVE_RUNS} runs = one machine (timeseries.csv {} bytes identical, summary.json equal)",
        a.len()
    ))
}

/// fmutool prefixes each line with its level (`INFO     | …`, `ERROR    | …`): pass only on
/// a zero exit, no ERROR or WARNING line, and its own "No semantic error" verdict.
fn fmutool_verdict(exit_ok: bool, out: &str) -> Result<String> {
    let bad: Vec<&str> = out
        .lines()
        .filter(|l| {
            let level = l.split('|').next().unwrap_or("").trim();
            matches!(level, "ERROR" | "WARNING" | "CRITICAL")
        })
        .collect();
    let verdict = out.lines().find(|l| l.contains("No semantic error"));
    match verdict {
        Some(v) if exit_ok && bad.is_empty() => {
            Ok(v.split('|').nth(1).unwrap_or(v).trim().to_string())
        }
        _ => Err(anyhow!(
            "exit ok = {exit_ok}, {} error/warning line(s):\n{out}",
            bad.len()
        )),
    }
}

/// The times `k · step_s` for k in `first..=last`: the rows a master must have written.
fn grid(step_s: f64, first: u32, last: u32) -> Vec<f64> {
    (first..=last).map(|k| f64::from(k) * step_s).collect()
}

/// Compares a master's CSV with the reference run at every CSV row whose time the reference
/// recorded; every output column of the table and every time of `expected` must be there.
fn compare(csv: &Path, reference: &Record, expected: &[f64]) -> Result<String> {
    let content =
        fs::read_to_string(csv).map_err(|e| anyhow!("cannot read {}: {e}", csv.display()))?;
    let mut lines = content.lines();
    let header: Vec<String> = lines
        .next()
        .context("empty CSV")?
        .split(',')
        .map(|h| h.trim().trim_matches('"').to_string())
        .collect();
    let col_of = |name: &str| header.iter().position(|h| h == name);
    let time_col = col_of("time").context("no time column")?;
    let cols: Vec<(usize, usize)> = reference
        .columns
        .iter()
        .enumerate()
        .map(|(ri, v)| {
            col_of(v.name)
                .map(|ci| (ri, ci))
                .with_context(|| format!("column {} missing in {}", v.name, csv.display()))
        })
        .collect::<Result<_, _>>()?;
    let same = |a: f64, b: f64| (a - b).abs() < 1e-9 * a.abs().max(1.0);
    let mut seen = vec![false; expected.len()];
    let (mut rows, mut values, mut exact, mut worst) = (0usize, 0usize, true, 0.0f64);
    for (n, line) in lines.enumerate() {
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let num = |i: usize| -> Result<f64> {
            let f = fields
                .get(i)
                .with_context(|| format!("row {n}: too few fields"))?;
            match *f {
                "True" | "true" => Ok(1.0),
                "False" | "false" => Ok(0.0),
                s => s
                    .parse()
                    .map_err(|_| anyhow!("row {n}: {s:?} is not a number")),
            }
        };
        let t = num(time_col)?;
        let Some((rt, rv)) = reference.rows.iter().find(|(rt, _)| same(*rt, t)) else {
            continue;
        };
        for &(ri, ci) in &cols {
            let (want, got) = (rv[ri], num(ci)?);
            if want.to_bits() != got.to_bits() {
                exact = false;
                let d = (want - got).abs() / want.abs().max(1.0);
                worst = worst.max(d);
                if d > TOLERANCE || d.is_nan() {
                    return Err(anyhow!(
                        "{} at t = {rt} s: master {got:e}, reference {want:e} (relative difference {d:e} > {TOLERANCE:e})",
                        reference.columns[ri].name
                    ));
                }
            }
            values += 1;
        }
        for (i, e) in expected.iter().enumerate() {
            seen[i] |= same(*e, t);
        }
        rows += 1;
    }
    let missing: Vec<String> = expected
        .iter()
        .zip(&seen)
        .filter(|(_, s)| !**s)
        .map(|(t, _)| format!("{t}"))
        .collect();
    if !missing.is_empty() {
        return Err(anyhow!(
            "{}: {} of the {} expected times missing (t = {} s)",
            csv.display(),
            missing.len(),
            expected.len(),
            missing.join(", ")
        ));
    }
    Ok(if exact {
        format!(
            "{rows} times × {} outputs = {values} values, all bit-identical",
            cols.len()
        )
    } else {
        format!("{rows} times, {values} values, largest relative difference {worst:e}")
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compare_passes_identical_values_and_fails_a_differing_one() {
        let columns = crate::import_run::output_columns();
        let row = |t: f64, x: f64| (t, vec![x; columns.len()]);
        let reference = Record {
            columns: columns.clone(),
            rows: (0..=10)
                .map(|k| row(k as f64 * 0.1, 1.5 + k as f64))
                .collect(),
        };
        let csv = |bump: f64| {
            let mut s = std::iter::once("time".to_string())
                .chain(columns.iter().map(|v| format!("\"{}\"", v.name)))
                .collect::<Vec<_>>()
                .join(",");
            for k in 0..=10 {
                let x = 1.5 + k as f64 + if k == 7 { bump } else { 0.0 };
                s.push_str(&format!("\n{}", k as f64 * 0.1));
                for _ in &columns {
                    s.push_str(&format!(",{x:?}"));
                }
            }
            let p = std::env::temp_dir().join(format!("xtask-compare-{bump}.csv"));
            fs::write(&p, s).unwrap();
            p
        };
        let all = grid(0.1, 0, 10);
        let ok = compare(&csv(0.0), &reference, &all).unwrap();
        assert!(ok.contains("bit-identical"), "{ok}");
        let err = compare(&csv(1e-6), &reference, &all)
            .unwrap_err()
            .to_string();
        assert!(err.contains("t = 0.7"), "{err}");
        // Below the tolerance: passes, but not as bit-identical.
        let near = compare(&csv(1e-14), &reference, &all).unwrap();
        assert!(near.contains("largest relative difference"), "{near}");
        // A time the master should have written but did not fails the check.
        let err = compare(&csv(0.0), &reference, &grid(0.1, 0, 11))
            .unwrap_err()
            .to_string();
        assert!(err.contains("1 of the 12 expected times missing"), "{err}");
    }

    #[test]
    fn fmutool_findings_fail_the_check() {
        let good = "INFO     | This FMU seems to be compliant with FMI-2.0.\n\
                    INFO     | No semantic error against the FMI-2 standard.";
        assert!(fmutool_verdict(true, good).is_ok());
        let bad = "ERROR    | Variable 'x': causality='output' and variability='fixed'\n\
                   ERROR    | 1 semantic error(s) against the FMI-2 standard.";
        assert!(fmutool_verdict(true, bad).is_err());
        assert!(fmutool_verdict(false, good).is_err());
        assert!(fmutool_verdict(true, "INFO     | nothing checked").is_err());
    }
}
