//! Deterministic random streams keyed by (seed, run index, source), and the one place where
//! standard normal draws are made.
//!
//! Each source draws from its own SplitMix64 stream (Steele, Lea & Flood 2014; the same
//! generator as `rand_xoshiro::SplitMix64`, bit for bit). SplitMix64 is counter-based: its
//! state after n draws is key + n·γ, and each output is a bijective mix of that counter, so a
//! stream is fully described by one u64 and can be saved and restored exactly. The key of a
//! stream is a hash of (seed, run index, source). A run's numbers therefore depend neither on
//! the thread that runs it nor on how it is stepped, and switching a source off leaves every
//! other source's draws unchanged. SplitMix64 was chosen over ChaCha8 for speed (about 3×
//! fewer instructions per normal draw, measured with callgrind); it passes BigCrush, ample
//! for Monte Carlo.
//!
//! **Gaussian draws** are `rand_distr`'s `StandardNormal` (Doornik's ZIGNOR ziggurat, 256
//! layers, its layer table read out of `rand_distr` itself), with one difference: the wedge
//! test's density and the tail's logarithms come from [`crate::math`], so that a draw is the
//! same bits on every CPU (`rand_distr` calls the system's libm). The two consume the same
//! words and agree on every draw of the tests here except a few beyond R = 3.65 in the
//! tail, whose ln(U)/R differs in its last bits; a wedge decision could differ only where
//! the comparison falls within exp's last bit.
//!
//! [`LaneStreams`] draws for N runs at once: the ziggurat's first attempt (one u64 per lane,
//! a table look-up, a multiply and a compare; accepted 98.5 % of the time) runs in all
//! lanes together; a lane that rejects rewinds its counter by one step and draws the whole
//! number again with the scalar ziggurat, so every lane yields exactly the draw a lone run
//! ([`Streams`]) makes from the same stream.
//!
//! # The change-of-measure seam
//! Every standard normal of every source, for one run or for N lanes, is made by
//! [`standard_normals`] (called by [`Streams::normal`], [`Streams::normal3`],
//! [`LaneStreams::normals`] and [`LaneStreams::normals3`]) before any σ scales it. A [`Tilt`]
//! installed with [`Streams::set_tilt`] sees each of those draws, in consumption order per
//! source, and may replace it (importance sampling adds a mean shift there and accumulates
//! what its likelihood ratio needs); a batch of runs carries each run's tilt into its lane.
//! With no tilt the seam is one never-taken branch per call and the draws are the plain
//! streams' bits.

use crate::math;
use crate::simd::{LaneArray, LaneCount, Lanes, SupportedLanes, VerifiedPath};
use crate::source::{N_SOURCES, Source};
use nalgebra::Vector3;
use rand::{Rng, RngCore};
use rand_distr::{Open01, StandardNormal};
use serde::{Deserialize, Serialize};
use std::sync::OnceLock;

/// SplitMix64's counter increment γ (the golden ratio in 64 bits).
const GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// SplitMix64 finaliser.
#[inline(always)]
fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The key (initial counter) of `source`'s stream in run `run_index` under `seed`.
pub fn stream_key(seed: u64, run_index: u64, source: Source) -> u64 {
    let h = |z: u64| mix64(z.wrapping_add(GAMMA));
    h(h(h(seed) ^ run_index.wrapping_mul(0xD1B5_4A32_D192_ED03)) ^ source.index() as u64)
}

/// One SplitMix64 stream: its counter is its whole state (serde form `{"x": counter}`, as
/// `rand_xoshiro`'s).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct SplitMix64 {
    x: u64,
}

impl SplitMix64 {
    /// The stream whose counter starts at `key`.
    pub fn from_key(key: u64) -> Self {
        Self { x: key }
    }
}

impl RngCore for SplitMix64 {
    #[inline]
    fn next_u32(&mut self) -> u32 {
        // rand_xoshiro's 32-bit output: a different finaliser (Stafford's Mix4).
        self.x = self.x.wrapping_add(GAMMA);
        let mut z = self.x;
        z = (z ^ (z >> 33)).wrapping_mul(0x62A9_D9ED_7997_05F5);
        z = (z ^ (z >> 28)).wrapping_mul(0xCB24_D0A5_C88C_35B3);
        (z >> 32) as u32
    }

