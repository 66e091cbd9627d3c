//! Photo mode at interactive speed (issue 33), from the command line: phase timings in every
//! photo-mode JSON, the twin-bake cache (`--cache`, `--no-cache`, `SUNSKY_CACHE=off`,
//! `sunsky bake`), and many photos in one run. No wall-clock bound is asserted here: speed is
//! `sunsky bench --photo`'s (docs/photo-speed.md).

use crate::runner::*;
use std::path::{Path, PathBuf};

/// A small photo-mode run: few lights, small maps, the default bounces and coarse check.
const SMALL: [&str; 8] = ["--lights", "16", "--shadow-res", "256", "--bounce-directions", "16", "--bounce-res", "32"];

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// sunsky's own 48x36 camera views of wall_holes as EXR photos in `dir`: the scene's light, and
/// half of it.
fn own_exrs(dir: &Path) -> (PathBuf, PathBuf) {
    let core = core();
    let scene = shipped("wall_holes");
    let (_, photo) = own_photo(&core, &scene, 48, 36);
    assert_clean(&core);
    let a = dir.join("a.exr");
    sunsky_io::capture::write_exr_rgb(&a, 48, 36, &photo.radiance).unwrap();
    let half: Vec<[f32; 3]> = photo.radiance.iter().map(|p| p.map(|x| 0.5 * x)).collect();
    let b = dir.join("b.exr");
    sunsky_io::capture::write_exr_rgb(&b, 48, 36, &half).unwrap();
    (a, b)
}

fn json(out: &str) -> serde_json::Value {
    serde_json::from_str(out).unwrap_or_else(|e| panic!("{e}: {out}"))
}

fn outcomes(j: &serde_json::Value) -> Vec<String> {
    j["cache"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| format!("{} {}", e["entry"].as_str().unwrap(), e["outcome"].as_str().unwrap()))
        .collect()
}

/// `estimate --photo --json` and `insert --photo`'s metrics.json carry `timings` (every phase
/// in ms, the heavy ones there) and `cache`; a second run with `--cache` finds every entry and
/// prints the first run's numbers; `--no-cache` and `SUNSKY_CACHE=off` use none.
#[test]
fn photo_json_times_its_phases_and_the_cache_gives_the_same_numbers() {
    let dir = tempdir();
    let (a, _) = own_exrs(dir.path());
    let cache = dir.path().join("cache");
    let base = |extra: &[&str]| -> serde_json::Value {
        let mut args = vec!["estimate", "scenes/wall_holes.toml", "--photo", s(&a), "--json"];
        args.extend(SMALL);
        args.extend(extra);
        let (code, out, err) = run(&args);
        assert!(code == 0 || code == 3, "{args:?}: {err}");
        json(&out)
    };
    let cold = base(&["--cache", s(&cache)]);
    let t = cold["timings"].as_object().expect("timings");
    for phase in [
        "digital_view.g_buffer",
        "digital_view.shadow_maps",
        "digital_view.sky_visibility",
        "digital_view.sun_shadow",
        "digital_view.bounce.order_1",
        "digital_view.bounce.gather",
        "coarse_view.sky_visibility",
        "fit",
        "checks",
    ] {
        assert!(t.get(phase).and_then(|v| v.as_f64()).is_some_and(|ms| ms >= 0.0), "no {phase} in {t:?}");
    }
    assert!(outcomes(&cold).iter().all(|o| o.ends_with("miss")), "{:?}", outcomes(&cold));
    let warm = base(&["--cache", s(&cache)]);
    assert!(outcomes(&warm).iter().all(|o| o.ends_with("hit")), "{:?}", outcomes(&warm));
    assert!(warm["timings"].get("digital_view.sky_visibility").is_none(), "a hit renders no sky visibility");
    for k in ["La", "Ld", "La_stderr", "Ld_stderr", "residual_rms", "bounces"] {
        assert_eq!(cold[k], warm[k], "{k}: a cache hit prints the cold run's numbers");
    }
    assert!(base(&["--no-cache"])["cache"].as_array().unwrap().is_empty());
    // The harness sets SUNSKY_CACHE=off for every run: without --cache, no cache.
    assert!(base(&[])["cache"].as_array().unwrap().is_empty());
    // insert --photo: the same phases, the after view's and the composite's, and the writes.
    let out = dir.path().join("insert");
    let mut args = vec!["insert", "scenes/wall_holes.toml", "--photo", s(&a), "--out", s(&out), "--quiet"];
    args.extend(SMALL);
    let (code, _, err) = run(&args);
    assert!(code == 0 || code == 3, "{err}");
    let m: serde_json::Value = json(&std::fs::read_to_string(out.join("metrics.json")).unwrap());
    for phase in ["digital_view.sky_visibility", "after_view.render", "after_view.bounce", "composite", "writes"] {
        assert!(m["timings"].get(phase).is_some(), "metrics.json has no {phase}: {}", m["timings"]);
    }
}

