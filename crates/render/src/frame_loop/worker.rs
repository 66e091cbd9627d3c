//! The estimation worker of the real-time loop: it waits (vkWaitSemaphores with a timeout,
//! never a spin) for a capture's frame, takes the newest completed capture (older completed
//! ones are counted as superseded and released), estimates from the mapped slot in place,
//! publishes the estimate, and only then releases the slot, so a drained loop
//! (every slot free) has counted and published everything. It runs at a lower priority than
//! the render thread: on a CPU device, load costs estimates, not frames.

use super::record::EstimateRecord;
use crate::renderer::CaptureMemory;
use ash::vk;
use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, TryRecvError};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};
use sunsky_gpu::readback::WAIT_TIMEOUT;
use sunsky_gpu::vk::VulkanCore;
use sunsky_model::estimator::{estimate_packed, EstimateOptions, PackedInput};

pub(super) struct Job {
    pub frame: u64,
    pub slot: u32,
    pub sun_direction: [f32; 3],
    /// The bounce cache's half the capture's frame read (with bounce light).
    pub bounce_half: Option<u32>,
}

/// Mapped staging memory the worker reads (owned by the renderer's pool, which outlives the worker).
pub(super) struct SlotMemory {
    pub slots: Vec<CaptureMemory>,
}
// SAFETY: the pointers stay valid while the renderer lives (the worker is joined before it
// drops), and a slot is read only while the slot flag gives the worker sole use of it.
unsafe impl Send for SlotMemory {}

pub(super) struct Shared {
    pub(super) busy: Vec<AtomicBool>,
    pub(super) freed: (Mutex<()>, Condvar),
    pub(super) published: Mutex<Option<EstimateRecord>>,
    pub(super) history: Mutex<Vec<EstimateRecord>>,
    pub(super) estimated: AtomicU64,
    pub(super) superseded: AtomicU64,
    /// Published estimates whose La or Ld differ from the one before (`FrameLoop::changes`).
    pub(super) changes: AtomicU64,
    pub(super) failed: AtomicU64,
    /// Nanoseconds the worker spent estimating (not waiting).
    pub(super) busy_ns: AtomicU64,
    pub(super) error: Mutex<Option<String>>,
}

impl Shared {
    pub(super) fn release(&self, slot: u32) {
        self.busy[slot as usize].store(false, Ordering::Release);
        let _g = self.freed.0.lock().unwrap_or_else(|e| e.into_inner());
        self.freed.1.notify_all();
    }
    pub(super) fn all_free(&self) -> bool {
        self.busy.iter().all(|b| !b.load(Ordering::Acquire))
    }
}

/// Nice value of the estimation worker (0 normal, 19 lowest).
const WORKER_NICE: libc::c_int = 10;

