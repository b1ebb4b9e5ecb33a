//! What the FMU stepping bench (`benches/benches/fmu_stepping.rs`) and its callgrind twin
//! (`fmu/examples/step_cost.rs`) share: an instance of a truth ready to step, the outputs a
//! master reads, and the stepping loop, so that both measure the same work.

use std::hint::black_box;
use std::sync::Arc;

use inscoast::Parameters;
use inscoast_fmu::instance::FMI2_CO_SIMULATION;
use inscoast_fmu::{Instance, Logger, Status};
use model_description::{Causality, Kind, VARIABLES};

/// A logger that drops every message: the loops measure stepping, not logging.
struct Quiet;

impl Logger for Quiet {
    fn log(&self, _: Status, _: &str, _: &str) {}
}

fn vr(name: &str) -> u32 {
    model_description::by_name(name)
        .unwrap_or_else(|| panic!("no variable {name}"))
        .value_reference
}

/// The parameters of a truth by name: `stationary`, `turn` (the coordinated turn) or
/// `inputs` (truth from inputs, a level body at rest).
pub fn params(truth: &str) -> Parameters {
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

/// An instance of `p` (truth, seed and latitude set), initialised and ready to step.
pub fn ready(p: &Parameters) -> Instance {
    let guid = model_description::guid();
    let mut i = Instance::instantiate(
        Some("stepping"),
        FMI2_CO_SIMULATION,
        Some(&guid),
        Arc::new(Quiet),
        false,
    )
    .expect("instantiate");
    let ints = [p.truth_trajectory, p.seed];
    assert_eq!(
        i.set_integer(&[vr("truth_trajectory"), vr("seed")], &ints),
        Status::Ok
    );
    let b = [i32::from(p.truth_from_inputs)];
    assert_eq!(i.set_boolean(&[vr("truth_from_inputs")], &b), Status::Ok);
    assert_eq!(
        i.set_real(&[vr("latitude_deg")], &[p.latitude_deg]),
        Status::Ok
    );
    assert_eq!(i.setup_experiment(0.0, None), Status::Ok);
    assert_eq!(i.enter_initialization_mode(), Status::Ok);
    assert_eq!(i.exit_initialization_mode(), Status::Ok);
    i
}

/// The outputs a master logging the INS errors and the companion's σ reads every step.
pub fn read_set() -> Vec<u32> {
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
#[allow(dead_code)]
pub fn all_outputs(kind: Kind) -> Vec<u32> {
    VARIABLES
        .iter()
        .filter(|v| v.causality == Causality::Output && v.kind == kind)
        .map(|v| v.value_reference)
        .collect()
}

/// What is read after each step: Real value references and Boolean ones.
pub struct Reads {
    /// Real outputs read after each step.
    pub real: Vec<u32>,
    /// Boolean outputs read after each step.
    pub boolean: Vec<u32>,
}

/// `steps` communication steps of 0.01 s (one IMU sample each at imu_rate_hz = 100), reading
/// `reads` after each.
pub fn step_fmu(inst: &mut Instance, reads: &Reads, steps: u64) {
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
