//! Radiometry against closed forms (DEVELOPERS.md's model):
//! unoccluded horizontal ground has c = 1; a tilted unoccluded plane has c = (1 + cos t) / 2;
//! a white unoccluded horizontal pixel has radiance (La + Ld max(0, l.up)) / pi; normals are unit;
//! sun shadow is 0 behind an occluder and 1 in the open.

use glam::Vec3;
use std::f32::consts::PI;
use sunsky_testkit::*;

const OPEN_GROUND: &str = r#"
[camera]
position = [0.0, 3.0, 4.0]
look_at = [0.0, 0.0, 0.0]
[sun]
elevation_deg = 50
azimuth_deg = 30
irradiance = [1.0, 0.85, 0.8]
[sky]
irradiance = [0.3, 0.35, 0.4]
lights = 256
[[mesh]]
shape = "plane"
size = [8.0, 8.0]
colour = [1.0, 1.0, 1.0]
"#;

#[test]
fn open_ground_sky_visibility_radiance_normals() {
    let core = core();
    let scene = scene(OPEN_GROUND);
    let sun = scene.sun_direction;
    let (la, ld) = (scene.light.la, scene.light.ld);
    for n in [256u32, 1024] {
        let (cap, _) = render_scene(&core, scene.clone(), config(96, 72, 512, 512), n, 256);
        let mut fg = 0;
        for i in 0..cap.radiance.len() {
            if !cap.is_foreground(i) {
                continue;
            }
            fg += 1;
            let nrm = Vec3::from(cap.normal[i]);
            assert!((nrm.length() - 1.0).abs() < 1e-4, "normal not unit: {nrm}");
            assert!((nrm - Vec3::Y).length() < 1e-4, "ground normal {nrm}");
            assert!(
                (cap.sky_visibility[i] - 1.0).abs() < 0.01,
                "N={n}: c = {} at pixel {i}, want 1 within 1%",
                cap.sky_visibility[i]
            );
            assert!((cap.sun_shadow[i] - 1.0).abs() < 1e-4, "open ground in shadow: s = {}", cap.sun_shadow[i]);
            assert_eq!(cap.albedo[i], [1.0, 1.0, 1.0]);
            for k in 0..3 {
                let want = (la[k] + ld[k] * sun.y.max(0.0)) / PI;
                let got = cap.radiance[i][k];
                assert!((got - want).abs() / want < 0.01, "radiance[{k}] {got} vs closed form {want}");
            }
            assert!(cap.depth[i].is_finite() && cap.depth[i] > 0.0);
        }
        assert!(fg > 96 * 72 / 2, "ground should fill most of the image, got {fg} pixels");
        // Background: normal (0,0,0), infinite depth, and the sky's radiance La/pi.
        let bg = (0..cap.radiance.len()).find(|&i| !cap.is_foreground(i)).expect("some sky visible");
        assert_eq!(cap.normal[bg], [0.0; 3]);
        assert!(cap.depth[bg].is_infinite());
        assert!((cap.radiance[bg][0] - la[0] / PI).abs() < 1e-6);
    }
    assert_clean(&core);
}

#[test]
fn tilted_unoccluded_plane_matches_closed_form() {
    let core = core();
    for tilt in [30.0f32, 60.0] {
        let t = tilt.to_radians();
        let normal = Vec3::new(-t.sin(), t.cos(), 0.0); // rotating +Y about +Z by +tilt
        let eye = normal * 4.0 + Vec3::new(0.0, 0.0, 1.0);
        let toml = format!(
            r#"
[camera]
position = [{}, {}, {}]
look_at = [0.0, 0.0, 0.0]
[sun]
elevation_deg = 60
irradiance = [1.0, 1.0, 1.0]
[sky]
irradiance = [0.5, 0.5, 0.5]
[[mesh]]
shape = "plane"
size = [4.0, 4.0]
rotate_deg = [0.0, 0.0, {tilt}]
"#,
            eye.x, eye.y, eye.z
        );
        let (cap, _) = render_scene(&core, scene(&toml), config(64, 64, 512, 256), 512, 64);
        let want = (1.0 + t.cos()) / 2.0;
        let mut count = 0;
        for i in 0..cap.sky_visibility.len() {
            if cap.is_foreground(i) {
                count += 1;
                let n = Vec3::from(cap.normal[i]);
                assert!((n - normal).length() < 1e-3, "normal {n} vs {normal}");
                let c = cap.sky_visibility[i];
                assert!((c - want).abs() / want < 0.02, "tilt {tilt}: c = {c}, closed form {want}");
            }
        }
        assert!(count > 500, "plane visible: {count} pixels");
    }
    assert_clean(&core);
}

