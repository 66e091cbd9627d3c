//! The digital view's sky visibility under several skies at once (`RenderConfig::sky_candidates`,
//! photo mode's `--sky auto`): one pass per batch of hemisphere lights weighs each shadow fetch
//! by every candidate's shapes (`sunsky_gpu::passes::sky_candidates`), so the candidates share
//! the G-buffer, the shadow maps and the fetches. Lanes: a uniform sky takes one (its c), a
//! shaped sky three (c under green's shape, then red's and blue's), in the order given; each
//! lane holds the bits the frame rendered under that sky alone gives (`ShapeChannel::GreenRedBlue`
//! for a shaped one).
//!
//! Drop: the pass (its `PassObjects`); the targets and the weights are handles into the
//! context's pool, which drops after it.

use super::context::{ContextBuilder, RenderContext};
use super::RenderError;
use ash::vk;
use glam::Vec3;
use gpu_allocator::MemoryLocation;
use sunsky_gpu::formats::SkyCandidates as Lanes;
use sunsky_gpu::passes::fullscreen::FullscreenInputs;
use sunsky_gpu::passes::sky_candidates::{
    SkyCandidatesPass, CANDIDATE_LANES, CANDIDATE_LIGHTS, CANDIDATE_WEIGHTS_BYTES,
};
use sunsky_gpu::pool::{BufferId, ImageId, Staging, Target};
use sunsky_model::hemisphere::hemisphere_directions;
use sunsky_model::sky::{ShapeChannel, SkyModel};

/// Lanes a sky takes: one for the uniform sky, three (green, red, blue) for a shaped one.
pub fn lanes_of(model: &SkyModel) -> usize {
    if *model == SkyModel::Uniform {
        1
    } else {
        3
    }
}

/// Whether `models` fit one candidates pass.
pub fn fits(models: &[SkyModel]) -> bool {
    models.iter().map(lanes_of).sum::<usize>() <= CANDIDATE_LANES
}

/// The candidates' targets, staging buffers and weights (in the context's pool).
#[derive(Clone, Copy, Debug)]
pub(super) struct CandidateTargets {
    targets: [Target<Lanes>; 4],
    staging: [Staging<Lanes>; 4],
    weights: BufferId,
}

impl CandidateTargets {
    pub(super) fn create(b: &mut ContextBuilder) -> Result<Option<Self>, RenderError> {
        let c = b.config().clone();
        if c.sky_candidates.is_empty() {
            return Ok(None);
        }
        if !fits(&c.sky_candidates) {
            return Err(RenderError::Config(format!(
                "{} sky candidates take more than the {CANDIDATE_LANES} lanes of one pass",
                c.sky_candidates.len()
            )));
        }
        super::context::uniform_range(b.core(), "the sky candidates' weights", CANDIDATE_WEIGHTS_BYTES)?;
        let (w, h, px) = (c.width, c.height, c.width as usize * c.height as usize);
        let none = vk::ImageUsageFlags::empty();
        let pool = &mut b.pool;
        let mut target =
            |q: usize| pool.create_target(&format!("sky candidates' lanes {}..{}", 4 * q, 4 * q + 4), w, h, none);
        let targets = [target(0)?, target(1)?, target(2)?, target(3)?];
        let mut staging = |q: usize| pool.create_staging(&format!("sky candidates' lanes {} readback", 4 * q), px);
        let staging = [staging(0)?, staging(1)?, staging(2)?, staging(3)?];
        let weights = pool.create_buffer(
            "sky candidates' weights",
            CANDIDATE_WEIGHTS_BYTES,
            vk::BufferUsageFlags::UNIFORM_BUFFER,
            MemoryLocation::CpuToGpu,
        )?;
        // Every weight defined before the first frame writes its own.
        pool.buffer_mut(weights).mapped_mut().fill(0);
        Ok(Some(CandidateTargets { targets, staging, weights }))
    }
}

pub(super) struct SkyCandidates {
    pass: SkyCandidatesPass,
    t: CandidateTargets,
    models: Vec<SkyModel>,
}

impl SkyCandidates {
    /// `inputs`: the digital view's fullscreen inputs (its G-buffer, maps, lights).
    pub(super) fn new(
        ctx: &RenderContext,
        t: CandidateTargets,
        inputs: &FullscreenInputs<'_>,
    ) -> Result<Self, RenderError> {
        let pass = SkyCandidatesPass::new(ctx.core.clone(), inputs, ctx.pool.buffer(t.weights).buffer)?;
        Ok(SkyCandidates { pass, t, models: ctx.config.sky_candidates.clone() })
    }

    /// Writes the weights of `n` hemisphere lights under the sky's sun `sky_sun` (the ring idle).
    pub(super) fn write_weights(&self, ctx: &mut RenderContext, sky_sun: Vec3, n: u32) -> Result<(), RenderError> {
        if n > CANDIDATE_LIGHTS {
            return Err(RenderError::Config(format!(
                "{n} hemisphere lights: the sky candidates' pass weighs at most {CANDIDATE_LIGHTS}"
            )));
        }
        // The shapes as `RenderContext::write_lights` evaluates them for a frame under one sky.
        let shapes: Vec<_> = self
            .models
            .iter()
            .flat_map(|m| match lanes_of(m) {
                1 => vec![m.shape_of(sky_sun, ShapeChannel::default())],
                _ => [ShapeChannel::GreenRedBlue, ShapeChannel::Rgb(0), ShapeChannel::Rgb(2)]
                    .map(|c| m.shape_of(sky_sun, c))
                    .to_vec(),
            })
            .collect();
        let mut weights = vec![0.0f32; n as usize * CANDIDATE_LANES];
        for (h, d) in hemisphere_directions(n).into_iter().enumerate() {
            for (k, s) in shapes.iter().enumerate() {
                weights[h * CANDIDATE_LANES + k] = s.factor(d);
            }
        }
        let bytes: &[u8] = bytemuck::cast_slice(&weights);
        ctx.pool.buffer_mut(self.t.weights).mapped_mut()[..bytes.len()].copy_from_slice(bytes);
        Ok(())
    }

    pub(super) fn pass(&self) -> &SkyCandidatesPass {
        &self.pass
    }

    pub(super) fn targets(&self) -> [Target<Lanes>; 4] {
        self.t.targets
    }

    /// The copies of a capture: each target into its staging buffer.
    pub(super) fn copies(&self) -> [(ImageId, BufferId); 4] {
        std::array::from_fn(|q| (self.t.targets[q].id(), self.t.staging[q].id()))
    }

    pub(super) fn record_copies(&self, ctx: &RenderContext, cb: vk::CommandBuffer) {
        for q in 0..4 {
            sunsky_gpu::readback::record_copy(&ctx.core, cb, &ctx.pool, self.t.targets[q], self.t.staging[q]);
        }
    }

    /// Each candidate's lanes of the last captured frame: `[c]` for a uniform sky, `[c under
    /// green's, red's, blue's]` for a shaped one.
    pub(super) fn read(&self, ctx: &RenderContext) -> Vec<Vec<Vec<f32>>> {
        let texels: Vec<&[Lanes]> = self.t.staging.iter().map(|s| ctx.pool.texels(*s)).collect();
        let lane = |k: usize| -> Vec<f32> { texels[k / 4].iter().map(|t| t.0[k % 4]).collect() };
        let mut k = 0;
        self.models
            .iter()
            .map(|m| {
                let n = lanes_of(m);
                let out = (k..k + n).map(lane).collect();
                k += n;
                out
            })
            .collect()
    }
}
