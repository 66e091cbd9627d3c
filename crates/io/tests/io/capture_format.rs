//! `sunsky-capture/1`: written folders read back bit for bit; readers accept what other tools
//! write (Y / R / equal-RGB single channels, PIZ / ZIP / no compression, minimal capture.json
//! with unknown fields) and reject bad folders with errors naming the file.

use exr::prelude::Compression;
use std::path::Path;
use sunsky_io::capture::{read_exr_single, Capture};
use sunsky_testkit::*;

fn small_capture() -> Capture {
    let core = core();
    let (cap, _) = render_scene(&core, shipped("bricks"), config(40, 30, 128, 128), 8, 8);
    assert_clean(&core);
    cap
}

fn channel_names(p: &Path) -> Vec<String> {
    sunsky_io::capture::read_exr_channels(p).unwrap().2.into_iter().map(|(name, _)| name).collect()
}

fn write_with(p: &Path, w: usize, h: usize, channels: Vec<(&str, Vec<f32>)>, compression: Compression) {
    sunsky_io::capture::write_exr_channels(p, w as u32, h as u32, channels, compression).unwrap();
}

#[test]
fn written_folder_reads_back_exactly() {
    let cap = small_capture();
    let dir = tempdir();
    let files = cap.write_folder(dir.path()).unwrap();
    for f in [
        "radiance.exr",
        "albedo.exr",
        "normal.exr",
        "shadow.exr",
        "ambient.exr",
        "depth.exr",
        "capture.json",
        "preview/radiance.png",
        "preview/ambient.png",
        "preview/shadow.png",
        "preview/normal.png",
        "preview/albedo.png",
        "preview/depth.png",
        "preview/sheet.png",
    ] {
        assert!(files.iter().any(|p| p.ends_with(f)) && dir.path().join(f).exists(), "{f} written");
    }
    for f in ["shadow.exr", "ambient.exr", "depth.exr"] {
        assert_eq!(channel_names(&dir.path().join(f)), vec!["Y".to_string()], "{f}: one channel named Y");
    }
    assert_eq!(channel_names(&dir.path().join("radiance.exr")), vec!["B", "G", "R"]);
    let back = Capture::read_folder(dir.path()).unwrap();
    assert_eq!(back.radiance, cap.radiance);
    assert_eq!(back.albedo, cap.albedo);
    assert_eq!(back.normal, cap.normal);
    assert_eq!(back.sun_shadow, cap.sun_shadow);
    assert_eq!(back.sky_visibility, cap.sky_visibility);
    // The meta as written, plus the file list the writer adds (atomic output): every texture,
    // with the size of the file on disk.
    let files = back.meta.files.clone().expect("sunsky writes a file list");
    assert_eq!(sunsky_io::capture::CaptureMeta { files: None, ..back.meta.clone() }, cap.meta);
    assert_eq!(files.len(), 6);
    for (name, check) in &files {
        assert_eq!(std::fs::metadata(dir.path().join(name)).unwrap().len(), check.bytes, "{name}");
    }
    assert_eq!(
        back.depth.iter().map(|d| d.to_bits()).collect::<Vec<_>>(),
        cap.depth.iter().map(|d| d.to_bits()).collect::<Vec<_>>()
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("capture.json")).unwrap()).unwrap();
    for key in
        ["format", "width", "height", "normal_space", "up", "sun_direction", "truth", "digital_view", "camera_view"]
    {
        assert!(json.get(key).is_some(), "capture.json lacks {key}");
    }
    assert_eq!(json["format"], "sunsky-capture/1");
    assert_eq!(json["truth"]["La"].as_array().unwrap().len(), 3);
    assert_eq!(json["digital_view"]["lights"], 8);
}

