//! Sky visibility: converges as N grows; the layered and per-layer shadow paths give identical
//! textures; in the layered path draws and submissions do not grow with N within a batch.

use sunsky_gpu::passes::shadow::ShadowPath;
use sunsky_render::renderer::{FrameParams, RenderConfig, Renderer};
use sunsky_testkit::*;

fn mean_abs(a: &[f32], b: &[f32], fg: &[bool]) -> f64 {
    let (mut s, mut n) = (0.0f64, 0usize);
    for i in 0..a.len() {
        if fg[i] {
            s += (a[i] - b[i]).abs() as f64;
            n += 1;
        }
    }
    s / n as f64
}

#[test]
fn sky_visibility_converges_as_lights_grow() {
    let core = core();
    let scene = shipped("wall_holes");
    let mut r = Renderer::new(core.clone(), scene.clone(), config(96, 72, 512, 256)).unwrap();
    let mut p = FrameParams::from_scene(&scene, 16);
    p.camera_view = false;
    let mut run = |n: u32| {
        p.lights = n;
        render(&mut r, &p).0
    };
    let reference = run(2048);
    let fg: Vec<bool> = (0..reference.sky_visibility.len()).map(|i| reference.is_foreground(i)).collect();
    let errors: Vec<(u32, f64)> = [16u32, 64, 256, 1024]
        .iter()
        .map(|&n| (n, mean_abs(&run(n).sky_visibility, &reference.sky_visibility, &fg)))
        .collect();
    eprintln!("mean |c_N - c_2048| over foreground: {errors:?}");
    for w in errors.windows(2) {
        assert!(
            w[1].1 < w[0].1,
            "error did not fall from N={} ({:.5}) to N={} ({:.5})",
            w[0].0,
            w[0].1,
            w[1].0,
            w[1].1
        );
    }
    assert!(errors[0].1 > 4.0 * errors[3].1, "16 -> 1024 lights should cut the error well over 4x: {errors:?}");
    assert!(errors[3].1 < 0.005, "N=1024 within 0.5% of N=2048 on average: {errors:?}");
    assert_clean(&core);
}

#[test]
fn layered_and_per_layer_paths_agree_and_layered_draws_do_not_grow_with_n() {
    let core = core();
    let scene = shipped("bricks");
    let meshes = scene.meshes.len() as u64;
    let mut r = Renderer::new(core.clone(), scene.clone(), config(80, 60, 256, 256)).unwrap();
    let batch = r.config().batch_layers;
    let mut p = FrameParams::from_scene(&scene, 8);
    p.camera_view = false;

    // Identical textures from both paths, over two batches (N = 48 with 32 layers).
    p.lights = 48;
    p.path = ShadowPath::Layered;
    let (layered, ls) = render(&mut r, &p);
    p.path = ShadowPath::PerLayer;
    let (per_layer, ps) = render(&mut r, &p);
    assert_eq!(layered.sky_visibility, per_layer.sky_visibility, "sky visibility differs between paths");
    assert_eq!(layered.sun_shadow, per_layer.sun_shadow);
    assert!(layered.sky_visibility.iter().any(|&c| c > 0.5), "nothing rendered");
    assert_eq!(ls.hemisphere_layers, 48);
    assert_eq!(ps.hemisphere_layers, 48);
    assert_eq!(ls.hemisphere_draws, 2 * meshes, "layered: one draw per mesh per batch");
    assert_eq!(ps.hemisphere_draws, 48 * meshes, "per-layer: one draw per mesh per layer");
    assert_eq!(ps.hemisphere_passes, 48);
    assert_eq!(ls.hemisphere_passes, 2);

    // Within one batch, the layered path's draws and submissions do not depend on N.
    p.path = ShadowPath::Layered;
    let mut seen = vec![];
    for n in [1, 4, 16, batch] {
        p.lights = n;
        let (_, s) = render(&mut r, &p);
        seen.push((n, s.hemisphere_draws, s.hemisphere_submissions, s.submissions));
    }
    eprintln!("(N, draws, hemisphere submissions, frame submissions): {seen:?}");
    for s in &seen {
        assert_eq!((s.1, s.2, s.3), (meshes, 1, seen[0].3), "N = {} changed the counts", s.0);
    }
    // Past one batch, the count grows by batches, not by lights.
    p.lights = batch * 3;
    let (_, s) = render(&mut r, &p);
    assert_eq!((s.hemisphere_draws, s.hemisphere_submissions), (3 * meshes, 3));
    assert_clean(&core);
}

