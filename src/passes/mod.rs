//! Render passes, one module each. Each pass owns its pipelines, layouts and descriptor sets
//! and destroys them in `Drop` (pipelines, then pipeline layouts, then descriptor pools, then
//! set layouts, then shader modules). Images come from the pool; passes only reference them.

pub mod capture_surface;
pub mod composite;
pub mod digital_view;
pub mod fullscreen;
pub mod insertion;
pub mod shadow;

use crate::vk::VulkanCore;
use ash::vk;
use std::sync::Arc;

pub(crate) fn shader_module(core: &VulkanCore, spv: &[u8]) -> Result<vk::ShaderModule, vk::Result> {
    let words = crate::shaders::words(spv);
    let info = vk::ShaderModuleCreateInfo::default().code(&words);
    unsafe { core.device.create_shader_module(&info, None) }
}

/// Everything the graphics pipelines of this crate vary in.
pub(crate) struct PipelineDesc<'a> {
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

pub(crate) fn graphics_pipeline(core: &VulkanCore, d: &PipelineDesc<'_>) -> Result<vk::Pipeline, vk::Result> {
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
    let p = unsafe { core.device.create_graphics_pipelines(vk::PipelineCache::null(), &[info], None) }
        .map_err(|(_, e)| e)?;
    Ok(p[0])
}

/// Sets viewport and scissor to the `w` x `h` rectangle at the origin.
pub(crate) fn set_viewport(core: &VulkanCore, cb: vk::CommandBuffer, w: u32, h: u32) {
    let vp = vk::Viewport { x: 0.0, y: 0.0, width: w as f32, height: h as f32, min_depth: 0.0, max_depth: 1.0 };
    let sc = vk::Rect2D { offset: vk::Offset2D::default(), extent: vk::Extent2D { width: w, height: h } };
    unsafe {
        core.device.cmd_set_viewport(cb, 0, &[vp]);
        core.device.cmd_set_scissor(cb, 0, &[sc]);
    }
}

/// The one barrier between passes: all earlier writes visible to all later reads and writes.
/// Every image lives in GENERAL layout, so no layout transitions are needed mid-frame; lavapipe
/// gains nothing from finer barriers, and one rule is easy to get right.
pub(crate) fn full_barrier(core: &VulkanCore, cb: vk::CommandBuffer) {
    let mb = vk::MemoryBarrier::default()
        .src_access_mask(vk::AccessFlags::MEMORY_WRITE)
        .dst_access_mask(vk::AccessFlags::MEMORY_READ | vk::AccessFlags::MEMORY_WRITE);
    unsafe {
        core.device.cmd_pipeline_barrier(
            cb,
            vk::PipelineStageFlags::ALL_COMMANDS,
            vk::PipelineStageFlags::ALL_COMMANDS,
            vk::DependencyFlags::empty(),
            &[mb],
            &[],
            &[],
        )
    }
}

