//! The real-time loop's capture slots: where a capture lands (zero-copy: a slot's own linear,
//! host-visible images, rendered into; copy: a slot of one staging buffer, copied into), which
//! path a device takes and why, the rows a copy copies, and where a capture lies in mapped
//! memory for the estimation worker (`CaptureMemory`).

use super::RenderError;
use ash::vk;
use gpu_allocator::MemoryLocation;
use sunsky_gpu::formats::{Radiance, SunShadow, Texel, CAPTURE_BYTES_PER_PIXEL};
use sunsky_gpu::pool::{BufferId, ImagePool, PoolError, Target};
use sunsky_gpu::readback::rows_region;
use sunsky_io::settings;

/// How captures reach the memory the estimator reads.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum CapturePath {
    /// Zero-copy where the device can, else copy; the loop reports which and why.
    #[default]
    Auto,
    /// A capture frame renders its camera view and `s` into the slot's linear, host-visible
    /// images; nothing is copied. An error where the device cannot.
    ZeroCopy,
    /// The rows the estimate reads are copied from the views' targets into a staging slot.
    Copy,
}

impl std::str::FromStr for CapturePath {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "auto" => Ok(CapturePath::Auto),
            "zero-copy" => Ok(CapturePath::ZeroCopy),
            "copy" => Ok(CapturePath::Copy),
            _ => Err(format!("capture path '{s}': expected auto, zero-copy or copy")),
        }
    }
}

/// The loop's captures: how many staging slots, and by which path.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CaptureSettings {
    pub slots: u32,
    pub path: CapturePath,
}

/// The path a loop's captures took, and why (`LoopRenderer::capture_path`).
#[derive(Clone, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct CapturePathChoice {
    /// "zero-copy" or "copy".
    pub path: &'static str,
    pub reason: String,
}

/// Where captures land.
pub(super) enum CaptureSlots {
    /// Per slot, the camera view's radiance and the digital view's `s`, linear and
    /// host-visible: a capture frame renders into them, the worker reads them in place.
    ZeroCopy { radiance: Vec<Target<Radiance>>, sun_shadow: Vec<Target<SunShadow>> },
    /// One staging buffer: per slot the radiance, then `s` (`CAPTURE_BYTES_PER_PIXEL` per
    /// pixel), copied from the views' targets.
    Copy { packed: BufferId, slot_bytes: u64 },
}

