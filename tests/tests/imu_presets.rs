//! IMU presets: synthetic static data from the model reproduces every preset's datasheet
//! terms. For each preset with datasheet values and each sensor, the overlapping Allan
//! deviation of the simulated error (the library's own error model and streams, via
//! `checks::sensor_error_series`) is read
//! - at τ = 1 s, on the −½ slope, against the datasheet ARW / VRW (IEEE 952 reading), and
//! - at the Gauss–Markov peak τ = 1.89 T, against the datasheet's bias-instability floor,
//!
//! each within the 10 %. The 10 % band is an acceptance criterion, not a confidence
//! interval; the test also measures the standard error of each estimate from its independent
//! replicates and requires the band to lie at least Z_BAND standard errors out, so that a
//! correct model fails a comparison with probability below 2·Φ(−Z_BAND) = 1.3e-8 (normal
//! approximation of the replicate mean): with 20 comparisons, 2.7e-7 < ALPHA_IMU_PRESETS.
//!
//! Power: the defect "bias instability read with the wrong convention" (0.664 B instead of
//! B) moves the floor by −34 %, 3.4 bands out; the test that the detector trips on it is
//! below. Missing the 0.618 peak factor (σ = floor) moves it by −38 %; an ARW taken as
//! °/s/√Hz without the factor 60 by a factor 60.

use inscoast::Source;
use inscoast::imu_spec::{self, BiasConvention, PRESETS, Preset};
use inscoast::stats::{Moments, overlapping_allan_variance};
use inscoast_verification::laws::Sensor;
use inscoast_verification::{ALPHA_IMU_PRESETS, Verdict, checks, mc};
use rayon::prelude::*;

const TOLERANCE: f64 = 0.10;
const Z_BAND: f64 = 5.68;
const REPLICATES: u64 = 8;
/// Cluster size of each reading: the reading's τ is M samples.
const M: usize = 100;
/// Samples per replicate: 2000 clusters of M.
const SAMPLES: usize = 200_000;
const COMPARISONS: usize = 20;
const _: () = assert!(COMPARISONS as f64 * 2.7e-8 / 2.0 <= ALPHA_IMU_PRESETS);

const SOURCES: [Source; 6] = [
    Source::GyroWhite,
    Source::GyroGaussMarkov,
    Source::GyroRateRandomWalk,
    Source::AccelWhite,
    Source::AccelGaussMarkov,
    Source::AccelRateRandomWalk,
];

/// Allan deviation at M samples of period 1/rate: the replicates' mean AVAR, its square
/// root, and the relative standard error of that deviation.
fn adev_at(p: &inscoast::Parameters, sensor: Sensor, rate_hz: f64) -> (f64, f64) {
    let mut q = p.clone();
    q.imu_rate_hz = rate_hz;
    q.gm_start_steady = true;
    let cfg = mc::config(&q, &SOURCES);
    let avars: Vec<f64> = (0..REPLICATES)
        .into_par_iter()
        .map(|r| {
            let y = checks::sensor_error_series(&cfg, sensor, r, SAMPLES).0;
            overlapping_allan_variance(&y, M).expect("long enough")
        })
        .collect();
    let mo = Moments::of(&avars);
    let se_avar = mo.std_dev() / (REPLICATES as f64).sqrt();
    (mo.mean.sqrt(), 0.5 * se_avar / mo.mean)
}

/// Datasheet white density, floor and correlation time of one sensor, in SI.
fn sheet(p: &inscoast::Parameters, sensor: Sensor) -> (f64, f64, f64) {
    let s = match sensor {
        Sensor::Gyro => imu_spec::gyro_sheet(p),
        Sensor::Accel => imu_spec::accel_sheet(p),
    };
    let floor = BiasConvention::from_index(p.bias_instability_convention).floor(s.bias_instability);
    (s.white_density, floor, s.corr_time_s)
}

/// One comparison of the synthetic ADEV at `tau_s` (with its standard error) against the
/// datasheet's `term`: within [`TOLERANCE`], and the tolerance at least [`Z_BAND`] SE wide,
/// so that the check can tell the tolerance from the Monte Carlo noise.
fn within_tolerance(
    v: &mut Verdict,
    sensor: Sensor,
    tau_s: f64,
    (adev, se): (f64, f64),
    term: &str,
    datasheet: f64,
) {
    let e = adev / datasheet - 1.0;
    v.check(
        e.abs() <= TOLERANCE && TOLERANCE >= Z_BAND * se,
        format!(
            "{sensor:?} ADEV({tau_s:.1} s) {adev:.4e} vs datasheet {term} {datasheet:.4e}: {:+.1} % (SE {:.2} %, band ≥ {Z_BAND} SE)",
            100.0 * e,
            100.0 * se
        ),
    );
}

/// The preset's datasheet terms against the synthetic Allan deviation; `model` is the
/// parameter set simulated (the preset itself, or a defective reading of it).
fn preset_check(preset: &Preset, model: &inscoast::Parameters) -> Verdict {
    let p = preset.parameters();
    let mut v = Verdict::new(format!("Allan deviation of preset {}", preset.name));
    for sensor in [Sensor::Gyro, Sensor::Accel] {
        let (white, floor, t) = sheet(&p, sensor);
        // ARW / VRW: τ = 1 s = M samples at 100 Hz.
        let adev = adev_at(model, sensor, M as f64);
        within_tolerance(&mut v, sensor, 1.0, adev, "white density", white);
        // Floor at τ_p = 1.89 T = M samples.
        let tau_p = imu_spec::gm_peak().0 * t;
        let adev = adev_at(model, sensor, M as f64 / tau_p);
        within_tolerance(&mut v, sensor, tau_p, adev, "floor", floor);
    }
    v
}

fn sheet_presets() -> impl Iterator<Item = &'static Preset> {
    PRESETS.iter().filter(|p| p.sheet.is_some())
}

#[test]
fn every_preset_reproduces_its_datasheet_arw_vrw_and_bias_floor() {
    assert_eq!(sheet_presets().count() * 4, COMPARISONS);
    let mut all = Verdict::new("IMU presets");
    for preset in sheet_presets() {
        all.merge(preset_check(preset, &preset.parameters()));
    }
    all.assert_passed();
}

#[test]
fn the_check_trips_when_the_bias_instability_is_read_with_the_wrong_convention() {
    // The ADIS16470's "in-run bias stability" is the floor; reading it as the IEEE 952
    // coefficient puts the simulated floor at 0.664 of the datasheet's.
    let preset = imu_spec::preset("adis16470").unwrap();
    let mut wrong = preset.parameters();
    wrong.bias_instability_convention = 1;
    preset_check(preset, &wrong).assert_tripped();
}
