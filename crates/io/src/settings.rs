//! Checks of settings, written once: the library's settings types (`RenderConfig`,
//! `FrameParams`, `LoopSettings`, `InsertSettings`) check themselves with these, and the
//! command line and the C ABI both call those checks, naming the field their own way
//! (`--ref-lights` on the command line, `settings.ref_lights` in C). A leaf module.

use std::fmt::Display;

/// A setting out of its range: which field (snake_case, as the library names it) and why.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct SettingError {
    pub field: &'static str,
    /// A sentence naming the value and the rule it breaks.
    pub message: String,
}

impl SettingError {
    pub fn new(field: &'static str, message: impl Into<String>) -> Self {
        SettingError { field, message: message.into() }
    }

    /// The error as a command line says it: `--ref-lights: ref lights 0 must be within ...`.
    /// Fields whose flag is spelled otherwise are renamed; fields no flag sets (the scene
    /// file's light, say) are named as they are.
    pub fn for_flag(&self) -> String {
        let flag = match self.field {
            "batch_layers" => "--batch".to_string(),
            "sun_direction" => "--sun-dir".to_string(),
            "cycle_frames" | "lights" | "ref_lights" | "c_ref_lights" | "width" | "height" | "shadow_res"
            | "ref_shadow_res" | "slots" | "la" | "ld" | "at" | "radius" | "albedo" | "bounces"
            | "bounce_directions" | "bounce_res" | "footprint" | "photo" | "response" => {
                format!("--{}", self.field.replace('_', "-"))
            }
            f => f.to_string(),
        };
        format!("{flag}: {}", self.message)
    }
}

/// `value` must lie within `lo..=hi`; `what` names it in the message.
pub fn within<T: PartialOrd + Display>(
    field: &'static str,
    what: &str,
    value: T,
    lo: T,
    hi: T,
) -> Result<(), SettingError> {
    if value >= lo && value <= hi {
        Ok(())
    } else {
        Err(SettingError::new(field, format!("{what} {value} must be within {lo}..={hi}")))
    }
}

/// `value` must be at least `min`; `what` names it in the message.
pub fn at_least<T: PartialOrd + Display>(
    field: &'static str,
    what: &str,
    value: T,
    min: T,
) -> Result<(), SettingError> {
    if value >= min {
        Ok(())
    } else {
        Err(SettingError::new(field, format!("{what} {value} must be at least {min}")))
    }
}

/// A direction (the sun's): finite and non-zero, so that it normalises.
pub fn direction(field: &'static str, v: glam::Vec3) -> Result<(), SettingError> {
    if sunsky_model::model::unit_direction(v.into()).is_some() {
        Ok(())
    } else {
        Err(SettingError::new(field, format!("direction {v} must be finite and non-zero")))
    }
}

/// Largest irradiance component accepted (La, Ld): far above any sky (a clear sun gives about
/// 1e3 W/m^2) in any unit, and far enough below f32's 3.4e38 that every radiance rendered from it
/// (at most (La + Ld) / pi per unit albedo) and every sum the estimator forms stays finite.
pub const MAX_IRRADIANCE: f32 = 1e6;

/// An irradiance (La or Ld, RGB): each component finite, >= 0 and at most `MAX_IRRADIANCE`.
pub fn irradiance(field: &'static str, v: [f32; 3]) -> Result<(), SettingError> {
    if v.iter().all(|x| x.is_finite() && (0.0..=MAX_IRRADIANCE).contains(x)) {
        Ok(())
    } else {
        Err(SettingError::new(field, format!("irradiance {v:?} must be finite, >= 0 and <= {MAX_IRRADIANCE:e}")))
    }
}

/// Capture slots of the real-time loop: one at least, and 16 keep the staging memory bounded.
pub fn capture_slots(n: u32) -> Result<(), SettingError> {
    within("slots", "capture slots", n, 1, 16)
}

/// Hemisphere lights per view: the shadow-map array takes any count up to
/// `hemisphere::MAX_LIGHTS` (batched), and one light is the least a sky needs.
pub fn lights(field: &'static str, n: u32) -> Result<(), SettingError> {
    within(field, &field.replace('_', " "), n, 1, sunsky_model::hemisphere::MAX_LIGHTS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_the_field_both_ways() {
        let e = lights("ref_lights", 0).unwrap_err();
        assert_eq!(e.field, "ref_lights");
        assert_eq!(e.to_string(), "ref lights 0 must be within 1..=8192");
        assert_eq!(e.for_flag(), "--ref-lights: ref lights 0 must be within 1..=8192");
        assert!(lights("lights", 8192).is_ok() && lights("lights", 1).is_ok());
    }
}
