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

use super::{graphics_pipeline, push, set_viewport, Binding, PassObjects, PipelineDesc};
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

/// Owns its Vulkan objects through `PassObjects` (pipelines: layered, single; one set with the
/// light buffer; two vertex shaders).
pub struct ShadowPass {
    objects: PassObjects,
}

const LAYERED: usize = 0;
const SINGLE: usize = 1;

impl ShadowPass {
    pub fn new(core: Arc<VulkanCore>, lights: vk::Buffer) -> Result<Self, vk::Result> {
        let mut o = PassObjects::new(core.clone());
        let stage = vk::ShaderStageFlags::VERTEX;
        o.sets(stage, &[vk::DescriptorType::STORAGE_BUFFER], &[vec![Binding::Storage(lights)]])?;
        o.layout(stage, std::mem::size_of::<ShadowPush>())?;
        let layered_vs = o.module(crate::shaders::SHADOW_LAYERED_VERT.1)?;
        let single_vs = o.module(crate::shaders::SHADOW_LAYER_VERT.1)?;
        let layout = o.layout;
        let desc = |vert| PipelineDesc {
            vert,
            frag: None,
            layout,
            colour_formats: &[],
            depth_format: Some(crate::formats::DEPTH),
            vertex_stride: std::mem::size_of::<sunsky_io::scene::Vertex>() as u32,
            // Positions only.
            attributes: &crate::formats::VERTEX_ATTRIBUTES[..1],
            additive: false,
        };
        // Kept in the order of LAYERED, SINGLE.
        o.keep(graphics_pipeline(&core, &desc(layered_vs))?);
        o.keep(graphics_pipeline(&core, &desc(single_vs))?);
        Ok(ShadowPass { objects: o })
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
        // SAFETY: `cb` is recording outside a pass (this function's caller records it from a ring);
        // the attachments are this pass's live pool images, in GENERAL layout since set-up.
        unsafe { self.objects.core().cmd_begin_rendering(cb, &info) };
        set_viewport(self.objects.core(), cb, res, res);
    }

    fn draw_meshes(&self, cb: vk::CommandBuffer, scene: &GpuScene, instances: u32) -> u64 {
        let d = &self.objects.core().device;
        // SAFETY: `cb` is recording inside this pass's rendering; the buffers are the scene's
        // live pool buffers.
        unsafe {
            d.cmd_bind_vertex_buffers(cb, 0, &[scene.vertex_buffer], &[0]);
            d.cmd_bind_index_buffer(cb, scene.index_buffer, 0, vk::IndexType::UINT32);
        }
        for m in &scene.draws {
            // SAFETY: inside the pass begun above, with this pass's pipeline and set, and the
            // scene's vertex and index buffers (uploaded with exactly these ranges) bound.
            unsafe {
                self.objects.core().cmd_draw_indexed(cb, m.index_count, instances, m.first_index, m.vertex_offset)
            };
        }
        scene.draws.len() as u64
    }

    fn bind(&self, cb: vk::CommandBuffer, pipeline: usize, centre_extent: [f32; 4], light_index: u32) {
        let o = &self.objects;
        let d = &o.core().device;
        // SAFETY: `cb` is recording; the pipeline and set were made with this pass's layout.
        unsafe {
            d.cmd_bind_pipeline(cb, vk::PipelineBindPoint::GRAPHICS, o.pipelines[pipeline]);
            d.cmd_bind_descriptor_sets(cb, vk::PipelineBindPoint::GRAPHICS, o.layout, 0, &o.sets, &[]);
        }
        let p = ShadowPush { centre_extent, light_index, _pad: [0; 3] };
        push(o.core(), cb, o.layout, vk::ShaderStageFlags::VERTEX, &p);
    }

    /// The sun's depth map (light `light_index` of the light buffer) at `res` x `res`.
    /// What the pass's shaders read (the light records; the meshes' vertex and index buffers,
    /// uploaded at set-up, are not tracked), for `sync::Tracker`.
    pub fn reads(&self) -> &[(crate::passes::sync::Resource, crate::passes::sync::Use)] {
        self.objects.reads(0)
    }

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
        self.bind(cb, SINGLE, centre_extent, light_index);
        let draws = self.draw_meshes(cb, scene, 1);
        // SAFETY: ends the pass begun above on `cb`.
        unsafe { self.objects.core().cmd_end_rendering(cb) };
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
                self.bind(cb, LAYERED, centre_extent, first);
                let draws = self.draw_meshes(cb, scene, count);
                // SAFETY: ends the pass begun above on `cb`.
                unsafe { self.objects.core().cmd_end_rendering(cb) };
                BatchCost { draws, passes: 1, layers: count as u64 }
            }
            ShadowPath::PerLayer => {
                let mut cost = BatchCost::default();
                for i in 0..count {
                    self.begin(cb, array.layer_views[i as usize], res, 1);
                    self.bind(cb, SINGLE, centre_extent, first + i);
                    cost.draws += self.draw_meshes(cb, scene, 1);
                    // SAFETY: ends the pass begun above on `cb`.
                    unsafe { self.objects.core().cmd_end_rendering(cb) };
                    cost.passes += 1;
                }
                cost.layers = count as u64;
                cost
            }
        }
    }
}
