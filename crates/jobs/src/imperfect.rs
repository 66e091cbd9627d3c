//! `sunsky imperfect`: photo mode on path-traced photos (Mitsuba 3, interreflections on) of
//! scenes built for issue 34's claims, delivered as a user's are: tone-mapped to 8 bits by a
//! phone or an engine. Each imperfection is estimated and composited without calibration and
//! with it, against the path tracer's light and its photo with the object really there.
//!
//! Rows, per scene (`scenes/claims/`, one of them held aside: no setting is chosen after
//! looking at it):
//! - the linear EXR of the exact twin (as accurate as before: no calibration to make);
//! - 8-bit through the sRGB curve, a filmic curve, gamma 1.8 and 2.6, an S-curve, each exposed
//!   so that the mean of its positive values is mid-grey (0.18): `--response srgb` against `auto`.
//!
//! Light errors are the worst of La/Ld over the channels after one common gain (a photo's
//! exposure is unknown once its curve is); the raw error is reported beside it. The composite
//! is scored in the photo's own tone (object + shadow PSNR of its codes against the truth's).
//! The calibration's cost is the insertion's time with it less the time without it, on the same
//! twin (rendered once per scene: the digital view, its bounce light and the after view).

use crate::eval::path_traced::Reference;
use anyhow::{bail, Context, Result};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;
use sunsky_gpu::vk::VulkanCore;
use sunsky_io::photo::Photo;
use sunsky_io::scene::Camera;
use sunsky_model::response::tone::{forward, TONE_CURVES};
use sunsky_render::insert::ObjectKind;
use sunsky_render::photo::{
    camera_error, perturbed, AutoCalibrate, BounceSettings, PhotoInsertResult, PhotoRequest, PhotoTwin, ResponseArg,
};

/// The mean positive value the photos are exposed to (a camera's auto-exposure).
pub const MID_GREY: f64 = 0.18;

/// `status` ok while the worst error (raw for a linear photo of the exact twin, else after one
/// common gain) is above this is a wrong answer printed as right.
pub const OK_BOUND: f64 = 0.10;

/// `lin` exposed by `exposure` through tone curve `name` to 8 bits, as a photo read from a PNG.
pub fn tone_mapped(lin: &Photo, name: &str, exposure: f64) -> Photo {
    let codes = lin
        .radiance
        .iter()
        .map(|p| {
            p.map(|v| {
                ((forward(name, v as f64 * exposure).expect("a known tone curve") * 255.0).round().clamp(0.0, 255.0)
                    / 255.0) as f32
            })
        })
        .collect();
    Photo::from_codes(lin.width, lin.height, codes, 1.0)
}

/// The exposure that takes the mean of `lin`'s positive values (the lit foreground and the
/// sky: what a camera's metering sees) to `MID_GREY`.
pub fn auto_exposure(lin: &Photo) -> f64 {
    let (sum, n) =
        lin.radiance.iter().flatten().filter(|v| **v > 0.0).fold((0.0, 0usize), |(s, n), &v| (s + v as f64, n + 1));
    if n == 0 {
        1.0
    } else {
        MID_GREY / (sum / n as f64)
    }
}

/// The colour errors of `n` materials, each channel's gain in [1 - max, 1 + max]: a fixed
/// pseudo-random draw (material m, channel k from one LCG), the same wherever it is asked for
/// (`sunsky twin --colour-errors` renders the world with them; this job knows the truth).
pub fn colour_errors(n: usize, max: f64) -> Vec<[f64; 3]> {
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..n).map(|_| std::array::from_fn(|_| 1.0 + max * (2.0 * next() - 1.0))).collect()
}

/// The pose error's angle (degrees) and distance (metres).
pub fn pose_angle() -> f64 {
    POSE_ERROR_DEG.iter().map(|d| d * d).sum::<f64>().sqrt()
}
pub fn pose_distance() -> f64 {
    POSE_ERROR_M.iter().map(|d| (d * d) as f64).sum::<f64>().sqrt()
}

/// What `req` calibrates, as the table names it.
fn calibration_of(req: &PhotoRequest) -> String {
    let mut parts = vec![];
    if req.response != ResponseArg::Srgb {
        parts.push("response");
    }
    if req.material_gains {
        parts.push("materials");
    }
    if req.pose_search {
        parts.push("pose");
    }
    if parts.is_empty() {
        "none".into()
    } else {
        parts.join(" + ")
    }
}

