//! The two views of a capture: the digital view (what the twin knows: albedo, normal, position
//! and depth, sun shadow `s`, sky visibility `c` from N hemisphere lights) and the camera view
//! (the radiance a camera sees, rendered at an independent reference fidelity: `s_ref`, `c_ref`
//! from M lights). `Views` owns the G-buffer pass and the fullscreen passes, the targets of
//! both views, the sun map and the hemisphere shadow-map array they share, and the staging
//! buffers a capture is read back through.
//!
//! A frame is a sequence of submissions on the context's ring, each signalling the next
//! timeline value: (1) G-buffer, sun map, `s`; (2) one per batch of hemisphere lights: the
//! batch's maps into the array, its share added into `c`; (3) the reference sun map and
//! `s_ref`; (4) its batches into `c_ref`; (5) the camera view's radiance and the copies of the
//! captured textures into the staging buffers. The host waits only on timeline values.
//!
//! Maps of both fidelities share one sun map and one array, sized for the larger resolution; a
//! pass renders into the top-left `res x res` corner and samplers scale uv by `res / map_res`,
//! so pool bytes depend on resolution and batch size only, never on N.
//!
//! Drop (fields in declaration order): the sky candidates' pass (when made), the fullscreen
//! passes, then the G-buffer pass (each: pipelines, layouts, descriptor pools, set layouts,
//! samplers, modules). The targets are
//! handles into the context's pool, which drops after this.

use super::context::{ContextBuilder, RenderContext, SUN_INDEX};
use super::sky_candidates::{CandidateTargets, SkyCandidates};
use super::{FrameParams, FrameStats, RenderConfig, RenderError};
use sunsky_io::capture::{Capture, CaptureMeta, Fidelity};

use crate::timings::Laps;
use ash::vk;
use sunsky_gpu::formats::{Albedo, Normal, Position, Radiance, Rgba, SkyVisibility, SunShadow};
use sunsky_gpu::passes::digital_view::{DigitalViewPass, DigitalViewTargets};
use sunsky_gpu::passes::fullscreen::{FullscreenInputs, FullscreenPasses};
use sunsky_gpu::passes::shadow::BatchCost;
use sunsky_gpu::passes::sync::Use;
use sunsky_gpu::pool::{ImageDesc, ImageId, Staging, Target};
use sunsky_gpu::readback::{record_copy, record_host_read_barrier};
use sunsky_model::hemisphere::sky_weight;

/// Fullscreen descriptor-set slots: the digital view's `s`/`c`, the camera view's `s_ref`/`c_ref`.
pub(super) const DIGITAL: usize = 0;
pub(super) const REFERENCE: usize = 1;

/// The views' images and staging buffers (all in the context's pool).
#[derive(Clone, Copy, Debug)]
pub struct ViewTargets {
    pub albedo: Target<Albedo>,
    pub normal: Target<Normal>,
    pub position: Target<Position>,
    pub depth: ImageId,
    pub sun_shadow: Target<SunShadow>,
    pub sky_visibility: Target<SkyVisibility>,
    pub sun_shadow_ref: Target<SunShadow>,
    pub sky_visibility_ref: Target<SkyVisibility>,
    pub radiance: Target<Radiance>,
    pub sun_map: ImageId,
    pub hemisphere_maps: ImageId,
    pub staging_radiance: Staging<Radiance>,
    pub staging_albedo: Staging<Albedo>,
    pub staging_normal: Staging<Normal>,
    pub staging_position: Staging<Position>,
    pub staging_shadow: Staging<SunShadow>,
    pub staging_ambient: Staging<SkyVisibility>,
    /// Red's and blue's sky visibilities under a shaped sky (`ShapeChannel::GreenRedBlue`), made
    /// only when the config asks (`RenderConfig::three_channel_sky`).
    pub sky_red_blue: Option<SkyRedBlue>,
    /// The sky candidates' lanes (`RenderConfig::sky_candidates`), made only when asked.
    pub(super) candidates: Option<CandidateTargets>,
}

