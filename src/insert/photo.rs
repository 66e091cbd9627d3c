//! Photo mode: insert the object into a photograph registered to the scene's camera. The
//! digital view is rendered at the photo's size; the light is estimated from the photo (only
//! pixels where the twin has geometry); the object is shaded with it and its shadow composited
//! onto the photo by the irradiance ratio (`composite`). Every pixel the object cannot affect
//! (background, and wherever E_after == E_before) is the photo's, bit for bit. With a truth
//! photo (the scene with the object really there) the composite is scored as in `run`.

use super::{composite_bounce, object_mesh, score, InsertSettings, Light, Pixels, Regions};
use crate::capture::BounceColumns;
use crate::estimate_io::Photo;
use crate::estimator::{estimate, Estimate};
use crate::renderer::{FrameParams, InsertCapture, InsertObject, InsertRenderer};
use crate::scene::Scene;
use crate::vk::VulkanCore;
use anyhow::{bail, Context, Result};
use glam::Vec3;
use serde::Serialize;
use std::sync::Arc;

/// What a photo insertion reports (metrics.json).
#[derive(Clone, Debug, Serialize)]
pub struct PhotoMetrics {
    pub mode: &'static str,
    pub photo: PhotoInfo,
    pub estimate: Light,
    pub estimate_stderr: Light,
    pub status: String,
    pub reason: Option<String>,
    pub fits: [crate::estimator::Fit; 3],
    pub digital_view: crate::capture::Fidelity,
    /// The estimate's digital view took footprint x footprint samples per photo pixel.
    pub footprint: u32,
    /// Bounces of light off the twin in the estimate and the composite (0: none).
    pub bounces: u32,
    /// Why, when `--bounces auto` chose.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bounces_reason: Option<String>,
    /// The sky's shape in the model (`--sky`: `crate::insert::sky_choice`), and why.
    pub sky: super::sky_choice::SkyChoiceReport,
    /// Pixels the object changes (shaded, or shadowed/occluded: E_after != E_before).
    pub changed_pixels: usize,
    /// Against the truth photo, when given.
    pub truth: Option<TruthScore>,
}

#[derive(Clone, Debug, Serialize)]
pub struct PhotoInfo {
    pub width: u32,
    pub height: u32,
    pub kind: &'static str,
    pub exposure: f32,
    /// Pixels with twin geometry / of those, usable (not clipped, finite).
    pub foreground_pixels: usize,
    pub clipped_pixels: usize,
}

#[derive(Clone, Debug, Serialize)]
pub struct TruthScore {
    pub psnr_db: Regions,
    pub rmse: Regions,
    pub pixels: Pixels,
    /// The truth photo's peak radiance (PSNR's reference).
    pub peak: f64,
}

/// Everything a photo insertion produced.
pub struct PhotoInsertResult {
    pub width: u32,
    pub height: u32,
    pub photo: Vec<[f32; 3]>,
    pub composite: Vec<[f32; 3]>,
    pub truth: Option<Vec<[f32; 3]>>,
    pub after: InsertCapture,
    /// The object changes this pixel (it is composited, not copied).
    pub changed: Vec<bool>,
    pub estimate: Estimate,
    pub metrics: PhotoMetrics,
}

/// The light of a photo: La and Ld with standard errors, estimated from the digital view
/// rendered at the photo's size. Shared by `estimate --photo` (through `photo_capture`).
fn light_of(est: &Estimate) -> (Light, Light) {
    let ch = &est.channels;
    let la = std::array::from_fn(|k| ch[k].la.unwrap_or(0.0));
    let ld = std::array::from_fn(|k| ch[k].ld.unwrap_or(0.0));
    let sla = std::array::from_fn(|k| ch[k].la_stderr.unwrap_or(f64::NAN));
    let sld = std::array::from_fn(|k| ch[k].ld_stderr.unwrap_or(f64::NAN));
    (Light { la, ld }, Light { la: sla, ld: sld })
}

/// Largest `--footprint`: the digital view is rendered at footprint^2 times the photo's pixels.
pub const MAX_FOOTPRINT: u32 = 8;

/// `--footprint auto` (photo mode's default) takes at most this many samples per side...
pub const AUTO_FOOTPRINT: u32 = 4;
/// ...and at most this many digital-view pixels in all (2048 x 2048): 4 for photos up to 512 x
/// 512, 1 for a 1920 x 1080 one. 4 brings the direct-only path-traced photos to about 1 %
/// (docs/path-traced-reference.md); the cost is K^2 times the digital view's pixels.
pub const AUTO_FOOTPRINT_PIXELS: u64 = 2048 * 2048;

/// How many samples per side of a photo pixel the estimate's digital view takes
/// (`--footprint K|auto`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Footprint {
    /// [`AUTO_FOOTPRINT`], fewer when the photo is large (`resolve`).
    #[default]
    Auto,
    /// K x K samples, K in 1..=[`MAX_FOOTPRINT`] (1: one pixel-centre sample, right for images
    /// that were themselves point-sampled, as sunsky's own camera view is).
    Samples(u32),
}

impl Footprint {
    /// The K for a photo of `width` x `height`.
    pub fn resolve(self, width: u32, height: u32) -> u32 {
        match self {
            Footprint::Samples(k) => k,
            Footprint::Auto => {
                let px = width as u64 * height as u64;
                (1..=AUTO_FOOTPRINT).rev().find(|&k| (k as u64).pow(2) * px <= AUTO_FOOTPRINT_PIXELS).unwrap_or(1)
            }
        }
    }
}

impl std::str::FromStr for Footprint {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        if s.eq_ignore_ascii_case("auto") {
            return Ok(Footprint::Auto);
        }
        match s.trim().parse::<u32>() {
            Ok(k) if (1..=MAX_FOOTPRINT).contains(&k) => Ok(Footprint::Samples(k)),
            _ => Err(format!("'{s}': must be auto or a whole number in 1..={MAX_FOOTPRINT}")),
        }
    }
}

impl std::fmt::Display for Footprint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Footprint::Auto => f.write_str("auto"),
            Footprint::Samples(k) => write!(f, "{k}"),
        }
    }
}

