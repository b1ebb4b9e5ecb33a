//! The transition matrix Φ of one companion step in its block form — full leading rows (the
//! navigation states, coupled to every state), diagonal trailing rows (the sensor states,
//! which only decay) — and the products the companion takes with it: P ← Φ P Φᵀ + Q,
//! x ← Φ x and Φ².
//!
//! Every entry is summed in one fixed order, with separate multiply and add and no run-time
//! choice of kernel, so a step gives the same bits on every CPU. (A general dynamic matrix
//! product does not: it picks an FMA or a plain kernel on the machine it runs on.) The
//! order, which the reference loops of the tests spell out, is, with m full rows, d_i = Φ_ii
//! on the diagonal rows and every sum taken over ascending l, starting from its first
//! product:
//! - Y = Φ P on the full rows: Y_ik = Σ_(l<n) Φ_il P_lk;
//! - R = Φ P Φᵀ on its lower triangle (i ≥ j): Σ_(l<n) Y_il Φ_jl for i < m; Y_ji · d_i for
//!   i ≥ m > j; (d_i P_ij) · d_j for i ≥ j ≥ m (P's lower triangle);
//! - P' = R + Q on the lower triangle, mirrored: symmetric to the bit, whatever the
//!   rounding of the two triangles of R would have been;
//! - (Φ x)_i = Σ_(l<n) Φ_il x_l for i < m, d_i x_i below;
//! - (Φ²)_ij = Σ_(l<m) Φ_il Φ_lj for i < m, plus Φ_ij · d_j for j ≥ m; d_i² below.
//!
//! The structural zeros (the diagonal rows' off-diagonal entries) are never multiplied: a
//! 15-state step costs about 3 300 multiply–adds instead of the 2 × 15³ = 6 750 of two
//! dense products.

use nalgebra::DMatrix;

/// Φ as its full leading rows and the diagonal of its trailing rows.
#[derive(Debug, Clone, Default, PartialEq)]
pub(super) struct Transition {
    /// Dimension of the state.
    n: usize,
    /// Leading rows held in full.
    m: usize,
    /// Φ[0..m, 0..n], column-major (m rows).
    top: Vec<f64>,
    /// Φ_ii for i in m..n.
    diag: Vec<f64>,
}

/// The right factor of [`mul`]: entry (l, c) at `data[l * row + c * col]`.
#[derive(Clone, Copy)]
struct Strided<'a> {
    data: &'a [f64],
    row: usize,
    col: usize,
}

/// out[:, c] = Σ_l a[:, l] · b(l, c) for c < `cols`, l ascending from the first product,
/// separate multiply and add: `a` has `rows` rows and `inner` columns, `out` `rows` rows,
/// both column-major.
fn mul(a: &[f64], b: Strided, out: &mut [f64], rows: usize, inner: usize, cols: usize) {
    if rows == 0 {
        return;
    }
    if inner == 0 {
        out[..rows * cols].fill(0.0);
        return;
    }
    if rows == 9 {
        return mul_fixed::<9>(a, b, out, inner, cols);
    }
    let a = &a[..rows * inner];
    for (c, oc) in out.chunks_exact_mut(rows).take(cols).enumerate() {
        let x = b.data[c * b.col];
        for (o, &av) in oc.iter_mut().zip(a) {
            *o = av * x;
        }
        for (l, ac) in a.chunks_exact(rows).enumerate().skip(1) {
            let x = b.data[l * b.row + c * b.col];
            for (o, &av) in oc.iter_mut().zip(ac) {
                *o += av * x;
            }
        }
    }
}

/// [`mul`] for `R` rows known at compile time: the sums stay in registers, and two
/// columns of `out` at a time share the loads of `a`.
fn mul_fixed<const R: usize>(a: &[f64], b: Strided, out: &mut [f64], inner: usize, cols: usize) {
    let a = &a[..R * inner];
    let a0: &[f64; R] = a[..R].try_into().expect("R rows");
    let at = |l: usize, c: usize| b.data[l * b.row + c * b.col];
    let mut c = 0;
    while c + 1 < cols {
        let (mut s0, mut s1) = ([0.0; R], [0.0; R]);
        let (x0, x1) = (at(0, c), at(0, c + 1));
        for i in 0..R {
            s0[i] = a0[i] * x0;
            s1[i] = a0[i] * x1;
        }
        for (l, al) in a.chunks_exact(R).enumerate().skip(1) {
            let al: &[f64; R] = al.try_into().expect("R rows");
            let (x0, x1) = (at(l, c), at(l, c + 1));
            for i in 0..R {
                s0[i] += al[i] * x0;
                s1[i] += al[i] * x1;
            }
        }
        out[c * R..(c + 1) * R].copy_from_slice(&s0);
        out[(c + 1) * R..(c + 2) * R].copy_from_slice(&s1);
        c += 2;
    }
    if c < cols {
        let mut s = [0.0; R];
        let x = at(0, c);
        for i in 0..R {
            s[i] = a0[i] * x;
        }
        for (l, al) in a.chunks_exact(R).enumerate().skip(1) {
            let al: &[f64; R] = al.try_into().expect("R rows");
            let x = at(l, c);
            for i in 0..R {
                s[i] += al[i] * x;
            }
        }
        out[c * R..(c + 1) * R].copy_from_slice(&s);
    }
}

