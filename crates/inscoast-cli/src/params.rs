//! Command-line parameters: `--set name=value` against the one variable table, `--only`
//! source selections. Names, units and ranges all come from `model_description`; this
//! module keeps no list of its own.

use inscoast::campaign::Scenario;
use inscoast::{Parameters, Source, SourceSet, Value};
use model_description::{Causality, VARIABLES, by_name, parse_value};
use std::fmt;

/// A command-line value the variable table refuses (a `--set` assignment or an `--only`/`--off`
/// source name): clap prints it after the flag and the value; `main` exits 1 for it, as for a
/// value the model refuses, and 2 for other usage errors.
#[derive(Debug, Clone)]
pub struct Refused(String);

impl fmt::Display for Refused {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Refused {}

/// One `--set NAME=VALUE`, checked against the variable table when it is parsed.
#[derive(Debug, Clone)]
pub struct Assignment {
    /// The parameter's name in the table.
    pub name: &'static str,
    /// The value, of the parameter's type and inside its range.
    pub value: Value,
    /// The assignment as given, for reports.
    text: String,
}

impl fmt::Display for Assignment {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.text)
    }
}

/// clap's value parser of `--set`: the error names the parameter, the value and the rule.
pub fn assignment(s: &str) -> Result<Assignment, Refused> {
    let (name, text) = s
        .split_once('=')
        .ok_or_else(|| Refused("expected name=value (e.g. --set gyro_gm_tau_s=3)".into()))?;
    let name = name.trim();
    let var = by_name(name).ok_or_else(|| {
        Refused(format!(
            "{name}: no parameter of that name (`inscoast params` lists them)"
        ))
    })?;
    if var.causality != Causality::Parameter {
        return Err(Refused(format!(
            "{name}: is an {}, not a parameter",
            format!("{:?}", var.causality).to_lowercase()
        )));
    }
    if name == "run_index" {
        return Err(Refused(
            "run_index: the campaign sets the run index of each run itself (0..runs)".into(),
        ));
    }
    let value = parse_value(var, text).map_err(|e| Refused(e.to_string()))?;
    // The range check of the table, on its own row only (other rows are checked together
    // when the model is configured).
    Parameters::default()
        .set(var.name, value)
        .map_err(|e| Refused(e.to_string()))?;
    Ok(Assignment {
        name: var.name,
        value,
        text: s.to_string(),
    })
}

/// Applies the assignments, in order, to `p` (each was checked when parsed).
pub fn apply(p: &mut Parameters, sets: &[Assignment]) -> Result<(), model_description::ValueError> {
    for a in sets {
        p.set(a.name, a.value)?;
    }
    Ok(())
}

/// A comma-separated list of scenario names (`gyros`, `accelerometers`, …) or source names
/// (`gyro_white`, …), the value of `--only` and `--off`.
#[derive(Debug, Clone)]
pub struct SourceList {
    /// The named scenarios, in the order given.
    items: Vec<Scenario>,
    /// The list as given, for reports.
    text: String,
}

impl fmt::Display for SourceList {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.text)
    }
}

impl SourceList {
    /// The union of the listed sources and the listed names.
    fn union(&self) -> (SourceSet, Vec<&str>) {
        let mut set = SourceSet::NONE;
        for sc in &self.items {
            set = SourceSet(set.0 | sc.sources.0);
        }
        (set, self.items.iter().map(|s| s.name.as_str()).collect())
    }
}

/// clap's value parser of `--only` and `--off`: every name must be a scenario or a source.
pub fn source_list(list: &str) -> Result<SourceList, Refused> {
    let mut items = Vec::new();
    for item in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let sc = Scenario::by_name(item).ok_or_else(|| {
            let mut known: Vec<String> = Scenario::study().into_iter().map(|s| s.name).collect();
            for s in Source::ALL {
                if !known.iter().any(|k| k == s.name()) {
                    known.push(s.name().to_string());
                }
            }
            Refused(format!(
                "{item}: unknown source (known: {})",
                known.join(", ")
            ))
        })?;
        items.push(sc);
    }
    if items.is_empty() {
        return Err(Refused("empty list of sources".into()));
    }
    Ok(SourceList {
        items,
        text: list.to_string(),
    })
}

/// The selected sources: `--only` (default: every source) minus `--off`.
pub fn selection(only: Option<&SourceList>, off: Option<&SourceList>) -> Scenario {
    let (mut set, mut name) = match only {
        None => (SourceSet::ALL, "all".to_string()),
        Some(list) => {
            let (set, names) = list.union();
            (set, names.join("+"))
        }
    };
    if let Some(list) = off {
        let (minus, names) = list.union();
        set = SourceSet(set.0 & !minus.0);
        name = format!("{name}-{}", names.join("-"));
    }
    Scenario::new(&name, &name, set)
}

/// The parameter rows of the table: name, unit, default, description (for `inscoast params`).
pub fn table() -> String {
    let mut out = String::new();
    for v in VARIABLES
        .iter()
        .filter(|v| v.causality == Causality::Parameter)
    {
        let start = v.start.map(|s| s.to_string()).unwrap_or_default();
        let unit = if v.unit.is_empty() { "-" } else { v.unit };
        out.push_str(&format!(
            "{:<28} {:<10} {:>12}  {}\n",
            v.name, unit, start, v.description
        ));
    }
    out
}

/// Every parameter's value, for reports.
pub fn as_json(p: &Parameters) -> serde_json::Value {
    let mut m = serde_json::Map::new();
    for v in VARIABLES
        .iter()
        .filter(|v| v.causality == Causality::Parameter)
    {
        let val = match p.get(v.name) {
            Some(model_description::Value::Real(x)) => serde_json::json!(x),
            Some(model_description::Value::Integer(i)) => serde_json::json!(i),
            Some(model_description::Value::Boolean(b)) => serde_json::json!(b),
            None => serde_json::Value::Null,
        };
        m.insert(v.name.to_string(), val);
    }
    serde_json::Value::Object(m)
}
