//! Shadow maps: the sun's depth map and the 2D-array depth image of the hemisphere lights.
//!
//! Two paths behind one interface (`ShadowPath`): `Layered` renders a whole batch with one
//! instanced draw per mesh, the vertex shader routing instance i to layer i (gl_Layer);
//! `PerLayer` runs one rendering pass per layer with one draw per mesh. On lavapipe per-layer was
//! measured no slower (shared/lavapipe.md); on real GPUs layered saves CPU work. Both produce the
//! same depth values, so the sky visibility they give is identical (tested).
//!
//! Maps are rendered into the top-left `res` x `res` corner of images sized for the largest
//! resolution in use, so one array serves the digital and the camera view's fidelity.

use super::{graphics_pipeline, push, set_viewport, shader_module, PipelineDesc};
use crate::gpu_scene::GpuScene;
use crate::pool::PoolImage;
use crate::vk::VulkanCore;
use ash::vk;
use std::sync::Arc;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ShadowPath {
    /// One instanced draw per mesh per batch; gl_Layer from the vertex shader.
    #[default]
    Layered,
    /// One rendering pass per layer, one draw per mesh per layer.
    PerLayer,
}

impl std::str::FromStr for ShadowPath {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "layered" => Ok(ShadowPath::Layered),
            "per-layer" => Ok(ShadowPath::PerLayer),
            _ => Err(format!("unknown shadow path '{s}' (layered, per-layer)")),
        }
    }
}

/// What recording a batch cost, for the renderer's counters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct BatchCost {
    pub draws: u64,
    pub passes: u64,
    pub layers: u64,
}

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct ShadowPush {
    centre_extent: [f32; 4],
    light_index: u32,
    _pad: [u32; 3],
}

pub struct ShadowPass {
    core: Arc<VulkanCore>,
    set_layout: vk::DescriptorSetLayout,
    descriptor_pool: vk::DescriptorPool,
    set: vk::DescriptorSet,
    layout: vk::PipelineLayout,
    layered: vk::Pipeline,
    single: vk::Pipeline,
    modules: [vk::ShaderModule; 2],
}

impl ShadowPass {
    pub fn new(core: Arc<VulkanCore>, lights: vk::Buffer) -> Result<Self, vk::Result> {
        let d = &core.device;
        let bindings = [vk::DescriptorSetLayoutBinding::default()
            .binding(0)
            .descriptor_type(vk::DescriptorType::STORAGE_BUFFER)
            .descriptor_count(1)
            .stage_flags(vk::ShaderStageFlags::VERTEX)];
        let set_layout = unsafe {
            d.create_descriptor_set_layout(&vk::DescriptorSetLayoutCreateInfo::default().bindings(&bindings), None)?
        };
        let sizes = [vk::DescriptorPoolSize { ty: vk::DescriptorType::STORAGE_BUFFER, descriptor_count: 1 }];
        let descriptor_pool = unsafe {
            d.create_descriptor_pool(&vk::DescriptorPoolCreateInfo::default().max_sets(1).pool_sizes(&sizes), None)?
        };
        let layouts = [set_layout];
        let set = unsafe {
            d.allocate_descriptor_sets(
                &vk::DescriptorSetAllocateInfo::default().descriptor_pool(descriptor_pool).set_layouts(&layouts),
            )?[0]
        };
        let binfo = [vk::DescriptorBufferInfo { buffer: lights, offset: 0, range: vk::WHOLE_SIZE }];
        let write = vk::WriteDescriptorSet::default()
            .dst_set(set)
            .dst_binding(0)
            .descriptor_type(vk::DescriptorType::STORAGE_BUFFER)
            .buffer_info(&binfo);
        unsafe { d.update_descriptor_sets(&[write], &[]) };
        let ranges = [vk::PushConstantRange {
            stage_flags: vk::ShaderStageFlags::VERTEX,
            offset: 0,
            size: std::mem::size_of::<ShadowPush>() as u32,
        }];
        let layout = unsafe {
            d.create_pipeline_layout(
                &vk::PipelineLayoutCreateInfo::default().set_layouts(&layouts).push_constant_ranges(&ranges),
                None,
            )?
        };
        let single_vs = shader_module(&core, crate::shaders::SHADOW_LAYER_VERT.1)?;
        let layered_vs = shader_module(&core, crate::shaders::SHADOW_LAYERED_VERT.1)?;
        let desc = |vert| PipelineDesc {
            vert,
            frag: None,
            layout,
            colour_formats: &[],
            depth_format: Some(crate::formats::DEPTH),
            vertex_stride: std::mem::size_of::<crate::scene::Vertex>() as u32,
            // Positions only.
            attributes: &crate::formats::VERTEX_ATTRIBUTES[..1],
            additive: false,
        };
        let single = graphics_pipeline(&core, &desc(single_vs))?;
        let layered = graphics_pipeline(&core, &desc(layered_vs))?;
        Ok(ShadowPass {
            core,
            set_layout,
            descriptor_pool,
            set,
            layout,
            layered,
            single,
            modules: [single_vs, layered_vs],
        })
    }

