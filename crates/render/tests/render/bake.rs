//! Photo mode's twin bake (`sunsky_render::bake`) and the gather of every bounce order at once: a cache
//! hit gives the cold run's bits; anything the bake depends on that changes is a miss; a
//! corrupt entry is found, rebuilt and never used; the fused gather is the order-by-order one.

use sunsky_render::photo::{BakeCache, BounceSettings, Bounces, Footprint, PhotoEstimate, PhotoRequest};
use sunsky_render::renderer::{BounceConfig, BounceRenderer};
use sunsky_testkit::*;

/// Small settings that still take every path: a footprint, bounces auto (orders 1..3), the
/// discretization check.
fn request(cache: Option<BakeCache>) -> PhotoRequest {
    let d = PhotoRequest::default();
    PhotoRequest {
        config: sunsky_render::renderer::RenderConfig { shadow_res: 256, ref_shadow_res: 256, ..d.config },
        lights: 16,
        footprint: Footprint::Samples(2),
        bounce: BounceSettings { directions: 16, res: 32, ..Default::default() },
        cache,
        ..d
    }
}

/// Everything an estimate reports that the bake feeds, as bits.
fn bits(e: &PhotoEstimate) -> Vec<u64> {
    let mut v: Vec<u64> = e
        .estimate
        .channels
        .iter()
        .flat_map(|c| [c.la, c.ld, c.la_stderr, c.ld_stderr, c.la_discretization, c.residual_rms])
        .map(|x| x.map_or(u64::MAX, f64::to_bits))
        .collect();
    let c = &e.capture;
    v.extend(c.sky_visibility.iter().chain(&c.sun_shadow).chain(&c.depth).map(|x| x.to_bits() as u64));
    v.extend(c.albedo.iter().chain(&c.normal).flatten().map(|x| x.to_bits() as u64));
    if let Some(t) = &c.terms {
        v.extend(t.sky.iter().chain(&t.sun).flatten().map(|x| x.to_bits() as u64));
    }
    v.push(e.bounces as u64);
    v
}

fn outcomes(e: &PhotoEstimate) -> Vec<(&'static str, &'static str)> {
    e.cache.iter().map(|ev| (ev.entry, ev.outcome)).collect()
}

/// The statue scene copied with its assets into `dir` (so that a test may change a file).
fn statue_copy(dir: &std::path::Path) -> std::path::PathBuf {
    let assets = dir.join("assets");
    std::fs::create_dir_all(&assets).unwrap();
    for f in ["ground.png", "statue.obj", "materials.mtl", "stone.png"] {
        std::fs::copy(repo().join("scenes/assets").join(f), assets.join(f)).unwrap();
    }
    let toml = dir.join("statue.toml");
    std::fs::copy(repo().join("scenes/statue.toml"), &toml).unwrap();
    toml
}

#[test]
fn a_cache_hit_gives_the_cold_runs_bits_and_a_new_sun_renders_only_the_suns_part() {
    let core = core();
    let scene = shipped("statue");
    let (_, photo) = own_photo(&core, &scene, 48, 36);
    let cold = request(None).estimate(&core, &scene, &photo, &mut |_| {}).unwrap();
    assert!(cold.cache.is_empty());
    let dir = tempdir();
    let first = request(Some(BakeCache::new(dir.path()))).estimate(&core, &scene, &photo, &mut |_| {}).unwrap();
    assert_eq!(outcomes(&first), [("view", "miss"), ("sun", "miss"), ("view", "miss"), ("sun", "miss")]);
    assert!(bits(&first) == bits(&cold), "a run that fills the cache is the cold run");
    // A new process's cache (nothing in memory): every entry from the folder.
    let warm = request(Some(BakeCache::new(dir.path()))).estimate(&core, &scene, &photo, &mut |_| {}).unwrap();
    assert_eq!(outcomes(&warm), [("view", "hit"), ("sun", "hit"), ("view", "hit"), ("sun", "hit")]);
    assert!(bits(&warm) == bits(&cold), "a cache hit gives the cold run's bits");
    assert!(warm.timings.get("digital_view.sky_visibility") == 0.0, "a hit renders no sky visibility");
    // A new sun: the twin's part found (the uniform sky's c and b_sky hold for any sun), the
    // sun's rendered, and the result the cold run's for that sun.
    let mut moved = scene.clone();
    moved.sun_direction = glam::Quat::from_rotation_y(0.3) * scene.sun_direction;
    let cold_moved = request(None).estimate(&core, &moved, &photo, &mut |_| {}).unwrap();
    let warm_moved = request(Some(BakeCache::new(dir.path()))).estimate(&core, &moved, &photo, &mut |_| {}).unwrap();
    assert_eq!(outcomes(&warm_moved), [("view", "hit"), ("sun", "miss"), ("view", "hit"), ("sun", "miss")]);
    assert!(bits(&warm_moved) == bits(&cold_moved), "a new sun on a baked twin gives the cold run's bits");
    assert!(bits(&warm_moved) != bits(&cold), "the new sun changed the estimate");
    // Under a shaped sky the sky's shape follows the sun: its twin part is the sun's too.
    let shaped = sunsky_model::sky::SkyModel::HosekWilkie { turbidity: 3.0 };
    let mut s1 = scene.clone();
    s1.sky = shaped;
    let mut s2 = moved.clone();
    s2.sky = shaped;
    let r = |s: &sunsky_io::scene::Scene| {
        request(Some(BakeCache::new(dir.path()))).estimate(&core, s, &photo, &mut |_| {}).unwrap()
    };
    let a = r(&s1);
    assert!(a.cache.iter().all(|e| e.outcome == "miss"), "{:?}", outcomes(&a));
    // The scene's shaped sky is checked against the uniform sky's view (`check_scene_sky`):
    // that one holds for any sun, the shaped sky's own (and its coarse check's) do not.
    let b = r(&s2);
    let views: Vec<&str> = b.cache.iter().filter(|e| e.entry == "view").map(|e| e.outcome).collect();
    assert_eq!(views, ["miss", "hit", "miss"], "a shaped sky under another sun: {:?}", outcomes(&b));
    assert!(r(&s1).cache.iter().all(|e| e.outcome == "hit"));
    assert_clean(&core);
}

