//! The `sunsky` binary: help documents every flag, a render writes a capture folder, and bad
//! input exits non-zero with a message naming it, never a panic.

use crate::runner::*;

#[test]
fn render_help_documents_every_flag() {
    let out = sunsky().args(["render", "--help"]).output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for flag in [
        "--out",
        "--width",
        "--height",
        "--lights",
        "--shadow-res",
        "--ref-lights",
        "--ref-shadow-res",
        "--sun-elevation",
        "--sun-azimuth",
        "--sun-dir",
        "--la",
        "--ld",
        "--batch",
        "--shadow-path",
        "--device",
        "--validation",
        "--json",
        "--quiet",
    ] {
        // A flag line: the flag, maybe its value name, then a description of at least 3 words.
        let line = text
            .lines()
            .find(|l| l.trim_start().starts_with(&format!("{flag} ")) || l.trim_start() == flag)
            .unwrap_or_else(|| panic!("--help lacks {flag}:\n{text}"));
        let rest = line.trim_start().trim_start_matches(flag).trim_start();
        let desc = if rest.starts_with('<') { rest.split_once('>').map(|x| x.1).unwrap_or("") } else { rest };
        assert!(desc.split_whitespace().count() >= 3, "{flag} has no description: {line:?}");
    }
}

#[test]
fn render_writes_a_capture_folder_with_validation_clean() {
    let dir = tempdir();
    let out = sunsky()
        .args([
            "render",
            "scenes/wall_roof.toml",
            "--width",
            "64",
            "--height",
            "48",
            "--lights",
            "16",
            "--ref-lights",
            "32",
        ])
        .args([
            "--shadow-res",
            "256",
            "--ref-shadow-res",
            "256",
            "--validation",
            "--quiet",
            "--la",
            "0.2,0.25,0.3",
            "--sun-elevation",
            "30",
        ])
        .arg("--out")
        .arg(dir.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "render failed: {}\n{stdout}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("validation 0 errors"), "{stdout}");
    for f in [
        "radiance.exr",
        "albedo.exr",
        "normal.exr",
        "shadow.exr",
        "ambient.exr",
        "depth.exr",
        "capture.json",
        "preview/radiance.png",
        "preview/sheet.png",
    ] {
        assert!(dir.path().join(f).exists(), "{f} missing");
        assert!(stdout.contains(f), "output does not list {f}: {stdout}");
    }
    let cap = sunsky_io::capture::Capture::read_folder(dir.path()).unwrap();
    assert_eq!(cap.meta.truth.unwrap().la, [0.2, 0.25, 0.3]);
    assert!((cap.meta.sun_direction[1] - 30f32.to_radians().sin()).abs() < 1e-5);
}

#[test]
fn bad_input_is_a_clear_error_not_a_panic() {
    let dir = tempdir();
    let o = dir.path().to_str().unwrap().to_string();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["render", "scenes/nope.toml", "--out", &o], "scenes/nope.toml"),
        (vec!["render", "scenes/bricks.toml", "--out", &o, "--la", "1,2"], "--la"),
        (vec!["render", "scenes/bricks.toml", "--out", &o, "--ld", "1,x,2"], "--ld"),
        (vec!["render", "scenes/bricks.toml", "--out", &o, "--ld", "1,-1,2"], "--ld"),
        (vec!["render", "scenes/bricks.toml", "--out", &o, "--sun-dir", "0,0,0"], "--sun-dir"),
        (vec!["render", "scenes/bricks.toml", "--out", &o, "--sun-elevation", "95"], "--sun-elevation"),
        (vec!["render", "scenes/bricks.toml", "--out", &o, "--width", "0"], "image size"),
        (vec!["render", "scenes/bricks.toml", "--out", &o, "--lights", "0"], "--lights"),
        (vec!["render", "scenes/bricks.toml", "--out", &o, "--ref-lights", "100000"], "--ref-lights"),
        (vec!["render", "scenes/bricks.toml", "--out", &o, "--shadow-res", "4"], "shadow-res"),
        (vec!["render", "scenes/bricks.toml", "--out", &o, "--shadow-path", "diagonal"], "diagonal"),
        (vec!["render", "scenes/bricks.toml", "--out", &o, "--device", "no-such-gpu"], "no-such-gpu"),
        (vec!["render", "scenes/bricks.toml"], "--out"),
    ];
    assert_clear_errors(&cases);
}

