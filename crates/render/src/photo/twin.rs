//! The twin's side of a photo insertion (`PhotoTwin`): what depends on neither the photo nor
//! the light, rendered once at the photo's size: the estimate's digital view and its bounce
//! light, the discretization check's coarse view, and the after view with the object, per
//! sample of each photo pixel's footprint.

use super::coarse::CoarseView;
use super::digital_view::digital_view;
use super::fit::{fit_bounces, BounceFit};
use super::options::{BounceSettings, Bounces, MAX_FOOTPRINT};
use super::sky_choice::{SkyArg, SkyChoiceReport};
use crate::insert::{check_camera_outside, object_mesh, InsertSettings};
use crate::renderer::{BounceConfig, BounceRenderer, FrameParams, InsertCapture, InsertObject, InsertRenderer};
use crate::sun_search::SunSearchResult;
use crate::timings::{scoped, timed};
use anyhow::{bail, Result};
use glam::Vec3;
use std::sync::Arc;
use sunsky_gpu::vk::VulkanCore;
use sunsky_io::capture::Capture;
use sunsky_io::photo::Photo;
use sunsky_io::scene::Scene;
use sunsky_model::estimator::EstimateOptions;
use sunsky_model::model::TermImage;
use sunsky_model::sky::{ShapeChannel, SkyModel};

/// The twin's side of a photo insertion, which depends on neither the photo nor the light:
/// the digital view before the object (no radiance) and the after-view visibilities, rendered
/// once at the photo's size. `insert` then takes any number of photos of that size (the
/// evaluation against the path tracer composites every protocol step with one render).
pub struct PhotoTwin {
    pub before: Capture,
    /// Samples per side of a photo pixel in `before` (`digital_view`) and in `after_samples`.
    pub footprint: u32,
    /// The after view at the photo's size (`is_object`: any sample of the pixel shows the
    /// object; the other fields averaged over its samples), for masks and counts.
    pub after: InsertCapture,
    /// The after view at `footprint` x `footprint` samples per photo pixel: the composite is
    /// made per sample and box-averaged per pixel, as the camera integrates (a path-traced
    /// photo's box filter; the object's silhouette and shadow edge are where it tells).
    pub after_samples: InsertCapture,
    pub settings: InsertSettings,
    pub sun_direction: Vec3,
    /// Bounce light: for the estimate, and for the composite unless `--bounces 0`.
    pub bounce: TwinBounce,
    /// The discretization check's coarse digital view (None: off, or nothing to halve).
    pub coarse: Option<CoarseView>,
    /// The sky's shape the twin was rendered with (the scene's `sky`), and how it was chosen.
    pub sky_model: SkyModel,
    pub sky: SkyChoiceReport,
    /// The sun search that placed the twin's sun, if one did: where it did not determine the
    /// sun, every estimate says so (`SunSearchResult::flag`).
    pub sun_search: Option<SunSearchResult>,
    /// The pose search that corrected the twin's camera, if one ran (`photo::pose`): where it
    /// did not determine the pose, every estimate says so.
    pub pose: Option<super::pose::PoseSearchResult>,
    /// `--calibrate auto`'s test of the pose, where it ran (`photo::calibrate`).
    pub pose_check: Option<super::pose::PoseCheck>,
    /// Each scene material's name (`materials::material_names`), for the gains' report.
    pub material_names: Vec<String>,
}

/// A photo twin's bounce light, for each order K' in 1..=K (element K' - 1: bounces 1 to K'):
/// at the estimate's digital view (`PhotoTwin::before.bounce` holds the footprint's share
/// alone, `digital_view`), and at the after view's
/// pixels without and with the object (its shadow on the bounce light, its own bounce light
/// and what it reflects onto the scene). Both after-view sets use one map footprint, the
/// scene's with the object, so they differ only where the object changes something.
pub struct TwinBounce {
    pub bounces: Bounces,
    pub estimate_orders: Vec<TermImage>,
    pub before: Vec<TermImage>,
    pub after: Vec<TermImage>,
    /// Under a shaped sky: each channel's c minus green's at the after view's samples, without
    /// and with the object (in `before` and `after` already; alone for a fit without bounces).
    pub channel_sky: Option<(TermImage, TermImage)>,
}

