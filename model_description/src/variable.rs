//! What a variable is: its FMI kind, causality and variability (with their FMI spelling),
//! its value and accepted range (with the one range text of every rendering), the row type,
//! the refusal of a value ([`ValueError`]) and the checks that produce it.

use std::fmt;

/// FMI 2.0 base type of a variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// IEEE 754 double (`fmi2Real`).
    Real,
    /// 32-bit signed integer (`fmi2Integer`).
    Integer,
    /// Boolean (`fmi2Boolean`).
    Boolean,
}

/// FMI 2.0 causality.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    /// Set before initialization, fixed during the run.
    Parameter,
    /// Set by the importer every communication step.
    Input,
    /// Computed by the model.
    Output,
}

/// FMI 2.0 variability.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variability {
    /// Fixed after initialization.
    Fixed,
    /// Changeable between communication steps (tunable parameters).
    Tunable,
    /// Changes only at communication points.
    Discrete,
    /// Changes continuously in time.
    Continuous,
}

/// FMI spelling, as in `modelDescription.xml` (`Real`, `Integer`, `Boolean`).
impl fmt::Display for Kind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Kind::Real => "Real",
            Kind::Integer => "Integer",
            Kind::Boolean => "Boolean",
        })
    }
}

/// FMI spelling (`parameter`, `input`, `output`).
impl fmt::Display for Causality {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Causality::Parameter => "parameter",
            Causality::Input => "input",
            Causality::Output => "output",
        })
    }
}

/// FMI spelling (`fixed`, `tunable`, `discrete`, `continuous`).
impl fmt::Display for Variability {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Variability::Fixed => "fixed",
            Variability::Tunable => "tunable",
            Variability::Discrete => "discrete",
            Variability::Continuous => "continuous",
        })
    }
}

/// A typed value of the table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value {
    /// A `Real` value.
    Real(f64),
    /// An `Integer` value.
    Integer(i32),
    /// A `Boolean` value.
    Boolean(bool),
}

impl fmt::Display for Value {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            // Very large and very small magnitudes in exponent form: 1e300 stays one word.
            Value::Real(x) if *x != 0.0 && !(1e-4..1e15).contains(&x.abs()) => write!(f, "{x:e}"),
            Value::Real(x) => write!(f, "{x}"),
            Value::Integer(i) => write!(f, "{i}"),
            Value::Boolean(b) => write!(f, "{b}"),
        }
    }
}

/// Lower or upper bound of a variable's accepted range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Bound {
    /// Unbounded on this side.
    None,
    /// The bound itself is accepted (`>=` / `<=`).
    Inclusive(f64),
    /// The bound itself is rejected (`>` / `<`); the XML shows it as min/max all the same.
    Exclusive(f64),
}

impl Bound {
    /// The number written to the XML `min`/`max` attribute, if any.
    pub fn value(&self) -> Option<f64> {
        match *self {
            Bound::None => None,
            Bound::Inclusive(v) | Bound::Exclusive(v) => Some(v),
        }
    }
}

/// A variable's accepted range, shown as `> 0`, `≥ 0`, `≤ 1`, `[0, 10]`, `(0, 100000]`, …
/// or nothing when unbounded: the one range text of every rendering.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    /// Lower bound.
    pub min: Bound,
    /// Upper bound.
    pub max: Bound,
}

impl fmt::Display for Range {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.min, self.max) {
            (Bound::None, Bound::None) => Ok(()),
            (Bound::Inclusive(a), Bound::None) => write!(f, "≥ {a}"),
            (Bound::Exclusive(a), Bound::None) => write!(f, "> {a}"),
            (Bound::None, Bound::Inclusive(b)) => write!(f, "≤ {b}"),
            (Bound::None, Bound::Exclusive(b)) => write!(f, "< {b}"),
            (Bound::Inclusive(a), Bound::Inclusive(b)) => write!(f, "[{a}, {b}]"),
            (Bound::Inclusive(a), Bound::Exclusive(b)) => write!(f, "[{a}, {b})"),
            (Bound::Exclusive(a), Bound::Inclusive(b)) => write!(f, "({a}, {b}]"),
            (Bound::Exclusive(a), Bound::Exclusive(b)) => write!(f, "({a}, {b})"),
        }
    }
}

