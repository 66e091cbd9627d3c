//! The composites: sunsky's (the object shaded by the model, the scene by the irradiance
//! ratio; `model` holds the rule, `shaders/composite.frag` is its GPU twin) and the thesis's
//! uncorrected pipeline with its two single corrections, for comparison.

use crate::model;
use crate::renderer::InsertCapture;
use glam::Vec3;

/// The composite for light (La, Ld) per channel: object pixels shaded by the model, scene
/// pixels by the irradiance ratio (`model::composite_scene`; `shaders/composite.frag` is the
/// same rule on the GPU, and a test holds the two equal).
pub fn composite(before: &[[f32; 3]], a: &InsertCapture, la: [f32; 3], ld: [f32; 3], sun: Vec3) -> Vec<[f32; 3]> {
    let l: [f32; 3] = sun.normalize().into();
    let eps = model::zero_irradiance(la, ld);
    (0..before.len())
        .map(|i| {
            if a.normal[i] == [0.0; 3] {
                return before[i]; // background: the camera's own pixel
            }
            // The after view's normals are unit (the G-buffer normalises them).
            let ndl = model::cos_incidence_unit(a.normal[i], l);
            let after = model::sun_term(a.s_after[i], ndl, true);
            if a.is_object[i] {
                return model::radiance(a.albedo[i], la, ld, a.c_after[i], after);
            }
            let eb = model::irradiance(la, ld, a.c_before[i], model::sun_term(a.s_before[i], ndl, true));
            let ea = model::irradiance(la, ld, a.c_after[i], after);
            model::composite_scene(before[i], a.albedo[i], eb, ea, eps)
        })
        .collect()
}

/// `composite` with bounce light (docs/bounce-light.md): `bounce` is the bounce light at every
/// pixel of the after view without and with the object (`b_sky` per unit La, `b_sun` per
/// unit Ld). The object is shaded with the bounce light it receives, and the scene's
/// irradiance ratio counts the bounce light the object blocks and reflects:
/// `E = La (c + b_sky) + Ld (s max(0, n.l) + b_sun)` per channel, before and after. Without
/// bounce light this is `composite`, bit for bit.
pub fn composite_bounce(
    before: &[[f32; 3]],
    a: &InsertCapture,
    bounce: Option<(&crate::capture::BounceColumns, &crate::capture::BounceColumns)>,
    la: [f32; 3],
    ld: [f32; 3],
    sun: Vec3,
) -> Vec<[f32; 3]> {
    let Some((bb, ba)) = bounce else { return composite(before, a, la, ld, sun) };
    let l: [f32; 3] = sun.normalize().into();
    let eps = model::zero_irradiance(la, ld);
    let e = |c: f32, sun: f32, sky_b: [f32; 3], sun_b: [f32; 3]| -> [f32; 3] {
        std::array::from_fn(|k| la[k] * (c + sky_b[k]) + ld[k] * (sun + sun_b[k]))
    };
    (0..before.len())
        .map(|i| {
            if a.normal[i] == [0.0; 3] {
                return before[i];
            }
            let ndl = model::cos_incidence_unit(a.normal[i], l);
            let after = model::sun_term(a.s_after[i], ndl, true);
            let ea = e(a.c_after[i], after, ba.sky[i], ba.sun[i]);
            if a.is_object[i] {
                return std::array::from_fn(|k| a.albedo[i][k] * model::INV_PI * ea[k]);
            }
            let eb = e(a.c_before[i], model::sun_term(a.s_before[i], ndl, true), bb.sky[i], bb.sun[i]);
            model::composite_scene(before[i], a.albedo[i], eb, ea, eps)
        })
        .collect()
}

/// Which of sunsky's corrections a thesis-style composite applies.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ThesisVariant {
    /// The estimate's columns carry the 1/pi the object shader (Eq 3.2) has.
    pub with_inv_pi: bool,
    /// The sky term is cosine-weighted (c) instead of the plain visible fraction (c').
    pub with_cosine: bool,
}

/// The thesis's pipeline: its estimate (Code snippet 4.2), its object shader (Eq 3.2) and its
/// shadow receiver (Eq 3.3), with the corrections `v` asks for. Returns the composite and the
/// La, Ld it estimated.
pub fn composite_thesis(
    before: &[[f32; 3]],
    a: &InsertCapture,
    sun: Vec3,
    v: ThesisVariant,
) -> (Vec<[f32; 3]>, [f64; 3], [f64; 3]) {
    let l = sun.normalize();
    let k_pi = if v.with_inv_pi { std::f64::consts::FRAC_1_PI } else { 1.0 };
    let sky = |i: usize, after: bool| -> f64 {
        (match (v.with_cosine, after) {
            (true, false) => a.c_before[i],
            (true, true) => a.c_after[i],
            (false, false) => a.c_flat_before[i],
            (false, true) => a.c_flat_after[i],
        }) as f64
    };
    // Snippet 4.2: per channel lstsq of radiance on [rho * c', rho * s * max(0, n.l)].
    let mut la = [0.0f64; 3];
    let mut ld = [0.0f64; 3];
    for k in 0..3 {
        let (mut aa, mut ab, mut bb, mut ay, mut by) = (0.0f64, 0.0, 0.0, 0.0, 0.0);
        for i in 0..before.len() {
            let n = Vec3::from(a.normal[i]);
            if n == Vec3::ZERO || a.is_object[i] {
                continue;
            }
            let rho = a.albedo[i][k] as f64 * k_pi;
            let x = rho * sky(i, false);
            let y = rho * a.s_before[i] as f64 * n.dot(l).max(0.0) as f64;
            let r = before[i][k] as f64;
            aa += x * x;
            ab += x * y;
            bb += y * y;
            ay += x * r;
            by += y * r;
        }
        let det = aa * bb - ab * ab;
        if det > 0.0 {
            la[k] = (bb * ay - ab * by) / det;
            ld[k] = (aa * by - ab * ay) / det;
        }
    }
    let out = (0..before.len())
        .map(|i| {
            let n = Vec3::from(a.normal[i]);
            if n == Vec3::ZERO {
                return before[i];
            }
            if a.is_object[i] {
                let ndl = n.dot(l).max(0.0) as f64;
                let rho = a.albedo[i];
                return std::array::from_fn(|k| {
                    (rho[k] as f64 / std::f64::consts::PI * (la[k] * sky(i, true) + ld[k] * a.s_after[i] as f64 * ndl))
                        as f32
                });
            }
            // Eq 3.3: sum P_i S_i,after (d_i.n) / sum P_i S_i,prev (d_i.n) = c_after / c_before.
            let ratio = if a.c_before[i] > 1e-6 { a.c_after[i] / a.c_before[i] } else { 1.0 };
            before[i].map(|x| x * ratio)
        })
        .collect();
    (out, la, ld)
}
