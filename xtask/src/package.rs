//! `cargo xtask fmu`: release build, `modelDescription.xml` and `documentation/index.html`
//! from the variable table, the zip, then one smoke run of the packaged file.

use std::fs;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use model_description::{Bound, Causality, Kind, VARIABLES, Variability};
use quick_xml::Writer;
use quick_xml::events::{BytesText, Event};
use zip::write::SimpleFileOptions;

use crate::{cargo, fmu_path, import_run, target_dir};

/// Name of the library cargo builds (`[lib] name` of the fmu crate).
const CDYLIB: &str = "libinscoast_fmu.so";

pub fn fmu() -> Result<PathBuf, String> {
    let path = package()?;
    import_run::smoke(&path)?;
    Ok(path)
}

/// Builds and zips the FMU; returns its path.
pub fn package() -> Result<PathBuf, String> {
    println!("xtask fmu: cargo build --release -p inscoast-fmu");
    let status = cargo()
        .args(["build", "--release", "-p", "inscoast-fmu"])
        .status()
        .map_err(|e| format!("cannot run cargo: {e}"))?;
    if !status.success() {
        return Err(format!(
            "cargo build --release -p inscoast-fmu failed ({status})"
        ));
    }
    let so_path = target_dir().join("release").join(CDYLIB);
    let so = fs::read(&so_path).map_err(|e| format!("cannot read {}: {e}", so_path.display()))?;
    let xml = model_description::model_description_xml();
    let html = documentation_html().map_err(|e| format!("documentation: {e}"))?;

    let out = fmu_path();
    let dir = out.parent().expect("fmu path has a parent");
    fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    // The unpacked files too, for reading without unzipping.
    write(&dir.join("modelDescription.xml"), xml.as_bytes())?;
    write(&dir.join("index.html"), html.as_bytes())?;
    let files: [(&str, &[u8]); 3] = [
        ("modelDescription.xml", xml.as_bytes()),
        ("binaries/linux64/InsCoast.so", &so),
        ("documentation/index.html", html.as_bytes()),
    ];
    let tmp = out.with_extension("fmu.partial");
    zip_files(&tmp, &files)?;
    fs::rename(&tmp, &out).map_err(|e| format!("cannot move the FMU into place: {e}"))?;
    println!(
        "xtask fmu: packaged {} ({} bytes, GUID {})",
        out.display(),
        fs::metadata(&out).map(|m| m.len()).unwrap_or(0),
        model_description::guid()
    );
    Ok(out)
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), String> {
    fs::write(path, bytes).map_err(|e| format!("cannot write {}: {e}", path.display()))
}

/// A zip with fixed timestamps, so the same inputs give the same archive.
fn zip_files(path: &Path, files: &[(&str, &[u8])]) -> Result<(), String> {
    let err = |e: &dyn std::fmt::Display| format!("writing {}: {e}", path.display());
    let file = fs::File::create(path).map_err(|e| err(&e))?;
    let mut zip = zip::ZipWriter::new(file);
    for (name, bytes) in files {
        let mode = if name.ends_with(".so") { 0o755 } else { 0o644 };
        let options = SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated)
            .last_modified_time(zip::DateTime::default())
            .unix_permissions(mode);
        zip.start_file(*name, options).map_err(|e| err(&e))?;
        zip.write_all(bytes).map_err(|e| err(&e))?;
    }
    zip.finish().map_err(|e| err(&e))?;
    Ok(())
}

fn range(min: Bound, max: Bound) -> String {
    let lo = match min {
        Bound::None => None,
        Bound::Inclusive(a) => Some(format!("≥ {a}")),
        Bound::Exclusive(a) => Some(format!("> {a}")),
    };
    let hi = match max {
        Bound::None => None,
        Bound::Inclusive(b) => Some(format!("≤ {b}")),
        Bound::Exclusive(b) => Some(format!("< {b}")),
    };
    match (lo, hi) {
        (Some(a), Some(b)) => format!("{a}, {b}"),
        (a, b) => a.or(b).unwrap_or_default(),
    }
}

/// `documentation/index.html`: the variable table as an HTML table, written with an XML
/// writer so every text is escaped.
fn documentation_html() -> std::io::Result<String> {
    let mut w = Writer::new_with_indent(Vec::new(), b' ', 1);
    w.write_event(Event::DocType(BytesText::from_escaped("html")))?;
    w.create_element("html")
        .with_attribute(("lang", "en"))
        .write_inner_content(|w| {
            w.create_element("head").write_inner_content(|w| {
                w.create_element("meta")
                    .with_attribute(("charset", "utf-8"))
                    .write_empty()?;
                w.create_element("title")
                    .write_text_content(BytesText::new("InsCoast FMU"))?;
                w.create_element("style").write_text_content(BytesText::new(
                    "table{border-collapse:collapse}td,th{border:1px solid #999;padding:2px 6px;text-align:left}",
                ))?;
                Ok(())
            })?;
            w.create_element("body").write_inner_content(|w| {
                w.create_element("h1")
                    .write_text_content(BytesText::new("InsCoast: INS free-inertial coasting"))?;
                w.create_element("p").write_text_content(BytesText::new(
                    "FMI 2.0 Co-Simulation FMU of inscoast: a strapdown INS and its truth side by side \
                     in NED, with the study's IMU error sources; outputs are INS − truth errors, the \
                     covariance companion's prediction and latched alert-limit flags. Communication \
                     steps of any size: the model steps on its fixed IMU grid, so outputs at a given \
                     time do not depend on the step size.",
                ))?;
                w.create_element("p").write_text_content(BytesText::new(&format!(
                    "GUID {}. Default experiment 0–20 s, step 0.01 s.",
                    model_description::guid()
                )))?;
                w.create_element("table").write_inner_content(|w| {
                    w.create_element("tr").write_inner_content(|w| {
                        for h in [
                            "name", "vr", "causality", "variability", "type", "unit", "start",
                            "range", "description",
                        ] {
                            w.create_element("th").write_text_content(BytesText::new(h))?;
                        }
                        Ok(())
                    })?;
                    for v in VARIABLES {
                        let cells = [
                            v.name.to_string(),
                            v.value_reference.to_string(),
                            match v.causality {
                                Causality::Parameter => "parameter",
                                Causality::Input => "input",
                                Causality::Output => "output",
                            }
                            .to_string(),
                            match v.variability {
                                Variability::Fixed => "fixed",
                                Variability::Tunable => "tunable",
                                Variability::Discrete => "discrete",
                                Variability::Continuous => "continuous",
                            }
                            .to_string(),
                            match v.kind {
                                Kind::Real => "Real",
                                Kind::Integer => "Integer",
                                Kind::Boolean => "Boolean",
                            }
                            .to_string(),
                            v.unit.to_string(),
                            v.start.map(|s| s.to_string()).unwrap_or_default(),
                            range(v.min, v.max),
                            v.description.to_string(),
                        ];
                        w.create_element("tr").write_inner_content(|w| {
                            for c in &cells {
                                w.create_element("td").write_text_content(BytesText::new(c))?;
                            }
                            Ok(())
                        })?;
                    }
                    Ok(())
                })?;
                Ok(())
            })?;
            Ok(())
        })?;
    let mut s = String::from_utf8(w.into_inner()).expect("UTF-8 in, UTF-8 out");
    s.push('\n');
    Ok(s)
}
