//! One FMU instance, in safe Rust: the FMI 2.0 lifecycle, the communication step, the
//! status queries and the FMU states, over an `InstanceState` and the log.
//!
//! Every public method is one fmi2 function with C types already turned into Rust ones. It
//! first checks the state machine ([`Func::allowed`]), then its arguments; any refusal is
//! logged as `"<fmi2Function>: <variable> = <value> rejected: <rule>"` and answered with
//! [`Status::Error`], after which the instance is in [`State::Error`] (as the standard has
//! it: only reading values, restoring a saved FMU state, `fmi2Reset` and `fmi2FreeInstance`
//! remain). Values by value reference are `crate::values`; the model is
//! [`inscoast::sim::Simulation`].

use std::sync::Arc;

use model_description::{Kind, Value};

use crate::Outcome;
pub use crate::fmi2::FMI2_CO_SIMULATION;
use crate::fmi2::{
    Fmi2Boolean, Fmi2StatusKind, Fmi2Type, Logger, Status, StatusKind, events_wanted,
    strict_boolean, to_c_boolean,
};
use crate::machine::{Func, State};
use crate::saved::InstanceState;
use crate::snapshot::{self, Snapshot};
use crate::values;

#[cfg(test)]
pub(crate) mod tests;

/// The most IMU samples one fmi2DoStep performs (10⁷: about 12 s of work, 28 h of model
/// time at 100 Hz): a call must return in bounded time, so a longer step is refused with
/// the advice to split it.
pub const MAX_STEP_SAMPLES: u64 = 10_000_000;

/// Relative tolerance for comparing a communication point with the previous step's end.
const TIME_TOLERANCE: f64 = 1e-9;

fn time_tolerance(t: f64) -> f64 {
    TIME_TOLERANCE * t.abs().max(1.0)
}

