//! The FMI 2.0 vocabulary: the C types of `fmi2TypesPlatform.h` and `fmi2FunctionTypes.h`
//! (with the headers' widths: `fmi2Status`, `fmi2Type` and `fmi2StatusKind` are C enums,
//! `unsigned int`), the statuses this FMU returns, the status kinds, the logger and its
//! categories. Every C integer the API takes or gives is converted here, so the rest of the
//! crate sees Rust types only.

use std::ffi::{c_char, c_int, c_uint, c_void};

/// `fmi2Component`: what `fmi2Instantiate` hands out.
pub type Fmi2Component = *mut c_void;
/// `fmi2ComponentEnvironment`: the master's pointer, given back to its logger.
pub type Fmi2ComponentEnvironment = *mut c_void;
/// `fmi2FMUstate`: what `fmi2GetFMUstate` hands out.
pub type Fmi2FmuState = *mut c_void;
/// `fmi2Status` (a C enum).
pub type Fmi2Status = c_uint;
/// `fmi2Boolean`: `fmi2True` = 1, `fmi2False` = 0.
pub type Fmi2Boolean = c_int;
/// `fmi2Type` (a C enum): model exchange 0, co-simulation 1.
pub type Fmi2Type = c_uint;
/// `fmi2StatusKind` (a C enum).
pub type Fmi2StatusKind = c_uint;
/// `fmi2ValueReference`.
pub type Fmi2ValueReference = c_uint;
/// `fmi2Real`.
pub type Fmi2Real = f64;
/// `fmi2Integer`.
pub type Fmi2Integer = c_int;
/// `fmi2String`: a NUL-terminated C string.
pub type Fmi2String = *const c_char;
/// `fmi2Byte`: one byte of a serialized FMU state.
pub type Fmi2Byte = c_char;

/// `fmi2CallbackLogger`: `message` is a printf format, hence variadic.
pub type Fmi2CallbackLogger = unsafe extern "C" fn(
    Fmi2ComponentEnvironment,
    Fmi2String,
    Fmi2Status,
    Fmi2String,
    Fmi2String,
    ...
);

/// `fmi2CallbackFunctions`. The memory functions are not used
/// (`canNotUseMemoryManagementFunctions = true`).
#[repr(C)]
pub struct Fmi2CallbackFunctions {
    /// Where the FMU's log messages go.
    pub logger: Option<Fmi2CallbackLogger>,
    /// The master's `calloc` (unused).
    pub allocate_memory: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    /// The master's `free` (unused).
    pub free_memory: Option<unsafe extern "C" fn(*mut c_void)>,
    /// Called when an asynchronous step ends (unused: no step is asynchronous).
    pub step_finished: Option<unsafe extern "C" fn(Fmi2ComponentEnvironment, Fmi2Status)>,
    /// Given back to `logger` as its first argument.
    pub component_environment: Fmi2ComponentEnvironment,
}

/// `fmi2CoSimulation`, the only `fmi2Type` this FMU provides.
pub const FMI2_CO_SIMULATION: Fmi2Type = 1;

/// The `fmu_type` of `fmi2Instantiate` as text for a refusal.
pub fn fmu_type_name(fmu_type: Fmi2Type) -> String {
    if fmu_type == 0 {
        "fmi2ModelExchange".to_string()
    } else {
        fmu_type.to_string()
    }
}

/// fmi2Status values this FMU returns (it never returns Warning, Discard or Pending).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Status {
    /// `fmi2OK`.
    Ok = 0,
    /// `fmi2Error`: the call was refused; the instance is in the Error state.
    Error = 3,
    /// `fmi2Fatal`: an internal failure; only `fmi2FreeInstance` remains.
    Fatal = 4,
}

impl Status {
    /// The C value.
    pub fn to_c(self) -> Fmi2Status {
        self as Fmi2Status
    }
}

/// `fmi2StatusKind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StatusKind {
    /// `fmi2DoStepStatus`.
    DoStepStatus,
    /// `fmi2PendingStatus`.
    PendingStatus,
    /// `fmi2LastSuccessfulTime`.
    LastSuccessfulTime,
    /// `fmi2Terminated`.
    Terminated,
}

