//! Real-time capture, static half (`capture_surface.comp`): albedo, sky visibility `c` and the
//! normal of the digital view, packed once per loop into a mapped buffer (they do not change
//! while scene and camera are static). The per-frame half (radiance, sun shadow) is an
//! image-to-buffer copy, which on lavapipe is a memcpy and far cheaper than a compute pass that
//! samples five images every frame (shared/lavapipe.md).
//!
//! Owns its Vulkan objects through `PassObjects` (pipeline, layout, set, sampler, module, dropped
//! in that order).

use super::{Binding, PassObjects, SamplerKind};
use crate::pool::PoolImage;
use crate::vk::VulkanCore;
use ash::vk;
use std::sync::Arc;

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct SurfacePush {
    /// x: width, y: height.
    pub size: [u32; 4],
}

pub struct SurfaceInputs<'a> {
    pub albedo: &'a PoolImage,
    pub normal: &'a PoolImage,
    pub sky_visibility: &'a PoolImage,
    /// The buffer the surface is written to (from offset 0).
    pub surface: vk::Buffer,
}

pub struct CaptureSurfacePass {
    objects: PassObjects,
}

impl CaptureSurfacePass {
    pub fn new(core: Arc<VulkanCore>, inp: &SurfaceInputs<'_>) -> Result<Self, vk::Result> {
        let mut o = PassObjects::new(core);
        let nearest = o.sampler(SamplerKind::Nearest)?;
        // The layout of capture_surface.comp.
        let set = vec![
            Binding::Image(inp.albedo),
            Binding::Image(inp.normal),
            Binding::Image(inp.sky_visibility),
            Binding::Storage(inp.surface),
            Binding::Sampler(nearest),
        ];
        let (img, buf, smp) =
            (vk::DescriptorType::SAMPLED_IMAGE, vk::DescriptorType::STORAGE_BUFFER, vk::DescriptorType::SAMPLER);
        let stage = vk::ShaderStageFlags::COMPUTE;
        o.sets(stage, &[img, img, img, buf, smp], &[set])?;
        o.layout(stage, std::mem::size_of::<SurfacePush>())?;
        let module = o.module(crate::shaders::CAPTURE_SURFACE_COMP.1)?;
        o.compute_pipeline(module)?;
        Ok(CaptureSurfacePass { objects: o })
    }

    /// Packs the `w` x `h` surface.
    /// What the pass's shader reads (the digital view's albedo, `c` and normals; the surface
    /// buffer it writes is bound too, and its caller declares the write), for `sync::Tracker`.
    pub fn reads(&self) -> &[(crate::passes::sync::Resource, crate::passes::sync::Use)] {
        self.objects.reads(0)
    }

    pub fn record(&self, cb: vk::CommandBuffer, w: u32, h: u32) {
        let o = &self.objects;
        let d = &o.core().device;
        let push = SurfacePush { size: [w, h, 0, 0] };
        // SAFETY: `cb` is recording outside any rendering pass; the pipeline and set were made
        // with this pass's layout.
        unsafe {
            d.cmd_bind_pipeline(cb, vk::PipelineBindPoint::COMPUTE, o.pipelines[0]);
            d.cmd_bind_descriptor_sets(cb, vk::PipelineBindPoint::COMPUTE, o.layout, 0, &o.sets, &[]);
        }
        super::push(o.core(), cb, o.layout, vk::ShaderStageFlags::COMPUTE, &push);
        // SAFETY: `cb` is recording outside a pass, with this pass's compute pipeline, set and push
        // constants bound.
        unsafe { o.core().cmd_dispatch(cb, w.div_ceil(8), h.div_ceil(8), 1) };
    }
}