impl PhotoTwin {
    /// Renders the twin of `scene` with the object of `s` at `width` x `height`; the estimate's
    /// digital view with `footprint` x `footprint` samples per pixel (`digital_view`).
    #[allow(clippy::too_many_arguments)]
    pub fn render(
        core: &Arc<VulkanCore>,
        scene: &Scene,
        s: &InsertSettings,
        width: u32,
        height: u32,
        footprint: u32,
        bounce: BounceSettings,
        progress: &mut dyn FnMut(&str),
    ) -> Result<PhotoTwin> {
        Self::render_with_view(core, scene, s, width, height, footprint, bounce, None, progress)
    }

    /// `render`, with the estimate's digital view and its bounce orders already rendered
    /// (`digital_view` of this scene at this size and footprint; `sky_choice::choose_sky`'s).
    #[allow(clippy::too_many_arguments)]
    pub fn render_with_view(
        core: &Arc<VulkanCore>,
        scene: &Scene,
        s: &InsertSettings,
        width: u32,
        height: u32,
        footprint: u32,
        bounce: BounceSettings,
        view: Option<(Capture, Vec<TermImage>)>,
        progress: &mut dyn FnMut(&str),
    ) -> Result<PhotoTwin> {
        if !(1..=MAX_FOOTPRINT).contains(&footprint) {
            bail!("--footprint {footprint}: must be 1..={MAX_FOOTPRINT}");
        }
        let cfg = bounce.config();
        cfg.check().map_err(|e| anyhow::anyhow!("{}", e.for_flag()))?;
        let mut s = s.clone();
        s.config.width = width;
        s.config.height = height;
        s.check()?;
        check_camera_outside(scene, s.at, s.radius)?;
        let object = InsertObject { mesh: object_mesh(&s.object, s.at, s.radius)?, albedo: s.albedo };
        let (before, estimate_orders) = match view {
            Some(v) => v,
            None => {
                progress("digital view at the photo's size, and its bounce light");
                digital_view(core, scene, &s.config, s.lights, footprint, Some(cfg))?
            }
        };
        let clock = s.config.timings.as_ref();
        let coarse = if bounce.coarse_check {
            progress("the digital view with every discretization halved (the discretization check)");
            let _g = scoped(clock, "coarse_view");
            CoarseView::render(core, scene, &s.config, s.lights, footprint, cfg)?
        } else {
            None
        };
        progress("the object's visibility");
        let after_scope = scoped(clock, "after_view");
        let mut samples = s.config.clone();
        samples.width *= footprint;
        samples.height *= footprint;
        let mut r = timed(clock, "setup", || {
            InsertRenderer::new(core.clone(), scene.clone(), samples, object.clone(), s.lights)
        })?;
        let mut p = FrameParams { lights: s.lights, ..FrameParams::from_scene(scene, s.lights) };
        // Under a shaped sky, as in `digital_view`: c before and after under green's shape,
        // red's and blue's differences to it as sky columns of the composite (the hemisphere
        // maps are cached: each channel costs one visibility pass).
        let shaped = scene.sky != SkyModel::Uniform;
        if shaped {
            p.sky_channel = ShapeChannel::Rgb(1);
        }
        timed(clock, "render", || r.render_insert(&p, Vec3::ZERO))?;
        let after_samples = timed(clock, "read", || r.read_insert().expect("renderer has an object"));
        let channel_sky = if shaped {
            let n = after_samples.sky_visibility_before.len();
            let zero = || TermImage { sky: vec![[0.0; 3]; n], sun: vec![[0.0; 3]; n] };
            let (mut before_d, mut after_d) = (zero(), zero());
            for k in [0usize, 2] {
                p.sky_channel = ShapeChannel::Rgb(k as u8);
                timed(clock, "render", || r.render_insert(&p, Vec3::ZERO))?;
                let a = timed(clock, "read", || r.read_insert().expect("renderer has an object"));
                for j in 0..n {
                    before_d.sky[j][k] = a.sky_visibility_before[j] - after_samples.sky_visibility_before[j];
                    after_d.sky[j][k] = a.sky_visibility_after[j] - after_samples.sky_visibility_after[j];
                }
            }
            Some((before_d, after_d))
        } else {
            None
        };
        drop(r);
        let after =
            timed(clock, "average", || box_insert(&after_samples, width as usize, height as usize, footprint as usize));
        if !after.is_object.iter().any(|&b| b) {
            bail!(
                "the object at {} (radius {}) covers none of the photo's {width}x{height} pixels: nothing to insert \
                 (--at and --radius place it; the scene's camera must be the photo's)",
                s.at,
                s.radius
            );
        }
        // The composite's bounce light (none for `--bounces 0`, which only checks the fit).
        let (before_orders, after_orders) = if bounce.bounces == Bounces::Fixed(0) {
            (vec![], vec![])
        } else {
            progress("bounce light of the after view, without and with the object");
            timed(clock, "bounce", || {
                after_view_bounces(core, scene, &object, &after_samples, cfg, s.config.transients.as_ref())
            })?
        };
        drop(after_scope);
        let (mut before_orders, mut after_orders) = (before_orders, after_orders);
        if let Some((bd, ad)) = &channel_sky {
            for (orders, d) in [(&mut before_orders, bd), (&mut after_orders, ad)] {
                for o in orders.iter_mut() {
                    for (s, dk) in o.sky.iter_mut().zip(&d.sky) {
                        (0..3).for_each(|k| s[k] += dk[k]);
                    }
                }
            }
        }
        let bounce = TwinBounce {
            bounces: bounce.bounces,
            estimate_orders,
            before: before_orders,
            after: after_orders,
            channel_sky,
        };
        Ok(PhotoTwin {
            before,
            footprint,
            after,
            after_samples,
            settings: s,
            sun_direction: scene.sun_direction,
            bounce,
            coarse,
            sky_model: scene.sky,
            sky: SkyChoiceReport::fixed(SkyArg::Scene, scene.sky),
            sun_search: None,
            pose: None,
            pose_check: None,
            material_names: super::materials::material_names(scene),
        })
    }

