//! What a hostile or careless user's inputs get (issue 15): each bad input is refused with a
//! message naming it, or reported with an honest status; nothing lands outside `--out`; a
//! capture is never half-written. Most cases need no device; those that run the renderer use
//! tiny images.

use crate::runner::*;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use sunsky_io::capture::Capture;
use sunsky_testkit::hostile::*;

// ---------------------------------------------------------------- helpers

fn estimate_cli(dir: &Path) -> (i32, String, String) {
    run(&["estimate", dir.to_str().unwrap(), "--json"])
}

/// Every file below `root`, as paths.
fn files_below(root: &Path) -> Vec<PathBuf> {
    let mut out = vec![];
    let mut todo = vec![root.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                todo.push(p);
            } else {
                out.push(p);
            }
        }
    }
    out
}

// ---------------------------------------------------------------- 1. --frames of any size

/// `--frames 2^64 - 1 --capture-every 0` used to panic ("capacity overflow") on a per-frame
/// Vec; now the loop runs with statistics in constant memory. The run is stopped after 200
/// frames: resident memory must not grow with them.
#[test]
fn a_run_of_any_frame_count_starts_and_keeps_its_memory() {
    let dir = tempdir();
    let out = dir.path().join("frames");
    let mut child = sunsky()
        .args(["run", "--frames", "18446744073709551615", "--capture-every", "0"])
        .args(["--width", "64", "--height", "48", "--lights", "4", "--ref-lights", "4", "--shadow-res", "64"])
        .args(["--write-every", "1", "--quiet", "--out", out.to_str().unwrap()])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let rss = |pid: u32| -> u64 {
        let s = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
        s.lines()
            .find_map(|l| l.strip_prefix("VmRSS:"))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
            .unwrap_or(0)
    };
    let wait_for = |child: &mut std::process::Child, frame: u64| {
        let file = out.join(format!("frame_{frame:06}.png"));
        let deadline = Instant::now() + Duration::from_secs(300);
        while !file.exists() {
            if let Some(status) = child.try_wait().unwrap() {
                let mut err = String::new();
                std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
                panic!("the run ended ({status}) before frame {frame}: {err}");
            }
            assert!(Instant::now() < deadline, "frame {frame} not written within 300 s");
            std::thread::sleep(Duration::from_millis(20));
        }
    };
    wait_for(&mut child, 20);
    let early = rss(child.id());
    wait_for(&mut child, 220);
    let late = rss(child.id());
    assert!(child.try_wait().unwrap().is_none(), "the run must still be going");
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(early > 0 && late > 0, "VmRSS readable");
    assert!(late <= early + 4096, "resident memory grew from {early} kB to {late} kB over 200 frames");
}

// ---------------------------------------------------------------- 3. names stay inside --out

