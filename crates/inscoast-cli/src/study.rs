//! The study's published numbers, in one place.
//!
//! Source: /work/shared/PAPER.md ("Per-source results", "Alert limits used"), which restates
//! Felux, Rippl & Grosch (DLR), "A Robust and Effective GNSS/INS Integration Optimizing Cost
//! and Effort": each source simulated alone, 1000 runs, horizontal error at 20 s. Nothing
//! else in the tool may carry a copy of these numbers.

/// One row of the study's per-source table.
#[derive(Debug, Clone, Copy)]
pub struct StudyRow {
    /// Scenario name ([`inscoast::campaign::Scenario::study`]).
    pub scenario: &'static str,
    /// Mean horizontal error at 20 s (m), if the study gives one.
    pub mean_h_m: Option<f64>,
    /// Maximum horizontal error at 20 s over the 1000 runs (m), if given.
    pub max_h_m: Option<f64>,
    /// What the study says where it gives no mean/max.
    pub note: &'static str,
}

/// PAPER.md, "Per-source results (each source simulated alone, 1000 runs, horizontal error
/// at 20 s)".
pub const STUDY: &[StudyRow] = &[
    StudyRow {
        scenario: "all",
        mean_h_m: None,
        max_h_m: None,
        note: "",
    },
    StudyRow {
        scenario: "init_velocity",
        mean_h_m: Some(0.1),
        max_h_m: Some(0.26),
        note: "",
    },
    StudyRow {
        scenario: "accelerometers",
        mean_h_m: Some(0.25),
        max_h_m: Some(0.78),
        note: "",
    },
    StudyRow {
        scenario: "init_attitude",
        mean_h_m: Some(5.5),
        max_h_m: Some(20.9),
        note: "",
    },
    StudyRow {
        scenario: "gyros",
        mean_h_m: Some(13.1),
        max_h_m: Some(38.3),
        note: "",
    },
    StudyRow {
        scenario: "init_position",
        mean_h_m: None,
        max_h_m: None,
        note: "total position error σ ≈ 1 m, constant",
    },
];

/// The study's row for a scenario.
pub fn row(scenario: &str) -> Option<&'static StudyRow> {
    STUDY.iter().find(|r| r.scenario == scenario)
}

/// Horizontal alert limits (m): 15.3 CAT III (the study's), 17.3 CAT II (ICAO), 40 CAT I.
pub const HORIZONTAL_LIMITS_M: [f64; 3] = [15.3, 17.3, 40.0];
/// Vertical alert limits (m): 5.3 CAT II/III, 10 CAT I.
pub const VERTICAL_LIMITS_M: [f64; 2] = [5.3, 10.0];
/// The study's coasting time (s) and number of runs per scenario.
pub const DURATION_S: f64 = 20.0;
pub const RUNS: u64 = 1000;
