//! Instruction counts per IMU sample of FMU stepping against a lone run, for callgrind
//! (load-independent, unlike wall time on a shared machine):
//!
//! ```text
//! cargo build --release -p inscoast-fmu --example step_cost
//! valgrind --tool=callgrind --toggle-collect='*step_cost*measured*' \
//!     target/release/examples/step_cost MODE TRUTH SAMPLES
//! ```
//!
//! MODE `lone`: `Run::step` SAMPLES times; `lone-errors`: the same, deriving the INS errors
//! (`Run::errors`) after each step; `fmu-step`: an instance stepped in 0.01 s
//! communication steps at imu_rate_hz = 100, reading nothing (fmi2DoStep alone); `fmu`: the
//! same, reading the INS error outputs and σ after each step; `fmu-all`: reading every
//! output (Real and Boolean, the deferred ones included) after each step; `fmu-shared` and
//! `fmu-step-shared`: as `fmu` and `fmu-step`, after another instance of the same
//! configuration has run (its companion steps come from the process-wide memo, as in a
//! campaign of instances).
//! TRUTH: `stationary`, `turn` or `inputs` (truth from inputs, a level body at rest).
//! Only the function `measured` is counted: divide callgrind's Ir by SAMPLES.

#[path = "common/mod.rs"]
mod common;

use std::hint::black_box;
use std::sync::Arc;

use common::{Reads, all_outputs, params, read_set, ready, step_fmu};
use inscoast::{ModelConfig, Parameters, Run};
use inscoast_fmu::Instance;
use model_description::Kind;

#[inline(never)]
fn measured_lone(run: &mut Run, samples: u64) {
    for _ in 0..samples {
        run.step();
        black_box(&*run);
    }
}

/// A lone run that also derives its INS errors after every sample, as a program reading
/// them would: the like-for-like baseline of the `fmu` mode's error outputs.
#[inline(never)]
fn measured_lone_errors(run: &mut Run, samples: u64) {
    for _ in 0..samples {
        run.step();
        black_box(run.errors());
    }
}

#[inline(never)]
fn measured_fmu(inst: &mut Instance, reads: &Reads, samples: u64) {
    step_fmu(inst, reads, samples);
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let [_, mode, truth, samples] = args.as_slice() else {
        eprintln!(
            "usage: step_cost lone|lone-errors|fmu-step|fmu|fmu-all|fmu-shared|fmu-step-shared stationary|turn|inputs SAMPLES"
        );
        std::process::exit(2);
    };
    let samples: u64 = samples.parse().expect("SAMPLES: a whole number");
    let p = params(truth);
    let reads = match mode.as_str() {
        "fmu-step" | "fmu-step-shared" => Reads {
            real: Vec::new(),
            boolean: Vec::new(),
        },
        "fmu-all" => Reads {
            real: all_outputs(Kind::Real),
            boolean: all_outputs(Kind::Boolean),
        },
        _ => Reads {
            real: read_set(),
            boolean: Vec::new(),
        },
    };
    match mode.as_str() {
        "lone" | "lone-errors" => {
            let cfg = Arc::new(ModelConfig::new(&p).expect("valid"));
            let mut run = Run::new(cfg, 0);
            if mode == "lone" {
                measured_lone(&mut run, samples);
            } else {
                measured_lone_errors(&mut run, samples);
            }
        }
        "fmu-step" | "fmu" | "fmu-all" | "fmu-shared" | "fmu-step-shared" => {
            if mode.ends_with("-shared") {
                let mut first = ready(&p);
                step_fmu(&mut first, &reads, samples);
            }
            let mut inst = ready(&Parameters { seed: 7, ..p });
            measured_fmu(&mut inst, &reads, samples);
        }
        other => {
            panic!("mode {other:?}: lone, fmu-step, fmu, fmu-all, fmu-shared or fmu-step-shared")
        }
    }
}
