//! Random fmi2 call sequences against the packaged FMU: all 34 functions, in any state,
//! with valid and invalid arguments (unknown value references, NULL arrays, NaN and ±inf,
//! h ≤ 0, inconsistent communication points, states freed or from the other instance,
//! truncated and bit-flipped blobs, blobs of the other instance). Every status is checked
//! against the standard's state machine, kept here independently of the FMU's own table
//! (FMI 2.0 section 4.2.4): a call outside its allowed states answers fmi2Error; fmi2Fatal,
//! fmi2Warning, fmi2Discard and fmi2Pending never come; after fmi2Error the instance is
//! in Error until fmi2Reset or fmi2SetFMUstate; a value read with fmi2OK is finite. Each
//! sequence runs twice on fresh instances and must give the same statuses and bits.
//!
//! `INSCOAST_RANDOM_SEQUENCES` sets the number of sequences (default 3000; the README
//! reports a long run).

use std::ffi::CString;
use std::ptr::{null, null_mut};

use crate::common::*;
use fmi::fmi2::binding;
use model_description::{Kind, VARIABLES};
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum S {
    Instantiated,
    Init,
    StepComplete,
    Terminated,
    Error,
}

use S::*;

/// Where each call is allowed, after the standard (only the states this FMU can reach).
fn allowed(f: usize, s: S) -> bool {
    match f {
        // SetDebugLogging, Reset, Set/Serialize/DeSerialize FMUstate, FreeFMUstate: any.
        2 | 9 | 19 | 20 | 21 | 22 | 23 => true,
        5 | 6 => s == Instantiated,
        7 => s == Init,
        8 => s == StepComplete,
        // Get* values and directional derivatives: not before initialization.
        10..=13 | 24 => s != Instantiated,
        // Set* values, input derivatives.
        14..=17 | 25 => matches!(s, Instantiated | Init | StepComplete),
        18 => s != Error,
        26 => matches!(s, StepComplete | Terminated | Error),
        27 => s == StepComplete,
        28 => false,
        29..=33 => matches!(s, StepComplete | Terminated),
        _ => true,
    }
}

/// Calls that are refused whatever the state (unsupported by this FMU).
fn always_refused(f: usize) -> bool {
    matches!(f, 24 | 25 | 26 | 28 | 31 | 33)
}

struct Side {
    raw: Raw,
    state: S,
    /// startTime set, and the end of the last step (where the next must start).
    start: f64,
    time: f64,
    /// Live FMU states with the state they were taken in, and freed ones (never used
    /// again by us except to check they are refused).
    states: Vec<(binding::fmi2FMUstate, S)>,
    freed: Vec<binding::fmi2FMUstate>,
    /// Serialized states with the state machine state they hold.
    blobs: Vec<(Vec<u8>, S)>,
}

impl Side {
    /// Freed state `i` as a pointer to pass: the allocator may since have given its address
    /// to a live state of this instance (which the FMU would then rightly accept), so such an
    /// alias is replaced by a pointer no state ever has. Keeps the sequence independent of
    /// address reuse, hence repeatable.
    fn stale(&self, i: usize) -> binding::fmi2FMUstate {
        let p = self.freed[i];
        if self.states.iter().any(|&(s, _)| s == p) {
            std::ptr::dangling_mut()
        } else {
            p
        }
    }
}

fn vrs_of(rng: &mut SmallRng, kind: Kind) -> Vec<u32> {
    let n = rng.random_range(0..5);
    (0..n)
        .map(|_| {
            if rng.random_bool(0.85) {
                let rows: Vec<_> = VARIABLES.iter().filter(|v| v.kind == kind).collect();
                rows[rng.random_range(0..rows.len())].value_reference
            } else {
                rng.random_range(0..100_000)
            }
        })
        .collect()
}

