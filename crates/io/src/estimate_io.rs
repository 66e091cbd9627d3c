//! Estimator inputs from disk: a `sunsky-capture/1` folder (EXR, or PNG where EXR is absent),
//! another camera image for the radiance (`--radiance FILE`, e.g. an LDR photo), and the thesis's
//! own folder layout (8-bit PNGs: `albedoTex.png`, `radianceTex.png`, `NormalTex.png`,
//! `ShadowTex.png`, `AmbientOcclsionTex.png`), detected by its file names.
//!
//! 8-bit is an I/O edge: PNG colour data (radiance, albedo) is decoded as sRGB unless told
//! linear; normals in PNG are (n+1)/2; shadow and sky visibility in PNG are value/255. The
//! thesis layout is read as the thesis read it (value/255, linear) unless `srgb` is set.

use crate::capture::{read_exr_rgb, Capture, CaptureError, CaptureMeta, FORMAT};
use std::path::{Path, PathBuf};
use sunsky_model::colour::srgb_decode;

#[derive(Debug, thiserror::Error)]
pub enum InputError {
    #[error("{file}: {message}")]
    File { file: String, message: String },
    #[error(transparent)]
    Capture(#[from] CaptureError),
}

fn ferr(p: &Path, m: impl std::fmt::Display) -> InputError {
    InputError::File { file: p.display().to_string(), message: m.to_string() }
}

/// The thesis's file names (with its spelling of "Occlusion").
pub const THESIS_FILES: [&str; 5] =
    ["albedoTex.png", "radianceTex.png", "NormalTex.png", "ShadowTex.png", "AmbientOcclsionTex.png"];

#[derive(Clone, Debug)]
pub struct InputOptions {
    /// Sun direction (required for the thesis layout; overrides capture.json otherwise).
    pub sun_dir: Option<[f32; 3]>,
    /// Use this camera image as the radiance.
    pub radiance: Option<PathBuf>,
    /// Camera exposure: radiance = image value / exposure (PNG/EXR radiance overrides).
    pub exposure: f32,
    /// PNG colour data is linear (no sRGB decode).
    pub linear: bool,
    /// Thesis layout: decode colour PNGs as sRGB (default: value/255 as the thesis did).
    pub srgb: bool,
}

impl Default for InputOptions {
    /// A folder as it is: its own sun and radiance, exposure 1.
    fn default() -> Self {
        InputOptions { sun_dir: None, radiance: None, exposure: 1.0, linear: false, srgb: false }
    }
}

/// What was loaded, with the clip level the estimator should use for LDR radiance.
pub struct LoadedInput {
    pub capture: Capture,
    /// Radiance at or above this is clipped (from an 8-bit source); `None` for float sources.
    pub clip_level: Option<f32>,
    pub layout: &'static str,
}

struct Png {
    w: u32,
    h: u32,
    /// RGB in [0, 1] and a per-pixel "some channel is 255" flag.
    rgb: Vec<[f32; 3]>,
    saturated: Vec<bool>,
    alpha_zero: Vec<bool>,
    raw_zero: Vec<bool>,
}

fn read_png(p: &Path) -> Result<Png, InputError> {
    read_png_of(p, None)
}

/// An 8- or 16-bit image, read once: checked against `meta`'s file list when given (a texture of
/// a capture folder), then decoded from the same bytes.
fn read_png_of(p: &Path, meta: Option<&CaptureMeta>) -> Result<Png, InputError> {
    if !p.exists() {
        return Err(ferr(p, "missing"));
    }
    let bytes = match meta {
        Some(m) => crate::capture::read_listed(m, p)?,
        None => crate::output::read_input(p, crate::output::MAX_IMAGE_BYTES)
            .map_err(|e| ferr(p, format!("cannot read: {e}")))?,
    };
    let img = image::load_from_memory(&bytes).map_err(|e| ferr(p, format!("not a readable image: {e}")))?;
    // 16 bits keep 16-bit PNGs exact; 8-bit ones convert losslessly (v * 257).
    let rgba = img.to_rgba16();
    let (w, h) = rgba.dimensions();
    let mut out = Png { w, h, rgb: vec![], saturated: vec![], alpha_zero: vec![], raw_zero: vec![] };
    for px in rgba.pixels() {
        let [r, g, b, a] = px.0;
        out.rgb.push([r, g, b].map(|v| v as f32 / 65535.0));
        // Blown-out (max) or crushed (0) channels carry no measurement in an LDR photo.
        out.saturated.push(r == u16::MAX || g == u16::MAX || b == u16::MAX || r == 0 || g == 0 || b == 0);
        out.alpha_zero.push(a == 0);
        out.raw_zero.push(r == 0 && g == 0 && b == 0);
    }
    Ok(out)
}

fn decode_colour(png: &Png, srgb: bool) -> Vec<[f32; 3]> {
    png.rgb.iter().map(|p| if srgb { p.map(srgb_decode) } else { *p }).collect()
}

fn decode_normals(png: &Png) -> Vec<[f32; 3]> {
    png.rgb
        .iter()
        .zip(png.raw_zero.iter().zip(&png.alpha_zero))
        .map(|(p, (&z, &a0))| {
            if z || a0 {
                return [0.0; 3];
            }
            let n = glam::Vec3::new(p[0] * 2.0 - 1.0, p[1] * 2.0 - 1.0, p[2] * 2.0 - 1.0);
            if n.length() < 0.5 {
                [0.0; 3]
            } else {
                n.normalize().into()
            }
        })
        .collect()
}

fn check_size(p: &Path, w: u32, h: u32, want: (u32, u32)) -> Result<(), InputError> {
    if (w, h) != want {
        return Err(ferr(p, format!("is {w}x{h}, expected {}x{}", want.0, want.1)));
    }
    Ok(())
}

/// Reads a radiance image (EXR linear, or PNG: sRGB unless `linear`), divided by `exposure`.
/// `meta`: the capture whose own radiance this is (checked against its file list), or None for
/// another camera image.
fn read_radiance_file(
    p: &Path,
    opt: &InputOptions,
    want: (u32, u32),
    srgb: bool,
    meta: Option<&CaptureMeta>,
) -> Result<(Vec<[f32; 3]>, Option<f32>), InputError> {
    if !(opt.exposure.is_finite() && opt.exposure > 0.0) {
        return Err(ferr(p, format!("exposure {} must be finite and > 0", opt.exposure)));
    }
    let ext = p.extension().map(|e| e.to_string_lossy().to_lowercase()).unwrap_or_default();
    if ext == "exr" {
        let (w, h, v) = match meta {
            Some(m) => crate::capture::read_listed_rgb(m, p)?,
            None => read_exr_rgb(p)?,
        };
        check_size(p, w, h, want)?;
        return Ok((v.into_iter().map(|c| c.map(|x| x / opt.exposure)).collect(), None));
    }
    let png = read_png_of(p, meta)?;
    check_size(p, png.w, png.h, want)?;
    let mut v: Vec<[f32; 3]> = decode_colour(&png, srgb).into_iter().map(|c| c.map(|x| x / opt.exposure)).collect();
    // A saturated or crushed channel is clipped: mark the pixel by raising it to the clip level.
    let clip = 1.0 / opt.exposure;
    for (c, &s) in v.iter_mut().zip(&png.saturated) {
        if s {
            *c = [clip; 3];
        }
    }
    Ok((v, Some(clip)))
}

pub fn is_thesis_layout(dir: &Path) -> bool {
    !dir.join("capture.json").exists() && dir.join(THESIS_FILES[0]).exists()
}

/// Loads a capture folder of either layout.
pub fn load(dir: &Path, opt: &InputOptions) -> Result<LoadedInput, InputError> {
    if !dir.is_dir() {
        return Err(ferr(dir, "not a folder (expected a sunsky-capture/1 folder or the thesis's texture folder)"));
    }
    if is_thesis_layout(dir) {
        return load_thesis(dir, opt);
    }
    let mut capture = read_capture_without_radiance(dir, !opt.linear)?;
    // The radiance is read once, by the one path that applies exposure and LDR clipping:
    // another camera image if given, else the folder's own (EXR, or PNG in its place).
    // The folder's own camera view must be the one its capture.json lists.
    let (source, own) = match &opt.radiance {
        Some(r) => (r.clone(), None),
        None => (texture_file(dir, "radiance")?, Some(&capture.meta)),
    };
    let (radiance, clip) = read_radiance_file(&source, opt, (capture.width, capture.height), !opt.linear, own)?;
    capture.radiance = radiance;
    if opt.radiance.is_some() {
        // A different camera image: the folder's truth no longer describes it.
        capture.meta.truth = None;
    }
    if let Some(s) = opt.sun_dir {
        capture.meta.sun_direction = s;
    }
    Ok(LoadedInput { capture, clip_level: clip, layout: FORMAT })
}

/// `DIR/NAME.exr`, else `DIR/NAME.png` (8-bit, from a writer without OpenEXR).
fn texture_file(dir: &Path, name: &str) -> Result<PathBuf, InputError> {
    let exr = dir.join(format!("{name}.exr"));
    if exr.exists() {
        return Ok(exr);
    }
    let png = dir.join(format!("{name}.png"));
    if png.exists() {
        return Ok(png);
    }
    Err(ferr(&exr, format!("missing (and no {name}.png in its place)")))
}

fn is_exr(p: &Path) -> bool {
    p.extension().is_some_and(|e| e.eq_ignore_ascii_case("exr"))
}

/// A sunsky-capture/1 folder's digital view (radiance left empty), each texture from its EXR
/// or a PNG in its place (albedo PNG decoded as sRGB when `srgb`).
fn read_capture_without_radiance(dir: &Path, srgb: bool) -> Result<Capture, InputError> {
    let meta = crate::capture::read_meta(dir)?;
    let want = (meta.width, meta.height);
    let rgb = |name: &str, decode: &dyn Fn(&Png) -> Vec<[f32; 3]>| -> Result<Vec<[f32; 3]>, InputError> {
        let p = texture_file(dir, name)?;
        if is_exr(&p) {
            let (w, h, v) = crate::capture::read_listed_rgb(&meta, &p)?;
            check_size(&p, w, h, want)?;
            return Ok(v);
        }
        let png = read_png_of(&p, Some(&meta))?;
        check_size(&p, png.w, png.h, want)?;
        Ok(decode(&png))
    };
    let single = |name: &str| -> Result<Vec<f32>, InputError> {
        let p = texture_file(dir, name)?;
        if is_exr(&p) {
            let (w, h, v) = crate::capture::read_listed_single(&meta, &p)?;
            check_size(&p, w, h, want)?;
            return Ok(v);
        }
        let png = read_png_of(&p, Some(&meta))?;
        check_size(&p, png.w, png.h, want)?;
        Ok(png.rgb.iter().map(|c| c[0]).collect())
    };
    let normal = rgb("normal", &decode_normals)?;
    let depth = if dir.join("depth.exr").exists() || meta.files.as_ref().is_some_and(|f| f.contains_key("depth.exr")) {
        // Listed: it must be there (a missing one is not made up).
        single("depth")?
    } else {
        normal.iter().map(|n| if n.iter().any(|&x| x != 0.0) { 1.0 } else { f32::INFINITY }).collect()
    };
    let albedo = rgb("albedo", &|png| decode_colour(png, srgb))?;
    Ok(Capture {
        width: meta.width,
        height: meta.height,
        radiance: vec![],
        albedo,
        normal,
        sun_shadow: single("shadow")?,
        sky_visibility: single("ambient")?,
        depth,
        terms: crate::capture::read_terms(dir, &meta)?,
        material: vec![],
        meta,
    })
}

fn load_thesis(dir: &Path, opt: &InputOptions) -> Result<LoadedInput, InputError> {
    let Some(sun) = opt.sun_dir else {
        return Err(ferr(
            dir,
            "the thesis's layout (albedoTex.png, ...) carries no sun direction: give --sun-dir x,y,z (towards the sun)",
        ));
    };
    let p = |i: usize| dir.join(THESIS_FILES[i]);
    let albedo_png = read_png(&p(0))?;
    let want = (albedo_png.w, albedo_png.h);
    let normal_png = read_png(&p(2))?;
    check_size(&p(2), normal_png.w, normal_png.h, want)?;
    let shadow_png = read_png(&p(3))?;
    check_size(&p(3), shadow_png.w, shadow_png.h, want)?;
    let ambient_png = read_png(&p(4))?;
    check_size(&p(4), ambient_png.w, ambient_png.h, want)?;
    let (radiance, clip) = match &opt.radiance {
        Some(r) => read_radiance_file(r, opt, want, !opt.linear, None)?,
        None => read_radiance_file(&p(1), opt, want, opt.srgb, None)?,
    };
    let normal = decode_normals(&normal_png);
    let depth = normal.iter().map(|n| if n.iter().any(|&x| x != 0.0) { 1.0 } else { f32::INFINITY }).collect();
    let capture = Capture {
        width: want.0,
        height: want.1,
        radiance,
        albedo: decode_colour(&albedo_png, opt.srgb),
        normal,
        sun_shadow: shadow_png.rgb.iter().map(|c| c[0]).collect(),
        sky_visibility: ambient_png.rgb.iter().map(|c| c[0]).collect(),
        depth,
        terms: None,
        material: vec![],
        meta: CaptureMeta {
            format: FORMAT.into(),
            width: want.0,
            height: want.1,
            normal_space: Some("world".into()),
            up: None,
            sun_direction: sun,
            truth: None,
            digital_view: None,
            camera_view: None,
            scene: None,
            generator: Some("thesis layout".into()),
            sky_visibility: None,
            files: None,
        },
    };
    Ok(LoadedInput { capture, clip_level: clip, layout: "thesis" })
}
