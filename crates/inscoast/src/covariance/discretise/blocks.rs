//! The block path of [`super::discretise`]: F = [[A, B], [0, D]] with D diagonal (trailing
//! states driven only by themselves: the sensor blocks), Q_c without cross terms between the
//! blocks and diagonal on D's states.
//!
//! In the error model the only entries that ask the plain series to halve a 1 s step are
//! D's (an accelerometer Gauss–Markov τ of 0.4 s puts 2.5 on F h's diagonal); A, the
//! navigation block, balances to about 10⁻³ s⁻¹. So D's exponentials are carried by scalar
//! functions and only the powers T_k = (A h)^k / k! enter the matrix series:
//!   Φ = [[Σ_k T_k, Φ_B], [0, e^(D h)]],  Φ_B e_j = Σ_k c̃_k(d_j) T_k b_j,
//!   c̃_k(d) = k!/h^k ∫₀ʰ (h − s)^k / k! e^(d s) ds
//! (from Φ_B = ∫₀ʰ e^(A (h − s)) B e^(D s) ds), and with q_j the noise intensity of state j,
//!   Q_d = Σ_kl T_k (γ̃_kl Q_A + Σ_j q_j β̃_kl(d_j) b_j b_jᵀ) T_lᵀ  on the navigation block,
//!   Q_d e_j = q_j Σ_k α̃_k(d_j) T_k b_j  between it and state j,
//! γ̃_kl = h/(k + l + 1) the white drive's weights (∫₀ʰ s^(k+l) ds, rescaled like the
//! others) and α̃_k, β̃_kl those of Q_d of the chain ẏ = d y, ċ₀ = y, ċ_k = c_(k−1) started at
//! y = 1 (α_k = ∫₀ʰ c_k(s) e^(d s) ds, β_kl = ∫₀ʰ c_k(s) c_l(s) ds, c_k(s) being c_k at horizon
//! s, times k! l!/h^(k+l)). The chain is computed at unit horizon, d h on its diagonal, by the
//! general series (which halves for a stiff d h) once per (d, h) and kept per thread.
//!
//! What makes one series serve both the white drives and the sensor states: in the error
//! model Q_A is a constant per three-state block X of the navigation state (accelerometer
//! white noise on δv, gyro white noise on ε) and each sensor block drives one such block
//! through C_b^n, a rotation, so Σ_(j ∈ block) b_j b_jᵀ is the identity on X. (C_b^n is
//! orthogonal to its rounding; the block path checks C Cᵀ = I to [`ORTHO_TOL`], and using
//! the identity changes the sensor terms by no more than that, relatively.) The navigation
//! block is then Σ_X Σ_kl ω^X_kl T_k P_X T_lᵀ with one weight table ω^X per block (white and
//! sensor weights summed, all positive): a sum of products of the model's own entries, as
//! in the plain series, over six columns of the T_k (the δv and ε ones) and their Gram
//! weights, whatever the number of sensor blocks.
//!
//! The sums run over k = 0, 1, … (pairs by their larger index) until the last term changes
//! no entry of Σ T_k, of the Σ_k c̃_k T_k P_X and Σ_k α̃_k T_k P_X that Φ_B and the cross
//! terms are products of, or of the navigation block, by more than 1e-18 of itself: the
//! same exactness as the plain series at a fraction of the work. T_(k+1) is A h T_k/(k + 1)
//! with A's zero entries skipped (44 of 81 in the error model), every product in one
//! fixed order with separate multiply and add, so the same bits on every CPU. Any other
//! shape, an A that would need halving, sensor blocks that are not a rotation of their
//! navigation block, or a series not settled within [`K_MAX`] powers goes the general way.

use std::cell::RefCell;
use std::rc::Rc;

use nalgebra::DMatrix;

use super::{MAX_SERIES_NORM, REL_TOL, balanced_one_norm, coupled_states, general, phi1};

