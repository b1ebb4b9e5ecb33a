//! `inscoast`: the campaign tool. Reproduces the DLR study (all sources and each source
//! alone), runs campaigns of any parameter set, calibrates the unstated Gauss–Markov time
//! constants, and writes reports and figures. The physics is the `inscoast` library's; this
//! binary parses, schedules, reports and draws.

mod calibrate;
mod covariance_cmd;
mod design;
mod figures;
mod figures_imu;
mod imu;
mod integrity_cmd;
mod integrity_figures;
mod output;
mod params;
mod partial;
mod readme;
mod report;
mod study;

use clap::{Args, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use inscoast::campaign::{CampaignSpec, Scenario, run_campaign, scenario_config};
use inscoast::{Parameters, Value};
use output::{StagedFile, Staging};
use report::ScenarioResult;
use serde_json::json;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

/// Writes to stdout. A closed pipe (`inscoast … | head`) is not an error of the tool: the
/// rest of the text is dropped and the command finishes its work (files are still written).
fn say(text: &str) {
    use std::io::Write;
    if let Err(e) = std::io::stdout().lock().write_all(text.as_bytes())
        && e.kind() != std::io::ErrorKind::BrokenPipe
    {
        eprintln!("error: writing to stdout: {e}");
    }
}

macro_rules! out {
    ($($t:tt)*) => { say(&format!($($t)*)) };
}

macro_rules! outln {
    () => { say("\n") };
    ($($t:tt)*) => { say(&format!("{}\n", format!($($t)*))) };
}

/// Per-run values kept for figures, per scenario and error component: beyond this many
/// (runs × output times) the figures show the first runs only, so memory stays bounded.
const MAX_RECORDED_VALUES: u64 = 2_000_000;
/// Final N/E/D errors kept for histograms (24 bytes each).
const MAX_RECORDED_FINALS: u64 = 1_000_000;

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
    Reproduce(ReproduceArgs),
    /// A campaign of any parameter set and source selection, with streaming statistics.
    Campaign(CampaignArgs),
    /// Fit gyro_gm_tau_s and accel_gm_tau_s (s) to the study's per-source mean errors.
    Calibrate(CalibrateArgs),
    /// Analytic σ(t) and exceedance probabilities from the covariance companion.
    Covariance(CovarianceArgs),
    /// Exceedance probabilities of the full model down to 1e-9 and below (importance
    /// sampling), coast time at an integrity risk, protection levels.
    Integrity(Box<integrity_cmd::IntegrityArgs>),
    /// List every parameter of the variable table: name, unit, default, meaning.
    Params,
    /// IMU presets: their datasheet terms and sources (`list`), Allan-deviation figures (`allan`).
    Imu(imu::ImuArgs),
    /// The inverse question: coast time per IMU preset, and the largest σ scale of a source
    /// group that meets a coast time at a limit and a risk.
    Design(design::DesignArgs),
}

fn runs_parser(s: &str) -> Result<u64, String> {
    match s.parse::<u64>() {
        Ok(0) => Err("must be at least 1 (number of Monte Carlo runs)".into()),
        Ok(n) => Ok(n),
        Err(_) => Err("must be a whole number >= 1 (number of Monte Carlo runs)".into()),
    }
}

fn threads_parser(s: &str) -> Result<usize, String> {
    match s.parse::<usize>() {
        Ok(0) | Err(_) => Err("must be a whole number >= 1 (worker threads)".into()),
        Ok(n) => Ok(n),
    }
}

fn seconds_parser(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        _ => Err("must be a finite number of seconds > 0".into()),
    }
}

#[derive(Args)]
struct Common {
    /// Random seed (the FMU parameter `seed`); default: the table's.
    #[arg(long, value_name = "S")]
    seed: Option<u32>,
    /// Worker threads (default: all cores). The numbers do not depend on it.
    #[arg(long, value_name = "N", value_parser = threads_parser)]
    threads: Option<usize>,
    /// Set a parameter of the variable table, in its unit, e.g. `--set gyro_gm_tau_s=3`
    /// (s) or `--set init_yaw_sigma_deg=0.1` (deg). Repeatable; `inscoast params` lists them.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    set: Vec<String>,
    /// Start from an IMU preset (`inscoast imu list`), applied before any --set.
    #[arg(long, value_name = "NAME")]
    imu: Option<String>,
}

