//! Hemisphere lights: N directions over the upper world hemisphere (+Y), and the orthographic
//! shadow projection every directional light (sun included) uses.
//!
//! Scheme (deterministic, documented in docs/architecture.md): a Fibonacci spiral with equal-area
//! spacing. Light i has `cos(theta_i) = 1 - (i + 0.5) / N` (uniform in cos theta, so every light
//! stands for the same solid angle 2*pi/N) and azimuth `phi_i = i * golden_angle`. With those
//! weights the cosine-weighted sky visibility is
//! ```text
//! c = (1/pi) * sum_i V_i * max(0, n.d_i) * (2*pi/N) = (2/N) * sum_i V_i * max(0, n.d_i),
//! ```
//! and an unoccluded upward point gets exactly c = (2/N) * sum_i cos(theta_i) = 1.

use glam::Vec3;

/// Most hemisphere lights one render accepts (the shadow-map array takes them in batches; the
/// light records hold the digital view's N and the camera view's M at most this each).
pub const MAX_LIGHTS: u32 = 8192;

/// Per-light record as the shaders read it (std430: three vec4s).
/// `right`, `up`: the light's image-plane axes; `dir.xyz`: unit vector towards the light;
/// `dir.w`: the sky's relative radiance `f(d)` there (`crate::sky`; 1 for the uniform sky),
/// the weight every sum of the sky over lights gives it. `right.w`, `up.w`: 0, except under
/// `ShapeChannel::GreenRedBlue`, where they carry red's and blue's `f(d)` (dir.w is green's)
/// for `sky_visibility_rgb.frag`; every other reader takes the axes' xyz only.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct LightGpu {
    pub right: [f32; 4],
    pub up: [f32; 4],
    pub dir: [f32; 4],
}

/// The N directions of the hemisphere lights, world space, unit length, all with y > 0.
pub fn hemisphere_directions(n: u32) -> Vec<Vec3> {
    let golden = std::f64::consts::PI * (3.0 - 5.0f64.sqrt());
    (0..n)
        .map(|i| {
            let z = 1.0 - (i as f64 + 0.5) / n as f64;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let phi = i as f64 * golden;
            Vec3::new((r * phi.cos()) as f32, z as f32, (r * phi.sin()) as f32).normalize()
        })
        .collect()
}

/// M directions spread uniformly over the whole sphere (the bounce maps, `renderer::bounce`):
/// the same spiral with `cos(theta_i) = 1 - (2i + 1) / M`, so each stands for 4 pi / M and
/// the bounce gather weighs each by (1/pi) (4 pi / M) = 4/M.
pub fn sphere_directions(m: u32) -> Vec<Vec3> {
    let golden = std::f64::consts::PI * (3.0 - 5.0f64.sqrt());
    (0..m)
        .map(|i| {
            let z = 1.0 - (2.0 * i as f64 + 1.0) / m as f64;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let phi = i as f64 * golden;
            Vec3::new((r * phi.cos()) as f32, z as f32, (r * phi.sin()) as f32).normalize()
        })
        .collect()
}

/// Weight of each light in the sky-visibility sum: 2/N.
pub fn sky_weight(n: u32) -> f32 {
    2.0 / n as f32
}

/// The shadow-projection basis of a directional light towards `dir`, sky weight 1 (uniform).
pub fn light_basis(dir: Vec3) -> LightGpu {
    light_basis_weighted(dir, 1.0)
}

/// The shadow-projection basis of a directional light towards `dir`, with sky weight `f`.
pub fn light_basis_weighted(dir: Vec3, f: f32) -> LightGpu {
    let d = dir.normalize();
    let helper = if d.y.abs() < 0.99 { Vec3::Y } else { Vec3::X };
    let right = helper.cross(d).normalize();
    let up = d.cross(right);
    LightGpu { right: right.extend(0.0).into(), up: up.extend(0.0).into(), dir: d.extend(f).into() }
}

/// Shadow-map coordinates of world point `p` for a light (as the shaders compute them): x, y in
/// [-1, 1] over the scene's bounding sphere (centre `c`, half extent `r`), depth in [0, 1] with 0
/// nearest the light.
pub fn project(light: &LightGpu, c: Vec3, r: f32, p: Vec3) -> Vec3 {
    let q = p - c;
    let right = Vec3::from_slice(&light.right[..3]);
    let up = Vec3::from_slice(&light.up[..3]);
    let dir = Vec3::from_slice(&light.dir[..3]);
    Vec3::new(q.dot(right) / r, q.dot(up) / r, (r - q.dot(dir)) / (2.0 * r))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn directions_are_unit_upper_and_weights_integrate_to_one_for_up() {
        for n in [1, 9, 64, 2048] {
            let d = hemisphere_directions(n);
            assert_eq!(d.len(), n as usize);
            assert!(d.iter().all(|v| v.y > 0.0 && (v.length() - 1.0).abs() < 1e-5));
            let c: f32 = d.iter().map(|v| v.y.max(0.0)).sum::<f32>() * sky_weight(n);
            assert!((c - 1.0).abs() < 1e-4, "n={n}: c={c}");
        }
    }

    #[test]
    fn sphere_directions_cover_both_halves_with_weight_four_over_m() {
        for m in [16u32, 64, 256] {
            let d = sphere_directions(m);
            assert_eq!(d.iter().filter(|v| v.y > 0.0).count(), m as usize / 2);
            // An unoccluded upward point: (4/M) sum over the upper half of cos = 1.
            let c: f32 = d.iter().map(|v| v.y.max(0.0)).sum::<f32>() * 4.0 / m as f32;
            assert!((c - 1.0).abs() < 2e-3, "m={m}: c={c}");
        }
    }

    #[test]
    fn tilted_plane_closed_form() {
        let d = hemisphere_directions(4096);
        for tilt in [0.0f32, 30.0, 60.0, 90.0] {
            let t = tilt.to_radians();
            let n = Vec3::new(t.sin(), t.cos(), 0.0);
            let c: f32 = d.iter().map(|v| v.dot(n).max(0.0)).sum::<f32>() * sky_weight(4096);
            assert!((c - (1.0 + t.cos()) / 2.0).abs() < 2e-3, "tilt {tilt}: {c}");
        }
    }

    #[test]
    fn basis_is_orthonormal_and_depth_grows_away_from_light() {
        let l = light_basis(Vec3::new(0.3, 0.8, -0.2));
        let near = project(&l, Vec3::ZERO, 2.0, Vec3::from_slice(&l.dir[..3]));
        let far = project(&l, Vec3::ZERO, 2.0, -Vec3::from_slice(&l.dir[..3]));
        assert!(near.z < far.z && near.z.abs() < 0.26 && (far.z - 0.75).abs() < 1e-5);
        let up = light_basis(Vec3::Y);
        assert!(Vec3::from_slice(&up.right[..3]).dot(Vec3::from_slice(&up.up[..3])).abs() < 1e-6);
    }
}
