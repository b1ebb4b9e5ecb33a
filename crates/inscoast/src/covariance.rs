//! Covariance companion: the linearised error-state model of the INS, propagated exactly
//! over each step. It predicts the mean and covariance of the navigation errors that the
//! nonlinear Monte Carlo ([`crate::Run`]) produces — per source and in total — and the
//! probability that the horizontal error exceeds an alert limit.
//!
//! # Error state (NED, SI units)
//! `[δr (3), δv (3), ε (3) | sensor blocks]`, with
//! - δr: position error north, east, down (m), exactly as [`crate::run::NavErrors::between`]
//!   defines it (latitude/longitude/height differences times the true radii);
//! - δv: velocity error (m/s);
//! - ε: attitude error, the small rotation with C_ins = (I + [ε×]) C_true, i.e.
//!   q_ins ⊗ q_true⁻¹ ≈ (1, ε/2). The outputs' roll/pitch/yaw errors are the Euler angles of
//!   that error rotation, equal to ε to first order whatever the true attitude;
//! - sensor blocks (three states each, body axes), only those of active sources: gyro and
//!   accelerometer Gauss–Markov bias; gyro and accelerometer random constant (turn-on bias,
//!   plus scale factor and misalignment folded in as the equivalent constant bias for the
//!   initial true angular rate / specific force, plus the deterministic bias as its mean);
//!   gyro and accelerometer rate random walk. White noise needs no state. The study
//!   configuration has 15 states.
//!
//! # Dynamics (derived for this code's mechanization; ω's and radii at the true point)
//! - δṙ_N = δv_N + (v_N δr_D − v_D δr_N)/(R_N+h), δṙ_D = δv_D, and δṙ_E = δv_E plus the
//!   corresponding v-terms (exact first-order derivatives of the lat/lon/height metric);
//! - δv̇ = −[f^n×] ε + C_b^n δf − (2ω_ie + ω_en) × δv − (2δω_ie + δω_en) × v + δg;
//! - ε̇ = −ω_in × ε + C_b^n δω − δω_in,
//!
//! with δω_ie from the latitude error, δω_en from δv and the position error, and δg the
//! gradient of the model's own gravity (vertical: +2g/R δr_D, the unstable height channel).
//! Note that the horizontal "−g/R δr" gravity terms of the ψ-angle formulation do not
//! appear: with ε measured against each mechanization's own local frame, the Schuler loop
//! closes through δω_en in the attitude equation instead (adding both would double ω_s²).
//! The linearisation is of the INS as configured (`cfg.terms`); the truth–INS model
//! mismatch of a reduced [`Terms`] and the seeded defects (verification builds) are deliberately not
//! modelled — the companion is the reference they are detected against. (The noise σ come
//! from `cfg`, so a `DoubledSigma` configuration doubles them here too.)
//!
//! Sensor errors: δω, δf = sum of the bias states + white noise, in body axes, rotated by the
//! true C_b^n. Gauss–Markov ḃ = −b/τ + w with density `gm_density` (τ = ∞: F entry 0, a
//! random walk); white density `white_density` = σ_sample √dt; rate random walk density
//! `rrw_density`.
//!
//! # Discretisation
//! Exact for a constant F ([`discretise`]): Φ = e^(F h), Q_d = ∫ e^(F s) Q_c e^(Fᵀ s) ds. For
//! a stationary truth F is constant and (Φ, Q_d) are computed once per step size. For a
//! moving truth F is re-evaluated each step at the step's mid-point (midpoint rule: second
//! order in the step, so the only approximation is F's variation within one IMU sample).
//! The folded scale-factor/misalignment bias is exact for a stationary truth and for the
//! level coordinated turn (constant body specific force and nearly constant body rate);
//! for an external truth whose body-axis rates/forces change it is the value for the
//! initial sample.
//!
//! # Limits of a first-order model
//! Horizontal errors, and the vertical error of position, velocity and accelerometer
//! sources, are first order and agree with the nonlinear model. The vertical error of
//! tilt-type sources (initial attitude, every gyro error) is not: tilts act across the
//! specific force, so their first-order vertical effect is tiny and the nonlinear model's
//! vertical error is dominated by the second-order term ½ g (ε_N² + ε_E²) of the specific
//! force projection — non-Gaussian, with a positive mean ¼ g t² (σ_roll² + σ_pitch²) for a
//! constant tilt. Measured at 20 s (initial attitude alone, study σ): vertical RMS 2.2 mm
//! here, 14 mm in the Monte Carlo, as the second-order form predicts. Both stay two orders
//! below the horizontal error (the study's geometric argument). A Monte Carlo check of
//! those sources' vertical axis against this companion is therefore expected to fail; check
//! their horizontal axes, and the vertical axis of the other sources.
//!
//! The white sampling noise of the Monte Carlo is held over each sample; its continuous
//! equivalent here differs in the position variance by O((dt/t)²) and the discrete
//! Gauss–Markov by O((dt/τ)²) — below 1e-3 for the study's numbers.

mod discretise;
mod exceedance;
mod shared;

pub use discretise::discretise;
pub use exceedance::prob_outside_circle;
pub use shared::{MAX_BYTES as SHARED_MAX_BYTES, held_bytes as shared_held_bytes};

use crate::config::{ModelConfig, Trajectory};
use crate::earth::{E2, Local, OMEGA_IE_RPS, Terms};
use crate::mechanization::{ImuSample, NavState};
use crate::source::{Source, SourceSet};
use crate::truth::Truth;
use discretise::symmetrise;
use exceedance::norm_cdf;
use model_description::ValueError;
use nalgebra::{
    DMatrix, DVector, Matrix2, Matrix3, Quaternion, SMatrix, SVector, UnitQuaternion, Vector2,
    Vector3,
};
use serde::{Deserialize, Serialize};

/// Offsets of the navigation sub-vectors.
const R: usize = 0;
const V: usize = 3;
const E: usize = 6;
/// Number of navigation states.
pub const NAV_STATES: usize = 9;

