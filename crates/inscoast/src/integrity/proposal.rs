//! The importance-sampling proposal: a Gaussian mixture of mean shifts of the run's standard
//! normal draws, built from the [`Linearisation`] of the full model. The per-run change of
//! measure and its exact likelihood ratio are in [`super::tilt`].
//!
//! # Design points and the mixture
//! The linearised error at sample K is e = m(K) + A_K x. For a half-plane u·e ≥ L (u a unit
//! direction in the error plane, or ±1 for the vertical) the most likely x is the closed
//! form x* = k A_Kᵀu with k = (L − u·m)/(uᵀG_K u), G_K = A_K A_Kᵀ, reliability index
//! β = (L − u·m)/√(uᵀG_K u). The circle |e| > L is the union of such half-planes, so the
//! proposal is a mixture: for each crossing time K_m (a subset of the estimate times) and
//! each of J equally spaced directions, the shift x*, weighted within its time by the
//! half-plane probability Φ(−β); the times share equally, and a defensive share α₀ of runs
//! is unshifted (it bounds every weight by 1/α₀, so the estimator's variance is finite).
//! The mixture over crossing times serves P_by, whose event is a union over times too.

use super::linearisation::Linearisation;
use crate::campaign::Axis;
use crate::math;
use crate::source::N_SOURCES;
use model_description::ValueError;

/// One mixture component: the design-point shift for direction `u` at crossing time `m`.
#[derive(Debug, Clone, Copy)]
pub(super) struct Component {
    pub(super) m: usize,
    pub(super) u: [f64; 2],
    /// Shift scale k: μ = k Aᵀu.
    pub(super) k: f64,
    /// ½|μ|².
    pub(super) half_norm2: f64,
    pub(super) ln_w: f64,
}

/// How the mixture is built.
#[derive(Debug, Clone, PartialEq)]
pub struct ProposalOptions {
    /// Directions J of the horizontal mixture (the vertical uses ±1).
    pub directions: usize,
    /// Share α₀ of unshifted runs, in (0, 1].
    pub defensive: f64,
    /// Crossing times (IMU samples, ascending, within the linearisation).
    pub crossing_samples: Vec<u64>,
}

/// Times whose best reliability index exceeds this are not targeted: their probability
/// (below about 1e-19) is far outside any risk of interest.
const MAX_BETA: f64 = 9.0;

/// A mixture proposal for the event |error| > `limit_m` on one axis.
#[derive(Debug)]
pub struct Proposal {
    /// Which error the proposal targets.
    pub axis: Axis,
    /// The alert limit (m).
    pub limit_m: f64,
    /// Share of runs drawn from the nominal distribution, in (0, 1], which bounds the weights.
    pub defensive: f64,
    /// Crossing times actually targeted (IMU samples).
    pub crossing_samples: Vec<u64>,
    pub(super) q: usize,
    pub(super) n_constant: [usize; N_SOURCES],
    pub(super) per_sample: [usize; N_SOURCES],
    /// `constant_rows[s][i * M q + m q + c]`: response of constant draw i at K_m.
    pub(super) constant_rows: Vec<Vec<f64>>,
    /// `process[s][j][n q + c]`: response of slot j at lag n.
    pub(super) process: Vec<Vec<Vec<f64>>>,
    pub(super) components: Vec<Component>,
    /// Cumulative selection probabilities of the components (after the defensive share).
    pub(super) cumulative: Vec<f64>,
}

