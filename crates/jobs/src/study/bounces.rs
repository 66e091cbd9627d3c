//! The study's bounces axis (issue 17): how many bounces of light a scene needs, speed against
//! accuracy, on path-traced photos (light really bounces there; sunsky's own camera view has
//! none to count). `sunsky study --path-traced DIR --bounces 0,1,2,3`.
//!
//! Per scene with a reference folder `DIR/SCENE` (`tools/mitsuba_reference.py`: the photo at the
//! scene's own sun and sky, interreflected), per (N, R) of the study's grid: photo mode's
//! digital view at the photo's size and footprint with the bounce light of every order up to
//! the largest K asked (one bake gives them all), then per K the estimate with K bounces:
//! - error: the worst relative La/Ld error against the light the photo was rendered with;
//! - cost: the digital view, and for K > 0 the bounce renderer's set-up and orders 1..=K
//!   (`photo::ViewTimes::cost_ms`; one timed run, wall time);
//! - the status.
//!
//! The auto pick covers bounces: at every (N, R), `--bounces auto`'s choice (held-out residual,
//! no truth); per scene the pick is that choice at the study's own auto pick (N, R) when it is
//! in the grid, else at the largest N and R. The knee (with the truth): the cheapest (N, R, K)
//! within the tolerance.

use super::{Progress, StudySettings};
use crate::eval::path_traced::Reference;
use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use sunsky_gpu::vk::VulkanCore;
use sunsky_io::scene::Scene;
use sunsky_render::photo::{digital_view_timed, fit_bounces, Bounces, Footprint, AUTO_MAX_BOUNCES};
use sunsky_render::renderer::{BounceConfig, RenderConfig};

/// One (N, R, K) on one scene's path-traced photo.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct BounceResult {
    pub scene: String,
    pub lights: u32,
    pub shadow_res: u32,
    pub bounces: u32,
    /// Wall ms: the digital view, plus for K > 0 the bounce set-up and orders 1..=K.
    pub cost_ms: f64,
    /// Bounce orders baked into `cost_ms` (K: deterministic, unlike the time).
    pub orders_baked: u32,
    /// Worst relative La/Ld error against the photo's light.
    pub err: f64,
    pub status: String,
}

