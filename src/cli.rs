//! The `sunsky` command line. Every error names its input and exits non-zero; nothing panics on
//! bad input.

use crate::passes::shadow::ShadowPath;
use crate::renderer::{FrameParams, RenderConfig, Renderer};
use crate::scene::{load_scene, sun_direction_from_angles, MAX_LIGHTS};
use crate::vk::{CoreOptions, VulkanCore};
use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand};
use glam::Vec3;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Parser, Debug)]
#[command(
    name = "sunsky",
    version,
    about = "Estimate outdoor light (sky La, sun Ld) for inserting virtual objects; headless Vulkan"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Render the digital view and the camera view of a scene into a capture folder.
    Render(RenderArgs),
    /// Estimate sky light La and sun light Ld (per RGB channel) from a capture folder.
    Estimate(EstimateArgs),
    /// The whole job: render the views, estimate the light, insert an object, composite its
    /// shadow, render the truth with the object present, and score the composite.
    Insert(InsertArgs),
    /// Regenerate the procedural scene assets (OBJ, MTL, PNG) into a folder.
    Assets {
        /// Output folder.
        #[arg(long, default_value = "scenes/assets")]
        out: PathBuf,
    },
    /// List the Vulkan devices sunsky can use and the one it would pick.
    Devices(DeviceArgs),
    /// The real-time loop: animate a protocol (the day cycle), capture the digital and camera
    /// views every K frames without stalling, estimate off the render thread, and shade the
    /// inserted object with the newest estimate.
    Run(RunArgs),
    /// The thesis's evaluation protocols on its scenes, against the truth and the thesis's
    /// estimates: report.md, report.html, results.json and charts in --out.
    Eval(EvalArgs),
    /// Hemisphere light-count study: speed against accuracy per (N, shadow resolution), charts,
    /// and the smallest configuration a scene needs (`--auto`). `sunsky study merge` combines shards.
    Study(StudyArgs),
    /// Where the estimate breaks: degrade a rendered capture (noise, LDR, white balance, sun and
    /// pose errors, albedo, shadow maps, missing objects, overcast, grazing sun) magnitude by
    /// magnitude, estimate with the plain and the robust solver, chart the errors, mark the
    /// breakdown points, check the reported confidence; and the temporal filter on the loop.
    Stability(StabilityArgs),
    /// The loop's budgets in one process: capture on vs off, 256 lights vs 1, allocations after
    /// warm-up, memory growth over 2000 frames, render-thread waits. Exits non-zero on a miss.
    Bench(BenchArgs),
}

#[derive(Args, Debug)]
pub struct RunArgs {
    /// Scene file (TOML). Default: scenes/wall_holes.toml.
    pub scene: Option<PathBuf>,
    /// Frames to render (after a short warm-up).
    #[arg(long, default_value_t = 400)]
    pub frames: u64,
    /// Capture (and estimate) every K-th frame; 0: never.
    #[arg(long, value_name = "K", default_value_t = 1)]
    pub capture_every: u64,
    /// Hemisphere lights of the digital view (the estimate's model and the object's shading).
    #[arg(long, value_name = "N", default_value_t = 64)]
    pub lights: u32,
    /// Hemisphere lights of the camera view.
    #[arg(long, value_name = "M", default_value_t = 64)]
    pub ref_lights: u32,
    /// Light over time: `day-cycle` (the thesis's: 400 frames sunrise to sunset, then again).
    #[arg(long, default_value = "day-cycle")]
    pub protocol: String,
    /// Frames of one day cycle.
    #[arg(long, value_name = "F", default_value_t = 400)]
    pub cycle_frames: u32,
    /// Image width in pixels.
    #[arg(long, default_value_t = 640)]
    pub width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 480)]
    pub height: u32,
    /// Shadow-map resolution (sun maps and the cached hemisphere maps).
    #[arg(long, value_name = "R", default_value_t = 512)]
    pub shadow_res: u32,
    /// Pixels the worker's estimate reads, about: every k-th row, k = frame pixels / N (0: every
    /// pixel). Two unknowns per channel need far fewer than a frame's pixels, and on a CPU device
    /// each one read is taken from the rasterizer.
    #[arg(long, value_name = "N", default_value_t = 65536)]
    pub estimate_pixels: usize,
    /// Staging slots for captures (1..=16).
    #[arg(long, default_value_t = 3)]
    pub slots: u32,
    /// Write composited frames as PNG into this folder.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// With --out: write every W-th frame.
    #[arg(long, value_name = "W", default_value_t = 10)]
    pub write_every: u64,
    /// Print one JSON object on stdout at the end.
    #[arg(long)]
    pub json: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    #[command(flatten)]
    pub device: DeviceArgs,
}

#[derive(Args, Debug)]
pub struct EvalArgs {
    /// Output folder (created): report.md, report.html, results.json, charts/, per-setting images.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Hemisphere lights of the digital view; one evaluation per value (comma-separated or repeated).
    #[arg(long, value_name = "N", value_delimiter = ',', default_values_t = [9u32, 256])]
    pub lights: Vec<u32>,
    /// Hemisphere lights of the camera view and the truth (reference fidelity; above every N, so
    /// the estimate meets honest discretisation error; equal to N is matched fidelity).
    #[arg(long, value_name = "M", default_value_t = 1024)]
    pub ref_lights: u32,
    /// Only these protocols (comma-separated or repeated; default: all four).
    #[arg(long, value_name = "NAME", value_delimiter = ',')]
    pub protocol: Vec<crate::eval::Protocol>,
    /// Only these scenes (wall_holes, statue, wall_roof, bricks; default: each protocol's).
    #[arg(long, value_name = "NAME", value_delimiter = ',')]
    pub scene: Vec<String>,
    /// Image width in pixels.
    #[arg(long, default_value_t = 320)]
    pub width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 240)]
    pub height: u32,
    /// Shadow-map resolution (both views).
    #[arg(long, value_name = "R", default_value_t = 512)]
    pub shadow_res: u32,
    /// Frames of the day cycle (the thesis: 400).
    #[arg(long, value_name = "F", default_value_t = 400)]
    pub day_frames: u32,
    /// Folder holding the scene files.
    #[arg(long, value_name = "DIR")]
    pub scenes: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    #[command(flatten)]
    pub device: DeviceArgs,
}

