//! Photo mode's sky model (`--sky`): the scene file's, one named, or `auto`, which fits the
//! photo under the uniform sky and under the Hosek-Wilkie sky at each of
//! `sky::AUTO_TURBIDITIES` (a digital view each: the hemisphere lights weighted by the shape,
//! the bounce light too; rendered together, one frame and one bounce bake for all, by
//! `sky_views`, where the device allows) and compares them by held-out residual over image tiles
//! (`ChannelEstimate::held_out_rss`, summed over channels; each candidate with the bounces
//! `--bounces` gives it). Tiles, not pixels: neighbouring pixels are correlated. A shaped sky
//! must lower uniform's held-out residual by more than `SKY_MARGIN` to be chosen: uniform
//! stays wherever it is enough.

use super::digital_view::digital_view;
use super::fit::fit_bounces;
use super::options::{BounceSettings, Bounces};
use anyhow::Result;
use serde::Serialize;
use std::sync::Arc;
use sunsky_gpu::vk::VulkanCore;
use sunsky_io::capture::Capture;
use sunsky_io::scene::Scene;
use sunsky_model::model::TermImage;
use sunsky_model::sky::SkyModel;

/// A shaped sky must lower the uniform sky's held-out residual by more than this fraction.
pub const SKY_MARGIN: f64 = 0.02;

/// What `--sky` asks for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SkyArg {
    /// The scene file's `[sky] model` (uniform unless it says).
    Scene,
    /// Compare the candidates by held-out residual.
    Auto,
    Model(SkyModel),
}

impl std::str::FromStr for SkyArg {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "scene" => Ok(SkyArg::Scene),
            "auto" => Ok(SkyArg::Auto),
            _ => SkyModel::parse(s)
                .map(SkyArg::Model)
                .map_err(|e| format!("{e}; or scene (the scene file's) or auto (chosen by held-out residual)")),
        }
    }
}

impl SkyArg {
    /// The model a fixed choice names (None: `auto`).
    pub fn fixed(self, scene: &Scene) -> Option<SkyModel> {
        match self {
            SkyArg::Scene => Some(scene.sky),
            SkyArg::Model(m) => Some(m),
            SkyArg::Auto => None,
        }
    }
}

/// One candidate of `auto`.
#[derive(Clone, Debug, Serialize)]
pub struct SkyCandidate {
    pub model: String,
    /// Held-out residual, summed over channels (None where a channel had none).
    pub held_out_rss: Option<f64>,
    /// Bounces of its fit.
    pub bounces: usize,
}

/// What `--sky` chose, and why.
#[derive(Clone, Debug, Serialize)]
pub struct SkyChoiceReport {
    /// "auto", "scene" or "fixed".
    pub mode: &'static str,
    pub chosen: String,
    pub candidates: Vec<SkyCandidate>,
    pub reason: String,
    /// The scene file's shaped sky fits the photo clearly worse than the uniform sky
    /// (`check_scene_sky`): why the estimate is `uncertain`. None: no doubt (or not checked).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub doubt: Option<String>,
}

impl SkyChoiceReport {
    /// A choice that was not compared (`--sky scene` or a named model).
    pub fn fixed(arg: SkyArg, model: SkyModel) -> SkyChoiceReport {
        let mode = if arg == SkyArg::Scene { "scene" } else { "fixed" };
        let reason = if arg == SkyArg::Scene { "the scene file's [sky] model" } else { "as --sky named it" };
        SkyChoiceReport { mode, chosen: model.label(), candidates: vec![], reason: reason.into(), doubt: None }
    }

    /// Where the scene's sky was doubted, the estimate says so: `uncertain` (unless already
    /// degenerate), with the reason.
    pub fn flag(&self, e: &mut sunsky_model::estimator::Estimate) {
        let Some(why) = &self.doubt else { return };
        if !e.degenerate {
            e.uncertain = true;
        }
        let why = format!("sky: {why}");
        e.reason = Some(e.reason.take().map_or(why.clone(), |r| format!("{r}; {why}")));
    }
}

