//! Runtime choice of the SIMD path that batched runs take; the only `unsafe` in the library.
//!
//! The library is built for the x86-64 baseline (SSE2) so that the FMU loads on any x86-64
//! host. Batched work (mechanization, IMU error model, Gaussian draws of N runs in the lanes
//! of [`Lanes<N>`]) is written once, generically over the lane count, as plain element-wise
//! f64 arithmetic; [`dispatch`] instantiates it inside a function compiled for the widest
//! instruction set the CPU has:
//!
//! | path | lanes | compiled for |
//! |---|---|---|
//! | `avx512` | 16 (two registers, [`F64x16`]) | AVX-512F/DQ/VL |
//! | `avx2` | 8 (two registers) | AVX2 |
//! | `sse2` | 4 (two pairs) | the baseline |
//!
//! AVX2 and AVX-512 take two registers per value: the mechanization's step is a long chain
//! of dependent operations, and two independent halves side by side keep the ports busy
//! (the spills this costs are cheaper than the idle cycles).
//!
//! **Same bits on every path.** A lane only ever sees IEEE-754 add, subtract, multiply,
//! divide, square root, compare and select, in the same order as the scalar code (they are
//! the same generic functions), and each of these is correctly rounded whatever the vector
//! width. Rust never contracts a multiply and an add into an FMA (LLVM fuses only where the
//! source asks for `mul_add`), no approximate instruction (`rcp`, `rsqrt`) is used, and
//! transcendental functions run lane by lane through the scalar libm. The one hand-written
//! kernel, the ziggurat's first attempt ([`ziggurat_first`]: SplitMix64 counters, table
//! loads, one multiply and a compare), uses only integer operations and those exact float
//! operations, on AVX2 and AVX-512 for the batch's lane count; elsewhere the generic lane
//! loop runs. A batch learns its path from the [`dispatch`] it is built in
//! ([`VerifiedPath::current`]). Run i therefore yields the same bits alone or in a batch of
//! four, eight or sixteen lanes, and a campaign's statistics — taken in run order — are the
//! same on every path (a test compares them).
//!
//! **Only inlined code gets the path's instructions.** A function the kernel calls out of
//! line is compiled once, for the baseline: a generic helper on the lane types left out of
//! line (a closure, say) runs its vector arithmetic as SSE2 pairs, so everything on the
//! per-sample path is `#[inline(always)]`. Scalar library calls out of line are fine (the
//! compiler clears the upper register state first), but code inlined into the kernel must not
//! carry legacy-SSE instructions of its own, such as libm's inline-assembly `sqrtsd`, which
//! pays a state-transition penalty of about 160 ns per call (see [`crate::math::hypot`]).
//!
//! `INSCOAST_SIMD=sse2|avx2|avx512` forces a path (read once per process); asking for one
//! the CPU lacks is an error, not a silent fallback.

use crate::earth::LaneF64;
use model_description::ValueError;
use simba::simd::AutoSimd;
use std::cell::Cell;
use std::sync::OnceLock;

mod pair;

pub use pair::{Boolx16, F64x16};

/// The lane count `N` of a batch, as a type (see [`SupportedLanes`]).
pub struct LaneCount<const N: usize>;

/// The lane counts batches come in (4, 8 and 16), each with its vector type.
pub trait SupportedLanes<const N: usize> {
    /// The lanes of a batch of `N` runs.
    type Vector: LaneArray<N>;
}

impl SupportedLanes<4> for LaneCount<4> {
    type Vector = AutoSimd<[f64; 4]>;
}

impl SupportedLanes<8> for LaneCount<8> {
    type Vector = AutoSimd<[f64; 8]>;
}

impl SupportedLanes<16> for LaneCount<16> {
    type Vector = F64x16;
}

/// The lane type of a batch of `N` runs: an array the compiler keeps in vector registers.
pub type Lanes<const N: usize> = <LaneCount<N> as SupportedLanes<N>>::Vector;

/// A lane type that converts to and from an array of its lanes.
pub trait LaneArray<const N: usize>: LaneF64 {
    /// The lane value holding `a`, lane i from `a[i]`.
    fn from_array(a: [f64; N]) -> Self;
    /// The lanes as an array.
    fn to_array(self) -> [f64; N];
}

