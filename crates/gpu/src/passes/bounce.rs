//! Bounce light (issue 17): the twin as seen from M directions spread over the whole sphere
//! (the bounce maps, `bounce_surfel.*`, one layered draw per mesh; layer M is the sun), then
//! the light its surfaces reflect, bounce after bounce, on the maps' texels, and gathered at
//! any set of points (`bounce_gather.comp`). See `renderer::bounce` for the method and its
//! approximations.
//!
//! Owns its Vulkan objects through two `PassObjects` (the maps' graphics pipeline with one set
//! per material; the compute pipeline with one set), dropped in declaration order.

use super::{graphics_pipeline, push, set_viewport, Binding, PassObjects, PipelineDesc, SamplerKind};
use crate::gpu_scene::GpuScene;
use crate::pool::{ImagePool, PoolImage};
use crate::vk::VulkanCore;
use ash::vk;
use std::sync::Arc;

/// The bounce maps' colour format (albedo, normal): half floats halve the maps' memory, and
/// both are far inside half precision.
pub const BOUNCE_MAP_FORMAT: vk::Format = vk::Format::R16G16B16A16_SFLOAT;
/// The most bounce directions (`BounceConfig::check`'s bound).
pub const MAX_BOUNCE_DIRECTIONS: u32 = 1024;
/// Bytes of the gather's uniform block of direction records (`bounce_gather.comp`'s
/// `Directions`): the most directions and the sun, 48 bytes each.
pub const BOUNCE_DIRECTIONS_BYTES: u64 = (MAX_BOUNCE_DIRECTIONS as u64 + 1) * 48;
/// The most extra skies a bake carries beside its sky and the sun (`bounce_gather.comp`'s
/// `MAX_EXTRA`; photo mode's `--sky auto` candidates).
pub const MAX_EXTRA_SKIES: usize = 5;
/// Bytes of the extra skies' weights (`ExtraSkies`: two vec4 a direction record).
pub const EXTRA_SKY_WEIGHTS_BYTES: u64 = (MAX_BOUNCE_DIRECTIONS as u64 + 1) * 32;

const SURFEL_STAGES: vk::ShaderStageFlags =
    vk::ShaderStageFlags::from_raw(vk::ShaderStageFlags::VERTEX.as_raw() | vk::ShaderStageFlags::FRAGMENT.as_raw());

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct SurfelPush {
    centre_extent: [f32; 4],
    colour: [f32; 4],
    /// x: the first layer of this mesh set's maps.
    layer: [u32; 4],
}

/// `bounce_gather.comp`'s push constants.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct GatherPush {
    pub centre_extent: [f32; 4],
    /// mode (0 direct, 1 iterate, 2 gather, 3 probe, 4 gather orders, 5 surfel starts), M, R, points.
    pub params: [u32; 4],
    /// input (0 R0, 1 T_a, 2 T_b), output (1 T_a, 2 T_b), sun up (`SUN_FROM_RAYS`: up, and the
    /// surfels' `s` from the sun bits), the object's first layer (0: no object maps).
    pub io: [u32; 4],
    /// 4/M, normal offset (world), depth bias, a shadow ray's start off its surfel (world).
    pub f: [f32; 4],
    pub sun_dir: [f32; 4],
    /// Part of the work (the real-time loop spreads a refresh over frames): texel modes the
    /// surfel layers x .. x + y, gather the points x .. x + y, written at z + point.
    pub range: [u32; 4],
}

pub const MODE_DIRECT: u32 = 0;
pub const MODE_ITERATE: u32 = 1;
pub const MODE_GATHER: u32 = 2;
pub const MODE_PROBE: u32 = 3;
/// The gathers of orders 1..K (2 or 3) at once: one occluder lookup a direction for all.
pub const MODE_GATHER_ORDERS: u32 = 4;
/// Where each surfel's shadow ray starts (the surfel starts buffer), for a ray cast on the CPU.
pub const MODE_SURFEL_STARTS: u32 = 5;
/// `io.z` of the direct mode: the sun is up and the surfels' `s` are the sun bits' (a ray cast).
pub const SUN_FROM_RAYS: u32 = 2;

