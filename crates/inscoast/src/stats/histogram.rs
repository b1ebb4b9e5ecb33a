//! The log-binned histogram of the campaign's percentile bands: bins that merge exactly.

use serde::{Deserialize, Serialize};

/// Log-binned histogram of non-negative magnitudes (m), for percentile bands that merge
/// exactly: bins are 1/32 of an octave (relative width 1.6–3.1 %) from 2⁻¹⁶ m (15 µm) to
/// 2¹⁶ m (65 km), with an underflow bin (which also holds zeros) and an overflow bin.
/// The bin of a value comes from its floating-point exponent and top mantissa bits, so it is
/// exact and cheap.
///
/// Only the span of bins from the lowest to the highest one counted is stored: a campaign
/// keeps two histograms per output time, and at one time the runs' errors fill a few
/// octaves, so the span is a few hundred bytes where all 1026 bins would take 8 KB, whose
/// zeroing and cache misses would dominate the per-output work of a campaign.
/// Equality and the serialised form see only the counts, not the span held.
#[derive(Debug, Clone, Default)]
pub struct LogHistogram {
    /// Bin index of `counts[0]`.
    first: usize,
    /// Counts of bins `first..first + counts.len()`; every other bin is zero.
    counts: Vec<u64>,
}

const OCT_LO: i32 = -16;
const OCT_HI: i32 = 16;
const SUB_BITS: u32 = 5;
const SUB: usize = 1 << SUB_BITS;
/// Interior bins plus underflow (index 0) and overflow (last).
pub(crate) const N_BINS: usize = (OCT_HI - OCT_LO) as usize * SUB + 2;

/// Serialised form: the counts from bin `first` on (`first` defaults to 0, so a dense list
/// of every bin's count reads too).
#[derive(Serialize, Deserialize)]
struct Stored {
    #[serde(default)]
    first: usize,
    counts: Vec<u64>,
}

impl Serialize for LogHistogram {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let (first, counts) = self.trimmed();
        Stored {
            first,
            counts: counts.to_vec(),
        }
        .serialize(s)
    }
}

impl<'de> Deserialize<'de> for LogHistogram {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let Stored { first, counts } = Stored::deserialize(d)?;
        if first
            .checked_add(counts.len())
            .is_none_or(|end| end > N_BINS)
        {
            return Err(serde::de::Error::custom(format!(
                "histogram bins {first}..{first}+{} must lie within 0..{N_BINS}",
                counts.len()
            )));
        }
        Ok(Self { first, counts })
    }
}

impl PartialEq for LogHistogram {
    fn eq(&self, o: &Self) -> bool {
        self.trimmed() == o.trimmed()
    }
}

impl Eq for LogHistogram {}

impl LogHistogram {
    /// Bin index of `x` (m): 0 below 2⁻¹⁶ (and for zero, negatives or NaN), last above 2¹⁶.
    #[inline]
    pub fn bin(x: f64) -> usize {
        if x.is_nan() || x < f64::powi(2.0, OCT_LO) {
            return 0;
        }
        if x >= f64::powi(2.0, OCT_HI) {
            return N_BINS - 1;
        }
        let bits = x.to_bits();
        let exp = ((bits >> 52) & 0x7ff) as i32 - 1023;
        let sub = ((bits >> (52 - SUB_BITS)) & (SUB as u64 - 1)) as usize;
        1 + (exp - OCT_LO) as usize * SUB + sub
    }

    /// The held span without its zero ends: (first bin, counts).
    fn trimmed(&self) -> (usize, &[u64]) {
        let lo = self.counts.iter().position(|&c| c != 0);
        let hi = self.counts.iter().rposition(|&c| c != 0);
        match (lo, hi) {
            (Some(lo), Some(hi)) => (self.first + lo, &self.counts[lo..=hi]),
            _ => (0, &[]),
        }
    }

    /// Makes the held span cover bins `lo..hi` (`lo < hi`).
    #[inline]
    fn cover(&mut self, lo: usize, hi: usize) {
        if self.counts.is_empty() || lo < self.first || hi > self.first + self.counts.len() {
            self.widen(lo, hi);
        }
    }

