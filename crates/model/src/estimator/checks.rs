//! What a channel's sums can tell: which terms the data identify (`identify`), the channel's
//! report from a solution (`finish`), the confidence checks that widen the reported standard
//! errors (`apply_checks`: the delete-one-tile jackknife and the consistency of the image's
//! parts), and the estimate's status from its channels (`assemble`).

use super::sums::{eig2, solve, Parts, Sums};
use super::types::{ChannelEstimate, Estimate, EstimateOptions, Fit};

/// A channel with nothing estimated yet: its pixel counts only.
pub(super) fn empty_channel(s0: &Sums) -> ChannelEstimate {
    ChannelEstimate {
        la: None,
        ld: None,
        la_stderr: None,
        ld_stderr: None,
        la_stderr_jackknife: None,
        ld_stderr_jackknife: None,
        la_inconsistency: None,
        ld_inconsistency: None,
        la_discretization: None,
        ld_discretization: None,
        inlier_fraction: None,
        misfit_shift: None,
        held_out_rss: None,
        residual_rms: None,
        pixels: s0.n,
        sunlit_pixels: s0.sunlit,
        condition: None,
        condition_scaled: None,
        fit: Fit::None,
        reason: None,
        iterations: 0,
        converged: true,
    }
}

/// Decides what the unweighted sums can identify; fills condition numbers and reasons.
pub(super) fn identify(s0: &Sums, opt: &EstimateOptions, sun_up: bool, out: &mut ChannelEstimate) -> Fit {
    if s0.n < opt.min_pixels {
        out.reason = Some(format!("too few usable pixels ({} < {})", s0.n, opt.min_pixels));
        return Fit::None;
    }
    let (l1, l2) = eig2(s0.aa, s0.ab, s0.bb);
    out.condition = Some(if l2 > 0.0 { (l1 / l2).sqrt() } else { f64::INFINITY });
    let corr = if s0.aa > 0.0 && s0.bb > 0.0 { (s0.ab / (s0.aa * s0.bb).sqrt()).abs().min(1.0) } else { 1.0 };
    let cs = if corr < 1.0 { ((1.0 + corr) / (1.0 - corr)).sqrt() } else { f64::INFINITY };
    out.condition_scaled = Some(cs);
    let no_sun = if !sun_up {
        Some("sun below the horizon: Ld is not identifiable".to_string())
    } else if s0.sunlit < opt.min_lit_pixels {
        Some(format!("no sunlit pixels ({} < {}): Ld is not identifiable", s0.sunlit, opt.min_lit_pixels))
    } else {
        None
    };
    let no_sky = s0.skylit < opt.min_lit_pixels;
    match (no_sun, no_sky) {
        (Some(r), true) => {
            out.reason = Some(format!("{r}; no sky-lit pixels either"));
            Fit::None
        }
        (Some(r), false) => {
            out.reason = Some(format!("{r} (La from a sky-only fit)"));
            Fit::SkyOnly
        }
        (None, true) => {
            out.reason = Some(format!(
                "no sky-lit pixels ({} < {}): La is not identifiable (Ld from a sun-only fit)",
                s0.skylit, opt.min_lit_pixels
            ));
            Fit::SunOnly
        }
        (None, false) if cs > opt.collinear_condition => {
            out.reason = Some(format!(
                "sky and sun columns nearly collinear (scaled condition {cs:.3e} > {:.0e}): La and Ld cannot be separated",
                opt.collinear_condition
            ));
            Fit::None
        }
        (None, false) => Fit::Both,
    }
}

/// Fills estimate, standard errors and residual RMS from a solution and its sums.
/// `wrss`/`wsum`: weighted residual sum of squares and weight sum; `rss`: unweighted.
pub(super) fn finish(
    out: &mut ChannelEstimate,
    fit: Fit,
    (la, ld): (f64, f64),
    s: &Sums,
    wrss: f64,
    wsum: f64,
    rss: f64,
) {
    let params = if fit == Fit::Both { 2.0 } else { 1.0 };
    let sigma2 = wrss / (wsum - params).max(1.0);
    out.fit = fit;
    out.residual_rms = Some((rss / s.n.max(1) as f64).sqrt());
    match fit {
        Fit::Both => {
            let det = s.aa * s.bb - s.ab * s.ab;
            out.la = Some(la);
            out.ld = Some(ld);
            out.la_stderr = Some((sigma2 * s.bb / det).sqrt());
            out.ld_stderr = Some((sigma2 * s.aa / det).sqrt());
        }
        Fit::SkyOnly => {
            out.la = Some(la);
            out.la_stderr = Some((sigma2 / s.aa).sqrt());
        }
        Fit::SunOnly => {
            out.ld = Some(ld);
            out.ld_stderr = Some((sigma2 / s.bb).sqrt());
        }
        Fit::None => {}
    }
}

