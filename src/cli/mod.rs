//! The `sunsky` command line: one file per command (its arguments, then what it does), the
//! shared pieces here. Every error names its input and exits non-zero; nothing panics on bad
//! input. Checks of settings live on the library's settings types (`RenderConfig::check`,
//! `renderer::check_lights`, `LoopSettings::check`, `InsertSettings::check`, ...), which the
//! C ABI calls too; a command runs them before it starts a device, so that bad input fails fast.

mod bench;
mod estimate;
mod eval;
mod insert;
mod render;
mod run;
mod stability;
mod study;
mod sun;
mod twin;

pub use bench::BenchArgs;
pub use estimate::EstimateArgs;
pub use eval::EvalArgs;
pub use insert::InsertArgs;
pub use render::RenderArgs;
pub use run::RunArgs;
pub use stability::StabilityArgs;
pub use study::StudyArgs;
pub use sun::SunArgs;
pub use twin::TwinArgs;

use sunsky_gpu::passes::shadow::ShadowPath;
use sunsky_render::renderer::{FrameParams, RenderConfig, Renderer};
use sunsky_io::scene::load_scene;
use sunsky_model::sun::sun_direction_from_angles;
use sunsky_io::settings::SettingError;
use sunsky_gpu::vk::{CoreOptions, VulkanCore};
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
    /// Write the digital twin (world-space meshes as PLY, linear textures, camera, sun, sky and
    /// the inserted object) for an external renderer: tools/mitsuba_reference.py renders it.
    Twin(TwinArgs),
    /// Where the sun is at a time and place (NREL SPA): elevation, azimuth, zenith, and its
    /// direction in the twin's frame given the twin's heading (`--north-deg`).
    Sun(SunArgs),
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

/// A library check's error, named by its flag (`--ref-lights: ...`).
fn flagged(e: SettingError) -> anyhow::Error {
    anyhow::anyhow!(e.for_flag())
}

/// A hemisphere-light count given by `flag` (`settings::lights`).
fn check_lights(flag: &'static str, n: u32) -> Result<()> {
    sunsky_io::settings::lights(flag, n).map_err(flagged)
}

/// The device for `a`'s choices.
fn start_device(a: &DeviceArgs) -> Result<std::sync::Arc<VulkanCore>> {
    Ok(VulkanCore::new(&core_options(a))?)
}

/// How every command ends: an error if the validation layer reported any (the output is
/// written and printed first, so the user sees both).
fn validation_clean(core: &VulkanCore) -> Result<()> {
    let errors = core.validation().errors();
    if errors > 0 {
        bail!("Vulkan validation reported {errors} errors");
    }
    Ok(())
}

/// How a command that ran to its end reports: its exit code (README, "Exit codes"). 0 done; 3 and
/// 4 when the result rests on one light estimate (`estimate`, `insert`) whose status is
/// `uncertain` or `degenerate`: the output is written and printed, and a script can still tell.
/// Errors exit with 1 (`Outcome::ERROR`), usage errors (clap's) with 2.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    Done,
    Uncertain,
    Degenerate,
}

impl Outcome {
    pub const ERROR: i32 = 1;

    pub fn code(self) -> i32 {
        match self {
            Outcome::Done => 0,
            Outcome::Uncertain => 3,
            Outcome::Degenerate => 4,
        }
    }

    /// From an estimate's status (`Estimate::status`).
    pub fn of_status(status: &str) -> Outcome {
        match status {
            "degenerate" => Outcome::Degenerate,
            "uncertain" => Outcome::Uncertain,
            _ => Outcome::Done,
        }
    }
}

/// The default scene: `scenes/wall_holes.toml` in the working directory, else in the source tree.
pub fn default_scene() -> PathBuf {
    let local = Path::new("scenes/wall_holes.toml");
    if local.exists() {
        return local.into();
    }
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/wall_holes.toml")
}

pub fn run(cli: Cli) -> Result<Outcome> {
    let done = |r: Result<()>| r.map(|()| Outcome::Done);
    match cli.command {
        Command::Render(a) => done(render::render(a)),
        Command::Estimate(a) => estimate::estimate(a),
        Command::Insert(a) => insert::insert(a),
        Command::Assets { out } => {
            let files = sunsky_io::scene::procedural::write_assets(&out)
                .with_context(|| format!("writing assets to {}", out.display()))?;
            for f in files {
                println!("{}", out.join(f).display());
            }
            Ok(Outcome::Done)
        }
        Command::Run(a) => done(run::run_loop(a)),
        Command::Bench(a) => done(bench::bench(a)),
        Command::Eval(a) => done(eval::eval(a)),
        Command::Study(a) => done(study::study(a)),
        Command::Stability(a) => done(stability::stability(a)),
        Command::Twin(a) => done(twin::twin(a)),
        Command::Sun(a) => done(sun::sun(a)),
        Command::Devices(a) => {
            let core = start_device(&a)?;
            println!("{}", core.describe());
            Ok(Outcome::Done)
        }
    }
}
