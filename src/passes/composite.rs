//! Real-time composite pass (`composite.frag`): the camera view with the inserted object shaded
//! by the newest light estimate and the scene's pixels scaled by the after/before irradiance
//! ratio, into the frame image.
//!
//! Owns its sampler, descriptor set, pipeline layout and pipeline; `Drop` destroys the pipeline,
//! its layout, the set (pool, layout), the sampler, then the shader modules.

use super::{graphics_pipeline, pipeline_layout, shader_module, Binding, PipelineDesc, SingleSet};
use crate::pool::PoolImage;
use crate::vk::VulkanCore;
use ash::vk;
use std::sync::Arc;

pub const FRAME_FORMAT: vk::Format = vk::Format::R32G32B32A32_SFLOAT;

/// Push constants of `composite.frag`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
pub struct CompositePush {
    /// Estimated La (rgb); w = 1 when an estimate exists (else the camera view passes through).
    pub la: [f32; 4],
    pub ld: [f32; 4],
    /// Unit vector to the sun; w: E_before below this counts as zero (additive rule).
    pub sun_dir: [f32; 4],
}

pub struct CompositeInputs<'a> {
    pub radiance: &'a PoolImage,
    pub after_albedo: &'a PoolImage,
    pub after_normal: &'a PoolImage,
    /// Insertion visibilities with the cached c (z: before, w: after).
    pub sky_vis: &'a PoolImage,
    /// This frame's sun visibilities (x: before, y: after).
    pub sun_vis: &'a PoolImage,
}

pub struct CompositePass {
    core: Arc<VulkanCore>,
    pipeline: vk::Pipeline,
    layout: vk::PipelineLayout,
    set: SingleSet,
    nearest: vk::Sampler,
    compare: vk::Sampler,
    modules: [vk::ShaderModule; 2],
}

impl CompositePass {
    pub fn new(core: Arc<VulkanCore>, inp: &CompositeInputs<'_>) -> Result<Self, vk::Result> {
        let (nearest, compare) = super::gbuffer_and_shadow_samplers(&core)?;
        let frag = vk::ShaderStageFlags::FRAGMENT;
        let set = SingleSet::new(
            &core,
            frag,
            &[
                Binding::Image(inp.radiance),
                Binding::Image(inp.after_albedo),
                Binding::Image(inp.after_normal),
                Binding::Image(inp.sky_vis),
                Binding::Image(inp.sun_vis),
                Binding::Sampler(nearest),
            ],
        )?;
        let layout = pipeline_layout(&core, set.layout, frag, std::mem::size_of::<CompositePush>())?;
        let vs = shader_module(&core, crate::shaders::FULLSCREEN_VERT.1)?;
        let fs = shader_module(&core, crate::shaders::COMPOSITE_FRAG.1)?;
        let pipeline = graphics_pipeline(
            &core,
            &PipelineDesc {
                vert: vs,
                frag: Some(fs),
                layout,
                colour_formats: &[FRAME_FORMAT],
                depth_format: None,
                vertex_stride: 0,
                attributes: &[],
                additive: false,
            },
        )?;
        Ok(CompositePass { core, pipeline, layout, set, nearest, compare, modules: [vs, fs] })
    }

    pub fn record(&self, cb: vk::CommandBuffer, frame: &PoolImage, p: &CompositePush) {
        super::record_fullscreen(&self.core, cb, self.pipeline, self.layout, self.set.set, &[frame], true, p);
    }
}

impl Drop for CompositePass {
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
            for m in self.modules {
                d.destroy_shader_module(m, None);
            }
        }
    }
}
