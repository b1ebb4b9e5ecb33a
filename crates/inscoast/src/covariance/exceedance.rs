//! Probability that a 2-D Gaussian error lies outside a circle: P(|x| > L) for x ~ N(μ, Σ)
//! with unequal principal σ and a mean — the horizontal error of the INS, whose north and
//! east σ differ, so the Rayleigh law (equal σ, zero mean) is only a special case.
//!
//! Method: rotate to the principal axes (σ₁ ≥ σ₂, mean m₁, m₂) and write
//!   P(outside) = P(|x₁| > L) + ∫_{−L}^{L} φ(x₁; m₁, σ₁) [Φ((m₂ − s)/σ₂) + Φ((−s − m₂)/σ₂)] dx₁,
//! s = √(L² − x₁²). The outside probability is summed directly (not 1 − P(inside)), so a
//! probability of 1e-12 keeps its digits. The substitution x₁ = L sin θ removes the square
//! root's endpoint singularity; the integral is adaptive Gauss–Kronrod (7/15) over panels
//! split where the integrand changes scale (the peak of φ and its ±σ₁ multiples, the edge
//! s = |m₂| of the inner factor). Degenerate σ₂ = 0 and σ₁ = σ₂ = 0 are done exactly.

use crate::math::{self, norm_cdf};
use nalgebra::{Matrix2, Vector2};
use std::f64::consts::{FRAC_PI_2, PI};

/// P(|x| > `radius_m`) for a 2-D Gaussian with `mean` and covariance `cov` (m, m²).
///
/// `cov` must be symmetric positive semi-definite (its symmetric part is used); a
/// non-finite input or a clearly negative eigenvalue gives NaN. A negative radius gives 1
/// (every point is farther than it), a zero radius gives 1 unless the distribution is a
/// point mass at the origin.
pub fn prob_outside_circle(mean: Vector2<f64>, cov: Matrix2<f64>, radius_m: f64) -> f64 {
    if radius_m.is_nan() || mean.iter().chain(cov.iter()).any(|x| !x.is_finite()) {
        return f64::NAN;
    }
    if radius_m < 0.0 {
        return 1.0;
    }
    let (a, b, c) = (cov[(0, 0)], 0.5 * (cov[(0, 1)] + cov[(1, 0)]), cov[(1, 1)]);
    let l1 = 0.5 * (a + c) + math::hypot(0.5 * (a - c), b);
    // The small eigenvalue from the determinant: no cancellation when Σ is nearly singular.
    let det = a * c - b * b;
    let l2 = if l1 > 0.0 { det / l1 } else { 0.0 };
    let scale = l1.abs().max(f64::MIN_POSITIVE);
    if l1 < 0.0 || l2 < -1e-12 * scale || a < 0.0 || c < 0.0 {
        return f64::NAN;
    }
    let (s1, s2) = (l1.sqrt(), l2.max(0.0).sqrt());
    // Major axis direction.
    let theta = 0.5 * math::atan2(2.0 * b, a - c);
    let (sn, cs) = math::sin_cos(theta);
    let m1 = cs * mean.x + sn * mean.y;
    let m2 = -sn * mean.x + cs * mean.y;
    outside_principal(m1, s1, m2, s2, radius_m)
}

