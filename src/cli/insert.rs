//! `sunsky insert`: the whole job, object inserted and scored against the truth.

use super::*;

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
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub at: Option<String>,
    /// Object radius (default: the scene's [object] radius, else 0.3).
    #[arg(long, value_name = "R", allow_hyphen_values = true)]
    pub radius: Option<f32>,
    /// Object albedo R,G,B (linear).
    #[arg(long, value_name = "R,G,B", default_value = "0.8,0.8,0.8", allow_hyphen_values = true)]
    pub albedo: String,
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
    /// Image width in pixels.
    #[arg(long, default_value_t = 640, allow_hyphen_values = true)]
    pub width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 480, allow_hyphen_values = true)]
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

pub(super) fn insert(a: InsertArgs) -> Result<super::Outcome> {
    use crate::insert::{run, InsertSettings, ObjectKind};
    let scene_path = a.scene.clone().unwrap_or_else(default_scene);
    let scene = load_scene(&scene_path)?;
    let spot = scene.object_spot();
    let at = match &a.at {
        Some(s) => Vec3::from(parse_triple(s, "--at")?),
        None => spot.position,
    };
    let radius = a.radius.unwrap_or(spot.radius);
    let albedo = parse_triple(&a.albedo, "--albedo")?;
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
    // Before the device starts: bad settings fail fast.
    settings.check().map_err(flagged)?;
    let core = start_device(&a.device)?;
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
        if m.status != "ok" {
            println!("status     {} (exit code {})", m.status, super::Outcome::of_status(&m.status).code());
        }
    }
    validation_clean(&core)?;
    Ok(super::Outcome::of_status(&m.status))
}
