//! Photo mode through the C ABI: the light of the host's photo of a scene's twin
//! (`sunsky_photo_estimate`), and a sphere inserted into it (`sunsky_photo_composite`). Both
//! take one `SunskyPhotoRequest`, the C face of `sunsky_render::photo::PhotoRequest`, which the
//! command line fills too: the same sun search, sky choice, bounce light and checks.

use crate::capture::{render_error, SunskyScene};
use crate::context::SunskyContext;
use crate::estimate::{c_record_sky, method, SunskyEstimate};
use crate::handles::{handle, Kind};
use crate::image::{read_image, rgb, write_rgb, SunskyImage, SUNSKY_FORMAT_RGBA32F};
use crate::status::{fail, guard, Fail, SUNSKY_ERROR_INVALID_ARGUMENT, SUNSKY_ERROR_NULL_POINTER, SUNSKY_ERROR_RENDER};
use sunsky_io::photo::Photo;
use sunsky_model::estimator::EstimateOptions;
use sunsky_model::sky::SkyModel;
use sunsky_render::frame_loop::EstimateRecord;
use sunsky_render::photo::sky_choice::SkyArg;
use sunsky_render::photo::{
    AutoCalibrate, BounceSettings, Bounces, Footprint, PhotoObject, PhotoRequest, PoseSearchResult, ResponseArg,
    MAX_FOOTPRINT,
};
use sunsky_render::renderer::SunVisibility;
use sunsky_render::sun_search::{SunSearchMode, SunSearchResult};

/// The sky's shape: the scene file's `[sky] model`.
pub const SUNSKY_SKY_SCENE: u32 = 0;
/// Chosen by held-out residual among the uniform sky and Hosek-Wilkie skies (`--sky auto`).
pub const SUNSKY_SKY_AUTO: u32 = 1;
/// The uniform sky.
pub const SUNSKY_SKY_UNIFORM: u32 = 2;
/// The Hosek-Wilkie clear sky at `turbidity`.
pub const SUNSKY_SKY_HOSEK_WILKIE: u32 = 3;

/// No sun search: the scene's sun.
pub const SUNSKY_SUN_SEARCH_NONE: u32 = 0;
/// Correct the scene's sun within a 20-degree cone (a clock or heading error).
pub const SUNSKY_SUN_SEARCH_REFINE: u32 = 1;
/// Search the whole sky.
pub const SUNSKY_SUN_SEARCH_SCRATCH: u32 = 2;

/// The image is linear radiance (RGB32F or RGBA32F), as an engine's HDR target holds it.
pub const SUNSKY_RESPONSE_LINEAR: u32 = 0;
/// The image holds a camera's display codes in [0, 1] (a phone's or a camera's 8-bit frame,
/// divided by 255), read through the sRGB curve; with `SUNSKY_CALIBRATE_AUTO` the camera's own
/// response is fitted where a held-out test says the photo needs it (as `--response srgb`).
pub const SUNSKY_RESPONSE_SRGB: u32 = 1;
/// Display codes in [0, 1], the camera's response always fitted with the light (as
/// `--response auto`).
pub const SUNSKY_RESPONSE_AUTO: u32 = 2;

/// `SunskyPhotoRequest::sun_visibility`: the digital view's sun visibility by a shadow ray
/// per sample against the twin's triangles, the shadows a camera sees (as `--sun-visibility
/// rays`, the default).
pub const SUNSKY_SUN_VISIBILITY_RAYS: u32 = 0;
/// The sun's shadow map, as sunsky's own camera view has it: for images sunsky rendered (as
/// `--sun-visibility shadow-map`).
pub const SUNSKY_SUN_VISIBILITY_SHADOW_MAP: u32 = 1;

/// Only the calibrations asked for by `material_gains` and `pose_search`.
pub const SUNSKY_CALIBRATE_NONE: i32 = 0;
/// As `--calibrate auto`: the materials' colours and the camera's pose (whichever is not asked
/// for already), and for `SUNSKY_RESPONSE_SRGB` the camera's response, each made only where a
/// held-out test over image tiles says the photo needs it.
pub const SUNSKY_CALIBRATE_AUTO: i32 = 1;