/// What the pass reads and writes (pool images and buffers).
pub struct BounceInputs<'a> {
    pub albedo: &'a PoolImage,
    pub normal: &'a PoolImage,
    pub depth: &'a PoolImage,
    pub directions: vk::Buffer,
    pub direct: vk::Buffer,
    pub transport_a: vk::Buffer,
    pub transport_b: vk::Buffer,
    pub points: vk::Buffer,
    pub gathered: vk::Buffer,
    /// The extra skies' weights (`EXTRA_SKY_WEIGHTS_BYTES`, bound whole).
    pub extra_skies: vk::Buffer,
    /// A vec4 per texel: where its shadow ray starts (`MODE_SURFEL_STARTS` writes it).
    pub surfel_starts: vk::Buffer,
    /// A bit per texel: its surfel sees the sun (the ray cast's; the direct mode reads it).
    pub sun_bits: vk::Buffer,
}

pub struct BouncePass {
    maps: PassObjects,
    gather: PassObjects,
}

impl BouncePass {
    /// `scenes`: the mesh sets drawn into the maps (the scene's, then an object's), one
    /// descriptor set per material of each, in that order; `extra_skies`: the skies the
    /// compute pipeline carries beside the sky and the sun (0..=`MAX_EXTRA_SKIES`).
    pub fn new(
        core: Arc<VulkanCore>,
        pool: &ImagePool,
        scenes: &[&GpuScene],
        inp: &BounceInputs<'_>,
        extra_skies: u32,
    ) -> Result<Self, vk::Result> {
        let mut maps = PassObjects::new(core.clone());
        let repeat = maps.sampler(SamplerKind::Repeat)?;
        let sets: Vec<Vec<Binding<'_>>> = scenes
            .iter()
            .flat_map(|s| &s.materials)
            .map(|m| {
                vec![
                    Binding::Texture(pool.image(m.texture)),
                    Binding::Sampler(repeat),
                    Binding::Storage(inp.directions),
                ]
            })
            .collect();
        let types =
            [vk::DescriptorType::SAMPLED_IMAGE, vk::DescriptorType::SAMPLER, vk::DescriptorType::STORAGE_BUFFER];
        maps.sets(SURFEL_STAGES, &types, &sets)?;
        maps.layout(SURFEL_STAGES, std::mem::size_of::<SurfelPush>())?;
        let vs = maps.module(crate::shaders::BOUNCE_SURFEL_VERT.1)?;
        let fs = maps.module(crate::shaders::BOUNCE_SURFEL_FRAG.1)?;
        let pipeline = graphics_pipeline(
            &core,
            &PipelineDesc {
                vert: vs,
                frag: Some(fs),
                layout: maps.layout,
                colour_formats: &[BOUNCE_MAP_FORMAT, BOUNCE_MAP_FORMAT],
                depth_format: Some(crate::formats::DEPTH),
                vertex_stride: std::mem::size_of::<sunsky_io::scene::Vertex>() as u32,
                attributes: &crate::formats::VERTEX_ATTRIBUTES,
                additive: false,
            },
        )?;
        maps.keep(pipeline);

        let mut gather = PassObjects::new(core);
        let nearest = gather.sampler(SamplerKind::Nearest)?;
        let set = vec![
            Binding::Image(inp.albedo),
            Binding::Image(inp.normal),
            Binding::Image(inp.depth),
            Binding::Sampler(nearest),
            Binding::Uniform { buffer: inp.directions, range: BOUNCE_DIRECTIONS_BYTES },
            Binding::Storage(inp.direct),
            Binding::Storage(inp.transport_a),
            Binding::Storage(inp.transport_b),
            Binding::Storage(inp.points),
            Binding::Storage(inp.gathered),
            Binding::Uniform { buffer: inp.extra_skies, range: EXTRA_SKY_WEIGHTS_BYTES },
            Binding::Storage(inp.surfel_starts),
            Binding::Storage(inp.sun_bits),
        ];
        let (img, buf, smp) =
            (vk::DescriptorType::SAMPLED_IMAGE, vk::DescriptorType::STORAGE_BUFFER, vk::DescriptorType::SAMPLER);
        let stage = vk::ShaderStageFlags::COMPUTE;
        let dirs = vk::DescriptorType::UNIFORM_BUFFER;
        gather.sets(stage, &[img, img, img, smp, dirs, buf, buf, buf, buf, buf, dirs, buf, buf], &[set])?;
        gather.layout(stage, std::mem::size_of::<GatherPush>())?;
        let module = gather.module(crate::shaders::BOUNCE_GATHER_COMP.1)?;
        // The extra skies a specialisation constant (`EXTRA`): without, their code compiles away.
        assert!(extra_skies as usize <= MAX_EXTRA_SKIES, "at most {MAX_EXTRA_SKIES} extra skies");
        gather.compute_pipeline_with(module, &[extra_skies])?;
        Ok(BouncePass { maps, gather })
    }

