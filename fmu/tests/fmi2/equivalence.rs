//! The packaged FMU computes what the in-process model computes, bit for bit: for the same
//! seed, with inputs and a moving truth, for several instances at once (interleaved and on
//! several threads), and whatever the communication step size.

use crate::common::*;
use fmi::fmi2::instance::{CoSimulation, Common};
use inscoast::math;
use inscoast::sim::Simulation;
use model_description::{Causality, Inputs, Parameters, VARIABLES};

/// Takes step `k` (from `k·h_s` to `(k + 1)·h_s`) in both and asserts every output equal;
/// `what` starts the message of a difference.
fn step_and_compare(
    inst: &mut fmi::fmi2::instance::InstanceCS,
    sim: &mut Simulation,
    k: usize,
    h_s: f64,
    what: &str,
) {
    inst.do_step(k as f64 * h_s, h_s, true).expect("fmi2DoStep");
    sim.advance_to((k + 1) as f64 * h_s).unwrap();
    let (a, b) = (fmu_outputs(inst), reference_outputs(&sim.outputs()));
    assert!(
        a == b,
        "{what}step {k}: FMU and in-process model differ in {:?}",
        differing(&a, &b)
    );
}

/// Steps `inst` and `sim` side by side from 0 in steps of `h_s`, comparing every output
/// after every step.
fn lockstep(inst: &mut fmi::fmi2::instance::InstanceCS, sim: &mut Simulation, h_s: f64, n: usize) {
    assert_eq!(
        fmu_outputs(inst),
        reference_outputs(&sim.outputs()),
        "t = 0"
    );
    for k in 0..n {
        step_and_compare(inst, sim, k, h_s, "");
    }
}

#[test]
fn outputs_equal_the_in_process_model_bit_for_bit() {
    let import = import();
    for seed in [1, 7, 123_456] {
        let mut inst = started(&import, &format!("eq-{seed}"), seed);
        let mut sim = reference(seed);
        lockstep(&mut inst, &mut sim, 0.01, 2000);
    }
}

#[test]
fn inputs_and_a_moving_truth_go_through_unchanged() {
    let import = import();
    // Built-in turn, GNSS available for the first second, then coasting.
    let mut params = Parameters {
        seed: 5,
        truth_trajectory: 1,
        ..Parameters::default()
    };
    let mut inst = import.instantiate_cs("eq-turn", false, false).unwrap();
    Common::setup_experiment(&mut inst, None, 0.0, Some(5.0)).unwrap();
    Common::set_integer(&mut inst, &[vr("seed"), vr("truth_trajectory")], &[5, 1]).unwrap();
    Common::enter_initialization_mode(&mut inst).unwrap();
    Common::exit_initialization_mode(&mut inst).unwrap();
    let mut sim = Simulation::new(&params).unwrap();
    let mut inputs = Inputs::default();
    for k in 0..500 {
        let gnss = k < 100;
        Common::set_boolean(&mut inst, &[vr("gnss_available")], &[gnss as i32]).unwrap();
        inputs.gnss_available = gnss;
        sim.set_inputs(&inputs);
        step_and_compare(&mut inst, &mut sim, k, 0.01, "turn, ");
    }
    let mut coast = [0.0];
    Common::get_real(&mut inst, &[vr("coast_time_s")], &mut coast).unwrap();
    // The last re-initialisation was at the start of the last GNSS step, t = 0.99 s.
    assert!(
        (coast[0] - 4.01).abs() < 1e-9,
        "coasting since t = 0.99 s: {}",
        coast[0]
    );

    // Truth from inputs, changing every step.
    params.truth_trajectory = 0;
    params.truth_from_inputs = true;
    let mut inst = import.instantiate_cs("eq-inputs", false, false).unwrap();
    Common::setup_experiment(&mut inst, None, 0.0, None).unwrap();
    Common::set_integer(&mut inst, &[vr("seed")], &[5]).unwrap();
    Common::set_boolean(&mut inst, &[vr("truth_from_inputs")], &[1]).unwrap();
    Common::enter_initialization_mode(&mut inst).unwrap();
    Common::exit_initialization_mode(&mut inst).unwrap();
    let mut sim = Simulation::new(&params).unwrap();
    let names = [
        "truth_fx_mps2",
        "truth_fy_mps2",
        "truth_fz_mps2",
        "truth_wx_dps",
        "truth_wy_dps",
        "truth_wz_dps",
    ];
    let vrs: Vec<u32> = names.iter().map(|n| vr(n)).collect();
    for k in 0..300 {
        let t = k as f64 * 0.01;
        let u = [
            0.3 * math::sin(t),
            -0.2,
            -9.80665 + 0.1 * math::cos(t),
            0.5,
            -0.3 * t,
            2.0,
        ];
        Common::set_real(&mut inst, &vrs, &u).unwrap();
        for (name, x) in names.iter().zip(u) {
            inputs.set(name, model_description::Value::Real(x)).unwrap();
        }
        inputs.gnss_available = false;
        sim.set_inputs(&inputs);
        step_and_compare(&mut inst, &mut sim, k, 0.01, "truth inputs, ");
    }
}

