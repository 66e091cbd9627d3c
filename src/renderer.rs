//! The renderer: owns the pool, the passes and the command ring for one scene, and renders the
//! digital view (albedo, normal, depth, sun shadow `s`, sky visibility `c`) and the camera view
//! (radiance at an independently chosen reference fidelity).
//!
//! A frame is a sequence of submissions on the one queue, each signalling the next timeline
//! value: (1) digital-view G-buffer, sun map, `s`; (2) one submission per batch of hemisphere
//! lights, rendering the batch's maps into the array and adding its share into `c`; (3) the
//! reference fidelity's sun map and `s_ref`; (4) its batches into `c_ref`; (5) the camera view's
//! radiance and the copies of the captured textures into mapped staging buffers. The host waits
//! only on timeline values (see `readback`).
//!
//! Drop: `Renderer::drop` first waits for the device to idle (a frame may have failed half way
//! with work in flight), then the fields drop in declaration order: passes, the command ring, the
//! pool (images, buffers, memory), and the core last (its `Arc`).

use crate::gpu_scene::{GpuScene, UploadError};
use crate::hemisphere::{hemisphere_directions, light_basis, sky_weight, LightGpu};
use crate::passes::digital_view::{DigitalViewPass, DigitalViewTargets, ALBEDO_FORMAT, NORMAL_FORMAT, POSITION_FORMAT};
use crate::passes::full_barrier;
use crate::passes::fullscreen::{
    FullscreenInputs, FullscreenPasses, FullscreenPush, RADIANCE_FORMAT, VISIBILITY_FORMAT,
};
use crate::passes::shadow::{BatchCost, ShadowPass, ShadowPath};
use crate::pool::{BufferId, ImageDesc, ImageId, ImagePool, PoolError, PoolStats};
use crate::readback::{record_host_read_barrier, record_image_to_buffer, CommandRing, SubmitError};
use crate::scene::{Camera, Scene, MAX_LIGHTS};
use crate::vk::VulkanCore;
use ash::vk;
use glam::Vec3;
use gpu_allocator::MemoryLocation;
use std::sync::Arc;

mod realtime;
pub use realtime::{CaptureMemory, LoopCost, LoopFrame, CAPTURE_BYTES_PER_PIXEL, FRAMES_IN_FLIGHT};