#[derive(Args, Debug)]
#[command(args_conflicts_with_subcommands = true)]
pub struct StudyArgs {
    #[command(subcommand)]
    pub merge: Option<StudyCommand>,
    /// Scene files (TOML). Default: the four thesis scenes in scenes/.
    pub scenes: Vec<PathBuf>,
    /// Output folder: study.json, study.csv, report.md, charts/.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Hemisphere lights N to sweep (comma-separated).
    #[arg(long, value_name = "N,...", value_delimiter = ',', default_values_t = [1u32, 2, 4, 9, 16, 32, 64, 128, 256, 512])]
    pub lights: Vec<u32>,
    /// Shadow-map resolutions R to sweep (comma-separated).
    #[arg(long, value_name = "R,...", value_delimiter = ',', default_values_t = [256u32, 512, 1024])]
    pub shadow_res: Vec<u32>,
    /// Timing repeats per configuration (median, min, max).
    #[arg(long, value_name = "K", default_value_t = 3)]
    pub repeats: u32,
    /// Camera view and truth: M lights.
    #[arg(long, value_name = "M", default_value_t = 1024)]
    pub ref_lights: u32,
    /// Camera view, truth and c_hi shadow-map resolution.
    #[arg(long, value_name = "R", default_value_t = 1024)]
    pub ref_shadow_res: u32,
    /// Lights of the high-fidelity sky visibility c_hi (the reference of the c RMSE).
    #[arg(long, value_name = "L", default_value_t = 2048)]
    pub c_ref_lights: u32,
    /// Image width in pixels.
    #[arg(long, default_value_t = 320)]
    pub width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 240)]
    pub height: u32,
    /// Print the self-consistent pick per scene (made without the truth).
    #[arg(long)]
    pub auto: bool,
    /// Tolerance of the auto pick and the knee (fraction: 0.02 = 2%).
    #[arg(long, value_name = "T", default_value_t = 0.02, allow_negative_numbers = true)]
    pub tolerance: f64,
    /// Run only every n-th configuration from i (e.g. 0/4); combine with `sunsky study merge`.
    #[arg(long, value_name = "i/n")]
    pub shard: Option<String>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    #[command(flatten)]
    pub device: DeviceArgs,
}

#[derive(Args, Debug)]
pub struct StabilityArgs {
    /// Scene file (TOML). Default: scenes/wall_holes.toml.
    pub scene: Option<PathBuf>,
    /// Output folder: report.md, points.csv, degradation-*.svg/png, temporal-*.svg/png.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Degradations to sweep (repeatable). Default: all.
    #[arg(long = "degradation", value_name = "NAME")]
    pub degradations: Vec<crate::stability::Degradation>,
    /// Hemisphere lights of the digital view (the estimate's model).
    #[arg(long, value_name = "N", default_value_t = 64)]
    pub lights: u32,
    /// Hemisphere lights of the camera view (the truth's fidelity).
    #[arg(long, value_name = "M", default_value_t = 256)]
    pub ref_lights: u32,
    /// Image width in pixels.
    #[arg(long, default_value_t = 160)]
    pub width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 120)]
    pub height: u32,
    /// Shadow-map resolution of both views (the shadow-resolution sweep changes the digital view's).
    #[arg(long, value_name = "R", default_value_t = 512)]
    pub shadow_res: u32,
    /// Frames of the temporal study's day cycle (its loop runs the thesis's 9 lights); 0: no temporal study.
    #[arg(long, value_name = "F", default_value_t = 120)]
    pub cycle_frames: u32,
    /// Frames per sun-colour setting in the temporal study's step run.
    #[arg(long, value_name = "F", default_value_t = 20)]
    pub step_frames: u32,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    #[command(flatten)]
    pub device: DeviceArgs,
}

#[derive(Subcommand, Debug)]
pub enum StudyCommand {
    /// Combine shard folders (each with study.json) into one study.
    Merge {
        /// Shard folders.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Output folder for the combined study.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
    },
}

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Scene file (TOML). Default: scenes/wall_holes.toml.
    pub scene: Option<PathBuf>,
    /// Image width in pixels.
    #[arg(long, default_value_t = 640)]
    pub width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 480)]
    pub height: u32,
    /// Hemisphere lights of the many-lights loop (compared against 1).
    #[arg(long, value_name = "N", default_value_t = 256)]
    pub lights: u32,
    /// Frames per segment: a run is two segments, capture on then off (or off then on,
    /// alternating from run to run).
    #[arg(long, default_value_t = 25)]
    pub segment: u64,
    /// Frames at the start of each segment that are not measured (the other setting's frames in
    /// flight and last estimate finish in them).
    #[arg(long, default_value_t = 8)]
    pub settle: u64,
    /// Runs per loop and round.
    #[arg(long, default_value_t = 3)]
    pub pairs: u64,
    /// Rounds. The two loops take turns, each pair of turns over the same frames of the day
    /// cycle. Ratios are medians: capture on/off within a run, N/1 lights over a pair of turns.
    #[arg(long, default_value_t = 20)]
    pub rounds: u32,
    /// Print the report as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub device: DeviceArgs,
}

#[derive(Args, Debug, Clone)]
pub struct DeviceArgs {
    /// Pick the Vulkan device whose name contains this (case-insensitive); env SUNSKY_DEVICE.
    #[arg(long, value_name = "NAME")]
    pub device: Option<String>,
    /// Enable VK_LAYER_KHRONOS_validation and report its message counts; env SUNSKY_VALIDATION=1.
    #[arg(long)]
    pub validation: bool,
}

