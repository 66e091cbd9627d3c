//! The slice path's read of the pixels (`estimate`): one pass gives every sum the fit and its
//! checks need: the normal equations split into `Parts` (jackknife tiles, fully shaded pixels,
//! sunlit ones per normal orientation, shadow edges), the misfit check's third column
//! (`Occluded`), and the residual sum of squares in closed form.
//!
//! Why: the slice path read its textures three times (the sums, the misfit column, the
//! residuals), each pixel through the usable-pixel rule again, at 3 % of a streaming read
//! (issue 19). Here the textures are read once, eight pixels at a time where the CPU can
//! (`slice_lanes`; `one_by_one` elsewhere, and as the lanes' reference in the tests).
//!
//! The residuals without a second pass and without cancellation: `yy - 2 (La ay + Ld by) + ...`
//! loses the digits the fit explains (a model-rendered capture's residuals are 1e-7 of y, their
//! squares 1e-14 of yy: two digits would be left). So a pre-fit on every `PREFIT_STEP`-th row gives
//! each channel a shift (p, q) near the fit, the pass sums `y' = y - (p a + q b)`, and the
//! residual sum of squares is the closed form in `y'`, whose terms are all of the residuals' size
//! (`Sums::shifted_rss`). The parts are turned back into sums of `y` (`Sums::unshift`, exact
//! algebra), so the checks read what they read before; the held-out residuals
//! (`checks::held_out_rss`) use the shifted tiles' sums the same way. Where the closed form
//! would keep fewer than about seven digits (a pre-fit far off, or none), `residual_pixels`
//! reads the pixels again, exactly.

use super::checks::{self, empty_channel, identify};
use super::input::Ctx;
use super::misfit::Occluded;
use super::slice_sums::Raw;
use super::sums::{par_chunks_of, solve, Parts, Sums};
use super::{Fit, JACKKNIFE_GRID};

/// The pre-fit reads every 64th row (8 rows of 480): 1/64 of a pass, for a shift whose error is
/// about 8 times the fit's own standard error. The closed form then sums terms of about
/// 2 x 64 = 128 times the residual sum of squares: 14 of f64's 16 digits are left.
pub(super) const PREFIT_STEP: usize = 64;

/// The pass's result: sums of y (as if unshifted), and what the residuals need.
pub(super) struct SlicePass {
    pub(super) parts: [Parts; 3],
    pub(super) occluded: [Occluded; 3],
    /// Usable pixels (`Texel::usable`, and off the shadow edges when those are dropped).
    pub(super) usable: usize,
    /// Each channel's tiles' sums of y' (their total: all the pixels') and its shift.
    shifted: [[Sums; JACKKNIFE_GRID * JACKKNIFE_GRID]; 3],
    shift: [(f64, f64); 3],
}

impl SlicePass {
    /// The pass over every pixel, y shifted by a pre-fit's solution (robust fits too: their
    /// held-out residuals choose the bounces and the sky shape).
    pub(super) fn run(ctx: &Ctx<'_>, t: usize) -> SlicePass {
        let shift = prefit_shift(ctx, t);
        let raw = pass(ctx, &shift, 1, t);
        let shifted = std::array::from_fn(|k| raw.parts[k].tiles);
        let (mut parts, mut occluded) = (raw.parts, raw.occluded);
        for k in 0..3 {
            parts[k].unshift(shift[k]);
            let (o, (p, q)) = (&mut occluded[k], shift[k]);
            o.oy += p * o.ao + q * o.bo;
        }
        SlicePass { parts, occluded, usable: raw.usable, shifted, shift }
    }

    /// Channel k's residual sum of squares under the fit (la, ld), or None where the closed form
    /// cannot give it to ten digits (`Sums::shifted_rss`): then `residual_pixels` must.
    pub(super) fn rss(&self, k: usize, fit: (f64, f64)) -> Option<f64> {
        let mut total = Sums::default();
        self.shifted[k].iter().for_each(|t| total.add(t));
        total.shifted_rss(self.shift[k], fit)
    }

    /// Channel k's held-out residual sum of squares (`checks::held_out_rss`) for `fit`.
    pub(super) fn held_out_rss(&self, k: usize, fit: Fit) -> Option<f64> {
        checks::held_out_rss(&self.parts[k], &self.shifted[k], self.shift[k], fit)
    }
}

