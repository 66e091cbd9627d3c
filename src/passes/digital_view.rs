//! Digital view G-buffer pass: albedo (linear, unlit), world-space normal and world position +
//! view depth at the camera, for every pixel. These are the digital twin's textures; the
//! sun-shadow and sky-visibility passes read them.

use super::{graphics_pipeline, push, set_viewport, shader_module, PipelineDesc};
use crate::formats::{self, Albedo, Normal, Position, Texel};
use crate::gpu_scene::GpuScene;
use crate::pool::{ImagePool, PoolImage};
use crate::vk::VulkanCore;
use ash::vk;
use glam::{Mat4, Vec3};
use std::sync::Arc;

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct DigitalViewPush {
    view_proj: [[f32; 4]; 4],
    colour: [f32; 4],
    camera_pos: [f32; 4],
    camera_fwd: [f32; 4],
}

/// The G-buffer targets the pass writes (pool images).
pub struct DigitalViewTargets<'a> {
    pub albedo: &'a PoolImage,
    pub normal: &'a PoolImage,
    pub position: &'a PoolImage,
    pub depth: &'a PoolImage,
}

pub struct DigitalViewPass {
    core: Arc<VulkanCore>,
    sampler: vk::Sampler,
    set_layout: vk::DescriptorSetLayout,
    descriptor_pool: vk::DescriptorPool,
    material_sets: Vec<vk::DescriptorSet>,
    layout: vk::PipelineLayout,
    pipeline: vk::Pipeline,
    modules: [vk::ShaderModule; 2],
}

impl DigitalViewPass {
    pub fn new(core: Arc<VulkanCore>, pool: &ImagePool, scene: &GpuScene) -> Result<Self, vk::Result> {
        let d = &core.device;
        // Textures tile (repeat) and are filtered; the G-buffer itself is never filtered.
        let sampler = unsafe {
            d.create_sampler(
                &vk::SamplerCreateInfo::default()
                    .mag_filter(vk::Filter::LINEAR)
                    .min_filter(vk::Filter::LINEAR)
                    .address_mode_u(vk::SamplerAddressMode::REPEAT)
                    .address_mode_v(vk::SamplerAddressMode::REPEAT)
                    .address_mode_w(vk::SamplerAddressMode::REPEAT)
                    .max_lod(0.0),
                None,
            )?
        };
        let bindings = [
            vk::DescriptorSetLayoutBinding::default()
                .binding(0)
                .descriptor_type(vk::DescriptorType::SAMPLED_IMAGE)
                .descriptor_count(1)
                .stage_flags(vk::ShaderStageFlags::FRAGMENT),
            vk::DescriptorSetLayoutBinding::default()
                .binding(1)
                .descriptor_type(vk::DescriptorType::SAMPLER)
                .descriptor_count(1)
                .stage_flags(vk::ShaderStageFlags::FRAGMENT),
        ];
        let set_layout = unsafe {
            d.create_descriptor_set_layout(&vk::DescriptorSetLayoutCreateInfo::default().bindings(&bindings), None)?
        };
        let n = scene.materials.len().max(1) as u32;
        let sizes = [vk::DescriptorPoolSize { ty: vk::DescriptorType::COMBINED_IMAGE_SAMPLER, descriptor_count: n }];
        let descriptor_pool = unsafe {
            d.create_descriptor_pool(&vk::DescriptorPoolCreateInfo::default().max_sets(n).pool_sizes(&sizes), None)?
        };
        let layouts = vec![set_layout; scene.materials.len()];
        let material_sets = if layouts.is_empty() {
            vec![]
        } else {
            unsafe {
                d.allocate_descriptor_sets(
                    &vk::DescriptorSetAllocateInfo::default().descriptor_pool(descriptor_pool).set_layouts(&layouts),
                )?
            }
        };
        for (set, m) in material_sets.iter().zip(&scene.materials) {
            let info = [vk::DescriptorImageInfo {
                sampler: vk::Sampler::null(),
                image_view: pool.image(m.texture).view,
                image_layout: vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
            }];
            let sinfo = [vk::DescriptorImageInfo { sampler, ..Default::default() }];
            let w = [
                vk::WriteDescriptorSet::default()
                    .dst_set(*set)
                    .dst_binding(0)
                    .descriptor_type(vk::DescriptorType::SAMPLED_IMAGE)
                    .image_info(&info),
                vk::WriteDescriptorSet::default()
                    .dst_set(*set)
                    .dst_binding(1)
                    .descriptor_type(vk::DescriptorType::SAMPLER)
                    .image_info(&sinfo),
            ];
            unsafe { d.update_descriptor_sets(&w, &[]) };
        }
        let ranges = [vk::PushConstantRange {
            stage_flags: vk::ShaderStageFlags::VERTEX | vk::ShaderStageFlags::FRAGMENT,
            offset: 0,
            size: std::mem::size_of::<DigitalViewPush>() as u32,
        }];
        let sl = [set_layout];
        let layout = unsafe {
            d.create_pipeline_layout(
                &vk::PipelineLayoutCreateInfo::default().set_layouts(&sl).push_constant_ranges(&ranges),
                None,
            )?
        };
        let vs = shader_module(&core, crate::shaders::DIGITAL_VIEW_VERT.1)?;
        let fs = shader_module(&core, crate::shaders::DIGITAL_VIEW_FRAG.1)?;
        let pipeline = graphics_pipeline(
            &core,
            &PipelineDesc {
                vert: vs,
                frag: Some(fs),
                layout,
                colour_formats: &[<Albedo as Texel>::FORMAT, <Normal as Texel>::FORMAT, <Position as Texel>::FORMAT],
                depth_format: Some(formats::DEPTH),
                vertex_stride: std::mem::size_of::<crate::scene::Vertex>() as u32,
                attributes: &formats::VERTEX_ATTRIBUTES,
                additive: false,
            },
        )?;
        Ok(DigitalViewPass {
            core,
            sampler,
            set_layout,
            descriptor_pool,
            material_sets,
            layout,
            pipeline,
            modules: [vs, fs],
        })
    }

