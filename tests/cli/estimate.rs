//! `sunsky estimate`: JSON output, the thesis's folder layout, an LDR photo as radiance, and bad
//! folders (missing file, mismatched sizes, thesis layout without --sun-dir): clear errors, no
//! panic, never a confident wrong number.

use crate::runner::*;
use std::path::Path;
use std::process::Command;
use sunsky_io::capture::Capture;
use sunsky_model::colour::srgb_encode;

fn capture_dir() -> (tempfile::TempDir, Capture) {
    let core = core();
    let (cap, _) = render_scene(&core, shipped("bricks"), config(96, 72, 512, 512), 64, 64);
    assert_clean(&core);
    let dir = tempdir();
    cap.write_folder(dir.path()).unwrap();
    (dir, cap)
}

fn json(stdout: &str) -> serde_json::Value {
    serde_json::from_str(stdout).unwrap_or_else(|e| panic!("not JSON ({e}): {stdout}"))
}

fn png_rgb(p: &Path, w: u32, h: u32, px: impl Iterator<Item = [u8; 3]>) {
    let bytes: Vec<u8> = px.flatten().collect();
    image::save_buffer(p, &bytes, w, h, image::ExtendedColorType::Rgb8).unwrap();
}

#[test]
fn json_output_has_every_field_and_matches_truth() {
    let (dir, _) = capture_dir();
    let d = dir.path().to_str().unwrap();
    for method in ["--robust", "--plain"] {
        let (ok, out, err) = try_run(&["estimate", d, "--json", method]);
        assert!(ok, "{err}");
        let j = json(&out);
        for key in [
            "La",
            "Ld",
            "La_stderr",
            "Ld_stderr",
            "residual_rms",
            "pixels",
            "condition",
            "status",
            "reason",
            "truth",
            "relative_error",
        ] {
            assert!(j.get(key).is_some(), "{method}: missing {key}: {out}");
        }
        assert_eq!(j["status"], "ok");
        assert!(j["pixels"].as_u64().unwrap() > 1000);
        // The engine export: the sun as the main light (intensity Ld), the sky as 27 SH floats
        // whose irradiance facing up is La.
        let e = &j["engine"];
        let f = |v: &serde_json::Value| v.as_f64().unwrap();
        assert_eq!(e["sh"].as_array().map(|a| a.len()), Some(27), "{out}");
        let dir: Vec<f64> = e["direction"].as_array().unwrap().iter().map(f).collect();
        assert!((dir.iter().map(|x| x * x).sum::<f64>() - 1.0).abs() < 1e-5, "unit direction {dir:?}");
        for k in 0..3 {
            assert!((f(&e["intensity"][k]) - f(&j["Ld"][k])).abs() < 1e-5, "{out}");
            // E(up) = pi Y00 L00 + (2 pi / 3) Y1-1 L1-1 (the up component) for a +Y up capture.
            let up = std::f64::consts::PI * 0.282095 * f(&e["sh"][k])
                + 2.0 * std::f64::consts::PI / 3.0 * 0.488603 * f(&e["sh"][3 + k]);
            assert!((up - f(&j["La"][k])).abs() < 1e-3 * f(&j["La"][k]), "SH irradiance up {up} vs La: {out}");
        }
        for k in 0..3 {
            for t in ["La", "Ld"] {
                let e = j["relative_error"][t][k].as_f64().unwrap();
                assert!(e < 0.01, "{method} {t}[{k}] relative error {e}");
            }
        }
    }
    let (ok, out, _) = try_run(&["estimate", d]);
    assert!(ok && out.contains("status: ok") && out.contains("rel.err"), "{out}");
}

