//! The real-time headless loop: frames in flight, captures handed to an estimation worker over
//! the timeline semaphore, the newest estimate shading the inserted object, and the counters
//! and memory figures that prove none of it stalls or grows.
//!
//! Threads. The render thread records and submits one command buffer per frame from a ring of
//! `FRAMES_IN_FLIGHT`; each submission signals the loop's timeline semaphore with the frame
//! number (1, 2, ...). A frame due for capture takes a free staging slot (an atomic flag) and
//! packs into it; if every slot is still held by the worker, the capture is skipped and counted
//! (`CapturePolicy::Skip`, the default) — the render thread never waits on a capture. The
//! worker waits (vkWaitSemaphores with a timeout, never a spin) for the capture's frame, takes
//! the newest completed capture (older completed ones are counted as superseded and released),
//! estimates from the mapped slot in place, releases the slot and publishes the estimate. The
//! render thread picks the newest estimate up with `try_lock` (it never blocks on it either).
//!
//! The only blocking the render thread does is the frames-in-flight throttle (the ring slot of
//! frame f - 3 must be done before it is re-recorded), reported as `gpu_throttle_waits`, and,
//! when frames are written to disk, waiting for the frame it writes (an explicit I/O edge).
//!
//! Drop: the job channel closes, the worker drains and is joined (it reads the renderer's mapped
//! memory), then the renderer drops (it waits for its own frames and set-up work, not the
//! device).

mod record;
pub mod stats;
mod worker;

use crate::renderer::{InsertObject, LoopFrame, LoopRenderer, RenderConfig};
use anyhow::{anyhow, bail, Context, Result};
pub use record::EstimateRecord;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, SyncSender};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};
use sunsky_gpu::readback::WAIT_TIMEOUT;
use sunsky_gpu::vk::{RecordCounts, VulkanCore};
use sunsky_io::protocol::{DayCycle, LightSteps, Lighting};
use sunsky_io::scene::Scene;
use sunsky_io::settings::{self, SettingError};
use sunsky_model::estimator::{EstimateOptions, Method};
use worker::{worker, Job, Shared, SlotMemory};

/// What the render thread does when a capture is due and every staging slot is busy.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CapturePolicy {
    /// Skip the capture and count it (never wait).
    Skip,
    /// Wait for a slot (the thesis's behaviour; for tests of the counters).
    Wait,
}

#[derive(Clone, Debug)]
pub struct LoopSettings {
    pub config: RenderConfig,
    /// Hemisphere lights of the digital view (the estimate's model and the object's shading).
    pub lights: u32,
    /// Hemisphere lights of the camera view.
    pub ref_lights: u32,
    pub cycle: DayCycle,
    /// Light in steps instead of the day cycle (the temporal filter's lag test), when set.
    pub steps: Option<LightSteps>,
    pub policy: CapturePolicy,
    /// Staging slots for captures.
    pub slots: u32,
    /// How captures reach the worker: zero-copy where the device can (`Auto`), or copied.
    pub capture_path: crate::renderer::CapturePath,
    /// Full barriers where a frame's passes need one, instead of the scopes derived from their
    /// uses (the bench's comparison; off by default).
    pub full_barriers: bool,
    pub estimate: EstimateOptions,
    /// Pixels the worker's estimate reads, about: it reads every k-th row, k = the frame's
    /// pixels / `estimate_pixels` (at least 1; 0 reads every pixel). Two unknowns per channel
    /// need far fewer than a frame's pixels, and on a CPU device every pixel read is taken from
    /// the rasterizer (at 640x480, k = 4 cut what capture costs the frame rate from about 14 % to
    /// the figure `sunsky bench` prints).
    pub estimate_pixels: usize,
    /// Extra time the worker spends per estimate (tests: a slow estimator).
    pub estimate_delay: Duration,
    /// Frames rendered (with capture) before measuring: pipelines are compiled at first use.
    pub warmup_frames: u32,
    /// Estimates kept for `history` (allocated up front; later ones are not kept).
    pub history: usize,
    /// Bounce light (issue 17): the camera view, the estimate's columns and the composite take
    /// the bounce light of a cache refreshed over frames as the sun moves
    /// (`renderer::loop_bounce`). None: direct light only.
    pub bounce: Option<crate::renderer::LoopBounceSettings>,
}

