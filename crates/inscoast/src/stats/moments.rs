//! Mergeable central moments (mean, variance, skewness, kurtosis, min, max), the
//! Jarque–Bera normality test with its Urzúa small-sample adjustment, and the χ² and
//! Student-t distribution functions the tests on moments read their p-values from.
//!
//! Moments are accumulated with the pairwise update of Pébay (2008), so that chunks can be
//! merged. A merge is exact in real arithmetic but not in floating point: callers that need
//! thread-count independence merge fixed chunks in a fixed order.

use crate::math;
use serde::{Deserialize, Serialize};
use statrs::distribution::{ChiSquared, ContinuousCDF, StudentsT};

/// Count, mean, central moment sums M2..M4, min and max of a stream of numbers.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Moments {
    /// Samples added.
    pub n: u64,
    /// Running mean.
    pub mean: f64,
    /// Sum of squared deviations from the mean.
    pub m2: f64,
    /// Sum of cubed deviations.
    pub m3: f64,
    /// Sum of fourth-power deviations.
    pub m4: f64,
    /// Smallest sample (∞ when empty).
    pub min: f64,
    /// Largest sample (−∞ when empty).
    pub max: f64,
}

impl Default for Moments {
    fn default() -> Self {
        Self {
            n: 0,
            mean: 0.0,
            m2: 0.0,
            m3: 0.0,
            m4: 0.0,
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
        }
    }
}

/// One value into the running mean and central moment sums `[mean, M2, M3, M4]`, with
/// n − 1 and n the counts before and after (as f64).
#[inline(always)]
fn push_central(n1: f64, n: f64, x: f64, [mean, m2, m3, m4]: [f64; 4]) -> [f64; 4] {
    let delta = x - mean;
    let dn = delta / n;
    let dn2 = dn * dn;
    let term1 = delta * dn * n1;
    [
        mean + dn,
        m2 + term1,
        m3 + (term1 * dn * (n - 2.0) - 3.0 * dn * m2),
        m4 + (term1 * dn2 * (n * n - 3.0 * n + 3.0) + 6.0 * dn2 * m2 - 4.0 * dn * m3),
    ]
}

/// `K` streams of [`Moments`] that always receive their values together (the components of
/// one run at one time), kept field by field so that one push updates all `K` in the lanes
/// of a vector. Stream k gets exactly the bits `Moments::push` would give it.
#[derive(Debug, Clone, Copy)]
pub struct MomentsK<const K: usize> {
    n: u64,
    mean: [f64; K],
    m2: [f64; K],
    m3: [f64; K],
    m4: [f64; K],
    min: [f64; K],
    max: [f64; K],
}

impl<const K: usize> Default for MomentsK<K> {
    fn default() -> Self {
        let m = Moments::new();
        Self {
            n: 0,
            mean: [m.mean; K],
            m2: [m.m2; K],
            m3: [m.m3; K],
            m4: [m.m4; K],
            min: [m.min; K],
            max: [m.max; K],
        }
    }
}

impl<const K: usize> MomentsK<K> {
    /// Adds `x[k]` to stream k.
    #[inline(always)]
    pub fn push(&mut self, x: [f64; K]) {
        let n1 = self.n as f64;
        self.n += 1;
        let n = self.n as f64;
        // k indexes the seven field arrays and `x` alike.
        #[allow(clippy::needless_range_loop)]
        for k in 0..K {
            let c = [self.mean[k], self.m2[k], self.m3[k], self.m4[k]];
            [self.mean[k], self.m2[k], self.m3[k], self.m4[k]] = push_central(n1, n, x[k], c);
            self.min[k] = self.min[k].min(x[k]);
            self.max[k] = self.max[k].max(x[k]);
        }
    }

    /// The `K` streams as [`Moments`].
    pub fn to_moments(&self) -> [Moments; K] {
        std::array::from_fn(|k| Moments {
            n: self.n,
            mean: self.mean[k],
            m2: self.m2[k],
            m3: self.m3[k],
            m4: self.m4[k],
            min: self.min[k],
            max: self.max[k],
        })
    }
}

impl Moments {
    /// No samples yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Moments of a slice.
    pub fn of(xs: &[f64]) -> Self {
        let mut m = Self::new();
        for &x in xs {
            m.push(x);
        }
        m
    }

    /// Adds one value.
    #[inline]
    pub fn push(&mut self, x: f64) {
        let n1 = self.n as f64;
        self.n += 1;
        let n = self.n as f64;
        let c = [self.mean, self.m2, self.m3, self.m4];
        [self.mean, self.m2, self.m3, self.m4] = push_central(n1, n, x, c);
        self.min = self.min.min(x);
        self.max = self.max.max(x);
    }

