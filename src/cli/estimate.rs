//! `sunsky estimate`: La and Ld from a capture folder (or the thesis layout, or a photo as the radiance).

use super::common::*;

#[derive(Args, Debug)]
pub struct EstimateArgs {
    /// A sunsky-capture/1 folder, or a folder in the thesis's layout (albedoTex.png, radianceTex.png,
    /// NormalTex.png, ShadowTex.png, AmbientOcclsionTex.png; needs --sun-dir); with --photo, the
    /// scene file (TOML) whose twin the photo shows.
    pub dir: PathBuf,
    /// Photo mode: this camera image (OpenEXR linear RGB, or PNG/JPEG sRGB), registered to the
    /// scene's camera, is the camera view; the digital view is rendered at its size. Give it
    /// more than once, or a folder (its .exr, .png, .jpg, .jpeg files, in name order), for many
    /// photos of one twin in one run: the twin's part is rendered once, and --json prints one
    /// line per photo.
    #[arg(long, value_name = "FILE|DIR", conflicts_with_all = ["radiance", "linear", "srgb", "sun_dir"])]
    pub photo: Vec<PathBuf>,
    /// Photo mode: hemisphere lights of the digital view.
    #[arg(long, value_name = "N", default_value_t = 256, allow_hyphen_values = true)]
    pub lights: u32,
    /// Photo mode: the estimate's digital view takes K x K samples per photo pixel,
    /// box-averaged, as a camera pixel integrates its footprint (auto: 4, fewer for photos
    /// over 512x512, at most 2048x2048 samples; 1: one pixel-centre sample, for images that were
    /// point-sampled, as sunsky's own camera view is).
    #[arg(long, value_name = "K|auto", default_value = "auto", requires = "photo", allow_hyphen_values = true)]
    pub footprint: sunsky_render::photo::Footprint,
    #[command(flatten)]
    pub bounce: super::insert::BounceArgs,
    #[command(flatten)]
    pub sky: super::insert::SkyArgs,
    #[command(flatten)]
    pub cache: super::insert::CacheArgs,
    #[command(flatten)]
    pub calibration: super::insert::CalibrationArgs,
    /// Photo mode: draw the curve the photo was read through (any --response but srgb) into
    /// FILE.png and FILE.svg; with many photos, FILE-<photo's name>. The curve is also in the
    /// JSON's `response`.
    #[arg(long, value_name = "FILE", requires = "photo")]
    pub response_plot: Option<PathBuf>,
    /// Photo mode, two photos or more of one camera (other hours, other exposures): fit one
    /// camera response to all of them, each photo with its own light, and read each through
    /// it (the JSON's `response.mode` is `shared`). Each photo's codes pin the curve where the
    /// others only extrapolate it. Costs a first pass over the photos (`--response auto` on
    /// each); not with --response srgb|linear|FILE.
    #[arg(long, requires = "photo")]
    pub share_response: bool,
    /// Photo mode, two photos or more of one twin (other hours, other exposures): fit one
    /// colour gain per material and channel to all of them, each photo with its own light,
    /// and estimate each photo's light on the twin's colours times those gains (the JSON's
    /// `materials.shared`, with each photo's own gains beside). Costs a pass over the photos
    /// with --material-gains first (two with --share-response).
    #[arg(long, requires = "photo")]
    pub share_materials: bool,
    /// Photo mode, with --material-gains (or where --calibrate auto chooses the materials):
    /// write the calibrated twin (sunsky-twin/1, as `sunsky twin` writes it: the scene with its
    /// material colours times the gains) into DIR.
    #[arg(long, value_name = "DIR", requires = "photo")]
    pub write_twin: Option<PathBuf>,
    /// Photo mode: shadow-map resolution of the digital view.
    #[arg(long, value_name = "R", default_value_t = 1024, allow_hyphen_values = true)]
    pub shadow_res: u32,
    /// Find the sun from the shadows (the fit's residual as the score): `refine` searches a
    /// 20-degree cone around the given sun (a clock or heading error), `scratch` the whole
    /// sky. The estimate then uses the direction found; where the shadows do not determine it,
    /// the status says so. Needs the twin: photo mode has it; a capture folder needs --scene.
    #[arg(long, value_name = "refine|scratch")]
    pub sun_search: Option<sunsky_render::sun_search::SunSearchMode>,
    /// A capture folder's twin, for --sun-search (the scene file whose camera the capture was
    /// rendered from): the search renders its sun shadow at each candidate, and the capture's
    /// `s` is replaced by the twin's at the sun found.
    #[arg(long, value_name = "FILE", requires = "sun_search", conflicts_with = "photo")]
    pub scene: Option<PathBuf>,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
    /// No progress on the terminal (photo mode).
    #[arg(long)]
    pub quiet: bool,
    /// Robust fit (IRLS: Huber, then Tukey's biweight), resisting pixels the model does not explain [default].
    #[arg(long, conflicts_with = "plain")]
    pub robust: bool,
    /// Plain least squares.
    #[arg(long)]
    pub plain: bool,
    /// Sun direction x,y,z towards the sun (required for the thesis layout; overrides capture.json).
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub sun_dir: Option<String>,
    /// Use this camera image as the radiance (EXR linear, or PNG decoded as sRGB unless --linear).
    #[arg(long, value_name = "FILE")]
    pub radiance: Option<PathBuf>,
    /// Exposure of the camera image: radiance = image value / exposure.
    #[arg(long, default_value = "1", allow_hyphen_values = true, value_parser = sunsky_io::photo::parse_exposure)]
    pub exposure: f32,
    /// PNG colour data is linear (no sRGB decoding).
    #[arg(long, conflicts_with = "srgb")]
    pub linear: bool,
    /// Thesis layout: decode its PNG colours as sRGB (default: value/255, as the thesis read them).
    #[arg(long)]
    pub srgb: bool,
    /// Albedo below this (per channel) makes a pixel unusable.
    #[arg(long, default_value_t = 0.02, allow_hyphen_values = true)]
    pub albedo_floor: f32,
    /// Drop pixels at sun-shadow boundaries (where shadow maps and the camera disagree most).
    #[arg(long)]
    pub drop_shadow_edges: bool,
    /// Worker threads (0: all cores).
    #[arg(long, default_value_t = 0, allow_hyphen_values = true)]
    pub threads: usize,
    #[command(flatten)]
    pub device: DeviceArgs,
}

