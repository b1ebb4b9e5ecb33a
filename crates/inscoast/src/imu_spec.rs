//! Datasheet terms ↔ the model's noise processes: this module owns the conversion; the IMU
//! presets it converts (their datasheet numbers and where each comes from) are the table of
//! [`presets`], re-exported here.
//!
//! Datasheets state IMU noise in the Allan-variance terms of IEEE Std 952-1997 (gyros) and
//! IEEE Std 1293-2018 (accelerometers): angle / velocity random walk N (°/√h, m/s/√h), bias
//! instability (°/h, µg) and rate random walk K (°/h/√h). The model knows three processes
//! per sensor (see [`crate::SensorNoise`]): white noise of density N, a first-order Gauss–Markov
//! bias (steady-state σ, correlation time T) and a random-walk bias of density K.
//! [`to_processes`] is the one conversion between the two.
//!
//! # The conversion
//! - **White noise**: the density is N itself: N [°/√h] / 60 = N [°/s/√Hz] (√3600 = 60);
//!   VRW [m/s/√h] / 60 = density [m/s²/√Hz]. Its Allan deviation is N/√τ, so the datasheet
//!   ARW is the Allan deviation at τ = 1 s on the −½ slope (IEEE 952, annex C).
//! - **Rate random walk**: K [°/h/√h] / 216 000 = density [°/s/√s]; Allan deviation
//!   K·√(τ/3).
//! - **Bias instability** B is flicker noise, which a finite-state model cannot produce. It
//!   is replaced by a Gauss–Markov bias whose Allan-deviation peak reproduces the datasheet's
//!   floor. The exact Allan variance of a first-order Gauss–Markov process of steady-state σ
//!   and correlation time T is σ² (T/τ)² (2τ/T − 3 + 4e^(−τ/T) − e^(−2τ/T)); it peaks at
//!   τ_p = 1.8926 T with deviation 0.6183 σ ([`gm_peak`]; the "0.618 σ at 1.89 T" of the
//!   literature). The floor F is B itself (datasheets that quote the minimum of their Allan
//!   plot: Analog Devices' "in-run bias stability", Xsens) or 0.664 B (the IEEE 952 flicker
//!   coefficient: the flat part of a flicker Allan deviation is √(2 ln 2/π) B = 0.6643 B);
//!   [`BiasConvention`] says which. σ is then chosen so that the *whole* model — white +
//!   Gauss–Markov + random walk — has Allan deviation F at τ_p:
//!   σ = √(F² − N²/τ_p − K² τ_p/3) / 0.6183.
//!   Subtracting the other processes' share matters for sensors whose white noise is still
//!   large at τ_p; a datasheet whose white noise alone exceeds F at τ_p has no such σ and is
//!   refused with the variable named (lengthen T: the floor then sits where the −½ slope has
//!   fallen below it, as it does on the datasheet's plot).
//!
//! The correlation time T is not a datasheet number (vendors plot the Allan deviation but
//! rarely state where its minimum lies); every preset states the T it assumes.

use crate::earth::G0_MPS2;
use crate::math;
use model_description::{Parameters, ValueError};
use serde::Serialize;

pub mod presets;

pub use presets::*;

/// How a datasheet's "bias instability" relates to its Allan-deviation floor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum BiasConvention {
    /// The number is the floor (minimum) of the Allan deviation: `bias_instability_convention = 0`.
    Floor,
    /// The number is the IEEE Std 952 flicker coefficient B, floor = 0.664 B:
    /// `bias_instability_convention = 1`.
    Ieee952Coefficient,
}

/// √(2 ln 2 / π): the flat Allan deviation of flicker noise per unit coefficient B.
pub fn flicker_floor_factor() -> f64 {
    (2.0 * std::f64::consts::LN_2 / std::f64::consts::PI).sqrt()
}

impl BiasConvention {
    /// From the table's integer.
    pub fn from_index(i: i32) -> Self {
        if i == 1 {
            Self::Ieee952Coefficient
        } else {
            Self::Floor
        }
    }

    /// The Allan-deviation floor (same unit as `bias_instability`).
    pub fn floor(self, bias_instability: f64) -> f64 {
        match self {
            Self::Floor => bias_instability,
            Self::Ieee952Coefficient => flicker_floor_factor() * bias_instability,
        }
    }
}

/// Datasheet terms of one sensor triad, in SI: white density (unit/√s), bias instability
/// (unit), its correlation time (s), rate random walk density (unit/s/√s). Unit: rad/s for
/// gyros, m/s² for accelerometers.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TriadSheet {
    /// White-noise density (unit/√s).
    pub white_density: f64,
    /// Bias instability (unit), read as the sheet's convention says.
    pub bias_instability: f64,
    /// Correlation time of the bias instability (s).
    pub corr_time_s: f64,
    /// Rate random walk density (unit/s/√s).
    pub rrw_density: f64,
}

