//! Growth laws, one source at a time (issue #4, "Growth laws"): deterministic exactness over
//! 0–20 s and one hour, growth exponents by regression, Gauss–Markov σ(t) and the white/
//! random-walk σ² laws against Monte Carlo, and the vertical-vs-horizontal ratio.
//! Significance levels: see the crate header; each test names its α.

use inscoast::Parameters;
use inscoast::mechanization::Defect;
use inscoast_verification::checks;

#[test]
fn single_deterministic_sources_match_the_short_term_laws_within_0_1_percent() {
    checks::short_term_exactness(&Parameters::default(), Defect::None).assert_passed();
}

#[test]
fn single_deterministic_sources_follow_the_full_schuler_form_over_one_hour() {
    checks::one_hour_schuler(&Parameters::default(), Defect::None).assert_passed();
}
