//! The materials' colours, recovered from the photo with the light (issue 34). A twin's
//! material colours are somewhat off: photogrammetry's albedo, or a colour picked by hand. Each
//! material m gets a gain per channel, `k_m * rho`, fitted with the light.
//!
//! Per channel the model is `y_p = k_m(p) (La sky_p + Ld sun_p)` (`sky` and `sun` the model's
//! columns, rho/pi included; y the photo's radiance). Each material's sky and sun parts share
//! one La and one Ld: the fit is rank-1-constrained. It alternates: the light by least squares
//! on the gain-scaled columns, then each gain in closed form. The gains are regularised toward
//! 1 with a prior of width `PRIOR` (a gain of 1 +- 0.1 is a colour off by about 10 %): the
//! term `(sigma / PRIOR)^2 (k - 1)^2` per material, sigma the residual's standard deviation.
//!
//! One common gain is not identifiable: scaling every gain by t and the light by 1/t fits the
//! same. It is fixed by a convention: **the pixel-weighted mean gain of the fitted materials is
//! 1 in each channel**, a constraint on each sweep's gains (a Lagrange multiplier: materials
//! held at 1 keep it). The light then carries the common scale.
//!
//! Only what the photo supports is fitted. A material with fewer than `MIN_PIXELS` samples in a
//! channel keeps gain 1, and so does one whose gain's standard error passes `MAX_STDERR`
//! (the fit is made again without it, until none does). A material alone keeps 1 too: the
//! convention fixes its gain. The standard errors are the constrained Gauss-Newton covariance
//! (the convention as a constraint) times sigma^2.
//!
//! Labels: the digital view's albedo target carries each pixel's material in its alpha
//! (`label_alpha`): 1 + m / 4096 for scene material m below `LABELS` (the rest share the last
//! label), 2 for the inserted object, 0 for the background. `label_of` reads it back.

// The normal matrix is indexed as the formulas write it.
#![allow(clippy::needless_range_loop)]

/// Materials with their own label; materials from `LABELS - 1` on share the last one.
pub const LABELS: usize = 2048;
/// No material: background, the inserted object, or a photo pixel whose footprint mixes
/// materials.
pub const NO_LABEL: u16 = u16::MAX;

/// The prior's width: a gain's standard deviation before the photo is seen.
pub const PRIOR: f64 = 0.1;
/// A channel of a material needs this many samples for its gain to be fitted.
pub const MIN_PIXELS: usize = 64;
/// A gain whose standard error passes this is left at 1 (the photo does not support it).
pub const MAX_STDERR: f64 = 0.03;

/// The albedo target's alpha for scene material `m` (the shader writes it).
pub fn label_alpha(m: usize) -> f32 {
    1.0 + m.min(LABELS - 1) as f32 / 4096.0
}

/// The material label an albedo alpha carries (`NO_LABEL` for the background and the object).
pub fn label_of(alpha: f32) -> u16 {
    if (1.0..1.5).contains(&alpha) {
        ((alpha - 1.0) * 4096.0).round() as u16
    } else {
        NO_LABEL
    }
}

/// One pixel-channel of the fit.
#[derive(Clone, Copy, Debug)]
pub struct GainSample {
    pub material: u16,
    pub channel: usize,
    /// The photo's radiance (through its response).
    pub y: f64,
    pub sky: f64,
    pub sun: f64,
}

/// One material's gains.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct MaterialGain {
    pub material: u16,
    pub gain: [f64; 3],
    /// Standard errors (0 where the gain was held at 1).
    pub stderr: [f64; 3],
    /// Samples per channel.
    pub pixels: [usize; 3],
    /// Per channel: fitted, or held at 1 (too few samples, or a standard error past `MAX_STDERR`).
    pub fitted: [bool; 3],
}

/// The gains and the light they were fitted with (per channel).
#[derive(Clone, Debug, serde::Serialize)]
pub struct GainFit {
    pub gains: Vec<MaterialGain>,
    pub la: [f64; 3],
    pub ld: [f64; 3],
    /// Sweeps of the alternation, per channel.
    pub sweeps: [usize; 3],
    pub prior: f64,
    pub convention: &'static str,
}

