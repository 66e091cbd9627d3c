//! The light estimator: La (sky) and Ld (sun) per RGB channel from the digital view's textures
//! and the camera view's radiance, by linear least squares on the lighting model of
//! [`crate::model`]:
//!
//! ```text
//! radiance_k = La_k * a_k + Ld_k * b_k
//! (a_k, b_k) = model::columns(rho_k, c, sun),  sun = model::sun_term(s, model::cos_incidence(n, l), sun up)
//! ```
//!
//! Plain Rust on the CPU, on in-memory slices (no file I/O here: the real-time loop and the C ABI
//! call it on mapped readback memory). Nothing here touches Vulkan: the estimator depends on
//! [`crate::model`], std, glam, serde and thiserror only.
//!
//! Numerics. The solve uses the 2x2 normal equations accumulated in f64 in one pass. For two
//! columns this is safe: the relative error of the normal-equation solution is about
//! cond(A)^2 * eps_f64 = cond(A)^2 * 1.1e-16, and we refuse to call a fit identifiable once the
//! (column-scaled) condition number passes `collinear_condition` (default 100), so the worst
//! case stays near 1e-12, far below the f32 noise of the inputs (~6e-8). QR would buy nothing
//! measurable and needs the whole matrix (or a second pass); normal equations stream and merge
//! across threads by adding seven sums.
//!
//! Honesty. Each channel reports its estimate, standard errors (residual variance times the
//! normal-equation inverse), residual RMS, pixel count and condition number. A term that the data
//! cannot determine (no sunlit pixels, sun below the horizon, collinear columns, too few pixels,
//! no sky-lit pixels) is `None` with a reason; the other may be reported as a one-parameter fit,
//! labelled as such.
//!
//! Submodules, one concern each:
//! - `input`: the inputs ([`EstimateInput`] slices, [`PackedInput`] packed captures), their size
//!   checks, the one usable-pixel rule both layouts apply, the per-pixel model rows (`Row`, and
//!   the `Key` that places a pixel in the confidence checks), shadow edges (separable dilation).
//! - `sums`: the weighted normal-equation sums (`Sums`, split into `Parts`), their accumulation
//!   over threads (`par_chunks`), the 2x2 solve and its eigenvalues.
//! - `robust`: IRLS (Huber, then Tukey's biweight) and its sandwich standard errors.
//! - `checks`: what the data identify (`identify`), the channel report (`finish`), the
//!   confidence checks (tile jackknife, consistency of the image's parts) and the status
//!   (`assemble`).
//! - `misfit`: the misfit check (a third column, light from the occluded directions) from the
//!   sums the pass gives (`Occluded`).
//! - `discretization`: [`add_discretization`], the coarse check's share of the standard errors.
//! - `slice_pass`: `estimate`'s one read of the pixels: the sums split into the checks' parts,
//!   the misfit check's column, and the residuals from sums of y shifted by a pre-fit.
//! - `slice_lanes`: that pass eight pixels at a time (AVX2, FMA and POPCNT, detected at run
//!   time; the one-pixel loop elsewhere), summing runs of pixels that fall in one part.
//! - `packed`: [`estimate_packed`], the real-time loop's one-pass path over packed captures, and
//!   [`pack_surface`], the static surface as the GPU packs it.
//! - `lanes`: that path's pixel loop eight pixels at a time (AVX2, FMA and POPCNT, detected
//!   at run time; the one-pixel loop elsewhere).

use std::fmt;

mod checks;
mod discretization;
mod input;
mod lanes;
mod misfit;
mod packed;
mod robust;
mod select;
mod slice_lanes;
mod slice_pass;
mod sums;

pub use discretization::add_discretization;
pub use input::{EstimateInput, PackedInput};
pub use packed::{estimate_packed, pack_surface};
pub use select::{choose_bounces, BounceChoice, BOUNCE_MARGIN};

use checks::{apply_checks, assemble, empty_channel, finish, identify, tile_cells};
use input::{check_sizes, shadow_edges, Ctx};
use slice_pass::SlicePass;
use sums::{residual_pixels, solve, threads, Sums};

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

