//! The detectors. Each takes the parameters (and, where it matters, a seeded defect), runs
//! the model and returns a [`Verdict`]; the pass tests and the mutation tests call the same
//! functions, so a detector shown to trip is the detector that passes the model.

use crate::laws::{self, Site};
use crate::linear::{Case, LinearModel};
use crate::mc::{self, config_with, record, samples_at};
use crate::{ALPHA_CLOSED_FORM, ALPHA_GROWTH, Verdict};
use inscoast::Truth;
use inscoast::earth::{G0_MPS2, OMEGA_IE_RPS, Terms};
use inscoast::mutation::Defect;
use inscoast::stats::{chi2_sf, fit_line};
use inscoast::{NavErrors, Parameters, Run, Source};
use nalgebra::Vector3;

/// Two-sided p-value of a χ²(df) statistic.
pub fn chi2_two_sided_p(stat: f64, df: f64) -> f64 {
    let upper = chi2_sf(stat, df);
    (2.0 * upper.min(1.0 - upper)).min(1.0)
}

fn unit(i: usize, v: f64) -> Vector3<f64> {
    let mut x = Vector3::zeros();
    x[i] = v;
    x
}

/// Parameters carrying `case`'s constant biases as the table's deterministic biases.
fn with_biases(p: &Parameters, case: &Case) -> Parameters {
    let mut q = p.clone();
    q.accel_bias_x_g = case.accel_bias_mps2.x / G0_MPS2;
    q.accel_bias_y_g = case.accel_bias_mps2.y / G0_MPS2;
    q.accel_bias_z_g = case.accel_bias_mps2.z / G0_MPS2;
    q.gyro_bias_x_dps = case.gyro_bias_rps.x.to_degrees();
    q.gyro_bias_y_dps = case.gyro_bias_rps.y.to_degrees();
    q.gyro_bias_z_dps = case.gyro_bias_rps.z.to_degrees();
    q
}

/// Runs the nonlinear model for one deterministic case and returns its position errors.
fn run_case(
    p: &Parameters,
    case: &Case,
    terms: Terms,
    defect: Defect,
    times: &[f64],
) -> Vec<Vector3<f64>> {
    let q = with_biases(p, case);
    let cfg = config_with(
        &q,
        &[Source::AccelConstBias, Source::GyroConstBias],
        terms,
        defect,
    );
    // The table stores biases in deg/s and g; what the model applies is the round trip.
    let mut run = Run::with_initial_errors(
        cfg.clone(),
        0,
        case.d_pos_ned_m,
        case.d_vel_ned_mps,
        case.d_att_rpy_rad,
    );
    record(&mut run, &cfg, times)
        .iter()
        .map(|e| e.pos_ned_m)
        .collect()
}

/// One deterministic single-source case with the axis it acts on and PAPER.md's law there.
pub struct LawCase {
    pub name: String,
    pub case: Case,
    pub axis: usize,
    pub law: Box<dyn Fn(f64) -> f64>,
}