#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("invalid render setting: {0}")]
    Config(String),
    #[error(transparent)]
    Pool(#[from] PoolError),
    #[error(transparent)]
    Submit(#[from] SubmitError),
    #[error(transparent)]
    Upload(#[from] UploadError),
    #[error("Vulkan: {0}")]
    Vk(#[from] vk::Result),
}

/// What the pool is sized for. Fixed for a renderer's life.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderConfig {
    pub width: u32,
    pub height: u32,
    /// Shadow-map resolution of the digital view.
    pub shadow_res: u32,
    /// Shadow-map resolution of the camera view (reference fidelity).
    pub ref_shadow_res: u32,
    /// Layers of the hemisphere shadow-map array: lights per batch.
    pub batch_layers: u32,
    /// Most bytes the pool may hold; `None`: 3/4 of the device's largest heap.
    pub pool_budget: Option<u64>,
    /// Multiplier of every shadow lookup's normal offset and depth bias (1: the documented
    /// values). Only `sunsky stability` changes it, to see what a mis-tuned bias costs.
    pub shadow_bias: f32,
}

impl Default for RenderConfig {
    fn default() -> Self {
        RenderConfig {
            width: 640,
            height: 480,
            shadow_res: 512,
            ref_shadow_res: 1024,
            batch_layers: 32,
            pool_budget: None,
            shadow_bias: 1.0,
        }
    }
}

/// Per-frame parameters (may change every frame without any allocation).
#[derive(Clone, Debug, PartialEq)]
pub struct FrameParams {
    pub camera: Camera,
    pub sun_direction: Vec3,
    pub la: [f32; 3],
    pub ld: [f32; 3],
    /// Hemisphere lights of the digital view.
    pub lights: u32,
    /// Hemisphere lights of the camera view (reference fidelity).
    pub ref_lights: u32,
    pub path: ShadowPath,
    /// Render the camera view (reference fidelity) too.
    pub camera_view: bool,
    /// Copy the captured textures into the staging buffers.
    pub capture: bool,
}

impl FrameParams {
    pub fn from_scene(scene: &Scene, ref_lights: u32) -> Self {
        FrameParams {
            camera: scene.camera,
            sun_direction: scene.sun_direction,
            la: scene.la,
            ld: scene.ld,
            lights: scene.lights,
            ref_lights,
            path: ShadowPath::Layered,
            camera_view: true,
            capture: true,
        }
    }
}

/// Counters of one frame (tests read these; nothing here is a timing).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct FrameStats {
    pub submissions: u64,
    pub digital_batches: u64,
    pub ref_batches: u64,
    /// Hemisphere shadow maps of the digital view: submissions, draws, rendering passes, layers.
    pub hemisphere_submissions: u64,
    pub hemisphere_draws: u64,
    pub hemisphere_passes: u64,
    pub hemisphere_layers: u64,
    /// The same for the camera view's reference maps.
    pub ref_hemisphere_draws: u64,
    pub ref_hemisphere_passes: u64,
}

/// Pool images and buffers of the renderer.
#[derive(Clone, Copy, Debug)]
pub struct Targets {
    pub albedo: ImageId,
    pub normal: ImageId,
    pub position: ImageId,
    pub depth: ImageId,
    pub sun_shadow: ImageId,
    pub sky_visibility: ImageId,
    pub sun_shadow_ref: ImageId,
    pub sky_visibility_ref: ImageId,
    pub radiance: ImageId,
    pub sun_map: ImageId,
    pub hemisphere_maps: ImageId,
    pub lights: BufferId,
    pub staging_radiance: BufferId,
    pub staging_albedo: BufferId,
    pub staging_normal: BufferId,
    pub staging_position: BufferId,
    pub staging_shadow: BufferId,
    pub staging_ambient: BufferId,
}

/// Resolution cap of the insertion's cached hemisphere maps (two arrays of N layers).
pub const INSERT_CACHE_RES: u32 = 512;

/// Light buffer layout: the sun, then the digital view's lights, then the reference lights.
const SUN_INDEX: u32 = 0;
/// Then one sun per frame in flight of the real-time loop (`realtime`).
const LIGHT_SLOTS: u64 = 1 + 2 * MAX_LIGHTS as u64 + FRAMES_IN_FLIGHT as u64;
/// Fullscreen descriptor-set slots.
const DIGITAL: usize = 0;
const REFERENCE: usize = 1;

pub struct Renderer {
    /// The real-time loop's passes and targets (only for `for_loop` renderers); drops first.
    realtime: Option<realtime::LoopState>,
    /// Object insertion (only for renderers made by `with_object`); first, so it drops first.
    insert: Option<InsertState>,
    fullscreen: FullscreenPasses,
    digital_view: DigitalViewPass,
    shadow: ShadowPass,
    ring: CommandRing,
    gpu_scene: GpuScene,
    pool: ImagePool,
    core: Arc<VulkanCore>,
    pub targets: Targets,
    pub config: RenderConfig,
    scene: Scene,
    /// Scene bounding sphere: centre and the shadow maps' half extent (a little larger, so PCF
    /// never reads outside the rendered corner).
    centre: Vec3,
    extent: f32,
    /// Light-buffer contents last written: (sun, N, M).
    lights_written: Option<(Vec3, u32, u32)>,
}

fn check_config(c: &RenderConfig) -> Result<(), RenderError> {
    let bad = |m: String| Err(RenderError::Config(m));
    if !(1..=8192).contains(&c.width) || !(1..=8192).contains(&c.height) {
        return bad(format!("image size {}x{} must be within 1..=8192", c.width, c.height));
    }
    for (name, r) in [("shadow-res", c.shadow_res), ("ref-shadow-res", c.ref_shadow_res)] {
        if !(16..=8192).contains(&r) {
            return bad(format!("{name} {r} must be within 16..=8192"));
        }
    }
    if !(c.shadow_bias.is_finite() && (0.0..=64.0).contains(&c.shadow_bias)) {
        return bad(format!("shadow bias multiplier {} must be within 0..=64", c.shadow_bias));
    }
    if !(1..=2048).contains(&c.batch_layers) {
        return bad(format!("batch layers {} must be within 1..=2048", c.batch_layers));
    }
    Ok(())
}

impl Renderer {
    pub fn new(core: Arc<VulkanCore>, scene: Scene, config: RenderConfig) -> Result<Self, RenderError> {
        Self::build(core, scene, config, None, None)
    }

    /// A renderer that can also insert `object` (see `render_insert`): the pool additionally
    /// holds the scene's cached shadow maps and the object's maps for all `lights` hemisphere
    /// lights plus the sun, and the after-view G-buffer. Shadow maps cover scene and object.
    pub fn with_object(
        core: Arc<VulkanCore>,
        scene: Scene,
        config: RenderConfig,
        object: InsertObject,
        lights: u32,
    ) -> Result<Self, RenderError> {
        Self::build(core, scene, config, Some((object, lights)), None)
    }

    fn build(
        core: Arc<VulkanCore>,
        scene: Scene,
        config: RenderConfig,
        object: Option<(InsertObject, u32)>,
        loop_slots: Option<u32>,
    ) -> Result<Self, RenderError> {
        check_config(&config)?;
        if loop_slots.is_some() && object.is_none() {
            return Err(RenderError::Config("the real-time loop needs an object to insert".into()));
        }
        if let Some((_, n)) = &object {
            if !(1..=core.limits.max_image_array_layers).contains(n) {
                return Err(RenderError::Config(format!(
                    "object insertion caches one shadow-map layer per hemisphere light: {n} lights exceed maxImageArrayLayers {}",
                    core.limits.max_image_array_layers
                )));
            }
        }
        if config.batch_layers > core.limits.max_image_array_layers {
            return Err(RenderError::Config(format!(
                "batch of {} layers exceeds the device's maxImageArrayLayers {}",
                config.batch_layers, core.limits.max_image_array_layers
            )));
        }
        let budget = config.pool_budget.unwrap_or_else(|| default_budget(&core));
        let mut pool = ImagePool::new(core.clone(), budget);
        let (w, h) = (config.width, config.height);
        let map_res = config.shadow_res.max(config.ref_shadow_res);
        let px = w as u64 * h as u64;
        let t = Targets {
            albedo: pool.create_image("digital view albedo", ImageDesc::target(w, h, ALBEDO_FORMAT))?,
            normal: pool.create_image("digital view normal", ImageDesc::target(w, h, NORMAL_FORMAT))?,
            position: pool.create_image("digital view position+depth", ImageDesc::target(w, h, POSITION_FORMAT))?,
            depth: pool.create_image("digital view depth buffer", ImageDesc::depth(w, h, 1))?,
            sun_shadow: pool.create_image("sun shadow s", ImageDesc::target(w, h, VISIBILITY_FORMAT))?,
            sky_visibility: pool.create_image("sky visibility c", ImageDesc::target(w, h, VISIBILITY_FORMAT))?,
            sun_shadow_ref: pool.create_image("camera view sun shadow", ImageDesc::target(w, h, VISIBILITY_FORMAT))?,
            sky_visibility_ref: pool
                .create_image("camera view sky visibility", ImageDesc::target(w, h, VISIBILITY_FORMAT))?,
            radiance: pool.create_image(
                "camera view radiance",
                ImageDesc {
                    usage: ImageDesc::target(w, h, RADIANCE_FORMAT).usage | vk::ImageUsageFlags::TRANSFER_DST,
                    ..ImageDesc::target(w, h, RADIANCE_FORMAT)
                },
            )?,
            sun_map: pool.create_image("sun shadow map", ImageDesc::depth(map_res, map_res, 1))?,
            hemisphere_maps: pool.create_image(
                "hemisphere shadow-map array",
                ImageDesc { per_layer_views: true, ..ImageDesc::depth(map_res, map_res, config.batch_layers) },
            )?,
            lights: pool.create_buffer(
                "light records",
                LIGHT_SLOTS * std::mem::size_of::<LightGpu>() as u64,
                vk::BufferUsageFlags::STORAGE_BUFFER,
                MemoryLocation::CpuToGpu,
            )?,
            staging_radiance: staging(&mut pool, "radiance readback", px * 16)?,
            staging_albedo: staging(&mut pool, "albedo readback", px * 16)?,
            staging_normal: staging(&mut pool, "normal readback", px * 16)?,
            staging_position: staging(&mut pool, "position readback", px * 16)?,
            staging_shadow: staging(&mut pool, "sun shadow readback", px * 4)?,
            staging_ambient: staging(&mut pool, "sky visibility readback", px * 4)?,
        };
        let mut ring = CommandRing::new(core.clone(), 3)?;
        let gpu_scene = GpuScene::upload(&mut pool, &mut ring, &scene)?;
        let insert_parts = match &object {
            Some((obj, n)) => Some(InsertParts::create(&mut pool, &mut ring, &scene, obj, *n, &config)?),
            None => None,
        };
        let loop_targets = match loop_slots {
            Some(n) => Some(realtime::LoopTargets::create(&mut pool, &config, n)?),
            None => None,
        };
        pool.freeze();
        initial_layouts(&core, &pool, &mut ring)?;

        let shadow = ShadowPass::new(core.clone(), pool.buffer(t.lights).buffer)?;
        let digital_view = DigitalViewPass::new(core.clone(), &pool, &gpu_scene)?;
        let inputs = |s: ImageId, c: ImageId| FullscreenInputs {
            albedo: pool.image(t.albedo),
            normal: pool.image(t.normal),
            position: pool.image(t.position),
            sun_map: pool.image(t.sun_map),
            hemisphere_maps: pool.image(t.hemisphere_maps),
            lights: pool.buffer(t.lights).buffer,
            sun_shadow: pool.image(s),
            sky_visibility: pool.image(c),
        };
        let fullscreen = FullscreenPasses::new(
            core.clone(),
            &[inputs(t.sun_shadow, t.sky_visibility), inputs(t.sun_shadow_ref, t.sky_visibility_ref)],
        )?;
        // Shadow maps cover the scene's bounding sphere only, so the camera view, the digital
        // view and the estimate do not depend on where an inserted object is; the object must
        // stay inside that footprint (checked here and on every move).
        let (centre, radius) = scene.bounding_sphere();
        if let Some((obj, _)) = &object {
            check_inside(&obj.mesh.vertices, Vec3::ZERO, centre, radius)?;
        }
        let insert = match (insert_parts, object) {
            (Some(parts), Some((obj, n))) => Some(parts.finish(core.clone(), &pool, t.lights, obj, n)?),
            _ => None,
        };
        let realtime = match (loop_targets, insert.as_ref()) {
            (Some(lt), Some(ins)) => Some(realtime::LoopState::finish(core.clone(), &pool, lt, &t, ins)?),
            _ => None,
        };
        Ok(Renderer {
            realtime,
            insert,
            fullscreen,
            digital_view,
            shadow,
            ring,
            gpu_scene,
            pool,
            core,
            targets: t,
            config,
            scene,
            centre,
            extent: radius * 1.02,
            lights_written: None,
        })
    }

    pub fn core(&self) -> &Arc<VulkanCore> {
        &self.core
    }
    pub fn scene(&self) -> &Scene {
        &self.scene
    }
    pub fn pool(&self) -> &ImagePool {
        &self.pool
    }
    pub fn pool_stats(&self) -> PoolStats {
        self.pool.stats()
    }
    /// (submissions, host waits) of the command ring since creation.
    pub fn ring_counts(&self) -> (u64, u64) {
        (self.ring.submissions, self.ring.host_waits)
    }

    fn write_lights(&mut self, sun: Vec3, n: u32, m: u32) {
        if self.lights_written == Some((sun, n, m)) {
            return;
        }
        // The device is idle here (render_frame waits for its last submission before returning),
        // so the host may rewrite the records in place.
        let mut records = Vec::with_capacity((1 + n + m) as usize);
        records.push(light_basis(sun));
        records.extend(hemisphere_directions(n).into_iter().map(light_basis));
        records.extend(hemisphere_directions(m).into_iter().map(light_basis));
        let bytes = unsafe {
            std::slice::from_raw_parts(records.as_ptr() as *const u8, records.len() * std::mem::size_of::<LightGpu>())
        };
        self.pool.buffer_mut(self.targets.lights).mapped_mut()[..bytes.len()].copy_from_slice(bytes);
        self.lights_written = Some((sun, n, m));
    }

    /// Normal offset (world units) and depth bias (depth units) for maps of `res` texels a side:
    /// 1.5 texels and one texel, so no acne on flat ground and little light leaking at contacts
    /// (see docs/architecture.md). Every shadow lookup uses these.
    fn shadow_offsets(&self, res: u32) -> (f32, f32) {
        let texel = 2.0 * self.extent / res as f32 * self.config.shadow_bias;
        (1.5 * texel, texel / (2.0 * self.extent))
    }

    /// Records the view from `p.camera` of `scene` into `targets` with `pass`.
    fn record_view(
        &self,
        cb: vk::CommandBuffer,
        pass: &DigitalViewPass,
        scene: &GpuScene,
        targets: &DigitalViewTargets<'_>,
        cam: &Camera,
    ) {
        let aspect = self.config.width as f32 / self.config.height as f32;
        let (near, far) = self.clip_range(cam);
        let fwd = (cam.look_at - cam.position).normalize();
        pass.record(cb, scene, targets, cam.view_proj(aspect, near, far), cam.position, fwd);
    }

    fn push_for(&self, res: u32, p: &FrameParams) -> FullscreenPush {
        self.push_with(res, p.la, p.ld, p.sun_direction)
    }

    fn push_with(&self, res: u32, la: [f32; 3], ld: [f32; 3], sun: Vec3) -> FullscreenPush {
        let map_res = self.pool.image(self.targets.sun_map).desc.width;
        let (offset, bias) = self.shadow_offsets(res);
        FullscreenPush {
            centre_extent: self.centre.extend(self.extent).into(),
            shadow: [res as f32 / map_res as f32, offset, bias, 0.0],
            batch: [0; 4],
            weight: [0.0; 4],
            la: [la[0], la[1], la[2], 0.0],
            ld: [ld[0], ld[1], ld[2], 0.0],
            sun_dir: sun.normalize().extend(0.0).into(),
        }
    }

    /// Renders one frame; `progress(done, total)` is called as submissions are recorded.
    pub fn render_frame(
        &mut self,
        p: &FrameParams,
        progress: &mut dyn FnMut(u64, u64),
    ) -> Result<FrameStats, RenderError> {
        for (name, n) in [("lights", p.lights), ("ref-lights", p.ref_lights)] {
            if !(1..=MAX_LIGHTS).contains(&n) {
                return Err(RenderError::Config(format!("{name} {n} must be within 1..={MAX_LIGHTS}")));
            }
        }
        let finite = p.la.iter().chain(&p.ld).all(|x| x.is_finite() && *x >= 0.0);
        if !finite || !p.sun_direction.is_finite() || p.sun_direction.length() < 1e-6 {
            return Err(RenderError::Config("La, Ld must be finite and >= 0 and the sun direction non-zero".into()));
        }
        self.ring.wait_all()?;
        self.write_lights(p.sun_direction.normalize(), p.lights, p.ref_lights);
        let mut stats = FrameStats::default();
        let batch = self.config.batch_layers;
        let digital_batches = p.lights.div_ceil(batch) as u64;
        let ref_batches = if p.camera_view { p.ref_lights.div_ceil(batch) as u64 } else { 0 };
        let total = 2 + digital_batches + ref_batches + if p.camera_view { 1 } else { 0 };
        let mut done = 0u64;
        let submissions_before = self.ring.submissions;
        let core = self.core.clone();
        let t = self.targets;
        let ce = [self.centre.x, self.centre.y, self.centre.z, self.extent];

        // (1) Digital view: G-buffer, sun map at shadow_res, s.
        let cb = self.ring.begin()?;
        full_barrier(&core, cb);
        let targets = DigitalViewTargets {
            albedo: self.pool.image(t.albedo),
            normal: self.pool.image(t.normal),
            position: self.pool.image(t.position),
            depth: self.pool.image(t.depth),
        };
        self.record_view(cb, &self.digital_view, &self.gpu_scene, &targets, &p.camera);
        full_barrier(&core, cb);
        self.record_sun_and_s(cb, self.config.shadow_res, DIGITAL, t.sun_shadow, p, ce);
        self.ring.submit(cb)?;
        done += 1;
        progress(done, total);

        // (2) Digital view's hemisphere lights, batch by batch, into c.
        let first_digital = 1;
        let ring_before_batches = self.ring.submissions;
        for b in 0..digital_batches {
            let cost = self.record_hemisphere_batch(
                b,
                first_digital,
                p.lights,
                self.config.shadow_res,
                DIGITAL,
                t.sky_visibility,
                p,
                ce,
            )?;
            stats.hemisphere_draws += cost.draws;
            stats.hemisphere_passes += cost.passes;
            stats.hemisphere_layers += cost.layers;
            done += 1;
            progress(done, total);
        }
        stats.digital_batches = digital_batches;
        // Counted by the command ring, not by this loop.
        stats.hemisphere_submissions = self.ring.submissions - ring_before_batches;

        if p.camera_view {
            // (3) + (4) Camera view at reference fidelity.
            let cb = self.ring.begin()?;
            full_barrier(&core, cb);
            self.record_sun_and_s(cb, self.config.ref_shadow_res, REFERENCE, t.sun_shadow_ref, p, ce);
            self.ring.submit(cb)?;
            done += 1;
            progress(done, total);
            let first_ref = 1 + p.lights;
            for b in 0..ref_batches {
                let cost = self.record_hemisphere_batch(
                    b,
                    first_ref,
                    p.ref_lights,
                    self.config.ref_shadow_res,
                    REFERENCE,
                    t.sky_visibility_ref,
                    p,
                    ce,
                )?;
                stats.ref_hemisphere_draws += cost.draws;
                stats.ref_hemisphere_passes += cost.passes;
                done += 1;
                progress(done, total);
            }
            stats.ref_batches = ref_batches;
        }

        // (5) Camera view radiance and capture copies.
        let cb = self.ring.begin()?;
        full_barrier(&core, cb);
        if p.camera_view {
            let push = self.push_for(self.config.ref_shadow_res, p);
            self.fullscreen.record_camera_view(cb, REFERENCE, self.pool.image(t.radiance), &push);
        } else {
            // No camera view this frame: never hand out the previous frame's radiance.
            let range = crate::passes::COLOUR_LAYER0;
            let clear = vk::ClearColorValue { float32: [0.0; 4] };
            unsafe {
                core.device.cmd_clear_color_image(
                    cb,
                    self.pool.image(t.radiance).image,
                    vk::ImageLayout::GENERAL,
                    &clear,
                    &[range],
                )
            };
        }
        full_barrier(&core, cb);
        if p.capture {
            let (w, h) = (self.config.width, self.config.height);
            for (img, buf) in [
                (t.radiance, t.staging_radiance),
                (t.albedo, t.staging_albedo),
                (t.normal, t.staging_normal),
                (t.position, t.staging_position),
                (t.sun_shadow, t.staging_shadow),
                (t.sky_visibility, t.staging_ambient),
            ] {
                record_image_to_buffer(&core, cb, self.pool.image(img).image, w, h, self.pool.buffer(buf).buffer);
            }
            record_host_read_barrier(&core, cb);
        }
        self.ring.submit(cb)?;
        done += 1;
        progress(done, total);
        self.ring.wait_all()?;
        stats.submissions = self.ring.submissions - submissions_before;
        Ok(stats)
    }

    fn clip_range(&self, cam: &Camera) -> (f32, f32) {
        let d = (self.centre - cam.position).length();
        let r = self.extent;
        let near = (d - r).max(r * 1e-3).max(0.01);
        (near.min(0.05), d + r + 1.0)
    }

    fn record_sun_and_s(
        &self,
        cb: vk::CommandBuffer,
        res: u32,
        slot: usize,
        target: ImageId,
        p: &FrameParams,
        ce: [f32; 4],
    ) {
        let t = self.targets;
        self.shadow.record_sun(cb, &self.gpu_scene, self.pool.image(t.sun_map), res, ce, SUN_INDEX);
        full_barrier(&self.core, cb);
        let mut push = self.push_for(res, p);
        push.batch = [SUN_INDEX, 1, 0, 0];
        self.fullscreen.record_sun_shadow(cb, slot, self.pool.image(target), &push);
    }

    #[allow(clippy::too_many_arguments)]
    fn record_hemisphere_batch(
        &mut self,
        b: u64,
        first_light: u32,
        n: u32,
        res: u32,
        slot: usize,
        target: ImageId,
        p: &FrameParams,
        ce: [f32; 4],
    ) -> Result<BatchCost, RenderError> {
        let batch = self.config.batch_layers;
        let first = first_light + b as u32 * batch;
        let count = (n - b as u32 * batch).min(batch);
        let cb = self.ring.begin()?;
        full_barrier(&self.core, cb);
        let cost = self.shadow.record_batch(
            cb,
            &self.gpu_scene,
            self.pool.image(self.targets.hemisphere_maps),
            res,
            ce,
            first,
            count,
            p.path,
        );
        full_barrier(&self.core, cb);
        let mut push = self.push_for(res, p);
        push.batch = [first, count, 0, 0];
        push.weight = [sky_weight(n), 0.0, 0.0, 0.0];
        self.fullscreen.record_sky_batch(cb, slot, self.pool.image(target), b == 0, &push);
        self.ring.submit(cb)?;
        Ok(cost)
    }

    /// The shadow maps' footprint: centre and half extent.
    pub fn shadow_bounds(&self) -> (Vec3, f32) {
        (self.centre, self.extent)
    }

    /// Uses another footprint for the shadow maps (the truth render of an insertion shares
    /// the insertion's, so both project shadows identically).
    pub fn set_shadow_bounds(&mut self, centre: Vec3, extent: f32) -> Result<(), RenderError> {
        let inside = self
            .scene
            .meshes
            .iter()
            .flat_map(|m| &m.vertices)
            .all(|v| (Vec3::from(v.position) - centre).length() <= extent);
        if !(centre.is_finite() && extent.is_finite() && inside) {
            return Err(RenderError::Config("shadow bounds must contain the scene".into()));
        }
        self.centre = centre;
        self.extent = extent;
        Ok(())
    }

    /// A staging buffer's texels as f32, read in place from mapped memory.
    fn staging_f32(&self, b: BufferId) -> &[f32] {
        let bytes = self.pool.buffer(b).mapped();
        // SAFETY: staging buffers hold tightly packed f32 texels; mapped memory is aligned.
        unsafe { std::slice::from_raw_parts(bytes.as_ptr() as *const f32, bytes.len() / 4) }
    }

    /// The last captured frame's textures, read in place from the mapped staging buffers.
    pub fn read_capture(&self, p: &FrameParams) -> crate::capture::Capture {
        let t = self.targets;
        let f32s = |b: BufferId| self.staging_f32(b);
        let rgb = |b: BufferId| -> Vec<[f32; 3]> { f32s(b).chunks_exact(4).map(|c| [c[0], c[1], c[2]]).collect() };
        let position = f32s(t.staging_position);
        let normal = rgb(t.staging_normal);
        let depth = position
            .chunks_exact(4)
            .zip(&normal)
            .map(|(c, n)| if n.iter().any(|&x| x != 0.0) { c[3] } else { f32::INFINITY })
            .collect();
        crate::capture::Capture {
            width: self.config.width,
            height: self.config.height,
            radiance: rgb(t.staging_radiance),
            albedo: rgb(t.staging_albedo),
            normal,
            shadow: f32s(t.staging_shadow).to_vec(),
            ambient: f32s(t.staging_ambient).to_vec(),
            depth,
            meta: crate::capture::CaptureMeta::new(self, p),
        }
    }
}

impl Drop for Renderer {
    fn drop(&mut self) {
        // Nothing below may be destroyed while a submission still uses it.
        unsafe {
            let _ = self.core.device.device_wait_idle();
        }
    }
}

/// The object's vertices moved by `offset` must lie inside the shadow maps' sphere.
fn check_inside(vertices: &[crate::scene::Vertex], offset: Vec3, centre: Vec3, radius: f32) -> Result<(), RenderError> {
    let far = vertices.iter().map(|v| (Vec3::from(v.position) + offset - centre).length()).fold(0.0f32, f32::max);
    if far > radius {
        return Err(RenderError::Config(format!(
            "the object reaches {far:.2} from the scene's centre {centre}, outside the shadow maps' footprint (radius {radius:.2}): move it into the scene"
        )));
    }
    Ok(())
}

fn staging(pool: &mut ImagePool, name: &str, bytes: u64) -> Result<BufferId, PoolError> {
    pool.create_buffer(name, bytes, vk::BufferUsageFlags::TRANSFER_DST, MemoryLocation::GpuToCpu)
}

fn default_budget(core: &VulkanCore) -> u64 {
    let props = unsafe { core.instance.get_physical_device_memory_properties(core.physical_device) };
    let largest = props.memory_heaps_as_slice().iter().map(|h| h.size).max().unwrap_or(1 << 30);
    largest / 4 * 3
}

/// Moves every render target (not the material textures, uploaded already) from UNDEFINED to GENERAL, once.
fn initial_layouts(core: &VulkanCore, pool: &ImagePool, ring: &mut CommandRing) -> Result<(), SubmitError> {
    let cb = ring.begin()?;
    let barriers: Vec<vk::ImageMemoryBarrier> = pool
        .images()
        .filter(|i| {
            i.desc
                .usage
                .intersects(vk::ImageUsageFlags::COLOR_ATTACHMENT | vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT)
        })
        .map(|i| {
            let aspect = if i.desc.is_depth() { vk::ImageAspectFlags::DEPTH } else { vk::ImageAspectFlags::COLOR };
            vk::ImageMemoryBarrier::default()
                .image(i.image)
                .old_layout(vk::ImageLayout::UNDEFINED)
                .new_layout(vk::ImageLayout::GENERAL)
                .dst_access_mask(vk::AccessFlags::MEMORY_READ | vk::AccessFlags::MEMORY_WRITE)
                .subresource_range(vk::ImageSubresourceRange {
                    aspect_mask: aspect,
                    base_mip_level: 0,
                    level_count: 1,
                    base_array_layer: 0,
                    layer_count: i.desc.layers,
                })
        })
        .collect();
    unsafe {
        core.device.cmd_pipeline_barrier(
            cb,
            vk::PipelineStageFlags::TOP_OF_PIPE,
            vk::PipelineStageFlags::ALL_COMMANDS,
            vk::DependencyFlags::empty(),
            &[],
            &[],
            &barriers,
        )
    };
    let v = ring.submit(cb)?;
    ring.wait(v)
}

/// The object to insert: its mesh in world space at its initial place, and its albedo.
#[derive(Clone, Debug)]
pub struct InsertObject {
    pub mesh: crate::scene::Mesh,
    pub albedo: [f32; 3],
}

/// Counters of one insertion frame: which shadow maps were (re-)rendered.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct InsertStats {
    pub scene_map_layers: u64,
    pub object_map_layers: u64,
    pub submissions: u64,
}

