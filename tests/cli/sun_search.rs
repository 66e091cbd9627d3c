//! The sun from the data (issue 18, part 2): `estimate --photo --sun-search` on sunsky's own
//! renders (its camera view as the photo, point-sampled: `--footprint 1`), from a start 14
//! degrees off (a heading or clock error) and from scratch; and where the photo shows no
//! sunlight, no direction is claimed. The path-traced photos' figures are in docs/sun.md.

use crate::runner::*;

/// The scene `name` with its sun turned by (+9, +14) degrees of (elevation, azimuth).
fn off_scene(name: &str, dir: &std::path::Path) -> std::path::PathBuf {
    let text = std::fs::read_to_string(repo().join(format!("scenes/{name}.toml"))).unwrap();
    let assets = repo().join("scenes/assets");
    let mut out = String::new();
    for line in text.lines() {
        let l = line.trim_start();
        let num = |l: &str| l.split('=').nth(1).unwrap().split('#').next().unwrap().trim().parse::<f32>().unwrap();
        if l.starts_with("elevation_deg") {
            out.push_str(&format!("elevation_deg = {}\n", num(l) + 9.0));
        } else if l.starts_with("azimuth_deg") {
            out.push_str(&format!("azimuth_deg = {}\n", num(l) + 14.0));
        } else {
            out.push_str(&line.replace("\"assets/", &format!("\"{}/", assets.display())));
            out.push('\n');
        }
    }
    let p = dir.join(format!("{name}-off.toml"));
    std::fs::write(&p, out).unwrap();
    p
}

/// sunsky's own camera view of `name` at 160x120 (its scene's sun), as a photo.
fn own_photo(name: &str, dir: &std::path::Path, extra: &[&str]) -> std::path::PathBuf {
    let out = dir.join(format!("{name}-render"));
    let o = sunsky()
        .args(["render", &format!("scenes/{name}.toml"), "--width", "160", "--height", "120", "--quiet", "--out"])
        .arg(&out)
        .args(extra)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    out.join("radiance.exr")
}

fn search(scene: &std::path::Path, photo: &std::path::Path, mode: &str) -> serde_json::Value {
    let o = sunsky()
        .arg("estimate")
        .arg(scene)
        .args(["--json", "--validation", "--footprint", "1", "--bounces", "0", "--sun-search", mode, "--photo"])
        .arg(photo)
        .output()
        .unwrap();
    serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{mode}: {e}: {}", String::from_utf8_lossy(&o.stderr)))
}

fn angle(a: &serde_json::Value, b: glam::Vec3) -> f64 {
    let a =
        glam::Vec3::new(a[0].as_f64().unwrap() as f32, a[1].as_f64().unwrap() as f32, a[2].as_f64().unwrap() as f32);
    sunsky_render::sun_search::angle_deg(a, b)
}

/// From 14 degrees off (wall_holes, statue) and from scratch (wall_holes): within 1 degree of
/// the sun the photo was rendered with, determined, with the candidates counted; the estimate
/// then uses that direction.
#[test]
fn the_sun_search_finds_the_sun_of_its_own_renders() {
    let tmp = tempdir();
    let dir = tmp.path();
    for name in ["wall_holes", "statue"] {
        let truth = shipped(name).sun_direction;
        let photo = own_photo(name, dir, &[]);
        let off = off_scene(name, dir);
        let start = sunsky_io::scene::load_scene(&off).unwrap().sun_direction;
        assert!(sunsky_render::sun_search::angle_deg(start, truth) > 10.0, "the start must be off");
        let j = search(&off, &photo, "refine");
        let r = &j["sun_search"];
        let err = angle(&r["direction"], truth);
        eprintln!(
            "{name} refine: {err:.3} deg off (start {:.1} deg off), +- {}, {} candidates",
            sunsky_render::sun_search::angle_deg(start, truth),
            r["uncertainty_deg"],
            r["candidates"]
        );
        assert!(err <= 1.0 && r["determined"] == true, "{name}: {err} deg: {r}");
        assert!(r["candidates"].as_u64().unwrap() > r["candidates_coarse"].as_u64().unwrap());
        assert!(angle(&j["sun_direction"], truth) <= 1.0, "the estimate uses the direction found");
        assert_eq!(j["status"], "ok", "{j}");
    }
    let truth = shipped("wall_holes").sun_direction;
    let photo = own_photo("wall_holes", dir, &[]);
    let j = search(&off_scene("wall_holes", dir), &photo, "scratch");
    let err = angle(&j["sun_search"]["direction"], truth);
    eprintln!("wall_holes scratch: {err:.3} deg off, {} candidates", j["sun_search"]["candidates"]);
    assert!(err <= 1.0 && j["sun_search"]["determined"] == true, "{err}: {}", j["sun_search"]);
}

