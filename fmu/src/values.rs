//! Values by value reference: the index from (type, value reference) to the table's row, the
//! rules for what may be set when, and the get/set bodies that read and write an
//! [`InstanceState`]: set validates every value before it applies any, get copies the
//! outputs (derived and checked once per step, the deferred ones on their first read) on
//! one fast path for a leading run of outputs.

use std::sync::OnceLock;

use inscoast::sim::Simulation;

use model_description::{
    Causality, Kind, OUTPUT_COUNT, Outputs, Parameters, VARIABLES, Value, Variability, Variable,
};

use crate::Outcome;
use crate::machine::State;
use crate::saved::InstanceState;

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
pub(crate) fn deferred_slot(slot: usize) -> bool {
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
    rows_by_reference(kind).get(vr as usize).copied().flatten()
}

/// The dense index of [`lookup`] for one type.
fn rows_by_reference(kind: Kind) -> &'static [Option<Row>] {
    static INDEX: OnceLock<[Vec<Option<Row>>; 3]> = OnceLock::new();
    &INDEX.get_or_init(|| {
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
    })[kind as usize]
}

/// Marks a value reference that is not an output derived on every step.
const NOT_IMMEDIATE: u8 = u8::MAX;

/// Per type, by value reference: the output slot of each output derived on every step, else
/// [`NOT_IMMEDIATE`]. The per-step read copies a leading run of these with one byte load
/// each, without building a [`Row`].
fn immediate_slots(kind: Kind) -> &'static [u8] {
    static SLOTS: OnceLock<[Vec<u8>; 3]> = OnceLock::new();
    &SLOTS.get_or_init(|| {
        [Kind::Real, Kind::Integer, Kind::Boolean].map(|k| {
            rows_by_reference(k)
                .iter()
                .map(|row| match row {
                    // A slot beyond a byte (there are far fewer) takes the general path.
                    Some(r) if r.causality == Causality::Output && !r.deferred => {
                        u8::try_from(r.slot).unwrap_or(NOT_IMMEDIATE)
                    }
                    _ => NOT_IMMEDIATE,
                })
                .collect()
        })
    })[kind as usize]
}

fn no_variable(kind: Kind, vr: u32) -> String {
    format!("value reference {vr} rejected: no {kind} variable has it (see modelDescription.xml)")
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
            likely_culprit(p)
        )),
    }
}

/// The advice that ends a message about outputs that left f64: the parameter most likely
/// to blame.
fn likely_culprit(p: &Parameters) -> String {
    match p.likely_culprit() {
        Some(c) => format!("likely parameter: {c}"),
        None => "with the default parameters: shorten the coast".to_string(),
    }
}

/// After a step: the outputs are derived when read, and their cheap precondition, a finite
/// INS state, is checked after every step, so a step that left f64 is refused at once
/// (`end_s` is the step's end, for the message).
#[inline]
pub(crate) fn check_ins_finite(sim: &Simulation, p: &Parameters, end_s: f64) -> Outcome {
    let ins = sim.run().ins();
    let (v, q) = (&ins.vel_ned_mps, &ins.q_nb.coords);
    let state = [
        ins.lat_rad,
        ins.lon_rad,
        ins.height_m,
        v.x,
        v.y,
        v.z,
        q.x,
        q.y,
        q.z,
        q.w,
    ];
    if inscoast::math::all_finite(&state) {
        Ok(())
    } else {
        Err(ins_not_finite(p, end_s))
    }
}

#[cold]
fn ins_not_finite(p: &Parameters, end_s: f64) -> String {
    format!(
        "outputs pos_err_*_m, vel_err_*_mps and att_err_*_deg rejected at t = {end_s} s: the INS state must be finite; the model left the range it can represent ({})",
        likely_culprit(p)
    )
}