/// `--bounces auto` compares the fits with 0 to this many bounces.
pub const AUTO_MAX_BOUNCES: u32 = 3;

/// How many bounces of light off the twin the model has (`--bounces auto|K`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Bounces {
    /// Chosen from the data (`estimator::choose_bounces`) among 0..=[`AUTO_MAX_BOUNCES`].
    Auto,
    /// K bounces (0: none).
    Fixed(u32),
}

impl Bounces {
    /// The bounce light to compute: orders 1..=K, and for `--bounces 0` orders 1..=3 all the
    /// same: the fit without bounce light is checked against them (`flag_missing_bounces`).
    pub fn config(self, directions: u32, res: u32) -> crate::renderer::BounceConfig {
        let k = match self {
            Bounces::Auto | Bounces::Fixed(0) => AUTO_MAX_BOUNCES,
            Bounces::Fixed(k) => k,
        };
        crate::renderer::BounceConfig { directions, res, bounces: k }
    }
}

/// An estimate with the bounce light `--bounces` asks for, and how it was chosen.
pub struct BounceFit {
    pub estimate: Estimate,
    /// Bounces in the estimate's model (0: none).
    pub bounces: usize,
    /// For auto and 0 (the check): the candidates compared.
    pub choice: Option<BounceChoiceReport>,
}

/// What `--bounces auto` (mode "auto") or the check of `--bounces 0` (mode "check") compared.
#[derive(Clone, Debug, Serialize)]
pub struct BounceChoiceReport {
    pub mode: &'static str,
    /// Held-out residual with 0, 1, ... bounces.
    pub held_out_rss: Vec<Option<f64>>,
    pub preferred: usize,
    pub reason: String,
}

/// Fits `input` (its own `bounce`: the model without bounce light, in photo mode the
/// footprint's share of the columns; replaced by an order's) with the bounce light of
/// `bounces`: `orders` (element K - 1: bounces 1..=K, from `digital_view`) are compared
/// (auto), checked against (0: `flag_missing_bounces`) or taken (K). Without orders (a capture
/// folder) this is `estimate` on the input as it is.
pub fn fit_bounces(
    input: &crate::estimator::EstimateInput<'_>,
    orders: &[BounceColumns],
    bounces: Bounces,
    opts: &crate::estimator::EstimateOptions,
) -> Result<BounceFit> {
    if orders.is_empty() {
        return Ok(BounceFit { estimate: estimate(input, opts)?, bounces: 0, choice: None });
    }
    let inputs: Vec<crate::estimator::BounceInput<'_>> =
        orders.iter().map(|o| crate::estimator::BounceInput { sky: &o.sky, sun: &o.sun }).collect();
    let k = match bounces {
        Bounces::Fixed(k) if k > 0 => k as usize,
        _ => {
            let ch = crate::estimator::choose_bounces(input, &inputs, opts)?;
            let auto = bounces == Bounces::Auto;
            let report = BounceChoiceReport {
                mode: if auto { "auto" } else { "check" },
                held_out_rss: ch.held_out.clone(),
                preferred: ch.chosen,
                reason: ch.reason.clone(),
            };
            let (estimate, k) = if auto {
                let k = ch.chosen;
                (ch.estimates.into_iter().nth(k).expect("a chosen candidate"), k)
            } else {
                (flag_missing_bounces(ch), 0)
            };
            return Ok(BounceFit { estimate, bounces: k, choice: Some(report) });
        }
    };
    let Some(o) = inputs.get(k - 1) else { bail!("{k} bounces asked, {} computed", inputs.len()) };
    let with = crate::estimator::EstimateInput { bounce: Some(*o), ..*input };
    Ok(BounceFit { estimate: estimate(&with, opts)?, bounces: k, choice: None })
}

/// `--bounces 0`: the fit without bounce light (`ch.estimates[0]`), checked against the fits
/// with it. Where the held-out residual prefers bounces the model lacks light the photo shows
/// (interreflections), and the status becomes `uncertain` with that reason: the misfit check
/// with the real bounce columns, not only `rho/pi (1 - c)`.
pub fn flag_missing_bounces(ch: crate::estimator::BounceChoice) -> Estimate {
    let k = ch.chosen;
    let ratio = match (ch.held_out.first().copied().flatten(), ch.held_out.get(k).copied().flatten()) {
        (Some(none), Some(with)) if with > 0.0 => none / with,
        _ => f64::NAN,
    };
    let mut est = ch.estimates.into_iter().next().expect("the fit without bounces");
    if k > 0 && !est.degenerate {
        est.uncertain = true;
        let why = format!(
            "the model leaves bounce light unexplained: the held-out residual prefers {k} bounce{} of light off the twin (this fit's is {ratio:.3}x theirs; try --bounces auto)",
            if k == 1 { "" } else { "s" }
        );
        est.reason = Some(match est.reason.take() {
            Some(r) => format!("{r}; {why}"),
            None => why,
        });
    }
    est
}

impl std::fmt::Display for Bounces {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Bounces::Auto => f.write_str("auto"),
            Bounces::Fixed(k) => write!(f, "{k}"),
        }
    }
}

impl std::str::FromStr for Bounces {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        if s.eq_ignore_ascii_case("auto") {
            return Ok(Bounces::Auto);
        }
        match s.trim().parse::<u32>() {
            Ok(k) if k <= 8 => Ok(Bounces::Fixed(k)),
            _ => Err(format!("'{s}': must be auto or a whole number in 0..=8")),
        }
    }
}

