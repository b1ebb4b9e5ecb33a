//! Protection levels from the covariance companion, SBAS style (RTCA DO-229, Appendix J):
//! HPL = K_H · d_major, VPL = K_V · σ_D, with d_major the semi-major axis of the 1σ
//! horizontal error ellipse,
//! d_major = √((σ_N² + σ_E²)/2 + √(((σ_N² − σ_E²)/2)² + σ_NE²)).
//!
//! K from the integrity risk r (per epoch):
//! - K_V = Φ⁻¹(1 − r/2) = √2 · erfc⁻¹(r): the two-sided Gaussian bound on the down error
//!   (r = 1e-7 gives 5.327, the 5.33 DO-229 fixes for precision approach);
//! - K_H = √(−2 ln r): the radius whose tail is r for a circular Gaussian of σ = d_major in
//!   both axes. The true ellipse lies inside that circle, so by Anderson's inequality (the
//!   disc is convex and symmetric) P(|e_h| > K_H d_major) ≤ r for any zero-mean Gaussian
//!   horizontal error with that d_major — the reading that guarantees the risk. DO-229's
//!   K_H = 6.0 corresponds to r ≈ 1.5e-8 on this scale; the one-dimensional reading (K_H =
//!   K_V, the tail along the major axis only) understates the risk by up to a factor of two
//!   and is available as an explicit K override.
//!
//! Deterministic biases (the companion's mean) are not added, as in DO-229.
//!
//! The vertical, second order ([`VplMethod::SecondOrder`]). A tilt θ of the computed frame
//! resolves the specific force g into the vertical as g·cos|θ|, so the down error carries
//! q(t) = ∫₀ᵗ (t − s) · g|θ_h(s)|²/2 ds ≥ 0, which the linear companion cannot see and which
//! dominates the tail of |D| after about 20 s with the study's gyro. With |D| ≤ |D_lin| + q
//! and the risk split evenly (union bound),
//! VPL = K_V(r/2)·σ_D + b(r/2), b(ρ) = min over p ≥ 1 of ‖q‖_p · ρ^(−1/p) (Markov on q^p),
//! ‖q‖_p ≤ ∫₀ᵗ (t − s) (g/2) (|μ_θ(s)| + √(λ_max(P_θ(s)) · ‖χ²₂‖_p))² ds
//! (Minkowski's integral inequality; |θ − μ|² ≤ λ_max · χ²₂ for a Gaussian tilt with the
//! companion's 2×2 horizontal tilt covariance P_θ and mean μ_θ; ‖χ²₂‖_p = (2^p p!)^(1/p)).
//! Every step is an upper bound, so the level bounds the second-order model at the risk
//! whatever the correlation of the tilt over time; the cost is some conservatism.

use crate::config::ModelConfig;
use crate::covariance::predict;
use crate::earth::G0_MPS2;
use crate::math;
use crate::source::SourceSet;
use model_description::ValueError;
use nalgebra::Matrix2;
use serde::{Deserialize, Serialize};

/// K_H = √(−2 ln r) for integrity risk r in (0, 1).
pub fn k_horizontal(risk: f64) -> f64 {
    (-2.0 * math::log(risk)).sqrt()
}

/// K_V = Φ⁻¹(1 − r/2) for integrity risk r in (0, 1).
pub fn k_vertical(risk: f64) -> f64 {
    std::f64::consts::SQRT_2 * math::erfc_inv(risk)
}

/// The semi-major axis (m) of the 1σ ellipse of a horizontal covariance (m²), DO-229 J.1.
pub fn d_major(cov: &Matrix2<f64>) -> f64 {
    let (n, e) = (cov[(0, 0)], cov[(1, 1)]);
    let ne = 0.5 * (cov[(0, 1)] + cov[(1, 0)]);
    (0.5 * (n + e) + math::hypot(0.5 * (n - e), ne))
        .max(0.0)
        .sqrt()
}

/// Checks an integrity risk.
pub fn check_risk(risk: f64) -> Result<(), ValueError> {
    if risk.is_finite() && risk > 0.0 && risk < 1.0 {
        Ok(())
    } else {
        Err(ValueError::new(
            "risk",
            risk,
            "must be a probability in (0, 1)",
        ))
    }
}

