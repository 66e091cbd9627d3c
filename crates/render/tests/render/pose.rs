//! `--pose-search` (issue 34): sunsky's own camera view of a twin, estimated with the twin's
//! camera off by a known pose, without and with the search.

use sunsky_render::photo::{camera_error, perturbed, BounceSettings, Bounces, Footprint, PhotoRequest};
use sunsky_testkit::*;

#[test]
fn the_cameras_pose_is_recovered_from_the_photo() {
    let core = core();
    let world = sunsky_io::scene::load_scene(&repo().join("scenes/claims/plaza.toml")).expect("plaza");
    let (w, h) = (160, 120);
    let (_, photo) = own_photo(&core, &world, w, h);
    // The twin's camera 2.8 degrees and 0.18 m off the photo's.
    let mut twin = world.clone();
    twin.camera = perturbed(&world.camera, [1.2, -2.0, 1.5], glam::Vec3::new(0.12, -0.08, 0.1));
    let (off_deg, off_m) = camera_error(&world.camera, &twin.camera);
    assert!((off_deg - 2.8).abs() < 0.05 && (off_m - 0.18).abs() < 0.01, "{off_deg} deg, {off_m} m");
    let request = |pose_search| PhotoRequest {
        config: config(w, h, 1024, 1024),
        lights: 256,
        footprint: Footprint::Samples(1),
        // sunsky's camera view has no bounce light: the base model is exact.
        bounce: BounceSettings { bounces: Bounces::Fixed(0), coarse_check: false, ..Default::default() },
        pose_search,
        ..Default::default()
    };
    let plain = request(false).estimate(&core, &twin, &photo, &mut |_| {}).expect("estimate");
    let found = request(true).estimate(&core, &twin, &photo, &mut |_| {}).expect("estimate");
    assert!(plain.pose.is_none());
    let pose = found.pose.as_ref().expect("the pose is reported");
    let (deg, m) = camera_error(&world.camera, &found.scene.camera);
    let (tla, tld) = (world.light.la, world.light.ld);
    let e_plain = worst_after_gain(plain.estimate.la(), plain.estimate.ld(), tla, tld);
    let e_found = worst_after_gain(found.estimate.la(), found.estimate.ld(), tla, tld);
    eprintln!(
        "camera {off_deg:.2} deg and {off_m:.3} m off: light {:.2} % off without the search; with it the camera is \
         {deg:.3} deg and {m:.4} m off (+- {:.3} deg, {:.4} m; {} rounds) and the light {:.2} % off",
        100.0 * e_plain,
        pose.angle_sigma_deg,
        pose.distance_sigma,
        pose.rounds,
        100.0 * e_found
    );
    assert!(pose.determined, "{pose:?}");
    assert!(deg < 0.2 && m < 0.02, "the camera found is {deg} deg and {m} m off the photo's");
    assert!(pose.angle_sigma_deg > 0.0 && pose.angle_sigma_deg < 0.2, "{pose:?}");
    assert!(e_found < 0.01, "with the search: {:.2} % off", 100.0 * e_found);
    assert!(e_plain > 5.0 * e_found && e_plain > 0.05, "without: {:.2} %, not clearly worse", 100.0 * e_plain);
    // The estimate's scene has the camera the search reports.
    let (d, _) = camera_error(&pose.camera(world.camera.fov_y_deg), &found.scene.camera);
    assert!(d < 1e-3, "{d}");
    assert_clean(&core);
}

/// A photo the twin does not match (a flat grey image) determines no pose: the scene's camera
/// is kept and the estimate says so.
#[test]
fn a_photo_without_the_twins_edges_keeps_the_camera() {
    let core = core();
    let scene = sunsky_io::scene::load_scene(&repo().join("scenes/claims/plaza.toml")).expect("plaza");
    let (w, h) = (160, 120);
    let photo = sunsky_io::photo::Photo::linear(w, h, vec![[0.2; 3]; (w * h) as usize]);
    let request = PhotoRequest {
        config: config(w, h, 512, 512),
        lights: 64,
        footprint: Footprint::Samples(1),
        bounce: BounceSettings { bounces: Bounces::Fixed(0), coarse_check: false, ..Default::default() },
        pose_search: true,
        ..Default::default()
    };
    let found = request.estimate(&core, &scene, &photo, &mut |_| {}).expect("estimate");
    let pose = found.pose.as_ref().expect("reported");
    eprintln!("{pose:?}");
    assert!(!pose.determined, "{pose:?}");
    assert_eq!(camera_error(&scene.camera, &found.scene.camera).0, 0.0);
    assert!(found.estimate.uncertain || found.estimate.degenerate, "{:?}", found.estimate.reason);
    assert!(found.estimate.reason.as_deref().unwrap_or("").contains("--pose-search"), "{:?}", found.estimate.reason);
    assert_clean(&core);
}
