//! Submission and readback over one timeline semaphore.
//!
//! Every submission signals the next value of the renderer's timeline semaphore; "is it done" is
//! always `completed() >= value`. Command buffers come from a small ring, and a slot is re-recorded
//! only after the host has seen its last value, waiting with `vkWaitSemaphores` and a timeout on
//! the calling thread (never a spin: polling costs a rendering core on lavapipe). With a single
//! queue the GPU never waits on a value the host signals later, which would deadlock.
//!
//! Images come back by `vkCmdCopyImageToBuffer` into the pool's mapped staging buffers, recorded
//! at the end of the frame's last submission; the host reads them in place once that submission's
//! value has completed.
//!
//! Destruction: the ring first waits for its own last submitted value (never the whole device:
//! other rings on the same core keep running), then destroys the command pool (which frees its
//! buffers) and the semaphore.

use crate::formats::Texel;
use crate::pool::{ImagePool, Staging, Target};
use crate::vk::VulkanCore;
use ash::vk;
use std::sync::Arc;
use std::time::Duration;

#[derive(Debug, thiserror::Error)]
pub enum SubmitError {
    #[error("the GPU did not finish submission {value} within {timeout:?} (device hung or lost)")]
    Timeout { value: u64, timeout: Duration },
    #[error("Vulkan: {0}")]
    Vk(#[from] vk::Result),
}

/// How long the host waits for one submission before calling the device hung.
pub const WAIT_TIMEOUT: Duration = Duration::from_secs(120);

pub struct CommandRing {
    core: Arc<VulkanCore>,
    pool: vk::CommandPool,
    buffers: Vec<vk::CommandBuffer>,
    /// Timeline value each slot last signalled.
    slot_values: Vec<u64>,
    next_slot: usize,
    timeline: vk::Semaphore,
    submitted: u64,
    /// Submissions and host waits since creation (the counters tests read).
    pub submissions: u64,
    pub host_waits: u64,
}

impl CommandRing {
    pub fn new(core: Arc<VulkanCore>, slots: usize) -> Result<Self, vk::Result> {
        let d = &core.device;
        // SAFETY: a command pool of the device's one queue family, on a live device.
        let pool = unsafe {
            d.create_command_pool(
                &vk::CommandPoolCreateInfo::default()
                    .queue_family_index(core.queue_family)
                    .flags(vk::CommandPoolCreateFlags::RESET_COMMAND_BUFFER),
                None,
            )?
        };
        // SAFETY: `pool` was just made and is used by this ring alone.
        let buffers = unsafe {
            d.allocate_command_buffers(
                &vk::CommandBufferAllocateInfo::default()
                    .command_pool(pool)
                    .level(vk::CommandBufferLevel::PRIMARY)
                    .command_buffer_count(slots as u32),
            )?
        };
        let mut ty =
            vk::SemaphoreTypeCreateInfo::default().semaphore_type(vk::SemaphoreType::TIMELINE).initial_value(0);
        // SAFETY: a timeline semaphore (the device enabled timelineSemaphore, checked at pick).
        let timeline = unsafe { d.create_semaphore(&vk::SemaphoreCreateInfo::default().push_next(&mut ty), None)? };
        Ok(CommandRing {
            core,
            pool,
            slot_values: vec![0; buffers.len()],
            buffers,
            next_slot: 0,
            timeline,
            submitted: 0,
            submissions: 0,
            host_waits: 0,
        })
    }

    /// Waits (host side, with timeout) until the next slot is free, then begins recording it.
    pub fn begin(&mut self) -> Result<vk::CommandBuffer, SubmitError> {
        let slot = self.next_slot;
        self.wait(self.slot_values[slot])?;
        let cb = self.buffers[slot];
        // SAFETY: the slot's last submission has completed (waited above), so its buffer is not
        // pending; the pool allows resetting single buffers.
        unsafe {
            self.core.device.reset_command_buffer(cb, vk::CommandBufferResetFlags::empty())?;
            self.core.device.begin_command_buffer(
                cb,
                &vk::CommandBufferBeginInfo::default().flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT),
            )?;
        }
        Ok(cb)
    }

    /// Ends and submits the buffer from the last `begin`; returns the value it will signal.
    pub fn submit(&mut self, cb: vk::CommandBuffer) -> Result<u64, SubmitError> {
        let slot = self.next_slot;
        debug_assert_eq!(cb, self.buffers[slot]);
        // SAFETY: `cb` is the buffer `begin` started recording (asserted above).
        unsafe { self.core.device.end_command_buffer(cb)? };
        // Count the value only once the queue has taken it: a failed submit must not leave the
        // host waiting for a value nobody will signal.
        self.core.submit_signal(cb, self.timeline, self.submitted + 1)?;
        self.submitted += 1;
        self.slot_values[slot] = self.submitted;
        self.next_slot = (slot + 1) % self.buffers.len();
        self.submissions += 1;
        Ok(self.submitted)
    }