/// The targets and staging buffers of red's and blue's sky visibilities (`ViewTargets`).
#[derive(Clone, Copy, Debug)]
pub struct SkyRedBlue {
    pub red: Target<SkyVisibility>,
    pub blue: Target<SkyVisibility>,
    pub staging_red: Staging<SkyVisibility>,
    pub staging_blue: Staging<SkyVisibility>,
}

impl ViewTargets {
    pub(super) fn create(b: &mut ContextBuilder) -> Result<Self, RenderError> {
        let c = b.config().clone();
        let (w, h) = (c.width, c.height);
        let map_res = c.shadow_res.max(c.ref_shadow_res);
        let px = w as usize * h as usize;
        let none = vk::ImageUsageFlags::empty();
        let pool = &mut b.pool;
        let sky_red_blue = if c.three_channel_sky {
            Some(SkyRedBlue {
                red: pool.create_target("sky visibility under red's shape", w, h, none)?,
                blue: pool.create_target("sky visibility under blue's shape", w, h, none)?,
                staging_red: pool.create_staging("red's sky visibility readback", px)?,
                staging_blue: pool.create_staging("blue's sky visibility readback", px)?,
            })
        } else {
            None
        };
        let candidates = CandidateTargets::create(b)?;
        let pool = &mut b.pool;
        Ok(ViewTargets {
            albedo: pool.create_target("digital view albedo", w, h, none)?,
            normal: pool.create_target("digital view normal", w, h, none)?,
            position: pool.create_target("digital view position+depth", w, h, none)?,
            depth: pool.create_image("digital view depth buffer", ImageDesc::depth(w, h, 1))?,
            sun_shadow: pool.create_target("sun shadow s", w, h, none)?,
            // Cleared by a transfer when a frame renders no sky visibility.
            sky_visibility: pool.create_target("sky visibility c", w, h, vk::ImageUsageFlags::TRANSFER_DST)?,
            sun_shadow_ref: pool.create_target("camera view sun shadow", w, h, none)?,
            sky_visibility_ref: pool.create_target("camera view sky visibility", w, h, none)?,
            // Cleared by a transfer when a frame has no camera view.
            radiance: pool.create_target("camera view radiance", w, h, vk::ImageUsageFlags::TRANSFER_DST)?,
            sun_map: pool.create_image("sun shadow map", ImageDesc::depth(map_res, map_res, 1))?,
            hemisphere_maps: pool.create_image(
                "hemisphere shadow-map array",
                ImageDesc { per_layer_views: true, ..ImageDesc::depth(map_res, map_res, c.batch_layers) },
            )?,
            staging_radiance: pool.create_staging("radiance readback", px)?,
            staging_albedo: pool.create_staging("albedo readback", px)?,
            staging_normal: pool.create_staging("normal readback", px)?,
            staging_position: pool.create_staging("position readback", px)?,
            staging_shadow: pool.create_staging("sun shadow readback", px)?,
            staging_ambient: pool.create_staging("sky visibility readback", px)?,
            sky_red_blue,
            candidates,
        })
    }
}

pub struct Views {
    candidates: Option<SkyCandidates>,
    pub(super) fullscreen: FullscreenPasses,
    pub(super) digital_view: DigitalViewPass,
    pub(super) t: ViewTargets,
}

impl Views {
    pub(super) fn new(ctx: &RenderContext, t: ViewTargets) -> Result<Self, RenderError> {
        let pool = &ctx.pool;
        let digital_view = DigitalViewPass::new(ctx.core.clone(), pool, &ctx.gpu_scene)?;
        let inputs = |s: Target<SunShadow>, c: Target<SkyVisibility>| FullscreenInputs {
            albedo: pool.target(t.albedo),
            normal: pool.target(t.normal),
            position: pool.target(t.position),
            sun_map: pool.image(t.sun_map),
            hemisphere_maps: pool.image(t.hemisphere_maps),
            lights: pool.buffer(ctx.lights).buffer,
            sun_shadow: pool.target(s),
            sky_visibility: pool.target(c),
        };
        let fullscreen = FullscreenPasses::new(
            ctx.core.clone(),
            &[inputs(t.sun_shadow, t.sky_visibility), inputs(t.sun_shadow_ref, t.sky_visibility_ref)],
        )?;
        let candidates = match t.candidates {
            Some(c) => Some(SkyCandidates::new(ctx, c, &inputs(t.sun_shadow, t.sky_visibility))?),
            None => None,
        };
        Ok(Views { candidates, fullscreen, digital_view, t })
    }

