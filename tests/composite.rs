//! One lighting model on both sides: the real-time loop's composite, rendered on the GPU
//! (`composite.frag` with `model.glsl`), equals the CPU composite (`insert::composite` with
//! `sunsky::model`) on the same inputs, pixel for pixel, object and shadow included.

mod common;
use common::*;
use sunsky::insert::{composite, sphere_at_spot};
use sunsky::protocol::DayCycle;
use sunsky::renderer::{LoopFrame, LoopRenderer, RenderConfig};

#[test]
fn gpu_composite_equals_the_cpu_composite_on_the_same_inputs() {
    let core = core();
    let scene = shipped("bricks");
    let object = sphere_at_spot(&scene).unwrap();
    let config = RenderConfig { width: 160, height: 120, shadow_res: 512, ref_shadow_res: 512, ..Default::default() };
    let (n, slots) = (16, 1);
    let mut r = LoopRenderer::new(core.clone(), scene, config, object, n, slots, None).unwrap();
    // A morning sun: long shadows, and the object's shadow falls on the ground.
    let light = DayCycle::default().at(100);
    r.setup(&light, n, n).unwrap();
    // An estimate that is not the truth, so that object and shadow are shaded with other light
    // than the camera view's.
    let la = [light.la[0] * 0.9, light.la[1] * 1.1, light.la[2]];
    let ld = [light.ld[0] * 1.05, light.ld[1] * 0.95, light.ld[2] * 1.2];
    let mut frame = |estimate| {
        let f = LoopFrame { light, estimate, capture_slot: None, read_frame: true, bounce_half_pending: false };
        r.render_frame(&f).unwrap();
        r.wait_frames().unwrap();
        r.read_frame()
    };
    let without = frame(None);
    let gpu = frame(Some((la, ld)));
    let inputs = r.read_frame_inputs().unwrap();
    // No estimate yet: the frame is the camera view.
    assert_eq!(without, inputs.radiance);

    let mut after = r.read_insert().unwrap();
    after.s_before = inputs.s_before;
    after.s_after = inputs.s_after;
    let cpu = composite(&inputs.radiance, &after, la, ld, light.sun_direction);

    // The same f32 operations in the same order: bit for bit on lavapipe.
    assert_same_composite(&core, &gpu, &cpu, "composite");

    // The comparison means something: the object is there and its shadow darkens the scene.
    let object = (0..cpu.len()).filter(|&i| after.is_object[i]).count();
    let shadowed = (0..cpu.len())
        .filter(|&i| !after.is_object[i] && (0..3).any(|k| cpu[i][k] < 0.9 * inputs.radiance[i][k]))
        .count();
    assert!(object > 100 && shadowed > 100, "object {object} px, shadowed {shadowed} px");
    drop(r);
    assert_clean(&core);
}
