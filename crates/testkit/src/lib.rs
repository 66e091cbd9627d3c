//! What sunsky's test harnesses share (one harness per crate: `crates/*/tests/*/main.rs`, and
//! the command line's `tests/cli/main.rs`): a validated Vulkan core and its canary, the
//! repository's paths and scenes, renders, pixel lookup, the GPU-against-CPU composite
//! comparison, and the path tracer's references (Mitsuba 3, `tools/mitsuba_reference.py`).

pub mod hostile;

use std::path::{Path, PathBuf};
use std::sync::Arc;
use sunsky_gpu::vk::{CoreOptions, VulkanCore};
use sunsky_io::capture::{Capture, CaptureMeta, FORMAT};
use sunsky_io::scene::{parse_scene_str, Scene};
use sunsky_model::Light;
use sunsky_render::renderer::{FrameParams, FrameStats, RenderConfig, Renderer};

/// A core with the Khronos validation layer on (always, in tests). Fails if it is missing.
pub fn core() -> Arc<VulkanCore> {
    let opts = CoreOptions { validation: true, device: std::env::var("SUNSKY_DEVICE").ok() };
    VulkanCore::new(&opts)
        .expect("Vulkan with VK_LAYER_KHRONOS_validation (apt install vulkan-validationlayers mesa-vulkan-drivers)")
}

/// The validation canary: any error message fails the test.
pub fn assert_clean(core: &VulkanCore) {
    let v = core.validation();
    assert_eq!(v.errors(), 0, "validation errors: {:#?}", v.messages());
}

/// The workspace root (this crate is `crates/testkit`).
pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().expect("the workspace root")
}

pub fn scene(toml: &str) -> Scene {
    parse_scene_str(toml, "test.toml", &repo().join("scenes")).expect("test scene parses")
}

pub fn shipped(name: &str) -> Scene {
    sunsky_io::scene::load_scene(&repo().join("scenes").join(format!("{name}.toml"))).expect("shipped scene loads")
}

pub fn config(w: u32, h: u32, shadow_res: u32, ref_shadow_res: u32) -> RenderConfig {
    RenderConfig { width: w, height: h, shadow_res, ref_shadow_res, batch_layers: 32, ..Default::default() }
}

pub fn render(renderer: &mut Renderer, p: &FrameParams) -> (Capture, FrameStats) {
    let stats = renderer.render_frame(p, &mut |_, _| {}).expect("frame renders");
    (renderer.read_capture(p), stats)
}

/// The digital view's surface points of `scene` at `w` x `h` (16 lights, 256-texel maps):
/// (position, normal) per pixel, the points a bounce bake gathers at.
pub fn view_points(core: &Arc<VulkanCore>, scene: &Scene, w: u32, h: u32) -> Vec<([f32; 3], [f32; 3])> {
    let mut r = Renderer::new(core.clone(), scene.clone(), config(w, h, 256, 256)).expect("renderer");
    let mut p = FrameParams::from_scene(scene, 16);
    p.lights = 16;
    p.camera_view = false;
    let (c, _) = render(&mut r, &p);
    r.read_positions().into_iter().zip(c.normal.iter().copied()).collect()
}

/// Renders `scene` once at the given fidelities; returns the capture and counters.
pub fn render_scene(
    core: &Arc<VulkanCore>,
    scene: Scene,
    cfg: RenderConfig,
    lights: u32,
    ref_lights: u32,
) -> (Capture, FrameStats) {
    let mut p = FrameParams::from_scene(&scene, ref_lights);
    p.lights = lights;
    let mut r = Renderer::new(core.clone(), scene, cfg).expect("renderer");
    render(&mut r, &p)
}

/// The pixel (x, y) where world point `p` lands in the camera image, if on screen.
pub fn pixel_of(scene: &Scene, w: u32, h: u32, p: glam::Vec3) -> Option<(u32, u32)> {
    // Same projection as the renderer (near/far do not change x, y).
    let vp = scene.camera.view_proj(w as f32 / h as f32, 0.05, 100.0);
    let c = vp * p.extend(1.0);
    if c.w <= 0.0 {
        return None;
    }
    let ndc = c.truncate() / c.w;
    let x = (ndc.x * 0.5 + 0.5) * w as f32;
    let y = (ndc.y * 0.5 + 0.5) * h as f32;
    (x >= 0.0 && y >= 0.0 && x < w as f32 && y < h as f32).then_some((x as u32, y as u32))
}

