//! Sixteen f64 lanes as two 8-lane halves side by side ([`F64x16`]), for the AVX-512 path.
//!
//! One batch's mechanization step is a long chain of dependent operations: with one 8-lane
//! vector per quantity the step waits on latencies with ports idle. Two independent halves
//! interleave two such chains instruction by instruction, which the out-of-order core then
//! overlaps. simba has no 16-lane f64 type (and its traits cannot be implemented for its
//! `AutoSimd<[f64; 16]>` outside simba), so this one forwards every operation to simba's
//! 8-lane type, half by half: each lane still sees exactly the IEEE operation a lone run
//! does.

use num_traits::{FromPrimitive, Num, One, Zero};
use simba::scalar::{Field, SubsetOf};
use simba::simd::{
    AutoBoolx8, AutoF64x8, SimdBool, SimdComplexField, SimdPartialOrd, SimdRealField, SimdSigned,
    SimdValue,
};
use std::ops::{
    Add, AddAssign, BitAnd, BitOr, BitXor, Div, DivAssign, Mul, MulAssign, Neg, Not, Rem,
    RemAssign, Sub, SubAssign,
};

/// Sixteen f64 lanes: lanes 0–7 in the first half, 8–15 in the second.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct F64x16(pub [AutoF64x8; 2]);

/// Sixteen lane masks, split as [`F64x16`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Boolx16(pub [AutoBoolx8; 2]);

impl F64x16 {
    /// The lanes of `a`, lane i from `a[i]`.
    #[inline(always)]
    pub fn from_array(a: [f64; 16]) -> Self {
        let h = |o: usize| AutoF64x8::from(std::array::from_fn::<f64, 8, _>(|i| a[o + i]));
        F64x16([h(0), h(8)])
    }

    /// The lanes as an array.
    #[inline(always)]
    pub fn to_array(self) -> [f64; 16] {
        std::array::from_fn(|i| self.0[i / 8].extract(i % 8))
    }

    #[inline(always)]
    fn map(self, f: impl Fn(AutoF64x8) -> AutoF64x8) -> Self {
        F64x16([f(self.0[0]), f(self.0[1])])
    }

    #[inline(always)]
    fn zip(self, o: Self, f: impl Fn(AutoF64x8, AutoF64x8) -> AutoF64x8) -> Self {
        F64x16([f(self.0[0], o.0[0]), f(self.0[1], o.0[1])])
    }

    #[inline(always)]
    fn zip_bool(self, o: Self, f: impl Fn(AutoF64x8, AutoF64x8) -> AutoBoolx8) -> Boolx16 {
        Boolx16([f(self.0[0], o.0[0]), f(self.0[1], o.0[1])])
    }

    #[inline(always)]
    fn fold(self, init: f64, f: impl Fn(f64, f64) -> f64) -> f64 {
        self.to_array().into_iter().fold(init, f)
    }
}

macro_rules! binary_ops {
    ($($tr:ident $m:ident $tra:ident $ma:ident;)*) => {$(
        impl $tr for F64x16 {
            type Output = Self;
            #[inline(always)]
            fn $m(self, o: Self) -> Self {
                self.zip(o, |a, b| a.$m(b))
            }
        }
        impl $tra for F64x16 {
            #[inline(always)]
            fn $ma(&mut self, o: Self) {
                self.0[0].$ma(o.0[0]);
                self.0[1].$ma(o.0[1]);
            }
        }
    )*};
}

binary_ops! {
    Add add AddAssign add_assign;
    Sub sub SubAssign sub_assign;
    Mul mul MulAssign mul_assign;
    Div div DivAssign div_assign;
    Rem rem RemAssign rem_assign;
}

impl Neg for F64x16 {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.map(|a| -a)
    }
}

impl Zero for F64x16 {
    #[inline(always)]
    fn zero() -> Self {
        Self::splat(0.0)
    }
    #[inline(always)]
    fn is_zero(&self) -> bool {
        *self == Self::zero()
    }
}

impl One for F64x16 {
    #[inline(always)]
    fn one() -> Self {
        Self::splat(1.0)
    }
}

impl Num for F64x16 {
    type FromStrRadixErr = <f64 as Num>::FromStrRadixErr;
    fn from_str_radix(s: &str, radix: u32) -> Result<Self, Self::FromStrRadixErr> {
        f64::from_str_radix(s, radix).map(Self::splat)
    }
}

