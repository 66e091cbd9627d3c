//! The surfels' sun visibility by shadow rays (`SunVisibility::Rays` in a `BounceConfig`;
//! issue 35 item 4): the direct light R0 of each bounce-map surfel takes its `s` from a ray
//! towards the sun against the twin's triangles (and the object's), not from the sun's map.
//!
//! Why: the sun's map is looked up 1.5 texels off the surfel along its normal (the offset
//! that keeps a face from shadowing itself through the map's texels), which shortens a low
//! object's shadow on the ground by about that much: plaza's bench's sun bounce light came
//! out 47 % above the path tracer's (docs/bounce-light.md, "The surfels' sun visibility").
//! A ray starts `ray_cast::OFFSET` of the twin's size off the surfel instead.
//!
//! How: the maps drawn, `MODE_SURFEL_STARTS` writes each surfel's start (its position from
//! the depth, off along its normal; none where the sun is down or the surfel faces away) into
//! a host-visible buffer; the CPU casts (`ray_cast::visible_bits`, every core) and writes a
//! bit a texel into the sun bits, which the direct mode reads (`SUN_FROM_RAYS`). One
//! submission waited on between: a bake's, never the real-time loop's (its refreshes keep the
//! sun's map: `plan`'s steps never cast).
//!
//! Cost at M = 64, R = 128 (a million texels): a vec4 a texel read back (16 MiB; 33 MiB with
//! an object's maps), a ray per sunlit surfel.

use super::{BounceRenderer, BounceStep, SurfelRays};
use crate::renderer::RenderError;
use std::sync::Arc;
use sunsky_io::scene::Scene;
use sunsky_model::ray_cast::{visible_bits, Occluders};

impl SurfelRays {
    pub(super) fn new(scene: &Scene, object: Option<&crate::renderer::InsertObject>) -> SurfelRays {
        let mut sets = vec![crate::renderer::twin_occluders(scene, None)];
        if let Some(o) = object {
            let mut alone = Scene { meshes: vec![], materials: vec![], ..scene.clone() };
            alone.push_mesh("inserted object", o.mesh.clone(), o.albedo, None);
            sets.push(Arc::new(Occluders::new(alone.triangles())));
        }
        SurfelRays { sets, cast_for: None, ms: 0.0 }
    }

    /// How far off its surfel a ray starts (world units): the largest set's offset.
    pub(super) fn offset(&self) -> f32 {
        self.sets.iter().map(|o| o.offset()).fold(0.0, f32::max)
    }
}

impl BounceRenderer {
    /// With rays (`cfg.sun_visibility`): draws the maps, casts each surfel's shadow ray under
    /// the current sun and writes the sun bits (one submission, waited on). Returns whether it
    /// drew the maps (the bake's first step then leaves them out); false without rays.
    pub(super) fn cast_surfel_sun(&mut self) -> Result<bool, RenderError> {
        if self.surfel_rays.is_none() {
            return Ok(false);
        }
        let t0 = std::time::Instant::now();
        self.ctx.ring.wait_all()?;
        let cb = self.ctx.ring.begin()?;
        self.record_step(cb, &BounceStep::Maps { sun_only: false });
        self.record_step(cb, &BounceStep::SurfelStarts);
        sunsky_gpu::readback::record_host_read_barrier(&self.ctx.core, cb);
        let v = self.ctx.ring.submit(cb)?;
        self.ctx.ring.wait(v)?;
        let sun = self.sun;
        let starts: &[[f32; 4]] = bytemuck::cast_slice(self.ctx.pool.buffer(self.t.surfel_starts).mapped());
        let rays = self.surfel_rays.as_mut().expect("checked above");
        let sets: Vec<&Occluders> = rays.sets.iter().map(|o| o.as_ref()).collect();
        let bits = visible_bits(&sets, starts, sun);
        let out = self.ctx.pool.buffer_mut(self.t.sun_bits).mapped_mut();
        out[..bits.len() * 4].copy_from_slice(bytemuck::cast_slice(&bits));
        rays.cast_for = Some(sun);
        rays.ms = t0.elapsed().as_secs_f64() * 1e3;
        Ok(true)
    }

    /// The sun bits no longer hold these maps' surfels (the maps' footprint moved).
    pub(super) fn forget_surfel_sun(&mut self) {
        if let Some(r) = &mut self.surfel_rays {
            r.cast_for = None;
        }
    }

    /// Whether the direct light reads the sun bits: rays asked for and cast under this sun.
    pub(super) fn sun_from_rays(&self) -> bool {
        self.surfel_rays.as_ref().is_some_and(|r| r.cast_for == Some(self.sun))
    }

    /// Wall time of the last surfel ray cast (ms; 0 without rays).
    pub fn surfel_rays_ms(&self) -> f64 {
        self.surfel_rays.as_ref().map_or(0.0, |r| r.ms)
    }
}
