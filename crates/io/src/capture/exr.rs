//! The EXR side of capture folders: named 32-bit float channels, RGB and single-channel
//! textures (`Y`, else `R`, else RGB whose channels are equal).

use super::error::{ferr, CaptureError};
use ::exr::prelude::{
    read, AnyChannel, AnyChannels, Blocks, Compression, Encoding, FlatSamples, Image, Layer, LayerAttributes,
    LineOrder, ReadChannels, ReadLayers, WritableImage,
};
use std::path::Path;

/// An EXR's first layer: width, height and its channels by name.
pub type Channels = (u32, u32, Vec<(String, Vec<f32>)>);

/// sunsky writes ZIP-compressed scan lines.
pub const WRITE_COMPRESSION: Compression = Compression::ZIP16;

/// Encodes named f32 channels (`w` x `h`, rows from the top) as an OpenEXR file in memory.
pub fn encode_exr_channels(
    w: u32,
    h: u32,
    channels: Vec<(&str, Vec<f32>)>,
    compression: Compression,
) -> Result<Vec<u8>, String> {
    let list: Vec<AnyChannel<FlatSamples>> =
        channels.into_iter().map(|(name, data)| AnyChannel::new(name, FlatSamples::F32(data))).collect();
    let encoding = Encoding { compression, blocks: Blocks::ScanLines, line_order: LineOrder::Increasing };
    let layer =
        Layer::new((w as usize, h as usize), LayerAttributes::default(), encoding, AnyChannels::sort(list.into()));
    let mut bytes = std::io::Cursor::new(Vec::new());
    Image::from_layer(layer).write().to_buffered(&mut bytes).map_err(|e| e.to_string())?;
    Ok(bytes.into_inner())
}

/// Writes named f32 channels (`w` x `h`, rows from the top) with `compression`, atomically
/// (`crate::output`); returns the bytes written (for the capture's file list).
pub fn write_exr_channels(
    path: &Path,
    w: u32,
    h: u32,
    channels: Vec<(&str, Vec<f32>)>,
    compression: Compression,
) -> Result<Vec<u8>, CaptureError> {
    let bytes = encode_exr_channels(w, h, channels, compression).map_err(|e| ferr(path, e))?;
    crate::output::write_file(path, &bytes).map_err(|e| ferr(path, e))?;
    Ok(bytes)
}

fn write_channels(path: &Path, w: u32, h: u32, channels: Vec<(&str, Vec<f32>)>) -> Result<Vec<u8>, CaptureError> {
    write_exr_channels(path, w, h, channels, WRITE_COMPRESSION)
}

pub fn write_exr_rgb(path: &Path, w: u32, h: u32, px: &[[f32; 3]]) -> Result<Vec<u8>, CaptureError> {
    let ch = |k: usize| px.iter().map(|p| p[k]).collect::<Vec<f32>>();
    write_channels(path, w, h, vec![("R", ch(0)), ("G", ch(1)), ("B", ch(2))])
}

/// One channel, named `Y` (OpenEXR's convention for a single luminance-like channel).
pub fn write_exr_y(path: &Path, w: u32, h: u32, px: &[f32]) -> Result<Vec<u8>, CaptureError> {
    write_channels(path, w, h, vec![("Y", px.to_vec())])
}

/// Reads an EXR's first layer: (width, height, channels by name).
pub fn read_exr_channels(path: &Path) -> Result<Channels, CaptureError> {
    if !path.exists() {
        return Err(ferr(path, "missing"));
    }
    let bytes = crate::output::read_input(path, crate::output::MAX_IMAGE_BYTES)
        .map_err(|e| ferr(path, format!("cannot read: {e}")))?;
    decode_exr_channels(path, &bytes)
}

/// Largest EXR side sunsky reads, and most pixels: a header may claim any size, and decoding
/// allocates what it claims before the data can prove it wrong.
pub const MAX_EXR_SIDE: usize = 16384;
pub const MAX_EXR_PIXELS: usize = 1 << 26;

/// Decodes an EXR file's bytes (`path` names it in errors). The header is read first and its
/// size bounded; a decoder panic on a malformed file is an error like any other.
pub fn decode_exr_channels(path: &Path, bytes: &[u8]) -> Result<Channels, CaptureError> {
    let meta = ::exr::meta::MetaData::read_from_buffered(std::io::Cursor::new(bytes), false)
        .map_err(|e| ferr(path, format!("not a readable OpenEXR file: {e}")))?;
    // One part, float channels: a second part would be dropped without a word, and integer
    // samples are IDs or masks, not radiance or a texture.
    if meta.headers.len() > 1 {
        return Err(ferr(
            path,
            format!(
                "is a multi-part OpenEXR ({} parts: {:?}); sunsky reads single-part files (split the part wanted out)",
                meta.headers.len(),
                meta.headers
                    .iter()
                    .map(|h| h.own_attributes.layer_name.as_ref().map(|n| n.to_string()))
                    .collect::<Vec<_>>()
            ),
        ));
    }
    for h in meta.headers.iter() {
        if let Some(c) = h.channels.list.iter().find(|c| c.sample_type == ::exr::meta::attribute::SampleType::U32) {
            return Err(ferr(
                path,
                format!(
                    "channel `{}` holds 32-bit unsigned integers (an ID or mask image): sunsky reads half or float channels",
                    c.name
                ),
            ));
        }
        let (w, hh) = (h.layer_size.0, h.layer_size.1);
        if w > MAX_EXR_SIDE || hh > MAX_EXR_SIDE || w * hh > MAX_EXR_PIXELS {
            return Err(ferr(
                path,
                format!("header says {w}x{hh}; sunsky reads at most {MAX_EXR_SIDE} a side and {MAX_EXR_PIXELS} pixels"),
            ));
        }
    }
    crate::output::catch_quietly(|| decode_checked(path, bytes))
        .unwrap_or_else(|| Err(ferr(path, "not a readable OpenEXR file (the decoder gave up on it)")))
}

