//! Renders `modelDescription.xml` (FMI 2.0 Co-Simulation) from the variable table; the
//! FMU's GUID, a digest of the table's content, is derived in `guid`.

use std::io;

use quick_xml::Writer;
use quick_xml::events::{BytesDecl, Event};

use crate::{Bound, Causality, Kind, UNITS, VARIABLES, Value, Variable};

mod guid;

pub use guid::guid;

/// `modelName` and `modelIdentifier` (the shared library is `<modelIdentifier>.so`).
pub const MODEL_IDENTIFIER: &str = "InsCoast";

const DESCRIPTION: &str = "INS free-inertial coasting after GNSS loss: error propagation of a \
strapdown INS with a stochastic IMU error model, with covariance companion and alert-limit checks.";
const GENERATION_TOOL: &str = "inscoast model_description";
const START_TIME: &str = "0";
const STOP_TIME: &str = "20";
const STEP_SIZE: &str = "0.01";

/// An xs:double that reads back to the same f64 (`{}` of f64 is round-trip and never
/// "1e5"-style, which is valid xs:double anyway). `None` for NaN and ±∞, which the table's
/// XML never carries.
fn xs_double(x: f64) -> Option<String> {
    x.is_finite().then(|| format!("{x}"))
}

/// An integer bound for an Integer variable's min/max; `None` if it is not a whole i32.
fn xs_int(x: f64) -> Option<String> {
    (x.is_finite() && x.fract() == 0.0 && x >= f64::from(i32::MIN) && x <= f64::from(i32::MAX))
        .then(|| format!("{}", x as i32))
}

/// The complete `modelDescription.xml`, UTF-8, two-space indentation.
pub fn model_description_xml() -> String {
    let mut w = Writer::new_with_indent(Vec::new(), b' ', 2);
    write_document(&mut w).expect("writing XML into a Vec cannot fail");
    let mut text = String::from_utf8(w.into_inner()).expect("quick-xml writes the UTF-8 given");
    text.push('\n');
    text
}

fn write_document(w: &mut Writer<Vec<u8>>) -> io::Result<()> {
    w.write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))?;
    let guid = guid();
    let version = env!("CARGO_PKG_VERSION");
    w.create_element("fmiModelDescription")
        .with_attributes([
            ("fmiVersion", "2.0"),
            ("modelName", MODEL_IDENTIFIER),
            ("guid", guid.as_str()),
            ("description", DESCRIPTION),
            ("version", version),
            ("generationTool", GENERATION_TOOL),
            ("variableNamingConvention", "flat"),
            ("numberOfEventIndicators", "0"),
        ])
        .write_inner_content(|w| {
            write_co_simulation(w)?;
            write_unit_definitions(w)?;
            w.create_element("DefaultExperiment")
                .with_attributes([
                    ("startTime", START_TIME),
                    ("stopTime", STOP_TIME),
                    ("stepSize", STEP_SIZE),
                ])
                .write_empty()?;
            write_model_variables(w)?;
            write_model_structure(w)
        })?;
    Ok(())
}

fn write_co_simulation(w: &mut Writer<Vec<u8>>) -> io::Result<()> {
    w.create_element("CoSimulation")
        .with_attributes([
            ("modelIdentifier", MODEL_IDENTIFIER),
            ("canHandleVariableCommunicationStepSize", "true"),
            ("canInterpolateInputs", "false"),
            ("maxOutputDerivativeOrder", "0"),
            // Sic: the FMI 2.0 schema spells it this way.
            ("canRunAsynchronuously", "false"),
            ("canGetAndSetFMUstate", "true"),
            ("canSerializeFMUstate", "true"),
            ("canNotUseMemoryManagementFunctions", "true"),
            ("providesDirectionalDerivative", "false"),
        ])
        .write_empty()?;
    Ok(())
}

fn write_unit_definitions(w: &mut Writer<Vec<u8>>) -> io::Result<()> {
    w.create_element("UnitDefinitions")
        .write_inner_content(|w| {
            for (name, base) in UNITS {
                let unit = w.create_element("Unit").with_attribute(("name", *name));
                let Some(b) = base else {
                    unit.write_empty()?;
                    continue;
                };
                unit.write_inner_content(|w| {
                    let mut attrs: Vec<(&str, String)> = [("m", b.m), ("s", b.s), ("rad", b.rad)]
                        .into_iter()
                        .filter(|&(_, e)| e != 0)
                        .map(|(k, e)| (k, e.to_string()))
                        .collect();
                    if let Some(f) = xs_double(b.factor).filter(|_| b.factor != 1.0) {
                        attrs.push(("factor", f));
                    }
                    w.create_element("BaseUnit")
                        .with_attributes(borrowed(&attrs))
                        .write_empty()?;
                    Ok(())
                })?;
            }
            Ok(())
        })?;
    Ok(())
}

