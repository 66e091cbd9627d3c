//! The real-time loop through the C ABI: run frames, read the newest estimate with a change
//! counter, move the inserted object, read the composite.

use crate::capture::{render_args, render_error, setting_fail, SunskyRenderSettings, SunskyScene};
use crate::context::SunskyContext;
use crate::estimate::{c_record_sky, SunskyEstimate};
use crate::handles::{destroy, handle, register, Kind};
use crate::status::{fail, guard, SUNSKY_ERROR_INVALID_ARGUMENT, SUNSKY_ERROR_NOT_READY, SUNSKY_ERROR_NULL_POINTER};

/// The real-time loop with its inserted object. Opaque.
pub struct SunskyLoop {
    frame_loop: sunsky_render::frame_loop::FrameLoop,
    /// Where the object was made (the scene's `[object]` spot); positions are relative to it.
    spot: glam::Vec3,
    /// The scene's sky at unit La as SH (None: uniform), projected once: the loop renders the
    /// sky's shape at the scene's sun (`FrameParams::sky_sun`), and the engine light holds it.
    sky_sh: Option<[f32; 27]>,
}

/// Starts the real-time loop on `scene`: the day cycle over `cycle_frames` frames (>= 2), a
/// grey sphere inserted at the scene's `[object]` spot, a capture and estimate every frame off
/// the render thread.
///
/// # Safety
/// Handles are null or live; `settings` null or valid; `out` null or writable.
#[no_mangle]
pub unsafe extern "C" fn sunsky_loop_create(
    ctx: *mut SunskyContext,
    scene: *mut SunskyScene,
    settings_: *const SunskyRenderSettings,
    cycle_frames: u32,
    out: *mut *mut SunskyLoop,
) -> i32 {
    sunsky_loop_create_bounces(ctx, scene, settings_, cycle_frames, 0, out)
}

/// As `sunsky_loop_create`, with `bounces` (0..=8) bounces of light off the twin in the
/// camera view, the estimate and the composite (0: direct light only, as
/// `sunsky_loop_create`): the loop's bounce cache at its defaults (32 directions, 64-texel
/// maps, refreshed over frames when the sun moves more than 2 degrees; docs/bounce-light.md).
///
/// # Safety
/// Handles are null or live; `settings` null or valid; `out` null or writable.
#[no_mangle]
pub unsafe extern "C" fn sunsky_loop_create_bounces(
    ctx: *mut SunskyContext,
    scene: *mut SunskyScene,
    settings_: *const SunskyRenderSettings,
    cycle_frames: u32,
    bounces: u32,
    out: *mut *mut SunskyLoop,
) -> i32 {
    guard(|| {
        if bounces > 8 {
            return fail(SUNSKY_ERROR_INVALID_ARGUMENT, format!("bounces {bounces}: must be within 0..=8"));
        }
        let (c, sc, s, config) = render_args(ctx, scene, settings_, out)?;
        let object = sunsky_render::insert::sphere_at_spot(&sc.scene).map_err(render_error)?;
        let spot = sc.scene.object_spot().position;
        let bounce = (bounces > 0).then(|| {
            let d = sunsky_render::renderer::LoopBounceSettings::default();
            sunsky_render::renderer::LoopBounceSettings {
                config: sunsky_render::renderer::BounceConfig { bounces, ..d.config },
                ..d
            }
        });
        let ls = sunsky_render::frame_loop::LoopSettings {
            config,
            lights: s.lights,
            ref_lights: s.ref_lights,
            cycle: sunsky_io::protocol::DayCycle { frames: cycle_frames, ..Default::default() },
            bounce,
            ..Default::default()
        };
        ls.check().map_err(|e| setting_fail(&e))?;
        let frame_loop = sunsky_render::frame_loop::FrameLoop::new(c.core.clone(), sc.scene.clone(), object, ls)
            .map_err(render_error)?;
        let sky_sh = sunsky_model::engine_light::unit_sky_sh(sc.scene.sky, sc.scene.sun_direction);
        *out = register(SunskyLoop { frame_loop, spot, sky_sh }, Kind::Loop);
        Ok(())
    })
}

/// Renders `frames` frames (>= 1), capturing every frame; returns when they are done and every
/// capture is estimated (or superseded by a newer one).
///
/// # Safety
/// `lp` is null or live.
#[no_mangle]
pub unsafe extern "C" fn sunsky_loop_run(lp: *mut SunskyLoop, frames: u64) -> i32 {
    guard(|| {
        let l = handle(lp, Kind::Loop, "loop")?;
        if !(1..=1_000_000).contains(&frames) {
            return fail(SUNSKY_ERROR_INVALID_ARGUMENT, format!("frames {frames}: must be within 1..=1000000"));
        }
        l.frame_loop.run(frames, 1, None, &mut |_| {}).map_err(render_error)?;
        Ok(())
    })
}

