//! Fitting a photo with the bounce light `--bounces` asks for: taken (K), compared by held-out
//! residual (auto), or checked against (0: the fit without bounce light says `uncertain` where
//! the data prefer some).

use super::options::Bounces;
use anyhow::{bail, Result};
use serde::Serialize;
use sunsky_model::estimator::{estimate, Estimate, EstimateInput, EstimateOptions};
use sunsky_model::model::{TermImage, TermSlices};

/// An estimate with the bounce light `--bounces` asks for, and how it was chosen.
pub struct BounceFit {
    pub estimate: Estimate,
    /// Bounces in the estimate's model (0: none).
    pub bounces: usize,
    /// For auto and 0 (the check): the candidates compared.
    pub choice: Option<BounceChoiceReport>,
}

/// What `--bounces auto` (mode "auto") or the check of `--bounces 0` (mode "check") compared.
#[derive(Clone, Debug, Serialize)]
pub struct BounceChoiceReport {
    pub mode: &'static str,
    /// Held-out residual with 0, 1, ... bounces.
    pub held_out_rss: Vec<Option<f64>>,
    pub preferred: usize,
    pub reason: String,
}

/// `input` with the columns of `bounces` bounces (`orders[bounces - 1]`; `input` itself for 0):
/// what a calibration fitted after the light's fit takes, with the bounces that fit chose.
pub(super) fn with_bounces<'a>(
    input: &EstimateInput<'a>,
    orders: &'a [TermImage],
    bounces: usize,
) -> EstimateInput<'a> {
    match bounces.checked_sub(1).and_then(|k| orders.get(k)) {
        Some(o) => EstimateInput { terms: Some(o.slices()), ..*input },
        None => *input,
    }
}

/// Fits `input` (its own `terms`: the model without bounce light, in photo mode the
/// footprint's share and a shaped sky's channels; replaced by an order's) with the bounce light of
/// `bounces`: `orders` (element K - 1: bounces 1..=K, from `digital_view`) are compared
/// (auto), checked against (0: `flag_missing_bounces`) or taken (K). Without orders (a capture
/// folder) this is `estimate` on the input as it is.
pub fn fit_bounces(
    input: &EstimateInput<'_>,
    orders: &[TermImage],
    bounces: Bounces,
    opts: &EstimateOptions,
) -> Result<BounceFit> {
    if orders.is_empty() {
        return Ok(BounceFit { estimate: estimate(input, opts)?, bounces: 0, choice: None });
    }
    let inputs: Vec<TermSlices<'_>> = orders.iter().map(TermImage::slices).collect();
    let k = match bounces {
        Bounces::Fixed(k) if k > 0 => k as usize,
        _ => {
            let ch = sunsky_model::estimator::choose_bounces(input, &inputs, opts)?;
            let auto = bounces == Bounces::Auto;
            let report = BounceChoiceReport {
                mode: if auto { "auto" } else { "check" },
                held_out_rss: ch.held_out.clone(),
                preferred: ch.chosen,
                reason: ch.reason.clone(),
            };
            let (estimate, k) = if auto {
                let k = ch.chosen;
                (ch.estimates.into_iter().nth(k).expect("a chosen candidate"), k)
            } else {
                (flag_missing_bounces(ch), 0)
            };
            return Ok(BounceFit { estimate, bounces: k, choice: Some(report) });
        }
    };
    let Some(o) = inputs.get(k - 1) else { bail!("{k} bounces asked, {} computed", inputs.len()) };
    let with = EstimateInput { terms: Some(*o), ..*input };
    Ok(BounceFit { estimate: estimate(&with, opts)?, bounces: k, choice: None })
}

/// `--bounces 0`: the fit without bounce light (`ch.estimates[0]`), checked against the fits
/// with it. Where the held-out residual prefers bounces the model lacks light the photo shows
/// (interreflections), and the status becomes `uncertain` with that reason: the misfit check
/// with the real bounce columns, not only `rho/pi (1 - c)`.
pub fn flag_missing_bounces(ch: sunsky_model::estimator::BounceChoice) -> Estimate {
    let k = ch.chosen;
    let ratio = match (ch.held_out.first().copied().flatten(), ch.held_out.get(k).copied().flatten()) {
        (Some(none), Some(with)) if with > 0.0 => none / with,
        _ => f64::NAN,
    };
    let mut est = ch.estimates.into_iter().next().expect("the fit without bounces");
    if k > 0 && !est.degenerate {
        est.uncertain = true;
        let why = format!(
            "the model leaves bounce light unexplained: the held-out residual prefers {k} bounce{} of light off the twin (this fit's is {ratio:.3}x theirs; try --bounces auto)",
            if k == 1 { "" } else { "s" }
        );
        est.reason = Some(match est.reason.take() {
            Some(r) => format!("{r}; {why}"),
            None => why,
        });
    }
    est
}

/// The bounces a calibration fitted after the light's fit (the response's curve, the
/// materials' gains) is fitted with next, after the rounds `tried` (their bounces in turn),
/// the last of which the light's fit chose `chose` on: None where the rounds end, at bounces
/// tried already (agreement where `chose` is the last, else a cycle) or after `rounds`.
pub(super) fn next_bounces(tried: &[usize], chose: usize, rounds: usize) -> Option<usize> {
    (!tried.contains(&chose) && tried.len() < rounds).then_some(chose)
}

#[cfg(test)]
mod tests {
    use super::next_bounces;

    #[test]
    fn a_calibration_is_fitted_again_until_the_bounces_agree_or_cycle() {
        assert_eq!(next_bounces(&[1], 2, 4), Some(2), "the light chose other bounces: again");
        assert_eq!(next_bounces(&[1, 2], 2, 4), None, "agreement");
        assert_eq!(next_bounces(&[1, 2], 1, 4), None, "a cycle");
        assert_eq!(next_bounces(&[0, 1, 2, 3], 4, 4), None, "the limit");
        assert_eq!(next_bounces(&[0, 1, 2], 3, 4), Some(3));
    }
}
