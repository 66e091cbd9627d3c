//! The stability report: one chart per degradation (relative error of La and Ld against the
//! magnitude, plain and robust, breakdown points marked), the temporal charts, a breakdown
//! table and the calibration figures in `report.md`, and every point in `points.csv`.

use super::render::TemporalRun;
use super::{Breakdown, Calibration, Degradation, Point, BREAKDOWN};
use crate::eval::charts::{chart, err, legend};
use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use sunsky_model::estimator::Method;

const PLAIN: RGBColor = RGBColor(210, 110, 20);
const ROBUST: RGBColor = RGBColor(40, 90, 200);
/// Errors are drawn on a log axis from 0.01 % to 1000 %; a missing term (infinite error) at the top.
const Y_RANGE: (f64, f64) = (1e-2, 1e3);

/// Relative error (%) of La and Ld against magnitude for one degradation, plain and robust.
/// Magnitudes are evenly spaced categories (their values label the axis). Filled marks: status
/// "ok"; hollow: not "ok". Vertical lines: each solver's breakdown point.
pub fn degradation_chart(dir: &Path, d: Degradation, points: &[Point], b: &Breakdown) -> Result<[PathBuf; 2]> {
    let mags = d.magnitudes();
    let pts: Vec<&Point> = points.iter().filter(|p| p.degradation == d).collect();
    let stem = dir.join(format!("degradation-{}", d.name()));
    chart!(&stem, 820, 440, |r| degradation_plot(r, d, &mags, &pts, b))
}

fn pct(e: f64) -> f64 {
    if e.is_finite() {
        (100.0 * e).clamp(Y_RANGE.0, Y_RANGE.1)
    } else {
        Y_RANGE.1
    }
}

