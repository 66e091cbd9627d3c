//! Photo mode's sun visibility by shadow rays (`SunVisibility::Rays`): the digital view's `s`
//! at its samples, against the twin's triangles (`sunsky_model::ray_cast`). The twin's BVH
//! is built once and kept for the next view of the same twin: photo mode renders several
//! (the pose's rounds, the sun search's view, the discretization check, the estimate's).

use crate::renderer::{RenderConfig, SunVisibility};
use crate::timings::timed;
use glam::Vec3;
use std::sync::{Arc, Mutex};
use sunsky_io::capture::CaptureMeta;
use sunsky_io::scene::Scene;
use sunsky_model::model;
use sunsky_model::ray_cast::Occluders;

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
    let occluders = occluders(scene, clock);
    Some(timed(clock, "sun_rays", || occluders.sun_shadow(points, normals, sun, up)))
}

/// The last twin's BVH, keyed by a hash of its meshes (`bake_cache::hash_meshes`).
static LAST: Mutex<Option<(blake3::Hash, Arc<Occluders>)>> = Mutex::new(None);

/// `scene`'s BVH: the last one where the twin's geometry is the same, else built (and kept in
/// its place: one twin at a time is photo mode's case; another twin costs one build).
fn occluders(scene: &Scene, clock: Option<&crate::timings::PhaseClock>) -> Arc<Occluders> {
    let mut h = blake3::Hasher::new();
    sunsky_io::bake_cache::hash_meshes(&mut h, scene);
    let key = h.finalize();
    // A poisoned lock (a panic while building) only loses the cache.
    let mut last = LAST.lock().unwrap_or_else(|e| e.into_inner());
    if let Some((_, o)) = last.as_ref().filter(|(k, _)| *k == key) {
        return o.clone();
    }
    let built = Arc::new(timed(clock, "sun_rays.bvh", || Occluders::new(scene.triangles())));
    *last = Some((key, built.clone()));
    built
}