/// Every single deterministic source, every axis, both signs, with the short-term law:
/// position δr₀; velocity δv₀ t; accelerometer bias ½ b t²; tilt ½ g δθ t² (roll → east,
/// pitch → −north); gyro bias g b t³/6 (x → east, y → −north). Yaw has no PAPER.md law; its
/// first effect is the Earth-rate coupling ψ̇_E = Ω cos L ψ_D, giving −g Ω cos L ψ t³/6
/// (yaw error) and −g Ω cos L b t⁴/24 (z gyro bias) on north.
pub fn short_term_cases(p: &Parameters, scale: f64) -> Vec<LawCase> {
    let site = Site::of(p);
    let g = site.g_mps2;
    let wh = OMEGA_IE_RPS * site.lat_rad.cos();
    let mut out = Vec::new();
    for sign in [1.0, -1.0] {
        let s = sign * scale;
        for i in 0..3 {
            let axis_name = ["N", "E", "D"][i];
            let v = 1.0 * s;
            out.push(LawCase {
                name: format!("initial position {axis_name} {v:+} m"),
                case: Case {
                    d_pos_ned_m: unit(i, v),
                    ..Case::default()
                },
                axis: i,
                law: Box::new(move |_| v),
            });
            let v = 0.1 * s;
            out.push(LawCase {
                name: format!("initial velocity {axis_name} {v:+} m/s"),
                case: Case {
                    d_vel_ned_mps: unit(i, v),
                    ..Case::default()
                },
                axis: i,
                law: Box::new(move |t| v * t),
            });
            let b = 1e-3 * G0_MPS2 * s;
            out.push(LawCase {
                name: format!("accelerometer bias {} {:+} mg", ["x", "y", "z"][i], 1.0 * s),
                case: Case {
                    accel_bias_mps2: unit(i, b),
                    ..Case::default()
                },
                axis: i,
                law: Box::new(move |t| 0.5 * b * t * t),
            });
        }
        let th = 1e-3 * s;
        out.push(LawCase {
            name: format!("initial roll {th:+} rad"),
            case: Case {
                d_att_rpy_rad: unit(0, th),
                ..Case::default()
            },
            axis: 1,
            law: Box::new(move |t| 0.5 * g * th * t * t),
        });
        out.push(LawCase {
            name: format!("initial pitch {th:+} rad"),
            case: Case {
                d_att_rpy_rad: unit(1, th),
                ..Case::default()
            },
            axis: 0,
            law: Box::new(move |t| -0.5 * g * th * t * t),
        });
        let yaw = 1e-3 * s;
        out.push(LawCase {
            name: format!("initial yaw {yaw:+} rad"),
            case: Case {
                d_att_rpy_rad: unit(2, yaw),
                ..Case::default()
            },
            axis: 0,
            law: Box::new(move |t| -g * wh * yaw * t.powi(3) / 6.0),
        });
        let bg = 0.002f64.to_radians() * s;
        out.push(LawCase {
            name: format!("gyro bias x {:+} deg/s", 0.002 * s),
            case: Case {
                gyro_bias_rps: unit(0, bg),
                ..Case::default()
            },
            axis: 1,
            law: Box::new(move |t| g * bg * t.powi(3) / 6.0),
        });
        out.push(LawCase {
            name: format!("gyro bias y {:+} deg/s", 0.002 * s),
            case: Case {
                gyro_bias_rps: unit(1, bg),
                ..Case::default()
            },
            axis: 0,
            law: Box::new(move |t| -g * bg * t.powi(3) / 6.0),
        });
        let bz = 0.005f64.to_radians() * s;
        out.push(LawCase {
            name: format!("gyro bias z {:+} deg/s", 0.005 * s),
            case: Case {
                gyro_bias_rps: unit(2, bz),
                ..Case::default()
            },
            axis: 0,
            law: Box::new(move |t| -g * wh * bz * t.powi(4) / 24.0),
        });
    }
    out
}

/// Latitude/longitude are stored in radians: one ulp of 0.84 rad is 7e-10 m on the ground,
/// and the attitude update's last bit adds a similar drift. Position errors are compared to
/// 1e-3 only where they exceed this floor, i.e. 10⁴ × the resolution.
pub const POSITION_FLOOR_M: f64 = 1e-5;

