//! What every part of a renderer records with: the pool (every target and staging buffer), the
//! command ring and its timeline semaphore, the scene on the GPU, its light records, the
//! shadow pass and the shadow maps' footprint. The parts (`Views`, `Insertion`, `Realtime`)
//! each own their passes and targets and record through this.
//!
//! Set-up is two steps, because the pool freezes before any pass exists: `ContextBuilder::new`
//! makes the pool, the ring, the scene's buffers and the light records; each part then adds
//! its targets to `builder.pool`; `ContextBuilder::freeze` freezes the pool, moves every target
//! to GENERAL once and builds the shadow pass.
//!
//! Drop: `RenderContext::drop` waits for its ring's last timeline value (not the whole device:
//! other renderers and loops on the same core keep running), then the fields drop in
//! declaration order: the shadow pass, the ring (command pool, semaphore), the pool (views,
//! images, buffers, memory), the core's `Arc`. The parts that use this context are dropped
//! before it (they are declared before it in every renderer), after the same wait.

use super::{RenderConfig, RenderError, FRAMES_IN_FLIGHT};
use ash::vk;
use glam::Vec3;
use gpu_allocator::MemoryLocation;
use std::cell::RefCell;
use std::sync::Arc;
use sunsky_gpu::gpu_scene::GpuScene;
use sunsky_gpu::passes::digital_view::{DigitalViewPass, DigitalViewTargets};
use sunsky_gpu::passes::fullscreen::{FullscreenPush, LIGHT_WINDOW, LIGHT_WINDOW_BYTES};
use sunsky_gpu::passes::shadow::ShadowPass;
use sunsky_gpu::passes::sync::{Resource, Tracker, Use};
use sunsky_gpu::pool::ImageId;
use sunsky_gpu::pool::{BufferId, ImagePool, PoolStats};
use sunsky_gpu::readback::{CommandRing, SubmitError};
use sunsky_gpu::vk::VulkanCore;
use sunsky_io::scene::{Camera, Scene};
use sunsky_model::hemisphere::MAX_LIGHTS;
use sunsky_model::hemisphere::{hemisphere_directions, light_basis, light_basis_weighted, LightGpu};
use sunsky_model::sky::{ShapeChannel, SkyModel};

/// The light buffer's layout: record `SUN_INDEX` is the sun, then the digital view's N lights
/// (from 1), then the camera view's M lights (from 1 + N), and from `FRAME_SUN_BASE` one sun per
/// frame in flight of the real-time loop (each frame rewrites only its own).
pub const SUN_INDEX: u32 = 0;
pub const FRAME_SUN_BASE: u32 = 1 + 2 * MAX_LIGHTS;
/// Command buffers of a renderer's set-up ring (the loop's frames have a ring of their own).
const RING_SLOTS: usize = 3;
/// The records, and a whole light window past the last (a sky pass's window starts at or
/// before its first light: `FullscreenPasses`).
const LIGHT_SLOTS: u64 = FRAME_SUN_BASE as u64 + FRAMES_IN_FLIGHT as u64 + LIGHT_WINDOW as u64;

/// `bytes` of `what` as one uniform range: an error naming the device's limit where it is
/// smaller (Vulkan guarantees 16 KiB; desktop and mobile devices, lavapipe included, have 64 KiB
/// or more).
pub(super) fn uniform_range(core: &VulkanCore, what: &str, bytes: u64) -> Result<(), RenderError> {
    let most = core.limits.max_uniform_buffer_range as u64;
    if bytes > most {
        return Err(RenderError::Config(format!(
            "{what} needs a uniform range of {bytes} bytes; the device's maxUniformBufferRange is {most}"
        )));
    }
    Ok(())
}

/// The pool, ring and scene of a renderer before the pool freezes.
/// The ring is declared before the pool: on a failure during set-up, it drops (and waits for
/// its submissions) before the pool's objects are destroyed.
pub(super) struct ContextBuilder {
    pub ring: CommandRing,
    pub pool: ImagePool,
    gpu_scene: GpuScene,
    lights: BufferId,
    core: Arc<VulkanCore>,
    config: RenderConfig,
    scene: Scene,
}