/// The digital view of `scene` for a photo of `config`'s size: rendered at `footprint` times
/// the width and height and box-averaged per photo pixel (albedo per channel, c, s, and the
/// normal, renormalised), so that its pixels cover what a photo's pixel covers; a photo pixel
/// with background anywhere in its footprint is background. `footprint` 1 is one pixel-centre
/// sample. The model's columns are averaged exactly (docs/path-traced-reference.md measures
/// the difference): with `footprint` > 1 the capture's `bounce` holds the footprint's share
/// of the columns, what makes rho/pi c and rho/pi s max(0, n.l) from the averages equal their
/// means over the footprint (not bounce light: the model without bounces). Under a shaped sky
/// (`scene.sky`, `crate::sky`) c is green's shape (at most 1, as the estimator takes it), and
/// `bounce` also holds each channel's difference to it in its sky column (from the same frame:
/// `ShapeChannel::GreenRedBlue`). No camera view is rendered: the photo is one.
/// With `bounce`, also the bounce light of every order 1..=K at the same pixels (element
/// K' - 1: bounces 1 to K', averaged the same way, the footprint's share and the channels'
/// shapes included), for `fit_bounces`.
pub fn digital_view(
    core: &Arc<VulkanCore>,
    scene: &Scene,
    config: &crate::renderer::RenderConfig,
    lights: u32,
    footprint: u32,
    bounce: Option<crate::renderer::BounceConfig>,
) -> Result<(crate::capture::Capture, Vec<BounceColumns>)> {
    digital_view_timed(core, scene, config, lights, footprint, bounce).map(|(c, o, _)| (c, o))
}

/// What `digital_view_timed` measured (wall ms): the digital view (renderer set-up, render and
/// readback), the bounce renderer's set-up (its maps and pipelines), and each order's bake and
/// gather (`BounceRenderer::order_ms`).
#[derive(Clone, Debug, Default, Serialize)]
pub struct ViewTimes {
    pub view_ms: f64,
    pub bounce_setup_ms: f64,
    pub order_ms: Vec<f64>,
}

impl ViewTimes {
    /// The cost of a twin with `k` bounces: the view, and with k > 0 the bounce set-up and
    /// orders 1..=k.
    pub fn cost_ms(&self, k: usize) -> f64 {
        if k == 0 {
            return self.view_ms;
        }
        self.view_ms + self.bounce_setup_ms + self.order_ms.iter().take(k).sum::<f64>()
    }
}

/// `digital_view`, timed.
pub fn digital_view_timed(
    core: &Arc<VulkanCore>,
    scene: &Scene,
    config: &crate::renderer::RenderConfig,
    lights: u32,
    footprint: u32,
    bounce: Option<crate::renderer::BounceConfig>,
) -> Result<(crate::capture::Capture, Vec<BounceColumns>, ViewTimes)> {
    let mut times = ViewTimes::default();
    let t0 = std::time::Instant::now();
    if !(1..=MAX_FOOTPRINT).contains(&footprint) {
        bail!("--footprint {footprint}: must be 1..={MAX_FOOTPRINT}");
    }
    let (w, h, f) = (config.width as usize, config.height as usize, footprint as usize);
    let mut big = config.clone();
    big.width *= footprint;
    big.height *= footprint;
    // Under a shaped sky each channel has its own shape (`crate::sky`): c is rendered under
    // green's, and red's and blue's differences to it join their channels' columns below. All
    // three come from one frame: each shadow fetch is weighted by the three shapes at once.
    let shaped = scene.sky != crate::sky::SkyModel::Uniform;
    big.three_channel_sky = shaped;
    let mut r = crate::renderer::Renderer::new(core.clone(), scene.clone(), big)?;
    let mut p = FrameParams::from_scene(scene, lights);
    p.lights = lights;
    p.camera_view = false;
    if shaped {
        p.sky_channel = crate::sky::ShapeChannel::GreenRedBlue;
    }
    r.render_frame(&p, &mut |_, _| {})?;
    let mut c = r.read_capture(&p);
    let positions = r.read_positions();
    // A shaped sky's c passes 1 on surfaces that face its bright side (up to ~1.9 for red
    // towards a low sun), and the estimator clamps c to [0, 1]: the view's c is kept there
    // (green's, at most 1) and each channel's column carries the rest, c_k - min(c_G, 1).
    let channel_sky: Option<BounceColumns> = if shaped {
        let [red, blue] = r.read_sky_red_blue().context("a shaped sky's renderer has red's and blue's targets")?;
        let n = c.ambient.len();
        let mut diff = BounceColumns { sky: vec![[0.0; 3]; n], sun: vec![[0.0; 3]; n] };
        let green: Vec<f32> = c.ambient.iter().map(|g| g.max(0.0)).collect();
        for a in c.ambient.iter_mut() {
            *a = a.clamp(0.0, 1.0);
        }
        for (j, (d, base)) in diff.sky.iter_mut().zip(&c.ambient).enumerate() {
            d[0] = red[j].max(0.0) - base;
            d[1] = green[j] - base;
            d[2] = blue[j].max(0.0) - base;
        }
        Some(diff)
    } else {
        None
    };
    drop(r);
    c.meta.truth = None;
    let mut orders: Vec<BounceColumns> = vec![];
    times.view_ms = t0.elapsed().as_secs_f64() * 1e3;
    if let Some(cfg) = bounce {
        let t1 = std::time::Instant::now();
        let points: Vec<([f32; 3], [f32; 3])> = positions.iter().copied().zip(c.normal.iter().copied()).collect();
        let mut b = crate::renderer::BounceRenderer::new(core.clone(), scene.clone(), cfg, points.len(), None)?;
        times.bounce_setup_ms = t1.elapsed().as_secs_f64() * 1e3;
        orders = b.gather_orders(scene.sun_direction, &points)?.iter().map(|l| BounceColumns::of(l)).collect();
        times.order_ms = b.order_ms().to_vec();
    }
    // The channels' shapes: their difference to the view's c added to each order's sky
    // column, and (as the model without bounces) the view's own.
    if let Some(d) = &channel_sky {
        for o in orders.iter_mut() {
            for (s, dk) in o.sky.iter_mut().zip(&d.sky) {
                (0..3).for_each(|k| s[k] += dk[k]);
            }
        }
    }
    if f == 1 {
        c.bounce = channel_sky;
        return Ok((c, orders, times));
    }
    let n = w * h;
    let mut out = crate::capture::Capture {
        width: w as u32,
        height: h as u32,
        radiance: vec![[0.0; 3]; n],
        albedo: vec![[0.0; 3]; n],
        normal: vec![[0.0; 3]; n],
        shadow: vec![0.0; n],
        ambient: vec![0.0; n],
        depth: vec![f32::INFINITY; n],
        bounce: None,
        meta: c.meta.clone(),
    };
    out.meta.width = w as u32;
    out.meta.height = h as u32;
    let inv = 1.0 / (f * f) as f32;
    let sample = |x: usize, y: usize, dx: usize, dy: usize| (y * f + dy) * w * f + x * f + dx;
    let mut keep = vec![false; n];
    for y in 0..h {
        for x in 0..w {
            let (mut rho, mut nrm, mut s, mut a, mut d) = ([0.0f32; 3], Vec3::ZERO, 0.0f32, 0.0f32, 0.0f32);
            let mut all = true;
            for dy in 0..f {
                for dx in 0..f {
                    let j = sample(x, y, dx, dy);
                    all &= c.is_foreground(j);
                    (0..3).for_each(|k| rho[k] += c.albedo[j][k]);
                    nrm += Vec3::from(c.normal[j]);
                    s += c.shadow[j];
                    a += c.ambient[j];
                    d += c.depth[j];
                }
            }
            let i = y * w + x;
            if all && nrm.length() > 1e-6 {
                keep[i] = true;
                out.albedo[i] = rho.map(|v| v * inv);
                out.normal[i] = nrm.normalize().into();
                out.shadow[i] = s * inv;
                out.ambient[i] = a * inv;
                out.depth[i] = d * inv;
            }
        }
    }
    // The model's columns averaged exactly. The estimator forms rho/pi (c + b_sky) and
    // rho/pi (s max(0, n.l) + b_sun) per channel from the pixel's averaged albedo, c, s and
    // normal; the photo's pixel averages the products over its footprint, and they differ
    // wherever albedo and shading vary together inside a pixel (texture across a shadow edge,
    // a curved surface's normals, bricks' gaps): on statue's direct-only photo Ld came out
    // 0.4 % low at any shadow resolution. So each order's b_sky, b_sun (and for no bounces a
    // column of its own, `out.bounce`) carries what makes the estimator's columns the
    // footprint's mean exactly: b' = mean(rho (t + b)) / mean(rho) - t(averages), per channel.
    let l = Vec3::from(c.meta.sun_direction).normalize_or_zero();
    let sun_up = crate::model::sun_up(l, c.meta.up.map_or(crate::model::UP, Vec3::from));
    let sun_of = |s: f32, n: [f32; 3]| {
        crate::model::sun_term(s.clamp(0.0, 1.0), crate::model::cos_incidence(n, l.into()), sun_up)
    };
    let exact = |b: Option<&BounceColumns>| -> BounceColumns {
        let mut out_b = BounceColumns { sky: vec![[0.0; 3]; n], sun: vec![[0.0; 3]; n] };
        for i in (0..n).filter(|&i| keep[i]) {
            let (x, y) = (i % w, i / w);
            let (mut a, mut bs) = ([0.0f64; 3], [0.0f64; 3]);
            for dy in 0..f {
                for dx in 0..f {
                    let j = sample(x, y, dx, dy);
                    let (cj, sj) = (c.ambient[j].clamp(0.0, 1.0) as f64, sun_of(c.shadow[j], c.normal[j]) as f64);
                    for k in 0..3 {
                        let (bsky, bsun) = b.map_or((0.0, 0.0), |b| (b.sky[j][k] as f64, b.sun[j][k] as f64));
                        let rho = c.albedo[j][k] as f64;
                        a[k] += rho * (cj + bsky);
                        bs[k] += rho * (sj + if sun_up { bsun } else { 0.0 });
                    }
                }
            }
            let (c_avg, sun_avg) = (out.ambient[i].clamp(0.0, 1.0) as f64, sun_of(out.shadow[i], out.normal[i]) as f64);
            for k in 0..3 {
                let rho = out.albedo[i][k] as f64 * (f * f) as f64;
                if rho > 0.0 {
                    out_b.sky[i][k] = (a[k] / rho - c_avg) as f32;
                    out_b.sun[i][k] = (bs[k] / rho - sun_avg) as f32;
                }
            }
        }
        out_b
    };
    let own = exact(channel_sky.as_ref());
    let orders: Vec<BounceColumns> = orders.iter().map(|b| exact(Some(b))).collect();
    out.bounce = Some(own);
    Ok((out, orders, times))
}

