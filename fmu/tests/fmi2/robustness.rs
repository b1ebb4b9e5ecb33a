//! Hostile and careless use of the packaged FMU, one test per case found when it was tried
//! that way: values that overflow the model, degenerate time constants, the pole, coasts
//! past the covariance companion's horizon, unbounded steps, status queries in the error
//! state, the declared minima, and times too large to advance. Each is refused with a
//! message naming the variable, the value and the rule, or runs to finite outputs.

use std::time::Instant;

use crate::common::*;
use fmi::fmi2::binding;
use model_description::{Bound, by_name};

fn set_real(r: &Raw, name: &str, x: f64) -> binding::fmi2Status {
    // SAFETY: a live component; one value and one reference.
    unsafe { r.lib.fmi2SetReal(r.c, &vr(name), 1, &x) }
}

fn set_int(r: &Raw, name: &str, x: i32) -> binding::fmi2Status {
    // SAFETY: as above.
    unsafe { r.lib.fmi2SetInteger(r.c, &vr(name), 1, &x) }
}

fn set_bool(r: &Raw, name: &str, x: bool) -> binding::fmi2Status {
    let v = i32::from(x);
    // SAFETY: as above.
    unsafe { r.lib.fmi2SetBoolean(r.c, &vr(name), 1, &v) }
}

fn get_real(r: &Raw, name: &str) -> f64 {
    let mut x = f64::NAN;
    // SAFETY: as above.
    let s = unsafe { r.lib.fmi2GetReal(r.c, &vr(name), 1, &mut x) };
    assert_eq!(s, OK, "fmi2GetReal {name}");
    x
}

fn step(r: &Raw, t: f64, h: f64) -> binding::fmi2Status {
    // SAFETY: a live component.
    unsafe { r.lib.fmi2DoStep(r.c, t, h, 1) }
}

fn setup(r: &Raw, start: f64) {
    // SAFETY: a live component.
    unsafe {
        assert_eq!(r.lib.fmi2SetupExperiment(r.c, 0, 0.0, start, 0, 0.0), OK);
        assert_eq!(r.lib.fmi2EnterInitializationMode(r.c), OK);
        assert_eq!(r.lib.fmi2ExitInitializationMode(r.c), OK);
    }
}

/// Steps `n` steps of `h` from 0 and returns the horizontal error at the end (m).
fn horizontal_after(r: &Raw, n: usize, h: f64) -> f64 {
    let mut t = 0.0;
    for _ in 0..n {
        assert_eq!(step(r, t, h), OK);
        t += h;
    }
    get_real(r, "pos_err_h_m")
}

fn refused_at_set(name: &str, var: &str, x: f64, parts: &[&str]) {
    let import = import();
    let r = Raw::new(&import, name);
    assert_eq!(set_real(&r, var, x), ERROR, "{var} = {x} was accepted");
    assert_logged(name, parts);
}

#[test]
fn gyro_white_noise_of_1e300_is_refused_when_set() {
    refused_at_set(
        "white-1e300",
        "gyro_white_dps",
        1e300,
        &["fmi2SetReal", "gyro_white_dps = 1e300", "must be <= 10"],
    );
}

#[test]
fn gyro_bias_of_1e300_is_refused_when_set() {
    refused_at_set(
        "bias-1e300",
        "gyro_bias_x_dps",
        1e300,
        &["gyro_bias_x_dps = 1e300", "must be <= 100"],
    );
}

#[test]
fn a_degenerate_tau_is_refused_and_tau_at_its_bound_gives_a_probability() {
    refused_at_set(
        "tau-1e-300",
        "gyro_gm_tau_s",
        1e-300,
        &["gyro_gm_tau_s = 1e-300", "must be >= 0.001"],
    );
    let import = import();
    let r = Raw::new(&import, "tau-min");
    assert_eq!(set_real(&r, "gyro_gm_tau_s", 0.001), OK);
    assert_eq!(set_real(&r, "accel_gm_tau_s", 0.001), OK);
    setup(&r, 0.0);
    horizontal_after(&r, 20, 1.0);
    let p = get_real(&r, "p_hal_exceeded");
    let s = get_real(&r, "sigma_h_m");
    assert!((0.0..=1.0).contains(&p), "p_hal_exceeded = {p}");
    assert!(s.is_finite() && s > 0.0, "sigma_h_m = {s}");
}

