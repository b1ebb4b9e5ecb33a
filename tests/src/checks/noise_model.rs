//! The IMU noise model: Allan deviation and autocorrelation of the simulated sensor errors
//! against their exact values.

use crate::Verdict;
use crate::laws;
use crate::mc::config_with;
use inscoast::earth::Terms;
use inscoast::mutation::Defect;
use inscoast::{Parameters, Source};
use nalgebra::Vector3;

// IMU noise model: Allan deviation and autocorrelation of the simulated sensor errors.

/// One sensor-error time series of one axis: the corrupted minus the perfect sample (the
/// perfect sample is zero, and scale factor and misalignment are off, so corrupt(0) is the
/// error itself), from the library's own error model and streams.
pub fn sensor_error_series(
    cfg: &inscoast::ModelConfig,
    sensor: laws::Sensor,
    run_index: u64,
    n: usize,
) -> (Vec<f64>, Vec<f64>) {
    use inscoast::ImuErrors;
    use inscoast::mechanization::ImuSample;
    use inscoast::rng::Streams;
    let mut streams = Streams::new(cfg.seed, run_index);
    let mut imu = ImuErrors::new(cfg, &mut streams);
    let zero = ImuSample {
        f_b_mps2: Vector3::zeros(),
        w_ib_b_rps: Vector3::zeros(),
    };
    let mut total = Vec::with_capacity(n);
    let mut gm = Vec::with_capacity(n);
    for _ in 0..n {
        let triad = match sensor {
            laws::Sensor::Gyro => &imu.gyro,
            laws::Sensor::Accel => &imu.accel,
        };
        // The Gauss–Markov value that this sample carries (the state before the update).
        gm.push(triad.gauss_markov.x);
        let s = imu.corrupt(&zero, cfg, &mut streams);
        total.push(match sensor {
            laws::Sensor::Gyro => s.w_ib_b_rps.x,
            laws::Sensor::Accel => s.f_b_mps2.x,
        });
    }
    (total, gm)
}

/// Exact Allan variance at a cluster of m samples of the model's discrete error sequence
/// (white σ² per sample, Gauss–Markov AR(1) with φ = e^(−dt/τ) started in steady state,
/// random walk with step variance s²), from the autocovariance: for a stationary part
/// AVAR = Var(ȳ) − Cov(ȳ₁, ȳ₂); for the random walk (2m² + 1)/(6m) s².
pub fn exact_allan_variance(
    noise: &laws::Noise,
    white: bool,
    gm: bool,
    rrw: bool,
    m: usize,
) -> f64 {
    let mf = m as f64;
    let mut a = 0.0;
    if white {
        a += noise.white_per_sample.powi(2) / mf;
    }
    if gm {
        let phi = (-noise.dt_s / noise.gm_tau_s).exp();
        let var = noise.gm_steady.powi(2);
        // Var(ȳ) = (1/m²) Σ_{|k|<m} (m − |k|) φ^|k| σ²; Cov = (1/m²) Σ_{k=1}^{2m−1} (m − |k − m|) φ^k σ².
        let mut v = mf;
        let mut c = 0.0;
        let mut pk = 1.0;
        for k in 1..(2 * m) {
            pk *= phi;
            if k < m {
                v += 2.0 * (mf - k as f64) * pk;
            }
            c += (mf - (k as f64 - mf).abs()) * pk;
        }
        a += var * (v - c) / (mf * mf);
    }
    if rrw {
        let s2 = noise.rrw_density.powi(2) * noise.dt_s;
        a += s2 * (2.0 * mf * mf + 1.0) / (6.0 * mf);
    }
    a
}