#[derive(Args, Debug)]
pub struct EstimateArgs {
    /// A sunsky-capture/1 folder, or a folder in the thesis's layout (albedoTex.png, radianceTex.png,
    /// NormalTex.png, ShadowTex.png, AmbientOcclsionTex.png; needs --sun-dir).
    pub dir: PathBuf,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Robust fit (IRLS: Huber, then Tukey's biweight), resisting pixels the model does not explain [default].
    #[arg(long, conflicts_with = "plain")]
    pub robust: bool,
    /// Plain least squares.
    #[arg(long)]
    pub plain: bool,
    /// Sun direction x,y,z towards the sun (required for the thesis layout; overrides capture.json).
    #[arg(long, value_name = "X,Y,Z", allow_negative_numbers = true)]
    pub sun_dir: Option<String>,
    /// Use this camera image as the radiance (EXR linear, or PNG decoded as sRGB unless --linear).
    #[arg(long, value_name = "FILE")]
    pub radiance: Option<PathBuf>,
    /// Exposure of the camera image: radiance = image value / exposure.
    #[arg(long, default_value_t = 1.0)]
    pub exposure: f32,
    /// PNG colour data is linear (no sRGB decoding).
    #[arg(long, conflicts_with = "srgb")]
    pub linear: bool,
    /// Thesis layout: decode its PNG colours as sRGB (default: value/255, as the thesis read them).
    #[arg(long)]
    pub srgb: bool,
    /// Albedo below this (per channel) makes a pixel unusable.
    #[arg(long, default_value_t = 0.02)]
    pub albedo_floor: f32,
    /// Drop pixels at sun-shadow boundaries (where shadow maps and the camera disagree most).
    #[arg(long)]
    pub drop_shadow_edges: bool,
    /// Worker threads (0: all cores).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
}

#[derive(Args, Debug)]
pub struct InsertArgs {
    /// Scene file (TOML). Default: scenes/wall_holes.toml.
    pub scene: Option<PathBuf>,
    /// Output folder: composite.png, truth.png, compare.png, before.png, metrics.json.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// The object: `sphere`, or an OBJ file (scaled to --radius, centred at --at).
    #[arg(long, default_value = "sphere")]
    pub object: String,
    /// Object centre x,y,z (default: the scene's [object] spot).
    #[arg(long, value_name = "X,Y,Z", allow_negative_numbers = true)]
    pub at: Option<String>,
    /// Object radius (default: the scene's [object] radius, else 0.3).
    #[arg(long, value_name = "R", allow_negative_numbers = true)]
    pub radius: Option<f32>,
    /// Object albedo R,G,B (linear).
    #[arg(long, value_name = "R,G,B", default_value = "0.8,0.8,0.8")]
    pub albedo: String,
    /// Hemisphere lights of the digital view (used by the estimate and the object's shading).
    #[arg(long, value_name = "N", default_value_t = 256)]
    pub lights: u32,
    /// Shadow-map resolution of the digital view (sun maps; the cached hemisphere maps of the
    /// insertion use at most 512).
    #[arg(long, value_name = "R", default_value_t = 1024)]
    pub shadow_res: u32,
    /// Hemisphere lights of the camera view and the truth (reference fidelity).
    #[arg(long, value_name = "M", default_value_t = 1024)]
    pub ref_lights: u32,
    /// Shadow-map resolution of the camera view and the truth.
    #[arg(long, value_name = "R2", default_value_t = 1024)]
    pub ref_shadow_res: u32,
    /// Image width in pixels.
    #[arg(long, default_value_t = 640)]
    pub width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 480)]
    pub height: u32,
    /// Plain least squares for the estimate (default: robust).
    #[arg(long)]
    pub plain: bool,
    /// Print metrics.json on stdout instead of the summary.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub device: DeviceArgs,
}

#[derive(Args, Debug)]
pub struct RenderArgs {
    /// Scene file (TOML). Default: scenes/wall_holes.toml.
    pub scene: Option<PathBuf>,
    /// Output capture folder (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Image width in pixels.
    #[arg(long, default_value_t = 640)]
    pub width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 480)]
    pub height: u32,
    /// Hemisphere lights of the digital view (default: the scene's `sky.lights`).
    #[arg(long, value_name = "N")]
    pub lights: Option<u32>,
    /// Shadow-map resolution of the digital view.
    #[arg(long, value_name = "R", default_value_t = 512)]
    pub shadow_res: u32,
    /// Hemisphere lights of the camera view (reference fidelity).
    #[arg(long, value_name = "M", default_value_t = 1024)]
    pub ref_lights: u32,
    /// Shadow-map resolution of the camera view (reference fidelity).
    #[arg(long, value_name = "R2", default_value_t = 1024)]
    pub ref_shadow_res: u32,
    /// Sun elevation above the horizon, degrees (overrides the scene).
    #[arg(long, value_name = "DEG", allow_negative_numbers = true)]
    pub sun_elevation: Option<f32>,
    /// Sun azimuth, degrees from +Z towards +X (overrides the scene; default 0 with --sun-elevation).
    #[arg(long, value_name = "DEG", allow_negative_numbers = true)]
    pub sun_azimuth: Option<f32>,
    /// Sun direction as x,y,z (towards the sun; overrides the scene).
    #[arg(long, value_name = "X,Y,Z", allow_negative_numbers = true, conflicts_with_all = ["sun_elevation", "sun_azimuth"])]
    pub sun_dir: Option<String>,
    /// Sky irradiance La as R,G,B (linear; overrides the scene).
    #[arg(long, value_name = "R,G,B")]
    pub la: Option<String>,
    /// Sun irradiance Ld as R,G,B (linear; overrides the scene).
    #[arg(long, value_name = "R,G,B")]
    pub ld: Option<String>,
    /// Hemisphere lights per batch (layers of the shadow-map array).
    #[arg(long, value_name = "L", default_value_t = 32)]
    pub batch: u32,
    /// Shadow-map path for the hemisphere lights: layered (gl_Layer) or per-layer.
    #[arg(long, value_name = "PATH", default_value = "layered")]
    pub shadow_path: ShadowPath,
    /// Print a JSON summary on stdout instead of the human one.
    #[arg(long)]
    pub json: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    #[command(flatten)]
    pub device: DeviceArgs,
}

/// Parses "a,b,c" into three finite floats; `what` names the flag in errors.
pub fn parse_triple(s: &str, what: &str) -> Result<[f32; 3]> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        bail!("{what} '{s}': expected three comma-separated numbers");
    }
    let mut v = [0f32; 3];
    for (i, p) in parts.iter().enumerate() {
        v[i] = p.parse::<f32>().with_context(|| format!("{what} '{s}': '{p}' is not a number"))?;
        if !v[i].is_finite() {
            bail!("{what} '{s}': '{p}' is not finite");
        }
    }
    Ok(v)
}

/// A progress bar of `len` steps in `template` (hidden when `hidden`: --quiet, --json).
fn progress_bar(hidden: bool, len: u64, template: &str) -> indicatif::ProgressBar {
    if hidden {
        return indicatif::ProgressBar::hidden();
    }
    let b = indicatif::ProgressBar::new(len);
    b.set_style(indicatif::ProgressStyle::with_template(template).expect("static template").progress_chars("=> "));
    b
}

fn core_options(a: &DeviceArgs) -> CoreOptions {
    let env = CoreOptions::from_env();
    CoreOptions { validation: a.validation || env.validation, device: a.device.clone().or(env.device) }
}

/// The default scene: `scenes/wall_holes.toml` in the working directory, else in the source tree.
pub fn default_scene() -> PathBuf {
    let local = Path::new("scenes/wall_holes.toml");
    if local.exists() {
        return local.into();
    }
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/wall_holes.toml")
}

pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Render(a) => render(a),
        Command::Estimate(a) => estimate(a),
        Command::Insert(a) => insert(a),
        Command::Assets { out } => {
            let files = crate::scene::procedural::write_assets(&out)
                .with_context(|| format!("writing assets to {}", out.display()))?;
            for f in files {
                println!("{}", out.join(f).display());
            }
            Ok(())
        }
        Command::Run(a) => run_loop(a),
        Command::Bench(a) => bench(a),
        Command::Eval(a) => eval(a),
        Command::Study(a) => study(a),
        Command::Stability(a) => stability(a),
        Command::Devices(a) => {
            let core = VulkanCore::new(&core_options(&a))?;
            println!(
                "{} ({:?}, Vulkan {}.{})",
                core.device_name,
                core.device_type,
                ash::vk::api_version_major(core.api_version),
                ash::vk::api_version_minor(core.api_version)
            );
            Ok(())
        }
    }
}

fn render(a: RenderArgs) -> Result<()> {
    let scene_path = a.scene.clone().unwrap_or_else(default_scene);
    let mut scene = load_scene(&scene_path)?;
    if let Some(n) = a.lights {
        if !(1..=MAX_LIGHTS).contains(&n) {
            bail!("--lights {n}: must be within 1..={MAX_LIGHTS}");
        }
        scene.lights = n;
    }
    if !(1..=MAX_LIGHTS).contains(&a.ref_lights) {
        bail!("--ref-lights {}: must be within 1..={MAX_LIGHTS}", a.ref_lights);
    }
    if let Some(s) = &a.sun_dir {
        let v = Vec3::from(parse_triple(s, "--sun-dir")?);
        if v.length() < 1e-6 {
            bail!("--sun-dir '{s}': must be non-zero");
        }
        scene.sun_direction = v.normalize();
    } else if a.sun_elevation.is_some() || a.sun_azimuth.is_some() {
        let el = a.sun_elevation.unwrap_or_else(|| scene.sun_direction.y.clamp(-1.0, 1.0).asin().to_degrees());
        let az = a.sun_azimuth.unwrap_or(0.0);
        if !el.is_finite() || !(-90.0..=90.0).contains(&el) {
            bail!("--sun-elevation {el}: must be within [-90, 90] degrees");
        }
        if !az.is_finite() {
            bail!("--sun-azimuth {az}: must be finite");
        }
        scene.sun_direction = sun_direction_from_angles(el, az);
    }
    for (flag, val, slot) in [("--la", &a.la, &mut scene.la), ("--ld", &a.ld, &mut scene.ld)] {
        if let Some(s) = val {
            let v = parse_triple(s, flag)?;
            if v.iter().any(|&x| x < 0.0) {
                bail!("{flag} '{s}': irradiance must be >= 0");
            }
            *slot = v;
        }
    }
    let config = RenderConfig {
        width: a.width,
        height: a.height,
        shadow_res: a.shadow_res,
        ref_shadow_res: a.ref_shadow_res,
        batch_layers: a.batch,
        ..Default::default()
    };
    let t0 = Instant::now();
    let core = VulkanCore::new(&core_options(&a.device))?;
    let mut params = FrameParams::from_scene(&scene, a.ref_lights);
    params.path = a.shadow_path;
    let scene_name = scene.name.clone();
    let mut renderer =
        Renderer::new(core.clone(), scene, config).with_context(|| format!("setting up {}", scene_path.display()))?;
    let t_setup = t0.elapsed();
    let bar =
        progress_bar(a.quiet || a.json, 1, "{spinner} rendering {msg} [{bar:30}] {pos}/{len} submissions ({elapsed})");
    bar.set_message(scene_name.clone());
    let t1 = Instant::now();
    let stats = renderer.render_frame(&params, &mut |done, total| {
        bar.set_length(total);
        bar.set_position(done);
    })?;
    bar.finish_and_clear();
    let t_render = t1.elapsed();
    let capture = renderer.read_capture(&params);
    let files = capture.write_folder(&a.out)?;
    let v = core.validation();
    if a.json {
        let summary = serde_json::json!({
            "scene": scene_name,
            "device": core.device_name,
            "out": a.out,
            "files": files,
            "stats": stats,
            "pool_bytes": renderer.pool_stats().bytes,
            "setup_ms": t_setup.as_secs_f64() * 1e3,
            "render_ms": t_render.as_secs_f64() * 1e3,
            "validation": {"enabled": core.validation_enabled, "errors": v.errors(), "warnings": v.warnings()},
        });
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        println!("scene     {} ({} triangles) on {}", scene_name, renderer.scene().triangle_count(), core.device_name);
        println!(
            "digital   {} lights at {}^2, camera view {} lights at {}^2, {} path, {}x{} px",
            params.lights,
            a.shadow_res,
            params.ref_lights,
            a.ref_shadow_res,
            match a.shadow_path {
                ShadowPath::Layered => "layered",
                ShadowPath::PerLayer => "per-layer",
            },
            a.width,
            a.height
        );
        println!(
            "time      setup {:.0} ms, render {:.0} ms ({} submissions, {} hemisphere draws); pool {:.1} MiB",
            t_setup.as_secs_f64() * 1e3,
            t_render.as_secs_f64() * 1e3,
            stats.submissions,
            stats.hemisphere_draws + stats.ref_hemisphere_draws,
            renderer.pool_stats().bytes as f64 / (1 << 20) as f64
        );
        if core.validation_enabled {
            println!("validation {} errors, {} warnings", v.errors(), v.warnings());
        }
        println!("wrote     {}", a.out.display());
        for f in &files {
            println!("          {}", f.strip_prefix(&a.out).unwrap_or(f).display());
        }
    }
    if v.errors() > 0 {
        bail!("Vulkan validation reported {} errors", v.errors());
    }
    Ok(())
}

