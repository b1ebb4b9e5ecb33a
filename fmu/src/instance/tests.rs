//! The instance's own checks, on the library (the packaged FMU's are in `fmu/tests`).

use super::*;
use crate::fmi2::Collect;
use inscoast::sim::Simulation;
use model_description::Parameters;

fn vr(name: &str) -> u32 {
    model_description::by_name(name).unwrap().value_reference
}

/// An instance named "t" with the right GUID, logging to a collector.
pub(crate) fn new() -> (Instance, Arc<Collect>) {
    let log = Arc::new(Collect::default());
    let guid = model_description::guid();
    let i = Instance::instantiate(
        Some("t"),
        FMI2_CO_SIMULATION,
        Some(&guid),
        log.clone(),
        false,
    )
    .unwrap();
    (i, log)
}

/// [`new`], set up at t = 0 with no stop time and taken through initialization mode.
fn initialized() -> (Instance, Arc<Collect>) {
    let (mut i, log) = new();
    i.setup_experiment(0.0, None);
    i.enter_initialization_mode();
    i.exit_initialization_mode();
    (i, log)
}

fn last(log: &Collect) -> String {
    log.last().1
}

#[test]
fn instantiate_refuses_with_a_message() {
    let log = Arc::new(Collect::default());
    let guid = model_description::guid();
    assert!(Instance::instantiate(Some("a"), 0, Some(&guid), log.clone(), false).is_none());
    assert!(last(&log).contains("fmuType = fmi2ModelExchange"));
    assert!(Instance::instantiate(Some("a"), 1, Some("{x}"), log.clone(), false).is_none());
    assert!(last(&log).contains("fmuGUID"));
    assert!(Instance::instantiate(Some(" "), 1, Some(&guid), log.clone(), false).is_none());
    assert!(last(&log).contains("instanceName"));
    assert!(Instance::instantiate(None, 1, Some(&guid), log.clone(), false).is_none());
}

#[test]
fn values_are_checked_and_a_refusal_changes_nothing() {
    let (mut i, log) = new();
    let sigma = vr("init_pos_sigma_m");
    let lat = vr("latitude_deg");
    assert_eq!(i.set_real(&[lat, sigma], &[10.0, -1.0]), Status::Error);
    let msg = last(&log);
    assert!(
        msg.starts_with("fmi2SetReal: init_pos_sigma_m = -1 rejected"),
        "{msg}"
    );
    assert_eq!(i.state(), State::Error);
    assert_eq!(
        i.core.params.latitude_deg,
        Parameters::default().latitude_deg
    );
    assert_eq!(i.reset(), Status::Ok);
    assert_eq!(i.state(), State::Instantiated);
}

#[test]
fn mixed_reads_of_outputs_parameters_and_inputs_agree_with_single_reads() {
    let (mut i, _) = initialized();
    i.do_step(0.0, 0.5);
    let names = [
        "pos_err_h_m",
        "sigma_v_m",
        "latitude_deg",
        "pos_err_n_m",
        "p_hal_exceeded",
        "truth_fz_mps2",
        "hpl_m",
        "hal_m",
        "coast_time_s",
    ];
    let vrs: Vec<u32> = names.iter().map(|n| vr(n)).collect();
    // Immediate outputs first (the byte-indexed run, then the general path), a parameter
    // first, and a deferred output first (evaluated by the first read of the step).
    let deferred_first: Vec<u32> = vrs[4..].iter().chain(&vrs[..4]).copied().collect();
    for order in [
        vrs.clone(),
        vrs.iter().rev().copied().collect(),
        deferred_first,
    ] {
        let mut all = vec![0.0; order.len()];
        assert_eq!(i.get_real(&order, &mut all), Status::Ok);
        for (v, x) in order.iter().zip(&all) {
            let mut one = [0.0];
            assert_eq!(i.get_real(&[*v], &mut one), Status::Ok);
            assert_eq!(one[0].to_bits(), x.to_bits(), "vr {v}");
        }
        i.do_step(i.time_s(), 0.5);
    }
    let mut x = [0.0];
    i.get_real(&[vr("latitude_deg")], &mut x);
    assert_eq!(x[0], Parameters::default().latitude_deg);
}

#[test]
fn a_non_finite_output_is_refused_when_read_and_on_every_later_read() {
    let (mut i, log) = initialized();
    assert_eq!(i.do_step(0.0, 0.01), Status::Ok);
    // An INS velocity beyond f64 after the step: the outputs derived from it are not
    // finite, and the read is where they are derived and checked.
    let sim = i.core.sim.as_mut().unwrap();
    let mut saved = sim.save();
    saved.run.ins.vel_ned_mps.x = f64::INFINITY;
    sim.restore(&saved).unwrap();
    i.core.outputs = None;
    let mut x = [0.0];
    assert_eq!(i.get_real(&[vr("vel_err_n_mps")], &mut x), Status::Error);
    let msg = last(&log);
    assert!(msg.starts_with("fmi2GetReal: output "), "{msg}");
    assert!(msg.contains("rejected: must be finite"), "{msg}");
    assert!(msg.contains("shorten the coast"), "{msg}");
    assert_eq!(i.state(), State::Error);
    // Reading stays allowed in Error, and stays refused: never a NaN with fmi2OK.
    assert_eq!(i.get_real(&[vr("sigma_h_m")], &mut x), Status::Error);
    let mut b = [0];
    assert_eq!(i.get_boolean(&[vr("hal_exceeded")], &mut b), Status::Error);
    assert_eq!(i.do_step(0.01, 0.01), Status::Error, "no step in Error");
    // A parameter is not an output: it reads as ever.
    assert_eq!(i.get_real(&[vr("latitude_deg")], &mut x), Status::Ok);
}

#[test]
fn a_step_that_leaves_the_ins_state_non_finite_is_refused() {
    let (mut i, log) = initialized();
    let sim = i.core.sim.as_mut().unwrap();
    let mut saved = sim.save();
    saved.run.ins.vel_ned_mps.x = f64::INFINITY;
    sim.restore(&saved).unwrap();
    i.core.outputs = None;
    assert_eq!(i.do_step(0.0, 0.01), Status::Error);
    let msg = last(&log);
    assert!(msg.starts_with("fmi2DoStep: outputs pos_err_*_m"), "{msg}");
    assert!(msg.contains("the INS state must be finite"), "{msg}");
    assert_eq!(i.state(), State::Error);
}

#[test]
fn a_full_run_matches_the_simulation() {
    let (mut i, _) = new();
    assert_eq!(i.setup_experiment(0.0, Some(1.0)), Status::Ok);
    assert_eq!(i.enter_initialization_mode(), Status::Ok);
    assert_eq!(i.exit_initialization_mode(), Status::Ok);
    let mut sim = Simulation::new(&Parameters::default()).unwrap();
    let h = vr("pos_err_h_m");
    for k in 1..=10 {
        assert_eq!(i.do_step((k - 1) as f64 * 0.1, 0.1), Status::Ok);
        sim.advance_to(k as f64 * 0.1).unwrap();
        let mut x = [0.0];
        assert_eq!(i.get_real(&[h], &mut x), Status::Ok);
        assert_eq!(x[0].to_bits(), sim.outputs().pos_err_h_m.to_bits());
    }
    assert_eq!(i.do_step(1.0, 0.1), Status::Error, "beyond stopTime");
}