    /// Side of the shared sun map and hemisphere array.
    pub(super) fn map_res(&self, ctx: &RenderContext) -> u32 {
        ctx.pool.image(self.t.sun_map).desc.width
    }

    /// Renders one frame; `progress(done, total)` is called as submissions are recorded.
    pub(super) fn render_frame(
        &self,
        ctx: &mut RenderContext,
        p: &FrameParams,
        progress: &mut dyn FnMut(u64, u64),
    ) -> Result<FrameStats, RenderError> {
        p.check()?;
        let red_blue =
            match (p.sky_channel, self.t.sky_red_blue) {
                (sunsky_model::sky::ShapeChannel::GreenRedBlue, None) => return Err(RenderError::Config(
                    "the three-channel sky visibility (ShapeChannel::GreenRedBlue) needs a renderer made with RenderConfig::three_channel_sky"
                        .into(),
                )),
                (sunsky_model::sky::ShapeChannel::GreenRedBlue, Some(rb)) => Some(rb),
                _ => None,
            };
        ctx.ring.wait_all()?;
        let sun = p.sun_direction.normalize();
        ctx.write_lights(sun, p.lights, p.ref_lights, p.sky, p.sky_channel, p.sky_sun.unwrap_or(sun));
        let candidates = self.candidates.as_ref().filter(|_| p.sky_visibility);
        if let Some(sc) = candidates {
            sc.write_weights(ctx, p.sky_sun.unwrap_or(sun), p.lights)?;
        }
        let mut stats = FrameStats::default();
        let batch = ctx.config.batch_layers;
        if !p.sky_visibility && red_blue.is_some() {
            return Err(RenderError::Config(
                "a frame without sky visibility (FrameParams::sky_visibility) has no red's and blue's either".into(),
            ));
        }
        let digital_batches = if p.sky_visibility { p.lights.div_ceil(batch) as u64 } else { 0 };
        let ref_batches = if p.camera_view { p.ref_lights.div_ceil(batch) as u64 } else { 0 };
        let total = 2 + digital_batches + ref_batches + if p.camera_view { 1 } else { 0 };
        let mut done = 0u64;
        let submissions_before = ctx.ring.submissions;
        let t = self.t;
        let (shadow_res, ref_shadow_res) = (ctx.config.shadow_res, ctx.config.ref_shadow_res);

        // (1) Digital view: G-buffer, sun map at shadow_res, s.
        let cb = ctx.ring.begin()?;
        let targets = DigitalViewTargets {
            albedo: ctx.pool.target(t.albedo),
            normal: ctx.pool.target(t.normal),
            position: ctx.pool.target(t.position),
            depth: ctx.pool.image(t.depth),
        };
        // The G-buffer's material textures were uploaded at set-up (not tracked).
        let (colour, depth) = (Use::ColourAttachment, Use::DepthAttachment);
        let g_buffer = [
            (ctx.image(t.albedo.id()), colour),
            (ctx.image(t.normal.id()), colour),
            (ctx.image(t.position.id()), colour),
            (ctx.image(t.depth), depth),
        ];
        ctx.sync.borrow_mut().pass(&ctx.core, cb, &[], &g_buffer);
        ctx.record_view(cb, &self.digital_view, &ctx.gpu_scene, &targets, &p.camera);
        // Timed (`crate::timings`): each phase its own submission, waited for.
        let clock = ctx.config.timings.clone();
        let mut laps = Laps::new(clock.as_ref());
        let cb = if laps.on() {
            ctx.ring.submit(cb)?;
            ctx.ring.wait_all()?;
            laps.lap("g_buffer");
            ctx.ring.begin()?
        } else {
            cb
        };
        self.record_sun_and_s(ctx, cb, shadow_res, DIGITAL, t.sun_shadow, p);
        if !p.sky_visibility || candidates.is_some() {
            // No batch adds into c this frame (or the candidates' lanes take its place): never
            // hand out an earlier frame's.
            let c = ctx.image(t.sky_visibility.id());
            ctx.sync.borrow_mut().pass(&ctx.core, cb, &[], &[(c, Use::TransferWrite)]);
            let clear = vk::ClearColorValue { float32: [0.0; 4] };
            // SAFETY: `cb` is recording; c's image is live, in GENERAL layout, and was made with
            // TRANSFER_DST usage for this clear.
            unsafe {
                ctx.core.device.cmd_clear_color_image(
                    cb,
                    ctx.pool.target(t.sky_visibility).image,
                    vk::ImageLayout::GENERAL,
                    &clear,
                    &[sunsky_gpu::formats::COLOUR_LAYER0],
                )
            };
        }
        ctx.ring.submit(cb)?;
        if laps.on() {
            ctx.ring.wait_all()?;
            laps.lap("sun_shadow");
        }
        done += 1;
        progress(done, total);

        // (2) Digital view's hemisphere lights, batch by batch, into c.
        let ring_before_batches = ctx.ring.submissions;
        for b in 0..digital_batches {
            let targets = SkyTargets { c: t.sky_visibility, red_blue, candidates: candidates.is_some() };
            let cost =
                self.record_hemisphere_batch(ctx, b, 1, p.lights, shadow_res, DIGITAL, targets, p, &mut laps, "")?;
            stats.hemisphere_draws += cost.draws;
            stats.hemisphere_passes += cost.passes;
            stats.hemisphere_layers += cost.layers;
            done += 1;
            progress(done, total);
        }
        stats.digital_batches = digital_batches;
        // Counted by the command ring, not by this loop.
        stats.hemisphere_submissions = ctx.ring.submissions - ring_before_batches;

        if p.camera_view {
            // (3) + (4) Camera view at reference fidelity.
            let cb = ctx.ring.begin()?;
            self.record_sun_and_s(ctx, cb, ref_shadow_res, REFERENCE, t.sun_shadow_ref, p);
            ctx.ring.submit(cb)?;
            if laps.on() {
                ctx.ring.wait_all()?;
                laps.lap("camera_view.sun_shadow");
            }
            done += 1;
            progress(done, total);
            let first_ref = 1 + p.lights;
            for b in 0..ref_batches {
                let cost = self.record_hemisphere_batch(
                    ctx,
                    b,
                    first_ref,
                    p.ref_lights,
                    ref_shadow_res,
                    REFERENCE,
                    SkyTargets { c: t.sky_visibility_ref, red_blue: None, candidates: false },
                    p,
                    &mut laps,
                    "camera_view.",
                )?;
                stats.ref_hemisphere_draws += cost.draws;
                stats.ref_hemisphere_passes += cost.passes;
                done += 1;
                progress(done, total);
            }
            stats.ref_batches = ref_batches;
        }

        // (5) Camera view radiance and capture copies.
        let cb = ctx.ring.begin()?;
        let radiance = [(ctx.image(t.radiance.id()), Use::ColourAttachment)];
        if p.camera_view {
            let push = ctx.fullscreen_push(ref_shadow_res, self.map_res(ctx), p.light.la, p.light.ld, p.sun_direction);
            ctx.sync.borrow_mut().pass(&ctx.core, cb, self.fullscreen.reads(REFERENCE), &radiance);
            self.fullscreen.record_camera_view(cb, REFERENCE, ctx.pool.target(t.radiance), &push);
        } else {
            ctx.sync.borrow_mut().pass(&ctx.core, cb, &[], &[(radiance[0].0, Use::TransferWrite)]);
            // No camera view this frame: never hand out the previous frame's radiance.
            let clear = vk::ClearColorValue { float32: [0.0; 4] };
            let image = ctx.pool.target(t.radiance).image;
            // SAFETY: `cb` is recording; the radiance image is live, in GENERAL layout, and was
            // made with TRANSFER_DST usage for exactly this clear.
            unsafe {
                ctx.core.device.cmd_clear_color_image(
                    cb,
                    image,
                    vk::ImageLayout::GENERAL,
                    &clear,
                    &[sunsky_gpu::formats::COLOUR_LAYER0],
                )
            };
        }
        if p.capture {
            let mut copies = vec![
                (t.radiance.id(), t.staging_radiance.id()),
                (t.albedo.id(), t.staging_albedo.id()),
                (t.normal.id(), t.staging_normal.id()),
                (t.position.id(), t.staging_position.id()),
                (t.sun_shadow.id(), t.staging_shadow.id()),
                (t.sky_visibility.id(), t.staging_ambient.id()),
            ];
            if let Some(rb) = red_blue {
                copies.extend([(rb.red.id(), rb.staging_red.id()), (rb.blue.id(), rb.staging_blue.id())]);
            }
            if let Some(sc) = candidates {
                copies.extend(sc.copies());
            }
            let (reads, writes) = ctx.copy_uses(&copies);
            ctx.sync.borrow_mut().pass(&ctx.core, cb, &reads, &writes);
            let (core, pool) = (&ctx.core, &ctx.pool);
            record_copy(core, cb, pool, t.radiance, t.staging_radiance);
            record_copy(core, cb, pool, t.albedo, t.staging_albedo);
            record_copy(core, cb, pool, t.normal, t.staging_normal);
            record_copy(core, cb, pool, t.position, t.staging_position);
            record_copy(core, cb, pool, t.sun_shadow, t.staging_shadow);
            record_copy(core, cb, pool, t.sky_visibility, t.staging_ambient);
            if let Some(rb) = red_blue {
                record_copy(core, cb, pool, rb.red, rb.staging_red);
                record_copy(core, cb, pool, rb.blue, rb.staging_blue);
            }
            if let Some(sc) = candidates {
                sc.record_copies(ctx, cb);
            }
            record_host_read_barrier(core, cb);
        }
        ctx.ring.submit(cb)?;
        done += 1;
        progress(done, total);
        ctx.ring.wait_all()?;
        laps.lap(if p.camera_view { "camera_view.radiance_and_readback" } else { "readback" });
        stats.submissions = ctx.ring.submissions - submissions_before;
        Ok(stats)
    }

