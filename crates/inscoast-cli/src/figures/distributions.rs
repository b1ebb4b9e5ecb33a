//! Distributions at the final time: the north/east/down histograms, and the initial-attitude
//! against the gyro horizontal error.

use super::{Drawing, LIMIT_COLORS, RUN_BLUE, font, tick};
use crate::report::ScenarioResult;
use crate::study;
use anyhow::Result;
use inscoast::campaign::Component;
use plotters::coord::Shift;
use plotters::prelude::*;

/// Equal-width bins over [lo, hi]: counts per bin.
fn bin(values: &[f64], lo: f64, hi: f64, n: usize) -> Vec<u64> {
    let mut c = vec![0u64; n];
    let w = (hi - lo) / n as f64;
    for &v in values {
        let i = (((v - lo) / w).floor() as isize).clamp(0, n as isize - 1) as usize;
        c[i] += 1;
    }
    c
}

/// Histograms of the final north, east, down errors with the normal density of the same
/// mean and σ.
pub(super) fn ned_figure<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    r: &ScenarioResult,
) -> Result<()> {
    root.fill(&WHITE).drawing()?;
    let st = &r.stats;
    let finals = &st.recorded.finals_ned_m;
    let (title_area, body) = root.split_vertically(40);
    let subtitle = if (finals.len() as u64) < st.runs {
        format!(" (first {} of {} runs)", finals.len(), st.runs)
    } else {
        format!(" ({} runs)", st.runs)
    };
    title_area
        .titled(
            &format!(
                "{}: position error at {} s{subtitle}",
                r.scenario.label,
                st.final_time_s()
            ),
            font(22),
        )
        .drawing()?;
    let panels = body.split_evenly((1, 3));
    let jbs = st.final_jarque_bera();
    for (k, (area, name)) in panels.iter().zip(["north", "east", "down"]).enumerate() {
        let v: Vec<f64> = finals.iter().map(|f| f[k]).collect();
        let m = st
            .final_stats()
            .get([Component::North, Component::East, Component::Down][k]);
        let (mean, sd) = (m.mean, m.std_dev());
        let half = v
            .iter()
            .fold(0.0f64, |a, x| a.max((x - mean).abs()))
            .max(4.0 * sd)
            .max(1e-9);
        let (lo, hi) = (mean - half, mean + half);
        let nb = ((v.len() as f64).sqrt() as usize).clamp(10, 60);
        let counts = bin(&v, lo, hi, nb);
        let w = (hi - lo) / nb as f64;
        let pdf = |x: f64| {
            v.len() as f64 * w * (-(x - mean).powi(2) / (2.0 * sd * sd)).exp()
                / (sd * (2.0 * std::f64::consts::PI).sqrt())
        };
        let y_max = counts.iter().copied().max().unwrap_or(1) as f64 * 1.25;
        let y_max = y_max.max(pdf(mean) * 1.15);
        let jb = jbs[k];
        let mut chart = ChartBuilder::on(area)
            .caption(
                format!("{name}: σ {:.3} m, JB p = {:.2}", sd, jb.p_value),
                font(17),
            )
            .margin(10)
            .x_label_area_size(45)
            .y_label_area_size(55)
            .build_cartesian_2d(lo..hi, 0.0..y_max)
            .drawing()?;
        chart
            .configure_mesh()
            .x_desc(format!("{name} error (m)"))
            .y_desc("runs per bin")
            .axis_desc_style(font(15))
            .label_style(font(12))
            .x_labels(5)
            .x_label_formatter(&tick(hi - lo))
            .y_label_formatter(&|y: &f64| format!("{y:.0}"))
            .light_line_style(TRANSPARENT)
            .bold_line_style(RGBColor(225, 225, 225))
            .draw()
            .drawing()?;
        chart
            .draw_series(counts.iter().enumerate().map(|(i, &c)| {
                let x0 = lo + i as f64 * w;
                Rectangle::new([(x0, 0.0), (x0 + w, c as f64)], RUN_BLUE.mix(0.6).filled())
            }))
            .drawing()?
            .label("runs")
            .legend(|(x, y)| {
                Rectangle::new([(x, y - 5), (x + 15, y + 5)], RUN_BLUE.mix(0.6).filled())
            });
        let red = RGBColor(214, 39, 40).stroke_width(2);
        chart
            .draw_series(LineSeries::new(
                (0..=200)
                    .map(|i| lo + (hi - lo) * i as f64 / 200.0)
                    .map(|x| (x, pdf(x))),
                red,
            ))
            .drawing()?
            .label("normal, same mean and σ")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], red));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(160, 160, 160))
            .label_font(font(12))
            .draw()
            .drawing()?;
    }
    root.present().drawing()
}