/// Deterministic exactness over 0–20 s: with one deterministic source the nonlinear model
/// matches PAPER.md's short-term law on the affected axis within 0.1 %, and the whole error
/// vector matches the linear error model (which adds the Earth-rate cross-couplings) within
/// 0.1 %, at every half second where the error exceeds [`POSITION_FLOOR_M`]. Every axis,
/// both signs. No α: a deterministic comparison.
pub fn short_term_exactness(p: &Parameters, defect: Defect) -> Verdict {
    let mut v = Verdict::new(format!(
        "short-term closed forms, 0–20 s, 0.1 % (defect {defect:?})"
    ));
    let times: Vec<f64> = (1..=40).map(|k| k as f64 * 0.5).collect();
    let lm = LinearModel::new(p);
    for c in short_term_cases(p, 1.0) {
        let got = run_case(p, &c.case, Terms::default(), defect, &times);
        let lin = lm.position_errors(&c.case, &times);
        let (mut worst_law, mut worst_vec) = (0.0f64, 0.0f64);
        let mut ok = true;
        for ((e, l), &t) in got.iter().zip(&lin).zip(&times) {
            let law = (c.law)(t);
            if law.abs() >= POSITION_FLOOR_M {
                let r = (e[c.axis] - law).abs() / law.abs();
                worst_law = worst_law.max(r);
                ok &= r <= 1e-3;
            }
            if l.norm() >= POSITION_FLOOR_M {
                let d = (e - l).norm();
                worst_vec = worst_vec.max(d / l.norm());
                ok &= d <= 1e-3 * l.norm();
            }
        }
        let last = got.last().expect("times");
        v.check(
            ok,
            format!(
                "{}: law worst {worst_law:.1e}, vector worst {worst_vec:.1e} (20 s: {:.4e} {:.4e} {:.4e} m)",
                c.name, last.x, last.y, last.z
            ),
        );
    }
    v
}

/// PAPER.md's single-axis Schuler form of one case on the axis it acts on.
/// A closed form of time on one axis.
type AxisLaw = (usize, Box<dyn Fn(f64) -> f64>);

fn schuler_law(site: &Site, c: &Case) -> Option<AxisLaw> {
    let g = site.g_mps2;
    // (b_a + g δθ)(1 − cos ω t)/ω², δv₀ sin(ω t)/ω, R b_g (t − sin(ω t)/ω), δr₀.
    let w = |axis: usize| site.schuler_rps(axis);
    if c.d_pos_ned_m.x != 0.0 || c.d_pos_ned_m.y != 0.0 {
        let axis = if c.d_pos_ned_m.x != 0.0 { 0 } else { 1 };
        let r0 = c.d_pos_ned_m[axis];
        return Some((axis, Box::new(move |_| r0)));
    }
    if c.d_vel_ned_mps.x != 0.0 || c.d_vel_ned_mps.y != 0.0 {
        let axis = if c.d_vel_ned_mps.x != 0.0 { 0 } else { 1 };
        let (v0, om) = (c.d_vel_ned_mps[axis], w(axis));
        return Some((axis, Box::new(move |t| v0 * (om * t).sin() / om)));
    }
    // Specific-force error on the axis: accelerometer bias, or g × tilt (roll → +E, pitch → −N).
    let force = [
        c.accel_bias_mps2.x - g * c.d_att_rpy_rad.y,
        c.accel_bias_mps2.y + g * c.d_att_rpy_rad.x,
    ];
    if let Some(axis) = (0..2).find(|&a| force[a] != 0.0) {
        let (b, om) = (force[axis], w(axis));
        return Some((
            axis,
            Box::new(move |t| b * (1.0 - (om * t).cos()) / (om * om)),
        ));
    }
    // Gyro bias x → east, y → −north: R b (t − sin ω t / ω) with R = g/ω².
    let rate = [-c.gyro_bias_rps.y, c.gyro_bias_rps.x];
    if let Some(axis) = (0..2).find(|&a| rate[a] != 0.0) {
        let (b, om) = (rate[axis], w(axis));
        return Some((
            axis,
            Box::new(move |t| g / (om * om) * b * (t - (om * t).sin() / om)),
        ));
    }
    None
}