    /// The digital view's `s` alone under `p`'s sun, on the G-buffer of the last frame (the
    /// sun map and `s` re-rendered, read back and waited for): one candidate of the sun search.
    pub(super) fn render_sun_shadow(&self, ctx: &mut RenderContext, p: &FrameParams) -> Result<Vec<f32>, RenderError> {
        // The ring is idle (every call waits): the sun's record is rewritten in place, and the
        // next full frame rewrites all of them.
        ctx.write_light(SUN_INDEX, p.sun_direction.normalize());
        ctx.forget_lights();
        let cb = ctx.ring.begin()?;
        self.record_sun_and_s(ctx, cb, ctx.config.shadow_res, DIGITAL, self.t.sun_shadow, p);
        let (reads, writes) = ctx.copy_uses(&[(self.t.sun_shadow.id(), self.t.staging_shadow.id())]);
        ctx.sync.borrow_mut().pass(&ctx.core, cb, &reads, &writes);
        record_copy(&ctx.core, cb, &ctx.pool, self.t.sun_shadow, self.t.staging_shadow);
        record_host_read_barrier(&ctx.core, cb);
        ctx.ring.submit(cb)?;
        ctx.ring.wait_all()?;
        Ok(ctx.pool.texels(self.t.staging_shadow).iter().map(|s| s.0).collect())
    }