fn decode_checked(path: &Path, bytes: &[u8]) -> Result<Channels, CaptureError> {
    let img = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_buffered(std::io::Cursor::new(bytes))
        .map_err(|e| ferr(path, format!("not a readable OpenEXR file: {e}")))?;
    let size = img.layer_data.size;
    let chans: Vec<(String, Vec<f32>)> = img
        .layer_data
        .channel_data
        .list
        .iter()
        .map(|c| (c.name.to_string(), c.sample_data.values_as_f32().collect::<Vec<f32>>()))
        .collect();
    if chans.iter().any(|(_, v)| v.len() != size.0 * size.1) {
        return Err(ferr(path, "has subsampled channels (sunsky reads full-resolution channels only)"));
    }
    Ok((size.0 as u32, size.1 as u32, chans))
}

fn find<'a>(chans: &'a [(String, Vec<f32>)], name: &str) -> Option<&'a Vec<f32>> {
    chans.iter().find(|(n, _)| n == name).map(|(_, v)| v)
}

/// The channel names, `A` (alpha, ignored) left out and sorted: what decides the layout.
fn layout(chans: &[(String, Vec<f32>)]) -> Vec<&str> {
    let mut names: Vec<&str> = chans.iter().map(|c| c.0.as_str()).filter(|n| *n != "A").collect();
    names.sort_unstable();
    names
}

/// An RGB texture: channels `R`, `G`, `B`, or `Y` alone (grey); `A` is ignored. Any other layout
/// (`X`, `Y`, `Z`, a layer prefix, an extra channel) is refused with the channels found.
pub fn read_exr_rgb(path: &Path) -> Result<(u32, u32, Vec<[f32; 3]>), CaptureError> {
    rgb_from_channels(path, read_exr_channels(path)?)
}

pub(super) fn rgb_from_channels(path: &Path, (w, h, ch): Channels) -> Result<(u32, u32, Vec<[f32; 3]>), CaptureError> {
    let (r, g, b) = match layout(&ch)[..] {
        ["B", "G", "R"] => (find(&ch, "R").unwrap(), find(&ch, "G").unwrap(), find(&ch, "B").unwrap()),
        ["Y"] => {
            let y = find(&ch, "Y").unwrap();
            (y, y, y)
        }
        _ => {
            return Err(ferr(
                path,
                format!(
                    "has channels {:?}; an RGB texture needs exactly R, G, B (or Y alone), A ignored",
                    ch.iter().map(|c| &c.0).collect::<Vec<_>>()
                ),
            ))
        }
    };
    Ok((w, h, r.iter().zip(g).zip(b).map(|((r, g), b)| [*r, *g, *b]).collect()))
}

/// A photo's channels: exactly `R`, `G`, `B` (`A` ignored). A `Y`-only image is refused: the
/// estimate is per colour channel, and grey copied to three would fit one channel three times.
pub(super) fn photo_rgb_from_channels(path: &Path, chans: Channels) -> Result<(u32, u32, Vec<[f32; 3]>), CaptureError> {
    if layout(&chans.2)[..] == ["Y"] {
        return Err(ferr(
            path,
            "has only channel Y (a one-channel image): photo mode estimates La and Ld per R, G, B channel and needs R, G, B",
        ));
    }
    rgb_from_channels(path, chans)
}

/// A single-channel texture: `Y` alone, `R` alone, or `R`, `G`, `B` whose values are equal; `A`
/// is ignored and any other layout refused with the channels found.
pub fn read_exr_single(path: &Path) -> Result<(u32, u32, Vec<f32>), CaptureError> {
    single_from_channels(path, read_exr_channels(path)?)
}

pub(super) fn single_from_channels(path: &Path, (w, h, ch): Channels) -> Result<(u32, u32, Vec<f32>), CaptureError> {
    match layout(&ch)[..] {
        ["Y"] => Ok((w, h, find(&ch, "Y").unwrap().clone())),
        ["R"] => Ok((w, h, find(&ch, "R").unwrap().clone())),
        ["B", "G", "R"] => {
            let (r, g, b) = (find(&ch, "R").unwrap(), find(&ch, "G").unwrap(), find(&ch, "B").unwrap());
            let bad = r.iter().zip(g).zip(b).position(|((r, g), b)| (r - g).abs() > 1e-6 || (r - b).abs() > 1e-6);
            if let Some(i) = bad {
                return Err(ferr(
                    path,
                    format!("single-channel texture stored as RGB with unequal values at pixel {i}"),
                ));
            }
            Ok((w, h, r.clone()))
        }
        _ => Err(ferr(
            path,
            format!(
                "has channels {:?}; a single-channel texture needs Y alone, R alone or equal R, G, B (A ignored)",
                ch.iter().map(|c| &c.0).collect::<Vec<_>>()
            ),
        )),
    }
}
