//! Render passes, one module each. Each pass owns its Vulkan objects through one
//! `objects::PassObjects` (pipelines, pipeline layout, descriptor sets, samplers, shader
//! modules, destroyed in that order by its one `Drop`). Images come from the pool; passes only
//! reference them. The helpers here record what every pass records alike.

pub mod bounce;
pub mod camera_bounce;
pub mod capture_surface;
pub mod composite;
pub mod digital_view;
pub mod fullscreen;
pub mod insertion;
mod objects;
pub mod shadow;
pub mod sky_candidates;
pub mod sync;

pub use objects::{Binding, PassObjects, SamplerKind};

use crate::vk::VulkanCore;
use ash::vk;

/// Everything the graphics pipelines of this crate vary in.
pub struct PipelineDesc<'a> {
    pub vert: vk::ShaderModule,
    pub frag: Option<vk::ShaderModule>,
    pub layout: vk::PipelineLayout,
    pub colour_formats: &'a [vk::Format],
    pub depth_format: Option<vk::Format>,
    /// Vertex stride and the attribute formats at locations 0.. (empty: no vertex input).
    pub vertex_stride: u32,
    pub attributes: &'a [(vk::Format, u32)],
    /// Additive blending on every colour attachment (accumulating light batches).
    pub additive: bool,
}

pub fn graphics_pipeline(core: &VulkanCore, d: &PipelineDesc<'_>) -> Result<vk::Pipeline, vk::Result> {
    let mut stages = vec![vk::PipelineShaderStageCreateInfo::default()
        .stage(vk::ShaderStageFlags::VERTEX)
        .module(d.vert)
        .name(c"main")];
    if let Some(f) = d.frag {
        stages.push(
            vk::PipelineShaderStageCreateInfo::default().stage(vk::ShaderStageFlags::FRAGMENT).module(f).name(c"main"),
        );
    }
    let bindings = [vk::VertexInputBindingDescription {
        binding: 0,
        stride: d.vertex_stride,
        input_rate: vk::VertexInputRate::VERTEX,
    }];
    let attrs: Vec<vk::VertexInputAttributeDescription> = d
        .attributes
        .iter()
        .enumerate()
        .map(|(i, &(format, offset))| vk::VertexInputAttributeDescription {
            location: i as u32,
            binding: 0,
            format,
            offset,
        })
        .collect();
    let vertex_input = if d.attributes.is_empty() {
        vk::PipelineVertexInputStateCreateInfo::default()
    } else {
        vk::PipelineVertexInputStateCreateInfo::default()
            .vertex_binding_descriptions(&bindings)
            .vertex_attribute_descriptions(&attrs)
    };
    let ia = vk::PipelineInputAssemblyStateCreateInfo::default().topology(vk::PrimitiveTopology::TRIANGLE_LIST);
    let vp = vk::PipelineViewportStateCreateInfo::default().viewport_count(1).scissor_count(1);
    // No culling: walls and planes are two-sided, and the shadow maps must see both faces.
    let rs = vk::PipelineRasterizationStateCreateInfo::default()
        .polygon_mode(vk::PolygonMode::FILL)
        .cull_mode(vk::CullModeFlags::NONE)
        .front_face(vk::FrontFace::COUNTER_CLOCKWISE)
        .line_width(1.0);
    let ms = vk::PipelineMultisampleStateCreateInfo::default().rasterization_samples(vk::SampleCountFlags::TYPE_1);
    let ds = vk::PipelineDepthStencilStateCreateInfo::default()
        .depth_test_enable(d.depth_format.is_some())
        .depth_write_enable(d.depth_format.is_some())
        .depth_compare_op(vk::CompareOp::LESS_OR_EQUAL);
    let blend: Vec<vk::PipelineColorBlendAttachmentState> = d
        .colour_formats
        .iter()
        .map(|_| {
            let b = vk::PipelineColorBlendAttachmentState::default().color_write_mask(vk::ColorComponentFlags::RGBA);
            if d.additive {
                b.blend_enable(true)
                    .src_color_blend_factor(vk::BlendFactor::ONE)
                    .dst_color_blend_factor(vk::BlendFactor::ONE)
                    .color_blend_op(vk::BlendOp::ADD)
                    .src_alpha_blend_factor(vk::BlendFactor::ONE)
                    .dst_alpha_blend_factor(vk::BlendFactor::ONE)
                    .alpha_blend_op(vk::BlendOp::ADD)
            } else {
                b
            }
        })
        .collect();
    let cb = vk::PipelineColorBlendStateCreateInfo::default().attachments(&blend);
    let dyn_states = [vk::DynamicState::VIEWPORT, vk::DynamicState::SCISSOR];
    let dy = vk::PipelineDynamicStateCreateInfo::default().dynamic_states(&dyn_states);
    let mut rendering = vk::PipelineRenderingCreateInfo::default()
        .color_attachment_formats(d.colour_formats)
        .depth_attachment_format(d.depth_format.unwrap_or(vk::Format::UNDEFINED));
    let info = vk::GraphicsPipelineCreateInfo::default()
        .stages(&stages)
        .vertex_input_state(&vertex_input)
        .input_assembly_state(&ia)
        .viewport_state(&vp)
        .rasterization_state(&rs)
        .multisample_state(&ms)
        .depth_stencil_state(&ds)
        .color_blend_state(&cb)
        .dynamic_state(&dy)
        .layout(d.layout)
        .push_next(&mut rendering);
    // SAFETY: every state struct and array `info` points to lives until the call returns; the
    // modules and layout are live and made for each other.
    let p = unsafe { core.device.create_graphics_pipelines(vk::PipelineCache::null(), &[info], None) }
        .map_err(|(_, e)| e)?;
    Ok(p[0])
}

