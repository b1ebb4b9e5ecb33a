//! Bad input through the packaged FMU: every case is answered with fmi2Error (or NULL from
//! fmi2Instantiate) and a logged message naming the function, the variable or argument and
//! the rule; none crashes the host (this test process). Each case uses its own instance.

use std::ffi::CString;
use std::ptr::{null, null_mut};

use crate::common::*;
use fmi::fmi2::binding;
use fmi::fmi2::instance::{CoSimulation, Common};
use fmi::traits::FmiImport;

/// A started instance whose `call` must be refused, with a message containing `parts`.
fn refused(
    name: &str,
    parts: &[&str],
    call: impl FnOnce(&mut fmi::fmi2::instance::InstanceCS) -> bool,
) {
    let import = import();
    let mut inst = started(&import, name, 1);
    assert!(call(&mut inst), "{name}: the bad call was accepted");
    assert_logged(name, parts);
    // The host goes on: the instance answers, in its error state, and can be reset.
    Common::reset(&mut inst).expect("fmi2Reset after an error");
}

/// As [`refused`], for a value set before initialization.
fn refused_before_init(
    name: &str,
    parts: &[&str],
    call: impl FnOnce(&mut fmi::fmi2::instance::InstanceCS) -> bool,
) {
    let import = import();
    let mut inst = import.instantiate_cs(name, false, false).unwrap();
    assert!(call(&mut inst), "{name}: the bad call was accepted");
    assert_logged(name, parts);
    Common::reset(&mut inst).expect("fmi2Reset after an error");
}

fn set_real(i: &mut fmi::fmi2::instance::InstanceCS, n: &str, x: f64) -> bool {
    Common::set_real(i, &[vr(n)], &[x]).is_err()
}

#[test]
fn negative_sigma() {
    refused_before_init(
        "bad-sigma",
        &["fmi2SetReal", "init_pos_sigma_m = -1", "must be >= 0"],
        |i| set_real(i, "init_pos_sigma_m", -1.0),
    );
}

#[test]
fn tau_zero_and_negative() {
    refused_before_init(
        "bad-tau0",
        &["fmi2SetReal", "gyro_gm_tau_s = 0", "must be >= 0.001"],
        |i| set_real(i, "gyro_gm_tau_s", 0.0),
    );
    refused_before_init(
        "bad-tau-neg",
        &["fmi2SetReal", "accel_gm_tau_s = -0.4", "must be >= 0.001"],
        |i| set_real(i, "accel_gm_tau_s", -0.4),
    );
}

#[test]
fn non_finite_numbers() {
    refused_before_init(
        "bad-nan",
        &["fmi2SetReal", "accel_white_g = NaN", "finite"],
        |i| set_real(i, "accel_white_g", f64::NAN),
    );
    // The table lets the library take τ = ∞ (a random walk); the FMU takes no non-finite.
    refused_before_init(
        "bad-inf",
        &["fmi2SetReal", "gyro_gm_tau_s = inf", "finite"],
        |i| set_real(i, "gyro_gm_tau_s", f64::INFINITY),
    );
}

#[test]
fn latitude_beyond_89() {
    refused_before_init(
        "bad-lat",
        &["fmi2SetReal", "latitude_deg = 90.5", "must be <= 89"],
        |i| set_real(i, "latitude_deg", 90.5),
    );
    refused_before_init(
        "bad-lat-south",
        &["latitude_deg = -91", "must be >= -89"],
        |i| set_real(i, "latitude_deg", -91.0),
    );
}

#[test]
fn imu_rate_not_positive() {
    refused_before_init(
        "bad-rate",
        &["fmi2SetReal", "imu_rate_hz = 0", "must be >= 0.001"],
        |i| set_real(i, "imu_rate_hz", 0.0),
    );
    refused_before_init("bad-rate-neg", &["imu_rate_hz = -100"], |i| {
        set_real(i, "imu_rate_hz", -100.0)
    });
}

