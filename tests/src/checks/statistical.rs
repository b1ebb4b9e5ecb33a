//! Monte Carlo detectors against PAPER.md's closed forms: per-source variance at the
//! study's times, the growth exponents of the RMS error, and the vertical error staying
//! below the horizontal for tilt and gyro sources.

use crate::laws;
use crate::mc::{self, config_with};
use crate::{ALPHA_CLOSED_FORM, ALPHA_GROWTH, Verdict};
use inscoast::earth::Terms;
use inscoast::mutation::Defect;
use inscoast::stats::{chi2_sf, fit_line};
use inscoast::{Parameters, Source};

/// Two-sided p-value of a χ²(df) statistic.
pub fn chi2_two_sided_p(stat: f64, df: f64) -> f64 {
    let upper = chi2_sf(stat, df);
    (2.0 * upper.min(1.0 - upper)).min(1.0)
}

/// Monte Carlo variance against PAPER.md's closed-form σ² per axis, at several times, for one
/// source alone. Zero-mean sources: Σx²/σ² ~ χ²(n) exactly for Gaussian errors (the
/// linear sources are). Each comparison is two-sided at `alpha / comparisons`.
pub fn closed_form_variance(
    p: &Parameters,
    source: Source,
    defect: Defect,
    runs: u64,
    times_s: &[f64],
    alpha: f64,
    comparisons: usize,
) -> Verdict {
    let cfg = config_with(p, &[source], Terms::default(), defect);
    closed_form_variance_of(
        p,
        &cfg,
        source,
        &format!("defect {defect:?}"),
        runs,
        times_s,
        alpha,
        comparisons,
    )
}

/// As [`closed_form_variance`], with the Monte Carlo run on a given (possibly deliberately
/// mis-scaled) configuration while the prediction still comes from the parameters `p`.
#[allow(clippy::too_many_arguments)]
pub fn closed_form_variance_of(
    p: &Parameters,
    cfg: &std::sync::Arc<inscoast::ModelConfig>,
    source: Source,
    label: &str,
    runs: u64,
    times_s: &[f64],
    alpha: f64,
    comparisons: usize,
) -> Verdict {
    let mut v = Verdict::new(format!(
        "{} alone: Monte Carlo σ² vs closed form, {runs} runs ({label})",
        source.name()
    ));
    let s = mc::monte_carlo(cfg, 0, runs, times_s);
    let a = alpha / comparisons as f64;
    for (k, &t) in times_s.iter().enumerate() {
        for axis in 0..3 {
            let Some(var) = laws::position_variance(p, source, axis, t) else {
                continue;
            };
            let x = s.pos(k, axis);
            let stat: f64 = x.iter().map(|e| e * e).sum::<f64>() / var;
            let pv = chi2_two_sided_p(stat, runs as f64);
            v.check(
                pv >= a,
                format!(
                    "t = {t:>4} s axis {}: MC/closed-form σ² = {:.4}, p = {pv:.2e} (α = {a:.1e})",
                    ["N", "E", "D"][axis],
                    stat / runs as f64
                ),
            );
        }
    }
    v
}

/// Number of closed-form comparisons [`closed_form_variance`] makes for `source` at `times`.
pub fn closed_form_comparisons(p: &Parameters, source: Source, times_s: &[f64]) -> usize {
    times_s
        .iter()
        .map(|&t| {
            (0..3)
                .filter(|&a| laws::position_variance(p, source, a, t).is_some())
                .count()
        })
        .sum()
}

/// The α each growth-exponent regression gets: [`ALPHA_GROWTH`] over the sources checked.
pub const GROWTH_SOURCES: usize = 8;

/// Growth exponent of one random source alone: regress log(horizontal RMS) on log t at
/// 2, 4, …, 20 s, each time from its own `runs` independent runs (so the residuals are
/// independent and the regression's standard error means what it says); the (1 − α)
/// Student-t interval of the slope must contain `expected`, α = [`ALPHA_GROWTH`] /
/// [`GROWTH_SOURCES`].
pub fn growth_exponent(
    p: &Parameters,
    source: Source,
    expected: f64,
    defect: Defect,
    runs: u64,
) -> Verdict {
    let alpha = ALPHA_GROWTH / GROWTH_SOURCES as f64;
    let mut v = Verdict::new(format!(
        "{} alone: growth exponent {expected} (α = {alpha:.1e}, defect {defect:?})",
        source.name()
    ));
    let cfg = config_with(p, &[source], Terms::default(), defect);
    let times: Vec<f64> = (1..=10).map(|k| 2.0 * k as f64).collect();
    let s = mc::independent_per_time(&cfg, 0, runs, &times);
    let x: Vec<f64> = times.iter().map(|t| t.ln()).collect();
    let y: Vec<f64> = (0..times.len()).map(|k| s.horizontal_rms(k).ln()).collect();
    let Some(fit) = fit_line(&x, &y) else {
        v.check(false, "regression impossible (constant or missing data)");
        return v;
    };
    let (lo, hi) = fit.slope_interval(alpha);
    v.check(
        lo <= expected && expected <= hi,
        format!(
            "slope {:.4} ± {:.4} (se), (1 − {alpha:.1e}) interval [{lo:.4}, {hi:.4}] ∋ {expected}",
            fit.slope, fit.se_slope
        ),
    );
    v
}

/// Sources checked against PAPER.md's σ² laws (and the exact Gauss–Markov σ(t)); the
/// closed-form family's α is split evenly over them, then over each one's (time, axis)
/// comparisons.
pub const CLOSED_FORM_SOURCES: [Source; 11] = [
    Source::InitPosition,
    Source::InitVelocity,
    Source::InitAttitude,
    Source::AccelWhite,
    Source::GyroWhite,
    Source::AccelGaussMarkov,
    Source::GyroGaussMarkov,
    Source::AccelTurnOn,
    Source::GyroTurnOn,
    Source::AccelRateRandomWalk,
    Source::GyroRateRandomWalk,
];