    /// The span widened to cover bins `lo..hi`, with half an octave of slack on either side
    /// so that a spreading distribution moves it only now and then.
    #[cold]
    fn widen(&mut self, lo: usize, hi: usize) {
        const SLACK: usize = SUB / 2;
        if self.counts.is_empty() {
            self.first = lo;
        }
        let lo = lo.min(self.first).saturating_sub(SLACK);
        let hi = (hi.max(self.first + self.counts.len()) + SLACK).min(N_BINS);
        let mut counts = vec![0; hi - lo];
        let at = self.first - lo;
        counts[at..at + self.counts.len()].copy_from_slice(&self.counts);
        self.first = lo;
        self.counts = counts;
    }

    /// Counts one value in each of `bins` (bin indices from [`LogHistogram::bin`]), with at
    /// most one move of the held span.
    #[inline]
    pub fn add_all(&mut self, bins: &[u16]) {
        let (Some(&lo), Some(&hi)) = (bins.iter().min(), bins.iter().max()) else {
            return;
        };
        let (lo, hi) = (lo as usize, hi as usize + 1);
        self.cover(lo, hi);
        let held = &mut self.counts[lo - self.first..hi - self.first];
        for &b in bins {
            held[b as usize - lo] += 1;
        }
    }

    /// Counts one value in bin `i` (< the number of bins).
    #[inline]
    pub fn add(&mut self, i: usize) {
        self.cover(i, i + 1);
        self.counts[i - self.first] += 1;
    }

    /// Count of bin `i` (0 outside the bins).
    pub fn count(&self, i: usize) -> u64 {
        i.checked_sub(self.first)
            .and_then(|k| self.counts.get(k))
            .copied()
            .unwrap_or(0)
    }

    /// Lower and upper edge (m) of interior bin `i` (1..N_BINS−1).
    pub fn edges(i: usize) -> (f64, f64) {
        let k = i - 1;
        let octave = f64::powi(2.0, OCT_LO + (k / SUB) as i32);
        let sub = (k % SUB) as f64;
        (
            octave * (1.0 + sub / SUB as f64),
            octave * (1.0 + (sub + 1.0) / SUB as f64),
        )
    }

    /// Counts one magnitude `x` (m).
    #[inline]
    pub fn push(&mut self, x: f64) {
        self.add(Self::bin(x));
    }

    /// Number of values counted.
    pub fn total(&self) -> u64 {
        self.counts.iter().sum()
    }

    /// Adds the counts of `o`: exact, so merging in any order gives the same histogram.
    pub fn merge(&mut self, o: &LogHistogram) {
        let (first, counts) = o.trimmed();
        if counts.is_empty() {
            return;
        }
        self.cover(first, first + counts.len());
        let at = first - self.first;
        for (a, b) in self.counts[at..].iter_mut().zip(counts) {
            *a += b;
        }
    }

