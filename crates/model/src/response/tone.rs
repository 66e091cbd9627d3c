//! Forward tone curves of the kinds phones and game engines deliver photos through: what the
//! tests and `sunsky imperfect` make 8-bit photos with (the fit never sees them: it recovers
//! their inverse from the photo).

use crate::colour::srgb_encode_unit;

/// The curves `forward` knows.
pub const TONE_CURVES: [&str; 5] = ["srgb", "filmic", "gamma1.8", "gamma2.6", "s-curve"];

fn srgb(x: f64) -> f64 {
    srgb_encode_unit(x as f32) as f64
}

/// Curve `name` (one of `TONE_CURVES`) at exposed linear radiance `l`: a code in [0, 1]; None
/// for a name it does not know.
pub fn forward(name: &str, l: f64) -> Option<f64> {
    let l = l.max(0.0);
    Some(match name {
        "srgb" => srgb(l),
        "gamma1.8" => l.min(1.0).powf(1.0 / 1.8),
        "gamma2.6" => l.min(1.0).powf(1.0 / 2.6),
        // Narkowicz's fit of the ACES filmic curve, then the sRGB encoding (as engines deliver).
        "filmic" => srgb((l * (2.51 * l + 0.03)) / (l * (2.43 * l + 0.59) + 0.14)),
        // A contrast S-curve (smoothstep) on the sRGB codes.
        "s-curve" => {
            let v = srgb(l);
            v * v * (3.0 - 2.0 * v)
        }
        _ => return None,
    })
}
