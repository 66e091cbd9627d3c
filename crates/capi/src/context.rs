//! The context: the Vulkan core (device choice, validation on or off) that captures, photos
//! and loops render with.

use crate::handles::{destroy, handle, register, Kind};
use crate::status::{fail, guard, Fail, SUNSKY_ERROR_INVALID_ARGUMENT, SUNSKY_ERROR_NULL_POINTER, SUNSKY_ERROR_VULKAN};
use std::ffi::{c_char, CStr, CString};
use std::sync::Arc;
use sunsky_gpu::vk::{CoreOptions, VulkanCore};

/// Options of `sunsky_context_create`.
#[repr(C)]
pub struct SunskyContextOptions {
    /// Pick the Vulkan device whose name contains this (case-insensitive); null: the default.
    pub device: *const c_char,
    /// 1: enable VK_LAYER_KHRONOS_validation (it must be installed).
    pub validation: i32,
}

/// A sunsky context: the Vulkan instance and device. Opaque.
pub struct SunskyContext {
    /// Shared with the captures' renderers and the loops made with it.
    pub(crate) core: Arc<VulkanCore>,
    device_name: CString,
}

/// Creates a context. `options` may be null (defaults: the default device, no validation).
/// On success `*out` holds a handle for `sunsky_context_destroy`.
///
/// # Safety
/// `options`, when not null, points to a valid `SunskyContextOptions` whose `device` is null or
/// a NUL-terminated string; `out` is null or writable.
#[no_mangle]
pub unsafe extern "C" fn sunsky_context_create(
    options: *const SunskyContextOptions,
    out: *mut *mut SunskyContext,
) -> i32 {
    guard(|| {
        if out.is_null() {
            return fail(SUNSKY_ERROR_NULL_POINTER, "out is null");
        }
        *out = std::ptr::null_mut();
        let (device, validation) = match options.as_ref() {
            None => (None, false),
            Some(o) => {
                let device = if o.device.is_null() {
                    None
                } else {
                    let s = CStr::from_ptr(o.device).to_str();
                    Some(
                        s.map_err(|_| Fail(SUNSKY_ERROR_INVALID_ARGUMENT, "options.device is not UTF-8".into()))?
                            .to_string(),
                    )
                };
                if !(0..=1).contains(&o.validation) {
                    return fail(
                        SUNSKY_ERROR_INVALID_ARGUMENT,
                        format!("options.validation {}: must be 0 or 1", o.validation),
                    );
                }
                (device, o.validation == 1)
            }
        };
        let core = VulkanCore::new(&CoreOptions { validation, device })
            .map_err(|e| Fail(SUNSKY_ERROR_VULKAN, format!("Vulkan: {e:#}")))?;
        let device_name = CString::new(core.device_name.replace('\0', " ")).unwrap_or_default();
        *out = register(SunskyContext { core, device_name }, Kind::Context);
        Ok(())
    })
}

/// Destroys a context. Null is a no-op (`SUNSKY_OK`); a handle that is not live gives
/// `SUNSKY_ERROR_INVALID_HANDLE`. Captures and loops made with it keep the device alive until
/// they are destroyed too, so handles may be destroyed in any order.
///
/// # Safety
/// `ctx` is null or a handle from `sunsky_context_create`.
#[no_mangle]
pub unsafe extern "C" fn sunsky_context_destroy(ctx: *mut SunskyContext) -> i32 {
    guard(|| destroy(ctx, Kind::Context, "ctx"))
}

/// Copies the context's device name, NUL-terminated, into `buf` (`len` bytes, truncated to fit).
///
/// # Safety
/// `buf` is null or writable for `len` bytes.
#[no_mangle]
pub unsafe extern "C" fn sunsky_context_device_name(ctx: *const SunskyContext, buf: *mut c_char, len: usize) -> i32 {
    guard(|| {
        let c = handle(ctx.cast_mut(), Kind::Context, "ctx")?;
        if buf.is_null() {
            return fail(SUNSKY_ERROR_NULL_POINTER, "buf is null");
        }
        if len == 0 {
            return fail(SUNSKY_ERROR_INVALID_ARGUMENT, "len is 0: no room for the terminating NUL");
        }
        let bytes = c.device_name.as_bytes();
        let n = bytes.len().min(len - 1);
        std::ptr::copy_nonoverlapping(bytes.as_ptr() as *const c_char, buf, n);
        *buf.add(n) = 0;
        Ok(())
    })
}

/// The Khronos validation layer's error count so far (0 when validation is off): a host's
/// tests can fail on it as sunsky's do.
///
/// # Safety
/// `ctx` null or live; `out` null or writable.
#[no_mangle]
pub unsafe extern "C" fn sunsky_context_validation_errors(ctx: *mut SunskyContext, out: *mut u64) -> i32 {
    guard(|| {
        let c = handle(ctx, Kind::Context, "ctx")?;
        let Some(out) = out.as_mut() else { return fail(SUNSKY_ERROR_NULL_POINTER, "out is null") };
        *out = c.core.validation().errors();
        Ok(())
    })
}
