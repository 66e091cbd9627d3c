//! The real-time loop: estimates follow the day cycle with no capture lost, a slow estimator
//! makes the loop skip captures (counted) instead of waiting, the per-frame GPU work does not
//! depend on the number of hemisphere lights, nothing is allocated after warm-up, and the
//! packed-capture estimator agrees with the slice estimator.

use std::sync::Arc;
use std::time::Duration;
use sunsky_gpu::vk::VulkanCore;
use sunsky_io::protocol::DayCycle;
use sunsky_model::estimator::{
    estimate, estimate_packed, pack_surface, EstimateInput, EstimateOptions, Method, PackedInput,
};
use sunsky_model::model;
use sunsky_render::frame_loop::{CapturePolicy, FrameLoop, LoopSettings};
use sunsky_render::insert::{object_mesh, ObjectKind};
use sunsky_render::renderer::{CapturePath, InsertObject, RenderConfig};
use sunsky_testkit::*;

fn object(scene: &sunsky_io::scene::Scene) -> InsertObject {
    let spot = scene.object.expect("shipped scenes have an [object] spot");
    InsertObject { mesh: object_mesh(&ObjectKind::Sphere, spot.position, spot.radius).unwrap(), albedo: [0.8; 3] }
}

/// A small, fast loop: 160x120, `lights` hemisphere lights for both views.
fn small_loop(core: &Arc<VulkanCore>, lights: u32, f: impl FnOnce(&mut LoopSettings)) -> FrameLoop {
    let scene = shipped("wall_holes");
    let mut s = LoopSettings {
        config: RenderConfig { width: 160, height: 120, shadow_res: 256, ref_shadow_res: 256, ..Default::default() },
        lights,
        ref_lights: lights,
        cycle: DayCycle { frames: 48, ..Default::default() },
        history: 256,
        ..Default::default()
    };
    f(&mut s);
    let obj = object(&scene);
    FrameLoop::new(core.clone(), scene, obj, s).expect("loop sets up")
}

#[test]
fn day_cycle_estimates_track_the_sun_colour_with_no_capture_lost() {
    let core = core();
    // Wait policy: every capture is taken, so the test sees the whole cycle.
    let mut lp = small_loop(&core, 16, |s| s.policy = CapturePolicy::Wait);
    let warm = lp.history().len();
    // The warm-up rendered frames 1..=4; frames 5..=48 finish the 48-frame day.
    let r = lp.run(44, 1, None, &mut |_| {}).unwrap();
    assert_eq!(r.captures_done + r.captures_skipped, 44);
    // No missed updates: each capture became an estimate or was superseded by a newer one.
    assert_eq!(r.captures_done, r.estimates_done + r.captures_superseded, "{r:#?}");
    assert_eq!(r.estimates_failed, 0, "the sun is up all day: every estimate is identifiable");
    let hist = lp.history();
    assert_eq!(hist.len() - warm, r.estimates_done as usize);
    assert!(hist.windows(2).all(|w| w[0].frame < w[1].frame), "estimates arrive in frame order");
    // Each estimate matches the light of its own frame (same model, same maps: near exact).
    let (mut worst_la, mut worst_ld) = (0.0f64, 0.0f64);
    for e in &hist {
        let truth = lp.light_of(e.frame);
        for k in 0..3 {
            let (la, ld) = (truth.light.la[k] as f64, truth.light.ld[k] as f64);
            worst_la = worst_la.max((e.light.la[k] - la).abs() / la);
            worst_ld = worst_ld.max((e.light.ld[k] - ld).abs() / ld);
        }
    }
    // Measured on lavapipe: La 1.1e-7, Ld 4.7e-6 (f32 rendering, f64 solve). A solver bias of
    // 0.01 % fails.
    eprintln!("day cycle, worst relative error: La {worst_la:.2e}, Ld {worst_ld:.2e}");
    assert!(worst_la < 5e-5 && worst_ld < 5e-5, "La {worst_la:.2e}, Ld {worst_ld:.2e}");
    // Sunrise red to sunset white: Ld's red falls relative to its blue over the cycle.
    let ratio = |e: &sunsky_render::frame_loop::EstimateRecord| e.light.ld[0] / e.light.ld[2];
    let (first, last) = (hist.first().unwrap(), hist.last().unwrap());
    assert!(ratio(first) > 5.0 && ratio(last) < 1.6, "red/blue {} -> {}", ratio(first), ratio(last));
    assert!(hist.windows(2).all(|w| ratio(&w[1]) <= ratio(&w[0]) * 1.02), "red/blue falls steadily");
    assert_eq!(r.pool_allocations_after_warmup, 0);
    drop(lp);
    assert_clean(&core);
}