#[test]
fn a_changed_twin_file_camera_size_or_setting_misses() {
    let core = core();
    let work = tempdir();
    let toml = statue_copy(work.path());
    let scene = sunsky_io::scene::load_scene(&toml).unwrap();
    let (_, photo) = own_photo(&core, &scene, 40, 30);
    let dir = tempdir();
    let view_outcomes = |s: &sunsky_io::scene::Scene, p: &sunsky_io::photo::Photo, r: PhotoRequest| -> Vec<&str> {
        let r = PhotoRequest { cache: Some(BakeCache::new(dir.path())), ..r };
        r.estimate(&core, s, p, &mut |_| {})
            .unwrap()
            .cache
            .iter()
            .filter(|e| e.entry == "view")
            .map(|e| e.outcome)
            .collect()
    };
    assert_eq!(view_outcomes(&scene, &photo, request(None)), ["miss", "miss"]);
    assert_eq!(view_outcomes(&scene, &photo, request(None)), ["hit", "hit"], "the same twin, camera, size, settings");
    // One texel of the ground's texture file, changed on disk.
    let png = work.path().join("assets/ground.png");
    let mut img = image::open(&png).unwrap().to_rgba8();
    let p = img.get_pixel_mut(3, 5);
    p.0[0] = p.0[0].wrapping_add(7);
    img.save(&png).unwrap();
    let retextured = sunsky_io::scene::load_scene(&toml).unwrap();
    assert_eq!(view_outcomes(&retextured, &photo, request(None)), ["miss", "miss"], "a changed texture misses");
    let mut camera = scene.clone();
    camera.camera.position.x += 1e-3;
    assert_eq!(view_outcomes(&camera, &photo, request(None)), ["miss", "miss"], "a moved camera misses");
    let (_, smaller) = own_photo(&core, &scene, 36, 30);
    assert_eq!(view_outcomes(&scene, &smaller, request(None)), ["miss", "miss"], "another size misses");
    let settings: Vec<(&str, PhotoRequest)> = vec![
        ("lights", PhotoRequest { lights: 17, ..request(None) }),
        ("footprint", PhotoRequest { footprint: Footprint::Samples(1), ..request(None) }),
        ("shadow-res", {
            let mut r = request(None);
            r.config.shadow_res = 128;
            r
        }),
        ("bounce-res", {
            let mut r = request(None);
            r.bounce.res = 16;
            r
        }),
        (
            "bounces",
            PhotoRequest {
                bounce: BounceSettings { bounces: Bounces::Fixed(1), ..request(None).bounce },
                ..request(None)
            },
        ),
        ("bounce directions", {
            let mut r = request(None);
            r.bounce.directions = 24;
            r
        }),
        ("batch", {
            let mut r = request(None);
            r.config.batch_layers = 8;
            r
        }),
        ("shadow bias", {
            let mut r = request(None);
            r.config.shadow_bias = 1.5;
            r
        }),
        ("sky", {
            let hw = sunsky_model::sky::SkyModel::HosekWilkie { turbidity: 3.0 };
            PhotoRequest { sky: sunsky_render::photo::sky_choice::SkyArg::Model(hw), ..request(None) }
        }),
    ];
    for (what, r) in settings {
        let got = view_outcomes(&scene, &photo, r);
        assert!(got.first() == Some(&"miss"), "a changed {what} must miss the estimate's view: {got:?}");
    }
    assert_clean(&core);
}

