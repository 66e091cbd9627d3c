//! The weighted normal equations: one channel's sums (`Sums`), the same sums split the ways the
//! confidence checks need (`Parts`), their accumulation over threads (`par_chunks`: contiguous
//! ranges of pixels or rows, sums added), the 2x2 solve and its eigenvalues. Accumulated in f64 (see the
//! module doc of `estimator` on why normal equations are enough for two columns).

use super::input::{Ctx, Key, Row};
use super::{Fit, JACKKNIFE_GRID, SKYLIT_MIN, SUNLIT_MIN};

/// Sums of the weighted normal equations for one channel.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Sums {
    pub(super) aa: f64,
    pub(super) ab: f64,
    pub(super) bb: f64,
    pub(super) ay: f64,
    pub(super) by: f64,
    /// Sum of w y^2: the residual sum of squares in closed form (one pass: `estimate_packed`,
    /// and `estimate`'s slice pass in y shifted by a pre-fit, `shifted_rss`).
    pub(super) yy: f64,
    /// Sum of the weights (the pixel count when unweighted).
    pub(super) wsum: f64,
    pub(super) n: usize,
    pub(super) sunlit: usize,
    pub(super) skylit: usize,
}

impl Sums {
    /// The sums without the pixels of `o` (a subset of these).
    pub(super) fn without(&self, o: &Sums) -> Sums {
        Sums {
            aa: self.aa - o.aa,
            ab: self.ab - o.ab,
            bb: self.bb - o.bb,
            ay: self.ay - o.ay,
            by: self.by - o.by,
            yy: self.yy - o.yy,
            wsum: self.wsum - o.wsum,
            n: self.n - o.n,
            sunlit: self.sunlit - o.sunlit,
            skylit: self.skylit - o.skylit,
        }
    }

    pub(super) fn add(&mut self, o: &Sums) {
        self.aa += o.aa;
        self.ab += o.ab;
        self.bb += o.bb;
        self.ay += o.ay;
        self.by += o.by;
        self.yy += o.yy;
        self.wsum += o.wsum;
        self.n += o.n;
        self.sunlit += o.sunlit;
        self.skylit += o.skylit;
    }

    #[inline]
    pub(super) fn push_unweighted(&mut self, r: Row) {
        self.push_yw(r, r.y as f64, 1.0);
    }

    pub(super) fn push(&mut self, r: Row, w: f64) {
        self.push_yw(r, r.y as f64, w);
    }

    /// Row `r` with weight `w` and the observation `y` given in f64 (the slice pass's shifted
    /// y, `slice_pass`; else `r.y`). A weight of 1 multiplies exactly: unweighted sums are the
    /// same bits as without it.
    #[inline]
    pub(super) fn push_yw(&mut self, r: Row, y: f64, w: f64) {
        let (a, b) = (r.a as f64, r.b as f64);
        self.aa += w * a * a;
        self.ab += w * a * b;
        self.bb += w * b * b;
        self.ay += w * a * y;
        self.by += w * b * y;
        self.yy += w * y * y;
        self.wsum += w;
        self.n += 1;
        self.sunlit += (r.lit > SUNLIT_MIN) as usize;
        self.skylit += (r.a > SKYLIT_MIN) as usize;
    }

    /// These sums of `y - (p a + q b)` as sums of `y`: exact algebra, rounded as sums of the
    /// size of the unshifted ones are (the closed forms that read them, `checks`, lose what
    /// they lost before).
    pub(super) fn unshift(&mut self, (p, q): (f64, f64)) {
        let (ay, by) = (self.ay, self.by);
        self.yy += 2.0 * (p * ay + q * by) + p * p * self.aa + 2.0 * p * q * self.ab + q * q * self.bb;
        self.ay += p * self.aa + q * self.ab;
        self.by += p * self.ab + q * self.bb;
    }

