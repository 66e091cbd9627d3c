//! The C ABI's harness, from the Rust side: `include/sunsky.h` is what cbindgen generates from
//! this crate's sources, and every function answers null pointers, zero sizes, wrong strides and
//! formats and destroyed handles with the documented codes (and a message); photo mode through
//! the ABI gives what the library's `PhotoRequest` gives. `ci/c-host` runs the C host.

use std::ffi::CStr;
use sunsky::*;

#[test]
fn header_is_up_to_date() {
    let root = sunsky_testkit::repo();
    let config = cbindgen::Config::from_file(root.join("cbindgen.toml")).expect("cbindgen.toml");
    let mut generated = Vec::new();
    cbindgen::Builder::new()
        .with_src(concat!(env!("CARGO_MANIFEST_DIR"), "/src/lib.rs"))
        .with_config(config)
        .generate()
        .expect("cbindgen generates the header")
        .write(&mut generated);
    let path = root.join("include/sunsky.h");
    if std::env::var_os("SUNSKY_BLESS_HEADER").is_some() {
        std::fs::write(&path, &generated).unwrap();
    }
    let checked_in = std::fs::read(&path).unwrap_or_default();
    assert!(
        checked_in == generated,
        "include/sunsky.h is out of date: run SUNSKY_BLESS_HEADER=1 cargo test --release -p sunsky-capi --test capi"
    );
}

fn last_error() -> String {
    // SAFETY: sunsky_last_error never returns null; the string is valid until this thread's
    // next sunsky call, and it is copied out here.
    unsafe { CStr::from_ptr(sunsky_last_error()) }.to_string_lossy().into_owned()
}

/// A 16 x 12 ground plane, half in shadow, lit by known La and Ld.
struct Buffers {
    albedo: Vec<f32>,
    normal: Vec<f32>,
    shadow: Vec<f32>,
    sky: Vec<f32>,
    radiance: Vec<f32>,
}

const W: u32 = 16;
const H: u32 = 12;

fn buffers() -> Buffers {
    let n = (W * H) as usize;
    let (la, ld) = ([0.3f32, 0.35, 0.4], [1.0f32, 0.85, 0.8]);
    let mut b = Buffers { albedo: vec![], normal: vec![], shadow: vec![], sky: vec![], radiance: vec![] };
    for i in 0..n {
        let (x, y) = (i as u32 % W, i as u32 / W);
        let rho = [0.3 + 0.02 * x as f32, 0.5, 0.6 - 0.02 * y as f32];
        let s = if x < W / 2 { 0.0 } else { 1.0 };
        let c = if x < W / 2 { 0.5 + 0.03 * y as f32 } else { 1.0 };
        b.albedo.extend(rho);
        b.normal.extend([0.0, 1.0, 0.0]);
        b.shadow.push(s);
        b.sky.push(c);
        // The sun at n.l = 0.8 on this upward ground (sun_direction below).
        b.radiance.extend(sunsky_model::model::radiance_direct(
            rho,
            &sunsky_model::Light::new(la, ld),
            c,
            sunsky_model::model::sun_term(s, 0.8, true),
        ));
    }
    b
}

fn img(data: &[f32], format: u32) -> SunskyImage {
    SunskyImage {
        data: data.as_ptr().cast(),
        width: W,
        height: H,
        stride_bytes: W as usize * format as usize * 4,
        format,
    }
}

fn input(b: &Buffers) -> SunskyEstimateInput {
    SunskyEstimateInput {
        albedo: img(&b.albedo, SUNSKY_FORMAT_RGB32F),
        normal: img(&b.normal, SUNSKY_FORMAT_RGB32F),
        sun_shadow: img(&b.shadow, SUNSKY_FORMAT_R32F),
        sky_visibility: img(&b.sky, SUNSKY_FORMAT_R32F),
        radiance: img(&b.radiance, SUNSKY_FORMAT_RGB32F),
        sun_direction: [0.0, 0.8, 0.6],
        up: [0.0, 1.0, 0.0],
        robust: 0,
    }
}

