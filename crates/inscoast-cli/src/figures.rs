//! Figures (plotters): error of the recorded runs against time with the alert limits, the
//! north/east/down histograms at the final time, the initial-attitude vs gyro histogram and
//! an overview of every scenario's percentile band. PNG always; SVG for the light figures
//! (a thousand-run trajectory plot as SVG would be megabytes of paths).
//!
//! Text is drawn with ab_glyph from DejaVu Sans, embedded in the binary (the `dejavu`
//! crate; the font's own licence is Bitstream Vera / public domain, see `docs/FONT-LICENSE`),
//! so figures need no system font. `$INSCOAST_FONT` names another TrueType file to use.
//!
//! One concern, the figures of `reproduce`, in one file: each figure is a page of plotters
//! calls that shares its helpers with the others.

use crate::report::ScenarioResult;
use crate::study;
use anyhow::{Result, anyhow};
use inscoast::campaign::{Axis, Component};
use inscoast::math;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;
use std::path::Path;

/// Registers the figure font: `$INSCOAST_FONT` when set, else the embedded DejaVu Sans. A
/// set but unusable `$INSCOAST_FONT` is an error, not a silent fallback. Call before any work.
pub fn init_font() -> Result<()> {
    let (bytes, origin): (&'static [u8], String) = match std::env::var_os("INSCOAST_FONT") {
        Some(path) => {
            let bytes = std::fs::read(&path).map_err(|e| {
                anyhow!(
                    "INSCOAST_FONT = {}: cannot read: {e}",
                    path.to_string_lossy()
                )
            })?;
            // Registered once per process; the font must live as long as the program.
            (
                Box::leak(bytes.into_boxed_slice()),
                format!("INSCOAST_FONT = {}", path.to_string_lossy()),
            )
        }
        None => (
            dejavu::sans::regular(),
            "the embedded DejaVu Sans".to_string(),
        ),
    };
    for style in [FontStyle::Normal, FontStyle::Bold] {
        plotters::style::register_font("sans-serif", style, bytes)
            .map_err(|_| anyhow!("{origin}: not a usable TrueType font"))?;
    }
    Ok(())
}

/// Draws a figure into an RGB buffer of `size` (px) with `paint` and writes it to `path` as
/// an 8-bit RGB PNG (adaptive filtering, default compression). The `png` crate encodes it
/// directly: plotters' own file backend would bring the whole `image` crate and its codecs.
pub fn png<F>(path: &Path, size: (u32, u32), paint: F) -> Result<()>
where
    F: FnOnce(DrawingArea<BitMapBackend<'_>, Shift>) -> Result<()>,
{
    let (w, h) = size;
    let mut rgb = vec![0u8; w as usize * h as usize * 3];
    paint(BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area())?;
    let shown = path.display();
    let file = std::fs::File::create(path).map_err(|e| anyhow!("{shown}: cannot create: {e}"))?;
    let mut enc = ::png::Encoder::new(std::io::BufWriter::new(file), w, h);
    enc.set_color(::png::ColorType::Rgb);
    enc.set_depth(::png::BitDepth::Eight);
    enc.set_adaptive_filter(::png::AdaptiveFilterType::Adaptive);
    let mut writer = enc
        .write_header()
        .map_err(|e| anyhow!("{shown}: cannot write: {e}"))?;
    writer
        .write_image_data(&rgb)
        .and_then(|()| writer.finish())
        .map_err(|e| anyhow!("{shown}: cannot write: {e}"))
}

/// A plotters result as this tool's error: "drawing: " and what plotters says.
pub fn drawing<T, E: std::fmt::Display>(r: std::result::Result<T, E>) -> Result<T> {
    r.map_err(|e| anyhow!("drawing: {e}"))
}

/// [`drawing`] as a method, for chains of plotters calls.
trait Drawing<T> {
    fn drawing(self) -> Result<T>;
}

impl<T, E: std::fmt::Display> Drawing<T> for std::result::Result<T, E> {
    fn drawing(self) -> Result<T> {
        drawing(self)
    }
}

const RUN_BLUE: RGBColor = RGBColor(31, 119, 180);
const LIMIT_COLORS: [RGBColor; 3] = [
    RGBColor(214, 39, 40),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
];
const SCENARIO_COLORS: [RGBColor; 6] = [
    RGBColor(0, 0, 0),
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
];

fn font(size: u32) -> TextStyle<'static> {
    ("sans-serif", size).into_font().into()
}

