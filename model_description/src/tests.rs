//! The table against its own rules: unique names and references, ranges, units, order.

use super::*;
use std::collections::HashSet;

#[test]
fn names_and_value_references_are_unique() {
    let names: HashSet<_> = VARIABLES.iter().map(|v| v.name).collect();
    assert_eq!(names.len(), VARIABLES.len());
    let vrs: HashSet<_> = VARIABLES
        .iter()
        .map(|v| (v.kind as u8, v.value_reference))
        .collect();
    assert_eq!(vrs.len(), VARIABLES.len());
}

#[test]
fn start_values_pass_their_own_range() {
    for v in VARIABLES {
        if let Some(s) = v.start {
            v.check(s).unwrap_or_else(|e| panic!("{e}"));
        }
    }
    Parameters::default().validate().unwrap();
}

#[test]
fn every_unit_is_declared() {
    for v in VARIABLES {
        assert!(
            v.unit.is_empty() || UNITS.iter().any(|u| u.0 == v.unit),
            "{} uses undeclared unit {}",
            v.name,
            v.unit
        );
    }
}

#[test]
fn output_values_follow_the_table_order() {
    let o = Outputs {
        pos_err_e_m: 2.5,
        hal_exceeded: true,
        ..Outputs::default()
    };
    let rows: Vec<_> = VARIABLES
        .iter()
        .filter(|v| v.causality == Causality::Output)
        .collect();
    assert_eq!(rows.len(), OUTPUT_COUNT);
    for (v, x) in rows.iter().zip(o.values()) {
        assert_eq!(o.get(v.name), Some(x), "{}", v.name);
    }
}

/// FMI reads a declared `min`/`max` as inclusive, so a bound the check treats as
/// exclusive would let the XML promise a value the FMU refuses.
#[test]
fn declared_bounds_are_inclusive_and_the_bounds_themselves_are_accepted() {
    for v in VARIABLES {
        for b in [v.min, v.max] {
            assert!(
                !matches!(b, Bound::Exclusive(_)),
                "{}: exclusive bound {b:?} cannot be declared in modelDescription.xml",
                v.name
            );
            if let Bound::Inclusive(x) = b {
                let value = match v.kind {
                    Kind::Real => Value::Real(x),
                    Kind::Integer => Value::Integer(x as i32),
                    Kind::Boolean => continue,
                };
                v.check(value).unwrap_or_else(|e| panic!("{e}"));
            }
        }
    }
}

/// Every Real parameter and input is bounded on both sides, so no accepted value can
/// be large enough to overflow the model; Integer rows are bounded by their type and
/// the ones without a declared max (seed, run_index) only key random streams.
#[test]
fn every_real_parameter_and_input_has_finite_declared_bounds() {
    for v in VARIABLES
        .iter()
        .filter(|v| v.causality != Causality::Output)
    {
        match v.kind {
            Kind::Real => assert!(
                v.min.value().is_some_and(f64::is_finite)
                    && v.max.value().is_some_and(f64::is_finite),
                "{} has no finite declared min and max",
                v.name
            ),
            Kind::Integer if v.max.value().is_none() => {
                assert!(["seed", "run_index"].contains(&v.name), "{}", v.name)
            }
            _ => {}
        }
    }
}

#[test]
fn the_likely_culprit_is_the_parameter_nearest_its_bound() {
    let mut p = Parameters::default();
    assert_eq!(p.likely_culprit(), None);
    p.gyro_white_dps = 1.0; // 10 % of the way to its max of 10
    p.init_pos_sigma_m = 900.0; // 90 % of the way to 1000
    assert_eq!(
        p.likely_culprit().as_deref(),
        Some("init_pos_sigma_m = 900")
    );
    p.latitude_deg = -89.0; // all the way to its min
    assert_eq!(p.likely_culprit().as_deref(), Some("latitude_deg = -89"));
}

#[test]
fn bad_values_are_named() {
    let mut p = Parameters::default();
    let e = p.set("gyro_gm_tau_s", Value::Real(0.0)).expect_err("tau 0");
    assert_eq!(e.variable, "gyro_gm_tau_s");
    assert!(e.rule.contains(">= 0.001"), "{e}");
    assert!(p.set("init_pos_sigma_m", Value::Real(-1.0)).is_err());
    assert!(p.set("latitude_deg", Value::Real(91.0)).is_err());
    assert!(p.set("imu_rate_hz", Value::Real(f64::NAN)).is_err());
    assert!(p.set("accel_white_g", Value::Real(f64::INFINITY)).is_err());
    assert!(p.set("no_such", Value::Real(1.0)).is_err());
    p.set("gyro_gm_tau_s", Value::Real(f64::INFINITY)).unwrap();
    assert!(p.gyro_gm_tau_s.is_infinite());
    p.set("seed", Value::Integer(7)).unwrap();
    assert_eq!(p.seed, 7);
    assert!(p.set("seed", Value::Real(7.0)).is_err());
}

#[test]
fn the_study_sigmas_are_the_tables_nonzero_real_parameters_and_zero_is_allowed() {
    let mut p = Parameters::default();
    for name in STUDY_SIGMAS {
        let v = by_name(name).unwrap_or_else(|| panic!("{name} is not in the table"));
        assert_eq!(v.causality, Causality::Parameter, "{name}");
        match p.get(name) {
            Some(Value::Real(x)) => assert!(x > 0.0, "{name} = {x}: the study's default is set"),
            other => panic!("{name}: {other:?}"),
        }
        p.set(name, Value::Real(0.0))
            .unwrap_or_else(|e| panic!("zero turns {name} off: {e}"));
    }
}