impl<const N: usize> LaneArray<N> for AutoSimd<[f64; N]>
where
    AutoSimd<[f64; N]>: LaneF64,
{
    #[inline(always)]
    fn from_array(a: [f64; N]) -> Self {
        AutoSimd(a)
    }
    #[inline(always)]
    fn to_array(self) -> [f64; N] {
        self.0
    }
}

impl LaneArray<16> for F64x16 {
    #[inline(always)]
    fn from_array(a: [f64; 16]) -> Self {
        F64x16::from_array(a)
    }
    #[inline(always)]
    fn to_array(self) -> [f64; 16] {
        F64x16::to_array(self)
    }
}

/// An instruction-set path for batched runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum SimdPath {
    /// SSE2, 4 lanes (two registers): the x86-64 baseline.
    Sse2,
    /// AVX2, 8 lanes (two registers).
    Avx2,
    /// AVX-512F/DQ/VL, 16 lanes (two registers).
    Avx512,
}

impl SimdPath {
    /// Every path, narrowest first.
    pub const ALL: [SimdPath; 3] = [SimdPath::Sse2, SimdPath::Avx2, SimdPath::Avx512];

    /// The name `INSCOAST_SIMD` and `summary.json` use.
    pub fn name(self) -> &'static str {
        match self {
            SimdPath::Sse2 => "sse2",
            SimdPath::Avx2 => "avx2",
            SimdPath::Avx512 => "avx512",
        }
    }

    /// The path of that [`SimdPath::name`]; `None` for an unknown name.
    pub fn from_name(s: &str) -> Option<SimdPath> {
        SimdPath::ALL.into_iter().find(|p| p.name() == s)
    }

    /// Runs per batch on this path.
    pub fn lanes(self) -> usize {
        match self {
            SimdPath::Avx512 => 16,
            SimdPath::Avx2 => 8,
            SimdPath::Sse2 => 4,
        }
    }

    /// Whether this CPU can take the path.
    pub fn is_available(self) -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            match self {
                SimdPath::Sse2 => true,
                SimdPath::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
                SimdPath::Avx512 => {
                    std::arch::is_x86_feature_detected!("avx512f")
                        && std::arch::is_x86_feature_detected!("avx512dq")
                        && std::arch::is_x86_feature_detected!("avx512vl")
                }
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            self == SimdPath::Sse2
        }
    }

    /// The widest path this CPU has.
    pub fn detect() -> SimdPath {
        SimdPath::ALL
            .into_iter()
            .rev()
            .find(|p| p.is_available())
            .unwrap_or(SimdPath::Sse2)
    }
}

impl std::fmt::Display for SimdPath {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The path `INSCOAST_SIMD` asks for (when set and valid for this CPU), else the widest one.
/// Errors name the variable, the value and the rule.
pub fn path_from_env(value: Option<&str>) -> Result<SimdPath, ValueError> {
    let Some(v) = value else {
        return Ok(SimdPath::detect());
    };
    let bad = |rule: String| ValueError {
        variable: "INSCOAST_SIMD".into(),
        value: v.into(),
        rule,
    };
    let p = SimdPath::from_name(v)
        .ok_or_else(|| bad("must be one of sse2, avx2, avx512 (or unset)".into()))?;
    if !p.is_available() {
        return Err(bad(format!(
            "names a path this CPU lacks the instructions for (widest available: {})",
            SimdPath::detect()
        )));
    }
    Ok(p)
}

/// The process's path: `INSCOAST_SIMD` if set, else the widest available; decided once.
pub fn process_path() -> Result<SimdPath, ValueError> {
    static PATH: OnceLock<Result<SimdPath, ValueError>> = OnceLock::new();
    PATH.get_or_init(|| path_from_env(std::env::var("INSCOAST_SIMD").ok().as_deref()))
        .clone()
}

/// Batched work generic over the lane count, run by [`dispatch`].
pub trait Kernel {
    /// What the work returns.
    type Output;
    /// The work on batches of `N` runs. Implementations mark it `#[inline(always)]` so
    /// that it is compiled into the path's target-feature function.
    fn run<const N: usize>(self) -> Self::Output
    where
        LaneCount<N>: SupportedLanes<N>;
}

/// A path this CPU is known to have: made only by [`dispatch`] (after
/// [`SimdPath::is_available`]), so code holding one may use the path's instructions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct VerifiedPath(SimdPath);

impl VerifiedPath {
    /// The baseline, which every x86-64 CPU has.
    pub const BASELINE: VerifiedPath = VerifiedPath(SimdPath::Sse2);

