//! One photo-mode request for every front end: the command line (`estimate --photo`, `insert
//! --photo`) and the C ABI (`sunsky_photo_estimate`, `sunsky_photo_composite`) fill a
//! [`PhotoRequest`] and call [`PhotoRequest::estimate`] or [`PhotoRequest::insert`]. The steps,
//! in order: the sun from the photo's shadows (`sun_search`, when asked), the sky's shape
//! (`sky_choice`: fixed, or fitted under each candidate), the digital view at the photo's size
//! with its bounce light (`digital_view`), the discretization check (`coarse`), the fit with
//! the bounce light asked for (`fit`); an insertion then renders the after view and
//! composites (`twin`, `composite`).

use super::coarse::CoarseView;
use super::digital_view::digital_view;
use super::fit::{fit_bounces, BounceChoiceReport};
use super::options::{BounceSettings, Footprint};
use super::placement::{Placed, Placement};
use super::result::PhotoInsertResult;
use super::sky_choice::{check_scene_sky, choose_sky, SkyArg, SkyChoiceReport};
use super::twin::PhotoTwin;
use crate::bake::{BakeCache, BakeEvent};
use crate::insert::{InsertSettings, ObjectKind};
use crate::renderer::{RenderConfig, SunVisibility};
use crate::sun_search::{SunSearchMode, SunSearchResult};
use crate::timings::{scoped, timed, PhaseClock, Timings};
use anyhow::{anyhow, Result};
use glam::Vec3;
use std::sync::Arc;
use sunsky_gpu::pool::TransientPool;
use sunsky_gpu::vk::VulkanCore;
use sunsky_io::capture::Capture;
use sunsky_io::photo::Photo;
use sunsky_io::scene::Scene;
use sunsky_io::settings::{self, SettingError};
use sunsky_model::estimator::{Estimate, EstimateOptions};
use sunsky_model::sky::SkyModel;

/// What photo mode is asked to do, whatever asks (module docs).
#[derive(Clone, Debug)]
pub struct PhotoRequest {
    /// The digital view's render settings (shadow-map resolution, batch, pool budget); its
    /// width and height are replaced by the photo's.
    pub config: RenderConfig,
    /// Hemisphere lights of the digital view.
    pub lights: u32,
    /// Samples per side of a photo pixel in the digital view.
    pub footprint: Footprint,
    /// Bounce light off the twin in the model (and in a composite), and the discretization check.
    pub bounce: BounceSettings,
    /// The sky's shape in the model.
    pub sky: SkyArg,
    /// Find the sun from the photo's shadows first (None: the scene's sun).
    pub sun_search: Option<SunSearchMode>,
    /// How the light is fitted (the photo gives the clip level).
    pub estimate: EstimateOptions,
    /// The twin-bake cache (`bake`: a folder, or memory only; None: every digital view
    /// rendered). Requests that share one share its memory too.
    pub cache: Option<BakeCache>,
    /// How the photo's codes become radiance (`--response`: the sRGB curve, linear, a file's
    /// curve, or fitted).
    pub response: super::response::ResponseArg,
    /// Fit a colour gain per material and channel with the light (`--material-gains`,
    /// `photo::materials`).
    pub material_gains: bool,
    /// Gains several photos of the twin share (`--share-materials`): made as
    /// `material_gains`' are, but given, not fitted.
    pub shared_gains: Option<super::materials::SharedGains>,
    /// Correct the twin's camera to the photo's first (`--pose-search`, `photo::pose`).
    pub pose_search: bool,
    /// `--calibrate auto`: the calibrations it may choose besides those asked for above
    /// (`photo::calibrate`); None: only those asked for (`--calibrate none`).
    pub calibrate: Option<super::calibrate::AutoCalibrate>,
    /// Keep a fitted curve's samples (`ResponseReport::fitted`) for a curve shared with other
    /// photos (`--share-response`'s first pass: `estimate` only; an insertion shares with
    /// none). Dropped otherwise: 3 a pixel, about 1.2 GB at 12 MP.
    pub keep_response_samples: bool,
}

