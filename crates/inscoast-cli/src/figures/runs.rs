//! Error against time: every recorded run with the alert limits, one figure per scenario, and
//! the overview of every scenario's percentile band.

use super::{
    Drawing, LIMIT_COLORS, RUN_BLUE, SCENARIO_COLORS, font, limits_in_view, log_tick, tick,
};
use crate::report::ScenarioResult;
use crate::study;
use anyhow::Result;
use inscoast::campaign::Axis;
use plotters::coord::Shift;
use plotters::prelude::*;

/// One panel: the recorded runs' `values` (m) against `times`, the percentile band of all
/// runs and the alert limits.
#[allow(clippy::too_many_arguments)]
fn runs_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    y_desc: &str,
    times: &[f64],
    values: &[Vec<f64>],
    band: [Vec<f64>; 3],
    limits: &[(f64, Option<f64>)],
    lines_note: &str,
) -> Result<()> {
    let first = |l: f64| limits.iter().find(|x| x.0 == l).and_then(|x| x.1);
    let limits: Vec<f64> = limits.iter().map(|x| x.0).collect();
    let t_end = times.last().copied().unwrap_or(1.0);
    let data_max = values
        .iter()
        .flatten()
        .chain(band.iter().flatten())
        .fold(0.0f64, |m, v| m.max(v.abs()))
        .max(1e-9);
    let (shown, hidden) = limits_in_view(&limits, data_max);
    let y_max = shown.iter().fold(data_max, |m, &l| m.max(l)) * 1.08;
    let mut caption = title.to_string();
    if !hidden.is_empty() {
        let names: Vec<String> = hidden.iter().map(|l| format!("{l} m")).collect();
        let s = if names.len() > 1 { "s" } else { "" };
        caption.push_str(&format!(" (alert limit{s} {} off scale)", names.join(", ")));
    }
    let mut chart = ChartBuilder::on(area)
        .caption(caption, font(22))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..t_end, 0.0..y_max)
        .drawing()?;
    chart
        .configure_mesh()
        .x_desc("time since GNSS loss (s)")
        .y_desc(y_desc)
        .axis_desc_style(font(17))
        .label_style(font(14))
        .x_label_formatter(&tick(t_end))
        .y_label_formatter(&tick(y_max))
        .light_line_style(TRANSPARENT)
        .bold_line_style(RGBColor(225, 225, 225))
        .draw()
        .drawing()?;
    // Fainter lines for more runs, so that density stays readable.
    let alpha = (12.0 / values.len().max(1) as f64).clamp(0.04, 0.6);
    for (i, v) in values.iter().enumerate() {
        let s = chart
            .draw_series(LineSeries::new(
                times.iter().copied().zip(v.iter().copied()),
                RUN_BLUE.mix(alpha),
            ))
            .drawing()?;
        if i == 0 {
            s.label(format!("each run{lines_note}")).legend(|(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], RUN_BLUE.stroke_width(2))
            });
        }
    }
    let [lo, mid, hi] = band;
    let black = BLACK.stroke_width(2);
    chart
        .draw_series(LineSeries::new(
            times.iter().copied().zip(mid.iter().copied()),
            black,
        ))
        .drawing()?
        .label("median of all runs")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], black));
    let dash = BLACK.stroke_width(1);
    for (k, b) in [lo, hi].into_iter().enumerate() {
        let s = chart
            .draw_series(DashedLineSeries::new(
                times.iter().copied().zip(b),
                6,
                4,
                dash,
            ))
            .drawing()?;
        if k == 0 {
            s.label("5 % and 95 % of all runs")
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], dash));
        }
    }
    for (i, &l) in shown.iter().enumerate() {
        let c = LIMIT_COLORS[i % LIMIT_COLORS.len()].stroke_width(2);
        chart
            .draw_series(DashedLineSeries::new([(0.0, l), (t_end, l)], 10, 5, c))
            .drawing()?
            .label(match first(l) {
                Some(t) => format!("alert limit {l} m: first run crosses at {t:.2} s"),
                None => format!("alert limit {l} m: no run crosses"),
            })
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
        if let Some(t) = first(l) {
            chart
                .draw_series(std::iter::once(Circle::new((t, l), 6, c)))
                .drawing()?;
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(160, 160, 160))
        .label_font(font(14))
        .draw()
        .drawing()
}