/// P(x₁² + x₂² > L²) for independent x₁ ~ N(m₁, σ₁²), x₂ ~ N(m₂, σ₂²), σ₁ ≥ σ₂ ≥ 0.
fn outside_principal(m1: f64, s1: f64, m2: f64, s2: f64, l: f64) -> f64 {
    if s1 == 0.0 {
        // Point mass.
        return if math::hypot(m1, m2) > l { 1.0 } else { 0.0 };
    }
    // P(|x₁| > w) for the 1-D Gaussian of the major axis.
    let tails = |w: f64| norm_cdf((-w - m1) / s1) + norm_cdf((m1 - w) / s1);
    if s2 <= 1e-6 * l {
        // The distribution lies on the line x₂ = m₂ (for σ₂ ≤ 1e-6 L the spread across it
        // changes P only at second order, ~(σ₂/L)² ≤ 1e-12, far below what the integral
        // could resolve: its integrand's rounding grows as L/σ₂).
        return if m2.abs() >= l {
            1.0
        } else {
            tails((l * l - m2 * m2).sqrt())
        };
    }
    if l == 0.0 {
        return 1.0;
    }
    let norm = 1.0 / (s1 * (2.0 * PI).sqrt());
    let g = |th: f64| -> f64 {
        let (st, ct) = math::sin_cos(th);
        let x = l * st;
        let s = l * ct.max(0.0);
        let z = (x - m1) / s1;
        let dens = norm * math::exp(-0.5 * z * z);
        if dens == 0.0 {
            return 0.0;
        }
        dens * s.max(0.0) * (norm_cdf((m2 - s) / s2) + norm_cdf((-s - m2) / s2))
    };
    // Panels: where φ peaks and its σ multiples, where the inner factor steps.
    let mut cuts = vec![-FRAC_PI_2, FRAC_PI_2];
    for k in [
        -12.0, -8.0, -5.0, -3.0, -2.0, -1.0, 0.0, 1.0, 2.0, 3.0, 5.0, 8.0, 12.0,
    ] {
        let x = m1 + k * s1;
        if x.abs() < l {
            cuts.push(math::asin(x / l));
        }
    }
    if m2.abs() < l {
        let t = math::acos(m2.abs() / l);
        for d in [-3.0, 0.0, 3.0] {
            // θ where s = |m₂| ± 3σ₂, i.e. the inner factor's transition.
            let c = ((m2.abs() + d * s2) / l).clamp(-1.0, 1.0);
            let tt = math::acos(c);
            cuts.push(tt);
            cuts.push(-tt);
        }
        cuts.push(t);
        cuts.push(-t);
    }
    cuts.retain(|x| x.is_finite());
    cuts.sort_by(f64::total_cmp);
    cuts.dedup();
    let outer = tails(l);
    let first: Vec<(f64, f64)> = cuts.windows(2).map(|w| gk15(&g, w[0], w[1])).collect();
    let estimate: f64 = first.iter().map(|x| x.0).sum();
    // Relative 1e-11 of the answer (P is an output, not an input to further arithmetic).
    let tol = 1e-11 * (outer + estimate.abs()) + 1e-300;
    let inner: f64 = cuts
        .windows(2)
        .zip(&first)
        .map(|(w, &ke)| refine(&g, w[0], w[1], ke, tol * (w[1] - w[0]) / PI, 0))
        .sum();
    (outer + inner).min(1.0)
}

/// Gauss–Kronrod 7/15 nodes (QUADPACK qk15), abscissae on [0, 1] of the half interval.
#[allow(clippy::excessive_precision)] // QUADPACK's published digits, kept verbatim.
const XGK: [f64; 8] = [
    0.991_455_371_120_812_639_206_854_697_526_329,
    0.949_107_912_342_758_524_526_189_684_047_851,
    0.864_864_423_359_769_072_789_712_788_640_926,
    0.741_531_185_599_394_439_863_864_773_280_788,
    0.586_087_235_467_691_130_294_144_845_693_013,
    0.405_845_151_377_397_166_906_606_412_076_961,
    0.207_784_955_007_898_467_600_689_403_773_245,
    0.0,
];
#[allow(clippy::excessive_precision)] // QUADPACK's published digits, kept verbatim.
const WGK: [f64; 8] = [
    0.022_935_322_010_529_224_963_732_008_058_970,
    0.063_092_092_629_978_553_290_700_663_189_204,
    0.104_790_010_322_250_183_839_876_322_541_518,
    0.140_653_259_715_525_918_745_189_590_510_238,
    0.169_004_726_639_267_902_826_583_426_598_550,
    0.190_350_578_064_785_409_913_256_402_421_014,
    0.204_432_940_075_298_892_414_161_999_234_649,
    0.209_482_141_084_727_828_012_999_174_891_714,
];
/// Gauss 7-point weights for XGK[1], XGK[3], XGK[5], XGK[7].
#[allow(clippy::excessive_precision)] // QUADPACK's published digits, kept verbatim.
const WG: [f64; 4] = [
    0.129_484_966_168_869_693_270_611_432_679_082,
    0.279_705_391_489_276_667_901_467_771_423_780,
    0.381_830_050_505_118_944_950_369_775_488_975,
    0.417_959_183_673_469_387_755_102_040_816_327,
];

