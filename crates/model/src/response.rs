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
//! `SINGLE` = 10 functions (12 for a curve shared by several photos) every support (1023; 4095) is tried, the equality-constrained minimum solved on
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
/// shoulder, three toes (the square root's at the bright end), then two powers between the
/// others that only curves shared by several photos use (`SINGLE`).
pub const BASIS: [BasisFn; 12] = [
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
    // Shared curves only (`SINGLE`): powers between the others.
    BasisFn::Power(1.5),
    BasisFn::Power(2.5),
];
const K: usize = BASIS.len();

/// The functions one photo's curve is fitted on: `BASIS`'s first 10. A single photo's light
/// trades against the curve's freedom: with `Power(1.5)` and `Power(2.5)` too, path-traced
/// photos through gamma 2.6 came out up to 2.8 points further off (bricks 2.7 -> 5.6 %,
/// 160x120). Photos at other exposures pin the curve's shape and need them
/// (`fit_response_shared`): with the 10 alone, pairs a stop or two apart through gamma 2.6
/// put the darker photo up to 4.4 % off (1.3 % alone) on wall_holes, 0.55 % with all 12
/// (docs/response.md has the 24 pairs).
pub const SINGLE: usize = 10;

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
    /// `response` holds). The basis must be this one, or its first `SINGLE` functions (a file
    /// written before shared curves), the coefficients finite and >= 0 with `g(1) = 1` (within
    /// 1e-3): anything else is another curve than the file meant.
    pub fn from_coefs(basis: &[String], coefs: &[f64]) -> Result<Self, String> {
        let names = Self::basis_names();
        if !(basis == names.as_slice() || basis == &names[..SINGLE]) {
            return Err(format!("its basis {basis:?} is not sunsky's ({names:?})"));
        }
        if coefs.len() != basis.len() {
            return Err(format!("it has {} coefficients; the basis has {}", coefs.len(), basis.len()));
        }
        if let Some((k, a)) = coefs.iter().enumerate().find(|(_, a)| !(a.is_finite() && **a >= 0.0)) {
            return Err(format!(
                "coefficient {k} ({}) is {a}: each must be finite and >= 0 (an increasing curve)",
                names[k]
            ));
        }
        let g = InverseResponse { coefs: std::array::from_fn(|k| coefs.get(k).copied().unwrap_or(0.0)) };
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

/// Per block of the light (photo p's channel c is block 3 p + c): one photo has 3 blocks,
/// photos sharing one curve (`fit_response_shared`) 3 a photo.
type TileSums = Vec<ChannelSums>;

/// A sample with its basis values, ready to be summed with any weight.
#[derive(Clone, Copy)]
struct Prepared {
    m: [f64; K],
    /// The code the basis was evaluated at (the rounding draws move it: `rounding`).
    code: f32,
    x: [f64; 2],
    /// The light's block: 3 photo + channel.
    block: usize,
    /// (photo, tile): tiles of different photos are different tiles.
    tile: (usize, u32),
}

fn prepare(samples: impl IntoIterator<Item = ResponseSample>, photo: usize) -> Vec<Prepared> {
    samples
        .into_iter()
        .filter(|s| s.channel <= 2 && s.code.is_finite() && s.sky.is_finite() && s.sun.is_finite())
        .map(|s| Prepared {
            m: BASIS.map(|b| b.eval(s.code as f64)),
            code: s.code,
            x: [s.sky, s.sun],
            block: 3 * photo + s.channel,
            tile: (photo, s.tile),
        })
        .collect()
}

/// The samples' weighted sums per tile (in tile order: the draws below are reproducible),
/// over `blocks` blocks of the light.
fn tile_sums(samples: &[Prepared], w: &[f64], blocks: usize) -> Vec<TileSums> {
    let mut tiles: std::collections::BTreeMap<(usize, u32), TileSums> = Default::default();
    for (s, &w) in samples.iter().zip(w) {
        tiles.entry(s.tile).or_insert_with(|| vec![ChannelSums::default(); blocks])[s.block].push(&s.m, s.x, w);
    }
    tiles.into_values().collect()
}

fn total(tiles: &[TileSums], blocks: usize) -> TileSums {
    let mut sums: TileSums = vec![ChannelSums::default(); blocks];
    for t in tiles {
        (0..blocks).for_each(|c| sums[c].add(&t[c]));
    }
    sums
}

/// The curve and the light of every block (`solve_sums`).
struct BlockFit {
    response: InverseResponse,
    la: Vec<f64>,
    ld: Vec<f64>,
    /// Per block.
    rss: Vec<f64>,
    samples: Vec<usize>,
}

impl BlockFit {
    /// Photo `p`'s share: its light, its samples, its residual.
    fn photo(&self, p: usize) -> ResponseFit {
        let mut rss = 0.0;
        (0..3).for_each(|c| rss += self.rss[3 * p + c]);
        ResponseFit {
            response: self.response.clone(),
            la: std::array::from_fn(|c| self.la[3 * p + c]),
            ld: std::array::from_fn(|c| self.ld[3 * p + c]),
            rss: rss.max(0.0),
            samples: std::array::from_fn(|c| self.samples[3 * p + c]),
        }
    }
}

/// Iterations of the robust fit: Huber's first (the scale re-estimated each), then Tukey's
/// biweight at the last scale, as the light's robust fit does (`estimator::robust`).
const HUBER_STEPS: usize = 4;
const TUKEY_STEPS: usize = 6;

/// The fit, robust: pixels the model does not explain (a mixed pixel, a highlight, light the
/// twin misses) are down-weighted, so that the curve is not bent to explain them. The scale is
/// 1.4826 median |residual|; Huber k = 1.345, Tukey c = 4.685. Returns the fit and the weights.
fn robust_fit(samples: &[Prepared], blocks: usize, m: usize) -> Result<(BlockFit, Vec<f64>), ResponseError> {
    let mut w = vec![1.0f64; samples.len()];
    let mut fit = solve_sums(&total(&tile_sums(samples, &w, blocks), blocks), m)?;
    // The weights `fit` was solved with (a failed solve's are not kept).
    let mut fit_w = w.clone();
    let mut scale = vec![0.0f64; blocks / 3];
    for it in 0..HUBER_STEPS + TUKEY_STEPS {
        let r: Vec<f64> = samples
            .iter()
            .map(|s| {
                let g: f64 = s.m.iter().zip(&fit.response.coefs).map(|(m, a)| m * a).sum();
                g - fit.la[s.block] * s.x[0] - fit.ld[s.block] * s.x[1]
            })
            .collect();
        let tukey = it >= HUBER_STEPS;
        if !tukey {
            // Each photo at its own scale: photos of other exposures have other residuals.
            for (p, sc) in scale.iter_mut().enumerate() {
                let mut a: Vec<f64> =
                    samples.iter().zip(&r).filter(|(s, _)| s.block / 3 == p).map(|(_, v)| v.abs()).collect();
                let k = a.len() / 2;
                *sc = if a.is_empty() { 0.0 } else { 1.4826 * *a.select_nth_unstable_by(k, |x, y| x.total_cmp(y)).1 };
            }
        }
        #[allow(clippy::neg_cmp_op_on_partial_ord)]
        if !scale.iter().all(|&sc| sc > 0.0) {
            break;
        }
        for ((wi, ri), s) in w.iter_mut().zip(&r).zip(samples) {
            let sc = scale[s.block / 3];
            let u = ri.abs() / sc;
            // Photos weighed by their noise, at the first photo's (1 for the first: one
            // photo's fit is unchanged).
            let noise = (scale[0] / sc).powi(2);
            *wi = noise
                * if tukey {
                    (1.0 - (u / 4.685).powi(2)).max(0.0).powi(2)
                } else if u <= 1.345 {
                    1.0
                } else {
                    1.345 / u
                };
        }
        match solve_sums(&total(&tile_sums(samples, &w, blocks), blocks), m) {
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
    robust_fit(&prepare(samples, 0), 3, SINGLE).map(|(f, _)| f.photo(0))
}

/// One curve for several photos of one camera (`--photo A --photo B --share-response`), each
/// photo with its own light: the same least-squares problem with a light block per photo and
/// channel, all eliminated, and one curve over every photo's codes (its scale: the mean of g
/// over all the samples is 1). Photos at other hours or exposures put other parts of the
/// scene at a code, so each pins the curve where the others only extrapolate it; they pin its
/// shape too, so the curve is fitted on all of `BASIS` (`SINGLE` says why one photo's is not). Each photo's
/// residuals are scored at its own robust scale and weighed by it. Returns one fit per photo
/// (the same curve; `rss` its own residual through it).
pub fn fit_response_shared(photos: &[&[ResponseSample]]) -> Result<Vec<ResponseFit>, ResponseError> {
    let samples: Vec<Prepared> = photos.iter().enumerate().flat_map(|(p, s)| prepare(s.iter().copied(), p)).collect();
    let (fit, _) = robust_fit(&samples, 3 * photos.len(), K)?;
    Ok((0..photos.len()).map(|p| fit.photo(p)).collect())
}

/// `fit_response`, and how far the light moves over `draws` bootstrap draws of the photo's
/// tiles (each draw as many tiles as the photo has, with replacement, the robust fit's weights
/// kept; a draw the curve cannot be fitted to is skipped). The spread is the fit's uncertainty
/// that the curve adds to the light's: a photo whose codes leave the curve loose moves the
/// light far. (How far it moves over draws of 8-bit codes' rounding is `rounding_spread`'s,
/// made once for the curve kept.)
pub fn fit_response_spread(
    samples: impl IntoIterator<Item = ResponseSample>,
    draws: usize,
) -> Result<(ResponseFit, ResponseSpread), ResponseError> {
    let samples = prepare(samples, 0);
    let (fit, w) = robust_fit(&samples, 3, SINGLE)?;
    let fit = fit.photo(0);
    let tiles = tile_sums(&samples, &w, 3);
    let mut rng = 0x5eed_u64;
    let mut next = |n: usize| {
        rng = rng.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((rng >> 33) as usize) % n
    };
    let mut spread = spread::TermSpread::new(fit.la, fit.ld);
    for _ in 0..draws {
        let mut d: TileSums = vec![ChannelSums::default(); 3];
        for _ in 0..tiles.len() {
            let t = &tiles[next(tiles.len())];
            (0..3).for_each(|c| d[c].add(&t[c]));
        }
        if let Ok(f) = solve_sums(&d, SINGLE) {
            let f = f.photo(0);
            spread.add(f.la, f.ld);
        }
    }
    let (la, ld) = spread.sd();
    let spread = ResponseSpread { la, ld, draws: spread.draws, tiles: tiles.len(), rounding: None };
    Ok((fit, spread))
}

/// The fit from the sums (module docs).
/// On `BASIS`'s first `m` functions (`SINGLE` for one photo, `K` for shared ones).
fn solve_sums(sums: &[ChannelSums], m: usize) -> Result<BlockFit, ResponseError> {
    for (block, c) in sums.iter().enumerate() {
        if c.n < MIN_SAMPLES {
            return Err(ResponseError::TooFew { channel: block % 3, got: c.n });
        }
    }
    // Q = sum_c MtM - MtX (XtX)^-1 XtM: the residual's quadratic in a, the light eliminated
    // (c over the blocks: each photo's channels).
    let mut q = [[0.0f64; K]; K];
    let mut inv_xx = vec![[[0.0f64; 2]; 2]; sums.len()];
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
    let lambda = RIDGE * (0..m).map(|i| q[i][i]).sum::<f64>() / m as f64;
    let mut h = q;
    (0..K).for_each(|i| h[i][i] += lambda);
    let mut f = [0.0f64; K];
    f[0] = lambda / n[0];
    let a = best_support(&h, &f, &n, m).ok_or(ResponseError::Degenerate)?;
    let top: f64 = BASIS.iter().zip(&a).map(|(m, a)| a * m.eval(1.0)).sum();
    if !(top > 0.0 && top.is_finite()) {
        return Err(ResponseError::Degenerate);
    }
    let a = a.map(|v| v / top);
    let response = InverseResponse { coefs: a };
    // The light per channel for that curve, and the residual.
    let (mut la, mut ld, mut rss) = (vec![0.0; sums.len()], vec![0.0; sums.len()], vec![0.0; sums.len()]);
    for (c, s) in sums.iter().enumerate() {
        let xtg: [f64; 2] = std::array::from_fn(|u| (0..K).map(|k| s.mx[k][u] * a[k]).sum());
        la[c] = inv_xx[c][0][0] * xtg[0] + inv_xx[c][0][1] * xtg[1];
        ld[c] = inv_xx[c][1][0] * xtg[0] + inv_xx[c][1][1] * xtg[1];
        let gg: f64 = (0..K).flat_map(|i| (0..K).map(move |j| (i, j))).map(|(i, j)| a[i] * s.mm[i][j] * a[j]).sum();
        rss[c] = gg - (la[c] * xtg[0] + ld[c] * xtg[1]);
    }
    if la.iter().chain(&ld).any(|v| !v.is_finite()) {
        return Err(ResponseError::Degenerate);
    }
    Ok(BlockFit { response, la, ld, rss, samples: sums.iter().map(|s| s.n).collect() })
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

/// The median |g(I) - (La sky + Ld sun)| of `samples` through `fit`'s curve and light: a
/// robust size of its residual, in the curve's units (g(1) = 1), comparable between curves.
pub fn median_residual(fit: &ResponseFit, samples: &[ResponseSample]) -> f64 {
    let mut r: Vec<f64> = samples
        .iter()
        .filter(|s| s.channel <= 2 && s.code.is_finite() && s.sky.is_finite() && s.sun.is_finite())
        .map(|s| (fit.response.eval(s.code as f64) - fit.la[s.channel] * s.sky - fit.ld[s.channel] * s.sun).abs())
        .collect();
    if r.is_empty() {
        return f64::NAN;
    }
    let k = r.len() / 2;
    *r.select_nth_unstable_by(k, |a, b| a.total_cmp(b)).1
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

/// `argmin a.H.a - 2 f.a` over `a >= 0`, `n.a = 1`, `a_k = 0` from `m` on: every support tried
/// (module docs).
fn best_support(h: &[[f64; K]; K], f: &[f64; K], n: &[f64; K], m: usize) -> Option<[f64; K]> {
    let mut best: Option<([f64; K], f64)> = None;
    for mask in 1u32..(1 << m) {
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

mod rounding;
mod spread;
pub use rounding::{rounding_spread, ROUNDING_DRAWS};
pub use spread::{ResponseSpread, RoundingSpread};
pub mod tone;

#[cfg(test)]
mod tests;