    /// The path of the innermost [`dispatch`] running on this thread (the baseline outside
    /// any). Batches record it when they are built, so that their hand-vectorised parts
    /// (the ziggurat's first attempt) use the instructions of the path they run on.
    pub fn current() -> VerifiedPath {
        ACTIVE.with(|a| a.get())
    }

    /// The path itself.
    pub fn path(self) -> SimdPath {
        self.0
    }
}

thread_local! {
    static ACTIVE: Cell<VerifiedPath> = const { Cell::new(VerifiedPath::BASELINE) };
}

/// Restores the thread's previous [`VerifiedPath::current`] when a dispatch ends (or unwinds).
struct ActiveGuard(VerifiedPath);

impl ActiveGuard {
    fn set(p: VerifiedPath) -> Self {
        ActiveGuard(ACTIVE.with(|a| a.replace(p)))
    }
}

impl Drop for ActiveGuard {
    fn drop(&mut self) {
        ACTIVE.with(|a| a.set(self.0));
    }
}

/// Runs `k` on `path` (which must be available: see [`SimdPath::is_available`]; an
/// unavailable path falls back to the baseline rather than fault).
pub fn dispatch<K: Kernel>(path: SimdPath, k: K) -> K::Output {
    #[cfg(target_arch = "x86_64")]
    {
        if path.is_available() {
            let _active = ActiveGuard::set(VerifiedPath(path));
            match path {
                // SAFETY: the CPU has the features these functions are compiled for
                // (checked just above by `is_available`).
                SimdPath::Avx512 => return unsafe { run_avx512(k) },
                SimdPath::Avx2 => return unsafe { run_avx2(k) },
                SimdPath::Sse2 => return k.run::<4>(),
            }
        }
    }
    let _ = path;
    let _active = ActiveGuard::set(VerifiedPath::BASELINE);
    k.run::<4>()
}

/// SplitMix64's increment and finaliser multipliers (see [`crate::rng`]).
const GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;
const MIX1: u64 = 0xBF58_476D_1CE4_E5B9;
const MIX2: u64 = 0x94D0_49BB_1331_11EB;

/// The ziggurat's first attempt in all lanes at once with the path's integer multiplies,
/// where the path has them for `N` lanes (`None` otherwise: the caller runs its lane loop).
/// Lane `l`: advance `counters[l]` by γ, mix it into 64 bits b, layer i = b & 255, uniform
/// u = float(2 + (b >> 12)·2⁻⁵¹) − 3, candidate `z[l]` = u·x_i, and bit `l` of the result
/// set where |z| ≥ x_{i+1} (the lane must be drawn again). `x_tab` holds the 257 layer edges.
/// Integer ops and one IEEE multiply, subtract and compare per lane: the same bits as the
/// lane loop in [`crate::rng::standard_normals`].
#[inline(always)]
pub fn ziggurat_first<const N: usize>(
    path: VerifiedPath,
    counters: &mut [u64; N],
    x_tab: &[f64; 257],
    z: &mut [f64; N],
) -> Option<u32> {
    let mut z3 = [[0.0; N]; 1];
    let r = ziggurat_first_k::<N, 1>(path, counters, x_tab, &mut z3)?;
    *z = z3[0];
    Some(r[0])
}

/// Whether [`ziggurat_first`] has a vector kernel for `N` lanes on `path`.
#[inline(always)]
pub fn has_ziggurat_kernel<const N: usize>(path: VerifiedPath) -> bool {
    cfg!(target_arch = "x86_64")
        && match path.0 {
            SimdPath::Avx512 | SimdPath::Avx2 => N & 3 == 0,
            SimdPath::Sse2 => false,
        }
}

/// `K` successive first attempts per lane (draws `k = 0..K` of each lane's stream, counters
/// advanced by K·γ), as [`ziggurat_first`] K times but with the constants loaded once: the
/// candidates in `z[k]`, the reject bits of draw `k` in the k-th mask. A lane that rejects
/// draw k leaves its later candidates meaningless (the real draw k consumes more words);
/// the caller redraws that lane from draw k on.
///
/// The table is read with one unaligned 16-byte load per lane (x_i and x_{i+1} are
/// neighbours) and one unpack per vector rather than with gather instructions: on the
/// project's machine (an Ice Lake Xeon) two gathers per vector took about twice as long as
/// these loads (gathers are microcoded on CPUs patched against gather data sampling).
#[inline(always)]
pub fn ziggurat_first_k<const N: usize, const K: usize>(
    path: VerifiedPath,
    counters: &mut [u64; N],
    x_tab: &[f64; 257],
    z: &mut [[f64; N]; K],
) -> Option<[u32; K]> {
    #[cfg(target_arch = "x86_64")]
    {
        if has_ziggurat_kernel::<N>(path) {
            // The kernels are inlined into the path's entry point (their intrinsics compile
            // there, in the path's instruction set, with no call). AVX-512 takes its own
            // kernel for its own batches of 16, which decides the branch at compile time, so
            // the AVX2 entry (batches of 8) carries no AVX-512 instructions; other widths on
            // the AVX-512 path take the AVX2 kernel, which the AVX-512 entry can run.
            // SAFETY: a `VerifiedPath` of a path exists only where the CPU has it, and the
            // kernels take any N that is a multiple of their vector width (checked by
            // `has_ziggurat_kernel` and the guard below).
            return Some(unsafe {
                match path.0 {
                    SimdPath::Avx512 if N & 15 == 0 => {
                        first_attempt_avx512::<N, K>(counters, x_tab, z)
                    }
                    _ => first_attempt_avx2::<N, K>(counters, x_tab, z),
                }
            });
        }
    }
    let _ = (path, counters, x_tab, z);
    None
}

/// (x_i, x_{i+1}) of four layers `i`, each the low byte of a 64-bit lane of `i` (the
/// extracted lanes are truncated to bytes, so the caller need not mask them), as the vectors
/// (x, x_next), lane order: one unaligned 16-byte load at x_i per lane (the two edges of a
/// layer are neighbours in the table), ordered so that one unpack each puts x and x_next in
/// lane order.
///
/// # Safety
/// The CPU must have AVX2. Not a `#[target_feature]` function so that it can be
/// `#[inline(always)]`: its intrinsics compile inside the AVX2 or AVX-512 entry point it is
/// inlined into, with no call.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn layer_pairs_x4(
    x: &[f64; 257],
    i: std::arch::x86_64::__m256i,
) -> (std::arch::x86_64::__m256d, std::arch::x86_64::__m256d) {
    // SAFETY: called only inside a dispatch entry point of a path that has these
    // instructions (the caller's contract), whose code they are inlined into.
    unsafe {
        use std::arch::x86_64::*;
        let (q0, q1) = (_mm256_castsi256_si128(i), _mm256_extracti128_si256::<1>(i));
        let idx = [
            _mm_cvtsi128_si64(q0),
            _mm_extract_epi64::<1>(q0),
            _mm_cvtsi128_si64(q1),
            _mm_extract_epi64::<1>(q1),
        ];
        // SAFETY: the index is truncated to a byte, so x[l] and x[l + 1] are in the table.
        let load = |j: usize| _mm_loadu_pd(x.as_ptr().add(idx[j] as u8 as usize));
        // (pair 0 | pair 2) and (pair 1 | pair 3).
        let a = _mm256_insertf128_pd::<1>(_mm256_castpd128_pd256(load(0)), load(2));
        let b = _mm256_insertf128_pd::<1>(_mm256_castpd128_pd256(load(1)), load(3));
        (_mm256_unpacklo_pd(a, b), _mm256_unpackhi_pd(a, b))
    }
}

