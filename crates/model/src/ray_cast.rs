//! The sun visibility `s` by ray casting against the twin's triangles, exactly as a path
//! tracer sees it: one shadow ray per sample towards the sun, through a BVH (obvhs' compressed
//! wide BVH). Photo mode's digital view takes it instead of the shadow map's `s`, whose edges
//! sit a fraction of a texel off the exact ones: on a low sun's long shadows that misfit
//! pulled the pose search 0.3 degrees off (docs/pose.md).
//!
//! A sample's ray starts a small offset off its surface (`OFFSET` of the twin's size, along
//! its normal), so that a surface never shadows itself through the rounding of its position.
//! A sample whose normal faces away from the sun has `s` 0: its sun term is 0 at any `s`.

use glam::Vec3;
use obvhs::cwbvh::builder::build_cwbvh_from_tris;
use obvhs::cwbvh::CwBvh;
use obvhs::ray::Ray;
use obvhs::triangle::Triangle;
use obvhs::BvhBuildParams;

/// A shadow ray's start off its surface, as a fraction of the twin's size or of its farthest
/// coordinate from the origin, whichever is larger: 1e-5 of 10 m is 0.1 mm, about 100 times
/// the rounding of an f32 position there (a twin in georeferenced coordinates, far from the
/// origin, rounds its positions more coarsely).
pub const OFFSET: f32 = 1e-5;

/// The twin's triangles in a BVH, for shadow rays.
pub struct Occluders {
    /// None: no triangle with an area (every ray misses).
    bvh: Option<CwBvh>,
    triangles: Vec<Triangle>,
    /// `OFFSET` times the twin's bounding box diagonal (world units).
    offset: f32,
}

fn vec3a(v: Vec3) -> glam_bvh::Vec3A {
    glam_bvh::Vec3A::new(v.x, v.y, v.z)
}

impl Occluders {
    /// The BVH over `triangles` (world space). Triangles without an area are left out: no ray
    /// can hit them.
    pub fn new(triangles: impl IntoIterator<Item = [Vec3; 3]>) -> Occluders {
        let (mut lo, mut hi) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
        let triangles: Vec<Triangle> = triangles
            .into_iter()
            .filter(|t| t.iter().all(|v| v.is_finite()) && (t[1] - t[0]).cross(t[2] - t[0]).length_squared() > 0.0)
            .inspect(|t| {
                t.iter().for_each(|v| {
                    lo = lo.min(*v);
                    hi = hi.max(*v);
                })
            })
            .map(|[a, b, c]| Triangle { v0: vec3a(a), v1: vec3a(b), v2: vec3a(c) })
            .collect();
        let reach = lo.abs().max(hi.abs()).max_element();
        let offset = if triangles.is_empty() { 0.0 } else { OFFSET * (hi - lo).length().max(reach).max(1e-3) };
        let bvh = (!triangles.is_empty())
            .then(|| build_cwbvh_from_tris(&triangles, BvhBuildParams::medium_build(), &mut Default::default()));
        Occluders { bvh, triangles, offset }
    }

    /// Whether a ray from `origin` along the unit `direction` hits a triangle.
    pub fn occluded(&self, origin: Vec3, direction: Vec3) -> bool {
        let Some(bvh) = &self.bvh else { return false };
        let ray = Ray::new_inf(vec3a(origin), vec3a(direction));
        !bvh.ray_traverse_miss(ray, |ray, id| self.triangles[bvh.primitive_indices[id] as usize].intersect(ray))
    }

    /// `s` at each sample (a world position and its unit normal): 1 where the ray from it
    /// towards the unit `sun` direction leaves the twin, else 0; 0 where the normal is zero
    /// (background), faces away from the sun or is not finite (as where the point is not),
    /// and everywhere with the sun at or below `up`'s horizon. On every thread the machine has.
    pub fn sun_shadow(&self, points: &[[f32; 3]], normals: &[[f32; 3]], sun: Vec3, up: Vec3) -> Vec<f32> {
        assert_eq!(points.len(), normals.len(), "one normal per point");
        let mut s = vec![0.0f32; points.len()];
        if sun.dot(up) <= 0.0 || !sun.is_finite() {
            return s;
        }
        on_every_thread(&mut s, 4096, |i, o| {
            let (p, n) = (Vec3::from(points[i]), Vec3::from(normals[i]));
            // Background (n = 0), facing away (no sun term), or not a number.
            #[allow(clippy::neg_cmp_op_on_partial_ord)]
            if !(n.dot(sun) > 0.0) || !p.is_finite() {
                return;
            }
            *o = if self.occluded(p + n * self.offset, sun) { 0.0 } else { 1.0 };
        });
        s
    }