/// Under a shaped sky the digital view's three channel shapes come from one frame
/// (`ShapeChannel::GreenRedBlue`: each shadow fetch weighted by red's, green's and blue's shape
/// at once). They equal three frames each rendered under one channel's shape, for two suns in
/// a row (a target not cleared, or the records not rewritten, shows in the second), and a
/// renderer made without `RenderConfig::three_channel_sky` refuses the frame by name.
#[test]
fn one_frame_gives_each_channels_sky_visibility_as_its_own_frame_does() {
    use sunsky_model::sky::{ShapeChannel, SkyModel};
    let core = core();
    let scene = sunsky_io::scene::Scene { sky: SkyModel::HosekWilkie { turbidity: 3.0 }, ..shipped("wall_holes") };
    let cfg = RenderConfig { three_channel_sky: true, ..config(96, 72, 512, 256) };
    let mut r = Renderer::new(core.clone(), scene.clone(), cfg).unwrap();
    let mut p = FrameParams::from_scene(&scene, 16);
    p.camera_view = false;
    // More lights than a batch holds: the batches' sums add across submissions too.
    p.lights = 2 * r.config().batch_layers + 5;
    let suns = [scene.sun_direction, sunsky_model::sun::sun_direction_from_angles(15.0, 250.0)];
    // Each sun's c under red's, green's and blue's shape, one frame each.
    let alone: Vec<Vec<Vec<f32>>> = suns
        .iter()
        .map(|&sun| {
            (0..3u8)
                .map(|k| {
                    let q = FrameParams { sun_direction: sun, sky_channel: ShapeChannel::Rgb(k), ..p.clone() };
                    render(&mut r, &q).0.sky_visibility
                })
                .collect()
        })
        .collect();
    for (sun, alone) in suns.iter().zip(&alone) {
        let q = FrameParams { sun_direction: *sun, sky_channel: ShapeChannel::GreenRedBlue, ..p.clone() };
        let together = render(&mut r, &q).0;
        let [red, blue] = r.read_sky_red_blue().expect("the renderer was made with three_channel_sky");
        let fg: Vec<bool> = (0..together.sky_visibility.len()).map(|i| together.is_foreground(i)).collect();
        for (name, one, three) in
            [("red", &alone[0], &red), ("green", &alone[1], &together.sky_visibility), ("blue", &alone[2], &blue)]
        {
            let worst = one.iter().zip(three.iter()).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
            eprintln!("sun {sun}: {name}: worst |c alone - c in one frame| {worst:e}");
            assert!(worst <= 1e-6, "{name}: the one-frame c differs from its own frame's by {worst}");
        }
        // The shapes differ (else the test shows nothing): red's, green's and blue's c.
        let d = |a: &[f32], b: &[f32]| mean_abs(a, b, &fg);
        let (rg, bg, rb) = (d(&red, &together.sky_visibility), d(&blue, &together.sky_visibility), d(&red, &blue));
        assert!(rg > 1e-3 && bg > 1e-3 && rb > 1e-3, "red-green {rg}, blue-green {bg}, red-blue {rb}");
    }
    // The two suns' shapes differ too (else the second frame shows nothing new).
    let fg: Vec<bool> = (0..alone[0][0].len()).map(|i| alone[0][1][i] > 0.0).collect();
    assert!(mean_abs(&alone[0][0], &alone[1][0], &fg) > 1e-3, "the suns' red shapes differ");
    assert_clean(&core);

    // Without three_channel_sky (the default): no such targets, and the frame is refused.
    let mut u = Renderer::new(core.clone(), scene.clone(), config(32, 24, 256, 256)).unwrap();
    let mut q = FrameParams::from_scene(&scene, 4);
    q.camera_view = false;
    q.sky_channel = ShapeChannel::GreenRedBlue;
    let err = u.render_frame(&q, &mut |_, _| {}).expect_err("a renderer without the targets").to_string();
    assert!(err.contains("three_channel_sky"), "{err}");
    assert!(u.read_sky_red_blue().is_none());
    assert_clean(&core);
}

/// The sky passes read their lights through a uniform window of `LIGHT_WINDOW` records
/// (`sunsky_gpu::passes::fullscreen`): a batch larger than a window is drawn window by window.
/// Its c, uniform and under a shaped sky's three channels, is the c of the same lights in
/// batches of 32 (the sums only grouped otherwise), with the light count past one window.
#[test]
fn a_batch_larger_than_the_light_window_gives_the_c_of_small_batches() {
    use sunsky_gpu::passes::fullscreen::LIGHT_WINDOW;
    use sunsky_model::sky::{ShapeChannel, SkyModel};
    let core = core();
    let scene = sunsky_io::scene::Scene { sky: SkyModel::HosekWilkie { turbidity: 3.0 }, ..shipped("wall_holes") };
    let n = LIGHT_WINDOW + 76;
    let run = |batch_layers: u32| {
        let cfg = RenderConfig { three_channel_sky: true, batch_layers, ..config(48, 36, 64, 64) };
        let mut r = Renderer::new(core.clone(), scene.clone(), cfg).unwrap();
        let mut p = FrameParams::from_scene(&scene, n);
        p.camera_view = false;
        p.sky_channel = ShapeChannel::GreenRedBlue;
        let c = render(&mut r, &p).0;
        let [red, blue] = r.read_sky_red_blue().expect("three_channel_sky");
        (c, red, blue)
    };
    let (small, red_s, blue_s) = run(32);
    let (large, red_l, blue_l) = run(n);
    assert!(small.sky_visibility.iter().any(|&c| c > 0.3), "nothing rendered");
    for (name, a, b) in [
        ("c (green)", &small.sky_visibility, &large.sky_visibility),
        ("red", &red_s, &red_l),
        ("blue", &blue_s, &blue_l),
    ] {
        let worst = a.iter().zip(b.iter()).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max);
        eprintln!("{name}: worst |c in batches of 32 - c in one batch of {n}| {worst:e}");
        assert!(worst <= 2e-6, "{name}: one batch of {n} lights differs from batches of 32 by {worst}");
    }
    assert_clean(&core);
}
