//! The study's report: `report.md` and charts (SVG + PNG) per scene: error against N and cold
//! time against N (log axes, one line per shadow resolution), and the Pareto front of cold time
//! against error with the knee (truth) and the auto pick (no truth) marked.

use super::{ConfigResult, Pick, StudyResults};
use crate::eval::charts::{chart, err, legend};
use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

const RES_COLOURS: [RGBColor; 5] = [
    RGBColor(30, 60, 210),
    RGBColor(210, 110, 20),
    RGBColor(20, 140, 40),
    RGBColor(160, 30, 160),
    RGBColor(90, 90, 90),
];

fn res_list(cs: &[&ConfigResult]) -> Vec<u32> {
    let mut r: Vec<u32> = cs.iter().map(|c| c.shadow_res).collect();
    r.sort_unstable();
    r.dedup();
    r
}

/// y against N on log-log axes, one line per shadow resolution.
fn versus_n<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    y_desc: &str,
    cs: &[&ConfigResult],
    y: fn(&ConfigResult) -> f64,
) -> Result<()> {
    root.fill(&WHITE).map_err(err)?;
    let pts: Vec<(f64, f64)> =
        cs.iter().map(|c| (c.lights as f64, y(c))).filter(|p| p.1.is_finite() && p.1 > 0.0).collect();
    let (xmax, ymin, ymax) = (
        pts.iter().map(|p| p.0).fold(2.0, f64::max) * 1.3,
        pts.iter().map(|p| p.1).fold(f64::MAX, f64::min).min(1.0) * 0.7,
        pts.iter().map(|p| p.1).fold(1e-6, f64::max) * 1.5,
    );
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d((0.8f64..xmax).log_scale(), (ymin.max(1e-7)..ymax).log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("hemisphere lights N (log)")
        .y_desc(y_desc)
        .label_style(("sans-serif", 12))
        .axis_desc_style(("sans-serif", 13))
        .draw()
        .map_err(err)?;
    for (k, r) in res_list(cs).into_iter().enumerate() {
        let col = RES_COLOURS[k % RES_COLOURS.len()];
        let mut line: Vec<(f64, f64)> = cs
            .iter()
            .filter(|c| c.shadow_res == r)
            .map(|c| (c.lights as f64, y(c)))
            .filter(|p| p.1.is_finite() && p.1 > 0.0)
            .collect();
        line.sort_by(|a, b| a.0.total_cmp(&b.0));
        chart
            .draw_series(LineSeries::new(line.clone(), col.stroke_width(2)))
            .map_err(err)?
            .label(format!("shadow maps {r}²"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2)));
        chart.draw_series(line.into_iter().map(|p| Circle::new(p, 3, col.filled()))).map_err(err)?;
    }
    legend(&mut chart, SeriesLabelPosition::MiddleRight)?;
    Ok(())
}

