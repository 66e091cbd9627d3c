//! How far the light moves when the photo's 8-bit codes could have rounded otherwise.
//!
//! A code stands for every radiance that rounds to it, and in a flat region (a plain
//! material, a path tracer's noise under half a step) every pixel shares one rounding: the
//! error does not average out over the region's pixels, and the bootstrap over tiles never
//! sees it (every tile has the same code). Where a channel's Ld rests on the difference of two
//! such codes (a material in sun and in shade), half a step of either moves it by a share of
//! that difference, and the fitted curve carries the move into every term. On the path-traced
//! fence at evening through a filmic curve, with the twin's colours off 15 %, the lawn's green
//! sat at one code in shade and one in sun; Ld's green came out 10.8 % off with `ok` (its
//! standard error 0.7 %), and draws of the rounding move it 5.9 %.
//!
//! Each draw moves every (channel, code) pair by its own offset, uniform within half a step,
//! and fits the curve and the light again, robustly, on at most `ROUNDING_SAMPLES` of each
//! channel. Textured or noisy regions spread over many codes, whose offsets average out: there
//! the spread is small, as their error is. The spread is reported beside the tiles' (`ResponseSpread::rounding`)
//! and joins the light's standard errors with it (`ResponseSpread::total`).

use super::spread::{RoundingSpread, TermSpread};
use super::{prepare, robust_fit, Prepared, ResponseSample, BASIS, SINGLE};
use crate::rng::Lcg;

/// Draws of the rounding.
pub const ROUNDING_DRAWS: usize = 16;

/// The step of 8-bit codes.
const STEP: f64 = 1.0 / 255.0;

/// The draws are made on at most this many samples of each channel (a seeded draw of them):
/// each draw is a whole robust fit, and the rounding's effect does not shrink with the pixels'
/// count.
pub const ROUNDING_SAMPLES: usize = 1 << 12;

/// The rounding's spread of the one-photo fit to `samples` (`fit_response`'s), or None where
/// a code lies off the 8-bit grid (16-bit photos: their rounding is 256 times finer). Where the
/// curve cannot be fitted to the subsample the spread is infinite (unmeasured: the estimate
/// says `uncertain`), never silently none. Each draw is the whole robust fit again: its
/// weights move with the codes (kept fixed, the fence's green Ld above moved 1.6 %, refitted
/// 6.0 %, in 32 draws on all its samples: which pixels the biweight keeps is part of the
/// rounding's effect).
pub fn rounding_spread(samples: &[ResponseSample], draws: usize) -> Option<RoundingSpread> {
    let on_grid = |c: f32| {
        let k = (c as f64 / STEP).round();
        ((c as f64 - k * STEP).abs() <= 1e-3 * STEP && (0.0..=255.0).contains(&k)).then_some(k as usize)
    };
    // Each channel's own share, drawn at random (a stride through raster order can follow a
    // thin region's columns), before the basis is evaluated: the cost does not grow with the
    // photo.
    let mut count = [0usize; 3];
    samples.iter().filter(|s| s.channel <= 2).for_each(|s| count[s.channel] += 1);
    let keep: [f64; 3] = count.map(|n| (ROUNDING_SAMPLES as f64 / n.max(1) as f64).min(1.0));
    let mut pick = Lcg(0x5a3c_96e1);
    let drawn: Vec<ResponseSample> =
        samples.iter().filter(|s| s.channel <= 2 && pick.next() < keep[s.channel]).copied().collect();
    let samples = prepare(drawn, 0);
    let sub: Vec<(&Prepared, usize)> =
        samples.iter().map(|s| on_grid(s.code).map(|k| (s, k))).collect::<Option<_>>()?;
    let mut seen = vec![false; 3 * 256];
    sub.iter().for_each(|&(s, k)| seen[256 * s.block + k] = true);
    let codes = seen.iter().filter(|&&s| s).count();
    // The codes moved by `offsets` (one per channel and code).
    let at = |offsets: &[f64]| -> Vec<Prepared> {
        sub.iter()
            .map(|&(s, k)| {
                let code = (k as f64 * STEP + offsets[256 * s.block + k]).clamp(0.0, 1.0);
                Prepared { m: BASIS.map(|b| b.eval(code)), code: code as f32, ..*s }
            })
            .collect()
    };
    let Ok((base, _)) = robust_fit(&samples, 3, SINGLE) else {
        return Some(RoundingSpread { la: [f64::INFINITY; 3], ld: [f64::INFINITY; 3], draws: 0, codes });
    };
    let mut rng = Lcg(0x0dd5_eed5);
    let base = base.photo(0);
    let mut spread = TermSpread::new(base.la, base.ld);
    for _ in 0..draws {
        // Every (channel, code) pair draws its offset, present or not: a draw does not depend
        // on which codes the photo has.
        let offsets: Vec<f64> = (0..3 * 256).map(|_| (rng.next() - 0.5) * STEP).collect();
        if let Ok((f, _)) = robust_fit(&at(&offsets), 3, SINGLE) {
            let f = f.photo(0);
            spread.add(f.la, f.ld);
        }
    }
    let (la, ld) = spread.sd();
    Some(RoundingSpread { la, ld, draws: spread.draws, codes })
}