/// `SunskyPhotoEstimate::calibrated`: the materials' colour gains were fitted with the light.
pub const SUNSKY_CALIBRATED_MATERIALS: u32 = 1;
/// `SunskyPhotoEstimate::calibrated`: the scene's camera was corrected to the photo's.
pub const SUNSKY_CALIBRATED_POSE: u32 = 2;
/// `SunskyPhotoEstimate::calibrated`: the camera's response was fitted with the light (the
/// light is then known up to the photo's exposure: one common gain).
pub const SUNSKY_CALIBRATED_RESPONSE: u32 = 4;

/// What photo mode is asked to do (`sunsky_photo_request_default` gives the command line's
/// defaults). The photo's width and height are the image's.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct SunskyPhotoRequest {
    /// Hemisphere lights of the digital view, 1..=8192.
    pub lights: u32,
    /// Shadow-map resolution of the digital view, 16..=8192.
    pub shadow_res: u32,
    /// Samples per side of a photo pixel in the digital view: 0 auto (as `--footprint auto`,
    /// right for photographs), 1 one pixel-centre sample (for point-sampled images), at most 8.
    pub footprint: u32,
    /// Bounces of light off the twin in the model: -1 auto (chosen by held-out residual), 0
    /// none (checked against), 1..=8 that many.
    pub bounces: i32,
    /// `SUNSKY_SKY_SCENE`, `_AUTO`, `_UNIFORM` or `_HOSEK_WILKIE`.
    pub sky: u32,
    /// The Hosek-Wilkie sky's turbidity, 1..=10 (read for `SUNSKY_SKY_HOSEK_WILKIE` only).
    pub turbidity: f32,
    /// `SUNSKY_SUN_SEARCH_NONE`, `_REFINE` or `_SCRATCH`.
    pub sun_search: u32,
    /// 1: robust (IRLS); 0: plain least squares.
    pub robust: i32,
    /// 1: the discretization check (a second digital view with every discretization halved;
    /// its difference joins the standard errors); 0: off.
    pub coarse_check: i32,
    /// `SUNSKY_CALIBRATE_AUTO` or `_NONE`.
    pub calibrate: i32,
    /// 1: fit a colour gain per material and channel with the light (`--material-gains`).
    pub material_gains: i32,
    /// 1: correct the scene's camera to the photo's first (`--pose-search`), from a camera
    /// within a few degrees and some decimetres.
    pub pose_search: i32,
    /// What the image holds: `SUNSKY_RESPONSE_LINEAR` (radiance), `_SRGB` or `_AUTO` (a
    /// camera's codes in [0, 1]; `sunsky_photo_composite` then writes the composite back in
    /// the photo's own tone, through the curve it was read with).
    pub response: u32,
    /// `SUNSKY_SUN_VISIBILITY_RAYS` or `_SHADOW_MAP`.
    pub sun_visibility: u32,
}

/// What a photo's estimate found, beside the estimate.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct SunskyPhotoEstimate {
    /// La, Ld, their standard errors, the status and the engine light (at the sun used).
    pub estimate: SunskyEstimate,
    /// Bounces of light off the twin in the model fitted.
    pub bounces: u32,
    /// Samples per side of a photo pixel the digital view took.
    pub footprint: u32,
    /// The sun the estimate used (unit, towards it): the scene's, or the one the search found.
    pub sun_direction: [f32; 3],
    /// 1 when a sun search ran and the shadows determined the sun; 0 otherwise.
    pub sun_determined: i32,
    /// The found sun's uncertainty (one standard deviation, degrees; NaN where not determined
    /// or not searched).
    pub sun_uncertainty_deg: f32,
    /// The sky's shape the model took: `SUNSKY_SKY_UNIFORM` or `SUNSKY_SKY_HOSEK_WILKIE`.
    pub sky: u32,
    /// The Hosek-Wilkie sky's turbidity (0 for the uniform sky).
    pub turbidity: f32,
    /// The calibrations made: `SUNSKY_CALIBRATED_MATERIALS` | `_POSE` | `_RESPONSE` (0: none).
    pub calibrated: u32,
    /// The camera the estimate used (the scene's, or the one the pose search found): its
    /// position, the point it looks at and its up vector, as a scene file's `[camera]`.
    pub camera_position: [f32; 3],
    pub camera_look_at: [f32; 3],
    pub camera_up: [f32; 3],
    /// How far that camera is from the scene's: degrees of rotation and scene units (0 where
    /// the pose was not corrected).
    pub camera_correction_deg: f32,
    pub camera_correction_distance: f32,
}

