//! Photo mode's calibrations from the command line. `--response` on path-traced photos
//! (Mitsuba 3, interreflections on) delivered as a phone or an engine does: exposed to a mean
//! of mid-grey and encoded to 8 bits through a tone curve (the photo and its truth, the object
//! really there, through the same curve: one camera). `--material-gains` and `--write-twin`
//! on a twin with a colour off.

use crate::runner::*;
use std::path::Path;
use sunsky_io::capture::read_exr_rgb;

/// The tone curves: linear (exposed) radiance to a code in [0, 1].
fn curve(name: &str, l: f64) -> f64 {
    sunsky_model::response::tone::forward(name, l).expect("a known curve")
}

/// `exr` through `name` at `exposure` into an 8-bit PNG at `png`.
fn tone_map(exr: &Path, name: &str, exposure: f64, png: &Path) {
    let (w, h, px) = read_exr_rgb(exr).unwrap();
    let bytes: Vec<u8> = px
        .iter()
        .flatten()
        .map(|&v| (curve(name, v as f64 * exposure) * 255.0).round().clamp(0.0, 255.0) as u8)
        .collect();
    sunsky_io::output::write_png(png, w, h, &bytes).unwrap();
}

/// `worst_after_gain` of a JSON's light (`estimate`'s, or metrics.json's `estimate`).
fn worst_of(m: &serde_json::Value, la: [f32; 3], ld: [f32; 3]) -> f64 {
    let light = if m["estimate"].is_object() { &m["estimate"] } else { m };
    let terms = |name: &str| std::array::from_fn(|k| light[name][k].as_f64());
    worst_after_gain(terms("La"), terms("Ld"), la, ld)
}

fn json(o: &std::process::Output) -> serde_json::Value {
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(matches!(o.status.code(), Some(0) | Some(3)) && !err.contains("panicked"), "{err}");
    serde_json::from_slice(&o.stdout).unwrap()
}

/// wall_holes path-traced (160x120, 64 spp): its references' folder, the scene's La and Ld, and
/// the exposure that brings the photo's lit pixels to a mean of mid-grey (0.18).
fn wall_holes_path_traced(py: &Path) -> (std::path::PathBuf, [f32; 3], [f32; 3], f64) {
    let (_, r) = reference(py, "wall_holes", 160, 120, 64, &[]);
    let scene = shipped("wall_holes");
    let (_, _, lin) = read_exr_rgb(&r.join("photo.exr")).unwrap();
    let lit: Vec<f64> = lin.iter().flatten().filter(|&&v| v > 0.0).map(|&v| v as f64).collect();
    (r, scene.light.la, scene.light.ld, 0.18 / (lit.iter().sum::<f64>() / lit.len() as f64))
}

