//! Scenes: the TOML scene format, OBJ/MTL meshes (tobj) with diffuse colour and texture (image),
//! built-in shapes, and the procedural assets of the thesis's scenes.
//!
//! A loaded `Scene` is plain CPU data in world space (transforms already applied), Y up.
//! Conventions (docs/scene-format.md): `Kd` colours are linear reflectance; textures are sRGB
//! images decoded to linear on the GPU (an `_SRGB` format); sun direction points to the sun.

pub mod calibrated;
pub mod file;
pub mod procedural;

use glam::{Mat3, Mat4, Vec3};
use std::path::PathBuf;

pub use file::{load_scene, parse_scene_str, SceneError, DEFAULT_LIGHTS, MAX_TEXTURE_SIZE};

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Vertex {
    pub position: [f32; 3],
    pub normal: [f32; 3],
    pub uv: [f32; 2],
}

/// An sRGB-encoded RGBA8 image, as read from disk.
#[derive(Clone, Debug)]
pub struct Texture {
    pub width: u32,
    pub height: u32,
    pub rgba8_srgb: Vec<u8>,
}

#[derive(Clone, Debug)]
pub struct Material {
    pub name: String,
    /// Linear diffuse reflectance, multiplied with the texture (if any).
    pub colour: [f32; 3],
    pub texture: Option<Texture>,
}

#[derive(Clone, Debug)]
pub struct Mesh {
    pub name: String,
    pub vertices: Vec<Vertex>,
    pub indices: Vec<u32>,
    pub material: usize,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub position: Vec3,
    pub look_at: Vec3,
    pub up: Vec3,
    pub fov_y_deg: f32,
}

impl Camera {
    /// View-projection for Vulkan clip space (y down, depth 0..1).
    pub fn view_proj(&self, aspect: f32, near: f32, far: f32) -> Mat4 {
        let view = Mat4::look_at_rh(self.position, self.look_at, self.up);
        let mut proj = Mat4::perspective_rh(self.fov_y_deg.to_radians(), aspect, near, far);
        proj.y_axis.y *= -1.0;
        proj * view
    }
}

#[derive(Clone, Debug)]
pub struct Scene {
    pub name: String,
    pub source: Option<PathBuf>,
    pub camera: Camera,
    /// Unit vector pointing to the sun.
    pub sun_direction: Vec3,
    /// Where `sun_direction` came from when the scene gives time and place (`[sun] time`,
    /// `latitude`, `longitude`, `north_deg`; [`sunsky_model::sun`]), else None.
    pub sun_place: Option<sunsky_model::sun::SunPlace>,
    /// The scene's light: La, the sky's irradiance on an unoccluded horizontal surface (sky
    /// radiance La/pi), and Ld, the sun's at normal incidence, linear RGB.
    pub light: sunsky_model::Light,
    /// Hemisphere lights of the digital view.
    pub lights: u32,
    /// The sky's shape (`[sky] model`, `turbidity`; uniform unless the file says).
    pub sky: sunsky_model::sky::SkyModel,
    pub meshes: Vec<Mesh>,
    pub materials: Vec<Material>,
    /// Where an inserted virtual object goes by default (`[object]` in the scene file).
    pub object: Option<ObjectSpot>,
}

/// The spot for an inserted object: a sphere's centre and radius (world units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObjectSpot {
    pub position: Vec3,
    pub radius: f32,
}

impl ObjectSpot {
    /// Where an object goes when a scene names no `[object]` spot: a 0.3 sphere above the origin.
    pub const DEFAULT: ObjectSpot = ObjectSpot { position: Vec3::new(0.0, 0.3, 0.0), radius: 0.3 };
}

impl Scene {
    /// The scene's `[object]` spot, or `ObjectSpot::DEFAULT` when it names none.
    pub fn object_spot(&self) -> ObjectSpot {
        self.object.unwrap_or(ObjectSpot::DEFAULT)
    }

    /// Bounding sphere (centre, radius) of all geometry: the footprint of every shadow map.
    pub fn bounding_sphere(&self) -> (Vec3, f32) {
        let mut lo = Vec3::splat(f32::MAX);
        let mut hi = Vec3::splat(f32::MIN);
        for m in &self.meshes {
            for v in &m.vertices {
                let p = Vec3::from(v.position);
                lo = lo.min(p);
                hi = hi.max(p);
            }
        }
        if lo.x > hi.x {
            return (Vec3::ZERO, 1.0);
        }
        let c = (lo + hi) * 0.5;
        let r = self
            .meshes
            .iter()
            .flat_map(|m| m.vertices.iter())
            .map(|v| (Vec3::from(v.position) - c).length())
            .fold(0.0f32, f32::max);
        (c, r.max(1e-3))
    }

    /// Every triangle's three corners (world space), mesh by mesh.
    pub fn triangles(&self) -> impl Iterator<Item = [Vec3; 3]> + '_ {
        self.meshes.iter().flat_map(|m| {
            m.indices.chunks_exact(3).map(|t| [t[0], t[1], t[2]].map(|i| Vec3::from(m.vertices[i as usize].position)))
        })
    }

    pub fn triangle_count(&self) -> usize {
        self.meshes.iter().map(|m| m.indices.len() / 3).sum()
    }

    /// Adds a mesh (already in world space) with a plain material; returns the mesh index.
    pub fn push_mesh(&mut self, name: &str, mut mesh: Mesh, colour: [f32; 3], texture: Option<Texture>) -> usize {
        self.materials.push(Material { name: format!("{name}_material"), colour, texture });
        mesh.material = self.materials.len() - 1;
        mesh.name = name.into();
        self.meshes.push(mesh);
        self.meshes.len() - 1
    }
}

/// Applies `m` to positions and its inverse transpose to normals (renormalised).
pub fn transform_mesh(mesh: &mut Mesh, m: Mat4) {
    let nm = Mat3::from_mat4(m).inverse().transpose();
    for v in &mut mesh.vertices {
        v.position = m.transform_point3(Vec3::from(v.position)).into();
        v.normal = (nm * Vec3::from(v.normal)).normalize_or_zero().into();
    }
}
