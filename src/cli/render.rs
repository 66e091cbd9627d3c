//! `sunsky render`: the digital and camera views of a scene into a capture folder.

use super::common::*;

#[derive(Args, Debug)]
pub struct RenderArgs {
    /// Scene file (TOML). Default: scenes/wall_holes.toml.
    pub scene: Option<PathBuf>,
    /// Output capture folder (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Image width in pixels.
    #[arg(long, default_value_t = 640, allow_hyphen_values = true)]
    pub width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 480, allow_hyphen_values = true)]
    pub height: u32,
    /// Hemisphere lights of the digital view (default: the scene's `sky.lights`).
    #[arg(long, value_name = "N", allow_hyphen_values = true)]
    pub lights: Option<u32>,
    /// Shadow-map resolution of the digital view.
    #[arg(long, value_name = "R", default_value_t = 512, allow_hyphen_values = true)]
    pub shadow_res: u32,
    /// Hemisphere lights of the camera view (reference fidelity).
    #[arg(long, value_name = "M", default_value_t = 1024, allow_hyphen_values = true)]
    pub ref_lights: u32,
    /// Shadow-map resolution of the camera view (reference fidelity).
    #[arg(long, value_name = "R2", default_value_t = 1024, allow_hyphen_values = true)]
    pub ref_shadow_res: u32,
    /// Sun elevation above the horizon, degrees (overrides the scene).
    #[arg(long, value_name = "DEG", allow_hyphen_values = true)]
    pub sun_elevation: Option<f32>,
    /// Sun azimuth, degrees from +Z towards +X (overrides the scene; default 0 with --sun-elevation).
    #[arg(long, value_name = "DEG", allow_hyphen_values = true)]
    pub sun_azimuth: Option<f32>,
    /// Sun direction as x,y,z (towards the sun; overrides the scene).
    #[arg(long, value_name = "X,Y,Z", conflicts_with_all = ["sun_elevation", "sun_azimuth"], allow_hyphen_values = true)]
    pub sun_dir: Option<String>,
    /// Sky irradiance La as R,G,B (linear; overrides the scene).
    #[arg(long, value_name = "R,G,B", allow_hyphen_values = true)]
    pub la: Option<String>,
    /// Sun irradiance Ld as R,G,B (linear; overrides the scene).
    #[arg(long, value_name = "R,G,B", allow_hyphen_values = true)]
    pub ld: Option<String>,
    /// Hemisphere lights per batch (layers of the shadow-map array).
    #[arg(long, value_name = "L", default_value_t = 32, allow_hyphen_values = true)]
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

pub(super) fn render(a: RenderArgs) -> Result<()> {
    let scene_path = a.scene.clone().unwrap_or_else(default_scene);
    // Before any work: --out is writable and none of a capture's files is the scene file.
    sunsky_io::output::check_outputs(
        "--out",
        &a.out,
        &sunsky_io::capture::FOLDER_FILES,
        &[("the scene", &scene_path)],
    )?;
    let mut scene = load_scene(&scene_path)?;
    if let Some(n) = a.lights {
        check_lights("lights", n)?;
        scene.lights = n;
    }
    check_lights("ref_lights", a.ref_lights)?;
    if let Some(s) = &a.sun_dir {
        scene.sun_direction = sunsky_model::model::unit_direction(parse_triple(s, "--sun-dir")?)
            .with_context(|| format!("--sun-dir '{s}': must be non-zero"))?;
    } else if a.sun_elevation.is_some() || a.sun_azimuth.is_some() {
        let el = a.sun_elevation.unwrap_or_else(|| scene.sun_direction.y.clamp(-1.0, 1.0).asin().to_degrees());
        let az = a.sun_azimuth.unwrap_or(0.0);
        if !el.is_finite() || !(-90.0..=90.0).contains(&el) {
            bail!("--sun-elevation {el}: must be within [-90, 90] degrees");
        }
        sunsky_model::sun::check_azimuth(az as f64).map_err(|e| anyhow::anyhow!("--sun-azimuth: {e}"))?;
        scene.sun_direction = sun_direction_from_angles(el, az);
    }
    for (flag, val, slot) in [("--la", &a.la, &mut scene.light.la), ("--ld", &a.ld, &mut scene.light.ld)] {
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
    let mut params = FrameParams::from_scene(&scene, a.ref_lights);
    params.path = a.shadow_path;
    // Before the device starts: bad settings fail fast.
    config.check().map_err(flagged)?;
    params.check().map_err(flagged)?;
    let t0 = Instant::now();
    let core = start_device(&a.device)?;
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
    validation_clean(&core)
}
