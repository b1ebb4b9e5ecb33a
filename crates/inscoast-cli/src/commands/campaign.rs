//! `inscoast campaign`: a campaign of any parameter set and source selection, with
//! streaming statistics, summary.json, the CSV time series and, on request, every run's final
//! error.

use super::{
    CommonArgs, MAX_RECORDED_FINALS, ModelInputs, base_parameters, partial, pool, runs_parser,
    seconds_parser, simd_name, spec,
};
use crate::output::{StagedFile, Staging};
use crate::{params, report, study, summary};
use anyhow::{Result, anyhow};
use clap::Args;
use serde_json::json;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Args)]
pub struct CampaignArgs {
    /// Monte Carlo runs (run indices 0..N).
    #[arg(long, default_value_t = study::RUNS, value_name = "N", value_parser = runs_parser, allow_negative_numbers = true)]
    pub runs: u64,
    /// Coasting time per run (s).
    #[arg(long, default_value_t = study::DURATION_S, value_name = "T", value_parser = seconds_parser, allow_negative_numbers = true)]
    pub duration_s: f64,
    /// Only these sources, comma-separated: scenario names (init_velocity, accelerometers,
    /// init_attitude, gyros, init_position) or source names (gyro_white, accel_turn_on, …).
    /// Default: every source (each still needs a non-zero σ to act).
    #[arg(long, value_name = "LIST", value_parser = params::source_list)]
    pub only: Option<params::SourceList>,
    /// Switch these sources off (same names as --only), e.g. `--off gyros,init_position`.
    #[arg(long, value_name = "LIST", value_parser = params::source_list)]
    pub off: Option<params::SourceList>,
    /// Directory for summary.json and timeseries.csv.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Write every run's final north/east/down position error (m) to this JSON file
    /// (for comparing with the FMU run by run).
    #[arg(long, value_name = "FILE")]
    pub dump_final: Option<PathBuf>,
    /// Interval of the time series (s), rounded to whole IMU samples.
    #[arg(long, default_value_t = inscoast::campaign::DEFAULT_OUTPUT_INTERVAL_S, value_name = "DT", value_parser = seconds_parser, allow_negative_numbers = true)]
    pub output_interval_s: f64,
    /// Run only the run indices A..B (half-open; A a multiple of 1024) and write their
    /// partial statistics to --partial, for merging with --merge; B is the campaign's last
    /// run index + 1 only for the last range (--runs is not used).
    #[arg(long, value_name = "A..B", value_parser = partial::run_range_parser, requires = "partial", conflicts_with_all = ["out", "dump_final"])]
    pub run_range: Option<std::ops::Range<u64>>,
    /// The file --run-range writes its partial statistics to.
    #[arg(long, value_name = "FILE", requires = "run_range")]
    pub partial: Option<PathBuf>,
    /// Merge the partial statistics files of `--run-range` runs into the summary.json and
    /// timeseries.csv (with --out) that one machine running every run writes; the
    /// configuration comes from the partials.
    #[arg(long, value_name = "FILE", num_args = 1.., conflicts_with_all = ["run_range", "dump_final"])]
    pub merge: Vec<PathBuf>,
    #[command(flatten)]
    pub common: CommonArgs,
}

pub fn run(a: CampaignArgs) -> Result<()> {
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
    let scenario = params::selection(a.only.as_ref(), a.off.as_ref());
    let mut sp = spec(a.runs, a.duration_s, a.output_interval_s);
    if let (Some(range), Some(file)) = (&a.run_range, &a.partial) {
        let inputs = partial::CampaignInputs {
            model: ModelInputs::of(&a.common, a.only.as_ref(), a.off.as_ref()),
            duration_s: a.duration_s,
            output_interval_s: a.output_interval_s,
        };
        let pool = pool(&a.common)?;
        return partial::write(inputs, &p, scenario, &sp, range.clone(), file, &pool);
    }
    if a.dump_final.is_some() {
        if a.runs > MAX_RECORDED_FINALS {
            return Err(anyhow!(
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
        let sets: Vec<String> = a.common.set.iter().map(ToString::to_string).collect();
        outln!("parameters set: {}", sets.join(" "));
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
            "only": a.only.as_ref().map(ToString::to_string),
            "off": a.off.as_ref().map(ToString::to_string),
            "set": a.common.set.iter().map(ToString::to_string).collect::<Vec<_>>(),
            "runs": runs,
        });
        f.commit(&serde_json::to_vec_pretty(&doc)?)?;
    }
    if let Some(st) = staging {
        summary::write(&st, &p, &results, elapsed, pool.current_num_threads())?;
        let dir = st.commit()?;
        outln!(
            "\nwrote summary.json and timeseries.csv to {}",
            dir.display()
        );
    }
    Ok(())
}