/// Cases for the one-hour checks: small enough that second-order terms stay below 1e-3 of
/// the first-order error over an hour, large enough that rounding (~1e-4 m per hour from
/// the attitude update's last bit) stays below 1e-4 of it.
pub fn one_hour_cases() -> Vec<(String, Case)> {
    let mut out = Vec::new();
    for sign in [1.0, -1.0] {
        for i in 0..3 {
            let n = ["N", "E", "D"][i];
            let x = ["x", "y", "z"][i];
            let a = ["roll", "pitch", "yaw"][i];
            out.push((
                format!("initial position {n} {:+} m", 10.0 * sign),
                Case {
                    d_pos_ned_m: unit(i, 10.0 * sign),
                    ..Case::default()
                },
            ));
            out.push((
                format!("initial velocity {n} {:+} m/s", 0.01 * sign),
                Case {
                    d_vel_ned_mps: unit(i, 0.01 * sign),
                    ..Case::default()
                },
            ));
            out.push((
                format!("initial {a} {:+} rad", 1e-4 * sign),
                Case {
                    d_att_rpy_rad: unit(i, 1e-4 * sign),
                    ..Case::default()
                },
            ));
            out.push((
                format!("accelerometer bias {x} {:+} g", 1e-5 * sign),
                Case {
                    accel_bias_mps2: unit(i, 1e-5 * G0_MPS2 * sign),
                    ..Case::default()
                },
            ));
            out.push((
                format!("gyro bias {x} {:+} deg/s", 1e-5 * sign),
                Case {
                    gyro_bias_rps: unit(i, 1e-5f64.to_radians() * sign),
                    ..Case::default()
                },
            ));
        }
    }
    out
}

/// The full Schuler form over one hour, within 1 % of the largest predicted error so far
/// (a relative error at each instant is meaningless at the oscillation's zero crossings):
///
/// 1. every single deterministic source, every axis, both signs, at the study's site: the
///    nonlinear model against the linear error model with Schuler, Foucault, Earth-rate and
///    free-air couplings (the complete linear form; PAPER.md's single-axis form is its
///    Ω → 0 limit);
/// 2. that linear model with Ω = 0 reproduces PAPER.md's single-axis form (1e-5), so the
///    reference itself is the paper's;
/// 3. PAPER.md's single-axis form applied directly to the nonlinear model where the Earth
///    rate leaves it exact to first order — the north channel at the equator (Ω ∥ north, so
///    neither Foucault nor Coriolis acts on it): initial velocity N, accelerometer bias x,
///    gyro bias y, initial position E. For every other case the deviation of the single-axis
///    form is reported (it is the Earth-rate coupling, 1–60 % after an hour).
///
/// No α: deterministic.
pub fn one_hour_schuler(p: &Parameters, defect: Defect) -> Verdict {
    let mut v = Verdict::new(format!(
        "full Schuler form over one hour, 1 % (defect {defect:?})"
    ));
    let times: Vec<f64> = (1..=60).map(|k| k as f64 * 60.0).collect();
    let worst_rel = |got: &[Vector3<f64>], pred: &[Vector3<f64>]| {
        let mut max_pred = 0.0f64;
        let mut worst = 0.0f64;
        for (g, q) in got.iter().zip(pred) {
            max_pred = max_pred.max(q.norm());
            worst = worst.max((g - q).norm() / max_pred);
        }
        worst
    };
    // 1: nonlinear vs full linear model at the site.
    let lm = LinearModel::new(p);
    for (name, c) in one_hour_cases() {
        let got = run_case(p, &c, Terms::default(), defect, &times);
        let lin = lm.position_errors(&c, &times);
        let w = worst_rel(&got, &lin);
        let last = got.last().expect("times");
        v.check(
            w <= 1e-2,
            format!(
                "site, {name}: worst {w:.1e} (1 h: {:.3e} {:.3e} {:.3e} m)",
                last.x, last.y, last.z
            ),
        );
    }
    // 2: the reference's Ω → 0 limit is PAPER.md's form (horizontal cases).
    let site = Site::of(p);
    let flat = LinearModel::new(p).without_earth_rate();
    for (name, c) in one_hour_cases() {
        let Some((axis, law)) = schuler_law(&site, &c) else {
            continue;
        };
        let lin = flat.position_errors(&c, &times);
        let pred: Vec<Vector3<f64>> = times.iter().map(|&t| unit(axis, law(t))).collect();
        let horiz: Vec<Vector3<f64>> = lin.iter().map(|x| Vector3::new(x.x, x.y, 0.0)).collect();
        let w = worst_rel(&horiz, &pred);
        // 1e-5, not rounding level: at 1000 m gravity has a 1e-6 g north component through
        // which yaw (driven by the tan L transport term) leaks into the east channel.
        v.check(
            w <= 1e-5,
            format!("reference with Ω = 0 vs PAPER.md single-axis form, {name}: {w:.1e}"),
        );
    }
    // 3: PAPER.md's form on the nonlinear model at the equator, sea level.
    let mut eq = p.clone();
    eq.latitude_deg = 0.0;
    eq.height_m = 0.0;
    let eq_site = Site::of(&eq);
    for (name, c) in one_hour_cases() {
        let Some((axis, law)) = schuler_law(&eq_site, &c) else {
            continue;
        };
        let got = run_case(&eq, &c, Terms::default(), defect, &times);
        let horiz: Vec<Vector3<f64>> = got.iter().map(|x| Vector3::new(x.x, x.y, 0.0)).collect();
        let pred: Vec<Vector3<f64>> = times.iter().map(|&t| unit(axis, law(t))).collect();
        let w = worst_rel(&horiz, &pred);
        let decoupled = (c.d_vel_ned_mps.x != 0.0)
            || (c.accel_bias_mps2.x != 0.0)
            || (c.gyro_bias_rps.y != 0.0)
            || (c.d_pos_ned_m.y != 0.0);
        if decoupled {
            v.check(
                w <= 1e-2,
                format!("equator, PAPER.md single-axis form, {name}: worst {w:.1e}"),
            );
        } else {
            v.note(format!("equator, PAPER.md single-axis form, {name}: deviation {w:.1e} (Earth-rate coupling, not asserted)"));
        }
    }
    v
}

