//! Scoring a composite against the truth: RMSE and PSNR over the object, its shadow, both and
//! the whole image, and what `sunsky insert` writes to metrics.json.

use serde::Serialize;

/// Error of a composite against the truth over named pixel sets.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct Regions {
    pub object: Option<f64>,
    pub shadow: Option<f64>,
    pub object_and_shadow: Option<f64>,
    pub image: Option<f64>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Pixels {
    pub object: usize,
    pub shadow: usize,
}

/// The light in metrics.json: an estimate or the truth, in the solver's precision.
pub type Light = sunsky_model::Light<f64>;

/// What `sunsky insert` writes to metrics.json. PSNR is in dB over linear radiance with the
/// truth image's maximum as the peak; `null` where a region is empty (or an error is exactly 0).
#[derive(Clone, Debug, Serialize)]
pub struct Metrics {
    pub estimate: Light,
    pub truth: Light,
    pub thesis_estimate: Light,
    pub psnr_db: Regions,
    pub rmse: Regions,
    pub psnr_db_true_light: Regions,
    pub rmse_true_light: Regions,
    pub psnr_db_thesis_model: Regions,
    pub rmse_thesis_model: Regions,
    /// The thesis's model with the 1/pi restored (sky term still without the cosine).
    pub psnr_db_thesis_with_inv_pi: Regions,
    /// The thesis's model with the cosine-weighted sky term (1/pi still missing).
    pub psnr_db_thesis_with_cosine: Regions,
    /// Resolution of the cached hemisphere maps used for the object's c and the shadow ratio.
    pub insert_cache_res: u32,
    pub pixels: Pixels,
    pub peak: f64,
    pub digital_view: sunsky_io::capture::Fidelity,
    pub camera_view: sunsky_io::capture::Fidelity,
    /// Mean sky visibility c over the object's pixels (before shading).
    pub object_sky_visibility: Option<f64>,
    /// The model fitted per channel (both terms, or the smaller one the data supports) and why.
    pub fits: [sunsky_model::estimator::Fit; 3],
    pub fit_reason: Option<String>,
    /// The estimate's status (`ok`, `uncertain`, `degenerate`): `sunsky insert`'s exit code.
    pub status: String,
}

fn region_error(
    comp: &[[f32; 3]],
    truth: &[[f32; 3]],
    mask: impl Fn(usize) -> bool,
    peak: f64,
) -> (Option<f64>, Option<f64>) {
    let (mut se, mut n) = (0.0f64, 0usize);
    for i in 0..comp.len() {
        if mask(i) {
            for k in 0..3 {
                let d = comp[i][k] as f64 - truth[i][k] as f64;
                se += d * d;
            }
            n += 3;
        }
    }
    if n == 0 {
        return (None, None);
    }
    let rmse = (se / n as f64).sqrt();
    let psnr = (rmse > 0.0).then(|| 20.0 * (peak / rmse).log10());
    (Some(rmse), psnr)
}

/// The mean ratio composite / truth (summed over pixels and channels) over object, shadow,
/// both, and the whole image: whether a region comes out too dark or too bright, which PSNR
/// does not say (None where a region is empty or its truth is black).
pub fn mean_ratios(comp: &[[f32; 3]], truth: &[[f32; 3]], object: &[bool], shadow: &[bool]) -> Regions {
    let ratio = |mask: &dyn Fn(usize) -> bool| {
        let (mut c, mut t) = (0.0f64, 0.0f64);
        for i in (0..comp.len()).filter(|&i| mask(i)) {
            c += comp[i].iter().map(|&x| x as f64).sum::<f64>();
            t += truth[i].iter().map(|&x| x as f64).sum::<f64>();
        }
        (t > 0.0).then(|| c / t)
    };
    Regions {
        object: ratio(&|i| object[i]),
        shadow: ratio(&|i| shadow[i]),
        object_and_shadow: ratio(&|i| object[i] || shadow[i]),
        image: ratio(&|_| true),
    }
}

/// PSNR and RMSE over object, shadow, both, and the whole image.
pub fn score(comp: &[[f32; 3]], truth: &[[f32; 3]], object: &[bool], shadow: &[bool], peak: f64) -> (Regions, Regions) {
    let parts = [
        region_error(comp, truth, |i| object[i], peak),
        region_error(comp, truth, |i| shadow[i], peak),
        region_error(comp, truth, |i| object[i] || shadow[i], peak),
        region_error(comp, truth, |_| true, peak),
    ];
    let psnr = Regions { object: parts[0].1, shadow: parts[1].1, object_and_shadow: parts[2].1, image: parts[3].1 };
    let rmse = Regions { object: parts[0].0, shadow: parts[1].0, object_and_shadow: parts[2].0, image: parts[3].0 };
    (psnr, rmse)
}