/// The outputs now; with `deferred`, the deferred ones too (evaluated on their first read
/// and checked).
fn outputs(st: &mut InstanceState, deferred: bool) -> Outcome<&[Value; OUTPUT_COUNT]> {
    if st.outputs.is_none() {
        if st.state == State::Error && st.sim.is_none() {
            return Err("no outputs: the error came before the model was built".into());
        }
        let o = st.sim()?.immediate_outputs().values();
        st.deferred_ready = false;
        // Checked where they are kept (no second copy of the array), and dropped if refused.
        if let Err(e) = check_outputs(st.outputs.insert(o), false, &st.params) {
            st.outputs = None;
            return Err(e);
        }
    }
    if deferred && !st.deferred_ready {
        let (Some(sim), Some(values)) = (st.sim.as_ref(), st.outputs.as_mut()) else {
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
        check_outputs(values, true, &st.params)?;
        st.deferred_ready = true;
    }
    Ok(st.outputs.as_ref().expect("just computed"))
}

/// May `var` be set now? Outputs never; fixed parameters only before initialization ends.
fn check_settable(state: State, var: &Variable) -> Outcome {
    match (var.causality, var.variability) {
        (Causality::Output, _) => Err(format!("{} is an output and cannot be set", var.name)),
        (Causality::Parameter, Variability::Fixed)
            if !matches!(state, State::Instantiated | State::InitializationMode) =>
        {
            Err(format!(
                "{} is a fixed parameter: it can only be set before fmi2ExitInitializationMode (state is {state})",
                var.name
            ))
        }
        _ => Ok(()),
    }
}

/// Refuses a call whose value array is not as long as its value-reference array (`nvr`).
fn same_length(vrs: &[u32], n_values: usize) -> Outcome {
    if vrs.len() != n_values {
        return Err(format!("nvr = {} but {} values given", vrs.len(), n_values));
    }
    Ok(())
}

/// fmi2Set*: validates every (vr, value) first and then applies them all, so a refused
/// call changes nothing.
pub(crate) fn set<T: Copy + std::fmt::Display>(
    st: &mut InstanceState,
    kind: Kind,
    vrs: &[u32],
    values: &[T],
    convert: impl Fn(T) -> Outcome<Value>,
) -> Outcome {
    same_length(vrs, values.len())?;
    for (&vr, &raw) in vrs.iter().zip(values) {
        let var = lookup(kind, vr).ok_or_else(|| no_variable(kind, vr))?.var;
        check_settable(st.state, var)?;
        let value =
            convert(raw).map_err(|rule| format!("{} = {raw} rejected: {rule}", var.name))?;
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
                st.params.set(var.name, value)
            }
            Causality::Input => st.inputs.set(var.name, value),
            Causality::Output => unreachable!("refused above"),
        };
        applied.map_err(|e| e.to_string())?;
    }
    if params_changed {
        if st.state == State::StepComplete {
            // Only tunable parameters get here: the model takes them as they are.
            let p = st.params.clone();
            if let Some(sim) = st.sim.as_mut() {
                sim.set_tunable(&p);
            }
        } else {
            st.sim = None;
        }
        st.outputs = None;
    }
    Ok(())
}

/// fmi2Get*: the values of `vrs` into `out`, each converted to its C type.
#[inline]
pub(crate) fn get<T>(
    st: &mut InstanceState,
    kind: Kind,
    vrs: &[u32],
    out: &mut [T],
    convert: impl Fn(Value) -> T,
) -> Outcome {
    same_length(vrs, out.len())?;
    // The per-step read, outputs first: computed once per step, then copied; the deferred
    // ones are evaluated when the first of them is asked for. A leading run of immediate
    // outputs is copied by slot bytes alone, without building a `Row` for each value.
    let mut done = 0;
    let fast = immediate_slots(kind);
    let slot_of = |vr: u32| match fast.get(vr as usize) {
        Some(&s) if s != NOT_IMMEDIATE => Some(s as usize),
        _ => None,
    };
    if vrs.first().is_some_and(|&vr| slot_of(vr).is_some()) {
        if st.outputs.is_none() {
            outputs(st, false)?;
        }
        if let Some(values) = st.outputs.as_ref() {
            for (&vr, dest) in vrs.iter().zip(out.iter_mut()) {
                let Some(slot) = slot_of(vr) else { break };
                *dest = convert(values[slot]);
                done += 1;
            }
        }
    }
    while let Some(Row {
        causality: Causality::Output,
        ..
    }) = vrs.get(done).and_then(|&vr| lookup(kind, vr))
    {
        if st.outputs.is_none() {
            outputs(st, false)?;
        }
        let ready = st.deferred_ready;
        let Some(values) = st.outputs.as_ref() else {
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
                }) if ready || !deferred => *dest = convert(values[slot]),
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
        outputs(st, true)?;
    }
    for (&vr, dest) in vrs.iter().zip(out.iter_mut()).skip(done) {
        let Row { var, slot, .. } = lookup(kind, vr).ok_or_else(|| no_variable(kind, vr))?;
        let value = match var.causality {
            Causality::Parameter => st.params.get(var.name),
            Causality::Input => st.inputs.get(var.name),
            Causality::Output => {
                // Computed once per step, on the first read.
                let deferred = deferred_slot(slot) && !st.deferred_ready;
                if st.outputs.is_none() || deferred {
                    outputs(st, deferred)?;
                }
                st.outputs.as_ref().map(|o| o[slot])
            }
        };
        *dest = convert(value.ok_or_else(|| format!("internal: {} has no value", var.name))?);
    }
    Ok(())
}

/// fmi2GetString/fmi2SetString: there are no String variables, so any value reference is
/// refused.
pub(crate) fn strings(vrs: &[u32]) -> Outcome {
    match vrs.first() {
        None => Ok(()),
        Some(vr) => Err(format!(
            "value reference {vr} rejected: this FMU has no String variables"
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vr(name: &str) -> u32 {
        model_description::by_name(name).unwrap().value_reference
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
}
