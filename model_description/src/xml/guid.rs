//! The FMU's GUID: SHA-256 of a canonical text of the variable table, so that any change of
//! a row (and only such a change) gives a new GUID.

use std::fmt::Write as _;
use std::sync::OnceLock;

use sha2::{Digest, Sha256};

use crate::{Bound, UNITS, VARIABLES, Value, Variable};

/// The FMU's GUID: a digest of [`VARIABLES`], computed once.
pub fn guid() -> String {
    static GUID: OnceLock<String> = OnceLock::new();
    GUID.get_or_init(|| guid_of(VARIABLES)).clone()
}

/// GUID of a table: SHA-256 over [`canonical_text`] shown as `{8-4-4-4-12}` hex of its first
/// 16 bytes.
pub(super) fn guid_of(vars: &[Variable]) -> String {
    let digest = Sha256::digest(canonical_text(vars).as_bytes());
    let hex: String = digest[..16].iter().fold(String::new(), |mut s, b| {
        let _ = write!(s, "{b:02x}");
        s
    });
    format!(
        "{{{}-{}-{}-{}-{}}}",
        &hex[0..8],
        &hex[8..12],
        &hex[12..16],
        &hex[16..20],
        &hex[20..32]
    )
}

/// One line per row with every field, strings in escaped quotes and floats as their bit
/// patterns, followed by the definitions of the units the rows use. Spelled out rather
/// than derived `Debug` so that the GUID does not move with the compiler's formatting.
fn canonical_text(vars: &[Variable]) -> String {
    fn real(x: f64) -> String {
        format!("{:016x}", x.to_bits())
    }
    fn bound(b: Bound) -> String {
        match b {
            Bound::None => "none".into(),
            Bound::Inclusive(v) => format!("in:{}", real(v)),
            Bound::Exclusive(v) => format!("ex:{}", real(v)),
        }
    }
    let mut s = String::from("inscoast modelDescription v1\n");
    for v in vars {
        let start = match v.start {
            None => "none".to_string(),
            Some(Value::Real(x)) => format!("real:{}", real(x)),
            Some(Value::Integer(i)) => format!("integer:{i}"),
            Some(Value::Boolean(b)) => format!("boolean:{b}"),
        };
        let _ = writeln!(
            s,
            "{:?}\t{}\t{}\t{}\t{}\t{}\t{:?}\t{}\t{}\t{}\t{:?}",
            v.name,
            v.value_reference,
            v.kind,
            v.causality,
            v.variability,
            start,
            v.unit,
            bound(v.min),
            bound(v.max),
            v.allows_infinity,
            v.description,
        );
    }
    for (name, bu) in UNITS
        .iter()
        .filter(|(name, _)| vars.iter().any(|v| v.unit == *name))
    {
        let _ = match bu {
            None => writeln!(s, "unit {name:?} none"),
            Some(b) => writeln!(
                s,
                "unit {name:?} m{} s{} rad{} factor:{}",
                b.m,
                b.s,
                b.rad,
                real(b.factor)
            ),
        };
    }
    s
}
