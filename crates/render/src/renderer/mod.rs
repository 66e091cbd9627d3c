//! The renderer: the digital view (albedo, normal, depth, sun shadow `s`, sky visibility `c`)
//! and the camera view (radiance at an independently chosen reference fidelity) of one scene,
//! and, when asked for, an inserted object and the real-time loop's frames.
//!
//! It is composed of owners, each holding its own passes and targets:
//! - `context::RenderContext`: the pool, the command ring, the scene on the GPU, the light
//!   records, the shadow pass, the shadow maps' footprint: what every part records with;
//! - `views::Views`: the digital and camera views (`Renderer`);
//! - `insertion::Insertion`: the after view and its visibilities (`InsertRenderer` = an
//!   insertion + a `Renderer`);
//! - `realtime::Realtime`: the loop's composite and capture targets (`LoopRenderer` = the loop's
//!   parts + an `InsertRenderer`).
//!
//! Each composed type is a thin recorder over its parts. Every pool object is created before
//! the pool freezes (`context::ContextBuilder`), so nothing is allocated per frame.
//!
//! Drop order: each composed renderer first waits for the context ring's last timeline value
//! (only its own work: other renderers on the same core keep running), then its fields drop in
//! declaration order, outermost part first: the loop's passes, the insertion's passes, the
//! views' passes, then the context (shadow pass, ring, pool, and the core's `Arc` last).

mod bounce;
mod context;
mod insertion;
mod loop_bounce;
mod realtime;
mod views;

pub use bounce::{BounceConfig, BounceRenderer, BounceStep};
pub use context::RenderContext;
pub use insertion::{InsertCapture, InsertObject, InsertRenderer, InsertStats, INSERT_CACHE_RES};
pub use loop_bounce::{BounceCounters, LoopBounceSettings};
pub use realtime::{
    BounceCache, CaptureMemory, CapturePath, CapturePathChoice, CaptureSettings, FrameInputs, LoopFrame, LoopRenderer,
};

use sunsky_io::capture::Capture;
use sunsky_gpu::gpu_scene::UploadError;
use sunsky_gpu::passes::shadow::ShadowPath;
use sunsky_gpu::pool::{ImagePool, PoolError, PoolStats};
use sunsky_gpu::readback::SubmitError;
use sunsky_io::scene::{Camera, Scene};
use sunsky_io::settings::{self, SettingError};
use sunsky_gpu::vk::VulkanCore;
use ash::vk;
use glam::Vec3;
use sunsky_model::Light;
use std::sync::Arc;

/// Frames in flight of the real-time loop (its command buffers and per-frame sun records).
pub const FRAMES_IN_FLIGHT: u32 = 3;

#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("invalid render setting: {0}")]
    Config(String),
    /// A setting out of range (`settings`): the caller's argument, named.
    #[error("invalid render setting: {0}")]
    Setting(#[from] SettingError),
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
    /// Also make the two targets (and staging buffers) that red's and blue's sky visibility
    /// take under a shaped sky (`ShapeChannel::GreenRedBlue`). Only the estimate's digital view
    /// (`photo::digital_view`) asks: other renderers would carry them unused.
    pub three_channel_sky: bool,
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
            three_channel_sky: false,
        }
    }
}

impl RenderConfig {
    /// The checks every caller shares (the CLI and the C ABI call it before a device starts).
    pub fn check(&self) -> Result<(), SettingError> {
        for (field, v) in [("width", self.width), ("height", self.height)] {
            if !(1..=8192).contains(&v) {
                let m = format!("image size {}x{} must be within 1..=8192 a side", self.width, self.height);
                return Err(SettingError::new(field, m));
            }
        }
        settings::within("shadow_res", "shadow-res", self.shadow_res, 16, 8192)?;
        settings::within("ref_shadow_res", "ref-shadow-res", self.ref_shadow_res, 16, 8192)?;
        if !self.shadow_bias.is_finite() {
            return Err(SettingError::new(
                "shadow_bias",
                format!("shadow bias multiplier {} must be finite", self.shadow_bias),
            ));
        }
        settings::within("shadow_bias", "shadow bias multiplier", self.shadow_bias, 0.0, 64.0)?;
        settings::within("batch_layers", "batch layers", self.batch_layers, 1, 2048)?;
        Ok(())
    }
}

/// Per-frame parameters (may change every frame without any allocation).
#[derive(Clone, Debug, PartialEq)]
pub struct FrameParams {
    pub camera: Camera,
    pub sun_direction: Vec3,
    /// The light the camera view is rendered with.
    pub light: Light,
    /// Hemisphere lights of the digital view.
    pub lights: u32,
    /// Hemisphere lights of the camera view (reference fidelity).
    pub ref_lights: u32,
    pub path: ShadowPath,
    /// Render the camera view (reference fidelity) too.
    pub camera_view: bool,
    /// Copy the captured textures into the staging buffers.
    pub capture: bool,
    /// The sky's shape (`sunsky_model::sky`): the hemisphere lights' weights.
    pub sky: sunsky_model::sky::SkyModel,
    /// Whose shape weights them (the luminance's, or one channel's: `digital_view`).
    pub sky_channel: sunsky_model::sky::ShapeChannel,
    /// Where the sky's shape has its sun (None: at `sun_direction`). The real-time loop keeps
    /// the scene's while its sun moves: its static caches hold the sky of one sun.
    pub sky_sun: Option<Vec3>,
}

