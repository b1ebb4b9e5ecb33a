//! The model configuration in SI units, derived once from the table's [`Parameters`].
//!
//! This is the one place where the study's noise numbers are given their meaning:
//! - **Gauss–Markov** ḃ = −b/τ + w. With `gm_convention = 0` (default, the study's reading:
//!   "the driving noise is the derivative of a Wiener process") the `*_gm_drive_*` value is
//!   the density q of w, in unit/√s; with `gm_convention = 1` it is the steady-state σ, and
//!   q = σ·√(2/τ). Exact discretisation: b⁺ = e^(−dt/τ) b + q √(τ/2 · (1 − e^(−2dt/τ))) n;
//!   τ = ∞ gives b⁺ = b + q √dt n, a random walk.
//! - **White sampling noise**: with `white_convention = 0` (default) the value is σ per
//!   sample at the IMU rate; with `1` it is a density N, σ per sample = N/√dt. Either way
//!   the equivalent density used by the covariance companion is σ_sample·√dt.
//! - **Datasheet terms** (`noise_model = 1`): ARW, bias instability with its correlation
//!   time, rate random walk and VRW replace the Table 2 rows, converted to the same three
//!   processes by [`crate::imu_spec`].

use crate::earth::{G0_MPS2, Terms};
use crate::math;
use crate::source::{Source, SourceSet};
use model_description::{Parameters, ValueError};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Built-in truth trajectories.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Trajectory {
    /// At rest at the initial point, body aligned with NED (the study).
    Stationary,
    /// Level coordinated turn at constant speed and heading rate.
    CoordinatedTurn {
        /// Ground speed (m/s).
        speed_mps: f64,
        /// Heading rate (rad/s); its sign turns right (+) or left (−).
        rate_rps: f64,
        /// Heading at t = 0 (rad).
        heading0_rad: f64,
    },
    /// Specific force and angular rate supplied sample by sample (FMU inputs).
    External,
}

/// Noise of one sensor triad in SI units (rad/s for gyros, m/s² for accelerometers).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SensorNoise {
    /// Gauss–Markov correlation time τ (s); ∞ is a random walk.
    pub gm_tau_s: f64,
    /// Driving-noise density q (unit/√s).
    pub gm_density: f64,
    /// e^(−dt/τ), derived from `gm_tau_s` and the sample interval: read it with
    /// [`SensorNoise::gm_phi`].
    pub(crate) gm_phi: f64,
    /// σ of the per-sample driving increment, derived from `gm_density`, `gm_tau_s` and the
    /// sample interval: read it with [`SensorNoise::gm_step_sigma`].
    pub(crate) gm_step_sigma: f64,
    /// Steady-state σ = q √(τ/2) (∞ for a random walk).
    pub gm_steady_sigma: f64,
    /// σ of the white noise per sample (unit).
    pub white_sigma_per_sample: f64,
    /// Equivalent white density σ_sample √dt (unit/√s).
    pub white_density: f64,
    /// Constant bias per axis (unit).
    pub const_bias: Vector3<f64>,
    /// σ of the turn-on bias, drawn once per run (unit).
    pub turn_on_sigma: f64,
    /// Scale-factor σ as a fraction.
    pub scale_sigma: f64,
    /// Misalignment σ per off-diagonal element (rad).
    pub misalign_sigma: f64,
    /// Rate random walk density (unit/s/√s).
    pub rrw_density: f64,
    /// σ of the rate-random-walk increment per sample (unit/s).
    pub rrw_step_sigma: f64,
}

impl SensorNoise {
    /// The Gauss–Markov transition factor per sample, e^(−dt/τ) (1 for a random walk).
    pub fn gm_phi(&self) -> f64 {
        self.gm_phi
    }

    /// σ of the Gauss–Markov driving increment per sample (unit of the sensor).
    pub fn gm_step_sigma(&self) -> f64 {
        self.gm_step_sigma
    }
}

