//! Photo mode's digital view: the twin rendered at the photo's size, each photo pixel's
//! footprint sampled K x K times and box-averaged, with the column terms that make the averaged
//! view's columns the footprint's mean of the model's (`model::footprint_terms`), a shaped
//! sky's channels (`model::channel_sky`) and the bounce light of each order. No camera view is
//! rendered: the photo is one.

use super::options::MAX_FOOTPRINT;
use super::sun_rays::ray_cast_sun;
use crate::bake::{SunParts, ViewBake, ViewSettings};
use crate::renderer::{
    capture_meta, BounceConfig, BounceRenderer, FrameParams, RenderConfig, Renderer, SkyOrders, SunVisibility,
};
use crate::timings::{ms_since, scoped, timed};
use anyhow::{bail, Context, Result};
use glam::Vec3;
use serde::Serialize;
use std::sync::Arc;
use sunsky_gpu::vk::VulkanCore;
use sunsky_io::capture::Capture;
use sunsky_io::scene::Scene;
use sunsky_model::materials::NO_LABEL;
use sunsky_model::model::{self, FootprintSample, TermImage};
use sunsky_model::sky::{ShapeChannel, SkyModel};

/// A footprint labelled with its material has every sample's normal within about 18 degrees
/// of its first's. Across an edge (two faces of a box) the K x K grid gives a face a fraction
/// of a pixel wide a multiple of 1/K of the footprint, the same on every pixel along a straight
/// edge: fence's rail, its sunlit top 0.4 pixels over its shaded front, had its gain 13.4 % off
/// at K = 4 (2.0 % at K = 8); without its edges, 5.9 %. A smooth surface turns far less within
/// a pixel (a 0.45 m sphere 6 m away, under 3 degrees a pixel away from its silhouette, whose
/// pixels mostly hold background too).
const ONE_FACE_COS: f32 = 0.95;

/// The digital view of `scene` for a photo of `config`'s size: rendered at `footprint` times
/// the width and height and box-averaged per photo pixel (albedo per channel, c, s, and the
/// normal, renormalised), so that its pixels cover what a photo's pixel covers; a photo pixel
/// with background anywhere in its footprint is background. `footprint` 1 is one pixel-centre
/// sample. The model's columns are averaged exactly (docs/path-traced-reference.md measures
/// the difference): with `footprint` > 1 the capture's `terms` hold the footprint's share
/// of the columns (`model::footprint_terms`; not bounce light: the model without bounces).
/// Under a shaped sky (`scene.sky`) c is green's shape (at most 1, as the estimator takes it),
/// and `terms` also hold each channel's difference to it in its sky column
/// (`model::channel_sky`, from one frame: `ShapeChannel::GreenRedBlue`). No camera view is
/// rendered: the photo is one.
/// With `bounce`, also the bounce light of every order 1..=K at the same pixels (element
/// K' - 1: bounces 1 to K', averaged the same way, the footprint's share and the channels'
/// shapes included), for `fit_bounces`.
pub fn digital_view(
    core: &Arc<VulkanCore>,
    scene: &Scene,
    config: &RenderConfig,
    lights: u32,
    footprint: u32,
    bounce: Option<BounceConfig>,
) -> Result<(Capture, Vec<TermImage>)> {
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
    /// The gather of every order at once (`BounceRenderer::gather_ms`; 0 where each order's
    /// gather is in `order_ms`).
    pub gather_ms: f64,
}

impl ViewTimes {
    /// The cost of a twin with `k` bounces: the view, and with k > 0 the bounce set-up,
    /// orders 1..=k and the gather (where every order was gathered at once, its whole time: a
    /// gather of fewer orders looks up the same occluders, and fetches less).
    pub fn cost_ms(&self, k: usize) -> f64 {
        if k == 0 {
            return self.view_ms;
        }
        self.view_ms + self.bounce_setup_ms + self.order_ms.iter().take(k).sum::<f64>() + self.gather_ms
    }
}

