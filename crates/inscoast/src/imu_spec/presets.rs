//! The IMU presets: one table of datasheet terms, each number with where it comes from, and
//! how a preset is written into the table's parameters. One concern, a long table.

use super::BiasConvention;
use model_description::{Parameters, Value, ValueError};
use serde::Serialize;

/// Where a preset's number comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Provenance {
    /// Read from the primary document named in [`Preset::document`].
    Datasheet,
    /// Computed from another number of the primary document (the note says how).
    Derived,
    /// Read from a secondary source that quotes the primary document (the note names it).
    Secondary,
    /// Not read from any document here: an assumption, stated as such.
    Assumed,
}

/// One number of a preset, in the table's unit, with its provenance.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Cited {
    /// The number, in the table's unit.
    pub value: f64,
    /// Where it comes from.
    pub provenance: Provenance,
    /// What the source says about it (empty: nothing to add).
    pub note: &'static str,
}

const fn ds(value: f64, note: &'static str) -> Cited {
    Cited {
        value,
        provenance: Provenance::Datasheet,
        note,
    }
}
const fn derived(value: f64, note: &'static str) -> Cited {
    Cited {
        value,
        provenance: Provenance::Derived,
        note,
    }
}
const fn secondary(value: f64, note: &'static str) -> Cited {
    Cited {
        value,
        provenance: Provenance::Secondary,
        note,
    }
}
const fn assumed(value: f64, note: &'static str) -> Cited {
    Cited {
        value,
        provenance: Provenance::Assumed,
        note,
    }
}

/// The datasheet terms of a preset, in the table's units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SheetValues {
    /// Gyro angle random walk (°/√h).
    pub gyro_arw_deg_rth: Cited,
    /// Gyro bias instability (°/h).
    pub gyro_bias_instability_dph: Cited,
    /// Gyro bias correlation time (s).
    pub gyro_bias_corr_time_s: Cited,
    /// Gyro rate random walk (°/h/√h).
    pub gyro_rrw_deg_h_rth: Cited,
    /// Accelerometer velocity random walk (m/s/√h).
    pub accel_vrw_mps_rth: Cited,
    /// Accelerometer bias instability (µg).
    pub accel_bias_instability_ug: Cited,
    /// Accelerometer bias correlation time (s).
    pub accel_bias_corr_time_s: Cited,
    /// How the bias instabilities are read.
    pub convention: BiasConvention,
}

/// A named IMU.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Preset {
    /// `--imu NAME`.
    pub name: &'static str,
    /// Grade (consumer, industrial, tactical, …).
    pub grade: &'static str,
    /// Manufacturer and part.
    pub part: &'static str,
    /// Document and revision the numbers are taken from (or why none is).
    pub document: &'static str,
    /// `None`: the study's Table 2 (`noise_model = 0`, the table's defaults).
    pub sheet: Option<SheetValues>,
}

const T_NOT_GIVEN: &str = "not a datasheet number; chosen so that the Gauss–Markov peak (1.89 T) lies past the point where the −½ slope falls below the floor";
const RRW_NONE: &str = "not specified in the document";

