//! The linearisation of the full model in a run's standard normal draws, from which the
//! importance-sampling proposal ([`super::proposal`]) is built.
//!
//! # Linearisation by impulse responses of the full model
//! The map from the standard normal draws x of a run to its position error is linearised on
//! the nonlinear model itself, not on a separate error model: with every draw zero the run
//! gives the mean error m(n) (deterministic biases); one draw set to ±1 and the others zero
//! gives, by central difference, the response of the error to that draw at every sample n
//! (second-order terms cancel). A run's draws are discovered by counting them at the seam
//! ([`crate::rng::Tilt`]): per source a fixed number drawn at construction (initial errors,
//! random constants) and a fixed number per sample (white noise, Gauss–Markov and
//! random-walk drives). For a stationary truth the error dynamics are time-invariant, so the
//! response to a per-sample draw of sample k at sample n is that of sample 0 at n − k: one
//! probe per draw slot covers every sample. For a moving truth the same responses are used
//! as an approximation; the likelihood ratio stays exact, only the efficiency (ESS) drops.

use crate::campaign::Axis;
use crate::config::ModelConfig;
use crate::math;
use crate::rng::{Streams, Tilt};
use crate::run::Run;
use crate::source::{N_SOURCES, Source};
use model_description::ValueError;
use std::sync::Arc;

/// Counts every draw and replaces it: 0, except one chosen draw (source, index) set to a value.
#[derive(Debug, Clone)]
struct Probe {
    counts: [u64; N_SOURCES],
    impulse: Option<(Source, u64, f64)>,
}

impl Tilt for Probe {
    fn draw(&mut self, source: Source, _z: f64) -> f64 {
        let c = self.counts[source.index()];
        self.counts[source.index()] += 1;
        match self.impulse {
            Some((s, i, v)) if s == source && i == c => v,
            _ => 0.0,
        }
    }
    fn clone_box(&self) -> Box<dyn Tilt> {
        Box::new(self.clone())
    }
    fn into_any(self: Box<Self>) -> Box<dyn std::any::Any> {
        self
    }
}

/// What a probe run yields: the error at samples 0..=n and the draw counts per source at
/// construction, after one sample and after two.
struct Probed {
    error: Vec<[f64; 3]>,
    counts: [[u64; N_SOURCES]; 3],
}

/// The error of a run whose draws are all zero except `impulse`, at samples 0..=samples.
fn probe_run(cfg: &Arc<ModelConfig>, samples: u64, impulse: Option<(Source, u64, f64)>) -> Probed {
    let mut streams = Streams::new(cfg.seed, 0);
    streams.set_tilt(Box::new(Probe {
        counts: [0; N_SOURCES],
        impulse,
    }));
    let mut run = Run::with_streams(cfg.clone(), streams);
    // The probe is read through a save (a saved state carries a copy of the tilt).
    let counts = |run: &Run| -> [u64; N_SOURCES] {
        let mut st = run.save().streams;
        let t = st.take_tilt().expect("probe installed");
        t.into_any().downcast::<Probe>().expect("a probe").counts
    };
    let mut out = Probed {
        error: Vec::with_capacity(samples as usize + 1),
        counts: [counts(&run); 3],
    };
    let p = run.errors().pos_ned_m;
    out.error.push([p.x, p.y, p.z]);
    for k in 0..samples {
        run.step();
        if k < 2 {
            out.counts[k as usize + 1] = counts(&run);
        }
        let p = run.errors().pos_ned_m;
        out.error.push([p.x, p.y, p.z]);
    }
    out
}

/// The full model's error, linearised in the run's standard normal draws (module header).
#[derive(Debug, Clone)]
pub struct Linearisation {
    /// Samples covered (responses are known at samples 0..=samples).
    pub samples: u64,
    /// IMU sample period (s).
    pub dt_s: f64,
    /// Error N, E, D (m) at each sample with every draw zero.
    pub mean: Vec<[f64; 3]>,
    /// Draws at construction, per source.
    pub n_constant: [usize; N_SOURCES],
    /// Draws per sample, per source.
    pub per_sample: [usize; N_SOURCES],
    /// `constant[s][i][n]`: error response (m per unit draw) to constant draw i of source s.
    pub constant: Vec<Vec<Vec<[f64; 3]>>>,
    /// `process[s][j][n]`: response at sample n to slot j of source s drawn at sample 0.
    pub process: Vec<Vec<Vec<[f64; 3]>>>,
}

