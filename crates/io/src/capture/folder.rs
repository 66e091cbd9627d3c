//! A capture folder on disk: the EXR textures, then `capture.json`, then PNG previews for people.
//!
//! Atomic output (docs/capture-format.md): the old `capture.json` is removed first, each file is
//! written to a temporary sibling and renamed into place, and `capture.json` comes last with the
//! size and CRC-32 of every texture. A write that stops part-way leaves a folder without
//! `capture.json`, which no reader takes for a capture; a texture from elsewhere fails its check.

use super::{
    ferr, read_listed_rgb, read_listed_single, read_meta, write_exr_rgb, write_exr_y, Capture, CaptureError, FileCheck,
};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use sunsky_model::colour::{exposure_for, srgb_encode};
use sunsky_model::model::TermImage;

/// Every file a capture folder may hold (`Capture::write_folder`'s outputs).
pub const FOLDER_FILES: [&str; 16] = [
    "radiance.exr",
    "albedo.exr",
    "normal.exr",
    "shadow.exr",
    "ambient.exr",
    "depth.exr",
    BOUNCE_SKY,
    BOUNCE_SUN,
    "capture.json",
    "preview/radiance.png",
    "preview/albedo.png",
    "preview/normal.png",
    "preview/shadow.png",
    "preview/ambient.png",
    "preview/depth.png",
    "preview/sheet.png",
];

/// Writes `rgb` as an 8-bit PNG: sRGB-encoded when `srgb`, else value x 255 (normals, masks).
pub fn save_png(path: &Path, w: u32, h: u32, rgb: &[[f32; 3]], srgb: bool) -> Result<(), CaptureError> {
    let bytes: Vec<u8> = rgb
        .iter()
        .flat_map(|p| p.map(|x| if srgb { srgb_encode(x) } else { (x.clamp(0.0, 1.0) * 255.0).round() as u8 }))
        .collect();
    let png = crate::output::png_bytes(w, h, &bytes, image::ExtendedColorType::Rgb8).map_err(|e| ferr(path, e))?;
    crate::output::write_file(path, png).map_err(|e| ferr(path, e))
}

impl Capture {
    /// Writes the capture folder and PNG previews; returns the files written.
    pub fn write_folder(&self, dir: &Path) -> Result<Vec<PathBuf>, CaptureError> {
        crate::output::create_dir(dir).map_err(|e| ferr(dir, format!("{e:#}")))?;
        let (w, h) = (self.width, self.height);
        let bad = self.radiance.iter().flatten().chain(self.albedo.iter().flatten()).position(|x| !x.is_finite());
        if let Some(i) = bad {
            return Err(ferr(
                dir,
                format!("pixel {} has a non-finite radiance or albedo; refusing to write the capture", i / 3),
            ));
        }
        let jp = dir.join("capture.json");
        // First: from here until the new capture.json is written, the folder is no capture.
        match std::fs::remove_file(&jp) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(ferr(&jp, e)),
            _ => {}
        }
        // A bounce-light pair left by an earlier capture would be read with this one (and fail
        // its file check): without bounce light of its own, the capture removes it.
        if self.terms.is_none() {
            for name in [BOUNCE_SKY, BOUNCE_SUN] {
                match std::fs::remove_file(dir.join(name)) {
                    Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(ferr(&dir.join(name), e)),
                    _ => {}
                }
            }
        }
        let mut out = Vec::new();
        let mut files = BTreeMap::new();
        let mut file = |name: &str| {
            let p = dir.join(name);
            out.push(p.clone());
            p
        };
        let mut listed = |name: &str, bytes: Vec<u8>| {
            files.insert(name.to_string(), FileCheck::of(&bytes));
        };
        listed("radiance.exr", write_exr_rgb(&file("radiance.exr"), w, h, &self.radiance)?);
        listed("albedo.exr", write_exr_rgb(&file("albedo.exr"), w, h, &self.albedo)?);
        listed("normal.exr", write_exr_rgb(&file("normal.exr"), w, h, &self.normal)?);
        listed("shadow.exr", write_exr_y(&file("shadow.exr"), w, h, &self.sun_shadow)?);
        listed("ambient.exr", write_exr_y(&file("ambient.exr"), w, h, &self.sky_visibility)?);
        listed("depth.exr", write_exr_y(&file("depth.exr"), w, h, &self.depth)?);
        if let Some(b) = &self.terms {
            listed(BOUNCE_SKY, write_exr_rgb(&file(BOUNCE_SKY), w, h, &b.sky)?);
            listed(BOUNCE_SUN, write_exr_rgb(&file(BOUNCE_SUN), w, h, &b.sun)?);
        }
        let meta = super::CaptureMeta { files: Some(files), ..self.meta.clone() };
        let json = serde_json::to_string_pretty(&meta).expect("meta serialises");
        crate::output::write_file(&file("capture.json"), json + "\n").map_err(|e| ferr(&jp, e))?;