/// `digital_view`, timed.
pub fn digital_view_timed(
    core: &Arc<VulkanCore>,
    scene: &Scene,
    config: &RenderConfig,
    lights: u32,
    footprint: u32,
    bounce: Option<BounceConfig>,
) -> Result<(Capture, Vec<TermImage>, ViewTimes)> {
    let mut times = ViewTimes::default();
    let (mut big, (w, h, f)) = at_footprint(config, footprint)?;
    // Under a shaped sky each channel has its own shape (`sunsky_model::sky`): c is rendered under
    // green's, and red's and blue's differences to it join their channels' columns below. All
    // three come from one frame: each shadow fetch is weighted by the three shapes at once.
    let shaped = scene.sky != SkyModel::Uniform;
    big.three_channel_sky = shaped;
    let clock = config.timings.as_ref();
    // The twin's part and the sun's (`bake`): from the cache where it has them, else rendered
    // (and kept). Either way the same arrays reach the average below.
    let cache = config.bakes.as_ref();
    let settings = view_settings(&big, footprint, lights, bounce);
    let keys = cache.map(|_| crate::bake::keys(core, scene, &settings));
    let cached = cache.zip(keys.as_ref());
    let view_hit = cached.and_then(|(c, k)| c.load_view(k));
    let sun_hit = match (&view_hit, cached) {
        (Some(_), Some((c, k))) => c.load_sun(k),
        (None, Some((c, k))) => {
            c.skip_sun(k);
            None
        }
        _ => None,
    };
    let (view, sun) = match (view_hit, sun_hit) {
        (Some(v), Some(s)) => (v, s),
        (Some(v), None) => {
            let s = render_sun_parts(core, scene, &big, lights, bounce, &v, &mut times)?;
            if let Some((c, k)) = cached {
                timed(clock, "cache_write", || c.store_sun(k, &s));
            }
            (v, s)
        }
        (None, _) => {
            let (v, s) = render_view(core, scene, &big, lights, bounce, &mut times)?;
            if let Some((c, k)) = cached {
                timed(clock, "cache_write", || {
                    c.store_view(k, &v);
                    c.store_sun(k, &s);
                });
            }
            (v, s)
        }
    };
    let (c, orders) = assemble(view, sun, &big, (w, h, f));
    Ok((c, orders, times))
}

/// `config` at `footprint` times its width and height (the samples' size), and the photo's
/// `(w, h, footprint)`; a footprint outside 1..=`MAX_FOOTPRINT` is an error naming the flag.
pub(super) fn at_footprint(config: &RenderConfig, footprint: u32) -> Result<(RenderConfig, (usize, usize, usize))> {
    if !(1..=MAX_FOOTPRINT).contains(&footprint) {
        bail!("--footprint {footprint}: must be 1..={MAX_FOOTPRINT}");
    }
    let mut big = config.clone();
    big.width *= footprint;
    big.height *= footprint;
    Ok((big, (config.width as usize, config.height as usize, footprint as usize)))
}

/// What a digital view's bake depends on beyond the scene (`bake::keys`), for `big` (the
/// footprint's size).
pub(super) fn view_settings(
    big: &RenderConfig,
    footprint: u32,
    lights: u32,
    bounce: Option<BounceConfig>,
) -> ViewSettings {
    ViewSettings {
        width: big.width,
        height: big.height,
        footprint,
        lights,
        shadow_res: big.shadow_res,
        ref_shadow_res: big.ref_shadow_res,
        batch_layers: big.batch_layers,
        shadow_bias: big.shadow_bias,
        bounce: bounce.map(|b| (b.directions, b.res, b.bounces)),
        sun_rays: big.sun_visibility == SunVisibility::Rays,
        surfel_sun_rays: bounce.is_some_and(|b| b.sun_visibility == SunVisibility::Rays),
    }
}