impl Linearisation {
    /// Probes `cfg` over `samples` IMU samples (about two runs per draw slot).
    pub fn new(cfg: &Arc<ModelConfig>, samples: u64) -> Result<Self, ValueError> {
        let base = probe_run(cfg, samples.max(2), None);
        let [c0, c1, c2] = base.counts;
        let mut n_constant = [0usize; N_SOURCES];
        let mut per_sample = [0usize; N_SOURCES];
        for s in 0..N_SOURCES {
            n_constant[s] = c0[s] as usize;
            per_sample[s] = (c1[s] - c0[s]) as usize;
            if c2[s] - c1[s] != c1[s] - c0[s] {
                return Err(ValueError::new(
                    "source",
                    Source::ALL[s].name(),
                    "importance sampling needs a fixed number of draws per sample",
                ));
            }
        }
        let mean: Vec<[f64; 3]> = base.error.into_iter().take(samples as usize + 1).collect();
        let response = |s: Source, i: u64| -> Vec<[f64; 3]> {
            let up = probe_run(cfg, samples, Some((s, i, 1.0))).error;
            let dn = probe_run(cfg, samples, Some((s, i, -1.0))).error;
            up.iter()
                .zip(&dn)
                .map(|(a, b)| std::array::from_fn(|c| 0.5 * (a[c] - b[c])))
                .collect()
        };
        let mut constant = vec![Vec::new(); N_SOURCES];
        let mut process = vec![Vec::new(); N_SOURCES];
        for &s in Source::ALL {
            let k = s.index();
            constant[k] = (0..n_constant[k] as u64).map(|i| response(s, i)).collect();
            process[k] = (0..per_sample[k] as u64)
                .map(|j| response(s, n_constant[k] as u64 + j))
                .collect();
        }
        if mean.iter().flatten().any(|x| !x.is_finite()) {
            return Err(ValueError::new(
                "duration_s",
                (samples as f64 * cfg.dt_s).to_string(),
                "the linearised model is not finite over this duration",
            ));
        }
        Ok(Self {
            samples,
            dt_s: cfg.dt_s,
            mean,
            n_constant,
            per_sample,
            constant,
            process,
        })
    }

    /// Components of the error an axis uses: (N, E) horizontally, D vertically.
    pub(super) fn comps(axis: Axis) -> &'static [usize] {
        match axis {
            Axis::Horizontal => &[0, 1],
            Axis::Vertical => &[2],
        }
    }

    /// The smallest reliability index β over half-planes of the limit at sample `k`: the
    /// linearised P_at is about Φ(−β) (∞ when the linearised error does not reach it).
    pub fn best_beta(&self, axis: Axis, limit_m: f64, k: u64) -> f64 {
        let g = self.gram(axis, k);
        let m = self.mean[k as usize];
        match axis {
            // The major axis of G, with the mean's component along it (a lower bound on β
            // over directions would need the mean's full geometry; the major axis is where
            // the tail is).
            Axis::Horizontal => {
                let (a, b, c) = (g[0], g[1], g[3]);
                let l1 = 0.5 * (a + c) + math::hypot(0.5 * (a - c), b);
                let th = 0.5 * math::atan2(2.0 * b, a - c);
                let um = (math::cos(th) * m[0] + math::sin(th) * m[1]).abs();
                if l1 > 0.0 {
                    (limit_m - um) / l1.sqrt()
                } else {
                    f64::INFINITY
                }
            }
            Axis::Vertical => {
                if g[0] > 0.0 {
                    (limit_m - m[2].abs()) / g[0].sqrt()
                } else {
                    f64::INFINITY
                }
            }
        }
    }

    /// The linearised error covariance G_K (N/E 2×2 or D 1×1, row-major) at sample `k`,
    /// summed over exactly the draws a run of `k` or more samples shifts.
    pub fn gram(&self, axis: Axis, k: u64) -> Vec<f64> {
        let c = Self::comps(axis);
        let q = c.len();
        let mut g = vec![0.0; q * q];
        let mut add = |r: &[f64; 3]| {
            for a in 0..q {
                for b in 0..q {
                    g[a * q + b] += r[c[a]] * r[c[b]];
                }
            }
        };
        for s in 0..N_SOURCES {
            for r in &self.constant[s] {
                add(&r[k as usize]);
            }
            for r in &self.process[s] {
                for x in &r[1..=k as usize] {
                    add(x);
                }
            }
        }
        g
    }
}