#[test]
fn estimate_recovers_the_light_and_rejects_bad_arguments_with_codes() {
    // SAFETY: every pointer passed to the ABI is null, points to a live local of the right
    // type and size, or is a handle (live, destroyed or bogus) that the ABI's registry checks
    // before any use: each function's documented contract. `assume_init` follows only calls
    // that returned SUNSKY_OK, which fill their output.
    unsafe {
        let b = buffers();
        let inp = input(&b);
        let mut out = std::mem::MaybeUninit::<SunskyEstimate>::uninit();
        assert_eq!(sunsky_estimate(&inp, out.as_mut_ptr()), SUNSKY_OK, "{}", last_error());
        let est = out.assume_init();
        assert_eq!(est.status, SUNSKY_ESTIMATE_OK);
        for k in 0..3 {
            assert!((est.la[k] - [0.3, 0.35, 0.4][k]).abs() < 1e-3, "La {:?}", est.la);
            assert!((est.ld[k] - [1.0, 0.85, 0.8][k]).abs() < 1e-3, "Ld {:?}", est.ld);
            assert_eq!(est.light.intensity[k], est.ld[k]);
        }
        assert_eq!(last_error(), "");
        let mut o = std::mem::MaybeUninit::<SunskyEstimate>::uninit();
        let call =
            |i: &SunskyEstimateInput, o: &mut std::mem::MaybeUninit<SunskyEstimate>| sunsky_estimate(i, o.as_mut_ptr());
        assert_eq!(sunsky_estimate(std::ptr::null(), o.as_mut_ptr()), SUNSKY_ERROR_NULL_POINTER);
        assert!(last_error().contains("input"), "{}", last_error());
        assert_eq!(sunsky_estimate(&inp, std::ptr::null_mut()), SUNSKY_ERROR_NULL_POINTER);
        type Case = (&'static str, fn(&mut SunskyEstimateInput), i32, &'static str);
        let cases: [Case; 9] = [
            ("null data", |i| i.normal.data = std::ptr::null(), SUNSKY_ERROR_NULL_POINTER, "normal.data"),
            ("zero width", |i| i.albedo.width = 0, SUNSKY_ERROR_INVALID_ARGUMENT, "albedo"),
            ("zero height everywhere", |i| i.albedo.height = 0, SUNSKY_ERROR_INVALID_ARGUMENT, "albedo"),
            ("size mismatch", |i| i.radiance.width = W - 1, SUNSKY_ERROR_INVALID_ARGUMENT, "radiance"),
            ("short stride", |i| i.radiance.stride_bytes = 4, SUNSKY_ERROR_INVALID_ARGUMENT, "radiance: stride"),
            (
                "odd stride",
                |i| i.sun_shadow.stride_bytes = W as usize * 4 + 1,
                SUNSKY_ERROR_INVALID_ARGUMENT,
                "sun_shadow: stride",
            ),
            (
                "wrong format",
                |i| i.sky_visibility.format = SUNSKY_FORMAT_RGB32F,
                SUNSKY_ERROR_INVALID_ARGUMENT,
                "sky_visibility: format",
            ),
            ("NaN sun", |i| i.sun_direction = [f32::NAN, 1.0, 0.0], SUNSKY_ERROR_INVALID_ARGUMENT, "sun_direction"),
            ("robust 7", |i| i.robust = 7, SUNSKY_ERROR_INVALID_ARGUMENT, "robust"),
        ];
        for (what, f, code, needle) in cases {
            let mut bad = input(&b);
            f(&mut bad);
            assert_eq!(call(&bad, &mut o), code, "{what}: {}", last_error());
            assert!(last_error().contains(needle), "{what}: message should name {needle}: {}", last_error());
        }
        // RGBA with a padded stride reads the same pixels.
        let padded: Vec<f32> = b
            .radiance
            .chunks(3 * W as usize)
            .flat_map(|row| row.chunks(3).flat_map(|p| [p[0], p[1], p[2], -1.0]).chain([9.0; 4]).collect::<Vec<_>>())
            .collect();
        let mut rgba = input(&b);
        rgba.radiance =
            SunskyImage { stride_bytes: (W as usize + 1) * 16, format: SUNSKY_FORMAT_RGBA32F, ..img(&padded, 4) };
        assert_eq!(call(&rgba, &mut o), SUNSKY_OK, "{}", last_error());
        let again = o.assume_init();
        assert_eq!((again.la, again.ld), (est.la, est.ld));
    }
}

#[test]
fn context_handles_are_checked() {
    // SAFETY: every pointer passed to the ABI is null, points to a live local of the right
    // type and size, or is a handle (live, destroyed or bogus) that the ABI's registry checks
    // before any use: each function's documented contract. `assume_init` follows only calls
    // that returned SUNSKY_OK, which fill their output.
    unsafe {
        let mut ctx: *mut SunskyContext = std::ptr::null_mut();
        assert_eq!(sunsky_context_create(std::ptr::null(), std::ptr::null_mut()), SUNSKY_ERROR_NULL_POINTER);
        let device = std::env::var("SUNSKY_DEVICE").ok().map(|d| std::ffi::CString::new(d).unwrap());
        let opts =
            SunskyContextOptions { device: device.as_ref().map_or(std::ptr::null(), |d| d.as_ptr()), validation: 1 };
        assert_eq!(
            sunsky_context_create(&SunskyContextOptions { validation: 2, ..opts }, &mut ctx),
            SUNSKY_ERROR_INVALID_ARGUMENT
        );
        assert!(ctx.is_null());
        assert_eq!(sunsky_context_create(&opts, &mut ctx), SUNSKY_OK, "{}", last_error());
        let mut name = [0 as std::ffi::c_char; 64];
        assert_eq!(sunsky_context_device_name(ctx, name.as_mut_ptr(), name.len()), SUNSKY_OK);
        assert!(!CStr::from_ptr(name.as_ptr()).to_bytes().is_empty());
        assert_eq!(sunsky_context_device_name(ctx, name.as_mut_ptr(), 0), SUNSKY_ERROR_INVALID_ARGUMENT);
        assert_eq!(sunsky_context_device_name(ctx, std::ptr::null_mut(), 8), SUNSKY_ERROR_NULL_POINTER);
        assert_eq!(sunsky_context_device_name(std::ptr::null(), name.as_mut_ptr(), 8), SUNSKY_ERROR_NULL_POINTER);
        // Truncation keeps the NUL.
        assert_eq!(sunsky_context_device_name(ctx, name.as_mut_ptr(), 3), SUNSKY_OK);
        assert_eq!(CStr::from_ptr(name.as_ptr()).to_bytes().len(), 2);
        assert_eq!(sunsky_context_destroy(ctx), SUNSKY_OK);
        assert_eq!(sunsky_context_destroy(ctx), SUNSKY_ERROR_INVALID_HANDLE);
        assert_eq!(sunsky_context_device_name(ctx, name.as_mut_ptr(), 8), SUNSKY_ERROR_INVALID_HANDLE);
        assert!(last_error().contains("destroyed"), "{}", last_error());
        let bogus = 0x1000 as *mut SunskyContext;
        assert_eq!(sunsky_context_destroy(bogus), SUNSKY_ERROR_INVALID_HANDLE);
        assert_eq!(sunsky_context_destroy(std::ptr::null_mut()), SUNSKY_OK);
    }
}

fn cstring(s: &str) -> std::ffi::CString {
    std::ffi::CString::new(s).unwrap()
}