    #[inline]
    fn next_u64(&mut self) -> u64 {
        self.x = self.x.wrapping_add(GAMMA);
        mix64(self.x)
    }

    fn fill_bytes(&mut self, dest: &mut [u8]) {
        rand::rand_core::impls::fill_bytes_via_next(self, dest);
    }
}

/// The ziggurat's layer edges x_i (i = 0..=256), read out of `rand_distr` itself so that the
/// fast path can never drift from it: a draw whose first u64 selects layer i with uniform
/// u = 2⁻¹⁰ returns exactly u·x_i (a power-of-two scaling), accepted at once for i < 255 and
/// after one wedge test with the largest uniform for i = 255. Built once, by [`zig_tables`].
fn ziggurat_x() -> [f64; 257] {
    /// Returns the queued words, then the largest u64.
    struct Scripted(Vec<u64>);
    impl RngCore for Scripted {
        fn next_u32(&mut self) -> u32 {
            self.next_u64() as u32
        }
        fn next_u64(&mut self) -> u64 {
            self.0.pop().unwrap_or(u64::MAX)
        }
        fn fill_bytes(&mut self, dest: &mut [u8]) {
            rand::rand_core::impls::fill_bytes_via_next(self, dest);
        }
    }
    // Mantissa m with 2·(1 + m/2⁵²) − 3 = 2⁻¹⁰.
    let m: u64 = (1 << 51) + (1 << 41);
    let mut x = [0.0; 257];
    for (i, xi) in x.iter_mut().enumerate().take(256) {
        let z: f64 = Scripted(vec![(m << 12) | i as u64]).sample(StandardNormal);
        *xi = z * 1024.0;
    }
    // The top layer's upper edge is the mode.
    x[256] = 0.0;
    x
}

/// The ziggurat's layer edges and densities (x_i and x_{i+1}, neighbours, are what the vector
/// kernels load in one 16-byte read).
#[derive(Debug)]
struct ZigTables {
    x: [f64; 257],
    /// The density at the layer edges, exp(−x_i²/2), for the wedge test.
    f: [f64; 257],
    /// Per layer, linear bounds of the density that settle most wedge tests without `exp`.
    squeeze: [Squeeze; 256],
}

/// Linear bounds of φ(t) = exp(−t²/2) over one layer's wedge, t ∈ [x_{i+1}, x_i]: the chord
/// through the layer's corners and the tangent at the layer's middle. Where φ is convex
/// (t ≥ 1) the chord lies above it and the tangent below; where it is concave (t ≤ 1), the
/// other way round. A wedge point (t, y) is accepted when y < φ(t): below the lower bound it
/// is accepted, above the upper bound rejected, each with a relative margin of 1e-12 (the
/// bounds' own rounding and `exp`'s are below 1e-15), so the decision is always the exact
/// test's; only points between the bounds, a few percent, need `exp`. This matters because
/// `libm`'s exp is a long dependency chain with a division, and the branch on its result
/// mispredicts.
#[derive(Debug, Clone, Copy)]
struct Squeeze {
    /// The lower bound, then the upper, each as the line y₀ + slope·(t − t₀).
    lower: Line,
    upper: Line,
}

/// The line y₀ + slope·(t − t₀).
#[derive(Debug, Clone, Copy)]
struct Line {
    t0: f64,
    y0: f64,
    slope: f64,
}

impl Line {
    #[inline(always)]
    fn at(&self, t: f64) -> f64 {
        self.y0 + self.slope * (t - self.t0)
    }
}

impl Squeeze {
    const MARGIN: f64 = 1e-12;

    /// Bounds that never decide: the layer holding the inflection t = 1 and the tail's base
    /// layer take the exact test.
    const NEVER: Squeeze = Squeeze {
        lower: Line {
            t0: 0.0,
            y0: f64::NEG_INFINITY,
            slope: 0.0,
        },
        upper: Line {
            t0: 0.0,
            y0: f64::INFINITY,
            slope: 0.0,
        },
    };