impl LoopSettings {
    /// The checks the command line and the C ABI share (`FrameLoop::new` runs them too).
    pub fn check(&self) -> Result<(), SettingError> {
        self.config.check()?;
        settings::lights("lights", self.lights)?;
        settings::lights("ref_lights", self.ref_lights)?;
        settings::at_least("cycle_frames", "day cycle frames", self.cycle.frames, 2)?;
        settings::capture_slots(self.slots)?;
        if let Some(steps) = &self.steps {
            steps.check().map_err(|m| SettingError::new("steps", m))?;
        }
        if let Some(b) = &self.bounce {
            b.check()?;
        }
        Ok(())
    }

    /// The estimate reads every `row_step()`-th row (`estimate_pixels`).
    pub fn row_step(&self) -> usize {
        let pixels = self.config.width as usize * self.config.height as usize;
        match self.estimate_pixels {
            0 => 1,
            p => (pixels / p).clamp(1, self.config.height.max(1) as usize),
        }
    }

    /// The light of 0-based frame `frame`: the steps when set, else the day cycle.
    pub fn light_at(&self, frame: u64) -> Lighting {
        match &self.steps {
            Some(s) => s.at(frame),
            None => self.cycle.at(frame),
        }
    }
}

impl Default for LoopSettings {
    fn default() -> Self {
        LoopSettings {
            config: RenderConfig { ref_shadow_res: 512, ..Default::default() },
            lights: 64,
            ref_lights: 64,
            cycle: DayCycle::default(),
            steps: None,
            policy: CapturePolicy::Skip,
            slots: 3,
            capture_path: crate::renderer::CapturePath::Auto,
            full_barriers: false,
            // Plain least squares on one core: the worker must leave the other to the rasterizer.
            estimate: EstimateOptions { method: Method::Plain, threads: 1, ..Default::default() },
            estimate_pixels: 65536,
            estimate_delay: Duration::ZERO,
            warmup_frames: 4,
            history: 0,
            bounce: None,
        }
    }
}

#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct Percentiles {
    pub p50: f64,
    pub p95: f64,
    pub p99: f64,
}

#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct Latency {
    pub p50: f64,
    pub max: f64,
}

/// Figures of one `run` (the `sunsky run --json` object).
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct RunReport {
    pub frames: u64,
    pub fps: f64,
    pub frame_ms: Percentiles,
    pub captures_done: u64,
    pub captures_skipped: u64,
    pub captures_superseded: u64,
    pub estimates_done: u64,
    pub estimates_failed: u64,
    /// Mean worker time per estimate (ms of one core).
    pub estimate_ms: f64,
    pub estimate_latency_frames: Latency,
    pub rss_start_bytes: u64,
    pub rss_end_bytes: u64,
    pub device_bytes: u64,
    /// Pool allocations made during these frames (all after warm-up).
    pub pool_allocations_after_warmup: u64,
    pub render_thread_waits: u64,
    pub gpu_throttle_waits: u64,
    /// Submissions of the frames' ring during these frames (one per frame).
    pub submissions: u64,
    pub frames_written: u64,
    /// GPU work recorded over these frames, counted where it was recorded (the same for any
    /// number of hemisphere lights).
    pub recorded: RecordCounts,
    pub last_estimate: Option<EstimateRecord>,
    /// The bounce cache's counters (refreshes, steps, lag), when the loop has bounce light.
    pub bounce: Option<crate::renderer::BounceCounters>,
    /// How the captures reached the worker (zero-copy or copied) and why.
    pub capture_path: crate::renderer::CapturePathChoice,
    pub lights: u32,
    pub ref_lights: u32,
    pub width: u32,
    pub height: u32,
    pub device: String,
}