fn estimate(a: EstimateArgs) -> Result<()> {
    use crate::estimator::{estimate, EstimateOptions, Method};
    let sun_dir = match &a.sun_dir {
        Some(s) => {
            let v = parse_triple(s, "--sun-dir")?;
            if Vec3::from(v).length() < 1e-6 {
                bail!("--sun-dir '{s}': must be non-zero");
            }
            Some(v)
        }
        None => None,
    };
    if !(a.exposure.is_finite() && a.exposure > 0.0) {
        bail!("--exposure {}: must be finite and > 0", a.exposure);
    }
    if !(a.albedo_floor.is_finite() && (0.0..1.0).contains(&a.albedo_floor)) {
        bail!("--albedo-floor {}: must be in [0, 1)", a.albedo_floor);
    }
    let io = crate::estimate_io::InputOptions {
        sun_dir,
        radiance: a.radiance.clone(),
        exposure: a.exposure,
        linear: a.linear,
        srgb: a.srgb,
    };
    let loaded = crate::estimate_io::load(&a.dir, &io)?;
    let c = &loaded.capture;
    let opts = EstimateOptions {
        method: if a.plain { Method::Plain } else { Method::Robust },
        albedo_floor: a.albedo_floor,
        clip_level: loaded.clip_level,
        drop_shadow_edges: a.drop_shadow_edges,
        threads: a.threads,
        ..Default::default()
    };
    let input = c.estimate_input();
    let t0 = Instant::now();
    let est = estimate(&input, &opts).with_context(|| format!("estimating from {}", a.dir.display()))?;
    let ms = t0.elapsed().as_secs_f64() * 1e3;
    let truth = c.meta.truth.clone();
    let rel = |e: [Option<f64>; 3], t: [f32; 3]| -> [Option<f64>; 3] {
        std::array::from_fn(|k| e[k].map(|x| (x - t[k] as f64).abs() / (t[k] as f64).abs().max(1e-9)))
    };
    if a.json {
        let ch = &est.channels;
        let pick = |f: fn(&crate::estimator::ChannelEstimate) -> Option<f64>| [f(&ch[0]), f(&ch[1]), f(&ch[2])];
        let mut j = serde_json::json!({
            "La": est.la(),
            "Ld": est.ld(),
            "La_stderr": pick(|c| c.la_stderr),
            "Ld_stderr": pick(|c| c.ld_stderr),
            "residual_rms": pick(|c| c.residual_rms),
            "pixels": est.pixels,
            // Condition numbers of A as fitted and with unit-norm columns (the collinearity test);
            // null where infinite (a one-parameter fit).
            "condition": pick(|c| c.condition.filter(|x| x.is_finite())),
            "condition_scaled": pick(|c| c.condition_scaled.filter(|x| x.is_finite())),
            "iterations": [ch[0].iterations, ch[1].iterations, ch[2].iterations],
            "status": est.status(),
            "reason": est.reason,
            "fit": [ch[0].fit, ch[1].fit, ch[2].fit],
            "method": est.method,
            "layout": loaded.layout,
            "solve_ms": ms,
            // The estimate as AR engines take light (terms not estimated as 0): see engine_light.
            "engine": crate::engine_light::EngineLight::new(
                est.la().map(|v| v.unwrap_or(0.0) as f32),
                est.ld().map(|v| v.unwrap_or(0.0) as f32),
                Vec3::from(c.meta.sun_direction),
                c.meta.up.map_or(Vec3::Y, Vec3::from),
            ),
        });
        if let Some(t) = &truth {
            j["truth"] = serde_json::json!({"La": t.la, "Ld": t.ld});
            j["relative_error"] = serde_json::json!({"La": rel(est.la(), t.la), "Ld": rel(est.ld(), t.ld)});
        }
        println!("{}", serde_json::to_string_pretty(&j)?);
    } else {
        println!("{} ({}x{}, {} layout), solved in {:.1} ms", a.dir.display(), c.width, c.height, loaded.layout, ms);
        println!("{est}");
        if let Some(t) = &truth {
            let f = |v: [Option<f64>; 3]| {
                v.map(|x| x.map_or("n/a".to_string(), |x| format!("{:.2}%", 100.0 * x))).join(" ")
            };
            println!("truth   La {:?}  Ld {:?}", t.la, t.ld);
            println!("rel.err La {}  Ld {}", f(rel(est.la(), t.la)), f(rel(est.ld(), t.ld)));
        }
    }
    Ok(())
}

fn insert(a: InsertArgs) -> Result<()> {
    use crate::insert::{run, InsertSettings, ObjectKind};
    let scene_path = a.scene.clone().unwrap_or_else(default_scene);
    let scene = load_scene(&scene_path)?;
    let spot = scene.object;
    let at = match &a.at {
        Some(s) => Vec3::from(parse_triple(s, "--at")?),
        None => spot.map(|o| o.position).unwrap_or(Vec3::new(0.0, 0.3, 0.0)),
    };
    let radius = a.radius.or(spot.map(|o| o.radius)).unwrap_or(0.3);
    if !(radius.is_finite() && radius > 0.0) {
        bail!("--radius {radius}: must be > 0");
    }
    let albedo = parse_triple(&a.albedo, "--albedo")?;
    if albedo.iter().any(|x| !(0.0..=1.0).contains(x)) {
        bail!("--albedo '{}': linear reflectance must be in [0, 1]", a.albedo);
    }
    check_lights("--lights", a.lights)?;
    check_lights("--ref-lights", a.ref_lights)?;
    let object = if a.object == "sphere" {
        ObjectKind::Sphere
    } else {
        let p = PathBuf::from(&a.object);
        if !p.exists() {
            bail!("--object {}: no such OBJ file (or say `sphere`)", p.display());
        }
        ObjectKind::Obj(p)
    };
    let settings = InsertSettings {
        config: RenderConfig {
            width: a.width,
            height: a.height,
            shadow_res: a.shadow_res,
            ref_shadow_res: a.ref_shadow_res,
            batch_layers: 32,
            ..Default::default()
        },
        lights: a.lights,
        ref_lights: a.ref_lights,
        object,
        at,
        radius,
        albedo,
        estimate: crate::estimator::EstimateOptions {
            method: if a.plain { crate::estimator::Method::Plain } else { crate::estimator::Method::Robust },
            ..Default::default()
        },
    };
    let core = VulkanCore::new(&core_options(&a.device))?;
    let t0 = Instant::now();
    let bar = if a.json { indicatif::ProgressBar::hidden() } else { indicatif::ProgressBar::new_spinner() };
    let res = run(&core, &scene, &settings, &mut |step| bar.set_message(step.to_string()))
        .with_context(|| format!("inserting into {}", scene_path.display()))?;
    bar.finish_and_clear();
    let files = res.write(&a.out)?;
    let m = &res.metrics;
    if a.json {
        println!("{}", serde_json::to_string_pretty(m)?);
    } else {
        // None: an exact match (error 0), or an empty region (pixel counts say which).
        let db = |x: Option<f64>| x.map_or("exact/empty".to_string(), |x| format!("{x:.1} dB"));
        println!("scene      {} on {}, {:.1} s", scene.name, core.device_name, t0.elapsed().as_secs_f64());
        println!("estimate   La {:.4?}  Ld {:.4?}", m.estimate.la, m.estimate.ld);
        if m.fits.iter().any(|&f| f != crate::estimator::Fit::Both) {
            println!("model      smaller model fitted ({:?}): {}", m.fits, m.fit_reason.clone().unwrap_or_default());
        }
        println!("truth      La {:.4?}  Ld {:.4?}", m.truth.la, m.truth.ld);
        println!(
            "PSNR       object {}, shadow {}, object+shadow {}, image {}  ({} object px, {} shadow px)",
            db(m.psnr_db.object),
            db(m.psnr_db.shadow),
            db(m.psnr_db.object_and_shadow),
            db(m.psnr_db.image),
            m.pixels.object,
            m.pixels.shadow
        );
        println!("           with the true light: object+shadow {}", db(m.psnr_db_true_light.object_and_shadow));
        println!(
            "           thesis model:        object+shadow {} (with 1/pi restored {}, with the cosine {})",
            db(m.psnr_db_thesis_model.object_and_shadow),
            db(m.psnr_db_thesis_with_inv_pi.object_and_shadow),
            db(m.psnr_db_thesis_with_cosine.object_and_shadow)
        );
        println!("wrote      {}", a.out.display());
        for f in &files {
            println!("           {}", f.strip_prefix(&a.out).unwrap_or(f).display());
        }
    }
    let v = core.validation();
    if v.errors() > 0 {
        bail!("Vulkan validation reported {} errors", v.errors());
    }
    Ok(())
}

