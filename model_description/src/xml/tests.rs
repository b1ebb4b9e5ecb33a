//! The rendered XML against the table: its header, rows, values, units, structure, GUID.

use super::guid::guid_of;
use super::*;
use crate::Variability;
use quick_xml::Reader;
use quick_xml::events::BytesStart;
use std::collections::{HashMap, HashSet};

/// An element of the parsed document: its path from the root and its attributes.
struct Element {
    path: String,
    attrs: HashMap<String, String>,
}

fn attrs_of(e: &BytesStart) -> HashMap<String, String> {
    e.attributes()
        .map(|a| {
            let a = a.expect("well-formed attribute");
            let key = String::from_utf8(a.key.as_ref().to_vec()).expect("UTF-8 key");
            let value = a.unescape_value().expect("valid escape").into_owned();
            (key, value)
        })
        .collect()
}

fn parse(xml: &str) -> Vec<Element> {
    let mut reader = Reader::from_str(xml);
    reader.config_mut().trim_text(true);
    let mut stack: Vec<String> = Vec::new();
    let mut out = Vec::new();
    loop {
        match reader.read_event().expect("well-formed XML") {
            Event::Start(e) => {
                stack.push(String::from_utf8(e.name().as_ref().to_vec()).unwrap());
                out.push(Element {
                    path: stack.join("/"),
                    attrs: attrs_of(&e),
                });
            }
            Event::Empty(e) => {
                let name = String::from_utf8(e.name().as_ref().to_vec()).unwrap();
                out.push(Element {
                    path: format!("{}/{name}", stack.join("/")),
                    attrs: attrs_of(&e),
                });
            }
            Event::End(_) => {
                stack.pop();
            }
            Event::Eof => break,
            Event::Text(t) => panic!("unexpected text {t:?}"),
            _ => {}
        }
    }
    assert!(stack.is_empty(), "unclosed elements {stack:?}");
    out
}

const SV: &str = "fmiModelDescription/ModelVariables/ScalarVariable";

/// (ScalarVariable attributes, type element name, type element attributes) in order.
fn scalar_variables(doc: &[Element]) -> Vec<(&Element, &Element)> {
    let mut out = Vec::new();
    for (i, e) in doc.iter().enumerate() {
        if e.path == SV {
            let child = &doc[i + 1];
            assert!(child.path.starts_with(&format!("{SV}/")), "{}", child.path);
            out.push((e, child));
        }
    }
    out
}

fn indices(doc: &[Element], path: &str) -> Vec<usize> {
    doc.iter()
        .filter(|e| e.path == path)
        .map(|e| e.attrs["index"].parse().expect("integer index"))
        .collect()
}

#[test]
fn xml_parses_and_has_the_header() {
    let xml = model_description_xml();
    assert!(xml.starts_with("<?xml version=\"1.0\" encoding=\"UTF-8\"?>"));
    let doc = parse(&xml);
    let root = &doc[0];
    assert_eq!(root.path, "fmiModelDescription");
    assert_eq!(root.attrs["fmiVersion"], "2.0");
    assert_eq!(root.attrs["modelName"], MODEL_IDENTIFIER);
    assert_eq!(root.attrs["guid"], guid());
    assert_eq!(root.attrs["variableNamingConvention"], "flat");
    assert_eq!(root.attrs["numberOfEventIndicators"], "0");
    let cs: Vec<_> = doc
        .iter()
        .filter(|e| e.path == "fmiModelDescription/CoSimulation")
        .collect();
    assert_eq!(cs.len(), 1);
    assert_eq!(cs[0].attrs["modelIdentifier"], MODEL_IDENTIFIER);
    assert_eq!(cs[0].attrs["canRunAsynchronuously"], "false");
    assert!(!doc.iter().any(|e| e.path.ends_with("ModelExchange")));
    // Child order the schema requires.
    let top: Vec<_> = doc
        .iter()
        .filter(|e| e.path.matches('/').count() == 1)
        .map(|e| e.path.trim_start_matches("fmiModelDescription/"))
        .collect();
    assert_eq!(
        top,
        [
            "CoSimulation",
            "UnitDefinitions",
            "DefaultExperiment",
            "ModelVariables",
            "ModelStructure"
        ]
    );
}

#[test]
fn one_scalar_variable_per_row_in_order() {
    let xml = model_description_xml();
    let doc = parse(&xml);
    let svs = scalar_variables(&doc);
    assert_eq!(svs.len(), VARIABLES.len());
    for ((sv, ty), v) in svs.iter().zip(VARIABLES) {
        assert_eq!(sv.attrs["name"], v.name);
        assert_eq!(sv.attrs["valueReference"], v.value_reference.to_string());
        assert_eq!(sv.attrs["description"], v.description);
        assert_eq!(ty.path, format!("{SV}/{}", v.kind));
        match v.causality {
            Causality::Parameter => {
                assert_eq!(sv.attrs["initial"], "exact", "{}", v.name);
                assert!(ty.attrs.contains_key("start"), "{}", v.name);
            }
            Causality::Input => {
                assert!(!sv.attrs.contains_key("initial"), "{}", v.name);
                assert!(ty.attrs.contains_key("start"), "{}", v.name);
            }
            Causality::Output => {
                assert!(!sv.attrs.contains_key("initial"), "{}", v.name);
                assert!(!ty.attrs.contains_key("start"), "{}", v.name);
            }
        }
        if v.variability == Variability::Continuous {
            assert_eq!(v.kind, Kind::Real, "{}", v.name);
        }
    }
}

