//! Photo mode's sun visibility by shadow rays (`SunVisibility::Rays`): the digital view's `s`
//! at its samples, against the twin's triangles (`sunsky_model::ray_cast`), in the BVH
//! `renderer::twin_occluders` keeps for the next view of the same twin.

use crate::renderer::{twin_occluders, RenderConfig, SunVisibility};
use crate::timings::timed;
use glam::Vec3;
use sunsky_io::capture::CaptureMeta;
use sunsky_io::scene::Scene;
use sunsky_model::model;

/// The sun visibility at the samples (`points`, `normals`) by a shadow ray each against the
/// twin under `meta`'s sun, where `big` asks for it (`SunVisibility::Rays`); None: the shadow
/// map's `s` stands. Timed as `sun_rays` (the BVH, where built, as `sun_rays.bvh`).
pub(super) fn ray_cast_sun(
    scene: &Scene,
    big: &RenderConfig,
    points: &[[f32; 3]],
    normals: &[[f32; 3]],
    meta: &CaptureMeta,
) -> Option<Vec<f32>> {
    if big.sun_visibility != SunVisibility::Rays {
        return None;
    }
    let sun = Vec3::from(meta.sun_direction).normalize_or_zero();
    let up = meta.up.map_or(model::UP, Vec3::from);
    let clock = big.timings.as_ref();
    let occluders = twin_occluders(scene, clock);
    Some(timed(clock, "sun_rays", || occluders.sun_shadow(points, normals, sun, up)))
}
