//! `--material-gains` (issue 34): sunsky's own camera view of a twin whose material colours are
//! off by up to 12 % per channel, estimated with the twin as given, without and with the gains;
//! a thin rail's gain without its edges.

use sunsky_io::photo::Photo;
use sunsky_render::photo::{BounceSettings, Bounces, Footprint, PhotoRequest};
use sunsky_render::renderer::{RenderConfig, SunVisibility};
use sunsky_testkit::*;

#[test]
fn the_materials_gains_are_recovered_from_the_photo() {
    let core = core();
    let twin = sunsky_io::scene::load_scene(&repo().join("scenes/claims/plaza.toml")).expect("plaza");
    // The world: each material's colour off the twin's (paving, bench, pillar, wall).
    let off: [[f64; 3]; 4] = [[0.90, 0.95, 1.05], [1.12, 1.00, 0.88], [0.88, 1.10, 1.00], [1.08, 0.92, 1.12]];
    assert_eq!(twin.materials.len(), off.len(), "{:?}", twin.materials.iter().map(|m| &m.name).collect::<Vec<_>>());
    let mut world = twin.clone();
    for (m, g) in world.materials.iter_mut().zip(off) {
        (0..3).for_each(|k| m.colour[k] *= g[k] as f32);
    }
    let (w, h) = (160, 120);
    let (_, photo) = own_photo(&core, &world, w, h);
    let request = |material_gains| PhotoRequest {
        config: config(w, h, 1024, 1024),
        lights: 256,
        footprint: Footprint::Samples(1),
        // sunsky's camera view has no bounce light: the base model is exact.
        bounce: BounceSettings { bounces: Bounces::Fixed(0), coarse_check: false, ..Default::default() },
        material_gains,
        ..Default::default()
    };
    let plain = request(false).estimate(&core, &twin, &photo, &mut |_| {}).expect("estimate");
    let gains = request(true).estimate(&core, &twin, &photo, &mut |_| {}).expect("estimate");
    assert!(plain.materials.is_none());
    let report = gains.materials.as_ref().expect("the gains are reported");
    // The convention (the pixel-weighted mean gain of the fitted materials is 1 per channel)
    // puts the colour cast every material shares into the light: the light it determines is
    // the truth times that mean (a cast common to every material is the light's colour, to a
    // photo).
    let mean: [f64; 3] = std::array::from_fn(|k| {
        let fitted: Vec<_> = report.materials.iter().filter(|m| m.fitted[k]).collect();
        let n: f64 = fitted.iter().map(|m| m.pixels[k] as f64).sum();
        fitted.iter().map(|m| off[m.material as usize][k] * m.pixels[k] as f64).sum::<f64>() / n
    });
    let (tla, tld) = (twin.light.la.map(|v| v as f64), twin.light.ld.map(|v| v as f64));
    let conv = |t: [f64; 3]| std::array::from_fn::<f32, 3, _>(|k| (t[k] * mean[k]) as f32);
    let e_plain = worst_after_gain(plain.estimate.la(), plain.estimate.ld(), conv(tla), conv(tld));
    let e_gains = worst_after_gain(gains.estimate.la(), gains.estimate.ld(), conv(tla), conv(tld));
    eprintln!(
        "colours off by up to 12 %: {:.2} % without the gains, {:.2} % with (against the light the convention determines; mean gains {mean:.3?})",
        100.0 * e_plain,
        100.0 * e_gains
    );
    for m in &report.materials {
        eprintln!("{} ({}): gain {:.4?} +- {:?}, pixels {:?}", m.name, m.material, m.gain, m.stderr, m.pixels);
    }
    assert!(e_gains < 0.01, "with the gains: {:.2} % off after one common gain", 100.0 * e_gains);
    assert!(e_plain > 3.0 * e_gains && e_plain > 0.05, "without: {:.2} %, not clearly worse", 100.0 * e_plain);
    // Each gain as the convention states it: the truth over its pixel-weighted mean.
    for k in 0..3 {
        let fitted: Vec<_> = report.materials.iter().filter(|m| m.fitted[k]).collect();
        assert!(fitted.len() >= 3, "channel {k}: only {} materials fitted", fitted.len());
        for m in &fitted {
            let truth = off[m.material as usize][k] / mean[k];
            assert!(
                (m.gain[k] / truth - 1.0).abs() < 0.03,
                "{} channel {k}: {:.4} against {truth:.4}",
                m.name,
                m.gain[k]
            );
            assert!(m.stderr[k] > 0.0 && m.stderr[k] < 0.03);
        }
    }
    assert_clean(&core);
}

