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
//! | `avx512` | 8 | AVX-512F/DQ/VL |
//! | `avx2` | 4 | AVX2 |
//! | `sse2` | 4 (two pairs) | the baseline |
//!
//! **Same bits on every path.** A lane only ever sees IEEE-754 add, subtract, multiply,
//! divide, square root, compare and select, in the same order as the scalar code (they are
//! the same generic functions), and each of these is correctly rounded whatever the vector
//! width. Rust never contracts a multiply and an add into an FMA (LLVM fuses only where the
//! source asks for `mul_add`), no approximate instruction (`rcp`, `rsqrt`) is used, and
//! transcendental functions run lane by lane through the scalar libm. The one hand-written
//! kernel, the ziggurat's first attempt ([`ziggurat_first`]: SplitMix64 counters, table
//! gathers, one multiply and a compare), uses only integer operations and those exact float
//! operations, on AVX2 and AVX-512 for the batch's lane count; elsewhere the generic lane
//! loop runs. A batch learns its path from the [`dispatch`] it is built in
//! ([`VerifiedPath::current`]). Run i therefore
//! yields the same bits alone, in four lanes or in eight, and a campaign's statistics — taken
//! in run order — are the same on every path (a test compares them).
//!
//! `INSCOAST_SIMD=sse2|avx2|avx512` forces a path (read once per process); asking for one
//! the CPU lacks is an error, not a silent fallback.

use crate::earth::LaneF64;
use model_description::ValueError;
use simba::simd::AutoSimd;
use std::cell::Cell;
use std::sync::OnceLock;

/// The lane type of a batch of `N` runs: an array the compiler keeps in vector registers.
pub type Lanes<const N: usize> = AutoSimd<[f64; N]>;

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

/// An instruction-set path for batched runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum SimdPath {
    /// SSE2, 4 lanes (two registers): the x86-64 baseline.
    Sse2,
    /// AVX2, 4 lanes.
    Avx2,
    /// AVX-512F/DQ/VL, 8 lanes.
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
            SimdPath::Avx512 => 8,
            SimdPath::Sse2 | SimdPath::Avx2 => 4,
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
        Lanes<N>: LaneArray<N>;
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

/// The ziggurat's first attempt in all lanes at once with the path's integer multiplies and
/// gathers, where the path has them for `N` lanes (`None` otherwise: the caller runs its
/// lane loop). Lane `l`: advance `counters[l]` by γ, mix it into 64 bits b, layer
/// i = b & 255, uniform u = float(2 + (b >> 12)·2⁻⁵¹) − 3, candidate `z[l]` = u·x_i, and bit
/// `l` of the result set where |z| ≥ x_{i+1} (the lane must be drawn again). Integer ops
/// and one IEEE multiply, subtract and compare per lane: the same bits as the lane loop in
/// [`crate::rng::standard_normals`].
#[inline(always)]
pub fn ziggurat_first<const N: usize>(
    path: VerifiedPath,
    counters: &mut [u64; N],
    tab: &[f64; 257],
    z: &mut [f64; N],
) -> Option<u32> {
    let mut z3 = [[0.0; N]; 1];
    let r = ziggurat_first_k::<N, 1>(path, counters, tab, &mut z3)?;
    *z = z3[0];
    Some(r[0])
}

/// Whether [`ziggurat_first`] has a vector kernel for `N` lanes on `path`.
#[inline(always)]
pub fn has_ziggurat_kernel<const N: usize>(path: VerifiedPath) -> bool {
    cfg!(target_arch = "x86_64")
        && ((N == 8 && path.0 == SimdPath::Avx512) || (N == 4 && path.0 == SimdPath::Avx2))
}

