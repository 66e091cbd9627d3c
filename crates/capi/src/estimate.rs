//! The estimator on the host's own textures (`sunsky_estimate`), and the C view of an
//! estimate (`SunskyEstimate`, with its engine light).

use crate::image::{finite3, read_image, rgb, SunskyImage};
use crate::status::{fail, guard, Fail, SUNSKY_ERROR_INVALID_ARGUMENT, SUNSKY_ERROR_NULL_POINTER};
use sunsky_model::engine_light::EngineLight;
use sunsky_model::estimator::{estimate, EstimateInput, EstimateOptions, Method};
use sunsky_render::frame_loop::EstimateRecord;

/// Status of an estimate: every term estimated and trustworthy.
pub const SUNSKY_ESTIMATE_OK: i32 = 0;
/// Every term estimated, but a standard error is large or the model does not explain the image.
pub const SUNSKY_ESTIMATE_UNCERTAIN: i32 = 1;
/// Some term is not identifiable from the data (it reads NaN).
pub const SUNSKY_ESTIMATE_DEGENERATE: i32 = 2;

/// Inputs of `sunsky_estimate`: the digital view (albedo, world normals (0,0,0) on background,
/// sun shadow s, sky visibility c) and the camera view (radiance), all of one size.
#[repr(C)]
pub struct SunskyEstimateInput {
    pub albedo: SunskyImage,
    pub normal: SunskyImage,
    pub sun_shadow: SunskyImage,
    pub sky_visibility: SunskyImage,
    pub radiance: SunskyImage,
    /// Unit vector towards the sun, world space.
    pub sun_direction: [f32; 3],
    /// The world's up (normally 0, 1, 0).
    pub up: [f32; 3],
    /// 1: robust (IRLS, the default of the command line); 0: plain least squares.
    pub robust: i32,
}

/// The light in AR engines' terms (see `engine_light` and docs/embedding.md).
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct SunskyEngineLight {
    /// Unit vector towards the main (sun) light.
    pub direction: [f32; 3],
    /// Ld: linear RGB irradiance at normal incidence.
    pub intensity: [f32; 3],
    /// The sky's radiance, 9 SH coefficients x RGB, interleaved (`sh[3 * i + channel]`).
    pub sh: [f32; 27],
}

/// An estimate: NaN where a term was not identifiable.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct SunskyEstimate {
    pub la: [f32; 3],
    pub ld: [f32; 3],
    pub la_stderr: [f32; 3],
    pub ld_stderr: [f32; 3],
    /// `SUNSKY_ESTIMATE_OK`, `_UNCERTAIN` or `_DEGENERATE`.
    pub status: i32,
    /// Usable pixels.
    pub pixels: u32,
    /// The same light for engines (terms not estimated as 0).
    pub light: SunskyEngineLight,
}

/// Estimates La and Ld from the host's textures (no context needed: the estimator runs on the
/// CPU). Non-finite pixels are skipped, as the estimator does; everything it cannot determine
/// comes back as NaN with status `SUNSKY_ESTIMATE_DEGENERATE`, not as an error.
///
/// # Safety
/// `input` is null or valid, its images' `data` readable for `height * stride_bytes` bytes;
/// `out` is null or writable.
#[no_mangle]
pub unsafe extern "C" fn sunsky_estimate(input: *const SunskyEstimateInput, out: *mut SunskyEstimate) -> i32 {
    guard(|| {
        let Some(inp) = input.as_ref() else { return fail(SUNSKY_ERROR_NULL_POINTER, "input is null") };
        if out.is_null() {
            return fail(SUNSKY_ERROR_NULL_POINTER, "out is null");
        }
        let (w, h) = (inp.albedo.width, inp.albedo.height);
        if w == 0 || h == 0 || w > 16384 || h > 16384 {
            return fail(SUNSKY_ERROR_INVALID_ARGUMENT, format!("albedo: {w}x{h}: each side must be within 1..=16384"));
        }
        finite3("sun_direction", inp.sun_direction)?;
        finite3("up", inp.up)?;
        let method = method(inp.robust)?;
        let albedo = rgb(&read_image("albedo", &inp.albedo, w, h, 3)?);
        let normal = rgb(&read_image("normal", &inp.normal, w, h, 3)?);
        let sun_shadow = read_image("sun_shadow", &inp.sun_shadow, w, h, 1)?;
        let sky_visibility = read_image("sky_visibility", &inp.sky_visibility, w, h, 1)?;
        let radiance = rgb(&read_image("radiance", &inp.radiance, w, h, 3)?);
        let ei = EstimateInput {
            width: w,
            height: h,
            albedo: &albedo,
            normal: &normal,
            sun_shadow: &sun_shadow,
            sky_visibility: &sky_visibility,
            radiance: &radiance,
            depth: None,
            terms: None,
            sun_direction: inp.sun_direction,
            up: inp.up,
        };
        let est = estimate(&ei, &EstimateOptions { method, ..Default::default() })
            .map_err(|e| Fail(SUNSKY_ERROR_INVALID_ARGUMENT, e.to_string()))?;
        *out = c_estimate(&est, inp.sun_direction.into(), inp.up.into());
        Ok(())
    })
}

/// The solver of a `robust` argument: 1 IRLS, 0 plain least squares.
pub(crate) fn method(robust: i32) -> Result<Method, Fail> {
    match robust {
        0 => Ok(Method::Plain),
        1 => Ok(Method::Robust),
        _ => fail(SUNSKY_ERROR_INVALID_ARGUMENT, format!("robust {robust}: must be 0 or 1")),
    }
}

/// The C view of an estimate (NaN where a term was not estimated, 0 in the engine light).
pub(crate) fn c_estimate(est: &sunsky_model::estimator::Estimate, sun: glam::Vec3, up: glam::Vec3) -> SunskyEstimate {
    c_record(&EstimateRecord::new(0, est), sun, up)
}

/// The C view of an estimate record.
pub(crate) fn c_record(e: &EstimateRecord, sun: glam::Vec3, up: glam::Vec3) -> SunskyEstimate {
    c_record_sky(e, sun, up, None)
}

/// The C view of an estimate record whose model has the sky of SH `sky_sh` at unit La
/// (`engine_light::unit_sky_sh`; None: uniform), which its engine light's SH holds.
pub(crate) fn c_record_sky(
    e: &EstimateRecord,
    sun: glam::Vec3,
    up: glam::Vec3,
    sky_sh: Option<&[f32; 27]>,
) -> SunskyEstimate {
    let f = |v: [f64; 3]| v.map(|x| x as f32);
    let (la, ld) = (f(e.light.la), f(e.light.ld));
    let zero = |v: [f32; 3]| v.map(|x| if x.is_finite() { x } else { 0.0 });
    let light = EngineLight::with_unit_sky(zero(la), zero(ld), sun, up, sky_sh);
    SunskyEstimate {
        la,
        ld,
        la_stderr: f(e.la_stderr),
        ld_stderr: f(e.ld_stderr),
        status: match e.status {
            "ok" => SUNSKY_ESTIMATE_OK,
            "uncertain" => SUNSKY_ESTIMATE_UNCERTAIN,
            _ => SUNSKY_ESTIMATE_DEGENERATE,
        },
        pixels: e.pixels.min(u32::MAX as usize) as u32,
        light: SunskyEngineLight { direction: light.direction, intensity: light.intensity, sh: light.sh },
    }
}