/// The discretization check's digital view (`estimator::add_discretization`): the estimate's
/// digital view with every discretization halved (hemisphere lights, shadow-map texels a side,
/// bounce directions, bounce-map texels a side; the footprint kept), and its bounce light.
pub struct CoarseView {
    pub capture: crate::capture::Capture,
    pub orders: Vec<BounceColumns>,
    pub lights: u32,
    pub shadow_res: u32,
}

impl CoarseView {
    /// Renders it for the estimate's `config`, `lights` and `bounce`; None where halving would
    /// go below a setting's minimum (1 light, 16 texels, 8 bounce directions): no check then.
    pub fn render(
        core: &Arc<VulkanCore>,
        scene: &Scene,
        config: &crate::renderer::RenderConfig,
        lights: u32,
        footprint: u32,
        bounce: crate::renderer::BounceConfig,
    ) -> Result<Option<CoarseView>> {
        let config = crate::renderer::RenderConfig {
            shadow_res: config.shadow_res / 2,
            ref_shadow_res: config.ref_shadow_res / 2,
            ..config.clone()
        };
        let bounce = crate::renderer::BounceConfig { directions: bounce.directions / 2, res: bounce.res / 2, ..bounce };
        let lights = lights / 2;
        if config.check().is_err() || bounce.check().is_err() || crate::settings::lights("lights", lights).is_err() {
            return Ok(None);
        }
        let (capture, orders) = digital_view(core, scene, &config, lights, footprint, Some(bounce))?;
        Ok(Some(CoarseView { capture, orders, lights, shadow_res: config.shadow_res }))
    }

    /// Widens `fit`'s standard errors by its discretization error: the same fit (method,
    /// bounces) of `radiance` on this view (`estimator::add_discretization`).
    pub fn check(
        &self,
        fit: &mut BounceFit,
        radiance: &[[f32; 3]],
        opts: &crate::estimator::EstimateOptions,
    ) -> Result<()> {
        let k = fit.bounces;
        let bounce = match k {
            // No bounces: the view's own columns (the footprint's share, `digital_view`).
            0 => self.capture.bounce.as_ref().map(|b| crate::estimator::BounceInput { sky: &b.sky, sun: &b.sun }),
            _ => match self.orders.get(k - 1) {
                Some(o) => Some(crate::estimator::BounceInput { sky: &o.sky, sun: &o.sun }),
                None => bail!("{k} bounces in the fit, {} in the coarse view", self.orders.len()),
            },
        };
        let input = crate::estimator::EstimateInput { radiance, bounce, ..self.capture.estimate_input() };
        let coarse = estimate(&input, opts)?;
        crate::estimator::add_discretization(&mut fit.estimate, &coarse, opts);
        Ok(())
    }
}