/// Overlapping Allan deviation of the simulated errors of one sensor against the exact
/// curve, from `replicates` independent series (run indices) of `n` samples each: at every
/// cluster size the replicates' mean AVAR (an unbiased estimator) is t-tested against the
/// exact value; and the shape — slope −½ for white noise, +½ for rate random walk, the
/// Gauss–Markov hump near 1.89 τ — is checked on the measured curve. `alpha` is spread over
/// every comparison made.
pub fn allan_deviation(
    p: &Parameters,
    sensor: laws::Sensor,
    sources: &[Source],
    defect: Defect,
    replicates: u64,
    n: usize,
    alpha: f64,
) -> Verdict {
    use inscoast::stats::{overlapping_allan_variances, students_t_quantile};
    use rayon::prelude::*;
    let names: Vec<&str> = sources.iter().map(|s| s.name()).collect();
    let mut v = Verdict::new(format!(
        "Allan deviation of {} ({sensor:?}, defect {defect:?})",
        names.join(" + ")
    ));
    let cfg = config_with(p, sources, Terms::default(), defect);
    let noise = laws::Noise::of(p, sensor);
    let has = |s: Source| sources.contains(&s);
    let (white, gm, rrw) = match sensor {
        laws::Sensor::Gyro => (
            has(Source::GyroWhite),
            has(Source::GyroGaussMarkov),
            has(Source::GyroRateRandomWalk),
        ),
        laws::Sensor::Accel => (
            has(Source::AccelWhite),
            has(Source::AccelGaussMarkov),
            has(Source::AccelRateRandomWalk),
        ),
    };
    // Cluster sizes: a log grid up to n/50 (so each estimate has ≥ ~30 degrees of freedom
    // and the replicate mean is close to normal), plus a fine grid around the Gauss–Markov τ.
    let mut ms: Vec<usize> = (0..=40)
        .map(|i| (10f64.powf(i as f64 * 0.1)).round() as usize)
        .collect();
    if gm {
        let tau_m = noise.gm_tau_s / noise.dt_s;
        ms.extend((0..=24).map(|i| (tau_m * 0.3 * 10f64.powf(i as f64 * 0.05)).round() as usize));
    }
    ms.retain(|&m| m >= 1 && m <= n / 50);
    ms.sort_unstable();
    ms.dedup();
    let series: Vec<Vec<f64>> = (0..replicates)
        .into_par_iter()
        .map(|r| sensor_error_series(&cfg, sensor, r, n).0)
        .collect();
    let est: Vec<Vec<f64>> = series
        .par_iter()
        .map(|y| {
            overlapping_allan_variances(y, &ms)
                .into_iter()
                .map(|a| a.expect("long enough"))
                .collect()
        })
        .collect();
    let k = replicates as f64;
    let comparisons = ms.len() + 2;
    let a = alpha / comparisons as f64;
    let tq = students_t_quantile(1.0 - a / 2.0, k - 1.0);
    let mut mean_curve = Vec::with_capacity(ms.len());
    let mut within = 0usize;
    for (j, &m) in ms.iter().enumerate() {
        let xs: Vec<f64> = est.iter().map(|e| e[j]).collect();
        let mo = inscoast::stats::Moments::of(&xs);
        let exact = exact_allan_variance(&noise, white, gm, rrw, m);
        let t = (mo.mean - exact) / (mo.std_dev() / k.sqrt());
        mean_curve.push(mo.mean);
        let ok = t.abs() <= tq;
        within += usize::from(ok);
        if !ok || j % 8 == 0 {
            v.check(
                ok,
                format!(
                    "τ = {:>8.3} s: ADEV {:.4e} vs exact {:.4e} (t = {t:+.2}, |t| ≤ {tq:.2})",
                    m as f64 * noise.dt_s,
                    mo.mean.sqrt(),
                    exact.sqrt()
                ),
            );
        }
    }
    v.check(
        within == ms.len(),
        format!(
            "{within} of {} cluster times agree with the exact curve (α per comparison {a:.1e})",
            ms.len()
        ),
    );
    let slope = |m1: usize, m2: usize| -> Option<(f64, f64)> {
        let i1 = ms.iter().position(|&m| m == m1)?;
        let i2 = ms.iter().position(|&m| m == m2)?;
        // Per-replicate slope of log ADEV, then the t interval of their mean.
        let ss: Vec<f64> = est
            .iter()
            .map(|e| 0.5 * (e[i2] / e[i1]).ln() / ((m2 as f64) / (m1 as f64)).ln())
            .collect();
        let mo = inscoast::stats::Moments::of(&ss);
        Some((mo.mean, mo.std_dev() / k.sqrt()))
    };
    // A shape check whose cluster sizes fell off the grid fails rather than vanishing.
    if white && !gm && !rrw {
        let (s, se) = slope(1, 100).unwrap_or((f64::NAN, f64::NAN));
        v.check(
            (s + 0.5).abs() <= tq * se,
            format!("white: slope of log ADEV over τ = dt..100 dt {s:.4} ± {se:.4}, ∋ −½"),
        );
    }
    if rrw && !white && !gm {
        // Exact slope of (2m²+1)/(6m) between 100 and 1000 is ½ up to 5e-5.
        let (s, se) = slope(100, 1000).unwrap_or((f64::NAN, f64::NAN));
        v.check(
            (s - 0.5).abs() <= tq * se + 1e-4,
            format!("rate random walk: slope over τ = 100 dt..1000 dt {s:.4} ± {se:.4}, ∋ +½"),
        );
    }
    if gm && !white && !rrw {
        let (imax, _) = mean_curve
            .iter()
            .enumerate()
            .fold((0, 0.0), |b, (i, &x)| if x > b.1 { (i, x) } else { b });
        let t_peak = ms[imax] as f64 * noise.dt_s;
        let tau = noise.gm_tau_s;
        v.check(
            t_peak >= tau && t_peak <= 3.0 * tau,
            format!("Gauss–Markov hump at τ_A = {t_peak:.3} s = {:.2} τ (exact 1.89 τ; required within [τ, 3τ])", t_peak / tau),
        );
    }
    v
}