#[test]
fn a_slow_estimator_makes_the_loop_skip_captures_never_wait() {
    let core = core();
    // An estimate takes 300 ms, 20-60x a frame here even on a loaded machine: the single slot
    // is busy for many frames whatever the load (the counts below must not depend on it).
    let slow = |s: &mut LoopSettings| {
        s.slots = 1;
        s.estimate_delay = Duration::from_millis(300);
    };
    let mut skip = small_loop(&core, 4, slow);
    let r = skip.run(30, 1, None, &mut |_| {}).unwrap();
    assert_eq!(r.render_thread_waits, 0);
    assert!(r.captures_skipped > 0, "one slot and a slow estimator must skip: {r:#?}");
    assert_eq!(r.captures_done + r.captures_skipped, 30);
    assert_eq!(r.captures_done, r.estimates_done + r.captures_superseded);
    drop(skip);
    // The counters can fail: the thesis's behaviour (wait for a slot) shows up as waits.
    let mut wait = small_loop(&core, 4, |s| {
        slow(s);
        s.policy = CapturePolicy::Wait;
    });
    let r = wait.run(5, 1, None, &mut |_| {}).unwrap();
    assert!(r.render_thread_waits > 0, "{r:#?}");
    assert_eq!(r.captures_skipped, 0);
    assert_eq!(r.captures_done, 5);
    drop(wait);
    assert_clean(&core);
}