#[test]
fn insert_writes_images_and_metrics() {
    let dir = tempdir();
    let out = sunsky()
        .args([
            "insert",
            "scenes/bricks.toml",
            "--width",
            "64",
            "--height",
            "48",
            "--lights",
            "16",
            "--ref-lights",
            "64",
        ])
        .args([
            "--shadow-res",
            "512",
            "--ref-shadow-res",
            "512",
            "--validation",
            "--at",
            "0.6,0.15,0.5",
            "--radius",
            "0.15",
        ])
        .arg("--out")
        .arg(dir.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    // Written either way; the exit code is the estimate's status (0 ok, 3 uncertain: at 64x48
    // with 16 lights the estimate may well be uncertain).
    let code = out.status.code().unwrap();
    assert!(code == 0 || code == 3, "insert failed: {}\n{stdout}", String::from_utf8_lossy(&out.stderr));
    for f in ["composite.png", "truth.png", "compare.png", "metrics.json"] {
        assert!(dir.path().join(f).exists() && stdout.contains(f), "{f}");
    }
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("metrics.json")).unwrap()).unwrap();
    assert_eq!(code, if m["status"] == "ok" { 0 } else { 3 }, "exit code and metrics.json status agree");
    for k in ["estimate", "psnr_db", "rmse", "psnr_db_true_light", "psnr_db_thesis_model", "pixels"] {
        assert!(m.get(k).is_some(), "metrics.json lacks {k}");
    }
    for k in ["object", "shadow", "object_and_shadow", "image"] {
        assert!(m["psnr_db"][k].is_number(), "psnr_db.{k}: {}", m["psnr_db"]);
        assert!(m["rmse"][k].is_number());
    }
    assert_eq!(m["estimate"]["La"].as_array().unwrap().len(), 3);
    let ours = m["psnr_db"]["object_and_shadow"].as_f64().unwrap();
    let truth_light = m["psnr_db_true_light"]["object_and_shadow"].as_f64().unwrap();
    let thesis = m["psnr_db_thesis_model"]["object_and_shadow"].as_f64().unwrap();
    assert!(
        ours > thesis + 10.0 && truth_light > thesis + 10.0,
        "ours {ours}, true light {truth_light}, thesis {thesis}"
    );
    assert!(m["pixels"]["object"].as_u64().unwrap() > 0);
    let img = image::open(dir.path().join("compare.png")).unwrap();
    assert_eq!(img.width(), 4 * 64 + 3 * 4, "truth | composite | thesis | error map");

    // Any OBJ mesh as the object (the statue, scaled to the radius).
    let obj_dir = tempdir();
    let out = sunsky()
        .args([
            "insert",
            "scenes/bricks.toml",
            "--width",
            "64",
            "--height",
            "48",
            "--lights",
            "16",
            "--ref-lights",
            "32",
        ])
        .args(["--shadow-res", "512", "--ref-shadow-res", "512", "--object", "scenes/assets/statue.obj"])
        .args(["--at", "0.6,0.3,0.6", "--radius", "0.3", "--json", "--validation", "--out"])
        .arg(obj_dir.path())
        .output()
        .unwrap();
    let code = out.status.code().unwrap();
    assert!(code == 0 || code == 3, "OBJ insert failed: {}", String::from_utf8_lossy(&out.stderr));
    let m: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(code, if m["status"] == "ok" { 0 } else { 3 }, "exit code and status agree");
    assert!(m["pixels"]["object"].as_u64().unwrap() > 10, "the statue is visible: {}", m["pixels"]);

    for (args, needle) in [
        (vec!["--object", "nope.obj"], "nope.obj"),
        (vec!["--radius", "-1"], "--radius"),
        (vec!["--albedo", "2,0,0"], "--albedo"),
        (vec!["--at", "1,2"], "--at"),
        (vec!["--at", "0,-1,0"], "not visible"),
        (vec!["--at", "0,0.3,100"], "footprint"),
    ] {
        let o = sunsky().args(["insert", "scenes/bricks.toml", "--out"]).arg(dir.path()).args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(needle) && !err.contains("panicked"), "{args:?}: {err}");
    }
}

