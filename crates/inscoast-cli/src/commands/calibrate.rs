//! `inscoast calibrate`: runs the fit of [`crate::calibrate`] for both time constants and
//! prints it, into the README block and a JSON file on request.

use super::{CommonArgs, base_parameters, checked, pool};
use crate::output::StagedFile;
use crate::{calibrate, readme, study};
use anyhow::{Result, anyhow};
use clap::Args;
use serde_json::json;
use std::path::PathBuf;
use std::time::Instant;

/// `--runs` of the fit: at least 2, because the fitted τ's range comes from the standard
/// error of the mean error, which one run has none of.
fn fit_runs_parser(s: &str) -> Result<u64, String> {
    checked(
        s,
        |&n| n >= 2,
        "must be a whole number >= 2 (runs per campaign: the τ range needs their standard deviation)",
    )
}

#[derive(Args)]
pub struct CalibrateArgs {
    /// Monte Carlo runs per campaign, at least 2 (the study: 1000).
    #[arg(long, default_value_t = study::RUNS, value_name = "N", value_parser = fit_runs_parser, allow_negative_numbers = true)]
    pub runs: u64,
    /// Also write the fit as JSON to this file.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Rewrite the calibration table between the `calibration-table` markers of this
    /// Markdown file (the README; `cargo xtask readme` does this).
    #[arg(long, value_name = "FILE")]
    pub readme: Option<PathBuf>,
    #[command(flatten)]
    pub common: CommonArgs,
}

pub fn run(a: CalibrateArgs) -> Result<()> {
    let p = base_parameters(&a.common)?;
    if p.noise_model != 0 {
        return Err(anyhow!(
            "noise_model = {}: calibrate fits the Table 2 time constants, which the datasheet noise model does not use",
            p.noise_model
        ));
    }
    // Checked before the campaigns start.
    inscoast::ModelConfig::new(&p)?;
    let json_file = a
        .json
        .as_deref()
        .map(|f| StagedFile::new(f, "--json"))
        .transpose()?;
    if let Some(f) = &a.readme {
        readme::check_markers(f, "calibration-table")?;
    }
    let pool = pool(&a.common)?;
    let t0 = Instant::now();
    let fits = pool.install(|| -> Result<Vec<_>> {
        Ok(vec![
            calibrate::fit(&p, "gyro_gm_tau_s", "gyros", a.runs)?,
            calibrate::fit(&p, "accel_gm_tau_s", "accelerometers", a.runs)?,
        ])
    })?;
    out!("{}", calibrate::report(&p, a.runs, &fits));
    outln!(
        "({} campaigns of {} runs in {:.1} s)",
        fits.iter().map(|f| f.campaigns).sum::<usize>(),
        a.runs,
        t0.elapsed().as_secs_f64()
    );
    if let Some(f) = &a.readme {
        readme::write_block(
            f,
            "calibration-table",
            &readme::calibration(&p, a.runs, &fits),
        )?;
    }
    if let Some(f) = json_file {
        let doc = json!({
            "runs": a.runs,
            "seed": p.seed,
            "noise_reading": {"gm_convention": p.gm_convention, "white_convention": p.white_convention, "imu_rate_hz": p.imu_rate_hz, "gm_start_steady": p.gm_start_steady},
            "fits": fits,
        });
        f.commit(&serde_json::to_vec_pretty(&doc)?)?;
    }
    Ok(())
}