/// (x_i, x_{i+1}) of eight layers `i`, each the low byte of a 64-bit lane of `i`, as the
/// vectors (x, x_next), lane order. The indices are packed to bytes (a truncation, so the
/// caller need not mask them) and moved to one general register, from which each lane's
/// byte addresses one unaligned 16-byte load at x_i (the two edges of a layer are neighbours
/// in the table); the loads go into two vectors ordered so that one unpack each puts x and
/// x_next in lane order. Lane extracts, cross-lane permutes and index arithmetic would take
/// ports that the 512-bit work needs.
///
/// # Safety
/// The CPU must have AVX-512F/DQ. Not a `#[target_feature]` function so that it can be
/// `#[inline(always)]`: its intrinsics compile inside the AVX-512 entry point it is inlined
/// into, with no call.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn layer_pairs_x8(
    x: &[f64; 257],
    i: std::arch::x86_64::__m512i,
) -> (std::arch::x86_64::__m512d, std::arch::x86_64::__m512d) {
    // SAFETY: called only inside a dispatch entry point of a path that has these
    // instructions (the caller's contract), whose code they are inlined into.
    unsafe {
        use std::arch::x86_64::*;
        let bytes = _mm_cvtsi128_si64(_mm512_cvtepi64_epi8(i)) as u64;
        // SAFETY: the index is a byte, so x[l] and x[l + 1] are in the table.
        let load = |j: u32| _mm_loadu_pd(x.as_ptr().add((bytes >> (8 * j)) as u8 as usize));
        // (pair 0, pair 2 | pair 4, pair 6) and (pair 1, pair 3 | pair 5, pair 7).
        let half =
            |j: u32, k: u32| _mm256_insertf128_pd::<1>(_mm256_castpd128_pd256(load(j)), load(k));
        let a = _mm512_insertf64x4::<1>(_mm512_castpd256_pd512(half(0, 2)), half(4, 6));
        let b = _mm512_insertf64x4::<1>(_mm512_castpd256_pd512(half(1, 3)), half(5, 7));
        (_mm512_unpacklo_pd(a, b), _mm512_unpackhi_pd(a, b))
    }
}

