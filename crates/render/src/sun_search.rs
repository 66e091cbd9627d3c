//! The sun from the data (`estimate --photo ... --sun-search`): the direction towards the sun
//! whose sun shadow makes the fit explain the photo best. The score of a candidate is the
//! residual sum of squares of the plain fit (all three channels) with the candidate's `s` and
//! `max(0, n.l)`; each candidate costs one sun map, one `s` pass and one fit (the G-buffer and
//! c are the scene's whatever the sun: rendered once).
//!
//! Search: coarse over candidate directions (from a start, a spiral over the cap of
//! `cone_deg` around it; from scratch, the hemisphere lights' own directions), then a pattern
//! search from each of the best `STARTS` (8 neighbours in the tangent plane, the step halved
//! until `min_step_deg`). Steps of a degree or more score `s` softened by a 3x3 box over the
//! photo's pixels (a shadow edge that moves by less than a pixel changes `s` by a fraction,
//! not all at once: the score is smooth where the steps are large), smaller steps the
//! footprint-averaged `s` as the estimate uses it.
//!
//! Uncertainty: from the score's curvature at the optimum along two tangent axes,
//! `sigma = sqrt(2 s2 / k)` with s2 the residual variance per pixel and channel, times
//! `sqrt(pixels / tiles)` for the correlation of neighbouring pixels (the estimator's 8x8
//! jackknife tiles as the independent units), and never below the last step. Where the
//! curvature is not positive on both axes, or sigma passes `max_uncertainty_deg`, or the
//! photo shows no sunlight to place (Ld within `MIN_LD_SIGMAS` standard errors of 0, or the
//! sun's term explaining less than half of what a sky-only fit leaves), the shadows do not
//! determine the sun, and the result says so instead of offering a direction.

use crate::renderer::{FrameParams, RenderConfig, Renderer};
use anyhow::{bail, Result};
use glam::Vec3;
use serde::Serialize;
use std::sync::Arc;
use sunsky_gpu::vk::VulkanCore;
use sunsky_io::scene::Scene;
use sunsky_model::estimator::{estimate, EstimateInput, EstimateOptions, Method};

/// Pattern searches run from this many of the best coarse candidates (local minima).
const STARTS: usize = 3;

/// A sun is there to find when its Ld is at least this many standard errors in every channel
/// at the best direction...
const MIN_LD_SIGMAS: f64 = 3.0;
/// ... and the fit with it leaves at most this fraction of a sky-only fit's residual.
const MAX_RSS_FRACTION: f64 = 0.5;

/// How to search.
#[derive(Clone, Debug)]
pub struct SunSearchSettings {
    /// Refine from here (the scene's sun); None: from scratch over the whole sky.
    pub start: Option<Vec3>,
    /// Refining: the coarse candidates cover this cone around the start.
    pub cone_deg: f32,
    /// Coarse candidates (refining: in the cone; from scratch: over the hemisphere).
    pub coarse: u32,
    /// The pattern search stops below this step.
    pub min_step_deg: f32,
    /// Above this uncertainty the sun counts as not determined.
    pub max_uncertainty_deg: f64,
}

/// What `--sun-search` asks for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SunSearchMode {
    /// Correct a scene's sun that is off (a clock or heading error): a cone around it.
    Refine,
    /// The whole sky.
    Scratch,
}

impl std::str::FromStr for SunSearchMode {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "refine" => Ok(SunSearchMode::Refine),
            "scratch" => Ok(SunSearchMode::Scratch),
            _ => Err(format!("'{s}': must be refine (a cone around the scene's sun) or scratch (the whole sky)")),
        }
    }
}

impl SunSearchSettings {
    /// `--sun-search refine` (from `start`: 64 candidates in the cone) or `scratch` (128 over
    /// the sky).
    pub fn for_mode(mode: SunSearchMode, start: Vec3) -> SunSearchSettings {
        let refine = mode == SunSearchMode::Refine;
        SunSearchSettings {
            start: refine.then_some(start),
            coarse: if refine { 64 } else { 128 },
            ..Default::default()
        }
    }
}

impl Default for SunSearchSettings {
    fn default() -> Self {
        SunSearchSettings { start: None, cone_deg: 20.0, coarse: 64, min_step_deg: 0.125, max_uncertainty_deg: 3.0 }
    }
}

