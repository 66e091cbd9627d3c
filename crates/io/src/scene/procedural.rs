//! Procedural geometry and textures: the built-in shapes of the scene format, and the assets of
//! the thesis's four scenes (written to `scenes/assets/` as OBJ/MTL/PNG by `sunsky assets`, so
//! that the shipped scenes load through the ordinary OBJ path and no asset is downloaded).

use super::{Mesh, Vertex};
use glam::{Quat, Vec2, Vec3};
use std::fmt::Write as _;
use std::path::Path;

fn quad(mesh: &mut Mesh, p: [Vec3; 4], uv: [Vec2; 4]) {
    let n = (p[1] - p[0]).cross(p[3] - p[0]).normalize();
    let base = mesh.vertices.len() as u32;
    for i in 0..4 {
        mesh.vertices.push(Vertex { position: p[i].into(), normal: n.into(), uv: uv[i].into() });
    }
    mesh.indices.extend_from_slice(&[base, base + 1, base + 2, base, base + 2, base + 3]);
}

fn empty(name: &str) -> Mesh {
    Mesh { name: name.into(), vertices: vec![], indices: vec![], material: 0 }
}

/// Horizontal plane at y = 0, `w` along X and `d` along Z, facing +Y. UVs repeat every
/// `uv_scale` units so textures keep a physical size.
pub fn plane(w: f32, d: f32, uv_scale: f32) -> Mesh {
    let mut m = empty("plane");
    let (hw, hd) = (w * 0.5, d * 0.5);
    let s = uv_scale.max(1e-6);
    quad(
        &mut m,
        [Vec3::new(-hw, 0.0, hd), Vec3::new(hw, 0.0, hd), Vec3::new(hw, 0.0, -hd), Vec3::new(-hw, 0.0, -hd)],
        [
            Vec2::new(-hw / s, hd / s),
            Vec2::new(hw / s, hd / s),
            Vec2::new(hw / s, -hd / s),
            Vec2::new(-hw / s, -hd / s),
        ],
    );
    m
}

/// Axis-aligned box centred at `c` with full size `s`; UVs in world units / `uv_scale`.
pub fn add_box(mesh: &mut Mesh, c: Vec3, s: Vec3, rot: Quat, uv_scale: f32) {
    let h = s * 0.5;
    let k = uv_scale.max(1e-6);
    // Each face: centre offset axis, two in-plane axes (u, v) chosen so u x v = outward normal.
    let faces = [
        (Vec3::X, Vec3::NEG_Z, Vec3::Y),
        (Vec3::NEG_X, Vec3::Z, Vec3::Y),
        (Vec3::Y, Vec3::X, Vec3::NEG_Z),
        (Vec3::NEG_Y, Vec3::X, Vec3::Z),
        (Vec3::Z, Vec3::X, Vec3::Y),
        (Vec3::NEG_Z, Vec3::NEG_X, Vec3::Y),
    ];
    for (n, u, v) in faces {
        let fc = n * h;
        let eu = u * h;
        let ev = v * h;
        let (lu, lv) = (eu.length() * 2.0 / k, ev.length() * 2.0 / k);
        let corners = [fc - eu - ev, fc + eu - ev, fc + eu + ev, fc - eu + ev].map(|p| c + rot * p);
        quad(mesh, corners, [Vec2::new(0.0, lv), Vec2::new(lu, lv), Vec2::new(lu, 0.0), Vec2::new(0.0, 0.0)]);
    }
}

pub fn cuboid(s: Vec3, uv_scale: f32) -> Mesh {
    let mut m = empty("box");
    add_box(&mut m, Vec3::ZERO, s, Quat::IDENTITY, uv_scale);
    m
}

/// UV sphere of radius `r` centred at the origin, smooth normals.
pub fn sphere(r: f32, segments: u32) -> Mesh {
    let mut m = empty("sphere");
    let seg = segments.max(6);
    let rings = seg / 2;
    for j in 0..=rings {
        let t = j as f32 / rings as f32 * std::f32::consts::PI;
        for i in 0..=seg {
            let p = i as f32 / seg as f32 * std::f32::consts::TAU;
            let n = Vec3::new(t.sin() * p.cos(), t.cos(), t.sin() * p.sin());
            m.vertices.push(Vertex {
                position: (n * r).into(),
                normal: n.into(),
                uv: [i as f32 / seg as f32, j as f32 / rings as f32],
            });
        }
    }
    let row = seg + 1;
    for j in 0..rings {
        for i in 0..seg {
            let a = j * row + i;
            let b = a + row;
            m.indices.extend_from_slice(&[a, a + 1, b, a + 1, b + 1, b]);
        }
    }
    m
}