/// Which three-state sensor blocks follow the navigation states.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
struct Blocks {
    gyro_gm: bool,
    accel_gm: bool,
    gyro_const: bool,
    accel_const: bool,
    gyro_rrw: bool,
    accel_rrw: bool,
}

/// Offsets of the present sensor blocks, and the state dimension.
#[derive(Debug, Clone, Copy)]
struct Offsets {
    gyro_gm: Option<usize>,
    accel_gm: Option<usize>,
    gyro_const: Option<usize>,
    accel_const: Option<usize>,
    gyro_rrw: Option<usize>,
    accel_rrw: Option<usize>,
    n: usize,
}

impl Blocks {
    fn offsets(&self) -> Offsets {
        let mut n = NAV_STATES;
        let mut next = |on: bool| {
            on.then(|| {
                n += 3;
                n - 3
            })
        };
        let gyro_gm = next(self.gyro_gm);
        let accel_gm = next(self.accel_gm);
        let gyro_const = next(self.gyro_const);
        let accel_const = next(self.accel_const);
        let gyro_rrw = next(self.gyro_rrw);
        let accel_rrw = next(self.accel_rrw);
        Offsets {
            gyro_gm,
            accel_gm,
            gyro_const,
            accel_const,
            gyro_rrw,
            accel_rrw,
            n,
        }
    }
}

/// The model constants the companion needs after construction (SI units).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct Model {
    dt_s: f64,
    terms: Terms,
    blocks: Blocks,
    gyro_tau_s: f64,
    accel_tau_s: f64,
    /// Squared densities of the continuous white drives (0 where the source is excluded).
    gyro_white_q2: f64,
    accel_white_q2: f64,
    gyro_gm_q2: f64,
    accel_gm_q2: f64,
    gyro_rrw_q2: f64,
    accel_rrw_q2: f64,
    /// Initial-value variances (Table 1), 0 where the source is excluded.
    init_pos_var_m2: Vector3<f64>,
    init_vel_var_m2ps2: Vector3<f64>,
    /// Roll, pitch, yaw variances (rad²): errors of the Euler angles, mapped to ε.
    init_att_var_rad2: Vector3<f64>,
}

/// A point of the true trajectory: state and true specific force in NED (m/s²), what the
/// error dynamics F are evaluated at.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TruthPoint {
    /// The true navigation state.
    pub state: NavState,
    /// The true specific force, NED (m/s²).
    pub f_n_mps2: Vector3<f64>,
}

impl TruthPoint {
    /// The bits F depends on: position, velocity, attitude, specific force.
    fn bits(&self) -> [u64; 13] {
        let s = &self.state;
        let q = s.q_nb.coords;
        let v = s.vel_ned_mps;
        let f = self.f_n_mps2;
        [
            s.lat_rad, s.lon_rad, s.height_m, v.x, v.y, v.z, q.x, q.y, q.z, q.w, f.x, f.y, f.z,
        ]
        .map(f64::to_bits)
    }
}

/// What a memoised companion operation does.
#[derive(Clone, Copy)]
enum Op {
    /// One exact step, F held at the first truth point, ending at the second.
    Held = 1,
    /// A step with F held at the point, then the navigation states reset there.
    Reinitialise = 2,
}

fn step_key(op: Op, h_s: f64, a: &TruthPoint, b: &TruthPoint) -> shared::StepKey {
    let mut k = [0u64; 28];
    k[0] = op as u64;
    k[1] = h_s.to_bits();
    k[2..15].copy_from_slice(&a.bits());
    k[15..28].copy_from_slice(&b.bits());
    k
}

/// What a saved companion consists of.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Persistent {
    model: Model,
    time_s: f64,
    p: DMatrix<f64>,
    mean: DVector<f64>,
    /// The true point at `time_s` (mid-point rule, re-initialisation attitude).
    last: TruthPoint,
}

/// Discretisations and work space; recomputed deterministically, so never saved.
#[derive(Debug, Clone, Default)]
struct Cache {
    key: Option<(u64, TruthPoint)>,
    phi: DMatrix<f64>,
    phi_t: DMatrix<f64>,
    qd: DMatrix<f64>,
    /// (Φ, Q_d) for 2^k IMU periods at `levels_key`, for long time-invariant advances.
    levels_key: Option<TruthPoint>,
    levels: Vec<(DMatrix<f64>, DMatrix<f64>)>,
    work: DMatrix<f64>,
    vwork: DVector<f64>,
    /// The name of this state in the process-wide memo, when it is shared.
    lineage: Option<shared::Lineage>,
    /// Memoisable steps this companion computed itself rather than took from the memo.
    computed: u64,
}

impl Persistent {
    /// Every bit the state's future depends on (the starting state's name in the memo).
    fn bits(&self) -> Vec<u64> {
        let m = &self.model;
        let b = m.blocks;
        let t = m.terms;
        let flags = [
            b.gyro_gm,
            b.accel_gm,
            b.gyro_const,
            b.accel_const,
            b.gyro_rrw,
            b.accel_rrw,
            t.coriolis,
            t.transport_rate,
            t.gravity_height_correction,
        ]
        .iter()
        .enumerate()
        .fold(0u64, |acc, (i, &on)| acc | (u64::from(on) << i));
        let mut out = vec![flags];
        out.extend(
            [
                m.dt_s,
                m.gyro_tau_s,
                m.accel_tau_s,
                m.gyro_white_q2,
                m.accel_white_q2,
                m.gyro_gm_q2,
                m.accel_gm_q2,
                m.gyro_rrw_q2,
                m.accel_rrw_q2,
                self.time_s,
            ]
            .iter()
            .chain(m.init_pos_var_m2.iter())
            .chain(m.init_vel_var_m2ps2.iter())
            .chain(m.init_att_var_rad2.iter())
            .chain(self.p.iter())
            .chain(self.mean.iter())
            .map(|x| x.to_bits()),
        );
        out.extend(self.last.bits());
        out
    }
}

