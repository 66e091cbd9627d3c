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
//! fixed on the data (the mean of `g` over the samples is 1: a scale fixed at one code lets the
//! curve collapse to 0 over the photo's codes), then reported as `g(1) = 1` (a white code is
//! radiance 1 in the fit's units), so the light comes out up to the camera's exposure, as with
//! any photo whose exposure is not given.
//!
//! Solving: for given `a` each channel's La, Ld are a plain least-squares fit, so they are
//! eliminated (the Schur complement of their 2x2 block), leaving a quadratic in `a` with
//! `a >= 0` and `n.a = 1` (`n_k` the mean of `m_k` over the samples). Its minimum lies on some support of `a`; with
//! `BASIS.len()` = 10 every support (1023) is tried, the equality-constrained minimum solved on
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

/// The basis: sRGB, powers from a square root (a contrast curve's steep dark end) to a steep
/// shoulder, and three toes (the square root's at the bright end).
pub const BASIS: [BasisFn; 10] = [
    BasisFn::Srgb,
    BasisFn::Power(0.5),
    BasisFn::Power(1.0),
    BasisFn::Power(2.0),
    BasisFn::Power(3.0),
    BasisFn::Power(4.0),
    BasisFn::Power(8.0),
    BasisFn::Toe(0.5),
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

    /// A linear camera: radiance proportional to the code (`--response linear`).
    pub fn linear() -> Self {
        let mut coefs = [0.0; K];
        coefs[2] = 1.0;
        InverseResponse { coefs }
    }

    /// The basis's names as the JSON writes them (`{:?}` of each `BasisFn`).
    pub fn basis_names() -> Vec<String> {
        BASIS.iter().map(|b| format!("{b:?}")).collect()
    }

    /// A curve given by its coefficients on `basis` (a response file: what the JSON's
    /// `response` holds). The basis must be this one, the coefficients finite and >= 0 with
    /// `g(1) = 1` (within 1e-3): anything else is another curve than the file meant.
    pub fn from_coefs(basis: &[String], coefs: &[f64]) -> Result<Self, String> {
        let names = Self::basis_names();
        if basis != names.as_slice() {
            return Err(format!("its basis {basis:?} is not sunsky's ({names:?})"));
        }
        if coefs.len() != K {
            return Err(format!("it has {} coefficients; the basis has {K}", coefs.len()));
        }
        if let Some((k, a)) = coefs.iter().enumerate().find(|(_, a)| !(a.is_finite() && **a >= 0.0)) {
            return Err(format!(
                "coefficient {k} ({}) is {a}: each must be finite and >= 0 (an increasing curve)",
                names[k]
            ));
        }
        let g = InverseResponse { coefs: std::array::from_fn(|k| coefs[k]) };
        let top = g.eval(1.0);
        if (top - 1.0).abs() > 1e-3 {
            return Err(format!("g(1) is {top}: a response's scale is fixed by g(1) = 1"));
        }
        Ok(g)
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

/// The forward response for many radiances at once (a composite back into the photo's tone):
/// `g` tabulated at `FORWARD_STEPS` + 1 codes, inverted by search and linear interpolation.
/// The code lies in its table interval, so it is within 1/4096 (a sixteenth of an 8-bit step).
#[derive(Clone, Debug)]
pub struct ForwardCurve {
    g: Vec<f64>,
}

pub const FORWARD_STEPS: usize = 4096;

impl ForwardCurve {
    pub fn new(g: &InverseResponse) -> Self {
        ForwardCurve { g: (0..=FORWARD_STEPS).map(|j| g.eval(j as f64 / FORWARD_STEPS as f64)).collect() }
    }

    /// The code in [0, 1] of radiance `l` (in the curve's units; clamped to [g(0), g(1)]).
    pub fn code(&self, l: f64) -> f64 {
        let last = FORWARD_STEPS;
        // `!(x > y)`: a NaN fails too.
        #[allow(clippy::neg_cmp_op_on_partial_ord)]
        if !(l > self.g[0]) {
            return 0.0;
        }
        if l >= self.g[last] {
            return 1.0;
        }
        // The first tabulated value >= l (g increasing), and linear between it and the one before.
        let j = self.g.partition_point(|&v| v < l).clamp(1, last);
        let (a, b) = (self.g[j - 1], self.g[j]);
        let t = if b > a { (l - a) / (b - a) } else { 0.0 };
        ((j - 1) as f64 + t) / last as f64
    }
}

/// One pixel-channel of the fit: its code and the model's two columns there, and the image
/// tile it lies in (the bootstrap resamples tiles: neighbouring pixels share their misfit).
#[derive(Clone, Copy, Debug)]
pub struct ResponseSample {
    pub channel: usize,
    pub code: f32,
    pub sky: f64,
    pub sun: f64,
    pub tile: u32,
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

/// How far the light moves when the curve is fitted to other draws of the photo's tiles
/// (`fit_response_spread`): per channel, the standard deviation over the draws of La and of
/// Ld relative to the fit's, after each draw's one common gain (a curve's scale is the
/// exposure's, which the light does not fix).
#[derive(Clone, Debug, serde::Serialize)]
pub struct ResponseSpread {
    pub la: [f64; 3],
    pub ld: [f64; 3],
    pub draws: usize,
    pub tiles: usize,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ResponseError {
    #[error("channel {channel} has {got} usable samples for the camera's response; it needs {MIN_SAMPLES}")]
    TooFew { channel: usize, got: usize },
    #[error("the samples do not determine the camera's response (their codes or the light's two columns do not vary)")]
    Degenerate,
}

/// Per channel: the sums that make its share of the quadratic, and of the scale's constraint.
#[derive(Clone, Default)]
struct ChannelSums {
    mm: [[f64; K]; K],
    mx: [[f64; 2]; K],
    xx: [[f64; 2]; 2],
    m: [f64; K],
    n: usize,
}

impl ChannelSums {
    /// One sample of weight `w`.
    fn push(&mut self, m: &[f64; K], x: [f64; 2], w: f64) {
        for i in 0..K {
            for j in 0..K {
                self.mm[i][j] += w * m[i] * m[j];
            }
            for j in 0..2 {
                self.mx[i][j] += w * m[i] * x[j];
            }
            self.m[i] += w * m[i];
        }
        for i in 0..2 {
            for j in 0..2 {
                self.xx[i][j] += w * x[i] * x[j];
            }
        }
        self.n += 1;
    }

    fn add(&mut self, o: &ChannelSums) {
        for i in 0..K {
            for j in 0..K {
                self.mm[i][j] += o.mm[i][j];
            }
            for j in 0..2 {
                self.mx[i][j] += o.mx[i][j];
            }
            self.m[i] += o.m[i];
        }
        for i in 0..2 {
            for j in 0..2 {
                self.xx[i][j] += o.xx[i][j];
            }
        }
        self.n += o.n;
    }
}

type TileSums = [ChannelSums; 3];

/// A sample with its basis values, ready to be summed with any weight.
struct Prepared {
    m: [f64; K],
    x: [f64; 2],
    channel: usize,
    tile: u32,
}

fn prepare(samples: impl IntoIterator<Item = ResponseSample>) -> Vec<Prepared> {
    samples
        .into_iter()
        .filter(|s| s.channel <= 2 && s.code.is_finite() && s.sky.is_finite() && s.sun.is_finite())
        .map(|s| Prepared {
            m: BASIS.map(|b| b.eval(s.code as f64)),
            x: [s.sky, s.sun],
            channel: s.channel,
            tile: s.tile,
        })
        .collect()
}

/// The samples' weighted sums per tile (in tile order: the draws below are reproducible).
fn tile_sums(samples: &[Prepared], w: &[f64]) -> Vec<TileSums> {
    let mut tiles: std::collections::BTreeMap<u32, TileSums> = Default::default();
    for (s, &w) in samples.iter().zip(w) {
        tiles.entry(s.tile).or_default()[s.channel].push(&s.m, s.x, w);
    }
    tiles.into_values().collect()
}

fn total(tiles: &[TileSums]) -> TileSums {
    let mut sums: TileSums = Default::default();
    for t in tiles {
        (0..3).for_each(|c| sums[c].add(&t[c]));
    }
    sums
}

/// Iterations of the robust fit: Huber's first (the scale re-estimated each), then Tukey's
/// biweight at the last scale, as the light's robust fit does (`estimator::robust`).
const HUBER_STEPS: usize = 4;
const TUKEY_STEPS: usize = 6;

/// The fit, robust: pixels the model does not explain (a mixed pixel, a highlight, light the
/// twin misses) are down-weighted, so that the curve is not bent to explain them. The scale is
/// 1.4826 median |residual|; Huber k = 1.345, Tukey c = 4.685. Returns the fit and the weights.
fn robust_fit(samples: &[Prepared]) -> Result<(ResponseFit, Vec<f64>), ResponseError> {
    let mut w = vec![1.0f64; samples.len()];
    let mut fit = solve_sums(&total(&tile_sums(samples, &w)))?;
    // The weights `fit` was solved with (a failed solve's are not kept).
    let mut fit_w = w.clone();
    let mut scale = 0.0f64;
    for it in 0..HUBER_STEPS + TUKEY_STEPS {
        let r: Vec<f64> = samples
            .iter()
            .map(|s| {
                let g: f64 = s.m.iter().zip(&fit.response.coefs).map(|(m, a)| m * a).sum();
                g - fit.la[s.channel] * s.x[0] - fit.ld[s.channel] * s.x[1]
            })
            .collect();
        let tukey = it >= HUBER_STEPS;
        if !tukey {
            let mut a: Vec<f64> = r.iter().map(|v| v.abs()).collect();
            let k = a.len() / 2;
            scale = 1.4826 * *a.select_nth_unstable_by(k, |x, y| x.total_cmp(y)).1;
        }
        #[allow(clippy::neg_cmp_op_on_partial_ord)]
        if !(scale > 0.0) {
            break;
        }
        for (wi, ri) in w.iter_mut().zip(&r) {
            let u = ri.abs() / scale;
            *wi = if tukey {
                (1.0 - (u / 4.685).powi(2)).max(0.0).powi(2)
            } else if u <= 1.345 {
                1.0
            } else {
                1.345 / u
            };
        }
        match solve_sums(&total(&tile_sums(samples, &w))) {
            Ok(f) => {
                fit = f;
                fit_w.clone_from(&w);
            }
            Err(_) => break,
        }
    }
    Ok((fit, fit_w))
}

/// Fits the inverse response and the light to `samples` (module docs).
pub fn fit_response(samples: impl IntoIterator<Item = ResponseSample>) -> Result<ResponseFit, ResponseError> {
    robust_fit(&prepare(samples)).map(|(f, _)| f)
}

/// `fit_response`, and how far the light moves over `draws` bootstrap draws of the photo's
/// tiles (each draw as many tiles as the photo has, with replacement, the robust fit's weights
/// kept; a draw the curve cannot be fitted to is skipped). The spread is the fit's uncertainty
/// that the curve adds to the light's: a photo whose codes leave the curve loose moves the
/// light far.
pub fn fit_response_spread(
    samples: impl IntoIterator<Item = ResponseSample>,
    draws: usize,
) -> Result<(ResponseFit, ResponseSpread), ResponseError> {
    let samples = prepare(samples);
    let (fit, w) = robust_fit(&samples)?;
    let tiles = tile_sums(&samples, &w);
    let mut rng = 0x5eed_u64;
    let mut next = |n: usize| {
        rng = rng.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((rng >> 33) as usize) % n
    };
    // Per term: a term near 0 (a weak sun's Ld) has no relative spread to speak of and must
    // not spoil the others', so each term is judged alone and the common gain is taken from
    // the terms that are well away from 0.
    let terms: Vec<f64> = fit.la.iter().chain(&fit.ld).copied().collect();
    let top = terms.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let usable: Vec<bool> = terms.iter().map(|v| *v > 1e-6 * top).collect();
    let (mut sq, mut used) = ([0.0f64; 6], [0usize; 6]);
    let mut draws_used = 0usize;
    for _ in 0..draws {
        let mut d: TileSums = Default::default();
        for _ in 0..tiles.len() {
            let t = &tiles[next(tiles.len())];
            (0..3).for_each(|c| d[c].add(&t[c]));
        }
        let Ok(f) = solve_sums(&d) else { continue };
        let drawn: Vec<f64> = f.la.iter().chain(&f.ld).copied().collect();
        let r: Vec<Option<f64>> =
            (0..6).map(|j| Some(drawn[j] / terms[j]).filter(|x| usable[j] && x.is_finite() && *x > 0.0)).collect();
        let logs: Vec<f64> = r.iter().flatten().map(|x| x.ln()).collect();
        if logs.is_empty() {
            continue;
        }
        let gain = (logs.iter().sum::<f64>() / logs.len() as f64).exp();
        for j in 0..6 {
            if let Some(x) = r[j] {
                sq[j] += (x / gain - 1.0).powi(2);
                used[j] += 1;
            }
        }
        draws_used += 1;
    }
    // A term near 0 carries no relative spread (0: its own standard error speaks for it); a
    // term the draws could not measure, an infinite one.
    let sd = |j: usize| match (usable[j], used[j]) {
        (false, _) => 0.0,
        (true, n) if n > 1 => (sq[j] / (n - 1) as f64).sqrt(),
        _ => f64::INFINITY,
    };
    let spread = ResponseSpread {
        la: std::array::from_fn(sd),
        ld: std::array::from_fn(|c| sd(3 + c)),
        draws: draws_used,
        tiles: tiles.len(),
    };
    Ok((fit, spread))
}

/// The fit from the sums (module docs).
fn solve_sums(sums: &TileSums) -> Result<ResponseFit, ResponseError> {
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
    // The scale is fixed on the data: the mean of g over the samples is 1. Fixed at g(1) = 1
    // instead, a curve near 0 over the codes the photo has and steep above them (I^8) fits
    // any photo with a light near 0: the residual shrinks with the signal. Rescaled to
    // g(1) = 1 after the solve (the same curve up to the exposure).
    let total: usize = sums.iter().map(|c| c.n).sum();
    let n: [f64; K] = std::array::from_fn(|k| sums.iter().map(|c| c.m[k]).sum::<f64>() / total as f64);
    // `!(x > y)`: a NaN fails too.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    if !(n[0] > 0.0) {
        return Err(ResponseError::Degenerate);
    }
    // The ridge towards sRGB at that scale: + lambda |a - e0 / n_0|^2.
    let lambda = RIDGE * (0..K).map(|i| q[i][i]).sum::<f64>() / K as f64;
    let mut h = q;
    (0..K).for_each(|i| h[i][i] += lambda);
    let mut f = [0.0f64; K];
    f[0] = lambda / n[0];
    let a = best_support(&h, &f, &n).ok_or(ResponseError::Degenerate)?;
    let top: f64 = BASIS.iter().zip(&a).map(|(m, a)| a * m.eval(1.0)).sum();
    if !(top > 0.0 && top.is_finite()) {
        return Err(ResponseError::Degenerate);
    }
    let a = a.map(|v| v / top);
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
    Ok(ResponseFit { response, la, ld, rss: rss.max(0.0), samples: sums.clone().map(|s| s.n) })
}

/// Where the curve is only extrapolated for a channel's sun: the fraction of that channel's
/// sunlit samples (the fitted sun more than half the model there) whose codes lie above the
/// 95th percentile of every other sample (the other channels', and this channel's shade) passes
/// this. Then nothing but the basis's shape links the codes that set Ld to the rest of the
/// curve: on the path-traced fence through a filmic curve the green lawn's sunlit codes (0.65)
/// sat above everything else (0.56) and Ld's green came out 16 % off while the fit said `ok`.
pub const EXTRAPOLATED: f64 = 0.5;

/// Per channel, where the sun's codes rest on the curve's extrapolation (`EXTRAPOLATED`): the
/// median code of its sunlit samples and the others' 95th percentile; None where they do not.
pub fn extrapolated_sun(samples: &[ResponseSample], fit: &ResponseFit) -> [Option<(f64, f64)>; 3] {
    let lit = |s: &ResponseSample| fit.ld[s.channel] * s.sun > fit.la[s.channel] * s.sky;
    std::array::from_fn(|c| {
        let usable =
            |s: &&ResponseSample| s.channel <= 2 && s.code.is_finite() && s.sky.is_finite() && s.sun.is_finite();
        let mut mine: Vec<f32> =
            samples.iter().filter(usable).filter(|s| s.channel == c && lit(s)).map(|s| s.code).collect();
        let mut other: Vec<f32> =
            samples.iter().filter(usable).filter(|s| !(s.channel == c && lit(s))).map(|s| s.code).collect();
        if mine.len() < MIN_SAMPLES || other.len() < MIN_SAMPLES {
            return None;
        }
        mine.sort_by(f32::total_cmp);
        other.sort_by(f32::total_cmp);
        let p95 = other[(other.len() - 1) * 95 / 100];
        let above = mine.iter().filter(|&&x| x > p95).count() as f64 / mine.len() as f64;
        (above > EXTRAPOLATED).then(|| (mine[mine.len() / 2] as f64, p95 as f64))
    })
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
        let Some(x) = solve_system(sys) else { continue };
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
pub(crate) fn solve_system(mut a: Vec<Vec<f64>>) -> Option<Vec<f64>> {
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

pub mod tone;

#[cfg(test)]
mod tests;
