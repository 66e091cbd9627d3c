//! The lighting model, written once for the CPU (its GPU twin is `shaders/model.glsl`; a test
//! renders the composite on the GPU and compares it with `composite_scene` / `radiance` here).
//!
//! For a diffuse point with linear albedo rho, unit normal n and unit sun direction l:
//!
//! ```text
//! L = rho/pi * (La * c + Ld * s * max(0, n.l))
//! ```
//!
//! - `s` in [0, 1]: sun visibility; `c` in [0, 1]: cosine-weighted sky visibility (1 for an
//!   unoccluded upward point); `La`: the irradiance the sky gives an unoccluded horizontal
//!   surface; `Ld`: the sun's irradiance at normal incidence.
//! - The estimator fits La and Ld per channel on the two columns of `columns`; the renderer's
//!   camera view, the inserted object and the composite all shade with `radiance`; stability
//!   and the tests make radiance with it too. A leaf module: nothing here touches Vulkan.

use glam::Vec3;

pub const INV_PI: f32 = std::f32::consts::FRAC_1_PI;

/// The world's up in every frame sunsky renders (+Y); capture folders may name another.
pub const UP: Vec3 = Vec3::Y;

/// Whether a sun towards `l` is above the horizon of the world's `up`. The estimator's rule:
/// with the sun below the horizon it treats the sun term as zero everywhere and calls Ld not
/// identifiable, whatever a shadow map says. (The renderer draws what its shadow maps give, and
/// the composite shades with the light it is handed.)
#[inline]
pub fn sun_up(l: Vec3, up: Vec3) -> bool {
    l.dot(up.normalize_or_zero()) > 0.0
}

/// `max(0, n.l)` for a normal `n` of any non-zero length (other writers' normals are not always
/// unit) and a unit `l`.
#[inline]
pub fn cos_incidence(n: [f32; 3], l: [f32; 3]) -> f32 {
    let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
    ((n[0] * l[0] + n[1] * l[1] + n[2] * l[2]) / len).max(0.0)
}

/// `max(0, n.l)` for a unit normal the renderer wrote, as the shaders compute it (no
/// renormalisation: the CPU and GPU composites then agree bit for bit on lavapipe). The loop's
/// packed estimate runs it per pixel: always inlined.
#[inline(always)]
pub fn cos_incidence_unit(n: [f32; 3], l: [f32; 3]) -> f32 {
    (n[0] * l[0] + n[1] * l[1] + n[2] * l[2]).max(0.0)
}

/// The sun term `s * max(0, n.l)` of a point, 0 when the sun is not up.
#[inline]
pub fn sun_term(s: f32, cos_incidence: f32, sun_up: bool) -> f32 {
    if sun_up {
        s * cos_incidence
    } else {
        0.0
    }
}

/// Irradiance `E = La * c + Ld * sun` (`sun`: the sun term).
#[inline]
pub fn irradiance(la: [f32; 3], ld: [f32; 3], c: f32, sun: f32) -> [f32; 3] {
    std::array::from_fn(|k| la[k] * c + ld[k] * sun)
}

/// Radiance `rho/pi * E` of a diffuse point with sky visibility `c` and sun term `sun`.
#[inline]
pub fn radiance(rho: [f32; 3], la: [f32; 3], ld: [f32; 3], c: f32, sun: f32) -> [f32; 3] {
    let e = irradiance(la, ld, c, sun);
    std::array::from_fn(|k| rho[k] * INV_PI * e[k])
}

/// The model's two columns in one channel, `(rho/pi * c, rho/pi * sun)`: radiance is
/// `La * a + Ld * b`, what the estimator fits.
#[inline]
pub fn columns(rho: f32, c: f32, sun: f32) -> (f32, f32) {
    (rho * INV_PI * c, rho * INV_PI * sun)
}

/// The radiance of the sky itself (a background pixel under a uniform sky): La/pi.
#[inline]
pub fn sky_radiance(la: [f32; 3]) -> [f32; 3] {
    la.map(|x| x * INV_PI)
}

/// Below this, `E_before` counts as zero in `composite_scene`: a millionth of the light's mean.
pub fn zero_irradiance(la: [f32; 3], ld: [f32; 3]) -> f32 {
    1e-6 * (la.iter().chain(&ld).sum::<f32>() / 6.0).max(1e-12)
}

/// A scene pixel after the object's insertion (thesis Eq 3.3 as a full irradiance ratio): the
/// camera's `before` times `E_after / E_before`; where `E_before` is (nearly) zero the ratio is
/// undefined and the change is added instead, `before + rho/pi (E_after - E_before)`, which is
/// what the ratio tends to. `ea == eb` returns `before` bit for bit, whatever it holds.
#[inline]
pub fn composite_scene(before: [f32; 3], rho: [f32; 3], eb: [f32; 3], ea: [f32; 3], eps: f32) -> [f32; 3] {
    std::array::from_fn(|k| {
        if ea[k] == eb[k] {
            before[k] // unchanged, bit for bit (a photo's pixel stays the photo's, NaN or negative)
        } else if eb[k] > eps {
            before[k] * (ea[k] / eb[k])
        } else {
            (before[k] + rho[k] * INV_PI * (ea[k] - eb[k])).max(0.0)
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn white_open_ground_under_a_zenith_sun() {
        let l = cos_incidence([0.0, 2.0, 0.0], [0.0, 1.0, 0.0]);
        assert_eq!(l, 1.0);
        let r = radiance([1.0; 3], [0.3, 0.4, 0.5], [1.0, 0.9, 0.8], 1.0, sun_term(1.0, l, true));
        for (k, want) in [1.3f32, 1.3, 1.3].iter().enumerate() {
            assert!((r[k] - want / std::f32::consts::PI).abs() < 1e-6, "{r:?}");
        }
        assert_eq!(sun_term(1.0, l, false), 0.0);
        assert!(!sun_up(Vec3::new(0.3, -0.1, 0.0), UP) && sun_up(Vec3::new(0.3, 0.1, 0.0), UP));
    }

    #[test]
    fn composite_keeps_unchanged_pixels_and_adds_where_unlit() {
        let before = [0.123, 0.456, 0.789];
        let e = [0.7, 0.3, 0.2];
        assert_eq!(composite_scene(before, [0.5; 3], e, e, 1e-6), before);
        let half = composite_scene(before, [0.5; 3], e, e.map(|x| x / 2.0), 1e-6);
        assert!((half[0] - before[0] / 2.0).abs() < 1e-7);
        // No light before: the change is added (and never goes negative).
        let added = composite_scene([0.0; 3], [0.5; 3], [0.0; 3], [1.0, 0.0, -1.0], 1e-6);
        assert_eq!(added, [0.5 * INV_PI, 0.0, 0.0]);
    }
}
