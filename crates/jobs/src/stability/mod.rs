//! `sunsky stability`: where the estimate breaks. A rendered capture (digital view at N lights,
//! camera view at the reference fidelity) is degraded the way real captures are, magnitude by
//! magnitude; each degraded capture is estimated with the plain and the robust solver, and the
//! relative error of La and Ld, the reported standard errors and the status are recorded.
//!
//! The breakdown point of a solver is the first magnitude whose worst La/Ld error exceeds 10 %.
//! Calibration: over every point, how often the truth lies within 2 reported standard errors,
//! and how often a status of "ok" came with an error above 10 %.
//!
//! Most degradations act on the capture's textures (CPU, `degrade`); four need a new render
//! (`render::RenderSetup::render_degraded`): grazing sun, the digital view's shadow-map resolution and bias,
//! and a camera view rendered from a rotated pose. `render` also runs the temporal study (the
//! real-time loop over the day cycle and the sun-colour steps); `report` writes charts and the
//! markdown report of `sunsky stability`.

pub mod render;
pub mod report;

use anyhow::{bail, Result};
use glam::Vec3;
use serde::Serialize;
use sunsky_io::capture::Capture;
use sunsky_model::estimator::{estimate, EstimateOptions, Method};
use sunsky_model::model;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum Degradation {
    /// Additive Gaussian noise, sigma = magnitude x mean radiance.
    GaussianNoise,
    /// Signal-dependent (shot) noise, variance = magnitude x mean radiance x radiance.
    PoissonNoise,
    /// LDR camera: exposure (x mean-to-0.5) of `magnitude`, clipping at 1, 8-bit sRGB.
    Ldr,
    /// White-balance error: channel gains (1 + m, 1, 1 - m).
    WhiteBalance,
    /// Sun direction given to the estimator off by `magnitude` degrees.
    SunDirection,
    /// The same wrong sun as the start of the sun search (`--sun-search refine`): the digital
    /// view rendered at the sun it finds.
    SunDirectionSearched,
    /// Camera view shifted by `magnitude` pixels against the digital view.
    Misregistration,
    /// Albedo of the digital twin scaled by (1 + magnitude).
    AlbedoScale,
    /// Shading baked into the albedo texture (photogrammetry): rho x (1 - m + m (c + s n.l) / 2).
    BakedShading,
    /// Objects in the camera view that the digital view lacks: a bright block over `magnitude` of the image.
    MissingObjects,
    /// Overcast: the sun's visibility scaled by (1 - magnitude) in the camera and the digital view.
    Overcast,
    /// Grazing sun: both views rendered with the sun `magnitude` degrees above the horizon.
    GrazingSun,
    /// The digital view's shadow maps rendered at `magnitude` texels a side (camera view at the reference).
    ShadowResolution,
    /// The digital view's shadow normal offset and depth bias times `magnitude` (light leaks at contacts).
    ShadowBias,
    /// Camera pose misregistration: the camera view rendered with the camera turned `magnitude` degrees.
    PoseRotation,
}

impl Degradation {
    pub const ALL: [Degradation; 15] = [
        Degradation::GaussianNoise,
        Degradation::PoissonNoise,
        Degradation::Ldr,
        Degradation::WhiteBalance,
        Degradation::SunDirection,
        Degradation::SunDirectionSearched,
        Degradation::Misregistration,
        Degradation::AlbedoScale,
        Degradation::BakedShading,
        Degradation::MissingObjects,
        Degradation::Overcast,
        Degradation::GrazingSun,
        Degradation::ShadowResolution,
        Degradation::ShadowBias,
        Degradation::PoseRotation,
    ];

    /// Whether the degradation needs a new render (`render::RenderSetup::render_degraded`) rather than `degrade`.
    pub fn needs_render(self) -> bool {
        matches!(
            self,
            Degradation::GrazingSun
                | Degradation::SunDirectionSearched
                | Degradation::ShadowResolution
                | Degradation::ShadowBias
                | Degradation::PoseRotation
        )
    }

    /// Global gains the capture cannot reveal: the model fits a wrongly scaled twin or camera
    /// exactly (zero extra residual), so no estimator can flag them; they need calibration.
    pub fn unobservable(self) -> bool {
        matches!(self, Degradation::WhiteBalance | Degradation::AlbedoScale)
    }

