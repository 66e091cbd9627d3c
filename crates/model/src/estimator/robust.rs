//! Robust fits: iteratively reweighted least squares on one channel's rows (Huber iterations,
//! then Tukey's biweight at a fixed scale, as an MM-estimator does), whether the weighted fit
//! still identifies what the unweighted one did, and the M-estimator's sandwich standard errors.

use super::checks::{apply_checks, finish};
use super::input::{Key, Row};
use super::sums::{accumulate, solve, Parts, Sums};
use super::{ChannelEstimate, Fit, SKYLIT_MIN, SUNLIT_MIN};

fn residuals_into(rows: &[Row], la: f64, ld: f64, out: &mut Vec<f32>) {
    out.clear();
    out.extend(rows.iter().map(|r| (r.y as f64 - la * r.a as f64 - ld * r.b as f64) as f32));
}

fn median(v: &mut [f32]) -> f32 {
    if v.is_empty() {
        return 0.0;
    }
    let k = v.len() / 2;
    *v.select_nth_unstable_by(k, |a, b| a.total_cmp(b)).1
}

const HUBER_STEPS: u32 = 6;
const MAX_IRLS: u32 = 40;

/// IRLS on one channel's rows: Huber (k = 1.345) iterations to get near the bulk of the data,
/// then Tukey's biweight (c = 4.685), which gives zero weight to pixels the model cannot
/// explain. Scale: 1.4826 * median |residual|.
pub(super) fn robust_channel(
    rows: &[Row],
    keys: &[Key],
    fit: Fit,
    start: (f64, f64),
    out: &mut ChannelEstimate,
    t: usize,
) {
    let (mut la, mut ld) = start;
    let mut w = vec![1.0f32; rows.len()];
    let mut r = Vec::with_capacity(rows.len());
    let mut absr = Vec::with_capacity(rows.len());
    let mean_y = rows.iter().map(|r| r.y.abs() as f64).sum::<f64>() / rows.len().max(1) as f64;
    // Scale and rule of the last weights, for the sandwich below (None: weights all 1).
    let mut last: Option<(f64, bool)> = None;
    let mut scale = 0.0f64;
    for it in 0..MAX_IRLS {
        residuals_into(rows, la, ld, &mut r);
        let tukey = it >= HUBER_STEPS;
        // The scale follows the Huber steps, then stays fixed for Tukey's (as an MM-estimator
        // does): Tukey's weights then converge without a median per iteration.
        if !tukey {
            absr.clear();
            absr.extend(r.iter().map(|x| x.abs()));
            scale = 1.4826 * median(&mut absr) as f64;
        }
        // Residuals at float-noise level: the model explains every pixel; weights stay 1.
        if scale <= 1e-6 * mean_y {
            break;
        }
        last = Some((scale, tukey));
        for (wi, &ri) in w.iter_mut().zip(&r) {
            let u = ri.abs() as f64 / scale;
            *wi = if tukey {
                let q = 1.0 - (u / 4.685).powi(2);
                if q > 0.0 {
                    (q * q) as f32
                } else {
                    0.0
                }
            } else if u <= 1.345 {
                1.0
            } else {
                (1.345 / u) as f32
            };
        }
        let s = accumulate(rows, &w, t);
        let Some((nla, nld)) = solve(&s, fit) else { break };
        let change = (nla - la).abs() + (nld - ld).abs();
        la = nla;
        ld = nld;
        out.iterations = it + 1;
        // f32 residuals and weights: 1e-6 relative is as tight as the data allow.
        if tukey && change <= 1e-6 * (la.abs() + ld.abs()).max(1e-12) {
            break;
        }
    }
    out.converged = out.iterations < MAX_IRLS;
    residuals_into(rows, la, ld, &mut r);
    let s = accumulate(rows, &w, t);
    // The weighted fit must still identify what the unweighted one did: Tukey may have rejected
    // (nearly) all sunlit or all sky-lit pixels.
    let lit = |f: fn(&Row) -> bool| rows.iter().zip(&w).filter(|(r, _)| f(r)).map(|(_, &w)| w as f64).sum::<f64>();
    let sun_mass = lit(|r| r.lit > SUNLIT_MIN);
    let sky_mass = lit(|r| r.a > SKYLIT_MIN);
    let det = s.aa * s.bb - s.ab * s.ab;
    // `!(x > 0)`, not `x <= 0`: a NaN determinant or sum is lost too.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    let lost = match fit {
        Fit::Both => sun_mass < 8.0 || sky_mass < 8.0 || !(det > 0.0),
        Fit::SkyOnly => sky_mass < 8.0 || !(s.aa > 0.0),
        Fit::SunOnly => sun_mass < 8.0 || !(s.bb > 0.0),
        Fit::None => true,
    };
    if lost {
        out.fit = Fit::None;
        out.reason = Some(format!(
            "the robust fit rejected the pixels it needs (weight left on sunlit {sun_mass:.1}, sky-lit {sky_mass:.1}): try --plain or check the inputs"
        ));
        return;
    }
    // Standard errors: the M-estimator sandwich B^-1 M B^-1 with B = sum psi'(u) x x^T and
    // M = sum psi(u)^2 scale^2 x x^T = sum (w r)^2 x x^T (HC1 scale). sigma^2 (A^T W A)^-1
    // understates the scatter once Tukey down-weights pixels (tests/estimator.rs measures it).
    let dpsi = |ri: f32, wi: f32| -> f64 {
        match last {
            None => wi as f64,
            Some((scale, tukey)) => {
                let u = ri.abs() as f64 / scale;
                if tukey {
                    let q = (u / 4.685).powi(2);
                    if q < 1.0 {
                        (1.0 - q) * (1.0 - 5.0 * q)
                    } else {
                        0.0
                    }
                } else if u <= 1.345 {
                    1.0
                } else {
                    0.0
                }
            }
        }
    };
    let (mut rss, mut m_aa, mut m_ab, mut m_bb) = (0.0, 0.0, 0.0, 0.0);
    let (mut b_aa, mut b_ab, mut b_bb) = (0.0, 0.0, 0.0);
    for (row, (&ri, &wi)) in rows.iter().zip(r.iter().zip(&w)) {
        let e = ri as f64;
        rss += e * e;
        let k = (wi as f64 * e).powi(2);
        let d = dpsi(ri, wi);
        let (a, b) = (row.a as f64, row.b as f64);
        m_aa += k * a * a;
        m_ab += k * a * b;
        m_bb += k * b * b;
        b_aa += d * a * a;
        b_ab += d * a * b;
        b_bb += d * b * b;
    }
    let n = out.pixels;
    finish(out, fit, (la, ld), &Sums { n, ..s }, 0.0, 0.0, rss);
    // If psi' makes B indefinite (many residuals far out), fall back to A^T W A.
    let bdet = b_aa * b_bb - b_ab * b_ab;
    let (b_aa, b_ab, b_bb, bdet) =
        if bdet > 0.0 && b_aa > 0.0 { (b_aa, b_ab, b_bb, bdet) } else { (s.aa, s.ab, s.bb, det) };
    let p = if fit == Fit::Both { 2.0 } else { 1.0 };
    let hc1 = n as f64 / (n as f64 - p).max(1.0);
    match fit {
        Fit::Both => {
            let (i_aa, i_ab, i_bb) = (b_bb / bdet, -b_ab / bdet, b_aa / bdet);
            let v_la = i_aa * (m_aa * i_aa + m_ab * i_ab) + i_ab * (m_ab * i_aa + m_bb * i_ab);
            let v_ld = i_ab * (m_aa * i_ab + m_ab * i_bb) + i_bb * (m_ab * i_ab + m_bb * i_bb);
            out.la_stderr = Some((hc1 * v_la).max(0.0).sqrt());
            out.ld_stderr = Some((hc1 * v_ld).max(0.0).sqrt());
        }
        Fit::SkyOnly => out.la_stderr = Some((hc1 * m_aa).sqrt() / if b_aa > 0.0 { b_aa } else { s.aa }),
        Fit::SunOnly => out.ld_stderr = Some((hc1 * m_bb).sqrt() / if b_bb > 0.0 { b_bb } else { s.bb }),
        Fit::None => {}
    }
    apply_checks(out, &Parts::from_rows(rows, keys, &w), fit);
    if !out.converged {
        out.reason = Some(format!("IRLS did not converge in {MAX_IRLS} iterations (estimate kept)"));
    }
}