#[derive(Args)]
struct ReproduceArgs {
    /// Monte Carlo runs per scenario (the study: 1000).
    #[arg(long, default_value_t = study::RUNS, value_name = "N", value_parser = runs_parser, allow_negative_numbers = true)]
    runs: u64,
    /// Directory for summary.json, timeseries_<scenario>.csv and the figures (created if
    /// missing; its parent must exist). Without it only the tables are printed.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Skip the figures (PNG/SVG); summary.json and CSV are still written with --out.
    #[arg(long)]
    no_figures: bool,
    /// Rewrite the reproduced table between the `reproduced-table` markers of this
    /// Markdown file (the README; `cargo xtask readme` does this).
    #[arg(long, value_name = "FILE")]
    readme: Option<PathBuf>,
    /// Coasting time per run (s); the study: 20.
    #[arg(long, default_value_t = study::DURATION_S, value_name = "T", value_parser = seconds_parser, allow_negative_numbers = true)]
    duration_s: f64,
    /// Interval of the time series (s), rounded to whole IMU samples.
    #[arg(long, default_value_t = inscoast::campaign::DEFAULT_OUTPUT_INTERVAL_S, value_name = "DT", value_parser = seconds_parser, allow_negative_numbers = true)]
    output_interval_s: f64,
    #[command(flatten)]
    common: Common,
}

#[derive(Args)]
struct CampaignArgs {
    /// Monte Carlo runs (run indices 0..N).
    #[arg(long, default_value_t = study::RUNS, value_name = "N", value_parser = runs_parser, allow_negative_numbers = true)]
    runs: u64,
    /// Coasting time per run (s).
    #[arg(long, default_value_t = study::DURATION_S, value_name = "T", value_parser = seconds_parser, allow_negative_numbers = true)]
    duration_s: f64,
    /// Only these sources, comma-separated: scenario names (init_velocity, accelerometers,
    /// init_attitude, gyros, init_position) or source names (gyro_white, accel_turn_on, …).
    /// Default: every source (each still needs a non-zero σ to act).
    #[arg(long, value_name = "LIST")]
    only: Option<String>,
    /// Switch these sources off (same names as --only), e.g. `--off gyros,init_position`.
    #[arg(long, value_name = "LIST")]
    off: Option<String>,
    /// Directory for summary.json and timeseries.csv.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Write every run's final north/east/down position error (m) to this JSON file
    /// (for comparing with the FMU run by run).
    #[arg(long, value_name = "FILE")]
    dump_final: Option<PathBuf>,
    /// Interval of the time series (s), rounded to whole IMU samples.
    #[arg(long, default_value_t = inscoast::campaign::DEFAULT_OUTPUT_INTERVAL_S, value_name = "DT", value_parser = seconds_parser, allow_negative_numbers = true)]
    output_interval_s: f64,
    /// Run only the run indices A..B (half-open; A a multiple of 1024) and write their
    /// partial statistics to --partial, for merging with --merge; B is the campaign's last
    /// run index + 1 only for the last range (--runs is not used).
    #[arg(long, value_name = "A..B", value_parser = partial::run_range_parser, requires = "partial", conflicts_with_all = ["out", "dump_final"])]
    run_range: Option<std::ops::Range<u64>>,
    /// The file --run-range writes its partial statistics to.
    #[arg(long, value_name = "FILE", requires = "run_range")]
    partial: Option<PathBuf>,
    /// Merge the partial statistics files of `--run-range` runs into the summary.json and
    /// timeseries.csv (with --out) that one machine running every run writes; the
    /// configuration comes from the partials.
    #[arg(long, value_name = "FILE", num_args = 1.., conflicts_with_all = ["run_range", "dump_final"])]
    merge: Vec<PathBuf>,
    #[command(flatten)]
    common: Common,
}

#[derive(Args)]
struct CalibrateArgs {
    /// Monte Carlo runs per campaign (the study: 1000).
    #[arg(long, default_value_t = study::RUNS, value_name = "N", value_parser = runs_parser, allow_negative_numbers = true)]
    runs: u64,
    /// Also write the fit as JSON to this file.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Rewrite the calibration table between the `calibration-table` markers of this
    /// Markdown file (the README; `cargo xtask readme` does this).
    #[arg(long, value_name = "FILE")]
    readme: Option<PathBuf>,
    #[command(flatten)]
    common: Common,
}