/// Final horizontal error of the initial-attitude and gyro scenarios, overlaid.
pub(super) fn attitude_vs_gyro_figure<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    att: &ScenarioResult,
    gyro: &ScenarioResult,
) -> Result<()> {
    root.fill(&WHITE).drawing()?;
    let h = |r: &ScenarioResult| -> Vec<f64> {
        r.stats
            .recorded
            .finals_ned_m
            .iter()
            .map(|f| f[0].hypot(f[1]))
            .collect()
    };
    let (a, g) = (h(att), h(gyro));
    let hi = a
        .iter()
        .chain(&g)
        .fold(0.0f64, |m, &x| m.max(x))
        .max(study::HORIZONTAL_LIMITS_M[0])
        * 1.05;
    let nb = 50;
    let w = hi / nb as f64;
    let (ca, cg) = (bin(&a, 0.0, hi, nb), bin(&g, 0.0, hi, nb));
    let y_max = ca.iter().chain(&cg).copied().max().unwrap_or(1) as f64 * 1.2;
    let t = att.stats.final_time_s();
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "Horizontal error at {t} s: initial attitude alone vs gyros alone ({} runs each)",
                a.len()
            ),
            font(22),
        )
        .margin(14)
        .x_label_area_size(50)
        .y_label_area_size(65)
        .build_cartesian_2d(0.0..hi, 0.0..y_max)
        .drawing()?;
    chart
        .configure_mesh()
        .x_desc(format!("horizontal error at {t} s (m)"))
        .y_desc("runs per bin")
        .axis_desc_style(font(17))
        .label_style(font(14))
        .x_label_formatter(&tick(hi))
        .y_label_formatter(&|y: &f64| format!("{y:.0}"))
        .light_line_style(TRANSPARENT)
        .bold_line_style(RGBColor(225, 225, 225))
        .draw()
        .drawing()?;
    let colors = [RGBColor(255, 127, 14), RGBColor(31, 119, 180)];
    for ((counts, vals), (r, c)) in [(&ca, &a), (&cg, &g)]
        .into_iter()
        .zip([(att, colors[0]), (gyro, colors[1])])
    {
        let mean = vals.iter().sum::<f64>() / vals.len().max(1) as f64;
        let max = vals.iter().fold(0.0f64, |m, &x| m.max(x));
        let study_txt = study::row(&r.scenario.name)
            .and_then(|s| s.mean_h_m.zip(s.max_h_m))
            .map_or(String::new(), |(m, x)| format!("; study {m} / {x} m"));
        chart
            .draw_series(counts.iter().enumerate().map(|(i, &k)| {
                let x0 = i as f64 * w;
                Rectangle::new([(x0, 0.0), (x0 + w, k as f64)], c.mix(0.45).filled())
            }))
            .drawing()?
            .label(format!(
                "{}: mean {mean:.2} m, max {max:.2} m{study_txt}",
                r.scenario.label
            ))
            .legend(move |(x, y)| {
                Rectangle::new([(x, y - 5), (x + 15, y + 5)], c.mix(0.6).filled())
            });
        let cs = c.stroke_width(2);
        chart
            .draw_series(LineSeries::new([(mean, 0.0), (mean, y_max)], cs))
            .drawing()?;
    }
    let lc = LIMIT_COLORS[0].stroke_width(2);
    let l = study::HORIZONTAL_LIMITS_M[0];
    chart
        .draw_series(DashedLineSeries::new([(l, 0.0), (l, y_max)], 10, 5, lc))
        .drawing()?
        .label(format!("alert limit {l} m (CAT III)"))
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], lc));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(160, 160, 160))
        .label_font(font(15))
        .draw()
        .drawing()?;
    root.present().drawing()
}