/// The longest coast (s) the companion is asked to cover: 24 h.
///
/// The vertical channel is unstable (e-folding time √(R/2g) ≈ 570 s), so the linearised
/// variance grows like e^(t/285 s) and overflows an f64 after about 55 h, after which σ and
/// the exceedance probability would be inf/NaN. Up to 24 h it stays finite for every
/// parameter set the table accepts (tested at the table's bounds). The linear model has
/// long stopped describing the real error by then (its vertical σ passes the Earth's
/// radius after about 2.5 h): the limit is one of the representation, not of use.
pub const HORIZON_S: f64 = 86_400.0;

/// Error mean and covariance of one set of sources, propagated along the truth.
///
/// Serialises its state (not its caches); equality compares the state.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(try_from = "Persistent", into = "Persistent")]
pub struct Companion {
    s: Persistent,
    cache: Cache,
}

impl PartialEq for Companion {
    fn eq(&self, other: &Self) -> bool {
        self.s == other.s
    }
}

impl From<Companion> for Persistent {
    fn from(c: Companion) -> Self {
        c.s
    }
}

impl TryFrom<Persistent> for Companion {
    type Error = String;

    /// Refuses a state whose matrices do not fit its layout (a tampered blob must not reach
    /// the matrix code, where a shape mismatch would panic).
    fn try_from(s: Persistent) -> Result<Self, String> {
        let n = s.model.blocks.offsets().n;
        if s.p.shape() != (n, n) || s.mean.len() != n {
            return Err(format!(
                "covariance companion: matrices {:?}/{} do not fit its {n} states",
                s.p.shape(),
                s.mean.len()
            ));
        }
        if !(s.model.dt_s > 0.0 && s.model.dt_s.is_finite() && s.time_s.is_finite()) {
            return Err("covariance companion: step or time not finite and positive".into());
        }
        if s.p.iter().chain(s.mean.iter()).any(|x| !x.is_finite()) {
            return Err("covariance companion: non-finite covariance or mean".into());
        }
        Ok(Self {
            s,
            cache: Cache::default(),
        })
    }
}

/// [v×] as a matrix.
fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

fn set3(m: &mut DMatrix<f64>, r: usize, c: usize, b: &Matrix3<f64>) {
    m.view_mut((r, c), (3, 3)).copy_from(b);
}

fn add_diag3(m: &mut DMatrix<f64>, at: usize, x: f64) {
    for i in at..at + 3 {
        m[(i, i)] += x;
    }
}

/// The true state at t = 0 and the first true IMU sample, as the run sees them.
fn initial_truth(cfg: &ModelConfig) -> (NavState, ImuSample) {
    match Truth::new(cfg) {
        Truth::Stationary { state, sample } | Truth::External { state, sample } => (state, sample),
        Truth::Turn { mut turn, state } => (state, turn.next_sample(cfg.dt_s)),
    }
}

/// Mid-point of two true points (quaternions by normalised linear interpolation).
pub fn midpoint(a: &TruthPoint, b: &TruthPoint) -> TruthPoint {
    if a == b {
        return *a;
    }
    let (qa, mut qb) = (a.state.q_nb.into_inner(), b.state.q_nb.into_inner());
    if qa.coords.dot(&qb.coords) < 0.0 {
        qb = -qb;
    }
    let q: Quaternion<f64> = (qa + qb) * 0.5;
    TruthPoint {
        state: NavState::new(
            0.5 * (a.state.lat_rad + b.state.lat_rad),
            0.5 * (a.state.lon_rad + b.state.lon_rad),
            0.5 * (a.state.height_m + b.state.height_m),
            0.5 * (a.state.vel_ned_mps + b.state.vel_ned_mps),
            UnitQuaternion::from_quaternion(q),
        ),
        f_n_mps2: 0.5 * (a.f_n_mps2 + b.f_n_mps2),
    }
}

/// Jacobian of ε with respect to (roll, pitch, yaw) errors at attitude `q` (z-y-x):
/// ε = dψ e_z + dθ R_z e_y + dφ R_z R_y e_x.
fn euler_to_epsilon(q: &UnitQuaternion<f64>) -> Matrix3<f64> {
    let (_, pitch, yaw) = q.euler_angles();
    let rz = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw);
    let ry = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), pitch);
    Matrix3::from_columns(&[
        (rz * ry).transform_vector(&Vector3::x()),
        rz.transform_vector(&Vector3::y()),
        Vector3::z(),
    ])
}

/// P ← Φ P Φᵀ + Q_d, x̄ ← Φ x̄.
fn apply(
    p: &mut DMatrix<f64>,
    mean: &mut DVector<f64>,
    phi: &DMatrix<f64>,
    phi_t: &DMatrix<f64>,
    qd: &DMatrix<f64>,
    work: &mut DMatrix<f64>,
    vwork: &mut DVector<f64>,
) {
    let n = p.nrows();
    if work.shape() != (n, n) {
        *work = DMatrix::zeros(n, n);
        *vwork = DVector::zeros(n);
    }
    work.gemm(1.0, phi, p, 0.0);
    p.copy_from(qd);
    p.gemm(1.0, work, phi_t, 1.0);
    symmetrise(p);
    if mean.iter().any(|&x| x != 0.0) {
        vwork.gemv(1.0, phi, mean, 0.0);
        mean.copy_from(vwork);
    }
}

/// Step for central differences in latitude (rad) and height (m): gravity and transport
/// rate are smooth on these scales (height: gravity is quadratic, so exact up to rounding).
const D_LAT_RAD: f64 = 1e-4;
const D_H_M: f64 = 100.0;

