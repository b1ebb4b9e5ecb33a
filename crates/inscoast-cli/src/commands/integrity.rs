//! `inscoast integrity`: exceedance probabilities of the full model at aviation risk levels
//! by importance sampling ([`inscoast::integrity`]), the coast time at a given integrity
//! risk, protection levels from the covariance companion with their IS check, the printed
//! report, `integrity.json` and the two figures.

mod split;

use crate::commands::{Common, base_parameters, command_line, pool, progress};
use crate::output::{Staging, say};
use crate::{params, study};
use clap::Args;
use inscoast::campaign::{Axis, scenario_config};
use inscoast::covariance::predict;
use inscoast::integrity::{
    self, CoastTime, Estimate, Event, IsSpec, KOverride, Linearisation, MixtureOptions, Proposal,
    ProposalOptions, ProtectionLevel, RunSet, VplMethod, coast_time_at_risk,
    protection_levels_with, run_set,
};
use inscoast::{ModelConfig, Parameters, SourceSet};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

/// z of the two-sided 95 % intervals (estimates, coast times).
pub const Z95: f64 = 1.959_963_984_540_054;

fn runs_parser(s: &str) -> Result<u64, String> {
    match s.parse::<u64>() {
        Ok(n) if n >= 2 => Ok(n),
        _ => Err("must be a whole number >= 2 (importance-sampling runs per limit)".into()),
    }
}

fn plain_runs_parser(s: &str) -> Result<u64, String> {
    match s.parse::<u64>() {
        Ok(n) if n != 1 => Ok(n),
        _ => Err("must be 0 (none) or a whole number >= 2 (plain Monte Carlo runs)".into()),
    }
}

fn seconds_parser(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        _ => Err("must be a finite number of seconds > 0".into()),
    }
}

fn vpl_method_parser(s: &str) -> Result<VplMethod, String> {
    match s {
        "linear" => Ok(VplMethod::Linear),
        "second-order" => Ok(VplMethod::SecondOrder),
        _ => Err("must be linear or second-order".into()),
    }
}

fn risk_parser(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 && x < 1.0 => Ok(x),
        _ => Err("must be an integrity risk, a probability in (0, 1), e.g. 1e-7".into()),
    }
}

#[derive(Args)]
pub struct IntegrityArgs {
    /// Importance-sampling runs per alert limit (run indices 0..N under each limit's
    /// proposal).
    #[arg(long, default_value_t = 4000, value_name = "N", value_parser = runs_parser, allow_negative_numbers = true)]
    runs: u64,
    /// Coasting time (s): the last estimate time unless --times says otherwise.
    #[arg(long, default_value_t = study::DURATION_S, value_name = "T", value_parser = seconds_parser, allow_negative_numbers = true)]
    duration_s: f64,
    /// Estimate times (s), comma-separated, ascending; default every --interval-s to
    /// --duration-s.
    #[arg(long, value_name = "LIST")]
    times: Option<String>,
    /// Interval of the default estimate times (s).
    #[arg(long, default_value_t = 1.0, value_name = "DT", value_parser = seconds_parser, allow_negative_numbers = true)]
    interval_s: f64,
    /// Horizontal alert limits (m), comma-separated.
    #[arg(long, default_value = "15.3,17.3,40", value_name = "LIST")]
    limit_m: String,
    /// Vertical alert limits (m) on |down error|, comma-separated; "none" for none.
    #[arg(long, default_value = "5.3,10", value_name = "LIST")]
    vertical_limit_m: String,
    /// Integrity risk for the coast time and the protection levels; repeatable, or
    /// comma-separated.
    #[arg(long = "risk", value_name = "R", value_delimiter = ',', value_parser = risk_parser, default_value = "1e-7")]
    risk: Vec<f64>,
    /// Use these K-factors instead of those computed from the risk: `KH,KV` (e.g. the SBAS
    /// precision-approach 6.0,5.33) or one value for both.
    #[arg(long, value_name = "KH[,KV]")]
    k_factor: Option<String>,
    /// Also run this many plain Monte Carlo runs (nominal measure) for comparison.
    #[arg(long, default_value_t = 0, value_name = "N", value_parser = plain_runs_parser)]
    plain_runs: u64,
    /// VPL: "linear" (K_V·σ_D of the companion, DO-229) or "second-order" (adds a bound on
    /// the down error of the tilt, g·|θ|²/2 twice integrated; README, Integrity).
    #[arg(long, default_value = "linear", value_name = "METHOD", value_parser = vpl_method_parser)]
    vpl_method: VplMethod,
    /// Skip the importance-sampling check P(error > HPL) ≤ risk at the last time.
    #[arg(long)]
    no_pl_check: bool,
    /// Directions of the horizontal mixture.
    #[arg(long, default_value_t = 16, value_name = "J")]
    directions: usize,
    /// Share of unshifted (defensive) runs, in (0, 1].
    #[arg(long, default_value_t = 0.1, value_name = "A")]
    defensive: f64,
    /// Only these sources (names as for `campaign --only`).
    #[arg(long, value_name = "LIST", value_parser = params::source_list)]
    only: Option<params::SourceList>,
    /// Switch these sources off (names as for `campaign --only`).
    #[arg(long, value_name = "LIST", value_parser = params::source_list)]
    off: Option<params::SourceList>,
    /// Directory for integrity.json and the figures.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Skip the figures (integrity.json is still written with --out).
    #[arg(long)]
    no_figures: bool,
    /// Print only the coast-time table in the README's markdown form.
    #[arg(long)]
    readme_table: bool,
    /// Run only runs A..B of every run set (A a multiple of 16; B one, or the last run) and
    /// write their sums to --partial, for --merge on another machine or later.
    #[arg(long, value_name = "A..B", requires = "partial", conflicts_with_all = ["out", "readme_table"])]
    run_range: Option<String>,
    /// File for the sums of --run-range.
    #[arg(long, value_name = "FILE", requires = "run_range")]
    partial: Option<PathBuf>,
    /// Combine partial files whose --run-range cover every run once into the integrity.json
    /// (and figures) one run of the same configuration writes; needs --out.
    #[arg(long, value_name = "FILE", num_args = 1.., requires = "out", conflicts_with_all = [
        "run_range", "runs", "duration_s", "times", "interval_s", "limit_m", "vertical_limit_m",
        "risk", "k_factor", "plain_runs", "vpl_method", "no_pl_check", "directions", "defensive", "only", "off",
        "readme_table", "seed", "set", "imu",
    ])]
    merge: Vec<PathBuf>,
    #[command(flatten)]
    common: Common,
}

