//! The packed path's pixel loop eight pixels at a time, on x86-64 CPUs with AVX2, FMA and
//! POPCNT (detected at run time; `accumulate` answers `None` elsewhere and `estimate_packed` keeps
//! its one-pixel loop).
//!
//! Why: the one-pixel loop ran at 24-42 % of a streaming read of the same bytes, bound by its
//! per-pixel work (17 finiteness tests, clamps, conversions, 18 f64 sums), not by memory
//! (issue 19). Here the work of eight pixels is one instruction each: the capture's
//! array-of-structures layout is transposed in registers (eight surfaces, eight radiances and
//! eight bounce texels per block), the usable-pixel rule and the model rows are lane masks, and
//! the sums stay exact products of f32 in f64 (FMA of f32 values converted to f64: the product
//! of two 24-bit mantissas fits f64's 53, so FMA and a multiply then an add agree).
//!
//! Same rule and rows as `PackedInput::usable` and `Pixel::row`, operation for operation in
//! f32 (no contraction into FMA there), so every count is the one-pixel loop's; the sums differ
//! only in the order of their additions (each of four lanes sums every fourth pixel's
//! product, the lanes added at the end; the unit test checks them to the bit against the
//! one-pixel loop's rows summed in that order). A span's last pixels (fewer than eight) are a
//! block padded with background, so a pixel's lane depends only on its place in its span: on
//! one thread, reading rows of a width that is a multiple of 4 in place, or the same rows
//! packed together, sums in the same order (`tests/frame_loop.rs`, width 64).

use super::input::PackedInput;
use super::sums::Sums;
use super::EstimateOptions;

/// The sums of the pixels of `spans` (per channel) and the count of usable pixels, or `None`
/// where this CPU lacks AVX2, FMA or POPCNT.
pub(super) fn accumulate(
    inp: &PackedInput<'_>,
    opt: &EstimateOptions,
    spans: std::ops::Range<usize>,
) -> Option<([Sums; 3], usize)> {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::is_x86_feature_detected as has;
        if has!("avx2") && has!("fma") && has!("popcnt") {
            // SAFETY: the CPU has AVX2, FMA and POPCNT (detected just above), all that
            // `accumulate_avx2` needs.
            return Some(unsafe { avx2::accumulate_avx2(inp, opt, spans) });
        }
    }
    let _ = (inp, opt, spans);
    None
}

#[cfg(target_arch = "x86_64")]
pub(super) mod avx2 {
    use super::super::input::PackedInput;
    use super::super::sums::Sums;
    use super::super::{EstimateOptions, SKYLIT_MIN, SUNLIT_MIN};
    use crate::model::INV_PI;
    use std::arch::x86_64::*;

    /// Eight consecutive f32 as one register.
    #[inline]
    #[target_feature(enable = "avx2,fma,popcnt")]
    pub(in crate::estimator) fn load8(x: &[f32; 8]) -> __m256 {
        // SAFETY: `x` is 32 readable bytes; an unaligned load has no alignment requirement.
        unsafe { _mm256_loadu_ps(x.as_ptr()) }
    }

    /// Four consecutive f32 as one half register.
    #[inline]
    #[target_feature(enable = "avx2,fma,popcnt")]
    fn load4(x: &[f32; 4]) -> __m128 {
        // SAFETY: `x` is 16 readable bytes; an unaligned load has no alignment requirement.
        unsafe { _mm_loadu_ps(x.as_ptr()) }
    }