impl Companion {
    /// The companion of `cfg` restricted to `sources` (each also has to be active in `cfg`),
    /// at t = 0 with the initial covariance and mean.
    pub fn new(cfg: &ModelConfig, sources: SourceSet) -> Self {
        use Source::*;
        let inc = |s: Source| sources.contains(s) && cfg.active(s);
        let any = |s: &[Source]| s.iter().any(|&x| inc(x));
        let blocks = Blocks {
            gyro_gm: inc(GyroGaussMarkov),
            accel_gm: inc(AccelGaussMarkov),
            gyro_const: any(&[GyroConstBias, GyroTurnOn, GyroScaleFactor, GyroMisalignment]),
            accel_const: any(&[
                AccelConstBias,
                AccelTurnOn,
                AccelScaleFactor,
                AccelMisalignment,
            ]),
            gyro_rrw: inc(GyroRateRandomWalk),
            accel_rrw: inc(AccelRateRandomWalk),
        };
        let sq = |on: bool, x: f64| if on { x * x } else { 0.0 };
        let (g, a) = (&cfg.gyro, &cfg.accel);
        let model = Model {
            dt_s: cfg.dt_s,
            terms: cfg.terms,
            blocks,
            gyro_tau_s: g.gm_tau_s,
            accel_tau_s: a.gm_tau_s,
            gyro_white_q2: sq(inc(GyroWhite), g.white_density),
            accel_white_q2: sq(inc(AccelWhite), a.white_density),
            gyro_gm_q2: sq(blocks.gyro_gm, g.gm_density),
            accel_gm_q2: sq(blocks.accel_gm, a.gm_density),
            gyro_rrw_q2: sq(blocks.gyro_rrw, g.rrw_density),
            accel_rrw_q2: sq(blocks.accel_rrw, a.rrw_density),
            init_pos_var_m2: cfg.init_pos_sigma_m.map(|x| sq(inc(InitPosition), x)),
            init_vel_var_m2ps2: cfg.init_vel_sigma_mps.map(|x| sq(inc(InitVelocity), x)),
            init_att_var_rad2: cfg.init_att_sigma_rad.map(|x| sq(inc(InitAttitude), x)),
        };
        let o = blocks.offsets();
        let (state, sample) = initial_truth(cfg);
        let last = TruthPoint {
            state,
            f_n_mps2: state.q_nb.transform_vector(&sample.f_b_mps2),
        };
        let mut s = Persistent {
            model,
            time_s: 0.0,
            p: DMatrix::zeros(o.n, o.n),
            mean: DVector::zeros(o.n),
            last,
        };
        if cfg.gm_start_steady {
            if let Some(k) = o.gyro_gm {
                add_diag3(&mut s.p, k, g.gm_steady_sigma.powi(2));
            }
            if let Some(k) = o.accel_gm {
                add_diag3(&mut s.p, k, a.gm_steady_sigma.powi(2));
            }
        }
        // Random constants: turn-on bias, and scale factor / misalignment as the bias they
        // make of the true sample u (per axis i: s_i u_i and Σ_{j≠i} m_ij u_j, independent).
        let constants = |p: &mut DMatrix<f64>,
                         mean: &mut DVector<f64>,
                         at: usize,
                         n: &crate::config::SensorNoise,
                         u: &Vector3<f64>,
                         src: [Source; 4]| {
            let [konst, turn_on, scale, misalign] = src;
            for i in 0..3 {
                let mut var = sq(inc(turn_on), n.turn_on_sigma);
                var += sq(inc(scale), n.scale_sigma) * u[i] * u[i];
                var += sq(inc(misalign), n.misalign_sigma) * (u.norm_squared() - u[i] * u[i]);
                p[(at + i, at + i)] = var;
                if inc(konst) {
                    mean[at + i] = n.const_bias[i];
                }
            }
        };
        if let Some(k) = o.gyro_const {
            let src = [GyroConstBias, GyroTurnOn, GyroScaleFactor, GyroMisalignment];
            constants(&mut s.p, &mut s.mean, k, g, &sample.w_ib_b_rps, src);
        }
        if let Some(k) = o.accel_const {
            let src = [
                AccelConstBias,
                AccelTurnOn,
                AccelScaleFactor,
                AccelMisalignment,
            ];
            constants(&mut s.p, &mut s.mean, k, a, &sample.f_b_mps2, src);
        }
        let mut c = Self {
            s,
            cache: Cache::default(),
        };
        c.set_navigation_initial();
        c
    }

    /// Navigation block to its initial covariance (at the current true attitude), its mean
    /// to zero, and its cross terms with the sensor states to zero.
    fn set_navigation_initial(&mut self) {
        let m = self.s.model;
        let p = &mut self.s.p;
        let n = p.nrows();
        for i in 0..NAV_STATES {
            for j in 0..n {
                p[(i, j)] = 0.0;
                p[(j, i)] = 0.0;
            }
            self.s.mean[i] = 0.0;
        }
        set3(p, R, R, &Matrix3::from_diagonal(&m.init_pos_var_m2));
        set3(p, V, V, &Matrix3::from_diagonal(&m.init_vel_var_m2ps2));
        let j = euler_to_epsilon(&self.s.last.state.q_nb);
        set3(
            p,
            E,
            E,
            &(j * Matrix3::from_diagonal(&m.init_att_var_rad2) * j.transpose()),
        );
    }

    /// Number of states carried (9 navigation states plus three per sensor block).
    pub fn state_dimension(&self) -> usize {
        self.s.p.nrows()
    }

    /// The full error covariance (state order in the module header).
    pub fn covariance(&self) -> &DMatrix<f64> {
        &self.s.p
    }

    /// The full error mean (non-zero only through deterministic biases).
    pub fn mean(&self) -> &DVector<f64> {
        &self.s.mean
    }

