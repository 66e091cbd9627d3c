//! The camera's pose, recovered from the photo itself (issue 34, `--pose-search`): a twin's
//! camera is registered within a degree or two and some centimetres, and a photo read at the
//! wrong pose puts sunlit pixels where the twin has shadow.
//!
//! Direct photometric alignment. The digital view at the twin's camera gives each pixel a
//! point `X` (from its depth) and the model's columns `sky`, `sun` per channel. The photo was
//! taken from a camera moved by `(R, t)`: the point is at `X' = R X + t` in its frame, and the
//! photo shows it at the projection `pi(X')`. The residual per pixel and channel,
//! `photo_c(pi(R X + t)) - (La_c sky + Ld_c sun)`, is minimised over the 6 pose parameters and
//! the 6 light terms together by Levenberg-Marquardt (Gauss-Newton, damped), robustly weighted
//! (Huber's, then Tukey's: a point the twin has and the photo hides, a silhouette against the
//! sky), with a Gaussian prior on the pose, from a grid of starts, coarse to fine over a
//! pyramid of both images (each level half the last after a [1 3 3 1] / 8 low-pass: at the
//! coarsest a 3-degree error is about a pixel). docs/pose.md has the why of each.
//!
//! Frames: the camera frame has x right, y down, z forward (the view direction), so that a
//! pixel's coordinates are `u = cx + f x / z`, `v = cy + f y / z` with pixel i's centre at
//! i + 0.5, `f = (h / 2) / tan(fov_y / 2)` and square pixels. `rotation` is `R` as an axis
//! times its angle (radians), `translation` is `t` (scene units), both in the twin camera's
//! frame: the photo's camera sits at `-R^T t` there, looking along `R^T z`.
//!
//! Uncertainty: the pose block of the inverse of the information at the finest level: the
//! normal matrix over the residual variance times pixels / tiles (the correlation of
//! neighbouring pixels: an 8 x 8 grid of tiles as the independent units, as the sun search and
//! the estimator's jackknife take them), plus the prior's. It counts the residual as noise: a
//! misfit of the model that pulls the pose (the shadow maps' edges) is not in it.

// The normal equations index small matrices as the formulas write them.
#![allow(clippy::needless_range_loop)]
mod held_out;
mod pyramid;
mod rotation;
mod solve;
mod types;

use glam::{DMat3, DVec3};
pub use held_out::{held_out, PoseHeldOut};
pub use rotation::{rotation_matrix, rotation_vector};
use solve::{damped_step, Descent, State};
pub use types::{PoseError, PoseFit, PoseRow, PoseSettings, PoseView, MIN_PIXELS};

/// The pose of the camera that took `photo` (linear radiance, the view's size) relative to
/// the view's, and the light with it, starting from no correction and the light `la`, `ld`
/// (module docs).
pub fn align(
    view: &PoseView<'_>,
    rows: &[PoseRow],
    photo: &[[f32; 3]],
    la: [f64; 3],
    ld: [f64; 3],
    settings: &PoseSettings,
) -> Result<PoseFit, PoseError> {
    view.check(photo)?;
    let levels = pyramid::pyramid(view, rows, photo, settings);
    let pixels = levels[0].points.len();
    if pixels < MIN_PIXELS {
        return Err(PoseError::TooFew { got: pixels });
    }
    let descent = Descent::new(levels.iter().collect(), photo, settings);
    let start = State { r: DMat3::IDENTITY, t: DVec3::ZERO, la, ld };
    let (s, iterations) = descent.fit(&start, settings.prior_deg)?;
    let finest = descent.levels[0];
    let scale = finest.scale(&s).max(descent.floor);
    let p = finest.pass(&s, scale, descent.prior, true);
    // The covariance (module docs): the data's information, the normal matrix over the
    // residual variance times pixels per tile, plus the prior's (not inflated: the prior is
    // no sample of the photo).
    let dof = (p.used as f64 - 12.0).max(1.0);
    let s2 = p.wrr / dof;
    let inflate = (p.used as f64 / 3.0 / p.tiles.max(1) as f64).max(1.0);
    let mut info = p.h;
    for a in 0..6 {
        let k = scale * scale / (descent.prior[a] * descent.prior[a]);
        info[a][a] -= k;
    }
    for (a, row) in info.iter_mut().enumerate() {
        row.iter_mut().for_each(|v| *v /= s2 * inflate);
        if a < 6 {
            row[a] += 1.0 / (descent.prior[a] * descent.prior[a]);
        }
    }
    let mut inv = [[0.0f64; 12]; 12];
    for c in 0..12 {
        let mut e = [0.0f64; 12];
        e[c] = -1.0;
        let col = damped_step(&info, &e, 0.0).ok_or(PoseError::Degenerate)?;
        (0..12).for_each(|r| inv[r][c] = col[r]);
    }
    let sigma = |a: usize| inv[a][a].max(0.0).sqrt();
    Ok(PoseFit {
        rotation: rotation_vector(&s.r),
        translation: s.t.to_array(),
        rotation_sigma: std::array::from_fn(sigma),
        translation_sigma: std::array::from_fn(|a| sigma(3 + a)),
        la: s.la,
        ld: s.ld,
        pixels,
        iterations,
    })
}

#[cfg(test)]
mod tests;