/// Photo mode's request from the flags (`photo::PhotoRequest`, which the C ABI fills too).
fn photo_request(
    a: &EstimateArgs,
    opts: &sunsky_model::estimator::EstimateOptions,
) -> sunsky_render::photo::PhotoRequest {
    let d = sunsky_render::photo::PhotoRequest::default();
    sunsky_render::photo::PhotoRequest {
        config: a.sky.with_sun_visibility(RenderConfig {
            shadow_res: a.shadow_res,
            ref_shadow_res: a.shadow_res,
            ..d.config
        }),
        lights: a.lights,
        footprint: a.footprint,
        bounce: a.bounce.settings(),
        sky: a.sky.sky,
        sun_search: a.sun_search,
        estimate: opts.clone(),
        // Photo mode's session gives it (`PhotoSession`).
        cache: None,
        response: a.calibration.response(),
        material_gains: a.calibration.material_gains,
        shared_gains: None,
        pose_search: a.calibration.pose_search,
        calibrate: a.calibration.auto(),
        // Set per pass (`--share-response`'s first keeps them).
        keep_response_samples: false,
    }
}

/// What the photos of one run share: the twin, the device and the twin-bake cache (in memory
/// at least: many photos render the twin's part once).
#[derive(Default)]
struct PhotoSession {
    scene: Option<sunsky_io::scene::Scene>,
    core: Option<std::sync::Arc<VulkanCore>>,
    cache: Option<sunsky_render::photo::BakeCache>,
    /// `--share-response`, `--share-materials`: how the next photo is estimated
    /// (`share::shared`); in the passes before the last with nothing written (`first_pass`).
    second: Option<super::share::Second>,
    first_pass: bool,
}