    /// The continuous-time system matrix F at the true point `tp`.
    fn dynamics(&self, tp: &TruthPoint) -> DMatrix<f64> {
        let m = &self.s.model;
        let o = m.blocks.offsets();
        let terms = &m.terms;
        let st = &tp.state;
        let (lat, h) = (st.lat_rad, st.height_m);
        let here = Local::new(lat, h, terms);
        let (sl, cl) = (here.sin_lat, here.cos_lat);
        let rn = here.r_n_m + h;
        let re = here.r_e_m + h;
        let v = st.vel_ned_mps;
        let moving = v != Vector3::zeros();
        let cs = if terms.coriolis { 2.0 } else { 0.0 };
        let w_ie = here.earth_rate_ned_rps;
        let tr = terms.transport_rate;
        let w_en = if tr {
            here.transport_rate(&v)
        } else {
            Vector3::zeros()
        };
        // ∂ω_en/∂v.
        let jv = if tr {
            Matrix3::new(
                0.0,
                1.0 / re,
                0.0,
                -1.0 / rn,
                0.0,
                0.0,
                0.0,
                -sl / cl / re,
                0.0,
            )
        } else {
            Matrix3::zeros()
        };
        let dwie_dlat = OMEGA_IE_RPS * Vector3::new(-sl, 0.0, -cl);
        let at = |dl: f64, dh: f64| Local::new(lat + dl, h + dh, terms);
        let dg_dlat = (at(D_LAT_RAD, 0.0).gravity_ned_mps2 - at(-D_LAT_RAD, 0.0).gravity_ned_mps2)
            / (2.0 * D_LAT_RAD);
        let dg_dh =
            (at(0.0, D_H_M).gravity_ned_mps2 - at(0.0, -D_H_M).gravity_ned_mps2) / (2.0 * D_H_M);
        let (dwen_dlat, dwen_dh) = if tr && moving {
            (
                (at(D_LAT_RAD, 0.0).transport_rate(&v) - at(-D_LAT_RAD, 0.0).transport_rate(&v))
                    / (2.0 * D_LAT_RAD),
                (at(0.0, D_H_M).transport_rate(&v) - at(0.0, -D_H_M).transport_rate(&v))
                    / (2.0 * D_H_M),
            )
        } else {
            (Vector3::zeros(), Vector3::zeros())
        };

        let mut f = DMatrix::zeros(o.n, o.n);
        // Position: δr_N = δφ (R_N+h), δr_E = δλ (R_E+h) cos φ, δr_D = −δh.
        set3(&mut f, R, V, &Matrix3::identity());
        if moving {
            // d[(R_E+h) cos φ]/dφ, with dR_E/dφ = R_E e² sin φ cos φ / (1 − e² sin² φ).
            let dre = here.r_e_m * E2 * sl * cl / (1.0 - E2 * sl * sl);
            let a = dre * cl - re * sl;
            f[(R, R)] = -v.z / rn;
            f[(R, R + 2)] = v.x / rn;
            f[(R + 1, R)] = -v.y * a / (re * cl * rn);
            f[(R + 1, R + 1)] = a * v.x / (re * cl * rn) - v.z / re;
            f[(R + 1, R + 2)] = v.y / re;
        }
        // Velocity.
        let vx = skew(&v);
        let col_n = (dg_dlat + vx * (cs * dwie_dlat + dwen_dlat)) / rn;
        let col_d = -(dg_dh + vx * dwen_dh);
        f.view_mut((V, R), (3, 1)).copy_from(&col_n);
        f.view_mut((V, R + 2), (3, 1)).copy_from(&col_d);
        set3(&mut f, V, V, &(-skew(&(cs * w_ie + w_en)) + vx * jv));
        set3(&mut f, V, E, &(-skew(&tp.f_n_mps2)));
        // Attitude: ω_in = ω_ie + ω_en as the INS mechanization uses it.
        let e_n = -(dwie_dlat + dwen_dlat) / rn;
        f.view_mut((E, R), (3, 1)).copy_from(&e_n);
        f.view_mut((E, R + 2), (3, 1)).copy_from(&dwen_dh);
        set3(&mut f, E, V, &(-jv));
        set3(&mut f, E, E, &(-skew(&(w_ie + w_en))));
        // Sensor errors, body → NED by the true attitude.
        let c = *st.q_nb.to_rotation_matrix().matrix();
        for k in [o.gyro_gm, o.gyro_const, o.gyro_rrw].into_iter().flatten() {
            set3(&mut f, E, k, &c);
        }
        for k in [o.accel_gm, o.accel_const, o.accel_rrw]
            .into_iter()
            .flatten()
        {
            set3(&mut f, V, k, &c);
        }
        // 1/τ = 0 for τ = ∞: a random walk.
        if let Some(k) = o.gyro_gm {
            add_diag3(&mut f, k, -1.0 / m.gyro_tau_s);
        }
        if let Some(k) = o.accel_gm {
            add_diag3(&mut f, k, -1.0 / m.accel_tau_s);
        }
        f
    }

    /// The continuous white-noise intensity G Q Gᵀ (C Cᵀ = I for the white terms).
    fn noise(&self) -> DMatrix<f64> {
        let m = &self.s.model;
        let o = m.blocks.offsets();
        let mut q = DMatrix::zeros(o.n, o.n);
        add_diag3(&mut q, V, m.accel_white_q2);
        add_diag3(&mut q, E, m.gyro_white_q2);
        for (k, x) in [
            (o.gyro_gm, m.gyro_gm_q2),
            (o.accel_gm, m.accel_gm_q2),
            (o.gyro_rrw, m.gyro_rrw_q2),
            (o.accel_rrw, m.accel_rrw_q2),
        ] {
            if let Some(k) = k {
                add_diag3(&mut q, k, x);
            }
        }
        q
    }

