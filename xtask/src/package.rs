//! `cargo xtask fmu`: release build, `modelDescription.xml` and `documentation/index.html`
//! from the variable table, the zip, then one smoke run of the packaged file.

use anyhow::{Context as _, Result, anyhow};
use std::fs;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use zip::write::SimpleFileOptions;

use crate::{cargo, fmu_path, import_run, target_dir};

/// Name of the library cargo builds (`[lib] name` of the fmu crate).
const CDYLIB: &str = "libinscoast_fmu.so";

pub fn fmu() -> Result<PathBuf> {
    let path = package()?;
    import_run::smoke(&path)?;
    Ok(path)
}

/// Builds and zips the FMU; returns its path.
pub fn package() -> Result<PathBuf> {
    println!("xtask fmu: cargo build --release -p inscoast-fmu");
    let status = cargo()
        .args(["build", "--release", "-p", "inscoast-fmu"])
        .status()
        .context("cannot run cargo")?;
    if !status.success() {
        return Err(anyhow!(
            "cargo build --release -p inscoast-fmu failed ({status})"
        ));
    }
    let so_path = target_dir().join("release").join(CDYLIB);
    let so = fs::read(&so_path).map_err(|e| anyhow!("cannot read {}: {e}", so_path.display()))?;
    let xml = model_description::model_description_xml();
    let html = model_description::documentation_html();

    let out = fmu_path();
    let dir = out.parent().expect("fmu path has a parent");
    fs::create_dir_all(dir).map_err(|e| anyhow!("cannot create {}: {e}", dir.display()))?;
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
    fs::rename(&tmp, &out).context("cannot move the FMU into place")?;
    println!(
        "xtask fmu: packaged {} ({} bytes, GUID {})",
        out.display(),
        fs::metadata(&out).map(|m| m.len()).unwrap_or(0),
        model_description::guid()
    );
    Ok(out)
}

fn write(path: &Path, bytes: &[u8]) -> Result<()> {
    fs::write(path, bytes).map_err(|e| anyhow!("cannot write {}: {e}", path.display()))
}

/// A zip with fixed timestamps, so the same inputs give the same archive.
fn zip_files(path: &Path, files: &[(&str, &[u8])]) -> Result<()> {
    let err = |e: &dyn std::fmt::Display| anyhow!("writing {}: {e}", path.display());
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
