//! Command-line parameters: `--set name=value` against the one variable table, `--only`
//! source selections. Names, units and ranges all come from `model_description`; this
//! module keeps no list of its own.

use anyhow::{Context as _, Result, anyhow};
use inscoast::campaign::Scenario;
use inscoast::{Parameters, Source, SourceSet};
use model_description::{Causality, VARIABLES, by_name, parse_value};

/// Applies `name=value` assignments, in order, to `p`. The error names the parameter, the
/// value and the rule.
pub fn apply(p: &mut Parameters, sets: &[String]) -> Result<()> {
    for s in sets {
        let (name, text) = s.split_once('=').with_context(|| {
            format!("--set {s:?}: expected name=value (e.g. --set gyro_gm_tau_s=3)")
        })?;
        let name = name.trim();
        let var = by_name(name).with_context(|| {
            format!("--set {name}: no parameter of that name (`inscoast params` lists them)")
        })?;
        if var.causality != Causality::Parameter {
            return Err(anyhow!(
                "--set {name}: is an {}, not a parameter",
                format!("{:?}", var.causality).to_lowercase()
            ));
        }
        if name == "run_index" {
            return Err(anyhow!(
                "--set run_index: the campaign sets the run index of each run itself (0..runs)"
            ));
        }
        let value = parse_value(var, text)?;
        p.set(name, value)?;
    }
    Ok(())
}

/// Parses a comma-separated list of scenario names (`gyros`, `accelerometers`, …) or source
/// names (`gyro_white`, …) into the union of their sources and the joined names.
fn source_list(flag: &str, list: &str) -> Result<(SourceSet, Vec<String>)> {
    let mut set = SourceSet::NONE;
    let mut names = Vec::new();
    for item in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let sc = Scenario::by_name(item).with_context(|| {
            let mut known: Vec<String> = Scenario::study().into_iter().map(|s| s.name).collect();
            for s in Source::ALL {
                if !known.iter().any(|k| k == s.name()) {
                    known.push(s.name().to_string());
                }
            }
            format!(
                "{flag} {item}: unknown source (known: {})",
                known.join(", ")
            )
        })?;
        set = SourceSet(set.0 | sc.sources.0);
        names.push(sc.name);
    }
    if names.is_empty() {
        return Err(anyhow!("{flag}: empty list of sources"));
    }
    Ok((set, names))
}

/// The sources of `inscoast campaign`: `--only` (default: every source) minus `--off`.
pub fn selection(only: Option<&str>, off: Option<&str>) -> Result<Scenario> {
    let (mut set, mut name) = match only {
        None => (SourceSet::ALL, "all".to_string()),
        Some(list) => {
            let (set, names) = source_list("--only", list)?;
            (set, names.join("+"))
        }
    };
    if let Some(list) = off {
        let (minus, names) = source_list("--off", list)?;
        set = SourceSet(set.0 & !minus.0);
        name = format!("{name}-{}", names.join("-"));
    }
    Ok(Scenario::new(&name, &name, set))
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
