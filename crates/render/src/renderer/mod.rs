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
mod capture_slots;
mod context;
mod insertion;
mod loop_bounce;
mod params;
mod realtime;
pub mod sky_candidates;
mod twin_bvh;
mod views;

pub use bounce::{BounceConfig, BounceRenderer, BounceStep, SkyOrders};
pub use capture_slots::{CaptureMemory, CapturePath, CapturePathChoice, CaptureSettings};
pub use context::RenderContext;
pub use insertion::{InsertCapture, InsertObject, InsertRenderer, InsertStats, INSERT_CACHE_RES};
pub use loop_bounce::{BounceCounters, LoopBounceSettings};
pub use params::{FrameParams, FrameStats, RenderConfig, RenderError, SunVisibility, FRAMES_IN_FLIGHT, MAX_VIEW_SIDE};
pub use realtime::{BounceCache, FrameInputs, LoopFrame, LoopRenderer};
pub(crate) use twin_bvh::twin_occluders;
pub use views::capture_meta;

use glam::Vec3;
use std::sync::Arc;
use sunsky_gpu::formats::Rgba;
use sunsky_gpu::pool::{ImagePool, PoolStats};
use sunsky_gpu::vk::VulkanCore;
use sunsky_io::capture::Capture;
use sunsky_io::scene::Scene;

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

    /// Each sky candidate's lanes of the last captured frame (`RenderConfig::sky_candidates`,
    /// in its order): `[c]` for the uniform sky, `[c under green's, red's, blue's shape]` for a
    /// shaped one, each the bits of a frame under that sky alone. None without candidates.
    pub fn read_sky_candidates(&self) -> Option<Vec<Vec<Vec<f32>>>> {
        self.views.read_sky_candidates(&self.ctx)
    }

    /// The last captured frame's world positions (the digital view's G-buffer), row-major;
    /// background pixels hold zeros.
    pub fn read_positions(&self) -> Vec<[f32; 3]> {
        self.ctx.pool.texels(self.views.t.staging_position).iter().map(|c| c.rgb()).collect()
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