/// The estimate from its channels: degenerate unless every channel fits both terms.
pub(super) fn assemble(mut channels: [ChannelEstimate; 3], pixels: usize, opt: &EstimateOptions) -> Estimate {
    let degenerate = channels.iter().any(|c| c.fit != Fit::Both);
    let mut uncertain = false;
    for c in channels.iter_mut() {
        // `!(rel <= max)`: a NaN standard error is loose too.
        #[allow(clippy::neg_cmp_op_on_partial_ord)]
        let mut loose: Vec<String> = [("La", c.la, c.la_stderr), ("Ld", c.ld, c.ld_stderr)]
            .into_iter()
            .filter_map(|(name, v, se)| {
                let (v, se) = (v?, se?);
                let rel = se / v.abs().max(1e-12);
                (!(rel <= opt.max_relative_stderr)).then(|| {
                    format!(
                        "{name} stderr {:.1} % of its value (> {:.0} %)",
                        100.0 * rel,
                        100.0 * opt.max_relative_stderr
                    )
                })
            })
            .collect();
        for (name, v) in [("La", c.la), ("Ld", c.ld)] {
            if v.is_some_and(|v| v < 0.0) {
                loose.push(format!("{name} is negative (no light is): the model does not explain the image"));
            }
        }
        // No light at all fits exactly, with zero standard errors: a black camera view (lens
        // cap, exposure, a failed capture) is not a measurement of a dark sky.
        let values: Vec<f64> = [c.la, c.ld].into_iter().flatten().collect();
        if !values.is_empty() && values.iter().all(|v| v.abs() <= 1e-12) {
            loose.push("no light at all: the camera view is black in every usable pixel".into());
        }
        // An iteration that did not settle has not found the fit its weights describe.
        if !c.converged {
            loose.push("the robust fit did not converge".to_string());
        }
        if let Some(m) = c.misfit_shift.filter(|&m| !(m <= opt.max_misfit_shift)) {
            loose.push(format!(
                "the model leaves light unexplained: fitting light from the occluded directions too \
                 (bounce light, rho/pi (1 - c)) moves La/Ld by {:.0} % (> {:.0} %)",
                100.0 * m,
                100.0 * opt.max_misfit_shift
            ));
        }
        if let Some(f) = c.inlier_fraction.filter(|&f| f < opt.min_inlier_fraction) {
            loose.push(format!("the fit explains {:.0} % of the pixels", 100.0 * f));
        }
        if !loose.is_empty() {
            uncertain = true;
            let msg = format!("uncertain: {}", loose.join(", "));
            c.reason = Some(c.reason.take().map_or(msg.clone(), |r| format!("{r}; {msg}")));
        }
    }
    let reason = channels
        .iter()
        .enumerate()
        .filter_map(|(k, c)| c.reason.as_ref().map(|r| format!("{}: {r}", ["R", "G", "B"][k])))
        .collect::<Vec<_>>();
    Estimate {
        channels,
        pixels,
        method: opt.method,
        degenerate,
        uncertain: uncertain && !degenerate,
        reason: (!reason.is_empty()).then(|| reason.join("; ")),
    }
}

/// Leave-one-tile-out cross-validation of the plain fit: per tile, the squared residuals of
/// its pixels under the solution of the other tiles, from the tiles' sums in closed form
/// (`Sums::shifted_rss`'s, in the tiles' sums of y shifted by `shift`: `shifted`, the slice
/// pass's; no cancellation where the shift is near the fit). None with fewer than 8 tiles
/// holding pixels.
pub(super) fn held_out_rss(parts: &Parts, shifted: &[Sums], shift: (f64, f64), fit: Fit) -> Option<f64> {
    let total = parts.total();
    let mut rss = 0.0;
    let mut tiles = 0;
    for (t, s) in parts.tiles.iter().zip(shifted).filter(|(t, _)| t.n > 0) {
        let (la, ld) = solve(&total.without(t), fit)?;
        let (d0, d1) = (la - shift.0, ld - shift.1);
        rss += s.yy - 2.0 * (d0 * s.ay + d1 * s.by) + d0 * d0 * s.aa + 2.0 * d0 * d1 * s.ab + d1 * d1 * s.bb;
        tiles += 1;
    }
    (tiles >= 8).then_some(rss.max(0.0))
}

