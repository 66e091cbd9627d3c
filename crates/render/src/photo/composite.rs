//! A photo through its twin: the estimate, the object composited per sample of each pixel's
//! footprint and box-averaged, and the score against a truth photo.

use super::fit::BounceFit;
use super::result::{light_of, PhotoInfo, PhotoInsertResult, PhotoMetrics, TruthScore};
use super::twin::PhotoTwin;
use crate::insert::{composite, score, Pixels};
use crate::timings::timed;
use anyhow::{bail, Result};
use sunsky_io::capture::Fidelity;
use sunsky_io::photo::Photo;
use sunsky_model::estimator::{EstimateInput, EstimateOptions, Fit};
use sunsky_model::model::TermImage;
use sunsky_model::Light;

impl PhotoTwin {
    /// The composite per sample of the after view (each sample takes its photo pixel's
    /// radiance), box-averaged per photo pixel; a pixel none of whose samples changed is the
    /// photo's, bit for bit (an average of equal numbers need not be).
    fn composite_samples(
        &self,
        photo: &[[f32; 3]],
        terms: Option<(&TermImage, &TermImage)>,
        light: &Light,
    ) -> Vec<[f32; 3]> {
        let k = self.footprint as usize;
        let (w, h) = (self.settings.config.width as usize, self.settings.config.height as usize);
        if k == 1 {
            return composite(photo, &self.after_samples, terms, light, self.sun_direction);
        }
        let big: Vec<[f32; 3]> = (0..w * h * k * k).map(|j| photo[(j / (w * k) / k) * w + (j % (w * k)) / k]).collect();
        let comp = composite(&big, &self.after_samples, terms, light, self.sun_direction);
        let inv = 1.0 / (k * k) as f32;
        (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                let mut acc = [0.0f32; 3];
                let mut same = true;
                for dy in 0..k {
                    for dx in 0..k {
                        let c = comp[(y * k + dy) * w * k + x * k + dx];
                        same &= (0..3).all(|c_| c[c_].to_bits() == photo[i][c_].to_bits());
                        (0..3).for_each(|c_| acc[c_] += c[c_]);
                    }
                }
                if same {
                    photo[i]
                } else {
                    acc.map(|v| v * inv)
                }
            })
            .collect()
    }

    /// The truth photo, when given, must be the photo's size.
    pub(super) fn check_truth(photo: &Photo, truth: Option<&Photo>) -> Result<()> {
        match truth {
            Some(t) if (t.width, t.height) != (photo.width, photo.height) => bail!(
                "--truth is {}x{}, the photo {}x{}: they must be the same size",
                t.width,
                t.height,
                photo.width,
                photo.height
            ),
            _ => Ok(()),
        }
    }

    /// Estimates from `photo`, composites the object into it and scores against `truth`.
    pub fn insert(&self, photo: &Photo, truth: Option<&Photo>) -> Result<PhotoInsertResult> {
        self.insert_with(photo, truth, &|_| {}, None)
    }

    /// `insert`, with the estimate `fit` when given (made already: the materials' gains'
    /// `estimate_gained`, from `materials::calibrate`), and `widen` applied to it before
    /// anything uses it (what a calibration adds to its standard errors and status).
    pub fn insert_with(
        &self,
        photo: &Photo,
        truth: Option<&Photo>,
        widen: &dyn Fn(&mut sunsky_model::estimator::Estimate),
        fit: Option<BounceFit>,
    ) -> Result<PhotoInsertResult> {
        let s = &self.settings;
        Self::check_truth(photo, truth)?;
        let clock = s.config.timings.as_ref();
        let fit = match fit {
            Some(f) => f,
            None => self.estimate_gained(photo, &s.estimate, None)?,
        };
        let BounceFit { estimate: mut est, bounces, choice } = fit;
        widen(&mut est);
        self.sky.flag(&mut est);
        if photo.codes.is_some() {
            let radiance = photo.estimate_radiance();
            let input = EstimateInput { radiance: &radiance, ..self.before.estimate_input() };
            let opts = EstimateOptions { clip_level: photo.clip_level, ..s.estimate.clone() };
            let doubt = super::response::srgb_doubt(photo, &input, &self.bounce.estimate_orders, bounces, &opts);
            super::response::flag(&mut est, doubt);
        }
        let bounce_reason = choice.filter(|c| c.mode == "auto").map(|c| c.reason);
        // Nothing identifiable (an all-NaN, all-clipped or all-black photo): the estimate is
        // `degenerate` and said so, the output is written as with any status (exit code 4),
        // and the composite is the photo itself: an object lit by a made-up light would be a
        // wrong answer printed as right.
        let undetermined = est.channels.iter().any(|c| c.fit == Fit::None);
        let (light, stderr) = light_of(&est);
        let after = &self.after;
        let obj_px = after.is_object.iter().filter(|&&b| b).count();
        // The composite's base is the photo as read (not the estimator's clipped copy).
        let b = &self.bounce;
        let terms = if bounces > 0 {
            Some((&b.before[bounces - 1], &b.after[bounces - 1]))
        } else {
            b.channel_sky.as_ref().map(|(bd, ad)| (bd, ad))
        };
        let comp = timed(clock, "composite", || {
            if undetermined {
                photo.radiance.clone()
            } else {
                self.composite_samples(&photo.radiance, terms, &light.to_f32())
            }
        });
        let n = comp.len();
        let changed: Vec<bool> = (0..n)
            .map(|i| {
                (after.is_object[i] && !undetermined)
                    || comp[i].iter().zip(&photo.radiance[i]).any(|(a, b)| a.to_bits() != b.to_bits())
            })
            .collect();
        let reason = match (&est.reason, undetermined) {
            (Some(r), true) => Some(format!("{r}; nothing inserted: the composite is the photo")),
            (None, true) => Some("nothing inserted: the composite is the photo".to_string()),
            (r, false) => r.clone(),
        };
        // In the photo's own tone (an 8-bit photo): unchanged pixels keep their codes.
        let comp_tone = super::response::tone(photo, &comp, &|i| !changed[i]);
        let foreground = after.normal.iter().filter(|nm| **nm != [0.0; 3]).count();
        let truth_score = match truth {
            None => None,
            Some(t) => {
                let peak =
                    t.radiance.iter().flatten().fold(0.0f32, |m, &x| if x.is_finite() { m.max(x) } else { m }) as f64;
                if !(peak > 0.0) {
                    bail!("--truth: its peak radiance is {peak}: nothing lit to score against");
                }
                // The object's shadow and occlusion: where the truth differs from the photo by
                // more than 0.1 % of the peak (as in `run`).
                let shadow: Vec<bool> = (0..n)
                    .map(|i| {
                        !after.is_object[i]
                            && (0..3).any(|k| (t.radiance[i][k] - photo.radiance[i][k]).abs() > 1e-3 * peak as f32)
                    })
                    .collect();
                let (psnr, rmse) = timed(clock, "score", || score(&comp, &t.radiance, &after.is_object, &shadow, peak));
                let psnr_tone_db = match (&comp_tone, &t.codes) {
                    (Some(c), Some(tc)) => Some(score(c, tc, &after.is_object, &shadow, 1.0).0),
                    _ => None,
                };
                Some(TruthScore {
                    psnr_db: psnr,
                    rmse,
                    mean_ratio: crate::insert::mean_ratios(&comp, &t.radiance, &after.is_object, &shadow),
                    pixels: Pixels { object: obj_px, shadow: shadow.iter().filter(|&&b| b).count() },
                    peak,
                    psnr_tone_db,
                })
            }
        };
        let metrics = PhotoMetrics {
            mode: "photo",
            photo: PhotoInfo {
                width: photo.width,
                height: photo.height,
                kind: photo.kind,
                exposure: photo.exposure,
                orientation: photo.orientation,
                foreground_pixels: foreground,
                clipped_pixels: photo.clipped.iter().filter(|&&c| c).count(),
            },
            estimate: light,
            estimate_stderr: stderr,
            status: if undetermined { "degenerate".to_string() } else { est.status().to_string() },
            reason,
            fits: std::array::from_fn(|k| est.channels[k].fit),
            digital_view: Fidelity { lights: s.lights, shadow_res: s.config.shadow_res },
            footprint: self.footprint,
            bounces: bounces as u32,
            bounces_reason: bounce_reason,
            sky: self.sky.clone(),
            changed_pixels: changed.iter().filter(|&&c| c).count(),
            truth: truth_score,
            timings: clock.map(|c| c.timings()).unwrap_or_default(),
            cache: s.config.bakes.as_ref().map(|b| b.events()).unwrap_or_default(),
            response: None,
            materials: None,
            pose: self.pose.clone(),
            calibration: None,
        };
        Ok(PhotoInsertResult {
            width: photo.width,
            height: photo.height,
            photo: photo.radiance.clone(),
            composite: comp,
            truth: truth.map(|t| t.radiance.clone()),
            photo_tone: photo.codes.clone(),
            composite_tone: comp_tone,
            truth_tone: truth.and_then(|t| t.codes.clone()),
            after: after.clone(),
            changed,
            estimate: est,
            metrics,
            sun_direction: self.sun_direction,
            sky: self.sky_model,
            sun_search: self.sun_search.clone(),
            pose: self.pose.clone(),
            inserted: !undetermined,
        })
    }
}