/// Sample autocorrelation of the Gauss–Markov bias at lag τ (rounded to whole samples):
/// e^(−1) (exactly φ^lag) within its standard error, estimated from `replicates` independent
/// series of `n` samples started in steady state; two-sided t test at `alpha`. The
/// autocorrelation is taken about the known mean 0, which avoids the O(τ/T) bias of the
/// sample mean.
pub fn gm_autocorrelation(
    p: &Parameters,
    sensor: laws::Sensor,
    defect: Defect,
    replicates: u64,
    n: usize,
    alpha: f64,
) -> Verdict {
    use inscoast::stats::{autocorrelation_about, students_t_quantile};
    use rayon::prelude::*;
    let mut q = p.clone();
    q.gm_start_steady = true;
    let source = match sensor {
        laws::Sensor::Gyro => Source::GyroGaussMarkov,
        laws::Sensor::Accel => Source::AccelGaussMarkov,
    };
    let cfg = config_with(&q, &[source], Terms::default(), defect);
    let noise = laws::Noise::of(&q, sensor);
    let lag = (noise.gm_tau_s / noise.dt_s).round() as usize;
    let expected = (-(lag as f64) * noise.dt_s / noise.gm_tau_s).exp();
    let rs: Vec<f64> = (0..replicates)
        .into_par_iter()
        .map(|r| {
            autocorrelation_about(&sensor_error_series(&cfg, sensor, r, n).1, lag, 0.0)
                .expect("long series")
        })
        .collect();
    let mo = inscoast::stats::Moments::of(&rs);
    let se = mo.std_dev() / (replicates as f64).sqrt();
    let tq = students_t_quantile(1.0 - alpha / 2.0, replicates as f64 - 1.0);
    let mut v = Verdict::new(format!(
        "{} autocorrelation at lag τ (defect {defect:?})",
        source.name()
    ));
    v.check(
        (mo.mean - expected).abs() <= tq * se,
        format!(
            "r({lag} samples = {:.3} s) = {:.4} ± {se:.4} (se), expected φ^lag = e^(−1) = {expected:.4}; |Δ| ≤ {tq:.2} se (α = {alpha:.1e})",
            lag as f64 * noise.dt_s, mo.mean
        ),
    );
    v
}
