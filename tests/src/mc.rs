//! Monte Carlo over runs with rayon, recording INS − truth at chosen times.
//!
//! Runs are independent and keyed by (seed, run index), so the collected numbers are the same
//! whatever the thread pool; results are gathered in run order. [`monte_carlo`] steps them in
//! the library's SIMD batches ([`errors_at_samples`], lane i the bits of run i alone: the library's
//! tests and `determinism.rs` check that), because a verification build runs hundreds of
//! thousands of runs; [`one_run`] steps one run alone.

use inscoast::earth::Terms;
use inscoast::mutation::Defect;
use inscoast::{ModelConfig, NavErrors, Parameters, Run, Source, SourceSet, errors_at_samples};
use rayon::prelude::*;
use std::sync::Arc;

/// A configuration of `p` with only `sources` on, the full Earth model and no defect.
pub fn config(p: &Parameters, sources: &[Source]) -> Arc<ModelConfig> {
    config_with(p, sources, Terms::default(), Defect::None)
}

/// As [`config`] with mechanization terms and a seeded defect.
pub fn config_with(
    p: &Parameters,
    sources: &[Source],
    terms: Terms,
    defect: Defect,
) -> Arc<ModelConfig> {
    Arc::new(
        ModelConfig::with_defect(p, SourceSet::of(sources), terms, defect)
            .unwrap_or_else(|e| panic!("test configuration refused: {e}")),
    )
}

/// A copy of `cfg` whose noise magnitudes — everything the covariance companion reads: white,
/// Gauss–Markov and random-walk densities, steady-state σ, τ, turn-on, scale-factor and
/// misalignment σ, initial-error σ — are recomputed from the table's parameters `p` by
/// [`laws::Noise`], which re-derives the noise conventions itself and calls none of the
/// library's conversions. Fed to the companion, it makes the Monte Carlo-vs-companion check
/// independent of `ModelConfig`'s conversion: a wrong conversion moves only the Monte Carlo.
pub fn independent_noise(p: &Parameters, cfg: &ModelConfig) -> ModelConfig {
    use crate::laws::{Noise, Sensor};
    let mut c = cfg.clone();
    for (sensor, n, scale_ppm, misalign_mrad) in [
        (
            Sensor::Gyro,
            &mut c.gyro,
            p.gyro_scale_sigma_ppm,
            p.gyro_misalign_sigma_mrad,
        ),
        (
            Sensor::Accel,
            &mut c.accel,
            p.accel_scale_sigma_ppm,
            p.accel_misalign_sigma_mrad,
        ),
    ] {
        let ind = Noise::of(p, sensor);
        n.white_density = ind.white_density;
        n.gm_tau_s = ind.gm_tau_s;
        n.gm_density = ind.gm_density;
        n.gm_steady_sigma = ind.gm_steady;
        n.rrw_density = ind.rrw_density;
        n.turn_on_sigma = ind.turn_on_sigma;
        n.scale_sigma = scale_ppm * 1e-6;
        n.misalign_sigma = misalign_mrad * 1e-3;
    }
    c.init_pos_sigma_m = nalgebra::Vector3::repeat(p.init_pos_sigma_m);
    c.init_vel_sigma_mps = nalgebra::Vector3::new(
        p.init_vel_sigma_h_mps,
        p.init_vel_sigma_h_mps,
        p.init_vel_sigma_v_mps,
    );
    c.init_att_sigma_rad = nalgebra::Vector3::new(
        p.init_roll_sigma_deg,
        p.init_pitch_sigma_deg,
        p.init_yaw_sigma_deg,
    )
    .map(f64::to_radians);
    c
}

/// Number of IMU samples that ends exactly at `t_s` (must be a multiple of the period).
pub fn samples_at(cfg: &ModelConfig, t_s: f64) -> u64 {
    let k = (t_s / cfg.dt_s).round();
    assert!(
        (k * cfg.dt_s - t_s).abs() < 1e-9 * t_s.max(1.0),
        "time {t_s} s is not on the IMU grid of {} s",
        cfg.dt_s
    );
    k as u64
}

