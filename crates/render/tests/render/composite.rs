//! One lighting model on both sides: the real-time loop's composite, rendered on the GPU
//! (`composite.frag` with `model.glsl`), equals the CPU composite (`insert::composite` with
//! `sunsky_model::model`) on the same inputs, pixel for pixel, object and shadow included,
//! under the uniform sky and a shaped one (Hosek-Wilkie: the hemisphere lights weighted by its
//! shape). With bounce light (the column terms per channel) it is `loop_bounce`'s test.

use sunsky_io::protocol::DayCycle;
use sunsky_model::sky::SkyModel;
use sunsky_render::insert::{composite, sphere_at_spot};
use sunsky_render::renderer::{CapturePath, CaptureSettings, LoopFrame, LoopRenderer, RenderConfig};
use sunsky_testkit::*;

#[test]
fn gpu_composite_equals_the_cpu_composite_on_the_same_inputs() {
    let core = core();
    let uniform = composite_on_both_sides(&core, SkyModel::Uniform);
    let shaped = composite_on_both_sides(&core, SkyModel::HosekWilkie { turbidity: 3.0 });
    // The shaped sky weighs the visibilities: another c, another composite.
    let moved = uniform.iter().zip(&shaped).filter(|(u, s)| (0..3).any(|k| (u[k] - s[k]).abs() > 1e-4)).count();
    assert!(moved > 1000, "the sky's shape changes {moved} pixels of the composite");
    assert_clean(&core);
}

/// The loop's composite of bricks (its object in the morning sun) under `sky`, GPU against
/// CPU; returns the CPU's.
fn composite_on_both_sides(core: &std::sync::Arc<sunsky_gpu::vk::VulkanCore>, sky: SkyModel) -> Vec<[f32; 3]> {
    let scene = sunsky_io::scene::Scene { sky, ..shipped("bricks") };
    let object = sphere_at_spot(&scene).unwrap();
    let config = RenderConfig { width: 160, height: 120, shadow_res: 512, ref_shadow_res: 512, ..Default::default() };
    let (n, slots) = (16, 1);
    let mut r = LoopRenderer::new(
        core.clone(),
        scene,
        config,
        object,
        n,
        CaptureSettings { slots, path: CapturePath::Auto },
        None,
    )
    .unwrap();
    // A morning sun: long shadows, and the object's shadow falls on the ground.
    let light = DayCycle::default().at(100);
    r.setup(&light, n, n).unwrap();
    // An estimate that is not the truth, so that object and shadow are shaded with other light
    // than the camera view's.
    let la = [light.light.la[0] * 0.9, light.light.la[1] * 1.1, light.light.la[2]];
    let ld = [light.light.ld[0] * 1.05, light.light.ld[1] * 0.95, light.light.ld[2] * 1.2];
    let mut frame = |estimate| {
        let f = LoopFrame { light, estimate, capture_slot: None, read_frame: true, bounce_half_pending: false };
        r.render_frame(&f).unwrap();
        r.wait_frames().unwrap();
        r.read_frame()
    };
    let without = frame(None);
    let gpu = frame(Some(sunsky_model::Light::new(la, ld)));
    let inputs = r.read_frame_inputs().unwrap();
    // No estimate yet: the frame is the camera view.
    assert_eq!(without, inputs.radiance);

    let mut after = r.read_insert().unwrap();
    after.sun_shadow_before = inputs.sun_shadow_before;
    after.sun_shadow_after = inputs.sun_shadow_after;
    let cpu = composite(&inputs.radiance, &after, None, &sunsky_model::Light::new(la, ld), light.sun_direction);

    // The same f32 operations in the same order: bit for bit on lavapipe.
    assert_same_composite(core, &gpu, &cpu, &format!("composite under the {sky} sky"));

    // The comparison means something: the object is there and its shadow darkens the scene.
    let object = (0..cpu.len()).filter(|&i| after.is_object[i]).count();
    let shadowed = (0..cpu.len())
        .filter(|&i| !after.is_object[i] && (0..3).any(|k| cpu[i][k] < 0.9 * inputs.radiance[i][k]))
        .count();
    assert!(object > 100 && shadowed > 100, "object {object} px, shadowed {shadowed} px");
    cpu
}