impl StatusKind {
    /// The kind a C value names, if any.
    pub fn from_c(kind: Fmi2StatusKind) -> Option<StatusKind> {
        match kind {
            0 => Some(StatusKind::DoStepStatus),
            1 => Some(StatusKind::PendingStatus),
            2 => Some(StatusKind::LastSuccessfulTime),
            3 => Some(StatusKind::Terminated),
            _ => None,
        }
    }

    /// The header's name.
    pub fn name(self) -> &'static str {
        match self {
            StatusKind::DoStepStatus => "fmi2DoStepStatus",
            StatusKind::PendingStatus => "fmi2PendingStatus",
            StatusKind::LastSuccessfulTime => "fmi2LastSuccessfulTime",
            StatusKind::Terminated => "fmi2Terminated",
        }
    }

    /// A C value as text: the header's name, or the number if it names no kind.
    pub fn describe(kind: Fmi2StatusKind) -> String {
        StatusKind::from_c(kind).map_or(kind.to_string(), |k| k.name().to_string())
    }
}

/// A flag argument (`loggingOn`, `stopTimeDefined`, …): any non-zero value is true, as C has it.
pub fn flag(x: Fmi2Boolean) -> bool {
    x != 0
}

/// A Boolean variable's value from C: exactly `fmi2True` (1) or `fmi2False` (0).
pub fn strict_boolean(x: Fmi2Boolean) -> Result<bool, String> {
    match x {
        0 => Ok(false),
        1 => Ok(true),
        _ => Err("must be fmi2True (1) or fmi2False (0)".into()),
    }
}

/// A Rust `bool` as `fmi2True`/`fmi2False`.
pub fn to_c_boolean(b: bool) -> Fmi2Boolean {
    Fmi2Boolean::from(b)
}

/// Where log messages go: the master's logger callback, or a test's collector.
pub trait Logger: Send + Sync {
    /// One message, with the status it reports and its category (one of [`LOG_CATEGORIES`]).
    fn log(&self, status: Status, category: &str, message: &str);
}

/// The log categories of FMI 2.0 section 2.2.4 that `fmi2SetDebugLogging` accepts. Errors are
/// logged whatever is switched on; `logEvents`/`logAll` add the progress messages.
pub const LOG_CATEGORIES: [&str; 10] = [
    "logEvents",
    "logSingularLinearSystems",
    "logNonlinearSystems",
    "logDynamicStateSelection",
    "logStatusWarning",
    "logStatusDiscard",
    "logStatusError",
    "logStatusFatal",
    "logStatusPending",
    "logAll",
];

/// fmi2SetDebugLogging's categories: whether they ask for the progress messages (`logEvents`,
/// `logAll`, or none named, which means all), or why they are refused.
pub fn events_wanted(categories: &[Option<&str>]) -> Result<bool, String> {
    for c in categories {
        match c {
            None => return Err("categories contains NULL: each must be a string".into()),
            Some(c) if !LOG_CATEGORIES.contains(c) => {
                return Err(format!(
                    "category {c:?} rejected: must be one of {}",
                    LOG_CATEGORIES.join(", ")
                ));
            }
            Some(_) => {}
        }
    }
    Ok(categories.is_empty()
        || categories
            .iter()
            .any(|c| matches!(c, Some("logEvents" | "logAll"))))
}

/// A [`Logger`] that keeps every message, for the crate's unit tests.
#[cfg(test)]
#[derive(Default)]
pub(crate) struct Collect(pub std::sync::Mutex<Vec<(Status, String)>>);

#[cfg(test)]
impl Logger for Collect {
    fn log(&self, status: Status, _category: &str, message: &str) {
        self.0.lock().unwrap().push((status, message.to_string()));
    }
}

#[cfg(test)]
impl Collect {
    /// The last message logged.
    pub fn last(&self) -> (Status, String) {
        self.0.lock().unwrap().last().cloned().unwrap()
    }
}
