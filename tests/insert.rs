//! Inserting a sphere: composite vs truth PSNR on the four thesis scenes (N = 9 and 256), the
//! shadow ratio leaves untouched pixels bit-exact and darkens the ground under the object, the
//! sphere under the roof gets less sky, and moving the object re-renders only its maps.

mod common;
use common::*;
use glam::Vec3;
use sunsky::estimator::EstimateOptions;
use sunsky::insert::{composite, object_mesh, run, InsertSettings, ObjectKind};
use sunsky::renderer::{FrameParams, InsertObject, RenderConfig, Renderer};

fn settings(name: &str, lights: u32) -> (sunsky::scene::Scene, InsertSettings) {
    let scene = shipped(name);
    let o = scene.object.unwrap();
    let s = InsertSettings {
        config: RenderConfig {
            width: 160,
            height: 120,
            shadow_res: 1024,
            ref_shadow_res: 1024,
            batch_layers: 32,
            pool_budget: None,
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
            let ours = m.psnr_db.object_and_shadow.unwrap();
            let thesis = m.psnr_db_thesis_model.object_and_shadow.unwrap();
            let true_light = m.psnr_db_true_light.object_and_shadow.unwrap();
            rows.push(format!(
                "| {name:10} | {n:3} | {ours:5.1} | {:5.1} | {:5.1} | {true_light:5.1} | {thesis:5.1} | {} | {} |",
                m.psnr_db.object.unwrap(),
                m.psnr_db.shadow.unwrap(),
                m.pixels.object,
                m.pixels.shadow
            ));
            assert!(m.pixels.object > 50 && m.pixels.shadow > 50, "{name}: object and shadow visible");
            if n == 256 && (name == "wall_holes" || name == "bricks") {
                assert!(ours >= 40.0, "{name} N=256: {ours:.1} dB < 40 dB");
            }
            // The thesis's uncorrected model is clearly worse (at least 10 dB) everywhere.
            assert!(thesis + 10.0 < ours, "{name} N={n}: thesis {thesis:.1} dB vs ours {ours:.1} dB");
        }
    }
    eprintln!("| scene | N | object+shadow dB | object dB | shadow dB | true light dB | thesis model dB | object px | shadow px |");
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
    let mut untouched = 0;
    for i in 0..r.before.len() {
        if !a.is_object[i] && a.c_after[i] == a.c_before[i] && a.s_after[i] == a.s_before[i] {
            assert_eq!(r.composite[i], r.before[i], "pixel {i} changed although the object does not influence it");
            untouched += 1;
        }
    }
    assert!(untouched > r.before.len() / 2, "most pixels are untouched: {untouched}");
    // The ground point the sphere's centre shadows in sunlight.
    let o = scene.object.unwrap();
    let l = scene.sun_direction;
    let ground = o.position - l * (o.position.y / l.y);
    let (x, y) = pixel_of(&scene, 160, 120, ground).expect("shadow on screen");
    let i = (y * 160 + x) as usize;
    assert!(
        !a.is_object[i] && a.s_before[i] > 0.99 && a.s_after[i] < 0.01,
        "sunlit before, shadowed after: {} {}",
        a.s_before[i],
        a.s_after[i]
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

fn object_sky(
    core: &std::sync::Arc<sunsky::vk::VulkanCore>,
    scene: &sunsky::scene::Scene,
    at: Vec3,
    r: f32,
    offsets: &[Vec3],
) -> Vec<(f64, sunsky::renderer::InsertStats)> {
    let mesh = object_mesh(&ObjectKind::Sphere, at, r).unwrap();
    let cfg = RenderConfig {
        width: 96,
        height: 72,
        shadow_res: 512,
        ref_shadow_res: 512,
        batch_layers: 32,
        pool_budget: None,
    };
    let mut rr =
        Renderer::with_object(core.clone(), scene.clone(), cfg, InsertObject { mesh, albedo: [0.8; 3] }, 64).unwrap();
    let mut p = FrameParams::from_scene(scene, 16);
    p.lights = 64;
    offsets
        .iter()
        .map(|&off| {
            let stats = rr.render_insert(&p, off).unwrap();
            let a = rr.read_insert().unwrap();
            let px: Vec<usize> = (0..a.is_object.len()).filter(|&i| a.is_object[i]).collect();
            assert!(px.len() > 20, "sphere visible at offset {off}");
            (px.iter().map(|&i| a.c_after[i] as f64).sum::<f64>() / px.len() as f64, stats)
        })
        .collect()
}

#[test]
fn sphere_under_the_roof_gets_less_sky_than_in_the_open() {
    let core = core();
    let scene = shipped("wall_roof");
    let o = scene.object.unwrap();
    // The same sphere at its spot under the roof, then moved 2.5 units towards the camera side, into the open.
    let res = object_sky(&core, &scene, o.position, o.radius, &[Vec3::ZERO, Vec3::new(1.2, 0.0, 2.0)]);
    let (under, open) = (res[0].0, res[1].0);
    eprintln!("mean sky visibility of the sphere: under the roof {under:.3}, in the open {open:.3}");
    assert!(under < open - 0.05, "under the roof {under:.3} vs open {open:.3}");
    assert_clean(&core);
}

#[test]
fn moving_the_object_re_renders_only_its_maps() {
    let core = core();
    let scene = shipped("bricks");
    let o = scene.object.unwrap();
    let offs = [Vec3::ZERO, Vec3::new(0.3, 0.0, 0.1), Vec3::new(0.3, 0.0, 0.1)];
    let res = object_sky(&core, &scene, o.position, o.radius, &offs);
    let layers = 64 + 1; // hemisphere lights + the sun
    assert_eq!((res[0].1.scene_map_layers, res[0].1.object_map_layers), (layers, layers), "first frame renders both");
    assert_eq!(
        (res[1].1.scene_map_layers, res[1].1.object_map_layers),
        (0, layers),
        "a move re-renders only the object"
    );
    assert_eq!((res[2].1.scene_map_layers, res[2].1.object_map_layers), (0, 0), "standing still renders no map");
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
    a.c_after = a.c_before.clone();
    a.s_after = a.s_before.clone();
    a.is_object.iter_mut().for_each(|o| *o = false);
    let c = composite(&r.before, &a, scene.la, scene.ld, scene.sun_direction);
    assert_eq!(c, r.before);
    assert_clean(&core);
}