/// [`ziggurat_first_k`] on AVX-512, eight lanes a vector (`N` a multiple of 8).
///
/// # Safety
/// The CPU must have AVX-512F/DQ. Not a `#[target_feature]` function so that it can be
/// `#[inline(always)]`: its intrinsics compile inside the AVX-512 entry point it is inlined
/// into, with no call.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn first_attempt_avx512<const N: usize, const K: usize>(
    counters: &mut [u64; N],
    x_tab: &[f64; 257],
    z: &mut [[f64; N]; K],
) -> [u32; K] {
    // SAFETY: called only inside a dispatch entry point of a path that has these
    // instructions (the caller's contract), whose code they are inlined into.
    unsafe {
        use std::arch::x86_64::*;
        let k = |x: u64| _mm512_set1_epi64(x as i64);
        let mut reject = [0; K];
        for v in 0..N / 8 {
            // SAFETY: lanes 8v..8v + 8 of N.
            let mut c = _mm512_loadu_si512(counters.as_ptr().add(8 * v).cast());
            for (zk, rk) in z.iter_mut().zip(&mut reject) {
                c = _mm512_add_epi64(c, k(GAMMA));
                let mut b = _mm512_xor_si512(c, _mm512_srli_epi64::<30>(c));
                b = _mm512_mullo_epi64(b, k(MIX1));
                b = _mm512_xor_si512(b, _mm512_srli_epi64::<27>(b));
                b = _mm512_mullo_epi64(b, k(MIX2));
                b = _mm512_xor_si512(b, _mm512_srli_epi64::<31>(b));
                let (lo, hi) = layer_pairs_x8(x_tab, b);
                let u = _mm512_sub_pd(
                    _mm512_castsi512_pd(_mm512_or_si512(_mm512_srli_epi64::<12>(b), k(1024 << 52))),
                    _mm512_set1_pd(3.0),
                );
                let x = _mm512_mul_pd(u, lo);
                // SAFETY: lanes 8v..8v + 8 of N.
                _mm512_storeu_pd(zk.as_mut_ptr().add(8 * v), x);
                *rk |= (_mm512_cmp_pd_mask::<_CMP_GE_OQ>(_mm512_abs_pd(x), hi) as u32) << (8 * v);
            }
            // SAFETY: lanes 8v..8v + 8 of N.
            _mm512_storeu_si512(counters.as_mut_ptr().add(8 * v).cast(), c);
        }
        reject
    }
}

