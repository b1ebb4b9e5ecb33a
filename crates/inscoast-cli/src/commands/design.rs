//! `inscoast design`: the preset table, the report and the arguments of the command; the
//! search itself (coast time, largest scale, confirmation) is [`crate::design`].

use super::{checked, imu};
use crate::design::{
    Group, MonteCarlo, RiskEstimator, ScaleOutcome, coast_time_s, largest_scale, scaled,
};
use crate::study;
use anyhow::{Result, anyhow};
use inscoast::covariance::HORIZON_S;
use inscoast::imu_spec::PRESETS;
use inscoast::math;
use inscoast::{ModelConfig, Parameters, Value};
use std::fmt::Write as _;
use std::sync::Arc;

fn fmt_time(t: Option<f64>, max_s: f64) -> String {
    match t {
        Some(t) => format!("{t:.2}"),
        None => format!("> {max_s:.0}"),
    }
}

/// One preset's coast times (s) at each limit; `None`: beyond the search.
pub type PresetRow = (&'static str, Vec<Option<f64>>);

/// Coast time of every preset (rows) at every limit (columns), applied over `base`.
pub fn preset_table(
    base: &Parameters,
    limits_m: &[f64],
    risk: f64,
    max_s: f64,
) -> Result<Vec<PresetRow>> {
    use rayon::prelude::*;
    PRESETS
        .par_iter()
        .map(|pr| {
            let mut p = base.clone();
            pr.apply(&mut p)?;
            let cfg = ModelConfig::new(&p).map_err(|e| anyhow!("preset {}: {e}", pr.name))?;
            let ts = limits_m
                .iter()
                .map(|&l| coast_time_s(&cfg, l, risk, max_s))
                .collect::<Result<Vec<_>, _>>()?;
            Ok((pr.name, ts))
        })
        .collect()
}

/// The markdown table of [`preset_table`].
pub fn preset_table_markdown(
    base: &Parameters,
    limits_m: &[f64],
    risk: f64,
    max_s: f64,
) -> Result<String> {
    let rows = preset_table(base, limits_m, risk, max_s)?;
    let mut o = String::new();
    let _ = write!(o, "| preset | grade | gyro ARW (°/√h) | gyro BI (°/h) |");
    for l in limits_m {
        let _ = write!(o, " coast time, {l} m (s) |");
    }
    let _ = writeln!(o);
    let _ = writeln!(o, "|---|---|---|---|{}", "---|".repeat(limits_m.len()));
    for (name, ts) in rows {
        let pr = inscoast::imu_spec::preset(name).expect("preset");
        let mut p = base.clone();
        pr.apply(&mut p)?;
        let cfg = ModelConfig::new(&p)?;
        let sheet = imu::equivalent(&cfg);
        let _ = write!(
            o,
            "| `{name}` | {} | {} | {} |",
            pr.grade,
            three_significant_digits(sheet.gyro_arw_deg_rth),
            three_significant_digits(sheet.gyro_floor_dph)
        );
        for t in ts {
            let _ = write!(o, " {} |", fmt_time(t, max_s));
        }
        let _ = writeln!(o);
    }
    Ok(o)
}

/// Three significant digits.
pub fn three_significant_digits(x: f64) -> String {
    if x == 0.0 {
        return "0".into();
    }
    let d = (2 - math::log10(x.abs()).floor() as i32).max(0) as usize;
    format!("{x:.d$}")
}

/// What `inscoast design` was asked.
pub struct Question {
    pub limits_m: Vec<f64>,
    pub risk: f64,
    pub max_coast_s: f64,
    pub coast_s: Option<f64>,
    pub group: Option<Group>,
    pub k_max: f64,
}

/// The group answer: the companion's scale and, at a solution, the confirmation.
pub struct GroupAnswer {
    pub text: String,
}

/// The inverse answer for `group` over the configuration `p`.
pub fn group_answer(
    p: &Parameters,
    group: Group,
    limit_m: f64,
    coast_s: f64,
    risk: f64,
    k_max: f64,
    estimator: &dyn RiskEstimator,
) -> Result<GroupAnswer> {
    let cfg = ModelConfig::new(p)?;
    let scale = largest_scale(&cfg, group, limit_m, coast_s, risk, k_max)?;
    let mut o = String::new();
    let _ = writeln!(
        o,
        "Largest scale of the {} σ ({}) with P(h > {limit_m} m at {coast_s} s) ≤ {risk:e}, other sources unchanged:",
        group.name(),
        group.parameters(p.noise_model).join(", ")
    );
    match &scale {
        ScaleOutcome::Unreachable { p_without_group } => {
            let _ = writeln!(
                o,
                "  not reachable: without any {} error the other sources alone give P = {p_without_group:.3e} > {risk:e}",
                group.name()
            );
        }
        ScaleOutcome::AtLeast { k_max, p } => {
            let _ = writeln!(o, "  k ≥ {k_max} (the search bound): P = {p:.3e} there");
        }
        ScaleOutcome::Found { k, p: pk } => {
            let q = scaled(p, group, *k)?;
            let qcfg = Arc::new(ModelConfig::new(&q)?);
            let _ = writeln!(o, "  covariance companion: k = {k:.4}, P = {pk:.3e}");
            if group != Group::InitialAttitude {
                let sheet = imu::equivalent(&qcfg);
                let _ = writeln!(
                    o,
                    "  that sensor in datasheet terms: gyro ARW {} °/√h, gyro floor {} °/h, accel VRW {} m/s/√h, accel floor {} µg",
                    three_significant_digits(sheet.gyro_arw_deg_rth),
                    three_significant_digits(sheet.gyro_floor_dph),
                    three_significant_digits(sheet.accel_vrw_mps_rth),
                    three_significant_digits(sheet.accel_floor_ug)
                );
            } else {
                let _ = writeln!(
                    o,
                    "  initial attitude σ: roll {} °, pitch {} °, yaw {} °",
                    three_significant_digits(q.init_roll_sigma_deg),
                    three_significant_digits(q.init_pitch_sigma_deg),
                    three_significant_digits(q.init_yaw_sigma_deg)
                );
            }
            let r = estimator.estimate(&qcfg, limit_m, coast_s)?;
            let _ = writeln!(
                o,
                "  confirmed with {}: P = {:.3e} (95 % interval {:.2e} – {:.2e}; {})",
                r.estimator, r.p, r.interval.0, r.interval.1, r.detail
            );
            let _ = writeln!(
                o,
                "  (the companion's P is the marginal at {coast_s} s; the Monte Carlo counts runs that crossed at any sample by {coast_s} s, at least as frequent in one and the same model)"
            );
        }
    }
    Ok(GroupAnswer { text: o })
}

/// The whole report of `inscoast design`.
pub fn report(p: &Parameters, q: &Question, estimator: &dyn RiskEstimator) -> Result<String> {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "inscoast design: risk {:e} = P(horizontal error > limit), covariance companion, every active source of the configuration (initial errors included), stationary truth, IMU {} Hz",
        q.risk, p.imu_rate_hz
    );
    let _ = writeln!(o);
    let _ = writeln!(o, "Coast time each preset buys (s):");
    out_table(&mut o, p, q)?;
    if let (Some(t), Some(g)) = (q.coast_s, q.group) {
        for &l in &q.limits_m {
            let _ = writeln!(o);
            let cfg = ModelConfig::new(p)?;
            let now = coast_time_s(&cfg, l, q.risk, q.max_coast_s)?;
            let _ = writeln!(
                o,
                "This configuration coasts {} s within {l} m at risk {:e} (target {t} s).",
                fmt_time(now, q.max_coast_s),
                q.risk
            );
            let a = group_answer(p, g, l, t, q.risk, q.k_max, estimator)?;
            o.push_str(&a.text);
        }
    }
    Ok(o)
}