/// Textures of the after view (scene + object), read back from the pool.
#[derive(Clone, Debug)]
pub struct InsertCapture {
    pub albedo: Vec<[f32; 3]>,
    pub normal: Vec<[f32; 3]>,
    /// World position of each pixel (background: zero).
    pub position: Vec<[f32; 3]>,
    /// Pixel shows the inserted object.
    pub is_object: Vec<bool>,
    pub s_before: Vec<f32>,
    pub s_after: Vec<f32>,
    pub c_before: Vec<f32>,
    pub c_after: Vec<f32>,
    /// Thesis-style sky term (1/N) sum V_i without the cosine, before and after.
    pub c_flat_before: Vec<f32>,
    pub c_flat_after: Vec<f32>,
}

struct InsertTargets {
    scene_maps: ImageId,
    object_maps: ImageId,
    scene_sun: ImageId,
    object_sun: ImageId,
    /// Resolution of the cached hemisphere maps (soft sky shadows need less than the sun).
    cache_res: u32,
    albedo: ImageId,
    normal: ImageId,
    position: ImageId,
    depth: ImageId,
    vis0: ImageId,
    vis1: ImageId,
    staging_albedo: BufferId,
    staging_normal: BufferId,
    staging_position: BufferId,
    staging_vis0: BufferId,
    staging_vis1: BufferId,
}