    /// The estimate from `photo` (its usable foreground pixels only) with the twin's bounce
    /// light as `--bounces` asked (`fit_bounces`).
    pub fn estimate(&self, photo: &Photo, opts: &EstimateOptions) -> Result<BounceFit> {
        self.estimate_gained(photo, opts, None)
    }

    /// `estimate`, the digital views' albedo scaled by the materials' `gains` when given
    /// (`photo::materials`).
    pub(super) fn estimate_gained(
        &self,
        photo: &Photo,
        opts: &EstimateOptions,
        gains: Option<&sunsky_model::materials::GainFit>,
    ) -> Result<BounceFit> {
        let (w, h) = (self.settings.config.width, self.settings.config.height);
        if (photo.width, photo.height) != (w, h) {
            bail!("the photo is {}x{}, the twin was rendered at {w}x{h}", photo.width, photo.height);
        }
        let radiance = photo.estimate_radiance();
        let mut opts = opts.clone();
        opts.clip_level = photo.clip_level;
        // The gains scale the views' albedo only (`materials::gained_albedo`): no copy of the
        // views themselves.
        let gained = |c: &sunsky_io::capture::Capture| {
            gains.and_then(|g| super::materials::gained_albedo(&c.albedo, &c.material, g))
        };
        let albedo = gained(&self.before);
        let coarse_albedo = self.coarse.as_ref().and_then(|c| gained(&c.capture));
        let own = self.before.estimate_input();
        let input = sunsky_model::estimator::EstimateInput {
            radiance: &radiance,
            albedo: albedo.as_deref().unwrap_or(own.albedo),
            ..own
        };
        let clock = self.settings.config.timings.as_ref();
        let mut fit =
            timed(clock, "fit", || fit_bounces(&input, &self.bounce.estimate_orders, self.bounce.bounces, &opts))?;
        if let Some(coarse) = &self.coarse {
            timed(clock, "checks", || coarse.check(&mut fit, &radiance, coarse_albedo.as_deref(), &opts))?;
        }
        if let Some(found) = &self.sun_search {
            found.flag(&mut fit.estimate);
        }
        if let Some(pose) = &self.pose {
            pose.flag(&mut fit.estimate);
        }
        Ok(fit)
    }
}

