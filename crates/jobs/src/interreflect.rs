//! `sunsky interreflect`: photo mode on path-traced photos (Mitsuba 3) of scenes that bounce
//! far more light than the thesis's (issue 35: `scenes/interreflection/`, a street canyon, a
//! courtyard, an arcade, and a niche held aside), with today's defaults, as a new user would.
//!
//! Each scene comes twice: its object beside a sunlit wall (`<scene>`) and in the open
//! (`<scene>_open`, the same twin). Per scene two photos, linear EXR of the exact twin: with
//! interreflections (`full`) and direct-only (`direct`). Reported per photo:
//! - the worst raw La/Ld error over the channels, the status, the bounces `auto` chose;
//! - what a user sees of the composite, against the path tracer's photo with the object really
//!   there: the object alone, the shadow alone (where the truth differs from the photo, less
//!   the object) and both, each as PSNR (peak: the truth's maximum) and as the mean ratio
//!   composite / truth over its pixels: photo mode's own score (`TruthScore`);
//! - stray pixels: away from the object, where the truth is unchanged (within 1 % of its peak
//!   of the photo without the object) and the composite changed by more than 1 % of the peak
//!   (the bounce maps' texel-sized blocks of light, issue 35);
//! - the scene's bounce light: the interreflected photo over the direct-only one, less 1.
//!
//! And the references' convergence: `<scene>-deep` (the same full renders at twice the path
//! length, `ci/interreflection-references`) against `<scene>`'s.

use crate::eval::path_traced::insert_settings;
use crate::eval::path_traced::Reference;
use crate::imperfect::{light_errors, load_scenes, median_max, pct, ClaimScene, OK_BOUND};
use anyhow::{bail, Result};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;
use sunsky_gpu::vk::VulkanCore;
use sunsky_io::photo::Photo;
use sunsky_render::photo::{BounceSettings, PhotoInsertResult, PhotoRequest, PhotoTwin};

/// A pixel's change that counts: this fraction of the truth's peak.
pub const CHANGE: f64 = 0.01;

#[derive(Clone, Debug)]
pub struct InterreflectSettings {
    pub scenes: Vec<ClaimScene>,
    /// One path-traced reference per scene: `references/<scene name>/reference.json`.
    pub references: PathBuf,
    pub lights: u32,
    pub shadow_res: u32,
}

/// PSNR and mean ratio composite / truth over a set of pixels (None where it is empty).
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct RegionScore {
    pub pixels: usize,
    pub psnr_db: Option<f64>,
    pub mean_ratio: Option<f64>,
}

/// One photo of one scene.
#[derive(Clone, Debug, Serialize)]
pub struct InterreflectRow {
    pub scene: String,
    pub held_aside: bool,
    /// "full" (interreflections) or "direct".
    pub photo: &'static str,
    /// The scene's bounce light: the interreflected photo's radiance over the direct one's, less 1.
    pub bounce_share: f64,
    pub worst_raw: f64,
    pub status: String,
    pub ok_but_off: bool,
    pub bounces: u32,
    pub object: RegionScore,
    pub shadow: RegionScore,
    pub object_and_shadow: RegionScore,
    /// Pixels away from the object the composite changed where the truth did not (`CHANGE`).
    pub stray_pixels: usize,
    /// Of the pixels away from the object.
    pub stray_fraction: f64,
    /// The insertion's wall time (estimate, composite, score) in ms.
    pub ms: f64,
}

/// Photo mode's own score of `res` (`TruthScore`: PSNR and mean ratio over the object, its
/// shadow where the truth differs from the photo, and both), as `RegionScore`s.
fn regions(res: &PhotoInsertResult) -> [RegionScore; 3] {
    let Some(t) = res.metrics.truth.as_ref() else { return Default::default() };
    let (o, s) = (t.pixels.object, t.pixels.shadow);
    let (p, m) = (&t.psnr_db, &t.mean_ratio);
    [
        RegionScore { pixels: o, psnr_db: p.object, mean_ratio: m.object },
        RegionScore { pixels: s, psnr_db: p.shadow, mean_ratio: m.shadow },
        RegionScore { pixels: o + s, psnr_db: p.object_and_shadow, mean_ratio: m.object_and_shadow },
    ]
}

/// Stray pixels of `res`: not the object's, truth within `CHANGE` of the photo, composite not.
fn stray(res: &PhotoInsertResult, photo: &[[f32; 3]], truth: &[[f32; 3]]) -> (usize, usize) {
    let peak = res.metrics.truth.as_ref().map_or(0.0, |t| t.peak) as f32;
    let bound = CHANGE as f32 * peak;
    let differs = |a: &[f32; 3], b: &[f32; 3]| (0..3).any(|k| (a[k] - b[k]).abs() > bound);
    let away: Vec<usize> = (0..photo.len()).filter(|&i| !res.after.is_object[i]).collect();
    let n = away.iter().filter(|&&i| !differs(&truth[i], &photo[i]) && differs(&res.composite[i], &photo[i])).count();
    (n, away.len())
}