        // Previews: sRGB-encoded, auto-exposed PNGs for people, in preview/ so that no reader
        // mistakes them for the PNG textures another writer may put in a capture folder.
        let pdir = dir.join("preview");
        crate::output::create_dir(&pdir).map_err(|e| ferr(&pdir, format!("{e:#}")))?;
        let k = exposure_for(&self.radiance);
        let rad: Vec<[f32; 3]> = self.radiance.iter().map(|p| p.map(|x| x * k)).collect();
        save_png(&file("preview/radiance.png"), w, h, &rad, true)?;
        save_png(&file("preview/albedo.png"), w, h, &self.albedo, true)?;
        let nrm: Vec<[f32; 3]> = self
            .normal
            .iter()
            .map(|n| if n.iter().all(|&x| x == 0.0) { [0.0; 3] } else { n.map(|x| x * 0.5 + 0.5) })
            .collect();
        save_png(&file("preview/normal.png"), w, h, &nrm, false)?;
        let grey = |v: &[f32]| v.iter().map(|&x| [x; 3]).collect::<Vec<_>>();
        save_png(&file("preview/shadow.png"), w, h, &grey(&self.sun_shadow), false)?;
        save_png(&file("preview/ambient.png"), w, h, &grey(&self.sky_visibility), false)?;
        let finite: Vec<f32> = self.depth.iter().copied().filter(|d| d.is_finite()).collect();
        let (lo, hi) = finite.iter().fold((f32::MAX, f32::MIN), |(a, b), &d| (a.min(d), b.max(d)));
        let depth: Vec<f32> = self
            .depth
            .iter()
            .map(|&d| if d.is_finite() { 1.0 - (d - lo) / (hi - lo).max(1e-6) * 0.8 } else { 0.0 })
            .collect();
        save_png(&file("preview/depth.png"), w, h, &grey(&depth), false)?;

        // One contact sheet for a quick look: radiance, albedo, normal / sun shadow, sky visibility, depth.
        let srgb = |v: &[[f32; 3]]| v.iter().map(|p| p.map(srgb_encode)).collect::<Vec<[u8; 3]>>();
        let lin = |v: &[[f32; 3]]| {
            v.iter().map(|p| p.map(|x| (x.clamp(0.0, 1.0) * 255.0).round() as u8)).collect::<Vec<[u8; 3]>>()
        };
        let tiles = [
            srgb(&rad),
            srgb(&self.albedo),
            lin(&nrm),
            lin(&grey(&self.sun_shadow)),
            lin(&grey(&self.sky_visibility)),
            lin(&grey(&depth)),
        ];
        let gap = 4u32;
        let (sw, sh) = (3 * w + 2 * gap, 2 * h + gap);
        let mut sheet = image::RgbImage::from_pixel(sw, sh, image::Rgb([32, 32, 32]));
        for (k, tile) in tiles.iter().enumerate() {
            let (ox, oy) = ((k as u32 % 3) * (w + gap), (k as u32 / 3) * (h + gap));
            for y in 0..h {
                for x in 0..w {
                    sheet.put_pixel(ox + x, oy + y, image::Rgb(tile[(y * w + x) as usize]));
                }
            }
        }
        let sp = file("preview/sheet.png");
        let png = crate::output::png_bytes(sw, sh, sheet.as_raw(), image::ExtendedColorType::Rgb8)
            .map_err(|e| ferr(&sp, e))?;
        crate::output::write_file(&sp, png).map_err(|e| ferr(&sp, e))?;
        Ok(out)
    }

    /// Reads a `sunsky-capture/1` folder written by sunsky or by anything following the format.
    pub fn read_folder(dir: &Path) -> Result<Capture, CaptureError> {
        let meta = read_meta(dir)?;
        let (w, h) = (meta.width, meta.height);
        let check = |p: &Path, fw: u32, fh: u32| {
            if (fw, fh) != (w, h) {
                Err(ferr(p, format!("is {fw}x{fh}, capture.json says {w}x{h}")))
            } else {
                Ok(())
            }
        };
        let rgb = |name: &str| -> Result<Vec<[f32; 3]>, CaptureError> {
            let p = dir.join(name);
            let (fw, fh, v) = read_listed_rgb(&meta, &p)?;
            check(&p, fw, fh)?;
            Ok(v)
        };
        let single = |name: &str| -> Result<Vec<f32>, CaptureError> {
            let p = dir.join(name);
            let (fw, fh, v) = read_listed_single(&meta, &p)?;
            check(&p, fw, fh)?;
            Ok(v)
        };
        // s is a fraction and c at most SKY_VISIBILITY_MAX: a value beyond (and a float
        // writer's rounding) is not a visibility. Non-finite ones are the estimator's to count.
        let fraction = |name: &str, what: &str, hi: f32| -> Result<Vec<f32>, CaptureError> {
            let v = single(name)?;
            let out = |x: &f32| x.is_finite() && !(-FRACTION_SLACK..=hi + FRACTION_SLACK).contains(x);
            if let Some(i) = v.iter().position(out) {
                return Err(ferr(
                    &dir.join(name),
                    format!(
                        "{} pixels lie outside [0, {hi}] (the first at ({}, {}): {}): {what}",
                        v.iter().filter(|x| out(x)).count(),
                        i as u32 % w,
                        i as u32 / w,
                        v[i]
                    ),
                ));
            }
            Ok(v)
        };
        let normal = rgb("normal.exr")?;
        let depth =
            if dir.join("depth.exr").exists() || meta.files.as_ref().is_some_and(|f| f.contains_key("depth.exr")) {
                // Listed: it must be there (a missing one is not made up).
                single("depth.exr")?
            } else {
                normal.iter().map(|n| if n.iter().any(|&x| x != 0.0) { 1.0 } else { f32::INFINITY }).collect()
            };
        Ok(Capture {
            width: w,
            height: h,
            radiance: rgb("radiance.exr")?,
            albedo: rgb("albedo.exr")?,
            normal,
            sun_shadow: fraction("shadow.exr", "the sun shadow s is a visibility fraction", 1.0)?,
            sky_visibility: fraction(
                "ambient.exr",
                "the sky visibility c is at most 1, or 2 from N < 32 hemisphere lights on a tilted surface",
                SKY_VISIBILITY_MAX,
            )?,
            depth,
            terms: read_terms(dir, &meta)?,
            material: vec![],
            meta,
        })
    }
}

