//! The elementary and normal-distribution functions every numeric result of the crate goes
//! through, with the same bits on every x86-64 CPU.
//!
//! `f64::sin`, `exp`, `ln` … call the system's libm, and glibc picks an FMA or a plain
//! variant of each at run time by the CPU it runs on: the same program then gives results
//! that differ in their last bits between machines, and a Monte Carlo run or an FMU output
//! is no longer reproducible bit for bit. These are the pure-Rust `libm` crate's functions
//! (a port of musl's, no run-time dispatch; its only CPU-specific instructions, `sqrtsd` and
//! `fma`, are correctly rounded), except [`hypot`], which is musl's algorithm written here
//! around `f64::sqrt` (see there why). Clippy's `disallowed_methods` (each crate's `clippy.toml`)
//! keeps the `f64` methods out of the model's code.
//!
//! Not here, because they give the same bits everywhere: `sqrt`, `abs`, `floor`, `round`
//! (exact operations), `powi` (repeated multiplication), `to_radians`. [`round`] is here for
//! speed only.

use nalgebra::SimdBool;

pub use libm::{
    acos, asin, atan, atan2, cos, cosh, erfc, exp, expm1, log, log2, log10, pow, sin, sinh,
};

/// √(x² + y²) without undue overflow or underflow: musl's algorithm (libm's `hypot`, same
/// operations in the same order, so the same bits), written here so that its square root is
/// `f64::sqrt`. libm takes the root with an inline-assembly `sqrtsd`, which keeps its legacy
/// SSE encoding inside the AVX2 and AVX-512 kernels the campaign inlines this into; each such
/// instruction after 256- or 512-bit code pays a state-transition penalty, measured here at
/// 156–175 ns a call against 6–7 ns (the step bench's `hypot/…`). `f64::sqrt` is encoded
/// for the code around it and is correctly rounded either way.
#[inline]
pub fn hypot(x: f64, y: f64) -> f64 {
    let x1p700 = f64::from_bits(0x6bb0_0000_0000_0000);
    let x1p_700 = f64::from_bits(0x1430_0000_0000_0000);
    let (mut uxi, mut uyi) = (x.to_bits() & (u64::MAX >> 1), y.to_bits() & (u64::MAX >> 1));
    if uxi < uyi {
        std::mem::swap(&mut uxi, &mut uyi);
    }
    let ex = (uxi >> 52) as i64;
    let ey = (uyi >> 52) as i64;
    let (mut x, mut y) = (f64::from_bits(uxi), f64::from_bits(uyi));
    // hypot(inf, nan) = inf.
    if ey == 0x7ff {
        return y;
    }
    if ex == 0x7ff || uyi == 0 {
        return x;
    }
    if ex - ey > 64 {
        return x + y;
    }
    let mut z = 1.0;
    if ex > 0x3ff + 510 {
        z = x1p700;
        x *= x1p_700;
        y *= x1p_700;
    } else if ey < 0x3ff - 450 {
        z = x1p_700;
        x *= x1p700;
        y *= x1p700;
    }
    let (hx, lx) = hypot_square(x);
    let (hy, ly) = hypot_square(y);
    z * (ly + lx + hy + hx).sqrt()
}

/// x² as the unevaluated sum hi + lo (Dekker's split at 2²⁷ + 1), in every lane of `T`.
#[inline(always)]
fn hypot_square<T: crate::earth::LaneF64>(x: T) -> (T, T) {
    let split = T::splat(134_217_728.0 + 1.0);
    let xc = x * split;
    let xh = x - xc + xc;
    let xl = x - xh;
    let hi = x * x;
    let lo = xh * xh - hi + T::splat(2.0) * xh * xl + xl * xl;
    (hi, lo)
}