fn pareto_plot<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    cs: &[&ConfigResult],
    front: &[Pick],
    knee: Option<Pick>,
    auto: Option<Pick>,
    tol: f64,
) -> Result<()> {
    root.fill(&WHITE).map_err(err)?;
    let e = |x: f64| (100.0 * x).max(1e-4);
    let pts: Vec<(f64, f64)> = cs.iter().filter(|c| c.err.is_finite()).map(|c| (c.cold_ms.median, e(c.err))).collect();
    let (xmin, xmax) =
        (pts.iter().map(|p| p.0).fold(f64::MAX, f64::min) * 0.7, pts.iter().map(|p| p.0).fold(1.0, f64::max) * 1.4);
    let (ymin, ymax) = (
        pts.iter().map(|p| p.1).fold(f64::MAX, f64::min).min(100.0 * tol) * 0.5,
        pts.iter().map(|p| p.1).fold(1.0, f64::max) * 1.5,
    );
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d((xmin.max(1e-3)..xmax).log_scale(), (ymin.max(1e-5)..ymax).log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("cold time: hemisphere maps + c, ms (log)")
        .y_desc("worst La/Ld relative error, % (log)")
        .label_style(("sans-serif", 12))
        .axis_desc_style(("sans-serif", 13))
        .draw()
        .map_err(err)?;
    chart
        .draw_series(pts.iter().map(|&p| Circle::new(p, 3, RGBColor(150, 150, 150).filled())))
        .map_err(err)?
        .label("configuration (N, R)")
        .legend(|(x, y)| Circle::new((x + 10, y), 3, RGBColor(150, 150, 150).filled()));
    let fp: Vec<(f64, f64)> = front.iter().filter(|p| p.err.is_finite()).map(|p| (p.cold_ms, e(p.err))).collect();
    chart
        .draw_series(LineSeries::new(fp, BLACK.stroke_width(2)))
        .map_err(err)?
        .label("Pareto front")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    let tl = 100.0 * tol;
    chart
        .draw_series(LineSeries::new(vec![(xmin.max(1e-3), tl), (xmax, tl)], RED.mix(0.6)))
        .map_err(err)?
        .label(format!("tolerance {tl:.1}%"))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED.mix(0.6)));
    if let Some(k) = knee {
        chart
            .draw_series([TriangleMarker::new((k.cold_ms, e(k.err)), 9, RGBColor(20, 140, 40).filled())])
            .map_err(err)?
            .label(format!("knee with truth: N = {}, R = {}", k.lights, k.shadow_res))
            .legend(|(x, y)| TriangleMarker::new((x + 10, y), 6, RGBColor(20, 140, 40).filled()));
    }
    if let Some(a) = auto {
        chart
            .draw_series([Cross::new((a.cold_ms, e(a.err)), 9, RGBColor(30, 60, 210).stroke_width(3))])
            .map_err(err)?
            .label(format!("auto pick (no truth): N = {}, R = {}", a.lights, a.shadow_res))
            .legend(|(x, y)| Cross::new((x + 10, y), 6, RGBColor(30, 60, 210).stroke_width(2)));
    }
    legend(&mut chart, SeriesLabelPosition::MiddleRight)?;
    Ok(())
}

fn p(pk: &Option<Pick>) -> String {
    pk.map_or("—".into(), |k| {
        format!("N = {}, R = {}: {:.1} ms, error {:.2}%", k.lights, k.shadow_res, k.cold_ms, 100.0 * k.err)
    })
}