/// wall_holes through `sunsky_scene_load`.
fn load_wall_holes() -> *mut SunskyScene {
    let mut sc = std::ptr::null_mut();
    let path = cstring(&format!("{}/scenes/wall_holes.toml", sunsky_testkit::repo().display()));
    // SAFETY: `path` is NUL-terminated and `sc` a live local.
    assert_eq!(unsafe { sunsky_scene_load(path.as_ptr(), &mut sc) }, SUNSKY_OK, "{}", last_error());
    sc
}

/// A w x h RGBA32F image over `data`.
fn rgba_image(data: &mut [f32], w: u32, h: u32) -> SunskyImage {
    SunskyImage {
        data: data.as_mut_ptr().cast(),
        width: w,
        height: h,
        stride_bytes: w as usize * 16,
        format: SUNSKY_FORMAT_RGBA32F,
    }
}

/// Destroys `sc` and then `ctx`, which saw no validation error.
fn close_clean(ctx: *mut SunskyContext, sc: *mut SunskyScene) {
    // SAFETY: both are live handles from the ABI, destroyed once here.
    unsafe {
        assert_eq!(sunsky_scene_destroy(sc), SUNSKY_OK);
        let mut errors = 0u64;
        assert_eq!(sunsky_context_validation_errors(ctx, &mut errors), SUNSKY_OK);
        assert_eq!(errors, 0);
        assert_eq!(sunsky_context_destroy(ctx), SUNSKY_OK);
    }
}

fn new_context() -> *mut SunskyContext {
    let device = std::env::var("SUNSKY_DEVICE").ok().map(|d| cstring(&d));
    let opts = SunskyContextOptions { device: device.as_ref().map_or(std::ptr::null(), |d| d.as_ptr()), validation: 1 };
    let mut ctx = std::ptr::null_mut();
    // SAFETY: `opts` (and the device name it points to) and `ctx` are live locals.
    assert_eq!(unsafe { sunsky_context_create(&opts, &mut ctx) }, SUNSKY_OK, "{}", last_error());
    ctx
}