#[test]
fn per_frame_work_does_not_grow_with_the_number_of_lights() {
    let core = core();
    let mut costs = Vec::new();
    for n in [1, 96] {
        let mut lp = small_loop(&core, n, |_| {});
        let r = lp.run(12, 1, None, &mut |_| {}).unwrap();
        assert_eq!(r.pool_allocations_after_warmup, 0, "N = {n}");
        assert_eq!(r.submissions, 12, "N = {n}: one submission per frame");
        // Zero-copy (lavapipe renders to linear images): captures copy nothing.
        assert_eq!(r.capture_path.path, "zero-copy", "N = {n}");
        assert!(r.captures_done > 0 && r.recorded.copy_regions == 0, "N = {n}: {r:#?}");
        // Barriers derived from the passes' uses (`passes::sync`), none of them full: before
        // the first sun map (last frame's map reads), s (the maps), s_ref (last frame's camera
        // view read it), the camera view (s_ref), the composite (the camera view, s before/after),
        // and the host's read at the end. Before, one full barrier after each group of passes
        // made six too, five of them full.
        assert_eq!((r.recorded.barriers, r.recorded.full_barriers), (6 * 12, 0), "N = {n}");
        costs.push(r.recorded);
    }
    // Copied: captures skipped when the slots are busy copy nothing; every other one copies
    // radiance and s (every row at this size), after a barrier of its own. The rest of a frame
    // is the same work (s writes the views' target, which its pass's set binds: the barrier
    // before s also orders last frame's read of s_ref, one barrier less a frame).
    let mut copied = small_loop(&core, 96, |s| s.capture_path = CapturePath::Copy);
    let r = copied.run(12, 1, None, &mut |_| {}).unwrap();
    assert_eq!(r.capture_path.path, "copy");
    assert!(r.captures_done > 0);
    assert_eq!(r.recorded.copy_regions, 2 * r.captures_done, "{r:#?}");
    assert_eq!((r.recorded.barriers, r.recorded.full_barriers), (5 * 12 + r.captures_done, 0));
    let same = |c: sunsky_gpu::vk::RecordCounts| sunsky_gpu::vk::RecordCounts {
        copy_regions: 0,
        copy_texels: 0,
        barriers: 0,
        ..c
    };
    assert_eq!(same(r.recorded), same(costs[1]));
    drop(copied);
    // The bench's baseline: a full barrier wherever a pass needs one. A full barrier orders
    // everything before it, so fewer are needed: before s, the camera view and the composite
    // (the composite's also orders last frame's map reads before this frame's maps), then the
    // host's read.
    let mut full = small_loop(&core, 96, |s| s.full_barriers = true);
    let r = full.run(12, 1, None, &mut |_| {}).unwrap();
    assert_eq!((r.recorded.barriers, r.recorded.full_barriers), (4 * 12, 3 * 12));
    drop(full);
    // Counted by the core as the commands were recorded, not by the loop.
    assert_eq!(costs[0], costs[1], "the hemisphere maps and c are cached: a frame records the same work for any N");
    let c = costs[0];
    assert_eq!(
        c.passes,
        8 * 12,
        "per frame: three sun maps, s, s_ref, the insertion's s, the camera view, the composite"
    );
    assert_eq!(c.layers, c.passes, "every pass one layer: no hemisphere array is rendered per frame");
    assert_clean(&core);
}

#[test]
fn capture_off_estimates_nothing_and_frames_can_be_written() {
    let core = core();
    let mut lp = small_loop(&core, 4, |_| {});
    let r = lp.run(6, 0, None, &mut |_| {}).unwrap();
    assert_eq!((r.captures_done, r.captures_skipped, r.estimates_done), (0, 0, 0));
    let dir = tempfile::tempdir().unwrap();
    let r = lp.run(6, 3, Some((dir.path(), 2)), &mut |_| {}).unwrap();
    assert_eq!(r.frames_written, 3);
    let pngs = std::fs::read_dir(dir.path()).unwrap().count();
    assert_eq!(pngs, 3);
    let img = image::open(std::fs::read_dir(dir.path()).unwrap().next().unwrap().unwrap().path()).unwrap();
    assert_eq!((img.width(), img.height()), (160, 120));
    drop(lp);
    assert_clean(&core);
}

