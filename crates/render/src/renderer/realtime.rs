//! The real-time loop's GPU side: one command buffer per frame for a static scene and camera
//! under a moving sun (the day cycle). What does not change is rendered once by `setup`: the
//! digital view's G-buffer and sky visibility `c` (N lights), the camera view's `c_ref`
//! (M lights), the after view (scene + object) and its `c` before/after, and the static half
//! of every capture. A frame then costs the same for any N:
//!
//! 1. the sun's light record for this frame in flight (each in-flight frame has its own);
//! 2. sun maps: the scene's (for `s`), the insertion's scene and object maps;
//! 3. `s` (digital view), `s_ref` (camera view, same map), the after view's `s` before/after;
//! 4. camera-view radiance under the true light;
//! 5. the composite: the object shaded with the newest estimate, its shadow by the irradiance
//!    ratio, into the frame image;
//! 6. optionally the capture (the static half, albedo, `c` and normals, was packed once by
//!    `capture_surface.comp`), and a copy of the frame for writing to disk.
//!
//! Captures take one of two paths (`CapturePath`), chosen when the renderer is made:
//! - zero-copy: a frame due for capture renders its camera view (3-4) and `s` into its capture
//!   slot's own linear, host-visible images, which the worker reads in place and the composite
//!   samples; nothing is copied. Frames without capture render into the views' targets.
//! - copy, where the device cannot render to linear host-visible images with packed rows (or
//!   when asked): radiance and `s` are copied into a staging slot, only the rows the loop's
//!   estimate reads (`set_capture_rows`).
//!
//! Barriers between a frame's passes follow from what each pass reads and writes
//! (`passes::sync`): its descriptor set, its attachments, its copies. The tracker's state runs
//! from frame to frame; work submitted between frames (set-up, moving the object, reading back)
//! makes the next frame begin with a full barrier.
//!
//! `Realtime` owns the composite and capture-surface passes and the loop's targets (all in the
//! pool, created before it freezes; nothing here allocates). `LoopRenderer` composes it with an
//! `InsertRenderer` and owns the frames' ring: `render_frame` records and submits a frame on it,
//! so no frame's commands come from a ring the renderer does not wait for.
//!
//! Drop (declaration order, after a wait for both rings): the frames' ring, the composite pass,
//! the capture-surface pass (each through `PassObjects`), then the insert renderer.

use super::capture_slots::{CaptureMemory, CapturePathChoice, CaptureSettings, CaptureSlots, Captures};
use super::context::{RenderContext, FRAME_SUN_BASE};
use super::insertion::{InsertObject, InsertRenderer};
use super::loop_bounce::{BounceCounters, LoopBounce, LoopBounceSettings};
use super::views::{DIGITAL, REFERENCE};
use super::{FrameParams, RenderConfig, RenderError, Renderer, FRAMES_IN_FLIGHT};
use ash::vk;
use glam::Vec3;
use gpu_allocator::MemoryLocation;
use std::sync::Arc;
use sunsky_gpu::formats::{Frame, InsertVisibility, Radiance, Rgba, Texel};
use sunsky_gpu::passes::camera_bounce::{CameraBounceInputs, CameraBouncePass, CameraBouncePush};
use sunsky_gpu::passes::capture_surface::{CaptureSurfacePass, SurfaceInputs};
use sunsky_gpu::passes::composite::{CompositeInputs, CompositePass, CompositePush};
use sunsky_gpu::passes::insertion::InsertPush;
use sunsky_gpu::passes::sync::{Resource, Tracker, Use};
use sunsky_gpu::pool::{BufferId, Staging, Target};
use sunsky_gpu::readback::{record_copy, record_host_read_barrier, CommandRing};
use sunsky_gpu::vk::{RecordCounts, VulkanCore};
use sunsky_io::scene::Scene;
use sunsky_io::settings;
use sunsky_model::model::ColumnTerms;
use sunsky_model::Light;
use sunsky_model::Lighting;