pub struct FrameLoop {
    jobs: Option<SyncSender<Job>>,
    worker: Option<std::thread::JoinHandle<()>>,
    shared: Arc<Shared>,
    renderer: LoopRenderer,
    core: Arc<VulkanCore>,
    settings: LoopSettings,
    /// Frames submitted so far (= the last timeline value).
    frame: u64,
    /// Estimate in use and the frame it came from.
    in_use: Option<EstimateRecord>,
    captures: u64,
    skipped: u64,
    waits: u64,
    /// Read the next frame's image back (`composite`).
    read_next: bool,
    /// (timeline frame, protocol frame): the light of timeline frame `f` is the protocol's at
    /// `origin.1 + (f - 1 - origin.0)` (`seek_protocol`; (0, 0) plays it from the start).
    origin: (u64, u64),
    /// Per capture slot, the bounce cache's half its capture reads (while the slot is busy).
    slot_half: Vec<Option<u32>>,
}

/// Resident set size of this process (bytes), from /proc/self/statm.
pub fn rss_bytes() -> u64 {
    let pages = std::fs::read_to_string("/proc/self/statm")
        .ok()
        .and_then(|s| s.split_whitespace().nth(1).and_then(|x| x.parse::<u64>().ok()))
        .unwrap_or(0);
    // SAFETY: sysconf reads a constant of the system; it has no preconditions.
    let page = unsafe { libc::sysconf(libc::_SC_PAGESIZE) };
    pages * page.max(0) as u64
}

impl FrameLoop {
    /// Builds the renderer, renders the static caches, starts the worker and warms up.
    pub fn new(core: Arc<VulkanCore>, scene: Scene, object: InsertObject, settings: LoopSettings) -> Result<Self> {
        settings.check()?;
        let mut renderer = LoopRenderer::new(
            core.clone(),
            scene,
            settings.config.clone(),
            object,
            settings.lights,
            crate::renderer::CaptureSettings { slots: settings.slots, path: settings.capture_path },
            settings.bounce,
        )?;
        // Captures copy only the rows the worker's estimate reads.
        renderer.set_capture_rows(settings.row_step() as u32)?;
        renderer.set_full_barriers(settings.full_barriers);
        let first = settings.light_at(0);
        renderer.setup(&first, settings.lights, settings.ref_lights)?;
        let slots = renderer.capture_slots();
        let memory = SlotMemory {
            slots: (0..slots).map(|s| renderer.capture_memory(s).expect("slot of a set-up loop")).collect(),
        };
        let shared = Arc::new(Shared {
            busy: (0..slots).map(|_| AtomicBool::new(false)).collect(),
            freed: (Mutex::new(()), Condvar::new()),
            published: Mutex::new(None),
            history: Mutex::new(Vec::with_capacity(settings.history)),
            estimated: AtomicU64::new(0),
            superseded: AtomicU64::new(0),
            changes: AtomicU64::new(0),
            failed: AtomicU64::new(0),
            busy_ns: AtomicU64::new(0),
            error: Mutex::new(None),
        });
        let (tx, rx) = sync_channel::<Job>(slots as usize + 1);
        let worker = {
            let (core, shared, timeline) = (core.clone(), shared.clone(), renderer.frames().timeline());
            let (opt, delay) = (settings.estimate.clone(), settings.estimate_delay);
            std::thread::Builder::new()
                .name("sunsky-estimator".into())
                .spawn(move || worker(core, timeline, rx, memory, shared, opt, delay, slots as usize))?
        };
        let mut me = FrameLoop {
            jobs: Some(tx),
            worker: Some(worker),
            shared,
            renderer,
            core,
            settings,
            frame: 0,
            in_use: None,
            captures: 0,
            skipped: 0,
            waits: 0,
            read_next: false,
            origin: (0, 0),
            slot_half: vec![None; slots as usize],
        };
        let warm = me.settings.warmup_frames as u64;
        if warm > 0 {
            me.run(warm, 1, None, &mut |_| {})?;
        }
        Ok(me)
    }