fn out_table(o: &mut String, p: &Parameters, q: &Question) -> Result<()> {
    o.push_str(&preset_table_markdown(
        p,
        &q.limits_m,
        q.risk,
        q.max_coast_s,
    )?);
    let _ = writeln!(
        o,
        "(gyro ARW and BI: the preset's values as the model carries them — for `study` computed from Table 2; BI as the Allan floor at 1.89 T.)"
    );
    Ok(())
}

/// The study's horizontal limits, the default of `--limit-m`.
pub fn default_limits() -> Vec<f64> {
    study::HORIZONTAL_LIMITS_M.to_vec()
}

fn risk_parser(s: &str) -> Result<f64, String> {
    checked(
        s,
        |&x: &f64| x > 0.0 && x < 1.0,
        "must be a probability strictly between 0 and 1",
    )
}

fn limit_parser(s: &str) -> Result<f64, String> {
    checked(
        s.trim(),
        |x: &f64| x.is_finite() && *x > 0.0,
        "each limit must be a finite number of metres > 0",
    )
}

/// `--coast-s` and `--max-coast-s`: the companion answers the design questions, so a coast
/// time must lie within its horizon.
fn coast_parser(s: &str) -> Result<f64, String> {
    checked(
        s,
        |x: &f64| x.is_finite() && *x > 0.0 && *x <= HORIZON_S,
        &format!(
            "must be a number of seconds > 0 and at most {HORIZON_S}, the covariance companion's horizon"
        ),
    )
}

