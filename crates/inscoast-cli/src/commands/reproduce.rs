//! `inscoast reproduce`: the study's campaign — all sources and each source alone — printed
//! side by side with PAPER.md, with summary.json, the CSV time series and the figures.

use super::{
    CommonArgs, MAX_RECORDED_FINALS, MAX_RECORDED_VALUES, base_parameters, pool, run_scenarios,
    runs_parser, seconds_parser, simd_name, spec,
};
use crate::output::Staging;
use crate::{figures, readme, report, study, summary};
use anyhow::Result;
use clap::Args;
use inscoast::campaign::Scenario;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Args)]
pub struct ReproduceArgs {
    /// Monte Carlo runs per scenario (the study: 1000).
    #[arg(long, default_value_t = study::RUNS, value_name = "N", value_parser = runs_parser, allow_negative_numbers = true)]
    pub runs: u64,
    /// Directory for summary.json, `timeseries_<scenario>.csv` and the figures (created if
    /// missing; its parent must exist). Without it only the tables are printed.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Skip the figures (PNG/SVG); summary.json and CSV are still written with --out.
    #[arg(long)]
    pub no_figures: bool,
    /// Rewrite the reproduced table between the `reproduced-table` markers of this
    /// Markdown file (the README; `cargo xtask readme` does this).
    #[arg(long, value_name = "FILE")]
    pub readme: Option<PathBuf>,
    /// Coasting time per run (s); the study: 20.
    #[arg(long, default_value_t = study::DURATION_S, value_name = "T", value_parser = seconds_parser, allow_negative_numbers = true)]
    pub duration_s: f64,
    /// Interval of the time series (s), rounded to whole IMU samples.
    #[arg(long, default_value_t = inscoast::campaign::DEFAULT_OUTPUT_INTERVAL_S, value_name = "DT", value_parser = seconds_parser, allow_negative_numbers = true)]
    pub output_interval_s: f64,
    #[command(flatten)]
    pub common: CommonArgs,
}

pub fn run(a: ReproduceArgs) -> Result<()> {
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
        summary::write(&st, &p, &results, elapsed, pool.current_num_threads())?;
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