fn check_lights(flag: &str, n: u32) -> Result<()> {
    if !(1..=MAX_LIGHTS).contains(&n) {
        bail!("{flag} {n}: must be within 1..={MAX_LIGHTS}");
    }
    Ok(())
}

fn run_loop(a: RunArgs) -> Result<()> {
    use crate::frame_loop::{FrameLoop, LoopSettings};
    use crate::protocol::DayCycle;
    if a.protocol != "day-cycle" {
        bail!("--protocol {}: unknown (known: day-cycle)", a.protocol);
    }
    if a.frames == 0 {
        bail!("--frames 0: must be at least 1");
    }
    if a.cycle_frames < 2 {
        bail!("--cycle-frames {}: must be at least 2", a.cycle_frames);
    }
    check_lights("--lights", a.lights)?;
    check_lights("--ref-lights", a.ref_lights)?;
    if a.out.is_some() && a.write_every == 0 {
        bail!("--write-every 0: must be at least 1");
    }
    let scene_path = a.scene.clone().unwrap_or_else(default_scene);
    let scene = load_scene(&scene_path)?;
    let object = crate::insert::sphere_at_spot(&scene)?;
    if let Some(out) = &a.out {
        std::fs::create_dir_all(out).with_context(|| format!("--out {}: cannot create", out.display()))?;
    }
    let defaults = LoopSettings::default();
    let settings = LoopSettings {
        config: RenderConfig {
            width: a.width,
            height: a.height,
            shadow_res: a.shadow_res,
            ref_shadow_res: a.shadow_res,
            ..defaults.config.clone()
        },
        lights: a.lights,
        ref_lights: a.ref_lights,
        cycle: DayCycle { frames: a.cycle_frames, ..Default::default() },
        slots: a.slots,
        estimate_pixels: a.estimate_pixels,
        ..defaults
    };
    let core = VulkanCore::new(&core_options(&a.device))?;
    let bar = progress_bar(
        a.json || a.quiet,
        a.frames,
        "{spinner} {msg} [{bar:30}] {pos}/{len} frames, {per_sec}, eta {eta}",
    );
    bar.set_message("setting up (static maps)");
    let mut lp = FrameLoop::new(core.clone(), scene, object, settings)
        .with_context(|| format!("setting up the loop on {}", scene_path.display()))?;
    bar.set_message("running");
    let out = a.out.as_deref().map(|d| (d, a.write_every));
    let report = lp.run(a.frames, a.capture_every, out, &mut |i| {
        if i % 8 == 0 {
            bar.set_position(i)
        }
    })?;
    bar.finish_and_clear();
    drop(lp);
    let v = core.validation();
    if a.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        let r = &report;
        let mib = |b: u64| b as f64 / (1024.0 * 1024.0);
        println!(
            "loop       {} frames {}x{} on {}, N={} M={}",
            r.frames, r.width, r.height, r.device, r.lights, r.ref_lights
        );
        println!(
            "speed      {:.1} FPS; frame ms p50 {:.2} p95 {:.2} p99 {:.2}",
            r.fps, r.frame_ms.p50, r.frame_ms.p95, r.frame_ms.p99
        );
        println!(
            "captures   {} done, {} skipped (slots busy), {} superseded; estimates {} ({} not identifiable)",
            r.captures_done, r.captures_skipped, r.captures_superseded, r.estimates_done, r.estimates_failed
        );
        println!(
            "latency    estimate in use is p50 {:.0}, max {:.0} frames old",
            r.estimate_latency_frames.p50, r.estimate_latency_frames.max
        );
        println!(
            "memory     RSS {:.1} -> {:.1} MiB, device {:.1} MiB, pool allocations after warm-up {}",
            mib(r.rss_start_bytes),
            mib(r.rss_end_bytes),
            mib(r.device_bytes),
            r.pool_allocations_after_warmup
        );
        println!(
            "waits      render thread {} on captures, {} on the GPU (frames in flight)",
            r.render_thread_waits, r.gpu_throttle_waits
        );
        if let Some(e) = &r.last_estimate {
            println!("estimate   frame {}: La {:.4?} Ld {:.4?}", e.frame, e.la, e.ld);
        }
        if let Some(d) = &a.out {
            println!("wrote      {} frames into {}", r.frames_written, d.display());
        }
    }
    if v.errors() > 0 {
        bail!("Vulkan validation reported {} errors", v.errors());
    }
    Ok(())
}