pub(super) struct LoopTargets {
    /// This frame's s before/after (xy), for the composite.
    sun_vis: Target<InsertVisibility>,
    /// The insertion pass's second target, unused by the loop.
    scratch: Target<InsertVisibility>,
    frame: Target<Frame>,
    /// The static half of every capture (`capture_surface.comp`), written once.
    surface: BufferId,
    /// The capture slots and how captures reach them.
    captures: Captures,
    frame_readback: Staging<Frame>,
    /// What the composite binds for bounce light when the loop has none.
    no_bounce: BufferId,
}

impl LoopTargets {
    fn create(b: &mut super::context::ContextBuilder, capture: CaptureSettings) -> Result<Self, RenderError> {
        let (w, h) = (b.config().width, b.config().height);
        let px = w as u64 * h as u64;
        let none = vk::ImageUsageFlags::empty();
        let captures = Captures::create(&mut b.pool, w, h, capture)?;
        let pool = &mut b.pool;
        Ok(LoopTargets {
            captures,
            sun_vis: pool.create_target("after view s before/after (per frame)", w, h, none)?,
            scratch: pool.create_target("after view sun-only scratch", w, h, none)?,
            frame: pool.create_target("composited frame", w, h, none)?,
            surface: pool.create_buffer(
                "capture surface (static half)",
                px * std::mem::size_of::<sunsky_gpu::formats::Surface>() as u64,
                vk::BufferUsageFlags::STORAGE_BUFFER,
                MemoryLocation::GpuToCpu,
            )?,
            frame_readback: pool.create_staging("frame readback", px as usize)?,
            no_bounce: pool.create_buffer(
                "no bounce light",
                64,
                vk::BufferUsageFlags::STORAGE_BUFFER,
                MemoryLocation::GpuOnly,
            )?,
        })
    }
}

/// The loop's bounce cache as read back: the scene's light at the digital view's pixels, the
/// object's at the after view's, and the sun it was made for.
pub type BounceCache = (Vec<ColumnTerms>, Vec<ColumnTerms>, Vec3);

/// The per-frame inputs of the loop's composite (`LoopRenderer::read_frame_inputs`).
#[derive(Clone, Debug)]
pub struct FrameInputs {
    /// The camera view before the insertion.
    pub radiance: Vec<[f32; 3]>,
    /// This frame's sun shadow `s` of the after view, without and with the object.
    pub sun_shadow_before: Vec<f32>,
    pub sun_shadow_after: Vec<f32>,
}

/// One frame of the loop.
#[derive(Clone, Copy, Debug)]
pub struct LoopFrame {
    /// The true light (camera view).
    pub light: Lighting,
    /// The newest estimate (La, Ld) for the object; `None`: no estimate yet (camera view only).
    pub estimate: Option<Light>,
    /// Pack a capture into this staging slot.
    pub capture_slot: Option<u32>,
    /// Copy the composited frame into the frame readback buffer.
    pub read_frame: bool,
    /// A capture still pending (not yet released by its reader) reads the bounce cache's
    /// half the frames do not read now: a refresh must not start rewriting it.
    pub bounce_half_pending: bool,
}

pub(super) struct Realtime {
    composite: CompositePass,
    surface: CaptureSurfacePass,
    t: LoopTargets,
    /// `setup` ran (the caches hold this scene's static maps).
    ready: bool,
    /// The camera view the last frame rendered into (the views' target or a zero-copy slot's).
    last_radiance: Target<Radiance>,
    /// The barriers between the frame's passes, from their uses.
    sync: Tracker,
    /// Adds the cached bounce light onto the camera view (with bounce light).
    camera_bounce: Option<CameraBouncePass>,
}

/// The real-time loop's renderer: the views, the insertion of `object` with N hemisphere
/// lights, `capture_slots` packed staging slots and a frame image. The camera view shares the
/// digital view's sun map, so `ref_shadow_res` is set to `shadow_res`.
///
/// The frames are recorded into the renderer's own ring of `FRAMES_IN_FLIGHT` command buffers
/// (`frames`), whose timeline value is the frame number: a frame in flight is a ring slot, and
/// its sun record is that slot's.
///
/// Drop: the frame ring drops first (it waits for its last frame), then, after a wait for the
/// context ring's last value, the loop's passes, then the insert renderer.
pub struct LoopRenderer {
    frames: CommandRing,
    realtime: Realtime,
    /// The bounce-light cache, when the loop has bounce light (its buffers are bound in the
    /// realtime passes, which drop first).
    bounce: Option<LoopBounce>,
    /// The half of the bounce cache the last frame read.
    last_half: Option<u32>,
    inserter: InsertRenderer,
}

