//! Photos as the camera view (photo mode): OpenEXR (linear RGB float) or PNG/JPEG (sRGB), read
//! strictly. A photo is refused, naming the file, when it is truncated or corrupt (JPEG in the
//! decoder's strict mode), one-channel (grey), an integer EXR (an ID or mask image), a
//! multi-part EXR, or holds negative radiance; an EXIF orientation is applied and said
//! (docs/hardening.md, "Photos").

use crate::estimate_io::InputError;
use std::path::Path;
use sunsky_model::colour::srgb_decode;

fn ferr(p: &Path, m: impl std::fmt::Display) -> InputError {
    InputError::File { file: p.display().to_string(), message: m.to_string() }
}

/// The exposures a photo may be divided by: beyond these an f32 image value / exposure
/// overflows or flushes to zero, and no camera is that far off.
pub const EXPOSURE_MIN: f64 = 1e-9;
pub const EXPOSURE_MAX: f64 = 1e9;

/// `--exposure`'s value, checked as typed (f64: `1e300` is named as given, not as `inf`).
pub fn parse_exposure(s: &str) -> Result<f32, String> {
    let v: f64 = s.trim().parse().map_err(|_| format!("'{s}' is not a number"))?;
    if !(EXPOSURE_MIN..=EXPOSURE_MAX).contains(&v) {
        return Err(format!("{s} is outside {EXPOSURE_MIN:e}..={EXPOSURE_MAX:e} (image value / exposure = radiance)"));
    }
    Ok(v as f32)
}

/// A photograph used as the camera view (photo mode): linear RGB radiance in the photo's units
/// divided by the exposure, exactly as read (nothing raised or clamped, so that a composite can
/// return the photo's pixels bit for bit), with the pixels an 8-bit source does not measure.
#[derive(Clone, Debug)]
pub struct Photo {
    pub width: u32,
    pub height: u32,
    pub radiance: Vec<[f32; 3]>,
    /// A channel saturated (255) or crushed (0) in an 8/16-bit source: not a measurement.
    pub clipped: Vec<bool>,
    /// LDR sources: radiance at or above this is clipped (1 / exposure); None for EXR.
    pub clip_level: Option<f32>,
    /// "exr", "png" or "jpeg" ("linear": handed over in memory).
    pub kind: &'static str,
    /// What the image was divided by (`--exposure`; 1 for linear radiance handed over).
    pub exposure: f32,
    /// The EXIF orientation applied to the decoded pixels (None: the file has none, or says
    /// "as stored").
    pub orientation: Option<&'static str>,
    /// An 8/16-bit source's codes in [0, 1] as stored (before any curve): what the camera's
    /// response is fitted to (`--response auto`). None for linear sources.
    pub codes: Option<Vec<[f32; 3]>>,
    /// The inverse response `codes` were read through into `radiance` (`read_photo`: the sRGB
    /// curve; `read_through`: the one given). None for linear sources. A composite goes back
    /// through its forward curve, into the photo's own tone.
    pub curve: Option<sunsky_model::response::InverseResponse>,
}

impl Photo {
    /// Linear radiance handed over in memory (a host's image, a path tracer's): nothing
    /// clipped, exposure 1.
    pub fn linear(width: u32, height: u32, radiance: Vec<[f32; 3]>) -> Photo {
        let n = radiance.len();
        Photo {
            width,
            height,
            radiance,
            clipped: vec![false; n],
            clip_level: None,
            kind: "linear",
            exposure: 1.0,
            orientation: None,
            codes: None,
            curve: None,
        }
    }

    /// The radiance the estimator reads: clipped pixels raised to the clip level, which its
    /// usable-pixel rule refuses (`EstimateOptions::clip_level`).
    pub fn estimate_radiance(&self) -> Vec<[f32; 3]> {
        match self.clip_level {
            None => self.radiance.clone(),
            Some(clip) => {
                self.radiance.iter().zip(&self.clipped).map(|(r, &c)| if c { [clip; 3] } else { *r }).collect()
            }
        }
    }
}

impl Photo {
    /// An 8-bit photo handed over as its codes (in [0, 1], `value / 255`), read as a PNG is
    /// (`read_photo`): through the sRGB curve, divided by `exposure`; a channel at 0 or 1 is
    /// clipped.
    pub fn from_codes(width: u32, height: u32, codes: Vec<[f32; 3]>, exposure: f32) -> Photo {
        let radiance = codes.iter().map(|c| c.map(|v| srgb_decode(v) / exposure)).collect();
        let clipped = codes.iter().map(|c| c.iter().any(|&v| v <= 0.0 || v >= 1.0)).collect();
        Photo {
            radiance,
            clipped,
            clip_level: Some(1.0 / exposure),
            kind: "png",
            exposure,
            codes: Some(codes),
            curve: Some(sunsky_model::response::InverseResponse::srgb()),
            ..Photo::linear(width, height, Vec::new())
        }
    }