#[test]
fn values_round_trip() {
    let xml = model_description_xml();
    let doc = parse(&xml);
    for ((_, ty), v) in scalar_variables(&doc).iter().zip(VARIABLES) {
        let attr = |k: &str| ty.attrs.get(k).map(String::as_str);
        match (v.kind, v.start) {
            (Kind::Real, Some(Value::Real(x))) if v.causality != Causality::Output => {
                assert_eq!(attr("start").unwrap().parse::<f64>().unwrap(), x);
            }
            (Kind::Integer, Some(Value::Integer(i))) => {
                assert_eq!(attr("start").unwrap().parse::<i32>().unwrap(), i);
            }
            (Kind::Boolean, Some(Value::Boolean(b))) => {
                assert_eq!(attr("start"), Some(if b { "true" } else { "false" }));
            }
            _ => {}
        }
        for (key, b) in [("min", v.min), ("max", v.max)] {
            match (v.kind, b.value()) {
                (Kind::Integer, Some(m)) => {
                    let got: i32 = attr(key).unwrap().parse().expect("integer bound");
                    assert_eq!(f64::from(got), m, "{} {key}", v.name);
                }
                (Kind::Real, Some(m)) => {
                    let got: f64 = attr(key).unwrap().parse().unwrap();
                    assert_eq!(got, m, "{} {key}", v.name);
                }
                _ => assert_eq!(attr(key), None, "{} {key}", v.name),
            }
        }
        for value in ty.attrs.values() {
            assert!(!value.to_ascii_lowercase().contains("inf"), "{}", v.name);
            assert!(!value.to_ascii_lowercase().contains("nan"), "{}", v.name);
        }
    }
}

#[test]
fn every_unit_referenced_is_declared() {
    let xml = model_description_xml();
    let doc = parse(&xml);
    let declared: Vec<_> = doc
        .iter()
        .filter(|e| e.path == "fmiModelDescription/UnitDefinitions/Unit")
        .map(|e| e.attrs["name"].as_str())
        .collect();
    let unique: HashSet<_> = declared.iter().collect();
    assert_eq!(unique.len(), declared.len(), "duplicate unit");
    let mut used = 0;
    for (_, ty) in scalar_variables(&doc) {
        if let Some(u) = ty.attrs.get("unit") {
            used += 1;
            assert!(declared.contains(&u.as_str()), "undeclared unit {u}");
        }
    }
    assert!(used > 0);
    // BaseUnit: only non-zero exponents, factor only when not 1.
    for e in doc.iter().filter(|e| e.path.ends_with("/Unit/BaseUnit")) {
        for (k, val) in &e.attrs {
            if k == "factor" {
                assert_ne!(val.parse::<f64>().unwrap(), 1.0);
            } else {
                assert_ne!(val.parse::<i32>().unwrap(), 0, "{k}");
            }
        }
    }
    let deg = doc
        .iter()
        .position(|e| e.path.ends_with("/Unit") && e.attrs["name"] == "deg")
        .unwrap();
    let base = &doc[deg + 1];
    assert!(base.path.ends_with("/BaseUnit"));
    assert_eq!(base.attrs["rad"], "1");
    assert_eq!(
        base.attrs["factor"].parse::<f64>().unwrap(),
        std::f64::consts::PI / 180.0
    );
}

#[test]
fn model_structure_lists_exactly_the_outputs() {
    let xml = model_description_xml();
    let doc = parse(&xml);
    let svs = scalar_variables(&doc);
    let outputs = indices(&doc, "fmiModelDescription/ModelStructure/Outputs/Unknown");
    let initial = indices(
        &doc,
        "fmiModelDescription/ModelStructure/InitialUnknowns/Unknown",
    );
    let expected: Vec<usize> = svs
        .iter()
        .enumerate()
        .filter(|(_, (sv, _))| sv.attrs["causality"] == "output")
        .map(|(i, _)| i + 1)
        .collect();
    assert!(!expected.is_empty());
    assert_eq!(outputs, expected);
    assert_eq!(initial, expected);
    assert!(initial.windows(2).all(|w| w[0] < w[1]));
    for e in doc.iter().filter(|e| e.path.ends_with("/Unknown")) {
        assert!(!e.attrs.contains_key("dependencies"));
    }
}

#[test]
fn guid_is_stable_and_tracks_the_table() {
    let g = guid();
    assert_eq!(g, guid());
    assert_eq!(g, guid_of(VARIABLES));
    assert_eq!(g.len(), 38);
    let groups: Vec<_> = g.trim_matches(['{', '}']).split('-').collect();
    assert_eq!(
        groups.iter().map(|s| s.len()).collect::<Vec<_>>(),
        [8, 4, 4, 4, 12]
    );
    assert!(groups.concat().chars().all(|c| c.is_ascii_hexdigit()));

    let mut changed: Vec<Variable> = VARIABLES.to_vec();
    let others = [
        guid_of(&changed[1..]),
        {
            changed[0].description = "another description";
            guid_of(&changed)
        },
        {
            changed = VARIABLES.to_vec();
            changed[3].start = Some(Value::Real(200.0));
            guid_of(&changed)
        },
        {
            changed = VARIABLES.to_vec();
            changed[3].max = Bound::Exclusive(1.0e5);
            guid_of(&changed)
        },
        {
            changed = VARIABLES.to_vec();
            changed.swap(0, 1);
            guid_of(&changed)
        },
    ];
    for o in &others {
        assert_ne!(*o, g);
    }
    assert_eq!(
        others.iter().collect::<HashSet<_>>().len(),
        others.len(),
        "distinct changes collide"
    );
}
