//! The fmi2 C API: the 25 common and 9 co-simulation functions of FMI 2.0, and the only
//! `unsafe` code of the FMU. The file is long because it is one flat list of the 34 exports,
//! each a few lines that turn C arguments into Rust ones; the FMI logic is in
//! [`Instance`] and the C types in [`crate::fmi2`].
//!
//! Each export names its function once (`export!`, as Reference-FMUs' `BEGIN_FUNCTION`),
//! converts its C arguments (NULL pointers become `None` or a refusal, arrays become
//! slices, `fmi2Boolean` a `bool`), runs the matching [`Instance`] method inside
//! [`std::panic::catch_unwind`] and converts the status back. A panic never crosses the
//! boundary: it becomes `fmi2Fatal` with a logged message, and the instance stays unusable.
//!
//! An `fmi2Component` is a `Box<Component>`; an `fmi2FMUstate` a `Box<Snapshot>`. A busy
//! flag guards the instance (one atomic swap per call, cheaper than a mutex), so a master
//! that calls one instance from two threads at once gets `fmi2Error` instead of a data
//! race; different instances share nothing mutable.

#![allow(non_snake_case)]

use std::cell::UnsafeCell;
use std::collections::HashSet;
use std::ffi::{CStr, CString, c_char};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::ptr::null_mut;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

pub use crate::fmi2::Fmi2CallbackFunctions;
use crate::fmi2::{
    Fmi2Boolean, Fmi2Byte, Fmi2CallbackLogger, Fmi2Component, Fmi2ComponentEnvironment,
    Fmi2FmuState, Fmi2Integer, Fmi2Real, Fmi2Status, Fmi2StatusKind, Fmi2String, Fmi2Type,
    Fmi2ValueReference, Logger, Status, flag, to_c_boolean,
};
use crate::instance::Instance;
use crate::machine::Func;
use crate::snapshot::Snapshot;

/// Makes `text` safe as a printf format: `%` doubled, so the master's `vsnprintf` prints the
/// text as it is (and a logger that ignores the format still shows it readably).
pub fn printf_escape(text: &str) -> String {
    text.replace('%', "%%")
}

/// A C string of `text`; interior NULs, which C cannot carry, are dropped.
fn c_text(text: &str) -> CString {
    CString::new(text.replace('\0', "")).unwrap_or_default()
}