#[test]
fn a_corrupt_entry_is_detected_rebuilt_and_never_used() {
    let core = core();
    let scene = shipped("statue");
    let (_, photo) = own_photo(&core, &scene, 40, 30);
    let dir = tempdir();
    let cold = request(None).estimate(&core, &scene, &photo, &mut |_| {}).unwrap();
    request(Some(BakeCache::new(dir.path()))).estimate(&core, &scene, &photo, &mut |_| {}).unwrap();
    // One bit of each entry's payload flipped, and one entry cut short.
    let mut files: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().path()).collect();
    files.sort();
    assert_eq!(files.len(), 4, "{files:?}");
    for (i, f) in files.iter().enumerate() {
        let mut raw = std::fs::read(f).unwrap();
        let at = raw.len() - 1 - 4 * i;
        raw[at] ^= 0x10;
        if i == 3 {
            raw.truncate(raw.len() - 8);
        }
        std::fs::write(f, raw).unwrap();
    }
    let again = request(Some(BakeCache::new(dir.path()))).estimate(&core, &scene, &photo, &mut |_| {}).unwrap();
    let views: Vec<_> = again.cache.iter().filter(|e| e.entry == "view").collect();
    assert!(views.iter().all(|e| e.outcome == "corrupt"), "{:?}", outcomes(&again));
    assert!(
        views.iter().all(|e| e.note.as_deref().is_some_and(|n| n.contains("checksum") || n.contains("payload bytes"))),
        "{:?}",
        again.cache
    );
    assert!(bits(&again) == bits(&cold), "a corrupt entry is not used: the result is the cold run's");
    let rebuilt = request(Some(BakeCache::new(dir.path()))).estimate(&core, &scene, &photo, &mut |_| {}).unwrap();
    assert!(rebuilt.cache.iter().all(|e| e.outcome == "hit"), "rebuilt: {:?}", outcomes(&rebuilt));
    assert!(bits(&rebuilt) == bits(&cold));
    // The sun's parts alone corrupt (the twin's found): each found corrupt, rendered, rebuilt.
    for f in &files {
        let mut raw = std::fs::read(f).unwrap();
        if raw.windows(10).take(8192).any(|w| w == b"sun_shadow") {
            let at = raw.len() - 2;
            raw[at] ^= 0x01;
            std::fs::write(f, raw).unwrap();
        }
    }
    let suns = request(Some(BakeCache::new(dir.path()))).estimate(&core, &scene, &photo, &mut |_| {}).unwrap();
    assert_eq!(outcomes(&suns), [("view", "hit"), ("sun", "corrupt"), ("view", "hit"), ("sun", "corrupt")]);
    assert!(bits(&suns) == bits(&cold));
    assert_clean(&core);
}

#[test]
fn every_order_gathered_at_once_is_the_order_by_order_gather_bit_for_bit() {
    let core = core();
    let scene = shipped("bricks");
    let points = view_points(&core, &scene, 48, 36);
    for bounces in [2, 3] {
        let cfg = BounceConfig { directions: 16, res: 32, bounces, ..Default::default() };
        let mut b = BounceRenderer::new(core.clone(), scene.clone(), cfg, points.len(), None).unwrap();
        let fused = b.gather_orders(scene.sun_direction, &points).unwrap();
        assert!(b.gather_ms() > 0.0, "K = {bounces} is gathered at once");
        let each = b.gather_orders_each(scene.sun_direction, &points).unwrap();
        assert_eq!(fused.len(), bounces as usize);
        let flat = |o: &Vec<Vec<sunsky_model::model::ColumnTerms>>| -> Vec<u32> {
            o.iter().flatten().flat_map(|t| t.sky.into_iter().chain(t.sun)).map(f32::to_bits).collect()
        };
        assert!(flat(&fused) == flat(&each), "K = {bounces}: fused and order-by-order gathers differ");
        assert!(flat(&fused).iter().any(|&x| f32::from_bits(x) > 0.0), "some bounce light arrived");
    }
    assert_clean(&core);
}