    /// Combines two sets of moments as if all values had been pushed into one.
    pub fn merge(&self, o: &Moments) -> Moments {
        if self.n == 0 {
            return *o;
        }
        if o.n == 0 {
            return *self;
        }
        let (na, nb) = (self.n as f64, o.n as f64);
        let n = na + nb;
        let d = o.mean - self.mean;
        let d2 = d * d;
        let m2 = self.m2 + o.m2 + d2 * na * nb / n;
        let m3 = self.m3
            + o.m3
            + d * d2 * na * nb * (na - nb) / (n * n)
            + 3.0 * d * (na * o.m2 - nb * self.m2) / n;
        let m4 = self.m4
            + o.m4
            + d2 * d2 * na * nb * (na * na - na * nb + nb * nb) / (n * n * n)
            + 6.0 * d2 * (na * na * o.m2 + nb * nb * self.m2) / (n * n)
            + 4.0 * d * (na * o.m3 - nb * self.m3) / n;
        Moments {
            n: self.n + o.n,
            mean: self.mean + d * nb / n,
            m2,
            m3,
            m4,
            min: self.min.min(o.min),
            max: self.max.max(o.max),
        }
    }

    /// Unbiased sample variance (n − 1).
    pub fn variance(&self) -> f64 {
        if self.n < 2 {
            return f64::NAN;
        }
        self.m2 / (self.n as f64 - 1.0)
    }

    /// Sample standard deviation (n − 1).
    pub fn std_dev(&self) -> f64 {
        self.variance().sqrt()
    }

    /// Mean of squares about zero, from the moments (for RMS of signed errors).
    pub fn mean_square(&self) -> f64 {
        self.m2 / self.n as f64 + self.mean * self.mean
    }

    /// Root mean square about zero.
    pub fn rms(&self) -> f64 {
        self.mean_square().sqrt()
    }

    /// Skewness from biased moments, m3 / m2^1.5 (as in Jarque–Bera).
    pub fn skewness(&self) -> f64 {
        let n = self.n as f64;
        (self.m3 / n) / math::pow(self.m2 / n, 1.5)
    }

    /// Kurtosis (not excess) from biased moments, m4 / m2².
    pub fn kurtosis(&self) -> f64 {
        let n = self.n as f64;
        (self.m4 / n) / ((self.m2 / n) * (self.m2 / n))
    }
}

/// Result of a Jarque–Bera test.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JarqueBera {
    /// Sample size.
    pub n: u64,
    /// Sample skewness S.
    pub skewness: f64,
    /// Sample kurtosis K (3 for a normal distribution).
    pub kurtosis: f64,
    /// JB = n/6 · (S² + (K − 3)²/4).
    pub statistic: f64,
    /// P(χ²(2) ≥ JB) = exp(−JB/2).
    pub p_value: f64,
    /// Urzúa (1996) adjusted statistic (exact small-sample mean and variance of S and K).
    pub statistic_urzua: f64,
    /// P-value of the Urzúa statistic (χ²(2)).
    pub p_value_urzua: f64,
}

impl JarqueBera {
    /// Whether normality is rejected at significance level `alpha` (plain JB).
    pub fn rejects(&self, alpha: f64) -> bool {
        self.p_value < alpha
    }
}

/// χ²(k) upper-tail probability. For k = 2 (the Jarque–Bera tests) its closed form
/// e^(−x/2): exact in the far tail, where 1 − cdf cancels, and the same bits on every CPU;
/// otherwise from statrs.
pub fn chi2_sf(x: f64, k: f64) -> f64 {
    if k == 2.0 && x >= 0.0 {
        return math::exp(-0.5 * x);
    }
    match ChiSquared::new(k) {
        Ok(d) => 1.0 - d.cdf(x),
        Err(_) => f64::NAN,
    }
}

/// χ²(k) quantile, from statrs.
pub fn chi2_quantile(p: f64, k: f64) -> f64 {
    match ChiSquared::new(k) {
        Ok(d) => d.inverse_cdf(p),
        Err(_) => f64::NAN,
    }
}

/// Jarque–Bera test of normality from accumulated moments.
pub fn jarque_bera_moments(m: &Moments) -> JarqueBera {
    let n = m.n as f64;
    let s = m.skewness();
    let k = m.kurtosis();
    let statistic = n / 6.0 * (s * s + (k - 3.0) * (k - 3.0) / 4.0);
    // Urzúa: E[S²]-free standardisation with the exact finite-n moments of S and K.
    let var_s = 6.0 * (n - 2.0) / ((n + 1.0) * (n + 3.0));
    let mean_k = 3.0 * (n - 1.0) / (n + 1.0);
    let var_k = 24.0 * n * (n - 2.0) * (n - 3.0) / ((n + 1.0) * (n + 1.0) * (n + 3.0) * (n + 5.0));
    let statistic_urzua = s * s / var_s + (k - mean_k) * (k - mean_k) / var_k;
    JarqueBera {
        n: m.n,
        skewness: s,
        kurtosis: k,
        statistic,
        p_value: chi2_sf(statistic, 2.0),
        statistic_urzua,
        p_value_urzua: chi2_sf(statistic_urzua, 2.0),
    }
}