/// [`ziggurat_first_k`] on AVX2, four lanes a vector (`N` a multiple of 4).
///
/// # Safety
/// The CPU must have AVX2. Not a `#[target_feature]` function so that it can be
/// `#[inline(always)]`: its intrinsics compile inside the AVX2 or AVX-512 entry point it is
/// inlined into, with no call.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn first_attempt_avx2<const N: usize, const K: usize>(
    counters: &mut [u64; N],
    x_tab: &[f64; 257],
    z: &mut [[f64; N]; K],
) -> [u32; K] {
    // SAFETY: called only inside a dispatch entry point of a path that has these
    // instructions (the caller's contract), whose code they are inlined into.
    unsafe {
        use std::arch::x86_64::*;
        let k = |x: u64| _mm256_set1_epi64x(x as i64);
        // a·m mod 2⁶⁴ from 32×32→64 products: lo·lo + ((hi·lo + lo·hi) << 32).
        let mul = |a: __m256i, m: u64| {
            let (m_lo, m_hi) = (k(m), k(m >> 32));
            let ll = _mm256_mul_epu32(a, m_lo);
            let hl = _mm256_mul_epu32(_mm256_srli_epi64::<32>(a), m_lo);
            let lh = _mm256_mul_epu32(a, m_hi);
            _mm256_add_epi64(ll, _mm256_slli_epi64::<32>(_mm256_add_epi64(hl, lh)))
        };
        let mut reject = [0; K];
        for v in 0..N / 4 {
            // SAFETY: lanes 4v..4v + 4 of N.
            let mut c = _mm256_loadu_si256(counters.as_ptr().add(4 * v).cast());
            for (zk, rk) in z.iter_mut().zip(&mut reject) {
                c = _mm256_add_epi64(c, k(GAMMA));
                let mut b = _mm256_xor_si256(c, _mm256_srli_epi64::<30>(c));
                b = mul(b, MIX1);
                b = _mm256_xor_si256(b, _mm256_srli_epi64::<27>(b));
                b = mul(b, MIX2);
                b = _mm256_xor_si256(b, _mm256_srli_epi64::<31>(b));
                let (lo, hi) = layer_pairs_x4(x_tab, b);
                let u = _mm256_sub_pd(
                    _mm256_castsi256_pd(_mm256_or_si256(_mm256_srli_epi64::<12>(b), k(1024 << 52))),
                    _mm256_set1_pd(3.0),
                );
                let x = _mm256_mul_pd(u, lo);
                // SAFETY: lanes 4v..4v + 4 of N.
                _mm256_storeu_pd(zk.as_mut_ptr().add(4 * v), x);
                let abs = _mm256_andnot_pd(_mm256_set1_pd(-0.0), x);
                *rk |= (_mm256_movemask_pd(_mm256_cmp_pd::<_CMP_GE_OQ>(abs, hi)) as u32) << (4 * v);
            }
            // SAFETY: lanes 4v..4v + 4 of N.
            _mm256_storeu_si256(counters.as_mut_ptr().add(4 * v).cast(), c);
        }
        reject
    }
}

// The two entry points live in modules of their own: rustc places each instantiation of a
// generic function in the code-generation unit of the module that defines it, so in one
// module every kernel's AVX-512 and AVX2 copies (the largest functions of the crate) would be
// optimised in one unit, one core after the other.
#[cfg(target_arch = "x86_64")]
mod avx512_entry {
    use super::Kernel;

    #[target_feature(enable = "avx512f,avx512dq,avx512vl")]
    pub(super) fn run_avx512<K: Kernel>(k: K) -> K::Output {
        k.run::<16>()
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2_entry {
    use super::Kernel;

    #[target_feature(enable = "avx2")]
    pub(super) fn run_avx2<K: Kernel>(k: K) -> K::Output {
        k.run::<8>()
    }
}

#[cfg(target_arch = "x86_64")]
use {avx2_entry::run_avx2, avx512_entry::run_avx512};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn env_values_are_checked() {
        assert_eq!(path_from_env(None).unwrap(), SimdPath::detect());
        assert_eq!(path_from_env(Some("sse2")).unwrap(), SimdPath::Sse2);
        let e = path_from_env(Some("avx9")).unwrap_err();
        assert_eq!(
            (e.variable.as_str(), e.value.as_str()),
            ("INSCOAST_SIMD", "avx9")
        );
        for p in SimdPath::ALL {
            assert_eq!(path_from_env(Some(p.name())).is_ok(), p.is_available());
        }
    }
}