/// Powers of A summed at most; a series that has not converged by then goes the general way.
const K_MAX: usize = 12;
/// Scalar tables kept per thread (one per distinct sensor time constant and step).
const MAX_TABLES: usize = 16;
/// Largest entry of C Cᵀ − I accepted for a noisy sensor block's 3 × 3 coupling C.
const ORTHO_TOL: f64 = 64.0 * f64::EPSILON;

/// Navigation states: the block path is written for this size of A (fixed-size arrays).
const M: usize = 9;
/// A 9 × 9 matrix, row by row.
type Rows = [[f64; M]; M];
/// Weights (k, l) of one navigation block's drives.
type Weights = [[f64; K_MAX]; K_MAX];

/// c̃_k, α̃_k and β̃_kl of one (d, h) (module header), k, l < [`K_MAX`].
struct Table {
    c: [f64; K_MAX],
    alpha: [f64; K_MAX],
    beta: Weights,
}

impl Table {
    fn new(d: f64, h: f64) -> Self {
        // The chain at unit horizon with d h on its diagonal: c_k(d, h) = h^(k+1) c_k(d h, 1),
        // α_k(d, h) = h^(k+2) α_k(d h, 1), β_kl(d, h) = h^(k+l+3) β_kl(d h, 1).
        let n = K_MAX + 1;
        let mut s = DMatrix::<f64>::zeros(n, n);
        s[(0, 0)] = d * h;
        for i in 1..n {
            s[(i, i - 1)] = 1.0;
        }
        let mut q = DMatrix::<f64>::zeros(n, n);
        q[(0, 0)] = 1.0;
        let norm = balanced_one_norm(&s, MAX_SERIES_NORM);
        let (phi, qd) = general(&s, &q, 1.0, norm);
        let mut fact = [1.0; K_MAX];
        for k in 1..K_MAX {
            fact[k] = fact[k - 1] * k as f64;
        }
        let (h2, h3) = (h * h, h * h * h);
        let mut t = Self {
            c: [0.0; K_MAX],
            alpha: [0.0; K_MAX],
            beta: [[0.0; K_MAX]; K_MAX],
        };
        for k in 0..K_MAX {
            t.c[k] = h * (fact[k] * phi[(1 + k, 0)]);
            t.alpha[k] = h2 * (fact[k] * qd[(1 + k, 0)]);
            for l in 0..K_MAX {
                t.beta[k][l] = h3 * (fact[k] * fact[l] * qd[(1 + k, 1 + l)]);
            }
        }
        t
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

/// Whether no entry of `term` changes its entry of `sum` (which already includes it): as
/// the general series decides it. Stops at the first entry that still matters.
fn settled(term: &[f64], sum: &[f64], floor: f64) -> bool {
    !term
        .iter()
        .zip(sum)
        .any(|(&t, &s)| (t.abs() > REL_TOL * s.abs()) & (t.abs() > floor))
}

/// Largest absolute entry.
fn amax(a: &[f64]) -> f64 {
    a.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

/// A h, row by row, zeros skipped.
struct SparseRows {
    start: [usize; M + 1],
    /// (column, value) of the nonzero entries, row after row.
    entries: [(usize, f64); M * M],
}

impl SparseRows {
    fn new(f: &DMatrix<f64>, h: f64) -> Self {
        let mut s = Self {
            start: [0; M + 1],
            entries: [(0, 0.0); M * M],
        };
        let mut e = 0;
        for i in 0..M {
            for l in 0..M {
                let v = f[(i, l)];
                if v != 0.0 {
                    s.entries[e] = (l, v * h);
                    e += 1;
                }
            }
            s.start[i + 1] = e;
        }
        s
    }

    /// out = (self · x) · c, each row of out summed over ascending columns of self, from its
    /// first product, with separate multiply and add.
    fn mul_scaled(&self, x: &Rows, c: f64, out: &mut Rows) {
        for (i, o) in out.iter_mut().enumerate() {
            let row = &self.entries[self.start[i]..self.start[i + 1]];
            let Some((&(l, v), rest)) = row.split_first() else {
                *o = [0.0; M];
                continue;
            };
            let w = v * c;
            let mut acc = [0.0; M];
            for (a, &xv) in acc.iter_mut().zip(&x[l]) {
                *a = xv * w;
            }
            for &(l, v) in rest {
                let w = v * c;
                for (a, &xv) in acc.iter_mut().zip(&x[l]) {
                    *a += xv * w;
                }
            }
            *o = acc;
        }
    }
}

/// The term of the navigation block's sum for pairs with larger index k, G + Gᵀ with
/// G = Σ_(c ≥ LO) T_k e_c u_cᵀ, u_c = Σ_(l<k) ω_kl T_l e_c + ω_kk/2 T_k e_c (ω of column
/// c's block). Columns below `LO` carry no drive.
fn shell<const LO: usize>(t: &[Rows], k: usize, w: &[Weights; 3], out: &mut Rows) {
    let tk = &t[k];
    let mut wk = [0.0; M];
    for (c, x) in wk.iter_mut().enumerate().skip(LO) {
        *x = 0.5 * w[c / 3][k][k];
    }
    // u[j][c] = u_c's entry j.
    let mut u = [[0.0; M]; M];
    for (uj, tj) in u.iter_mut().zip(tk) {
        for c in LO..M {
            uj[c] = tj[c] * wk[c];
        }
    }
    for (l, tl) in t[..k].iter().enumerate() {
        for (c, x) in wk.iter_mut().enumerate().skip(LO) {
            *x = w[c / 3][k][l];
        }
        for (uj, tj) in u.iter_mut().zip(tl) {
            for c in LO..M {
                uj[c] += tj[c] * wk[c];
            }
        }
    }
    let mut ut = [[0.0; M]; M];
    for (j, uj) in u.iter().enumerate() {
        for c in LO..M {
            ut[c][j] = uj[c];
        }
    }
    let mut g = [[0.0; M]; M];
    for (gi, ti) in g.iter_mut().zip(tk) {
        let x = ti[LO];
        for (a, &v) in gi.iter_mut().zip(&ut[LO]) {
            *a = v * x;
        }
        for c in LO + 1..M {
            let x = ti[c];
            for (a, &v) in gi.iter_mut().zip(&ut[c]) {
                *a += v * x;
            }
        }
    }
    for i in 0..M {
        for j in 0..M {
            out[i][j] = g[i][j] + g[j][i];
        }
    }
}

/// A sensor block's drive into navigation block `x`: the accumulated Σ_k c̃_k T_k P_X and
/// Σ_k α̃_k T_k P_X (columns 3x..3x+3 of the T_k).
struct Drive {
    x: usize,
    d: f64,
    noisy: bool,
    table: Rc<Table>,
    psi: [[f64; 3]; M],
    alpha: [[f64; 3]; M],
}

/// Φ and Q_d of finite `f`, `qc` over `h` by the block path (module header), or `None` when
/// the input does not have its structure (nine coupled states first, three-state sensor
/// blocks each driving one navigation block through a rotation, Q_c constant on each
/// navigation block) or its A needs halving at `h`.
pub(super) fn discretise(
    f: &DMatrix<f64>,
    qc: &DMatrix<f64>,
    h: f64,
) -> Option<(DMatrix<f64>, DMatrix<f64>)> {
    if h <= 0.0 {
        return None;
    }
    let n = f.nrows();
    if n <= M || (n - M) % 3 != 0 || coupled_states(f) != M {
        return None;
    }
    let m = M;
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
    // Q_c on the navigation states: diagonal, one value per block.
    let mut q_nav = [0.0; 3];
    for (x, qx) in q_nav.iter_mut().enumerate() {
        *qx = qc[(3 * x, 3 * x)];
        if (3 * x..3 * x + 3).any(|i| qc[(i, i)].to_bits() != qx.to_bits()) {
            return None;
        }
    }
    if (0..m).any(|j| (0..m).any(|i| i != j && qc[(i, j)] != 0.0)) {
        return None;
    }
    let norm = balanced_one_norm(&f.view((0, 0), (m, m)).into_owned(), MAX_SERIES_NORM / h) * h;
    if norm > MAX_SERIES_NORM {
        return None;
    }

    // Sensor blocks: the navigation block each drives (None: drives nothing), its time
    // constant's d and its noise intensity, shared by its three states.
    let mut weights: [Weights; 3] = [[[0.0; K_MAX]; K_MAX]; 3];
    let mut drives: Vec<Drive> = Vec::new();
    // Per sensor block: index into `drives`.
    let mut block_drive: Vec<Option<usize>> = Vec::with_capacity((n - m) / 3);
    for s in (m..n).step_by(3) {
        let (d, q) = (f[(s, s)], qc[(s, s)]);
        if (s..s + 3)
            .any(|j| f[(j, j)].to_bits() != d.to_bits() || qc[(j, j)].to_bits() != q.to_bits())
        {
            return None;
        }
        let rows_hit = |x: usize| (s..s + 3).any(|j| (3 * x..3 * x + 3).any(|i| f[(i, j)] != 0.0));
        let hit: Vec<usize> = (0..3).filter(|&x| rows_hit(x)).collect();
        let x = match hit.as_slice() {
            [] => {
                block_drive.push(None);
                continue;
            }
            [x] => *x,
            _ => return None,
        };
        if q != 0.0 {
            // C Cᵀ = I on the block's rows.
            for a in 0..3 {
                for b in 0..3 {
                    let mut cc = f[(3 * x + a, s)] * f[(3 * x + b, s)];
                    for j in s + 1..s + 3 {
                        cc += f[(3 * x + a, j)] * f[(3 * x + b, j)];
                    }
                    let id = if a == b { 1.0 } else { 0.0 };
                    if !((cc - id).abs() <= ORTHO_TOL) {
                        return None;
                    }
                }
            }
        }
        let at = match drives
            .iter()
            .position(|dr| dr.x == x && dr.d.to_bits() == d.to_bits())
        {
            Some(at) => at,
            None => {
                drives.push(Drive {
                    x,
                    d,
                    noisy: false,
                    table: table(d, h),
                    psi: [[0.0; 3]; M],
                    alpha: [[0.0; 3]; M],
                });
                drives.len() - 1
            }
        };
        if q != 0.0 {
            drives[at].noisy = true;
            let beta = &drives[at].table.beta;
            for (wk, bk) in weights[x].iter_mut().zip(beta) {
                for (w, &b) in wk.iter_mut().zip(bk) {
                    *w += q * b;
                }
            }
        }
        block_drive.push(Some(at));
    }
    for (x, &qx) in q_nav.iter().enumerate() {
        if qx != 0.0 {
            for (k, wk) in weights[x].iter_mut().enumerate() {
                for (l, w) in wk.iter_mut().enumerate() {
                    *w += qx * (h / (k + l + 1) as f64);
                }
            }
        }
    }
    // The first navigation block with a drive; the sum skips the columns before it.
    let lo = (0..3).find(|&x| weights[x][0][0] != 0.0).unwrap_or(3);

    let a = SparseRows::new(f, h);
    let mut t: Vec<Rows> = Vec::with_capacity(K_MAX);
    let mut id = [[0.0; M]; M];
    for (i, r) in id.iter_mut().enumerate() {
        r[i] = 1.0;
    }
    t.push(id);
    let mut phi_a = id;
    let mut qnn = [[0.0; M]; M];
    let mut sh = [[0.0; M]; M];
    let ah_norm = (0..m)
        .map(|j| (0..m).map(|i| (f[(i, j)] * h).abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let floor_phi = 1e-40 * (1.0 + ah_norm);
    let (mut floor_psi, mut floor_alpha, mut floor_q) = (0.0, 0.0, 0.0);
    let mut converged = false;
    for k in 0..K_MAX {
        if k > 0 {
            let mut next = [[0.0; M]; M];
            a.mul_scaled(&t[k - 1], 1.0 / k as f64, &mut next);
            t.push(next);
        }
        let tk = &t[k];
        let mut quiet = true;
        if k > 0 {
            for (p, r) in phi_a.iter_mut().zip(tk) {
                for (pv, &rv) in p.iter_mut().zip(r) {
                    *pv += rv;
                }
            }
            quiet = settled(tk.as_flattened(), phi_a.as_flattened(), floor_phi);
        }
        for dr in drives.iter_mut() {
            let (c, al, x0) = (dr.table.c[k], dr.table.alpha[k], 3 * dr.x);
            let mut tp = [[0.0; 3]; M];
            for (tr, r) in tp.iter_mut().zip(tk) {
                tr.copy_from_slice(&r[x0..x0 + 3]);
            }
            let mut term = [[0.0; 3]; M];
            for ((p, o), r) in dr.psi.iter_mut().zip(term.iter_mut()).zip(&tp) {
                for ((pv, ov), &rv) in p.iter_mut().zip(o.iter_mut()).zip(r) {
                    *ov = rv * c;
                    *pv += *ov;
                }
            }
            quiet =
                quiet && (k == 0 || settled(term.as_flattened(), dr.psi.as_flattened(), floor_psi));
            if dr.noisy {
                for ((p, o), r) in dr.alpha.iter_mut().zip(term.iter_mut()).zip(&tp) {
                    for ((pv, ov), &rv) in p.iter_mut().zip(o.iter_mut()).zip(r) {
                        *ov = rv * al;
                        *pv += *ov;
                    }
                }
                quiet = quiet
                    && (k == 0
                        || settled(term.as_flattened(), dr.alpha.as_flattened(), floor_alpha));
            }
        }
        if lo < 3 {
            match lo {
                0 => shell::<0>(&t, k, &weights, &mut sh),
                1 => shell::<3>(&t, k, &weights, &mut sh),
                _ => shell::<6>(&t, k, &weights, &mut sh),
            }
            for (qr, sr) in qnn.iter_mut().zip(&sh) {
                for (qv, &sv) in qr.iter_mut().zip(sr) {
                    *qv += sv;
                }
            }
            quiet = quiet && (k == 0 || settled(sh.as_flattened(), qnn.as_flattened(), floor_q));
        }
        if k == 0 {
            let max = |v: &mut dyn Iterator<Item = &[[f64; 3]; M]>| {
                v.fold(0.0f64, |a, x| a.max(amax(x.as_flattened())))
            };
            floor_psi = 1e-40 * max(&mut drives.iter().map(|d| &d.psi));
            floor_alpha = 1e-40 * max(&mut drives.iter().map(|d| &d.alpha));
            floor_q = 1e-40 * amax(qnn.as_flattened());
        } else if quiet {
            converged = true;
            break;
        }
    }
    if !converged {
        return None;
    }

    let mut phi = DMatrix::<f64>::zeros(n, n);
    let mut qd = DMatrix::<f64>::zeros(n, n);
    for i in 0..m {
        for j in 0..m {
            phi[(i, j)] = phi_a[i][j];
            qd[(i, j)] = qnn[i][j];
        }
    }
    for (b, drive) in block_drive.iter().enumerate() {
        let s = m + 3 * b;
        let (d, q) = (f[(s, s)], qc[(s, s)]);
        if let Some(at) = *drive {
            let dr = &drives[at];
            let x0 = 3 * dr.x;
            for j in s..s + 3 {
                let bj = [f[(x0, j)], f[(x0 + 1, j)], f[(x0 + 2, j)]];
                for i in 0..m {
                    let (p, al) = (&dr.psi[i], &dr.alpha[i]);
                    phi[(i, j)] = p[0] * bj[0] + p[1] * bj[1] + p[2] * bj[2];
                    if q != 0.0 {
                        let v = q * (al[0] * bj[0] + al[1] * bj[1] + al[2] * bj[2]);
                        qd[(i, j)] = v;
                        qd[(j, i)] = v;
                    }
                }
            }
        }
        for j in s..s + 3 {
            phi[(j, j)] = crate::math::exp(d * h);
            qd[(j, j)] = q * h * phi1(2.0 * d * h);
        }
    }
    Some((phi, qd))
}
