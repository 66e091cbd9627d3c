//! What the pool makes and hands out: image and buffer descriptions (`ImageDesc`, `BufferDesc`:
//! the transient pool's keys), the images and buffers with their memory (`PoolImage`, `PoolBuffer`), and
//! the typed handles (`Target<T>`, `Staging<T>`).

use crate::formats::Texel;
use crate::vk::VulkanCore;
use ash::vk;
use gpu_allocator::vulkan::Allocation;
use gpu_allocator::MemoryLocation;

/// Describes an image the pool should create (and keys the transient pool: equal descriptions
/// make interchangeable images).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct ImageDesc {
    pub width: u32,
    pub height: u32,
    pub layers: u32,
    pub format: vk::Format,
    pub usage: vk::ImageUsageFlags,
    /// A layered image: its main view is 2D_ARRAY even with one layer (shaders declare an
    /// array), and it gets one single-layer view per layer (the one-pass-per-layer path).
    pub per_layer_views: bool,
    /// Linear tiling in host-visible memory, texels in rows the host reads in place
    /// (`ImagePool::create_host_target`; zero-copy capture). Otherwise optimal tiling in
    /// device memory.
    pub host_visible: bool,
}

impl ImageDesc {
    pub fn target(width: u32, height: u32, format: vk::Format) -> Self {
        ImageDesc {
            width,
            height,
            layers: 1,
            format,
            usage: vk::ImageUsageFlags::COLOR_ATTACHMENT
                | vk::ImageUsageFlags::SAMPLED
                | vk::ImageUsageFlags::TRANSFER_SRC,
            per_layer_views: false,
            host_visible: false,
        }
    }
    pub fn depth(width: u32, height: u32, layers: u32) -> Self {
        ImageDesc {
            width,
            height,
            layers,
            format: crate::formats::DEPTH,
            usage: vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT | vk::ImageUsageFlags::SAMPLED,
            per_layer_views: false,
            host_visible: false,
        }
    }
    /// A colour target of texel `T`, sampled and copyable.
    pub fn target_of<T: Texel>(width: u32, height: u32) -> Self {
        Self::target(width, height, T::FORMAT)
    }
    pub fn is_depth(&self) -> bool {
        self.format == crate::formats::DEPTH
    }
}

pub struct PoolImage {
    pub name: String,
    pub desc: ImageDesc,
    pub image: vk::Image,
    /// 2D view for one layer images, 2D_ARRAY view for layered ones.
    pub view: vk::ImageView,
    pub layer_views: Vec<vk::ImageView>,
    pub bytes: u64,
    /// Where a host-visible image's texels lie in its mapped memory (`ImageDesc::host_visible`).
    pub host: Option<vk::SubresourceLayout>,
    pub(super) allocation: Option<Allocation>,
}

impl PoolImage {
    /// Destroys the views, the image and its memory (nothing may use them any more).
    pub(crate) fn destroy(self, core: &VulkanCore) {
        let d = &core.device;
        // SAFETY: the caller gives up the last use (its owner waited for every submission that
        // used the image); each view and the image are destroyed once, views first.
        unsafe {
            for v in self.layer_views {
                d.destroy_image_view(v, None);
            }
            d.destroy_image_view(self.view, None);
            d.destroy_image(self.image, None);
        }
        if let Some(a) = self.allocation {
            let _ = core.allocator().free(a);
        }
    }

    /// A host-visible image's texels as mapped bytes, rows `host.row_pitch` apart (None for
    /// images in device memory). Valid to read once the submission that wrote it completed
    /// and made its writes visible to the host.
    pub fn mapped(&self) -> Option<&[u8]> {
        let layout = self.host?;
        let s = self.allocation.as_ref()?.mapped_slice()?;
        s.get(layout.offset as usize..(layout.offset + layout.size) as usize)
    }
}

/// What a buffer is made with: size, usage, memory.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(crate) struct BufferDesc {
    pub size: u64,
    pub usage: vk::BufferUsageFlags,
    /// `MemoryLocation` as a number (it has no `Hash`).
    pub location: u8,
}

impl BufferDesc {
    pub fn new(size: u64, usage: vk::BufferUsageFlags, location: MemoryLocation) -> BufferDesc {
        let location = match location {
            MemoryLocation::Unknown => 0,
            MemoryLocation::GpuOnly => 1,
            MemoryLocation::CpuToGpu => 2,
            MemoryLocation::GpuToCpu => 3,
        };
        BufferDesc { size, usage, location }
    }
}

pub struct PoolBuffer {
    pub name: String,
    pub buffer: vk::Buffer,
    pub size: u64,
    /// What it was made with (the transient pool's key).
    pub(super) desc: BufferDesc,
    pub(super) allocation: Option<Allocation>,
}

impl PoolBuffer {
    /// Destroys the buffer and its memory (nothing may use them any more); a released buffer
    /// (no memory) was destroyed then.
    pub(crate) fn destroy(self, core: &VulkanCore) {
        if let Some(a) = self.allocation {
            // SAFETY: as `PoolImage::destroy`: its owner waited for every use.
            unsafe { core.device.destroy_buffer(self.buffer, None) };
            let _ = core.allocator().free(a);
        }
    }

    /// Host-visible contents. All pool buffers are host-visible (CpuToGpu/GpuToCpu).
    pub fn mapped(&self) -> &[u8] {
        let s = self.allocation.as_ref().and_then(|a| a.mapped_slice()).expect("pool buffers are mapped");
        &s[..self.size as usize]
    }
    pub fn mapped_mut(&mut self) -> &mut [u8] {
        let size = self.size as usize;
        let s = self.allocation.as_mut().and_then(|a| a.mapped_slice_mut()).expect("pool buffers are mapped");
        &mut s[..size]
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct ImageId(pub usize);
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct BufferId(pub usize);

/// A colour target holding texels of type `T` (its format is `T::FORMAT`): made only by
/// `ImagePool::create_target`, so the type always matches the image.
#[derive(Debug, PartialEq, Eq, Hash)]
pub struct Target<T> {
    pub(super) id: ImageId,
    pub(super) _texel: std::marker::PhantomData<fn() -> T>,
}

impl<T> Target<T> {
    pub fn id(&self) -> ImageId {
        self.id
    }
}

impl<T> Clone for Target<T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T> Copy for Target<T> {}

/// A host-visible staging buffer of `texels()` texels of type `T` (`ImagePool::texels` reads
/// it): made only by `ImagePool::create_staging`, so its size always matches.
#[derive(Debug, PartialEq, Eq, Hash)]
pub struct Staging<T> {
    pub(super) id: BufferId,
    pub(super) texels: usize,
    pub(super) _texel: std::marker::PhantomData<fn() -> T>,
}

impl<T: Texel> Staging<T> {
    /// The same buffer read as texels of `U`, a type of the same format (the loop's frame
    /// readback takes any RGBA32F target of the frame's size).
    pub fn of_same_format<U: Texel>(self) -> Staging<U> {
        assert_eq!(T::FORMAT, U::FORMAT, "a staging buffer keeps its format");
        Staging { id: self.id, texels: self.texels, _texel: std::marker::PhantomData }
    }
}

impl<T> Staging<T> {
    pub fn id(&self) -> BufferId {
        self.id
    }
    pub fn texels(&self) -> usize {
        self.texels
    }
}

impl<T> Clone for Staging<T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T> Copy for Staging<T> {}
