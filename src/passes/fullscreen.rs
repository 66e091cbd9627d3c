//! Fullscreen passes over the digital view's G-buffer:
//! - sun shadow: `s` per pixel from the sun's depth map;
//! - sky visibility: one batch of hemisphere lights added into `c` (additive blending);
//! - camera view: the synthetic camera radiance from reference-fidelity `s` and `c`.
//!
//! One descriptor-set layout serves all three; there is one set per fidelity (the digital view's
//! `s`/`c` and the camera view's reference `s`/`c`).

use super::{graphics_pipeline, shader_module, PipelineDesc};
use crate::formats::{Radiance, Texel, Visibility};
use crate::pool::PoolImage;
use crate::vk::VulkanCore;
use ash::vk;
use std::sync::Arc;

/// Push constants of the fullscreen passes (layout of `common_fullscreen.glsl`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct FullscreenPush {
    pub centre_extent: [f32; 4],
    /// x: uv scale (rendered res / map res), y: normal offset (world units), z: depth bias.
    pub shadow: [f32; 4],
    /// x: first light index, y: lights in this batch.
    pub batch: [u32; 4],
    /// x: sky weight per light (2/N).
    pub weight: [f32; 4],
    pub la: [f32; 4],
    pub ld: [f32; 4],
    pub sun_dir: [f32; 4],
}

/// The images one descriptor set binds.
pub struct FullscreenInputs<'a> {
    pub albedo: &'a PoolImage,
    pub normal: &'a PoolImage,
    pub position: &'a PoolImage,
    pub sun_map: &'a PoolImage,
    pub hemisphere_maps: &'a PoolImage,
    pub lights: vk::Buffer,
    pub sun_shadow: &'a PoolImage,
    pub sky_visibility: &'a PoolImage,
}

pub struct FullscreenPasses {
    core: Arc<VulkanCore>,
    nearest: vk::Sampler,
    compare: vk::Sampler,
    set_layout: vk::DescriptorSetLayout,
    descriptor_pool: vk::DescriptorPool,
    sets: Vec<vk::DescriptorSet>,
    layout: vk::PipelineLayout,
    sun_shadow: vk::Pipeline,
    sky_visibility: vk::Pipeline,
    camera_view: vk::Pipeline,
    modules: [vk::ShaderModule; 4],
}

