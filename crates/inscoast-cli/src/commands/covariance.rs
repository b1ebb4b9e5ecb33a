//! `inscoast covariance`: the covariance companion's analytic prediction — σ(t) per axis and
//! the probability of exceeding each alert limit, in total and per source — from
//! [`inscoast::covariance::predict`]. No random numbers: the numbers are the linearised
//! model's exact moments, the reference the Monte Carlo is checked against.

use super::{CommonArgs, base_parameters, seconds_parser, within_horizon};
use crate::{params, study};
use anyhow::{Result, anyhow};
use clap::Args;
use inscoast::campaign::Scenario;
use inscoast::campaign::scenario_config;
use inscoast::covariance::{NavMoments, predict};
use inscoast::{ModelConfig, Value};
use std::fmt::Write as _;

/// Most rows the table prints: it is read by people, and its memory stays small.
const MAX_ROWS: f64 = 100_000.0;

/// Output times 0, Δ, 2Δ, …, T (the last one exactly T); refused beyond the companion's
/// horizon or [`MAX_ROWS`] rows.
pub fn times(duration_s: f64, interval_s: f64) -> Result<Vec<f64>> {
    within_horizon("--duration-s", duration_s)?;
    if duration_s / interval_s > MAX_ROWS {
        return Err(anyhow!(
            "--interval-s {}: gives more than {MAX_ROWS} rows over {} s; use at least {} s",
            Value::Real(interval_s),
            Value::Real(duration_s),
            Value::Real(duration_s / MAX_ROWS)
        ));
    }
    let n = (duration_s / interval_s).floor() as u64;
    let mut t: Vec<f64> = (0..=n)
        .map(|k| k as f64 * interval_s)
        .filter(|&t| t < duration_s)
        .collect();
    t.push(duration_s);
    Ok(t)
}

/// Probabilities below this are printed as such: the Gaussian tails far out are a property
/// of the linear model, not a statement about the real error.
const P_FLOOR: f64 = 1e-9;

fn prob(p: f64) -> String {
    if p < P_FLOOR {
        format!("<{P_FLOOR:.0e}")
    } else {
        format!("{p:.3e}")
    }
}

/// `first` is the leading cell (time or source name), already padded.
fn row(first: &str, m: &NavMoments) -> String {
    let s = m.position_sigma_m();
    let mut o = format!(
        "{first} {:>9.4} {:>9.4} {:>9.4} {:>9.4}",
        s.x,
        s.y,
        s.z,
        m.horizontal_rms_m()
    );
    for l in study::HORIZONTAL_LIMITS_M {
        let _ = write!(o, " {:>11}", prob(m.prob_horizontal_exceeds(l)));
    }
    for l in study::VERTICAL_LIMITS_M {
        let _ = write!(o, " {:>11}", prob(m.prob_vertical_exceeds(l)));
    }
    o
}

fn header(first: &str) -> String {
    let mut o = format!(
        "{first} {:>9} {:>9} {:>9} {:>9}",
        "σN (m)", "σE (m)", "σD (m)", "h rms (m)"
    );
    for l in study::HORIZONTAL_LIMITS_M {
        let _ = write!(o, " {:>11}", format!("P(h>{l})"));
    }
    for l in study::VERTICAL_LIMITS_M {
        let _ = write!(o, " {:>11}", format!("P(|D|>{l})"));
    }
    o
}

/// The printed report: totals at every time, then each source alone at the final time.
pub fn report(cfg: &ModelConfig, scenario: &Scenario, times_s: &[f64]) -> Result<String> {
    let pred = predict(cfg, times_s, scenario.sources)?;
    let mut o = String::new();
    let names: Vec<&str> = pred.sources.iter().map(|s| s.name()).collect();
    let _ = writeln!(
        o,
        "inscoast covariance: linearised error model, {} (active: {}), IMU {} Hz",
        scenario.name,
        if names.is_empty() {
            "none".to_string()
        } else {
            names.join(", ")
        },
        1.0 / cfg.dt_s
    );
    let _ = writeln!(
        o,
        "σ: predicted 1σ of the position error per axis; h rms = √(σN² + σE² + μN² + μE²); P: probability of exceeding the alert limit (m) at that time (2-D Gaussian for h; below {P_FLOOR:.0e} shown as such)."
    );
    let _ = writeln!(o);
    let _ = writeln!(o, "All active sources together");
    let _ = writeln!(o, "{}", header(&format!("{:>8}", "t (s)")));
    for m in pred.total() {
        let _ = writeln!(o, "{}", row(&format!("{:>8.2}", m.time_s), m));
    }
    let _ = writeln!(o);
    let t = times_s.last().copied().unwrap_or(0.0);
    let _ = writeln!(o, "Each source alone at {t} s");
    let _ = writeln!(o, "{}", header(&format!("{:<22}", "source")));
    for (s, ms) in pred.sources.iter().zip(&pred.per_source) {
        if let Some(m) = ms.last() {
            let _ = writeln!(o, "{}", row(&format!("{:<22}", s.name()), m));
        }
    }
    Ok(o)
}

#[derive(Args)]
pub struct CovarianceArgs {
    /// Coasting time (s).
    #[arg(long, default_value_t = study::DURATION_S, value_name = "T", value_parser = seconds_parser, allow_negative_numbers = true)]
    pub duration_s: f64,
    /// Interval of the printed table (s).
    #[arg(long, default_value_t = 1.0, value_name = "DT", value_parser = seconds_parser, allow_negative_numbers = true)]
    pub interval_s: f64,
    /// Only these sources (names as for `campaign --only`). Default: every source.
    #[arg(long, value_name = "LIST", value_parser = params::source_list)]
    pub only: Option<params::SourceList>,
    /// Switch these sources off (names as for `campaign --only`).
    #[arg(long, value_name = "LIST", value_parser = params::source_list)]
    pub off: Option<params::SourceList>,
    #[command(flatten)]
    pub common: CommonArgs,
}

pub fn run(a: CovarianceArgs) -> Result<()> {
    let p = base_parameters(&a.common)?;
    let scenario = params::selection(a.only.as_ref(), a.off.as_ref());
    let cfg = scenario_config(&p, &scenario)?;
    let times = times(a.duration_s, a.interval_s)?;
    out!("{}", report(&cfg, &scenario, &times)?);
    Ok(())
}
