//! Property test over the whole accepted parameter box: every parameter drawn from its
//! declared range (the bounds themselves, the start value, or anywhere between), run
//! through the FMU's step path, the library's `Simulation` and the CLI's campaign path.
//! The property: no panic; every read the FMU answers fmi2OK has finite outputs and a
//! probability in [0, 1]; a step that cannot be represented is refused with fmi2Error (by
//! fmi2DoStep, or by the first fmi2GetReal after it, where the outputs are derived) and a
//! message naming the variable and a rule; a campaign either has finite statistics or is
//! refused with a message. Coasts are a few thousand IMU samples, and one case in eight is
//! a slow IMU coasting up to the companion's 24 h horizon.
//!
//! `PROPTEST_CASES` sets the number of cases (default 32), `PROPTEST_RNG_SEED` the seed of
//! the draw (default fixed, so every run of the test command checks the same cases).

use std::sync::{Arc, Mutex};

use inscoast::campaign::{CampaignSpec, Scenario, run_campaign, scenario_config};
use inscoast::sim::Simulation;
use inscoast_fmu::instance::FMI2_CO_SIMULATION;
use inscoast_fmu::{Instance, Logger, Status};
use model_description::{Bound, Causality, Kind, Parameters, VARIABLES, Value, Variable};
use proptest::prelude::*;

#[derive(Default)]
struct Collect(Mutex<Vec<String>>);

impl Logger for Collect {
    fn log(&self, _status: Status, _category: &str, message: &str) {
        self.0.lock().unwrap().push(message.to_string());
    }
}

/// A value of a bounded Real row: its min, its max, its start, or uniform in between.
fn real_in(v: &'static Variable) -> BoxedStrategy<f64> {
    let (Some(lo), Some(hi)) = (v.min.value(), v.max.value()) else {
        panic!("{} has no declared bounds", v.name);
    };
    let Some(Value::Real(start)) = v.start else {
        panic!("{} has no start", v.name)
    };
    prop_oneof![
        1 => Just(lo),
        1 => Just(hi),
        1 => Just(start),
        3 => lo..=hi,
    ]
    .boxed()
}

fn int_in(v: &'static Variable) -> BoxedStrategy<i32> {
    let lo = v.min.value().map_or(i32::MIN, |x| x as i32);
    let hi = match v.max {
        Bound::Inclusive(x) => x as i32,
        _ => i32::MAX,
    };
    prop_oneof![Just(lo), Just(hi), lo..=hi].boxed()
}

/// One value per row of causality `c`, in table order, each drawn from its declared box.
fn values_of(c: Causality) -> impl Strategy<Value = Vec<Value>> {
    let rows: Vec<BoxedStrategy<Value>> = rows(c)
        .map(|v| match v.kind {
            Kind::Real => real_in(v).prop_map(Value::Real).boxed(),
            Kind::Integer => int_in(v).prop_map(Value::Integer).boxed(),
            Kind::Boolean => any::<bool>().prop_map(Value::Boolean).boxed(),
        })
        .collect();
    rows
}

/// One value per parameter row, in table order.
fn parameters() -> impl Strategy<Value = Vec<Value>> {
    values_of(Causality::Parameter)
}

/// The inputs, held for the whole coast (used when the truth comes from them).
fn inputs() -> impl Strategy<Value = Vec<Value>> {
    values_of(Causality::Input)
}

fn rows(c: Causality) -> impl Iterator<Item = &'static Variable> {
    VARIABLES.iter().filter(move |v| v.causality == c)
}

fn set(inst: &mut Instance, v: &Variable, x: Value) -> Status {
    match x {
        Value::Real(x) => inst.set_real(&[v.value_reference], &[x]),
        Value::Integer(i) => inst.set_integer(&[v.value_reference], &[i]),
        Value::Boolean(b) => inst.set_boolean(&[v.value_reference], &[i32::from(b)]),
    }
}

/// Coast length (s) and communication steps for a case.
fn coast(p: &Parameters, long: bool) -> (f64, usize) {
    if long {
        (inscoast::covariance::HORIZON_S, 6)
    } else {
        ((2000.0 / p.imu_rate_hz).min(20.0), 5)
    }
}

/// A step or read the FMU refused: `fmi2Error`, and a last log line that starts with `prefix`
/// and says what was rejected.
fn refused(status: Status, log: &Collect, prefix: &str) -> Result<(), TestCaseError> {
    prop_assert_eq!(status, Status::Error);
    let msg = log.0.lock().unwrap().last().cloned().unwrap_or_default();
    prop_assert!(
        msg.starts_with(prefix) && msg.contains("rejected"),
        "unclear refusal: {}",
        msg
    );
    Ok(())
}

