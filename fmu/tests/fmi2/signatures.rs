//! Compile-time check that every exported fmi2 function has exactly the signature of the
//! `fmi` crate's binding type (generated from the standard's headers): a mismatch in an
//! argument's type, count or order, or in the return type, fails to compile.
//!
//! `fmi2Instantiate` takes the FMU's own `Fmi2CallbackFunctions`, a `#[repr(C)]` copy of the
//! header's struct: its signature is checked with that struct's pointer cast, and the struct
//! against the header's for size, alignment and field offsets.

use fmi::fmi2::binding as b;
use inscoast_fmu::ffi;

const _: b::fmi2GetTypesPlatformTYPE = Some(ffi::fmi2GetTypesPlatform);
const _: b::fmi2GetVersionTYPE = Some(ffi::fmi2GetVersion);
const _: b::fmi2SetDebugLoggingTYPE = Some(ffi::fmi2SetDebugLogging);
const _: b::fmi2FreeInstanceTYPE = Some(ffi::fmi2FreeInstance);
const _: b::fmi2SetupExperimentTYPE = Some(ffi::fmi2SetupExperiment);
const _: b::fmi2EnterInitializationModeTYPE = Some(ffi::fmi2EnterInitializationMode);
const _: b::fmi2ExitInitializationModeTYPE = Some(ffi::fmi2ExitInitializationMode);
const _: b::fmi2TerminateTYPE = Some(ffi::fmi2Terminate);
const _: b::fmi2ResetTYPE = Some(ffi::fmi2Reset);
const _: b::fmi2GetRealTYPE = Some(ffi::fmi2GetReal);
const _: b::fmi2GetIntegerTYPE = Some(ffi::fmi2GetInteger);
const _: b::fmi2GetBooleanTYPE = Some(ffi::fmi2GetBoolean);
const _: b::fmi2GetStringTYPE = Some(ffi::fmi2GetString);
const _: b::fmi2SetRealTYPE = Some(ffi::fmi2SetReal);
const _: b::fmi2SetIntegerTYPE = Some(ffi::fmi2SetInteger);
const _: b::fmi2SetBooleanTYPE = Some(ffi::fmi2SetBoolean);
const _: b::fmi2SetStringTYPE = Some(ffi::fmi2SetString);
const _: b::fmi2GetFMUstateTYPE = Some(ffi::fmi2GetFMUstate);
const _: b::fmi2SetFMUstateTYPE = Some(ffi::fmi2SetFMUstate);
const _: b::fmi2FreeFMUstateTYPE = Some(ffi::fmi2FreeFMUstate);
const _: b::fmi2SerializedFMUstateSizeTYPE = Some(ffi::fmi2SerializedFMUstateSize);
const _: b::fmi2SerializeFMUstateTYPE = Some(ffi::fmi2SerializeFMUstate);
const _: b::fmi2DeSerializeFMUstateTYPE = Some(ffi::fmi2DeSerializeFMUstate);
const _: b::fmi2GetDirectionalDerivativeTYPE = Some(ffi::fmi2GetDirectionalDerivative);
const _: b::fmi2SetRealInputDerivativesTYPE = Some(ffi::fmi2SetRealInputDerivatives);
const _: b::fmi2GetRealOutputDerivativesTYPE = Some(ffi::fmi2GetRealOutputDerivatives);
const _: b::fmi2DoStepTYPE = Some(ffi::fmi2DoStep);
const _: b::fmi2CancelStepTYPE = Some(ffi::fmi2CancelStep);
const _: b::fmi2GetStatusTYPE = Some(ffi::fmi2GetStatus);
const _: b::fmi2GetRealStatusTYPE = Some(ffi::fmi2GetRealStatus);
const _: b::fmi2GetIntegerStatusTYPE = Some(ffi::fmi2GetIntegerStatus);
const _: b::fmi2GetBooleanStatusTYPE = Some(ffi::fmi2GetBooleanStatus);
const _: b::fmi2GetStringStatusTYPE = Some(ffi::fmi2GetStringStatus);

/// The 33 above plus fmi2Instantiate: all 34 exports.
const CHECKED: usize = 34;

type OwnInstantiate = unsafe extern "C" fn(
    b::fmi2String,
    b::fmi2Type,
    b::fmi2String,
    b::fmi2String,
    *const ffi::Fmi2CallbackFunctions,
    b::fmi2Boolean,
    b::fmi2Boolean,
) -> b::fmi2Component;
const _: OwnInstantiate = ffi::fmi2Instantiate;

#[test]
fn the_callback_struct_has_the_headers_layout() {
    use std::mem::{align_of, offset_of, size_of};
    type Own = ffi::Fmi2CallbackFunctions;
    type Theirs = b::fmi2CallbackFunctions;
    assert_eq!(size_of::<Own>(), size_of::<Theirs>());
    assert_eq!(align_of::<Own>(), align_of::<Theirs>());
    assert_eq!(offset_of!(Own, logger), offset_of!(Theirs, logger));
    assert_eq!(
        offset_of!(Own, allocate_memory),
        offset_of!(Theirs, allocateMemory)
    );
    assert_eq!(offset_of!(Own, free_memory), offset_of!(Theirs, freeMemory));
    assert_eq!(
        offset_of!(Own, step_finished),
        offset_of!(Theirs, stepFinished)
    );
    assert_eq!(
        offset_of!(Own, component_environment),
        offset_of!(Theirs, componentEnvironment)
    );
    // One check above per export: the functions that take an instance, plus
    // fmi2GetTypesPlatform, fmi2GetVersion and fmi2Instantiate.
    assert_eq!(CHECKED, inscoast_fmu::Func::ALL.len() + 3);
}