impl ContextBuilder {
    pub fn new(core: Arc<VulkanCore>, scene: Scene, config: RenderConfig) -> Result<Self, RenderError> {
        config.check()?;
        if config.batch_layers > core.limits.max_image_array_layers {
            return Err(RenderError::Config(format!(
                "batch of {} layers exceeds the device's maxImageArrayLayers {}",
                config.batch_layers, core.limits.max_image_array_layers
            )));
        }
        uniform_range(&core, "the sky passes' light window", LIGHT_WINDOW_BYTES)?;
        let budget = config.pool_budget.unwrap_or_else(|| default_budget(&core));
        let mut pool = ImagePool::with_transients(core.clone(), budget, config.transients.clone());
        let mut ring = CommandRing::new(core.clone(), RING_SLOTS)?;
        let lights = pool.create_buffer(
            "light records",
            LIGHT_SLOTS * std::mem::size_of::<LightGpu>() as u64,
            vk::BufferUsageFlags::STORAGE_BUFFER | vk::BufferUsageFlags::UNIFORM_BUFFER,
            MemoryLocation::CpuToGpu,
        )?;
        // Every record defined, written or not: lavapipe's uniform gathers load for every lane,
        // the inactive ones included, so a window's unwritten records are read (and their
        // values unused); valgrind (ci/c-host) reports uninitialised memory otherwise.
        pool.buffer_mut(lights).mapped_mut().fill(0);
        let gpu_scene = GpuScene::upload(&mut pool, &mut ring, &scene)?;
        Ok(ContextBuilder { pool, ring, gpu_scene, lights, core, config, scene })
    }

    pub fn core(&self) -> &Arc<VulkanCore> {
        &self.core
    }
    pub fn config(&self) -> &RenderConfig {
        &self.config
    }
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// Freezes the pool, moves every target to GENERAL once, builds the shadow pass.
    pub fn freeze(mut self) -> Result<RenderContext, RenderError> {
        self.pool.freeze();
        initial_layouts(&self.core, &self.pool, &mut self.ring)?;
        let shadow = ShadowPass::new(self.core.clone(), self.pool.buffer(self.lights).buffer)?;
        // Shadow maps cover the scene's bounding sphere only (a little larger, so PCF never
        // reads outside the rendered corner): the camera view, the digital view and the
        // estimate do not depend on where an inserted object is, and an object must stay
        // inside this footprint (the insertion checks it on every move).
        let (centre, radius) = self.scene.bounding_sphere();
        Ok(RenderContext {
            shadow,
            ring: self.ring,
            gpu_scene: self.gpu_scene,
            pool: self.pool,
            core: self.core,
            lights: self.lights,
            config: self.config,
            scene: self.scene,
            centre,
            extent: radius * 1.02,
            lights_written: None,
            sync: RefCell::new(Tracker::new(32)),
        })
    }
}

pub struct RenderContext {
    pub(super) shadow: ShadowPass,
    pub(super) ring: CommandRing,
    /// The scene's buffers and textures (handles into the pool; no Vulkan objects of its own).
    pub(super) gpu_scene: GpuScene,
    pub(super) pool: ImagePool,
    pub(super) core: Arc<VulkanCore>,
    pub(super) lights: BufferId,
    pub(super) config: RenderConfig,
    pub(super) scene: Scene,
    /// Shadow-map footprint: the centre and half extent every light's projection covers.
    pub(super) centre: Vec3,
    pub(super) extent: f32,
    /// Light-buffer contents last written: (sun, N, M).
    lights_written: Option<(Vec3, u32, u32, SkyModel, ShapeChannel, Vec3)>,
    /// The barriers of everything recorded with this context but the loop's frames (which
    /// have a tracker of their own: `Realtime`), from each pass's declared uses
    /// (`passes::sync`). Its state runs across submissions: the one queue orders them.
    pub(super) sync: RefCell<Tracker>,
}

impl RenderContext {
    /// `[centre, extent]`, as the shaders take the footprint.
    pub(super) fn centre_extent(&self) -> [f32; 4] {
        [self.centre.x, self.centre.y, self.centre.z, self.extent]
    }

    pub fn pool_stats(&self) -> PoolStats {
        self.pool.stats()
    }

    /// Writes the sun, N and M light records (once per change), each hemisphere light weighted
    /// by `sky`'s shape of `channel` with its sun towards `sky_sun` (`sunsky_model::sky`). The ring
    /// must be idle: the records are rewritten in place.
    pub(super) fn write_lights(
        &mut self,
        sun: Vec3,
        n: u32,
        m: u32,
        sky: SkyModel,
        channel: ShapeChannel,
        sky_sun: Vec3,
    ) {
        if self.lights_written == Some((sun, n, m, sky, channel, sky_sun)) {
            return;
        }
        let shape = sky.shape_of(sky_sun, channel);
        // Under GreenRedBlue the records carry red's and blue's shapes too, in the lanes the
        // projection leaves unused (right.w, up.w); otherwise those lanes stay 0.
        let red_blue = (channel == ShapeChannel::GreenRedBlue)
            .then(|| [sky.shape_of(sky_sun, ShapeChannel::Rgb(0)), sky.shape_of(sky_sun, ShapeChannel::Rgb(2))]);
        let weighted = |d: Vec3| {
            let mut record = light_basis_weighted(d, shape.factor(d));
            if let Some([red, blue]) = &red_blue {
                record.right[3] = red.factor(d);
                record.up[3] = blue.factor(d);
            }
            record
        };
        let mut records = Vec::with_capacity((1 + n + m) as usize);
        records.push(light_basis(sun));
        records.extend(hemisphere_directions(n).into_iter().map(weighted));
        records.extend(hemisphere_directions(m).into_iter().map(weighted));
        let bytes: &[u8] = bytemuck::cast_slice(&records);
        self.pool.buffer_mut(self.lights).mapped_mut()[..bytes.len()].copy_from_slice(bytes);
        self.lights_written = Some((sun, n, m, sky, channel, sky_sun));
    }