/// [`hypot`] lane by lane, the same bits: when every lane takes the algorithm's main path
/// (both magnitudes finite and nonzero, the larger below 2⁵¹¹, the smaller from 2⁻⁴⁵⁰ on,
/// and less than 64 octaves apart, so neither scaling nor a shortcut applies) the lanes are
/// computed together with the same operations; else each lane by [`hypot`].
#[inline(always)]
pub fn hypot_lanes<T: crate::earth::LaneF64>(x: T, y: T) -> T {
    let (ax, ay) = (x.simd_abs(), y.simd_abs());
    let (hi, lo) = (ax.simd_max(ay), ax.simd_min(ay));
    // Powers of two, exact; hi < lo·2⁶⁴ bounds the exponents' difference by 64.
    let main = hi.simd_lt(T::splat(2f64.powi(511)))
        & lo.simd_ge(T::splat(2f64.powi(-450)))
        & hi.simd_lt(lo * T::splat(2f64.powi(64)));
    if main.all() {
        let (hx, lx) = hypot_square(hi);
        let (hy, ly) = hypot_square(lo);
        return (ly + lx + hy + hx).simd_sqrt();
    }
    let mut h = hi;
    for i in 0..T::LANES {
        h.replace(i, hypot(x.extract(i), y.extract(i)));
    }
    h
}

/// (sin x, cos x) of `x_rad`.
#[inline]
pub fn sin_cos(x_rad: f64) -> (f64, f64) {
    libm::sincos(x_rad)
}

/// `x.round()` (half away from zero, −0 kept) without a library call: the x86-64 baseline
/// has no rounding instruction, so `f64::round` calls libm's, which costs about fifty
/// instructions where the FMU rounds its step count once per step. Below 2⁵² the truncation
/// through i64 and the fraction `x − t` are exact; from 2⁵² on (and for NaN, ±∞) `x` is
/// its own rounding.
#[inline]
pub fn round(x: f64) -> f64 {
    if x.is_nan() || x.abs() >= 4_503_599_627_370_496.0 {
        return x;
    }
    #[allow(clippy::cast_possible_truncation)] // |x| < 2⁵²
    let t = x as i64 as f64;
    let d = x - t;
    let r = if d >= 0.5 {
        t + 1.0
    } else if d <= -0.5 {
        t - 1.0
    } else {
        t
    };
    if r == 0.0 { 0.0f64.copysign(x) } else { r }
}

/// Whether every value is finite, with one branch: x·0 is ±0 for a finite x and NaN for ±∞
/// or NaN, so the products' bits, sign shifted out, are all zero exactly when all are finite
/// (an integer OR, which vectorises, unlike a sum of floats).
#[inline]
pub fn all_finite(xs: &[f64]) -> bool {
    xs.iter()
        .fold(0u64, |acc, &x| acc | ((x * 0.0).to_bits() << 1))
        == 0
}

/// Φ(z), the standard normal cdf, accurate in both tails.
#[inline]
pub fn norm_cdf(z: f64) -> f64 {
    0.5 * erfc(-z * std::f64::consts::FRAC_1_SQRT_2)
}

/// Φ(−z) = 1 − Φ(z), the standard normal upper tail, accurate for large z.
#[inline]
pub fn norm_sf(z: f64) -> f64 {
    0.5 * erfc(z * std::f64::consts::FRAC_1_SQRT_2)
}

/// Φ⁻¹(p), the standard normal quantile, for p in (0, 1): Wichura's algorithm AS 241
/// (PPND16, Applied Statistics 37, 1988), relative error about 1e-16 down to p = 1e-300.
/// Chosen over statrs' inverse error function because its only transcendental calls are
/// `log` and `sqrt` (deterministic here) and it takes p itself, so tail quantiles keep
/// their accuracy (no 1 − p cancellation). NaN outside (0, 1); ±∞ at 0 and 1.
pub fn norm_quantile(p: f64) -> f64 {
    if p.is_nan() || !(0.0..=1.0).contains(&p) {
        return f64::NAN;
    }
    if p == 0.0 {
        return f64::NEG_INFINITY;
    }
    if p == 1.0 {
        return f64::INFINITY;
    }
    let poly = |c: &[f64], r: f64| c.iter().rev().fold(0.0, |acc, &ci| acc * r + ci);
    let q = p - 0.5;
    if q.abs() <= 0.425 {
        let r = 0.180_625 - q * q;
        return q * poly(&A, r) / poly(&B, r);
    }
    let tail = if q < 0.0 { p } else { 1.0 - p };
    let r = (-log(tail)).sqrt();
    let v = if r <= 5.0 {
        let r = r - 1.6;
        poly(&C, r) / poly(&D, r)
    } else {
        let r = r - 5.0;
        poly(&E, r) / poly(&F, r)
    };
    if q < 0.0 { -v } else { v }
}

