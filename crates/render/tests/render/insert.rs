//! Inserting a sphere: composite vs truth PSNR on the four thesis scenes (N = 9 and 256), the
//! shadow ratio leaves untouched pixels bit-exact and darkens the ground under the object, the
//! sphere under the roof gets less sky, and moving the object re-renders only its maps.

use glam::Vec3;
use sunsky_model::estimator::EstimateOptions;
use sunsky_render::insert::{composite, object_mesh, run, InsertSettings, ObjectKind};
use sunsky_render::renderer::{FrameParams, InsertObject, InsertRenderer, RenderConfig};
use sunsky_testkit::*;

fn settings(name: &str, lights: u32) -> (sunsky_io::scene::Scene, InsertSettings) {
    let scene = shipped(name);
    let o = scene.object.unwrap();
    let s = InsertSettings {
        config: RenderConfig {
            width: 160,
            height: 120,
            shadow_res: 1024,
            ref_shadow_res: 1024,
            batch_layers: 32,
            ..Default::default()
        },
        lights,
        ref_lights: 512,
        object: ObjectKind::Sphere,
        at: o.position,
        radius: o.radius,
        albedo: [0.8, 0.8, 0.8],
        estimate: EstimateOptions::default(),
    };
    (scene, s)
}

#[test]
fn composite_psnr_on_the_thesis_scenes() {
    let core = core();
    let mut rows = vec![];
    for name in ["wall_holes", "statue", "wall_roof", "bricks"] {
        for n in [9u32, 256] {
            let (scene, s) = settings(name, n);
            let r = run(&core, &scene, &s, &mut |_| {}).unwrap();
            let m = &r.metrics;
            // Every region is non-empty and inexact here: a missing PSNR is a failure.
            let db = |x: Option<f64>, what: &str| x.unwrap_or_else(|| panic!("{name} N={n}: no {what} PSNR"));
            let ours = db(m.psnr_db.object_and_shadow, "object+shadow");
            let thesis = db(m.psnr_db_thesis_model.object_and_shadow, "thesis");
            let true_light = db(m.psnr_db_true_light.object_and_shadow, "true-light");
            let with_pi = db(m.psnr_db_thesis_with_inv_pi.object_and_shadow, "thesis + 1/pi");
            let with_cos = db(m.psnr_db_thesis_with_cosine.object_and_shadow, "thesis + cosine");
            rows.push(format!(
                "| {name:10} | {n:3} | {ours:5.1} | {:5.1} | {:5.1} | {true_light:5.1} | {thesis:5.1} | {with_pi:5.1} | {with_cos:5.1} | {} | {} |",
                db(m.psnr_db.object, "object"),
                db(m.psnr_db.shadow, "shadow"),
                m.pixels.object,
                m.pixels.shadow
            ));
            // Restoring the 1/pi alone already buys a lot; the cosine alone cannot fix the scale.
            assert!(with_pi > thesis + 3.0, "{name} N={n}: 1/pi restored {with_pi:.1} vs thesis {thesis:.1}");
            assert!(m.pixels.object > 50 && m.pixels.shadow > 50, "{name}: object and shadow visible");
            // Absolute floors for every case, about 3 dB under what this setup gives (N = 9:
            // 38.9-42.9 dB; N = 256: 60.5-63.7 dB on lavapipe), so that a composite that gets
            // worse by more than that fails.
            let floor = if n == 256 { 57.0 } else { 36.0 };
            assert!(ours >= floor, "{name} N={n}: {ours:.1} dB < {floor} dB");
            // The thesis's uncorrected model is clearly worse (at least 10 dB) everywhere.
            assert!(thesis + 10.0 < ours, "{name} N={n}: thesis {thesis:.1} dB vs ours {ours:.1} dB");
        }
    }
    eprintln!("| scene | N | object+shadow dB | object dB | shadow dB | true light dB | thesis model dB | thesis + 1/pi dB | thesis + cosine dB | object px | shadow px |");
    for r in rows {
        eprintln!("{r}");
    }
    assert_clean(&core);
}

