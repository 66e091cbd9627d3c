//! Capture folders, format `sunsky-capture/1` (docs/capture-format.md): 32-bit float OpenEXR
//! textures plus `capture.json`, and sRGB PNG previews. Writing and reading both live here; the
//! reader accepts captures made elsewhere (only `format`, `width`, `height`, `sun_direction` are
//! required; unknown fields are ignored; single channels may be `Y`, `R` or equal RGB; any
//! lossless compression).

use exr::prelude::{
    read, AnyChannel, AnyChannels, Blocks, Compression, Encoding, FlatSamples, Image, Layer, LayerAttributes,
    LineOrder, ReadChannels, ReadLayers, WritableImage,
};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

pub const FORMAT: &str = "sunsky-capture/1";

#[derive(Debug, thiserror::Error)]
pub enum CaptureError {
    #[error("{file}: {message}")]
    File { file: String, message: String },
}

fn ferr(file: &Path, message: impl std::fmt::Display) -> CaptureError {
    CaptureError::File { file: file.display().to_string(), message: message.to_string() }
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Truth {
    #[serde(rename = "La")]
    pub la: [f32; 3],
    #[serde(rename = "Ld")]
    pub ld: [f32; 3],
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Fidelity {
    pub lights: u32,
    pub shadow_res: u32,
}

/// Optional fields are lenient: a value of an unexpected shape (from another writer) reads as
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
    #[serde(default, deserialize_with = "lenient", skip_serializing_if = "Option::is_none")]
    pub up: Option<[f32; 3]>,
    pub sun_direction: [f32; 3],
    #[serde(default, deserialize_with = "lenient", skip_serializing_if = "Option::is_none")]
    pub truth: Option<Truth>,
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
}

impl CaptureMeta {
    pub fn new(r: &crate::renderer::Renderer, p: &crate::renderer::FrameParams) -> Self {
        let s = p.sun_direction.normalize();
        CaptureMeta {
            format: FORMAT.into(),
            width: r.config.width,
            height: r.config.height,
            normal_space: Some("world".into()),
            up: Some(crate::scene::UP.into()),
            sun_direction: s.into(),
            // Without a camera view the radiance is zero, and no truth describes it.
            truth: p.camera_view.then_some(Truth { la: p.la, ld: p.ld }),
            digital_view: Some(Fidelity { lights: p.lights, shadow_res: r.config.shadow_res }),
            camera_view: p.camera_view.then(|| Fidelity { lights: p.ref_lights, shadow_res: r.config.ref_shadow_res }),
            scene: Some(r.scene().name.clone()),
            generator: Some(format!("sunsky {}", env!("CARGO_PKG_VERSION"))),
            sky_visibility: Some("fibonacci equal-area hemisphere, c = (2/N) sum V_i max(0, n.d_i)".into()),
        }
    }
}

/// All textures of one capture, row-major from the top-left pixel.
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
    /// Sun visibility s in [0, 1].
    pub shadow: Vec<f32>,
    /// Cosine-weighted sky visibility c in [0, 1].
    pub ambient: Vec<f32>,
    /// View depth along the camera axis (scene units); +inf on background.
    pub depth: Vec<f32>,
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

/// sunsky writes ZIP-compressed scan lines.
pub const WRITE_COMPRESSION: Compression = Compression::ZIP16;

/// Writes named f32 channels (`w` x `h`, rows from the top) with `compression`.
pub fn write_exr_channels(
    path: &Path,
    w: u32,
    h: u32,
    channels: Vec<(&str, Vec<f32>)>,
    compression: Compression,
) -> Result<(), CaptureError> {
    let list: Vec<AnyChannel<FlatSamples>> =
        channels.into_iter().map(|(name, data)| AnyChannel::new(name, FlatSamples::F32(data))).collect();
    let encoding = Encoding { compression, blocks: Blocks::ScanLines, line_order: LineOrder::Increasing };
    let layer =
        Layer::new((w as usize, h as usize), LayerAttributes::default(), encoding, AnyChannels::sort(list.into()));
    Image::from_layer(layer).write().to_file(path).map_err(|e| ferr(path, e))
}

fn write_channels(path: &Path, w: u32, h: u32, channels: Vec<(&str, Vec<f32>)>) -> Result<(), CaptureError> {
    write_exr_channels(path, w, h, channels, WRITE_COMPRESSION)
}

pub fn write_exr_rgb(path: &Path, w: u32, h: u32, px: &[[f32; 3]]) -> Result<(), CaptureError> {
    let ch = |k: usize| px.iter().map(|p| p[k]).collect::<Vec<f32>>();
    write_channels(path, w, h, vec![("R", ch(0)), ("G", ch(1)), ("B", ch(2))])
}

/// One channel, named `Y` (OpenEXR's convention for a single luminance-like channel).
pub fn write_exr_y(path: &Path, w: u32, h: u32, px: &[f32]) -> Result<(), CaptureError> {
    write_channels(path, w, h, vec![("Y", px.to_vec())])
}

/// Reads an EXR's first layer: (width, height, channels by name).
pub fn read_exr_channels(path: &Path) -> Result<(u32, u32, Vec<(String, Vec<f32>)>), CaptureError> {
    if !path.exists() {
        return Err(ferr(path, "missing"));
    }
    let img = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_file(path)
        .map_err(|e| ferr(path, format!("not a readable OpenEXR file: {e}")))?;
    let size = img.layer_data.size;
    let chans = img
        .layer_data
        .channel_data
        .list
        .iter()
        .map(|c| (c.name.to_string(), c.sample_data.values_as_f32().collect::<Vec<f32>>()))
        .collect();
    Ok((size.0 as u32, size.1 as u32, chans))
}

fn find<'a>(chans: &'a [(String, Vec<f32>)], name: &str) -> Option<&'a Vec<f32>> {
    chans.iter().find(|(n, _)| n == name).map(|(_, v)| v)
}

