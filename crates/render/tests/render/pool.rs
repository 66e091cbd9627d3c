//! The image pool: nothing is allocated per frame (500 frames), the pool refuses allocation once
//! frozen, N = 2048 at 512^2 renders within the budget, and bytes depend on the batch size only.

use sunsky_gpu::pool::ImageDesc;
use sunsky_render::renderer::{FrameParams, RenderConfig, Renderer};
use sunsky_testkit::*;

#[test]
fn five_hundred_frames_allocate_nothing_after_the_first() {
    let core = core();
    let scene = shipped("statue");
    let mut r =
        Renderer::new(core.clone(), scene.clone(), RenderConfig { batch_layers: 8, ..config(48, 36, 64, 64) }).unwrap();
    let mut p = FrameParams::from_scene(&scene, 4);
    p.lights = 20; // 3 batches of 8
    r.render_frame(&p, &mut |_, _| {}).unwrap();
    let after_first = (r.pool_stats(), core.allocator_totals());
    assert!(after_first.0.allocations > 10 && after_first.0.bytes > 0);
    for frame in 1..500u32 {
        // Vary what a frame may vary: sun, light count, capture on/off.
        let a = frame as f32 * 0.01;
        p.sun_direction = glam::Vec3::new(a.cos(), 0.8, a.sin());
        // 1 to 3 batches per view, camera view on and off, capture on and off.
        p.lights = 1 + frame % 24;
        p.ref_lights = 1 + (frame * 7) % 24;
        p.capture = frame % 2 == 0;
        p.camera_view = frame % 3 != 0;
        r.render_frame(&p, &mut |_, _| {}).unwrap();
        let now = (r.pool_stats(), core.allocator_totals());
        assert_eq!(now, after_first, "frame {frame}: pool or allocator changed");
    }
    assert!(r.pool().is_frozen());
    assert_clean(&core);
}

#[test]
fn frozen_pool_refuses_allocation() {
    let core = core();
    let mut pool = sunsky_gpu::pool::ImagePool::new(core.clone(), 1 << 30);
    pool.create_image("a", ImageDesc::target(4, 4, ash::vk::Format::R32_SFLOAT)).unwrap();
    pool.freeze();
    let e = pool.create_image("b", ImageDesc::target(4, 4, ash::vk::Format::R32_SFLOAT)).expect_err("frozen");
    assert!(e.to_string().contains("frozen"), "{e}");
    drop(pool);
    assert_eq!(core.allocator_totals().0, 0, "pool freed everything");
    assert_clean(&core);
}

#[test]
fn many_lights_render_within_budget_and_bytes_depend_on_batch_only() {
    let core = core();
    let scene = shipped("wall_holes");
    let budget = 160 << 20;
    let cfg = |batch| RenderConfig { batch_layers: batch, pool_budget: Some(budget), ..config(64, 48, 512, 512) };
    let mut r = Renderer::new(core.clone(), scene.clone(), cfg(32)).unwrap();
    let bytes = r.pool_stats().bytes;
    assert!(bytes <= budget);
    let mut p = FrameParams::from_scene(&scene, 2048);
    p.lights = 2048;
    let (cap, stats) = render(&mut r, &p);
    assert_eq!(stats.digital_batches, 64);
    assert_eq!(stats.ref_batches, 64);
    assert_eq!(stats.hemisphere_submissions, 64);
    assert_eq!(stats.hemisphere_layers, 2048);
    assert_eq!(r.pool_stats().bytes, bytes, "N = 2048 changed the pool");
    assert!(cap.sky_visibility.iter().all(|c| c.is_finite() && (0.0..=1.0 + 1e-4).contains(c)));
    assert!(cap.radiance.iter().flatten().all(|x| x.is_finite()));
    p.lights = 64;
    render(&mut r, &p);
    assert_eq!(r.pool_stats().bytes, bytes, "N = 64 changed the pool");
    drop(r);

    // Doubling the batch adds exactly one more batch's worth of 512^2 D32 layers.
    let r64 = Renderer::new(core.clone(), scene.clone(), cfg(64)).unwrap();
    let layer = 512u64 * 512 * 4;
    let grown = r64.pool_stats().bytes - bytes;
    assert!(grown >= 32 * layer && grown < 32 * layer + (1 << 20), "batch 32 -> 64 grew the pool by {grown} bytes");
    drop(r64);

    // A batch that does not fit the budget is refused with a clear error, not allocated.
    let e = Renderer::new(core.clone(), scene, cfg(256)).err().expect("over budget");
    assert!(e.to_string().contains("budget"), "{e}");
    assert_clean(&core);
}

