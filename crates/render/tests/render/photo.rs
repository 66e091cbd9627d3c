//! Photo mode and the path-traced reference (Mitsuba 3, `tools/mitsuba_reference.py`).
//!
//! The Mitsuba tests need the venv `./ci/mitsuba-venv` makes (`./ci/test` makes it and sets
//! SUNSKY_REQUIRE_MITSUBA=1, so there they cannot skip). Renders are cached under
//! `target/path-traced/`, keyed by the CRC-32 of the twin's files, the tool and its arguments:
//! a change to the scene, the exporter or the tool renders afresh.

use sunsky_io::capture::read_exr_rgb;
use sunsky_render::photo::Footprint;
use sunsky_testkit::*;

/// Pixels away from silhouettes and sun-shadow edges: in the 5x5 neighbourhood every pixel is
/// foreground, with the same normal, a depth within 3 %, and the same sun visibility.
fn interior(c: &sunsky_io::capture::Capture) -> Vec<bool> {
    let (w, h) = (c.width as i64, c.height as i64);
    let depth = &c.depth;
    let mut m = vec![false; (w * h) as usize];
    for y in 2..h - 2 {
        for x in 2..w - 2 {
            let i = (y * w + x) as usize;
            if c.normal[i] == [0.0; 3] {
                continue;
            }
            let n0 = glam::Vec3::from(c.normal[i]);
            let ok = (-2..=2).all(|dy| {
                (-2..=2).all(|dx| {
                    let j = ((y + dy) * w + x + dx) as usize;
                    let n = glam::Vec3::from(c.normal[j]);
                    n != glam::Vec3::ZERO
                        && n.dot(n0) > 0.999
                        && (depth[j] - depth[i]).abs() < 0.03 * depth[i].abs()
                        && (c.sun_shadow[j] - c.sun_shadow[i]).abs() < 1e-3
                })
            });
            m[i] = ok;
        }
    }
    m
}

/// Largest per-channel relative difference of `a` from `b` at pixel i.
fn rel(a: &[[f32; 3]], b: &[[f32; 3]], i: usize) -> f64 {
    (0..3).map(|k| ((a[i][k] - b[i][k]).abs() / b[i][k].max(1e-6)) as f64).fold(0.0, f64::max)
}

#[test]
fn direct_only_path_tracing_matches_the_camera_view() {
    let Some(py) = mitsuba() else { return };
    let (w, h) = (160u32, 120u32);
    let core = core();
    for scene in ["wall_holes", "statue", "wall_roof", "bricks"] {
        let (_, r) = reference(&py, scene, w, h, 128, &["--no-object", "--direct-only"]);
        let (pw, ph, pt) = read_exr_rgb(&r.join("photo_direct.exr")).unwrap();
        assert_eq!((pw, ph), (w, h));
        let s = shipped(scene);
        let (cap, _) = render_scene(&core, s.clone(), config(w, h, 1024, 2048), 16, 256);
        // 8x8 samples: with 4x4 the thesis scenes' fine textures alias by about 1 % median.
        let (big, _) = render_scene(&core, s, config(8 * w, 8 * h, 1024, 2048), 16, 128);
        let boxed = box_downsample(&big.radiance, w, h, 8);
        let inner = interior(&cap);
        let n = (w * h) as usize;
        let fg: Vec<usize> = (0..n).filter(|&i| cap.normal[i] != [0.0; 3]).collect();
        let ins: Vec<usize> = (0..n).filter(|&i| inner[i]).collect();
        let stats = |px: &[usize], reference: &[[f32; 3]]| {
            let mut e: Vec<f64> = px.iter().map(|&i| rel(&pt, reference, i)).collect();
            (median(&mut e), quantile(&mut e, 0.9))
        };
        let frac = ins.len() as f64 / fg.len() as f64;
        let (m_box, p90_box) = stats(&ins, &boxed);
        let (m_ctr, p90_ctr) = stats(&ins, &cap.radiance);
        let (m_box_fg, _) = stats(&fg, &boxed);
        let (m_ctr_fg, _) = stats(&fg, &cap.radiance);
        eprintln!(
            "conformance {scene:10} interior {:.0} % of foreground | box-filtered: median {:.2} % p90 {:.2} % | pixel centre: median {:.2} % p90 {:.2} % | all foreground: box {:.2} %, centre {:.2} %",
            100.0 * frac, 100.0 * m_box, 100.0 * p90_box, 100.0 * m_ctr, 100.0 * p90_ctr, 100.0 * m_box_fg, 100.0 * m_ctr_fg
        );
        assert!(
            ins.len() >= 1500,
            "{scene}: only {} interior pixels ({:.0} % of the foreground)",
            ins.len(),
            100.0 * frac
        );
        assert!(
            m_box <= 0.01,
            "{scene}: direct-only path tracing differs from the camera view by a median {:.2} %",
            100.0 * m_box
        );
    }
    assert_clean(&core);
}

