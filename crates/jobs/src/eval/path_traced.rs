//! The second reference: path-traced photos (Mitsuba 3, `tools/mitsuba_reference.py`) of the
//! thesis scenes, with light that bounces (max_depth 6) and without (max_depth 2). Light
//! transport is linear in the emitters, so each protocol step's photo is, per channel,
//! `La * sky + Ld * sun` from the unit-emitter renders, and its truth (the object really there)
//! the same from the `_object` renders. The day cycle moves the sun: it is not covered here.
//!
//! Per step this reports the La/Ld error of the robust (default) and the plain fit, the status
//! and how often `ok` is wrong (> 10 % off), and the composite's PSNR over object and shadow
//! against the path-traced photo with the object present. Nothing is fitted to the path
//! tracer: this measures the gap the model leaves.

use super::{load, scene_list, EvalSettings, Protocol};
use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::Arc;
use sunsky_gpu::vk::VulkanCore;
use sunsky_io::photo::Photo;
use sunsky_io::protocol::thesis::ThesisProtocols;
use sunsky_model::estimator::{EstimateOptions, Method};
use sunsky_render::insert::{InsertSettings, ObjectKind};
use sunsky_render::photo::PhotoTwin;
use sunsky_render::renderer::RenderConfig;

/// reference.json of a path-traced folder (the fields this reads).
#[derive(Clone, Debug, Deserialize, Serialize)]
pub struct ReferenceMeta {
    pub format: String,
    pub scene: String,
    pub mitsuba: String,
    pub width: u32,
    pub height: u32,
    pub spp: u32,
    pub max_depth_full: Option<u32>,
    pub max_depth_direct: u32,
    /// [K, F]: rendered at frame K of an F-frame day cycle (folder `day-K`).
    #[serde(default)]
    pub day_cycle: Option<[u64; 2]>,
}

/// One scene's unit-emitter renders.
pub struct Reference {
    pub meta: ReferenceMeta,
    /// [sky, sun] x [direct, full] x [without, with object].
    parts: [[[Vec<[f32; 3]>; 2]; 2]; 2],
}

/// The renders a reference folder holds: [sky, sun] x [direct, full] x [without, with object].
const RENDERS: [&str; 8] = [
    "sky_direct.exr",
    "sky_direct_object.exr",
    "sky_full.exr",
    "sky_full_object.exr",
    "sun_direct.exr",
    "sun_direct_object.exr",
    "sun_full.exr",
    "sun_full_object.exr",
];

impl ReferenceMeta {
    /// reference.json of `dir`, checked, and every render it needs present (not yet read).
    pub fn load(dir: &Path) -> Result<ReferenceMeta> {
        let meta_path = dir.join("reference.json");
        let text =
            sunsky_io::output::read_input_text(&meta_path, sunsky_io::output::MAX_TEXT_BYTES).with_context(|| {
                format!("{}: cannot read (render it with tools/mitsuba_reference.py)", meta_path.display())
            })?;
        let meta: ReferenceMeta = serde_json::from_str(&text)
            .with_context(|| format!("{}: not a path-traced reference", meta_path.display()))?;
        if meta.format != "sunsky-pathtraced/1" {
            bail!("{}: format {:?} is not sunsky-pathtraced/1", meta_path.display(), meta.format);
        }
        if let Some(missing) = RENDERS.iter().find(|f| !dir.join(f).is_file()) {
            bail!("{}: {missing} is missing (render it without --no-object and --direct-only)", dir.display());
        }
        Ok(meta)
    }
}

impl Reference {
    pub fn load(dir: &Path) -> Result<Reference> {
        let meta = ReferenceMeta::load(dir)?;
        let read = |name: String| -> Result<Vec<[f32; 3]>> {
            let p = dir.join(&name);
            let (w, h, v) = sunsky_io::capture::read_exr_rgb(&p)?;
            if (w, h) != (meta.width, meta.height) {
                bail!("{}: is {w}x{h}, reference.json says {}x{}", p.display(), meta.width, meta.height);
            }
            Ok(v)
        };
        let mut parts: [[[Vec<[f32; 3]>; 2]; 2]; 2] = Default::default();
        for (e, emitter) in ["sky", "sun"].iter().enumerate() {
            for (d, depth) in ["direct", "full"].iter().enumerate() {
                for (o, suffix) in ["", "_object"].iter().enumerate() {
                    parts[e][d][o] = read(format!("{emitter}_{depth}{suffix}.exr"))?;
                }
            }
        }
        Ok(Reference { meta, parts })
    }

