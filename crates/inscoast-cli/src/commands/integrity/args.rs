//! The arguments of `inscoast integrity`: the clap types with their value parsers, and the
//! [`Settings`] a run's results depend on (what a partial records and a merge rebuilds from).

use crate::commands::{CommonArgs, ModelInputs, checked, seconds_parser};
use crate::{params, study};
use clap::Args;
use inscoast::integrity::VplMethod;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

fn runs_parser(s: &str) -> Result<u64, String> {
    checked(
        s,
        |&n| n >= 2,
        "must be a whole number >= 2 (importance-sampling runs per limit)",
    )
}

fn plain_runs_parser(s: &str) -> Result<u64, String> {
    checked(
        s,
        |&n| n != 1,
        "must be 0 (none) or a whole number >= 2 (plain Monte Carlo runs)",
    )
}

fn vpl_method_parser(s: &str) -> Result<VplMethod, String> {
    match s {
        "linear" => Ok(VplMethod::Linear),
        "second-order" => Ok(VplMethod::SecondOrder),
        _ => Err("must be linear or second-order".into()),
    }
}

fn risk_parser(s: &str) -> Result<f64, String> {
    checked(
        s,
        |x: &f64| x.is_finite() && *x > 0.0 && *x < 1.0,
        "must be an integrity risk, a probability in (0, 1), e.g. 1e-7",
    )
}

#[derive(Args)]
pub struct IntegrityArgs {
    /// Importance-sampling runs per alert limit (run indices 0..N under each limit's
    /// proposal).
    #[arg(long, default_value_t = 4000, value_name = "N", value_parser = runs_parser, allow_negative_numbers = true)]
    pub(super) runs: u64,
    /// Coasting time (s): the last estimate time unless --times says otherwise.
    #[arg(long, default_value_t = study::DURATION_S, value_name = "T", value_parser = seconds_parser, allow_negative_numbers = true)]
    pub(super) duration_s: f64,
    /// Estimate times (s), comma-separated, ascending; default every --interval-s to
    /// --duration-s.
    #[arg(long, value_name = "LIST")]
    pub(super) times: Option<String>,
    /// Interval of the default estimate times (s).
    #[arg(long, default_value_t = 1.0, value_name = "DT", value_parser = seconds_parser, allow_negative_numbers = true)]
    pub(super) interval_s: f64,
    /// Horizontal alert limits (m), comma-separated.
    #[arg(long, default_value = "15.3,17.3,40", value_name = "LIST")]
    pub(super) limit_m: String,
    /// Vertical alert limits (m) on |down error|, comma-separated; "none" for none.
    #[arg(long, default_value = "5.3,10", value_name = "LIST")]
    pub(super) vertical_limit_m: String,
    /// Integrity risk for the coast time and the protection levels; repeatable, or
    /// comma-separated.
    #[arg(long = "risk", value_name = "R", value_delimiter = ',', value_parser = risk_parser, default_value = "1e-7")]
    pub(super) risk: Vec<f64>,
    /// Use these K-factors instead of those computed from the risk: `KH,KV` (e.g. the SBAS
    /// precision-approach 6.0,5.33) or one value for both.
    #[arg(long, value_name = "KH[,KV]")]
    pub(super) k_factor: Option<String>,
    /// Also run this many plain Monte Carlo runs (nominal measure) for comparison.
    #[arg(long, default_value_t = 0, value_name = "N", value_parser = plain_runs_parser)]
    pub(super) plain_runs: u64,
    /// VPL: "linear" (K_V·σ_D of the companion, DO-229) or "second-order" (adds a bound on
    /// the down error of the tilt, g·|θ|²/2 twice integrated; README, Integrity).
    #[arg(long, default_value = "linear", value_name = "METHOD", value_parser = vpl_method_parser)]
    pub(super) vpl_method: VplMethod,
    /// Skip the importance-sampling check P(error > HPL) ≤ risk at the last time.
    #[arg(long)]
    pub(super) no_pl_check: bool,
    /// Directions of the horizontal mixture.
    #[arg(long, default_value_t = 16, value_name = "J")]
    pub(super) directions: usize,
    /// Share of unshifted (defensive) runs, in (0, 1].
    #[arg(long, default_value_t = 0.1, value_name = "A")]
    pub(super) defensive: f64,
    /// Only these sources (names as for `campaign --only`).
    #[arg(long, value_name = "LIST", value_parser = params::source_list)]
    pub(super) only: Option<params::SourceList>,
    /// Switch these sources off (names as for `campaign --only`).
    #[arg(long, value_name = "LIST", value_parser = params::source_list)]
    pub(super) off: Option<params::SourceList>,
    /// Directory for integrity.json and the figures.
    #[arg(long, value_name = "DIR")]
    pub(super) out: Option<PathBuf>,
    /// Skip the figures (integrity.json is still written with --out).
    #[arg(long)]
    pub(super) no_figures: bool,
    /// Print only the coast-time table in the README's markdown form.
    #[arg(long)]
    pub(super) readme_table: bool,
    /// Run only runs A..B of every run set (A a multiple of 16; B one, or the last run) and
    /// write their sums to --partial, for --merge on another machine or later.
    #[arg(long, value_name = "A..B", requires = "partial", conflicts_with_all = ["out", "readme_table"])]
    pub(super) run_range: Option<String>,
    /// File for the sums of --run-range.
    #[arg(long, value_name = "FILE", requires = "run_range")]
    pub(super) partial: Option<PathBuf>,
    /// Combine partial files whose --run-range cover every run once into the integrity.json
    /// (and figures) one run of the same configuration writes; needs --out.
    #[arg(long, value_name = "FILE", num_args = 1.., requires = "out", conflicts_with_all = [
        "run_range", "runs", "duration_s", "times", "interval_s", "limit_m", "vertical_limit_m",
        "risk", "k_factor", "plain_runs", "vpl_method", "no_pl_check", "directions", "defensive", "only", "off",
        "readme_table", "seed", "set", "imu",
    ])]
    pub(super) merge: Vec<PathBuf>,
    #[command(flatten)]
    pub(super) common: CommonArgs,
}