    /// The highest value the GPU has completed (a cheap query; never loop on it).
    pub fn completed(&self) -> Result<u64, SubmitError> {
        // SAFETY: a query of this ring's live timeline semaphore.
        Ok(unsafe { self.core.device.get_semaphore_counter_value(self.timeline)? })
    }

    /// The slot the next `begin` records into.
    pub fn next_slot(&self) -> usize {
        self.next_slot
    }

    /// The timeline semaphore (workers wait on its values).
    pub fn timeline(&self) -> vk::Semaphore {
        self.timeline
    }

    pub fn last_submitted(&self) -> u64 {
        self.submitted
    }

    /// Blocks the calling thread until `value` completes (or the timeout passes).
    pub fn wait(&mut self, value: u64) -> Result<(), SubmitError> {
        if value == 0 || self.completed()? >= value {
            return Ok(());
        }
        self.host_waits += 1;
        let sems = [self.timeline];
        let values = [value];
        let info = vk::SemaphoreWaitInfo::default().semaphores(&sems).values(&values);
        // SAFETY: a host wait on this ring's timeline, bounded by the timeout; `info`'s arrays live
        // until the call returns.
        match unsafe { self.core.device.wait_semaphores(&info, WAIT_TIMEOUT.as_nanos() as u64) } {
            Ok(()) => Ok(()),
            Err(vk::Result::TIMEOUT) => Err(SubmitError::Timeout { value, timeout: WAIT_TIMEOUT }),
            Err(e) => Err(e.into()),
        }
    }

    pub fn wait_all(&mut self) -> Result<(), SubmitError> {
        self.wait(self.submitted)
    }

    /// Waits for every submission before its owner destroys what they use: for this ring's last
    /// value, and, if that wait fails (a device that does not finish within the timeout), for
    /// the whole device, so that nothing is destroyed under work still running.
    pub fn wait_before_drop(&mut self) {
        if self.wait_all().is_err() {
            // SAFETY: a plain wait on the live device; it blocks until all its queues are idle.
            let _ = unsafe { self.core.device.device_wait_idle() };
        }
    }
}

impl Drop for CommandRing {
    fn drop(&mut self) {
        self.wait_before_drop();
        let d = &self.core.device;
        // SAFETY: every buffer of the pool has completed (waited above) and nothing else uses
        // the pool or the semaphore.
        unsafe {
            d.destroy_command_pool(self.pool, None);
            d.destroy_semaphore(self.timeline, None);
        }
    }
}

/// Records a copy of the whole target `image` (GENERAL layout) into `staging`, texel for
/// texel: both are typed by the same texel, so the copy cannot mix formats or overrun.
pub fn record_copy<T: Texel>(
    core: &VulkanCore,
    cb: vk::CommandBuffer,
    pool: &ImagePool,
    image: Target<T>,
    staging: Staging<T>,
) {
    let img = pool.target(image);
    let (w, h) = (img.desc.width, img.desc.height);
    let bytes = w as u64 * h as u64 * T::BYTES;
    assert!(
        staging.texels() >= w as usize * h as usize && pool.buffer(staging.id()).size >= bytes,
        "staging of {} texels cannot hold {w}x{h}",
        staging.texels()
    );
    let region = rows_region(w, 0, h, 0);
    let buffer = pool.buffer(staging.id()).buffer;
    // The buffer holds w x h texels of the image's format (checked above).
    // SAFETY: `cb` is recording outside a pass; the image (GENERAL, TRANSFER_SRC) and buffer
    // (TRANSFER_DST) are live pool objects and the regions were built to fit both.
    unsafe { core.cmd_copy_image_to_buffer(cb, img.image, buffer, &[region]) }
}

/// A copy of `rows` rows from row `y` of a single-layer colour image `w` texels wide into a
/// buffer, from byte `offset` on (tightly packed rows).
pub fn rows_region(w: u32, y: u32, rows: u32, offset: u64) -> vk::BufferImageCopy {
    vk::BufferImageCopy {
        buffer_offset: offset,
        buffer_row_length: 0,
        buffer_image_height: 0,
        image_subresource: vk::ImageSubresourceLayers {
            aspect_mask: vk::ImageAspectFlags::COLOR,
            mip_level: 0,
            base_array_layer: 0,
            layer_count: 1,
        },
        image_offset: vk::Offset3D { x: 0, y: y as i32, z: 0 },
        image_extent: vk::Extent3D { width: w, height: rows, depth: 1 },
    }
}

/// Makes device writes (copies, compute stores) visible to host reads (before the signal).
pub fn record_host_read_barrier(core: &VulkanCore, cb: vk::CommandBuffer) {
    // SAFETY: `cb` is recording outside a rendering pass; the scopes are valid flag sets for the
    // one queue.
    unsafe {
        core.cmd_memory_barrier(
            cb,
            (vk::PipelineStageFlags::ALL_COMMANDS, vk::AccessFlags::MEMORY_WRITE),
            (vk::PipelineStageFlags::HOST, vk::AccessFlags::HOST_READ),
        )
    }
}