#[test]
fn negative_seed() {
    refused_before_init(
        "bad-seed",
        &["fmi2SetInteger", "seed = -1", "must be >= 0"],
        |i| Common::set_integer(i, &[vr("seed")], &[-1]).is_err(),
    );
}

#[test]
fn boolean_other_than_0_or_1() {
    refused(
        "bad-bool",
        &[
            "fmi2SetBoolean",
            "gnss_available = 2",
            "fmi2True (1) or fmi2False (0)",
        ],
        |i| Common::set_boolean(i, &[vr("gnss_available")], &[2]).is_err(),
    );
}

#[test]
fn unknown_value_reference_and_wrong_type() {
    refused(
        "bad-vr",
        &["fmi2GetReal", "value reference 9999", "no Real variable"],
        |i| Common::get_real(i, &[9999], &mut [0.0]).is_err(),
    );
    // seed is an Integer: its value reference is no Real's.
    refused(
        "bad-vr-type",
        &[
            "fmi2SetReal",
            &format!("value reference {}", vr("seed")),
            "no Real variable",
        ],
        |i| set_real(i, "seed", 3.0),
    );
}

#[test]
fn setting_an_output() {
    refused(
        "bad-output",
        &["fmi2SetReal", "pos_err_n_m is an output"],
        |i| set_real(i, "pos_err_n_m", 1.0),
    );
}

#[test]
fn fixed_parameter_after_initialization_but_tunable_is_fine() {
    let import = import();
    let mut inst = started(&import, "ok-tunable", 1);
    Common::set_real(&mut inst, &[vr("hal_m")], &[40.0]).expect("hal_m is tunable");
    inst.do_step(0.0, 0.01, true).expect("still stepping");
    refused(
        "bad-fixed",
        &[
            "fmi2SetInteger",
            "seed is a fixed parameter",
            "before fmi2ExitInitializationMode",
        ],
        |i| Common::set_integer(i, &[vr("seed")], &[2]).is_err(),
    );
    refused(
        "bad-tunable-range",
        &["fmi2SetReal", "hal_m = 0", "must be >= 0.01"],
        |i| set_real(i, "hal_m", 0.0),
    );
}

#[test]
fn step_size_not_positive_or_not_finite() {
    refused(
        "bad-h0",
        &["fmi2DoStep", "communicationStepSize = 0", "> 0"],
        |i| i.do_step(0.0, 0.0, true).is_err(),
    );
    refused(
        "bad-hneg",
        &["fmi2DoStep", "communicationStepSize = -0.01"],
        |i| i.do_step(0.0, -0.01, true).is_err(),
    );
    refused(
        "bad-hnan",
        &["fmi2DoStep", "communicationStepSize = NaN", "finite"],
        |i| i.do_step(0.0, f64::NAN, true).is_err(),
    );
}

#[test]
fn communication_point_not_the_previous_end() {
    refused(
        "bad-point",
        &[
            "fmi2DoStep",
            "currentCommunicationPoint = 0.5",
            "must equal the end of the previous step, 0.01",
        ],
        |i| {
            i.do_step(0.0, 0.01, true).unwrap();
            i.do_step(0.5, 0.01, true).is_err()
        },
    );
    // Going back in time is refused alike.
    refused("bad-point-back", &["currentCommunicationPoint = 0"], |i| {
        i.do_step(0.0, 0.1, true).unwrap();
        i.do_step(0.0, 0.1, true).is_err()
    });
}

