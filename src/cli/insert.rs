//! `sunsky insert`: the whole job, object inserted and scored against the truth.

use super::common::*;

/// Photo mode's bounce-light flags (`insert`, `estimate`; docs/bounce-light.md).
#[derive(Args, Debug)]
pub struct BounceArgs {
    /// Photo mode: bounces of light off the twin in the estimate (and the composite): auto
    /// (0 to 3, the fewest whose held-out residual over image tiles is within 0.2 % of the
    /// best), or K; 0 fits without bounce light but says `uncertain` where the data prefer some.
    #[arg(long, value_name = "K|auto", default_value = "auto", requires = "photo", allow_hyphen_values = true)]
    pub bounces: sunsky_render::photo::Bounces,
    /// Photo mode: directions over the sphere of the bounce maps.
    #[arg(long, value_name = "M", default_value_t = sunsky_render::renderer::BounceConfig::default().directions, allow_hyphen_values = true)]
    pub bounce_directions: u32,
    /// Photo mode: texels a side of the bounce maps.
    #[arg(long, value_name = "R", default_value_t = sunsky_render::renderer::BounceConfig::default().res, allow_hyphen_values = true)]
    pub bounce_res: u32,
    /// Photo mode: skip the discretization check (a second digital view with every
    /// discretization halved, whose estimate's difference joins the standard errors; it costs
    /// about half the digital view again).
    #[arg(long)]
    pub no_coarse_check: bool,
    /// Photo mode: the bounce maps' surfels' sun visibility in their direct light. `shadow-map`:
    /// the sun's layer of the bounce maps, looked up 1.5 texels off each surfel; `rays`: a shadow
    /// ray per surfel against the twin (exact; not the default: on scenes that bounce much light
    /// it takes away light that the rest of the transport misses, docs/bounce-light.md)
    #[arg(long, value_name = "rays|shadow-map", default_value = "shadow-map", requires = "photo")]
    pub bounce_sun_visibility: sunsky_render::renderer::SunVisibility,
}

impl BounceArgs {
    pub fn settings(&self) -> sunsky_render::photo::BounceSettings {
        sunsky_render::photo::BounceSettings {
            bounces: self.bounces,
            directions: self.bounce_directions,
            res: self.bounce_res,
            coarse_check: !self.no_coarse_check,
            surfel_sun: self.bounce_sun_visibility,
        }
    }
}

/// Photo mode's calibrations of an imperfect photo or twin (`insert`, `estimate`;
/// docs/response.md, docs/imperfect-twins.md).
#[derive(Args, Debug)]
pub struct CalibrationArgs {
    /// Photo mode: how an 8-bit photo's codes become radiance. `srgb`: the sRGB curve; `linear`:
    /// the codes are radiance; `auto`: the camera's inverse response (a tone curve, one monotone
    /// curve for all channels) fitted to the photo with the light, the light then in the curve's
    /// units (g(1) = 1); FILE: a curve fitted before (the JSON of `estimate --response auto
    /// --json`, or its `response`), for more photos of one camera. A composite goes back into
    /// the photo's tone through the curve; composite.exr stays linear.
    /// Given, it is no candidate for `--calibrate auto` [default: srgb, or auto where `--calibrate
    /// auto` chooses it].
    #[arg(long, value_name = "srgb|linear|auto|FILE", requires = "photo")]
    pub response: Option<sunsky_render::photo::ResponseArg>,
    /// Photo mode: fit a colour gain per material and channel with the light (a twin's colours
    /// are somewhat off: photogrammetry's albedo, a colour picked by hand). Gains are held
    /// toward 1 (prior width 0.1), the pixel-weighted mean gain is 1 per channel (the light
    /// carries that common scale: a colour cast every material shares is, to a photo, the
    /// light's colour), and a material the photo does not determine keeps 1. In the JSON's
    /// `materials`, each with its standard error.
    #[arg(long, requires = "photo")]
    pub material_gains: bool,
    /// Photo mode: correct the twin's camera to the photo's first, by direct photometric
    /// alignment (the digital view's depth warps the photo onto the model's prediction; the
    /// 6 pose parameters and the light fitted together, coarse to fine) from a camera within a
    /// few degrees and some decimetres. The JSON's `pose` holds the correction and its
    /// standard errors; where the photo does not determine the pose the scene's camera is kept
    /// and the status says `uncertain`
    #[arg(long, requires = "photo")]
    pub pose_search: bool,
    /// Photo mode: which calibrations to make besides those the flags above ask for. `auto`:
    /// the camera's response (an 8-bit photo, no --response given), the materials' colours and
    /// the camera's pose, each made only where a held-out test over image tiles says the photo
    /// needs it: the pose first (the alignment's robust cost at the pose found, on each half of
    /// a chessboard of tiles with the light fitted to the other half), then the response and
    /// the materials (the robust residual in the photo's codes over 4 folds of tiles); each
    /// must lower it by more than 2 % (docs/calibrate.md). The JSON's `calibration` and the
    /// terminal say what was chosen and why. `none`: only what the flags ask for.
    #[arg(long, value_name = "auto|none", default_value = "auto", requires = "photo")]
    pub calibrate: CalibrateArg,
}