impl FullscreenPasses {
    /// One descriptor set per entry of `inputs` (index = fidelity slot).
    pub fn new(core: Arc<VulkanCore>, inputs: &[FullscreenInputs<'_>]) -> Result<Self, vk::Result> {
        let d = &core.device;
        let (nearest, compare) = super::gbuffer_and_shadow_samplers(&core)?;
        let frag = vk::ShaderStageFlags::FRAGMENT;
        let b = |i: u32, ty: vk::DescriptorType| {
            vk::DescriptorSetLayoutBinding::default()
                .binding(i)
                .descriptor_type(ty)
                .descriptor_count(1)
                .stage_flags(frag)
        };
        let img_ty = vk::DescriptorType::SAMPLED_IMAGE;
        let smp = vk::DescriptorType::SAMPLER;
        let bindings = [
            b(0, img_ty),
            b(1, img_ty),
            b(2, img_ty),
            b(3, img_ty),
            b(4, img_ty),
            b(5, vk::DescriptorType::STORAGE_BUFFER),
            b(6, img_ty),
            b(7, img_ty),
            b(8, smp),
            b(9, smp),
        ];
        let set_layout = unsafe {
            d.create_descriptor_set_layout(&vk::DescriptorSetLayoutCreateInfo::default().bindings(&bindings), None)?
        };
        let n = inputs.len() as u32;
        let sizes = [
            vk::DescriptorPoolSize { ty: img_ty, descriptor_count: 7 * n },
            vk::DescriptorPoolSize { ty: smp, descriptor_count: 2 * n },
            vk::DescriptorPoolSize { ty: vk::DescriptorType::STORAGE_BUFFER, descriptor_count: n },
        ];
        let descriptor_pool = unsafe {
            d.create_descriptor_pool(&vk::DescriptorPoolCreateInfo::default().max_sets(n).pool_sizes(&sizes), None)?
        };
        let layouts = vec![set_layout; inputs.len()];
        let sets = unsafe {
            d.allocate_descriptor_sets(
                &vk::DescriptorSetAllocateInfo::default().descriptor_pool(descriptor_pool).set_layouts(&layouts),
            )?
        };
        for (set, inp) in sets.iter().zip(inputs) {
            let img = |view: vk::ImageView| {
                [vk::DescriptorImageInfo {
                    sampler: vk::Sampler::null(),
                    image_view: view,
                    image_layout: vk::ImageLayout::GENERAL,
                }]
            };
            let infos = [
                (0u32, img(inp.albedo.view)),
                (1, img(inp.normal.view)),
                (2, img(inp.position.view)),
                (3, img(inp.sun_map.view)),
                (4, img(inp.hemisphere_maps.view)),
                (6, img(inp.sun_shadow.view)),
                (7, img(inp.sky_visibility.view)),
            ];
            let samplers = [
                (8u32, [vk::DescriptorImageInfo { sampler: nearest, ..Default::default() }]),
                (9, [vk::DescriptorImageInfo { sampler: compare, ..Default::default() }]),
            ];
            let buf = [vk::DescriptorBufferInfo { buffer: inp.lights, offset: 0, range: vk::WHOLE_SIZE }];
            let mut writes: Vec<vk::WriteDescriptorSet> = infos
                .iter()
                .map(|(binding, info)| {
                    vk::WriteDescriptorSet::default()
                        .dst_set(*set)
                        .dst_binding(*binding)
                        .descriptor_type(img_ty)
                        .image_info(info)
                })
                .collect();
            for (binding, info) in &samplers {
                writes.push(
                    vk::WriteDescriptorSet::default()
                        .dst_set(*set)
                        .dst_binding(*binding)
                        .descriptor_type(smp)
                        .image_info(info),
                );
            }
            writes.push(
                vk::WriteDescriptorSet::default()
                    .dst_set(*set)
                    .dst_binding(5)
                    .descriptor_type(vk::DescriptorType::STORAGE_BUFFER)
                    .buffer_info(&buf),
            );
            unsafe { d.update_descriptor_sets(&writes, &[]) };
        }
        let ranges = [vk::PushConstantRange {
            stage_flags: frag,
            offset: 0,
            size: std::mem::size_of::<FullscreenPush>() as u32,
        }];
        let sl = [set_layout];
        let layout = unsafe {
            d.create_pipeline_layout(
                &vk::PipelineLayoutCreateInfo::default().set_layouts(&sl).push_constant_ranges(&ranges),
                None,
            )?
        };
        let vs = shader_module(&core, crate::shaders::FULLSCREEN_VERT.1)?;
        let sun_fs = shader_module(&core, crate::shaders::SUN_SHADOW_FRAG.1)?;
        let sky_fs = shader_module(&core, crate::shaders::SKY_VISIBILITY_FRAG.1)?;
        let cam_fs = shader_module(&core, crate::shaders::CAMERA_VIEW_FRAG.1)?;
        let make = |fs, format, additive| {
            graphics_pipeline(
                &core,
                &PipelineDesc {
                    vert: vs,
                    frag: Some(fs),
                    layout,
                    colour_formats: &[format],
                    depth_format: None,
                    vertex_stride: 0,
                    attributes: &[],
                    additive,
                },
            )
        };
        let sun_shadow = make(sun_fs, <Visibility as Texel>::FORMAT, false)?;
        let sky_visibility = make(sky_fs, <Visibility as Texel>::FORMAT, true)?;
        let camera_view = make(cam_fs, <Radiance as Texel>::FORMAT, false)?;
        Ok(FullscreenPasses {
            core: core.clone(),
            nearest,
            compare,
            set_layout,
            descriptor_pool,
            sets,
            layout,
            sun_shadow,
            sky_visibility,
            camera_view,
            modules: [vs, sun_fs, sky_fs, cam_fs],
        })
    }

    fn run(
        &self,
        cb: vk::CommandBuffer,
        pipeline: vk::Pipeline,
        slot: usize,
        target: &PoolImage,
        clear: bool,
        p: &FullscreenPush,
    ) {
        super::record_fullscreen(&self.core, cb, pipeline, self.layout, self.sets[slot], &[target], clear, p);
    }

    pub fn record_sun_shadow(&self, cb: vk::CommandBuffer, slot: usize, target: &PoolImage, p: &FullscreenPush) {
        self.run(cb, self.sun_shadow, slot, target, true, p);
    }

    /// Adds one batch into `target`; `first_batch` clears it first.
    pub fn record_sky_batch(
        &self,
        cb: vk::CommandBuffer,
        slot: usize,
        target: &PoolImage,
        first_batch: bool,
        p: &FullscreenPush,
    ) {
        self.run(cb, self.sky_visibility, slot, target, first_batch, p);
    }

    pub fn record_camera_view(&self, cb: vk::CommandBuffer, slot: usize, target: &PoolImage, p: &FullscreenPush) {
        self.run(cb, self.camera_view, slot, target, true, p);
    }
}

impl Drop for FullscreenPasses {
    fn drop(&mut self) {
        let d = &self.core.device;
        unsafe {
            d.destroy_pipeline(self.sun_shadow, None);
            d.destroy_pipeline(self.sky_visibility, None);
            d.destroy_pipeline(self.camera_view, None);
            d.destroy_pipeline_layout(self.layout, None);
            d.destroy_descriptor_pool(self.descriptor_pool, None);
            d.destroy_descriptor_set_layout(self.set_layout, None);
            d.destroy_sampler(self.nearest, None);
            d.destroy_sampler(self.compare, None);
            for m in self.modules {
                d.destroy_shader_module(m, None);
            }
        }
    }
}