/// The truth mechanization of the coordinated turn against its RK4 kinematic reference, and
/// INS − truth, at `t_s`, with perfect sensors and initial state.
pub struct IntegratorErrors {
    /// INS − truth position error (m): the INS and the truth run the same code.
    pub ins_vs_truth_m: Vector3<f64>,
    /// Truth mechanization − RK4 reference, position (m): the integrator's own error.
    pub truth_vs_reference_m: Vector3<f64>,
}

/// Runs perfect sensors with a perfect initial state to each of `times_s`.
pub fn perfect_sensor_errors(
    p: &Parameters,
    defect: Defect,
    times_s: &[f64],
) -> Vec<IntegratorErrors> {
    let cfg = config_with(p, &[], Terms::default(), defect);
    let mut run = Run::new(cfg.clone(), 0);
    times_s
        .iter()
        .map(|&t| {
            run.step_n(samples_at(&cfg, t) - run.samples_done());
            let truth_vs_reference_m = match run.truth() {
                Truth::Turn { turn, state } => NavErrors::between(state, &turn.state()).pos_ned_m,
                // The stationary truth is exact and not integrated.
                _ => Vector3::zeros(),
            };
            IntegratorErrors {
                ins_vs_truth_m: run.errors().pos_ned_m,
                truth_vs_reference_m,
            }
        })
        .collect()
}

/// Accuracy asserted for the truth mechanization in the 60 m/s, 3 °/s coordinated turn at
/// 100 Hz against the RK4 reference: the 1e-6 m at 20 s (measured 1.3e-7 m with the
/// rotation-compensated mechanization of main ee9b4d1; the earlier trapezoid mechanization
/// gave 3.2e-5 m) and, over one hour, 3e-3 m — measured 2.2e-3 m, of which 2.1e-3 m is
/// vertical: the unstable height channel amplifies the step error, so the 1 mm after
/// an hour is *not* met in the turn (it is met stationary, where the error is exactly 0, and
/// in the turn at 400 Hz: 1.6e-4 m).
pub const TURN_TRUTH_BOUND_20S_M: f64 = 1e-6;
pub const TURN_TRUTH_BOUND_1H_M: f64 = 3e-3;