    /// The residual sum of squares of the fit (la, ld) from these sums of `y - (p a + q b)`,
    /// or None where the result is below 1e-6 of its terms (a shift far from the fit, residuals
    /// tiny beside y): the terms' rounding, about sqrt(n) eps of their size for sums of n pixels,
    /// would leave it fewer than seven digits at 640x480.
    pub(super) fn shifted_rss(&self, (p, q): (f64, f64), (la, ld): (f64, f64)) -> Option<f64> {
        let (d0, d1) = (la - p, ld - q);
        let cross = 2.0 * (d0 * self.ay + d1 * self.by);
        let quad = d0 * d0 * self.aa + 2.0 * d0 * d1 * self.ab + d1 * d1 * self.bb;
        let rss = self.yy - cross + quad;
        let scale = self.yy.abs() + cross.abs() + quad.abs();
        (rss.is_finite() && rss >= 1e-6 * scale).then_some(rss).or((scale == 0.0).then_some(0.0))
    }
}

/// One channel's sums split the ways the confidence checks need (`apply_checks`): by image tile
/// (the jackknife; the tiles add up to the fit's sums), and among those pixels the fully
/// shadowed ones, the clearly sunlit ones per normal orientation, and the ones near a shadow
/// edge. The slice pass fills it (`slice_pass`); robust fits again from their rows and final
/// weights.
#[derive(Clone)]
pub(super) struct Parts {
    pub(super) tiles: [Sums; JACKKNIFE_GRID * JACKKNIFE_GRID],
    pub(super) shade: Sums,
    pub(super) sunlit: [Sums; 6],
    pub(super) edge: Sums,
}

impl Default for Parts {
    fn default() -> Self {
        Parts {
            tiles: [Sums::default(); JACKKNIFE_GRID * JACKKNIFE_GRID],
            shade: Sums::default(),
            sunlit: [Sums::default(); 6],
            edge: Sums::default(),
        }
    }
}

impl Parts {
    #[inline]
    pub(super) fn push(&mut self, r: Row, key: Key, w: f64) {
        self.push_yw(r, r.y as f64, key, w);
    }

    /// `push` with the observation `y` given in f64 (`Sums::push_yw`).
    #[inline]
    pub(super) fn push_yw(&mut self, r: Row, y: f64, key: Key, w: f64) {
        self.tiles[key.tile()].push_yw(r, y, w);
        if r.lit == 0.0 {
            // Fully in shadow (or facing away from the sun): La alone.
            self.shade.push_yw(r, y, w);
        } else if r.lit > SUNLIT_MIN {
            self.sunlit[key.class()].push_yw(r, y, w);
        }
        if key.edge() {
            self.edge.push_yw(r, y, w);
        }
    }

    /// Every sum of these parts unshifted (`Sums::unshift`).
    pub(super) fn unshift(&mut self, shift: (f64, f64)) {
        let all = self.tiles.iter_mut().chain(self.sunlit.iter_mut()).chain([&mut self.shade, &mut self.edge]);
        all.for_each(|s| s.unshift(shift));
    }

    /// From rows, their keys (none: all 0, packed captures) and weights.
    pub(super) fn from_rows(rows: &[Row], keys: &[Key], w: &[f32]) -> Parts {
        let mut p = Parts::default();
        for (i, (r, &w)) in rows.iter().zip(w).enumerate() {
            p.push(*r, keys.get(i).copied().unwrap_or_default(), w as f64);
        }
        p
    }

    pub(super) fn add(&mut self, o: &Parts) {
        self.tiles.iter_mut().zip(&o.tiles).for_each(|(a, b)| a.add(b));
        self.sunlit.iter_mut().zip(&o.sunlit).for_each(|(a, b)| a.add(b));
        self.shade.add(&o.shade);
        self.edge.add(&o.edge);
    }

    /// All the pixels' sums.
    pub(super) fn total(&self) -> Sums {
        let mut t = Sums::default();
        self.tiles.iter().for_each(|x| t.add(x));
        t
    }
}

pub(super) fn threads(opt: usize) -> usize {
    if opt > 0 {
        opt
    } else {
        std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)
    }
}

/// Runs `f` over `n` items in contiguous chunks on up to `t` threads and merges the results.
pub(super) fn par_chunks<T: Send, F: Fn(std::ops::Range<usize>) -> T + Sync>(n: usize, t: usize, f: F) -> Vec<T> {
    par_chunks_of(n, 1, t, f)
}