/// A synthetic capture with a known light; `estimate_packed` on its packed form must agree with
/// `estimate` on the slices (the loop and the offline path are one model).
#[test]
fn packed_estimate_matches_the_slice_estimate() {
    let (w, h) = (64u32, 48u32);
    let n = (w * h) as usize;
    let sun = glam::Vec3::new(0.3, 0.8, 0.2).normalize();
    let (la, ld) = ([0.5f32, 0.7, 1.0], [0.9f32, 0.6, 0.3]);
    let mut albedo = vec![[0f32; 3]; n];
    let mut normal = vec![[0f32; 3]; n];
    let mut shadow = vec![0f32; n];
    let mut ambient = vec![0f32; n];
    let mut radiance = vec![[0f32; 3]; n];
    for i in 0..n {
        if i % 17 == 0 {
            continue; // background: normal (0, 0, 0)
        }
        let t = i as f32 / n as f32;
        let nrm = glam::Vec3::new((t * 9.0).sin() * 0.5, 1.0, (t * 5.0).cos() * 0.5).normalize();
        albedo[i] = [0.2 + 0.6 * t, 0.5, 0.8 - 0.5 * t];
        normal[i] = nrm.into();
        shadow[i] = if i % 3 == 0 { 0.0 } else { 1.0 };
        ambient[i] = 0.3 + 0.7 * ((i * 7) % 11) as f32 / 10.0;
        let sun_term = model::sun_term(shadow[i], model::cos_incidence(normal[i], sun.into()), true);
        let exact = model::radiance_direct(albedo[i], &sunsky_model::Light::new(la, ld), ambient[i], sun_term);
        radiance[i] = exact.map(|x| x * (1.0 + 0.01 * ((i % 5) as f32 - 2.0)));
    }
    let inp = EstimateInput {
        width: w,
        height: h,
        albedo: &albedo,
        normal: &normal,
        sun_shadow: &shadow,
        sky_visibility: &ambient,
        radiance: &radiance,
        depth: None,
        terms: None,
        sun_direction: sun.into(),
        up: [0.0, 1.0, 0.0],
    };
    let surface = pack_surface(&inp);
    let rad4: Vec<[f32; 4]> = radiance.iter().map(|r| [r[0], r[1], r[2], 1.0]).collect();
    let packed = PackedInput {
        surface: &surface,
        radiance: &rad4,
        sun_shadow: &shadow,
        sun_direction: sun.into(),
        sun_up: true,
        width: 0,
        row_step: 1,
        terms: None,
    };
    for method in [Method::Plain, Method::Robust] {
        let opt = EstimateOptions { method, threads: 1, ..Default::default() };
        let (a, b) = (estimate(&inp, &opt).unwrap(), estimate_packed(&packed, &opt));
        assert_eq!(a.pixels, b.pixels, "{method:?}");
        for k in 0..3 {
            let (ca, cb) = (&a.channels[k], &b.channels[k]);
            let close =
                |x: Option<f64>, y: Option<f64>| (x.unwrap() - y.unwrap()).abs() <= 1e-5 * x.unwrap().abs().max(1e-3);
            assert!(close(ca.la, cb.la) && close(ca.ld, cb.ld), "{method:?} channel {k}: {ca:?} vs {cb:?}");
            assert!(close(ca.residual_rms, cb.residual_rms), "{method:?} channel {k} residual");
            assert!((ca.la.unwrap() - la[k] as f64).abs() < 0.02 * la[k] as f64, "{method:?}: La near the truth");
        }
    }
    // Garbage in a texel makes it unusable, not the estimate wrong.
    let mut bad = rad4.clone();
    bad[1][0] = f32::NAN;
    bad[2][1] = f32::INFINITY;
    let p2 = PackedInput { radiance: &bad, ..packed };
    let opt = EstimateOptions { method: Method::Plain, threads: 1, ..Default::default() };
    let e = estimate_packed(&p2, &opt);
    assert_eq!(e.pixels, estimate_packed(&packed, &opt).pixels - 2);
    assert!(e.la().iter().all(|x| x.is_some_and(f64::is_finite)));

    // Every third row (the loop's `estimate_pixels`) is the estimate of those rows alone, for
    // both solvers; the last row may be short.
    let (w, step) = (w as usize, 3usize);
    let short = n - 5;
    let kept: Vec<usize> = (0..short).filter(|i| (i / w) % step == 0).collect();
    let surf3: Vec<[f32; 8]> = kept.iter().map(|&i| surface[i]).collect();
    let rad3: Vec<[f32; 4]> = kept.iter().map(|&i| rad4[i]).collect();
    let sh3: Vec<f32> = kept.iter().map(|&i| shadow[i]).collect();
    let rows_only = PackedInput { surface: &surf3, radiance: &rad3, sun_shadow: &sh3, ..packed };
    let subsampled = PackedInput {
        surface: &surface[..short],
        radiance: &rad4[..short],
        sun_shadow: &shadow[..short],
        width: w,
        row_step: step,
        ..packed
    };
    for method in [Method::Plain, Method::Robust] {
        let opt = EstimateOptions { method, threads: 1, ..Default::default() };
        let (a, b) = (estimate_packed(&rows_only, &opt), estimate_packed(&subsampled, &opt));
        assert_eq!(a.pixels, b.pixels, "{method:?}");
        assert!(b.pixels < estimate_packed(&packed, &opt).pixels / 2, "{method:?}: rows skipped");
        for k in 0..3 {
            assert_eq!(a.channels[k].la, b.channels[k].la, "{method:?} channel {k}");
            assert_eq!(a.channels[k].ld, b.channels[k].ld, "{method:?} channel {k}");
        }
    }
}

