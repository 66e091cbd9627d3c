//! `sunsky twin`: the scene as sunsky sees it, for a path tracer (`twin_export`).

use super::common::*;

#[derive(Args, Debug)]
pub struct TwinArgs {
    /// Scene file (TOML). Default: scenes/wall_holes.toml.
    pub scene: Option<PathBuf>,
    /// Output folder: twin.json, mesh_K.ply, texture_K.exr, object.ply.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    #[command(flatten)]
    pub object: super::insert::ObjectArgs,
    /// The sun and sky of frame K of the evaluation's day cycle (`sunsky eval`; with
    /// --day-frames) instead of the scene's.
    #[arg(long, value_name = "K")]
    pub day_frame: Option<u64>,
    /// Frames of that day cycle.
    #[arg(long, value_name = "F", default_value_t = 400)]
    pub day_frames: u32,
    /// Each material's colour off by up to this fraction per channel (a fixed pseudo-random
    /// draw, `sunsky_jobs::imperfect::colour_errors`): the world an imperfect twin stands for.
    #[arg(long, value_name = "FRACTION", allow_hyphen_values = true)]
    pub colour_errors: Option<f64>,
}

pub(super) fn twin(a: TwinArgs) -> Result<()> {
    let scene_path = a.scene.clone().unwrap_or_else(default_scene);
    let mut scene = load_scene(&scene_path)?;
    if let Some(k) = a.day_frame {
        if a.day_frames < 2 || k >= a.day_frames as u64 {
            bail!("--day-frame {k} --day-frames {}: need 2 or more frames and K below them", a.day_frames);
        }
        let thesis = sunsky_io::protocol::thesis::ThesisProtocols::embedded();
        let l = sunsky_jobs::eval::thesis_day_cycle(&thesis, a.day_frames).at(k);
        if l.sun_direction.y <= 0.0 {
            bail!("--day-frame {k}: the sun is below the horizon");
        }
        (scene.sun_direction, scene.light.la, scene.light.ld) = (l.sun_direction, l.light.la, l.light.ld);
    }
    if let Some(max) = a.colour_errors {
        if !(max.is_finite() && (0.0..1.0).contains(&max)) {
            bail!("--colour-errors {max}: must be a fraction in [0, 1)");
        }
        let errors = sunsky_jobs::imperfect::colour_errors(scene.materials.len(), max);
        for (m, g) in scene.materials.iter_mut().zip(errors) {
            (0..3).for_each(|k| m.colour[k] *= g[k] as f32);
        }
    }
    let (kind, at, radius, albedo) = super::insert::object_choice(&scene, &a.object)?;
    let names = sunsky_io::twin_export::output_names(&scene);
    let mut inputs: Vec<(&str, &Path)> = vec![("the scene", scene_path.as_path())];
    if let sunsky_render::insert::ObjectKind::Obj(p) = &kind {
        inputs.push(("--object", p.as_path()));
    }
    sunsky_io::output::check_outputs("--out", &a.out, &names.iter().map(String::as_str).collect::<Vec<_>>(), &inputs)?;
    let mesh = sunsky_render::insert::object_mesh(&kind, at, radius)?;
    let files = sunsky_io::twin_export::write_twin(
        &scene,
        Some((&mesh, albedo)),
        a.day_frame.map(|k| [k, a.day_frames as u64]),
        &a.out,
    )?;
    for f in files {
        println!("{}", f.display());
    }
    Ok(())
}