    /// Rows r[0..8] of eight f32 as columns: out[j] holds r[0][j], ..., r[7][j].
    #[inline]
    #[target_feature(enable = "avx2,fma,popcnt")]
    fn transpose8(r: [__m256; 8]) -> [__m256; 8] {
        let t: [__m256; 8] = [
            _mm256_unpacklo_ps(r[0], r[1]),
            _mm256_unpackhi_ps(r[0], r[1]),
            _mm256_unpacklo_ps(r[2], r[3]),
            _mm256_unpackhi_ps(r[2], r[3]),
            _mm256_unpacklo_ps(r[4], r[5]),
            _mm256_unpackhi_ps(r[4], r[5]),
            _mm256_unpacklo_ps(r[6], r[7]),
            _mm256_unpackhi_ps(r[6], r[7]),
        ];
        // Per 128-bit half: columns 0-3 of rows 0-3 (and of rows 4-7), then the halves joined.
        let u: [__m256; 8] = [
            _mm256_shuffle_ps::<0x44>(t[0], t[2]),
            _mm256_shuffle_ps::<0xEE>(t[0], t[2]),
            _mm256_shuffle_ps::<0x44>(t[1], t[3]),
            _mm256_shuffle_ps::<0xEE>(t[1], t[3]),
            _mm256_shuffle_ps::<0x44>(t[4], t[6]),
            _mm256_shuffle_ps::<0xEE>(t[4], t[6]),
            _mm256_shuffle_ps::<0x44>(t[5], t[7]),
            _mm256_shuffle_ps::<0xEE>(t[5], t[7]),
        ];
        [
            _mm256_permute2f128_ps::<0x20>(u[0], u[4]),
            _mm256_permute2f128_ps::<0x20>(u[1], u[5]),
            _mm256_permute2f128_ps::<0x20>(u[2], u[6]),
            _mm256_permute2f128_ps::<0x20>(u[3], u[7]),
            _mm256_permute2f128_ps::<0x31>(u[0], u[4]),
            _mm256_permute2f128_ps::<0x31>(u[1], u[5]),
            _mm256_permute2f128_ps::<0x31>(u[2], u[6]),
            _mm256_permute2f128_ps::<0x31>(u[3], u[7]),
        ]
    }

    /// Eight RGBA texels as three registers R, G, B (pixel j in lane j).
    #[inline]
    #[target_feature(enable = "avx2,fma,popcnt")]
    fn transpose_rgb(p: &[[f32; 4]; 8]) -> [__m256; 3] {
        // m[j] = [p[j] | p[j + 4]]: after a 4x4 transpose within each half, lane j is pixel j.
        let m: [__m256; 4] = std::array::from_fn(|j| _mm256_set_m128(load4(&p[j + 4]), load4(&p[j])));
        let (t0, t1) = (_mm256_unpacklo_ps(m[0], m[1]), _mm256_unpackhi_ps(m[0], m[1]));
        let (t2, t3) = (_mm256_unpacklo_ps(m[2], m[3]), _mm256_unpackhi_ps(m[2], m[3]));
        [_mm256_shuffle_ps::<0x44>(t0, t2), _mm256_shuffle_ps::<0xEE>(t0, t2), _mm256_shuffle_ps::<0x44>(t1, t3)]
    }

    /// One thread's lane sums: per channel aa, ab, bb, ay, by, yy in four f64 lanes each, and
    /// the counts.
    struct Lanes {
        sums: [[__m256d; 6]; 3],
        n: [usize; 3],
        sunlit: [usize; 3],
        skylit: [usize; 3],
        usable: usize,
    }

    /// Lanes set in a mask.
    #[inline]
    #[target_feature(enable = "avx2,fma,popcnt")]
    fn count(m: __m256) -> usize {
        _mm256_movemask_ps(m).count_ones() as usize
    }

    /// The loop-invariant inputs of a block (the slice path's lanes use them too).
    pub(in crate::estimator) struct Consts {
        pub(in crate::estimator) l: [__m256; 3],
        pub(in crate::estimator) sun_up: bool,
        pub(in crate::estimator) floor: __m256,
        pub(in crate::estimator) clip: Option<__m256>,
        pub(in crate::estimator) sunlit_min: __m256,
        pub(in crate::estimator) skylit_min: __m256,
    }

