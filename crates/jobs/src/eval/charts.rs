//! The evaluation's charts (plotters), each written as SVG and PNG: the day cycle's estimates
//! over the frames with the truth as lines (the thesis's Figures 5.4/5.5, truth added), and
//! relative error per setting, sunsky against the thesis.
//!
//! Text needs a TrueType font (plotters' ab_glyph): DejaVu Sans from the system
//! (`fonts-dejavu-core`, installed by `ci/setup-debian`), or the file named by `SUNSKY_FONT`.

use anyhow::{anyhow, bail, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

const FONT_CANDIDATES: [&str; 4] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
];

/// Registers the chart font once per process.
pub fn ensure_font() -> Result<()> {
    static DONE: OnceLock<Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        let mut paths: Vec<PathBuf> = std::env::var_os("SUNSKY_FONT").map(PathBuf::from).into_iter().collect();
        paths.extend(FONT_CANDIDATES.iter().map(PathBuf::from));
        let Some((path, bytes)) = paths.iter().find_map(|p| std::fs::read(p).ok().map(|b| (p.clone(), b))) else {
            return Err(format!(
                "charts need a TrueType font: none of SUNSKY_FONT, {} (apt install fonts-dejavu-core)",
                FONT_CANDIDATES.join(", ")
            ));
        };
        // plotters keeps fonts for the whole process ('static): leak the bytes once.
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
            .map_err(|_| format!("{}: not a usable TrueType font", path.display()))
    })
    .clone()
    .map_err(|e| anyhow!(e))
}

/// Channel colours: red, green, blue (darker for legibility on white).
const CHANNEL: [RGBColor; 3] = [RGBColor(200, 30, 30), RGBColor(20, 140, 40), RGBColor(30, 60, 210)];
const CHANNEL_NAME: [&str; 3] = ["R", "G", "B"];

/// Draws a chart into `stem.svg` and `stem.png` (w x h) with the same generic plot function,
/// once per backend; returns both paths.
pub(crate) fn both(
    stem: &Path,
    w: u32,
    h: u32,
    svg_plot: impl FnOnce(&DrawingArea<SVGBackend, Shift>) -> Result<()>,
    png_plot: impl FnOnce(&DrawingArea<BitMapBackend, Shift>) -> Result<()>,
) -> Result<[PathBuf; 2]> {
    ensure_font()?;
    let svg = stem.with_extension("svg");
    let png = stem.with_extension("png");
    {
        let mut text = String::new();
        {
            let root = SVGBackend::with_string(&mut text, (w, h)).into_drawing_area();
            svg_plot(&root)?;
            root.present().map_err(|e| anyhow!("{}: {e}", svg.display()))?;
        }
        sunsky_io::output::write_file_named(&svg, text)?;
    }
    let mut buf = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        png_plot(&root)?;
        root.present().map_err(|e| anyhow!("{}: {e}", png.display()))?;
    }
    sunsky_io::output::write_png(&png, w, h, &buf)?;
    Ok([svg, png])
}

/// `both` with the plot written once: plotters' backends are distinct types, so the plot
/// expression (generic over the backend) is expanded once per backend.
macro_rules! chart {
    ($stem:expr, $w:expr, $h:expr, |$r:ident| $plot:expr) => {
        $crate::eval::charts::both($stem, $w, $h, |$r| $plot, |$r| $plot)
    };
}
pub(crate) use chart;

/// A series over frames: x (frame), y per channel.
pub struct Series<'a> {
    pub x: &'a [f64],
    pub y: &'a [[f64; 3]],
}

/// The day cycle of one term: estimates as dots per channel, truth as lines; y in linear
/// irradiance units (the scene's; 1 = a white sun of strength 1).
pub fn day_cycle_chart(
    stem: &Path,
    title: &str,
    term: &str,
    estimate: &Series,
    truth: &Series,
) -> Result<[PathBuf; 2]> {
    if estimate.x.is_empty() {
        bail!("{title}: no estimates to chart");
    }
    let finite = estimate.y.iter().chain(truth.y).flat_map(|v| v.iter()).copied().filter(|v| v.is_finite());
    let ymax = finite.fold(0.0f64, f64::max).max(1e-3) * 1.1;
    let xmax = estimate.x.iter().chain(truth.x).copied().fold(1.0f64, f64::max);
    let y_desc = format!("{term} (linear irradiance, scene units)");
    chart!(stem, 900, 480, |r| day_cycle_plot(r, title, &y_desc, term, estimate, truth, xmax, ymax))
}

pub(crate) fn err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow!("chart: {e}")
}

/// Every chart's legend: a framed, half-transparent box at `at`.
pub(crate) fn legend<'a, DB: DrawingBackend + 'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    at: SeriesLabelPosition,
) -> Result<()> {
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 12))
        .position(at)
        .draw()
        .map_err(err)
}

