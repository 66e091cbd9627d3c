//! What a hostile or careless user's inputs get (issue 15): each bad input is refused with a
//! message naming it, or reported with an honest status; nothing lands outside `--out`; a
//! capture is never half-written. Most cases need no device; those that run the renderer use
//! tiny images.

mod common;
use common::*;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use sunsky::capture::Capture;
use sunsky::estimator::{estimate, EstimateOptions, Method};
use sunsky::model;

// ---------------------------------------------------------------- helpers

/// A capture made with the model itself: walls and ground facing many ways, shadowed in bands,
/// with the light `la`, `ld` (so the estimate is exact) and `sun` (towards the sun).
fn synthetic(la: [f32; 3], ld: [f32; 3], sun: [f32; 3]) -> Capture {
    let (w, h) = (48u32, 32u32);
    let n = (w * h) as usize;
    let l = glam::Vec3::from(sun).normalize();
    let normals = [[0.0, 1.0, 0.0], [0.6, 0.8, 0.0], [0.0, 0.6, 0.8], [-0.6, 0.8, 0.0], [0.0, 0.0, 1.0]];
    let mut cap = Capture {
        width: w,
        height: h,
        radiance: vec![[0.0; 3]; n],
        albedo: vec![[0.0; 3]; n],
        normal: vec![[0.0; 3]; n],
        shadow: vec![0.0; n],
        ambient: vec![0.0; n],
        depth: vec![2.0; n],
        bounce: None,
        meta: test_meta(w, h, l.into(), la, ld),
    };
    for i in 0..n {
        let (x, y) = (i as u32 % w, i as u32 / w);
        let nrm = normals[(x / 10) as usize % normals.len()];
        let rho = [0.2 + 0.6 * (x as f32 / w as f32), 0.5, 0.8 - 0.5 * (y as f32 / h as f32)];
        let s = if (x + 2 * y) % 7 < 3 { 0.0 } else { 1.0 };
        let c = 0.35 + 0.6 * (y as f32 / h as f32);
        let sun_term = model::sun_term(s, model::cos_incidence(nrm, l.into()), model::sun_up(l, model::UP));
        cap.normal[i] = nrm;
        cap.albedo[i] = rho;
        cap.shadow[i] = s;
        cap.ambient[i] = c;
        cap.radiance[i] = model::radiance(rho, la, ld, c, sun_term);
    }
    cap
}

const SUN: [f32; 3] = [0.3, 0.8, 0.5];
const LA: [f32; 3] = [0.3, 0.35, 0.4];
const LD: [f32; 3] = [1.0, 0.85, 0.8];

fn run(args: &[&str]) -> (i32, String, String) {
    let o = sunsky().args(args).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    (o.status.code().unwrap_or(-1), String::from_utf8_lossy(&o.stdout).into_owned(), err)
}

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

/// A minimal scene file: one plane and one box (built-in shapes), named `name`.
fn scene_text(name: &str, sun_irradiance: &str) -> String {
    format!(
        "name = {name}\n[camera]\nposition = [0, 2, 6]\nlook_at = [0, 0.5, 0]\n[sun]\nelevation_deg = 40\n\
         irradiance = {sun_irradiance}\n[sky]\nirradiance = [0.3, 0.35, 0.4]\n\
         [[mesh]]\nshape = \"plane\"\nsize = [8, 8]\n[[mesh]]\nshape = \"box\"\nsize = [1, 1, 1]\ntranslate = [0, 0.5, 0]\n"
    )
}