/// `--bounces auto` at one (N, R): what it chose and how far off that is.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct AutoBounces {
    pub scene: String,
    pub lights: u32,
    pub shadow_res: u32,
    pub bounces: u32,
    pub err: f64,
    pub cost_ms: f64,
    pub reason: String,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct BounceSummary {
    pub scene: String,
    /// `--bounces auto` at the study's auto (N, R) (or the largest N and R).
    pub auto: Option<AutoBounces>,
    /// The cheapest (N, R, K) within the tolerance of the truth.
    pub knee: Option<BounceResult>,
    /// Per K: the smallest error over the grid.
    pub best_per_k: Vec<(u32, f64)>,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct BounceStudy {
    pub references: PathBuf,
    pub bounces: Vec<u32>,
    /// The bounce maps: M directions, R texels a side.
    pub directions: u32,
    pub res: u32,
    pub results: Vec<BounceResult>,
    pub auto: Vec<AutoBounces>,
    pub summaries: Vec<BounceSummary>,
}

/// Checks the axis' settings before anything is rendered: K within 0..=AUTO_MAX_BOUNCES, and a
/// reference folder for at least one scene.
pub fn check(refs: &Path, bounces: &[u32], scenes: &[Scene]) -> Result<()> {
    if bounces.is_empty() {
        bail!("--bounces needs at least one value");
    }
    if let Some(k) = bounces.iter().find(|&&k| k > AUTO_MAX_BOUNCES) {
        bail!("--bounces {k}: the study's axis takes 0..={AUTO_MAX_BOUNCES}");
    }
    if !scenes.iter().any(|s| refs.join(&s.name).join("reference.json").is_file()) {
        bail!(
            "--path-traced {}: no reference folder for any of the scenes ({}); render them with ./ci/path-traced-references {}",
            refs.display(),
            scenes.iter().map(|s| s.name.as_str()).collect::<Vec<_>>().join(", "),
            refs.display()
        );
    }
    Ok(())
}

/// Runs the axis over `scenes` (those with a reference folder), the (N, R) grid of `s`;
/// `auto_nr` per scene: the study's own auto pick, where it made one.
#[allow(clippy::too_many_arguments)]
pub fn run(
    core: &Arc<VulkanCore>,
    scenes: &[Scene],
    s: &StudySettings,
    refs: &Path,
    bounces: &[u32],
    auto_nr: &[(String, u32, u32)],
    progress: &mut Progress<'_>,
) -> Result<BounceStudy> {
    check(refs, bounces, scenes)?;
    let mut ks: Vec<u32> = bounces.to_vec();
    ks.sort_unstable();
    ks.dedup();
    // Every order auto compares (`check` keeps every K within them).
    let d = BounceConfig::default();
    let cfg = BounceConfig { bounces: AUTO_MAX_BOUNCES, ..d };
    let lights = super::sorted_unique(&s.lights);
    let res = super::sorted_unique(&s.shadow_res);
    let with_refs: Vec<&Scene> =
        scenes.iter().filter(|sc| refs.join(&sc.name).join("reference.json").is_file()).collect();
    let total = (with_refs.len() * lights.len() * res.len()) as u64;
    let (mut results, mut autos, mut done) = (vec![], vec![], 0u64);
    for scene in &with_refs {
        let dir = refs.join(&scene.name);
        let reference = Reference::load(&dir).with_context(|| format!("--path-traced {}", dir.display()))?;
        let photo = reference.photo(scene.light.la, scene.light.ld, true, false);
        let (w, h) = (photo.width, photo.height);
        let footprint = Footprint::Auto.resolve(w, h);
        for &r in &res {
            for &n in &lights {
                progress(done, total, &format!("{} with bounce light: N = {n}, R = {r}", scene.name));
                let config = RenderConfig {
                    width: w,
                    height: h,
                    shadow_res: r,
                    ref_shadow_res: r,
                    batch_layers: 32,
                    ..Default::default()
                };
                let (mut capture, orders, times) = digital_view_timed(core, scene, &config, n, footprint, Some(cfg))
                    .with_context(|| format!("{}: N = {n}, R = {r}", scene.name))?;
                capture.radiance = photo.estimate_radiance();
                let input = capture.estimate_input();
                let opts = sunsky_model::estimator::EstimateOptions::default();
                let truth = (scene.light.la.map(f64::from), scene.light.ld.map(f64::from));
                let worst =
                    |e: &sunsky_model::estimator::Estimate| crate::eval::path_traced::worst(e, truth.0, truth.1);
                for &k in &ks {
                    let fit = fit_bounces(&input, &orders, Bounces::Fixed(k), &opts)?;
                    results.push(BounceResult {
                        scene: scene.name.clone(),
                        lights: n,
                        shadow_res: r,
                        bounces: k,
                        cost_ms: times.cost_ms(k as usize),
                        orders_baked: k,
                        err: worst(&fit.estimate),
                        status: fit.estimate.status().to_string(),
                    });
                }
                let fit = fit_bounces(&input, &orders, Bounces::Auto, &opts)?;
                autos.push(AutoBounces {
                    scene: scene.name.clone(),
                    lights: n,
                    shadow_res: r,
                    bounces: fit.bounces as u32,
                    err: worst(&fit.estimate),
                    // Auto bakes every order up to the largest it compares.
                    cost_ms: times.cost_ms(AUTO_MAX_BOUNCES as usize),
                    reason: fit.choice.map(|c| c.reason).unwrap_or_default(),
                });
                done += 1;
            }
        }
    }
    let summaries = with_refs
        .iter()
        .map(|scene| {
            let name = &scene.name;
            let rs: Vec<&BounceResult> = results.iter().filter(|r| &r.scene == name).collect();
            let knee = rs
                .iter()
                .filter(|r| r.err <= s.tolerance)
                .min_by(|a, b| a.cost_ms.total_cmp(&b.cost_ms))
                .map(|r| (*r).clone());
            let best_per_k = ks
                .iter()
                .map(|&k| (k, rs.iter().filter(|r| r.bounces == k).map(|r| r.err).fold(f64::INFINITY, f64::min)))
                .collect();
            let (n, r) = auto_nr
                .iter()
                .find(|(s, _, _)| s == name)
                .map(|&(_, n, r)| (n, r))
                .filter(|(n, r)| lights.contains(n) && res.contains(r))
                .unwrap_or((*lights.last().expect("lights"), *res.last().expect("res")));
            let auto = autos.iter().find(|a| &a.scene == name && a.lights == n && a.shadow_res == r).cloned();
            BounceSummary { scene: name.clone(), auto, knee, best_per_k }
        })
        .collect();
    Ok(BounceStudy {
        references: refs.to_path_buf(),
        bounces: ks,
        directions: d.directions,
        res: d.res,
        results,
        auto: autos,
        summaries,
    })
}

/// Writes bounces.json, and the section of report.md with a chart per scene (error against
/// cost, one series per K, the auto pick marked); returns the files and the section.
pub fn write(b: &BounceStudy, out: &Path, tolerance: f64) -> Result<(Vec<PathBuf>, String)> {
    use std::fmt::Write as _;
    let json = out.join("bounces.json");
    sunsky_io::output::write_file_named(&json, serde_json::to_string_pretty(b)?)?;
    let mut files = vec![json];
    let charts = out.join("charts");
    sunsky_io::output::create_dir_named(&charts)?;
    let mut md = String::new();
    let _ = writeln!(
        md,
        "\n## Bounces (against the path tracer)\n\nPhoto mode on each scene's path-traced photo (`{}`, interreflected, the scene's own sun and sky): \
         per (N, R) the digital view at the photo's footprint and bounce maps of M = {} directions at {}², then the estimate with K = {:?} \
         bounces. Error: worst relative La/Ld error against the light the photo was rendered with. Cost: wall time of the digital view, \
         plus for K > 0 the bounce renderer's set-up and orders 1..=K (one run). Auto: `--bounces auto`'s choice by held-out residual \
         (no truth), at the study's auto (N, R) where it is in the grid, else at the largest. Knee: the cheapest (N, R, K) within {:.1} %.\n",
        b.references.display(),
        b.directions,
        b.res,
        b.bounces,
        100.0 * tolerance
    );
    let _ = writeln!(md, "| scene | auto (no truth) | knee (with truth) | best error per K |\n|---|---|---|---|");
    for sm in &b.summaries {
        let auto = sm.auto.as_ref().map_or("—".into(), |a| {
            format!(
                "N = {}, R = {}, K = {}: {:.0} ms, error {:.2} %",
                a.lights,
                a.shadow_res,
                a.bounces,
                a.cost_ms,
                100.0 * a.err
            )
        });
        let knee = sm.knee.as_ref().map_or("none within tolerance".into(), |k| {
            format!(
                "N = {}, R = {}, K = {}: {:.0} ms, error {:.2} %",
                k.lights,
                k.shadow_res,
                k.bounces,
                k.cost_ms,
                100.0 * k.err
            )
        });
        let best =
            sm.best_per_k.iter().map(|(k, e)| format!("K {k}: {:.2} %", 100.0 * e)).collect::<Vec<_>>().join(", ");
        let _ = writeln!(md, "| {} | {auto} | {knee} | {best} |", sm.scene);
    }
    for sm in &b.summaries {
        let rs: Vec<&BounceResult> = b.results.iter().filter(|r| r.scene == sm.scene).collect();
        let stem = sunsky_io::output::join_inside(&charts, format!("{}_bounces", sm.scene))?;
        let title = format!("{}: error against cost, per bounce count K (path-traced photo)", sm.scene);
        let f = crate::eval::charts::chart!(&stem, 800, 500, |a| plot(a, &title, &rs, sm.auto.as_ref(), tolerance))?;
        let name = f[1].file_name().unwrap().to_string_lossy().to_string();
        let _ = writeln!(md, "\n![{name}](charts/{name})\n");
        files.extend(f);
        let _ = writeln!(md, "| N | R | K | cost ms | error | status |\n|---|---|---|---|---|---|");
        for r in &rs {
            let _ = writeln!(
                md,
                "| {} | {} | {} | {:.0} | {:.2} % | {} |",
                r.lights,
                r.shadow_res,
                r.bounces,
                r.cost_ms,
                100.0 * r.err,
                r.status
            );
        }
    }
    Ok((files, md))
}

const K_COLOURS: [plotters::style::RGBColor; 4] = [
    plotters::style::RGBColor(90, 90, 90),
    plotters::style::RGBColor(30, 60, 210),
    plotters::style::RGBColor(210, 110, 20),
    plotters::style::RGBColor(20, 140, 40),
];

fn plot<DB: plotters::prelude::DrawingBackend>(
    root: &plotters::prelude::DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    rs: &[&BounceResult],
    auto: Option<&AutoBounces>,
    tol: f64,
) -> Result<()> {
    use crate::eval::charts::{err, legend};
    use plotters::prelude::*;
    root.fill(&WHITE).map_err(err)?;
    let e = |x: f64| (100.0 * x).clamp(1e-3, 1e4);
    let pts: Vec<&&BounceResult> = rs.iter().filter(|r| r.err.is_finite()).collect();
    let xmin = pts.iter().map(|r| r.cost_ms).fold(f64::MAX, f64::min).max(1e-3) * 0.7;
    let xmax = pts.iter().map(|r| r.cost_ms).fold(1.0, f64::max) * 1.4;
    let ymin = pts.iter().map(|r| e(r.err)).fold(f64::MAX, f64::min).min(100.0 * tol) * 0.5;
    let ymax = pts.iter().map(|r| e(r.err)).fold(1.0, f64::max) * 1.5;
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 16))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d((xmin.min(xmax * 0.5)..xmax).log_scale(), (ymin.max(1e-3)..ymax).log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("cost: digital view + bounce bake, ms (log)")
        .y_desc("worst La/Ld relative error, % (log)")
        .label_style(("sans-serif", 12))
        .axis_desc_style(("sans-serif", 13))
        .draw()
        .map_err(err)?;
    let mut ks: Vec<u32> = pts.iter().map(|r| r.bounces).collect();
    ks.sort_unstable();
    ks.dedup();
    for k in ks {
        let colour = K_COLOURS[(k as usize).min(K_COLOURS.len() - 1)];
        chart
            .draw_series(
                pts.iter().filter(|r| r.bounces == k).map(|r| Circle::new((r.cost_ms, e(r.err)), 4, colour.filled())),
            )
            .map_err(err)?
            .label(format!("K = {k} bounces"))
            .legend(move |(x, y)| Circle::new((x + 10, y), 4, colour.filled()));
    }
    let tl = 100.0 * tol;
    chart
        .draw_series(LineSeries::new(vec![(xmin.min(xmax * 0.5), tl), (xmax, tl)], RED.mix(0.6)))
        .map_err(err)?
        .label(format!("tolerance {tl:.1}%"))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED.mix(0.6)));
    if let Some(a) = auto {
        chart
            .draw_series([Cross::new((a.cost_ms, e(a.err)), 9, BLACK.stroke_width(3))])
            .map_err(err)?
            .label(format!("auto (no truth): N = {}, R = {}, K = {}", a.lights, a.shadow_res, a.bounces))
            .legend(|(x, y)| Cross::new((x + 10, y), 6, BLACK.stroke_width(2)));
    }
    legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    Ok(())
}