/// Sets viewport and scissor to the `w` x `h` rectangle at the origin.
pub fn set_viewport(core: &VulkanCore, cb: vk::CommandBuffer, w: u32, h: u32) {
    let vp = vk::Viewport { x: 0.0, y: 0.0, width: w as f32, height: h as f32, min_depth: 0.0, max_depth: 1.0 };
    let sc = vk::Rect2D { offset: vk::Offset2D::default(), extent: vk::Extent2D { width: w, height: h } };
    // SAFETY: `cb` is recording with a pipeline whose viewport and scissor are dynamic.
    unsafe {
        core.device.cmd_set_viewport(cb, 0, &[vp]);
        core.device.cmd_set_scissor(cb, 0, &[sc]);
    }
}

/// A full barrier: all earlier writes visible to all later reads and writes. Every image lives
/// in GENERAL layout, so no layout transitions are needed mid-frame. Set-up and one-off work use
/// it between passes; the loop's frames derive theirs from what each pass uses (`sync`).
pub fn full_barrier(core: &VulkanCore, cb: vk::CommandBuffer) {
    // SAFETY: `cb` is recording outside a rendering pass; the scopes are valid flag sets for the
    // one queue.
    unsafe {
        core.cmd_memory_barrier(
            cb,
            (vk::PipelineStageFlags::ALL_COMMANDS, vk::AccessFlags::MEMORY_WRITE),
            (vk::PipelineStageFlags::ALL_COMMANDS, vk::AccessFlags::MEMORY_READ | vk::AccessFlags::MEMORY_WRITE),
        )
    }
}

/// Pushes the constant block `v` (a `Pod` struct laid out as the shader declares it).
pub fn push<T: bytemuck::Pod>(
    core: &VulkanCore,
    cb: vk::CommandBuffer,
    layout: vk::PipelineLayout,
    stages: vk::ShaderStageFlags,
    v: &T,
) {
    // SAFETY: `cb` is recording with a pipeline of `layout` bound, whose push-constant range
    // for `stages` is `size_of::<T>()` bytes from 0 (each pass builds it from the same T).
    unsafe { core.device.cmd_push_constants(cb, layout, stages, 0, bytemuck::bytes_of(v)) }
}