    /// The bounce maps: `directions` directions (the records of the directions buffer) of
    /// each mesh set of `scenes` (as given to `new`) into the layers of `albedo`, `normal` and
    /// `depth` from `directions * k` for the k-th set, `res` x `res`. Returns the draws.
    /// With `sun_only`, only each set's last layer (the sun's) is cleared and re-rendered, the
    /// other layers kept (a moving sun leaves the M directions' maps as they are).
    /// What the maps pass's shaders read (the directions, each material's texture), for
    /// `sync::Tracker`: every set's reads.
    pub fn maps_reads(&self) -> &[(crate::passes::sync::Resource, crate::passes::sync::Use)] {
        self.maps.reads_all()
    }

    pub fn record_maps(
        &self,
        cb: vk::CommandBuffer,
        scenes: &[&GpuScene],
        t: (&PoolImage, &PoolImage, &PoolImage),
        directions: u32,
        centre_extent: [f32; 4],
        sun_only: bool,
    ) -> u64 {
        let layers = directions * scenes.len() as u32;
        let load = if sun_only { vk::AttachmentLoadOp::LOAD } else { vk::AttachmentLoadOp::CLEAR };
        let (albedo, normal, depth) = t;
        let res = albedo.desc.width;
        let zero = vk::ClearValue { color: vk::ClearColorValue { float32: [0.0; 4] } };
        let colour = |img: &PoolImage| {
            vk::RenderingAttachmentInfo::default()
                .image_view(img.view)
                .image_layout(vk::ImageLayout::GENERAL)
                .load_op(load)
                .store_op(vk::AttachmentStoreOp::STORE)
                .clear_value(zero)
        };
        let colours = [colour(albedo), colour(normal)];
        let depth_att = vk::RenderingAttachmentInfo::default()
            .image_view(depth.view)
            .image_layout(vk::ImageLayout::GENERAL)
            .load_op(load)
            .store_op(vk::AttachmentStoreOp::STORE)
            .clear_value(vk::ClearValue { depth_stencil: vk::ClearDepthStencilValue { depth: 1.0, stencil: 0 } });
        let info = vk::RenderingInfo::default()
            .render_area(vk::Rect2D {
                offset: vk::Offset2D::default(),
                extent: vk::Extent2D { width: res, height: res },
            })
            .layer_count(layers)
            .color_attachments(&colours)
            .depth_attachment(&depth_att);
        let (o, core) = (&self.maps, self.maps.core());
        let d = &core.device;
        // SAFETY: `cb` is recording outside a pass (this function's caller records it from a ring);
        // the attachments are this pass's live pool images, in GENERAL layout since set-up.
        unsafe { core.cmd_begin_rendering(cb, &info) };
        set_viewport(core, cb, res, res);
        if sun_only {
            let whole =
                vk::Rect2D { offset: vk::Offset2D::default(), extent: vk::Extent2D { width: res, height: res } };
            let rects: Vec<vk::ClearRect> = (0..scenes.len() as u32)
                .map(|k| vk::ClearRect {
                    rect: whole,
                    base_array_layer: directions * k + directions - 1,
                    layer_count: 1,
                })
                .collect();
            let clears = [
                vk::ClearAttachment {
                    aspect_mask: vk::ImageAspectFlags::COLOR,
                    color_attachment: 0,
                    clear_value: zero,
                },
                vk::ClearAttachment {
                    aspect_mask: vk::ImageAspectFlags::COLOR,
                    color_attachment: 1,
                    clear_value: zero,
                },
                vk::ClearAttachment {
                    aspect_mask: vk::ImageAspectFlags::DEPTH,
                    color_attachment: 0,
                    clear_value: depth_att.clear_value,
                },
            ];
            // SAFETY: inside the pass begun above; the rects lie within its area and layers.
            unsafe { d.cmd_clear_attachments(cb, &clears, &rects) };
        }
        let (first, count) = if sun_only { (directions - 1, 1) } else { (0, directions) };
        // SAFETY: `cb` is recording inside the pass begun above; the pipeline is live.
        unsafe { d.cmd_bind_pipeline(cb, vk::PipelineBindPoint::GRAPHICS, o.pipelines[0]) };
        let (mut first_set, mut draws) = (0usize, 0u64);
        for (k, scene) in scenes.iter().enumerate() {
            // SAFETY: `cb` is recording inside the pass; the scene's buffers are live pool buffers.
            unsafe {
                d.cmd_bind_vertex_buffers(cb, 0, &[scene.vertex_buffer], &[0]);
                d.cmd_bind_index_buffer(cb, scene.index_buffer, 0, vk::IndexType::UINT32);
            }
            for m in &scene.draws {
                let mat = &scene.materials[m.material];
                let set = [o.sets[first_set + m.material]];
                // SAFETY: the material's set was made with this pass's layout.
                unsafe { d.cmd_bind_descriptor_sets(cb, vk::PipelineBindPoint::GRAPHICS, o.layout, 0, &set, &[]) };
                let p = SurfelPush {
                    centre_extent,
                    colour: [mat.colour[0], mat.colour[1], mat.colour[2], 1.0],
                    layer: [directions * k as u32, 0, 0, 0],
                };
                push(core, cb, o.layout, SURFEL_STAGES, &p);
                // SAFETY: inside the pass begun above, with this pass's pipeline and set, and the
                // scene's vertex and index buffers (uploaded with exactly these ranges) bound.
                unsafe { core.cmd_draw_indexed_from(cb, m.index_count, count, first, m.first_index, m.vertex_offset) };
            }
            first_set += scene.materials.len();
            draws += scene.draws.len() as u64;
        }
        // SAFETY: ends the pass begun above on `cb`.
        unsafe { core.cmd_end_rendering(cb) };
        draws
    }