/// The model's processes for one triad, in SI.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Processes {
    /// White-noise density (unit/√s).
    pub white_density: f64,
    /// Gauss–Markov steady-state σ (unit) and correlation time (s).
    pub gm_sigma: f64,
    /// Gauss–Markov correlation time (s).
    pub gm_tau_s: f64,
    /// Random-walk density (unit/s/√s).
    pub rrw_density: f64,
}

/// Normalised Allan variance of a first-order Gauss–Markov process: AVAR(τ)/σ² as a
/// function of x = τ/T.
pub fn gm_allan_variance_normalised(x: f64) -> f64 {
    if x < 1e-4 {
        // Series: (2/3) x − (1/2) x² + …; avoids the cancellation of the closed form.
        return 2.0 / 3.0 * x - 0.5 * x * x;
    }
    (2.0 * x - 3.0 + 4.0 * math::exp(-x) - math::exp(-2.0 * x)) / (x * x)
}

/// (τ_p / T, ADEV_peak / σ) of the first-order Gauss–Markov Allan deviation, by golden-section
/// search of [`gm_allan_variance_normalised`]: ≈ (1.8926, 0.6183).
pub fn gm_peak() -> (f64, f64) {
    let (mut a, mut b) = (0.5f64, 5.0f64);
    let r = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..200 {
        let c = b - r * (b - a);
        let d = a + r * (b - a);
        if gm_allan_variance_normalised(c) > gm_allan_variance_normalised(d) {
            b = d;
        } else {
            a = c;
        }
    }
    let x = 0.5 * (a + b);
    (x, gm_allan_variance_normalised(x).sqrt())
}

impl Processes {
    /// The model's Allan variance at cluster time `tau_s` (continuous-time forms; the
    /// discrete sampling changes them by O(dt/τ)).
    pub fn allan_variance(&self, tau_s: f64) -> f64 {
        let mut a = self.white_density.powi(2) / tau_s + self.rrw_density.powi(2) * tau_s / 3.0;
        if self.gm_sigma > 0.0 {
            a += self.gm_sigma.powi(2) * gm_allan_variance_normalised(tau_s / self.gm_tau_s);
        }
        a
    }

    /// Allan deviation (unit) at `tau_s`.
    pub fn allan_deviation(&self, tau_s: f64) -> f64 {
        self.allan_variance(tau_s).sqrt()
    }

    /// Where the bias-instability floor is read: the Gauss–Markov peak, 1.89 T (s).
    pub fn floor_tau_s(&self) -> f64 {
        gm_peak().0 * self.gm_tau_s
    }

    /// Gauss–Markov driving-noise density q = σ √(2/T) (unit/√s).
    pub fn gm_density(&self) -> f64 {
        self.gm_sigma * (2.0 / self.gm_tau_s).sqrt()
    }
}

/// How a refusal names the bias-instability parameter: its name, and the factor from its
/// table unit to SI with the unit's name, so the message speaks the table's unit.
#[derive(Debug, Clone, Copy)]
pub struct Named<'a> {
    /// The parameter's name in the variable table.
    pub variable: &'a str,
    /// SI units per table unit.
    pub si_per_unit: f64,
    /// The table unit's name.
    pub unit: &'a str,
}

/// Datasheet terms → model processes (see the module documentation for the formulas).
pub fn to_processes(
    sheet: &TriadSheet,
    convention: BiasConvention,
    bi: Named<'_>,
) -> Result<Processes, ValueError> {
    let floor = convention.floor(sheet.bias_instability);
    let (x_p, r_p) = gm_peak();
    let tau_p = x_p * sheet.corr_time_s;
    let gm_sigma = if floor == 0.0 {
        0.0
    } else {
        let others = sheet.white_density.powi(2) / tau_p + sheet.rrw_density.powi(2) * tau_p / 3.0;
        let rest = floor * floor - others;
        if rest <= 0.0 {
            return Err(ValueError::new(
                bi.variable,
                sheet.bias_instability / bi.si_per_unit,
                format!(
                    "its Allan floor {:.4} {u} is below what white noise and rate random walk alone give at the \
                     Gauss–Markov peak τ = 1.89 T = {tau_p:.1} s ({:.4} {u}): lengthen the correlation time",
                    floor / bi.si_per_unit,
                    others.sqrt() / bi.si_per_unit,
                    u = bi.unit
                ),
            ));
        }
        rest.sqrt() / r_p
    };
    Ok(Processes {
        white_density: sheet.white_density,
        gm_sigma,
        gm_tau_s: sheet.corr_time_s,
        rrw_density: sheet.rrw_density,
    })
}