impl FromPrimitive for F64x16 {
    fn from_i64(n: i64) -> Option<Self> {
        f64::from_i64(n).map(Self::splat)
    }
    fn from_u64(n: u64) -> Option<Self> {
        f64::from_u64(n).map(Self::splat)
    }
    fn from_f64(n: f64) -> Option<Self> {
        Some(Self::splat(n))
    }
}

/// [`SimdValue`] of a pair type `$t` of two 8-lane `$half`s with elements `$e`.
macro_rules! pair_simd_value {
    ($($t:ident, $half:ident, $e:ty;)*) => {$(
        impl SimdValue for $t {
            const LANES: usize = 16;
            type Element = $e;
            type SimdBool = Boolx16;

            #[inline(always)]
            fn splat(v: $e) -> Self {
                $t([$half::splat(v); 2])
            }
            #[inline(always)]
            fn extract(&self, i: usize) -> $e {
                self.0[i / 8].extract(i % 8)
            }
            #[inline(always)]
            unsafe fn extract_unchecked(&self, i: usize) -> $e {
                self.extract(i)
            }
            #[inline(always)]
            fn replace(&mut self, i: usize, v: $e) {
                self.0[i / 8].replace(i % 8, v)
            }
            #[inline(always)]
            unsafe fn replace_unchecked(&mut self, i: usize, v: $e) {
                self.replace(i, v)
            }
            #[inline(always)]
            fn select(self, cond: Boolx16, other: Self) -> Self {
                $t([
                    self.0[0].select(cond.0[0], other.0[0]),
                    self.0[1].select(cond.0[1], other.0[1]),
                ])
            }
        }
    )*};
}

pair_simd_value! {
    F64x16, AutoF64x8, f64;
    Boolx16, AutoBoolx8, bool;
}

macro_rules! bool_ops {
    ($($tr:ident $m:ident;)*) => {$(
        impl $tr for Boolx16 {
            type Output = Self;
            #[inline(always)]
            fn $m(self, o: Self) -> Self {
                Boolx16([self.0[0].$m(o.0[0]), self.0[1].$m(o.0[1])])
            }
        }
    )*};
}

bool_ops! {
    BitAnd bitand;
    BitOr bitor;
    BitXor bitxor;
}

impl Not for Boolx16 {
    type Output = Self;
    #[inline(always)]
    fn not(self) -> Self {
        Boolx16([!self.0[0], !self.0[1]])
    }
}

impl SimdBool for Boolx16 {
    #[inline(always)]
    fn bitmask(self) -> u64 {
        self.0[0].bitmask() | self.0[1].bitmask() << 8
    }
    #[inline(always)]
    fn and(self) -> bool {
        self.0[0].and() && self.0[1].and()
    }
    #[inline(always)]
    fn or(self) -> bool {
        self.0[0].or() || self.0[1].or()
    }
    #[inline(always)]
    fn xor(self) -> bool {
        self.0[0].xor() ^ self.0[1].xor()
    }
    #[inline(always)]
    fn all(self) -> bool {
        self.and()
    }
    #[inline(always)]
    fn any(self) -> bool {
        self.or()
    }
    #[inline(always)]
    fn none(self) -> bool {
        !self.or()
    }
    #[inline(always)]
    fn if_else<Res: SimdValue<SimdBool = Self>>(
        self,
        if_value: impl FnOnce() -> Res,
        else_value: impl FnOnce() -> Res,
    ) -> Res {
        let a = if_value();
        a.select(self, else_value())
    }
    #[inline(always)]
    fn if_else2<Res: SimdValue<SimdBool = Self>>(
        self,
        if_value: impl FnOnce() -> Res,
        else_if: (impl FnOnce() -> Self, impl FnOnce() -> Res),
        else_value: impl FnOnce() -> Res,
    ) -> Res {
        let a = if_value();
        let b = else_if.1();
        let c = else_value();
        a.select(self, b.select(else_if.0(), c))
    }
    #[inline(always)]
    fn if_else3<Res: SimdValue<SimdBool = Self>>(
        self,
        if_value: impl FnOnce() -> Res,
        else_if: (impl FnOnce() -> Self, impl FnOnce() -> Res),
        else_else_if: (impl FnOnce() -> Self, impl FnOnce() -> Res),
        else_value: impl FnOnce() -> Res,
    ) -> Res {
        let a = if_value();
        let b = else_if.1();
        let c = else_else_if.1();
        let d = else_value();
        a.select(self, b.select(else_if.0(), c.select(else_else_if.0(), d)))
    }
}