/// Writes report.md and the charts; returns the files.
pub fn write(r: &StudyResults, out: &Path) -> Result<Vec<PathBuf>> {
    let charts = out.join("charts");
    sunsky_io::output::create_dir_named(&charts)?;
    let mut files = vec![];
    let s = &r.settings;
    let mut md = String::new();
    let _ = writeln!(md, "# sunsky light-count study\n");
    let _ = writeln!(
        md,
        "Device {}. Image {}x{}; N in {:?}, shadow resolution R in {:?}; {} repeats (median, min–max). Camera view and truth: \
         M = {} lights at {}²; high-fidelity sky visibility c_hi: {} lights at {}². Error = worst relative error over the La and Ld \
         channels against the truth. Cold time = the digital view with its N hemisphere maps and c, nothing cached. Tolerance {:.1}%. \
         Sweep time {:.0} s.\n",
        r.device,
        s.width,
        s.height,
        s.lights,
        s.shadow_res,
        s.repeats,
        s.ref_lights,
        s.ref_shadow_res,
        s.c_ref_lights,
        s.ref_shadow_res,
        100.0 * s.tolerance,
        r.seconds
    );
    let _ = writeln!(md, "## Choice per scene\n");
    let _ = writeln!(
        md,
        "| scene | auto pick (no truth) | knee (with truth) | auto time / knee time | thesis N = 9 (per R) | time ~ N^a | time ~ R^b |\n|---|---|---|---|---|---|---|"
    );
    for sm in &r.summaries {
        let n9 = sm
            .thesis_n9
            .iter()
            .map(|k| format!("R {}: {:.1} ms, {:.1}%", k.shadow_res, k.cold_ms, 100.0 * k.err))
            .collect::<Vec<_>>()
            .join("; ");
        let f = |x: Option<f64>| x.map_or("—".into(), |x| format!("{x:.2}"));
        let ratio = match (sm.auto, sm.knee) {
            (Some(a), Some(k)) if k.cold_ms > 0.0 => format!("{:.2}", a.cold_ms / k.cold_ms),
            _ => "—".into(),
        };
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} |",
            sm.scene,
            p(&sm.auto),
            p(&sm.knee),
            ratio,
            n9,
            f(sm.exponent_lights),
            f(sm.exponent_res)
        );
    }
    let _ = writeln!(
        md,
        "\nAuto pick: the cheapest (N, R) whose La/Ld differ by less than T/2 from every larger N at its R and from the next larger R, \
         made without the truth. Knee: the cheapest (N, R) whose error against the truth is within T and stays within T for every larger N."
    );
    if let Some(c) = r.exponent_triangles {
        let _ = writeln!(md, "\nAcross scenes, cold time at the largest N and R grows as triangles^{c:.2}.");
    }
    if !r.extras.is_empty() {
        let _ = writeln!(md, "\n## Per scene: cached frame time and shadow paths\n");
        let _ = writeln!(
            md,
            "Per-frame time of the real-time loop with the maps cached does not depend on N (see tests/frame_loop.rs); it is measured once per R. \
             Shadow paths: cold time per light at N = 64, R = 512.\n"
        );
        let _ = writeln!(md, "| scene | triangles | cached frame ms per R | layered ms/light | per-layer ms/light |\n|---|---|---|---|---|");
        for e in &r.extras {
            let fm = e.frame_ms.iter().map(|(r, m)| format!("{r}: {m:.1}")).collect::<Vec<_>>().join(", ");
            let _ = writeln!(
                md,
                "| {} | {} | {} | {:.2} | {:.2} |",
                e.scene, e.triangles, fm, e.layered_ms_per_light, e.per_layer_ms_per_light
            );
        }
    }
    for sm in &r.summaries {
        let cs: Vec<&ConfigResult> = r.configs.iter().filter(|c| c.scene == sm.scene).collect();
        let _ = writeln!(md, "\n## {}\n", sm.scene);
        // The scene's name comes from its file: it stays inside --out whatever it says.
        let stem = |k: &str| sunsky_io::output::join_inside(&charts, format!("{}_{k}", sm.scene));
        let t1 = format!("{}: La/Ld error against N", sm.scene);
        let f1 =
            chart!(&stem("error_vs_n")?, 800, 450, |a| versus_n(a, &t1, "worst relative error (log)", &cs, |c| c.err))?;
        let t2 = format!("{}: cold time against N", sm.scene);
        let f2 = chart!(&stem("time_vs_n")?, 800, 450, |a| versus_n(a, &t2, "cold time, ms (log)", &cs, |c| c
            .cold_ms
            .median))?;
        let t3 = format!("{}: sky visibility RMSE against N", sm.scene);
        let f3 = chart!(&stem("c_rmse_vs_n")?, 800, 450, |a| versus_n(a, &t3, "RMSE of c vs c_hi (log)", &cs, |c| c
            .c_rmse))?;
        let t4 = format!("{}: time against error", sm.scene);
        let f4 = chart!(&stem("pareto")?, 800, 500, |a| pareto_plot(
            a,
            &t4,
            &cs,
            &sm.pareto,
            sm.knee,
            sm.auto,
            s.tolerance
        ))?;
        for f in [&f1, &f2, &f3, &f4] {
            let name = f[1].file_name().unwrap().to_string_lossy().to_string();
            let _ = writeln!(md, "![{name}](charts/{name})\n");
        }
        files.extend(f1.into_iter().chain(f2).chain(f3).chain(f4));
        let _ = writeln!(
            md,
            "| N | R | cold ms (min–max) | c RMSE | La err | Ld err | PSNR obj+shadow dB | pool MiB | fit |\n|---|---|---|---|---|---|---|---|---|"
        );
        let mx = |v: &[f64; 3]| 100.0 * v.iter().fold(0.0f64, |a, &b| a.max(b));
        for c in &cs {
            let _ = writeln!(
                md,
                "| {} | {} | {:.1} ({:.1}–{:.1}) | {:.4} | {:.2}% | {:.2}% | {} | {:.1} | {} |",
                c.lights,
                c.shadow_res,
                c.cold_ms.median,
                c.cold_ms.min,
                c.cold_ms.max,
                c.c_rmse,
                mx(&c.la_err),
                mx(&c.ld_err),
                c.psnr_object_shadow_db.map_or("exact".into(), |x| format!("{x:.1}")),
                c.pool_bytes as f64 / (1024.0 * 1024.0),
                c.fit.join(" / ")
            );
        }
    }
    let path = out.join("report.md");
    sunsky_io::output::write_file_named(&path, md)?;
    files.push(path);
    Ok(files)
}
