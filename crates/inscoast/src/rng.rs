//! Deterministic random streams keyed by (seed, run index, source).
//!
//! Each source draws from its own ChaCha8 stream: the key comes from (seed, run index), the
//! ChaCha stream id is the source's index. A run's numbers therefore depend neither on the
//! thread that runs it nor on how it is stepped, and switching a source off leaves every
//! other source's draws unchanged. The state of a stream is its word position, which is all
//! that needs saving (ChaCha is seekable).

use crate::source::{N_SOURCES, Source};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

/// SplitMix64 finaliser: spreads (seed, run) over the 256-bit key.
fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The 256-bit ChaCha key of run `run_index` under `seed`.
pub fn run_key(seed: u64, run_index: u64) -> [u8; 32] {
    let mut key = [0u8; 32];
    let mut x = splitmix64(seed) ^ splitmix64(run_index.wrapping_add(0x5851_F42D_4C95_7F2D));
    for chunk in key.chunks_exact_mut(8) {
        x = splitmix64(x);
        chunk.copy_from_slice(&x.to_le_bytes());
    }
    key
}

/// One random stream per source for one run.
#[derive(Debug, Clone)]
pub struct Streams {
    key: [u8; 32],
    rngs: Vec<ChaCha8Rng>,
}

/// Saved position of every stream of a run (the key is re-derived from seed and run).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct StreamsState {
    pub key: [u8; 32],
    pub word_pos: Vec<u128>,
}

impl Streams {
    pub fn new(seed: u64, run_index: u64) -> Self {
        let key = run_key(seed, run_index);
        let rngs = (0..N_SOURCES)
            .map(|i| {
                let mut r = ChaCha8Rng::from_seed(key);
                r.set_stream(i as u64);
                r
            })
            .collect();
        Self { key, rngs }
    }

    /// A standard normal draw from `source`'s stream.
    #[inline]
    pub fn normal(&mut self, source: Source) -> f64 {
        self.rngs[source.index()].sample(StandardNormal)
    }

    /// Three independent standard normal draws from `source`'s stream.
    #[inline]
    pub fn normal3(&mut self, source: Source) -> Vector3<f64> {
        let r = &mut self.rngs[source.index()];
        Vector3::new(
            r.sample(StandardNormal),
            r.sample(StandardNormal),
            r.sample(StandardNormal),
        )
    }

    pub fn state(&self) -> StreamsState {
        StreamsState {
            key: self.key,
            word_pos: self.rngs.iter().map(|r| r.get_word_pos()).collect(),
        }
    }

    /// Restores a saved state; `None` if it does not have one position per source.
    pub fn from_state(state: &StreamsState) -> Option<Self> {
        if state.word_pos.len() != N_SOURCES {
            return None;
        }
        let rngs = state
            .word_pos
            .iter()
            .enumerate()
            .map(|(i, &pos)| {
                let mut r = ChaCha8Rng::from_seed(state.key);
                r.set_stream(i as u64);
                r.set_word_pos(pos);
                r
            })
            .collect();
        Some(Self {
            key: state.key,
            rngs,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_independent_of_each_other_and_restorable() {
        let mut a = Streams::new(7, 3);
        let mut b = Streams::new(7, 3);
        // Drawing from one source does not move another.
        for _ in 0..10 {
            a.normal(Source::GyroWhite);
        }
        assert_eq!(a.normal(Source::AccelWhite), b.normal(Source::AccelWhite));
        let saved = a.state();
        let x = a.normal3(Source::GyroWhite);
        let mut c = Streams::from_state(&saved).unwrap();
        assert_eq!(c.normal3(Source::GyroWhite), x);
        assert_ne!(Streams::new(7, 4).normal(Source::GyroWhite), Streams::new(7, 3).normal(Source::GyroWhite));
    }
}