    /// The light records no longer match what `write_lights` last wrote (the next call writes).
    pub(super) fn forget_lights(&mut self) {
        self.lights_written = None;
    }

    /// Writes record `index` alone (the loop's per-frame sun; that frame in flight is done).
    pub(super) fn write_light(&mut self, index: u32, dir: Vec3) {
        let record = light_basis(dir);
        let size = std::mem::size_of::<LightGpu>();
        let at = index as usize * size;
        self.pool.buffer_mut(self.lights).mapped_mut()[at..at + size].copy_from_slice(bytemuck::bytes_of(&record));
    }

    /// Normal offset (world units) and depth bias (depth units) for maps of `res` texels a side:
    /// 1.5 texels and one texel, so no acne on flat ground and little light leaking at contacts
    /// (see docs/architecture.md). Every shadow lookup uses these.
    pub(super) fn shadow_offsets(&self, res: u32) -> (f32, f32) {
        let texel = 2.0 * self.extent / res as f32 * self.config.shadow_bias;
        (1.5 * texel, texel / (2.0 * self.extent))
    }

    /// Push constants of a fullscreen pass reading maps rendered at `res` into images of
    /// `map_res` texels a side, under light (La, Ld, sun).
    pub(super) fn fullscreen_push(
        &self,
        res: u32,
        map_res: u32,
        la: [f32; 3],
        ld: [f32; 3],
        sun: Vec3,
    ) -> FullscreenPush {
        let (offset, bias) = self.shadow_offsets(res);
        FullscreenPush {
            centre_extent: self.centre_extent(),
            shadow: [res as f32 / map_res as f32, offset, bias, 0.0],
            batch: [0; 4],
            weight: [0.0; 4],
            la: [la[0], la[1], la[2], 0.0],
            ld: [ld[0], ld[1], ld[2], 0.0],
            sun_dir: sun.normalize().extend(0.0).into(),
        }
    }

    /// Records the view from `cam` of `scene` into `targets` with `pass`.
    pub(super) fn record_view(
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

    fn clip_range(&self, cam: &Camera) -> (f32, f32) {
        let d = (self.centre - cam.position).length();
        let r = self.extent;
        let near = (d - r).max(r * 1e-3).max(0.01);
        (near.min(0.05), d + r + 1.0)
    }

    /// Another footprint for the shadow maps: the truth render of an insertion shares the
    /// insertion's, so both project shadows identically.
    pub(super) fn set_shadow_bounds(&mut self, centre: Vec3, extent: f32) -> Result<(), RenderError> {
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
}

impl RenderContext {
    /// The uses of one pool image, by handle (what `sync::Tracker` keys on).
    pub(super) fn image(&self, id: sunsky_gpu::pool::ImageId) -> Resource {
        Resource::Image(self.pool.image(id).image)
    }

    /// The uses of readback copies (`readback::record_copy`): each image read by a transfer,
    /// each staging buffer written by one.
    pub(super) fn copy_uses(&self, copies: &[(ImageId, BufferId)]) -> (Vec<(Resource, Use)>, Vec<(Resource, Use)>) {
        let reads = copies.iter().map(|&(i, _)| (self.image(i), Use::TransferRead)).collect();
        let writes =
            copies.iter().map(|&(_, b)| (Resource::Buffer(self.pool.buffer(b).buffer), Use::TransferWrite)).collect();
        (reads, writes)
    }
}

impl Drop for RenderContext {
    fn drop(&mut self) {
        // Nothing below may be destroyed while a submission of this ring still uses it.
        self.ring.wait_before_drop();
    }
}

fn default_budget(core: &VulkanCore) -> u64 {
    // SAFETY: the physical device belongs to this live instance.
    let props = unsafe { core.instance.get_physical_device_memory_properties(core.physical_device) };
    let largest = props.memory_heaps_as_slice().iter().map(|h| h.size).max().unwrap_or(1 << 30);
    largest / 4 * 3
}

/// Moves every render target (not the material textures, uploaded already) from UNDEFINED to
/// GENERAL, once: after set-up no image changes layout.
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
    // SAFETY: `cb` is recording (from `ring.begin`); the barriers name live pool images.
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
