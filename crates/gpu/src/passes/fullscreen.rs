//! Fullscreen passes over the digital view's G-buffer:
//! - sun shadow: `s` per pixel from the sun's depth map;
//! - sky visibility: one batch of hemisphere lights added into `c` (additive blending); under a
//!   shaped sky, optionally with red's and blue's shapes into two more targets in the same pass;
//! - camera view: the synthetic camera radiance from reference-fidelity `s` and `c`.
//!
//! One descriptor-set layout serves all four pipelines; there is one set per fidelity (the digital view's
//! `s`/`c` and the camera view's reference `s`/`c`).
//!
//! The sky passes read their batch's light records through a window of [`LIGHT_WINDOW`] records
//! into the light buffer, a uniform buffer at a dynamic offset: lavapipe gathers uniform loads
//! but loads storage buffers one lane at a time, and those loads were 5/6 of the pass
//! (docs/photo-speed.md). The sun's record is read once a pixel, from the storage binding.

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
    /// x: first light index, y: lights in this draw, z: the light window's first record (set
    /// by `record_sky_batch`), w: the draw's first layer in the batch's maps (the insertion
    /// pass: the sun's record, `insertion::InsertionPass::record`).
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
    /// A window may start at every `window_step`-th record (the device's dynamic-offset
    /// alignment, in whole records).
    window_step: u32,
}

/// Light records a sky pass's window holds (`common_fullscreen.glsl`'s `LightWindow`):
/// 48 KiB, within every desktop and mobile device's uniform range (the context checks it).
pub const LIGHT_WINDOW: u32 = 1024;
/// Bytes of one light record (`common_light.glsl`'s `Light`).
const LIGHT_RECORD: u64 = 48;
/// Bytes of the light window.
pub const LIGHT_WINDOW_BYTES: u64 = LIGHT_WINDOW as u64 * LIGHT_RECORD;

/// Where a light window may start: every this many records (the smallest whole number of
/// records that is a multiple of the device's dynamic-offset alignment).
pub fn window_step(core: &VulkanCore) -> u32 {
    let align = core.limits.min_uniform_buffer_offset_alignment.max(1);
    (1..=align).find(|k| (k * LIGHT_RECORD).is_multiple_of(align)).unwrap_or(align) as u32
}

/// The dynamic offset of a window that starts at record `window`.
pub fn window_offset(window: u32) -> u32 {
    (window as u64 * LIGHT_RECORD) as u32
}

/// The draws of `count` lights from record `first`, each within one window:
/// (window's first record, draw's first light, its lights). Allocates nothing (the loop records
/// it every frame).
pub fn window_draws(first: u32, count: u32, step: u32) -> impl Iterator<Item = (u32, u32, u32)> {
    let step = step.clamp(1, LIGHT_WINDOW);
    let most = LIGHT_WINDOW + 1 - step;
    (0..count.div_ceil(most)).map(move |k| {
        let at = first + k * most;
        (at - at % step, at, (count - k * most).min(most))
    })
}

/// The set of `common_fullscreen.glsl` (bindings 0-10) over `i`'s images and light buffer.
pub(super) fn bindings<'a>(i: &FullscreenInputs<'a>, nearest: vk::Sampler, compare: vk::Sampler) -> Vec<Binding<'a>> {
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
        Binding::UniformWindow { buffer: i.lights, range: LIGHT_WINDOW_BYTES },
    ]
}

/// The descriptor types of `bindings`.
pub(super) const BINDING_TYPES: [vk::DescriptorType; 11] = {
    use vk::DescriptorType as T;
    let (img, smp) = (T::SAMPLED_IMAGE, T::SAMPLER);
    [img, img, img, img, img, T::STORAGE_BUFFER, img, img, smp, smp, T::UNIFORM_BUFFER_DYNAMIC]
};

