//! The slice pass (`slice_pass`) eight pixels at a time, on x86-64 CPUs with AVX2, FMA and
//! POPCNT (detected at run time; `accumulate` answers `None` elsewhere and the pass reads one
//! pixel at a time, `slice_pass::one_by_one`).
//!
//! Same rule and rows as `Ctx::usable` and `Pixel::row`, operation for operation in f32, so
//! every count is the one-pixel loop's; the sums differ in the order of their additions and in
//! the shifted y' = y - p a - q b, an f64 of 53 bits: y' (two FMAs) and its products a y',
//! b y', y' y', o y' (one FMA each) are rounded once where the one-pixel loop rounds a product
//! and an add (the products of two f32, a a, a b, ..., are exact either way). Each texture's eight texels are
//! read as they lie (three-channel textures de-interleaved in registers: two blends and a
//! permute a channel).
//!
//! The confidence checks want the sums split by where a pixel falls (`Key`: jackknife tile,
//! normal orientation, shadow side, near a shadow edge). Summing every pixel into its part one by
//! one would scatter; instead a pixel goes to one of 512 buckets (tile x category, `BUCKETS`),
//! consecutive pixels of one bucket are summed in registers (a run), and a run is added to its
//! bucket when the bucket changes: at tile borders and shadow edges, a few times a row. `Parts`
//! are the buckets' marginals; the pixels near a shadow edge are summed once more on their own.

use super::input::Ctx;
use super::slice_sums::Raw;

/// The sums of rows `rows` (in units of `step`) y shifted by `shift`, or `None` where this CPU
/// lacks AVX2, FMA or POPCNT.
pub(super) fn accumulate(
    ctx: &Ctx<'_>,
    shift: &[(f64, f64); 3],
    rows: std::ops::Range<usize>,
    step: usize,
) -> Option<Raw> {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::is_x86_feature_detected as has;
        if has!("avx2") && has!("fma") && has!("popcnt") {
            // SAFETY: the CPU has AVX2, FMA and POPCNT (detected just above), all that
            // `accumulate_avx2` needs.
            return Some(unsafe { avx2::accumulate_avx2(ctx, shift, rows, step) });
        }
    }
    let _ = (ctx, shift, rows, step);
    None
}