fn parse_list(flag: &str, s: &str, allow_none: bool) -> Result<Vec<f64>, String> {
    if allow_none && s.trim() == "none" {
        return Ok(Vec::new());
    }
    let mut out = Vec::new();
    for item in s.split(',').map(str::trim).filter(|x| !x.is_empty()) {
        match item.parse::<f64>() {
            Ok(x) if x.is_finite() && x > 0.0 => out.push(x),
            _ => return Err(format!("{flag} {item}: must be a finite number > 0")),
        }
    }
    if out.is_empty() && !allow_none {
        return Err(format!("{flag} {s:?}: needs at least one value"));
    }
    Ok(out)
}

fn k_override(s: Option<&str>) -> Result<KOverride, String> {
    let Some(s) = s else {
        return Ok(KOverride::default());
    };
    let v = parse_list("--k-factor", s, false)?;
    match v.as_slice() {
        [k] => Ok(KOverride {
            k_h: Some(*k),
            k_v: Some(*k),
        }),
        [h, v] => Ok(KOverride {
            k_h: Some(*h),
            k_v: Some(*v),
        }),
        _ => Err(format!(
            "--k-factor {s}: expected KH,KV or one value for both"
        )),
    }
}

/// Every `interval_s` to `duration_s`, ending exactly at it.
fn default_times(duration_s: f64, interval_s: f64) -> Vec<f64> {
    let mut t: Vec<f64> = (1u32..)
        .map(|k| f64::from(k) * interval_s)
        .take_while(|&t| t < duration_s - 1e-9)
        .collect();
    t.push(duration_s);
    t
}

fn axis_name(a: Axis) -> &'static str {
    match a {
        Axis::Horizontal => "horizontal",
        Axis::Vertical => "vertical",
    }
}

/// One estimated probability (integrity.json `estimates`).
#[derive(Debug, Clone, Serialize)]
pub struct EstimateRow {
    /// "horizontal" (√(N² + E²)) or "vertical" (|D|).
    pub axis: &'static str,
    /// Alert limit (m).
    pub limit_m: f64,
    /// Coast time (s).
    pub time_s: f64,
    /// "at": error above the limit at time_s; "by": above it at some IMU sample up to time_s.
    pub event: &'static str,
    /// Estimated probability.
    pub p: f64,
    /// Relative standard error se/p (null when no run hit: p = 0).
    pub rel_se: Option<f64>,
    /// Kish effective sample size of the runs that hit.
    pub ess: f64,
    /// "importance_sampling" or "plain_monte_carlo".
    pub method: &'static str,
    /// Standard error.
    pub se: f64,
    /// Runs that hit.
    pub hits: u64,
    /// Runs.
    pub runs: u64,
}