fn insert_settings(scene: &sunsky_io::scene::Scene) -> sunsky_render::insert::InsertSettings {
    let spot = scene.object_spot();
    sunsky_render::insert::InsertSettings {
        config: config(160, 120, 1024, 1024),
        lights: 256,
        ref_lights: 256,
        object: sunsky_render::insert::ObjectKind::Sphere,
        at: spot.position,
        radius: spot.radius,
        albedo: [0.8; 3],
        estimate: Default::default(),
    }
}

/// Photo mode never reads what the twin has no geometry for, and returns every pixel the
/// object cannot affect bit for bit, whatever the photo holds there (NaN, negative, huge).
#[test]
fn photo_insert_ignores_the_background_and_keeps_unaffected_pixels_bit_exact() {
    let core = core();
    let scene = shipped("wall_holes");
    let (cap, clean) = own_photo(&core, &scene, 160, 120);
    let s = insert_settings(&scene);
    let run_with = |photo: &sunsky_io::photo::Photo, footprint| {
        let request = sunsky_render::photo::PhotoRequest {
            config: s.config.clone(),
            lights: s.lights,
            footprint: Footprint::Samples(footprint),
            ..Default::default()
        };
        let object =
            sunsky_render::photo::PhotoObject { kind: s.object.clone(), at: s.at, radius: s.radius, albedo: s.albedo };
        request.insert(&core, &scene, &object, photo, None, &mut |_| {}).expect("photo insert runs")
    };
    // Footprint 1: the photo is sunsky's own point-sampled camera view.
    let run = |photo: &sunsky_io::photo::Photo| run_with(photo, 1);
    let a = run(&clean);
    // The background shows anything at all: a sky, black, garbage.
    let mut noisy = clean.clone();
    let mut k = 0u32;
    for (i, px) in noisy.radiance.iter_mut().enumerate() {
        if cap.normal[i] == [0.0; 3] {
            k += 1;
            *px = [[f32::NAN, 0.0, 0.0], [-5.0, 1e30, 3.0], [0.0; 3]][(k % 3) as usize];
        }
    }
    assert!(k > 1000, "the scene should show background ({k} pixels)");
    let b = run(&noisy);
    assert_eq!(a.metrics.estimate.la, b.metrics.estimate.la, "background pixels changed the estimate");
    assert_eq!(a.metrics.estimate.ld, b.metrics.estimate.ld);
    // The light is the one the photo was rendered with (sunsky's own world).
    for k in 0..3 {
        let (la, ld) = (b.metrics.estimate.la[k], b.metrics.estimate.ld[k]);
        assert!(
            (la / scene.light.la[k] as f64 - 1.0).abs() < 0.02 && (ld / scene.light.ld[k] as f64 - 1.0).abs() < 0.02,
            "{la} {ld}"
        );
    }
    let mut same = 0;
    for i in 0..noisy.radiance.len() {
        let af = &b.after;
        let unaffected = !af.is_object[i]
            && af.sun_shadow_before[i] == af.sun_shadow_after[i]
            && af.sky_visibility_before[i] == af.sky_visibility_after[i];
        if unaffected || af.normal[i] == [0.0; 3] {
            let (c, p) = (b.composite[i], noisy.radiance[i]);
            assert!((0..3).all(|k| c[k].to_bits() == p[k].to_bits()), "pixel {i}: {c:?} is not the photo's {p:?}");
            same += 1;
        }
    }
    assert!(same > noisy.radiance.len() / 2, "only {same} pixels unaffected");
    assert!(b.metrics.changed_pixels > 0 && b.changed.iter().filter(|&&c| c).count() == b.metrics.changed_pixels);
    // With a footprint (the composite made per sample and box-averaged), the pixels no sample
    // of which the object changes are still the photo's, bit for bit, and the object's
    // silhouette pixels blend object and scene. Untouched is decided per sample (the twin's
    // `after_samples`): a pixel's averages can agree to the last bit where a sample differs.
    let twin = sunsky_render::photo::PhotoTwin::render(
        &core,
        &scene,
        &s,
        noisy.width,
        noisy.height,
        2,
        Default::default(),
        &mut |_| {},
    )
    .expect("photo twin renders");
    let f = twin.insert(&noisy, None).expect("photo insert runs");
    let (mut same, mut blended) = (0, 0);
    let (w, t) = (noisy.width as usize, &twin.after_samples);
    for i in 0..noisy.radiance.len() {
        let af = &f.after;
        let (x, y) = (i % w, i / w);
        let unaffected = (0..4).all(|q| {
            let j = (2 * y + q / 2) * 2 * w + 2 * x + q % 2;
            let k = f.metrics.bounces as usize;
            let same_bounce = k == 0 || {
                let (b, a) = (&twin.bounce.before[k - 1], &twin.bounce.after[k - 1]);
                b.sky[j] == a.sky[j] && b.sun[j] == a.sun[j]
            };
            !t.is_object[j]
                && t.sun_shadow_before[j] == t.sun_shadow_after[j]
                && t.sky_visibility_before[j] == t.sky_visibility_after[j]
                && same_bounce
        });
        if unaffected || af.normal[i] == [0.0; 3] {
            let (c, p) = (f.composite[i], noisy.radiance[i]);
            assert!((0..3).all(|k| c[k].to_bits() == p[k].to_bits()), "footprint 2, pixel {i}: {c:?} vs {p:?}");
            same += 1;
        }
        let v = |c: [f32; 3]| c.iter().sum::<f32>();
        if af.is_object[i] && (v(f.composite[i]) - v(a.composite[i])).abs() > 1e-3 * v(a.composite[i]).abs() {
            blended += 1;
        }
    }
    assert!(same > noisy.radiance.len() / 2, "footprint 2: only {same} pixels unaffected");
    assert!(blended > 20, "footprint 2: {blended} object pixels differ from the point-sampled composite");
    assert_clean(&core);
}

