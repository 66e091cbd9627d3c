//! Fullscreen passes over the digital view's G-buffer:
//! - sun shadow: `s` per pixel from the sun's depth map;
//! - sky visibility: one batch of hemisphere lights added into `c` (additive blending); under a
//!   shaped sky, optionally with red's and blue's shapes into two more targets in the same pass;
//! - camera view: the synthetic camera radiance from reference-fidelity `s` and `c`.
//!
//! One descriptor-set layout serves all four pipelines; there is one set per fidelity (the digital view's
//! `s`/`c` and the camera view's reference `s`/`c`).

use super::{Binding, PassObjects, SamplerKind};
use crate::formats::{Radiance, SkyVisibility, Texel};
use crate::pool::PoolImage;
use crate::vk::VulkanCore;
use ash::vk;
use std::sync::Arc;

/// Push constants of the fullscreen passes (layout of `common_fullscreen.glsl`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct FullscreenPush {
    pub centre_extent: [f32; 4],
    /// x: uv scale (rendered res / map res), y: normal offset (world units), z: depth bias.
    pub shadow: [f32; 4],
    /// x: first light index, y: lights in this batch.
    pub batch: [u32; 4],
    /// x: sky weight per light (2/N).
    pub weight: [f32; 4],
    pub la: [f32; 4],
    pub ld: [f32; 4],
    pub sun_dir: [f32; 4],
}

/// The images one descriptor set binds.
pub struct FullscreenInputs<'a> {
    pub albedo: &'a PoolImage,
    pub normal: &'a PoolImage,
    pub position: &'a PoolImage,
    pub sun_map: &'a PoolImage,
    pub hemisphere_maps: &'a PoolImage,
    pub lights: vk::Buffer,
    pub sun_shadow: &'a PoolImage,
    pub sky_visibility: &'a PoolImage,
}

/// Owns its Vulkan objects through `PassObjects` (pipelines: sun shadow, sky visibility, its three-channel form,
/// camera view; one set per fidelity; the nearest and compare samplers).
pub struct FullscreenPasses {
    objects: PassObjects,
}

const SUN_SHADOW: usize = 0;
const SKY_VISIBILITY: usize = 1;
const CAMERA_VIEW: usize = 2;
const SKY_VISIBILITY_RGB: usize = 3;

impl FullscreenPasses {
    /// One descriptor set per entry of `inputs` (index = fidelity slot).
    pub fn new(core: Arc<VulkanCore>, inputs: &[FullscreenInputs<'_>]) -> Result<Self, vk::Result> {
        let mut o = PassObjects::new(core.clone());
        let nearest = o.sampler(SamplerKind::Nearest)?;
        let compare = o.sampler(SamplerKind::Compare)?;
        // The layout of common_fullscreen.glsl.
        let sets: Vec<Vec<Binding<'_>>> = inputs
            .iter()
            .map(|i| {
                vec![
                    Binding::Image(i.albedo),
                    Binding::Image(i.normal),
                    Binding::Image(i.position),
                    Binding::Image(i.sun_map),
                    Binding::Image(i.hemisphere_maps),
                    Binding::Storage(i.lights),
                    Binding::Image(i.sun_shadow),
                    Binding::Image(i.sky_visibility),
                    Binding::Sampler(nearest),
                    Binding::Sampler(compare),
                ]
            })
            .collect();
        let (img, buf, smp) =
            (vk::DescriptorType::SAMPLED_IMAGE, vk::DescriptorType::STORAGE_BUFFER, vk::DescriptorType::SAMPLER);
        let frag = vk::ShaderStageFlags::FRAGMENT;
        o.sets(frag, &[img, img, img, img, img, buf, img, img, smp, smp], &sets)?;
        o.layout(frag, std::mem::size_of::<FullscreenPush>())?;
        // In the order SUN_SHADOW, SKY_VISIBILITY, CAMERA_VIEW, SKY_VISIBILITY_RGB.
        let vis = <SkyVisibility as Texel>::FORMAT; // s and c alike
        o.fullscreen_pipeline(crate::shaders::SUN_SHADOW_FRAG.1, &[vis], false)?;
        o.fullscreen_pipeline(crate::shaders::SKY_VISIBILITY_FRAG.1, &[vis], true)?;
        o.fullscreen_pipeline(crate::shaders::CAMERA_VIEW_FRAG.1, &[<Radiance as Texel>::FORMAT], false)?;
        o.fullscreen_pipeline(crate::shaders::SKY_VISIBILITY_RGB_FRAG.1, &[vis, vis, vis], true)?;
        Ok(FullscreenPasses { objects: o })
    }

    fn run(
        &self,
        cb: vk::CommandBuffer,
        pipeline: usize,
        slot: usize,
        targets: &[&PoolImage],
        clear: bool,
        p: &FullscreenPush,
    ) {
        let o = &self.objects;
        super::record_fullscreen(o.core(), cb, o.pipelines[pipeline], o.layout, o.sets[slot], targets, clear, p);
    }

    /// What the passes of fidelity `slot` read (its set), for `sync::Tracker`.
    pub fn reads(&self, slot: usize) -> &[(crate::passes::sync::Resource, crate::passes::sync::Use)] {
        self.objects.reads(slot)
    }

    pub fn record_sun_shadow(&self, cb: vk::CommandBuffer, slot: usize, target: &PoolImage, p: &FullscreenPush) {
        self.run(cb, SUN_SHADOW, slot, &[target], true, p);
    }

    /// Adds one batch into `target`; `first_batch` clears it first.
    pub fn record_sky_batch(
        &self,
        cb: vk::CommandBuffer,
        slot: usize,
        target: &PoolImage,
        first_batch: bool,
        p: &FullscreenPush,
    ) {
        self.run(cb, SKY_VISIBILITY, slot, &[target], first_batch, p);
    }

    /// Adds one batch under a shaped sky's three channel shapes (`ShapeChannel::GreenRedBlue`
    /// light records) into `[c (green's), red's, blue's]`; `first_batch` clears them first.
    pub fn record_sky_batch_rgb(
        &self,
        cb: vk::CommandBuffer,
        slot: usize,
        targets: [&PoolImage; 3],
        first_batch: bool,
        p: &FullscreenPush,
    ) {
        self.run(cb, SKY_VISIBILITY_RGB, slot, &targets, first_batch, p);
    }

    pub fn record_camera_view(&self, cb: vk::CommandBuffer, slot: usize, target: &PoolImage, p: &FullscreenPush) {
        self.run(cb, CAMERA_VIEW, slot, &[target], true, p);
    }
}
