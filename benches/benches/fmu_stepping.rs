//! Cost per IMU sample of FMU stepping next to a lone in-process run: 0.01 s communication
//! steps at imu_rate_hz = 100 (one IMU sample a step), the INS errors and the companion's σ
//! read after every step, for the stationary truth, the coordinated turn and truth from
//! inputs. `fmu/first`: the first instance of its configuration (it computes every companion
//! step); `fmu/shared`: a later one (its companion steps come from the process-wide memo,
//! as in a campaign of instances). Target: ≤ 1.5× `lone`.
//!
//! `cargo bench -p inscoast-benches --bench fmu_stepping`. The same loops under callgrind
//! (instruction counts, load-independent): `fmu/examples/step_cost.rs`.

#[path = "../../fmu/examples/common/mod.rs"]
mod common;

use std::hint::black_box;
use std::sync::Arc;
use std::sync::atomic::{AtomicU32, Ordering};

use common::{Reads, params, read_set, ready, step_fmu};
use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use inscoast::{ModelConfig, Parameters, Run};

/// Steps (= IMU samples) per iteration: 20 s.
const STEPS: u64 = 2000;

fn bench(c: &mut Criterion) {
    let truths = ["stationary", "turn", "inputs"].map(|name| (name, params(name)));
    let reads = Reads {
        real: read_set(),
        boolean: Vec::new(),
    };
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
                    step_fmu(&mut inst, &reads, STEPS);
                    inst
                },
                BatchSize::PerIteration,
            )
        });
        // Warm the memo with one instance of the configuration.
        step_fmu(&mut ready(p), &reads, STEPS);
        g.bench_function(format!("fmu/shared/{name}"), |b| {
            b.iter_batched(
                || {
                    ready(&Parameters {
                        seed: 7,
                        ..p.clone()
                    })
                },
                |mut inst| {
                    step_fmu(&mut inst, &reads, STEPS);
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
