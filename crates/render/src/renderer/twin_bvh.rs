//! The twin's triangles in a BVH for shadow rays (`sunsky_model::ray_cast`), kept for the next
//! user of the same twin: photo mode's digital views (`photo::sun_rays`) and the bounce maps'
//! surfels (`bounce::surfel_sun`) cast against it, several times a photo (the pose's rounds,
//! the sun search's view, the discretization check, the estimate's).

use crate::timings::{timed, PhaseClock};
use std::sync::{Arc, Mutex};
use sunsky_io::scene::Scene;
use sunsky_model::ray_cast::Occluders;

/// The last twin's BVH, keyed by a hash of its meshes (`bake_cache::hash_meshes`).
static LAST: Mutex<Option<(blake3::Hash, Arc<Occluders>)>> = Mutex::new(None);

/// `scene`'s BVH: the last one where the twin's geometry is the same, else built (and kept in
/// its place: one twin at a time is photo mode's case; another twin costs one build), the
/// build timed as `sun_rays.bvh` on `clock`.
pub fn twin_occluders(scene: &Scene, clock: Option<&PhaseClock>) -> Arc<Occluders> {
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