fn degradation_plot<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    d: Degradation,
    mags: &[f64],
    pts: &[&Point],
    b: &Breakdown,
) -> Result<()> {
    root.fill(&WHITE).map_err(err)?;
    let n = mags.len();
    let labels: Vec<String> = mags.iter().map(|m| format!("{m}")).collect();
    let mut chart = ChartBuilder::on(root)
        .caption(format!("{}: relative error vs magnitude", d.name()), ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(64)
        .build_cartesian_2d(-0.5f64..n as f64 - 0.5, (Y_RANGE.0..Y_RANGE.1).log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_labels(n)
        .x_label_formatter(&|x| {
            let i = x.round();
            if (x - i).abs() < 0.01 && i >= 0.0 && (i as usize) < labels.len() {
                labels[i as usize].clone()
            } else {
                String::new()
            }
        })
        .x_desc(format!("magnitude ({})", d.unit()))
        .y_desc("worst relative error over RGB, %")
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 14))
        .draw()
        .map_err(err)?;
    let limit = 100.0 * BREAKDOWN;
    chart
        .draw_series(DashedLineSeries::new([(-0.5, limit), (n as f64 - 0.5, limit)], 6, 4, BLACK.stroke_width(1)))
        .map_err(err)?
        .label("10 % (breakdown)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
    for (method, colour, at) in [(Method::Plain, PLAIN, b.plain), (Method::Robust, ROBUST, b.robust)] {
        let mine: Vec<&&Point> = pts.iter().filter(|p| p.method == method).collect();
        let x_of = |p: &Point| mags.iter().position(|&m| m == p.magnitude).unwrap_or(0) as f64;
        for (term, width) in [("La", 2u32), ("Ld", 1u32)] {
            let y = |p: &Point| pct(if term == "La" { p.la_err } else { p.ld_err });
            let line = mine.iter().map(|p| (x_of(p), y(p)));
            let name = format!("{method:?} {term}").to_lowercase();
            let style = colour.stroke_width(width);
            chart
                .draw_series(LineSeries::new(line, style))
                .map_err(err)?
                .label(name)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
            let marks = mine.iter().map(|p| {
                let filled = p.status == "ok";
                let shape = if term == "La" { 4 } else { 3 };
                Circle::new((x_of(p), y(p)), shape, if filled { colour.filled() } else { colour.stroke_width(1) })
            });
            chart.draw_series(marks).map_err(err)?;
        }
        if let Some(m) = at {
            let x = mags.iter().position(|&v| v == m).unwrap_or(0) as f64;
            let offset = if method == Method::Plain { -0.04 } else { 0.04 };
            chart
                .draw_series(LineSeries::new(
                    [(x + offset, Y_RANGE.0), (x + offset, Y_RANGE.1)],
                    colour.stroke_width(2),
                ))
                .map_err(err)?
                .label(format!("{method:?} breakdown at {m}").to_lowercase())
                .legend(move |(x, y)| PathElement::new(vec![(x + 10, y - 6), (x + 10, y + 6)], colour.stroke_width(2)));
        }
    }
    legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
    Ok(())
}

/// Ld per channel over the frames of a temporal run: raw estimates (faint), filtered (bold),
/// truth (dashed).
pub fn temporal_chart(stem: &Path, title: &str, run: &TemporalRun) -> Result<[PathBuf; 2]> {
    anyhow::ensure!(!run.frames.is_empty(), "{title}: no estimates to chart");
    chart!(stem, 900, 460, |r| temporal_plot(r, title, run))
}

fn temporal_plot<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, title: &str, run: &TemporalRun) -> Result<()> {
    const CH: [RGBColor; 3] = [RGBColor(200, 30, 30), RGBColor(20, 140, 40), RGBColor(30, 60, 210)];
    root.fill(&WHITE).map_err(err)?;
    let x: Vec<f64> = run.frames.iter().map(|&f| f as f64).collect();
    let finite = run.raw.iter().chain(&run.truth).flat_map(|v| v[3..].iter().copied()).filter(|v| v.is_finite());
    let ymax = finite.fold(0.0f64, f64::max).max(1e-3) * 1.1;
    let (x0, x1) = (x[0], *x.last().unwrap_or(&x[0]) + 1.0);
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, 0f64..ymax)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("frame")
        .y_desc("Ld (linear irradiance, scene units)")
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 14))
        .draw()
        .map_err(err)?;
    for (k, &c) in CH.iter().enumerate() {
        let series = |v: &[[f64; 6]]| {
            x.iter().zip(v).filter(|(_, y)| y[3 + k].is_finite()).map(|(&x, y)| (x, y[3 + k])).collect::<Vec<_>>()
        };
        let name = ["R", "G", "B"][k];
        chart
            .draw_series(LineSeries::new(series(&run.raw), c.mix(0.35).stroke_width(1)))
            .map_err(err)?
            .label(format!("Ld {name} raw"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.mix(0.35)));
        chart
            .draw_series(LineSeries::new(series(&run.filtered), c.stroke_width(2)))
            .map_err(err)?
            .label(format!("Ld {name} filtered"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        chart
            .draw_series(DashedLineSeries::new(series(&run.truth), 5, 4, BLACK.mix(0.7).stroke_width(1)))
            .map_err(err)?;
    }
    legend(&mut chart, SeriesLabelPosition::LowerRight)?;
    Ok(())
}

/// What the report says about its set-up (one line each).
pub struct ReportHeader {
    pub scene: String,
    pub lines: Vec<String>,
}

/// A temporal run for the report: its chart's file stem in the output folder, title and run.
pub struct TemporalSection {
    pub stem: &'static str,
    pub title: &'static str,
    pub run: TemporalRun,
}

fn opt(v: Option<f64>) -> String {
    v.map_or("none".to_string(), |v| format!("{v}"))
}

/// The breakdown table (markdown), plain vs robust.
pub fn breakdown_table(b: &[Breakdown]) -> String {
    let mut s =
        String::from("| degradation | magnitude unit | plain breakdown | robust breakdown |\n|---|---|---|---|\n");
    for x in b {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} |",
            x.degradation.name(),
            x.degradation.unit(),
            opt(x.plain),
            opt(x.robust)
        );
    }
    s
}