    impl Consts {
        /// Towards the sun `l` (unit), whether it is up, and the options' thresholds.
        #[inline]
        #[target_feature(enable = "avx2,fma,popcnt")]
        pub(in crate::estimator) fn new(l: [f32; 3], sun_up: bool, opt: &EstimateOptions) -> Consts {
            Consts {
                l: l.map(|x| _mm256_set1_ps(x)),
                sun_up,
                floor: _mm256_set1_ps(opt.albedo_floor),
                clip: opt.clip_level.map(|x| _mm256_set1_ps(x)),
                sunlit_min: _mm256_set1_ps(SUNLIT_MIN),
                skylit_min: _mm256_set1_ps(SKYLIT_MIN),
            }
        }
    }

    /// Four pixels' rows into the normal equations' lane sums aa, ab, bb, ay, by, yy.
    #[inline]
    #[target_feature(enable = "avx2,fma,popcnt")]
    pub(in crate::estimator) fn normal_sums(s: &mut [__m256d; 6], a: __m256d, b: __m256d, y: __m256d) {
        s[0] = _mm256_fmadd_pd(a, a, s[0]);
        s[1] = _mm256_fmadd_pd(a, b, s[1]);
        s[2] = _mm256_fmadd_pd(b, b, s[2]);
        s[3] = _mm256_fmadd_pd(a, y, s[3]);
        s[4] = _mm256_fmadd_pd(b, y, s[4]);
        s[5] = _mm256_fmadd_pd(y, y, s[5]);
    }

    /// The lanes whose values are all finite (`Texel::finite`): v - v is 0 for a finite v and
    /// NaN otherwise, and a sum with a NaN in it is NaN. `values`: albedo, c, normal, s,
    /// radiance; `bounce`: b_sky and b_sun where there is bounce light.
    #[inline]
    #[target_feature(enable = "avx2,fma,popcnt")]
    pub(in crate::estimator) fn finite(values: [__m256; 11], bounce: Option<([__m256; 3], [__m256; 3])>) -> __m256 {
        let d = |v: __m256| _mm256_sub_ps(v, v);
        let [r0, r1, r2, c, n0, n1, n2, s, y0, y1, y2] = values;
        let mut z = _mm256_add_ps(_mm256_add_ps(d(r0), d(r1)), _mm256_add_ps(d(r2), d(c)));
        z = _mm256_add_ps(z, _mm256_add_ps(_mm256_add_ps(d(n0), d(n1)), _mm256_add_ps(d(n2), d(s))));
        z = _mm256_add_ps(z, _mm256_add_ps(_mm256_add_ps(d(y0), d(y1)), d(y2)));
        if let Some((b_sky, b_sun)) = bounce {
            let sky = _mm256_add_ps(_mm256_add_ps(d(b_sky[0]), d(b_sky[1])), d(b_sky[2]));
            let sun = _mm256_add_ps(_mm256_add_ps(d(b_sun[0]), d(b_sun[1])), d(b_sun[2]));
            z = _mm256_add_ps(z, _mm256_add_ps(sky, sun));
        }
        _mm256_cmp_ps::<_CMP_ORD_Q>(z, z)
    }