/// The command line's defaults: 256 lights, 1024-texel maps, footprint, bounces and sky as
/// `auto`, `auto` and the scene file's, no sun search, a robust fit, the discretization check on,
/// calibrations as `--calibrate auto`, a linear image, the sun visibility by shadow rays.
#[no_mangle]
pub extern "C" fn sunsky_photo_request_default() -> SunskyPhotoRequest {
    let d = PhotoRequest::default();
    SunskyPhotoRequest {
        lights: d.lights,
        shadow_res: d.config.shadow_res,
        footprint: 0,
        bounces: -1,
        sky: SUNSKY_SKY_SCENE,
        turbidity: 3.0,
        sun_search: SUNSKY_SUN_SEARCH_NONE,
        robust: 1,
        coarse_check: 1,
        calibrate: SUNSKY_CALIBRATE_AUTO,
        material_gains: 0,
        pose_search: 0,
        response: SUNSKY_RESPONSE_LINEAR,
        sun_visibility: match d.config.sun_visibility {
            SunVisibility::Rays => SUNSKY_SUN_VISIBILITY_RAYS,
            SunVisibility::ShadowMap => SUNSKY_SUN_VISIBILITY_SHADOW_MAP,
        },
    }
}

fn bad<T>(msg: String) -> Result<T, Fail> {
    fail(SUNSKY_ERROR_INVALID_ARGUMENT, msg)
}

