//! Photo mode and the path-traced reference (Mitsuba 3, `tools/mitsuba_reference.py`).
//!
//! The Mitsuba tests need the venv `./ci/mitsuba-venv` makes (`./ci/test` makes it and sets
//! SUNSKY_REQUIRE_MITSUBA=1, so there they cannot skip). Renders are cached under
//! `target/path-traced/`, keyed by the CRC-32 of the twin's files, the tool and its arguments:
//! a change to the scene, the exporter or the tool renders afresh.

/// Object + shadow PSNR of photo mode without bounce light (`--bounces 0`) on the path-traced
/// wall_holes photo (160x120, 64 spp, max_depth 6, the default footprint: 4x4, for the digital
/// and the after view): 37.8 dB measured with Mitsuba 3.9.1 on lavapipe (33.1 dB when the after
/// view took one sample per pixel), less 2.5 dB for another machine's floating point.
const PATH_TRACED_INSERT_MIN_DB: f64 = 35.3;
/// The same with bounce light (the default, `--bounces auto`): 41.3 dB measured, less 2.5 dB.
/// Issue 17's target is 35 dB.
const PATH_TRACED_INSERT_BOUNCE_MIN_DB: f64 = 38.8;

mod common;
use common::*;
use std::path::{Path, PathBuf};
use sunsky::capture::read_exr_rgb;
use sunsky::insert::photo::Footprint;

/// The venv's python, or None (skip) where there is none and the suite does not require it.
fn mitsuba() -> Option<PathBuf> {
    if let Ok(p) = std::env::var("SUNSKY_MITSUBA_PYTHON") {
        return Some(p.into());
    }
    let local = repo().join(".venv-mitsuba/bin/python");
    if local.exists() {
        return Some(local);
    }
    assert!(
        std::env::var_os("SUNSKY_REQUIRE_MITSUBA").is_none(),
        "SUNSKY_REQUIRE_MITSUBA is set but there is no Mitsuba venv: run ./ci/mitsuba-venv"
    );
    eprintln!("skipped: no Mitsuba venv (run ./ci/mitsuba-venv; ./ci/test requires it)");
    None
}

fn run_ok(cmd: &mut std::process::Command) -> String {
    let out = cmd.output().expect("command runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{cmd:?} failed: {err}");
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The twin of shipped `scene` (its default object) and its path-traced references. One call
/// at a time: the twin's folder is rewritten each call (a test running beside would read it
/// half-written), and a render two tests need is made once (the second finds it cached).
fn reference(python: &Path, scene: &str, w: u32, h: u32, spp: u32, extra: &[&str]) -> (PathBuf, PathBuf) {
    static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());
    // A test that panicked inside left nothing half-done that the next call does not redo.
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let base = repo().join("target/path-traced");
    let twin = base.join(format!("twin-{scene}"));
    let _ = std::fs::remove_dir_all(&twin);
    run_ok(sunsky().args(["twin", &format!("scenes/{scene}.toml"), "--out"]).arg(&twin));
    let mut h32 = crc32fast::Hasher::new();
    let mut names: Vec<_> = std::fs::read_dir(&twin).unwrap().map(|e| e.unwrap().path()).collect();
    names.sort();
    for p in names {
        h32.update(p.file_name().unwrap().as_encoded_bytes());
        h32.update(&std::fs::read(p).unwrap());
    }
    h32.update(&std::fs::read(repo().join("tools/mitsuba_reference.py")).unwrap());
    let args: Vec<String> = ["--width", &w.to_string(), "--height", &h.to_string(), "--spp", &spp.to_string()]
        .iter()
        .map(|s| s.to_string())
        .chain(extra.iter().map(|s| s.to_string()))
        .collect();
    h32.update(args.join(" ").as_bytes());
    let out = base.join(format!("{scene}-{w}x{h}-{spp}-{:08x}", h32.finalize()));
    if !out.join("reference.json").exists() {
        run_ok(
            std::process::Command::new(python)
                .arg(repo().join("tools/mitsuba_reference.py"))
                .arg(&twin)
                .arg("--out")
                .arg(&out)
                .args(&args),
        );
    }
    (twin, out)
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[((v.len() - 1) as f64 * q) as usize]
}

