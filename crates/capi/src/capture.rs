//! Scenes (TOML files) and captures rendered from them, with their estimates; the render
//! settings every rendering call takes and how its errors are named.

use crate::context::SunskyContext;
use crate::estimate::{c_estimate, method, SunskyEstimate};
use crate::handles::{destroy, handle, register, Kind};
use crate::status::{
    fail, guard, Fail, SUNSKY_ERROR_INVALID_ARGUMENT, SUNSKY_ERROR_IO, SUNSKY_ERROR_NULL_POINTER, SUNSKY_ERROR_RENDER,
};
use std::ffi::{c_char, CStr};
use sunsky_io::settings::SettingError;
use sunsky_model::estimator::{estimate, EstimateOptions};

/// A scene (TOML, with its meshes and textures). Opaque.
pub struct SunskyScene {
    pub(crate) scene: sunsky_io::scene::Scene,
}

/// A rendered capture (digital view and camera view). Opaque.
pub struct SunskyCapture {
    capture: sunsky_io::capture::Capture,
}

/// How captures and the loop are rendered.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct SunskyRenderSettings {
    pub width: u32,
    pub height: u32,
    /// Hemisphere lights of the digital view (the estimate's model), 1..=8192.
    pub lights: u32,
    /// Hemisphere lights of the camera view, 1..=8192.
    pub ref_lights: u32,
    /// Shadow-map resolution of both views, 16..=8192.
    pub shadow_res: u32,
}

/// Settings that work on any device: 320 x 240, 64 lights, camera view 256, 512-texel maps.
#[no_mangle]
pub extern "C" fn sunsky_render_settings_default() -> SunskyRenderSettings {
    SunskyRenderSettings { width: 320, height: 240, lights: 64, ref_lights: 256, shadow_res: 512 }
}

/// A library check's error as C names the field: `settings.ref_lights: ...` for the render
/// settings' fields, the argument's own name otherwise.
pub(crate) fn setting_fail(e: &SettingError) -> Fail {
    let field = match e.field {
        "width" | "height" | "lights" | "ref_lights" => format!("settings.{}", e.field),
        // One shadow resolution serves both views here.
        "shadow_res" | "ref_shadow_res" => "settings.shadow_res".into(),
        // The scene's light and the loop's fixed choices are named as the library names them.
        f => f.to_string(),
    };
    Fail(SUNSKY_ERROR_INVALID_ARGUMENT, format!("{field}: {e}"))
}

pub(crate) unsafe fn settings(
    p: *const SunskyRenderSettings,
) -> Result<(SunskyRenderSettings, sunsky_render::renderer::RenderConfig), Fail> {
    let Some(&s) = p.as_ref() else { return fail(SUNSKY_ERROR_NULL_POINTER, "settings is null") };
    for (field, n) in [("lights", s.lights), ("ref_lights", s.ref_lights)] {
        sunsky_io::settings::lights(field, n).map_err(|e| setting_fail(&e))?;
    }
    let config = sunsky_render::renderer::RenderConfig {
        width: s.width,
        height: s.height,
        shadow_res: s.shadow_res,
        ref_shadow_res: s.shadow_res,
        ..Default::default()
    };
    config.check().map_err(|e| setting_fail(&e))?;
    Ok((s, config))
}

/// A renderer or loop error: its configuration checks (`RenderError::Config`) are about the
/// caller's arguments; anything else is a rendering failure.
pub(crate) fn render_error(e: impl Into<anyhow::Error>) -> Fail {
    let e = e.into();
    if let Some(s) = e.chain().find_map(|c| match c.downcast_ref() {
        Some(sunsky_render::renderer::RenderError::Setting(s)) => Some(s),
        _ => c.downcast_ref::<SettingError>(),
    }) {
        return setting_fail(s);
    }
    let config = e.chain().any(|c| matches!(c.downcast_ref(), Some(sunsky_render::renderer::RenderError::Config(_))));
    Fail(if config { SUNSKY_ERROR_INVALID_ARGUMENT } else { SUNSKY_ERROR_RENDER }, format!("{e:#}"))
}

unsafe fn c_str<'a>(p: *const c_char, name: &str) -> Result<&'a str, Fail> {
    if p.is_null() {
        return fail(SUNSKY_ERROR_NULL_POINTER, format!("{name} is null"));
    }
    CStr::from_ptr(p).to_str().map_err(|_| Fail(SUNSKY_ERROR_INVALID_ARGUMENT, format!("{name} is not UTF-8")))
}