/// A surface of revolution around +Y through the profile points (radius, height), smooth normals.
fn lathe(mesh: &mut Mesh, profile: &[(f32, f32)], segments: u32, centre: Vec3) {
    let seg = segments.max(6);
    let base = mesh.vertices.len() as u32;
    for (k, &(r, y)) in profile.iter().enumerate() {
        // Profile tangent -> normal in the (radial, y) plane.
        let prev = profile[k.saturating_sub(1)];
        let next = profile[(k + 1).min(profile.len() - 1)];
        let (dr, dy) = (next.0 - prev.0, next.1 - prev.1);
        let nrm = Vec2::new(dy, -dr).normalize_or_zero();
        for i in 0..=seg {
            let a = i as f32 / seg as f32 * std::f32::consts::TAU;
            let (s, c) = a.sin_cos();
            let n = Vec3::new(nrm.x * c, nrm.y, nrm.x * s).normalize_or_zero();
            mesh.vertices.push(Vertex {
                position: (centre + Vec3::new(r * c, y, r * s)).into(),
                normal: n.into(),
                uv: [i as f32 / seg as f32 * 2.0, y * 1.5],
            });
        }
    }
    let row = seg + 1;
    for k in 0..profile.len() as u32 - 1 {
        for i in 0..seg {
            let a = base + k * row + i;
            let b = a + row;
            mesh.indices.extend_from_slice(&[a, b, a + 1, a + 1, b, b + 1]);
        }
    }
}

/// A wall (in the XY plane, thickness along Z) with rectangular holes: built as a grid of
/// blocks, leaving cells out. `holes` are (column, row) cells of a `cols` x `rows` grid.
pub fn wall_with_holes(w: f32, h: f32, t: f32, cols: u32, rows: u32, holes: &[(u32, u32)]) -> Mesh {
    let mut m = empty("wall_holes");
    let (cw, ch) = (w / cols as f32, h / rows as f32);
    for r in 0..rows {
        // Merge runs of solid cells in a row into one block: fewer triangles, no inner faces.
        let mut c = 0;
        while c < cols {
            if holes.contains(&(c, r)) {
                c += 1;
                continue;
            }
            let start = c;
            while c < cols && !holes.contains(&(c, r)) {
                c += 1;
            }
            let x0 = -w * 0.5 + start as f32 * cw;
            let x1 = -w * 0.5 + c as f32 * cw;
            let centre = Vec3::new((x0 + x1) * 0.5, (r as f32 + 0.5) * ch, 0.0);
            add_box(&mut m, centre, Vec3::new(x1 - x0, ch, t), Quat::IDENTITY, 1.0);
        }
    }
    m
}

/// A statue-like figure: plinth, lathed body (robe), shoulders, head, and two raised arms.
pub fn statue() -> Mesh {
    let mut m = empty("statue");
    add_box(&mut m, Vec3::new(0.0, 0.2, 0.0), Vec3::new(0.9, 0.4, 0.9), Quat::IDENTITY, 1.0);
    let body = [
        (0.0, 0.4),
        (0.34, 0.4),
        (0.36, 0.55),
        (0.30, 0.95),
        (0.22, 1.30),
        (0.26, 1.50),
        (0.30, 1.62),
        (0.12, 1.72),
        (0.08, 1.78),
        (0.0, 1.78),
    ];
    lathe(&mut m, &body, 48, Vec3::ZERO);
    let head = [(0.0, 1.76), (0.10, 1.80), (0.14, 1.90), (0.13, 2.00), (0.08, 2.07), (0.0, 2.09)];
    lathe(&mut m, &head, 32, Vec3::ZERO);
    // Arms: tilted boxes from the shoulders, one raised.
    add_box(&mut m, Vec3::new(0.38, 1.45, 0.0), Vec3::new(0.12, 0.55, 0.12), Quat::from_rotation_z(0.5), 1.0);
    add_box(&mut m, Vec3::new(-0.42, 1.72, 0.05), Vec3::new(0.12, 0.6, 0.12), Quat::from_rotation_z(-2.4), 1.0);
    m
}