/// Writes one chart per degradation and per temporal run, `report.md` (which shows them) and
/// `points.csv` into `out`.
pub fn write_report(
    out: &Path,
    header: &ReportHeader,
    points: &[Point],
    breakdowns: &[Breakdown],
    cal: &Calibration,
    temporal: &[TemporalSection],
) -> Result<PathBuf> {
    let name = |p: &Path| p.file_name().unwrap_or_default().to_string_lossy().into_owned();
    let mut charts = vec![];
    for b in breakdowns {
        let [svg, _png] = degradation_chart(out, b.degradation, points, b)?;
        charts.push((b.degradation, name(&svg)));
    }
    let mut temporal_charts = vec![];
    for t in temporal {
        let [svg, _png] = temporal_chart(&out.join(t.stem), t.title, &t.run)?;
        temporal_charts.push(name(&svg));
    }
    let mut md = format!("# sunsky stability: {}\n\n", header.scene);
    for l in &header.lines {
        let _ = writeln!(md, "- {l}");
    }
    md.push_str("\n## Breakdown points\n\nFirst magnitude whose worst relative error of La or Ld (over R, G, B) exceeds 10 %; \"none\": no magnitude swept breaks it.\n\n");
    md.push_str(&breakdown_table(breakdowns));
    let wrong = |p: &&Point| p.status == "ok" && p.la_err.max(p.ld_err) > BREAKDOWN;
    let _ = write!(
        md,
        "\n## Confidence\n\n- Truth within 2 reported standard errors: {:.1} % of the (point, channel, term) triples with a standard error.\n\
         - Status \"ok\" with an error above 10 %: {} of {} \"ok\" points ({:.1} %).\n\
         - Without the global gains no capture can reveal (white balance, albedo scale: the model fits them exactly): {} of {} ({:.1} %).\n",
        100.0 * cal.within_2se,
        cal.ok_but_wrong,
        cal.ok_points,
        100.0 * cal.ok_but_wrong as f64 / cal.ok_points.max(1) as f64,
        cal.ok_but_wrong_observable,
        cal.ok_points_observable,
        100.0 * cal.ok_but_wrong_observable as f64 / cal.ok_points_observable.max(1) as f64,
    );
    let bad: Vec<&Point> = points.iter().filter(wrong).collect();
    if !bad.is_empty() {
        md.push_str("\n\"ok\" points with an error above 10 %:\n\n| degradation | magnitude | solver | La error | Ld error |\n|---|---|---|---|---|\n");
        for p in bad {
            let _ = writeln!(
                md,
                "| {} | {} | {:?} | {:.1} % | {:.1} % |",
                p.degradation.name(),
                p.magnitude,
                p.method,
                100.0 * p.la_err,
                100.0 * p.ld_err
            );
        }
    }
    md.push_str("\n## Degradations\n\nFilled marks: status \"ok\"; hollow: \"uncertain\" or \"degenerate\". Vertical lines: breakdown points.\n\n");
    for (d, c) in &charts {
        let _ = writeln!(md, "### {}\n\n![{}]({c})\n", d.name(), d.name());
    }
    if !temporal.is_empty() {
        md.push_str("## Temporal stability\n\nJitter: RMS second difference of the estimate over its mean (after the filter's first 10 estimates). Lag: frames after a step until the filtered Ld stays within 5 % of the new truth.\n\n");
    }
    for (t, chart) in temporal.iter().zip(&temporal_charts) {
        let _ = writeln!(md, "### {}\n", t.title);
        md.push_str(
            "| channel | jitter raw | jitter filtered | reduction | worst lag after a step |\n|---|---|---|---|---|\n",
        );
        for k in 0..3 {
            let x = t.run.ld_summary(k);
            let (jr, jf) = (x.jitter_raw, x.jitter_filtered);
            let _ = writeln!(md, "| Ld {} | {jr:.5} | {jf:.5} | {:.1}x | {} |", ["R", "G", "B"][k], jr / jf, x.lag);
        }
        let _ = writeln!(md, "\n![{}]({chart})\n", t.title);
    }
    let mut csv = String::from("degradation,magnitude,method,status,la_err,ld_err,within_2se,with_se\n");
    for p in points {
        let _ = writeln!(
            csv,
            "{},{},{:?},{},{},{},{},{}",
            p.degradation.name(),
            p.magnitude,
            p.method,
            p.status,
            p.la_err,
            p.ld_err,
            p.within_2se,
            p.with_se
        );
    }
    sunsky_io::output::write_file_named(&out.join("points.csv"), csv)?;
    let path = out.join("report.md");
    sunsky_io::output::write_file_named(&path, md)?;
    Ok(path)
}
