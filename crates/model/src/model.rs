//! The lighting model, written once for the CPU (its GPU twin is `shaders/model.glsl`; a test
//! renders the composite on the GPU and compares it with `composite_scene` / `radiance` here).
//!
//! For a diffuse point with linear albedo rho, unit normal n and unit sun direction l:
//!
//! ```text
//! L = rho/pi * (La * c + Ld * s * max(0, n.l))
//! ```
//!
//! and, with per-channel terms `t` (bounce light, a shaped sky's channels, a footprint's
//! share: [`ColumnTerms`]), in channel k
//!
//! ```text
//! L_k = rho_k/pi * (La_k * (c + t_sky_k) + Ld_k * (s * max(0, n.l) + t_sun_k))
//! ```
//!
//! - `s` in [0, 1]: sun visibility; `c` in [0, 1]: cosine-weighted sky visibility (1 for an
//!   unoccluded upward point); `La`: the irradiance the sky gives an unoccluded horizontal
//!   surface; `Ld`: the sun's irradiance at normal incidence.
//! - The estimator fits La and Ld per channel on the two columns of `columns`; the renderer's
//!   camera view, the inserted object and the composite all shade with `radiance` (and
//!   `model.glsl`'s `model_radiance` on the GPU); stability and the tests make radiance with
//!   it too. Nothing here touches Vulkan.

use crate::light::Light;
use glam::Vec3;

pub const INV_PI: f32 = std::f32::consts::FRAC_1_PI;

/// The world's up in every frame sunsky renders (+Y); capture folders may name another.
pub const UP: Vec3 = Vec3::Y;

/// A direction given as three numbers, made unit: None when a component is not finite or its
/// length is below 1e-6. Scaled by its largest component first, so that `[1e30, 1e30, 0]` is
/// the direction it names (its f32 length would overflow to inf and normalise to zero).
pub fn unit_direction(v: [f32; 3]) -> Option<Vec3> {
    let v = Vec3::from(v);
    if !v.is_finite() {
        return None;
    }
    let m = v.abs().max_element();
    if m == 0.0 {
        return None;
    }
    let w = v / m;
    let len = w.length();
    // The length in f64: m * len may overflow f32 and is then surely long enough.
    if (m as f64) * (len as f64) < 1e-6 {
        return None;
    }
    Some(w / len)
}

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

/// The model's two columns at one point, per channel, before `rho/pi`: the sky's
/// `c + t_sky_k` and the sun's `s max(0, n.l) + t_sun_k`, where `t` are the point's
/// [`ColumnTerms`] (none: the base model, the same in every channel).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Columns {
    pub sky: [f32; 3],
    pub sun: [f32; 3],
}

impl Columns {
    /// The base model's columns: `c` and the sun term, in every channel.
    #[inline]
    pub fn direct(c: f32, sun: f32) -> Columns {
        Columns { sky: [c; 3], sun: [sun; 3] }
    }

    /// `c` and the sun term with `terms` added per channel (`c + t.sky_k`, `sun + t.sun_k`).
    /// Zero terms give the base model's columns bit for bit (`x + 0.0 == x`).
    #[inline]
    pub fn with_terms(c: f32, sun: f32, terms: &ColumnTerms) -> Columns {
        Columns { sky: terms.sky.map(|t| c + t), sun: terms.sun.map(|t| sun + t) }
    }
}

/// What one point adds to the model's columns per channel (`Columns::with_terms`):
/// - bounce light off the twin, `b_sky` per unit La and `b_sun` per unit Ld, irradiance
///   normalised like `c` (docs/bounce-light.md: `La (c + b_sky) + Ld (s max(0, n.l) + b_sun)`);
/// - under a shaped sky (`crate::sky`), each channel's sky visibility minus `c` in `sky`
///   (each channel has its own shape; `c` is one channel's);
/// - in a digital view averaged over a photo pixel's footprint, the footprint's share
///   (`footprint_terms`): what makes the columns from the averaged textures the footprint's
///   mean of the columns.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ColumnTerms {
    pub sky: [f32; 3],
    pub sun: [f32; 3],
}

/// [`ColumnTerms`] at every pixel of an image, row-major (a capture's `terms`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TermImage {
    pub sky: Vec<[f32; 3]>,
    pub sun: Vec<[f32; 3]>,
}

impl TermImage {
    /// `n` pixels of zero terms.
    pub fn zeros(n: usize) -> TermImage {
        TermImage { sky: vec![[0.0; 3]; n], sun: vec![[0.0; 3]; n] }
    }

    /// From each pixel's terms.
    pub fn of(terms: &[ColumnTerms]) -> TermImage {
        TermImage { sky: terms.iter().map(|t| t.sky).collect(), sun: terms.iter().map(|t| t.sun).collect() }
    }