impl Drop for LoopRenderer {
    fn drop(&mut self) {
        // `frames` waits in its own Drop, but it drops after this body: wait for it here too.
        self.frames.wait_before_drop();
        self.ctx_mut().ring.wait_before_drop();
    }
}

impl LoopRenderer {
    pub fn new(
        core: Arc<VulkanCore>,
        scene: Scene,
        mut config: RenderConfig,
        object: InsertObject,
        lights: u32,
        capture: CaptureSettings,
        bounce: Option<LoopBounceSettings>,
    ) -> Result<Self, RenderError> {
        config.ref_shadow_res = config.shadow_res;
        let size = (config.width, config.height);
        let bounce = match bounce {
            Some(b) => Some(LoopBounce::new(core.clone(), &scene, &object, b, size)?),
            None => None,
        };
        let (inserter, t) =
            InsertRenderer::build(core, scene, config, object, lights, |b| LoopTargets::create(b, capture))?;
        let (ctx, views, ins) = (&inserter.renderer.ctx, &inserter.renderer.views, &inserter.insertion);
        let pool = &ctx.pool;
        let none = pool.buffer(t.no_bounce).buffer;
        let (bounce_before, bounce_after) = bounce.as_ref().map_or((none, none), |b| b.buffers());
        // The composite samples the camera view a frame rendered into: the views' own, or a
        // zero-copy capture slot's (set 1 + slot).
        let mut radiance = vec![pool.target(views.t.radiance)];
        if let CaptureSlots::ZeroCopy { radiance: slots, .. } = &t.captures.slots {
            radiance.extend(slots.iter().map(|&r| pool.target(r)));
        }
        let composite = CompositePass::new(
            ctx.core.clone(),
            &CompositeInputs {
                radiance,
                after_albedo: pool.target(ins.t.albedo),
                after_normal: pool.target(ins.t.normal),
                sky_vis: pool.target(ins.t.vis0),
                sun_vis: pool.target(t.sun_vis),
                bounce_before,
                bounce_after,
            },
        )?;
        let camera_bounce = match &bounce {
            Some(_) => Some(CameraBouncePass::new(
                ctx.core.clone(),
                &CameraBounceInputs {
                    albedo: pool.target(views.t.albedo),
                    normal: pool.target(views.t.normal),
                    bounce: bounce_before,
                },
            )?),
            None => None,
        };
        let surface = CaptureSurfacePass::new(
            ctx.core.clone(),
            &SurfaceInputs {
                albedo: pool.target(views.t.albedo),
                normal: pool.target(views.t.normal),
                sky_visibility: pool.target(views.t.sky_visibility),
                surface: pool.buffer(t.surface).buffer,
            },
        )?;
        let (_w, _h) = (ctx.config.width, ctx.config.height);
        let last_radiance = views.t.radiance;
        let realtime = Realtime {
            composite,
            surface,
            t,
            ready: false,
            last_radiance,
            // About 20 resources a frame and two per capture slot (at most 16): room to spare.
            sync: Tracker::new(64),
            camera_bounce,
        };
        let frames = CommandRing::new(ctx.core.clone(), FRAMES_IN_FLIGHT as usize)?;
        Ok(LoopRenderer { frames, realtime, bounce, last_half: None, inserter })
    }

    /// The views (for their configuration, pool figures and captures).
    pub fn renderer(&self) -> &Renderer {
        &self.inserter.renderer
    }

    pub fn config(&self) -> &RenderConfig {
        &self.ctx().config
    }

    /// The context every part records with (the views' renderer's).
    fn ctx(&self) -> &RenderContext {
        &self.inserter.renderer.ctx
    }