impl SubsetOf<F64x16> for F64x16 {
    #[inline(always)]
    fn to_superset(&self) -> Self {
        *self
    }
    #[inline(always)]
    fn from_superset_unchecked(e: &Self) -> Self {
        *e
    }
    #[inline(always)]
    fn is_in_subset(_: &Self) -> bool {
        true
    }
}

macro_rules! scalar_subset {
    ($($t:ty),*) => {$(
        impl SubsetOf<F64x16> for $t {
            #[inline(always)]
            fn to_superset(&self) -> F64x16 {
                F64x16::splat(f64::from_subset(self))
            }
            #[inline(always)]
            fn from_superset_unchecked(e: &F64x16) -> $t {
                e.extract(0).to_subset_unchecked()
            }
            #[inline(always)]
            fn is_in_subset(c: &F64x16) -> bool {
                let e0 = c.extract(0);
                <f64 as SupersetOf<$t>>::is_in_subset(&e0) && (1..16).all(|i| c.extract(i) == e0)
            }
        }
    )*};
}

use simba::scalar::SupersetOf;
scalar_subset!(f32, f64);

impl Field for F64x16 {}

impl SimdPartialOrd for F64x16 {
    #[inline(always)]
    fn simd_gt(self, o: Self) -> Boolx16 {
        self.zip_bool(o, |a, b| a.simd_gt(b))
    }
    #[inline(always)]
    fn simd_lt(self, o: Self) -> Boolx16 {
        self.zip_bool(o, |a, b| a.simd_lt(b))
    }
    #[inline(always)]
    fn simd_ge(self, o: Self) -> Boolx16 {
        self.zip_bool(o, |a, b| a.simd_ge(b))
    }
    #[inline(always)]
    fn simd_le(self, o: Self) -> Boolx16 {
        self.zip_bool(o, |a, b| a.simd_le(b))
    }
    #[inline(always)]
    fn simd_eq(self, o: Self) -> Boolx16 {
        self.zip_bool(o, |a, b| a.simd_eq(b))
    }
    #[inline(always)]
    fn simd_ne(self, o: Self) -> Boolx16 {
        self.zip_bool(o, |a, b| a.simd_ne(b))
    }
    #[inline(always)]
    fn simd_max(self, o: Self) -> Self {
        self.zip(o, |a, b| a.simd_max(b))
    }
    #[inline(always)]
    fn simd_min(self, o: Self) -> Self {
        self.zip(o, |a, b| a.simd_min(b))
    }
    #[inline(always)]
    fn simd_clamp(self, min: Self, max: Self) -> Self {
        self.simd_max(min).simd_min(max)
    }
    #[inline(always)]
    fn simd_horizontal_min(self) -> f64 {
        self.0[0]
            .simd_horizontal_min()
            .min(self.0[1].simd_horizontal_min())
    }
    #[inline(always)]
    fn simd_horizontal_max(self) -> f64 {
        self.0[0]
            .simd_horizontal_max()
            .max(self.0[1].simd_horizontal_max())
    }
}

impl SimdSigned for F64x16 {
    #[inline(always)]
    fn simd_abs(&self) -> Self {
        self.map(|a| a.simd_abs())
    }
    #[inline(always)]
    fn simd_abs_sub(&self, o: &Self) -> Self {
        self.zip(*o, |a, b| a.simd_abs_sub(&b))
    }
    #[inline(always)]
    fn simd_signum(&self) -> Self {
        self.map(|a| a.simd_signum())
    }
    #[inline(always)]
    fn is_simd_positive(&self) -> Boolx16 {
        Boolx16([self.0[0].is_simd_positive(), self.0[1].is_simd_positive()])
    }
    #[inline(always)]
    fn is_simd_negative(&self) -> Boolx16 {
        Boolx16([self.0[0].is_simd_negative(), self.0[1].is_simd_negative()])
    }
}

/// Methods that take and return lanes, forwarded half by half.
macro_rules! halves {
    ($($m:ident),* $(,)?) => {$(
        #[inline(always)]
        fn $m(self) -> Self {
            self.map(|a| a.$m())
        }
    )*};
}

/// Methods that take two lane vectors, forwarded half by half.
macro_rules! halves2 {
    ($($m:ident),* $(,)?) => {$(
        #[inline(always)]
        fn $m(self, o: Self) -> Self {
            self.zip(o, |a, b| a.$m(b))
        }
    )*};
}

/// Constants, the same in every lane.
macro_rules! consts {
    ($($m:ident),* $(,)?) => {$(
        #[inline(always)]
        fn $m() -> Self {
            F64x16([AutoF64x8::$m(); 2])
        }
    )*};
}

impl SimdComplexField for F64x16 {
    type SimdRealField = Self;

