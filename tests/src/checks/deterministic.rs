//! Deterministic detectors with stated tolerances: single-source cases against PAPER.md's
//! short-term laws and the one-hour Schuler solution, and the perfect-sensor integrator
//! error along the built-in truths.

use crate::Verdict;
use crate::laws::Site;
use crate::linear::{Case, LinearModel};
use crate::mc::{config_with, record, samples_at};
use inscoast::Truth;
use inscoast::earth::{G0_MPS2, OMEGA_IE_RPS, Terms};
use inscoast::mutation::Defect;
use inscoast::{NavErrors, Parameters, Run, Source};
use nalgebra::Vector3;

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