/// Every preset, from the study's sensor to a navigation-grade reference.
pub const PRESETS: &[Preset] = &[
    Preset {
        name: "study",
        grade: "study (Table 2)",
        part: "DLR study, Table 2 sigmas, calibrated τ",
        document: "Felux, Rippl & Grosch (DLR), Table 2; τ from `inscoast calibrate`",
        sheet: None,
    },
    Preset {
        name: "mti-1",
        grade: "consumer MEMS",
        part: "Xsens MTi-1 module",
        document: "Xsens MTi-1 datasheet not available here; values from the sensor table of Trans. Aerospace Research 2023, DOI 10.2478/tar-2023-0022 (\"Characteristics of IMU Xsens MTi-1 sensors\")",
        sheet: Some(SheetValues {
            gyro_arw_deg_rth: secondary(0.42, "noise density 0.007 °/s/√Hz × 60"),
            gyro_bias_instability_dph: secondary(10.0, "\"zero offset instability\" 10 °/h"),
            gyro_bias_corr_time_s: assumed(100.0, T_NOT_GIVEN),
            gyro_rrw_deg_h_rth: assumed(0.0, RRW_NONE),
            accel_vrw_mps_rth: secondary(0.0706, "noise density 120 µg/√Hz × 5.884e-4"),
            accel_bias_instability_ug: secondary(30.0, "\"zero offset instability\" 0.03 mg"),
            accel_bias_corr_time_s: assumed(100.0, T_NOT_GIVEN),
            convention: BiasConvention::Floor,
        }),
    },
    Preset {
        name: "adis16470",
        grade: "industrial MEMS",
        part: "Analog Devices ADIS16470",
        document: "ADIS16470 data sheet Rev. C (2019), page 1 features; the specification table (ARW and VRW rows) could not be read here",
        sheet: Some(SheetValues {
            gyro_arw_deg_rth: derived(
                0.48,
                "rate noise density 0.008 °/s/√Hz (page 1) × 60; the table's ARW row was not read",
            ),
            gyro_bias_instability_dph: ds(8.0, "\"8 °/hr in run bias stability\" (page 1)"),
            gyro_bias_corr_time_s: assumed(100.0, T_NOT_GIVEN),
            gyro_rrw_deg_h_rth: assumed(0.0, RRW_NONE),
            accel_vrw_mps_rth: assumed(
                0.037,
                "VRW row not read here; 0.037 m/s/√h assumed (ADIS1647x class)",
            ),
            accel_bias_instability_ug: ds(13.0, "\"13 μg in run bias stability\" (page 1)"),
            accel_bias_corr_time_s: assumed(100.0, T_NOT_GIVEN),
            convention: BiasConvention::Floor,
        }),
    },
    Preset {
        name: "adis16505",
        grade: "industrial MEMS",
        part: "Analog Devices ADIS16505-1 (x, y axes)",
        document: "ADIS16505 data sheet, page 1 features (revision letter not legible in the copy read here); VRW not read",
        sheet: Some(SheetValues {
            gyro_arw_deg_rth: ds(
                0.13,
                "\"0.13 °/√hr angular random walk, x-axis and y-axis, 1σ\" (page 1)",
            ),
            gyro_bias_instability_dph: ds(
                2.3,
                "\"2.3 °/hr in-run bias stability (ADIS16505-1)\" (page 1)",
            ),
            gyro_bias_corr_time_s: assumed(200.0, T_NOT_GIVEN),
            gyro_rrw_deg_h_rth: assumed(0.0, RRW_NONE),
            accel_vrw_mps_rth: assumed(0.04, "VRW not read here; 0.04 m/s/√h assumed"),
            accel_bias_instability_ug: ds(
                2.7,
                "\"26.5 μm/sec² in-run bias stability (x-axis and y-axis)\" (page 1) = 2.7 µg",
            ),
            accel_bias_corr_time_s: assumed(3000.0, T_NOT_GIVEN),
            convention: BiasConvention::Floor,
        }),
    },
    Preset {
        name: "stim300",
        grade: "tactical",
        part: "Safran Sensonor STIM300 (10 g accelerometers)",
        document: "STIM300 datasheet revision 9 not available here; values as quoted from it by NavToolkit (IS4S), `stim300_model` documentation. An HG4930-class preset was intended, but no HG4930 numbers could be read here",
        sheet: Some(SheetValues {
            gyro_arw_deg_rth: secondary(0.15, "ARW 0.15 °/√h"),
            gyro_bias_instability_dph: secondary(0.5, "gyro bias instability 0.5 °/h"),
            gyro_bias_corr_time_s: assumed(2000.0, T_NOT_GIVEN),
            gyro_rrw_deg_h_rth: assumed(0.0, RRW_NONE),
            accel_vrw_mps_rth: secondary(0.06, "VRW 0.06 m/s/√h"),
            accel_bias_instability_ug: secondary(50.0, "accelerometer bias instability 0.05 mg"),
            accel_bias_corr_time_s: assumed(100.0, T_NOT_GIVEN),
            convention: BiasConvention::Floor,
        }),
    },
    Preset {
        name: "hg9900",
        grade: "navigation",
        part: "Honeywell HG9900 (ring-laser gyro IMU)",
        document: "Honeywell brochure N61-1638-000-000 not available here; values as quoted from it by NavToolkit (IS4S), `hg9900_model` documentation",
        sheet: Some(SheetValues {
            gyro_arw_deg_rth: secondary(0.002, "ARW 0.002 °/√h (max)"),
            gyro_bias_instability_dph: secondary(0.0035, "gyro bias 0.0035 °/h, used as the floor"),
            gyro_bias_corr_time_s: assumed(7200.0, T_NOT_GIVEN),
            gyro_rrw_deg_h_rth: assumed(0.0, RRW_NONE),
            accel_vrw_mps_rth: assumed(
                0.003,
                "the brochure lists no VRW (NavToolkit: \"none listed\"); 0.003 m/s/√h assumed",
            ),
            accel_bias_instability_ug: secondary(
                25.0,
                "accelerometer bias 25 µg, used as the floor (an upper bound on the in-run part)",
            ),
            accel_bias_corr_time_s: assumed(3600.0, T_NOT_GIVEN),
            convention: BiasConvention::Floor,
        }),
    },
];