    /// How far off its surface a shadow ray starts (world units: `OFFSET` of the twin's size).
    pub fn offset(&self) -> f32 {
        self.offset
    }
}

/// Whether each start sees along the unit `direction` past every one of `sets` (a twin and an
/// object in BVHs of their own): bit `i % 32` of word `i / 32` for start `i`, whose xyz is
/// where its ray starts (already off its surface) and whose w > 0.5 asks for a ray (else 0:
/// no ray). On every thread the machine has.
pub fn visible_bits(sets: &[&Occluders], starts: &[[f32; 4]], direction: Vec3) -> Vec<u32> {
    let mut bits = vec![0u32; starts.len().div_ceil(32)];
    if !direction.is_finite() {
        return bits;
    }
    on_every_thread(&mut bits, 128, |w, word| {
        for (b, s) in starts.iter().skip(32 * w).take(32).enumerate() {
            let p = Vec3::new(s[0], s[1], s[2]);
            if s[3] > 0.5 && p.is_finite() && !sets.iter().any(|o| o.occluded(p, direction)) {
                *word |= 1 << b;
            }
        }
    });
    bits
}

/// `f(i, &mut out[i])` for every element, in chunks of at least `least` on every thread.
fn on_every_thread<T: Send>(out: &mut [T], least: usize, f: impl Fn(usize, &mut T) + Sync) {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let chunk = out.len().div_ceil(threads).max(least);
    let f = &f;
    std::thread::scope(|scope| {
        for (k, part) in out.chunks_mut(chunk).enumerate() {
            scope.spawn(move || part.iter_mut().enumerate().for_each(|(i, o)| f(k * chunk + i, o)));
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A unit square at height `y` over x, z in [x0, x0 + 1] x [0, 1], as two triangles.
    fn square(x0: f32, y: f32) -> [[Vec3; 3]; 2] {
        let p = |x: f32, z: f32| Vec3::new(x0 + x, y, z);
        [[p(0.0, 0.0), p(1.0, 0.0), p(1.0, 1.0)], [p(0.0, 0.0), p(1.0, 1.0), p(0.0, 1.0)]]
    }

    #[test]
    fn a_roof_shadows_the_ground_below_it_exactly_where_its_edge_says() {
        // The ground (y = 0, x in [-4, 4]) under a roof (y = 1, x in [0, 1]); the sun at 45
        // degrees towards +x: the roof's shadow on the ground is x in [-1, 0].
        let mut tris: Vec<[Vec3; 3]> = (-4..4).flat_map(|x| square(x as f32, 0.0)).collect();
        tris.extend(square(0.0, 1.0));
        let occ = Occluders::new(tris);
        let sun = Vec3::new(1.0, 1.0, 0.0).normalize();
        let xs: Vec<f32> = (0..81).map(|i| -2.0 + i as f32 * 0.025 + 0.0125).collect();
        let points: Vec<[f32; 3]> = xs.iter().map(|&x| [x, 0.0, 0.5]).collect();
        let normals = vec![[0.0, 1.0, 0.0]; points.len()];
        let s = occ.sun_shadow(&points, &normals, sun, Vec3::Y);
        for (x, s) in xs.iter().zip(&s) {
            let shadowed = (-1.0..0.0).contains(x);
            assert_eq!(*s, if shadowed { 0.0 } else { 1.0 }, "x = {x}");
        }
        // The roof's top is lit (it does not shadow itself), its underside faces away.
        let top = occ.sun_shadow(&[[0.5, 1.0, 0.5]], &[[0.0, 1.0, 0.0]], sun, Vec3::Y);
        let under = occ.sun_shadow(&[[0.5, 1.0, 0.5]], &[[0.0, -1.0, 0.0]], sun, Vec3::Y);
        assert_eq!((top[0], under[0]), (1.0, 0.0));
        // The sun below the horizon lights nothing; background (a zero normal) is 0.
        let set = occ.sun_shadow(&points, &normals, Vec3::new(1.0, -0.1, 0.0).normalize(), Vec3::Y);
        assert!(set.iter().all(|&s| s == 0.0));
        assert_eq!(occ.sun_shadow(&[[3.0, 0.0, 0.5]], &[[0.0; 3]], sun, Vec3::Y), vec![0.0]);
        // Not a number, in the normal or the point: 0, never a panic.
        let nan =
            occ.sun_shadow(&[[3.0, 0.0, 0.5], [f32::NAN, 0.0, 0.5]], &[[f32::NAN; 3], [0.0, 1.0, 0.0]], sun, Vec3::Y);
        assert_eq!(nan, vec![0.0, 0.0]);
    }

    #[test]
    fn a_twin_far_from_the_origin_does_not_shadow_itself() {
        // Georeferenced: the ground a kilometre out, where an f32 rounds to 0.06 mm.
        let far = Vec3::new(1000.0, 0.0, -1000.0);
        let tris: Vec<[Vec3; 3]> = (-4..4).flat_map(|x| square(x as f32, 0.0)).map(|t| t.map(|v| v + far)).collect();
        let occ = Occluders::new(tris);
        let sun = Vec3::new(0.3, 1.0, 0.2).normalize();
        let points: Vec<[f32; 3]> =
            (0..400).map(|i| (far + Vec3::new(-3.9 + i as f32 * 0.0195, 0.0, 0.37)).into()).collect();
        let s = occ.sun_shadow(&points, &vec![[0.0, 1.0, 0.0]; points.len()], sun, Vec3::Y);
        assert!(
            s.iter().all(|&s| s == 1.0),
            "{} of 400 points shadow themselves",
            s.iter().filter(|&&s| s == 0.0).count()
        );
    }

    #[test]
    fn visible_bits_see_past_every_set_and_only_where_asked() {
        // A roof (y = 1, x in [0, 1]) in one set, a second roof (x in [2, 3]) in another: starts
        // under either are shadowed, the rest lit; a start with w = 0 asks for no ray (0).
        let (a, b) = (Occluders::new(square(0.0, 1.0)), Occluders::new(square(2.0, 1.0)));
        let n = 1000usize;
        let starts: Vec<[f32; 4]> =
            (0..n).map(|i| [i as f32 * 0.004 + 0.002, 0.0, 0.5, if i % 7 == 3 { 0.0 } else { 1.0 }]).collect();
        let bits = visible_bits(&[&a, &b], &starts, Vec3::Y);
        assert_eq!(bits.len(), n.div_ceil(32));
        for (i, s) in starts.iter().enumerate() {
            let lit = s[3] > 0.5 && !(0.0..1.0).contains(&s[0]) && !(2.0..3.0).contains(&s[0]);
            assert_eq!(bits[i / 32] >> (i % 32) & 1 == 1, lit, "start {i} at x = {}", s[0]);
        }
        // One set alone: the other roof's shadow is gone.
        let one = visible_bits(&[&a], &starts, Vec3::Y);
        // start 625: x = 2.502, under the second roof
        assert_eq!(one[625 / 32] >> (625 % 32) & 1, 1);
        assert!(visible_bits(&[&a], &starts, Vec3::NAN).iter().all(|&w| w == 0));
    }

    #[test]
    fn no_triangles_shadow_nothing_and_threads_cover_every_sample() {
        let occ = Occluders::new(std::iter::empty());
        assert!(!occ.occluded(Vec3::ZERO, Vec3::Y));
        // Enough samples for several chunks: each sample's own answer, in its place.
        let occ = Occluders::new(square(0.0, 1.0));
        let n = 50_000;
        let points: Vec<[f32; 3]> = (0..n).map(|i| [if i % 3 == 0 { 0.5 } else { 3.0 }, 0.0, 0.5]).collect();
        let normals = vec![[0.0, 1.0, 0.0]; n];
        let s = occ.sun_shadow(&points, &normals, Vec3::Y, Vec3::Y);
        assert!(s.iter().enumerate().all(|(i, &s)| s == if i % 3 == 0 { 0.0 } else { 1.0 }));
    }
}
