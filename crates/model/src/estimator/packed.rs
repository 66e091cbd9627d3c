//! The real-time loop's path: `estimate_packed` reads a packed capture (`PackedInput`) in place,
//! in one pass for plain fits (the residual sum of squares from the sums), every `row_step`-th
//! row only when asked; and `pack_surface`, the static surface as `capture_surface.comp` packs
//! it. Same usable-pixel rule, model rows, identifiability and status as `estimate`; no image
//! neighbourhood (no shadow-edge dropping) and no tiles (no jackknife).

use super::checks::{assemble, empty_channel, finish, identify};
use super::input::{foreground, EstimateInput, PackedInput, Row};
use super::robust::robust_channel;
use super::sums::{par_chunks_of, solve, threads, Sums};
use super::{ChannelEstimate, Estimate, EstimateOptions, Fit, Method};

impl PackedInput<'_> {
    /// The pixels read, as spans: (span length, stride, number of spans). Without row
    /// subsampling the spans are consecutive blocks (the unit of work of a thread).
    pub(super) fn spans(&self) -> (usize, usize, usize) {
        let (span, stride) = if self.width > 0 && self.row_step > 1 {
            (self.width, self.width.saturating_mul(self.row_step))
        } else {
            (4096, 4096)
        };
        (span, stride, self.len().div_ceil(stride))
    }

    /// Span `j` of `spans`.
    pub(super) fn span(&self, j: usize) -> std::ops::Range<usize> {
        let (span, stride, _) = self.spans();
        let a = j * stride;
        a..(a + span).min(self.len())
    }

    /// Every pixel index read, in order.
    fn read(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.spans().2).flat_map(|j| self.span(j))
    }
}

/// `estimate` on a packed capture: the same model, tests and reports (shadow-edge dropping
/// needs the image neighbourhood and is not offered here).
pub fn estimate_packed(inp: &PackedInput<'_>, opt: &EstimateOptions) -> Estimate {
    let t = threads(opt.threads);
    let (span, _, count) = inp.spans();
    // Eight pixels at a time where the CPU can (`lanes`), else one by one.
    let parts = par_chunks_of(count, span, t, |spans| {
        super::lanes::accumulate(inp, opt, spans.clone()).unwrap_or_else(|| accumulate_one_by_one(inp, opt, spans))
    });
    let mut sums = [Sums::default(); 3];
    let mut pixels = 0;
    for (p, u) in &parts {
        for k in 0..3 {
            sums[k].add(&p[k]);
        }
        pixels += u;
    }
    let mut channels: [ChannelEstimate; 3] = std::array::from_fn(|k| empty_channel(&sums[k]));
    let fits: [Fit; 3] = std::array::from_fn(|k| identify(&sums[k], opt, inp.sun_up, &mut channels[k]));
    let starts: [Option<(f64, f64)>; 3] = std::array::from_fn(|k| solve(&sums[k], fits[k]));
    let rows = |k: usize| -> Vec<Row> {
        inp.read().filter_map(|i| inp.usable(opt, i)).filter_map(|px| px.row(k, opt)).collect()
    };
    match opt.method {
        Method::Plain => {
            // One pass: the residual sum of squares from the sums (the loop's worker shares two
            // cores with the rasterizer; a second pass over 10 MB would cost it a frame's share).
            for k in 0..3 {
                let s = &sums[k];
                if let Some((la, ld)) = starts[k] {
                    let rss =
                        s.yy - 2.0 * (la * s.ay + ld * s.by) + la * la * s.aa + 2.0 * la * ld * s.ab + ld * ld * s.bb;
                    let rss = rss.max(0.0);
                    finish(&mut channels[k], fits[k], (la, ld), s, rss, s.n as f64, rss);
                } else if fits[k] != Fit::None {
                    channels[k].reason = Some("singular normal equations".into());
                }
            }
        }
        Method::Robust => {
            for k in 0..3 {
                if let Some(start) = starts[k] {
                    robust_channel(&rows(k), &[], fits[k], start, &mut channels[k], t);
                } else if fits[k] != Fit::None {
                    channels[k].reason = Some("singular normal equations".into());
                }
            }
        }
    }
    assemble(channels, pixels, opt)
}

/// The sums (per channel) and the usable pixels of `spans`, one pixel at a time.
pub(super) fn accumulate_one_by_one(
    inp: &PackedInput<'_>,
    opt: &EstimateOptions,
    spans: std::ops::Range<usize>,
) -> ([Sums; 3], usize) {
    let mut s = [Sums::default(); 3];
    let mut usable = 0usize;
    for i in spans.flat_map(|j| inp.span(j)) {
        let Some(px) = inp.usable(opt, i) else { continue };
        usable += 1;
        for (k, sk) in s.iter_mut().enumerate() {
            if let Some(r) = px.row(k, opt) {
                sk.push_unweighted(r);
            }
        }
    }
    (s, usable)
}

/// The static surface of an estimator input as `capture_surface.comp` packs it (tests and the
/// C ABI use it to compare the two paths); radiance and sun shadow are taken as they are.
pub fn pack_surface(inp: &EstimateInput<'_>) -> Vec<[f32; 8]> {
    (0..inp.albedo.len())
        .map(|i| {
            if !foreground(inp, i) {
                return [0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0];
            }
            let n = glam::Vec3::from(inp.normal[i]).normalize();
            let (r, c) = (inp.albedo[i], inp.sky_visibility[i].clamp(0.0, 1.0));
            [r[0], r[1], r[2], c, n.x, n.y, n.z, 0.0]
        })
        .collect()
}
