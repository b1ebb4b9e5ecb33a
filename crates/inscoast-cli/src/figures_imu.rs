//! Figures of the IMU presets and the design question (plotters, the font of
//! [`crate::figures::init_font`]): the Allan deviation of synthetic static data per preset
//! with the datasheet values marked; the coast time each preset buys against its gyro bias
//! instability and ARW, one line per alert limit; and the trade space of coast time over
//! (gyro ARW, gyro bias instability). PNG and SVG of each.

use crate::commands::design::Question;
use crate::commands::imu::{AllanData, equivalent};
use crate::design::coast_time_s;
use crate::figures::drawing;
use anyhow::Result;
use inscoast::imu_spec::gm_peak;
use inscoast::math;
use inscoast::{ModelConfig, Parameters, Value};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

fn font(size: u32) -> TextStyle<'static> {
    ("sans-serif", size).into_font().into()
}

fn log_tick(x: &f64) -> String {
    if *x >= 1.0 {
        format!("{x:.0}")
    } else {
        format!("{}", (x * 1e6).round() / 1e6)
    }
}

const LIMIT_COLORS: [RGBColor; 3] = [
    RGBColor(214, 39, 40),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
];

/// A painter generic over the backend: plotters' backends differ in type, so each figure is
/// a function generic in `DB` called twice.
macro_rules! twice {
    ($dir:expr, $stem:expr, $size:expr, $f:ident, $($arg:expr),*) => {{
        let png = format!("{}.png", $stem);
        let svg = format!("{}.svg", $stem);
        crate::figures::png(&$dir.join(&png), $size, |a| $f(a, $($arg),*))?;
        $f(SVGBackend::new(&$dir.join(&svg), $size).into_drawing_area(), $($arg),*)?;
        vec![png, svg]
    }};
}

fn allan_panels<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    data: &[AllanData],
) -> Result<()> {
    drawing(root.fill(&WHITE))?;
    let (title, body) = root.split_vertically(50);
    drawing(title.draw_text(
        "Allan deviation of synthetic static data (points) and of the model (line); datasheet ARW/VRW at 1 s (▲) and bias-instability floor (dashed, ■ at 1.89 T)",
        &font(19),
        (20, 15),
    ))?;
    let panels = body.split_evenly((data.len(), 2));
    for (i, d) in data.iter().enumerate() {
        for (j, (sensor, what)) in d.sensors.iter().zip(["gyro", "accelerometer"]).enumerate() {
            let area = &panels[2 * i + j];
            let xs: Vec<f64> = sensor.simulated.iter().map(|p| p.0).chain([0.01]).collect();
            let ys: Vec<f64> = sensor
                .simulated
                .iter()
                .map(|p| p.1)
                .chain(sensor.model.iter().map(|p| p.1))
                .filter(|y| *y > 0.0)
                .collect();
            let x_lo = xs.iter().cloned().fold(f64::INFINITY, f64::min);
            let x_hi = xs.iter().cloned().fold(0.0, f64::max) * 1.5;
            let y_lo = ys
                .iter()
                .cloned()
                .fold(f64::INFINITY, f64::min)
                .min(sensor.floor)
                / 2.0;
            let y_hi = ys.iter().cloned().fold(0.0, f64::max) * 2.0;
            let mut chart = drawing(
                ChartBuilder::on(area)
                    .caption(
                        format!("{} — {what} ({})", d.preset.name, sensor.unit),
                        font(16),
                    )
                    .margin(8)
                    .x_label_area_size(32)
                    .y_label_area_size(62)
                    .build_cartesian_2d((x_lo..x_hi).log_scale(), (y_lo..y_hi).log_scale()),
            )?;
            drawing(
                chart
                    .configure_mesh()
                    .x_desc("cluster time τ (s)")
                    .label_style(font(12))
                    .axis_desc_style(font(13))
                    .x_label_formatter(&log_tick)
                    .y_label_formatter(&|y| format!("{y:.2e}"))
                    .light_line_style(RGBColor(242, 242, 242))
                    .draw(),
            )?;
            drawing(chart.draw_series(LineSeries::new(
                sensor.model.iter().copied(),
                RGBColor(31, 119, 180).stroke_width(2),
            )))?;
            drawing(
                chart.draw_series(
                    sensor
                        .simulated
                        .iter()
                        .filter(|p| p.1 > 0.0)
                        .map(|&p| Circle::new(p, 3, RGBColor(0, 0, 0).filled())),
                ),
            )?;
            let red = RGBColor(214, 39, 40);
            drawing(chart.draw_series(std::iter::once(TriangleMarker::new(
                (1.0, sensor.white_at_1s),
                7,
                red.filled(),
            ))))?;
            drawing(chart.draw_series(DashedLineSeries::new(
                [
                    (sensor.floor_tau_s / 10.0, sensor.floor),
                    (sensor.floor_tau_s * 10.0, sensor.floor),
                ],
                8,
                4,
                red.stroke_width(1),
            )))?;
            drawing(chart.draw_series(std::iter::once(Rectangle::new(
                [
                    (sensor.floor_tau_s / 1.15, sensor.floor / 1.15),
                    (sensor.floor_tau_s * 1.15, sensor.floor * 1.15),
                ],
                red.filled(),
            ))))?;
        }
    }
    drawing(root.present())
}