    fn ctx_mut(&mut self) -> &mut RenderContext {
        &mut self.inserter.renderer.ctx
    }

    /// The context and the parts a frame records with, borrowed together.
    fn parts(&self) -> (&RenderContext, &super::views::Views, &super::insertion::Insertion) {
        (&self.inserter.renderer.ctx, &self.inserter.renderer.views, &self.inserter.insertion)
    }

    /// The loop's estimate reads every `step`-th row of radiance and `s`, and on the copy path
    /// captures copy only those. The rows no copy writes are set to NaN here, so that a reader
    /// straying from the copied rows finds unusable pixels, not a stale capture. Zero-copy
    /// captures hold every row. Set before the loop runs.
    pub fn set_capture_rows(&mut self, step: u32) -> Result<(), RenderError> {
        let size = (self.config().width, self.config().height);
        let ctx = &mut self.inserter.renderer.ctx;
        self.realtime.t.captures.set_rows(&mut ctx.pool, size, step)
    }

    /// Staging slots for packed captures.
    pub fn capture_slots(&self) -> u32 {
        self.realtime.t.captures.count
    }

    /// Full barriers where a frame's passes need one, instead of the derived scopes
    /// (`passes::sync`; the bench's comparison).
    pub fn set_full_barriers(&mut self, on: bool) {
        self.realtime.sync.set_full_barriers(on);
    }

    /// The path captures take (zero-copy or copy) and why.
    pub fn capture_path(&self) -> &CapturePathChoice {
        &self.realtime.t.captures.path
    }

    /// A capture in the loop's layout: the mapped static surface (`formats::Surface` per pixel)
    /// and capture slot `slot` (`formats::Radiance` per pixel, then `formats::Visibility` per
    /// pixel), as pointers. On the copy path only every `set_capture_rows`-th row is copied per
    /// capture and the other rows hold NaN; zero-copy, every row is the frame's (the slot's own
    /// images, rows packed). The caller must only read a slot whose frame has completed and that
    /// no submitted frame is writing. None before `setup` or for a slot out of range.
    pub fn capture_memory(&self, slot: u32) -> Option<CaptureMemory> {
        let l = &self.realtime;
        if !l.ready {
            return None;
        }
        let ctx = self.ctx();
        let px = ctx.config.width as usize * ctx.config.height as usize;
        let (radiance, sun_shadow) = l.t.captures.mapped(&ctx.pool, slot, px)?;
        Some(CaptureMemory {
            pixels: px,
            width: ctx.config.width as usize,
            row_step: l.t.captures.rows as usize,
            surface: ctx.pool.buffer(l.t.surface).mapped().as_ptr(),
            radiance,
            sun_shadow,
            bounce: self.bounce.as_ref().map(|b| b.halves_mapped()),
        })
    }

    /// Renders everything static once: the full digital and camera views (G-buffer, `s`, `c`
    /// with `lights`, `c_ref` with `ref_lights`), the insertion's caches under `light`, and the
    /// static half of every capture.
    pub fn setup(&mut self, light: &Lighting, lights: u32, ref_lights: u32) -> Result<(), RenderError> {
        // The context's tracker did not see the frames' work (they have their own).
        self.ctx().sync.borrow_mut().forget();
        let mut p = self.static_params(light, lights, ref_lights);
        // The bounce cache's points: the digital view's positions and normals.
        p.capture = self.bounce.is_some();
        self.inserter.renderer.render_frame(&p, &mut |_, _| {})?;
        p.capture = false;
        self.inserter.render_insert(&p, Vec3::ZERO)?;
        self.bake_bounce(light)?;
        let ctx = &mut self.inserter.renderer.ctx;
        let cb = ctx.ring.begin()?;
        let surface = Resource::Buffer(ctx.pool.buffer(self.realtime.t.surface).buffer);
        let written = [(surface, Use::ShaderWrite(vk::PipelineStageFlags::COMPUTE_SHADER))];
        ctx.sync.borrow_mut().pass(&ctx.core, cb, self.realtime.surface.reads(), &written);
        self.realtime.surface.record(cb, ctx.config.width, ctx.config.height);
        record_host_read_barrier(&ctx.core, cb);
        ctx.ring.submit(cb)?;
        ctx.ring.wait_all()?;
        self.realtime.ready = true;
        self.realtime.sync.forget();
        Ok(())
    }