#[test]
fn thesis_layout_needs_sun_dir_and_then_estimates() {
    let (dir, c) = capture_dir();
    let t = tempdir();
    let (w, h) = (c.width, c.height);
    let q = |x: f32| (x.clamp(0.0, 1.0) * 255.0).round() as u8;
    png_rgb(&t.path().join("albedoTex.png"), w, h, c.albedo.iter().map(|p| p.map(q)));
    png_rgb(&t.path().join("radianceTex.png"), w, h, c.radiance.iter().map(|p| p.map(q)));
    png_rgb(
        &t.path().join("NormalTex.png"),
        w,
        h,
        c.normal.iter().map(|n| if n.iter().all(|&x| x == 0.0) { [0; 3] } else { n.map(|x| q(x * 0.5 + 0.5)) }),
    );
    png_rgb(&t.path().join("ShadowTex.png"), w, h, c.sun_shadow.iter().map(|&s| [q(s); 3]));
    png_rgb(&t.path().join("AmbientOcclsionTex.png"), w, h, c.sky_visibility.iter().map(|&a| [q(a); 3]));
    let d = t.path().to_str().unwrap();
    let (ok, _, err) = try_run(&["estimate", d]);
    assert!(!ok && err.contains("--sun-dir") && !err.contains("panicked"), "{err}");
    // A wrong-sized texture in the thesis layout names the file.
    let bad = tempdir();
    for f in ["albedoTex.png", "radianceTex.png", "NormalTex.png", "ShadowTex.png", "AmbientOcclsionTex.png"] {
        std::fs::copy(t.path().join(f), bad.path().join(f)).unwrap();
    }
    png_rgb(&bad.path().join("ShadowTex.png"), 5, 5, std::iter::repeat_n([255u8; 3], 25));
    let (ok, _, err) = try_run(&["estimate", bad.path().to_str().unwrap(), "--sun-dir", "0,1,0"]);
    assert!(!ok && err.contains("ShadowTex.png") && err.contains("5x5"), "{err}");
    std::fs::remove_file(bad.path().join("NormalTex.png")).unwrap();
    let (ok, _, err) = try_run(&["estimate", bad.path().to_str().unwrap(), "--sun-dir", "0,1,0"]);
    assert!(!ok && err.contains("NormalTex.png"), "{err}");

    let l = c.meta.sun_direction;
    let sd = format!("{},{},{}", l[0], l[1], l[2]);
    let (ok, out, err) = try_run(&["estimate", d, "--sun-dir", &sd, "--json"]);
    assert!(ok, "{err}");
    let j = json(&out);
    assert_eq!(j["layout"], "thesis");
    assert!(j.get("truth").is_none(), "the thesis layout has no truth");
    let truth = c.meta.truth.unwrap();
    for k in 0..3 {
        let la = j["La"][k].as_f64().unwrap();
        let ld = j["Ld"][k].as_f64().unwrap();
        // 8-bit textures (the thesis's third fault) cost accuracy, but the model is right.
        assert!((la - truth.la[k] as f64).abs() / (truth.la[k] as f64) < 0.03, "La[{k}] {la}");
        assert!((ld - truth.ld[k] as f64).abs() / (truth.ld[k] as f64) < 0.03, "Ld[{k}] {ld}");
    }
    drop(dir);
}

#[test]
fn ldr_photo_as_radiance_with_exposure_and_clipping() {
    let (dir, c) = capture_dir();
    let photo = dir.path().join("photo.png");
    let exposure = 2.5f32;
    // sRGB 8-bit photo at exposure 2.5; a tenth of the rows blown out to white (clipped).
    let (w, h) = (c.width, c.height);
    png_rgb(
        &photo,
        w,
        h,
        c.radiance.iter().enumerate().map(|(i, p)| {
            if (i as u32 / w).is_multiple_of(10) {
                [255; 3]
            } else {
                p.map(|x| srgb_encode(x * exposure))
            }
        }),
    );
    let d = dir.path().to_str().unwrap();
    let truth = c.meta.truth.unwrap();
    // Plain least squares has no outlier rejection: only the clip test keeps it right.
    for method in ["--robust", "--plain"] {
        let (ok, out, err) =
            try_run(&["estimate", d, "--radiance", photo.to_str().unwrap(), "--exposure", "2.5", "--json", method]);
        assert!(ok, "{err}");
        let j = json(&out);
        assert!(j.get("truth").is_none(), "another camera image: the folder's truth does not apply");
        for k in 0..3 {
            let la = j["La"][k].as_f64().unwrap();
            let ld = j["Ld"][k].as_f64().unwrap();
            assert!((la - truth.la[k] as f64).abs() / (truth.la[k] as f64) < 0.03, "La[{k}] {la}");
            assert!((ld - truth.ld[k] as f64).abs() / (truth.ld[k] as f64) < 0.03, "{method} Ld[{k}] {ld}");
        }
    }
    // Same photo read without its exposure: the estimate scales by 2.5, it does not stay put.
    let (ok, out, _) = try_run(&["estimate", d, "--radiance", photo.to_str().unwrap(), "--json"]);
    assert!(ok);
    let la0 = json(&out)["La"][0].as_f64().unwrap();
    assert!((la0 / truth.la[0] as f64 - 2.5).abs() < 0.1, "{la0}");
}