pub fn read_exr_rgb(path: &Path) -> Result<(u32, u32, Vec<[f32; 3]>), CaptureError> {
    let (w, h, ch) = read_exr_channels(path)?;
    let (r, g, b) = match (find(&ch, "R"), find(&ch, "G"), find(&ch, "B"), find(&ch, "Y")) {
        (Some(r), Some(g), Some(b), _) => (r, g, b),
        (_, _, _, Some(y)) => (y, y, y),
        _ => {
            return Err(ferr(
                path,
                format!("needs R, G, B (or Y) channels; has {:?}", ch.iter().map(|c| &c.0).collect::<Vec<_>>()),
            ))
        }
    };
    Ok((w, h, r.iter().zip(g).zip(b).map(|((r, g), b)| [*r, *g, *b]).collect()))
}

/// A single-channel texture: `Y`, else `R`, else RGB whose channels are equal.
pub fn read_exr_single(path: &Path) -> Result<(u32, u32, Vec<f32>), CaptureError> {
    let (w, h, ch) = read_exr_channels(path)?;
    if let Some(y) = find(&ch, "Y") {
        return Ok((w, h, y.clone()));
    }
    match (find(&ch, "R"), find(&ch, "G"), find(&ch, "B")) {
        (Some(r), Some(g), Some(b)) => {
            let bad = r.iter().zip(g).zip(b).position(|((r, g), b)| (r - g).abs() > 1e-6 || (r - b).abs() > 1e-6);
            if let Some(i) = bad {
                return Err(ferr(
                    path,
                    format!("single-channel texture stored as RGB with unequal values at pixel {i}"),
                ));
            }
            Ok((w, h, r.clone()))
        }
        (Some(r), _, _) => Ok((w, h, r.clone())),
        _ => Err(ferr(path, format!("needs a Y or R channel; has {:?}", ch.iter().map(|c| &c.0).collect::<Vec<_>>()))),
    }
}

/// sRGB encoding of a linear value in [0, 1] (the explicit 8-bit I/O edge).
pub fn srgb_encode(x: f32) -> u8 {
    let x = if x.is_finite() { x.clamp(0.0, 1.0) } else { 0.0 };
    let s = if x <= 0.0031308 { 12.92 * x } else { 1.055 * x.powf(1.0 / 2.4) - 0.055 };
    (s * 255.0).round() as u8
}