    /// The bounds over the layer between `x_lo` and `x_hi`, whose density values there are
    /// `f_lo` = φ(x_hi) and `f_hi` = φ(x_lo) (the table's).
    fn of_layer(x_hi: f64, x_lo: f64, f_lo: f64, f_hi: f64) -> Self {
        let mid = 0.5 * (x_hi + x_lo);
        let f_mid = math::exp(-mid * mid / 2.0);
        let chord = Line {
            t0: x_lo,
            y0: f_hi,
            slope: (f_lo - f_hi) / (x_hi - x_lo),
        };
        let tangent = Line {
            t0: mid,
            y0: f_mid,
            slope: -mid * f_mid,
        };
        if x_lo >= 1.0 {
            // Convex.
            Self {
                lower: tangent,
                upper: chord,
            }
        } else if x_hi <= 1.0 {
            // Concave.
            Self {
                lower: chord,
                upper: tangent,
            }
        } else {
            Self::NEVER
        }
    }

    /// `Some(accepted)` where the bounds decide the wedge test of (t, y), `None` where only
    /// `exp` can. Which line bounds which side is settled per layer in the table, so that
    /// the test has no branch on the layer's curvature.
    #[inline]
    fn decide(&self, t: f64, y: f64) -> Option<bool> {
        if y < self.lower.at(t) * (1.0 - Self::MARGIN) {
            Some(true)
        } else if y > self.upper.at(t) * (1.0 + Self::MARGIN) {
            Some(false)
        } else {
            None
        }
    }
}

fn zig_tables() -> &'static ZigTables {
    static T: OnceLock<ZigTables> = OnceLock::new();
    T.get_or_init(|| {
        let x = ziggurat_x();
        let f = x.map(|xi| math::exp(-xi * xi / 2.0));
        ZigTables {
            x,
            f,
            squeeze: std::array::from_fn(|i| {
                if i == 0 {
                    Squeeze::NEVER
                } else {
                    Squeeze::of_layer(x[i], x[i + 1], f[i], f[i + 1])
                }
            }),
        }
    })
}

/// The ziggurat's first attempt from one word: the layer i (low 8 bits), the uniform u on
/// [−1, 1) (top 52 bits) and the candidate x = u·x_i, accepted when |x| < x_{i+1}.
#[inline(always)]
fn first_attempt(bits: u64, x_tab: &[f64; 257]) -> (usize, f64, f64) {
    let i = (bits & 0xff) as usize;
    // A float in [2, 4) from the top 52 bits, minus 3: uniform on [−1, 1).
    let u = f64::from_bits((bits >> 12) | (1024 << 52)) - 3.0;
    (i, u, u * x_tab[i])
}

/// One standard normal draw from `rng`: Doornik's ZIGNOR exactly as `rand_distr`'s
/// `StandardNormal` makes it (the same words consumed, the same arithmetic), with its
/// density and its tail's logarithms from [`math`] rather than the system's libm, whose
/// bits depend on the CPU. A first attempt is accepted 98.5 % of the time; the rest go
/// through the wedge test or, from the base layer, Marsaglia's tail method.
fn zignor<R: Rng>(rng: &mut R, tabs: &ZigTables) -> f64 {
    let (x_tab, f_tab) = (&tabs.x, &tabs.f);
    // The tail starts at R = x₁.
    let r = x_tab[1];
    loop {
        let (i, u, x) = first_attempt(rng.next_u64(), x_tab);
        if x.abs() < x_tab[i + 1] {
            return x;
        }
        if i == 0 {
            let (mut tx, mut ty) = (1.0f64, 0.0f64);
            while -2.0 * ty < tx * tx {
                let a: f64 = rng.sample(Open01);
                let b: f64 = rng.sample(Open01);
                tx = math::log(a) / r;
                ty = math::log(b);
            }
            return if u < 0.0 { tx - r } else { r - tx };
        }
        let y = f_tab[i + 1] + (f_tab[i] - f_tab[i + 1]) * rng.random::<f64>();
        let accepted = match tabs.squeeze[i].decide(x.abs(), y) {
            Some(a) => a,
            None => y < math::exp(-x * x / 2.0),
        };
        if accepted {
            return x;
        }
    }
}

