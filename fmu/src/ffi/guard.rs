//! What the exports stand on: the C logger, the component behind an `fmi2Component` with
//! its busy flag and its live FMU states, the panic guard every call runs in, and the
//! conversions of C pointers into slices and text.

use std::cell::UnsafeCell;
use std::collections::HashSet;
use std::ffi::{CStr, CString};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use crate::fmi2::{
    Fmi2CallbackLogger, Fmi2Component, Fmi2ComponentEnvironment, Fmi2FmuState, Fmi2Status,
    Fmi2String, Logger, Status,
};
use crate::instance::Instance;
use crate::machine::Func;
use crate::snapshot::Snapshot;

/// Makes `text` safe as a printf format: `%` doubled, so the master's `vsnprintf` prints the
/// text as it is (and a logger that ignores the format still shows it readably).
pub(super) fn printf_escape(text: &str) -> String {
    text.replace('%', "%%")
}

/// A C string of `text`; interior NULs, which C cannot carry, are dropped.
pub(super) fn c_text(text: &str) -> CString {
    CString::new(text.replace('\0', "")).unwrap_or_default()
}

/// The master's logger callback, with the instance name it is called with.
pub(super) struct CLogger {
    pub func: Fmi2CallbackLogger,
    pub env: Fmi2ComponentEnvironment,
    pub name: CString,
}

// SAFETY: FMI 2.0 requires the callbacks and the component environment to stay valid and
// callable from whichever thread calls the instance until fmi2FreeInstance; the logger
// keeps no state of its own.
unsafe impl Send for CLogger {}
unsafe impl Sync for CLogger {}

impl Logger for CLogger {
    fn log(&self, status: Status, category: &str, message: &str) {
        let category = c_text(category);
        let message = c_text(&printf_escape(message));
        // SAFETY: a valid callback (checked non-NULL at instantiation) given valid C strings
        // that outlive the call; the format contains no conversion, so no variadic argument.
        unsafe {
            (self.func)(
                self.env,
                self.name.as_ptr(),
                status.to_c(),
                category.as_ptr(),
                message.as_ptr(),
            )
        }
    }
}

/// What an `fmi2Component` points to.
pub(super) struct Component {
    /// The same logger the instance has, usable while the instance is busy.
    pub logger: Arc<dyn Logger>,
    /// Set while a call runs on `inner`.
    pub busy: AtomicBool,
    inner: UnsafeCell<Guarded>,
}

/// The part of a component only one call at a time may touch.
pub(super) struct Guarded {
    pub inst: Instance,
    /// Every `fmi2FMUstate` this instance handed out and that is not freed yet: a pointer
    /// is dereferenced only if it is here (so a foreign or freed one is refused, not read),
    /// and whatever is left when the instance is freed is freed with it.
    pub states: HashSet<usize>,
}

/// The snapshot behind `s`, if it is a live state in `states`.
///
/// # Safety
/// `states` must be a [`Guarded::states`] and the snapshot not otherwise borrowed while the
/// result lives (the busy flag makes the call that holds it the only one).
pub(super) unsafe fn live<'a>(
    states: &HashSet<usize>,
    s: Fmi2FmuState,
) -> Option<&'a mut Snapshot> {
    if states.contains(&(s as usize)) {
        // SAFETY: every pointer in `states` came from Box::into_raw of a Snapshot and
        // leaves the set when it is freed.
        Some(unsafe { &mut *(s as *mut Snapshot) })
    } else {
        None
    }
}

impl Guarded {
    /// Hands a new snapshot out as an `fmi2FMUstate`.
    pub fn hand_out(&mut self, snap: Snapshot) -> Fmi2FmuState {
        let p = Box::into_raw(Box::new(snap)) as Fmi2FmuState;
        self.states.insert(p as usize);
        p
    }