/// A scene file naming itself `../../../PWNED`: study and eval refuse it up front, and nothing
/// lands anywhere but the scene file's own folder.
#[test]
fn study_and_eval_write_nothing_outside_out_whatever_a_scene_says() {
    let dir = tempdir();
    let root = dir.path();
    let scene = root.join("wall_holes.toml");
    std::fs::write(&scene, scene_text("\"../../../PWNED\"", "[1, 1, 1]")).unwrap();
    let out = root.join("a/b/out");
    // A good scene first: the bad second one must fail before anything is rendered or created.
    let good = repo().join("scenes/bricks.toml");
    let (code, _, err) = run(&[
        "study",
        good.to_str().unwrap(),
        scene.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--lights",
        "1",
        "--shadow-res",
        "256",
        "--repeats",
        "1",
        "--quiet",
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("field `name`"), "{err}");
    let (code, _, err) = run(&[
        "eval",
        "--scenes",
        root.to_str().unwrap(),
        "--scene",
        "wall_holes",
        "--protocol",
        "sun-strength",
        "--lights",
        "4",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("field `name`") && err.contains("wall_holes.toml"), "{err}");
    for f in files_below(root) {
        assert!(f == scene || f.starts_with(&out), "{} written outside --out", f.display());
    }
    // Both refused up front: not even the output folder was made.
    assert!(!out.exists(), "--out created before the scene files were checked");
}

// ---------------------------------------------------------------- inputs that are not files

/// Runs `args` with a deadline: an input that hangs the reader (a FIFO) fails the test.
fn run_within(args: &[&str], secs: u64) -> (i32, String) {
    let mut child =
        sunsky().args(args).stdout(std::process::Stdio::null()).stderr(std::process::Stdio::piped()).spawn().unwrap();
    let deadline = Instant::now() + Duration::from_secs(secs);
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let mut err = String::new();
            std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
            assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
            return (status.code().unwrap_or(-1), err);
        }
        if Instant::now() > deadline {
            child.kill().unwrap();
            panic!("{args:?} still running after {secs} s (a hang)");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn folders_devices_fifos_and_oversized_inputs_are_refused_at_once() {
    let dir = tempdir();
    let d = dir.path();
    // A folder as the scene file: said once.
    let (code, err) = run_within(&["render", d.to_str().unwrap(), "--out", d.join("o").to_str().unwrap()], 60);
    assert_eq!(code, 1);
    assert_eq!(err.matches("is a folder").count(), 1, "{err}");
    // A FIFO as the scene file: refused, not waited on.
    let fifo = d.join("scene.toml");
    assert!(std::process::Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    let (code, err) = run_within(&["render", fifo.to_str().unwrap(), "--out", d.join("o").to_str().unwrap()], 60);
    assert_eq!(code, 1);
    assert!(err.contains("not a regular file"), "{err}");
    // /dev/zero as an OBJ, as an MTL, and as the camera image: refused before a byte is read.
    let text = scene_text("\"z\"", "[1, 1, 1]").replace("shape = \"box\"\nsize = [1, 1, 1]", "obj = \"/dev/zero\"");
    let e = parse_scene(&text, d).unwrap_err();
    assert!(e.contains("/dev/zero: cannot read: is not a regular file"), "{e}");
    let e = obj_scene(d, &OBJ.replace("mtllib m.mtl", "mtllib /dev/zero"), MTL).unwrap_err();
    assert!(e.contains("m.obj:1: mtllib /dev/zero") && e.contains("not a regular file"), "{e}");
    let cap = d.join("cap");
    synthetic(LA, LD, SUN).write_folder(&cap).unwrap();
    let (code, err) = run_within(&["estimate", cap.to_str().unwrap(), "--radiance", "/dev/zero"], 60);
    assert_eq!(code, 1);
    assert!(err.contains("/dev/zero") && err.contains("not a regular file"), "{err}");
    // An --out that is a file.
    let file = d.join("plain.txt");
    std::fs::write(&file, "x").unwrap();
    for args in [
        vec![
            "render",
            "--out",
            file.to_str().unwrap(),
            "--width",
            "32",
            "--height",
            "24",
            "--lights",
            "2",
            "--ref-lights",
            "2",
        ],
        vec!["eval", "--out", file.to_str().unwrap(), "--scene", "statue", "--protocol", "sun-colour"],
    ] {
        let (code, err) = run_within(&args, 120);
        assert_eq!(code, 1, "{args:?}");
        assert!(err.contains("exists and is not a folder"), "{args:?}: {err}");
    }
    // An OBJ index no vertex list can hold.
    let e =
        obj_scene(d, &OBJ.replace("f 1/1/1 2/2/1 3/3/1", "f 1/1/1 2/2/1 -9223372036854775808/3/1"), MTL).unwrap_err();
    assert!(e.contains("m.obj:10") && e.contains("vertex -9223372036854775808"), "{e}");
}

// ---------------------------------------------------------------- 4. OBJ / MTL values

// ---------------------------------------------------------------- 5. irradiance that overflows

#[test]
fn irradiance_is_bounded_so_that_radiance_stays_finite() {
    let base = repo().join("scenes");
    let e = parse_scene(&scene_text("\"big\"", "[3e38, 1, 1]"), &base).unwrap_err();
    assert!(e.contains("field `sun.irradiance`") && e.contains("1e6"), "{e}");
    let e =
        parse_scene(&scene_text("\"big\"", "[1, 1, 1]").replace("[0.3, 0.35, 0.4]", "[2e6, 0, 0]"), &base).unwrap_err();
    assert!(e.contains("field `sky.irradiance`"), "{e}");
    parse_scene(&scene_text("\"big\"", "[1e6, 1e6, 1e6]"), &base).expect("the bound itself is accepted");
    // On the command line, before a device starts.
    assert_clear_errors(&[(vec!["render", "--ld", "3e38,1,1", "--out", "/nonexistent/x"], "--ld")]);
    // And a capture whose radiance is not finite is never written.
    let mut cap = synthetic(LA, LD, SUN);
    cap.radiance[7] = [f32::INFINITY, 0.0, 0.0];
    let dir = tempdir();
    let e = cap.write_folder(dir.path()).unwrap_err().to_string();
    assert!(e.contains("non-finite") && e.contains("pixel 7"), "{e}");
    assert!(!dir.path().join("capture.json").exists());
}

// ---------------------------------------------------------------- 6. EXR channel layouts

#[test]
fn unknown_exr_channel_layouts_are_refused_with_the_channels_found() {
    let dir = tempdir();
    let d = dir.path();
    let cap = synthetic(LA, LD, SUN);
    cap.write_folder(d).unwrap();
    // As another writer would leave it: no file list.
    let jp = d.join("capture.json");
    let mut meta: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&jp).unwrap()).unwrap();
    meta.as_object_mut().unwrap().remove("files");
    std::fs::write(&jp, meta.to_string()).unwrap();
    let (code, _, err) = estimate_cli(d);
    assert_eq!(code, 0, "{err}");
    let n = (cap.width * cap.height) as usize;
    let ch = |k: usize| cap.radiance.iter().map(|p| p[k]).collect::<Vec<f32>>();
    let write = |names: [&str; 3]| {
        let channels = vec![(names[0], ch(0)), (names[1], ch(1)), (names[2], ch(2))];
        sunsky_io::capture::write_exr_channels(
            &d.join("radiance.exr"),
            cap.width,
            cap.height,
            channels,
            sunsky_io::capture::WRITE_COMPRESSION,
        )
        .unwrap();
    };
    write(["X", "Y", "Z"]);
    let (code, _, err) = estimate_cli(d);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("radiance.exr") && err.contains("\"X\", \"Y\", \"Z\""), "{err}");
    write(["R", "G", "Y"]);
    let (code, _, err) = estimate_cli(d);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("[\"G\", \"R\", \"Y\"]"), "{err}");
    // Single-channel textures too.
    let v = vec![0.5f32; n];
    sunsky_io::capture::write_exr_channels(
        &d.join("shadow.exr"),
        cap.width,
        cap.height,
        vec![("Z", v)],
        sunsky_io::capture::WRITE_COMPRESSION,
    )
    .unwrap();
    let e = sunsky_io::capture::read_exr_single(&d.join("shadow.exr")).unwrap_err().to_string();
    assert!(e.contains("[\"Z\"]"), "{e}");
}

