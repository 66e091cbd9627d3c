//! The discretization check's share of the standard errors. The reported standard errors
//! (model, jackknife, inconsistency) see pixel noise and model error that varies across the
//! image; they cannot see an error every pixel shares, and the digital view's discretization
//! (hemisphere lights, shadow-map and bounce-map texels, bounce directions) makes one: a depth
//! bias that thins every occluder by a texel raises c everywhere, and La comes out low by the
//! same fraction wherever one looks. A grid-refinement check measures it: the same fit from a
//! digital view with every discretization halved (photo mode renders one) differs from this
//! one by about this one's error where the error is first order in the texel size (it was for
//! the shadow maps: La on wall_roof's direct-only photo went 0.2933, 0.2966, 0.2981, 0.2989 at
//! 256..2048 texels against the truth 0.3, halving each time), and by more where it converges
//! faster. So |fine - coarse| joins each standard error in quadrature: conservative, and
//! without the truth. (Extrapolating, 2 fine - coarse, is not safe: the bounce maps'
//! convergence is not monotone, and it moved two of three scenes further from the truth.)

use super::{Estimate, EstimateOptions, Fit};

/// Adds the discretization error |est - coarse| of each term to its standard error (in
/// quadrature; `la_discretization`, `ld_discretization`), and makes the estimate `uncertain`
/// where a standard error now passes `max_relative_stderr` of its term, saying so. `coarse` is
/// the same fit (method, bounces) from the halved digital view. Every term both fits estimate
/// is widened, whatever the fit (a sky-only fit's La too); where the two fits do not identify
/// the same terms, the discretization decides what the data determine, and that is
/// `uncertain` too.
pub fn add_discretization(est: &mut Estimate, coarse: &Estimate, opt: &EstimateOptions) {
    let mut mismatch: [Vec<String>; 3] = Default::default();
    let mut extra = [[None; 2]; 3];
    for (k, (c, q)) in est.channels.iter_mut().zip(&coarse.channels).enumerate() {
        if c.fit != q.fit && c.fit != Fit::None {
            mismatch[k].push(format!(
                "the digital view with every discretization halved fits {:?} where this one fits {:?}",
                q.fit, c.fit
            ));
        }
        for (t, v, cv, d) in [(0, c.la, q.la, &mut c.la_discretization), (1, c.ld, q.ld, &mut c.ld_discretization)] {
            let (Some(v), Some(cv)) = (v, cv) else { continue };
            *d = Some((v - cv).abs());
            extra[k][t] = Some((v - cv).abs());
        }
    }
    widen(
        est,
        extra,
        mismatch,
        opt,
        "the discretization error (the digital view with every discretization halved moves it",
    );
}

/// Adds the camera response's share of each term's error (`extra[k] = [La, Ld]`, absolute: the
/// spread of the light over bootstrap draws of the photo's tiles and of its 8-bit codes'
/// rounding, `response::ResponseSpread::total`) to its standard error in quadrature, as
/// `add_discretization` adds the discretization's.
pub fn add_response_spread(est: &mut Estimate, extra: [[Option<f64>; 2]; 3], opt: &EstimateOptions) {
    widen(
        est,
        extra,
        Default::default(),
        opt,
        "the camera response's uncertainty (other draws of the photo's tiles and of its codes' rounding move it",
    );
}

