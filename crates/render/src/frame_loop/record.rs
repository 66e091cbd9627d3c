//! What the estimation worker publishes of each estimate: the light, its standard errors,
//! the status, the frame it came from.

use sunsky_model::estimator::Estimate;
use sunsky_model::Light;

/// One estimate the worker made.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct EstimateRecord {
    /// Frame the capture came from.
    pub frame: u64,
    /// La and Ld (serialised as `La`, `Ld`); NaN where a term was not identifiable.
    #[serde(flatten)]
    pub light: Light<f64>,
    /// Reported standard errors (NaN where not estimated).
    pub la_stderr: [f64; 3],
    pub ld_stderr: [f64; 3],
    /// The estimate's status: "ok", "uncertain" or "degenerate".
    pub status: &'static str,
    /// Usable pixels the estimate read.
    pub pixels: usize,
}

impl EstimateRecord {
    /// The record of `est`, made from the capture of `frame`.
    pub fn new(frame: u64, est: &Estimate) -> Self {
        let nan = |x: Option<f64>| x.unwrap_or(f64::NAN);
        let ch = &est.channels;
        EstimateRecord {
            frame,
            light: Light::new(est.la().map(nan), est.ld().map(nan)),
            la_stderr: std::array::from_fn(|k| nan(ch[k].la_stderr)),
            ld_stderr: std::array::from_fn(|k| nan(ch[k].ld_stderr)),
            status: est.status(),
            pixels: est.pixels,
        }
    }
}