impl EstimateRow {
    fn of(e: &Estimate, method: &'static str) -> Self {
        Self {
            axis: axis_name(e.axis),
            limit_m: e.limit_m,
            time_s: e.time_s,
            event: match e.event {
                Event::At => "at",
                Event::By => "by",
            },
            p: e.p,
            rel_se: e.rel_se(),
            ess: e.ess,
            method,
            se: e.se,
            hits: e.hits,
            runs: e.runs,
        }
    }
}

/// The coast time at a risk (integrity.json `coast_time_at_risk`).
#[derive(Debug, Clone, Serialize)]
pub struct CoastRow {
    pub axis: &'static str,
    pub limit_m: f64,
    /// Integrity risk: the largest tolerated P_by.
    pub risk: f64,
    /// Longest coast time (s) with P_by(limit, t) ≤ risk (log-linear interpolation between
    /// estimate times); null: not reached by the last time (the coast time is longer).
    pub time_s: Option<f64>,
    /// Lower end of its 95 % interval (from the upper bound of P_by); null as for time_s.
    pub time_lo_s: Option<f64>,
    /// Upper end (from the lower bound of P_by); null: beyond the last time.
    pub time_hi_s: Option<f64>,
}

impl CoastRow {
    fn of(c: &CoastTime) -> Self {
        Self {
            axis: axis_name(c.axis),
            limit_m: c.limit_m,
            risk: c.risk,
            time_s: c.time_s,
            time_lo_s: c.time_lo_s,
            time_hi_s: c.time_hi_s,
        }
    }
}

/// The companion's Gaussian P_at (integrity.json `companion`).
#[derive(Debug, Clone, Serialize)]
pub struct CompanionRow {
    pub axis: &'static str,
    pub limit_m: f64,
    pub time_s: f64,
    /// P(error > limit at time_s) of the linearised model's Gaussian error.
    pub p: f64,
}

/// Protection levels at one time (integrity.json `protection_levels`).
#[derive(Debug, Clone, Serialize)]
pub struct PlRow {
    pub time_s: f64,
    pub risk: f64,
    /// K_H · d_major (m).
    pub hpl_m: f64,
    /// K_V · σ_D (m), plus the second-order tilt bound with `vpl_method` second-order.
    pub vpl_m: f64,
    pub k_h: f64,
    pub k_v: f64,
    /// Semi-major axis of the 1σ horizontal ellipse (m).
    pub d_major_m: f64,
    /// Down error 1σ (m).
    pub sigma_d_m: f64,
}

impl PlRow {
    fn of(p: &ProtectionLevel) -> Self {
        Self {
            time_s: p.time_s,
            risk: p.risk,
            hpl_m: p.hpl_m,
            vpl_m: p.vpl_m,
            k_h: p.k_h,
            k_v: p.k_v,
            d_major_m: p.d_major_m,
            sigma_d_m: p.sigma_d_m,
        }
    }
}

/// The IS check of a protection level: P(error > PL) for the full model.
#[derive(Debug, Clone, Serialize)]
pub struct PlCheckRow {
    pub axis: &'static str,
    pub time_s: f64,
    pub risk: f64,
    /// The protection level checked (m).
    pub level_m: f64,
    /// P(error > level at time_s), importance sampling of the full model.
    pub p: f64,
    pub rel_se: Option<f64>,
    pub ess: f64,
    /// Upper end of the 95 % interval of p.
    pub p_hi: f64,
    /// p_hi ≤ risk: the level bounds the full model's error at the risk.
    pub holds: bool,
}

/// Proposal settings, for the record.
#[derive(Debug, Clone, Serialize)]
pub struct ProposalRow {
    pub axis: &'static str,
    pub limit_m: f64,
    pub crossing_times_s: Vec<f64>,
    pub components: usize,
    pub directions: usize,
    pub defensive: f64,
    /// Mean likelihood ratio over the runs (1 in expectation) and its standard error.
    pub weight_mean: f64,
    pub weight_se: f64,
    pub weight_max: f64,
}