// ---------------------------------------------------------------- 7. never half-written

#[test]
fn a_rewrite_that_fails_part_way_leaves_no_capture_and_a_foreign_texture_is_refused() {
    let dir = tempdir();
    let d = dir.path().join("cap");
    synthetic(LA, LD, SUN).write_folder(&d).unwrap();
    let (code, _, err) = estimate_cli(&d);
    assert_eq!(code, 0, "{err}");
    // A re-render with other light that fails part-way: depth.exr (the last texture) cannot be
    // replaced. The textures before it are new, but no capture.json vouches for them.
    let other = synthetic([0.6, 0.6, 0.6], [2.0, 2.0, 2.0], SUN);
    std::fs::remove_file(d.join("depth.exr")).unwrap();
    std::fs::create_dir_all(d.join("depth.exr/blocker")).unwrap();
    assert!(other.write_folder(&d).is_err());
    let (code, _, err) = estimate_cli(&d);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("capture.json"), "{err}");
    assert!(!files_below(&d).iter().any(|f| f.file_name().unwrap().to_string_lossy().starts_with(".partial")));
    // A texture of another capture copied in: its size or CRC differs from the list.
    std::fs::remove_dir_all(&d).unwrap();
    synthetic(LA, LD, SUN).write_folder(&d).unwrap();
    let e = dir.path().join("other");
    other.write_folder(&e).unwrap();
    std::fs::copy(e.join("radiance.exr"), d.join("radiance.exr")).unwrap();
    let (code, _, err) = estimate_cli(&d);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("radiance.exr") && err.contains("CRC-32"), "{err}");
    let e2 = Capture::read_folder(&d).unwrap_err().to_string();
    assert!(e2.contains("radiance.exr") && e2.contains("not the one this capture wrote"), "{e2}");
    // A listed texture that is missing is refused, not made up (depth is optional only when
    // the list does not name it).
    std::fs::remove_dir_all(&d).unwrap();
    synthetic(LA, LD, SUN).write_folder(&d).unwrap();
    std::fs::remove_file(d.join("depth.exr")).unwrap();
    let e3 = Capture::read_folder(&d).unwrap_err().to_string();
    assert!(e3.contains("depth.exr"), "{e3}");
    let (code, _, err) = estimate_cli(&d);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("depth"), "{err}");
}

