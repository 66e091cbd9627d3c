//! The one image pool. Every render target, shadow-map array, staging buffer and scene asset
//! (vertex buffers, material textures) is created here up front, for a given resolution and
//! light batch size; then the pool is frozen and any further creation is an error. Nothing is
//! created or freed per frame, and `stats()` proves it (tests render 500 frames and compare).
//!
//! Targets and staging buffers are typed by their texel (`Target<T>`, `Staging<T>`, with `T` from
//! `formats`): a target's format, a staging buffer's size and what a reader gets back (`&[T]`)
//! come from one table.
//!
//! Destruction: the pool destroys views, then images and buffers, then frees their memory via
//! gpu-allocator, in reverse creation order. It does not wait for the device: its owner
//! (`renderer::RenderContext`) has waited for the last timeline value of every ring that used
//! these resources before the pool drops. It holds the core's `Arc`, so the core outlives it.

use crate::formats::Texel;

mod resource;
mod transient;

use crate::vk::VulkanCore;
use ash::vk;
use gpu_allocator::vulkan::{Allocation, AllocationCreateDesc, AllocationScheme};
use gpu_allocator::MemoryLocation;
use resource::BufferDesc;
pub use resource::{BufferId, ImageDesc, ImageId, PoolBuffer, PoolImage, Staging, Target};
use std::sync::Arc;
pub use transient::TransientPool;

fn mib(bytes: &u64) -> String {
    format!("{:.1}", *bytes as f64 / (1 << 20) as f64)
}

#[derive(Debug, thiserror::Error)]
pub enum PoolError {
    #[error("the image pool is frozen: '{0}' would be a per-frame allocation")]
    Frozen(String),
    #[error(
        "'{name}' ({} MiB) would exceed the image pool's budget of {} MiB ({} MiB in use; the default budget is 3/4 of the device's largest memory heap): {}",
        mib(.bytes), mib(.budget), mib(.used), .sizing.advice()
    )]
    OverBudget { name: String, bytes: u64, used: u64, budget: u64, sizing: Sizing },
    #[error("Vulkan: {0}")]
    Vk(#[from] vk::Result),
    #[error("allocator: {0}")]
    Alloc(#[from] gpu_allocator::AllocationError),
    /// The device cannot give what was asked (a feature, not a budget): the caller may fall back.
    #[error("'{name}': {reason}")]
    Unsupported { name: String, reason: String },
}

/// Live allocations and bytes owned by the pool.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PoolStats {
    pub allocations: usize,
    pub bytes: u64,
    pub images: usize,
    pub buffers: usize,
}

/// What sizes a resource, so that a budget missed names it: a caller whose flags differ (photo
/// mode, where the photo sets the view's size) words its own advice from this.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sizing {
    /// A target the size of the view.
    View,
    /// Staging the size of the view.
    Staging,
    /// Shadow maps (their resolution and the batch).
    ShadowMaps,
}

impl Sizing {
    /// The advice as the command line's flags say it.
    pub fn advice(self) -> &'static str {
        match self {
            Sizing::View => "lower --width / --height (targets the size of the view)",
            Sizing::Staging => "lower --width / --height (staging the size of the view)",
            Sizing::ShadowMaps => "lower --shadow-res / --ref-shadow-res, or --batch (shadow maps)",
        }
    }

    /// Layered images are shadow-map arrays, square single-layer depth images sun maps;
    /// everything else is the size of the view. The same for a new image and one the
    /// transient pool hands back.
    fn of_image(name: &str, desc: &ImageDesc) -> Sizing {
        if desc.layers > 1 || desc.per_layer_views || (desc.is_depth() && name.contains("map")) {
            Sizing::ShadowMaps
        } else {
            Sizing::View
        }
    }
}

pub struct ImagePool {
    core: Arc<VulkanCore>,
    images: Vec<PoolImage>,
    buffers: Vec<PoolBuffer>,
    frozen: bool,
    budget: u64,
    bytes: u64,
    /// Where resources come from first and go back to (`transient`), if anywhere.
    transients: Option<TransientPool>,
}

impl ImagePool {
    /// `budget`: most bytes the pool may hold; creation past it fails with a clear error.
    pub fn new(core: Arc<VulkanCore>, budget: u64) -> Self {
        Self::with_transients(core, budget, None)
    }