    /// Frees a live state of this instance; `false` if `s` is not one.
    pub fn free(&mut self, s: Fmi2FmuState) -> bool {
        if self.states.remove(&(s as usize)) {
            // SAFETY: it was in `states`: a live Box<Snapshot> of ours, now forgotten.
            drop(unsafe { Box::from_raw(s as *mut Snapshot) });
            true
        } else {
            false
        }
    }
}

impl Drop for Guarded {
    fn drop(&mut self) {
        for p in std::mem::take(&mut self.states) {
            // SAFETY: as in `free`.
            drop(unsafe { Box::from_raw(p as *mut Snapshot) });
        }
    }
}

// A component may be created on one thread and called on another: the instance must be Send.
const _: fn() = || {
    fn send<T: Send>() {}
    send::<Instance>();
};

// SAFETY: `inner` is only reached through `guarded`, which holds `busy` for the whole
// access, so at most one thread touches the instance at a time; the logger is Sync.
unsafe impl Sync for Component {}

impl Component {
    pub fn new(logger: Arc<dyn Logger>, inst: Instance) -> Self {
        Self {
            logger,
            busy: AtomicBool::new(false),
            inner: UnsafeCell::new(Guarded {
                inst,
                states: HashSet::new(),
            }),
        }
    }
}

/// Clears the busy flag when the call ends, by return or by unwinding.
struct Release<'a>(&'a AtomicBool);

impl Drop for Release<'_> {
    fn drop(&mut self) {
        self.0.store(false, Ordering::Release);
    }
}

fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "panic with a non-text payload".into())
}

/// Runs `body` on the instance behind `c`: NULL check, lock, catch_unwind, status back.
///
/// # Safety
/// `c` must be NULL or a component returned by [`fmi2Instantiate`] and not yet freed.
#[inline]
pub(super) unsafe fn with(
    c: Fmi2Component,
    f: Func,
    body: impl FnOnce(&mut Instance) -> Status,
) -> Fmi2Status {
    unsafe { with_states(c, f, |g| body(&mut g.inst)) }
}

/// As [`with`], for the FMU-state calls, which also need the instance's live states.
///
/// # Safety
/// As [`with`].
#[inline]
pub(super) unsafe fn with_states(
    c: Fmi2Component,
    f: Func,
    body: impl FnOnce(&mut Guarded) -> Status,
) -> Fmi2Status {
    if c.is_null() {
        // No instance, so no logger to report to.
        return Status::Error.to_c();
    }
    // SAFETY: the caller's contract.
    let comp = unsafe { &*(c as *const Component) };
    guarded(comp, f, body).to_c()
}

/// The panic guard around one call on a component: busy flag, catch_unwind, and on a panic
/// the instance marked Fatal (so it refuses whatever follows).
#[inline]
fn guarded(comp: &Component, f: Func, body: impl FnOnce(&mut Guarded) -> Status) -> Status {
    if comp.busy.swap(true, Ordering::Acquire) {
        let _ = catch_unwind(AssertUnwindSafe(|| {
            comp.logger.log(
                Status::Error,
                "logStatusError",
                &format!(
                    "{}: refused: another call on this instance is still running (FMI 2.0 requires the calls on one instance to be made one at a time)",
                    f.name()
                ),
            )
        }));
        return Status::Error;
    }
    let _release = Release(&comp.busy);
    // SAFETY: `busy` was false and is now ours: no other reference to the instance exists
    // until `_release` drops.
    let g = unsafe { &mut *comp.inner.get() };
    match catch_unwind(AssertUnwindSafe(|| body(&mut *g))) {
        Ok(status) => status,
        Err(payload) => {
            let text = panic_text(payload.as_ref());
            // Logging could itself panic (a master's logger cannot unwind into us, but be
            // sure): swallow that, the status says Fatal anyway.
            let _ = catch_unwind(AssertUnwindSafe(|| {
                g.inst.fatal(f, &format!("panic: {text}"));
            }));
            Status::Fatal
        }
    }
}

