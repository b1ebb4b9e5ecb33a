//! FMU states (fmi2GetFMUstate) and their byte form (fmi2SerializeFMUstate): the one
//! envelope and checksum around a `Saved`.
//!
//! A [`Snapshot`] is a copy of the instance's `InstanceState`. The byte form is
//!
//! ```text
//! magic "INSCOAST-FMUSTATE-3" | body length u64 LE | CRC-32 of body u32 LE | body
//! body = postcard encoding of Saved
//! ```
//!
//! postcard is a compact binary serde format that writes every f64 as its 8 bytes, so a
//! state reads back bit for bit, NaN and infinities included. Decoding checks the length,
//! the checksum, that the body is read exactly to its end, and then everything
//! `Saved::into_state` checks (GUID, state, times against the model's sample count, every
//! value against the table), so a corrupted, truncated or foreign blob is refused with a
//! reason and never half-restored.

use std::sync::OnceLock;

use crate::Outcome;
use crate::saved::{InstanceState, Saved};

const MAGIC: &[u8] = b"INSCOAST-FMUSTATE-3";
const HEADER: usize = MAGIC.len() + 12;

/// A saved FMU state.
#[derive(Debug)]
pub struct Snapshot {
    state: InstanceState,
    bytes: OnceLock<Vec<u8>>,
}

impl Snapshot {
    pub(crate) fn new(state: InstanceState) -> Self {
        Self {
            state,
            bytes: OnceLock::new(),
        }
    }

    pub(crate) fn state(&self) -> &InstanceState {
        &self.state
    }

    /// The serialized form, computed once.
    pub fn bytes(&self) -> &[u8] {
        self.bytes.get_or_init(|| encode(&self.state))
    }
}

fn encode(core: &InstanceState) -> Vec<u8> {
    // Serializing plain data into a Vec cannot fail; an empty body would be refused on read.
    seal(&postcard::to_allocvec(&Saved::of(core)).unwrap_or_default())
}

/// Wraps `body` in the envelope (magic, length, checksum). For tools, such as the fuzzer,
/// that must reach the body decoder with bodies of their own.
pub fn seal(body: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(HEADER + body.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&(body.len() as u64).to_le_bytes());
    out.extend_from_slice(&crc32fast::hash(body).to_le_bytes());
    out.extend_from_slice(body);
    out
}

/// The body of a serialized state whose envelope is intact (for tools, as [`seal`]).
pub fn body(bytes: &[u8]) -> Option<&[u8]> {
    (bytes.len() >= HEADER && &bytes[..MAGIC.len()] == MAGIC).then(|| &bytes[HEADER..])
}

/// Reads a serialized FMU state back.
pub(crate) fn decode(bytes: &[u8]) -> Outcome<InstanceState> {
    if bytes.len() < HEADER || &bytes[..MAGIC.len()] != MAGIC {
        return Err("not an InsCoast FMU state (bad header)".into());
    }
    let mut len = [0u8; 8];
    len.copy_from_slice(&bytes[MAGIC.len()..MAGIC.len() + 8]);
    let mut sum = [0u8; 4];
    sum.copy_from_slice(&bytes[MAGIC.len() + 8..HEADER]);
    let body = &bytes[HEADER..];
    if u64::from_le_bytes(len) != body.len() as u64 {
        return Err(format!(
            "truncated or extended: the header announces {} body bytes, {} given",
            u64::from_le_bytes(len),
            body.len()
        ));
    }
    if crc32fast::hash(body) != u32::from_le_bytes(sum) {
        return Err("checksum mismatch: the state is corrupted".into());
    }
    // nalgebra's matrix deserializer multiplies the declared dimensions unchecked, which
    // panics in a build with overflow checks (found by fuzzing): a panic while decoding
    // untrusted bytes is a refusal like any other.
    let decoded = std::panic::catch_unwind(|| postcard::take_from_bytes::<Saved>(body))
        .map_err(|_| "malformed body: its matrix dimensions overflow".to_string())?;
    let (saved, rest) = decoded.map_err(|e| format!("malformed body: {e}"))?;
    if !rest.is_empty() {
        return Err(format!("{} unread bytes at the end", rest.len()));
    }
    saved.into_state()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::machine::State;
    use inscoast::sim::Simulation;

    fn stepped_core() -> InstanceState {
        let mut core = InstanceState::new();
        core.params.seed = 42;
        let mut sim = Simulation::new(&core.params).unwrap();
        sim.advance_to(0.5).unwrap();
        core.sim = Some(sim);
        core.state = State::StepComplete;
        core.time_s = 0.5;
        core
    }

    #[test]
    fn round_trip_is_exact() {
        let core = stepped_core();
        let bytes = encode(&core);
        let back = decode(&bytes).unwrap();
        assert_eq!(back.params, core.params);
        assert_eq!(back.state, State::StepComplete);
        assert_eq!(encode(&back), bytes);
    }

    #[test]
    fn non_finite_model_numbers_read_back_bit_for_bit() {
        let mut core = stepped_core();
        let sim = core.sim.as_mut().unwrap();
        let mut st = sim.save();
        st.truth_sample = [
            f64::NAN,
            f64::INFINITY,
            -0.0,
            f64::NEG_INFINITY,
            1e-310,
            1.0,
        ];
        sim.restore(&st).unwrap();
        let bytes = encode(&core);
        let back = decode(&bytes).unwrap();
        let got = back.sim.as_ref().unwrap().save().truth_sample;
        for (a, b) in got.iter().zip(&st.truth_sample) {
            assert_eq!(a.to_bits(), b.to_bits());
        }
        assert_eq!(encode(&back), bytes);
    }

    #[test]
    fn a_time_that_does_not_match_the_sample_count_is_refused() {
        for t in [0.51, 1e308, 0.0] {
            let mut core = stepped_core();
            core.time_s = t;
            let err = decode(&encode(&core)).unwrap_err();
            assert!(
                err.contains("does not match the model's 50 IMU samples"),
                "{err}"
            );
        }
    }

    #[test]
    fn the_fuzzers_finds_are_refused() {
        // Mode byte first, as the fuzz target reads it: odd means "seal the rest".
        let mut found = include_bytes!("../fuzz/regressions/matrix-dimensions-overflow").to_vec();
        // The body starts with the GUID (length byte, 38 characters): today's, so that the
        // decoder gets past it to the matrices however the table changes.
        assert_eq!((found[0] & 1, found[1]), (1, 38));
        found[2..40].copy_from_slice(model_description::guid().as_bytes());
        let err = decode(&seal(&found[1..])).unwrap_err();
        assert!(err.contains("malformed body"), "{err}");
    }

    #[test]
    fn every_truncation_and_every_single_bit_flip_is_refused() {
        let bytes = encode(&stepped_core());
        for n in 0..bytes.len() {
            assert!(decode(&bytes[..n]).is_err(), "truncated to {n}");
        }
        // Flipping any one bit breaks magic, length or checksum (CRC-32 detects every
        // single-bit error).
        for i in 0..bytes.len() {
            for bit in 0..8 {
                let mut b = bytes.clone();
                b[i] ^= 1 << bit;
                assert!(decode(&b).is_err(), "flip of bit {bit} at {i}");
            }
        }
    }

    #[test]
    fn a_consistent_but_invalid_body_is_refused_by_the_table() {
        let mut core = stepped_core();
        core.params.init_pos_sigma_m = -1.0;
        core.sim = None;
        core.state = State::Instantiated;
        let err = decode(&encode(&core)).unwrap_err();
        assert!(err.contains("init_pos_sigma_m"), "{err}");
    }
}
