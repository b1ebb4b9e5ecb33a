//! One FMU instance, in safe Rust: the FMI 2.0 state machine, the parameter and input values
//! (typed by the variable table), the wrapped [`Simulation`], the log and the FMU states.
//!
//! Every public method is one fmi2 function with C types already turned into Rust ones. It
//! first checks the state machine ([`Func::allowed`]), then its arguments against the table;
//! any refusal is logged as `"<fmi2Function>: <variable> = <value> rejected: <rule>"` and
//! answered with [`Status::Error`], after which the instance is in [`State::Error`] (as the
//! standard has it: only reading values, restoring a saved FMU state, `fmi2Reset` and
//! `fmi2FreeInstance` remain). No physics here: the model is [`Simulation`].

use std::sync::{Arc, OnceLock};

use inscoast::sim::Simulation;
use model_description::{
    Causality, Inputs, Kind, OUTPUT_COUNT, Outputs, Parameters, VARIABLES, Value, Variability,
    Variable,
};

use crate::machine::{Func, State};
use crate::snapshot::{self, Snapshot};

/// fmi2Status values this FMU returns (it never returns Warning, Discard or Pending).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(i32)]
pub enum Status {
    Ok = 0,
    Error = 3,
    Fatal = 4,
}

/// fmi2Type: only Co-Simulation is provided.
pub const FMI2_CO_SIMULATION: u32 = 1;

/// fmi2StatusKind.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StatusKind {
    DoStepStatus,
    PendingStatus,
    LastSuccessfulTime,
    Terminated,
}

impl StatusKind {
    pub fn from_c(kind: u32) -> Option<StatusKind> {
        match kind {
            0 => Some(StatusKind::DoStepStatus),
            1 => Some(StatusKind::PendingStatus),
            2 => Some(StatusKind::LastSuccessfulTime),
            3 => Some(StatusKind::Terminated),
            _ => None,
        }
    }

    fn name(self) -> &'static str {
        match self {
            StatusKind::DoStepStatus => "fmi2DoStepStatus",
            StatusKind::PendingStatus => "fmi2PendingStatus",
            StatusKind::LastSuccessfulTime => "fmi2LastSuccessfulTime",
            StatusKind::Terminated => "fmi2Terminated",
        }
    }
}

/// Where log messages go: the master's logger callback, or a test's collector.
pub trait Logger: Send + Sync {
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

/// The most IMU samples one fmi2DoStep performs (10⁷: about 12 s of work, 28 h of model
/// time at 100 Hz): a call must return in bounded time, so a longer step is refused with
/// the advice to split it.
pub const MAX_STEP_SAMPLES: u64 = 10_000_000;

/// Relative tolerance for comparing a communication point with the previous step's end.
const TIME_TOLERANCE: f64 = 1e-9;

fn time_tolerance(t: f64) -> f64 {
    TIME_TOLERANCE * t.abs().max(1.0)
}

/// Everything an FMU state saves: the state machine, the values set, the experiment and the
/// model. Cloning it is `fmi2GetFMUstate`.
#[derive(Debug, Clone)]
pub(crate) struct Core {
    pub state: State,
    pub params: Parameters,
    pub inputs: Inputs,
    pub start_time_s: f64,
    pub stop_time_s: Option<f64>,
    /// End of the last communication step (= start time before the first).
    pub time_s: f64,
    /// Built from `params` when first needed; dropped when a fixed parameter changes.
    pub sim: Option<Simulation>,
    /// The outputs of `sim` now, in table order, derived and checked on the first read;
    /// `None` after anything that changes them (every step). The deferred slots
    /// ([`deferred_slot`]) are valid only when `deferred_ready`.
    pub outputs: Option<[Value; OUTPUT_COUNT]>,
    /// Whether the deferred outputs in `outputs` have been evaluated.
    pub deferred_ready: bool,
}

impl Core {
    pub fn new() -> Self {
        Self {
            state: State::Instantiated,
            params: Parameters::default(),
            inputs: Inputs::default(),
            start_time_s: 0.0,
            stop_time_s: None,
            time_s: 0.0,
            sim: None,
            outputs: None,
            deferred_ready: false,
        }
    }
}

/// The outputs evaluated only when read (each costs microseconds of the companion).
const DEFERRED: [&str; 4] = ["p_hal_exceeded", "p_val_exceeded", "hpl_m", "vpl_m"];

/// One output row as the per-step check needs it.
struct OutputRow {
    name: &'static str,
    deferred: bool,
    probability: bool,
}

/// The output rows in slot order, built once from the table.
fn output_rows() -> &'static [OutputRow] {
    static ROWS: OnceLock<Vec<OutputRow>> = OnceLock::new();
    ROWS.get_or_init(|| {
        VARIABLES
            .iter()
            .filter(|v| v.causality == Causality::Output)
            .map(|v| OutputRow {
                name: v.name,
                deferred: DEFERRED.contains(&v.name),
                probability: v.name.starts_with("p_"),
            })
            .collect()
    })
}

/// Whether output slot `slot` is one of [`DEFERRED`].
fn deferred_slot(slot: usize) -> bool {
    output_rows()[slot].deferred
}