/// The colour errors `ci/imperfect-twins` renders the `<scene>-colours` references with.
pub const COLOUR_ERRORS: f64 = 0.15;

/// One scene of the table: its file and whether it is held aside.
#[derive(Clone, Debug)]
pub struct ClaimScene {
    pub path: PathBuf,
    pub held_aside: bool,
}

#[derive(Clone, Debug)]
pub struct ImperfectSettings {
    pub scenes: Vec<ClaimScene>,
    /// One path-traced reference per scene: `references/<scene name>/reference.json`.
    pub references: PathBuf,
    pub lights: u32,
    pub shadow_res: u32,
    /// The digital view's sun visibility (photo mode's `--sun-visibility`).
    pub sun_visibility: sunsky_render::renderer::SunVisibility,
}

/// One photo of one scene, estimated and composited one way.
#[derive(Clone, Debug, Serialize)]
pub struct ImperfectRow {
    pub scene: String,
    pub held_aside: bool,
    /// "linear EXR", or the tone curve's name.
    pub photo: String,
    /// "none", or what was calibrated ("response", "materials", "pose", joined by " + ").
    pub calibration: String,
    pub worst_after_gain: f64,
    pub worst_raw: f64,
    pub status: String,
    pub reason: Option<String>,
    /// `ok` while the worst error (after the gain, for a tone-mapped photo) is above `OK_BOUND`.
    pub ok_but_off: bool,
    /// Object + shadow PSNR in the photo's own tone (8-bit photos), and in linear radiance.
    pub psnr_tone_db: Option<f64>,
    pub psnr_linear_db: Option<f64>,
    /// The insertion's wall time (estimate, calibration, composite, score) in ms.
    pub ms: f64,
    /// Pose rows (the twin's camera off by `POSE_ERROR_*`): how far the camera the estimate
    /// used is from the photo's, degrees and metres.
    pub pose_error_deg: Option<f64>,
    pub pose_error_m: Option<f64>,
    /// `--calibrate auto` rows: what it chose ("none", or the calibrations joined by " + "),
    /// and the ms of its phases (the tests, and the calibrations chosen).
    pub chosen: Option<String>,
    pub calibrate_ms: Option<f64>,
    /// `--calibrate auto` rows: what it compared, and why it chose.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub calibration_report: Option<sunsky_render::photo::CalibrationReport>,
}

/// The pose error of the pose rows: the twin's camera rotated by this (axis-angle, degrees, in
/// its own frame: 2.8 degrees) and moved by this (metres: 0.18 m), inside issue 34's 3 degrees
/// and 0.2 m.
pub const POSE_ERROR_DEG: [f64; 3] = [1.2, -2.0, 1.5];
pub const POSE_ERROR_M: [f32; 3] = [0.12, -0.08, 0.1];

/// The worst relative La/Ld error over the channels, raw and after the one common gain (the
/// geometric mean of the six ratios) that best fits them.
pub fn light_errors(res: &PhotoInsertResult, la: [f32; 3], ld: [f32; 3]) -> (f64, f64) {
    let e = &res.metrics.estimate;
    let r: Vec<f64> = (0..3).map(|k| e.la[k] / la[k] as f64).chain((0..3).map(|k| e.ld[k] / ld[k] as f64)).collect();
    if r.iter().any(|x| !(x.is_finite() && *x > 0.0)) {
        return (f64::INFINITY, f64::INFINITY);
    }
    let raw = r.iter().map(|x| (x - 1.0).abs()).fold(0.0, f64::max);
    let gain = (r.iter().map(|x| x.ln()).sum::<f64>() / 6.0).exp();
    (raw, r.iter().map(|x| (x / gain - 1.0).abs()).fold(0.0, f64::max))
}

/// Per channel, the pixel-weighted mean of the true colour errors over the materials the
/// calibrated fit `res` fitted: the scale its convention gives the light (1 without a fit).
fn convention_scale(res: &PhotoInsertResult, errors: &[[f64; 3]]) -> [f64; 3] {
    let Some(m) = &res.metrics.materials else { return [1.0; 3] };
    std::array::from_fn(|k| {
        let fitted: Vec<_> = m.materials.iter().filter(|g| g.fitted[k]).collect();
        let n: f64 = fitted.iter().map(|g| g.pixels[k] as f64).sum();
        if n > 0.0 {
            fitted
                .iter()
                .map(|g| errors.get(g.material as usize).map_or(1.0, |e| e[k]) * g.pixels[k] as f64)
                .sum::<f64>()
                / n
        } else {
            1.0
        }
    })
}

