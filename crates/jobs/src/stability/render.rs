//! The renders behind the stability study: the base capture, the degradations that need a new
//! render, and the temporal study on the real-time loop (day cycle, sun-colour steps).
//!
//! The caller owns the setup's renderer (`RenderSetup::renderer`) for a whole sweep; renderers
//! for other configurations (shadow-map resolution, bias) and the temporal study's loops are
//! made, used and dropped within one call (pools and passes go with them, in the order
//! `Renderer` documents).

use super::Degradation;
use anyhow::{Context, Result};
use glam::{Quat, Vec3};
use std::sync::Arc;
use sunsky_gpu::vk::VulkanCore;
use sunsky_io::capture::Capture;
use sunsky_io::protocol::{DayCycle, LightSteps, Lighting};
use sunsky_io::scene::Scene;
use sunsky_model::temporal::{jitter_within, lag_after_step, FilterSettings, Measurement, TemporalFilter};
use sunsky_render::frame_loop::{CapturePolicy, EstimateRecord, FrameLoop, LoopSettings};
use sunsky_render::renderer::{FrameParams, RenderConfig, Renderer};

/// What the captures are rendered with.
#[derive(Clone)]
pub struct RenderSetup {
    pub core: Arc<VulkanCore>,
    pub scene: Scene,
    pub config: RenderConfig,
    /// Hemisphere lights of the digital view and of the camera view.
    pub lights: u32,
    pub ref_lights: u32,
}

impl RenderSetup {
    fn params(&self) -> FrameParams {
        let mut p = FrameParams::from_scene(&self.scene, self.ref_lights);
        p.lights = self.lights;
        p
    }

    /// A renderer at `config`; `renderer()` at the setup's own, which `base` and every
    /// degradation that keeps the configuration (grazing sun, pose) render with.
    fn renderer_with(&self, config: RenderConfig) -> Result<Renderer> {
        Ok(Renderer::new(self.core.clone(), self.scene.clone(), config)?)
    }

    pub fn renderer(&self) -> Result<Renderer> {
        self.renderer_with(self.config.clone())
    }

    /// The undegraded capture, rendered with `r` (from `renderer`).
    pub fn base(&self, r: &mut Renderer) -> Result<Capture> {
        capture(r, &self.params())
    }

    /// The capture for a degradation that needs a render (`Degradation::needs_render`). `r` is
    /// the setup's renderer, `base` its undegraded capture (the views a degradation keeps).
    pub fn render_degraded(&self, r: &mut Renderer, base: &Capture, d: Degradation, m: f64) -> Result<Capture> {
        let mut p = self.params();
        let m32 = m as f32;
        let what = || format!("stability: rendering {} at {m}", d.name());
        match d {
            Degradation::GrazingSun => {
                let s = p.sun_direction.normalize();
                let azimuth = s.x.atan2(s.z).to_degrees();
                p.sun_direction = sunsky_model::sun::sun_direction_from_angles(m32, azimuth);
                capture(r, &p).with_context(what)
            }
            Degradation::SunDirectionSearched => {
                // The twin's sun m degrees off (as `degrade` turns it for SunDirection) is the
                // search's start; the digital view is then rendered at the sun it finds (at the
                // start where the shadows do not determine one), the camera view kept.
                let truth = p.sun_direction.normalize();
                let axis = truth.cross(Vec3::Y).normalize_or(Vec3::X);
                let start = Quat::from_axis_angle(axis, m32.to_radians()) * truth;
                let scene = sunsky_io::scene::Scene { sun_direction: start, ..self.scene.clone() };
                let settings =
                    sunsky_render::sun_search::SunSearchSettings { start: Some(start), ..Default::default() };
                let found = sunsky_render::sun_search::search(
                    &self.core,
                    &scene,
                    &self.config,
                    1,
                    base,
                    &base.radiance,
                    None,
                    &settings,
                    &mut |_| {},
                )
                .with_context(what)?;
                p.sun_direction = if found.determined { Vec3::from(found.direction) } else { start };
                p.camera_view = false;
                let digital = capture(r, &p).with_context(what)?;
                Ok(Capture { radiance: base.radiance.clone(), ..digital })
            }
            Degradation::ShadowResolution => {
                let config = RenderConfig { shadow_res: m as u32, ..self.config.clone() };
                capture(&mut self.renderer_with(config)?, &p).with_context(what)
            }
            Degradation::ShadowBias => {
                // The digital view with the bias scaled; the camera view as it was.
                let config = RenderConfig { shadow_bias: m32, ..self.config.clone() };
                let digital = capture(&mut self.renderer_with(config)?, &p).with_context(what)?;
                Ok(Capture { radiance: base.radiance.clone(), ..digital })
            }
            Degradation::PoseRotation => {
                // The camera view from a camera turned about its up axis; the digital view from
                // the pose the twin believes (the base capture's).
                let c = &mut p.camera;
                let turn = Quat::from_axis_angle(c.up.normalize_or(Vec3::Y), m32.to_radians());
                c.look_at = c.position + turn * (c.look_at - c.position);
                let turned = capture(r, &p).with_context(what)?;
                Ok(Capture { radiance: turned.radiance, ..base.clone() })
            }
            _ => anyhow::bail!("{} is applied to a capture, not rendered", d.name()),
        }
    }
}