    /// This 8/16-bit photo with its codes read through the inverse response `g` (divided by
    /// the exposure) instead of the sRGB curve: `--response linear|FILE|auto`. The clipped
    /// pixels and the clip level (`g(1) = 1` over the exposure) stay. None for a linear photo.
    pub fn read_through(&self, g: &sunsky_model::response::InverseResponse) -> Option<Photo> {
        let codes = self.codes.as_ref()?;
        let e = self.exposure;
        let radiance = codes.iter().map(|c| c.map(|v| g.eval(v as f64) as f32 / e)).collect();
        Some(Photo { radiance, clip_level: Some(g.eval(1.0) as f32 / e), curve: Some(g.clone()), ..self.clone() })
    }
}

/// A camera response file (`--response FILE`): sunsky's own JSON with the curve, that is an
/// object with `basis` and `coefs` (`InverseResponse::from_coefs`), or one that holds it as
/// `response` (what `estimate --response auto --json` prints; of many lines, the first).
pub fn read_response(p: &Path) -> Result<sunsky_model::response::InverseResponse, InputError> {
    let text = crate::output::read_input_text(p, crate::output::MAX_TEXT_BYTES)
        .map_err(|e| ferr(p, format!("cannot read: {e}")))?;
    let mut stream = serde_json::Deserializer::from_str(&text).into_iter::<serde_json::Value>();
    let v = match stream.next() {
        Some(Ok(v)) => v,
        Some(Err(e)) => return Err(ferr(p, format!("not JSON: {e}"))),
        None => return Err(ferr(p, "is empty: expected a JSON object with the curve's basis and coefs")),
    };
    let obj = if v.get("coefs").is_some() { &v } else { v.get("response").unwrap_or(&serde_json::Value::Null) };
    if obj.is_null() {
        return Err(ferr(
            p,
            "has no curve: expected an object with \"basis\" and \"coefs\" (or \"response\" holding them, as \
             estimate --response auto --json writes; with --response srgb there is none)",
        ));
    }
    let basis: Vec<String> = serde_json::from_value(obj.get("basis").cloned().unwrap_or_default())
        .map_err(|e| ferr(p, format!("\"basis\": expected a list of names: {e}")))?;
    let coefs: Vec<f64> = serde_json::from_value(obj.get("coefs").cloned().unwrap_or_default())
        .map_err(|e| ferr(p, format!("\"coefs\": expected a list of numbers: {e}")))?;
    sunsky_model::response::InverseResponse::from_coefs(&basis, &coefs).map_err(|m| ferr(p, m))
}

/// The first pixel with a negative channel, and how many there are: radiance is >= 0, and a
/// negative value (a black level subtracted twice, a colour matrix out of gamut) would be fitted
/// as a measurement and composited below the photo's range.
pub fn negative_pixels(radiance: &[[f32; 3]]) -> Option<(usize, usize)> {
    let first = radiance.iter().position(|p| p.iter().any(|&x| x < 0.0))?;
    Some((first, radiance[first..].iter().filter(|p| p.iter().any(|&x| x < 0.0)).count()))
}

fn refuse_negative(p: &Path, w: u32, radiance: &[[f32; 3]]) -> Result<(), InputError> {
    match negative_pixels(radiance) {
        None => Ok(()),
        Some((i, n)) => Err(ferr(
            p,
            format!(
                "{n} pixels have a negative channel (the first at ({}, {}): {:?}); radiance cannot be negative: \
                 clamp the image at 0 before",
                i as u32 % w,
                i as u32 / w,
                radiance[i]
            ),
        )),
    }
}

/// Reads a photo: OpenEXR (linear RGB float) or PNG/JPEG (sRGB decoded to linear), divided by
/// `exposure`. The format is taken from the file's first bytes, not its name.
pub fn read_photo(p: &Path, exposure: f32) -> Result<Photo, InputError> {
    // In f32, as parse_exposure hands it over (1e-9 as f32 is a little below 1e-9 as f64).
    if !(exposure.is_finite() && (EXPOSURE_MIN as f32..=EXPOSURE_MAX as f32).contains(&exposure)) {
        return Err(ferr(p, format!("--exposure {exposure} must be in {EXPOSURE_MIN:e}..={EXPOSURE_MAX:e}")));
    }
    let bytes = crate::output::read_input(p, crate::output::MAX_IMAGE_BYTES)
        .map_err(|e| ferr(p, format!("cannot read: {e}")))?;
    let scale = |v: [f32; 3]| if exposure == 1.0 { v } else { v.map(|x| x / exposure) };
    if bytes.starts_with(&[0x76, 0x2f, 0x31, 0x01]) {
        let (w, h, v) = crate::capture::exr_photo_from_bytes(p, &bytes)?;
        refuse_negative(p, w, &v)?;
        let n = v.len();
        return Ok(Photo {
            radiance: v.into_iter().map(scale).collect(),
            clipped: vec![false; n],
            kind: "exr",
            exposure,
            ..Photo::linear(w, h, Vec::new())
        });
    }
    let kind = if bytes.starts_with(b"\x89PNG") {
        "png"
    } else if bytes.starts_with(&[0xff, 0xd8, 0xff]) {
        "jpeg"
    } else {
        return Err(ferr(p, "is neither OpenEXR, PNG nor JPEG (by its first bytes)"));
    };
    let (img, orientation) = crate::output::catch_quietly(|| decode_ldr(p, &bytes, kind))
        .ok_or_else(|| ferr(p, "the image decoder failed on this file"))??;
    let (w, h) = (img.width(), img.height());
    if w == 0 || h == 0 || w as usize > crate::capture::MAX_EXR_SIDE || h as usize > crate::capture::MAX_EXR_SIDE {
        return Err(ferr(p, format!("is {w}x{h}: each side must be in 1..={}", crate::capture::MAX_EXR_SIDE)));
    }
    let rgba = img.to_rgba16();
    let mut radiance = Vec::with_capacity((w * h) as usize);
    let mut clipped = Vec::with_capacity((w * h) as usize);
    let mut codes = Vec::with_capacity((w * h) as usize);
    for px in rgba.pixels() {
        let [r, g, b, _] = px.0;
        let code = [r, g, b].map(|v| v as f32 / 65535.0);
        codes.push(code);
        radiance.push(scale(code.map(srgb_decode)));
        // Blown-out (max) or crushed (0) channels carry no measurement.
        clipped.push([r, g, b].iter().any(|&v| v == u16::MAX || v == 0));
    }
    Ok(Photo {
        radiance,
        clipped,
        clip_level: Some(1.0 / exposure),
        kind,
        exposure,
        orientation,
        codes: Some(codes),
        curve: Some(sunsky_model::response::InverseResponse::srgb()),
        ..Photo::linear(w, h, Vec::new())
    })
}

