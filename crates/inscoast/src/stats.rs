//! Streaming statistics shared by the campaign tool and the verification suite: mergeable
//! central moments (mean, variance, skewness, kurtosis, min, max), the Jarque–Bera normality
//! test with its Urzúa small-sample adjustment, χ² confidence intervals for a variance, and
//! the small tests the verification suite builds on: least-squares line with standard errors,
//! overlapping Allan variance, sample autocorrelation, Pearson correlation test and the exact
//! binomial test, and the log-binned histogram of the campaign's percentile bands. One
//! concern (the statistics the crate computes) in one file of small, independent functions.
//!
//! Moments are accumulated with the pairwise update of Pébay (2008), so that chunks can be
//! merged. A merge is exact in real arithmetic but not in floating point: callers that need
//! thread-count independence merge fixed chunks in a fixed order.

use serde::{Deserialize, Serialize};
use statrs::distribution::{Binomial, ChiSquared, ContinuousCDF, Discrete, StudentsT};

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
        (self.m3 / n) / (self.m2 / n).powf(1.5)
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

/// χ²(k) upper-tail probability, from statrs.
pub fn chi2_sf(x: f64, k: f64) -> f64 {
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

/// Ordinary least-squares line y = intercept + slope·x with the classical standard errors.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LineFit {
    /// Points fitted.
    pub n: usize,
    /// Slope.
    pub slope: f64,
    /// Intercept.
    pub intercept: f64,
    /// Standard error of the slope.
    pub se_slope: f64,
    /// Standard error of the intercept.
    pub se_intercept: f64,
    /// Residual variance with n − 2 degrees of freedom.
    pub residual_variance: f64,
}

impl LineFit {
    /// Two-sided (1 − alpha) confidence interval of the slope (Student t, n − 2 df).
    pub fn slope_interval(&self, alpha: f64) -> (f64, f64) {
        let h = students_t_quantile(1.0 - alpha / 2.0, self.n as f64 - 2.0) * self.se_slope;
        (self.slope - h, self.slope + h)
    }
}

/// Least-squares line through (x, y); `None` with fewer than three points or constant x.
pub fn fit_line(x: &[f64], y: &[f64]) -> Option<LineFit> {
    let n = x.len();
    if n < 3 || y.len() != n {
        return None;
    }
    let nf = n as f64;
    let mx = x.iter().sum::<f64>() / nf;
    let my = y.iter().sum::<f64>() / nf;
    let sxx: f64 = x.iter().map(|&a| (a - mx) * (a - mx)).sum();
    if sxx <= 0.0 {
        return None;
    }
    let sxy: f64 = x.iter().zip(y).map(|(&a, &b)| (a - mx) * (b - my)).sum();
    let slope = sxy / sxx;
    let intercept = my - slope * mx;
    let sse: f64 = x
        .iter()
        .zip(y)
        .map(|(&a, &b)| {
            let r = b - intercept - slope * a;
            r * r
        })
        .sum();
    let residual_variance = sse / (nf - 2.0);
    Some(LineFit {
        n,
        slope,
        intercept,
        se_slope: (residual_variance / sxx).sqrt(),
        se_intercept: (residual_variance * (1.0 / nf + mx * mx / sxx)).sqrt(),
        residual_variance,
    })
}

/// Overlapping Allan variance of the rate samples `y` (one per sample period) at a cluster
/// of `m` samples: 1/(2 m² (N − 2m + 1)) Σ (x_{j+2m} − 2x_{j+m} + x_j)², x the running sum
/// of y. `None` if m = 0 or the series has fewer than 2m samples.
pub fn overlapping_allan_variance(y: &[f64], m: usize) -> Option<f64> {
    let n = y.len();
    if m == 0 || n < 2 * m {
        return None;
    }
    // Running sums in the order of the data, so the result does not depend on anything else.
    let mut x = Vec::with_capacity(n + 1);
    x.push(0.0);
    let mut acc = 0.0;
    for &v in y {
        acc += v;
        x.push(acc);
    }
    let terms = n - 2 * m + 1;
    let mut sum = 0.0;
    for j in 0..terms {
        let d = x[j + 2 * m] - 2.0 * x[j + m] + x[j];
        sum += d * d;
    }
    let mf = m as f64;
    Some(sum / (2.0 * mf * mf * terms as f64))
}