fn capture(r: &mut Renderer, p: &FrameParams) -> Result<Capture> {
    r.render_frame(p, &mut |_, _| {})?;
    Ok(r.read_capture(p))
}

/// One temporal run: per estimate, the frame, the truth, the raw and the filtered estimate, as
/// [La r, g, b, Ld r, g, b].
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct TemporalRun {
    pub frames: Vec<u64>,
    pub truth: Vec<[f64; 6]>,
    pub raw: Vec<[f64; 6]>,
    pub filtered: Vec<[f64; 6]>,
    /// Frames (index into `frames`) where the light steps, for step runs.
    pub steps: Vec<usize>,
}

impl TemporalRun {
    /// Jitter of component `k`, raw and filtered (`temporal::jitter_within`): over the
    /// stretches between steps, leaving out the first `skip` estimates of the run and the 6 after
    /// each step (the filter's start and its lag allowance), so a step is not counted as jitter.
    pub fn jitter(&self, k: usize, skip: usize) -> (f64, f64) {
        let starts = std::iter::once(skip).chain(self.steps.iter().map(|&at| at + 6));
        let ends = self.steps.iter().copied().chain(std::iter::once(self.frames.len()));
        let segments: Vec<_> = starts.zip(ends).map(|(a, b)| a..b.max(a)).collect();
        let col = |v: &[[f64; 6]]| v.iter().map(|x| x[k]).collect::<Vec<_>>();
        (jitter_within(&col(&self.raw), &segments), jitter_within(&col(&self.filtered), &segments))
    }

    /// Worst lag (frames) of the filtered component `k` after the steps: until within `within`
    /// of the new truth for the rest of the step; None if it never settles.
    pub fn worst_lag(&self, k: usize, within: f64) -> Option<usize> {
        let mut worst = 0;
        for (j, &at) in self.steps.iter().enumerate() {
            let end = self.steps.get(j + 1).copied().unwrap_or(self.frames.len());
            let x: Vec<f64> = self.filtered[at..end].iter().map(|v| v[k]).collect();
            worst = worst.max(lag_after_step(&x, 0, self.truth[at][k], within)?);
        }
        Some(worst)
    }
}

/// What the report and the command print for one Ld channel of a run.
pub struct LdSummary {
    pub jitter_raw: f64,
    pub jitter_filtered: f64,
    /// Worst lag after a step: "N frames", "never settles", or "-" for a run without steps.
    pub lag: String,
}

