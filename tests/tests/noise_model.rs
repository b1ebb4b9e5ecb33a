//! IMU noise model: overlapping Allan deviation of the
//! simulated gyro and accelerometer errors (slope −½ and the white level at short cluster
//! times, the Gauss–Markov hump near τ, slope +½ for rate random walk) and the sample
//! autocorrelation of the Gauss–Markov bias at lag τ.
//!
//! α: ALPHA_NOISE_MODEL = 1e-4 split in ten equal parts of 1e-5 — eight Allan checks (each
//! spreading its part over its cluster times and shape checks) and two autocorrelations.

use inscoast::Source;
use inscoast::mutation::Defect;
use inscoast_verification::laws::Sensor;
use inscoast_verification::{ALPHA_NOISE_MODEL, Verdict, checks};

const PART: f64 = checks::ALLAN_ALPHA;
const REPLICATES: u64 = checks::ALLAN_REPLICATES;
const SAMPLES: usize = checks::ALLAN_SAMPLES;
const _: () = assert!(PART * 10.0 <= ALPHA_NOISE_MODEL);

fn params() -> inscoast::Parameters {
    let mut p = checks::per_source_parameters();
    // Stationary Gauss–Markov from the first sample, so the exact curve applies at once.
    p.gm_start_steady = true;
    p
}

#[test]
fn allan_deviation_of_the_simulated_sensor_errors_matches_the_exact_curves() {
    let p = params();
    let mut all = Verdict::new("Allan deviation");
    for (sensor, white, gm, rrw) in [
        (
            Sensor::Gyro,
            Source::GyroWhite,
            Source::GyroGaussMarkov,
            Source::GyroRateRandomWalk,
        ),
        (
            Sensor::Accel,
            Source::AccelWhite,
            Source::AccelGaussMarkov,
            Source::AccelRateRandomWalk,
        ),
    ] {
        // The study's sensor (white + Gauss–Markov), and each process alone for its shape.
        for sources in [vec![white, gm], vec![white], vec![gm], vec![rrw]] {
            all.merge(checks::allan_deviation(
                &p,
                sensor,
                &sources,
                Defect::None,
                REPLICATES,
                SAMPLES,
                PART,
            ));
        }
    }
    all.assert_passed();
}

#[test]
fn gauss_markov_autocorrelation_at_lag_tau_is_one_over_e() {
    let p = params();
    let mut all = Verdict::new("Gauss–Markov autocorrelation");
    for sensor in [Sensor::Gyro, Sensor::Accel] {
        all.merge(checks::gm_autocorrelation(
            &p,
            sensor,
            Defect::None,
            REPLICATES,
            400_000,
            PART,
        ));
    }
    all.assert_passed();
}
