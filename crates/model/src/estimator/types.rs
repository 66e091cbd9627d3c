//! What the estimator takes and gives: its options, its errors and its result (per channel
//! and in all), and the thresholds every pass shares.

use std::fmt;

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Ordinary least squares.
    Plain,
    /// Iteratively reweighted least squares: Huber iterations, then Tukey's biweight, which
    /// gives zero weight to pixels far outside the model (specular spots, missing objects).
    Robust,
}

#[derive(Clone, Debug)]
pub struct EstimateOptions {
    pub method: Method,
    /// Pixels whose albedo (in a channel) is below this are unusable in that channel.
    pub albedo_floor: f32,
    /// Radiance at or above this is clipped (LDR inputs); `None` for HDR.
    pub clip_level: Option<f32>,
    /// Drop pixels within `shadow_edge_radius` of a sun-shadow boundary.
    pub drop_shadow_edges: bool,
    pub shadow_edge_radius: u32,
    /// Fewer usable pixels than this: nothing is identifiable.
    pub min_pixels: usize,
    /// Fewer sunlit (resp. sky-lit) pixels than this: Ld (resp. La) is not identifiable.
    pub min_lit_pixels: usize,
    /// Column-scaled condition number above which the two terms are called collinear. Model
    /// error (a digital-view c off by 0.1 %) is amplified by about this factor, so the cut is
    /// set where that amplification stays near the accuracy the thesis scenes reach (~1 %).
    pub collinear_condition: f64,
    /// Status "uncertain" when any estimated term's standard error exceeds this fraction of its
    /// value: "ok" then promises that the error is below about 2x this (10 %), model error
    /// included as far as the jackknife and the consistency checks see it.
    pub max_relative_stderr: f64,
    /// Status "uncertain" when the robust fit leaves less than this fraction of the weight on
    /// the pixels: the model then explains a minority of the image (an object the digital view
    /// lacks may be the majority).
    pub min_inlier_fraction: f64,
    /// Status "uncertain" when the misfit check moves La or Ld by more than this fraction:
    /// the image holds light the model does not explain (interreflections, a wrong twin).
    pub max_misfit_shift: f64,
    /// Worker threads (0: all available cores).
    pub threads: usize,
}