/// `edges::shadow_edges`'s side of each pixel (0 background, 1 lit: s >= 0.5, 2 not lit),
/// eight pixels at a time, or `None` where this CPU lacks AVX2 (the normals' three channels
/// read one pixel at a time cost that function a third of its time).
/// Written into `out` (as long as the shortest of the three); false where not done.
pub(super) fn sides(normal: &[[f32; 3]], shadow: &[f32], out: &mut [u8]) -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::is_x86_feature_detected as has;
        if has!("avx2") && has!("fma") && has!("popcnt") {
            // SAFETY: the CPU has AVX2, FMA and POPCNT (detected just above), all that
            // `sides_avx2` needs.
            unsafe { avx2::sides_avx2(normal, shadow, out) };
            return true;
        }
    }
    let _ = (normal, shadow, out);
    false
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::super::input::Ctx;
    use super::super::lanes::avx2::{self as lanes, load8};
    use super::super::misfit::Occluded;
    use super::super::slice_sums::Raw;
    use super::super::sums::Sums;
    use super::super::JACKKNIFE_GRID;
    use crate::model::INV_PI;
    use std::arch::x86_64::*;

    /// Buckets: tile (`JACKKNIFE_GRID`^2) x category (8). Category 0: fully shaded (sun term 0,
    /// `Parts::shade`); 1-6: clearly sunlit (> `SUNLIT_MIN`), by the normal's dominant axis
    /// (`Parts::sunlit`); 7: the rest (in the tiles only). The pixels near a shadow edge
    /// (`Parts::edge`, not split) are summed a second time into a run of their own: as a third
    /// key of the buckets they made a run end four times at each shadow edge.
    const BUCKETS: usize = JACKKNIFE_GRID * JACKKNIFE_GRID * 8;

    /// Eight texels of a three-channel texture (24 f32 as stored) as three registers, lane j
    /// pixel j. The three loads hold [x0 y0 z0 x1 y1 z1 x2 y2], [z2 x3 y3 z3 x4 y4 z4 x5],
    /// [y5 z5 x6 y6 z6 x7 y7 z7]: each channel is blended from the three, then permuted.
    #[inline]
    #[target_feature(enable = "avx2,fma,popcnt")]
    fn deinterleave(v: &[f32; 24]) -> [__m256; 3] {
        let (a, b, c) = (
            load8(v[0..8].try_into().unwrap()),
            load8(v[8..16].try_into().unwrap()),
            load8(v[16..24].try_into().unwrap()),
        );
        let x = _mm256_blend_ps::<0x24>(_mm256_blend_ps::<0x92>(a, b), c);
        let y = _mm256_blend_ps::<0x49>(_mm256_blend_ps::<0x24>(a, b), c);
        let z = _mm256_blend_ps::<0x92>(_mm256_blend_ps::<0x49>(a, b), c);
        [
            _mm256_permutevar8x32_ps(x, _mm256_setr_epi32(0, 3, 6, 1, 4, 7, 2, 5)),
            _mm256_permutevar8x32_ps(y, _mm256_setr_epi32(1, 4, 7, 2, 5, 0, 3, 6)),
            _mm256_permutevar8x32_ps(z, _mm256_setr_epi32(2, 5, 0, 3, 6, 1, 4, 7)),
        ]
    }

    /// Eight flags as lanes of 0 or 1.
    #[inline]
    #[target_feature(enable = "avx2,fma,popcnt")]
    fn flags(f: &[bool; 8]) -> __m256i {
        _mm256_cvtepu8_epi32(_mm_cvtsi64_si128(i64::from_le_bytes(f.map(u8::from))))
    }

    /// The lanes set in `bits` as a mask.
    #[inline]
    #[target_feature(enable = "avx2,fma,popcnt")]
    fn mask_of(bits: u32) -> __m256 {
        let lane = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
        _mm256_castsi256_ps(_mm256_cmpeq_epi32(_mm256_and_si256(_mm256_set1_epi32(bits as i32), lane), lane))
    }

    /// The sum of four f64 lanes, as (0 + 2) + (1 + 3).
    #[inline]
    #[target_feature(enable = "avx2,fma,popcnt")]
    fn hsum(v: __m256d) -> f64 {
        let s = _mm_add_pd(_mm256_castpd256_pd128(v), _mm256_extractf128_pd::<1>(v));
        _mm_cvtsd_f64(_mm_add_sd(s, _mm_unpackhi_pd(s, s)))
    }

    /// The loop-invariant inputs: the packed path's, and each channel's shift (p, q), broadcast.
    struct Consts {
        rule: lanes::Consts,
        shift: [(__m256d, __m256d); 3],
    }

    /// Eight consecutive pixels of one image row, as stored (a row's last pixels padded with
    /// background: a zero normal).
    struct Block<'a> {
        albedo: &'a [f32; 24],
        normal: &'a [f32; 24],
        radiance: &'a [f32; 24],
        sun_shadow: &'a [f32; 8],
        sky_visibility: &'a [f32; 8],
        depth: Option<&'a [f32; 8]>,
        terms: Option<(&'a [f32; 24], &'a [f32; 24])>,
        /// Pixels dropped near shadow edges (`EstimateOptions::drop_shadow_edges`).
        dropped: Option<&'a [bool; 8]>,
        near_edge: &'a [bool; 8],
        /// Each pixel's jackknife tile times 8 (its first bucket).
        tile: __m256i,
    }

    /// A block's model rows: per channel the columns a, b, the observation y and the misfit
    /// column o, zero outside the channel's rows; the rows, the clearly sunlit lanes, the usable
    /// lanes, the lanes near a shadow edge and each lane's bucket.
    struct Rows {
        a: [__m256; 3],
        b: [__m256; 3],
        y: [__m256; 3],
        o: [__m256; 3],
        row: [__m256; 3],
        lit: __m256,
        usable: __m256,
        edge: __m256,
        bucket: __m256i,
    }

    /// `Ctx::usable`, `Pixel::row` and `Ctx::key` of eight pixels.
    #[inline]
    #[target_feature(enable = "avx2,fma,popcnt")]
    fn rows(k: &Consts, b: &Block<'_>) -> Rows {
        let zero = _mm256_setzero_ps();
        let one = _mm256_set1_ps(1.0);
        let [r0, r1, r2] = deinterleave(b.albedo);
        let [n0, n1, n2] = deinterleave(b.normal);
        let [y0, y1, y2] = deinterleave(b.radiance);
        let (s, c) = (load8(b.sun_shadow), load8(b.sky_visibility));
        let (b_sky, b_sun) = match b.terms {
            Some((sky, sun)) => (deinterleave(sky), deinterleave(sun)),
            None => ([zero; 3], [zero; 3]),
        };
        // Every value finite (`Texel::finite`), foreground (`input::foreground`: a normal with
        // a component != 0, a finite depth).
        let finite = lanes::finite([r0, r1, r2, c, n0, n1, n2, s, y0, y1, y2], b.terms.map(|_| (b_sky, b_sun)));
        let nz = |v| _mm256_cmp_ps::<_CMP_NEQ_UQ>(v, zero);
        let fg = _mm256_or_ps(_mm256_or_ps(nz(n0), nz(n1)), nz(n2));
        let mut usable = _mm256_and_ps(finite, fg);
        if let Some(depth) = b.depth {
            let dd = load8(depth);
            let dd = _mm256_sub_ps(dd, dd);
            usable = _mm256_and_ps(usable, _mm256_cmp_ps::<_CMP_ORD_Q>(dd, dd));
        }
        if let Some(clip) = k.rule.clip {
            let below = |y| _mm256_cmp_ps::<_CMP_LT_OQ>(y, clip);
            usable = _mm256_and_ps(usable, _mm256_and_ps(_mm256_and_ps(below(y0), below(y1)), below(y2)));
        }
        if let Some(dropped) = b.dropped {
            usable =
                _mm256_andnot_ps(_mm256_castsi256_ps(_mm256_sub_epi32(_mm256_setzero_si256(), flags(dropped))), usable);
        }
        // `Texel::pixel`: c and s clamped; `model::cos_incidence` (renormalised) as
        // ((n.x l.x + n.y l.y) + n.z l.z) / sqrt((n.x^2 + n.y^2) + n.z^2), max 0 (a NaN quotient
        // gives 0, as f32::max does); the sun term and sunlight's bounce 0 with the sun down.
        let clamp01 = |v| _mm256_min_ps(_mm256_max_ps(v, zero), one);
        let c = clamp01(c);
        let (sun, b_sun) = if k.rule.sun_up {
            let dot = _mm256_add_ps(
                _mm256_add_ps(_mm256_mul_ps(n0, k.rule.l[0]), _mm256_mul_ps(n1, k.rule.l[1])),
                _mm256_mul_ps(n2, k.rule.l[2]),
            );
            let len2 =
                _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(n0, n0), _mm256_mul_ps(n1, n1)), _mm256_mul_ps(n2, n2));
            let cos = _mm256_max_ps(_mm256_div_ps(dot, _mm256_sqrt_ps(len2)), zero);
            (_mm256_mul_ps(clamp01(s), cos), b_sun)
        } else {
            (zero, [zero; 3])
        };
        let lit = _mm256_cmp_ps::<_CMP_GT_OQ>(sun, k.rule.sunlit_min);
        // The bucket (`Key`): the normal's class (`input::normal_class`: the dominant axis,
        // ties to the lower, and its sign) and the category.
        let abs = |v| _mm256_andnot_ps(_mm256_set1_ps(-0.0), v);
        let (a0, a1, a2) = (abs(n0), abs(n1), abs(n2));
        let ax0 = _mm256_and_ps(_mm256_cmp_ps::<_CMP_GE_OQ>(a0, a1), _mm256_cmp_ps::<_CMP_GE_OQ>(a0, a2));
        let ax1 = _mm256_andnot_ps(ax0, _mm256_cmp_ps::<_CMP_GE_OQ>(a1, a2));
        let n_axis = _mm256_blendv_ps(_mm256_blendv_ps(n2, n1, ax1), n0, ax0);
        let neg = _mm256_cmp_ps::<_CMP_LT_OQ>(n_axis, zero);
        let int = |m: __m256| _mm256_castps_si256(m);
        // Masks are -1: axis = 2 + ax1 + 2 ax0, class = 2 axis - neg.
        let axis = _mm256_add_epi32(_mm256_set1_epi32(2), _mm256_add_epi32(int(ax1), _mm256_slli_epi32::<1>(int(ax0))));
        let class = _mm256_sub_epi32(_mm256_slli_epi32::<1>(axis), int(neg));
        let cat = _mm256_blendv_epi8(_mm256_set1_epi32(7), _mm256_add_epi32(class, _mm256_set1_epi32(1)), int(lit));
        let cat = _mm256_andnot_si256(int(_mm256_cmp_ps::<_CMP_EQ_OQ>(sun, zero)), cat);
        let bucket = _mm256_add_epi32(b.tile, cat);
        let edge = _mm256_castsi256_ps(_mm256_sub_epi32(_mm256_setzero_si256(), flags(b.near_edge)));
        let inv_pi = _mm256_set1_ps(INV_PI);
        let mut out =
            Rows { a: [zero; 3], b: [zero; 3], y: [zero; 3], o: [zero; 3], row: [zero; 3], lit, usable, edge, bucket };
        for (ch, (rho, y)) in [(r0, y0), (r1, y1), (r2, y2)].into_iter().enumerate() {
            // `Pixel::row`: none where rho < the albedo floor; the columns as `model::columns`,
            // the misfit column as `Pixel::occluded_column`.
            let row = _mm256_and_ps(usable, _mm256_cmp_ps::<_CMP_NLT_UQ>(rho, k.rule.floor));
            let w = _mm256_mul_ps(rho, inv_pi);
            out.a[ch] = _mm256_and_ps(row, _mm256_mul_ps(w, _mm256_add_ps(c, b_sky[ch])));
            out.b[ch] = _mm256_and_ps(row, _mm256_mul_ps(w, _mm256_add_ps(sun, b_sun[ch])));
            out.o[ch] = _mm256_and_ps(row, _mm256_mul_ps(w, _mm256_sub_ps(one, c)));
            out.y[ch] = _mm256_and_ps(row, y);
            out.row[ch] = row;
        }
        out
    }

    /// The sum of eight i32 lanes.
    #[inline]
    #[target_feature(enable = "avx2,fma,popcnt")]
    fn hsum_i32(v: __m256i) -> usize {
        let s = _mm_add_epi32(_mm256_castsi256_si128(v), _mm256_extracti128_si256::<1>(v));
        let s = _mm_add_epi32(s, _mm_shuffle_epi32::<0b01_00_11_10>(s));
        let s = _mm_add_epi32(s, _mm_shuffle_epi32::<0b10_11_00_01>(s));
        _mm_cvtsi128_si32(s) as u32 as usize
    }

    /// The current run's sums: per channel aa, ab, bb, ay', by', y'y' in four f64 lanes, and
    /// the counts n, sunlit, skylit in eight i32 lanes (a mask's -1 subtracted: one instruction
    /// a count, added up at the flush). Runs end with their row at the latest, so a lane counts
    /// at most an eighth of a row's pixels (2^31 of them would be a row of 750 GB).
    #[derive(Clone, Copy)]
    struct Run {
        sums: [[__m256d; 6]; 3],
        counts: [[__m256i; 3]; 3],
    }

    impl Run {
        #[inline]
        #[target_feature(enable = "avx2,fma,popcnt")]
        fn empty() -> Run {
            Run { sums: [[_mm256_setzero_pd(); 6]; 3], counts: [[_mm256_setzero_si256(); 3]; 3] }
        }
    }

    /// One thread's accumulators: the run and its bucket, the buckets, the pixels near a shadow
    /// edge (this row's run, and the rows before), the misfit column's sums (ao, bo, oo, oy' per
    /// channel, not split), the usable pixels.
    struct Acc {
        run: Run,
        bucket: i32,
        cells: Vec<[Sums; 3]>,
        edge: Run,
        edge_sums: [Sums; 3],
        occluded: [[__m256d; 4]; 3],
        usable: usize,
    }

    /// A run's lanes added up, per channel.
    #[inline]
    #[target_feature(enable = "avx2,fma,popcnt")]
    fn reduce(run: &Run) -> [Sums; 3] {
        std::array::from_fn(|ch| {
            let s = run.sums[ch].map(|v| hsum(v));
            let [n, sunlit, skylit] = run.counts[ch].map(|v| hsum_i32(v));
            Sums { aa: s[0], ab: s[1], bb: s[2], ay: s[3], by: s[4], yy: s[5], wsum: n as f64, n, sunlit, skylit }
        })
    }

    /// The lanes of `r` in `m` (None: all; the rows are zero outside the usable lanes) into
    /// `run`, and into the misfit sums where given.
    #[inline]
    #[target_feature(enable = "avx2,fma,popcnt")]
    fn add(run: &mut Run, mut occluded: Option<&mut [[__m256d; 4]; 3]>, k: &Consts, r: &Rows, m: Option<__m256>) {
        let and = |v: __m256| m.map_or(v, |m| _mm256_and_ps(v, m));
        for ch in 0..3 {
            let (a, b, y, o, row) = (and(r.a[ch]), and(r.b[ch]), and(r.y[ch]), and(r.o[ch]), and(r.row[ch]));
            let c = &mut run.counts[ch];
            let lanes = |v: __m256| _mm256_castps_si256(v);
            c[0] = _mm256_sub_epi32(c[0], lanes(row));
            c[1] = _mm256_sub_epi32(c[1], lanes(_mm256_and_ps(row, r.lit)));
            c[2] = _mm256_sub_epi32(c[2], lanes(_mm256_cmp_ps::<_CMP_GT_OQ>(a, k.rule.skylit_min)));
            let (p, q) = k.shift[ch];
            let s = &mut run.sums[ch];
            let lo = |v| _mm256_cvtps_pd(_mm256_castps256_ps128(v));
            let hi = |v| _mm256_cvtps_pd(_mm256_extractf128_ps::<1>(v));
            for (a, b, y, o) in [(lo(a), lo(b), lo(y), lo(o)), (hi(a), hi(b), hi(y), hi(o))] {
                // y' = y - p a - q b (zero outside the rows, as a, b and y are).
                let y = _mm256_fnmadd_pd(q, b, _mm256_fnmadd_pd(p, a, y));
                lanes::normal_sums(s, a, b, y);
                if let Some(occ) = occluded.as_deref_mut() {
                    let occ = &mut occ[ch];
                    occ[0] = _mm256_fmadd_pd(a, o, occ[0]);
                    occ[1] = _mm256_fmadd_pd(b, o, occ[1]);
                    occ[2] = _mm256_fmadd_pd(o, o, occ[2]);
                    occ[3] = _mm256_fmadd_pd(o, y, occ[3]);
                }
            }
        }
    }

    impl Acc {
        /// The run into its bucket; the run starts again empty.
        #[inline]
        #[target_feature(enable = "avx2,fma,popcnt")]
        fn flush(&mut self) {
            let cell = &mut self.cells[self.bucket as usize];
            cell.iter_mut().zip(reduce(&self.run)).for_each(|(sum, run)| sum.add(&run));
            self.run = Run::empty();
        }

        /// A row's end: its runs into their sums (a run then counts one row at most).
        #[inline]
        #[target_feature(enable = "avx2,fma,popcnt")]
        fn end_row(&mut self) {
            self.flush();
            self.edge_sums.iter_mut().zip(reduce(&self.edge)).for_each(|(sum, run)| sum.add(&run));
            self.edge = Run::empty();
        }

        /// A block's usable lanes into the runs of their buckets.
        #[inline]
        #[target_feature(enable = "avx2,fma,popcnt")]
        fn block(&mut self, k: &Consts, b: &Block<'_>) {
            let r = rows(k, b);
            let usable = _mm256_movemask_ps(r.usable) as u32;
            if usable == 0 {
                return;
            }
            self.usable += usable.count_ones() as usize;
            let same = |id: i32| {
                _mm256_movemask_ps(_mm256_castsi256_ps(_mm256_cmpeq_epi32(r.bucket, _mm256_set1_epi32(id)))) as u32
            };
            // The pixels near a shadow edge a second time, into their own run.
            let edge = _mm256_movemask_ps(r.edge) as u32 & usable;
            if edge != 0 {
                add(&mut self.edge, None, k, &r, (edge != usable).then(|| mask_of(edge)));
            }
            if same(self.bucket) & usable == usable {
                add(&mut self.run, Some(&mut self.occluded), k, &r, None);
                return;
            }
            // Lanes of several buckets: each bucket's lanes in turn, lowest lane first.
            let mut left = usable;
            while left != 0 {
                let j = left.trailing_zeros();
                let id = _mm256_cvtsi256_si32(_mm256_permutevar8x32_epi32(r.bucket, _mm256_set1_epi32(j as i32)));
                let lanes = same(id) & left;
                if id != self.bucket {
                    self.flush();
                    self.bucket = id;
                }
                add(&mut self.run, Some(&mut self.occluded), k, &r, Some(mask_of(lanes)));
                left &= !lanes;
            }
        }
    }

    /// Eight items from `i` on.
    #[inline]
    fn eight<T>(v: &[T], i: usize) -> &[T; 8] {
        v[i..i + 8].try_into().expect("eight")
    }

    /// Eight texels of a three-channel texture from pixel `i` on.
    #[inline]
    fn eight3(v: &[[f32; 3]], i: usize) -> &[f32; 24] {
        v[i..i + 8].as_flattened().try_into().expect("eight texels")
    }

    /// A row's last pixels (fewer than eight) as a block padded with background.
    struct Tail {
        albedo: [f32; 24],
        normal: [f32; 24],
        radiance: [f32; 24],
        sun_shadow: [f32; 8],
        sky_visibility: [f32; 8],
        depth: [f32; 8],
        terms: ([f32; 24], [f32; 24]),
        dropped: [bool; 8],
        near_edge: [bool; 8],
    }

    /// `sides` on a CPU with AVX2, FMA and POPCNT: per block, foreground (a normal component
    /// != 0, as `input::foreground`) shifted left by "not lit" (`!(s >= 0.5)`, NaN not lit).
    #[target_feature(enable = "avx2,fma,popcnt")]
    pub(super) fn sides_avx2(normal: &[[f32; 3]], shadow: &[f32], out: &mut [u8]) {
        let n = normal.len().min(shadow.len()).min(out.len());
        let zero = _mm256_setzero_ps();
        let blocks = n / 8;
        for j in 0..blocks {
            let i = 8 * j;
            let [n0, n1, n2] = deinterleave(eight3(normal, i));
            let nz = |v| _mm256_cmp_ps::<_CMP_NEQ_UQ>(v, zero);
            let fg = _mm256_castps_si256(_mm256_or_ps(_mm256_or_ps(nz(n0), nz(n1)), nz(n2)));
            let lit = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_GE_OQ>(load8(eight(shadow, i)), _mm256_set1_ps(0.5)));
            // fg & (lit ? 1 : 2), as i32 lanes, packed to bytes.
            let v = _mm256_and_si256(fg, _mm256_blendv_epi8(_mm256_set1_epi32(2), _mm256_set1_epi32(1), lit));
            let b = _mm256_packus_epi16(_mm256_packus_epi32(v, v), _mm256_packus_epi32(v, v));
            let lo = _mm_cvtsi128_si32(_mm256_castsi256_si128(b)) as u32;
            let hi = _mm_cvtsi128_si32(_mm256_extracti128_si256::<1>(b)) as u32;
            out[i..i + 8].copy_from_slice(&(lo as u64 | (hi as u64) << 32).to_le_bytes());
        }
        for i in 8 * blocks..n {
            out[i] = super::super::input::side(normal[i], shadow[i]);
        }
    }

    /// `accumulate` on a CPU with AVX2, FMA and POPCNT.
    #[target_feature(enable = "avx2,fma,popcnt")]
    pub(super) fn accumulate_avx2(
        ctx: &Ctx<'_>,
        shift: &[(f64, f64); 3],
        rows: std::ops::Range<usize>,
        step: usize,
    ) -> Raw {
        let (inp, opt) = (ctx.inp, ctx.opt);
        let w = inp.width as usize;
        let k = Consts {
            rule: lanes::Consts::new(ctx.l, ctx.sun_up, opt),
            shift: shift.map(|(p, q)| (_mm256_set1_pd(p), _mm256_set1_pd(q))),
        };
        let mut acc = Acc {
            run: Run::empty(),
            bucket: 0,
            cells: vec![[Sums::default(); 3]; BUCKETS],
            edge: Run::empty(),
            edge_sums: [Sums::default(); 3],
            occluded: [[_mm256_setzero_pd(); 4]; 3],
            usable: 0,
        };
        // Each block column's tiles (times 8), the tail's padded with 0.
        let tile_cols: Vec<__m256i> = (0..w.div_ceil(8))
            .map(|bx| {
                let t: [i32; 8] = std::array::from_fn(|j| ctx.tile_cols.get(8 * bx + j).map_or(0, |&t| 8 * t as i32));
                _mm256_setr_epi32(t[0], t[1], t[2], t[3], t[4], t[5], t[6], t[7])
            })
            .collect();
        let bounce = inp.terms;
        for y in rows.map(|r| r * step) {
            let tile_row = _mm256_set1_epi32(8 * ctx.tile_rows[y.min(ctx.tile_rows.len() - 1)] as i32);
            let row_start = y * w;
            for (bx, &cols) in tile_cols.iter().enumerate() {
                let (x, tile) = (8 * bx, _mm256_add_epi32(tile_row, cols));
                let i = row_start + x;
                if x + 8 <= w {
                    let b = Block {
                        albedo: eight3(inp.albedo, i),
                        normal: eight3(inp.normal, i),
                        radiance: eight3(inp.radiance, i),
                        sun_shadow: eight(inp.sun_shadow, i),
                        sky_visibility: eight(inp.sky_visibility, i),
                        depth: inp.depth.map(|d| eight(d, i)),
                        terms: bounce.map(|b| (eight3(b.sky, i), eight3(b.sun, i))),
                        dropped: ctx.edges.as_ref().map(|e| eight(e, i)),
                        near_edge: eight(&ctx.near_edge, i),
                        tile,
                    };
                    acc.block(&k, &b);
                    continue;
                }
                // The row's last pixels, padded with background (a zero normal).
                let m = w - x;
                let mut t = Tail {
                    albedo: [0.0; 24],
                    normal: [0.0; 24],
                    radiance: [0.0; 24],
                    sun_shadow: [0.0; 8],
                    sky_visibility: [0.0; 8],
                    depth: [0.0; 8],
                    terms: ([0.0; 24], [0.0; 24]),
                    dropped: [false; 8],
                    near_edge: [false; 8],
                };
                let end = i + m;
                t.albedo[..3 * m].copy_from_slice(inp.albedo[i..end].as_flattened());
                t.normal[..3 * m].copy_from_slice(inp.normal[i..end].as_flattened());
                t.radiance[..3 * m].copy_from_slice(inp.radiance[i..end].as_flattened());
                t.sun_shadow[..m].copy_from_slice(&inp.sun_shadow[i..end]);
                t.sky_visibility[..m].copy_from_slice(&inp.sky_visibility[i..end]);
                if let Some(d) = inp.depth {
                    t.depth[..m].copy_from_slice(&d[i..end]);
                }
                if let Some(b) = bounce {
                    t.terms.0[..3 * m].copy_from_slice(b.sky[i..end].as_flattened());
                    t.terms.1[..3 * m].copy_from_slice(b.sun[i..end].as_flattened());
                }
                if let Some(e) = &ctx.edges {
                    t.dropped[..m].copy_from_slice(&e[i..end]);
                }
                t.near_edge[..m].copy_from_slice(&ctx.near_edge[i..end]);
                let b = Block {
                    albedo: &t.albedo,
                    normal: &t.normal,
                    radiance: &t.radiance,
                    sun_shadow: &t.sun_shadow,
                    sky_visibility: &t.sky_visibility,
                    depth: inp.depth.map(|_| &t.depth),
                    terms: bounce.map(|_| (&t.terms.0, &t.terms.1)),
                    dropped: ctx.edges.as_ref().map(|_| &t.dropped),
                    near_edge: &t.near_edge,
                    tile,
                };
                acc.block(&k, &b);
            }
            acc.end_row();
        }
        // The parts are the buckets' marginals.
        let mut raw = Raw { usable: acc.usable, ..Raw::default() };
        for (id, cell) in acc.cells.iter().enumerate() {
            let (tile, category) = (id / 8, id % 8);
            for (parts, s) in raw.parts.iter_mut().zip(cell).filter(|(_, s)| s.n > 0) {
                parts.tiles[tile].add(s);
                match category {
                    0 => parts.shade.add(s),
                    1..=6 => parts.sunlit[category - 1].add(s),
                    _ => {}
                }
            }
        }
        for (parts, edge) in raw.parts.iter_mut().zip(acc.edge_sums) {
            parts.edge = edge;
        }
        for (o, v) in raw.occluded.iter_mut().zip(&acc.occluded) {
            let s = v.map(|v| hsum(v));
            *o = Occluded { ao: s[0], bo: s[1], oo: s[2], oy: s[3] };
        }
        raw
    }
}