/// The library's request from the C one, every field checked and named (`request.lights`).
fn request(r: &SunskyPhotoRequest) -> Result<PhotoRequest, Fail> {
    let d = PhotoRequest::default();
    let footprint = match r.footprint {
        0 => Footprint::Auto,
        k @ 1..=MAX_FOOTPRINT => Footprint::Samples(k),
        k => return bad(format!("request.footprint {k}: must be 0 (auto) or 1..={MAX_FOOTPRINT}")),
    };
    let bounces = match r.bounces {
        -1 => Bounces::Auto,
        k @ 0..=8 => Bounces::Fixed(k as u32),
        k => return bad(format!("request.bounces {k}: must be -1 (auto), 0 (none) or 1..=8")),
    };
    let sky = match r.sky {
        SUNSKY_SKY_SCENE => SkyArg::Scene,
        SUNSKY_SKY_AUTO => SkyArg::Auto,
        SUNSKY_SKY_UNIFORM => SkyArg::Model(SkyModel::Uniform),
        SUNSKY_SKY_HOSEK_WILKIE => SkyArg::Model(
            SkyModel::hosek_wilkie(r.turbidity)
                .map_err(|e| Fail(SUNSKY_ERROR_INVALID_ARGUMENT, format!("request.turbidity: {e}")))?,
        ),
        s => {
            return bad(format!(
                "request.sky {s}: must be SUNSKY_SKY_SCENE (0), _AUTO (1), _UNIFORM (2) or _HOSEK_WILKIE (3)"
            ))
        }
    };
    let sun_search = match r.sun_search {
        SUNSKY_SUN_SEARCH_NONE => None,
        SUNSKY_SUN_SEARCH_REFINE => Some(SunSearchMode::Refine),
        SUNSKY_SUN_SEARCH_SCRATCH => Some(SunSearchMode::Scratch),
        s => {
            return bad(format!(
                "request.sun_search {s}: must be SUNSKY_SUN_SEARCH_NONE (0), _REFINE (1) or _SCRATCH (2)"
            ))
        }
    };
    if !(0..=1).contains(&r.coarse_check) {
        return bad(format!("request.coarse_check {}: must be 0 or 1", r.coarse_check));
    }
    let method = method(r.robust).map_err(|Fail(c, m)| Fail(c, format!("request.{m}")))?;
    let flag = |name: &str, v: i32| match v {
        0 | 1 => Ok(v == 1),
        v => bad(format!("request.{name} {v}: must be 0 or 1")),
    };
    let (material_gains, pose_search) =
        (flag("material_gains", r.material_gains)?, flag("pose_search", r.pose_search)?);
    let response = match r.response {
        // As before the field: a linear image has no codes for a curve to read.
        SUNSKY_RESPONSE_LINEAR => ResponseArg::default(),
        SUNSKY_RESPONSE_SRGB => ResponseArg::Srgb,
        SUNSKY_RESPONSE_AUTO => ResponseArg::Auto,
        v => return bad(format!("request.response {v}: must be SUNSKY_RESPONSE_LINEAR (0), _SRGB (1) or _AUTO (2)")),
    };
    let calibrate = match r.calibrate {
        SUNSKY_CALIBRATE_NONE => None,
        SUNSKY_CALIBRATE_AUTO => Some(AutoCalibrate {
            response: r.response == SUNSKY_RESPONSE_SRGB,
            materials: !material_gains,
            pose: !pose_search,
        }),
        v => return bad(format!("request.calibrate {v}: must be SUNSKY_CALIBRATE_NONE (0) or _AUTO (1)")),
    };
    let sun_visibility = match r.sun_visibility {
        SUNSKY_SUN_VISIBILITY_RAYS => SunVisibility::Rays,
        SUNSKY_SUN_VISIBILITY_SHADOW_MAP => SunVisibility::ShadowMap,
        v => {
            return bad(format!(
                "request.sun_visibility {v}: must be SUNSKY_SUN_VISIBILITY_RAYS (0) or _SHADOW_MAP (1)"
            ))
        }
    };
    Ok(PhotoRequest {
        config: sunsky_render::renderer::RenderConfig {
            shadow_res: r.shadow_res,
            ref_shadow_res: r.shadow_res,
            sun_visibility,
            ..d.config
        },
        lights: r.lights,
        footprint,
        bounce: BounceSettings { bounces, coarse_check: r.coarse_check == 1, ..BounceSettings::default() },
        sky,
        sun_search,
        estimate: EstimateOptions { method, ..Default::default() },
        // The C ABI keeps no files between calls: an engine holds its own state.
        cache: None,
        response,
        material_gains,
        shared_gains: None,
        pose_search,
        calibrate,
        // One photo a call: no curve is shared, so its samples are not kept.
        keep_response_samples: false,
    })
}

/// A request's settings error as C names the field (`request.lights: ...`).
fn request_fail(e: &sunsky_io::settings::SettingError) -> Fail {
    let field = match e.field {
        "shadow_res" | "ref_shadow_res" => "request.shadow_res".to_string(),
        "width" | "height" | "photo" => "image".to_string(),
        f => format!("request.{f}"),
    };
    Fail(SUNSKY_ERROR_INVALID_ARGUMENT, format!("{field}: {e}"))
}

/// The arguments both calls take, checked: the handles, the request and the photo.
unsafe fn photo_args<'a>(
    ctx: *mut SunskyContext,
    scene: *mut SunskyScene,
    request_: *const SunskyPhotoRequest,
    image: *const SunskyImage,
) -> Result<(&'a SunskyContext, &'a SunskyScene, PhotoRequest, Photo), Fail> {
    let c = handle(ctx, Kind::Context, "ctx")?;
    let sc = handle(scene, Kind::Scene, "scene")?;
    let Some(r) = request_.as_ref() else { return fail(SUNSKY_ERROR_NULL_POINTER, "request is null") };
    let req = request(r)?;
    let Some(img) = image.as_ref() else { return fail(SUNSKY_ERROR_NULL_POINTER, "image is null") };
    let values = rgb(&read_image("image", img, img.width, img.height, 3)?);
    let photo = if r.response == SUNSKY_RESPONSE_LINEAR {
        Photo::linear(img.width, img.height, values)
    } else {
        // A camera's codes: 0 and 1 are clipped, anything outside is no code.
        if let Some(v) = values.iter().flatten().find(|v| !(0.0..=1.0).contains(*v)) {
            return bad(format!(
                "image: {v} is not a display code in [0, 1] (request.response says the image holds a camera's codes; SUNSKY_RESPONSE_LINEAR for radiance)"
            ));
        }
        Photo { kind: "codes", ..Photo::from_codes(img.width, img.height, values, 1.0) }
    };
    req.config_for(&photo).map_err(|e| request_fail(&e))?;
    Ok((c, sc, req, photo))
}