/// The master's logger callback, with the instance name it is called with.
struct CLogger {
    func: Fmi2CallbackLogger,
    env: Fmi2ComponentEnvironment,
    name: CString,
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
struct Component {
    /// The same logger the instance has, usable while the instance is busy.
    logger: Arc<dyn Logger>,
    /// Set while a call runs on `inner`.
    busy: AtomicBool,
    inner: UnsafeCell<Guarded>,
}

/// The part of a component only one call at a time may touch.
struct Guarded {
    inst: Instance,
    /// Every `fmi2FMUstate` this instance handed out and that is not freed yet: a pointer
    /// is dereferenced only if it is here (so a foreign or freed one is refused, not read),
    /// and whatever is left when the instance is freed is freed with it.
    states: HashSet<usize>,
}

/// The snapshot behind `s`, if it is a live state in `states`.
///
/// # Safety
/// `states` must be a [`Guarded::states`] and the snapshot not otherwise borrowed while the
/// result lives (the busy flag makes the call that holds it the only one).
unsafe fn live<'a>(states: &HashSet<usize>, s: Fmi2FmuState) -> Option<&'a mut Snapshot> {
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
    fn hand_out(&mut self, snap: Snapshot) -> Fmi2FmuState {
        let p = Box::into_raw(Box::new(snap)) as Fmi2FmuState;
        self.states.insert(p as usize);
        p
    }

    /// Frees a live state of this instance; `false` if `s` is not one.
    fn free(&mut self, s: Fmi2FmuState) -> bool {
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
    fn new(logger: Arc<dyn Logger>, inst: Instance) -> Self {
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
unsafe fn with(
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
unsafe fn with_states(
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
unsafe fn slice<'a, T>(p: *const T, n: usize) -> Option<&'a [T]> {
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
unsafe fn slice_mut<'a, T>(p: *mut T, n: usize) -> Option<&'a mut [T]> {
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
unsafe fn text(p: Fmi2String) -> Option<String> {
    if p.is_null() {
        None
    } else {
        // SAFETY: the caller's contract.
        Some(unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned())
    }
}

fn foreign_state(inst: &mut Instance, f: Func) -> Status {
    inst.fail(
        f,
        "FMUstate rejected: not a live FMU state of this instance (NULL, freed, or made by another instance)",
    )
}

/// Defines one export that takes an instance. The function's C name is written once: its
/// [`Func`] (state mask and log name) is derived from that name at compile time and bound to
/// the body's second parameter, as Reference-FMUs' `BEGIN_FUNCTION` does. `instance |i, f|`
/// runs the body on the [`Instance`] through [`with`], `states |g, f|` on the [`Guarded`]
/// part through [`with_states`]: NULL check, busy flag and `catch_unwind` either way.
macro_rules! export {
    (
        $(#[$attr:meta])*
        fn $name:ident($c:ident: Fmi2Component $(, $arg:ident: $ty:ty)* $(,)?)
        instance |$i:ident, $f:ident| $body:expr
    ) => {
        $(#[$attr])*
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $name($c: Fmi2Component $(, $arg: $ty)*) -> Fmi2Status {
            const FUNC: Func = Func::of_export(stringify!($name));
            // SAFETY: the export's contract, in its doc comment.
            unsafe {
                with($c, FUNC, |$i| {
                    let $f = FUNC;
                    $body
                })
            }
        }
    };
    (
        $(#[$attr:meta])*
        fn $name:ident($c:ident: Fmi2Component $(, $arg:ident: $ty:ty)* $(,)?)
        states |$g:ident, $f:ident| $body:expr
    ) => {
        $(#[$attr])*
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $name($c: Fmi2Component $(, $arg: $ty)*) -> Fmi2Status {
            const FUNC: Func = Func::of_export(stringify!($name));
            // SAFETY: the export's contract, in its doc comment.
            unsafe {
                with_states($c, FUNC, |$g| {
                    let $f = FUNC;
                    $body
                })
            }
        }
    };
}

// ----------------------------------------------------------------------------------------
// Inquire platform and version, logging
// ----------------------------------------------------------------------------------------

/// # Safety
/// None needed: returns a static string.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

/// # Safety
/// None needed: returns a static string.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

export! {
    /// # Safety
    /// FMI 2.0: `c` from fmi2Instantiate; `categories` points to `n_categories` C strings.
    fn fmi2SetDebugLogging(
        c: Fmi2Component,
        logging_on: Fmi2Boolean,
        n_categories: usize,
        categories: *const Fmi2String,
    ) instance |i, f| {
        let Some(ptrs) = slice(categories, n_categories) else {
            return i.null_argument(f, "categories");
        };
        let names: Vec<Option<String>> = ptrs.iter().map(|&p| text(p)).collect();
        let names: Vec<Option<&str>> = names.iter().map(|n| n.as_deref()).collect();
        i.set_debug_logging(flag(logging_on), &names)
    }
}

// ----------------------------------------------------------------------------------------
// Creation and destruction
// ----------------------------------------------------------------------------------------

/// # Safety
/// FMI 2.0: string arguments NULL or NUL-terminated; `functions` NULL or valid until
/// fmi2FreeInstance.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Instantiate(
    instance_name: Fmi2String,
    fmu_type: Fmi2Type,
    fmu_guid: Fmi2String,
    _fmu_resource_location: Fmi2String,
    functions: *const Fmi2CallbackFunctions,
    _visible: Fmi2Boolean,
    logging_on: Fmi2Boolean,
) -> Fmi2Component {
    let made = catch_unwind(AssertUnwindSafe(|| {
        if functions.is_null() {
            return null_mut();
        }
        // SAFETY: non-NULL and valid by the caller's contract.
        let cb = unsafe { &*functions };
        let Some(func) = cb.logger else {
            return null_mut();
        };
        // SAFETY: the caller's contract on strings.
        let (name, guid) = unsafe { (text(instance_name), text(fmu_guid)) };
        let logger: Arc<dyn Logger> = Arc::new(CLogger {
            func,
            env: cb.component_environment,
            name: c_text(name.as_deref().unwrap_or("")),
        });
        match Instance::instantiate(
            name.as_deref(),
            fmu_type,
            guid.as_deref(),
            logger.clone(),
            flag(logging_on),
        ) {
            Some(inst) => Box::into_raw(Box::new(Component::new(logger, inst))) as Fmi2Component,
            None => null_mut(),
        }
    }));
    made.unwrap_or(null_mut())
}

/// # Safety
/// `c` NULL or from fmi2Instantiate, not used afterwards.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2FreeInstance(c: Fmi2Component) {
    if c.is_null() {
        return;
    }
    let _ = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: the caller's contract: ours and live.
        let comp = unsafe { &*(c as *const Component) };
        if comp.busy.swap(true, Ordering::Acquire) {
            // Freeing under a running call would pull the instance from under it: leak
            // it instead, and say so.
            comp.logger.log(
                Status::Error,
                "logStatusError",
                "fmi2FreeInstance: refused: another call on this instance is still running; the instance is not freed",
            );
            return;
        }
        // SAFETY: ours, not in use (the busy flag is held), and never used again.
        drop(unsafe { Box::from_raw(c as *mut Component) });
    }));
}

// ----------------------------------------------------------------------------------------
// Initialization, termination, reset
// ----------------------------------------------------------------------------------------

export! {
    /// # Safety
    /// `c` from fmi2Instantiate.
    fn fmi2SetupExperiment(
        c: Fmi2Component,
        _tolerance_defined: Fmi2Boolean,
        _tolerance: Fmi2Real,
        start_time: Fmi2Real,
        stop_time_defined: Fmi2Boolean,
        stop_time: Fmi2Real,
    ) instance |i, _f| {
        i.setup_experiment(start_time, flag(stop_time_defined).then_some(stop_time))
    }
}

export! {
    /// # Safety
    /// `c` from fmi2Instantiate.
    fn fmi2EnterInitializationMode(c: Fmi2Component) instance |i, _f| {
        i.enter_initialization_mode()
    }
}

export! {
    /// # Safety
    /// `c` from fmi2Instantiate.
    fn fmi2ExitInitializationMode(c: Fmi2Component) instance |i, _f| {
        i.exit_initialization_mode()
    }
}

export! {
    /// # Safety
    /// `c` from fmi2Instantiate.
    fn fmi2Terminate(c: Fmi2Component) instance |i, _f| i.terminate()
}

export! {
    /// # Safety
    /// `c` from fmi2Instantiate.
    fn fmi2Reset(c: Fmi2Component) instance |i, _f| i.reset()
}

// ----------------------------------------------------------------------------------------
// Getting and setting values
// ----------------------------------------------------------------------------------------

/// fmi2Get<Type> and fmi2Set<Type> for one type: the two C names, the C type and the two
/// [`Instance`] methods.
macro_rules! get_set {
    ($get:ident, $set:ident, $c_ty:ty, $get_m:ident, $set_m:ident) => {
        export! {
            /// # Safety
            /// FMI 2.0: `c` from fmi2Instantiate; `vr` and `value` point to `nvr` elements.
            fn $get(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                nvr: usize,
                value: *mut $c_ty,
            ) instance |i, f| {
                let Some(vr) = slice(vr, nvr) else {
                    return i.null_argument(f, "vr");
                };
                let Some(value) = slice_mut(value, nvr) else {
                    return i.null_argument(f, "value");
                };
                i.$get_m(vr, value)
            }
        }

        export! {
            /// # Safety
            /// FMI 2.0: `c` from fmi2Instantiate; `vr` and `value` point to `nvr` elements.
            fn $set(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                nvr: usize,
                value: *const $c_ty,
            ) instance |i, f| {
                let Some(vr) = slice(vr, nvr) else {
                    return i.null_argument(f, "vr");
                };
                let Some(value) = slice(value, nvr) else {
                    return i.null_argument(f, "value");
                };
                i.$set_m(vr, value)
            }
        }
    };
}

get_set!(fmi2GetReal, fmi2SetReal, Fmi2Real, get_real, set_real);
get_set!(
    fmi2GetInteger,
    fmi2SetInteger,
    Fmi2Integer,
    get_integer,
    set_integer
);
get_set!(
    fmi2GetBoolean,
    fmi2SetBoolean,
    Fmi2Boolean,
    get_boolean,
    set_boolean
);

export! {
    /// # Safety
    /// FMI 2.0: `c` from fmi2Instantiate; `vr` and `value` point to `nvr` elements.
    fn fmi2GetString(
        c: Fmi2Component,
        vr: *const Fmi2ValueReference,
        nvr: usize,
        value: *mut Fmi2String,
    ) instance |i, f| {
        let Some(vr) = slice(vr, nvr) else {
            return i.null_argument(f, "vr");
        };
        if nvr > 0 && value.is_null() {
            return i.null_argument(f, "value");
        }
        i.get_string(vr)
    }
}

export! {
    /// # Safety
    /// FMI 2.0: `c` from fmi2Instantiate; `vr` and `value` point to `nvr` elements.
    fn fmi2SetString(
        c: Fmi2Component,
        vr: *const Fmi2ValueReference,
        nvr: usize,
        value: *const Fmi2String,
    ) instance |i, f| {
        let Some(vr) = slice(vr, nvr) else {
            return i.null_argument(f, "vr");
        };
        if nvr > 0 && value.is_null() {
            return i.null_argument(f, "value");
        }
        i.set_string(vr)
    }
}

// ----------------------------------------------------------------------------------------
// FMU states
// ----------------------------------------------------------------------------------------

export! {
    /// # Safety
    /// FMI 2.0: `c` from fmi2Instantiate; `state` writable, pointing to NULL or to a state
    /// of this instance.
    fn fmi2GetFMUstate(c: Fmi2Component, state: *mut Fmi2FmuState) states |g, f| {
        if state.is_null() {
            return g.inst.null_argument(f, "FMUstate");
        }
        if (*state).is_null() {
            match g.inst.get_fmu_state() {
                Ok(snap) => {
                    *state = g.hand_out(snap);
                    Status::Ok
                }
                Err(s) => s,
            }
        } else {
            match live(&g.states, *state) {
                Some(snap) => g.inst.update_fmu_state(snap),
                None => foreign_state(&mut g.inst, f),
            }
        }
    }
}

export! {
    /// # Safety
    /// FMI 2.0: `c` from fmi2Instantiate; `state` a state of this instance.
    fn fmi2SetFMUstate(c: Fmi2Component, state: Fmi2FmuState) states |g, f| {
        match live(&g.states, state) {
            Some(snap) => g.inst.set_fmu_state(snap),
            None => foreign_state(&mut g.inst, f),
        }
    }
}

export! {
    /// # Safety
    /// FMI 2.0: `c` from fmi2Instantiate; `state` NULL or points to NULL or a state of
    /// this instance.
    fn fmi2FreeFMUstate(c: Fmi2Component, state: *mut Fmi2FmuState) states |g, f| {
        let status = g.inst.free_fmu_state();
        if status != Status::Ok || state.is_null() || (*state).is_null() {
            return status;
        }
        if !g.free(*state) {
            return foreign_state(&mut g.inst, f);
        }
        *state = null_mut();
        Status::Ok
    }
}

export! {
    /// # Safety
    /// FMI 2.0: `c` from fmi2Instantiate; `state` a state of this instance; `size`
    /// writable.
    fn fmi2SerializedFMUstateSize(
        c: Fmi2Component,
        state: Fmi2FmuState,
        size: *mut usize,
    ) states |g, f| {
        if size.is_null() {
            return g.inst.null_argument(f, "size");
        }
        let Some(snap) = live(&g.states, state) else {
            return foreign_state(&mut g.inst, f);
        };
        match g.inst.serialized_fmu_state_size(snap) {
            Ok(n) => {
                *size = n;
                Status::Ok
            }
            Err(s) => s,
        }
    }
}

export! {
    /// # Safety
    /// FMI 2.0: `c` from fmi2Instantiate; `state` a state of this instance;
    /// `serialized_state` points to `size` writable bytes.
    fn fmi2SerializeFMUstate(
        c: Fmi2Component,
        state: Fmi2FmuState,
        serialized_state: *mut Fmi2Byte,
        size: usize,
    ) states |g, f| {
        let Some(snap) = live(&g.states, state) else {
            return foreign_state(&mut g.inst, f);
        };
        let Some(out) = slice_mut(serialized_state as *mut u8, size) else {
            return g.inst.null_argument(f, "serializedState");
        };
        g.inst.serialize_fmu_state(snap, out)
    }
}

export! {
    /// # Safety
    /// FMI 2.0: `c` from fmi2Instantiate; `serialized_state` points to `size` bytes;
    /// `state` writable, pointing to NULL or to a state of this instance (which is then
    /// overwritten).
    fn fmi2DeSerializeFMUstate(
        c: Fmi2Component,
        serialized_state: *const Fmi2Byte,
        size: usize,
        state: *mut Fmi2FmuState,
    ) states |g, f| {
        if state.is_null() {
            return g.inst.null_argument(f, "FMUstate");
        }
        let Some(bytes) = slice(serialized_state as *const u8, size) else {
            return g.inst.null_argument(f, "serializedState");
        };
        match g.inst.deserialize_fmu_state(bytes) {
            Ok(snap) => {
                // A live state of ours is reused in place rather than leaked.
                match live(&g.states, *state) {
                    Some(old) => *old = snap,
                    None => *state = g.hand_out(snap),
                }
                Status::Ok
            }
            Err(s) => s,
        }
    }
}

// ----------------------------------------------------------------------------------------
// Derivatives: declared unsupported in modelDescription.xml
// ----------------------------------------------------------------------------------------

export! {
    /// # Safety
    /// `c` from fmi2Instantiate.
    fn fmi2GetDirectionalDerivative(
        c: Fmi2Component,
        _v_unknown_ref: *const Fmi2ValueReference,
        _n_unknown: usize,
        _v_known_ref: *const Fmi2ValueReference,
        _n_known: usize,
        _dv_known: *const Fmi2Real,
        _dv_unknown: *mut Fmi2Real,
    ) instance |i, f| {
        i.unsupported(f, "providesDirectionalDerivative = false in modelDescription.xml")
    }
}

export! {
    /// # Safety
    /// `c` from fmi2Instantiate.
    fn fmi2SetRealInputDerivatives(
        c: Fmi2Component,
        _vr: *const Fmi2ValueReference,
        _nvr: usize,
        _order: *const Fmi2Integer,
        _value: *const Fmi2Real,
    ) instance |i, f| {
        i.unsupported(f, "canInterpolateInputs = false: inputs are held constant over each step")
    }
}

export! {
    /// # Safety
    /// `c` from fmi2Instantiate.
    fn fmi2GetRealOutputDerivatives(
        c: Fmi2Component,
        _vr: *const Fmi2ValueReference,
        _nvr: usize,
        _order: *const Fmi2Integer,
        _value: *mut Fmi2Real,
    ) instance |i, f| {
        i.unsupported(f, "maxOutputDerivativeOrder = 0 in modelDescription.xml")
    }
}

// ----------------------------------------------------------------------------------------
// Co-simulation stepping and status
// ----------------------------------------------------------------------------------------

export! {
    /// # Safety
    /// `c` from fmi2Instantiate.
    fn fmi2DoStep(
        c: Fmi2Component,
        current_communication_point: Fmi2Real,
        communication_step_size: Fmi2Real,
        _no_set_fmu_state_prior_to_current_point: Fmi2Boolean,
    ) instance |i, _f| {
        i.do_step(current_communication_point, communication_step_size)
    }
}

export! {
    /// # Safety
    /// `c` from fmi2Instantiate.
    fn fmi2CancelStep(c: Fmi2Component) instance |i, _f| i.cancel_step()
}

export! {
    /// # Safety
    /// FMI 2.0: `c` from fmi2Instantiate; `value` writable.
    fn fmi2GetStatus(
        c: Fmi2Component,
        kind: Fmi2StatusKind,
        value: *mut Fmi2Status,
    ) instance |i, f| {
        if value.is_null() {
            return i.null_argument(f, "value");
        }
        match i.get_status(kind) {
            Ok(s) => {
                *value = s.to_c();
                Status::Ok
            }
            Err(s) => s,
        }
    }
}

export! {
    /// # Safety
    /// FMI 2.0: `c` from fmi2Instantiate; `value` writable.
    fn fmi2GetRealStatus(
        c: Fmi2Component,
        kind: Fmi2StatusKind,
        value: *mut Fmi2Real,
    ) instance |i, f| {
        if value.is_null() {
            return i.null_argument(f, "value");
        }
        match i.get_real_status(kind) {
            Ok(t) => {
                *value = t;
                Status::Ok
            }
            Err(s) => s,
        }
    }
}

export! {
    /// # Safety
    /// `c` from fmi2Instantiate.
    fn fmi2GetIntegerStatus(
        c: Fmi2Component,
        kind: Fmi2StatusKind,
        _value: *mut Fmi2Integer,
    ) instance |i, _f| {
        i.get_integer_status(kind)
    }
}

export! {
    /// # Safety
    /// FMI 2.0: `c` from fmi2Instantiate; `value` writable.
    fn fmi2GetBooleanStatus(
        c: Fmi2Component,
        kind: Fmi2StatusKind,
        value: *mut Fmi2Boolean,
    ) instance |i, f| {
        if value.is_null() {
            return i.null_argument(f, "value");
        }
        match i.get_boolean_status(kind) {
            Ok(b) => {
                *value = to_c_boolean(b);
                Status::Ok
            }
            Err(s) => s,
        }
    }
}

export! {
    /// # Safety
    /// `c` from fmi2Instantiate.
    fn fmi2GetStringStatus(
        c: Fmi2Component,
        kind: Fmi2StatusKind,
        _value: *mut Fmi2String,
    ) instance |i, _f| {
        i.get_string_status(kind)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fmi2::{Collect, FMI2_CO_SIMULATION};

    fn component() -> (Component, Arc<Collect>) {
        let log = Arc::new(Collect::default());
        let guid = model_description::guid();
        let inst = Instance::instantiate(
            Some("p"),
            FMI2_CO_SIMULATION,
            Some(&guid),
            log.clone(),
            false,
        )
        .unwrap();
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
