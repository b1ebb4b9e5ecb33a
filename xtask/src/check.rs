//! `cargo xtask test`: fmt check, clippy `-D warnings`, packaging, every workspace test, then
//! the external FMI masters on the packaged FMU from a venv made here (`target/venv`):
//! `fmpy validate`, `fmutool -check`, an `fmpy simulate` co-simulation, a hand-stepped fmpy
//! run with an odd step size, a libcosim run, the fmpy example and, when present, the Dask
//! campaign (the FMU on 2 workers against the native CLI, run by run). Master results are compared with the Rust import's run of the same
//! experiment, value by value; the last line says `N passed, N failed`.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use crate::import_run::{self, Record};
use crate::{cargo, package, root, target_dir};

/// The packages of the venv, pinned to the versions this was checked with.
const REQUIREMENTS: &[&str] = &[
    "fmpy==0.3.32",
    "fmu-manipulation-toolbox==2.0",
    "libcosimpy==0.0.6",
    "dask==2026.11.0",
    "distributed==2026.11.0",
];

/// Seed of the master comparisons: not the default, so start values are exercised too.
const SEED: i32 = 7;

/// Largest difference accepted between a master's value and the Rust import's, relative to
/// max(1, |value|). The same binary on the same grid should agree bit for bit; the margin
/// only admits a master that rounds on output.
const TOLERANCE: f64 = 1e-12;

pub fn test() -> Result<(), String> {
    run(
        "cargo fmt --all --check",
        cargo().args(["fmt", "--all", "--check"]),
    )?;
    run(
        "cargo clippy --workspace --all-targets -- -D warnings",
        cargo().args([
            "clippy",
            "--workspace",
            "--all-targets",
            "--",
            "-D",
            "warnings",
        ]),
    )?;
    let fmu = package::fmu()?;
    // Release profile: the FMU package was just built with it, so the tests reuse every
    // compiled dependency instead of building the tree a second time.
    run(
        "cargo test --workspace --release",
        cargo()
            .args(["test", "--workspace", "--release"])
            .env("INSCOAST_FMU", &fmu),
    )?;
    external(&fmu)
}

/// `cargo xtask masters`: the external checks on the FMU `cargo xtask fmu` made.
pub fn masters() -> Result<(), String> {
    let fmu = crate::fmu_path();
    if !fmu.exists() {
        return Err(format!(
            "{} is missing: run `cargo xtask fmu` first",
            fmu.display()
        ));
    }
    external(&fmu)
}

fn banner(title: &str) {
    println!("\n==== xtask test: {title}");
}

/// Runs a command with inherited output; an error names it.
fn run(title: &str, cmd: &mut Command) -> Result<(), String> {
    banner(title);
    let status = cmd
        .current_dir(root())
        .status()
        .map_err(|e| format!("{title}: cannot start: {e}"))?;
    if status.success() {
        Ok(())
    } else {
        Err(format!("{title} FAILED ({status})"))
    }
}