    pub fn magnitudes(self) -> Vec<f64> {
        match self {
            Degradation::GaussianNoise | Degradation::PoissonNoise => vec![0.0, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0],
            Degradation::Ldr => vec![0.5, 1.0, 2.0, 4.0, 8.0, 16.0],
            Degradation::WhiteBalance => vec![0.0, 0.02, 0.05, 0.1, 0.2, 0.3],
            Degradation::SunDirection => vec![0.0, 1.0, 2.0, 5.0, 10.0, 20.0],
            // A search each (hundreds of sun maps): the range, up to 15 degrees off.
            Degradation::SunDirectionSearched => vec![0.0, 5.0, 10.0, 15.0],
            Degradation::Misregistration => vec![0.0, 1.0, 2.0, 4.0, 8.0],
            Degradation::AlbedoScale => vec![0.0, 0.02, 0.05, 0.1, 0.2, 0.5],
            Degradation::BakedShading => vec![0.0, 0.1, 0.2, 0.4, 0.6, 0.8],
            Degradation::MissingObjects => vec![0.0, 0.01, 0.02, 0.05, 0.1, 0.2, 0.3],
            Degradation::Overcast => vec![0.0, 0.5, 0.8, 0.9, 0.95, 0.99],
            // Mild to severe: the sweeps run in this order and the breakdown is the first failure.
            Degradation::GrazingSun => vec![10.0, 8.0, 6.0, 4.0, 2.0, 1.0, 0.0],
            Degradation::ShadowResolution => vec![2048.0, 1024.0, 512.0, 256.0, 128.0, 64.0, 32.0],
            Degradation::ShadowBias => vec![1.0, 2.0, 4.0, 8.0, 16.0, 32.0],
            Degradation::PoseRotation => vec![0.0, 0.1, 0.25, 0.5, 1.0, 2.0],
        }
    }

    pub fn unit(self) -> &'static str {
        match self {
            Degradation::GaussianNoise | Degradation::PoissonNoise => "x mean radiance",
            Degradation::Ldr => "exposure (x mean to 0.5)",
            Degradation::WhiteBalance => "gain error",
            Degradation::SunDirection | Degradation::SunDirectionSearched => "degrees",
            Degradation::Misregistration => "pixels",
            Degradation::AlbedoScale => "relative",
            Degradation::BakedShading => "fraction of shading baked in",
            Degradation::MissingObjects => "fraction of the image",
            Degradation::Overcast => "fraction of sun hidden",
            Degradation::GrazingSun => "sun elevation, degrees",
            Degradation::ShadowResolution => "texels a side",
            Degradation::ShadowBias => "x the documented bias",
            Degradation::PoseRotation => "degrees",
        }
    }

    pub fn name(self) -> String {
        serde_json::to_value(self).ok().and_then(|v| v.as_str().map(String::from)).unwrap_or_default()
    }
}

/// Repeatable pseudo-random numbers (LCG + Box-Muller): sweeps are deterministic.
struct Rng(u64);
impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn gaussian(&mut self) -> f32 {
        let (a, b) = (self.uniform(), self.uniform());
        ((-2.0 * a.ln()).sqrt() * (2.0 * std::f64::consts::PI * b).cos()) as f32
    }
}