impl TemporalRun {
    /// Ld channel `k`: jitter after the filter's first 10 estimates, lag to within 5 %.
    pub fn ld_summary(&self, k: usize) -> LdSummary {
        let (jitter_raw, jitter_filtered) = self.jitter(3 + k, 10);
        let lag = if self.steps.is_empty() {
            "-".to_string()
        } else {
            self.worst_lag(3 + k, 0.05).map_or("never settles".into(), |l| format!("{l} frames"))
        };
        LdSummary { jitter_raw, jitter_filtered, lag }
    }
}

fn record(e: &EstimateRecord) -> Measurement {
    let value = [e.light.la[0], e.light.la[1], e.light.la[2], e.light.ld[0], e.light.ld[1], e.light.ld[2]];
    let sd = [e.la_stderr[0], e.la_stderr[1], e.la_stderr[2], e.ld_stderr[0], e.ld_stderr[1], e.ld_stderr[2]];
    Measurement { value, stderr: sd.map(Some) }
}

fn six(l: &Lighting) -> [f64; 6] {
    [l.light.la[0], l.light.la[1], l.light.la[2], l.light.ld[0], l.light.ld[1], l.light.ld[2]].map(|x| x as f64)
}

/// Runs the real-time loop for `frames` frames and filters its estimates with `filter`. Every
/// frame's capture is estimated, in order: the loop runs (and drains) one frame at a time, so no
/// capture is superseded and the run does not depend on how busy the machine is.
fn temporal_run(
    setup: &RenderSetup,
    mut settings: LoopSettings,
    frames: u64,
    filter: FilterSettings,
) -> Result<TemporalRun> {
    settings.policy = CapturePolicy::Wait;
    settings.warmup_frames = 0;
    settings.history = frames as usize + 16;
    settings.lights = setup.lights;
    settings.ref_lights = setup.ref_lights;
    settings.config = setup.config.clone();
    let stepped = settings.steps.is_some();
    let object = sunsky_render::insert::sphere_at_spot(&setup.scene)?;
    let mut lp = FrameLoop::new(setup.core.clone(), setup.scene.clone(), object, settings)?;
    for _ in 0..frames {
        lp.run(1, 1, None, &mut |_| {})?;
    }
    let hist = lp.history();
    let mut f = TemporalFilter::new(filter);
    let mut run = TemporalRun::default();
    let mut last: Option<[f64; 6]> = None;
    for e in &hist {
        let truth = six(&lp.light_of(e.frame));
        if stepped && last.is_some_and(|l| l != truth) {
            run.steps.push(run.frames.len());
        }
        last = Some(truth);
        run.frames.push(e.frame);
        run.truth.push(truth);
        let m = record(e);
        run.raw.push(m.value);
        run.filtered.push(f.update(&m));
    }
    Ok(run)
}

/// The day cycle (`frames` frames from sunrise to sunset), raw and filtered.
pub fn day_cycle(setup: &RenderSetup, frames: u32, filter: FilterSettings) -> Result<TemporalRun> {
    let settings = LoopSettings { cycle: DayCycle { frames, ..Default::default() }, ..Default::default() };
    temporal_run(setup, settings, frames as u64, filter)
}

/// The sun-colour protocol's four settings, `frames_per_step` frames each, while the sun moves
/// along a day cycle of the same length: the filter's lag after each step, and its jitter
/// between them.
pub fn sun_colour_steps(setup: &RenderSetup, frames_per_step: u32, filter: FilterSettings) -> Result<TemporalRun> {
    let mut steps = LightSteps::sun_colour(setup.scene.sun_direction, frames_per_step);
    let n = steps.ld.len() as u64 * frames_per_step as u64;
    steps.sun_path = Some(DayCycle { frames: n as u32, ..Default::default() });
    let settings = LoopSettings { steps: Some(steps), ..Default::default() };
    temporal_run(setup, settings, n, filter)
}