/// (Kronrod estimate, |Kronrod − Gauss|) of ∫_a^b g.
fn gk15(g: &impl Fn(f64) -> f64, a: f64, b: f64) -> (f64, f64) {
    let c = 0.5 * (a + b);
    let h = 0.5 * (b - a);
    let fc = g(c);
    let mut k = WGK[7] * fc;
    let mut gs = WG[3] * fc;
    for i in 0..7 {
        let d = h * XGK[i];
        let s = g(c - d) + g(c + d);
        k += WGK[i] * s;
        if i % 2 == 1 {
            gs += WG[i / 2] * s;
        }
    }
    (k * h, ((k - gs) * h).abs())
}

/// Adaptive bisection of a panel whose GK15 result `(k, err)` is already known.
fn refine(
    g: &impl Fn(f64) -> f64,
    a: f64,
    b: f64,
    (k, err): (f64, f64),
    tol: f64,
    depth: u32,
) -> f64 {
    // The relative floor stops the recursion chasing rounding noise: near a steep inner
    // step, s = L cos θ carries an absolute error ~1e-16 L, i.e. a relative error of
    // ~1e-16 L/σ₂ in the integrand, which no subdivision can remove.
    if err <= tol || err <= 1e-9 * k.abs() || depth >= 30 {
        return k;
    }
    let m = 0.5 * (a + b);
    refine(g, a, m, gk15(g, a, m), 0.5 * tol, depth + 1)
        + refine(g, m, b, gk15(g, m, b), 0.5 * tol, depth + 1)
}

