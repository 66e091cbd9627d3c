//! The misfit check: does light the model leaves out move the fit? Light that bounced off the
//! twin arrives from the directions where the sky is occluded (walls, ground, corners), so a
//! photo with interreflections is brighter where `1 - c` is large. A third column
//! `rho/pi (1 - c)` is fitted beside the model's two (plain least squares); where the model
//! explains the image its weight is near zero and La, Ld stay put, where it does not they
//! move. The move is reported (`ChannelEstimate::misfit_shift`) and a move above
//! `EstimateOptions::max_misfit_shift` makes the status `uncertain` (`checks::assemble`).
//! The column is a test, not a model: the estimate stays the two-term one.

use super::sums::Sums;

/// One channel's sums of the extra column `o = rho/pi (1 - c)` with the model's columns and
/// the observation (accumulated in the slice pass, `slice_pass`): with the two-term `Sums`
/// they make the three-column normal equations.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(super) struct Occluded {
    pub(super) ao: f64,
    pub(super) bo: f64,
    pub(super) oo: f64,
    pub(super) oy: f64,
}

impl Occluded {
    #[inline]
    pub(super) fn push(&mut self, a: f64, b: f64, o: f64, y: f64) {
        self.ao += a * o;
        self.bo += b * o;
        self.oo += o * o;
        self.oy += o * y;
    }

    pub(super) fn add(&mut self, o: &Occluded) {
        self.ao += o.ao;
        self.bo += o.bo;
        self.oo += o.oo;
        self.oy += o.oy;
    }
}

fn solve3(m: [[f64; 3]; 3], v: [f64; 3]) -> Option<[f64; 3]> {
    let det = |a: [[f64; 3]; 3]| {
        a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
            + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
    };
    let d = det(m);
    let scale = m[0][0] * m[1][1] * m[2][2];
    if !(d.abs() > 1e-12 * scale.abs()) {
        return None; // the extra column is (nearly) a combination of the two: nothing to test
    }
    Some(std::array::from_fn(|j| {
        let mut a = m;
        for (row, vi) in a.iter_mut().zip(v) {
            row[j] = vi;
        }
        det(a) / d
    }))
}

/// Per channel, with `fits[k]` the two-term plain solution (La, Ld) where both were fitted, and
/// `sums`, `occluded` the channel's sums: the largest relative change of La and Ld when the
/// occluded-light column joins the fit.
pub(super) fn misfit_shift(
    sums: &[Sums; 3],
    occluded: &[Occluded; 3],
    fits: &[Option<(f64, f64)>; 3],
) -> [Option<f64>; 3] {
    std::array::from_fn(|k| {
        let (la, ld) = fits[k]?;
        let (s, o) = (&sums[k], &occluded[k]);
        let m = [[s.aa, s.ab, o.ao], [s.ab, s.bb, o.bo], [o.ao, o.bo, o.oo]];
        let x = solve3(m, [s.ay, s.by, o.oy])?;
        let rel = |new: f64, old: f64| (new - old).abs() / old.abs().max(1e-12);
        Some(rel(x[0], la).max(rel(x[1], ld)))
    })
}