/// On the GPU: a loop whose captures copy and whose estimate reads every third row gives the
/// estimate of the zero-copy loop that reads every row, within 2 % (measured: 0.05-0.55 %),
/// with a larger stderr (fewer pixels). Rows no copy writes hold NaN: were the rows read not
/// the rows copied, the estimate would be degenerate (checked by copying rows 1, 4, ...
/// instead).
#[test]
fn loop_reading_every_third_row_matches_every_row() {
    let core = core();
    let run = |estimate_pixels: usize| {
        // The camera view with more lights than the model: residuals, so a stderr to compare.
        let mut lp = small_loop(&core, 16, |s| {
            s.policy = CapturePolicy::Wait;
            s.ref_lights = 64;
            s.estimate_pixels = estimate_pixels;
            s.capture_path = if estimate_pixels == 0 { CapturePath::ZeroCopy } else { CapturePath::Copy };
        });
        let path = if estimate_pixels == 0 { "zero-copy" } else { "copy" };
        assert_eq!(lp.renderer().capture_path().path, path);
        lp.run(12, 1, None, &mut |_| {}).unwrap();
        lp.latest().expect("an estimate")
    };
    let (all, third) = (run(0), run(160 * 120 / 3));
    assert_eq!(all.frame, third.frame);
    for k in 0..3 {
        for (a, b) in [(all.light.la[k], third.light.la[k]), (all.light.ld[k], third.light.ld[k])] {
            assert!((a - b).abs() <= 0.02 * a.abs(), "channel {k}: every row {all:?}, every third {third:?}");
        }
        assert!(third.la_stderr[k] > all.la_stderr[k], "channel {k}: fewer pixels, larger stderr");
    }
    assert_clean(&core);
}

/// The loop's estimate reads every k-th row so that it reads about `estimate_pixels` pixels.
#[test]
fn loop_estimate_reads_about_estimate_pixels() {
    let at = |w: u32, h: u32, p: usize| {
        let s = LoopSettings {
            config: sunsky_render::renderer::RenderConfig { width: w, height: h, ..Default::default() },
            estimate_pixels: p,
            ..Default::default()
        };
        s.row_step()
    };
    assert_eq!(at(640, 480, 65536), 4);
    assert_eq!(at(160, 120, 65536), 1);
    assert_eq!(at(640, 480, 0), 1);
    assert_eq!(at(640, 480, 1), 480, "one row at the least");
}