impl Proposal {
    /// The mixture for `axis`, `limit_m` (see the module header).
    pub fn new(
        lin: &Linearisation,
        axis: Axis,
        limit_m: f64,
        opt: &ProposalOptions,
    ) -> Result<Self, ValueError> {
        if !(opt.defensive > 0.0 && opt.defensive <= 1.0) {
            return Err(ValueError::new(
                "defensive",
                opt.defensive.to_string(),
                "must be in (0, 1]",
            ));
        }
        if opt.directions == 0 || opt.directions > 4096 {
            return Err(ValueError::new(
                "directions",
                opt.directions.to_string(),
                "must be in 1..=4096",
            ));
        }
        if let Some(&k) = opt
            .crossing_samples
            .iter()
            .find(|&&k| k == 0 || k > lin.samples)
        {
            return Err(ValueError::new(
                "crossing sample",
                k.to_string(),
                "must be within the linearised duration and after the start",
            ));
        }
        let c = Linearisation::comps(axis);
        let q = c.len();
        let dirs: Vec<[f64; 2]> = match axis {
            Axis::Horizontal => (0..opt.directions)
                .map(|j| {
                    let th = std::f64::consts::TAU * j as f64 / opt.directions as f64;
                    [math::cos(th), math::sin(th)]
                })
                .collect(),
            Axis::Vertical => vec![[1.0, 0.0], [-1.0, 0.0]],
        };
        // Components per time, weighted within the time by Φ(−β); times share equally.
        let mut per_time: Vec<Vec<(Component, f64)>> = Vec::new();
        let mut times = Vec::new();
        for &k in &opt.crossing_samples {
            let g = lin.gram(axis, k);
            let mean = lin.mean[k as usize];
            let mut comps = Vec::new();
            let mut best_beta = f64::INFINITY;
            for u in &dirs {
                let (gu, um) = if q == 2 {
                    (
                        u[0] * (g[0] * u[0] + g[1] * u[1]) + u[1] * (g[2] * u[0] + g[3] * u[1]),
                        u[0] * mean[c[0]] + u[1] * mean[c[1]],
                    )
                } else {
                    (g[0], u[0] * mean[c[0]])
                };
                let b = limit_m - um;
                if gu.is_nan() || b.is_nan() || gu <= 0.0 || b <= 0.0 {
                    continue;
                }
                let beta = b / gu.sqrt();
                best_beta = best_beta.min(beta);
                let kk = b / gu;
                comps.push((
                    Component {
                        m: times.len(),
                        u: *u,
                        k: kk,
                        half_norm2: 0.5 * beta * beta,
                        ln_w: 0.0,
                    },
                    math::norm_sf(beta),
                ));
            }
            if comps.is_empty() || best_beta > MAX_BETA {
                continue;
            }
            times.push(k);
            per_time.push(comps);
        }
        let mut components = Vec::new();
        let share = if per_time.is_empty() {
            0.0
        } else {
            (1.0 - opt.defensive) / per_time.len() as f64
        };
        for comps in per_time {
            let total: f64 = comps.iter().map(|c| c.1).sum();
            for (mut comp, p) in comps {
                let w = share * p / total;
                if w > 0.0 {
                    comp.ln_w = math::log(w);
                    components.push(comp);
                }
            }
        }
        let defensive = if components.is_empty() {
            1.0
        } else {
            opt.defensive
        };
        let mut acc = defensive;
        let cumulative = components
            .iter()
            .map(|c| {
                acc += math::exp(c.ln_w);
                acc
            })
            .collect();
        let mq = times.len() * q;
        let constant_rows = (0..N_SOURCES)
            .map(|s| {
                let mut rows = Vec::with_capacity(lin.constant[s].len() * mq);
                for r in &lin.constant[s] {
                    for &k in &times {
                        for &ci in c {
                            rows.push(r[k as usize][ci]);
                        }
                    }
                }
                rows
            })
            .collect();
        let process = (0..N_SOURCES)
            .map(|s| {
                lin.process[s]
                    .iter()
                    .map(|r| r.iter().flat_map(|e| c.iter().map(|&ci| e[ci])).collect())
                    .collect()
            })
            .collect();
        Ok(Self {
            axis,
            limit_m,
            defensive,
            crossing_samples: times,
            q,
            n_constant: lin.n_constant,
            per_sample: lin.per_sample,
            constant_rows,
            process,
            components,
            cumulative,
        })
    }

    /// SHA-256 (hex) of every number that defines the mixture: runs drawn under proposals
    /// with equal fingerprints are draws of the same measure, which is what combining run
    /// ranges computed on different machines needs (a different build or libm shows here).
    pub fn fingerprint(&self) -> String {
        use sha2::{Digest, Sha256};
        let mut h = Sha256::new();
        let mut f = |x: f64| h.update(x.to_bits().to_le_bytes());
        f(self.limit_m);
        f(self.defensive);
        f(self.q as f64);
        f(if self.axis == Axis::Horizontal {
            0.0
        } else {
            1.0
        });
        for &k in &self.crossing_samples {
            f(k as f64);
        }
        for s in 0..N_SOURCES {
            f(self.n_constant[s] as f64);
            f(self.per_sample[s] as f64);
        }
        for c in &self.components {
            for x in [c.m as f64, c.u[0], c.u[1], c.k, c.half_norm2, c.ln_w] {
                f(x);
            }
        }
        self.cumulative.iter().copied().for_each(&mut f);
        for rows in &self.constant_rows {
            rows.iter().copied().for_each(&mut f);
        }
        for slots in &self.process {
            for r in slots {
                r.iter().copied().for_each(&mut f);
            }
        }
        h.finalize().iter().map(|b| format!("{b:02x}")).collect()
    }

    /// Number of shifted components.
    pub fn n_components(&self) -> usize {
        self.components.len()
    }
}
