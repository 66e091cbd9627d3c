//! `--pose-search`: the twin's camera corrected to the photo's, by direct photometric alignment
//! (`sunsky_model::pose`). A round renders the digital view at the current camera (at most
//! `POSE_LIGHTS` hemisphere lights: the pose needs the photo's edges and shading, not its last
//! percent), fits the light, and aligns the photo to the model's prediction over the view's
//! depth: 6 pose parameters and the light together, coarse to fine. A second round from the
//! corrected camera confirms it (its correction is the residual error) and gives the
//! uncertainty at the final pose. The estimate, the sun search, the sky and the composite then
//! use the corrected camera.
//!
//! The bounce light: the first round has none (at the camera that is off, the held-out
//! residual cannot tell whether the photo has some, and `--calibrate auto`'s test of every
//! photo would pay a bounce bake for it); the next takes `POSE_BOUNCES` where the held-out
//! residual prefers it. Where it does, the search is made again from the start with it in
//! every round.
//!
//! Where the photo does not determine the pose (too little texture or too few edges: the
//! rotation's standard error above `MAX_ANGLE_SIGMA_DEG`, or the alignment fails), the scene's
//! camera is kept and the estimate says `uncertain`, naming the flag.

use super::digital_view::digital_view;
use super::fit::{fit_bounces, with_bounces};
use super::options::Bounces;
use crate::renderer::{BounceConfig, RenderConfig};
use crate::timings::timed;
use anyhow::Result;
use glam::{DMat3, DVec3, Vec3};
use serde::Serialize;
use std::sync::Arc;
use sunsky_gpu::vk::VulkanCore;
use sunsky_io::photo::Photo;
use sunsky_io::scene::{Camera, Scene};
use sunsky_model::estimator::{pose_rows, Estimate, EstimateOptions};
use sunsky_model::pose::{
    align, held_out, rotation_matrix, rotation_vector, PoseFit, PoseHeldOut, PoseSettings, PoseView,
};

/// Hemisphere lights of a round's digital view at most: the alignment needs the photo's edges
/// and shading, and the light is fitted with it; c to a percent is the estimate's business
/// (the sky visibility's cost grows with the lights).
const POSE_LIGHTS: u32 = 64;

/// Bounces of light off the twin a round's model may take after the first (where the
/// held-out residual prefers them). A path-traced photo has all of them; a model without (as
/// before stop 48) left fence's camera 0.1 degrees further off. One is most of that light
/// (docs/pose.md), at a bounce bake and gather a round.
const POSE_BOUNCES: u32 = 1;

/// Rounds at most: the first corrects, the second confirms.
const ROUNDS: usize = 2;
/// A round whose correction is below this (degrees, and scene units) ends the search.
const DONE_DEG: f64 = 0.005;
const DONE_DISTANCE: f64 = 5e-4;
/// Above this standard error of the rotation (degrees) the photo does not determine the pose.
pub const MAX_ANGLE_SIGMA_DEG: f64 = 0.5;

/// What the pose search found.
#[derive(Clone, Debug, Serialize)]
pub struct PoseSearchResult {
    /// Whether the photo determines the pose (else the scene's camera was kept).
    pub determined: bool,
    /// The correction from the scene's camera to the photo's: its rotation R as axis times
    /// angle in degrees (R maps coordinates in the scene camera's frame, x right, y down, z
    /// the view direction, to the photo camera's: the camera's axes turn by R's inverse), the
    /// angle, and the camera's move in the world (scene units).
    pub rotation_deg: [f64; 3],
    pub angle_deg: f64,
    pub translation: [f64; 3],
    pub distance: f64,
    /// Standard errors of the angle (degrees) and the distance, from the last round.
    pub angle_sigma_deg: f64,
    pub distance_sigma: f64,
    /// The camera the estimate used.
    pub position: [f32; 3],
    pub look_at: [f32; 3],
    pub up: [f32; 3],
    pub rounds: usize,
    /// Pixels aligned in the last round, and its iterations.
    pub pixels: usize,
    pub iterations: usize,
    /// Why the pose was not determined.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
}

