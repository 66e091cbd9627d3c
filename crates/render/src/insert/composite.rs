//! The composites: sunsky's (the object shaded by the model, the scene by the irradiance
//! ratio; `model` holds the rule, `shaders/composite.frag` is its GPU twin) and the thesis's
//! uncorrected pipeline with its two single corrections, for comparison.

use crate::renderer::InsertCapture;
use glam::Vec3;
use sunsky_model::model::{self, ColumnTerms, Columns, TermImage};
use sunsky_model::Light;

/// The composite under `light`: object pixels shaded by the model, scene pixels by the
/// irradiance ratio (`model::composite_scene`; `shaders/composite.frag` is the same rule on
/// the GPU, and a test holds the two equal). `terms`: the column terms (`model::ColumnTerms`:
/// bounce light, a shaped sky's channels) at every pixel of the after view without and with
/// the object; the object is shaded with the terms it receives, and the scene's ratio counts
/// what the object blocks and reflects: `E_k = La_k (c + t_sky_k) + Ld_k (s max(0, n.l) +
/// t_sun_k)`, before and after. None: the base model (zero terms, the same bits).
pub fn composite(
    before: &[[f32; 3]],
    a: &InsertCapture,
    terms: Option<(&TermImage, &TermImage)>,
    light: &Light,
    sun: Vec3,
) -> Vec<[f32; 3]> {
    let l: [f32; 3] = sun.normalize().into();
    let eps = model::zero_irradiance(light.la, light.ld);
    let none = ColumnTerms::default();
    let term = |img: Option<&TermImage>, i: usize| img.map_or(none, |t| t.at(i));
    (0..before.len())
        .map(|i| {
            if a.normal[i] == [0.0; 3] {
                return before[i]; // background: the camera's own pixel
            }
            // The after view's normals are unit (the G-buffer normalises them).
            let ndl = model::cos_incidence_unit(a.normal[i], l);
            let sun_after = model::sun_term(a.sun_shadow_after[i], ndl, true);
            let after = Columns::with_terms(a.sky_visibility_after[i], sun_after, &term(terms.map(|t| t.1), i));
            if a.is_object[i] {
                return model::radiance(a.albedo[i], light, &after);
            }
            let sun_before = model::sun_term(a.sun_shadow_before[i], ndl, true);
            let before_cols = Columns::with_terms(a.sky_visibility_before[i], sun_before, &term(terms.map(|t| t.0), i));
            let (eb, ea) = (model::irradiance(light, &before_cols), model::irradiance(light, &after));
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
            (true, false) => a.sky_visibility_before[i],
            (true, true) => a.sky_visibility_after[i],
            (false, false) => a.sky_fraction_before[i],
            (false, true) => a.sky_fraction_after[i],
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
            let y = rho * a.sun_shadow_before[i] as f64 * n.dot(l).max(0.0) as f64;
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
                    (rho[k] as f64 / std::f64::consts::PI
                        * (la[k] * sky(i, true) + ld[k] * a.sun_shadow_after[i] as f64 * ndl))
                        as f32
                });
            }
            // Eq 3.3: sum P_i S_i,after (d_i.n) / sum P_i S_i,prev (d_i.n) = c_after / c_before.
            let ratio = if a.sky_visibility_before[i] > 1e-6 {
                a.sky_visibility_after[i] / a.sky_visibility_before[i]
            } else {
                1.0
            };
            before[i].map(|x| x * ratio)
        })
        .collect();
    (out, la, ld)
}