impl FrameParams {
    pub fn from_scene(scene: &Scene, ref_lights: u32) -> Self {
        FrameParams {
            camera: scene.camera,
            sun_direction: scene.sun_direction,
            light: scene.light,
            lights: scene.lights,
            ref_lights,
            path: ShadowPath::Layered,
            camera_view: true,
            capture: true,
            sky: scene.sky,
            sky_channel: sunsky_model::sky::ShapeChannel::Luminance,
            sky_sun: None,
        }
    }

    pub fn check(&self) -> Result<(), SettingError> {
        settings::lights("lights", self.lights)?;
        settings::lights("ref_lights", self.ref_lights)?;
        settings::irradiance("la", self.light.la)?;
        settings::irradiance("ld", self.light.ld)?;
        settings::direction("sun_direction", self.sun_direction)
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

/// The digital and camera views of one scene.
///
/// Drop: waits for the ring's last value, then the views' passes, then the context.
pub struct Renderer {
    views: views::Views,
    ctx: RenderContext,
}

impl Drop for Renderer {
    fn drop(&mut self) {
        self.ctx.ring.wait_before_drop();
    }
}

impl Renderer {
    pub fn new(core: Arc<VulkanCore>, scene: Scene, config: RenderConfig) -> Result<Self, RenderError> {
        let mut b = context::ContextBuilder::new(core, scene, config)?;
        let targets = views::ViewTargets::create(&mut b)?;
        Self::finish(b, targets)
    }

    /// Freezes `b`'s pool (every part has added its targets) and builds the views' passes.
    fn finish(b: context::ContextBuilder, targets: views::ViewTargets) -> Result<Self, RenderError> {
        let ctx = b.freeze()?;
        let views = views::Views::new(&ctx, targets)?;
        Ok(Renderer { views, ctx })
    }

    /// Renders one frame; `progress(done, total)` is called as submissions are recorded.
    pub fn render_frame(
        &mut self,
        p: &FrameParams,
        progress: &mut dyn FnMut(u64, u64),
    ) -> Result<FrameStats, RenderError> {
        self.views.render_frame(&mut self.ctx, p, progress)
    }

    /// The sun shadow `s` of the digital view under `p.sun_direction` (and `p`'s camera), on
    /// the G-buffer `render_frame` left: only the sun map and `s` are rendered. The sun search
    /// (`sun_search`) scores candidate directions with it.
    pub fn render_sun_shadow(&mut self, p: &FrameParams) -> Result<Vec<f32>, RenderError> {
        self.views.render_sun_shadow(&mut self.ctx, p)
    }

    /// The last captured frame's textures, read in place from the mapped staging buffers.
    pub fn read_capture(&self, p: &FrameParams) -> Capture {
        self.views.read_capture(&self.ctx, p)
    }

    /// Red's and blue's sky visibilities of the last frame rendered with `sky_channel =
    /// ShapeChannel::GreenRedBlue` (c holds green's); None where the renderer was made without
    /// `RenderConfig::three_channel_sky`. Stale after a frame rendered otherwise or without capture.
    pub fn read_sky_red_blue(&self) -> Option<[Vec<f32>; 2]> {
        self.views.read_sky_red_blue(&self.ctx)
    }

    /// The last captured frame's world positions (the digital view's G-buffer), row-major;
    /// background pixels hold zeros.
    pub fn read_positions(&self) -> Vec<[f32; 3]> {
        self.ctx.pool.texels(self.views.t.staging_position).iter().map(|c| [c[0], c[1], c[2]]).collect()
    }

    pub fn core(&self) -> &Arc<VulkanCore> {
        &self.ctx.core
    }
    pub fn scene(&self) -> &Scene {
        &self.ctx.scene
    }
    pub fn config(&self) -> &RenderConfig {
        &self.ctx.config
    }
    pub fn pool(&self) -> &ImagePool {
        &self.ctx.pool
    }
    pub fn pool_stats(&self) -> PoolStats {
        self.ctx.pool_stats()
    }
    /// (submissions, host waits) of the command ring since creation.
    pub fn ring_counts(&self) -> (u64, u64) {
        (self.ctx.ring.submissions, self.ctx.ring.host_waits)
    }

    /// The shadow maps' footprint: centre and half extent.
    pub fn shadow_bounds(&self) -> (Vec3, f32) {
        (self.ctx.centre, self.ctx.extent)
    }

    /// Uses another footprint for the shadow maps (the truth render of an insertion shares
    /// the insertion's, so both project shadows identically).
    pub fn set_shadow_bounds(&mut self, centre: Vec3, extent: f32) -> Result<(), RenderError> {
        self.ctx.set_shadow_bounds(centre, extent)
    }
}