/// Scenes, captures and the loop through the ABI: they work, and every function answers null
/// pointers, zero sizes, bad settings, handles of the wrong kind and destroyed handles with
/// the documented codes.
#[test]
fn scenes_captures_and_the_loop_check_every_argument() {
    // SAFETY: every pointer passed to the ABI is null, points to a live local of the right
    // type and size, or is a handle (live, destroyed or bogus) that the ABI's registry checks
    // before any use: each function's documented contract. `assume_init` follows only calls
    // that returned SUNSKY_OK, which fill their output.
    unsafe {
        let ctx = new_context();
        let mut scene = std::ptr::null_mut();
        let path = cstring(&format!("{}/scenes/wall_holes.toml", sunsky_testkit::repo().display()));
        assert_eq!(sunsky_scene_load(std::ptr::null(), &mut scene), SUNSKY_ERROR_NULL_POINTER);
        assert_eq!(sunsky_scene_load(path.as_ptr(), std::ptr::null_mut()), SUNSKY_ERROR_NULL_POINTER);
        let missing = cstring("no/such/scene.toml");
        assert_eq!(sunsky_scene_load(missing.as_ptr(), &mut scene), SUNSKY_ERROR_IO);
        assert!(last_error().contains("no/such/scene.toml"), "{}", last_error());
        assert!(scene.is_null());
        assert_eq!(sunsky_scene_load(path.as_ptr(), &mut scene), SUNSKY_OK, "{}", last_error());

        let small = SunskyRenderSettings { width: 64, height: 48, lights: 16, ref_lights: 64, shadow_res: 256 };
        assert_eq!(sunsky_render_settings_default().lights, 64);
        let mut cap = std::ptr::null_mut();
        let render = |ctx, scene, s: *const SunskyRenderSettings, out| sunsky_capture_render(ctx, scene, s, out);
        assert_eq!(render(std::ptr::null_mut(), scene, &small, &mut cap), SUNSKY_ERROR_NULL_POINTER);
        assert_eq!(render(ctx, std::ptr::null_mut(), &small, &mut cap), SUNSKY_ERROR_NULL_POINTER);
        assert_eq!(render(ctx, scene, std::ptr::null(), &mut cap), SUNSKY_ERROR_NULL_POINTER);
        assert_eq!(render(ctx, scene, &small, std::ptr::null_mut()), SUNSKY_ERROR_NULL_POINTER);
        // A scene passed as a context (and the other way round) is the wrong kind of handle.
        assert_eq!(render(scene.cast(), scene, &small, &mut cap), SUNSKY_ERROR_INVALID_HANDLE);
        assert!(last_error().contains("not a Context"), "{}", last_error());
        for (bad, needle) in [
            (SunskyRenderSettings { width: 0, ..small }, "size"),
            (SunskyRenderSettings { lights: 0, ..small }, "settings.lights"),
            (SunskyRenderSettings { ref_lights: 9000, ..small }, "settings.ref_lights"),
            (SunskyRenderSettings { shadow_res: 4, ..small }, "shadow-res"),
        ] {
            assert_eq!(render(ctx, scene, &bad, &mut cap), SUNSKY_ERROR_INVALID_ARGUMENT, "{needle}: {}", last_error());
            assert!(last_error().contains(needle), "{needle}: {}", last_error());
        }
        assert_eq!(render(ctx, scene, &small, &mut cap), SUNSKY_OK, "{}", last_error());
        let mut est = std::mem::MaybeUninit::<SunskyEstimate>::uninit();
        assert_eq!(sunsky_capture_estimate(cap, 1, est.as_mut_ptr()), SUNSKY_OK, "{}", last_error());
        let e = est.assume_init();
        assert_eq!(e.status, SUNSKY_ESTIMATE_OK);
        assert!((e.ld[0] - 1.0).abs() < 0.05 && (e.la[2] - 0.4).abs() < 0.05, "La {:?} Ld {:?}", e.la, e.ld);
        assert_eq!(sunsky_capture_estimate(cap, 2, est.as_mut_ptr()), SUNSKY_ERROR_INVALID_ARGUMENT);
        assert_eq!(sunsky_capture_estimate(cap, 1, std::ptr::null_mut()), SUNSKY_ERROR_NULL_POINTER);
        assert_eq!(sunsky_capture_destroy(cap), SUNSKY_OK);
        assert_eq!(sunsky_capture_estimate(cap, 1, est.as_mut_ptr()), SUNSKY_ERROR_INVALID_HANDLE);
        assert_eq!(sunsky_capture_destroy(cap), SUNSKY_ERROR_INVALID_HANDLE);

        let mut lp = std::ptr::null_mut();
        let create = |s: *const SunskyRenderSettings, frames, out| sunsky_loop_create(ctx, scene, s, frames, out);
        assert_eq!(create(&small, 1, &mut lp), SUNSKY_ERROR_INVALID_ARGUMENT);
        assert!(last_error().contains("cycle_frames"), "{}", last_error());
        assert_eq!(create(&small, 48, std::ptr::null_mut()), SUNSKY_ERROR_NULL_POINTER);
        assert_eq!(create(&small, 48, &mut lp), SUNSKY_OK, "{}", last_error());
        let mut changed = 0u64;
        let latest = |out: *mut SunskyEstimate, changed: *mut u64| sunsky_loop_latest(lp, out, changed);
        assert_eq!(sunsky_loop_run(lp, 0), SUNSKY_ERROR_INVALID_ARGUMENT);
        assert_eq!(sunsky_loop_run(std::ptr::null_mut(), 1), SUNSKY_ERROR_NULL_POINTER);
        assert_eq!(sunsky_loop_run(lp, 8), SUNSKY_OK, "{}", last_error());
        assert_eq!(latest(est.as_mut_ptr(), &mut changed), SUNSKY_OK, "{}", last_error());
        assert!(changed >= 1);
        assert_eq!(latest(est.as_mut_ptr(), std::ptr::null_mut()), SUNSKY_OK);
        assert_eq!(latest(std::ptr::null_mut(), &mut changed), SUNSKY_ERROR_NULL_POINTER);
        let e = est.assume_init();
        assert!(e.ld.iter().chain(&e.la).all(|x| x.is_finite() && *x > 0.0), "{:?} {:?}", e.la, e.ld);
        let (mut w, mut h) = (0u32, 0u32);
        let mut rgba = vec![0f32; 64 * 48 * 4];
        let read = |buf: *mut f32, n, w: *mut u32, h: *mut u32| sunsky_loop_read_composite(lp, buf, n, w, h);
        assert_eq!(read(rgba.as_mut_ptr(), 10, &mut w, &mut h), SUNSKY_ERROR_INVALID_ARGUMENT);
        assert_eq!((w, h), (64, 48), "the size comes back even when the buffer is short");
        assert!(last_error().contains("12288"), "{}", last_error());
        assert_eq!(
            read(std::ptr::null_mut(), 0, std::ptr::null_mut(), std::ptr::null_mut()),
            SUNSKY_ERROR_NULL_POINTER
        );
        assert_eq!(read(rgba.as_mut_ptr(), rgba.len(), std::ptr::null_mut(), std::ptr::null_mut()), SUNSKY_OK);
        let before = rgba.clone();
        assert!(before.chunks(4).all(|p| p[3] == 1.0) && before.iter().any(|&v| v > 0.0));
        let pos = [0.4f32, 0.3, 0.2];
        assert_eq!(sunsky_loop_set_object_position(lp, std::ptr::null()), SUNSKY_ERROR_NULL_POINTER);
        let nan = [f32::NAN, 0.0, 0.0];
        assert_eq!(sunsky_loop_set_object_position(lp, nan.as_ptr()), SUNSKY_ERROR_INVALID_ARGUMENT);
        let far = [500.0f32, 0.0, 0.0];
        assert_eq!(sunsky_loop_set_object_position(lp, far.as_ptr()), SUNSKY_ERROR_INVALID_ARGUMENT);
        assert!(last_error().contains("footprint"), "{}", last_error());
        assert_eq!(sunsky_loop_set_object_position(lp, pos.as_ptr()), SUNSKY_OK, "{}", last_error());
        assert_eq!(read(rgba.as_mut_ptr(), rgba.len(), &mut w, &mut h), SUNSKY_OK);
        assert!(before != rgba, "the composite follows the object");

        // A loop with bounce light: the estimate is fitted with the cache's columns (its
        // camera view holds the same bounce light), and the composite is brighter where light
        // bounces.
        let mut lpb = std::ptr::null_mut();
        let bounced = |k, out| sunsky_loop_create_bounces(ctx, scene, &small, 48, k, out);
        assert_eq!(bounced(9, &mut lpb), SUNSKY_ERROR_INVALID_ARGUMENT);
        assert!(last_error().contains("bounces"), "{}", last_error());
        assert_eq!(bounced(2, &mut lpb), SUNSKY_OK, "{}", last_error());
        assert_eq!(sunsky_loop_run(lpb, 4), SUNSKY_OK, "{}", last_error());
        let mut eb = std::mem::MaybeUninit::<SunskyEstimate>::uninit();
        assert_eq!(sunsky_loop_latest(lpb, eb.as_mut_ptr(), std::ptr::null_mut()), SUNSKY_OK, "{}", last_error());
        let eb = eb.assume_init();
        assert!(eb.la.iter().chain(&eb.ld).all(|x| x.is_finite() && *x > 0.0), "{:?} {:?}", eb.la, eb.ld);
        assert_eq!(sunsky_loop_destroy(lpb), SUNSKY_OK);
        let mut errors = u64::MAX;
        assert_eq!(sunsky_context_validation_errors(ctx, &mut errors), SUNSKY_OK);
        assert_eq!(errors, 0, "Vulkan validation errors through the ABI");
        assert_eq!(sunsky_context_validation_errors(ctx, std::ptr::null_mut()), SUNSKY_ERROR_NULL_POINTER);
        // The context may go before the loop: the loop keeps the device alive.
        assert_eq!(sunsky_context_destroy(ctx), SUNSKY_OK);
        assert_eq!(sunsky_context_validation_errors(ctx, &mut errors), SUNSKY_ERROR_INVALID_HANDLE);
        assert_eq!(sunsky_loop_run(lp, 1), SUNSKY_OK, "{}", last_error());
        assert_eq!(sunsky_loop_destroy(lp), SUNSKY_OK);
        assert_eq!(sunsky_loop_run(lp, 1), SUNSKY_ERROR_INVALID_HANDLE);
        assert_eq!(latest(est.as_mut_ptr(), &mut changed), SUNSKY_ERROR_INVALID_HANDLE);
        assert_eq!(read(rgba.as_mut_ptr(), rgba.len(), &mut w, &mut h), SUNSKY_ERROR_INVALID_HANDLE);
        assert_eq!(sunsky_loop_set_object_position(lp, pos.as_ptr()), SUNSKY_ERROR_INVALID_HANDLE);
        assert_eq!(sunsky_loop_destroy(lp), SUNSKY_ERROR_INVALID_HANDLE);
        assert_eq!(sunsky_scene_destroy(scene), SUNSKY_OK);
        assert_eq!(sunsky_scene_destroy(scene), SUNSKY_ERROR_INVALID_HANDLE);
        // Every call that takes a handle: a null one is SUNSKY_ERROR_NULL_POINTER (destroy: a no-op).
        let null_ctx = std::ptr::null_mut();
        let (mut cap2, mut lp2, mut n) = (std::ptr::null_mut(), std::ptr::null_mut(), 0u64);
        let mut px = [0f32; 4];
        {
            assert_eq!(sunsky_context_validation_errors(null_ctx, &mut n), SUNSKY_ERROR_NULL_POINTER);
            assert_eq!(
                sunsky_capture_render(null_ctx, std::ptr::null_mut(), &small, &mut cap2),
                SUNSKY_ERROR_NULL_POINTER
            );
            assert_eq!(sunsky_capture_estimate(std::ptr::null_mut(), 1, est.as_mut_ptr()), SUNSKY_ERROR_NULL_POINTER);
            assert_eq!(
                sunsky_loop_create(null_ctx, std::ptr::null_mut(), &small, 48, &mut lp2),
                SUNSKY_ERROR_NULL_POINTER
            );
            assert_eq!(sunsky_loop_latest(std::ptr::null_mut(), est.as_mut_ptr(), &mut n), SUNSKY_ERROR_NULL_POINTER);
            assert_eq!(sunsky_loop_set_object_position(std::ptr::null_mut(), pos.as_ptr()), SUNSKY_ERROR_NULL_POINTER);
            let r = sunsky_loop_read_composite(std::ptr::null_mut(), px.as_mut_ptr(), 4, &mut w, &mut h);
            assert_eq!(r, SUNSKY_ERROR_NULL_POINTER);
            for rc in [
                sunsky_scene_destroy(std::ptr::null_mut()),
                sunsky_capture_destroy(std::ptr::null_mut()),
                sunsky_loop_destroy(std::ptr::null_mut()),
            ] {
                assert_eq!(rc, SUNSKY_OK);
            }
        }
        assert!(cap2.is_null() && lp2.is_null());
        assert_eq!(render(ctx, scene, &small, &mut cap), SUNSKY_ERROR_INVALID_HANDLE);
    }
}