/// `--calibrate`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum CalibrateArg {
    Auto,
    None,
}

impl CalibrationArgs {
    /// The curve `--response` asks for (sRGB where not given).
    pub fn response(&self) -> sunsky_render::photo::ResponseArg {
        self.response.clone().unwrap_or_default()
    }

    /// What `--calibrate auto` may choose: each calibration no flag asks for or fixes.
    pub fn auto(&self) -> Option<sunsky_render::photo::AutoCalibrate> {
        (self.calibrate == CalibrateArg::Auto).then_some(sunsky_render::photo::AutoCalibrate {
            response: self.response.is_none(),
            materials: !self.material_gains,
            pose: !self.pose_search,
        })
    }

    /// Whether the photo may be read through a curve other than sRGB (a response to plot).
    pub fn may_fit_response(&self) -> bool {
        match &self.response {
            Some(r) => *r != sunsky_render::photo::ResponseArg::Srgb,
            None => self.calibrate == CalibrateArg::Auto,
        }
    }
}

/// `--calibrate auto`'s line in the terminal report (`insert`, `estimate`).
pub(super) fn calibration_line(c: &sunsky_render::photo::CalibrationReport) -> String {
    format!("calibrate  {}", c.line())
}

/// The pose search's line in the terminal report (`insert`, `estimate`).
pub(super) fn pose_line(p: &sunsky_render::photo::PoseSearchResult) -> String {
    if p.determined {
        format!(
            "pose       camera corrected by {:.2} +- {:.2} degrees and {:.3} +- {:.3} (scene units), {} round{}",
            p.angle_deg,
            p.angle_sigma_deg,
            p.distance,
            p.distance_sigma,
            p.rounds,
            if p.rounds == 1 { "" } else { "s" }
        )
    } else {
        format!("pose       the scene's camera kept: {}", p.reason.as_deref().unwrap_or("not determined"))
    }
}

/// Draws the curve of a `--response` report into `stem`.png and .svg (`response_chart`).
pub(super) fn plot_response(stem: &Path, report: &sunsky_render::photo::ResponseReport) -> Result<Vec<PathBuf>> {
    let g = sunsky_model::response::InverseResponse::from_coefs(&report.basis, &report.coefs)
        .map_err(|e| anyhow::anyhow!("the response's curve: {e}"))?;
    let title = match &report.file {
        Some(f) => format!("camera response (from {f})"),
        None => format!("camera response ({})", report.mode),
    };
    Ok(sunsky_jobs::eval::charts::response_chart(stem, &title, &g.table(128))?.to_vec())
}