/// A table row found by value reference, with its position among the rows of its causality
/// (for outputs: the index into `Outputs::values`).
#[derive(Clone, Copy)]
struct Row {
    var: &'static Variable,
    /// `var.causality`, kept here so the per-value dispatch needs no second load.
    causality: Causality,
    slot: usize,
    /// An output evaluated only when read ([`DEFERRED`]).
    deferred: bool,
}

/// Table rows by (type, value reference), built once from the immutable table: one dense
/// array per type, indexed by value reference (they are small), so a get costs an index,
/// not a search.
fn lookup(kind: Kind, vr: u32) -> Option<Row> {
    static INDEX: OnceLock<[Vec<Option<Row>>; 3]> = OnceLock::new();
    let index = INDEX.get_or_init(|| {
        let mut index: [Vec<Option<Row>>; 3] = Default::default();
        for (i, var) in VARIABLES.iter().enumerate() {
            let slot = VARIABLES[..i]
                .iter()
                .filter(|o| o.causality == var.causality)
                .count();
            let table = &mut index[var.kind as usize];
            let at = var.value_reference as usize;
            if table.len() <= at {
                table.resize(at + 1, None);
            }
            table[at] = Some(Row {
                var,
                causality: var.causality,
                slot,
                deferred: var.causality == Causality::Output && DEFERRED.contains(&var.name),
            });
        }
        index
    });
    index[kind as usize].get(vr as usize).copied().flatten()
}

fn kind_name(kind: Kind) -> &'static str {
    match kind {
        Kind::Real => "Real",
        Kind::Integer => "Integer",
        Kind::Boolean => "Boolean",
    }
}

fn no_variable(kind: Kind, vr: u32) -> String {
    format!(
        "value reference {vr} rejected: no {} variable has it (see modelDescription.xml)",
        kind_name(kind)
    )
}

/// A C fmi2Boolean as a table value: exactly fmi2True (1) or fmi2False (0).
fn boolean(x: i32) -> Result<Value, String> {
    match x {
        0 => Ok(Value::Boolean(false)),
        1 => Ok(Value::Boolean(true)),
        _ => Err("must be fmi2True (1) or fmi2False (0)".into()),
    }
}

/// When the outputs are derived (on the first read after a step; the deferred ones on the
/// first read of one of them): a non-finite output, or a probability outside [0, 1], ends
/// the reading call with fmi2Error (the instance goes to Error, as the standard prescribes)
/// and a message naming the output and the parameter most likely to blame, never a NaN
/// with fmi2OK. The outputs stay underived, so every later read is refused the same way.
fn check_outputs(o: &[Value; OUTPUT_COUNT], deferred: bool, p: &Parameters) -> Outcome {
    let bad = output_rows()
        .iter()
        .zip(o)
        .filter(|(row, _)| row.deferred == deferred)
        .find_map(|(row, value)| match *value {
            Value::Real(x) if !x.is_finite() => Some((row.name, x, "must be finite")),
            Value::Real(x) if row.probability && !(0.0..=1.0).contains(&x) => {
                Some((row.name, x, "a probability must lie in [0, 1]"))
            }
            _ => None,
        });
    match bad {
        None => Ok(()),
        Some((name, x, rule)) => Err(format!(
            "output {name} = {x} rejected: {rule}; the model left the range it can represent ({})",
            match p.likely_culprit() {
                Some(c) => format!("likely parameter: {c}"),
                None => "with the default parameters: shorten the coast".to_string(),
            }
        )),
    }
}

/// The result of a call body: `Err` carries the message after the function name.
type Outcome<T = ()> = Result<T, String>;

/// One FMU instance.
pub struct Instance {
    name: String,
    logger: Arc<dyn Logger>,
    /// loggingOn of fmi2Instantiate, restored by fmi2Reset.
    initial_events_on: bool,
    events_on: bool,
    core: Core,
}

impl std::fmt::Debug for Instance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Instance")
            .field("name", &self.name)
            .field("state", &self.core.state)
            .field("time_s", &self.core.time_s)
            .finish_non_exhaustive()
    }
}

