//! `InsCoast.fmu`: inscoast's [`Simulation`](inscoast::sim::Simulation) as an FMI 2.0
//! Co-Simulation FMU.
//!
//! The crate holds no physics. [`ffi`] is the fmi2 C API and the only unsafe code; it turns
//! C pointers into Rust references and slices and calls an [`Instance`], which enforces the
//! FMI state machine ([`machine`]) and logs. [`fmi2`] is the FMI vocabulary (C types,
//! statuses, the logger), where every C integer is converted; `values` reads and writes
//! values by value reference, checked against the variable table; `saved` is what an
//! instance's state holds and [`snapshot`] its byte form. The dependencies run one way:
//! `ffi` → `instance` → `values`, `snapshot` → `saved` → `machine`, `fmi2`. The built
//! `cdylib` (`libinscoast_fmu.so`) is packaged as `binaries/linux64/InsCoast.so` by
//! `cargo xtask fmu`.

#![deny(unsafe_code)]

// The fmi2 C API: the crate's only unsafe code.
#[allow(unsafe_code)]
pub mod ffi;
pub mod fmi2;
pub mod instance;
pub mod machine;
mod saved;
pub mod snapshot;
mod values;

pub use fmi2::{Logger, Status};
pub use instance::Instance;
pub use machine::{Func, State};

/// The result of a call body: `Err` carries the message after the function name.
pub(crate) type Outcome<T = ()> = Result<T, String>;

/// The packaged `InsCoast.fmu` that the FMU tests and the verification suite load (never
/// the library linked in): `INSCOAST_FMU` if set (`cargo xtask test` sets it), else
/// `fmu/InsCoast.fmu` in cargo's target directory (`CARGO_TARGET_DIR`, relative to the
/// workspace root, or the workspace's `target`), where `cargo xtask fmu` writes it. `Err`
/// says how to make it when it is missing.
pub fn packaged_fmu_path() -> Result<std::path::PathBuf, String> {
    use std::path::{Path, PathBuf};
    let root = Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap_or(Path::new(".."));
    let path = match std::env::var_os("INSCOAST_FMU") {
        Some(p) => PathBuf::from(p),
        None => std::env::var_os("CARGO_TARGET_DIR")
            .map_or_else(|| root.join("target"), |d| root.join(d))
            .join("fmu")
            .join("InsCoast.fmu"),
    };
    if path.is_file() {
        Ok(path)
    } else {
        Err(format!(
            "the packaged FMU {} is missing: build it with `cargo xtask fmu` (`cargo xtask test` builds it before the tests), or set INSCOAST_FMU to its path",
            path.display()
        ))
    }
}