fn scale_parser(s: &str) -> Result<f64, String> {
    checked(
        s,
        |x: &f64| x.is_finite() && *x > 0.0,
        "must be a finite scale factor > 0",
    )
}

/// `inscoast design` arguments.
#[derive(clap::Args)]
pub struct DesignArgs {
    /// Horizontal alert limits (m), comma-separated.
    #[arg(long, value_name = "L,...", value_delimiter = ',', default_value = "15.3,17.3,40", value_parser = limit_parser, allow_negative_numbers = true)]
    limit_m: Vec<f64>,
    /// Integrity risk: the largest acceptable P(horizontal error > limit). The study's "first
    /// of 1000 runs" is about 1e-3.
    #[arg(long, value_name = "P", default_value_t = 1e-3, value_parser = risk_parser, allow_negative_numbers = true)]
    risk: f64,
    /// Target coast time (s) for the inverse question (with --group).
    #[arg(long, value_name = "T", value_parser = coast_parser, allow_negative_numbers = true)]
    coast_s: Option<f64>,
    /// Source group whose σ are scaled: gyros, accelerometers or init_attitude.
    #[arg(long, value_name = "GROUP", value_parser = Group::parse)]
    group: Option<Group>,
    /// Upper bound of the scale search.
    #[arg(long, value_name = "K", default_value_t = 1000.0, value_parser = scale_parser, allow_negative_numbers = true)]
    k_max: f64,
    /// Longest coast time searched (s).
    #[arg(long, value_name = "T", default_value_t = 3600.0, value_parser = coast_parser, allow_negative_numbers = true)]
    max_coast_s: f64,
    /// Monte Carlo runs confirming the inverse solution.
    #[arg(long, value_name = "N", default_value_t = 10_000, value_parser = super::runs_parser, allow_negative_numbers = true)]
    runs: u64,
    /// Directory for the figures (coast time against the presets' gyro terms, trade space).
    #[arg(long, value_name = "DIR")]
    out: Option<std::path::PathBuf>,
    #[command(flatten)]
    common: super::CommonArgs,
}

/// Runs `inscoast design`; returns the text to print.
pub fn run(a: DesignArgs) -> Result<String> {
    let limits = if a.limit_m.is_empty() {
        default_limits()
    } else {
        a.limit_m
    };
    if a.group.is_some() != a.coast_s.is_some() {
        return Err(anyhow!(
            "--coast-s and --group go together (the inverse question needs both)"
        ));
    }
    let p = super::base_parameters(&a.common)?;
    let cfg = ModelConfig::new(&p)?;
    if let Some(t) = a.coast_s.filter(|&t| t < cfg.dt_s) {
        // Before the first sample no error has grown: every scale would trivially meet it.
        return Err(anyhow!(
            "--coast-s {}: is shorter than one IMU sample ({} s)",
            Value::Real(t),
            Value::Real(cfg.dt_s)
        ));
    }
    let staging = a
        .out
        .as_deref()
        .map(crate::output::Staging::new)
        .transpose()?;
    if staging.is_some() {
        crate::figures::init_font()?;
    }
    let pool = super::pool(&a.common)?;
    let q = Question {
        limits_m: limits,
        risk: a.risk,
        max_coast_s: a.max_coast_s,
        coast_s: a.coast_s,
        group: a.group,
        k_max: a.k_max,
    };
    let mc = MonteCarlo { runs: a.runs };
    let mut text = pool.install(|| report(&p, &q, &mc))?;
    if let Some(st) = staging {
        let files = pool.install(|| crate::figures_imu::design_figures(&st.path(""), &p, &q))?;
        let dir = st.commit()?;
        let _ = writeln!(text, "\nwrote {} to {}", files.join(", "), dir.display());
    }
    Ok(text)
}