/// integrity.json: the results alone, the same bytes for a configuration and seed however
/// the runs were computed (threads, machines, run ranges merged); how they were computed
/// is in [`RunRecord`].
#[derive(Debug, Clone, Serialize)]
pub struct IntegrityDoc {
    pub tool: String,
    pub seed: u64,
    /// Importance-sampling runs per limit.
    pub runs: u64,
    pub plain_runs: u64,
    pub duration_s: f64,
    pub imu_rate_hz: f64,
    /// "linear" (VPL = K_V·σ_D) or "second-order" (VPL = K_V(r/2)·σ_D + b(r/2)).
    pub vpl_method: &'static str,
    pub active_sources: Vec<&'static str>,
    pub estimates: Vec<EstimateRow>,
    pub coast_time_at_risk: Vec<CoastRow>,
    pub companion: Vec<CompanionRow>,
    pub protection_levels: Vec<PlRow>,
    pub protection_level_checks: Vec<PlCheckRow>,
    pub proposals: Vec<ProposalRow>,
    pub parameters: serde_json::Value,
}

fn fmt_t(t: Option<f64>, t_end: f64) -> String {
    match t {
        Some(t) => format!("{t:.1}"),
        None => format!("> {t_end:.0}"),
    }
}

/// The coast-time table in the README's markdown form.
pub fn markdown_table(doc: &IntegrityDoc) -> String {
    let mut risks: Vec<f64> = doc.coast_time_at_risk.iter().map(|c| c.risk).collect();
    risks.sort_by(|a, b| b.total_cmp(a));
    risks.dedup();
    let mut o = String::from("| horizontal alert limit |");
    for r in &risks {
        let round = 10f64.powf(r.log10().round());
        if (r / round - 1.0).abs() < 1e-9 {
            let _ = write!(o, " risk {r:.0e} |");
        } else {
            let _ = write!(o, " risk {r:.2e} |");
        }
    }
    o.push_str("\n|---|");
    for _ in &risks {
        o.push_str("---|");
    }
    o.push('\n');
    let mut limits: Vec<f64> = doc
        .coast_time_at_risk
        .iter()
        .filter(|c| c.axis == "horizontal")
        .map(|c| c.limit_m)
        .collect();
    limits.dedup();
    for l in limits {
        let _ = write!(o, "| {l} m |");
        for r in &risks {
            if let Some(c) = doc
                .coast_time_at_risk
                .iter()
                .find(|c| c.axis == "horizontal" && c.limit_m == l && c.risk == *r)
            {
                let _ = write!(
                    o,
                    " {} s ({}–{}) |",
                    fmt_t(c.time_s, doc.duration_s),
                    fmt_t(c.time_lo_s, doc.duration_s),
                    fmt_t(c.time_hi_s, doc.duration_s)
                );
            }
        }
        o.push('\n');
    }
    o
}

fn fmt_p(p: f64) -> String {
    if p == 0.0 {
        "0".into()
    } else {
        format!("{p:.3e}")
    }
}

/// integrity_run.json: how integrity.json was computed.
#[derive(Debug, Clone, Serialize)]
pub struct RunRecord {
    /// Name and version of the binary.
    pub tool: String,
    /// The command line (for a merge: the merge's; the partials' are in `partials`).
    pub command: String,
    /// Worker threads.
    pub threads: usize,
    /// Wall time of the runs (s); for a merge, the sum over its partials.
    pub compute_time_s: f64,
    /// For a merge: each partial's run range, command and compute time.
    pub partials: Vec<serde_json::Value>,
}