/// Perfect sensors and perfect initial state: INS − truth within 1e-6 m after 20 s and
/// 1 mm after one hour, stationary and in the turn (in the turn the two mechanizations are
/// the same code, so this is exact unless the INS is given a defect); and the truth
/// mechanization against the turn's RK4 reference within the measured second-order bounds
/// above. No α: deterministic.
pub fn perfect_sensors(p: &Parameters, defect: Defect) -> Verdict {
    let mut v = Verdict::new(format!("perfect sensors stay on truth (defect {defect:?})"));
    for (label, traj) in [("stationary", 0), ("coordinated turn", 1)] {
        let mut q = p.clone();
        q.truth_trajectory = traj;
        let e = perfect_sensor_errors(&q, defect, &[20.0, 3600.0]);
        let (a, b) = (e[0].ins_vs_truth_m.norm(), e[1].ins_vs_truth_m.norm());
        v.check(
            a <= 1e-6,
            format!("{label}: |INS − truth| at 20 s = {a:.2e} m ≤ 1e-6 m"),
        );
        v.check(
            b <= 1e-3,
            format!("{label}: |INS − truth| at 1 h = {b:.2e} m ≤ 1e-3 m"),
        );
        if traj == 1 {
            let (c, d) = (
                e[0].truth_vs_reference_m.norm(),
                e[1].truth_vs_reference_m.norm(),
            );
            v.check(
                c <= TURN_TRUTH_BOUND_20S_M,
                format!("turn: |truth mechanization − RK4 reference| at 20 s = {c:.2e} m ≤ {TURN_TRUTH_BOUND_20S_M:.1e} m"),
            );
            v.check(
                d <= TURN_TRUTH_BOUND_1H_M,
                format!("turn: |truth mechanization − RK4 reference| at 1 h = {d:.2e} m ≤ {TURN_TRUTH_BOUND_1H_M:.1e} m"),
            );
        }
    }
    v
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

// ---------------------------------------------------------------------------------------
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
    use inscoast::stats::{overlapping_allan_variance, students_t_quantile};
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
            ms.iter()
                .map(|&m| overlapping_allan_variance(y, m).expect("long enough"))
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

// ---------------------------------------------------------------------------------------
// Mechanization terms: drop one in the INS only and show the error it leaves.

/// Which Earth-model term is dropped from the INS.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Term {
    Coriolis,
    TransportRate,
    GravityHeightCorrection,
}

impl Term {
    pub fn terms_without(self) -> Terms {
        let mut t = Terms::default();
        match self {
            Term::Coriolis => t.coriolis = false,
            Term::TransportRate => t.transport_rate = false,
            Term::GravityHeightCorrection => t.gravity_height_correction = false,
        }
        t
    }
}

