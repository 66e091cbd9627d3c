//! The real-time loop's GPU side: one command buffer per frame for a static scene and camera
//! under a moving sun (the day cycle). What does not change is rendered once by `loop_setup`:
//! the digital view's G-buffer and sky visibility `c` (N lights), the camera view's `c_ref`
//! (M lights), the after view (scene + object) and its `c` before/after. A frame then costs the
//! same for any N:
//!
//! 1. the sun's light record for this frame in flight (each in-flight frame has its own);
//! 2. sun maps: the scene's (for `s`), the insertion's scene and object maps;
//! 3. `s` (digital view), `s_ref` (camera view, same map), the after view's `s` before/after;
//! 4. camera-view radiance under the true light;
//! 5. the composite: the object shaded with the newest estimate, its shadow by the irradiance
//!    ratio, into the frame image;
//! 6. optionally the capture: camera-view radiance and `s` copied into a staging slot, only the
//!    rows the loop's estimate reads (`set_capture_rows`; the static half, albedo, `c` and
//!    normals, was packed once by `capture_surface.comp`), and a copy of the frame for writing
//!    to disk.
//!
//! The pool holds everything (created before it freezes); nothing here allocates.

use super::*;
use crate::passes::capture_surface::{CaptureSurfacePass, SurfaceInputs, SURFACE_BYTES_PER_PIXEL};
use crate::passes::composite::{CompositeInputs, CompositePass, CompositePush, FRAME_FORMAT};
use crate::passes::insertion::VIS_FORMAT;
use crate::protocol::Lighting;
use crate::readback::rows_region;

/// Frames in flight (command buffers and per-frame sun records).
pub const FRAMES_IN_FLIGHT: u32 = 3;
/// Bytes per pixel of one capture slot: radiance RGBA32F, then `s` R32F.
pub const CAPTURE_BYTES_PER_PIXEL: u64 = 16 + 4;
/// First light record of the per-frame suns (after the sun and 2 x MAX_LIGHTS hemisphere lights).
pub(super) const FRAME_SUN_BASE: u32 = 1 + 2 * MAX_LIGHTS;

pub(super) struct LoopTargets {
    sun_vis: ImageId,
    scratch: ImageId,
    frame: ImageId,
    /// The static half of every capture (`capture_surface.comp`), written once.
    surface: BufferId,
    /// Capture slots: per slot the radiance (RGBA32F), then `s` (R32F).
    packed: BufferId,
    slots: u32,
    slot_bytes: u64,
    frame_readback: BufferId,
}

pub(super) struct LoopState {
    composite: CompositePass,
    surface: CaptureSurfacePass,
    t: LoopTargets,
    /// `loop_setup` ran (the caches hold this scene's static maps).
    ready: bool,
    /// Per capture slot, the copies of radiance and `s` into it: every `capture_rows`-th row
    /// (`set_capture_rows`), each at its place in the slot's full-image layout.
    copies: Vec<[Vec<vk::BufferImageCopy>; 2]>,
    capture_rows: u32,
}

/// Copies of every `step`-th row of a `w` x `h` image into a buffer holding the whole image at
/// `offset` with `texel` bytes per pixel (one region when every row is copied).
fn row_copies(w: u32, h: u32, step: u32, offset: u64, texel: u64) -> Vec<vk::BufferImageCopy> {
    let region = |y: u32, rows: u32| rows_region(w, y, rows, offset + y as u64 * w as u64 * texel);
    if step <= 1 {
        vec![region(0, h)]
    } else {
        (0..h).step_by(step as usize).map(|y| region(y, 1)).collect()
    }
}

/// Where a loop capture lies in mapped memory (see `Renderer::capture_memory`).
#[derive(Clone, Copy, Debug)]
pub struct CaptureMemory {
    pub pixels: usize,
    /// Image width, and the rows captures copy: every `row_step`-th (`set_capture_rows`); the
    /// other rows of the radiance and `s` hold whatever was there.
    pub width: usize,
    pub row_step: usize,
    /// `pixels` x `[f32; 8]`.
    pub surface: *const u8,
    /// `pixels` x `[f32; 4]`.
    pub radiance: *const u8,
    /// `pixels` x `f32`.
    pub sun_shadow: *const u8,
}