#[test]
fn sun_shadow_is_zero_behind_an_occluder_and_one_in_the_open() {
    let core = core();
    // A pole 2 high; sun at 45 degrees from +Z: its shadow runs 2 units towards -Z.
    let s = scene(
        r#"
[camera]
position = [3.0, 3.0, 3.0]
look_at = [0.0, 0.0, -0.8]
[sun]
elevation_deg = 45
azimuth_deg = 0
irradiance = [1.0, 1.0, 1.0]
[sky]
irradiance = [0.3, 0.3, 0.3]
[[mesh]]
shape = "plane"
size = [8.0, 8.0]
[[mesh]]
shape = "box"
size = [0.3, 2.0, 0.3]
translate = [0.0, 1.0, 0.0]
"#,
    );
    let (w, h) = (160, 120);
    let shadowed = pixel_of(&s, w, h, Vec3::new(0.0, 0.0, -1.2)).unwrap();
    let open = pixel_of(&s, w, h, Vec3::new(1.5, 0.0, 1.0)).unwrap();
    let (cap, _) = render_scene(&core, s, config(w, h, 1024, 1024), 256, 16);
    for (px, want) in [(shadowed, 0.0), (open, 1.0)] {
        let i = cap.index(px.0, px.1);
        assert!((Vec3::from(cap.normal[i]) - Vec3::Y).length() < 1e-4, "pixel {px:?} is not ground");
        assert!((cap.sun_shadow[i] - want).abs() < 1e-3, "s at {px:?} = {}, want {want}", cap.sun_shadow[i]);
    }
    // The shadowed ground still sees most of the sky; the camera radiance is sky light only there.
    let i = cap.index(shadowed.0, shadowed.1);
    assert!(
        cap.sky_visibility[i] > 0.8 && cap.sky_visibility[i] < 0.995,
        "c in the pole's shadow: {}",
        cap.sky_visibility[i]
    );
    assert_clean(&core);
}

#[test]
fn camera_view_uses_the_reference_fidelity_not_the_digital_one() {
    let core = core();
    let s = shipped("wall_holes");
    let cfg = config(80, 60, 256, 512);
    // Same reference fidelity (256 lights at 512^2), different digital fidelity.
    let (coarse, _) = render_scene(&core, s.clone(), cfg.clone(), 4, 256);
    let (fine, _) = render_scene(&core, s.clone(), cfg.clone(), 256, 256);
    assert_eq!(coarse.radiance, fine.radiance, "camera view must not depend on the digital view's N");
    assert_ne!(coarse.sky_visibility, fine.sky_visibility, "the digital views differ");
    // And the camera view does follow its own fidelity.
    let (other_ref, _) = render_scene(&core, s, cfg, 4, 16);
    assert_ne!(other_ref.radiance, coarse.radiance, "camera view ignores --ref-lights");
    assert_clean(&core);
}

#[test]
fn curved_surfaces_have_unit_camera_facing_normals() {
    let core = core();
    // Every foreground normal is unit and faces the camera: n . (eye - p) > 0, i.e. n points
    // against the pixel's view ray. Two-sided surfaces seen from behind (here: open ground seen
    // from below) and interpolated normals at a curved silhouette both need the G-buffer's flip.
    let from_below = scene(&OPEN_GROUND.replace("position = [0.0, 3.0, 4.0]", "position = [0.0, -3.0, 4.0]"));
    for (name, s, min_curved) in [("statue", shipped("statue"), 200), ("ground from below", from_below, 0)] {
        let (w, h) = (96u32, 72u32);
        let inv = s.camera.view_proj(w as f32 / h as f32, 0.05, 100.0).inverse();
        let ray = |i: usize| {
            let (x, y) = ((i as u32 % w) as f32 + 0.5, (i as u32 / w) as f32 + 0.5);
            let ndc = glam::Vec2::new(x / w as f32 * 2.0 - 1.0, y / h as f32 * 2.0 - 1.0);
            let at = |z: f32| inv.project_point3(ndc.extend(z));
            (at(1.0) - at(0.0)).normalize()
        };
        let (cap, _) = render_scene(&core, s, config(w, h, 256, 256), 16, 16);
        let (mut curved, mut fg) = (0, 0);
        for i in 0..cap.normal.len() {
            if !cap.is_foreground(i) {
                continue;
            }
            fg += 1;
            let n = Vec3::from(cap.normal[i]);
            assert!((n.length() - 1.0).abs() < 1e-4, "{name} pixel {i}: |n| = {}", n.length());
            // The pixel centre's ray, not the fragment's exact position: a little slack.
            let facing = -n.dot(ray(i));
            assert!(facing > -0.02, "{name} pixel {i}: normal {n} faces away from the camera ({facing:.3})");
            if n.y.abs() < 0.95 && n.y.abs() > 0.05 {
                curved += 1;
            }
        }
        assert!(fg > 500, "{name}: {fg} foreground pixels");
        assert!(curved >= min_curved, "{name} shows interpolated normals ({curved} pixels)");
    }
    assert_clean(&core);
}
