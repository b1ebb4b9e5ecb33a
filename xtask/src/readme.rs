//! `cargo xtask readme`: rewrites the README's generated tables from the current code — the
//! reproduced table (`inscoast reproduce --readme`), the calibration table (`inscoast
//! calibrate --readme`), and the power and normality tables (the verification tests that
//! measure them, with `INSCOAST_WRITE_README=1`). Tests fail while the README differs.

use crate::{cargo, root};
use anyhow::{Context as _, Result, anyhow};

fn run(mut c: std::process::Command, what: &str) -> Result<()> {
    println!("xtask readme: {what}");
    let status = c.current_dir(root()).status().context("cannot run cargo")?;
    if status.success() {
        Ok(())
    } else {
        Err(anyhow!("{what} failed ({status})"))
    }
}

pub fn readme() -> Result<()> {
    let readme = root().join("README.md");
    let readme = readme
        .to_str()
        .context("README path is not UTF-8")?
        .to_string();
    for (sub, args) in [("reproduce", vec!["--no-figures"]), ("calibrate", vec![])] {
        let mut c = cargo();
        c.args(["run", "--release", "-q", "-p", "inscoast-cli", "--", sub])
            .args(args)
            .args(["--readme", &readme]);
        run(c, &format!("inscoast {sub} --readme README.md"))?;
    }
    let mut c = cargo();
    c.args([
        "test",
        "--release",
        "-p",
        "inscoast-verification",
        "--test",
        "power",
        "--test",
        "normality",
    ])
    .env("INSCOAST_WRITE_README", "1");
    run(
        c,
        "power and normality tables (tests/tests/power.rs, normality.rs)",
    )
}
