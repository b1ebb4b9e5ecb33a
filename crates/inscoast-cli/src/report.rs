//! Reports of campaign results: the printed tables, `summary.json` and the CSV time series.
//! Numbers are taken from the engine's streamed statistics only.

use crate::study;
use inscoast::campaign::{Axis, CampaignStats, Component, Crossing, Scenario, TimeStats};
use inscoast::stats::{JarqueBera, Moments};
use inscoast::{ModelConfig, Source};
use serde::Serialize;
use std::fmt::Write as _;
use std::sync::Arc;

/// Significance level of the printed Jarque–Bera decisions.
pub const JB_ALPHA: f64 = 0.05;

/// Percentiles of the bands (CSV, figures).
pub const BANDS: [f64; 3] = [0.05, 0.5, 0.95];

/// One scenario's configuration and statistics.
pub struct ScenarioResult {
    pub scenario: Scenario,
    pub cfg: Arc<ModelConfig>,
    pub stats: CampaignStats,
}

/// An unsigned error (horizontal or |down|) over the runs at one time (m).
#[derive(Serialize)]
pub struct Distribution {
    /// Mean over the runs (m).
    pub mean_m: f64,
    /// Root mean square (m).
    pub rms_m: f64,
    /// Standard deviation (m).
    pub std_m: f64,
    /// Smallest run (m).
    pub min_m: f64,
    /// Largest run (m).
    pub max_m: f64,
    /// 5 %, 50 %, 95 % percentiles from the log-binned histogram (≤ 3.1 % bin width).
    pub p05_m: f64,
    /// Median (m), from the histogram as `p05_m`.
    pub p50_m: f64,
    /// 95 % percentile (m), from the histogram as `p05_m`.
    pub p95_m: f64,
}

/// A signed error component (north, east or down) over the runs at one time (m).
#[derive(Serialize)]
pub struct SignedErrorStats {
    /// Mean over the runs (m).
    pub mean_m: f64,
    /// Standard deviation (m).
    pub std_m: f64,
    /// Root mean square (m).
    pub rms_m: f64,
    /// Most negative run (m).
    pub min_m: f64,
    /// Most positive run (m).
    pub max_m: f64,
}

/// The Jarque–Bera normality test of one component at the final time.
#[derive(Serialize)]
pub struct JarqueBeraReport {
    /// The JB statistic n/6 (S² + (K − 3)²/4).
    pub statistic: f64,
    /// Its asymptotic χ²(2) p-value.
    pub p_value: f64,
    /// `p_value` below `jarque_bera_alpha` (0.05).
    pub reject_at_5_percent: bool,
    /// Urzúa's small-sample corrected statistic.
    pub statistic_urzua: f64,
    /// Its p-value.
    pub p_value_urzua: f64,
    /// Sample skewness S.
    pub skewness: f64,
    /// Sample kurtosis K (3 for a normal distribution).
    pub kurtosis: f64,
}

/// First crossings of one alert limit.
#[derive(Serialize)]
pub struct CrossingReport {
    /// `horizontal` or `vertical`.
    pub axis: &'static str,
    /// The alert limit (m).
    pub limit_m: f64,
    /// Time (s) at which the first run exceeded the limit; `null`: never.
    pub first_time_s: Option<f64>,
    /// Index of that run; `null`: never.
    pub first_run: Option<u64>,
    /// Runs that exceeded the limit at some sample by the final time.
    pub runs_crossed: u64,
}

/// The study's published numbers for a scenario (PAPER.md).
#[derive(Serialize)]
pub struct StudyReport {
    /// Mean horizontal error at 20 s (m); `null`: not given.
    pub mean_h_m: Option<f64>,
    /// Largest horizontal error at 20 s (m); `null`: not given.
    pub max_h_m: Option<f64>,
    /// The study's remark on this scenario, if any (empty otherwise).
    pub note: &'static str,
}