/// The footprint averages the model's columns exactly: from a K x K digital view's averaged
/// albedo, c, s and normal plus its own `bounce` (the footprint's share), the estimator's
/// columns rho/pi (c + b_sky) and rho/pi (s max(0, n.l) + b_sun) are the means of the
/// point-sampled view's columns over each footprint, and the same holds for each bounce order.
/// Without the share they are not (bricks' gaps and textures: measured above 1e-3 relative).
#[test]
fn the_footprint_averages_the_models_columns_exactly() {
    use sunsky_model::model::{cos_incidence, sun_term};
    let core = core();
    let scene = shipped("bricks");
    let (w, h, k) = (40u32, 30u32, 3u32);
    let cfg = |w, h| config(w, h, 512, 512);
    let bounce = sunsky_render::renderer::BounceConfig { directions: 16, res: 64, bounces: 1, ..Default::default() };
    let (fine, fine_orders) =
        sunsky_render::photo::digital_view(&core, &scene, &cfg(w * k, h * k), 32, 1, Some(bounce)).unwrap();
    let (avg, orders) = sunsky_render::photo::digital_view(&core, &scene, &cfg(w, h), 32, k, Some(bounce)).unwrap();
    let own = avg.terms.as_ref().expect("footprint > 1: the footprint's share");
    let l: [f32; 3] = scene.sun_direction.normalize().into();
    let sun = |s: f32, n: [f32; 3]| sun_term(s.clamp(0.0, 1.0), cos_incidence(n, l), true) as f64;
    let (mut worst, mut worst_plain, mut worst_order, mut pixels) = (0.0f64, 0.0f64, 0.0f64, 0);
    for y in 0..h as usize {
        for x in 0..w as usize {
            let i = y * w as usize + x;
            if avg.normal[i] == [0.0; 3] {
                continue;
            }
            pixels += 1;
            for ch in 0..3 {
                let (mut a, mut b, mut ao, mut bo) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
                for dy in 0..k as usize {
                    for dx in 0..k as usize {
                        let j = (y * k as usize + dy) * (w * k) as usize + x * k as usize + dx;
                        let rho = fine.albedo[j][ch] as f64;
                        let c = fine.sky_visibility[j].clamp(0.0, 1.0) as f64;
                        a += rho * c;
                        b += rho * sun(fine.sun_shadow[j], fine.normal[j]);
                        ao += rho * (c + fine_orders[0].sky[j][ch] as f64);
                        bo += rho * (sun(fine.sun_shadow[j], fine.normal[j]) + fine_orders[0].sun[j][ch] as f64);
                    }
                }
                let m = (k * k) as f64;
                let (a, b, ao, bo) = (a / m, b / m, ao / m, bo / m);
                let rho = avg.albedo[i][ch] as f64;
                let (c, s) = (avg.sky_visibility[i] as f64, sun(avg.sun_shadow[i], avg.normal[i]));
                let rel = |got: f64, want: f64| (got - want).abs() / want.abs().max(1e-3);
                worst =
                    worst.max(rel(rho * (c + own.sky[i][ch] as f64), a)).max(rel(rho * (s + own.sun[i][ch] as f64), b));
                worst_plain = worst_plain.max(rel(rho * c, a)).max(rel(rho * s, b));
                let o = &orders[0];
                worst_order = worst_order
                    .max(rel(rho * (c + o.sky[i][ch] as f64), ao))
                    .max(rel(rho * (s + o.sun[i][ch] as f64), bo));
            }
        }
    }
    eprintln!(
        "{pixels} pixels: columns off by {worst:.2e} (order 1: {worst_order:.2e}); without the share {worst_plain:.2e}"
    );
    assert!(pixels > 300, "{pixels} foreground pixels");
    assert!(worst < 1e-4 && worst_order < 1e-4, "exact columns off by {worst:e} / {worst_order:e}");
    assert!(worst_plain > 1e-3, "separate averages already exact ({worst_plain:e}): the test lost its contrast");
}

