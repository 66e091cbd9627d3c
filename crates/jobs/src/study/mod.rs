//! `sunsky study`: how many hemisphere lights N and what shadow-map resolution R a scene needs,
//! speed against accuracy.
//!
//! Per scene, once: the camera view and the truth at the reference fidelity (M lights at R_ref),
//! a high-fidelity sky visibility `c_hi` (`c_ref_lights` at R_ref), the cached per-frame time
//! per R (the real-time loop, where a frame's work does not depend on N), and the layered against
//! the per-layer shadow path. Per configuration (N, R):
//! - cold time: the digital view with its N hemisphere maps and `c`, nothing cached (median,
//!   min, max of `repeats`, after a warm-up that compiles the pipelines);
//! - RMSE of `c` against `c_hi` over foreground pixels;
//! - La/Ld relative error against the truth (camera view at the reference fidelity) and the
//!   composite's PSNR over the object and its shadow (`insert::run_with`);
//! - the pool's bytes.
//!
//! `--auto --tolerance T` picks, without the truth, the cheapest configuration whose La/Ld differ
//! by less than T/2 from every larger N at its R and from the next larger R (self-consistency);
//! the report sets it against the knee found with the truth (the cheapest configuration whose
//! error is within T and stays within T for every larger N), on the Pareto front of cold time
//! against error.
//!
//! Scale out: `--shard i/n` runs configurations whose global index is i mod n (and the per-scene
//! extras of scenes whose index is i mod n); `sunsky study merge DIR...` combines shard folders.

pub mod bounces;
pub mod report;

use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;
use sunsky_gpu::passes::shadow::ShadowPath;
use sunsky_gpu::vk::VulkanCore;
use sunsky_io::scene::{load_scene, Scene};
use sunsky_model::estimator::Fit;
use sunsky_render::frame_loop::{FrameLoop, LoopSettings};
use sunsky_render::insert::{object_mesh, run_with, CameraReference, InsertSettings, ObjectKind};
use sunsky_render::renderer::{FrameParams, InsertObject, RenderConfig, Renderer};

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct StudySettings {
    pub width: u32,
    pub height: u32,
    pub lights: Vec<u32>,
    pub shadow_res: Vec<u32>,
    pub repeats: u32,
    /// Camera view and truth: M lights at `ref_shadow_res`.
    pub ref_lights: u32,
    pub ref_shadow_res: u32,
    /// Lights of the high-fidelity sky visibility `c_hi`.
    pub c_ref_lights: u32,
    /// Self-consistency tolerance of the auto pick (relative, on La and Ld).
    pub tolerance: f64,
    /// (i, n): this process runs every n-th configuration from i.
    pub shard: Option<(u32, u32)>,
}

impl Default for StudySettings {
    fn default() -> Self {
        StudySettings {
            width: 320,
            height: 240,
            lights: vec![1, 2, 4, 9, 16, 32, 64, 128, 256, 512],
            shadow_res: vec![256, 512, 1024],
            repeats: 3,
            ref_lights: 1024,
            ref_shadow_res: 1024,
            c_ref_lights: 2048,
            tolerance: 0.02,
            shard: None,
        }
    }
}

/// Median, min and max of repeated timings (ms).
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Timing {
    pub median: f64,
    pub min: f64,
    pub max: f64,
}