/// The ziggurat's 257 layer edges x_0 > x_1 = R > … > x_256 = 0: the table the vector
/// kernel [`crate::simd::ziggurat_first_k`] reads (for benches of the kernel alone).
pub fn ziggurat_edges() -> &'static [f64; 257] {
    &zig_tables().x
}

/// `N` standard normal draws, lane `l` from the stream whose counter is `counters[l]`; the
/// counters advance. Lane `l` is exactly the scalar ziggurat (`rand_distr`'s
/// `StandardNormal`, see the module header) sampled from a SplitMix64 with that counter,
/// whatever `N` is and whichever lanes reject. Inside [`crate::simd::dispatch`] the first
/// attempt takes the path's vector instructions.
///
/// This is the seam: every standard normal the model uses is made here (see the module
/// header).
#[inline(always)]
pub fn standard_normals<const N: usize>(source: Source, counters: &mut [u64; N]) -> [f64; N] {
    standard_normals_on(VerifiedPath::current(), zig_tables(), source, counters)
}

/// [`standard_normals`] with the path and the table looked up once by the caller.
#[inline(always)]
fn standard_normals_on<const N: usize>(
    path: VerifiedPath,
    tabs: &ZigTables,
    _source: Source,
    counters: &mut [u64; N],
) -> [f64; N] {
    let mut z = [0.0; N];
    let x_tab = &tabs.x;
    let reject = match crate::simd::ziggurat_first(path, counters, &tabs.x, &mut z) {
        Some(r) => r,
        None => {
            let mut reject = [false; N];
            for l in 0..N {
                counters[l] = counters[l].wrapping_add(GAMMA);
                let (i, _, x) = first_attempt(mix64(counters[l]), x_tab);
                z[l] = x;
                reject[l] = x.abs() >= x_tab[i + 1];
            }
            if !reject.iter().any(|&r| r) {
                return z;
            }
            (0..N).fold(0, |m, l| m | (reject[l] as u32) << l)
        }
    };
    if reject != 0 {
        for l in 0..N {
            if reject >> l & 1 != 0 {
                let mut r = SplitMix64::from_key(counters[l].wrapping_sub(GAMMA));
                z[l] = zignor(&mut r, tabs);
                counters[l] = r.x;
            }
        }
    }
    z
}

/// Three successive standard normal draws per lane (`[draw][lane]`), the same bits as three
/// calls of [`standard_normals_on`]: the path's kernel makes the three first attempts with
/// its constants loaded once; a lane that rejects draw k is rewound to the counter before
/// that draw and draws k and its successors again with the scalar ziggurat, in stream order.
#[inline(always)]
fn standard_normals3_on<const N: usize>(
    path: VerifiedPath,
    tabs: &ZigTables,
    source: Source,
    counters: &mut [u64; N],
) -> [[f64; N]; 3] {
    let mut z = [[0.0; N]; 3];
    let Some(reject) = crate::simd::ziggurat_first_k::<N, 3>(path, counters, &tabs.x, &mut z)
    else {
        return std::array::from_fn(|_| standard_normals_on(path, tabs, source, counters));
    };
    let any = reject[0] | reject[1] | reject[2];
    if any == 0 {
        return z;
    }
    // The redraws index lanes at run time: done on a copy, so that the common return above
    // can keep the candidates in registers.
    let mut fixed = z;
    let mut left = any;
    while left != 0 {
        let l = left.trailing_zeros() as usize;
        left &= left - 1;
        let k = (0..3).find(|&k| reject[k] >> l & 1 != 0).unwrap_or(0);
        // The kernel advanced every counter by 3γ; draw k started k·γ after the start.
        let key = counters[l].wrapping_sub(GAMMA.wrapping_mul(3 - k as u64));
        let mut r = SplitMix64::from_key(key);
        for zk in &mut fixed[k..] {
            zk[l] = zignor(&mut r, tabs);
        }
        counters[l] = r.x;
    }
    fixed
}

