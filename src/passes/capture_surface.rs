//! Real-time capture, static half (`capture_surface.comp`): albedo, sky visibility `c` and the
//! normal of the digital view, packed once per loop into a mapped buffer (they do not change
//! while scene and camera are static). The per-frame half (radiance, sun shadow) is an
//! image-to-buffer copy, which on lavapipe is a memcpy and far cheaper than a compute pass that
//! samples five images every frame (shared/lavapipe.md).
//!
//! Owns its samplers, descriptor set, pipeline layout and pipeline; `Drop` destroys the pipeline,
//! its layout, the set (pool, layout), the samplers, then the shader module.

use super::{pipeline_layout, shader_module, Binding, SingleSet};
use crate::pool::PoolImage;
use crate::vk::VulkanCore;
use ash::vk;
use std::sync::Arc;

/// Bytes per pixel of the static surface: (rho, c), (n, 0) as f32.
pub const SURFACE_BYTES_PER_PIXEL: u64 = 32;

#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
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
    core: Arc<VulkanCore>,
    pipeline: vk::Pipeline,
    layout: vk::PipelineLayout,
    set: SingleSet,
    nearest: vk::Sampler,
    compare: vk::Sampler,
    module: vk::ShaderModule,
}

impl CaptureSurfacePass {
    pub fn new(core: Arc<VulkanCore>, inp: &SurfaceInputs<'_>) -> Result<Self, vk::Result> {
        let (nearest, compare) = super::gbuffer_and_shadow_samplers(&core)?;
        let stage = vk::ShaderStageFlags::COMPUTE;
        let set = SingleSet::new(
            &core,
            stage,
            &[
                Binding::Image(inp.albedo),
                Binding::Image(inp.normal),
                Binding::Image(inp.sky_visibility),
                Binding::Sampler(nearest),
                Binding::Storage(inp.surface),
            ],
        )?;
        let layout = pipeline_layout(&core, set.layout, stage, std::mem::size_of::<SurfacePush>())?;
        let module = shader_module(&core, crate::shaders::CAPTURE_SURFACE_COMP.1)?;
        let info = vk::ComputePipelineCreateInfo::default()
            .stage(vk::PipelineShaderStageCreateInfo::default().stage(stage).module(module).name(c"main"))
            .layout(layout);
        let pipeline = unsafe { core.device.create_compute_pipelines(vk::PipelineCache::null(), &[info], None) }
            .map_err(|(_, e)| e)?[0];
        Ok(CaptureSurfacePass { core, pipeline, layout, set, nearest, compare, module })
    }

    /// Packs the `w` x `h` surface.
    pub fn record(&self, cb: vk::CommandBuffer, w: u32, h: u32) {
        let d = &self.core.device;
        let push = SurfacePush { size: [w, h, 0, 0] };
        unsafe {
            d.cmd_bind_pipeline(cb, vk::PipelineBindPoint::COMPUTE, self.pipeline);
            d.cmd_bind_descriptor_sets(cb, vk::PipelineBindPoint::COMPUTE, self.layout, 0, &[self.set.set], &[]);
        }
        super::push(&self.core, cb, self.layout, vk::ShaderStageFlags::COMPUTE, &push);
        unsafe { d.cmd_dispatch(cb, w.div_ceil(8), h.div_ceil(8), 1) };
    }
}

impl Drop for CaptureSurfacePass {
    fn drop(&mut self) {
        let d = &self.core.device;
        unsafe {
            d.destroy_pipeline(self.pipeline, None);
            d.destroy_pipeline_layout(self.layout, None);
        }
        self.set.destroy(&self.core);
        unsafe {
            d.destroy_sampler(self.nearest, None);
            d.destroy_sampler(self.compare, None);
            d.destroy_shader_module(self.module, None);
        }
    }
}