#[derive(Args)]
struct CovarianceArgs {
    /// Coasting time (s).
    #[arg(long, default_value_t = study::DURATION_S, value_name = "T", value_parser = seconds_parser, allow_negative_numbers = true)]
    duration_s: f64,
    /// Interval of the printed table (s).
    #[arg(long, default_value_t = 1.0, value_name = "DT", value_parser = seconds_parser, allow_negative_numbers = true)]
    interval_s: f64,
    /// Only these sources (names as for `campaign --only`). Default: every source.
    #[arg(long, value_name = "LIST")]
    only: Option<String>,
    /// Switch these sources off (names as for `campaign --only`).
    #[arg(long, value_name = "LIST")]
    off: Option<String>,
    #[command(flatten)]
    common: Common,
}

fn base_parameters(c: &Common) -> Result<Parameters, String> {
    let mut p = Parameters::default();
    if let Some(name) = &c.imu {
        imu::apply(name, &mut p)?;
    }
    params::apply(&mut p, &c.set)?;
    if let Some(s) = c.seed {
        let s =
            i32::try_from(s).map_err(|_| format!("--seed {s}: must be at most {}", i32::MAX))?;
        p.set("seed", Value::Integer(s))
            .map_err(|e| e.to_string())?;
    }
    Ok(p)
}

fn pool(c: &Common) -> Result<rayon::ThreadPool, String> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(n) = c.threads {
        b = b.num_threads(n);
    }
    b.build().map_err(|e| format!("--threads: {e}"))
}

fn progress(total: u64) -> ProgressBar {
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(total);
    if let Ok(style) =
        ProgressStyle::with_template("{spinner} {msg:<18} [{bar:40}] {pos}/{len} runs ({eta})")
    {
        pb.set_style(style.progress_chars("=> "));
    }
    pb
}

fn spec(runs: u64, duration_s: f64, interval_s: f64) -> CampaignSpec {
    let mut s = CampaignSpec::new(runs, duration_s);
    s.output_interval_s = interval_s;
    s.horizontal_limits_m = study::HORIZONTAL_LIMITS_M.to_vec();
    s.vertical_limits_m = study::VERTICAL_LIMITS_M.to_vec();
    s
}

fn run_scenarios(
    p: &Parameters,
    scenarios: Vec<Scenario>,
    spec: &CampaignSpec,
    pool: &rayon::ThreadPool,
) -> Result<Vec<ScenarioResult>, String> {
    // Every configuration is checked before the first run.
    let cfgs = scenarios
        .iter()
        .map(|s| scenario_config(p, s).map_err(|e| e.to_string()))
        .collect::<Result<Vec<_>, _>>()?;
    let pb = progress(spec.runs * scenarios.len() as u64);
    let mut out = Vec::new();
    for (scenario, cfg) in scenarios.into_iter().zip(cfgs) {
        pb.set_message(scenario.label.clone());
        let stats = pool
            .install(|| run_campaign(&cfg, spec, &|k| pb.inc(k)))
            .map_err(|e| match p.likely_culprit() {
                Some(c) if e.rule.starts_with("must be finite") => {
                    format!("{e}; likely parameter: {c}")
                }
                _ => e.to_string(),
            })?;
        out.push(ScenarioResult {
            scenario,
            cfg,
            stats,
        });
    }
    pb.finish_and_clear();
    Ok(out)
}

fn summary_json(
    p: &Parameters,
    command: &str,
    results: &[ScenarioResult],
    elapsed_s: f64,
    threads: usize,
) -> Result<Vec<u8>, String> {
    let r0 = &results[0];
    let simd = inscoast::simd::process_path().map_err(|e| e.to_string())?;
    let doc = json!({
        "tool": format!("inscoast {}", env!("CARGO_PKG_VERSION")),
        "command": command,
        "simd_path": simd.name(),
        "simd_lanes": simd.lanes(),
        "seed": r0.stats.seed,
        "runs_per_scenario": r0.stats.runs,
        "duration_s": r0.stats.final_time_s(),
        "imu_rate_hz": p.imu_rate_hz,
        "threads": threads,
        "compute_time_s": elapsed_s,
        "alert_limits_m": {"horizontal": study::HORIZONTAL_LIMITS_M, "vertical": study::VERTICAL_LIMITS_M},
        "jarque_bera_alpha": report::JB_ALPHA,
        "parameters": params::as_json(p),
        "scenarios": results.iter().map(ScenarioResult::summary).collect::<Vec<_>>(),
    });
    serde_json::to_vec_pretty(&doc).map_err(|e| format!("summary.json: {e}"))
}

/// The SIMD path the campaigns took (`INSCOAST_SIMD` or the widest the CPU has; a bad
/// value has already stopped the campaign with its own message).
fn simd_name() -> &'static str {
    inscoast::simd::process_path().map_or("?", |p| p.name())
}

