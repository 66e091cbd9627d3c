//! The estimate in the form AR engines consume light: one main directional light and the sky as
//! second-order (9-coefficient, 3-band) real spherical harmonics of its radiance.
//!
//! **Directional light.** `direction` is the unit vector from the scene towards the sun (the
//! sunsky convention, world space, +Y up); `intensity` is Ld, linear RGB irradiance at normal
//! incidence in the scene's units (a surface facing the sun gets `intensity`; its Lambertian
//! radiance is `rho / pi * intensity`).
//!
//! **Sky SH.** The sky model is uniform radiance `La / pi` over the upper hemisphere (`up`),
//! nothing below: an unoccluded surface facing up gets irradiance La. Under a shaped sky
//! (`crate::sky`, e.g. Hosek-Wilkie) the radiance is `La / pi * f(w)` (`with_sky`), projected
//! numerically; an unoccluded surface facing up still gets La. `sh` holds the projection
//! `L_lm = integral L(w) Y_lm(w) dw` of that radiance onto the real SH basis, in the order
//! (l, m) = (0,0), (1,-1), (1,0), (1,1), (2,-2), (2,-1), (2,0), (2,1), (2,2), with
//! ```text
//! Y00 = 0.282095            Y1-1 = 0.488603 y    Y10 = 0.488603 z    Y11 = 0.488603 x
//! Y2-2 = 1.092548 x y       Y2-1 = 1.092548 y z  Y20 = 0.315392 (3 z^2 - 1)
//! Y21 = 1.092548 x z        Y22 = 0.546274 (x^2 - y^2)
//! ```
//! for a unit direction (x, y, z) in sunsky's world frame (right-handed, +Y up), and the 27
//! floats interleaved RGB: `sh[3 * i + channel]` for coefficient i. These are radiance
//! coefficients (not pre-convolved); irradiance for a normal n is
//! `E(n) = sum_lm A_l L_lm Y_lm(n)` with A0 = pi, A1 = 2 pi / 3, A2 = pi / 4 (`sh_irradiance`).
//! See docs/embedding.md for the layouts ARCore, ARKit and Filament expect.

use glam::Vec3;

/// The SH basis constants, in coefficient order.
const K: [f32; 9] = [0.282095, 0.488603, 0.488603, 0.488603, 1.092548, 1.092548, 0.315392, 1.092548, 0.546274];
/// Cosine-lobe convolution per band: A0, A1 (x3), A2 (x5).
const A: [f32; 9] = {
    let (a0, a1, a2) = (std::f32::consts::PI, 2.0 * std::f32::consts::PI / 3.0, std::f32::consts::PI / 4.0);
    [a0, a1, a1, a1, a2, a2, a2, a2, a2]
};

/// The SH of `sky` (sun towards `sun`) at La = 1 in every channel, each channel under its own
/// shape (`EngineLight::with_sky`); None for the uniform sky (`EngineLight::new`'s closed form).
pub fn unit_sky_sh(sky: crate::sky::SkyModel, sun: Vec3) -> Option<[f32; 27]> {
    if sky == crate::sky::SkyModel::Uniform {
        return None;
    }
    let shapes = channel_shapes(sky, sun);
    let dirs = crate::hemisphere::hemisphere_directions(4096);
    let w = 2.0 * std::f32::consts::PI / dirs.len() as f32;
    let mut sh = [0.0f32; 27];
    for d in &dirs {
        let y = sh_basis(*d);
        for (k, shape) in shapes.iter().enumerate() {
            let radiance = shape.factor(*d) * w / std::f32::consts::PI;
            for (i, yi) in y.iter().enumerate() {
                sh[3 * i + k] += radiance * yi;
            }
        }
    }
    Some(sh)
}

/// Each channel's shape of `sky` with its sun towards `sun`.
fn channel_shapes(sky: crate::sky::SkyModel, sun: Vec3) -> [crate::sky::SkyShape; 3] {
    std::array::from_fn(|k| sky.shape_of(sun, crate::sky::ShapeChannel::Rgb(k as u8)))
}

/// What arrives at a light probe from one of the M directions (`sunsky_render`'s `BounceRenderer::probe` gathers them).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProbeSample {
    /// Unit direction the light comes from (each worth 4 pi / M sr).
    pub direction: Vec3,
    /// A surface of the twin blocks it; else it is open (the sky when it points up).
    pub blocked: bool,
    /// The blocking surface's light per unit La and per unit Ld: its radiance is this / pi.
    pub sky: [f32; 3],
    pub sun: [f32; 3],
}

/// The 9 basis functions at unit direction `d`.
pub fn sh_basis(d: Vec3) -> [f32; 9] {
    let (x, y, z) = (d.x, d.y, d.z);
    let p = [1.0, y, z, x, x * y, y * z, 3.0 * z * z - 1.0, x * z, x * x - y * y];
    std::array::from_fn(|i| K[i] * p[i])
}

