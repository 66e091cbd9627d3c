//! The real-time loop's bounce light (issue 17): a cache of `b_sky` and `b_sun` at every pixel
//! of the digital view (the scene alone: the camera view, the estimate's columns, the
//! composite's "before") and of the after view (with the object: the composite's "after" and
//! the object's own bounce light), from two `BounceRenderer`s that share one footprint.
//!
//! `b_sky` is static; `b_sun` depends on the sun's direction only. `setup` bakes both for the
//! first frame's sun (blocking, before the loop runs). After that, when the sun has moved more
//! than `refresh_deg` from the sun the cache holds, a refresh starts: the two renderers' bake
//! steps (`BounceRenderer::plan`: the suns' maps, direct light, bounces 2..K, the gather; the
//! M directions' maps stay) are recorded `steps_per_frame` at a time into the frames' own
//! command buffers, into the half of each gathered buffer the frames do not read. The frame
//! that records the last step reads the new half from then on (its steps come first in the
//! frame, each ends with a barrier). Nothing waits: a refresh starts only once the frame that
//! recorded the previous one's last step has completed (a non-blocking check of the frames'
//! timeline), so no frame in flight still reads the half, the sun record or the transport
//! buffers it rewrites. Each step is about the same work (`chunk_layers` surfel layers, or as
//! many points as that is texels), so a frame's cost does not depend on N, and the sky half is
//! recomputed alongside (the same numbers: the pass computes both at once).
//!
//! The cache lags the sun by the refresh's length (in frames) times the sun's speed. A refresh
//! is made for the sun extrapolated from the last frame's motion to the middle of the time the
//! result will be in use (1.5 refreshes ahead along the last frame's rotation, at most
//! `MAX_PREDICT_AHEAD_DEG`; none when the sun jumps by more than `MAX_PREDICT_DEG` a frame, as
//! at the day cycle's wrap), so that a steadily moving sun is within about half a refresh's
//! motion of the cached one. The loop's camera view carries the
//! same cached bounce light, so the loop stays sunsky's own world (its accuracy against a path
//! tracer is `sunsky eval --path-traced`'s, docs/bounce-light.md).
//!
//! Drop: both renderers wait for their own rings; the loop renderer that owns this waits for
//! its frames before (it drops first).

use super::bounce::{BounceConfig, BounceRenderer, BounceStep};
use super::{InsertObject, RenderError};
use ash::vk;
use glam::Vec3;
use std::sync::Arc;
use sunsky_gpu::vk::VulkanCore;
use sunsky_io::scene::Scene;
use sunsky_model::model::ColumnTerms;

/// How the loop computes and refreshes its bounce light.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct LoopBounceSettings {
    /// M, R and K (the loop's default is lighter than photo mode's: a refresh is spread over
    /// frames, and its length in frames is how far the cache lags the sun).
    pub config: BounceConfig,
    /// A refresh starts when the sun has moved more than this from the cached sun (degrees).
    pub refresh_deg: f32,
    /// Surfel layers per step (points per step: as many as that is texels).
    pub chunk_layers: u32,
    /// Steps recorded per frame while a refresh runs.
    pub steps_per_frame: u32,
}

impl Default for LoopBounceSettings {
    fn default() -> Self {
        LoopBounceSettings {
            config: BounceConfig { directions: 32, res: 64, bounces: 2, ..Default::default() },
            refresh_deg: 2.0,
            chunk_layers: 4,
            steps_per_frame: 1,
        }
    }
}

impl LoopBounceSettings {
    pub fn check(&self) -> Result<(), sunsky_io::settings::SettingError> {
        self.config.check()?;
        if !(self.refresh_deg.is_finite() && self.refresh_deg > 0.0 && self.refresh_deg <= 90.0) {
            return Err(sunsky_io::settings::SettingError::new(
                "bounce_refresh_deg",
                format!("bounce refresh threshold {} must be within (0, 90] degrees", self.refresh_deg),
            ));
        }
        sunsky_io::settings::within("bounce_chunk_layers", "bounce layers per step", self.chunk_layers, 1, 4096)?;
        sunsky_io::settings::within("bounce_steps_per_frame", "bounce steps per frame", self.steps_per_frame, 1, 4096)?;
        Ok(())
    }
}

/// The sun is extrapolated only while it moves less than this per frame (degrees).
const MAX_PREDICT_DEG: f32 = 5.0;
/// The extrapolation goes at most this far ahead (degrees).
const MAX_PREDICT_AHEAD_DEG: f32 = 30.0;

/// Which renderer a planned step belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Which {
    Scene,
    Object,
}