/// The newest estimate. `changed` (may be null) receives how many times the estimate has
/// changed so far: re-upload the light only when it moves. `SUNSKY_ERROR_NOT_READY` before the
/// first estimate (`sunsky_loop_create` already runs a few warm-up frames, so there normally
/// is one).
///
/// # Safety
/// `lp` null or live; `out` null or writable; `changed` null or writable.
#[no_mangle]
pub unsafe extern "C" fn sunsky_loop_latest(lp: *mut SunskyLoop, out: *mut SunskyEstimate, changed: *mut u64) -> i32 {
    guard(|| {
        let l = handle(lp, Kind::Loop, "loop")?;
        if out.is_null() {
            return fail(SUNSKY_ERROR_NULL_POINTER, "out is null");
        }
        let Some(e) = l.frame_loop.latest() else {
            return fail(SUNSKY_ERROR_NOT_READY, "no estimate yet: run some frames first");
        };
        let sun = l.frame_loop.light_of(e.frame).sun_direction;
        *out = c_record_sky(&e, sun, glam::Vec3::Y, l.sky_sh.as_ref());
        if let Some(c) = changed.as_mut() {
            *c = l.frame_loop.changes();
        }
        Ok(())
    })
}

/// Moves the inserted object's centre to `position` (world space, 3 floats). Blocks while the
/// insertion is re-rendered (not a per-frame cost); a position that takes the object outside
/// the scene's shadow maps gives `SUNSKY_ERROR_INVALID_ARGUMENT`.
///
/// # Safety
/// `lp` null or live; `position` null or readable for 3 floats.
#[no_mangle]
pub unsafe extern "C" fn sunsky_loop_set_object_position(lp: *mut SunskyLoop, position: *const f32) -> i32 {
    guard(|| {
        let l = handle(lp, Kind::Loop, "loop")?;
        if position.is_null() {
            return fail(SUNSKY_ERROR_NULL_POINTER, "position is null");
        }
        let p = glam::Vec3::from_slice(std::slice::from_raw_parts(position, 3));
        if !p.is_finite() {
            return fail(SUNSKY_ERROR_INVALID_ARGUMENT, format!("position {p}: must be finite"));
        }
        l.frame_loop.move_object(p - l.spot).map_err(render_error)?;
        Ok(())
    })
}

/// Renders one more frame and copies its composite (linear RGBA floats, A = 1, rows from the
/// top) into `rgba`, which holds `floats` floats (at least width x height x 4). `width` and
/// `height` (either may be null) receive the size.
///
/// # Safety
/// `lp` null or live; `rgba` null or writable for `floats` floats; `width`, `height` null or writable.
#[no_mangle]
pub unsafe extern "C" fn sunsky_loop_read_composite(
    lp: *mut SunskyLoop,
    rgba: *mut f32,
    floats: usize,
    width: *mut u32,
    height: *mut u32,
) -> i32 {
    guard(|| {
        let l = handle(lp, Kind::Loop, "loop")?;
        let (w, h) = (l.frame_loop.renderer().config().width, l.frame_loop.renderer().config().height);
        if let Some(x) = width.as_mut() {
            *x = w;
        }
        if let Some(x) = height.as_mut() {
            *x = h;
        }
        if rgba.is_null() {
            return fail(SUNSKY_ERROR_NULL_POINTER, "rgba is null");
        }
        let need = w as usize * h as usize * 4;
        if floats < need {
            return fail(
                SUNSKY_ERROR_INVALID_ARGUMENT,
                format!("floats {floats}: the composite needs {need} ({w}x{h} RGBA)"),
            );
        }
        let px = l.frame_loop.composite().map_err(render_error)?;
        let dst = std::slice::from_raw_parts_mut(rgba, need);
        for (d, p) in dst.chunks_exact_mut(4).zip(&px) {
            d.copy_from_slice(&[p[0], p[1], p[2], 1.0]);
        }
        Ok(())
    })
}

/// Stops the loop (finishes the frames in flight, joins the estimation worker) and frees it.
///
/// # Safety
/// `lp` is null or a handle from `sunsky_loop_create`.
#[no_mangle]
pub unsafe extern "C" fn sunsky_loop_destroy(lp: *mut SunskyLoop) -> i32 {
    guard(|| destroy(lp, Kind::Loop, "loop"))
}