/// Each channel's plain fit on every `PREFIT_STEP`-th row, as far as those rows identify it
/// (`identify`), else no shift.
fn prefit_shift(ctx: &Ctx<'_>, t: usize) -> [(f64, f64); 3] {
    let raw = pass(ctx, &[(0.0, 0.0); 3], PREFIT_STEP, t);
    std::array::from_fn(|k| {
        let s = raw.parts[k].total();
        let fit = identify(&s, ctx.opt, ctx.sun_up, &mut empty_channel(&s));
        solve(&s, fit).filter(|(p, q)| p.is_finite() && q.is_finite()).unwrap_or((0.0, 0.0))
    })
}

/// The sums of rows 0, `step`, 2 `step`, ... of the image, y shifted by `shift`; threads take
/// contiguous runs of those rows, their sums are added.
pub(super) fn pass(ctx: &Ctx<'_>, shift: &[(f64, f64); 3], step: usize, t: usize) -> Raw {
    let (w, h) = (ctx.inp.width as usize, ctx.inp.height as usize);
    let parts = par_chunks_of(h.div_ceil(step), w, t, |rows| {
        super::slice_lanes::accumulate(ctx, shift, rows.clone(), step)
            .unwrap_or_else(|| one_by_one(ctx, shift, rows, step))
    });
    let mut total = Raw::default();
    parts.iter().for_each(|p| total.add(p));
    total
}

/// `pass`'s work on rows `rows` (in units of `step`), one pixel at a time: the usable-pixel rule
/// (`Ctx::usable`), the model rows (`Pixel::row`) and where they fall (`Ctx::key`).
pub(super) fn one_by_one(ctx: &Ctx<'_>, shift: &[(f64, f64); 3], rows: std::ops::Range<usize>, step: usize) -> Raw {
    let w = ctx.inp.width as usize;
    let mut raw = Raw::default();
    for y in rows.map(|r| r * step) {
        for (i, tile) in ctx.tiled(y * w..(y + 1) * w) {
            let Some(px) = ctx.usable(i) else { continue };
            raw.usable += 1;
            let key = ctx.key(i, tile);
            for (k, &(p, q)) in shift.iter().enumerate() {
                let Some(r) = px.row(k, ctx.opt) else { continue };
                let (a, b) = (r.a as f64, r.b as f64);
                let y = r.y as f64 - p * a - q * b;
                raw.parts[k].push_yw(r, y, key, 1.0);
                raw.occluded[k].push(a, b, px.occluded_column(k) as f64, y);
            }
        }
    }
    raw
}

#[cfg(test)]
mod tests {
    use super::super::input::EstimateInput;
    use super::super::sums::residual_pixels;
    use super::super::test_values::{exact_factor, uniform};
    use super::super::{context, EstimateOptions, SKYLIT_MIN, SUNLIT_MIN};
    use super::*;
    use crate::model::TermSlices;

    /// A slice capture with the cases of the usable-pixel rule, the rows and the keys:
    /// background (zero normal, infinite depth), NaN and infinities in each stored value, c and
    /// s outside [0, 1] and fractional s (shadow edges), albedo below and exactly at the floor,
    /// radiance at the clip level, normals of any length and with tied axes, negative bounce
    /// light; radiance from the model (La, Ld below) times 1 + `noise` u, u in [-1, 1).
    struct Capture {
        w: usize,
        h: usize,
        albedo: Vec<[f32; 3]>,
        normal: Vec<[f32; 3]>,
        sun_shadow: Vec<f32>,
        sky_visibility: Vec<f32>,
        radiance: Vec<[f32; 3]>,
        depth: Vec<f32>,
        sky: Vec<[f32; 3]>,
        sun: Vec<[f32; 3]>,
    }

    const SUN: [f32; 3] = [0.3, 0.8, -0.2];