/// Estimates La and Ld per channel. Errors only for malformed input (sizes, sun direction);
/// everything the data cannot determine is reported in the result's status and reasons.
pub fn estimate(inp: &EstimateInput<'_>, opt: &EstimateOptions) -> Result<Estimate, EstimateError> {
    let ctx = context(inp, opt)?;
    let t = threads(opt.threads);
    // One read of the pixels for the sums, the checks' parts and the misfit column, y shifted
    // by a pre-fit so that the residuals come from the sums (`slice_pass`).
    let pass = SlicePass::run(&ctx, t);
    let (parts, pixels) = (&pass.parts, pass.usable);
    let sums: [Sums; 3] = std::array::from_fn(|k| parts[k].total());
    let mut channels: [ChannelEstimate; 3] = std::array::from_fn(|k| empty_channel(&sums[k]));
    let fits: [Fit; 3] = std::array::from_fn(|k| identify(&sums[k], opt, ctx.sun_up, &mut channels[k]));
    if sums.iter().any(|s| s.n < opt.min_pixels) {
        let why = input::diagnose_unusable(inp, opt);
        for (c, _) in channels.iter_mut().zip(&sums).filter(|(_, s)| s.n < opt.min_pixels) {
            c.reason = c.reason.take().map(|r| format!("{r}: {why}"));
        }
    }
    let starts: [Option<(f64, f64)>; 3] = std::array::from_fn(|k| solve(&sums[k], fits[k]));
    for k in 0..3 {
        channels[k].held_out_rss = pass.held_out_rss(k, fits[k]);
    }
    let both: [Option<(f64, f64)>; 3] = std::array::from_fn(|k| starts[k].filter(|_| fits[k] == Fit::Both));
    let shifts = misfit::misfit_shift(&sums, &pass.occluded, &both);
    for (c, sh) in channels.iter_mut().zip(shifts) {
        c.misfit_shift = sh;
    }
    match opt.method {
        Method::Plain => {
            let sol = starts.map(|s| s.unwrap_or((0.0, 0.0)));
            // From the shifted sums; a second read of the pixels only where those cannot say.
            let closed: [Option<f64>; 3] = std::array::from_fn(|k| pass.rss(k, sol[k]));
            let rss = match closed {
                [Some(r), Some(g), Some(b)] => [r, g, b],
                _ => {
                    let exact = residual_pixels(&ctx, &sol, t);
                    std::array::from_fn(|k| closed[k].unwrap_or(exact[k]))
                }
            };
            for k in 0..3 {
                if starts[k].is_some() {
                    finish(&mut channels[k], fits[k], sol[k], &sums[k], rss[k], sums[k].n as f64, rss[k]);
                    apply_checks(&mut channels[k], &parts[k], fits[k]);
                } else if fits[k] != Fit::None {
                    channels[k].reason = Some("singular normal equations".into());
                }
            }
        }
        Method::Robust => {
            for k in 0..3 {
                if let Some(start) = starts[k] {
                    let (rows, keys) = ctx.rows(k);
                    robust::robust_channel(&rows, &keys, fits[k], start, &mut channels[k], t);
                } else if fits[k] != Fit::None {
                    channels[k].reason = Some("singular normal equations".into());
                }
            }
        }
    }
    Ok(assemble(channels, pixels, opt))
}

/// The checked input with what every pass over it needs (`Ctx`).
fn context<'a>(inp: &'a EstimateInput<'a>, opt: &'a EstimateOptions) -> Result<Ctx<'a>, EstimateError> {
    check_sizes(inp)?;
    let l = glam::Vec3::from(inp.sun_direction);
    if !l.is_finite() || l.length() < 1e-6 {
        return Err(EstimateError::SunDirection(inp.sun_direction));
    }
    let l = l.normalize();
    Ok(Ctx {
        inp,
        opt,
        l: l.into(),
        // A sun at or below the horizon lights nothing.
        sun_up: crate::model::sun_up(l, glam::Vec3::from(inp.up)),
        edges: opt.drop_shadow_edges.then(|| shadow_edges(inp, opt.shadow_edge_radius)),
        near_edge: shadow_edges(inp, EDGE_CHECK_RADIUS),
        tile_cols: tile_cells(inp.width as usize, 1),
        tile_rows: tile_cells(inp.height as usize, JACKKNIFE_GRID as u16),
    })
}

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

/// Test inputs the estimator's unit tests share.
#[cfg(test)]
mod test_values {
    /// A small deterministic generator (xorshift, no dependency) from `state`: values in [0, 1).
    pub(super) fn uniform(mut state: u64) -> impl FnMut() -> f32 {
        move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 40) as f32 / (1u64 << 24) as f32
        }
    }

    /// The f32 x with `w * x == target` exactly, found near target / w: a product exactly on a
    /// threshold.
    pub(super) fn exact_factor(w: f32, target: f32) -> f32 {
        let near = (target / w).to_bits();
        (near - 64..near + 64).map(f32::from_bits).find(|&x| w * x == target).expect("an exact product")
    }
}