fn command_line() -> String {
    std::env::args().collect::<Vec<_>>().join(" ")
}

fn reproduce(a: ReproduceArgs) -> Result<(), String> {
    let p = base_parameters(&a.common)?;
    let mut sp = spec(a.runs, a.duration_s, a.output_interval_s);
    let figures = a.out.is_some() && !a.no_figures;
    if figures {
        figures::init_font()?;
        let n_out = (a.duration_s / a.output_interval_s).ceil() as u64 + 2;
        sp.record_trajectories = a.runs.min(MAX_RECORDED_VALUES / n_out);
        sp.record_finals = a.runs.min(MAX_RECORDED_FINALS);
    }
    let staging = a.out.as_deref().map(Staging::new).transpose()?;
    if let Some(f) = &a.readme {
        readme::check_markers(f, "reproduced-table")?;
    }
    let pool = pool(&a.common)?;
    let t0 = Instant::now();
    let results = run_scenarios(&p, Scenario::study(), &sp, &pool)?;
    let elapsed = t0.elapsed().as_secs_f64();
    let r0 = &results[0];
    outln!(
        "inscoast reproduce: {} scenarios × {} runs × {} s, IMU {} Hz, seed {}: {:.3} s on {} threads, {} SIMD path",
        results.len(),
        r0.stats.runs,
        r0.stats.final_time_s(),
        p.imu_rate_hz,
        r0.stats.seed,
        elapsed,
        pool.current_num_threads(),
        simd_name()
    );
    outln!();
    out!("{}", report::tables(&results));
    if let Some(f) = &a.readme {
        readme::write_block(f, "reproduced-table", &readme::reproduced(&p, &results))?;
    }
    if let Some(st) = staging {
        st.write(
            "summary.json",
            &summary_json(
                &p,
                &command_line(),
                &results,
                elapsed,
                pool.current_num_threads(),
            )?,
        )?;
        for r in &results {
            st.write(
                &format!("timeseries_{}.csv", r.scenario.name),
                r.csv().as_bytes(),
            )?;
        }
        let mut n = 1 + results.len();
        if figures {
            let t1 = Instant::now();
            let files = pool.install(|| figures::reproduce_figures(&st.path(""), &results))?;
            n += files.len();
            eprintln!(
                "figures: {} files in {:.2} s",
                files.len(),
                t1.elapsed().as_secs_f64()
            );
        }
        let dir = st.commit()?;
        outln!("\nwrote {n} files to {}", dir.display());
    }
    Ok(())
}