/// One scenario of `summary.json`.
#[derive(Serialize)]
pub struct ScenarioSummary {
    /// Short name (`all`, `gyros`, …; for `campaign`, the selection).
    pub name: String,
    /// Label of the tables and figures.
    pub label: String,
    /// Sources switched on in this scenario that also have a non-zero magnitude.
    pub active_sources: Vec<&'static str>,
    /// Monte Carlo runs.
    pub runs: u64,
    /// The final time (s).
    pub final_time_s: f64,
    /// Horizontal error √(N² + E²) at the final time.
    pub horizontal_final: Distribution,
    /// |down error| at the final time.
    pub vertical_final: Distribution,
    /// North error at the final time.
    pub north_final: SignedErrorStats,
    /// East error at the final time.
    pub east_final: SignedErrorStats,
    /// Down error at the final time.
    pub down_final: SignedErrorStats,
    /// `[name, test]` pairs for north, east and down at the final time.
    pub jarque_bera_final: [(&'static str, JarqueBeraReport); 3],
    /// 3-D RMS position error √(rms_N² + rms_E² + rms_D²) at t = 0 and at the final time (m).
    pub rms_3d_initial_m: f64,
    /// 3-D RMS position error at the final time (m).
    pub rms_3d_final_m: f64,
    /// One entry per alert limit, horizontal first.
    pub crossings: Vec<CrossingReport>,
    /// The study's numbers for this scenario (PAPER.md).
    pub study: Option<StudyReport>,
}

fn distribution(t: &TimeStats, c: Component) -> Distribution {
    let m = t.get(c);
    let q = |p| match c {
        Component::Vertical => t.vertical_quantile_m(p),
        _ => t.horizontal_quantile_m(p),
    };
    Distribution {
        mean_m: m.mean,
        rms_m: m.rms(),
        std_m: m.std_dev(),
        min_m: m.min,
        max_m: m.max,
        p05_m: q(0.05),
        p50_m: q(0.5),
        p95_m: q(0.95),
    }
}

/// √(rms_N² + rms_E² + rms_D²) (m).
pub fn rms_3d(t: &TimeStats) -> f64 {
    [Component::North, Component::East, Component::Down]
        .iter()
        .map(|&c| t.get(c).mean_square())
        .sum::<f64>()
        .sqrt()
}

fn signed(m: &Moments) -> SignedErrorStats {
    SignedErrorStats {
        mean_m: m.mean,
        std_m: m.std_dev(),
        rms_m: m.rms(),
        min_m: m.min,
        max_m: m.max,
    }
}

fn jarque_bera_report(j: &JarqueBera) -> JarqueBeraReport {
    JarqueBeraReport {
        statistic: j.statistic,
        p_value: j.p_value,
        reject_at_5_percent: j.rejects(JB_ALPHA),
        statistic_urzua: j.statistic_urzua,
        p_value_urzua: j.p_value_urzua,
        skewness: j.skewness,
        kurtosis: j.kurtosis,
    }
}

fn crossing(c: &Crossing) -> CrossingReport {
    CrossingReport {
        axis: match c.axis {
            Axis::Horizontal => "horizontal",
            Axis::Vertical => "vertical",
        },
        limit_m: c.limit_m,
        first_time_s: c.first_time_s(),
        first_run: c.first_run(),
        runs_crossed: c.runs_crossed,
    }
}

impl ScenarioResult {
    pub fn summary(&self) -> ScenarioSummary {
        let st = &self.stats;
        let f = st.final_stats();
        let [n, e, d] = st.final_jarque_bera();
        ScenarioSummary {
            name: self.scenario.name.clone(),
            label: self.scenario.label.clone(),
            active_sources: self
                .scenario
                .sources
                .iter()
                .filter(|s| self.cfg.active(*s))
                .map(Source::name)
                .collect(),
            runs: st.runs,
            final_time_s: st.final_time_s(),
            horizontal_final: distribution(f, Component::Horizontal),
            vertical_final: distribution(f, Component::Vertical),
            north_final: signed(f.get(Component::North)),
            east_final: signed(f.get(Component::East)),
            down_final: signed(f.get(Component::Down)),
            jarque_bera_final: [
                ("north", jarque_bera_report(&n)),
                ("east", jarque_bera_report(&e)),
                ("down", jarque_bera_report(&d)),
            ],
            rms_3d_initial_m: rms_3d(&st.series[0]),
            rms_3d_final_m: rms_3d(f),
            crossings: st.crossings.iter().map(crossing).collect(),
            study: study::row(&self.scenario.name).map(|r| StudyReport {
                mean_h_m: r.mean_h_m,
                max_h_m: r.max_h_m,
                note: r.note,
            }),
        }
    }

    /// CSV time series: per output time, horizontal and vertical (|D|) mean, RMS, 5/50/95 %
    /// percentiles and max, and the signed N/E/D mean and σ.
    pub fn csv(&self) -> String {
        let mut s = String::from(CSV_HEADER);
        for t in &self.stats.series {
            s.push_str(&csv_row(t));
        }
        s
    }
}

/// The header line of the CSV time series.
pub const CSV_HEADER: &str = "time_s,h_mean_m,h_rms_m,h_p05_m,h_p50_m,h_p95_m,h_max_m,\
     v_mean_m,v_rms_m,v_p05_m,v_p50_m,v_p95_m,v_max_m,\
     n_mean_m,n_std_m,e_mean_m,e_std_m,d_mean_m,d_std_m\n";

/// One line of the CSV time series (see [`ScenarioResult::csv`]); NaN is an empty cell.
pub fn csv_row(t: &TimeStats) -> String {
    let h = t.get(Component::Horizontal);
    let v = t.get(Component::Vertical);
    let mut row = vec![t.time_s, h.mean, h.rms()];
    row.extend(BANDS.map(|p| t.horizontal_quantile_m(p)));
    row.extend([h.max, v.mean, v.rms()]);
    row.extend(BANDS.map(|p| t.vertical_quantile_m(p)));
    row.push(v.max);
    for c in [Component::North, Component::East, Component::Down] {
        let m = t.get(c);
        row.extend([m.mean, m.std_dev()]);
    }
    let cells: Vec<String> = row
        .iter()
        .map(|x| {
            if x.is_nan() {
                String::new()
            } else {
                format!("{x}")
            }
        })
        .collect();
    let mut s = cells.join(",");
    s.push('\n');
    s
}

/// `x` with `digits` decimals, or a dash where there is none.
pub fn optional_number(x: Option<f64>, digits: usize) -> String {
    x.map_or("—".into(), |v| format!("{v:.digits$}"))
}

fn first_crossing(c: &Crossing) -> String {
    match (c.first_time_s(), c.first_run()) {
        (Some(t), Some(r)) => format!("{t:.2} s (run {r})"),
        _ => "never".into(),
    }
}

/// The side-by-side tables of `inscoast reproduce`.
pub fn tables(results: &[ScenarioResult]) -> String {
    let mut o = String::new();
    let t = results.first().map_or(0.0, |r| r.stats.final_time_s());
    let _ = writeln!(
        o,
        "Horizontal error at {t} s (m) — study (PAPER.md) vs inscoast"
    );
    let _ = writeln!(
        o,
        "{:<18} {:>10} {:>10} {:>10} {:>10} {:>9} {:>9} {:>9}",
        "scenario", "study mean", "mean", "study max", "max", "min", "p50", "p95"
    );
    for r in results {
        let f = r.stats.final_stats();
        let h = f.get(Component::Horizontal);
        let row = study::row(&r.scenario.name);
        let _ = writeln!(
            o,
            "{:<18} {:>10} {:>10.3} {:>10} {:>10.3} {:>9.3} {:>9.3} {:>9.3}",
            r.scenario.label,
            optional_number(row.and_then(|r| r.mean_h_m), 2),
            h.mean,
            optional_number(row.and_then(|r| r.max_h_m), 2),
            h.max,
            h.min,
            f.horizontal_quantile_m(0.5),
            f.horizontal_quantile_m(0.95),
        );
        if let Some(row) = row.filter(|r| !r.note.is_empty()) {
            let _ = writeln!(
                o,
                "{:<18}   study: {}; inscoast: 3-D RMS {:.3} m at 0 s, {:.3} m at {t} s",
                "",
                row.note,
                rms_3d(&r.stats.series[0]),
                rms_3d(f)
            );
        }
    }
    let _ = writeln!(o);
    let horizontal_limits: Vec<&Crossing> = results
        .first()
        .map(|r| {
            r.stats
                .crossings
                .iter()
                .filter(|c| c.axis == Axis::Horizontal)
                .collect()
        })
        .unwrap_or_default();
    let _ = write!(
        o,
        "Vertical error |D| at {t} s (m), first crossing of each alert limit over all runs\n{:<18} {:>8} {:>8} {:>8}",
        "scenario", "mean|D|", "rms D", "max|D|"
    );
    for c in &horizontal_limits {
        let _ = write!(o, " {:>20}", format!("first h > {} m", c.limit_m));
    }
    let vertical_limits: Vec<&Crossing> = results
        .first()
        .map(|r| {
            r.stats
                .crossings
                .iter()
                .filter(|c| c.axis == Axis::Vertical)
                .collect()
        })
        .unwrap_or_default();
    for c in &vertical_limits {
        let _ = write!(o, " {:>18}", format!("runs |D| > {} m", c.limit_m));
    }
    let _ = writeln!(o);
    for r in results {
        let f = r.stats.final_stats();
        let v = f.get(Component::Vertical);
        let d = f.get(Component::Down);
        let _ = write!(
            o,
            "{:<18} {:>8.3} {:>8.3} {:>8.3}",
            r.scenario.label,
            v.mean,
            d.rms(),
            v.max
        );
        for c in r
            .stats
            .crossings
            .iter()
            .filter(|c| c.axis == Axis::Horizontal)
        {
            let _ = write!(o, " {:>20}", first_crossing(c));
        }
        for c in r
            .stats
            .crossings
            .iter()
            .filter(|c| c.axis == Axis::Vertical)
        {
            let s = if c.runs_crossed == 0 {
                "no".to_string()
            } else {
                format!(
                    "yes: {} (first {:.2} s)",
                    c.runs_crossed,
                    c.first_time_s().unwrap_or(f64::NAN)
                )
            };
            let _ = write!(o, " {s:>18}");
        }
        let _ = writeln!(o);
    }
    let _ = writeln!(o);
    let _ = writeln!(
        o,
        "Jarque–Bera of the signed errors at {t} s (χ²(2); reject normality at 5 % if p < {JB_ALPHA})"
    );
    let _ = writeln!(
        o,
        "{:<18} {:>26} {:>26} {:>26}",
        "scenario", "north: JB  p  reject", "east: JB  p  reject", "down: JB  p  reject"
    );
    for r in results {
        let _ = write!(o, "{:<18}", r.scenario.label);
        for j in r.stats.final_jarque_bera() {
            let cell = format!(
                "{:.2}  {:.3}  {}",
                j.statistic,
                j.p_value,
                if j.rejects(JB_ALPHA) { "yes" } else { "no" }
            );
            let _ = write!(o, " {cell:>26}");
        }
        let _ = writeln!(o);
    }
    o
}

/// The time table of `inscoast campaign`: about `rows` evenly spaced output times.
pub fn time_table(r: &ScenarioResult, rows: usize) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "{:>8} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10}",
        "t (s)", "h mean", "h rms", "h p50", "h p95", "h max", "|D| mean", "|D| max"
    );
    let s = &r.stats.series;
    let step = (s.len() / rows.max(1)).max(1);
    let mut idx: Vec<usize> = (0..s.len()).step_by(step).collect();
    if *idx.last().unwrap_or(&0) != s.len() - 1 {
        idx.push(s.len() - 1);
    }
    for i in idx {
        let t = &s[i];
        let h = t.get(Component::Horizontal);
        let v = t.get(Component::Vertical);
        let _ = writeln!(
            o,
            "{:>8.2} {:>10.4} {:>10.4} {:>10.4} {:>10.4} {:>10.4} {:>10.4} {:>10.4}",
            t.time_s,
            h.mean,
            h.rms(),
            t.horizontal_quantile_m(0.5),
            t.horizontal_quantile_m(0.95),
            h.max,
            v.mean,
            v.max
        );
    }
    o
}

