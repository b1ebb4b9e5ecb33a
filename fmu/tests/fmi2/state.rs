//! FMU states through the packaged FMU: get/set and serialize/deserialize continue
//! bit-identically (random-number streams included), a corrupted or truncated blob is
//! refused with fmi2Error and a message, and fmi2Reset gives a fresh run.

use crate::common::*;
use fmi::fmi2::instance::{CoSimulation, Common, InstanceCS};
use fmi::traits::FmiStatus;

/// Steps from `t0` to `t0 + n · 0.01` and returns the outputs after each step.
fn run(inst: &mut InstanceCS, t0: f64, n: usize) -> Vec<Vec<u64>> {
    (0..n)
        .map(|k| {
            inst.do_step(t0 + k as f64 * 0.01, 0.01, true).unwrap();
            fmu_outputs(inst)
        })
        .collect()
}

#[test]
fn get_and_set_state_continue_bit_identically() {
    let import = import();
    let mut inst = started(&import, "state-getset", 31);
    run(&mut inst, 0.0, 500);
    let at5 = fmu_outputs(&mut inst);
    let saved = inst.get_fmu_state().expect("fmi2GetFMUstate");
    let first = run(&mut inst, 5.0, 500);
    inst.set_fmu_state(&saved).ok().expect("fmi2SetFMUstate");
    assert_eq!(fmu_outputs(&mut inst), at5, "restored outputs at 5 s");
    let again = run(&mut inst, 5.0, 500);
    assert!(
        first == again,
        "the continuation after fmi2SetFMUstate differs"
    );
    // The in-process model agrees too, so the state is not merely self-consistent.
    let mut sim = reference(31);
    sim.advance_to(10.0).unwrap();
    assert_eq!(again.last().unwrap(), &reference_outputs(&sim.outputs()));
    // Restoring also rewinds the communication point: 10 s is no longer the step's end.
    inst.set_fmu_state(&saved).ok().unwrap();
    assert!(inst.do_step(10.0, 0.01, true).is_err());
    assert_logged(
        "state-getset",
        &["fmi2DoStep", "currentCommunicationPoint = 10"],
    );
}

#[test]
fn serialized_state_continues_bit_identically_in_another_instance() {
    let import = import();
    let mut inst = started(&import, "state-ser-a", 32);
    run(&mut inst, 0.0, 500);
    let saved = inst.get_fmu_state().unwrap();
    let blob = inst
        .serialize_fmu_state(&saved)
        .expect("fmi2SerializeFMUstate");
    let first = run(&mut inst, 5.0, 500);

    // A fresh instance, never initialized, takes the blob and continues.
    let mut other = import.instantiate_cs("state-ser-b", false, false).unwrap();
    let restored = other
        .deserialize_fmu_state(&blob)
        .expect("fmi2DeSerializeFMUstate");
    other.set_fmu_state(&restored).ok().unwrap();
    let again = run(&mut other, 5.0, 500);
    assert!(
        first == again,
        "continuation from the deserialized state differs"
    );

    // Serializing the restored state gives the same bytes: nothing was lost or added.
    let blob2 = other.serialize_fmu_state(&restored).unwrap();
    assert_eq!(blob, blob2);
}

#[test]
fn corrupted_and_truncated_blobs_are_refused() {
    let import = import();
    let name = "state-bad-blob";
    let mut inst = started(&import, name, 33);
    run(&mut inst, 0.0, 100);
    let saved = inst.get_fmu_state().unwrap();
    let blob = inst.serialize_fmu_state(&saved).unwrap();
    let after = run(&mut inst, 1.0, 100);

    let mut bad: Vec<(String, Vec<u8>)> = vec![
        ("empty".into(), vec![]),
        ("garbage".into(), vec![0x42; 300]),
        ("extended".into(), [blob.clone(), vec![0]].concat()),
    ];
    for n in [1, 10, 40, blob.len() / 2, blob.len() - 1] {
        bad.push((format!("truncated to {n}"), blob[..n].to_vec()));
    }
    for i in [0, 25, 40, blob.len() / 3, blob.len() / 2, blob.len() - 1] {
        let mut b = blob.clone();
        b[i] ^= 0x01;
        bad.push((format!("bit flipped at {i}"), b));
    }
    for (what, b) in &bad {
        let before = messages(name).len();
        assert!(inst.deserialize_fmu_state(b).is_err(), "{what}: accepted");
        assert!(messages(name).len() > before, "{what}: nothing logged");
        assert_logged(name, &["fmi2DeSerializeFMUstate", "rejected"]);
    }
    // After all those refusals (the instance is in its error state) the good blob still
    // restores, and the run continues exactly as before.
    let good = inst.deserialize_fmu_state(&blob).unwrap();
    inst.set_fmu_state(&good).ok().unwrap();
    assert!(run(&mut inst, 1.0, 100) == after);
}

#[test]
fn reset_starts_over_with_the_start_values() {
    let import = import();
    let mut inst = started(&import, "state-reset", 99);
    run(&mut inst, 0.0, 200);
    Common::reset(&mut inst).expect("fmi2Reset");
    // Back to Instantiated: stepping is refused until initialized again.
    let mut seed = [0];
    Common::setup_experiment(&mut inst, None, 0.0, None).unwrap();
    Common::enter_initialization_mode(&mut inst).unwrap();
    Common::get_integer(&mut inst, &[vr("seed")], &mut seed).unwrap();
    assert_eq!(seed[0], 1, "seed is back at its start value");
    Common::exit_initialization_mode(&mut inst).unwrap();
    let mut sim = reference(1);
    sim.advance_to(2.0).unwrap();
    run(&mut inst, 0.0, 200);
    assert_eq!(fmu_outputs(&mut inst), reference_outputs(&sim.outputs()));
}

#[test]
fn a_state_saved_before_initialization_restores_that_state() {
    let import = import();
    let mut inst = import.instantiate_cs("state-early", false, false).unwrap();
    Common::set_integer(&mut inst, &[vr("seed")], &[44]).unwrap();
    let early = inst.get_fmu_state().unwrap();
    let blob = inst.serialize_fmu_state(&early).unwrap();
    Common::setup_experiment(&mut inst, None, 0.0, None).unwrap();
    Common::enter_initialization_mode(&mut inst).unwrap();
    Common::exit_initialization_mode(&mut inst).unwrap();
    run(&mut inst, 0.0, 10);
    let restored = inst.deserialize_fmu_state(&blob).unwrap();
    inst.set_fmu_state(&restored).ok().unwrap();
    // Instantiated again, with seed 44 kept: initialization can run again.
    Common::setup_experiment(&mut inst, None, 0.0, None).unwrap();
    Common::enter_initialization_mode(&mut inst).unwrap();
    Common::exit_initialization_mode(&mut inst).unwrap();
    let mut sim = reference(44);
    sim.advance_to(0.1).unwrap();
    run(&mut inst, 0.0, 10);
    assert_eq!(fmu_outputs(&mut inst), reference_outputs(&sim.outputs()));
}
