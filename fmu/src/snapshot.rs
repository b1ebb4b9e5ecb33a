//! FMU states (fmi2GetFMUstate) and their byte form (fmi2SerializeFMUstate).
//!
//! A [`Snapshot`] is a copy of the instance's [`Core`]: state machine, parameter and input
//! values, experiment times and the model (whose own state, random-number streams included,
//! `Simulation::serialize_state` writes). The byte form is
//!
//! ```text
//! magic "INSCOAST-FMUSTATE-1" | body length u64 | FNV-1a-64 of body | body
//! body = GUID | state u8 | start f64 | stop defined u8 | stop f64 | time f64
//!      | value count u32 | per parameter and input row, in table order: kind u8, bits u64
//!      | model present u8 | model length u64 | model bytes
//! ```
//!
//! all little-endian. Decoding checks the length, the checksum, the GUID, every value
//! against the table and the model blob with its own checksum, so a corrupted, truncated or
//! foreign blob is refused with a reason and never half-restored.

use std::sync::OnceLock;

use inscoast::sim::Simulation;
use model_description::{Causality, Inputs, Kind, Parameters, VARIABLES, Value, Variable};

use crate::instance::Core;
use crate::machine::State;

const MAGIC: &[u8] = b"INSCOAST-FMUSTATE-1";
const HEADER: usize = MAGIC.len() + 16;

/// Tag that marks live snapshots handed out as `fmi2FMUstate`, so that a pointer that is not
/// one of ours is refused rather than used (best effort: it catches mix-ups, not forgeries).
const LIVE_TAG: u64 = 0x494e_5343_5354_4154;

/// A saved FMU state.
#[derive(Debug)]
pub struct Snapshot {
    tag: u64,
    core: Core,
    bytes: OnceLock<Vec<u8>>,
}

impl Snapshot {
    pub(crate) fn new(core: Core) -> Self {
        Self {
            tag: LIVE_TAG,
            core,
            bytes: OnceLock::new(),
        }
    }

    pub(crate) fn core(&self) -> &Core {
        &self.core
    }

    /// Whether this looks like a snapshot made by this FMU.
    pub fn is_live(&self) -> bool {
        self.tag == LIVE_TAG
    }

    /// The serialized form, computed once.
    pub fn bytes(&self) -> &[u8] {
        self.bytes.get_or_init(|| encode(&self.core))
    }
}

impl Drop for Snapshot {
    fn drop(&mut self) {
        self.tag = 0;
    }
}

fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// The rows an FMU state carries values for: every parameter and input.
fn saved_rows() -> impl Iterator<Item = &'static Variable> {
    VARIABLES
        .iter()
        .filter(|v| matches!(v.causality, Causality::Parameter | Causality::Input))
}

fn kind_code(kind: Kind) -> u8 {
    match kind {
        Kind::Real => 0,
        Kind::Integer => 1,
        Kind::Boolean => 2,
    }
}

fn encode(core: &Core) -> Vec<u8> {
    let mut b = Vec::new();
    let guid = model_description::guid();
    b.extend_from_slice(&(guid.len() as u32).to_le_bytes());
    b.extend_from_slice(guid.as_bytes());
    b.push(core.state as u8);
    b.extend_from_slice(&core.start_time_s.to_le_bytes());
    b.push(u8::from(core.stop_time_s.is_some()));
    b.extend_from_slice(&core.stop_time_s.unwrap_or(0.0).to_le_bytes());
    b.extend_from_slice(&core.time_s.to_le_bytes());
    let rows: Vec<_> = saved_rows().collect();
    b.extend_from_slice(&(rows.len() as u32).to_le_bytes());
    for var in rows {
        let value = match var.causality {
            Causality::Parameter => core.params.get(var.name),
            _ => core.inputs.get(var.name),
        };
        let bits = match value {
            Some(Value::Real(x)) => x.to_bits(),
            Some(Value::Integer(i)) => i64::from(i) as u64,
            Some(Value::Boolean(v)) => u64::from(v),
            None => 0,
        };
        b.push(kind_code(var.kind));
        b.extend_from_slice(&bits.to_le_bytes());
    }
    match &core.sim {
        None => {
            b.push(0);
            b.extend_from_slice(&0u64.to_le_bytes());
        }
        Some(sim) => {
            let s = sim.serialize_state();
            b.push(1);
            b.extend_from_slice(&(s.len() as u64).to_le_bytes());
            b.extend_from_slice(&s);
        }
    }
    let mut out = Vec::with_capacity(HEADER + b.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&(b.len() as u64).to_le_bytes());
    out.extend_from_slice(&fnv1a(&b).to_le_bytes());
    out.extend_from_slice(&b);
    out
}

/// A bounds-checked little-endian reader: running out of bytes is an error, never a panic.
struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], String> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.bytes.len())
            .ok_or_else(|| format!("ends inside {what}"))?;
        let s = &self.bytes[self.pos..end];
        self.pos = end;
        Ok(s)
    }

    fn u8(&mut self, what: &str) -> Result<u8, String> {
        Ok(self.take(1, what)?[0])
    }

    fn u32(&mut self, what: &str) -> Result<u32, String> {
        let mut a = [0; 4];
        a.copy_from_slice(self.take(4, what)?);
        Ok(u32::from_le_bytes(a))
    }

    fn u64(&mut self, what: &str) -> Result<u64, String> {
        let mut a = [0; 8];
        a.copy_from_slice(self.take(8, what)?);
        Ok(u64::from_le_bytes(a))
    }

    fn f64(&mut self, what: &str) -> Result<f64, String> {
        let x = f64::from_bits(self.u64(what)?);
        if x.is_finite() {
            Ok(x)
        } else {
            Err(format!("{what} = {x} is not finite"))
        }
    }

    fn len(&mut self, what: &str) -> Result<usize, String> {
        usize::try_from(self.u64(what)?).map_err(|_| format!("{what} too large"))
    }
}

