//! Does the photo need the pose corrected (`--calibrate auto`)? A held-out test over image
//! tiles of a pose `align` found: the 8 x 8 tiles split as a chessboard into two folds, and on
//! each the light is fitted to the other fold's tiles (robustly, the pose held) at that pose
//! and at no correction, and the fold's own tiles are scored at both. The score is the robust
//! cost (Tukey's, at one scale for both) that the alignment itself lowers, at the photo's size,
//! over the rows both poses keep inside the photo.
//!
//! The pose's 6 parameters were fitted to every tile, the held-out ones included: their
//! in-sample advantage is about what 6 parameters fit of noise, 6 x (pixels per tile) over
//! the pixels (about 0.5 % for 320 x 240), under the margin a calibration must clear. Two
//! cheaper tests were tried first and dropped (docs/calibrate.md): the pose fitted to half the
//! tiles, and the alignment stopped at half the photo's size. On the table's path-traced photos
//! both found poses 0.3-1.2 degrees off on exact cameras and ended in wrong minima on cameras
//! 2.8 degrees off, so they took the pose where the camera was right and refused it where it
//! was off.

use super::pyramid::{pyramid, Level, TILES};
use super::rotation::rotation_matrix;
use super::solve::{Descent, State, TUKEY};
use super::types::{PoseError, PoseFit, PoseRow, PoseSettings, PoseView, MIN_PIXELS};
use glam::{DMat3, DVec3};
use serde::Serialize;

/// What the held-out test found.
#[derive(Clone, Debug, Serialize)]
pub struct PoseHeldOut {
    /// The held-out tiles' robust cost summed over both folds, at no correction and at the
    /// pose fitted to the other tiles.
    pub zero: f64,
    pub fitted: f64,
    /// The correction tested: its angle (degrees) and distance (scene units).
    pub angle_deg: f64,
    pub distance: f64,
    /// The size scored at (the photo's).
    pub width: usize,
    pub height: usize,
}

impl PoseHeldOut {
    /// The fitted pose's held-out cost relative to no correction's (below 1: it helps).
    pub fn ratio(&self) -> f64 {
        if self.zero > 0.0 {
            self.fitted / self.zero
        } else {
            1.0
        }
    }
}

/// The held-out test of `fit`, the pose `align` found for these inputs with the light
/// `la`, `ld` at no correction (module docs).
pub fn held_out(
    view: &PoseView<'_>,
    rows: &[PoseRow],
    photo: &[[f32; 3]],
    fit: &PoseFit,
    la: [f64; 3],
    ld: [f64; 3],
    settings: &PoseSettings,
) -> Result<PoseHeldOut, PoseError> {
    view.check(photo)?;
    let (w, h) = (view.width as usize, view.height as usize);
    // The finest level only: the pose is given.
    let levels = pyramid(view, rows, photo, &PoseSettings { levels: 1, ..*settings });
    let finest = &levels[0];
    let start = State { r: DMat3::IDENTITY, t: DVec3::ZERO, la, ld };
    let fitted = State { r: rotation_matrix(fit.rotation), t: DVec3::from(fit.translation), la: fit.la, ld: fit.ld };
    let mut out = PoseHeldOut {
        zero: 0.0,
        fitted: 0.0,
        angle_deg: fit.angle_deg(),
        distance: fit.distance(),
        width: w,
        height: h,
    };
    let fold = |tile: u16| ((tile as usize % TILES) + (tile as usize / TILES)) % 2;
    for f in 0..2 {
        let (train, test) = (finest.split(|t| fold(t) != f), finest.split(|t| fold(t) == f));
        if test.points.len() < MIN_PIXELS || train.points.len() < MIN_PIXELS {
            return Err(PoseError::TooFew { got: test.points.len().min(train.points.len()) });
        }
        // The light alone fitted to the other tiles, at each pose.
        let pinned = Descent::new(vec![&train], photo, settings).pinned();
        let (zero, _) = pinned.descend(start)?;
        let (moved, _) = pinned.descend(fitted)?;
        let scale = test.scale(&zero).min(test.scale(&moved)).max(pinned.floor);
        let (a, b) = (residuals(&test, &zero), residuals(&test, &moved));
        // Only the rows both poses see: a row the correction moves out of the photo is no
        // evidence either way (the alignment's own cost charges it, so that leaving the photo
        // is no way down; here that charge would count the photo's border against the pose).
        for (ra, rb) in a.iter().zip(&b) {
            if let (Some(ra), Some(rb)) = (ra, rb) {
                out.zero += tukey(*ra, scale);
                out.fitted += tukey(*rb, scale);
            }
        }
    }
    Ok(out)
}

/// Each row's residual at `s`, in the level's order (None: outside the photo).
fn residuals(level: &Level, s: &State) -> Vec<Option<f64>> {
    let mut out = Vec::with_capacity(level.points.len() * 3);
    level.residuals(s, |r, _| out.push(r.map(|(r, _)| r)));
    out
}

/// Tukey's biweight loss of `r` at `scale` (as the alignment's).
fn tukey(r: f64, scale: f64) -> f64 {
    let c = TUKEY * scale;
    let q = (r / c).clamp(-1.0, 1.0);
    let v = 1.0 - q * q;
    c * c / 6.0 * (1.0 - v * v * v)
}