impl Transition {
    /// Φ from a square matrix whose rows from some m on hold nothing but their diagonal
    /// entry (any square matrix qualifies, with m = n at worst).
    pub(super) fn new(phi: &DMatrix<f64>) -> Self {
        let n = phi.nrows();
        let v = phi.as_slice();
        let m = super::discretise::coupled_states(phi);
        let mut top = Vec::with_capacity(m * n);
        for col in v.chunks_exact(n.max(1)) {
            top.extend_from_slice(&col[..m]);
        }
        let diag = (m..n).map(|i| phi[(i, i)]).collect();
        Self { n, m, top, diag }
    }

    /// Φ as a dense matrix.
    #[cfg(test)]
    pub(super) fn to_matrix(&self) -> DMatrix<f64> {
        let (n, m) = (self.n, self.m);
        DMatrix::from_fn(n, n, |i, j| {
            if i < m {
                self.top[i + m * j]
            } else if i == j {
                self.diag[i - m]
            } else {
                0.0
            }
        })
    }

    /// Leading rows held in full.
    #[cfg(test)]
    pub(super) fn full_rows(&self) -> usize {
        self.m
    }

    /// P ← Φ P Φᵀ + Q for a symmetric P and Q of Φ's dimension, in the order of the module
    /// header (the result symmetric to the bit). `work` is scratch space.
    pub(super) fn congruence_add(
        &self,
        p: &mut DMatrix<f64>,
        q: &DMatrix<f64>,
        work: &mut Vec<f64>,
    ) {
        let (n, m) = (self.n, self.m);
        debug_assert_eq!(p.shape(), (n, n));
        debug_assert_eq!(q.shape(), (n, n));
        work.resize(m * n + m * m, 0.0);
        let (y, nn) = work.split_at_mut(m * n);
        let pb = Strided {
            data: p.as_slice(),
            row: 1,
            col: n,
        };
        mul(&self.top, pb, y, m, n, n);
        // Φᵀ's column j is Φ's row j.
        let top_t = Strided {
            data: &self.top,
            row: m,
            col: 1,
        };
        mul(y, top_t, nn, m, n, m);
        let (ps, qs, d) = (p.as_mut_slice(), q.as_slice(), &self.diag);
        // Lower triangle, mirrored. The trailing block reads P's entry (i, j), i ≥ j, just
        // before writing it; no write touches an entry read later.
        for j in 0..m {
            let (nnc, qc) = (&nn[m * j..m * (j + 1)], &qs[n * j..n * (j + 1)]);
            for i in j..m {
                let v = nnc[i] + qc[i];
                ps[i + n * j] = v;
                ps[j + n * i] = v;
            }
            for (i, &di) in (m..n).zip(d) {
                let v = y[j + m * i] * di + qc[i];
                ps[i + n * j] = v;
                ps[j + n * i] = v;
            }
        }
        for (j, &dj) in (m..n).zip(d) {
            for (i, &di) in (j..n).zip(&d[j - m..]) {
                let v = di * ps[i + n * j] * dj + qs[i + n * j];
                ps[i + n * j] = v;
                ps[j + n * i] = v;
            }
        }
    }

    /// x ← Φ x (order of the module header). `work` is scratch space.
    pub(super) fn apply_to(&self, x: &mut [f64], work: &mut Vec<f64>) {
        let (n, m) = (self.n, self.m);
        debug_assert_eq!(x.len(), n);
        work.resize(m, 0.0);
        let xb = Strided {
            data: x,
            row: 1,
            col: n,
        };
        mul(&self.top, xb, work, m, n, 1);
        x[..m].copy_from_slice(work);
        for (xi, &di) in x[m..].iter_mut().zip(&self.diag) {
            *xi *= di;
        }
    }