/// Loads every scene and finds its reference (`references/<scene name>`) before anything
/// renders.
pub(crate) fn load_scenes<'a>(
    scenes: &'a [ClaimScene],
    references: &Path,
) -> Result<Vec<(sunsky_io::scene::Scene, &'a ClaimScene, PathBuf)>> {
    if scenes.is_empty() {
        bail!("give at least one scene");
    }
    let mut out = vec![];
    for c in scenes {
        let scene = sunsky_io::scene::load_scene(&c.path)?;
        let dir = references.join(&scene.name);
        let meta = crate::eval::path_traced::ReferenceMeta::load(&dir)
            .with_context(|| format!("--references: scene {} ({})", scene.name, c.path.display()))?;
        if meta.scene != scene.name {
            bail!("{}: a reference of {:?}, not of {:?}", dir.display(), meta.scene, scene.name);
        }
        out.push((scene, c, dir));
    }
    Ok(out)
}

/// Runs the table (module docs). `progress(done, total, what)`.
pub fn run(
    core: &Arc<VulkanCore>,
    s: &ImperfectSettings,
    progress: &mut dyn FnMut(u64, u64, &str),
) -> Result<Vec<ImperfectRow>> {
    let scenes = load_scenes(&s.scenes, &s.references)?;
    // The colour-error references, where rendered (`<scene>-colours`).
    let mut colours = std::collections::BTreeMap::new();
    for (scene, _, dir) in &scenes {
        let c = dir.with_file_name(format!("{}-colours", scene.name));
        if c.join("reference.json").is_file() {
            colours.insert(scene.name.clone(), Reference::load(&c)?);
        }
    }
    // Per scene: two linear rows, three per tone curve, three pose rows, and the two twins;
    // per colour reference nine rows (each condition without, with and `auto`).
    let per_scene = 2 + 3 * TONE_CURVES.len() as u64 + 3;
    let total = scenes.len() as u64 * (per_scene + 2) + 9 * colours.len() as u64;
    let mut done = 0u64;
    let mut rows = vec![];
    for (scene, claim, dir) in &scenes {
        let r = Reference::load(dir)?;
        let (w, h) = (r.meta.width, r.meta.height);
        let (config, settings) =
            crate::eval::path_traced::insert_settings(scene, (w, h), s.lights, s.shadow_res, s.sun_visibility)?;
        let spot = scene.object.expect("photo_settings checked the spot");
        progress(done, total, &format!("{}: the twin (digital view, bounce light, after view)", scene.name));
        let request = PhotoRequest { config, lights: s.lights, ..Default::default() };
        let footprint = request.footprint.resolve(w, h);
        let twin = PhotoTwin::render(core, scene, &settings, w, h, footprint, BounceSettings::default(), &mut |_| {})?;
        done += 1;
        let (la, ld) = (scene.light.la, scene.light.ld);
        let photo = r.photo(la, ld, true, false);
        let truth = r.photo(la, ld, true, true);
        let exposure = auto_exposure(&photo);
        // The twin's camera off by the pose error (the photo is the scene file's camera's), for
        // the pose rows: without the search (a twin rendered at the camera that is off) and
        // with it (the insertion renders its twin at the camera found).
        let mut off = scene.clone();
        off.camera = perturbed(&scene.camera, POSE_ERROR_DEG, glam::Vec3::from(POSE_ERROR_M));
        progress(done, total, &format!("{}: the twin at a camera that is off", scene.name));
        let off_twin =
            PhotoTwin::render(core, &off, &settings, w, h, footprint, BounceSettings::default(), &mut |_| {})?;
        done += 1;
        let object = sunsky_render::photo::PhotoObject {
            kind: ObjectKind::Sphere,
            at: spot.position,
            radius: spot.radius,
            albedo: [0.8; 3],
        };
        // One insertion by `run` with `req`'s calibration; `scale` multiplies the true light (a
        // colour error's convention); `camera`: the twin's camera where it is off (pose rows).
        let mut one = |p: &Photo,
                       t: &Photo,
                       name: &str,
                       req: PhotoRequest,
                       scale: [f64; 3],
                       camera: Option<&Camera>,
                       run: &mut dyn FnMut(&PhotoRequest, &Photo, &Photo) -> Result<PhotoInsertResult>,
                       done: &mut u64|
         -> Result<PhotoInsertResult> {
            let calibration = if req.calibrate.is_some() { "auto".to_string() } else { calibration_of(&req) };
            progress(*done, total, &format!("{}: {name}, calibration {calibration}", scene.name));
            let t0 = Instant::now();
            let res = run(&req, p, t)?;
            let ms = t0.elapsed().as_secs_f64() * 1e3;
            let scaled = |l: [f32; 3]| std::array::from_fn(|k| (l[k] as f64 * scale[k]) as f32);
            let (raw, after) = light_errors(&res, scaled(la), scaled(ld));
            let status = res.metrics.status.clone();
            let judged = if p.codes.is_some() || scale != [1.0; 3] { after } else { raw };
            let score = res.metrics.truth.as_ref();
            // The camera the estimate used against the photo's (the scene file's).
            let pose = camera.map(|c| {
                let used = res.pose.as_ref().filter(|p| p.determined).map_or(*c, |p| p.camera(c.fov_y_deg));
                camera_error(&scene.camera, &used)
            });
            rows.push(ImperfectRow {
                scene: scene.name.clone(),
                held_aside: claim.held_aside,
                photo: name.to_string(),
                calibration,
                worst_after_gain: after,
                worst_raw: raw,
                ok_but_off: status == "ok" && judged > OK_BOUND,
                status,
                reason: res.metrics.reason.clone(),
                psnr_tone_db: score.and_then(|t| t.psnr_tone_db.as_ref()).and_then(|p| p.object_and_shadow),
                psnr_linear_db: score.and_then(|t| t.psnr_db.object_and_shadow),
                ms,
                pose_error_deg: pose.map(|p| p.0),
                pose_error_m: pose.map(|p| p.1),
                chosen: res.metrics.calibration.as_ref().map(|c| {
                    if c.chosen.is_empty() {
                        "none".to_string()
                    } else {
                        c.chosen.join(" + ")
                    }
                }),
                calibration_report: res.metrics.calibration.clone(),
                calibrate_ms: res.metrics.calibration.as_ref().map(|_| {
                    let t = &res.metrics.timings;
                    ["pose", "calibrate", "response", "materials"].iter().map(|p| t.sum_prefix(p)).sum()
                }),
            });
            *done += 1;
            Ok(res)
        };
        // `--calibrate auto` may choose the pose: it inserts as a user does (the twin rendered
        // at the camera it keeps or finds), the other rows into the twin rendered once.
        let mut into_twin = |req: &PhotoRequest, p: &Photo, t: &Photo| {
            if req.calibrate.is_some() {
                req.insert(core, scene, &object, p, Some(t), &mut |_| {})
            } else {
                req.insert_into(&twin, p, Some(t), &mut |_| {})
            }
        };
        let (srgb, auto, one_scale) = (ResponseArg::Srgb, ResponseArg::Auto, [1.0; 3]);
        let with = |response: ResponseArg, material_gains: bool, pose_search: bool| PhotoRequest {
            response,
            material_gains,
            pose_search,
            ..request.clone()
        };
        // `--calibrate auto`, the command line's default: every calibration a candidate.
        let chosen = || PhotoRequest { calibrate: Some(AutoCalibrate::ALL), ..request.clone() };
        for req in [with(srgb.clone(), false, false), chosen()] {
            one(&photo, &truth, "linear EXR", req, one_scale, None, &mut into_twin, &mut done)?;
        }
        for name in TONE_CURVES {
            let (p, t) = (tone_mapped(&photo, name, exposure), tone_mapped(&truth, name, exposure));
            for req in [with(srgb.clone(), false, false), with(auto.clone(), false, false), chosen()] {
                one(&p, &t, name, req, one_scale, None, &mut into_twin, &mut done)?;
            }
        }
        let mut into_off = |req: &PhotoRequest, p: &Photo, t: &Photo| -> Result<PhotoInsertResult> {
            if req.pose_search || req.calibrate.is_some() {
                req.insert(core, &off, &object, p, Some(t), &mut |_| {})
            } else {
                req.insert_into(&off_twin, p, Some(t), &mut |_| {})
            }
        };
        let pose_name = format!("linear EXR, camera {:.1} degrees and {:.2} m off", pose_angle(), pose_distance());
        for req in [with(srgb.clone(), false, false), with(srgb.clone(), false, true), chosen()] {
            one(&photo, &truth, &pose_name, req, one_scale, Some(&off.camera), &mut into_off, &mut done)?;
        }
        // The world's colours off the twin's (`<scene>-colours`, where rendered): without and
        // with the materials' gains, and through a filmic curve with both calibrations. The
        // light is judged against the truth times the convention's mean gain per channel (a
        // cast every material shares is the light's colour to a photo), taken from the
        // calibrated fit's pixel counts and the known errors.
        let Some(rc) = colours.get(&scene.name) else { continue };
        let errors = colour_errors(scene.materials.len(), COLOUR_ERRORS);
        let (photo, truth) = (rc.photo(la, ld, true, false), rc.photo(la, ld, true, true));
        let exposure = auto_exposure(&photo);
        let name = format!("colours +-{:.0} %", 100.0 * COLOUR_ERRORS);
        let (fp, ft) = (tone_mapped(&photo, "filmic", exposure), tone_mapped(&truth, "filmic", exposure));
        let filmic = format!("filmic, colours +-{:.0} %", 100.0 * COLOUR_ERRORS);
        // A first calibrated run learns the convention's scale; the rows are then made with it.
        let probe = PhotoRequest { material_gains: true, ..request.clone() }.insert_into(
            &twin,
            &photo,
            Some(&truth),
            &mut |_| {},
        )?;
        let scale = convention_scale(&probe, &errors);
        for req in [with(srgb.clone(), false, false), with(srgb.clone(), true, false), chosen()] {
            one(&photo, &truth, &name, req, scale, None, &mut into_twin, &mut done)?;
        }
        for req in [with(srgb.clone(), false, false), with(auto.clone(), true, false), chosen()] {
            one(&fp, &ft, &filmic, req, scale, None, &mut into_twin, &mut done)?;
        }
        // All of them together: the tone curve, the colours and the pose.
        let all = format!("filmic, colours +-{:.0} %, camera off", 100.0 * COLOUR_ERRORS);
        for req in [with(srgb.clone(), false, false), with(auto.clone(), true, true), chosen()] {
            one(&fp, &ft, &all, req, scale, Some(&off.camera), &mut into_off, &mut done)?;
        }
    }
    progress(total, total, "done");
    Ok(rows)
}

