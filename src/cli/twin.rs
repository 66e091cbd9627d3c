//! `sunsky twin`: the scene as sunsky sees it, for a path tracer (`twin_export`).

use super::*;

#[derive(Args, Debug)]
pub struct TwinArgs {
    /// Scene file (TOML). Default: scenes/wall_holes.toml.
    pub scene: Option<PathBuf>,
    /// Output folder: twin.json, mesh_K.ply, texture_K.exr, object.ply.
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
}

pub(super) fn twin(a: TwinArgs) -> Result<()> {
    let scene_path = a.scene.clone().unwrap_or_else(default_scene);
    let scene = load_scene(&scene_path)?;
    let (kind, at, radius, albedo) = insert::object_choice(&scene, &a.object, a.at.as_deref(), a.radius, &a.albedo)?;
    let mesh = crate::insert::object_mesh(&kind, at, radius)?;
    let files = crate::twin_export::write_twin(&scene, Some((&mesh, albedo)), &a.out)?;
    for f in files {
        println!("{}", f.display());
    }
    Ok(())
}