// ---------------------------------------------------------------- 8. insert: camera inside

#[test]
fn an_object_around_the_camera_and_a_black_truth_are_refused() {
    let scene = shipped("wall_holes");
    let at = scene.camera.position;
    let at = format!("{},{},{}", at.x, at.y, at.z);
    let dir = tempdir();
    let small = ["--width", "64", "--height", "48", "--lights", "4", "--ref-lights", "4", "--shadow-res", "64"];
    let out = dir.path().join("i");
    let mut args = vec!["insert", "--at", &at, "--radius", "0.5", "--out", out.to_str().unwrap()];
    args.extend(small);
    let (code, _, err) = run(&args);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("inside the object"), "{err}");
    // No light at all: the truth is black and there is no PSNR to give.
    let dark = dir.path().join("dark.toml");
    std::fs::write(&dark, scene_text("\"dark\"", "[0, 0, 0]").replace("[0.3, 0.35, 0.4]", "[0, 0, 0]")).unwrap();
    let mut args =
        vec!["insert", dark.to_str().unwrap(), "--at", "2,0.3,2", "--radius", "0.3", "--out", out.to_str().unwrap()];
    args.extend(small);
    let (code, _, err) = run(&args);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("peak radiance") || err.contains("not determined"), "{err}");
    assert!(!out.join("metrics.json").exists(), "no score written for a black truth");
}

// ---------------------------------------------------------------- weaker cases

#[test]
fn negative_values_are_values_not_flags() {
    // Both parse as values: the error is the irradiance check's, naming --ld, not clap's.
    let (code, _, err) = run(&["render", "--sun-dir", "-0.3,0.8,0.5", "--ld", "-1,1,1", "--out", "/nonexistent/x"]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("--ld") && err.contains("irradiance"), "{err}");
    let (code, _, err) = run(&["run", "--capture-every", "-1"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("invalid value '-1' for '--capture-every"), "{err}");
}

#[test]
fn capture_json_up_and_truth_are_checked() {
    let dir = tempdir();
    let d = dir.path();
    synthetic(LA, LD, SUN).write_folder(d).unwrap();
    let jp = d.join("capture.json");
    let good: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&jp).unwrap()).unwrap();
    for (key, value, needle) in [
        ("up", serde_json::json!([0, 0, 0]), "up"),
        ("up", serde_json::json!("y"), "up"),
        ("truth", serde_json::json!({"La": "bright", "Ld": [1, 1, 1]}), "truth"),
        ("truth", serde_json::json!({"La": [-1, 0, 0], "Ld": [1, 1, 1]}), "truth"),
    ] {
        let mut m = good.clone();
        m[key] = value.clone();
        std::fs::write(&jp, m.to_string()).unwrap();
        let (code, _, err) = estimate_cli(d);
        assert_eq!(code, 1, "{key} = {value}: {err}");
        assert!(err.contains(needle) && err.contains("capture.json"), "{key} = {value}: {err}");
        assert!(!err.contains("below the horizon"), "{err}");
    }
}

#[test]
fn estimate_exit_codes_say_the_status() {
    let dir = tempdir();
    let ok = dir.path().join("ok");
    synthetic(LA, LD, SUN).write_folder(&ok).unwrap();
    let (code, out, err) = estimate_cli(&ok);
    assert_eq!(code, 0, "{out}{err}");
    let mut black = synthetic(LA, LD, SUN);
    black.radiance.iter_mut().for_each(|p| *p = [0.0; 3]);
    black.meta.truth = None;
    let b = dir.path().join("black");
    black.write_folder(&b).unwrap();
    let (code, out, _) = estimate_cli(&b);
    assert_eq!(code, 3, "uncertain: {out}");
    assert!(out.contains("\"status\": \"uncertain\""), "{out}");
    let night = dir.path().join("night");
    synthetic(LA, [0.0; 3], [0.3, -0.5, 0.5]).write_folder(&night).unwrap();
    let (code, out, _) = estimate_cli(&night);
    assert_eq!(code, 4, "degenerate: {out}");
    assert!(out.contains("\"status\": \"degenerate\""), "{out}");
}