pub fn tempdir() -> tempfile::TempDir {
    tempfile::tempdir().expect("temp dir")
}

/// capture.json of a capture a test makes by hand: world normals, +Y up, the light it was made
/// with as truth; the file list is the writer's.
pub fn test_meta(w: u32, h: u32, sun_direction: [f32; 3], la: [f32; 3], ld: [f32; 3]) -> CaptureMeta {
    CaptureMeta {
        format: FORMAT.into(),
        width: w,
        height: h,
        normal_space: Some("world".into()),
        up: Some([0.0, 1.0, 0.0]),
        sun_direction,
        truth: Some(Light::new(la, ld)),
        digital_view: None,
        camera_view: None,
        scene: None,
        generator: Some("a test".into()),
        sky_visibility: None,
        files: None,
    }
}

/// The GPU's composite against the CPU's on the same inputs: the largest per-pixel channel
/// difference must be 0 on a CPU device (the same f32 operations in the same order, no fused
/// multiply-adds) and within a few ulps of the peak on a GPU (it may fuse or reorder). Returns
/// the largest difference.
pub fn assert_same_composite(core: &VulkanCore, gpu: &[[f32; 3]], cpu: &[[f32; 3]], what: &str) -> f32 {
    let peak = cpu.iter().flatten().fold(0.0f32, |m, &x| m.max(x));
    let tolerance = if core.is_cpu_device() { 0.0 } else { 2e-6 * peak };
    let (mut worst, mut at) = (0.0f32, 0);
    for (i, (g, c)) in gpu.iter().zip(cpu).enumerate() {
        let d = (0..3).map(|k| (g[k] - c[k]).abs()).fold(0.0, f32::max);
        if d > worst {
            (worst, at) = (d, i);
        }
    }
    eprintln!("{what}: worst |GPU - CPU| {worst:.3e} at pixel {at} (peak {peak:.3e})");
    assert!(
        worst <= tolerance,
        "{what}, pixel {at}: GPU {:?} vs CPU {:?} (tolerance {tolerance:.2e})",
        gpu[at],
        cpu[at]
    );
    worst
}

/// The Mitsuba venv's python, or None (the test skips) where there is none and the suite does
/// not require it (`./ci/test` makes the venv and sets SUNSKY_REQUIRE_MITSUBA=1).
pub fn mitsuba() -> Option<PathBuf> {
    if let Ok(p) = std::env::var("SUNSKY_MITSUBA_PYTHON") {
        return Some(p.into());
    }
    let local = repo().join(".venv-mitsuba/bin/python");
    if local.exists() {
        return Some(local);
    }
    assert!(
        std::env::var_os("SUNSKY_REQUIRE_MITSUBA").is_none(),
        "SUNSKY_REQUIRE_MITSUBA is set but there is no Mitsuba venv: run ./ci/mitsuba-venv"
    );
    eprintln!("skipped: no Mitsuba venv (run ./ci/mitsuba-venv; ./ci/test requires it)");
    None
}

