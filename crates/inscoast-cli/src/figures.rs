//! Figures (plotters): error of the recorded runs against time with the alert limits, the
//! north/east/down histograms at the final time, the initial-attitude vs gyro histogram and
//! an overview of every scenario's percentile band. PNG always; SVG for the light figures
//! (a thousand-run trajectory plot as SVG would be megabytes of paths).
//!
//! Text is drawn with ab_glyph from DejaVu Sans, embedded in the binary (the `dejavu`
//! crate; the font's own licence is Bitstream Vera / public domain, see `docs/FONT-LICENSE`),
//! so figures need no system font. `$INSCOAST_FONT` names another TrueType file to use.

mod distributions;
mod runs;

use crate::report::ScenarioResult;
use anyhow::{Result, anyhow};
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
                    runs::runs_figure(BitMapBackend::new(p, size).into_drawing_area(), r)
                }
            }),
        ));
        jobs.push((
            format!("hist_ned_{}", r.scenario.name),
            Box::new(move |p: &Path, svg: bool| {
                if svg {
                    distributions::ned_figure(
                        SVGBackend::new(p, (1500, 520)).into_drawing_area(),
                        r,
                    )
                } else {
                    distributions::ned_figure(
                        BitMapBackend::new(p, (1500, 520)).into_drawing_area(),
                        r,
                    )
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
                    distributions::attitude_vs_gyro_figure(
                        SVGBackend::new(p, (1300, 800)).into_drawing_area(),
                        a,
                        g,
                    )
                } else {
                    distributions::attitude_vs_gyro_figure(
                        BitMapBackend::new(p, (1300, 800)).into_drawing_area(),
                        a,
                        g,
                    )
                }
            }),
        ));
    }
    jobs.push((
        "horizontal_by_source".into(),
        Box::new(move |p: &Path, svg: bool| {
            if svg {
                runs::overview_figure(SVGBackend::new(p, (1300, 800)).into_drawing_area(), results)
            } else {
                runs::overview_figure(
                    BitMapBackend::new(p, (1300, 800)).into_drawing_area(),
                    results,
                )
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