/// Pool resources made before the pool freezes.
struct InsertParts {
    t: InsertTargets,
    object_scene: GpuScene,
    combined: GpuScene,
    combined_object_mesh: usize,
}

struct InsertState {
    pass: crate::passes::insertion::InsertionPass,
    after_view: DigitalViewPass,
    t: InsertTargets,
    object_scene: GpuScene,
    combined: GpuScene,
    combined_object_mesh: usize,
    lights: u32,
    /// The object's vertices at offset zero (its initial place).
    base: Vec<crate::scene::Vertex>,
    /// Sun direction the cached scene sun map (and the object's sun map) were rendered for.
    scene_cache: Option<Vec3>,
    /// The scene's hemisphere maps are rendered (they depend on nothing that changes).
    hemisphere_cached: bool,
    /// Offset the object maps were rendered for.
    object_at: Option<Vec3>,
    /// A frame was rendered (the staging buffers hold data).
    rendered: bool,
}

impl InsertParts {
    fn create(
        pool: &mut ImagePool,
        ring: &mut CommandRing,
        scene: &Scene,
        obj: &InsertObject,
        n: u32,
        c: &RenderConfig,
    ) -> Result<Self, RenderError> {
        let (w, h, r) = (c.width, c.height, c.shadow_res);
        let cache_res = r.min(INSERT_CACHE_RES);
        let px = w as u64 * h as u64;
        let layered = |res: u32, layers: u32| ImageDesc { per_layer_views: true, ..ImageDesc::depth(res, res, layers) };
        let t = InsertTargets {
            scene_maps: pool.create_image("scene hemisphere shadow-map cache", layered(cache_res, n))?,
            object_maps: pool.create_image("object hemisphere shadow maps", layered(cache_res, n))?,
            scene_sun: pool.create_image("scene sun map cache", ImageDesc::depth(r, r, 1))?,
            object_sun: pool.create_image("object sun map", ImageDesc::depth(r, r, 1))?,
            cache_res,
            albedo: pool.create_image("after view albedo", ImageDesc::target(w, h, ALBEDO_FORMAT))?,
            normal: pool.create_image("after view normal", ImageDesc::target(w, h, NORMAL_FORMAT))?,
            position: pool.create_image("after view position", ImageDesc::target(w, h, POSITION_FORMAT))?,
            depth: pool.create_image("after view depth buffer", ImageDesc::depth(w, h, 1))?,
            vis0: pool.create_image(
                "after view s/c before/after",
                ImageDesc::target(w, h, crate::passes::insertion::VIS_FORMAT),
            )?,
            vis1: pool.create_image(
                "after view thesis sky term",
                ImageDesc::target(w, h, crate::passes::insertion::VIS_FORMAT),
            )?,
            staging_albedo: staging(pool, "after albedo readback", px * 16)?,
            staging_normal: staging(pool, "after normal readback", px * 16)?,
            staging_position: staging(pool, "after position readback", px * 16)?,
            staging_vis0: staging(pool, "after visibility readback", px * 16)?,
            staging_vis1: staging(pool, "after thesis sky readback", px * 16)?,
        };
        let mut alone = Scene { meshes: vec![], materials: vec![], ..scene.clone() };
        alone.push_mesh("inserted object", obj.mesh.clone(), obj.albedo, None);
        let object_scene = GpuScene::upload_marked(pool, ring, &alone, 0)?;
        let mut both = scene.clone();
        let combined_object_mesh = both.meshes.len();
        both.push_mesh("inserted object", obj.mesh.clone(), obj.albedo, None);
        let combined = GpuScene::upload_marked(pool, ring, &both, combined_object_mesh)?;
        Ok(InsertParts { t, object_scene, combined, combined_object_mesh })
    }

