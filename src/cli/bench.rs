//! `sunsky bench`: the real-time loop's budgets, measured in one process.

use super::common::*;

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Scene file (TOML). Default: scenes/wall_holes.toml.
    pub scene: Option<PathBuf>,
    /// Image width in pixels.
    #[arg(long, default_value_t = 640, allow_hyphen_values = true)]
    pub width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 480, allow_hyphen_values = true)]
    pub height: u32,
    /// Hemisphere lights of the many-lights loop (compared against 1).
    #[arg(long, value_name = "N", default_value_t = 256, allow_hyphen_values = true)]
    pub lights: u32,
    /// Frames per segment: a run is two segments, capture on then off (or off then on,
    /// alternating from run to run).
    #[arg(long, default_value_t = 25, allow_hyphen_values = true)]
    pub segment: u64,
    /// Frames at the start of each segment that are not measured (the other setting's frames in
    /// flight and last estimate finish in them).
    #[arg(long, default_value_t = 8, allow_hyphen_values = true)]
    pub settle: u64,
    /// Runs per loop and round.
    #[arg(long, default_value_t = 3, allow_hyphen_values = true)]
    pub pairs: u64,
    /// Rounds. The two loops take turns, each pair of turns over the same frames of the day
    /// cycle. Ratios are medians: capture on/off within a run, N/1 lights over a pair of turns.
    #[arg(long, default_value_t = 20, allow_hyphen_values = true)]
    pub rounds: u32,
    /// How captures reach the estimator: zero-copy where the device can (auto), zero-copy (an
    /// error where it cannot), or copied.
    #[arg(long, value_name = "PATH", default_value = "auto")]
    pub capture_path: sunsky_render::renderer::CapturePath,
    /// A further loop, N lights with captures copied, takes turns over the same frames: the
    /// capture path against copying, in one run.
    #[arg(long)]
    pub compare_copy: bool,
    /// A further loop, N lights with full barriers where its passes need one (as before
    /// barriers were derived from the passes' uses), takes turns over the same frames.
    #[arg(long)]
    pub compare_full_barriers: bool,
    /// With --bounces: leave out the third loop, N lights without bounce light, that measures
    /// what bounce light costs a frame (the budgets do not need it: a third less time).
    #[arg(long)]
    pub no_bounce_cost: bool,
    /// Print the report as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// Photo mode's benchmark instead of the loop's: this photo of SCENE's twin estimated the
    /// earlier way (no cache, bounce light gathered order by order), cold, baked, warm, and warm
    /// with a new sun, each phase timed (--lights; other settings photo mode's defaults).
    /// Exits non-zero where the runs disagree or a warm run misses the cache.
    #[arg(long, value_name = "FILE")]
    pub photo: Option<PathBuf>,
    /// With --photo: also `--sky auto`, cold (every candidate rendered).
    #[arg(long, requires = "photo")]
    pub photo_sky_auto: bool,
    /// With --photo: how far the warm run's new sun turns about the up axis, degrees.
    #[arg(long, value_name = "DEG", default_value_t = 5.0, requires = "photo", allow_hyphen_values = true)]
    pub new_sun_deg: f32,
    #[command(flatten)]
    pub bounce: super::run::LoopBounceArgs,
    #[command(flatten)]
    pub device: DeviceArgs,
}

/// `bench --photo`: photo mode's phases (`sunsky_jobs::photo_bench`).
fn photo_bench(a: &BenchArgs, photo_path: &Path, scene_path: &Path) -> Result<()> {
    use sunsky_jobs::photo_bench::{misses, run, table, PhotoBenchSettings};
    if !(a.new_sun_deg.is_finite() && a.new_sun_deg.abs() > 0.0 && a.new_sun_deg.abs() <= 90.0) {
        bail!("--new-sun-deg {}: must be non-zero and within 90 degrees", a.new_sun_deg);
    }
    let scene = load_scene(scene_path)?;
    let photo = sunsky_io::photo::read_photo(photo_path, 1.0)?;
    let request = sunsky_render::photo::PhotoRequest { lights: a.lights, ..Default::default() };
    request.config_for(&photo).map_err(|e| {
        anyhow::anyhow!("{} (the photo {} is {}x{})", e.for_flag(), photo_path.display(), photo.width, photo.height)
    })?;
    let core = start_device(&a.device)?;
    let dir = std::env::temp_dir().join(format!("sunsky-photo-bench-{}", std::process::id()));
    let bar = photo_progress(a.json, "bench --photo");
    let s = PhotoBenchSettings {
        scene: &scene,
        photo: &photo,
        request,
        cache_dir: &dir,
        new_sun_deg: a.new_sun_deg,
        sky_auto: a.photo_sky_auto,
    };
    let report = run(&core, &s, &mut photo_step(&bar));
    bar.finish_and_clear();
    let _ = std::fs::remove_dir_all(&dir);
    let report = report?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!(
            "photo mode on {}: {} ({}x{}), scene {}, {} lights, footprint {}",
            report.device,
            photo_path.display(),
            report.width,
            report.height,
            scene.name,
            report.lights,
            report.footprint
        );
        print!("{}", table(&report));
        println!("identical  earlier, cold and warm estimates bit for bit: {}", report.identical);
    }
    validation_clean(&core)?;
    let m = misses(&report);
    if !m.is_empty() {
        bail!("bench --photo: {}", m.join("; "));
    }
    Ok(())
}

