//! Capture folders, format `sunsky-capture/1` (docs/capture-format.md): the textures of one
//! capture as plain CPU data (`Capture`, `CaptureMeta`), their 32-bit float OpenEXR files
//! (`exr`), and the folder with `capture.json` and sRGB PNG previews (`folder`). The reader
//! accepts captures made elsewhere (only `format`, `width`, `height`, `sun_direction` are
//! required; unknown fields are ignored; single channels may be `Y`, `R` or equal RGB; any
//! lossless compression).
//!
//! A leaf module: nothing here touches Vulkan. The renderer makes captures
//! (`Renderer::read_capture`); the estimator reads them through `Capture::estimate_input`.

mod error;
mod exr;
mod folder;

use error::ferr;
pub use error::CaptureError;

pub use exr::{
    decode_exr_channels, encode_exr_channels, read_exr_channels, read_exr_rgb, read_exr_single, write_exr_channels,
    write_exr_rgb, write_exr_y, MAX_EXR_PIXELS, MAX_EXR_SIDE, WRITE_COMPRESSION,
};
pub use folder::{read_terms, save_png, BOUNCE_SKY, BOUNCE_SUN, FOLDER_FILES, FRACTION_SLACK, SKY_VISIBILITY_MAX};

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;
use sunsky_model::estimator::EstimateInput;
use sunsky_model::model::TermImage;
use sunsky_model::Light;

pub const FORMAT: &str = "sunsky-capture/1";

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Fidelity {
    pub lights: u32,
    pub shadow_res: u32,
}

