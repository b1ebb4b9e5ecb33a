//! `InsCoast.fmu`: inscoast's [`Simulation`](inscoast::sim::Simulation) as an FMI 2.0
//! Co-Simulation FMU.
//!
//! The crate holds no physics. [`ffi`] is the fmi2 C API and the only unsafe code; it turns C
//! types into Rust ones and calls an [`Instance`], which enforces the FMI state machine
//! ([`machine`]), validates every value against the variable table, dispatches by value
//! reference and logs; [`snapshot`] saves and serializes FMU states. The built `cdylib`
//! (`libinscoast_fmu.so`) is packaged as `binaries/linux64/InsCoast.so` by `cargo xtask fmu`.

#![deny(unsafe_code)]

// The fmi2 C API: the crate's only unsafe code.
#[allow(unsafe_code)]
pub mod ffi;
pub mod instance;
pub mod machine;
mod saved;
pub mod snapshot;

pub use instance::{Instance, Logger, Status};
pub use machine::{Func, State};