pub(super) fn bench(a: BenchArgs) -> Result<()> {
    use sunsky_jobs::bench::{run, BenchSettings};
    check_lights("lights", a.lights)?;
    let scene_path = a.scene.clone().unwrap_or_else(default_scene);
    if let Some(photo) = &a.photo {
        return photo_bench(&a, photo, &scene_path);
    }
    let scene = load_scene(&scene_path)?;
    let object = sunsky_render::insert::sphere_at_spot(&scene)?;
    let s = BenchSettings {
        width: a.width,
        height: a.height,
        lights: a.lights,
        segment: a.segment,
        settle: a.settle,
        pairs: a.pairs,
        rounds: a.rounds,
        bounce: a.bounce.settings(),
        bounce_cost: !a.no_bounce_cost,
        capture_path: a.capture_path,
        compare_copy: a.compare_copy,
        compare_full_barriers: a.compare_full_barriers,
    };
    if let Some(b) = &s.bounce {
        b.check().map_err(flagged)?;
    } else if a.no_bounce_cost {
        bail!("--no-bounce-cost: only with bounce light (--bounces K, K > 0), whose cost it leaves out");
    }
    let core = start_device(&a.device)?;
    let bar = if a.json { indicatif::ProgressBar::hidden() } else { indicatif::ProgressBar::new_spinner() };
    bar.set_style(indicatif::ProgressStyle::with_template("{spinner} {msg}").expect("static template"));
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    let t0 = Instant::now();
    let r = run(&core, &scene, &object, &s, &mut |done, total, what| {
        bar.set_message(if total > 0 { format!("{what}: {done}/{total} frames") } else { what.to_string() })
    })
    .with_context(|| format!("bench on {}", scene_path.display()))?;
    bar.finish_and_clear();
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
        println!("  captures {}: {}", r.capture_path.path, r.capture_path.reason);
        if let Some(c) = &r.full_barriers_capture {
            println!(
                "  N={:<4} capture on, full barriers {:6.1} FPS, frame ms p50 {:.1} p99 {:.1}",
                c.lights, c.fps, c.frame_ms_p50, c.frame_ms_p99
            );
        }
        let copied = [&r.copy_capture, &r.copy_no_capture];
        for (c, copied) in [(&r.many_capture, false), (&r.many_no_capture, false), (&r.one_capture, false)]
            .into_iter()
            .chain(copied.into_iter().flatten().map(|c| (c, true)))
        {
            let q = |p| sunsky_jobs::bench::quantile(&c.segment_fps, p);
            println!(
                "  N={:<4} capture {:<10}  {:6.1} FPS ({:.1}-{:.1}), frame ms p50 {:.1} p99 {:.1}, captures {} skipped {}, estimate {:.1} ms",
                c.lights,
                match (c.capture, copied) {
                    (true, false) => "on",
                    (false, false) => "off",
                    (true, true) => "on, copied",
                    (false, true) => "off",
                },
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
            let q = |p| sunsky_jobs::bench::quantile(v, p);
            format!("{} ratios, median {:.3}, quartiles {:.3}-{:.3}", v.len(), q(0.5), q(0.25), q(0.75))
        };
        println!("  capture on / off (within a run):     {} (both loops)", spread(&r.capture_ratios));
        let one_ratios = &r.capture_ratios[r.capture_ratios_many.len()..];
        println!(
            "    N lights {:.3}, 1 light {:.3} (medians of each loop's runs)",
            sunsky_jobs::bench::quantile(&r.capture_ratios_many, 0.5),
            sunsky_jobs::bench::quantile(one_ratios, 0.5)
        );
        println!("  N / 1 lights (runs over same frames): {}", spread(&r.lights_ratios));
        if !r.path_ratios.is_empty() {
            println!("  copied: capture on / off:            {}", spread(&r.copy_capture_ratios));
            println!("  {} / copied (capture on):       {}", r.capture_path.path, spread(&r.path_ratios));
        }
        if !r.barrier_ratios.is_empty() {
            println!("  derived / full barriers (capture on): {}", spread(&r.barrier_ratios));
        }
        if let (Some(c), Some(b), Some(bs)) = (&r.no_bounce_capture, &r.bounce, &r.bounce_settings) {
            println!(
                "  bounce light K={} M={} R={}, {} layers a step: N={} capture on without it {:.1} FPS, frame ms p50 {:.1}",
                bs.config.bounces, bs.config.directions, bs.config.res, bs.chunk_layers, c.lights, c.fps, c.frame_ms_p50
            );
            println!("  with / without bounce light:         {}", spread(&r.bounce_ratios));
            println!(
                "  bounce caches: {} refreshes, {} steps, the longest over {} frames, lag at most {:.1} deg, {} frames a refresh waited for a capture's half",
                b.refreshes, b.steps, b.last_refresh_frames, b.max_lag_deg, b.postponed
            );
        }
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
    validation_clean(&core)?;
    if !r.pass {
        let failed: Vec<&str> = r.checks.iter().filter(|c| !c.pass).map(|c| c.name).collect();
        bail!("bench: budgets missed: {}", failed.join(", "));
    }
    Ok(())
}