    /// The photo of light (La, Ld): direct-only or with interreflections, with or without the object.
    pub fn photo(&self, la: [f32; 3], ld: [f32; 3], full: bool, object: bool) -> Photo {
        let (d, o) = (full as usize, object as usize);
        let (sky, sun) = (&self.parts[0][d][o], &self.parts[1][d][o]);
        let radiance = sky.iter().zip(sun).map(|(a, b)| std::array::from_fn(|k| la[k] * a[k] + ld[k] * b[k])).collect();
        Photo { kind: "exr", ..Photo::linear(self.meta.width, self.meta.height, radiance) }
    }
}

/// One protocol step on one scene against the path tracer.
#[derive(Clone, Debug, Serialize)]
pub struct PathTracedResult {
    pub protocol: Protocol,
    pub scene: String,
    pub setting: usize,
    /// "full" (interreflections) or "direct".
    pub photo: &'static str,
    pub true_la: [f64; 3],
    pub true_ld: [f64; 3],
    pub la: [f64; 3],
    pub ld: [f64; 3],
    /// Largest relative error over La, Ld and channels: robust (default) and plain fits.
    pub worst_error: f64,
    pub plain_worst_error: f64,
    /// Bounces of light off the twin in the robust estimate and the composite.
    pub bounces: u32,
    /// Of the six terms (La, Ld per channel), how many lie within 2 reported standard errors
    /// of the truth (calibration: all six, in most steps).
    pub terms_within_2_stderr: usize,
    pub status: String,
    pub reason: Option<String>,
    /// `ok` reported while the worst error is above 10 %.
    pub ok_but_wrong: bool,
    pub psnr_object_shadow_db: Option<f64>,
    pub psnr_object_db: Option<f64>,
}

/// The worst relative La/Ld error of `e` over the channels against the true `la`, `ld` (a term
/// not estimated counts as infinitely off).
pub(crate) fn worst(e: &sunsky_model::estimator::Estimate, la: [f64; 3], ld: [f64; 3]) -> f64 {
    let mut w = 0.0f64;
    for k in 0..3 {
        for (v, t) in [(e.channels[k].la, la[k]), (e.channels[k].ld, ld[k])] {
            w = w.max(v.map_or(f64::INFINITY, |v| (v - t).abs() / t.abs().max(1e-9)));
        }
    }
    w
}

/// The scenes of `s`'s static protocols.
fn static_scenes(s: &EvalSettings) -> Vec<String> {
    let mut scenes: Vec<String> = vec![];
    for &p in s.protocols.iter().filter(|&&p| p != Protocol::DayCycle) {
        for name in scene_list(s, p) {
            if !scenes.contains(&name) {
                scenes.push(name);
            }
        }
    }
    scenes
}

/// Checks, before anything is rendered, that `refs` holds a readable reference for every scene
/// of `s`'s static protocols.
pub fn check(s: &EvalSettings, refs: &Path) -> Result<()> {
    for name in static_scenes(s) {
        ReferenceMeta::load(&refs.join(&name)).with_context(|| format!("--path-traced: scene {name}"))?;
    }
    if s.protocols.contains(&Protocol::DayCycle) {
        for name in scene_list(s, Protocol::DayCycle) {
            day_frames(s, refs, &name)?; // each frame's reference.json and renders checked
        }
    }
    Ok(())
}