/// The digital view at the photo's size `(w, h)` from its two parts rendered at footprint `f`
/// (`big`): the channels' shapes added to the bounce orders, and with `f` > 1 the footprint's
/// box average and its exact column terms (`digital_view`'s docs).
pub(super) fn assemble(
    view: ViewBake,
    sun: SunParts,
    big: &RenderConfig,
    (w, h, f): (usize, usize, usize),
) -> (Capture, Vec<TermImage>) {
    let clock = big.timings.as_ref();
    let n_samples = view.depth.len();
    let channel_sky = view.channel_sky.map(|sky| TermImage { sky, sun: vec![[0.0; 3]; n_samples] });
    let mut orders: Vec<TermImage> =
        view.bounce_sky.into_iter().zip(sun.bounce_sun).map(|(sky, sun)| TermImage { sky, sun }).collect();
    let mut c = Capture {
        width: big.width,
        height: big.height,
        radiance: vec![[0.0; 3]; n_samples],
        albedo: view.albedo,
        normal: view.normal,
        sun_shadow: sun.sun_shadow,
        sky_visibility: view.sky_visibility,
        depth: view.depth,
        terms: None,
        material: view.material,
        meta: sun.meta,
    };
    let t_avg = std::time::Instant::now();
    // The channels' shapes: their difference to the view's c added to each order's sky
    // column, and (as the model without bounces) the view's own.
    if let Some(d) = &channel_sky {
        orders.iter_mut().for_each(|o| o.add(d));
    }
    if f == 1 {
        c.terms = channel_sky;
        return (c, orders);
    }
    let _average = scoped(clock, "footprint");
    let n = w * h;
    let mut out = Capture {
        width: w as u32,
        height: h as u32,
        radiance: vec![[0.0; 3]; n],
        albedo: vec![[0.0; 3]; n],
        normal: vec![[0.0; 3]; n],
        sun_shadow: vec![0.0; n],
        sky_visibility: vec![0.0; n],
        depth: vec![f32::INFINITY; n],
        terms: None,
        material: vec![NO_LABEL; if c.material.is_empty() { 0 } else { n }],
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
            // One material on one face over the whole footprint, or none: a mixed pixel's gain is
            // unknown, and an edge's is biased (`ONE_FACE_COS`).
            let first = c.material.get(sample(x, y, 0, 0)).copied().unwrap_or(NO_LABEL);
            let first_normal = Vec3::from(c.normal[sample(x, y, 0, 0)]);
            let mut one_material = true;
            for dy in 0..f {
                for dx in 0..f {
                    let j = sample(x, y, dx, dy);
                    all &= c.is_foreground(j);
                    one_material &= c.material.get(j).is_some_and(|&m| m == first)
                        && Vec3::from(c.normal[j]).dot(first_normal) >= ONE_FACE_COS;
                    (0..3).for_each(|k| rho[k] += c.albedo[j][k]);
                    nrm += Vec3::from(c.normal[j]);
                    s += c.sun_shadow[j];
                    a += c.sky_visibility[j];
                    d += c.depth[j];
                }
            }
            let i = y * w + x;
            if all && nrm.length() > 1e-6 {
                keep[i] = true;
                out.albedo[i] = rho.map(|v| v * inv);
                out.normal[i] = nrm.normalize().into();
                out.sun_shadow[i] = s * inv;
                out.sky_visibility[i] = a * inv;
                out.depth[i] = d * inv;
                if one_material && !out.material.is_empty() {
                    out.material[i] = first;
                }
            }
        }
    }
    // The model's columns averaged exactly (`model::footprint_terms`): on statue's
    // direct-only photo Ld came out 0.4 % low at any shadow resolution without.
    let l = Vec3::from(c.meta.sun_direction).normalize_or_zero();
    let sun_up = model::sun_up(l, c.meta.up.map_or(model::UP, Vec3::from));
    let sun_of = |s: f32, n: [f32; 3]| model::sun_term(s.clamp(0.0, 1.0), model::cos_incidence(n, l.into()), sun_up);
    let mut samples = Vec::with_capacity(f * f);
    let exact = |b: Option<&TermImage>, samples: &mut Vec<FootprintSample>| -> TermImage {
        let mut out_t = TermImage::zeros(n);
        for i in (0..n).filter(|&i| keep[i]) {
            let (x, y) = (i % w, i / w);
            samples.clear();
            for dy in 0..f {
                for dx in 0..f {
                    let j = sample(x, y, dx, dy);
                    let mut terms = b.map_or_else(Default::default, |b| b.at(j));
                    if !sun_up {
                        terms.sun = [0.0; 3]; // no bounce of sunlight with the sun down
                    }
                    samples.push(FootprintSample {
                        rho: c.albedo[j],
                        c: c.sky_visibility[j].clamp(0.0, 1.0),
                        sun: sun_of(c.sun_shadow[j], c.normal[j]),
                        terms,
                    });
                }
            }
            let (c_avg, sun_avg) = (out.sky_visibility[i].clamp(0.0, 1.0), sun_of(out.sun_shadow[i], out.normal[i]));
            let t = model::footprint_terms(samples, out.albedo[i], c_avg, sun_avg);
            (out_t.sky[i], out_t.sun[i]) = (t.sky, t.sun);
        }
        out_t
    };
    if let Some(c) = clock {
        c.add("average", ms_since(t_avg));
    }
    let t_terms = std::time::Instant::now();
    let own = exact(channel_sky.as_ref(), &mut samples);
    let orders: Vec<TermImage> = orders.iter().map(|b| exact(Some(b), &mut samples)).collect();
    if let Some(c) = clock {
        c.add("terms", ms_since(t_terms));
    }
    out.terms = Some(own);
    (out, orders)
}