/// The C view of a photo estimate: the estimate record with its engine light at the sun and
/// sky it used (`sky`), and what the sun search found.
fn c_photo_estimate(
    estimate: &sunsky_model::estimator::Estimate,
    bounces: usize,
    footprint: u32,
    sun: glam::Vec3,
    sky_model: SkyModel,
    search: Option<&SunSearchResult>,
    placed: &Placed,
) -> SunskyPhotoEstimate {
    let sh = sunsky_model::engine_light::unit_sky_sh(sky_model, sun);
    let estimate = c_record_sky(&EstimateRecord::new(0, estimate), sun, glam::Vec3::Y, sh.as_ref());
    let (sky, turbidity) = match sky_model {
        SkyModel::Uniform => (SUNSKY_SKY_UNIFORM, 0.0),
        SkyModel::HosekWilkie { turbidity } => (SUNSKY_SKY_HOSEK_WILKIE, turbidity),
    };
    SunskyPhotoEstimate {
        estimate,
        bounces: bounces as u32,
        footprint,
        sun_direction: sun.into(),
        sun_determined: search.is_some_and(|s| s.determined) as i32,
        sun_uncertainty_deg: search.and_then(|s| s.uncertainty_deg).map_or(f32::NAN, |u| u as f32),
        sky,
        turbidity,
        calibrated: placed.calibrated,
        camera_position: placed.camera.position.into(),
        camera_look_at: placed.camera.look_at.into(),
        camera_up: placed.camera.up.into(),
        camera_correction_deg: placed.correction.0 as f32,
        camera_correction_distance: placed.correction.1 as f32,
    }
}

/// The calibrations an estimate made and the camera it used.
struct Placed {
    calibrated: u32,
    camera: sunsky_io::scene::Camera,
    correction: (f64, f64),
}

impl Placed {
    /// From the materials' fit and the response's (whether made), the pose search (where it
    /// ran) and the scene's camera.
    fn new(
        materials: bool,
        response: Option<&sunsky_render::photo::ResponseReport>,
        pose: Option<&PoseSearchResult>,
        scene: &sunsky_io::scene::Camera,
    ) -> Placed {
        let corrected = pose.filter(|p| p.determined);
        let camera = corrected.map_or(*scene, |p| p.camera(scene.fov_y_deg));
        let calibrated = if materials { SUNSKY_CALIBRATED_MATERIALS } else { 0 }
            | if corrected.is_some() { SUNSKY_CALIBRATED_POSE } else { 0 }
            | if response.is_some_and(|r| r.own_fit.is_some()) { SUNSKY_CALIBRATED_RESPONSE } else { 0 };
        Placed { calibrated, camera, correction: corrected.map_or((0.0, 0.0), |p| (p.angle_deg, p.distance)) }
    }
}

/// Photo mode's estimate: the light of `image`, the caller's photo of `scene` registered to its
/// camera (linear RGB32F or RGBA32F, rows from the top), written to `out`. The digital view is
/// rendered at the image's size; `request` says how (`SunskyPhotoRequest`: the sun search, the
/// sky's shape, bounce light, the footprint, the discretization check). Only pixels with twin
/// geometry are read. A sun the search cannot place leaves the scene's, and the status says so.
///
/// # Safety
/// Handles are null or live; `request` null or valid; `image` null or valid with `data`
/// readable for `height * stride_bytes` bytes; `out` null or writable.
#[no_mangle]
pub unsafe extern "C" fn sunsky_photo_estimate(
    ctx: *mut SunskyContext,
    scene: *mut SunskyScene,
    request_: *const SunskyPhotoRequest,
    image: *const SunskyImage,
    out: *mut SunskyPhotoEstimate,
) -> i32 {
    guard(|| {
        if out.is_null() {
            return fail(SUNSKY_ERROR_NULL_POINTER, "out is null");
        }
        let (c, sc, req, photo) = photo_args(ctx, scene, request_, image)?;
        let found = req.estimate(&c.core, &sc.scene, &photo, &mut |_| {}).map_err(render_error)?;
        let (sun, sky) = (found.scene.sun_direction, found.scene.sky);
        let placed =
            Placed::new(found.materials.is_some(), found.response.as_ref(), found.pose.as_ref(), &sc.scene.camera);
        let search = found.sun_search.as_ref();
        *out = c_photo_estimate(&found.estimate, found.bounces, found.footprint, sun, sky, search, &placed);
        Ok(())
    })
}

