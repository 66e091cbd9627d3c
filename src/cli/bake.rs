//! `sunsky bake`: fills the twin-bake cache for photos of one size ahead of time, so that the
//! first photo of the day costs what a warm one does (`sunsky_render::bake`).

use super::common::*;

#[derive(Args, Debug)]
#[command(group = clap::ArgGroup::new("photo").args(["photo_file", "size"]).required(true))]
pub struct BakeArgs {
    /// The scene file (TOML) whose twin the photos will show.
    pub scene: PathBuf,
    /// A photo of the size the twin will be photographed at (its pixels are not used).
    // Named "photo_file": the group "photo" (this or --size) is what the photo-mode flags
    // shared with `estimate` and `insert` require.
    #[arg(id = "photo_file", long = "photo", value_name = "FILE")]
    pub photo: Option<PathBuf>,
    /// The photos' size, WxH (instead of --photo).
    #[arg(long, value_name = "WxH")]
    pub size: Option<String>,
    /// Hemisphere lights of the digital view.
    #[arg(long, value_name = "N", default_value_t = 256, allow_hyphen_values = true)]
    pub lights: u32,
    /// Samples per side of a photo pixel in the digital view (as `estimate --footprint`).
    #[arg(long, value_name = "K|auto", default_value = "auto", allow_hyphen_values = true)]
    pub footprint: sunsky_render::photo::Footprint,
    #[command(flatten)]
    pub bounce: super::insert::BounceArgs,
    #[command(flatten)]
    pub sky: super::insert::SkyArgs,
    /// Shadow-map resolution of the digital view.
    #[arg(long, value_name = "R", default_value_t = 1024, allow_hyphen_values = true)]
    pub shadow_res: u32,
    #[command(flatten)]
    pub cache: super::insert::CacheArgs,
    /// Print one JSON object (what the cache did, the phases' times) instead of the summary.
    #[arg(long)]
    pub json: bool,
    /// No progress on the terminal.
    #[arg(long)]
    pub quiet: bool,
    #[command(flatten)]
    pub device: DeviceArgs,
}

/// `WxH` as two positive sides.
fn parse_size(s: &str) -> Result<(u32, u32)> {
    let bad = || anyhow::anyhow!("--size '{s}': expected WxH with positive whole sides, e.g. 320x240");
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let (w, h): (u32, u32) = (w.trim().parse().map_err(|_| bad())?, h.trim().parse().map_err(|_| bad())?);
    if w == 0 || h == 0 {
        return Err(bad());
    }
    Ok((w, h))
}

pub(super) fn bake(a: BakeArgs) -> Result<()> {
    let scene = load_scene(&a.scene)?;
    check_lights("--lights", a.lights)?;
    let (width, height) = match (&a.photo, &a.size) {
        (Some(p), _) => {
            let photo = sunsky_io::photo::read_photo(p, 1.0)?;
            (photo.width, photo.height)
        }
        (None, Some(s)) => parse_size(s)?,
        (None, None) => unreachable!("clap requires --photo or --size"),
    };
    let dir = a.cache.dir().ok_or_else(|| {
        anyhow::anyhow!("nothing to bake into: --no-cache (or SUNSKY_CACHE=off, or no cache directory here); name one with --cache DIR")
    })?;
    let d = sunsky_render::photo::PhotoRequest::default();
    let request = sunsky_render::photo::PhotoRequest {
        config: a.sky.with_sun_visibility(RenderConfig {
            shadow_res: a.shadow_res,
            ref_shadow_res: a.shadow_res,
            ..d.config
        }),
        lights: a.lights,
        footprint: a.footprint,
        bounce: a.bounce.settings(),
        sky: a.sky.sky,
        cache: Some(sunsky_render::photo::BakeCache::new(&dir)),
        ..d
    };
    // Before the device starts: bad settings fail fast, naming the flag.
    let size = sunsky_io::photo::Photo::linear(width, height, vec![]);
    request.config_for(&size).map_err(|e| anyhow::anyhow!("{} (the photos are {width}x{height})", e.for_flag()))?;
    let core = start_device(&a.device)?;
    let t0 = Instant::now();
    let bar = photo_progress(a.json || a.quiet, &format!("bake {}", a.scene.display()));
    let done = request.bake(&core, &scene, width, height, &mut photo_step(&bar));
    bar.finish_and_clear();
    let (events, timings) =
        done.with_context(|| format!("baking {} for {width}x{height} photos", a.scene.display()))?;
    let seconds = t0.elapsed().as_secs_f64();
    if a.json {
        let j = serde_json::json!({
            "scene": a.scene,
            "width": width,
            "height": height,
            "cache_dir": dir,
            "cache": events,
            "timings": timings,
            "seconds": seconds,
        });
        println!("{}", serde_json::to_string_pretty(&j)?);
    } else {
        println!(
            "baked      {} for {width}x{height} photos into {} in {seconds:.1} s",
            a.scene.display(),
            dir.display()
        );
        for e in &events {
            let mib = e.bytes as f64 / (1u64 << 20) as f64;
            let note = e.note.as_ref().map_or(String::new(), |n| format!(" ({n})"));
            println!("           {:4} {} {:7}  {mib:6.1} MiB{note}", e.entry, e.key, e.outcome);
        }
    }
    validation_clean(&core)?;
    Ok(())
}