/// The after view at `w` x `h` from its `k` x `k` samples per pixel: `is_object` where any
/// sample shows the object; albedo, position, visibilities averaged; the normal the sum's
/// direction (zero where no sample is foreground).
fn box_insert(a: &InsertCapture, w: usize, h: usize, k: usize) -> InsertCapture {
    if k == 1 {
        return a.clone();
    }
    let at = |x: usize, y: usize, dx: usize, dy: usize| (y * k + dy) * w * k + x * k + dx;
    let inv = 1.0 / (k * k) as f32;
    let n = w * h;
    let mut out = InsertCapture {
        albedo: vec![[0.0; 3]; n],
        normal: vec![[0.0; 3]; n],
        position: vec![[0.0; 3]; n],
        is_object: vec![false; n],
        sun_shadow_before: vec![0.0; n],
        sun_shadow_after: vec![0.0; n],
        sky_visibility_before: vec![0.0; n],
        sky_visibility_after: vec![0.0; n],
        sky_fraction_before: vec![0.0; n],
        sky_fraction_after: vec![0.0; n],
    };
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let mut nrm = Vec3::ZERO;
            for dy in 0..k {
                for dx in 0..k {
                    let j = at(x, y, dx, dy);
                    out.is_object[i] |= a.is_object[j];
                    nrm += Vec3::from(a.normal[j]);
                    for c in 0..3 {
                        out.albedo[i][c] += a.albedo[j][c] * inv;
                        out.position[i][c] += a.position[j][c] * inv;
                    }
                    out.sun_shadow_before[i] += a.sun_shadow_before[j] * inv;
                    out.sun_shadow_after[i] += a.sun_shadow_after[j] * inv;
                    out.sky_visibility_before[i] += a.sky_visibility_before[j] * inv;
                    out.sky_visibility_after[i] += a.sky_visibility_after[j] * inv;
                    out.sky_fraction_before[i] += a.sky_fraction_before[j] * inv;
                    out.sky_fraction_after[i] += a.sky_fraction_after[j] * inv;
                }
            }
            out.normal[i] = nrm.try_normalize().map_or([0.0; 3], Into::into);
        }
    }
    out
}

/// The bounce light of every order at the after view's pixels, without and with the object:
/// the same scene maps both times (one footprint, the scene's with the object, so the two
/// differ only where the object changes something), the object in maps of its own
/// (`BounceRenderer`).
fn after_view_bounces(
    core: &Arc<VulkanCore>,
    scene: &Scene,
    object: &InsertObject,
    after: &InsertCapture,
    cfg: BounceConfig,
    transients: Option<&sunsky_gpu::pool::TransientPool>,
) -> Result<(Vec<TermImage>, Vec<TermImage>)> {
    let mut with_object = scene.clone();
    with_object.push_mesh("inserted object", object.mesh.clone(), object.albedo, None);
    let (centre, radius) = with_object.bounding_sphere();
    let points: Vec<([f32; 3], [f32; 3])> = after.position.iter().copied().zip(after.normal.iter().copied()).collect();
    let orders = |object: Option<&InsertObject>| -> Result<Vec<TermImage>> {
        let mut r = BounceRenderer::new_in(core.clone(), scene.clone(), cfg, points.len(), object, transients)?;
        r.set_bounds(centre, radius * 1.02)?;
        Ok(r.gather_orders(scene.sun_direction, &points)?.iter().map(|l| TermImage::of(l)).collect())
    };
    Ok((orders(None)?, orders(Some(object))?))
}
