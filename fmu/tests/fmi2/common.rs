//! Shared by the FMU integration tests: the **packaged** `InsCoast.fmu` (never the library
//! linked in), a collector of the FMU's log messages, value references from the table, the
//! in-process reference model, and raw fmi2 calls for what the `fmi` crate cannot express
//! (NULL pointers, wrong GUIDs, unsupported functions).

use std::ffi::{CString, c_void};
use std::sync::{Mutex, OnceLock};

use fmi::fmi2::binding::{self, Fmi2Binding};
use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{Common, InstanceCS};
use fmi::traits::FmiImport;
use inscoast::sim::Simulation;
use model_description::{Causality, Kind, Outputs, Parameters, VARIABLES, Value};

/// The packaged FMU, unzipped by the `fmi` crate; refuses a package older than the table.
pub fn import() -> Fmi2Import {
    install_logger();
    let path = inscoast_fmu::packaged_fmu_path().unwrap_or_else(|e| panic!("{e}"));
    let import: Fmi2Import = fmi::import::from_path(&path)
        .unwrap_or_else(|e| panic!("the fmi crate cannot import {}: {e}", path.display()));
    assert_eq!(
        import.model_description().guid,
        model_description::guid(),
        "{} is stale (its GUID is not the table's): run `cargo xtask fmu`",
        path.display()
    );
    import
}

// ---------------------------------------------------------------------------------------
// Log messages: the fmi crate forwards the FMU's logger calls to the `log` crate, with the
// instance name as target. Tests use unique instance names and read their own messages.
// ---------------------------------------------------------------------------------------

struct Capture;

static LINES: Mutex<Vec<(String, log::Level, String)>> = Mutex::new(Vec::new());

impl log::Log for Capture {
    fn enabled(&self, _: &log::Metadata<'_>) -> bool {
        true
    }

    fn log(&self, record: &log::Record<'_>) {
        if record.module_path() == Some("logger") {
            LINES.lock().unwrap().push((
                record.target().to_string(),
                record.level(),
                record.args().to_string(),
            ));
        }
    }

    fn flush(&self) {}
}

pub fn install_logger() {
    static ONCE: OnceLock<()> = OnceLock::new();
    ONCE.get_or_init(|| {
        log::set_logger(&Capture).expect("no other logger in the tests");
        log::set_max_level(log::LevelFilter::Trace);
    });
}

/// The messages logged so far by the instance called `name`.
pub fn messages(name: &str) -> Vec<(log::Level, String)> {
    LINES
        .lock()
        .unwrap()
        .iter()
        .filter(|(t, _, _)| t == name)
        .map(|(_, l, m)| (*l, m.clone()))
        .collect()
}

/// The last error message of instance `name`, which must contain every one of `parts`.
pub fn assert_logged(name: &str, parts: &[&str]) -> String {
    let msgs = messages(name);
    let (level, last) = msgs
        .iter()
        .rev()
        .find(|(l, _)| *l == log::Level::Error)
        .unwrap_or_else(|| panic!("instance {name} logged no error; it logged {msgs:?}"))
        .clone();
    assert_eq!(level, log::Level::Error);
    for p in parts {
        assert!(last.contains(p), "message of {name} lacks {p:?}: {last}");
    }
    last
}

// ---------------------------------------------------------------------------------------
// The table and the reference model.
// ---------------------------------------------------------------------------------------

pub fn vr(name: &str) -> u32 {
    model_description::by_name(name)
        .unwrap_or_else(|| panic!("{name} is not in the table"))
        .value_reference
}

fn output_rows(kind: Kind) -> Vec<u32> {
    VARIABLES
        .iter()
        .filter(|v| v.causality == Causality::Output && v.kind == kind)
        .map(|v| v.value_reference)
        .collect()
}

/// Every output of the in-process model, in table order, as bit patterns (Booleans 0/1).
pub fn reference_outputs(o: &Outputs) -> Vec<u64> {
    o.values()
        .iter()
        .map(|v| match v {
            Value::Real(x) => x.to_bits(),
            Value::Integer(i) => *i as u64,
            Value::Boolean(b) => u64::from(*b),
        })
        .collect()
}

