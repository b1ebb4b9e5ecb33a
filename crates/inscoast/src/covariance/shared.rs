//! The process-wide memo of companion propagations, so that instances built from the same
//! configuration and driven along the same truth compute each step once.
//!
//! A companion state is named by its *lineage*: a number given to the bits of a starting
//! state ([`root`]), and to the state one exact operation (its kind, step and truth points,
//! all as bits) makes of a named state ([`insert`]). Keys are exact, not hashes of the
//! state, so a hit returns the very bits the instance would have computed: sharing changes
//! no result, only who pays for it. The memo holds at most [`MAX_BYTES`] of states; once
//! full, new states are computed by each instance and not shared (memory stays bounded).

use rustc_hash::FxHashMap;
use std::sync::{Arc, Mutex, MutexGuard, OnceLock};

use super::Persistent;

/// The name of one shared companion state.
pub(super) type Lineage = u64;

/// An operation on a companion as bits: kind, step (s) and two truth points.
pub(super) type StepKey = [u64; 28];

/// Upper bound on the memory the memo holds (bytes): 64 MiB, about 30 000 states of the
/// study's 15-state companion (8 h of coast on the 1 s grid).
pub const MAX_BYTES: usize = 64 << 20;

#[derive(Default)]
struct Memo {
    // Fx rather than SipHash: a key is 29 words hashed at every step of every instance, and
    // the keys are the FMU user's own truth, not adversarial input.
    roots: FxHashMap<Vec<u64>, Lineage>,
    steps: FxHashMap<(Lineage, StepKey), (Lineage, Arc<Persistent>)>,
    next: Lineage,
    bytes: usize,
}

fn memo() -> MutexGuard<'static, Memo> {
    static MEMO: OnceLock<Mutex<Memo>> = OnceLock::new();
    // A panic elsewhere while the lock was held leaves consistent maps (every update is a
    // single insert), so a poisoned lock is still usable.
    MEMO.get_or_init(Mutex::default)
        .lock()
        .unwrap_or_else(|e| e.into_inner())
}

fn state_bytes(s: &Persistent) -> usize {
    std::mem::size_of::<Persistent>() + 8 * (s.p.len() + s.mean.len())
}

/// The lineage of a starting state given by its bits; `None` when the memo is full.
pub(super) fn root(bits: Vec<u64>) -> Option<Lineage> {
    let mut m = memo();
    if let Some(&id) = m.roots.get(&bits) {
        return Some(id);
    }
    let size = 8 * bits.len() + 64;
    if m.bytes + size > MAX_BYTES {
        return None;
    }
    m.next += 1;
    let id = m.next;
    m.bytes += size;
    m.roots.insert(bits, id);
    Some(id)
}

/// The state operation `key` makes of state `from`, if some instance has computed it.
pub(super) fn lookup(from: Lineage, key: &StepKey) -> Option<(Lineage, Arc<Persistent>)> {
    memo().steps.get(&(from, *key)).cloned()
}

/// Records that `key` makes `state` of `from`; the new state's lineage, or `None` when the
/// memo is full. Two instances that computed the same step race harmlessly: both hold the
/// same bits, and the first one's name is kept.
pub(super) fn insert(from: Lineage, key: StepKey, state: &Persistent) -> Option<Lineage> {
    let mut m = memo();
    if let Some((id, _)) = m.steps.get(&(from, key)) {
        return Some(*id);
    }
    let size = state_bytes(state) + std::mem::size_of::<(Lineage, StepKey)>() + 64;
    if m.bytes + size > MAX_BYTES {
        return None;
    }
    m.next += 1;
    let id = m.next;
    m.bytes += size;
    m.steps.insert((from, key), (id, Arc::new(state.clone())));
    Some(id)
}

/// Bytes the memo holds now (for tests of its bound).
pub fn held_bytes() -> usize {
    memo().bytes
}