    pub fn renderer(&self) -> &LoopRenderer {
        &self.renderer
    }

    /// Every estimate made so far, in order.
    pub fn history(&self) -> Vec<EstimateRecord> {
        self.shared.history.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }

    /// The newest estimate the worker published, if any.
    pub fn latest(&self) -> Option<EstimateRecord> {
        *self.shared.published.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// How many times the published estimate changed (La or Ld differ from the one before): an
    /// engine re-uploads its light only when this moves.
    pub fn changes(&self) -> u64 {
        self.shared.changes.load(Ordering::Acquire)
    }

    /// Moves the inserted object by `offset` from where it was made. An explicit, blocking step
    /// between frames, not a per-frame cost: the frames in flight finish, the worker drains, and
    /// the insertion's caches are re-rendered (`LoopRenderer::move_object`).
    pub fn move_object(&mut self, offset: glam::Vec3) -> Result<()> {
        self.renderer.wait_frames()?;
        self.drain()?;
        let light = self.light_of(self.frame + 1);
        self.renderer.move_object(&light, self.settings.lights, self.settings.ref_lights, offset)?;
        Ok(())
    }

    /// The composited frame (linear RGB, rows from the top): renders one more frame (no capture)
    /// with a readback of its image, and waits for it.
    pub fn composite(&mut self) -> Result<Vec<[f32; 3]>> {
        self.read_next = true;
        self.run(1, 0, None, &mut |_| {})?;
        Ok(self.renderer.read_frame())
    }

    /// Frames submitted so far (the last timeline value).
    pub fn frames_submitted(&self) -> u64 {
        self.frame
    }

    /// The light of frame `frame` (1-based, the timeline value). After `seek_protocol`, valid
    /// for the frames after the seek (earlier ones get the light of the first frame after it).
    pub fn light_of(&self, frame: u64) -> Lighting {
        self.settings.light_at(self.origin.1 + frame.saturating_sub(1).saturating_sub(self.origin.0))
    }

    /// The next frame shows the protocol's (0-based) frame `protocol_frame`, and the light goes
    /// on from there: the benchmark compares configurations over the same stretch of the day.
    pub fn seek_protocol(&mut self, protocol_frame: u64) {
        self.origin = (self.frame, protocol_frame);
    }

    fn acquire_slot(&mut self) -> Result<Option<u32>> {
        let take = |s: &Shared| {
            s.busy.iter().position(|b| b.compare_exchange(false, true, Ordering::AcqRel, Ordering::Acquire).is_ok())
        };
        if let Some(i) = take(&self.shared) {
            return Ok(Some(i as u32));
        }
        match self.settings.policy {
            CapturePolicy::Skip => {
                self.skipped += 1;
                Ok(None)
            }
            CapturePolicy::Wait => {
                self.waits += 1;
                let deadline = Instant::now() + WAIT_TIMEOUT;
                let mut g = self.shared.freed.0.lock().unwrap_or_else(|e| e.into_inner());
                loop {
                    if let Some(i) = take(&self.shared) {
                        return Ok(Some(i as u32));
                    }
                    self.worker_error()?;
                    let left = deadline.saturating_duration_since(Instant::now());
                    if left.is_zero() {
                        bail!("no capture slot came free within {WAIT_TIMEOUT:?}");
                    }
                    g = self.shared.freed.1.wait_timeout(g, left.min(Duration::from_millis(100))).unwrap().0;
                }
            }
        }
    }

    fn worker_error(&self) -> Result<()> {
        match self.shared.error.lock().unwrap_or_else(|e| e.into_inner()).clone() {
            Some(e) => Err(anyhow!("estimation worker: {e}")),
            None => Ok(()),
        }
    }

    /// Renders `frames` frames, capturing every `capture_every`-th (0: never); when `out` is
    /// given, every `out.1`-th frame is written as a PNG into `out.0`. `progress(frame)` after
    /// each frame. Ends with every frame done and every capture estimated or superseded.
    pub fn run(
        &mut self,
        frames: u64,
        capture_every: u64,
        out: Option<(&std::path::Path, u64)>,
        progress: &mut dyn FnMut(u64),
    ) -> Result<RunReport> {
        self.run_with(frames, &|frame| capture_every > 0 && (frame - 1) % capture_every == 0, out, progress)
    }

    /// `run` with the frames due for capture chosen by `capture_due(frame)` (the timeline value):
    /// the benchmark switches capture on and off within one run, so the pipeline never drains
    /// between the two.
    pub fn run_with(
        &mut self,
        frames: u64,
        capture_due: &dyn Fn(u64) -> bool,
        out: Option<(&std::path::Path, u64)>,
        progress: &mut dyn FnMut(u64),
    ) -> Result<RunReport> {
        if frames == 0 {
            bail!("--frames must be at least 1");
        }
        let rss_start = rss_bytes();
        let allocations0 = self.core.allocations_made();
        let (captures0, skipped0, waits0) = (self.captures, self.skipped, self.waits);
        let (throttle0, submissions0) = (self.renderer.frames().host_waits, self.renderer.frames().submissions);
        let est0 = self.shared.estimated.load(Ordering::Acquire);
        let sup0 = self.shared.superseded.load(Ordering::Acquire);
        let fail0 = self.shared.failed.load(Ordering::Acquire);
        let busy0 = self.shared.busy_ns.load(Ordering::Acquire);
        // Per-frame statistics in constant memory, allocated before the first frame: a run of
        // any length keeps the same footprint.
        let mut frame_ms = stats::LogHistogram::default();
        let mut latency = stats::SmallCounts::default();
        let mut written = 0u64;
        let mut cost = RecordCounts::default();
        let mut exposure: Option<f32> = None;
        let (w, h) = (self.renderer.config().width, self.renderer.config().height);
        let start = Instant::now();
        let mut last = start;
        for i in 0..frames {
            let frame = self.frame + 1;
            let light = self.light_of(frame);
            // The newest estimate, if the worker is not publishing right now.
            if let Ok(p) = self.shared.published.try_lock() {
                if let Some(e) = *p {
                    // Only identifiable estimates shade the object; otherwise keep the last one.
                    let usable = e.light.la.iter().chain(&e.light.ld).all(|x| x.is_finite());
                    if usable && self.in_use.is_none_or(|u| u.frame < e.frame) {
                        latency.push(frame - e.frame);
                        self.in_use = Some(e);
                    }
                }
            }
            let due = capture_due(frame);
            let slot = if due { self.acquire_slot()? } else { None };
            if let Some(s) = slot {
                self.slot_half[s as usize] = None;
            }
            // A refresh must not rewrite the half a pending capture reads in place.
            let bounce_half_pending = self.renderer.bounce_half().is_some_and(|h| {
                self.slot_half
                    .iter()
                    .enumerate()
                    .any(|(i, sh)| *sh == Some(1 - h) && self.shared.busy[i].load(Ordering::Acquire))
            });
            let write = out.is_some_and(|(_, k)| k > 0 && (frame - 1).is_multiple_of(k));
            let read = write || std::mem::take(&mut self.read_next);
            let estimate = self.in_use.map(|e| e.light.to_f32());
            let f = LoopFrame { light, estimate, capture_slot: slot, read_frame: read, bounce_half_pending };
            let (value, c) = self.renderer.render_frame(&f)?;
            cost = cost.plus(&c);
            debug_assert_eq!(value, frame);
            self.frame = frame;
            if let Some(slot) = slot {
                self.captures += 1;
                let sun_direction = light.sun_direction.normalize().into();
                let tx = self.jobs.as_ref().expect("open while the loop lives");
                let bounce_half = self.renderer.bounce_half();
                self.slot_half[slot as usize] = bounce_half;
                tx.try_send(Job { frame, slot, sun_direction, bounce_half })
                    .map_err(|_| anyhow!("estimation worker is gone"))?;
            }
            if let (true, Some((dir, _))) = (write, out) {
                // Writing frames is an explicit I/O edge: wait for this frame.
                self.renderer.wait_frame(value)?;
                let px = self.renderer.read_frame();
                let k = *exposure.get_or_insert_with(|| sunsky_model::colour::exposure_for(&px));
                let shown: Vec<[f32; 3]> = px.iter().map(|p| p.map(|x| x * k)).collect();
                let path = dir.join(format!("frame_{frame:06}.png"));
                sunsky_io::capture::save_png(&path, w, h, &shown, true).with_context(|| path.display().to_string())?;
                written += 1;
            }
            self.worker_error()?;
            let now = Instant::now();
            frame_ms.push((now - last).as_secs_f64() * 1e3);
            last = now;
            progress(i + 1);
        }
        self.renderer.wait_frames()?;
        // The run's time includes its last estimates: a capture's cost must not spill, unmeasured,
        // past the end of the run (the benchmark's blocks follow one another).
        self.drain()?;
        let elapsed = start.elapsed().as_secs_f64();
        let rss_end = rss_bytes();
        let device_bytes = self.core.allocator_totals().1;
        let frame_pct =
            Percentiles { p50: frame_ms.quantile(0.5), p95: frame_ms.quantile(0.95), p99: frame_ms.quantile(0.99) };
        let lat = Latency { p50: latency.quantile(0.5) as f64, max: latency.max() as f64 };
        let estimates = self.shared.estimated.load(Ordering::Acquire) - est0;
        let busy_ms = (self.shared.busy_ns.load(Ordering::Acquire) - busy0) as f64 / 1e6;
        let last_estimate = *self.shared.published.lock().unwrap_or_else(|e| e.into_inner());
        Ok(RunReport {
            frames,
            fps: frames as f64 / elapsed,
            frame_ms: frame_pct,
            captures_done: self.captures - captures0,
            captures_skipped: self.skipped - skipped0,
            captures_superseded: self.shared.superseded.load(Ordering::Acquire) - sup0,
            estimates_done: estimates,
            estimates_failed: self.shared.failed.load(Ordering::Acquire) - fail0,
            estimate_ms: if estimates > 0 { busy_ms / estimates as f64 } else { 0.0 },
            estimate_latency_frames: lat,
            rss_start_bytes: rss_start,
            rss_end_bytes: rss_end,
            device_bytes,
            pool_allocations_after_warmup: self.core.allocations_made() - allocations0,
            render_thread_waits: self.waits - waits0,
            gpu_throttle_waits: self.renderer.frames().host_waits - throttle0,
            submissions: self.renderer.frames().submissions - submissions0,
            frames_written: written,
            recorded: cost,
            last_estimate,
            bounce: self.renderer.bounce_counters(),
            capture_path: self.renderer.capture_path().clone(),
            lights: self.settings.lights,
            ref_lights: self.settings.ref_lights,
            width: w,
            height: h,
            device: self.core.device_name.clone(),
        })
    }

    /// Waits until the worker has released every slot (all captures estimated or superseded).
    fn drain(&mut self) -> Result<()> {
        let deadline = Instant::now() + WAIT_TIMEOUT;
        let mut g = self.shared.freed.0.lock().unwrap_or_else(|e| e.into_inner());
        while !self.shared.all_free() {
            self.worker_error()?;
            if Instant::now() > deadline {
                bail!("the estimation worker did not finish within {WAIT_TIMEOUT:?}");
            }
            g = self.shared.freed.1.wait_timeout(g, Duration::from_millis(50)).unwrap().0;
        }
        Ok(())
    }
}

impl Drop for FrameLoop {
    fn drop(&mut self) {
        self.jobs.take();
        if let Some(h) = self.worker.take() {
            let _ = h.join();
        }
    }
}