/// `--sky scene` with a shaped sky in the scene file: is it the photo's? The photo is fitted
/// under the scene's sky (`shaped`, its digital view) and under the uniform sky (one digital
/// view more), each with the base model (no bounce light: the same for both), and compared by
/// held-out residual as `--sky auto` compares. Where the uniform sky lowers the scene sky's by
/// more than `SKY_MARGIN`, the report doubts the scene's sky (`SkyChoiceReport::doubt`).
#[allow(clippy::too_many_arguments)]
pub fn check_scene_sky(
    core: &Arc<VulkanCore>,
    scene: &Scene,
    config: &crate::renderer::RenderConfig,
    lights: u32,
    footprint: u32,
    shaped: &Capture,
    radiance: &[[f32; 3]],
    clip_level: Option<f32>,
    opts: &sunsky_model::estimator::EstimateOptions,
    mut report: SkyChoiceReport,
) -> Result<SkyChoiceReport> {
    let opts = sunsky_model::estimator::EstimateOptions { clip_level, ..opts.clone() };
    let held_out = |view: &Capture| -> Result<Option<f64>> {
        let input = sunsky_model::estimator::EstimateInput { radiance, ..view.estimate_input() };
        let fit = fit_bounces(&input, &[], Bounces::Fixed(0), &opts)?;
        Ok(held_out_sum(&fit.estimate))
    };
    let hs = held_out(shaped)?;
    let (uniform, _) =
        digital_view(core, &Scene { sky: SkyModel::Uniform, ..scene.clone() }, config, lights, footprint, None)?;
    let hu = held_out(&uniform)?;
    report.candidates = vec![
        SkyCandidate { model: scene.sky.label(), held_out_rss: hs, bounces: 0 },
        SkyCandidate { model: SkyModel::Uniform.label(), held_out_rss: hu, bounces: 0 },
    ];
    let tiles = sunsky_model::estimator::JACKKNIFE_GRID;
    if let (Some(hs), Some(hu)) = (hs, hu) {
        if hu < hs * (1.0 - SKY_MARGIN) {
            report.doubt = Some(format!(
                "the scene file's {} fits the photo worse than the uniform sky: uniform lowers its held-out residual \
                 over {tiles}x{tiles} image tiles by {:.1} % (more than {:.0} %; both without bounce light); the photo \
                 may be under another sky (--sky auto compares them)",
                scene.sky,
                100.0 * (1.0 - hu / hs),
                100.0 * SKY_MARGIN
            ));
        } else {
            report.reason = format!(
                "{}; checked against the uniform sky: held-out residual {:.4} of the scene sky's",
                report.reason,
                if hs > 0.0 { hu / hs } else { 1.0 }
            );
        }
    }
    Ok(report)
}

/// The chosen sky's digital view (`digital_view`, with bounce light, the photo's radiance in
/// place), so the caller need not render it again.
pub struct ChosenSky {
    pub model: SkyModel,
    pub report: SkyChoiceReport,
    pub view: Capture,
    pub orders: Vec<TermImage>,
}