    /// `new`, taking resources of the same description from `transients` before making any
    /// and giving all of them back when it drops (`transient`).
    pub fn with_transients(core: Arc<VulkanCore>, budget: u64, transients: Option<TransientPool>) -> Self {
        ImagePool { core, images: Vec::new(), buffers: Vec::new(), frozen: false, budget, bytes: 0, transients }
    }

    pub fn core(&self) -> &Arc<VulkanCore> {
        &self.core
    }
    pub fn budget(&self) -> u64 {
        self.budget
    }

    /// After this, every create call fails: the frame loop cannot allocate.
    pub fn freeze(&mut self) {
        self.frozen = true;
    }
    pub fn is_frozen(&self) -> bool {
        self.frozen
    }

    pub fn stats(&self) -> PoolStats {
        let allocations = self.images.iter().filter(|i| i.allocation.is_some()).count()
            + self.buffers.iter().filter(|b| b.allocation.is_some()).count();
        PoolStats { allocations, bytes: self.bytes, images: self.images.len(), buffers: self.buffers.len() }
    }

    /// `sizing` says what sizes this resource (the error's advice).
    fn check(&self, name: &str, bytes: u64, sizing: Sizing) -> Result<(), PoolError> {
        if self.frozen {
            return Err(PoolError::Frozen(name.to_string()));
        }
        if self.bytes + bytes > self.budget {
            let (used, budget) = (self.bytes, self.budget);
            return Err(PoolError::OverBudget { name: name.into(), bytes, used, budget, sizing });
        }
        Ok(())
    }