#[test]
fn two_instances_at_once_interleaved_stay_independent() {
    let import = import();
    let mut a = started(&import, "two-a", 3);
    let mut b = started(&import, "two-b", 4);
    let (mut ra, mut rb) = (reference(3), reference(4));
    for k in 0..1000 {
        let t = k as f64 * 0.01;
        a.do_step(t, 0.01, true).unwrap();
        b.do_step(t, 0.01, true).unwrap();
        ra.advance_to(t + 0.01).unwrap();
        rb.advance_to(t + 0.01).unwrap();
        assert_eq!(
            fmu_outputs(&mut a),
            reference_outputs(&ra.outputs()),
            "a, step {k}"
        );
        assert_eq!(
            fmu_outputs(&mut b),
            reference_outputs(&rb.outputs()),
            "b, step {k}"
        );
    }
    assert_ne!(
        fmu_outputs(&mut a),
        fmu_outputs(&mut b),
        "different seeds differ"
    );
}

#[test]
fn instances_on_several_threads_match_their_references() {
    let import = import();
    let results: Vec<(i32, Vec<u64>)> = std::thread::scope(|s| {
        let handles: Vec<_> = [11, 12, 13, 11]
            .into_iter()
            .enumerate()
            .map(|(i, seed)| {
                let import = &import;
                s.spawn(move || {
                    let mut inst = started(import, &format!("thread-{i}"), seed);
                    let mut sim = reference(seed);
                    for k in 0..2000 {
                        inst.do_step(k as f64 * 0.01, 0.01, true).unwrap();
                        sim.advance_to((k + 1) as f64 * 0.01).unwrap();
                        if k % 100 == 99 {
                            assert_eq!(
                                fmu_outputs(&mut inst),
                                reference_outputs(&sim.outputs()),
                                "thread {i}, step {k}"
                            );
                        }
                    }
                    (seed, fmu_outputs(&mut inst))
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    assert_eq!(
        results[0].1, results[3].1,
        "same seed on two threads: same numbers"
    );
    assert_ne!(results[0].1, results[1].1);
}

/// Outputs at t = 3.7, 7.4, …, 18.5 s (where the 0.01, 0.1 and 0.037 s grids meet), with
/// the communication points accumulated as `t += h`, as many masters do.
fn at_common_times(import: &fmi::fmi2::import::Fmi2Import, h_s: f64, name: &str) -> Vec<Vec<u64>> {
    let mut inst = started(import, name, 21);
    let per = (3.7 / h_s).round() as usize;
    let mut t = 0.0;
    let mut out = Vec::new();
    for k in 1..=5 * per {
        inst.do_step(t, h_s, true).unwrap();
        t += h_s;
        if k % per == 0 {
            out.push(fmu_outputs(&mut inst));
        }
    }
    out
}

#[test]
fn outputs_do_not_depend_on_the_communication_step_size() {
    let import = import();
    let fine = at_common_times(&import, 0.01, "h-0.01");
    let coarse = at_common_times(&import, 0.1, "h-0.1");
    let odd = at_common_times(&import, 0.037, "h-0.037");
    let mut sim = reference(21);
    for (i, ((a, b), c)) in fine.iter().zip(&coarse).zip(&odd).enumerate() {
        let t = 3.7 * (i + 1) as f64;
        sim.advance_to(t).unwrap();
        assert!(
            a == b,
            "t = {t}: 0.01 vs 0.1 s steps differ in {:?}",
            differing(a, b)
        );
        assert!(
            a == c,
            "t = {t}: 0.01 vs 0.037 s steps differ in {:?}",
            differing(a, c)
        );
        assert_eq!(
            a,
            &reference_outputs(&sim.outputs()),
            "t = {t}: vs in-process"
        );
    }

    // Irregular steps that land on 3.7 s.
    let mut inst = started(&import, "h-irregular", 21);
    let mut t = 0.0;
    for h in [0.013, 0.5, 0.0004, 1.2345, 0.9] {
        inst.do_step(t, h, true).unwrap();
        t += h;
    }
    inst.do_step(t, 3.7 - t, true).unwrap();
    assert_eq!(fmu_outputs(&mut inst), fine[0], "irregular steps to 3.7 s");
}

#[test]
fn a_later_start_time_shifts_the_run() {
    let import = import();
    let mut inst = import.instantiate_cs("start-5", false, false).unwrap();
    Common::setup_experiment(&mut inst, None, 5.0, Some(7.0)).unwrap();
    Common::enter_initialization_mode(&mut inst).unwrap();
    Common::exit_initialization_mode(&mut inst).unwrap();
    let mut sim = reference(1);
    let mut t = 5.0;
    for _ in 0..20 {
        inst.do_step(t, 0.1, true).unwrap();
        t += 0.1;
    }
    sim.advance_to(2.0).unwrap();
    assert_eq!(fmu_outputs(&mut inst), reference_outputs(&sim.outputs()));
    assert!(inst.do_step(t, 0.1, true).is_err(), "7 s is the stop time");
}

#[test]
fn the_packaged_xml_agrees_with_the_table() {
    let import = import();
    let md = fmi::traits::FmiImport::model_description(&import);
    for v in VARIABLES {
        let sv = md
            .model_variable_by_name(v.name)
            .unwrap_or_else(|_| panic!("{} missing from modelDescription.xml", v.name));
        assert_eq!(sv.value_reference, v.value_reference, "{}", v.name);
    }
    assert_eq!(
        md.get_model_variables().count(),
        VARIABLES.len(),
        "no variable beyond the table"
    );
    let outputs = VARIABLES
        .iter()
        .filter(|v| v.causality == Causality::Output)
        .count();
    assert_eq!(md.model_structure.outputs.unknowns.len(), outputs);
}
