//! The linearised error-state model of the INS: the state layout (navigation errors, then
//! the sensor blocks of the active sources), the model constants taken from a configuration,
//! the initial covariance and mean, and the system matrix F and white-noise intensity
//! G Q Gᵀ at a true point (the equations are in the module header of `covariance`). It
//! holds nothing that changes over time; the companion propagates with it.

use crate::config::ModelConfig;
use crate::earth::{E2, Local, OMEGA_IE_RPS, Terms};
use crate::mechanization::{ImuSample, NavState};
use crate::source::{Source, SourceSet};
use crate::truth::Truth;
use nalgebra::{DMatrix, DVector, Matrix3, Quaternion, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// Offsets of the navigation sub-vectors.
pub(super) const R: usize = 0;
pub(super) const V: usize = 3;
pub(super) const E: usize = 6;
/// Number of navigation states.
pub const NAV_STATES: usize = 9;

/// Which three-state sensor blocks follow the navigation states.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub(super) struct Blocks {
    gyro_gm: bool,
    accel_gm: bool,
    gyro_const: bool,
    accel_const: bool,
    gyro_rrw: bool,
    accel_rrw: bool,
}

/// Offsets of the present sensor blocks, and the state dimension.
#[derive(Debug, Clone, Copy)]
pub(super) struct Offsets {
    gyro_gm: Option<usize>,
    accel_gm: Option<usize>,
    gyro_const: Option<usize>,
    accel_const: Option<usize>,
    gyro_rrw: Option<usize>,
    accel_rrw: Option<usize>,
    pub(super) n: usize,
}

impl Blocks {
    pub(super) fn offsets(&self) -> Offsets {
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
pub(super) struct Model {
    pub(super) dt_s: f64,
    pub(super) terms: Terms,
    pub(super) blocks: Blocks,
    pub(super) gyro_tau_s: f64,
    pub(super) accel_tau_s: f64,
    /// Squared densities of the continuous white drives (0 where the source is excluded).
    pub(super) gyro_white_q2: f64,
    pub(super) accel_white_q2: f64,
    pub(super) gyro_gm_q2: f64,
    pub(super) accel_gm_q2: f64,
    pub(super) gyro_rrw_q2: f64,
    pub(super) accel_rrw_q2: f64,
    /// Initial-value variances (Table 1), 0 where the source is excluded.
    pub(super) init_pos_var_m2: Vector3<f64>,
    pub(super) init_vel_var_m2ps2: Vector3<f64>,
    /// Roll, pitch, yaw variances (rad²): errors of the Euler angles, mapped to ε.
    pub(super) init_att_var_rad2: Vector3<f64>,
}

/// A model with the error state it starts from.
pub(super) struct Initial {
    pub(super) model: Model,
    /// Initial covariance, navigation block zero.
    pub(super) p: DMatrix<f64>,
    /// Initial mean (the deterministic biases).
    pub(super) mean: DVector<f64>,
    /// The true point at t = 0.
    pub(super) last: TruthPoint,
}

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
    pub(super) fn bits(&self) -> [u64; 13] {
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

/// [v×] as a matrix.
pub(super) fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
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
    let e = crate::attitude::to_euler_rad(q);
    let rz = crate::attitude::from_euler_rad(0.0, 0.0, e.z);
    let ry = crate::attitude::from_euler_rad(0.0, e.y, 0.0);
    Matrix3::from_columns(&[
        (rz * ry).transform_vector(&Vector3::x()),
        rz.transform_vector(&Vector3::y()),
        Vector3::z(),
    ])
}

/// rate are smooth on these scales (height: gravity is quadratic, so exact up to rounding).
const D_LAT_RAD: f64 = 1e-4;
const D_H_M: f64 = 100.0;

impl Model {
    /// The model's switches as bits, for its fingerprint in the memo: the sensor blocks
    /// present, then the Earth-model terms.
    pub(super) fn flags(&self) -> u64 {
        let b = self.blocks;
        let t = self.terms;
        [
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
        .fold(0u64, |acc, (i, &on)| acc | (u64::from(on) << i))
    }

    /// The model of `cfg` restricted to `sources` (each also has to be active in `cfg`), with
    /// the error state at t = 0: the sensor blocks' initial covariance and mean (the
    /// navigation block is left zero, for [`Model::set_navigation_initial`]) and the first
    /// true point.
    pub(super) fn initial(cfg: &ModelConfig, sources: SourceSet) -> Initial {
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
        let mut s = Initial {
            model,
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
        s
    }

    /// Navigation block to its initial covariance (at the current true attitude), its mean
    /// to zero, and its cross terms with the sensor states to zero.
    /// `q_nb` is the true attitude the Euler-angle variances are mapped at.
    pub(super) fn set_navigation_initial(
        &self,
        p: &mut DMatrix<f64>,
        mean: &mut DVector<f64>,
        q_nb: &UnitQuaternion<f64>,
    ) {
        let m = self;
        let n = p.nrows();
        for i in 0..NAV_STATES {
            for j in 0..n {
                p[(i, j)] = 0.0;
                p[(j, i)] = 0.0;
            }
            mean[i] = 0.0;
        }
        set3(p, R, R, &Matrix3::from_diagonal(&m.init_pos_var_m2));
        set3(p, V, V, &Matrix3::from_diagonal(&m.init_vel_var_m2ps2));
        let j = euler_to_epsilon(q_nb);
        set3(
            p,
            E,
            E,
            &(j * Matrix3::from_diagonal(&m.init_att_var_rad2) * j.transpose()),
        );
    }

    /// The continuous-time system matrix F at the true point `tp`.
    pub(super) fn dynamics(&self, tp: &TruthPoint) -> DMatrix<f64> {
        let m = self;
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
    pub(super) fn noise(&self) -> DMatrix<f64> {
        let m = self;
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
}
