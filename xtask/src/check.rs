//! `cargo xtask test`: fmt check, packaging (with the venv `target/venv` made alongside), one
//! build of every target linted by clippy at `-D warnings`, every workspace test (the binaries
//! run by `testrun`, then the doc tests), then the external FMI masters on the packaged FMU:
//! `fmpy validate`, `fmutool -check`, an `fmpy simulate` co-simulation, a hand-stepped fmpy
//! run with an odd step size, a libcosim run, the fmpy example and the Dask campaign (the FMU
//! on 2 workers against the native CLI, run by run). Master results are compared value by
//! value with the packaged FMU run through the project's own loader (`import_run`); then a
//! table of the wall time of every step; the last line says `masters: N passed, N failed`.
//!
//! The venv also carries the PyPI `libclang` wheel: the `fmi` crate the tests import the FMU
//! with runs bindgen at build time, and with the wheel (`LIBCLANG_PATH`) and gcc's builtin
//! headers (`BINDGEN_EXTRA_CLANG_ARGS`) it needs no system libclang, no root and no apt.

use anyhow::{Context as _, Result, anyhow};
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use crate::masters::external;
use crate::{cargo, package, root, target_dir, testrun};

/// The packages of the venv, pinned to the versions this was checked with.
const REQUIREMENTS: &[&str] = &[
    // libclang for the `fmi` crate's bindgen: no system libclang needed.
    "libclang==18.1.1",
    "fmpy==0.3.32",
    "fmu-manipulation-toolbox==2.0",
    "libcosimpy==0.0.6",
    "dask==2026.11.0",
    "distributed==2026.11.0",
];

pub fn test() -> Result<()> {
    let mut clock = Clock::default();
    preflight()?;
    clock.time("cargo fmt --check", || {
        run(
            "cargo fmt --all --check",
            cargo().args(["fmt", "--all", "--check"]),
        )
    })?;
    // pip mostly waits on downloads and disk, the FMU build on the CPU: the venv is made on a
    // thread of its own while the FMU builds, and joined before anything needs libclang.
    let venv_started = std::time::Instant::now();
    let venv_job = std::thread::spawn(move || {
        let r = venv();
        (r, venv_started.elapsed().as_secs_f64())
    });
    let fmu = clock.time(
        "cargo xtask fmu (release build, package, self-check; venv alongside)",
        package::fmu,
    );
    let (venv, venv_s) = venv_job
        .join()
        .map_err(|_| anyhow!("the venv thread panicked"))?;
    clock.overlapped(
        "python venv (masters, libclang wheel), alongside the FMU build",
        venv_s,
    );
    let (fmu, venv) = (fmu?, venv?);
    let mut env = bindgen_env(&venv)?;
    env.extend(clippy_env()?);
    // One build of every target (lib, bins, tests, benches, examples) with clippy as the
    // workspace's compiler driver: the lints of `cargo clippy --all-targets -D warnings`, and
    // the code the tests then run, from one compilation instead of a check and a build.
    // Release profile: the FMU package was just built with it, so the tests reuse every
    // compiled dependency instead of building the tree a second time.
    env.push(("INSCOAST_FMU".to_string(), fmu.display().to_string()));
    let bins = clock.time(
        "cargo test --workspace --release --all-targets --no-run (build, clippy -D warnings)",
        || testrun::build(&env),
    )?;
    let jobs = std::thread::available_parallelism().map_or(2, std::num::NonZero::get);
    clock.time(&format!("test binaries, {jobs} at a time"), || {
        testrun::run_all(&bins, &env, jobs)
    })?;
    // The same environment keeps the build above fresh.
    clock.time("cargo test --workspace --release --doc", || {
        run(
            "cargo test --workspace --release --doc",
            cargo()
                .args(["test", "--workspace", "--release", "--doc"])
                .envs(env.iter().map(|(k, v)| (k, v))),
        )
    })?;
    external(&fmu, &venv, &mut clock)
}

/// The environment under which cargo compiles the workspace's own crates with clippy's
/// driver, as `cargo clippy` does (`RUSTC_WORKSPACE_WRAPPER`, lint arguments in
/// `CLIPPY_ARGS` separated by `__CLIPPY_HACKERY__`), so a build lints as it compiles;
/// dependencies still go to plain rustc. The driver is the one beside the cargo running us.
fn clippy_env() -> Result<Vec<(String, String)>> {
    let beside = std::env::var_os("CARGO")
        .map(PathBuf::from)
        .and_then(|c| c.parent().map(|d| d.join("clippy-driver")))
        .filter(|p| p.exists());
    let driver = match beside {
        Some(p) => p,
        None => {
            let o = capture(Command::new("rustup").args(["which", "clippy-driver"]))
                .context("clippy-driver not found beside cargo, and rustup cannot be asked")?;
            if !o.status.success() {
                return Err(anyhow!(
                    "clippy-driver not found (rustup component add clippy):\n{}",
                    text(&o)
                ));
            }
            PathBuf::from(String::from_utf8_lossy(&o.stdout).trim())
        }
    };
    Ok(vec![
        (
            "RUSTC_WORKSPACE_WRAPPER".to_string(),
            driver.display().to_string(),
        ),
        (
            "CLIPPY_ARGS".to_string(),
            "-D__CLIPPY_HACKERY__warnings__CLIPPY_HACKERY__".to_string(),
        ),
    ])
}

/// Wall time of each step of `cargo xtask test`, printed as a table at the end: where the
/// test command spends its time on this machine.
pub(crate) struct Clock {
    start: std::time::Instant,
    /// Step and seconds; a step that ran alongside another is named in brackets.
    steps: Vec<(String, f64)>,
}