pub(crate) fn pct(v: f64) -> String {
    if v.is_finite() {
        format!("{:.1} %", 100.0 * v)
    } else {
        "not estimated".into()
    }
}

/// The middle value (the upper of two middles) and the largest.
pub(crate) fn median_max(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(|a, b| a.total_cmp(b));
    (v[v.len() / 2], v[v.len() - 1])
}

/// The table as markdown: per photo and calibration, over the scenes tuned on (median / worst)
/// and the held-aside ones (worst), `ok` while off, the tone PSNR and the calibration's cost.
pub fn table(rows: &[ImperfectRow], machine: &str) -> String {
    let mut out = String::new();
    out.push_str(
        "| photo | calibration | worst La/Ld error, median / worst | held aside | `ok` while > 10 % off | \
         object + shadow in the photo's tone, median | camera off (degrees), median / worst; held aside | \
         time, median (calibration's cost) |\n|---|---|---:|---:|---:|---:|---:|---:|\n",
    );
    let mut keys: Vec<(String, String)> = vec![];
    for r in rows {
        if !keys.contains(&(r.photo.clone(), r.calibration.clone())) {
            keys.push((r.photo.clone(), r.calibration.clone()));
        }
    }
    for (photo, cal) in &keys {
        let of: Vec<&ImperfectRow> = rows.iter().filter(|r| &r.photo == photo && &r.calibration == cal).collect();
        let err = |r: &&ImperfectRow| if r.photo == "linear EXR" { r.worst_raw } else { r.worst_after_gain };
        let tuned: Vec<f64> = of.iter().filter(|r| !r.held_aside).map(err).collect();
        let aside: Vec<f64> = of.iter().filter(|r| r.held_aside).map(err).collect();
        let main = if tuned.is_empty() {
            "-".to_string()
        } else {
            let (m, w) = median_max(tuned);
            format!("{} / {}", pct(m), pct(w))
        };
        let aside = if aside.is_empty() { "-".to_string() } else { pct(median_max(aside).1) };
        let off = of.iter().filter(|r| r.ok_but_off).count();
        let tone: Vec<f64> = of.iter().filter_map(|r| r.psnr_tone_db).collect();
        let tone = if tone.is_empty() { "-".to_string() } else { format!("{:.1} dB", median_max(tone).0) };
        let ms = median_max(of.iter().map(|r| r.ms).collect()).0;
        let pose = |aside: bool| -> Vec<f64> {
            of.iter().filter(|r| r.held_aside == aside).filter_map(|r| r.pose_error_deg).collect()
        };
        let camera = match (pose(false), pose(true)) {
            (t, _) if t.is_empty() => "-".to_string(),
            (t, a) => {
                let (m, w) = median_max(t);
                let aside = if a.is_empty() { "-".to_string() } else { format!("{:.2}", median_max(a).1) };
                format!("{m:.2} / {w:.2}; {aside}")
            }
        };
        let cost = if cal == "none" {
            String::new()
        } else if cal == "auto" {
            // Its own phases: the tests and the calibrations chosen (an `auto` row inserts with
            // its twin's render, which the others take from the twin rendered once).
            let ms: Vec<f64> = of.iter().filter_map(|r| r.calibrate_ms).collect();
            if ms.is_empty() {
                String::new()
            } else {
                format!(" (calibration phases {:.0} ms)", median_max(ms).0)
            }
        } else {
            // Each row against its own photo's uncalibrated row (where there is one).
            let extra: Vec<f64> = of
                .iter()
                .filter_map(|r| {
                    let base =
                        rows.iter().find(|b| b.scene == r.scene && b.photo == r.photo && b.calibration == "none");
                    base.map(|b| r.ms - b.ms)
                })
                .collect();
            if extra.is_empty() {
                String::new()
            } else {
                format!(" (+{:.0} ms)", median_max(extra).0)
            }
        };
        out.push_str(&format!(
            "| {photo} | {} | {main} | {aside} | {off} of {} | {tone} | {camera} | {:.0} ms{cost} |\n",
            auto_label(cal, &of),
            of.len(),
            ms
        ));
    }
    out.push_str(&format!("\nMeasured on {machine}.\n"));
    out
}