fn real(rng: &mut SmallRng) -> f64 {
    match rng.random_range(0..10) {
        0 => f64::NAN,
        1 => f64::INFINITY,
        2 => -f64::INFINITY,
        3 => 1e300,
        4 => -1e-300,
        _ => rng.random_range(-100.0..100.0),
    }
}

/// One call of function `f` on `a` (with `b` the other instance); returns the status
/// and the bits of anything read, for the determinism check.
fn call(
    rng: &mut SmallRng,
    f: usize,
    a: &mut Side,
    b: &mut Side,
    trace: &mut Vec<u64>,
) -> binding::fmi2Status {
    let lib = &a.raw.lib;
    let c = a.raw.c;
    // SAFETY: every pointer passed points to live memory of the stated length or is NULL
    // where the test means NULL; states passed are ours (live, freed or the other
    // instance's), which the FMU must tell apart without dereferencing the foreign ones.
    unsafe {
        match f {
            2 => {
                let cats = [c"logEvents", c"logAll", c"nonsense"];
                let n = rng.random_range(0..3);
                let ptrs: Vec<_> = (0..n)
                    .map(|_| cats[rng.random_range(0..3)].as_ptr())
                    .collect();
                let p = if n > 0 && rng.random_bool(0.1) {
                    null()
                } else {
                    ptrs.as_ptr()
                };
                lib.fmi2SetDebugLogging(c, rng.random_range(0..2), n, p)
            }
            5 => {
                let start = if rng.random_bool(0.8) { 0.0 } else { real(rng) };
                let st = lib.fmi2SetupExperiment(
                    c,
                    0,
                    0.0,
                    start,
                    rng.random_range(0..2),
                    rng.random_range(0.0..100.0),
                );
                if st == OK {
                    a.start = start;
                }
                st
            }
            6 => lib.fmi2EnterInitializationMode(c),
            7 => lib.fmi2ExitInitializationMode(c),
            8 => lib.fmi2Terminate(c),
            9 => lib.fmi2Reset(c),
            10..=12 => {
                let kind = [Kind::Real, Kind::Integer, Kind::Boolean][f - 10];
                let vrs = vrs_of(rng, kind);
                let null_values = !vrs.is_empty() && rng.random_bool(0.05);
                let mut reals = vec![0.0; vrs.len()];
                let mut ints = vec![0; vrs.len()];
                let s = match kind {
                    Kind::Real => lib.fmi2GetReal(
                        c,
                        vrs.as_ptr(),
                        vrs.len(),
                        if null_values {
                            null_mut()
                        } else {
                            reals.as_mut_ptr()
                        },
                    ),
                    Kind::Integer => {
                        lib.fmi2GetInteger(c, vrs.as_ptr(), vrs.len(), ints.as_mut_ptr())
                    }
                    Kind::Boolean => {
                        lib.fmi2GetBoolean(c, vrs.as_ptr(), vrs.len(), ints.as_mut_ptr())
                    }
                };
                if s == OK {
                    assert!(
                        reals.iter().all(|x| x.is_finite()),
                        "non-finite value read with fmi2OK: {reals:?}"
                    );
                    trace.extend(reals.iter().map(|x| x.to_bits()));
                    trace.extend(ints.iter().map(|&i| i as u64));
                }
                s
            }
            13 => {
                let vrs = vrs_of(rng, Kind::Real);
                let mut out = vec![null(); vrs.len()];
                lib.fmi2GetString(c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr())
            }
            14 => {
                let vrs = vrs_of(rng, Kind::Real);
                let vals: Vec<f64> = vrs.iter().map(|_| real(rng)).collect();
                lib.fmi2SetReal(c, vrs.as_ptr(), vrs.len(), vals.as_ptr())
            }
            15 => {
                let vrs = vrs_of(rng, Kind::Integer);
                let vals: Vec<i32> = vrs.iter().map(|_| rng.random_range(-2..3)).collect();
                lib.fmi2SetInteger(c, vrs.as_ptr(), vrs.len(), vals.as_ptr())
            }
            16 => {
                let vrs = vrs_of(rng, Kind::Boolean);
                let vals: Vec<i32> = vrs.iter().map(|_| rng.random_range(-1..3)).collect();
                lib.fmi2SetBoolean(c, vrs.as_ptr(), vrs.len(), vals.as_ptr())
            }
            17 => {
                let vrs = vrs_of(rng, Kind::Real);
                let text = c"x";
                let vals: Vec<_> = vrs.iter().map(|_| text.as_ptr()).collect();
                lib.fmi2SetString(c, vrs.as_ptr(), vrs.len(), vals.as_ptr())
            }
            18 => {
                let reuse = !a.states.is_empty() && rng.random_bool(0.3);
                let mut s = if reuse { a.states[0].0 } else { null_mut() };
                let st = lib.fmi2GetFMUstate(c, &mut s);
                if st == OK {
                    if reuse {
                        a.states[0].1 = a.state;
                    } else {
                        a.states.push((s, a.state));
                    }
                }
                st
            }
            19 | 21 | 22 => {
                // A live state of ours, a freed one, or one of the other instance.
                let (s, saved): (_, Option<S>) = match rng.random_range(0..4) {
                    0 if !a.freed.is_empty() => (a.stale(0), None),
                    1 if !b.states.is_empty() => (b.states[0].0, None),
                    _ if !a.states.is_empty() => {
                        let (p, st) = a.states[rng.random_range(0..a.states.len())];
                        (p, Some(st))
                    }
                    _ => (null_mut(), None),
                };
                match f {
                    19 => {
                        let st = lib.fmi2SetFMUstate(c, s);
                        if st == OK {
                            a.state = saved.expect("only a live state of ours restores");
                            trace.push(a.state as u64);
                            if matches!(a.state, StepComplete | Terminated) {
                                let mut t = 0.0;
                                let q = lib.fmi2GetRealStatus(
                                    c,
                                    binding::fmi2StatusKind_fmi2LastSuccessfulTime,
                                    &mut t,
                                );
                                assert_eq!(q, OK, "fmi2GetRealStatus after a restore");
                                a.time = t;
                            }
                        }
                        st
                    }
                    _ => {
                        let mut n = 0usize;
                        let st = lib.fmi2SerializedFMUstateSize(c, s, &mut n);
                        if f == 21 || st != OK {
                            return st;
                        }
                        let wrong = rng.random_bool(0.1);
                        let mut buf = vec![0u8; if wrong { n / 2 } else { n }];
                        let st =
                            lib.fmi2SerializeFMUstate(c, s, buf.as_mut_ptr().cast(), buf.len());
                        if st == OK {
                            assert!(!wrong, "a buffer of the wrong size was accepted");
                            a.blobs
                                .push((buf, saved.expect("only a live state serializes")));
                        }
                        st
                    }
                }
            }
            20 => {
                if a.states.is_empty() || rng.random_bool(0.2) {
                    let mut s = if !a.freed.is_empty() && rng.random_bool(0.5) {
                        a.stale(0)
                    } else {
                        null_mut()
                    };
                    return lib.fmi2FreeFMUstate(c, &mut s);
                }
                let i = rng.random_range(0..a.states.len());
                let (mut s, _) = a.states[i];
                let st = lib.fmi2FreeFMUstate(c, &mut s);
                if st == OK {
                    assert!(s.is_null(), "fmi2FreeFMUstate left the pointer set");
                    a.freed.push(a.states.remove(i).0);
                }
                st
            }
            23 => {
                let source = if !b.blobs.is_empty() && rng.random_bool(0.2) {
                    &b.blobs
                } else {
                    &a.blobs
                };
                let (mut blob, held) = if source.is_empty() {
                    (vec![0u8; rng.random_range(0..64)], Error)
                } else {
                    source[rng.random_range(0..source.len())].clone()
                };
                let tampered = match rng.random_range(0..4) {
                    0 if !blob.is_empty() => {
                        let n = rng.random_range(0..blob.len());
                        blob.truncate(n);
                        true
                    }
                    1 if !blob.is_empty() => {
                        let i = rng.random_range(0..blob.len());
                        blob[i] ^= 1 << rng.random_range(0..8);
                        true
                    }
                    _ => false,
                };
                let into_live = !a.states.is_empty() && rng.random_bool(0.3);
                let mut s = if into_live { a.states[0].0 } else { null_mut() };
                let st = lib.fmi2DeSerializeFMUstate(c, blob.as_ptr().cast(), blob.len(), &mut s);
                if st == OK {
                    assert!(!tampered, "a truncated or bit-flipped blob was accepted");
                    if into_live {
                        a.states.remove(0);
                    }
                    a.states.push((s, held));
                }
                st
            }
            24 => lib.fmi2GetDirectionalDerivative(c, null(), 0, null(), 0, null(), null_mut()),
            25 => lib.fmi2SetRealInputDerivatives(c, null(), 0, null(), null()),
            26 => lib.fmi2GetRealOutputDerivatives(c, null(), 0, null(), null_mut()),
            27 => {
                let t = if rng.random_bool(0.9) {
                    a.time
                } else {
                    real(rng)
                };
                let h = match rng.random_range(0..10) {
                    0 => 0.0,
                    1 => -0.01,
                    2 => real(rng),
                    _ => rng.random_range(0.001..0.5),
                };
                let st = lib.fmi2DoStep(c, t, h, 1);
                if st == OK {
                    a.time = t + h;
                }
                st
            }
            28 => lib.fmi2CancelStep(c),
            29 => {
                let mut v = 0;
                lib.fmi2GetStatus(c, rng.random_range(0..5), &mut v)
            }
            30 => {
                let mut v = 0.0;
                let st = lib.fmi2GetRealStatus(c, rng.random_range(0..5), &mut v);
                if st == OK {
                    trace.push(v.to_bits());
                }
                st
            }
            31 => {
                let mut v = 0;
                lib.fmi2GetIntegerStatus(c, rng.random_range(0..5), &mut v)
            }
            32 => {
                let mut v = 0;
                lib.fmi2GetBooleanStatus(c, rng.random_range(0..5), &mut v)
            }
            33 => {
                let mut v = null();
                lib.fmi2GetStringStatus(c, rng.random_range(0..5), &mut v)
            }
            _ => unreachable!(),
        }
    }
}