/// The twin's side of a photo insertion, which depends on neither the photo nor the light:
/// the digital view before the object (no radiance) and the after-view visibilities, rendered
/// once at the photo's size. `insert` then takes any number of photos of that size (the
/// evaluation against the path tracer composites every protocol step with one render).
pub struct PhotoTwin {
    pub before: crate::capture::Capture,
    /// Samples per side of a photo pixel in `before` (`digital_view`) and in `after_samples`.
    pub footprint: u32,
    /// The after view at the photo's size (`is_object`: any sample of the pixel shows the
    /// object; the other fields averaged over its samples), for masks and counts.
    pub after: InsertCapture,
    /// The after view at `footprint` x `footprint` samples per photo pixel: the composite is
    /// made per sample and box-averaged per pixel, as the camera integrates (a path-traced
    /// photo's box filter; the object's silhouette and shadow edge are where it tells).
    pub after_samples: InsertCapture,
    pub settings: InsertSettings,
    pub sun_direction: Vec3,
    /// Bounce light: for the estimate, and for the composite unless `--bounces 0`.
    pub bounce: TwinBounce,
    /// The discretization check's coarse digital view (None: off, or nothing to halve).
    pub coarse: Option<CoarseView>,
    /// The sky's shape the twin was rendered with (the scene's `sky`), and how it was chosen.
    pub sky: super::sky_choice::SkyChoiceReport,
}

/// What photo mode's bounce light takes (`--bounces`, `--bounce-directions`, `--bounce-res`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BounceSettings {
    pub bounces: Bounces,
    pub directions: u32,
    pub res: u32,
    /// The discretization check (`CoarseView`): a second, coarser digital view whose estimate's
    /// difference joins the standard errors (`--no-coarse-check` turns it off).
    pub coarse_check: bool,
}

impl Default for BounceSettings {
    fn default() -> Self {
        let d = crate::renderer::BounceConfig::default();
        BounceSettings { bounces: Bounces::Auto, directions: d.directions, res: d.res, coarse_check: true }
    }
}

/// A photo twin's bounce light, for each order K' in 1..=K (element K' - 1: bounces 1 to K'):
/// at the estimate's digital view (`PhotoTwin::before.bounce` holds the footprint's share
/// alone, `digital_view`), and at the after view's
/// pixels without and with the object (its shadow on the bounce light, its own bounce light
/// and what it reflects onto the scene). Both after-view sets use one map footprint, the
/// scene's with the object, so they differ only where the object changes something.
pub struct TwinBounce {
    pub bounces: Bounces,
    pub estimate_orders: Vec<BounceColumns>,
    pub before: Vec<BounceColumns>,
    pub after: Vec<BounceColumns>,
    /// Under a shaped sky: each channel's c minus green's at the after view's samples, without
    /// and with the object (in `before` and `after` already; alone for a fit without bounces).
    pub channel_sky: Option<(BounceColumns, BounceColumns)>,
}

impl PhotoTwin {
    /// Renders the twin of `scene` with the object of `s` at `width` x `height`; the estimate's
    /// digital view with `footprint` x `footprint` samples per pixel (`digital_view`).
    #[allow(clippy::too_many_arguments)]
    pub fn render(
        core: &Arc<VulkanCore>,
        scene: &Scene,
        s: &InsertSettings,
        width: u32,
        height: u32,
        footprint: u32,
        bounce: BounceSettings,
        progress: &mut dyn FnMut(&str),
    ) -> Result<PhotoTwin> {
        Self::render_with_view(core, scene, s, width, height, footprint, bounce, None, progress)
    }