/// Each term's standard error widened by `extra` (in quadrature; a term with no stderr is left);
/// a channel is `uncertain` where a term within `max_relative_stderr` before is beyond it now
/// (saying `source`, which opens a parenthesis this closes with the move), or where `notes`
/// has something to say.
fn widen(
    est: &mut Estimate,
    extra: [[Option<f64>; 2]; 3],
    notes: [Vec<String>; 3],
    opt: &EstimateOptions,
    source: &str,
) {
    let mut added: Vec<String> = vec![];
    for (k, (c, mut loose)) in est.channels.iter_mut().zip(notes).enumerate() {
        for (t, (name, v, se)) in
            [("La", c.la, &mut c.la_stderr), ("Ld", c.ld, &mut c.ld_stderr)].into_iter().enumerate()
        {
            let (Some(v), Some(s), Some(e)) = (v, *se, extra[k][t]) else { continue };
            let total = (s * s + e * e).sqrt();
            *se = Some(total);
            let rel = total / v.abs().max(1e-12);
            // Only what this error made loose: a term loose already is in the reason.
            #[allow(clippy::neg_cmp_op_on_partial_ord)]
            if !(rel <= opt.max_relative_stderr) && s / v.abs().max(1e-12) <= opt.max_relative_stderr {
                loose.push(format!(
                    "{name} stderr {:.1} % of its value (> {:.0} %) with {source} {:.1} %)",
                    100.0 * rel,
                    100.0 * opt.max_relative_stderr,
                    100.0 * e / v.abs().max(1e-12)
                ));
            }
        }
        if !loose.is_empty() {
            let msg = format!("uncertain: {}", loose.join(", "));
            added.push(format!("{}: {msg}", ["R", "G", "B"][k]));
            c.reason = Some(c.reason.take().map_or(msg.clone(), |r| format!("{r}; {msg}")));
        }
    }
    if !added.is_empty() && !est.degenerate {
        est.uncertain = true;
        let add = added.join("; ");
        est.reason = Some(est.reason.take().map_or(add.clone(), |r| format!("{r}; {add}")));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn estimate_of(la: f64, ld: f64, se: f64) -> Estimate {
        // A channel with both terms fitted, from the estimator's own empty channel.
        let mut c = super::super::checks::empty_channel(&Default::default());
        (c.la, c.ld, c.la_stderr, c.ld_stderr) = (Some(la), Some(ld), Some(se), Some(se));
        (c.fit, c.pixels, c.sunlit_pixels) = (Fit::Both, 100, 50);
        Estimate {
            channels: [c.clone(), c.clone(), c],
            pixels: 100,
            method: super::super::Method::Plain,
            degenerate: false,
            uncertain: false,
            reason: None,
        }
    }

    #[test]
    fn the_coarse_fit_widens_the_standard_errors_in_quadrature() {
        let opt = EstimateOptions::default();
        let mut est = estimate_of(0.30, 1.00, 0.003);
        add_discretization(&mut est, &estimate_of(0.304, 1.00, 0.003), &opt);
        let c = &est.channels[0];
        assert!((c.la_discretization.unwrap() - 0.004).abs() < 1e-12);
        assert!((c.la_stderr.unwrap() - 0.005).abs() < 1e-12, "sqrt(3^2 + 4^2) = 5 (x 1e-3)");
        assert_eq!(c.ld_discretization, Some(0.0));
        assert!((c.ld_stderr.unwrap() - 0.003).abs() < 1e-12);
        assert_eq!(est.status(), "ok", "1.7 % of La is inside 5 %: {:?}", est.reason);
    }

    #[test]
    fn a_sky_only_fit_is_widened_too_and_a_change_of_fit_is_uncertain() {
        let opt = EstimateOptions::default();
        let sky_only = |la: f64| {
            let mut e = estimate_of(la, 0.0, 0.003);
            for c in e.channels.iter_mut() {
                (c.fit, c.ld, c.ld_stderr) = (Fit::SkyOnly, None, None);
            }
            e
        };
        let mut est = sky_only(0.30);
        add_discretization(&mut est, &sky_only(0.304), &opt);
        assert!((est.channels[0].la_stderr.unwrap() - 0.005).abs() < 1e-12, "the sky-only La is widened");
        assert_eq!(est.channels[0].ld_discretization, None);
        assert_eq!(est.status(), "ok");
        let mut est = estimate_of(0.30, 1.0, 0.003);
        add_discretization(&mut est, &sky_only(0.30), &opt);
        assert_eq!(est.status(), "uncertain");
        assert!(est.reason.unwrap().contains("SkyOnly"));
    }

    #[test]
    fn a_coarse_fit_far_off_makes_the_estimate_uncertain_and_says_why() {
        let opt = EstimateOptions::default();
        let mut est = estimate_of(0.30, 1.00, 0.003);
        add_discretization(&mut est, &estimate_of(0.33, 1.00, 0.003), &opt);
        assert_eq!(est.status(), "uncertain");
        let why = est.reason.unwrap();
        assert!(why.contains("La stderr") && why.contains("discretization") && why.contains("10.0 %"), "{why}");
    }
}
