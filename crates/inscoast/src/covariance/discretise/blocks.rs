//! The block path of [`super::discretise`]: F = [[A, B], [0, D]] with D diagonal (trailing
//! states driven only by themselves: the sensor blocks), Q_c without cross terms between the
//! blocks and diagonal on D's states.
//!
//! In the error model the only entries that ask the plain series to halve a 1 s step are
//! D's (an accelerometer Gauss–Markov τ of 0.4 s puts 2.5 on F h's diagonal); A, the
//! navigation block, balances to about 10⁻³ s⁻¹. So D's exponentials are carried by scalar
//! functions and only powers of A enter the matrix series:
//!   Φ = [[e^(A h), Φ_B], [0, e^(D h)]],  Φ_B e_j = Σ_k c_k(d_j) A^k b_j,
//!   c_k(d) = ∫₀ʰ (h − s)^k / k! e^(d s) ds
//! (from Φ_B = ∫₀ʰ e^(A (h − s)) B e^(D s) ds), and with q_j the noise intensity of state j,
//!   Q_d = Q_d(A, Q_A) + Σ_j q_j [[Σ_kl β_kl A^k b_j (A^l b_j)ᵀ, Σ_k α_k A^k b_j], [·, ∫₀ʰ e^(2 d_j s) ds]],
//!   α_k(d) = ∫₀ʰ c_k(s) e^(d s) ds,  β_kl(d) = ∫₀ʰ c_k(s) c_l(s) ds,
//! c_k(s) being c_k at horizon s. The scalars are Φ and Q_d of the chain ẏ = d y, ċ₀ = y,
//! ċ_k = c_(k−1) started at y = 1, computed by the general series (which halves for the
//! stiff d) once per (d, h) and kept per thread. They are all positive, so the sums they
//! weight are products of the model's entries as in the plain series, summed until a term
//! changes no entry by more than 1e-18 of itself: the same exactness at a fraction of the
//! work. A is the error model's nine navigation states, held in fixed-size matrices; any
//! other shape, an A that would need halving, or a series not settled within [`K_MAX`]
//! powers goes the general way.

use crate::math;
use std::cell::RefCell;
use std::rc::Rc;

use nalgebra::{DMatrix, SMatrix, SVector};

use super::{
    MAX_SERIES_NORM, MAX_TERMS, REL_TOL, balanced_one_norm, coupled_states, general, phi1,
    symmetrise,
};

/// Powers of A summed at most; a series that has not converged by then goes the general way.
const K_MAX: usize = 12;
/// Scalar tables kept per thread (one per distinct sensor time constant and step).
const MAX_TABLES: usize = 16;

/// c_k, α_k and β_kl (row-major) of one (d, h), k, l < [`K_MAX`].
struct Table {
    c: Vec<f64>,
    alpha: Vec<f64>,
    beta: Vec<f64>,
}

impl Table {
    fn new(d: f64, h: f64) -> Self {
        // States y, c_0, …, c_(K_MAX−1).
        let n = K_MAX + 1;
        let mut s = DMatrix::<f64>::zeros(n, n);
        s[(0, 0)] = d;
        for i in 1..n {
            s[(i, i - 1)] = 1.0;
        }
        let mut q = DMatrix::<f64>::zeros(n, n);
        q[(0, 0)] = 1.0;
        let norm = balanced_one_norm(&s, MAX_SERIES_NORM / h) * h;
        let (phi, qd) = general(&s, &q, h, norm);
        Self {
            c: (0..K_MAX).map(|k| phi[(1 + k, 0)]).collect(),
            alpha: (0..K_MAX).map(|k| qd[(1 + k, 0)]).collect(),
            beta: (0..K_MAX * K_MAX)
                .map(|x| qd[(1 + x / K_MAX, 1 + x % K_MAX)])
                .collect(),
        }
    }
}

/// Tables by the bits of (d, h).
type Tables = Vec<((u64, u64), Rc<Table>)>;

thread_local! {
    static TABLES: RefCell<Tables> = const { RefCell::new(Vec::new()) };
}

/// The table of (d, h), from the thread's cache (keyed by the exact bits) or computed.
fn table(d: f64, h: f64) -> Rc<Table> {
    let key = (d.to_bits(), h.to_bits());
    TABLES.with(|t| {
        let mut t = t.borrow_mut();
        if let Some((_, tab)) = t.iter().find(|(k, _)| *k == key) {
            return tab.clone();
        }
        let tab = Rc::new(Table::new(d, h));
        if t.len() == MAX_TABLES {
            t.remove(0);
        }
        t.push((key, tab.clone()));
        tab
    })
}

/// Navigation states: the block path is written for this size of A (fixed-size matrices).
const M: usize = 9;
type Vm = SVector<f64, M>;
type Mm = SMatrix<f64, M, M>;

/// Whether no entry of `term` changes its entry of `sum` (which already includes it): as
/// the general series decides it. Stops at the first entry that still matters.
fn settled(term: &[f64], sum: &[f64], floor: f64) -> bool {
    !term
        .iter()
        .zip(sum)
        .any(|(&t, &s)| (t.abs() > REL_TOL * s.abs()) & (t.abs() > floor))
}