#[cfg(test)]
fn adaptive(g: &impl Fn(f64) -> f64, a: f64, b: f64, tol: f64, depth: u32) -> f64 {
    refine(g, a, b, gk15(g, a, b), tol, depth)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};
    use rand_xoshiro::SplitMix64;

    #[test]
    fn kronrod_rule_integrates_polynomials() {
        // K15 is exact to degree 22, G7 to degree 13.
        let (k, _) = gk15(&|x: f64| x.powi(22) + 3.0 * x.powi(5), -1.0, 1.0);
        assert!((k - 2.0 / 23.0).abs() < 1e-15, "{k}");
        let (k, e) = gk15(&|x: f64| x.powi(12), 0.0, 2.0);
        assert!(
            (k - 2f64.powi(13) / 13.0).abs() < 1e-10 && e < 1e-9,
            "{k} {e}"
        );
    }

    #[test]
    fn rayleigh_law_for_equal_sigma_and_zero_mean() {
        // P(|x| > L) = exp(−L²/2σ²), down to the far tail.
        for &sigma in &[0.3, 1.0, 7.5] {
            for &k in &[0.0, 0.1, 0.5, 1.0, 2.0, 3.0, 5.0, 8.0] {
                let l = k * sigma;
                let cov = Matrix2::identity() * sigma * sigma;
                let p = prob_outside_circle(Vector2::zeros(), cov, l);
                let want = math::exp(-0.5 * k * k);
                assert!(
                    (p - want).abs() <= 1e-9 * want,
                    "σ {sigma}, L {l}: {p} vs {want}"
                );
            }
        }
    }

    #[test]
    fn one_dimensional_limits_are_exact() {
        // σ₂ = 0 exactly, and a tiny σ₂ tends to it.
        let (m, s, l) = (Vector2::new(1.0, 0.5), 2.0, 3.0);
        let cov = Matrix2::new(s * s, 0.0, 0.0, 0.0);
        let w = (l * l - 0.25f64).sqrt();
        let exact = norm_cdf((-w - 1.0) / s) + norm_cdf((1.0 - w) / s);
        let p = prob_outside_circle(m, cov, l);
        assert!((p - exact).abs() < 1e-15, "{p} vs {exact}");
        for (s2, tol) in [(1e-4, 1e-8), (1e-5, 1e-9)] {
            // Through the integral, just above the line threshold: converges to the line.
            let tiny = Matrix2::new(s * s, 0.0, 0.0, (s2 * l) * (s2 * l));
            let p = prob_outside_circle(m, tiny, l);
            assert!((p - exact).abs() < tol, "σ₂ = {s2} L: {p} vs {exact}");
        }
        // Rotated: the same line along the diagonal.
        let r = nalgebra::Rotation2::new(0.7);
        let pr = prob_outside_circle(r * m, r.matrix() * cov * r.matrix().transpose(), l);
        assert!((pr - exact).abs() < 1e-12, "{pr} vs {exact}");
        // Point mass.
        assert_eq!(prob_outside_circle(m, Matrix2::zeros(), 1.0), 1.0);
        assert_eq!(prob_outside_circle(m, Matrix2::zeros(), 2.0), 0.0);
    }

    #[test]
    fn bad_input_gives_nan_or_the_trivial_answer() {
        let c = Matrix2::identity();
        assert!(prob_outside_circle(Vector2::zeros(), c, f64::NAN).is_nan());
        assert!(prob_outside_circle(Vector2::new(f64::INFINITY, 0.0), c, 1.0).is_nan());
        assert!(
            prob_outside_circle(Vector2::zeros(), Matrix2::new(1.0, 2.0, 2.0, 1.0), 1.0).is_nan()
        );
        assert_eq!(prob_outside_circle(Vector2::zeros(), c, -1.0), 1.0);
        assert_eq!(prob_outside_circle(Vector2::zeros(), c, 0.0), 1.0);
    }

    /// Brute-force Monte Carlo of an unequal-σ, correlated, offset Gaussian. Significance:
    /// each comparison allows 5 binomial standard errors, a false failure probability of
    /// 6e-7 per case (normal approximation, n p (1 − p) ≥ 1e3 here).
    #[test]
    fn agrees_with_monte_carlo_for_unequal_sigma_and_a_mean() {
        let cases = [
            (Vector2::new(0.0, 0.0), [4.0f64, 1.0, 0.3], 2.0),
            (Vector2::new(1.5, -0.7), [9.0, 0.25, -0.2], 3.5),
            (Vector2::new(-2.0, 3.0), [1.0, 2.5, 0.9], 4.0),
            (Vector2::new(0.5, 0.5), [0.04, 30.0, 0.0], 6.0),
        ];
        let mut rng = SplitMix64::seed_from_u64(0x5EED_C0DE);
        let n = 1_000_000;
        for (mean, [sxx, syy, rho], l) in cases {
            let sxy = rho * (sxx * syy).sqrt();
            let cov = Matrix2::new(sxx, sxy, sxy, syy);
            let p = prob_outside_circle(mean, cov, l);
            let chol = cov.cholesky().expect("positive definite").l();
            let mut hits = 0u64;
            for _ in 0..n {
                let z = Vector2::new(
                    StandardNormal.sample(&mut rng),
                    StandardNormal.sample(&mut rng),
                );
                if (mean + chol * z).norm() > l {
                    hits += 1;
                }
            }
            let est = hits as f64 / n as f64;
            let se = (p * (1.0 - p) / n as f64).sqrt();
            assert!(
                (est - p).abs() < 5.0 * se,
                "case μ {mean:?}: MC {est} vs {p} (se {se})"
            );
            // The Rayleigh shortcut with the mean σ would be wrong here, and detectably so.
            if sxx != syy {
                let s2 = 0.5 * (sxx + syy);
                let rayleigh = math::exp(-(l * l + mean.norm_squared()) / (2.0 * s2));
                assert!(
                    (rayleigh - est).abs() > 5.0 * se,
                    "case {mean:?}: Rayleigh indistinguishable"
                );
            }
        }
    }

    #[test]
    fn a_sabotaged_integral_is_caught_by_the_monte_carlo_check() {
        // The same check trips if the inner factor forgets one half-plane: the test above
        // can fail.
        let (m1, s1, m2, s2, l) = (0.3, 2.0, 0.0, 1.0, 2.0);
        let broken = {
            let norm = 1.0 / (s1 * (2.0 * PI).sqrt());
            let g = |th: f64| {
                let (st, ct) = math::sin_cos(th);
                let z = (l * st - m1) / s1;
                norm * math::exp(-0.5 * z * z) * l * ct * norm_cdf((m2 - l * ct) / s2)
            };
            norm_cdf((-l - m1) / s1)
                + norm_cdf((m1 - l) / s1)
                + adaptive(&g, -FRAC_PI_2, FRAC_PI_2, 1e-12, 0)
        };
        let good = outside_principal(m1, s1, m2, s2, l);
        let se = (good * (1.0 - good) / 1e6).sqrt();
        assert!((broken - good).abs() > 5.0 * se);
    }
}
