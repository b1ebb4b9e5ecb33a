//! The per-run change of measure of an importance-sampling estimate: a [`Tilt`] that shifts
//! a run's draws by its mixture component of the [`Proposal`] and accumulates what its
//! exact likelihood ratio needs.
//!
//! # Exact likelihood ratio
//! With q(x) = α₀ φ(x) + Σ_c w_c φ(x − μ_c) and φ the standard normal density of all the
//! run's draws, p(x)/q(x) = 1 / (α₀ + Σ_c w_c exp(μ_c·x − ½|μ_c|²)). Every μ_c lies in the
//! span of the rows of one A_{K_m}, so μ_c·x = k_c u_c·S_m with S_m = A_{K_m} x accumulated
//! draw by draw at the seam, and |μ_c|² = k_c² u_cᵀ G_m u_c with G_m summed over exactly the
//! draws that are shifted. Nothing is approximated: the ratio is that of the draws the
//! model consumed.

use super::proposal::Proposal;
use crate::math;
use crate::rng::{Tilt, stream_key};
use crate::source::{N_SOURCES, Source};
use rand::{Rng, SeedableRng};
use rand_xoshiro::SplitMix64;
use std::sync::Arc;

impl Proposal {
    /// The tilt of run `run_index` under `seed`: picks its component from a stream of its
    /// own (keyed apart from the sources' streams, which stay untouched).
    pub fn tilt(self: &Arc<Self>, seed: u64, run_index: u64) -> IsTilt {
        const SALT: u64 = 0x1D7E_6A11_C0A5_7EA5;
        let key = stream_key(seed, run_index, Source::InitPosition).rotate_left(29) ^ SALT;
        let mut rng = SplitMix64::seed_from_u64(key);
        let u: f64 = rng.random();
        let comp = if u < self.defensive {
            None
        } else {
            let i = self.cumulative.partition_point(|&c| c <= u);
            Some(i.min(self.components.len().saturating_sub(1)))
        };
        let (shift_m, shift) = match comp {
            Some(i) => {
                let c = &self.components[i];
                (c.m, [c.k * c.u[0], c.k * c.u[1]])
            }
            None => (0, [0.0, 0.0]),
        };
        IsTilt {
            prop: self.clone(),
            shifted: comp.is_some(),
            shift_m,
            shift,
            counts: [0; N_SOURCES],
            sums: vec![0.0; self.crossing_samples.len() * self.q],
        }
    }
}

/// The per-run state of the importance-sampling change of measure (a [`Tilt`]).
#[derive(Debug, Clone)]
pub struct IsTilt {
    prop: Arc<Proposal>,
    shifted: bool,
    shift_m: usize,
    /// k·u of the chosen component (the shift of a draw is this dotted with its response).
    shift: [f64; 2],
    counts: [u64; N_SOURCES],
    /// S_m = A_{K_m} x, accumulated draw by draw: `sums[m q + c]`.
    sums: Vec<f64>,
}

impl Tilt for IsTilt {
    #[inline]
    fn draw(&mut self, source: Source, z: f64) -> f64 {
        let s = source.index();
        let i = self.counts[s];
        self.counts[s] += 1;
        let p = &*self.prop;
        let q = p.q;
        let nc = p.n_constant[s] as u64;
        if i < nc {
            let mq = self.sums.len();
            let row = &p.constant_rows[s][i as usize * mq..(i as usize + 1) * mq];
            let mut x = z;
            if self.shifted {
                let a = &row[self.shift_m * q..];
                x += self.shift[0] * a[0] + if q == 2 { self.shift[1] * a[1] } else { 0.0 };
            }
            for (acc, r) in self.sums.iter_mut().zip(row) {
                *acc += r * x;
            }
            return x;
        }
        let d = p.per_sample[s] as u64;
        if d == 0 {
            return z;
        }
        let rel = i - nc;
        let (k, j) = (rel / d, (rel % d) as usize);
        let r = &p.process[s][j];
        let mut x = z;
        if self.shifted {
            let km = p.crossing_samples[self.shift_m];
            if k < km {
                let a = &r[(km - k) as usize * q..];
                x += self.shift[0] * a[0] + if q == 2 { self.shift[1] * a[1] } else { 0.0 };
            }
        }
        for (m, &km) in p.crossing_samples.iter().enumerate() {
            if k < km {
                let a = &r[(km - k) as usize * q..];
                for (acc, r) in self.sums[m * q..(m + 1) * q].iter_mut().zip(a) {
                    *acc += r * x;
                }
            }
        }
        x
    }
    fn clone_box(&self) -> Box<dyn Tilt> {
        Box::new(self.clone())
    }
    fn into_any(self: Box<Self>) -> Box<dyn std::any::Any> {
        self
    }
}

