//! Extra skies in one bounce bake (photo mode's `--sky auto`): the bounce light under several
//! sky shapes at once. Each shape's sky part is carried beside the scene's sky and the sun
//! through the direct light, every bounce and the gather (`bounce_gather.comp`, its `EXTRA`),
//! the occluder lookups serving all; each comes out as the bits a bake with that shape as the
//! scene's sky gives (the render harness holds it to that). The sun's part is the sky's
//! whatever the shapes: it is carried once.

use super::{BounceConfig, BounceRenderer, FUSED_ORDERS};
use crate::renderer::RenderError;
use glam::Vec3;
use std::sync::Arc;
use sunsky_gpu::pool::TransientPool;
use sunsky_gpu::vk::VulkanCore;
use sunsky_io::scene::Scene;
use sunsky_model::model::ColumnTerms;
use sunsky_model::sky::SkyModel;

/// The bounce light of every order under the scene's sky and under each extra sky:
/// `orders[k]` as `BounceRenderer::gather_orders` gives it, `extra[e][k]` extra sky `e`'s sky
/// column of order k + 1 at each point (its sun column is the scene's).
pub struct SkyOrders {
    pub orders: Vec<Vec<ColumnTerms>>,
    pub extra: Vec<Vec<Vec<[f32; 3]>>>,
}

impl BounceRenderer {
    /// A renderer for a bake under the scene's sky and `extra` skies at once (at most
    /// `sunsky_gpu::passes::bounce::MAX_EXTRA_SKIES`; no object, one half).
    pub fn with_skies(
        core: Arc<VulkanCore>,
        scene: Scene,
        cfg: BounceConfig,
        max_points: usize,
        transients: Option<&TransientPool>,
        extra: &[SkyModel],
    ) -> Result<Self, RenderError> {
        Self::build(core, scene, cfg, max_points, None, 1, transients, extra)
    }

    /// `gather_orders` (or `gather_orders_each` with `each`), with the extra skies' columns.
    pub fn gather_orders_skies(
        &mut self,
        sun: Vec3,
        points: &[([f32; 3], [f32; 3])],
        each: bool,
    ) -> Result<SkyOrders, RenderError> {
        let orders = if each { self.gather_orders_each(sun, points)? } else { self.gather_orders(sun, points)? };
        let per_order = std::mem::take(&mut self.extra_gathered);
        let extra = (0..self.extra_skies.len()).map(|e| per_order.iter().map(|o| o[e].clone()).collect()).collect();
        debug_assert!(each || !FUSED_ORDERS.contains(&self.cfg.bounces) || per_order.len() == orders.len());
        Ok(SkyOrders { orders, extra })
    }
}