/// What one loop frame records: independent of the number of hemisphere lights (their maps
/// and `c` are cached), which tests and the bench check.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct LoopCost {
    /// Shadow-map layers rendered (the sun's, for the scene and the insertion).
    pub shadow_layers: u64,
    /// Mesh draws into them.
    pub draws: u64,
    /// Fullscreen passes.
    pub fullscreen_passes: u64,
}

/// One frame of the loop.
#[derive(Clone, Copy, Debug)]
pub struct LoopFrame {
    /// Which frame in flight (0..FRAMES_IN_FLIGHT): selects the sun record.
    pub in_flight: u32,
    /// The true light (camera view).
    pub light: Lighting,
    /// The newest estimate (La, Ld) for the object; `None`: no estimate yet (camera view only).
    pub estimate: Option<([f32; 3], [f32; 3])>,
    /// Pack a capture into this staging slot.
    pub capture_slot: Option<u32>,
    /// Copy the composited frame into the frame readback buffer.
    pub read_frame: bool,
}

impl LoopTargets {
    pub(super) fn create(pool: &mut ImagePool, c: &RenderConfig, slots: u32) -> Result<Self, RenderError> {
        if !(1..=16).contains(&slots) {
            return Err(RenderError::Config(format!("capture slots {slots} must be within 1..=16")));
        }
        let (w, h) = (c.width, c.height);
        let px = w as u64 * h as u64;
        let slot_bytes = px * CAPTURE_BYTES_PER_PIXEL;
        let frame = ImageDesc::target(w, h, FRAME_FORMAT);
        Ok(LoopTargets {
            sun_vis: pool.create_image("after view s before/after (per frame)", ImageDesc::target(w, h, VIS_FORMAT))?,
            scratch: pool.create_image("after view sun-only scratch", ImageDesc::target(w, h, VIS_FORMAT))?,
            frame: pool.create_image(
                "composited frame",
                ImageDesc { usage: frame.usage | vk::ImageUsageFlags::TRANSFER_SRC, ..frame },
            )?,
            surface: pool.create_buffer(
                "capture surface (static half)",
                px * SURFACE_BYTES_PER_PIXEL,
                vk::BufferUsageFlags::STORAGE_BUFFER,
                MemoryLocation::GpuToCpu,
            )?,
            packed: staging(pool, "capture slots (radiance, s)", slot_bytes * slots as u64)?,
            slots,
            slot_bytes,
            frame_readback: staging(pool, "frame readback", px * 16)?,
        })
    }
}

impl LoopState {
    pub(super) fn finish(
        core: Arc<VulkanCore>,
        pool: &ImagePool,
        t: LoopTargets,
        rt: &Targets,
        ins: &InsertState,
    ) -> Result<Self, RenderError> {
        let composite = CompositePass::new(
            core.clone(),
            &CompositeInputs {
                radiance: pool.image(rt.radiance),
                after_albedo: pool.image(ins.t.albedo),
                after_normal: pool.image(ins.t.normal),
                sky_vis: pool.image(ins.t.vis0),
                sun_vis: pool.image(t.sun_vis),
            },
        )?;
        let surface = CaptureSurfacePass::new(
            core,
            &SurfaceInputs {
                albedo: pool.image(rt.albedo),
                normal: pool.image(rt.normal),
                sky_visibility: pool.image(rt.sky_visibility),
                surface: pool.buffer(t.surface).buffer,
            },
        )?;
        let mut l = LoopState { composite, surface, t, ready: false, copies: vec![], capture_rows: 1 };
        let d = &pool.image(rt.radiance).desc;
        l.set_copies((d.width, d.height), 1);
        Ok(l)
    }

