//! The real-time loop's camera-view bounce light (`camera_bounce.frag`): rho/pi (La b_sky +
//! Ld b_sun) from the loop's bounce cache, added onto the camera view's direct light.
//!
//! Owns its Vulkan objects through `PassObjects` (pipeline, layout, set, sampler, modules,
//! dropped in that order).

use super::{Binding, PassObjects, SamplerKind};
use crate::formats::{Radiance, Texel};
use crate::pool::PoolImage;
use crate::vk::VulkanCore;
use ash::vk;
use std::sync::Arc;

/// Push constants of `camera_bounce.frag`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct CameraBouncePush {
    /// The true La and Ld (rgb).
    pub la: [f32; 4],
    pub ld: [f32; 4],
    /// x: first point of the half in use, y: image width, z: sun up.
    pub at: [u32; 4],
}

pub struct CameraBounceInputs<'a> {
    pub albedo: &'a PoolImage,
    pub normal: &'a PoolImage,
    /// The scene's bounce light per digital-view pixel (sky, sun as vec4 pairs).
    pub bounce: vk::Buffer,
}

pub struct CameraBouncePass {
    objects: PassObjects,
}

impl CameraBouncePass {
    pub fn new(core: Arc<VulkanCore>, inp: &CameraBounceInputs<'_>) -> Result<Self, vk::Result> {
        let mut o = PassObjects::new(core);
        let nearest = o.sampler(SamplerKind::Nearest)?;
        let set = vec![
            Binding::Image(inp.albedo),
            Binding::Image(inp.normal),
            Binding::Sampler(nearest),
            Binding::Storage(inp.bounce),
        ];
        let (img, smp, buf) =
            (vk::DescriptorType::SAMPLED_IMAGE, vk::DescriptorType::SAMPLER, vk::DescriptorType::STORAGE_BUFFER);
        let frag = vk::ShaderStageFlags::FRAGMENT;
        o.sets(frag, &[img, img, smp, buf], &[set])?;
        o.layout(frag, std::mem::size_of::<CameraBouncePush>())?;
        o.fullscreen_pipeline(crate::shaders::CAMERA_BOUNCE_FRAG.1, &[<Radiance as Texel>::FORMAT], true)?;
        Ok(CameraBouncePass { objects: o })
    }

    /// Adds the bounce light onto `radiance` (the camera view, already rendered).
    /// What the pass reads (its set), for `sync::Tracker`.
    pub fn reads(&self) -> &[(crate::passes::sync::Resource, crate::passes::sync::Use)] {
        self.objects.reads(0)
    }

    pub fn record(&self, cb: vk::CommandBuffer, radiance: &PoolImage, p: &CameraBouncePush) {
        let o = &self.objects;
        super::record_fullscreen(o.core(), cb, o.pipelines[0], o.layout, o.sets[0], None, &[radiance], false, p);
    }
}
