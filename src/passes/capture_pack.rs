//! Real-time capture pass (`capture_pack.comp`): a compute shader writes exactly what the
//! estimator needs, two vec4s per pixel, straight into a mapped staging slot, so capture costs
//! one pass over the image and no copy (on lavapipe an image copy is a CPU memcpy competing
//! with the rasterizer; see shared/lavapipe.md).
//!
//! Owns its sampler, descriptor set, pipeline layout and pipeline; `Drop` destroys the pipeline,
//! its layout, the set (pool, layout), the sampler, then the shader module.

use super::{pipeline_layout, shader_module, Binding, SingleSet};
use crate::pool::PoolImage;
use crate::vk::VulkanCore;
use ash::vk;
use std::sync::Arc;

/// Bytes per pixel of a packed capture: (rho, c), (L, s max(0, n.l)) as f32.
pub const PACKED_BYTES_PER_PIXEL: u64 = 32;

#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
pub struct PackPush {
    pub sun_dir: [f32; 4],
    /// x: width, y: height, z: first vec4 of the slot in the buffer.
    pub size: [u32; 4],
}

pub struct PackInputs<'a> {
    pub albedo: &'a PoolImage,
    pub normal: &'a PoolImage,
    pub sun_shadow: &'a PoolImage,
    pub sky_visibility: &'a PoolImage,
    pub radiance: &'a PoolImage,
    /// The staging buffer holding every slot.
    pub packed: vk::Buffer,
}

pub struct CapturePackPass {
    core: Arc<VulkanCore>,
    pipeline: vk::Pipeline,
    layout: vk::PipelineLayout,
    set: SingleSet,
    nearest: vk::Sampler,
    compare: vk::Sampler,
    module: vk::ShaderModule,
}

impl CapturePackPass {
    pub fn new(core: Arc<VulkanCore>, inp: &PackInputs<'_>) -> Result<Self, vk::Result> {
        let (nearest, compare) = super::gbuffer_and_shadow_samplers(&core)?;
        let stage = vk::ShaderStageFlags::COMPUTE;
        let set = SingleSet::new(
            &core,
            stage,
            &[
                Binding::Image(inp.albedo),
                Binding::Image(inp.normal),
                Binding::Image(inp.sun_shadow),
                Binding::Image(inp.sky_visibility),
                Binding::Image(inp.radiance),
                Binding::Sampler(nearest),
                Binding::Storage(inp.packed),
            ],
        )?;
        let layout = pipeline_layout(&core, set.layout, stage, std::mem::size_of::<PackPush>())?;
        let module = shader_module(&core, crate::shaders::CAPTURE_PACK_COMP.1)?;
        let info = vk::ComputePipelineCreateInfo::default()
            .stage(vk::PipelineShaderStageCreateInfo::default().stage(stage).module(module).name(c"main"))
            .layout(layout);
        let pipeline = unsafe { core.device.create_compute_pipelines(vk::PipelineCache::null(), &[info], None) }
            .map_err(|(_, e)| e)?[0];
        Ok(CapturePackPass { core, pipeline, layout, set, nearest, compare, module })
    }

    /// Packs a `w` x `h` capture into the slot starting at byte `offset` of the staging buffer.
    pub fn record(&self, cb: vk::CommandBuffer, w: u32, h: u32, offset: u64, sun_dir: [f32; 3]) {
        let d = &self.core.device;
        let push = PackPush {
            sun_dir: [sun_dir[0], sun_dir[1], sun_dir[2], 0.0],
            size: [w, h, (offset / 16) as u32, 0],
        };
        unsafe {
            d.cmd_bind_pipeline(cb, vk::PipelineBindPoint::COMPUTE, self.pipeline);
            d.cmd_bind_descriptor_sets(cb, vk::PipelineBindPoint::COMPUTE, self.layout, 0, &[self.set.set], &[]);
        }
        super::push(&self.core, cb, self.layout, vk::ShaderStageFlags::COMPUTE, &push);
        unsafe { d.cmd_dispatch(cb, w.div_ceil(8), h.div_ceil(8), 1) };
    }
}

impl Drop for CapturePackPass {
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