    pub fn create_image(&mut self, name: &str, desc: ImageDesc) -> Result<ImageId, PoolError> {
        if let Some(mut img) = self.transients.as_ref().and_then(|t| t.take_image(&desc)) {
            if let Err(e) = self.check(name, img.bytes, Sizing::of_image(name, &desc)) {
                self.transients.as_ref().expect("taken from it").give_image(img);
                return Err(e);
            }
            img.name = name.into();
            self.bytes += img.bytes;
            self.images.push(img);
            return Ok(ImageId(self.images.len() - 1));
        }
        let d = &self.core.device;
        let info = vk::ImageCreateInfo::default()
            .image_type(vk::ImageType::TYPE_2D)
            .format(desc.format)
            .extent(vk::Extent3D { width: desc.width, height: desc.height, depth: 1 })
            .mip_levels(1)
            .array_layers(desc.layers)
            .samples(vk::SampleCountFlags::TYPE_1)
            .tiling(if desc.host_visible { vk::ImageTiling::LINEAR } else { vk::ImageTiling::OPTIMAL })
            .usage(desc.usage)
            .sharing_mode(vk::SharingMode::EXCLUSIVE)
            .initial_layout(vk::ImageLayout::UNDEFINED);
        // SAFETY: `info` is a complete 2D image description living until the call returns.
        let image = unsafe { d.create_image(&info, None)? };
        // SAFETY: `image` was just created on this device.
        let req = unsafe { d.get_image_memory_requirements(image) };
        let host = if desc.host_visible {
            let sub = vk::ImageSubresource { aspect_mask: vk::ImageAspectFlags::COLOR, mip_level: 0, array_layer: 0 };
            // SAFETY: `image` is a live linear colour image with this subresource.
            let layout = unsafe { d.get_image_subresource_layout(image, sub) };
            // Readers index texels as `y * width + x`: rows must be packed.
            let row = desc.width as u64 * crate::formats::texel_bytes(desc.format);
            if layout.row_pitch != row {
                // SAFETY: the image was never bound or used.
                unsafe { d.destroy_image(image, None) };
                let reason = format!("linear rows are {} bytes apart, not packed ({row} bytes)", layout.row_pitch);
                return Err(PoolError::Unsupported { name: name.into(), reason });
            }
            Some(layout)
        } else {
            None
        };
        if let Err(e) = self.check(name, req.size, Sizing::of_image(name, &desc)) {
            // SAFETY: the image was never bound or used.
            unsafe { d.destroy_image(image, None) };
            return Err(e);
        }
        self.core.count_allocation();
        let allocation = self.core.allocator().allocate(&AllocationCreateDesc {
            name,
            requirements: req,
            // Host-visible images are read by the host in place (cached memory, like staging).
            location: if desc.host_visible { MemoryLocation::GpuToCpu } else { MemoryLocation::GpuOnly },
            linear: desc.host_visible,
            allocation_scheme: AllocationScheme::GpuAllocatorManaged,
        });
        let allocation = match allocation {
            Ok(a) => a,
            Err(e) => {
                // SAFETY: the image was never bound or used.
                unsafe { d.destroy_image(image, None) };
                return Err(e.into());
            }
        };
        // From here on a failure must give back the image and its memory.
        let cleanup = |core: &VulkanCore, views: &[vk::ImageView], allocation: Allocation| {
            // SAFETY: the views and the image were made here and never used by any command.
            unsafe {
                for v in views {
                    core.device.destroy_image_view(*v, None);
                }
                core.device.destroy_image(image, None);
            }
            let _ = core.allocator().free(allocation);
        };
        // SAFETY: the allocation was made for this image's requirements and is bound once.
        if let Err(e) = unsafe { d.bind_image_memory(image, allocation.memory(), allocation.offset()) } {
            cleanup(&self.core, &[], allocation);
            return Err(e.into());
        }
        let aspect = if desc.is_depth() { vk::ImageAspectFlags::DEPTH } else { vk::ImageAspectFlags::COLOR };
        let make_view = |base: u32, count: u32, ty: vk::ImageViewType| {
            let vi =
                vk::ImageViewCreateInfo::default().image(image).view_type(ty).format(desc.format).subresource_range(
                    vk::ImageSubresourceRange {
                        aspect_mask: aspect,
                        base_mip_level: 0,
                        level_count: 1,
                        base_array_layer: base,
                        layer_count: count,
                    },
                );
            // SAFETY: `image` is live and bound; the view's range lies within its layers.
            unsafe { d.create_image_view(&vi, None) }
        };
        let ty = if desc.layers > 1 || desc.per_layer_views {
            vk::ImageViewType::TYPE_2D_ARRAY
        } else {
            vk::ImageViewType::TYPE_2D
        };
        let mut views = Vec::new();
        let range = if desc.per_layer_views { 0..desc.layers } else { 0..0 };
        for l in std::iter::once(None).chain(range.map(Some)) {
            let v = match l {
                None => make_view(0, desc.layers, ty),
                Some(l) => make_view(l, 1, vk::ImageViewType::TYPE_2D),
            };
            match v {
                Ok(v) => views.push(v),
                Err(e) => {
                    cleanup(&self.core, &views, allocation);
                    return Err(e.into());
                }
            }
        }
        let view = views[0];
        let layer_views = views[1..].to_vec();
        self.bytes += req.size;
        self.images.push(PoolImage {
            name: name.into(),
            desc,
            image,
            view,
            layer_views,
            bytes: req.size,
            host,
            allocation: Some(allocation),
        });
        Ok(ImageId(self.images.len() - 1))
    }

    /// A colour target of `T` texels, `width` x `height`, with `extra` usage beside the
    /// attachment, sampling and copy-out every target has.
    pub fn create_target<T: Texel>(
        &mut self,
        name: &str,
        width: u32,
        height: u32,
        extra: vk::ImageUsageFlags,
    ) -> Result<Target<T>, PoolError> {
        let desc = ImageDesc::target_of::<T>(width, height);
        let id = self.create_image(name, ImageDesc { usage: desc.usage | extra, ..desc })?;
        Ok(Target { id, _texel: std::marker::PhantomData })
    }

    /// A colour target of `T` texels that the host reads in place: linear tiling in mapped,
    /// host-visible memory, rows packed (`PoolImage::mapped`), usable as a colour attachment
    /// (blended too), sampled and copied like any target. `PoolError::Unsupported` (nothing created) where the
    /// device cannot render to such an image; the caller falls back to copying.
    pub fn create_host_target<T: Texel>(
        &mut self,
        name: &str,
        width: u32,
        height: u32,
    ) -> Result<Target<T>, PoolError> {
        let desc = Self::host_target_desc::<T>(width, height);
        if let Err(reason) = self.host_target_support(&desc) {
            return Err(PoolError::Unsupported { name: name.into(), reason });
        }
        // Host-visible memory (`GpuToCpu`) is always mapped by gpu-allocator.
        let id = self.create_image(name, desc)?;
        Ok(Target { id, _texel: std::marker::PhantomData })
    }

