//! The light an outdoor scene is lit with, as the model has it: `La`, the irradiance the sky
//! gives an unoccluded horizontal surface (sky radiance La/pi under the uniform sky), and `Ld`,
//! the sun's irradiance at normal incidence, linear RGB. One type for every layer: the truth a
//! camera view is rendered with, an estimate (`Light<f64>`, as the solver keeps it), the light
//! a composite shades with, capture.json's `truth`.

use glam::Vec3;
use serde::{Deserialize, Serialize};

/// La and Ld, linear RGB (serialised as `{"La": [...], "Ld": [...]}`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Light<T = f32> {
    #[serde(rename = "La")]
    pub la: [T; 3],
    #[serde(rename = "Ld")]
    pub ld: [T; 3],
}

impl<T> Light<T> {
    pub const fn new(la: [T; 3], ld: [T; 3]) -> Self {
        Light { la, ld }
    }
}

impl Light<f32> {
    /// The same light in f64 (an estimate's precision).
    pub fn to_f64(self) -> Light<f64> {
        Light { la: self.la.map(f64::from), ld: self.ld.map(f64::from) }
    }
}

impl Light<f64> {
    /// The same light in f32 (what the renderer and the composite take), rounded once.
    pub fn to_f32(self) -> Light<f32> {
        Light { la: self.la.map(|x| x as f32), ld: self.ld.map(|x| x as f32) }
    }
}

/// The light of one moment: where the sun is (unit vector towards it, world space) and the
/// light. What a protocol plays frame by frame and the real-time loop renders.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lighting {
    pub sun_direction: Vec3,
    pub light: Light,
}