/// wall_holes path-traced (160x120, 64 spp), through a filmic curve and an S-curve. Measured
/// (lavapipe, Mitsuba 3.9.1): La/Ld after one common gain through sRGB 40.4 % / 73.7 %, with
/// `--response auto` 1.4 % / 1.0 %; the composite against the truth in the photo's own tone
/// (object + shadow) 32.0 / 27.9 dB through sRGB, 36.9 / 37.5 dB fitted. The bounds are those
/// less a margin for another machine's floating point.
#[test]
fn a_tone_mapped_path_traced_photo_is_estimated_and_composited_in_its_own_tone() {
    let Some(py) = mitsuba() else { return };
    let (r, la, ld, exposure) = wall_holes_path_traced(&py);
    let dir = tempdir();
    for name in ["filmic", "s-curve"] {
        let photo = dir.path().join(format!("photo-{name}.png"));
        let truth = dir.path().join(format!("truth-{name}.png"));
        tone_map(&r.join("photo.exr"), name, exposure, &photo);
        tone_map(&r.join("photo_object.exr"), name, exposure, &truth);
        let insert = |response: &str| {
            let out = dir.path().join(format!("ins-{name}-{response}"));
            let o = sunsky()
                .args(["insert", "scenes/wall_holes.toml", "--validation", "--json", "--response", response, "--photo"])
                .arg(&photo)
                .arg("--truth")
                .arg(&truth)
                .arg("--out")
                .arg(&out)
                .output()
                .unwrap();
            (json(&o), out)
        };
        let (srgb, _) = insert("srgb");
        let (auto, out) = insert("auto");
        let (e_srgb, e_auto) = (worst_of(&srgb, la, ld), worst_of(&auto, la, ld));
        let tone = |m: &serde_json::Value| m["truth"]["psnr_tone_db"]["object_and_shadow"].as_f64().unwrap();
        eprintln!(
            "{name}: through sRGB {:.2} % ({:.1} dB in tone), fitted {:.2} % ({:.1} dB)",
            100.0 * e_srgb,
            tone(&srgb),
            100.0 * e_auto,
            tone(&auto)
        );
        assert!(e_auto < 0.03, "{name}: fitted, La/Ld {:.2} % off after one common gain", 100.0 * e_auto);
        assert!(e_srgb > 0.2, "{name}: through sRGB only {:.2} % off: the photo is not tone-mapped", 100.0 * e_srgb);
        // Far off through sRGB is never `ok`: the codes fit another curve, and it says so.
        let why = srgb["reason"].as_str().unwrap_or_default();
        assert!(srgb["status"] != "ok" && why.contains("--response auto"), "{name}: {srgb}");
        assert!(tone(&auto) >= 34.0, "{name}: {:.1} dB in the photo's tone", tone(&auto));
        assert!(tone(&auto) > tone(&srgb) + 3.0, "{name}: {:.1} against {:.1} dB", tone(&auto), tone(&srgb));
        assert_eq!(auto["response"]["mode"], "auto");
        assert!(out.join("response.png").exists() && out.join("response.svg").exists());
        // composite.png is in the photo's tone: the pixels the object leaves are the photo's codes.
        let shown = image::open(out.join("composite.png")).unwrap().to_rgb8();
        let given = image::open(&photo).unwrap().to_rgb8();
        let same = shown.pixels().zip(given.pixels()).filter(|(a, b)| a == b).count();
        let changed = auto["changed_pixels"].as_u64().unwrap() as usize;
        assert!(same + changed >= 160 * 120, "{name}: {same} kept + {changed} changed < every pixel");

        // The curve fitted once serves another photo of the same camera (`--response FILE`):
        // metrics.json holds it. The estimate through it is the insertion's, nearly.
        let file = out.join("metrics.json");
        let o = sunsky()
            .args(["estimate", "scenes/wall_holes.toml", "--json", "--photo"])
            .arg(&photo)
            .arg("--response")
            .arg(&file)
            .output()
            .unwrap();
        let given = json(&o);
        let e_file = worst_of(&given, la, ld);
        assert_eq!(given["response"]["mode"], "file");
        assert!(e_file < 0.03, "{name}: through the file's curve, {:.2} % off", 100.0 * e_file);
    }
    // `--response linear`: the codes as radiance, reported as the identity curve.
    let o = sunsky()
        .args(["estimate", "scenes/wall_holes.toml", "--json", "--response", "linear", "--photo"])
        .arg(dir.path().join("photo-filmic.png"))
        .output()
        .unwrap();
    let linear = json(&o);
    assert_eq!(linear["response"]["mode"], "linear");
    assert_eq!(linear["response"]["curve"][8], serde_json::json!([0.5, 0.5]), "{}", linear["response"]);
}