/// Informational optional fields are lenient: a value of an unexpected shape (from another writer) reads as
/// absent instead of failing the whole folder.
fn lenient<'de, D: serde::Deserializer<'de>, T: serde::de::DeserializeOwned>(d: D) -> Result<Option<T>, D::Error> {
    let v = serde_json::Value::deserialize(d)?;
    Ok(serde_json::from_value(v).ok())
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct CaptureMeta {
    pub format: String,
    pub width: u32,
    pub height: u32,
    #[serde(default, deserialize_with = "lenient", skip_serializing_if = "Option::is_none")]
    pub normal_space: Option<String>,
    /// The world's up (+Y when absent). Strict: a value of the wrong shape is an error.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub up: Option<[f32; 3]>,
    pub sun_direction: [f32; 3],
    /// The light the camera view was rendered with. Strict: a malformed truth is an error, not
    /// silently no truth.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub truth: Option<Light>,
    #[serde(default, deserialize_with = "lenient", skip_serializing_if = "Option::is_none")]
    pub digital_view: Option<Fidelity>,
    #[serde(default, deserialize_with = "lenient", skip_serializing_if = "Option::is_none")]
    pub camera_view: Option<Fidelity>,
    #[serde(default, deserialize_with = "lenient", skip_serializing_if = "Option::is_none")]
    pub scene: Option<String>,
    #[serde(default, deserialize_with = "lenient", skip_serializing_if = "Option::is_none")]
    pub generator: Option<String>,
    /// How `ambient.exr` was integrated (informational).
    #[serde(default, deserialize_with = "lenient", skip_serializing_if = "Option::is_none")]
    pub sky_visibility: Option<String>,
    /// Size and CRC-32 of every texture, written last by sunsky (atomic-output rule): a reader
    /// refuses a listed file whose bytes differ (a texture of another capture, a half-written
    /// re-render). Absent in captures from other writers.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub files: Option<BTreeMap<String, FileCheck>>,
}

/// What capture.json records of one texture file.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(deny_unknown_fields)]
pub struct FileCheck {
    pub bytes: u64,
    pub crc32: u32,
}

impl FileCheck {
    pub fn of(bytes: &[u8]) -> FileCheck {
        FileCheck { bytes: bytes.len() as u64, crc32: crc32fast::hash(bytes) }
    }
}

/// The bytes of texture `path` of a capture, checked against capture.json's `files` list when
/// there is one (sunsky's own captures): a texture missing from the list, or whose size or
/// CRC-32 differs, is refused.
pub fn read_listed(meta: &CaptureMeta, path: &Path) -> Result<Vec<u8>, CaptureError> {
    let bytes = crate::output::read_input(path, crate::output::MAX_IMAGE_BYTES)
        .map_err(|e| ferr(path, format!("cannot read: {e}")))?;
    if let Some(files) = &meta.files {
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let found = FileCheck::of(&bytes);
        match files.get(&name) {
            None => return Err(ferr(path, "is not listed in capture.json's files (not part of this capture)")),
            Some(want) if *want != found => {
                return Err(ferr(
                    path,
                    format!(
                        "is {} bytes with CRC-32 {:08x}; capture.json lists {} bytes with {:08x}: \
                         the file is not the one this capture wrote (another capture's, or a half-written re-render)",
                        found.bytes, found.crc32, want.bytes, want.crc32
                    ),
                ))
            }
            Some(_) => {}
        }
    }
    Ok(bytes)
}

/// An RGB texture of a capture (see `read_listed` and `read_exr_rgb`).
pub fn read_listed_rgb(meta: &CaptureMeta, path: &Path) -> Result<(u32, u32, Vec<[f32; 3]>), CaptureError> {
    let bytes = read_listed(meta, path)?;
    exr::rgb_from_channels(path, decode_exr_channels(path, &bytes)?)
}

/// A photo's RGB OpenEXR image from its bytes: `R`, `G`, `B` (`A` ignored), not `Y` alone.
pub fn exr_photo_from_bytes(path: &Path, bytes: &[u8]) -> Result<(u32, u32, Vec<[f32; 3]>), CaptureError> {
    exr::photo_rgb_from_channels(path, decode_exr_channels(path, bytes)?)
}

/// A single-channel texture of a capture (see `read_listed` and `read_exr_single`).
pub fn read_listed_single(meta: &CaptureMeta, path: &Path) -> Result<(u32, u32, Vec<f32>), CaptureError> {
    let bytes = read_listed(meta, path)?;
    exr::single_from_channels(path, decode_exr_channels(path, &bytes)?)
}

/// All textures of one capture, row-major from the top-left pixel. Files and fields: the
/// sun shadow `s` is `shadow.exr`, the sky visibility `c` is `ambient.exr` (the format's names,
/// docs/capture-format.md), the column terms are `bounce_sky.exr` and `bounce_sun.exr`.
#[derive(Clone, Debug)]
pub struct Capture {
    pub width: u32,
    pub height: u32,
    /// Camera view radiance, linear RGB.
    pub radiance: Vec<[f32; 3]>,
    /// Digital view albedo, linear RGB (0 on background).
    pub albedo: Vec<[f32; 3]>,
    /// World-space unit normals, (0,0,0) on background.
    pub normal: Vec<[f32; 3]>,
    /// Sun visibility `s` in [0, 1].
    pub sun_shadow: Vec<f32>,
    /// Cosine-weighted sky visibility `c` in [0, 1].
    pub sky_visibility: Vec<f32>,
    /// View depth along the camera axis (scene units); +inf on background.
    pub depth: Vec<f32>,
    /// What each pixel adds to the model's columns per channel (`model::ColumnTerms`): a
    /// folder's bounce light (`bounce_sky.exr`, `bounce_sun.exr`); in photo mode's digital view
    /// also a shaped sky's channels and the footprint's share (`sunsky_render::photo`). None:
    /// the base model.
    pub terms: Option<TermImage>,
    /// The digital view's material label per pixel (`sunsky_model::materials::label_of`;
    /// `NO_LABEL` where a pixel's footprint mixes materials or spans two faces), for the
    /// materials' gains. Empty where unknown: capture folders do not store it.
    pub material: Vec<u16>,
    pub meta: CaptureMeta,
}

impl Capture {
    pub fn is_foreground(&self, i: usize) -> bool {
        self.normal[i].iter().any(|&x| x != 0.0)
    }
    pub fn index(&self, x: u32, y: u32) -> usize {
        (y * self.width + x) as usize
    }
}

impl Capture {
    /// The estimator's view of this capture (its `up`, +Y when absent).
    pub fn estimate_input(&self) -> EstimateInput<'_> {
        EstimateInput {
            width: self.width,
            height: self.height,
            albedo: &self.albedo,
            normal: &self.normal,
            sun_shadow: &self.sun_shadow,
            sky_visibility: &self.sky_visibility,
            radiance: &self.radiance,
            depth: Some(&self.depth),
            terms: self.terms.as_ref().map(TermImage::slices),
            sun_direction: self.meta.sun_direction,
            up: self.meta.up.unwrap_or(sunsky_model::model::UP.into()),
        }
    }
}