    /// What `create_host_target` makes.
    pub fn host_target_desc<T: Texel>(width: u32, height: u32) -> ImageDesc {
        ImageDesc { host_visible: true, ..ImageDesc::target_of::<T>(width, height) }
    }

    /// Whether the device can make `desc` as a linear, host-visible colour target (Err: why
    /// not, in words). Packed rows are checked only when the image is made.
    pub fn host_target_support(&self, desc: &ImageDesc) -> Result<(), String> {
        let (instance, pd) = (&self.core.instance, self.core.physical_device);
        // SAFETY: a query of the live physical device this pool's device was made from.
        let props = unsafe { instance.get_physical_device_format_properties(pd, desc.format) };
        // Blending too: passes add into targets (the camera view's bounce light).
        let need = vk::FormatFeatureFlags::COLOR_ATTACHMENT
            | vk::FormatFeatureFlags::COLOR_ATTACHMENT_BLEND
            | vk::FormatFeatureFlags::SAMPLED_IMAGE
            | vk::FormatFeatureFlags::TRANSFER_SRC;
        if !props.linear_tiling_features.contains(need) {
            return Err(format!(
                "the device cannot render to, blend into, sample and copy linear {:?} images (linear features {:?})",
                desc.format, props.linear_tiling_features
            ));
        }
        // SAFETY: as above; every argument is a valid enum value or flag set.
        let limits = unsafe {
            instance.get_physical_device_image_format_properties(
                pd,
                desc.format,
                vk::ImageType::TYPE_2D,
                vk::ImageTiling::LINEAR,
                desc.usage,
                vk::ImageCreateFlags::empty(),
            )
        };
        match limits {
            Ok(l) if l.max_extent.width >= desc.width && l.max_extent.height >= desc.height => Ok(()),
            Ok(l) => Err(format!(
                "linear {:?} images are at most {}x{} on this device",
                desc.format, l.max_extent.width, l.max_extent.height
            )),
            Err(e) => Err(format!("linear {:?} images with usage {:?}: {e}", desc.format, desc.usage)),
        }
    }

    /// A readback staging buffer for `texels` texels of `T`.
    pub fn create_staging<T: Texel>(&mut self, name: &str, texels: usize) -> Result<Staging<T>, PoolError> {
        let bytes = texels as u64 * T::BYTES;
        let id = self.create_buffer(name, bytes, vk::BufferUsageFlags::TRANSFER_DST, MemoryLocation::GpuToCpu)?;
        Ok(Staging { id, texels, _texel: std::marker::PhantomData })
    }

    /// The image behind a typed target.
    pub fn target<T>(&self, t: Target<T>) -> &PoolImage {
        self.image(t.id)
    }

    /// A staging buffer's texels, read in place from mapped memory. Valid once the submission
    /// that copied into it has completed (its timeline value was reached).
    pub fn texels<T: Texel>(&self, s: Staging<T>) -> &[T] {
        let bytes = &self.buffer(s.id).mapped()[..s.texels * T::BYTES as usize];
        // gpu-allocator maps whole memory blocks and places allocations at offsets aligned to
        // the buffer's requirements; should a mapping ever be less aligned than `T` (4 bytes),
        // bytemuck panics here rather than misread.
        bytemuck::cast_slice(bytes)
    }

