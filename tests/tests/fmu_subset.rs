//! The shipped binary: the packaged
//! `target/fmu/InsCoast.fmu`, loaded through the `fmi` crate, gives bit for bit the
//! library's numbers, and a subset of the growth-law and normality checks passes on its
//! outputs. Needs the FMU: `cargo xtask fmu` builds it (and `cargo xtask test` does so first);
//! `INSCOAST_FMU` may point elsewhere.
//!
//! α: ALPHA_FMU = 1e-4, in four equal parts: two growth-exponent regressions, the
//! Jarque–Bera tests (Bonferroni over three axes × two forms, plain and Urzúa), the
//! horizontal-magnitude rejection (a power shortfall).

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common};
use fmi::traits::FmiImport;
use inscoast::sim::Simulation;
use inscoast::stats::{fit_line, jarque_bera};
use inscoast::{Parameters, Value};
use inscoast_verification::{ALPHA_FMU, Verdict};
use model_description::Kind;

const PART: f64 = ALPHA_FMU / 4.0;

/// The packaged FMU (where [`inscoast_fmu::packaged_fmu_path`] finds it), unzipped by the
/// `fmi` crate; refuses a package older than the variable table.
fn import() -> Fmi2Import {
    let path = inscoast_fmu::packaged_fmu_path().unwrap_or_else(|e| panic!("{e}"));
    let import: Fmi2Import = fmi::import::from_path(&path)
        .unwrap_or_else(|e| panic!("the fmi crate cannot import {}: {e}", path.display()));
    assert_eq!(
        import.model_description().guid,
        model_description::guid(),
        "{} is stale (its GUID is not the table's): run `cargo xtask fmu`",
        path.display()
    );
    import
}

/// The study's parameters with only the magnitudes named in `keep` left non-zero.
fn only(keep: &[&str]) -> Parameters {
    let mut p = Parameters::default();
    // The FMU has no source mask; a zero σ is an inactive source.
    for name in model_description::STUDY_SIGMAS {
        if !keep.contains(&name) {
            p.set(name, Value::Real(0.0)).expect("zero is valid");
        }
    }
    p
}

/// Runs the FMU with parameters `p` (every parameter set as a start value), communication
/// step 1 s, and returns the N/E/D position error at each of `times_s` (whole seconds).
fn fmu_run(import: &Fmi2Import, p: &Parameters, times_s: &[f64]) -> Vec<[f64; 3]> {
    let mut inst = import
        .instantiate_cs("verification", false, false)
        .expect("fmi2Instantiate");
    let t_end = *times_s.last().expect("times");
    Common::setup_experiment(&mut inst, None, 0.0, Some(t_end)).expect("fmi2SetupExperiment");
    for var in model_description::VARIABLES
        .iter()
        .filter(|v| v.causality == model_description::Causality::Parameter)
    {
        let vr = [var.value_reference];
        match (var.kind, p.get(var.name).expect("parameter")) {
            (Kind::Real, Value::Real(x)) => Common::set_real(&mut inst, &vr, &[x]).map(|_| ()),
            (Kind::Integer, Value::Integer(i)) => {
                Common::set_integer(&mut inst, &vr, &[i]).map(|_| ())
            }
            (Kind::Boolean, Value::Boolean(b)) => {
                Common::set_boolean(&mut inst, &vr, &[i32::from(b)]).map(|_| ())
            }
            _ => unreachable!("table and struct agree"),
        }
        .unwrap_or_else(|e| panic!("setting {} failed: {e}", var.name));
    }
    Common::enter_initialization_mode(&mut inst).expect("fmi2EnterInitializationMode");
    Common::exit_initialization_mode(&mut inst).expect("fmi2ExitInitializationMode");
    let vr = |n: &str| {
        model_description::by_name(n)
            .expect("output")
            .value_reference
    };
    let outs = [vr("pos_err_n_m"), vr("pos_err_e_m"), vr("pos_err_d_m")];
    let mut t = 0.0;
    let mut rows = Vec::with_capacity(times_s.len());
    for &target in times_s {
        while t < target - 1e-9 {
            inst.do_step(t, 1.0, true)
                .unwrap_or_else(|e| panic!("fmi2DoStep at {t} s: {e}"));
            t += 1.0;
        }
        let mut v = [0.0; 3];
        Common::get_real(&mut inst, &outs, &mut v).expect("fmi2GetReal");
        rows.push(v);
    }
    Common::terminate(&mut inst).expect("fmi2Terminate");
    rows
}