#[test]
fn calls_in_the_wrong_state() {
    refused_before_init(
        "bad-state-step",
        &[
            "fmi2DoStep",
            "not allowed in state Instantiated",
            "StepComplete",
        ],
        |i| i.do_step(0.0, 0.01, true).is_err(),
    );
    refused_before_init(
        "bad-state-exit",
        &[
            "fmi2ExitInitializationMode",
            "not allowed in state Instantiated",
        ],
        |i| Common::exit_initialization_mode(i).is_err(),
    );
    refused(
        "bad-state-setup",
        &["fmi2SetupExperiment", "not allowed in state StepComplete"],
        |i| Common::setup_experiment(i, None, 0.0, None).is_err(),
    );
    // After an error only reading, restoring, reset and free remain.
    refused(
        "bad-state-after-error",
        &["fmi2DoStep", "not allowed in state Error"],
        |i| {
            assert!(i.do_step(0.0, -1.0, true).is_err());
            i.do_step(0.0, 0.01, true).is_err()
        },
    );
    refused(
        "bad-state-terminated",
        &["fmi2SetReal", "not allowed in state Terminated"],
        |i| {
            Common::terminate(i).unwrap();
            set_real(i, "hal_m", 20.0)
        },
    );
}

#[test]
fn step_past_stop_time_and_bad_experiment() {
    let import = import();
    let name = "bad-stop";
    let mut inst = import.instantiate_cs(name, false, false).unwrap();
    Common::setup_experiment(&mut inst, None, 0.0, Some(1.0)).unwrap();
    Common::enter_initialization_mode(&mut inst).unwrap();
    Common::exit_initialization_mode(&mut inst).unwrap();
    inst.do_step(0.0, 0.5, true).unwrap();
    assert!(inst.do_step(0.5, 0.6, true).is_err());
    assert_logged(name, &["fmi2DoStep", "after stopTime = 1"]);

    refused_before_init(
        "bad-experiment",
        &["fmi2SetupExperiment", "stopTime = -1", ">= startTime = 0"],
        |i| Common::setup_experiment(i, None, 0.0, Some(-1.0)).is_err(),
    );
}

/// The moving truth's pole rule is now the table's latitude range: at the bound itself a
/// turn initialises and steps.
#[test]
fn a_turn_at_the_latitude_bound_initialises() {
    let import = import();
    let mut i = import.instantiate_cs("turn-89", false, false).unwrap();
    Common::set_integer(&mut i, &[vr("truth_trajectory")], &[1]).unwrap();
    Common::set_real(&mut i, &[vr("latitude_deg")], &[89.0]).unwrap();
    Common::setup_experiment(&mut i, None, 0.0, None).unwrap();
    Common::enter_initialization_mode(&mut i).unwrap();
    Common::exit_initialization_mode(&mut i).unwrap();
    i.do_step(0.0, 1.0, true).unwrap();
}

#[test]
fn strings_debug_logging_and_status() {
    refused(
        "bad-string",
        &["fmi2GetString", "value reference 0", "no String variables"],
        |i| Common::get_string(i, &[0], &mut [CString::default()]).is_err(),
    );
    refused(
        "bad-set-string",
        &["fmi2SetString", "no String variables"],
        |i| Common::set_string(i, &[5], &[CString::new("x").unwrap()]).is_err(),
    );
    refused(
        "bad-category",
        &[
            "fmi2SetDebugLogging",
            "category \"logEverything\"",
            "must be one of",
        ],
        |i| Common::set_debug_logging(i, true, &["logEverything"]).is_err(),
    );
    refused(
        "bad-cancel",
        &["fmi2CancelStep", "nothing to cancel"],
        |i| i.cancel_step().is_err(),
    );
    refused(
        "bad-pending",
        &["fmi2GetStringStatus", "fmi2PendingStatus", "not supported"],
        |i| i.pending_status().is_err(),
    );
    // The status queries that exist answer.
    let import = import();
    let mut inst = started(&import, "ok-status", 1);
    inst.do_step(0.0, 0.25, true).unwrap();
    assert_eq!(inst.last_successful_time().unwrap(), 0.25);
    assert!(!inst.terminated().unwrap());
    assert!(Common::set_debug_logging(&mut inst, true, &["logEvents"]).is_ok());
}

// ---------------------------------------------------------------------------------------
// What the fmi crate cannot express: raw calls through the extracted binary.
// ---------------------------------------------------------------------------------------