fn bench(a: BenchArgs) -> Result<()> {
    use crate::bench::{run, BenchSettings};
    check_lights("--lights", a.lights)?;
    let scene_path = a.scene.clone().unwrap_or_else(default_scene);
    let scene = load_scene(&scene_path)?;
    let object = crate::insert::sphere_at_spot(&scene)?;
    let s = BenchSettings {
        width: a.width,
        height: a.height,
        lights: a.lights,
        segment: a.segment,
        settle: a.settle,
        pairs: a.pairs,
        rounds: a.rounds,
    };
    let core = VulkanCore::new(&core_options(&a.device))?;
    let bar = if a.json { indicatif::ProgressBar::hidden() } else { indicatif::ProgressBar::new_spinner() };
    bar.set_style(indicatif::ProgressStyle::with_template("{spinner} {msg}").expect("static template"));
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    let t0 = Instant::now();
    let r = run(&core, &scene, &object, &s, &mut |done, total, what| {
        bar.set_message(if total > 0 { format!("{what}: {done}/{total} frames") } else { what.to_string() })
    })
    .with_context(|| format!("bench on {}", scene_path.display()))?;
    bar.finish_and_clear();
    let v = core.validation();
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        println!(
            "bench      {}x{} on {} ({} CPU threads), {} measured frames in {:.0} s",
            r.width,
            r.height,
            r.device,
            r.threads,
            r.measured_frames,
            t0.elapsed().as_secs_f64()
        );
        println!(
            "  segments of {} frames, the first {} not measured; FPS is the median over segments (10th-90th percentile)",
            r.segment, r.settle
        );
        for c in [&r.many_capture, &r.many_no_capture, &r.one_capture] {
            let q = |p| crate::bench::quantile(&c.segment_fps, p);
            println!(
                "  N={:<4} capture {:<3}  {:6.1} FPS ({:.1}-{:.1}), frame ms p50 {:.1} p99 {:.1}, captures {} skipped {}, estimate {:.1} ms",
                c.lights,
                if c.capture { "on" } else { "off" },
                c.fps,
                q(0.1),
                q(0.9),
                c.frame_ms_p50,
                c.frame_ms_p99,
                c.captures_done,
                c.captures_skipped,
                c.estimate_ms
            );
        }
        let spread = |v: &[f64]| {
            let q = |p| crate::bench::quantile(v, p);
            format!("{} ratios, median {:.3}, quartiles {:.3}-{:.3}", v.len(), q(0.5), q(0.25), q(0.75))
        };
        println!("  capture on / off (within a run):     {}", spread(&r.capture_ratios));
        println!("  N / 1 lights (runs over same frames): {}", spread(&r.lights_ratios));
        let mib = |b: u64| b as f64 / (1024.0 * 1024.0);
        println!(
            "  RSS {:.1} -> {:.1} MiB, device {:.1} MiB",
            mib(r.rss_start_bytes),
            mib(r.rss_end_bytes),
            mib(r.device_bytes)
        );
        for c in &r.checks {
            println!(
                "  {} {:<32} {:10.3} {} {}",
                if c.pass { "pass" } else { "FAIL" },
                c.name,
                c.value,
                if c.at_least { ">=" } else { "<=" },
                c.bound
            );
        }
    }
    if v.errors() > 0 {
        bail!("Vulkan validation reported {} errors", v.errors());
    }
    if !r.pass {
        let failed: Vec<&str> = r.checks.iter().filter(|c| !c.pass).map(|c| c.name).collect();
        bail!("bench: budgets missed: {}", failed.join(", "));
    }
    Ok(())
}

fn eval(a: EvalArgs) -> Result<()> {
    use crate::eval::{report, run, validate, EvalSettings, Protocol};
    let scene_dir =
        a.scenes.clone().unwrap_or_else(|| default_scene().parent().map(Path::to_path_buf).unwrap_or_default());
    let s = EvalSettings {
        width: a.width,
        height: a.height,
        lights: a.lights.clone(),
        ref_lights: a.ref_lights,
        shadow_res: a.shadow_res,
        protocols: if a.protocol.is_empty() { Protocol::ALL.to_vec() } else { a.protocol.clone() },
        scenes: (!a.scene.is_empty()).then(|| a.scene.clone()),
        day_frames: a.day_frames,
        scene_dir,
    };
    validate(&s)?;
    crate::eval::charts::ensure_font()?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("--out {}: cannot create", a.out.display()))?;
    let core = VulkanCore::new(&core_options(&a.device))?;
    let bar = progress_bar(a.quiet, 1, "{spinner} [{elapsed_precise}] [{bar:30}] {percent}% eta {eta} {msg}");
    let res = run(&core, &s, &a.out, &mut |done, total, what| {
        bar.set_length(total.max(1));
        bar.set_position(done);
        bar.set_message(what.to_string());
    })?;
    bar.finish_and_clear();
    let files = report::write(&res, &a.out)?;
    println!("eval       {} protocols on {} in {:.0} s", res.timings.len(), res.machine.device, res.seconds);
    println!(
        "{:<14} {:>5} {:>17} {:>17} {:>17} {:>17}",
        "protocol", "N", "sunsky La med/max", "sunsky Ld med/max", "thesis La med/max", "thesis Ld med/max"
    );
    let p = |x: f64| if x.is_finite() { format!("{:.2}%", 100.0 * x) } else { "missing".into() };
    let st = |s: Option<crate::eval::Stat>| s.map_or("-".to_string(), |s| format!("{}/{}", p(s.median), p(s.worst)));
    for r in &res.summary {
        println!(
            "{:<14} {:>5} {:>17} {:>17} {:>17} {:>17}",
            r.protocol.name(),
            r.lights,
            st(Some(r.sunsky_la)),
            st(Some(r.sunsky_ld)),
            st(r.thesis_la),
            st(r.thesis_ld)
        );
    }
    println!("wrote      {} ({} files)", a.out.join("report.html").display(), files.len());
    let v = core.validation();
    if v.errors() > 0 {
        bail!("Vulkan validation reported {} errors", v.errors());
    }
    Ok(())
}