fn campaign(a: CampaignArgs) -> Result<(), String> {
    if !a.merge.is_empty() {
        let c = &a.common;
        let configured = c.seed.is_some()
            || !c.set.is_empty()
            || c.imu.is_some()
            || a.only.is_some()
            || a.off.is_some()
            || a.runs != study::RUNS
            || a.duration_s != study::DURATION_S
            || a.output_interval_s != inscoast::campaign::DEFAULT_OUTPUT_INTERVAL_S;
        return partial::merge(&a.merge, a.out.as_deref(), configured, &pool(c)?);
    }
    let p = base_parameters(&a.common)?;
    let scenario = params::selection(a.only.as_deref(), a.off.as_deref())?;
    let mut sp = spec(a.runs, a.duration_s, a.output_interval_s);
    if let (Some(range), Some(file)) = (&a.run_range, &a.partial) {
        let inputs = partial::Inputs {
            seed: a.common.seed,
            set: a.common.set.clone(),
            imu: a.common.imu.clone(),
            only: a.only.clone(),
            off: a.off.clone(),
            duration_s: a.duration_s,
            output_interval_s: a.output_interval_s,
        };
        let pool = pool(&a.common)?;
        return partial::write(inputs, &p, scenario, &sp, range.clone(), file, &pool);
    }
    if a.dump_final.is_some() {
        if a.runs > MAX_RECORDED_FINALS {
            return Err(format!(
                "--dump-final keeps one entry per run: at most {MAX_RECORDED_FINALS} runs (got --runs {})",
                a.runs
            ));
        }
        sp.record_finals = a.runs;
    }
    let staging = a.out.as_deref().map(Staging::new).transpose()?;
    let dump = a
        .dump_final
        .as_deref()
        .map(|f| StagedFile::new(f, "--dump-final"))
        .transpose()?;
    let pool = pool(&a.common)?;
    let t0 = Instant::now();
    // The series streams into the staging directory's timeseries.csv.
    let r = partial::streamed(&p, scenario, &sp, &pool, staging.as_ref(), 10)?;
    let elapsed = t0.elapsed().as_secs_f64();
    let summary = r.summary();
    outln!(
        "inscoast campaign: {} × {} runs × {} s, IMU {} Hz, seed {}, active sources: {}: {:.3} s on {} threads, {} SIMD path",
        r.scenario.name,
        r.stats.runs,
        r.stats.final_time_s(),
        p.imu_rate_hz,
        r.stats.seed,
        if summary.active_sources.is_empty() {
            "none".to_string()
        } else {
            summary.active_sources.join(", ")
        },
        elapsed,
        pool.current_num_threads(),
        simd_name()
    );
    if !a.common.set.is_empty() {
        outln!("parameters set: {}", a.common.set.join(" "));
    }
    outln!();
    out!("{}", report::time_table(&r, 10));
    outln!();
    out!("{}", report::final_details(&r));
    let results = vec![r];
    if let Some(f) = dump {
        let r = &results[0];
        let runs: Vec<_> = r
            .stats
            .recorded
            .finals_ned_m
            .iter()
            .enumerate()
            .map(|(i, e)| json!({"run_index": i, "pos_err_n_m": e[0], "pos_err_e_m": e[1], "pos_err_d_m": e[2]}))
            .collect();
        let doc = json!({
            "source": "inscoast campaign (native)",
            "seed": r.stats.seed,
            "duration_s": r.stats.final_time_s(),
            "only": a.only,
            "off": a.off,
            "set": a.common.set,
            "runs": runs,
        });
        f.commit(&serde_json::to_vec_pretty(&doc).map_err(|e| e.to_string())?)?;
    }
    if let Some(st) = staging {
        st.write(
            "summary.json",
            &summary_json(
                &p,
                &command_line(),
                &results,
                elapsed,
                pool.current_num_threads(),
            )?,
        )?;
        let dir = st.commit()?;
        outln!(
            "\nwrote summary.json and timeseries.csv to {}",
            dir.display()
        );
    }
    Ok(())
}

fn calibrate_cmd(a: CalibrateArgs) -> Result<(), String> {
    let p = base_parameters(&a.common)?;
    if p.noise_model != 0 {
        return Err(format!(
            "noise_model = {}: calibrate fits the Table 2 time constants, which the datasheet noise model does not use",
            p.noise_model
        ));
    }
    // Checked before the campaigns start.
    inscoast::ModelConfig::new(&p).map_err(|e| e.to_string())?;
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
    let fits = pool.install(|| -> Result<Vec<_>, String> {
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
        f.commit(&serde_json::to_vec_pretty(&doc).map_err(|e| e.to_string())?)?;
    }
    Ok(())
}

fn covariance_cmd(a: CovarianceArgs) -> Result<(), String> {
    let p = base_parameters(&a.common)?;
    let scenario = params::selection(a.only.as_deref(), a.off.as_deref())?;
    let cfg = scenario_config(&p, &scenario).map_err(|e| e.to_string())?;
    let times = covariance_cmd::times(a.duration_s, a.interval_s)?;
    out!("{}", covariance_cmd::report(&cfg, &scenario, &times)?);
    Ok(())
}

fn main() -> ExitCode {
    // A panic is a bug the tests must find; should one still happen, one line, no backtrace.
    std::panic::set_hook(Box::new(|i| {
        let at = i.location().map(|l| format!(" at {l}")).unwrap_or_default();
        let what = i.payload_as_str().unwrap_or("panic").replace('\n', " ");
        eprintln!("error: internal error (a bug, please report it): {what}{at}");
    }));
    let cli = match Cli::try_parse() {
        Ok(c) => c,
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
            return ExitCode::from(2);
        }
    };
    let result = match cli.command {
        Command::Reproduce(a) => reproduce(a),
        Command::Campaign(a) => campaign(a),
        Command::Calibrate(a) => calibrate_cmd(a),
        Command::Covariance(a) => covariance_cmd(a),
        Command::Integrity(a) => integrity_cmd::run(*a),
        Command::Params => {
            out!("{}", params::table());
            Ok(())
        }
        Command::Imu(a) => imu::run(a).map(|text| out!("{text}")),
        Command::Design(a) => design::run(a).map(|text| out!("{text}")),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(msg) => {
            eprintln!("error: {msg}");
            ExitCode::from(1)
        }
    }
}
