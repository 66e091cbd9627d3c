//! `--calibrate auto`: only the calibrations the photo needs. Each is a larger model than the
//! one without it, taken where a held-out test over image tiles says the photo wants it:
//! - the camera's pose first, as it moves every pixel (`sunsky_model::pose::held_out`, run on
//!   the pose search's first view: the search goes on only where the test takes the pose);
//! - then the camera's response and the materials' colours together, at the camera chosen
//!   (`sunsky_model::calibration::choose`, on the digital view with all the bounce light
//!   computed, so that no calibration stands in for bounce light the model lacks).
//!
//! A calibration asked for by its own flag (`--response auto`, `--material-gains`,
//! `--pose-search`) is on whatever the test says; one fixed by a flag (`--response
//! linear|FILE|srgb`) is no candidate. `--calibrate none` makes none but those asked for.

use super::pose::PoseCheck;
use anyhow::Result;
use serde::Serialize;
use sunsky_io::photo::Photo;
use sunsky_model::calibration::{Candidate, Choice, Observed};
use sunsky_model::estimator::{calibration_rows, EstimateInput, EstimateOptions};
use sunsky_model::model::TermImage;
use sunsky_model::response::InverseResponse;

/// Which calibrations `--calibrate auto` may choose: those no flag asks for or fixes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct AutoCalibrate {
    pub response: bool,
    pub materials: bool,
    pub pose: bool,
}

impl AutoCalibrate {
    /// Every calibration a candidate.
    pub const ALL: AutoCalibrate = AutoCalibrate { response: true, materials: true, pose: true };
}

/// What `--calibrate auto` compared and chose.
#[derive(Clone, Debug, Serialize)]
pub struct CalibrationReport {
    pub mode: &'static str,
    /// The calibrations made, each asked for by its flag or chosen.
    pub chosen: Vec<&'static str>,
    /// The response and the materials: the candidates' held-out residuals, the choice and why
    /// (None where neither was a candidate).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub choice: Option<Choice>,
    /// The pose's test (None where the pose was no candidate).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pose: Option<PoseCheck>,
}

impl CalibrationReport {
    /// One line for the terminal.
    pub fn line(&self) -> String {
        let made = if self.chosen.is_empty() { "none".to_string() } else { self.chosen.join(", ") };
        let mut why = vec![];
        if let Some(c) = &self.choice {
            why.push(c.reason.clone());
        }
        if let Some(p) = &self.pose {
            why.push(format!("pose: {}", p.reason));
        }
        format!("{} ({})", made, why.join("; "))
    }
}

/// The calibrations `auto` may choose and those asked for, as the model's candidates.
pub(super) struct Asked {
    pub forced: Candidate,
    pub allowed: Candidate,
}

/// The response and materials choice for `photo` (as read: its codes and the curve a fixed
/// `--response` gave it, or a linear photo's radiance) over the digital view `input` (its
/// `labels`) with all of `orders`' bounce light.
pub(super) fn choose(
    photo: &Photo,
    input: &EstimateInput<'_>,
    labels: &[u16],
    orders: &[TermImage],
    asked: &Asked,
    opts: &EstimateOptions,
) -> Result<Choice> {
    let with = super::fit::with_bounces(input, orders, orders.len());
    let (observed, values) = match &photo.codes {
        Some(codes) => (Observed::Codes(photo.curve.clone().unwrap_or_else(InverseResponse::srgb)), codes.clone()),
        None => (Observed::Radiance, photo.estimate_radiance()),
    };
    let allowed = Candidate { materials: asked.allowed.materials && !labels.is_empty(), ..asked.allowed };
    let rows = calibration_rows(&with, &values, labels, opts)?;
    Ok(sunsky_model::calibration::choose(&rows, &observed, asked.forced, allowed))
}