/// One FMU instance.
pub struct Instance {
    name: String,
    logger: Arc<dyn Logger>,
    /// loggingOn of fmi2Instantiate, restored by fmi2Reset.
    initial_events_on: bool,
    events_on: bool,
    core: InstanceState,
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
        fmu_type: Fmi2Type,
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
            return refuse(format!(
                "fmuType = {} rejected: this FMU provides Co-Simulation only (fmi2CoSimulation = 1)",
                crate::fmi2::fmu_type_name(fmu_type)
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
            core: InstanceState::new(),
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

    /// [`Instance::call`] for a call that returns only a status.
    fn run(&mut self, f: Func, body: impl FnOnce(&mut Self) -> Outcome) -> Status {
        self.call(f, body).err().unwrap_or(Status::Ok)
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
        self.run(Func::SetDebugLogging, |s| {
            let events = events_wanted(categories)?;
            s.events_on = logging_on && events;
            Ok(())
        })
    }

    /// fmi2SetupExperiment. The tolerance is ignored: the model steps on its fixed IMU grid.
    pub fn setup_experiment(&mut self, start_time_s: f64, stop_time_s: Option<f64>) -> Status {
        self.run(Func::SetupExperiment, |s| {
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
        })
    }

    /// fmi2EnterInitializationMode.
    pub fn enter_initialization_mode(&mut self) -> Status {
        self.run(Func::EnterInitializationMode, |s| {
            s.core.state = State::InitializationMode;
            Ok(())
        })
    }

    /// fmi2ExitInitializationMode: the model is built (cross-parameter rules are checked
    /// here) and takes the inputs.
    pub fn exit_initialization_mode(&mut self) -> Status {
        self.run(Func::ExitInitializationMode, |s| {
            let inputs = s.core.inputs.clone();
            s.core.sim()?.set_inputs(&inputs);
            s.core.time_s = s.core.start_time_s;
            s.core.state = State::StepComplete;
            s.event(format_args!(
                "fmi2ExitInitializationMode: model built, t = {} s",
                s.core.time_s
            ));
            Ok(())
        })
    }

    /// fmi2Terminate.
    pub fn terminate(&mut self) -> Status {
        self.run(Func::Terminate, |s| {
            s.core.state = State::Terminated;
            s.event(format_args!("fmi2Terminate: at t = {} s", s.core.time_s));
            Ok(())
        })
    }

    /// fmi2Reset: as if just instantiated, every variable at its start value.
    pub fn reset(&mut self) -> Status {
        self.run(Func::Reset, |s| {
            s.core = InstanceState::new();
            s.events_on = s.initial_events_on;
            s.event(format_args!("fmi2Reset: back to Instantiated"));
            Ok(())
        })
    }

    /// fmi2DoStep: from `t_s` (which must be where the previous step ended) to `t_s + h_s`.
    pub fn do_step(&mut self, t_s: f64, h_s: f64) -> Status {
        self.run(Func::DoStep, |s| {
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
            let target = sim.samples_at(end - start);
            let samples = target.saturating_sub(sim.run().samples_done());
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
            sim.advance_to_sample(target).map_err(|e| e.to_string())?;
            values::check_ins_finite(sim, &core.params, end)?;
            core.time_s = end;
            // Derived and checked on the first read, so a step nobody reads costs no more
            // than the model's samples.
            core.outputs = None;
            core.deferred_ready = false;
            Ok(())
        })
    }

    /// fmi2GetReal.
    pub fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> Status {
        self.run(Func::GetReal, |s| {
            values::get(&mut s.core, Kind::Real, vrs, out, |v| match v {
                Value::Real(x) => x,
                _ => f64::NAN,
            })
        })
    }

    /// fmi2GetInteger.
    pub fn get_integer(&mut self, vrs: &[u32], out: &mut [i32]) -> Status {
        self.run(Func::GetInteger, |s| {
            values::get(&mut s.core, Kind::Integer, vrs, out, |v| match v {
                Value::Integer(i) => i,
                _ => 0,
            })
        })
    }

    /// fmi2GetBoolean.
    pub fn get_boolean(&mut self, vrs: &[u32], out: &mut [Fmi2Boolean]) -> Status {
        self.run(Func::GetBoolean, |s| {
            values::get(&mut s.core, Kind::Boolean, vrs, out, |v| {
                to_c_boolean(matches!(v, Value::Boolean(true)))
            })
        })
    }

    /// fmi2GetString: there are no String variables, so any value reference is refused.
    pub fn get_string(&mut self, vrs: &[u32]) -> Status {
        self.run(Func::GetString, |_| values::strings(vrs))
    }

    /// fmi2SetString: as [`Instance::get_string`].
    pub fn set_string(&mut self, vrs: &[u32]) -> Status {
        self.run(Func::SetString, |_| values::strings(vrs))
    }

    /// fmi2SetReal.
    pub fn set_real(&mut self, vrs: &[u32], x: &[f64]) -> Status {
        self.run(Func::SetReal, |s| {
            values::set(&mut s.core, Kind::Real, vrs, x, |x| Ok(Value::Real(x)))
        })
    }

    /// fmi2SetInteger.
    pub fn set_integer(&mut self, vrs: &[u32], x: &[i32]) -> Status {
        self.run(Func::SetInteger, |s| {
            values::set(&mut s.core, Kind::Integer, vrs, x, |i| {
                Ok(Value::Integer(i))
            })
        })
    }

    /// fmi2SetBoolean: each value exactly fmi2True or fmi2False.
    pub fn set_boolean(&mut self, vrs: &[u32], x: &[Fmi2Boolean]) -> Status {
        self.run(Func::SetBoolean, |s| {
            values::set(&mut s.core, Kind::Boolean, vrs, x, |b| {
                strict_boolean(b).map(Value::Boolean)
            })
        })
    }

    /// fmi2GetFMUstate.
    pub fn get_fmu_state(&mut self) -> Result<Snapshot, Status> {
        self.call(Func::GetFMUstate, |s| Ok(Snapshot::new(s.core.clone())))
    }

    /// fmi2GetFMUstate on a state given back for reuse: overwritten in place.
    pub fn update_fmu_state(&mut self, snapshot: &mut Snapshot) -> Status {
        self.run(Func::GetFMUstate, |s| {
            *snapshot = Snapshot::new(s.core.clone());
            Ok(())
        })
    }

    /// fmi2SetFMUstate: everything saved comes back, the state machine's state included.
    pub fn set_fmu_state(&mut self, snapshot: &Snapshot) -> Status {
        self.run(Func::SetFMUstate, |s| {
            s.core = snapshot.state().clone();
            s.event(format_args!(
                "fmi2SetFMUstate: restored, state {}, t = {} s",
                s.core.state, s.core.time_s
            ));
            Ok(())
        })
    }

    /// fmi2FreeFMUstate: only the state check; the caller drops the snapshot.
    pub fn free_fmu_state(&mut self) -> Status {
        self.run(Func::FreeFMUstate, |_| Ok(()))
    }

    /// fmi2SerializedFMUstateSize.
    pub fn serialized_fmu_state_size(&mut self, snapshot: &Snapshot) -> Result<usize, Status> {
        self.call(Func::SerializedFMUstateSize, |_| Ok(snapshot.bytes().len()))
    }

    /// fmi2SerializeFMUstate: `out` must have exactly the size announced.
    pub fn serialize_fmu_state(&mut self, snapshot: &Snapshot, out: &mut [u8]) -> Status {
        self.run(Func::SerializeFMUstate, |_| {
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
        })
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
        self.run(f, |_| Err(format!("not supported: {why}")))
    }

    /// fmi2GetStatus: only fmi2DoStepStatus, which is the last step's status (always
    /// fmi2OK, since a step either completes or errs).
    pub fn get_status(&mut self, kind: Fmi2StatusKind) -> Result<Status, Status> {
        self.status_query(Func::GetStatus, kind, StatusKind::DoStepStatus, |_| {
            Status::Ok
        })
    }

    /// fmi2GetRealStatus: fmi2LastSuccessfulTime.
    pub fn get_real_status(&mut self, kind: Fmi2StatusKind) -> Result<f64, Status> {
        self.status_query(
            Func::GetRealStatus,
            kind,
            StatusKind::LastSuccessfulTime,
            |s| s.core.time_s,
        )
    }

    /// fmi2GetBooleanStatus: fmi2Terminated, always false (the model never asks to stop).
    pub fn get_boolean_status(&mut self, kind: Fmi2StatusKind) -> Result<bool, Status> {
        self.status_query(Func::GetBooleanStatus, kind, StatusKind::Terminated, |_| {
            false
        })
    }

    /// fmi2GetIntegerStatus: FMI 2.0 defines no integer status.
    pub fn get_integer_status(&mut self, kind: Fmi2StatusKind) -> Status {
        let k = StatusKind::describe(kind);
        self.unsupported(
            Func::GetIntegerStatus,
            &format!("status kind {k}: FMI 2.0 defines no integer status"),
        )
    }

    /// fmi2GetStringStatus: fmi2PendingStatus exists only while a step is pending, and this
    /// FMU never returns fmi2Pending.
    pub fn get_string_status(&mut self, kind: Fmi2StatusKind) -> Status {
        let k = StatusKind::describe(kind);
        self.unsupported(
            Func::GetStringStatus,
            &format!("status kind {k}: no asynchronous step is ever pending (canRunAsynchronuously = false)"),
        )
    }

    fn status_query<T>(
        &mut self,
        f: Func,
        kind: Fmi2StatusKind,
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