    /// A host-visible buffer: `GpuToCpu` for readback staging, `CpuToGpu` for uploads/uniforms.
    pub fn create_buffer(
        &mut self,
        name: &str,
        size: u64,
        usage: vk::BufferUsageFlags,
        location: MemoryLocation,
    ) -> Result<BufferId, PoolError> {
        let desc = BufferDesc::new(size, usage, location);
        if let Some(mut buf) = self.transients.as_ref().and_then(|t| t.take_buffer(&desc)) {
            let bytes = buf.allocation.as_ref().map_or(0, |a| a.size());
            if let Err(e) = self.check(name, bytes, Sizing::Staging) {
                self.transients.as_ref().expect("taken from it").give_buffer(desc, buf);
                return Err(e);
            }
            buf.name = name.into();
            self.bytes += bytes;
            self.buffers.push(buf);
            return Ok(BufferId(self.buffers.len() - 1));
        }
        let d = &self.core.device;
        let info =
            vk::BufferCreateInfo::default().size(size.max(4)).usage(usage).sharing_mode(vk::SharingMode::EXCLUSIVE);
        // SAFETY: `info` is a complete buffer description living until the call returns.
        let buffer = unsafe { d.create_buffer(&info, None)? };
        // SAFETY: `buffer` was just created on this device.
        let req = unsafe { d.get_buffer_memory_requirements(buffer) };
        if let Err(e) = self.check(name, req.size, Sizing::Staging) {
            // SAFETY: the buffer was never bound or used.
            unsafe { d.destroy_buffer(buffer, None) };
            return Err(e);
        }
        self.core.count_allocation();
        let allocation = match self.core.allocator().allocate(&AllocationCreateDesc {
            name,
            requirements: req,
            location,
            linear: true,
            allocation_scheme: AllocationScheme::GpuAllocatorManaged,
        }) {
            Ok(a) => a,
            Err(e) => {
                // SAFETY: the buffer was never bound or used.
                unsafe { d.destroy_buffer(buffer, None) };
                return Err(e.into());
            }
        };
        // SAFETY: the allocation was made for this buffer's requirements and is bound once.
        if let Err(e) = unsafe { d.bind_buffer_memory(buffer, allocation.memory(), allocation.offset()) } {
            // SAFETY: the bind failed; the buffer was never used.
            unsafe { d.destroy_buffer(buffer, None) };
            let _ = self.core.allocator().free(allocation);
            return Err(e.into());
        }
        self.bytes += req.size;
        self.buffers.push(PoolBuffer { name: name.into(), buffer, size, desc, allocation: Some(allocation) });
        Ok(BufferId(self.buffers.len() - 1))
    }

    /// Frees a buffer before the pool is frozen (used only for one-off upload staging during
    /// set-up, once the upload's submission has completed). Its slot stays, empty, so ids
    /// remain valid.
    pub fn release_buffer(&mut self, id: BufferId) {
        assert!(!self.frozen, "release_buffer after the pool froze: buffers live as long as the pool");
        let b = &mut self.buffers[id.0];
        if let Some(a) = b.allocation.take() {
            self.bytes -= a.size();
            let (buffer, desc) = (std::mem::replace(&mut b.buffer, vk::Buffer::null()), b.desc);
            let released = PoolBuffer { name: b.name.clone(), buffer, size: b.size, desc, allocation: Some(a) };
            // Release happens before the pool freezes, after the set-up submission that read
            // this upload buffer has completed (`GpuScene::upload` waits for it).
            match &self.transients {
                Some(t) => t.give_buffer(desc, released),
                None => released.destroy(&self.core),
            }
        }
    }

    pub fn image(&self, id: ImageId) -> &PoolImage {
        &self.images[id.0]
    }
    pub fn buffer(&self, id: BufferId) -> &PoolBuffer {
        &self.buffers[id.0]
    }
    pub fn buffer_mut(&mut self, id: BufferId) -> &mut PoolBuffer {
        &mut self.buffers[id.0]
    }
    pub fn images(&self) -> impl Iterator<Item = &PoolImage> {
        self.images.iter()
    }
}

impl Drop for ImagePool {
    fn drop(&mut self) {
        // Every ring that used these objects waited for its last submission before the pool
        // drops (module doc): they go back to the transient pool, or are destroyed, in reverse
        // creation order.
        for img in self.images.drain(..).rev() {
            match &self.transients {
                Some(t) => t.give_image(img),
                None => img.destroy(&self.core),
            }
        }
        for buf in self.buffers.drain(..).rev() {
            match &self.transients {
                // Released buffers (no memory) were destroyed then.
                Some(t) if buf.allocation.is_some() => t.give_buffer(buf.desc, buf),
                _ => buf.destroy(&self.core),
            }
        }
    }
}
