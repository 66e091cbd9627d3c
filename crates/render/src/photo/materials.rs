//! `--material-gains`: the twin's material colours recalibrated from the photo
//! (`sunsky_model::materials`). The gains are fitted on the digital view's columns, with the
//! bounces the first fit chose, to the photo as read (through its response). The digital view's
//! albedo is then scaled by each pixel's material gain, and the light is fitted again on it;
//! where that fit chooses other bounces, the gains are fitted again with those (`calibrate`).
//! A pixel whose footprint mixes materials has no single gain, and one that spans two faces
//! a gain biased by where the footprint's grid puts the edge: both are left out of that fit.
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

use super::fit::{fit_bounces, BounceFit};
use super::options::Bounces;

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
    /// The bounce orders the gains were fitted with, in turn (`calibrate`), and whether the
    /// light's fit on the last gains chose the same (false: the rounds ended on a cycle or at
    /// their limit, and the estimate says `uncertain`). Where the gains were given (a shared
    /// fit's), the bounces this photo's samples for them were taken with.
    pub bounces: Vec<usize>,
    pub bounces_agreed: bool,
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
    /// The bounces this photo's samples for the shared fit were taken with (its first pass's
    /// last round): the light on the shared gains should choose them again (`calibrate`).
    pub bounces: usize,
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
                bounces: r.bounces.last().copied().unwrap_or(0),
            },
        })
        .collect())
}

/// The gains fitted to `input` (the digital view with the photo's radiance as read) with
/// `bounces` (`orders`; `calibrate` chooses them), and the report; with `given`
/// (`--share-materials`' second pass), those gains instead.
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
        bounces: vec![bounces],
        bounces_agreed: true,
        fit,
        sums,
    })
}

/// Rounds of `calibrate` at most: one per bounce order a fit compares (0 included), as the
/// response's rounds.
pub const GAIN_ROUNDS: usize = super::options::AUTO_MAX_BOUNCES as usize + 1;

/// The gains fitted with `first_bounces` (the first fit's), the light fitted again on the
/// albedo they scale (`refit`), and while that fit chooses other bounces, the gains fitted again
/// with those (`fit_gains(bounces)`, always from the twin's own albedo). Gains fitted with fewer
/// bounces than the light is then fitted with take up the missing bounce light as colour: on
/// the path-traced kiosk with its colours off 15 % (160x120) the first fit chose one bounce,
/// the light on the gained albedo two, and the light was 3.9 % off; with the gains fitted with
/// two as well, 2.2 % (docs/imperfect-twins.md). The rounds end where the fit chooses bounces
/// the gains were fitted with already: agreement, or a cycle or `GAIN_ROUNDS` (`bounces_agreed`
/// false: `flag` says `uncertain`). Gains `given` (`--share-materials`' second pass, with the
/// bounces this photo's samples for them were taken with) take one round, and agree where the
/// light on them chooses those bounces again. Returns the report (its `bounces`: the orders in
/// turn) and the light's fit on the last gains.
pub(super) fn calibrate(
    first_bounces: usize,
    given: Option<usize>,
    fit_gains: &mut dyn FnMut(usize) -> Result<MaterialsReport>,
    refit: &mut dyn FnMut(&GainFit) -> Result<BounceFit>,
) -> Result<(MaterialsReport, BounceFit)> {
    let (mut bounces, mut tried) = (given.unwrap_or(first_bounces), Vec::new());
    loop {
        let mut report = fit_gains(bounces)?;
        tried.push(bounces);
        let fit = refit(&report.fit)?;
        match super::fit::next_bounces(&tried, fit.bounces, GAIN_ROUNDS).filter(|_| given.is_none()) {
            Some(b) => bounces = b,
            None => {
                report.bounces_agreed = tried.last() == Some(&fit.bounces);
                report.bounces = tried;
                return Ok((report, fit));
            }
        }
    }
}

/// The light fitted (`fit_bounces`, `bounces` as `--bounces` asks) on `input` with its
/// albedo scaled by `gains` (`gained_albedo`; `labels` each pixel's material).
pub(super) fn fit_gained(
    input: &EstimateInput<'_>,
    labels: &[u16],
    orders: &[TermImage],
    bounces: Bounces,
    gains: &GainFit,
    opts: &EstimateOptions,
) -> Result<BounceFit> {
    match gained_albedo(input.albedo, labels, gains) {
        Some(albedo) => fit_bounces(&EstimateInput { albedo: &albedo, ..*input }, orders, bounces, opts),
        None => fit_bounces(input, orders, bounces, opts),
    }
}

impl MaterialsReport {
    /// `uncertain` where the gains and the light's bounces did not agree (`calibrate`).
    pub fn flag(&self, e: &mut Estimate) {
        if !self.bounces_agreed {
            let why = format!(
                "materials: the gains and the light's bounces did not agree (the gains fitted with {:?} bounces in turn)",
                self.bounces
            );
            super::response::flag(e, Some(why));
        }
    }
}

/// `c`'s albedo scaled by each pixel's material gain; a foreground pixel without a label (its
/// footprint mixes materials or spans two faces) gets albedo 0, which the estimator's albedo
/// floor leaves out.
pub(super) fn apply(c: &mut Capture, gains: &GainFit) {
    if let Some(a) = gained_albedo(&c.albedo, &c.material, gains) {
        c.albedo = a;
    }
}

