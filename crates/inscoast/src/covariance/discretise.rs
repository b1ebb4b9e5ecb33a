//! Exact discretisation of the linear error model ẋ = F x + w, E[w wᵀ] = Q_c δ(t − s), over
//! one step h: Φ = e^(F h) and Q_d = ∫₀ʰ e^(F s) Q_c e^(Fᵀ s) ds.
//!
//! This is what Van Loan's block exponential [[−F, Q_c], [0, Fᵀ]] h delivers, computed here
//! without the 2n × 2n matrix and without e^(−F h) (which grows as e^(h/τ) for a Gauss–Markov
//! state and costs digits when the two halves are multiplied back together): both series
//! are summed forward,
//!   Φ   = Σ_k (F h)^k / k!,
//!   Q_d = Σ_{k≥1} A_k h^k / k!,  A_1 = Q_c,  A_{k+1} = F A_k + A_k Fᵀ
//! (the Taylor coefficients of Q_d(h), from dQ_d/dh = F Q_d + Q_d Fᵀ + Q_c), each until its
//! last term changes no entry by more than 1e-18 of itself, on a step small enough that
//! ‖D⁻¹ F D h‖₁ ≤ ½, then doubled back up: Φ(2h) = Φ(h)², Q_d(2h) = Φ Q_d Φᵀ + Q_d. Every
//! term of both series is a product of the model's own entries, so small entries (the t⁵,
//! t⁷ and t⁹ chains from a gyro noise to a position) are as exact as large ones.
//!
//! D is a power-of-two diagonal balancing F (Osborne's iteration, as LAPACK's gebal does it
//! before an exponential). Scaling by powers of two is exact, so the series of F is, bit for
//! bit, the series of D⁻¹ F D with its entries rescaled: the rounding argument for the
//! halved step (no term larger than the sum) holds for the balanced matrix, and only its
//! norm decides the halving. The error model's large entries (f × ε into δv, δv into δr,
//! C_b^n into both) form chains, not loops, and balance away: its navigation block balances
//! to about 10⁻³ s⁻¹, where ‖F h‖₁ ≈ 10 for a 1 s interval. What balancing cannot move is
//! the diagonal, and a short sensor time constant puts up to 1/τ there (2.5 s⁻¹ for the
//! study's accelerometer): the block path (`blocks`) takes those states out of the matrix
//! series, so that a 1 s interval of the error model needs no halving at all.
//!
//! Two more things keep the work down without changing what is computed:
//! - products with F and Φ skip their zero entries (most of a 15-state F), column by
//!   column in a fixed order with separate multiply and add, so the same bits on every CPU;
//! - trailing states driven only by themselves (the sensor blocks: ḃ = −b/τ + w, a constant
//!   or a random walk) have their rows of Φ and their block of Q_d in closed form,
//!   e^(f_ii h) and Q_c,ij h φ₁((f_ii + f_jj) h) with φ₁(x) = (eˣ − 1)/x; Φ's series runs
//!   over the other rows only (a row of a product needs only that row of the left factor).

use nalgebra::DMatrix;

mod blocks;

/// Largest balanced ‖F h‖₁ summed directly; longer steps are halved until below it and
/// doubled back.
const MAX_SERIES_NORM: f64 = 0.5;
/// A term is negligible once every entry is this small relative to its running sum (or
/// absolutely negligible against the whole sum).
const REL_TOL: f64 = 1e-18;
const MAX_TERMS: usize = 60;
/// Balancing sweeps at most; the iteration stops earlier once no halving is needed.
const MAX_SWEEPS: usize = 8;
/// Bound on |log₂ d_i| of the balancing scales: a one-way coupling is best balanced at an
/// infinite scale, and any finite one is as valid.
const MAX_SCALE_EXP: i32 = 60;