/// Photo mode through the ABI: the composite lands in the caller's RGBA buffer (alpha kept),
/// the estimate is the light the photo was rendered with, pixels without twin geometry keep
/// their bits, and bad arguments are named.
#[test]
fn photo_composite_writes_into_the_callers_buffer() {
    let (w, h) = (96u32, 72u32);
    // The photo: the camera view of a capture rendered through the ABI's own library.
    let scene = sunsky_io::scene::load_scene(&sunsky_testkit::repo().join("scenes/wall_holes.toml")).unwrap();
    let core = sunsky_gpu::vk::VulkanCore::new(&sunsky_gpu::vk::CoreOptions {
        validation: true,
        device: std::env::var("SUNSKY_DEVICE").ok(),
    })
    .unwrap();
    let config = sunsky_render::renderer::RenderConfig {
        width: w,
        height: h,
        shadow_res: 512,
        ref_shadow_res: 512,
        ..Default::default()
    };
    let mut r = sunsky_render::renderer::Renderer::new(core.clone(), scene.clone(), config).unwrap();
    let p = sunsky_render::renderer::FrameParams::from_scene(&scene, 128);
    r.render_frame(&p, &mut |_, _| {}).unwrap();
    let cap = r.read_capture(&p);
    drop(r);
    let mut rgba: Vec<f32> = cap.radiance.iter().flat_map(|c| [c[0], c[1], c[2], 7.0]).collect();
    let before = rgba.clone();
    let spot = scene.object_spot();
    let at: [f32; 3] = spot.position.into();
    let albedo = [0.8f32; 3];
    // SAFETY: every pointer is null or points to a live local of the documented size; the
    // image's rows lie inside `rgba`, which is writable; handles come from the ABI.
    unsafe {
        let ctx = new_context();
        let sc = load_wall_holes();
        // Footprint 1: the photo is sunsky's own point-sampled camera view. Bounces auto (-1):
        // sunsky's own render has no bounce light, so none is chosen and the estimate stays
        // within 2 %.
        let s = SunskyPhotoRequest { lights: 128, shadow_res: 512, footprint: 1, ..sunsky_photo_request_default() };
        let image = rgba_image(&mut rgba, w, h);
        let mut est = std::mem::MaybeUninit::<SunskyPhotoEstimate>::uninit();
        let call_with =
            |image: *const SunskyImage, radius: f32, footprint: u32, bounces: i32, est: *mut SunskyPhotoEstimate| {
                let r = SunskyPhotoRequest { footprint, bounces, ..s };
                sunsky_photo_composite(ctx, sc, &r, image, at.as_ptr(), radius, albedo.as_ptr(), est)
            };
        let call = |image: *const SunskyImage, radius: f32, est: *mut SunskyPhotoEstimate| {
            call_with(image, radius, 1, -1, est)
        };
        assert_eq!(call_with(&image, spot.radius, 9, 0, est.as_mut_ptr()), SUNSKY_ERROR_INVALID_ARGUMENT);
        assert!(last_error().contains("footprint 9"), "{}", last_error());
        for bad in [-2, 9] {
            assert_eq!(call_with(&image, spot.radius, 1, bad, est.as_mut_ptr()), SUNSKY_ERROR_INVALID_ARGUMENT);
            assert!(last_error().contains(&format!("bounces {bad}")), "{}", last_error());
        }
        assert_eq!(call(std::ptr::null(), spot.radius, est.as_mut_ptr()), SUNSKY_ERROR_NULL_POINTER);
        assert_eq!(call(&image, spot.radius, std::ptr::null_mut()), SUNSKY_ERROR_NULL_POINTER);
        assert_eq!(call(&image, 0.0, est.as_mut_ptr()), SUNSKY_ERROR_INVALID_ARGUMENT);
        assert!(last_error().contains("object_radius"), "{}", last_error());
        let bad = SunskyImage { format: SUNSKY_FORMAT_R32F, ..image };
        assert_eq!(call(&bad, spot.radius, est.as_mut_ptr()), SUNSKY_ERROR_INVALID_ARGUMENT);
        assert!(last_error().contains("image"), "{}", last_error());
        assert_eq!(rgba, before, "a failed call leaves the image as it was");
        // No light determined (an all-NaN photo): the call fails, as documented, and the image
        // is the caller's, bit for bit.
        let mut nan = vec![f32::NAN; rgba.len()];
        let nan_image = SunskyImage { data: nan.as_mut_ptr().cast(), ..image };
        assert_eq!(call(&nan_image, spot.radius, est.as_mut_ptr()), SUNSKY_ERROR_RENDER);
        assert!(last_error().contains("not determined"), "{}", last_error());
        assert!(nan.iter().all(|x| x.is_nan()), "the image is left as it was");
        assert_eq!(call(&image, spot.radius, est.as_mut_ptr()), SUNSKY_OK, "{}", last_error());
        let found = est.assume_init();
        let est = found.estimate;
        for k in 0..3 {
            assert!((est.la[k] / scene.light.la[k] - 1.0).abs() < 0.02, "La {:?}", est.la);
            assert!((est.ld[k] / scene.light.ld[k] - 1.0).abs() < 0.02, "Ld {:?}", est.ld);
        }
        assert_eq!((found.bounces, found.footprint, found.sky), (0, 1, SUNSKY_SKY_UNIFORM), "{found:?}");
        assert_eq!(found.sun_direction, scene.sun_direction.to_array(), "no search: the scene's sun");
        assert!(found.sun_determined == 0 && found.sun_uncertainty_deg.is_nan(), "{found:?}");
        let mut changed = 0;
        for i in 0..(w * h) as usize {
            assert_eq!(rgba[4 * i + 3], 7.0, "alpha is the caller's");
            let same = (0..3).all(|k| rgba[4 * i + k].to_bits() == before[4 * i + k].to_bits());
            if cap.normal[i] == [0.0; 3] {
                assert!(same, "background pixel {i} changed");
            }
            changed += (!same) as usize;
        }
        assert!(changed > 50, "the object changed only {changed} pixels");
        close_clean(ctx, sc);
    }
}