    /// Eight pixels into the lane sums: `surface`, `radiance` and `bounce` (b_sky then b_sun
    /// per pixel; zeros without bounce light) as stored, `s` the sun shadow.
    #[inline]
    #[target_feature(enable = "avx2,fma,popcnt")]
    fn block(
        acc: &mut Lanes,
        k: &Consts,
        surface: &[[f32; 8]; 8],
        radiance: &[[f32; 4]; 8],
        bounce: Option<&[[f32; 8]; 8]>,
        s: &[f32; 8],
    ) {
        let zero = _mm256_setzero_ps();
        let one = _mm256_set1_ps(1.0);
        // [rho.r, rho.g, rho.b, c, n.x, n.y, n.z, 0] per pixel, as eight registers.
        let [r0, r1, r2, c, n0, n1, n2, _] = transpose8(std::array::from_fn(|q| load8(&surface[q])));
        let [y0, y1, y2] = transpose_rgb(radiance);
        let s = load8(s);
        let (b_sky, b_sun) = match bounce {
            Some(b) => {
                let [a0, a1, a2, _, b0, b1, b2, _] = transpose8(std::array::from_fn(|q| load8(&b[q])));
                ([a0, a1, a2], [b0, b1, b2])
            }
            None => ([zero; 3], [zero; 3]),
        };
        // Usable (`Texel::usable`): finite, foreground (c >= 0), below the clip level if any.
        let finite = finite([r0, r1, r2, c, n0, n1, n2, s, y0, y1, y2], bounce.map(|_| (b_sky, b_sun)));
        let mut usable = _mm256_and_ps(finite, _mm256_cmp_ps::<_CMP_GE_OQ>(c, zero));
        if let Some(clip) = k.clip {
            let below = |y| _mm256_cmp_ps::<_CMP_LT_OQ>(y, clip);
            usable = _mm256_and_ps(usable, _mm256_and_ps(_mm256_and_ps(below(y0), below(y1)), below(y2)));
        }
        acc.usable += count(usable);
        // `Texel::pixel`: c and s clamped, the sun term (and sunlight's bounce) 0 with the sun
        // down; `model::cos_incidence_unit` as (n.x l.x + n.y l.y) + n.z l.z, as there.
        let clamp01 = |v| _mm256_min_ps(_mm256_max_ps(v, zero), one);
        let c = clamp01(c);
        let (sun, b_sun) = if k.sun_up {
            let dot = _mm256_add_ps(
                _mm256_add_ps(_mm256_mul_ps(n0, k.l[0]), _mm256_mul_ps(n1, k.l[1])),
                _mm256_mul_ps(n2, k.l[2]),
            );
            (_mm256_mul_ps(clamp01(s), _mm256_max_ps(dot, zero)), b_sun)
        } else {
            (zero, [zero; 3])
        };
        let inv_pi = _mm256_set1_ps(INV_PI);
        let lit = _mm256_cmp_ps::<_CMP_GT_OQ>(sun, k.sunlit_min);
        for (ch, (rho, y)) in [(r0, y0), (r1, y1), (r2, y2)].into_iter().enumerate() {
            // `Pixel::row`: none where rho < the albedo floor; the columns as `model::columns`.
            let row = _mm256_and_ps(usable, _mm256_cmp_ps::<_CMP_NLT_UQ>(rho, k.floor));
            let w = _mm256_mul_ps(rho, inv_pi);
            // Zero outside the rows (and_ps: a NaN of an unusable pixel is cleared too).
            let a = _mm256_and_ps(row, _mm256_mul_ps(w, _mm256_add_ps(c, b_sky[ch])));
            let b = _mm256_and_ps(row, _mm256_mul_ps(w, _mm256_add_ps(sun, b_sun[ch])));
            let y = _mm256_and_ps(row, y);
            acc.n[ch] += count(row);
            acc.sunlit[ch] += count(_mm256_and_ps(row, lit));
            acc.skylit[ch] += count(_mm256_cmp_ps::<_CMP_GT_OQ>(a, k.skylit_min));
            let s = &mut acc.sums[ch];
            let lo = |v| _mm256_cvtps_pd(_mm256_castps256_ps128(v));
            let hi = |v| _mm256_cvtps_pd(_mm256_extractf128_ps::<1>(v));
            for (a, b, y) in [(lo(a), lo(b), lo(y)), (hi(a), hi(b), hi(y))] {
                normal_sums(s, a, b, y);
            }
        }
    }

    /// A background pixel (c < 0), which pads a span's last block.
    const PAD_SURFACE: [f32; 8] = [0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0];

