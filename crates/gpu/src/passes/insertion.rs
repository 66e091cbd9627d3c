//! Object insertion pass: visibilities of the after-view G-buffer (scene + object) from the
//! scene's cached shadow maps combined with maps of the object alone (`insert_visibility.frag`).

use super::{Binding, PassObjects, SamplerKind};
use crate::formats::{InsertVisibility, Texel};
use crate::pool::PoolImage;
use crate::vk::VulkanCore;
use ash::vk;
use std::sync::Arc;

/// Push constants: the fullscreen passes' block (the shader reads its first four vec4s; `record`
/// sets `batch`'s first light, count and window and `shadow.w` for each draw).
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

/// Owns its Vulkan objects through `PassObjects` (one pipeline, one set, the nearest and
/// compare samplers).
pub struct InsertionPass {
    objects: PassObjects,
    /// `fullscreen::window_step` of the device.
    window_step: u32,
}

impl InsertionPass {
    pub fn new(core: Arc<VulkanCore>, inp: &InsertInputs<'_>) -> Result<Self, vk::Result> {
        let mut o = PassObjects::new(core.clone());
        let nearest = o.sampler(SamplerKind::Nearest)?;
        let compare = o.sampler(SamplerKind::Compare)?;
        // The layout of insert_visibility.frag.
        let set = vec![
            Binding::Image(inp.albedo),
            Binding::Image(inp.normal),
            Binding::Image(inp.position),
            Binding::Image(inp.scene_maps),
            Binding::Image(inp.object_maps),
            Binding::Storage(inp.lights),
            Binding::Sampler(nearest),
            Binding::Sampler(compare),
            Binding::Image(inp.scene_sun),
            Binding::Image(inp.object_sun),
            Binding::UniformWindow { buffer: inp.lights, range: super::fullscreen::LIGHT_WINDOW_BYTES },
        ];
        let (img, buf, smp) =
            (vk::DescriptorType::SAMPLED_IMAGE, vk::DescriptorType::STORAGE_BUFFER, vk::DescriptorType::SAMPLER);
        let frag = vk::ShaderStageFlags::FRAGMENT;
        let window = vk::DescriptorType::UNIFORM_BUFFER_DYNAMIC;
        o.sets(frag, &[img, img, img, img, img, buf, smp, smp, img, img, window], &[set])?;
        o.layout(frag, std::mem::size_of::<InsertPush>())?;
        o.fullscreen_pipeline(
            crate::shaders::INSERT_VISIBILITY_FRAG.1,
            &[<InsertVisibility as Texel>::FORMAT; 2],
            true,
        )?;
        Ok(InsertionPass { objects: o, window_step: super::fullscreen::window_step(&core) })
    }

    /// What the pass reads (its set), for `sync::Tracker`.
    pub fn reads(&self) -> &[(crate::passes::sync::Resource, crate::passes::sync::Use)] {
        self.objects.reads(0)
    }

    /// The visibilities of `lights` hemisphere lights (records 1..=lights) and the sun's record
    /// `sun` into `vis0` and `vis1`, in one rendering instance: a draw a light window
    /// (`fullscreen::window_draws`; with no lights one draw, the sun's), added up by blending
    /// onto the cleared targets; the first draw also writes the sun's terms.
    pub fn record(
        &self,
        cb: vk::CommandBuffer,
        vis0: &PoolImage,
        vis1: &PoolImage,
        lights: u32,
        sun: u32,
        p: &InsertPush,
    ) {
        let o = &self.objects;
        let sun_only = (lights == 0).then_some((0, 1, 0));
        let windows = super::fullscreen::window_draws(1, lights, self.window_step);
        let draws = sun_only.into_iter().chain(windows).map(|(window, first, n)| {
            let q = InsertPush {
                batch: [first, n, window, sun],
                shadow: [p.shadow[0], p.shadow[1], p.shadow[2], if first == 1 { 1.0 } else { 0.0 }],
                weight: [p.weight[0], p.weight[1], p.weight[2], lights as f32],
                ..*p
            };
            (Some(super::fullscreen::window_offset(window)), q)
        });
        super::record_fullscreen_draws(o.core(), cb, o.pipelines[0], o.layout, o.sets[0], &[vis0, vis1], true, draws);
    }
}
