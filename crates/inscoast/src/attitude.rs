//! Attitude algebra: the exact quaternion exponential of a rotation vector, and Euler angles
//! (roll, pitch, yaw; z-y-x) of a body→NED quaternion.

use crate::earth::LaneF64;
use nalgebra::{Quaternion, SimdBool, UnitQuaternion, Vector3};

/// Exact exp of the rotation vector `phi_rad` as a unit quaternion.
///
/// Below 0.01 rad the sin/cos pair is replaced by its Taylor series to the θ⁸ term, which is
/// exact to the last bit there (the next term is below 1e-24) and avoids trigonometry on the
/// per-sample path, where increments are ~1e-5 rad.
#[inline]
pub fn exp_rotation(phi_rad: &Vector3<f64>) -> UnitQuaternion<f64> {
    exp_rotation_lanes(phi_rad)
}

/// Series part of [`exp_rotation`]: cos(θ/2) and sin(θ/2)/θ from θ².
#[inline(always)]
fn exp_series<T: LaneF64>(t2: T) -> (T, T) {
    let c = |x: f64| T::splat(x);
    // x = θ²/4; cos(θ/2) and sin(θ/2)/θ as series in x.
    // Multiplications by the rounded reciprocals rather than divisions: a division costs
    // eight to sixteen multiplies' worth of throughput, and the series' terms lie far below
    // the result's last bit after the first two.
    let x = c(0.25) * t2;
    let k = |n: f64| x * c(1.0 / n);
    let w = c(1.0) - k(2.0) * (c(1.0) - k(12.0) * (c(1.0) - k(30.0) * (c(1.0) - k(56.0))));
    let s =
        c(0.5) * (c(1.0) - k(6.0) * (c(1.0) - k(20.0) * (c(1.0) - k(42.0) * (c(1.0) - k(72.0)))));
    (w, s)
}

/// [`exp_rotation`] lane by lane: the series where every lane is small, else each lane by
/// the scalar formula, so every lane gets exactly the scalar result.
#[inline(always)]
pub fn exp_rotation_lanes<T: LaneF64>(phi_rad: &Vector3<T>) -> UnitQuaternion<T> {
    let t2 = phi_rad.norm_squared();
    let (w, s) = if t2.simd_lt(T::splat(1e-4)).all() {
        exp_series(t2)
    } else {
        let (mut w, mut s) = (T::splat(0.0), T::splat(0.0));
        for i in 0..T::LANES {
            let t2i = t2.extract(i);
            let (wi, si) = if t2i < 1e-4 {
                exp_series(t2i)
            } else {
                let t = t2i.sqrt();
                let (sh, ch) = (0.5 * t).sin_cos();
                (ch, sh / t)
            };
            w.replace(i, wi);
            s.replace(i, si);
        }
        (w, s)
    };
    UnitQuaternion::new_unchecked(Quaternion::new(
        w,
        s * phi_rad.x,
        s * phi_rad.y,
        s * phi_rad.z,
    ))
}

/// a × b, in exactly nalgebra's `Vector3::cross` order; written out so that it inlines into
/// the SIMD paths (with 16 lanes nalgebra's generic version was left out of line).
#[inline(always)]
pub fn cross<T: LaneF64>(a: &Vector3<T>, b: &Vector3<T>) -> Vector3<T> {
    Vector3::new(
        a.y * b.z - a.z * b.y,
        a.z * b.x - a.x * b.z,
        a.x * b.y - a.y * b.x,
    )
}

/// `q` applied to `v` (q v q*), in exactly nalgebra's `UnitQuaternion * Vector3` order
/// (t = 2 q⃗×v, v + w t + q⃗×t); written out so that it inlines into the SIMD paths.
#[inline(always)]
pub fn rotate<T: LaneF64>(q: &UnitQuaternion<T>, v: &Vector3<T>) -> Vector3<T> {
    let (w, u) = (q.w, Vector3::new(q.i, q.j, q.k));
    let t = cross(&u, v) * T::splat(2.0);
    let cross = cross(&u, &t);
    t * w + cross + v
}

