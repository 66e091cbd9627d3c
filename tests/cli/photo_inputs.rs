//! The third hardening round (issue 32; docs/hardening.md): photo-mode inputs that are corrupt,
//! odd or overwritten, as a user meets them on the command line. Cases that need no device run
//! with `--device no-such-device`: their error must come first, so it comes before any work.

use crate::runner::*;
use std::path::{Path, PathBuf};

const NO_DEVICE: [&str; 2] = ["--device", "no-such-device"];
/// A small photo-mode run: 160x120 photos, few lights, no bounce light, no coarse check.
const SMALL: [&str; 7] = ["--lights", "32", "--shadow-res", "256", "--bounces", "0", "--no-coarse-check"];

/// sunsky's own 160x120 camera view of wall_holes as an EXR photo in `dir`.
fn own_exr(dir: &Path, name: &str) -> PathBuf {
    let core = core();
    let (_, photo) = own_photo(&core, &shipped("wall_holes"), 160, 120);
    assert_clean(&core);
    let p = dir.join(name);
    sunsky_io::capture::write_exr_rgb(&p, 160, 120, &photo.radiance).unwrap();
    p
}

/// scenes/wall_holes.toml edited by `edit`, its assets named by absolute path (to be written
/// anywhere).
fn wall_holes_with(edit: impl FnOnce(String) -> String) -> String {
    let text = std::fs::read_to_string(repo().join("scenes/wall_holes.toml")).unwrap();
    edit(text.replace("\"assets/", &format!("\"{}/", repo().join("scenes/assets").display())))
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// No output may be an input: `--photo DIR/composite.exr --out DIR` lost the photo, `--truth
/// DIR/composite.png` the truth, and a rerun composited into a composite. Compared by canonical
/// path and by inode (a hard link, a symlink), refused before any work (the device error would
/// come first otherwise), and the input is left as it was. `--out` that cannot be written is
/// found before the render, not after it.
#[test]
fn outputs_are_never_inputs_and_out_is_checked_first() {
    let dir = tempdir();
    let out = dir.path().join("out");
    std::fs::create_dir(&out).unwrap();
    let photo = own_exr(&out, "composite.exr");
    let before = std::fs::read(&photo).unwrap();
    let insert = |extra: &[&str]| {
        let mut args = vec!["insert", "scenes/wall_holes.toml", "--out", s(&out)];
        args.extend(extra);
        args.extend(NO_DEVICE);
        run(&args)
    };
    let refused = |(code, _, err): (i32, String, String), needle: &str| {
        assert_eq!(code, 1, "{err}");
        assert!(err.contains(needle) && err.contains("over its own input"), "should name {needle}: {err}");
        assert!(!err.contains("no-such-device"), "refused before the device starts: {err}");
    };
    refused(insert(&["--photo", s(&photo)]), "--photo");
    let elsewhere = own_exr(dir.path(), "photo.exr");
    let truth = out.join("composite.png");
    std::fs::write(&truth, b"a truth").unwrap();
    refused(insert(&["--photo", s(&elsewhere), "--truth", s(&truth)]), "--truth");
    // Another name for the same file: a hard link, and a symlink at an output's name.
    std::fs::hard_link(&elsewhere, out.join("metrics.json")).unwrap();
    refused(insert(&["--photo", s(&elsewhere)]), "metrics.json");
    std::fs::remove_file(out.join("metrics.json")).unwrap();
    std::os::unix::fs::symlink(&elsewhere, out.join("compare.png")).unwrap();
    refused(insert(&["--photo", s(&elsewhere)]), "compare.png");
    std::fs::remove_file(out.join("compare.png")).unwrap();
    // The same rule for render (a scene file named as one of the capture's files) and twin.
    let scene = out.join("capture.json");
    std::fs::write(&scene, wall_holes_with(|t| t)).unwrap();
    let (code, _, err) = run(&["render", s(&scene), "--out", s(&out), NO_DEVICE[0], NO_DEVICE[1]]);
    assert!(code == 1 && err.contains("the scene") && err.contains("capture.json"), "{err}");
    let twin = out.join("twin.json");
    std::fs::write(&twin, wall_holes_with(|t| t)).unwrap();
    let (code, _, err) = run(&["twin", s(&twin), "--out", s(&out)]);
    assert!(code == 1 && err.contains("twin.json") && err.contains("over its own input"), "{err}");
    // An output path that is a folder, or below a file, is named before any work too.
    std::fs::create_dir(out.join("metrics.json")).unwrap();
    let (code, _, err) = insert(&["--photo", s(&elsewhere)]);
    assert!(code == 1 && err.contains("metrics.json there is a folder") && !err.contains("no-such-device"), "{err}");
    std::fs::remove_dir(out.join("metrics.json")).unwrap();
    let capture_out = dir.path().join("cap");
    std::fs::create_dir(&capture_out).unwrap();
    std::fs::write(capture_out.join("preview"), b"not a folder").unwrap();
    let (code, _, err) = run(&["render", "--out", s(&capture_out), NO_DEVICE[0], NO_DEVICE[1]]);
    assert!(code == 1 && err.contains("preview there is a file") && !err.contains("no-such-device"), "{err}");
    assert_eq!(std::fs::read(&photo).unwrap(), before, "the photo is untouched");
    assert_eq!(std::fs::read(&truth).unwrap(), b"a truth");

    // --out that cannot be a folder, or cannot be written, is named before any work (/proc is a
    // folder no one may write a file into, root included: the write probe finds it).
    let file = dir.path().join("a-file");
    std::fs::write(&file, b"x").unwrap();
    let bad_outs =
        [file.join("sub"), file.clone(), PathBuf::from("/proc/sunsky-cannot-write-here"), PathBuf::from("/proc")];
    for bad in bad_outs {
        for cmd in [
            vec!["insert", "--photo", s(&elsewhere), "--out", s(&bad)],
            vec!["render", "--out", s(&bad)],
            vec!["eval", "--out", s(&bad)],
            vec!["stability", "--out", s(&bad)],
        ] {
            let mut args = cmd.clone();
            args.extend(NO_DEVICE);
            let (code, _, err) = run(&args);
            assert_eq!(code, 1, "{args:?}: {err}");
            assert!(err.contains("--out") && !err.contains("no-such-device"), "{args:?}: {err}");
            if bad == Path::new("/proc") {
                assert!(err.contains("cannot write there"), "{args:?}: {err}");
            }
        }
    }
}

/// Photos that got through before: a truncated JPEG (fitted with its missing part grey), a grey
/// PNG (taken as RGB), an integer EXR (taken as radiance, La about 3000), negative radiance
/// (fitted, composited below the photo's minimum). Each is refused naming the file, before the
/// device starts; a photo turned by its EXIF orientation is said to be.
#[test]
fn corrupt_and_odd_photos_are_refused_naming_the_file() {
    let dir = tempdir();
    let rgb: Vec<u8> = (0..160 * 120).flat_map(|i| [40 + (i % 160) as u8, 60, 90 + (i / 160) as u8]).collect();
    let mut jpg = Vec::new();
    image::ImageEncoder::write_image(
        image::codecs::jpeg::JpegEncoder::new(&mut jpg),
        &rgb,
        160,
        120,
        image::ExtendedColorType::Rgb8,
    )
    .unwrap();
    let cut = dir.path().join("cut.jpg");
    std::fs::write(&cut, &jpg[..jpg.len() / 2]).unwrap();
    let grey = dir.path().join("grey.png");
    image::GrayImage::from_raw(160, 120, vec![100; 160 * 120]).unwrap().save(&grey).unwrap();
    let ids = dir.path().join("ids.exr");
    {
        use exr::prelude::*;
        let ch = |n: &'static str| AnyChannel::new(n, FlatSamples::U32(vec![7; 160 * 120]));
        let layer = Layer::new(
            (160, 120),
            LayerAttributes::default(),
            Encoding::FAST_LOSSLESS,
            AnyChannels::sort(vec![ch("R"), ch("G"), ch("B")].into()),
        );
        Image::from_layer(layer).write().to_file(&ids).unwrap();
    }
    // Said, not silently turned: the photo as the camera saw it (the EXIF says "rotate 90").
    let mut turned = Vec::new();
    let mut enc = image::codecs::jpeg::JpegEncoder::new(&mut turned);
    image::ImageEncoder::set_exif_metadata(&mut enc, sunsky_testkit::hostile::exif_orientation(6)).unwrap();
    image::ImageEncoder::write_image(enc, &rgb, 160, 120, image::ExtendedColorType::Rgb8).unwrap();
    let tp = dir.path().join("turned.jpg");
    std::fs::write(&tp, &turned).unwrap();
    let mut args = vec!["estimate", "scenes/wall_holes.toml", "--photo", s(&tp)];
    args.extend(NO_DEVICE);
    let (_, _, err) = run(&args);
    assert!(err.contains("EXIF orientation applied: rotated 90 degrees clockwise (120x160"), "{err}");
    let neg = dir.path().join("neg.exr");
    let mut v = vec![[0.2f32; 3]; 160 * 120];
    v[5] = [-1.0, 0.2, 0.2];
    sunsky_io::capture::write_exr_rgb(&neg, 160, 120, &v).unwrap();
    for (p, needle) in
        [(&cut, "not a readable jpeg"), (&grey, "one-channel"), (&ids, "unsigned integers"), (&neg, "negative channel")]
    {
        for cmd in ["estimate", "insert"] {
            let mut args = vec![cmd, "scenes/wall_holes.toml", "--photo", s(p)];
            let out = dir.path().join("o");
            if cmd == "insert" {
                args.extend(["--out", s(&out)]);
            }
            args.extend(NO_DEVICE);
            let (code, _, err) = run(&args);
            assert_eq!(code, 1, "{args:?}: {err}");
            assert!(err.contains(s(p)) && err.contains(needle), "{args:?}: {err}");
        }
    }
}

/// Flags named as typed: `--exposure 1e300` (said as `inf`), `1e-300` (said as `0`); a year
/// before 0 (read as a flag) and one outside SPA's range; a heading of 1e300 degrees (accepted,
/// the azimuth lost to rounding); `--footprint 8` on a 1920-wide photo (an image size without
/// the flag); a photo too large for the pool (advice to lower --width / --height, which
/// `estimate` does not have).
#[test]
fn flags_are_named_as_typed() {
    let dir = tempdir();
    let photo = own_exr(dir.path(), "p.exr");
    for e in ["1e300", "1e-300"] {
        let (code, _, err) = run(&["estimate", "scenes/wall_holes.toml", "--photo", s(&photo), "--exposure", e]);
        assert!(code == 2 && err.contains(&format!("'{e}'")) && err.contains("--exposure"), "{err}");
        assert!(!err.contains("--exposure inf") && !err.contains("--exposure 0"), "{err}");
    }
    let sun = |t: &str, extra: &[&str]| {
        let mut args = vec!["sun", "--time", t, "--lat", "48", "--lon", "16", "--json"];
        args.extend(extra);
        run(&args)
    };
    let (code, out, err) = sun("-1000-06-21T12:00:00Z", &[]);
    assert_eq!(code, 0, "{err}");
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!(j["time"].as_str().unwrap().starts_with("-1000-06-21"), "{j}");
    let (code, _, err) = sun("-2001-06-21T12:00:00Z", &[]);
    assert!(code == 1 && err.contains("--time") && err.contains("year -2001 is outside -2000..=6000"), "{err}");
    let (code, _, err) = sun("2026-06-21T12:00:00Z", &["--north-deg", "1e300"]);
    assert!(code == 1 && err.contains("--north-deg") && err.contains("1e300") && err.contains("[-360, 360]"), "{err}");

    let wide = dir.path().join("wide.png");
    image::RgbImage::from_pixel(1920, 1080, image::Rgb([90, 100, 110])).save(&wide).unwrap();
    let mut args = vec!["estimate", "scenes/wall_holes.toml", "--photo", s(&wide), "--footprint", "8"];
    args.extend(NO_DEVICE);
    let (code, _, err) = run(&args);
    assert!(code == 1 && err.contains("--footprint") && err.contains("use --footprint 4 or less"), "{err}");
    assert!(!err.contains("no-such-device"), "before the device: {err}");
    let out = dir.path().join("ins");
    let mut args = vec!["insert", "scenes/wall_holes.toml", "--photo", s(&wide), "--footprint", "8", "--out", s(&out)];
    args.extend(NO_DEVICE);
    let (code, _, err) = run(&args);
    assert!(code == 1 && err.contains("--footprint") && !err.contains("no-such-device"), "insert too: {err}");
    // --response auto needs an 8-bit photo's codes: a linear EXR is refused before the device.
    let mut args = vec!["estimate", "scenes/wall_holes.toml", "--photo", s(&photo), "--response", "auto"];
    args.extend(NO_DEVICE);
    let (code, _, err) = run(&args);
    assert!(code == 1 && err.contains("--response: auto") && err.contains("linear (exr)"), "{err}");
    assert!(!err.contains("no-such-device"), "before the device: {err}");
    let (code, _, err) = run(&["estimate", "scenes/wall_holes.toml", "--photo", s(&photo), "--response", "gamma"]);
    assert!(code == 2 && err.contains("--response") && err.contains("srgb") && err.contains("auto"), "{err}");
    // A response file that is no curve: refused by clap (2), naming the file and what is wrong.
    let bad = dir.path().join("bad-response.json");
    for (text, needle) in [
        ("not json", "not JSON"),
        ("{\"La\": [1, 1, 1]}", "has no curve"),
        ("{\"basis\": [\"Srgb\"], \"coefs\": [1.0]}", "basis"),
        (&response_json(&[1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -0.5]), "must be finite and >= 0"),
        (&response_json(&[2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]), "g(1) is 2"),
    ] {
        std::fs::write(&bad, text).unwrap();
        let (code, _, err) = run(&["estimate", "scenes/wall_holes.toml", "--photo", s(&photo), "--response", s(&bad)]);
        assert!(code == 2 && err.contains("bad-response.json") && err.contains(needle), "{text}: {err}");
    }
    // A good file on a linear photo: refused before the device, naming the flag.
    std::fs::write(&bad, response_json(&[1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])).unwrap();
    let mut args = vec!["estimate", "scenes/wall_holes.toml", "--photo", s(&photo), "--response", s(&bad)];
    args.extend(NO_DEVICE);
    let (code, _, err) = run(&args);
    assert!(code == 1 && err.contains("--response: file") && err.contains("linear (exr)"), "{err}");
    let huge = dir.path().join("huge.png");
    image::RgbImage::from_pixel(4000, 3000, image::Rgb([90, 100, 110])).save(&huge).unwrap();
    let mut args = vec!["estimate", "scenes/wall_holes.toml", "--photo", s(&huge)];
    args.extend(SMALL);
    let (code, _, err) = run(&args);
    assert!(code == 1 && err.contains("downscale it") && !err.contains("--width"), "{err}");
}

/// Photos with nothing to estimate from: `insert` on an all-NaN or all-white photo exits 4 with
/// its output written (it exited 1, "nothing to insert with"), the composite the photo itself;
/// a 1x1 photo names its size; the sun search on a black photo prints no "NaN %", and on an
/// all-NaN one exits 4 with the count as `estimate` without the search does (it exited 1).
#[test]
fn photos_with_nothing_to_estimate_from_get_an_honest_status() {
    let dir = tempdir();
    let nan = dir.path().join("nan.exr");
    sunsky_io::capture::write_exr_rgb(&nan, 160, 120, &vec![[f32::NAN; 3]; 160 * 120]).unwrap();
    let white = dir.path().join("white.png");
    image::RgbImage::from_pixel(160, 120, image::Rgb([255, 255, 255])).save(&white).unwrap();
    for (p, why) in [(&nan, "non-finite radiance"), (&white, "clipped radiance")] {
        let out = dir.path().join(format!("ins-{}", p.file_name().unwrap().to_str().unwrap()));
        let mut args =
            vec!["insert", "scenes/wall_holes.toml", "--photo", s(p), "--out", s(&out), "--json", "--validation"];
        args.extend(SMALL);
        let (code, stdout, err) = run(&args);
        assert_eq!(code, 4, "{err}");
        let m: serde_json::Value = serde_json::from_str(&stdout).unwrap();
        assert_eq!(m["status"], "degenerate");
        let reason = m["reason"].as_str().unwrap();
        assert!(reason.contains(why) && reason.contains("nothing inserted: the composite is the photo"), "{reason}");
        assert_eq!(m["changed_pixels"], 0);
        for f in sunsky_render::photo::OUTPUT_FILES {
            assert!(out.join(f).is_file(), "{f} written");
        }
    }
    let one = dir.path().join("one.exr");
    sunsky_io::capture::write_exr_rgb(&one, 1, 1, &[[0.3; 3]]).unwrap();
    let mut args = vec!["insert", "scenes/wall_holes.toml", "--photo", s(&one), "--out", s(dir.path())];
    args.extend(SMALL);
    let (code, _, err) = run(&args);
    assert!(code == 1 && err.contains("covers none of the photo's 1x1 pixels"), "{err}");

    let black = dir.path().join("black.exr");
    sunsky_io::capture::write_exr_rgb(&black, 160, 120, &vec![[0.0; 3]; 160 * 120]).unwrap();
    for (p, code_want, needle) in [(&black, 3, "black in every usable pixel"), (&nan, 4, "12128 a non-finite radiance")]
    {
        let mut args = vec!["estimate", "scenes/wall_holes.toml", "--photo", s(p), "--sun-search", "scratch", "--json"];
        args.extend(SMALL);
        let (code, stdout, err) = run(&args);
        assert_eq!(code, code_want, "{err}");
        let j: serde_json::Value = serde_json::from_str(&stdout).unwrap();
        let reason = j["reason"].as_str().unwrap();
        assert!(reason.contains(needle) && reason.contains("sun search: nothing to search on"), "{reason}");
        assert!(!stdout.contains("NaN %") && !stdout.contains(": NaN"), "{stdout}");
        assert_eq!(j["sun_search"]["determined"], false);
    }
}

/// A scene file whose `[sky]` is Hosek-Wilkie, with a photo taken under a uniform sky: `ok`
/// while 15-16 % off before. The scene's sky is now checked against the uniform sky by held-out
/// residual (as `--sky auto` compares): the status says where uniform fits clearly better, and
/// a photo under the scene's own sky is not doubted.
#[test]
fn a_shaped_sky_in_the_scene_file_is_checked_against_the_photo() {
    let dir = tempdir();
    let shaped =
        wall_holes_with(|t| t.replace("lights = 64\n", "lights = 64\nmodel = \"hosek-wilkie\"\nturbidity = 3\n"));
    assert!(shaped.contains("hosek-wilkie"));
    let scene = dir.path().join("shaped.toml");
    std::fs::write(&scene, &shaped).unwrap();
    let uniform_photo = own_exr(dir.path(), "uniform.exr");
    let core = core();
    let (_, p) = own_photo(&core, &sunsky_io::scene::load_scene(&scene).unwrap(), 160, 120);
    assert_clean(&core);
    let shaped_photo = dir.path().join("shaped.exr");
    sunsky_io::capture::write_exr_rgb(&shaped_photo, 160, 120, &p.radiance).unwrap();
    let est = |photo: &Path| {
        let (code, out, err) = run(&[
            "estimate",
            s(&scene),
            "--photo",
            s(photo),
            "--json",
            "--lights",
            "64",
            "--shadow-res",
            "512",
            "--bounces",
            "0",
            "--no-coarse-check",
        ]);
        let j: serde_json::Value = serde_json::from_str(&out).unwrap_or_else(|_| panic!("{err}"));
        (code, j)
    };
    let (code, j) = est(&uniform_photo);
    assert_eq!((code, j["status"].as_str()), (3, Some("uncertain")), "{j}");
    assert!(j["reason"].as_str().unwrap().contains("sky: the scene file's hosek-wilkie:3 fits the photo worse"), "{j}");
    assert_eq!(j["sky"]["candidates"].as_array().unwrap().len(), 2, "{j}");
    let (_, j) = est(&shaped_photo);
    assert!(j["sky"]["doubt"].is_null(), "the scene's own sky is not doubted: {j}");
    assert!(j["sky"]["reason"].as_str().unwrap().contains("checked against the uniform sky"), "{j}");
}

/// A capture that brings its own bounce light (bounce_sky.exr, bounce_sun.exr) is fitted with
/// it, and its JSON says so (it said `"bounces": 0`).
#[test]
fn a_capture_s_own_bounce_light_is_said() {
    let dir = tempdir();
    let mut cap = sunsky_testkit::hostile::synthetic(
        sunsky_testkit::hostile::LA,
        sunsky_testkit::hostile::LD,
        sunsky_testkit::hostile::SUN,
    );
    let n = cap.albedo.len();
    cap.terms = Some(sunsky_model::model::TermImage { sky: vec![[0.01; 3]; n], sun: vec![[0.02; 3]; n] });
    cap.write_folder(dir.path()).unwrap();
    let (code, out, err) = run(&["estimate", s(dir.path()), "--json"]);
    assert!(code != 1, "{err}");
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!((j["bounces"].clone(), j["bounce_light"].as_str()), (serde_json::Value::Null, Some("capture")), "{j}");
    let (_, text, _) = run(&["estimate", s(dir.path())]);
    assert!(text.contains("bounce light: the capture's own"), "{text}");
}

/// A response file's JSON: sunsky's basis with these coefficients.
fn response_json(coefs: &[f64]) -> String {
    // The first ten functions: a file written before curves shared by photos (twelve) loads.
    let basis = &sunsky_model::response::InverseResponse::basis_names()[..coefs.len()];
    serde_json::json!({ "basis": basis, "coefs": coefs }).to_string()
}