    /// What the static caches are rendered with.
    fn static_params(&self, light: &Lighting, lights: u32, ref_lights: u32) -> FrameParams {
        FrameParams {
            camera: self.ctx().scene.camera,
            sun_direction: light.sun_direction,
            light: light.light,
            lights,
            ref_lights,
            path: sunsky_gpu::passes::shadow::ShadowPath::Layered,
            camera_view: true,
            capture: false,
            // The sky's shape at the scene's sun, whatever the loop's sun: the static caches
            // (c, the object's c before and after) hold one sky, and the loop re-renders only
            // the sun's part as its sun moves.
            sky: self.ctx().scene.sky,
            sky_channel: sunsky_model::sky::ShapeChannel::Luminance,
            sky_sun: Some(self.ctx().scene.sun_direction),
            sky_visibility: true,
        }
    }

    /// Moves the inserted object to `offset` from where it was made and re-renders the
    /// insertion's caches (its maps, the after view, `c` before/after). The loop calls this
    /// between frames with nothing in flight (`FrameLoop::move_object`); it blocks.
    pub fn move_object(
        &mut self,
        light: &Lighting,
        lights: u32,
        ref_lights: u32,
        offset: Vec3,
    ) -> Result<(), RenderError> {
        let p = self.static_params(light, lights, ref_lights);
        // The context's tracker did not see the frames' work (they have their own).
        self.ctx().sync.borrow_mut().forget();
        self.inserter.render_insert(&p, offset)?;
        self.bake_bounce(light)?;
        self.realtime.sync.forget();
        Ok(())
    }

    /// Bakes the bounce cache (blocking) for `light`'s sun at the digital view's and the
    /// after view's pixels (their G-buffers as `setup` and `move_object` left them).
    fn bake_bounce(&mut self, light: &Lighting) -> Result<(), RenderError> {
        let p = self.static_params(light, 1, 1);
        let Some(b) = &mut self.bounce else { return Ok(()) };
        let r = &self.inserter.renderer;
        let normals = r.read_capture(&p).normal;
        let scene: Vec<([f32; 3], [f32; 3])> = r.read_positions().into_iter().zip(normals).collect();
        let after = self.inserter.read_insert().ok_or_else(|| RenderError::Config("no after view yet".into()))?;
        let after: Vec<([f32; 3], [f32; 3])> = after.position.into_iter().zip(after.normal).collect();
        b.bake(light.sun_direction, &scene, &after)
    }

    /// The half of the bounce cache the last frame read (and a capture of it reads), when the
    /// loop has bounce light.
    pub fn bounce_half(&self) -> Option<u32> {
        self.last_half
    }

    /// The bounce cache's counters, when the loop has bounce light.
    pub fn bounce_counters(&self) -> Option<BounceCounters> {
        self.bounce.as_ref().map(|b| b.counters)
    }

    /// The bounce cache's settings and pool bytes, when the loop has bounce light.
    pub fn bounce_settings(&self) -> Option<(LoopBounceSettings, u64)> {
        self.bounce.as_ref().map(|b| (*b.settings(), b.pool_bytes()))
    }

    /// The bounce light the frames read now (the scene's at the digital view's pixels, the
    /// object's at the after view's) and the sun it was made for; the frames must be done.
    pub fn read_bounce(&mut self) -> Result<Option<BounceCache>, RenderError> {
        self.frames.wait_all()?;
        Ok(self.bounce.as_ref().map(|b| {
            let (s, o) = b.read();
            (s, o, b.cached_sun())
        }))
    }

    /// The frames' ring: its timeline value is the number of the last frame submitted, and its
    /// counters count the frames' submissions and throttle waits.
    pub fn frames(&self) -> &CommandRing {
        &self.frames
    }

