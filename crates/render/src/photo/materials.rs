//! `--material-gains`: the twin's material colours recalibrated from the photo
//! (`sunsky_model::materials`). The gains are fitted on the digital view's columns, with the
//! bounces the first fit chose, to the photo as read (through its response). The digital view's
//! albedo is then scaled by each pixel's material gain, and the light is fitted again on it.
//! A pixel whose footprint mixes materials has no single gain, so it is left out of that fit.
//! The bounce light is scaled with the pixel that receives it, not with the surfaces it came
//! from: a first-order correction.
//!
//! Several photos of one twin (`estimate --share-materials`) share the gains: each photo's
//! samples from a first pass, one fit over all of them (`fit_gains_shared`, each photo with
//! its own light), then each photo's light again on its albedo times the shared gains
//! (`SharedGains`, given to `fit` instead of fitting).

use anyhow::{anyhow, Result};
use serde::Serialize;
use sunsky_io::capture::Capture;
use sunsky_io::scene::Scene;
use sunsky_model::estimator::{gain_samples, Estimate, EstimateInput, EstimateOptions};
use sunsky_model::materials::{fit_gains_of, fit_gains_shared, GainFit, GainSums, NO_LABEL};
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
    /// `--share-materials`: the gains are those several photos share, not this photo's own.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shared: Option<SharedGainsReport>,
    #[serde(skip)]
    pub fit: GainFit,
    /// What a shared fit needs of the samples the gains were fitted to (each material's sums;
    /// None where the gains were given).
    #[serde(skip)]
    pub sums: Option<GainSums>,
}

/// What the JSON says of gains several photos share.
#[derive(Clone, Debug, Serialize)]
pub struct SharedGainsReport {
    /// The photos the gains were fitted to.
    pub photos: usize,
    /// This photo's own gains (its first pass), material by material as `materials`: how far
    /// the photo alone would have put them.
    pub own: Vec<[f64; 3]>,
}

/// Gains several photos of one twin share, for one of them (`shared_gains`).
#[derive(Clone, Debug)]
pub struct SharedGains {
    pub fit: GainFit,
    pub report: SharedGainsReport,
}

/// The gains shared by the photos whose first-pass reports are `reports` (each fitted its own
/// gains, so each carries its samples): one fit over all their samples, each photo with its
/// own light. In the photos' order.
pub fn shared_gains(reports: &[&MaterialsReport]) -> Result<Vec<SharedGains>> {
    let sums = reports
        .iter()
        .enumerate()
        .map(|(i, r)| {
            r.sums.clone().ok_or_else(|| anyhow!("--share-materials: photo {} fitted no gains of its own", i + 1))
        })
        .collect::<Result<Vec<_>>>()?;
    let shared = fit_gains_shared(&sums).map_err(|e| anyhow!("--share-materials: {e}"))?;
    Ok(reports
        .iter()
        .enumerate()
        .map(|(p, r)| SharedGains {
            fit: shared.for_photo(p),
            report: SharedGainsReport {
                photos: reports.len(),
                own: shared.gains.iter().map(|g| r.fit.gain(g.material)).collect(),
            },
        })
        .collect())
}

/// The gains fitted to `input` (the digital view with the photo's radiance as read) with the
/// first fit's `bounces` (`orders`), and the report; with `given` (`--share-materials`' second
/// pass), those gains instead.
#[allow(clippy::too_many_arguments)]
pub(super) fn fit(
    given: Option<&SharedGains>,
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
    let (fit, sums, shared) = match given {
        Some(g) => (g.fit.clone(), None, Some(g.report.clone())),
        None => {
            let with = super::fit::with_bounces(input, orders, bounces);
            let sums = GainSums::of(&gain_samples(&with, labels, opts)?);
            (fit_gains_of(&sums).map_err(|e| anyhow!("--material-gains: {e}"))?, Some(sums), None)
        }
    };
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
        shared,
        fit,
        sums,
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
        let g = material_gain(gains, m);
        (0..3).for_each(|k| mat.colour[k] = (mat.colour[k] * g[k]).clamp(0.0, 1.0));
    }
    s
}

/// Scene material `m`'s gains as a scene file's colours take them (materials from `LABELS - 1`
/// on share the last label, and its gain).
pub fn material_gain(gains: &GainFit, m: usize) -> [f32; 3] {
    gains.gain(m.min(sunsky_model::materials::LABELS - 1) as u16).map(|g| g as f32)
}
