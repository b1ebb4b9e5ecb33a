//! Cost of stepping the model through the FMI: the packaged `InsCoast.fmu` driven by the
//! `fmi` crate (Rust import) against the in-process `Simulation` doing the same work — the
//! default 20 s run in 0.01 s communication steps, every output read after every step.
//! Target: the FMI run at most 10 % slower.
//!
//! `cargo xtask fmu && cargo bench -p inscoast-benches --bench fmi_overhead`

use std::hint::black_box;
use std::path::PathBuf;

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common, InstanceCS};
use inscoast::sim::Simulation;
use model_description::{Causality, Kind, Parameters, VARIABLES};

const STEPS: usize = 2000;
const H_S: f64 = 0.01;

/// The packaged FMU; a missing package stops the bench with how to make it.
fn fmu_path() -> PathBuf {
    inscoast_fmu::packaged_fmu_path().unwrap_or_else(|e| panic!("{e}"))
}

fn outputs(kind: Kind) -> Vec<u32> {
    VARIABLES
        .iter()
        .filter(|v| v.causality == Causality::Output && v.kind == kind)
        .map(|v| v.value_reference)
        .collect()
}

fn ready(import: &Fmi2Import) -> InstanceCS {
    let mut inst = import
        .instantiate_cs("bench", false, false)
        .expect("instantiate");
    Common::setup_experiment(&mut inst, None, 0.0, None).expect("setup");
    Common::enter_initialization_mode(&mut inst).expect("enter init");
    Common::exit_initialization_mode(&mut inst).expect("exit init");
    inst
}

fn bench(c: &mut Criterion) {
    let import: Fmi2Import = fmi::import::from_path(fmu_path()).expect("import the FMU");
    let reals = outputs(Kind::Real);
    let bools = outputs(Kind::Boolean);
    let params = Parameters::default();

    let mut g = c.benchmark_group("20 s in 0.01 s steps, all outputs read each step");
    g.sample_size(30);
    g.bench_function("in-process Simulation", |b| {
        b.iter_batched(
            || Simulation::new(&params).expect("default parameters"),
            |mut sim| {
                for k in 1..=STEPS {
                    sim.advance_to(k as f64 * H_S).expect("finite");
                    black_box(sim.outputs());
                }
                sim
            },
            BatchSize::PerIteration,
        )
    });
    g.bench_function("FMI via the fmi crate", |b| {
        let mut r = vec![0.0; reals.len()];
        let mut x = vec![0; bools.len()];
        b.iter_batched(
            || ready(&import),
            |mut inst| {
                for k in 0..STEPS {
                    inst.do_step(k as f64 * H_S, H_S, true).expect("step");
                    Common::get_real(&mut inst, &reals, &mut r).expect("get real");
                    Common::get_boolean(&mut inst, &bools, &mut x).expect("get boolean");
                    black_box((&r, &x));
                }
                inst
            },
            BatchSize::PerIteration,
        )
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