fn check_case(values: &[Value], input_values: &[Value], long: bool) -> Result<(), TestCaseError> {
    let mut p = Parameters::default();
    for (v, &x) in rows(Causality::Parameter).zip(values) {
        p.set(v.name, x)
            .map_err(|e| TestCaseError::fail(format!("the strategy left the box: {e}")))?;
    }
    if long {
        // A slow IMU (1 to 2 Hz), so that a 24 h coast stays cheap.
        p.imu_rate_hz = p.imu_rate_hz.min(1.0 + (p.imu_rate_hz % 1.0));
    }
    let (duration_s, steps) = coast(&p, long);
    let h = duration_s / steps as f64;

    // The FMU's step path.
    let log = Arc::new(Collect::default());
    let guid = model_description::guid();
    let mut inst = Instance::instantiate(
        Some("box"),
        FMI2_CO_SIMULATION,
        Some(&guid),
        log.clone(),
        false,
    )
    .unwrap();
    for (v, &x) in rows(Causality::Parameter).zip(values) {
        prop_assert_eq!(set(&mut inst, v, x), Status::Ok, "{} = {}", v.name, x);
    }
    inst.set_real(
        &[model_description::by_name("imu_rate_hz")
            .unwrap()
            .value_reference],
        &[p.imu_rate_hz],
    );
    for (v, &x) in rows(Causality::Input).zip(input_values) {
        prop_assert_eq!(set(&mut inst, v, x), Status::Ok, "{} = {}", v.name, x);
    }
    prop_assert_eq!(inst.setup_experiment(0.0, None), Status::Ok);
    prop_assert_eq!(inst.enter_initialization_mode(), Status::Ok);
    let init = inst.exit_initialization_mode();
    let real_outputs: Vec<u32> = rows(Causality::Output)
        .filter(|v| v.kind == Kind::Real)
        .map(|v| v.value_reference)
        .collect();
    let p_vr = model_description::by_name("p_hal_exceeded")
        .unwrap()
        .value_reference;
    let mut fmu_failed_at = None;
    if init == Status::Ok {
        for k in 0..steps {
            let s = inst.do_step(k as f64 * h, h);
            if s != Status::Ok {
                refused(s, &log, "fmi2DoStep: ")?;
                fmu_failed_at = Some(k);
                break;
            }
            let mut out = vec![0.0; real_outputs.len()];
            // The outputs are derived and checked on the first read after a step.
            let read = inst.get_real(&real_outputs, &mut out);
            if read != Status::Ok {
                refused(read, &log, "fmi2GetReal: output ")?;
                fmu_failed_at = Some(k);
                break;
            }
            prop_assert!(
                out.iter().all(|x| x.is_finite()),
                "non-finite output with fmi2OK: {:?}",
                out
            );
            let mut prob = [0.0];
            inst.get_real(&[p_vr], &mut prob);
            prop_assert!(
                (0.0..=1.0).contains(&prob[0]),
                "p_hal_exceeded = {}",
                prob[0]
            );
        }
    } else {
        let msg = log.0.lock().unwrap().last().cloned().unwrap_or_default();
        prop_assert!(msg.contains("rejected"), "unclear refusal: {}", msg);
    }

    // The library's Simulation: the FMU's outputs are its outputs, so wherever they are not
    // finite the FMU must have refused that step.
    if let Ok(mut sim) = Simulation::new(&p) {
        let mut i = model_description::Inputs::default();
        for (v, &x) in rows(Causality::Input).zip(input_values) {
            i.set(v.name, x).unwrap();
        }
        sim.set_inputs(&i);
        for k in 0..steps {
            if sim.advance_to((k + 1) as f64 * h).is_err() {
                prop_assert!(
                    fmu_failed_at.is_some_and(|f| f <= k),
                    "library refused step {} the FMU took",
                    k
                );
                break;
            }
            let o = sim.outputs();
            let finite = o
                .values()
                .iter()
                .all(|v| !matches!(v, Value::Real(x) if !x.is_finite()))
                && (0.0..=1.0).contains(&o.p_hal_exceeded);
            if !finite {
                prop_assert_eq!(
                    fmu_failed_at,
                    Some(k),
                    "NaN in the library at step {} that the FMU did not refuse",
                    k
                );
                break;
            }
        }
    }

    // The CLI's campaign path: the same calls `inscoast campaign` makes.
    let scenario = Scenario::new("all", "all", inscoast::SourceSet::ALL);
    if let Ok(cfg) = scenario_config(&p, &scenario) {
        let mut spec = CampaignSpec::new(4, duration_s);
        spec.output_interval_s = h;
        spec.horizontal_limits_m = vec![15.3];
        spec.vertical_limits_m = vec![5.3];
        match run_campaign(&cfg, &spec, &|_| {}) {
            Ok(stats) => {
                for t in &stats.series {
                    for m in &t.moments {
                        prop_assert!(m.mean.is_finite() && m.m2.is_finite() && m.max.is_finite());
                    }
                    prop_assert!(t.horizontal_quantile_m(0.5).is_finite());
                }
            }
            Err(e) => prop_assert!(e.to_string().contains("rejected"), "{}", e),
        }
    }
    Ok(())
}

/// The default seed of the drawn cases (its 32 cases take about 12 s on this 2-core machine;
/// a draw with several long coasts on a moving truth, whose companion discretises each
/// 1 s interval anew, can take minutes).
const SEED: u64 = 2;

proptest! {
    #![proptest_config(ProptestConfig {
        cases: std::env::var("PROPTEST_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(32),
        failure_persistence: None,
        // A fixed seed, so that the test command checks the same cases (and takes the same
        // time) on every machine; `PROPTEST_RNG_SEED=N` draws another set.
        rng_seed: proptest::test_runner::RngSeed::Fixed(
            std::env::var("PROPTEST_RNG_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(SEED),
        ),
        ..ProptestConfig::default()
    })]

    #[test]
    fn every_accepted_parameter_set_gives_finite_outputs_or_a_clear_error(
        values in parameters(),
        input_values in inputs(),
        long in proptest::bool::weighted(0.125),
    ) {
        check_case(&values, &input_values, long)?;
    }
}
