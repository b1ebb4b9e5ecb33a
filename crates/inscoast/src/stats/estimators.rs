//! The small estimators and tests the verification suite builds on: least-squares line with
//! standard errors, overlapping Allan variance, sample autocorrelation, Pearson correlation
//! test and the exact binomial test.

use super::moments::{students_t_quantile, students_t_two_sided_p};
use serde::{Deserialize, Serialize};
use statrs::distribution::{Binomial, Discrete};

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

/// The length and the two means of a paired sample; `None` unless both have the same length
/// of at least three (what a line or a correlation with n − 2 degrees of freedom needs).
fn paired_means(a: &[f64], b: &[f64]) -> Option<(usize, f64, f64)> {
    let n = a.len();
    if n < 3 || b.len() != n {
        return None;
    }
    let nf = n as f64;
    Some((n, a.iter().sum::<f64>() / nf, b.iter().sum::<f64>() / nf))
}

/// Least-squares line through (x, y); `None` with fewer than three points or constant x.
pub fn fit_line(x: &[f64], y: &[f64]) -> Option<LineFit> {
    let (n, mx, my) = paired_means(x, y)?;
    let nf = n as f64;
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
/// of y. `None` if m = 0 or the series has fewer than 2m samples. For several cluster sizes
/// of one series, [`overlapping_allan_variances`] sums the series once.
pub fn overlapping_allan_variance(y: &[f64], m: usize) -> Option<f64> {
    overlapping_allan_variances(y, &[m])[0]
}

/// [`overlapping_allan_variance`] of `y` at each cluster size of `ms`, from one running sum.
/// The squares are summed in four interleaved partial sums (term j into sum j mod 4, the
/// four added as (s₀ + s₁) + (s₂ + s₃)): a fixed order, so the result depends on the data
/// alone, and four independent additions per step instead of one long chain.
pub fn overlapping_allan_variances(y: &[f64], ms: &[usize]) -> Vec<Option<f64>> {
    let n = y.len();
    // Running sums in the order of the data.
    let mut x = Vec::with_capacity(n + 1);
    x.push(0.0);
    let mut acc = 0.0;
    for &v in y {
        acc += v;
        x.push(acc);
    }
    ms.iter()
        .map(|&m| {
            if m == 0 || n < 2 * m {
                return None;
            }
            let terms = n - 2 * m + 1;
            let (a, b, c) = (&x[..terms], &x[m..m + terms], &x[2 * m..2 * m + terms]);
            let mut s = [0.0f64; 4];
            let whole = terms / 4 * 4;
            for j in (0..whole).step_by(4) {
                for (l, sl) in s.iter_mut().enumerate() {
                    let d = c[j + l] - 2.0 * b[j + l] + a[j + l];
                    *sl += d * d;
                }
            }
            for j in whole..terms {
                let d = c[j] - 2.0 * b[j] + a[j];
                s[j % 4] += d * d;
            }
            let sum = (s[0] + s[1]) + (s[2] + s[3]);
            let mf = m as f64;
            Some(sum / (2.0 * mf * mf * terms as f64))
        })
        .collect()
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
    let (n, ma, mb) = paired_means(a, b)?;
    let nf = n as f64;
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

#[cfg(test)]
mod tests {
    use super::*;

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
        // Several sizes at once are each size alone (sizes 2m > N give None).
        let ms = [1, 3, 4, 7, 50, 51];
        let all = overlapping_allan_variances(&ramp, &ms);
        for (m, a) in ms.into_iter().zip(all) {
            assert_eq!(a, overlapping_allan_variance(&ramp, m), "m = {m}");
        }
        assert_eq!(overlapping_allan_variance(&ramp, 51), None);
        assert!(overlapping_allan_variance(&ramp, 50).is_some());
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
}
