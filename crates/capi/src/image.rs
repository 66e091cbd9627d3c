//! Host images: a pointer, a size, a row stride and a pixel format, checked against each
//! other and read into (or written from) the library's pixel types.

use crate::status::{fail, Fail, SUNSKY_ERROR_INVALID_ARGUMENT, SUNSKY_ERROR_NULL_POINTER};

/// One float per pixel (sun shadow, sky visibility).
pub const SUNSKY_FORMAT_R32F: u32 = 1;
/// Three floats per pixel (albedo, normal, radiance).
pub const SUNSKY_FORMAT_RGB32F: u32 = 3;
/// Four floats per pixel, the fourth ignored (albedo, normal, radiance).
pub const SUNSKY_FORMAT_RGBA32F: u32 = 4;

/// A host image: `height` rows of `stride_bytes` bytes from `data`, each row `width` pixels of
/// `format` (linear f32, rows from the top). Only read during the call.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct SunskyImage {
    pub data: *const std::ffi::c_void,
    pub width: u32,
    pub height: u32,
    pub stride_bytes: usize,
    pub format: u32,
}

/// Reads `img` (named `name`) as `width x height` pixels of `channels` floats (1 or 3).
/// # Safety
/// `img.data` is readable for `img.height * img.stride_bytes` bytes (checked for null, size,
/// stride and alignment here).
pub(crate) unsafe fn read_image(
    name: &str,
    img: &SunskyImage,
    width: u32,
    height: u32,
    channels: usize,
) -> Result<Vec<f32>, Fail> {
    let bad = |m: String| fail(SUNSKY_ERROR_INVALID_ARGUMENT, format!("{name}: {m}"));
    if img.data.is_null() {
        return fail(SUNSKY_ERROR_NULL_POINTER, format!("{name}.data is null"));
    }
    if (img.width, img.height) != (width, height) {
        return bad(format!("{}x{}, but the albedo is {width}x{height}", img.width, img.height));
    }
    let per_pixel = match (img.format, channels) {
        (SUNSKY_FORMAT_R32F, 1) => 1,
        (SUNSKY_FORMAT_RGB32F, 3) => 3,
        (SUNSKY_FORMAT_RGBA32F, 3) => 4,
        (f, 1) => return bad(format!("format {f}: must be SUNSKY_FORMAT_R32F ({SUNSKY_FORMAT_R32F})")),
        (f, _) => return bad(format!("format {f}: must be SUNSKY_FORMAT_RGB32F or SUNSKY_FORMAT_RGBA32F")),
    };
    let row = width as usize * per_pixel * 4;
    if img.stride_bytes < row || !img.stride_bytes.is_multiple_of(4) {
        return bad(format!(
            "stride {} bytes: must be a multiple of 4 and at least {row} (width x pixel size)",
            img.stride_bytes
        ));
    }
    if !(img.data as usize).is_multiple_of(4) {
        return bad("data is not 4-byte aligned".into());
    }
    let mut out = Vec::with_capacity(width as usize * height as usize * channels);
    for y in 0..height as usize {
        // SAFETY: the caller promises `height` rows of `stride_bytes` from `data`.
        let p = (img.data as *const u8).add(y * img.stride_bytes) as *const f32;
        let r = std::slice::from_raw_parts(p, width as usize * per_pixel);
        for px in r.chunks_exact(per_pixel) {
            out.extend_from_slice(&px[..channels]);
        }
    }
    Ok(out)
}

pub(crate) fn rgb(v: &[f32]) -> Vec<[f32; 3]> {
    v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
}

pub(crate) fn finite3(name: &str, v: [f32; 3]) -> Result<(), Fail> {
    if v.iter().all(|x| x.is_finite()) && glam::Vec3::from(v).length() > 1e-6 {
        Ok(())
    } else {
        fail(SUNSKY_ERROR_INVALID_ARGUMENT, format!("{name} {v:?}: must be finite and non-zero"))
    }
}

/// Writes `px` (RGB) over `img`'s pixels (RGB32F, or RGBA32F with alpha untouched).
///
/// # Safety
/// `img` was checked by `read_image` and its rows are writable.
pub(crate) unsafe fn write_rgb(img: &SunskyImage, px: &[[f32; 3]], rgba: bool) {
    let per_pixel = if rgba { 4 } else { 3 };
    for y in 0..img.height as usize {
        // SAFETY: `read_image` checked the layout; the caller promises the rows writable.
        let p = (img.data as *mut u8).add(y * img.stride_bytes) as *mut f32;
        let row = std::slice::from_raw_parts_mut(p, img.width as usize * per_pixel);
        for (x, out) in row.chunks_exact_mut(per_pixel).enumerate() {
            out[..3].copy_from_slice(&px[y * img.width as usize + x]);
        }
    }
}