/// Near a pole the NED longitude rate (1/cos φ) distorted the error: latitudes beyond
/// ±89° are refused, and at 89° the 20 s error (dominated by g × tilt, and g differs by
/// 0.5 % between equator and pole) is within 2 % of the equator's and the study site's.
#[test]
fn latitudes_beyond_89_degrees_are_refused_and_89_agrees_with_the_equator() {
    for lat in [89.9999, 90.0, -90.0, 89.5] {
        refused_at_set(
            &format!("lat-{lat}"),
            "latitude_deg",
            lat,
            &["latitude_deg", "must be", "89"],
        );
    }
    let import = import();
    let h: Vec<f64> = [0.0, 48.08, 89.0, -89.0]
        .iter()
        .map(|&lat| {
            let r = Raw::new(&import, &format!("lat-ok-{lat}"));
            assert_eq!(set_real(&r, "latitude_deg", lat), OK);
            setup(&r, 0.0);
            horizontal_after(&r, 20, 1.0)
        })
        .collect();
    for (i, x) in h.iter().enumerate() {
        assert!(
            (x / h[0] - 1.0).abs() < 0.02,
            "horizontal error at 20 s: {h:?} (case {i})"
        );
    }
}

#[test]
fn a_55_hour_step_is_refused_as_unbounded_work() {
    let import = import();
    let r = Raw::new(&import, "step-55h");
    setup(&r, 0.0);
    let t0 = Instant::now();
    assert_eq!(step(&r, 0.0, 197_500.0), ERROR);
    assert!(t0.elapsed().as_secs_f64() < 2.0, "the refusal took work");
    assert_logged(
        "step-55h",
        &[
            "communicationStepSize = 197500",
            "19750000 IMU samples",
            "split it",
        ],
    );
}

/// At 1 Hz a 24 h coast is cheap: the companion stays finite up to its horizon, and a step
/// past it is refused naming coast_time_s and the horizon (the companion overflowed near
/// 55 h before, reporting σ = 0 and p = NaN with fmi2OK).
#[test]
fn the_companion_is_finite_up_to_its_horizon_and_refuses_beyond() {
    let import = import();
    let r = Raw::new(&import, "horizon");
    assert_eq!(set_real(&r, "imu_rate_hz", 1.0), OK);
    setup(&r, 0.0);
    let mut last_sigma = 0.0;
    for k in 0..24 {
        assert_eq!(step(&r, k as f64 * 3600.0, 3600.0), OK, "hour {k}");
        let s_h = get_real(&r, "sigma_h_m");
        let s_v = get_real(&r, "sigma_v_m");
        let p = get_real(&r, "p_hal_exceeded");
        assert!(s_h.is_finite() && s_h > 0.0, "hour {k}: sigma_h_m = {s_h}");
        assert!(
            s_v.is_finite() && s_v > last_sigma,
            "hour {k}: sigma_v_m = {s_v}"
        );
        assert!((0.0..=1.0).contains(&p), "hour {k}: p = {p}");
        last_sigma = s_v;
    }
    assert_eq!(step(&r, 86_400.0, 1.0), ERROR);
    assert_logged(
        "horizon",
        &["fmi2DoStep", "coast_time_s = 86401", "horizon"],
    );
}

#[test]
fn overflowing_inputs_and_unbounded_parameters_are_refused() {
    let import = import();
    let r = Raw::new(&import, "fx-1e308");
    assert_eq!(set_bool(&r, "truth_from_inputs", true), OK);
    assert_eq!(set_real(&r, "truth_fx_mps2", 1e308), ERROR);
    assert_logged("fx-1e308", &["truth_fx_mps2 = 1e308", "must be <= 1000"]);
    refused_at_set(
        "pos-1e100",
        "init_pos_sigma_m",
        1e100,
        &["init_pos_sigma_m = 1e100", "must be <= 1000"],
    );
    for (i, x) in [1e9, 1e10, 1e11].into_iter().enumerate() {
        for v in model_description::VARIABLES.iter().filter(|v| {
            v.kind == model_description::Kind::Real
                && v.causality != model_description::Causality::Output
        }) {
            let name = format!("big-{i}-{}", v.name);
            let r = Raw::new(&import, &name);
            if v.causality == model_description::Causality::Input {
                assert_eq!(set_bool(&r, "truth_from_inputs", true), OK);
            }
            assert_eq!(set_real(&r, v.name, x), ERROR, "{} = {x} accepted", v.name);
            assert_logged(&name, &[v.name, "must be <="]);
        }
    }
}

#[test]
fn a_serialized_state_reads_back_bit_for_bit() {
    let import = import();
    let r = Raw::new(&import, "blob");
    setup(&r, 0.0);
    assert_eq!(step(&r, 0.0, 0.5), OK);
    let blob = |r: &Raw, s: binding::fmi2FMUstate| -> Vec<u8> {
        let mut n = 0usize;
        // SAFETY: a live component and a state of it; `buf` holds `n` bytes.
        unsafe {
            assert_eq!(r.lib.fmi2SerializedFMUstateSize(r.c, s, &mut n), OK);
            let mut buf = vec![0u8; n];
            assert_eq!(
                r.lib
                    .fmi2SerializeFMUstate(r.c, s, buf.as_mut_ptr().cast(), n),
                OK
            );
            buf
        }
    };
    let mut s = std::ptr::null_mut();
    // SAFETY: as above.
    unsafe {
        assert_eq!(r.lib.fmi2GetFMUstate(r.c, &mut s), OK);
        let a = blob(&r, s);
        let mut back = std::ptr::null_mut();
        assert_eq!(
            r.lib
                .fmi2DeSerializeFMUstate(r.c, a.as_ptr().cast(), a.len(), &mut back),
            OK
        );
        assert_eq!(blob(&r, back), a);
        assert_eq!(r.lib.fmi2FreeFMUstate(r.c, &mut s), OK);
        assert_eq!(r.lib.fmi2FreeFMUstate(r.c, &mut back), OK);
    }
}