/// Times of the closed-form comparisons (s).
pub const CLOSED_FORM_TIMES: [f64; 4] = [2.0, 5.0, 10.0, 20.0];

/// Runs per closed-form comparison (the study's 1000).
pub const CLOSED_FORM_RUNS: u64 = 1000;

/// The closed-form check of one source as the pass test runs it, on `cfg` (the model, or a
/// deliberately mis-scaled one) with the prediction from `p`: same α, runs and times.
pub fn closed_form_check(
    p: &Parameters,
    cfg: &std::sync::Arc<inscoast::ModelConfig>,
    source: Source,
    label: &str,
) -> Verdict {
    let alpha = closed_form_alpha(CLOSED_FORM_SOURCES.len());
    let n = closed_form_comparisons(p, source, &CLOSED_FORM_TIMES);
    closed_form_variance_of(
        p,
        cfg,
        source,
        label,
        CLOSED_FORM_RUNS,
        &CLOSED_FORM_TIMES,
        alpha,
        n,
    )
}

/// Allan checks: α share of each (ALPHA_NOISE_MODEL / 10), independent series and samples.
pub const ALLAN_ALPHA: f64 = crate::ALPHA_NOISE_MODEL / 10.0;
pub const ALLAN_REPLICATES: u64 = 32;
pub const ALLAN_SAMPLES: usize = 200_000;

/// Closed-form-variance family: the α one call of [`closed_form_variance`] spends when the
/// family is split over `parts` calls.
pub fn closed_form_alpha(parts: usize) -> f64 {
    ALPHA_CLOSED_FORM / parts as f64
}

/// Parameters for the per-source Monte Carlo checks: the study's values, plus magnitudes for
/// the sources the study does not have (turn-on bias, rate random walk), chosen to be of the
/// same order as the study's Table 2 terms.
pub fn per_source_parameters() -> Parameters {
    Parameters {
        accel_turnon_sigma_g: 1e-3,
        gyro_turnon_sigma_dps: 0.01,
        accel_rrw_g_per_rts: 1e-3,
        gyro_rrw_dps_per_rts: 0.01,
        ..Parameters::default()
    }
}

/// Sources whose vertical error must stay two orders below the horizontal: tilt and gyro.
pub const TILT_AND_GYRO: [Source; 5] = [
    Source::InitAttitude,
    Source::GyroGaussMarkov,
    Source::GyroWhite,
    Source::GyroTurnOn,
    Source::GyroRateRandomWalk,
];

/// Vertical vs horizontal: for one tilt or gyro source alone, the vertical RMS at 5, 10 and
/// 15 s is at least 100× below the horizontal RMS (the study's geometric argument: a tilt δθ
/// acts across the 1 g specific force, giving g δθ horizontally and only g δθ²/2
/// vertically, so the ratio is ≈ 2/δθ and falls as the tilt grows). At 20 s the ratio is
/// reported, not asserted: with the calibrated gyro Gauss–Markov τ = 5.5 s it is ≈ 106, so
/// close to 100 that a fresh seed would fall below it about one time in ten — no honest α
/// can be stated there, and the study's "far below" is at its edge for that source.
///
/// α: the point ratio is asserted. Its sampling spread is estimated from the runs' own
/// fourth moments (delta method on ½ log(ms_h/ms_v), with the two standard errors added, which
/// bounds any correlation between them); the probability that a fresh seed puts the ratio
/// below 100 is then Φ(−ln(ratio/100)/se), which the verdict reports and requires to be below
/// `alpha` — so the α claim is itself checked, not assumed.
pub fn vertical_below_horizontal(
    p: &Parameters,
    source: Source,
    defect: Defect,
    runs: u64,
    alpha: f64,
) -> Verdict {
    let mut v = Verdict::new(format!(
        "{} alone: vertical ≥ 100× below horizontal (defect {defect:?})",
        source.name()
    ));
    let cfg = config_with(p, &[source], Terms::default(), defect);
    let times = [5.0, 10.0, 15.0, 20.0];
    let asserted = 3;
    let s = mc::monte_carlo(&cfg, 0, runs, &times);
    let normal = statrs::distribution::Normal::standard();
    for (k, t) in times.iter().enumerate() {
        let (h, z) = (s.horizontal_rms(k), s.vertical_rms(k));
        let ratio = h / z;
        let rel_se = |xs: Vec<f64>| {
            let m = inscoast::stats::Moments::of(&xs);
            (m.variance() / xs.len() as f64).sqrt() / m.mean
        };
        let hs: Vec<f64> = s.at[k]
            .iter()
            .map(|e| e.pos_ned_m.x.powi(2) + e.pos_ned_m.y.powi(2))
            .collect();
        let zs: Vec<f64> = s.at[k].iter().map(|e| e.pos_ned_m.z.powi(2)).collect();
        let se = 0.5 * (rel_se(hs) + rel_se(zs));
        let p_fail = statrs::distribution::ContinuousCDF::cdf(&normal, -(ratio / 100.0).ln() / se);
        let what = format!(
            "t = {t:>4} s: horizontal RMS {h:.3e} m, vertical RMS {z:.3e} m, ratio {ratio:.0} \
             (se of ln ratio {se:.3}, fresh-seed failure ≈ {p_fail:.1e} < α = {alpha:.1e})"
        );
        if k < asserted {
            v.check(ratio >= 100.0 && p_fail < alpha, what);
        } else {
            v.note(format!("{what} — reported only"));
        }
    }
    v
}