    fn finish(
        self,
        core: Arc<VulkanCore>,
        pool: &ImagePool,
        lights: BufferId,
        obj: InsertObject,
        n: u32,
    ) -> Result<InsertState, RenderError> {
        let t = self.t;
        let pass = crate::passes::insertion::InsertionPass::new(
            core.clone(),
            &crate::passes::insertion::InsertInputs {
                albedo: pool.image(t.albedo),
                normal: pool.image(t.normal),
                position: pool.image(t.position),
                scene_maps: pool.image(t.scene_maps),
                object_maps: pool.image(t.object_maps),
                lights: pool.buffer(lights).buffer,
                scene_sun: pool.image(t.scene_sun),
                object_sun: pool.image(t.object_sun),
            },
        )?;
        let after_view = DigitalViewPass::new(core, pool, &self.combined)?;
        Ok(InsertState {
            pass,
            after_view,
            t,
            object_scene: self.object_scene,
            combined: self.combined,
            combined_object_mesh: self.combined_object_mesh,
            lights: n,
            base: obj.mesh.vertices,
            scene_cache: None,
            hemisphere_cached: false,
            object_at: None,
            rendered: false,
        })
    }
}

impl Renderer {
    /// Renders the after view with the object moved by `offset` from its initial place: the
    /// scene's maps come from the cache (rendered only when the sun changes), the object's maps
    /// are re-rendered only when it moves. `p.lights` must be the count given to `with_object`.
    pub fn render_insert(&mut self, p: &FrameParams, offset: Vec3) -> Result<InsertStats, RenderError> {
        let Some(ins) = self.insert.as_ref() else {
            return Err(RenderError::Config(
                "this renderer was not made with an object (Renderer::with_object)".into(),
            ));
        };
        if p.lights != ins.lights {
            return Err(RenderError::Config(format!(
                "insertion was set up for {} lights, frame asks for {}",
                ins.lights, p.lights
            )));
        }
        if !offset.is_finite() {
            return Err(RenderError::Config("object offset must be finite".into()));
        }
        if !(1..=MAX_LIGHTS).contains(&p.ref_lights) {
            return Err(RenderError::Config(format!("ref-lights {} must be within 1..={MAX_LIGHTS}", p.ref_lights)));
        }
        if !p.sun_direction.is_finite() || p.sun_direction.length() < 1e-6 {
            return Err(RenderError::Config("the sun direction must be finite and non-zero".into()));
        }
        check_inside(&ins.base, offset, self.centre, self.extent / 1.02)?;
        self.ring.wait_all()?;
        let sun = p.sun_direction.normalize();
        self.write_lights(sun, p.lights, p.ref_lights);
        let ins = self.insert.as_mut().expect("checked");
        let moved = ins.object_at != Some(offset);
        if moved {
            // The device is idle: rewrite the object's vertices in place in both (host-visible)
            // vertex buffers, with no allocation.
            let vsize = std::mem::size_of::<crate::scene::Vertex>();
            let first = ins.combined.mesh_first_vertex[ins.combined_object_mesh] * vsize;
            let n = ins.base.len();
            for (buffer, start) in [(ins.object_scene.vertex_buffer_id, 0), (ins.combined.vertex_buffer_id, first)] {
                let bytes = &mut self.pool.buffer_mut(buffer).mapped_mut()[start..start + n * vsize];
                // SAFETY: the range holds n Vertex records (repr(C) plain data) at a 4-aligned offset
                // of mapped memory, and no GPU work is in flight.
                let dst = unsafe { std::slice::from_raw_parts_mut(bytes.as_mut_ptr() as *mut crate::scene::Vertex, n) };
                for (d, v) in dst.iter_mut().zip(&ins.base) {
                    *d = crate::scene::Vertex { position: (Vec3::from(v.position) + offset).into(), ..*v };
                }
            }
        }
        let ins = self.insert.as_ref().expect("checked");
        let core = self.core.clone();
        let mut stats = InsertStats::default();
        let before = self.ring.submissions;
        let ce = [self.centre.x, self.centre.y, self.centre.z, self.extent];
        let res = self.config.shadow_res;
        let cres = ins.t.cache_res;
        let cb = self.ring.begin()?;
        full_barrier(&core, cb);
        // Hemisphere maps depend only on geometry: the scene's once, the object's per move. Sun
        // maps depend on the sun too. Layer counts include sun maps.
        let sun_changed = ins.scene_cache != Some(sun);
        if sun_changed {
            self.shadow.record_sun(cb, &self.gpu_scene, self.pool.image(ins.t.scene_sun), res, ce, SUN_INDEX);
            stats.scene_map_layers += 1;
        }
        if !ins.hemisphere_cached {
            let maps = self.pool.image(ins.t.scene_maps);
            let cost =
                self.shadow.record_batch(cb, &self.gpu_scene, maps, cres, ce, 1, ins.lights, ShadowPath::Layered);
            stats.scene_map_layers += cost.layers;
        }
        if moved || sun_changed {
            self.shadow.record_sun(cb, &ins.object_scene, self.pool.image(ins.t.object_sun), res, ce, SUN_INDEX);
            stats.object_map_layers += 1;
        }
        if moved {
            let maps = self.pool.image(ins.t.object_maps);
            let cost =
                self.shadow.record_batch(cb, &ins.object_scene, maps, cres, ce, 1, ins.lights, ShadowPath::Layered);
            stats.object_map_layers += cost.layers;
        }
        full_barrier(&core, cb);
        let targets = DigitalViewTargets {
            albedo: self.pool.image(ins.t.albedo),
            normal: self.pool.image(ins.t.normal),
            position: self.pool.image(ins.t.position),
            depth: self.pool.image(ins.t.depth),
        };
        self.record_view(cb, &ins.after_view, &ins.combined, &targets, &p.camera);
        full_barrier(&core, cb);
        let (hemi_offset, hemi_bias) = self.shadow_offsets(cres);
        let (sun_offset, sun_bias) = self.shadow_offsets(res);
        let push = crate::passes::insertion::InsertPush {
            centre_extent: ce,
            shadow: [1.0, hemi_offset, hemi_bias, 0.0],
            batch: [ins.lights, 0, 0, 0],
            weight: [sky_weight(ins.lights), sun_offset, sun_bias, 0.0],
            ..Default::default()
        };
        ins.pass.record(cb, self.pool.image(ins.t.vis0), self.pool.image(ins.t.vis1), &push);
        full_barrier(&core, cb);
        let (w, h) = (self.config.width, self.config.height);
        for (img, buf) in [
            (ins.t.albedo, ins.t.staging_albedo),
            (ins.t.normal, ins.t.staging_normal),
            (ins.t.position, ins.t.staging_position),
            (ins.t.vis0, ins.t.staging_vis0),
            (ins.t.vis1, ins.t.staging_vis1),
        ] {
            record_image_to_buffer(&core, cb, self.pool.image(img).image, w, h, self.pool.buffer(buf).buffer);
        }
        record_host_read_barrier(&core, cb);
        self.ring.submit(cb)?;
        self.ring.wait_all()?;
        let ins = self.insert.as_mut().expect("checked");
        ins.scene_cache = Some(sun);
        ins.hemisphere_cached = true;
        ins.object_at = Some(offset);
        ins.rendered = true;
        stats.submissions = self.ring.submissions - before;
        Ok(stats)
    }