    /// Blocks until frame `value` (a timeline value `render_frame` returned) has completed.
    pub fn wait_frame(&mut self, value: u64) -> Result<(), RenderError> {
        Ok(self.frames.wait(value)?)
    }

    /// Blocks until every submitted frame has completed.
    pub fn wait_frames(&mut self) -> Result<(), RenderError> {
        Ok(self.frames.wait_all()?)
    }

    /// Records and submits frame `f` on the frames' ring: waits (the frames-in-flight
    /// throttle) until the ring slot's previous frame is done, so its sun record may be
    /// rewritten. Returns the frame's timeline value and what it recorded, as the core counted.
    pub fn render_frame(&mut self, f: &LoopFrame) -> Result<(u64, RecordCounts), RenderError> {
        let l = &self.realtime;
        if !l.ready {
            return Err(RenderError::Config("render_frame before setup".into()));
        }
        if f.capture_slot.is_some_and(|s| s >= l.t.captures.count) {
            return Err(RenderError::Config(format!(
                "capture slot out of range (the loop has {})",
                l.t.captures.count
            )));
        }
        settings::direction("sun_direction", f.light.sun_direction)?;
        let in_flight = self.frames.next_slot() as u32;
        let completed = self.frames.completed()?;
        let cb = self.frames.begin()?;
        let value = self.frames.last_submitted() + 1;
        let counts = self.record_frame(cb, f, in_flight, value, completed);
        // Submitted even when recording failed, so that the ring stays consistent.
        let submitted = self.frames.submit(cb)?;
        debug_assert_eq!(submitted, value);
        Ok((submitted, counts?))
    }

    /// Records frame `f` into `cb` as frame in flight `in_flight`; returns what it recorded.
    /// Each pass is preceded by the barrier its uses need (`passes::sync`).
    fn record_frame(
        &mut self,
        cb: vk::CommandBuffer,
        f: &LoopFrame,
        in_flight: u32,
        value: u64,
        completed: u64,
    ) -> Result<RecordCounts, RenderError> {
        let sun = f.light.sun_direction.normalize();
        let sun_index = FRAME_SUN_BASE + in_flight;
        self.ctx_mut().write_light(sun_index, sun);
        // What this frame records is counted where it is recorded (`VulkanCore::cmd_*`).
        let before = self.ctx().core.recorded();
        // Out for the frame (a move, no allocation), back at its end.
        let mut sync = std::mem::take(&mut self.realtime.sync);
        let recorded = self.record_passes(cb, f, sun, sun_index, (value, completed), &mut sync);
        self.realtime.sync = sync;
        let radiance = recorded?;
        self.realtime.last_radiance = radiance;
        Ok(self.ctx().core.recorded().since(&before))
    }

