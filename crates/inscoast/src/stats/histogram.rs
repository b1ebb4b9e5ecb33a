//! The log-binned histogram of the campaign's percentile bands: bins that merge exactly.

use serde::{Deserialize, Serialize};

/// Log-binned histogram of non-negative magnitudes (m), for percentile bands that merge
/// exactly: bins are 1/32 of an octave (relative width 1.6–3.1 %) from 2⁻¹⁶ m (15 µm) to
/// 2¹⁶ m (65 km), with an underflow bin (which also holds zeros) and an overflow bin.
/// The bin of a value comes from its floating-point exponent and top mantissa bits, so it is
/// exact and cheap.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct LogHistogram {
    /// Count per bin: underflow (index 0), the interior bins, overflow (last).
    pub counts: Vec<u64>,
}

const OCT_LO: i32 = -16;
const OCT_HI: i32 = 16;
const SUB_BITS: u32 = 5;
const SUB: usize = 1 << SUB_BITS;
/// Interior bins plus underflow (index 0) and overflow (last).
pub(crate) const N_BINS: usize = (OCT_HI - OCT_LO) as usize * SUB + 2;

impl Default for LogHistogram {
    fn default() -> Self {
        Self {
            counts: vec![0; N_BINS],
        }
    }
}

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
        self.counts[Self::bin(x)] += 1;
    }

    /// Number of values counted.
    pub fn total(&self) -> u64 {
        self.counts.iter().sum()
    }

    /// Adds the counts of `o`: exact, so merging in any order gives the same histogram.
    pub fn merge(&mut self, o: &LogHistogram) {
        for (a, b) in self.counts.iter_mut().zip(&o.counts) {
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
        for (i, &c) in self.counts.iter().enumerate() {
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
}
