//! `sunsky run`: the real-time loop.

use super::common::*;

#[derive(Args, Debug)]
pub struct RunArgs {
    /// Scene file (TOML). Default: scenes/wall_holes.toml.
    pub scene: Option<PathBuf>,
    /// Frames to render (after a short warm-up).
    #[arg(long, default_value_t = 400, allow_hyphen_values = true)]
    pub frames: u64,
    /// Capture (and estimate) every K-th frame; 0: never.
    #[arg(long, value_name = "K", default_value_t = 1, allow_hyphen_values = true)]
    pub capture_every: u64,
    /// Hemisphere lights of the digital view (the estimate's model and the object's shading).
    #[arg(long, value_name = "N", default_value_t = 64, allow_hyphen_values = true)]
    pub lights: u32,
    /// Hemisphere lights of the camera view.
    #[arg(long, value_name = "M", default_value_t = 64, allow_hyphen_values = true)]
    pub ref_lights: u32,
    /// Light over time: `day-cycle` (the thesis's: 400 frames sunrise to sunset, then again).
    #[arg(long, default_value = "day-cycle")]
    pub protocol: String,
    /// Frames of one day cycle.
    #[arg(long, value_name = "F", default_value_t = 400, allow_hyphen_values = true)]
    pub cycle_frames: u32,
    /// Image width in pixels.
    #[arg(long, default_value_t = 640, allow_hyphen_values = true)]
    pub width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 480, allow_hyphen_values = true)]
    pub height: u32,
    /// Shadow-map resolution (sun maps and the cached hemisphere maps).
    #[arg(long, value_name = "R", default_value_t = 512, allow_hyphen_values = true)]
    pub shadow_res: u32,
    /// Pixels the worker's estimate reads, about: every k-th row, k = frame pixels / N (0: every
    /// pixel). Two unknowns per channel need far fewer than a frame's pixels, and on a CPU device
    /// each one read is taken from the rasterizer.
    #[arg(long, value_name = "N", default_value_t = 65536, allow_hyphen_values = true)]
    pub estimate_pixels: usize,
    /// Staging slots for captures (1..=16).
    #[arg(long, default_value_t = 3, allow_hyphen_values = true)]
    pub slots: u32,
    /// How captures reach the estimator: zero-copy where the device can (auto), zero-copy (an
    /// error where it cannot), or copied.
    #[arg(long, value_name = "PATH", default_value = "auto")]
    pub capture_path: sunsky_render::renderer::CapturePath,
    /// Write composited frames as PNG into this folder.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// With --out: write every W-th frame.
    #[arg(long, value_name = "W", default_value_t = 10, allow_hyphen_values = true)]
    pub write_every: u64,
    /// Print one JSON object on stdout at the end.
    #[arg(long)]
    pub json: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    #[command(flatten)]
    pub bounce: LoopBounceArgs,
    #[command(flatten)]
    pub device: DeviceArgs,
}

/// The real-time loop's bounce light (`run`, `bench`): a cache of b_sky and b_sun refreshed
/// over frames as the sun moves (docs/bounce-light.md).
#[derive(Args, Debug, Clone)]
pub struct LoopBounceArgs {
    /// Bounces of light off the twin in the camera view, the estimate and the composite (0:
    /// direct light only).
    #[arg(long, value_name = "K", default_value_t = 0, allow_hyphen_values = true)]
    pub bounces: u32,
    /// Directions over the sphere of the loop's bounce maps.
    #[arg(long, value_name = "M", default_value_t = sunsky_render::renderer::LoopBounceSettings::default().config.directions, allow_hyphen_values = true)]
    pub bounce_directions: u32,
    /// Texels a side of the loop's bounce maps.
    #[arg(long, value_name = "R", default_value_t = sunsky_render::renderer::LoopBounceSettings::default().config.res, allow_hyphen_values = true)]
    pub bounce_res: u32,
    /// Refresh the bounce light when the sun has moved more than this (degrees).
    #[arg(long, value_name = "DEG", default_value_t = sunsky_render::renderer::LoopBounceSettings::default().refresh_deg, allow_hyphen_values = true)]
    pub bounce_refresh_deg: f32,
    /// Surfel layers per refresh step (its points: as many as that is texels).
    #[arg(long, value_name = "L", default_value_t = sunsky_render::renderer::LoopBounceSettings::default().chunk_layers, allow_hyphen_values = true)]
    pub bounce_chunk: u32,
    /// Refresh steps per frame.
    #[arg(long, value_name = "S", default_value_t = sunsky_render::renderer::LoopBounceSettings::default().steps_per_frame, allow_hyphen_values = true)]
    pub bounce_steps: u32,
}

impl LoopBounceArgs {
    /// None with `--bounces 0`.
    pub fn settings(&self) -> Option<sunsky_render::renderer::LoopBounceSettings> {
        (self.bounces > 0).then_some(sunsky_render::renderer::LoopBounceSettings {
            config: sunsky_render::renderer::BounceConfig {
                directions: self.bounce_directions,
                res: self.bounce_res,
                bounces: self.bounces,
                ..Default::default()
            },
            refresh_deg: self.bounce_refresh_deg,
            chunk_layers: self.bounce_chunk,
            steps_per_frame: self.bounce_steps,
        })
    }
}

pub(super) fn run_loop(a: RunArgs) -> Result<()> {
    use sunsky_io::protocol::DayCycle;
    use sunsky_render::frame_loop::{FrameLoop, LoopSettings};
    if a.protocol != "day-cycle" {
        bail!("--protocol {}: unknown (known: day-cycle)", a.protocol);
    }
    if a.frames == 0 {
        bail!("--frames 0: must be at least 1");
    }
    if a.out.is_some() && a.write_every == 0 {
        bail!("--write-every 0: must be at least 1");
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
        capture_path: a.capture_path,
        estimate_pixels: a.estimate_pixels,
        bounce: a.bounce.settings(),
        ..defaults
    };
    // Before the device starts: bad settings fail fast.
    settings.check().map_err(flagged)?;
    let scene_path = a.scene.clone().unwrap_or_else(default_scene);
    let scene = load_scene(&scene_path)?;
    let object = sunsky_render::insert::sphere_at_spot(&scene)?;
    if let Some(out) = &a.out {
        // Writable before the device starts (its frame_NNNNNN.png names are not inputs').
        sunsky_io::output::check_outputs("--out", out, &[], &[])?;
    }
    let core = start_device(&a.device)?;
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
        println!("           {}: {}", r.capture_path.path, r.capture_path.reason);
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
        if let Some(b) = &r.bounce {
            println!(
                "bounce     {} refreshes ({} steps, the last over {} frames, {} frames waited for a capture's half); cache lags the sun by {:.1} deg now, at most {:.1}",
                b.refreshes, b.steps, b.last_refresh_frames, b.postponed, b.lag_deg, b.max_lag_deg
            );
        }
        if let Some(e) = &r.last_estimate {
            println!("estimate   frame {}: La {:.4?} Ld {:.4?}", e.frame, e.light.la, e.light.ld);
        }
        if let Some(d) = &a.out {
            println!("wrote      {} frames into {}", r.frames_written, d.display());
        }
    }
    validation_clean(&core)
}