    /// The sun map at `res` and `s` (slot `slot`'s G-buffer) into `target`.
    fn record_sun_and_s(
        &self,
        ctx: &RenderContext,
        cb: vk::CommandBuffer,
        res: u32,
        slot: usize,
        target: Target<SunShadow>,
        p: &FrameParams,
    ) {
        let ce = ctx.centre_extent();
        let mut sync = ctx.sync.borrow_mut();
        sync.pass(&ctx.core, cb, ctx.shadow.reads(), &[(ctx.image(self.t.sun_map), Use::DepthAttachment)]);
        ctx.shadow.record_sun(cb, &ctx.gpu_scene, ctx.pool.image(self.t.sun_map), res, ce, SUN_INDEX);
        let mut push = ctx.fullscreen_push(res, self.map_res(ctx), p.light.la, p.light.ld, p.sun_direction);
        push.batch = [SUN_INDEX, 1, 0, 0];
        sync.pass(&ctx.core, cb, self.fullscreen.reads(slot), &[(ctx.image(target.id()), Use::ColourAttachment)]);
        self.fullscreen.record_sun_shadow(cb, slot, ctx.pool.target(target), &push);
    }

    /// Batch `b` of `n` hemisphere lights (records from `first_light`) at `res`: their maps
    /// into the array, then their share of the sky visibility added into `target` (with
    /// `red_blue`, red's and blue's too, in the same pass; the first batch clears them). One
    /// submission.
    #[allow(clippy::too_many_arguments)]
    fn record_hemisphere_batch(
        &self,
        ctx: &mut RenderContext,
        b: u64,
        first_light: u32,
        n: u32,
        res: u32,
        slot: usize,
        target: SkyTargets,
        p: &FrameParams,
        laps: &mut Laps,
        prefix: &str,
    ) -> Result<BatchCost, RenderError> {
        let batch = ctx.config.batch_layers;
        let first = first_light + b as u32 * batch;
        let count = (n - b as u32 * batch).min(batch);
        let ce = ctx.centre_extent();
        let cb = ctx.ring.begin()?;
        let mut sync = ctx.sync.borrow_mut();
        sync.pass(&ctx.core, cb, ctx.shadow.reads(), &[(ctx.image(self.t.hemisphere_maps), Use::DepthAttachment)]);
        let maps = ctx.pool.image(self.t.hemisphere_maps);
        let cost = ctx.shadow.record_batch(cb, &ctx.gpu_scene, maps, res, ce, first, count, p.path);
        // Timed: the maps and the sky pass apart (`crate::timings`).
        let cb = if laps.on() {
            drop(sync);
            ctx.ring.submit(cb)?;
            ctx.ring.wait_all()?;
            laps.lap(&format!("{prefix}shadow_maps"));
            let cb = ctx.ring.begin()?;
            sync = ctx.sync.borrow_mut();
            cb
        } else {
            cb
        };
        let mut push = ctx.fullscreen_push(res, self.map_res(ctx), p.light.la, p.light.ld, p.sun_direction);
        push.batch = [first, count, 0, 0];
        push.weight = [sky_weight(n), 0.0, 0.0, 0.0];
        let pool = &ctx.pool;
        let colour = Use::ColourAttachment;
        match (self.candidates.as_ref().filter(|_| target.candidates), target.red_blue) {
            (Some(sc), _) => {
                let lanes = sc.targets();
                let writes = lanes.map(|l| (ctx.image(l.id()), colour));
                sync.pass(&ctx.core, cb, sc.pass().reads(), &writes);
                sc.pass().record_batch(cb, lanes.map(|l| pool.target(l)), b == 0, &push);
            }
            (None, Some(rb)) => {
                let writes = [
                    (ctx.image(target.c.id()), colour),
                    (ctx.image(rb.red.id()), colour),
                    (ctx.image(rb.blue.id()), colour),
                ];
                sync.pass(&ctx.core, cb, self.fullscreen.reads(slot), &writes);
                let targets = [pool.target(target.c), pool.target(rb.red), pool.target(rb.blue)];
                self.fullscreen.record_sky_batch_rgb(cb, slot, targets, b == 0, &push);
            }
            (None, None) => {
                sync.pass(&ctx.core, cb, self.fullscreen.reads(slot), &[(ctx.image(target.c.id()), colour)]);
                self.fullscreen.record_sky_batch(cb, slot, pool.target(target.c), b == 0, &push)
            }
        }
        drop(sync);
        ctx.ring.submit(cb)?;
        if laps.on() {
            ctx.ring.wait_all()?;
            laps.lap(&format!("{prefix}sky_visibility"));
        }
        Ok(cost)
    }

