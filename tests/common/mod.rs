//! Shared test helpers: a validated Vulkan core, scene construction, rendering, pixel lookup.
#![allow(dead_code)]

use std::path::PathBuf;
use std::sync::Arc;
use sunsky::capture::{Capture, CaptureMeta, Truth, FORMAT};
use sunsky::renderer::{FrameParams, FrameStats, RenderConfig, Renderer};
use sunsky::scene::{parse_scene_str, Scene};
use sunsky::vk::{CoreOptions, VulkanCore};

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

pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub fn scene(toml: &str) -> Scene {
    parse_scene_str(toml, "test.toml", &repo().join("scenes")).expect("test scene parses")
}

pub fn shipped(name: &str) -> Scene {
    sunsky::scene::load_scene(&repo().join("scenes").join(format!("{name}.toml"))).expect("shipped scene loads")
}

pub fn config(w: u32, h: u32, shadow_res: u32, ref_shadow_res: u32) -> RenderConfig {
    RenderConfig { width: w, height: h, shadow_res, ref_shadow_res, batch_layers: 32, ..Default::default() }
}

pub fn render(renderer: &mut Renderer, p: &FrameParams) -> (Capture, FrameStats) {
    let stats = renderer.render_frame(p, &mut |_, _| {}).expect("frame renders");
    (renderer.read_capture(p), stats)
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
    (x >= 0.0 && y >= 0.0 && x < w as f32 && y < h as f32).then(|| (x as u32, y as u32))
}

pub fn tempdir() -> tempfile::TempDir {
    tempfile::tempdir().expect("temp dir")
}

/// The `sunsky` binary, run in the repository root.
pub fn sunsky() -> std::process::Command {
    let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_sunsky"));
    c.current_dir(repo());
    c
}

/// Each `(args, needle)` must fail with a non-zero exit, an error naming `needle`, and no panic.
pub fn assert_clear_errors(cases: &[(Vec<&str>, &str)]) {
    for (args, needle) in cases {
        let out = sunsky().args(args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} should fail");
        assert!(err.contains(needle), "{args:?}: error should mention {needle}: {err}");
        assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    }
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
        truth: Some(Truth { la, ld }),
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