/// Everything a run needs, in SI units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelConfig {
    /// Campaign seed; with the run index it selects every random stream.
    pub seed: u64,
    /// IMU sample interval (s).
    pub dt_s: f64,
    /// Initial geodetic latitude (rad).
    pub lat0_rad: f64,
    /// Initial longitude (rad).
    pub lon0_rad: f64,
    /// Initial height above the ellipsoid (m).
    pub height0_m: f64,
    /// The true motion.
    pub trajectory: Trajectory,
    /// Sources switched on (each also needs a non-zero σ to act).
    pub sources: SourceSet,
    /// The Earth-model terms the mechanizations apply.
    pub terms: Terms,
    /// The seeded defect (verification builds only, see [`crate::mutation`]).
    #[cfg(feature = "mutations")]
    #[serde(skip)]
    pub defect: crate::mutation::Defect,
    /// Initial position σ, north/east/down (m).
    pub init_pos_sigma_m: Vector3<f64>,
    /// Initial velocity σ, north/east/down (m/s).
    pub init_vel_sigma_mps: Vector3<f64>,
    /// Roll, pitch, yaw σ (rad).
    pub init_att_sigma_rad: Vector3<f64>,
    /// Start the Gauss–Markov biases in their steady state (else at zero).
    pub gm_start_steady: bool,
    /// Gyro triad noise (rad/s).
    pub gyro: SensorNoise,
    /// Accelerometer triad noise (m/s²).
    pub accel: SensorNoise,
    /// Horizontal alert limit of the FMU outputs (m).
    pub hal_m: f64,
    /// Vertical alert limit of the FMU outputs (m).
    pub val_m: f64,
}

/// Why a configuration was refused.
pub type ConfigError = ValueError;

#[allow(clippy::too_many_arguments)]
fn sensor(
    prefix: &str,
    dt_s: f64,
    unit: f64,
    tau_s: f64,
    drive: f64,
    white: f64,
    gm_convention: i32,
    white_convention: i32,
    const_bias: Vector3<f64>,
    turn_on: f64,
    scale_ppm: f64,
    misalign_mrad: f64,
    rrw: f64,
) -> Result<SensorNoise, ConfigError> {
    let drive = drive * unit;
    let gm_density = match gm_convention {
        0 => drive,
        _ if tau_s.is_infinite() => {
            return Err(ValueError::new(
                format!("{prefix}_gm_tau_s"),
                tau_s,
                "gm_convention = 1 (steady-state σ) needs a finite τ",
            ));
        }
        _ => drive * (2.0 / tau_s).sqrt(),
    };
    let (gm_phi, var_factor) = if tau_s.is_infinite() {
        (1.0, dt_s)
    } else {
        // τ/2 · (1 − e^(−2dt/τ)), with expm1 so small dt/τ loses no digits.
        (
            math::exp(-dt_s / tau_s),
            -0.5 * tau_s * math::expm1(-2.0 * dt_s / tau_s),
        )
    };
    let gm_step_sigma = gm_density * var_factor.sqrt();
    let white_sigma_per_sample = match white_convention {
        0 => white * unit,
        _ => white * unit / dt_s.sqrt(),
    };
    let rrw_density = rrw * unit;
    Ok(SensorNoise {
        gm_tau_s: tau_s,
        gm_density,
        gm_phi,
        gm_step_sigma,
        gm_steady_sigma: gm_density * (0.5 * tau_s).sqrt(),
        white_sigma_per_sample,
        white_density: white_sigma_per_sample * dt_s.sqrt(),
        const_bias: const_bias * unit,
        turn_on_sigma: turn_on * unit,
        scale_sigma: scale_ppm * 1e-6,
        misalign_sigma: misalign_mrad * 1e-3,
        rrw_density,
        rrw_step_sigma: rrw_density * dt_s.sqrt(),
    })
}

