//! `inscoast imu`: the IMU presets — `list` prints each preset's datasheet terms with where
//! every number comes from and the model processes it converts to; `allan` draws the Allan
//! deviation of synthetic static data from the model per preset, with the datasheet values
//! marked. `--imu NAME` (every command) applies a preset before any `--set`.

use anyhow::{Context as _, Result};
use inscoast::imu_spec::{
    self, BiasConvention, PRESETS, Preset, Processes, Provenance, gm_peak, preset, preset_names,
};
use inscoast::math;
use inscoast::{ModelConfig, Parameters};
use std::fmt::Write as _;

/// Applies the preset `name` to `p`; the error lists the known names.
pub fn apply(name: &str, p: &mut Parameters) -> Result<()> {
    let pr = preset(name).with_context(|| {
        format!(
            "--imu {name}: no such IMU preset (known: {}; `inscoast imu list` shows them)",
            preset_names().join(", ")
        )
    })?;
    pr.apply(p).with_context(|| format!("--imu {name}"))
}

fn mark(p: Provenance) -> &'static str {
    match p {
        Provenance::Datasheet => "",
        Provenance::Derived => "ᵈ",
        Provenance::Secondary => "ˢ",
        Provenance::Assumed => "ᵃ",
    }
}

const DEG: f64 = std::f64::consts::PI / 180.0;
const G: f64 = inscoast::earth::G0_MPS2;

/// Datasheet-equivalent terms of any configuration (°/√h, °/h floor at 1.89 T, m/s/√h, µg).
pub struct DatasheetTerms {
    pub gyro_arw_deg_rth: f64,
    pub gyro_floor_dph: f64,
    pub accel_vrw_mps_rth: f64,
    pub accel_floor_ug: f64,
}

fn floor(x: &Processes) -> f64 {
    if x.gm_sigma > 0.0 && x.gm_tau_s.is_finite() {
        x.allan_deviation(x.floor_tau_s())
    } else {
        0.0
    }
}

/// What a configuration's processes look like in datasheet terms (for the study's Table 2
/// sensor these are computed, not cited).
pub fn equivalent(cfg: &ModelConfig) -> DatasheetTerms {
    let (g, a) = imu_spec::processes_of(cfg);
    DatasheetTerms {
        gyro_arw_deg_rth: g.white_density / DEG * 60.0,
        gyro_floor_dph: floor(&g) / DEG * 3600.0,
        accel_vrw_mps_rth: a.white_density * 60.0,
        accel_floor_ug: floor(&a) / G * 1e6,
    }
}

