//! The FMU's integration tests, one test binary (linked once): the packaged `InsCoast.fmu`
//! loaded through the `fmi` crate and called through its C API, plus the library's
//! `Instance` where a property is checked on many inputs. One module per concern.
//!
//! They share one process: the log collector keys messages by instance name, and every test
//! uses names of its own; no test sets environment variables or relies on running alone
//! (`cpu_variants` sets them only for child processes of its own).

// Calls the FMU through its C API.
#![allow(unsafe_code)]

mod common;

mod accepted_box;
mod bad_input;
mod concurrency;
mod cpu_variants;
mod equivalence;
mod exports;
mod random_calls;
mod robustness;
mod signatures;
mod state;