/// A refresh under way: into `half`, for `sun`, `next` steps of that half's plan recorded.
struct Refresh {
    next: usize,
    sun: Vec3,
    half: u32,
}

/// Counters of the cache (`RunReport.bounce`).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct BounceCounters {
    /// Refreshes completed.
    pub refreshes: u64,
    /// Bake steps recorded into frames.
    pub steps: u64,
    /// Frames of the last completed refresh (from its first step to its last).
    pub last_refresh_frames: u64,
    /// Angle between the sun of the last frame and the cached sun it used (degrees).
    pub lag_deg: f32,
    /// Largest such angle so far.
    pub max_lag_deg: f32,
    /// Frames a due refresh waited for a pending capture to release the half it rewrites.
    pub postponed: u64,
}

pub(super) struct LoopBounce {
    scene: BounceRenderer,
    object: BounceRenderer,
    settings: LoopBounceSettings,
    /// The half frames read, and the sun it was made for.
    current: u32,
    cached_sun: Vec3,
    refresh: Option<Refresh>,
    /// A refresh's steps into half 0 and into half 1, both renderers: the same every time (only
    /// the sun changes), so made once per bake, not on the render thread at each refresh.
    plans: [Vec<(Which, BounceStep)>; 2],
    /// Timeline value of the frame that recorded the last refresh's last step, and the first.
    last_step_frame: u64,
    first_step_frame: u64,
    pub(super) counters: BounceCounters,
    /// The sun of the last frame recorded (for the extrapolation).
    last_sun: Option<Vec3>,
    /// Points per half (= the frame's pixels).
    pixels: u32,
}

impl LoopBounce {
    pub(super) fn new(
        core: Arc<VulkanCore>,
        scene: &Scene,
        object: &InsertObject,
        settings: LoopBounceSettings,
        (width, height): (u32, u32),
    ) -> Result<Self, RenderError> {
        settings.check()?;
        let pixels = width * height;
        let mut s =
            BounceRenderer::with_halves(core.clone(), scene.clone(), settings.config, pixels as usize, None, 2, None)?;
        let mut o =
            BounceRenderer::with_halves(core, scene.clone(), settings.config, pixels as usize, Some(object), 2, None)?;
        let mut with_object = scene.clone();
        with_object.push_mesh("inserted object", object.mesh.clone(), object.albedo, None);
        let (centre, radius) = with_object.bounding_sphere();
        s.set_bounds(centre, radius * 1.02)?;
        o.set_bounds(centre, radius * 1.02)?;
        // The sky's shape at the scene's sun, as the loop's static caches hold it.
        s.keep_sky_sun(scene.sun_direction);
        o.keep_sky_sun(scene.sun_direction);
        // Both halves resident from the start: the first refresh must not grow the process.
        s.zero_gathered();
        o.zero_gathered();
        Ok(LoopBounce {
            scene: s,
            object: o,
            settings,
            current: 0,
            cached_sun: Vec3::Y,
            refresh: None,
            plans: [vec![], vec![]],
            last_step_frame: 0,
            first_step_frame: 0,
            counters: BounceCounters::default(),
            last_sun: None,
            pixels,
        })
    }

    /// The scene's gathered buffer, both halves, as mapped pointers (captures read them in
    /// place; see `CaptureMemory::bounce`).
    pub(super) fn halves_mapped(&self) -> [*const u8; 2] {
        let base = self.scene.gathered_mapped();
        let half = self.pixels as usize * 32;
        // SAFETY: the buffer holds two halves of `pixels` records of 32 bytes (`with_halves(..,
        // 2)`).
        [base, unsafe { base.add(half) }]
    }

    /// The gathered buffers the frames' passes bind: the scene's, the object's.
    pub(super) fn buffers(&self) -> (vk::Buffer, vk::Buffer) {
        (self.scene.gathered().0, self.object.gathered().0)
    }

    pub(super) fn settings(&self) -> &LoopBounceSettings {
        &self.settings
    }

    /// Pool bytes of both renderers.
    pub(super) fn pool_bytes(&self) -> u64 {
        self.scene.pool_bytes() + self.object.pool_bytes()
    }

