//! Photos read strictly (docs/hardening.md, "Photos"): truncated or corrupt files, one-channel
//! images, integer and multi-part EXRs and negative radiance are refused naming the file; an
//! EXIF orientation is applied and said; `--exposure` is checked as typed.

use exr::prelude::*;
use std::path::{Path, PathBuf};
use sunsky_io::photo::{parse_exposure, read_photo};
use sunsky_testkit::hostile::exif_orientation;
use sunsky_testkit::tempdir;

/// A 64x48 colour gradient, 8-bit sRGB, none of it clipped.
fn rgb8() -> Vec<u8> {
    (0..64 * 48).flat_map(|i| [20 + (i % 64) as u8 * 3, 30 + (i / 64) as u8 * 4, 120]).collect()
}

fn jpeg_bytes(exif: Option<Vec<u8>>) -> Vec<u8> {
    use image::ImageEncoder;
    let mut out = Vec::new();
    let mut enc = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 95);
    if let Some(e) = exif {
        enc.set_exif_metadata(e).unwrap();
    }
    enc.write_image(&rgb8(), 64, 48, image::ExtendedColorType::Rgb8).unwrap();
    out
}

fn png_bytes(data: &[u8], ct: image::ExtendedColorType) -> Vec<u8> {
    let mut out = Vec::new();
    image::ImageEncoder::write_image(image::codecs::png::PngEncoder::new(&mut out), data, 64, 48, ct).unwrap();
    out
}

fn exr_bytes(channels: Vec<(&str, Vec<f32>)>) -> Vec<u8> {
    sunsky_io::capture::encode_exr_channels(64, 48, channels, Compression::ZIP16).unwrap()
}