/// Datasheet units → SI.
const DEG: f64 = std::f64::consts::PI / 180.0;

/// Gyro datasheet terms of the table (°/√h, °/h, s, °/h/√h) in SI.
pub fn gyro_sheet(p: &Parameters) -> TriadSheet {
    TriadSheet {
        white_density: p.gyro_arw_deg_rth / 60.0 * DEG,
        bias_instability: p.gyro_bias_instability_dph / 3600.0 * DEG,
        corr_time_s: p.gyro_bias_corr_time_s,
        rrw_density: p.gyro_rrw_deg_h_rth / 3600.0 / 60.0 * DEG,
    }
}

/// Accelerometer datasheet terms of the table (m/s/√h, µg, s) in SI; no rate random walk
/// term (the table's `accel_rrw_g_per_rts` applies in both noise models).
pub fn accel_sheet(p: &Parameters) -> TriadSheet {
    TriadSheet {
        white_density: p.accel_vrw_mps_rth / 60.0,
        bias_instability: p.accel_bias_instability_ug * 1e-6 * G0_MPS2,
        corr_time_s: p.accel_bias_corr_time_s,
        rrw_density: 0.0,
    }
}

/// The gyro and accelerometer processes of a `noise_model = 1` parameter set.
pub fn datasheet_processes(p: &Parameters) -> Result<(Processes, Processes), ValueError> {
    let conv = BiasConvention::from_index(p.bias_instability_convention);
    Ok((
        to_processes(
            &gyro_sheet(p),
            conv,
            Named {
                variable: "gyro_bias_instability_dph",
                si_per_unit: DEG / 3600.0,
                unit: "°/h",
            },
        )?,
        to_processes(
            &accel_sheet(p),
            conv,
            Named {
                variable: "accel_bias_instability_ug",
                si_per_unit: 1e-6 * G0_MPS2,
                unit: "µg",
            },
        )?,
    ))
}

/// The gyro and accelerometer processes of any parameter set, in SI (white density, GM σ
/// and T, random-walk density), whichever `noise_model` it uses — for reports and figures.
pub fn processes_of(cfg: &crate::ModelConfig) -> (Processes, Processes) {
    let f = |n: &crate::config::SensorNoise| Processes {
        white_density: n.white_density,
        gm_sigma: n.gm_steady_sigma,
        gm_tau_s: n.gm_tau_s,
        rrw_density: n.rrw_density,
    };
    (f(&cfg.gyro), f(&cfg.accel))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gauss_markov_peak_is_the_literature_value() {
        let (x, r) = gm_peak();
        assert!((x - 1.8926).abs() < 1e-3, "{x}");
        assert!((r - 0.6183).abs() < 1e-3, "{r}");
        assert!((flicker_floor_factor() - 0.6643).abs() < 1e-4);
    }

    #[test]
    fn conversion_puts_the_model_floor_on_the_datasheet_floor() {
        for preset in PRESETS.iter().filter(|p| p.sheet.is_some()) {
            let p = preset.parameters();
            let (g, a) = datasheet_processes(&p).unwrap();
            for (proc_, sheet, conv) in [
                (
                    g,
                    gyro_sheet(&p),
                    BiasConvention::from_index(p.bias_instability_convention),
                ),
                (
                    a,
                    accel_sheet(&p),
                    BiasConvention::from_index(p.bias_instability_convention),
                ),
            ] {
                let floor = conv.floor(sheet.bias_instability);
                let at = proc_.allan_deviation(proc_.floor_tau_s());
                assert!(
                    (at / floor - 1.0).abs() < 1e-9,
                    "{}: {at} vs {floor}",
                    preset.name
                );
                assert_eq!(proc_.white_density, sheet.white_density);
            }
        }
    }

    #[test]
    fn inconsistent_sheets_are_refused_by_name() {
        let mut p = preset("adis16470").unwrap().parameters();
        p.gyro_bias_corr_time_s = 0.1;
        let e = datasheet_processes(&p).unwrap_err();
        assert_eq!(e.variable, "gyro_bias_instability_dph");
        // The IEEE coefficient reading lowers the floor by 0.664.
        let q = preset("adis16470").unwrap().parameters();
        let mut c = q.clone();
        c.bias_instability_convention = 1;
        let (g0, _) = datasheet_processes(&q).unwrap();
        let (g1, _) = datasheet_processes(&c).unwrap();
        let f0 = g0.allan_deviation(g0.floor_tau_s());
        let f1 = g1.allan_deviation(g1.floor_tau_s());
        assert!((f1 / f0 - flicker_floor_factor()).abs() < 1e-9);
    }
}