/// The random processes of one triad in the table's reading (unit of the Table 2 rows).
struct TriadNoise {
    tau_s: f64,
    drive: f64,
    white: f64,
    rrw: f64,
}

/// Both triads' processes and the reading they are stated in.
struct TableNoise {
    gyro: TriadNoise,
    accel: TriadNoise,
    gm_convention: i32,
    white_convention: i32,
}

/// The noise processes as the table states them: with `noise_model = 0` the Table 2 rows
/// unchanged; with `noise_model = 1` the datasheet terms converted by
/// [`crate::imu_spec::to_processes`] and restated in the density readings
/// (`gm_convention = 0`, `white_convention = 1`), so both models share one discretisation.
fn table_noise(p: &Parameters, dps: f64) -> Result<TableNoise, ConfigError> {
    if p.noise_model == 0 {
        return Ok(TableNoise {
            gyro: TriadNoise {
                tau_s: p.gyro_gm_tau_s,
                drive: p.gyro_gm_drive_dps,
                white: p.gyro_white_dps,
                rrw: p.gyro_rrw_dps_per_rts,
            },
            accel: TriadNoise {
                tau_s: p.accel_gm_tau_s,
                drive: p.accel_gm_drive_g,
                white: p.accel_white_g,
                rrw: p.accel_rrw_g_per_rts,
            },
            gm_convention: p.gm_convention,
            white_convention: p.white_convention,
        });
    }
    if p.gyro_rrw_dps_per_rts != 0.0 {
        return Err(ValueError::new(
            "gyro_rrw_dps_per_rts",
            p.gyro_rrw_dps_per_rts,
            "must be 0 with noise_model = 1: the datasheet's gyro_rrw_deg_h_rth states the rate random walk",
        ));
    }
    let (g, a) = crate::imu_spec::datasheet_processes(p)?;
    let triad = |x: &crate::imu_spec::Processes, unit: f64, rrw: f64| TriadNoise {
        tau_s: x.gm_tau_s,
        drive: x.gm_density() / unit,
        white: x.white_density / unit,
        rrw,
    };
    Ok(TableNoise {
        gyro: triad(&g, dps, g.rrw_density / dps),
        accel: triad(&a, G0_MPS2, p.accel_rrw_g_per_rts),
        gm_convention: 0,
        white_convention: 1,
    })
}

impl ModelConfig {
    /// Converts and checks the table's parameters.
    pub fn new(p: &Parameters) -> Result<Self, ConfigError> {
        Self::with_options(p, SourceSet::ALL, Terms::default())
    }