fn put(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

fn refused(p: &Path, needle: &str) {
    match read_photo(p, 1.0) {
        Ok(ph) => panic!(
            "{}: read as a {}x{} {} photo; should be refused ({needle})",
            p.display(),
            ph.width,
            ph.height,
            ph.kind
        ),
        Err(e) => {
            let m = e.to_string();
            assert!(m.contains(&p.display().to_string()), "{m}: names the file");
            assert!(m.contains(needle), "{m}: should say {needle}");
        }
    }
}

/// A JPEG cut to 10 %, 50 % or 90 % of its bytes is an error (the lenient decoder made the
/// missing part grey and fitted it); the whole file reads. PNG and EXR cut short stay refused.
#[test]
fn truncated_photos_are_refused() {
    let dir = tempdir();
    let jpg = jpeg_bytes(None);
    let whole = read_photo(&put(dir.path(), "whole.jpg", &jpg), 1.0).unwrap();
    assert_eq!((whole.width, whole.height, whole.kind), (64, 48, "jpeg"));
    for pct in [10, 50, 90] {
        let p = put(dir.path(), &format!("cut{pct}.jpg"), &jpg[..jpg.len() * pct / 100]);
        refused(&p, "jpeg");
    }
    let png = png_bytes(&rgb8(), image::ExtendedColorType::Rgb8);
    refused(&put(dir.path(), "cut.png", &png[..png.len() / 2]), "png");
    let n = 64 * 48;
    let exr = exr_bytes(vec![("R", vec![0.5; n]), ("G", vec![0.5; n]), ("B", vec![0.5; n])]);
    refused(&put(dir.path(), "cut.exr", &exr[..exr.len() / 2]), "OpenEXR");
}

/// Grey photos are refused by name: the estimate is per colour channel, and grey copied to
/// three channels fits one channel three times.
#[test]
fn one_channel_photos_are_refused() {
    use image::ExtendedColorType as C;
    let dir = tempdir();
    let grey8: Vec<u8> = (0..64 * 48).map(|i| 20 + (i % 200) as u8).collect();
    refused(&put(dir.path(), "grey.png", &png_bytes(&grey8, C::L8)), "one-channel");
    let grey16: Vec<u8> = grey8.iter().flat_map(|&v| (v as u16 * 200).to_ne_bytes()).collect();
    refused(&put(dir.path(), "grey16.png", &png_bytes(&grey16, C::L16)), "one-channel");
    let ga: Vec<u8> = grey8.iter().flat_map(|&v| [v, 255]).collect();
    refused(&put(dir.path(), "greya.png", &png_bytes(&ga, C::La8)), "one-channel");
    let mut jpg = Vec::new();
    image::ImageEncoder::write_image(image::codecs::jpeg::JpegEncoder::new(&mut jpg), &grey8, 64, 48, C::L8).unwrap();
    refused(&put(dir.path(), "grey.jpg", &jpg), "one-channel");
    refused(&put(dir.path(), "y.exr", &exr_bytes(vec![("Y", vec![0.4; 64 * 48])])), "only channel Y");
    // Colour with alpha is colour.
    let rgba: Vec<u8> = rgb8().chunks(3).flat_map(|p| [p[0], p[1], p[2], 255]).collect();
    read_photo(&put(dir.path(), "rgba.png", &png_bytes(&rgba, C::Rgba8)), 1.0).unwrap();
}

/// An EXR of unsigned integers (an ID or mask) is not radiance, and a multi-part EXR is not
/// read as its first part.
#[test]
fn integer_and_multi_part_exrs_are_refused() {
    let dir = tempdir();
    let n = 64 * 48;
    let ids = |name: &'static str| AnyChannel::new(name, FlatSamples::U32((0..n as u32).collect()));
    let layer = Layer::new(
        (64, 48),
        LayerAttributes::default(),
        Encoding::FAST_LOSSLESS,
        AnyChannels::sort(vec![ids("R"), ids("G"), ids("B")].into()),
    );
    let mut bytes = std::io::Cursor::new(Vec::new());
    Image::from_layer(layer).write().to_buffered(&mut bytes).unwrap();
    refused(&put(dir.path(), "ids.exr", bytes.get_ref()), "unsigned integers");
    // The same refusal for capture textures: they are read by the same decoder.
    let e = sunsky_io::capture::read_exr_rgb(&dir.path().join("ids.exr")).unwrap_err().to_string();
    assert!(e.contains("unsigned integers"), "{e}");

    let rgb = |v: f32| {
        AnyChannels::sort(
            vec![
                AnyChannel::new("R", FlatSamples::F32(vec![v; n])),
                AnyChannel::new("G", FlatSamples::F32(vec![v; n])),
                AnyChannel::new("B", FlatSamples::F32(vec![v; n])),
            ]
            .into(),
        )
    };
    let part = |name: &str, v: f32| Layer::new((64, 48), LayerAttributes::named(name), Encoding::FAST_LOSSLESS, rgb(v));
    let img = Image::from_layers(
        ImageAttributes::new(IntegerBounds::from_dimensions((64, 48))),
        vec![part("beauty", 0.5), part("albedo", 0.2)],
    );
    let mut bytes = std::io::Cursor::new(Vec::new());
    img.write().to_buffered(&mut bytes).unwrap();
    refused(&put(dir.path(), "parts.exr", bytes.get_ref()), "multi-part");
}

/// Radiance is >= 0: a photo with negative pixels is refused with how many and where, not
/// fitted (and composited below the photo's minimum).
#[test]
fn negative_radiance_is_refused() {
    let dir = tempdir();
    let n = 64 * 48;
    let mut r = vec![0.3; n];
    r[64 * 2 + 5] = -1.0;
    r[100] = -0.001;
    let p = put(dir.path(), "neg.exr", &exr_bytes(vec![("R", r), ("G", vec![0.3; n]), ("B", vec![0.3; n])]));
    refused(&p, "2 pixels have a negative channel (the first at (36, 1)");
    // Non-finite pixels are the estimator's to count (an honest status), not the reader's.
    let mut g = vec![0.3; n];
    g[7] = f32::NAN;
    let p = put(dir.path(), "nan.exr", &exr_bytes(vec![("R", vec![0.3; n]), ("G", g), ("B", vec![0.3; n])]));
    assert!(read_photo(&p, 1.0).unwrap().radiance[7][1].is_nan());
}

/// A phone's "rotate 90" is applied (the photo is as the camera saw it) and said.
#[test]
fn exif_orientation_is_applied_and_said() {
    let dir = tempdir();
    let plain = read_photo(&put(dir.path(), "plain.jpg", &jpeg_bytes(None)), 1.0).unwrap();
    assert_eq!(plain.orientation, None);
    let turned = read_photo(&put(dir.path(), "turned.jpg", &jpeg_bytes(Some(exif_orientation(6)))), 1.0).unwrap();
    assert_eq!((turned.width, turned.height), (48, 64), "rotated 90 degrees");
    assert_eq!(turned.orientation, Some("EXIF orientation applied: rotated 90 degrees clockwise"));
    // Clockwise: the stored image's bottom-left pixel is the turned one's top-left.
    let stored = |x: usize, y: usize| plain.radiance[y * 64 + x];
    let close = |a: [f32; 3], b: [f32; 3]| a.iter().zip(&b).all(|(a, b)| (a - b).abs() < 0.02);
    assert!(close(turned.radiance[0], stored(0, 47)), "{:?} vs {:?}", turned.radiance[0], stored(0, 47));
    assert!(close(turned.radiance[47], stored(0, 0)), "{:?} vs {:?}", turned.radiance[47], stored(0, 0));
    // 1: "as stored".
    let same = read_photo(&put(dir.path(), "same.jpg", &jpeg_bytes(Some(exif_orientation(1)))), 1.0).unwrap();
    assert_eq!((same.width, same.height, same.orientation), (64, 48, None));
}

/// `--exposure` as typed: 1e300 and 1e-300 are named as given (as f32 they were inf and 0).
#[test]
fn exposure_is_checked_as_typed() {
    assert_eq!(parse_exposure("1.5"), Ok(1.5));
    assert_eq!(parse_exposure("1e-9"), Ok(1e-9));
    for bad in ["1e300", "1e-300", "0", "-1", "nan", "inf", "1e10"] {
        let e = parse_exposure(bad).unwrap_err();
        assert!(e.contains(bad) && e.contains("1e-9..=1e9"), "{bad}: {e}");
    }
    assert!(parse_exposure("x").unwrap_err().contains("not a number"));
    let dir = tempdir();
    let p = put(dir.path(), "p.jpg", &jpeg_bytes(None));
    assert!(read_photo(&p, 1e-12).unwrap_err().to_string().contains("--exposure"));
    // What the flag accepts, the reader takes (1e-9 as f32 lies a little below 1e-9 as f64).
    read_photo(&p, parse_exposure("1e-9").unwrap()).unwrap();
    read_photo(&p, parse_exposure("1e9").unwrap()).unwrap();
}

/// A JPEG whose header claims 16000x16000 (within zune's 16384 a side, 256 M pixels) is
/// refused from its header, before the strict decoder allocates 768 MB for it.
#[test]
fn a_jpeg_header_claiming_a_huge_size_is_refused_before_decoding() {
    let mut jpg = jpeg_bytes(None);
    let sof = jpg.windows(2).position(|w| w == [0xff, 0xc0]).expect("a baseline JPEG has SOF0");
    jpg[sof + 5..sof + 9].copy_from_slice(&[0x3e, 0x80, 0x3e, 0x80]); // height, width: 16000
    let dir = tempdir();
    refused(&put(dir.path(), "huge.jpg", &jpg), "header says 16000x16000");
}