    /// Eight rows from `i` on.
    #[inline]
    fn eight<T>(v: &[T], i: usize) -> &[T; 8] {
        v[i..i + 8].try_into().expect("eight")
    }

    /// `accumulate` on a CPU with AVX2, FMA and POPCNT.
    #[target_feature(enable = "avx2,fma,popcnt")]
    pub(super) fn accumulate_avx2(
        inp: &PackedInput<'_>,
        opt: &EstimateOptions,
        spans: std::ops::Range<usize>,
    ) -> ([Sums; 3], usize) {
        let k = Consts::new(inp.sun_direction, inp.sun_up, opt);
        let mut acc =
            Lanes { sums: [[_mm256_setzero_pd(); 6]; 3], n: [0; 3], sunlit: [0; 3], skylit: [0; 3], usable: 0 };
        // b_sky and b_sun of a pixel are two consecutive RGBA texels: one row of eight.
        let bounce: Option<&[[f32; 8]]> = inp.terms.map(|b| b.as_flattened().as_chunks::<8>().0);
        for j in spans {
            let span = inp.span(j);
            let mut i = span.start;
            // Whole blocks in place.
            while i + 8 <= span.end {
                let (surface, radiance, s) = (eight(inp.surface, i), eight(inp.radiance, i), eight(inp.sun_shadow, i));
                block(&mut acc, &k, surface, radiance, bounce.map(|b| eight(b, i)), s);
                i += 8;
            }
            // The span's last pixels, padded with background.
            let m = span.end - i;
            if m > 0 {
                let mut surface = [PAD_SURFACE; 8];
                let (mut radiance, mut s, mut b) = ([[0.0f32; 4]; 8], [0.0f32; 8], [[0.0f32; 8]; 8]);
                surface[..m].copy_from_slice(&inp.surface[i..span.end]);
                radiance[..m].copy_from_slice(&inp.radiance[i..span.end]);
                s[..m].copy_from_slice(&inp.sun_shadow[i..span.end]);
                if let Some(bounce) = bounce {
                    b[..m].copy_from_slice(&bounce[i..span.end]);
                }
                block(&mut acc, &k, &surface, &radiance, bounce.map(|_| &b), &s);
            }
        }
        let sums = std::array::from_fn(|ch| {
            let lanes = acc.sums[ch].map(|v| {
                let mut x = [0.0f64; 4];
                // SAFETY: `x` is 32 writable bytes; an unaligned store has no alignment
                // requirement.
                unsafe { _mm256_storeu_pd(x.as_mut_ptr(), v) };
                (x[0] + x[1]) + (x[2] + x[3])
            });
            Sums {
                aa: lanes[0],
                ab: lanes[1],
                bb: lanes[2],
                ay: lanes[3],
                by: lanes[4],
                yy: lanes[5],
                wsum: acc.n[ch] as f64,
                n: acc.n[ch],
                sunlit: acc.sunlit[ch],
                skylit: acc.skylit[ch],
            }
        });
        (sums, acc.usable)
    }
}

#[cfg(test)]
mod tests {
    use super::super::packed::accumulate_one_by_one;
    use super::super::test_values::{exact_factor, uniform};
    use super::super::{SKYLIT_MIN, SUNLIT_MIN};
    use super::*;

    /// A capture with the cases of the usable-pixel rule and the rows: background (c < 0) and
    /// c exactly 0 or -0 (fully occluded: usable), NaN and infinities in each stored value,
    /// c and s outside [0, 1], albedo below and exactly at the floor in one channel, radiance
    /// at the clip level, normals facing away from the sun, negative bounce light, a sky column
    /// and a sun term exactly on their thresholds.
    struct Capture {
        surface: Vec<[f32; 8]>,
        radiance: Vec<[f32; 4]>,
        sun_shadow: Vec<f32>,
        terms: Vec<[f32; 4]>,
    }

