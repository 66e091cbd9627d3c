//! The camera's response, recovered from the photo itself (issue 34). A phone or a game engine
//! delivers 8-bit codes through a tone curve, not sRGB-encoded radiance, and reading such a
//! photo through the sRGB curve put La and Ld off by about half. The inverse response `g` maps a
//! code `I` in [0, 1] (the 8-bit value / 255) to linear radiance, one curve for all channels.
//!
//! With a fixed basis of increasing functions, `g(I) = sum_k a_k m_k(I)` with every `a_k >= 0`
//! and `m_k(0) = 0`, so `g` is increasing with `g(0) = 0` by construction. The model
//! `g(I_pc) = La_c sky_pc + Ld_c sun_pc` (pixel p, channel c; `sky` and `sun` the model's
//! columns, bounce light included: `rho/pi (c + b_sky)` and `rho/pi (s max(0, n.l) + b_sun)`) is
//! linear in `a` and the light together: one least-squares problem per photo. Its scale is
//! fixed by `g(1) = 1` (a white code is radiance 1 in the fit's units), so the light comes out
//! up to the camera's exposure, as with any photo whose exposure is not given.
//!
//! Solving: for given `a` each channel's La, Ld are a plain least-squares fit, so they are
//! eliminated (the Schur complement of their 2x2 block), leaving a quadratic in `a` with
//! `a >= 0` and `n.a = 1` (`n_k = m_k(1)`). Its minimum lies on some support of `a`; with
//! `BASIS.len()` = 8 every support (255) is tried, the equality-constrained minimum solved on
//! each, and the best one with every coefficient >= 0 kept: the exact minimum of a convex
//! problem, no iteration. A small ridge towards the sRGB curve (`RIDGE`, relative to the
//! data's own scale) keeps a photo with a narrow range of codes from choosing a wild curve.
//!
//! The caller picks the samples: codes strictly inside (0, 1) (a crushed or blown channel
//! measures nothing), above the near-black floor (`MIN_CODE`), on the twin's foreground.

// The sums and eliminations index small matrices as the formulas in the docs write them.
#![allow(clippy::needless_range_loop)]

use crate::colour::srgb_decode;

/// The basis functions `m_k`, each increasing on [0, 1] with `m_k(0) = 0`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BasisFn {
    /// The sRGB decoding curve: the start and the ridge's target.
    Srgb,
    /// `I^p`: gamma curves, and (large p) a tone curve's shoulder.
    Power(f64),
    /// `1 - (1 - I)^p`: a tone curve's toe.
    Toe(f64),
}

impl BasisFn {
    pub fn eval(self, i: f64) -> f64 {
        let i = i.clamp(0.0, 1.0);
        match self {
            BasisFn::Srgb => srgb_decode(i as f32) as f64,
            BasisFn::Power(p) => i.powf(p),
            BasisFn::Toe(p) => 1.0 - (1.0 - i).powf(p),
        }
    }
}

/// The basis: sRGB, powers from linear to a steep shoulder, and two toes.
pub const BASIS: [BasisFn; 8] = [
    BasisFn::Srgb,
    BasisFn::Power(1.0),
    BasisFn::Power(2.0),
    BasisFn::Power(3.0),
    BasisFn::Power(4.0),
    BasisFn::Power(8.0),
    BasisFn::Toe(2.0),
    BasisFn::Toe(4.0),
];
const K: usize = BASIS.len();

/// The ridge towards the sRGB curve, relative to the mean diagonal of the data's quadratic.
pub const RIDGE: f64 = 1e-6;
/// Codes below this carry too little signal over an 8-bit step (4/255).
pub const MIN_CODE: f32 = 4.0 / 255.0;
/// At least this many samples in each channel.
pub const MIN_SAMPLES: usize = 64;

/// An inverse response `g(I) = sum_k coefs[k] m_k(I)` (`BASIS`), `g(1) = 1`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct InverseResponse {
    pub coefs: [f64; K],
}

impl InverseResponse {
    /// The sRGB curve (`g(1) = 1` already).
    pub fn srgb() -> Self {
        let mut coefs = [0.0; K];
        coefs[0] = 1.0;
        InverseResponse { coefs }
    }

    /// Linear radiance (in the fit's units) of code `i`.
    pub fn eval(&self, i: f64) -> f64 {
        BASIS.iter().zip(&self.coefs).map(|(m, a)| a * m.eval(i)).sum()
    }