    /// Propagates over one step of `dt_s` along the true state `truth` (at the step's end)
    /// with true specific force `f_n_mps2` (NED, at the step's end). F is taken at the
    /// mid-point between the previous true point and this one. A `dt_s` that is not finite
    /// and positive propagates nothing.
    pub fn propagate(&mut self, dt_s: f64, truth: &NavState, f_n_mps2: &Vector3<f64>) {
        if !(dt_s > 0.0 && dt_s.is_finite()) {
            return;
        }
        let end = TruthPoint {
            state: *truth,
            f_n_mps2: *f_n_mps2,
        };
        let mid = midpoint(&self.s.last, &end);
        self.cache.lineage = None;
        self.step_at(dt_s, &mid);
        self.s.last = end;
    }

    /// One exact step of `h_s` with F evaluated at `mid` (cached while `mid` and `h_s` repeat).
    fn step_at(&mut self, h_s: f64, mid: &TruthPoint) {
        let key = (h_s.to_bits(), *mid);
        if self.cache.key != Some(key) {
            let (phi, qd) = discretise(&self.dynamics(mid), &self.noise(), h_s);
            self.cache.phi_t = phi.transpose();
            self.cache.phi = phi;
            self.cache.qd = qd;
            self.cache.key = Some(key);
        }
        let c = &mut self.cache;
        apply(
            &mut self.s.p,
            &mut self.s.mean,
            &c.phi,
            &c.phi_t,
            &c.qd,
            &mut c.work,
            &mut c.vwork,
        );
        self.s.time_s += h_s;
    }

    /// Advances by `duration_s` holding the truth at its last point (exact when F is
    /// constant, as for the stationary truth): whole IMU periods by binary powers of the
    /// period's (Φ, Q_d), the rest in one exact step.
    fn advance_invariant(&mut self, duration_s: f64) {
        if !(duration_s > 0.0 && duration_s.is_finite()) {
            return;
        }
        self.cache.lineage = None;
        let dt = self.s.model.dt_s;
        let x = duration_s / dt;
        let r = x.round();
        let (n, rem) = if (x - r).abs() <= 1e-9 * r.max(1.0) {
            (r as u64, 0.0)
        } else {
            (x.floor() as u64, duration_s - x.floor() * dt)
        };
        let here = self.s.last;
        if self.cache.levels_key != Some(here) {
            self.cache.levels.clear();
            self.cache.levels_key = Some(here);
        }
        let (mut m, mut k) = (n, 0usize);
        while m > 0 {
            if k == self.cache.levels.len() {
                let level = if k == 0 {
                    discretise(&self.dynamics(&here), &self.noise(), dt)
                } else {
                    let (phi, q) = &self.cache.levels[k - 1];
                    let mut q2 = phi * q * phi.transpose() + q;
                    symmetrise(&mut q2);
                    (phi * phi, q2)
                };
                self.cache.levels.push(level);
            }
            if m & 1 == 1 {
                let c = &mut self.cache;
                let (phi, q) = &c.levels[k];
                apply(
                    &mut self.s.p,
                    &mut self.s.mean,
                    phi,
                    &phi.transpose(),
                    q,
                    &mut c.work,
                    &mut c.vwork,
                );
            }
            m >>= 1;
            k += 1;
        }
        self.s.time_s += n as f64 * dt;
        if rem > 0.0 {
            self.step_at(rem, &here);
        }
    }

    /// Takes part in the process-wide memo: from now on [`Companion::propagate_held`] and
    /// [`Companion::reinitialise_at`] take a step another companion of the same starting
    /// state and history has computed, instead of computing it (same bits either way).
    pub fn shared(mut self) -> Self {
        self.cache.lineage = shared::root(self.s.bits());
        self
    }

    /// How many of its held steps and re-initialisations this companion computed itself,
    /// rather than took from the memo (since it was built or read back).
    pub fn steps_computed(&self) -> u64 {
        self.cache.computed
    }

    /// The true point the companion is at (the end of its last step).
    pub fn last_point(&self) -> TruthPoint {
        self.s.last
    }

    /// One exact step of `h_s` (s) with F held at `mid` (the step's middle), ending at the
    /// true point `end`. A `h_s` that is not finite and positive propagates nothing.
    pub fn propagate_held(&mut self, h_s: f64, mid: &TruthPoint, end: &TruthPoint) {
        if !(h_s > 0.0 && h_s.is_finite()) {
            return;
        }
        self.memoised(step_key(Op::Held, h_s, mid, end), |c| {
            c.step_at(h_s, mid);
            c.s.last = *end;
        });
    }

    /// Propagates `h_s` (s, ≥ 0) with F held at `here`, then resets the navigation states
    /// there ([`Companion::reset_navigation`]). Only the sensor states survive the reset and
    /// their dynamics do not involve the truth, so which F is held does not matter.
    pub fn reinitialise_at(&mut self, h_s: f64, here: &TruthPoint) {
        self.memoised(step_key(Op::Reinitialise, h_s, here, here), |c| {
            if h_s > 0.0 && h_s.is_finite() {
                c.step_at(h_s, here);
            }
            c.s.last = *here;
            c.set_navigation_initial();
        });
    }

    /// Runs `op`, or takes its result from the memo when this state is shared and another
    /// companion has run it.
    fn memoised(&mut self, key: shared::StepKey, op: impl FnOnce(&mut Self)) {
        if let Some(from) = self.cache.lineage
            && let Some((to, state)) = shared::lookup(from, &key)
        {
            // Same lineage, so the same layout: copy without allocating.
            self.s.p.copy_from(&state.p);
            self.s.mean.copy_from(&state.mean);
            self.s.time_s = state.time_s;
            self.s.last = state.last;
            self.cache.lineage = Some(to);
            return;
        }
        op(self);
        self.cache.computed += 1;
        self.cache.lineage = self
            .cache
            .lineage
            .and_then(|from| shared::insert(from, key, &self.s));
    }

    /// GNSS re-initialisation: navigation block back to its initial covariance (attitude
    /// mapped at the current true attitude), its mean to zero, cross terms with the sensor
    /// states cleared, sensor states kept — as [`crate::run::Run::reinitialise`] does.
    pub fn reset_navigation(&mut self) {
        self.cache.lineage = None;
        self.set_navigation_initial();
    }

