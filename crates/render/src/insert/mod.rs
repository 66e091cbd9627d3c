//! Inserting a virtual object: shade it with the estimated light (thesis Eq 3.2), composite its
//! shadow onto the camera view by the differential-irradiance ratio (Eq 3.3 done in full), and
//! score the composite against the truth: the camera view rendered with the object really there.
//!
//! Object (model of DEVELOPERS.md): `L_obj = rho_obj/pi (La c_obj + Ld s_obj max(0, n.l))`.
//! Scene pixels: `L_after = L_camera * E_after / E_before`, `E = La c + Ld s max(0, n.l)`, with
//! visibilities from the scene's cached maps times the object's own maps. Where `E_before` is
//! (nearly) zero the ratio is undefined; there the change is added instead,
//! `L_camera + rho/pi (E_after - E_before)`, which is what the ratio tends to.
//!
//! The thesis's uncorrected model, for comparison: estimate with Code snippet 4.2's columns
//! (`rho * c'`, `rho * s * max(0, n.l)`: no 1/pi, a sky term without the cosine,
//! c' = (1/N) sum V_i; its `if shadowValue.all() != 1` zeroes s only where a channel is 0, so s
//! stays as it is), shade the object with Eq 3.2 (which has rho/pi) and the receiver with Eq 3.3
//! (the ratio of the hemisphere lights' shadow sums only: no sun term). Two variants restore one
//! correction each (the 1/pi, or the cosine), to show what each buys.
//!
//! Parts: `composite` (the CPU composites), `score` (metrics), `output` (images, metrics.json);
//! this file builds the object and runs the whole job (`run`).

mod composite;
pub(crate) mod output;
mod score;

pub use composite::{composite, composite_thesis, ThesisVariant};
pub use output::OUTPUT_FILES;
pub use score::{mean_ratios, score, Light, Metrics, Pixels, Regions};

use crate::renderer::{FrameParams, InsertCapture, InsertObject, InsertRenderer, InsertStats, RenderConfig, Renderer};
use anyhow::{bail, Result};
use glam::{Mat4, Vec3};
use std::path::PathBuf;
use std::sync::Arc;
use sunsky_gpu::vk::VulkanCore;
use sunsky_io::capture::Capture;
use sunsky_io::scene::{procedural, transform_mesh, Mesh, Scene};
use sunsky_io::settings::{self, SettingError};
use sunsky_model::estimator::{estimate, EstimateOptions};

/// Which object to insert.
#[derive(Clone, Debug)]
pub enum ObjectKind {
    Sphere,
    Obj(PathBuf),
}

/// Builds the object's mesh in world space: a sphere of `radius` centred at `at`, or an OBJ
/// scaled so its bounding sphere has `radius` and centred at `at`.
pub fn object_mesh(kind: &ObjectKind, at: Vec3, radius: f32) -> Result<Mesh> {
    if !(radius.is_finite() && radius > 0.0) || !at.is_finite() {
        bail!("object: radius {radius} must be > 0 and position {at} finite");
    }
    match kind {
        ObjectKind::Sphere => {
            let mut m = procedural::sphere(radius, 64);
            transform_mesh(&mut m, Mat4::from_translation(at));
            Ok(m)
        }
        ObjectKind::Obj(path) => {
            let parts = sunsky_io::scene::file::load_obj(path).map_err(|e| anyhow::anyhow!("--object: {e}"))?;
            let mut mesh = Mesh { name: "object".into(), vertices: vec![], indices: vec![], material: 0 };
            for (m, _) in parts {
                let base = mesh.vertices.len() as u32;
                mesh.indices.extend(m.indices.iter().map(|i| i + base));
                mesh.vertices.extend(m.vertices);
            }
            let (lo, hi) = mesh.vertices.iter().fold((Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)), |(lo, hi), v| {
                (lo.min(Vec3::from(v.position)), hi.max(Vec3::from(v.position)))
            });
            let c = (lo + hi) * 0.5;
            let r = mesh.vertices.iter().map(|v| (Vec3::from(v.position) - c).length()).fold(0.0f32, f32::max);
            if !(r > 0.0) {
                bail!("--object {}: the mesh has no extent", path.display());
            }
            transform_mesh(
                &mut mesh,
                Mat4::from_translation(at) * Mat4::from_scale(Vec3::splat(radius / r)) * Mat4::from_translation(-c),
            );
            Ok(mesh)
        }
    }
}