#[test]
fn bad_folders_are_clear_errors() {
    let (dir, _) = capture_dir();
    let d = dir.path();
    let s = d.to_str().unwrap();
    let check = |args: &[&str], needle: &str| {
        let (ok, _, err) = try_run(args);
        assert!(!ok, "{args:?} should fail");
        assert!(err.contains(needle) && !err.contains("panicked"), "{args:?}: want {needle}: {err}");
    };
    check(&["estimate", "/no/such/folder"], "/no/such/folder");
    check(&["estimate", s, "--sun-dir", "0,0,0"], "--sun-dir");
    check(&["estimate", s, "--exposure", "0"], "--exposure");
    check(&["estimate", s, "--radiance", "/no/photo.png"], "/no/photo.png");
    // Mismatched sizes.
    let small = d.join("small.png");
    png_rgb(&small, 4, 4, std::iter::repeat_n([10u8; 3], 16));
    check(&["estimate", s, "--radiance", small.to_str().unwrap()], "small.png");
    // A wrong-sized texture in the folder itself (refused by the file list's size and CRC-32
    // here; by the size check in folders without a list, tests/capture_format.rs).
    let shadow = std::fs::read(d.join("shadow.exr")).unwrap();
    sunsky_io::capture::write_exr_y(&d.join("shadow.exr"), 3, 3, &[0.5; 9]).unwrap();
    check(&["estimate", s], "shadow.exr");
    std::fs::write(d.join("shadow.exr"), shadow).unwrap();
    // A corrupt PNG in place of a missing EXR is named, not the EXR.
    std::fs::remove_file(d.join("shadow.exr")).unwrap();
    check(&["estimate", s], "shadow.exr");
    std::fs::write(d.join("shadow.png"), b"not a png").unwrap();
    check(&["estimate", s], "shadow.png");
}

#[test]
fn png_textures_in_a_capture_folder_are_decoded_as_srgb_unless_linear() {
    let (dir, c) = capture_dir();
    let d = dir.path();
    // Another writer's folder: PNG textures instead of EXR (sRGB colour, (n+1)/2 normals), and
    // no `files` list (sunsky's own list names its EXR files).
    for f in ["radiance.exr", "albedo.exr", "normal.exr", "shadow.exr", "ambient.exr", "depth.exr"] {
        std::fs::remove_file(d.join(f)).unwrap();
    }
    let jp = d.join("capture.json");
    let mut meta: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&jp).unwrap()).unwrap();
    meta.as_object_mut().unwrap().remove("files");
    std::fs::write(&jp, meta.to_string()).unwrap();
    let (w, h) = (c.width, c.height);
    let q = |x: f32| (x.clamp(0.0, 1.0) * 255.0).round() as u8;
    png_rgb(&d.join("radiance.png"), w, h, c.radiance.iter().map(|p| p.map(srgb_encode)));
    png_rgb(&d.join("albedo.png"), w, h, c.albedo.iter().map(|p| p.map(srgb_encode)));
    png_rgb(
        &d.join("normal.png"),
        w,
        h,
        c.normal.iter().map(|n| if n.iter().all(|&x| x == 0.0) { [0; 3] } else { n.map(|x| q(x * 0.5 + 0.5)) }),
    );
    png_rgb(&d.join("shadow.png"), w, h, c.sun_shadow.iter().map(|&s| [q(s); 3]));
    png_rgb(&d.join("ambient.png"), w, h, c.sky_visibility.iter().map(|&a| [q(a); 3]));
    let s = d.to_str().unwrap();
    let (ok, out, err) = try_run(&["estimate", s, "--json"]);
    assert!(ok, "{err}");
    let j = json(&out);
    for k in 0..3 {
        for t in ["La", "Ld"] {
            let e = j["relative_error"][t][k].as_f64().unwrap();
            assert!(e < 0.03, "{t}[{k}] relative error {e} from 8-bit sRGB textures");
        }
    }
    // Read as linear instead, the same bytes give a clearly different (wrong) estimate.
    // (Printed whatever its status; a wrong decode may well be uncertain: exit code 3.)
    let o = Command::new(env!("CARGO_BIN_EXE_sunsky")).args(["estimate", s, "--json", "--linear"]).output().unwrap();
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    let status = json(&out)["status"].as_str().unwrap().to_string();
    let code = o.status.code().unwrap();
    assert_eq!(
        code,
        [("ok", 0), ("uncertain", 3), ("degenerate", 4)].iter().find(|s| s.0 == status).unwrap().1,
        "{out}"
    );
    let e = json(&out)["relative_error"]["La"][0].as_f64().unwrap();
    assert!(e > 0.05, "--linear should change the decode: {e}");
}