/// erfc⁻¹(x) for x in (0, 2), through [`norm_quantile`]: erfc(y) = 2Φ(−y√2).
pub fn erfc_inv(x: f64) -> f64 {
    -norm_quantile(0.5 * x) * std::f64::consts::FRAC_1_SQRT_2
}

// AS 241's coefficients as published, lowest order first (the denominators' constant
// terms are 1); some carry more digits than an f64 holds.
#[allow(clippy::excessive_precision)]
const A: [f64; 8] = [
    3.387_132_872_796_366_608,
    1.331_416_678_917_843_774_5e2,
    1.971_590_950_306_551_442_7e3,
    1.373_169_376_550_946_112_5e4,
    4.592_195_393_154_987_145_7e4,
    6.726_577_092_700_870_085_3e4,
    3.343_057_558_358_812_810_5e4,
    2.509_080_928_730_122_672_7e3,
];
#[allow(clippy::excessive_precision)]
const B: [f64; 8] = [
    1.0,
    4.231_333_070_160_091_125_2e1,
    6.871_870_074_920_579_083e2,
    5.394_196_021_424_751_107_7e3,
    2.121_379_430_158_659_586_7e4,
    3.930_789_580_009_271_061e4,
    2.872_908_573_572_194_267_4e4,
    5.226_495_278_852_854_561e3,
];
#[allow(clippy::excessive_precision)]
const C: [f64; 8] = [
    1.423_437_110_749_683_577_34,
    4.630_337_846_156_545_295_9,
    5.769_497_221_460_691_405_5,
    3.647_848_324_763_204_605_04,
    1.270_458_252_452_368_382_58,
    2.417_807_251_774_506_117_7e-1,
    2.272_384_498_926_918_458_33e-2,
    7.745_450_142_783_414_076_4e-4,
];
#[allow(clippy::excessive_precision)]
const D: [f64; 8] = [
    1.0,
    2.053_191_626_637_758_821_87,
    1.676_384_830_183_803_849_4,
    6.897_673_349_851_000_045_5e-1,
    1.481_039_764_274_800_745_9e-1,
    1.519_866_656_361_645_719_66e-2,
    5.475_938_084_995_344_946e-4,
    1.050_750_071_644_416_843_24e-9,
];
#[allow(clippy::excessive_precision)]
const E: [f64; 8] = [
    6.657_904_643_501_103_777_2,
    5.463_784_911_164_114_369_9,
    1.784_826_539_917_291_335_8,
    2.965_605_718_285_048_912_3e-1,
    2.653_218_952_657_612_309_3e-2,
    1.242_660_947_388_078_438_6e-3,
    2.711_555_568_743_487_578_15e-5,
    2.010_334_399_292_288_132_65e-7,
];
#[allow(clippy::excessive_precision)]
const F: [f64; 8] = [
    1.0,
    5.998_322_065_558_879_376_9e-1,
    1.369_298_809_227_358_053_1e-1,
    1.487_536_129_085_061_485_25e-2,
    7.868_691_311_456_132_591e-4,
    1.846_318_317_510_054_681_8e-5,
    1.421_511_758_316_445_888_7e-7,
    2.044_263_103_389_939_785_64e-15,
];

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simd::{LaneArray, LaneCount, Lanes, SupportedLanes};

    fn rel(a: f64, b: f64) -> f64 {
        ((a - b) / b).abs()
    }

    /// Φ(Φ⁻¹(p)) = p over 1e-300 … 1 − 1e-16 on both branches of each tail. A quantile error
    /// δz shows in p as a relative error of about z·δz, so the bound is on the round trip's
    /// error divided by 1 + z²: a few ulps; a wrong digit in any coefficient gives 1e-10.
    #[test]
    fn the_quantile_inverts_the_cdf_in_every_branch() {
        let mut worst = 0.0f64;
        let mut p = 1e-300;
        while p < 0.5 {
            for q in [p, 1.0 - p] {
                let z = norm_quantile(q);
                // The tail branch is checked where it is accurate: through the smaller tail.
                let back = if q < 0.5 { norm_cdf(z) } else { norm_sf(z) };
                let want = if q < 0.5 { q } else { 1.0 - q };
                worst = worst.max(rel(back, want) / (1.0 + z * z));
            }
            p *= 1.37;
        }
        assert!(worst < 2e-15, "worst scaled round-trip error {worst:e}");
    }

    /// Against statrs' inverse error function (an independent implementation, Boost's
    /// rational approximations) where both are accurate.
    #[test]
    #[allow(clippy::disallowed_methods)] // statrs is the reference here
    fn erfc_inv_agrees_with_statrs() {
        for &x in &[
            1e-300, 1e-100, 1e-20, 2e-9, 1e-7, 3e-3, 0.1, 0.5, 1.3, 1.9, 1.999_999,
        ] {
            let want = statrs::function::erf::erfc_inv(x);
            assert!(
                rel(erfc_inv(x), want) < 1e-14,
                "x = {x:e}: {} vs {want}",
                erfc_inv(x)
            );
        }
        assert_eq!(erfc_inv(1.0), 0.0);
    }

    /// Bit for bit `f64::round` on halves, their neighbours, signed zeros, the 2⁵² edge,
    /// huge values and non-finite ones, and on random magnitudes over the whole range.
    #[test]
    fn round_is_f64_round() {
        let mut xs = vec![
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.5,
            -2.5,
            0.499_999_999_999_999_94,
            f64::NAN,
        ];
        xs.extend([
            f64::INFINITY,
            f64::NEG_INFINITY,
            4_503_599_627_370_495.5,
            4_503_599_627_370_497.0,
        ]);
        xs.extend([
            9_007_199_254_740_993.0,
            -1e300,
            1e-300,
            -1e-310,
            2.5e15 + 0.5,
        ]);
        let mut z = 0x1234_5678_9abc_def0u64;
        for _ in 0..200_000 {
            z = z
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            let m = (z >> 11) as f64 / (1u64 << 53) as f64;
            let e = ((z >> 3) % 120) as i32 - 60;
            let x = (m - 0.5) * 2f64.powi(e);
            xs.extend([x, x.trunc() + 0.5, x.trunc() - 0.5]);
        }
        for x in xs {
            assert_eq!(round(x).to_bits(), x.round().to_bits(), "{x:e}");
        }
    }

    /// Our `hypot` is libm's bit for bit: on random pairs whose exponents span the whole
    /// range (so every scaling branch and the `ex − ey > 64` shortcut are taken), on equal
    /// and near-equal magnitudes, and on zeros, subnormals, infinities and NaNs in either
    /// argument. Summing the four parts in another order fails it (checked).
    #[test]
    #[allow(clippy::disallowed_methods)] // the reference
    fn hypot_is_libms() {
        let special = [
            0.0,
            -0.0,
            5e-324,
            -2.2e-308,
            1e-200,
            1.0,
            -3.0,
            1e200,
            f64::MAX,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
        ];
        let mut pairs: Vec<(f64, f64)> = special
            .iter()
            .flat_map(|&a| special.iter().map(move |&b| (a, b)))
            .collect();
        let mut z = 0x0fed_cba9_8765_4321u64;
        let mut next = || {
            z = z
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            z
        };
        for _ in 0..300_000 {
            let (a, b) = (next(), next());
            let m = |w: u64| (w >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
            let e = |w: u64| (w % 2100) as i32 - 1075;
            let x = m(a) * 2f64.powi(e(a));
            let y = m(b)
                * 2f64.powi(if b & 1 == 0 {
                    e(b)
                } else {
                    e(a) + (b % 9) as i32 - 4
                });
            pairs.extend([(x, y), (x, x * (1.0 + f64::EPSILON))]);
        }
        for &(x, y) in &pairs {
            let (ours, theirs) = (hypot(x, y), libm::hypot(x, y));
            assert!(
                ours.to_bits() == theirs.to_bits() || (ours.is_nan() && theirs.is_nan()),
                "hypot({x:e}, {y:e}) = {ours:e}, libm {theirs:e}"
            );
        }
        // The lanes: the pairs above in batches (most batches hold a lane off the main
        // path), and pairs of errors in metres, which all take the vector path.
        let metres: Vec<(f64, f64)> = pairs
            .iter()
            .map(|&(x, y)| {
                let m = |v: f64, k: u64, s: f64| (v.to_bits() % k) as f64 * s - (k / 2) as f64 * s;
                (m(x, 20_000, 0.37), m(y, 30_011, 0.013))
            })
            .filter(|&(x, y)| x != 0.0 && y != 0.0)
            .collect();
        assert_lanes_are_hypot::<4>(&pairs);
        assert_lanes_are_hypot::<16>(&pairs);
        let vector = assert_lanes_are_hypot::<8>(&metres);
        assert!(
            vector > metres.len() / 8 - 2,
            "{vector} batches on the vector path"
        );
    }

    /// `hypot_lanes` against `hypot` in batches of `N`; returns how many batches took the
    /// vector path.
    fn assert_lanes_are_hypot<const N: usize>(pairs: &[(f64, f64)]) -> usize
    where
        LaneCount<N>: SupportedLanes<N>,
    {
        let mut vector = 0;
        for b in pairs.chunks_exact(N) {
            let x = Lanes::<N>::from_array(std::array::from_fn(|i| b[i].0));
            let y = Lanes::<N>::from_array(std::array::from_fn(|i| b[i].1));
            let h = hypot_lanes(x, y).to_array();
            let on_path = b.iter().all(|&(x, y)| {
                let (hi, lo) = (x.abs().max(y.abs()), x.abs().min(y.abs()));
                hi < 2f64.powi(511) && lo >= 2f64.powi(-450) && hi < lo * 2f64.powi(64)
            });
            vector += on_path as usize;
            for (i, &(x, y)) in b.iter().enumerate() {
                let want = hypot(x, y);
                assert!(
                    h[i].to_bits() == want.to_bits() || (h[i].is_nan() && want.is_nan()),
                    "lane {i} of {N}: hypot({x:e}, {y:e}) = {:e}, want {want:e}",
                    h[i]
                );
            }
        }
        vector
    }

    /// The one-branch check agrees with `is_finite` on every position of every
    /// non-finite value, and accepts the largest and smallest finite values.
    #[test]
    fn all_finite_is_is_finite_of_every_value() {
        let finite = [
            f64::MAX,
            -f64::MAX,
            f64::MIN_POSITIVE,
            5e-324,
            -0.0,
            0.0,
            1.0,
        ];
        for &x in &finite {
            assert!(all_finite(&[x; 10]), "{x}");
        }
        for bad in [f64::INFINITY, f64::NEG_INFINITY, f64::NAN] {
            for i in 0..10 {
                let mut xs = [f64::MAX; 10];
                xs[i] = bad;
                assert!(!all_finite(&xs), "{bad} at {i}");
                xs = [1.0; 10];
                xs[i] = bad;
                assert!(!all_finite(&xs), "{bad} at {i}");
            }
        }
    }

    #[test]
    fn quantile_edges() {
        assert_eq!(norm_quantile(0.0), f64::NEG_INFINITY);
        assert_eq!(norm_quantile(1.0), f64::INFINITY);
        assert!(norm_quantile(-0.1).is_nan() && norm_quantile(1.5).is_nan());
        assert!(norm_quantile(f64::NAN).is_nan());
        assert!(rel(norm_quantile(0.975), 1.959_963_984_540_054) < 1e-15);
    }
}
