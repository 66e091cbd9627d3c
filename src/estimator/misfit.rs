//! The misfit check: does light the model leaves out move the fit? Light that bounced off the
//! twin arrives from the directions where the sky is occluded (walls, ground, corners), so a
//! photo with interreflections is brighter where `1 - c` is large. A third column
//! `rho/pi (1 - c)` is fitted beside the model's two (plain least squares); where the model
//! explains the image its weight is near zero and La, Ld stay put, where it does not they
//! move. The move is reported (`ChannelEstimate::misfit_shift`) and a move above
//! `EstimateOptions::max_misfit_shift` makes the status `uncertain` (`checks::assemble`).
//! The column is a test, not a model: the estimate stays the two-term one.

use super::input::Ctx;
use super::sums::par_chunks;

/// Sums of the three-column normal equations of one channel.
#[derive(Clone, Copy, Default)]
struct Sums3 {
    m: [[f64; 3]; 3],
    v: [f64; 3],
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

/// Per channel, with `fits[k]` the two-term plain solution (La, Ld) where both were fitted:
/// the largest relative change of La and Ld when the occluded-light column joins the fit.
pub(super) fn misfit_shift(ctx: &Ctx<'_>, fits: &[Option<(f64, f64)>; 3], t: usize) -> [Option<f64>; 3] {
    let parts = par_chunks(ctx.inp.albedo.len(), t, |range| {
        let mut s = [Sums3::default(); 3];
        for i in range {
            let Some(px) = ctx.usable(i) else { continue };
            for (k, sk) in s.iter_mut().enumerate() {
                let Some(r) = px.row(k, ctx.opt) else { continue };
                let x = [r.a as f64, r.b as f64, px.occluded_column(k) as f64];
                for a in 0..3 {
                    for b in 0..3 {
                        sk.m[a][b] += x[a] * x[b];
                    }
                    sk.v[a] += x[a] * r.y as f64;
                }
            }
        }
        s
    });
    let mut total = [Sums3::default(); 3];
    for p in &parts {
        for k in 0..3 {
            for a in 0..3 {
                for b in 0..3 {
                    total[k].m[a][b] += p[k].m[a][b];
                }
                total[k].v[a] += p[k].v[a];
            }
        }
    }
    std::array::from_fn(|k| {
        let (la, ld) = fits[k]?;
        let x = solve3(total[k].m, total[k].v)?;
        let rel = |new: f64, old: f64| (new - old).abs() / old.abs().max(1e-12);
        Some(rel(x[0], la).max(rel(x[1], ld)))
    })
}