impl Default for Clock {
    fn default() -> Self {
        Clock {
            start: std::time::Instant::now(),
            steps: Vec::new(),
        }
    }
}

impl Clock {
    pub(crate) fn time<T>(&mut self, step: &str, f: impl FnOnce() -> Result<T>) -> Result<T> {
        let start = std::time::Instant::now();
        let r = f();
        self.steps
            .push((step.to_string(), start.elapsed().as_secs_f64()));
        r
    }

    /// A step that ran alongside the others: listed, but its time is inside theirs.
    pub(crate) fn overlapped(&mut self, step: &str, seconds: f64) {
        self.steps.push((format!("({step})"), seconds));
    }

    pub(crate) fn report(&self) {
        println!("\nxtask test: wall time per step (a step in brackets ran alongside the others)");
        println!("| step | s |\n|---|---|");
        for (step, s) in &self.steps {
            println!("| {step} | {s:.1} |");
        }
        let total = self.start.elapsed().as_secs_f64();
        println!("| total (wall) | {total:.1} |");
    }
}

/// What the test command needs from the system, checked before any build starts; each
/// missing piece is one line saying what and how.
fn preflight() -> Result<()> {
    let ok = |cmd: &mut Command| cmd.output().map(|o| o.status.success()).unwrap_or(false);
    let mut missing = Vec::new();
    if !ok(Command::new("python3").args(["-c", "import venv, ensurepip"])) {
        missing
            .push("python3 with the venv and ensurepip modules (Debian: apt install python3-venv)");
    }
    if !ok(Command::new("nm").arg("--version")) {
        missing.push("nm, for the exported-symbols test (Debian: apt install binutils)");
    }
    if gcc_include_dir().is_none() {
        missing.push(
            "gcc's own headers (stddef.h), which the libclang wheel lacks (Debian: apt install gcc)",
        );
    }
    if missing.is_empty() {
        Ok(())
    } else {
        Err(anyhow!("cargo xtask test needs {}", missing.join("; and ")))
    }
}

/// The folder of gcc's `stddef.h` (`gcc -print-file-name=include`).
fn gcc_include_dir() -> Option<PathBuf> {
    let o = Command::new("gcc")
        .arg("-print-file-name=include")
        .output()
        .ok()?;
    let dir = PathBuf::from(String::from_utf8_lossy(&o.stdout).trim());
    dir.join("stddef.h").exists().then_some(dir)
}

/// What the `fmi` crate's bindgen (a dev-dependency of the tests) needs: the libclang of the
/// PyPI wheel in the venv, and gcc's builtin headers. A `LIBCLANG_PATH` already set is kept.
fn bindgen_env(venv_bin: &Path) -> Result<Vec<(String, String)>> {
    let mut env = Vec::new();
    if std::env::var_os("LIBCLANG_PATH").is_none() {
        let o = capture(Command::new(venv_bin.join("python")).args([
            "-c",
            "import clang, os; print(os.path.join(os.path.dirname(clang.__file__), 'native'))",
        ]))?;
        let dir = String::from_utf8_lossy(&o.stdout).trim().to_string();
        if !o.status.success() || !Path::new(&dir).join("libclang.so").exists() {
            return Err(anyhow!(
                "the libclang wheel in {} has no clang/native/libclang.so:\n{}",
                venv_bin.display(),
                text(&o)
            ));
        }
        env.push(("LIBCLANG_PATH".to_string(), dir));
    }
    let include = gcc_include_dir().context("gcc's include folder not found")?;
    let extra = match std::env::var("BINDGEN_EXTRA_CLANG_ARGS") {
        Ok(prev) if !prev.is_empty() => format!("{prev} -I{}", include.display()),
        _ => format!("-I{}", include.display()),
    };
    env.push(("BINDGEN_EXTRA_CLANG_ARGS".to_string(), extra));
    Ok(env)
}

/// `cargo xtask masters`: the external checks on the FMU `cargo xtask fmu` made.
pub fn masters() -> Result<()> {
    let fmu = crate::fmu_path();
    if !fmu.exists() {
        return Err(anyhow!(
            "{} is missing: run `cargo xtask fmu` first",
            fmu.display()
        ));
    }
    let venv = venv()?;
    // In `xtask test` the test step has just built the CLI; here it is built first.
    run(
        "cargo build --release -p inscoast-cli",
        cargo().args(["build", "--release", "-p", "inscoast-cli"]),
    )?;
    let mut clock = Clock::default();
    external(&fmu, &venv, &mut clock)
}

pub(crate) fn banner(title: &str) {
    println!("\n==== xtask test: {title}");
}

/// Runs a command with inherited output; an error names it.
fn run(title: &str, cmd: &mut Command) -> Result<()> {
    banner(title);
    let status = cmd
        .current_dir(root())
        .status()
        .with_context(|| format!("{title}: cannot start"))?;
    if status.success() {
        Ok(())
    } else {
        Err(anyhow!("{title} FAILED ({status})"))
    }
}

/// Runs a command capturing its output; `Err` with both streams if it fails to start.
pub(crate) fn capture(cmd: &mut Command) -> Result<Output> {
    cmd.current_dir(root())
        .output()
        .map_err(|e| anyhow!("cannot start {:?}: {e}", cmd.get_program()))
}

pub(crate) fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// `target/venv`, created and filled on first use; reused while the requirements match.
fn venv() -> Result<PathBuf> {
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
            return Err(anyhow!(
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
        .context("cannot run pip")?;
    if !status.success() {
        return Err(anyhow!(
            "pip install into {} failed ({status})",
            dir.display()
        ));
    }
    fs::write(&marker, wanted).map_err(|e| anyhow!("cannot write {}: {e}", marker.display()))?;
    Ok(bin)
}
