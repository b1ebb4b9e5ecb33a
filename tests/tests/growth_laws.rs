//! Growth laws, one source at a time: deterministic exactness over
//! 0–20 s and one hour, growth exponents by regression, Gauss–Markov σ(t) and the white/
//! random-walk σ² laws against Monte Carlo, and the vertical-vs-horizontal ratio.
//! Significance levels: see the crate header; each test names its α.

use inscoast::Parameters;
use inscoast::mutation::Defect;
use inscoast_verification::checks;

#[test]
fn single_deterministic_sources_match_the_short_term_laws_within_0_1_percent() {
    checks::short_term_exactness(&Parameters::default(), Defect::None).assert_passed();
}

#[test]
fn single_deterministic_sources_follow_the_full_schuler_form_over_one_hour() {
    checks::one_hour_schuler(&Parameters::default(), Defect::None).assert_passed();
}

use inscoast::Source;
use inscoast_verification::laws;

/// Growth exponents of the eight power-law sources, each α = ALPHA_GROWTH / 8 = 1.25e-5
/// (two-sided Student-t interval of the regression slope, n − 2 = 8 df).
#[test]
fn random_sources_alone_grow_with_their_power_law_exponent() {
    let p = checks::per_source_parameters();
    let sources = [
        Source::InitVelocity,
        Source::InitAttitude,
        Source::AccelTurnOn,
        Source::GyroTurnOn,
        Source::AccelWhite,
        Source::GyroWhite,
        Source::GyroRateRandomWalk,
        Source::AccelRateRandomWalk,
    ];
    assert_eq!(sources.len(), checks::GROWTH_SOURCES);
    let mut all = inscoast_verification::Verdict::new("growth exponents");
    for s in sources {
        let e = laws::growth_exponent(s).expect("power-law source");
        all.merge(checks::growth_exponent(&p, s, e, Defect::None, 400));
    }
    all.assert_passed();
}

/// The slope check has power: white gyro noise is not a rate random walk and vice versa
/// (exponents 2.5 and 3.5 swapped), and a random walk is not white noise.
#[test]
fn growth_exponent_check_rejects_the_wrong_exponent() {
    let p = checks::per_source_parameters();
    checks::growth_exponent(&p, Source::GyroWhite, 3.5, Defect::None, 400).assert_tripped();
    checks::growth_exponent(&p, Source::GyroRateRandomWalk, 2.5, Defect::None, 400)
        .assert_tripped();
    checks::growth_exponent(&p, Source::AccelWhite, 2.0, Defect::None, 400).assert_tripped();
}

/// α: ALPHA_CLOSED_FORM = 1e-4 split evenly over the eleven sources, then over each one's
/// (time, axis) comparisons, each a two-sided χ²(1000) test.
#[test]
fn monte_carlo_variance_matches_the_closed_forms_per_source_and_axis() {
    let p = checks::per_source_parameters();
    let alpha = checks::closed_form_alpha(checks::CLOSED_FORM_SOURCES.len());
    let mut all = inscoast_verification::Verdict::new("Monte Carlo σ² vs PAPER.md laws");
    for s in checks::CLOSED_FORM_SOURCES {
        let n = checks::closed_form_comparisons(&p, s, &checks::CLOSED_FORM_TIMES);
        all.merge(checks::closed_form_variance(
            &p,
            s,
            Defect::None,
            checks::CLOSED_FORM_RUNS,
            &checks::CLOSED_FORM_TIMES,
            alpha,
            n,
        ));
    }
    all.assert_passed();
}

/// Tilt and gyro sources: vertical ≥ 100× below horizontal at 5, 10, 15 s (20 s reported:
/// see `checks::vertical_below_horizontal`); α =
/// ALPHA_VERTICAL / 15 per comparison, the fresh-seed failure probability estimated and
/// checked against it (see `checks::vertical_below_horizontal`).
#[test]
fn tilt_and_gyro_errors_stay_two_orders_lower_vertically() {
    let p = checks::per_source_parameters();
    let alpha = inscoast_verification::ALPHA_VERTICAL / (3 * checks::TILT_AND_GYRO.len()) as f64;
    let mut all = inscoast_verification::Verdict::new("vertical vs horizontal");
    for s in checks::TILT_AND_GYRO {
        all.merge(checks::vertical_below_horizontal(
            &p,
            s,
            Defect::None,
            1000,
            alpha,
        ));
    }
    all.assert_passed();
}