/// Zero-copy capture (issue 19): a frame due for capture renders its camera view and `s` into
/// the capture slot's linear, host-visible images. They hold what the copy path copies, bit for
/// bit, and the composite, sampling the slot's camera view, is the frame a copying loop
/// composites; the frame's inputs read back are the slot's.
#[test]
fn zero_copy_capture_holds_what_the_copy_path_copies() {
    let core = core();
    let scene = shipped("bricks");
    let object = sphere_at_spot(&scene).unwrap();
    // 640 wide: lavapipe lays linear rows out packed at this width (the zero-copy condition).
    let config = RenderConfig { width: 640, height: 48, shadow_res: 512, ref_shadow_res: 512, ..Default::default() };
    let (n, slots) = (16, 2);
    let light = DayCycle::default().at(100);
    let estimate =
        Some(sunsky_model::Light::new([light.light.la[0] * 0.9, light.light.la[1], light.light.la[2]], light.light.ld));
    let run = |path| {
        let capture = CaptureSettings { slots, path };
        let mut r = LoopRenderer::new(core.clone(), scene.clone(), config.clone(), object.clone(), n, capture, None)
            .unwrap_or_else(|e| panic!("{path:?}: {e}"));
        r.setup(&light, n, n).unwrap();
        // A frame without capture first, under another sun: the views' own targets then hold
        // another camera view and s than the slot, so sampling or reading the wrong one shows.
        let other = DayCycle::default().at(140);
        let first =
            LoopFrame { light: other, estimate, capture_slot: None, read_frame: false, bounce_half_pending: false };
        r.render_frame(&first).unwrap();
        let mut f = LoopFrame { light, ..first };
        f.capture_slot = Some(1);
        f.read_frame = true;
        r.render_frame(&f).unwrap();
        r.wait_frames().unwrap();
        let m = r.capture_memory(1).unwrap();
        // SAFETY: the frame that filled slot 1 completed, and no frame is in flight.
        let (radiance, s) = unsafe {
            (
                std::slice::from_raw_parts(m.radiance as *const [f32; 4], m.pixels).to_vec(),
                std::slice::from_raw_parts(m.sun_shadow as *const f32, m.pixels).to_vec(),
            )
        };
        let frame = r.read_frame();
        let inputs = r.read_frame_inputs().unwrap();
        (r.capture_path().clone(), radiance, s, frame, inputs.radiance)
    };
    let (zero, copy) = (run(CapturePath::ZeroCopy), run(CapturePath::Copy));
    assert_eq!(zero.0.path, "zero-copy", "{}", zero.0.reason);
    assert_eq!(copy.0.path, "copy");
    assert!(copy.0.reason.contains("asked"), "{}", copy.0.reason);
    assert_eq!(run(CapturePath::Auto).0, zero.0, "auto takes zero-copy where the device can");
    // Where linear rows are not packed (lavapipe pads them to 64 bytes: 161 texels of s), auto
    // falls back to copying and says why; zero-copy asked for is an error that says why.
    let odd = RenderConfig { width: 161, ..config.clone() };
    let make = |path| {
        let capture = CaptureSettings { slots, path };
        LoopRenderer::new(core.clone(), scene.clone(), odd.clone(), object.clone(), n, capture, None)
    };
    let auto = make(CapturePath::Auto).unwrap();
    assert_eq!(auto.capture_path().path, "copy");
    assert!(auto.capture_path().reason.contains("not packed"), "{}", auto.capture_path().reason);
    drop(auto);
    let refused = make(CapturePath::ZeroCopy).err().expect("zero-copy at 161 texels a row").to_string();
    assert!(refused.contains("zero-copy") && refused.contains("not packed"), "{refused}");
    let bits = |v: &[[f32; 4]]| v.iter().flat_map(|t| t.map(f32::to_bits)).collect::<Vec<_>>();
    assert_eq!(bits(&zero.1), bits(&copy.1), "radiance: zero-copy against copied");
    let s_bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(s_bits(&zero.2), s_bits(&copy.2), "s: zero-copy against copied");
    let rgb_bits = |v: &[[f32; 3]]| v.iter().flat_map(|t| t.map(f32::to_bits)).collect::<Vec<_>>();
    assert_eq!(rgb_bits(&zero.3), rgb_bits(&copy.3), "the composited frame");
    let slot_rgb: Vec<[f32; 3]> = zero.1.iter().map(|t| [t[0], t[1], t[2]]).collect();
    assert_eq!(rgb_bits(&zero.4), rgb_bits(&slot_rgb), "the frame's camera view is the slot's");
    // What is compared is a capture: lit and shadowed pixels, light in the camera view.
    let (lit, shadowed) = (zero.2.iter().filter(|&&x| x > 0.99).count(), zero.2.iter().filter(|&&x| x < 0.01).count());
    assert!(lit > 1000 && shadowed > 100, "s: {lit} lit, {shadowed} shadowed");
    assert!(zero.1.iter().filter(|t| t[1] > 0.01).count() > 1000, "radiance");
    assert_clean(&core);
}