/// `par_chunks` over `n` items of `size` pixels each.
pub(super) fn par_chunks_of<T: Send, F: Fn(std::ops::Range<usize>) -> T + Sync>(
    n: usize,
    size: usize,
    t: usize,
    f: F,
) -> Vec<T> {
    // Below ~64k pixels a thread costs more than it saves.
    let t = t.clamp(1, (n * size.max(1) / 65536).max(1)).min(n.max(1));
    if t == 1 {
        return vec![f(0..n)];
    }
    let chunk = n.div_ceil(t);
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..t)
            .map(|i| {
                let f = &f;
                s.spawn(move || f((i * chunk).min(n)..((i + 1) * chunk).min(n)))
            })
            .collect();
        handles.into_iter().map(|h| h.join().expect("estimator worker")).collect()
    })
}

/// The residual sums of squares per channel for the fitted (La, Ld), read from the pixels: where
/// the slice pass's closed form cannot give them (`SlicePass::rss`).
pub(super) fn residual_pixels(ctx: &Ctx<'_>, fits: &[(f64, f64); 3], t: usize) -> [f64; 3] {
    let parts = par_chunks(ctx.inp.albedo.len(), t, |range| {
        let mut rss = [0.0f64; 3];
        for i in range {
            let Some(px) = ctx.usable(i) else { continue };
            for k in 0..3 {
                if let Some(r) = px.row(k, ctx.opt) {
                    let e = r.y as f64 - fits[k].0 * r.a as f64 - fits[k].1 * r.b as f64;
                    rss[k] += e * e;
                }
            }
        }
        rss
    });
    let mut total = [0.0; 3];
    for p in &parts {
        for k in 0..3 {
            total[k] += p[k];
        }
    }
    total
}

/// The weighted sums of `rows`.
pub(super) fn accumulate(rows: &[Row], weights: &[f32], t: usize) -> Sums {
    let parts = par_chunks(rows.len(), t, |range| {
        let mut s = Sums::default();
        for i in range {
            s.push(rows[i], weights[i] as f64);
        }
        s
    });
    let mut total = Sums::default();
    for p in &parts {
        total.add(p);
    }
    total
}

/// Eigenvalues of the symmetric 2x2 [[p, q], [q, r]], largest first.
pub(super) fn eig2(p: f64, q: f64, r: f64) -> (f64, f64) {
    let m = 0.5 * (p + r);
    let d = (0.25 * (p - r) * (p - r) + q * q).sqrt();
    (m + d, (m - d).max(0.0))
}

/// The fit as (La, Ld) for `fit`, from weighted sums.
pub(super) fn solve(s: &Sums, fit: Fit) -> Option<(f64, f64)> {
    match fit {
        Fit::Both => {
            let det = s.aa * s.bb - s.ab * s.ab;
            (det > 0.0).then(|| ((s.bb * s.ay - s.ab * s.by) / det, (s.aa * s.by - s.ab * s.ay) / det))
        }
        Fit::SkyOnly => (s.aa > 0.0).then(|| (s.ay / s.aa, 0.0)),
        Fit::SunOnly => (s.bb > 0.0).then(|| (0.0, s.by / s.bb)),
        Fit::None => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The closed form's guard sits at 1e-6 of its terms: sums with aa = ay = 1 (ab = bb = 0)
    /// and yy = 1 + e give, for the fit (1, 0) from the shift (0, 0), rss = e out of terms
    /// summing to 4 + e.
    #[test]
    fn shifted_rss_refuses_below_a_millionth_of_its_terms() {
        let sums = |e: f64| Sums { aa: 1.0, ay: 1.0, yy: 1.0 + e, ..Default::default() };
        let rss = |e: f64| sums(e).shifted_rss((0.0, 0.0), (1.0, 0.0));
        let kept = rss(4.4e-6).expect("above the threshold");
        assert!((kept - 4.4e-6).abs() < 1e-15, "{kept}");
        assert_eq!(rss(3.6e-6), None, "below the threshold");
        assert_eq!(Sums::default().shifted_rss((0.0, 0.0), (1.0, 2.0)), Some(0.0), "no pixels: nothing left over");
        let nan = Sums { yy: f64::NAN, ..sums(1.0) };
        assert_eq!(nan.shifted_rss((0.0, 0.0), (1.0, 0.0)), None, "NaN: read the pixels");
    }
}
