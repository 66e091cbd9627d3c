//! `--response`: how a photo's codes become radiance. `srgb` (the default) reads an 8-bit
//! photo through the sRGB curve. `auto` fits the camera's inverse response to the photo with
//! the light (`sunsky_model::response`), on the digital view's columns with the bounces the
//! first fit chose, then fits the light again on the photo read through it. The light then
//! comes out in the curve's units (`g(1) = 1`: up to the camera's exposure, as any photo's).

use anyhow::{anyhow, Result};
use serde::Serialize;
use sunsky_io::photo::Photo;
use sunsky_io::settings::SettingError;
use sunsky_model::estimator::{response_samples, EstimateInput, EstimateOptions};
use sunsky_model::model::TermImage;
use sunsky_model::response::{fit_response, InverseResponse, BASIS};

/// What `--response` asks for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ResponseArg {
    /// The sRGB curve (a linear EXR is read as it is).
    #[default]
    Srgb,
    /// Fitted to the photo (8-bit photos only).
    Auto,
}

impl std::str::FromStr for ResponseArg {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "srgb" => Ok(ResponseArg::Srgb),
            "auto" => Ok(ResponseArg::Auto),
            _ => Err(format!("{s:?}: expected srgb (the sRGB curve) or auto (fitted to the photo)")),
        }
    }
}

/// The fitted curve, for the JSON: its coefficients on `BASIS`, the curve at 17 codes, the
/// samples per channel, and the light the sRGB curve gave before.
#[derive(Clone, Debug, Serialize)]
pub struct ResponseReport {
    pub mode: &'static str,
    pub basis: Vec<String>,
    pub coefs: Vec<f64>,
    /// `[code, radiance]` at codes 0, 1/16, ..., 1.
    pub curve: Vec<[f64; 2]>,
    pub samples: [usize; 3],
    /// La and Ld of the fit through the sRGB curve (before calibration).
    pub srgb_la: [Option<f64>; 3],
    pub srgb_ld: [Option<f64>; 3],
}

/// Whether `arg` can be applied to `photo` (`PhotoRequest::config_for`, before any device).
pub(super) fn check(arg: ResponseArg, photo: &Photo) -> Result<(), SettingError> {
    if arg == ResponseArg::Auto && photo.codes.is_none() {
        let why = format!(
            "auto fits the camera's response to an 8-bit photo's codes (PNG, JPEG); this photo is linear ({})",
            photo.kind
        );
        return Err(SettingError::new("response", why));
    }
    Ok(())
}

/// The photo's radiance through the inverse response fitted to it (`--response auto`):
/// `input` the digital view with the sRGB-read photo, `orders`/`bounces` the first fit's
/// bounce light, `srgb` its estimate. Clipped pixels keep the clip level (`g(1)` / exposure).
pub fn calibrated_radiance(
    photo: &Photo,
    input: &EstimateInput<'_>,
    orders: &[TermImage],
    bounces: usize,
    srgb: &sunsky_model::estimator::Estimate,
    opts: &EstimateOptions,
) -> Result<(Vec<[f32; 3]>, ResponseReport)> {
    check(ResponseArg::Auto, photo).map_err(|e| anyhow!("{}", e.for_flag()))?;
    let codes = photo.codes.as_ref().expect("checked: an 8-bit photo's codes");
    let with = match bounces.checked_sub(1).and_then(|k| orders.get(k)) {
        Some(o) => EstimateInput { terms: Some(o.slices()), ..*input },
        None => *input,
    };
    let samples = response_samples(&with, codes, opts)?;
    let fit = fit_response(samples).map_err(|e| anyhow!("--response auto: {e}"))?;
    let g: &InverseResponse = &fit.response;
    let clip = photo.clip_level.unwrap_or(1.0 / photo.exposure);
    let radiance = codes
        .iter()
        .zip(&photo.clipped)
        .map(|(c, &clipped)| if clipped { [clip; 3] } else { c.map(|v| g.eval(v as f64) as f32 / photo.exposure) })
        .collect();
    let report = ResponseReport {
        mode: "auto",
        basis: BASIS.iter().map(|b| format!("{b:?}")).collect(),
        coefs: g.coefs.to_vec(),
        curve: g.table(16),
        samples: fit.samples,
        srgb_la: srgb.la(),
        srgb_ld: srgb.ld(),
    };
    Ok((radiance, report))
}