/// `albedo` scaled by each pixel's material gain (`labels`), as `apply` scales a capture's
/// (None where the labels do not match the albedo).
pub(super) fn gained_albedo(albedo: &[[f32; 3]], labels: &[u16], gains: &GainFit) -> Option<Vec<[f32; 3]>> {
    if labels.len() != albedo.len() {
        return None;
    }
    let gained = albedo
        .iter()
        .zip(labels)
        .map(|(rho, &m)| {
            if m == NO_LABEL {
                [0.0; 3]
            } else {
                let g = gains.gain(m);
                std::array::from_fn(|k| rho[k] * g[k] as f32)
            }
        })
        .collect();
    Some(gained)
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

#[cfg(test)]
mod tests {
    use super::*;
    use sunsky_model::estimator::estimate;

    /// A fit of 64 pixels half in sun (its values do not matter here: only its bounces do).
    fn light_fit(bounces: usize) -> BounceFit {
        let n = 64;
        let (albedo, normal) = (vec![[0.5; 3]; n], vec![[0.0, 1.0, 0.0]; n]);
        let s: Vec<f32> = (0..n).map(|i| (i % 2) as f32).collect();
        let c: Vec<f32> = (0..n).map(|i| 0.5 + 0.005 * i as f32).collect();
        let y: Vec<[f32; 3]> = (0..n).map(|i| [0.5 / std::f32::consts::PI * (0.3 * c[i] + s[i]); 3]).collect();
        let input = EstimateInput {
            width: 8,
            height: 8,
            albedo: &albedo,
            normal: &normal,
            sun_shadow: &s,
            sky_visibility: &c,
            radiance: &y,
            depth: None,
            terms: None,
            sun_direction: [0.0, 1.0, 0.0],
            up: [0.0, 1.0, 0.0],
        };
        BounceFit { estimate: estimate(&input, &EstimateOptions::default()).unwrap(), bounces, choice: None }
    }

    /// A report whose gain fit carries the bounces it was made with (in `la[0]`).
    fn report(bounces: usize) -> MaterialsReport {
        let la = [bounces as f64; 3];
        let fit = GainFit { gains: vec![], la, ld: [0.0; 3], sweeps: [0; 3], prior: 0.1, convention: "" };
        let (prior, convention) = (fit.prior, fit.convention);
        let (before_la, before_ld) = ([None; 3], [None; 3]);
        let materials = vec![];
        MaterialsReport {
            prior,
            convention,
            materials,
            before_la,
            before_ld,
            shared: None,
            bounces: vec![bounces],
            bounces_agreed: true,
            fit,
            sums: None,
        }
    }

    /// `calibrate` with the light's fit choosing `chosen` in turn: the bounces the gains were
    /// fitted with, whether they agreed, and whether the estimate was flagged for it.
    fn rounds(first: usize, given: Option<usize>, chosen: &[usize]) -> (Vec<usize>, bool, bool) {
        let (mut fitted, mut lit_on) = (vec![], vec![]);
        let (r, fit) = calibrate(
            first,
            given,
            &mut |b| {
                fitted.push(b);
                Ok(report(b))
            },
            &mut |g| {
                lit_on.push(g.la[0] as usize);
                Ok(light_fit(chosen[lit_on.len() - 1]))
            },
        )
        .unwrap();
        assert_eq!(lit_on, fitted, "each round's light is fitted on that round's gains");
        let round = lit_on.len();
        assert_eq!(r.bounces, fitted, "the report lists the bounces the gains were fitted with");
        assert_eq!(r.fit.la[0], *fitted.last().unwrap() as f64, "the report is the last round's");
        assert_eq!(fit.bounces, chosen[round - 1], "and so is the light's fit");
        let mut e = fit.estimate.clone();
        r.flag(&mut e);
        let flagged =
            e.uncertain && e.reason.is_some_and(|w| w.contains("gains and the light's bounces did not agree"));
        (r.bounces, r.bounces_agreed, flagged)
    }

    #[test]
    fn the_gains_are_fitted_again_with_the_bounces_the_light_on_them_chooses() {
        // The kiosk's case: the first fit one bounce, the light on the gains two.
        assert_eq!(rounds(1, None, &[2, 2]), (vec![1, 2], true, false));
        assert_eq!(rounds(2, None, &[2]), (vec![2], true, false), "agreed at once: one round");
        assert_eq!(rounds(1, None, &[2, 1]), (vec![1, 2], false, true), "a cycle ends the rounds, uncertain");
        assert_eq!(rounds(0, None, &[1, 2, 3, 4]), (vec![0, 1, 2, 3], false, true), "the limit");
        assert_eq!(GAIN_ROUNDS, 4);
        // Shared gains: one round, at the bounces this photo's samples for them were taken with.
        assert_eq!(rounds(1, Some(2), &[2]), (vec![2], true, false), "given gains, the light agrees");
        assert_eq!(rounds(1, Some(2), &[1]), (vec![2], false, true), "given gains, the light chose other bounces");
    }
}