/// Delete-one-tile jackknife of the fit: the standard errors of (La, Ld) from how much the
/// solution moves when each image tile is left out. Unlike the model's standard error, which
/// assumes independent pixel noise, it grows with model error that is coherent in space (a
/// misregistered edge, an object the digital view lacks, shading baked into the albedo).
/// None with fewer than 8 tiles holding pixels (packed captures carry no tiles).
fn jackknife(parts: &Parts, total: &Sums, fit: Fit) -> (Option<f64>, Option<f64>) {
    let sols: Vec<(f64, f64)> =
        parts.tiles.iter().filter(|t| t.n > 0).filter_map(|t| solve(&total.without(t), fit)).collect();
    let g = sols.len();
    if g < 8 {
        return (None, None);
    }
    let sd = |f: fn(&(f64, f64)) -> f64| {
        let mean = sols.iter().map(f).sum::<f64>() / g as f64;
        Some(((g - 1) as f64 / g as f64 * sols.iter().map(|s| (f(s) - mean).powi(2)).sum::<f64>()).sqrt())
    };
    match fit {
        Fit::Both => (sd(|s| s.0), sd(|s| s.1)),
        Fit::SkyOnly => (sd(|s| s.0), None),
        Fit::SunOnly => (None, sd(|s| s.1)),
        Fit::None => (None, None),
    }
}

/// The consistency check of a two-term fit (see `ChannelEstimate::la_inconsistency`). Parts
/// with less than 5 % of the weight are left out: their own noise would dominate.
fn inconsistency(parts: &Parts, total: &Sums, (la, ld): (f64, f64)) -> (Option<f64>, Option<f64>) {
    let shade = &parts.shade;
    // La of the shadowed pixels with Ld fixed: sum w a (y - Ld b) / sum w a^2. Without bounce
    // light b is 0 there (up to photo mode's footprint share at shadow edges); with it,
    // sunlight reflected into the shadow is b = rho/pi b_sun.
    let mut la_inc = (shade.wsum >= 8.0 && shade.aa > 0.0).then(|| ((shade.ay - ld * shade.ab) / shade.aa - la).abs());
    // Ld of one orientation with La fixed: sum w b (y - La a) / sum w b^2.
    let sun_mass: f64 = parts.sunlit.iter().map(|p| p.wsum).sum();
    let mut ld_inc = parts
        .sunlit
        .iter()
        .filter(|p| p.wsum >= 8.0 && p.wsum >= 0.05 * sun_mass && p.bb > 0.0)
        .map(|p| ((p.by - la * p.ab) / p.bb - ld).abs())
        .reduce(f64::max);
    // Refit without the pixels near shadow edges (when they are a minority).
    let off_edge = total.without(&parts.edge);
    if off_edge.n >= total.n / 2 {
        if let Some((a, b)) = solve(&off_edge, Fit::Both) {
            la_inc = Some(la_inc.unwrap_or(0.0).max((a - la).abs()));
            ld_inc = Some(ld_inc.unwrap_or(0.0).max((b - ld).abs()));
        }
    }
    (la_inc, ld_inc)
}

/// Reported standard error of each term: the larger of the model's and the jackknife's, with
/// the inconsistency added in quadrature; and the fraction of the weight left on the pixels.
pub(super) fn apply_checks(out: &mut ChannelEstimate, parts: &Parts, fit: Fit) {
    let total = parts.total();
    let (jk_la, jk_ld) = jackknife(parts, &total, fit);
    out.la_stderr_jackknife = jk_la;
    out.ld_stderr_jackknife = jk_ld;
    if let (Fit::Both, Some(la), Some(ld)) = (fit, out.la, out.ld) {
        (out.la_inconsistency, out.ld_inconsistency) = inconsistency(parts, &total, (la, ld));
    }
    out.inlier_fraction = Some(total.wsum / total.n.max(1) as f64);
    let combine = |model: Option<f64>, jk: Option<f64>, inc: Option<f64>| {
        let stat = match (model, jk) {
            (Some(a), Some(b)) => Some(a.max(b)),
            (a, None) => a,
            (None, b) => b,
        };
        stat.map(|s| (s * s + inc.unwrap_or(0.0).powi(2)).sqrt())
    };
    if out.la.is_some() {
        out.la_stderr = combine(out.la_stderr, jk_la, out.la_inconsistency);
    }
    if out.ld.is_some() {
        out.ld_stderr = combine(out.ld_stderr, jk_ld, out.ld_inconsistency);
    }
}
