//! The saved state of an instance: [`InstanceState`], everything an FMU state holds (the
//! state machine's state, the experiment's times, the parameter and input values and the
//! model), and [`Saved`], its plain-data form (the bits of every value, the model's
//! [`SimState`] with its random-number streams). [`crate::snapshot`] wraps a [`Saved`] in the
//! one envelope and checksum; this module turns an [`InstanceState`] into one and back,
//! checking everything a tampered blob could get wrong.

use inscoast::sim::{SimState, Simulation};
use model_description::{
    Causality, Inputs, Kind, OUTPUT_COUNT, Parameters, VARIABLES, Value, Variable,
};
use serde::{Deserialize, Serialize};

use crate::Outcome;
use crate::machine::State;

/// Everything an FMU state saves: the state machine, the values set, the experiment and the
/// model. Cloning it is `fmi2GetFMUstate`.
#[derive(Debug, Clone)]
pub(crate) struct InstanceState {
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
    /// ([`crate::values::deferred_slot`]) are valid only when `deferred_ready`.
    pub outputs: Option<[Value; OUTPUT_COUNT]>,
    /// Whether the deferred outputs in `outputs` have been evaluated.
    pub deferred_ready: bool,
}

impl InstanceState {
    /// A new instance's: Instantiated, every variable at its start value, no model yet.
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

    /// The simulation of the current parameters, built on first use (cross-parameter rules
    /// are checked then).
    pub fn sim(&mut self) -> Outcome<&mut Simulation> {
        if self.sim.is_none() {
            let sim = Simulation::new(&self.params).map_err(|e| e.to_string())?;
            self.sim = Some(sim);
            self.outputs = None;
        }
        Ok(self.sim.as_mut().expect("just built"))
    }
}

/// The plain-data form of an [`InstanceState`]. Reals are kept as their bits, so any value
/// (NaN included) reads back exactly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct Saved {
    pub guid: String,
    pub state: u8,
    pub start_time_s: f64,
    pub stop_time_s: Option<f64>,
    pub time_s: f64,
    /// (value reference, bits) of every parameter and input row, in table order.
    pub values: Vec<(u32, u64)>,
    pub model: Option<SimState>,
}

/// The rows an FMU state carries values for: every parameter and input.
fn saved_rows() -> impl Iterator<Item = &'static Variable> {
    VARIABLES
        .iter()
        .filter(|v| matches!(v.causality, Causality::Parameter | Causality::Input))
}

fn bits(value: Option<Value>) -> u64 {
    match value {
        Some(Value::Real(x)) => x.to_bits(),
        Some(Value::Integer(i)) => i64::from(i) as u64,
        Some(Value::Boolean(v)) => u64::from(v),
        None => 0,
    }
}

impl Saved {
    pub fn of(core: &InstanceState) -> Saved {
        Saved {
            guid: model_description::guid(),
            state: core.state as u8,
            start_time_s: core.start_time_s,
            stop_time_s: core.stop_time_s,
            time_s: core.time_s,
            values: saved_rows()
                .map(|var| {
                    let value = match var.causality {
                        Causality::Parameter => core.params.get(var.name),
                        _ => core.inputs.get(var.name),
                    };
                    (var.value_reference, bits(value))
                })
                .collect(),
            model: core.sim.as_ref().map(Simulation::save),
        }
    }

    /// The instance data this describes, or why it cannot be one of this FMU's states.
    pub fn into_state(self) -> Outcome<InstanceState> {
        let guid = model_description::guid();
        if self.guid != guid {
            return Err(format!(
                "made by another FMU (GUID {:?}, this one is {guid})",
                self.guid
            ));
        }
        let code = self.state;
        let state = State::from_u8(code)
            .filter(|s| !matches!(s, State::Error | State::Fatal))
            .ok_or_else(|| format!("state code {code} is not a state an FMU state can hold"))?;
        for (what, x) in [
            ("startTime", Some(self.start_time_s)),
            ("stopTime", self.stop_time_s),
            ("time", Some(self.time_s)),
        ] {
            if let Some(x) = x
                && !x.is_finite()
            {
                return Err(format!("{what} = {x} is not finite"));
            }
        }
        if self.time_s < self.start_time_s {
            return Err(format!(
                "time = {} s is before startTime = {} s",
                self.time_s, self.start_time_s
            ));
        }
        let rows: Vec<_> = saved_rows().collect();
        if self.values.len() != rows.len() {
            return Err(format!(
                "{} values, but this FMU has {} parameters and inputs",
                self.values.len(),
                rows.len()
            ));
        }
        let mut params = Parameters::default();
        let mut inputs = Inputs::default();
        for (var, &(vr, bits)) in rows.into_iter().zip(&self.values) {
            if vr != var.value_reference {
                return Err(format!(
                    "value reference {vr} where {} ({}) belongs",
                    var.name, var.value_reference
                ));
            }
            let value = match var.kind {
                Kind::Real => Value::Real(f64::from_bits(bits)),
                Kind::Integer => Value::Integer(
                    i32::try_from(bits as i64)
                        .map_err(|_| format!("{} is not a 32-bit integer", var.name))?,
                ),
                Kind::Boolean => match bits {
                    0 => Value::Boolean(false),
                    1 => Value::Boolean(true),
                    _ => return Err(format!("{} is not a Boolean", var.name)),
                },
            };
            let set = match var.causality {
                Causality::Parameter => params.set(var.name, value),
                _ => inputs.set(var.name, value),
            };
            set.map_err(|e| e.to_string())?;
        }
        let sim = match self.model {
            None if matches!(state, State::StepComplete | State::Terminated) => {
                return Err(format!("state {state} needs the model, which is missing"));
            }
            None => None,
            Some(m) => {
                let mut sim = Simulation::new(&params).map_err(|e| e.to_string())?;
                sim.restore(&m)
                    .ok_or("the model state does not fit its parameters")?;
                // The time must be the one the model's sample count stands for: a tampered
                // time would otherwise make the next step run to it (or forever).
                let expected = sim.samples_at(self.time_s - self.start_time_s);
                let done = sim.run().samples_done();
                if expected != done {
                    return Err(format!(
                        "time = {} s does not match the model's {done} IMU samples since startTime = {} s",
                        self.time_s, self.start_time_s
                    ));
                }
                Some(sim)
            }
        };
        Ok(InstanceState {
            state,
            params,
            inputs,
            start_time_s: self.start_time_s,
            stop_time_s: self.stop_time_s,
            time_s: self.time_s,
            sim,
            outputs: None,
            deferred_ready: false,
        })
    }
}