/// `--sky auto` on a photo's `radiance` (its `clip_level`): renders and fits each candidate and
/// chooses (module docs). `config` is the photo's size; `footprint` and `bounce` as the
/// estimate takes them.
#[allow(clippy::too_many_arguments)]
pub fn choose_sky(
    core: &Arc<VulkanCore>,
    scene: &Scene,
    config: &crate::renderer::RenderConfig,
    lights: u32,
    footprint: u32,
    bounce: BounceSettings,
    radiance: &[[f32; 3]],
    clip_level: Option<f32>,
    opts: &sunsky_model::estimator::EstimateOptions,
    progress: &mut dyn FnMut(&str),
) -> Result<ChosenSky> {
    let cfg = bounce.config();
    // `--bounces 0` fits without bounce light (the orders only check it): the candidates are
    // rendered without, the chosen one again with them.
    let no_bounces = bounce.bounces == Bounces::Fixed(0);
    let candidate_cfg = (!no_bounces).then_some(cfg);
    let mut opts = opts.clone();
    opts.clip_level = clip_level;
    let models: Vec<SkyModel> = std::iter::once(SkyModel::Uniform)
        .chain(sunsky_model::sky::AUTO_TURBIDITIES.iter().map(|&t| SkyModel::HosekWilkie { turbidity: t }))
        .collect();
    let mut candidates = vec![];
    let mut best: Option<(usize, f64, Capture, Vec<TermImage>)> = None;
    let mut uniform: Option<(f64, Capture, Vec<TermImage>)> = None;
    let mut consider = |i: usize, mut view: Capture, orders: Vec<TermImage>| -> Result<()> {
        let m = models[i];
        view.radiance = radiance.to_vec();
        let input = view.estimate_input();
        let fit = fit_bounces(&input, &orders, bounce.bounces, &opts)?;
        let held = held_out_sum(&fit.estimate);
        candidates.push(SkyCandidate { model: m.label(), held_out_rss: held, bounces: fit.bounces });
        let Some(h) = held else { return Ok(()) };
        if m == SkyModel::Uniform {
            uniform = Some((h, view, orders));
        } else if best.as_ref().is_none_or(|b| h < b.1) {
            best = Some((i, h, view, orders));
        }
        Ok(())
    };
    if !config.sky_candidates_each && super::sky_views::can_share(core, &models, lights) {
        // One frame and one bounce bake for all (`sky_views`): the same views, bit for bit.
        progress(&format!("sky: the {} candidates' digital views, in one frame and one bounce bake", models.len()));
        super::sky_views::candidate_views(
            core,
            scene,
            config,
            lights,
            footprint,
            candidate_cfg,
            &models,
            &mut consider,
        )?;
    } else {
        for (i, m) in models.iter().enumerate() {
            progress(&format!("sky {} of {}: {m}, its digital view and fit", i + 1, models.len()));
            let s = Scene { sky: *m, ..scene.clone() };
            let (view, orders) = digital_view(core, &s, config, lights, footprint, candidate_cfg)?;
            consider(i, view, orders)?;
        }
    }
    // Relative to uniform's; absolute where uniform's is 0 (a photo the uniform sky explains exactly).
    let list = |base: f64| {
        let of = |h: f64| if base > 0.0 { format!("{:.4}", h / base) } else { format!("{h:.3e} absolute") };
        candidates
            .iter()
            .map(|c| c.held_out_rss.map_or(format!("{}: n/a", c.model), |h| format!("{}: {}", c.model, of(h))))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let tiles = sunsky_model::estimator::JACKKNIFE_GRID;
    let (model, reason, view, orders) = match (uniform, best) {
        (Some((u, _, _)), Some((i, h, v, o))) if h < u * (1.0 - SKY_MARGIN) => (
            models[i],
            format!(
                "held-out residual over {tiles}x{tiles} image tiles, relative to the uniform sky's ({}): {} lowers it by {:.1} % (more than {:.0} %)",
                list(u),
                models[i],
                100.0 * (1.0 - h / u),
                100.0 * SKY_MARGIN
            ),
            v,
            o,
        ),
        (Some((u, uv, uo)), _) => (
            SkyModel::Uniform,
            format!(
                "held-out residual over {tiles}x{tiles} image tiles, relative to the uniform sky's ({}): no shaped sky lowers it by more than {:.0} %: uniform is enough",
                list(u),
                100.0 * SKY_MARGIN
            ),
            uv,
            uo,
        ),
        (None, _) => {
            // Nothing to compare with (too few tiles with pixels): the uniform sky, rendered again.
            let s = Scene { sky: SkyModel::Uniform, ..scene.clone() };
            let (mut v, o) = digital_view(core, &s, config, lights, footprint, candidate_cfg)?;
            v.radiance = radiance.to_vec();
            (SkyModel::Uniform, "no held-out residual (too few tiles with pixels): uniform".to_string(), v, o)
        }
    };
    let (view, orders) = if no_bounces {
        let s = Scene { sky: model, ..scene.clone() };
        let (mut v, o) = digital_view(core, &s, config, lights, footprint, Some(cfg))?;
        v.radiance = radiance.to_vec();
        (v, o)
    } else {
        (view, orders)
    };
    let report = SkyChoiceReport { mode: "auto", chosen: model.label(), candidates, reason, doubt: None };
    Ok(ChosenSky { model, report, view, orders })
}

/// A fit's held-out residual summed over channels (None where a channel had none): what the
/// sky candidates are compared by.
fn held_out_sum(e: &sunsky_model::estimator::Estimate) -> Option<f64> {
    e.channels.iter().map(|c| c.held_out_rss).sum()
}