/// `q⁻¹` applied to `v`, as nalgebra's `inverse_transform_vector` (the conjugate rotates).
#[inline(always)]
pub fn rotate_inverse<T: LaneF64>(q: &UnitQuaternion<T>, v: &Vector3<T>) -> Vector3<T> {
    let c = UnitQuaternion::new_unchecked(Quaternion::new(q.w, -q.i, -q.j, -q.k));
    rotate(&c, v)
}

/// The Hamilton product a ⊗ b, in exactly nalgebra's order.
#[inline(always)]
pub fn compose<T: LaneF64>(a: &UnitQuaternion<T>, b: &UnitQuaternion<T>) -> UnitQuaternion<T> {
    let (a0, a1, a2, a3) = (a.i, a.j, a.k, a.w);
    let (b0, b1, b2, b3) = (b.i, b.j, b.k, b.w);
    UnitQuaternion::new_unchecked(Quaternion::new(
        a3 * b3 - a0 * b0 - a1 * b1 - a2 * b2,
        a3 * b0 + a0 * b3 + a1 * b2 - a2 * b1,
        a3 * b1 - a0 * b2 + a1 * b3 + a2 * b0,
        a3 * b2 + a0 * b1 - a1 * b0 + a2 * b3,
    ))
}

/// Body→NED quaternion from roll, pitch, yaw (rad), z-y-x convention.
pub fn from_euler_rad(roll: f64, pitch: f64, yaw: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(roll, pitch, yaw)
}

/// Roll, pitch, yaw (rad) of a body→NED quaternion, z-y-x convention.
pub fn to_euler_rad(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    let (r, p, y) = q.euler_angles();
    Vector3::new(r, p, y)
}

/// Re-normalises a quaternion that has drifted by rounding.
#[inline(always)]
pub fn renormalize<T: LaneF64>(q: &UnitQuaternion<T>) -> UnitQuaternion<T> {
    let raw = q.into_inner();
    // One Newton step of 1/sqrt: q has |q|² = 1 + ε with ε ~ 1e-16, so this is exact.
    let n2 = raw.norm_squared();
    UnitQuaternion::new_unchecked(raw * (T::splat(1.5) - T::splat(0.5) * n2))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn series_and_trig_branches_agree_with_nalgebra() {
        for &mag in &[1e-9, 1e-5, 3e-3, 0.0099, 0.0101, 0.5, 2.0] {
            let v = Vector3::new(0.3, -0.5, 0.8).normalize() * mag;
            let ours = exp_rotation(&v);
            let reference = UnitQuaternion::from_scaled_axis(v);
            let d = (ours.into_inner() - reference.into_inner()).norm();
            assert!(d < 2e-16, "θ = {mag}: {d}");
            assert!((ours.into_inner().norm() - 1.0).abs() < 2e-16);
        }
    }

    /// The written-out products are nalgebra's to the bit (the model's numbers did not move
    /// when they replaced it).
    #[test]
    fn rotations_and_products_are_nalgebras_bit_for_bit() {
        let mut x = 0.37_f64;
        let mut next = || {
            x = (x * 3.7 + 0.123).fract();
            2.0 * x - 1.0
        };
        for _ in 0..1000 {
            let a = UnitQuaternion::from_euler_angles(3.0 * next(), 1.5 * next(), 3.0 * next());
            let b = UnitQuaternion::from_euler_angles(3.0 * next(), 1.5 * next(), 3.0 * next());
            let v = Vector3::new(next(), 10.0 * next(), -9.8 + next());
            let w = Vector3::new(next(), next(), 10.0 * next());
            assert_eq!(cross(&v, &w), v.cross(&w));
            assert_eq!(rotate(&a, &v), a * v);
            assert_eq!(rotate(&a, &v), a.transform_vector(&v));
            assert_eq!(rotate_inverse(&a, &v), a.inverse_transform_vector(&v));
            assert_eq!(compose(&a, &b).into_inner(), (a * b).into_inner());
        }
    }

    #[test]
    fn euler_round_trip() {
        let q = from_euler_rad(0.1, -0.2, 1.3);
        let e = to_euler_rad(&q);
        assert!((e - Vector3::new(0.1, -0.2, 1.3)).norm() < 1e-14);
    }
}