/// `inscoast imu list`: the preset table and the sources of its numbers.
pub fn list() -> Result<String> {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "IMU presets (`--imu NAME`). Datasheet terms: gyro ARW (°/√h), gyro bias instability (°/h) and its Gauss–Markov correlation time T (s), accelerometer VRW (m/s/√h), accelerometer bias instability (µg) and T (s)."
    );
    let _ = writeln!(
        o,
        "Marks: ᵈ derived from another number of the document, ˢ from a secondary source quoting it, ᵃ assumed (not read from any document here); unmarked: read from the document."
    );
    let _ = writeln!(o);
    let _ = writeln!(
        o,
        "| preset | grade | gyro ARW (°/√h) | gyro BI (°/h) | gyro T (s) | accel VRW (m/s/√h) | accel BI (µg) | accel T (s) | BI read as |"
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|---|---|---|");
    for pr in PRESETS {
        let p = pr.parameters();
        match &pr.sheet {
            Some(s) => {
                let c = |x: imu_spec::Cited| format!("{}{}", x.value, mark(x.provenance));
                let _ = writeln!(
                    o,
                    "| `{}` | {} | {} | {} | {} | {} | {} | {} | {} |",
                    pr.name,
                    pr.grade,
                    c(s.gyro_arw_deg_rth),
                    c(s.gyro_bias_instability_dph),
                    c(s.gyro_bias_corr_time_s),
                    c(s.accel_vrw_mps_rth),
                    c(s.accel_bias_instability_ug),
                    c(s.accel_bias_corr_time_s),
                    match s.convention {
                        BiasConvention::Floor => "floor",
                        BiasConvention::Ieee952Coefficient => "IEEE 952 B",
                    }
                );
            }
            None => {
                let cfg = ModelConfig::new(&p)?;
                let sheet = equivalent(&cfg);
                let _ = writeln!(
                    o,
                    "| `{}` | {} | {:.3}ᶜ | {:.1}ᶜ | {} (τ) | {:.4}ᶜ | {:.0}ᶜ | {} (τ) | (ᶜ computed from Table 2 at {} Hz) |",
                    pr.name,
                    pr.grade,
                    sheet.gyro_arw_deg_rth,
                    sheet.gyro_floor_dph,
                    p.gyro_gm_tau_s,
                    sheet.accel_vrw_mps_rth,
                    sheet.accel_floor_ug,
                    p.accel_gm_tau_s,
                    p.imu_rate_hz
                );
            }
        }
    }
    let _ = writeln!(o);
    let _ = writeln!(o, "Documents and notes:");
    for pr in PRESETS {
        let _ = writeln!(o, "- `{}` ({}): {}.", pr.name, pr.part, pr.document);
        if let Some(s) = &pr.sheet {
            for (name, c) in [
                ("gyro ARW", s.gyro_arw_deg_rth),
                ("gyro BI", s.gyro_bias_instability_dph),
                ("gyro T", s.gyro_bias_corr_time_s),
                ("gyro RRW", s.gyro_rrw_deg_h_rth),
                ("accel VRW", s.accel_vrw_mps_rth),
                ("accel BI", s.accel_bias_instability_ug),
                ("accel T", s.accel_bias_corr_time_s),
            ] {
                if c.provenance != Provenance::Assumed || !c.note.starts_with("not a datasheet") {
                    let _ = writeln!(
                        o,
                        "  - {name} {}{}: {}",
                        c.value,
                        mark(c.provenance),
                        c.note
                    );
                }
            }
        }
    }
    let _ = writeln!(
        o,
        "  (every T: not a datasheet number; chosen so that the Gauss–Markov peak, 1.89 T, lies past the point where the −½ slope falls below the floor.)"
    );
    let _ = writeln!(o);
    let _ = writeln!(
        o,
        "Model processes (noise_model = 1: white density = ARW; Gauss–Markov σ such that the model's Allan deviation at 1.89 T equals the floor; see crates/inscoast/src/imu_spec.rs):"
    );
    let _ = writeln!(
        o,
        "| preset | gyro white (°/s/√Hz) | gyro GM σ (°/h) | gyro floor at τ (s) | accel white (µg/√Hz) | accel GM σ (µg) | accel floor at τ (s) |"
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|---|");
    for pr in PRESETS {
        let cfg = ModelConfig::new(&pr.parameters())?;
        let (g, a) = imu_spec::processes_of(&cfg);
        let _ = writeln!(
            o,
            "| `{}` | {:.3e} | {:.4} | {:.1} | {:.1} | {:.2} | {:.1} |",
            pr.name,
            g.white_density / DEG,
            g.gm_sigma / DEG * 3600.0,
            g.floor_tau_s(),
            a.white_density / G * 1e6,
            a.gm_sigma / G * 1e6,
            a.floor_tau_s()
        );
    }
    Ok(o)
}

/// One simulated Allan-deviation curve: (τ s, ADEV in the datasheet's unit).
pub type Curve = Vec<(f64, f64)>;

/// Static error series of one axis (x) of one sensor, from the library's error model.
fn series(cfg: &ModelConfig, gyro: bool, run: u64, n: usize) -> Vec<f64> {
    use inscoast::ImuErrors;
    use inscoast::mechanization::ImuSample;
    use inscoast::rng::Streams;
    use nalgebra::Vector3;
    let mut streams = Streams::new(cfg.seed, run);
    let mut imu = ImuErrors::new(cfg, &mut streams);
    let zero = ImuSample {
        f_b_mps2: Vector3::zeros(),
        w_ib_b_rps: Vector3::zeros(),
    };
    (0..n)
        .map(|_| {
            let s = imu.corrupt(&zero, cfg, &mut streams);
            if gyro { s.w_ib_b_rps.x } else { s.f_b_mps2.x }
        })
        .collect()
}

/// Everything the Allan figure of one preset shows, in datasheet units (°/h, µg).
pub struct AllanData {
    pub preset: &'static Preset,
    /// Gyro and accelerometer: simulated points, model curve, datasheet ARW/VRW at 1 s and
    /// the floor with its τ.
    pub sensors: [AllanSensor; 2],
}

pub struct AllanSensor {
    pub simulated: Curve,
    pub model: Curve,
    pub white_at_1s: f64,
    pub floor: f64,
    pub floor_tau_s: f64,
    pub unit: &'static str,
}

/// Simulates and evaluates the Allan deviation of every preset (static, x axis, four
/// replicate series per rate).
pub fn allan_data() -> Result<Vec<AllanData>> {
    use rayon::prelude::*;
    PRESETS
        .par_iter()
        .map(|pr| {
            let p = pr.parameters();
            let cfg0 = ModelConfig::new(&p)?;
            let (gp, ap) = imu_spec::processes_of(&cfg0);
            let mk = |gyro: bool| -> Result<AllanSensor> {
                let (proc_, scale, unit) = if gyro {
                    (gp, 3600.0 / DEG, "°/h")
                } else {
                    (ap, 1e6 / G, "µg")
                };
                let tau_p = gm_peak().0 * proc_.gm_tau_s;
                let mut simulated = Vec::new();
                // Fast series (100 Hz) for short τ, slow series (100 samples per τ_p) for long.
                // The study's white noise is a σ per sample at its own rate, so its curve is
                // simulated at that rate only.
                let rates = if pr.sheet.is_some() {
                    vec![100.0, 100.0 / tau_p]
                } else {
                    vec![p.imu_rate_hz]
                };
                for rate in rates {
                    let mut q = p.clone();
                    q.imu_rate_hz = rate;
                    q.gm_start_steady = true;
                    let cfg = ModelConfig::new(&q)?;
                    let n = 100_000;
                    let ys: Vec<Vec<f64>> = (0..4).map(|r| series(&cfg, gyro, r, n)).collect();
                    let ms: Vec<usize> = (0..=30)
                        .map(|i| math::pow(10f64, i as f64 * 0.1).round() as usize)
                        .take_while(|&m| m <= n / 20)
                        .collect();
                    // Every cluster size of a series from one running sum.
                    let per_series: Vec<Vec<Option<f64>>> = ys
                        .iter()
                        .map(|y| inscoast::stats::overlapping_allan_variances(y, &ms))
                        .collect();
                    for (k, &m) in ms.iter().enumerate() {
                        let avar: f64 = per_series.iter().map(|v| v[k].unwrap_or(0.0)).sum::<f64>()
                            / ys.len() as f64;
                        simulated.push((m as f64 / rate, avar.sqrt() * scale));
                    }
                }
                simulated.sort_by(|a, b| a.0.total_cmp(&b.0));
                let lo: f64 = 0.01;
                let hi = simulated.last().map(|x| x.0).unwrap_or(1e4);
                let model = (0..=200)
                    .map(|i| {
                        let t = lo * math::pow(hi / lo, i as f64 / 200.0);
                        (t, proc_.allan_deviation(t) * scale)
                    })
                    .collect();
                let (white, fl, ftau) = match &pr.sheet {
                    Some(_) => {
                        let sheet = if gyro {
                            imu_spec::gyro_sheet(&p)
                        } else {
                            imu_spec::accel_sheet(&p)
                        };
                        let conv = BiasConvention::from_index(p.bias_instability_convention);
                        (
                            sheet.white_density * scale,
                            conv.floor(sheet.bias_instability) * scale,
                            tau_p,
                        )
                    }
                    None => (
                        proc_.white_density * scale,
                        proc_.allan_deviation(tau_p) * scale,
                        tau_p,
                    ),
                };
                Ok(AllanSensor {
                    simulated,
                    model,
                    white_at_1s: white,
                    floor: fl,
                    floor_tau_s: ftau,
                    unit,
                })
            };
            Ok(AllanData {
                preset: pr,
                sensors: [mk(true)?, mk(false)?],
            })
        })
        .collect()
}

/// `inscoast imu` arguments.
#[derive(clap::Args)]
pub struct ImuArgs {
    #[command(subcommand)]
    pub what: ImuCommand,
}

#[derive(clap::Subcommand)]
pub enum ImuCommand {
    /// Every preset: datasheet terms, where each number comes from, the model processes.
    List,
    /// Allan deviation of synthetic static data per preset, datasheet values marked
    /// (allan_presets.png/.svg in DIR).
    Allan {
        /// Directory for the figure (created if missing; its parent must exist).
        #[arg(long, value_name = "DIR")]
        out: std::path::PathBuf,
    },
}

/// Runs `inscoast imu`; returns the text to print.
pub fn run(a: ImuArgs) -> Result<String> {
    match a.what {
        ImuCommand::List => list(),
        ImuCommand::Allan { out } => {
            crate::figures::init_font()?;
            let st = crate::output::Staging::new(&out)?;
            let data = allan_data()?;
            let files = crate::figures_imu::allan_figure(&st.path(""), &data)?;
            let dir = st.commit()?;
            let mut o = String::new();
            for d in &data {
                for (s, name) in d.sensors.iter().zip(["gyro", "accel"]) {
                    let _ = writeln!(
                        o,
                        "{:<10} {name:<5} datasheet white {:.4e} {u}·√s at 1 s, floor {:.4e} {u} at {:.1} s",
                        d.preset.name,
                        s.white_at_1s,
                        s.floor,
                        s.floor_tau_s,
                        u = s.unit
                    );
                }
            }
            let _ = writeln!(o, "wrote {} to {}", files.join(", "), dir.display());
            Ok(o)
        }
    }
}
