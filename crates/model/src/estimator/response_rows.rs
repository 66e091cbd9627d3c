//! The rows the camera's response is fitted to (`crate::response`): every usable pixel's model
//! columns in each channel (the estimator's own usable-pixel rule and columns), with the
//! photo's code there.

use super::context::context;
use super::types::{EstimateError, EstimateOptions};
use super::EstimateInput;
use crate::response::{ResponseSample, MIN_CODE};

/// `inp`'s usable pixels as response samples, `codes[i]` pixel i's codes (the 8-bit values /
/// 255); codes at 0 or 1 (crushed, blown) and below `MIN_CODE` are left out.
pub fn response_samples(
    inp: &EstimateInput<'_>,
    codes: &[[f32; 3]],
    opt: &EstimateOptions,
) -> Result<Vec<ResponseSample>, EstimateError> {
    let ctx = context(inp, opt)?;
    let n = (inp.width as usize * inp.height as usize).min(codes.len());
    let mut out = Vec::with_capacity(3 * n / 2);
    for (i, code) in codes.iter().enumerate().take(n) {
        let Some(p) = ctx.usable(i) else { continue };
        for (k, &c) in code.iter().enumerate() {
            if !(c > MIN_CODE && c < 1.0) {
                continue;
            }
            if let Some(r) = p.row(k, opt) {
                out.push(ResponseSample { channel: k, code: c, sky: r.a as f64, sun: r.b as f64 });
            }
        }
    }
    Ok(out)
}
