//! The FMI 2.0 Co-Simulation state machine: the states an instance can be in, as bits, and
//! for every fmi2 function the set of states it may be called in (the idea of
//! Reference-FMUs' `MASK_fmi2*`): one table, one check per call.
//!
//! `StepFailed`, `StepCanceled` and `StepInProgress` are not states of this FMU: `fmi2DoStep`
//! never returns `fmi2Discard` or `fmi2Pending`, so they cannot be reached.

use std::fmt;

/// The state of one instance.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum State {
    /// After `fmi2Instantiate` or `fmi2Reset`: parameters and inputs may be set.
    Instantiated = 0,
    /// Between `fmi2EnterInitializationMode` and `fmi2ExitInitializationMode`.
    InitializationMode = 1,
    /// Ready for `fmi2DoStep`.
    StepComplete = 2,
    /// After `fmi2Terminate`: values may still be read.
    Terminated = 3,
    /// A call returned `fmi2Error`: only reading values, restoring a saved FMU state,
    /// `fmi2Reset` and `fmi2FreeInstance` remain.
    Error = 4,
    /// A call returned `fmi2Fatal` (an internal panic): only `fmi2FreeInstance` remains.
    Fatal = 5,
}

impl State {
    /// Every state, in `repr` order.
    pub const ALL: [State; 6] = [
        State::Instantiated,
        State::InitializationMode,
        State::StepComplete,
        State::Terminated,
        State::Error,
        State::Fatal,
    ];

    pub fn from_u8(v: u8) -> Option<State> {
        State::ALL.get(usize::from(v)).copied()
    }

    const fn bit(self) -> u8 {
        1 << self as u8
    }
}

impl fmt::Display for State {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            State::Instantiated => "Instantiated",
            State::InitializationMode => "InitializationMode",
            State::StepComplete => "StepComplete",
            State::Terminated => "Terminated",
            State::Error => "Error",
            State::Fatal => "Fatal",
        })
    }
}

/// A set of states, one bit per [`State`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct States(u8);

impl States {
    pub const NONE: States = States(0);

    const fn of(states: &[State]) -> States {
        let mut bits = 0;
        let mut i = 0;
        while i < states.len() {
            bits |= states[i].bit();
            i += 1;
        }
        States(bits)
    }

    pub fn contains(self, s: State) -> bool {
        self.0 & s.bit() != 0
    }
}

impl fmt::Display for States {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let names: Vec<String> = State::ALL
            .iter()
            .filter(|s| self.contains(**s))
            .map(|s| s.to_string())
            .collect();
        if names.is_empty() {
            f.write_str("no state of this FMU")
        } else {
            f.write_str(&names.join(", "))
        }
    }
}

use State::{Error, InitializationMode as Init, Instantiated, StepComplete, Terminated};

/// Every state an instance can be used in (all but `Fatal`).
const LIVE: States = States::of(&[Instantiated, Init, StepComplete, Terminated, Error]);
/// Where values can be read: not before initialization, and still after an error.
const READ: States = States::of(&[Init, StepComplete, Terminated, Error]);
/// Where values can be written (which variables, the table's causality decides).
const WRITE: States = States::of(&[Instantiated, Init, StepComplete]);

/// The fmi2 functions that take an instance, each with the states it is allowed in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Func {
    SetDebugLogging,
    FreeInstance,
    SetupExperiment,
    EnterInitializationMode,
    ExitInitializationMode,
    Terminate,
    Reset,
    GetReal,
    GetInteger,
    GetBoolean,
    GetString,
    SetReal,
    SetInteger,
    SetBoolean,
    SetString,
    GetFMUstate,
    SetFMUstate,
    FreeFMUstate,
    SerializedFMUstateSize,
    SerializeFMUstate,
    DeSerializeFMUstate,
    GetDirectionalDerivative,
    SetRealInputDerivatives,
    GetRealOutputDerivatives,
    DoStep,
    CancelStep,
    GetStatus,
    GetRealStatus,
    GetIntegerStatus,
    GetBooleanStatus,
    GetStringStatus,
}