/// `--material-gains` and `--write-twin` from the command line: sunsky's own view of a plaza
/// whose bench is 12 % redder than its twin's; the gains in the JSON, the calibrated twin
/// written (the bench's colour times its gains), and the flags refused where they cannot apply.
#[test]
fn material_gains_from_the_command_line() {
    let core = core();
    let path = repo().join("scenes/claims/plaza.toml");
    let twin = sunsky_io::scene::load_scene(&path).unwrap();
    let mut world = twin.clone();
    world.materials[1].colour[0] *= 1.12;
    let (_, photo) = own_photo(&core, &world, 160, 120);
    assert_clean(&core);
    let dir = tempdir();
    let exr = dir.path().join("plaza.exr");
    sunsky_io::capture::write_exr_rgb(&exr, 160, 120, &photo.radiance).unwrap();
    let out = dir.path().join("calibrated");
    let o = sunsky()
        .args(["estimate", "scenes/claims/plaza.toml", "--json", "--footprint", "1", "--bounces", "0"])
        .args(["--no-coarse-check", "--material-gains", "--sun-visibility", "shadow-map", "--photo"])
        .arg(&exr)
        .arg("--write-twin")
        .arg(&out)
        .output()
        .unwrap();
    let m = json(&o);
    let gains = m["materials"]["materials"].as_array().expect("the gains").clone();
    let bench = gains.iter().find(|g| g["material"] == 1).expect("the bench");
    let others: Vec<f64> =
        gains.iter().filter(|g| g["material"] != 1).map(|g| g["gain"][0].as_f64().unwrap()).collect();
    let ratio = bench["gain"][0].as_f64().unwrap() / (others.iter().sum::<f64>() / others.len() as f64);
    assert!((ratio - 1.12).abs() < 0.01, "the bench's red gain over the others' is {ratio:.4}: {bench}");
    assert_eq!(bench["name"], "bench");
    assert!(m["materials"]["convention"].as_str().unwrap().contains("pixel-weighted mean gain"));
    let written: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("twin.json")).unwrap()).expect("the calibrated twin");
    let colour = written["meshes"].as_array().unwrap().iter().find(|x| x["name"] == "bench").unwrap()["colour"][0]
        .as_f64()
        .unwrap();
    let expected = twin.materials[1].colour[0] as f64 * bench["gain"][0].as_f64().unwrap();
    assert!((colour - expected).abs() < 1e-5, "the bench's red in the calibrated twin: {colour}, expected {expected}");
    // ...and as a scene file every command loads (the study, the C ABI's sunsky_scene_load): its
    // colours are the calibrated twin's to the bit.
    let file = out.join("scene.toml");
    let loaded = sunsky_io::scene::load_scene(&file).expect("the calibrated scene file");
    let gain = |k: usize| bench["gain"][k].as_f64().unwrap() as f32;
    let want: [f32; 3] = std::array::from_fn(|k| (twin.materials[1].colour[k] * gain(k)).clamp(0.0, 1.0));
    assert_eq!(loaded.materials[1].colour, want);
    let (code, _, err) = run(&[
        "render",
        file.to_str().unwrap(),
        "--width",
        "32",
        "--height",
        "24",
        "--quiet",
        "--out",
        dir.path().join("r").to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    // --write-twin needs the gains (asked for, or `--calibrate auto`'s to choose); the gains
    // need a photo.
    let mut args = vec!["estimate", "scenes/claims/plaza.toml", "--photo", exr.to_str().unwrap(), "--write-twin", "x"];
    args.extend(["--calibrate", "none", "--device", "no-such-device"]);
    let (code, _, err) = run(&args);
    assert!(code == 1 && err.contains("--material-gains") && !err.contains("no-such-device"), "{err}");
    let (code, _, err) = run(&["estimate", "scenes/claims/plaza.toml", "--material-gains"]);
    assert!(code == 2 && err.contains("--photo"), "{err}");
    // No curve to plot through sRGB, nor of a linear photo; a twin folder over an input: each
    // before the device.
    let exr_s = exr.to_str().unwrap();
    let no_device = ["--device", "no-such-device"];
    for extra in [&["--response", "srgb"][..], &[]] {
        let mut args = vec!["estimate", "scenes/claims/plaza.toml", "--photo", exr_s, "--response-plot", "x"];
        args.extend(extra);
        args.extend(no_device);
        let (code, _, err) = run(&args);
        assert!(code == 1 && err.contains("--response-plot") && !err.contains("no-such-device"), "{extra:?}: {err}");
    }
    // The photo is one of the twin's files (mesh_0.ply: the format is read from the bytes).
    let inside = dir.path().join("mesh_0.ply");
    std::fs::copy(&exr, &inside).unwrap();
    let into = dir.path().to_str().unwrap();
    let mut args = vec!["estimate", "scenes/claims/plaza.toml", "--photo", inside.to_str().unwrap()];
    args.extend(["--material-gains", "--write-twin", into]);
    args.extend(no_device);
    let (code, _, err) = run(&args);
    assert!(code == 1 && err.contains("--write-twin") && !err.contains("no-such-device"), "{err}");
}

/// `--share-response`: two photos of wall_holes' path-traced view (160x120, 64 spp) two stops
/// apart (a bracket, or a phone's auto-exposure on two frames), each fitted alone (`--response
/// auto`) and then sharing one curve. Measured (lavapipe, Mitsuba 3.9.1): through one filmic
/// camera the worse of the two 1.00 % alone, 0.31 % shared; a filmic photo with a gamma-2.6
/// one (two cameras) is refused, its median residual 9.2x its own, where sharing would put the
/// second 75 % off. docs/response.md has the 24 pairs of four scenes.
#[test]
fn two_photos_of_one_camera_share_its_curve() {
    let Some(py) = mitsuba() else { return };
    let (r, la, ld, exposure) = wall_holes_path_traced(&py);
    let dir = tempdir();
    let estimate = |photos: &[&Path], extra: &[&str]| -> Vec<serde_json::Value> {
        let mut cmd = sunsky();
        cmd.args(["estimate", "scenes/wall_holes.toml", "--json", "--calibrate", "none", "--validation"]).args(extra);
        for p in photos {
            cmd.arg("--photo").arg(p);
        }
        let o = cmd.output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(matches!(o.status.code(), Some(0) | Some(3)) && !err.contains("panicked"), "{err}");
        String::from_utf8_lossy(&o.stdout).lines().map(|l| serde_json::from_str(l).unwrap()).collect()
    };
    let errs = |v: &[serde_json::Value]| v.iter().map(|m| worst_of(m, la, ld)).collect::<Vec<f64>>();
    let worst = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    let bright = dir.path().join("bright.png");
    tone_map(&r.join("photo.exr"), "filmic", exposure, &bright);
    for (second, one_camera) in [("filmic", true), ("gamma2.6", false)] {
        let dark = dir.path().join(format!("dark-{second}.png"));
        tone_map(&r.join("photo.exr"), second, exposure / 4.0, &dark);
        let alone = estimate(&[&bright, &dark], &["--response", "auto"]);
        let shared = estimate(&[&bright, &dark], &["--share-response"]);
        let (e_alone, e_shared) = (errs(&alone), errs(&shared));
        eprintln!(
            "filmic + {second}: alone {:.2} % / {:.2} %, shared {:.2} % / {:.2} %; {}",
            100.0 * e_alone[0],
            100.0 * e_alone[1],
            100.0 * e_shared[0],
            100.0 * e_shared[1],
            shared[0]["response"]["shared"]
        );
        for m in &shared {
            assert_eq!(m["response"]["shared"]["shared"], one_camera, "{}", m["response"]);
            assert_eq!(m["response"]["shared"]["photos"], 2);
        }
        if one_camera {
            assert!(shared.iter().all(|m| m["response"]["mode"] == "shared" && m["status"] == "ok"));
            assert_eq!(shared[0]["response"]["coefs"], shared[1]["response"]["coefs"], "one curve");
            assert!(worst(&e_shared) < 0.8 * worst(&e_alone), "shared {e_shared:?} against alone {e_alone:?}");
        } else {
            // Refused: each photo's estimate is its own, the one it gets alone, to the bit.
            assert!(shared[0]["response"]["shared"]["why_not"].as_str().unwrap().contains("disagree"));
            assert!(shared.iter().all(|m| m["response"]["mode"] == "auto"));
            for (a, s) in alone.iter().zip(&shared) {
                assert_eq!((&a["La"], &a["Ld"], &a["status"]), (&s["La"], &s["Ld"], &s["status"]), "refused");
            }
        }
    }
    // What --share-response cannot do is refused, naming the flag, before the device starts.
    let (b, d) = (bright.to_str().unwrap(), dir.path().join("dark-filmic.png"));
    let no_device = ["--device", "no-such-device"];
    let mut one = vec!["estimate", "scenes/wall_holes.toml", "--share-response", "--photo", b];
    one.extend(no_device);
    let mut fixed = one.clone();
    fixed.extend(["--photo", d.to_str().unwrap(), "--response", "srgb"]);
    for args in [one, fixed] {
        let (code, _, err) = run(&args);
        assert!(code == 1 && err.contains("--share-response") && !err.contains("no-such-device"), "{args:?}: {err}");
    }
    // A linear photo has no codes to share a curve over: the error names it.
    let exr = r.join("photo.exr");
    let (code, _, err) = run(&[
        "estimate",
        "scenes/wall_holes.toml",
        "--share-response",
        "--photo",
        b,
        "--photo",
        exr.to_str().unwrap(),
    ]);
    assert!(code == 1 && err.contains("photo.exr") && err.contains("linear"), "{err}");
}

/// `--sun-search` with `--response auto`: the sun is searched on the photo read through sRGB,
/// before its curve is known, and searched again through the fitted curve; where the two
/// disagree, the estimate is made again at the second search's sun. On statue's path-traced
/// photo through an S-curve (160x120, 64 spp) the first search moved the sun 7.4 degrees off
/// the truth (+-0.7) and the light came out 11.8 % off with `ok`; the second search lies 7.2
/// degrees from the first, at the truth, and the estimate made there is right (measured,
/// lavapipe: see the eprintln).
#[test]
fn a_sun_searched_through_the_wrong_curve_is_searched_again() {
    let Some(py) = mitsuba() else { return };
    let (_, r) = reference(&py, "statue", 160, 120, 64, &[]);
    let (_, _, lin) = read_exr_rgb(&r.join("photo.exr")).unwrap();
    let lit: Vec<f64> = lin.iter().flatten().filter(|&&v| v > 0.0).map(|&v| v as f64).collect();
    let exposure = 0.18 / (lit.iter().sum::<f64>() / lit.len() as f64);
    let dir = tempdir();
    let photo = dir.path().join("statue-s-curve.png");
    tone_map(&r.join("photo.exr"), "s-curve", exposure, &photo);
    let o = sunsky()
        .args(["estimate", "scenes/statue.toml", "--json", "--calibrate", "none", "--response", "auto"])
        .args(["--sun-search", "refine", "--photo"])
        .arg(&photo)
        .output()
        .unwrap();
    let m = json(&o);
    let moved = &m["response"]["sun_searched_again"];
    let degrees = moved["degrees"].as_f64().unwrap_or_else(|| panic!("searched again: {m}"));
    let scene = sunsky_io::scene::load_scene(&repo().join("scenes/statue.toml")).unwrap();
    let to = |v: &serde_json::Value| glam::Vec3::from(std::array::from_fn(|k| v[k].as_f64().unwrap() as f32));
    let off = to(&m["sun_search"]["direction"]).angle_between(scene.sun_direction).to_degrees();
    let first = to(&moved["first"]).angle_between(scene.sun_direction).to_degrees();
    let worst = worst_of(&m, scene.light.la, scene.light.ld);
    eprintln!(
        "the first search {first:.2} degrees off, the second {degrees:.2} degrees from it and {off:.2} from the truth; the light {:.2} % off after one common gain, {}",
        100.0 * worst,
        m["status"]
    );
    assert!(first > 3.0 && degrees > 3.0, "the first search through sRGB is off: {first:.2}, moved {degrees:.2}");
    assert!(off < 1.5, "the sun the estimate was made at is {off:.2} degrees off: {m}");
    assert!(worst < 0.03, "{:.2} % off: {m}", 100.0 * worst);
}

/// `--share-materials`: two photos of a plaza whose bench, pillar and wall are off their twin's
/// colours (sunsky's own view with 4 % pixel noise; the second under a hazier, redder light and
/// another noise draw), each fitting its own gains, then sharing one set. The gains relative to
/// the paving's (its colour is right) are closer to the truth shared than in the worse photo
/// alone, each is known better than either photo knows it, both photos carry the same gains (and
/// their own beside), and with the same gains the ratio of the two photos' light is the true one.
#[test]
fn two_photos_of_one_twin_share_its_colours() {
    let core = core();
    let path = repo().join("scenes/claims/plaza.toml");
    let twin = sunsky_io::scene::load_scene(&path).unwrap();
    let errors = [(1usize, 0usize, 1.12f32), (2, 2, 0.9), (3, 1, 1.08)];
    let mut noon = twin.clone();
    errors.iter().for_each(|&(m, k, e)| noon.materials[m].colour[k] *= e);
    let hazier = ([1.1f32, 1.0, 0.9], [0.85f32, 0.65, 0.45]);
    let mut eve = noon.clone();
    (0..3).for_each(|k| {
        eve.light.la[k] *= hazier.0[k];
        eve.light.ld[k] *= hazier.1[k];
    });
    let dir = tempdir();
    let mut photos = vec![];
    for (i, world) in [&noon, &eve].into_iter().enumerate() {
        let (_, mut photo) = own_photo(&core, world, 160, 120);
        let mut state = 17 + i as u64;
        let mut uniform = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 11) as f32 / (1u64 << 53) as f32
        };
        photo.radiance.iter_mut().flatten().for_each(|v| *v *= 1.0 + 0.12 * (2.0 * uniform() - 1.0));
        let exr = dir.path().join(format!("{i}.exr"));
        sunsky_io::capture::write_exr_rgb(&exr, 160, 120, &photo.radiance).unwrap();
        photos.push(exr);
    }
    assert_clean(&core);
    let estimate = |extra: &[&str]| -> Vec<serde_json::Value> {
        let o = sunsky()
            .args(["estimate", "scenes/claims/plaza.toml", "--json", "--footprint", "1", "--bounces", "0"])
            .args(["--no-coarse-check", "--calibrate", "none", "--material-gains", "--photo"])
            .arg(&photos[0])
            .arg("--photo")
            .arg(&photos[1])
            .args(extra)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(matches!(o.status.code(), Some(0) | Some(3)) && !err.contains("panicked"), "{err}");
        String::from_utf8_lossy(&o.stdout).lines().map(|l| serde_json::from_str(l).unwrap()).collect()
    };
    // Each material's gain over the paving's against its true colour error (None where the
    // photo does not determine it, and the gain is held at 1).
    let relative = |m: &serde_json::Value, material: u64, k: usize| {
        let of = |material: u64| {
            let g = m["materials"]["materials"].as_array().unwrap().iter().find(|g| g["material"] == material).cloned();
            let g = g.unwrap_or_else(|| panic!("material {material}: {m}"));
            (g["fitted"][k] == true).then(|| g["gain"][k].as_f64().unwrap())
        };
        let truth = errors.iter().find(|&&(e, c, _)| e as u64 == material && c == k).map_or(1.0, |e| e.2 as f64);
        Some(of(material)? / of(0)? / truth - 1.0)
    };
    // The RMS over the three materials' channels `fitted` in all the fits compared.
    let error = |m: &serde_json::Value, all: &[&serde_json::Value]| {
        let mut sq = vec![];
        for material in 1..=3u64 {
            for k in 0..3 {
                if all.iter().all(|x| relative(x, material, k).is_some()) {
                    sq.push(relative(m, material, k).unwrap().powi(2));
                }
            }
        }
        assert!(sq.len() >= 6, "too few gains fitted in every fit: {}", sq.len());
        (sq.iter().sum::<f64>() / sq.len() as f64).sqrt()
    };
    let fitted = |m: &serde_json::Value| {
        (1..=3u64).flat_map(|x| (0..3).map(move |k| (x, k))).filter(|&(x, k)| relative(m, x, k).is_some()).count()
    };
    let alone = estimate(&[]);
    let shared = estimate(&["--share-materials"]);
    assert_eq!((alone.len(), shared.len()), (2, 2));
    let all = [&alone[0], &alone[1], &shared[0]];
    let (a, b, s) = (error(&alone[0], &all), error(&alone[1], &all), error(&shared[0], &all));
    let counts = (fitted(&alone[0]), fitted(&alone[1]), fitted(&shared[0]));
    eprintln!(
        "the gains' RMS error: noon {:.2} %, evening {:.2} % alone; shared {:.2} % (gains fitted {counts:?})",
        100.0 * a,
        100.0 * b,
        100.0 * s
    );
    // Better than the worse photo alone (noon 0.55 %, evening 0.23 % alone, shared 0.24 %:
    // its weight goes with each photo's noise, here mostly to the evening's), and every gain
    // known better than either photo alone knows it. Other noise draws (seeds 3, 40, 77, 101)
    // gave 0.47 / 0.55 -> 0.47, 0.45 / 0.36 -> 0.32, 0.58 / 0.44 -> 0.31, 0.53 / 0.57 -> 0.47 %.
    assert!(s < a.max(b), "shared {s:.4} against {a:.4} and {b:.4} alone");
    let stderr = |m: &serde_json::Value, material: u64, k: usize| {
        let g = m["materials"]["materials"].as_array().unwrap().iter().find(|g| g["material"] == material).cloned();
        g.unwrap()["stderr"][k].as_f64().unwrap()
    };
    for material in 0..=3u64 {
        for k in 0..3 {
            let (sa, sb, ss) =
                (stderr(&alone[0], material, k), stderr(&alone[1], material, k), stderr(&shared[0], material, k));
            assert!(
                ss > 0.0 && ss < sa.min(sb),
                "material {material} channel {k}: stderr {ss} shared, {sa} and {sb} alone"
            );
        }
    }
    assert!(counts.2 >= counts.0.max(counts.1), "the photos together determine no fewer gains: {counts:?}");
    assert!(alone[0]["materials"].get("shared").is_none());
    for (m, own) in shared.iter().zip(&alone) {
        assert_eq!(m["materials"]["materials"], shared[0]["materials"]["materials"], "one set of gains");
        assert_eq!(m["materials"]["shared"]["photos"], 2);
        // Each photo's own gains beside, as the photo alone fits them.
        let own_gains: Vec<_> = own["materials"]["materials"].as_array().unwrap().iter().map(|g| &g["gain"]).collect();
        let beside: Vec<_> = m["materials"]["shared"]["own"].as_array().unwrap().iter().collect();
        assert_eq!(own_gains, beside);
    }
    // One set of gains: one convention scale, so the ratio of the two lights is the truth's.
    for (k, (&true_la, &true_ld)) in hazier.0.iter().zip(&hazier.1).enumerate() {
        let ratio = |name: &str| shared[1][name][k].as_f64().unwrap() / shared[0][name][k].as_f64().unwrap();
        let (la, ld) = (ratio("La") / true_la as f64, ratio("Ld") / true_ld as f64);
        assert!((la - 1.0).abs() < 0.01 && (ld - 1.0).abs() < 0.01, "channel {k}: La {la:.4}, Ld {ld:.4} of the truth");
    }
    // Sharing needs two photos, before any device starts.
    let one = photos[0].to_str().unwrap();
    let (code, _, err) = run(&[
        "estimate",
        "scenes/claims/plaza.toml",
        "--photo",
        one,
        "--share-materials",
        "--device",
        "no-such-device",
    ]);
    assert!(
        code == 1 && err.contains("--share-materials") && err.contains("two photos") && !err.contains("no-such-device"),
        "{err}"
    );
}