    /// Time propagated since construction (s); re-initialisation does not reset it.
    pub fn time_s(&self) -> f64 {
        self.s.time_s
    }

    /// Mean and covariance of the navigation errors now.
    pub fn nav_moments(&self) -> NavMoments {
        NavMoments {
            time_s: self.s.time_s,
            mean: SVector::<f64, 9>::from_iterator(self.s.mean.iter().take(NAV_STATES).copied()),
            cov: SMatrix::<f64, 9, 9>::from_fn(|i, j| self.s.p[(i, j)]),
        }
    }

    /// Position error 1σ north, east, down (m).
    pub fn position_sigma_m(&self) -> Vector3<f64> {
        self.nav_moments().position_sigma_m()
    }

    /// Velocity error 1σ north, east, down (m/s).
    pub fn velocity_sigma_mps(&self) -> Vector3<f64> {
        self.nav_moments().velocity_sigma_mps()
    }

    /// Attitude error ε 1σ about north, east, down (rad) ≈ roll, pitch, yaw error 1σ.
    pub fn attitude_sigma_rad(&self) -> Vector3<f64> {
        self.nav_moments().attitude_sigma_rad()
    }

    /// Horizontal RMS error sqrt(σ_N² + σ_E² + μ_N² + μ_E²) (m).
    pub fn horizontal_rms_m(&self) -> f64 {
        self.nav_moments().horizontal_rms_m()
    }

    /// Mean (m) and covariance (m²) of the horizontal (N, E) position error.
    pub fn horizontal(&self) -> (Vector2<f64>, Matrix2<f64>) {
        self.nav_moments().horizontal()
    }

    /// Mean (m) and variance (m²) of the down position error.
    pub fn vertical(&self) -> (f64, f64) {
        self.nav_moments().vertical()
    }

    /// Probability that the horizontal error exceeds `limit_m` now (2-D Gaussian).
    pub fn prob_horizontal_exceeds(&self, limit_m: f64) -> f64 {
        self.nav_moments().prob_horizontal_exceeds(limit_m)
    }
}

/// Mean and covariance of the nine navigation errors [δr (m), δv (m/s), ε (rad)] at one time.
/// Independent sources add: the moments of a sum of sources are the sums of the moments.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NavMoments {
    /// Time (s) since the start of the coast.
    pub time_s: f64,
    /// Mean of [δr (m), δv (m/s), ε (rad)] (deterministic biases).
    pub mean: SVector<f64, 9>,
    /// Covariance of the same nine errors, in their squared units.
    pub cov: SMatrix<f64, 9, 9>,
}

impl NavMoments {
    /// No error at `time_s`.
    pub fn zero(time_s: f64) -> Self {
        Self {
            time_s,
            mean: SVector::zeros(),
            cov: SMatrix::zeros(),
        }
    }

    fn sigma(&self, at: usize) -> Vector3<f64> {
        Vector3::from_fn(|i, _| self.cov[(at + i, at + i)].max(0.0).sqrt())
    }

    /// Mean position error N, E, D (m).
    pub fn position_mean_m(&self) -> Vector3<f64> {
        self.mean.fixed_rows::<3>(R).into_owned()
    }

    /// Mean velocity error N, E, D (m/s).
    pub fn velocity_mean_mps(&self) -> Vector3<f64> {
        self.mean.fixed_rows::<3>(V).into_owned()
    }

    /// Mean attitude error ε (rad).
    pub fn attitude_mean_rad(&self) -> Vector3<f64> {
        self.mean.fixed_rows::<3>(E).into_owned()
    }

    /// Position error 1σ N, E, D (m).
    pub fn position_sigma_m(&self) -> Vector3<f64> {
        self.sigma(R)
    }

    /// Velocity error 1σ N, E, D (m/s).
    pub fn velocity_sigma_mps(&self) -> Vector3<f64> {
        self.sigma(V)
    }

    /// Attitude error 1σ about N, E, D (rad).
    pub fn attitude_sigma_rad(&self) -> Vector3<f64> {
        self.sigma(E)
    }

    /// Mean (m) and covariance (m²) of the horizontal error.
    pub fn horizontal(&self) -> (Vector2<f64>, Matrix2<f64>) {
        let c = self.cov.fixed_view::<2, 2>(R, R);
        let off = 0.5 * (c[(0, 1)] + c[(1, 0)]);
        (
            Vector2::new(self.mean[R], self.mean[R + 1]),
            Matrix2::new(c[(0, 0)], off, off, c[(1, 1)]),
        )
    }

    /// Mean (m) and variance (m²) of the down error.
    pub fn vertical(&self) -> (f64, f64) {
        (self.mean[R + 2], self.cov[(R + 2, R + 2)])
    }

    /// sqrt(σ_N² + σ_E² + μ_N² + μ_E²) (m).
    pub fn horizontal_rms_m(&self) -> f64 {
        let (m, c) = self.horizontal();
        (c[(0, 0)] + c[(1, 1)] + m.norm_squared()).max(0.0).sqrt()
    }

    /// P(horizontal error > `limit_m`) for the 2-D Gaussian (unequal σ, mean).
    pub fn prob_horizontal_exceeds(&self, limit_m: f64) -> f64 {
        let (m, c) = self.horizontal();
        prob_outside_circle(m, c, limit_m)
    }

    /// P(|down error| > `limit_m`).
    pub fn prob_vertical_exceeds(&self, limit_m: f64) -> f64 {
        let (m, var) = self.vertical();
        if limit_m.is_nan() || var.is_nan() || var < 0.0 {
            return f64::NAN;
        }
        if limit_m < 0.0 {
            return 1.0;
        }
        if var == 0.0 {
            return if m.abs() > limit_m { 1.0 } else { 0.0 };
        }
        let s = var.sqrt();
        norm_cdf((-limit_m - m) / s) + norm_cdf((m - limit_m) / s)
    }
}