impl Default for PhotoRequest {
    /// 256 hemisphere lights and 1024-texel shadow maps, the sun visibility by shadow rays,
    /// the footprint, bounces and sky chosen from the data (`auto`, `auto`, the scene file's
    /// sky), the scene's sun, a robust fit.
    fn default() -> Self {
        PhotoRequest {
            config: RenderConfig {
                shadow_res: 1024,
                ref_shadow_res: 1024,
                batch_layers: 32,
                sun_visibility: SunVisibility::Rays,
                ..Default::default()
            },
            lights: 256,
            footprint: Footprint::Auto,
            bounce: BounceSettings::default(),
            sky: SkyArg::Scene,
            sun_search: None,
            estimate: EstimateOptions::default(),
            cache: None,
            response: Default::default(),
            material_gains: false,
            shared_gains: None,
            pose_search: false,
            calibrate: None,
            keep_response_samples: false,
        }
    }
}

/// The object a photo insertion adds: its mesh, where, how large, its linear albedo.
#[derive(Clone, Debug)]
pub struct PhotoObject {
    pub kind: ObjectKind,
    pub at: Vec3,
    pub radius: f32,
    pub albedo: [f32; 3],
}

/// What `PhotoRequest::estimate` found.
pub struct PhotoEstimate {
    pub estimate: Estimate,
    /// Bounces of light off the twin in the estimate's model (0: none).
    pub bounces: usize,
    /// For `--bounces auto` and `0`: the candidates compared.
    pub bounce_choice: Option<BounceChoiceReport>,
    /// The sky's shape in the model, and why.
    pub sky: SkyChoiceReport,
    /// What the sun search found, when asked (the estimate used its direction if determined).
    pub sun_search: Option<SunSearchResult>,
    /// Samples per side of a photo pixel in the digital view.
    pub footprint: u32,
    /// The discretization check's view: its lights and shadow-map resolution (None: off, or
    /// nothing to halve).
    pub coarse: Option<(u32, u32)>,
    /// The scene as the estimate took it: the sun found, the sky chosen.
    pub scene: Scene,
    /// The digital view at the photo's size, the photo's radiance as its camera view.
    pub capture: Capture,
    /// Where the time went (`crate::timings`), phase by phase.
    pub timings: Timings,
    /// What the twin-bake cache did (empty without one).
    pub cache: Vec<BakeEvent>,
    /// The curve the photo was read through when not sRGB (`--response`), and when fitted
    /// the light before.
    pub response: Option<super::response::ResponseReport>,
    /// The materials' gains (`--material-gains`), and the light before them.
    pub materials: Option<super::materials::MaterialsReport>,
    /// What the pose search found (`--pose-search`); `scene.camera` is the camera it chose.
    pub pose: Option<super::pose::PoseSearchResult>,
    /// What `--calibrate auto` compared and chose.
    pub calibration: Option<super::calibrate::CalibrationReport>,
}

impl PhotoRequest {
    /// The render settings for `photo` (its size), checked with this request's other settings;
    /// errors name the field (`SettingError`), the caller says it its own way.
    pub fn config_for(&self, photo: &Photo) -> Result<RenderConfig, SettingError> {
        let mut config = self.config.clone();
        config.width = photo.width;
        config.height = photo.height;
        config.transients = None;
        super::response::check(&self.response, photo)?;
        config.check().map_err(|e| match e.field {
            // A photo sets the view's size: no --width / --height names it.
            "width" | "height" => SettingError::new("photo", format!("{}: downscale the photo", e.message)),
            _ => e,
        })?;
        // The digital view is K x K samples a photo pixel: it must fit the formats' sides too.
        let k = self.footprint.resolve(photo.width, photo.height);
        let side = photo.width.max(photo.height) as u64;
        if side * k as u64 > crate::renderer::MAX_VIEW_SIDE as u64 {
            let most = (crate::renderer::MAX_VIEW_SIDE as u64 / side).max(1);
            return Err(SettingError::new(
                "footprint",
                format!(
                    "{k}: the digital view would be {}x{} ({k} x {k} samples a pixel of the {}x{} photo), beyond \
                     {} a side; use --footprint {most} or less (or auto)",
                    photo.width as u64 * k as u64,
                    photo.height as u64 * k as u64,
                    photo.width,
                    photo.height,
                    crate::renderer::MAX_VIEW_SIDE
                ),
            ));
        }
        settings::lights("lights", self.lights)?;
        self.bounce.config().check()?;
        Ok(config)
    }