/// Horizontal (top) and vertical (bottom) error of the recorded runs against time.
pub(super) fn runs_figure<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    r: &ScenarioResult,
) -> Result<()> {
    root.fill(&WHITE).drawing()?;
    let st = &r.stats;
    let times: Vec<f64> = st.series.iter().map(|t| t.time_s).collect();
    let rec = &st.recorded;
    let note = if (rec.runs.len() as u64) < st.runs {
        format!(" (first {} of {})", rec.runs.len(), st.runs)
    } else {
        String::new()
    };
    let (top, bottom) = root.split_vertically(root.dim_in_pixel().1 / 2);
    let limits = |axis: Axis| -> Vec<(f64, Option<f64>)> {
        st.crossings
            .iter()
            .filter(|c| c.axis == axis)
            .map(|c| (c.limit_m, c.first_time_s()))
            .collect()
    };
    let hband = [0, 1, 2].map(|i| {
        st.series
            .iter()
            .map(|t| t.horizontal_quantile_m(crate::report::BANDS[i]))
            .collect()
    });
    runs_panel(
        &top,
        &format!(
            "{}: horizontal position error, {} runs",
            r.scenario.label, st.runs
        ),
        "horizontal error (m)",
        &times,
        &rec.horizontal_m,
        hband,
        &limits(Axis::Horizontal),
        &note,
    )?;
    let vertical: Vec<Vec<f64>> = rec
        .down_m
        .iter()
        .map(|v| v.iter().map(|d| d.abs()).collect())
        .collect();
    let vband = [0, 1, 2].map(|i| {
        st.series
            .iter()
            .map(|t| t.vertical_quantile_m(crate::report::BANDS[i]))
            .collect()
    });
    runs_panel(
        &bottom,
        &format!("{}: vertical position error |down|", r.scenario.label),
        "vertical error |down| (m)",
        &times,
        &vertical,
        vband,
        &limits(Axis::Vertical),
        &note,
    )?;
    root.present().drawing()
}

/// Median and 5–95 % band of the horizontal error of every scenario, log scale, with the
/// horizontal alert limits.
pub(super) fn overview_figure<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    results: &[ScenarioResult],
) -> Result<()> {
    root.fill(&WHITE).drawing()?;
    let t_end = results[0].stats.final_time_s();
    let y_lo = 1e-3;
    let y_hi = results
        .iter()
        .flat_map(|r| r.stats.series.iter().map(|t| t.horizontal_quantile_m(0.95)))
        .fold(study::HORIZONTAL_LIMITS_M[2], f64::max)
        * 1.6;
    let runs = results[0].stats.runs;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "Horizontal error by source: median (line) and 5–95 % band of {runs} runs each"
            ),
            font(22),
        )
        .margin(14)
        .x_label_area_size(50)
        .y_label_area_size(75)
        .build_cartesian_2d(0.0..t_end, (y_lo..y_hi).log_scale())
        .drawing()?;
    chart
        .configure_mesh()
        .x_desc("time since GNSS loss (s)")
        .y_desc("horizontal error (m, log scale)")
        .axis_desc_style(font(17))
        .label_style(font(14))
        .x_label_formatter(&tick(t_end))
        .y_label_formatter(&log_tick)
        .light_line_style(RGBColor(242, 242, 242))
        .bold_line_style(RGBColor(215, 215, 215))
        .draw()
        .drawing()?;
    let gray = RGBColor(110, 110, 110);
    for (i, &l) in study::HORIZONTAL_LIMITS_M.iter().enumerate() {
        use plotters::style::text_anchor::{HPos, Pos, VPos};
        chart
            .draw_series(DashedLineSeries::new(
                [(0.0, l), (t_end, l)],
                10,
                5,
                gray.stroke_width(1),
            ))
            .drawing()?;
        // The two close limits get their labels on opposite sides of their lines.
        let (y, v) = if i == 0 {
            (l / 1.03, VPos::Top)
        } else {
            (l * 1.03, VPos::Bottom)
        };
        chart
            .draw_series(std::iter::once(Text::new(
                format!("alert limit {l} m"),
                (0.995 * t_end, y),
                font(13).color(&gray).pos(Pos::new(HPos::Right, v)),
            )))
            .drawing()?;
    }
    for (i, r) in results.iter().enumerate() {
        let c = SCENARIO_COLORS[i % SCENARIO_COLORS.len()];
        // Errors that start at zero have no place on a log axis: the band is clipped at
        // its bottom and the median drawn from where it enters the plot.
        let s: Vec<_> = r.stats.series.iter().filter(|t| t.time_s > 0.0).collect();
        let mut poly: Vec<(f64, f64)> = s
            .iter()
            .map(|t| (t.time_s, t.horizontal_quantile_m(0.05).max(y_lo)))
            .collect();
        poly.extend(
            s.iter()
                .rev()
                .map(|t| (t.time_s, t.horizontal_quantile_m(0.95).max(y_lo))),
        );
        chart
            .draw_series(std::iter::once(Polygon::new(poly, c.mix(0.12))))
            .drawing()?;
        let cs = c.stroke_width(2);
        chart
            .draw_series(LineSeries::new(
                s.iter()
                    .map(|t| (t.time_s, t.horizontal_quantile_m(0.5)))
                    .filter(|p| p.1 >= y_lo),
                cs,
            ))
            .drawing()?
            .label(r.scenario.label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], cs));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .margin(25)
        .background_style(WHITE.mix(0.9))
        .border_style(RGBColor(160, 160, 160))
        .label_font(font(15))
        .draw()
        .drawing()?;
    root.present().drawing()
}
