//! The fmi2 C API: the 25 common and 9 co-simulation functions of FMI 2.0, and the only
//! `unsafe` code of the FMU. The file is long because it is one flat list of the 34 exports,
//! each a few lines that turn C arguments into Rust ones; the FMI logic is in
//! [`Instance`], the C types in [`crate::fmi2`], and what every export stands on (the
//! component, its busy flag and live states, the panic guard, pointer conversions) in
//! `guard`.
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

mod guard;

use std::ffi::c_char;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::ptr::null_mut;
use std::sync::Arc;
use std::sync::atomic::Ordering;

pub use crate::fmi2::Fmi2CallbackFunctions;
use crate::fmi2::{
    Fmi2Boolean, Fmi2Byte, Fmi2Component, Fmi2FmuState, Fmi2Integer, Fmi2Real, Fmi2Status,
    Fmi2StatusKind, Fmi2String, Fmi2Type, Fmi2ValueReference, Logger, Status, flag, to_c_boolean,
};
use crate::instance::Instance;
use crate::machine::Func;
use guard::{
    CLogger, Component, answer, c_text, foreign_state, live, slice, slice_mut, text, with,
    with_states,
};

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
        answer(size, g.inst.serialized_fmu_state_size(snap))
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
        answer(value, i.get_status(kind).map(Status::to_c))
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
        answer(value, i.get_real_status(kind))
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
        answer(value, i.get_boolean_status(kind).map(to_c_boolean))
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
