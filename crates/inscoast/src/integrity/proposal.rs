//! The importance-sampling proposal: a Gaussian mixture of mean shifts of the run's standard
//! normal draws, derived from the linearised model, and the exact likelihood ratio.
//! One concern over some 600 lines: the three parts below build one proposal and share its
//! layout of draws, so they stay in one file.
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
//!
//! # Exact likelihood ratio
//! With q(x) = α₀ φ(x) + Σ_c w_c φ(x − μ_c) and φ the standard normal density of all the
//! run's draws, p(x)/q(x) = 1 / (α₀ + Σ_c w_c exp(μ_c·x − ½|μ_c|²)). Every μ_c lies in the
//! span of the rows of one A_{K_m}, so μ_c·x = k_c u_c·S_m with S_m = A_{K_m} x accumulated
//! draw by draw at the seam, and |μ_c|² = k_c² u_cᵀ G_m u_c with G_m summed over exactly the
//! draws that are shifted. Nothing is approximated: the ratio is that of the draws the
//! model consumed.

use crate::campaign::Axis;
use crate::config::ModelConfig;
use crate::rng::{Streams, Tilt, stream_key};
use crate::run::Run;
use crate::source::{N_SOURCES, Source};
use model_description::ValueError;
use rand::{Rng, SeedableRng};
use rand_xoshiro::SplitMix64;
use statrs::function::erf::erfc;
use std::sync::Arc;

/// Standard normal upper tail Φ(−β).
pub(crate) fn upper_tail(beta: f64) -> f64 {
    0.5 * erfc(beta * std::f64::consts::FRAC_1_SQRT_2)
}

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
                return Err(ValueError {
                    variable: "source".into(),
                    value: Source::ALL[s].name().into(),
                    rule: "importance sampling needs a fixed number of draws per sample".into(),
                });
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
            return Err(ValueError {
                variable: "duration_s".into(),
                value: (samples as f64 * cfg.dt_s).to_string(),
                rule: "the linearised model is not finite over this duration".into(),
            });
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
    fn comps(axis: Axis) -> &'static [usize] {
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
                let l1 = 0.5 * (a + c) + (0.5 * (a - c)).hypot(b);
                let th = 0.5 * (2.0 * b).atan2(a - c);
                let um = (th.cos() * m[0] + th.sin() * m[1]).abs();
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

/// One mixture component: the design-point shift for direction `u` at crossing time `m`.
#[derive(Debug, Clone, Copy)]
struct Component {
    m: usize,
    u: [f64; 2],
    /// Shift scale k: μ = k Aᵀu.
    k: f64,
    /// ½|μ|².
    half_norm2: f64,
    ln_w: f64,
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
    q: usize,
    n_constant: [usize; N_SOURCES],
    per_sample: [usize; N_SOURCES],
    /// `constant_rows[s][i * M q + m q + c]`: response of constant draw i at K_m.
    constant_rows: Vec<Vec<f64>>,
    /// `process[s][j][n q + c]`: response of slot j at lag n.
    process: Vec<Vec<Vec<f64>>>,
    components: Vec<Component>,
    /// Cumulative selection probabilities of the components (after the defensive share).
    cumulative: Vec<f64>,
}

impl Proposal {
    /// The mixture for `axis`, `limit_m` (see the module header).
    pub fn new(
        lin: &Linearisation,
        axis: Axis,
        limit_m: f64,
        opt: &ProposalOptions,
    ) -> Result<Self, ValueError> {
        let bad = |variable: &str, value: String, rule: &str| ValueError {
            variable: variable.into(),
            value,
            rule: rule.into(),
        };
        if !(opt.defensive > 0.0 && opt.defensive <= 1.0) {
            return Err(bad(
                "defensive",
                opt.defensive.to_string(),
                "must be in (0, 1]",
            ));
        }
        if opt.directions == 0 || opt.directions > 4096 {
            return Err(bad(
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
            return Err(bad(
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
                    [th.cos(), th.sin()]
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
                    upper_tail(beta),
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
                    comp.ln_w = w.ln();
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
                acc += c.ln_w.exp();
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
        terms.push(p.defensive.ln());
        for c in &p.components {
            let s = &self.sums[c.m * q..];
            let us = c.u[0] * s[0] + if q == 2 { c.u[1] * s[1] } else { 0.0 };
            terms.push(c.ln_w + c.k * us - c.half_norm2);
        }
        let top = terms.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let lse = top + terms.iter().map(|t| (t - top).exp()).sum::<f64>().ln();
        (-lse).exp()
    }

    /// Whether this run drew from a shifted component.
    pub fn shifted(&self) -> bool {
        self.shifted
    }
}

#[cfg(test)]
mod tests {
    use super::*;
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
                        .map(|(ci, c)| (c.ln_w + dot[ci] - 0.5 * norm2[ci]).exp())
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
