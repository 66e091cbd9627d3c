//! Sky visibility: converges as N grows; the layered and per-layer shadow paths give identical
//! textures; in the layered path draws and submissions do not grow with N within a batch.

mod common;
use common::*;
use sunsky::passes::shadow::ShadowPath;
use sunsky::renderer::{FrameParams, Renderer};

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
    let fg: Vec<bool> = (0..reference.ambient.len()).map(|i| reference.is_foreground(i)).collect();
    let errors: Vec<(u32, f64)> =
        [16u32, 64, 256, 1024].iter().map(|&n| (n, mean_abs(&run(n).ambient, &reference.ambient, &fg))).collect();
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
    assert_eq!(layered.ambient, per_layer.ambient, "sky visibility differs between paths");
    assert_eq!(layered.shadow, per_layer.shadow);
    assert!(layered.ambient.iter().any(|&c| c > 0.5), "nothing rendered");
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
