//! Attitude algebra: the exact quaternion exponential of a rotation vector, and Euler angles
//! (roll, pitch, yaw; z-y-x) of a body→NED quaternion.

use crate::earth::LaneF64;
use crate::math;
use nalgebra::{Quaternion, SimdBool, UnitQuaternion, Vector3};
use std::f64::consts::FRAC_PI_2;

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
                let (sh, ch) = math::sin_cos(0.5 * t);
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

/// Body→NED quaternion from roll, pitch, yaw (rad), z-y-x convention: nalgebra's
/// `from_euler_angles` formula with the sines and cosines from [`math`] (nalgebra's would
/// take the system's, whose bits depend on the CPU).
pub fn from_euler_rad(roll: f64, pitch: f64, yaw: f64) -> UnitQuaternion<f64> {
    let (sr, cr) = math::sin_cos(roll * 0.5);
    let (sp, cp) = math::sin_cos(pitch * 0.5);
    let (sy, cy) = math::sin_cos(yaw * 0.5);
    UnitQuaternion::new_unchecked(Quaternion::new(
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ))
}

/// Roll, pitch, yaw (rad) of a body→NED quaternion, z-y-x convention: nalgebra's
/// `euler_angles` (Slabaugh's formulas on the rotation matrix, gimbal lock included) with
/// the inverse trigonometry from [`math`].
pub fn to_euler_rad(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    let r = q.to_rotation_matrix();
    let r = r.matrix();
    if r[(2, 0)].abs() < 1.0 {
        let pitch = -math::asin(r[(2, 0)]);
        let c = math::cos(pitch);
        let roll = math::atan2(r[(2, 1)] / c, r[(2, 2)] / c);
        let yaw = math::atan2(r[(1, 0)] / c, r[(0, 0)] / c);
        Vector3::new(roll, pitch, yaw)
    } else if r[(2, 0)] <= -1.0 {
        Vector3::new(math::atan2(r[(0, 1)], r[(0, 2)]), FRAC_PI_2, 0.0)
    } else {
        Vector3::new(-math::atan2(-r[(0, 1)], -r[(0, 2)]), -FRAC_PI_2, 0.0)
    }
}

/// The rotation vector (rad) of `q`, angle in [0, π]: nalgebra's `scaled_axis` (axis of the
/// quaternion with w ≥ 0, angle 2·atan2(|q⃗|, |w|)) with the atan2 from [`math`].
pub fn scaled_axis_rad(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    let imag = q.imag();
    let v = if q.w >= 0.0 { imag } else { -imag };
    let n = v.norm();
    if n <= 0.0 {
        return Vector3::zeros();
    }
    (v / n) * (math::atan2(imag.norm(), q.w.abs()) * 2.0)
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
            #[allow(clippy::disallowed_methods)] // the reference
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
            let a = from_euler_rad(3.0 * next(), 1.5 * next(), 3.0 * next());
            let b = from_euler_rad(3.0 * next(), 1.5 * next(), 3.0 * next());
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

    /// The Euler and rotation-vector conversions are nalgebra's formulas: they agree with
    /// nalgebra's (which uses the system's libm) to rounding, over the whole sphere,
    /// gimbal lock and the half-turn included, and invert each other.
    #[test]
    #[allow(clippy::disallowed_methods)] // nalgebra's own conversions are the reference
    fn euler_and_rotation_vector_conversions_are_nalgebras() {
        let mut x = 0.61_f64;
        let mut next = || {
            x = (x * 3.9 + 0.271).fract();
            2.0 * x - 1.0
        };
        let mut cases: Vec<(f64, f64, f64)> = (0..2000)
            .map(|_| (3.1 * next(), 1.55 * next(), 3.1 * next()))
            .collect();
        cases.extend([
            (0.3, FRAC_PI_2, -0.2),
            (0.3, -FRAC_PI_2, 0.7),
            (0.0, 0.0, 0.0),
        ]);
        cases.push((std::f64::consts::PI, 0.0, 0.0));
        for (r, p, y) in cases {
            let ours = from_euler_rad(r, p, y);
            let theirs = UnitQuaternion::from_euler_angles(r, p, y);
            assert!((ours.into_inner() - theirs.into_inner()).norm() < 1e-15);
            let (tr, tp, ty) = theirs.euler_angles();
            let e = to_euler_rad(&theirs);
            assert!(
                (e - Vector3::new(tr, tp, ty)).norm() < 1e-9,
                "{r} {p} {y}: {e:?}"
            );
            if p.abs() < 1.5 {
                assert!(
                    (e - Vector3::new(r, p, y)).norm() < 1e-13,
                    "{r} {p} {y}: {e:?}"
                );
            }
            let a = scaled_axis_rad(&theirs);
            assert!((a - theirs.scaled_axis()).norm() < 1e-15, "{a:?}");
            assert!((a - scaled_axis_rad(&ours)).norm() < 1e-14);
        }
        assert_eq!(
            scaled_axis_rad(&UnitQuaternion::identity()),
            Vector3::zeros()
        );
    }
}