/// The temporal filter on the real loop: over a day cycle with the thesis's 9 lights (whose
/// estimates jitter as the sun moves over the coarse sky visibility), the filtered Ld jitters at
/// most half as much and stays as close to the truth.
#[test]
fn temporal_filter_halves_day_cycle_jitter() {
    use sunsky_model::temporal::{jitter, FilterSettings, Measurement, TemporalFilter};
    let core = core();
    let mut lp = small_loop(&core, 9, |s| {
        s.policy = CapturePolicy::Wait;
        s.cycle = DayCycle { frames: 120, ..Default::default() };
        s.ref_lights = 256; // the camera view at reference fidelity: N = 9 meets real error
        s.config.width = 96;
        s.config.height = 72;
    });
    // One frame at a time (each run drains): every capture is estimated, in order, however
    // busy the machine is (a run of 116 could supersede captures under load).
    for _ in 0..116 {
        lp.run(1, 1, None, &mut |_| {}).unwrap();
    }
    let hist = lp.history();
    assert!(hist.len() > 80, "{} estimates", hist.len());
    let mut f = TemporalFilter::new(FilterSettings::default());
    let filtered: Vec<[f64; 6]> = hist
        .iter()
        .map(|e| {
            let value = [e.light.la[0], e.light.la[1], e.light.la[2], e.light.ld[0], e.light.ld[1], e.light.ld[2]];
            let sd = [e.la_stderr[0], e.la_stderr[1], e.la_stderr[2], e.ld_stderr[0], e.ld_stderr[1], e.ld_stderr[2]];
            f.update(&Measurement { value, stderr: sd.map(Some) })
        })
        .collect();
    for k in 0..3 {
        let raw: Vec<f64> = hist.iter().map(|e| e.light.ld[k]).collect();
        let flt: Vec<f64> = filtered.iter().map(|v| v[3 + k]).collect();
        // Steady state: after the filter's first 10 frames (its rate starts unknown).
        let (jr, jf) = (jitter(&raw[10..]), jitter(&flt[10..]));
        eprintln!("Ld channel {k}: jitter raw {jr:.5}, filtered {jf:.5} ({:.1}x), resets {:?}", jr / jf, f.resets);
        assert!(jf * 2.0 <= jr, "channel {k}: jitter {jr:.5} -> {jf:.5}");
        let err = |v: &[f64]| {
            hist.iter().zip(v).map(|(e, x)| (x - lp.light_of(e.frame).light.ld[k] as f64).abs()).sum::<f64>()
                / v.len() as f64
        };
        assert!(err(&flt) <= 1.2 * err(&raw) + 1e-3, "channel {k}: filtered error {} vs raw {}", err(&flt), err(&raw));
    }
    drop(lp);
    assert_clean(&core);
}

/// Moving the object between frames re-renders only the insertion (the loop goes on), the
/// composite shows the object elsewhere, a move out of the shadow maps' bounds is refused, and
/// the newest estimate carries its status.
#[test]
fn object_moves_between_frames_and_the_composite_follows() {
    let core = core();
    // Light that holds still, so frames differ only where the object was and is.
    let steps = sunsky_io::protocol::LightSteps::sun_colour(shipped("wall_holes").sun_direction, 1000);
    let mut lp = small_loop(&core, 16, |s| {
        s.policy = CapturePolicy::Wait;
        s.steps = Some(steps);
    });
    lp.run(6, 1, None, &mut |_| {}).unwrap();
    let e = lp.latest().expect("an estimate after six captured frames");
    assert_eq!(e.status, "ok", "{e:?}");
    // The light holds still: the first estimate was a change, the five after it were not.
    assert_eq!(lp.changes(), 1);
    let before = lp.composite().unwrap();
    assert_eq!(before.len(), 160 * 120);
    lp.move_object(glam::Vec3::new(0.4, 0.0, 0.2)).unwrap();
    let after = lp.composite().unwrap();
    let changed = before.iter().zip(&after).filter(|(a, b)| a != b).count();
    assert!(changed > 100, "{changed} pixels changed after the move");
    lp.move_object(glam::Vec3::ZERO).unwrap();
    let back = lp.composite().unwrap();
    let still = before.iter().zip(&back).filter(|(a, b)| a != b).count();
    assert_eq!(still, 0, "moved back: {still} pixels differ from before (vs {changed} moved)");
    let err = lp.move_object(glam::Vec3::new(500.0, 0.0, 0.0)).unwrap_err();
    assert!(format!("{err:#}").contains("outside") || format!("{err:#}").contains("bounds"), "{err:#}");
    lp.run(2, 1, None, &mut |_| {}).unwrap();
    assert_eq!(lp.changes(), 1, "moving the object does not change the light");
    drop(lp);
    assert_clean(&core);
}
