//! `sunsky bench --photo`: photo mode's phases, cold and warm, against the earlier path, in
//! one process on one device (ratios between the runs are what to compare; the absolute
//! figures belong to the machine).
//!
//! The runs, in order, each a whole `PhotoRequest::estimate` of the same photo:
//! 1. `earlier`: no cache, the bounce light gathered order by order (the path before the twin
//!    bake and the gather of every order at once);
//! 2. `cold`: no cache (every digital view rendered);
//! 3. `bake`: `PhotoRequest::bake` into a fresh cache folder (what `sunsky bake` does);
//! 4. `warm`: the same photo with that cache, as a new process finds it (the folder only; the
//!    twin's and the sun's parts found): a new photo of the same twin and sun costs this;
//! 5. `warm, new sun`: the scene's sun turned by `new_sun_deg` about the up axis (the twin's
//!    part found, the sun's rendered);
//! 6. with `sky_auto`: `earlier, --sky auto` (no cache, each candidate its own digital view,
//!    as before they shared one frame and one bounce bake) and `cold, --sky auto` (no cache,
//!    the candidates sharing: `photo::sky_views`), and their ratio to `cold`: what `--sky auto`
//!    costs over the uniform sky.
//!
//! It checks what must hold whatever the machine: `earlier`, `cold` and `warm` give the same
//! estimate bit for bit, and so do the two `--sky auto` runs (the same sky chosen); `warm` finds every entry; `warm, new sun` finds every twin part and
//! no sun part. A miss is an error (the command exits non-zero).

use anyhow::Result;
use serde::Serialize;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;
use sunsky_gpu::vk::VulkanCore;
use sunsky_io::photo::Photo;
use sunsky_io::scene::Scene;
use sunsky_render::photo::sky_choice::SkyArg;
use sunsky_render::photo::{BakeCache, BakeEvent, PhotoRequest};
use sunsky_render::timings::Timings;

/// One run of the bench.
#[derive(Clone, Debug, Serialize)]
pub struct PhotoRun {
    pub label: String,
    /// Wall time of the whole run (the request, start to end), ms.
    pub total_ms: f64,
    pub timings: Timings,
    pub cache: Vec<BakeEvent>,
    pub la: [Option<f64>; 3],
    pub ld: [Option<f64>; 3],
    pub status: String,
    /// The sky the run's estimate took.
    pub sky: String,
}

/// What `run` measured.
#[derive(Clone, Debug, Serialize)]
pub struct PhotoBenchReport {
    pub device: String,
    pub width: u32,
    pub height: u32,
    pub lights: u32,
    pub footprint: u32,
    pub runs: Vec<PhotoRun>,
    /// Each run's total over `earlier`'s.
    pub ratios: Vec<(String, f64)>,
    /// `earlier`, `cold` and `warm` agree bit for bit (La, Ld, their standard errors).
    pub identical: bool,
    /// The scene's sky is shaped: its twin parts follow the sun (a new sun misses them).
    pub shaped_sky: bool,
    /// With `sky_auto`: `cold, --sky auto` over `cold` (the "<= 1.5x"), and whether
    /// the two `--sky auto` runs agree bit for bit.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub auto_over_uniform: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub auto_identical: Option<bool>,
}

/// The bench's settings: the photo, its twin, the request every run starts from (its cache
/// and sky are set per run), where the cache goes, how far the new sun turns.
pub struct PhotoBenchSettings<'a> {
    pub scene: &'a Scene,
    pub photo: &'a Photo,
    pub request: PhotoRequest,
    /// A folder for the bench's own cache (emptied first).
    pub cache_dir: &'a Path,
    pub new_sun_deg: f32,
    pub sky_auto: bool,
}

fn bits(e: &sunsky_model::estimator::Estimate) -> Vec<Option<u64>> {
    e.channels.iter().flat_map(|c| [c.la, c.ld, c.la_stderr, c.ld_stderr]).map(|v| v.map(f64::to_bits)).collect()
}

