//! `inscoast calibrate`: fits the two Gauss–Markov time constants the study leaves unstated
//! to the only numbers it gives for them — the per-source MEAN horizontal error at 20 s
//! (gyros alone 13.1 m, accelerometers alone 0.25 m, PAPER.md) — under a stated noise
//! reading (convention of the driving noise and of the sampling noise, IMU rate).
//!
//! Each evaluation is a full nonlinear Monte Carlo with the library's runs. Common random
//! numbers: every τ uses the same seed and run indices, so the mean is a smooth, monotone
//! function of τ and a bracketing root finder (Illinois regula falsi on ln τ) converges in a
//! handful of campaigns. The maximum error is not fitted: it is the out-of-sample check.
//! Sampling error carries over into τ: the study's mean is itself a mean of 1000 runs, and
//! ours of `--runs`. The τ range reported reproduces target ± 2·√(SE_ours² + SE_study²),
//! with SE_study = σ/√1000 estimated from our runs' σ.

use crate::study;
use anyhow::{Context as _, Result};
use inscoast::Parameters;
use inscoast::campaign::{CampaignSpec, Component, Scenario, run_campaign, scenario_config};
use inscoast::math;
use model_description::Value;
use serde::Serialize;
use std::fmt::Write as _;

/// Search interval for τ (s).
pub const TAU_MIN_S: f64 = 0.01;
pub const TAU_MAX_S: f64 = 1000.0;

/// One sensor's fit.
#[derive(Debug, Clone, Serialize)]
pub struct Fit {
    pub parameter: &'static str,
    pub scenario: &'static str,
    pub target_mean_h_m: f64,
    pub tau_s: f64,
    pub mean_h_m: f64,
    pub residual_m: f64,
    /// Standard error of the Monte Carlo mean at the fit (m).
    pub se_mean_m: f64,
    /// Standard error of the study's 1000-run mean, estimated with our σ (m).
    pub se_study_m: f64,
    /// τ reproducing target ∓ 2·√(SE² + SE_study²): (low, high); `None` where it leaves
    /// the search interval.
    pub tau_range_s: (Option<f64>, Option<f64>),
    /// Maximum over runs 0..1000 at the fitted τ (the study's number of runs, so that it
    /// compares with the study's maximum whatever `--runs` is).
    pub max_h_m: f64,
    pub study_max_h_m: f64,
    /// 5–95 % range of the maximum of 1000 Rayleigh draws with the fitted mean: how much a
    /// 1000-run maximum scatters (approximate: equal north/east σ, zero mean).
    pub max_90_range_m: (f64, f64),
    pub campaigns: usize,
}

/// The `p`-quantile of the maximum of `n` Rayleigh draws of mean `mean`:
/// P(max ≤ r) = (1 − e^(−r²/2σ²))ⁿ, σ = mean/√(π/2).
pub fn rayleigh_max_quantile(mean: f64, n: u64, p: f64) -> f64 {
    let sigma = mean / (std::f64::consts::PI / 2.0).sqrt();
    let x = -math::log(-math::expm1(math::log(p) / n as f64));
    sigma * (2.0 * x).sqrt()
}

struct TauEvaluator<'a> {
    p: &'a Parameters,
    parameter: &'static str,
    scenario: Scenario,
    spec: CampaignSpec,
    count: usize,
}