/// `--sky auto` on sunsky's own camera views: rendered under the Hosek-Wilkie sky (the camera
/// view's hemisphere lights weighted by each channel's shape), the photo gets that sky and its
/// light back; rendered under the uniform sky, it keeps the uniform one.
#[test]
fn auto_sky_chooses_the_shape_a_photo_was_rendered_under() {
    use sunsky_model::sky::SkyModel;
    use sunsky_render::photo::{BounceSettings, Bounces};
    let core = core();
    let base = shipped("wall_holes");
    assert_eq!(base.sky, SkyModel::Uniform);
    for truth in [SkyModel::HosekWilkie { turbidity: 3.0 }, SkyModel::Uniform] {
        let scene = sunsky_io::scene::Scene { sky: truth, ..base.clone() };
        // Each channel of the photo rendered under that channel's shape (sunsky's camera
        // view takes one shape for all three: `FrameParams::sky_channel`).
        let mut r =
            sunsky_render::renderer::Renderer::new(core.clone(), scene.clone(), config(120, 90, 1024, 1024)).unwrap();
        let mut p = sunsky_render::renderer::FrameParams::from_scene(&scene, 64);
        p.lights = 64;
        let mut radiance = vec![[0.0f32; 3]; 120 * 90];
        for k in 0..3u8 {
            p.sky_channel = sunsky_model::sky::ShapeChannel::Rgb(k);
            let (cap, _) = render(&mut r, &p);
            radiance.iter_mut().zip(&cap.radiance).for_each(|(o, c)| o[k as usize] = c[k as usize]);
        }
        drop(r);
        let photo = sunsky_io::photo::Photo { kind: "exr", ..sunsky_io::photo::Photo::linear(120, 90, radiance) };
        let bounce = BounceSettings { bounces: Bounces::Fixed(0), coarse_check: false, ..Default::default() };
        let opts = sunsky_model::estimator::EstimateOptions::default();
        let chosen = sunsky_render::photo::sky_choice::choose_sky(
            &core,
            &base,
            &config(120, 90, 1024, 1024),
            64,
            1,
            bounce,
            &photo.radiance,
            None,
            &opts,
            &mut |_| {},
        )
        .expect("the choice runs");
        eprintln!("rendered under {truth}: chose {} ({})", chosen.model, chosen.report.reason);
        assert_eq!(chosen.model, truth, "{}", chosen.report.reason);
        assert_eq!(chosen.report.candidates.len(), 1 + sunsky_model::sky::AUTO_TURBIDITIES.len());
        let est = sunsky_model::estimator::estimate(&chosen.view.estimate_input(), &opts).unwrap();
        for k in 0..3 {
            let (la, ld) = (est.channels[k].la.unwrap(), est.channels[k].ld.unwrap());
            let (tla, tld) = (scene.light.la[k] as f64, scene.light.ld[k] as f64);
            assert!(
                ((la - tla) / tla).abs() < 0.01 && ((ld - tld) / tld).abs() < 0.01,
                "{truth}, channel {k}: La {la} (truth {tla}), Ld {ld} (truth {tld})"
            );
        }
    }
    assert_clean(&core);
}