    /// The `p`-quantile (0 ≤ p ≤ 1): linear interpolation inside the bin where the
    /// cumulative count reaches p·n, clamped to the exact `min`/`max` of the values. Its
    /// error is below the bin's relative width (≤ 3.1 %).
    pub fn quantile(&self, p: f64, min: f64, max: f64) -> f64 {
        let n = self.total();
        if n == 0 || min.partial_cmp(&max).is_none_or(|o| o.is_gt()) {
            return f64::NAN;
        }
        let target = p.clamp(0.0, 1.0) * n as f64;
        let mut below = 0u64;
        for (i, &c) in (self.first..).zip(&self.counts) {
            if c == 0 {
                continue;
            }
            if (below + c) as f64 >= target {
                let (lo, hi) = if i == 0 {
                    (min, min)
                } else if i == N_BINS - 1 {
                    (max, max)
                } else {
                    let (lo, hi) = Self::edges(i);
                    (lo.max(min), hi.min(max))
                };
                let frac = ((target - below as f64) / c as f64).clamp(0.0, 1.0);
                return (lo + (hi - lo) * frac).clamp(min, max);
            }
            below += c;
        }
        max
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_bins_are_ordered_and_quantiles_close() {
        let mut last = 0;
        let mut x = 1e-6;
        while x < 1e6 {
            let b = LogHistogram::bin(x);
            assert!(b >= last, "bins must not decrease: {x}");
            if b > 0 && b < N_BINS - 1 {
                let (lo, hi) = LogHistogram::edges(b);
                assert!(lo <= x && x < hi, "{x} not in [{lo}, {hi})");
            }
            last = b;
            x *= 1.001;
        }
        assert_eq!(LogHistogram::bin(0.0), 0);
        assert_eq!(LogHistogram::bin(f64::NAN), 0);
        assert_eq!(LogHistogram::bin(1e9), N_BINS - 1);
        // Quantiles of 1..=1000 against the exact order statistics.
        let mut h = LogHistogram::default();
        (1..=1000).for_each(|i| h.push(i as f64));
        for (p, exact) in [(0.05, 50.0), (0.5, 500.0), (0.95, 950.0)] {
            let q = h.quantile(p, 1.0, 1000.0);
            assert!((q - exact).abs() / exact < 0.031, "p = {p}: {q} vs {exact}");
        }
    }

    /// The stored span is invisible: values counted in any order, and histograms merged in
    /// any order, give every bin the count a dense array of all bins gives it, compare equal
    /// and serialise to the same text; a dense list of all bins (no `first`) reads as the
    /// same histogram, and a span beyond the last bin is refused.
    #[test]
    fn the_stored_span_changes_no_count() {
        let mut z = 0x9e37_79b9_7f4a_7c15u64;
        let mut xs = Vec::new();
        for _ in 0..5000 {
            z = z
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            // Magnitudes from 1e-7 to 1e7 m (under- and overflow bins included).
            xs.push(crate::math::pow(
                10.0,
                (z >> 11) as f64 / (1u64 << 53) as f64 * 14.0 - 7.0,
            ));
        }
        xs.extend([0.0, f64::NAN, 1e9]);
        let mut dense = vec![0u64; N_BINS];
        for &x in &xs {
            dense[LogHistogram::bin(x)] += 1;
        }
        let counts = |h: &LogHistogram| (0..N_BINS).map(|i| h.count(i)).collect::<Vec<_>>();
        let of = |v: &[f64]| {
            let mut h = LogHistogram::default();
            for &x in v {
                h.push(x);
            }
            h
        };
        let forward = of(&xs);
        let mut sorted = xs.clone();
        sorted.sort_by(|a, b| b.total_cmp(a));
        let backward = of(&sorted);
        let mut merged = of(&xs[2500..]);
        merged.merge(&of(&xs[..1000]));
        merged.merge(&LogHistogram::default());
        merged.merge(&of(&xs[1000..2500]));
        for h in [&forward, &backward, &merged] {
            assert_eq!(counts(h), dense);
            assert_eq!(h, &forward);
            assert_eq!(h.total(), xs.len() as u64);
        }
        let text = serde_json::to_string(&backward).unwrap();
        assert_eq!(text, serde_json::to_string(&merged).unwrap());
        let back: LogHistogram = serde_json::from_str(&text).unwrap();
        assert_eq!(counts(&back), dense);
        let old = format!("{{\"counts\":{}}}", serde_json::to_string(&dense).unwrap());
        assert_eq!(serde_json::from_str::<LogHistogram>(&old).unwrap(), forward);
        let bad = format!(
            "{{\"first\":1,\"counts\":{}}}",
            serde_json::to_string(&dense).unwrap()
        );
        let err = serde_json::from_str::<LogHistogram>(&bad)
            .unwrap_err()
            .to_string();
        assert!(err.contains("must lie within"), "{err}");
        // A histogram narrower than another is not equal to it.
        let mut fewer = of(&xs[1..]);
        assert_ne!(fewer, forward);
        fewer.push(xs[0]);
        assert_eq!(fewer, forward);
    }
}