/// Renders both parts of a digital view (`bake`): the frame with c (and a shaped sky's
/// channels) and s, then the bounce light of every order, split into its sky and sun columns.
fn render_view(
    core: &Arc<VulkanCore>,
    scene: &Scene,
    big: &RenderConfig,
    lights: u32,
    bounce: Option<BounceConfig>,
    times: &mut ViewTimes,
) -> Result<(ViewBake, SunParts)> {
    let t0 = std::time::Instant::now();
    let clock = big.timings.as_ref();
    let shaped = big.three_channel_sky;
    let mut r = timed(clock, "setup", || Renderer::new(core.clone(), scene.clone(), big.clone()))?;
    let mut p = FrameParams::from_scene(scene, lights);
    p.lights = lights;
    p.camera_view = false;
    if shaped {
        p.sky_channel = ShapeChannel::GreenRedBlue;
    }
    r.render_frame(&p, &mut |_, _| {})?;
    let t_read = std::time::Instant::now();
    let mut c = r.read_capture(&p);
    let positions = r.read_positions();
    if let Some(s) = ray_cast_sun(scene, big, &positions, &c.normal, &c.meta) {
        c.sun_shadow = s;
    }
    // A shaped sky: the view's c is green's within [0, 1], each channel's column carries the
    // rest (`model::channel_sky`).
    let channel_sky: Option<Vec<[f32; 3]>> = if shaped {
        let [red, blue] = r.read_sky_red_blue().context("a shaped sky's renderer has red's and blue's targets")?;
        let (green, terms) = channel_columns(&c.sky_visibility, &red, &blue);
        c.sky_visibility = green;
        Some(terms)
    } else {
        None
    };
    drop(r);
    if let Some(c) = clock {
        c.add("read", ms_since(t_read));
    }
    times.view_ms = ms_since(t0);
    let points: Vec<([f32; 3], [f32; 3])> = positions.iter().copied().zip(c.normal.iter().copied()).collect();
    let orders = match bounce {
        Some(cfg) => bounce_orders(core, scene, big, cfg, &points, times)?,
        None => vec![],
    };
    let (bounce_sky, bounce_sun) = orders.into_iter().map(|o| (o.sky, o.sun)).unzip();
    let view = ViewBake {
        material: c.material,
        albedo: c.albedo,
        normal: c.normal,
        depth: c.depth,
        position: positions,
        sky_visibility: c.sky_visibility,
        channel_sky,
        bounce_sky,
    };
    Ok((view, SunParts { sun_shadow: c.sun_shadow, bounce_sun, meta: c.meta }))
}