/// The degraded capture and the clipping level the estimator should use. `ld` (the true sun
/// light) is what overcast takes out of the camera view; no degradation changes the truth.
pub fn degrade(c: &Capture, d: Degradation, m: f64, ld: [f32; 3]) -> (Capture, Option<f32>) {
    let mut c = c.clone();
    let mut rng = Rng(0x5eed ^ (m.to_bits()));
    let n = c.radiance.len();
    let mean = (c.radiance.iter().flatten().map(|&x| x as f64).sum::<f64>() / (3 * n.max(1)) as f64) as f32;
    let m32 = m as f32;
    let mut clip = None;
    let l = Vec3::from(c.meta.sun_direction).normalize_or_zero();
    match d {
        Degradation::GaussianNoise => c.radiance.iter_mut().flatten().for_each(|x| *x += m32 * mean * rng.gaussian()),
        Degradation::PoissonNoise => {
            c.radiance.iter_mut().flatten().for_each(|x| *x += (m32 * mean * x.max(0.0)).sqrt() * rng.gaussian())
        }
        Degradation::Ldr => {
            let e = m32 * 0.5 / mean.max(1e-12);
            let srgb = |v: f32| sunsky_model::colour::srgb_decode(sunsky_model::colour::srgb_encode(v) as f32 / 255.0);
            c.radiance.iter_mut().flatten().for_each(|x| *x = srgb(*x * e) / e);
            clip = Some(0.999 / e);
        }
        Degradation::WhiteBalance => c.radiance.iter_mut().for_each(|p| {
            p[0] *= 1.0 + m32;
            p[2] *= 1.0 - m32;
        }),
        Degradation::SunDirection => {
            let axis = l.cross(Vec3::Y).normalize_or(Vec3::X);
            let r = glam::Quat::from_axis_angle(axis, (m as f32).to_radians());
            c.meta.sun_direction = (r * l).into();
        }
        Degradation::Misregistration => {
            let (w, h, k) = (c.width as usize, c.height as usize, m as usize);
            let src = c.radiance.clone();
            for y in 0..h {
                for x in 0..w {
                    c.radiance[y * w + x] = src[y * w + (x + k).min(w - 1)];
                }
            }
        }
        Degradation::AlbedoScale => c.albedo.iter_mut().flatten().for_each(|a| *a = (*a * (1.0 + m32)).min(1.0)),
        Degradation::BakedShading => {
            for i in 0..n {
                let sun = model::sun_term(c.sun_shadow[i], model::cos_incidence_unit(c.normal[i], l.into()), true);
                let shading = 0.5 * (c.sky_visibility[i] + sun);
                let f = 1.0 - m32 + m32 * shading;
                c.albedo[i] = c.albedo[i].map(|a| a * f);
            }
        }
        Degradation::MissingObjects => {
            // A bright block (a person in a white shirt, a parked van) in the middle of the view.
            let (w, h) = (c.width as usize, c.height as usize);
            let side = ((m * (w * h) as f64).sqrt()) as usize;
            let (x0, y0) = ((w.saturating_sub(side)) / 2, (h.saturating_sub(side)) / 2);
            let bright = [3.0 * mean, 3.0 * mean, 2.5 * mean];
            for y in y0..(y0 + side).min(h) {
                for x in x0..(x0 + side).min(w) {
                    c.radiance[y * w + x] = bright;
                }
            }
        }
        Degradation::Overcast => {
            // Clouds hide the sun: its term leaves the camera view, and a twin that knows the
            // cloud cover scales s alike. Ld (irradiance at normal incidence when visible) is
            // unchanged; only its visibility drops, until nothing is sunlit.
            let k = 1.0 - m32;
            for i in 0..n {
                let sun = model::sun_term(c.sun_shadow[i], model::cos_incidence_unit(c.normal[i], l.into()), true);
                let hidden = model::radiance_direct(
                    c.albedo[i],
                    &sunsky_model::Light::new([0.0; 3], ld.map(|x| m32 * x)),
                    0.0,
                    sun,
                );
                for ch in 0..3 {
                    c.radiance[i][ch] -= hidden[ch];
                }
                c.sun_shadow[i] *= k;
            }
        }
        // Rendered by `render::RenderSetup::render_degraded`: nothing to do to a capture.
        Degradation::GrazingSun
        | Degradation::SunDirectionSearched
        | Degradation::ShadowResolution
        | Degradation::ShadowBias
        | Degradation::PoseRotation => {}
    }
    (c, clip)
}

#[derive(Clone, Debug, Serialize)]
pub struct Point {
    pub degradation: Degradation,
    pub magnitude: f64,
    pub method: Method,
    pub status: String,
    /// Worst relative error over channels (infinite where a term was not estimated).
    pub la_err: f64,
    pub ld_err: f64,
    /// Channels (of 6) whose truth lies within 2 reported standard errors; channels with a stderr.
    pub within_2se: usize,
    pub with_se: usize,
}