/// Photo mode's sky flag (`insert`, `estimate`; docs/sun.md).
#[derive(Args, Debug)]
pub struct SkyArgs {
    /// Photo mode: the sky's shape in the model. `scene`: the scene file's `[sky] model`
    /// (uniform unless it says); `auto`: the uniform sky and the Hosek-Wilkie clear sky at
    /// turbidity 2, 3, 4.5, 6.5 and 9, each fitted (a digital view each), the shaped sky chosen
    /// only where it lowers the held-out residual over image tiles by more than 2 %;
    /// `uniform`; or `hosek-wilkie:T` (T in 1..=10).
    #[arg(long, value_name = "scene|auto|uniform|hosek-wilkie:T", default_value = "scene", requires = "photo")]
    pub sky: sunsky_render::photo::sky_choice::SkyArg,
    /// Photo mode: the digital view's sun visibility `s`. `rays`: a shadow ray per sample
    /// against the twin's triangles, the shadows the world (or a path tracer) casts;
    /// `shadow-map`: the sun's shadow map, as sunsky's own camera view has it (for photos
    /// that sunsky rendered).
    #[arg(long, value_name = "rays|shadow-map", default_value = "rays", requires = "photo")]
    pub sun_visibility: sunsky_render::renderer::SunVisibility,
}

impl SkyArgs {
    /// `config` with the flags' sun visibility.
    pub fn with_sun_visibility(&self, config: RenderConfig) -> RenderConfig {
        RenderConfig { sun_visibility: self.sun_visibility, ..config }
    }
}

/// Photo mode's twin-bake cache flags (`insert`, `estimate`, `bake`).
#[derive(Args, Debug)]
pub struct CacheArgs {
    /// Photo mode: keep what depends only on the twin and its camera (the digital view's
    /// G-buffer, sky visibility and the sky's bounce light; the sun's parts by sun) in this
    /// folder, keyed by a content hash of the twin, the camera, the size and every setting
    /// that changes them, and take it from there next time [default: $SUNSKY_CACHE_DIR, else
    /// the user's cache directory's sunsky/bakes; SUNSKY_CACHE=off: none]. Entries are checked
    /// by checksum before use; the folder is kept under SUNSKY_CACHE_MAX_MB (2048), the least
    /// recently used entries removed first.
    #[arg(long, value_name = "DIR", conflicts_with = "no_cache")]
    pub cache: Option<PathBuf>,
    /// Photo mode: render every digital view, and keep nothing.
    #[arg(long)]
    pub no_cache: bool,
}

impl CacheArgs {
    /// The cache's folder, or None (`--no-cache`, `SUNSKY_CACHE=off` without `--cache`, or no
    /// cache directory on this system).
    pub fn dir(&self) -> Option<PathBuf> {
        let off = std::env::var("SUNSKY_CACHE").is_ok_and(|v| v == "off");
        if self.no_cache || (off && self.cache.is_none()) {
            return None;
        }
        self.cache.clone().or_else(sunsky_io::bake_cache::default_dir)
    }
}

/// The inserted object's flags (`insert`, `twin`).
#[derive(Args, Debug)]
pub struct ObjectArgs {
    /// The object: `sphere`, or an OBJ file (scaled to --radius, centred at --at).
    #[arg(long, default_value = "sphere")]
    pub object: String,
    /// Object centre x,y,z (default: the scene's [object] spot).
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub at: Option<String>,
    /// Object radius (default: the scene's [object] radius, else 0.3).
    #[arg(long, value_name = "R", allow_hyphen_values = true)]
    pub radius: Option<f32>,
    /// Object albedo R,G,B (linear).
    #[arg(long, value_name = "R,G,B", default_value = "0.8,0.8,0.8", allow_hyphen_values = true)]
    pub albedo: String,
}