    /// Red's and blue's sky visibilities of the last captured frame rendered with
    /// `ShapeChannel::GreenRedBlue` (None without `RenderConfig::three_channel_sky`; stale
    /// after a frame rendered otherwise or without capture).
    pub(super) fn read_sky_red_blue(&self, ctx: &RenderContext) -> Option<[Vec<f32>; 2]> {
        let rb = self.t.sky_red_blue?;
        let values = |s| ctx.pool.texels(s).iter().map(|c: &SkyVisibility| c.0).collect();
        Some([values(rb.staging_red), values(rb.staging_blue)])
    }

    /// The sky candidates' lanes of the last captured frame (`sky_candidates::SkyCandidates::read`;
    /// None without `RenderConfig::sky_candidates`).
    pub(super) fn read_sky_candidates(&self, ctx: &RenderContext) -> Option<Vec<Vec<Vec<f32>>>> {
        self.candidates.as_ref().map(|sc| sc.read(ctx))
    }

    /// The last captured frame's textures, read in place from the mapped staging buffers.
    pub(super) fn read_capture(&self, ctx: &RenderContext, p: &FrameParams) -> Capture {
        let (t, pool) = (self.t, &ctx.pool);
        fn rgb<T: Rgba>(v: &[T]) -> Vec<[f32; 3]> {
            v.iter().map(|c| c.rgb()).collect()
        }
        let normal = rgb(pool.texels(t.staging_normal));
        let depth = pool
            .texels(t.staging_position)
            .iter()
            .zip(&normal)
            .map(|(c, n)| if n.iter().any(|&x| x != 0.0) { c.0[3] } else { f32::INFINITY })
            .collect();
        Capture {
            width: ctx.config.width,
            height: ctx.config.height,
            radiance: rgb(pool.texels(t.staging_radiance)),
            albedo: rgb(pool.texels(t.staging_albedo)),
            normal,
            sun_shadow: pool.texels(t.staging_shadow).iter().map(|s| s.0).collect(),
            sky_visibility: pool.texels(t.staging_ambient).iter().map(|c| c.0).collect(),
            depth,
            terms: None,
            // The albedo target's alpha carries the material (`digital_view.frag`).
            material: pool.texels(t.staging_albedo).iter().map(|c| sunsky_model::materials::label_of(c.0[3])).collect(),
            meta: capture_meta(&ctx.config, &ctx.scene.name, p),
        }
    }
}