/// Sample autocorrelation of `x` at `lag` about a known mean `mean` (not the sample mean,
/// which would bias a strongly correlated series): Σ (x_t − μ)(x_{t+lag} − μ) / Σ (x_t − μ)².
pub fn autocorrelation_about(x: &[f64], lag: usize, mean: f64) -> Option<f64> {
    if lag >= x.len() {
        return None;
    }
    let den: f64 = x.iter().map(|&v| (v - mean) * (v - mean)).sum();
    if den <= 0.0 {
        return None;
    }
    let num: f64 = x
        .iter()
        .zip(&x[lag..])
        .map(|(&a, &b)| (a - mean) * (b - mean))
        .sum();
    Some(num / den)
}

/// Pearson correlation of two equally long samples and the two-sided p-value of H0: ρ = 0
/// (t = r √((n−2)/(1−r²)), Student t with n − 2 df; exact for bivariate normal data).
pub fn pearson_correlation(a: &[f64], b: &[f64]) -> Option<(f64, f64)> {
    let n = a.len();
    if n < 3 || b.len() != n {
        return None;
    }
    let nf = n as f64;
    let ma = a.iter().sum::<f64>() / nf;
    let mb = b.iter().sum::<f64>() / nf;
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (&x, &y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    if saa <= 0.0 || sbb <= 0.0 {
        return None;
    }
    let r = sab / (saa * sbb).sqrt();
    let t = r * ((nf - 2.0) / (1.0 - r * r).max(f64::MIN_POSITIVE)).sqrt();
    Some((r, students_t_two_sided_p(t, nf - 2.0)))
}

/// Exact two-sided binomial test of `k` successes in `n` trials against probability `p`:
/// the total probability of every outcome no more likely than `k` (the method of R's
/// binom.test, with a relative tolerance of 1e-7 for ties).
pub fn binomial_two_sided_p(k: u64, n: u64, p: f64) -> f64 {
    let Ok(d) = Binomial::new(p, n) else {
        return f64::NAN;
    };
    let pk = d.pmf(k);
    let limit = pk * (1.0 + 1e-7);
    let total: f64 = (0..=n).map(|i| d.pmf(i)).filter(|&q| q <= limit).sum();
    total.min(1.0)
}

/// Smallest k with P(X ≤ k) ≥ 1 − alpha for X ~ Binomial(n, p): the one-sided critical count.
pub fn binomial_upper_critical(n: u64, p: f64, alpha: f64) -> u64 {
    let Ok(d) = Binomial::new(p, n) else {
        return n;
    };
    let mut acc = 0.0;
    for k in 0..=n {
        acc += d.pmf(k);
        if acc >= 1.0 - alpha {
            return k;
        }
    }
    n
}

/// Log-binned histogram of non-negative magnitudes (m), for percentile bands that merge
/// exactly: bins are 1/32 of an octave (relative width 1.6–3.1 %) from 2⁻¹⁶ m (15 µm) to
/// 2¹⁶ m (65 km), with an underflow bin (which also holds zeros) and an overflow bin.
/// The bin of a value comes from its floating-point exponent and top mantissa bits, so it is
/// exact and cheap.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct LogHistogram {
    /// Count per bin: underflow (index 0), the interior bins, overflow (last).
    pub counts: Vec<u64>,
}

const OCT_LO: i32 = -16;
const OCT_HI: i32 = 16;
const SUB_BITS: u32 = 5;
const SUB: usize = 1 << SUB_BITS;
/// Interior bins plus underflow (index 0) and overflow (last).
pub(crate) const N_BINS: usize = (OCT_HI - OCT_LO) as usize * SUB + 2;

impl Default for LogHistogram {
    fn default() -> Self {
        Self {
            counts: vec![0; N_BINS],
        }
    }
}

