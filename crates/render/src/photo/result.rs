//! What a photo insertion produced and reports (metrics.json), and its files.

use super::sky_choice::SkyChoiceReport;
use crate::insert::{Light, Pixels, Regions};
use crate::renderer::InsertCapture;
use anyhow::Result;
use serde::Serialize;
use sunsky_model::estimator::Estimate;

/// What a photo insertion reports (metrics.json).
#[derive(Clone, Debug, Serialize)]
pub struct PhotoMetrics {
    pub mode: &'static str,
    pub photo: PhotoInfo,
    pub estimate: Light,
    pub estimate_stderr: Light,
    pub status: String,
    pub reason: Option<String>,
    pub fits: [sunsky_model::estimator::Fit; 3],
    pub digital_view: sunsky_io::capture::Fidelity,
    /// The estimate's digital view took footprint x footprint samples per photo pixel.
    pub footprint: u32,
    /// Bounces of light off the twin in the estimate and the composite (0: none).
    pub bounces: u32,
    /// Why, when `--bounces auto` chose.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bounces_reason: Option<String>,
    /// The sky's shape in the model (`--sky`: `crate::photo::sky_choice`), and why.
    pub sky: SkyChoiceReport,
    /// Pixels the object changes (shaded, or shadowed/occluded: E_after != E_before).
    pub changed_pixels: usize,
    /// Against the truth photo, when given.
    pub truth: Option<TruthScore>,
    /// Where the time went, phase by phase (`crate::timings`; `writes` as far as metrics.json).
    pub timings: crate::timings::Timings,
    /// What the twin-bake cache did (empty without one).
    pub cache: Vec<crate::bake::BakeEvent>,
    /// The curve an 8-bit photo was read through when not the sRGB one (`--response`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub response: Option<super::response::ResponseReport>,
    /// The materials' gains when fitted (`--material-gains`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub materials: Option<super::materials::MaterialsReport>,
    /// The pose search's correction of the camera (`--pose-search`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pose: Option<super::pose::PoseSearchResult>,
    /// What `--calibrate auto` compared and chose.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub calibration: Option<super::calibrate::CalibrationReport>,
}

#[derive(Clone, Debug, Serialize)]
pub struct PhotoInfo {
    pub width: u32,
    pub height: u32,
    pub kind: &'static str,
    pub exposure: f32,
    /// Pixels with twin geometry / of those, usable (not clipped, finite).
    pub foreground_pixels: usize,
    pub clipped_pixels: usize,
    /// The EXIF orientation applied when it was read (null: as stored).
    pub orientation: Option<&'static str>,
}

#[derive(Clone, Debug, Serialize)]
pub struct TruthScore {
    pub psnr_db: Regions,
    pub rmse: Regions,
    /// Composite over truth, summed over each region (`insert::score::mean_ratios`).
    pub mean_ratio: Regions,
    pub pixels: Pixels,
    /// The truth photo's peak radiance (PSNR's reference).
    pub peak: f64,
    /// In the photo's own tone (8-bit photo and truth): the composite through the forward
    /// curve against the truth's codes, peak 1.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub psnr_tone_db: Option<Regions>,
}

/// Everything a photo insertion produced.
pub struct PhotoInsertResult {
    pub width: u32,
    pub height: u32,
    pub photo: Vec<[f32; 3]>,
    pub composite: Vec<[f32; 3]>,
    pub truth: Option<Vec<[f32; 3]>>,
    /// An 8-bit photo's own codes in [0, 1], the composite in that tone (`response::tone`)
    /// and the truth's codes: what composite.png and compare.png show. None for linear photos.
    pub photo_tone: Option<Vec<[f32; 3]>>,
    pub composite_tone: Option<Vec<[f32; 3]>>,
    pub truth_tone: Option<Vec<[f32; 3]>>,
    pub after: InsertCapture,
    /// The object changes this pixel (it is composited, not copied).
    pub changed: Vec<bool>,
    pub estimate: Estimate,
    pub metrics: PhotoMetrics,
    /// The sun and the sky's shape the estimate and the composite took (a sun search's, a
    /// sky choice's), and what the sun search found, if one ran.
    pub sun_direction: glam::Vec3,
    pub sky: sunsky_model::sky::SkyModel,
    pub sun_search: Option<crate::sun_search::SunSearchResult>,
    /// What the pose search found, if one ran (the camera the composite took).
    pub pose: Option<super::pose::PoseSearchResult>,
    /// False when no light was determined: nothing was inserted and `composite` is the photo
    /// (status `degenerate`). Callers that promise a composite (the C ABI, eval) fail on it.
    pub inserted: bool,
}

