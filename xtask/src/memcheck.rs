//! `cargo xtask memcheck`: valgrind's memcheck on a representative FMU session, run by a
//! small C host (`memcheck_host.c`) against the packaged FMU's shared library. Passes when
//! valgrind reports 0 errors and 0 bytes definitely lost and the host saw every status it
//! expected.

use anyhow::{Result, anyhow};
use std::process::Command;

use crate::{fmu_path, target_dir};

const HOST_C: &str = include_str!("memcheck_host.c");

pub fn memcheck() -> Result<()> {
    let fmu = fmu_path();
    if !fmu.exists() {
        crate::package::fmu()?;
    }
    let dir = target_dir().join("memcheck");
    std::fs::create_dir_all(&dir).map_err(|e| anyhow!("{}: {e}", dir.display()))?;
    // The shared library, from the package itself.
    let file = std::fs::File::open(&fmu).map_err(|e| anyhow!("{}: {e}", fmu.display()))?;
    let mut zip = zip::ZipArchive::new(file).map_err(|e| anyhow!("{}: {e}", fmu.display()))?;
    let mut so = zip
        .by_name("binaries/linux64/InsCoast.so")
        .map_err(|e| anyhow!("{}: {e}", fmu.display()))?;
    let lib = dir.join("InsCoast.so");
    let mut out = std::fs::File::create(&lib).map_err(|e| anyhow!("{}: {e}", lib.display()))?;
    std::io::copy(&mut so, &mut out).map_err(|e| anyhow!("{}: {e}", lib.display()))?;
    let src = dir.join("memcheck_host.c");
    std::fs::write(&src, HOST_C).map_err(|e| anyhow!("{}: {e}", src.display()))?;
    let host = dir.join("memcheck_host");
    let cc = Command::new("cc")
        .arg("-O1")
        .arg("-g")
        .arg("-o")
        .arg(&host)
        .arg(&src)
        .arg("-ldl")
        .status()
        .map_err(|e| anyhow!("cc: {e} (a C compiler is needed)"))?;
    if !cc.success() {
        return Err(anyhow!("cc: compiling the memcheck host failed"));
    }
    let guid = model_description::guid();
    let o = Command::new("valgrind")
        .args([
            "--tool=memcheck",
            "--leak-check=full",
            "--show-leak-kinds=definite",
            "--errors-for-leak-kinds=definite",
            "--error-exitcode=99",
        ])
        .arg(&host)
        .arg(&lib)
        .arg(&guid)
        .output()
        .map_err(|e| anyhow!("valgrind: {e} (Debian: apt-get install valgrind)"))?;
    let err = String::from_utf8_lossy(&o.stderr);
    let summary: Vec<&str> = err
        .lines()
        .filter(|l| l.contains("ERROR SUMMARY") || l.contains("definitely lost"))
        .collect();
    for l in &summary {
        println!("{l}");
    }
    print!("{}", String::from_utf8_lossy(&o.stdout));
    let clean = err.contains("ERROR SUMMARY: 0 errors")
        && (!err.contains("definitely lost:") || err.contains("definitely lost: 0 bytes"));
    if o.status.success() && clean {
        println!("memcheck: 1 passed, 0 failed");
        Ok(())
    } else {
        eprintln!("{err}");
        println!("memcheck: 0 passed, 1 failed");
        Err(anyhow!(
            "valgrind memcheck failed (exit {:?})",
            o.status.code()
        ))
    }
}
