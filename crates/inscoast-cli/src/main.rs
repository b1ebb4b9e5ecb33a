//! `inscoast`: the campaign tool. Reproduces the DLR study (all sources and each source
//! alone), runs campaigns of any parameter set, calibrates the unstated Gauss–Markov time
//! constants, and writes reports and figures. The physics is the `inscoast` library's; this
//! binary parses, schedules, reports and draws.

#[macro_use]
mod output;
mod calibrate;
mod commands;
mod design;
mod figures;
mod figures_imu;
mod params;
mod readme;
mod report;
mod study;
mod summary;

use clap::{Parser, Subcommand};
use commands::{
    calibrate as calibrate_cmd, campaign, covariance, design as design_cmd, imu, integrity,
    reproduce,
};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "inscoast",
    version,
    about = "Free-inertial INS error propagation after GNSS loss: Monte Carlo campaigns of the DLR study (Felux, Rippl & Grosch).",
    long_about = "Free-inertial INS error propagation after GNSS loss: Monte Carlo campaigns of the DLR study (Felux, Rippl & Grosch).\n\n\
Units: times in seconds (s), position errors in metres (m); parameters are set in the units of the variable table \
(deg, deg/s, deg/s/√s, g, g/√s, m, m/s, s, Hz, ppm, mrad) — `inscoast params` lists every name, unit and default.\n\
Run i of a campaign with seed S is the FMU InsCoast.fmu with parameters seed = S, run_index = i."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The study's campaign: all sources and each source alone, side by side with PAPER.md.
    Reproduce(reproduce::ReproduceArgs),
    /// A campaign of any parameter set and source selection, with streaming statistics.
    Campaign(campaign::CampaignArgs),
    /// Fit gyro_gm_tau_s and accel_gm_tau_s (s) to the study's per-source mean errors.
    Calibrate(calibrate_cmd::CalibrateArgs),
    /// Analytic σ(t) and exceedance probabilities from the covariance companion.
    Covariance(covariance::CovarianceArgs),
    /// Exceedance probabilities of the full model down to 1e-9 and below (importance
    /// sampling), coast time at an integrity risk, protection levels.
    Integrity(Box<integrity::IntegrityArgs>),
    /// List every parameter of the variable table: name, unit, default, meaning.
    Params,
    /// IMU presets: their datasheet terms and sources (`list`), Allan-deviation figures (`allan`).
    Imu(imu::ImuArgs),
    /// The inverse question: coast time per IMU preset, and the largest σ scale of a source
    /// group that meets a coast time at a limit and a risk.
    Design(design_cmd::DesignArgs),
}

fn main() -> ExitCode {
    // A panic is a bug the tests must find; should one still happen, one line, no backtrace.
    std::panic::set_hook(Box::new(|info| {
        let at = info
            .location()
            .map(|place| format!(" at {place}"))
            .unwrap_or_default();
        let what = info.payload_as_str().unwrap_or("panic").replace('\n', " ");
        eprintln!("error: internal error (a bug, please report it): {what}{at}");
    }));
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(
                e.kind(),
                ErrorKind::DisplayHelp
                    | ErrorKind::DisplayVersion
                    | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
            ) {
                let _ = e.print();
                return if e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
                    ExitCode::from(2)
                } else {
                    ExitCode::SUCCESS
                };
            }
            // One line: clap's first line names the argument and the rule.
            let text = e.to_string();
            eprintln!("{}", text.lines().next().unwrap_or("error: bad arguments"));
            // A value the variable table refuses exits as one the model refuses.
            let refused = std::error::Error::source(&e).is_some_and(|s| s.is::<params::Refused>());
            return ExitCode::from(if refused { 1 } else { 2 });
        }
    };
    let result = match cli.command {
        Command::Reproduce(a) => reproduce::run(a),
        Command::Campaign(a) => campaign::run(a),
        Command::Calibrate(a) => calibrate_cmd::run(a),
        Command::Covariance(a) => covariance::run(a),
        Command::Integrity(a) => integrity::run(*a),
        Command::Params => {
            out!("{}", params::table());
            Ok(())
        }
        Command::Imu(a) => imu::run(a).map(|text| out!("{text}")),
        Command::Design(a) => design_cmd::run(a).map(|text| out!("{text}")),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(msg) => {
            eprintln!("error: {msg:#}");
            ExitCode::from(1)
        }
    }
}