#[derive(Args, Debug)]
pub struct InsertArgs {
    /// Scene file (TOML). Default: scenes/wall_holes.toml.
    pub scene: Option<PathBuf>,
    /// Output folder: composite.png, truth.png, compare.png, before.png, metrics.json.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    #[command(flatten)]
    pub object: ObjectArgs,
    /// Hemisphere lights of the digital view (used by the estimate and the object's shading).
    #[arg(long, value_name = "N", default_value_t = 256, allow_hyphen_values = true)]
    pub lights: u32,
    /// Shadow-map resolution of the digital view (sun maps; the cached hemisphere maps of the
    /// insertion use at most 512).
    #[arg(long, value_name = "R", default_value_t = 1024, allow_hyphen_values = true)]
    pub shadow_res: u32,
    /// Hemisphere lights of the camera view and the truth (reference fidelity).
    #[arg(long, value_name = "M", default_value_t = 1024, allow_hyphen_values = true)]
    pub ref_lights: u32,
    /// Shadow-map resolution of the camera view and the truth.
    #[arg(long, value_name = "R2", default_value_t = 1024, allow_hyphen_values = true)]
    pub ref_shadow_res: u32,
    /// Image width in pixels [default: 640; with --photo, the photo's].
    #[arg(long, allow_hyphen_values = true, conflicts_with = "photo")]
    pub width: Option<u32>,
    /// Image height in pixels [default: 480; with --photo, the photo's].
    #[arg(long, allow_hyphen_values = true, conflicts_with = "photo")]
    pub height: Option<u32>,
    /// Photo mode: insert into this camera image (OpenEXR linear RGB, or PNG/JPEG sRGB),
    /// registered to the scene's camera, instead of sunsky's own camera view. Writes
    /// composite.exr, composite.png, compare.png, metrics.json.
    #[arg(long, value_name = "FILE")]
    pub photo: Option<PathBuf>,
    /// Photo mode: radiance = image value / exposure (for the photo and the truth).
    #[arg(long, default_value = "1", allow_hyphen_values = true, requires = "photo", value_parser = sunsky_io::photo::parse_exposure)]
    pub exposure: f32,
    /// Photo mode: the estimate's digital view takes K x K samples per photo pixel,
    /// box-averaged, as a camera pixel integrates its footprint (auto: 4, fewer for photos
    /// over 512x512, at most 2048x2048 samples; 1: one pixel-centre sample, for images that were
    /// point-sampled, as sunsky's own camera view is).
    #[arg(long, value_name = "K|auto", default_value = "auto", requires = "photo", allow_hyphen_values = true)]
    pub footprint: sunsky_render::photo::Footprint,
    #[command(flatten)]
    pub bounce: BounceArgs,
    #[command(flatten)]
    pub sky: SkyArgs,
    #[command(flatten)]
    pub cache: CacheArgs,
    #[command(flatten)]
    pub calibration: CalibrationArgs,
    /// No progress on the terminal.
    #[arg(long)]
    pub quiet: bool,
    /// Photo mode: a photo of the scene with the object really there, to score the composite.
    #[arg(long, value_name = "FILE", requires = "photo")]
    pub truth: Option<PathBuf>,
    /// Photo mode: find the sun from the photo's shadows first (`refine`: a 20-degree cone
    /// around the scene's sun; `scratch`: the whole sky), as `estimate --sun-search` does; the
    /// object is lit and its shadow cast from the sun found.
    #[arg(long, value_name = "refine|scratch", requires = "photo")]
    pub sun_search: Option<sunsky_render::sun_search::SunSearchMode>,
    /// Plain least squares for the estimate (default: robust).
    #[arg(long)]
    pub plain: bool,
    /// Print metrics.json on stdout instead of the summary.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub device: DeviceArgs,
}