    /// As [`ModelConfig::new`], with a source mask and the INS's mechanization terms.
    pub fn with_options(
        p: &Parameters,
        sources: SourceSet,
        terms: Terms,
    ) -> Result<Self, ConfigError> {
        p.validate()?;
        let dt_s = 1.0 / p.imu_rate_hz;
        let trajectory = if p.truth_from_inputs {
            Trajectory::External
        } else {
            match p.truth_trajectory {
                0 => Trajectory::Stationary,
                _ => Trajectory::CoordinatedTurn {
                    speed_mps: p.turn_speed_mps,
                    rate_rps: p.turn_rate_dps.to_radians(),
                    heading0_rad: p.turn_heading_deg.to_radians(),
                },
            }
        };
        if !matches!(trajectory, Trajectory::Stationary) && p.latitude_deg.abs() > 89.0 {
            return Err(ValueError::new(
                "latitude_deg",
                p.latitude_deg,
                "a moving truth needs |latitude| <= 89° (longitude is singular at the pole)",
            ));
        }
        for (name, tau) in [
            ("gyro_gm_tau_s", p.gyro_gm_tau_s),
            ("accel_gm_tau_s", p.accel_gm_tau_s),
        ] {
            if p.gm_start_steady && tau.is_infinite() {
                return Err(ValueError::new(
                    name,
                    tau,
                    "gm_start_steady = true needs a finite τ (a random walk has no steady state)",
                ));
            }
        }
        let dps = 1f64.to_radians();
        let noise = table_noise(p, dps)?;
        let gyro = sensor(
            "gyro",
            dt_s,
            dps,
            noise.gyro.tau_s,
            noise.gyro.drive,
            noise.gyro.white,
            noise.gm_convention,
            noise.white_convention,
            Vector3::new(p.gyro_bias_x_dps, p.gyro_bias_y_dps, p.gyro_bias_z_dps),
            p.gyro_turnon_sigma_dps,
            p.gyro_scale_sigma_ppm,
            p.gyro_misalign_sigma_mrad,
            noise.gyro.rrw,
        )?;
        let accel = sensor(
            "accel",
            dt_s,
            G0_MPS2,
            noise.accel.tau_s,
            noise.accel.drive,
            noise.accel.white,
            noise.gm_convention,
            noise.white_convention,
            Vector3::new(p.accel_bias_x_g, p.accel_bias_y_g, p.accel_bias_z_g),
            p.accel_turnon_sigma_g,
            p.accel_scale_sigma_ppm,
            p.accel_misalign_sigma_mrad,
            noise.accel.rrw,
        )?;
        Ok(Self {
            seed: p.seed as u64,
            dt_s,
            lat0_rad: p.latitude_deg.to_radians(),
            lon0_rad: p.longitude_deg.to_radians(),
            height0_m: p.height_m,
            trajectory,
            sources,
            terms,
            #[cfg(feature = "mutations")]
            defect: Default::default(),
            init_pos_sigma_m: Vector3::repeat(p.init_pos_sigma_m),
            init_vel_sigma_mps: Vector3::new(
                p.init_vel_sigma_h_mps,
                p.init_vel_sigma_h_mps,
                p.init_vel_sigma_v_mps,
            ),
            init_att_sigma_rad: Vector3::new(
                p.init_roll_sigma_deg,
                p.init_pitch_sigma_deg,
                p.init_yaw_sigma_deg,
            )
            .map(f64::to_radians),
            gm_start_steady: p.gm_start_steady,
            gyro,
            accel,
            hal_m: p.hal_m,
            val_m: p.val_m,
        })
    }