#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct EngineLight {
    /// Unit vector towards the main (sun) light.
    pub direction: [f32; 3],
    /// Ld: linear RGB irradiance at normal incidence.
    pub intensity: [f32; 3],
    /// The sky's radiance as 9 RGB SH coefficients, interleaved (`sh[3 * i + channel]`).
    #[serde(serialize_with = "as_slice")]
    pub sh: [f32; 27],
}

fn as_slice<S: serde::Serializer>(v: &[f32; 27], s: S) -> Result<S::Ok, S::Error> {
    serde::Serialize::serialize(&v[..], s)
}

impl EngineLight {
    /// From an estimate: sky `la`, sun `ld` (missing terms as 0), the sun direction and the
    /// world's up.
    pub fn new(la: [f32; 3], ld: [f32; 3], sun_direction: Vec3, up: Vec3) -> EngineLight {
        let up = up.normalize_or(Vec3::Y);
        // Radiance La/pi over {w.up > 0}: integral of 1 is 2 pi, of w is pi up, of w_i w_j is
        // (2 pi / 3) delta_ij, so the l = 2 coefficients vanish for any up.
        let l1 = [up.y, up.z, up.x];
        let mut sh = [0.0f32; 27];
        for k in 0..3 {
            let radiance = la[k] / std::f32::consts::PI;
            sh[k] = radiance * K[0] * 2.0 * std::f32::consts::PI;
            for (i, u) in l1.iter().enumerate() {
                sh[3 * (1 + i) + k] = radiance * K[1 + i] * std::f32::consts::PI * u;
            }
        }
        EngineLight { direction: sun_direction.normalize_or_zero().into(), intensity: ld, sh }
    }

    /// From an estimate under the sky model `sky` with its sun towards `sky_sun` (`crate::sky`;
    /// world +Y up, the frame the shapes are defined in): each channel's radiance
    /// `La / pi * f_k(w)` (its own shape, as the estimate's columns take it) projected over 4096
    /// directions of the upper hemisphere, each worth 2 pi / 4096 sr. The uniform sky is `new`,
    /// in closed form.
    pub fn with_sky(
        la: [f32; 3],
        ld: [f32; 3],
        sun_direction: Vec3,
        up: Vec3,
        sky: crate::sky::SkyModel,
        sky_sun: Vec3,
    ) -> EngineLight {
        EngineLight::with_unit_sky(la, ld, sun_direction, up, unit_sky_sh(sky, sky_sun).as_ref())
    }

    /// `with_sky` from the sky's SH at unit La (`unit_sky_sh`, None: uniform), which is linear
    /// in La: a caller that reports many estimates under one sky (the loop) projects it once.
    pub fn with_unit_sky(
        la: [f32; 3],
        ld: [f32; 3],
        sun_direction: Vec3,
        up: Vec3,
        unit: Option<&[f32; 27]>,
    ) -> EngineLight {
        let Some(unit) = unit else { return EngineLight::new(la, ld, sun_direction, up) };
        let sh = std::array::from_fn(|j| la[j % 3] * unit[j]);
        EngineLight { direction: sun_direction.normalize_or_zero().into(), intensity: ld, sh }
    }

    /// From an estimate and a light probe at the object's spot (`BounceRenderer::probe`): the
    /// SH holds all the light that arrives there but the sun's direct beam, per direction of
    /// the probe: the sky where it is open and up (radiance La/pi f_k(w), each channel's shape of
    /// `sky` with its sun towards `sky_sun`), the twin's surfaces where
    /// they block it (their radiance `(La sky + Ld sun) / pi`: the sky and sun light they
    /// reflect after bounces 1 to K), nothing where it is open and down. Each direction is
    /// worth 4 pi / M sr. Under a roof the sky is cut, next to a sunlit wall the wall adds.
    pub fn with_probe(
        la: [f32; 3],
        ld: [f32; 3],
        sun_direction: Vec3,
        up: Vec3,
        probe: &[ProbeSample],
        sky: crate::sky::SkyModel,
        sky_sun: Vec3,
    ) -> EngineLight {
        let up = up.normalize_or(Vec3::Y);
        let shapes = channel_shapes(sky, sky_sun);
        let w = 4.0 * std::f32::consts::PI / probe.len().max(1) as f32;
        let mut sh = [0.0f32; 27];
        for p in probe {
            let y = sh_basis(p.direction);
            let radiance: [f32; 3] = std::array::from_fn(|k| {
                if p.blocked {
                    (la[k] * p.sky[k] + ld[k] * p.sun[k]) / std::f32::consts::PI
                } else if p.direction.dot(up) > 0.0 {
                    la[k] / std::f32::consts::PI
                        * if shapes[k].is_uniform() { 1.0 } else { shapes[k].factor(p.direction) }
                } else {
                    0.0
                }
            });
            for (i, yi) in y.iter().enumerate() {
                for k in 0..3 {
                    sh[3 * i + k] += w * radiance[k] * yi;
                }
            }
        }
        EngineLight { direction: sun_direction.normalize_or_zero().into(), intensity: ld, sh }
    }

