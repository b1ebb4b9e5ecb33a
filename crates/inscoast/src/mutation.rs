//! Seeded model defects, compiled only with the `mutations` feature: the verification suite
//! turns it on to show that its detectors see errors of a stated size. No release build of
//! the CLI or the FMU enables it (`cargo build -p inscoast-cli`, `cargo xtask fmu`), so the
//! shipped binaries cannot carry a defect.
//!
//! A defect enters through the production code path: [`ModelConfig::with_defect`] converts
//! the parameters as the model does and then applies the defect, and the INS step reads it
//! from the configuration (the truth never sees it).

use crate::config::{ConfigError, ModelConfig};
use crate::earth::Terms;
use crate::source::SourceSet;
use model_description::{Parameters, Value};

/// One seeded defect of the INS side. `None` is the model.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Defect {
    /// The model, no defect.
    #[default]
    None,
    /// Coriolis term with the wrong sign.
    CoriolisSign,
    /// Coriolis term at half its size (ω_ie instead of 2 ω_ie).
    CoriolisHalved,
    /// Gravity 1 % too strong.
    WrongGravity,
    /// Specific force resolved with C_n^b instead of C_b^n.
    TransposedAttitude,
    /// Gauss–Markov driving increment drawn without its √dt (the density read as a
    /// per-step σ).
    MissingSqrtDt,
    /// Every random σ doubled.
    DoubledSigma,
    /// The named parameters (of the variable table) multiplied by the factor inside the
    /// conversion, e.g. a σ 5 % too large or a τ 10 % too short.
    Scaled(&'static [&'static str], f64),
}

/// The random σ parameters [`Defect::DoubledSigma`] doubles beyond the study's ten
/// ([`model_description::STUDY_SIGMAS`]).
const MORE_RANDOM_SIGMAS: [&str; 8] = [
    "gyro_turnon_sigma_dps",
    "accel_turnon_sigma_g",
    "gyro_scale_sigma_ppm",
    "accel_scale_sigma_ppm",
    "gyro_misalign_sigma_mrad",
    "accel_misalign_sigma_mrad",
    "gyro_rrw_dps_per_rts",
    "accel_rrw_g_per_rts",
];

fn scale(p: &mut Parameters, name: &str, k: f64) {
    let v = match p.get(name) {
        Some(Value::Real(x)) => x,
        other => panic!("seeded defect names {name:?}, not a real parameter ({other:?})"),
    };
    p.set(name, Value::Real(v * k))
        .unwrap_or_else(|e| panic!("seeded defect leaves the table's range: {e}"));
}

impl ModelConfig {
    /// As [`ModelConfig::with_options`], with a seeded defect.
    pub fn with_defect(
        p: &Parameters,
        sources: SourceSet,
        terms: Terms,
        defect: Defect,
    ) -> Result<Self, ConfigError> {
        let mut q = p.clone();
        match defect {
            Defect::DoubledSigma => {
                for name in model_description::STUDY_SIGMAS
                    .iter()
                    .chain(&MORE_RANDOM_SIGMAS)
                {
                    scale(&mut q, name, 2.0);
                }
            }
            Defect::Scaled(names, k) => {
                for name in names {
                    scale(&mut q, name, k);
                }
            }
            _ => {}
        }
        let mut cfg = Self::with_options(&q, sources, terms)?;
        if defect == Defect::MissingSqrtDt {
            let s = cfg.dt_s.sqrt();
            cfg.gyro.gm_step_sigma /= s;
            cfg.accel.gm_step_sigma /= s;
        }
        cfg.defect = defect;
        Ok(cfg)
    }
}