impl Func {
    /// Every function, in declaration order.
    pub const ALL: [Func; 31] = [
        Func::SetDebugLogging,
        Func::FreeInstance,
        Func::SetupExperiment,
        Func::EnterInitializationMode,
        Func::ExitInitializationMode,
        Func::Terminate,
        Func::Reset,
        Func::GetReal,
        Func::GetInteger,
        Func::GetBoolean,
        Func::GetString,
        Func::SetReal,
        Func::SetInteger,
        Func::SetBoolean,
        Func::SetString,
        Func::GetFMUstate,
        Func::SetFMUstate,
        Func::FreeFMUstate,
        Func::SerializedFMUstateSize,
        Func::SerializeFMUstate,
        Func::DeSerializeFMUstate,
        Func::GetDirectionalDerivative,
        Func::SetRealInputDerivatives,
        Func::GetRealOutputDerivatives,
        Func::DoStep,
        Func::CancelStep,
        Func::GetStatus,
        Func::GetRealStatus,
        Func::GetIntegerStatus,
        Func::GetBooleanStatus,
        Func::GetStringStatus,
    ];

    /// The function whose C name is `name`, at compile time, so that an export names itself
    /// once (`Func::of_export(stringify!(fmi2DoStep))`); a name that is none of them does not
    /// compile.
    pub const fn of_export(name: &str) -> Func {
        let mut k = 0;
        while k < Func::ALL.len() {
            if same(Func::ALL[k].name().as_bytes(), name.as_bytes()) {
                return Func::ALL[k];
            }
            k += 1;
        }
        panic!("not the C name of an fmi2 function that takes an instance");
    }

    /// The C name, which starts every log message about the call.
    pub const fn name(self) -> &'static str {
        match self {
            Func::SetDebugLogging => "fmi2SetDebugLogging",
            Func::FreeInstance => "fmi2FreeInstance",
            Func::SetupExperiment => "fmi2SetupExperiment",
            Func::EnterInitializationMode => "fmi2EnterInitializationMode",
            Func::ExitInitializationMode => "fmi2ExitInitializationMode",
            Func::Terminate => "fmi2Terminate",
            Func::Reset => "fmi2Reset",
            Func::GetReal => "fmi2GetReal",
            Func::GetInteger => "fmi2GetInteger",
            Func::GetBoolean => "fmi2GetBoolean",
            Func::GetString => "fmi2GetString",
            Func::SetReal => "fmi2SetReal",
            Func::SetInteger => "fmi2SetInteger",
            Func::SetBoolean => "fmi2SetBoolean",
            Func::SetString => "fmi2SetString",
            Func::GetFMUstate => "fmi2GetFMUstate",
            Func::SetFMUstate => "fmi2SetFMUstate",
            Func::FreeFMUstate => "fmi2FreeFMUstate",
            Func::SerializedFMUstateSize => "fmi2SerializedFMUstateSize",
            Func::SerializeFMUstate => "fmi2SerializeFMUstate",
            Func::DeSerializeFMUstate => "fmi2DeSerializeFMUstate",
            Func::GetDirectionalDerivative => "fmi2GetDirectionalDerivative",
            Func::SetRealInputDerivatives => "fmi2SetRealInputDerivatives",
            Func::GetRealOutputDerivatives => "fmi2GetRealOutputDerivatives",
            Func::DoStep => "fmi2DoStep",
            Func::CancelStep => "fmi2CancelStep",
            Func::GetStatus => "fmi2GetStatus",
            Func::GetRealStatus => "fmi2GetRealStatus",
            Func::GetIntegerStatus => "fmi2GetIntegerStatus",
            Func::GetBooleanStatus => "fmi2GetBooleanStatus",
            Func::GetStringStatus => "fmi2GetStringStatus",
        }
    }

    /// The states the call is allowed in (FMI 2.0, section 4.2.4; Reference-FMUs' masks, with
    /// `Error` added where the standard lets a master inspect or recover).
    pub fn allowed(self) -> States {
        match self {
            Func::SetDebugLogging | Func::Reset => LIVE,
            Func::FreeInstance => States::of(&State::ALL),
            Func::SetupExperiment | Func::EnterInitializationMode => States::of(&[Instantiated]),
            Func::ExitInitializationMode => States::of(&[Init]),
            Func::Terminate | Func::DoStep => States::of(&[StepComplete]),
            Func::GetReal | Func::GetInteger | Func::GetBoolean | Func::GetString => READ,
            Func::SetReal | Func::SetInteger | Func::SetBoolean | Func::SetString => WRITE,
            // A state worth saving is one reached without error.
            Func::GetFMUstate => States::of(&[Instantiated, Init, StepComplete, Terminated]),
            // Freeing memory is harmless in every state, even after a fatal error.
            Func::FreeFMUstate => States::of(&State::ALL),
            Func::SetFMUstate
            | Func::SerializedFMUstateSize
            | Func::SerializeFMUstate
            | Func::DeSerializeFMUstate => LIVE,
            Func::GetDirectionalDerivative => READ,
            Func::SetRealInputDerivatives => WRITE,
            Func::GetRealOutputDerivatives => States::of(&[StepComplete, Terminated, Error]),
            // Only while an asynchronous step runs, and this FMU never runs one.
            Func::CancelStep => States::NONE,
            // The standard allows these in StepComplete, StepInProgress, StepFailed and
            // Terminated: of those, this FMU reaches StepComplete and Terminated. Not in
            // Error: a failed step answers fmi2Error, not a status to be queried.
            Func::GetStatus
            | Func::GetRealStatus
            | Func::GetIntegerStatus
            | Func::GetBooleanStatus
            | Func::GetStringStatus => States::of(&[StepComplete, Terminated]),
        }
    }
}