/// Everything a run's results depend on: what a partial records and a merge rebuilds from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Settings {
    /// `--seed` (a partial records the seed in effect).
    pub seed: Option<u32>,
    /// `--set NAME=VALUE`, in order.
    pub set: Vec<String>,
    /// `--imu` preset.
    pub imu: Option<String>,
    /// `--only` sources.
    pub only: Option<String>,
    /// `--off` sources.
    pub off: Option<String>,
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
    fn of(a: &IntegrityArgs) -> Self {
        Self {
            seed: a.common.seed,
            set: a.common.set.iter().map(ToString::to_string).collect(),
            imu: a.common.imu.clone(),
            only: a.only.as_ref().map(ToString::to_string),
            off: a.off.as_ref().map(ToString::to_string),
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

/// What a job is for.
#[derive(Debug, Clone)]
pub enum JobKind {
    /// The estimates of one alert limit.
    Limit,
    /// Plain Monte Carlo of every limit.
    Plain,
    /// The IS check of a protection level (m) at the last time, for an integrity risk.
    Check {
        /// The level checked (m).
        level_m: f64,
        /// Its integrity risk.
        risk: f64,
    },
}

/// One run set of the command.
#[derive(Debug, Clone)]
pub struct Job {
    /// Shown in the progress bar and in partial files.
    pub label: String,
    /// What its estimates are for.
    pub kind: JobKind,
    /// Axis of its limit (plain Monte Carlo: every limit; the field is unused).
    pub axis: Axis,
    /// Its runs, times and limits.
    pub spec: IsSpec,
    /// `None`: the nominal measure (plain Monte Carlo).
    pub proposal: Option<Arc<Proposal>>,
}

/// The configuration, derived quantities and run sets of one integrity command, before
/// any run: deterministic for its [`Settings`].
pub struct Prepared {
    /// The parameters after `--imu`, `--set` and `--seed`.
    pub params: Parameters,
    /// The model configuration of the source selection.
    pub cfg: Arc<ModelConfig>,
    /// Estimate times (s).
    pub times: Vec<f64>,
    /// Horizontal alert limits (m).
    pub h_limits: Vec<f64>,
    /// Vertical alert limits (m).
    pub v_limits: Vec<f64>,
    /// Integrity risks, descending.
    pub risks: Vec<f64>,
    /// Protection levels at every time and risk.
    pub pls: Vec<ProtectionLevel>,
    /// Mixture settings.
    pub opt: MixtureOptions,
    /// How the VPL is formed.
    pub vpl_method: VplMethod,
    /// The run sets: the limits, then plain Monte Carlo, then the protection-level checks.
    pub jobs: Vec<Job>,
}

impl Prepared {
    /// Run indices span `0..total_runs()` over every job.
    pub fn total_runs(&self) -> u64 {
        self.jobs.iter().map(|j| j.spec.runs).max().unwrap_or(0)
    }
}

/// Derives the configuration, protection levels, linearisation and every job's proposal.
pub fn prepare(s: &Settings) -> Result<Prepared, String> {
    let set = s
        .set
        .iter()
        .map(|a| params::assignment(a).map_err(|e| format!("--set {a}: {e}")))
        .collect::<Result<Vec<_>, String>>()?;
    let common = Common {
        seed: s.seed,
        threads: None,
        set,
        imu: s.imu.clone(),
    };
    let p = base_parameters(&common).map_err(|e| format!("{e:#}"))?;
    let list = |flag: &str, v: &Option<String>| {
        v.as_deref()
            .map(params::source_list)
            .transpose()
            .map_err(|e| format!("{flag}: {e}"))
    };
    let (only, off) = (list("--only", &s.only)?, list("--off", &s.off)?);
    let scenario = params::selection(only.as_ref(), off.as_ref());
    let cfg = scenario_config(&p, &scenario).map_err(|e| e.to_string())?;
    let h_limits = parse_list("--limit-m", &s.limit_m, true)?;
    let v_limits = parse_list("--vertical-limit-m", &s.vertical_limit_m, true)?;
    if h_limits.is_empty() && v_limits.is_empty() {
        return Err("--limit-m and --vertical-limit-m: at least one alert limit is needed".into());
    }
    let times = match &s.times {
        Some(t) => parse_list("--times", t, false)?,
        None => default_times(s.duration_s, s.interval_s),
    };
    let k = k_override(s.k_factor.as_deref())?;
    let mut risks = s.risk.clone();
    risks.sort_by(|x, y| y.total_cmp(x));
    risks.dedup();
    let opt = MixtureOptions {
        directions: s.directions,
        defensive: s.defensive,
        ..Default::default()
    };
    let spec = IsSpec {
        runs: s.runs,
        times_s: times.clone(),
        horizontal_limits_m: h_limits.clone(),
        vertical_limits_m: v_limits.clone(),
    };
    let samples = spec.samples(cfg.dt_s).map_err(|e| e.to_string())?;
    // Protection levels first: they check the K override before the linearisation.
    let mut pls = Vec::new();
    for &r in &risks {
        pls.extend(
            protection_levels_with(&cfg, &times, r, k, s.vpl_method).map_err(|e| e.to_string())?,
        );
    }
    let last = *samples.last().expect("checked");
    let lin = Linearisation::new(&cfg, last).map_err(|e| e.to_string())?;
    let mut jobs: Vec<Job> = integrity::limit_plans(&cfg, &lin, &spec, &opt)
        .map_err(|e| e.to_string())?
        .into_iter()
        .map(|lp| Job {
            label: format!("{} {} m", axis_name(lp.axis), lp.limit_m),
            kind: JobKind::Limit,
            axis: lp.axis,
            spec: lp.spec,
            proposal: Some(lp.proposal),
        })
        .collect();
    if s.plain_runs > 0 {
        jobs.push(Job {
            label: "plain Monte Carlo".into(),
            kind: JobKind::Plain,
            axis: Axis::Horizontal,
            spec: IsSpec {
                runs: s.plain_runs,
                ..spec.clone()
            },
            proposal: None,
        });
    }
    if !s.no_pl_check {
        let t_last = *times.last().expect("checked");
        for pl in pls.iter().filter(|x| (x.time_s - t_last).abs() < 1e-9) {
            for (axis, level) in [(Axis::Horizontal, pl.hpl_m), (Axis::Vertical, pl.vpl_m)] {
                if level.is_nan() || level <= 0.0 {
                    continue;
                }
                let proposal = Proposal::new(
                    &lin,
                    axis,
                    level,
                    &ProposalOptions {
                        directions: opt.directions,
                        defensive: opt.defensive,
                        crossing_samples: vec![last],
                    },
                )
                .map_err(|e| e.to_string())?;
                let (h, v) = match axis {
                    Axis::Horizontal => (vec![level], vec![]),
                    Axis::Vertical => (vec![], vec![level]),
                };
                jobs.push(Job {
                    label: format!(
                        "{} protection level {level} m, risk {}",
                        axis_name(axis),
                        pl.risk
                    ),
                    kind: JobKind::Check {
                        level_m: level,
                        risk: pl.risk,
                    },
                    axis,
                    spec: IsSpec {
                        runs: s.runs,
                        times_s: vec![t_last],
                        horizontal_limits_m: h,
                        vertical_limits_m: v,
                    },
                    proposal: Some(Arc::new(proposal)),
                });
            }
        }
    }
    Ok(Prepared {
        params: p,
        cfg,
        times,
        h_limits,
        v_limits,
        risks,
        pls,
        opt,
        vpl_method: s.vpl_method,
        jobs,
    })
}

/// integrity.json from the run sets of `prep.jobs` (same order).
pub fn assemble(prep: &Prepared, sets: &[RunSet]) -> Result<IntegrityDoc, String> {
    let cfg = &prep.cfg;
    let times = &prep.times;
    let pred = predict(cfg, times, SourceSet::ALL).map_err(|e| e.to_string())?;
    let mut companion = Vec::new();
    for m in pred.total() {
        for &l in &prep.h_limits {
            companion.push(CompanionRow {
                axis: "horizontal",
                limit_m: l,
                time_s: m.time_s,
                p: m.prob_horizontal_exceeds(l),
            });
        }
        for &l in &prep.v_limits {
            companion.push(CompanionRow {
                axis: "vertical",
                limit_m: l,
                time_s: m.time_s,
                p: m.prob_vertical_exceeds(l),
            });
        }
    }
    let mut estimates = Vec::new();
    let mut plain_rows = Vec::new();
    let mut coast = Vec::new();
    let mut proposals = Vec::new();
    let mut checks = Vec::new();
    for (job, set) in prep.jobs.iter().zip(sets) {
        match job.kind {
            JobKind::Limit => {
                let prop = job.proposal.as_ref().expect("limit jobs have a proposal");
                let limit_m = prop.limit_m;
                estimates.extend(
                    set.estimates
                        .iter()
                        .map(|e| EstimateRow::of(e, "importance_sampling")),
                );
                let by = set.series(job.axis, limit_m, Event::By);
                for &r in &prep.risks {
                    coast.push(CoastRow::of(&coast_time_at_risk(&by, r, Z95)));
                }
                proposals.push(ProposalRow {
                    axis: axis_name(job.axis),
                    limit_m,
                    crossing_times_s: prop
                        .crossing_samples
                        .iter()
                        .map(|&k| k as f64 * cfg.dt_s)
                        .collect(),
                    components: prop.n_components(),
                    directions: prep.opt.directions,
                    defensive: prep.opt.defensive,
                    weight_mean: set.weight_mean,
                    weight_se: set.weight_se,
                    weight_max: set.weight_max,
                });
            }
            JobKind::Plain => plain_rows.extend(
                set.estimates
                    .iter()
                    .map(|e| EstimateRow::of(e, "plain_monte_carlo")),
            ),
            JobKind::Check { level_m, risk, .. } => {
                let e = set.series(job.axis, level_m, Event::At)[0];
                let p_hi = e.interval(Z95).1;
                checks.push(PlCheckRow {
                    axis: axis_name(job.axis),
                    time_s: e.time_s,
                    risk,
                    level_m,
                    p: e.p,
                    rel_se: e.rel_se(),
                    ess: e.ess,
                    p_hi,
                    holds: p_hi <= risk,
                });
            }
        }
    }
    estimates.extend(plain_rows);
    Ok(IntegrityDoc {
        tool: format!("inscoast {}", env!("CARGO_PKG_VERSION")),
        seed: cfg.seed,
        runs: prep.jobs.first().map_or(0, |j| j.spec.runs),
        plain_runs: prep
            .jobs
            .iter()
            .find(|j| matches!(j.kind, JobKind::Plain))
            .map_or(0, |j| j.spec.runs),
        duration_s: *times.last().expect("checked"),
        imu_rate_hz: prep.params.imu_rate_hz,
        vpl_method: match prep.vpl_method {
            VplMethod::Linear => "linear",
            VplMethod::SecondOrder => "second-order",
        },
        active_sources: inscoast::Source::ALL
            .iter()
            .filter(|s| cfg.active(**s))
            .map(|s| s.name())
            .collect(),
        estimates,
        coast_time_at_risk: coast,
        companion,
        protection_levels: prep.pls.iter().map(PlRow::of).collect(),
        protection_level_checks: checks,
        proposals,
        parameters: params::as_json(&prep.params),
    })
}

/// Writes integrity.json, integrity_run.json and (unless `no_figures`) the figures, and
/// prints the report (or the README table).
pub fn write_outputs(
    doc: &IntegrityDoc,
    record: &RunRecord,
    cfg: &ModelConfig,
    staging: Option<Staging>,
    figures: bool,
    readme_table: bool,
) -> Result<(), String> {
    if readme_table {
        say(&markdown_table(doc));
    } else {
        say(&report(doc, cfg, record));
    }
    if let Some(st) = staging {
        let bytes = serde_json::to_vec_pretty(doc).map_err(|e| format!("integrity.json: {e}"))?;
        st.write("integrity.json", &bytes)
            .map_err(|e| format!("{e:#}"))?;
        let bytes =
            serde_json::to_vec_pretty(record).map_err(|e| format!("integrity_run.json: {e}"))?;
        st.write("integrity_run.json", &bytes)
            .map_err(|e| format!("{e:#}"))?;
        let mut n = 2;
        if figures {
            n += crate::integrity_figures::draw(&st.path(""), doc)?.len();
        }
        let dir = st.commit().map_err(|e| format!("{e:#}"))?;
        say(&format!("\nwrote {n} files to {}\n", dir.display()));
    }
    Ok(())
}

pub fn run(a: IntegrityArgs) -> Result<(), String> {
    if !a.merge.is_empty() {
        let out = a.out.as_deref().ok_or("--merge: needs --out DIR")?;
        return split::merge(&a.merge, out, a.no_figures, &a.common);
    }
    let settings = Settings::of(&a);
    if let (Some(range), Some(path)) = (a.run_range.as_deref(), a.partial.as_deref()) {
        return split::partial(&settings, range, path, &a.common);
    }
    let figures = a.out.is_some() && !a.no_figures && !a.readme_table;
    if figures {
        crate::figures::init_font().map_err(|e| format!("{e:#}"))?;
    }
    let staging = a
        .out
        .as_deref()
        .map(Staging::new)
        .transpose()
        .map_err(|e| format!("{e:#}"))?;
    let pool = pool(&a.common).map_err(|e| format!("{e:#}"))?;
    let t0 = Instant::now();
    let prep = prepare(&settings)?;
    let pb = progress(prep.jobs.iter().map(|j| j.spec.runs).sum());
    let mut sets = Vec::with_capacity(prep.jobs.len());
    for job in &prep.jobs {
        pb.set_message(job.label.clone());
        sets.push(
            pool.install(|| run_set(&prep.cfg, &job.spec, job.proposal.as_ref(), &|k| pb.inc(k)))
                .map_err(|e| format!("{}: {e}", job.label))?,
        );
    }
    pb.finish_and_clear();
    let record = RunRecord {
        tool: format!("inscoast {}", env!("CARGO_PKG_VERSION")),
        command: command_line(),
        threads: pool.current_num_threads(),
        compute_time_s: t0.elapsed().as_secs_f64(),
        partials: Vec::new(),
    };
    let doc = assemble(&prep, &sets)?;
    write_outputs(&doc, &record, &prep.cfg, staging, figures, a.readme_table)
}

fn report(doc: &IntegrityDoc, cfg: &ModelConfig, record: &RunRecord) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "inscoast integrity: importance sampling of the full model, {} runs per limit, {} s, IMU {} Hz, seed {}, active sources: {}: {:.2} s on {} threads",
        doc.runs,
        doc.duration_s,
        1.0 / cfg.dt_s,
        doc.seed,
        if doc.active_sources.is_empty() {
            "none".into()
        } else {
            doc.active_sources.join(", ")
        },
        record.compute_time_s,
        record.threads
    );
    let _ = writeln!(
        o,
        "P_by: error above the limit at some IMU sample up to t; P_at: at t. rel se = se/p; ESS = effective sample size of the hits."
    );
    let mut keys: Vec<(&str, f64)> = doc
        .estimates
        .iter()
        .filter(|e| e.method == "importance_sampling")
        .map(|e| (e.axis, e.limit_m))
        .collect();
    keys.dedup();
    for (axis, l) in keys {
        let _ = writeln!(o, "\n{axis} limit {l} m");
        let _ = writeln!(
            o,
            "{:>8} {:>11} {:>7} {:>7} {:>11} {:>7} {:>7} {:>11}",
            "t (s)", "P_by", "rel se", "ESS", "P_at", "rel se", "ESS", "companion"
        );
        let rows: Vec<&EstimateRow> = doc
            .estimates
            .iter()
            .filter(|e| e.method == "importance_sampling" && e.axis == axis && e.limit_m == l)
            .collect();
        for pair in rows.chunks(2) {
            let (at, by) = (pair[0], pair[1]);
            let comp = doc
                .companion
                .iter()
                .find(|c| c.axis == axis && c.limit_m == l && (c.time_s - at.time_s).abs() < 1e-9)
                .map_or(f64::NAN, |c| c.p);
            let rs = |r: Option<f64>| r.map_or("—".into(), |x| format!("{x:.3}"));
            let _ = writeln!(
                o,
                "{:>8.2} {:>11} {:>7} {:>7.0} {:>11} {:>7} {:>7.0} {:>11}",
                at.time_s,
                fmt_p(by.p),
                rs(by.rel_se),
                by.ess,
                fmt_p(at.p),
                rs(at.rel_se),
                at.ess,
                fmt_p(comp)
            );
        }
    }
    let _ = writeln!(
        o,
        "\nCoast time at integrity risk (longest t with P_by ≤ risk; 95 % interval)"
    );
    for c in &doc.coast_time_at_risk {
        let _ = writeln!(
            o,
            "  {:<10} {:>6} m  risk {:>7.1e}: {} s ({} – {} s)",
            c.axis,
            c.limit_m,
            c.risk,
            fmt_t(c.time_s, doc.duration_s),
            fmt_t(c.time_lo_s, doc.duration_s),
            fmt_t(c.time_hi_s, doc.duration_s)
        );
    }
    let _ = writeln!(
        o,
        "\nProtection levels (HPL = K_H·d_major, VPL = {}), last time",
        if doc.vpl_method == "linear" {
            "K_V·σ_D"
        } else {
            "K_V(r/2)·σ_D + second-order tilt bound b(r/2)"
        }
    );
    for pl in doc
        .protection_levels
        .iter()
        .filter(|p| (p.time_s - doc.duration_s).abs() < 1e-9)
    {
        let _ = writeln!(
            o,
            "  risk {:.1e}: K_H {:.3}, K_V {:.3}: HPL {:.2} m, VPL {:.2} m at {} s",
            pl.risk, pl.k_h, pl.k_v, pl.hpl_m, pl.vpl_m, pl.time_s
        );
    }
    for c in &doc.protection_level_checks {
        let _ = writeln!(
            o,
            "  IS check {:<10} P(error > {:.2} m at {} s) = {} (rel se {}, 95 % ≤ {:.2e}) {} risk {:.1e}",
            c.axis,
            c.level_m,
            c.time_s,
            fmt_p(c.p),
            c.rel_se.map_or("—".into(), |x| format!("{x:.3}")),
            c.p_hi,
            if c.holds { "≤" } else { "NOT ≤" },
            c.risk
        );
    }
    o
}