fn study(a: StudyArgs) -> Result<()> {
    use crate::study::{merge, parse_shard, report, run, validate, write_data, StudySettings};
    if let Some(StudyCommand::Merge { dirs, out }) = &a.merge {
        let r = merge(dirs)?;
        let mut files = write_data(&r, out)?;
        files.extend(report::write(&r, out)?);
        println!("merged     {} shards, {} configurations into {}", dirs.len(), r.configs.len(), out.display());
        return Ok(());
    }
    let Some(out) = a.out.clone() else { bail!("study: --out DIR is required") };
    let s = StudySettings {
        width: a.width,
        height: a.height,
        lights: a.lights.clone(),
        shadow_res: a.shadow_res.clone(),
        repeats: a.repeats,
        ref_lights: a.ref_lights,
        ref_shadow_res: a.ref_shadow_res,
        c_ref_lights: a.c_ref_lights,
        tolerance: a.tolerance,
        shard: a.shard.as_deref().map(parse_shard).transpose()?,
    };
    validate(&s)?;
    let scenes: Vec<PathBuf> = if a.scenes.is_empty() {
        let dir = default_scene().parent().map(Path::to_path_buf).unwrap_or_default();
        ["wall_holes", "statue", "wall_roof", "bricks"].iter().map(|n| dir.join(format!("{n}.toml"))).collect()
    } else {
        a.scenes.clone()
    };
    for p in &scenes {
        if !p.exists() {
            bail!("{}: no such scene file", p.display());
        }
    }
    crate::eval::charts::ensure_font()?;
    std::fs::create_dir_all(&out).with_context(|| format!("--out {}: cannot create", out.display()))?;
    let core = VulkanCore::new(&core_options(&a.device))?;
    let bar = progress_bar(a.quiet, 1, "{spinner} [{elapsed_precise}] [{bar:30}] {pos}/{len} eta {eta} {msg}");
    let r = run(&core, &scenes, &s, &mut |done, total, what| {
        bar.set_length(total.max(1));
        bar.set_position(done);
        bar.set_message(what.to_string());
    })?;
    bar.finish_and_clear();
    write_data(&r, &out)?;
    if s.shard.is_none() {
        report::write(&r, &out)?;
    }
    println!("study      {} configurations on {} in {:.0} s", r.configs.len(), r.device, r.seconds);
    let p = |k: &Option<crate::study::Pick>| {
        k.map_or("none within tolerance".to_string(), |k| {
            format!("N = {}, R = {}: {:.1} ms, error {:.2}%", k.lights, k.shadow_res, k.cold_ms, 100.0 * k.err)
        })
    };
    for sm in &r.summaries {
        if a.auto {
            println!("{:<12} auto pick  {}", sm.scene, p(&sm.auto));
        }
        println!("{:<12} knee       {}", sm.scene, p(&sm.knee));
    }
    println!("wrote      {}", out.display());
    let v = core.validation();
    if v.errors() > 0 {
        bail!("Vulkan validation reported {} errors", v.errors());
    }
    Ok(())
}

fn stability(a: StabilityArgs) -> Result<()> {
    use crate::stability::render::{day_cycle, sun_colour_steps, RenderSetup};
    use crate::stability::report::{write_report, ReportHeader, TemporalSection};
    use crate::stability::{breakdowns, calibration, sweep, Degradation};
    check_lights("--lights", a.lights)?;
    check_lights("--ref-lights", a.ref_lights)?;
    if a.cycle_frames != 0 && a.cycle_frames < 16 {
        bail!("--cycle-frames {}: must be 0 (no temporal study) or at least 16", a.cycle_frames);
    }
    if a.cycle_frames != 0 && !(2..=1000).contains(&a.step_frames) {
        bail!("--step-frames {}: must be within 2..=1000", a.step_frames);
    }
    let scene_path = a.scene.clone().unwrap_or_else(default_scene);
    let scene = load_scene(&scene_path)?;
    let degradations: Vec<Degradation> =
        if a.degradations.is_empty() { Degradation::ALL.to_vec() } else { a.degradations.clone() };
    crate::eval::charts::ensure_font()?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("--out {}: cannot create", a.out.display()))?;
    let config = RenderConfig {
        width: a.width,
        height: a.height,
        shadow_res: a.shadow_res,
        ref_shadow_res: a.shadow_res,
        ..Default::default()
    };
    let core = VulkanCore::new(&core_options(&a.device))?;
    let setup =
        RenderSetup { core: core.clone(), scene: scene.clone(), config, lights: a.lights, ref_lights: a.ref_lights };
    let total: u64 = degradations.iter().map(|d| d.magnitudes().len() as u64).sum::<u64>() + 1;
    let bar = progress_bar(a.quiet, total, "{spinner} [{elapsed_precise}] [{bar:30}] {pos}/{len} {msg}");
    bar.set_message("base capture");
    let mut renderer = setup.renderer()?;
    let base = setup.base(&mut renderer)?;
    bar.inc(1);
    let points = sweep(
        &base,
        scene.la,
        scene.ld,
        &degradations,
        &mut |d, m| setup.render_degraded(&mut renderer, &base, d, m),
        &mut |d, m| {
            bar.set_message(format!("{} {m}", d.name()));
            bar.inc(1);
        },
    )?;
    drop(renderer); // before the temporal study's loops make theirs
    let b = breakdowns(&points, &degradations);
    let cal = calibration(&points);
    let mut runs = vec![];
    if a.cycle_frames > 0 {
        // The thesis's 9 lights: their estimates jitter as the sun moves (what the filter is for).
        let temporal = RenderSetup { lights: 9, ..setup.clone() };
        let filter = crate::temporal::FilterSettings::default();
        bar.set_message("temporal: day cycle");
        let run = day_cycle(&temporal, a.cycle_frames, filter)?;
        runs.push(TemporalSection { stem: "temporal-day-cycle", title: "Day cycle, N = 9: Ld raw and filtered", run });
        bar.set_message("temporal: sun-colour steps");
        let run = sun_colour_steps(&temporal, a.step_frames, filter)?;
        let title = "Sun-colour steps, N = 9: Ld raw and filtered";
        runs.push(TemporalSection { stem: "temporal-sun-colour-steps", title, run });
    }
    bar.finish_and_clear();
    let v = core.validation();
    let header = ReportHeader {
        scene: scene_path.display().to_string(),
        lines: vec![
            format!(
                "capture: {}x{}, digital view N = {} lights, camera view M = {} lights, shadow maps {} texels",
                a.width, a.height, a.lights, a.ref_lights, a.shadow_res
            ),
            format!("true light: La = {:?}, Ld = {:?}", scene.la, scene.ld),
            format!("device: {}", core.device_name),
            format!("command: sunsky stability {} --out {}", scene_path.display(), a.out.display()),
        ],
    };
    let path = write_report(&a.out, &header, &points, &b, &cal, &runs)?;
    print!("{}", crate::stability::report::breakdown_table(&b));
    println!(
        "calibration: truth within 2 stderr {:.1} %; ok with error > 10 %: {}/{} ({}/{} without white balance and albedo scale)",
        100.0 * cal.within_2se,
        cal.ok_but_wrong,
        cal.ok_points,
        cal.ok_but_wrong_observable,
        cal.ok_points_observable
    );
    for TemporalSection { title, run, .. } in &runs {
        for k in 0..3 {
            let x = run.ld_summary(k);
            let (jr, jf) = (x.jitter_raw, x.jitter_filtered);
            println!(
                "{title}: Ld {} jitter {jr:.5} -> {jf:.5} ({:.1}x), worst lag {}",
                ["R", "G", "B"][k],
                jr / jf,
                x.lag
            );
        }
    }
    println!("report     {}", path.display());
    if v.errors() > 0 {
        bail!("Vulkan validation reported {} errors", v.errors());
    }
    Ok(())
}
