//! Threads and the packaged FMU: instances stepped on their own threads at the same time
//! give the same bits as the same instances stepped one after another (instances share
//! nothing mutable); one instance called from a second thread while a call runs refuses
//! that call with fmi2Error and is not corrupted by it.

use std::sync::atomic::{AtomicBool, Ordering};

use crate::common::*;

/// Seeds 1..=4, 20 s in 0.05 s steps; every output's bits at the end.
fn run(seed: i32) -> Vec<u64> {
    let import = import();
    let mut inst = started(&import, &format!("thread-{seed}"), seed);
    for k in 0..400 {
        fmi::fmi2::instance::CoSimulation::do_step(&inst, k as f64 * 0.05, 0.05, true).unwrap();
    }
    fmu_outputs(&mut inst)
}

#[test]
fn instances_on_parallel_threads_give_the_bits_of_sequential_runs() {
    let sequential: Vec<Vec<u64>> = (1..=4).map(run).collect();
    let parallel: Vec<Vec<u64>> = std::thread::scope(|s| {
        let handles: Vec<_> = (1..=4).map(|seed| s.spawn(move || run(seed))).collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    assert_eq!(parallel, sequential);
    assert_ne!(
        sequential[0], sequential[1],
        "different seeds, different runs"
    );
}

/// The component pointer, shared with a second thread on purpose.
struct Shared(fmi::fmi2::binding::fmi2Component);
// SAFETY: the FMU guards each instance with a busy flag; sharing it is what is tested.
unsafe impl Send for Shared {}
unsafe impl Sync for Shared {}

#[test]
fn a_second_thread_on_a_busy_instance_is_refused_and_changes_nothing() {
    let import = import();
    let h = vr("pos_err_h_m");
    // The reference: the same long step on an instance nobody disturbs.
    let reference = Raw::new(&import, "busy-ref");
    reference.start();
    let mut want = 0.0;
    // SAFETY: a live component.
    unsafe {
        assert_eq!(reference.lib.fmi2DoStep(reference.c, 0.0, 10000.0, 1), OK);
        assert_eq!(reference.lib.fmi2GetReal(reference.c, &h, 1, &mut want), OK);
    }
    let raw = Raw::new(&import, "busy");
    raw.start();
    let shared = Shared(raw.c);
    let lib = &raw.lib;
    let done = AtomicBool::new(false);
    let (refused, step) = std::thread::scope(|s| {
        let (shared, done) = (&shared, &done);
        let stepper = s.spawn(move || {
            // SAFETY: a live component; a 10 000 s step (10⁶ samples, about half a second) keeps it busy. The
            // step itself may meet a probe that holds the instance for an instant: then it is
            // refused in turn (leaving the instance unchanged) and tried again.
            let mut st = ERROR;
            for _ in 0..1000 {
                st = unsafe { lib.fmi2DoStep(shared.0, 0.0, 10000.0, 1) };
                if st != ERROR {
                    break;
                }
                std::thread::sleep(std::time::Duration::from_millis(1));
            }
            done.store(true, Ordering::Release);
            st
        });
        let mut refused = 0;
        // Let the step start first, then probe while it runs.
        std::thread::sleep(std::time::Duration::from_millis(5));
        while !done.load(Ordering::Acquire) {
            let mut x = 0.0;
            // SAFETY: as above; the FMU must refuse while the step runs.
            let st = unsafe { lib.fmi2GetReal(shared.0, &h, 1, &mut x) };
            if st == ERROR {
                refused += 1;
            } else {
                assert_eq!(st, OK);
            }
        }
        (refused, stepper.join().unwrap())
    });
    assert_eq!(
        step,
        OK,
        "the running step was disturbed: {:?}",
        messages("busy").last()
    );
    assert!(refused > 0, "no concurrent call was refused");
    assert_logged(
        "busy",
        &[
            "fmi2GetReal",
            "another call on this instance is still running",
        ],
    );
    let mut got = 0.0;
    // SAFETY: a live component, no other thread now.
    unsafe {
        assert_eq!(raw.lib.fmi2GetReal(raw.c, &h, 1, &mut got), OK);
    }
    assert_eq!(got.to_bits(), want.to_bits(), "the instance was corrupted");
}