/// Runs a command capturing its output; `Err` with both streams if it fails to start.
fn capture(cmd: &mut Command) -> Result<Output, String> {
    cmd.current_dir(root())
        .output()
        .map_err(|e| format!("cannot start {:?}: {e}", cmd.get_program()))
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// `target/venv`, created and filled on first use; reused while the requirements match.
fn venv() -> Result<PathBuf, String> {
    let dir = target_dir().join("venv");
    let bin = dir.join("bin");
    let marker = dir.join("inscoast-requirements.txt");
    let wanted = REQUIREMENTS.join("\n");
    if fs::read_to_string(&marker).ok().as_deref() == Some(wanted.as_str()) {
        return Ok(bin);
    }
    if !bin.join("python").exists() {
        println!("creating {}", dir.display());
        let o = capture(Command::new("python3").args(["-m", "venv"]).arg(&dir))?;
        if !o.status.success() {
            return Err(format!(
                "python3 -m venv {} failed (is python3-venv installed?):\n{}",
                dir.display(),
                text(&o)
            ));
        }
    }
    println!(
        "installing {} into {}",
        REQUIREMENTS.join(" "),
        dir.display()
    );
    let status = Command::new(bin.join("python"))
        .args(["-m", "pip", "install", "--disable-pip-version-check", "-q"])
        .args(REQUIREMENTS)
        .env("PIP_NO_INPUT", "1")
        .status()
        .map_err(|e| format!("cannot run pip: {e}"))?;
    if !status.success() {
        return Err(format!(
            "pip install into {} failed ({status})",
            dir.display()
        ));
    }
    fs::write(&marker, wanted).map_err(|e| format!("cannot write {}: {e}", marker.display()))?;
    Ok(bin)
}

/// Pass/fail bookkeeping of the external checks.
#[derive(Default)]
struct Tally {
    passed: usize,
    failed: Vec<String>,
}

impl Tally {
    fn check(&mut self, name: &str, f: impl FnOnce() -> Result<String, String>) {
        banner(name);
        match f() {
            Ok(detail) => {
                self.passed += 1;
                println!("PASS {name}: {detail}");
            }
            Err(why) => {
                println!("FAIL {name}: {why}");
                self.failed.push(name.to_string());
            }
        }
    }
}

fn external(fmu: &Path) -> Result<(), String> {
    let mut tally = Tally::default();
    let out_dir = target_dir().join("masters");
    fs::create_dir_all(&out_dir)
        .map_err(|e| format!("cannot create {}: {e}", out_dir.display()))?;
    let bin = match venv() {
        Ok(b) => b,
        Err(e) => {
            println!("FAIL venv: {e}");
            println!(
                "\nexternal FMI checks (fmpy, fmutool, libcosimpy, Dask):\nmasters: 0 passed, 1 failed"
            );
            return Err("the Python venv for the external masters could not be made".into());
        }
    };
    let py = bin.join("python");

    tally.check("fmpy validate", || {
        let o = capture(Command::new(bin.join("fmpy")).arg("validate").arg(fmu))?;
        let t = text(&o);
        if o.status.success() {
            Ok(format!("no problems ({})", t.trim()))
        } else {
            Err(format!(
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

    // The reference: the Rust import, 0.01 s steps, outputs every 0.1 s.
    let reference = import_run::run(fmu, Some(SEED), 0.01, 2000, 10);

    tally.check("fmpy simulate vs Rust import", || {
        let reference = reference
            .as_ref()
            .map_err(|e| format!("Rust import run: {e}"))?;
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
            return Err(format!("fmpy simulate failed:\n{}", text(&o)));
        }
        compare(&csv, reference, 0.1)
    });

    tally.check("fmpy FMU2Slave, 0.037 s steps vs Rust import", || {
        // 0.037 s steps meet the 0.1 s grid every 3.7 s: 3.7, 7.4, 11.1, 14.8, 18.5.
        let reference = reference
            .as_ref()
            .map_err(|e| format!("Rust import run: {e}"))?;
        let csv = out_dir.join("fmpy_0037.csv");
        masters_py(&py, "fmpy", fmu, &csv, "0.037", "18.5", "100")?;
        compare(&csv, reference, 0.1)
    });

    tally.check("libcosimpy vs Rust import", || {
        let reference = reference
            .as_ref()
            .map_err(|e| format!("Rust import run: {e}"))?;
        let csv = out_dir.join("libcosim.csv");
        masters_py(&py, "libcosim", fmu, &csv, "0.01", "20", "10")?;
        compare(&csv, reference, 0.1)
    });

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
            Err(format!("failed ({}):\n{t}", o.status))
        }
    });

    let dask = root().join("examples").join("dask_campaign.py");
    if dask.exists() {
        tally.check("Dask campaign (2 workers, 50 runs) vs native CLI", || {
            dask_check(&py, fmu, &out_dir)
        });
    } else {
        println!("\n(examples/dask_campaign.py not present: its check is skipped)");
    }

    println!(
        "\nexternal FMI checks (fmpy, fmutool, libcosimpy, Dask):\nmasters: {} passed, {} failed",
        tally.passed,
        tally.failed.len()
    );
    if tally.failed.is_empty() {
        Ok(())
    } else {
        Err(format!(
            "external checks failed: {}",
            tally.failed.join(", ")
        ))
    }
}

/// Runs of the Dask check: 50 runs over 2 workers (the campaign issue's figure).
const DASK_RUNS: &str = "50";

/// The distributed path, proven: the same 50 runs by the native CLI (`inscoast campaign
/// --dump-final`) and by `examples/dask_campaign.py` (fmpy on 2 Dask workers), compared run
/// by run by `examples/check_final_errors.py` to 1e-12 m.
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
) -> Result<(), String> {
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
        Err(format!("masters.py {master} failed:\n{}", text(&o)))
    }
}