impl PoseSearchResult {
    /// Marks `e` uncertain where the pose was not determined.
    pub fn flag(&self, e: &mut Estimate) {
        if let Some(why) = self.reason.as_ref().filter(|_| !self.determined) {
            super::response::flag(e, Some(format!("--pose-search: {why}; the scene's camera was kept")));
        }
    }
}

/// The camera's frame in the world: columns right, down, view direction (`pose`'s frame).
fn frame(c: &Camera) -> DMat3 {
    let f = (c.look_at - c.position).as_dvec3().normalize();
    let right = f.cross(c.up.as_dvec3()).normalize();
    let up = right.cross(f);
    DMat3::from_cols(right, -up, f)
}

/// `camera` moved by `fit`'s correction.
pub fn corrected(camera: &Camera, fit: &PoseFit) -> Camera {
    moved_by(camera, rotation_matrix(fit.rotation), DVec3::from(fit.translation))
}

/// `camera` moved by the pose `X' = R X + t` (module docs of `sunsky_model::pose`: the new
/// camera sits at `-R^T t` in this camera's frame, looking along `R^T z`, its up `R^T (-y)`).
fn moved_by(camera: &Camera, r: DMat3, t: DVec3) -> Camera {
    let m = frame(camera);
    let rt = r.transpose();
    let centre = camera.position.as_dvec3() + m * (-(rt * t));
    let forward = m * (rt * DVec3::Z);
    let up = m * (rt * -DVec3::Y);
    let reach = (camera.look_at - camera.position).length() as f64;
    Camera {
        position: centre.as_vec3(),
        look_at: (centre + forward * reach).as_vec3(),
        up: up.as_vec3(),
        fov_y_deg: camera.fov_y_deg,
    }
}

/// The rotation (axis-angle, radians, in `from`'s frame) and the move (world) from `from` to `to`.
fn difference(from: &Camera, to: &Camera) -> ([f64; 3], DVec3) {
    let (a, b) = (frame(from), frame(to));
    // A point's coordinates in `to`'s frame from `from`'s: b^T a.
    (rotation_vector(&(b.transpose() * a)), (to.position - from.position).as_dvec3())
}

/// A corrected pose must lower the held-out test's robust cost by more than this fraction
/// (`sunsky_model::pose::held_out`) for `--calibrate auto` to take it: the margin the other
/// calibrations have (`sunsky_model::calibration::CALIBRATION_MARGIN`).
pub const POSE_MARGIN: f64 = sunsky_model::calibration::CALIBRATION_MARGIN;

/// `--calibrate auto`'s test of the pose (`sunsky_model::pose::held_out`), and its verdict.
#[derive(Clone, Debug, Serialize)]
pub struct PoseCheck {
    pub held_out: Option<PoseHeldOut>,
    /// Whether the search ran (the held-out cost fell by more than `POSE_MARGIN`).
    pub chosen: bool,
    pub reason: String,
}

impl PoseCheck {
    fn new(held_out: PoseHeldOut) -> PoseCheck {
        let r = held_out.ratio();
        let chosen = r < 1.0 - POSE_MARGIN;
        let reason = format!(
            "held-out robust cost over {0}x{0} tiles in 2 folds at {1}x{2}: {r:.4}x at the pose aligned ({3:.2} degrees, {4:.3} scene units) against none; {5}",
            sunsky_model::calibration::GRID,
            held_out.width,
            held_out.height,
            held_out.angle_deg,
            held_out.distance,
            if chosen {
                format!("lower by more than {:.0} %: searched", 100.0 * POSE_MARGIN)
            } else {
                format!("not lower by more than {:.0} %: the scene's camera kept", 100.0 * POSE_MARGIN)
            }
        );
        PoseCheck { held_out: Some(held_out), chosen, reason }
    }

    /// The test could not be made (`why`): the camera is kept.
    fn failed(why: String) -> PoseCheck {
        PoseCheck {
            held_out: None,
            chosen: false,
            reason: format!("the held-out test could not align the photo ({why}): the scene's camera kept"),
        }
    }
}