#[test]
fn readers_accept_other_writers() {
    let dir = tempdir();
    let (w, h) = (3usize, 2usize);
    let v: Vec<f32> = (0..w * h).map(|i| i as f32 / 10.0).collect();
    for (name, channels, comp) in [
        ("y_piz.exr", vec![("Y", v.clone())], Compression::PIZ),
        ("r_none.exr", vec![("R", v.clone())], Compression::Uncompressed),
        ("rgb_zip.exr", vec![("R", v.clone()), ("G", v.clone()), ("B", v.clone())], Compression::ZIP1),
    ] {
        let p = dir.path().join(name);
        write_with(&p, w, h, channels, comp);
        let (rw, rh, got) = read_exr_single(&p).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!((rw as usize, rh as usize), (w, h));
        assert_eq!(got, v, "{name}");
    }
    let p = dir.path().join("rgb_unequal.exr");
    let other: Vec<f32> = v.iter().map(|x| x + 1.0).collect();
    write_with(&p, w, h, vec![("R", v.clone()), ("G", other), ("B", v.clone())], Compression::ZIP16);
    let e = read_exr_single(&p).err().unwrap().to_string();
    assert!(e.contains("rgb_unequal.exr") && e.contains("unequal"), "{e}");

    // A minimal capture folder from "elsewhere": 4 required fields, unknown ones, PIZ textures.
    let d = dir.path().join("minimal");
    std::fs::create_dir(&d).unwrap();
    // Informational fields of another shape (fidelity without shadow_res) read as absent.
    std::fs::write(d.join("capture.json"), r#"{"format":"sunsky-capture/1","width":3,"height":2,"sun_direction":[0,1,0],"made_by":"a path tracer","extra":{"x":1},"digital_view":{"lights":64}}"#).unwrap();
    let rgb = vec![("R", v.clone()), ("G", v.clone()), ("B", v.clone())];
    for f in ["radiance.exr", "albedo.exr", "normal.exr"] {
        write_with(&d.join(f), w, h, rgb.clone(), Compression::PIZ);
    }
    for f in ["shadow.exr", "ambient.exr"] {
        write_with(&d.join(f), w, h, vec![("Y", v.clone())], Compression::PIZ);
    }
    let c = Capture::read_folder(&d).expect("minimal folder reads");
    assert!(c.meta.truth.is_none() && c.meta.digital_view.is_none());
    assert_eq!(c.sun_shadow, v);
    // A truth of another shape (no Ld) is an error, not silently no truth (issue 15): a reader
    // comparing against it must not lose it without a word.
    std::fs::write(
        d.join("capture.json"),
        r#"{"format":"sunsky-capture/1","width":3,"height":2,"sun_direction":[0,1,0],"truth":{"La":[1,1,1]}}"#,
    )
    .unwrap();
    let e = Capture::read_folder(&d).expect_err("a malformed truth is refused").to_string();
    assert!(e.contains("capture.json") && e.contains("Ld"), "{e}");
}

#[test]
fn bad_folders_are_errors_naming_the_file() {
    let cap = small_capture();
    let dir = tempdir();
    cap.write_folder(dir.path()).unwrap();
    let d = dir.path();
    let expect_err = |needle: &str| {
        let e = Capture::read_folder(d).expect_err("should fail").to_string();
        assert!(e.contains(needle), "error should name {needle}: {e}");
    };
    // With sunsky's file list, a replaced texture fails its size and CRC-32 first.
    write_with(&d.join("ambient.exr"), 5, 5, vec![("Y", vec![0.0; 25])], Compression::ZIP16);
    expect_err("ambient.exr: is");
    expect_err("CRC-32");
    // Without one (another writer's folder), each check of its own.
    let drop_list = || {
        let j = d.join("capture.json");
        let mut m: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&j).unwrap()).unwrap();
        m.as_object_mut().unwrap().remove("files");
        std::fs::write(&j, m.to_string()).unwrap();
    };
    drop_list();
    // Wrong size.
    expect_err("ambient.exr: is 5x5");
    // Missing file.
    std::fs::remove_file(d.join("ambient.exr")).unwrap();
    expect_err("ambient.exr");
    cap.write_folder(d).unwrap();
    drop_list();
    // Not an EXR.
    std::fs::write(d.join("shadow.exr"), b"not an exr").unwrap();
    expect_err("shadow.exr: not a readable OpenEXR");
    cap.write_folder(d).unwrap();
    // capture.json: malformed, wrong format, missing sun_direction.
    let j = d.join("capture.json");
    std::fs::write(&j, "{ nope").unwrap();
    expect_err("capture.json");
    std::fs::write(&j, r#"{"format":"other/9","width":40,"height":30,"sun_direction":[0,1,0]}"#).unwrap();
    expect_err("capture.json");
    std::fs::write(&j, r#"{"format":"sunsky-capture/1","width":40,"height":30}"#).unwrap();
    expect_err("sun_direction");
    std::fs::write(&j, r#"{"format":"sunsky-capture/1","width":40,"height":30,"sun_direction":[0,0,0]}"#).unwrap();
    expect_err("sun_direction");
    std::fs::write(
        &j,
        r#"{"format":"sunsky-capture/1","width":40,"height":30,"sun_direction":[0,1,0],"normal_space":"camera"}"#,
    )
    .unwrap();
    expect_err("normal_space");
    let missing = Capture::read_folder(&d.join("nope")).err().unwrap().to_string();
    assert!(missing.contains("capture.json"), "{missing}");
}

/// The optional bounce-light textures (issue 17): written when the capture has them, read back
/// exactly, and refused with the file named when one is missing or holds an impossible value.
#[test]
fn bounce_textures_round_trip_and_bad_ones_are_refused() {
    let mut cap = small_capture();
    assert!(cap.terms.is_none(), "a render without bounce light has none");
    let n = cap.albedo.len();
    let sky: Vec<[f32; 3]> = (0..n).map(|i| [0.01 * (i % 7) as f32, 0.02, 0.03]).collect();
    let sun: Vec<[f32; 3]> = (0..n).map(|i| [0.05, 0.001 * (i % 11) as f32, 0.0]).collect();
    cap.terms = Some(sunsky_model::model::TermImage { sky: sky.clone(), sun: sun.clone() });
    let dir = tempdir();
    let files = cap.write_folder(dir.path()).unwrap();
    for f in ["bounce_sky.exr", "bounce_sun.exr"] {
        assert!(files.iter().any(|p| p.ends_with(f)), "{f} written");
    }
    let back = Capture::read_folder(dir.path()).unwrap();
    let b = back.terms.expect("bounce light read back");
    assert_eq!((b.sky, b.sun), (sky, sun));
    // Estimates read them too (the fit's columns change).
    let est = |d: &Path| {
        let loaded = sunsky_io::estimate_io::load(d, &Default::default()).unwrap();
        let opts = sunsky_model::estimator::EstimateOptions {
            method: sunsky_model::estimator::Method::Plain,
            ..Default::default()
        };
        sunsky_model::estimator::estimate(&loaded.capture.estimate_input(), &opts).unwrap().channels[0].la.unwrap()
    };
    let plain = tempdir();
    Capture { terms: None, ..back_without_files(&cap) }.write_folder(plain.path()).unwrap();
    assert_ne!(est(dir.path()), est(plain.path()), "the estimate reads bounce_sky.exr / bounce_sun.exr");

    // One without the other: the missing one is named.
    std::fs::remove_file(dir.path().join("bounce_sun.exr")).unwrap();
    let e = Capture::read_folder(dir.path()).unwrap_err().to_string();
    assert!(e.contains("bounce_sun.exr") && e.contains("missing"), "{e}");
    // A negative value (written by another writer: no file list).
    let other = tempdir();
    Capture { terms: None, ..back_without_files(&cap) }.write_folder(other.path()).unwrap();
    let jp = other.path().join("capture.json");
    let mut meta: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&jp).unwrap()).unwrap();
    meta.as_object_mut().unwrap().remove("files");
    std::fs::write(&jp, serde_json::to_string(&meta).unwrap()).unwrap();
    let mut bad = vec![[0.0f32; 3]; n];
    bad[5] = [0.0, -0.5, 0.0];
    sunsky_io::capture::write_exr_rgb(&other.path().join("bounce_sky.exr"), cap.width, cap.height, &bad).unwrap();
    sunsky_io::capture::write_exr_rgb(&other.path().join("bounce_sun.exr"), cap.width, cap.height, &vec![[0.0; 3]; n])
        .unwrap();
    let e = Capture::read_folder(other.path()).unwrap_err().to_string();
    assert!(e.contains("bounce_sky.exr") && e.contains(">= 0"), "{e}");
    let e = sunsky_io::estimate_io::load(other.path(), &Default::default()).err().expect("refused").to_string();
    assert!(e.contains("bounce_sky.exr"), "an estimate's input names the file: {e}");
}