    /// The forward response: the code of radiance `l` (clamped to [0, g(1)]), by bisection
    /// (g is increasing).
    pub fn forward(&self, l: f64) -> f64 {
        let target = l.clamp(0.0, self.eval(1.0));
        let (mut lo, mut hi) = (0.0f64, 1.0f64);
        for _ in 0..48 {
            let mid = 0.5 * (lo + hi);
            if self.eval(mid) < target {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }

    /// `(code, radiance)` at `n` + 1 evenly spaced codes: the curve for the JSON and its plot.
    pub fn table(&self, n: usize) -> Vec<[f64; 2]> {
        (0..=n.max(1)).map(|j| j as f64 / n.max(1) as f64).map(|i| [i, self.eval(i)]).collect()
    }
}

/// One pixel-channel of the fit: its code and the model's two columns there.
#[derive(Clone, Copy, Debug)]
pub struct ResponseSample {
    pub channel: usize,
    pub code: f32,
    pub sky: f64,
    pub sun: f64,
}

/// The fitted response and the light in its units.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ResponseFit {
    pub response: InverseResponse,
    pub la: [f64; 3],
    pub ld: [f64; 3],
    /// Residual sum of squares of `g(I) - (La sky + Ld sun)` over the samples.
    pub rss: f64,
    pub samples: [usize; 3],
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ResponseError {
    #[error("channel {channel} has {got} usable samples for the camera's response; it needs {MIN_SAMPLES}")]
    TooFew { channel: usize, got: usize },
    #[error("the samples do not determine the camera's response (their codes or the light's two columns do not vary)")]
    Degenerate,
}

/// Per channel: the sums that make its share of the quadratic.
#[derive(Clone, Default)]
struct ChannelSums {
    mm: [[f64; K]; K],
    mx: [[f64; 2]; K],
    xx: [[f64; 2]; 2],
    n: usize,
}

/// Fits the inverse response and the light to `samples` (module docs).
pub fn fit_response(samples: impl IntoIterator<Item = ResponseSample>) -> Result<ResponseFit, ResponseError> {
    let mut sums: [ChannelSums; 3] = Default::default();
    for s in samples {
        if s.channel > 2 || !(s.code.is_finite() && s.sky.is_finite() && s.sun.is_finite()) {
            continue;
        }
        let m: [f64; K] = BASIS.map(|b| b.eval(s.code as f64));
        let x = [s.sky, s.sun];
        let c = &mut sums[s.channel];
        for i in 0..K {
            for j in 0..K {
                c.mm[i][j] += m[i] * m[j];
            }
            for j in 0..2 {
                c.mx[i][j] += m[i] * x[j];
            }
        }
        for i in 0..2 {
            for j in 0..2 {
                c.xx[i][j] += x[i] * x[j];
            }
        }
        c.n += 1;
    }
    for (channel, c) in sums.iter().enumerate() {
        if c.n < MIN_SAMPLES {
            return Err(ResponseError::TooFew { channel, got: c.n });
        }
    }
    // Q = sum_c MtM - MtX (XtX)^-1 XtM: the residual's quadratic in a, the light eliminated.
    let mut q = [[0.0f64; K]; K];
    let mut inv_xx = [[[0.0f64; 2]; 2]; 3];
    for (c, s) in sums.iter().enumerate() {
        let det = s.xx[0][0] * s.xx[1][1] - s.xx[0][1] * s.xx[1][0];
        let floor = 1e-12 * (s.xx[0][0] * s.xx[1][1]).max(f64::MIN_POSITIVE);
        if det.is_nan() || det <= floor {
            return Err(ResponseError::Degenerate);
        }
        inv_xx[c] = [[s.xx[1][1] / det, -s.xx[0][1] / det], [-s.xx[1][0] / det, s.xx[0][0] / det]];
        for i in 0..K {
            for j in 0..K {
                let mut proj = 0.0;
                for u in 0..2 {
                    for v in 0..2 {
                        proj += s.mx[i][u] * inv_xx[c][u][v] * s.mx[j][v];
                    }
                }
                q[i][j] += s.mm[i][j] - proj;
            }
        }
    }
    // The ridge towards sRGB: + lambda |a - e0|^2.
    let lambda = RIDGE * (0..K).map(|i| q[i][i]).sum::<f64>() / K as f64;
    let mut h = q;
    (0..K).for_each(|i| h[i][i] += lambda);
    let mut f = [0.0f64; K];
    f[0] = lambda;
    let n: [f64; K] = BASIS.map(|b| b.eval(1.0));
    let a = best_support(&h, &f, &n).ok_or(ResponseError::Degenerate)?;
    let response = InverseResponse { coefs: a };
    // The light per channel for that curve, and the residual.
    let (mut la, mut ld, mut rss) = ([0.0; 3], [0.0; 3], 0.0);
    for (c, s) in sums.iter().enumerate() {
        let xtg: [f64; 2] = std::array::from_fn(|u| (0..K).map(|k| s.mx[k][u] * a[k]).sum());
        la[c] = inv_xx[c][0][0] * xtg[0] + inv_xx[c][0][1] * xtg[1];
        ld[c] = inv_xx[c][1][0] * xtg[0] + inv_xx[c][1][1] * xtg[1];
        let gg: f64 = (0..K).flat_map(|i| (0..K).map(move |j| (i, j))).map(|(i, j)| a[i] * s.mm[i][j] * a[j]).sum();
        rss += gg - (la[c] * xtg[0] + ld[c] * xtg[1]);
    }
    if la.iter().chain(&ld).any(|v| !v.is_finite()) {
        return Err(ResponseError::Degenerate);
    }
    Ok(ResponseFit { response, la, ld, rss: rss.max(0.0), samples: sums.map(|s| s.n) })
}

/// The light per channel through a given curve (`--response srgb`, a file's curve, or the
/// fitted one): the plain least-squares fit of `g(I) = La sky + Ld sun`.
pub fn fit_light(
    response: &InverseResponse,
    samples: impl IntoIterator<Item = ResponseSample>,
) -> Result<([f64; 3], [f64; 3]), ResponseError> {
    let mut xx = [[[0.0f64; 2]; 2]; 3];
    let mut xg = [[0.0f64; 2]; 3];
    let mut n = [0usize; 3];
    for s in samples {
        if s.channel > 2 || !(s.code.is_finite() && s.sky.is_finite() && s.sun.is_finite()) {
            continue;
        }
        let (x, g, c) = ([s.sky, s.sun], response.eval(s.code as f64), s.channel);
        for i in 0..2 {
            for j in 0..2 {
                xx[c][i][j] += x[i] * x[j];
            }
            xg[c][i] += x[i] * g;
        }
        n[c] += 1;
    }
    let (mut la, mut ld) = ([0.0; 3], [0.0; 3]);
    for c in 0..3 {
        if n[c] < MIN_SAMPLES {
            return Err(ResponseError::TooFew { channel: c, got: n[c] });
        }
        let m = xx[c];
        let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
        let floor = 1e-12 * (m[0][0] * m[1][1]).max(f64::MIN_POSITIVE);
        if det.is_nan() || det <= floor {
            return Err(ResponseError::Degenerate);
        }
        la[c] = (m[1][1] * xg[c][0] - m[0][1] * xg[c][1]) / det;
        ld[c] = (m[0][0] * xg[c][1] - m[1][0] * xg[c][0]) / det;
    }
    Ok((la, ld))
}

/// `argmin a.H.a - 2 f.a` over `a >= 0`, `n.a = 1`: every support tried (module docs).
fn best_support(h: &[[f64; K]; K], f: &[f64; K], n: &[f64; K]) -> Option<[f64; K]> {
    let mut best: Option<([f64; K], f64)> = None;
    for mask in 1u32..(1 << K) {
        let idx: Vec<usize> = (0..K).filter(|&k| mask & (1 << k) != 0).collect();
        let m = idx.len();
        // KKT: [2 H_SS  n_S; n_S^T  0] [a_S; mu] = [2 f_S; 1].
        let mut sys = vec![vec![0.0f64; m + 2]; m + 1];
        for (r, &i) in idx.iter().enumerate() {
            for (c, &j) in idx.iter().enumerate() {
                sys[r][c] = 2.0 * h[i][j];
            }
            sys[r][m] = n[i];
            sys[r][m + 1] = 2.0 * f[i];
        }
        for (c, &j) in idx.iter().enumerate() {
            sys[m][c] = n[j];
        }
        sys[m][m + 1] = 1.0;
        let Some(x) = solve(sys) else { continue };
        if x[..m].iter().any(|&v| v < -1e-12 || !v.is_finite()) {
            continue;
        }
        let mut a = [0.0f64; K];
        for (r, &i) in idx.iter().enumerate() {
            a[i] = x[r].max(0.0);
        }
        let obj: f64 = (0..K).map(|i| a[i] * ((0..K).map(|j| h[i][j] * a[j]).sum::<f64>() - 2.0 * f[i])).sum();
        if best.as_ref().is_none_or(|(_, b)| obj < *b) {
            best = Some((a, obj));
        }
    }
    best.map(|(a, _)| a)
}

/// Gaussian elimination with partial pivoting on an augmented matrix; None when singular.
fn solve(mut a: Vec<Vec<f64>>) -> Option<Vec<f64>> {
    let n = a.len();
    let scale = a.iter().flat_map(|r| r[..n].iter()).fold(0.0f64, |m, v| m.max(v.abs())).max(f64::MIN_POSITIVE);
    for col in 0..n {
        let p = (col..n).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[p][col].abs() <= 1e-13 * scale {
            return None;
        }
        a.swap(col, p);
        for r in 0..n {
            if r != col {
                let k = a[r][col] / a[col][col];
                if k != 0.0 {
                    for c in col..=n {
                        a[r][c] -= k * a[col][c];
                    }
                }
            }
        }
    }
    Some((0..n).map(|i| a[i][n] / a[i][i]).collect())
}

#[cfg(test)]
mod tests;
