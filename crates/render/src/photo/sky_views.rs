//! `--sky auto`'s candidates sharing their passes: the digital view of the twin under every
//! candidate sky from one frame and one bounce bake. The G-buffer, `s`, the hemisphere shadow
//! maps and their fetches are rendered once (`RenderConfig::sky_candidates`: each fetch
//! weighed by every candidate's shapes); the bounce light is one bake carrying every sky beside
//! the sun (`BounceRenderer::with_skies`). Each candidate's view is, bit for bit, what
//! `digital_view` renders under that sky alone (the render harness holds it to that), and its
//! bakes are kept in and taken from the cache as `digital_view` keeps them.

use super::digital_view::{assemble, at_footprint, bounce_orders_skies, channel_columns, view_settings, ViewTimes};
use super::sun_rays::ray_cast_sun;
use crate::bake::{SunParts, ViewBake};
use crate::renderer::{BounceConfig, FrameParams, RenderConfig, Renderer};
use crate::timings::{ms_since, timed};
use anyhow::{Context, Result};
use std::sync::Arc;
use sunsky_gpu::passes::bounce::MAX_EXTRA_SKIES;
use sunsky_gpu::passes::sky_candidates::{CANDIDATE_LIGHTS, CANDIDATE_WEIGHTS_BYTES};
use sunsky_gpu::vk::VulkanCore;
use sunsky_io::capture::Capture;
use sunsky_io::scene::Scene;
use sunsky_model::model::{self, TermImage};
use sunsky_model::sky::SkyModel;

/// Whether `models` can share one frame and one bake at `lights` on this device: one sky and
/// `MAX_EXTRA_SKIES` more, their lanes within one pass, the lights within its weights, and
/// the device's uniform range holding them. Otherwise each candidate renders its own view.
pub fn can_share(core: &VulkanCore, models: &[SkyModel], lights: u32) -> bool {
    !models.is_empty()
        && models.len() <= 1 + MAX_EXTRA_SKIES
        && crate::renderer::sky_candidates::fits(models)
        && lights <= CANDIDATE_LIGHTS
        && core.limits.max_uniform_buffer_range as u64 >= CANDIDATE_WEIGHTS_BYTES
}

/// `digital_view` of `scene` under each of `models` (`scene.sky = models[i]`), for a photo of
/// `config`'s size, handed to `each(i, view, orders)` in order (one at a time: at the
/// footprint's size six would hold several hundred MB): candidates whose bakes the cache holds
/// are read from it, the rest rendered together (`can_share` must hold) and kept.
#[allow(clippy::too_many_arguments)]
pub fn candidate_views(
    core: &Arc<VulkanCore>,
    scene: &Scene,
    config: &RenderConfig,
    lights: u32,
    footprint: u32,
    bounce: Option<BounceConfig>,
    models: &[SkyModel],
    each: &mut dyn FnMut(usize, Capture, Vec<TermImage>) -> Result<()>,
) -> Result<()> {
    let (big, (w, h, f)) = at_footprint(config, footprint)?;
    let settings = view_settings(&big, footprint, lights, bounce);
    let cache = config.bakes.as_ref();
    let keys: Vec<Option<_>> = match cache {
        Some(_) => crate::bake::keys_for_skies(core, scene, &settings, models).into_iter().map(Some).collect(),
        None => models.iter().map(|_| None).collect(),
    };
    // As `digital_view` looks up: the view's entry, then (where it hit) the sun's.
    let mut parts: Vec<Option<(ViewBake, SunParts)>> = keys
        .iter()
        .map(|k| {
            let (c, k) = (cache?, k.as_ref()?);
            match c.load_view(k) {
                Some(v) => c.load_sun(k).map(|s| (v, s)),
                None => {
                    c.skip_sun(k);
                    None
                }
            }
        })
        .collect();
    let missing: Vec<SkyModel> = models.iter().zip(&parts).filter(|(_, p)| p.is_none()).map(|(m, _)| *m).collect();
    let shared =
        if missing.is_empty() { None } else { Some(render_shared(core, scene, &big, lights, bounce, &missing)?) };
    let clock = big.timings.as_ref();
    // One candidate's full-size parts at a time: they are the footprint's size, six at once
    // would hold several hundred MB.
    let mut next = 0;
    for (i, p) in parts.iter_mut().enumerate() {
        let (v, s) = match p.take() {
            Some(vs) => vs,
            None => {
                let vs = shared.as_ref().expect("the missing candidates rendered").parts(next);
                next += 1;
                if let (Some(c), Some(k)) = (cache, &keys[i]) {
                    timed(clock, "cache_write", || {
                        c.store_view(k, &vs.0);
                        c.store_sun(k, &vs.1);
                    });
                }
                vs
            }
        };
        let (view, orders) = assemble(v, s, &big, (w, h, f));
        each(i, view, orders)?;
    }
    Ok(())
}