impl GainFit {
    /// Material `m`'s gains (1 for a material the fit has not seen).
    pub fn gain(&self, m: u16) -> [f64; 3] {
        self.gains.iter().find(|g| g.material == m).map_or([1.0; 3], |g| g.gain)
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum GainError {
    #[error("channel {0}: no samples with a material label to fit the materials' gains to")]
    NoSamples(usize),
    #[error("channel {0}: the light cannot be fitted with the materials' gains (its two columns do not vary)")]
    Degenerate(usize),
}

/// One material's sums in one channel: what its share of the fit needs.
#[derive(Clone, Copy, Default)]
struct Sums {
    xx: f64,
    xz: f64,
    zz: f64,
    xy: f64,
    zy: f64,
    yy: f64,
    n: usize,
}

/// Fits the gains and the light (module docs).
pub fn fit_gains(samples: &[GainSample]) -> Result<GainFit, GainError> {
    let mut labels: Vec<u16> = samples.iter().map(|s| s.material).filter(|&m| m != NO_LABEL).collect();
    labels.sort_unstable();
    labels.dedup();
    let mut gains: Vec<MaterialGain> = labels
        .iter()
        .map(|&material| MaterialGain {
            material,
            gain: [1.0; 3],
            stderr: [0.0; 3],
            pixels: [0; 3],
            fitted: [false; 3],
        })
        .collect();
    let (mut la, mut ld, mut sweeps) = ([0.0; 3], [0.0; 3], [0; 3]);
    for c in 0..3 {
        let mut sums = vec![Sums::default(); labels.len()];
        for s in samples.iter().filter(|s| s.channel == c && s.material != NO_LABEL) {
            if !(s.y.is_finite() && s.sky.is_finite() && s.sun.is_finite()) {
                continue;
            }
            let Ok(i) = labels.binary_search(&s.material) else { continue };
            let t = &mut sums[i];
            t.xx += s.sky * s.sky;
            t.xz += s.sky * s.sun;
            t.zz += s.sun * s.sun;
            t.xy += s.sky * s.y;
            t.zy += s.sun * s.y;
            t.yy += s.y * s.y;
            t.n += 1;
        }
        if sums.iter().all(|t| t.n == 0) {
            return Err(GainError::NoSamples(c));
        }
        let mut free: Vec<bool> = sums.iter().map(|t| t.n >= MIN_PIXELS).collect();
        // Every material with enough samples, then again without those whose gain the photo
        // does not determine, until none is loose (each pass holds at least one more at 1).
        let mut result = channel_fit(&sums, &free).ok_or(GainError::Degenerate(c))?;
        loop {
            let loose: Vec<usize> = (0..sums.len()).filter(|&i| free[i] && result.stderr[i] > MAX_STDERR).collect();
            if loose.is_empty() {
                break;
            }
            loose.iter().for_each(|&i| free[i] = false);
            result = channel_fit(&sums, &free).ok_or(GainError::Degenerate(c))?;
        }
        // A single free material's gain is the convention's 1, not something the photo says.
        if free.iter().filter(|&&f| f).count() == 1 {
            free.iter_mut().for_each(|f| *f = false);
            result.k.iter_mut().for_each(|k| *k = 1.0);
        }
        la[c] = result.la;
        ld[c] = result.ld;
        sweeps[c] = result.sweeps;
        for (i, g) in gains.iter_mut().enumerate() {
            g.gain[c] = result.k[i];
            g.stderr[c] = if free[i] { result.stderr[i] } else { 0.0 };
            g.pixels[c] = sums[i].n;
            g.fitted[c] = free[i];
        }
    }
    Ok(GainFit {
        gains,
        la,
        ld,
        sweeps,
        prior: PRIOR,
        convention: "the pixel-weighted mean gain of the fitted materials is 1 in each channel",
    })
}

struct ChannelResult {
    la: f64,
    ld: f64,
    k: Vec<f64>,
    stderr: Vec<f64>,
    sweeps: usize,
}

/// The residual sum of squares of material `t` with gain `k` under light (a, b).
fn rss(t: &Sums, k: f64, a: f64, b: f64) -> f64 {
    t.yy - 2.0 * k * (a * t.xy + b * t.zy) + k * k * (a * a * t.xx + 2.0 * a * b * t.xz + b * b * t.zz)
}

/// One channel: the alternation with the convention, then the covariance.
fn channel_fit(sums: &[Sums], free: &[bool]) -> Option<ChannelResult> {
    let m = sums.len();
    let mut k = vec![1.0f64; m];
    let (mut a, mut b) = (0.0f64, 0.0f64);
    let n_all: usize = sums.iter().map(|t| t.n).sum();
    let weight_free: f64 = (0..m).filter(|&i| free[i]).map(|i| sums[i].n as f64).sum();
    let nfree = free.iter().filter(|&&f| f).count();
    let mut sweeps = 0;
    for sweep in 0..500 {
        sweeps = sweep + 1;
        // The light on the gain-scaled columns.
        let (mut sxx, mut sxz, mut szz, mut sxy, mut szy) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (t, &ki) in sums.iter().zip(&k) {
            sxx += ki * ki * t.xx;
            sxz += ki * ki * t.xz;
            szz += ki * ki * t.zz;
            sxy += ki * t.xy;
            szy += ki * t.zy;
        }
        let det = sxx * szz - sxz * sxz;
        // `!(x > y)`: a NaN fails too.
        #[allow(clippy::neg_cmp_op_on_partial_ord)]
        if !(det > 1e-12 * (sxx * szz).max(f64::MIN_POSITIVE)) {
            return None;
        }
        a = (szz * sxy - sxz * szy) / det;
        b = (sxx * szy - sxz * sxy) / det;
        // The prior's weight from the residual at this sweep's gains.
        let r: f64 = sums.iter().zip(&k).map(|(t, &ki)| rss(t, ki, a, b)).sum();
        let sigma2 = (r / (n_all as f64 - 2.0 - nfree as f64).max(1.0)).max(0.0);
        let lambda = sigma2 / (PRIOR * PRIOR);
        // The free gains in closed form under the convention sum_i n_i k_i = sum_i n_i (a
        // Lagrange multiplier mu): k_i = (uy_i + lambda - mu n_i) / (uu_i + lambda).
        let parts: Vec<(usize, f64, f64)> = (0..m)
            .filter(|&i| free[i])
            .map(|i| {
                let t = &sums[i];
                (i, a * a * t.xx + 2.0 * a * b * t.xz + b * b * t.zz + lambda, a * t.xy + b * t.zy + lambda)
            })
            .collect();
        let nn: f64 = parts.iter().map(|&(i, den, _)| (sums[i].n as f64).powi(2) / den).sum();
        let nb: f64 = parts.iter().map(|&(i, den, num)| sums[i].n as f64 * num / den).sum();
        let mu = if nn > 0.0 { (nb - weight_free) / nn } else { 0.0 };
        let mut change = 0.0f64;
        for &(i, den, num) in &parts {
            let new = (num - mu * sums[i].n as f64) / den;
            change = change.max((new - k[i]).abs());
            k[i] = new;
        }
        if change < 1e-10 {
            break;
        }
    }
    let r: f64 = sums.iter().zip(&k).map(|(t, &ki)| rss(t, ki, a, b)).sum();
    let sigma2 = (r / (n_all as f64 - 2.0 - nfree as f64).max(1.0)).max(0.0);
    let lambda = sigma2 / (PRIOR * PRIOR);
    // Covariance: the Gauss-Newton normal matrix of (La, Ld, free gains) with the prior, the
    // convention sum_i n_i dk_i = 0 as a constraint; sigma^2 times the inverse's block.
    let idx: Vec<usize> = (0..m).filter(|&i| free[i]).collect();
    let p = 2 + idx.len();
    let mut nm = vec![vec![0.0f64; p + 1]; p + 1];
    for (i, t) in sums.iter().enumerate() {
        let ki = k[i];
        nm[0][0] += ki * ki * t.xx;
        nm[0][1] += ki * ki * t.xz;
        nm[1][1] += ki * ki * t.zz;
        if let Some(j) = idx.iter().position(|&f| f == i) {
            let col = 2 + j;
            // d r / d k_i = -(a x + b z); d r / d La = -k_i x; d r / d Ld = -k_i z.
            nm[0][col] = ki * (a * t.xx + b * t.xz);
            nm[1][col] = ki * (a * t.xz + b * t.zz);
            nm[col][col] = a * a * t.xx + 2.0 * a * b * t.xz + b * b * t.zz + lambda;
            nm[col][p] = t.n as f64;
            nm[p][col] = t.n as f64;
        }
    }
    nm[1][0] = nm[0][1];
    for j in 2..p {
        nm[j][0] = nm[0][j];
        nm[j][1] = nm[1][j];
    }
    let mut stderr = vec![0.0f64; m];
    if !idx.is_empty() {
        for (j, &i) in idx.iter().enumerate() {
            let mut sys: Vec<Vec<f64>> = nm.iter().map(|r| r.iter().copied().chain([0.0]).collect()).collect();
            sys[2 + j][p + 1] = 1.0;
            let x = crate::response::solve_system(sys)?;
            stderr[i] = (sigma2 * x[2 + j].max(0.0)).sqrt();
        }
    }
    Some(ChannelResult { la: a, ld: b, k, stderr, sweeps })
}

#[cfg(test)]
mod tests;