/// The photos `--photo` names: files as given, a folder's images in name order.
fn photo_list(given: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut out = vec![];
    for p in given {
        if !p.is_dir() {
            out.push(p.clone());
            continue;
        }
        let rd = std::fs::read_dir(p).with_context(|| format!("--photo {}: cannot list the folder", p.display()))?;
        let mut found: Vec<PathBuf> = rd
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|f| {
                let ext = f.extension().and_then(|x| x.to_str()).map(str::to_ascii_lowercase);
                f.is_file() && matches!(ext.as_deref(), Some("exr" | "png" | "jpg" | "jpeg"))
            })
            .collect();
        found.sort();
        if found.is_empty() {
            bail!("--photo {}: the folder holds no photo (.exr, .png, .jpg, .jpeg)", p.display());
        }
        out.extend(found);
    }
    Ok(out)
}

/// Photo mode: the estimate from the photo (`PhotoRequest::estimate`), with the device it ran on.
fn photo_estimate(
    a: &EstimateArgs,
    photo_path: &Path,
    opts: &sunsky_model::estimator::EstimateOptions,
    many: bool,
    session: &mut PhotoSession,
) -> Result<(std::sync::Arc<VulkanCore>, sunsky_render::photo::PhotoEstimate)> {
    let scene = match session.scene.take() {
        Some(s) => s,
        None => load_scene(&a.dir)?,
    };
    let scene = &*session.scene.insert(scene);
    check_lights("--lights", a.lights)?;
    let photo = sunsky_io::photo::read_photo(photo_path, a.exposure)?;
    say_orientation(photo_path, &photo);
    let mut request = photo_request(a, opts);
    request.cache = session.cache.clone();
    let mut refused = None;
    let ready = match session.second.take() {
        Some(super::share::Second::Through(pass)) => {
            if let Some(r) = pass.response {
                request.response = r;
            }
            request.material_gains |= pass.materials;
            request.shared_gains = pass.gains;
            refused = pass.refused;
            None
        }
        Some(super::share::Second::Own(found)) => Some(*found),
        None => None,
    };
    let first_pass = session.first_pass;
    request.keep_response_samples = first_pass && a.share_response;
    if a.response_plot.is_some() && !(a.calibration.may_fit_response() || a.share_response) {
        bail!(
            "--response-plot: the photo is read through the sRGB curve (--response srgb, or --calibrate none without --response); there is no other curve to plot"
        );
    }
    if a.response_plot.is_some() && photo.codes.is_none() {
        bail!(
            "--response-plot: {} is linear ({}): its values are radiance, with no camera response to plot",
            photo_path.display(),
            photo.kind
        );
    }
    if a.write_twin.is_some() && !(a.calibration.material_gains || a.share_materials) && a.calibration.auto().is_none()
    {
        bail!("--write-twin: no materials' gains to write (give --material-gains or --share-materials, or --calibrate auto)");
    }
    if let Some(dir) = &a.write_twin {
        // Before the device (and before a sharing run's first pass): the twin's folder is
        // writable and none of its files is an input.
        let mut names = sunsky_io::twin_export::output_names(scene);
        names.push(sunsky_io::scene::calibrated::SCENE_FILE.into());
        let inputs: Vec<(&str, &Path)> = vec![("the scene", a.dir.as_path()), ("--photo", photo_path)];
        sunsky_io::output::check_outputs(
            "--write-twin",
            dir,
            &names.iter().map(String::as_str).collect::<Vec<_>>(),
            &inputs,
        )?;
    }
    // Before the device starts: bad settings fail fast, naming the flag and the photo.
    request.config_for(&photo).map_err(|e| {
        anyhow::anyhow!("{} (the photo {} is {}x{})", e.for_flag(), photo_path.display(), photo.width, photo.height)
    })?;
    let core = match &session.core {
        Some(c) => c.clone(),
        None => session.core.insert(start_device(&a.device)?).clone(),
    };
    let what = if first_pass { "a pass before the last over" } else { "estimate --photo" };
    let bar = photo_progress(a.json || a.quiet, &format!("{what} {}", photo_path.display()));
    let found = match ready {
        Some(found) => Ok(found),
        None => request.estimate(&core, scene, &photo, &mut photo_step(&bar)),
    };
    bar.finish_and_clear();
    let mut found = found?;
    if let (Some(why), Some(r)) = (refused, found.response.as_mut()) {
        r.shared = Some(why);
    }
    // The passes before the last of --share-* write nothing: estimates for their fits' samples.
    if first_pass {
        return Ok((core, found));
    }
    if let (Some(dir), Some(m)) = (&a.write_twin, &found.materials) {
        let twin = sunsky_render::photo::calibrated_scene(&found.scene, &m.fit);
        let dir = match (many, photo_path.file_stem()) {
            (true, Some(name)) => dir.join(name),
            _ => dir.clone(),
        };
        sunsky_io::twin_export::write_twin(&twin, None, None, &dir)
            .with_context(|| format!("--write-twin {}", dir.display()))?;
        // The same twin as a scene file that every command, the study and the C ABI load.
        let gain = |i: usize| sunsky_render::photo::material_gain(&m.fit, i);
        sunsky_io::scene::calibrated::write_calibrated_scene(scene, &gain, &dir)
            .map_err(|e| anyhow::anyhow!("--write-twin {}: {e}", dir.display()))?;
        if !(a.json || a.quiet) {
            eprintln!("the calibrated twin: {}", dir.display());
        }
    }
    if a.write_twin.is_some() && found.materials.is_none() {
        eprintln!(
            "--write-twin: {}: --calibrate auto did not choose the materials' gains, so there is no calibrated twin to write (--material-gains fits them anyway)",
            photo_path.display()
        );
    }
    if let (Some(stem), Some(report)) = (&a.response_plot, &found.response) {
        let stem = match (many, photo_path.file_stem()) {
            (true, Some(name)) => {
                let mut s = stem.as_os_str().to_owned();
                s.push("-");
                s.push(name);
                PathBuf::from(s)
            }
            _ => stem.clone(),
        };
        let files = super::insert::plot_response(&stem, report)?;
        if !(a.json || a.quiet) {
            eprintln!(
                "the response curve: {}",
                files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>().join(", ")
            );
        }
    }
    Ok((core, found))
}