/// Errors of every run at every time: `at[time][run]`.
#[derive(Debug, Clone)]
pub struct Samples {
    pub times_s: Vec<f64>,
    pub at: Vec<Vec<NavErrors>>,
}

impl Samples {
    /// One position component (0 = N, 1 = E, 2 = D) at time index `k`, over runs.
    pub fn pos(&self, k: usize, axis: usize) -> Vec<f64> {
        self.at[k].iter().map(|e| e.pos_ned_m[axis]).collect()
    }

    /// Horizontal magnitude at time index `k`, over runs.
    pub fn horizontal(&self, k: usize) -> Vec<f64> {
        self.at[k].iter().map(NavErrors::horizontal_m).collect()
    }

    /// Horizontal RMS sqrt(mean(N² + E²)) at time index `k`.
    pub fn horizontal_rms(&self, k: usize) -> f64 {
        let n = self.at[k].len() as f64;
        (self.at[k]
            .iter()
            .map(|e| e.pos_ned_m.x.powi(2) + e.pos_ned_m.y.powi(2))
            .sum::<f64>()
            / n)
            .sqrt()
    }

    /// Vertical RMS at time index `k`.
    pub fn vertical_rms(&self, k: usize) -> f64 {
        let n = self.at[k].len() as f64;
        (self.at[k]
            .iter()
            .map(|e| e.pos_ned_m.z.powi(2))
            .sum::<f64>()
            / n)
            .sqrt()
    }
}

/// Steps one run through `times_s` (increasing) and records its errors at each.
pub fn one_run(cfg: &Arc<ModelConfig>, run_index: u64, times_s: &[f64]) -> Vec<NavErrors> {
    let mut run = Run::new(cfg.clone(), run_index);
    record(&mut run, cfg, times_s)
}

/// Steps an existing run through `times_s` and records its errors at each.
pub fn record(run: &mut Run, cfg: &ModelConfig, times_s: &[f64]) -> Vec<NavErrors> {
    times_s
        .iter()
        .map(|&t| {
            let k = samples_at(cfg, t);
            assert!(k >= run.samples_done(), "times must increase");
            run.step_n(k - run.samples_done());
            run.errors()
        })
        .collect()
}

/// Runs per rayon task of [`monte_carlo`] (a multiple of every path's lane count).
const TASK_RUNS: u64 = 64;

/// Monte Carlo of runs `first..first + n` (in parallel, in the current rayon pool, on the
/// process's SIMD path).
pub fn monte_carlo(cfg: &Arc<ModelConfig>, first: u64, n: u64, times_s: &[f64]) -> Samples {
    let ks: Vec<u64> = times_s.iter().map(|&t| samples_at(cfg, t)).collect();
    let end = first + n;
    let per_task: Vec<Vec<Vec<NavErrors>>> = (0..n.div_ceil(TASK_RUNS))
        .into_par_iter()
        .map(|t| {
            let a = first + t * TASK_RUNS;
            errors_at_samples(cfg, a..(a + TASK_RUNS).min(end), &ks)
                .unwrap_or_else(|e| panic!("{e}"))
        })
        .collect();
    let per_run: Vec<&Vec<NavErrors>> = per_task.iter().flatten().collect();
    let at = (0..times_s.len())
        .map(|k| per_run.iter().map(|r| r[k]).collect())
        .collect();
    Samples {
        times_s: times_s.to_vec(),
        at,
    }
}

/// Independent Monte Carlo per time: time `k` uses its own `n` runs (run indices
/// `first + k·n ..`), so estimates at different times are statistically independent — what
/// a regression across times needs for its standard errors to mean anything.
pub fn independent_per_time(
    cfg: &Arc<ModelConfig>,
    first: u64,
    n: u64,
    times_s: &[f64],
) -> Samples {
    let at = times_s
        .iter()
        .enumerate()
        .map(|(k, &t)| {
            let s = monte_carlo(cfg, first + k as u64 * n, n, &[t]);
            s.at.into_iter().next().expect("one time")
        })
        .collect();
    Samples {
        times_s: times_s.to_vec(),
        at,
    }
}

/// Parameters with every random and deterministic error magnitude at the study's defaults
/// (only the source mask decides what acts), with the study's site and rate.
pub fn study() -> Parameters {
    Parameters::default()
}