fn parse(text: &str, base: &Path) -> Result<sunsky::scene::Scene, String> {
    sunsky::scene::parse_scene_str(text, "hostile.toml", base).map_err(|e| e.to_string())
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

#[test]
fn a_scene_name_cannot_name_a_path() {
    let base = repo().join("scenes");
    for bad in ["\"../../../trav/PWNED\"", "\"/tmp/abs\"", "\"a/b\"", "\"..\"", "\"\"", "\"a\\\\b\"", "\"x\\ny\""] {
        let e = parse(&scene_text(bad, "[1, 1, 1]"), &base).unwrap_err();
        assert!(e.contains("field `name`") && e.contains("hostile.toml:1"), "{bad}: {e}");
    }
    assert_eq!(parse(&scene_text("\"wall-2_b\"", "[1, 1, 1]"), &base).unwrap().name, "wall-2_b");
    // Without a name, the file's stem, made plain.
    let s = sunsky::scene::parse_scene_str(
        &scene_text("\"x\"", "[1, 1, 1]").replacen("name = \"x\"\n", "", 1),
        "../evil dir/my scene.v2.toml",
        &base,
    )
    .unwrap();
    assert_eq!(s.name, "my_scene_v2");
}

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
    let e = parse(&text, d).unwrap_err();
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

#[test]
fn three_vectors_in_a_scene_file_are_exactly_three_numbers() {
    let base = repo().join("scenes");
    let t = scene_text("\"t\"", "[1, 1, 1]");
    for (from, to, field) in [
        ("position = [0, 2, 6]", "position = [0, 2, 6, \"junk\", 99]", "camera.position"),
        ("[0.3, 0.35, 0.4]", "[0.3, 0.35, 0.4, nan]", "sky.irradiance"),
        ("translate = [0, 0.5, 0]", "translate = [0, 0.5]", "mesh[1].translate"),
        // A value over several lines names its field too.
        ("[0.3, 0.35, 0.4]", "[\n  0.3,\n  \"x\",\n  0.4,\n]", "sky.irradiance"),
    ] {
        assert!(t.contains(from));
        let e = parse(&t.replacen(from, to, 1), &base).unwrap_err();
        assert!(e.contains(&format!("field `{field}`")), "{to}: {e}");
    }
}

// ---------------------------------------------------------------- 4. OBJ / MTL values

fn obj_scene(dir: &Path, obj: &str, mtl: &str) -> Result<sunsky::scene::Scene, String> {
    std::fs::write(dir.join("m.obj"), obj).unwrap();
    std::fs::write(dir.join("m.mtl"), mtl).unwrap();
    let text = scene_text("\"objtest\"", "[1, 1, 1]").replace("shape = \"box\"\nsize = [1, 1, 1]", "obj = \"m.obj\"");
    parse(&text, dir)
}

const OBJ: &str =
    "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nvn 0 0 1\nusemtl red\nf 1/1/1 2/2/1 3/3/1\n";
const MTL: &str = "newmtl red\nKd 0.8 0.2 0.2\n";

#[test]
fn obj_and_mtl_values_are_checked_with_file_and_line() {
    let dir = tempdir();
    let d = dir.path();
    obj_scene(d, OBJ, MTL).expect("the good OBJ loads");
    let cases = [
        (OBJ, "newmtl red\n# comment\nKd -1 5 nan\n", "m.mtl:3", "Kd"),
        (OBJ, "newmtl red\nKd 0.5 0.5 inf\n", "m.mtl:2", "Kd"),
        // Found by tests/fuzz.rs: tobj 4.0.5 panicked on a colour of fewer than three numbers.
        (OBJ, "newmtl red\nKd 1\n", "m.mtl:2", "three numbers"),
        (OBJ, "newmtl red\nKs 1 x 2\n", "m.mtl:2", "three numbers"),
        // tobj's "material parse error" had no line.
        (OBJ, "newmtl red\nKd 0.5 0.5 0.5\nNs\n", "m.mtl:3", "Ns needs a number"),
        (OBJ, "newmtl red\nKd 0.5 0.5 0.5\nillum x\n", "m.mtl:3", "illum"),
        (OBJ, "newmtl red\nKd 0.5 0.5 0.5\nmap_Kd\n", "m.mtl:3", "map_Kd needs an image path"),
        (OBJ, "newmtl red\nKd 0.5 0.5 0.5\nmap_Kd missing.png\n", "m.mtl:3", "missing.png"),
        (&OBJ.replace("f 1/1/1 2/2/1 3/3/1", "f 1/1/1 2/7/1 3/3/1"), MTL, "m.obj:10", "texture coordinate 7"),
        (&OBJ.replace("f 1/1/1 2/2/1 3/3/1", "f 1/1/1 2/2/1 9/3/1"), MTL, "m.obj:10", "vertex 9"),
        (&OBJ.replace("f 1/1/1 2/2/1 3/3/1", "f 1/1/1 2/2/-4 3/3/1"), MTL, "m.obj:10", "normal -4"),
        (&OBJ.replace("usemtl red", "usemtl blue"), MTL, "m.obj:9", "usemtl 'blue'"),
    ];
    for (obj, mtl, at, what) in cases {
        let e = obj_scene(d, obj, mtl).unwrap_err();
        assert!(e.contains(at) && e.contains(what), "expected {at} and {what}: {e}");
    }
}

// ---------------------------------------------------------------- 5. irradiance that overflows

#[test]
fn irradiance_is_bounded_so_that_radiance_stays_finite() {
    let base = repo().join("scenes");
    let e = parse(&scene_text("\"big\"", "[3e38, 1, 1]"), &base).unwrap_err();
    assert!(e.contains("field `sun.irradiance`") && e.contains("1e6"), "{e}");
    let e = parse(&scene_text("\"big\"", "[1, 1, 1]").replace("[0.3, 0.35, 0.4]", "[2e6, 0, 0]"), &base).unwrap_err();
    assert!(e.contains("field `sky.irradiance`"), "{e}");
    parse(&scene_text("\"big\"", "[1e6, 1e6, 1e6]"), &base).expect("the bound itself is accepted");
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
        sunsky::capture::write_exr_channels(
            &d.join("radiance.exr"),
            cap.width,
            cap.height,
            channels,
            sunsky::capture::WRITE_COMPRESSION,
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
    sunsky::capture::write_exr_channels(
        &d.join("shadow.exr"),
        cap.width,
        cap.height,
        vec![("Z", v)],
        sunsky::capture::WRITE_COMPRESSION,
    )
    .unwrap();
    let e = sunsky::capture::read_exr_single(&d.join("shadow.exr")).unwrap_err().to_string();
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
fn the_pool_budget_names_the_flags_that_size_what_did_not_fit() {
    let core = core();
    let scene = shipped("wall_holes");
    let over = |cfg: sunsky::renderer::RenderConfig| {
        sunsky::renderer::Renderer::new(core.clone(), scene.clone(), cfg).err().expect("over budget").to_string()
    };
    let mut cfg = config(640, 480, 64, 64);
    cfg.pool_budget = Some(1 << 20);
    let e = over(cfg);
    assert!(e.contains("--width / --height") && e.contains("budget"), "{e}");
    let mut cfg = config(64, 48, 4096, 64);
    cfg.pool_budget = Some(48 << 20);
    let e = over(cfg);
    assert!(e.contains("--shadow-res") && !e.contains("--width"), "{e}");
    assert_clean(&core);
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
fn black_and_nan_camera_views_get_an_honest_status() {
    let opts = EstimateOptions { method: Method::Plain, ..Default::default() };
    let mut cap = synthetic(LA, LD, SUN);
    let e = estimate(&cap.estimate_input(), &opts).unwrap();
    assert_eq!(e.status(), "ok", "{e}");
    cap.radiance.iter_mut().for_each(|p| *p = [0.0; 3]);
    let e = estimate(&cap.estimate_input(), &opts).unwrap();
    assert_ne!(e.status(), "ok", "{e}");
    assert!(e.reason.clone().unwrap_or_default().contains("black"), "{e}");
    cap.radiance.iter_mut().for_each(|p| *p = [f32::NAN; 3]);
    let e = estimate(&cap.estimate_input(), &opts).unwrap();
    assert_eq!(e.status(), "degenerate");
    let why = e.reason.clone().unwrap_or_default();
    assert!(why.contains("1536 a non-finite radiance"), "{why}");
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

#[test]
fn type_errors_in_a_scene_file_name_the_field() {
    let base = repo().join("scenes");
    let e = parse(&scene_text("\"t\"", "\"bright\""), &base).unwrap_err();
    assert!(e.contains("hostile.toml:7") && e.contains("field `sun.irradiance`"), "{e}");
    let e = parse(&scene_text("\"t\"", "[1, 1, 1]").replace("size = [1, 1, 1]", "size = \"big\""), &base).unwrap_err();
    assert!(e.contains("field `mesh[1].size`"), "{e}");
    let e = parse(&scene_text("\"t\"", "[1, 1, 1]").replace("[camera]\n", "[camera]\nfov_y_deg = true\n"), &base)
        .unwrap_err();
    assert!(e.contains("field `camera.fov_y_deg`"), "{e}");
}