/// Everything one insertion produced.
pub struct InsertResult {
    pub width: u32,
    pub height: u32,
    pub before: Vec<[f32; 3]>,
    pub composite: Vec<[f32; 3]>,
    pub composite_true_light: Vec<[f32; 3]>,
    pub composite_thesis: Vec<[f32; 3]>,
    pub truth: Vec<[f32; 3]>,
    pub after: InsertCapture,
    pub object_mask: Vec<bool>,
    pub shadow_mask: Vec<bool>,
    pub metrics: Metrics,
    pub stats: InsertStats,
}

/// Settings of one insertion run.
#[derive(Clone, Debug)]
pub struct InsertSettings {
    pub config: RenderConfig,
    pub lights: u32,
    pub ref_lights: u32,
    pub object: ObjectKind,
    pub at: Vec3,
    pub radius: f32,
    pub albedo: [f32; 3],
    pub estimate: EstimateOptions,
}

impl InsertSettings {
    /// The checks the command line shares (`run` runs them too).
    pub fn check(&self) -> Result<(), SettingError> {
        self.config.check()?;
        settings::lights("lights", self.lights)?;
        settings::lights("ref_lights", self.ref_lights)?;
        if !self.at.is_finite() {
            return Err(SettingError::new("at", format!("object position {} must be finite", self.at)));
        }
        if !(self.radius.is_finite() && self.radius > 0.0) {
            return Err(SettingError::new("radius", format!("object radius {} must be > 0", self.radius)));
        }
        if self.albedo.iter().any(|a| !(a.is_finite() && (0.0..=1.0).contains(a))) {
            let m = format!("object albedo {:?} must be linear reflectance in [0, 1]", self.albedo);
            return Err(SettingError::new("albedo", m));
        }
        Ok(())
    }
}

/// What an insertion compares against and does not depend on the digital view's fidelity: the
/// camera view (reference fidelity) and the truth (the camera view with the object present).
/// `run_with` reuses it across digital-view configurations (the light-count study).
#[derive(Clone, Debug)]
pub struct CameraReference {
    pub radiance: Vec<[f32; 3]>,
    pub truth: Vec<[f32; 3]>,
    /// Shadow-map bounds of the scene with the object (the truth was rendered with them).
    pub centre: Vec3,
    pub extent: f32,
    pub ref_lights: u32,
    pub ref_shadow_res: u32,
}

/// The whole job: render the views, estimate, insert, composite, render the truth, score.
pub fn run(
    core: &Arc<VulkanCore>,
    scene: &Scene,
    s: &InsertSettings,
    progress: &mut dyn FnMut(&str),
) -> Result<InsertResult> {
    Ok(run_with(core, scene, s, None, progress)?.0)
}