/// First-order position error (N, E, D) at `t_s` of an INS that omits `term`, along the
/// coordinated-turn truth of `p` (stationary if `p.truth_trajectory == 0`), from the size
/// of the term alone: δv̇ = (missing acceleration) + ψ × f, ψ̇ = (missing frame rate),
/// integrated with 1 ms steps. The INS lacking −2ω_ie × v accelerates by +2ω_ie × v;
/// lacking ω_en it accelerates by +ω_en × v and its frame falls behind by ψ̇ = +ω_en; with
/// the ellipsoid gravity it feels Δg = γ(0) − γ(h) more.
pub fn dropped_term_prediction(p: &Parameters, term: Term, t_s: f64) -> (Vector3<f64>, f64) {
    use inscoast::earth::{Local, earth_rate_ned_rps};
    let site = Site::of(p);
    let (speed, rate, h0) = if p.truth_trajectory == 1 {
        (
            p.turn_speed_mps,
            p.turn_rate_dps.to_radians(),
            p.turn_heading_deg.to_radians(),
        )
    } else {
        (0.0, 0.0, 0.0)
    };
    let full = Local::new(site.lat_rad, site.height_m, &Terms::default());
    let ellipsoid = Local::new(
        site.lat_rad,
        site.height_m,
        &Term::GravityHeightCorrection.terms_without(),
    );
    let w_ie = earth_rate_ned_rps(site.lat_rad.sin(), site.lat_rad.cos());
    let vel = |t: f64| {
        let (s, c) = (h0 + rate * t).sin_cos();
        Vector3::new(speed * c, speed * s, 0.0)
    };
    let force = |t: f64| {
        let v = vel(t);
        let (s, c) = (h0 + rate * t).sin_cos();
        let v_dot = Vector3::new(-s, c, 0.0) * (speed * rate);
        v_dot + (2.0 * w_ie + full.transport_rate(&v)).cross(&v) - full.gravity_ned_mps2
    };
    let h = 1e-3;
    let steps = (t_s / h).round() as usize;
    let (mut dr, mut dv, mut psi) = (
        Vector3::zeros(),
        Vector3::<f64>::zeros(),
        Vector3::<f64>::zeros(),
    );
    let mut max_term = 0.0f64;
    for i in 0..steps {
        let t = (i as f64 + 0.5) * h;
        let v = vel(t);
        let (acc, rate_err) = match term {
            Term::Coriolis => (2.0 * w_ie.cross(&v), Vector3::zeros()),
            Term::TransportRate => {
                let w_en = full.transport_rate(&v);
                (w_en.cross(&v), w_en)
            }
            Term::GravityHeightCorrection => (
                ellipsoid.gravity_ned_mps2 - full.gravity_ned_mps2,
                Vector3::zeros(),
            ),
        };
        max_term = max_term.max(acc.norm().max(rate_err.norm() * site.g_mps2));
        let a = acc + psi.cross(&force(t));
        dr += h * (dv + 0.5 * h * a);
        dv += h * a;
        psi += h * rate_err;
    }
    (dr, max_term)
}

/// Dropping `term` from the INS (the truth keeps the full Earth model) leaves an error
/// of the size the term predicts: within 10 % of the first-order prediction at 20 s and
/// larger than 1000× the 1e-6 m the full model keeps (see [`perfect_sensors`]). Coriolis
/// and transport rate need motion: the coordinated turn; the height correction acts at
/// rest at 1000 m. No α: deterministic.
pub fn dropped_term(p: &Parameters, term: Term) -> Verdict {
    let mut q = p.clone();
    q.truth_trajectory = if term == Term::GravityHeightCorrection {
        0
    } else {
        1
    };
    let mut v = Verdict::new(format!("INS without {term:?}"));
    let t = 20.0;
    let cfg = config_with(&q, &[], term.terms_without(), Defect::None);
    let mut run = Run::new(cfg.clone(), 0);
    run.step_n(samples_at(&cfg, t));
    let got = run.errors().pos_ned_m;
    let (pred, size) = dropped_term_prediction(&q, term, t);
    v.note(format!(
        "term size {size:.3e} m/s² (½·size·t² = {:.3e} m at {t} s); predicted error {:.4e} {:.4e} {:.4e} m, measured {:.4e} {:.4e} {:.4e} m",
        0.5 * size * t * t, pred.x, pred.y, pred.z, got.x, got.y, got.z
    ));
    let rel = (got - pred).norm() / pred.norm();
    v.check(
        rel <= 0.1,
        format!(
            "measured within 10 % of the first-order prediction: {:.2} %",
            100.0 * rel
        ),
    );
    v.check(
        got.norm() >= 1e-3,
        format!(
            "|error| = {:.3e} m ≥ 1e-3 m = 1000 × the full model's bound",
            got.norm()
        ),
    );
    v
}
