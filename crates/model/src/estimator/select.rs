//! How many bounces a capture needs (`--bounces auto`): the fit with each candidate set of
//! bounce columns (none, bounces 1, 1-2, ...), compared by held-out residual over image tiles
//! (`ChannelEstimate::held_out_rss`, summed over channels). The fewest bounces whose held-out
//! residual is within `BOUNCE_MARGIN` of the best win: a model no larger than the data demand.

use super::{estimate, Estimate, EstimateError, EstimateInput, EstimateOptions};
use crate::model::TermSlices;

/// A candidate with more bounces must lower the held-out residual by more than this fraction
/// of the best to be chosen over one with fewer.
pub const BOUNCE_MARGIN: f64 = 0.002;

/// The candidates' fits and the choice.
pub struct BounceChoice {
    /// Element K: the estimate with bounces 1..=K (K = 0: the base as it is, its own `bounce`).
    pub estimates: Vec<Estimate>,
    /// Element K: the held-out residual (sum over channels; None where a channel had none).
    pub held_out: Vec<Option<f64>>,
    pub chosen: usize,
    pub reason: String,
}

/// Fits `base` as it is (no bounce light: its own `bounce` is None, or in photo mode the
/// footprint's share of the columns, `photo::digital_view`) and with each of
/// `orders` instead (element K - 1: bounces 1..=K), and chooses.
pub fn choose_bounces(
    base: &EstimateInput<'_>,
    orders: &[TermSlices<'_>],
    opt: &EstimateOptions,
) -> Result<BounceChoice, EstimateError> {
    let mut estimates = vec![estimate(base, opt)?];
    for o in orders {
        estimates.push(estimate(&EstimateInput { terms: Some(*o), ..*base }, opt)?);
    }
    let held_out: Vec<Option<f64>> =
        estimates.iter().map(|e| e.channels.iter().map(|c| c.held_out_rss).sum::<Option<f64>>()).collect();
    let best = held_out.iter().flatten().copied().fold(f64::INFINITY, f64::min);
    let (chosen, reason) = if held_out.iter().all(|h| *h == Some(0.0)) {
        // Every candidate explains the held-out tiles exactly (a black camera view): no ratio to
        // the best exists, and more columns cannot help.
        (0, "every candidate's held-out residual is 0 (nothing lit to tell them apart): no bounces".to_string())
    } else if best.is_finite() {
        let k = held_out.iter().position(|h| h.is_some_and(|h| h <= best * (1.0 + BOUNCE_MARGIN))).unwrap_or(0);
        let list = held_out
            .iter()
            .enumerate()
            .map(|(k, h)| {
                // Relative to the best; absolute where the best is 0 (no ratio exists).
                let of = |h: f64| if best > 0.0 { format!("{:.4}", h / best) } else { format!("{h:.3e} absolute") };
                h.map_or(format!("{k}: n/a"), |h| format!("{k}: {}", of(h)))
            })
            .collect::<Vec<_>>()
            .join(", ");
        (
            k,
            format!(
                "held-out residual over {0}x{0} image tiles, relative to the best ({list}): the fewest bounces within {1:.1} % of the best",
                super::JACKKNIFE_GRID,
                100.0 * BOUNCE_MARGIN
            ),
        )
    } else {
        (0, "no held-out residual (too few tiles with pixels): no bounces".to_string())
    };
    Ok(BounceChoice { estimates, held_out, chosen, reason })
}
