//! The printed text of `inscoast integrity`: the report of estimates, coast times and
//! protection levels, and the coast-time table in the README's markdown form.

use super::doc::{EstimateRow, IntegrityDoc, RunRecord};
use inscoast::ModelConfig;
use inscoast::math;
use std::fmt::Write as _;

pub(super) fn coast_time_text(t: Option<f64>, t_end: f64) -> String {
    match t {
        Some(t) => format!("{t:.1}"),
        None => format!("> {t_end:.0}"),
    }
}

/// The coast-time table in the README's markdown form.
pub fn markdown_table(doc: &IntegrityDoc) -> String {
    let mut risks: Vec<f64> = doc.coast_time_at_risk.iter().map(|c| c.risk).collect();
    risks.sort_by(|a, b| b.total_cmp(a));
    risks.dedup();
    let mut o = String::from("| horizontal alert limit |");
    for r in &risks {
        let round = math::pow(10f64, math::log10(*r).round());
        if (r / round - 1.0).abs() < 1e-9 {
            let _ = write!(o, " risk {r:.0e} |");
        } else {
            let _ = write!(o, " risk {r:.2e} |");
        }
    }
    o.push_str("\n|---|");
    for _ in &risks {
        o.push_str("---|");
    }
    o.push('\n');
    let mut limits: Vec<f64> = doc
        .coast_time_at_risk
        .iter()
        .filter(|c| c.axis == "horizontal")
        .map(|c| c.limit_m)
        .collect();
    limits.dedup();
    for l in limits {
        let _ = write!(o, "| {l} m |");
        for r in &risks {
            if let Some(c) = doc
                .coast_time_at_risk
                .iter()
                .find(|c| c.axis == "horizontal" && c.limit_m == l && c.risk == *r)
            {
                let _ = write!(
                    o,
                    " {} s ({}–{}) |",
                    coast_time_text(c.time_s, doc.duration_s),
                    coast_time_text(c.time_lo_s, doc.duration_s),
                    coast_time_text(c.time_hi_s, doc.duration_s)
                );
            }
        }
        o.push('\n');
    }
    o
}

pub(super) fn probability_text(p: f64) -> String {
    if p == 0.0 {
        "0".into()
    } else {
        format!("{p:.3e}")
    }
}

pub(super) fn report(doc: &IntegrityDoc, cfg: &ModelConfig, record: &RunRecord) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "inscoast integrity: importance sampling of the full model, {} runs per limit, {} s, IMU {} Hz, seed {}, active sources: {}: {:.2} s on {} threads",
        doc.runs,
        doc.duration_s,
        1.0 / cfg.dt_s,
        doc.seed,
        if doc.active_sources.is_empty() {
            "none".into()
        } else {
            doc.active_sources.join(", ")
        },
        record.compute_time_s,
        record.threads
    );
    let _ = writeln!(
        o,
        "P_by: error above the limit at some IMU sample up to t; P_at: at t. rel se = se/p; ESS = effective sample size of the hits."
    );
    let keys = doc.importance_sampled_limits();
    for (axis, l) in keys {
        let _ = writeln!(o, "\n{axis} limit {l} m");
        let _ = writeln!(
            o,
            "{:>8} {:>11} {:>7} {:>7} {:>11} {:>7} {:>7} {:>11}",
            "t (s)", "P_by", "rel se", "ESS", "P_at", "rel se", "ESS", "companion"
        );
        let rows: Vec<&EstimateRow> = doc
            .estimates
            .iter()
            .filter(|e| e.method == "importance_sampling" && e.axis == axis && e.limit_m == l)
            .collect();
        for pair in rows.chunks(2) {
            let (at, by) = (pair[0], pair[1]);
            let comp = doc
                .companion
                .iter()
                .find(|c| c.axis == axis && c.limit_m == l && (c.time_s - at.time_s).abs() < 1e-9)
                .map_or(f64::NAN, |c| c.p);
            let rs = |r: Option<f64>| r.map_or("—".into(), |x| format!("{x:.3}"));
            let _ = writeln!(
                o,
                "{:>8.2} {:>11} {:>7} {:>7.0} {:>11} {:>7} {:>7.0} {:>11}",
                at.time_s,
                probability_text(by.p),
                rs(by.rel_se),
                by.ess,
                probability_text(at.p),
                rs(at.rel_se),
                at.ess,
                probability_text(comp)
            );
        }
    }
    let _ = writeln!(
        o,
        "\nCoast time at integrity risk (longest t with P_by ≤ risk; 95 % interval)"
    );
    for c in &doc.coast_time_at_risk {
        let _ = writeln!(
            o,
            "  {:<10} {:>6} m  risk {:>7.1e}: {} s ({} – {} s)",
            c.axis,
            c.limit_m,
            c.risk,
            coast_time_text(c.time_s, doc.duration_s),
            coast_time_text(c.time_lo_s, doc.duration_s),
            coast_time_text(c.time_hi_s, doc.duration_s)
        );
    }
    let _ = writeln!(
        o,
        "\nProtection levels (HPL = K_H·d_major, VPL = {}), last time",
        if doc.vpl_method == "linear" {
            "K_V·σ_D"
        } else {
            "K_V(r/2)·σ_D + second-order tilt bound b(r/2)"
        }
    );
    for pl in doc
        .protection_levels
        .iter()
        .filter(|p| (p.time_s - doc.duration_s).abs() < 1e-9)
    {
        let _ = writeln!(
            o,
            "  risk {:.1e}: K_H {:.3}, K_V {:.3}: HPL {:.2} m, VPL {:.2} m at {} s",
            pl.risk, pl.k_h, pl.k_v, pl.hpl_m, pl.vpl_m, pl.time_s
        );
    }
    for c in &doc.protection_level_checks {
        let _ = writeln!(
            o,
            "  IS check {:<10} P(error > {:.2} m at {} s) = {} (rel se {}, 95 % ≤ {:.2e}) {} risk {:.1e}",
            c.axis,
            c.level_m,
            c.time_s,
            probability_text(c.p),
            c.rel_se.map_or("—".into(), |x| format!("{x:.3}")),
            c.p_hi,
            if c.holds { "≤" } else { "NOT ≤" },
            c.risk
        );
    }
    o
}
