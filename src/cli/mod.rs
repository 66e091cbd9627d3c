//! The `sunsky` command line: one file per command (its arguments, then what it does), the
//! shared pieces here. Every error names its input and exits non-zero; nothing panics on bad
//! input. Checks of settings live on the library's settings types (`RenderConfig::check`,
//! `renderer::check_lights`, `LoopSettings::check`, `InsertSettings::check`, ...), which the
//! C ABI calls too; a command runs them before it starts a device, so that bad input fails fast.

mod bake;
mod bench;
mod common;
mod estimate;
mod eval;
mod imperfect;
mod insert;
mod interreflect;
mod render;
mod run;
mod share;
mod stability;
mod study;
mod sun;
mod twin;

pub use bake::BakeArgs;
pub use bench::BenchArgs;
pub use estimate::EstimateArgs;
pub use eval::EvalArgs;
pub use imperfect::ImperfectArgs;
pub use insert::InsertArgs;
pub use interreflect::InterreflectArgs;
pub use render::RenderArgs;
pub use run::RunArgs;
pub use stability::StabilityArgs;
pub use study::StudyArgs;
pub use sun::SunArgs;
pub use twin::TwinArgs;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
pub use common::Outcome;
use common::{start_device, DeviceArgs};
use std::path::PathBuf;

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
    /// Photo mode's twin bake ahead of time: render and keep in the cache what every photo of
    /// the twin at one size shares (the digital view's G-buffer, sky visibility, the sky's
    /// bounce light; the scene sun's parts), so the first photo costs what a warm one does.
    Bake(BakeArgs),
    /// Photo mode on imperfect photos (issue 34): tone-mapped path-traced photos of the claim
    /// scenes, estimated and composited without and with calibration; imperfect.md and .json.
    Imperfect(ImperfectArgs),
    /// Photo mode on scenes with strong interreflection (issue 35): path-traced photos of a
    /// street canyon, a courtyard, an arcade and a niche, each with the object beside a sunlit
    /// wall and in the open; the light, and the object alone, its shadow and stray pixels
    /// against the truth; interreflect.md and .json.
    Interreflect(InterreflectArgs),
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

pub fn run(cli: Cli) -> Result<Outcome> {
    let done = |r: Result<()>| r.map(|()| Outcome::Done);
    match cli.command {
        Command::Render(a) => done(render::render(a)),
        Command::Estimate(a) => estimate::estimate(a),
        Command::Insert(a) => insert::insert(a),
        Command::Bake(a) => done(bake::bake(a)),
        Command::Imperfect(a) => done(imperfect::imperfect(a)),
        Command::Interreflect(a) => done(interreflect::interreflect(a)),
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