/// Maximum absolute column sum.
pub(crate) fn one_norm(a: &DMatrix<f64>) -> f64 {
    a.as_slice()
        .chunks_exact(a.nrows().max(1))
        .map(|c| c.iter().map(|x| x.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// 2^p, exactly (|p| ≤ 1022).
fn pow2(p: i32) -> f64 {
    f64::from_bits(((1023 + p) as u64) << 52)
}

/// ⌊log₂ x⌋ of a positive normal number (coarser for subnormals, which only makes the
/// balancing step smaller).
fn exponent(x: f64) -> i32 {
    ((x.to_bits() >> 52) & 0x7ff) as i32 - 1023
}

/// ‖D⁻¹ F D‖₁ for the power-of-two diagonal D that Osborne's iteration reaches (each state's
/// scale chosen to even out its off-diagonal row and column sums), stopping as soon as it
/// is at most `enough`. Never more than ‖F‖₁, where the iteration starts (D = I).
fn balanced_one_norm(f: &DMatrix<f64>, enough: f64) -> f64 {
    let mut a: Vec<f64> = f.iter().map(|x| x.abs()).collect();
    balanced_abs_one_norm(&mut a, f.nrows(), enough)
}

/// [`balanced_one_norm`] of the matrix whose absolute values `a` holds (column-major,
/// dimension n; scaled in place).
#[inline]
fn balanced_abs_one_norm(a: &mut [f64], n: usize, enough: f64) -> f64 {
    let norm = |a: &[f64]| {
        a.chunks_exact(n)
            .map(|c| c.iter().sum::<f64>())
            .fold(0.0, f64::max)
    };
    let mut best = norm(a);
    let mut e = vec![0i32; n];
    for _ in 0..MAX_SWEEPS {
        if best <= enough {
            break;
        }
        let mut changed = false;
        for i in 0..n {
            let col: f64 = a[i * n..(i + 1) * n].iter().sum::<f64>() - a[i * n + i];
            let row: f64 = (0..n).map(|j| a[j * n + i]).sum::<f64>() - a[i * n + i];
            // d_i × 2^p scales column i by 2^p and row i by 2^−p.
            let p = if col == 0.0 && row == 0.0 {
                0
            } else if row == 0.0 {
                // Driven by no other state: its column can be made as small as allowed.
                -MAX_SCALE_EXP
            } else if col == 0.0 {
                MAX_SCALE_EXP
            } else {
                let p = (exponent(row) - exponent(col)) / 2;
                if col * pow2(p) + row * pow2(-p) < 0.95 * (col + row) {
                    p
                } else {
                    0
                }
            };
            let p = p.clamp(-MAX_SCALE_EXP - e[i], MAX_SCALE_EXP - e[i]);
            if p != 0 {
                changed = true;
                e[i] += p;
                let (up, down) = (pow2(p), pow2(-p));
                for j in (0..n).filter(|&j| j != i) {
                    a[i * n + j] *= up;
                    a[j * n + i] *= down;
                }
            }
        }
        best = best.min(norm(a));
        if !changed {
            break;
        }
    }
    best
}

/// A square matrix's nonzero entries column by column (compressed sparse columns), for
/// products that skip its zeros.
#[derive(Debug, Clone, Default)]
struct SparseColumns {
    start: Vec<usize>,
    /// (row, value) of the nonzero entries, column after column.
    entries: Vec<(usize, f64)>,
}

impl SparseColumns {
    /// The columns of `a`, or with `transpose` those of aᵀ (the rows of `a`).
    fn new(a: &DMatrix<f64>, transpose: bool) -> Self {
        let mut s = Self::default();
        s.set(a, transpose);
        s
    }

    /// Refills `self` from `a` (as [`SparseColumns::new`]), reusing its storage.
    fn set(&mut self, a: &DMatrix<f64>, transpose: bool) {
        let n = a.nrows();
        let v = a.as_slice();
        self.start.clear();
        self.entries.clear();
        self.start.reserve(n + 1);
        self.entries.reserve(n * n);
        self.start.push(0);
        for j in 0..n {
            if transpose {
                for (i, &x) in v[j..].iter().step_by(n).enumerate() {
                    if x != 0.0 {
                        self.entries.push((i, x));
                    }
                }
            } else {
                for (i, &x) in v[j * n..(j + 1) * n].iter().enumerate() {
                    if x != 0.0 {
                        self.entries.push((i, x));
                    }
                }
            }
            self.start.push(self.entries.len());
        }
    }

    /// out = s · x · self, for x and out column-major with `m` rows (out overwritten).
    /// Separate multiply and add: the same bits whether or not the loops are vectorised.
    fn right_mul(&self, x: &[f64], s: f64, out: &mut [f64], m: usize) {
        if m == 0 {
            return;
        }
        for (oc, w) in out.chunks_exact_mut(m).zip(self.start.windows(2)) {
            let col = &self.entries[w[0]..w[1]];
            let Some((&(l, v), rest)) = col.split_first() else {
                oc.fill(0.0);
                continue;
            };
            let c = s * v;
            let xc = &x[l * m..(l + 1) * m];
            for i in 0..m {
                oc[i] = xc[i] * c;
            }
            for &(l, v) in rest {
                let c = s * v;
                let xc = &x[l * m..(l + 1) * m];
                for i in 0..m {
                    oc[i] += xc[i] * c;
                }
            }
        }
    }
}

/// out = a + aᵀ for a square column-major `a` of dimension n.
fn plus_transpose(a: &[f64], out: &mut [f64], n: usize) {
    for (j, oc) in out.chunks_exact_mut(n).enumerate() {
        let aj = &a[j * n..(j + 1) * n];
        for (i, (o, &x)) in oc.iter_mut().zip(aj).enumerate() {
            *o = x + a[i * n + j];
        }
    }
}

/// P ← Φ P Φᵀ + Q for a symmetric P, Φ given by the columns of Φᵀ (`phi_t`); the result
/// symmetrised. `work` is scratch space.
fn congruence_add(
    p: &mut DMatrix<f64>,
    phi_t: &SparseColumns,
    q: &DMatrix<f64>,
    work: &mut Vec<f64>,
) {
    let n = p.nrows();
    work.resize(2 * n * n, 0.0);
    let (w, wt) = work.split_at_mut(n * n);
    // W = P Φᵀ, then Wᵀ Φᵀ = Φ P Φᵀ (P symmetric).
    phi_t.right_mul(p.as_slice(), 1.0, w, n);
    for (j, oc) in wt.chunks_exact_mut(n).enumerate() {
        for (i, o) in oc.iter_mut().enumerate() {
            *o = w[i * n + j];
        }
    }
    phi_t.right_mul(wt, 1.0, w, n);
    for ((pv, &wv), &qv) in p.as_mut_slice().iter_mut().zip(w.iter()).zip(q.iter()) {
        *pv = wv + qv;
    }
    symmetrise(p);
}

/// Φ², Φ given with the columns of its transpose (`phi_t`).
fn square(phi: &DMatrix<f64>, phi_t: &SparseColumns) -> DMatrix<f64> {
    let n = phi.nrows();
    // (Φ²)ᵀ = Φᵀ Φᵀ.
    let mut sq_t = DMatrix::<f64>::zeros(n, n);
    phi_t.right_mul(phi.transpose().as_slice(), 1.0, sq_t.as_mut_slice(), n);
    sq_t.transpose()
}

/// sum += term; whether no entry of `term` mattered (relative to the new sum, or
/// absolutely below `floor`).
fn accumulate(sum: &mut [f64], term: &[f64], floor: f64) -> bool {
    for (s, &t) in sum.iter_mut().zip(term) {
        *s += t;
    }
    // Checked after the sum (stopping at the first entry that matters).
    !term
        .iter()
        .zip(sum.iter())
        .any(|(&t, &s)| (t.abs() > REL_TOL * s.abs()) & (t.abs() > floor))
}

/// φ₁(x) = (eˣ − 1)/x, 1 at 0.
fn phi1(x: f64) -> f64 {
    if x == 0.0 {
        1.0
    } else {
        crate::math::expm1(x) / x
    }
}

/// Rows of Φ and the block of Q_d of the trailing states `m..` (driven only by themselves)
/// over `h`, in closed form.
fn decoupled(
    f: &DMatrix<f64>,
    qc: &DMatrix<f64>,
    h: f64,
    m: usize,
    phi: &mut DMatrix<f64>,
    qd: &mut DMatrix<f64>,
) {
    let n = f.nrows();
    for i in m..n {
        phi[(i, i)] = crate::math::exp(f[(i, i)] * h);
        for j in m..n {
            qd[(i, j)] = qc[(i, j)] * h * phi1((f[(i, i)] + f[(j, j)]) * h);
        }
    }
}

/// Φ and Q_d of one step of `h_s` seconds (see the module header). Non-finite input gives
/// NaN matrices, never a panic.
pub fn discretise(f: &DMatrix<f64>, qc: &DMatrix<f64>, h_s: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = f.nrows();
    let finite = |a: &DMatrix<f64>| crate::math::all_finite(a.as_slice());
    let nan = || {
        let nan = DMatrix::from_element(n, n, f64::NAN);
        (nan.clone(), nan)
    };
    if !h_s.is_finite() || !finite(f) || !finite(qc) {
        return nan();
    }
    if let Some(out) = blocks::discretise(f, qc, h_s) {
        return out;
    }
    if !(one_norm(f) * h_s.abs()).is_finite() {
        return nan();
    }
    let norm = balanced_one_norm(f, MAX_SERIES_NORM / h_s.abs()) * h_s.abs();
    general(f, qc, h_s, norm)
}

/// Index of the first of the trailing states that are driven by nothing but themselves
/// (F's rows there hold only their diagonal entry).
pub(super) fn coupled_states(f: &DMatrix<f64>) -> usize {
    // One past the lowest off-diagonal nonzero of any column.
    f.as_slice()
        .chunks_exact(f.nrows().max(1))
        .enumerate()
        .map(|(j, col)| {
            col.iter()
                .enumerate()
                .rposition(|(i, &x)| i != j && x != 0.0)
                .map_or(0, |i| i + 1)
        })
        .max()
        .unwrap_or(0)
}

/// The series with halving and doubling (module header) of finite input, `norm` being the
/// balanced ‖F h_s‖₁.
fn general(
    f: &DMatrix<f64>,
    qc: &DMatrix<f64>,
    h_s: f64,
    norm: f64,
) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = f.nrows();
    // Halvings needed to bring the balanced ‖F h‖ to MAX_SERIES_NORM; capped far beyond any
    // real use.
    let halvings = if norm > MAX_SERIES_NORM {
        (crate::math::log2(norm / MAX_SERIES_NORM).ceil() as u32).min(200)
    } else {
        0
    };
    let h = h_s * 0.5f64.powi(halvings as i32);
    let fh = f * h;
    // States m.. are driven by nothing but themselves.
    let m = coupled_states(f);

    // Φ series, rows 0..m (column-major, m rows).
    let mut phi_top = vec![0.0; m * n];
    for i in 0..m {
        phi_top[i * m + i] = 1.0;
    }
    if m > 0 {
        let cols = SparseColumns::new(&fh, false);
        let mut term = phi_top.clone();
        let mut next = vec![0.0; m * n];
        let floor = 1e-40 * (1.0 + one_norm(&fh));
        for k in 1..=MAX_TERMS {
            cols.right_mul(&term, 1.0 / k as f64, &mut next, m);
            std::mem::swap(&mut term, &mut next);
            if accumulate(&mut phi_top, &term, floor) {
                break;
            }
        }
    }
    let mut phi = DMatrix::<f64>::zeros(n, n);
    for j in 0..n {
        for i in 0..m {
            phi[(i, j)] = phi_top[j * m + i];
        }
    }

    // Q_d series: term_k = A_k h^k / k!, term_{k+1} = (F term_k + term_k Fᵀ) h / (k + 1).
    let mut qd = qc * h;
    let qnorm = one_norm(&qd);
    if qnorm > 0.0 {
        // term is symmetric, so F term + term Fᵀ = H + Hᵀ with H = term (F h)ᵀ.
        let rows = SparseColumns::new(&fh, true);
        let mut term = qd.as_slice().to_vec();
        let mut g = vec![0.0; n * n];
        for k in 1..=MAX_TERMS {
            rows.right_mul(&term, 1.0 / (k + 1) as f64, &mut g, n);
            plus_transpose(&g, &mut term, n);
            if accumulate(qd.as_mut_slice(), &term, 1e-40 * qnorm) {
                break;
            }
        }
    }
    decoupled(f, qc, h, m, &mut phi, &mut qd);

    // Double back up to the full step: Q ← Φ Q Φᵀ + Q, Φ ← Φ².
    if halvings > 0 {
        let mut sparse = SparseColumns::default();
        let mut work = Vec::new();
        for _ in 0..halvings {
            sparse.set(&phi, true);
            let q = qd.clone();
            congruence_add(&mut qd, &sparse, &q, &mut work);
            phi = square(&phi, &sparse);
        }
        decoupled(f, qc, h_s, m, &mut phi, &mut qd);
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
        let s = (crate::math::log2(one_norm(a).max(1e-300)).ceil().max(0.0) as i32) + 4;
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
            let e = crate::math::exp(-h / tau);
            // Squaring k times multiplies the relative rounding by about 2^k (k = 8 at 30 s).
            assert!(
                (phi[(0, 0)] - e).abs() <= 1e-13 * e,
                "{h}: {} vs {e}",
                phi[(0, 0)]
            );
            let v = 0.5 * q2 * tau * -crate::math::expm1(-2.0 * h / tau);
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

    /// F and Q_c of the error model at a random true point, with random sensor time
    /// constants and, for `all_blocks`, every sensor block (27 states; else the study's 15).
    fn random_model(
        rng: &mut rand_xoshiro::Xoshiro256PlusPlus,
        all_blocks: bool,
    ) -> (DMatrix<f64>, DMatrix<f64>) {
        use crate::covariance::model::{Model, TruthPoint};
        use crate::mechanization::NavState;
        use nalgebra::Vector3;
        use rand::Rng;
        let mut p = model_description::Parameters {
            gyro_gm_tau_s: crate::math::pow(10.0, rng.random_range(-1.0..4.0)),
            accel_gm_tau_s: crate::math::pow(10.0, rng.random_range(-1.0..4.0)),
            ..Default::default()
        };
        if all_blocks {
            crate::covariance::with_every_block(&mut p);
        }
        let cfg = crate::config::ModelConfig::new(&p).unwrap();
        let model = Model::initial(&cfg, crate::source::SourceSet::ALL).model;
        let mut v = || rng.random_range(-1.0..1.0);
        let point = TruthPoint {
            state: NavState::new(
                1.4 * v(),
                3.0 * v(),
                3000.0 * v(),
                Vector3::new(250.0 * v(), 250.0 * v(), 20.0 * v()),
                crate::attitude::from_euler_rad(0.5 * v(), 0.5 * v(), 3.0 * v()),
            ),
            f_n_mps2: Vector3::new(5.0 * v(), 5.0 * v(), -9.8 + 3.0 * v()),
        };
        (model.dynamics(&point), model.noise())
    }

    /// The fast paths against the plain series halved by the unbalanced ‖F h‖₁ (the
    /// algorithm before balancing and blocks), entry by entry: Φ to 1e-11 of the entry, Q_d
    /// to 1e-11 of √(Q_ii Q_jj) (its off-diagonal entries can sit twenty orders below that
    /// scale, as differences of larger products, where no summation order agrees to more
    /// than a few digits). A series cut a term early misses by about ‖A h‖ ≈ 1e-3 of the
    /// last term kept, far beyond both.
    fn assert_close(
        f: &DMatrix<f64>,
        qc: &DMatrix<f64>,
        h: f64,
        (phi, qd): (DMatrix<f64>, DMatrix<f64>),
    ) {
        let (phi0, qd0) = general(f, qc, h, one_norm(f) * h);
        let n = f.nrows();
        for j in 0..n {
            for i in 0..n {
                let (a, b) = (phi[(i, j)], phi0[(i, j)]);
                assert!(
                    (a - b).abs() <= 1e-11 * b.abs(),
                    "h {h}: Φ[{i},{j}] {a:e} vs {b:e}"
                );
                let (a, b) = (qd[(i, j)], qd0[(i, j)]);
                let scale = (qd0[(i, i)] * qd0[(j, j)]).sqrt();
                assert!(
                    (a - b).abs() <= 1e-11 * scale,
                    "h {h}: Q_d[{i},{j}] {a:e} vs {b:e} (scale {scale:e})"
                );
            }
        }
    }

    #[test]
    fn the_block_path_matches_the_plain_series_on_random_error_models() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(11);
        for case in 0..40 {
            let (f, qc) = random_model(&mut rng, case % 2 == 1);
            let h = crate::math::pow(10.0, rng.random_range(-2.0..0.5));
            let fast = blocks::discretise(&f, &qc, h)
                .unwrap_or_else(|| panic!("case {case}: no block path at h = {h}"));
            assert_close(&f, &qc, h, fast);
        }
    }

    #[test]
    fn a_sensor_coupling_that_is_not_a_rotation_goes_the_general_way() {
        // The block path sums the sensor blocks' Gram terms as if B_G B_Gᵀ were the identity
        // on their navigation block (C_b^n orthogonal): a coupling 0.1 % off is refused
        // and discretised the general way; without noise on the block it never enters a
        // Gram term and the block path takes it, still matching the plain series.
        use rand::SeedableRng;
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(13);
        let (mut f, qc) = random_model(&mut rng, false);
        for j in 9..12 {
            for i in 0..9 {
                f[(i, j)] *= 1.001;
            }
        }
        assert!(blocks::discretise(&f, &qc, 1.0).is_none());
        assert_close(&f, &qc, 1.0, discretise(&f, &qc, 1.0));
        let mut quiet = qc.clone();
        for j in 9..12 {
            quiet[(j, j)] = 0.0;
        }
        let fast = blocks::discretise(&f, &quiet, 1.0).expect("a noise-free block is taken");
        assert_close(&f, &quiet, 1.0, fast);
    }

    #[test]
    fn balanced_halving_matches_the_plain_series_on_random_error_models() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(12);
        for case in 0..20 {
            let (f, qc) = random_model(&mut rng, case % 2 == 0);
            let h = crate::math::pow(10.0, rng.random_range(-2.0..0.5));
            let norm = balanced_one_norm(&f, 0.0) * h;
            // Never above the plain norm, never below the diagonal (which no similarity moves).
            let diag = (0..f.nrows()).fold(0.0f64, |a, i| a.max(f[(i, i)].abs()));
            assert!(
                norm <= one_norm(&f) * h && norm >= diag * h,
                "case {case}: {norm}"
            );
            assert_close(&f, &qc, h, general(&f, &qc, h, norm));
        }
    }

    #[test]
    fn a_study_interval_takes_the_block_path_without_halving() {
        // The study configuration in the coordinated turn, 1 s: the nine navigation states
        // balance far below ½, so neither path halves.
        use crate::covariance::model::Model;
        let p = model_description::Parameters {
            truth_trajectory: 1,
            ..Default::default()
        };
        let cfg = crate::config::ModelConfig::new(&p).unwrap();
        let init = Model::initial(&cfg, crate::source::SourceSet::ALL);
        let f = init.model.dynamics(&init.last);
        let nav = f.view((0, 0), (9, 9)).into_owned();
        assert!(
            balanced_one_norm(&nav, 0.0) < 0.05,
            "{}",
            balanced_one_norm(&nav, 0.0)
        );
        assert!(one_norm(&f) > 8.0);
        assert!(blocks::discretise(&f, &init.model.noise(), 1.0).is_some());
    }
}