/// Functions 2..=33 take an instance (0, 1: platform and version; 3, 4: instantiate and
/// free, done around each sequence).
/// Half the calls follow the usual lifecycle from the current state, so that sequences get
/// past initialization and into stepping, saving and restoring; the others are anything.
fn pick(rng: &mut SmallRng, state: S) -> usize {
    if rng.random_bool(0.5) {
        let usual: &[usize] = match state {
            Instantiated => &[5, 6, 14],
            Init => &[7, 10, 14],
            StepComplete => &[27, 27, 27, 10, 18, 22, 29, 30, 32, 8],
            Terminated => &[10, 9, 18],
            Error => &[9, 19, 10],
        };
        return usual[rng.random_range(0..usual.len())];
    }
    loop {
        let f = rng.random_range(2..34);
        if f != 3 && f != 4 {
            return f;
        }
    }
}

/// Runs sequence `seed`; returns the trace of statuses and bits read.
fn sequence(import: &fmi::fmi2::import::Fmi2Import, seed: u64) -> Vec<u64> {
    let mut rng = SmallRng::seed_from_u64(seed);
    let mut trace = Vec::new();
    let new_side = |name: &str| Side {
        raw: Raw::new(import, name),
        state: Instantiated,
        start: 0.0,
        time: 0.0,
        states: Vec::new(),
        freed: Vec::new(),
        blobs: Vec::new(),
    };
    let mut a = new_side(&format!("rnd-a-{seed}"));
    let mut b = new_side(&format!("rnd-b-{seed}"));
    // SAFETY: static strings of the FMU.
    unsafe {
        let p = std::ffi::CStr::from_ptr(a.raw.lib.fmi2GetTypesPlatform());
        assert_eq!(p.to_bytes(), b"default");
        let v = std::ffi::CStr::from_ptr(a.raw.lib.fmi2GetVersion());
        assert_eq!(v.to_bytes(), b"2.0");
    }
    // Now and then an fmi2Instantiate that must fail.
    if rng.random_bool(0.05) {
        let cb = callbacks();
        let name = CString::new("rnd-bad").unwrap();
        let guid = CString::new("{not-this-fmu}").unwrap();
        // SAFETY: valid strings and callbacks.
        let c = unsafe {
            a.raw
                .lib
                .fmi2Instantiate(name.as_ptr(), 1, guid.as_ptr(), null(), &*cb, 0, 0)
        };
        assert!(c.is_null(), "a wrong GUID was instantiated");
    }
    let n = rng.random_range(5..=60);
    for _ in 0..n {
        let on_b = rng.random_bool(0.25);
        let (x, y) = if on_b {
            (&mut b, &mut a)
        } else {
            (&mut a, &mut b)
        };
        let f = pick(&mut rng, x.state);
        let before = x.state;
        let t0 = std::time::Instant::now();
        let st = call(&mut rng, f, x, y, &mut trace);
        assert!(
            t0.elapsed().as_secs_f64() < 5.0,
            "call {f} took {:?}",
            t0.elapsed()
        );
        trace.push(((f as u64) << 8) | st as u64);
        assert!(
            st == OK || st == ERROR,
            "seed {seed}: function {f} in {before:?} returned status {st}"
        );
        if !allowed(f, before) || always_refused(f) {
            assert_eq!(
                st, ERROR,
                "seed {seed}: function {f} accepted in {before:?}"
            );
        }
        if st == ERROR {
            x.state = Error;
            continue;
        }
        x.state = match f {
            6 => Init,
            7 => {
                x.time = x.start;
                StepComplete
            }
            8 => Terminated,
            9 => {
                x.start = 0.0;
                x.time = 0.0;
                Instantiated
            }
            // fmi2SetFMUstate set the state itself.
            19 => x.state,
            27 => StepComplete,
            _ => before,
        };
    }
    trace
}