/// `K` successive first attempts per lane (draws `k = 0..K` of each lane's stream, counters
/// advanced by K·γ), as [`ziggurat_first`] K times but with the constants loaded once: the
/// candidates in `z[k]`, the reject bits of draw `k` in the k-th mask. A lane that rejects
/// draw k leaves its later candidates meaningless (the real draw k consumes more words);
/// the caller redraws that lane from draw k on.
#[inline(always)]
pub fn ziggurat_first_k<const N: usize, const K: usize>(
    path: VerifiedPath,
    counters: &mut [u64; N],
    tab: &[f64; 257],
    z: &mut [[f64; N]; K],
) -> Option<[u32; K]> {
    #[cfg(target_arch = "x86_64")]
    {
        if N == 8 && path.0 == SimdPath::Avx512 {
            let c: &mut [u64; 8] = counters.as_mut_slice().try_into().ok()?;
            // SAFETY: N == 8, so `[[f64; N]; K]` is `[[f64; 8]; K]`; a `VerifiedPath` of
            // Avx512 exists only where the CPU has it.
            return Some(unsafe {
                first_attempt_x8::<K>(c, tab, &mut *(z as *mut [[f64; N]; K]).cast())
            });
        }
        if N == 4 && path.0 == SimdPath::Avx2 {
            let c: &mut [u64; 4] = counters.as_mut_slice().try_into().ok()?;
            // SAFETY: N == 4, so `[[f64; N]; K]` is `[[f64; 4]; K]`; a `VerifiedPath` of
            // Avx2 exists only where the CPU has it.
            return Some(unsafe {
                first_attempt_x4::<K>(c, tab, &mut *(z as *mut [[f64; N]; K]).cast())
            });
        }
    }
    let _ = (path, counters, tab, z);
    None
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq")]
#[inline]
fn first_attempt_x8<const K: usize>(
    counters: &mut [u64; 8],
    tab: &[f64; 257],
    z: &mut [[f64; 8]; K],
) -> [u32; K] {
    use std::arch::x86_64::*;
    let k = |x: u64| _mm512_set1_epi64(x as i64);
    // SAFETY: 8 u64 in.
    let mut c = unsafe { _mm512_loadu_si512(counters.as_ptr().cast()) };
    let mut reject = [0; K];
    for (zk, rk) in z.iter_mut().zip(&mut reject) {
        c = _mm512_add_epi64(c, k(GAMMA));
        let mut b = _mm512_xor_si512(c, _mm512_srli_epi64::<30>(c));
        b = _mm512_mullo_epi64(b, k(MIX1));
        b = _mm512_xor_si512(b, _mm512_srli_epi64::<27>(b));
        b = _mm512_mullo_epi64(b, k(MIX2));
        b = _mm512_xor_si512(b, _mm512_srli_epi64::<31>(b));
        let i = _mm512_and_si512(b, k(0xff));
        // SAFETY: i ≤ 255, so i and i + 1 index the 257-entry table (x_{i+1} read from the
        // table shifted by one).
        let lo = unsafe { _mm512_i64gather_pd::<8>(i, tab.as_ptr()) };
        let hi = unsafe { _mm512_i64gather_pd::<8>(i, tab.as_ptr().add(1)) };
        let u = _mm512_sub_pd(
            _mm512_castsi512_pd(_mm512_or_si512(_mm512_srli_epi64::<12>(b), k(1024 << 52))),
            _mm512_set1_pd(3.0),
        );
        let x = _mm512_mul_pd(u, lo);
        // SAFETY: 8 f64 out.
        unsafe { _mm512_storeu_pd(zk.as_mut_ptr(), x) };
        *rk = _mm512_cmp_pd_mask::<_CMP_GE_OQ>(_mm512_abs_pd(x), hi) as u32;
    }
    // SAFETY: 8 u64 out.
    unsafe { _mm512_storeu_si512(counters.as_mut_ptr().cast(), c) };
    reject
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
fn first_attempt_x4<const K: usize>(
    counters: &mut [u64; 4],
    tab: &[f64; 257],
    z: &mut [[f64; 4]; K],
) -> [u32; K] {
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
    // SAFETY: 4 u64 in.
    let mut c = unsafe { _mm256_loadu_si256(counters.as_ptr().cast()) };
    let mut reject = [0; K];
    for (zk, rk) in z.iter_mut().zip(&mut reject) {
        c = _mm256_add_epi64(c, k(GAMMA));
        let mut b = _mm256_xor_si256(c, _mm256_srli_epi64::<30>(c));
        b = mul(b, MIX1);
        b = _mm256_xor_si256(b, _mm256_srli_epi64::<27>(b));
        b = mul(b, MIX2);
        b = _mm256_xor_si256(b, _mm256_srli_epi64::<31>(b));
        let i = _mm256_and_si256(b, k(0xff));
        // SAFETY: i ≤ 255, so i and i + 1 index the 257-entry table (x_{i+1} read from the
        // table shifted by one).
        let lo = unsafe { _mm256_i64gather_pd::<8>(tab.as_ptr(), i) };
        let hi = unsafe { _mm256_i64gather_pd::<8>(tab.as_ptr().add(1), i) };
        let u = _mm256_sub_pd(
            _mm256_castsi256_pd(_mm256_or_si256(_mm256_srli_epi64::<12>(b), k(1024 << 52))),
            _mm256_set1_pd(3.0),
        );
        let x = _mm256_mul_pd(u, lo);
        // SAFETY: 4 f64 out.
        unsafe { _mm256_storeu_pd(zk.as_mut_ptr(), x) };
        let abs = _mm256_andnot_pd(_mm256_set1_pd(-0.0), x);
        *rk = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_GE_OQ>(abs, hi)) as u32;
    }
    // SAFETY: 4 u64 out.
    unsafe { _mm256_storeu_si256(counters.as_mut_ptr().cast(), c) };
    reject
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl")]
fn run_avx512<K: Kernel>(k: K) -> K::Output {
    k.run::<8>()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn run_avx2<K: Kernel>(k: K) -> K::Output {
    k.run::<4>()
}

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
