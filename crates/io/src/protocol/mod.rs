//! The thesis's evaluation protocols as light over time: the day cycle
//! (`shared/reference/thesis-protocols.json`, `day_cycle`) and steps between fixed settings
//! (`sun_colour` and the other static protocols, held for some frames each).
//!
//! Colours in the thesis are Unity RGB8 values. The protocol reads them as value/255 (the
//! evaluation issue: "sky (186,226,255)/255"), which is how the thesis compared its estimates;
//! `DayCycle::srgb` decodes them as sRGB instead. Either way the result is linear. Sun strength
//! 1.0 and the hemisphere colour at total strength 1 ("1/l each" over l lights) make
//! Ld = colour(sun) and La = colour(sky).

pub mod thesis;

use glam::Vec3;
use sunsky_model::colour::srgb_decode;
use sunsky_model::sun::sun_direction_from_angles;
pub use sunsky_model::{Light, Lighting};

/// Sunrise to sunset over `frames` frames, then again (frame `frames` is the next sunrise).
///
/// The thesis gives no sun path; sunsky's: azimuth from 90 deg (+X, east) through 180 deg to
/// 270 deg, elevation `min + (max - min) sin(pi t)` with t in [0, 1] over the cycle. The sun's
/// colour goes linearly (in RGB8) from `sun_start` to `sun_end`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DayCycle {
    pub frames: u32,
    pub sun_start_rgb8: [u8; 3],
    pub sun_end_rgb8: [u8; 3],
    pub sky_rgb8: [u8; 3],
    pub min_elevation_deg: f32,
    pub max_elevation_deg: f32,
    /// Decode the RGB8 colours as sRGB (default: value/255, the thesis's reading).
    pub srgb: bool,
}

impl Default for DayCycle {
    /// The thesis's values: 400 frames, sun (183,27,27) to (255,244,214), sky (186,226,255).
    fn default() -> Self {
        DayCycle {
            frames: 400,
            sun_start_rgb8: [183, 27, 27],
            sun_end_rgb8: [255, 244, 214],
            sky_rgb8: [186, 226, 255],
            min_elevation_deg: 10.0,
            max_elevation_deg: 60.0,
            srgb: false,
        }
    }
}

impl DayCycle {
    /// Position in the cycle of `frame` (0-based): 0 at sunrise, 1 at sunset.
    pub fn phase(&self, frame: u64) -> f32 {
        let n = self.frames.max(2) as u64;
        (frame % n) as f32 / (n - 1) as f32
    }

    pub fn at(&self, frame: u64) -> Lighting {
        let t = self.phase(frame);
        let el = self.min_elevation_deg
            + (self.max_elevation_deg - self.min_elevation_deg) * (std::f32::consts::PI * t).sin();
        let az = 90.0 + 180.0 * t;
        let decode = |v: f32| if self.srgb { srgb_decode(v / 255.0) } else { v / 255.0 };
        let lerp = |k: usize| {
            let (a, b) = (self.sun_start_rgb8[k] as f32, self.sun_end_rgb8[k] as f32);
            decode(a + (b - a) * t)
        };
        Lighting {
            sun_direction: sun_direction_from_angles(el, az),
            light: Light::new(self.sky_rgb8.map(|c| decode(c as f32)), [lerp(0), lerp(1), lerp(2)]),
        }
    }
}

/// Fixed light settings held for `frames_per_step` frames each, in turn (then again): a step
/// change of the light every `frames_per_step` frames. The sun stands at `sun_direction`, or
/// moves along `sun_path` when that is set.
#[derive(Clone, Debug, PartialEq)]
pub struct LightSteps {
    pub frames_per_step: u32,
    pub sun_direction: Vec3,
    /// When set, the sun moves along this day cycle (its colour is still the steps'): steps on
    /// top of the frame-to-frame jitter of a moving sun.
    pub sun_path: Option<DayCycle>,
    pub la: Vec<[f32; 3]>,
    pub ld: Vec<[f32; 3]>,
}

impl LightSteps {
    /// The thesis's sun-colour protocol (its four settings; sky fixed) under `sun_direction`.
    pub fn sun_colour(sun_direction: Vec3, frames_per_step: u32) -> Self {
        let t = thesis::ThesisProtocols::embedded().sun_colour;
        let f = |v: &[f64; 3]| v.map(|x| x as f32);
        LightSteps {
            frames_per_step,
            sun_direction: sun_direction.normalize(),
            sun_path: None,
            la: t.true_la.iter().map(f).collect(),
            ld: t.true_ld.iter().map(f).collect(),
        }
    }

    /// Why the steps cannot be played, if they cannot.
    pub fn check(&self) -> Result<(), String> {
        if self.la.is_empty() || self.la.len() != self.ld.len() || self.frames_per_step == 0 {
            return Err(format!(
                "light steps: {} La and {} Ld settings (need as many of each, at least one), {} frames per step (need >= 1)",
                self.la.len(),
                self.ld.len(),
                self.frames_per_step
            ));
        }
        Ok(())
    }

    /// The step of `frame` (0-based).
    pub fn step(&self, frame: u64) -> usize {
        (frame / self.frames_per_step.max(1) as u64) as usize % self.la.len().min(self.ld.len()).max(1)
    }

    pub fn at(&self, frame: u64) -> Lighting {
        let k = self.step(frame);
        let sun_direction = self.sun_path.map_or(self.sun_direction, |c| c.at(frame).sun_direction);
        Lighting { sun_direction, light: Light::new(self.la[k], self.ld[k]) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn day_cycle_runs_from_red_sunrise_to_white_sunset() {
        let d = DayCycle::default();
        let (a, m, b) = (d.at(0), d.at(200), d.at(399));
        let (la, ld) = (|l: &Lighting| l.light.la, |l: &Lighting| l.light.ld);
        assert!((ld(&a)[0] - 183.0 / 255.0).abs() < 1e-6);
        assert!((ld(&b)[2] - 214.0 / 255.0).abs() < 1e-6);
        assert!((la(&a)[1] - 226.0 / 255.0).abs() < 1e-6);
        assert!(ld(&a)[0] / ld(&a)[2] > 6.0 && ld(&b)[0] / ld(&b)[2] < 1.2);
        let s = DayCycle { srgb: true, ..d }.at(0);
        assert!((ld(&s)[0] - srgb_decode(183.0 / 255.0)).abs() < 1e-6 && ld(&s)[0] / ld(&s)[2] > 20.0);
        assert!(m.sun_direction.y > a.sun_direction.y && a.sun_direction.y > 0.0);
        assert!(a.sun_direction.x > 0.9 && b.sun_direction.x < -0.9);
        assert_eq!(d.at(400), d.at(0));
        assert!((a.sun_direction.length() - 1.0).abs() < 1e-5);
    }
}