/// A rail seen a little from above, the sun behind it: its sunlit top is 0.4 pixels high over
/// its shaded front, 4.6 pixels high, at 160x120.
const RAIL: &str = r#"
name = "rail"
[camera]
position = [0.0, 1.9, 5.0]
look_at = [0.0, 0.9, 0.0]
fov_y_deg = 50
[sun]
elevation_deg = 40
azimuth_deg = 170
irradiance = [0.9, 0.85, 0.75]
[sky]
irradiance = [0.3, 0.33, 0.36]
[[mesh]]
name = "ground"
shape = "plane"
size = [10.0, 10.0]
colour = [0.3, 0.42, 0.2]
[[mesh]]
name = "rail"
shape = "box"
size = [3.0, 0.18, 0.1]
colour = [0.5, 0.36, 0.24]
translate = [0.0, 1.0, 0.0]
"#;

/// The photo's pixels integrate their footprint exactly (here: sunsky's own camera view at 8 x 8
/// samples a pixel, box-averaged); the digital view takes 4 x 4. Along the rail's top edge the
/// 4 x 4 grid sees its sunlit top on 1 or 2 rows of 4 where it covers 0.4 of the pixel, the
/// same on every pixel of that row: those pixels' footprints span two faces, and the gains
/// leave them out (fence's rail, path-traced: 13.4 % off with them, docs/imperfect-twins.md).
#[test]
#[allow(clippy::needless_range_loop)] // a channel indexes the truth, the gains and the pixels
fn a_thin_rails_gain_is_not_taken_by_its_edges() {
    let core = core();
    let twin = scene(RAIL);
    let off: [[f64; 3]; 2] = [[0.92, 1.0, 1.06], [1.10, 0.94, 0.97]];
    let mut world = twin.clone();
    for (m, g) in world.materials.iter_mut().zip(off) {
        (0..3).for_each(|k| m.colour[k] *= g[k] as f32);
    }
    let (w, h, f) = (160u32, 120u32, 8u32);
    let cfg = |w, h| RenderConfig { sun_visibility: SunVisibility::ShadowMap, ..config(w, h, 1024, 1024) };
    let (big, _) = render_scene(&core, world, cfg(w * f, h * f), 256, 256);
    let photo = Photo { kind: "exr", ..Photo::linear(w, h, box_downsample(&big.radiance, w, h, f)) };
    let request = PhotoRequest {
        config: cfg(w, h),
        lights: 256,
        footprint: Footprint::Samples(4),
        bounce: BounceSettings { bounces: Bounces::Fixed(0), coarse_check: false, ..Default::default() },
        material_gains: true,
        ..Default::default()
    };
    let est = request.estimate(&core, &twin, &photo, &mut |_| {}).expect("estimate");
    let report = est.materials.as_ref().expect("the gains are reported");
    let rail = report.materials.iter().find(|m| m.name == "rail").expect("the rail's gains");
    for k in 0..3 {
        let fitted: Vec<_> = report.materials.iter().filter(|m| m.fitted[k]).collect();
        assert_eq!(fitted.len(), 2, "channel {k}: both materials fitted");
        let n: f64 = fitted.iter().map(|m| m.pixels[k] as f64).sum();
        let mean = fitted.iter().map(|m| off[m.material as usize][k] * m.pixels[k] as f64).sum::<f64>() / n;
        let truth = off[rail.material as usize][k] / mean;
        eprintln!("rail channel {k}: gain {:.4} against {truth:.4}, {} pixels", rail.gain[k], rail.pixels[k]);
        assert!(rail.pixels[k] > 150, "channel {k}: the rail's face left {} pixels", rail.pixels[k]);
        assert!((rail.gain[k] / truth - 1.0).abs() < 0.01, "rail channel {k}: {:.4} against {truth:.4}", rail.gain[k]);
    }
    assert_clean(&core);
}