/// Every output of an FMU instance, in table order, as bit patterns (Booleans 0/1).
pub fn fmu_outputs(inst: &mut InstanceCS) -> Vec<u64> {
    let reals = output_rows(Kind::Real);
    let bools = output_rows(Kind::Boolean);
    let mut r = vec![0.0; reals.len()];
    let mut b = vec![0; bools.len()];
    Common::get_real(inst, &reals, &mut r).expect("fmi2GetReal of the outputs");
    Common::get_boolean(inst, &bools, &mut b).expect("fmi2GetBoolean of the outputs");
    let (mut ri, mut bi) = (r.into_iter(), b.into_iter());
    VARIABLES
        .iter()
        .filter(|v| v.causality == Causality::Output)
        .map(|v| match v.kind {
            Kind::Boolean => bi.next().unwrap() as u64,
            _ => ri.next().unwrap().to_bits(),
        })
        .collect()
}

/// Names of the outputs that differ between two output vectors (for failure messages).
pub fn differing(a: &[u64], b: &[u64]) -> Vec<&'static str> {
    VARIABLES
        .iter()
        .filter(|v| v.causality == Causality::Output)
        .zip(a.iter().zip(b))
        .filter(|(_, (x, y))| x != y)
        .map(|(v, _)| v.name)
        .collect()
}

/// The in-process model with the default parameters and `seed`.
pub fn reference(seed: i32) -> Simulation {
    let params = Parameters {
        seed,
        ..Parameters::default()
    };
    Simulation::new(&params).expect("default parameters are valid")
}

/// An FMU instance set up at t = 0 with `seed`, in step mode.
pub fn started(import: &Fmi2Import, name: &str, seed: i32) -> InstanceCS {
    let mut inst = import
        .instantiate_cs(name, false, false)
        .unwrap_or_else(|e| panic!("fmi2Instantiate {name}: {e}"));
    Common::setup_experiment(&mut inst, None, 0.0, None).expect("fmi2SetupExperiment");
    Common::set_integer(&mut inst, &[vr("seed")], &[seed]).expect("set seed");
    Common::enter_initialization_mode(&mut inst).expect("fmi2EnterInitializationMode");
    Common::exit_initialization_mode(&mut inst).expect("fmi2ExitInitializationMode");
    inst
}

// ---------------------------------------------------------------------------------------
// Raw fmi2 calls through the binding the fmi crate loads from the extracted FMU.
// ---------------------------------------------------------------------------------------

pub const OK: binding::fmi2Status = binding::fmi2Status_fmi2OK;
pub const ERROR: binding::fmi2Status = binding::fmi2Status_fmi2Error;

/// The callbacks of a raw instance: the fmi crate's C logger, which forwards to `log`.
pub fn callbacks() -> Box<binding::fmi2CallbackFunctions> {
    Box::new(binding::fmi2CallbackFunctions {
        logger: Some(binding::logger::callback_logger_handler),
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: std::ptr::null_mut::<c_void>(),
    })
}

/// A component made by a raw fmi2Instantiate; freed on drop.
pub struct Raw {
    pub lib: Fmi2Binding,
    pub c: binding::fmi2Component,
    _callbacks: Box<binding::fmi2CallbackFunctions>,
}

impl Raw {
    /// fmi2Instantiate with the right GUID, Co-Simulation, logging off.
    pub fn new(import: &Fmi2Import, name: &str) -> Raw {
        let lib = import.binding("InsCoast").expect("load InsCoast.so");
        let cb = callbacks();
        let cname = CString::new(name).unwrap();
        let guid = CString::new(model_description::guid()).unwrap();
        // SAFETY: valid C strings and callbacks that outlive the component.
        let c = unsafe {
            lib.fmi2Instantiate(
                cname.as_ptr(),
                binding::fmi2Type_fmi2CoSimulation,
                guid.as_ptr(),
                std::ptr::null(),
                &*cb,
                0,
                0,
            )
        };
        assert!(!c.is_null(), "raw fmi2Instantiate {name} failed");
        Raw {
            lib,
            c,
            _callbacks: cb,
        }
    }

    /// Setup, enter and exit initialization: ready to step.
    pub fn start(&self) {
        // SAFETY: a live component.
        unsafe {
            assert_eq!(
                self.lib.fmi2SetupExperiment(self.c, 0, 0.0, 0.0, 0, 0.0),
                OK
            );
            assert_eq!(self.lib.fmi2EnterInitializationMode(self.c), OK);
            assert_eq!(self.lib.fmi2ExitInitializationMode(self.c), OK);
        }
    }
}

impl Drop for Raw {
    fn drop(&mut self) {
        // SAFETY: ours, freed once.
        unsafe { self.lib.fmi2FreeInstance(self.c) }
    }
}