/// Runs the bench (module docs); `progress` hears each run's start.
pub fn run(core: &Arc<VulkanCore>, s: &PhotoBenchSettings, progress: &mut dyn FnMut(&str)) -> Result<PhotoBenchReport> {
    if s.cache_dir.exists() {
        std::fs::remove_dir_all(s.cache_dir)
            .map_err(|e| anyhow::anyhow!("emptying the bench's cache {}: {e}", s.cache_dir.display()))?;
    }
    let mut runs = vec![];
    let mut keep = vec![];
    let mut one = |label: &str, scene: &Scene, request: &PhotoRequest, progress: &mut dyn FnMut(&str)| -> Result<()> {
        progress(label);
        let t0 = Instant::now();
        let e = request.estimate(core, scene, s.photo, &mut |_| {})?;
        let total_ms = t0.elapsed().as_secs_f64() * 1e3;
        keep.push((label.to_string(), bits(&e.estimate)));
        runs.push(PhotoRun {
            label: label.into(),
            total_ms,
            timings: e.timings,
            cache: e.cache,
            la: e.estimate.la(),
            ld: e.estimate.ld(),
            status: e.estimate.status().into(),
            sky: e.sky.chosen,
        });
        Ok(())
    };
    let base = PhotoRequest { cache: None, ..s.request.clone() };
    let mut earlier = base.clone();
    earlier.config.gather_each_order = true;
    earlier.config.sky_candidates_each = true;
    one("earlier", s.scene, &earlier, progress)?;
    one("cold", s.scene, &base, progress)?;
    let cache = BakeCache::new(s.cache_dir);
    let with_cache = PhotoRequest { cache: Some(cache), ..base.clone() };
    progress("bake");
    let t0 = Instant::now();
    let (events, timings) = with_cache.bake(core, s.scene, s.photo.width, s.photo.height, &mut |_| {})?;
    let bake_ms = t0.elapsed().as_secs_f64() * 1e3;
    // As a new process finds it: the folder only (a fresh cache has nothing in memory).
    let fresh = || PhotoRequest { cache: Some(BakeCache::new(s.cache_dir)), ..base.clone() };
    one("warm", s.scene, &fresh(), progress)?;
    let turn = glam::Quat::from_rotation_y(s.new_sun_deg.to_radians());
    let moved = Scene { sun_direction: turn * s.scene.sun_direction, ..s.scene.clone() };
    one("warm, new sun", &moved, &fresh(), progress)?;
    if s.sky_auto {
        let auto = PhotoRequest { sky: SkyArg::Auto, ..base.clone() };
        let mut each = auto.clone();
        each.config.gather_each_order = true;
        each.config.sky_candidates_each = true;
        one("earlier, --sky auto", s.scene, &each, progress)?;
        one("cold, --sky auto", s.scene, &auto, progress)?;
    }
    runs.insert(
        2,
        PhotoRun {
            label: "bake".into(),
            total_ms: bake_ms,
            timings,
            cache: events,
            la: [None; 3],
            ld: [None; 3],
            status: "-".into(),
            sky: "-".into(),
        },
    );
    let of = |label: &str| keep.iter().find(|(l, _)| l == label).map(|(_, b)| b.clone());
    let identical = of("earlier") == of("cold") && of("cold") == of("warm");
    let earlier_ms = runs[0].total_ms;
    let ratios = runs.iter().skip(1).map(|r| (r.label.clone(), r.total_ms / earlier_ms)).collect();
    let mut report = PhotoBenchReport {
        device: core.device_name.clone(),
        width: s.photo.width,
        height: s.photo.height,
        lights: s.request.lights,
        footprint: s.request.footprint.resolve(s.photo.width, s.photo.height),
        runs,
        ratios,
        identical,
        shaped_sky: s.scene.sky != sunsky_model::sky::SkyModel::Uniform,
        auto_over_uniform: None,
        auto_identical: None,
    };
    let run = |label: &str| report.runs.iter().find(|r| r.label == label).map(|r| (r.total_ms, r.sky.clone()));
    if let (Some((auto, sky)), Some((cold, _))) = (run("cold, --sky auto"), run("cold")) {
        let each_sky = run("earlier, --sky auto").map(|r| r.1);
        let same = of("earlier, --sky auto") == of("cold, --sky auto") && each_sky == Some(sky);
        report.auto_over_uniform = Some(auto / cold);
        report.auto_identical = Some(same);
    }
    Ok(report)
}