/// One column's value at every point, for each bounce order.
type OrderColumns = Vec<Vec<[f32; 3]>>;

/// What one frame and one bake under several skies gave: the frame's capture and positions,
/// each sky's lanes (`Renderer::read_sky_candidates`) and b_sky of each order, and b_sun.
struct Shared {
    models: Vec<SkyModel>,
    capture: Capture,
    positions: Vec<[f32; 3]>,
    lanes: Vec<Vec<Vec<f32>>>,
    bounce_sky: Vec<OrderColumns>,
    bounce_sun: OrderColumns,
}

impl Shared {
    /// Both parts of sky `i`'s digital view, as `digital_view` renders them under it alone.
    fn parts(&self, i: usize) -> (ViewBake, SunParts) {
        let (c, lanes) = (&self.capture, &self.lanes[i]);
        let (sky_visibility, channel_sky) = if self.models[i] == SkyModel::Uniform {
            (lanes[0].clone(), None)
        } else {
            // As `digital_view` takes a shaped sky's frame (lanes: green's, red's, blue's).
            let (c, terms) = channel_columns(&lanes[0], &lanes[1], &lanes[2]);
            (c, Some(terms))
        };
        let view = ViewBake {
            material: c.material.clone(),
            albedo: c.albedo.clone(),
            normal: c.normal.clone(),
            depth: c.depth.clone(),
            position: self.positions.clone(),
            sky_visibility,
            channel_sky,
            bounce_sky: self.bounce_sky[i].clone(),
        };
        let sun =
            SunParts { sun_shadow: c.sun_shadow.clone(), bounce_sun: self.bounce_sun.clone(), meta: c.meta.clone() };
        (view, sun)
    }
}

/// Both parts of each candidate's digital view from one frame and one bake, at `big`'s size.
fn render_shared(
    core: &Arc<VulkanCore>,
    scene: &Scene,
    big: &RenderConfig,
    lights: u32,
    bounce: Option<BounceConfig>,
    models: &[SkyModel],
) -> Result<Shared> {
    let clock = big.timings.as_ref();
    let config = RenderConfig { three_channel_sky: false, sky_candidates: models.to_vec(), ..big.clone() };
    let mut r = timed(clock, "setup", || Renderer::new(core.clone(), scene.clone(), config))?;
    let mut p = FrameParams::from_scene(scene, lights);
    p.lights = lights;
    p.camera_view = false;
    r.render_frame(&p, &mut |_, _| {})?;
    let t_read = std::time::Instant::now();
    let mut c = r.read_capture(&p);
    let positions = r.read_positions();
    // The sun's part is the same under every candidate sky: the rays' `s` where asked for, as
    // `digital_view`'s own.
    if let Some(s) = ray_cast_sun(scene, big, &positions, &c.normal, &c.meta) {
        c.sun_shadow = s;
    }
    let lanes = r.read_sky_candidates().context("a renderer made with sky candidates has their lanes")?;
    drop(r);
    if let Some(c) = clock {
        c.add("read", ms_since(t_read));
    }
    let points: Vec<([f32; 3], [f32; 3])> = positions.iter().copied().zip(c.normal.iter().copied()).collect();
    // b_sky of each order per candidate, and b_sun of each order (the same under every sky).
    let (skies, sun): (Vec<OrderColumns>, OrderColumns) = match bounce {
        Some(cfg) => {
            // The first candidate as the scene's sky, the others carried beside it.
            let first = Scene { sky: models[0], ..scene.clone() };
            let got = bounce_orders_skies(core, &first, big, cfg, &points, &models[1..], &mut ViewTimes::default())?;
            let of =
                |o: &Vec<model::ColumnTerms>, sky: bool| o.iter().map(|t| if sky { t.sky } else { t.sun }).collect();
            let mut skies = vec![got.orders.iter().map(|o| of(o, true)).collect()];
            skies.extend(got.extra);
            (skies, got.orders.iter().map(|o| of(o, false)).collect())
        }
        None => (vec![vec![]; models.len()], vec![]),
    };
    Ok(Shared { models: models.to_vec(), capture: c, positions, lanes, bounce_sky: skies, bounce_sun: sun })
}