/// The sun's part of a digital view whose twin's part is `view` (a cache hit): a frame without
/// sky visibility (the G-buffer and s), and the bounce light, whose sun columns are kept.
fn render_sun_parts(
    core: &Arc<VulkanCore>,
    scene: &Scene,
    big: &RenderConfig,
    lights: u32,
    bounce: Option<BounceConfig>,
    view: &ViewBake,
    times: &mut ViewTimes,
) -> Result<SunParts> {
    let t0 = std::time::Instant::now();
    let clock = big.timings.as_ref();
    let config = RenderConfig { three_channel_sky: false, ..big.clone() };
    let mut p = FrameParams::from_scene(scene, lights);
    p.lights = lights;
    p.camera_view = false;
    p.sky_visibility = false;
    let meta = capture_meta(&config, &scene.name, &p);
    // Shadow rays at the view's samples need no frame; the shadow map's `s` is a frame's.
    let sun_shadow = match ray_cast_sun(scene, big, &view.position, &view.normal, &meta) {
        Some(s) => s,
        None => {
            let mut r = timed(clock, "setup", || Renderer::new(core.clone(), scene.clone(), config))?;
            r.render_frame(&p, &mut |_, _| {})?;
            timed(clock, "read", || r.read_capture(&p)).sun_shadow
        }
    };
    times.view_ms = ms_since(t0);
    let points: Vec<([f32; 3], [f32; 3])> = view.position.iter().copied().zip(view.normal.iter().copied()).collect();
    let bounce_sun = match bounce {
        Some(cfg) => bounce_orders(core, scene, big, cfg, &points, times)?.into_iter().map(|o| o.sun).collect(),
        None => vec![],
    };
    Ok(SunParts { sun_shadow, bounce_sun, meta })
}

/// The bounce light of every order at `points` (`BounceRenderer::gather_orders`), timed.
fn bounce_orders(
    core: &Arc<VulkanCore>,
    scene: &Scene,
    big: &RenderConfig,
    cfg: BounceConfig,
    points: &[([f32; 3], [f32; 3])],
    times: &mut ViewTimes,
) -> Result<Vec<TermImage>> {
    Ok(bounce_orders_skies(core, scene, big, cfg, points, &[], times)?
        .orders
        .iter()
        .map(|l| TermImage::of(l))
        .collect())
}

/// `bounce_orders` under the scene's sky and `extra` skies at once, in one bake
/// (`BounceRenderer::with_skies`), timed.
pub(super) fn bounce_orders_skies(
    core: &Arc<VulkanCore>,
    scene: &Scene,
    big: &RenderConfig,
    cfg: BounceConfig,
    points: &[([f32; 3], [f32; 3])],
    extra: &[SkyModel],
    times: &mut ViewTimes,
) -> Result<SkyOrders> {
    let t1 = std::time::Instant::now();
    let mut b =
        BounceRenderer::with_skies(core.clone(), scene.clone(), cfg, points.len(), big.transients.as_ref(), extra)?;
    times.bounce_setup_ms = ms_since(t1);
    let orders = b.gather_orders_skies(scene.sun_direction, points, big.gather_each_order)?;
    note_bounce_times(big, &b, times);
    Ok(orders)
}

/// A shaped sky's frame as the model takes it (`model::channel_sky`): c under green's shape
/// within [0, 1], and each channel's sky column beyond it.
pub(super) fn channel_columns(green: &[f32], red: &[f32], blue: &[f32]) -> (Vec<f32>, Vec<[f32; 3]>) {
    green
        .iter()
        .zip(red)
        .zip(blue)
        .map(|((&g, &r), &b)| {
            let (clamped, ct) = model::channel_sky([r, g, b]);
            (clamped, ct.sky)
        })
        .unzip()
}

/// `b`'s last bake's times into `times` and `big`'s clock (`bounce.*`; the set-up's already in `times`).
pub(super) fn note_bounce_times(big: &RenderConfig, b: &BounceRenderer, times: &mut ViewTimes) {
    times.order_ms = b.order_ms().to_vec();
    times.gather_ms = b.gather_ms();
    if let Some(c) = &big.timings {
        c.add("bounce.setup", times.bounce_setup_ms);
        for (k, ms) in times.order_ms.iter().enumerate() {
            c.add(&format!("bounce.order_{}", k + 1), *ms);
        }
        if times.gather_ms > 0.0 {
            c.add("bounce.gather", times.gather_ms);
        }
        if b.surfel_rays_ms() > 0.0 {
            // Within order 1's time: the maps, their surfels' rays.
            c.add("bounce.surfel_rays", b.surfel_rays_ms());
        }
    }
}