impl Instance {
    /// fmi2Instantiate. `None` (after logging why) for a missing or empty instance name, a
    /// model-exchange request or a GUID other than this FMU's.
    pub fn instantiate(
        name: Option<&str>,
        fmu_type: u32,
        guid: Option<&str>,
        logger: Arc<dyn Logger>,
        logging_on: bool,
    ) -> Option<Instance> {
        let refuse = |msg: String| {
            logger.log(
                Status::Error,
                "logStatusError",
                &format!("fmi2Instantiate: {msg}"),
            );
            None
        };
        let name = match name {
            None => return refuse("instanceName = NULL rejected: must be a string".into()),
            Some(n) if n.trim().is_empty() => {
                return refuse(format!(
                    "instanceName = {n:?} rejected: must contain a non-blank character"
                ));
            }
            Some(n) => n,
        };
        if fmu_type != FMI2_CO_SIMULATION {
            let what = if fmu_type == 0 {
                "fmi2ModelExchange".to_string()
            } else {
                fmu_type.to_string()
            };
            return refuse(format!(
                "fmuType = {what} rejected: this FMU provides Co-Simulation only (fmi2CoSimulation = 1)"
            ));
        }
        let expected = model_description::guid();
        match guid {
            None => {
                return refuse(
                    "fmuGUID = NULL rejected: must be the GUID of modelDescription.xml".into(),
                );
            }
            Some(g) if g != expected => {
                return refuse(format!(
                    "fmuGUID = {g:?} rejected: must equal this binary's GUID {expected} (modelDescription.xml and binary do not match)"
                ));
            }
            Some(_) => {}
        }
        let inst = Instance {
            name: name.to_string(),
            logger,
            initial_events_on: logging_on,
            events_on: logging_on,
            core: Core::new(),
        };
        inst.event(format_args!("fmi2Instantiate: instance {name:?} created"));
        Some(inst)
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn state(&self) -> State {
        self.core.state
    }

    /// Time at the end of the last communication step (s).
    pub fn time_s(&self) -> f64 {
        self.core.time_s
    }

    /// A progress message, only when debug logging is on.
    fn event(&self, args: std::fmt::Arguments<'_>) {
        if self.events_on {
            self.logger.log(Status::Ok, "logEvents", &args.to_string());
        }
    }

    /// Logs a refused call and moves to the error state.
    pub fn fail(&mut self, f: Func, message: &str) -> Status {
        self.logger.log(
            Status::Error,
            "logStatusError",
            &format!("{}: {message}", f.name()),
        );
        if self.core.state != State::Fatal {
            self.core.state = State::Error;
        }
        Status::Error
    }

    /// An internal failure (a caught panic): logged, and the instance is unusable.
    pub fn fatal(&mut self, f: Func, message: &str) -> Status {
        self.core.state = State::Fatal;
        self.logger.log(
            Status::Fatal,
            "logStatusFatal",
            &format!(
                "{}: internal error, instance unusable (only fmi2FreeInstance remains): {message}",
                f.name()
            ),
        );
        Status::Fatal
    }

    /// The state check every call starts with.
    fn check_state(&self, f: Func) -> Outcome {
        let s = self.core.state;
        if f.allowed().contains(s) {
            Ok(())
        } else {
            Err(format!(
                "not allowed in state {s} (allowed in: {})",
                f.allowed()
            ))
        }
    }

    /// Runs a call: state check, then `body`; a refusal is logged and moves to `Error`.
    fn call<T>(
        &mut self,
        f: Func,
        body: impl FnOnce(&mut Self) -> Outcome<T>,
    ) -> Result<T, Status> {
        let result = self.check_state(f).and_then(|()| body(self));
        result.map_err(|msg| self.fail(f, &msg))
    }

    fn status(r: Result<(), Status>) -> Status {
        r.err().unwrap_or(Status::Ok)
    }

    /// For a pointer argument the C side found NULL although its length is not zero.
    pub fn null_argument(&mut self, f: Func, argument: &str) -> Status {
        let check = self.check_state(f);
        let msg = match check {
            Err(m) => m,
            Ok(()) => format!("{argument} = NULL rejected: must point to the values"),
        };
        self.fail(f, &msg)
    }

    /// fmi2SetDebugLogging.
    pub fn set_debug_logging(&mut self, logging_on: bool, categories: &[Option<&str>]) -> Status {
        Self::status(self.call(Func::SetDebugLogging, |s| {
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
            let events = categories.is_empty()
                || categories
                    .iter()
                    .any(|c| matches!(c, Some("logEvents" | "logAll")));
            s.events_on = logging_on && events;
            Ok(())
        }))
    }

    /// fmi2SetupExperiment. The tolerance is ignored: the model steps on its fixed IMU grid.
    pub fn setup_experiment(&mut self, start_time_s: f64, stop_time_s: Option<f64>) -> Status {
        Self::status(self.call(Func::SetupExperiment, |s| {
            if !start_time_s.is_finite() {
                return Err(format!(
                    "startTime = {start_time_s} rejected: must be finite"
                ));
            }
            if let Some(stop) = stop_time_s
                && (!stop.is_finite() || stop < start_time_s)
            {
                return Err(format!(
                    "stopTime = {stop} rejected: must be finite and >= startTime = {start_time_s}"
                ));
            }
            s.core.start_time_s = start_time_s;
            s.core.stop_time_s = stop_time_s;
            s.core.time_s = start_time_s;
            Ok(())
        }))
    }

    /// fmi2EnterInitializationMode.
    pub fn enter_initialization_mode(&mut self) -> Status {
        Self::status(self.call(Func::EnterInitializationMode, |s| {
            s.core.state = State::InitializationMode;
            Ok(())
        }))
    }

    /// The simulation of the current parameters, built on first use.
    fn sim(&mut self) -> Outcome<&mut Simulation> {
        if self.core.sim.is_none() {
            let sim = Simulation::new(&self.core.params).map_err(|e| e.to_string())?;
            self.core.sim = Some(sim);
            self.core.outputs = None;
        }
        Ok(self.core.sim.as_mut().expect("just built"))
    }

    /// The outputs now; with `deferred`, the deferred ones too (evaluated on their first
    /// read and checked).
    fn outputs(&mut self, deferred: bool) -> Outcome<&[Value; OUTPUT_COUNT]> {
        if self.core.outputs.is_none() {
            if self.core.state == State::Error && self.core.sim.is_none() {
                return Err("no outputs: the error came before the model was built".into());
            }
            let o = self.sim()?.immediate_outputs().values();
            check_outputs(&o, false, &self.core.params)?;
            self.core.outputs = Some(o);
            self.core.deferred_ready = false;
        }
        if deferred && !self.core.deferred_ready {
            let core = &mut self.core;
            let (Some(sim), Some(values)) = (core.sim.as_ref(), core.outputs.as_mut()) else {
                return Err("internal: outputs without a model".into());
            };
            let d = sim.deferred_outputs();
            let all = Outputs {
                p_hal_exceeded: d.p_hal_exceeded,
                p_val_exceeded: d.p_val_exceeded,
                hpl_m: d.hpl_m,
                vpl_m: d.vpl_m,
                ..Outputs::default()
            }
            .values();
            for (slot, v) in all.into_iter().enumerate() {
                if deferred_slot(slot) {
                    values[slot] = v;
                }
            }
            check_outputs(values, true, &core.params)?;
            core.deferred_ready = true;
        }
        Ok(self.core.outputs.as_ref().expect("just computed"))
    }

    /// fmi2ExitInitializationMode: the model is built (cross-parameter rules are checked
    /// here) and takes the inputs.
    pub fn exit_initialization_mode(&mut self) -> Status {
        Self::status(self.call(Func::ExitInitializationMode, |s| {
            let inputs = s.core.inputs.clone();
            s.sim()?.set_inputs(&inputs);
            s.core.time_s = s.core.start_time_s;
            s.core.state = State::StepComplete;
            s.event(format_args!(
                "fmi2ExitInitializationMode: model built, t = {} s",
                s.core.time_s
            ));
            Ok(())
        }))
    }

    /// fmi2Terminate.
    pub fn terminate(&mut self) -> Status {
        Self::status(self.call(Func::Terminate, |s| {
            s.core.state = State::Terminated;
            s.event(format_args!("fmi2Terminate: at t = {} s", s.core.time_s));
            Ok(())
        }))
    }

    /// fmi2Reset: as if just instantiated, every variable at its start value.
    pub fn reset(&mut self) -> Status {
        Self::status(self.call(Func::Reset, |s| {
            s.core = Core::new();
            s.events_on = s.initial_events_on;
            s.event(format_args!("fmi2Reset: back to Instantiated"));
            Ok(())
        }))
    }

    /// fmi2DoStep: from `t_s` (which must be where the previous step ended) to `t_s + h_s`.
    pub fn do_step(&mut self, t_s: f64, h_s: f64) -> Status {
        Self::status(self.call(Func::DoStep, |s| {
            if !t_s.is_finite() {
                return Err(format!(
                    "currentCommunicationPoint = {t_s} rejected: must be finite"
                ));
            }
            if !(h_s.is_finite() && h_s > 0.0) {
                return Err(format!(
                    "communicationStepSize = {h_s} rejected: must be finite and > 0"
                ));
            }
            let now = s.core.time_s;
            let tol = time_tolerance(now);
            if (t_s - now).abs() > tol {
                return Err(format!(
                    "currentCommunicationPoint = {t_s} rejected: must equal the end of the previous step, {now} s (to within {tol:e} s)"
                ));
            }
            let end = t_s + h_s;
            // At a large time a small step is lost to rounding (t + h = t) or changed by
            // it; either would let the model's time and the master's drift apart.
            if end <= t_s || ((end - t_s) - h_s).abs() > 1e-3 * h_s {
                return Err(format!(
                    "communicationStepSize = {h_s} rejected: at currentCommunicationPoint = {t_s} s it is below the time resolution of a double ({:e} s), so the step cannot advance time exactly",
                    end - t_s
                ));
            }
            if let Some(stop) = s.core.stop_time_s
                && end > stop + time_tolerance(stop)
            {
                return Err(format!(
                    "communicationStepSize = {h_s} rejected: the step would end at {end} s, after stopTime = {stop} s"
                ));
            }
            let start = s.core.start_time_s;
            let core = &mut s.core;
            let sim = core
                .sim
                .as_mut()
                .ok_or("internal: no model in StepComplete")?;
            let samples = sim
                .samples_at(end - start)
                .saturating_sub(sim.run().samples_done());
            if !(end - start).is_finite() || samples > MAX_STEP_SAMPLES {
                return Err(format!(
                    "communicationStepSize = {h_s} rejected: the step needs {} IMU samples, more than the {MAX_STEP_SAMPLES} one call performs (split it into shorter steps)",
                    if (end - start).is_finite() {
                        samples.to_string()
                    } else {
                        "infinitely many".to_string()
                    }
                ));
            }
            sim.set_inputs(&core.inputs);
            sim.advance_to(end - start).map_err(|e| e.to_string())?;
            // The outputs are derived when read; their cheap precondition, a finite INS
            // state, is checked after every step, so a step that left f64 is refused here.
            let ins = sim.run().ins();
            let finite = [ins.lat_rad, ins.lon_rad, ins.height_m]
                .iter()
                .chain(ins.vel_ned_mps.iter())
                .chain(ins.q_nb.coords.iter())
                .all(|x| x.is_finite());
            if !finite {
                return Err(format!(
                    "outputs pos_err_*_m, vel_err_*_mps and att_err_*_deg rejected at t = {end} s: the INS state must be finite; the model left the range it can represent ({})",
                    match core.params.likely_culprit() {
                        Some(c) => format!("likely parameter: {c}"),
                        None => "with the default parameters: shorten the coast".to_string(),
                    }
                ));
            }
            core.time_s = end;
            // Derived and checked on the first read, so a step nobody reads costs no more
            // than the model's samples.
            core.outputs = None;
            core.deferred_ready = false;
            Ok(())
        }))
    }

    /// May `var` be set now? Outputs never; fixed parameters only before initialization ends.
    fn check_settable(&self, var: &Variable) -> Outcome {
        match (var.causality, var.variability) {
            (Causality::Output, _) => Err(format!("{} is an output and cannot be set", var.name)),
            (Causality::Parameter, Variability::Fixed)
                if !matches!(
                    self.core.state,
                    State::Instantiated | State::InitializationMode
                ) =>
            {
                Err(format!(
                    "{} is a fixed parameter: it can only be set before fmi2ExitInitializationMode (state is {})",
                    var.name, self.core.state
                ))
            }
            _ => Ok(()),
        }
    }

    /// Validates every (vr, value) first and then applies them all, so a refused call
    /// changes nothing.
    fn set_values<T: Copy + std::fmt::Display>(
        &mut self,
        f: Func,
        kind: Kind,
        vrs: &[u32],
        values: &[T],
        convert: impl Fn(T) -> Result<Value, String>,
    ) -> Status {
        Self::status(self.call(f, |s| {
            if vrs.len() != values.len() {
                return Err(format!(
                    "nvr = {} but {} values given",
                    vrs.len(),
                    values.len()
                ));
            }
            for (&vr, &raw) in vrs.iter().zip(values) {
                let var = lookup(kind, vr).ok_or_else(|| no_variable(kind, vr))?.var;
                s.check_settable(var)?;
                let value = convert(raw)
                    .map_err(|rule| format!("{} = {raw} rejected: {rule}", var.name))?;
                if let Value::Real(x) = value
                    && !x.is_finite()
                {
                    return Err(format!("{} = {x} rejected: must be finite", var.name));
                }
                var.check(value).map_err(|e| e.to_string())?;
            }
            let mut params_changed = false;
            for (&vr, &raw) in vrs.iter().zip(values) {
                let var = lookup(kind, vr).expect("checked above").var;
                let value = convert(raw).expect("checked above");
                let applied = match var.causality {
                    Causality::Parameter => {
                        params_changed = true;
                        s.core.params.set(var.name, value)
                    }
                    Causality::Input => s.core.inputs.set(var.name, value),
                    Causality::Output => unreachable!("refused above"),
                };
                applied.map_err(|e| e.to_string())?;
            }
            if params_changed {
                if s.core.state == State::StepComplete {
                    // Only tunable parameters get here: the model takes them as they are.
                    let p = s.core.params.clone();
                    if let Some(sim) = s.core.sim.as_mut() {
                        sim.set_tunable(&p);
                    }
                } else {
                    s.core.sim = None;
                }
                s.core.outputs = None;
            }
            Ok(())
        }))
    }

    fn get_values<T>(
        &mut self,
        f: Func,
        kind: Kind,
        vrs: &[u32],
        out: &mut [T],
        convert: impl Fn(Value) -> T,
    ) -> Status {
        Self::status(self.call(f, |s| {
            if vrs.len() != out.len() {
                return Err(format!(
                    "nvr = {} but {} values given",
                    vrs.len(),
                    out.len()
                ));
            }
            // The per-step read, outputs first: computed once per step, then copied; the
            // deferred ones are evaluated when the first of them is asked for.
            let mut done = 0;
            while let Some(Row {
                causality: Causality::Output,
                ..
            }) = vrs.get(done).and_then(|&vr| lookup(kind, vr))
            {
                if s.core.outputs.is_none() {
                    s.outputs(false)?;
                }
                let ready = s.core.deferred_ready;
                let Some(outputs) = s.core.outputs.as_ref() else {
                    break;
                };
                let mut wants_deferred = false;
                for (&vr, dest) in vrs.iter().zip(out.iter_mut()).skip(done) {
                    match lookup(kind, vr) {
                        Some(Row {
                            causality: Causality::Output,
                            slot,
                            deferred,
                            ..
                        }) if ready || !deferred => *dest = convert(outputs[slot]),
                        Some(Row {
                            causality: Causality::Output,
                            ..
                        }) => {
                            wants_deferred = true;
                            break;
                        }
                        _ => break,
                    }
                    done += 1;
                }
                if !wants_deferred {
                    break;
                }
                s.outputs(true)?;
            }
            for (&vr, dest) in vrs.iter().zip(out.iter_mut()).skip(done) {
                let Row { var, slot, .. } =
                    lookup(kind, vr).ok_or_else(|| no_variable(kind, vr))?;
                let value = match var.causality {
                    Causality::Parameter => s.core.params.get(var.name),
                    Causality::Input => s.core.inputs.get(var.name),
                    Causality::Output => {
                        // Computed once per step, on the first read.
                        let deferred = deferred_slot(slot) && !s.core.deferred_ready;
                        if s.core.outputs.is_none() || deferred {
                            s.outputs(deferred)?;
                        }
                        s.core.outputs.as_ref().map(|o| o[slot])
                    }
                };
                *dest =
                    convert(value.ok_or_else(|| format!("internal: {} has no value", var.name))?);
            }
            Ok(())
        }))
    }

    pub fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> Status {
        self.get_values(Func::GetReal, Kind::Real, vrs, out, |v| match v {
            Value::Real(x) => x,
            _ => f64::NAN,
        })
    }

    pub fn get_integer(&mut self, vrs: &[u32], out: &mut [i32]) -> Status {
        self.get_values(Func::GetInteger, Kind::Integer, vrs, out, |v| match v {
            Value::Integer(i) => i,
            _ => 0,
        })
    }

    pub fn get_boolean(&mut self, vrs: &[u32], out: &mut [i32]) -> Status {
        self.get_values(Func::GetBoolean, Kind::Boolean, vrs, out, |v| {
            i32::from(matches!(v, Value::Boolean(true)))
        })
    }

    /// fmi2GetString: there are no String variables, so any value reference is refused.
    pub fn get_string(&mut self, vrs: &[u32]) -> Status {
        self.strings(Func::GetString, vrs)
    }

    /// fmi2SetString: as [`Instance::get_string`].
    pub fn set_string(&mut self, vrs: &[u32]) -> Status {
        self.strings(Func::SetString, vrs)
    }

    fn strings(&mut self, f: Func, vrs: &[u32]) -> Status {
        Self::status(self.call(f, |_| match vrs.first() {
            None => Ok(()),
            Some(vr) => Err(format!(
                "value reference {vr} rejected: this FMU has no String variables"
            )),
        }))
    }

    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Status {
        self.set_values(Func::SetReal, Kind::Real, vrs, values, |x| {
            Ok(Value::Real(x))
        })
    }

    pub fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Status {
        self.set_values(Func::SetInteger, Kind::Integer, vrs, values, |i| {
            Ok(Value::Integer(i))
        })
    }

    pub fn set_boolean(&mut self, vrs: &[u32], values: &[i32]) -> Status {
        self.set_values(Func::SetBoolean, Kind::Boolean, vrs, values, boolean)
    }

    /// fmi2GetFMUstate.
    pub fn get_fmu_state(&mut self) -> Result<Snapshot, Status> {
        self.call(Func::GetFMUstate, |s| Ok(Snapshot::new(s.core.clone())))
    }

    /// fmi2GetFMUstate on a state given back for reuse: overwritten in place.
    pub fn update_fmu_state(&mut self, snapshot: &mut Snapshot) -> Status {
        Self::status(self.call(Func::GetFMUstate, |s| {
            *snapshot = Snapshot::new(s.core.clone());
            Ok(())
        }))
    }

    /// fmi2SetFMUstate: everything saved comes back, the state machine's state included.
    pub fn set_fmu_state(&mut self, snapshot: &Snapshot) -> Status {
        Self::status(self.call(Func::SetFMUstate, |s| {
            s.core = snapshot.core().clone();
            s.event(format_args!(
                "fmi2SetFMUstate: restored, state {}, t = {} s",
                s.core.state, s.core.time_s
            ));
            Ok(())
        }))
    }

    /// fmi2FreeFMUstate: only the state check; the caller drops the snapshot.
    pub fn free_fmu_state(&mut self) -> Status {
        Self::status(self.call(Func::FreeFMUstate, |_| Ok(())))
    }

    /// fmi2SerializedFMUstateSize.
    pub fn serialized_fmu_state_size(&mut self, snapshot: &Snapshot) -> Result<usize, Status> {
        self.call(Func::SerializedFMUstateSize, |_| Ok(snapshot.bytes().len()))
    }

    /// fmi2SerializeFMUstate: `out` must have exactly the size announced.
    pub fn serialize_fmu_state(&mut self, snapshot: &Snapshot, out: &mut [u8]) -> Status {
        Self::status(self.call(Func::SerializeFMUstate, |_| {
            let bytes = snapshot.bytes();
            if out.len() != bytes.len() {
                return Err(format!(
                    "size = {} rejected: must be the value fmi2SerializedFMUstateSize returned, {}",
                    out.len(),
                    bytes.len()
                ));
            }
            out.copy_from_slice(bytes);
            Ok(())
        }))
    }

    /// fmi2DeSerializeFMUstate: a corrupted, truncated or foreign blob is refused.
    pub fn deserialize_fmu_state(&mut self, bytes: &[u8]) -> Result<Snapshot, Status> {
        self.call(Func::DeSerializeFMUstate, |_| {
            snapshot::decode(bytes)
                .map(Snapshot::new)
                .map_err(|e| format!("serializedState ({} bytes) rejected: {e}", bytes.len()))
        })
    }

    /// fmi2CancelStep: never allowed, since no asynchronous step ever runs.
    pub fn cancel_step(&mut self) -> Status {
        self.fail(
            Func::CancelStep,
            "refused: no asynchronous step is running (canRunAsynchronuously = false), so there is nothing to cancel",
        )
    }

    /// A function this FMU declares it does not provide: always refused, with the reason.
    pub fn unsupported(&mut self, f: Func, why: &str) -> Status {
        Self::status(self.call(f, |_| Err(format!("not supported: {why}"))))
    }

    /// fmi2GetStatus: only fmi2DoStepStatus, which is the last step's status (always
    /// fmi2OK, since a step either completes or errs).
    pub fn get_status(&mut self, kind: u32) -> Result<Status, Status> {
        self.status_query(Func::GetStatus, kind, StatusKind::DoStepStatus, |_| {
            Status::Ok
        })
    }

    /// fmi2GetRealStatus: fmi2LastSuccessfulTime.
    pub fn get_real_status(&mut self, kind: u32) -> Result<f64, Status> {
        self.status_query(
            Func::GetRealStatus,
            kind,
            StatusKind::LastSuccessfulTime,
            |s| s.core.time_s,
        )
    }

    /// fmi2GetBooleanStatus: fmi2Terminated, always false (the model never asks to stop).
    pub fn get_boolean_status(&mut self, kind: u32) -> Result<bool, Status> {
        self.status_query(Func::GetBooleanStatus, kind, StatusKind::Terminated, |_| {
            false
        })
    }

    /// fmi2GetIntegerStatus: FMI 2.0 defines no integer status.
    pub fn get_integer_status(&mut self, kind: u32) -> Status {
        let k = StatusKind::from_c(kind).map_or(kind.to_string(), |k| k.name().to_string());
        self.unsupported(
            Func::GetIntegerStatus,
            &format!("status kind {k}: FMI 2.0 defines no integer status"),
        )
    }

    /// fmi2GetStringStatus: fmi2PendingStatus exists only while a step is pending, and this
    /// FMU never returns fmi2Pending.
    pub fn get_string_status(&mut self, kind: u32) -> Status {
        let k = StatusKind::from_c(kind).map_or(kind.to_string(), |k| k.name().to_string());
        self.unsupported(
            Func::GetStringStatus,
            &format!("status kind {k}: no asynchronous step is ever pending (canRunAsynchronuously = false)"),
        )
    }

    fn status_query<T>(
        &mut self,
        f: Func,
        kind: u32,
        wanted: StatusKind,
        value: impl FnOnce(&Self) -> T,
    ) -> Result<T, Status> {
        self.call(f, |s| match StatusKind::from_c(kind) {
            Some(k) if k == wanted => Ok(value(s)),
            Some(k) => Err(format!(
                "status kind {} rejected: {} answers only {}",
                k.name(),
                f.name(),
                wanted.name()
            )),
            None => Err(format!(
                "status kind {kind} rejected: not an fmi2StatusKind"
            )),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    #[derive(Default)]
    struct Collect(Mutex<Vec<(Status, String)>>);

    impl Logger for Collect {
        fn log(&self, status: Status, _category: &str, message: &str) {
            self.0.lock().unwrap().push((status, message.to_string()));
        }
    }

    fn vr(name: &str) -> u32 {
        model_description::by_name(name).unwrap().value_reference
    }

    fn new() -> (Instance, Arc<Collect>) {
        let log = Arc::new(Collect::default());
        let guid = model_description::guid();
        let i = Instance::instantiate(
            Some("t"),
            FMI2_CO_SIMULATION,
            Some(&guid),
            log.clone(),
            false,
        )
        .unwrap();
        (i, log)
    }

    fn last(log: &Collect) -> String {
        log.0.lock().unwrap().last().unwrap().1.clone()
    }

    #[test]
    fn instantiate_refuses_with_a_message() {
        let log = Arc::new(Collect::default());
        let guid = model_description::guid();
        assert!(Instance::instantiate(Some("a"), 0, Some(&guid), log.clone(), false).is_none());
        assert!(last(&log).contains("fmuType = fmi2ModelExchange"));
        assert!(Instance::instantiate(Some("a"), 1, Some("{x}"), log.clone(), false).is_none());
        assert!(last(&log).contains("fmuGUID"));
        assert!(Instance::instantiate(Some(" "), 1, Some(&guid), log.clone(), false).is_none());
        assert!(last(&log).contains("instanceName"));
        assert!(Instance::instantiate(None, 1, Some(&guid), log.clone(), false).is_none());
    }

    #[test]
    fn value_references_are_small_enough_for_the_dense_index() {
        // The index allocates up to the largest value reference per type.
        assert!(VARIABLES.iter().all(|v| v.value_reference < 4096));
    }

    #[test]
    fn lookup_finds_every_row_and_nothing_else() {
        for v in VARIABLES {
            assert_eq!(lookup(v.kind, v.value_reference).unwrap().var.name, v.name);
        }
        let h = lookup(Kind::Real, vr("pos_err_h_m")).unwrap();
        let o = model_description::Outputs {
            pos_err_h_m: 3.25,
            ..Default::default()
        };
        assert_eq!(o.values()[h.slot], Value::Real(3.25));
        assert!(lookup(Kind::Real, 99_999).is_none());
        let seed = vr("seed");
        assert!(lookup(Kind::Real, seed).is_none(), "seed is an Integer");
    }

    #[test]
    fn values_are_checked_and_a_refusal_changes_nothing() {
        let (mut i, log) = new();
        let sigma = vr("init_pos_sigma_m");
        let lat = vr("latitude_deg");
        assert_eq!(i.set_real(&[lat, sigma], &[10.0, -1.0]), Status::Error);
        let msg = last(&log);
        assert!(
            msg.starts_with("fmi2SetReal: init_pos_sigma_m = -1 rejected"),
            "{msg}"
        );
        assert_eq!(i.state(), State::Error);
        assert_eq!(
            i.core.params.latitude_deg,
            Parameters::default().latitude_deg
        );
        assert_eq!(i.reset(), Status::Ok);
        assert_eq!(i.state(), State::Instantiated);
    }

    #[test]
    fn mixed_reads_of_outputs_parameters_and_inputs_agree_with_single_reads() {
        let (mut i, _) = new();
        i.setup_experiment(0.0, None);
        i.enter_initialization_mode();
        i.exit_initialization_mode();
        i.do_step(0.0, 0.5);
        let names = [
            "pos_err_h_m",
            "latitude_deg",
            "pos_err_n_m",
            "truth_fz_mps2",
            "hal_m",
        ];
        let vrs: Vec<u32> = names.iter().map(|n| vr(n)).collect();
        // Outputs first (the fast path, then the general one) and a parameter first.
        for order in [vrs.clone(), vrs.iter().rev().copied().collect()] {
            let mut all = vec![0.0; order.len()];
            assert_eq!(i.get_real(&order, &mut all), Status::Ok);
            for (v, x) in order.iter().zip(&all) {
                let mut one = [0.0];
                assert_eq!(i.get_real(&[*v], &mut one), Status::Ok);
                assert_eq!(one[0].to_bits(), x.to_bits(), "vr {v}");
            }
            i.do_step(i.time_s(), 0.5);
        }
        let mut x = [0.0];
        i.get_real(&[vr("latitude_deg")], &mut x);
        assert_eq!(x[0], Parameters::default().latitude_deg);
    }

    #[test]
    fn a_non_finite_output_is_refused_when_read_and_on_every_later_read() {
        let (mut i, log) = new();
        i.setup_experiment(0.0, None);
        i.enter_initialization_mode();
        i.exit_initialization_mode();
        assert_eq!(i.do_step(0.0, 0.01), Status::Ok);
        // An INS velocity beyond f64 after the step: the outputs derived from it are not
        // finite, and the read is where they are derived and checked.
        let sim = i.core.sim.as_mut().unwrap();
        let mut saved = sim.save();
        saved.run.ins.vel_ned_mps.x = f64::INFINITY;
        sim.restore(&saved).unwrap();
        i.core.outputs = None;
        let mut x = [0.0];
        assert_eq!(i.get_real(&[vr("vel_err_n_mps")], &mut x), Status::Error);
        let msg = last(&log);
        assert!(msg.starts_with("fmi2GetReal: output "), "{msg}");
        assert!(msg.contains("rejected: must be finite"), "{msg}");
        assert!(msg.contains("shorten the coast"), "{msg}");
        assert_eq!(i.state(), State::Error);
        // Reading stays allowed in Error, and stays refused: never a NaN with fmi2OK.
        assert_eq!(i.get_real(&[vr("sigma_h_m")], &mut x), Status::Error);
        let mut b = [0];
        assert_eq!(i.get_boolean(&[vr("hal_exceeded")], &mut b), Status::Error);
        assert_eq!(i.do_step(0.01, 0.01), Status::Error, "no step in Error");
        // A parameter is not an output: it reads as ever.
        assert_eq!(i.get_real(&[vr("latitude_deg")], &mut x), Status::Ok);
    }

    #[test]
    fn a_step_that_leaves_the_ins_state_non_finite_is_refused() {
        let (mut i, log) = new();
        i.setup_experiment(0.0, None);
        i.enter_initialization_mode();
        i.exit_initialization_mode();
        let sim = i.core.sim.as_mut().unwrap();
        let mut saved = sim.save();
        saved.run.ins.vel_ned_mps.x = f64::INFINITY;
        sim.restore(&saved).unwrap();
        i.core.outputs = None;
        assert_eq!(i.do_step(0.0, 0.01), Status::Error);
        let msg = last(&log);
        assert!(msg.starts_with("fmi2DoStep: outputs pos_err_*_m"), "{msg}");
        assert!(msg.contains("the INS state must be finite"), "{msg}");
        assert_eq!(i.state(), State::Error);
    }

    #[test]
    fn a_full_run_matches_the_simulation() {
        let (mut i, _) = new();
        assert_eq!(i.setup_experiment(0.0, Some(1.0)), Status::Ok);
        assert_eq!(i.enter_initialization_mode(), Status::Ok);
        assert_eq!(i.exit_initialization_mode(), Status::Ok);
        let mut sim = Simulation::new(&Parameters::default()).unwrap();
        let h = vr("pos_err_h_m");
        for k in 1..=10 {
            assert_eq!(i.do_step((k - 1) as f64 * 0.1, 0.1), Status::Ok);
            sim.advance_to(k as f64 * 0.1).unwrap();
            let mut x = [0.0];
            assert_eq!(i.get_real(&[h], &mut x), Status::Ok);
            assert_eq!(x[0].to_bits(), sim.outputs().pos_err_h_m.to_bits());
        }
        assert_eq!(i.do_step(1.0, 0.1), Status::Error, "beyond stopTime");
    }
}
