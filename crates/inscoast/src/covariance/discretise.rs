//! Exact discretisation of the linear error model ẋ = F x + w, E[w wᵀ] = Q_c δ(t − s), over
//! one step h: Φ = e^(F h) and Q_d = ∫₀ʰ e^(F s) Q_c e^(Fᵀ s) ds.
//!
//! This is what Van Loan's block exponential [[−F, Q_c], [0, Fᵀ]] h delivers, computed here
//! without the 2n × 2n matrix and without e^(−F h) (which grows as e^(h/τ) for a Gauss–Markov
//! state and costs digits when the two halves are multiplied back together): both series
//! are summed forward,
//!   Φ   = Σ_k (F h)^k / k!,
//!   Q_d = Σ_{k≥1} A_k h^k / k!,  A_1 = Q_c,  A_{k+1} = F A_k + A_k Fᵀ
//! (the Taylor coefficients of Q_d(h), from dQ_d/dh = F Q_d + Q_d Fᵀ + Q_c), on a step small
//! enough that ‖F h‖₁ ≤ ½, then doubled back up: Φ(2h) = Φ(h)², Q_d(2h) = Φ Q_d Φᵀ + Q_d.
//! Every term of both series is a product of the model's own entries, so small entries
//! (the t⁵, t⁷ and t⁹ chains from a gyro noise to a position) are as exact as large ones.

use nalgebra::DMatrix;

/// Largest ‖F h‖₁ summed directly; longer steps are halved until below it and doubled back.
const MAX_SERIES_NORM: f64 = 0.5;
/// A term is negligible once every entry is this small relative to its running sum (or
/// absolutely negligible against the whole sum).
const REL_TOL: f64 = 1e-18;
const MAX_TERMS: usize = 60;