/// Final-time details of one scenario (for `inscoast campaign`).
pub fn final_details(r: &ScenarioResult) -> String {
    let mut o = String::new();
    let st = &r.stats;
    let f = st.final_stats();
    for (name, c, j) in [
        ("north", Component::North, 0),
        ("east", Component::East, 1),
        ("down", Component::Down, 2),
    ] {
        let m = f.get(c);
        let jb = st.final_jarque_bera()[j];
        let _ = writeln!(
            o,
            "{name:<6} error at {:.2} s: mean {:+.4} m, σ {:.4} m, min {:+.4} m, max {:+.4} m; Jarque–Bera {:.2}, p = {:.3} ({} at 5 %)",
            st.final_time_s(),
            m.mean,
            m.std_dev(),
            m.min,
            m.max,
            jb.statistic,
            jb.p_value,
            if jb.rejects(JB_ALPHA) {
                "normality rejected"
            } else {
                "not rejected"
            }
        );
    }
    for c in &st.crossings {
        let what = match c.axis {
            Axis::Horizontal => "horizontal",
            Axis::Vertical => "vertical |D|",
        };
        let when = match (c.first_time_s(), c.first_run()) {
            (Some(t), Some(r)) => format!("first crossed at {t:.2} s by run {r}"),
            _ => "never crossed".to_string(),
        };
        let _ = writeln!(
            o,
            "{what} > {} m: {when}; {} of {} runs cross",
            c.limit_m, c.runs_crossed, st.runs
        );
    }
    o
}