/// A slice from a C array; `None` if the pointer is NULL although `n > 0`.
///
/// # Safety
/// A non-NULL `p` must point to `n` valid, aligned `T` that outlive `'a`.
pub(super) unsafe fn slice<'a, T>(p: *const T, n: usize) -> Option<&'a [T]> {
    if n == 0 {
        Some(&[])
    } else if p.is_null() {
        None
    } else {
        // SAFETY: the caller's contract.
        Some(unsafe { std::slice::from_raw_parts(p, n) })
    }
}

/// As [`slice`], writable.
///
/// # Safety
/// As [`slice`], and nothing else may access the memory meanwhile.
pub(super) unsafe fn slice_mut<'a, T>(p: *mut T, n: usize) -> Option<&'a mut [T]> {
    if n == 0 {
        Some(&mut [])
    } else if p.is_null() {
        None
    } else {
        // SAFETY: the caller's contract.
        Some(unsafe { std::slice::from_raw_parts_mut(p, n) })
    }
}

/// A C string as Rust text (invalid UTF-8 replaced); `None` for NULL.
///
/// # Safety
/// A non-NULL `p` must point to a NUL-terminated string.
pub(super) unsafe fn text(p: Fmi2String) -> Option<String> {
    if p.is_null() {
        None
    } else {
        // SAFETY: the caller's contract.
        Some(unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned())
    }
}

pub(super) fn foreign_state(inst: &mut Instance, f: Func) -> Status {
    inst.fail(
        f,
        "FMUstate rejected: not a live FMU state of this instance (NULL, freed, or made by another instance)",
    )
}

/// Writes a query's answer through `p` (which the caller checked is not NULL) and gives the
/// call's status.
///
/// # Safety
/// A non-NULL `p` must be valid for writing a `T`.
pub(super) unsafe fn answer<T>(p: *mut T, result: Result<T, Status>) -> Status {
    match result {
        Ok(v) => {
            // SAFETY: the caller's contract.
            unsafe { *p = v };
            Status::Ok
        }
        Err(s) => s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fmi2::Collect;

    fn component() -> (Component, Arc<Collect>) {
        let (inst, log) = crate::instance::tests::new();
        let logger: Arc<dyn Logger> = log.clone();
        (Component::new(logger, inst), log)
    }

    #[test]
    fn a_panic_becomes_fatal_with_a_message_and_the_instance_stays_dead() {
        let (comp, log) = component();
        let s = guarded(&comp, Func::DoStep, |_| panic!("deliberate test panic"));
        assert_eq!(s, Status::Fatal);
        let (status, msg) = log.last();
        assert_eq!(status, Status::Fatal);
        assert!(
            msg.contains("fmi2DoStep") && msg.contains("deliberate test panic"),
            "{msg}"
        );
        // Every later call is refused, none panics.
        let s = guarded(&comp, Func::Reset, |g| g.inst.reset());
        assert_eq!(s, Status::Error);
        let s = guarded(&comp, Func::GetReal, |g| {
            assert_eq!(g.inst.state(), crate::machine::State::Fatal);
            Status::Ok
        });
        assert_eq!(s, Status::Ok, "the busy flag was released by the unwinding");
    }

    #[test]
    fn a_concurrent_call_on_one_instance_is_refused() {
        let (comp, log) = component();
        let s = guarded(&comp, Func::GetReal, |_| {
            guarded(&comp, Func::DoStep, |g| g.inst.reset())
        });
        assert_eq!(s, Status::Error);
        let msg = log.last().1;
        assert!(
            msg.starts_with("fmi2DoStep: refused: another call"),
            "{msg}"
        );
    }

    #[test]
    fn escaping_keeps_the_text_and_drops_nuls() {
        assert_eq!(printf_escape("50% of %s"), "50%% of %%s");
        assert_eq!(c_text("a\0b").as_bytes(), b"ab");
    }
}