fn raw_instantiate(
    name: &str,
    fmu_type: binding::fmi2Type,
    guid: &str,
    with_callbacks: bool,
) -> binding::fmi2Component {
    let import = import();
    let lib = import.binding("InsCoast").unwrap();
    let cb = callbacks();
    let cname = CString::new(name).unwrap();
    let cguid = CString::new(guid).unwrap();
    let functions: *const binding::fmi2CallbackFunctions =
        if with_callbacks { &*cb } else { null() };
    // SAFETY: valid C strings, callbacks NULL or valid.
    let c = unsafe {
        lib.fmi2Instantiate(
            cname.as_ptr(),
            fmu_type,
            cguid.as_ptr(),
            null(),
            functions,
            0,
            0,
        )
    };
    if !c.is_null() {
        unsafe { lib.fmi2FreeInstance(c) };
    }
    c
}

#[test]
fn instantiate_refuses_wrong_guid_model_exchange_and_missing_callbacks() {
    let cs = binding::fmi2Type_fmi2CoSimulation;
    let guid = model_description::guid();
    assert!(
        raw_instantiate(
            "bad-guid",
            cs,
            "{00000000-0000-0000-0000-000000000000}",
            true
        )
        .is_null()
    );
    assert_logged(
        "bad-guid",
        &[
            "fmi2Instantiate",
            "fmuGUID",
            "must equal this binary's GUID",
        ],
    );
    assert!(raw_instantiate("bad-me", binding::fmi2Type_fmi2ModelExchange, &guid, true).is_null());
    assert_logged(
        "bad-me",
        &[
            "fmi2Instantiate",
            "fmuType = fmi2ModelExchange",
            "Co-Simulation only",
        ],
    );
    assert!(raw_instantiate("  ", cs, &guid, true).is_null());
    assert_logged("  ", &["fmi2Instantiate", "instanceName", "non-blank"]);
    // A printf conversion in a logged value reaches the master as text: the FMU escapes it
    // (a `%n` passed through unescaped would make the master's vsnprintf write memory).
    assert!(raw_instantiate("bad-printf", cs, "%s%s%n%d", true).is_null());
    assert_logged("bad-printf", &["fmuGUID = \"%s%s%n%d\""]);
    // No callbacks, no logger: nothing to log to, but NULL and no crash.
    assert!(raw_instantiate("bad-nocb", cs, &guid, false).is_null());
    let import = import();
    let lib = import.binding("InsCoast").unwrap();
    let mut cb = callbacks();
    cb.logger = None;
    let name = CString::new("bad-nologger").unwrap();
    let g = CString::new(guid.clone()).unwrap();
    let c = unsafe { lib.fmi2Instantiate(name.as_ptr(), cs, g.as_ptr(), null(), &*cb, 0, 0) };
    assert!(c.is_null());
    // And the right call works.
    assert!(!raw_instantiate("ok-raw", cs, &guid, true).is_null());
}

#[test]
fn null_pointers_are_refused() {
    let import = import();
    let r = Raw::new(&import, "bad-null");
    r.start();
    let mut x = [0.0];
    let v = [vr("pos_err_h_m")];
    unsafe {
        assert_eq!(r.lib.fmi2GetReal(r.c, null(), 1, x.as_mut_ptr()), ERROR);
        assert_logged("bad-null", &["fmi2GetReal", "vr = NULL rejected"]);
        assert_eq!(r.lib.fmi2Reset(r.c), OK);
        r.start();
        assert_eq!(r.lib.fmi2GetReal(r.c, v.as_ptr(), 1, null_mut()), ERROR);
        assert_logged("bad-null", &["fmi2GetReal", "value = NULL rejected"]);
        assert_eq!(r.lib.fmi2Reset(r.c), OK);
        r.start();
        // nvr = 0 with NULL arrays is a valid empty request.
        assert_eq!(r.lib.fmi2GetReal(r.c, null(), 0, null_mut()), OK);
        assert_eq!(r.lib.fmi2SetFMUstate(r.c, null_mut()), ERROR);
        assert_logged("bad-null", &["fmi2SetFMUstate", "FMUstate rejected"]);
        assert_eq!(r.lib.fmi2Reset(r.c), OK);
        assert_eq!(r.lib.fmi2GetFMUstate(r.c, null_mut()), ERROR);
        assert_logged("bad-null", &["fmi2GetFMUstate", "FMUstate = NULL rejected"]);
        // A NULL component has no logger to report to, but must not crash either.
        assert_eq!(r.lib.fmi2DoStep(null_mut(), 0.0, 0.01, 1), ERROR);
        assert_eq!(
            r.lib.fmi2GetReal(null_mut(), v.as_ptr(), 1, x.as_mut_ptr()),
            ERROR
        );
        r.lib.fmi2FreeInstance(null_mut());
    }
}

