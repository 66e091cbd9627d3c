//! The digital twin written for an external renderer (`sunsky twin`, format `sunsky-twin/1`):
//! the scene as sunsky loaded it, in world space, so that a path tracer renders exactly what
//! sunsky's own views see. `tools/mitsuba_reference.py` reads it (docs/path-traced-reference.md).
//!
//! A folder with `twin.json` (camera, sun, sky, one entry per mesh), one binary little-endian
//! PLY per mesh (positions, normals, uv as sunsky samples them: v = 0 is the texture's top
//! row) and, per textured mesh, its texture as linear RGB float EXR with the material colour
//! multiplied in (sunsky multiplies the two as well; bilinear filtering commutes with it). The
//! inserted object is one more mesh, marked `"object": true`.
//!
//! A leaf module: CPU data only.

use crate::output::{create_dir_named, write_file_named};
use crate::scene::{Mesh, Scene};
use anyhow::Result;
use serde::Serialize;
use std::path::{Path, PathBuf};
use sunsky_model::colour::srgb_decode;

pub const FORMAT: &str = "sunsky-twin/1";

#[derive(Serialize)]
struct TwinCamera {
    position: [f32; 3],
    look_at: [f32; 3],
    up: [f32; 3],
    fov_y_deg: f32,
}

#[derive(Serialize)]
struct TwinMesh {
    name: String,
    ply: String,
    /// Linear diffuse reflectance (applies where `texture` is null).
    colour: [f32; 3],
    /// Linear RGB EXR, the colour multiplied in.
    texture: Option<String>,
    object: bool,
}

#[derive(Serialize)]
struct TwinFile {
    format: &'static str,
    scene: String,
    camera: TwinCamera,
    /// Unit vector towards the sun.
    sun_direction: [f32; 3],
    /// Ld and La of the scene file (a path tracer may render unit emitters instead and combine).
    sun_irradiance: [f32; 3],
    sky_irradiance: [f32; 3],
    /// The world's up: the sky is the hemisphere around it.
    up: [f32; 3],
    /// [K, F]: the sun and sky are frame K of the evaluation's F-frame day cycle.
    #[serde(skip_serializing_if = "Option::is_none")]
    day_cycle: Option<[u64; 2]>,
    meshes: Vec<TwinMesh>,
}

/// A binary little-endian PLY of `mesh` (float x y z nx ny nz u v; uchar-int faces).
pub fn ply_bytes(mesh: &Mesh) -> Vec<u8> {
    let header = format!(
        "ply\nformat binary_little_endian 1.0\ncomment sunsky twin mesh {}\nelement vertex {}\n\
         property float x\nproperty float y\nproperty float z\n\
         property float nx\nproperty float ny\nproperty float nz\n\
         property float u\nproperty float v\n\
         element face {}\nproperty list uchar int vertex_indices\nend_header\n",
        mesh.name.replace(['\n', '\r'], " "),
        mesh.vertices.len(),
        mesh.indices.len() / 3
    );
    let mut b = header.into_bytes();
    for v in &mesh.vertices {
        for x in v.position.iter().chain(&v.normal).chain(&v.uv) {
            b.extend_from_slice(&x.to_le_bytes());
        }
    }
    for t in mesh.indices.chunks_exact(3) {
        b.push(3);
        for &i in t {
            b.extend_from_slice(&(i as i32).to_le_bytes());
        }
    }
    b
}

/// Writes `scene` (and `object`, a mesh in world space with its linear albedo) into `out` as a
/// `sunsky-twin/1` folder; returns the files written.
/// Every file `write_twin` may write for `scene` (a superset: a texture name for each mesh),
/// for `output::check_outputs`.
pub fn output_names(scene: &Scene) -> Vec<String> {
    let mut names = vec!["twin.json".to_string(), "object.ply".to_string()];
    for i in 0..scene.meshes.len() {
        names.push(format!("mesh_{i}.ply"));
        names.push(format!("texture_{i}.exr"));
    }
    names
}

pub fn write_twin(
    scene: &Scene,
    object: Option<(&Mesh, [f32; 3])>,
    day_cycle: Option<[u64; 2]>,
    out: &Path,
) -> Result<Vec<PathBuf>> {
    create_dir_named(out)?;
    let mut files = vec![];
    let mut meshes = vec![];
    for (i, m) in scene.meshes.iter().enumerate() {
        let mat = &scene.materials[m.material];
        let ply = format!("mesh_{i}.ply");
        write_file_named(&out.join(&ply), ply_bytes(m))?;
        files.push(out.join(&ply));
        let texture = match &mat.texture {
            None => None,
            Some(t) => {
                let name = format!("texture_{i}.exr");
                let px: Vec<[f32; 3]> = t
                    .rgba8_srgb
                    .chunks_exact(4)
                    .map(|p| std::array::from_fn(|k| srgb_decode(p[k] as f32 / 255.0) * mat.colour[k]))
                    .collect();
                crate::capture::write_exr_rgb(&out.join(&name), t.width, t.height, &px)?;
                files.push(out.join(&name));
                Some(name)
            }
        };
        meshes.push(TwinMesh { name: m.name.clone(), ply, colour: mat.colour, texture, object: false });
    }
    if let Some((m, albedo)) = object {
        let ply = "object.ply".to_string();
        write_file_named(&out.join(&ply), ply_bytes(m))?;
        files.push(out.join(&ply));
        meshes.push(TwinMesh { name: "inserted object".into(), ply, colour: albedo, texture: None, object: true });
    }
    let c = &scene.camera;
    let twin = TwinFile {
        format: FORMAT,
        scene: scene.name.clone(),
        camera: TwinCamera {
            position: c.position.into(),
            look_at: c.look_at.into(),
            up: c.up.into(),
            fov_y_deg: c.fov_y_deg,
        },
        sun_direction: scene.sun_direction.normalize().into(),
        sun_irradiance: scene.light.ld,
        sky_irradiance: scene.light.la,
        up: sunsky_model::model::UP.into(),
        day_cycle,
        meshes,
    };
    let json = out.join("twin.json");
    write_file_named(&json, serde_json::to_string_pretty(&twin)?)?;
    files.push(json);
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Vertex;

    #[test]
    fn ply_layout() {
        let v = Vertex { position: [1.0, 2.0, 3.0], normal: [0.0, 1.0, 0.0], uv: [0.5, 0.25] };
        let m = Mesh { name: "t".into(), vertices: vec![v; 3], indices: vec![0, 1, 2], material: 0 };
        let b = ply_bytes(&m);
        let end = b.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
        assert_eq!(b.len() - end, 3 * 32 + 1 + 12);
        assert_eq!(f32::from_le_bytes(b[end + 28..end + 32].try_into().unwrap()), 0.25);
        assert_eq!(b[end + 96], 3);
    }
}