#[test]
fn shadow_ratio_is_exact_where_nothing_changes_and_darkens_under_the_object() {
    let core = core();
    let (scene, s) = settings("bricks", 64);
    let r = run(&core, &scene, &s, &mut |_| {}).unwrap();
    let a = &r.after;
    // Points above the sphere's top cannot be shadowed by it: every sun and sky direction points
    // up, away from it. There the composite must be the camera view, bit for bit (and the truth
    // agrees that nothing changed).
    let top = scene.object.unwrap().position.y + scene.object.unwrap().radius + 0.02;
    let mut untouched = 0;
    for i in 0..r.before.len() {
        if !a.is_object[i] && a.normal[i] != [0.0; 3] && a.position[i][1] > top {
            assert_eq!(r.composite[i], r.before[i], "pixel {i} above the object changed");
            assert_eq!(r.truth[i], r.before[i], "the truth says pixel {i} changed");
            untouched += 1;
        }
    }
    assert!(untouched > 100, "enough pixels above the object to mean something: {untouched}");
    // The ground point the sphere's centre shadows in sunlight.
    let o = scene.object.unwrap();
    let l = scene.sun_direction;
    let ground = o.position - l * (o.position.y / l.y);
    let (x, y) = pixel_of(&scene, 160, 120, ground).expect("shadow on screen");
    let i = (y * 160 + x) as usize;
    assert!(
        !a.is_object[i] && a.sun_shadow_before[i] > 0.99 && a.sun_shadow_after[i] < 0.01,
        "sunlit before, shadowed after: {} {}",
        a.sun_shadow_before[i],
        a.sun_shadow_after[i]
    );
    for k in 0..3 {
        assert!(
            r.composite[i][k] < 0.7 * r.before[i][k],
            "ground under the object not darkened: {:?} vs {:?}",
            r.composite[i],
            r.before[i]
        );
        assert!((r.composite[i][k] - r.truth[i][k]).abs() < 0.02 * r.truth[i][k].max(1e-3), "and matches the truth");
    }
    assert_clean(&core);
}

fn insert_renderer(
    core: &std::sync::Arc<sunsky_gpu::vk::VulkanCore>,
    scene: &sunsky_io::scene::Scene,
    at: Vec3,
    r: f32,
) -> InsertRenderer {
    let mesh = object_mesh(&ObjectKind::Sphere, at, r).unwrap();
    let cfg = RenderConfig {
        width: 96,
        height: 72,
        shadow_res: 512,
        ref_shadow_res: 512,
        batch_layers: 32,
        ..Default::default()
    };
    InsertRenderer::new(core.clone(), scene.clone(), cfg, InsertObject { mesh, albedo: [0.8; 3] }, 64).unwrap()
}

fn object_sky(
    core: &std::sync::Arc<sunsky_gpu::vk::VulkanCore>,
    scene: &sunsky_io::scene::Scene,
    at: Vec3,
    r: f32,
    offsets: &[Vec3],
) -> Vec<(f64, sunsky_render::renderer::InsertStats)> {
    let mut rr = insert_renderer(core, scene, at, r);
    let mut p = FrameParams::from_scene(scene, 16);
    p.lights = 64;
    offsets
        .iter()
        .map(|&off| {
            let stats = rr.render_insert(&p, off).unwrap();
            let a = rr.read_insert().unwrap();
            let px: Vec<usize> = (0..a.is_object.len()).filter(|&i| a.is_object[i]).collect();
            assert!(px.len() > 20, "sphere visible at offset {off}");
            (px.iter().map(|&i| a.sky_visibility_after[i] as f64).sum::<f64>() / px.len() as f64, stats)
        })
        .collect()
}