/// The candidates' sun maps have this many times the texels a side of the estimate's shadow
/// maps. A shadow edge then moves a quarter as far per texel of map bias: on the four scenes'
/// path-traced photos (160x120, from 9 and 14 degrees off, photo mode's 1024-texel maps) the
/// direction found came 0.32, 0.47, 0.36 and 2.62 degrees from the truth at scale 1 and 0.18,
/// 0.19, 0.17 and 1.36 at scale 2; `estimate --photo --sun-search refine` took 22-28 s
/// against 23-26 s (docs/sun.md).
pub const SUN_MAP_SCALE: u32 = 2;
/// The largest sun map the search renders (the renderer's limit).
const MAX_SUN_MAP_RES: u32 = 8192;

/// What the search found.
#[derive(Clone, Debug, Serialize)]
pub struct SunSearchResult {
    /// Unit, towards the sun, scene frame (the best candidate even when not determined).
    pub direction: [f32; 3],
    pub elevation_deg: f64,
    /// Scene azimuth, degrees from +Z towards +X.
    pub azimuth_deg: f64,
    /// One standard deviation of the direction, degrees (None: not determined).
    pub uncertainty_deg: Option<f64>,
    /// Whether the shadows determine the sun; if not, `reason` says why.
    pub determined: bool,
    pub reason: Option<String>,
    /// Candidates evaluated (each one sun map, one `s` pass, one fit): coarse, fine, in all.
    pub candidates_coarse: usize,
    pub candidates_fine: usize,
    pub candidates: usize,
    /// The start and how far the result is from it (refining only).
    pub start: Option<[f32; 3]>,
    pub moved_deg: Option<f64>,
    /// The best score (residual sum of squares) and the start's.
    pub score: f64,
    pub start_score: Option<f64>,
}

impl SunSearchResult {
    /// Where the shadows did not determine the sun, the estimate made with the scene's says
    /// so: `uncertain` (unless already degenerate), with the search's reason.
    pub fn flag(&self, e: &mut sunsky_model::estimator::Estimate) {
        let Some(why) = &self.reason else { return };
        if !e.degenerate {
            e.uncertain = true;
        }
        let why = format!("sun search: {why}; the scene's sun was used");
        e.reason = Some(e.reason.take().map_or(why.clone(), |r| format!("{r}; {why}")));
    }
}

/// Angle between two directions, degrees.
pub fn angle_deg(a: Vec3, b: Vec3) -> f64 {
    (a.normalize().dot(b.normalize()) as f64).clamp(-1.0, 1.0).acos().to_degrees()
}

/// Two unit vectors perpendicular to `d` and to each other: the tangent plane's axes
/// (elevation-like and azimuth-like where `d` is not vertical).
fn tangent_axes(d: Vec3) -> (Vec3, Vec3) {
    let up = if d.y.abs() < 0.99 { Vec3::Y } else { Vec3::X };
    let a = up.cross(d).normalize();
    (a, d.cross(a).normalize())
}

/// `d` turned by (x, y) degrees along its tangent axes.
fn offset(d: Vec3, x: f32, y: f32) -> Vec3 {
    let (a, b) = tangent_axes(d);
    let (x, y) = (x.to_radians(), y.to_radians());
    (d + a * x.tan() + b * y.tan()).normalize()
}

/// `n` directions over the cap of half-angle `cone_deg` around `centre` (equal-area spiral).
fn cap_directions(centre: Vec3, cone_deg: f32, n: u32) -> Vec<Vec3> {
    let (a, b) = tangent_axes(centre);
    let golden = std::f32::consts::PI * (3.0 - 5.0f32.sqrt());
    let cmin = cone_deg.to_radians().cos();
    (0..n)
        .map(|i| {
            let z = 1.0 - (i as f32 + 0.5) / n as f32 * (1.0 - cmin);
            let r = (1.0 - z * z).max(0.0).sqrt();
            let phi = i as f32 * golden;
            (centre * z + a * (r * phi.cos()) + b * (r * phi.sin())).normalize()
        })
        .collect()
}

/// Scores candidate suns against one photo.
struct Scorer<'a> {
    renderer: Renderer,
    params: FrameParams,
    /// The photo-size digital view (albedo, normal, c averaged; its `shadow` replaced per
    /// candidate).
    view: &'a sunsky_io::capture::Capture,
    radiance: &'a [[f32; 3]],
    opts: EstimateOptions,
    footprint: usize,
    evaluated: usize,
}