/// Where a batch adds its share: `c`, and red's and blue's under `GreenRedBlue`.
#[derive(Clone, Copy)]
struct SkyTargets {
    c: Target<SkyVisibility>,
    red_blue: Option<SkyRedBlue>,
    /// The sky candidates' lanes instead (the digital view of a renderer that has them).
    candidates: bool,
}

/// `capture.json` of a frame of scene `scene_name` rendered with `config` and `p` (what a
/// frame's capture says needs no frame: photo mode's sun part by shadow rays renders none).
pub fn capture_meta(config: &RenderConfig, scene_name: &str, p: &FrameParams) -> CaptureMeta {
    CaptureMeta {
        format: sunsky_io::capture::FORMAT.into(),
        width: config.width,
        height: config.height,
        normal_space: Some("world".into()),
        up: Some(sunsky_model::model::UP.into()),
        sun_direction: p.sun_direction.normalize().into(),
        // Without a camera view the radiance is zero, and no truth describes it.
        truth: p.camera_view.then_some(p.light),
        digital_view: Some(Fidelity { lights: p.lights, shadow_res: config.shadow_res }),
        camera_view: p.camera_view.then_some(Fidelity { lights: p.ref_lights, shadow_res: config.ref_shadow_res }),
        scene: Some(scene_name.to_string()),
        generator: Some(format!("sunsky {}", env!("CARGO_PKG_VERSION"))),
        sky_visibility: Some("fibonacci equal-area hemisphere, c = (2/N) sum V_i max(0, n.d_i)".into()),
        // Filled in by `Capture::write_folder` from the bytes it writes.
        files: None,
    }
}