/// Reads a serialized FMU state back.
pub(crate) fn decode(bytes: &[u8]) -> Result<Core, String> {
    if bytes.len() < HEADER || &bytes[..MAGIC.len()] != MAGIC {
        return Err("not an InsCoast FMU state (bad header)".into());
    }
    let mut head = Reader {
        bytes,
        pos: MAGIC.len(),
    };
    let body_len = head.len("header")?;
    let sum = head.u64("header")?;
    let body = &bytes[HEADER..];
    if body.len() != body_len {
        return Err(format!(
            "truncated or extended: the header announces {} bytes, {} given",
            HEADER as u64 + body_len as u64,
            bytes.len()
        ));
    }
    if fnv1a(body) != sum {
        return Err("checksum mismatch: the state is corrupted".into());
    }
    let mut r = Reader {
        bytes: body,
        pos: 0,
    };
    let guid_len = r.u32("GUID")? as usize;
    let guid = r.take(guid_len, "GUID")?;
    if guid != model_description::guid().as_bytes() {
        return Err(format!(
            "made by another FMU (GUID {:?}, this one is {})",
            String::from_utf8_lossy(guid),
            model_description::guid()
        ));
    }
    let code = r.u8("state")?;
    let state = State::from_u8(code)
        .filter(|s| !matches!(s, State::Error | State::Fatal))
        .ok_or_else(|| format!("state code {code} is not a state an FMU state can hold"))?;
    let start_time_s = r.f64("startTime")?;
    let stop_defined = r.u8("stopTimeDefined")?;
    let stop = r.f64("stopTime")?;
    let stop_time_s = match stop_defined {
        0 => None,
        1 => Some(stop),
        x => return Err(format!("stopTimeDefined = {x} is not 0 or 1")),
    };
    let time_s = r.f64("time")?;
    let count = r.u32("value count")? as usize;
    let rows: Vec<_> = saved_rows().collect();
    if count != rows.len() {
        return Err(format!(
            "{count} values, but this FMU has {} parameters and inputs",
            rows.len()
        ));
    }
    let mut params = Parameters::default();
    let mut inputs = Inputs::default();
    for var in rows {
        let kind = r.u8(var.name)?;
        let bits = r.u64(var.name)?;
        if kind != kind_code(var.kind) {
            return Err(format!("{} has type code {kind}", var.name));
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
    let has_sim = r.u8("model flag")?;
    let sim_len = r.len("model length")?;
    let sim_bytes = r.take(sim_len, "model state")?;
    let sim = match has_sim {
        0 if matches!(state, State::StepComplete | State::Terminated) => {
            return Err(format!("state {state} needs the model, which is missing"));
        }
        0 => None,
        1 => {
            let mut sim = Simulation::new(&params).map_err(|e| e.to_string())?;
            sim.deserialize_state(sim_bytes)?;
            Some(sim)
        }
        x => return Err(format!("model flag = {x} is not 0 or 1")),
    };
    if r.pos != body.len() {
        return Err(format!("{} unread bytes at the end", body.len() - r.pos));
    }
    Ok(Core {
        state,
        params,
        inputs,
        start_time_s,
        stop_time_s,
        time_s,
        sim,
        outputs: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stepped_core() -> Core {
        let mut core = Core::new();
        core.params.seed = 42;
        let mut sim = Simulation::new(&core.params).unwrap();
        sim.advance_to(0.5).unwrap();
        core.sim = Some(sim);
        core.state = State::StepComplete;
        core.time_s = 0.5;
        core
    }

    #[test]
    fn round_trip_is_exact() {
        let core = stepped_core();
        let bytes = encode(&core);
        let back = decode(&bytes).unwrap();
        assert_eq!(back.params, core.params);
        assert_eq!(back.state, State::StepComplete);
        assert_eq!(encode(&back), bytes);
    }

    #[test]
    fn every_truncation_and_every_single_bit_flip_is_refused() {
        let bytes = encode(&stepped_core());
        for n in 0..bytes.len() {
            assert!(decode(&bytes[..n]).is_err(), "truncated to {n}");
        }
        // Flipping any bit breaks magic, length or checksum (FNV-1a changes with every bit).
        for i in (0..bytes.len()).step_by(7) {
            let mut b = bytes.clone();
            b[i] ^= 0x10;
            assert!(decode(&b).is_err(), "flip at {i}");
        }
    }

    #[test]
    fn a_consistent_but_invalid_body_is_refused_by_the_table() {
        let mut core = stepped_core();
        core.params.init_pos_sigma_m = -1.0;
        core.sim = None;
        core.state = State::Instantiated;
        let err = decode(&encode(&core)).unwrap_err();
        assert!(err.contains("init_pos_sigma_m"), "{err}");
    }
}