impl Timing {
    pub fn of(v: &[f64]) -> Timing {
        let mut s = v.to_vec();
        s.sort_by(|a, b| a.total_cmp(b));
        if s.is_empty() {
            return Timing::default();
        }
        Timing { median: s[s.len() / 2], min: s[0], max: s[s.len() - 1] }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ConfigResult {
    /// Global index (scene-major, then R, then N): what `--shard` splits on.
    pub index: usize,
    pub scene: String,
    pub lights: u32,
    pub shadow_res: u32,
    pub cold_ms: Timing,
    /// What a cold frame asks of the device, deterministic (the same on every machine and run):
    /// the texels its passes render (shadow-map layers and targets, counted by the core as
    /// render area x layers) plus the sky-visibility pass's shadow-map lookups (N per pixel).
    /// Tests compare picks by this; the report compares them by `cold_ms` too. (0 in shards
    /// written before it was measured.)
    #[serde(default)]
    pub work: u64,
    pub c_rmse: f64,
    pub la: [f64; 3],
    pub ld: [f64; 3],
    pub la_err: [f64; 3],
    pub ld_err: [f64; 3],
    /// Worst relative error over La and Ld channels.
    pub err: f64,
    /// Which model was fitted (both terms, or the smaller model the data supports).
    pub fit: Vec<String>,
    pub fit_reason: Option<String>,
    pub psnr_object_shadow_db: Option<f64>,
    pub pool_bytes: u64,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SceneExtras {
    pub scene: String,
    pub triangles: usize,
    /// Per shadow resolution: the cached per-frame time of the real-time loop (ms, median).
    pub frame_ms: Vec<(u32, f64)>,
    /// Cold time per light of the layered and the per-layer shadow paths (ms), N = 64, R = 512.
    pub layered_ms_per_light: f64,
    pub per_layer_ms_per_light: f64,
    pub reference_seconds: f64,
}

/// A configuration in a summary.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
pub struct Pick {
    pub lights: u32,
    pub shadow_res: u32,
    pub cold_ms: f64,
    pub err: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SceneSummary {
    pub scene: String,
    /// The cheapest configuration within the tolerance of the truth that stays within it for
    /// every larger N (see `knee`).
    pub knee: Option<Pick>,
    /// The self-consistent pick made without the truth.
    pub auto: Option<Pick>,
    /// The thesis's configuration: N = 9 at the smallest R that has it.
    pub thesis_n9: Vec<Pick>,
    /// Configurations on the Pareto front of cold time against error.
    pub pareto: Vec<Pick>,
    /// Fitted exponents: cold time ~ N^a (N >= 16), ~ R^b (largest N).
    pub exponent_lights: Option<f64>,
    pub exponent_res: Option<f64>,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct StudyResults {
    pub settings: StudySettings,
    pub device: String,
    pub configs: Vec<ConfigResult>,
    pub extras: Vec<SceneExtras>,
    pub summaries: Vec<SceneSummary>,
    /// Cold time ~ triangles^c across scenes (largest N and R), when there are several scenes.
    pub exponent_triangles: Option<f64>,
    pub seconds: f64,
}

pub fn validate(s: &StudySettings) -> Result<()> {
    if s.lights.is_empty() || s.shadow_res.is_empty() {
        bail!("--lights and --shadow-res need at least one value each");
    }
    for &n in &s.lights {
        sunsky_io::settings::lights("lights", n).map_err(|e| anyhow::anyhow!(e.for_flag()))?;
    }
    for (field, n) in [("ref_lights", s.ref_lights), ("c_ref_lights", s.c_ref_lights)] {
        sunsky_io::settings::lights(field, n).map_err(|e| anyhow::anyhow!(e.for_flag()))?;
    }
    for &r in s.shadow_res.iter().chain([&s.ref_shadow_res]) {
        if !(64..=4096).contains(&r) {
            bail!("shadow resolution {r}: must be within 64..=4096");
        }
    }
    if s.repeats == 0 {
        bail!("--repeats 0: must be at least 1");
    }
    if !(s.tolerance.is_finite() && s.tolerance > 0.0) {
        bail!("--tolerance {}: must be a positive fraction (0.02 = 2%)", s.tolerance);
    }
    if let Some((i, n)) = s.shard {
        if n == 0 || i >= n || n > MAX_SHARDS {
            bail!("--shard {i}/{n}: needs 0 <= i < n <= {MAX_SHARDS}");
        }
    }
    Ok(())
}

/// Most shards a sweep is split into (a merge keeps one flag per shard).
pub const MAX_SHARDS: u32 = 4096;

/// Parses "i/n".
pub fn parse_shard(t: &str) -> Result<(u32, u32)> {
    let (a, b) = t.split_once('/').with_context(|| format!("--shard {t}: expected i/n, e.g. 0/4"))?;
    let i = a.trim().parse().with_context(|| format!("--shard {t}: '{a}' is not a number"))?;
    let n = b.trim().parse().with_context(|| format!("--shard {t}: '{b}' is not a number"))?;
    Ok((i, n))
}

fn sorted_unique(v: &[u32]) -> Vec<u32> {
    let mut v = v.to_vec();
    v.sort_unstable();
    v.dedup();
    v
}

pub type Progress<'a> = dyn FnMut(u64, u64, &str) + 'a;

/// Runs the sweep over `scenes` (paths).
/// Loads every scene file of a study, before anything is rendered: a bad one fails now, not
/// after minutes of rendering. Names must differ: they name the charts and rows.
pub fn load_scenes(scenes: &[PathBuf]) -> Result<Vec<Scene>> {
    if scenes.is_empty() {
        bail!("study: give at least one scene file");
    }
    let loaded: Vec<Scene> = scenes.iter().map(|p| load_scene(p)).collect::<Result<_, _>>()?;
    for (i, a) in loaded.iter().enumerate() {
        if let Some(b) = loaded[..i].iter().position(|b| b.name == a.name) {
            bail!(
                "{} and {}: both scenes are named '{}' (their charts would overwrite each other)",
                scenes[b].display(),
                scenes[i].display(),
                a.name
            );
        }
    }
    Ok(loaded)
}

/// Runs the study over `scenes` (from `load_scenes`).
pub fn run(
    core: &Arc<VulkanCore>,
    scenes: &[Scene],
    s: &StudySettings,
    progress: &mut Progress<'_>,
) -> Result<StudyResults> {
    validate(s)?;
    if scenes.is_empty() {
        bail!("study: give at least one scene");
    }
    let t0 = Instant::now();
    let lights = sorted_unique(&s.lights);
    let res = sorted_unique(&s.shadow_res);
    let per_scene = lights.len() * res.len();
    let (shard_i, shard_n) = s.shard.unwrap_or((0, 1));
    let mine = |index: usize| index % shard_n as usize == shard_i as usize;
    let total = (0..scenes.len() * per_scene).filter(|&i| mine(i)).count() as u64 + scenes.len() as u64;
    let mut done = 0u64;
    let mut configs = vec![];
    let mut extras = vec![];
    for (si, scene) in scenes.iter().enumerate() {
        let indices: Vec<usize> = (si * per_scene..(si + 1) * per_scene).filter(|&i| mine(i)).collect();
        let extra_here = si % shard_n as usize == shard_i as usize;
        if indices.is_empty() && !extra_here {
            continue;
        }
        progress(done, total, &format!("{}: reference (M = {}, c_hi = {})", scene.name, s.ref_lights, s.c_ref_lights));
        let tr = Instant::now();
        let reference = Reference::new(core, scene, s)?;
        let reference_seconds = tr.elapsed().as_secs_f64();
        for index in indices {
            let k = index - si * per_scene;
            let (r, n) = (res[k / lights.len()], lights[k % lights.len()]);
            progress(done, total, &format!("{}: N = {n}, R = {r}", scene.name));
            configs.push(configuration(core, scene, s, &reference, index, n, r)?);
            done += 1;
        }
        if extra_here {
            progress(done, total, &format!("{}: per-frame time, shadow paths", scene.name));
            extras.push(scene_extras(core, scene, s, &res, reference_seconds)?);
        }
        done += 1;
    }
    progress(total, total, "summary");
    Ok(summarise(s.clone(), core.device_name.clone(), configs, extras, t0.elapsed().as_secs_f64()))
}

/// What every configuration of a scene is compared against.
struct Reference {
    camera: CameraReference,
    c_hi: Vec<f32>,
    foreground: Vec<bool>,
    spot: (glam::Vec3, f32),
}

fn config(s: &StudySettings, r: u32) -> RenderConfig {
    RenderConfig {
        width: s.width,
        height: s.height,
        shadow_res: r,
        ref_shadow_res: s.ref_shadow_res,
        batch_layers: 32,
        ..Default::default()
    }
}

fn insert_settings(s: &StudySettings, n: u32, r: u32, spot: (glam::Vec3, f32)) -> InsertSettings {
    InsertSettings {
        config: config(s, r),
        lights: n,
        ref_lights: s.ref_lights,
        object: ObjectKind::Sphere,
        at: spot.0,
        radius: spot.1,
        albedo: [0.8; 3],
        estimate: Default::default(),
    }
}

impl Reference {
    fn new(core: &Arc<VulkanCore>, scene: &Scene, s: &StudySettings) -> Result<Reference> {
        let spot = scene.object.with_context(|| format!("scene {} has no [object] spot", scene.name))?;
        let spot = (spot.position, spot.radius);
        // The camera view and truth: one full insertion at the smallest digital fidelity.
        let (_, camera) = run_with(core, scene, &insert_settings(s, 1, s.ref_shadow_res, spot), None, &mut |_| {})
            .with_context(|| format!("{}: camera view and truth", scene.name))?;
        let hi = digital_view(core, scene, s, (s.c_ref_lights, s.ref_shadow_res), ShadowPath::Layered, 0, true)?;
        let (c_hi, foreground) = hi.c.expect("read_c");
        Ok(Reference { camera, c_hi, foreground, spot })
    }
}

/// What one digital-view renderer measured: the cold times (ms) of `repeats` renders with `n`
/// lights, then, when asked, `c` and the foreground mask from one more render with readback,
/// and the pool's bytes.
struct DigitalView {
    times: Vec<f64>,
    /// `ConfigResult::work` of one cold render.
    work: u64,
    c: Option<(Vec<f32>, Vec<bool>)>,
    pool_bytes: u64,
}

/// Renders the digital view with `n` lights at `r`: a warm-up frame first (pipelines compile at
/// first use), then `repeats` timed renders without readback, then one with readback if
/// `read_c`. One renderer serves them all.
fn digital_view(
    core: &Arc<VulkanCore>,
    scene: &Scene,
    s: &StudySettings,
    (n, r): (u32, u32),
    path: ShadowPath,
    repeats: u32,
    read_c: bool,
) -> Result<DigitalView> {
    let mut cfg = config(s, r);
    cfg.ref_shadow_res = r.min(cfg.ref_shadow_res);
    let mut rd = Renderer::new(core.clone(), scene.clone(), cfg)?;
    let mut p = FrameParams::from_scene(scene, 1);
    p.camera_view = false;
    p.capture = false;
    p.path = path;
    p.lights = 1;
    rd.render_frame(&p, &mut |_, _| {})?;
    p.lights = n;
    let mut times = Vec::with_capacity(repeats as usize);
    let mut texels = None;
    for _ in 0..repeats {
        let before = core.recorded();
        let t = Instant::now();
        rd.render_frame(&p, &mut |_, _| {})?;
        times.push(t.elapsed().as_secs_f64() * 1e3);
        texels.get_or_insert(core.recorded().since(&before).texels);
    }
    let work = texels.unwrap_or(0) + n as u64 * s.width as u64 * s.height as u64;
    let c = if read_c {
        p.capture = true;
        rd.render_frame(&p, &mut |_, _| {})?;
        let cap = rd.read_capture(&p);
        let fg = (0..cap.sky_visibility.len()).map(|i| cap.is_foreground(i)).collect();
        Some((cap.sky_visibility, fg))
    } else {
        None
    };
    Ok(DigitalView { times, work, c, pool_bytes: rd.pool_stats().bytes })
}

fn configuration(
    core: &Arc<VulkanCore>,
    scene: &Scene,
    s: &StudySettings,
    rf: &Reference,
    index: usize,
    n: u32,
    r: u32,
) -> Result<ConfigResult> {
    let DigitalView { times, work, c, pool_bytes } =
        digital_view(core, scene, s, (n, r), ShadowPath::Layered, s.repeats, true)?;
    let (c, _) = c.expect("read_c");
    let (mut se, mut cnt) = (0.0f64, 0usize);
    for i in 0..c.len() {
        if rf.foreground[i] {
            let d = (c[i] - rf.c_hi[i]) as f64;
            se += d * d;
            cnt += 1;
        }
    }
    let c_rmse = (se / cnt.max(1) as f64).sqrt();
    let (res, _) = run_with(core, scene, &insert_settings(s, n, r, rf.spot), Some(&rf.camera), &mut |_| {})
        .with_context(|| format!("{}: N = {n}, R = {r}", scene.name))?;
    let m = &res.metrics;
    let la_err = crate::eval::rel_err(m.estimate.la, m.truth.la);
    let ld_err = crate::eval::rel_err(m.estimate.ld, m.truth.ld);
    let err = la_err.iter().chain(&ld_err).fold(0.0f64, |a, &b| if b.is_finite() { a.max(b) } else { f64::INFINITY });
    Ok(ConfigResult {
        index,
        scene: scene.name.clone(),
        lights: n,
        shadow_res: r,
        cold_ms: Timing::of(&times),
        work,
        c_rmse,
        la: m.estimate.la,
        ld: m.estimate.ld,
        la_err,
        ld_err,
        err,
        fit: m.fits.iter().map(|&f| fit_name(f).to_string()).collect(),
        fit_reason: m.fit_reason.clone(),
        psnr_object_shadow_db: m.psnr_db.object_and_shadow,
        pool_bytes,
    })
}

fn scene_extras(
    core: &Arc<VulkanCore>,
    scene: &Scene,
    s: &StudySettings,
    res: &[u32],
    reference_seconds: f64,
) -> Result<SceneExtras> {
    let spot = scene.object.with_context(|| format!("scene {} has no [object] spot", scene.name))?;
    let mut frame_ms = vec![];
    for &r in res {
        let object =
            InsertObject { mesh: object_mesh(&ObjectKind::Sphere, spot.position, spot.radius)?, albedo: [0.8; 3] };
        let ls = LoopSettings {
            config: RenderConfig {
                width: s.width,
                height: s.height,
                shadow_res: r,
                ref_shadow_res: r,
                ..Default::default()
            },
            lights: 1,
            ref_lights: 1,
            ..Default::default()
        };
        let mut lp = FrameLoop::new(core.clone(), scene.clone(), object, ls)?;
        let rep = lp.run(24, 1, None, &mut |_| {})?;
        frame_ms.push((r, rep.frame_ms.p50));
    }
    let n = 64;
    let per_light = |path| -> Result<f64> {
        let t = digital_view(core, scene, s, (n, 512), path, s.repeats, false)?.times;
        Ok(Timing::of(&t).median / n as f64)
    };
    Ok(SceneExtras {
        scene: scene.name.clone(),
        triangles: scene.triangle_count(),
        frame_ms,
        layered_ms_per_light: per_light(ShadowPath::Layered)?,
        per_layer_ms_per_light: per_light(ShadowPath::PerLayer)?,
        reference_seconds,
    })
}

/// Least-squares slope of log y against log x.
fn loglog_slope(pts: &[(f64, f64)]) -> Option<f64> {
    let p: Vec<(f64, f64)> = pts.iter().filter(|(x, y)| *x > 0.0 && *y > 0.0).map(|(x, y)| (x.ln(), y.ln())).collect();
    if p.len() < 2 {
        return None;
    }
    let n = p.len() as f64;
    let (mx, my) = (p.iter().map(|q| q.0).sum::<f64>() / n, p.iter().map(|q| q.1).sum::<f64>() / n);
    let sxx: f64 = p.iter().map(|q| (q.0 - mx).powi(2)).sum();
    (sxx > 0.0).then(|| p.iter().map(|q| (q.0 - mx) * (q.1 - my)).sum::<f64>() / sxx)
}

fn pick(c: &ConfigResult) -> Pick {
    Pick { lights: c.lights, shadow_res: c.shadow_res, cold_ms: c.cold_ms.median, err: c.err }
}

/// The self-consistent pick, made without the truth: the cheapest (N, R) whose La/Ld differ by
/// less than `tol / 2` from every larger N at the same R (the estimate has settled, not merely
/// paused: at small N two neighbours can agree and both be wrong) and from the next larger R at
/// the same N. Half the tolerance, because agreement with the larger configurations bounds only
/// the change still to come, not the distance to the converged value; with the errors of these
/// sweeps shrinking roughly geometrically in N, half leaves the pick within `tol` of the truth
/// (measured: `sunsky study`, README). A configuration with nothing larger to compare with is
/// not a candidate.
pub fn auto_pick(cs: &[&ConfigResult], tol: f64) -> Option<Pick> {
    let tol = 0.5 * tol;
    let res = sorted_unique(&cs.iter().map(|c| c.shadow_res).collect::<Vec<_>>());
    let diff = |a: &ConfigResult, b: &ConfigResult| {
        let d = |x: &[f64; 3], y: &[f64; 3]| {
            (0..3).map(|k| (x[k] - y[k]).abs() / y[k].abs().max(1e-12)).fold(0.0f64, f64::max)
        };
        let v = d(&a.la, &b.la).max(d(&a.ld, &b.ld));
        if v.is_finite() {
            v
        } else {
            f64::INFINITY
        }
    };
    let mut best: Option<&ConfigResult> = None;
    for c in cs {
        let larger_n: Vec<&&ConfigResult> =
            cs.iter().filter(|o| o.shadow_res == c.shadow_res && o.lights > c.lights).collect();
        let next_r = res
            .iter()
            .find(|&&r| r > c.shadow_res)
            .and_then(|&r| cs.iter().find(|o| o.lights == c.lights && o.shadow_res == r));
        if larger_n.is_empty() && next_r.is_none() {
            continue;
        }
        let ok = larger_n.iter().all(|o| diff(c, o) < tol) && next_r.is_none_or(|o| diff(c, o) < tol);
        if ok && best.is_none_or(|b| c.cold_ms.median < b.cold_ms.median) {
            best = Some(c);
        }
    }
    best.map(pick)
}

/// The knee found with the truth: the cheapest (N, R) whose error is within `tol` and stays
/// within it for every larger N at the same R (a lucky configuration followed by worse ones is
/// not a knee).
pub fn knee(cs: &[&ConfigResult], tol: f64) -> Option<Pick> {
    cs.iter()
        .filter(|c| {
            c.err <= tol
                && cs.iter().filter(|o| o.shadow_res == c.shadow_res && o.lights > c.lights).all(|o| o.err <= tol)
        })
        .min_by(|a, b| a.cold_ms.median.total_cmp(&b.cold_ms.median))
        .map(|c| pick(c))
}

/// Configurations not beaten in both cold time and error by another.
pub fn pareto(cs: &[&ConfigResult]) -> Vec<Pick> {
    let mut v: Vec<Pick> = cs
        .iter()
        .filter(|c| {
            !cs.iter().any(|o| {
                o.cold_ms.median <= c.cold_ms.median && o.err < c.err
                    || o.cold_ms.median < c.cold_ms.median && o.err <= c.err
            })
        })
        .map(|c| pick(c))
        .collect();
    v.sort_by(|a, b| a.cold_ms.total_cmp(&b.cold_ms));
    v
}

/// Summaries from configurations (also what `merge` recomputes).
pub fn summarise(
    settings: StudySettings,
    device: String,
    mut configs: Vec<ConfigResult>,
    mut extras: Vec<SceneExtras>,
    seconds: f64,
) -> StudyResults {
    configs.sort_by_key(|c| c.index);
    let mut scenes: Vec<String> = vec![];
    for c in &configs {
        if !scenes.contains(&c.scene) {
            scenes.push(c.scene.clone());
        }
    }
    extras.sort_by_key(|e| scenes.iter().position(|s| *s == e.scene).unwrap_or(usize::MAX));
    let tol = settings.tolerance;
    let summaries: Vec<SceneSummary> = scenes
        .iter()
        .map(|name| {
            let cs: Vec<&ConfigResult> = configs.iter().filter(|c| &c.scene == name).collect();
            let front = pareto(&cs);
            let knee = knee(&cs, tol);
            let nmax = cs.iter().map(|c| c.lights).max().unwrap_or(1);
            let rmid = cs.iter().map(|c| c.shadow_res).min().unwrap_or(512);
            let el = loglog_slope(
                &cs.iter()
                    .filter(|c| c.shadow_res == rmid && c.lights >= 16)
                    .map(|c| (c.lights as f64, c.cold_ms.median))
                    .collect::<Vec<_>>(),
            );
            let er = loglog_slope(
                &cs.iter()
                    .filter(|c| c.lights == nmax)
                    .map(|c| (c.shadow_res as f64, c.cold_ms.median))
                    .collect::<Vec<_>>(),
            );
            SceneSummary {
                scene: name.clone(),
                knee,
                auto: auto_pick(&cs, tol),
                thesis_n9: cs.iter().filter(|c| c.lights == 9).map(|c| pick(c)).collect(),
                pareto: front,
                exponent_lights: el,
                exponent_res: er,
            }
        })
        .collect();
    let nmax = configs.iter().map(|c| c.lights).max().unwrap_or(1);
    let rmax = configs.iter().map(|c| c.shadow_res).max().unwrap_or(512);
    let tri: Vec<(f64, f64)> = configs
        .iter()
        .filter(|c| c.lights == nmax && c.shadow_res == rmax)
        .filter_map(|c| extras.iter().find(|e| e.scene == c.scene).map(|e| (e.triangles as f64, c.cold_ms.median)))
        .collect();
    StudyResults {
        settings,
        device,
        exponent_triangles: if tri.len() >= 2 { loglog_slope(&tri) } else { None },
        configs,
        extras,
        summaries,
        seconds,
    }
}

/// Combines shard folders (each with study.json) into one result.
pub fn merge(dirs: &[PathBuf]) -> Result<StudyResults> {
    if dirs.is_empty() {
        bail!("study merge: give the shard folders");
    }
    let mut parts = vec![];
    for d in dirs {
        let p = d.join("study.json");
        let text = sunsky_io::output::read_input_text(&p, 256 << 20)
            .with_context(|| format!("{}: cannot read", p.display()))?;
        let r: StudyResults =
            serde_json::from_str(&text).with_context(|| format!("{}: not a sunsky study", p.display()))?;
        // A study.json is input like any other: its settings are checked as the command line's are.
        validate(&r.settings).with_context(|| format!("{}: settings", p.display()))?;
        parts.push(r);
    }
    // Every shard of the sweep, once: a merge with shards missing would print a study of part of
    // the configurations as if it were the whole.
    let n = parts[0].settings.shard.map_or(1, |(_, n)| n);
    let mut have = vec![false; n as usize];
    for (d, p) in dirs.iter().zip(&parts) {
        let (i, m) = p.settings.shard.unwrap_or((0, 1));
        if m != n || i >= n {
            bail!(
                "{}: shard {i}/{m}, but {} is a shard {}",
                d.display(),
                dirs[0].display(),
                shard_label(parts[0].settings.shard)
            );
        }
        if std::mem::replace(&mut have[i as usize], true) {
            bail!("{}: shard {i}/{n} is given twice (its configurations would be in two shards)", d.display());
        }
    }
    let missing: Vec<String> = (0..n).filter(|&i| !have[i as usize]).map(|i| format!("{i}/{n}")).collect();
    if !missing.is_empty() {
        bail!(
            "study merge: missing shards {} (the sweep has {n} shards; give every shard's folder)",
            missing.join(", ")
        );
    }
    let mut base = parts[0].settings.clone();
    base.shard = None;
    for (d, p) in dirs.iter().zip(&parts) {
        let mut s = p.settings.clone();
        s.shard = None;
        if s != base {
            bail!("{}: a shard of a different sweep (settings differ)", d.display());
        }
    }
    let mut configs: Vec<ConfigResult> = vec![];
    let mut extras: Vec<SceneExtras> = vec![];
    for p in &parts {
        for c in &p.configs {
            if configs.iter().any(|o| o.index == c.index) {
                bail!("configuration {} ({} N = {} R = {}) is in two shards", c.index, c.scene, c.lights, c.shadow_res);
            }
            configs.push(c.clone());
        }
        for e in &p.extras {
            if !extras.iter().any(|o| o.scene == e.scene) {
                extras.push(e.clone());
            }
        }
    }
    let seconds = parts.iter().map(|p| p.seconds).fold(0.0, f64::max);
    Ok(summarise(base, parts[0].device.clone(), configs, extras, seconds))
}

fn shard_label(shard: Option<(u32, u32)>) -> String {
    shard.map_or("0/1 (a whole sweep)".into(), |(i, n)| format!("{i}/{n}"))
}

/// `fit` names for a result's channels (used by the report).
pub fn fit_name(f: Fit) -> &'static str {
    match f {
        Fit::Both => "La+Ld",
        Fit::SkyOnly => "La only",
        Fit::SunOnly => "Ld only",
        Fit::None => "none",
    }
}

/// Writes study.json and study.csv into `out`.
pub fn write_data(r: &StudyResults, out: &Path) -> Result<Vec<PathBuf>> {
    sunsky_io::output::create_dir_named(out)?;
    let json = out.join("study.json");
    sunsky_io::output::write_file_named(&json, serde_json::to_string_pretty(r)?)?;
    let csv = out.join("study.csv");
    let mut t = String::from(
        "scene,lights,shadow_res,cold_ms_median,cold_ms_min,cold_ms_max,c_rmse,la_r,la_g,la_b,ld_r,ld_g,ld_b,la_err_max,ld_err_max,err,psnr_object_shadow_db,pool_bytes,fit\n",
    );
    for c in &r.configs {
        let mx = |v: &[f64; 3]| v.iter().fold(0.0f64, |a, &b| a.max(b));
        t.push_str(&format!(
            "{},{},{},{:.3},{:.3},{:.3},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{},{},{}\n",
            c.scene,
            c.lights,
            c.shadow_res,
            c.cold_ms.median,
            c.cold_ms.min,
            c.cold_ms.max,
            c.c_rmse,
            c.la[0],
            c.la[1],
            c.la[2],
            c.ld[0],
            c.ld[1],
            c.ld[2],
            mx(&c.la_err),
            mx(&c.ld_err),
            c.err,
            c.psnr_object_shadow_db.map_or(String::new(), |x| format!("{x:.2}")),
            c.pool_bytes,
            c.fit.join("/")
        ));
    }
    sunsky_io::output::write_file_named(&csv, t)?;
    Ok(vec![json, csv])
}