impl Scorer<'_> {
    /// The footprint-averaged `s` of the photo-size view under sun `d` (0 on background),
    /// softened by a 3x3 box over foreground pixels when `soft`.
    fn shadow(&mut self, d: Vec3, soft: bool) -> Result<Vec<f32>> {
        self.params.sun_direction = d;
        let big = self.renderer.render_sun_shadow(&self.params)?;
        let (w, h, f) = (self.view.width as usize, self.view.height as usize, self.footprint);
        let fg = |i: usize| self.view.normal[i] != [0.0; 3];
        let s: Vec<f32> = (0..w * h)
            .map(|i| {
                if !fg(i) {
                    return 0.0;
                }
                let (x, y) = (i % w, i / w);
                let mut acc = 0.0;
                for dy in 0..f {
                    for dx in 0..f {
                        acc += big[(y * f + dy) * w * f + x * f + dx];
                    }
                }
                acc / (f * f) as f32
            })
            .collect();
        if !soft {
            return Ok(s);
        }
        Ok((0..w * h)
            .map(|i| {
                if !fg(i) {
                    return 0.0;
                }
                let (x, y) = ((i % w) as i64, (i / w) as i64);
                let (mut acc, mut n) = (0.0, 0.0);
                for (dx, dy) in (-1..=1).flat_map(|dy| (-1..=1).map(move |dx| (dx, dy))) {
                    let (u, v) = (x + dx, y + dy);
                    if u >= 0 && v >= 0 && (u as usize) < w && (v as usize) < h && fg(v as usize * w + u as usize) {
                        acc += s[v as usize * w + u as usize];
                        n += 1.0;
                    }
                }
                acc / n
            })
            .collect())
    }

    /// Residual sum of squares of the plain fit with sun `d`; infinite below the horizon.
    fn score(&mut self, d: Vec3, soft: bool) -> Result<f64> {
        self.evaluated += 1;
        if d.y <= 0.0 {
            return Ok(f64::INFINITY);
        }
        Ok(rss(&self.fit(d, soft)?))
    }

    /// The plain fit with sun `d` (`s` softened or not).
    fn fit(&mut self, d: Vec3, soft: bool) -> Result<sunsky_model::estimator::Estimate> {
        let s = self.shadow(d, soft)?;
        self.fit_with(d, &s)
    }

    fn fit_with(&self, d: Vec3, s: &[f32]) -> Result<sunsky_model::estimator::Estimate> {
        let input = EstimateInput {
            sun_shadow: s,
            radiance: self.radiance,
            sun_direction: d.to_array(),
            terms: None,
            ..self.view.estimate_input()
        };
        Ok(estimate(&input, &self.opts)?)
    }
}

/// The fit's residual sum of squares over its channels (infinite where a channel has none).
fn rss(e: &sunsky_model::estimator::Estimate) -> f64 {
    e.channels.iter().map(|c| c.residual_rms.map_or(f64::INFINITY, |r| r * r * c.pixels as f64)).sum()
}

