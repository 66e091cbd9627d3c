//! Real-time composite pass (`composite.frag`): the camera view with the inserted object shaded
//! by the newest light estimate and the scene's pixels scaled by the after/before irradiance
//! ratio, into the frame image, with the bounce light of the loop's cache when it has one.
//!
//! Owns its Vulkan objects through `PassObjects` (pipeline, layout, set, sampler, modules,
//! dropped in that order).

use super::{Binding, PassObjects, SamplerKind};
use crate::formats::{Frame, Texel};
use crate::pool::PoolImage;
use crate::vk::VulkanCore;
use ash::vk;
use std::sync::Arc;

/// Push constants of `composite.frag`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct CompositePush {
    /// Estimated La (rgb); w = 1 when an estimate exists (else the camera view passes through).
    pub la: [f32; 4],
    pub ld: [f32; 4],
    /// Unit vector to the sun; w: E_before below this counts as zero (additive rule).
    pub sun_dir: [f32; 4],
    /// x: 1 with bounce light, y: first point of the halves in use, z: image width, w: sun up.
    pub bounce: [u32; 4],
}

pub struct CompositeInputs<'a> {
    /// The camera views a frame may have rendered into: one descriptor set each, in this order
    /// (`record`'s `radiance`): the views' own target, then each zero-copy capture slot's.
    pub radiance: Vec<&'a PoolImage>,
    pub after_albedo: &'a PoolImage,
    pub after_normal: &'a PoolImage,
    /// Insertion visibilities with the cached c (z: before, w: after).
    pub sky_vis: &'a PoolImage,
    /// This frame's sun visibilities (x: before, y: after).
    pub sun_vis: &'a PoolImage,
    /// Bounce light per point (sky, sun as vec4 pairs), without and with the object
    /// (`renderer::loop_bounce`; any small buffer when the loop has none).
    pub bounce_before: vk::Buffer,
    pub bounce_after: vk::Buffer,
}

pub struct CompositePass {
    objects: PassObjects,
}

impl CompositePass {
    pub fn new(core: Arc<VulkanCore>, inp: &CompositeInputs<'_>) -> Result<Self, vk::Result> {
        let mut o = PassObjects::new(core.clone());
        let nearest = o.sampler(SamplerKind::Nearest)?;
        // The layout of composite.frag, one set per camera view it may sample.
        let sets: Vec<Vec<Binding>> = inp
            .radiance
            .iter()
            .map(|&radiance| {
                vec![
                    Binding::Image(radiance),
                    Binding::Image(inp.after_albedo),
                    Binding::Image(inp.after_normal),
                    Binding::Image(inp.sky_vis),
                    Binding::Image(inp.sun_vis),
                    Binding::Sampler(nearest),
                    Binding::Storage(inp.bounce_before),
                    Binding::Storage(inp.bounce_after),
                ]
            })
            .collect();
        let (img, smp, buf) =
            (vk::DescriptorType::SAMPLED_IMAGE, vk::DescriptorType::SAMPLER, vk::DescriptorType::STORAGE_BUFFER);
        let frag = vk::ShaderStageFlags::FRAGMENT;
        o.sets(frag, &[img, img, img, img, img, smp, buf, buf], &sets)?;
        o.layout(frag, std::mem::size_of::<CompositePush>())?;
        o.fullscreen_pipeline(crate::shaders::COMPOSITE_FRAG.1, &[<Frame as Texel>::FORMAT], false)?;
        Ok(CompositePass { objects: o })
    }

    /// What the composite sampling camera view `radiance` reads (that set), for `sync::Tracker`.
    pub fn reads(&self, radiance: usize) -> &[(crate::passes::sync::Resource, crate::passes::sync::Use)] {
        self.objects.reads(radiance)
    }

    /// The composite into `frame`, sampling camera view `radiance` (an index of
    /// `CompositeInputs::radiance`).
    pub fn record(&self, cb: vk::CommandBuffer, frame: &PoolImage, radiance: usize, p: &CompositePush) {
        let o = &self.objects;
        super::record_fullscreen(o.core(), cb, o.pipelines[0], o.layout, o.sets[radiance], None, &[frame], true, p);
    }
}