    /// Records the G-buffer; returns the number of draws.
    pub fn record(
        &self,
        cb: vk::CommandBuffer,
        scene: &GpuScene,
        t: &DigitalViewTargets<'_>,
        view_proj: Mat4,
        camera_pos: Vec3,
        camera_fwd: Vec3,
    ) -> u64 {
        let (w, h) = (t.albedo.desc.width, t.albedo.desc.height);
        let zero = vk::ClearValue { color: vk::ClearColorValue { float32: [0.0; 4] } };
        let colour = |img: &PoolImage| {
            vk::RenderingAttachmentInfo::default()
                .image_view(img.view)
                .image_layout(vk::ImageLayout::GENERAL)
                .load_op(vk::AttachmentLoadOp::CLEAR)
                .store_op(vk::AttachmentStoreOp::STORE)
                .clear_value(zero)
        };
        let colours = [colour(t.albedo), colour(t.normal), colour(t.position)];
        let depth = vk::RenderingAttachmentInfo::default()
            .image_view(t.depth.view)
            .image_layout(vk::ImageLayout::GENERAL)
            .load_op(vk::AttachmentLoadOp::CLEAR)
            .store_op(vk::AttachmentStoreOp::DONT_CARE)
            .clear_value(vk::ClearValue { depth_stencil: vk::ClearDepthStencilValue { depth: 1.0, stencil: 0 } });
        let info = vk::RenderingInfo::default()
            .render_area(vk::Rect2D { offset: vk::Offset2D::default(), extent: vk::Extent2D { width: w, height: h } })
            .layer_count(1)
            .color_attachments(&colours)
            .depth_attachment(&depth);
        let d = &self.core.device;
        self.core.cmd_begin_rendering(cb, &info);
        set_viewport(&self.core, cb, w, h);
        unsafe {
            d.cmd_bind_pipeline(cb, vk::PipelineBindPoint::GRAPHICS, self.pipeline);
            d.cmd_bind_vertex_buffers(cb, 0, &[scene.vertex_buffer], &[0]);
            d.cmd_bind_index_buffer(cb, scene.index_buffer, 0, vk::IndexType::UINT32);
        }
        for m in &scene.draws {
            let mat = &scene.materials[m.material];
            unsafe {
                d.cmd_bind_descriptor_sets(
                    cb,
                    vk::PipelineBindPoint::GRAPHICS,
                    self.layout,
                    0,
                    &[self.material_sets[m.material]],
                    &[],
                );
            }
            let p = DigitalViewPush {
                view_proj: view_proj.to_cols_array_2d(),
                // w marks foreground (1) or the inserted object (2) in the albedo target.
                colour: [mat.colour[0], mat.colour[1], mat.colour[2], if m.is_object { 2.0 } else { 1.0 }],
                camera_pos: camera_pos.extend(1.0).into(),
                camera_fwd: camera_fwd.extend(0.0).into(),
            };
            push(&self.core, cb, self.layout, vk::ShaderStageFlags::VERTEX | vk::ShaderStageFlags::FRAGMENT, &p);
            self.core.cmd_draw_indexed(cb, m.index_count, 1, m.first_index, m.vertex_offset);
        }
        self.core.cmd_end_rendering(cb);
        scene.draws.len() as u64
    }
}

impl Drop for DigitalViewPass {
    fn drop(&mut self) {
        let d = &self.core.device;
        unsafe {
            d.destroy_pipeline(self.pipeline, None);
            d.destroy_pipeline_layout(self.layout, None);
            d.destroy_descriptor_pool(self.descriptor_pool, None);
            d.destroy_descriptor_set_layout(self.set_layout, None);
            d.destroy_sampler(self.sampler, None);
            for m in self.modules {
                d.destroy_shader_module(m, None);
            }
        }
    }
}