/// How far past its range a sun shadow or sky visibility may lie: another writer's float
/// rounding (`../shared/tools/check-capture` allows the same).
pub const FRACTION_SLACK: f32 = 1e-3;

/// Largest sky visibility a capture may hold: c = (2/N) sum_i V_i max(0, n.d_i) is 1 for an
/// open upward surface, but a tilted one facing a light of a small N gets more (1.014 at the
/// thesis's N = 9, 2 at N = 1; within 1e-3 of 1 from N = 32 on).
pub const SKY_VISIBILITY_MAX: f32 = 2.0;

/// The optional bounce-light textures of a capture folder.
pub const BOUNCE_SKY: &str = "bounce_sky.exr";
pub const BOUNCE_SUN: &str = "bounce_sun.exr";

/// A capture folder's bounce light (docs/capture-format.md), read when present: both files or
/// neither (one alone is an error naming the other), each the capture's size, RGB, finite and
/// >= 0 (irradiance per unit light).
pub fn read_terms(dir: &Path, meta: &super::CaptureMeta) -> Result<Option<TermImage>, CaptureError> {
    let listed = |name: &str| meta.files.as_ref().is_some_and(|f| f.contains_key(name));
    // Bounce light is irradiance per unit light, any size: an 8-bit PNG cannot hold it, and one
    // put there is not read silently as if absent.
    for name in [BOUNCE_SKY, BOUNCE_SUN] {
        let png = dir.join(name.replace(".exr", ".png"));
        if png.exists() {
            return Err(ferr(&png, format!("bounce light must be OpenEXR (linear float): write {name}, not a PNG")));
        }
    }
    for name in [BOUNCE_SKY, BOUNCE_SUN] {
        if listed(name) && !dir.join(name).exists() {
            return Err(ferr(&dir.join(name), "missing: capture.json lists it"));
        }
    }
    let present = |name: &str| dir.join(name).exists() || listed(name);
    match (present(BOUNCE_SKY), present(BOUNCE_SUN)) {
        (false, false) => return Ok(None),
        (true, false) => {
            return Err(ferr(
                &dir.join(BOUNCE_SUN),
                format!("missing: {BOUNCE_SKY} is there, and the bounce light needs both"),
            ))
        }
        (false, true) => {
            return Err(ferr(
                &dir.join(BOUNCE_SKY),
                format!("missing: {BOUNCE_SUN} is there, and the bounce light needs both"),
            ))
        }
        (true, true) => {}
    }
    let read = |name: &str| -> Result<Vec<[f32; 3]>, CaptureError> {
        let p = dir.join(name);
        let (fw, fh, v) = read_listed_rgb(meta, &p)?;
        if (fw, fh) != (meta.width, meta.height) {
            return Err(ferr(&p, format!("is {fw}x{fh}, capture.json says {}x{}", meta.width, meta.height)));
        }
        if let Some(i) = v.iter().position(|c| c.iter().any(|x| !x.is_finite() || *x < 0.0)) {
            return Err(ferr(
                &p,
                format!(
                    "pixel ({}, {}) holds {:?}: bounce light must be finite and >= 0",
                    i as u32 % fw,
                    i as u32 / fw,
                    v[i]
                ),
            ));
        }
        Ok(v)
    };
    Ok(Some(TermImage { sky: read(BOUNCE_SKY)?, sun: read(BOUNCE_SUN)? }))
}
