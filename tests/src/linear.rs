//! The classical linear error model of a stationary, level, north-aligned strapdown INS in
//! NED (Titterton & Weston ch. 12; Groves §14.2), written independently of the library's
//! covariance companion, integrated with RK4.
//!
//! State: position error δr (N, E, D, m), velocity error δv (m/s), attitude error ψ (rad,
//! q_ins = exp(ψ) ⊗ q_true, nav axes), constant accelerometer bias b_a and gyro bias b_g
//! (body = nav axes):
//! - δṙ = δv
//! - δv̇ = ψ × f − 2 ω_ie × δv + (∂γ/∂r) δr + b_a,  f = −γ (specific force at rest)
//! - ψ̇ = −ω_ie × ψ − (∂ω_ie/∂L) δL − ω_en(δv) + b_g
//!
//! With ω_ie → 0 and the vertical decoupled it reduces to PAPER.md's single-axis Schuler
//! form; with them it also carries the Foucault, Earth-rate (24 h) and free-air vertical
//! couplings that matter over an hour.

use crate::laws::Site;
use inscoast::Parameters;
use inscoast::earth::{OMEGA_IE_RPS, gravity_ned_mps2};
use nalgebra::{SVector, Vector3};

type State = SVector<f64, 15>;

/// Deterministic initial errors and constant biases of one linear-model case.
#[derive(Debug, Clone, Copy, Default)]
pub struct Case {
    pub d_pos_ned_m: Vector3<f64>,
    pub d_vel_ned_mps: Vector3<f64>,
    pub d_att_rpy_rad: Vector3<f64>,
    /// Accelerometer bias, body = nav axes (m/s²).
    pub accel_bias_mps2: Vector3<f64>,
    /// Gyro bias (rad/s).
    pub gyro_bias_rps: Vector3<f64>,
}

/// The linear error model at one stationary site.
#[derive(Debug, Clone)]
pub struct LinearModel {
    site: Site,
    gamma: Vector3<f64>,
    /// ∂γ/∂(δr_N, δr_E, δr_D), columns.
    dgamma: [Vector3<f64>; 3],
    w_ie: Vector3<f64>,
    dw_ie_dn: Vector3<f64>,
    /// Whether the gravity gradient acts (off when the INS applies no height correction).
    pub free_air: bool,
}

impl LinearModel {
    /// The same model with the Earth rate removed and the vertical channel cut off from the
    /// horizontal one: the assumptions of PAPER.md's single-axis Schuler form.
    pub fn without_earth_rate(mut self) -> Self {
        self.w_ie = Vector3::zeros();
        self.dw_ie_dn = Vector3::zeros();
        self.dgamma = [
            Vector3::zeros(),
            Vector3::zeros(),
            Vector3::new(0.0, 0.0, self.dgamma[2].z),
        ];
        self
    }
}

impl LinearModel {
    pub fn new(p: &Parameters) -> Self {
        let site = Site::of(p);
        let (lat, h) = (site.lat_rad, site.height_m);
        let gamma_at = |lat: f64, h: f64| {
            let (s, c) = lat.sin_cos();
            gravity_ned_mps2(s, c, h, true)
        };
        // Central differences of the library's normal gravity: 1 m in height, 1e-7 rad in
        // latitude are well inside its smooth range and far above rounding.
        let dh = 1.0;
        let dlat = 1e-7;
        let d_dh = (gamma_at(lat, h + dh) - gamma_at(lat, h - dh)) / (2.0 * dh);
        let d_dlat = (gamma_at(lat + dlat, h) - gamma_at(lat - dlat, h)) / (2.0 * dlat);
        let (s, c) = lat.sin_cos();
        Self {
            site,
            gamma: gamma_at(lat, h),
            dgamma: [d_dlat / site.rn_m, Vector3::zeros(), -d_dh],
            w_ie: Vector3::new(OMEGA_IE_RPS * c, 0.0, -OMEGA_IE_RPS * s),
            dw_ie_dn: Vector3::new(-OMEGA_IE_RPS * s, 0.0, -OMEGA_IE_RPS * c) / site.rn_m,
            free_air: true,
        }
    }

    fn derivative(&self, x: &State) -> State {
        let dr = x.fixed_rows::<3>(0).into_owned();
        let dv = x.fixed_rows::<3>(3).into_owned();
        let psi = x.fixed_rows::<3>(6).into_owned();
        let ba = x.fixed_rows::<3>(9).into_owned();
        let bg = x.fixed_rows::<3>(12).into_owned();
        let f = -self.gamma;
        let mut dgam = self.dgamma[0] * dr.x;
        if self.free_air {
            dgam += self.dgamma[2] * dr.z;
        }
        let a = psi.cross(&f) - 2.0 * self.w_ie.cross(&dv) + dgam + ba;
        let w_en = Vector3::new(
            dv.y / self.site.re_m,
            -dv.x / self.site.rn_m,
            -dv.y * self.site.lat_rad.tan() / self.site.re_m,
        );
        let psi_dot = -self.w_ie.cross(&psi) - self.dw_ie_dn * dr.x - w_en + bg;
        let mut d = State::zeros();
        d.fixed_rows_mut::<3>(0).copy_from(&dv);
        d.fixed_rows_mut::<3>(3).copy_from(&a);
        d.fixed_rows_mut::<3>(6).copy_from(&psi_dot);
        d
    }

    /// Position error N/E/D (m) of `case` at each of `times_s` (increasing).
    pub fn position_errors(&self, case: &Case, times_s: &[f64]) -> Vec<Vector3<f64>> {
        let mut x = State::zeros();
        x.fixed_rows_mut::<3>(0).copy_from(&case.d_pos_ned_m);
        x.fixed_rows_mut::<3>(3).copy_from(&case.d_vel_ned_mps);
        x.fixed_rows_mut::<3>(6).copy_from(&case.d_att_rpy_rad);
        x.fixed_rows_mut::<3>(9).copy_from(&case.accel_bias_mps2);
        x.fixed_rows_mut::<3>(12).copy_from(&case.gyro_bias_rps);
        let mut t = 0.0;
        let h_max: f64 = 0.25;
        times_s
            .iter()
            .map(|&t_end| {
                while t < t_end {
                    let h = h_max.min(t_end - t);
                    let k1 = self.derivative(&x);
                    let k2 = self.derivative(&(x + k1 * (0.5 * h)));
                    let k3 = self.derivative(&(x + k2 * (0.5 * h)));
                    let k4 = self.derivative(&(x + k3 * h));
                    x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
                    t += h;
                    if (t_end - t).abs() < 1e-9 {
                        t = t_end;
                    }
                }
                x.fixed_rows::<3>(0).into_owned()
            })
            .collect()
    }
}