    /// `render`, with the estimate's digital view and its bounce orders already rendered
    /// (`digital_view` of this scene at this size and footprint; `sky_choice::choose_sky`'s).
    #[allow(clippy::too_many_arguments)]
    pub fn render_with_view(
        core: &Arc<VulkanCore>,
        scene: &Scene,
        s: &InsertSettings,
        width: u32,
        height: u32,
        footprint: u32,
        bounce: BounceSettings,
        view: Option<(crate::capture::Capture, Vec<BounceColumns>)>,
        progress: &mut dyn FnMut(&str),
    ) -> Result<PhotoTwin> {
        if !(1..=MAX_FOOTPRINT).contains(&footprint) {
            bail!("--footprint {footprint}: must be 1..={MAX_FOOTPRINT}");
        }
        let cfg = bounce.bounces.config(bounce.directions, bounce.res);
        cfg.check().map_err(|e| anyhow::anyhow!("{}", e.for_flag()))?;
        let mut s = s.clone();
        s.config.width = width;
        s.config.height = height;
        s.check()?;
        super::check_camera_outside(scene, s.at, s.radius)?;
        let object = InsertObject { mesh: object_mesh(&s.object, s.at, s.radius)?, albedo: s.albedo };
        let (before, estimate_orders) = match view {
            Some(v) => v,
            None => {
                progress("digital view at the photo's size, and its bounce light");
                digital_view(core, scene, &s.config, s.lights, footprint, Some(cfg))?
            }
        };
        let coarse = if bounce.coarse_check {
            progress("the digital view with every discretization halved (the discretization check)");
            CoarseView::render(core, scene, &s.config, s.lights, footprint, cfg)?
        } else {
            None
        };
        progress("the object's visibility");
        let mut samples = s.config.clone();
        samples.width *= footprint;
        samples.height *= footprint;
        let mut r = InsertRenderer::new(core.clone(), scene.clone(), samples, object.clone(), s.lights)?;
        let mut p = FrameParams { lights: s.lights, ..FrameParams::from_scene(scene, s.lights) };
        // Under a shaped sky, as in `digital_view`: c before and after under green's shape,
        // red's and blue's differences to it as sky columns of the composite (the hemisphere
        // maps are cached: each channel costs one visibility pass).
        let shaped = scene.sky != crate::sky::SkyModel::Uniform;
        if shaped {
            p.sky_channel = crate::sky::ShapeChannel::Rgb(1);
        }
        r.render_insert(&p, Vec3::ZERO)?;
        let after_samples = r.read_insert().expect("renderer has an object");
        let channel_sky = if shaped {
            let n = after_samples.c_before.len();
            let zero = || BounceColumns { sky: vec![[0.0; 3]; n], sun: vec![[0.0; 3]; n] };
            let (mut before_d, mut after_d) = (zero(), zero());
            for k in [0usize, 2] {
                p.sky_channel = crate::sky::ShapeChannel::Rgb(k as u8);
                r.render_insert(&p, Vec3::ZERO)?;
                let a = r.read_insert().expect("renderer has an object");
                for j in 0..n {
                    before_d.sky[j][k] = a.c_before[j] - after_samples.c_before[j];
                    after_d.sky[j][k] = a.c_after[j] - after_samples.c_after[j];
                }
            }
            Some((before_d, after_d))
        } else {
            None
        };
        drop(r);
        let after = box_insert(&after_samples, width as usize, height as usize, footprint as usize);
        if !after.is_object.iter().any(|&b| b) {
            bail!("the object at {} (radius {}) is not visible from the camera", s.at, s.radius);
        }
        // The composite's bounce light (none for `--bounces 0`, which only checks the fit).
        let (before_orders, after_orders) = if bounce.bounces == Bounces::Fixed(0) {
            (vec![], vec![])
        } else {
            progress("bounce light of the after view, without and with the object");
            after_view_bounces(core, scene, &object, &after_samples, cfg)?
        };
        let (mut before_orders, mut after_orders) = (before_orders, after_orders);
        if let Some((bd, ad)) = &channel_sky {
            for (orders, d) in [(&mut before_orders, bd), (&mut after_orders, ad)] {
                for o in orders.iter_mut() {
                    for (s, dk) in o.sky.iter_mut().zip(&d.sky) {
                        (0..3).for_each(|k| s[k] += dk[k]);
                    }
                }
            }
        }
        let bounce = TwinBounce {
            bounces: bounce.bounces,
            estimate_orders,
            before: before_orders,
            after: after_orders,
            channel_sky,
        };
        Ok(PhotoTwin {
            before,
            footprint,
            after,
            after_samples,
            settings: s,
            sun_direction: scene.sun_direction,
            bounce,
            coarse,
            sky: super::sky_choice::SkyChoiceReport::fixed(super::sky_choice::SkyArg::Scene, scene.sky),
        })
    }

    /// The estimate from `photo` (its usable foreground pixels only) with the twin's bounce
    /// light as `--bounces` asked (`fit_bounces`).
    pub fn estimate(&self, photo: &Photo, opts: &crate::estimator::EstimateOptions) -> Result<BounceFit> {
        let (w, h) = (self.settings.config.width, self.settings.config.height);
        if (photo.width, photo.height) != (w, h) {
            bail!("the photo is {}x{}, the twin was rendered at {w}x{h}", photo.width, photo.height);
        }
        let radiance = photo.estimate_radiance();
        let mut opts = opts.clone();
        opts.clip_level = photo.clip_level;
        let input = crate::estimator::EstimateInput { radiance: &radiance, ..self.before.estimate_input() };
        let mut fit = fit_bounces(&input, &self.bounce.estimate_orders, self.bounce.bounces, &opts)?;
        if let Some(coarse) = &self.coarse {
            coarse.check(&mut fit, &radiance, &opts)?;
        }
        Ok(fit)
    }