/// A change of measure at the seam where standard normals are made (see the module header).
pub trait Tilt: Send + Sync + std::fmt::Debug {
    /// The value source `source` consumes in place of its standard normal draw `z`.
    fn draw(&mut self, source: Source, z: f64) -> f64;
    /// A boxed copy (streams are cloned with their tilt).
    fn clone_box(&self) -> Box<dyn Tilt>;
    /// For recovering the concrete tilt after a run.
    fn into_any(self: Box<Self>) -> Box<dyn std::any::Any>;
}

/// The optional tilt of a [`Streams`]. It is not part of a stream's state: it is neither
/// serialised nor compared (saved and restored runs are plain-measure runs).
#[derive(Debug, Default)]
struct TiltSlot(Option<Box<dyn Tilt>>);

impl Clone for TiltSlot {
    fn clone(&self) -> Self {
        Self(self.0.as_ref().map(|t| t.clone_box()))
    }
}

impl PartialEq for TiltSlot {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl Eq for TiltSlot {}

/// One random stream per source for one run. Its serde form is its complete state.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Streams {
    rngs: Vec<SplitMix64>,
    #[serde(skip)]
    tilt: TiltSlot,
}

impl Streams {
    /// The streams of run `run_index` under campaign `seed`: each source's stream is a pure
    /// function of both, so runs are reproducible in any order and on any thread.
    pub fn new(seed: u64, run_index: u64) -> Self {
        let rngs = Source::ALL
            .iter()
            .map(|&s| SplitMix64::from_key(stream_key(seed, run_index, s)))
            .collect();
        Self {
            rngs,
            tilt: TiltSlot(None),
        }
    }

    /// Installs a change of measure on every draw from now on (see the module header).
    pub fn set_tilt(&mut self, tilt: Box<dyn Tilt>) {
        self.tilt = TiltSlot(Some(tilt));
    }

    /// Removes and returns the installed tilt.
    pub fn take_tilt(&mut self) -> Option<Box<dyn Tilt>> {
        self.tilt.0.take()
    }

    /// Whether the state has one stream per source (checked after deserialising).
    pub fn is_well_formed(&self) -> bool {
        self.rngs.len() == N_SOURCES
    }

    /// A standard normal draw from `source`'s stream.
    #[inline(always)]
    pub fn normal(&mut self, source: Source) -> f64 {
        let x = &mut self.rngs[source.index()].x;
        let z = standard_normals_on(
            VerifiedPath::BASELINE,
            zig_tables(),
            source,
            std::array::from_mut(x),
        )[0];
        match &mut self.tilt.0 {
            None => z,
            Some(t) => t.draw(source, z),
        }
    }

    /// Three successive standard normal draws from `source`'s stream.
    #[inline]
    pub fn normal3(&mut self, source: Source) -> Vector3<f64> {
        Vector3::new(
            self.normal(source),
            self.normal(source),
            self.normal(source),
        )
    }

    /// The counter of `source`'s stream.
    pub fn counter(&self, source: Source) -> u64 {
        self.rngs[source.index()].x
    }
}

/// Three successive standard normal draws per lane from a source's streams, as a vector of
/// lanes: how the per-sample code, written once for one run and for N, asks for noise.
pub trait Normals3<T> {
    /// The next three standard normal draws of `source`'s stream, one per lane.
    fn normals3(&mut self, source: Source) -> Vector3<T>;
}

impl Normals3<f64> for Streams {
    #[inline(always)]
    fn normals3(&mut self, source: Source) -> Vector3<f64> {
        self.normal3(source)
    }
}

