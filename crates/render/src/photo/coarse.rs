//! The discretization check (`estimator::add_discretization`): a second digital view with
//! every discretization halved, whose estimate's difference joins the standard errors.

use super::digital_view::digital_view;
use super::fit::BounceFit;
use crate::renderer::{BounceConfig, RenderConfig};
use anyhow::{bail, Result};
use std::sync::Arc;
use sunsky_gpu::vk::VulkanCore;
use sunsky_io::capture::Capture;
use sunsky_io::scene::Scene;
use sunsky_model::estimator::{estimate, EstimateInput, EstimateOptions};
use sunsky_model::model::TermImage;

/// The discretization check's digital view (`estimator::add_discretization`): the estimate's
/// digital view with every discretization halved (hemisphere lights, shadow-map texels a side,
/// bounce directions, bounce-map texels a side; the footprint kept), and its bounce light.
#[derive(Clone)]
pub struct CoarseView {
    pub capture: Capture,
    pub orders: Vec<TermImage>,
    pub lights: u32,
    pub shadow_res: u32,
}

impl CoarseView {
    /// Renders it for the estimate's `config`, `lights` and `bounce`; None where halving would
    /// go below a setting's minimum (1 light, 16 texels, 8 bounce directions): no check then.
    pub fn render(
        core: &Arc<VulkanCore>,
        scene: &Scene,
        config: &RenderConfig,
        lights: u32,
        footprint: u32,
        bounce: BounceConfig,
    ) -> Result<Option<CoarseView>> {
        let config = RenderConfig {
            shadow_res: config.shadow_res / 2,
            ref_shadow_res: config.ref_shadow_res / 2,
            ..config.clone()
        };
        let bounce = BounceConfig { directions: bounce.directions / 2, res: bounce.res / 2, ..bounce };
        let lights = lights / 2;
        if config.check().is_err() || bounce.check().is_err() || sunsky_io::settings::lights("lights", lights).is_err()
        {
            return Ok(None);
        }
        let (capture, orders) = digital_view(core, scene, &config, lights, footprint, Some(bounce))?;
        Ok(Some(CoarseView { capture, orders, lights, shadow_res: config.shadow_res }))
    }

    /// Widens `fit`'s standard errors by its discretization error: the same fit (method,
    /// bounces) of `radiance` on this view (`estimator::add_discretization`).
    /// `albedo`, where given, stands for the view's own (the materials' gains applied:
    /// `materials::gained_albedo`).
    pub fn check(
        &self,
        fit: &mut BounceFit,
        radiance: &[[f32; 3]],
        albedo: Option<&[[f32; 3]]>,
        opts: &EstimateOptions,
    ) -> Result<()> {
        let k = fit.bounces;
        let bounce = match k {
            // No bounces: the view's own columns (the footprint's share, `digital_view`).
            0 => self.capture.terms.as_ref().map(TermImage::slices),
            _ => match self.orders.get(k - 1) {
                Some(o) => Some(o.slices()),
                None => bail!("{k} bounces in the fit, {} in the coarse view", self.orders.len()),
            },
        };
        let own = self.capture.estimate_input();
        let input = EstimateInput { radiance, terms: bounce, albedo: albedo.unwrap_or(own.albedo), ..own };
        let coarse = estimate(&input, opts)?;
        sunsky_model::estimator::add_discretization(&mut fit.estimate, &coarse, opts);
        Ok(())
    }
}
