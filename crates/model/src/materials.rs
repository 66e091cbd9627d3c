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
/// materials or spans two faces (its gain biased by where the grid puts the edge).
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
#[derive(Clone, Copy, Debug, Default)]
struct Sums {
    xx: f64,
    xz: f64,
    zz: f64,
    xy: f64,
    zy: f64,
    yy: f64,
    n: usize,
}

/// What the fit needs of one photo's samples: per channel, each material's sums (a few numbers
/// per material, not the photo's pixels: what a photo keeps for a fit shared with others).
#[derive(Clone, Debug, Default)]
pub struct GainSums {
    /// The labels seen, sorted.
    labels: Vec<u16>,
    /// `sums[channel][i]`: material `labels[i]`.
    sums: [Vec<Sums>; 3],
}

impl GainSums {
    /// The sums of `samples` (unlabelled and non-finite ones left out).
    pub fn of(samples: &[GainSample]) -> GainSums {
        let mut labels: Vec<u16> = samples.iter().map(|s| s.material).filter(|&m| m != NO_LABEL).collect();
        labels.sort_unstable();
        labels.dedup();
        let mut sums: [Vec<Sums>; 3] = std::array::from_fn(|_| vec![Sums::default(); labels.len()]);
        for s in samples.iter().filter(|s| s.channel < 3 && s.material != NO_LABEL) {
            if !(s.y.is_finite() && s.sky.is_finite() && s.sun.is_finite()) {
                continue;
            }
            let Ok(i) = labels.binary_search(&s.material) else { continue };
            let t = &mut sums[s.channel][i];
            t.xx += s.sky * s.sky;
            t.xz += s.sky * s.sun;
            t.zz += s.sun * s.sun;
            t.xy += s.sky * s.y;
            t.zy += s.sun * s.y;
            t.yy += s.y * s.y;
            t.n += 1;
        }
        GainSums { labels, sums }
    }

    /// Material `m`'s sums in `channel` (zero where not seen).
    fn get(&self, channel: usize, m: u16) -> Sums {
        self.labels.binary_search(&m).map_or(Sums::default(), |i| self.sums[channel][i])
    }
}

/// Fits the gains and the light (module docs).
pub fn fit_gains(samples: &[GainSample]) -> Result<GainFit, GainError> {
    fit_gains_of(&GainSums::of(samples))
}

/// `fit_gains` from the samples' sums (`GainSums::of`).
pub fn fit_gains_of(sums: &GainSums) -> Result<GainFit, GainError> {
    let shared = fit_gains_shared(std::slice::from_ref(sums))?;
    Ok(GainFit {
        gains: shared.gains,
        la: shared.la[0],
        ld: shared.ld[0],
        sweeps: shared.sweeps,
        prior: shared.prior,
        convention: shared.convention,
    })
}

/// The gains several photos of one twin share, each photo with its own light (per channel,
/// photo by photo).
#[derive(Clone, Debug, serde::Serialize)]
pub struct SharedGainFit {
    pub gains: Vec<MaterialGain>,
    pub la: Vec<[f64; 3]>,
    pub ld: Vec<[f64; 3]>,
    pub sweeps: [usize; 3],
    pub prior: f64,
    pub convention: &'static str,
}

impl SharedGainFit {
    /// The gains with photo `p`'s light: what one photo's fit would carry.
    pub fn for_photo(&self, p: usize) -> GainFit {
        GainFit {
            gains: self.gains.clone(),
            la: self.la[p],
            ld: self.ld[p],
            sweeps: self.sweeps,
            prior: self.prior,
            convention: self.convention,
        }
    }
}