/// The object the flags name: kind, centre, radius and albedo (defaults: the scene's spot, a
/// grey sphere). Shared by `insert` and `twin`.
pub(super) fn object_choice(
    scene: &sunsky_io::scene::Scene,
    o: &ObjectArgs,
) -> Result<(sunsky_render::insert::ObjectKind, Vec3, f32, [f32; 3])> {
    use sunsky_render::insert::ObjectKind;
    let spot = scene.object_spot();
    let at = match o.at.as_deref() {
        Some(s) => Vec3::from(parse_triple(s, "--at")?),
        None => spot.position,
    };
    let radius = o.radius.unwrap_or(spot.radius);
    if !(radius.is_finite() && radius > 0.0) {
        bail!("--radius {radius}: must be finite and > 0");
    }
    let albedo = parse_triple(&o.albedo, "--albedo")?;
    if albedo.iter().any(|a| !(0.0..=1.0).contains(a)) {
        bail!("--albedo {albedo:?}: must be linear reflectance in [0, 1]");
    }
    let kind = if o.object == "sphere" {
        ObjectKind::Sphere
    } else {
        let p = PathBuf::from(&o.object);
        if !p.exists() {
            bail!("--object {}: no such OBJ file (or say `sphere`)", p.display());
        }
        ObjectKind::Obj(p)
    };
    Ok((kind, at, radius, albedo))
}