impl std::ops::Add for NavMoments {
    type Output = NavMoments;

    fn add(self, o: NavMoments) -> NavMoments {
        NavMoments {
            time_s: self.time_s,
            mean: self.mean + o.mean,
            cov: self.cov + o.cov,
        }
    }
}

/// The companion's prediction at requested times, per active source and in total.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Prediction {
    /// Requested times (s), ascending.
    pub times_s: Vec<f64>,
    /// The active sources, in [`Source::ALL`] order.
    pub sources: Vec<Source>,
    /// `per_source[i][k]`: source `sources[i]` alone at `times_s[k]`.
    pub per_source: Vec<Vec<NavMoments>>,
    /// All sources together (sum of `per_source`: the sources are independent).
    pub total: Vec<NavMoments>,
}

impl Prediction {
    /// The moments of `source` alone, if it is active.
    pub fn source(&self, source: Source) -> Option<&[NavMoments]> {
        let i = self.sources.iter().position(|&s| s == source)?;
        Some(&self.per_source[i])
    }

    /// The moments of all active sources together.
    pub fn total(&self) -> &[NavMoments] {
        &self.total
    }
}

fn bad(variable: &str, value: impl ToString, rule: &str) -> ValueError {
    ValueError {
        variable: variable.into(),
        value: value.to_string(),
        rule: rule.into(),
    }
}

/// Predicts the error moments at `times_s` (s, non-decreasing, ≥ 0) of a built-in truth
/// trajectory, for each source of `sources` that is active in `cfg`, and their total.
///
/// Stationary truth: exact for any times, using binary powers of the IMU period's (Φ, Q_d),
/// so an hour costs a few dozen matrix products. Coordinated turn: stepped at the IMU period
/// along the analytic turn, F at each step's mid-point (cost grows with the duration).
/// An external truth has no trajectory to predict along: use a [`Companion`] sample by sample.
pub fn predict(
    cfg: &ModelConfig,
    times_s: &[f64],
    sources: SourceSet,
) -> Result<Prediction, ValueError> {
    let mut prev = 0.0;
    for (i, &t) in times_s.iter().enumerate() {
        if !t.is_finite() || t < prev {
            return Err(bad(
                &format!("times_s[{i}]"),
                t,
                "must be finite, ≥ 0 and not before the previous time",
            ));
        }
        if t > HORIZON_S {
            return Err(bad(
                &format!("times_s[{i}]"),
                t,
                &format!("must be <= {HORIZON_S} s, the covariance companion's horizon"),
            ));
        }
        prev = t;
    }
    let active: Vec<Source> = sources.iter().filter(|&s| cfg.active(s)).collect();
    let mut companions: Vec<Companion> = active
        .iter()
        .map(|&s| Companion::new(cfg, SourceSet::of(&[s])))
        .collect();
    let mut per_source = vec![Vec::with_capacity(times_s.len()); active.len()];
    match cfg.trajectory {
        Trajectory::Stationary => {
            for (c, out) in companions.iter_mut().zip(per_source.iter_mut()) {
                let mut t_prev = 0.0;
                for &t in times_s {
                    c.advance_invariant(t - t_prev);
                    t_prev = t;
                    out.push(NavMoments {
                        time_s: t,
                        ..c.nav_moments()
                    });
                }
            }
        }
        Trajectory::CoordinatedTurn {
            speed_mps,
            rate_rps,
            heading0_rad,
        } => {
            let mut turn =
                crate::truth::CoordinatedTurn::new(cfg, speed_mps, rate_rps, heading0_rad);
            for &t in times_s {
                propagate_turn(&mut turn, &mut companions, t, cfg.dt_s);
                for (c, out) in companions.iter().zip(per_source.iter_mut()) {
                    out.push(NavMoments {
                        time_s: t,
                        ..c.nav_moments()
                    });
                }
            }
        }
        Trajectory::External => {
            return Err(bad(
                "truth_from_inputs",
                true,
                "predict needs a built-in trajectory (stationary or coordinated turn); \
                 with an external truth, propagate a Companion sample by sample",
            ));
        }
    }
    let total = times_s
        .iter()
        .enumerate()
        .map(|(k, &t)| {
            per_source
                .iter()
                .fold(NavMoments::zero(t), |acc, s| acc + s[k])
        })
        .collect();
    Ok(Prediction {
        times_s: times_s.to_vec(),
        sources: active,
        per_source,
        total,
    })
}

/// Propagates `companions` along the analytic `turn` from its current time to `t_end_s`, in
/// steps of `dt_s` on the generator's own clock (sums of dt, as the run advances it); a time
/// off the IMU grid ends with one shorter step. F is taken at each step's exact mid-point.
fn propagate_turn(
    turn: &mut crate::truth::CoordinatedTurn,
    companions: &mut [Companion],
    t_end_s: f64,
    dt_s: f64,
) {
    while t_end_s - turn.time_s > 1e-9 * dt_s {
        let h = (t_end_s - turn.time_s).min(dt_s);
        let lat0 = turn.lat_rad;
        let t_mid = turn.time_s + 0.5 * h;
        let sample = turn.next_sample(h);
        let q_mid = turn.attitude(t_mid);
        let mid = TruthPoint {
            state: NavState::new(
                0.5 * (lat0 + turn.lat_rad),
                turn.lon_rad,
                turn.height_m,
                turn.velocity_ned_mps(t_mid),
                q_mid,
            ),
            f_n_mps2: q_mid.transform_vector(&sample.f_b_mps2),
        };
        let end_state = turn.state();
        let end = TruthPoint {
            state: end_state,
            f_n_mps2: end_state.q_nb.transform_vector(&sample.f_b_mps2),
        };
        for c in companions.iter_mut() {
            c.cache.lineage = None;
            c.step_at(h, &mid);
            c.s.last = end;
        }
    }
}

#[cfg(test)]
mod tests;