    fn set_copies(&mut self, (w, h): (u32, u32), step: u32) {
        let px = w as u64 * h as u64;
        self.copies = (0..self.t.slots as u64)
            .map(|slot| {
                let at = slot * self.t.slot_bytes;
                [row_copies(w, h, step, at, 16), row_copies(w, h, step, at + 16 * px, 4)]
            })
            .collect();
        self.capture_rows = step;
    }
}

impl Renderer {
    /// A renderer for the real-time loop: insertion of `object` with `lights` hemisphere lights,
    /// `capture_slots` packed staging slots, and a frame image. The camera view shares the
    /// digital view's sun map, so `ref_shadow_res` is set to `shadow_res`.
    pub fn for_loop(
        core: Arc<VulkanCore>,
        scene: Scene,
        mut config: RenderConfig,
        object: InsertObject,
        lights: u32,
        capture_slots: u32,
    ) -> Result<Self, RenderError> {
        config.ref_shadow_res = config.shadow_res;
        Self::build(core, scene, config, Some((object, lights)), Some(capture_slots))
    }

    fn loop_state(&self) -> Result<&LoopState, RenderError> {
        self.realtime
            .as_ref()
            .ok_or_else(|| RenderError::Config("this renderer was not made for the loop (Renderer::for_loop)".into()))
    }

    /// Captures copy every `step`-th row of radiance and `s` only (the rows the loop's
    /// estimate reads). The rows no copy writes are set to NaN here, so that a reader straying
    /// from the copied rows finds unusable pixels, not a stale capture. Set before the loop runs.
    pub fn set_capture_rows(&mut self, step: u32) -> Result<(), RenderError> {
        let (w, h) = (self.config.width, self.config.height);
        if step == 0 || step > h {
            return Err(RenderError::Config(format!("capture row step {step} must be within 1..={h}")));
        }
        self.loop_state()?;
        let l = self.realtime.as_mut().expect("checked");
        l.set_copies((w, h), step);
        let mut copied = vec![false; h as usize];
        for r in &l.copies[0][0] {
            let y = r.image_offset.y as usize;
            copied[y..y + r.image_extent.height as usize].fill(true);
        }
        let (px, slot_bytes, w) = (w as usize * h as usize, l.t.slot_bytes as usize, w as usize);
        let bytes = self.pool.buffer_mut(l.t.packed).mapped_mut();
        let nan = f32::NAN.to_ne_bytes();
        for slot in bytes.chunks_exact_mut(slot_bytes) {
            let (radiance, shadow) = slot.split_at_mut(16 * px);
            for y in (0..h as usize).filter(|&y| !copied[y]) {
                radiance[16 * w * y..16 * w * (y + 1)].chunks_exact_mut(4).for_each(|c| c.copy_from_slice(&nan));
                shadow[4 * w * y..4 * w * (y + 1)].chunks_exact_mut(4).for_each(|c| c.copy_from_slice(&nan));
            }
        }
        Ok(())
    }

    /// Staging slots for packed captures.
    pub fn capture_slots(&self) -> u32 {
        self.realtime.as_ref().map_or(0, |l| l.t.slots)
    }

    /// A capture in the loop's layout: the mapped static surface (`[f32; 8]` per pixel, see
    /// `capture_surface.comp`) and capture slot `slot` (`[f32; 4]` radiance per pixel, then `f32`
    /// sun shadow per pixel), as (pointer, bytes). Only every `set_capture_rows`-th row is
    /// copied per capture; the other rows hold whatever was there. The caller must only read a
    /// slot whose frame has completed and that no submitted frame is writing.
    pub fn capture_memory(&self, slot: u32) -> Option<CaptureMemory> {
        let l = self.realtime.as_ref()?;
        if slot >= l.t.slots || !l.ready {
            return None;
        }
        let px = self.config.width as usize * self.config.height as usize;
        let surface = self.pool.buffer(l.t.surface).mapped();
        let bytes = self.pool.buffer(l.t.packed).mapped();
        let start = (slot as u64 * l.t.slot_bytes) as usize;
        Some(CaptureMemory {
            pixels: px,
            width: self.config.width as usize,
            row_step: l.capture_rows as usize,
            surface: surface.as_ptr(),
            radiance: bytes[start..].as_ptr(),
            sun_shadow: bytes[start + 16 * px..].as_ptr(),
        })
    }