#[test]
fn sphere_under_the_roof_gets_less_sky_than_in_the_open() {
    let core = core();
    let scene = shipped("wall_roof");
    let o = scene.object.unwrap();
    // The same sphere at its spot under the roof, then moved (1.2, 0, 2) into the open.
    let res = object_sky(&core, &scene, o.position, o.radius, &[Vec3::ZERO, Vec3::new(1.2, 0.0, 2.0)]);
    let (under, open) = (res[0].0, res[1].0);
    eprintln!("mean sky visibility of the sphere: under the roof {under:.3}, in the open {open:.3}");
    assert!(under < open - 0.05, "under the roof {under:.3} vs open {open:.3}");
    assert_clean(&core);
}

#[test]
fn moving_the_object_re_renders_only_its_maps_and_matches_a_fresh_render() {
    let core = core();
    let scene = shipped("bricks");
    let o = scene.object.unwrap();
    let mut rr = insert_renderer(&core, &scene, o.position, o.radius);
    let mut p = FrameParams::from_scene(&scene, 16);
    p.lights = 64;
    let step = Vec3::new(0.3, 0.0, 0.1);
    let counts = |s: sunsky_render::renderer::InsertStats| (s.scene_map_layers, s.object_map_layers);
    assert_eq!(
        counts(rr.render_insert(&p, Vec3::ZERO).unwrap()),
        (65, 65),
        "first frame: scene + object, 64 lights + sun"
    );
    assert_eq!(counts(rr.render_insert(&p, step).unwrap()), (0, 65), "a move re-renders only the object's maps");
    let moved = rr.read_insert().unwrap();
    assert_eq!(counts(rr.render_insert(&p, step).unwrap()), (0, 0), "standing still renders no map");
    let mut p2 = p.clone();
    p2.sun_direction = glam::Vec3::new(0.2, 0.9, 0.3).normalize();
    assert_eq!(counts(rr.render_insert(&p2, step).unwrap()), (1, 1), "a new sun re-renders only the sun maps");
    // The moved object's visibilities equal those of a renderer built with it there.
    let mut fresh = insert_renderer(&core, &scene, o.position + step, o.radius);
    fresh.render_insert(&p, Vec3::ZERO).unwrap();
    let f = fresh.read_insert().unwrap();
    assert_eq!(moved.is_object, f.is_object);
    for i in 0..f.sky_visibility_after.len() {
        assert!(
            (moved.sky_visibility_after[i] - f.sky_visibility_after[i]).abs() < 1e-5
                && (moved.sun_shadow_after[i] - f.sun_shadow_after[i]).abs() < 1e-5,
            "pixel {i}"
        );
    }
    // Moving it out of the shadow maps' footprint is refused, not rendered wrong.
    let e = rr.render_insert(&p, Vec3::new(0.0, 0.0, -50.0)).expect_err("outside").to_string();
    assert!(e.contains("footprint"), "{e}");
    assert_clean(&core);
}

#[test]
fn composite_with_no_change_is_the_camera_view() {
    // Unit check of the ratio: identical before/after visibilities give the camera pixel back.
    let core = core();
    let (scene, s) = settings("wall_holes", 16);
    let r = run(
        &core,
        &scene,
        &InsertSettings { config: RenderConfig { width: 64, height: 48, ..s.config.clone() }, ..s },
        &mut |_| {},
    )
    .unwrap();
    let mut a = r.after.clone();
    a.sky_visibility_after = a.sky_visibility_before.clone();
    a.sun_shadow_after = a.sun_shadow_before.clone();
    a.is_object.iter_mut().for_each(|o| *o = false);
    let c = composite(&r.before, &a, None, &scene.light, scene.sun_direction);
    assert_eq!(c, r.before);
    assert_clean(&core);
}

