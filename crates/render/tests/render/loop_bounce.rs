//! The real-time loop with bounce light (issue 17): the camera view gains the cache's bounce
//! light, the GPU composite with bounce light (the column terms per channel) equals the CPU's
//! (`insert::composite` with the terms) on the same inputs, under a shaped sky, and as the sun moves the cache is refreshed over frames (steps recorded
//! into the frames, never a wait) while the estimate, fitted with the bounce columns of the
//! frame it came from, keeps recovering the true light.

use sunsky_io::protocol::DayCycle;
use sunsky_model::model;
use sunsky_model::model::TermImage;
use sunsky_render::frame_loop::{FrameLoop, LoopSettings};
use sunsky_render::insert::{composite, sphere_at_spot};
use sunsky_render::renderer::{
    BounceConfig, CapturePath, CaptureSettings, LoopBounceSettings, LoopFrame, LoopRenderer, RenderConfig,
};
use sunsky_testkit::*;

fn light_bounce() -> LoopBounceSettings {
    LoopBounceSettings {
        config: BounceConfig { directions: 16, res: 32, bounces: 2, ..Default::default() },
        refresh_deg: 2.0,
        chunk_layers: 4,
        steps_per_frame: 1,
    }
}

#[test]
fn loop_bounce_light_reaches_the_camera_view_and_the_composite_as_on_the_cpu() {
    let core = core();
    // A shaped sky too: the hemisphere lights and the bounce maps' sky weighted by its shape.
    let scene = sunsky_io::scene::Scene {
        sky: sunsky_model::sky::SkyModel::HosekWilkie { turbidity: 3.0 },
        ..shipped("bricks")
    };
    let object = sphere_at_spot(&scene).unwrap();
    let config = RenderConfig { width: 160, height: 120, shadow_res: 512, ref_shadow_res: 512, ..Default::default() };
    let (n, slots) = (16, 1);
    let light = DayCycle::default().at(100);
    let frame_of = |bounce: Option<LoopBounceSettings>, estimate| {
        let mut r = LoopRenderer::new(
            core.clone(),
            scene.clone(),
            config.clone(),
            object.clone(),
            n,
            CaptureSettings { slots, path: CapturePath::Auto },
            bounce,
        )
        .unwrap();
        r.setup(&light, n, n).unwrap();
        let f = LoopFrame { light, estimate, capture_slot: None, read_frame: true, bounce_half_pending: false };
        r.render_frame(&f).unwrap();
        r.wait_frames().unwrap();
        let frame = r.read_frame();
        let inputs = r.read_frame_inputs().unwrap();
        let cache = r.read_bounce().unwrap();
        let after = r.read_insert().unwrap();
        (frame, inputs, cache, after)
    };
    let (_, direct, none, _) = frame_of(None, None);
    assert!(none.is_none());
    let la = [light.light.la[0] * 0.9, light.light.la[1] * 1.1, light.light.la[2]];
    let ld = [light.light.ld[0] * 1.05, light.light.ld[1] * 0.95, light.light.ld[2] * 1.2];
    let (gpu, inputs, cache, mut after) = frame_of(Some(light_bounce()), Some(sunsky_model::Light::new(la, ld)));
    let (scene_b, after_b, sun) = cache.expect("a loop with bounce light has a cache");
    // Baked at setup for this frame's sun: no refresh was due.
    assert!((sun - light.sun_direction.normalize()).length() < 1e-6);

    // The camera view: direct light plus rho/pi (La b_sky + Ld b_sun) of the cache, pixel by pixel.
    let capture_albedo = {
        let mut r = sunsky_render::renderer::Renderer::new(core.clone(), scene.clone(), config.clone()).unwrap();
        let mut p = sunsky_render::renderer::FrameParams::from_scene(&scene, n);
        p.sun_direction = light.sun_direction;
        p.camera_view = false;
        r.render_frame(&p, &mut |_, _| {}).unwrap();
        r.read_capture(&p).albedo
    };
    let (mut worst, mut gained) = (0.0f32, 0usize);
    for i in 0..direct.radiance.len() {
        for k in 0..3 {
            let b = &scene_b[i];
            let added =
                capture_albedo[i][k] * model::INV_PI * (light.light.la[k] * b.sky[k] + light.light.ld[k] * b.sun[k]);
            let want = direct.radiance[i][k] + added;
            worst = worst.max((inputs.radiance[i][k] - want).abs() / want.abs().max(1e-3));
            if k == 1 && added > 0.05 * direct.radiance[i][k] {
                gained += 1;
            }
        }
    }
    eprintln!("camera view: bounce light worth > 5 % at {gained} px; worst relative misfit {worst:.2e}");
    assert!(worst < 1e-5, "camera view != direct + cached bounce light ({worst:.2e})");
    assert!(gained > 500, "bounce light is visible in the camera view ({gained} px)");

    // The composite: the GPU's equals composite_bounce on the CPU with the same inputs.
    after.sun_shadow_before = inputs.sun_shadow_before.clone();
    after.sun_shadow_after = inputs.sun_shadow_after.clone();
    let (bb, ba) = (TermImage::of(&scene_b), TermImage::of(&after_b));
    let cpu =
        composite(&inputs.radiance, &after, Some((&bb, &ba)), &sunsky_model::Light::new(la, ld), light.sun_direction);
    assert_same_composite(&core, &gpu, &cpu, "composite with bounce light");
    // The object changes the bounce light around it (it blocks some, reflects some) and gets
    // bounce light itself.
    let changed =
        (0..bb.sky.len()).filter(|&i| !after.is_object[i] && (ba.sky[i][1] - bb.sky[i][1]).abs() > 1e-3).count();
    let lit_object = (0..ba.sky.len()).filter(|&i| after.is_object[i] && ba.sky[i][1] > 1e-3).count();
    assert!(changed > 50 && lit_object > 50, "changed {changed} px, object with bounce light {lit_object} px");
    assert_clean(&core);
}