/// The photo's radiance summed: interreflected over direct-only, less 1.
fn bounce_share(full: &Photo, direct: &Photo) -> f64 {
    let sum = |p: &Photo| p.radiance.iter().flatten().map(|&x| x as f64).sum::<f64>();
    sum(full) / sum(direct).max(1e-12) - 1.0
}

/// Runs the table (module docs). `progress(done, total, what)`.
pub fn run(
    core: &Arc<VulkanCore>,
    s: &InterreflectSettings,
    progress: &mut dyn FnMut(u64, u64, &str),
) -> Result<Vec<InterreflectRow>> {
    let scenes = load_scenes(&s.scenes, &s.references)?;
    let total = 3 * scenes.len() as u64;
    let mut rows = vec![];
    for (k, (scene, claim, dir)) in scenes.iter().enumerate() {
        let r = Reference::load(dir)?;
        let (w, h) = (r.meta.width, r.meta.height);
        // Photo mode's defaults (`PhotoRequest::default()`: the sun's visibility by rays).
        let rays = PhotoRequest::default().config.sun_visibility;
        let (config, settings) = insert_settings(scene, (w, h), s.lights, s.shadow_res, rays)?;
        let mut done = 3 * k as u64;
        progress(done, total, &format!("{}: the twin (digital view, bounce light, after view)", scene.name));
        let request = PhotoRequest { config, lights: s.lights, ..Default::default() };
        let footprint = request.footprint.resolve(w, h);
        let twin = PhotoTwin::render(core, scene, &settings, w, h, footprint, BounceSettings::default(), &mut |_| {})?;
        let (la, ld) = (scene.light.la, scene.light.ld);
        let share = bounce_share(&r.photo(la, ld, true, false), &r.photo(la, ld, false, false));
        for (photo_name, full) in [("full", true), ("direct", false)] {
            done += 1;
            progress(done, total, &format!("{}: the {photo_name} photo", scene.name));
            let (photo, truth) = (r.photo(la, ld, full, false), r.photo(la, ld, full, true));
            let t0 = Instant::now();
            let res = request.insert_into(&twin, &photo, Some(&truth), &mut |_| {})?;
            let ms = t0.elapsed().as_secs_f64() * 1e3;
            let (raw, _) = light_errors(&res, la, ld);
            let (n_stray, away) = stray(&res, &photo.radiance, &truth.radiance);
            let [object, shadow, object_and_shadow] = regions(&res);
            rows.push(InterreflectRow {
                scene: scene.name.clone(),
                held_aside: claim.held_aside,
                photo: photo_name,
                bounce_share: share,
                worst_raw: raw,
                ok_but_off: res.metrics.status == "ok" && raw > OK_BOUND,
                status: res.metrics.status.clone(),
                bounces: res.metrics.bounces,
                object,
                shadow,
                object_and_shadow,
                stray_pixels: n_stray,
                stray_fraction: n_stray as f64 / away.max(1) as f64,
                ms,
            });
        }
    }
    progress(total, total, "done");
    Ok(rows)
}

/// `<scene>-deep`'s full renders (twice the path length) against `<scene>`'s under `scene`'s
/// light: the relative change of the photo's summed radiance, and the mean absolute change
/// over the summed radiance. None where `<scene>-deep` was not rendered.
pub fn convergence(references: &Path, scene: &sunsky_io::scene::Scene) -> Result<Option<(f64, f64)>> {
    let (base, deep) = (references.join(&scene.name), references.join(format!("{}-deep", scene.name)));
    if !deep.join("reference.json").is_file() {
        return Ok(None);
    }
    let photo = |dir: &Path| -> Result<Vec<[f32; 3]>> {
        let (_, _, sky) = sunsky_io::capture::read_exr_rgb(&dir.join("sky_full.exr"))?;
        let (_, _, sun) = sunsky_io::capture::read_exr_rgb(&dir.join("sun_full.exr"))?;
        let (la, ld) = (scene.light.la, scene.light.ld);
        Ok(sky.iter().zip(&sun).map(|(a, b)| std::array::from_fn(|k| la[k] * a[k] + ld[k] * b[k])).collect())
    };
    let (a, b) = (photo(&base)?, photo(&deep)?);
    if a.len() != b.len() {
        bail!("{}: not the size of {}", deep.display(), base.display());
    }
    let (mut sa, mut sb, mut sd) = (0.0f64, 0.0f64, 0.0f64);
    for (p, q) in a.iter().zip(&b) {
        for k in 0..3 {
            sa += p[k] as f64;
            sb += q[k] as f64;
            sd += (p[k] - q[k]).abs() as f64;
        }
    }
    Ok(Some((sb / sa.max(1e-12) - 1.0, sd / sb.max(1e-12))))
}

fn db(r: &RegionScore) -> String {
    r.psnr_db.map_or("-".into(), |p| format!("{p:.1} dB"))
}

fn ratio(r: &RegionScore) -> String {
    r.mean_ratio.map_or("-".into(), |m| format!("{m:.3}"))
}