/// The day-cycle references of `scene`: `refs/<scene>/day-K` folders, sorted by K; each must
/// have been rendered for the evaluation's cycle length.
fn day_frames(s: &EvalSettings, refs: &Path, scene: &str) -> Result<Vec<(u64, std::path::PathBuf)>> {
    let dir = refs.join(scene);
    let mut out = vec![];
    for e in std::fs::read_dir(&dir).with_context(|| format!("--path-traced: {}", dir.display()))? {
        let p = e?.path();
        let name = p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        if let Some(k) = name.strip_prefix("day-").and_then(|k| k.parse::<u64>().ok()) {
            if p.join("reference.json").is_file() {
                out.push((k, p));
            }
        }
    }
    out.sort();
    if out.is_empty() {
        bail!(
            "--path-traced: {} has no day-K references (ci/path-traced-references renders them), or leave out --protocol day-cycle",
            dir.display()
        );
    }
    for (k, p) in &out {
        let want = Some([*k, s.day_frames as u64]);
        let meta = ReferenceMeta::load(p)?;
        if meta.day_cycle != want {
            bail!(
                "--path-traced: {} was rendered for day cycle {:?} ([frame, frames]); this evaluation is frame {k} of {}",
                p.display(),
                meta.day_cycle,
                s.day_frames
            );
        }
    }
    Ok(out)
}

/// Runs the static protocols of `s` on the references in `refs/<scene>/`.
pub fn run(
    core: &Arc<VulkanCore>,
    s: &EvalSettings,
    refs: &Path,
    lights: u32,
    footprint: sunsky_render::photo::Footprint,
    bounce: sunsky_render::photo::BounceSettings,
    progress: &mut dyn FnMut(&str),
) -> Result<(Vec<PathTracedResult>, Vec<ReferenceMeta>)> {
    let thesis = ThesisProtocols::embedded();
    let mut out = vec![];
    let mut metas = vec![];
    for name in static_scenes(s) {
        let dir = refs.join(&name);
        let r = Reference::load(&dir).with_context(|| format!("--path-traced: scene {name}"))?;
        let scene = load(s, &name)?;
        let settings = photo_settings(s, &scene, &r, lights)?;
        progress(&format!("path-traced {name}: digital view"));
        let k = footprint.resolve(r.meta.width, r.meta.height);
        let twin = PhotoTwin::render(core, &scene, &settings, r.meta.width, r.meta.height, k, bounce, &mut |_| {})?;
        for &p in s.protocols.iter().filter(|&&p| p != Protocol::DayCycle) {
            if !scene_list(s, p).contains(&name) {
                continue;
            }
            let reference = p.reference(&thesis).expect("static protocol");
            for k in 0..reference.true_la.len() {
                progress(&format!("path-traced {name} {} setting {}", p.name(), k + 1));
                let la = reference.true_la[k].map(|x| x as f32);
                let ld = reference.true_ld[k].map(|x| x as f32);
                step(&twin, &r, p, &name, k + 1, la, ld, &mut out)?;
            }
        }
        metas.push(r.meta);
    }
    if s.protocols.contains(&Protocol::DayCycle) {
        let cycle = super::thesis_day_cycle(&thesis, s.day_frames);
        for name in scene_list(s, Protocol::DayCycle) {
            let base = load(s, &name)?;
            for (k, dir) in day_frames(s, refs, &name)? {
                let r = Reference::load(&dir)?;
                let l = cycle.at(k);
                let mut scene = base.clone();
                (scene.sun_direction, scene.light.la, scene.light.ld) = (l.sun_direction, l.light.la, l.light.ld);
                progress(&format!("path-traced {name} day-cycle frame {k}"));
                let twin = PhotoTwin::render(
                    core,
                    &scene,
                    &photo_settings(s, &scene, &r, lights)?,
                    r.meta.width,
                    r.meta.height,
                    footprint.resolve(r.meta.width, r.meta.height),
                    bounce,
                    &mut |_| {},
                )?;
                step(&twin, &r, Protocol::DayCycle, &name, k as usize, l.light.la, l.light.ld, &mut out)?;
                metas.push(r.meta);
            }
        }
    }
    Ok((out, metas))
}

