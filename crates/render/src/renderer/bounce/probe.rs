//! A light probe from a bake (`BounceRenderer::probe`): what arrives at a point in free space
//! from each of the M directions, for the engine light's SH (`photo::engine_probe`).

use super::{BounceRenderer, BounceStep};
use crate::renderer::RenderError;
use glam::Vec3;
use sunsky_model::engine_light::ProbeSample;
use sunsky_model::hemisphere::sphere_directions;

impl BounceRenderer {
    /// A light probe at `at` (a point in free space, e.g. where an object will stand) with the
    /// sun towards `sun`: for each of the M directions, what arrives from it (bounces 1 to K
    /// reach `at`: the blocking surfel's light after K - 1 bounces). It writes M records into
    /// the gathered buffer: the renderer needs `max_points` >= M.
    pub fn probe(&mut self, sun: Vec3, at: Vec3) -> Result<Vec<ProbeSample>, RenderError> {
        let m = self.cfg.directions;
        if !self.extra_skies.is_empty() {
            return Err(RenderError::Config("a light probe reads the scene's sky alone: no extra skies".into()));
        }
        if (m as usize) > self.max_points {
            return Err(RenderError::Config(format!(
                "a probe needs room for {m} records, the renderer has {}",
                self.max_points
            )));
        }
        self.ctx.ring.wait_all()?;
        self.set_points(&[(at.into(), [0.0, 1.0, 0.0])])?;
        self.set_sun(sun)?;
        // A bake of one point, its gather replaced by the probe (from the same transport).
        let mut steps = self.plan(0, u32::MAX, u32::MAX, false);
        let Some(BounceStep::Gather { input, .. }) = steps.pop() else { unreachable!("a plan ends in its gather") };
        steps.push(BounceStep::Probe { input });
        if self.cast_surfel_sun()? {
            steps.retain(|s| !matches!(s, BounceStep::Maps { .. }));
        }
        self.run_steps(&steps)?;
        let dirs = sphere_directions(m);
        let out: &[[f32; 4]] = bytemuck::cast_slice(&self.ctx.pool.buffer(self.t.gathered).mapped()[..m as usize * 32]);
        Ok(out
            .chunks_exact(2)
            .zip(dirs)
            .map(|(c, d)| ProbeSample {
                direction: d,
                blocked: c[0][3] > 0.5,
                sky: [c[0][0], c[0][1], c[0][2]],
                sun: [c[1][0], c[1][1], c[1][2]],
            })
            .collect())
    }
}
