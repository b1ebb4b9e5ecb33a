//! One covariance-companion step of the study configuration (15 states, stationary truth):
//! what the FMU pays per IMU sample for `sigma_h_m`. Plus the exceedance probability an
//! output evaluation pays, and a 20 s `predict` of every source (what the CLI prints).

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use inscoast::covariance::{Companion, predict};
use inscoast::{ModelConfig, Parameters, SourceSet};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let cfg = ModelConfig::new(&Parameters::default()).expect("default parameters");
    let mut warm = Companion::new(&cfg, SourceSet::ALL);
    assert_eq!(warm.state_dimension(), 15);
    let truth = inscoast::Truth::new(&cfg);
    let state = *truth.state();
    let here = inscoast::earth::Local::new(state.lat_rad, state.height_m, &Default::default());
    let f_n = -here.gravity_ned_mps2;
    // Warm the cached discretisation, as after the first sample of a run.
    warm.propagate(cfg.dt_s, &state, &f_n);
    c.bench_function("companion_propagate_study_15_states", |b| {
        // A fresh copy per batch keeps the (unstable) vertical channel from overflowing over
        // billions of iterations; the copy is not timed.
        b.iter_batched_ref(
            || warm.clone(),
            |comp| comp.propagate(black_box(cfg.dt_s), black_box(&state), black_box(&f_n)),
            BatchSize::SmallInput,
        )
    });
    // Moving truth (coordinated turn): F changes every sample, so each step re-discretises.
    let pt = Parameters {
        truth_trajectory: 1,
        ..Default::default()
    };
    let turn_cfg = ModelConfig::new(&pt).expect("turn parameters");
    let mut truth = inscoast::Truth::new(&turn_cfg);
    let points: Vec<_> = (0..1000)
        .map(|_| {
            let s = truth.advance(turn_cfg.dt_s);
            let st = *truth.state();
            (st, st.q_nb.transform_vector(&s.f_b_mps2))
        })
        .collect();
    let mut moving = Companion::new(&turn_cfg, SourceSet::ALL);
    let mut k = 0;
    c.bench_function("companion_propagate_turn_15_states", |b| {
        b.iter(|| {
            let (st, f) = &points[k % points.len()];
            k += 1;
            if k % points.len() == 0 {
                moving = Companion::new(&turn_cfg, SourceSet::ALL);
            }
            moving.propagate(black_box(turn_cfg.dt_s), black_box(st), black_box(f))
        })
    });
    let mut at20 = warm.clone();
    for _ in 0..1999 {
        at20.propagate(cfg.dt_s, &state, &f_n);
    }
    c.bench_function("companion_prob_horizontal_exceeds_20s", |b| {
        b.iter(|| {
            black_box(&at20)
                .nav_moments()
                .prob_horizontal_exceeds(black_box(15.3))
        })
    });
    c.bench_function("predict_all_sources_20s", |b| {
        b.iter(|| {
            predict(black_box(&cfg), &[1.0, 5.0, 10.0, 20.0], SourceSet::ALL).expect("stationary")
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