    /// Sky irradiance for unit normal `n` from the SH (what an engine computes).
    pub fn sh_irradiance(&self, n: Vec3) -> [f32; 3] {
        let y = sh_basis(n.normalize_or_zero());
        std::array::from_fn(|k| (0..9).map(|i| A[i] * self.sh[3 * i + k] * y[i]).sum())
    }

    /// The SH as three planes of 9 (R, then G, then B): ARKit's and SceneKit's layout.
    pub fn sh_planes(&self) -> [f32; 27] {
        std::array::from_fn(|j| self.sh[3 * (j % 9) + j / 9])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hemisphere::{hemisphere_directions, sky_weight};

    /// The exported SH irradiance for up, tilted and horizontal normals matches the sky model's
    /// irradiance La * c, with c integrated as the renderer does (c = (2/N) sum max(0, n.d_i)
    /// over N = 4096 hemisphere lights, nothing occluded), within 2 %.
    #[test]
    fn sh_irradiance_matches_the_sky_model() {
        let la = [0.3f32, 0.35, 0.4];
        let e = EngineLight::new(la, [1.0, 0.85, 0.8], Vec3::new(0.3, 0.8, 0.5), Vec3::Y);
        let dirs = hemisphere_directions(4096);
        for (name, n) in [
            ("up", Vec3::Y),
            ("tilted 45", Vec3::new(1.0, 1.0, 0.0).normalize()),
            ("tilted 60", Vec3::new(0.0, 0.5, 0.866).normalize()),
            ("horizontal", Vec3::X),
            ("horizontal z", Vec3::Z),
        ] {
            let c = sky_weight(4096) * dirs.iter().map(|d| n.dot(*d).max(0.0)).sum::<f32>();
            let got = e.sh_irradiance(n);
            for k in 0..3 {
                let want = la[k] * c;
                assert!((got[k] - want).abs() <= 0.02 * want, "{name}, channel {k}: SH {} vs sky model {want}", got[k]);
            }
        }
        // Facing straight down sees no sky.
        assert!(e.sh_irradiance(-Vec3::Y).iter().all(|v| v.abs() < 1e-4));
        assert_eq!(e.direction, Vec3::new(0.3, 0.8, 0.5).normalize().to_array());
        // ARKit planes: R's 9, then G's, then B's.
        let p = e.sh_planes();
        assert_eq!((p[0], p[9], p[18], p[1]), (e.sh[0], e.sh[1], e.sh[2], e.sh[3]));
    }

    /// Under the clear sky the SH irradiance follows the shaped sky: c integrated with the
    /// sky's weights for the normals that see most of it, the sun side brighter than the side
    /// away from it, and an upward surface still gets La. (Order-2 SH smooth the
    /// circumsolar peak: the tolerance is 6 % for these normals.)
    #[test]
    fn sh_irradiance_follows_a_shaped_sky() {
        let la = [0.3f32, 0.35, 0.4];
        let sun = crate::sun::sun_direction_from_angles(30.0, 60.0);
        let model = crate::sky::SkyModel::HosekWilkie { turbidity: 3.0 };
        let e = EngineLight::with_sky(la, [1.0; 3], sun, Vec3::Y, model, sun);
        let dirs = hemisphere_directions(4096);
        let shapes = channel_shapes(model, sun);
        let c_of = |k: usize, n: Vec3| {
            sky_weight(4096) * dirs.iter().map(|d| shapes[k].factor(*d) * n.dot(*d).max(0.0)).sum::<f32>()
        };
        for (name, n) in [
            ("up", Vec3::Y),
            ("towards the sun", Vec3::new(sun.x, 1.0, sun.z).normalize()),
            ("away", Vec3::new(-sun.x, 1.0, -sun.z).normalize()),
        ] {
            let got = e.sh_irradiance(n);
            for k in 0..3 {
                let want = la[k] * c_of(k, n);
                assert!((got[k] - want).abs() <= 0.06 * want, "{name}, channel {k}: SH {} vs {want}", got[k]);
            }
        }
        for k in 0..3 {
            assert!((c_of(k, Vec3::Y) - 1.0).abs() < 2e-3);
        }
        let towards = e.sh_irradiance(Vec3::new(sun.x, 0.0, sun.z).normalize())[1];
        let away = e.sh_irradiance(Vec3::new(-sun.x, 0.0, -sun.z).normalize())[1];
        assert!(towards > 1.5 * away, "towards the sun {towards}, away {away}");
        // Red's share of the sun side passes blue's: the clear sky is whiter towards the sun
        // and the horizon than its mean.
        let side = Vec3::new(sun.x, 0.3, sun.z).normalize();
        assert!(c_of(0, side) > c_of(2, side), "red {} blue {}", c_of(0, side), c_of(2, side));
        // The uniform model is the closed form.
        let u = crate::sky::SkyModel::Uniform;
        assert_eq!(
            EngineLight::with_sky(la, [1.0; 3], sun, Vec3::Y, u, sun),
            EngineLight::new(la, [1.0; 3], sun, Vec3::Y)
        );
    }
}
