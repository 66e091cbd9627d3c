//! What a renderer is made with (`RenderConfig`, fixed for its life), what one frame is
//! rendered with (`FrameParams`, free to change every frame), what a frame counted
//! (`FrameStats`), and how a renderer fails (`RenderError`).

use ash::vk;
use glam::Vec3;
use sunsky_gpu::gpu_scene::UploadError;
use sunsky_gpu::passes::shadow::ShadowPath;
use sunsky_gpu::pool::PoolError;
use sunsky_gpu::pool::TransientPool;
use sunsky_gpu::readback::SubmitError;
use sunsky_io::scene::{Camera, Scene};
use sunsky_io::settings::{self, SettingError};
use sunsky_model::Light;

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
    /// Also make the targets of the sky visibility under each of these skies at once
    /// (`renderer::sky_candidates`; photo mode's `--sky auto`): its frames render these
    /// instead of c. Empty: none.
    pub sky_candidates: Vec<sunsky_model::sky::SkyModel>,
    /// Take the pool's resources from this cache and give them back at drop (photo mode: its
    /// renderers share one; `sunsky_gpu::pool::TransientPool`). None: the pool makes and destroys its own.
    pub transients: Option<TransientPool>,
    /// Time every phase into this clock (`crate::timings`: each phase submitted on its own and
    /// waited for). None: nothing is measured, and submissions overlap as usual.
    pub timings: Option<crate::timings::PhaseClock>,
    /// Photo mode's twin-bake cache (`crate::bake`): the digital view's twin part and
    /// sun part are taken from it where it has them, and kept in it. None: always rendered.
    pub bakes: Option<crate::bake::BakeCache>,
    /// Photo mode's bounce light gathered order by order, after each bounce
    /// (`BounceRenderer::gather_orders_each`), as before every order was gathered at once: the
    /// photo benchmark's earlier path. The same bits either way.
    pub gather_each_order: bool,
    /// Photo mode's `--sky auto` candidates rendered one by one, each its own digital view, as
    /// before they shared one frame and one bounce bake (`photo::sky_views`): the photo
    /// benchmark's earlier path. The same bits either way.
    pub sky_candidates_each: bool,
    /// How photo mode's digital view (`photo::digital_view`) takes the sun visibility `s`:
    /// the shadow map's, or a shadow ray per sample against the twin's triangles.
    pub sun_visibility: SunVisibility,
}

/// Where a digital view's sun visibility `s` comes from (and the bounce maps' surfels', in a
/// `BounceConfig`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SunVisibility {
    /// The sun's shadow map (the real-time loop's, and sunsky's own camera view's).
    #[default]
    ShadowMap,
    /// A shadow ray per sample against the twin's triangles (`sunsky_model::ray_cast`):
    /// the shadows a path tracer, or the world, casts. Photo mode only.
    Rays,
}

impl std::str::FromStr for SunVisibility {
    type Err = String;
    /// `--sun-visibility`'s spelling: `rays` or `shadow-map`.
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "rays" => Ok(SunVisibility::Rays),
            "shadow-map" => Ok(SunVisibility::ShadowMap),
            _ => Err(format!("'{s}': must be rays or shadow-map")),
        }
    }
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
            sky_candidates: vec![],
            transients: None,
            timings: None,
            bakes: None,
            gather_each_order: false,
            sky_candidates_each: false,
            sun_visibility: SunVisibility::ShadowMap,
        }
    }
}

/// Largest side of a rendered view (the image formats' limit on lavapipe and most devices).
pub const MAX_VIEW_SIDE: u32 = 8192;

impl RenderConfig {
    /// The checks every caller shares (the CLI and the C ABI call it before a device starts).
    pub fn check(&self) -> Result<(), SettingError> {
        for (field, v) in [("width", self.width), ("height", self.height)] {
            if !(1..=MAX_VIEW_SIDE).contains(&v) {
                let m = format!("image size {}x{} must be within 1..={MAX_VIEW_SIDE} a side", self.width, self.height);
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
    /// Render the digital view's sky visibility `c` (its hemisphere batches). false: the
    /// G-buffer and `s` only, `c` cleared to 0 (photo mode's twin bake holds `c`: a new sun
    /// costs `s` alone). Not with `ShapeChannel::GreenRedBlue`.
    pub sky_visibility: bool,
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
            sky_visibility: true,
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