/// `sunsky run --json` ends with one JSON object carrying every figure the loop promises.
#[test]
fn run_prints_one_json_object_with_the_loop_figures() {
    let dir = tempdir();
    let frames = dir.path().join("frames");
    let out = sunsky()
        .args(["run", "--frames", "8", "--capture-every", "2", "--lights", "4", "--ref-lights", "4"])
        .args(["--width", "160", "--height", "120", "--shadow-res", "256", "--protocol", "day-cycle", "--json"])
        .args(["--validation", "--write-every", "4", "--out", frames.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("stdout is one JSON object");
    for key in [
        "frames",
        "fps",
        "captures_done",
        "captures_skipped",
        "estimates_done",
        "rss_start_bytes",
        "rss_end_bytes",
        "device_bytes",
        "pool_allocations_after_warmup",
        "render_thread_waits",
    ] {
        assert!(v[key].is_number(), "{key} missing: {v}");
    }
    for (obj, keys) in [("frame_ms", &["p50", "p95", "p99"][..]), ("estimate_latency_frames", &["p50", "max"][..])] {
        for k in keys {
            assert!(v[obj][k].is_number(), "{obj}.{k} missing: {v}");
        }
    }
    assert_eq!(v["frames"], 8);
    assert_eq!(v["captures_done"].as_u64().unwrap() + v["captures_skipped"].as_u64().unwrap(), 4);
    assert_eq!(v["pool_allocations_after_warmup"], 0);
    assert_eq!(v["render_thread_waits"], 0);
    assert_eq!(v["last_estimate"]["La"].as_array().unwrap().len(), 3);
    assert_eq!(v["last_estimate"]["Ld"].as_array().unwrap().len(), 3);
    assert_eq!(std::fs::read_dir(&frames).unwrap().count(), 2, "frames 1 and 5 written");
}

#[test]
fn run_and_bench_reject_bad_input() {
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["run", "--protocol", "dusk"], "--protocol dusk"),
        (vec!["run", "--lights", "0"], "--lights"),
        (vec!["run", "--ref-lights", "9000"], "--ref-lights"),
        (vec!["run", "--frames", "0"], "--frames"),
        (vec!["run", "--cycle-frames", "1"], "--cycle-frames"),
        (vec!["run", "--slots", "0"], "capture slots"),
        (vec!["run", "--width", "0", "--frames", "2"], "image size"),
        (vec!["run", "--capture-every", "x"], "--capture-every"),
        (vec!["run", "--out", "/proc/no/such", "--frames", "2"], "/proc/no/such"),
        (vec!["run", "scenes/nope.toml"], "scenes/nope.toml"),
        (vec!["run", "--capture-path", "dma"], "--capture-path"),
        // Zero-copy asked for where rows are not packed (lavapipe pads them to 64 bytes).
        (vec!["run", "--capture-path", "zero-copy", "--width", "161", "--height", "40", "--frames", "2"], "not packed"),
        (vec!["bench", "--capture-path", "dma"], "--capture-path"),
        (vec!["bench", "--lights", "0"], "--lights"),
        (vec!["bench", "--segment", "0"], "segment"),
        (vec!["bench", "--settle", "30"], "settle"),
        (vec!["bench", "scenes/nope.toml"], "scenes/nope.toml"),
        // Without bounce light there is no cost of it to leave out.
        (vec!["bench", "--no-bounce-cost"], "--no-bounce-cost"),
    ];
    assert_clear_errors(&cases);
}

#[test]
fn interreflect_names_what_is_missing() {
    let dir = tempdir();
    let o = dir.path().join("report");
    let o = o.to_str().unwrap();
    let refs = dir.path().to_str().unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        // No reference rendered: the scene and the file to render are named.
        (vec!["interreflect", "--references", refs, "--out", o], "reference.json"),
        (vec!["interreflect", "--references", refs, "--out", o, "scenes/nope.toml"], "scenes/nope.toml"),
        (vec!["interreflect", "--references", refs, "--out", o, "--lights", "0"], "--lights"),
        (vec!["interreflect", "--out", o], "--references"),
    ];
    assert_clear_errors(&cases);
}
