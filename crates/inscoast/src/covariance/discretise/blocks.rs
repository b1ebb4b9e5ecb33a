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
//! s, times k! l!/h^(k+l)). The chain is computed at unit horizon, d h on its diagonal, by
//! [`chain`] (its power series on a halved horizon, then doublings that add only positive
//! terms) once per (d, h); the weights, which depend on h, Q_c and the time constants but
//! not on the truth, once per such set ([`Plan`]); both are kept per thread.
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
use std::thread::LocalKey;

use nalgebra::DMatrix;

#[cfg(test)]
use super::balanced_one_norm;
use super::{MAX_SERIES_NORM, REL_TOL, balanced_abs_one_norm, phi1};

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
    /// The table of (d, h), or None when d h is too stiff for [`chain`].
    fn new(d: f64, h: f64) -> Option<Self> {
        // The chain at unit horizon with d h on its diagonal: c_k(d, h) = h^(k+1) c_k(d h, 1),
        // α_k(d, h) = h^(k+2) α_k(d h, 1), β_kl(d, h) = h^(k+l+3) β_kl(d h, 1).
        let (c, alpha, beta) = chain(d * h)?;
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
            t.c[k] = h * (fact[k] * c[k]);
            t.alpha[k] = h2 * (fact[k] * alpha[k]);
            for l in 0..K_MAX {
                t.beta[k][l] = h3 * (fact[k] * fact[l] * beta[k][l]);
            }
        }
        Some(t)
    }
}

/// Series terms at most in [`chain`].
const CHAIN_TERMS: usize = 30;
/// Halvings at most in [`chain`] (|d h| up to 2^39): stiffer chains go the general way.
const CHAIN_HALVINGS: u32 = 40;