#[derive(Clone, Debug, Serialize)]
pub struct Breakdown {
    pub degradation: Degradation,
    pub plain: Option<f64>,
    pub robust: Option<f64>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Calibration {
    /// Fraction of (point, channel, term) with a stderr where |estimate - truth| <= 2 stderr.
    pub within_2se: f64,
    /// Points with status "ok", and those of them with an error above 10 %.
    pub ok_points: usize,
    pub ok_but_wrong: usize,
    /// The same without the unobservable global gains (`Degradation::unobservable`).
    pub ok_points_observable: usize,
    pub ok_but_wrong_observable: usize,
}

pub const BREAKDOWN: f64 = 0.10;

fn worst(e: [Option<f64>; 3], t: [f32; 3]) -> f64 {
    (0..3)
        .map(|k| e[k].map_or(f64::INFINITY, |v| (v - t[k] as f64).abs() / (t[k] as f64).abs().max(1e-12)))
        .fold(0.0, f64::max)
}

/// Estimates one degraded capture with both solvers and scores them against the truth.
pub fn score(
    c: &Capture,
    clip: Option<f32>,
    (la_t, ld_t): ([f32; 3], [f32; 3]),
    d: Degradation,
    m: f64,
) -> Result<[Point; 2]> {
    let one = |method: Method| -> Result<Point> {
        let opt = EstimateOptions { method, clip_level: clip, ..Default::default() };
        let est = estimate(&c.estimate_input(), &opt)?;
        let (mut within, mut with) = (0, 0);
        for k in 0..3 {
            let ch = &est.channels[k];
            for (v, se, t) in [(ch.la, ch.la_stderr, la_t[k]), (ch.ld, ch.ld_stderr, ld_t[k])] {
                if let (Some(v), Some(se)) = (v, se) {
                    with += 1;
                    within += ((v - t as f64).abs() <= 2.0 * se) as usize;
                }
            }
        }
        Ok(Point {
            degradation: d,
            magnitude: m,
            method,
            status: est.status().to_string(),
            la_err: worst(est.la(), la_t),
            ld_err: worst(est.ld(), ld_t),
            within_2se: within,
            with_se: with,
        })
    };
    Ok([one(Method::Plain)?, one(Method::Robust)?])
}

/// Sweeps `degradations` over their magnitudes on `capture` (true light `la`, `ld`). Those
/// that need a render get their capture from `render(d, m)` (`render::RenderSetup::render_degraded`).
pub fn sweep(
    capture: &Capture,
    la: [f32; 3],
    ld: [f32; 3],
    degradations: &[Degradation],
    render: &mut dyn FnMut(Degradation, f64) -> Result<Capture>,
    progress: &mut dyn FnMut(Degradation, f64),
) -> Result<Vec<Point>> {
    if capture.radiance.is_empty() {
        bail!("stability: empty capture");
    }
    let mut out = vec![];
    for &d in degradations {
        for m in d.magnitudes() {
            progress(d, m);
            let (c, clip) = if d.needs_render() { (render(d, m)?, None) } else { degrade(capture, d, m, ld) };
            out.extend(score(&c, clip, (la, ld), d, m)?);
        }
    }
    Ok(out)
}

pub fn breakdowns(points: &[Point], degradations: &[Degradation]) -> Vec<Breakdown> {
    let first = |d: Degradation, m: Method| {
        points
            .iter()
            .filter(|p| p.degradation == d && p.method == m)
            .find(|p| p.la_err.max(p.ld_err) > BREAKDOWN)
            .map(|p| p.magnitude)
    };
    degradations
        .iter()
        .map(|&d| Breakdown { degradation: d, plain: first(d, Method::Plain), robust: first(d, Method::Robust) })
        .collect()
}

pub fn calibration(points: &[Point]) -> Calibration {
    let (w, n) = points.iter().fold((0, 0), |(a, b), p| (a + p.within_2se, b + p.with_se));
    let ok: Vec<&Point> = points.iter().filter(|p| p.status == "ok").collect();
    let wrong = |p: &&&Point| p.la_err.max(p.ld_err) > BREAKDOWN;
    let observable: Vec<&Point> = ok.iter().copied().filter(|p| !p.degradation.unobservable()).collect();
    Calibration {
        within_2se: if n > 0 { w as f64 / n as f64 } else { f64::NAN },
        ok_points: ok.len(),
        ok_but_wrong: ok.iter().filter(wrong).count(),
        ok_points_observable: observable.len(),
        ok_but_wrong_observable: observable.iter().filter(wrong).count(),
    }
}
