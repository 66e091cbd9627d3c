//! The engine light's probe: the light that arrives at the scene's `[object]` spot, for
//! `EngineLight::with_probe`.

use super::options::BounceSettings;
use crate::renderer::{BounceConfig, BounceRenderer};
use anyhow::Result;
use std::sync::Arc;
use sunsky_gpu::vk::VulkanCore;
use sunsky_io::scene::Scene;
use sunsky_model::engine_light::ProbeSample;

/// A light probe at the scene's `[object]` spot with `bounces` bounces of the bounce maps of
/// `settings` (`BounceRenderer::probe`): with it the engine light's SH holds the sky as that
/// spot sees it and the light the twin reflects onto it (`EngineLight::with_probe`).
pub fn engine_probe(
    core: &Arc<VulkanCore>,
    scene: &Scene,
    settings: BounceSettings,
    bounces: usize,
) -> Result<Vec<ProbeSample>> {
    let cfg = BounceConfig { bounces: bounces.max(1) as u32, ..settings.config() };
    let mut r = BounceRenderer::new(core.clone(), scene.clone(), cfg, cfg.directions as usize, None)?;
    Ok(r.probe(scene.sun_direction, scene.object_spot().position)?)
}