    /// Whether `source` is on and has a non-zero magnitude.
    pub fn active(&self, source: Source) -> bool {
        if !self.sources.contains(source) {
            return false;
        }
        let nz = |x: f64| x != 0.0;
        let (g, a) = (&self.gyro, &self.accel);
        match source {
            Source::InitPosition => self.init_pos_sigma_m.iter().any(|&x| nz(x)),
            Source::InitVelocity => self.init_vel_sigma_mps.iter().any(|&x| nz(x)),
            Source::InitAttitude => self.init_att_sigma_rad.iter().any(|&x| nz(x)),
            Source::GyroGaussMarkov => nz(g.gm_density),
            Source::GyroWhite => nz(g.white_sigma_per_sample),
            Source::AccelGaussMarkov => nz(a.gm_density),
            Source::AccelWhite => nz(a.white_sigma_per_sample),
            Source::GyroConstBias => g.const_bias.iter().any(|&x| nz(x)),
            Source::AccelConstBias => a.const_bias.iter().any(|&x| nz(x)),
            Source::GyroTurnOn => nz(g.turn_on_sigma),
            Source::AccelTurnOn => nz(a.turn_on_sigma),
            Source::GyroScaleFactor => nz(g.scale_sigma),
            Source::AccelScaleFactor => nz(a.scale_sigma),
            Source::GyroMisalignment => nz(g.misalign_sigma),
            Source::AccelMisalignment => nz(a.misalign_sigma),
            Source::GyroRateRandomWalk => nz(g.rrw_density),
            Source::AccelRateRandomWalk => nz(a.rrw_density),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use model_description::Value;

    #[test]
    fn study_noise_ignores_the_datasheet_rows_and_datasheet_noise_ignores_table_2() {
        let d = ModelConfig::new(&Parameters::default()).unwrap();
        let p = Parameters {
            gyro_arw_deg_rth: 3.0,
            accel_bias_instability_ug: 999.0,
            gyro_bias_corr_time_s: 7.0,
            ..Parameters::default()
        };
        assert_eq!(ModelConfig::new(&p).unwrap(), d);
        // Datasheet mode: the Table 2 rows have no effect; the processes are imu_spec's.
        let mut q = Parameters {
            noise_model: 1,
            ..Parameters::default()
        };
        let a = ModelConfig::new(&q).unwrap();
        q.gyro_gm_drive_dps = 1.0;
        q.accel_white_g = 0.5;
        q.gm_convention = 1;
        assert_eq!(ModelConfig::new(&q).unwrap(), a);
        let (g, acc) = crate::imu_spec::datasheet_processes(&q).unwrap();
        assert!((a.gyro.white_density / g.white_density - 1.0).abs() < 1e-12);
        assert!((a.gyro.gm_steady_sigma / g.gm_sigma - 1.0).abs() < 1e-12);
        assert_eq!(a.gyro.gm_tau_s, g.gm_tau_s);
        assert!((a.accel.white_density / acc.white_density - 1.0).abs() < 1e-12);
        assert!((a.accel.gm_steady_sigma / acc.gm_sigma - 1.0).abs() < 1e-12);
        // Two statements of one rate random walk are refused, by name.
        q.gyro_rrw_dps_per_rts = 1e-4;
        assert_eq!(
            ModelConfig::new(&q).unwrap_err().variable,
            "gyro_rrw_dps_per_rts"
        );
    }

    #[test]
    fn conventions_give_the_documented_discretisation() {
        let mut p = Parameters::default();
        let c = ModelConfig::new(&p).unwrap();
        let (dt, tau, q) = (0.01, p.gyro_gm_tau_s, p.gyro_gm_drive_dps.to_radians());
        assert!((c.gyro.gm_phi - math::exp(-dt / tau)).abs() < 1e-15);
        let var = q * q * tau / 2.0 * (1.0 - math::exp(-2.0 * dt / tau));
        assert!((c.gyro.gm_step_sigma - var.sqrt()).abs() < 1e-15 * var.sqrt().max(1.0));
        // Per-sample white σ is the table value; its density is σ √dt.
        assert!((c.gyro.white_sigma_per_sample - p.gyro_white_dps.to_radians()).abs() < 1e-18);
        assert!((c.accel.white_density - p.accel_white_g * G0_MPS2 * dt.sqrt()).abs() < 1e-15);
        // Steady-state convention: q = σ √(2/τ), so the steady σ equals the table value.
        p.set("gm_convention", Value::Integer(1)).unwrap();
        let s = ModelConfig::new(&p).unwrap();
        assert!((s.accel.gm_steady_sigma - p.accel_gm_drive_g * G0_MPS2).abs() < 1e-15);
        // τ = ∞ is a random walk: φ = 1, increment σ = q √dt — with the density reading only.
        assert!(p.set("gyro_gm_tau_s", Value::Real(f64::INFINITY)).is_ok());
        assert_eq!(ModelConfig::new(&p).unwrap_err().variable, "gyro_gm_tau_s");
        p.set("gm_convention", Value::Integer(0)).unwrap();
        let rw = ModelConfig::new(&p).unwrap();
        assert_eq!(rw.gyro.gm_phi, 1.0);
        assert!((rw.gyro.gm_step_sigma - q * dt.sqrt()).abs() < 1e-18);
        p.set("gm_start_steady", Value::Boolean(true)).unwrap();
        assert_eq!(ModelConfig::new(&p).unwrap_err().variable, "gyro_gm_tau_s");
    }
}
