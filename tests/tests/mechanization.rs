//! The mechanization itself: perfect sensors
//! and a perfect initial state stay on truth, stationary and in the coordinated turn; the
//! truth mechanization converges to the turn's RK4 reference at second order; dropping the
//! Coriolis term, the transport rate or the gravity height correction from the INS leaves the
//! error each term's size predicts. All deterministic: no α.

use inscoast::Parameters;
use inscoast::mutation::Defect;
use inscoast_verification::checks::{self, Term};

#[test]
fn perfect_sensors_and_initial_state_stay_on_truth() {
    checks::perfect_sensors(&Parameters::default(), Defect::None).assert_passed();
}

/// The truth mechanization's own error in the 60 m/s, 3 °/s turn, against the RK4 reference:
/// second order in the step, so halving dt quarters it. Measured at 100, 200 and 400 Hz;
/// the ratio of successive errors at 20 s must lie in [3, 5] (first order would give 2,
/// third 8).
#[test]
fn turn_truth_mechanization_converges_at_second_order() {
    let mut errs = Vec::new();
    for rate in [100.0, 200.0, 400.0] {
        let p = Parameters {
            truth_trajectory: 1,
            imu_rate_hz: rate,
            ..Parameters::default()
        };
        let e = checks::perfect_sensor_errors(&p, Defect::None, &[20.0, 3600.0]);
        let (a, b) = (
            e[0].truth_vs_reference_m.norm(),
            e[1].truth_vs_reference_m.norm(),
        );
        println!(
            "{rate:>5} Hz: |truth − RK4 reference| = {a:.3e} m at 20 s, {b:.3e} m at 1 h (vertical {:.3e} m)",
            e[1].truth_vs_reference_m.z
        );
        errs.push(a);
    }
    for w in errs.windows(2) {
        let r = w[0] / w[1];
        assert!(
            (3.0..=5.0).contains(&r),
            "halving dt should quarter the error, ratio {r:.2} ({errs:?})"
        );
    }
}

#[test]
fn dropping_coriolis_leaves_its_predicted_error() {
    checks::dropped_term(&Parameters::default(), Term::Coriolis).assert_passed();
}

#[test]
fn dropping_the_transport_rate_leaves_its_predicted_error() {
    checks::dropped_term(&Parameters::default(), Term::TransportRate).assert_passed();
}

#[test]
fn dropping_the_gravity_height_correction_leaves_its_predicted_error() {
    checks::dropped_term(&Parameters::default(), Term::GravityHeightCorrection).assert_passed();
}

/// The height-correction term is the free-air gradient: at 1000 m it is 2g/a · h within 1 %
/// (the exact WGS-84 gradient adds the flattening and rotation terms, ≈ 0.5 %).
#[test]
fn the_height_correction_is_the_free_air_gradient() {
    let p = Parameters::default();
    let (_, size) = checks::dropped_term_prediction(&p, Term::GravityHeightCorrection, 1.0);
    let site = inscoast_verification::laws::Site::of(&p);
    let free_air = 2.0 * site.g_mps2 / inscoast::earth::A_M * p.height_m;
    let r = size / free_air - 1.0;
    println!("Δg = {size:.6e} m/s², 2g/a·h = {free_air:.6e} m/s², ratio − 1 = {r:.2e}");
    assert!(r.abs() < 1e-2, "{r}");
}