/// `allan_presets.{png,svg}`.
pub fn allan_figure(dir: &Path, data: &[AllanData]) -> Result<Vec<String>> {
    let size = (1500, 380 * data.len() as u32 + 50);
    Ok(twice!(dir, "allan_presets", size, allan_panels, data))
}

struct PresetPoint {
    name: &'static str,
    arw: f64,
    bi: f64,
    coast: Vec<Option<f64>>,
}

fn points(p: &Parameters, q: &Question) -> Result<Vec<PresetPoint>> {
    let rows = crate::commands::design::preset_table(p, &q.limits_m, q.risk, q.max_coast_s)?;
    rows.into_iter()
        .map(|(name, coast)| {
            let pr = inscoast::imu_spec::preset(name).expect("preset");
            let mut pp = p.clone();
            pr.apply(&mut pp)?;
            let sheet = equivalent(&ModelConfig::new(&pp)?);
            Ok(PresetPoint {
                name,
                arw: sheet.gyro_arw_deg_rth,
                bi: sheet.gyro_floor_dph,
                coast,
            })
        })
        .collect()
}

fn coast_panels<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    pts: &[PresetPoint],
    alone: &[PresetPoint],
    q: &Question,
) -> Result<()> {
    drawing(root.fill(&WHITE))?;
    let (title, body) = root.split_vertically(50);
    drawing(title.draw_text(
        &format!(
            "Coast time at risk {:e} (covariance companion) against each preset's gyro terms: ● all sources as configured, ○ initial attitude error 0",
            q.risk
        ),
        &font(19),
        (20, 15),
    ))?;
    let (left, right) = body.split_horizontally(body.dim_in_pixel().0 / 2);
    let t_hi = pts
        .iter()
        .chain(alone)
        .flat_map(|p| p.coast.iter().flatten())
        .cloned()
        .fold(1.0, f64::max)
        * 1.3;
    let t_lo = pts
        .iter()
        .chain(alone)
        .flat_map(|p| p.coast.iter().flatten())
        .cloned()
        .fold(f64::INFINITY, f64::min)
        / 1.3;
    for (area, by_bi) in [(left, true), (right, false)] {
        let xv = |p: &PresetPoint| if by_bi { p.bi } else { p.arw };
        let x_lo = pts.iter().map(xv).fold(f64::INFINITY, f64::min) / 3.0;
        let x_hi = pts.iter().map(xv).fold(0.0, f64::max) * 3.0;
        let mut chart = drawing(
            ChartBuilder::on(&area)
                .margin(14)
                .x_label_area_size(48)
                .y_label_area_size(60)
                .build_cartesian_2d((x_lo..x_hi).log_scale(), (t_lo..t_hi).log_scale()),
        )?;
        drawing(
            chart
                .configure_mesh()
                .x_desc(if by_bi {
                    "gyro bias instability: Allan floor (°/h, log)"
                } else {
                    "gyro ARW (°/√h, log)"
                })
                .y_desc("coast time (s, log)")
                .y_label_formatter(&log_tick)
                .label_style(font(13))
                .axis_desc_style(font(15))
                .x_label_formatter(&log_tick)
                .light_line_style(RGBColor(242, 242, 242))
                .draw(),
        )?;
        for (li, &l) in q.limits_m.iter().enumerate() {
            let c = LIMIT_COLORS[li % LIMIT_COLORS.len()];
            let at = |set: &[PresetPoint]| -> Vec<(f64, f64)> {
                set.iter()
                    .filter_map(|p| p.coast[li].map(|t| (xv(p), t)))
                    .collect()
            };
            drawing(chart.draw_series(at(pts).into_iter().map(|p| Circle::new(p, 5, c.filled()))))?
                .label(format!("alert limit {l} m"))
                .legend(move |(x, y)| Circle::new((x + 10, y), 5, c.filled()));
            drawing(
                chart.draw_series(
                    at(alone)
                        .into_iter()
                        .map(|p| Circle::new(p, 5, c.stroke_width(2))),
                ),
            )?;
        }
        for p in alone {
            if let Some(t) = p.coast[0] {
                drawing(chart.draw_series(std::iter::once(Text::new(
                    p.name.to_string(),
                    (xv(p) * 1.08, t * 0.96),
                    font(13),
                ))))?;
            }
        }
        drawing(
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .background_style(WHITE.mix(0.9))
                .border_style(RGBColor(160, 160, 160))
                .label_font(font(14))
                .draw(),
        )?;
    }
    drawing(root.present())
}