#[test]
fn random_call_sequences_follow_the_standard_and_repeat_bit_for_bit() {
    let import = import();
    let n: u64 = std::env::var("INSCOAST_RANDOM_SEQUENCES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3000);
    // (function, status) entries are (f << 8 | status) below 34 << 8.
    let mut ok = [0u64; 34];
    let mut all = [0u64; 34];
    for seed in 0..n {
        let first = sequence(&import, seed);
        let second = sequence(&import, seed);
        assert_eq!(first, second, "sequence {seed} is not deterministic");
        for &e in &first {
            let (f, st) = ((e >> 8) as usize, e & 0xff);
            if e < (34 << 8) && f >= 2 && st <= 4 {
                all[f] += 1;
                ok[f] += u64::from(st == 0);
            }
        }
    }
    // The sequences must reach the interesting states, not only refusals.
    for (f, what) in [
        (27, "fmi2DoStep"),
        (19, "fmi2SetFMUstate"),
        (23, "fmi2DeSerializeFMUstate"),
        (10, "fmi2GetReal"),
        (29, "fmi2GetStatus"),
    ] {
        assert!(ok[f] > 0, "{what} never succeeded in {n} sequences");
    }
    eprintln!(
        "random_calls: {n} sequences run twice, {} calls per pass ({} fmi2OK, DoStep {}/{} OK, DeSerialize {}/{} OK): all as the standard says, deterministic",
        all.iter().sum::<u64>(),
        ok.iter().sum::<u64>(),
        ok[27],
        all[27],
        ok[23],
        all[23]
    );
}