/// e^(A h) and ∫₀ʰ e^(A s) Q e^(Aᵀ s) ds by the plain series, for an A whose balanced
/// ‖A h‖₁ is at most ½ (no halving).
fn navigation(a: &Mm, q: &Mm, h: f64) -> (Mm, Mm) {
    let ah = a * h;
    let mut phi = Mm::identity();
    let mut term = Mm::identity();
    let floor = 1e-40 * (1.0 + ah.abs().column_sum().max());
    for k in 1..=MAX_TERMS {
        term = (term * ah) * (1.0 / k as f64);
        phi += term;
        if settled(term.as_slice(), phi.as_slice(), floor) {
            break;
        }
    }
    let mut qd = q * h;
    let qnorm = qd.abs().column_sum().max();
    if qnorm > 0.0 {
        let mut term = qd;
        for k in 1..=MAX_TERMS {
            let g = (ah * term) * (1.0 / (k + 1) as f64);
            term = g + g.transpose();
            qd += term;
            if settled(term.as_slice(), qd.as_slice(), 1e-40 * qnorm) {
                break;
            }
        }
    }
    (phi, qd)
}

/// Φ and Q_d of finite `f`, `qc` over `h` by the block path (module header), or `None` when
/// the input does not have its structure (nine coupled states first) or its A needs
/// halving at `h`.
pub(super) fn discretise(
    f: &DMatrix<f64>,
    qc: &DMatrix<f64>,
    h: f64,
) -> Option<(DMatrix<f64>, DMatrix<f64>)> {
    if h <= 0.0 {
        return None;
    }
    let n = f.nrows();
    if n <= M || coupled_states(f) != M {
        return None;
    }
    let (m, r) = (M, n - M);
    for (j, col) in qc.as_slice().chunks_exact(n).enumerate() {
        let cross = if j < m { &col[m..] } else { col };
        if cross
            .iter()
            .enumerate()
            .any(|(i, &x)| x != 0.0 && i + n - cross.len() != j)
        {
            return None;
        }
    }
    let norm = balanced_one_norm(&f.view((0, 0), (m, m)).into_owned(), MAX_SERIES_NORM / h) * h;
    if norm > MAX_SERIES_NORM {
        return None;
    }
    let a = Mm::from_fn(|i, j| f[(i, j)]);
    let (phi_a, qd_a) = navigation(&a, &Mm::from_fn(|i, j| qc[(i, j)]), h);
    let d: Vec<f64> = (m..n).map(|j| f[(j, j)]).collect();
    let q: Vec<f64> = (m..n).map(|j| qc[(j, j)]).collect();
    let tabs: Vec<Rc<Table>> = d.iter().map(|&dj| table(dj, h)).collect();

    // ws[k r + j] = A^k b_j.
    let mut ws: Vec<Vm> = Vec::with_capacity(K_MAX * r);
    ws.extend((0..r).map(|jj| Vm::from_fn(|i, _| f[(i, m + jj)])));
    let mut phib = vec![Vm::zeros(); r];
    let mut qnb = vec![Vm::zeros(); r];
    let mut qnn = qd_a;
    let (mut floor_phi, mut floor_qnb, mut floor_qnn) = (0.0, 0.0, 0.0);
    let mut converged = false;
    for k in 0..K_MAX {
        let mut quiet = true;
        // The shell of pairs with max(k, l) = k: G + Gᵀ with
        // G = Σ_j q_j A^k b_j (Σ_(l<k) β_kl A^l b_j + β_kk/2 A^k b_j)ᵀ.
        let mut g = Mm::zeros();
        for jj in 0..r {
            let (tab, qj) = (&tabs[jj], q[jj]);
            let w = ws[k * r + jj];
            let t = w * tab.c[k];
            phib[jj] += t;
            quiet = quiet && settled(t.as_slice(), phib[jj].as_slice(), floor_phi);
            let t = w * (qj * tab.alpha[k]);
            qnb[jj] += t;
            quiet = quiet && settled(t.as_slice(), qnb[jj].as_slice(), floor_qnb);
            let beta = &tab.beta[k * K_MAX..k * K_MAX + k + 1];
            let mut u = w * (0.5 * qj * beta[k]);
            for (l, &b) in beta[..k].iter().enumerate() {
                u += ws[l * r + jj] * (qj * b);
            }
            g.ger(1.0, &w, &u, 1.0);
        }
        let shell = g + g.transpose();
        qnn += shell;
        quiet = quiet && settled(shell.as_slice(), qnn.as_slice(), floor_qnn);
        if k == 0 {
            let max = |v: &[Vm]| v.iter().fold(0.0f64, |a, x| a.max(x.amax()));
            floor_phi = 1e-40 * max(&phib);
            floor_qnb = 1e-40 * max(&qnb);
            floor_qnn = 1e-40 * qnn.amax();
        } else if quiet {
            converged = true;
            break;
        }
        if k + 1 < K_MAX {
            for jj in 0..r {
                let next = a * ws[k * r + jj];
                ws.push(next);
            }
        }
    }
    if !converged {
        return None;
    }

    let mut phi = DMatrix::<f64>::zeros(n, n);
    let mut qd = DMatrix::<f64>::zeros(n, n);
    phi.view_mut((0, 0), (m, m)).copy_from(&phi_a);
    qd.view_mut((0, 0), (m, m)).copy_from(&qnn);
    for jj in 0..r {
        phi.view_mut((0, m + jj), (m, 1)).copy_from(&phib[jj]);
        qd.view_mut((0, m + jj), (m, 1)).copy_from(&qnb[jj]);
        qd.view_mut((m + jj, 0), (1, m))
            .copy_from(&qnb[jj].transpose());
        phi[(m + jj, m + jj)] = math::exp(d[jj] * h);
        qd[(m + jj, m + jj)] = q[jj] * h * phi1(2.0 * d[jj] * h);
    }
    symmetrise(&mut qd);
    Some((phi, qd))
}