/// Runs `cmd`, which must succeed; its stdout.
pub fn run_ok(cmd: &mut std::process::Command) -> String {
    let out = cmd.output().expect("command runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{cmd:?} failed: {err}");
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The twin of shipped `scene` with its default object (a grey sphere at its `[object]`
/// spot, as `sunsky twin` writes it) and its path-traced references. Renders are cached under
/// `target/path-traced/`, keyed by the CRC-32 of the twin's files, the tool and its arguments:
/// a change to the scene, the exporter or the tool renders afresh. One call at a time, in
/// every harness of one process: the twin's folder is rewritten each call, and a render two
/// tests need is made once (the second finds it cached).
pub fn reference(python: &Path, scene: &str, w: u32, h: u32, spp: u32, extra: &[&str]) -> (PathBuf, PathBuf) {
    static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());
    // A test that panicked inside left nothing half-done that the next call does not redo.
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let base = repo().join("target/path-traced");
    let twin = base.join(format!("twin-{scene}"));
    let _ = std::fs::remove_dir_all(&twin);
    let s = shipped(scene);
    let spot = s.object_spot();
    let mesh =
        sunsky_render::insert::object_mesh(&sunsky_render::insert::ObjectKind::Sphere, spot.position, spot.radius)
            .expect("the scene's object");
    sunsky_io::twin_export::write_twin(&s, Some((&mesh, [0.8; 3])), None, &twin).expect("the twin is written");
    let mut h32 = crc32fast::Hasher::new();
    let mut names: Vec<_> = std::fs::read_dir(&twin).unwrap().map(|e| e.unwrap().path()).collect();
    names.sort();
    for p in names {
        h32.update(p.file_name().unwrap().as_encoded_bytes());
        h32.update(&std::fs::read(p).unwrap());
    }
    h32.update(&std::fs::read(repo().join("tools/mitsuba_reference.py")).unwrap());
    let args: Vec<String> = ["--width", &w.to_string(), "--height", &h.to_string(), "--spp", &spp.to_string()]
        .iter()
        .map(|s| s.to_string())
        .chain(extra.iter().map(|s| s.to_string()))
        .collect();
    h32.update(args.join(" ").as_bytes());
    let out = base.join(format!("{scene}-{w}x{h}-{spp}-{:08x}", h32.finalize()));
    if !out.join("reference.json").exists() {
        run_ok(
            std::process::Command::new(python)
                .arg(repo().join("tools/mitsuba_reference.py"))
                .arg(&twin)
                .arg("--out")
                .arg(&out)
                .args(&args),
        );
    }
    (twin, out)
}

/// The worst of the six La/Ld errors after the one common gain (the geometric mean of the six
/// ratios) that best fits them: a light known up to the exposure (a photo whose curve or
/// colours were calibrated).
pub fn worst_after_gain(la: [Option<f64>; 3], ld: [Option<f64>; 3], tla: [f32; 3], tld: [f32; 3]) -> f64 {
    let r: Vec<f64> =
        la.iter().zip(tla).chain(ld.iter().zip(tld)).map(|(e, t)| e.expect("estimated") / t as f64).collect();
    let gain = (r.iter().map(|x| x.ln()).sum::<f64>() / 6.0).exp();
    r.iter().map(|x| (x / gain - 1.0).abs()).fold(0.0, f64::max)
}

/// The middle value of `v` (sorted in place; the upper of two middles).
pub fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

/// The `q` quantile of `v` (sorted in place; the lower of two neighbours).
pub fn quantile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[((v.len() - 1) as f64 * q) as usize]
}

/// A photo from sunsky's own camera view of `scene` (256 lights and 1024-texel maps in both
/// views; the light it was rendered with is the truth), and the capture it came from.
pub fn own_photo(core: &Arc<VulkanCore>, scene: &Scene, w: u32, h: u32) -> (Capture, sunsky_io::photo::Photo) {
    let (cap, _) = render_scene(core, scene.clone(), config(w, h, 1024, 1024), 256, 256);
    let photo = sunsky_io::photo::Photo { kind: "exr", ..sunsky_io::photo::Photo::linear(w, h, cap.radiance.clone()) };
    (cap, photo)
}

/// Box-averages a (w*f) x (h*f) image down by f.
pub fn box_downsample(v: &[[f32; 3]], w: u32, h: u32, f: u32) -> Vec<[f32; 3]> {
    let mut out = vec![[0.0f32; 3]; (w * h) as usize];
    for y in 0..h {
        for x in 0..w {
            let mut s = [0.0f64; 3];
            for dy in 0..f {
                for dx in 0..f {
                    let p = v[((y * f + dy) * w * f + x * f + dx) as usize];
                    (0..3).for_each(|k| s[k] += p[k] as f64);
                }
            }
            out[(y * w + x) as usize] = s.map(|t| (t / (f * f) as f64) as f32);
        }
    }
    out
}