    /// The passes of `record_frame`; returns the camera view the frame rendered into.
    fn record_passes(
        &mut self,
        cb: vk::CommandBuffer,
        f: &LoopFrame,
        sun: Vec3,
        sun_index: u32,
        (value, completed): (u64, u64),
        sync: &mut Tracker,
    ) -> Result<Target<Radiance>, RenderError> {
        // (1b) This frame's share of a bounce-light refresh (before the passes that read it).
        let core = self.ctx().core.clone();
        let bounce_at = match &mut self.bounce {
            Some(b) => Some(b.record(cb, (value, completed), sun, f.bounce_half_pending, (&core, &mut *sync))?),
            None => None,
        };
        self.last_half = self.bounce.as_ref().map(|b| b.half());

        let l = &self.realtime;
        let (ctx, views, ins) = self.parts();
        let pool = &ctx.pool;
        let img = |id: sunsky_gpu::pool::ImageId| Resource::Image(pool.image(id).image);
        let (colour, depth) = (Use::ColourAttachment, Use::DepthAttachment);
        let res = ctx.config.shadow_res;
        let ce = ctx.centre_extent();
        // Where this frame's camera view and `s` go: a zero-copy capture slot's images (the
        // capture itself), else the views' targets; `source` is the composite's set for it.
        let (radiance, sun_shadow, source) = match (&l.t.captures.slots, f.capture_slot) {
            (CaptureSlots::ZeroCopy { radiance, sun_shadow }, Some(k)) => {
                (radiance[k as usize], sun_shadow[k as usize], 1 + k as usize)
            }
            _ => (views.t.radiance, views.t.sun_shadow, 0),
        };
        // (2) Sun maps: independent of each other.
        for (scene, map) in [
            (&ctx.gpu_scene, views.t.sun_map),
            (&ctx.gpu_scene, ins.t.scene_sun),
            (&ins.object_scene, ins.t.object_sun),
        ] {
            sync.pass(&core, cb, ctx.shadow.reads(), &[(img(map), depth)]);
            ctx.shadow.record_sun(cb, scene, pool.image(map), res, ce, sun_index);
        }
        // (3) s, s_ref, s before/after (no hemisphere lights: batch.x = 0), after the maps.
        let mut push = ctx.fullscreen_push(res, views.map_res(ctx), f.light.light.la, f.light.light.ld, sun);
        push.batch = [sun_index, 1, 0, 0];
        sync.pass(&core, cb, views.fullscreen.reads(DIGITAL), &[(img(sun_shadow.id()), colour)]);
        views.fullscreen.record_sun_shadow(cb, DIGITAL, pool.target(sun_shadow), &push);
        sync.pass(&core, cb, views.fullscreen.reads(REFERENCE), &[(img(views.t.sun_shadow_ref.id()), colour)]);
        views.fullscreen.record_sun_shadow(cb, REFERENCE, pool.target(views.t.sun_shadow_ref), &push);
        let (sun_offset, sun_bias) = ctx.shadow_offsets(res);
        let ipush = InsertPush {
            centre_extent: ce,
            batch: [0; 4], // `InsertionPass::record` sets it
            weight: [0.0, sun_offset, sun_bias, 0.0],
            ..Default::default()
        };
        sync.pass(&core, cb, ins.pass.reads(), &[(img(l.t.sun_vis.id()), colour), (img(l.t.scratch.id()), colour)]);
        ins.pass.record(cb, pool.target(l.t.sun_vis), pool.target(l.t.scratch), 0, sun_index, &ipush);
        // (4) Camera view, after s_ref.
        sync.pass(&core, cb, views.fullscreen.reads(REFERENCE), &[(img(radiance.id()), colour)]);
        views.fullscreen.record_camera_view(cb, REFERENCE, pool.target(radiance), &push);
        let sun_up = sunsky_model::model::sun_up(sun, sunsky_model::model::UP) as u32;
        let w = ctx.config.width;
        if let (Some(pass), Some(at)) = (&l.camera_bounce, bounce_at) {
            let p = CameraBouncePush {
                la: [f.light.light.la[0], f.light.light.la[1], f.light.light.la[2], 0.0],
                ld: [f.light.light.ld[0], f.light.light.ld[1], f.light.light.ld[2], 0.0],
                at: [at, w, sun_up, 0],
            };
            sync.pass(&core, cb, pass.reads(), &[(img(radiance.id()), colour)]);
            pass.record(cb, pool.target(radiance), &p);
        }
        // (5) Composite with the newest estimate.
        let (Light { la, ld }, has) = match f.estimate {
            Some(light) => (light, 1.0),
            None => (Light::default(), 0.0),
        };
        let cpush = CompositePush {
            la: [la[0], la[1], la[2], has],
            ld: [ld[0], ld[1], ld[2], 0.0],
            sun_dir: [sun.x, sun.y, sun.z, sunsky_model::model::zero_irradiance(la, ld)],
            bounce: match bounce_at {
                Some(at) => [1, at, w, sun_up],
                None => [0; 4],
            },
        };
        sync.pass(&core, cb, l.composite.reads(source), &[(img(l.t.frame.id()), colour)]);
        l.composite.record(cb, pool.target(l.t.frame), source, &cpush);
        // (6) Capture (copy path; zero-copy rendered it in place) and frame readback.
        if let (Some(slot), CaptureSlots::Copy { packed, .. }) = (f.capture_slot, &l.t.captures.slots) {
            let buf = pool.buffer(*packed).buffer;
            let (rad, vis) = (img(views.t.radiance.id()), img(views.t.sun_shadow.id()));
            let read = Use::TransferRead;
            sync.pass(&core, cb, &[(rad, read), (vis, read)], &[(Resource::Buffer(buf), Use::TransferWrite)]);
            let [radiance, sun_shadow] = &l.t.captures.copies[slot as usize];
            // The regions were built for these images' size and lie inside the slot (`Captures::set_rows`).
            // SAFETY: `cb` is recording outside a pass; the image (GENERAL, TRANSFER_SRC) and
            // buffer (TRANSFER_DST) are live pool objects and the regions were built to fit both.
            unsafe { core.cmd_copy_image_to_buffer(cb, pool.target(views.t.radiance).image, buf, radiance) };
            // SAFETY: `cb` is recording outside a pass; the image (GENERAL, TRANSFER_SRC) and
            // buffer (TRANSFER_DST) are live pool objects and the regions were built to fit both.
            unsafe { core.cmd_copy_image_to_buffer(cb, pool.target(views.t.sun_shadow).image, buf, sun_shadow) };
        }
        if f.read_frame {
            let to = Resource::Buffer(pool.buffer(l.t.frame_readback.id()).buffer);
            sync.pass(&core, cb, &[(img(l.t.frame.id()), Use::TransferRead)], &[(to, Use::TransferWrite)]);
            record_copy(&core, cb, pool, l.t.frame, l.t.frame_readback);
        }
        // The host reads captures, the frame and the bounce halves after the frame's value.
        record_host_read_barrier(&core, cb);
        Ok(radiance)
    }