/// Decodes a PNG or JPEG strictly: a JPEG through zune-jpeg's strict mode first (a truncated
/// file is an error there, where the lenient decoder fills the missing rows with grey), colour
/// only (RGB or RGBA, 8 or 16 bits), then the EXIF orientation applied.
fn decode_ldr(p: &Path, bytes: &[u8], kind: &str) -> Result<(image::DynamicImage, Option<&'static str>), InputError> {
    use image::ImageDecoder;
    if kind == "jpeg" {
        let options = zune_core::options::DecoderOptions::default().set_strict_mode(true);
        let mut strict = zune_jpeg::JpegDecoder::new_with_options(std::io::Cursor::new(bytes), options);
        strict.decode_headers().map_err(|e| ferr(p, format!("not a readable jpeg (strict decoding): {e}")))?;
        // The size the header claims, bounded before the decoder allocates it.
        let (w, h) = strict.info().map_or((0, 0), |i| (i.width as usize, i.height as usize));
        let side = crate::capture::MAX_EXR_SIDE;
        if w == 0 || h == 0 || w > side || h > side || w * h > crate::capture::MAX_EXR_PIXELS {
            return Err(ferr(p, format!("header says {w}x{h}: each side must be in 1..={side}, at most 2^26 pixels")));
        }
        strict.decode().map_err(|e| ferr(p, format!("not a readable jpeg (strict decoding): {e}")))?;
    }
    let reader = image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| ferr(p, format!("not a readable {kind}: {e}")))?;
    let mut decoder = reader.into_decoder().map_err(|e| ferr(p, format!("not a readable {kind}: {e}")))?;
    use image::ColorType::*;
    match decoder.color_type() {
        Rgb8 | Rgba8 | Rgb16 | Rgba16 => {}
        L8 | La8 | L16 | La16 => {
            return Err(ferr(
                p,
                format!(
                    "is a one-channel (grey) {kind} ({:?}): photo mode estimates La and Ld per R, G, B channel and \
                     needs a colour image (RGB or RGBA)",
                    decoder.color_type()
                ),
            ))
        }
        other => return Err(ferr(p, format!("has colour type {other:?}; photo mode reads RGB or RGBA, 8 or 16 bits"))),
    }
    let orientation = decoder.orientation().map_err(|e| ferr(p, format!("not a readable {kind}: {e}")))?;
    let mut img =
        image::DynamicImage::from_decoder(decoder).map_err(|e| ferr(p, format!("not a readable {kind}: {e}")))?;
    img.apply_orientation(orientation);
    Ok((img, orientation_words(orientation)))
}

/// How the EXIF orientation turned the stored pixels (None: as stored).
fn orientation_words(o: image::metadata::Orientation) -> Option<&'static str> {
    use image::metadata::Orientation::*;
    Some(match o {
        NoTransforms => return None,
        Rotate90 => "EXIF orientation applied: rotated 90 degrees clockwise",
        Rotate180 => "EXIF orientation applied: rotated 180 degrees",
        Rotate270 => "EXIF orientation applied: rotated 90 degrees counter-clockwise",
        FlipHorizontal => "EXIF orientation applied: mirrored left to right",
        FlipVertical => "EXIF orientation applied: mirrored top to bottom",
        Rotate90FlipH => "EXIF orientation applied: rotated 90 degrees clockwise and mirrored",
        Rotate270FlipH => "EXIF orientation applied: rotated 90 degrees counter-clockwise and mirrored",
    })
}