impl LogHistogram {
    /// Bin index of `x` (m): 0 below 2⁻¹⁶ (and for zero, negatives or NaN), last above 2¹⁶.
    #[inline]
    pub fn bin(x: f64) -> usize {
        if x.is_nan() || x < f64::powi(2.0, OCT_LO) {
            return 0;
        }
        if x >= f64::powi(2.0, OCT_HI) {
            return N_BINS - 1;
        }
        let bits = x.to_bits();
        let exp = ((bits >> 52) & 0x7ff) as i32 - 1023;
        let sub = ((bits >> (52 - SUB_BITS)) & (SUB as u64 - 1)) as usize;
        1 + (exp - OCT_LO) as usize * SUB + sub
    }

    /// Lower and upper edge (m) of interior bin `i` (1..N_BINS−1).
    pub fn edges(i: usize) -> (f64, f64) {
        let k = i - 1;
        let octave = f64::powi(2.0, OCT_LO + (k / SUB) as i32);
        let sub = (k % SUB) as f64;
        (
            octave * (1.0 + sub / SUB as f64),
            octave * (1.0 + (sub + 1.0) / SUB as f64),
        )
    }

    /// Counts one magnitude `x` (m).
    #[inline]
    pub fn push(&mut self, x: f64) {
        self.counts[Self::bin(x)] += 1;
    }

    /// Number of values counted.
    pub fn total(&self) -> u64 {
        self.counts.iter().sum()
    }

    /// Adds the counts of `o`: exact, so merging in any order gives the same histogram.
    pub fn merge(&mut self, o: &LogHistogram) {
        for (a, b) in self.counts.iter_mut().zip(&o.counts) {
            *a += b;
        }
    }