#[allow(clippy::too_many_arguments)]
fn day_cycle_plot<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    y_desc: &str,
    term: &str,
    estimate: &Series,
    truth: &Series,
    xmax: f64,
    ymax: f64,
) -> Result<()> {
    root.fill(&WHITE).map_err(err)?;
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0f64..xmax, 0f64..ymax)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("frame (sunrise to sunset)")
        .y_desc(y_desc)
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 14))
        .draw()
        .map_err(err)?;
    for k in 0..3 {
        let c = CHANNEL[k];
        chart
            .draw_series(LineSeries::new(truth.x.iter().zip(truth.y).map(|(&x, y)| (x, y[k])), c.stroke_width(2)))
            .map_err(err)?
            .label(format!("{term} {} truth", CHANNEL_NAME[k]))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        let pts = estimate.x.iter().zip(estimate.y).filter(|(_, y)| y[k].is_finite()).map(|(&x, y)| (x, y[k]));
        chart
            .draw_series(pts.map(|p| Cross::new(p, 3, c.mix(0.7))))
            .map_err(err)?
            .label(format!("{term} {} sunsky estimate", CHANNEL_NAME[k]))
            .legend(move |(x, y)| Cross::new((x + 10, y), 4, c));
    }
    legend(&mut chart, SeriesLabelPosition::LowerRight)?;
    Ok(())
}

/// Relative error (percent, mean over RGB) per setting of one scene: sunsky against the thesis,
/// for La and Ld. `labels[i]` names setting i.
pub fn error_bars(
    stem: &Path,
    title: &str,
    labels: &[String],
    sunsky: &[(f64, f64)],
    thesis: &[Option<(f64, f64)>],
) -> Result<[PathBuf; 2]> {
    if labels.is_empty() || labels.len() != sunsky.len() || labels.len() != thesis.len() {
        bail!("{title}: settings, sunsky and thesis errors must be non-empty and of one length");
    }
    chart!(stem, 900, 420, |r| bars_plot(r, title, labels, sunsky, thesis))
}

fn bars_plot<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    labels: &[String],
    sunsky: &[(f64, f64)],
    thesis: &[Option<(f64, f64)>],
) -> Result<()> {
    root.fill(&WHITE).map_err(err)?;
    let vals = sunsky.iter().flat_map(|&(a, b)| [a, b]).chain(thesis.iter().flatten().flat_map(|&(a, b)| [a, b]));
    let ymax = vals.filter(|v| v.is_finite()).fold(1.0f64, f64::max) * 1.15;
    let n = labels.len();
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0f64..n as f64, 0f64..ymax)
        .map_err(err)?;
    let names = labels.to_vec();
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(n * 2 + 1)
        .x_label_formatter(&move |x| {
            let i = x.floor() as usize;
            if (x - i as f64 - 0.5).abs() < 0.26 && i < names.len() {
                names[i].clone()
            } else {
                String::new()
            }
        })
        .y_desc("relative error, % (mean over R, G, B)")
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 14))
        .draw()
        .map_err(err)?;
    // Four bars per setting: sunsky La, thesis La, sunsky Ld, thesis Ld.
    let kinds: [(&str, RGBColor, usize, bool); 4] = [
        ("sunsky La", RGBColor(40, 90, 200), 0, true),
        ("thesis La", RGBColor(150, 180, 235), 0, false),
        ("sunsky Ld", RGBColor(210, 110, 20), 1, true),
        ("thesis Ld", RGBColor(245, 195, 140), 1, false),
    ];
    for (j, &(name, colour, term, ours)) in kinds.iter().enumerate() {
        let bars = (0..n).filter_map(|i| {
            let v = if ours { Some(sunsky[i]) } else { thesis[i] }?;
            let y = if term == 0 { v.0 } else { v.1 };
            let y = if y.is_finite() { y } else { ymax };
            let x0 = i as f64 + 0.1 + 0.2 * j as f64;
            Some(Rectangle::new([(x0, 0.0), (x0 + 0.18, y)], colour.filled()))
        });
        chart
            .draw_series(bars)
            .map_err(err)?
            .label(name)
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], colour.filled()));
    }
    legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    Ok(())
}

/// The camera's inverse response (`--response`): radiance over code for the curve the photo
/// was read through (`curve`: `[code, radiance]` pairs), with the sRGB curve beside it for
/// reference. Written as `stem.svg` and `stem.png`.
pub fn response_chart(stem: &Path, title: &str, curve: &[[f64; 2]]) -> Result<[PathBuf; 2]> {
    if curve.len() < 2 || curve.iter().flatten().any(|v| !v.is_finite()) {
        bail!("{title}: a response curve needs at least two finite points");
    }
    chart!(stem, 640, 480, |r| response_plot(r, title, curve))
}

fn response_plot<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, title: &str, curve: &[[f64; 2]]) -> Result<()> {
    root.fill(&WHITE).map_err(err)?;
    let ymax = curve.iter().map(|p| p[1]).fold(1.0f64, f64::max) * 1.05;
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d(0f64..1f64, 0f64..ymax)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("code (8-bit value / 255)")
        .y_desc("linear radiance (g(1) = 1)")
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 14))
        .draw()
        .map_err(err)?;
    let grey = RGBColor(150, 150, 150);
    let srgb = (0..=64).map(|j| j as f64 / 64.0).map(|i| (i, sunsky_model::colour::srgb_decode(i as f32) as f64));
    chart
        .draw_series(LineSeries::new(srgb, grey.stroke_width(2)))
        .map_err(err)?
        .label("sRGB curve")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], grey.stroke_width(2)));
    let c = CHANNEL[2];
    chart
        .draw_series(LineSeries::new(curve.iter().map(|p| (p[0], p[1])), c.stroke_width(3)))
        .map_err(err)?
        .label("the photo's response")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(3)));
    legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
    Ok(())
}