    /// Φ² (order of the module header), with the same full rows.
    pub(super) fn square(&self) -> Self {
        let (n, m) = (self.n, self.m);
        let mut top = vec![0.0; m * n];
        let b = Strided {
            data: &self.top,
            row: 1,
            col: m,
        };
        mul(&self.top[..m * m], b, &mut top, m, m, n);
        for (j, &dj) in (m..n).zip(&self.diag) {
            for i in 0..m {
                top[i + m * j] += self.top[i + m * j] * dj;
            }
        }
        let diag = self.diag.iter().map(|&d| d * d).collect();
        Self { n, m, top, diag }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// The order of the module header as plain loops over the dense Φ.
    fn reference_congruence(
        phi: &DMatrix<f64>,
        m: usize,
        p: &DMatrix<f64>,
        q: &DMatrix<f64>,
    ) -> DMatrix<f64> {
        let n = phi.nrows();
        let mut y = DMatrix::<f64>::zeros(m, n);
        for i in 0..m {
            for k in 0..n {
                let mut s = phi[(i, 0)] * p[(0, k)];
                for l in 1..n {
                    s += phi[(i, l)] * p[(l, k)];
                }
                y[(i, k)] = s;
            }
        }
        let mut out = DMatrix::<f64>::zeros(n, n);
        for j in 0..n {
            for i in j..n {
                let r = if i < m {
                    let mut s = y[(i, 0)] * phi[(j, 0)];
                    for l in 1..n {
                        s += y[(i, l)] * phi[(j, l)];
                    }
                    s
                } else if j < m {
                    y[(j, i)] * phi[(i, i)]
                } else {
                    phi[(i, i)] * p[(i, j)] * phi[(j, j)]
                };
                out[(i, j)] = r + q[(i, j)];
                out[(j, i)] = out[(i, j)];
            }
        }
        out
    }

    fn reference_apply(phi: &DMatrix<f64>, m: usize, x: &[f64]) -> Vec<f64> {
        let n = phi.nrows();
        (0..n)
            .map(|i| {
                if i < m {
                    let mut s = phi[(i, 0)] * x[0];
                    for l in 1..n {
                        s += phi[(i, l)] * x[l];
                    }
                    s
                } else {
                    phi[(i, i)] * x[i]
                }
            })
            .collect()
    }

    fn reference_square(phi: &DMatrix<f64>, m: usize) -> DMatrix<f64> {
        let n = phi.nrows();
        DMatrix::from_fn(n, n, |i, j| {
            if i < m {
                let mut s = phi[(i, 0)] * phi[(0, j)];
                for l in 1..m {
                    s += phi[(i, l)] * phi[(l, j)];
                }
                if j >= m {
                    s + phi[(i, j)] * phi[(j, j)]
                } else {
                    s
                }
            } else if i == j {
                phi[(i, i)] * phi[(i, i)]
            } else {
                0.0
            }
        })
    }

    fn bits(a: &DMatrix<f64>) -> Vec<u64> {
        a.iter().map(|x| x.to_bits()).collect()
    }

    /// A random symmetric matrix with entries over twelve orders of magnitude (so that
    /// any other summation order rounds differently somewhere).
    fn random_symmetric(rng: &mut rand_xoshiro::Xoshiro256PlusPlus, n: usize) -> DMatrix<f64> {
        let mut a = DMatrix::<f64>::zeros(n, n);
        for j in 0..n {
            for i in j..n {
                let x = rng.random_range(-1.0..1.0)
                    * crate::math::pow(10.0, rng.random_range(-6.0..6.0));
                a[(i, j)] = x;
                a[(j, i)] = x;
            }
        }
        a
    }

    /// A random block-sparse Φ: m full rows, diagonal rows below.
    fn random_phi(rng: &mut rand_xoshiro::Xoshiro256PlusPlus, n: usize, m: usize) -> DMatrix<f64> {
        DMatrix::from_fn(n, n, |i, j| {
            if i < m || i == j {
                rng.random_range(-1.0..1.0) * crate::math::pow(10.0, rng.random_range(-3.0..3.0))
            } else {
                0.0
            }
        })
    }

    #[test]
    fn the_products_equal_the_reference_loops_bit_for_bit_on_random_block_sparse_input() {
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(21);
        let mut work = Vec::new();
        // The study's 9 + 6, every block (27), no sensor state, other full-row counts
        // (the generic kernel), and a fully dense Φ.
        for (n, m) in [
            (15, 9),
            (27, 9),
            (9, 9),
            (12, 9),
            (15, 7),
            (14, 14),
            (5, 2),
            (6, 1),
        ] {
            for _ in 0..5 {
                let phi = random_phi(&mut rng, n, m);
                let t = Transition::new(&phi);
                assert_eq!(t.full_rows(), m);
                assert_eq!(bits(&t.to_matrix()), bits(&phi));
                let p = random_symmetric(&mut rng, n);
                let q = random_symmetric(&mut rng, n);
                let mut got = p.clone();
                t.congruence_add(&mut got, &q, &mut work);
                let want = reference_congruence(&phi, m, &p, &q);
                assert_eq!(bits(&got), bits(&want), "P' at n {n}, m {m}");
                // The fixed order differs from an unordered product in the last bits: the
                // comparison above can fail.
                let plain = &phi * &p * phi.transpose() + &q;
                assert!((&plain - &got).amax() <= 1e-12 * plain.amax());

                let x: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
                let mut got = x.clone();
                t.apply_to(&mut got, &mut work);
                let want = reference_apply(&phi, m, &x);
                assert_eq!(
                    got.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                    want.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                    "Φ x at n {n}, m {m}"
                );

                let sq = t.square();
                assert_eq!(
                    bits(&sq.to_matrix()),
                    bits(&reference_square(&phi, m)),
                    "Φ² at n {n}, m {m}"
                );
            }
        }
    }

    #[test]
    fn a_diagonal_phi_has_no_full_rows() {
        let phi = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![0.5, 2.0, -1.0]));
        let t = Transition::new(&phi);
        assert_eq!(t.full_rows(), 0);
        let mut p = DMatrix::from_element(3, 3, 1.0);
        t.congruence_add(&mut p, &DMatrix::identity(3, 3), &mut Vec::new());
        assert_eq!(
            p,
            DMatrix::from_fn(3, 3, |i, j| phi[(i, i)] * phi[(j, j)]
                + if i == j { 1.0 } else { 0.0 })
        );
    }

    /// The companion's own steps (a held 1 s grid step, as the FMU takes it, and binary-power
    /// advances, as `predict` takes them) are the reference loops applied to the
    /// discretisation's Φ and Q_d, to the bit: no general matrix product is left on the
    /// path. A gemm-based step (P ← sym(Φ P Φᵀ + Q)) differs from it in the last bits, so
    /// a return to one fails here.
    #[test]
    fn companion_steps_are_the_reference_loops_to_the_bit() {
        use super::super::Companion;
        use super::super::discretise::{discretise, symmetrise};
        use crate::config::ModelConfig;
        use crate::source::SourceSet;
        for (trajectory, all_blocks) in [(0, false), (1, false), (1, true), (0, true)] {
            let mut p = model_description::Parameters {
                truth_trajectory: trajectory,
                ..Default::default()
            };
            if all_blocks {
                // Every sensor block (27 states), and a deterministic bias (a non-zero mean).
                super::super::with_every_block(&mut p);
                p.accel_bias_x_g = 1e-3;
                p.gyro_bias_z_dps = 1e-3;
            }
            let cfg = ModelConfig::new(&p).unwrap();
            let mut c = Companion::new(&cfg, SourceSet::ALL);
            let model = c.s.model;
            let here = c.last_point();
            let (phi, qd) = discretise(&model.dynamics(&here), &model.noise(), 1.0);
            let m = Transition::new(&phi).full_rows();
            assert_eq!(m, 9, "trajectory {trajectory}");
            let (p0, x0) = (c.covariance().clone(), c.mean().as_slice().to_vec());
            if all_blocks {
                assert!(x0.iter().any(|&x| x != 0.0));
            }
            c.propagate_held(1.0, &here, &here);
            let want = reference_congruence(&phi, m, &p0, &qd);
            assert_eq!(
                bits(c.covariance()),
                bits(&want),
                "P, trajectory {trajectory}"
            );
            let want_x = if x0.iter().any(|&x| x != 0.0) {
                reference_apply(&phi, m, &x0)
            } else {
                x0
            };
            assert_eq!(c.mean().as_slice(), &want_x[..]);
            let mut gemm = &phi * &p0 * phi.transpose() + &qd;
            symmetrise(&mut gemm);
            assert_ne!(bits(&gemm), bits(&want), "trajectory {trajectory}");

            // Three IMU periods held: levels 2⁰ and 2¹ of the period's (Φ, Q_d).
            let dt = model.dt_s;
            let (p1, x1) = (c.covariance().clone(), c.mean().as_slice().to_vec());
            let here = c.last_point();
            let (phi, qd) = discretise(&model.dynamics(&here), &model.noise(), dt);
            let phi2 = reference_square(&phi, m);
            let qd2 = reference_congruence(&phi, m, &qd, &qd);
            c.advance_invariant(3.0 * dt);
            let want =
                reference_congruence(&phi2, m, &reference_congruence(&phi, m, &p1, &qd), &qd2);
            assert_eq!(
                bits(c.covariance()),
                bits(&want),
                "levels, trajectory {trajectory}"
            );
            if x1.iter().any(|&x| x != 0.0) {
                let want_x = reference_apply(&phi2, m, &reference_apply(&phi, m, &x1));
                assert_eq!(c.mean().as_slice(), &want_x[..]);
            }
        }
    }
}