/// The draws of a sky pass of `p.batch` (first light, count): each draw's lights within one
/// window, its dynamic offset and push block (`window_draws`).
pub(super) fn sky_draws(p: &FullscreenPush, step: u32) -> impl Iterator<Item = (Option<u32>, FullscreenPush)> + '_ {
    let [first, count, _, _] = p.batch;
    debug_assert!(count > 0, "a sky pass of no lights");
    window_draws(first, count, step).map(move |(window, at, n)| {
        (Some(window_offset(window)), FullscreenPush { batch: [at, n, window, at - first], ..*p })
    })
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
        let sets: Vec<Vec<Binding<'_>>> = inputs.iter().map(|i| bindings(i, nearest, compare)).collect();
        let frag = vk::ShaderStageFlags::FRAGMENT;
        o.sets(frag, &BINDING_TYPES, &sets)?;
        o.layout(frag, std::mem::size_of::<FullscreenPush>())?;
        // In the order SUN_SHADOW, SKY_VISIBILITY, CAMERA_VIEW, SKY_VISIBILITY_RGB.
        let vis = <SkyVisibility as Texel>::FORMAT; // s and c alike
        o.fullscreen_pipeline(crate::shaders::SUN_SHADOW_FRAG.1, &[vis], false)?;
        o.fullscreen_pipeline(crate::shaders::SKY_VISIBILITY_FRAG.1, &[vis], true)?;
        o.fullscreen_pipeline(crate::shaders::CAMERA_VIEW_FRAG.1, &[<Radiance as Texel>::FORMAT], false)?;
        o.fullscreen_pipeline(crate::shaders::SKY_VISIBILITY_RGB_FRAG.1, &[vis, vis, vis], true)?;
        Ok(FullscreenPasses { objects: o, window_step: window_step(&core) })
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
        // The sun shadow and the camera view read no light window: it is bound at 0.
        let offset = Some(0);
        super::record_fullscreen(
            o.core(),
            cb,
            o.pipelines[pipeline],
            o.layout,
            o.sets[slot],
            offset,
            targets,
            clear,
            p,
        );
    }

    /// One sky pass of `p.batch` (first light, count), in one rendering instance, as draws
    /// whose lights each lie in one window (one draw unless the batch holds more than
    /// `LIGHT_WINDOW + 1 - window_step` lights); clears `targets` first when `first_batch`.
    fn run_sky(
        &self,
        cb: vk::CommandBuffer,
        pipeline: usize,
        slot: usize,
        targets: &[&PoolImage],
        first_batch: bool,
        p: &FullscreenPush,
    ) {
        let o = &self.objects;
        let draws = sky_draws(p, self.window_step);
        let (pipeline, set) = (o.pipelines[pipeline], o.sets[slot]);
        super::record_fullscreen_draws(o.core(), cb, pipeline, o.layout, set, targets, first_batch, draws);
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
        self.run_sky(cb, SKY_VISIBILITY, slot, &[target], first_batch, p);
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
        self.run_sky(cb, SKY_VISIBILITY_RGB, slot, &targets, first_batch, p);
    }

    pub fn record_camera_view(&self, cb: vk::CommandBuffer, slot: usize, target: &PoolImage, p: &FullscreenPush) {
        self.run(cb, CAMERA_VIEW, slot, &[target], true, p);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// For every alignment step a device may have (a power of two up to 256 bytes: 1 to 16
    /// records), the draws tile the lights in order, each within one window that starts at a
    /// multiple of the step at or before its first light.
    #[test]
    fn window_draws_tile_the_lights_each_within_an_aligned_window() {
        for step in [1u32, 4, 16] {
            for first in [1u32, 2, 17, 1000, 1025, 16385] {
                for count in [1u32, 31, 32, 1008, 1009, 1010, 1024, 1025, 2048, 4100] {
                    let mut next = first;
                    for (window, at, n) in window_draws(first, count, step) {
                        assert_eq!(at, next, "step {step} first {first} count {count}: draws out of order");
                        assert!(
                            n > 0 && window <= at && window % step == 0,
                            "step {step}: window {window}, draw at {at}"
                        );
                        assert!(
                            at - window + n <= LIGHT_WINDOW,
                            "step {step}: lights {at}..{} past the window at {window}",
                            at + n
                        );
                        next = at + n;
                    }
                    assert_eq!(next, first + count, "step {step} first {first} count {count}: not all lights drawn");
                    let draws = window_draws(first, count, step).count() as u32;
                    assert_eq!(draws, count.div_ceil(LIGHT_WINDOW + 1 - step), "step {step}: as few draws as fit");
                }
            }
        }
        assert_eq!(window_draws(5, 0, 1).count(), 0, "no lights, no draws");
    }
}