/// Owned attribute pairs, borrowed the way quick-xml's `with_attributes` takes them.
fn borrowed<'a>(attrs: &'a [(&'a str, String)]) -> impl Iterator<Item = (&'a str, &'a str)> {
    attrs.iter().map(|(k, v)| (*k, v.as_str()))
}

/// The `ScalarVariable` attributes of a row.
fn scalar_variable_attributes(v: &Variable) -> Vec<(&'static str, String)> {
    let mut a = vec![
        ("name", v.name.to_string()),
        ("valueReference", v.value_reference.to_string()),
        ("description", v.description.to_string()),
        ("causality", v.causality.to_string()),
        ("variability", v.variability.to_string()),
    ];
    // Parameters: initial="exact" (the default, written out). Inputs: no initial allowed.
    // Outputs: calculated is the default, and it forbids a start.
    if v.causality == Causality::Parameter {
        a.push(("initial", "exact".to_string()));
    }
    a
}

/// The attributes of a row's type element (`Real`, `Integer`, `Boolean`).
fn type_attributes(v: &Variable) -> Vec<(&'static str, String)> {
    let mut a = Vec::new();
    let bound = |b: Bound| match v.kind {
        Kind::Real => b.value().and_then(xs_double),
        Kind::Integer => b.value().and_then(xs_int),
        Kind::Boolean => None,
    };
    if v.kind == Kind::Real && !v.unit.is_empty() {
        a.push(("unit", v.unit.to_string()));
    }
    if v.causality != Causality::Output {
        match v.start {
            Some(Value::Real(x)) => {
                if let Some(s) = xs_double(x) {
                    a.push(("start", s));
                }
            }
            Some(Value::Integer(i)) => a.push(("start", i.to_string())),
            Some(Value::Boolean(b)) => a.push(("start", b.to_string())),
            None => {}
        }
    }
    if let Some(m) = bound(v.min) {
        a.push(("min", m));
    }
    if let Some(m) = bound(v.max) {
        a.push(("max", m));
    }
    a
}

fn write_model_variables(w: &mut Writer<Vec<u8>>) -> io::Result<()> {
    w.create_element("ModelVariables")
        .write_inner_content(|w| {
            for v in VARIABLES {
                let attrs = scalar_variable_attributes(v);
                let type_attrs = type_attributes(v);
                w.create_element("ScalarVariable")
                    .with_attributes(borrowed(&attrs))
                    .write_inner_content(|w| {
                        w.create_element(v.kind.to_string())
                            .with_attributes(borrowed(&type_attrs))
                            .write_empty()?;
                        Ok(())
                    })?;
            }
            Ok(())
        })?;
    Ok(())
}

/// 1-based ModelVariables indices of the outputs, ascending.
fn output_indices() -> Vec<usize> {
    VARIABLES
        .iter()
        .enumerate()
        .filter(|(_, v)| v.causality == Causality::Output)
        .map(|(i, _)| i + 1)
        .collect()
}

fn write_model_structure(w: &mut Writer<Vec<u8>>) -> io::Result<()> {
    let outputs = output_indices();
    // No `dependencies` attribute: every output may depend on every input and parameter.
    let unknowns = |w: &mut Writer<Vec<u8>>| -> io::Result<()> {
        for i in &outputs {
            w.create_element("Unknown")
                .with_attribute(("index", i.to_string().as_str()))
                .write_empty()?;
        }
        Ok(())
    };
    w.create_element("ModelStructure")
        .write_inner_content(|w| {
            w.create_element("Outputs").write_inner_content(unknowns)?;
            // Every output is initial="calculated", and there are no states or calculated
            // parameters: InitialUnknowns are exactly the outputs.
            w.create_element("InitialUnknowns")
                .write_inner_content(unknowns)?;
            Ok(())
        })?;
    Ok(())
}

#[cfg(test)]
mod tests;