pub(super) fn insert(a: InsertArgs) -> Result<super::Outcome> {
    use sunsky_render::insert::{run, InsertSettings};
    let scene_path = a.scene.clone().unwrap_or_else(default_scene);
    let scene = load_scene(&scene_path)?;
    let (object, at, radius, albedo) = object_choice(&scene, &a.object)?;
    // Before any work: --out is writable and none of its files is an input.
    let mut inputs: Vec<(&str, &Path)> = vec![("the scene", scene_path.as_path())];
    inputs.extend(a.photo.as_deref().map(|p| ("--photo", p)));
    inputs.extend(a.truth.as_deref().map(|p| ("--truth", p)));
    if let sunsky_render::insert::ObjectKind::Obj(p) = &object {
        inputs.push(("--object", p.as_path()));
    }
    let mut outputs: Vec<&str> = if a.photo.is_some() {
        sunsky_render::photo::OUTPUT_FILES.to_vec()
    } else {
        sunsky_render::insert::OUTPUT_FILES.to_vec()
    };
    if a.photo.is_some() && a.calibration.may_fit_response() {
        outputs.extend(["response.png", "response.svg"]);
    }
    sunsky_io::output::check_outputs("--out", &a.out, &outputs, &inputs)?;
    let settings = InsertSettings {
        config: RenderConfig {
            width: a.width.unwrap_or(640),
            height: a.height.unwrap_or(480),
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
        estimate: sunsky_model::estimator::EstimateOptions {
            method: if a.plain {
                sunsky_model::estimator::Method::Plain
            } else {
                sunsky_model::estimator::Method::Robust
            },
            ..Default::default()
        },
    };
    // Before the device starts: bad settings fail fast.
    settings.check().map_err(flagged)?;
    if let Some(photo) = &a.photo {
        return insert_photo(&a, &scene, &scene_path, &settings, photo);
    }
    let core = start_device(&a.device)?;
    let t0 = Instant::now();
    let bar = if a.json || a.quiet { indicatif::ProgressBar::hidden() } else { indicatif::ProgressBar::new_spinner() };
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
        if m.fits.iter().any(|&f| f != sunsky_model::estimator::Fit::Both) {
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
        if m.status != "ok" {
            println!("status     {} (exit code {})", m.status, super::Outcome::of_status(&m.status).code());
        }
    }
    validation_clean(&core)?;
    Ok(super::Outcome::of_status(&m.status))
}

/// `insert --photo`: the composite into a photo, scored against `--truth` when given.
fn insert_photo(
    a: &InsertArgs,
    scene: &sunsky_io::scene::Scene,
    scene_path: &Path,
    settings: &sunsky_render::insert::InsertSettings,
    photo_path: &Path,
) -> Result<super::Outcome> {
    let photo = sunsky_io::photo::read_photo(photo_path, a.exposure)?;
    let truth = a.truth.as_ref().map(|t| sunsky_io::photo::read_photo(t, a.exposure)).transpose()?;
    say_orientation(photo_path, &photo);
    if let (Some(p), Some(t)) = (a.truth.as_deref(), truth.as_ref()) {
        say_orientation(p, t);
    }
    // The one request the C ABI fills too (`photo::PhotoRequest`).
    let request = sunsky_render::photo::PhotoRequest {
        config: a.sky.with_sun_visibility(settings.config.clone()),
        lights: settings.lights,
        footprint: a.footprint,
        bounce: a.bounce.settings(),
        sky: a.sky.sky,
        sun_search: a.sun_search,
        estimate: settings.estimate.clone(),
        cache: a.cache.dir().map(sunsky_render::photo::BakeCache::new),
        response: a.calibration.response(),
        material_gains: a.calibration.material_gains,
        shared_gains: None,
        pose_search: a.calibration.pose_search,
        calibrate: a.calibration.auto(),
        keep_response_samples: false,
    };
    // Before the device starts: the photo's size and the footprint (naming --photo and
    // --footprint, not --width), then the insertion's own settings at that size.
    let named = |e: sunsky_io::settings::SettingError| {
        anyhow::anyhow!("{} (the photo {} is {}x{})", e.for_flag(), photo_path.display(), photo.width, photo.height)
    };
    let config = request.config_for(&photo).map_err(named)?;
    let mut check = settings.clone();
    check.config = config;
    check.check().map_err(named)?;
    let object = sunsky_render::photo::PhotoObject {
        kind: settings.object.clone(),
        at: settings.at,
        radius: settings.radius,
        albedo: settings.albedo,
    };
    let core = start_device(&a.device)?;
    let t0 = Instant::now();
    let bar = photo_progress(a.json || a.quiet, "insert --photo");
    let res = request
        .insert(&core, scene, &object, &photo, truth.as_ref(), &mut photo_step(&bar))
        .with_context(|| format!("inserting into {} (scene {})", photo_path.display(), scene_path.display()))?;
    bar.finish_and_clear();
    let mut files = res.write(&a.out)?;
    if let Some(r) = &res.metrics.response {
        files.extend(plot_response(&a.out.join("response"), r)?);
    }
    let m = &res.metrics;
    if a.json {
        println!("{}", serde_json::to_string_pretty(m)?);
    } else {
        let db = |x: Option<f64>| x.map_or("exact/empty".to_string(), |x| format!("{x:.1} dB"));
        println!(
            "photo      {} ({}x{} {}), scene {} on {}, {:.1} s",
            photo_path.display(),
            photo.width,
            photo.height,
            photo.kind,
            scene.name,
            core.device_name,
            t0.elapsed().as_secs_f64()
        );
        println!(
            "estimate   La {:.4?}  Ld {:.4?}  status {}  (digital view {k}x{k} samples per photo pixel)",
            m.estimate.la,
            m.estimate.ld,
            m.status,
            k = m.footprint
        );
        if let Some(r) = &m.reason {
            println!("           {r}");
        }
        if m.bounces > 0 || m.bounces_reason.is_some() {
            let why = m.bounces_reason.as_ref().map_or(String::new(), |r| format!(" ({r})"));
            println!("bounces    {}{why}", m.bounces);
        }
        println!("sky        {} ({})", m.sky.chosen, m.sky.reason);
        if let Some(p) = &m.pose {
            println!("{}", pose_line(p));
        }
        if let Some(c) = &m.calibration {
            println!("{}", calibration_line(c));
        }
        println!("changed    {} pixels (the rest are the photo's, bit for bit)", m.changed_pixels);
        if let Some(t) = &m.truth {
            println!(
                "PSNR       object {}, shadow {}, object+shadow {}, image {}  ({} object px, {} shadow px) against --truth",
                db(t.psnr_db.object), db(t.psnr_db.shadow), db(t.psnr_db.object_and_shadow), db(t.psnr_db.image), t.pixels.object, t.pixels.shadow
            );
        }
        println!("wrote      {}", a.out.display());
        for f in &files {
            println!("           {}", f.strip_prefix(&a.out).unwrap_or(f).display());
        }
    }
    validation_clean(&core)?;
    Ok(super::Outcome::of_status(&m.status))
}