/// Everything a run's results depend on: what a partial records and a merge rebuilds from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Settings {
    /// The parameters and the sources (a partial records the seed in effect).
    pub model: ModelInputs,
    /// `--runs`: IS runs per run set.
    pub runs: u64,
    /// `--duration-s` (s).
    pub duration_s: f64,
    /// `--times` (s), as given.
    pub times: Option<String>,
    /// `--interval-s` (s).
    pub interval_s: f64,
    /// `--limit-m` (m), as given.
    pub limit_m: String,
    /// `--vertical-limit-m` (m), as given.
    pub vertical_limit_m: String,
    /// `--risk`, as given.
    pub risk: Vec<f64>,
    /// `--k-factor`, as given.
    pub k_factor: Option<String>,
    /// `--plain-runs`.
    pub plain_runs: u64,
    /// `--vpl-method`.
    pub vpl_method: VplMethod,
    /// `--no-pl-check`.
    pub no_pl_check: bool,
    /// `--directions`.
    pub directions: usize,
    /// `--defensive`.
    pub defensive: f64,
}

impl Settings {
    pub(super) fn of(a: &IntegrityArgs) -> Self {
        Self {
            model: ModelInputs::of(&a.common, a.only.as_ref(), a.off.as_ref()),
            runs: a.runs,
            duration_s: a.duration_s,
            times: a.times.clone(),
            interval_s: a.interval_s,
            limit_m: a.limit_m.clone(),
            vertical_limit_m: a.vertical_limit_m.clone(),
            risk: a.risk.clone(),
            k_factor: a.k_factor.clone(),
            plain_runs: a.plain_runs,
            vpl_method: a.vpl_method,
            no_pl_check: a.no_pl_check,
            directions: a.directions,
            defensive: a.defensive,
        }
    }
}