/// A wall with a roof slab overhanging on the +Z side (the object spot lies under the roof).
pub fn wall_roof(w: f32, h: f32, t: f32, overhang: f32) -> Mesh {
    let mut m = empty("wall_roof");
    add_box(&mut m, Vec3::new(0.0, h * 0.5, 0.0), Vec3::new(w, h, t), Quat::IDENTITY, 1.0);
    let slab = 0.08;
    add_box(
        &mut m,
        Vec3::new(0.0, h + slab * 0.5, overhang * 0.5 - t * 0.5),
        Vec3::new(w * 0.8, slab, overhang + t),
        Quat::IDENTITY,
        1.0,
    );
    m
}

/// Deterministic pseudo-random numbers (an LCG), so assets are reproducible bit for bit.
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f32 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((self.0 >> 40) as f32) / (1u64 << 24) as f32
    }
}

/// A loose pile of bricks: a bottom layer, a second layer rotated, and a few scattered ones.
pub fn brick_pile() -> Mesh {
    let mut m = empty("bricks");
    let mut rng = Lcg(0x5eed_b41c);
    let s = Vec3::new(0.4, 0.13, 0.2);
    let mut layer_y = s.y * 0.5;
    for (layer, count) in [(0, 12), (1, 8), (2, 4)] {
        for i in 0..count {
            let row = i / 4;
            let col = i % 4;
            let x = (col as f32 - 1.5) * 0.44 * (1.0 - layer as f32 * 0.15) + (rng.next() - 0.5) * 0.04;
            let z = (row as f32 - (count / 4) as f32 * 0.5 + 0.5) * 0.24 + (rng.next() - 0.5) * 0.04;
            let yaw = (rng.next() - 0.5) * 0.25 + if layer == 1 { 0.12 } else { 0.0 };
            add_box(&mut m, Vec3::new(x, layer_y, z), s, Quat::from_rotation_y(yaw), 0.4);
        }
        layer_y += s.y;
    }
    for _ in 0..5 {
        let a = rng.next() * std::f32::consts::TAU;
        let r = 1.1 + rng.next() * 0.5;
        let tilt = Quat::from_rotation_y(rng.next() * 3.0) * Quat::from_rotation_x((rng.next() - 0.5) * 0.3);
        add_box(&mut m, Vec3::new(r * a.cos(), s.y * 0.5, r * a.sin()), s, tilt, 0.4);
    }
    m
}

/// Writes `mesh` as a Wavefront OBJ (positions, normals, UVs) that uses `material` from `mtl`.
pub fn write_obj(path: &Path, mesh: &Mesh, mtl_file: &str, material: &str) -> std::io::Result<()> {
    let mut s = String::new();
    let _ = writeln!(s, "# generated by `sunsky assets`: do not edit\nmtllib {mtl_file}\no {}", mesh.name);
    for v in &mesh.vertices {
        let _ = writeln!(s, "v {:.6} {:.6} {:.6}", v.position[0], v.position[1], v.position[2]);
    }
    for v in &mesh.vertices {
        let _ = writeln!(s, "vn {:.6} {:.6} {:.6}", v.normal[0], v.normal[1], v.normal[2]);
    }
    for v in &mesh.vertices {
        let _ = writeln!(s, "vt {:.6} {:.6}", v.uv[0], 1.0 - v.uv[1]);
    }
    let _ = writeln!(s, "usemtl {material}");
    for t in mesh.indices.chunks(3) {
        let (a, b, c) = (t[0] + 1, t[1] + 1, t[2] + 1);
        let _ = writeln!(s, "f {a}/{a}/{a} {b}/{b}/{b} {c}/{c}/{c}");
    }
    crate::output::write_file(path, s)
}