/// The gains of the materials several photos of one twin show, fitted to all of them at once:
/// one gain per material and channel, one light per photo and channel (the photos may be of
/// other hours, other exposures). Each photo's samples weigh by its own residual variance
/// (`channel_fit`), the convention's pixel weights are summed over the photos, and a material
/// is fitted where the photos together support it. One photo gives `fit_gains`'s fit.
pub fn fit_gains_shared(photos: &[GainSums]) -> Result<SharedGainFit, GainError> {
    if photos.is_empty() {
        return Err(GainError::NoSamples(0));
    }
    let mut labels: Vec<u16> = photos.iter().flat_map(|p| p.labels.iter().copied()).collect();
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
    let (mut la, mut ld, mut sweeps) = (vec![[0.0; 3]; photos.len()], vec![[0.0; 3]; photos.len()], [0; 3]);
    for c in 0..3 {
        // sums[photo][material]
        let sums: Vec<Vec<Sums>> = photos.iter().map(|p| labels.iter().map(|&m| p.get(c, m)).collect()).collect();
        if sums.iter().any(|photo| photo.iter().all(|t| t.n == 0)) {
            return Err(GainError::NoSamples(c));
        }
        let count = |i: usize| sums.iter().map(|photo| photo[i].n).sum::<usize>();
        let mut free: Vec<bool> = (0..labels.len()).map(|i| count(i) >= MIN_PIXELS).collect();
        // Every material with enough samples, then again without those whose gain the photo
        // does not determine, until none is loose (each pass holds at least one more at 1).
        let mut result = channel_fit(&sums, &free).ok_or(GainError::Degenerate(c))?;
        loop {
            let loose: Vec<usize> = (0..labels.len()).filter(|&i| free[i] && result.stderr[i] > MAX_STDERR).collect();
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
        for (p, (a, b)) in result.light.iter().enumerate() {
            la[p][c] = *a;
            ld[p][c] = *b;
        }
        sweeps[c] = result.sweeps;
        for (i, g) in gains.iter_mut().enumerate() {
            g.gain[c] = result.k[i];
            g.stderr[c] = if free[i] { result.stderr[i] } else { 0.0 };
            g.pixels[c] = count(i);
            g.fitted[c] = free[i];
        }
    }
    Ok(SharedGainFit {
        gains,
        la,
        ld,
        sweeps,
        prior: PRIOR,
        convention: "the pixel-weighted mean gain of the fitted materials is 1 in each channel",
    })
}

struct ChannelResult {
    /// (La, Ld) per photo.
    light: Vec<(f64, f64)>,
    k: Vec<f64>,
    stderr: Vec<f64>,
    sweeps: usize,
}

/// The residual sum of squares of material `t` with gain `k` under light (a, b).
fn rss(t: &Sums, k: f64, a: f64, b: f64) -> f64 {
    t.yy - 2.0 * k * (a * t.xy + b * t.zy) + k * k * (a * a * t.xx + 2.0 * a * b * t.xz + b * b * t.zz)
}

/// Each photo's light on the gain-scaled columns (None: a photo's two columns do not vary).
fn lights(sums: &[Vec<Sums>], k: &[f64]) -> Option<Vec<(f64, f64)>> {
    sums.iter()
        .map(|photo| {
            let (mut sxx, mut sxz, mut szz, mut sxy, mut szy) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for (t, &ki) in photo.iter().zip(k) {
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
            Some(((szz * sxy - sxz * szy) / det, (sxx * szy - sxz * sxy) / det))
        })
        .collect()
}

/// The pooled residual variance (the prior's and the covariance's sigma^2) and each photo's
/// weight: the pooled variance over its own, so that a noisier or brighter photo counts as
/// its noise says (exactly 1 for one photo; capped where a photo fits exactly).
fn noise(sums: &[Vec<Sums>], k: &[f64], light: &[(f64, f64)], nfree: usize) -> (f64, Vec<f64>) {
    let n_all: usize = sums.iter().flatten().map(|t| t.n).sum();
    let r: Vec<f64> = sums
        .iter()
        .zip(light)
        .map(|(photo, &(a, b))| photo.iter().zip(k).map(|(t, &ki)| rss(t, ki, a, b)).sum())
        .collect();
    let dof = n_all as f64 - 2.0 * sums.len() as f64 - nfree as f64;
    let sigma2 = (r.iter().sum::<f64>() / dof.max(1.0)).max(0.0);
    if sums.len() == 1 {
        return (sigma2, vec![1.0]);
    }
    let weights = sums
        .iter()
        .zip(&r)
        .map(|(photo, &rp)| {
            let n: usize = photo.iter().map(|t| t.n).sum();
            // The photo's share of the gains' degrees of freedom goes with its samples.
            let dof = n as f64 - 2.0 - nfree as f64 * n as f64 / n_all.max(1) as f64;
            let own = (rp / dof.max(1.0)).max(0.0);
            if own > 0.0 {
                (sigma2 / own).min(MAX_WEIGHT)
            } else if sigma2 > 0.0 {
                MAX_WEIGHT
            } else {
                1.0
            }
        })
        .collect();
    (sigma2, weights)
}

/// The most a photo may weigh against the pooled noise (one that fits exactly).
const MAX_WEIGHT: f64 = 1e6;

/// One channel: the alternation with the convention, then the covariance. `sums[p][i]`:
/// photo p, material i.
fn channel_fit(sums: &[Vec<Sums>], free: &[bool]) -> Option<ChannelResult> {
    let m = free.len();
    let photos = sums.len();
    let mut k = vec![1.0f64; m];
    let n_of = |i: usize| sums.iter().map(|photo| photo[i].n).sum::<usize>() as f64;
    let weight_free: f64 = (0..m).filter(|&i| free[i]).map(n_of).sum();
    let nfree = free.iter().filter(|&&f| f).count();
    let mut light = vec![(0.0, 0.0); photos];
    let mut sweeps = 0;
    for sweep in 0..500 {
        sweeps = sweep + 1;
        light = lights(sums, &k)?;
        // The prior's weight from the residual at this sweep's gains.
        let (sigma2, w) = noise(sums, &k, &light, nfree);
        let lambda = sigma2 / (PRIOR * PRIOR);
        // The free gains in closed form under the convention sum_i n_i k_i = sum_i n_i (a
        // Lagrange multiplier mu): k_i = (uy_i + lambda - mu n_i) / (uu_i + lambda), uu and
        // uy summed over the photos at their weights.
        let parts: Vec<(usize, f64, f64)> = (0..m)
            .filter(|&i| free[i])
            .map(|i| {
                let (mut uu, mut uy) = (0.0, 0.0);
                for ((photo, &(a, b)), &wp) in sums.iter().zip(&light).zip(&w) {
                    let t = &photo[i];
                    uu += wp * (a * a * t.xx + 2.0 * a * b * t.xz + b * b * t.zz);
                    uy += wp * (a * t.xy + b * t.zy);
                }
                (i, uu + lambda, uy + lambda)
            })
            .collect();
        let nn: f64 = parts.iter().map(|&(i, den, _)| n_of(i).powi(2) / den).sum();
        let nb: f64 = parts.iter().map(|&(i, den, num)| n_of(i) * num / den).sum();
        let mu = if nn > 0.0 { (nb - weight_free) / nn } else { 0.0 };
        let mut change = 0.0f64;
        for &(i, den, num) in &parts {
            let new = (num - mu * n_of(i)) / den;
            change = change.max((new - k[i]).abs());
            k[i] = new;
        }
        if change < 1e-10 {
            break;
        }
    }
    let (sigma2, w) = noise(sums, &k, &light, nfree);
    let lambda = sigma2 / (PRIOR * PRIOR);
    // Covariance: the Gauss-Newton normal matrix of (La_p, Ld_p per photo, free gains) with
    // the prior and each photo's weight, the convention sum_i n_i dk_i = 0 as a constraint;
    // sigma^2 times the inverse's block.
    let idx: Vec<usize> = (0..m).filter(|&i| free[i]).collect();
    let q = 2 * photos + idx.len();
    let mut nm = vec![vec![0.0f64; q + 1]; q + 1];
    for (p, ((photo, &(a, b)), &wp)) in sums.iter().zip(&light).zip(&w).enumerate() {
        let (ra, rb) = (2 * p, 2 * p + 1);
        for (i, t) in photo.iter().enumerate() {
            let ki = k[i];
            nm[ra][ra] += wp * (ki * ki * t.xx);
            nm[ra][rb] += wp * (ki * ki * t.xz);
            nm[rb][rb] += wp * (ki * ki * t.zz);
            if let Some(j) = idx.iter().position(|&f| f == i) {
                let col = 2 * photos + j;
                // d r / d k_i = -(a x + b z); d r / d La = -k_i x; d r / d Ld = -k_i z.
                nm[ra][col] += wp * (ki * (a * t.xx + b * t.xz));
                nm[rb][col] += wp * (ki * (a * t.xz + b * t.zz));
                nm[col][col] += wp * (a * a * t.xx + 2.0 * a * b * t.xz + b * b * t.zz);
            }
        }
        nm[rb][ra] = nm[ra][rb];
    }
    for (j, &i) in idx.iter().enumerate() {
        let col = 2 * photos + j;
        nm[col][col] += lambda;
        nm[col][q] = n_of(i);
        nm[q][col] = n_of(i);
        for r in 0..2 * photos {
            nm[col][r] = nm[r][col];
        }
    }
    let mut stderr = vec![0.0f64; m];
    for (j, &i) in idx.iter().enumerate() {
        let mut sys: Vec<Vec<f64>> = nm.iter().map(|r| r.iter().copied().chain([0.0]).collect()).collect();
        sys[2 * photos + j][q + 1] = 1.0;
        let x = crate::response::solve_system(sys)?;
        stderr[i] = (sigma2 * x[2 * photos + j].max(0.0)).sqrt();
    }
    Some(ChannelResult { light, k, stderr, sweeps })
}

#[cfg(test)]
mod tests;