/// Jarque–Bera test of a sample.
pub fn jarque_bera(xs: &[f64]) -> JarqueBera {
    jarque_bera_moments(&Moments::of(xs))
}

/// Two-sided (1 − alpha) confidence interval for σ² given a sample variance `s2` (n − 1
/// denominator) of `n` normal values: [(n−1)s²/χ²_{1−α/2}, (n−1)s²/χ²_{α/2}].
pub fn variance_interval(s2: f64, n: u64, alpha: f64) -> (f64, f64) {
    let k = n as f64 - 1.0;
    (
        k * s2 / chi2_quantile(1.0 - alpha / 2.0, k),
        k * s2 / chi2_quantile(alpha / 2.0, k),
    )
}

/// Student t quantile with `df` degrees of freedom, from statrs.
pub fn students_t_quantile(p: f64, df: f64) -> f64 {
    match StudentsT::new(0.0, 1.0, df) {
        Ok(d) => d.inverse_cdf(p),
        Err(_) => f64::NAN,
    }
}

/// Two-sided p-value of a Student t statistic with `df` degrees of freedom.
pub fn students_t_two_sided_p(t: f64, df: f64) -> f64 {
    match StudentsT::new(0.0, 1.0, df) {
        Ok(d) => 2.0 * (1.0 - d.cdf(t.abs())),
        Err(_) => f64::NAN,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moments_k_are_k_moments_bit_for_bit() {
        // Values of very different scales, signs, and a NaN and infinities (min/max ignore NaN).
        let xs: Vec<[f64; 3]> = (0..500)
            .map(|i| {
                let t = i as f64;
                [
                    math::sin(t * 0.37) * 1e3,
                    1e-9 * t * t - 0.5,
                    match i {
                        7 => f64::NAN,
                        11 => f64::INFINITY,
                        13 => f64::NEG_INFINITY,
                        _ => math::exp(math::cos(t * 1.7)),
                    },
                ]
            })
            .collect();
        let mut k = MomentsK::<3>::default();
        let mut one = [Moments::new(); 3];
        for (j, x) in xs.iter().enumerate() {
            k.push(*x);
            for (m, &v) in one.iter_mut().zip(x) {
                m.push(v);
            }
            if j < 7 || j % 97 == 0 {
                let got = k.to_moments();
                for (a, b) in got.iter().zip(&one) {
                    assert_eq!(a.n, b.n);
                    for (u, v) in [
                        (a.mean, b.mean),
                        (a.m2, b.m2),
                        (a.m3, b.m3),
                        (a.m4, b.m4),
                        (a.min, b.min),
                        (a.max, b.max),
                    ] {
                        assert_eq!(u.to_bits(), v.to_bits(), "after {} values", j + 1);
                    }
                }
            }
        }
    }

    #[test]
    fn merge_equals_push_all() {
        let xs: Vec<f64> = (0..1000)
            .map(|i| ((i * 7919) % 1013) as f64 / 97.0)
            .collect();
        let all = Moments::of(&xs);
        let merged = Moments::of(&xs[..333]).merge(&Moments::of(&xs[333..]));
        for (a, b) in [
            (all.mean, merged.mean),
            (all.m2, merged.m2),
            (all.m3, merged.m3),
            (all.m4, merged.m4),
        ] {
            assert!((a - b).abs() <= 1e-9 * a.abs().max(1.0), "{a} vs {b}");
        }
        assert_eq!(all.min, merged.min);
        assert_eq!(all.max, merged.max);
    }

    #[test]
    fn jb_p_value_is_the_chi2_2_tail() {
        // For χ²(2), P(X > x) = exp(−x/2); the study's critical value at 5 % is 5.991.
        assert!((chi2_sf(5.991, 2.0) - 0.05).abs() < 1e-4);
        assert!((chi2_sf(3.0, 2.0) - math::exp(-1.5f64)).abs() < 1e-12);
        // A two-point sample has S = 0, K = 1: JB = n/6 · 1 = n/6.
        let xs: Vec<f64> = (0..600)
            .map(|i| if i % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        let jb = jarque_bera(&xs);
        assert!((jb.statistic - 100.0).abs() < 1e-9);
        assert!(jb.rejects(0.05));
    }
}