/// `run`, taking the camera view and truth from `reference` when given (rendering only the
/// digital view at this fidelity); returns the reference it used.
pub fn run_with(
    core: &Arc<VulkanCore>,
    scene: &Scene,
    s: &InsertSettings,
    reference: Option<&CameraReference>,
    progress: &mut dyn FnMut(&str),
) -> Result<(InsertResult, CameraReference)> {
    if let Some(r) = reference {
        let n = (s.config.width * s.config.height) as usize;
        if r.radiance.len() != n
            || r.truth.len() != n
            || r.ref_lights != s.ref_lights
            || r.ref_shadow_res != s.config.ref_shadow_res
        {
            bail!("camera reference does not match these settings (image size or reference fidelity)");
        }
    }
    s.check()?;
    check_camera_outside(scene, s.at, s.radius)?;
    let mesh = object_mesh(&s.object, s.at, s.radius)?;
    let object = InsertObject { mesh: mesh.clone(), albedo: s.albedo };
    progress("digital and camera views");
    let mut r = InsertRenderer::new(core.clone(), scene.clone(), s.config.clone(), object, s.lights)?;
    let mut p = FrameParams::from_scene(scene, s.ref_lights);
    p.lights = s.lights;
    // With a reference, only the digital view is rendered here.
    p.camera_view = reference.is_none();
    r.renderer_mut().render_frame(&p, &mut |_, _| {})?;
    let mut before: Capture = r.renderer().read_capture(&p);
    if let Some(rf) = reference {
        before.radiance = rf.radiance.clone();
    }
    p.camera_view = true;
    progress("estimate");
    let input = before.estimate_input();
    let est = estimate(&input, &s.estimate)?;
    // Model no more than the data supports: a channel whose sun term is not identifiable (no
    // sunlit pixels, sun below the horizon) is fitted with the sky alone and shaded with Ld = 0,
    // and the other way round; `metrics.fits` and `fit_reason` say so. Nothing identifiable: stop.
    if est.channels.iter().any(|c| c.fit == sunsky_model::estimator::Fit::None) {
        bail!(
            "the light estimate is not determined ({}): nothing to insert with",
            est.reason.clone().unwrap_or_default()
        );
    }
    let la_est: [f64; 3] = std::array::from_fn(|k| est.channels[k].la.unwrap_or(0.0));
    let ld_est: [f64; 3] = std::array::from_fn(|k| est.channels[k].ld.unwrap_or(0.0));
    if est.degenerate {
        progress(&format!("smaller model: {}", est.reason.clone().unwrap_or_default()));
    }
    progress("insert the object");
    let stats = r.render_insert(&p, Vec3::ZERO)?;
    let after = r.read_insert().expect("renderer has an object");
    let (centre, extent) = r.renderer().shadow_bounds();
    drop(r);
    let obj_px = after.is_object.iter().filter(|&&b| b).count();
    if obj_px == 0 {
        bail!("the object at {} (radius {}) is not visible from the camera: nothing to score", s.at, s.radius);
    }

    let truth = match reference {
        Some(rf) => rf.truth.clone(),
        None => {
            progress("truth: camera view with the object present");
            let mut with = scene.clone();
            with.push_mesh("inserted object", mesh, s.albedo, None);
            let mut tr = Renderer::new(core.clone(), with, s.config.clone())?;
            tr.set_shadow_bounds(centre, extent)?;
            let mut tp = p.clone();
            tp.lights = 1; // only the camera view is needed
            tr.render_frame(&tp, &mut |_, _| {})?;
            let truth = tr.read_capture(&tp).radiance;
            drop(tr);
            truth
        }
    };
    let used = CameraReference {
        radiance: before.radiance.clone(),
        truth: truth.clone(),
        centre,
        extent,
        ref_lights: s.ref_lights,
        ref_shadow_res: s.config.ref_shadow_res,
    };

    let sun = scene.sun_direction;
    let estimated = Light::new(la_est, ld_est).to_f32();
    let comp = composite(&before.radiance, &after, None, &estimated, sun);
    let comp_true = composite(&before.radiance, &after, None, &scene.light, sun);
    let thesis = |with_inv_pi, with_cosine| {
        composite_thesis(&before.radiance, &after, sun, ThesisVariant { with_inv_pi, with_cosine })
    };
    let (comp_thesis, la_t, ld_t) = thesis(false, false);
    let (comp_pi, _, _) = thesis(true, false);
    let (comp_cos, _, _) = thesis(false, true);

    let n = truth.len();
    let object_mask = after.is_object.clone();
    let peak = truth.iter().flatten().fold(0.0f32, |m, &x| m.max(x)) as f64;
    // PSNR is relative to the truth's peak: a black (or non-finite) truth has no score to give.
    if !(peak.is_finite() && peak > 0.0) {
        bail!("the truth image's peak radiance is {peak}: nothing lit to score against (is the light zero?)");
    }
    // The pixels whose light the object changes: where the truth differs from the camera view
    // without the object (outside the object itself) by more than 0.1 % of the peak, about a
    // quarter of an 8-bit step: the visible shadow, not the faint sky occlusion far away.
    let shadow_mask: Vec<bool> = (0..n)
        .map(|i| !object_mask[i] && (0..3).any(|k| (truth[i][k] - before.radiance[i][k]).abs() > 1e-3 * peak as f32))
        .collect();
    let (psnr, rmse) = score(&comp, &truth, &object_mask, &shadow_mask, peak);
    let (psnr_t, rmse_t) = score(&comp_true, &truth, &object_mask, &shadow_mask, peak);
    let (psnr_th, rmse_th) = score(&comp_thesis, &truth, &object_mask, &shadow_mask, peak);
    let (psnr_pi, _) = score(&comp_pi, &truth, &object_mask, &shadow_mask, peak);
    let (psnr_cos, _) = score(&comp_cos, &truth, &object_mask, &shadow_mask, peak);
    let obj_c = (obj_px > 0).then(|| {
        (0..n).filter(|&i| object_mask[i]).map(|i| after.sky_visibility_after[i] as f64).sum::<f64>() / obj_px as f64
    });
    let metrics = Metrics {
        estimate: Light { la: la_est, ld: ld_est },
        truth: scene.light.to_f64(),
        thesis_estimate: Light { la: la_t, ld: ld_t },
        psnr_db: psnr,
        rmse,
        psnr_db_true_light: psnr_t,
        rmse_true_light: rmse_t,
        psnr_db_thesis_model: psnr_th,
        rmse_thesis_model: rmse_th,
        psnr_db_thesis_with_inv_pi: psnr_pi,
        psnr_db_thesis_with_cosine: psnr_cos,
        insert_cache_res: s.config.shadow_res.min(crate::renderer::INSERT_CACHE_RES),
        pixels: Pixels { object: obj_px, shadow: shadow_mask.iter().filter(|&&b| b).count() },
        peak,
        digital_view: sunsky_io::capture::Fidelity { lights: s.lights, shadow_res: s.config.shadow_res },
        camera_view: sunsky_io::capture::Fidelity { lights: s.ref_lights, shadow_res: s.config.ref_shadow_res },
        object_sky_visibility: obj_c,
        fits: std::array::from_fn(|k| est.channels[k].fit),
        fit_reason: est.reason.clone(),
        status: est.status().to_string(),
    };
    let res = InsertResult {
        width: s.config.width,
        height: s.config.height,
        before: before.radiance,
        composite: comp,
        composite_true_light: comp_true,
        composite_thesis: comp_thesis,
        truth,
        after,
        object_mask,
        shadow_mask,
        metrics,
        stats,
    };
    Ok((res, used))
}

/// An object around the camera is seen from inside: black, and nothing a composite means.
pub(crate) fn check_camera_outside(scene: &Scene, at: Vec3, radius: f32) -> Result<()> {
    let inside = (scene.camera.position - at).length();
    if inside <= radius {
        bail!(
            "--at {at} --radius {radius}: the camera (at {}) is inside the object ({inside:.3} from its centre); \
             move the object or shrink it",
            scene.camera.position
        );
    }
    Ok(())
}

/// The real-time loop's object: a grey sphere (albedo 0.8) at the scene's object spot
/// (`Scene::object_spot`).
pub fn sphere_at_spot(scene: &sunsky_io::scene::Scene) -> Result<InsertObject> {
    let spot = scene.object_spot();
    let mesh = object_mesh(&ObjectKind::Sphere, spot.position, spot.radius)?;
    Ok(InsertObject { mesh, albedo: [0.8; 3] })
}