/// Pushes the constant block `v` (a `Pod` struct laid out as the shader declares it).
pub(crate) fn push<T: bytemuck::Pod>(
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

/// The two samplers the fullscreen passes use: `nearest` for G-buffer fetches, and `compare`
/// for shadow maps: depth compare with bilinear filtering, i.e. 2x2 percentage-closer
/// filtering, so s and each V_i are fractions at shadow edges instead of staircases.
pub(crate) fn gbuffer_and_shadow_samplers(core: &VulkanCore) -> Result<(vk::Sampler, vk::Sampler), vk::Result> {
    let make = |compare: bool| {
        let filter = if compare { vk::Filter::LINEAR } else { vk::Filter::NEAREST };
        let info = vk::SamplerCreateInfo::default()
            .mag_filter(filter)
            .min_filter(filter)
            .address_mode_u(vk::SamplerAddressMode::CLAMP_TO_EDGE)
            .address_mode_v(vk::SamplerAddressMode::CLAMP_TO_EDGE)
            .address_mode_w(vk::SamplerAddressMode::CLAMP_TO_EDGE)
            .compare_enable(compare)
            .compare_op(vk::CompareOp::LESS_OR_EQUAL)
            .max_lod(0.0);
        unsafe { core.device.create_sampler(&info, None) }
    };
    let nearest = make(false)?;
    match make(true) {
        Ok(compare) => Ok((nearest, compare)),
        Err(e) => {
            unsafe { core.device.destroy_sampler(nearest, None) };
            Err(e)
        }
    }
}

/// A nearest-filter, clamp-to-edge sampler for texel fetches (passes that read no shadow map).
pub(crate) fn nearest_sampler(core: &VulkanCore) -> Result<vk::Sampler, vk::Result> {
    let info = vk::SamplerCreateInfo::default()
        .mag_filter(vk::Filter::NEAREST)
        .min_filter(vk::Filter::NEAREST)
        .address_mode_u(vk::SamplerAddressMode::CLAMP_TO_EDGE)
        .address_mode_v(vk::SamplerAddressMode::CLAMP_TO_EDGE)
        .address_mode_w(vk::SamplerAddressMode::CLAMP_TO_EDGE)
        .max_lod(0.0);
    unsafe { core.device.create_sampler(&info, None) }
}

/// The Vulkan objects of a single-set pass (the loop's capture-surface and composite passes):
/// its pipeline, pipeline layout, descriptor set, nearest sampler and shader modules. `Drop`
/// destroys them in that order.
pub(crate) struct PassObjects {
    pub core: Arc<VulkanCore>,
    pub pipeline: vk::Pipeline,
    pub layout: vk::PipelineLayout,
    pub set: SingleSet,
    pub nearest: vk::Sampler,
    pub modules: Vec<vk::ShaderModule>,
}

impl PassObjects {
    /// Builds the set over `bindings` followed by the pass's nearest sampler (so the shader
    /// declares the sampler as its last binding), the layout with a push-constant block of
    /// `push_bytes`, and the pipeline from `make(layout) -> (pipeline, modules)`.
    pub fn new(
        core: Arc<VulkanCore>,
        stage: vk::ShaderStageFlags,
        bindings: &[Binding<'_>],
        push_bytes: usize,
        make: impl FnOnce(vk::PipelineLayout) -> Result<(vk::Pipeline, Vec<vk::ShaderModule>), vk::Result>,
    ) -> Result<Self, vk::Result> {
        let nearest = nearest_sampler(&core)?;
        let mut all: Vec<Binding<'_>> = bindings.to_vec();
        all.push(Binding::Sampler(nearest));
        let set = SingleSet::new(&core, stage, &all)?;
        let layout = pipeline_layout(&core, set.layout, stage, push_bytes)?;
        let (pipeline, modules) = make(layout)?;
        Ok(PassObjects { core, pipeline, layout, set, nearest, modules })
    }
}

impl Drop for PassObjects {
    fn drop(&mut self) {
        let d = &self.core.device;
        unsafe {
            d.destroy_pipeline(self.pipeline, None);
            d.destroy_pipeline_layout(self.layout, None);
        }
        self.set.destroy(&self.core);
        unsafe {
            d.destroy_sampler(self.nearest, None);
            for &m in &self.modules {
                d.destroy_shader_module(m, None);
            }
        }
    }
}

/// One fullscreen triangle into `targets` (colour attachments of one size, GENERAL layout),
/// with `set` bound and `push` as fragment push constants; `clear` clears them first, else
/// they are loaded (batches accumulate by additive blending).
#[allow(clippy::too_many_arguments)]
pub(crate) fn record_fullscreen<T: bytemuck::Pod>(
    core: &VulkanCore,
    cb: vk::CommandBuffer,
    pipeline: vk::Pipeline,
    layout: vk::PipelineLayout,
    set: vk::DescriptorSet,
    targets: &[&crate::pool::PoolImage],
    clear: bool,
    push_block: &T,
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
    core.cmd_begin_rendering(cb, &info);
    set_viewport(core, cb, w, h);
    unsafe {
        d.cmd_bind_pipeline(cb, vk::PipelineBindPoint::GRAPHICS, pipeline);
        d.cmd_bind_descriptor_sets(cb, vk::PipelineBindPoint::GRAPHICS, layout, 0, &[set], &[]);
    }
    push(core, cb, layout, vk::ShaderStageFlags::FRAGMENT, push_block);
    core.cmd_draw(cb, 3, 1);
    core.cmd_end_rendering(cb);
}

/// The subresource range of a whole single-layer colour image.
pub(crate) const COLOUR_LAYER0: vk::ImageSubresourceRange = vk::ImageSubresourceRange {
    aspect_mask: vk::ImageAspectFlags::COLOR,
    base_mip_level: 0,
    level_count: 1,
    base_array_layer: 0,
    layer_count: 1,
};

/// One resource of a descriptor set built by `single_set`, at the binding of its position.
#[derive(Clone, Copy)]
pub(crate) enum Binding<'a> {
    Image(&'a crate::pool::PoolImage),
    Sampler(vk::Sampler),
    Storage(vk::Buffer),
}

/// A descriptor-set layout, a pool sized for exactly one set, and that set, written once.
/// Destroyed by its owner's `Drop` through `destroy` (pool, then layout).
pub(crate) struct SingleSet {
    pub layout: vk::DescriptorSetLayout,
    pub pool: vk::DescriptorPool,
    pub set: vk::DescriptorSet,
}

impl SingleSet {
    pub fn new(core: &VulkanCore, stage: vk::ShaderStageFlags, bindings: &[Binding<'_>]) -> Result<Self, vk::Result> {
        let d = &core.device;
        let ty = |b: &Binding<'_>| match b {
            Binding::Image(_) => vk::DescriptorType::SAMPLED_IMAGE,
            Binding::Sampler(_) => vk::DescriptorType::SAMPLER,
            Binding::Storage(_) => vk::DescriptorType::STORAGE_BUFFER,
        };
        let layout_bindings: Vec<_> = bindings
            .iter()
            .enumerate()
            .map(|(i, b)| {
                vk::DescriptorSetLayoutBinding::default()
                    .binding(i as u32)
                    .descriptor_type(ty(b))
                    .descriptor_count(1)
                    .stage_flags(stage)
            })
            .collect();
        let layout = unsafe {
            d.create_descriptor_set_layout(
                &vk::DescriptorSetLayoutCreateInfo::default().bindings(&layout_bindings),
                None,
            )?
        };
        let sizes: Vec<_> =
            bindings.iter().map(|b| vk::DescriptorPoolSize { ty: ty(b), descriptor_count: 1 }).collect();
        let pool = match unsafe {
            d.create_descriptor_pool(&vk::DescriptorPoolCreateInfo::default().max_sets(1).pool_sizes(&sizes), None)
        } {
            Ok(p) => p,
            Err(e) => {
                unsafe { d.destroy_descriptor_set_layout(layout, None) };
                return Err(e);
            }
        };
        let me = SingleSet { layout, pool, set: vk::DescriptorSet::null() };
        let sl = [layout];
        let set = match unsafe {
            d.allocate_descriptor_sets(&vk::DescriptorSetAllocateInfo::default().descriptor_pool(pool).set_layouts(&sl))
        } {
            Ok(s) => s[0],
            Err(e) => {
                me.destroy(core);
                return Err(e);
            }
        };
        let images: Vec<[vk::DescriptorImageInfo; 1]> = bindings
            .iter()
            .map(|b| {
                [match b {
                    Binding::Image(i) => vk::DescriptorImageInfo {
                        sampler: vk::Sampler::null(),
                        image_view: i.view,
                        image_layout: vk::ImageLayout::GENERAL,
                    },
                    Binding::Sampler(s) => vk::DescriptorImageInfo { sampler: *s, ..Default::default() },
                    Binding::Storage(_) => vk::DescriptorImageInfo::default(),
                }]
            })
            .collect();
        let buffers: Vec<[vk::DescriptorBufferInfo; 1]> = bindings
            .iter()
            .map(|b| match b {
                Binding::Storage(buf) => [vk::DescriptorBufferInfo { buffer: *buf, offset: 0, range: vk::WHOLE_SIZE }],
                _ => [vk::DescriptorBufferInfo::default()],
            })
            .collect();
        let writes: Vec<_> = bindings
            .iter()
            .enumerate()
            .map(|(i, b)| {
                let w = vk::WriteDescriptorSet::default().dst_set(set).dst_binding(i as u32).descriptor_type(ty(b));
                match b {
                    Binding::Storage(_) => w.buffer_info(&buffers[i]),
                    _ => w.image_info(&images[i]),
                }
            })
            .collect();
        unsafe { d.update_descriptor_sets(&writes, &[]) };
        Ok(SingleSet { set, ..me })
    }

    pub fn destroy(&self, core: &VulkanCore) {
        unsafe {
            core.device.destroy_descriptor_pool(self.pool, None);
            core.device.destroy_descriptor_set_layout(self.layout, None);
        }
    }
}

/// A pipeline layout over one set layout with `size` bytes of push constants for `stage`.
pub(crate) fn pipeline_layout(
    core: &VulkanCore,
    set_layout: vk::DescriptorSetLayout,
    stage: vk::ShaderStageFlags,
    size: usize,
) -> Result<vk::PipelineLayout, vk::Result> {
    let sl = [set_layout];
    let ranges = [vk::PushConstantRange { stage_flags: stage, offset: 0, size: size as u32 }];
    unsafe {
        core.device.create_pipeline_layout(
            &vk::PipelineLayoutCreateInfo::default().set_layouts(&sl).push_constant_ranges(&ranges),
            None,
        )
    }
}