/// Photo mode's insertion: a sphere (centre `object_position`, `object_radius`, linear
/// `object_albedo`) inserted into `image`, the caller's photo of `scene`, in place: the light
/// is estimated as `sunsky_photo_estimate` does (and written to `out`), the sphere shaded with
/// it and its shadow composited over `image`'s RGB (alpha untouched). Every pixel the object
/// cannot affect keeps its bits. When the light cannot be determined the image is left as it
/// was and the call fails.
///
/// # Safety
/// Handles are null or live; `request` null or valid; `image` null or valid with `data`
/// readable and writable for `height * stride_bytes` bytes; `object_position`, `object_albedo`
/// null or 3 floats; `out` null or writable.
#[no_mangle]
pub unsafe extern "C" fn sunsky_photo_composite(
    ctx: *mut SunskyContext,
    scene: *mut SunskyScene,
    request_: *const SunskyPhotoRequest,
    image: *const SunskyImage,
    object_position: *const f32,
    object_radius: f32,
    object_albedo: *const f32,
    out: *mut SunskyPhotoEstimate,
) -> i32 {
    guard(|| {
        if object_position.is_null() || object_albedo.is_null() {
            return fail(SUNSKY_ERROR_NULL_POINTER, "object_position or object_albedo is null");
        }
        if out.is_null() {
            return fail(SUNSKY_ERROR_NULL_POINTER, "out is null");
        }
        let (c, sc, req, photo) = photo_args(ctx, scene, request_, image)?;
        // SAFETY: the caller promises 3 readable floats behind each.
        let at: [f32; 3] = std::slice::from_raw_parts(object_position, 3).try_into().expect("3 floats");
        // SAFETY: as above.
        let albedo: [f32; 3] = std::slice::from_raw_parts(object_albedo, 3).try_into().expect("3 floats");
        let object = PhotoObject {
            kind: sunsky_render::insert::ObjectKind::Sphere,
            at: glam::Vec3::from(at),
            radius: object_radius,
            albedo,
        };
        let config = req.config_for(&photo).map_err(|e| request_fail(&e))?;
        req.insert_settings(&object, &config).check().map_err(|e| match e.field {
            "at" | "radius" | "albedo" => Fail(
                SUNSKY_ERROR_INVALID_ARGUMENT,
                format!("object_{}: {}", if e.field == "at" { "position" } else { e.field }, e.message),
            ),
            _ => request_fail(&e),
        })?;
        let res = req.insert(&c.core, &sc.scene, &object, &photo, None, &mut |_| {}).map_err(render_error)?;
        if !res.inserted {
            // As documented: the image is left as it was and the call fails.
            return fail(
                SUNSKY_ERROR_RENDER,
                &format!("the light estimate is not determined ({})", res.metrics.reason.clone().unwrap_or_default()),
            );
        }
        let img = &*image;
        // A camera's codes get the composite in the photo's own tone; radiance gets radiance.
        let out_values = res.composite_tone.as_ref().unwrap_or(&res.composite);
        write_rgb(img, out_values, img.format == SUNSKY_FORMAT_RGBA32F);
        let m = &res.metrics;
        let placed = Placed::new(m.materials.is_some(), m.response.as_ref(), res.pose.as_ref(), &sc.scene.camera);
        *out = c_photo_estimate(
            &res.estimate,
            m.bounces as usize,
            m.footprint,
            res.sun_direction,
            res.sky,
            res.sun_search.as_ref(),
            &placed,
        );
        Ok(())
    })
}