    /// One dispatch of `bounce_gather.comp`: over the maps' texels (modes direct, iterate
    /// and surfel starts), or over `p.params[3]` points (gather).
    pub fn record_gather(&self, cb: vk::CommandBuffer, p: &GatherPush) {
        let o = &self.gather;
        let d = &o.core().device;
        // SAFETY: `cb` is recording outside any rendering pass; the pipeline and set were made
        // with this pass's layout.
        unsafe {
            d.cmd_bind_pipeline(cb, vk::PipelineBindPoint::COMPUTE, o.pipelines[0]);
            d.cmd_bind_descriptor_sets(cb, vk::PipelineBindPoint::COMPUTE, o.layout, 0, &o.sets, &[]);
        }
        push(o.core(), cb, o.layout, vk::ShaderStageFlags::COMPUTE, p);
        let [mode, _, r, _] = p.params;
        let count = p.range[1];
        if mode == MODE_PROBE {
            // SAFETY: `cb` is recording outside a pass, with this pass's compute pipeline, set and
            // push constants bound.
            unsafe { o.core().cmd_dispatch(cb, p.params[1].div_ceil(64), 1, 1) };
        } else if mode == MODE_GATHER || mode == MODE_GATHER_ORDERS {
            let groups = count.div_ceil(64).max(1);
            let x = groups.min(65535);
            // SAFETY: `cb` is recording outside a pass, with this pass's compute pipeline, set and
            // push constants bound.
            unsafe { o.core().cmd_dispatch(cb, x, groups.div_ceil(x), 1) };
        } else {
            // `count` surfel layers from range.x (the shader skips the suns').
            // SAFETY: `cb` is recording outside a pass, with this pass's compute pipeline, set and
            // push constants bound.
            unsafe { o.core().cmd_dispatch(cb, (r * r).div_ceil(64), count.max(1), 1) };
        }
    }
}
