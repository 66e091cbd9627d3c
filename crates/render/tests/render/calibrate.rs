//! `--calibrate auto` (issue 34): sunsky's own camera view of plaza, made imperfect one way at
//! a time (a filmic 8-bit photo, the twin's colours off, the twin's camera off), is estimated
//! with every calibration a candidate: each time the calibration the photo needs is chosen, and
//! the light is right; with `--calibrate none` (the library's default) the same photo stays
//! off. An exact photo takes no pose and no response, and its light is as accurate.

use sunsky_io::photo::Photo;
use sunsky_io::scene::Scene;
use sunsky_render::photo::{
    camera_error, perturbed, AutoCalibrate, BounceSettings, Bounces, Footprint, PhotoEstimate, PhotoRequest,
};
use sunsky_testkit::*;

const W: u32 = 160;
const H: u32 = 120;

fn plaza() -> Scene {
    sunsky_io::scene::load_scene(&repo().join("scenes/claims/plaza.toml")).expect("plaza")
}

/// `twin` estimated from `photo`, with every calibration a candidate (`auto`) or none.
fn estimate(twin: &Scene, photo: &Photo, auto: bool) -> PhotoEstimate {
    let request = PhotoRequest {
        config: config(W, H, 1024, 1024),
        lights: 256,
        footprint: Footprint::Samples(1),
        // sunsky's camera view has no bounce light: the base model is exact.
        bounce: BounceSettings { bounces: Bounces::Fixed(0), coarse_check: false, ..Default::default() },
        calibrate: auto.then_some(AutoCalibrate::ALL),
        ..Default::default()
    };
    request.estimate(&core(), twin, photo, &mut |_| {}).expect("estimate")
}

/// What `auto` chose, and its reasons (for the failure messages).
fn chosen(e: &PhotoEstimate) -> (Vec<&'static str>, String) {
    let c = e.calibration.as_ref().expect("auto reports its choice");
    (c.chosen.clone(), c.line())
}

fn error(e: &PhotoEstimate, world: &Scene) -> f64 {
    worst_after_gain(e.estimate.la(), e.estimate.ld(), world.light.la, world.light.ld)
}

#[test]
fn an_exact_photo_is_as_accurate_with_auto() {
    let world = plaza();
    let (_, photo) = own_photo(&core(), &world, W, H);
    let (auto, none) = (estimate(&world, &photo, true), estimate(&world, &photo, false));
    let (made, why) = chosen(&auto);
    let (ea, en) = (error(&auto, &world), error(&none, &world));
    eprintln!("exact: {:.2} % with auto, {:.2} % without; {why}", 100.0 * ea, 100.0 * en);
    assert!(none.calibration.is_none());
    // No pose and no response: the camera is the photo's, the photo linear. The materials'
    // gains may be taken (they absorb the digital view's own discretization per surface: a
    // percent of sky visibility, docs/calibrate.md); the light stays as accurate.
    assert!(!made.contains(&"pose") && !made.contains(&"response"), "{why}");
    assert!(auto.pose.is_none() && auto.response.is_none());
    assert!(ea < 0.01 && ea < en + 0.003, "{ea} with auto, {en} without");
    if made.is_empty() {
        assert_eq!(auto.estimate.la(), none.estimate.la(), "nothing chosen: the same estimate");
        assert_eq!(auto.estimate.ld(), none.estimate.ld());
    }
    assert_clean(&core());
}

#[test]
fn a_tone_mapped_photo_needs_the_response() {
    let world = plaza();
    let (cap, _) = own_photo(&core(), &world, W, H);
    let lit: Vec<f64> = cap.radiance.iter().flatten().filter(|&&v| v > 0.0).map(|&v| v as f64).collect();
    let exposure = 0.18 / (lit.iter().sum::<f64>() / lit.len() as f64);
    let filmic = |v: f32| sunsky_model::response::tone::forward("filmic", v as f64 * exposure).expect("a curve");
    let codes = cap.radiance.iter().map(|p| p.map(|v| ((filmic(v) * 255.0).round() / 255.0) as f32)).collect();
    let photo = Photo::from_codes(W, H, codes, 1.0);
    let (auto, none) = (estimate(&world, &photo, true), estimate(&world, &photo, false));
    let (made, why) = chosen(&auto);
    let (ea, en) = (error(&auto, &world), error(&none, &world));
    eprintln!("filmic: {:.2} % with auto, {:.2} % without; {why}", 100.0 * ea, 100.0 * en);
    assert!(made.contains(&"response") && !made.contains(&"pose"), "{why}");
    assert!(auto.response.is_some());
    assert!(ea < 0.03 && en > 3.0 * ea && en > 0.05, "{ea} with auto, {en} without");
    assert_clean(&core());
}

#[test]
// The channel indexes the truth and the gains alike, as the convention is written.
#[allow(clippy::needless_range_loop)]
fn colours_off_need_the_materials() {
    let twin = plaza();
    let off: [[f32; 3]; 4] = [[0.90, 0.95, 1.05], [1.12, 1.00, 0.88], [0.88, 1.10, 1.00], [1.08, 0.92, 1.12]];
    let mut world = twin.clone();
    for (m, g) in world.materials.iter_mut().zip(off) {
        (0..3).for_each(|k| m.colour[k] *= g[k]);
    }
    let (_, photo) = own_photo(&core(), &world, W, H);
    let (auto, none) = (estimate(&twin, &photo, true), estimate(&twin, &photo, false));
    let (made, why) = chosen(&auto);
    eprintln!("colours off: {why}");
    assert!(made.contains(&"materials") && !made.contains(&"pose"), "{why}");
    let gains = auto.materials.as_ref().expect("the gains are reported");
    // The gains recovered (the convention: their pixel-weighted mean is 1 per channel), as
    // `--material-gains` recovers them (materials.rs): each within 3 % of the truth over the mean.
    for k in 0..3 {
        let fitted: Vec<_> = gains.materials.iter().filter(|m| m.fitted[k]).collect();
        let n: f64 = fitted.iter().map(|m| m.pixels[k] as f64).sum();
        let mean = fitted.iter().map(|m| off[m.material as usize][k] as f64 * m.pixels[k] as f64).sum::<f64>() / n;
        for m in &fitted {
            let truth = off[m.material as usize][k] as f64 / mean;
            assert!((m.gain[k] / truth - 1.0).abs() < 0.03, "{} channel {k}: {} against {truth}", m.name, m.gain[k]);
        }
    }
    assert!(none.materials.is_none());
    assert_clean(&core());
}

#[test]
fn a_camera_that_is_off_needs_the_pose() {
    let world = plaza();
    let (_, photo) = own_photo(&core(), &world, W, H);
    let mut twin = world.clone();
    twin.camera = perturbed(&world.camera, [1.2, -2.0, 1.5], glam::Vec3::new(0.12, -0.08, 0.1));
    let (auto, none) = (estimate(&twin, &photo, true), estimate(&twin, &photo, false));
    let (made, why) = chosen(&auto);
    let (deg, m) = camera_error(&world.camera, &auto.scene.camera);
    let (ea, en) = (error(&auto, &world), error(&none, &world));
    eprintln!(
        "camera off: {deg:.3} deg, {m:.4} m; light {:.2} % with auto, {:.2} % without; {why}",
        100.0 * ea,
        100.0 * en
    );
    assert!(made.contains(&"pose"), "{why}");
    assert!(deg < 0.2 && m < 0.02, "the camera found is {deg} deg and {m} m off the photo's");
    assert!(ea < 0.01 && en > 0.05, "{ea} with auto, {en} without");
    assert!(none.pose.is_none());
    assert_clean(&core());
}