fn dask_check(py: &Path, fmu: &Path, out_dir: &Path) -> Result<String, String> {
    let examples = root().join("examples");
    let checker = examples.join("check_final_errors.py");
    if !checker.exists() {
        return Err(format!("{} is missing", checker.display()));
    }
    let native = out_dir.join("native_final.json");
    let dask = out_dir.join("dask_final.json");
    let _ = fs::remove_file(&native);
    let _ = fs::remove_file(&dask);
    let common = ["--seed", "1", "--runs", DASK_RUNS, "--duration-s", "20"];
    let o = capture(
        cargo()
            .args([
                "run",
                "--release",
                "--quiet",
                "-p",
                "inscoast-cli",
                "--",
                "campaign",
            ])
            .args(common)
            .arg("--dump-final")
            .arg(&native),
    )?;
    if !o.status.success() {
        return Err(format!("inscoast campaign failed:\n{}", text(&o)));
    }
    let o = capture(
        Command::new(py)
            .arg(examples.join("dask_campaign.py"))
            .arg("--fmu")
            .arg(fmu)
            .args(common)
            .args(["--workers", "2", "--out"])
            .arg(&dask),
    )?;
    if !o.status.success() {
        return Err(format!("dask_campaign.py failed:\n{}", text(&o)));
    }
    let o = capture(
        Command::new(py)
            .arg(&checker)
            .arg(&native)
            .arg(&dask)
            .args(["--tol", "1e-12"]),
    )?;
    let t = text(&o);
    if o.status.success() {
        let lines: Vec<&str> = t.lines().map(str::trim).filter(|l| !l.is_empty()).collect();
        Ok(lines.join("; "))
    } else {
        Err(format!("native and Dask runs differ:\n{t}"))
    }
}

/// fmutool prefixes each line with its level (`INFO     | …`, `ERROR    | …`): pass only on
/// a zero exit, no ERROR or WARNING line, and its own "No semantic error" verdict.
fn fmutool_verdict(exit_ok: bool, out: &str) -> Result<String, String> {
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
        _ => Err(format!(
            "exit ok = {exit_ok}, {} error/warning line(s):\n{out}",
            bad.len()
        )),
    }
}

/// Compares a master's CSV with the Rust import at every CSV row that falls on the
/// reference's grid (`grid_s`); every output column of the table must be there.
fn compare(csv: &Path, reference: &Record, grid_s: f64) -> Result<String, String> {
    let content =
        fs::read_to_string(csv).map_err(|e| format!("cannot read {}: {e}", csv.display()))?;
    let mut lines = content.lines();
    let header: Vec<String> = lines
        .next()
        .ok_or("empty CSV")?
        .split(',')
        .map(|h| h.trim().trim_matches('"').to_string())
        .collect();
    let col_of = |name: &str| header.iter().position(|h| h == name);
    let time_col = col_of("time").ok_or("no time column")?;
    let cols: Vec<(usize, usize)> = reference
        .columns
        .iter()
        .enumerate()
        .map(|(ri, v)| {
            col_of(v.name)
                .map(|ci| (ri, ci))
                .ok_or_else(|| format!("column {} missing in {}", v.name, csv.display()))
        })
        .collect::<Result<_, _>>()?;
    let (mut rows, mut values, mut exact, mut worst) = (0usize, 0usize, true, 0.0f64);
    for (n, line) in lines.enumerate() {
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let num = |i: usize| -> Result<f64, String> {
            let f = fields.get(i).ok_or(format!("row {n}: too few fields"))?;
            match *f {
                "True" | "true" => Ok(1.0),
                "False" | "false" => Ok(0.0),
                s => s
                    .parse()
                    .map_err(|_| format!("row {n}: {s:?} is not a number")),
            }
        };
        let t = num(time_col)?;
        let k = (t / grid_s).round();
        if (t - k * grid_s).abs() > 1e-9 * t.abs().max(1.0) {
            continue;
        }
        let Some((rt, rv)) = reference
            .rows
            .iter()
            .find(|(rt, _)| (rt - t).abs() < 1e-9 * t.abs().max(1.0))
        else {
            continue;
        };
        for &(ri, ci) in &cols {
            let (want, got) = (rv[ri], num(ci)?);
            if want.to_bits() != got.to_bits() {
                exact = false;
                let d = (want - got).abs() / want.abs().max(1.0);
                worst = worst.max(d);
                if d > TOLERANCE || d.is_nan() {
                    return Err(format!(
                        "{} at t = {rt} s: master {got:e}, Rust import {want:e} (relative difference {d:e} > {TOLERANCE:e})",
                        reference.columns[ri].name
                    ));
                }
            }
            values += 1;
        }
        rows += 1;
    }
    if rows < 5 {
        return Err(format!("only {rows} comparable rows in {}", csv.display()));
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
        let ok = compare(&csv(0.0), &reference, 0.1).unwrap();
        assert!(ok.contains("bit-identical"), "{ok}");
        let err = compare(&csv(1e-6), &reference, 0.1).unwrap_err();
        assert!(err.contains("t = 0.7"), "{err}");
        // Below the tolerance: passes, but not as bit-identical.
        let near = compare(&csv(1e-14), &reference, 0.1).unwrap();
        assert!(near.contains("largest relative difference"), "{near}");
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