/// Procedural sRGB textures: (name, generator). 256x256, tileable.
pub fn texture_rgba(kind: &str, size: u32) -> Vec<u8> {
    let mut out = Vec::with_capacity((size * size * 4) as usize);
    let hash = |x: u32, y: u32, k: u32| -> f32 {
        let mut h = x.wrapping_mul(374761393) ^ y.wrapping_mul(668265263) ^ k.wrapping_mul(2246822519);
        h = (h ^ (h >> 13)).wrapping_mul(1274126177);
        ((h ^ (h >> 16)) & 0xffff) as f32 / 65535.0
    };
    for y in 0..size {
        for x in 0..size {
            let n = hash(x / 4, y / 4, 1) * 0.5 + hash(x, y, 2) * 0.5;
            let rgb: [f32; 3] = match kind {
                // Bricks: 4 courses, offset every other one, mortar lines.
                "brick" => {
                    let course = y * 8 / size;
                    let off = if course.is_multiple_of(2) { 0 } else { size / 8 };
                    let bx = (x + off) % (size / 4);
                    let by = y % (size / 8);
                    if bx < 4 || by < 4 {
                        [0.75, 0.73, 0.70]
                    } else {
                        let b = 0.85 + 0.3 * hash((x + off) * 4 / size, course, 3);
                        [0.62 * b + 0.1 * n, 0.30 * b + 0.05 * n, 0.22 * b]
                    }
                }
                // Paving: grey-green checker of slabs with noise.
                "ground" => {
                    let cell = ((x * 4 / size) + (y * 4 / size)) % 2;
                    let base = if cell == 0 { [0.55, 0.56, 0.50] } else { [0.42, 0.46, 0.38] };
                    [base[0] * (0.8 + 0.4 * n), base[1] * (0.8 + 0.4 * n), base[2] * (0.8 + 0.4 * n)]
                }
                // Stone: warm grey with speckles and soft veins.
                _ => {
                    let vein = ((x as f32 * 0.05 + y as f32 * 0.03).sin() * 0.5 + 0.5) * 0.15;
                    let g = 0.7 + 0.25 * n - vein;
                    [g, g * 0.96, g * 0.9]
                }
            };
            for c in rgb {
                out.push((c.clamp(0.0, 1.0) * 255.0).round() as u8);
            }
            out.push(255);
        }
    }
    out
}

/// Writes every shipped asset into `dir` (normally `scenes/assets`).
pub fn write_assets(dir: &Path) -> std::io::Result<Vec<String>> {
    crate::output::create_dir_named(dir).map_err(|e| std::io::Error::other(format!("{e:#}")))?;
    let mut written = Vec::new();
    for tex in ["ground", "brick", "stone"] {
        let name = format!("{tex}.png");
        let px = texture_rgba(tex, 256);
        let png =
            crate::output::png_bytes(256, 256, &px, image::ExtendedColorType::Rgba8).map_err(std::io::Error::other)?;
        crate::output::write_file(&dir.join(&name), png)?;
        written.push(name);
    }
    let mtl = "\
# generated by `sunsky assets`: do not edit. Kd is linear reflectance, map_Kd an sRGB image.
newmtl brick
Kd 1.0 1.0 1.0
map_Kd brick.png

newmtl stone
Kd 1.0 1.0 1.0
map_Kd stone.png

newmtl plaster
Kd 0.80 0.78 0.74

newmtl ground
Kd 1.0 1.0 1.0
map_Kd ground.png
";
    crate::output::write_file(&dir.join("materials.mtl"), mtl)?;
    written.push("materials.mtl".into());
    let holes = [(1, 1), (4, 1), (2, 3), (3, 3), (5, 4), (0, 4)];
    let meshes: [(&str, Mesh, &str); 4] = [
        ("wall_holes.obj", wall_with_holes(4.0, 2.4, 0.2, 6, 6, &holes), "brick"),
        ("statue.obj", statue(), "stone"),
        ("wall_roof.obj", wall_roof(4.0, 2.2, 0.2, 1.4), "plaster"),
        ("bricks.obj", brick_pile(), "brick"),
    ];
    for (file, mesh, mat) in meshes {
        write_obj(&dir.join(file), &mesh, "materials.mtl", mat)?;
        written.push(file.into());
    }
    Ok(written)
}