    /// `config_for`, as an error that names the photo's size, with one transient pool for
    /// every renderer of this request (`sunsky_gpu::pool::TransientPool`: the sky's candidates, the sun
    /// search, the coarse check and the after view make pools of the same descriptions).
    fn config_checked(&self, core: &Arc<VulkanCore>, photo: &Photo) -> Result<RenderConfig> {
        let mut config = self
            .config_for(photo)
            .map_err(|e| anyhow!("{} (the photo is {}x{})", e.for_flag(), photo.width, photo.height))?;
        config.transients = Some(TransientPool::new(core.clone()));
        config.timings = Some(PhaseClock::new());
        config.bakes = self.cache.clone();
        Ok(config)
    }

    /// What placing the twin takes of this request (`placement`: the pose, then the sun).
    fn placement(&self) -> Placement<'_> {
        Placement {
            pose_search: self.pose_search,
            check_pose: self.calibrate.is_some_and(|a| a.pose),
            sun_search: self.sun_search,
            lights: self.lights,
            bounce: self.bounce,
            estimate: &self.estimate,
        }
    }

    /// The calibrations `--calibrate auto` may choose among the response and the materials,
    /// and those asked for by their flags (`photo::calibrate`).
    fn asked(&self) -> super::calibrate::Asked {
        use sunsky_model::calibration::Candidate;
        let auto = self.calibrate;
        super::calibrate::Asked {
            forced: Candidate {
                response: self.response == super::response::ResponseArg::Auto,
                materials: self.material_gains || self.shared_gains.is_some(),
            },
            allowed: Candidate {
                // A curve a flag fixes (linear, a file) is no candidate; sRGB is the default.
                response: auto.is_some_and(|a| a.response) && self.response == super::response::ResponseArg::Srgb,
                materials: auto.is_some_and(|a| a.materials),
            },
        }
    }

    /// `--calibrate auto`'s choice of the response and the materials for `photo` (as read)
    /// over `input` (None without `auto`, or where neither is a candidate), and whether each is
    /// then made.
    #[allow(clippy::too_many_arguments)]
    fn choose_calibrations(
        &self,
        photo: &Photo,
        input: &sunsky_model::estimator::EstimateInput<'_>,
        labels: &[u16],
        orders: &[sunsky_model::model::TermImage],
        pose_check: Option<super::pose::PoseCheck>,
        pose_on: bool,
        opts: &EstimateOptions,
        clock: Option<&PhaseClock>,
    ) -> Result<(bool, bool, Option<super::calibrate::CalibrationReport>)> {
        let asked = self.asked();
        let (mut response, mut materials) = (asked.forced.response, asked.forced.materials);
        if self.calibrate.is_none() {
            return Ok((response, materials, None));
        }
        let choice = if asked.allowed.response || asked.allowed.materials {
            let c = timed(clock, "calibrate", || super::calibrate::choose(photo, input, labels, orders, &asked, opts))?;
            response |= c.chosen.response;
            materials |= c.chosen.materials;
            Some(c)
        } else {
            None
        };
        let chosen = [(response, "response"), (materials, "materials"), (pose_on, "pose")]
            .into_iter()
            .filter_map(|(on, name)| on.then_some(name))
            .collect();
        Ok((
            response,
            materials,
            Some(super::calibrate::CalibrationReport { mode: "auto", chosen, choice, pose: pose_check }),
        ))
    }

    /// The sky's shape and the digital view under it (with its bounce orders): fixed, or chosen
    /// by fitting the photo under each candidate.
    fn view_and_sky(
        &self,
        core: &Arc<VulkanCore>,
        scene: &mut Scene,
        config: &RenderConfig,
        footprint: u32,
        photo: &Photo,
        progress: &mut dyn FnMut(&str),
    ) -> Result<(Capture, Vec<sunsky_model::model::TermImage>, SkyChoiceReport)> {
        let cfg = self.bounce.config();
        match self.sky.fixed(scene) {
            Some(model) => {
                scene.sky = model;
                progress("digital view at the photo's size, and its bounce light");
                let (c, o) = digital_view(core, scene, config, self.lights, footprint, Some(cfg))?;
                let mut report = SkyChoiceReport::fixed(self.sky, model);
                if self.sky == SkyArg::Scene && model != SkyModel::Uniform {
                    progress("the uniform sky's digital view (is the scene file's sky the photo's?)");
                    let radiance = photo.estimate_radiance();
                    report = check_scene_sky(
                        core,
                        scene,
                        config,
                        self.lights,
                        footprint,
                        &c,
                        &radiance,
                        photo.clip_level,
                        &self.estimate,
                        report,
                    )?;
                }
                Ok((c, o, report))
            }
            None => {
                let radiance = photo.estimate_radiance();
                let chosen = choose_sky(
                    core,
                    scene,
                    config,
                    self.lights,
                    footprint,
                    self.bounce,
                    &radiance,
                    photo.clip_level,
                    &self.estimate,
                    progress,
                )?;
                scene.sky = chosen.model;
                Ok((chosen.view, chosen.orders, chosen.report))
            }
        }
    }

    /// The light of `photo`, a photograph of `scene`'s twin registered to its camera (module
    /// docs: the sun search, the sky, the digital view, the check, the fit).
    pub fn estimate(
        &self,
        core: &Arc<VulkanCore>,
        scene: &Scene,
        photo: &Photo,
        progress: &mut dyn FnMut(&str),
    ) -> Result<PhotoEstimate> {
        // A curve fixed by --response (linear, a file) reads the photo before anything else.
        let (fixed, mut response) = super::response::read_fixed(&self.response, photo);
        let (given, photo) = (photo, fixed.as_ref().unwrap_or(photo));
        let twin = scene;
        // Each error passes `pool_advice` (one place for every `?` below).
        let mut run = || -> Result<PhotoEstimate> {
            let config = self.config_checked(core, photo)?;
            let footprint = self.footprint.resolve(photo.width, photo.height);
            let mut scene = scene.clone();
            let events_from = self.cache.as_ref().map_or(0, |b| b.events().len());
            let clock = config.timings.as_ref();
            let Placed { pose, pose_check, sun_search } =
                self.placement().place(core, &mut scene, &config, footprint, photo, progress)?;
            let (mut capture, orders, sky) = {
                let _g = scoped(clock, "digital_view");
                self.view_and_sky(core, &mut scene, &config, footprint, photo, progress)?
            };
            let cfg = self.bounce.config();
            let mut coarse = if self.bounce.coarse_check {
                progress("the digital view with every discretization halved (the discretization check)");
                let _g = scoped(clock, "coarse_view");
                CoarseView::render(core, &scene, &config, self.lights, footprint, cfg)?
            } else {
                None
            };
            capture.radiance = photo.estimate_radiance();
            capture.meta.truth = None;
            let opts = EstimateOptions { clip_level: photo.clip_level, ..self.estimate.clone() };
            progress("estimate from the photo");
            let mut fit =
                timed(clock, "fit", || fit_bounces(&capture.estimate_input(), &orders, self.bounce.bounces, &opts))?;
            let (use_response, use_materials, calibration) = self.choose_calibrations(
                photo,
                &capture.estimate_input(),
                &capture.material,
                &orders,
                pose_check,
                pose.as_ref().is_some_and(|p| p.determined),
                &opts,
                clock,
            )?;
            if use_response {
                // The curve fitted with the fit's bounces, then the light on the photo read
                // through it, until the two agree on the bounces (`photo::response::calibrate`).
                progress("the camera's response, fitted with the light");
                let srgb_input = capture.estimate_input();
                let mut refit = |read: &Photo| {
                    let radiance = read.estimate_radiance();
                    let input = sunsky_model::estimator::EstimateInput { radiance: &radiance, ..srgb_input };
                    // Timed as the response's: the refits are the calibration's cost.
                    fit_bounces(&input, &orders, self.bounce.bounces, &opts)
                };
                let (read, mut report, refit) = timed(clock, "response", || {
                    super::response::calibrate(photo, &srgb_input, &orders, &fit, &opts, &mut refit)
                })?;
                if !self.keep_response_samples {
                    report.fitted = Vec::new();
                }
                capture.radiance = read.estimate_radiance();
                fit = refit;
                response = Some(report);
                if let Some(first) = &sun_search {
                    // The sun was searched on the photo read through sRGB, before its curve was
                    // known: searched again through the curve, it must land where it did. On
                    // statue's path-traced photo through an S-curve the first search moved
                    // the sun 7.4 degrees from the truth (+-0.7) and the light was 11.8 % off
                    // with `ok`; through the fitted curve it stayed at the truth. Where it
                    // moves, the whole estimate is made again at the sun it moved to.
                    let mut again = scene.clone();
                    let second = timed(clock, "sun_search", || {
                        self.placement().find_sun(core, &mut again, &config, footprint, &read, progress)
                    })?;
                    if let Some(second) = second {
                        if let Some(moved) = super::sun_choice::disagreement(first, &second) {
                            return self.at_sun(core, twin, given, second, moved, progress);
                        }
                    }
                }
            }
            let mut materials = None;
            if use_materials {
                progress("the materials' colours, fitted with the light");
                // The gains fitted with the bounces the light on them chooses (`calibrate`).
                let (names, given) = (super::materials::material_names(&scene), self.shared_gains.as_ref());
                let (input, labels, before) = (capture.estimate_input(), &capture.material, &fit.estimate);
                let (report, refit) = super::materials::calibrate(
                    fit.bounces,
                    given.map(|g| g.report.bounces),
                    &mut |b| {
                        let gains = || super::materials::fit(given, &input, labels, &orders, b, before, &names, &opts);
                        timed(clock, "materials", gains)
                    },
                    &mut |g| {
                        let light =
                            || super::materials::fit_gained(&input, labels, &orders, self.bounce.bounces, g, &opts);
                        timed(clock, "fit", light)
                    },
                )?;
                super::materials::apply(&mut capture, &report.fit);
                if let Some(c) = coarse.as_mut() {
                    super::materials::apply(&mut c.capture, &report.fit);
                }
                fit = refit;
                report.flag(&mut fit.estimate);
                materials = Some(report);
            }
            if let Some(r) = &response {
                r.widen(&mut fit.estimate, &opts);
            }
            if let Some(coarse) = &coarse {
                timed(clock, "checks", || coarse.check(&mut fit, &capture.radiance, None, &opts))?;
            }
            if let Some(found) = &sun_search {
                found.flag(&mut fit.estimate);
            }
            if let Some(p) = &pose {
                p.flag(&mut fit.estimate);
            }
            sky.flag(&mut fit.estimate);
            if self.response == super::response::ResponseArg::Srgb && !use_response {
                let doubt = super::response::srgb_doubt(photo, &capture.estimate_input(), &orders, fit.bounces, &opts);
                super::response::flag(&mut fit.estimate, doubt);
            }
            Ok(PhotoEstimate {
                estimate: fit.estimate,
                bounces: fit.bounces,
                bounce_choice: fit.choice,
                sky,
                sun_search,
                footprint,
                coarse: coarse.map(|c| (c.lights, c.shadow_res)),
                scene,
                capture,
                timings: clock.map(|c| c.timings()).unwrap_or_default(),
                cache: config.bakes.as_ref().map(|b| b.events_since(events_from)).unwrap_or_default(),
                response: response.take(),
                materials,
                pose,
                calibration,
            })
        };
        run().map_err(|e| self.pool_advice(e, photo))
    }

    /// The estimate of `photo` made again with `scene`'s sun at the one `second` found through
    /// the photo's fitted curve, where the first search (through sRGB) put it `moved` away: the
    /// whole estimate, its curve fitted again at that sun (one round: not searched a third
    /// time), with the search that placed it and how far it moved (`response.sun_searched_again`).
    fn at_sun(
        &self,
        core: &Arc<VulkanCore>,
        scene: &Scene,
        photo: &Photo,
        second: SunSearchResult,
        moved: super::sun_choice::SunMoved,
        progress: &mut dyn FnMut(&str),
    ) -> Result<PhotoEstimate> {
        progress("the estimate again, at the sun found through the fitted response");
        let mut at = scene.clone();
        at.sun_direction = Vec3::from(second.direction);
        // The curve is fitted again there whatever `--calibrate auto` would choose: the sun was
        // found through one.
        let again = PhotoRequest { sun_search: None, response: super::response::ResponseArg::Auto, ..self.clone() };
        let mut found = again.estimate(core, &at, photo, progress)?;
        second.flag(&mut found.estimate);
        if let Some(r) = found.response.as_mut() {
            r.sun_searched_again = Some(moved);
        }
        found.sun_search = Some(second);
        Ok(found)
    }

    /// Fills the twin-bake cache (`self.cache`) for photos of `width` x `height` of `scene`'s
    /// twin ahead of time (`sunsky bake`): what `estimate` renders for any photo of that size
    /// with these settings, as `estimate` renders it (a black photo stands in, so the keys are
    /// the same by construction: its fit is thrown away). Under `--sky auto` every candidate's
    /// view is baked, and the discretization check's for the uniform sky. Returns what the
    /// cache did and the time each phase took.
    pub fn bake(
        &self,
        core: &Arc<VulkanCore>,
        scene: &Scene,
        width: u32,
        height: u32,
        progress: &mut dyn FnMut(&str),
    ) -> Result<(Vec<BakeEvent>, Timings)> {
        if self.cache.is_none() {
            return Err(anyhow!("a bake needs a cache to fill (--cache DIR, or the default; not --no-cache)"));
        }
        let n = width as usize * height as usize;
        let stand_in = Photo::linear(width, height, vec![[0.0; 3]; n]);
        // `--calibrate auto`'s pose test renders the pose search's first view: baked too (on the
        // black stand-in the test finds nothing to align and keeps the camera).
        let request = PhotoRequest { sun_search: None, pose_search: false, ..self.clone() };
        let done = request.estimate(core, scene, &stand_in, progress)?;
        Ok((done.cache, done.timings))
    }

    /// A pool budget missed in photo mode names what sizes it here: the photo (and
    /// --footprint) for view-sized resources, --shadow-res for shadow maps; the pool's own
    /// advice names --width / --height, which photo mode does not have.
    fn pool_advice(&self, e: anyhow::Error, photo: &Photo) -> anyhow::Error {
        use sunsky_gpu::pool::PoolError;
        let pool = e.chain().find_map(|c| match c.downcast_ref::<crate::renderer::RenderError>() {
            Some(crate::renderer::RenderError::Pool(p)) => Some(p),
            _ => c.downcast_ref::<PoolError>(),
        });
        let Some(PoolError::OverBudget { name, bytes, used, budget, sizing }) = pool else { return e };
        let k = self.footprint.resolve(photo.width, photo.height);
        let advice = if *sizing != sunsky_gpu::pool::Sizing::ShadowMaps {
            let footprint = if k > 1 { ", or lower --footprint" } else { "" };
            format!(
                "the photo ({}x{}, {k}x{k} samples a pixel in the digital view) sizes the views: downscale it{footprint}",
                photo.width, photo.height
            )
        } else {
            "lower --shadow-res (shadow maps)".to_string()
        };
        let mib = |b: u64| b as f64 / (1u64 << 20) as f64;
        anyhow!(
            "'{name}' ({:.1} MiB) would exceed the image pool's budget of {:.1} MiB ({:.1} MiB in use; 3/4 of the device's largest memory heap): {advice}",
            mib(*bytes),
            mib(*budget),
            mib(*used)
        )
    }

    /// `object` inserted into `photo` (module docs), scored against `truth` (a photo with the
    /// object really there) when given.
    pub fn insert(
        &self,
        core: &Arc<VulkanCore>,
        scene: &Scene,
        object: &PhotoObject,
        photo: &Photo,
        truth: Option<&Photo>,
        progress: &mut dyn FnMut(&str),
    ) -> Result<PhotoInsertResult> {
        // A curve fixed by --response (linear, a file) reads the photo for the sun and the sky
        // too, as in `estimate`, and the insertion takes it as read (a copy, not a second read).
        let fixed = super::response::read_fixed(&self.response, photo);
        let as_read = fixed.0.as_ref().unwrap_or(photo);
        // Each error passes `pool_advice` (one place for every `?` below).
        let mut run = || -> Result<PhotoInsertResult> {
            // Before any rendering (`PhotoTwin::insert` checks again, for callers that hold a twin).
            PhotoTwin::check_truth(photo, truth)?;
            let config = self.config_checked(core, photo)?;
            let settings = self.insert_settings(object, &config);
            settings.check().map_err(|e| anyhow!("{}", e.for_flag()))?;
            let footprint = self.footprint.resolve(photo.width, photo.height);
            let mut scene = scene.clone();
            let clock = config.timings.as_ref();
            let Placed { pose, pose_check, sun_search } =
                self.placement().place(core, &mut scene, &config, footprint, as_read, progress)?;
            let (view, orders, sky) = {
                let _g = scoped(clock, "digital_view");
                self.view_and_sky(core, &mut scene, &config, footprint, as_read, progress)?
            };
            let mut twin = PhotoTwin::render_with_view(
                core,
                &scene,
                &settings,
                photo.width,
                photo.height,
                footprint,
                self.bounce,
                Some((view, orders)),
                progress,
            )?;
            twin.sky = sky;
            twin.sun_search = sun_search;
            twin.pose = pose;
            twin.pose_check = pose_check;
            self.insert_read(&twin, photo, fixed.clone(), truth, progress)
        };
        run().map_err(|e| self.pool_advice(e, photo))
    }

    /// `photo` through `twin` (rendered for this request's settings and the photo's size): the
    /// photo read as `--response` asks, the estimate, the composite, the score against `truth`.
    /// What `insert` does once the twin is rendered; many photos of one twin call it each.
    pub fn insert_into(
        &self,
        twin: &PhotoTwin,
        photo: &Photo,
        truth: Option<&Photo>,
        progress: &mut dyn FnMut(&str),
    ) -> Result<PhotoInsertResult> {
        if self.pose_search {
            // A rendered twin has its camera: a correction of it needs `insert` (which renders
            // the twin at the camera found).
            return Err(anyhow!(
                "--pose-search: a twin rendered already cannot take another camera; insert each photo alone"
            ));
        }
        let fixed = super::response::read_fixed(&self.response, photo);
        self.insert_read(twin, photo, fixed, truth, progress)
    }

    /// `insert_into`, with `fixed` the photo as a fixed curve reads it (`response::read_fixed`).
    fn insert_read(
        &self,
        twin: &PhotoTwin,
        photo: &Photo,
        fixed: (Option<Photo>, Option<super::response::ResponseReport>),
        truth: Option<&Photo>,
        progress: &mut dyn FnMut(&str),
    ) -> Result<PhotoInsertResult> {
        super::response::check(&self.response, photo).map_err(|e| anyhow!("{}", e.for_flag()))?;
        let (use_response, use_materials, calibration) = {
            let as_read = fixed.0.as_ref().unwrap_or(photo);
            let radiance = as_read.estimate_radiance();
            let input = sunsky_model::estimator::EstimateInput { radiance: &radiance, ..twin.before.estimate_input() };
            let opts = EstimateOptions { clip_level: as_read.clip_level, ..self.estimate.clone() };
            self.choose_calibrations(
                as_read,
                &input,
                &twin.before.material,
                &twin.bounce.estimate_orders,
                twin.pose_check.clone(),
                twin.pose.as_ref().is_some_and(|p| p.determined),
                &opts,
                twin.settings.config.timings.as_ref(),
            )?
        };
        let (photo, truth, response) = self.read_for_twin(twin, photo, fixed, truth, use_response, progress)?;
        progress("estimate from the photo and composite");
        let opts = EstimateOptions { clip_level: photo.clip_level, ..self.estimate.clone() };
        let widen = |e: &mut Estimate| {
            if let Some(r) = &response {
                r.widen(e, &opts)
            }
        };
        let (materials, fit) = if use_materials {
            progress("the materials' colours, fitted with the light");
            let first = twin.estimate(&photo, &self.estimate)?;
            let radiance = photo.estimate_radiance();
            let input = sunsky_model::estimator::EstimateInput { radiance: &radiance, ..twin.before.estimate_input() };
            let (orders, names, labels) = (&twin.bounce.estimate_orders, &twin.material_names, &twin.before.material);
            let (given, clock) = (self.shared_gains.as_ref(), twin.settings.config.timings.as_ref());
            // The gains fitted with the bounces the light on them chooses (`calibrate`); the
            // insertion composites with that light (its fits timed as the twin's `fit`).
            let (report, fit) = super::materials::calibrate(
                first.bounces,
                given.map(|g| g.report.bounces),
                &mut |b| {
                    let gains =
                        || super::materials::fit(given, &input, labels, orders, b, &first.estimate, names, &opts);
                    timed(clock, "materials", gains)
                },
                &mut |g| twin.estimate_gained(&photo, &self.estimate, Some(g)),
            )?;
            (Some(report), Some(fit))
        } else {
            (None, None)
        };
        let widen = |e: &mut Estimate| {
            widen(e);
            if let Some(m) = &materials {
                m.flag(e);
            }
        };
        let mut res = twin.insert_with(&photo, truth.as_ref(), &widen, fit)?;
        res.metrics.response = response;
        res.metrics.materials = materials;
        res.metrics.calibration = calibration;
        Ok(res)
    }

    /// The photo and the truth as `--response` reads them for an insertion into `twin`: as
    /// they are (sRGB), through a fixed curve, or (`fit_response`: `--response auto`, or
    /// chosen) through the one fitted to the photo with the twin's digital view (the truth
    /// through the photo's curve: one camera).
    fn read_for_twin(
        &self,
        twin: &PhotoTwin,
        photo: &Photo,
        fixed: (Option<Photo>, Option<super::response::ResponseReport>),
        truth: Option<&Photo>,
        fit_response: bool,
        progress: &mut dyn FnMut(&str),
    ) -> Result<(Photo, Option<Photo>, Option<super::response::ResponseReport>)> {
        let (read, report) = if fit_response {
            progress("the camera's response, fitted with the light");
            let first = twin.estimate(photo, &self.estimate)?;
            let radiance = photo.estimate_radiance();
            let input = sunsky_model::estimator::EstimateInput { radiance: &radiance, ..twin.before.estimate_input() };
            let opts = EstimateOptions { clip_level: photo.clip_level, ..self.estimate.clone() };
            let orders = &twin.bounce.estimate_orders;
            let mut refit = |read: &Photo| twin.estimate(read, &self.estimate);
            let (read, mut report, _) = timed(twin.settings.config.timings.as_ref(), "response", || {
                super::response::calibrate(photo, &input, orders, &first, &opts, &mut refit)
            })?;
            // An insertion shares its curve with no other photo.
            report.fitted = Vec::new();
            (Some(read), Some(report))
        } else {
            fixed
        };
        let Some(read) = read else { return Ok((photo.clone(), truth.cloned(), None)) };
        let curve = read.curve.clone().expect("read through a curve");
        let truth = truth.map(|t| t.read_through(&curve).unwrap_or_else(|| t.clone()));
        Ok((read, truth, report))
    }

    /// The insertion's settings: this request's, the object's, the photo's size.
    pub fn insert_settings(&self, object: &PhotoObject, config: &RenderConfig) -> InsertSettings {
        InsertSettings {
            config: config.clone(),
            lights: self.lights,
            // No camera view is rendered in photo mode: the photo is one.
            ref_lights: self.lights,
            object: object.kind.clone(),
            at: object.at,
            radius: object.radius,
            albedo: object.albedo,
            estimate: self.estimate.clone(),
        }
    }
}
