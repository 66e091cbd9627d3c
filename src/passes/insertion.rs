//! Object insertion pass: visibilities of the after-view G-buffer (scene + object) from the
//! scene's cached shadow maps combined with maps of the object alone (`insert_visibility.frag`).

use super::{graphics_pipeline, shader_module, PipelineDesc};
use crate::formats::{InsertVisibility, Texel};
use crate::pool::PoolImage;
use crate::vk::VulkanCore;
use ash::vk;
use std::sync::Arc;

/// Push constants: the fullscreen passes' block (the shader reads its first four vec4s).
pub type InsertPush = super::fullscreen::FullscreenPush;

pub struct InsertInputs<'a> {
    pub albedo: &'a PoolImage,
    pub normal: &'a PoolImage,
    pub position: &'a PoolImage,
    pub scene_maps: &'a PoolImage,
    pub object_maps: &'a PoolImage,
    pub lights: vk::Buffer,
    pub scene_sun: &'a PoolImage,
    pub object_sun: &'a PoolImage,
}

pub struct InsertionPass {
    core: Arc<VulkanCore>,
    nearest: vk::Sampler,
    compare: vk::Sampler,
    set_layout: vk::DescriptorSetLayout,
    descriptor_pool: vk::DescriptorPool,
    set: vk::DescriptorSet,
    layout: vk::PipelineLayout,
    pipeline: vk::Pipeline,
    modules: [vk::ShaderModule; 2],
}

impl InsertionPass {
    pub fn new(core: Arc<VulkanCore>, inp: &InsertInputs<'_>) -> Result<Self, vk::Result> {
        let d = &core.device;
        let (nearest, compare) = super::gbuffer_and_shadow_samplers(&core)?;
        let frag = vk::ShaderStageFlags::FRAGMENT;
        let img = vk::DescriptorType::SAMPLED_IMAGE;
        let smp = vk::DescriptorType::SAMPLER;
        let types = [img, img, img, img, img, vk::DescriptorType::STORAGE_BUFFER, smp, smp, img, img];
        let bindings: Vec<_> = types
            .iter()
            .enumerate()
            .map(|(i, &ty)| {
                vk::DescriptorSetLayoutBinding::default()
                    .binding(i as u32)
                    .descriptor_type(ty)
                    .descriptor_count(1)
                    .stage_flags(frag)
            })
            .collect();
        let set_layout = unsafe {
            d.create_descriptor_set_layout(&vk::DescriptorSetLayoutCreateInfo::default().bindings(&bindings), None)?
        };
        let sizes = [
            vk::DescriptorPoolSize { ty: img, descriptor_count: 7 },
            vk::DescriptorPoolSize { ty: smp, descriptor_count: 2 },
            vk::DescriptorPoolSize { ty: vk::DescriptorType::STORAGE_BUFFER, descriptor_count: 1 },
        ];
        let descriptor_pool = unsafe {
            d.create_descriptor_pool(&vk::DescriptorPoolCreateInfo::default().max_sets(1).pool_sizes(&sizes), None)?
        };
        let sl = [set_layout];
        let set = unsafe {
            d.allocate_descriptor_sets(
                &vk::DescriptorSetAllocateInfo::default().descriptor_pool(descriptor_pool).set_layouts(&sl),
            )?[0]
        };
        let image_infos: Vec<[vk::DescriptorImageInfo; 1]> =
            [inp.albedo, inp.normal, inp.position, inp.scene_maps, inp.object_maps]
                .iter()
                .map(|i| {
                    [vk::DescriptorImageInfo {
                        sampler: vk::Sampler::null(),
                        image_view: i.view,
                        image_layout: vk::ImageLayout::GENERAL,
                    }]
                })
                .collect();
        let sampler_infos = [
            [vk::DescriptorImageInfo { sampler: nearest, ..Default::default() }],
            [vk::DescriptorImageInfo { sampler: compare, ..Default::default() }],
        ];
        let buf = [vk::DescriptorBufferInfo { buffer: inp.lights, offset: 0, range: vk::WHOLE_SIZE }];
        let mut writes: Vec<vk::WriteDescriptorSet> = image_infos
            .iter()
            .enumerate()
            .map(|(i, info)| {
                vk::WriteDescriptorSet::default()
                    .dst_set(set)
                    .dst_binding(i as u32)
                    .descriptor_type(img)
                    .image_info(info)
            })
            .collect();
        writes.push(
            vk::WriteDescriptorSet::default()
                .dst_set(set)
                .dst_binding(5)
                .descriptor_type(vk::DescriptorType::STORAGE_BUFFER)
                .buffer_info(&buf),
        );
        for (k, info) in sampler_infos.iter().enumerate() {
            writes.push(
                vk::WriteDescriptorSet::default()
                    .dst_set(set)
                    .dst_binding(6 + k as u32)
                    .descriptor_type(smp)
                    .image_info(info),
            );
        }
        let sun_infos = [inp.scene_sun, inp.object_sun].map(|i| {
            [vk::DescriptorImageInfo {
                sampler: vk::Sampler::null(),
                image_view: i.view,
                image_layout: vk::ImageLayout::GENERAL,
            }]
        });
        for (k, info) in sun_infos.iter().enumerate() {
            writes.push(
                vk::WriteDescriptorSet::default()
                    .dst_set(set)
                    .dst_binding(8 + k as u32)
                    .descriptor_type(img)
                    .image_info(info),
            );
        }
        unsafe { d.update_descriptor_sets(&writes, &[]) };
        let ranges =
            [vk::PushConstantRange { stage_flags: frag, offset: 0, size: std::mem::size_of::<InsertPush>() as u32 }];
        let layout = unsafe {
            d.create_pipeline_layout(
                &vk::PipelineLayoutCreateInfo::default().set_layouts(&sl).push_constant_ranges(&ranges),
                None,
            )?
        };
        let vs = shader_module(&core, crate::shaders::FULLSCREEN_VERT.1)?;
        let fs = shader_module(&core, crate::shaders::INSERT_VISIBILITY_FRAG.1)?;
        let pipeline = graphics_pipeline(
            &core,
            &PipelineDesc {
                vert: vs,
                frag: Some(fs),
                layout,
                colour_formats: &[<InsertVisibility as Texel>::FORMAT; 2],
                depth_format: None,
                vertex_stride: 0,
                attributes: &[],
                additive: false,
            },
        )?;
        Ok(InsertionPass {
            core,
            nearest,
            compare,
            set_layout,
            descriptor_pool,
            set,
            layout,
            pipeline,
            modules: [vs, fs],
        })
    }

    pub fn record(&self, cb: vk::CommandBuffer, vis0: &PoolImage, vis1: &PoolImage, p: &InsertPush) {
        super::record_fullscreen(&self.core, cb, self.pipeline, self.layout, self.set, &[vis0, vis1], true, p);
    }
}

impl Drop for InsertionPass {
    fn drop(&mut self) {
        let d = &self.core.device;
        unsafe {
            d.destroy_pipeline(self.pipeline, None);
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
