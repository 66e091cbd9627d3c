//! What an insertion writes: composite.png, truth.png, before.png, compare.png (truth |
//! composite | thesis model | error heat map, with one exposure) and metrics.json.

use super::InsertResult;
use anyhow::Result;
use std::path::{Path, PathBuf};
use sunsky_model::colour::srgb_encode;

pub(crate) fn to_srgb8(v: &[[f32; 3]], exposure: f32) -> Vec<[u8; 3]> {
    v.iter().map(|p| p.map(|x| srgb_encode(x * exposure))).collect()
}

pub(crate) fn save(path: &Path, w: u32, h: u32, px: &[[u8; 3]]) -> Result<()> {
    let bytes: Vec<u8> = px.iter().flatten().copied().collect();
    sunsky_io::output::write_png(path, w, h, &bytes)
}

/// A black-blue-yellow-red heat map of the largest per-channel |composite - truth|, scaled to `max_err`.
pub(crate) fn heat(comp: &[[f32; 3]], truth: &[[f32; 3]], max_err: f32) -> Vec<[u8; 3]> {
    comp.iter()
        .zip(truth)
        .map(|(c, t)| {
            let e = (0..3).map(|k| (c[k] - t[k]).abs()).fold(0.0f32, f32::max) / max_err;
            let e = e.clamp(0.0, 1.0);
            // black -> blue -> yellow -> red
            let (r, g, b) = if e < 0.33 {
                (0.0, 0.0, e / 0.33)
            } else if e < 0.66 {
                let t = (e - 0.33) / 0.33;
                (t, t, 1.0 - t)
            } else {
                (1.0, 1.0 - (e - 0.66) / 0.34, 0.0)
            };
            [r, g, b].map(|x| (x * 255.0).round() as u8)
        })
        .collect()
}

/// What `InsertResult::write` writes into its folder (checked against the inputs before any work).
pub const OUTPUT_FILES: [&str; 5] = ["composite.png", "truth.png", "before.png", "compare.png", "metrics.json"];

impl InsertResult {
    /// Writes composite.png, truth.png, compare.png (truth | composite | thesis model | error
    /// heat map, with the same exposure), before.png, metrics.json; returns the files.
    pub fn write(&self, dir: &Path) -> Result<Vec<PathBuf>> {
        sunsky_io::output::create_dir_named(dir)?;
        let (w, h) = (self.width, self.height);
        // The same exposure for every panel, from the truth, so brightness differences are real.
        let exposure = sunsky_model::colour::exposure_for(&self.truth);
        let mut files = vec![];
        for (name, img) in
            [("composite.png", &self.composite), ("truth.png", &self.truth), ("before.png", &self.before)]
        {
            let p = dir.join(name);
            save(&p, w, h, &to_srgb8(img, exposure))?;
            files.push(p);
        }
        // compare.png: 4 panels side by side.
        let max_err = (self.metrics.peak as f32 * 0.02).max(1e-6); // full red = 2 % of the peak
        let panels = [
            to_srgb8(&self.truth, exposure),
            to_srgb8(&self.composite, exposure),
            to_srgb8(&self.composite_thesis, exposure),
            heat(&self.composite, &self.truth, max_err),
        ];
        files.extend(write_compare_and_metrics(dir, w, h, &panels, &self.metrics)?);
        Ok(files)
    }
}

/// compare.png (`panels` side by side) and metrics.json (`metrics`) in `dir`.
pub(crate) fn write_compare_and_metrics(
    dir: &Path,
    w: u32,
    h: u32,
    panels: &[Vec<[u8; 3]>],
    metrics: &impl serde::Serialize,
) -> Result<[PathBuf; 2]> {
    let sheet = side_by_side(w, h, panels);
    let compare = dir.join("compare.png");
    sunsky_io::output::write_png(&compare, sheet.width(), h, sheet.as_raw())?;
    let json = dir.join("metrics.json");
    sunsky_io::output::write_file_named(&json, serde_json::to_string_pretty(metrics)? + "\n")?;
    Ok([compare, json])
}

/// Panels of `w` x `h` pixels side by side, 4 grey pixels apart.
pub(crate) fn side_by_side(w: u32, h: u32, panels: &[Vec<[u8; 3]>]) -> image::RgbImage {
    let gap = 4;
    let k = panels.len() as u32;
    let sw = k * w + (k - 1) * gap;
    let mut sheet = image::RgbImage::from_pixel(sw, h, image::Rgb([32, 32, 32]));
    for (k, panel) in panels.iter().enumerate() {
        let ox = k as u32 * (w + gap);
        for y in 0..h {
            for x in 0..w {
                sheet.put_pixel(ox + x, y, image::Rgb(panel[(y * w + x) as usize]));
            }
        }
    }
    sheet
}
