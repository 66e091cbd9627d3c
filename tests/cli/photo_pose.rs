//! `--pose-search` from the command line: sunsky's own camera view of plaza, inserted into with
//! a scene file whose camera is 2.8 degrees and 0.18 m off.

use crate::runner::*;

/// plaza's scene file with its camera replaced by `camera` (asset paths made absolute).
fn scene_with_camera(camera: &sunsky_io::scene::Camera, out: &std::path::Path) {
    let text = std::fs::read_to_string(repo().join("scenes/claims/plaza.toml")).unwrap();
    let assets = repo().join("scenes/assets");
    let mut body = String::new();
    let mut in_camera = false;
    for line in text.lines() {
        if line.starts_with('[') {
            in_camera = line == "[camera]";
            if in_camera {
                let v = |p: glam::Vec3| format!("[{}, {}, {}]", p.x, p.y, p.z);
                body.push_str(&format!(
                    "[camera]\nposition = {}\nlook_at = {}\nup = {}\nfov_y_deg = {}\n",
                    v(camera.position),
                    v(camera.look_at),
                    v(camera.up),
                    camera.fov_y_deg
                ));
                continue;
            }
        }
        if !in_camera {
            body.push_str(&line.replace("\"../assets/", &format!("\"{}/", assets.display())));
            body.push('\n');
        }
    }
    std::fs::write(out, body).unwrap();
}

#[test]
fn insert_corrects_a_camera_that_is_off() {
    let dir = tempfile::tempdir().unwrap();
    let cap = dir.path().join("cap");
    let (ok, _, err) = try_run(&[
        "render",
        "scenes/claims/plaza.toml",
        "--out",
        cap.to_str().unwrap(),
        "--width",
        "160",
        "--height",
        "120",
        "--quiet",
    ]);
    assert!(ok, "{err}");
    let world = sunsky_io::scene::load_scene(&repo().join("scenes/claims/plaza.toml")).unwrap();
    let off = sunsky_render::photo::perturbed(&world.camera, [1.2, -2.0, 1.5], glam::Vec3::new(0.12, -0.08, 0.1));
    let scene = dir.path().join("plaza_off.toml");
    scene_with_camera(&off, &scene);
    let out = dir.path().join("ins");
    // `--calibrate none`: the flag's own search, or nothing; `auto` (the default): its choice.
    let args = |pose: bool, auto: bool| {
        let mut a = vec![
            "insert".to_string(),
            scene.display().to_string(),
            "--photo".into(),
            cap.join("radiance.exr").display().to_string(),
            "--footprint".into(),
            "1".into(),
            // sunsky's own render: its shadows are the shadow map's.
            "--sun-visibility".into(),
            "shadow-map".into(),
            "--bounces".into(),
            "0".into(),
            "--no-coarse-check".into(),
            "--out".into(),
            out.display().to_string(),
            "--json".into(),
            "--quiet".into(),
        ];
        if pose {
            a.push("--pose-search".into());
        }
        if !auto {
            a.extend(["--calibrate".into(), "none".into()]);
        }
        a
    };
    let run_json = |pose: bool, auto: bool| {
        let a = args(pose, auto);
        let (code, stdout, err) = run(&a.iter().map(String::as_str).collect::<Vec<_>>());
        assert!(matches!(code, 0 | 3), "{err}");
        serde_json::from_str::<serde_json::Value>(&stdout).unwrap()
    };
    let plain = run_json(false, false);
    let found = run_json(true, false);
    let terms = |m: &serde_json::Value, t: &str| std::array::from_fn(|k| m["estimate"][t][k].as_f64());
    let (la, ld) = (world.light.la, world.light.ld);
    let e_plain = worst_after_gain(terms(&plain, "La"), terms(&plain, "Ld"), la, ld);
    let e_found = worst_after_gain(terms(&found, "La"), terms(&found, "Ld"), la, ld);
    assert!(plain.get("pose").is_none(), "no search, no pose: {}", plain["pose"]);
    let p = &found["pose"];
    assert_eq!(p["determined"], true, "{p}");
    // The camera a JSON's `pose` reports.
    let camera_of = |p: &serde_json::Value| {
        let v = |name: &str| glam::Vec3::from(std::array::from_fn(|k| p[name][k].as_f64().unwrap() as f32));
        sunsky_io::scene::Camera {
            position: v("position"),
            look_at: v("look_at"),
            up: v("up"),
            fov_y_deg: world.camera.fov_y_deg,
        }
    };
    let used = camera_of(p);
    let (deg, m) = sunsky_render::photo::camera_error(&world.camera, &used);
    eprintln!(
        "light {:.2} % off without the search, {:.2} % with; camera {deg:.3} deg, {m:.4} m off",
        100.0 * e_plain,
        100.0 * e_found
    );
    assert!(deg < 0.2 && m < 0.02, "{p}");
    assert!((p["angle_deg"].as_f64().unwrap() - 2.77).abs() < 0.2, "{p}");
    assert!(e_found < 0.02 && e_plain > 0.1, "{e_found} {e_plain}");
    assert_eq!(found["status"], "ok", "{}", found["reason"]);
    // The composite was made at the camera found: written, and the metrics say so.
    assert!(out.join("composite.png").is_file());
    let metrics: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(metrics["pose"]["determined"], true);
    // The default, `--calibrate auto`, tests the pose and corrects it: the same camera.
    let auto = run_json(false, true);
    let c = &auto["calibration"];
    assert!(c["chosen"].as_array().unwrap().iter().any(|x| x == "pose"), "{c}");
    assert_eq!(c["pose"]["chosen"], true, "{c}");
    let q = &auto["pose"];
    let (deg, m) = sunsky_render::photo::camera_error(&world.camera, &camera_of(q));
    assert!(deg < 0.2 && m < 0.02, "auto's camera: {deg} deg, {m} m off: {q}");
    let e_auto = worst_after_gain(terms(&auto, "La"), terms(&auto, "Ld"), la, ld);
    assert!(e_auto < 0.02, "auto: {e_auto}");
}

#[test]
fn pose_search_needs_a_photo() {
    assert_clear_errors(&[(vec!["estimate", "scenes/claims/plaza.toml", "--pose-search"], "--photo")]);
}