    /// Renders everything static once: the full digital and camera views (G-buffer, `s`, `c`
    /// with `lights`, `c_ref` with `ref_lights`) and the insertion's caches under `light`.
    pub fn loop_setup(&mut self, light: &Lighting, lights: u32, ref_lights: u32) -> Result<(), RenderError> {
        self.loop_state()?;
        let p = self.static_params(light, lights, ref_lights);
        self.render_frame(&p, &mut |_, _| {})?;
        self.render_insert(&p, Vec3::ZERO)?;
        // The static half of every capture, once.
        let cb = self.ring.begin()?;
        full_barrier(&self.core, cb);
        let l = self.realtime.as_ref().expect("checked");
        l.surface.record(cb, self.config.width, self.config.height);
        record_host_read_barrier(&self.core, cb);
        self.ring.submit(cb)?;
        self.ring.wait_all()?;
        self.realtime.as_mut().expect("checked").ready = true;
        Ok(())
    }

    /// What the static caches are rendered with.
    fn static_params(&self, light: &Lighting, lights: u32, ref_lights: u32) -> FrameParams {
        FrameParams {
            camera: self.scene.camera,
            sun_direction: light.sun_direction,
            la: light.la,
            ld: light.ld,
            lights,
            ref_lights,
            path: ShadowPath::Layered,
            camera_view: true,
            capture: false,
        }
    }

    /// Moves the inserted object to `offset` from where it was made and re-renders the
    /// insertion's caches (its maps, the after view, `c` before/after). The loop calls this
    /// between frames with nothing in flight (`FrameLoop::move_object`); it blocks.
    pub fn loop_move_object(
        &mut self,
        light: &Lighting,
        lights: u32,
        ref_lights: u32,
        offset: Vec3,
    ) -> Result<(), RenderError> {
        self.loop_state()?;
        let p = self.static_params(light, lights, ref_lights);
        self.render_insert(&p, offset)?;
        Ok(())
    }