/// Maximum absolute column sum.
pub(crate) fn one_norm(a: &DMatrix<f64>) -> f64 {
    a.column_iter()
        .map(|c| c.iter().map(|x| x.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// Whether `term` no longer changes `sum` in any entry that matters.
fn negligible(term: &DMatrix<f64>, sum: &DMatrix<f64>, floor: f64) -> bool {
    term.iter()
        .zip(sum.iter())
        .all(|(t, s)| t.abs() <= REL_TOL * s.abs() || t.abs() <= floor)
}

/// Φ and Q_d of one step of `h_s` seconds (see the module header). Non-finite input gives
/// NaN matrices, never a panic.
pub fn discretise(f: &DMatrix<f64>, qc: &DMatrix<f64>, h_s: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = f.nrows();
    let norm = one_norm(f) * h_s;
    if !norm.is_finite() || !h_s.is_finite() || f.iter().chain(qc.iter()).any(|x| !x.is_finite()) {
        let nan = DMatrix::from_element(n, n, f64::NAN);
        return (nan.clone(), nan);
    }
    // Halvings needed to bring ‖F h‖ to MAX_SERIES_NORM; capped far beyond any real use.
    let halvings = if norm > MAX_SERIES_NORM {
        ((norm / MAX_SERIES_NORM).log2().ceil() as u32).min(200)
    } else {
        0
    };
    let h = h_s * 0.5f64.powi(halvings as i32);
    let fh = f * h;

    // Φ series.
    let mut phi = DMatrix::<f64>::identity(n, n);
    let mut term = DMatrix::<f64>::identity(n, n);
    let mut tmp = DMatrix::<f64>::zeros(n, n);
    for k in 1..=MAX_TERMS {
        tmp.gemm(1.0 / k as f64, &term, &fh, 0.0);
        std::mem::swap(&mut term, &mut tmp);
        phi += &term;
        if negligible(&term, &phi, 1e-40 * one_norm(&phi)) {
            break;
        }
    }

    // Q_d series: term_k = A_k h^k / k!, term_{k+1} = (F term_k + term_k Fᵀ) h / (k + 1).
    let mut qd = qc * h;
    let mut qterm = qd.clone();
    let qnorm = one_norm(&qd);
    if qnorm > 0.0 {
        for k in 1..=MAX_TERMS {
            tmp.gemm(1.0 / (k + 1) as f64, &fh, &qterm, 0.0);
            // qterm is symmetric, so F qterm + qterm Fᵀ = G + Gᵀ with G = F qterm.
            qterm.copy_from(&tmp);
            qterm += tmp.transpose();
            qd += &qterm;
            if negligible(&qterm, &qd, 1e-40 * qnorm) {
                break;
            }
        }
    }

    // Double back up to the full step.
    for _ in 0..halvings {
        // Q ← Φ Q Φᵀ + Q, Φ ← Φ².
        tmp.gemm(1.0, &phi, &qd, 0.0);
        let mut q2 = qd.clone();
        q2.gemm(1.0, &tmp, &phi.transpose(), 1.0);
        qd = q2;
        tmp.gemm(1.0, &phi, &phi, 0.0);
        std::mem::swap(&mut phi, &mut tmp);
    }
    symmetrise(&mut qd);
    (phi, qd)
}

/// Replaces `a` by (a + aᵀ)/2.
pub(crate) fn symmetrise(a: &mut DMatrix<f64>) {
    let n = a.nrows();
    for j in 0..n {
        for i in 0..j {
            let m = 0.5 * (a[(i, j)] + a[(j, i)]);
            a[(i, j)] = m;
            a[(j, i)] = m;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A reference e^A by plain Taylor summation with scaling and squaring.
    fn expm_reference(a: &DMatrix<f64>) -> DMatrix<f64> {
        let n = a.nrows();
        let s = (one_norm(a).max(1e-300).log2().ceil().max(0.0) as i32) + 4;
        let b = a * 0.5f64.powi(s);
        let mut sum = DMatrix::identity(n, n);
        let mut term = DMatrix::identity(n, n);
        for k in 1..40 {
            term = &term * &b / k as f64;
            sum += &term;
        }
        for _ in 0..s {
            sum = &sum * &sum;
        }
        sum
    }

    #[test]
    fn matches_van_loan_block_exponential() {
        // A small system with a decaying state, an oscillator and a chain, plus noise.
        let f = DMatrix::from_row_slice(
            4,
            4,
            &[
                0.0, 1.0, 0.0, 0.0, -0.3, 0.0, 9.8, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, -2.5,
            ],
        );
        let qc = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![0.0, 1e-6, 3e-8, 4e-7]));
        for &h in &[0.01, 0.1, 0.37] {
            let (phi, qd) = discretise(&f, &qc, h);
            let mut c = DMatrix::zeros(8, 8);
            c.view_mut((0, 0), (4, 4)).copy_from(&(-&f * h));
            c.view_mut((0, 4), (4, 4)).copy_from(&(&qc * h));
            c.view_mut((4, 4), (4, 4)).copy_from(&(f.transpose() * h));
            let e = expm_reference(&c);
            let phi_ref = e.view((4, 4), (4, 4)).transpose();
            let qd_ref = &phi_ref * e.view((0, 4), (4, 4));
            let dphi = (&phi - &phi_ref).abs().max() / phi_ref.abs().max();
            assert!(dphi < 1e-12, "h = {h}: Φ differs by {dphi}");
            for (a, b) in qd.iter().zip(qd_ref.iter()) {
                assert!(
                    (a - b).abs() <= 1e-9 * b.abs() + 1e-22,
                    "h = {h}: Q_d {a} vs {b}"
                );
            }
        }
    }

    #[test]
    fn a_long_step_equals_many_short_ones() {
        // Longer steps are halved and doubled internally; compare with 500 explicit steps.
        let f = DMatrix::from_row_slice(3, 3, &[0.0, 1.0, 0.0, -1.5e-6, 0.0, 9.8, 0.0, 0.0, -2.5]);
        let qc = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![0.0, 1e-6, 4e-7]));
        let (phi, qd) = discretise(&f, &qc, 5.0);
        let (p1, q1) = discretise(&f, &qc, 0.01);
        let (mut pn, mut qn) = (DMatrix::identity(3, 3), DMatrix::zeros(3, 3));
        for _ in 0..500 {
            qn = &p1 * &qn * p1.transpose() + &q1;
            pn = &p1 * pn;
        }
        for (a, b) in phi.iter().zip(pn.iter()).chain(qd.iter().zip(qn.iter())) {
            assert!((a - b).abs() <= 1e-11 * b.abs() + 1e-25, "{a} vs {b}");
        }
    }

    #[test]
    fn scalar_gauss_markov_is_exact() {
        // ḃ = −b/τ + w: Φ = e^(−h/τ), Q_d = q² τ/2 (1 − e^(−2h/τ)).
        let (tau, q2) = (0.4, 2.5e-5);
        let f = DMatrix::from_element(1, 1, -1.0 / tau);
        let qc = DMatrix::from_element(1, 1, q2);
        for &h in &[1e-3, 0.01, 1.0, 30.0] {
            let (phi, qd) = discretise(&f, &qc, h);
            let e = (-h / tau).exp();
            // Squaring k times multiplies the relative rounding by about 2^k (k = 8 at 30 s).
            assert!(
                (phi[(0, 0)] - e).abs() <= 1e-13 * e,
                "{h}: {} vs {e}",
                phi[(0, 0)]
            );
            let v = 0.5 * q2 * tau * -(-2.0 * h / tau).exp_m1();
            assert!(
                (qd[(0, 0)] - v).abs() <= 1e-14 * v,
                "h = {h}: {} vs {v}",
                qd[(0, 0)]
            );
        }
    }

    #[test]
    fn non_finite_input_gives_nan_not_panic() {
        let f = DMatrix::from_element(2, 2, f64::NAN);
        let (phi, qd) = discretise(&f, &DMatrix::zeros(2, 2), 0.01);
        assert!(phi[(0, 0)].is_nan() && qd[(1, 1)].is_nan());
        let (phi, _) = discretise(
            &DMatrix::identity(2, 2),
            &DMatrix::zeros(2, 2),
            f64::INFINITY,
        );
        assert!(phi[(0, 0)].is_nan());
    }
}