    fn begin(&self, cb: vk::CommandBuffer, view: vk::ImageView, res: u32, layers: u32) {
        let depth = vk::RenderingAttachmentInfo::default()
            .image_view(view)
            .image_layout(vk::ImageLayout::GENERAL)
            .load_op(vk::AttachmentLoadOp::CLEAR)
            .store_op(vk::AttachmentStoreOp::STORE)
            .clear_value(vk::ClearValue { depth_stencil: vk::ClearDepthStencilValue { depth: 1.0, stencil: 0 } });
        let info = vk::RenderingInfo::default()
            .render_area(vk::Rect2D {
                offset: vk::Offset2D::default(),
                extent: vk::Extent2D { width: res, height: res },
            })
            .layer_count(layers)
            .depth_attachment(&depth);
        self.core.cmd_begin_rendering(cb, &info);
        set_viewport(&self.core, cb, res, res);
    }

    fn draw_meshes(&self, cb: vk::CommandBuffer, scene: &GpuScene, instances: u32) -> u64 {
        let d = &self.core.device;
        // SAFETY: `cb` is recording inside this pass's rendering; the buffers are the scene's
        // live pool buffers.
        unsafe {
            d.cmd_bind_vertex_buffers(cb, 0, &[scene.vertex_buffer], &[0]);
            d.cmd_bind_index_buffer(cb, scene.index_buffer, 0, vk::IndexType::UINT32);
        }
        for m in &scene.draws {
            self.core.cmd_draw_indexed(cb, m.index_count, instances, m.first_index, m.vertex_offset);
        }
        scene.draws.len() as u64
    }

    fn bind(&self, cb: vk::CommandBuffer, pipeline: vk::Pipeline, centre_extent: [f32; 4], light_index: u32) {
        let d = &self.core.device;
        unsafe {
            d.cmd_bind_pipeline(cb, vk::PipelineBindPoint::GRAPHICS, pipeline);
            d.cmd_bind_descriptor_sets(cb, vk::PipelineBindPoint::GRAPHICS, self.layout, 0, &[self.set], &[]);
        }
        let p = ShadowPush { centre_extent, light_index, _pad: [0; 3] };
        push(&self.core, cb, self.layout, vk::ShaderStageFlags::VERTEX, &p);
    }

    /// The sun's depth map (light `light_index` of the light buffer) at `res` x `res`.
    pub fn record_sun(
        &self,
        cb: vk::CommandBuffer,
        scene: &GpuScene,
        sun_map: &PoolImage,
        res: u32,
        centre_extent: [f32; 4],
        light_index: u32,
    ) -> BatchCost {
        self.begin(cb, sun_map.view, res, 1);
        self.bind(cb, self.single, centre_extent, light_index);
        let draws = self.draw_meshes(cb, scene, 1);
        self.core.cmd_end_rendering(cb);
        BatchCost { draws, passes: 1, layers: 1 }
    }

    /// Hemisphere lights `first .. first + count` into layers `0 .. count` of `array`.
    #[allow(clippy::too_many_arguments)]
    pub fn record_batch(
        &self,
        cb: vk::CommandBuffer,
        scene: &GpuScene,
        array: &PoolImage,
        res: u32,
        centre_extent: [f32; 4],
        first: u32,
        count: u32,
        path: ShadowPath,
    ) -> BatchCost {
        assert!(count >= 1 && count <= array.desc.layers, "batch of {count} does not fit {} layers", array.desc.layers);
        match path {
            ShadowPath::Layered => {
                self.begin(cb, array.view, res, count);
                self.bind(cb, self.layered, centre_extent, first);
                let draws = self.draw_meshes(cb, scene, count);
                self.core.cmd_end_rendering(cb);
                BatchCost { draws, passes: 1, layers: count as u64 }
            }
            ShadowPath::PerLayer => {
                let mut cost = BatchCost::default();
                for i in 0..count {
                    self.begin(cb, array.layer_views[i as usize], res, 1);
                    self.bind(cb, self.single, centre_extent, first + i);
                    cost.draws += self.draw_meshes(cb, scene, 1);
                    self.core.cmd_end_rendering(cb);
                    cost.passes += 1;
                }
                cost.layers = count as u64;
                cost
            }
        }
    }
}

impl Drop for ShadowPass {
    fn drop(&mut self) {
        let d = &self.core.device;
        unsafe {
            d.destroy_pipeline(self.layered, None);
            d.destroy_pipeline(self.single, None);
            d.destroy_pipeline_layout(self.layout, None);
            d.destroy_descriptor_pool(self.descriptor_pool, None);
            d.destroy_descriptor_set_layout(self.set_layout, None);
            for m in self.modules {
                d.destroy_shader_module(m, None);
            }
        }
    }
}