impl TauEvaluator<'_> {
    /// (mean, max, σ) of the final horizontal error at τ.
    fn final_horizontal_at(&mut self, tau_s: f64) -> Result<(f64, f64, f64)> {
        let mut p = self.p.clone();
        p.set(self.parameter, Value::Real(tau_s))?;
        let cfg = scenario_config(&p, &self.scenario)?;
        let st = run_campaign(&cfg, &self.spec, &|_| {})?;
        self.count += 1;
        let h = st.final_stats().get(Component::Horizontal);
        Ok((h.mean, h.max, h.std_dev()))
    }

    /// τ with mean(τ) = target, by Illinois regula falsi on ln τ; `None` if the target lies
    /// outside the means at the ends of the search interval.
    fn solve(&mut self, target: f64, ends: ((f64, f64), (f64, f64))) -> Result<Option<f64>> {
        let ((mut a, fa0), (mut b, fb0)) = (
            (math::log(ends.0.0), ends.0.1),
            (math::log(ends.1.0), ends.1.1),
        );
        let (mut fa, mut fb) = (fa0 - target, fb0 - target);
        if fa > 0.0 || fb < 0.0 {
            return Ok(None);
        }
        let mut side = 0;
        for _ in 0..60 {
            let c = (a * fb - b * fa) / (fb - fa);
            let fc = self.final_horizontal_at(math::exp(c))?.0 - target;
            if fc.abs() <= 1e-6 * target || (b - a).abs() < 1e-7 {
                return Ok(Some(math::exp(c)));
            }
            if fc < 0.0 {
                a = c;
                fa = fc;
                if side == -1 {
                    fb *= 0.5;
                }
                side = -1;
            } else {
                b = c;
                fb = fc;
                if side == 1 {
                    fa *= 0.5;
                }
                side = 1;
            }
        }
        Ok(Some(math::exp((a * fb - b * fa) / (fb - fa))))
    }
}

/// Fits `parameter` so that `scenario`'s mean horizontal error at the study's 20 s equals the
/// study's mean, with `runs` runs per campaign.
pub fn fit(
    p: &Parameters,
    parameter: &'static str,
    scenario: &'static str,
    runs: u64,
) -> Result<Fit> {
    let row = study::row(scenario).with_context(|| format!("no study row for {scenario}"))?;
    let (target, study_max) = row
        .mean_h_m
        .zip(row.max_h_m)
        .with_context(|| format!("the study gives no mean/max for {scenario}"))?;
    let mut e = TauEvaluator {
        p,
        parameter,
        scenario: Scenario::by_name(scenario).with_context(|| format!("no scenario {scenario}"))?,
        spec: CampaignSpec::new(runs, study::DURATION_S),
        count: 0,
    };
    // Only the final time matters here.
    e.spec.output_interval_s = study::DURATION_S;
    let lo = (TAU_MIN_S, e.final_horizontal_at(TAU_MIN_S)?.0);
    let hi = (TAU_MAX_S, e.final_horizontal_at(TAU_MAX_S)?.0);
    let tau = e.solve(target, (lo, hi))?.with_context(|| {
        format!(
            "{parameter}: the {scenario} mean horizontal error at {} s runs from {:.4} m (τ = {TAU_MIN_S} s) to {:.4} m (τ = {TAU_MAX_S} s); the study's {target} m is outside it under this noise reading",
            study::DURATION_S,
            lo.1,
            hi.1
        )
    })?;
    let (mean, max_all, sd) = e.final_horizontal_at(tau)?;
    let max = if runs == study::RUNS {
        max_all
    } else {
        let keep = e.spec.runs;
        e.spec.runs = study::RUNS;
        let max = e.final_horizontal_at(tau)?.1;
        e.spec.runs = keep;
        max
    };
    let se = sd / (runs as f64).sqrt();
    let se_study = sd / (study::RUNS as f64).sqrt();
    let delta = 2.0 * math::hypot(se, se_study);
    let r_lo = e.solve(target - delta, (lo, hi))?;
    let r_hi = e.solve(target + delta, (lo, hi))?;
    Ok(Fit {
        parameter,
        scenario,
        target_mean_h_m: target,
        tau_s: tau,
        mean_h_m: mean,
        residual_m: mean - target,
        se_mean_m: se,
        se_study_m: se_study,
        tau_range_s: (r_lo, r_hi),
        max_h_m: max,
        study_max_h_m: study_max,
        max_90_range_m: (
            rayleigh_max_quantile(mean, study::RUNS, 0.05),
            rayleigh_max_quantile(mean, study::RUNS, 0.95),
        ),
        campaigns: e.count,
    })
}