/// The insertion settings of a path-traced reference: its size, the scene's object spot.
fn photo_settings(
    s: &EvalSettings,
    scene: &sunsky_io::scene::Scene,
    r: &Reference,
    lights: u32,
) -> Result<InsertSettings> {
    // The render config's default sun visibility (the shadow map), as the evaluation has it.
    let (w, h) = (r.meta.width, r.meta.height);
    Ok(insert_settings(scene, (w, h), lights, s.shadow_res, Default::default())?.1)
}

/// The digital view's settings and the insertion's (a grey sphere at the scene's `[object]`
/// spot) of a `w` x `h` photo of `scene`.
pub(crate) fn insert_settings(
    scene: &sunsky_io::scene::Scene,
    (w, h): (u32, u32),
    lights: u32,
    shadow_res: u32,
    sun_visibility: sunsky_render::renderer::SunVisibility,
) -> Result<(RenderConfig, InsertSettings)> {
    let spot = scene.object.with_context(|| format!("scene {} has no [object] spot", scene.name))?;
    let config = RenderConfig {
        width: w,
        height: h,
        shadow_res,
        ref_shadow_res: shadow_res,
        batch_layers: 32,
        sun_visibility,
        ..Default::default()
    };
    let settings = InsertSettings {
        config: config.clone(),
        lights,
        ref_lights: lights,
        object: ObjectKind::Sphere,
        at: spot.position,
        radius: spot.radius,
        albedo: [0.8; 3],
        estimate: Default::default(),
    };
    Ok((config, settings))
}

/// One step: the photos of light (La, Ld), interreflected and direct-only, estimated (robust
/// and plain), composited and scored.
#[allow(clippy::too_many_arguments)]
fn step(
    twin: &PhotoTwin,
    r: &Reference,
    p: Protocol,
    name: &str,
    setting: usize,
    la: [f32; 3],
    ld: [f32; 3],
    out: &mut Vec<PathTracedResult>,
) -> Result<()> {
    let plain = EstimateOptions { method: Method::Plain, ..Default::default() };
    for full in [true, false] {
        let photo = r.photo(la, ld, full, false);
        let truth = r.photo(la, ld, full, true);
        let res = twin.insert(&photo, Some(&truth))?;
        if !res.inserted {
            anyhow::bail!(
                "{name}: the light estimate is not determined ({}): nothing to score",
                res.metrics.reason.clone().unwrap_or_default()
            );
        }
        let (tla, tld) = (la.map(|x| x as f64), ld.map(|x| x as f64));
        let w = worst(&res.estimate, tla, tld);
        let pw = worst(&twin.estimate(&photo, &plain)?.estimate, tla, tld);
        let score = res.metrics.truth.as_ref();
        out.push(PathTracedResult {
            protocol: p,
            scene: name.to_string(),
            setting,
            photo: if full { "full" } else { "direct" },
            true_la: tla,
            true_ld: tld,
            la: res.metrics.estimate.la,
            ld: res.metrics.estimate.ld,
            worst_error: w,
            plain_worst_error: pw,
            bounces: res.metrics.bounces,
            terms_within_2_stderr: {
                let (e, se) = (&res.metrics.estimate, &res.metrics.estimate_stderr);
                (0..3)
                    .flat_map(|k| [(e.la[k], se.la[k], tla[k]), (e.ld[k], se.ld[k], tld[k])])
                    .filter(|&(v, s, t)| (v - t).abs() <= 2.0 * s)
                    .count()
            },
            status: res.metrics.status.clone(),
            reason: res.metrics.reason.clone(),
            ok_but_wrong: res.metrics.status == "ok" && w > 0.10,
            psnr_object_shadow_db: score.and_then(|t| t.psnr_db.object_and_shadow),
            psnr_object_db: score.and_then(|t| t.psnr_db.object),
        });
    }
    Ok(())
}