/// Loads a scene file (TOML; see docs/scene-format.md). No context needed.
///
/// # Safety
/// `path` is null or NUL-terminated; `out` is null or writable.
#[no_mangle]
pub unsafe extern "C" fn sunsky_scene_load(path: *const c_char, out: *mut *mut SunskyScene) -> i32 {
    guard(|| {
        if out.is_null() {
            return fail(SUNSKY_ERROR_NULL_POINTER, "out is null");
        }
        *out = std::ptr::null_mut();
        let path = c_str(path, "path")?;
        let scene = sunsky_io::scene::load_scene(std::path::Path::new(path))
            .map_err(|e| Fail(SUNSKY_ERROR_IO, e.to_string()))?;
        *out = register(SunskyScene { scene }, Kind::Scene);
        Ok(())
    })
}

/// # Safety
/// `scene` is null or a handle from `sunsky_scene_load`.
#[no_mangle]
pub unsafe extern "C" fn sunsky_scene_destroy(scene: *mut SunskyScene) -> i32 {
    guard(|| destroy(scene, Kind::Scene, "scene"))
}

/// The arguments every rendering call takes, checked: `*out` cleared, the context, the scene,
/// the settings and their render configuration.
pub(crate) unsafe fn render_args<'a, T>(
    ctx: *mut SunskyContext,
    scene: *mut SunskyScene,
    settings_: *const SunskyRenderSettings,
    out: *mut *mut T,
) -> Result<(&'a SunskyContext, &'a SunskyScene, SunskyRenderSettings, sunsky_render::renderer::RenderConfig), Fail> {
    if out.is_null() {
        return fail(SUNSKY_ERROR_NULL_POINTER, "out is null");
    }
    *out = std::ptr::null_mut();
    let c = handle(ctx, Kind::Context, "ctx")?;
    let sc = handle(scene, Kind::Scene, "scene")?;
    let (s, config) = settings(settings_)?;
    Ok((c, sc, s, config))
}

/// Renders the digital view and the camera view of `scene` under its own light into a capture.
///
/// # Safety
/// Handles are null or live; `settings` null or valid; `out` null or writable.
#[no_mangle]
pub unsafe extern "C" fn sunsky_capture_render(
    ctx: *mut SunskyContext,
    scene: *mut SunskyScene,
    settings_: *const SunskyRenderSettings,
    out: *mut *mut SunskyCapture,
) -> i32 {
    guard(|| {
        let (c, sc, s, config) = render_args(ctx, scene, settings_, out)?;
        let mut r =
            sunsky_render::renderer::Renderer::new(c.core.clone(), sc.scene.clone(), config).map_err(render_error)?;
        let mut p = sunsky_render::renderer::FrameParams::from_scene(&sc.scene, s.ref_lights);
        p.lights = s.lights;
        r.render_frame(&p, &mut |_, _| {}).map_err(render_error)?;
        *out = register(SunskyCapture { capture: r.read_capture(&p) }, Kind::Capture);
        Ok(())
    })
}

/// Estimates La and Ld from a rendered capture (`robust`: 1 IRLS, 0 plain least squares).
///
/// # Safety
/// `capture` is null or live; `out` null or writable.
#[no_mangle]
pub unsafe extern "C" fn sunsky_capture_estimate(
    capture: *mut SunskyCapture,
    robust: i32,
    out: *mut SunskyEstimate,
) -> i32 {
    guard(|| {
        let c = &handle(capture, Kind::Capture, "capture")?.capture;
        if out.is_null() {
            return fail(SUNSKY_ERROR_NULL_POINTER, "out is null");
        }
        let method = method(robust)?;
        let est = estimate(&c.estimate_input(), &EstimateOptions { method, ..Default::default() })
            .map_err(|e| Fail(SUNSKY_ERROR_INVALID_ARGUMENT, e.to_string()))?;
        let up = c.meta.up.map_or(glam::Vec3::Y, glam::Vec3::from);
        *out = c_estimate(&est, c.meta.sun_direction.into(), up);
        Ok(())
    })
}

/// # Safety
/// `capture` is null or a handle from `sunsky_capture_render`.
#[no_mangle]
pub unsafe extern "C" fn sunsky_capture_destroy(capture: *mut SunskyCapture) -> i32 {
    guard(|| destroy(capture, Kind::Capture, "capture"))
}