/// A photo without sunlight (Ld = 0): no shadow fixes the sun. The search says so, the
/// estimate keeps the scene's sun and is `uncertain`, with the reason.
#[test]
fn without_sunlight_the_search_claims_no_direction() {
    let tmp = tempdir();
    let dir = tmp.path();
    let photo = own_photo("wall_holes", dir, &["--ld", "0,0,0"]);
    let j = search(&repo().join("scenes/wall_holes.toml"), &photo, "refine");
    let r = &j["sun_search"];
    eprintln!("overcast: {r}");
    assert_eq!(r["determined"], false, "{r}");
    assert!(r["uncertainty_deg"].is_null());
    assert_ne!(j["status"], "ok");
    assert!(j["reason"].as_str().unwrap().contains("sun search"), "{}", j["reason"]);
}

/// A capture folder given a sun 13 degrees off, its `s` rendered there too (as a twin with a
/// heading error would give it), its radiance at the true sun: with its twin (`--scene`) the
/// search finds the sun within a degree, the capture's `s` is re-rendered there, and the
/// estimate is right. Without the re-render the estimate would fit the wrong shadows.
#[test]
fn the_sun_search_works_on_a_capture_folder_with_its_scene() {
    let tmp = tempdir();
    let dir = tmp.path();
    let scene = shipped("wall_holes");
    let off = off_scene("wall_holes", dir);
    let start = sunsky_io::scene::load_scene(&off).unwrap().sun_direction;
    // The true capture with the wrong sun's shadows in place of its own.
    let core = core();
    let (mut cap, _) = render_scene(&core, scene.clone(), config(160, 120, 1024, 1024), 256, 256);
    let wrong = sunsky_io::scene::Scene { sun_direction: start, ..scene.clone() };
    let (wrong, _) = render_scene(&core, wrong, config(160, 120, 1024, 1024), 1, 1);
    assert_clean(&core);
    cap.sun_shadow = wrong.sun_shadow;
    let capture = dir.join("capture");
    cap.write_folder(&capture).unwrap();
    let run = |search: bool| -> serde_json::Value {
        let mut cmd = sunsky();
        cmd.arg("estimate").arg(&capture).args(["--json", "--validation"]);
        cmd.arg(format!("--sun-dir={},{},{}", start.x, start.y, start.z));
        if search {
            cmd.args(["--sun-search", "refine", "--scene", "scenes/wall_holes.toml"]);
        }
        let o = cmd.output().unwrap();
        serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&o.stderr)))
    };
    let worst = |j: &serde_json::Value| -> f64 {
        (0..3)
            .flat_map(|k| {
                [
                    j["La"][k].as_f64().unwrap() / scene.light.la[k] as f64 - 1.0,
                    j["Ld"][k].as_f64().unwrap() / scene.light.ld[k] as f64 - 1.0,
                ]
            })
            .map(f64::abs)
            .fold(0.0, f64::max)
    };
    let without = run(false);
    let j = run(true);
    let r = &j["sun_search"];
    let err = angle(&r["direction"], scene.sun_direction);
    eprintln!(
        "capture folder refine: {err:.3} deg off (start {:.1} deg off), {} candidates; worst La/Ld {:.2} % (without the search {:.2} %)",
        sunsky_render::sun_search::angle_deg(start, scene.sun_direction),
        r["candidates"],
        100.0 * worst(&j),
        100.0 * worst(&without)
    );
    assert!(err <= 1.0 && r["determined"] == true, "{err} deg: {r}");
    assert!(angle(&j["sun_direction"], scene.sun_direction) <= 1.0, "the estimate uses the direction found");
    assert!(worst(&j) < 0.03, "{j}");
    assert!(worst(&without) > 0.10, "the wrong shadows must matter: {without}");
    assert_eq!(j["status"], "ok", "{j}");
}

#[test]
fn sun_search_refuses_what_it_cannot_do() {
    let tmp = tempdir();
    let capture = own_photo("wall_holes", tmp.path(), &[]).parent().unwrap().to_path_buf();
    let capture = capture.to_str().unwrap().to_string();
    assert_clear_errors(&[
        (vec!["estimate", "scenes/wall_holes.toml", "--sun-search", "refine"], "--photo"),
        (vec!["estimate", &capture, "--sun-search", "refine"], "--scene"),
        (vec!["estimate", &capture, "--sun-search", "refine", "--scene", "scenes/statue.toml"], "does not see"),
        (vec!["estimate", &capture, "--sun-search", "refine", "--scene", "scenes/nope.toml"], "nope.toml"),
        (vec!["estimate", "scenes/wall_holes.toml", "--photo", "x.exr", "--sun-search", "sideways"], "sideways"),
    ]);
}