impl<const N: usize> Normals3<Lanes<N>> for LaneStreams<N>
where
    LaneCount<N>: SupportedLanes<N>,
{
    #[inline(always)]
    fn normals3(&mut self, source: Source) -> Vector3<Lanes<N>> {
        if !crate::simd::has_ziggurat_kernel::<N>(self.path) {
            // The lane loop, draw by draw (the baseline compiles this best).
            let x = self.normals(source);
            let y = self.normals(source);
            let z = self.normals(source);
            return Vector3::new(
                Lanes::<N>::from_array(x),
                Lanes::<N>::from_array(y),
                Lanes::<N>::from_array(z),
            );
        }
        let [mut x, mut y, mut z] = standard_normals3_on(
            self.path,
            self.tabs,
            source,
            &mut self.counters[source.index()],
        );
        if self.tilted {
            // Each lane's tilt sees its draws in consumption order: x, y, z.
            for w in [&mut x, &mut y, &mut z] {
                for (wl, t) in w.iter_mut().zip(&mut self.tilts) {
                    if let Some(t) = &mut t.0 {
                        *wl = t.draw(source, *wl);
                    }
                }
            }
        }
        Vector3::new(
            Lanes::<N>::from_array(x),
            Lanes::<N>::from_array(y),
            Lanes::<N>::from_array(z),
        )
    }
}

/// The streams of `N` runs, source by source, laid out so that one source's `N` counters
/// sit together and advance in the lanes of one vector.
#[derive(Debug, Clone)]
pub struct LaneStreams<const N: usize> {
    counters: [[u64; N]; N_SOURCES],
    /// Each lane's run's tilt, if any run had one (see the module header).
    tilts: [TiltSlot; N],
    tilted: bool,
    /// The path the batch was built on and the ziggurat table, looked up once.
    path: VerifiedPath,
    tabs: &'static ZigTables,
}

/// Streams are equal when their counters are (tilts and the path do not change the draws).
impl<const N: usize> PartialEq for LaneStreams<N> {
    fn eq(&self, o: &Self) -> bool {
        self.counters == o.counters
    }
}

impl<const N: usize> Eq for LaneStreams<N> {}

impl<const N: usize> LaneStreams<N> {
    /// Lane `l` continues `streams[l]`.
    pub fn from_runs(streams: &[Streams; N]) -> Self {
        let tilts: [TiltSlot; N] = std::array::from_fn(|l| streams[l].tilt.clone());
        Self {
            counters: std::array::from_fn(|s| {
                let src = Source::ALL[s];
                std::array::from_fn(|l| streams[l].counter(src))
            }),
            tilted: tilts.iter().any(|t| t.0.is_some()),
            tilts,
            path: VerifiedPath::current(),
            tabs: zig_tables(),
        }
    }

    /// One standard normal draw per lane from `source`'s streams, through each lane's tilt.
    #[inline(always)]
    pub fn normals(&mut self, source: Source) -> [f64; N] {
        let mut z = standard_normals_on(
            self.path,
            self.tabs,
            source,
            &mut self.counters[source.index()],
        );
        if self.tilted {
            for (zl, t) in z.iter_mut().zip(&mut self.tilts) {
                if let Some(t) = &mut t.0 {
                    *zl = t.draw(source, *zl);
                }
            }
        }
        z
    }