/// K-factors to use instead of those computed from the risk.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct KOverride {
    /// Horizontal K-factor, replacing K_H = √(−2 ln r).
    pub k_h: Option<f64>,
    /// Vertical K-factor, replacing K_V = Φ⁻¹(1 − r/2).
    pub k_v: Option<f64>,
}

/// Protection levels at one time and risk.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ProtectionLevel {
    /// Time (s) since the start of the coast.
    pub time_s: f64,
    /// Integrity risk r (probability per epoch) the K-factors come from.
    pub risk: f64,
    /// Horizontal K-factor used.
    pub k_h: f64,
    /// Vertical K-factor used.
    pub k_v: f64,
    /// Semi-major axis (m) of the 1σ horizontal error ellipse.
    pub d_major_m: f64,
    /// Standard deviation (m) of the down error.
    pub sigma_d_m: f64,
    /// Horizontal protection level (m), K_H · d_major.
    pub hpl_m: f64,
    /// Vertical protection level (m).
    pub vpl_m: f64,
}

/// How the VPL bounds the down error.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum VplMethod {
    /// K_V·σ_D of the linear companion (DO-229): misses the second-order tilt term.
    #[default]
    Linear,
    /// K_V(r/2)·σ_D + b(r/2), b bounding the second-order tilt term (module header).
    SecondOrder,
}

/// Quadrature intervals over the coast for the second-order term.
const Q_STEPS: usize = 400;

/// b(ρ) of the module header: the level the second-order down error q(t) exceeds with
/// probability at most `rho`, from the companion's tilt moments over 0..`time_s`.
pub fn second_order_down_bound_m(
    cfg: &ModelConfig,
    time_s: f64,
    rho: f64,
) -> Result<f64, ValueError> {
    check_risk(rho)?;
    let h = time_s / Q_STEPS as f64;
    let grid: Vec<f64> = (1..=Q_STEPS).map(|i| i as f64 * h).collect();
    let pred = predict(cfg, &grid, SourceSet::ALL)?;
    // (s, |μ_θ|, λ_max) at s = 0 (no tilt moments before the first sample: take the first's)
    // and at every grid time.
    let tilt: Vec<(f64, f64, f64)> = pred
        .total()
        .iter()
        .map(|m| {
            let mu = m.mean.fixed_rows::<2>(6).norm();
            let c = m.cov.fixed_view::<2, 2>(6, 6).into_owned();
            let c = 0.5 * (c + c.transpose());
            (m.time_s, mu, c.symmetric_eigenvalues().max().max(0.0))
        })
        .collect();
    let mut best = f64::INFINITY;
    let mut ln_moment = 0.0; // ln E[(χ²₂)^p] = p ln 2 + ln p!
    for p in 1..=400u32 {
        let pf = f64::from(p);
        ln_moment += std::f64::consts::LN_2 + math::log(pf);
        let norm_z = math::exp(ln_moment / pf);
        let f = |&(s, mu, lam): &(f64, f64, f64)| {
            (time_s - s) * 0.5 * G0_MPS2 * (mu + (lam * norm_z).sqrt()).powi(2)
        };
        // Trapezoid over [0, t]; at s = 0 the integrand is taken at the first grid time's
        // moments (the tilt grows from its initial σ, so this errs high).
        let first = (0.0, tilt[0].1, tilt[0].2);
        let mut q = 0.5 * (f(&first) + f(tilt.last().expect("grid")));
        q += tilt[..tilt.len() - 1].iter().map(f).sum::<f64>();
        let b = q * h * math::exp(-math::log(rho) / pf);
        best = best.min(b);
    }
    Ok(best)
}

/// HPL and VPL of all of `cfg`'s active sources at `times_s` for `risk`.
pub fn protection_levels(
    cfg: &ModelConfig,
    times_s: &[f64],
    risk: f64,
    k: KOverride,
) -> Result<Vec<ProtectionLevel>, ValueError> {
    protection_levels_with(cfg, times_s, risk, k, VplMethod::Linear)
}