/// Photo mode's estimate through the ABI is the library's `PhotoRequest::estimate` on the same
/// request, to the bit: the sun search (refine, from the scene's sun), the sky named
/// (Hosek-Wilkie at turbidity 3), the bounces and the footprint fixed. The search finds the
/// sun the photo was rendered under, and the result says so; bad request fields are refused
/// by name.
#[test]
fn photo_estimate_is_the_librarys_photo_request() {
    let (w, h) = (96u32, 72u32);
    let scene = sunsky_testkit::shipped("wall_holes");
    let core = sunsky_testkit::core();
    let (_, photo) = sunsky_testkit::own_photo(&core, &scene, w, h);
    let request = SunskyPhotoRequest {
        lights: 64,
        shadow_res: 512,
        footprint: 1,
        bounces: 0,
        sky: SUNSKY_SKY_HOSEK_WILKIE,
        turbidity: 3.0,
        sun_search: SUNSKY_SUN_SEARCH_REFINE,
        robust: 1,
        coarse_check: 0,
        calibrate: SUNSKY_CALIBRATE_AUTO,
        material_gains: 0,
        pose_search: 0,
        response: SUNSKY_RESPONSE_LINEAR,
        // The default: the library's side takes `PhotoRequest::default()`'s, so the bits
        // agree only where the ABI maps it to the same.
        sun_visibility: SUNSKY_SUN_VISIBILITY_RAYS,
    };
    assert_eq!(sunsky_photo_request_default().sun_visibility, SUNSKY_SUN_VISIBILITY_RAYS);
    let library = sunsky_render::photo::PhotoRequest {
        config: sunsky_render::renderer::RenderConfig {
            shadow_res: 512,
            ref_shadow_res: 512,
            ..sunsky_render::photo::PhotoRequest::default().config
        },
        lights: 64,
        footprint: sunsky_render::photo::Footprint::Samples(1),
        bounce: sunsky_render::photo::BounceSettings {
            bounces: sunsky_render::photo::Bounces::Fixed(0),
            coarse_check: false,
            ..Default::default()
        },
        sky: sunsky_render::photo::sky_choice::SkyArg::Model(sunsky_model::sky::SkyModel::HosekWilkie {
            turbidity: 3.0,
        }),
        sun_search: Some(sunsky_render::sun_search::SunSearchMode::Refine),
        estimate: Default::default(),
        cache: None,
        response: Default::default(),
        material_gains: false,
        shared_gains: None,
        pose_search: false,
        // An engine's image is linear: no response to choose.
        calibrate: Some(sunsky_render::photo::AutoCalibrate { response: false, materials: true, pose: true }),
        keep_response_samples: false,
    };
    let want = library.estimate(&core, &scene, &photo, &mut |_| {}).expect("the library's estimate");
    let mut rgb: Vec<f32> = photo.radiance.iter().flatten().copied().collect();
    let image = SunskyImage {
        data: rgb.as_mut_ptr().cast(),
        width: w,
        height: h,
        stride_bytes: w as usize * 12,
        format: SUNSKY_FORMAT_RGB32F,
    };
    // SAFETY: every pointer is null or points to a live local of the documented size; the
    // image's rows lie inside `rgb`; handles come from the ABI.
    unsafe {
        let ctx = new_context();
        let sc = load_wall_holes();
        let mut out = std::mem::MaybeUninit::<SunskyPhotoEstimate>::uninit();
        let call =
            |r: &SunskyPhotoRequest, out: *mut SunskyPhotoEstimate| sunsky_photo_estimate(ctx, sc, r, &image, out);
        for (bad, needle) in [
            (SunskyPhotoRequest { sky: 9, ..request }, "request.sky 9"),
            (SunskyPhotoRequest { sun_search: 7, ..request }, "request.sun_search 7"),
            (SunskyPhotoRequest { turbidity: 0.5, ..request }, "request.turbidity"),
            (SunskyPhotoRequest { lights: 0, ..request }, "request.lights"),
            (SunskyPhotoRequest { shadow_res: 8, ..request }, "request.shadow_res"),
            (SunskyPhotoRequest { coarse_check: 2, ..request }, "request.coarse_check"),
            (SunskyPhotoRequest { calibrate: 5, ..request }, "request.calibrate 5"),
            (SunskyPhotoRequest { material_gains: 2, ..request }, "request.material_gains 2"),
            (SunskyPhotoRequest { pose_search: -1, ..request }, "request.pose_search -1"),
            (SunskyPhotoRequest { sun_visibility: 2, ..request }, "request.sun_visibility 2"),
            (SunskyPhotoRequest { response: 7, ..request }, "request.response 7"),
        ] {
            assert_eq!(call(&bad, out.as_mut_ptr()), SUNSKY_ERROR_INVALID_ARGUMENT, "{needle}");
            assert!(last_error().contains(needle), "{needle}: {}", last_error());
        }
        assert_eq!(
            sunsky_photo_estimate(ctx, sc, &request, std::ptr::null(), out.as_mut_ptr()),
            SUNSKY_ERROR_NULL_POINTER
        );
        assert_eq!(call(&request, out.as_mut_ptr()), SUNSKY_OK, "{}", last_error());
        let got = out.assume_init();
        let f = |v: Option<f64>| v.map_or(f32::NAN, |x| x as f32);
        for k in 0..3 {
            assert_eq!(got.estimate.la[k].to_bits(), f(want.estimate.channels[k].la).to_bits(), "La {k}");
            assert_eq!(got.estimate.ld[k].to_bits(), f(want.estimate.channels[k].ld).to_bits(), "Ld {k}");
        }
        assert_eq!(got.sun_direction, want.scene.sun_direction.to_array(), "the sun the estimate used");
        assert_eq!((got.sky, got.turbidity, got.bounces, got.footprint), (SUNSKY_SKY_HOSEK_WILKIE, 3.0, 0, 1));
        let search = want.sun_search.as_ref().expect("a sun search ran");
        assert_eq!(got.sun_determined, search.determined as i32);
        // The calibrations `auto` made, and the camera used: as the library's.
        let pose = want.pose.as_ref().filter(|p| p.determined);
        let calibrated = if want.materials.is_some() { SUNSKY_CALIBRATED_MATERIALS } else { 0 }
            | if pose.is_some() { SUNSKY_CALIBRATED_POSE } else { 0 };
        assert_eq!(got.calibrated, calibrated, "{:?}", want.calibration.as_ref().map(|c| c.line()));
        assert_eq!(got.camera_position, want.scene.camera.position.to_array());
        assert_eq!(got.camera_look_at, want.scene.camera.look_at.to_array());
        assert_eq!(got.camera_correction_deg, pose.map_or(0.0, |p| p.angle_deg as f32));
        assert!(got.sun_determined == 1, "the photo's own sun is there to find: {search:?}");
        let off = glam::Vec3::from(got.sun_direction).angle_between(scene.sun_direction).to_degrees();
        assert!(off < 1.0, "found {off:.2} degrees from the sun the photo was rendered under");
        assert!(got.sun_uncertainty_deg.is_finite() && got.sun_uncertainty_deg < 3.0, "{got:?}");
        close_clean(ctx, sc);
    }
    sunsky_testkit::assert_clean(&core);
}

