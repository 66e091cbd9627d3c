//! Photo mode's sun visibility by shadow rays (`SunVisibility::Rays`, `sunsky_model::ray_cast`)
//! against a box's shadow on the ground, worked out here by a slab test from each pixel's
//! point (its depth through the camera): the rays agree with it on every pixel the box's edges
//! do not make ambiguous, where the shadow map's `s` is off on its edges; and the bounce maps'
//! surfels' `s` by the same rays, where the sun's map loses a low slab's shadow.

use glam::Vec3;
use sunsky_render::renderer::{RenderConfig, SunVisibility};
use sunsky_testkit::*;

/// A box of centre `c` and half size `half` on a 10 m ground, both grey, under a sun at
/// `elevation` and `azimuth` degrees (the camera looks at the origin from above and behind).
fn box_on_the_ground(elevation: f32, azimuth: f32, c: Vec3, half: Vec3) -> sunsky_io::scene::Scene {
    let v = |v: Vec3| format!("[{}, {}, {}]", v.x, v.y, v.z);
    let toml = format!(
        r#"
name = "box_on_the_ground"
[camera]
position = [0.0, 4.0, 5.0]
look_at = [0.0, 0.0, 0.0]
fov_y_deg = 50
[sun]
elevation_deg = {elevation}
azimuth_deg = {azimuth}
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
size = {}
colour = [0.5, 0.5, 0.5]
translate = {}
"#,
        v(2.0 * half),
        v(c)
    );
    sunsky_io::scene::parse_scene_str(&toml, "box.toml", std::path::Path::new(".")).unwrap_or_else(|e| panic!("{e}"))
}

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
    let (c, half) = (Vec3::new(0.2, 0.4, -0.3), Vec3::new(0.5, 0.4, 0.3));
    let scene = box_on_the_ground(30.0, 200.0, c, half);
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
    assert_clean(&core);
}

#[test]
fn the_bounce_maps_surfels_take_the_rays_sun_visibility_where_the_map_loses_a_low_shadow() {
    use sunsky_render::renderer::{BounceConfig, BounceRenderer};
    let core = core();
    // A low, wide slab: its shadow (0.15 m high, 0.41 m long under a 20-degree sun) is
    // shorter than the 1.5 bounce-map texels the sun's map is looked up off a surfel.
    let (c, half) = (Vec3::new(0.0, 0.075, 0.0), Vec3::new(1.5, 0.075, 1.5));
    let scene = box_on_the_ground(20.0, 90.0, c, half);
    let l = scene.sun_direction.normalize();
    // A probe above the slab's shadow: what each of its M directions sees is a surfel's
    // direct light R0 (one bounce), whose sun part is rho s max(0, n.l): on the ground,
    // 0.5 l.y where lit and 0 in the slab's shadow.
    let away = Vec3::new(-l.x, 0.0, -l.z).normalize();
    let at = away * (1.5 / away.x.abs().max(away.z.abs()) + 0.2) + Vec3::Y * 0.5;
    let m = 256u32;
    let probe = |sun_visibility| {
        let cfg = BounceConfig { directions: m, res: 128, bounces: 1, sun_visibility };
        let mut r = BounceRenderer::new(core.clone(), scene.clone(), cfg, m as usize, None).unwrap();
        r.probe(scene.sun_direction, at).unwrap()
    };
    let (rays, map) = (probe(SunVisibility::Rays), probe(SunVisibility::ShadowMap));
    // A surfel stands for its texel: ambiguous where the exact answer changes within 1.5
    // texels of the direction's ground point.
    let (_, radius) = scene.bounding_sphere();
    let band = 1.5 * 2.0 * radius * 1.02 / 128.0;
    let shadowed_at = |q: Vec3| slab(q + Vec3::Y * 1e-4, l, c, half);
    let (mut ground, mut shadowed, mut ambiguous, mut rays_off, mut map_off) = (0, 0, 0, 0, 0);
    for (r, s) in rays.iter().zip(&map) {
        let d = r.direction;
        if d.y >= -1e-3 || !r.blocked {
            continue;
        }
        let q = at + d * (at.y / -d.y);
        // The slab's top or sides first, or off the ground: not the ground's surfels.
        if slab(at, d, c, half) || q.x.abs() > 5.0 - band || q.z.abs() > 5.0 - band {
            continue;
        }
        ground += 1;
        let want = shadowed_at(q);
        let near =
            [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0), (0.7, 0.7), (-0.7, 0.7), (0.7, -0.7), (-0.7, -0.7)]
                .iter()
                .any(|&(x, z)| shadowed_at(q + Vec3::new(x, 0.0, z) * band) != want);
        if near {
            ambiguous += 1;
            continue;
        }
        shadowed += want as usize;
        let expect = if want { 0.0 } else { 0.5 * l.y };
        rays_off += ((r.sun[1] - expect).abs() > 2e-3) as usize;
        map_off += ((s.sun[1] - expect).abs() > 2e-3) as usize;
    }
    eprintln!(
        "{ground} directions on the ground, {shadowed} in the slab's shadow, {ambiguous} near its edge: \
         rays off on {rays_off}, the sun's map on {map_off}"
    );
    assert!(shadowed >= 8, "the probe must see the slab's shadow: {shadowed} of {ground} directions");
    assert_eq!(rays_off, 0, "the surfels' rays disagree with the slab test");
    assert!(map_off >= shadowed / 2, "the sun's map keeps the low shadow ({map_off} off): the test lost its contrast");
    assert_clean(&core);
}