/// The pose search on `scene`'s camera (module docs); `scene.camera` is corrected where the
/// photo determines it. With `check` (`--calibrate auto`), the first round's view is tested
/// first (`PoseCheck`), and the search goes on only where the test takes the pose: None and
/// the check where it does not. `bounce`: the bounce maps the rounds' `POSE_BOUNCES` take
/// (None: a model without bounce light).
#[allow(clippy::too_many_arguments)]
pub(super) fn search(
    core: &Arc<VulkanCore>,
    scene: &mut Scene,
    config: &RenderConfig,
    lights: u32,
    footprint: u32,
    bounce: Option<BounceConfig>,
    photo: &Photo,
    opts: &EstimateOptions,
    check: bool,
    progress: &mut dyn FnMut(&str),
) -> Result<(Option<PoseSearchResult>, Option<PoseCheck>)> {
    let start = scene.camera;
    let radiance = photo.estimate_radiance();
    // The alignment's photo: clipped pixels (a blown sky, a crushed code) as NaN, which no tap
    // takes; the estimate's own rows leave them out by the clip level.
    let aligned: Vec<[f32; 3]> =
        photo.radiance.iter().zip(&photo.clipped).map(|(r, &c)| if c { [f32::NAN; 3] } else { *r }).collect();
    let opts = EstimateOptions { clip_level: photo.clip_level, ..opts.clone() };
    // A round's view (64 lights, a camera on the way) is never asked for again: keeping it in
    // the twin-bake cache only cost its write (0.2-0.6 s a round at 320 x 240).
    let uncached = RenderConfig { bakes: None, ..config.clone() };
    let mut last: Option<PoseFit> = None;
    let mut tested_check = None;
    let mut failed = None;
    let mut rounds = 0;
    // The first pass's end where the search is made again (below: with the bounce in every
    // round), kept should the second pass fail.
    let mut first_pass = None;
    let mut round = 0;
    while round < ROUNDS {
        let again = first_pass.is_some();
        let pass = if again { ", again with the bounce light" } else { "" };
        progress(&format!("the camera's pose: round {} of at most {ROUNDS}{pass}", round + 1));
        // No bounce light in the first pass's first round (module docs).
        let bounce = bounce.filter(|_| again || round > 0).map(|b| BounceConfig { bounces: POSE_BOUNCES, ..b });
        let (mut view, orders) = digital_view(core, scene, &uncached, lights.min(POSE_LIGHTS), footprint, bounce)?;
        view.radiance.clone_from(&radiance);
        // The bounce's columns only where the held-out residual prefers them (`fit_bounces`'
        // auto): sunsky's own renders, and direct-only photos, have none.
        let plain = view.estimate_input();
        let mode = if again { Bounces::Fixed(POSE_BOUNCES) } else { Bounces::Auto };
        let (light, input, chose) = match fit_bounces(&plain, &orders, mode, &opts) {
            Ok(f) => (f.estimate, with_bounces(&plain, &orders, f.bounces), f.bounces),
            Err(e) => {
                failed = Some(format!("the light at the scene's camera could not be fitted ({e})"));
                break;
            }
        };
        let rows = match pose_rows(&input, &opts) {
            Ok(r) => r,
            Err(e) => {
                failed = Some(format!("the digital view has no rows to align ({e})"));
                break;
            }
        };
        let pose_view = PoseView {
            width: view.width,
            height: view.height,
            fov_y_deg: scene.camera.fov_y_deg as f64,
            depth: &view.depth,
        };
        let la = light.la().map(|v| v.unwrap_or(0.0));
        let ld = light.ld().map(|v| v.unwrap_or(0.0));
        let fit = match timed(config.timings.as_ref(), "align", || {
            align(&pose_view, &rows, &aligned, la, ld, &PoseSettings::default())
        }) {
            Ok(f) => f,
            Err(e) => {
                failed = Some(e.to_string());
                break;
            }
        };
        if check && round == 0 && !again {
            progress("does the photo need the camera's pose corrected (held-out tiles)?");
            let test = || held_out(&pose_view, &rows, &aligned, &fit, la, ld, &PoseSettings::default());
            let tested = match timed(config.timings.as_ref(), "check", test) {
                Ok(h) => PoseCheck::new(h),
                Err(e) => return Ok((None, Some(PoseCheck::failed(e.to_string())))),
            };
            if !tested.chosen {
                return Ok((None, Some(tested)));
            }
            tested_check = Some(tested);
        }
        rounds += 1;
        scene.camera = corrected(&scene.camera, &fit);
        let done = fit.angle_deg() < DONE_DEG && fit.distance() < DONE_DISTANCE * fit_scale(&start);
        last = Some(fit);
        round += 1;
        if done || round == ROUNDS {
            // The other calibrations' rule (`fit::next_bounces`): where the aligned camera's
            // round chose the bounce the first round lacked, the search is made again from the
            // start with it. The path through the valley where a turn and a move of the camera
            // look alike decides where the search ends: fence's ended 0.11 degrees off instead
            // of 0.21 (docs/pose.md).
            if !again && chose > 0 {
                first_pass = Some((scene.camera, last.clone()));
                scene.camera = start;
                round = 0;
                continue;
            }
            break;
        }
    }
    // A second pass that failed leaves the first pass's camera and fit standing.
    if let (Some(_), Some((camera, fit))) = (&failed, first_pass.take()) {
        (scene.camera, last, failed) = (camera, fit, None);
    }
    if check && tested_check.is_none() {
        // The test's own round failed: no pose to take, and nothing the photo was asked for.
        scene.camera = start;
        let why = failed.unwrap_or_else(|| "no round ran".to_string());
        return Ok((None, Some(PoseCheck::failed(why))));
    }
    // A confirming round that fails leaves the first round's camera and uncertainty standing.
    if last.is_some() {
        failed = None;
    }
    let sigma = last.as_ref().map_or((f64::INFINITY, f64::INFINITY), |f| (f.angle_sigma_deg(), f.distance_sigma()));
    // `!(x <= y)`: a NaN standard error fails too.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    let loose = !(sigma.0 <= MAX_ANGLE_SIGMA_DEG);
    let reason = failed.or_else(|| {
        loose.then(|| {
            format!(
                "the photo does not determine the camera's pose (the rotation's standard error is {:.2} degrees, above {MAX_ANGLE_SIGMA_DEG})",
                sigma.0
            )
        })
    });
    let determined = reason.is_none();
    if !determined {
        scene.camera = start;
    }
    let (w, t) = difference(&start, &scene.camera);
    let c = &scene.camera;
    let found = PoseSearchResult {
        determined,
        rotation_deg: w.map(f64::to_degrees),
        angle_deg: (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt().to_degrees(),
        translation: t.to_array(),
        distance: t.length(),
        angle_sigma_deg: sigma.0,
        distance_sigma: sigma.1,
        position: c.position.to_array(),
        look_at: c.look_at.to_array(),
        up: c.up.to_array(),
        rounds,
        pixels: last.as_ref().map_or(0, |f| f.pixels),
        iterations: last.as_ref().map_or(0, |f| f.iterations),
        reason,
    };
    Ok((Some(found), tested_check))
}

/// How far camera `b` is from `a`: the angle between their orientations (degrees) and the
/// distance between their positions.
pub fn camera_error(a: &Camera, b: &Camera) -> (f64, f64) {
    let (w, t) = difference(a, b);
    ((w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt().to_degrees(), t.length())
}

impl PoseSearchResult {
    /// The camera the estimate used.
    pub fn camera(&self, fov_y_deg: f32) -> Camera {
        Camera { position: self.position.into(), look_at: self.look_at.into(), up: self.up.into(), fov_y_deg }
    }
}

/// The scene's scale for the stopping rule: the camera's distance to what it looks at.
fn fit_scale(c: &Camera) -> f64 {
    ((c.look_at - c.position).length() as f64).max(1.0)
}

/// `camera` moved so that a pose search from it to `camera` reports `rotation_deg` and the
/// move `translation` (world): its correction's R is rotation(`rotation_deg`), mapping this
/// camera's frame to the new one's (the camera's axes themselves turn by R's inverse), and its
/// centre moves by `translation`. How a test or the table makes a twin whose camera is off by
/// a known pose.
pub fn perturbed(camera: &Camera, rotation_deg: [f64; 3], translation: Vec3) -> Camera {
    let r = rotation_matrix(rotation_deg.map(f64::to_radians));
    // t = -R M^T move: the centre -R^T t in this frame is M^T move, the move in the world.
    let local = frame(camera).transpose() * translation.as_dvec3();
    moved_by(camera, r, -(r * local))
}
