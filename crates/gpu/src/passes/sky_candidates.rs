//! The sky visibility under every sky `--sky auto` compares, in one pass per batch of
//! hemisphere lights (`sky_visibility_candidates.frag`): each light's shadow fetch weighted by
//! up to [`CANDIDATE_LANES`] shapes at once, into four RGBA32F targets (lane k of target q:
//! shape 4q + k). The candidates' shadow maps, G-buffer and fetches are shared; only the
//! weights differ. Each lane's sum is formed as `sky_visibility.frag` forms its one.
//!
//! Owns its Vulkan objects through one `PassObjects` (pipeline, layout, one set, samplers).
//! Its set is the fullscreen passes' layout (`common_fullscreen.glsl`) and the weights.

use super::fullscreen::{self, window_step, FullscreenInputs, FullscreenPush};
use super::{Binding, PassObjects, SamplerKind};
use crate::formats::{SkyCandidates, Texel};
use crate::pool::PoolImage;
use crate::vk::VulkanCore;
use ash::vk;
use std::sync::Arc;

/// Shapes one pass weighs (four RGBA32F targets).
pub const CANDIDATE_LANES: usize = 16;
/// The most hemisphere lights the weights hold (`CandidateWeights`).
pub const CANDIDATE_LIGHTS: u32 = 1024;
/// Bytes of the weights (16 floats a light), bound whole as one uniform block.
pub const CANDIDATE_WEIGHTS_BYTES: u64 = CANDIDATE_LIGHTS as u64 * CANDIDATE_LANES as u64 * 4;

pub struct SkyCandidatesPass {
    objects: PassObjects,
    window_step: u32,
}

impl SkyCandidatesPass {
    /// `weights`: a uniform buffer of at least `CANDIDATE_WEIGHTS_BYTES` (hemisphere light h's
    /// 16 weights at float 16 h).
    pub fn new(core: Arc<VulkanCore>, i: &FullscreenInputs<'_>, weights: vk::Buffer) -> Result<Self, vk::Result> {
        let mut o = PassObjects::new(core.clone());
        let nearest = o.sampler(SamplerKind::Nearest)?;
        let compare = o.sampler(SamplerKind::Compare)?;
        // The fullscreen passes' set, and the weights at binding 11.
        let mut set = fullscreen::bindings(i, nearest, compare);
        set.push(Binding::Uniform { buffer: weights, range: CANDIDATE_WEIGHTS_BYTES });
        let mut types = fullscreen::BINDING_TYPES.to_vec();
        types.push(vk::DescriptorType::UNIFORM_BUFFER);
        let frag = vk::ShaderStageFlags::FRAGMENT;
        o.sets(frag, &types, &[set])?;
        o.layout(frag, std::mem::size_of::<FullscreenPush>())?;
        let f = <SkyCandidates as Texel>::FORMAT;
        o.fullscreen_pipeline(crate::shaders::SKY_VISIBILITY_CANDIDATES_FRAG.1, &[f, f, f, f], true)?;
        Ok(SkyCandidatesPass { objects: o, window_step: window_step(&core) })
    }

    /// What the pass reads (its set), for `sync::Tracker`.
    pub fn reads(&self) -> &[(crate::passes::sync::Resource, crate::passes::sync::Use)] {
        self.objects.reads(0)
    }

    /// Adds one batch (`p.batch`: first light, count) into `targets`, as
    /// `FullscreenPasses::record_sky_batch` adds into c; `first_batch` clears them first.
    pub fn record_batch(&self, cb: vk::CommandBuffer, targets: [&PoolImage; 4], first_batch: bool, p: &FullscreenPush) {
        let o = &self.objects;
        let draws = fullscreen::sky_draws(p, self.window_step);
        super::record_fullscreen_draws(o.core(), cb, o.pipelines[0], o.layout, o.sets[0], &targets, first_batch, draws);
    }
}