/// Pixels away from silhouettes and sun-shadow edges: in the 5x5 neighbourhood every pixel is
/// foreground, with the same normal, a depth within 3 %, and the same sun visibility.
fn interior(c: &sunsky::capture::Capture) -> Vec<bool> {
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
                        && (c.shadow[j] - c.shadow[i]).abs() < 1e-3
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

/// Box-averages a (w*f) x (h*f) image down by f.
fn downsample(v: &[[f32; 3]], w: u32, h: u32, f: u32) -> Vec<[f32; 3]> {
    let mut out = vec![[0.0f32; 3]; (w * h) as usize];
    for y in 0..h {
        for x in 0..w {
            let mut s = [0.0f64; 3];
            for dy in 0..f {
                for dx in 0..f {
                    let p = v[((y * f + dy) * w * f + x * f + dx) as usize];
                    (0..3).for_each(|k| s[k] += p[k] as f64);
                }
            }
            out[(y * w + x) as usize] = s.map(|t| (t / (f * f) as f64) as f32);
        }
    }
    out
}

/// Conformance: Mitsuba's direct-only render (max_depth 2, box pixel filter) and sunsky's own
/// camera view agree within 1 % median per pixel away from silhouettes and shadow edges, on
/// each thesis scene, where sunsky's view is given the photo's pixel footprint (8x8 samples per
/// pixel, box-averaged). Printed beside it: what the pixel-centre G-buffer sample costs (the
/// thesis scenes' textures are fine-grained: a pixel covers many texels), and both over every
/// foreground pixel (silhouettes and shadow edges included).
/// The worst relative La/Ld error of `estimate --json` output against `scene`'s light.
fn worst_json_error(j: &serde_json::Value, scene: &sunsky::scene::Scene) -> f64 {
    (0..3)
        .map(|k| {
            let la = (j["La"][k].as_f64().unwrap() / scene.la[k] as f64 - 1.0).abs();
            let ld = (j["Ld"][k].as_f64().unwrap() / scene.ld[k] as f64 - 1.0).abs();
            la.max(ld)
        })
        .fold(0.0, f64::max)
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
        let boxed = downsample(&big.radiance, w, h, 8);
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

/// A photo from sunsky's own camera view of `scene` (the light it was rendered with is the truth).
fn own_photo(
    core: &std::sync::Arc<sunsky::vk::VulkanCore>,
    scene: &sunsky::scene::Scene,
    w: u32,
    h: u32,
) -> (sunsky::capture::Capture, sunsky::estimate_io::Photo) {
    let (cap, _) = render_scene(core, scene.clone(), config(w, h, 1024, 1024), 256, 256);
    let photo = sunsky::estimate_io::Photo {
        width: w,
        height: h,
        radiance: cap.radiance.clone(),
        clipped: vec![false; (w * h) as usize],
        clip_level: None,
        kind: "exr",
    };
    (cap, photo)
}

fn insert_settings(scene: &sunsky::scene::Scene) -> sunsky::insert::InsertSettings {
    let spot = scene.object_spot();
    sunsky::insert::InsertSettings {
        config: config(160, 120, 1024, 1024),
        lights: 256,
        ref_lights: 256,
        object: sunsky::insert::ObjectKind::Sphere,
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
    let run_with = |photo: &sunsky::estimate_io::Photo, footprint| {
        sunsky::insert::photo::run_photo(
            &core,
            &scene,
            &s,
            photo,
            1.0,
            None,
            Footprint::Samples(footprint),
            Default::default(),
            sunsky::insert::sky_choice::SkyArg::Scene,
            &mut |_| {},
        )
        .expect("photo insert runs")
    };
    // Footprint 1: the photo is sunsky's own point-sampled camera view.
    let run = |photo: &sunsky::estimate_io::Photo| run_with(photo, 1);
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
            (la / scene.la[k] as f64 - 1.0).abs() < 0.02 && (ld / scene.ld[k] as f64 - 1.0).abs() < 0.02,
            "{la} {ld}"
        );
    }
    let mut same = 0;
    for i in 0..noisy.radiance.len() {
        let af = &b.after;
        let unaffected = !af.is_object[i] && af.s_before[i] == af.s_after[i] && af.c_before[i] == af.c_after[i];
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
    let twin = sunsky::insert::photo::PhotoTwin::render(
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
    let f = twin.insert(&noisy, 1.0, None).expect("photo insert runs");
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
            !t.is_object[j] && t.s_before[j] == t.s_after[j] && t.c_before[j] == t.c_after[j] && same_bounce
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

/// `estimate --photo` and `insert --photo` from the command line: an 8-bit sRGB PNG and a JPEG
/// of sunsky's own view (exposure applied, saturated pixels not used), and clear refusals.
#[test]
fn photo_mode_from_the_command_line() {
    let core = core();
    let scene = shipped("wall_holes");
    let (_, clean) = own_photo(&core, &scene, 160, 120);
    let dir = tempdir();
    let exposure = 1.5f32;
    let enc = |v: &[[f32; 3]]| -> Vec<u8> {
        v.iter().flat_map(|p| p.map(|x| sunsky::colour::srgb_encode(x * exposure))).collect()
    };
    let png = dir.path().join("photo.png");
    sunsky::output::write_png(&png, 160, 120, &enc(&clean.radiance)).unwrap();
    let jpg = dir.path().join("photo.jpg");
    image::RgbImage::from_raw(160, 120, enc(&clean.radiance))
        .unwrap()
        .save_with_format(&jpg, image::ImageFormat::Jpeg)
        .unwrap();
    let exr = dir.path().join("photo.exr");
    sunsky::capture::write_exr_rgb(&exr, 160, 120, &clean.radiance).unwrap();
    for (photo, limit) in [(&exr, 0.02), (&png, 0.05), (&jpg, 0.15)] {
        let e = if photo == &exr { "1" } else { "1.5" };
        let o = sunsky()
            .args([
                "estimate",
                "scenes/wall_holes.toml",
                "--json",
                "--validation",
                "--lights",
                "64",
                // sunsky's own camera view is point-sampled: one sample per pixel.
                "--footprint",
                "1",
                "--exposure",
                e,
                "--photo",
            ])
            .arg(photo)
            .output()
            .unwrap();
        let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        // EXR is the photo sunsky rendered: `ok`. 8-bit sources may be `uncertain` (exit 3):
        // JPEG's blocks move the misfit check.
        let code = o.status.code();
        assert!(
            code == Some(0) || (photo != &exr && code == Some(3)),
            "{}: exit {code:?}, status {}",
            photo.display(),
            j["status"]
        );
        assert_eq!(j["status"] == "ok", code == Some(0));
        assert_eq!(j["layout"], "photo");
        for k in 0..3 {
            let la = j["La"][k].as_f64().unwrap();
            let ld = j["Ld"][k].as_f64().unwrap();
            eprintln!("{}: La {la:.4} Ld {ld:.4}", photo.display());
            assert!((la / scene.la[k] as f64 - 1.0).abs() < limit, "{}: La {la} vs {}", photo.display(), scene.la[k]);
            assert!((ld / scene.ld[k] as f64 - 1.0).abs() < limit, "{}: Ld {ld} vs {}", photo.display(), scene.ld[k]);
        }
    }
    let out = dir.path().join("ins");
    let o = sunsky()
        .args(["insert", "scenes/wall_holes.toml", "--validation", "--json", "--lights", "64", "--footprint", "1"])
        .arg("--photo")
        .arg(&exr)
        .arg("--truth")
        .arg(&exr)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(matches!(o.status.code(), Some(0) | Some(3)), "{}", String::from_utf8_lossy(&o.stderr));
    let m: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(m["mode"], "photo");
    assert!(m["truth"]["psnr_db"]["image"].as_f64().is_some());
    for f in ["composite.exr", "composite.png", "compare.png", "metrics.json"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let (w, h, comp) = read_exr_rgb(&out.join("composite.exr")).unwrap();
    assert_eq!((w, h, comp.len()), (160, 120, clean.radiance.len()));
    let not_image = dir.path().join("notes.txt");
    std::fs::write(&not_image, "hello").unwrap();
    let small = dir.path().join("small.exr");
    sunsky::capture::write_exr_rgb(&small, 80, 60, &clean.radiance[..4800]).unwrap();
    let ps = png.to_str().unwrap();
    assert_clear_errors(&[
        (
            vec!["estimate", "scenes/wall_holes.toml", "--photo", not_image.to_str().unwrap()],
            "neither OpenEXR, PNG nor JPEG",
        ),
        (vec!["estimate", "scenes/wall_holes.toml", "--photo", "missing.exr"], "missing.exr"),
        (vec!["estimate", "scenes/wall_holes.toml", "--photo", ps, "--exposure", "0"], "--exposure"),
        (vec!["estimate", "scenes/wall_holes.toml", "--photo", ps, "--radiance", ps], "--radiance"),
        (vec!["estimate", "scenes", "--photo", ps], "scenes"),
        (vec!["estimate", "scenes/wall_holes.toml", "--photo", ps, "--footprint", "9"], "--footprint"),
        (vec!["estimate", "scenes/wall_holes.toml", "--photo", ps, "--bounces", "9"], "--bounces"),
        (vec!["estimate", "scenes/wall_holes.toml", "--photo", ps, "--bounces", "-1"], "--bounces"),
        (
            vec!["estimate", "scenes/wall_holes.toml", "--photo", ps, "--bounces", "1", "--bounce-res", "8"],
            "--bounce-res",
        ),
        (
            vec!["estimate", "scenes/wall_holes.toml", "--photo", ps, "--bounces", "1", "--bounce-directions", "4"],
            "--bounce-directions",
        ),
        (vec!["estimate", "scenes/wall_holes.toml", "--photo", ps, "--footprint", "-1"], "--footprint"),
        (vec!["estimate", "scenes/wall_holes.toml", "--photo", ps, "--footprint", "big"], "--footprint"),
        (
            vec![
                "insert",
                "--photo",
                ps,
                "--truth",
                small.to_str().unwrap(),
                "--out",
                dir.path().join("x").to_str().unwrap(),
            ],
            "same size",
        ),
        (vec!["insert", "--photo", ps, "--width", "100", "--out", dir.path().join("y").to_str().unwrap()], "--width"),
        (vec!["insert", "--truth", ps, "--out", dir.path().join("z").to_str().unwrap()], "--photo"),
    ]);
    assert_clean(&core);
}

/// Photo mode on a path-traced photo (interreflections, max_depth 6) of a thesis scene: the
/// composite against the path-traced photo with the object really there. The bound is the
/// figure measured (docs/path-traced-reference.md) less a margin for Monte Carlo noise.
#[test]
fn photo_insert_on_a_path_traced_photo() {
    let Some(py) = mitsuba() else { return };
    let (_, r) = reference(&py, "wall_holes", 160, 120, 64, &[]);
    let dir = tempdir();
    let out = dir.path().join("ins");
    let o = sunsky()
        .args(["insert", "scenes/wall_holes.toml", "--validation", "--json", "--bounces", "0", "--photo"])
        .arg(r.join("photo.exr"))
        .arg("--truth")
        .arg(r.join("photo_object.exr"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(matches!(o.status.code(), Some(0) | Some(3)), "{}", String::from_utf8_lossy(&o.stderr));
    let m: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let psnr = m["truth"]["psnr_db"]["object_and_shadow"].as_f64().unwrap();
    eprintln!("path-traced photo insert: {}", serde_json::to_string(&m).unwrap());
    assert!(psnr >= PATH_TRACED_INSERT_MIN_DB, "object+shadow PSNR {psnr:.1} dB against the path-traced truth");
    // The sky the photo shows is the photo's, bit for bit.
    let (_, _, photo) = read_exr_rgb(&r.join("photo.exr")).unwrap();
    let (_, _, comp) = read_exr_rgb(&out.join("composite.exr")).unwrap();
    let same = photo.iter().zip(&comp).filter(|(a, b)| (0..3).all(|k| a[k].to_bits() == b[k].to_bits())).count();
    assert!(same > photo.len() / 3, "only {same} of {} pixels kept bit for bit", photo.len());

    // With bounce light (the default, `--bounces auto`): two bounces chosen, status ok, and the
    // composite closer to the truth (41.3 against 37.8 dB measured, the object alone 35.5
    // against 29.4: the object gets the light the ground and wall reflect, the shadow loses the
    // bounce light the object blocks).
    let out = dir.path().join("ins-bounces");
    let o = sunsky()
        .args(["insert", "scenes/wall_holes.toml", "--validation", "--json", "--photo"])
        .arg(r.join("photo.exr"))
        .arg("--truth")
        .arg(r.join("photo_object.exr"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let b: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    eprintln!("with bounces: {}", serde_json::to_string(&b).unwrap());
    assert_eq!((b["bounces"].as_u64(), b["status"].as_str()), (Some(2), Some("ok")), "{b}");
    let with = b["truth"]["psnr_db"]["object_and_shadow"].as_f64().unwrap();
    let object = |m: &serde_json::Value| m["truth"]["psnr_db"]["object"].as_f64().unwrap();
    assert!(with >= PATH_TRACED_INSERT_BOUNCE_MIN_DB, "object+shadow PSNR with bounces {with:.2} dB");
    assert!(with > psnr + 2.0, "object+shadow PSNR with bounces {with:.2} dB, without {psnr:.2} dB");
    assert!(object(&b) > object(&m) + 3.0, "object PSNR with bounces {:.2}, without {:.2}", object(&b), object(&m));
}

/// `eval --path-traced`: the second reference beside the first, and honest status on misfit.
/// On statue's interreflected photos the estimate errs by about 20 % while every fit
/// statistic looks fine; without the misfit check all four sun-strength steps said `ok`.
#[test]
fn eval_against_the_path_tracer_never_says_ok_when_far_off() {
    let Some(py) = mitsuba() else { return };
    let (_, r) = reference(&py, "statue", 160, 120, 64, &[]);
    let dir = tempdir();
    let refs = dir.path().join("refs");
    std::fs::create_dir_all(refs.join("statue")).unwrap();
    for e in std::fs::read_dir(&r).unwrap() {
        let p = e.unwrap().path();
        std::fs::copy(&p, refs.join("statue").join(p.file_name().unwrap())).unwrap();
    }
    let out = dir.path().join("eval");
    let args = [
        "eval",
        "--protocol",
        "sun-strength",
        "--scene",
        "statue",
        "--lights",
        "64",
        "--width",
        "160",
        "--height",
        "120",
        "--quiet",
        "--validation",
        // The model without bounce light: the misfit check must keep it from saying `ok`.
        "--bounces",
        "0",
    ];
    // A missing reference is named before anything is rendered.
    let o = sunsky()
        .args(args)
        .arg("--path-traced")
        .arg(dir.path().join("nowhere"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        !o.status.success() && String::from_utf8_lossy(&o.stderr).contains("nowhere"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(!out.exists(), "--out created before the references were checked");
    run_ok(sunsky().args(args).arg("--path-traced").arg(&refs).arg("--out").arg(&out));
    let j: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("path-traced.json")).unwrap()).unwrap();
    let results = j["results"].as_array().unwrap();
    assert_eq!(j["footprint"], "auto (4)", "photo mode's default footprint at 160x120");
    assert_eq!(results.len(), 8, "4 steps x (interreflected, direct-only)");
    for r in results {
        let (worst, status) = (r["worst_error"].as_f64().unwrap(), r["status"].as_str().unwrap());
        eprintln!("{} step {}: worst error {:.1} % status {status}", r["photo"], r["setting"], 100.0 * worst);
        assert!(!(status == "ok" && worst > 0.10), "ok while {:.1} % off: {r}", 100.0 * worst);
        if r["photo"] == "full" {
            assert!(
                worst > 0.10,
                "statue's interreflected photos were expected far off (the model lacks bounce light)"
            );
        }
    }
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("## Against the path tracer"), "report.md lacks the second reference");
}

/// The pixel footprint: on a direct-only path-traced photo of wall_holes (fine textures), the
/// digital view sampled at the pixel centre errs by about 13 %; with 4x4 samples per photo
/// pixel, box-averaged (`--footprint 4`, what the default `auto` picks at 160x120), by under
/// 2 %, and the status is `ok`.
#[test]
fn the_photo_footprint_carries_the_direct_only_accuracy() {
    let Some(py) = mitsuba() else { return };
    let (_, r) = reference(&py, "wall_holes", 160, 120, 64, &[]);
    let scene = shipped("wall_holes");
    let worst = |footprint: Option<&str>| {
        let mut c = sunsky();
        c.args(["estimate", "scenes/wall_holes.toml", "--json", "--validation"]);
        if let Some(k) = footprint {
            c.args(["--footprint", k]);
        }
        let o = c.arg("--photo").arg(r.join("photo_direct.exr")).output().unwrap();
        let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let expect = footprint.map_or(4, |k| k.parse().unwrap());
        assert_eq!(j["footprint"], expect, "--footprint {footprint:?} ran with {}", j["footprint"]);
        let w = worst_json_error(&j, &scene);
        eprintln!("--footprint {footprint:?}: worst error {:.2} %, status {}", 100.0 * w, j["status"]);
        (w, j["status"].as_str().unwrap().to_string())
    };
    let (centre, _) = worst(Some("1"));
    let (boxed, status) = worst(None);
    assert!(centre > 0.05, "pixel-centre error {:.2} %: the footprint test lost its contrast", 100.0 * centre);
    assert!(boxed < 0.02 && status == "ok", "with the footprint: {:.2} %, {status}", 100.0 * boxed);
}

/// Bounce light (issue 17): on the interreflected path-traced photo of wall_holes (160x120, 64
/// spp, max_depth 6), the fit with two bounces of light off the twin (`--bounces 2`, bounce maps
/// of 64 directions at 128^2) errs by 0.5 % and says `ok`; the same photo with `--bounces 0`
/// errs by 18 % and does not say `ok`; the direct-only photo fitted with bounces errs by 18 %
/// the other way and does not say `ok` either. The columns carry the gain.
#[test]
fn bounce_columns_carry_the_interreflected_accuracy() {
    let Some(py) = mitsuba() else { return };
    let (_, r) = reference(&py, "wall_holes", 160, 120, 64, &[]);
    let scene = shipped("wall_holes");
    let fit = |photo: &str, bounces: &str| {
        let o = sunsky()
            .args(["estimate", "scenes/wall_holes.toml", "--json", "--validation", "--bounces", bounces, "--photo"])
            .arg(r.join(photo))
            .output()
            .unwrap();
        let j: serde_json::Value = serde_json::from_slice(&o.stdout)
            .unwrap_or_else(|e| panic!("{photo} --bounces {bounces}: {e}: {}", String::from_utf8_lossy(&o.stderr)));
        match bounces {
            "auto" => {
                let chosen = j["bounces"].as_u64().unwrap();
                let want_none = photo == "photo_direct.exr";
                assert_eq!(chosen == 0, want_none, "auto chose {chosen} bounces for {photo}: {}", j["bounces_choice"]);
            }
            k => assert_eq!(j["bounces"], k.parse::<u32>().unwrap(), "{j}"),
        }
        let w = worst_json_error(&j, &scene);
        eprintln!("{photo} --bounces {bounces}: worst error {:.2} %, status {}", 100.0 * w, j["status"]);
        (w, j["status"].as_str().unwrap().to_string())
    };
    let (with, status) = fit("photo.exr", "2");
    assert!(with < 0.02 && status == "ok", "interreflected photo with 2 bounces: {:.2} %, {status}", 100.0 * with);
    let (without, status) = fit("photo.exr", "0");
    assert!(without > 0.10 && status != "ok", "without bounces: {:.2} %, {status}", 100.0 * without);
    let (direct, status) = fit("photo_direct.exr", "2");
    assert!(direct > 0.10 && status != "ok", "direct-only photo with bounces: {:.2} %, {status}", 100.0 * direct);
    // `--bounces auto` tells the two photos apart by held-out residual: bounces for the
    // interreflected one, none for the direct-only one (measured: 2 and 0).
    let (auto_full, status) = fit("photo.exr", "auto");
    assert!(auto_full < 0.02 && status == "ok", "auto, interreflected: {:.2} %, {status}", 100.0 * auto_full);
    let (auto_direct, status) = fit("photo_direct.exr", "auto");
    assert!(auto_direct < 0.02 && status == "ok", "auto, direct-only: {:.2} %, {status}", 100.0 * auto_direct);
}

/// `--bounces 0` keeps the model without bounce light but checks it against the fits with
/// bounces (held-out residual): bricks' interreflected photo at the scene's own sun errs by
/// 41 % and said `ok` before this check (the misfit column moved La/Ld by only 6 %); now it
/// says `uncertain`, and why.
#[test]
fn without_bounces_the_status_says_what_the_photo_lacks() {
    let Some(py) = mitsuba() else { return };
    let (_, r) = reference(&py, "bricks", 160, 120, 64, &[]);
    let scene = shipped("bricks");
    let o = sunsky()
        .args(["estimate", "scenes/bricks.toml", "--json", "--validation", "--bounces", "0", "--photo"])
        .arg(r.join("photo.exr"))
        .output()
        .unwrap();
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let w = (0..3).map(|k| (j["La"][k].as_f64().unwrap() / scene.la[k] as f64 - 1.0).abs()).fold(0.0, f64::max);
    eprintln!("bricks --bounces 0: La worst {:.1} %, {} ({})", 100.0 * w, j["status"], j["reason"]);
    assert!(w > 0.10, "bricks' interreflected photo was expected far off without bounces: {:.1} %", 100.0 * w);
    assert_eq!(j["status"], "uncertain", "{j}");
    assert_eq!(j["bounces"], 0);
    assert_eq!(j["bounces_choice"]["mode"], "check");
    assert!(j["reason"].as_str().unwrap().contains("prefers"), "{}", j["reason"]);
}

/// The study's bounces axis (`sunsky study --path-traced`): on wall_holes' interreflected
/// path-traced photo, at every N, two bounces take the error below 2 % where none leave it
/// above 10 %, the cost counts the K orders baked, and the auto pick (no truth) chooses bounces.
#[test]
fn the_study_charts_bounces_against_the_path_tracer() {
    let Some(py) = mitsuba() else { return };
    let (_, r) = reference(&py, "wall_holes", 160, 120, 64, &[]);
    let dir = tempdir();
    let refs = dir.path().join("refs");
    std::fs::create_dir_all(refs.join("wall_holes")).unwrap();
    for e in std::fs::read_dir(&r).unwrap() {
        let p = e.unwrap().path();
        std::fs::copy(&p, refs.join("wall_holes").join(p.file_name().unwrap())).unwrap();
    }
    let out = dir.path().join("study");
    run_ok(
        sunsky()
            .args(["study", "scenes/wall_holes.toml", "--quiet", "--validation", "--auto"])
            .args(["--lights", "16,64", "--shadow-res", "512", "--repeats", "1", "--width", "160", "--height", "120"])
            .args(["--ref-lights", "256", "--ref-shadow-res", "512", "--c-ref-lights", "256", "--bounces", "0,2"])
            .arg("--path-traced")
            .arg(&refs)
            .arg("--out")
            .arg(&out),
    );
    let b: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("bounces.json")).unwrap()).unwrap();
    let results = b["results"].as_array().unwrap();
    assert_eq!(results.len(), 4, "2 N x 1 R x 2 K");
    for n in [16, 64] {
        let at = |k: u64| results.iter().find(|x| x["lights"] == n && x["bounces"] == k).unwrap();
        let (none, two) = (at(0), at(2));
        let (e0, e2) = (none["err"].as_f64().unwrap(), two["err"].as_f64().unwrap());
        eprintln!("N = {n}: K = 0 {:.2} %, K = 2 {:.2} %", 100.0 * e0, 100.0 * e2);
        assert!(e0 > 0.10 && e2 < 0.02, "N = {n}: K = 0 {e0}, K = 2 {e2}");
        // What the cost counts, not how long it took (timing is the report's, not a test's).
        assert_eq!((none["orders_baked"].as_u64(), two["orders_baked"].as_u64()), (Some(0), Some(2)));
    }
    let auto = &b["summaries"][0]["auto"];
    assert!(auto["bounces"].as_u64().unwrap() >= 1 && auto["err"].as_f64().unwrap() < 0.02, "{auto}");
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("## Bounces (against the path tracer)"));
    assert!(out.join("charts/wall_holes_bounces.png").is_file() && out.join("charts/wall_holes_bounces.svg").is_file());
}

/// The discretization check (issue 17's calibration): on wall_roof's interreflected
/// path-traced photo the standard errors without it (pixel noise, the tile jackknife, the
/// consistency of the image's parts) miss what the digital view's discretization leaves
/// (measured: the truth within 2 of them in 3 of 6 terms, La 1.2-2.2 % high, mostly the bounce
/// maps'); with it, the default, the estimate from a digital view with every discretization
/// halved joins them (|fine - coarse| in quadrature) and the truth is within 2 in all six.
#[test]
fn the_discretization_check_makes_the_standard_errors_cover_the_truth() {
    let Some(py) = mitsuba() else { return };
    let (_, r) = reference(&py, "wall_roof", 160, 120, 64, &[]);
    let scene = shipped("wall_roof");
    let fit = |check: bool| {
        let mut c = sunsky();
        c.args(["estimate", "scenes/wall_roof.toml", "--json", "--validation"]);
        if !check {
            c.arg("--no-coarse-check");
        }
        let o = c.arg("--photo").arg(r.join("photo.exr")).output().unwrap();
        let j: serde_json::Value = serde_json::from_slice(&o.stdout)
            .unwrap_or_else(|e| panic!("check {check}: {e}: {}", String::from_utf8_lossy(&o.stderr)));
        let mut n = 0;
        let mut se = vec![];
        for (t, truth) in [("La", scene.la), ("Ld", scene.ld)] {
            for k in 0..3 {
                let (v, s) = (j[t][k].as_f64().unwrap(), j[format!("{t}_stderr")][k].as_f64().unwrap());
                let d = &j[format!("{t}_discretization")][k];
                assert_eq!(d.is_null(), !check, "{t}_discretization with check {check}: {j}");
                n += ((v - truth[k] as f64).abs() <= 2.0 * s) as usize;
                se.push(s);
            }
        }
        eprintln!(
            "discretization check {check}: truth within 2 stderr in {n} of 6 terms, status {}, stderr {se:?}",
            j["status"]
        );
        (n, se, j["bounces"].clone())
    };
    let (with, _, k_with) = fit(true);
    let (without, _, k_without) = fit(false);
    assert_eq!(k_with, k_without, "the check does not change the model");
    assert_eq!(with, 6, "with the check: {with} of 6 terms within 2 stderr");
    assert!(without <= 3, "without the check {without} of 6 terms: the test lost its contrast");
}

/// The footprint averages the model's columns exactly: from a K x K digital view's averaged
/// albedo, c, s and normal plus its own `bounce` (the footprint's share), the estimator's
/// columns rho/pi (c + b_sky) and rho/pi (s max(0, n.l) + b_sun) are the means of the
/// point-sampled view's columns over each footprint, and the same holds for each bounce order.
/// Without the share they are not (bricks' gaps and textures: measured above 1e-3 relative).
#[test]
fn the_footprint_averages_the_models_columns_exactly() {
    use sunsky::model::{cos_incidence, sun_term};
    let core = core();
    let scene = shipped("bricks");
    let (w, h, k) = (40u32, 30u32, 3u32);
    let cfg = |w, h| config(w, h, 512, 512);
    let bounce = sunsky::renderer::BounceConfig { directions: 16, res: 64, bounces: 1 };
    let (fine, fine_orders) =
        sunsky::insert::photo::digital_view(&core, &scene, &cfg(w * k, h * k), 32, 1, Some(bounce)).unwrap();
    let (avg, orders) = sunsky::insert::photo::digital_view(&core, &scene, &cfg(w, h), 32, k, Some(bounce)).unwrap();
    let own = avg.bounce.as_ref().expect("footprint > 1: the footprint's share");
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
                        let c = fine.ambient[j].clamp(0.0, 1.0) as f64;
                        a += rho * c;
                        b += rho * sun(fine.shadow[j], fine.normal[j]);
                        ao += rho * (c + fine_orders[0].sky[j][ch] as f64);
                        bo += rho * (sun(fine.shadow[j], fine.normal[j]) + fine_orders[0].sun[j][ch] as f64);
                    }
                }
                let m = (k * k) as f64;
                let (a, b, ao, bo) = (a / m, b / m, ao / m, bo / m);
                let rho = avg.albedo[i][ch] as f64;
                let (c, s) = (avg.ambient[i] as f64, sun(avg.shadow[i], avg.normal[i]));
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

/// `--sun-search refine` on wall_holes' path-traced photo (interreflected, 160x120, 64 spp)
/// from a sun 9 degrees of elevation and 14 of azimuth off: within 2 degrees of the sun
/// Mitsuba rendered (measured 0.32), determined; the estimate uses it and stays within 2 %.
#[test]
fn the_sun_search_finds_the_sun_of_a_path_traced_photo() {
    let Some(py) = mitsuba() else { return };
    let (_, r) = reference(&py, "wall_holes", 160, 120, 64, &[]);
    let scene = shipped("wall_holes");
    let text = std::fs::read_to_string(repo().join("scenes/wall_holes.toml")).unwrap();
    let off = text
        .replace("elevation_deg = 40", "elevation_deg = 49")
        .replace("azimuth_deg = 200", "azimuth_deg = 214")
        .replace("\"assets/", &format!("\"{}/", repo().join("scenes/assets").display()));
    assert_ne!(off, text, "the scene's sun lines changed: update this test");
    let tmp = tempdir();
    let path = tmp.path().join("wall_holes-off.toml");
    std::fs::write(&path, off).unwrap();
    let o = sunsky()
        .arg("estimate")
        .arg(&path)
        .args(["--json", "--validation", "--sun-search", "refine", "--photo"])
        .arg(r.join("photo.exr"))
        .output()
        .unwrap();
    let j: serde_json::Value =
        serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&o.stderr)));
    let s = &j["sun_search"];
    let d = glam::Vec3::new(
        s["direction"][0].as_f64().unwrap() as f32,
        s["direction"][1].as_f64().unwrap() as f32,
        s["direction"][2].as_f64().unwrap() as f32,
    );
    let err = sunsky::sun_search::angle_deg(d, scene.sun_direction);
    let worst = worst_json_error(&j, &scene);
    eprintln!(
        "path-traced sun search: {err:.2} deg off, {} candidates, La/Ld worst {:.2} %",
        s["candidates"],
        100.0 * worst
    );
    assert!(err <= 2.0 && s["determined"] == true, "{err} deg: {s}");
    assert!(worst < 0.02, "with the sun found: {:.2} %", 100.0 * worst);
}

/// `--sky auto` on sunsky's own camera views: rendered under the Hosek-Wilkie sky (the camera
/// view's hemisphere lights weighted by each channel's shape), the photo gets that sky and its
/// light back; rendered under the uniform sky, it keeps the uniform one.
#[test]
fn auto_sky_chooses_the_shape_a_photo_was_rendered_under() {
    use sunsky::insert::photo::{BounceSettings, Bounces};
    use sunsky::sky::SkyModel;
    let core = core();
    let base = shipped("wall_holes");
    assert_eq!(base.sky, SkyModel::Uniform);
    for truth in [SkyModel::HosekWilkie { turbidity: 3.0 }, SkyModel::Uniform] {
        let scene = sunsky::scene::Scene { sky: truth, ..base.clone() };
        // Each channel of the photo rendered under that channel's shape (sunsky's camera
        // view takes one shape for all three: `FrameParams::sky_channel`).
        let mut r = sunsky::renderer::Renderer::new(core.clone(), scene.clone(), config(120, 90, 1024, 1024)).unwrap();
        let mut p = sunsky::renderer::FrameParams::from_scene(&scene, 64);
        p.lights = 64;
        let mut radiance = vec![[0.0f32; 3]; 120 * 90];
        for k in 0..3u8 {
            p.sky_channel = sunsky::sky::ShapeChannel::Rgb(k);
            let (cap, _) = render(&mut r, &p);
            radiance.iter_mut().zip(&cap.radiance).for_each(|(o, c)| o[k as usize] = c[k as usize]);
        }
        drop(r);
        let photo = sunsky::estimate_io::Photo {
            width: 120,
            height: 90,
            radiance,
            clipped: vec![false; 120 * 90],
            clip_level: None,
            kind: "exr",
        };
        let bounce = BounceSettings { bounces: Bounces::Fixed(0), coarse_check: false, ..Default::default() };
        let opts = sunsky::estimator::EstimateOptions::default();
        let chosen = sunsky::insert::sky_choice::choose_sky(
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
        assert_eq!(chosen.report.candidates.len(), 1 + sunsky::sky::AUTO_TURBIDITIES.len());
        let est = sunsky::estimator::estimate(&chosen.view.estimate_input(), &opts).unwrap();
        for k in 0..3 {
            let (la, ld) = (est.channels[k].la.unwrap(), est.channels[k].ld.unwrap());
            let (tla, tld) = (scene.la[k] as f64, scene.ld[k] as f64);
            assert!(
                ((la - tla) / tla).abs() < 0.01 && ((ld - tld) / tld).abs() < 0.01,
                "{truth}, channel {k}: La {la} (truth {tla}), Ld {ld} (truth {tld})"
            );
        }
    }
    assert_clean(&core);
}

/// Under Mitsuba's clear sky (its `sunsky` emitter: Hosek-Wilkie at turbidity 3, scaled to the
/// twin's La by the white-plane check in tools/mitsuba_reference.py), `--sky auto` chooses the
/// Hosek-Wilkie sky and estimates the light closer to the truth than the uniform sky does; on
/// the path tracer's uniform-sky photo it keeps the uniform sky. Direct-only photos with
/// `--bounces 0` (the interreflected four scenes are in docs/sky.md): the candidates need no
/// bounce light, which keeps the test short.
#[test]
fn auto_sky_chooses_the_clear_sky_of_a_path_traced_photo() {
    let Some(py) = mitsuba() else { return };
    let scene = shipped("wall_holes");
    let run = |photo: &Path, sky: &str| -> serde_json::Value {
        let o = sunsky()
            .args([
                "estimate",
                "scenes/wall_holes.toml",
                "--json",
                "--validation",
                "--no-coarse-check",
                "--bounces",
                "0",
            ])
            .args(["--sky", sky])
            .arg("--photo")
            .arg(photo)
            .output()
            .unwrap();
        serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&o.stderr)))
    };
    let (_, clear) =
        reference(&py, "wall_holes", 120, 90, 32, &["--sky", "hosek-wilkie:3", "--direct-only", "--no-object"]);
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(clear.join("reference.json")).unwrap()).unwrap();
    assert!(meta["sky"]["white_plane_vs_integrated_worst"].as_f64().unwrap() < 0.02, "{}", meta["sky"]);
    let uniform = run(&clear.join("photo_direct.exr"), "uniform");
    let auto = run(&clear.join("photo_direct.exr"), "auto");
    let (wu, wa) = (worst_json_error(&uniform, &scene), worst_json_error(&auto, &scene));
    eprintln!(
        "clear sky: uniform worst {:.2} %, auto ({}) worst {:.2} %; {}",
        100.0 * wu,
        auto["sky"]["chosen"],
        100.0 * wa,
        auto["sky"]["reason"]
    );
    assert!(auto["sky"]["chosen"].as_str().unwrap().starts_with("hosek-wilkie"), "{}", auto["sky"]);
    assert!(wa < 0.5 * wu && wa < 0.06, "auto {wa}, uniform {wu}");
    let (_, flat) = reference(&py, "wall_holes", 120, 90, 32, &["--direct-only", "--no-object"]);
    let kept = run(&flat.join("photo_direct.exr"), "auto");
    assert_eq!(kept["sky"]["chosen"], "uniform", "{}", kept["sky"]);
}