/// The Markdown table: per scene, protocol and photo kind, La/Ld worst error (median / worst
/// over the steps) robust and plain, composite PSNR (median / lowest), statuses.
pub fn table(results: &[PathTracedResult], metas: &[ReferenceMeta]) -> String {
    let mut md = String::new();
    md.push_str("| scene | protocol | photo | robust worst err, median / max | plain, median / max | PSNR obj+shadow, median / min | ok | ok but > 10 % off | bounces |\n");
    md.push_str("|---|---|---|---|---|---|---|---|---|\n");
    let mut keys: Vec<(String, Protocol, &str)> = vec![];
    for r in results {
        let k = (r.scene.clone(), r.protocol, r.photo);
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    let med = |mut v: Vec<f64>| -> (f64, f64, f64) {
        v.sort_by(|a, b| a.total_cmp(b));
        if v.is_empty() {
            return (f64::NAN, f64::NAN, f64::NAN);
        }
        (v[v.len() / 2], v[0], v[v.len() - 1])
    };
    for (scene, p, photo) in keys {
        let rs: Vec<&PathTracedResult> =
            results.iter().filter(|r| r.scene == scene && r.protocol == p && r.photo == photo).collect();
        let (m, _, x) = med(rs.iter().map(|r| r.worst_error).collect());
        let (pm, _, px) = med(rs.iter().map(|r| r.plain_worst_error).collect());
        let (qm, qn, _) = med(rs.iter().filter_map(|r| r.psnr_object_shadow_db).collect());
        let ok = rs.iter().filter(|r| r.status == "ok").count();
        let wrong = rs.iter().filter(|r| r.ok_but_wrong).count();
        let mut bounces: Vec<u32> = rs.iter().map(|r| r.bounces).collect();
        bounces.sort();
        bounces.dedup();
        let bounces = bounces.iter().map(|b| b.to_string()).collect::<Vec<_>>().join(", ");
        md.push_str(&format!(
            "| {scene} | {} | {photo} | {:.1} % / {:.1} % | {:.1} % / {:.1} % | {:.1} / {:.1} dB | {ok} of {} | {wrong} | {bounces} |\n",
            p.name(),
            100.0 * m,
            100.0 * x,
            100.0 * pm,
            100.0 * px,
            qm,
            qn,
            rs.len()
        ));
    }
    let full: Vec<&PathTracedResult> = results.iter().filter(|r| r.photo == "full").collect();
    let (m, _, x) = med(full.iter().map(|r| r.worst_error).collect());
    let (pm, _, px) = med(full.iter().map(|r| r.plain_worst_error).collect());
    let wrong = full.iter().filter(|r| r.ok_but_wrong).count();
    let ok = full.iter().filter(|r| r.status == "ok").count();
    for (name, rs) in
        [("Interreflected", &full), ("Direct-only", &results.iter().filter(|r| r.photo == "direct").collect())]
    {
        let all = rs.iter().filter(|r| r.terms_within_2_stderr == 6).count();
        let terms: usize = rs.iter().map(|r| r.terms_within_2_stderr).sum();
        md.push_str(&format!(
            "\n{name} photos: the truth within 2 reported standard errors in all six terms in {all} of {} steps; {terms} of {} terms.\n",
            rs.len(),
            6 * rs.len()
        ));
    }
    md.push_str(&format!(
        "\nInterreflected photos, all steps: robust worst error median {:.1} %, max {:.1} %; plain median {:.1} %, max {:.1} %; `ok` {ok} of {}, of which {wrong} more than 10 % off.\n",
        100.0 * m,
        100.0 * x,
        100.0 * pm,
        100.0 * px,
        full.len()
    ));
    let mut seen: Vec<(String, String, usize)> = vec![];
    for meta in metas {
        let line = format!(
            "Mitsuba {} scalar_rgb, {}x{}, {} spp (ldsampler, box filter), max_depth {} (full) and {} (direct)",
            meta.mitsuba,
            meta.width,
            meta.height,
            meta.spp,
            meta.max_depth_full.map_or("-".into(), |d| d.to_string()),
            meta.max_depth_direct
        );
        match seen.iter_mut().find(|(sc, l, _)| *sc == meta.scene && *l == line) {
            Some(e) => e.2 += 1,
            None => seen.push((meta.scene.clone(), line, 1)),
        }
    }
    for (scene, line, n) in seen {
        md.push_str(&format!("\n- {scene} ({n} reference{}): {line}", if n == 1 { "" } else { "s" }));
    }
    md.push('\n');
    md
}