fn back_without_files(cap: &Capture) -> Capture {
    Capture { meta: sunsky_io::capture::CaptureMeta { files: None, ..cap.meta.clone() }, ..cap.clone() }
}

/// A capture folder whose JSON is the file's `meta` with `edit` applied (no file list: as
/// another writer's).
fn edited_folder(edit: impl FnOnce(&mut serde_json::Map<String, serde_json::Value>)) -> tempfile::TempDir {
    let cap = hostile::synthetic(hostile::LA, hostile::LD, hostile::SUN);
    let dir = tempdir();
    cap.write_folder(dir.path()).unwrap();
    let jp = dir.path().join("capture.json");
    let mut meta: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&jp).unwrap()).unwrap();
    let m = meta.as_object_mut().unwrap();
    m.remove("files");
    edit(m);
    std::fs::write(&jp, serde_json::to_string(&meta).unwrap()).unwrap();
    dir
}

/// The third round's capture cases (docs/hardening.md): a missing `format` is named as missing
/// (it read as a JSON syntax error); s outside [0, 1] and c above 2 are refused with the first
/// pixel; bounce light as PNG is refused (it was ignored); a sun of huge components is the
/// direction it names (it normalised to zero: "below the horizon"); a capture written over one
/// with bounce light reads back (the stale pair was read with it and failed its check).
#[test]
fn third_round_capture_cases() {
    let e = Capture::read_folder(edited_folder(|m| drop(m.remove("format"))).path()).unwrap_err().to_string();
    assert!(e.contains("capture.json: missing field `format`: a capture.json needs") && !e.contains("line"), "{e}");

    let cap = hostile::synthetic(hostile::LA, hostile::LD, hostile::SUN);
    let (w, h, n) = (cap.width, cap.height, cap.albedo.len());
    let with = |name: &str, v: Vec<f32>| {
        let d = edited_folder(|_| {});
        sunsky_io::capture::write_exr_y(&d.path().join(name), w, h, &v).unwrap();
        d
    };
    let e = Capture::read_folder(with("shadow.exr", vec![2.0; n]).path()).unwrap_err().to_string();
    assert!(e.contains("shadow.exr") && e.contains(&format!("{n} pixels lie outside [0, 1]")), "{e}");
    let mut s = cap.sun_shadow.clone();
    s[w as usize + 3] = -0.01;
    let e = Capture::read_folder(with("shadow.exr", s).path()).unwrap_err().to_string();
    assert!(e.contains("the first at (3, 1): -0.01"), "{e}");
    let e = Capture::read_folder(with("ambient.exr", vec![2.5; n]).path()).unwrap_err().to_string();
    assert!(e.contains("ambient.exr") && e.contains("outside [0, 2]"), "{e}");
    // What few hemisphere lights give a tilted surface (1.014 at N = 9), and float rounding, read.
    let mut c = cap.sky_visibility.clone();
    c[0] = 1.014;
    c[1] = 1.0005;
    c[2] = f32::NAN;
    Capture::read_folder(with("ambient.exr", c).path()).unwrap();

    let d = edited_folder(|_| {});
    std::fs::write(d.path().join("bounce_sun.png"), b"\x89PNG").unwrap();
    let e = Capture::read_folder(d.path()).unwrap_err().to_string();
    assert!(e.contains("bounce_sun.png") && e.contains("OpenEXR"), "{e}");

    let d = edited_folder(|m| drop(m.insert("sun_direction".into(), serde_json::json!([1e30, 1e30, 0.0]))));
    let back = Capture::read_folder(d.path()).unwrap();
    let y = back.meta.sun_direction[1];
    assert!((y - std::f32::consts::FRAC_1_SQRT_2).abs() < 1e-6, "45 degrees up: {:?}", back.meta.sun_direction);
    let d = edited_folder(|m| drop(m.insert("up".into(), serde_json::json!([0.0, 3e38, 3e38]))));
    assert!(Capture::read_folder(d.path()).unwrap().meta.up.unwrap()[1] > 0.7);

    // A capture with bounce light, then one without into the same folder: it reads back.
    let d = tempdir();
    let terms = sunsky_model::model::TermImage { sky: vec![[0.01; 3]; n], sun: vec![[0.02; 3]; n] };
    Capture { terms: Some(terms), ..cap.clone() }.write_folder(d.path()).unwrap();
    cap.write_folder(d.path()).unwrap();
    let back = Capture::read_folder(d.path()).unwrap();
    assert!(back.terms.is_none() && !d.path().join("bounce_sky.exr").exists());
}

/// An albedo below the floor everywhere: "too few usable pixels" names the floor as the cause
/// (it named none).
#[test]
fn too_few_usable_pixels_names_the_albedo_floor() {
    let mut cap = hostile::synthetic(hostile::LA, hostile::LD, hostile::SUN);
    cap.albedo.iter_mut().for_each(|a| *a = a.map(|x| x * 0.01));
    let opts = sunsky_model::estimator::EstimateOptions::default();
    let est = sunsky_model::estimator::estimate(&cap.estimate_input(), &opts).unwrap();
    let r = est.reason.clone().unwrap_or_default();
    assert_eq!(est.status(), "degenerate", "{r}");
    assert!(r.contains(&format!("{} an albedo below the albedo floor 0.02 (--albedo-floor)", cap.albedo.len())), "{r}");
}