#[test]
fn the_bounce_cache_refreshes_over_frames_without_a_wait_and_the_estimate_stays_exact() {
    let core = core();
    let scene = shipped("wall_holes");
    let spot = scene.object.unwrap();
    let object = sunsky_render::renderer::InsertObject {
        mesh: sunsky_render::insert::object_mesh(
            &sunsky_render::insert::ObjectKind::Sphere,
            spot.position,
            spot.radius,
        )
        .unwrap(),
        albedo: [0.8; 3],
    };
    let settings = LoopSettings {
        config: RenderConfig { width: 160, height: 120, shadow_res: 256, ref_shadow_res: 256, ..Default::default() },
        lights: 16,
        ref_lights: 16,
        // A fast day: the sun moves about 4 degrees a frame, so refreshes follow one another.
        cycle: DayCycle { frames: 48, ..Default::default() },
        history: 256,
        // Two steps a frame: a refresh takes some 10 frames, so several complete.
        bounce: Some(LoopBounceSettings { steps_per_frame: 2, ..light_bounce() }),
        ..Default::default()
    };
    let mut lp = FrameLoop::new(core.clone(), scene, object, settings).unwrap();
    let r = lp.run(40, 1, None, &mut |_| {}).unwrap();
    let b = r.bounce.expect("bounce counters");
    eprintln!("{b:?}; captures {} done, {} skipped", r.captures_done, r.captures_skipped);
    assert!(b.refreshes >= 2, "the moving sun refreshed the cache: {b:?}");
    // Two steps a frame: a refresh takes at least half as many frames as it has steps (each
    // frame's share is bounded, whatever the number of hemisphere lights).
    assert!(b.steps <= 2 * 40 && b.last_refresh_frames >= 8, "{b:?}");
    assert_eq!(r.render_thread_waits, 0, "the render thread never waits on a capture");
    assert_eq!(r.pool_allocations_after_warmup, 0);
    assert!(r.estimates_done >= 10, "{r:#?}");
    // Each estimate took the bounce columns of its own frame (the camera view holds the same
    // cached bounce light): it recovers the frame's true light. Without the columns the fit
    // would be biased by the bounce light (the first test measures how much there is).
    let (mut worst_la, mut worst_ld) = (0.0f64, 0.0f64);
    for e in lp.history() {
        let truth = lp.light_of(e.frame);
        for k in 0..3 {
            worst_la = worst_la.max((e.light.la[k] - truth.light.la[k] as f64).abs() / truth.light.la[k] as f64);
            worst_ld = worst_ld.max((e.light.ld[k] - truth.light.ld[k] as f64).abs() / truth.light.ld[k] as f64);
        }
    }
    eprintln!("loop with bounce light, worst relative error: La {worst_la:.2e}, Ld {worst_ld:.2e}");
    assert!(worst_la < 1e-4 && worst_ld < 1e-4, "La {worst_la:.2e}, Ld {worst_ld:.2e}");
    drop(lp);
    assert_clean(&core);
}