/// A preset by `--imu` name.
pub fn preset(name: &str) -> Option<&'static Preset> {
    PRESETS.iter().find(|p| p.name == name)
}

/// The names of every preset, for error messages.
pub fn preset_names() -> Vec<&'static str> {
    PRESETS.iter().map(|p| p.name).collect()
}

impl Preset {
    /// Writes the preset into `p`: `noise_model` and the datasheet terms (a `sheet` preset),
    /// or `noise_model = 0` and the table's Table 2 defaults (the study). Other parameters
    /// (initial errors, turn-on biases, rate, limits) are left as they are: the study takes
    /// the null shift as calibrated, and the presets do the same.
    pub fn apply(&self, p: &mut Parameters) -> Result<(), ValueError> {
        match &self.sheet {
            None => {
                let d = Parameters::default();
                for name in [
                    "gyro_gm_tau_s",
                    "gyro_gm_drive_dps",
                    "gyro_white_dps",
                    "accel_gm_tau_s",
                    "accel_gm_drive_g",
                    "accel_white_g",
                    "gm_convention",
                    "white_convention",
                    "noise_model",
                ] {
                    p.set(name, d.get(name).expect("table row"))?;
                }
            }
            Some(s) => {
                p.set("noise_model", Value::Integer(1))?;
                for (name, c) in [
                    ("gyro_arw_deg_rth", s.gyro_arw_deg_rth),
                    ("gyro_bias_instability_dph", s.gyro_bias_instability_dph),
                    ("gyro_bias_corr_time_s", s.gyro_bias_corr_time_s),
                    ("gyro_rrw_deg_h_rth", s.gyro_rrw_deg_h_rth),
                    ("accel_vrw_mps_rth", s.accel_vrw_mps_rth),
                    ("accel_bias_instability_ug", s.accel_bias_instability_ug),
                    ("accel_bias_corr_time_s", s.accel_bias_corr_time_s),
                ] {
                    p.set(name, Value::Real(c.value))?;
                }
                let conv = match s.convention {
                    BiasConvention::Floor => 0,
                    BiasConvention::Ieee952Coefficient => 1,
                };
                p.set("bias_instability_convention", Value::Integer(conv))?;
            }
        }
        Ok(())
    }

    /// The table's parameters with this preset applied to the defaults.
    pub fn parameters(&self) -> Parameters {
        let mut p = Parameters::default();
        self.apply(&mut p).expect("presets pass the table's ranges");
        p
    }
}