/// [`protection_levels`] with the VPL of `method` (a K_V override replaces K_V(r) or
/// K_V(r/2) alike).
pub fn protection_levels_with(
    cfg: &ModelConfig,
    times_s: &[f64],
    risk: f64,
    k: KOverride,
    method: VplMethod,
) -> Result<Vec<ProtectionLevel>, ValueError> {
    check_risk(risk)?;
    for (name, v) in [("k_h", k.k_h), ("k_v", k.k_v)] {
        if let Some(x) = v
            && !(x.is_finite() && x > 0.0)
        {
            return Err(ValueError::new(
                name,
                x,
                "a K-factor must be a finite number > 0",
            ));
        }
    }
    let k_h = k.k_h.unwrap_or_else(|| k_horizontal(risk));
    let v_risk = match method {
        VplMethod::Linear => risk,
        VplMethod::SecondOrder => 0.5 * risk,
    };
    let k_v = k.k_v.unwrap_or_else(|| k_vertical(v_risk));
    let pred = predict(cfg, times_s, SourceSet::ALL)?;
    pred.total()
        .iter()
        .map(|m| {
            let (_, c) = m.horizontal();
            let dm = d_major(&c);
            let sd = m.vertical().1.max(0.0).sqrt();
            let q = match method {
                VplMethod::Linear => 0.0,
                VplMethod::SecondOrder => second_order_down_bound_m(cfg, m.time_s, v_risk)?,
            };
            Ok(ProtectionLevel {
                time_s: m.time_s,
                risk,
                k_h,
                k_v,
                d_major_m: dm,
                sigma_d_m: sd,
                hpl_m: k_h * dm,
                vpl_m: k_v * sd + q,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn k_factors_match_the_gaussian_tables() {
        // Two-sided Gaussian K for 1e-7 is 5.327, for 1e-9 6.109; circular radius 5.68σ,
        // 6.44σ (PAPER.md's integrity context).
        assert!((k_vertical(1e-7) - 5.327).abs() < 1e-3);
        assert!((k_vertical(1e-9) - 6.109).abs() < 1e-3);
        assert!((k_horizontal(1e-7) - 5.678).abs() < 1e-3);
        assert!((k_horizontal(1e-9) - 6.438).abs() < 1e-3);
        // The circular tail at K_H is the risk exactly.
        assert!((math::exp(-0.5 * k_horizontal(3e-8).powi(2)) / 3e-8 - 1.0).abs() < 1e-12);
    }

    #[test]
    fn d_major_is_the_largest_eigenvalue_root() {
        let c = Matrix2::new(4.0, 1.0, 1.0, 2.0);
        let l = c.symmetric_eigenvalues().max();
        assert!((d_major(&c) - l.sqrt()).abs() < 1e-12);
        assert_eq!(d_major(&Matrix2::new(9.0, 0.0, 0.0, 1.0)), 3.0);
    }

    #[test]
    fn second_order_term_vanishes_without_tilt_and_grows_with_it() {
        use crate::source::Source;
        let cfg = |s: &[Source]| {
            ModelConfig::with_options(
                &model_description::Parameters::default(),
                SourceSet::of(s),
                Default::default(),
            )
            .unwrap()
        };
        // No tilt source (only the transport rate's v/R tilts the frame): the bound is
        // negligible and the VPL is the linear one at K_V(r/2).
        let flat = cfg(&[Source::InitPosition, Source::AccelWhite]);
        assert!(second_order_down_bound_m(&flat, 20.0, 5e-4).unwrap() < 1e-9);
        let pl = |c: &ModelConfig, m| {
            protection_levels_with(c, &[20.0], 1e-3, KOverride::default(), m).unwrap()[0]
        };
        let (lin, so) = (
            pl(&flat, VplMethod::Linear),
            pl(&flat, VplMethod::SecondOrder),
        );
        assert!((so.vpl_m - lin.vpl_m * k_vertical(5e-4) / k_vertical(1e-3)).abs() < 1e-9);
        // With the study's tilt it is positive, larger at a smaller risk and later.
        let full = cfg(Source::ALL);
        let b = |t, r| second_order_down_bound_m(&full, t, r).unwrap();
        assert!(b(20.0, 1e-3) > 0.0);
        assert!(b(20.0, 1e-7) > b(20.0, 1e-3));
        assert!(b(30.0, 1e-3) > b(20.0, 1e-3));
        assert!(second_order_down_bound_m(&full, 20.0, 0.0).is_err());
    }

    #[test]
    fn bad_risk_is_named() {
        for r in [0.0, 1.0, -1e-3, f64::NAN] {
            assert_eq!(check_risk(r).unwrap_err().variable, "risk");
        }
    }
}
