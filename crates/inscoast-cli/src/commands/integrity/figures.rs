//! The figures of `inscoast integrity` (plotters, the style of [`crate::figures`]):
//! exceedance probability against coast time on a log axis from 1 to 1e-10 per alert limit
//! (IS P_by with its 95 % band, IS P_at, plain Monte Carlo where it has hits, the
//! companion's Gaussian P_at), and HPL/VPL(t) against the alert limits. PNG and SVG.

use super::{IntegrityDoc, Z95};
use crate::figures::drawing;
use anyhow::Result;
use inscoast::math;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

fn font(size: u32) -> TextStyle<'static> {
    ("sans-serif", size).into_font().into()
}

const COLORS: [RGBColor; 5] = [
    RGBColor(214, 39, 40),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
];

const P_LO: f64 = 1e-10;

fn p_tick(x: &f64) -> String {
    if *x >= 0.999 {
        "1".into()
    } else {
        format!("1e{}", math::log10(*x).round())
    }
}

fn exceedance<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, doc: &IntegrityDoc) -> Result<()> {
    drawing(root.fill(&WHITE))?;
    let t_end = doc.duration_s;
    let mut chart = drawing(ChartBuilder::on(&root)
        .caption(
            format!(
                "Probability that the error has exceeded the alert limit by coast time t ({} IS runs per limit)",
                doc.runs
            ),
            font(20),
        )
        .margin(14)
        .x_label_area_size(50)
        .y_label_area_size(75)
        .build_cartesian_2d(0.0..t_end, (P_LO..1.0).log_scale()))?;
    drawing(
        chart
            .configure_mesh()
            .x_desc("coast time since GNSS loss (s)")
            .y_desc("probability (log scale)")
            .axis_desc_style(font(17))
            .label_style(font(14))
            .y_label_formatter(&p_tick)
            .light_line_style(RGBColor(242, 242, 242))
            .bold_line_style(RGBColor(215, 215, 215))
            .draw(),
    )?;
    let keys = doc.importance_sampled_limits();
    for (i, (axis, l)) in keys.into_iter().enumerate() {
        let c = COLORS[i % COLORS.len()];
        let pick = |method: &str, event: &str| -> Vec<(f64, f64, f64)> {
            doc.estimates
                .iter()
                .filter(|e| {
                    e.method == method && e.axis == axis && e.limit_m == l && e.event == event
                })
                .map(|e| (e.time_s, e.p, e.se))
                .collect()
        };
        let by = pick("importance_sampling", "by");
        let clip = |p: f64| p.max(P_LO);
        let mut band: Vec<(f64, f64)> = by
            .iter()
            .filter(|x| x.1 > 0.0)
            .map(|&(t, p, se)| (t, clip((p + Z95 * se).min(1.0))))
            .collect();
        band.extend(
            by.iter()
                .rev()
                .filter(|x| x.1 > 0.0)
                .map(|&(t, p, se)| (t, clip(p - Z95 * se))),
        );
        drawing(chart.draw_series(std::iter::once(Polygon::new(band, c.mix(0.15)))))?;
        let label = format!(
            "{} {l} m",
            if axis == "horizontal" {
                "horiz."
            } else {
                "vert."
            }
        );
        let style = c.stroke_width(2);
        drawing(chart.draw_series(LineSeries::new(
            by.iter().filter(|x| x.1 >= P_LO).map(|&(t, p, _)| (t, p)),
            style,
        )))?
        .label(format!("{label}: IS P_by, 95 % band"))
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
        let at = pick("importance_sampling", "at");
        let thin = c.stroke_width(1);
        drawing(chart.draw_series(DashedLineSeries::new(
            at.iter().filter(|x| x.1 >= P_LO).map(|&(t, p, _)| (t, p)),
            6,
            4,
            thin,
        )))?
        .label(format!("{label}: IS P_at"))
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], thin));
        let comp: Vec<(f64, f64)> = doc
            .companion
            .iter()
            .filter(|x| x.axis == axis && x.limit_m == l && x.p >= P_LO)
            .map(|x| (x.time_s, x.p))
            .collect();
        drawing(chart.draw_series(comp.iter().map(|&p| Cross::new(p, 5, c.stroke_width(1)))))?
            .label(format!("{label}: companion P_at (Gaussian)"))
            .legend(move |(x, y)| Cross::new((x + 10, y), 5, c.stroke_width(1)));
        let plain = pick("plain_monte_carlo", "by");
        if plain.iter().any(|x| x.1 > 0.0) {
            drawing(
                chart.draw_series(
                    plain
                        .iter()
                        .filter(|x| x.1 > 0.0)
                        .map(|&(t, p, _)| Circle::new((t, p), 4, c.filled())),
                ),
            )?
            .label(format!("{label}: plain Monte Carlo P_by"))
            .legend(move |(x, y)| Circle::new((x + 10, y), 4, c.filled()));
        }
    }
    drawing(
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .margin(18)
            .background_style(WHITE.mix(0.9))
            .border_style(RGBColor(160, 160, 160))
            .label_font(font(13))
            .draw(),
    )?;
    drawing(root.present())
}