/// A camera's codes through the ABI (`request.response`): sunsky's own view of wall_holes
/// exposed to a mean of 0.18 and encoded to 8 bits. Through the sRGB curve (`_SRGB`, no
/// calibration) the light is the exposed truth's; through a gamma-2.6 camera (`_AUTO`) the
/// response is fitted and said so (`SUNSKY_CALIBRATED_RESPONSE`), the light right up to one
/// common gain, and the composite comes back as codes in the photo's tone, every pixel the object
/// cannot affect bit for bit the caller's. Values outside [0, 1] are no codes: refused by name.
#[test]
fn a_cameras_codes_through_the_abi() {
    let (w, h) = (96u32, 72u32);
    let scene = sunsky_testkit::shipped("wall_holes");
    let core = sunsky_testkit::core();
    let (cap, photo) = sunsky_testkit::own_photo(&core, &scene, w, h);
    let lit: Vec<f64> = photo.radiance.iter().flatten().filter(|v| **v > 0.0).map(|&v| v as f64).collect();
    let exposure = 0.18 / (lit.iter().sum::<f64>() / lit.len() as f64);
    let codes = |curve: &str| -> Vec<f32> {
        let code = |v: f32| sunsky_model::response::tone::forward(curve, v as f64 * exposure).unwrap();
        photo
            .radiance
            .iter()
            .flat_map(|p| [p[0], p[1], p[2], 7.0])
            .enumerate()
            .map(|(i, v)| if i % 4 == 3 { v } else { ((code(v) * 255.0).round() / 255.0) as f32 })
            .collect()
    };
    let request = SunskyPhotoRequest {
        lights: 64,
        shadow_res: 512,
        footprint: 1,
        bounces: 0,
        coarse_check: 0,
        calibrate: SUNSKY_CALIBRATE_NONE,
        ..sunsky_photo_request_default()
    };
    let truth = (scene.light.la, scene.light.ld);
    // SAFETY: every pointer is null or points to a live local of the documented size; the
    // images' rows lie inside their vectors, which are writable; handles come from the ABI.
    unsafe {
        let ctx = new_context();
        let sc = load_wall_holes();
        let image = |data: &mut Vec<f32>| rgba_image(data, w, h);
        let mut out = std::mem::MaybeUninit::<SunskyPhotoEstimate>::uninit();
        let estimate = |r: &SunskyPhotoRequest, data: &mut Vec<f32>| {
            let mut out = std::mem::MaybeUninit::<SunskyPhotoEstimate>::uninit();
            let status = sunsky_photo_estimate(ctx, sc, r, &image(data), out.as_mut_ptr());
            assert_eq!(status, SUNSKY_OK, "{}", last_error());
            out.assume_init()
        };
        // Through the sRGB curve: the exposed light, within the 8 bits' error.
        let r = SunskyPhotoRequest { response: SUNSKY_RESPONSE_SRGB, ..request };
        let got = estimate(&r, &mut codes("srgb"));
        for k in 0..3 {
            let (la, ld) = (got.estimate.la[k] as f64 / exposure, got.estimate.ld[k] as f64 / exposure);
            assert!((la / truth.0[k] as f64 - 1.0).abs() < 0.03, "La {k}: {la} against {}", truth.0[k]);
            assert!((ld / truth.1[k] as f64 - 1.0).abs() < 0.03, "Ld {k}: {ld} against {}", truth.1[k]);
        }
        assert_eq!(got.calibrated, 0, "no calibration asked for");
        // Through a gamma-2.6 camera, the response fitted.
        let mut gamma = codes("gamma2.6");
        let before = gamma.clone();
        let r = SunskyPhotoRequest { response: SUNSKY_RESPONSE_AUTO, ..request };
        let got = estimate(&r, &mut gamma);
        assert_eq!(got.calibrated, SUNSKY_CALIBRATED_RESPONSE);
        let la = got.estimate.la.map(|x| Some(x as f64));
        let ld = got.estimate.ld.map(|x| Some(x as f64));
        let worst = sunsky_testkit::worst_after_gain(la, ld, truth.0, truth.1);
        eprintln!("gamma 2.6 through the ABI, the response fitted: {:.2} % after one common gain", 100.0 * worst);
        assert!(worst < 0.03, "{:.2} % off", 100.0 * worst);
        // The composite, in the photo's tone.
        let spot = scene.object_spot();
        let at: [f32; 3] = spot.position.into();
        let albedo = [0.8f32; 3];
        let status = sunsky_photo_composite(
            ctx,
            sc,
            &r,
            &image(&mut gamma),
            at.as_ptr(),
            spot.radius,
            albedo.as_ptr(),
            out.as_mut_ptr(),
        );
        assert_eq!(status, SUNSKY_OK, "{}", last_error());
        let mut changed = 0;
        for i in 0..(w * h) as usize {
            assert_eq!(gamma[4 * i + 3], 7.0, "alpha is the caller's");
            assert!(
                (0..3).all(|k| (0.0..=1.0).contains(&gamma[4 * i + k])),
                "pixel {i} is no code: {:?}",
                &gamma[4 * i..4 * i + 3]
            );
            let same = (0..3).all(|k| gamma[4 * i + k].to_bits() == before[4 * i + k].to_bits());
            if cap.normal[i] == [0.0; 3] {
                assert!(same, "background pixel {i} changed");
            }
            changed += (!same) as usize;
        }
        assert!(changed > 50, "the object changed only {changed} pixels");
        // No code: refused, naming the image and the field.
        let mut wrong = codes("srgb");
        wrong[5] = 1.5;
        assert_eq!(
            sunsky_photo_estimate(ctx, sc, &r, &image(&mut wrong), out.as_mut_ptr()),
            SUNSKY_ERROR_INVALID_ARGUMENT
        );
        assert!(
            last_error().contains("image: 1.5 is not a display code") && last_error().contains("request.response"),
            "{}",
            last_error()
        );
        wrong[5] = f32::NAN;
        assert_eq!(
            sunsky_photo_estimate(ctx, sc, &r, &image(&mut wrong), out.as_mut_ptr()),
            SUNSKY_ERROR_INVALID_ARGUMENT
        );
        close_clean(ctx, sc);
    }
    sunsky_testkit::assert_clean(&core);
}