/// `--sun-search` on a capture folder with its twin (`--scene`): the search scores candidates on
/// the capture's own c and radiance, each with the twin's sun shadow; the capture's `s` and sun
/// then become the twin's at the sun found (where the shadows determine one).
fn folder_sun_search(
    a: &EstimateArgs,
    mode: sunsky_render::sun_search::SunSearchMode,
    scene_path: &Path,
    loaded: &mut sunsky_io::estimate_io::LoadedInput,
) -> Result<(std::sync::Arc<VulkanCore>, sunsky_render::sun_search::SunSearchResult)> {
    let mut scene = load_scene(scene_path)?;
    let c = &mut loaded.capture;
    if c.terms.is_some() {
        // Its sun's bounce light (bounce_sun.exr) was made for the capture's sun.
        bail!(
            "--sun-search: the capture {} carries bounce light (bounce_sky.exr, bounce_sun.exr) made for its own sun; search a capture without it",
            a.dir.display()
        );
    }
    let start = Vec3::from(c.meta.sun_direction);
    scene.sun_direction = start.normalize_or(Vec3::Y);
    let config = RenderConfig {
        width: c.width,
        height: c.height,
        shadow_res: a.shadow_res,
        ref_shadow_res: a.shadow_res,
        batch_layers: 32,
        ..Default::default()
    };
    config.check().map_err(|e| {
        anyhow::anyhow!("{} (the capture {} is {}x{})", e.for_flag(), a.dir.display(), c.width, c.height)
    })?;
    let core = start_device(&a.device)?;
    // The twin must show what the capture shows: their foregrounds agree (one light: s alone).
    let twin = |scene: &sunsky_io::scene::Scene| sunsky_render::photo::digital_view(&core, scene, &config, 1, 1, None);
    let (view, _) = twin(&scene)?;
    let n = c.radiance.len();
    let agree = (0..n).filter(|&i| view.is_foreground(i) == c.is_foreground(i)).count();
    if (agree as f64) < 0.98 * n as f64 {
        bail!(
            "--scene {}: its camera does not see what the capture {} shows ({:.1} % of the pixels agree on what is foreground; 98 % needed)",
            scene_path.display(),
            a.dir.display(),
            100.0 * agree as f64 / n.max(1) as f64
        );
    }
    let settings = sunsky_render::sun_search::SunSearchSettings::for_mode(mode, scene.sun_direction);
    let found = sunsky_render::sun_search::search(
        &core,
        &scene,
        &config,
        1,
        c,
        &c.radiance.clone(),
        loaded.clip_level,
        &settings,
        &mut |m| eprintln!("{m}"),
    )?;
    if found.determined {
        scene.sun_direction = Vec3::from(found.direction);
        let (at, _) = twin(&scene)?;
        c.sun_shadow = at.sun_shadow;
        c.meta.sun_direction = found.direction;
    }
    Ok((core, found))
}