    /// The composite per sample of the after view (each sample takes its photo pixel's
    /// radiance), box-averaged per photo pixel; a pixel none of whose samples changed is the
    /// photo's, bit for bit (an average of equal numbers need not be).
    fn composite_samples(
        &self,
        photo: &[[f32; 3]],
        bounce: Option<(&BounceColumns, &BounceColumns)>,
        la: [f32; 3],
        ld: [f32; 3],
    ) -> Vec<[f32; 3]> {
        let k = self.footprint as usize;
        let (w, h) = (self.settings.config.width as usize, self.settings.config.height as usize);
        if k == 1 {
            return composite_bounce(photo, &self.after_samples, bounce, la, ld, self.sun_direction);
        }
        let big: Vec<[f32; 3]> = (0..w * h * k * k).map(|j| photo[(j / (w * k) / k) * w + (j % (w * k)) / k]).collect();
        let comp = composite_bounce(&big, &self.after_samples, bounce, la, ld, self.sun_direction);
        let inv = 1.0 / (k * k) as f32;
        (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                let mut acc = [0.0f32; 3];
                let mut same = true;
                for dy in 0..k {
                    for dx in 0..k {
                        let c = comp[(y * k + dy) * w * k + x * k + dx];
                        same &= (0..3).all(|c_| c[c_].to_bits() == photo[i][c_].to_bits());
                        (0..3).for_each(|c_| acc[c_] += c[c_]);
                    }
                }
                if same {
                    photo[i]
                } else {
                    acc.map(|v| v * inv)
                }
            })
            .collect()
    }

    /// The truth photo, when given, must be the photo's size.
    fn check_truth(photo: &Photo, truth: Option<&Photo>) -> Result<()> {
        match truth {
            Some(t) if (t.width, t.height) != (photo.width, photo.height) => bail!(
                "--truth is {}x{}, the photo {}x{}: they must be the same size",
                t.width,
                t.height,
                photo.width,
                photo.height
            ),
            _ => Ok(()),
        }
    }

    /// Estimates from `photo`, composites the object into it and scores against `truth`.
    pub fn insert(&self, photo: &Photo, exposure: f32, truth: Option<&Photo>) -> Result<PhotoInsertResult> {
        let s = &self.settings;
        Self::check_truth(photo, truth)?;
        let BounceFit { estimate: est, bounces, choice } = self.estimate(photo, &s.estimate)?;
        let bounce_reason = choice.filter(|c| c.mode == "auto").map(|c| c.reason);
        if est.channels.iter().any(|c| c.fit == crate::estimator::Fit::None) {
            bail!(
                "the light estimate is not determined ({}): nothing to insert with",
                est.reason.clone().unwrap_or_default()
            );
        }
        let (light, stderr) = light_of(&est);
        let after = &self.after;
        let obj_px = after.is_object.iter().filter(|&&b| b).count();
        let f = |v: [f64; 3]| v.map(|x| x as f32);
        // The composite's base is the photo as read (not the estimator's clipped copy).
        let b = &self.bounce;
        let bounce = if bounces > 0 {
            Some((&b.before[bounces - 1], &b.after[bounces - 1]))
        } else {
            b.channel_sky.as_ref().map(|(bd, ad)| (bd, ad))
        };
        let comp = self.composite_samples(&photo.radiance, bounce, f(light.la), f(light.ld));
        let n = comp.len();
        let changed: Vec<bool> = (0..n)
            .map(|i| {
                after.is_object[i] || comp[i].iter().zip(&photo.radiance[i]).any(|(a, b)| a.to_bits() != b.to_bits())
            })
            .collect();
        let foreground = after.normal.iter().filter(|nm| **nm != [0.0; 3]).count();
        let truth_score = match truth {
            None => None,
            Some(t) => {
                let peak =
                    t.radiance.iter().flatten().fold(0.0f32, |m, &x| if x.is_finite() { m.max(x) } else { m }) as f64;
                if !(peak > 0.0) {
                    bail!("--truth: its peak radiance is {peak}: nothing lit to score against");
                }
                // The object's shadow and occlusion: where the truth differs from the photo by
                // more than 0.1 % of the peak (as in `run`).
                let shadow: Vec<bool> = (0..n)
                    .map(|i| {
                        !after.is_object[i]
                            && (0..3).any(|k| (t.radiance[i][k] - photo.radiance[i][k]).abs() > 1e-3 * peak as f32)
                    })
                    .collect();
                let (psnr, rmse) = score(&comp, &t.radiance, &after.is_object, &shadow, peak);
                Some(TruthScore {
                    psnr_db: psnr,
                    rmse,
                    pixels: Pixels { object: obj_px, shadow: shadow.iter().filter(|&&b| b).count() },
                    peak,
                })
            }
        };
        let metrics = PhotoMetrics {
            mode: "photo",
            photo: PhotoInfo {
                width: photo.width,
                height: photo.height,
                kind: photo.kind,
                exposure,
                foreground_pixels: foreground,
                clipped_pixels: photo.clipped.iter().filter(|&&c| c).count(),
            },
            estimate: light,
            estimate_stderr: stderr,
            status: est.status().to_string(),
            reason: est.reason.clone(),
            fits: std::array::from_fn(|k| est.channels[k].fit),
            digital_view: crate::capture::Fidelity { lights: s.lights, shadow_res: s.config.shadow_res },
            footprint: self.footprint,
            bounces: bounces as u32,
            bounces_reason: bounce_reason,
            sky: self.sky.clone(),
            changed_pixels: changed.iter().filter(|&&c| c).count(),
            truth: truth_score,
        };
        Ok(PhotoInsertResult {
            width: photo.width,
            height: photo.height,
            photo: photo.radiance.clone(),
            composite: comp,
            truth: truth.map(|t| t.radiance.clone()),
            after: after.clone(),
            changed,
            estimate: est,
            metrics,
        })
    }
}

/// A light probe at the scene's `[object]` spot with `bounces` bounces of the bounce maps of
/// `settings` (`BounceRenderer::probe`): with it the engine light's SH holds the sky as that
/// spot sees it and the light the twin reflects onto it (`EngineLight::with_probe`).
pub fn engine_probe(
    core: &Arc<VulkanCore>,
    scene: &Scene,
    settings: BounceSettings,
    bounces: usize,
) -> Result<Vec<crate::renderer::ProbeSample>> {
    let cfg = crate::renderer::BounceConfig {
        directions: settings.directions,
        res: settings.res,
        bounces: bounces.max(1) as u32,
    };
    let mut r = crate::renderer::BounceRenderer::new(core.clone(), scene.clone(), cfg, cfg.directions as usize, None)?;
    Ok(r.probe(scene.sun_direction, scene.object_spot().position)?)
}

/// The after view at `w` x `h` from its `k` x `k` samples per pixel: `is_object` where any
/// sample shows the object; albedo, position, visibilities averaged; the normal the sum's
/// direction (zero where no sample is foreground).
fn box_insert(a: &InsertCapture, w: usize, h: usize, k: usize) -> InsertCapture {
    if k == 1 {
        return a.clone();
    }
    let at = |x: usize, y: usize, dx: usize, dy: usize| (y * k + dy) * w * k + x * k + dx;
    let inv = 1.0 / (k * k) as f32;
    let n = w * h;
    let mut out = InsertCapture {
        albedo: vec![[0.0; 3]; n],
        normal: vec![[0.0; 3]; n],
        position: vec![[0.0; 3]; n],
        is_object: vec![false; n],
        s_before: vec![0.0; n],
        s_after: vec![0.0; n],
        c_before: vec![0.0; n],
        c_after: vec![0.0; n],
        c_flat_before: vec![0.0; n],
        c_flat_after: vec![0.0; n],
    };
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let mut nrm = Vec3::ZERO;
            for dy in 0..k {
                for dx in 0..k {
                    let j = at(x, y, dx, dy);
                    out.is_object[i] |= a.is_object[j];
                    nrm += Vec3::from(a.normal[j]);
                    for c in 0..3 {
                        out.albedo[i][c] += a.albedo[j][c] * inv;
                        out.position[i][c] += a.position[j][c] * inv;
                    }
                    out.s_before[i] += a.s_before[j] * inv;
                    out.s_after[i] += a.s_after[j] * inv;
                    out.c_before[i] += a.c_before[j] * inv;
                    out.c_after[i] += a.c_after[j] * inv;
                    out.c_flat_before[i] += a.c_flat_before[j] * inv;
                    out.c_flat_after[i] += a.c_flat_after[j] * inv;
                }
            }
            out.normal[i] = nrm.try_normalize().map_or([0.0; 3], Into::into);
        }
    }
    out
}