/// An `auto` group's label: what it chose in how many scenes ("auto: response 3, none 1");
/// another group's, its calibration.
fn auto_label(cal: &str, of: &[&ImperfectRow]) -> String {
    if cal != "auto" {
        return cal.to_string();
    }
    let mut counts: Vec<(String, usize)> = vec![];
    for c in of.iter().filter_map(|r| r.chosen.clone()) {
        match counts.iter_mut().find(|(n, _)| *n == c) {
            Some((_, k)) => *k += 1,
            None => counts.push((c, 1)),
        }
    }
    let list: Vec<String> = counts.iter().map(|(n, k)| format!("{n} {k}")).collect();
    format!("auto: {}", list.join(", "))
}

/// Writes imperfect.json (every row) and imperfect.md (the table and each row) into `out`.
pub fn write(rows: &[ImperfectRow], s: &ImperfectSettings, machine: &str, out: &Path) -> Result<Vec<PathBuf>> {
    sunsky_io::output::create_dir_named(out)?;
    let json = out.join("imperfect.json");
    let scenes: Vec<_> = s.scenes.iter().map(|c| (c.path.display().to_string(), c.held_aside)).collect();
    let body = serde_json::json!({ "machine": machine, "lights": s.lights, "shadow_res": s.shadow_res, "scenes": scenes, "rows": rows });
    sunsky_io::output::write_file_named(&json, serde_json::to_string_pretty(&body)?)?;
    let mut md = String::from("# Photo mode on imperfect photos of twins (issue 34)\n\n");
    md.push_str(&table(rows, machine));
    md.push_str(
        "\n| scene | photo | calibration | raw | after one gain | status | tone PSNR | camera off | ms |\n\
         |---|---|---|---:|---:|---|---:|---:|---:|\n",
    );
    for r in rows {
        let camera = match (r.pose_error_deg, r.pose_error_m) {
            (Some(d), Some(m)) => format!("{d:.3} deg, {:.0} mm", 1e3 * m),
            _ => "-".to_string(),
        };
        md.push_str(&format!(
            "| {}{} | {} | {} | {} | {} | {} | {} | {camera} | {:.0} |\n",
            r.scene,
            if r.held_aside { " (held aside)" } else { "" },
            r.photo,
            r.chosen.as_ref().map_or(r.calibration.clone(), |c| format!("auto: {c}")),
            pct(r.worst_raw),
            pct(r.worst_after_gain),
            r.status,
            r.psnr_tone_db.map_or("-".to_string(), |p| format!("{p:.1} dB")),
            r.ms
        ));
    }
    let p = out.join("imperfect.md");
    sunsky_io::output::write_file_named(&p, md)?;
    Ok(vec![json, p])
}