    /// The last insertion frame's after-view textures.
    pub fn read_insert(&self) -> Option<InsertCapture> {
        let ins = self.insert.as_ref().filter(|i| i.rendered)?;
        let f32s = |b: BufferId| self.staging_f32(b);
        let albedo4 = f32s(ins.t.staging_albedo);
        let v0 = f32s(ins.t.staging_vis0);
        let v1 = f32s(ins.t.staging_vis1);
        let pick = |v: &[f32], k: usize| v.chunks_exact(4).map(|c| c[k]).collect::<Vec<f32>>();
        Some(InsertCapture {
            albedo: albedo4.chunks_exact(4).map(|c| [c[0], c[1], c[2]]).collect(),
            normal: f32s(ins.t.staging_normal).chunks_exact(4).map(|c| [c[0], c[1], c[2]]).collect(),
            position: f32s(ins.t.staging_position).chunks_exact(4).map(|c| [c[0], c[1], c[2]]).collect(),
            is_object: albedo4.chunks_exact(4).map(|c| c[3] > 1.5).collect(),
            s_before: pick(v0, 0),
            s_after: pick(v0, 1),
            c_before: pick(v0, 2),
            c_after: pick(v0, 3),
            c_flat_before: pick(v1, 0),
            c_flat_after: pick(v1, 1),
        })
    }
}