pub(crate) fn save_png(path: &Path, w: u32, h: u32, rgb: &[[f32; 3]], srgb: bool) -> Result<(), CaptureError> {
    let bytes: Vec<u8> = rgb
        .iter()
        .flat_map(|p| p.map(|x| if srgb { srgb_encode(x) } else { (x.clamp(0.0, 1.0) * 255.0).round() as u8 }))
        .collect();
    image::save_buffer(path, &bytes, w, h, image::ExtendedColorType::Rgb8).map_err(|e| ferr(path, e))
}

/// Exposure that maps the 99th-percentile foreground radiance to 0.9 (previews only).
pub fn preview_exposure(c: &Capture) -> f32 {
    exposure_for(&c.radiance)
}

/// Exposure that maps the 99th-percentile non-zero luminance of `radiance` to 0.9.
pub fn exposure_for(radiance: &[[f32; 3]]) -> f32 {
    let mut lum: Vec<f32> = radiance
        .iter()
        .map(|p| 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2])
        .filter(|x| x.is_finite() && *x > 0.0)
        .collect();
    if lum.is_empty() {
        return 1.0;
    }
    let k = (lum.len() - 1) * 99 / 100;
    let (_, p99, _) = lum.select_nth_unstable_by(k, |a, b| a.total_cmp(b));
    0.9 / p99.max(1e-6)
}

/// Reads and checks `DIR/capture.json`: the required fields and their sanity (the rules for
/// readers in docs/capture-format.md). Every reader of capture folders starts here.
pub fn read_meta(dir: &Path) -> Result<CaptureMeta, CaptureError> {
    let jp = dir.join("capture.json");
    let text = std::fs::read_to_string(&jp).map_err(|e| ferr(&jp, format!("cannot read: {e}")))?;
    let meta: CaptureMeta = serde_json::from_str(&text).map_err(|e| ferr(&jp, format!("malformed: {e}")))?;
    if meta.format != FORMAT {
        return Err(ferr(&jp, format!("format is '{}', expected '{FORMAT}'", meta.format)));
    }
    if meta.width == 0 || meta.height == 0 {
        return Err(ferr(&jp, "width and height must be > 0"));
    }
    let s = glam::Vec3::from(meta.sun_direction);
    if !s.is_finite() || s.length() < 1e-6 {
        return Err(ferr(&jp, "sun_direction must be a finite non-zero vector"));
    }
    if let Some(space) = meta.normal_space.as_deref().filter(|s| *s != "world") {
        return Err(ferr(&jp, format!("normal_space '{space}' is not supported: normals must be world-space")));
    }
    Ok(meta)
}

