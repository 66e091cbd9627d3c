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

use crate::runner::*;
use std::path::Path;
use sunsky_io::capture::read_exr_rgb;

/// Conformance: Mitsuba's direct-only render (max_depth 2, box pixel filter) and sunsky's own
/// camera view agree within 1 % median per pixel away from silhouettes and shadow edges, on
/// each thesis scene, where sunsky's view is given the photo's pixel footprint (8x8 samples per
/// pixel, box-averaged). Printed beside it: what the pixel-centre G-buffer sample costs (the
/// thesis scenes' textures are fine-grained: a pixel covers many texels), and both over every
/// foreground pixel (silhouettes and shadow edges included).
/// The worst relative La/Ld error of `estimate --json` output against `scene`'s light.
fn worst_json_error(j: &serde_json::Value, scene: &sunsky_io::scene::Scene) -> f64 {
    (0..3)
        .map(|k| {
            let la = (j["La"][k].as_f64().unwrap() / scene.light.la[k] as f64 - 1.0).abs();
            let ld = (j["Ld"][k].as_f64().unwrap() / scene.light.ld[k] as f64 - 1.0).abs();
            la.max(ld)
        })
        .fold(0.0, f64::max)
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
        v.iter().flat_map(|p| p.map(|x| sunsky_model::colour::srgb_encode(x * exposure))).collect()
    };
    let png = dir.path().join("photo.png");
    sunsky_io::output::write_png(&png, 160, 120, &enc(&clean.radiance)).unwrap();
    let jpg = dir.path().join("photo.jpg");
    image::RgbImage::from_raw(160, 120, enc(&clean.radiance))
        .unwrap()
        .save_with_format(&jpg, image::ImageFormat::Jpeg)
        .unwrap();
    let exr = dir.path().join("photo.exr");
    sunsky_io::capture::write_exr_rgb(&exr, 160, 120, &clean.radiance).unwrap();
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
                // sunsky's own camera view is point-sampled: one sample per pixel, its
                // shadows the shadow map's.
                "--footprint",
                "1",
                "--sun-visibility",
                "shadow-map",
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
            assert!(
                (la / scene.light.la[k] as f64 - 1.0).abs() < limit,
                "{}: La {la} vs {}",
                photo.display(),
                scene.light.la[k]
            );
            assert!(
                (ld / scene.light.ld[k] as f64 - 1.0).abs() < limit,
                "{}: Ld {ld} vs {}",
                photo.display(),
                scene.light.ld[k]
            );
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
    sunsky_io::capture::write_exr_rgb(&small, 80, 60, &clean.radiance[..4800]).unwrap();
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
            // The bounce columns alone: the materials' gains (`--calibrate auto`) would take up
            // part of a wrong bounce model's misfit (docs/calibrate.md).
            .args(["--calibrate", "none"])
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
    let w = (0..3).map(|k| (j["La"][k].as_f64().unwrap() / scene.light.la[k] as f64 - 1.0).abs()).fold(0.0, f64::max);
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
        for (t, truth) in [("La", scene.light.la), ("Ld", scene.light.ld)] {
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
    let err = sunsky_render::sun_search::angle_deg(d, scene.sun_direction);
    let worst = worst_json_error(&j, &scene);
    eprintln!(
        "path-traced sun search: {err:.2} deg off, {} candidates, La/Ld worst {:.2} %",
        s["candidates"],
        100.0 * worst
    );
    assert!(err <= 2.0 && s["determined"] == true, "{err} deg: {s}");
    assert!(worst < 0.02, "with the sun found: {:.2} %", 100.0 * worst);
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
