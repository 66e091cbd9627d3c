//! Object insertion pass: visibilities of the after-view G-buffer (scene + object) from the
//! scene's cached shadow maps combined with maps of the object alone (`insert_visibility.frag`).

use super::{Binding, PassObjects, SamplerKind};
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

/// Owns its Vulkan objects through `PassObjects` (one pipeline, one set, the nearest and
/// compare samplers).
pub struct InsertionPass {
    objects: PassObjects,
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
        ];
        let (img, buf, smp) =
            (vk::DescriptorType::SAMPLED_IMAGE, vk::DescriptorType::STORAGE_BUFFER, vk::DescriptorType::SAMPLER);
        let frag = vk::ShaderStageFlags::FRAGMENT;
        o.sets(frag, &[img, img, img, img, img, buf, smp, smp, img, img], &[set])?;
        o.layout(frag, std::mem::size_of::<InsertPush>())?;
        o.fullscreen_pipeline(
            crate::shaders::INSERT_VISIBILITY_FRAG.1,
            &[<InsertVisibility as Texel>::FORMAT; 2],
            false,
        )?;
        Ok(InsertionPass { objects: o })
    }

    /// What the pass reads (its set), for `sync::Tracker`.
    pub fn reads(&self) -> &[(crate::passes::sync::Resource, crate::passes::sync::Use)] {
        self.objects.reads(0)
    }

    pub fn record(&self, cb: vk::CommandBuffer, vis0: &PoolImage, vis1: &PoolImage, p: &InsertPush) {
        let o = &self.objects;
        super::record_fullscreen(o.core(), cb, o.pipelines[0], o.layout, o.sets[0], &[vis0, vis1], true, p);
    }
}