/// Searches the sun of `radiance` (the photo, at `view`'s size) over `scene`'s twin: `view` is
/// the photo's digital view (`photo::digital_view` at `footprint`, any sun), `config`
/// its render settings at the photo's size.
#[allow(clippy::too_many_arguments)]
pub fn search(
    core: &Arc<VulkanCore>,
    scene: &Scene,
    config: &RenderConfig,
    footprint: u32,
    view: &sunsky_io::capture::Capture,
    radiance: &[[f32; 3]],
    clip_level: Option<f32>,
    s: &SunSearchSettings,
    progress: &mut dyn FnMut(&str),
) -> Result<SunSearchResult> {
    if !(s.cone_deg > 0.0 && s.cone_deg <= 90.0) {
        bail!("sun search cone {} degrees: must be in (0, 90]", s.cone_deg);
    }
    if !(4..=4096).contains(&s.coarse) {
        bail!("sun search: {} coarse candidates; must be 4..=4096", s.coarse);
    }
    if let Some(d) = s.start {
        if !d.is_finite() || d.length() < 1e-6 {
            bail!("sun search start {d}: must be a finite non-zero direction");
        }
    }
    // The G-buffer at the footprint's samples; one hemisphere light (c comes from `view`); the
    // candidates' sun maps at `SUN_MAP_SCALE` times the view's shadow resolution.
    let mut big = config.clone();
    big.width *= footprint;
    big.height *= footprint;
    big.shadow_res = (config.shadow_res * SUN_MAP_SCALE).min(MAX_SUN_MAP_RES);
    // One hemisphere light: an array of one layer (the maps share the sun map's size).
    big.batch_layers = 1;
    let mut renderer = Renderer::new(core.clone(), scene.clone(), big)?;
    let mut params = FrameParams::from_scene(scene, 1);
    params.lights = 1;
    params.camera_view = false;
    renderer.render_frame(&params, &mut |_, _| {})?;
    let opts = EstimateOptions { method: Method::Plain, clip_level, ..Default::default() };
    let mut sc = Scorer { renderer, params, view, radiance, opts, footprint: footprint as usize, evaluated: 0 };

    let start = s.start.map(|d| d.normalize());
    // Nothing to search on (no usable pixels, a black photo): say so now, in the estimate's own
    // words, instead of scoring hundreds of candidates that cannot differ.
    let first = start.unwrap_or(scene.sun_direction).normalize_or(Vec3::Y);
    let at_first = sc.fit(first, false)?;
    // The usable pixels do not depend on the sun (a collinear fit or a sun below the horizon
    // at `first` does, and is searched).
    let unusable = at_first.channels.iter().any(|c| c.pixels < sc.opts.min_pixels);
    let black = rss(&sc.fit_with(first, &vec![0.0; view.sun_shadow.len()])?) == 0.0;
    if unusable || black {
        let why = if unusable {
            "nothing to search on: too few usable pixels (the estimate's reason counts them)".to_string()
        } else {
            "nothing to search on: the sky alone explains the photo exactly (it is black in every usable pixel)"
                .to_string()
        };
        return Ok(SunSearchResult::not_searched(first, start, sc.evaluated, why));
    }

    // Coarse.
    let candidates: Vec<Vec3> = match start {
        Some(d) => std::iter::once(d).chain(cap_directions(d, s.cone_deg, s.coarse)).collect(),
        None => sunsky_model::hemisphere::hemisphere_directions(s.coarse)
            .into_iter()
            .filter(|d| d.y > 2f32.to_radians().sin())
            .collect(),
    };
    progress(&format!("sun search: {} coarse candidates", candidates.len()));
    let mut scored: Vec<(f64, Vec3)> = Vec::with_capacity(candidates.len());
    for &d in &candidates {
        scored.push((sc.score(d, true)?, d));
    }
    let start_score = start.map(|_| scored[0].0);
    let coarse_n = sc.evaluated;
    scored.sort_by(|a, b| a.0.total_cmp(&b.0));
    if !scored[0].0.is_finite() {
        bail!("sun search: no candidate direction gave a fit (no usable pixels?)");
    }

    // Fine: a pattern search from each of the best `STARTS` coarse candidates, on the softened
    // s while the step is a degree or more (the score is smooth there), then on the s the
    // estimate uses; the best end point wins.
    let spacing = match start {
        Some(_) => s.cone_deg * (std::f32::consts::PI / s.coarse as f32).sqrt(),
        None => (2.0 * std::f32::consts::PI / s.coarse as f32).sqrt().to_degrees(),
    };
    progress("sun search: refining");
    let mut best: Option<(f64, Vec3)> = None;
    for &(_, from) in scored.iter().take(STARTS).filter(|c| c.0.is_finite()) {
        let mut step = (spacing / 2.0).max(s.min_step_deg);
        let mut soft = step >= 1.0;
        let (mut f0, mut d) = (sc.score(from, soft)?, from);
        while step >= s.min_step_deg {
            let mut moved = false;
            for (x, y) in
                [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0), (1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)]
            {
                let c = offset(d, x * step, y * step);
                let v = sc.score(c, soft)?;
                if v < f0 {
                    (f0, d, moved) = (v, c, true);
                }
            }
            if !moved {
                step /= 2.0;
                if soft && step < 1.0 {
                    soft = false;
                    f0 = sc.score(d, false)?;
                }
            }
        }
        if best.is_none_or(|b| f0 < b.0) {
            best = Some((f0, d));
        }
    }
    let (f0, d) = best.expect("at least the best coarse candidate is finite");

    // Uncertainty from the curvature along the tangent axes.
    let h = 4.0 * s.min_step_deg;
    let mut curv = [0.0f64; 2];
    for (k, (x, y)) in [(1.0f32, 0.0f32), (0.0, 1.0)].into_iter().enumerate() {
        let plus = sc.score(offset(d, x * h, y * h), false)?;
        let minus = sc.score(offset(d, -x * h, -y * h), false)?;
        curv[k] = (plus + minus - 2.0 * f0) / (h as f64 * h as f64);
    }
    let fine_n = sc.evaluated - coarse_n;
    let view_px = view.normal.iter().filter(|n| **n != [0.0; 3]).count().max(1);
    let s2 = f0 / (3.0 * view_px as f64);
    let tiles = (sunsky_model::estimator::JACKKNIFE_GRID * sunsky_model::estimator::JACKKNIFE_GRID) as f64;
    let correlation = (view_px as f64 / tiles).sqrt().max(1.0);
    let sigma = curv
        .iter()
        .map(|&k| if k > 0.0 { (2.0 * s2 / k).sqrt() * correlation } else { f64::INFINITY })
        .fold(0.0f64, f64::max)
        .max(s.min_step_deg as f64);
    // Is there a sun to find? At the best direction the sun's term must be measured (Ld at
    // least `MIN_LD_SIGMAS` standard errors in every channel) and explain most of what a
    // sky-only model leaves (the residual at most `MAX_RSS_FRACTION` of the sky-only one):
    // under an overcast sky the residual still has a minimum somewhere, from the model's own
    // small errors, and that is no sun.
    let at_best = sc.fit(d, false)?;
    let sky_only = rss(&sc.fit_with(d, &vec![0.0; view.sun_shadow.len()])?);
    let weak = at_best.channels.iter().any(|c| match (c.ld, c.ld_stderr) {
        (Some(ld), Some(se)) => ld.partial_cmp(&(MIN_LD_SIGMAS * se)) != Some(std::cmp::Ordering::Greater),
        _ => true,
    });
    let explains = f0.partial_cmp(&(MAX_RSS_FRACTION * sky_only)).is_some_and(|o| o != std::cmp::Ordering::Greater);
    let (determined, reason) = if weak || !explains {
        (
            false,
            Some(format!(
                "no sunlight the shadows could place: at the best direction Ld is {} and the residual {:.0} % of a sky-only fit's",
                at_best
                    .channels
                    .iter()
                    .map(|c| match (c.ld, c.ld_stderr) {
                        (Some(v), Some(e)) => format!("{v:.3e} +- {e:.1e}"),
                        _ => "not identified".into(),
                    })
                    .collect::<Vec<_>>()
                    .join(", "),
                100.0 * f0 / sky_only
            )),
        )
    } else if !sigma.is_finite() {
        (false, Some("the fit's residual has no minimum in every direction around the best candidate: the shadows do not fix the sun".to_string()))
    } else if sigma > s.max_uncertainty_deg {
        (
            false,
            Some(format!(
                "the residual fixes the sun only to {sigma:.1} degrees (> {:.1}): too few or too soft sun-shadow edges",
                s.max_uncertainty_deg
            )),
        )
    } else {
        (true, None)
    };
    let el = (d.y as f64).clamp(-1.0, 1.0).asin().to_degrees();
    let az = (d.x as f64).atan2(d.z as f64).to_degrees().rem_euclid(360.0);
    Ok(SunSearchResult {
        direction: d.to_array(),
        elevation_deg: el,
        azimuth_deg: az,
        uncertainty_deg: determined.then_some(sigma),
        determined,
        reason,
        candidates_coarse: coarse_n,
        candidates_fine: fine_n,
        candidates: coarse_n + fine_n,
        start: start.map(|v| v.to_array()),
        moved_deg: start.map(|v| angle_deg(v, d)),
        score: f0,
        start_score,
    })
}

