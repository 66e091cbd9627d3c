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

mod checks;
mod context;
mod discretization;
mod edges;
mod input;
mod lanes;
mod misfit;
mod packed;
mod response_rows;
mod robust;
mod select;
mod slice_lanes;
mod slice_pass;
mod slice_sums;
mod sums;
mod types;

pub use discretization::{add_discretization, add_response_spread};
pub use input::{EstimateInput, PackedInput};
pub use packed::{estimate_packed, pack_surface};
pub use response_rows::{calibration_rows, gain_samples, pose_rows, response_samples};
pub use select::{choose_bounces, BounceChoice, BOUNCE_MARGIN};
pub use types::{
    ChannelEstimate, Estimate, EstimateError, EstimateOptions, Fit, Method, EDGE_CHECK_RADIUS, JACKKNIFE_GRID,
    SKYLIT_MIN, SUNLIT_MIN,
};

use checks::{apply_checks, assemble, empty_channel, finish, identify};
use context::context;
use slice_pass::SlicePass;
use sums::{residual_pixels, solve, threads, Sums};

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
