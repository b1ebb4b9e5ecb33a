//! What an FMU state holds, as plain data: the state machine's state, the experiment's
//! times, the bits of every parameter and input value, and the model's [`SimState`]
//! (random-number streams included). [`crate::snapshot`] wraps it in the one envelope and
//! checksum; this module turns it into an instance's [`Core`] and back, checking everything a
//! tampered blob could get wrong.

use inscoast::sim::{SimState, Simulation};
use model_description::{Causality, Inputs, Kind, Parameters, VARIABLES, Value, Variable};
use serde::{Deserialize, Serialize};

use crate::instance::Core;
use crate::machine::State;

/// The plain-data form of a [`Core`]. Reals are kept as their bits, so any value (NaN
/// included) reads back exactly.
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
    pub fn of(core: &Core) -> Saved {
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
    pub fn into_core(self) -> Result<Core, String> {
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
        Ok(Core {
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