/// The bounce light of every order at the after view's pixels, without and with the object:
/// the same scene maps both times (one footprint, the scene's with the object, so the two
/// differ only where the object changes something), the object in maps of its own
/// (`BounceRenderer`).
fn after_view_bounces(
    core: &Arc<VulkanCore>,
    scene: &Scene,
    object: &InsertObject,
    after: &InsertCapture,
    cfg: crate::renderer::BounceConfig,
) -> Result<(Vec<BounceColumns>, Vec<BounceColumns>)> {
    let mut with_object = scene.clone();
    with_object.push_mesh("inserted object", object.mesh.clone(), object.albedo, None);
    let (centre, radius) = with_object.bounding_sphere();
    let points: Vec<([f32; 3], [f32; 3])> = after.position.iter().copied().zip(after.normal.iter().copied()).collect();
    let orders = |object: Option<&InsertObject>| -> Result<Vec<BounceColumns>> {
        let mut r = crate::renderer::BounceRenderer::new(core.clone(), scene.clone(), cfg, points.len(), object)?;
        r.set_bounds(centre, radius * 1.02)?;
        Ok(r.gather_orders(scene.sun_direction, &points)?.iter().map(|l| BounceColumns::of(l)).collect())
    };
    Ok((orders(None)?, orders(Some(object))?))
}

/// Inserts the object of `s` into `photo` (and scores against `truth` when given). The image
/// size of `s.config` is replaced by the photo's; the sky's shape is `sky`'s
/// (`sky_choice`: `auto` fits the photo under each candidate first).
#[allow(clippy::too_many_arguments)]
pub fn run_photo(
    core: &Arc<VulkanCore>,
    scene: &Scene,
    s: &InsertSettings,
    photo: &Photo,
    exposure: f32,
    truth: Option<&Photo>,
    footprint: Footprint,
    bounce: BounceSettings,
    sky: super::sky_choice::SkyArg,
    progress: &mut dyn FnMut(&str),
) -> Result<PhotoInsertResult> {
    // Before the rendering (`insert` checks again, for callers that hold a twin).
    PhotoTwin::check_truth(photo, truth)?;
    let k = footprint.resolve(photo.width, photo.height);
    let twin = match sky.fixed(scene) {
        Some(model) => {
            let scene = Scene { sky: model, ..scene.clone() };
            let mut twin = PhotoTwin::render(core, &scene, s, photo.width, photo.height, k, bounce, progress)?;
            twin.sky = super::sky_choice::SkyChoiceReport::fixed(sky, model);
            twin
        }
        None => {
            let mut config = s.config.clone();
            config.width = photo.width;
            config.height = photo.height;
            config
                .check()
                .map_err(|e| anyhow::anyhow!("{} (the photo is {}x{})", e.for_flag(), photo.width, photo.height))?;
            let radiance = photo.estimate_radiance();
            let chosen = super::sky_choice::choose_sky(
                core,
                scene,
                &config,
                s.lights,
                k,
                bounce,
                &radiance,
                photo.clip_level,
                &s.estimate,
                progress,
            )?;
            let scene = Scene { sky: chosen.model, ..scene.clone() };
            let view = Some((chosen.view, chosen.orders));
            let mut twin =
                PhotoTwin::render_with_view(core, &scene, s, photo.width, photo.height, k, bounce, view, progress)?;
            twin.sky = chosen.report;
            twin
        }
    };
    progress("estimate from the photo and composite");
    twin.insert(photo, exposure, truth)
}

impl PhotoInsertResult {
    /// Writes composite.exr (linear RGB float32, the photo's units), composite.png, compare.png
    /// (photo | composite | truth, if given | error: against the truth, else what the insertion
    /// changed; one exposure for all) and metrics.json; returns the files.
    pub fn write(&self, dir: &std::path::Path) -> Result<Vec<std::path::PathBuf>> {
        use super::output::{heat, save, to_srgb8, write_compare_and_metrics};
        crate::output::create_dir_named(dir)?;
        let (w, h) = (self.width, self.height);
        let exposure = crate::colour::exposure_for(self.truth.as_ref().unwrap_or(&self.photo));
        let mut files = vec![];
        let p = dir.join("composite.exr");
        crate::capture::write_exr_rgb(&p, w, h, &self.composite)?;
        files.push(p);
        let p = dir.join("composite.png");
        save(&p, w, h, &to_srgb8(&self.composite, exposure))?;
        files.push(p);
        let reference = self.truth.as_ref().unwrap_or(&self.photo);
        let peak = reference.iter().flatten().fold(0.0f32, |m, &x| if x.is_finite() { m.max(x) } else { m });
        let mut panels = vec![to_srgb8(&self.photo, exposure), to_srgb8(&self.composite, exposure)];
        if let Some(t) = &self.truth {
            panels.push(to_srgb8(t, exposure));
        }
        panels.push(heat(&self.composite, reference, (peak * 0.02).max(1e-6)));
        files.extend(write_compare_and_metrics(dir, w, h, &panels, &self.metrics)?);
        Ok(files)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auto_footprint_keeps_the_digital_view_within_its_pixel_budget() {
        let auto = |w, h| Footprint::Auto.resolve(w, h);
        assert_eq!(auto(160, 120), 4);
        assert_eq!(auto(512, 512), 4);
        assert_eq!(auto(513, 512), 3);
        assert_eq!(auto(640, 480), 3);
        assert_eq!(auto(1024, 768), 2);
        assert_eq!(auto(1920, 1080), 1);
        assert_eq!(auto(8000, 8000), 1, "never below one sample");
        assert_eq!(Footprint::Samples(7).resolve(1920, 1080), 7, "an explicit K is kept");
        assert_eq!("auto".parse::<Footprint>(), Ok(Footprint::Auto));
        assert_eq!("3".parse::<Footprint>(), Ok(Footprint::Samples(3)));
        for bad in ["0", "9", "-1", "2.5", "", "four"] {
            let e = bad.parse::<Footprint>().unwrap_err();
            assert!(e.contains("auto") && e.contains("1..=8"), "'{bad}': {e}");
        }
    }
}
