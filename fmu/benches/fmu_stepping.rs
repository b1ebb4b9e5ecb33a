//! Cost per IMU sample of FMU stepping next to a lone in-process run: 0.01 s communication
//! steps at imu_rate_hz = 100 (one IMU sample a step), the INS errors and the companion's σ
//! read after every step, for the stationary truth, the coordinated turn and truth from
//! inputs. `fmu/first`: the first instance of its configuration (it computes every companion
//! step); `fmu/shared`: a later one (its companion steps come from the process-wide memo,
//! as in a campaign of instances). Target: ≤ 1.5× `lone`.
//!
//! `cargo bench -p inscoast-fmu --bench fmu_stepping`. The same loops under callgrind
//! (instruction counts, load-independent): `fmu/examples/step_cost.rs`.

use std::hint::black_box;
use std::sync::Arc;
use std::sync::atomic::{AtomicU32, Ordering};

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use inscoast::{ModelConfig, Parameters, Run};
use inscoast_fmu::instance::FMI2_CO_SIMULATION;
use inscoast_fmu::{Instance, Logger, Status};

/// Steps (= IMU samples) per iteration: 20 s.
const STEPS: u64 = 2000;

struct Quiet;

impl Logger for Quiet {
    fn log(&self, _: Status, _: &str, _: &str) {}
}

fn vr(name: &str) -> u32 {
    model_description::by_name(name)
        .expect("a variable of the table")
        .value_reference
}

fn ready(p: &Parameters) -> Instance {
    let guid = model_description::guid();
    let mut i = Instance::instantiate(
        Some("bench"),
        FMI2_CO_SIMULATION,
        Some(&guid),
        Arc::new(Quiet),
        false,
    )
    .expect("instantiate");
    let ints = [p.truth_trajectory, p.seed];
    assert_eq!(
        i.set_integer(&[vr("truth_trajectory"), vr("seed")], &ints),
        Status::Ok
    );
    let b = [i32::from(p.truth_from_inputs)];
    assert_eq!(i.set_boolean(&[vr("truth_from_inputs")], &b), Status::Ok);
    assert_eq!(
        i.set_real(&[vr("latitude_deg")], &[p.latitude_deg]),
        Status::Ok
    );
    assert_eq!(i.setup_experiment(0.0, None), Status::Ok);
    assert_eq!(i.enter_initialization_mode(), Status::Ok);
    assert_eq!(i.exit_initialization_mode(), Status::Ok);
    i
}

fn read_set() -> Vec<u32> {
    [
        "pos_err_n_m",
        "pos_err_e_m",
        "pos_err_d_m",
        "pos_err_h_m",
        "vel_err_n_mps",
        "vel_err_e_mps",
        "vel_err_d_mps",
        "att_err_roll_deg",
        "att_err_pitch_deg",
        "att_err_yaw_deg",
        "coast_time_s",
        "sigma_h_m",
        "sigma_v_m",
    ]
    .iter()
    .map(|n| vr(n))
    .collect()
}

fn step(inst: &mut Instance, vrs: &[u32], out: &mut [f64]) {
    for k in 0..STEPS {
        assert_eq!(inst.do_step(k as f64 * 0.01, 0.01), Status::Ok);
        assert_eq!(inst.get_real(vrs, out), Status::Ok);
        black_box(&*out);
    }
}

fn bench(c: &mut Criterion) {
    let truths = [
        ("stationary", Parameters::default()),
        (
            "turn",
            Parameters {
                truth_trajectory: 1,
                ..Default::default()
            },
        ),
        (
            "inputs",
            Parameters {
                truth_from_inputs: true,
                ..Default::default()
            },
        ),
    ];
    let vrs = read_set();
    let mut out = vec![0.0; vrs.len()];
    let mut g = c.benchmark_group("per_imu_sample");
    g.throughput(Throughput::Elements(STEPS));
    g.sample_size(20);
    // A fresh configuration per iteration (latitude moved by 1e-9 °), so that nothing is in
    // the memo: what the first instance of a configuration pays.
    let fresh = AtomicU32::new(0);
    for (name, p) in &truths {
        let cfg = Arc::new(ModelConfig::new(p).expect("valid"));
        g.bench_function(format!("lone/{name}"), |b| {
            b.iter_batched(
                || Run::new(cfg.clone(), 0),
                |mut run| {
                    for _ in 0..STEPS {
                        run.step();
                        black_box(&run);
                    }
                    run
                },
                BatchSize::PerIteration,
            )
        });
        g.bench_function(format!("fmu/first/{name}"), |b| {
            b.iter_batched(
                || {
                    let n = fresh.fetch_add(1, Ordering::Relaxed);
                    ready(&Parameters {
                        latitude_deg: p.latitude_deg + 1e-9 * f64::from(n + 1),
                        ..p.clone()
                    })
                },
                |mut inst| {
                    step(&mut inst, &vrs, &mut out);
                    inst
                },
                BatchSize::PerIteration,
            )
        });
        // Warm the memo with one instance of the configuration.
        step(&mut ready(p), &vrs, &mut out);
        g.bench_function(format!("fmu/shared/{name}"), |b| {
            b.iter_batched(
                || {
                    ready(&Parameters {
                        seed: 7,
                        ..p.clone()
                    })
                },
                |mut inst| {
                    step(&mut inst, &vrs, &mut out);
                    inst
                },
                BatchSize::PerIteration,
            )
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
