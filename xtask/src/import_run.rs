//! Runs the packaged FMU through the `fmi` crate (the Rust import): the smoke run of
//! `cargo xtask fmu` and the reference the external masters are compared with.

use std::path::Path;

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common};
use model_description::{Causality, Kind, VARIABLES, Variable};

/// Outputs over time: `rows[i] = (t, values)`, values in the order of `columns`.
pub struct Record {
    pub columns: Vec<&'static Variable>,
    pub rows: Vec<(f64, Vec<f64>)>,
}

/// Every output row of the table (Booleans recorded as 0/1).
pub fn output_columns() -> Vec<&'static Variable> {
    VARIABLES
        .iter()
        .filter(|v| v.causality == Causality::Output)
        .collect()
}

fn vr_of(name: &str) -> u32 {
    model_description::by_name(name)
        .unwrap_or_else(|| panic!("{name} is in the table"))
        .value_reference
}

/// Runs from 0 to `steps · h_s` with communication steps `h_s` (step k starts at `k · h_s`),
/// recording the outputs at t = 0 and after every `every`-th step. `seed` is set as a start
/// value when given.
pub fn run(
    fmu: &Path,
    seed: Option<i32>,
    h_s: f64,
    steps: usize,
    every: usize,
) -> Result<Record, String> {
    let import: Fmi2Import = fmi::import::from_path(fmu)
        .map_err(|e| format!("fmi crate cannot import {}: {e}", fmu.display()))?;
    let mut inst = import
        .instantiate_cs("xtask", false, false)
        .map_err(|e| format!("fmi2Instantiate failed: {e}"))?;
    let fail = |what: &str, e: fmi::fmi2::Fmi2Error| format!("{what} failed: {e}");
    let stop = steps as f64 * h_s;
    Common::setup_experiment(&mut inst, None, 0.0, Some(stop))
        .map_err(|e| fail("fmi2SetupExperiment", e))?;
    if let Some(seed) = seed {
        Common::set_integer(&mut inst, &[vr_of("seed")], &[seed])
            .map_err(|e| fail("fmi2SetInteger(seed)", e))?;
    }
    Common::enter_initialization_mode(&mut inst)
        .map_err(|e| fail("fmi2EnterInitializationMode", e))?;
    Common::exit_initialization_mode(&mut inst)
        .map_err(|e| fail("fmi2ExitInitializationMode", e))?;

    let columns = output_columns();
    let reals: Vec<u32> = columns
        .iter()
        .filter(|v| v.kind == Kind::Real)
        .map(|v| v.value_reference)
        .collect();
    let bools: Vec<u32> = columns
        .iter()
        .filter(|v| v.kind == Kind::Boolean)
        .map(|v| v.value_reference)
        .collect();
    let mut r = vec![0.0; reals.len()];
    let mut b = vec![0; bools.len()];
    let mut rows = Vec::new();
    let mut sample = |inst: &mut fmi::fmi2::instance::InstanceCS, t: f64| -> Result<(), String> {
        Common::get_real(inst, &reals, &mut r).map_err(|e| fail("fmi2GetReal", e))?;
        Common::get_boolean(inst, &bools, &mut b).map_err(|e| fail("fmi2GetBoolean", e))?;
        let (mut ri, mut bi) = (r.iter(), b.iter());
        let values = columns
            .iter()
            .map(|v| match v.kind {
                Kind::Boolean => f64::from(*bi.next().expect("one per Boolean")),
                _ => *ri.next().expect("one per Real"),
            })
            .collect();
        rows.push((t, values));
        Ok(())
    };
    sample(&mut inst, 0.0)?;
    for k in 0..steps {
        let t = k as f64 * h_s;
        inst.do_step(t, h_s, true)
            .map_err(|e| fail(&format!("fmi2DoStep at t = {t} s"), e))?;
        if (k + 1) % every == 0 {
            sample(&mut inst, (k + 1) as f64 * h_s)?;
        }
    }
    Common::terminate(&mut inst).map_err(|e| fail("fmi2Terminate", e))?;
    Ok(Record { columns, rows })
}

/// The smoke run of `cargo xtask fmu`: the default experiment (0–20 s, 0.01 s steps).
pub fn smoke(fmu: &Path) -> Result<(), String> {
    let rec = run(fmu, None, 0.01, 2000, 2000)?;
    let (t, last) = rec.rows.last().expect("at least the final sample");
    let col = |name: &str| {
        rec.columns
            .iter()
            .position(|v| v.name == name)
            .map(|i| last[i])
            .unwrap_or(f64::NAN)
    };
    println!(
        "xtask fmu: default experiment through the fmi crate: 0–{t} s in 0.01 s steps, horizontal error at the end = {:.6} m (vertical {:.6} m)",
        col("pos_err_h_m"),
        col("pos_err_d_m")
    );
    println!("xtask fmu: {}", fmu.display());
    Ok(())
}