#[test]
fn a_batch_of_one_layer_is_still_an_array() {
    let core = core();
    let scene = shipped("bricks");
    let mut r =
        Renderer::new(core.clone(), scene.clone(), RenderConfig { batch_layers: 1, ..config(32, 24, 64, 64) }).unwrap();
    let mut p = FrameParams::from_scene(&scene, 3);
    p.lights = 3;
    let (cap, stats) = render(&mut r, &p);
    assert_eq!((stats.digital_batches, stats.ref_batches), (3, 3));
    assert!(cap.sky_visibility.iter().any(|&c| c > 0.5));
    assert_clean(&core);
}

/// A configuration over the pool's budget is refused naming the flags that size what did not
/// fit (issue 15; docs/hardening.md).
#[test]
fn the_pool_budget_names_the_flags_that_size_what_did_not_fit() {
    let core = core();
    let scene = shipped("wall_holes");
    let over = |cfg: sunsky_render::renderer::RenderConfig| {
        sunsky_render::renderer::Renderer::new(core.clone(), scene.clone(), cfg).err().expect("over budget").to_string()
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

/// A transient pool (`sunsky_gpu::pool::TransientPool`): renderers made one after another with it take
/// the first one's resources instead of making their own (no allocation), render the same bits
/// as a renderer with a pool of its own (what a reused image held before is never read), and
/// everything is freed when the last handle goes; the validation layer sees nothing wrong
/// with images that come back in GENERAL layout and move from UNDEFINED again.
#[test]
fn renderers_share_a_transient_pool_without_a_new_allocation_or_a_changed_bit() {
    let core = core();
    let scene = shipped("wall_holes");
    let mut p = FrameParams::from_scene(&scene, 16);
    p.lights = 16;
    let render = |cfg: RenderConfig, p: &FrameParams| {
        let mut r = Renderer::new(core.clone(), scene.clone(), cfg).unwrap();
        r.render_frame(p, &mut |_, _| {}).unwrap();
        r.read_capture(p)
    };
    let own = render(config(64, 48, 256, 256), &p);
    let transients = sunsky_gpu::pool::TransientPool::new(core.clone());
    let shared = RenderConfig { transients: Some(transients.clone()), ..config(64, 48, 256, 256) };
    let first = render(shared.clone(), &p);
    let (reused_after_first, held) = transients.counts();
    assert_eq!(reused_after_first, 0, "the first renderer made everything");
    assert!(held > 10, "and gave it back ({held} resources)");
    // A second renderer under another sun: every resource comes from the first one.
    let before = core.allocations_made();
    let mut other = p.clone();
    other.sun_direction = glam::Vec3::new(-0.4, 0.7, 0.3).normalize();
    let moved = render(shared.clone(), &other);
    assert_eq!(core.allocations_made(), before, "no allocation for the second renderer");
    assert_eq!(transients.counts().0 as usize, held, "each of its resources was one of the first's");
    // Then the first sun again, in reused images that hold the other sun's frame: the same bits.
    let again = render(shared, &p);
    for (name, a, b) in [("first", &own, &first), ("again", &own, &again)] {
        assert_eq!(a.radiance, b.radiance, "{name}: radiance");
        assert_eq!(a.sky_visibility, b.sky_visibility, "{name}: c");
        assert_eq!(a.sun_shadow, b.sun_shadow, "{name}: s");
        assert_eq!(a.albedo, b.albedo, "{name}: albedo");
    }
    assert_ne!(moved.sun_shadow, own.sun_shadow, "the second renderer rendered its own sun");
    drop(transients);
    assert_eq!(core.allocator_totals().0, 0, "the last handle freed everything");
    assert_clean(&core);
}
