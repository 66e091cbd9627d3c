//! Photo mode's sun visibility by shadow rays (`SunVisibility::Rays`, `sunsky_model::ray_cast`)
//! against a box's shadow on the ground, worked out here by a slab test from each pixel's
//! point (its depth through the camera): the rays agree with it on every pixel the box's edges
//! do not make ambiguous, where the shadow map's `s` is off on its edges.

use glam::Vec3;
use sunsky_render::renderer::{RenderConfig, SunVisibility};
use sunsky_testkit::*;

const SCENE: &str = r#"
name = "box_on_the_ground"
[camera]
position = [0.0, 4.0, 5.0]
look_at = [0.0, 0.0, 0.0]
fov_y_deg = 50
[sun]
elevation_deg = 30
azimuth_deg = 200
irradiance = [1.0, 1.0, 1.0]
[sky]
irradiance = [0.3, 0.3, 0.3]
[[mesh]]
name = "ground"
shape = "plane"
size = [10.0, 10.0]
colour = [0.5, 0.5, 0.5]
[[mesh]]
name = "box"
shape = "box"
size = [1.0, 0.8, 0.6]
colour = [0.5, 0.5, 0.5]
translate = [0.2, 0.4, -0.3]
"#;

/// Whether the ray from `p` along `d` meets the box of centre `c` and half size `half`.
fn slab(p: Vec3, d: Vec3, c: Vec3, half: Vec3) -> bool {
    let (lo, hi) = (c - half, c + half);
    let (mut t0, mut t1) = (0.0f32, f32::INFINITY);
    for k in 0..3 {
        if d[k].abs() < 1e-12 {
            if p[k] < lo[k] || p[k] > hi[k] {
                return false;
            }
            continue;
        }
        let (a, b) = ((lo[k] - p[k]) / d[k], (hi[k] - p[k]) / d[k]);
        t0 = t0.max(a.min(b));
        t1 = t1.min(a.max(b));
    }
    t0 <= t1
}

#[test]
fn shadow_rays_give_the_boxs_exact_shadow_where_the_shadow_map_blurs_its_edges() {
    let core = core();
    let scene = sunsky_io::scene::parse_scene_str(SCENE, "box.toml", std::path::Path::new("."))
        .unwrap_or_else(|e| panic!("{e}"));
    let (w, h) = (160u32, 120u32);
    let view = |sun_visibility| {
        let cfg = RenderConfig { sun_visibility, ..config(w, h, 512, 512) };
        sunsky_render::photo::digital_view(&core, &scene, &cfg, 16, 1, None).unwrap().0
    };
    let (rays, map) = (view(SunVisibility::Rays), view(SunVisibility::ShadowMap));
    let cam = scene.camera;
    let f = (cam.look_at - cam.position).normalize();
    let r = f.cross(cam.up).normalize();
    let u = r.cross(f);
    let t = (cam.fov_y_deg.to_radians() * 0.5).tan();
    let aspect = w as f32 / h as f32;
    let l = scene.sun_direction.normalize();
    let (c, half) = (Vec3::new(0.2, 0.4, -0.3), Vec3::new(0.5, 0.4, 0.3));
    let (mut ground, mut shadowed, mut ambiguous, mut rays_off, mut map_off) = (0, 0, 0, 0, 0);
    for y in 0..h {
        for x in 0..w {
            let i = (y * w + x) as usize;
            if rays.normal[i] == [0.0; 3] || rays.normal[i][1] < 0.999 || !rays.depth[i].is_finite() {
                continue;
            }
            // The pixel centre's point: its ray through the camera, at its view depth.
            let nx = 2.0 * (x as f32 + 0.5) / w as f32 - 1.0;
            let ny = 2.0 * (y as f32 + 0.5) / h as f32 - 1.0;
            let p = cam.position + (f + r * (nx * t * aspect) - u * (ny * t)) * rays.depth[i];
            if p.y.abs() > 1e-3 {
                continue; // the box's top, not the ground
            }
            ground += 1;
            // Ambiguous where a box 2 mm larger and one 2 mm smaller disagree (the edge).
            let (big, small) = (slab(p, l, c, half + 2e-3), slab(p, l, c, half - 2e-3));
            if big != small {
                ambiguous += 1;
                continue;
            }
            let want = if big { 0.0 } else { 1.0 };
            shadowed += big as usize;
            rays_off += (rays.sun_shadow[i] != want) as usize;
            map_off += ((map.sun_shadow[i] - want).abs() > 0.01) as usize;
        }
    }
    eprintln!(
        "{ground} ground pixels, {shadowed} in the box's shadow, {ambiguous} on its edge: rays off on {rays_off}, the shadow map on {map_off}"
    );
    assert!(ground > 10_000 && shadowed > 300, "the view must show the ground and the shadow: {ground}, {shadowed}");
    assert!(ambiguous < ground / 100, "{ambiguous} pixels on the edge: the slab test's margin is too wide");
    assert_eq!(rays_off, 0, "the shadow rays disagree with the slab test");
    assert!(
        map_off > 20,
        "the shadow map's edges agree with the exact ones ({map_off} off): the test lost its contrast"
    );
}