#[test]
fn unsupported_functions_answer_with_a_reason() {
    let import = import();
    let r = Raw::new(&import, "bad-unsupported");
    r.start();
    let v = [vr("pos_err_h_m")];
    let order = [1];
    let mut x = [0.0];
    unsafe {
        assert_eq!(
            r.lib.fmi2GetDirectionalDerivative(
                r.c,
                v.as_ptr(),
                1,
                v.as_ptr(),
                1,
                x.as_ptr(),
                x.as_mut_ptr()
            ),
            ERROR
        );
        assert_logged(
            "bad-unsupported",
            &[
                "fmi2GetDirectionalDerivative",
                "providesDirectionalDerivative = false",
            ],
        );
        assert_eq!(r.lib.fmi2Reset(r.c), OK);
        r.start();
        let input = [vr("truth_fx_mps2")];
        assert_eq!(
            r.lib
                .fmi2SetRealInputDerivatives(r.c, input.as_ptr(), 1, order.as_ptr(), x.as_ptr()),
            ERROR
        );
        assert_logged(
            "bad-unsupported",
            &[
                "fmi2SetRealInputDerivatives",
                "canInterpolateInputs = false",
            ],
        );
        assert_eq!(r.lib.fmi2Reset(r.c), OK);
        r.start();
        assert_eq!(
            r.lib
                .fmi2GetRealOutputDerivatives(r.c, v.as_ptr(), 1, order.as_ptr(), x.as_mut_ptr()),
            ERROR
        );
        assert_logged(
            "bad-unsupported",
            &[
                "fmi2GetRealOutputDerivatives",
                "maxOutputDerivativeOrder = 0",
            ],
        );
        assert_eq!(r.lib.fmi2Reset(r.c), OK);
        r.start();
        let mut n = 0;
        assert_eq!(
            r.lib
                .fmi2GetIntegerStatus(r.c, binding::fmi2StatusKind_fmi2DoStepStatus, &mut n),
            ERROR
        );
        assert_logged(
            "bad-unsupported",
            &["fmi2GetIntegerStatus", "no integer status"],
        );
    }
}

#[test]
fn serialize_with_the_wrong_size_is_refused() {
    let import = import();
    let r = Raw::new(&import, "bad-size");
    r.start();
    unsafe {
        let mut state: binding::fmi2FMUstate = null_mut();
        assert_eq!(r.lib.fmi2GetFMUstate(r.c, &mut state), OK);
        let mut size = 0usize;
        assert_eq!(r.lib.fmi2SerializedFMUstateSize(r.c, state, &mut size), OK);
        let mut buf = vec![0 as binding::fmi2Byte; size];
        assert_eq!(
            r.lib
                .fmi2SerializeFMUstate(r.c, state, buf.as_mut_ptr(), size - 1),
            ERROR
        );
        assert_logged(
            "bad-size",
            &[
                "fmi2SerializeFMUstate",
                &format!("size = {}", size - 1),
                &size.to_string(),
            ],
        );
        // FMU states can still be freed in the error state, and freeing NULL is a no-op.
        assert_eq!(r.lib.fmi2FreeFMUstate(r.c, &mut state), OK);
        assert!(state.is_null());
        assert_eq!(r.lib.fmi2FreeFMUstate(r.c, &mut state), OK);
    }
}