/// Zero-copy capture slots, or why the device cannot have them (`Ok(Err(reason))`; nothing
/// made then, but for images made before one whose rows turn out not to be packed or whose
/// memory cannot be had).
fn zero_copy_slots(
    pool: &mut ImagePool,
    w: u32,
    h: u32,
    slots: u32,
) -> Result<Result<CaptureSlots, String>, RenderError> {
    for desc in [ImagePool::host_target_desc::<Radiance>(w, h), ImagePool::host_target_desc::<SunShadow>(w, h)] {
        if let Err(reason) = pool.host_target_support(&desc) {
            return Ok(Err(reason));
        }
    }
    let (mut radiance, mut sun_shadow) = (Vec::new(), Vec::new());
    for k in 0..slots {
        let made =
            pool.create_host_target::<SunShadow>(&format!("capture slot {k}: s (zero-copy)"), w, h).and_then(|s| {
                Ok((s, pool.create_host_target::<Radiance>(&format!("capture slot {k}: radiance (zero-copy)"), w, h)?))
            });
        match made {
            Ok((s, r)) => {
                sun_shadow.push(s);
                radiance.push(r);
            }
            Err(PoolError::Unsupported { reason, .. }) => return Ok(Err(reason)),
            // No host-visible memory type takes a linear image of this kind.
            Err(PoolError::Alloc(e)) => return Ok(Err(format!("no memory for a linear capture image: {e}"))),
            Err(e) => return Err(e.into()),
        }
    }
    Ok(Ok(CaptureSlots::ZeroCopy { radiance, sun_shadow }))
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

/// Where a loop capture lies in mapped memory (see `LoopRenderer::capture_memory`).
#[derive(Clone, Copy, Debug)]
pub struct CaptureMemory {
    pub pixels: usize,
    /// Image width, and the rows the estimate reads: every `row_step`-th (`set_capture_rows`).
    /// On the copy path only those rows are copied and the others hold NaN; zero-copy, every
    /// row is the frame's.
    pub width: usize,
    pub row_step: usize,
    /// `pixels` x `formats::Surface`.
    pub surface: *const u8,
    /// `pixels` x `formats::Radiance`.
    pub radiance: *const u8,
    /// `pixels` x `formats::SunShadow`.
    pub sun_shadow: *const u8,
    /// With bounce light, the two halves of the bounce cache at the digital view's pixels:
    /// `pixels` x (sky RGBA, sun RGBA) as f32 each. A capture reads the half its frame read
    /// (`LoopRenderer::bounce_half`), in place: it is not copied per capture, and a refresh
    /// never rewrites a half a pending capture reads (`LoopFrame::bounce_half_pending`).
    pub bounce: Option<[*const u8; 2]>,
}

/// The loop's capture slots (`CaptureSlots`), the path they take and why, and on the copy path
/// the copies of radiance and `s` into each: every `rows`-th row (`set_rows`), each at its
/// place in the slot's full-image layout (empty zero-copy).
pub(super) struct Captures {
    pub(super) slots: CaptureSlots,
    pub(super) path: CapturePathChoice,
    pub(super) count: u32,
    pub(super) copies: Vec<[Vec<vk::BufferImageCopy>; 2]>,
    pub(super) rows: u32,
}

impl Captures {
    /// The slots `capture` asks for at `w` x `h`, in `pool` (before it freezes): zero-copy
    /// where asked for or `auto` and the device can, else copy (its reason kept).
    pub(super) fn create(
        pool: &mut ImagePool,
        w: u32,
        h: u32,
        capture: CaptureSettings,
    ) -> Result<Captures, RenderError> {
        settings::capture_slots(capture.slots)?;
        // A discrete GPU would render the camera view into system memory over its bus and
        // sample it back from there every capture frame: `auto` copies there (zero-copy is
        // measured on lavapipe only so far; it may be asked for).
        let shares_memory =
            matches!(pool.core().device_type, vk::PhysicalDeviceType::CPU | vk::PhysicalDeviceType::INTEGRATED_GPU);
        let zero_copy = match capture.path {
            CapturePath::Copy => Err("asked for (capture path copy)".to_string()),
            CapturePath::Auto if !shares_memory => Err(
                "a discrete GPU: the camera view would be rendered into system memory (ask for zero-copy to try it)"
                    .to_string(),
            ),
            CapturePath::Auto | CapturePath::ZeroCopy => zero_copy_slots(pool, w, h, capture.slots)?,
        };
        let (slots, path) = match zero_copy {
            Ok(slots) => {
                let reason = "the device renders to linear host-visible images with packed rows".to_string();
                (slots, CapturePathChoice { path: "zero-copy", reason })
            }
            Err(reason) if capture.path == CapturePath::ZeroCopy => {
                return Err(RenderError::Config(format!("zero-copy capture is not available: {reason}")));
            }
            Err(reason) => {
                let slot_bytes = w as u64 * h as u64 * CAPTURE_BYTES_PER_PIXEL;
                let packed = pool.create_buffer(
                    "capture slots (radiance, s)",
                    slot_bytes * capture.slots as u64,
                    vk::BufferUsageFlags::TRANSFER_DST,
                    MemoryLocation::GpuToCpu,
                )?;
                (CaptureSlots::Copy { packed, slot_bytes }, CapturePathChoice { path: "copy", reason })
            }
        };
        let mut c = Captures { slots, path, count: capture.slots, copies: vec![], rows: 1 };
        c.set_copies((w, h), 1);
        Ok(c)
    }

    fn set_copies(&mut self, (w, h): (u32, u32), step: u32) {
        let px = w as u64 * h as u64;
        let (rad, vis) = (<Radiance as Texel>::BYTES, <SunShadow as Texel>::BYTES);
        self.copies = match self.slots {
            CaptureSlots::Copy { slot_bytes, .. } => (0..self.count as u64)
                .map(|slot| {
                    let at = slot * slot_bytes;
                    [row_copies(w, h, step, at, rad), row_copies(w, h, step, at + rad * px, vis)]
                })
                .collect(),
            CaptureSlots::ZeroCopy { .. } => Vec::new(),
        };
        self.rows = step;
    }

    /// Every `step`-th row of radiance and `s` is what the loop's estimate reads, and on the
    /// copy path all a capture copies. The rows no copy writes are set to NaN in `pool`'s
    /// staging slots, so that a reader straying from the copied rows finds unusable pixels, not
    /// a stale capture. Zero-copy captures hold every row.
    pub(super) fn set_rows(&mut self, pool: &mut ImagePool, (w, h): (u32, u32), step: u32) -> Result<(), RenderError> {
        if step == 0 || step > h {
            return Err(RenderError::Config(format!("capture row step {step} must be within 1..={h}")));
        }
        self.set_copies((w, h), step);
        let CaptureSlots::Copy { packed, slot_bytes } = self.slots else { return Ok(()) };
        let mut copied = vec![false; h as usize];
        for r in &self.copies[0][0] {
            let y = r.image_offset.y as usize;
            copied[y..y + r.image_extent.height as usize].fill(true);
        }
        let (px, slot_bytes, w) = (w as usize * h as usize, slot_bytes as usize, w as usize);
        let bytes = pool.buffer_mut(packed).mapped_mut();
        for slot in bytes.chunks_exact_mut(slot_bytes) {
            let (radiance, shadow) = slot.split_at_mut(<Radiance as Texel>::BYTES as usize * px);
            let radiance: &mut [Radiance] = bytemuck::cast_slice_mut(radiance);
            let shadow: &mut [SunShadow] = bytemuck::cast_slice_mut(shadow);
            for y in (0..h as usize).filter(|&y| !copied[y]) {
                radiance[w * y..w * (y + 1)].fill(Radiance([f32::NAN; 4]));
                shadow[w * y..w * (y + 1)].fill(SunShadow(f32::NAN));
            }
        }
        Ok(())
    }

    /// Where slot `slot`'s radiance and `s` lie in `pool`'s mapped memory (`px` pixels); None
    /// for a slot out of range or an image not mapped.
    pub(super) fn mapped(&self, pool: &ImagePool, slot: u32, px: usize) -> Option<(*const u8, *const u8)> {
        if slot >= self.count {
            return None;
        }
        Some(match &self.slots {
            CaptureSlots::Copy { packed, slot_bytes } => {
                let bytes = pool.buffer(*packed).mapped();
                let start = (slot as u64 * slot_bytes) as usize;
                (bytes[start..].as_ptr(), bytes[start + <Radiance as Texel>::BYTES as usize * px..].as_ptr())
            }
            // Rows packed (`create_host_target` refuses others) and mapped (host-visible).
            CaptureSlots::ZeroCopy { radiance, sun_shadow } => (
                pool.target(radiance[slot as usize]).mapped()?.as_ptr(),
                pool.target(sun_shadow[slot as usize]).mapped()?.as_ptr(),
            ),
        })
    }
}