/// c_k(x, 1), α_k(x, 1) and β_kl(x, 1), k, l < [`K_MAX`], of the chain ẏ = x y, ċ₀ = y,
/// ċ_k = c_(k−1) from y = 1 (the module header's, at unit horizon). At a horizon t = 2^(−p)
/// with |x t| ≤ ½ they are power series in y = x t,
///   c_k = t^(k+1) Σ_m y^m/(m+k+1)!,
///   α_k = t^(k+2) Σ_p y^p/(p+k+2) Σ_(m≤p) 1/((m+k+1)! (p−m)!),
///   β_kl = t^(k+l+3) Σ_p y^p/(p+k+l+3) Σ_(m≤p) 1/((m+k+1)! (p−m+l+1)!),
/// each summed until its term changes no entry by more than 1e-18 of itself (the ½ bounds
/// the cancellation as for the matrix series); then p doublings of the horizon, Φ(2t) =
/// Φ(t)², Q(2t) = Φ(t) Q(t) Φ(t)ᵀ + Q(t), written out for the chain's Φ = [[e, 0], [c, N]]
/// (N_kj = t^(k−j)/(k−j)!): every term of a doubling is a product of positive numbers.
fn chain(x: f64) -> Option<([f64; K_MAX], [f64; K_MAX], Weights)> {
    const K: usize = K_MAX;
    const L: usize = K + CHAIN_TERMS + 2;
    let mut t = 1.0f64;
    let mut halvings = 0;
    while x.abs() * t > MAX_SERIES_NORM {
        if halvings == CHAIN_HALVINGS {
            return None;
        }
        t *= 0.5;
        halvings += 1;
    }
    let y = x * t;
    // inv[i] = 1/i!
    let mut inv = [1.0; L];
    for i in 1..L {
        inv[i] = inv[i - 1] / i as f64;
    }
    // tp[i] = t^i (exact: t is a power of two).
    let mut tp = [1.0; 2 * K + 2];
    for i in 1..tp.len() {
        tp[i] = tp[i - 1] * t;
    }

    let mut c = [0.0; K];
    for (k, ck) in c.iter_mut().enumerate() {
        let (mut sum, mut yp) = (0.0, 1.0);
        for m in 0..CHAIN_TERMS {
            let term = yp * inv[m + k + 1];
            sum += term;
            if term.abs() <= REL_TOL * sum.abs() {
                break;
            }
            yp *= y;
        }
        *ck = sum * tp[k + 1];
    }

    // s[v][u] = Σ_(m≤p) inv[m+u] inv[p−m+v] at the current p, by
    // s_p[u] = inv[u] inv[p+v] + s_(p−1)[u+1].
    let mut s = [[0.0; L]; K + 1];
    let mut alpha = [0.0; K];
    let mut beta = [[0.0; K]; K];
    let mut yp = 1.0;
    let mut converged = false;
    for p in 0..CHAIN_TERMS {
        for (v, sv) in s.iter_mut().enumerate() {
            for u in 0..L - 1 - p {
                sv[u] = if p == 0 {
                    inv[u] * inv[v]
                } else {
                    inv[u] * inv[p + v] + sv[u + 1]
                };
            }
        }
        let mut quiet = true;
        for k in 0..K {
            let term = yp / (p + k + 2) as f64 * s[0][k + 1];
            alpha[k] += term;
            quiet &= term.abs() <= REL_TOL * alpha[k].abs();
            for l in 0..K {
                let term = yp / (p + k + l + 3) as f64 * s[l + 1][k + 1];
                beta[k][l] += term;
                quiet &= term.abs() <= REL_TOL * beta[k][l].abs();
            }
        }
        if p > 0 && quiet {
            converged = true;
            break;
        }
        yp *= y;
    }
    if !converged {
        return None;
    }
    for (k, a) in alpha.iter_mut().enumerate() {
        *a *= tp[k + 2];
    }
    for (k, b) in beta.iter_mut().enumerate() {
        for (l, v) in b.iter_mut().enumerate() {
            *v *= tp[k + l + 3];
        }
    }

    let mut e = crate::math::exp(y);
    let mut q00 = t * phi1(2.0 * y);
    for _ in 0..halvings {
        // N_kj = t^(k−j)/(k−j)! at the current t.
        let nk = |i: usize| tp[i] * inv[i];
        let mut na = [0.0; K];
        let mut nc = [0.0; K];
        let mut nb = [[0.0; K]; K];
        for k in 0..K {
            for j in 0..=k {
                let w = nk(k - j);
                na[k] += w * alpha[j];
                nc[k] += w * c[j];
                for (o, &b) in nb[k].iter_mut().zip(&beta[j]) {
                    *o += w * b;
                }
            }
        }
        let mut next = [[0.0; K]; K];
        for k in 0..K {
            for l in 0..=k {
                let mut nbn = 0.0;
                for (i, &b) in nb[k][..=l].iter().enumerate() {
                    nbn += b * nk(l - i);
                }
                let v = q00 * c[k] * c[l] + c[k] * na[l] + na[k] * c[l] + nbn + beta[k][l];
                next[k][l] = v;
                next[l][k] = v;
            }
        }
        beta = next;
        for k in 0..K {
            alpha[k] += e * (c[k] * q00 + na[k]);
            c[k] = c[k] * e + nc[k];
        }
        q00 += e * e * q00;
        e *= e;
        t *= 2.0;
        for i in 1..tp.len() {
            tp[i] = tp[i - 1] * t;
        }
    }
    Some((c, alpha, beta))
}

/// A thread's small cache: values by the exact bits of what they were computed from, at
/// most a fixed number, the oldest dropped first.
type Cache<K, V> = RefCell<Vec<(K, Rc<V>)>>;

/// The value of `key` from `cache` (at most `cap` entries), or made by `make` and kept;
/// `None` from `make` is returned and not kept.
fn cached<K: PartialEq, V>(
    cache: &'static LocalKey<Cache<K, V>>,
    cap: usize,
    key: K,
    make: impl FnOnce() -> Option<V>,
) -> Option<Rc<V>> {
    cache.with(|c| {
        let mut c = c.borrow_mut();
        if let Some((_, v)) = c.iter().find(|(k, _)| *k == key) {
            return Some(v.clone());
        }
        let v = Rc::new(make()?);
        if c.len() == cap {
            c.remove(0);
        }
        c.push((key, v.clone()));
        Some(v)
    })
}