    /// What the last frame's composite read, copied back now (blocking, on the renderer's own
    /// ring; the loop's frames must be done): the camera view's radiance and this frame's sun
    /// visibilities before and after the insertion. With `read_insert`'s after view and sky
    /// visibilities they are every input of `composite.frag`, so a test can redo the
    /// composite on the CPU. The copies go through the frame readback: `read_frame` afterwards
    /// returns the last of them, not a frame.
    pub fn read_frame_inputs(&mut self) -> Result<FrameInputs, RenderError> {
        self.frames.wait_all()?;
        let radiance = self.read_back(self.realtime.last_radiance)?;
        let vis = self.read_back(self.realtime.t.sun_vis)?;
        Ok(FrameInputs {
            radiance: radiance.iter().map(|c| c.rgb()).collect(),
            sun_shadow_before: vis.iter().map(|v| v.0[0]).collect(),
            sun_shadow_after: vis.iter().map(|v| v.0[1]).collect(),
        })
    }

    /// Copies `image` (any RGBA32F target of the frame's size) through the frame readback.
    fn read_back<T: Texel>(&mut self, image: Target<T>) -> Result<Vec<T>, RenderError> {
        let ctx = &mut self.inserter.renderer.ctx;
        let staging = self.realtime.t.frame_readback.of_same_format::<T>();
        self.realtime.sync.forget();
        let cb = ctx.ring.begin()?;
        // After the frames' work, which the context's tracker did not see: a full barrier.
        let mut sync = ctx.sync.borrow_mut();
        sync.forget();
        let (reads, writes) = ctx.copy_uses(&[(image.id(), staging.id())]);
        sync.pass(&ctx.core, cb, &reads, &writes);
        drop(sync);
        record_copy(&ctx.core, cb, &ctx.pool, image, staging);
        record_host_read_barrier(&ctx.core, cb);
        ctx.ring.submit(cb)?;
        ctx.ring.wait_all()?;
        Ok(ctx.pool.texels(staging).to_vec())
    }

    /// The last insertion's after view (see `InsertRenderer::read_insert`).
    pub fn read_insert(&self) -> Option<super::InsertCapture> {
        self.inserter.read_insert()
    }

    /// The last frame copied by `read_frame` (valid once that frame completed).
    pub fn read_frame(&self) -> Vec<[f32; 3]> {
        let f = self.ctx().pool.texels(self.realtime.t.frame_readback);
        f.iter().map(|c| c.rgb()).collect()
    }
}