/// No sun in the sky: Ld is not identifiable, so the fit is the smaller model (La alone) and
/// says so; the object is shaded by the sky (Ld = 0) and matches the truth, which has no sun.
#[test]
fn a_sun_below_the_horizon_fits_the_sky_alone_and_says_so() {
    let core = core();
    let (mut scene, mut s) = settings("statue", 64);
    scene.sun_direction = Vec3::new(0.3, -0.4, 0.5).normalize();
    s.ref_lights = 64;
    s.config.shadow_res = 512;
    s.config.ref_shadow_res = 512;
    let r = run(&core, &scene, &s, &mut |_| {}).unwrap();
    let m = &r.metrics;
    assert!(m.fits.iter().all(|&f| f == sunsky_model::estimator::Fit::SkyOnly), "{:?}", m.fits);
    assert!(m.fit_reason.as_deref().is_some_and(|t| t.contains("horizon") || t.contains("sun")), "{:?}", m.fit_reason);
    assert_eq!(m.estimate.ld, [0.0; 3]);
    for k in 0..3 {
        assert!(
            (m.estimate.la[k] - scene.light.la[k] as f64).abs() < 0.01 * scene.light.la[k] as f64,
            "La {:?} vs {:?}",
            m.estimate.la,
            scene.light.la
        );
    }
    // The region exists; its error is either exactly 0 (no PSNR) or small.
    assert!(m.pixels.object > 50, "{:?}", m.pixels);
    let rmse = m.rmse.object_and_shadow.expect("object and shadow pixels");
    eprintln!("sun below the horizon: object+shadow RMSE {rmse:.3e}, PSNR {:?}", m.psnr_db.object_and_shadow);
    assert!(rmse == 0.0 || m.psnr_db.object_and_shadow.is_some_and(|db| db > 40.0), "{:?}", m.psnr_db);
    assert_clean(&core);
}

/// The insertion pass reads its lights through the light window
/// (`sunsky_gpu::passes::fullscreen::window_draws`): with more lights than a window holds it
/// draws window by window and adds the draws up by blending, the first writing the sun's terms.
/// Off the object its c before the insertion is the digital view's c of the same lights, with
/// one window (64 lights) and with two (a window and 76 more), and its s the digital view's s.
#[test]
fn the_insertions_c_past_one_light_window_is_the_digital_views() {
    use sunsky_gpu::passes::fullscreen::LIGHT_WINDOW;
    use sunsky_render::renderer::Renderer;
    let core = core();
    let scene = shipped("bricks");
    let o = scene.object.unwrap();
    let cfg = RenderConfig {
        width: 48,
        height: 36,
        shadow_res: 64,
        ref_shadow_res: 64,
        batch_layers: 32,
        ..Default::default()
    };
    for n in [64, LIGHT_WINDOW + 76] {
        let mesh = object_mesh(&ObjectKind::Sphere, o.position, o.radius).unwrap();
        let mut ins =
            InsertRenderer::new(core.clone(), scene.clone(), cfg.clone(), InsertObject { mesh, albedo: [0.8; 3] }, n)
                .unwrap();
        let mut p = FrameParams::from_scene(&scene, 16);
        p.lights = n;
        p.camera_view = false;
        ins.render_insert(&p, Vec3::ZERO).unwrap();
        let a = ins.read_insert().unwrap();
        let mut r = Renderer::new(core.clone(), scene.clone(), cfg.clone()).unwrap();
        let view = render(&mut r, &p).0;
        let off: Vec<usize> = (0..a.is_object.len())
            .filter(|&i| !a.is_object[i] && view.is_foreground(i) && a.normal[i] != [0.0; 3])
            .collect();
        assert!(off.len() > 500, "pixels off the object: {}", off.len());
        let worst = |x: &[f32], y: &[f32]| off.iter().map(|&i| (x[i] - y[i]).abs()).fold(0.0f32, f32::max);
        let (dc, ds) =
            (worst(&a.sky_visibility_before, &view.sky_visibility), worst(&a.sun_shadow_before, &view.sun_shadow));
        eprintln!(
            "{n} lights: worst |c_insertion - c_view| {dc:e}, |s_insertion - s_view| {ds:e} over {} pixels",
            off.len()
        );
        assert!(dc <= 2e-6, "{n} lights: the insertion's c differs from the digital view's by {dc}");
        assert!(ds <= 1e-6, "{n} lights: the insertion's s differs from the digital view's by {ds}");
        assert!(a.sky_visibility_before.iter().any(|&c| c > 0.3), "nothing rendered");
    }
    assert_clean(&core);
}
