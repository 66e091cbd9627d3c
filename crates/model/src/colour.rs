//! Colour conversions at the explicit 8-bit edges: sRGB encode and decode, and the exposure
//! previews use. Everything inside sunsky is linear floating point. A leaf module.

/// sRGB encoding of a linear value in [0, 1] to 8 bits (non-finite values encode as 0).
pub fn srgb_encode(x: f32) -> u8 {
    (srgb_encode_unit(x) * 255.0).round() as u8
}

/// sRGB encoding of a linear value in [0, 1] to a code in [0, 1], not yet quantised
/// (non-finite values encode as 0).
pub fn srgb_encode_unit(x: f32) -> f32 {
    let x = if x.is_finite() { x.clamp(0.0, 1.0) } else { 0.0 };
    if x <= 0.0031308 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}

/// sRGB decoding of an encoded value in [0, 1] to linear.
pub fn srgb_decode(v: f32) -> f32 {
    if v <= 0.04045 {
        v / 12.92
    } else {
        ((v + 0.055) / 1.055).powf(2.4)
    }
}

/// Exposure that maps the 99th-percentile non-zero luminance of `radiance` to 0.9 (previews,
/// written frames and compare sheets: never the data).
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_round_trips_every_8_bit_value() {
        for v in 0..=255u8 {
            assert_eq!(srgb_encode(srgb_decode(v as f32 / 255.0)), v);
        }
        assert_eq!(srgb_encode(f32::NAN), 0);
        assert_eq!(srgb_encode(2.0), 255);
    }
}