/// The printed report of both fits.
pub fn report(p: &Parameters, runs: u64, fits: &[Fit]) -> String {
    let mut o = String::new();
    let conv = |c: i32, a: &str, b: &str| if c == 0 { a.to_string() } else { b.to_string() };
    let _ = writeln!(
        o,
        "Noise reading: Gauss–Markov driving noise = {}; sampling noise = {}; IMU rate {} Hz; Gauss–Markov bias starts {}.",
        conv(
            p.gm_convention,
            "density of the white driving noise (unit/√s), gm_convention = 0",
            "steady-state σ, gm_convention = 1"
        ),
        conv(
            p.white_convention,
            "σ per sample at the IMU rate, white_convention = 0",
            "density (unit/√s), white_convention = 1"
        ),
        p.imu_rate_hz,
        if p.gm_start_steady {
            "from its steady state"
        } else {
            "at zero"
        }
    );
    let _ = writeln!(
        o,
        "Targets (PAPER.md, each source alone, {runs} runs, {} s): mean horizontal error; the maxima are out-of-sample checks.",
        study::DURATION_S
    );
    let _ = writeln!(
        o,
        "{:<16} {:<15} {:>9} {:>10} {:>10} {:>10} {:>9} {:>21} {:>10} {:>10} {:>17}",
        "parameter",
        "scenario",
        "τ (s)",
        "target (m)",
        "mean (m)",
        "resid (m)",
        "SE (m)",
        "τ for ±2·SE_tot (s)",
        "max₁₀₀₀ (m)",
        "study max",
        "max 90 % range"
    );
    for f in fits {
        let r = |x: Option<f64>, edge: &str| x.map_or(edge.to_string(), |v| format!("{v:.3}"));
        let _ = writeln!(
            o,
            "{:<16} {:<15} {:>9.4} {:>10.3} {:>10.4} {:>+10.2e} {:>9.4} {:>21} {:>10.3} {:>10.2} {:>17}",
            f.parameter,
            f.scenario,
            f.tau_s,
            f.target_mean_h_m,
            f.mean_h_m,
            f.residual_m,
            f.se_mean_m,
            format!(
                "{} – {}",
                r(f.tau_range_s.0, &format!("<{TAU_MIN_S}")),
                r(f.tau_range_s.1, &format!(">{TAU_MAX_S}"))
            ),
            f.max_h_m,
            f.study_max_h_m,
            format!("{:.3} – {:.3}", f.max_90_range_m.0, f.max_90_range_m.1)
        );
    }
    let _ = writeln!(
        o,
        "SE: standard error of our mean; SE_tot = √(SE² + SE_study²), SE_study = σ/√{} for the study's own mean.",
        study::RUNS
    );
    let _ = writeln!(
        o,
        "max₁₀₀₀: maximum over runs 0..{n} at the fitted τ; max 90 % range: where the maximum of {n} Rayleigh draws with the fitted mean falls with 90 % probability (a {n}-run maximum is a noisy statistic).",
        n = study::RUNS
    );
    let sets: Vec<String> = fits
        .iter()
        .map(|f| format!("--set {}={:.4}", f.parameter, f.tau_s))
        .collect();
    let _ = writeln!(o, "To use: {}", sets.join(" "));
    o
}

#[cfg(test)]
mod tests {
    use super::rayleigh_max_quantile;
    use inscoast::math;

    #[test]
    fn rayleigh_max_quantile_inverts_the_cdf() {
        // P(max ≤ r) = (1 − exp(−r²/2σ²))ⁿ at the returned r equals p.
        let (mean, n) = (13.1, 1000u64);
        let sigma = mean / (std::f64::consts::PI / 2.0).sqrt();
        for p in [0.05, 0.5, 0.95] {
            let r = rayleigh_max_quantile(mean, n, p);
            let cdf = (1.0 - math::exp(-r * r / (2.0 * sigma * sigma))).powi(n as i32);
            assert!((cdf - p).abs() < 1e-9, "p = {p}: cdf {cdf}");
        }
    }
}