fn protection<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, doc: &IntegrityDoc) -> Result<()> {
    drawing(root.fill(&WHITE))?;
    let t_end = doc.duration_s;
    let mut limits: Vec<(&str, f64)> = doc.proposals.iter().map(|p| (p.axis, p.limit_m)).collect();
    limits.dedup();
    let y_hi = doc
        .protection_levels
        .iter()
        .map(|p| p.hpl_m.max(p.vpl_m))
        .chain(limits.iter().map(|l| l.1))
        .fold(1.0, f64::max)
        * 1.1;
    let mut chart = drawing(ChartBuilder::on(&root)
        .caption(
            "Protection levels from the covariance companion (DO-229 form) against the alert limits",
            font(20),
        )
        .margin(14)
        .x_label_area_size(50)
        .y_label_area_size(75)
        .build_cartesian_2d(0.0..t_end, 0.0..y_hi))?;
    drawing(
        chart
            .configure_mesh()
            .x_desc("coast time since GNSS loss (s)")
            .y_desc("protection level / alert limit (m)")
            .axis_desc_style(font(17))
            .label_style(font(14))
            .light_line_style(RGBColor(242, 242, 242))
            .bold_line_style(RGBColor(215, 215, 215))
            .draw(),
    )?;
    let gray = RGBColor(110, 110, 110);
    for (axis, l) in &limits {
        use plotters::style::text_anchor::{HPos, Pos, VPos};
        drawing(chart.draw_series(DashedLineSeries::new(
            [(0.0, *l), (t_end, *l)],
            10,
            5,
            gray.stroke_width(1),
        )))?;
        drawing(
            chart.draw_series(std::iter::once(Text::new(
                format!("{axis} alert limit {l} m"),
                (0.01 * t_end, *l * 1.01),
                font(13)
                    .color(&gray)
                    .pos(Pos::new(HPos::Left, VPos::Bottom)),
            ))),
        )?;
    }
    let mut risks: Vec<f64> = doc.protection_levels.iter().map(|p| p.risk).collect();
    risks.dedup();
    for (i, r) in risks.iter().enumerate() {
        let c = COLORS[i % COLORS.len()];
        let rows: Vec<_> = doc
            .protection_levels
            .iter()
            .filter(|p| p.risk == *r)
            .collect();
        let (kh, kv) = (rows[0].k_h, rows[0].k_v);
        let solid = c.stroke_width(2);
        drawing(chart.draw_series(LineSeries::new(
            rows.iter().map(|p| (p.time_s, p.hpl_m)),
            solid,
        )))?
        .label(format!("HPL, risk {r:.0e} (K_H = {kh:.2})"))
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], solid));
        let dashed = c.stroke_width(2);
        drawing(chart.draw_series(DashedLineSeries::new(
            rows.iter().map(|p| (p.time_s, p.vpl_m)),
            8,
            5,
            dashed,
        )))?
        .label(format!("VPL, risk {r:.0e} (K_V = {kv:.2})"))
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(1)));
    }
    drawing(
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .margin(40)
            .background_style(WHITE.mix(0.9))
            .border_style(RGBColor(160, 160, 160))
            .label_font(font(14))
            .draw(),
    )?;
    drawing(root.present())
}

/// Draws both figures into `dir` (PNG and SVG); returns the file names.
pub fn draw(dir: &Path, doc: &IntegrityDoc) -> Result<Vec<String>> {
    let size = (1300, 850);
    let (e, p) = ("integrity_exceedance", "integrity_protection_levels");
    crate::figures::png(&dir.join(format!("{e}.png")), size, |a| exceedance(a, doc))?;
    exceedance(
        SVGBackend::new(&dir.join(format!("{e}.svg")), size).into_drawing_area(),
        doc,
    )?;
    crate::figures::png(&dir.join(format!("{p}.png")), size, |a| protection(a, doc))?;
    protection(
        SVGBackend::new(&dir.join(format!("{p}.svg")), size).into_drawing_area(),
        doc,
    )?;
    Ok([e, p]
        .iter()
        .flat_map(|s| [format!("{s}.png"), format!("{s}.svg")])
        .collect())
}