#[test]
fn steps_that_would_never_end_are_refused_at_once() {
    let import = import();
    let t0 = Instant::now();
    for (name, start, t, h) in [
        ("huge-h", 0.0, 0.0, 1e300),
        ("huge-span", -1e308, -1e308, 1e308),
        ("1e6-s", 0.0, 0.0, 1e6),
    ] {
        let r = Raw::new(&import, name);
        setup(&r, start);
        assert_eq!(step(&r, t, h), ERROR, "{name}");
        assert_logged(name, &["fmi2DoStep", "IMU samples", "split it"]);
    }
    assert!(
        t0.elapsed().as_secs_f64() < 5.0,
        "refusals took {:?}",
        t0.elapsed()
    );
}

#[test]
fn status_queries_are_refused_after_a_failed_step() {
    let import = import();
    let r = Raw::new(&import, "status-after-error");
    setup(&r, 0.0);
    assert_eq!(
        step(&r, 5.0, 0.1),
        ERROR,
        "non-contiguous communication point"
    );
    let mut s = 0;
    let mut t = 0.0;
    let mut b = 0;
    // SAFETY: a live component; writable outputs.
    unsafe {
        assert_eq!(
            r.lib
                .fmi2GetStatus(r.c, binding::fmi2StatusKind_fmi2DoStepStatus, &mut s),
            ERROR
        );
        assert_logged("status-after-error", &["fmi2GetStatus", "state Error"]);
        assert_eq!(
            r.lib
                .fmi2GetRealStatus(r.c, binding::fmi2StatusKind_fmi2LastSuccessfulTime, &mut t),
            ERROR
        );
        assert_logged("status-after-error", &["fmi2GetRealStatus", "state Error"]);
        assert_eq!(
            r.lib
                .fmi2GetBooleanStatus(r.c, binding::fmi2StatusKind_fmi2Terminated, &mut b),
            ERROR
        );
        assert_logged(
            "status-after-error",
            &["fmi2GetBooleanStatus", "state Error"],
        );
    }
}

/// FMI reads a declared min as inclusive: each variable that must be positive declares a
/// positive minimum, and the FMU accepts that very value.
#[test]
fn the_declared_minimum_is_accepted() {
    let import = import();
    let xml = model_description::model_description_xml();
    for name in [
        "imu_rate_hz",
        "gyro_gm_tau_s",
        "accel_gm_tau_s",
        "hal_m",
        "val_m",
    ] {
        let Bound::Inclusive(min) = by_name(name).unwrap().min else {
            panic!("{name} has no inclusive declared minimum");
        };
        assert!(min > 0.0, "{name}: min = {min}");
        let line = xml
            .lines()
            .skip_while(|l| !l.contains(&format!("name=\"{name}\"")))
            .find(|l| l.contains("<Real"))
            .unwrap();
        assert!(line.contains("min=\""), "{name}: {line}");
        let r = Raw::new(&import, &format!("min-{name}"));
        assert_eq!(set_real(&r, name, min), OK, "{name} = {min} refused");
        setup(&r, 0.0);
        assert_eq!(step(&r, 0.0, 1.0), OK, "{name} = {min}: a step");
    }
}

#[test]
fn a_step_that_cannot_advance_time_is_refused() {
    let import = import();
    let r = Raw::new(&import, "t-1e15");
    setup(&r, 1e15);
    assert_eq!(step(&r, 1e15, 0.01), ERROR);
    assert_logged(
        "t-1e15",
        &["communicationStepSize = 0.01", "time resolution"],
    );
    // Large times are fine where the step is representable.
    let r = Raw::new(&import, "t-1e9");
    setup(&r, 1e9);
    assert_eq!(step(&r, 1e9, 0.01), OK);
}

#[test]
fn integer_parameters_at_their_extremes_are_harmless() {
    let import = import();
    for (i, (seed, run)) in [(i32::MAX, i32::MAX), (0, 0)].into_iter().enumerate() {
        let r = Raw::new(&import, &format!("ints-{i}"));
        assert_eq!(set_int(&r, "seed", seed), OK);
        assert_eq!(set_int(&r, "run_index", run), OK);
        setup(&r, 0.0);
        let h = horizontal_after(&r, 4, 5.0);
        assert!(h.is_finite() && h > 0.0, "{h}");
    }
}