    /// The terms of pixel `i`.
    #[inline]
    pub fn at(&self, i: usize) -> ColumnTerms {
        ColumnTerms { sky: self.sky[i], sun: self.sun[i] }
    }

    /// Adds `other`'s terms pixel by pixel (a shaped sky's channels onto bounce light).
    pub fn add(&mut self, other: &TermImage) {
        for (a, b) in self.sky.iter_mut().zip(&other.sky).chain(self.sun.iter_mut().zip(&other.sun)) {
            (0..3).for_each(|k| a[k] += b[k]);
        }
    }

    /// The borrowed view the estimator reads.
    pub fn slices(&self) -> TermSlices<'_> {
        TermSlices { sky: &self.sky, sun: &self.sun }
    }
}

/// A borrowed [`TermImage`] (the estimator's input; the C ABI's and the loop's memory).
#[derive(Clone, Copy, Debug)]
pub struct TermSlices<'a> {
    pub sky: &'a [[f32; 3]],
    pub sun: &'a [[f32; 3]],
}

/// Irradiance `E_k = La_k sky_k + Ld_k sun_k` of a point with these columns.
#[inline]
pub fn irradiance(light: &Light, col: &Columns) -> [f32; 3] {
    std::array::from_fn(|k| light.la[k] * col.sky[k] + light.ld[k] * col.sun[k])
}

/// Radiance `rho/pi * E` of a diffuse point with these columns.
#[inline]
pub fn radiance(rho: [f32; 3], light: &Light, col: &Columns) -> [f32; 3] {
    let e = irradiance(light, col);
    std::array::from_fn(|k| rho[k] * INV_PI * e[k])
}

/// The base model's radiance: sky visibility `c` and sun term `sun` in every channel.
#[inline]
pub fn radiance_direct(rho: [f32; 3], light: &Light, c: f32, sun: f32) -> [f32; 3] {
    radiance(rho, light, &Columns::direct(c, sun))
}

/// The model's two columns in one channel as the estimator fits them, `(rho/pi * sky,
/// rho/pi * sun)`: radiance is `La * a + Ld * b`.
#[inline]
pub fn columns(rho: f32, sky: f32, sun: f32) -> (f32, f32) {
    (rho * INV_PI * sky, rho * INV_PI * sun)
}

/// A shaped sky's columns (`crate::sky`: each channel has its own shape): from each channel's
/// sky visibility as rendered (`c_rgb`, which passes 1 on surfaces facing the sky's bright side:
/// up to ~1.9 for red towards a low sun), the `c` the estimator takes (green's, clamped to
/// [0, 1] as it clamps every `c`) and the terms that carry the rest, `max(c_k, 0) - c` in
/// each channel's sky column.
#[inline]
pub fn channel_sky(c_rgb: [f32; 3]) -> (f32, ColumnTerms) {
    let c = c_rgb[1].clamp(0.0, 1.0);
    (c, ColumnTerms { sky: c_rgb.map(|ck| ck.max(0.0) - c), sun: [0.0; 3] })
}

/// One sample of a photo pixel's footprint: albedo, `c`, the sun term and its terms.
#[derive(Clone, Copy, Debug)]
pub struct FootprintSample {
    pub rho: [f32; 3],
    pub c: f32,
    pub sun: f32,
    pub terms: ColumnTerms,
}

