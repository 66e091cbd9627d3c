//! Digital view G-buffer pass: albedo (linear, unlit), world-space normal and world position +
//! view depth at the camera, for every pixel. These are the digital twin's textures; the
//! sun-shadow and sky-visibility passes read them.

use super::{graphics_pipeline, push, set_viewport, Binding, PassObjects, PipelineDesc, SamplerKind};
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

/// The push constants reach both stages (the vertex shader's transform, the fragment shader's
/// colour and camera).
const PUSH_STAGES: vk::ShaderStageFlags =
    vk::ShaderStageFlags::from_raw(vk::ShaderStageFlags::VERTEX.as_raw() | vk::ShaderStageFlags::FRAGMENT.as_raw());

/// The G-buffer targets the pass writes (pool images).
pub struct DigitalViewTargets<'a> {
    pub albedo: &'a PoolImage,
    pub normal: &'a PoolImage,
    pub position: &'a PoolImage,
    pub depth: &'a PoolImage,
}

/// Owns its Vulkan objects through `PassObjects` (one pipeline; one set per material: its
/// texture and the repeat sampler).
pub struct DigitalViewPass {
    objects: PassObjects,
}

impl DigitalViewPass {
    pub fn new(core: Arc<VulkanCore>, pool: &ImagePool, scene: &GpuScene) -> Result<Self, vk::Result> {
        let mut o = PassObjects::new(core.clone());
        let sampler = o.sampler(SamplerKind::Repeat)?;
        let sets: Vec<Vec<Binding<'_>>> = scene
            .materials
            .iter()
            .map(|m| vec![Binding::Texture(pool.image(m.texture)), Binding::Sampler(sampler)])
            .collect();
        let types = [vk::DescriptorType::SAMPLED_IMAGE, vk::DescriptorType::SAMPLER];
        o.sets(vk::ShaderStageFlags::FRAGMENT, &types, &sets)?;
        o.layout(PUSH_STAGES, std::mem::size_of::<DigitalViewPush>())?;
        let vs = o.module(crate::shaders::DIGITAL_VIEW_VERT.1)?;
        let fs = o.module(crate::shaders::DIGITAL_VIEW_FRAG.1)?;
        let pipeline = graphics_pipeline(
            &core,
            &PipelineDesc {
                vert: vs,
                frag: Some(fs),
                layout: o.layout,
                colour_formats: &[<Albedo as Texel>::FORMAT, <Normal as Texel>::FORMAT, <Position as Texel>::FORMAT],
                depth_format: Some(formats::DEPTH),
                vertex_stride: std::mem::size_of::<sunsky_io::scene::Vertex>() as u32,
                attributes: &formats::VERTEX_ATTRIBUTES,
                additive: false,
            },
        )?;
        o.keep(pipeline);
        Ok(DigitalViewPass { objects: o })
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
        let (o, core) = (&self.objects, self.objects.core());
        let d = &core.device;
        // SAFETY: `cb` is recording outside a pass (this function's caller records it from a ring);
        // the attachments are this pass's live pool images, in GENERAL layout since set-up.
        unsafe { core.cmd_begin_rendering(cb, &info) };
        set_viewport(core, cb, w, h);
        // SAFETY: `cb` is recording inside the pass begun above; pipeline and buffers are live.
        unsafe {
            d.cmd_bind_pipeline(cb, vk::PipelineBindPoint::GRAPHICS, o.pipelines[0]);
            d.cmd_bind_vertex_buffers(cb, 0, &[scene.vertex_buffer], &[0]);
            d.cmd_bind_index_buffer(cb, scene.index_buffer, 0, vk::IndexType::UINT32);
        }
        for m in &scene.draws {
            let mat = &scene.materials[m.material];
            let set = [o.sets[m.material]];
            // SAFETY: the material's set was made with this pass's layout (one per material of
            // the scene the pass was made for).
            unsafe { d.cmd_bind_descriptor_sets(cb, vk::PipelineBindPoint::GRAPHICS, o.layout, 0, &set, &[]) };
            let p = DigitalViewPush {
                view_proj: view_proj.to_cols_array_2d(),
                // w marks the inserted object (2) or the scene's material (1 + m / 4096:
                // `materials::label_alpha`, for the materials' gains) in the albedo target.
                colour: [
                    mat.colour[0],
                    mat.colour[1],
                    mat.colour[2],
                    if m.is_object { 2.0 } else { sunsky_model::materials::label_alpha(m.material) },
                ],
                camera_pos: camera_pos.extend(1.0).into(),
                camera_fwd: camera_fwd.extend(0.0).into(),
            };
            push(core, cb, o.layout, PUSH_STAGES, &p);
            // SAFETY: inside the pass begun above, with this pass's pipeline and set, and the
            // scene's vertex and index buffers (uploaded with exactly these ranges) bound.
            unsafe { core.cmd_draw_indexed(cb, m.index_count, 1, m.first_index, m.vertex_offset) };
        }
        // SAFETY: ends the pass begun above on `cb`.
        unsafe { core.cmd_end_rendering(cb) };
        scene.draws.len() as u64
    }
}