    fn capture(n: usize) -> Capture {
        let mut u = uniform(0x9e37_79b9_7f4a_7c15);
        let mut c = Capture { surface: vec![], radiance: vec![], sun_shadow: vec![], terms: vec![] };
        let bad = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY];
        // Values on the thresholds under the test's sun: a sky column of exactly `SKYLIT_MIN`, a
        // sun term of exactly `SUNLIT_MIN`.
        let l = glam::Vec3::new(0.3, 0.8, -0.2).normalize().to_array();
        let skylit_c = exact_factor(0.5 * crate::model::INV_PI, SKYLIT_MIN);
        let sunlit_s = exact_factor(crate::model::cos_incidence_unit([0.0, 1.0, 0.0], l), SUNLIT_MIN);
        for i in 0..n {
            let nrm = glam::Vec3::new(u() - 0.5, u() - 0.3, u() - 0.5).normalize();
            let mut p = [u(), u(), u(), u() * 1.2 - 0.1, nrm.x, nrm.y, nrm.z, 0.0];
            let mut r = [u() * 0.5, u() * 0.5, u() * 0.5, 1.0];
            let mut s = u() * 1.2 - 0.1;
            let mut b = [[u() * 0.1, u() * 0.1, u() * 0.1, 0.0], [u() * 0.1, u() * 0.1, u() * 0.1, 0.0]];
            let (j, x) = (i / 31, bad[(i / 31) % 3]);
            match i % 31 {
                0 => p[3] = -1.0, // background
                1 => p[j % 7] = x,
                2 => r[j % 3] = x,
                3 => s = x,
                4 => b[j % 2][j % 3] = x,
                5 => p[j % 3] = 0.01, // below the albedo floor in one channel
                6 => p[j % 3] = 0.02, // exactly at it (`EstimateOptions::default`)
                7 => r[j % 3] = 0.45, // at or above the clip level
                8 => p[7] = x,        // the pad and A are not read
                9 => r[3] = x,
                10 => b[j % 2][3] = x,
                11 => p[3] = 0.0,
                12 => p[3] = -0.0,
                13 => b[j % 2][j % 3] = -0.05,
                14 => (p, b[0]) = ([0.5, 0.5, 0.5, skylit_c, nrm.x, nrm.y, nrm.z, 0.0], [0.0; 4]),
                15 => (p[4], p[5], p[6], s) = (0.0, 1.0, 0.0, sunlit_s),
                _ => {}
            }
            c.surface.push(p);
            c.radiance.push(r);
            c.sun_shadow.push(s);
            c.terms.extend(b);
        }
        c
    }

    /// The one-pixel loop's rows summed in the lanes' order: pixel q of a span into lane q % 4
    /// (a block's pixels 0-3, then 4-7, into lanes 0-3), the lanes added as (0 + 1) + (2 + 3).
    fn lane_ordered(inp: &PackedInput<'_>, opt: &EstimateOptions) -> [[f64; 6]; 3] {
        let mut lanes = [[[0.0f64; 4]; 6]; 3];
        for j in 0..inp.spans().2 {
            let span = inp.span(j);
            for (q, i) in span.clone().enumerate() {
                let Some(px) = inp.usable(opt, i) else { continue };
                for (k, l) in lanes.iter_mut().enumerate() {
                    if let Some(r) = px.row(k, opt) {
                        let (a, b, y) = (r.a as f64, r.b as f64, r.y as f64);
                        for (sum, v) in l.iter_mut().zip([a * a, a * b, b * b, a * y, b * y, y * y]) {
                            sum[q % 4] += v;
                        }
                    }
                }
            }
        }
        lanes.map(|l| l.map(|x| (x[0] + x[1]) + (x[2] + x[3])))
    }

    fn assert_same(inp: &PackedInput<'_>, opt: &EstimateOptions, what: &str) -> ([Sums; 3], usize) {
        let spans = 0..inp.spans().2;
        let a = accumulate(inp, opt, spans.clone()).expect("detected by the caller");
        let b = accumulate_one_by_one(inp, opt, spans);
        assert_eq!(a.1, b.1, "{what}: usable pixels");
        let ordered = lane_ordered(inp, opt);
        for (k, ((x, y), ordered)) in a.0.iter().zip(&b.0).zip(&ordered).enumerate() {
            assert_eq!((x.n, x.sunlit, x.skylit, x.wsum), (y.n, y.sunlit, y.skylit, y.wsum), "{what}: counts, {k}");
            // Only the order of the additions differs from the one-pixel loop: in that order,
            // the sums are the same to the bit.
            let got = [x.aa, x.ab, x.bb, x.ay, x.by, x.yy];
            assert_eq!(got.map(f64::to_bits), ordered.map(f64::to_bits), "{what}: channel {k}: {got:?}");
            let want = [y.aa, y.ab, y.bb, y.ay, y.by, y.yy];
            for (p, q) in got.into_iter().zip(want) {
                assert!((p - q).abs() <= 1e-9 * p.abs().max(q.abs()), "{what}: channel {k}: {p} vs {q}");
            }
        }
        b
    }

    #[test]
    fn eight_lanes_count_and_sum_what_one_pixel_at_a_time_does() {
        let cap = capture(3001);
        let plain = PackedInput {
            surface: &cap.surface,
            radiance: &cap.radiance,
            sun_shadow: &cap.sun_shadow,
            sun_direction: [0.0, 1.0, 0.0],
            sun_up: true,
            width: 0,
            row_step: 1,
            terms: None,
        };
        if accumulate(&plain, &EstimateOptions::default(), 0..1).is_none() {
            println!("this CPU lacks AVX2, FMA or POPCNT: the lanes are not used, nothing to compare");
            return;
        }
        let l = glam::Vec3::new(0.3, 0.8, -0.2).normalize().to_array();
        let mut checked = 0;
        for bounce in [None, Some(&cap.terms[..])] {
            for sun_up in [true, false] {
                for clip_level in [None, Some(0.45)] {
                    // Every row at once, then rows of widths 33-40 (a span is a row when rows
                    // are skipped): tails of every length 0-7.
                    for (width, row_step) in [(0, 1)].into_iter().chain((33..=40).map(|w| (w, 2))) {
                        let inp = PackedInput { sun_direction: l, sun_up, width, row_step, terms: bounce, ..plain };
                        let opt = EstimateOptions { clip_level, ..Default::default() };
                        let what = format!(
                            "bounce {}, sun up {sun_up}, clip {clip_level:?}, width {width}, step {row_step}",
                            bounce.is_some()
                        );
                        let b = assert_same(&inp, &opt, &what);
                        // The cases occur: some pixels are refused, most are not.
                        assert!(b.1 > 0 && b.1 < inp.len(), "{what}");
                        assert!(b.0.iter().all(|s| s.n > 0 && s.n < b.1 && (s.sunlit > 0) == sun_up), "{what}");
                        checked += 1;
                    }
                }
            }
        }
        assert_eq!(checked, 72);
        // Options and directions no caller should pass, handled as the one-pixel loop does: a
        // NaN floor (no row refused) or clip level (every pixel clipped), a NaN sun.
        for (floor, clip, sun) in [
            (f32::NAN, None, l),
            (0.02, Some(f32::NAN), l),
            (0.02, None, [f32::NAN, 1.0, 0.0]),
            (0.02, Some(f32::INFINITY), [0.0, -1.0, 0.0]),
        ] {
            let inp = PackedInput { sun_direction: sun, terms: Some(&cap.terms[..]), ..plain };
            let opt = EstimateOptions { albedo_floor: floor, clip_level: clip, ..Default::default() };
            assert_same(&inp, &opt, &format!("floor {floor}, clip {clip:?}, sun {sun:?}"));
        }
    }
}