    /// Bakes half 0 for `sun` at the digital view's and the after view's pixels (blocking;
    /// before the loop runs, or between frames with nothing in flight: a moved object).
    pub(super) fn bake(
        &mut self,
        sun: Vec3,
        scene_points: &[([f32; 3], [f32; 3])],
        after_points: &[([f32; 3], [f32; 3])],
    ) -> Result<(), RenderError> {
        self.refresh = None;
        for (r, points) in [(&mut self.scene, scene_points), (&mut self.object, after_points)] {
            r.set_points(points)?;
            r.set_sun(sun)?;
            let steps = r.plan(0, u32::MAX, u32::MAX, false);
            r.run_steps(&steps)?;
        }
        let (cl, r2) = (self.settings.chunk_layers, self.settings.config.res * self.settings.config.res);
        let cp = cl.saturating_mul(r2);
        self.plans = std::array::from_fn(|half| {
            let (s, o) = (&self.scene, &self.object);
            let tag = |w: Which, r: &BounceRenderer| r.plan(half as u32, cl, cp, true).into_iter().map(move |s| (w, s));
            tag(Which::Scene, s).chain(tag(Which::Object, o)).collect()
        });
        self.current = 0;
        self.cached_sun = sun.normalize();
        Ok(())
    }

    /// The half the frames read now.
    pub(super) fn half(&self) -> u32 {
        self.current
    }

    /// The first point of the half the frames read now.
    pub(super) fn offset(&self) -> u32 {
        self.current * self.pixels
    }

    /// Records this frame's share of a refresh into `cb` (recording, outside a pass), starting
    /// one when the sun has moved more than the threshold and the last one's frames are done
    /// (`completed`: the frames' timeline value now) and no pending capture reads the other
    /// half (`other_half_pending`; else the refresh waits a frame, counted). `frame`: this
    /// frame's timeline value. Returns the first point of the half this frame's passes read
    /// (after the steps).
    ///
    /// The steps are the bounce renderers' own passes with their own full barriers, untracked
    /// by the frame's `sync` (which gets a full barrier before them and after).
    pub(super) fn record(
        &mut self,
        cb: vk::CommandBuffer,
        (frame, completed): (u64, u64),
        sun: Vec3,
        other_half_pending: bool,
        (core, sync): (&VulkanCore, &mut sunsky_gpu::passes::sync::Tracker),
    ) -> Result<u32, RenderError> {
        let sun = sun.normalize();
        let last = self.last_sun.replace(sun).unwrap_or(sun);
        let moved = angle_deg(sun, self.cached_sun);
        let due = self.refresh.is_none() && moved > self.settings.refresh_deg && completed >= self.last_step_frame;
        if due && other_half_pending {
            self.counters.postponed += 1;
        }
        if due && !other_half_pending {
            let half = 1 - self.current;
            let frames = self.plans[half as usize].len().div_ceil(self.settings.steps_per_frame as usize);
            // On along the last frame's rotation (a sun path is near a great circle locally).
            let step = angle_deg(sun, last);
            let axis = last.cross(sun).try_normalize();
            let target = match axis {
                Some(axis) if step < MAX_PREDICT_DEG => {
                    let ahead = (step * 1.5 * frames as f32).min(MAX_PREDICT_AHEAD_DEG);
                    glam::Quat::from_axis_angle(axis, ahead.to_radians()) * sun
                }
                _ => sun,
            };
            self.scene.set_sun(target)?;
            self.object.set_sun(target)?;
            self.refresh = Some(Refresh { next: 0, sun: target, half });
            self.first_step_frame = frame;
        }
        if let Some(r) = &mut self.refresh {
            sync.untracked(core, cb);
            let steps = &self.plans[r.half as usize];
            let end = (r.next + self.settings.steps_per_frame as usize).min(steps.len());
            for (which, step) in &steps[r.next..end] {
                match which {
                    Which::Scene => self.scene.record_step(cb, step),
                    Which::Object => self.object.record_step(cb, step),
                }
            }
            self.counters.steps += (end - r.next) as u64;
            r.next = end;
            self.last_step_frame = frame;
            if r.next == steps.len() {
                self.current = r.half;
                self.cached_sun = r.sun;
                self.counters.refreshes += 1;
                self.counters.last_refresh_frames = frame - self.first_step_frame + 1;
                self.refresh = None;
            }
        }
        let lag = angle_deg(sun, self.cached_sun);
        self.counters.lag_deg = lag;
        self.counters.max_lag_deg = self.counters.max_lag_deg.max(lag);
        Ok(self.offset())
    }

    /// The cached bounce light of the half in use (valid with nothing in flight): the scene's
    /// at the digital view's pixels, the object's at the after view's.
    pub(super) fn read(&self) -> (Vec<ColumnTerms>, Vec<ColumnTerms>) {
        (self.scene.read_gathered(self.current), self.object.read_gathered(self.current))
    }

    /// The sun the half in use was made for.
    pub(super) fn cached_sun(&self) -> Vec3 {
        self.cached_sun
    }
}

/// The angle between two unit vectors, in degrees.
fn angle_deg(a: Vec3, b: Vec3) -> f32 {
    a.dot(b).clamp(-1.0, 1.0).acos().to_degrees()
}