/// Trade-space grid: coast time at the first limit for each (ARW, BI) cell.
pub struct TradeSpace {
    pub arw: Vec<f64>,
    pub bi: Vec<f64>,
    /// `coast[i][j]`: ARW i, BI j: `None` where no Gauss–Markov bias reproduces the floor
    /// within the correlation-time bound (the white noise already exceeds it), else the
    /// coast time (s; `None` beyond the search).
    pub coast: Vec<Vec<Option<Option<f64>>>>,
}

/// The correlation time used for a grid cell: 100 s, or longer where the white noise would
/// still exceed a quarter of the floor's variance at the Gauss–Markov peak.
fn cell_corr_time_s(arw_deg_rth: f64, floor_dph: f64) -> f64 {
    // N in °/h·√s = 60 · ARW; white share at τ_p: N²/τ_p ≤ F²/4.
    let n = 60.0 * arw_deg_rth;
    (4.0 * n * n / (gm_peak().0 * floor_dph * floor_dph)).max(100.0)
}

/// Coast time over a log grid of gyro ARW and bias instability (noise_model = 1; the
/// accelerometer terms of `p`, or the table's datasheet defaults when `p` uses Table 2; the
/// other errors of `p`).
pub fn trade_space(p: &Parameters, q: &Question, n: usize) -> Result<TradeSpace> {
    use rayon::prelude::*;
    let logspace = |lo: f64, hi: f64| -> Vec<f64> {
        (0..n)
            .map(|i| lo * math::pow(hi / lo, i as f64 / (n - 1) as f64))
            .collect()
    };
    let arw = logspace(1e-3, 3.0);
    let bi = logspace(1e-3, 300.0);
    let mut base = p.clone();
    let set = |b: &mut Parameters, name: &str, v: f64| b.set(name, Value::Real(v));
    if base.noise_model == 0 {
        // Accelerometer terms: the table's datasheet defaults (ADIS16470).
        let d = Parameters::default();
        base.accel_vrw_mps_rth = d.accel_vrw_mps_rth;
        base.accel_bias_instability_ug = d.accel_bias_instability_ug;
        base.noise_model = 1;
    }
    base.gyro_rrw_dps_per_rts = 0.0;
    let coast = arw
        .par_iter()
        .map(|&a| {
            bi.iter()
                .map(|&b| {
                    let mut c = base.clone();
                    set(&mut c, "gyro_arw_deg_rth", a)?;
                    set(&mut c, "gyro_bias_instability_dph", b)?;
                    set(
                        &mut c,
                        "gyro_bias_corr_time_s",
                        cell_corr_time_s(a, b).min(1e6),
                    )?;
                    c.bias_instability_convention = 0;
                    match ModelConfig::new(&c) {
                        Ok(cfg) => {
                            coast_time_s(&cfg, q.limits_m[0], q.risk, q.max_coast_s).map(Some)
                        }
                        Err(e) if e.variable == "gyro_bias_instability_dph" => Ok(None),
                        Err(e) => Err(e.into()),
                    }
                })
                .collect::<Result<Vec<_>>>()
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(TradeSpace { arw, bi, coast })
}

fn band_color(t: f64, lo: f64, hi: f64) -> RGBColor {
    let x = ((t - lo) / (hi - lo)).clamp(0.0, 1.0);
    // Light yellow (short coast) to dark blue (long coast).
    let a = (255.0, 247.0, 188.0);
    let b = (8.0, 48.0, 107.0);
    RGBColor(
        (a.0 + (b.0 - a.0) * x) as u8,
        (a.1 + (b.1 - a.1) * x) as u8,
        (a.2 + (b.2 - a.2) * x) as u8,
    )
}

fn trade_panel<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    tr: &TradeSpace,
    pts: &[PresetPoint],
    q: &Question,
) -> Result<()> {
    drawing(root.fill(&WHITE))?;
    let (main, legend) = root.split_horizontally(root.dim_in_pixel().0 - 170);
    let vals: Vec<f64> = tr
        .coast
        .iter()
        .flatten()
        .flatten()
        .flatten()
        .cloned()
        .collect();
    let lo = vals.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = vals.iter().cloned().fold(0.0, f64::max);
    // Bands between round coast times (a filled contour plot on a log scale of time).
    const LEVELS: [f64; 21] = [
        5.0, 7.0, 10.0, 12.0, 15.0, 17.0, 20.0, 25.0, 30.0, 40.0, 50.0, 70.0, 100.0, 150.0, 200.0,
        300.0, 500.0, 700.0, 1000.0, 2000.0, 3600.0,
    ];
    let levels: Vec<f64> = LEVELS
        .iter()
        .cloned()
        .filter(|&l| l > lo / 1.5 && l < hi * 1.5)
        .collect();
    let nb = levels.len().max(2) - 1;
    let band = |t: f64| -> usize {
        levels
            .windows(2)
            .position(|w| t >= w[0] && t < w[1])
            .unwrap_or(if t < levels[0] { 0 } else { nb - 1 })
    };
    let color = |b: usize| band_color(b as f64, 0.0, (nb - 1).max(1) as f64);
    let (x0, x1) = (tr.arw[0], *tr.arw.last().unwrap());
    let (y0, y1) = (tr.bi[0], *tr.bi.last().unwrap());
    let mut chart = drawing(ChartBuilder::on(&main)
        .caption(
            format!(
                "Coast time within {} m at risk {:e} over gyro ARW and bias instability; initial attitude error 0, accelerometer and the rest as configured",
                q.limits_m[0], q.risk
            ),
            font(17),
        )
        .margin(14)
        .x_label_area_size(48)
        .y_label_area_size(70)
        .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale()))?;
    let rx = math::pow(x1 / x0, 0.5 / (tr.arw.len() - 1) as f64);
    let ry = math::pow(y1 / y0, 0.5 / (tr.bi.len() - 1) as f64);
    for (i, &a) in tr.arw.iter().enumerate() {
        for (j, &b) in tr.bi.iter().enumerate() {
            let c = match tr.coast[i][j] {
                Some(Some(t)) => color(band(t)),
                Some(None) => RGBColor(8, 48, 107),
                None => RGBColor(200, 200, 200),
            };
            drawing(chart.draw_series(std::iter::once(Rectangle::new(
                [
                    ((a / rx).max(x0), (b / ry).max(y0)),
                    ((a * rx).min(x1), (b * ry).min(y1)),
                ],
                c.filled(),
            ))))?;
        }
    }
    drawing(
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("gyro ARW (°/√h)")
            .y_desc("gyro bias instability, Allan floor (°/h)")
            .label_style(font(13))
            .axis_desc_style(font(15))
            .x_label_formatter(&log_tick)
            .y_label_formatter(&log_tick)
            .draw(),
    )?;
    for p in pts {
        if p.arw >= x0 && p.arw <= x1 && p.bi >= y0 && p.bi <= y1 {
            drawing(chart.draw_series(std::iter::once(Circle::new(
                (p.arw, p.bi),
                6,
                RGBColor(214, 39, 40).filled(),
            ))))?;
            drawing(chart.draw_series(std::iter::once(Text::new(
                format!(" {}", p.name),
                (p.arw, p.bi),
                font(14),
            ))))?;
        }
    }
    let mut y = 60;
    drawing(legend.draw_text("coast time (s)", &font(14), (10, 30)))?;
    for b in 0..nb {
        drawing(legend.draw(&Rectangle::new([(10, y), (40, y + 22)], color(b).filled())))?;
        drawing(legend.draw_text(
            &format!("{} – {}", levels[b], levels[b + 1]),
            &font(13),
            (48, y + 4),
        ))?;
        y += 28;
    }
    drawing(legend.draw(&Rectangle::new(
        [(10, y), (40, y + 22)],
        RGBColor(200, 200, 200).filled(),
    )))?;
    drawing(legend.draw_text("white noise", &font(13), (48, y)))?;
    drawing(legend.draw_text("above floor", &font(13), (48, y + 14)))?;
    drawing(root.present())
}

/// `coast_vs_gyro.{png,svg}` and `trade_space.{png,svg}`.
pub fn design_figures(dir: &Path, p: &Parameters, q: &Question) -> Result<Vec<String>> {
    let pts = points(p, q)?;
    let mut p_alone = p.clone();
    p_alone.init_roll_sigma_deg = 0.0;
    p_alone.init_pitch_sigma_deg = 0.0;
    p_alone.init_yaw_sigma_deg = 0.0;
    let alone = points(&p_alone, q)?;
    let mut files = twice!(
        dir,
        "coast_vs_gyro",
        (1500, 700),
        coast_panels,
        &pts,
        &alone,
        q
    );
    let tr = trade_space(&p_alone, q, 20)?;
    files.extend(twice!(
        dir,
        "trade_space",
        (1300, 900),
        trade_panel,
        &tr,
        &alone,
        q
    ));
    Ok(files)
}