impl Capture {
    /// Writes the capture folder and PNG previews; returns the files written.
    pub fn write_folder(&self, dir: &Path) -> Result<Vec<PathBuf>, CaptureError> {
        std::fs::create_dir_all(dir).map_err(|e| ferr(dir, e))?;
        let (w, h) = (self.width, self.height);
        let mut out = Vec::new();
        let mut file = |name: &str| {
            let p = dir.join(name);
            out.push(p.clone());
            p
        };
        write_exr_rgb(&file("radiance.exr"), w, h, &self.radiance)?;
        write_exr_rgb(&file("albedo.exr"), w, h, &self.albedo)?;
        write_exr_rgb(&file("normal.exr"), w, h, &self.normal)?;
        write_exr_y(&file("shadow.exr"), w, h, &self.shadow)?;
        write_exr_y(&file("ambient.exr"), w, h, &self.ambient)?;
        write_exr_y(&file("depth.exr"), w, h, &self.depth)?;
        let json = serde_json::to_string_pretty(&self.meta).expect("meta serialises");
        let jp = file("capture.json");
        std::fs::write(&jp, json + "\n").map_err(|e| ferr(&jp, e))?;

        // Previews: sRGB-encoded, auto-exposed PNGs for people, in preview/ so that no reader
        // mistakes them for the PNG textures another writer may put in a capture folder.
        let pdir = dir.join("preview");
        std::fs::create_dir_all(&pdir).map_err(|e| ferr(&pdir, e))?;
        let k = preview_exposure(self);
        let rad: Vec<[f32; 3]> = self.radiance.iter().map(|p| p.map(|x| x * k)).collect();
        save_png(&file("preview/radiance.png"), w, h, &rad, true)?;
        save_png(&file("preview/albedo.png"), w, h, &self.albedo, true)?;
        let nrm: Vec<[f32; 3]> = self
            .normal
            .iter()
            .map(|n| if n.iter().all(|&x| x == 0.0) { [0.0; 3] } else { n.map(|x| x * 0.5 + 0.5) })
            .collect();
        save_png(&file("preview/normal.png"), w, h, &nrm, false)?;
        let grey = |v: &[f32]| v.iter().map(|&x| [x; 3]).collect::<Vec<_>>();
        save_png(&file("preview/shadow.png"), w, h, &grey(&self.shadow), false)?;
        save_png(&file("preview/ambient.png"), w, h, &grey(&self.ambient), false)?;
        let finite: Vec<f32> = self.depth.iter().copied().filter(|d| d.is_finite()).collect();
        let (lo, hi) = finite.iter().fold((f32::MAX, f32::MIN), |(a, b), &d| (a.min(d), b.max(d)));
        let depth: Vec<f32> = self
            .depth
            .iter()
            .map(|&d| if d.is_finite() { 1.0 - (d - lo) / (hi - lo).max(1e-6) * 0.8 } else { 0.0 })
            .collect();
        save_png(&file("preview/depth.png"), w, h, &grey(&depth), false)?;

        // One contact sheet for a quick look: radiance, albedo, normal / sun shadow, sky visibility, depth.
        let srgb = |v: &[[f32; 3]]| v.iter().map(|p| p.map(srgb_encode)).collect::<Vec<[u8; 3]>>();
        let lin = |v: &[[f32; 3]]| {
            v.iter().map(|p| p.map(|x| (x.clamp(0.0, 1.0) * 255.0).round() as u8)).collect::<Vec<[u8; 3]>>()
        };
        let tiles = [
            srgb(&rad),
            srgb(&self.albedo),
            lin(&nrm),
            lin(&grey(&self.shadow)),
            lin(&grey(&self.ambient)),
            lin(&grey(&depth)),
        ];
        let gap = 4u32;
        let (sw, sh) = (3 * w + 2 * gap, 2 * h + gap);
        let mut sheet = image::RgbImage::from_pixel(sw, sh, image::Rgb([32, 32, 32]));
        for (k, tile) in tiles.iter().enumerate() {
            let (ox, oy) = ((k as u32 % 3) * (w + gap), (k as u32 / 3) * (h + gap));
            for y in 0..h {
                for x in 0..w {
                    sheet.put_pixel(ox + x, oy + y, image::Rgb(tile[(y * w + x) as usize]));
                }
            }
        }
        let sp = file("preview/sheet.png");
        sheet.save(&sp).map_err(|e| ferr(&sp, e))?;
        Ok(out)
    }

    /// Reads a `sunsky-capture/1` folder written by sunsky or by anything following the format.
    pub fn read_folder(dir: &Path) -> Result<Capture, CaptureError> {
        let meta = read_meta(dir)?;
        let (w, h) = (meta.width, meta.height);
        let check = |p: &Path, fw: u32, fh: u32| {
            if (fw, fh) != (w, h) {
                Err(ferr(p, format!("is {fw}x{fh}, capture.json says {w}x{h}")))
            } else {
                Ok(())
            }
        };
        let rgb = |name: &str| -> Result<Vec<[f32; 3]>, CaptureError> {
            let p = dir.join(name);
            let (fw, fh, v) = read_exr_rgb(&p)?;
            check(&p, fw, fh)?;
            Ok(v)
        };
        let single = |name: &str| -> Result<Vec<f32>, CaptureError> {
            let p = dir.join(name);
            let (fw, fh, v) = read_exr_single(&p)?;
            check(&p, fw, fh)?;
            Ok(v)
        };
        let normal = rgb("normal.exr")?;
        let depth = if dir.join("depth.exr").exists() {
            single("depth.exr")?
        } else {
            normal.iter().map(|n| if n.iter().any(|&x| x != 0.0) { 1.0 } else { f32::INFINITY }).collect()
        };
        Ok(Capture {
            width: w,
            height: h,
            radiance: rgb("radiance.exr")?,
            albedo: rgb("albedo.exr")?,
            normal,
            shadow: single("shadow.exr")?,
            ambient: single("ambient.exr")?,
            depth,
            meta,
        })
    }
}