/// The library's numbers for the same parameters, through the same stepped wrapper.
fn library_run(p: &Parameters, times_s: &[f64]) -> Vec<[f64; 3]> {
    let mut sim = Simulation::new(p).expect("valid parameters");
    times_s
        .iter()
        .map(|&t| {
            sim.advance_to(t)
                .unwrap_or_else(|e| panic!("advance_to({t}): {e:?}"));
            let o = sim.outputs();
            [o.pos_err_n_m, o.pos_err_e_m, o.pos_err_d_m]
        })
        .collect()
}

fn with_run(p: &Parameters, run_index: u64) -> Parameters {
    let mut q = p.clone();
    q.run_index = run_index as i32;
    q
}

#[test]
fn the_packaged_fmu_gives_the_librarys_numbers_bit_for_bit() {
    let import = import();
    let times: Vec<f64> = (1..=20).map(f64::from).collect();
    for (label, p) in [
        ("study", Parameters::default()),
        (
            "coordinated turn",
            Parameters {
                truth_trajectory: 1,
                ..Parameters::default()
            },
        ),
    ] {
        for run in 0..10 {
            let q = with_run(&p, run);
            assert_eq!(
                fmu_run(&import, &q, &times),
                library_run(&q, &times),
                "{label}, run {run}"
            );
        }
    }
}

/// Growth exponents through the FMU: accelerometer white noise alone (1.5) and initial
/// attitude alone (2), log RMS on log t at 2, 4, …, 20 s, 100 independent runs per time;
/// Student-t interval of the slope at α = 2.5e-5 each.
#[test]
fn growth_exponents_hold_through_the_fmu() {
    let import = import();
    let mut v = Verdict::new("growth exponents through the FMU");
    for (label, p, expected) in [
        ("accelerometer white noise", only(&["accel_white_g"]), 1.5),
        (
            "initial attitude",
            only(&[
                "init_roll_sigma_deg",
                "init_pitch_sigma_deg",
                "init_yaw_sigma_deg",
            ]),
            2.0,
        ),
    ] {
        let runs = 100u64;
        let times: Vec<f64> = (1..=10).map(|k| 2.0 * k as f64).collect();
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for (k, &t) in times.iter().enumerate() {
            let ms: f64 = (0..runs)
                .map(|r| {
                    let e = fmu_run(&import, &with_run(&p, k as u64 * runs + r), &[t])[0];
                    e[0] * e[0] + e[1] * e[1]
                })
                .sum::<f64>()
                / runs as f64;
            x.push(t.ln());
            y.push(0.5 * ms.ln());
        }
        let fit = fit_line(&x, &y).expect("ten points");
        let (lo, hi) = fit.slope_interval(PART);
        v.check(lo <= expected && expected <= hi, format!("{label}: slope {:.4} ± {:.4}, (1 − {PART:.1e}) interval [{lo:.4}, {hi:.4}] ∋ {expected}", fit.slope, fit.se_slope));
    }
    v.assert_passed();
}

/// Normality through the FMU: accelerometer white noise alone, 500 runs at 20 s: signed N, E,
/// D not rejected (six tests, plain and Urzúa per axis, each p ≥ 2.5e-5 / 6, so the part is
/// spent once; the 5 % decisions are listed), the horizontal magnitude rejected at 5 %.
#[test]
fn jarque_bera_holds_through_the_fmu() {
    let import = import();
    let p = only(&["accel_white_g"]);
    let rows: Vec<[f64; 3]> = (0..500)
        .map(|r| fmu_run(&import, &with_run(&p, r), &[20.0])[0])
        .collect();
    let mut v = Verdict::new("Jarque–Bera through the FMU");
    for axis in 0..3 {
        let xs: Vec<f64> = rows.iter().map(|e| e[axis]).collect();
        let jb = jarque_bera(&xs);
        v.check(
            jb.p_value >= PART / 6.0 && jb.p_value_urzua >= PART / 6.0,
            format!(
                "{}: JB {:.2} p {:.3}, Urzúa p {:.3} ({} at 5 %)",
                ["N", "E", "D"][axis],
                jb.statistic,
                jb.p_value,
                jb.p_value_urzua,
                if jb.p_value < 0.05 {
                    "rejected"
                } else {
                    "not rejected"
                }
            ),
        );
    }
    let h: Vec<f64> = rows.iter().map(|e| e[0].hypot(e[1])).collect();
    let jb = jarque_bera(&h);
    v.check(
        jb.p_value < 0.05,
        format!(
            "horizontal magnitude: JB {:.1}, p {:.1e} — rejected",
            jb.statistic, jb.p_value
        ),
    );
    v.assert_passed();
}
