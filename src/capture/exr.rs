//! The EXR side of capture folders: named 32-bit float channels, RGB and single-channel
//! textures (`Y`, else `R`, else RGB whose channels are equal).

use super::{ferr, CaptureError};
use ::exr::prelude::{
    read, AnyChannel, AnyChannels, Blocks, Compression, Encoding, FlatSamples, Image, Layer, LayerAttributes,
    LineOrder, ReadChannels, ReadLayers, WritableImage,
};
use std::path::Path;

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
