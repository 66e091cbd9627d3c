//! The rows the camera's response (`crate::response`), the materials' gains
//! (`crate::materials`) and the camera's pose (`crate::pose`) are fitted to: every usable pixel's model
//! columns in each channel (the estimator's own usable-pixel rule and columns), with the
//! photo's code there.

use super::context::context;
use super::types::{EstimateError, EstimateOptions};
use super::EstimateInput;
use crate::response::{ResponseSample, MIN_CODE};

/// The side in pixels of the tiles the response's bootstrap draws (`fit_response_spread`).
pub const TILE: usize = 16;

/// Each usable pixel i of `inp` (the estimator's rule, at most `n`) with its row in each
/// channel k that has one: `each(i, k, row)`.
fn for_each_row(
    inp: &EstimateInput<'_>,
    n: usize,
    opt: &EstimateOptions,
    mut each: impl FnMut(usize, usize, super::input::Row),
) -> Result<(), EstimateError> {
    let ctx = context(inp, opt)?;
    for i in 0..(inp.width as usize * inp.height as usize).min(n) {
        let Some(p) = ctx.usable(i) else { continue };
        for k in 0..3 {
            if let Some(r) = p.row(k, opt) {
                each(i, k, r);
            }
        }
    }
    Ok(())
}

/// `inp`'s usable pixels as response samples, `codes[i]` pixel i's codes (the 8-bit values /
/// 255); codes at 0 or 1 (crushed, blown) and below `MIN_CODE` are left out.
pub fn response_samples(
    inp: &EstimateInput<'_>,
    codes: &[[f32; 3]],
    opt: &EstimateOptions,
) -> Result<Vec<ResponseSample>, EstimateError> {
    let w = inp.width.max(1) as usize;
    let mut out = Vec::with_capacity(3 * codes.len() / 2);
    for_each_row(inp, codes.len(), opt, |i, k, r| {
        let c = codes[i][k];
        if c > MIN_CODE && c < 1.0 {
            // One id per 16x16 tile: its row in the high 16 bits, its column in the low.
            let tile = (((i / w / TILE) << 16) | ((i % w) / TILE)) as u32;
            out.push(ResponseSample { channel: k, code: c, sky: r.a as f64, sun: r.b as f64, tile });
        }
    })?;
    Ok(out)
}

/// `inp`'s usable pixels as the materials' gain samples (`crate::materials`): the estimator's
/// own rows (its usable-pixel rule and columns, the radiance as fitted) with pixel i's
/// material label `labels[i]`. Pixels without a label (a footprint mixing materials or spanning
/// two faces) are left out.
pub fn gain_samples(
    inp: &EstimateInput<'_>,
    labels: &[u16],
    opt: &EstimateOptions,
) -> Result<Vec<crate::materials::GainSample>, EstimateError> {
    let mut out = Vec::with_capacity(3 * labels.len() / 2);
    for_each_row(inp, labels.len(), opt, |i, k, r| {
        let material = labels[i];
        if material != crate::materials::NO_LABEL {
            out.push(crate::materials::GainSample {
                material,
                channel: k,
                y: r.y as f64,
                sky: r.a as f64,
                sun: r.b as f64,
            });
        }
    })?;
    Ok(out)
}

/// `inp`'s usable pixels as the pose's rows (`crate::pose`): pixel i's model columns in
/// channel k, the estimator's own rule and columns.
pub fn pose_rows(inp: &EstimateInput<'_>, opt: &EstimateOptions) -> Result<Vec<crate::pose::PoseRow>, EstimateError> {
    let n = inp.width as usize * inp.height as usize;
    let mut out = Vec::with_capacity(3 * n / 2);
    for_each_row(inp, n, opt, |i, k, r| {
        out.push(crate::pose::PoseRow { pixel: i as u32, channel: k as u8, sky: r.a, sun: r.b });
    })?;
    Ok(out)
}

/// `inp`'s usable pixels as the rows `--calibrate auto` compares calibrations on
/// (`crate::calibration`): pixel i's model columns in each channel, `values[i]` the photo's
/// value there (an 8-bit photo's codes, or its radiance) and `labels[i]` its material (none
/// where `labels` is empty). Where labels are given, a pixel without one (its footprint mixes
/// materials or spans two faces) is left out, as the materials' own fit leaves it.
pub fn calibration_rows(
    inp: &EstimateInput<'_>,
    values: &[[f32; 3]],
    labels: &[u16],
    opt: &EstimateOptions,
) -> Result<Vec<crate::calibration::CalibrationRow>, EstimateError> {
    let (w, h) = (inp.width as usize, inp.height as usize);
    let mut out = Vec::with_capacity(3 * values.len() / 2);
    for_each_row(inp, values.len(), opt, |i, k, r| {
        let material = labels.get(i).copied().unwrap_or(crate::materials::NO_LABEL);
        if labels.is_empty() || material != crate::materials::NO_LABEL {
            out.push(crate::calibration::CalibrationRow {
                tile: crate::calibration::tile_of(i, w, h),
                channel: k as u8,
                value: values[i][k],
                sky: r.a as f64,
                sun: r.b as f64,
                material,
            });
        }
    })?;
    Ok(out)
}