pub(super) fn estimate(a: EstimateArgs) -> Result<super::Outcome> {
    let photos = photo_list(&a.photo)?;
    let mut session = PhotoSession {
        // Many photos keep the twin's part in memory even without a cache folder.
        cache: match a.cache.dir() {
            Some(d) if photos.len() > 1 => Some(sunsky_render::photo::BakeCache::new(d).remembering()),
            Some(d) => Some(sunsky_render::photo::BakeCache::new(d)),
            None if photos.len() > 1 => Some(sunsky_render::photo::BakeCache::in_memory()),
            None => None,
        },
        ..Default::default()
    };
    let share = super::share::Share { response: a.share_response, materials: a.share_materials };
    if share.response || share.materials {
        super::share::check(share, a.calibration.response.as_ref(), photos.len())?;
    }
    if photos.len() <= 1 {
        return estimate_one(&a, photos.first().map(PathBuf::as_path), false, &mut session);
    }
    let mut shared = if share.response || share.materials {
        let opts = photo_options(&a)?;
        let found = super::share::shared(&photos, share, &mut |p, pass| {
            // A pass before the last: nothing written.
            session.first_pass = true;
            session.second = Some(super::share::Second::Through(Box::new(pass)));
            let found = photo_estimate(&a, p, &opts, true, &mut session).map(|(_, found)| found);
            session.first_pass = false;
            found
        });
        found?.into_iter()
    } else {
        Vec::new().into_iter()
    };
    // Many photos: each is estimated and printed whatever the others do; the exit code is the
    // worst status, or an error naming the photos that failed.
    let mut worst = super::Outcome::Done;
    let mut failed = vec![];
    for p in &photos {
        session.second = shared.next();
        match estimate_one(&a, Some(p), true, &mut session) {
            Ok(o) => worst = worst.max(o),
            Err(e) => {
                if a.json {
                    println!("{}", serde_json::json!({ "photo": p, "error": format!("{e:#}") }));
                }
                eprintln!("error: {}: {e:#}", p.display());
                failed.push(p.display().to_string());
            }
        }
    }
    if !failed.is_empty() {
        bail!("{} of {} photos failed: {}", failed.len(), photos.len(), failed.join(", "));
    }
    Ok(worst)
}

/// The fit's options from the flags (the clip level comes with the input: `loaded`).
fn photo_options(a: &EstimateArgs) -> Result<sunsky_model::estimator::EstimateOptions> {
    use sunsky_model::estimator::{EstimateOptions, Method};
    if !(a.exposure.is_finite() && a.exposure > 0.0) {
        bail!("--exposure {}: must be finite and > 0", a.exposure);
    }
    if !(a.albedo_floor.is_finite() && (0.0..1.0).contains(&a.albedo_floor)) {
        bail!("--albedo-floor {}: must be in [0, 1)", a.albedo_floor);
    }
    Ok(EstimateOptions {
        method: if a.plain { Method::Plain } else { Method::Robust },
        albedo_floor: a.albedo_floor,
        drop_shadow_edges: a.drop_shadow_edges,
        threads: a.threads,
        ..Default::default()
    })
}