thread_local! {
    /// Tables by the bits of (d, h).
    static TABLES: Cache<(u64, u64), Table> = const { RefCell::new(Vec::new()) };
}

/// The table of (d, h), from the thread's cache (keyed by the exact bits) or computed (None:
/// d h too stiff).
fn table(d: f64, h: f64) -> Option<Rc<Table>> {
    cached(&TABLES, MAX_TABLES, (d.to_bits(), h.to_bits()), || {
        Table::new(d, h)
    })
}

/// Whether no entry of `term` changes its entry of `sum` (which already includes it): as
/// the general series decides it. The scan starts at `*from` (where the previous check found
/// an entry that still mattered, and where this one leaves the next it finds): the answer
/// is the same from any start, the work far less while the series still converges.
fn settled(term: &[f64], sum: &[f64], floor: f64, from: &mut usize) -> bool {
    let matters = |i: usize| {
        let (t, s) = (term[i].abs(), sum[i].abs());
        (t > REL_TOL * s) & (t > floor)
    };
    let n = term.len();
    let start = (*from).min(n);
    match (start..n).chain(0..start).find(|&i| matters(i)) {
        Some(i) => {
            *from = i;
            false
        }
        None => true,
    }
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

    /// out = self; then sum += out.
    fn scatter(&self, out: &mut Rows, sum: &mut Rows) {
        *out = [[0.0; M]; M];
        for (i, (o, s)) in out.iter_mut().zip(sum.iter_mut()).enumerate() {
            for &(l, v) in &self.entries[self.start[i]..self.start[i + 1]] {
                o[l] = v;
                s[l] += v;
            }
        }
    }

    /// out = (self · x) · c, each row of out summed over ascending columns of self, from its
    /// first product, with separate multiply and add; then sum += out.
    fn mul_scaled(&self, x: &Rows, c: f64, out: &mut Rows, sum: &mut Rows) {
        for (i, (o, s)) in out.iter_mut().zip(sum.iter_mut()).enumerate() {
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
            for (sv, &a) in s.iter_mut().zip(&acc) {
                *sv += a;
            }
        }
    }
}

/// Weights (k, l) of the navigation block's sum, column by column: ω^X_kl of the column's
/// block X, halved for k = l.
type ColumnWeights = [[[f64; M]; K_MAX]; K_MAX];