/// Limits drawn if they are within three times the data's range (further up they would
/// squash the data into the axis); the rest are named in the title.
fn limits_in_view(limits: &[f64], data_max: f64) -> (Vec<f64>, Vec<f64>) {
    limits.iter().partition(|&&l| l <= 3.0 * data_max)
}

/// Tick labels without trailing ".0" clutter: as many decimals as the axis span needs.
fn tick(span: f64) -> impl Fn(&f64) -> String {
    let d = if span >= 20.0 {
        0
    } else if span >= 2.0 {
        1
    } else if span >= 0.2 {
        2
    } else {
        3
    };
    move |x: &f64| format!("{x:.d$}")
}

/// Log-axis tick labels: 0.001, 0.01, 0.1, 1, 10, 100.
fn log_tick(x: &f64) -> String {
    if *x >= 1.0 {
        format!("{x:.0}")
    } else {
        format!("{}", (x * 1e6).round() / 1e6)
    }
}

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
fn runs_figure<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, r: &ScenarioResult) -> Result<()> {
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

/// Equal-width bins over [lo, hi]: counts per bin.
fn histogram_counts(values: &[f64], lo: f64, hi: f64, n: usize) -> Vec<u64> {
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
fn ned_figure<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, r: &ScenarioResult) -> Result<()> {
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
        let counts = histogram_counts(&v, lo, hi, nb);
        let w = (hi - lo) / nb as f64;
        let pdf = |x: f64| {
            v.len() as f64 * w * math::exp(-(x - mean).powi(2) / (2.0 * sd * sd))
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
fn attitude_vs_gyro_figure<DB: DrawingBackend>(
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
            .map(|f| math::hypot(f[0], f[1]))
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
    let (ca, cg) = (
        histogram_counts(&a, 0.0, hi, nb),
        histogram_counts(&g, 0.0, hi, nb),
    );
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

/// Median and 5–95 % band of the horizontal error of every scenario, log scale, with the
/// horizontal alert limits.
fn overview_figure<DB: DrawingBackend>(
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

/// A figure to draw: file stem and painter.
type Painter<'a> = Box<dyn Fn(&Path, bool) -> Result<()> + Sync + 'a>;

/// Draws every figure of `inscoast reproduce` into `dir` (PNG, plus SVG for all but the
/// trajectory plots), in parallel. Returns the file names.
pub fn reproduce_figures(dir: &Path, results: &[ScenarioResult]) -> Result<Vec<String>> {
    let size = (1400, 1000);
    let mut jobs: Vec<(String, Painter)> = Vec::new();
    for r in results {
        jobs.push((
            format!("runs_{}", r.scenario.name),
            Box::new(move |p: &Path, svg: bool| {
                if svg {
                    Ok(())
                } else {
                    png(p, size, |a| runs_figure(a, r))
                }
            }),
        ));
        jobs.push((
            format!("hist_ned_{}", r.scenario.name),
            Box::new(move |p: &Path, svg: bool| {
                if svg {
                    ned_figure(SVGBackend::new(p, (1500, 520)).into_drawing_area(), r)
                } else {
                    png(p, (1500, 520), |a| ned_figure(a, r))
                }
            }),
        ));
    }
    let att = results.iter().find(|r| r.scenario.name == "init_attitude");
    let gyro = results.iter().find(|r| r.scenario.name == "gyros");
    if let (Some(a), Some(g)) = (att, gyro) {
        jobs.push((
            "attitude_vs_gyro".into(),
            Box::new(move |p: &Path, svg: bool| {
                if svg {
                    attitude_vs_gyro_figure(
                        SVGBackend::new(p, (1300, 800)).into_drawing_area(),
                        a,
                        g,
                    )
                } else {
                    png(p, (1300, 800), |area| attitude_vs_gyro_figure(area, a, g))
                }
            }),
        ));
    }
    jobs.push((
        "horizontal_by_source".into(),
        Box::new(move |p: &Path, svg: bool| {
            if svg {
                overview_figure(SVGBackend::new(p, (1300, 800)).into_drawing_area(), results)
            } else {
                png(p, (1300, 800), |a| overview_figure(a, results))
            }
        }),
    ));
    use rayon::prelude::*;
    let names: Vec<Vec<String>> = jobs
        .par_iter()
        .map(|(stem, paint)| {
            let png = format!("{stem}.png");
            paint(&dir.join(&png), false)?;
            let mut out = vec![png];
            if !stem.starts_with("runs_") {
                let svg = format!("{stem}.svg");
                paint(&dir.join(&svg), true)?;
                out.push(svg);
            }
            Ok(out)
        })
        .collect::<Result<_>>()?;
    Ok(names.into_iter().flatten().collect())
}
