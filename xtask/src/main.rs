//! Project tasks, run as `cargo xtask <task>`:
//!
//! - `fmu`: build the FMU in release, render `modelDescription.xml` and the documentation
//!   from the variable table, zip `target/fmu/InsCoast.fmu`, then load the packaged file
//!   through the project's own fmi2 loader and run the default experiment once (needs no
//!   libclang).
//! - `test`: the one test command: fmt check, `fmu` with a venv of the external masters and
//!   the libclang wheel made alongside, one build of every target linted by clippy `-D
//!   warnings`, every workspace test, then the external FMI masters (fmpy, fmutool,
//!   libcosimpy, Dask), compared with the own loader's run.
//! - `masters`: only that last part, on the FMU already packaged.
//! - `memcheck`: valgrind memcheck of a representative FMU session run by a C host.
//! - `scaling`: the campaign engine's scaling table (10³–10⁶ runs, 1 and 2 threads).

mod check;
// Loads the packaged FMU and calls its C API.
#[allow(unsafe_code)]
mod import_run;
mod masters;
mod memcheck;
mod package;
mod readme;
mod scaling;
mod testrun;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The workspace root (xtask lives one level below it).
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask is inside the workspace")
        .to_path_buf()
}

/// Cargo's target directory: `CARGO_TARGET_DIR` if set, else `<root>/target`.
pub fn target_dir() -> PathBuf {
    match std::env::var_os("CARGO_TARGET_DIR") {
        Some(d) => {
            let d = PathBuf::from(d);
            if d.is_absolute() { d } else { root().join(d) }
        }
        None => root().join("target"),
    }
}

/// Where `cargo xtask fmu` writes the FMU.
pub fn fmu_path() -> PathBuf {
    target_dir().join("fmu").join("InsCoast.fmu")
}

/// The cargo that runs us (so the same toolchain builds everything).
pub fn cargo() -> std::process::Command {
    std::process::Command::new(std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into()))
}

const USAGE: &str = "usage: cargo xtask <fmu | test | masters | readme | memcheck | scaling>
  fmu      build, package and self-check target/fmu/InsCoast.fmu
  test     fmt, clippy, fmu, all tests and the external FMI masters (the one test command)
  masters  only the external FMI masters, on the FMU already packaged
  readme   rewrite the README's generated tables from the current code
  memcheck valgrind memcheck of an FMU session through a C host (needs cc and valgrind)
  scaling  campaign wall time and memory for 10^3..10^6 runs on 1 and 2 threads (Markdown)";

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.first().map(String::as_str) {
        Some("fmu") if args.len() == 1 => package::fmu().map(|_| ()),
        Some("test") if args.len() == 1 => check::test(),
        Some("masters") if args.len() == 1 => check::masters(),
        Some("memcheck") if args.len() == 1 => memcheck::memcheck(),
        Some("readme") if args.len() == 1 => readme::readme(),
        Some("scaling") if args.len() == 1 => scaling::scaling(),
        _ => Err(anyhow::anyhow!(USAGE)),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("xtask: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
