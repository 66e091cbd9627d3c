//! `--material-gains`: the twin's material colours recalibrated from the photo
//! (`sunsky_model::materials`). The gains are fitted on the digital view's columns, with the
//! bounces the first fit chose, to the photo as read (through its response). The digital view's
//! albedo is then scaled by each pixel's material gain, and the light is fitted again on it.
//! A pixel whose footprint mixes materials has no single gain, so it is left out of that fit.
//! The bounce light is scaled with the pixel that receives it, not with the surfaces it came
//! from: a first-order correction.

use anyhow::{anyhow, Result};
use serde::Serialize;
use sunsky_io::capture::Capture;
use sunsky_io::scene::Scene;
use sunsky_model::estimator::{gain_samples, Estimate, EstimateInput, EstimateOptions};
use sunsky_model::materials::{fit_gains, GainFit, NO_LABEL};
use sunsky_model::model::TermImage;

/// One material's gains, for the JSON.
#[derive(Clone, Debug, Serialize)]
pub struct MaterialReport {
    /// The scene's material index and name.
    pub material: u16,
    pub name: String,
    pub gain: [f64; 3],
    pub stderr: [f64; 3],
    pub pixels: [usize; 3],
    /// Per channel: fitted, or held at 1 (too few pixels, or the photo does not determine it).
    pub fitted: [bool; 3],
}

/// What `--material-gains` found.
#[derive(Clone, Debug, Serialize)]
pub struct MaterialsReport {
    pub prior: f64,
    pub convention: &'static str,
    pub materials: Vec<MaterialReport>,
    /// La and Ld of the fit before the gains.
    pub before_la: [Option<f64>; 3],
    pub before_ld: [Option<f64>; 3],
    #[serde(skip)]
    pub fit: GainFit,
}

/// The gains fitted to `input` (the digital view with the photo's radiance as read) with the
/// first fit's `bounces` (`orders`), and the report.
pub(super) fn fit(
    input: &EstimateInput<'_>,
    labels: &[u16],
    orders: &[TermImage],
    bounces: usize,
    before: &Estimate,
    names: &[String],
    opts: &EstimateOptions,
) -> Result<MaterialsReport> {
    if labels.is_empty() {
        return Err(anyhow!("--material-gains: the digital view carries no material labels"));
    }
    let with = super::fit::with_bounces(input, orders, bounces);
    let samples = gain_samples(&with, labels, opts)?;
    let fit = fit_gains(&samples).map_err(|e| anyhow!("--material-gains: {e}"))?;
    let name = |m: u16| names.get(m as usize).cloned().unwrap_or_else(|| format!("material {m}"));
    let materials = fit
        .gains
        .iter()
        .map(|g| MaterialReport {
            material: g.material,
            name: name(g.material),
            gain: g.gain,
            stderr: g.stderr,
            pixels: g.pixels,
            fitted: g.fitted,
        })
        .collect();
    Ok(MaterialsReport {
        prior: fit.prior,
        convention: fit.convention,
        materials,
        before_la: before.la(),
        before_ld: before.ld(),
        fit,
    })
}

/// `c`'s albedo scaled by each pixel's material gain; a foreground pixel without a label (its
/// footprint mixes materials) gets albedo 0, which the estimator's albedo floor leaves out.
pub(super) fn apply(c: &mut Capture, gains: &GainFit) {
    if c.material.len() != c.albedo.len() {
        return;
    }
    for (rho, &m) in c.albedo.iter_mut().zip(&c.material) {
        if m == NO_LABEL {
            *rho = [0.0; 3];
        } else {
            let g = gains.gain(m);
            (0..3).for_each(|k| rho[k] *= g[k] as f32);
        }
    }
}

/// Each material's name for the report: the meshes that use it (a built-in shape's material
/// is named after its shape), else its own name.
pub fn material_names(scene: &Scene) -> Vec<String> {
    (0..scene.materials.len())
        .map(|m| {
            let meshes: Vec<&str> = scene.meshes.iter().filter(|x| x.material == m).map(|x| x.name.as_str()).collect();
            if meshes.is_empty() {
                scene.materials[m].name.clone()
            } else {
                meshes.join(", ")
            }
        })
        .collect()
}

/// `scene` with its material colours multiplied by the gains (clamped to [0, 1], the range of
/// a reflectance): the calibrated twin (`--write-twin`).
pub fn calibrated_scene(scene: &Scene, gains: &GainFit) -> Scene {
    let mut s = scene.clone();
    for (m, mat) in s.materials.iter_mut().enumerate() {
        // Materials from LABELS - 1 on share the last label, and its gain.
        let g = gains.gain(m.min(sunsky_model::materials::LABELS - 1) as u16);
        (0..3).for_each(|k| mat.colour[k] = (mat.colour[k] * g[k] as f32).clamp(0.0, 1.0));
    }
    s
}
