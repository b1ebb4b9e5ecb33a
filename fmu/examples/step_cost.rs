//! Instruction counts per IMU sample of FMU stepping against a lone run, for callgrind
//! (load-independent, unlike wall time on a shared machine):
//!
//! ```text
//! cargo build --release -p inscoast-fmu --example step_cost
//! valgrind --tool=callgrind --toggle-collect='*step_cost*measured*' \
//!     target/release/examples/step_cost MODE TRUTH SAMPLES
//! ```
//!
//! MODE `lone`: `Run::step` SAMPLES times; `fmu-step`: an instance stepped in 0.01 s
//! communication steps at imu_rate_hz = 100, reading nothing (fmi2DoStep alone); `fmu`: the
//! same, reading the INS error outputs and σ after each step; `fmu-all`: reading every
//! output (Real and Boolean, the deferred ones included) after each step; `fmu-shared` and
//! `fmu-step-shared`: as `fmu` and `fmu-step`, after another instance of the same
//! configuration has run (its companion steps come from the process-wide memo, as in a
//! campaign of instances).
//! TRUTH: `stationary`, `turn` or `inputs` (truth from inputs, a level body at rest).
//! Only the function `measured` is counted: divide callgrind's Ir by SAMPLES.

use std::hint::black_box;
use std::sync::Arc;

use inscoast::{ModelConfig, Parameters, Run};
use inscoast_fmu::instance::FMI2_CO_SIMULATION;
use inscoast_fmu::{Instance, Logger, Status};
use model_description::{Causality, Kind, VARIABLES};

struct Quiet;

impl Logger for Quiet {
    fn log(&self, _: Status, _: &str, _: &str) {}
}

fn vr(name: &str) -> u32 {
    model_description::by_name(name)
        .unwrap_or_else(|| panic!("no variable {name}"))
        .value_reference
}

fn params(truth: &str) -> Parameters {
    match truth {
        "stationary" => Parameters::default(),
        "turn" => Parameters {
            truth_trajectory: 1,
            ..Default::default()
        },
        "inputs" => Parameters {
            truth_from_inputs: true,
            ..Default::default()
        },
        other => panic!("truth {other:?}: stationary, turn or inputs"),
    }
}

fn ready(p: &Parameters) -> Instance {
    let guid = model_description::guid();
    let mut i = Instance::instantiate(
        Some("cost"),
        FMI2_CO_SIMULATION,
        Some(&guid),
        Arc::new(Quiet),
        false,
    )
    .expect("instantiate");
    let names = ["truth_trajectory", "seed"];
    let ints = [p.truth_trajectory, p.seed];
    let vrs: Vec<u32> = names.iter().map(|n| vr(n)).collect();
    assert_eq!(i.set_integer(&vrs, &ints), Status::Ok);
    assert_eq!(
        i.set_boolean(
            &[vr("truth_from_inputs")],
            &[i32::from(p.truth_from_inputs)]
        ),
        Status::Ok
    );
    assert_eq!(i.setup_experiment(0.0, None), Status::Ok);
    assert_eq!(i.enter_initialization_mode(), Status::Ok);
    assert_eq!(i.exit_initialization_mode(), Status::Ok);
    i
}

/// The outputs a master logging the INS errors and the companion's σ reads every step.
fn read_set() -> Vec<u32> {
    [
        "pos_err_n_m",
        "pos_err_e_m",
        "pos_err_d_m",
        "pos_err_h_m",
        "vel_err_n_mps",
        "vel_err_e_mps",
        "vel_err_d_mps",
        "att_err_roll_deg",
        "att_err_pitch_deg",
        "att_err_yaw_deg",
        "coast_time_s",
        "sigma_h_m",
        "sigma_v_m",
    ]
    .iter()
    .map(|n| vr(n))
    .collect()
}

/// Every output of `kind`, in table order.
fn all_outputs(kind: Kind) -> Vec<u32> {
    VARIABLES
        .iter()
        .filter(|v| v.causality == Causality::Output && v.kind == kind)
        .map(|v| v.value_reference)
        .collect()
}

/// What is read after each step: Real value references and Boolean ones.
struct Reads {
    real: Vec<u32>,
    boolean: Vec<u32>,
}

fn step_fmu(inst: &mut Instance, reads: &Reads, steps: u64) {
    let mut real = vec![0.0; reads.real.len()];
    let mut boolean = vec![0; reads.boolean.len()];
    for k in 0..steps {
        let t = k as f64 * 0.01;
        assert_eq!(inst.do_step(t, 0.01), Status::Ok);
        if !reads.real.is_empty() {
            assert_eq!(inst.get_real(&reads.real, &mut real), Status::Ok);
        }
        if !reads.boolean.is_empty() {
            assert_eq!(inst.get_boolean(&reads.boolean, &mut boolean), Status::Ok);
        }
        black_box((&real, &boolean));
    }
}

#[inline(never)]
fn measured_lone(run: &mut Run, samples: u64) {
    for _ in 0..samples {
        run.step();
        black_box(&*run);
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
            "usage: step_cost lone|fmu-step|fmu|fmu-all|fmu-shared|fmu-step-shared stationary|turn|inputs SAMPLES"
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
        "lone" => {
            let cfg = Arc::new(ModelConfig::new(&p).expect("valid"));
            let mut run = Run::new(cfg, 0);
            measured_lone(&mut run, samples);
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