    fn capture(w: usize, h: usize, noise: f32, cases: bool) -> Capture {
        let mut u = uniform(0x2545_f491_4f6c_dd1d);
        let l = glam::Vec3::from(SUN).normalize();
        let (la, ld) = ([0.3f32, 0.35, 0.4], [1.0f32, 0.85, 0.8]);
        let mut c = Capture {
            w,
            h,
            albedo: vec![],
            normal: vec![],
            sun_shadow: vec![],
            sky_visibility: vec![],
            radiance: vec![],
            depth: vec![],
            sky: vec![],
            sun: vec![],
        };
        let bad = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY];
        // Tied axes (some facing the sun, so that their class matters) and a signed zero.
        let ties = [
            [1.0, 1.0, 0.0],
            [0.0, -1.0, 1.0],
            [-1.0, 0.0, -1.0],
            [0.5, -0.5, 0.5],
            [0.0, -0.0, -2.0],
            [0.0, 1.0, 1.0],
            [0.0, 1.0, -1.0],
            [1.0, 0.5, -1.0],
        ];
        // Values on the thresholds: a sky column of exactly `SKYLIT_MIN`, a sun term of exactly
        // `SUNLIT_MIN`.
        let up = [0.0f32, 1.0, 0.0];
        let skylit_c = exact_factor(0.5 * crate::model::INV_PI, SKYLIT_MIN);
        let sunlit_s = exact_factor(crate::model::cos_incidence(up, l.to_array()), SUNLIT_MIN);
        for i in 0..w * h {
            let (x, y) = (i % w, i / w);
            let mut n = (glam::Vec3::new(u() - 0.5, u() - 0.2, u() - 0.5).normalize() * (0.5 + 1.5 * u())).to_array();
            let mut rho = [0.05 + 0.9 * u(), 0.05 + 0.9 * u(), 0.05 + 0.9 * u()];
            let mut s = ((x / 9 + y / 7) % 2) as f32;
            let mut a = 0.2 + 0.8 * u();
            let (mut d, mut sky, mut sun) = (1.0 + u(), [0.05 * u(); 3], [0.05 * u(), 0.05 * u(), 0.05 * u()]);
            let mut extra = [0.0f32; 3];
            if cases {
                let (j, v) = (i / 37, bad[(i / 37) % 3]);
                match i % 37 {
                    0 => n = [0.0; 3],
                    1 => d = f32::INFINITY,
                    2 => rho[j % 3] = v,
                    3 => n[j % 3] = v,
                    4 => s = v,
                    5 => a = v,
                    6 => extra[j % 3] = v, // radiance
                    7 => d = v,
                    8 => sky[j % 3] = v,
                    9 => sun[j % 3] = v,
                    10 => rho[j % 3] = 0.01,
                    11 => rho[j % 3] = 0.02,
                    12 => extra[j % 3] = 10.0, // at or above the clip level
                    13 => a = 1.1,
                    14 => a = -0.1,
                    15 => s = 1.2,
                    16 => s = -0.2,
                    17 => s = 0.5,
                    18 => n = ties[j % ties.len()],
                    19 => sky[j % 3] = -0.03,
                    20 => n = [-n[0], -n[1], -n[2]],
                    21 => s = 0.03,
                    22 => (rho, a, sky) = ([0.5; 3], skylit_c, [0.0; 3]),
                    23 => (n, s) = (up, sunlit_s),
                    _ => {}
                }
            }
            let cos = crate::model::cos_incidence(n, l.to_array());
            let k = 1.0 + noise * (2.0 * u() - 1.0);
            let rad = std::array::from_fn(|ch| {
                let e = la[ch] * (a.clamp(0.0, 1.0) + sky[ch]) + ld[ch] * (s.clamp(0.0, 1.0) * cos + sun[ch]);
                k * rho[ch] * crate::model::INV_PI * e + extra[ch]
            });
            c.albedo.push(rho);
            c.normal.push(n);
            c.sun_shadow.push(s);
            c.sky_visibility.push(a);
            c.radiance.push(rad);
            c.depth.push(d);
            c.sky.push(sky);
            c.sun.push(sun);
        }
        c
    }

    fn input(c: &Capture, depth: bool, bounce: bool, sun: [f32; 3]) -> EstimateInput<'_> {
        EstimateInput {
            width: c.w as u32,
            height: c.h as u32,
            albedo: &c.albedo,
            normal: &c.normal,
            sun_shadow: &c.sun_shadow,
            sky_visibility: &c.sky_visibility,
            radiance: &c.radiance,
            depth: depth.then_some(&c.depth[..]),
            terms: bounce.then_some(TermSlices { sky: &c.sky, sun: &c.sun }),
            sun_direction: sun,
            up: [0.0, 1.0, 0.0],
        }
    }

    /// The size of the observations behind sums of y' = y - (p a + q b): the rounding of y' is
    /// relative to |y| + |p a| + |q b|, not to |y'|, so sums of y' are compared at this scale.
    fn y_scale(s: &Sums, (p, q): (f64, f64)) -> f64 {
        let mut raw = *s;
        raw.unshift((p, q));
        3.0 * (raw.yy + p * p * s.aa + q * q * s.bb)
    }

    /// Counts equal, sums within `tol` of the scale of each (|xy| <= sqrt(xx yy), y at its
    /// `y_scale`).
    fn assert_close(a: &Sums, b: &Sums, shift: (f64, f64), tol: f64, what: &str) {
        assert_eq!((a.n, a.sunlit, a.skylit), (b.n, b.sunlit, b.skylit), "{what}: counts");
        assert_eq!(a.wsum, b.wsum, "{what}: weights");
        let y = y_scale(b, shift);
        for (name, p, q, s) in [
            ("aa", a.aa, b.aa, b.aa),
            ("ab", a.ab, b.ab, (b.aa * b.bb).sqrt()),
            ("bb", a.bb, b.bb, b.bb),
            ("ay", a.ay, b.ay, (b.aa * y).sqrt()),
            ("by", a.by, b.by, (b.bb * y).sqrt()),
            ("yy", a.yy, b.yy, (b.yy * y).sqrt().max(b.yy)),
        ] {
            assert!(p.is_finite() && (p - q).abs() <= tol * s, "{what}: {name} {p} vs {q}");
        }
    }

    fn assert_parts_close(a: &Parts, b: &Parts, shift: (f64, f64), tol: f64, what: &str) {
        for (t, (x, y)) in a.tiles.iter().zip(&b.tiles).enumerate() {
            assert_close(x, y, shift, tol, &format!("{what}: tile {t}"));
        }
        for (c, (x, y)) in a.sunlit.iter().zip(&b.sunlit).enumerate() {
            assert_close(x, y, shift, tol, &format!("{what}: sunlit {c}"));
        }
        assert_close(&a.shade, &b.shade, shift, tol, &format!("{what}: shade"));
        assert_close(&a.edge, &b.edge, shift, tol, &format!("{what}: edge"));
    }

    /// The misfit column's sums within `tol` of their scale (`s`: the channel's two-term sums).
    fn assert_occluded_close(a: &Occluded, b: &Occluded, s: &Sums, shift: (f64, f64), tol: f64, what: &str) {
        let y = y_scale(s, shift);
        let scales = [(b.oo * s.aa).sqrt(), (b.oo * s.bb).sqrt(), b.oo, (b.oo * y).sqrt()];
        for ((p, q), scale) in [(a.ao, b.ao), (a.bo, b.bo), (a.oo, b.oo), (a.oy, b.oy)].into_iter().zip(scales) {
            assert!(p.is_finite() && (p - q).abs() <= tol * scale, "{what}: misfit column {a:?} vs {b:?}");
        }
    }

    /// The eight-lane pass counts what the one-pixel loop counts and sums it (in another order)
    /// to 1e-12, part by part, on every case of the rule and the keys: with and without depth,
    /// bounce light, dropped shadow edges and a clip level, the sun up and down, y shifted or
    /// not, every row or every third; rows of widths 33-40 (a row's last block of every length
    /// 0-7), 1-7 (only a last block; at width 1 a run goes on across rows) and 64, 23 rows (5 at
    /// width 50); and options no caller passes (a NaN albedo floor: no row refused; a NaN or
    /// infinite clip level: every pixel clipped, or none).
    #[test]
    fn eight_lanes_count_and_sum_what_one_pixel_at_a_time_does() {
        let sizes: Vec<(usize, usize)> = (1..=7).chain([64]).chain(33..=40).map(|w| (w, 23)).chain([(50, 5)]).collect();
        let probe = capture(8, 2, 0.0, false);
        let (probe, opt) = (input(&probe, false, false, SUN), EstimateOptions::default());
        let ctx = context(&probe, &opt).expect("context");
        if super::super::slice_lanes::accumulate(&ctx, &[(0.0, 0.0); 3], 0..1, 1).is_none() {
            println!("this CPU lacks AVX2, FMA or POPCNT: the lanes are not used, nothing to compare");
            return;
        }
        let mut checked = 0;
        for &(w, h) in &sizes {
            let cap = capture(w, h, 0.01, true);
            for (depth, bounce, drop, clip, sun) in (0..32).map(|m| {
                let sun = if m & 16 == 0 { SUN } else { [0.3, -0.8, 0.2] };
                (m & 1 != 0, m & 2 != 0, m & 4 != 0, (m & 8 != 0).then_some(2.0f32), sun)
            }) {
                let inp = input(&cap, depth, bounce, sun);
                let opt = EstimateOptions { drop_shadow_edges: drop, clip_level: clip, ..Default::default() };
                let ctx = context(&inp, &opt).expect("context");
                for (shift, step) in [([(0.0, 0.0); 3], 1), ([(0.31, 0.9), (0.0, 0.8), (0.45, -0.1)], 3)] {
                    let what = format!(
                        "width {w}, depth {depth}, bounce {bounce}, drop {drop}, clip {clip:?}, sun {sun:?}, step {step}"
                    );
                    let rows = 0..cap.h.div_ceil(step);
                    let lanes = super::super::slice_lanes::accumulate(&ctx, &shift, rows.clone(), step).expect("lanes");
                    let one = one_by_one(&ctx, &shift, rows, step);
                    assert_eq!(lanes.usable, one.usable, "{what}: usable pixels");
                    for (k, &shift) in shift.iter().enumerate() {
                        let what = format!("{what}, channel {k}");
                        assert_parts_close(&lanes.parts[k], &one.parts[k], shift, 1e-12, &what);
                        let total = one.parts[k].total();
                        assert_occluded_close(&lanes.occluded[k], &one.occluded[k], &total, shift, 1e-12, &what);
                        // The cases occur (where there are enough pixels): rows refused and kept,
                        // every part used where it can be.
                        if step > 1 || w < 33 {
                            continue;
                        }
                        assert!(total.n > 0 && total.n <= one.usable, "{what}");
                        let p = &one.parts[k];
                        assert!(p.shade.n > 0 && p.edge.n > 0 && p.edge.n < total.n, "{what}: parts");
                        let sunlit = p.sunlit.iter().filter(|s| s.n > 0).count();
                        assert!(if sun == SUN { sunlit >= 4 && total.sunlit > 0 } else { sunlit == 0 }, "{what}");
                    }
                    if step == 1 && w >= 33 {
                        let refused = (0..3).filter(|&k| one.parts[k].total().n < one.usable).count();
                        assert!(refused > 0, "{what}: some rows below the albedo floor");
                    }
                    checked += 1;
                }
            }
        }
        assert_eq!(checked, sizes.len() * 32 * 2);
        let cap = capture(37, 23, 0.01, true);
        for (floor, clip) in [(f32::NAN, None), (0.02, Some(f32::NAN)), (0.02, Some(f32::INFINITY))] {
            let inp = input(&cap, true, true, SUN);
            let opt = EstimateOptions { albedo_floor: floor, clip_level: clip, ..Default::default() };
            let ctx = context(&inp, &opt).expect("context");
            let shift = [(0.31, 0.9), (0.0, 0.8), (0.45, -0.1)];
            let lanes = super::super::slice_lanes::accumulate(&ctx, &shift, 0..cap.h, 1).expect("lanes");
            let one = one_by_one(&ctx, &shift, 0..cap.h, 1);
            let what = format!("floor {floor}, clip {clip:?}");
            assert_eq!(lanes.usable, one.usable, "{what}: usable pixels");
            for (k, &shift) in shift.iter().enumerate() {
                assert_parts_close(&lanes.parts[k], &one.parts[k], shift, 1e-12, &format!("{what}, channel {k}"));
            }
            // A NaN floor refuses no row; a NaN clip level clips every pixel.
            if floor.is_nan() {
                assert!(one.parts.iter().all(|p| p.total().n == one.usable) && one.usable > 0, "{what}");
            } else if clip.is_some_and(f32::is_nan) {
                assert_eq!(one.usable, 0, "{what}");
            }
        }
    }

    /// The three-column normal equations of the misfit check, summed as the pass before
    /// `SlicePass` did: x = (a, b, o), m = sum x x^T, v = sum x y.
    type Normal3 = ([[f64; 3]; 3], [f64; 3]);

    /// What the three passes before `SlicePass` gave: each pixel's rows into `Parts` with y as
    /// read (unshifted), and the misfit column's normal equations.
    fn three_passes(ctx: &Ctx<'_>) -> ([Parts; 3], [Normal3; 3], usize) {
        let (mut parts, mut normal3, mut usable) = (<[Parts; 3]>::default(), [([[0.0; 3]; 3], [0.0; 3]); 3], 0);
        for (i, tile) in ctx.tiled(0..ctx.inp.albedo.len()) {
            let Some(px) = ctx.usable(i) else { continue };
            usable += 1;
            for (k, (m, v)) in normal3.iter_mut().enumerate() {
                let Some(r) = px.row(k, ctx.opt) else { continue };
                parts[k].push(r, ctx.key(i, tile), 1.0);
                let x = [r.a as f64, r.b as f64, px.occluded_column(k) as f64];
                for a in 0..3 {
                    for b in 0..3 {
                        m[a][b] += x[a] * x[b];
                    }
                    v[a] += x[a] * r.y as f64;
                }
            }
        }
        (parts, normal3, usable)
    }

    /// The 3 x 3 system solved by Gaussian elimination with partial pivoting.
    fn gauss3((mut m, mut v): Normal3) -> [f64; 3] {
        for c in 0..3 {
            let p = (c..3).max_by(|&i, &j| m[i][c].abs().total_cmp(&m[j][c].abs())).expect("rows");
            m.swap(c, p);
            v.swap(c, p);
            for r in c + 1..3 {
                let (f, pivot) = (m[r][c] / m[c][c], m[c]);
                m[r][c..].iter_mut().zip(&pivot[c..]).for_each(|(x, p)| *x -= f * p);
                v[r] -= f * v[c];
            }
        }
        let mut x = [0.0; 3];
        for c in (0..3).rev() {
            x[c] = (v[c] - (c + 1..3).map(|j| m[c][j] * x[j]).sum::<f64>()) / m[c][c];
        }
        x
    }

    /// Each channel's held-out residual sum of squares read from the pixels: each pixel's
    /// residual under the plain fit of the other tiles (`checks::held_out_rss`).
    fn held_out_from_pixels(ctx: &Ctx<'_>, parts: &[Parts; 3]) -> [f64; 3] {
        let fits: [Vec<(f64, f64)>; 3] = std::array::from_fn(|k| {
            let total = parts[k].total();
            parts[k]
                .tiles
                .iter()
                .map(|t| solve(&total.without(t), super::super::Fit::Both).unwrap_or((0.0, 0.0)))
                .collect()
        });
        let mut rss = [0.0; 3];
        for (i, tile) in ctx.tiled(0..ctx.inp.albedo.len()) {
            let Some(px) = ctx.usable(i) else { continue };
            for k in 0..3 {
                let Some(r) = px.row(k, ctx.opt) else { continue };
                let (la, ld) = fits[k][tile as usize];
                let e = r.y as f64 - la * r.a as f64 - ld * r.b as f64;
                rss[k] += e * e;
            }
        }
        rss
    }

    /// The one pass gives the sums of y the three passes gave (the shift undone to 1e-9 of
    /// their scale), and the residual sum of squares of the fit from the shifted sums to 1e-8 of
    /// the exact one read from the pixels (the held-out residuals too), also where the residuals
    /// are f32 rounding alone (a capture rendered with the model): there the closed form in
    /// unshifted y has nothing left, and `Sums::shifted_rss` says so instead of answering.
    #[test]
    fn one_pass_sums_what_three_passes_did_and_residuals_from_the_sums_are_exact() {
        for (noise, what) in [(0.01, "1 % noise"), (0.0, "rendered with the model")] {
            // 512 x 384: enough pixels for three threads (one a 64k pixels, `par_chunks_of`).
            let cap = capture(512, 384, noise, false);
            let inp = input(&cap, true, true, SUN);
            for threads in [1, 2, 3] {
                let opt = EstimateOptions { threads, ..Default::default() };
                let ctx = context(&inp, &opt).expect("context");
                let pass = SlicePass::run(&ctx, threads);
                let (parts, normal3, usable) = three_passes(&ctx);
                assert_eq!(pass.usable, usable, "{what}");
                let mut fits = [(0.0, 0.0); 3];
                for k in 0..3 {
                    let what = format!("{what}, {threads} threads, channel {k}");
                    assert!(pass.shift[k] != (0.0, 0.0), "{what}: the pre-fit found a shift");
                    assert_parts_close(&pass.parts[k], &parts[k], (0.0, 0.0), 1e-9, &what);
                    let ((m, v), total) = (normal3[k], parts[k].total());
                    let want = Occluded { ao: m[0][2], bo: m[1][2], oo: m[2][2], oy: v[2] };
                    assert_occluded_close(&pass.occluded[k], &want, &total, (0.0, 0.0), 1e-9, &what);
                    fits[k] = solve(&pass.parts[k].total(), super::super::Fit::Both).expect("a fit");
                }
                // The misfit check's shift as the three-column fit solved here.
                let sums = pass.parts.each_ref().map(|p| p.total());
                let shifts = super::super::misfit::misfit_shift(&sums, &pass.occluded, &fits.map(Some));
                for k in 0..3 {
                    let x = gauss3(normal3[k]);
                    let rel = |new: f64, old: f64| (new - old).abs() / old.abs();
                    let want = rel(x[0], fits[k].0).max(rel(x[1], fits[k].1));
                    let got = shifts[k].expect("a misfit shift");
                    assert!((got - want).abs() <= 1e-6 * want + 1e-9, "{what}, channel {k}: misfit {got} vs {want}");
                }
                let exact = residual_pixels(&ctx, &fits, threads);
                let held_out = held_out_from_pixels(&ctx, &parts);
                for k in 0..3 {
                    let what = format!("{what}, {threads} threads, channel {k}");
                    let rss = pass.rss(k, fits[k]).expect("the closed form in shifted y holds its digits");
                    assert!((rss - exact[k]).abs() <= 1e-8 * exact[k], "{what}: rss {rss} vs {}", exact[k]);
                    let held = pass.held_out_rss(k, super::super::Fit::Both).expect("tiles");
                    assert!(
                        (held - held_out[k]).abs() <= 1e-8 * held_out[k],
                        "{what}: held out {held} vs {}",
                        held_out[k]
                    );
                    // Unshifted, the closed form is refused where the model explains the image.
                    let total = pass.parts[k].total();
                    let naive = total.shifted_rss((0.0, 0.0), fits[k]);
                    if noise == 0.0 {
                        assert_eq!(naive, None, "{what}: {naive:?} vs {}", exact[k]);
                    } else {
                        let naive = naive.expect("with noise the residuals are large enough");
                        assert!((naive - exact[k]).abs() <= 1e-6 * exact[k], "{what}");
                        // The sums of y - (p a + q b) for a shift (p, q) ten times the fit: the
                        // residuals (1 % of y) are then below 1e-6 of the terms, refused.
                        let (far, mut shifted) = ((10.0 * fits[k].0, 10.0 * fits[k].1), total);
                        shifted.unshift((-far.0, -far.1));
                        assert_eq!(shifted.shifted_rss(far, fits[k]), None, "{what}: a far shift is refused");
                    }
                }
            }
        }
    }

    /// Where the sums cannot give the residuals to ten digits, `estimate` reads them from the
    /// pixels: a 12 x 12 capture rendered with the model, whose pre-fit row (12 pixels) fits
    /// nothing, so y is not shifted and the closed form is refused; the reported residual RMS is
    /// then the exact one.
    #[test]
    fn residuals_are_read_from_the_pixels_where_the_sums_cannot_give_them() {
        let cap = capture(12, 12, 0.0, false);
        let inp = input(&cap, false, true, SUN);
        let opt = EstimateOptions { method: super::super::Method::Plain, threads: 1, ..Default::default() };
        let ctx = context(&inp, &opt).expect("context");
        let pass = SlicePass::run(&ctx, 1);
        assert_eq!(pass.shift, [(0.0, 0.0); 3], "the pre-fit's one row identifies nothing");
        let est = super::super::estimate(&inp, &opt).expect("estimate");
        for (k, c) in est.channels.iter().enumerate() {
            let fit = (c.la.expect("La"), c.ld.expect("Ld"));
            assert_eq!(pass.rss(k, fit), None, "channel {k}: the closed form in y is refused");
            let mut sol = [(0.0, 0.0); 3];
            sol[k] = fit;
            let exact = residual_pixels(&ctx, &sol, 1)[k];
            let rms = (exact / c.pixels as f64).sqrt();
            assert!(exact > 0.0 && c.residual_rms == Some(rms), "channel {k}: {:?} vs {rms}", c.residual_rms);
        }
    }
}