impl IsTilt {
    /// The likelihood ratio p(x)/q(x) of the draws consumed (exact; see the module header).
    /// Valid once the run has consumed every draw up to the last crossing time.
    pub fn weight(&self) -> f64 {
        let p = &*self.prop;
        let q = p.q;
        let mut terms: Vec<f64> = Vec::with_capacity(p.components.len() + 1);
        terms.push(math::log(p.defensive));
        for c in &p.components {
            let s = &self.sums[c.m * q..];
            let us = c.u[0] * s[0] + if q == 2 { c.u[1] * s[1] } else { 0.0 };
            terms.push(c.ln_w + c.k * us - c.half_norm2);
        }
        let top = terms.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let lse = top + math::log(terms.iter().map(|t| math::exp(t - top)).sum::<f64>());
        math::exp(-lse)
    }

    /// Whether this run drew from a shifted component.
    pub fn shifted(&self) -> bool {
        self.shifted
    }
}

#[cfg(test)]
mod tests {
    use super::super::linearisation::Linearisation;
    use super::super::proposal::ProposalOptions;
    use super::*;
    use crate::campaign::Axis;
    use crate::config::ModelConfig;
    use crate::rng::Streams;
    use crate::run::Run;
    use crate::source::SourceSet;
    use model_description::Parameters;

    /// Wraps the IS tilt and records every value it hands out.
    #[derive(Debug, Clone)]
    struct Recorder {
        inner: IsTilt,
        seen: Vec<(Source, f64)>,
    }

    impl Tilt for Recorder {
        fn draw(&mut self, source: Source, z: f64) -> f64 {
            let x = self.inner.draw(source, z);
            self.seen.push((source, x));
            x
        }
        fn clone_box(&self) -> Box<dyn Tilt> {
            Box::new(self.clone())
        }
        fn into_any(self: Box<Self>) -> Box<dyn std::any::Any> {
            self
        }
    }

    #[test]
    fn likelihood_ratio_equals_the_brute_force_density_ratio() {
        // p(x)/q(x) from the run's own draws, with every component's full shift vector
        // built draw by draw: the seam's accumulated form must equal it.
        let p = Parameters::default();
        let cfg =
            Arc::new(ModelConfig::with_options(&p, SourceSet::ALL, Default::default()).unwrap());
        let k_end = 60;
        let lin = Linearisation::new(&cfg, k_end).unwrap();
        for axis in [Axis::Horizontal, Axis::Vertical] {
            let limit = if axis == Axis::Horizontal { 1.5 } else { 1.2 };
            let prop = Arc::new(
                Proposal::new(
                    &lin,
                    axis,
                    limit,
                    &ProposalOptions {
                        directions: 8,
                        defensive: 0.2,
                        crossing_samples: vec![30, k_end],
                    },
                )
                .unwrap(),
            );
            assert!(prop.n_components() > 2);
            let mut checked_shifted = false;
            for run in 0..12 {
                let tilt = prop.tilt(cfg.seed, run);
                checked_shifted |= tilt.shifted();
                let mut streams = Streams::new(cfg.seed, run);
                streams.set_tilt(Box::new(Recorder {
                    inner: tilt,
                    seen: Vec::new(),
                }));
                let mut r = Run::with_streams(cfg.clone(), streams);
                r.step_n(k_end);
                let rec = r
                    .save()
                    .streams
                    .take_tilt()
                    .unwrap()
                    .into_any()
                    .downcast::<Recorder>()
                    .unwrap();
                // The component shift of each draw, from the responses directly.
                let mut counts = [0usize; N_SOURCES];
                let comps: Vec<_> = prop.components.clone();
                let mut dot = vec![0.0; comps.len()];
                let mut norm2 = vec![0.0; comps.len()];
                let cidx = Linearisation::comps(axis);
                for &(s, x) in &rec.seen {
                    let si = s.index();
                    let i = counts[si];
                    counts[si] += 1;
                    for (ci, c) in comps.iter().enumerate() {
                        let km = prop.crossing_samples[c.m] as usize;
                        let resp = if i < lin.n_constant[si] {
                            Some(lin.constant[si][i][km])
                        } else {
                            let rel = i - lin.n_constant[si];
                            let (k, j) = (rel / lin.per_sample[si], rel % lin.per_sample[si]);
                            (k < km).then(|| lin.process[si][j][km - k])
                        };
                        if let Some(e) = resp {
                            let a: f64 =
                                cidx.iter().enumerate().map(|(d, &ix)| c.u[d] * e[ix]).sum();
                            let mu = c.k * a;
                            dot[ci] += mu * x;
                            norm2[ci] += mu * mu;
                        }
                    }
                }
                let q_over_p: f64 = prop.defensive
                    + comps
                        .iter()
                        .enumerate()
                        .map(|(ci, c)| math::exp(c.ln_w + dot[ci] - 0.5 * norm2[ci]))
                        .sum::<f64>();
                let brute = 1.0 / q_over_p;
                let w = rec.inner.weight();
                assert!(
                    (w - brute).abs() <= 1e-9 * brute,
                    "{axis:?} run {run}: {w} vs {brute}"
                );
                // The Gram matrix sums exactly the shifted draws: ½|μ|² matches.
                for (ci, c) in comps.iter().enumerate() {
                    assert!((0.5 * norm2[ci] - c.half_norm2).abs() <= 1e-9 * c.half_norm2.max(1.0));
                }
            }
            assert!(checked_shifted);
        }
    }
}