/// One row of the table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Variable {
    /// The name, with its unit as suffix (`_m`, `_s`, `_deg`, …).
    pub name: &'static str,
    /// The FMI value reference.
    pub value_reference: u32,
    /// Base type.
    pub kind: Kind,
    /// Causality.
    pub causality: Causality,
    /// Variability.
    pub variability: Variability,
    /// Start value: the study's default for parameters, the held value for inputs, `None`
    /// for outputs (FMI: initial = calculated, so no start).
    pub start: Option<Value>,
    /// Unit name as declared in UnitDefinitions, or "" for none.
    pub unit: &'static str,
    /// Lower bound of the accepted range.
    pub min: Bound,
    /// Upper bound of the accepted range.
    pub max: Bound,
    /// `true` only where +∞ has a meaning (Gauss–Markov τ = ∞ is a random walk); the FMU
    /// rejects non-finite values whatever this says.
    pub allows_infinity: bool,
    /// What the variable is, with its unit, default and range reasoning.
    pub description: &'static str,
}

/// Why a value was refused: names the variable, the value and the rule. Every refusal of
/// the model is one of these, so a caller can tell which input to change and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{variable} = {value} rejected: {rule}")]
pub struct ValueError {
    /// The variable (or argument) refused, by its table name.
    pub variable: String,
    /// The value as given.
    pub value: String,
    /// The rule it breaks, e.g. `must be >= 0`.
    pub rule: String,
}

impl ValueError {
    /// The one constructor of a refusal: `variable` by its name, `value` as given (see
    /// [`ValueText`]), `rule` the rule it breaks.
    pub fn new(
        variable: impl Into<String>,
        value: impl ValueText,
        rule: impl Into<String>,
    ) -> Self {
        Self {
            variable: variable.into(),
            value: value.value_text(),
            rule: rule.into(),
        }
    }
}

/// How a refused value is written in a [`ValueError`]: reals as [`Value::Real`] writes them
/// (1e300 as one word, not three hundred digits), everything else by its `Display` text.
pub trait ValueText {
    /// The value's text.
    fn value_text(&self) -> String;
}

impl ValueText for f64 {
    fn value_text(&self) -> String {
        Value::Real(*self).to_string()
    }
}

impl<T: ValueText + ?Sized> ValueText for &T {
    fn value_text(&self) -> String {
        (**self).value_text()
    }
}

/// `ValueText` by the `Display` text, for types whose text needs no care.
macro_rules! value_text_by_display {
    ($($t:ty),*) => {$(
        impl ValueText for $t {
            fn value_text(&self) -> String {
                self.to_string()
            }
        }
    )*};
}

value_text_by_display!(
    str, String, Value, bool, u8, u16, u32, u64, usize, i8, i16, i32, i64
);

impl Variable {
    /// The accepted range, for display.
    pub fn range(&self) -> Range {
        Range {
            min: self.min,
            max: self.max,
        }
    }

    /// Checks `value` against this variable's type and range.
    pub fn check(&self, value: Value) -> Result<(), ValueError> {
        let err = |rule: String| ValueError::new(self.name, value, rule);
        let x = match (self.kind, value) {
            (Kind::Real, Value::Real(x)) => x,
            (Kind::Integer, Value::Integer(i)) => f64::from(i),
            (Kind::Boolean, Value::Boolean(_)) => return Ok(()),
            (k, _) => return Err(err(format!("must be of type {k:?}"))),
        };
        if x.is_nan() {
            return Err(err("must be a number, not NaN".into()));
        }
        if x.is_infinite() && !(self.allows_infinity && x > 0.0) {
            return Err(err("must be finite".into()));
        }
        match self.min {
            Bound::Inclusive(m) if x < m => return Err(err(format!("must be >= {m}"))),
            Bound::Exclusive(m) if x <= m => return Err(err(format!("must be > {m}"))),
            _ => {}
        }
        match self.max {
            Bound::Inclusive(m) if x > m && !(x.is_infinite() && self.allows_infinity) => {
                return Err(err(format!("must be <= {m}")));
            }
            Bound::Exclusive(m) if x >= m => return Err(err(format!("must be < {m}"))),
            _ => {}
        }
        Ok(())
    }
}

/// Parses a textual value (CLI `--set name=value`) into the variable's type.
pub fn parse_value(var: &Variable, text: &str) -> Result<Value, ValueError> {
    let err = |rule: &str| ValueError::new(var.name, text, rule);
    match var.kind {
        Kind::Real => text
            .trim()
            .parse::<f64>()
            .map(Value::Real)
            .map_err(|_| err("must be a real number")),
        Kind::Integer => text
            .trim()
            .parse::<i32>()
            .map(Value::Integer)
            .map_err(|_| err("must be a 32-bit integer")),
        Kind::Boolean => match text.trim() {
            "true" | "1" => Ok(Value::Boolean(true)),
            "false" | "0" => Ok(Value::Boolean(false)),
            _ => Err(err("must be true/false or 1/0")),
        },
    }
}
