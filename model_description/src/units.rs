//! The units the table declares, with their SI decomposition for `UnitDefinitions`. One
//! concern, a flat list.

/// SI decomposition of a unit for UnitDefinitions' BaseUnit: exponents of m, s, rad and
/// the factor that converts a value in the unit to SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BaseUnit {
    /// Exponent of metres.
    pub m: i32,
    /// Exponent of seconds.
    pub s: i32,
    /// Exponent of radians.
    pub rad: i32,
    /// SI value per unit value.
    pub factor: f64,
}

const fn base(m: i32, s: i32, rad: i32, factor: f64) -> Option<BaseUnit> {
    Some(BaseUnit { m, s, rad, factor })
}

const DEG: f64 = std::f64::consts::PI / 180.0;

/// Every unit the table uses. Noise densities (per √s) have a half-integer time exponent
/// that BaseUnit cannot express, so they are declared without one.
pub const UNITS: &[(&str, Option<BaseUnit>)] = &[
    ("m", base(1, 0, 0, 1.0)),
    ("m/s", base(1, -1, 0, 1.0)),
    ("m/s2", base(1, -2, 0, 1.0)),
    ("s", base(0, 1, 0, 1.0)),
    ("Hz", base(0, -1, 0, 1.0)),
    ("deg", base(0, 0, 1, DEG)),
    ("deg/s", base(0, -1, 1, DEG)),
    ("deg/s/rts", None),
    ("g", base(1, -2, 0, 9.80665)),
    ("g/rts", None),
    ("ppm", base(0, 0, 0, 1e-6)),
    ("mrad", base(0, 0, 1, 1e-3)),
    ("deg/h", base(0, -1, 1, DEG / 3600.0)),
    ("ug", base(1, -2, 0, 9.80665e-6)),
    ("deg/rth", None),
    ("deg/h/rth", None),
    ("m/s/rth", None),
];