/// One fullscreen triangle into `targets` (colour attachments of one size, GENERAL layout),
/// with `set` bound (at `dynamic_offset`, where its layout has a dynamic binding) and `push`
/// as fragment push constants; `clear` clears them first, else they are loaded (batches
/// accumulate by additive blending).
#[allow(clippy::too_many_arguments)]
pub fn record_fullscreen<T: bytemuck::Pod>(
    core: &VulkanCore,
    cb: vk::CommandBuffer,
    pipeline: vk::Pipeline,
    layout: vk::PipelineLayout,
    set: vk::DescriptorSet,
    dynamic_offset: Option<u32>,
    targets: &[&crate::pool::PoolImage],
    clear: bool,
    push_block: &T,
) {
    let draws = std::iter::once((dynamic_offset, *push_block));
    record_fullscreen_draws(core, cb, pipeline, layout, set, targets, clear, draws);
}

/// As `record_fullscreen`, one fullscreen triangle per item of `draws` (the set bound at its
/// dynamic offset, its push constants), all in one rendering instance: blending orders the
/// draws of one instance, so their sums need no barrier between them (two instances would).
#[allow(clippy::too_many_arguments)]
pub fn record_fullscreen_draws<T: bytemuck::Pod>(
    core: &VulkanCore,
    cb: vk::CommandBuffer,
    pipeline: vk::Pipeline,
    layout: vk::PipelineLayout,
    set: vk::DescriptorSet,
    targets: &[&crate::pool::PoolImage],
    clear: bool,
    draws: impl Iterator<Item = (Option<u32>, T)>,
) {
    let (w, h) = (targets[0].desc.width, targets[0].desc.height);
    let atts: Vec<vk::RenderingAttachmentInfo> = targets
        .iter()
        .map(|t| {
            vk::RenderingAttachmentInfo::default()
                .image_view(t.view)
                .image_layout(vk::ImageLayout::GENERAL)
                .load_op(if clear { vk::AttachmentLoadOp::CLEAR } else { vk::AttachmentLoadOp::LOAD })
                .store_op(vk::AttachmentStoreOp::STORE)
                .clear_value(vk::ClearValue { color: vk::ClearColorValue { float32: [0.0; 4] } })
        })
        .collect();
    let info = vk::RenderingInfo::default()
        .render_area(vk::Rect2D { offset: vk::Offset2D::default(), extent: vk::Extent2D { width: w, height: h } })
        .layer_count(1)
        .color_attachments(&atts);
    let d = &core.device;
    // SAFETY: `cb` is recording outside a pass (this function's caller records it from a ring); the
    // attachments are this pass's live pool images, in GENERAL layout since set-up.
    unsafe { core.cmd_begin_rendering(cb, &info) };
    set_viewport(core, cb, w, h);
    // SAFETY: `cb` is recording inside the pass begun above; the pipeline was made with
    // `layout` by the calling pass.
    unsafe { d.cmd_bind_pipeline(cb, vk::PipelineBindPoint::GRAPHICS, pipeline) };
    for (offset, push_block) in draws {
        // SAFETY: inside the pass begun above; the set was made with `layout` by the calling
        // pass, which gives an offset exactly where the layout has a dynamic binding.
        unsafe {
            d.cmd_bind_descriptor_sets(cb, vk::PipelineBindPoint::GRAPHICS, layout, 0, &[set], offset.as_slice());
        }
        push(core, cb, layout, vk::ShaderStageFlags::FRAGMENT, &push_block);
        // SAFETY: inside the pass begun above, with this pass's pipeline, set and push constants bound.
        unsafe { core.cmd_draw(cb, 3, 1) };
    }
    // SAFETY: ends the pass begun above on `cb`.
    unsafe { core.cmd_end_rendering(cb) };
}
