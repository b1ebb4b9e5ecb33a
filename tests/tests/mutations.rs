//! Mutation section: for each seeded defect of the model the
//! detector that should notice it trips. The detectors are the very functions the pass
//! tests call, with the same tolerances, α, seeds and run counts; here they get a defective
//! model and must return a failed verdict.
//!
//! Seeded defects (`inscoast::mutation::Defect`, INS side only): Coriolis with the
//! wrong sign, gravity 1 % too strong, attitude applied transposed, the Gauss–Markov driving
//! increment without its √dt, every random σ doubled. Plus three √dt mistakes made by hand
//! in a configuration (white noise, rate random walk), to show the variance check catches a
//! √dt error in any noise term. α (power shortfall): each trip is many σ beyond the
//! acceptance region (the outputs list the statistics), within ALPHA_MUTATION = 1e-4.

use inscoast::mutation::Defect;
use inscoast::{ModelConfig, Parameters, Source, SourceSet};
use inscoast_verification::checks;
use inscoast_verification::laws::Sensor;
use inscoast_verification::mc::config_with;
use std::sync::Arc;

fn study() -> Parameters {
    Parameters::default()
}

/// Both deterministic detectors of the mechanization must trip on `defect`.
fn trips_the_perfect_sensor_and_short_term_checks(defect: Defect) {
    checks::perfect_sensors(&study(), defect).assert_tripped();
    checks::short_term_exactness(&study(), defect).assert_tripped();
}

#[test]
fn coriolis_sign_trips_the_perfect_sensor_and_short_term_checks() {
    trips_the_perfect_sensor_and_short_term_checks(Defect::CoriolisSign);
}

#[test]
fn wrong_gravity_trips_the_perfect_sensor_and_vertical_checks() {
    checks::perfect_sensors(&study(), Defect::WrongGravity).assert_tripped();
    let p = checks::per_source_parameters();
    let alpha = inscoast_verification::ALPHA_VERTICAL / (3 * checks::TILT_AND_GYRO.len()) as f64;
    checks::vertical_below_horizontal(&p, Source::InitAttitude, Defect::WrongGravity, 1000, alpha)
        .assert_tripped();
}

#[test]
fn transposed_attitude_trips_the_short_term_and_perfect_sensor_checks() {
    trips_the_perfect_sensor_and_short_term_checks(Defect::TransposedAttitude);
}

#[test]
fn missing_sqrt_dt_in_the_gauss_markov_drive_trips_the_variance_and_allan_checks() {
    let p = checks::per_source_parameters();
    for s in [Source::GyroGaussMarkov, Source::AccelGaussMarkov] {
        let cfg = config_with(&p, &[s], Default::default(), Defect::MissingSqrtDt);
        checks::closed_form_check(&p, &cfg, s, "defect MissingSqrtDt").assert_tripped();
    }
    let mut q = p.clone();
    q.gm_start_steady = true;
    checks::allan_deviation(
        &q,
        Sensor::Gyro,
        &[Source::GyroGaussMarkov],
        Defect::MissingSqrtDt,
        checks::ALLAN_REPLICATES,
        checks::ALLAN_SAMPLES,
        checks::ALLAN_ALPHA,
    )
    .assert_tripped();
}

#[test]
fn doubled_sigma_trips_the_variance_and_allan_checks() {
    let p = checks::per_source_parameters();
    for s in [
        Source::AccelWhite,
        Source::InitAttitude,
        Source::GyroGaussMarkov,
    ] {
        let cfg = config_with(&p, &[s], Default::default(), Defect::DoubledSigma);
        checks::closed_form_check(&p, &cfg, s, "defect DoubledSigma").assert_tripped();
    }
    checks::allan_deviation(
        &p,
        Sensor::Accel,
        &[Source::AccelWhite],
        Defect::DoubledSigma,
        checks::ALLAN_REPLICATES,
        checks::ALLAN_SAMPLES,
        checks::ALLAN_ALPHA,
    )
    .assert_tripped();
}

/// A √dt mistake made by hand in each remaining noise term: white noise given as a density
/// (white_convention = 1) but drawn per sample without its 1/√dt, and a rate random walk
/// stepped without its √dt. The prediction comes from the parameters as documented; the
/// Monte Carlo from the mis-scaled configuration.
#[test]
fn a_sqrt_dt_mistake_in_white_noise_or_random_walk_trips_the_variance_check() {
    let mut p = checks::per_source_parameters();
    p.white_convention = 1;
    p.accel_white_g = 1e-4; // a density in g/√s
    let mut bad =
        ModelConfig::with_options(&p, SourceSet::of(&[Source::AccelWhite]), Default::default())
            .expect("valid");
    assert!(
        (bad.accel.white_sigma_per_sample - 1e-4 * 9.806_65 / bad.dt_s.sqrt()).abs() < 1e-12,
        "library applies 1/√dt"
    );
    bad.accel.white_sigma_per_sample *= bad.dt_s.sqrt();
    checks::closed_form_check(
        &p,
        &Arc::new(bad),
        Source::AccelWhite,
        "white σ missing 1/√dt",
    )
    .assert_tripped();

    let p = checks::per_source_parameters();
    let mut bad = ModelConfig::with_options(
        &p,
        SourceSet::of(&[Source::GyroRateRandomWalk]),
        Default::default(),
    )
    .expect("valid");
    bad.gyro.rrw_step_sigma /= bad.dt_s.sqrt();
    checks::closed_form_check(
        &p,
        &Arc::new(bad),
        Source::GyroRateRandomWalk,
        "random-walk step missing √dt",
    )
    .assert_tripped();

    // The same checks pass on the correct configurations (so the trips are the mistakes').
    let mut p = checks::per_source_parameters();
    p.white_convention = 1;
    p.accel_white_g = 1e-4;
    let good = config_with(&p, &[Source::AccelWhite], Default::default(), Defect::None);
    checks::closed_form_check(&p, &good, Source::AccelWhite, "white, density convention")
        .assert_passed();
}
