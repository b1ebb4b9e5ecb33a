//! The study's whole campaign as `inscoast reproduce --no-figures` runs it: six scenarios
//! (all sources, each study source alone) × 1000 runs × 20 s at 100 Hz, about 12 million
//! IMU samples of the full nonlinear model, on all cores of the current rayon pool.
//! Also one scenario of 1000 runs on one thread, for the per-sample cost.
//!
//! `cargo bench -p inscoast-benches --bench campaign`

use criterion::{Criterion, criterion_group, criterion_main};
use inscoast::Parameters;
use inscoast::campaign::{CampaignSpec, Scenario, run_campaign, scenario_config};
use std::hint::black_box;

fn spec() -> CampaignSpec {
    let mut s = CampaignSpec::new(1000, 20.0);
    s.horizontal_limits_m = vec![15.3, 17.3, 40.0];
    s.vertical_limits_m = vec![5.3, 10.0];
    s
}

fn bench(c: &mut Criterion) {
    let p = Parameters::default();
    let scenarios = Scenario::study();
    let cfgs: Vec<_> = scenarios
        .iter()
        .map(|s| scenario_config(&p, s).unwrap())
        .collect();
    let spec = spec();
    let mut g = c.benchmark_group("campaign");
    g.sample_size(10);
    g.bench_function("reproduce_6x1000x20s", |b| {
        b.iter(|| {
            for cfg in &cfgs {
                black_box(run_campaign(cfg, &spec, &|_| {}).unwrap());
            }
        })
    });
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    g.bench_function("all_sources_1000x20s_1thread", |b| {
        b.iter(|| one.install(|| black_box(run_campaign(&cfgs[0], &spec, &|_| {}).unwrap())))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