/// One estimate: from a capture folder (`photo` None) or a photo of the twin; `many`: one of
/// several photos (JSON on one line, with the photo's path; a header line before the table).
fn estimate_one(
    a: &EstimateArgs,
    photo: Option<&Path>,
    many: bool,
    session: &mut PhotoSession,
) -> Result<super::Outcome> {
    use sunsky_model::estimator::EstimateOptions;
    let sun_dir = match &a.sun_dir {
        Some(s) => {
            let v = sunsky_model::model::unit_direction(parse_triple(s, "--sun-dir")?)
                .with_context(|| format!("--sun-dir '{s}': must be non-zero"))?;
            Some(v.to_array())
        }
        None => None,
    };
    if a.sun_search.is_some() && photo.is_none() && a.scene.is_none() {
        bail!("--sun-search needs the twin: use --photo (photo mode), or name a capture folder's scene file with --scene S.toml");
    }
    let opts = photo_options(a)?;
    // Photo mode: the whole request (the sun, the sky, the digital view, the check, the fit);
    // a folder: its estimate, after a sun search with its twin when asked.
    let t0 = Instant::now();
    let context = || format!("estimating from {}", a.dir.display());
    let (loaded, photo_mode, fit, folder_search) = match photo {
        Some(photo) => {
            let (core, found) = photo_estimate(a, photo, &opts, many, session).with_context(context)?;
            let fit = sunsky_render::photo::BounceFit {
                estimate: found.estimate.clone(),
                bounces: found.bounces,
                choice: found.bounce_choice.clone(),
            };
            let loaded = sunsky_io::estimate_io::LoadedInput {
                capture: found.capture.clone(),
                clip_level: None,
                layout: "photo",
            };
            (loaded, Some((core, found)), fit, None)
        }
        None => {
            let io = sunsky_io::estimate_io::InputOptions {
                sun_dir,
                radiance: a.radiance.clone(),
                exposure: a.exposure,
                linear: a.linear,
                srgb: a.srgb,
            };
            let mut loaded = sunsky_io::estimate_io::load(&a.dir, &io)?;
            let folder_search = match (a.sun_search, &a.scene) {
                (Some(mode), Some(scene)) => Some(folder_sun_search(a, mode, scene, &mut loaded)?),
                _ => None,
            };
            let opts = EstimateOptions { clip_level: loaded.clip_level, ..opts.clone() };
            let mut fit =
                sunsky_render::photo::fit_bounces(&loaded.capture.estimate_input(), &[], a.bounce.bounces, &opts)
                    .with_context(context)?;
            if let Some((_, found)) = &folder_search {
                found.flag(&mut fit.estimate);
            }
            (loaded, None, fit, folder_search)
        }
    };
    let c = &loaded.capture;
    // A folder with bounce_sky.exr / bounce_sun.exr: the fit used them (`Capture::terms`).
    let capture_terms = photo_mode.is_none() && c.terms.is_some();
    let footprint = photo_mode.as_ref().map(|(_, m)| m.footprint);
    let sun_search =
        photo_mode.as_ref().and_then(|(_, m)| m.sun_search.as_ref()).or(folder_search.as_ref().map(|f| &f.1));
    let (est, bounces, choice) = (fit.estimate, fit.bounces, fit.choice);
    let ms = t0.elapsed().as_secs_f64() * 1e3;
    // With bounce light, the engine light's SH is a light probe at the scene's [object] spot
    // (the sky as it sees it and the light the twin reflects onto it); else the open sky.
    let probe = match &photo_mode {
        Some((core, m)) if a.json && bounces > 0 => {
            Some(sunsky_render::photo::engine_probe(core, &m.scene, a.bounce.settings(), bounces)?)
        }
        _ => None,
    };
    let truth = c.meta.truth;
    let rel = |e: [Option<f64>; 3], t: [f32; 3]| -> [Option<f64>; 3] {
        std::array::from_fn(|k| e[k].map(|x| (x - t[k] as f64).abs() / (t[k] as f64).abs().max(1e-9)))
    };
    if a.json {
        let (la, ld) = (est.la().map(|v| v.unwrap_or(0.0) as f32), est.ld().map(|v| v.unwrap_or(0.0) as f32));
        let (sun, up) = (Vec3::from(c.meta.sun_direction), c.meta.up.map_or(Vec3::Y, Vec3::from));
        // The sky model the estimate used (uniform outside photo mode).
        let sky = photo_mode.as_ref().map_or(sunsky_model::sky::SkyModel::Uniform, |(_, m)| m.scene.sky);
        let engine = match &probe {
            Some(p) => sunsky_model::engine_light::EngineLight::with_probe(la, ld, sun, up, p, sky, sun),
            None => sunsky_model::engine_light::EngineLight::with_sky(la, ld, sun, up, sky, sun),
        };
        let ch = &est.channels;
        let pick = |f: fn(&sunsky_model::estimator::ChannelEstimate) -> Option<f64>| [f(&ch[0]), f(&ch[1]), f(&ch[2])];
        let mut j = serde_json::json!({
            "La": est.la(),
            "Ld": est.ld(),
            "La_stderr": pick(|c| c.la_stderr),
            "Ld_stderr": pick(|c| c.ld_stderr),
            "residual_rms": pick(|c| c.residual_rms),
            // The misfit check: how far La/Ld move when a bounce-light column joins the fit.
            "misfit_shift": pick(|c| c.misfit_shift),
            // Photo mode's discretization check: |La - La of the digital view with every
            // discretization halved| (in La_stderr already); null without the check.
            // --sun-search: the direction found, its uncertainty and the candidates it took.
            "sun_direction": c.meta.sun_direction,
            "sun_search": sun_search,
            "La_discretization": pick(|c| c.la_discretization),
            "Ld_discretization": pick(|c| c.ld_discretization),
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
            // Photo mode: samples per side of a photo pixel in the digital view (--footprint).
            "footprint": footprint,
            // Photo mode: bounces of light off the twin in the model's columns (0: none); null
            // for a capture that brings its own bounce light (its count is not recorded).
            "bounces": if capture_terms { None } else { Some(bounces) },
            // Where the model's bounce light came from: "none", "photo mode" or "capture"
            // (bounce_sky.exr and bounce_sun.exr of the folder).
            "bounce_light": if capture_terms { "capture" } else if bounces > 0 { "photo mode" } else { "none" },
            "bounces_choice": choice,
            // Photo mode: the sky's shape in the model (--sky) and why; null otherwise.
            "sky": photo_mode.as_ref().map(|(_, m)| &m.sky),
            "solve_ms": ms,
            // Photo mode: wall ms of each phase (sunsky_render::timings); null otherwise.
            "timings": photo_mode.as_ref().map(|(_, m)| &m.timings),
            // Photo mode: what the twin-bake cache did (each entry: hit, miss or corrupt).
            "cache": photo_mode.as_ref().map(|(_, m)| &m.cache),
            // Photo mode with --response auto: the fitted curve and the light through sRGB.
            "response": photo_mode.as_ref().and_then(|(_, m)| m.response.as_ref()),
            // Photo mode with --material-gains: each material's gains and the light before.
            "materials": photo_mode.as_ref().and_then(|(_, m)| m.materials.as_ref()),
            // Photo mode with --pose-search: the camera's correction and its standard errors.
            "pose": photo_mode.as_ref().and_then(|(_, m)| m.pose.as_ref()),
            // Photo mode with --calibrate auto: the calibrations compared, chosen, and why.
            "calibration": photo_mode.as_ref().and_then(|(_, m)| m.calibration.as_ref()),
            // The estimate as AR engines take light (terms not estimated as 0): see engine_light.
            "engine": engine,
            // What the engine light's SH holds: the open sky, or a probe at the [object] spot.
            "engine_sh": if probe.is_some() { "probe at the [object] spot: sky as seen there + bounce light" } else { "open sky" },
        });
        if let Some(t) = &truth {
            j["truth"] = serde_json::json!({"La": t.la, "Ld": t.ld});
            j["relative_error"] = serde_json::json!({"La": rel(est.la(), t.la), "Ld": rel(est.ld(), t.ld)});
        }
        if many {
            j["photo"] = serde_json::json!(photo);
            println!("{}", serde_json::to_string(&j)?);
        } else {
            println!("{}", serde_json::to_string_pretty(&j)?);
        }
    } else {
        if let Some(p) = photo.filter(|_| many) {
            println!("== {}", p.display());
        }
        let fp = footprint.map_or(String::new(), |k| format!(", digital view {k}x{k} samples per pixel"));
        println!(
            "{} ({}x{}, {} layout{fp}), solved in {:.1} ms",
            a.dir.display(),
            c.width,
            c.height,
            loaded.layout,
            ms
        );
        println!("{est}");
        if capture_terms {
            println!("bounce light: the capture's own (bounce_sky.exr, bounce_sun.exr) in the model's columns");
        }
        match &choice {
            Some(c) if c.mode == "check" => {
                println!(
                    "bounce light: none in the model; the held-out residual prefers {} ({})",
                    c.preferred, c.reason
                )
            }
            Some(c) => println!("bounce light: {bounces} bounces ({})", c.reason),
            None if bounces > 0 => println!("bounce light: {bounces} bounces"),
            None => {}
        }
        if let Some((_, m)) = &photo_mode {
            println!("sky: {} ({})", m.sky.chosen, m.sky.reason);
            if let Some(p) = &m.pose {
                println!("{}", super::insert::pose_line(p).replacen("pose       ", "pose: ", 1));
            }
            if let Some(c) = &m.calibration {
                println!("calibrate: {}", c.line());
            }
        }
        if let Some(r) = sun_search {
            println!(
                "sun search: elevation {:.2}, azimuth {:.2} deg ({}), {} candidates ({} coarse){}",
                r.elevation_deg,
                r.azimuth_deg,
                r.uncertainty_deg.map_or("not determined".to_string(), |u| format!("+- {u:.2} deg")),
                r.candidates,
                r.candidates_coarse,
                r.moved_deg.map_or(String::new(), |m| format!(", {m:.2} deg from the scene's sun"))
            );
        }
        if let Some((_, m)) = &photo_mode {
            // The largest move of each term, relative, in the coarse view (in ±stderr already).
            let most = |d: fn(&sunsky_model::estimator::ChannelEstimate) -> (Option<f64>, Option<f64>)| {
                est.channels
                    .iter()
                    .filter_map(|c| d(c).0.zip(d(c).1))
                    .map(|(d, v)| d / v.abs().max(1e-12))
                    .reduce(f64::max)
                    .map_or("n/a".to_string(), |x| format!("{:.2} %", 100.0 * x))
            };
            match m.coarse {
                Some((lights, shadow_res)) => println!(
                    "discretization check: with {} lights and {}^2 shadow maps (half of each, bounce maps too) La moves {}, Ld {} (in ±stderr)",
                    lights,
                    shadow_res,
                    most(|c| (c.la_discretization, c.la)),
                    most(|c| (c.ld_discretization, c.ld)),
                ),
                None if a.bounce.settings().coarse_check => println!(
                    "discretization check: not applicable (halving the lights, shadow or bounce maps would go below a setting's minimum)"
                ),
                None => {}
            }
        }
        if let Some(t) = &truth {
            let f = |v: [Option<f64>; 3]| {
                v.map(|x| x.map_or("n/a".to_string(), |x| format!("{:.2}%", 100.0 * x))).join(" ")
            };
            println!("truth   La {:?}  Ld {:?}", t.la, t.ld);
            println!("rel.err La {}  Ld {}", f(rel(est.la(), t.la)), f(rel(est.ld(), t.ld)));
        }
    }
    if let Some((core, _)) = &photo_mode {
        validation_clean(core)?;
    }
    if let Some((core, _)) = &folder_search {
        validation_clean(core)?;
    }
    // The estimate is printed whatever its status; the exit code says the status too.
    Ok(super::Outcome::of_status(est.status()))
}