#[allow(clippy::too_many_arguments)]
pub(super) fn worker(
    core: Arc<VulkanCore>,
    timeline: vk::Semaphore,
    rx: Receiver<Job>,
    memory: SlotMemory,
    shared: Arc<Shared>,
    opt: EstimateOptions,
    delay: Duration,
    slots: usize,
) {
    let fail = |e: String| {
        *shared.error.lock().unwrap_or_else(|p| p.into_inner()) = Some(e);
    };
    // Estimation is off the hot path: on a CPU device the rasterizer's threads share the cores
    // with this one, so this thread yields to them (Linux: a thread's own nice value). A busy
    // machine then costs estimates (more captures skipped or superseded, more latency), not FPS.
    #[cfg(target_os = "linux")]
    // SAFETY: gettid has no preconditions; setpriority on this thread's own id only lowers its
    // priority (a failure is harmless and ignored).
    unsafe {
        let tid = libc::syscall(libc::SYS_gettid) as libc::id_t;
        libc::setpriority(libc::PRIO_PROCESS, tid, WORKER_NICE);
    }
    // SAFETY: the loop's timeline semaphore outlives this thread (the loop joins it first).
    let completed = || unsafe { core.device.get_semaphore_counter_value(timeline) };
    let wait = |value: u64| -> Result<(), String> {
        let (sems, values) = ([timeline], [value]);
        let info = vk::SemaphoreWaitInfo::default().semaphores(&sems).values(&values);
        // SAFETY: as above; a host wait bounded by the timeout.
        unsafe { core.device.wait_semaphores(&info, WAIT_TIMEOUT.as_nanos() as u64) }
            .map_err(|e| format!("waiting for frame {value}: {e}"))
    };
    let mut pending: VecDeque<Job> = VecDeque::with_capacity(slots + 1);
    loop {
        if pending.is_empty() {
            match rx.recv() {
                Ok(j) => pending.push_back(j),
                Err(_) => return, // the loop closed the channel and nothing is left
            }
        }
        loop {
            match rx.try_recv() {
                Ok(j) => pending.push_back(j),
                Err(TryRecvError::Empty) | Err(TryRecvError::Disconnected) => break,
            }
        }
        let done = match completed() {
            Ok(v) => v,
            Err(e) => return fail(format!("semaphore: {e}")),
        };
        // The newest completed capture wins; older completed ones are superseded.
        let job = match pending.iter().rposition(|j| j.frame <= done) {
            Some(k) => {
                for old in pending.drain(..k) {
                    shared.superseded.fetch_add(1, Ordering::AcqRel);
                    shared.release(old.slot);
                }
                pending.pop_front().expect("k-th job")
            }
            None => {
                let j = pending.pop_front().expect("non-empty");
                if let Err(e) = wait(j.frame) {
                    return fail(e);
                }
                j
            }
        };
        let m = memory.slots[job.slot as usize];
        // SAFETY: the frame that filled this slot has completed (its timeline value was reached,
        // and its last command makes device writes visible to the host); the slot flag gives
        // this thread sole use until `release`; the surface was written once before the loop
        // started. The layouts are those `LoopRenderer::capture_memory` documents; the bounce
        // cache's half was complete before the frame (its steps came earlier in submission
        // order) and the render thread starts no refresh of it while this slot is busy.
        let inp = unsafe {
            PackedInput {
                surface: std::slice::from_raw_parts(m.surface as *const [f32; 8], m.pixels),
                radiance: std::slice::from_raw_parts(m.radiance as *const [f32; 4], m.pixels),
                sun_shadow: std::slice::from_raw_parts(m.sun_shadow as *const f32, m.pixels),
                sun_direction: job.sun_direction,
                sun_up: sunsky_model::model::sun_up(job.sun_direction.into(), sunsky_model::model::UP),
                // The rows the renderer copied, and only those.
                width: m.width,
                row_step: m.row_step,
                // The cache's half the frame read, in place: no refresh rewrites it while this
                // slot is busy (`LoopFrame::bounce_half_pending`).
                terms: m
                    .bounce
                    .zip(job.bounce_half)
                    .map(|(b, h)| std::slice::from_raw_parts(b[h as usize] as *const [f32; 4], 2 * m.pixels)),
            }
        };
        let t0 = Instant::now();
        let est = estimate_packed(&inp, &opt);
        shared.busy_ns.fetch_add(t0.elapsed().as_nanos() as u64, Ordering::AcqRel);
        if !delay.is_zero() {
            std::thread::sleep(delay);
        }
        let rec = EstimateRecord::new(job.frame, &est);
        if rec.light.la.iter().chain(&rec.light.ld).any(|x| !x.is_finite()) {
            shared.failed.fetch_add(1, Ordering::AcqRel);
        }
        let mut hist = shared.history.lock().unwrap_or_else(|p| p.into_inner());
        if hist.len() < hist.capacity() {
            hist.push(rec); // never grows past what was reserved
        }
        drop(hist);
        let mut published = shared.published.lock().unwrap_or_else(|p| p.into_inner());
        if published.is_none_or(|old| old.light.la != rec.light.la || old.light.ld != rec.light.ld) {
            shared.changes.fetch_add(1, Ordering::AcqRel);
        }
        *published = Some(rec);
        drop(published);
        shared.estimated.fetch_add(1, Ordering::AcqRel);
        // Released last: a drained loop (every slot free) has counted and published everything.
        shared.release(job.slot);
    }
}