/// The footprint's share (`ColumnTerms`): a photo pixel averages the model's products over
/// its footprint, `mean(rho (c + t_sky))`, while the estimator forms its columns from the
/// averaged textures, `rho_avg (c_avg + t')`; they differ wherever albedo and shading vary
/// together inside the pixel (texture across a shadow edge, a curved surface). The terms
/// `t' = mean(rho (c + t)) / rho_avg - c_avg` per channel (the same for the sun column) make
/// them equal. `rho_avg`, `c_avg`, `sun_avg`: the averaged textures' albedo and columns, as
/// the averaged view holds them (f32). Zero where `rho_avg` is. Sums in f64, rounded once.
pub fn footprint_terms(samples: &[FootprintSample], rho_avg: [f32; 3], c_avg: f32, sun_avg: f32) -> ColumnTerms {
    let (mut a, mut b) = ([0.0f64; 3], [0.0f64; 3]);
    for s in samples {
        for k in 0..3 {
            let r = s.rho[k] as f64;
            a[k] += r * (s.c as f64 + s.terms.sky[k] as f64);
            b[k] += r * (s.sun as f64 + s.terms.sun[k] as f64);
        }
    }
    let mut t = ColumnTerms::default();
    for k in 0..3 {
        let rho = rho_avg[k] as f64 * samples.len() as f64;
        if rho > 0.0 {
            t.sky[k] = (a[k] / rho - c_avg as f64) as f32;
            t.sun[k] = (b[k] / rho - sun_avg as f64) as f32;
        }
    }
    t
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

    /// Huge components name their direction; tiny, zero and non-finite ones are refused.
    #[test]
    fn unit_direction_survives_huge_components() {
        let d = unit_direction([1e30, 1e30, 0.0]).unwrap();
        assert!((d - Vec3::new(1.0, 1.0, 0.0).normalize()).length() < 1e-6, "{d}");
        let d = unit_direction([3.0e38, -3.0e38, 3.0e38]).unwrap();
        assert!((d.length() - 1.0).abs() < 1e-6 && d.y < 0.0, "{d}");
        assert_eq!(unit_direction([0.0, 2.0, 0.0]), Some(Vec3::Y));
        for bad in [[0.0; 3], [1e-7, 0.0, 0.0], [f32::NAN, 1.0, 0.0], [f32::INFINITY, 0.0, 0.0]] {
            assert_eq!(unit_direction(bad), None, "{bad:?}");
        }
        assert!(unit_direction([2e-6, 0.0, 0.0]).is_some());
    }

    #[test]
    fn white_open_ground_under_a_zenith_sun() {
        let l = cos_incidence([0.0, 2.0, 0.0], [0.0, 1.0, 0.0]);
        assert_eq!(l, 1.0);
        let light = Light::new([0.3, 0.4, 0.5], [1.0, 0.9, 0.8]);
        let r = radiance_direct([1.0; 3], &light, 1.0, sun_term(1.0, l, true));
        for (k, want) in [1.3f32, 1.3, 1.3].iter().enumerate() {
            assert!((r[k] - want / std::f32::consts::PI).abs() < 1e-6, "{r:?}");
        }
        assert_eq!(sun_term(1.0, l, false), 0.0);
        assert!(!sun_up(Vec3::new(0.3, -0.1, 0.0), UP) && sun_up(Vec3::new(0.3, 0.1, 0.0), UP));
        // Zero terms are the base model, bit for bit; terms add per channel.
        let zero = Columns::with_terms(0.37, 0.61, &ColumnTerms::default());
        assert_eq!(radiance([0.3; 3], &light, &zero), radiance_direct([0.3; 3], &light, 0.37, 0.61));
        let t = ColumnTerms { sky: [0.1, 0.0, 0.0], sun: [0.0, 0.0, 0.2] };
        let e = irradiance(&light, &Columns::with_terms(0.5, 0.25, &t));
        assert_eq!(e, [0.3 * 0.6 + 1.0 * 0.25, 0.4 * 0.5 + 0.9 * 0.25, 0.5 * 0.5 + 0.8 * 0.45]);
    }

    #[test]
    fn footprint_terms_make_the_averaged_columns_the_mean_of_the_columns() {
        // Two samples: a bright texel in the sun, a dark one in shadow.
        let s = [
            FootprintSample { rho: [0.8, 0.5, 0.2], c: 0.9, sun: 0.7, terms: ColumnTerms::default() },
            FootprintSample {
                rho: [0.1, 0.5, 0.4],
                c: 0.3,
                sun: 0.0,
                terms: ColumnTerms { sky: [0.05; 3], sun: [0.01; 3] },
            },
        ];
        let (c_avg, sun_avg) = (0.6, 0.35);
        let rho_avg: [f32; 3] = std::array::from_fn(|k| (s[0].rho[k] + s[1].rho[k]) / 2.0);
        let t = footprint_terms(&s, rho_avg, c_avg, sun_avg);
        for k in 0..3 {
            let rho_avg = rho_avg[k];
            let mean_a = (s[0].rho[k] * s[0].c + s[1].rho[k] * (s[1].c + 0.05)) / 2.0;
            let mean_b = (s[0].rho[k] * s[0].sun + s[1].rho[k] * (s[1].sun + 0.01)) / 2.0;
            assert!((rho_avg * (c_avg + t.sky[k]) - mean_a).abs() < 1e-6, "channel {k} sky");
            assert!((rho_avg * (sun_avg + t.sun[k]) - mean_b).abs() < 1e-6, "channel {k} sun");
        }
        assert_eq!(footprint_terms(&s, [0.0; 3], 0.5, 0.5), ColumnTerms::default(), "no albedo: no terms");
    }

    #[test]
    fn a_shaped_sky_keeps_c_in_range_and_carries_the_rest_per_channel() {
        let (c, t) = channel_sky([1.6, 1.2, -0.1]);
        assert_eq!(c, 1.0);
        assert_eq!(t.sky, [1.6 - 1.0, 1.2 - 1.0, -1.0]);
        let light = Light::new([1.0; 3], [0.0; 3]);
        let e = irradiance(&light, &Columns::with_terms(c, 0.0, &t));
        assert_eq!(e, [1.6, 1.2, 0.0], "each channel's own sky visibility, negative ones at 0");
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