    /// The `p`-quantile (0 ≤ p ≤ 1): linear interpolation inside the bin where the
    /// cumulative count reaches p·n, clamped to the exact `min`/`max` of the values. Its
    /// error is below the bin's relative width (≤ 3.1 %).
    pub fn quantile(&self, p: f64, min: f64, max: f64) -> f64 {
        let n = self.total();
        if n == 0 || min.partial_cmp(&max).is_none_or(|o| o.is_gt()) {
            return f64::NAN;
        }
        let target = p.clamp(0.0, 1.0) * n as f64;
        let mut below = 0u64;
        for (i, &c) in self.counts.iter().enumerate() {
            if c == 0 {
                continue;
            }
            if (below + c) as f64 >= target {
                let (lo, hi) = if i == 0 {
                    (min, min)
                } else if i == N_BINS - 1 {
                    (max, max)
                } else {
                    let (lo, hi) = Self::edges(i);
                    (lo.max(min), hi.min(max))
                };
                let frac = ((target - below as f64) / c as f64).clamp(0.0, 1.0);
                return (lo + (hi - lo) * frac).clamp(min, max);
            }
            below += c;
        }
        max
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
                    (t * 0.37).sin() * 1e3,
                    1e-9 * t * t - 0.5,
                    match i {
                        7 => f64::NAN,
                        11 => f64::INFINITY,
                        13 => f64::NEG_INFINITY,
                        _ => (t * 1.7).cos().exp(),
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
        assert!((chi2_sf(3.0, 2.0) - (-1.5f64).exp()).abs() < 1e-12);
        // A two-point sample has S = 0, K = 1: JB = n/6 · 1 = n/6.
        let xs: Vec<f64> = (0..600)
            .map(|i| if i % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        let jb = jarque_bera(&xs);
        assert!((jb.statistic - 100.0).abs() < 1e-9);
        assert!(jb.rejects(0.05));
    }

    #[test]
    fn line_fit_recovers_an_exact_line_and_textbook_errors() {
        let x = [1.0, 2.0, 3.0, 4.0, 5.0];
        let y: Vec<f64> = x.iter().map(|v| 2.0 + 0.5 * v).collect();
        let f = fit_line(&x, &y).unwrap();
        assert!((f.slope - 0.5).abs() < 1e-14 && (f.intercept - 2.0).abs() < 1e-14);
        assert!(f.se_slope < 1e-12);
        // y = 1, 3, 2, 5, 4 on x = 1..5 by hand: ŷ = 0.6 + 0.8x, SSE = 3.6, s² = 3.6/3 = 1.2,
        // Sxx = 10, se(slope) = √(1.2/10).
        let f = fit_line(&x, &[1.0, 3.0, 2.0, 5.0, 4.0]).unwrap();
        assert!((f.slope - 0.8).abs() < 1e-12);
        assert!((f.se_slope - (1.2f64 / 10.0).sqrt()).abs() < 1e-12);
        // t(3) 97.5 % quantile is 3.182446.
        let (lo, hi) = f.slope_interval(0.05);
        assert!((hi - lo - 2.0 * 3.182_446 * f.se_slope).abs() < 1e-5);
    }

    #[test]
    fn allan_variance_of_a_ramp_and_of_an_alternating_series() {
        // A constant has zero Allan variance; a linear ramp y_k = k has AVAR = m²/2.
        assert_eq!(overlapping_allan_variance(&[3.0; 50], 5), Some(0.0));
        let ramp: Vec<f64> = (0..100).map(|k| k as f64).collect();
        let a = overlapping_allan_variance(&ramp, 4).unwrap();
        assert!((a - 8.0).abs() < 1e-9, "{a}");
        // ±1 alternating, m = 1: consecutive differences are ±2, AVAR = 4/2 = 2.
        let alt: Vec<f64> = (0..101)
            .map(|k| if k % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        assert!((overlapping_allan_variance(&alt, 1).unwrap() - 2.0).abs() < 1e-12);
        assert_eq!(overlapping_allan_variance(&alt, 0), None);
    }

    #[test]
    fn autocorrelation_correlation_and_binomial_by_hand() {
        let x = [1.0, -1.0, 1.0, -1.0];
        assert!((autocorrelation_about(&x, 1, 0.0).unwrap() + 0.75).abs() < 1e-12);
        let (r, p) = pearson_correlation(&[1.0, 2.0, 3.0, 4.0], &[2.0, 4.1, 5.9, 8.0]).unwrap();
        assert!(r > 0.99 && p < 0.01);
        // Binomial(10, 0.5), k = 2: P(X ≤ 2) + P(X ≥ 8) = 2·56/1024.
        assert!((binomial_two_sided_p(2, 10, 0.5) - 112.0 / 1024.0).abs() < 1e-12);
        assert!((binomial_two_sided_p(5, 10, 0.5) - 1.0).abs() < 1e-12);
        // Binomial(10, 0.5): P(X ≤ 7) = 968/1024 = 0.945 < 0.95 ≤ P(X ≤ 8) = 1013/1024.
        assert_eq!(binomial_upper_critical(10, 0.5, 0.05), 8);
    }

    #[test]
    fn histogram_bins_are_ordered_and_quantiles_close() {
        let mut last = 0;
        let mut x = 1e-6;
        while x < 1e6 {
            let b = LogHistogram::bin(x);
            assert!(b >= last, "bins must not decrease: {x}");
            if b > 0 && b < N_BINS - 1 {
                let (lo, hi) = LogHistogram::edges(b);
                assert!(lo <= x && x < hi, "{x} not in [{lo}, {hi})");
            }
            last = b;
            x *= 1.001;
        }
        assert_eq!(LogHistogram::bin(0.0), 0);
        assert_eq!(LogHistogram::bin(f64::NAN), 0);
        assert_eq!(LogHistogram::bin(1e9), N_BINS - 1);
        // Quantiles of 1..=1000 against the exact order statistics.
        let mut h = LogHistogram::default();
        (1..=1000).for_each(|i| h.push(i as f64));
        for (p, exact) in [(0.05, 50.0), (0.5, 500.0), (0.95, 950.0)] {
            let q = h.quantile(p, 1.0, 1000.0);
            assert!((q - exact).abs() / exact < 0.031, "p = {p}: {q} vs {exact}");
        }
    }
}