impl Default for EstimateOptions {
    fn default() -> Self {
        EstimateOptions {
            method: Method::Robust,
            albedo_floor: 0.02,
            clip_level: None,
            drop_shadow_edges: false,
            shadow_edge_radius: 1,
            min_pixels: 16,
            min_lit_pixels: 8,
            collinear_condition: 100.0,
            max_relative_stderr: 0.05,
            max_misfit_shift: 0.10,
            min_inlier_fraction: 0.5,
            threads: 0,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum EstimateError {
    #[error("{name} has {got} pixels, expected {want} ({w}x{h})")]
    Size { name: &'static str, got: usize, want: usize, w: u32, h: u32 },
    #[error("sun direction {0:?} is not a finite non-zero vector")]
    SunDirection([f32; 3]),
}

/// Which terms a channel's numbers come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Fit {
    /// Both La and Ld fitted.
    Both,
    /// Ld not identifiable: La from a one-parameter fit (radiance = La * rho/pi * c).
    SkyOnly,
    /// La not identifiable: Ld from a one-parameter fit.
    SunOnly,
    /// Nothing identifiable.
    None,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct ChannelEstimate {
    pub la: Option<f64>,
    pub ld: Option<f64>,
    /// Standard errors as reported: the larger of the model's (independent pixel noise) and the
    /// tile jackknife's (`la_stderr_jackknife`), which also sees spatially coherent model error,
    /// with the inconsistency (`la_inconsistency`) added in quadrature.
    pub la_stderr: Option<f64>,
    pub ld_stderr: Option<f64>,
    pub la_stderr_jackknife: Option<f64>,
    pub ld_stderr_jackknife: Option<f64>,
    /// Model inconsistency: the largest of |La from shadowed pixels alone - La|, the deviation of
    /// Ld fitted on one normal orientation (La fixed) from Ld, and the shift of the fit without
    /// the pixels near shadow edges. A wrong sun direction, baked-in shading or a misregistered
    /// shadow makes the parts of the image disagree, which pixel noise alone does not.
    pub la_inconsistency: Option<f64>,
    pub ld_inconsistency: Option<f64>,
    /// Discretization error (photo mode's coarse check, [`add_discretization`]): |this term -
    /// the same fit from a digital view with every discretization halved|, already in the
    /// reported standard error (in quadrature). None where no coarse view was fitted.
    pub la_discretization: Option<f64>,
    pub ld_discretization: Option<f64>,
    /// Weight the robust fit left on the pixels, as a fraction of them (1 for plain).
    pub inlier_fraction: Option<f64>,
    /// The misfit check (`misfit`): how far La or Ld move (relative) when a column for light
    /// from the occluded directions (bounce light the model lacks) joins a plain fit.
    pub misfit_shift: Option<f64>,
    /// Held-out residual (`checks::held_out_rss`): the sum of squared residuals of each image
    /// tile under the plain fit of the other tiles. Compares models of one capture (how many
    /// bounces, `--bounces auto`): neighbouring pixels are correlated, whole tiles are not.
    pub held_out_rss: Option<f64>,
    pub residual_rms: Option<f64>,
    pub pixels: usize,
    pub sunlit_pixels: usize,
    /// Condition number of the design matrix A (2-norm), as fitted.
    pub condition: Option<f64>,
    /// Condition number with unit-norm columns (scale-free collinearity measure).
    pub condition_scaled: Option<f64>,
    pub fit: Fit,
    /// Why a term is missing (None when both are identified).
    pub reason: Option<String>,
    /// IRLS iterations (0 for plain), and whether they converged.
    pub iterations: u32,
    pub converged: bool,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct Estimate {
    pub channels: [ChannelEstimate; 3],
    /// Usable pixels (foreground, finite, unclipped in every channel).
    pub pixels: usize,
    pub method: Method,
    pub degenerate: bool,
    /// Every term estimated, but not trustworthy: a standard error above `max_relative_stderr` of
    /// its value, a negative term, a robust fit with less than `min_inlier_fraction` inliers or
    /// that did not converge, or a misfit check that moves La/Ld by more than `max_misfit_shift`.
    pub uncertain: bool,
    pub reason: Option<String>,
}

impl Estimate {
    pub fn la(&self) -> [Option<f64>; 3] {
        self.channels.clone().map(|c| c.la)
    }
    pub fn ld(&self) -> [Option<f64>; 3] {
        self.channels.clone().map(|c| c.ld)
    }
    pub fn status(&self) -> &'static str {
        if self.degenerate {
            "degenerate"
        } else if self.uncertain {
            "uncertain"
        } else {
            "ok"
        }
    }
}

/// Pixels this close to a shadow boundary are refitted without, for the consistency check: a
/// misregistered or mis-rendered shadow edge moves the fit, pixel noise does not.
pub const EDGE_CHECK_RADIUS: u32 = 2;

/// The jackknife's tiles: a `JACKKNIFE_GRID` x `JACKKNIFE_GRID` grid over the image.
pub const JACKKNIFE_GRID: usize = 8;

/// A pixel counts as sunlit for identifiability when s max(0, n.l) exceeds this: under an overcast
/// sky (s near 0 everywhere) or a grazing sun on flat ground (n.l near 0) the sun column carries
/// no information, however many pixels have a tiny non-zero value in it.
pub const SUNLIT_MIN: f32 = 0.05;

/// A pixel counts as sky-lit for identifiability when its sky column (rho/pi (c + b_sky))
/// exceeds this: only a fully occluded or black pixel carries no sky information.
pub const SKYLIT_MIN: f32 = 1e-6;

impl fmt::Display for Estimate {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let v = |x: Option<f64>| x.map_or("     n/a".to_string(), |x| format!("{x:8.4}"));
        let e = |x: Option<f64>| x.map_or("      n/a".to_string(), |x| format!("±{x:8.2e}"));
        writeln!(f, "channel       La   ±stderr        Ld   ±stderr   resid.rms  pixels  cond(A)  fit")?;
        for (k, c) in self.channels.iter().enumerate() {
            writeln!(
                f,
                "{:>7} {} {} {} {} {:>10} {:>7} {:>8} {:?}",
                ["R", "G", "B"][k],
                v(c.la),
                e(c.la_stderr),
                v(c.ld),
                e(c.ld_stderr),
                c.residual_rms.map_or("n/a".into(), |x| format!("{x:.2e}")),
                c.pixels,
                c.condition.map_or("n/a".into(), |x| if x.is_finite() { format!("{x:.1}") } else { "inf".into() }),
                c.fit
            )?;
        }
        write!(f, "status: {} ({:?}, {} usable pixels)", self.status(), self.method, self.pixels)?;
        if let Some(r) = &self.reason {
            write!(f, "\nreason: {r}")?;
        }
        Ok(())
    }
}