/// The table as markdown: a summary per photo kind over the scenes tuned on (the error's worst
/// also over the held-aside ones; `ok` while off over all), then every row.
pub fn table(rows: &[InterreflectRow], machine: &str) -> String {
    let mut out = String::from(
        "| photos | worst La/Ld error, median / worst | held aside, worst | `ok` while > 10 % off | \
         object alone, PSNR median / min | object alone, mean ratio min / max | object + shadow, PSNR median / min | \
         stray pixels, median / max |\n|---|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for kind in ["full", "direct"] {
        let of: Vec<&InterreflectRow> = rows.iter().filter(|r| r.photo == kind).collect();
        let tuned: Vec<f64> = of.iter().filter(|r| !r.held_aside).map(|r| r.worst_raw).collect();
        let aside: Vec<f64> = of.iter().filter(|r| r.held_aside).map(|r| r.worst_raw).collect();
        if of.is_empty() {
            continue;
        }
        let pair = |v: Vec<f64>, f: &dyn Fn(f64) -> String, low: bool| {
            if v.is_empty() {
                return "-".to_string();
            }
            let (m, w) = median_max(v.clone());
            let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
            format!("{} / {}", f(m), f(if low { lo } else { w }))
        };
        let main = pair(tuned, &|x| pct(x), false);
        let aside = if aside.is_empty() { "-".to_string() } else { pct(median_max(aside).1) };
        // The composite's columns, as the error's, over the scenes tuned on.
        let tuned_rows: Vec<&&InterreflectRow> = of.iter().filter(|r| !r.held_aside).collect();
        let psnr = |f: &dyn Fn(&InterreflectRow) -> Option<f64>| {
            pair(tuned_rows.iter().filter_map(|r| f(r)).collect(), &|x| format!("{x:.1} dB"), true)
        };
        let ratios: Vec<f64> = tuned_rows.iter().filter_map(|r| r.object.mean_ratio).collect();
        let ratios = if ratios.is_empty() {
            "-".to_string()
        } else {
            let lo = ratios.iter().copied().fold(f64::INFINITY, f64::min);
            format!("{lo:.3} / {:.3}", median_max(ratios).1)
        };
        let stray = pair(tuned_rows.iter().map(|r| r.stray_fraction).collect(), &|x| pct(x), false);
        out.push_str(&format!(
            "| {kind} ({} scenes, {} held aside) | {main} | {aside} | {} of {} | {} | {ratios} | {} | {stray} |\n",
            tuned_rows.len(),
            of.len() - tuned_rows.len(),
            of.iter().filter(|r| r.ok_but_off).count(),
            of.len(),
            psnr(&|r| r.object.psnr_db),
            psnr(&|r| r.object_and_shadow.psnr_db)
        ));
    }
    out.push_str(
        "\n| scene | bounce light | photo | worst La/Ld error | status | bounces | object alone: PSNR, mean ratio | \
         shadow alone: PSNR, mean ratio | object + shadow | stray pixels | ms |\n\
         |---|---:|---|---:|---|---:|---:|---:|---:|---:|---:|\n",
    );
    for r in rows {
        out.push_str(&format!(
            "| {}{} | {} | {} | {} | {} | {} | {}, {} | {}, {} | {} | {} ({}) | {:.0} |\n",
            r.scene,
            if r.held_aside { " (held aside)" } else { "" },
            pct(r.bounce_share),
            r.photo,
            pct(r.worst_raw),
            r.status,
            r.bounces,
            db(&r.object),
            ratio(&r.object),
            db(&r.shadow),
            ratio(&r.shadow),
            db(&r.object_and_shadow),
            r.stray_pixels,
            pct(r.stray_fraction),
            r.ms
        ));
    }
    out.push_str(&format!("\nMeasured on {machine}.\n"));
    out
}

/// Writes interreflect.json (every row, the convergence) and interreflect.md into `out`.
pub fn write(
    rows: &[InterreflectRow],
    s: &InterreflectSettings,
    convergence: &[(String, f64, f64)],
    machine: &str,
    out: &Path,
) -> Result<Vec<PathBuf>> {
    sunsky_io::output::create_dir_named(out)?;
    let json = out.join("interreflect.json");
    let scenes: Vec<_> = s.scenes.iter().map(|c| (c.path.display().to_string(), c.held_aside)).collect();
    let body = serde_json::json!({
        "machine": machine, "lights": s.lights, "shadow_res": s.shadow_res, "scenes": scenes,
        "convergence": convergence, "rows": rows,
    });
    sunsky_io::output::write_file_named(&json, serde_json::to_string_pretty(&body)?)?;
    let mut md = String::from("# Photo mode on scenes with strong interreflection (issue 35)\n\n");
    md.push_str(&table(rows, machine));
    for (scene, mean, abs) in convergence {
        md.push_str(&format!(
            "\nThe references' convergence: {scene} at twice the path length, summed radiance {:+.2} %, \
             mean absolute change {:.2} % (path-tracing noise included).\n",
            100.0 * mean,
            100.0 * abs
        ));
    }
    let p = out.join("interreflect.md");
    sunsky_io::output::write_file_named(&p, md)?;
    Ok(vec![json, p])
}