/// What must hold whatever the machine (module docs): the misses, named.
pub fn misses(r: &PhotoBenchReport) -> Vec<String> {
    let mut out = vec![];
    if !r.identical {
        out.push("earlier, cold and warm estimates differ (they must agree bit for bit)".into());
    }
    if r.auto_identical == Some(false) {
        out.push("the two --sky auto runs differ (shared and each-alone candidates must agree bit for bit)".into());
    }
    let run = |label: &str| r.runs.iter().find(|x| x.label == label);
    if let Some(w) = run("warm") {
        if w.cache.is_empty() || w.cache.iter().any(|e| e.outcome != "hit") {
            out.push(format!("warm: not every cache entry was found ({:?})", outcomes(w)));
        }
    }
    if let Some(w) = run("warm, new sun") {
        // Under a shaped sky the twin's parts are the sun's too (but the uniform sky's check
        // view, which holds for any sun): only the sun's parts are sure to miss.
        let ok = w.cache.iter().all(|e| match e.entry {
            "view" => r.shaped_sky || e.outcome == "hit",
            _ => e.outcome != "hit",
        });
        if w.cache.is_empty() || !ok {
            out.push(format!("warm, new sun: the twin's parts must be found, the sun's not ({:?})", outcomes(w)));
        }
    }
    out
}

fn outcomes(r: &PhotoRun) -> Vec<String> {
    r.cache.iter().map(|e| format!("{} {}", e.entry, e.outcome)).collect()
}

/// The phases as a table: a row per top phase (`digital_view.sky_visibility`, ...; the rest of
/// a scope summed as `scope.other`), a column per run, then each run's wall total and its ratio
/// to `earlier`.
pub fn table(r: &PhotoBenchReport) -> String {
    let mut rows: Vec<String> = vec![];
    for run in &r.runs {
        for (name, _) in &run.timings.0 {
            let row = row_of(name);
            if !rows.contains(&row) {
                rows.push(row);
            }
        }
    }
    let width = rows.iter().map(String::len).max().unwrap_or(5).max(12);
    let mut out = format!("{:width$}", "phase (ms)");
    for run in &r.runs {
        out += &format!(" | {:>14}", run.label);
    }
    out += "\n";
    out += &format!("{}\n", "-".repeat(width + r.runs.len() * 17));
    for row in &rows {
        out += &format!("{row:width$}");
        for run in &r.runs {
            let ms: f64 = run.timings.0.iter().filter(|(n, _)| &row_of(n) == row).map(|(_, ms)| ms).sum();
            out += &if ms > 0.0 { format!(" | {ms:>14.0}") } else { format!(" | {:>14}", "") };
        }
        out += "\n";
    }
    out += &format!("{:width$}", "total (wall)");
    for run in &r.runs {
        out += &format!(" | {:>14.0}", run.total_ms);
    }
    out += "\n";
    out += &format!("{:width$}", "/ earlier");
    for run in &r.runs {
        out += &format!(" | {:>13.2}x", run.total_ms / r.runs[0].total_ms);
    }
    out += "\n";
    if let Some(x) = r.auto_over_uniform {
        out += &format!("--sky auto over the uniform sky (cold, --sky auto / cold): {x:.2}x\n");
    }
    out
}

/// The table row a phase counts in: its first two levels (`coarse_view.bounce.order_1` in
/// `coarse_view.bounce`).
fn row_of(name: &str) -> String {
    name.split('.').take(2).collect::<Vec<_>>().join(".")
}