    /// Removes and returns lane `lane`'s tilt.
    pub fn take_tilt(&mut self, lane: usize) -> Option<Box<dyn Tilt>> {
        self.tilts[lane].0.take()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn streams_are_independent_of_each_other_and_restorable() {
        let mut a = Streams::new(7, 3);
        let mut b = Streams::new(7, 3);
        // Drawing from one source does not move another.
        for _ in 0..10 {
            a.normal(Source::GyroWhite);
        }
        assert_eq!(a.normal(Source::AccelWhite), b.normal(Source::AccelWhite));
        let saved = serde_json::to_string(&a).unwrap();
        let x = a.normal3(Source::GyroWhite);
        let mut c: Streams = serde_json::from_str(&saved).unwrap();
        assert!(c.is_well_formed());
        assert_eq!(c.normal3(Source::GyroWhite), x);
        assert_ne!(
            Streams::new(7, 4).normal(Source::GyroWhite),
            Streams::new(7, 3).normal(Source::GyroWhite)
        );
    }

    #[test]
    fn stream_keys_are_distinct() {
        let mut keys: Vec<u64> = (0..100)
            .flat_map(|run| Source::ALL.iter().map(move |&s| stream_key(1, run, s)))
            .collect();
        keys.sort_unstable();
        keys.dedup();
        assert_eq!(keys.len(), 100 * N_SOURCES);
    }

    #[test]
    fn generator_is_rand_xoshiro_splitmix64_and_serialises_alike() {
        for key in [0, 1, 0xDEAD_BEEF, u64::MAX] {
            let mut ours = SplitMix64::from_key(key);
            let mut theirs = rand_xoshiro::SplitMix64::from_seed(key.to_le_bytes());
            for _ in 0..100 {
                assert_eq!(ours.next_u64(), theirs.next_u64());
                assert_eq!(ours.next_u32(), theirs.next_u32());
            }
            assert_eq!(
                serde_json::to_string(&ours).unwrap(),
                serde_json::to_string(&theirs).unwrap()
            );
        }
    }

    /// The share of first attempts the ziggurat rejects (the README's 1.49 %): from the
    /// table (a layer is picked with probability 1/256 and rejects where |u| ≥ x_{i+1}/x_i),
    /// and counted on 2²⁰ words, within 5σ of the binomial count (α ≈ 6·10⁻⁷; σ ≈ 124
    /// words, while a compare against the wrong edge, x_i or x_{i+2}, moves the count by
    /// thousands: power ≈ 1 against it).
    #[test]
    fn first_attempts_reject_one_and_a_half_percent() {
        let x = &zig_tables().x;
        let p = (0..256).map(|i| 1.0 - x[i + 1] / x[i]).sum::<f64>() / 256.0;
        assert!((p - 0.0149).abs() < 0.0001, "{p}");
        let n = 1u32 << 20;
        let mut r = SplitMix64::from_key(3);
        let rejected = (0..n)
            .filter(|_| {
                let (i, _, z) = first_attempt(r.next_u64(), x);
                z.abs() >= x[i + 1]
            })
            .count() as f64;
        let sigma = (n as f64 * p * (1.0 - p)).sqrt();
        assert!(
            (rejected - n as f64 * p).abs() < 5.0 * sigma,
            "{rejected} of {n}"
        );
    }

    #[test]
    fn table_is_the_ziggurat() {
        let x = &zig_tables().x;
        // Doornik's 256-layer table: x₁ = R = 3.654152885361009, x₂₅₆ = 0, decreasing.
        assert_eq!(x[1], 3.654_152_885_361_009);
        assert!(x.windows(2).all(|w| w[0] > w[1]));
    }

    /// The squeeze never decides a wedge test otherwise than `exp` does: every layer, points
    /// spread over the wedge and points crowding the curve within a few ulps on either side
    /// (where the bounds must defer). It also settles most tests, or it would not pay.
    #[test]
    fn the_squeeze_decides_as_the_exact_wedge_test() {
        let tabs = zig_tables();
        let mut rng = SplitMix64::from_key(99);
        let (mut total, mut spread_decided) = (0u64, 0u64);
        for i in 1..256 {
            let (x_hi, x_lo) = (tabs.x[i], tabs.x[i + 1]);
            for _ in 0..4000 {
                let t = x_lo + (x_hi - x_lo) * rng.random::<f64>();
                let e = math::exp(-t * t / 2.0);
                let spread = tabs.f[i + 1] + (tabs.f[i] - tabs.f[i + 1]) * rng.random::<f64>();
                let ulps = rng.random_range(-8i64..=8);
                let near = f64::from_bits((e.to_bits() as i64 + ulps) as u64);
                for (k, y) in [spread, near, e].into_iter().enumerate() {
                    total += 1;
                    if let Some(a) = tabs.squeeze[i].decide(t, y) {
                        spread_decided += (k == 0) as u64;
                        assert_eq!(a, y < e, "layer {i}, t = {t}, y = {y}, exp = {e}");
                    }
                }
            }
        }
        // A third of the points sit on the curve and a third within 8 ulps of it, where the
        // bounds must defer; of the third spread over the wedges, 99 % are settled here.
        assert!(
            spread_decided as f64 > 0.95 * (total / 3) as f64,
            "{spread_decided} of {total}"
        );
    }

    /// `ours` is `rand_distr`'s draw `want`: the same bits, but in the tail (|z| > R), whose
    /// value is ln(U)/R computed with the system's libm by `rand_distr` and with
    /// [`math::log`] by us, within 4 ulps. Returns whether it was a tail draw.
    fn same_draw(ours: f64, want: f64) -> bool {
        let tail = want.abs() > 3.654_152_885_361_009;
        if tail {
            let ulps = (ours.to_bits() as i64 - want.to_bits() as i64).unsigned_abs();
            assert!(ulps <= 4, "tail draw {ours} against {want}");
        } else {
            assert_eq!(ours.to_bits(), want.to_bits());
        }
        tail
    }

    /// Every lane of the batched draw equals `rand_distr` on its own stream (see
    /// [`same_draw`]), consuming the same words, for all lane counts the engine uses, over
    /// enough draws that every layer, the wedges and the tail are exercised (1.5 % of
    /// draws leave the fast path, and 1.7 % of those, from the base layer, take the tail).
    #[test]
    fn batched_normals_are_rand_distrs_draws() {
        fn check<const N: usize>(draws: usize) {
            let keys: [u64; N] =
                std::array::from_fn(|l| stream_key(5, l as u64, Source::GyroWhite));
            let mut counters = keys;
            let mut refs = keys.map(|k| rand_xoshiro::SplitMix64::from_seed(k.to_le_bytes()));
            let mut tail = 0;
            for _ in 0..draws {
                let z = standard_normals(Source::GyroWhite, &mut counters);
                for l in 0..N {
                    let want: f64 = refs[l].sample(StandardNormal);
                    tail += same_draw(z[l], want) as u32;
                }
            }
            assert!(tail > 0, "the tail branch was not reached");
        }
        /// Three successive draws per lane at once, as the IMU error model asks for them.
        fn check3<const N: usize>(draws: usize) {
            let keys: [u64; N] =
                std::array::from_fn(|l| stream_key(6, l as u64, Source::AccelWhite));
            let mut counters = keys;
            let mut refs = keys.map(SplitMix64::from_key);
            let (mut tail, mut redrawn_later) = (0, 0);
            for _ in 0..draws {
                let z = standard_normals3_on(
                    VerifiedPath::current(),
                    zig_tables(),
                    Source::AccelWhite,
                    &mut counters,
                );
                for l in 0..N {
                    for (k, zk) in z.iter().enumerate() {
                        let before = refs[l].x;
                        let want: f64 = refs[l].sample(StandardNormal);
                        tail += same_draw(zk[l], want) as u32;
                        // More than one word consumed: the first attempt was rejected.
                        redrawn_later += (k > 0 && refs[l].x.wrapping_sub(before) != GAMMA) as u32;
                    }
                    assert_eq!(counters[l], refs[l].x, "lane {l} counter");
                }
            }
            assert!(tail > 0, "the tail branch was not reached");
            assert!(
                redrawn_later > 0,
                "no rejection after the first draw of three"
            );
        }
        check::<1>(200_000);
        check::<4>(100_000);
        check::<8>(50_000);
        check3::<4>(50_000);
        check3::<8>(30_000);
        // And with each path's vector instructions (the lane count the path uses).
        struct Check;
        impl crate::simd::Kernel for Check {
            type Output = ();
            fn run<const N: usize>(self)
            where
                LaneCount<N>: SupportedLanes<N>,
            {
                check::<N>(50_000);
                check::<4>(50_000);
                check::<8>(50_000);
                check3::<N>(50_000);
            }
        }
        for p in crate::simd::SimdPath::ALL {
            if p.is_available() {
                crate::simd::dispatch(p, Check);
            }
        }
    }
}