/// The light of an estimate and its standard errors (0 and NaN where a term was not
/// estimated).
pub fn light_of(est: &Estimate) -> (Light, Light) {
    let ch = &est.channels;
    let la = std::array::from_fn(|k| ch[k].la.unwrap_or(0.0));
    let ld = std::array::from_fn(|k| ch[k].ld.unwrap_or(0.0));
    let sla = std::array::from_fn(|k| ch[k].la_stderr.unwrap_or(f64::NAN));
    let sld = std::array::from_fn(|k| ch[k].ld_stderr.unwrap_or(f64::NAN));
    (Light { la, ld }, Light { la: sla, ld: sld })
}

/// What `PhotoInsertResult::write` writes into its folder (checked against the inputs before any
/// work: `sunsky_io::output::check_outputs`).
pub const OUTPUT_FILES: [&str; 4] = ["composite.exr", "composite.png", "compare.png", "metrics.json"];

impl PhotoInsertResult {
    /// Writes composite.exr (linear RGB float32, the photo's units), composite.png, compare.png
    /// (photo | composite | truth, if given | error: against the truth, else what the insertion
    /// changed) and metrics.json; returns the files. An 8-bit photo's PNGs are in its own tone
    /// (the composite through the forward curve); a linear photo's at one exposure for all.
    pub fn write(&self, dir: &std::path::Path) -> Result<Vec<std::path::PathBuf>> {
        use crate::insert::output::{heat, save, to_srgb8, write_compare_and_metrics};
        let t0 = std::time::Instant::now();
        sunsky_io::output::create_dir_named(dir)?;
        let (w, h) = (self.width, self.height);
        let exposure = sunsky_model::colour::exposure_for(self.truth.as_ref().unwrap_or(&self.photo));
        let mut files = vec![];
        let p = dir.join("composite.exr");
        sunsky_io::capture::write_exr_rgb(&p, w, h, &self.composite)?;
        files.push(p);
        let code8 = |v: &[[f32; 3]]| -> Vec<[u8; 3]> {
            v.iter().map(|p| p.map(|c| (c.clamp(0.0, 1.0) * 255.0).round() as u8)).collect()
        };
        let shown = |linear: &[[f32; 3]], tone: Option<&Vec<[f32; 3]>>| match tone {
            Some(t) => code8(t),
            None => to_srgb8(linear, exposure),
        };
        let p = dir.join("composite.png");
        let composite = shown(&self.composite, self.composite_tone.as_ref());
        save(&p, w, h, &composite)?;
        files.push(p);
        let reference = self.truth.as_ref().unwrap_or(&self.photo);
        let peak = reference.iter().flatten().fold(0.0f32, |m, &x| if x.is_finite() { m.max(x) } else { m });
        let mut panels = vec![shown(&self.photo, self.photo_tone.as_ref()), composite];
        if let Some(t) = &self.truth {
            // A linear truth beside an 8-bit photo: the exposure's view of it (not the same tone).
            panels.push(shown(t, self.truth_tone.as_ref()));
        }
        panels.push(heat(&self.composite, reference, (peak * 0.02).max(1e-6)));
        let mut metrics = self.metrics.clone();
        metrics.timings.add("writes", crate::timings::ms_since(t0));
        files.extend(write_compare_and_metrics(dir, w, h, &panels, &metrics)?);
        Ok(files)
    }
}