/// `estimate --photo A --photo B` and `--photo DIR`: one JSON line per photo, naming it, the
/// twin's part rendered once (the second photo finds it in memory, with or without a folder);
/// one bad photo is reported and the others still estimated, and the exit code says so.
#[test]
fn many_photos_in_one_run_pay_for_the_twin_once() {
    let dir = tempdir();
    let (a, b) = own_exrs(dir.path());
    let lines = |extra: &[&str]| -> (i32, Vec<serde_json::Value>, String) {
        let mut args = vec!["estimate", "scenes/wall_holes.toml", "--json"];
        args.extend(SMALL);
        args.extend(extra);
        let (code, out, err) = run(&args);
        (code, out.lines().map(json).collect(), err)
    };
    let (code, js, err) = lines(&["--photo", s(&a), "--photo", s(&b)]);
    assert!(code == 0 || code == 3, "{err}");
    assert_eq!(js.len(), 2, "one line per photo");
    assert_eq!(js[0]["photo"], s(&a));
    assert_eq!(js[1]["photo"], s(&b));
    assert!(outcomes(&js[1]).iter().all(|o| o.ends_with("hit")), "the second photo: {:?}", outcomes(&js[1]));
    // Half the light, the same twin: half the estimate.
    for k in 0..3 {
        let (l0, l1) = (js[0]["La"][k].as_f64().unwrap(), js[1]["La"][k].as_f64().unwrap());
        assert!((l1 / l0 - 0.5).abs() < 1e-3, "La {l0} then {l1}");
    }
    // A folder: its images in name order; a broken file among them fails alone.
    let folder = dir.path().join("day");
    std::fs::create_dir(&folder).unwrap();
    std::fs::copy(&a, folder.join("1.exr")).unwrap();
    std::fs::write(folder.join("2.exr"), b"not an exr").unwrap();
    std::fs::copy(&b, folder.join("3.exr")).unwrap();
    std::fs::write(folder.join("notes.txt"), b"not a photo").unwrap();
    let (code, js, err) = lines(&["--photo", s(&folder)]);
    assert_eq!(code, 1, "a failed photo fails the run: {err}");
    assert_eq!(js.len(), 3, "{js:?}");
    assert!(js[1]["error"].as_str().unwrap().contains("2.exr"), "{}", js[1]);
    assert!(js[0]["La"].is_array() && js[2]["La"].is_array());
    assert!(err.contains("1 of 3 photos failed") && err.contains("2.exr"), "{err}");
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    assert_clear_errors(&[(vec!["estimate", "scenes/wall_holes.toml", "--photo", s(&empty)], "holds no photo")]);
}

/// `sunsky bake` fills the cache for a size ahead of time: the first photo then finds every
/// entry and prints what a cold run prints. Bad sizes and a bake with no cache are refused.
#[test]
fn bake_fills_the_cache_ahead_of_the_first_photo() {
    let dir = tempdir();
    let (a, _) = own_exrs(dir.path());
    let cache = dir.path().join("cache");
    let mut args = vec!["bake", "scenes/wall_holes.toml", "--size", "48x36", "--cache", s(&cache), "--json"];
    args.extend(SMALL);
    let (code, out, err) = run(&args);
    assert_eq!(code, 0, "{err}");
    let baked = json(&out);
    assert!(outcomes(&baked).iter().all(|o| o.ends_with("miss")), "{:?}", outcomes(&baked));
    assert!(baked["cache"].as_array().unwrap().len() >= 4);
    // At the twin's camera: a pose `--calibrate auto` takes (here a 48x36 photo's alignment
    // moves it by a hair) is a camera no bake has seen (docs/calibrate.md).
    let estimate = |extra: &[&str]| {
        let mut args = vec!["estimate", "scenes/wall_holes.toml", "--photo", s(&a), "--json", "--calibrate", "none"];
        args.extend(SMALL);
        args.extend(extra);
        let (code, out, err) = run(&args);
        assert!(code == 0 || code == 3, "{err}");
        json(&out)
    };
    let warm = estimate(&["--cache", s(&cache)]);
    assert!(outcomes(&warm).iter().all(|o| o.ends_with("hit")), "{:?}", outcomes(&warm));
    let cold = estimate(&["--no-cache"]);
    assert_eq!(cold["La"], warm["La"]);
    assert_eq!(cold["Ld_stderr"], warm["Ld_stderr"]);
    assert_clear_errors(&[
        (vec!["bake", "scenes/wall_holes.toml", "--size", "48x0", "--cache", s(&cache)], "--size '48x0'"),
        (vec!["bake", "scenes/wall_holes.toml", "--size", "big", "--cache", s(&cache)], "expected WxH"),
        (vec!["bake", "scenes/wall_holes.toml", "--size", "48x36", "--no-cache"], "nothing to bake into"),
        (vec!["bake", "scenes/wall_holes.toml"], "--photo"),
    ]);
}