impl SunSearchResult {
    /// A search that found nothing to score (`why`): the direction it would have started from,
    /// not determined.
    fn not_searched(d: Vec3, start: Option<Vec3>, evaluated: usize, why: String) -> SunSearchResult {
        SunSearchResult {
            direction: d.to_array(),
            elevation_deg: (d.y as f64).clamp(-1.0, 1.0).asin().to_degrees(),
            azimuth_deg: (d.x as f64).atan2(d.z as f64).to_degrees().rem_euclid(360.0),
            uncertainty_deg: None,
            determined: false,
            reason: Some(why),
            candidates_coarse: evaluated,
            candidates_fine: 0,
            candidates: evaluated,
            start: start.map(|v| v.to_array()),
            moved_deg: start.map(|v| angle_deg(v, d)),
            score: f64::NAN,
            start_score: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cap_directions_stay_in_their_cone_and_offsets_turn_by_their_angle() {
        let c = Vec3::new(0.3, 0.8, 0.5).normalize();
        let v = cap_directions(c, 15.0, 64);
        assert_eq!(v.len(), 64);
        assert!(v.iter().all(|d| angle_deg(*d, c) <= 15.0 + 1e-3));
        assert!(v.iter().any(|d| angle_deg(*d, c) > 12.0), "the cap is covered to its rim");
        let o = offset(c, 2.0, 0.0);
        assert!((angle_deg(o, c) - 2.0).abs() < 1e-3);
        let o = offset(c, 0.0, -0.5);
        assert!((angle_deg(o, c) - 0.5).abs() < 1e-3);
    }
}