/// Byte-wise equality, usable in a `const fn`.
const fn same(a: &[u8], b: &[u8]) -> bool {
    if a.len() != b.len() {
        return false;
    }
    let mut i = 0;
    while i < a.len() {
        if a[i] != b[i] {
            return false;
        }
        i += 1;
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn masks_follow_the_standard_sequence() {
        assert!(Func::DoStep.allowed().contains(State::StepComplete));
        assert!(!Func::DoStep.allowed().contains(State::InitializationMode));
        assert!(!Func::SetReal.allowed().contains(State::Terminated));
        assert!(Func::GetReal.allowed().contains(State::Error));
        assert!(!Func::GetReal.allowed().contains(State::Instantiated));
        assert!(!Func::Reset.allowed().contains(State::Fatal));
        assert!(Func::FreeInstance.allowed().contains(State::Fatal));
        assert!(!Func::GetFMUstate.allowed().contains(State::Error));
        assert!(Func::SetFMUstate.allowed().contains(State::Error));
        assert_eq!(Func::CancelStep.allowed(), States::NONE);
        for f in [
            Func::GetStatus,
            Func::GetRealStatus,
            Func::GetIntegerStatus,
            Func::GetBooleanStatus,
            Func::GetStringStatus,
        ] {
            assert!(!f.allowed().contains(State::Error), "{}", f.name());
            assert!(f.allowed().contains(State::StepComplete), "{}", f.name());
            assert!(f.allowed().contains(State::Terminated), "{}", f.name());
        }
    }

    #[test]
    fn every_function_is_found_by_its_c_name_and_only_by_it() {
        for (k, f) in Func::ALL.iter().enumerate() {
            assert_eq!(Func::of_export(f.name()), *f);
            assert!(f.name().starts_with("fmi2"), "{}", f.name());
            assert!(
                Func::ALL[..k]
                    .iter()
                    .all(|g| g.name() != f.name() && g != f),
                "{} twice",
                f.name()
            );
        }
    }

    #[test]
    fn state_codes_round_trip() {
        for s in State::ALL {
            assert_eq!(State::from_u8(s as u8), Some(s));
        }
        assert_eq!(State::from_u8(6), None);
        assert_eq!(
            States::of(&[State::Instantiated, State::Error]).to_string(),
            "Instantiated, Error"
        );
    }
}