    halves!(
        simd_real,
        simd_imaginary,
        simd_modulus,
        simd_modulus_squared,
        simd_argument,
        simd_norm1,
        simd_floor,
        simd_ceil,
        simd_round,
        simd_trunc,
        simd_fract,
        simd_abs,
        simd_recip,
        simd_conjugate,
        simd_sin,
        simd_cos,
        simd_tan,
        simd_asin,
        simd_acos,
        simd_atan,
        simd_sinh,
        simd_cosh,
        simd_tanh,
        simd_asinh,
        simd_acosh,
        simd_atanh,
        simd_log2,
        simd_log10,
        simd_ln,
        simd_ln_1p,
        simd_sqrt,
        simd_exp,
        simd_exp2,
        simd_exp_m1,
        simd_cbrt,
    );
    halves2!(
        simd_scale,
        simd_unscale,
        simd_hypot,
        simd_log,
        simd_powf,
        simd_powc
    );

    #[inline(always)]
    fn from_simd_real(re: Self) -> Self {
        re
    }
    #[inline(always)]
    fn simd_mul_add(self, a: Self, b: Self) -> Self {
        F64x16([
            self.0[0].simd_mul_add(a.0[0], b.0[0]),
            self.0[1].simd_mul_add(a.0[1], b.0[1]),
        ])
    }
    #[inline(always)]
    fn simd_sin_cos(self) -> (Self, Self) {
        let (s0, c0) = self.0[0].simd_sin_cos();
        let (s1, c1) = self.0[1].simd_sin_cos();
        (F64x16([s0, s1]), F64x16([c0, c1]))
    }
    #[inline(always)]
    fn simd_powi(self, n: i32) -> Self {
        self.map(|a| a.simd_powi(n))
    }
    #[inline(always)]
    fn simd_horizontal_sum(self) -> f64 {
        self.fold(0.0, |s, x| s + x)
    }
    #[inline(always)]
    fn simd_horizontal_product(self) -> f64 {
        self.fold(1.0, |s, x| s * x)
    }
}

impl SimdRealField for F64x16 {
    #[inline(always)]
    fn simd_copysign(self, sign: Self) -> Self {
        self.zip(sign, |a, b| a.simd_copysign(b))
    }
    #[inline(always)]
    fn simd_atan2(self, o: Self) -> Self {
        self.zip(o, |a, b| a.simd_atan2(b))
    }
    consts!(
        simd_default_epsilon,
        simd_pi,
        simd_two_pi,
        simd_frac_pi_2,
        simd_frac_pi_3,
        simd_frac_pi_4,
        simd_frac_pi_6,
        simd_frac_pi_8,
        simd_frac_1_pi,
        simd_frac_2_pi,
        simd_frac_2_sqrt_pi,
        simd_e,
        simd_log2_e,
        simd_log10_e,
        simd_ln_2,
        simd_ln_10,
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every lane of the pair computes what f64 computes, lane by lane, in both halves.
    #[test]
    fn lanes_are_scalar_bit_for_bit() {
        let a: [f64; 16] = std::array::from_fn(|i| (i as f64 - 7.5) * 0.37 + 1e-3);
        let b: [f64; 16] = std::array::from_fn(|i| 1.0 / (i as f64 + 0.3));
        let (va, vb) = (F64x16::from_array(a), F64x16::from_array(b));
        let lanes = |v: F64x16| v.to_array().map(f64::to_bits);
        let want = |f: &dyn Fn(f64, f64) -> f64| std::array::from_fn(|i| f(a[i], b[i]).to_bits());
        assert_eq!(lanes(va + vb), want(&|x, y| x + y));
        assert_eq!(lanes(va - vb), want(&|x, y| x - y));
        assert_eq!(lanes(va * vb), want(&|x, y| x * y));
        assert_eq!(lanes(va / vb), want(&|x, y| x / y));
        assert_eq!(lanes(-va), want(&|x, _| -x));
        assert_eq!(
            lanes(va.simd_abs().simd_sqrt()),
            want(&|x, _| x.abs().sqrt())
        );
        let m = va.simd_lt(vb);
        assert_eq!(
            m.bitmask(),
            (0..16).fold(0, |k, i| k | ((a[i] < b[i]) as u64) << i)
        );
        assert_eq!(
            lanes(va.select(m, vb)),
            want(&|x, y| if x < y { x } else { y })
        );
        let mut r = va;
        r.replace(11, 2.5);
        assert_eq!((r.extract(11), r.extract(3)), (2.5, a[3]));
    }
}