/// Reads and checks `DIR/capture.json`: the required fields and their sanity (the rules for
/// readers in docs/capture-format.md). Every reader of capture folders starts here.
pub fn read_meta(dir: &Path) -> Result<CaptureMeta, CaptureError> {
    let jp = dir.join("capture.json");
    let text = crate::output::read_input_text(&jp, crate::output::MAX_TEXT_BYTES)
        .map_err(|e| ferr(&jp, format!("cannot read: {e}")))?;
    // The error names the field (`up: invalid type ...`), not only the column.
    let meta: CaptureMeta =
        serde_path_to_error::deserialize(&mut serde_json::Deserializer::from_str(&text)).map_err(|e| {
            match e.path().to_string() {
                // A field missing is no syntax error: its "at line 1 column 762" (the object's
                // end) would send the reader looking for one.
                p if p == "." && e.inner().is_data() && e.inner().to_string().starts_with("missing field") => {
                    let m = e.inner().to_string();
                    let m = m.split(" at line ").next().unwrap_or(&m).to_string();
                    ferr(
                        &jp,
                        format!("{m}: a capture.json needs format (\"{FORMAT}\"), width, height and sun_direction"),
                    )
                }
                p if p == "." => ferr(&jp, format!("malformed: {}", e.inner())),
                p => ferr(&jp, format!("malformed: field `{p}`: {}", e.inner())),
            }
        })?;
    if meta.format != FORMAT {
        return Err(ferr(&jp, format!("format is '{}', expected '{FORMAT}'", meta.format)));
    }
    if meta.width == 0 || meta.height == 0 {
        return Err(ferr(&jp, "width and height must be > 0"));
    }
    // Made unit here (overflow-safe), so that no later step normalises [1e30, 1e30, 0] to zero;
    // a vector unit already keeps its bits (a capture reads back as written).
    let unit = |v: [f32; 3]| {
        let u = sunsky_model::model::unit_direction(v)?;
        Some(if (glam::Vec3::from(v).length() - 1.0).abs() <= 1e-6 { v } else { u.into() })
    };
    let mut meta = meta;
    match unit(meta.sun_direction) {
        Some(s) => meta.sun_direction = s,
        None => {
            return Err(ferr(&jp, format!("sun_direction {:?} must be a finite non-zero vector", meta.sun_direction)))
        }
    }
    if let Some(up) = meta.up {
        match unit(up) {
            Some(u) => meta.up = Some(u),
            None => return Err(ferr(&jp, format!("up {up:?} must be a finite non-zero vector"))),
        }
    }
    if let Some(t) = &meta.truth {
        if !t.la.iter().chain(&t.ld).all(|x| x.is_finite() && *x >= 0.0) {
            return Err(ferr(&jp, format!("truth La {:?} / Ld {:?} must be finite and >= 0", t.la, t.ld)));
        }
    }
    if let Some(space) = meta.normal_space.as_deref().filter(|s| *s != "world") {
        return Err(ferr(&jp, format!("normal_space '{space}' is not supported: normals must be world-space")));
    }
    Ok(meta)
}