/// The term of the navigation block's sum for pairs with larger index k, G + Gᵀ with
/// G = Σ_(c ≥ LO) T_k e_c u_cᵀ, u_c = Σ_(l<k) ω_kl T_l e_c + ω_kk/2 T_k e_c (ω of column
/// c's block), into `out` and added to `sum`. Columns below `LO` carry no drive.
fn shell<const LO: usize>(t: &[Rows], k: usize, w: &ColumnWeights, out: &mut Rows, sum: &mut Rows) {
    let tk = &t[k];
    if k == 0 {
        // T_0 = I: G = diag(ω_00/2) on the driven columns.
        *out = [[0.0; M]; M];
        for c in LO..M {
            out[c][c] = w[0][0][c] + w[0][0][c];
            sum[c][c] += out[c][c];
        }
        return;
    }
    // u[j][c] = u_c's entry j.
    let mut u = [[0.0; M]; M];
    let wk = &w[k][k];
    for (uj, tj) in u.iter_mut().zip(tk) {
        for c in LO..M {
            uj[c] = tj[c] * wk[c];
        }
    }
    for (tl, wl) in t[..k].iter().zip(&w[k]) {
        for (uj, tj) in u.iter_mut().zip(tl) {
            for c in LO..M {
                uj[c] += tj[c] * wl[c];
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
            let v = g[i][j] + g[j][i];
            out[i][j] = v;
            sum[i][j] += v;
        }
    }
}

/// term = c · (columns x0..x0+3 of t), sum += term.
fn add_columns(t: &Rows, x0: usize, c: f64, term: &mut [[f64; 3]; M], sum: &mut [[f64; 3]; M]) {
    for ((s, o), r) in sum.iter_mut().zip(term.iter_mut()).zip(t) {
        for a in 0..3 {
            o[a] = r[x0 + a] * c;
            s[a] += o[a];
        }
    }
}

/// Sensor blocks whose drives are summed at most (distinct navigation block and d).
const MAX_DRIVES: usize = 8;
/// Plans kept per thread.
const MAX_PLANS: usize = 16;

/// A drive of sensor blocks into navigation block `x` with time constant d.
struct Drive {
    x: usize,
    d: f64,
    /// Whether a block with noise has this drive (its cross terms with the navigation
    /// states are needed).
    noisy: bool,
    /// c̃_k and α̃_k of (d, h).
    c: [f64; K_MAX],
    alpha: [f64; K_MAX],
}

/// What the sums need beyond F's entries: fixed by the step, Q_c and the sensor blocks' time
/// constants, not by the truth, so computed once and kept per thread.
struct Plan {
    /// ω^X of the three navigation blocks, column by column.
    weights: Box<ColumnWeights>,
    /// First column of the first navigation block with a drive (9: none).
    lo: usize,
    drives: Vec<Drive>,
    /// Each sensor block's drive (None: it drives no navigation state).
    blocks: Vec<Option<usize>>,
}

/// Sensor block s's (navigation block or 3 for none, d, q): the key of the plan.
type BlockKey = (usize, f64, f64);

impl Plan {
    fn new(h: f64, q_nav: &[f64; 3], blocks: &[BlockKey]) -> Option<Self> {
        let mut weights: [Weights; 3] = [[[0.0; K_MAX]; K_MAX]; 3];
        let mut p = Plan {
            weights: Box::new([[[0.0; M]; K_MAX]; K_MAX]),
            lo: M,
            drives: Vec::new(),
            blocks: Vec::with_capacity(blocks.len()),
        };
        for &(x, d, q) in blocks {
            if x == 3 {
                p.blocks.push(None);
                continue;
            }
            let at = match p
                .drives
                .iter()
                .position(|dr| dr.x == x && dr.d.to_bits() == d.to_bits())
            {
                Some(at) => at,
                None if p.drives.len() == MAX_DRIVES => return None,
                None => {
                    let t = table(d, h)?;
                    p.drives.push(Drive {
                        x,
                        d,
                        noisy: false,
                        c: t.c,
                        alpha: t.alpha,
                    });
                    p.drives.len() - 1
                }
            };
            if q != 0.0 {
                p.drives[at].noisy = true;
                let beta = table(d, h)?;
                for (wk, bk) in weights[x].iter_mut().zip(&beta.beta) {
                    for (w, &b) in wk.iter_mut().zip(bk) {
                        *w += q * b;
                    }
                }
            }
            p.blocks.push(Some(at));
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
        p.lo = (0..3)
            .find(|&x| weights[x][0][0] != 0.0)
            .map_or(M, |x| 3 * x);
        for (k, wk) in p.weights.iter_mut().enumerate() {
            for (l, wl) in wk.iter_mut().enumerate() {
                for (c, w) in wl.iter_mut().enumerate() {
                    let v = weights[c / 3][k][l];
                    *w = if k == l { 0.5 * v } else { v };
                }
            }
        }
        Some(p)
    }
}

/// Length of a plan's key: h, Q_c's three navigation values, each sensor block's three
/// (navigation block + 1, so that an absent block is 0, d, q).
const PLAN_KEY: usize = 4 + 3 * MAX_DRIVES;
thread_local! {
    /// Plans by the bits of their key.
    static PLANS: Cache<[u64; PLAN_KEY], Plan> = const { RefCell::new(Vec::new()) };
}

/// The plan of the key, from the thread's cache or computed (None: too many drives).
fn plan(h: f64, q_nav: &[f64; 3], blocks: &[BlockKey]) -> Option<Rc<Plan>> {
    let mut key = [0u64; PLAN_KEY];
    key[0] = h.to_bits();
    for (k, q) in key[1..4].iter_mut().zip(q_nav) {
        *k = q.to_bits();
    }
    for (k, &(x, d, q)) in key[4..].chunks_exact_mut(3).zip(blocks) {
        k.copy_from_slice(&[x as u64 + 1, d.to_bits(), q.to_bits()]);
    }
    cached(&PLANS, MAX_PLANS, key, || Plan::new(h, q_nav, blocks))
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
    if n <= M || !(n - M).is_multiple_of(3) {
        return None;
    }
    let m = M;
    let (fs, qs) = (f.as_slice(), qc.as_slice());
    // An OR over the bits (sign shifted out) of some entries: nonzero iff one is.
    let bits = |c: &[f64]| c.iter().fold(0u64, |acc, &x| acc | (x.to_bits() << 1));
    let off_diagonal = |a: &[f64], from: usize| {
        a.chunks_exact(n).enumerate().fold(0u64, |acc, (j, col)| {
            acc | if j >= from {
                bits(&col[from..j]) | bits(&col[j + 1..])
            } else {
                bits(&col[from..])
            }
        })
    };
    // Nine coupled states (as `coupled_states` counts them): F's rows from the tenth on hold
    // only their diagonal entry, the ninth row something else.
    if off_diagonal(fs, m) != 0 || (0..n).all(|j| j == m - 1 || fs[j * n + m - 1] == 0.0) {
        return None;
    }
    // Q_c: no cross terms between the blocks, diagonal on the sensor states, diagonal with
    // one value per block on the navigation states.
    if off_diagonal(qs, 0) != 0 {
        return None;
    }
    let mut q_nav = [0.0; 3];
    for (x, qx) in q_nav.iter_mut().enumerate() {
        *qx = qs[3 * x * (n + 1)];
        if (3 * x..3 * x + 3).any(|i| qs[i * (n + 1)].to_bits() != qx.to_bits()) {
            return None;
        }
    }

    // Sensor blocks: the navigation block each drives (3: none), its d and q, shared by
    // its three states; a noisy block's coupling C with C Cᵀ = I.
    let mut keys: [BlockKey; MAX_DRIVES] = [(0, 0.0, 0.0); MAX_DRIVES];
    let nb = (n - m) / 3;
    if nb > MAX_DRIVES {
        return None;
    }
    for (b, key) in keys[..nb].iter_mut().enumerate() {
        let s = m + 3 * b;
        let (d, q) = (fs[s * (n + 1)], qs[s * (n + 1)]);
        if (s..s + 3).any(|j| {
            fs[j * (n + 1)].to_bits() != d.to_bits() || qs[j * (n + 1)].to_bits() != q.to_bits()
        }) {
            return None;
        }
        let col = |j: usize| &fs[j * n..j * n + m];
        // The block's three columns of B, block row by block row.
        let mut hit = [0u64; 3];
        for j in s..s + 3 {
            for (x, c) in col(j).chunks_exact(3).enumerate() {
                hit[x] |= bits(c);
            }
        }
        let x = match (hit[0] != 0, hit[1] != 0, hit[2] != 0) {
            (false, false, false) => 3,
            (true, false, false) => 0,
            (false, true, false) => 1,
            (false, false, true) => 2,
            _ => return None,
        };
        if q != 0.0 && x < 3 {
            for a in 0..3 {
                for c in 0..3 {
                    let mut cc = col(s)[3 * x + a] * col(s)[3 * x + c];
                    for j in s + 1..s + 3 {
                        cc += col(j)[3 * x + a] * col(j)[3 * x + c];
                    }
                    let id = if a == c { 1.0 } else { 0.0 };
                    // (F is finite here: the caller has checked.)
                    if (cc - id).abs() > ORTHO_TOL {
                        return None;
                    }
                }
            }
        }
        *key = (x, d, q);
    }
    let mut abs_a = [0.0; M * M];
    for (j, c) in abs_a.chunks_exact_mut(M).enumerate() {
        for (v, &x) in c.iter_mut().zip(&fs[j * n..j * n + m]) {
            *v = x.abs();
        }
    }
    let ah_norm = abs_a
        .chunks_exact(M)
        .map(|c| c.iter().sum::<f64>() * h)
        .fold(0.0, f64::max);
    let norm = balanced_abs_one_norm(&mut abs_a, m, MAX_SERIES_NORM / h) * h;
    if norm > MAX_SERIES_NORM {
        return None;
    }
    let plan = plan(h, &q_nav, &keys[..nb])?;
    let a = SparseRows::new(f, h);
    SCRATCH.with_borrow_mut(|t| series(f, qc, h, &a, &plan, ah_norm, t))
}

thread_local! {
    /// The powers T_k of [`discretise`], kept per thread so that no call clears them.
    static SCRATCH: RefCell<[Rows; K_MAX]> = const { RefCell::new([[[0.0; M]; M]; K_MAX]) };
}

/// The sums of [`discretise`] over the powers T_k (written to `t`) of `a` = A h, and the
/// matrices assembled from them; None when they have not settled within [`K_MAX`] powers.
fn series(
    f: &DMatrix<f64>,
    qc: &DMatrix<f64>,
    h: f64,
    a: &SparseRows,
    plan: &Plan,
    ah_norm: f64,
    t: &mut [Rows; K_MAX],
) -> Option<(DMatrix<f64>, DMatrix<f64>)> {
    let (n, m) = (f.nrows(), M);
    let (fs, qs) = (f.as_slice(), qc.as_slice());
    let (lo, drives) = (plan.lo, &plan.drives);
    let mut id = [[0.0; M]; M];
    for (i, r) in id.iter_mut().enumerate() {
        r[i] = 1.0;
    }
    t[0] = id;
    let mut phi_a = id;
    let mut qnn = [[0.0; M]; M];
    let mut sh = [[0.0; M]; M];
    let mut psi = vec![[[0.0; 3]; M]; drives.len()];
    let mut alpha = vec![[[0.0; 3]; M]; drives.len()];
    // Where each check resumes (Φ_A, the navigation block, each drive's two sums).
    let (mut from_phi, mut from_q) = (0, 0);
    let mut from_drive = vec![(0, 0); drives.len()];
    let floor_phi = 1e-40 * (1.0 + ah_norm);
    let (mut floor_psi, mut floor_alpha, mut floor_q) = (0.0, 0.0, 0.0);
    let mut converged = false;
    for k in 0..K_MAX {
        if k == 1 {
            // T_1 = A h: the product with T_0 = I, without its multiplications by 0 and 1.
            a.scatter(&mut t[1], &mut phi_a);
        } else if k > 1 {
            let (done, rest) = t.split_at_mut(k);
            a.mul_scaled(&done[k - 1], 1.0 / k as f64, &mut rest[0], &mut phi_a);
        }
        let tk = &t[k];
        let mut quiet = true;
        if k > 0 {
            quiet = settled(
                tk.as_flattened(),
                phi_a.as_flattened(),
                floor_phi,
                &mut from_phi,
            );
        }
        for (((dr, ps), als), from) in drives
            .iter()
            .zip(psi.iter_mut())
            .zip(alpha.iter_mut())
            .zip(from_drive.iter_mut())
        {
            let x0 = 3 * dr.x;
            let mut term = [[0.0; 3]; M];
            add_columns(tk, x0, dr.c[k], &mut term, ps);
            quiet = quiet
                && (k == 0
                    || settled(
                        term.as_flattened(),
                        ps.as_flattened(),
                        floor_psi,
                        &mut from.0,
                    ));
            if dr.noisy {
                add_columns(tk, x0, dr.alpha[k], &mut term, als);
                quiet = quiet
                    && (k == 0
                        || settled(
                            term.as_flattened(),
                            als.as_flattened(),
                            floor_alpha,
                            &mut from.1,
                        ));
            }
        }
        if lo < M {
            match lo {
                0 => shell::<0>(&t[..], k, &plan.weights, &mut sh, &mut qnn),
                3 => shell::<3>(&t[..], k, &plan.weights, &mut sh, &mut qnn),
                _ => shell::<6>(&t[..], k, &plan.weights, &mut sh, &mut qnn),
            }
            quiet = quiet
                && (k == 0 || settled(sh.as_flattened(), qnn.as_flattened(), floor_q, &mut from_q));
        }
        if k == 0 {
            let used = drives.len();
            floor_psi = 1e-40 * amax(psi[..used].as_flattened().as_flattened());
            floor_alpha = 1e-40 * amax(alpha[..used].as_flattened().as_flattened());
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
    {
        let (ps, qds) = (phi.as_mut_slice(), qd.as_mut_slice());
        for j in 0..m {
            for i in 0..m {
                ps[i + n * j] = phi_a[i][j];
                qds[i + n * j] = qnn[i][j];
            }
        }
        for (b, drive) in plan.blocks.iter().enumerate() {
            let s = m + 3 * b;
            let (d, q) = (fs[s * (n + 1)], qs[s * (n + 1)]);
            if let Some(at) = *drive {
                let x0 = 3 * drives[at].x;
                for j in s..s + 3 {
                    let bj = &fs[j * n + x0..j * n + x0 + 3];
                    for i in 0..m {
                        let (p, al) = (&psi[at][i], &alpha[at][i]);
                        ps[i + n * j] = p[0] * bj[0] + p[1] * bj[1] + p[2] * bj[2];
                        if q != 0.0 {
                            let v = q * (al[0] * bj[0] + al[1] * bj[1] + al[2] * bj[2]);
                            qds[i + n * j] = v;
                            qds[j + n * i] = v;
                        }
                    }
                }
            }
            let (e, v) = (crate::math::exp(d * h), q * h * phi1(2.0 * d * h));
            for j in s..s + 3 {
                ps[j * (n + 1)] = e;
                qds[j * (n + 1)] = v;
            }
        }
    }
    Some((phi, qd))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The chain's (c_k, α_k, β_kl) at unit horizon by the general series of its K_MAX + 1
    /// states, with the halving that series takes.
    fn chain_by_general_series(x: f64) -> ([f64; K_MAX], [f64; K_MAX], Weights) {
        let n = K_MAX + 1;
        let mut s = DMatrix::<f64>::zeros(n, n);
        s[(0, 0)] = x;
        for i in 1..n {
            s[(i, i - 1)] = 1.0;
        }
        let mut q = DMatrix::<f64>::zeros(n, n);
        q[(0, 0)] = 1.0;
        let norm = balanced_one_norm(&s, MAX_SERIES_NORM);
        let (phi, qd) = super::super::general(&s, &q, 1.0, norm);
        (
            std::array::from_fn(|k| phi[(1 + k, 0)]),
            std::array::from_fn(|k| qd[(1 + k, 0)]),
            std::array::from_fn(|k| std::array::from_fn(|l| qd[(1 + k, 1 + l)])),
        )
    }

    #[test]
    fn the_chain_tables_match_the_general_series() {
        // Both sum positive terms after the same halving (up to 2^10 at x = −300), so they
        // agree to a few ulp per doubling; a series cut one term early, or a wrong factorial
        // or power of t, misses by far more than 1e-12.
        for x in [
            0.0, -1e-9, -0.003, -0.3, -0.5, -0.51, -1.0, -2.5, -10.0, -37.0, -300.0, 0.2, 1.7,
        ] {
            let (c, a, b) = chain(x).expect("not too stiff");
            let (c0, a0, b0) = chain_by_general_series(x);
            let close = |u: f64, v: f64, what: &str| {
                assert!(v > 0.0, "x {x}: {what} {v}");
                assert!((u - v).abs() <= 1e-12 * v, "x {x}: {what} {u:e} vs {v:e}");
            };
            for k in 0..K_MAX {
                close(c[k], c0[k], &format!("c_{k}"));
                close(a[k], a0[k], &format!("α_{k}"));
                for l in 0..K_MAX {
                    close(b[k][l], b0[k][l], &format!("β_{k}{l}"));
                }
            }
        }
    }

    #[test]
    fn a_too_stiff_chain_is_refused() {
        assert!(chain(-1e15).is_none());
        assert!(chain(-1e11).is_some());
    }
}