    /// Records frame `f` into `cb` (from the loop's own ring; the frame in flight `f.in_flight`
    /// must have completed its previous use, so its sun record may be rewritten).
    pub fn record_loop_frame(&mut self, cb: vk::CommandBuffer, f: &LoopFrame) -> Result<LoopCost, RenderError> {
        let l = self.loop_state()?;
        if !l.ready {
            return Err(RenderError::Config("record_loop_frame before loop_setup".into()));
        }
        if f.in_flight >= FRAMES_IN_FLIGHT || f.capture_slot.is_some_and(|s| s >= l.t.slots) {
            return Err(RenderError::Config("frame in flight or capture slot out of range".into()));
        }
        let sun = f.light.sun_direction;
        if !sun.is_finite() || sun.length() < 1e-6 {
            return Err(RenderError::Config("the sun direction must be finite and non-zero".into()));
        }
        let sun = sun.normalize();
        let sun_index = FRAME_SUN_BASE + f.in_flight;
        let record = light_basis(sun);
        let size = std::mem::size_of::<LightGpu>();
        // SAFETY: LightGpu is repr(C) plain data.
        let bytes = unsafe { std::slice::from_raw_parts(&record as *const LightGpu as *const u8, size) };
        let at = sun_index as usize * size;
        self.pool.buffer_mut(self.targets.lights).mapped_mut()[at..at + size].copy_from_slice(bytes);

        let core = self.core.clone();
        let t = self.targets;
        let l = self.realtime.as_ref().expect("checked");
        let ins = self.insert.as_ref().expect("a loop renderer has an object");
        let res = self.config.shadow_res;
        let ce = [self.centre.x, self.centre.y, self.centre.z, self.extent];
        full_barrier(&core, cb);
        // (2) Sun maps.
        let mut cost = LoopCost::default();
        for (scene, map) in
            [(&self.gpu_scene, t.sun_map), (&self.gpu_scene, ins.t.scene_sun), (&ins.object_scene, ins.t.object_sun)]
        {
            let c = self.shadow.record_sun(cb, scene, self.pool.image(map), res, ce, sun_index);
            cost.shadow_layers += c.layers;
            cost.draws += c.draws;
        }
        full_barrier(&core, cb);
        // (3) s, s_ref, s before/after (no hemisphere lights: batch.x = 0).
        let mut push = self.push_with(res, f.light.la, f.light.ld, sun);
        push.batch = [sun_index, 1, 0, 0];
        self.fullscreen.record_sun_shadow(cb, DIGITAL, self.pool.image(t.sun_shadow), &push);
        self.fullscreen.record_sun_shadow(cb, REFERENCE, self.pool.image(t.sun_shadow_ref), &push);
        let (sun_offset, sun_bias) = self.shadow_offsets(res);
        let ipush = crate::passes::insertion::InsertPush {
            centre_extent: ce,
            batch: [0, sun_index, 0, 0],
            weight: [0.0, sun_offset, sun_bias, 0.0],
            ..Default::default()
        };
        ins.pass.record(cb, self.pool.image(l.t.sun_vis), self.pool.image(l.t.scratch), &ipush);
        full_barrier(&core, cb);
        // (4) Camera view.
        self.fullscreen.record_camera_view(cb, REFERENCE, self.pool.image(t.radiance), &push);
        full_barrier(&core, cb);
        // (5) Composite with the newest estimate.
        let (la, ld, has) = match f.estimate {
            Some((la, ld)) => (la, ld, 1.0),
            None => ([0.0; 3], [0.0; 3], 0.0),
        };
        let eps = 1e-6 * (la.iter().chain(&ld).sum::<f32>() / 6.0).max(1e-12);
        let cpush = CompositePush {
            la: [la[0], la[1], la[2], has],
            ld: [ld[0], ld[1], ld[2], 0.0],
            sun_dir: [sun.x, sun.y, sun.z, eps],
        };
        l.composite.record(cb, self.pool.image(l.t.frame), &cpush);
        cost.fullscreen_passes += 5; // s, s_ref, insertion s before/after, camera view, composite (one draw each; 2 targets in one)
                                     // (6) Capture and frame readback.
        let (w, h) = (self.config.width, self.config.height);
        if let Some(slot) = f.capture_slot {
            // Radiance and s were written before the last barrier.
            let buf = self.pool.buffer(l.t.packed).buffer;
            let [radiance, sun_shadow] = &l.copies[slot as usize];
            for (image, regions) in [(t.radiance, radiance), (t.sun_shadow, sun_shadow)] {
                let image = self.pool.image(image).image;
                unsafe { core.device.cmd_copy_image_to_buffer(cb, image, vk::ImageLayout::GENERAL, buf, regions) }
            }
        }
        if f.read_frame {
            full_barrier(&core, cb);
            let img = self.pool.image(l.t.frame).image;
            record_image_to_buffer(&core, cb, img, w, h, self.pool.buffer(l.t.frame_readback).buffer);
        }
        record_host_read_barrier(&core, cb);
        Ok(cost)
    }

    /// The last frame copied by `read_frame` (valid once that frame completed).
    pub fn read_loop_frame(&self) -> Option<Vec<[f32; 3]>> {
        let l = self.realtime.as_ref()?;
        let f = self.staging_f32(l.t.frame_readback);
        Some(f.chunks_exact(4).map(|c| [c[0], c[1], c[2]]).collect())
    }
}
