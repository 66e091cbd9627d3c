//! Inputs the hardening cases of several harnesses share (docs/hardening.md is their index):
//! a capture made with the model itself, a minimal scene file, an OBJ/MTL pair.

use crate::test_meta;
use std::path::Path;
use sunsky_io::capture::Capture;
use sunsky_model::model;
use sunsky_model::Light;

/// A capture made with the model itself: walls and ground facing many ways, shadowed in bands,
/// with the light `la`, `ld` (so the estimate is exact) and `sun` (towards the sun).
pub fn synthetic(la: [f32; 3], ld: [f32; 3], sun: [f32; 3]) -> Capture {
    let (w, h) = (48u32, 32u32);
    let n = (w * h) as usize;
    let l = glam::Vec3::from(sun).normalize();
    let normals = [[0.0, 1.0, 0.0], [0.6, 0.8, 0.0], [0.0, 0.6, 0.8], [-0.6, 0.8, 0.0], [0.0, 0.0, 1.0]];
    let mut cap = Capture {
        width: w,
        height: h,
        radiance: vec![[0.0; 3]; n],
        albedo: vec![[0.0; 3]; n],
        normal: vec![[0.0; 3]; n],
        sun_shadow: vec![0.0; n],
        sky_visibility: vec![0.0; n],
        depth: vec![2.0; n],
        terms: None,
        material: vec![],
        meta: test_meta(w, h, l.into(), la, ld),
    };
    for i in 0..n {
        let (x, y) = (i as u32 % w, i as u32 / w);
        let nrm = normals[(x / 10) as usize % normals.len()];
        let rho = [0.2 + 0.6 * (x as f32 / w as f32), 0.5, 0.8 - 0.5 * (y as f32 / h as f32)];
        let s = if (x + 2 * y) % 7 < 3 { 0.0 } else { 1.0 };
        let c = 0.35 + 0.6 * (y as f32 / h as f32);
        let sun_term = model::sun_term(s, model::cos_incidence(nrm, l.into()), model::sun_up(l, model::UP));
        cap.normal[i] = nrm;
        cap.albedo[i] = rho;
        cap.sun_shadow[i] = s;
        cap.sky_visibility[i] = c;
        cap.radiance[i] = model::radiance_direct(rho, &Light::new(la, ld), c, sun_term);
    }
    cap
}

pub const SUN: [f32; 3] = [0.3, 0.8, 0.5];

pub const LA: [f32; 3] = [0.3, 0.35, 0.4];

pub const LD: [f32; 3] = [1.0, 0.85, 0.8];

/// A minimal scene file: one plane and one box (built-in shapes), named `name`.
pub fn scene_text(name: &str, sun_irradiance: &str) -> String {
    format!(
        "name = {name}\n[camera]\nposition = [0, 2, 6]\nlook_at = [0, 0.5, 0]\n[sun]\nelevation_deg = 40\n\
         irradiance = {sun_irradiance}\n[sky]\nirradiance = [0.3, 0.35, 0.4]\n\
         [[mesh]]\nshape = \"plane\"\nsize = [8, 8]\n[[mesh]]\nshape = \"box\"\nsize = [1, 1, 1]\ntranslate = [0, 0.5, 0]\n"
    )
}

pub fn parse_scene(text: &str, base: &Path) -> Result<sunsky_io::scene::Scene, String> {
    sunsky_io::scene::parse_scene_str(text, "hostile.toml", base).map_err(|e| e.to_string())
}

pub fn obj_scene(dir: &Path, obj: &str, mtl: &str) -> Result<sunsky_io::scene::Scene, String> {
    std::fs::write(dir.join("m.obj"), obj).unwrap();
    std::fs::write(dir.join("m.mtl"), mtl).unwrap();
    let text = scene_text("\"objtest\"", "[1, 1, 1]").replace("shape = \"box\"\nsize = [1, 1, 1]", "obj = \"m.obj\"");
    parse_scene(&text, dir)
}

pub const OBJ: &str =
    "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nvn 0 0 1\nusemtl red\nf 1/1/1 2/2/1 3/3/1\n";
pub const MTL: &str = "newmtl red\nKd 0.8 0.2 0.2\n";

/// The raw EXIF (TIFF) block of a file whose orientation tag says `value`.
pub fn exif_orientation(value: u16) -> Vec<u8> {
    let mut e = b"II*\0".to_vec();
    e.extend(8u32.to_le_bytes()); // the first IFD
    e.extend(1u16.to_le_bytes()); // one entry
    e.extend(0x0112u16.to_le_bytes()); // Orientation
    e.extend(3u16.to_le_bytes()); // SHORT
    e.extend(1u32.to_le_bytes());
    e.extend(value.to_le_bytes());
    e.extend([0, 0]);
    e.extend(0u32.to_le_bytes()); // no next IFD
    e
}
