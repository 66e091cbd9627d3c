//! The estimator's inputs and how their pixels become model rows: the two layouts (slices of a
//! capture, `EstimateInput`; the real-time loop's packed capture, `PackedInput`), their size
//! checks, the one usable-pixel rule both apply (`Texel::usable`), the model's columns of a
//! usable pixel (`Pixel::row`, from `crate::model`), where a pixel falls in the confidence
//! checks (`Key`), and the sun-shadow edges (a separable dilation).

use super::types::{EstimateError, EstimateOptions, JACKKNIFE_GRID};
use crate::model::{self, TermSlices};

/// The textures of one capture, as slices of `width * height` pixels.
#[derive(Clone, Copy)]
pub struct EstimateInput<'a> {
    pub width: u32,
    pub height: u32,
    pub albedo: &'a [[f32; 3]],
    pub normal: &'a [[f32; 3]],
    /// The sun shadow `s`.
    pub sun_shadow: &'a [f32],
    /// The sky visibility `c`.
    pub sky_visibility: &'a [f32],
    pub radiance: &'a [[f32; 3]],
    /// View depth; non-finite marks background. Optional (normal (0,0,0) marks it too).
    pub depth: Option<&'a [f32]>,
    /// What each pixel adds to the model's columns per channel (`model::ColumnTerms`: bounce
    /// light, a shaped sky's channels, a footprint's share), or None: the base model.
    pub terms: Option<TermSlices<'a>>,
    /// Unit vector towards the sun.
    pub sun_direction: [f32; 3],
    /// The world's up (capture.json `up`; sunsky writes +Y). A sun with l.up <= 0 is below the
    /// horizon and lights nothing.
    pub up: [f32; 3],
}

/// A capture in the real-time loop's layout, read in place from mapped staging memory: the
/// static surface packed once by `shaders/capture_surface.comp`, per pixel
/// `[rho.r, rho.g, rho.b, c, n.x, n.y, n.z, 0]` with `c < 0` for background and n unit, and
/// this frame's camera-view radiance (RGBA, A unused) and sun shadow `s`, copied per capture.
/// The model columns are the same as `estimate`'s. Pixels beyond the shortest slice are ignored.
#[derive(Clone, Copy)]
pub struct PackedInput<'a> {
    pub surface: &'a [[f32; 8]],
    pub radiance: &'a [[f32; 4]],
    pub sun_shadow: &'a [f32],
    /// Unit vector towards the sun.
    pub sun_direction: [f32; 3],
    /// The sun is above the horizon (else Ld is not identifiable and the sun column is zero).
    pub sun_up: bool,
    /// Image width in pixels, for `row_step` (0: unknown, every pixel is read).
    pub width: usize,
    /// Read every `row_step`-th row only (0 or 1: every row). Two unknowns per channel need far
    /// fewer than a frame's pixels, and the real-time loop's worker takes its time from frames.
    pub row_step: usize,
    /// Column terms per pixel, two RGBA each (b_sky, then b_sun; A unused): the loop's
    /// bounce cache at the captured frame. None: the base model.
    pub terms: Option<&'a [[f32; 4]]>,
}

/// What the model reads of one pixel, whichever layout it comes from: albedo, normal (any
/// non-zero length), sky visibility c, sun visibility s and camera-view radiance, as stored
/// (not yet clamped).
#[derive(Clone, Copy)]
struct Texel {
    rho: [f32; 3],
    n: [f32; 3],
    c: f32,
    s: f32,
    y: [f32; 3],
    /// Bounce light per unit La and per unit Ld (zero without bounces).
    b_sky: [f32; 3],
    b_sun: [f32; 3],
}

impl Texel {
    /// The usable-pixel rule, the one both layouts apply. A pixel is usable when
    /// 1. it is foreground: each layout marks background its own way, so the caller passes the
    ///    answer (slices: a zero normal or a non-finite depth; packed: `c < 0`, written by
    ///    `capture_surface.comp`);
    /// 2. every value the model reads of it is finite (albedo, normal, c, s, radiance);
    /// 3. no radiance channel is at or above `clip_level` (LDR inputs).
    ///
    /// In each channel the pixel's row then also needs albedo >= `albedo_floor` (`Pixel::row`).
    /// The slice path drops, in addition and only when asked, the pixels near a sun-shadow
    /// boundary (`Ctx::usable`): that filter needs the image neighbourhood.
    #[inline]
    fn usable(&self, foreground: bool, opt: &EstimateOptions) -> bool {
        foreground && self.finite() && opt.clip_level.is_none_or(|c| self.y.iter().all(|&r| r < c))
    }

    /// All eleven values finite, tested one by one without branches (`&`, not `&&`). Exact, and
    /// no slower in the packed path than the shortcut it replaces there (one sum of the values
    /// tested for finiteness: a NaN or infinity anywhere makes the sum non-finite, but so did
    /// finite values summing past f32::MAX, which then counted as unusable).
    #[inline]
    fn finite(&self) -> bool {
        let [r0, r1, r2] = self.rho;
        let [n0, n1, n2] = self.n;
        let [y0, y1, y2] = self.y;
        let [a0, a1, a2] = self.b_sky;
        let [b0, b1, b2] = self.b_sun;
        [r0, r1, r2, n0, n1, n2, self.c, self.s, y0, y1, y2, a0, a1, a2, b0, b1, b2]
            .iter()
            .fold(true, |all, v| all & v.is_finite())
    }

    /// The model's terms of this (usable) pixel, given its `cos_incidence` max(0, n.l): the
    /// slices' normals may come from other writers (`model::cos_incidence` renormalises); the
    /// packed layout's are unit by construction (`model::cos_incidence_unit`: no square root
    /// and division, which cost `estimate_packed` about 40 %, 5.8 against 4.2 ms at 640x480).
    #[inline]
    fn pixel(&self, cos_incidence: f32, sun_up: bool) -> Pixel {
        let sun = model::sun_term(self.s.clamp(0.0, 1.0), cos_incidence, sun_up);
        // No bounce of sunlight either when the sun is below the horizon.
        let b_sun = if sun_up { self.b_sun } else { [0.0; 3] };
        Pixel { rho: self.rho, y: self.y, c: self.c.clamp(0.0, 1.0), sun, b_sky: self.b_sky, b_sun }
    }
}

/// A usable pixel as the model sees it: albedo, radiance, c and the sun term `model::sun_term`
/// (0 with the sun below the horizon), from c and s clamped to [0, 1].
#[derive(Clone, Copy)]
pub(super) struct Pixel {
    rho: [f32; 3],
    y: [f32; 3],
    c: f32,
    sun: f32,
    b_sky: [f32; 3],
    b_sun: [f32; 3],
}

impl Pixel {
    /// The model row of this pixel in channel k (`model::columns`), or None below the albedo
    /// floor (the rule's per-channel part).
    #[inline]
    pub(super) fn row(&self, k: usize, opt: &EstimateOptions) -> Option<Row> {
        let rho = self.rho[k];
        if rho < opt.albedo_floor {
            return None;
        }
        let (a, b) = model::columns(rho, self.c + self.b_sky[k], self.sun + self.b_sun[k]);
        Some(Row { a, b, y: self.y[k], lit: self.sun })
    }
}

impl Pixel {
    /// The misfit check's extra column in channel k: `rho/pi (1 - c)`, light arriving from
    /// the directions where the sky is occluded (bounce light off the twin), which the model
    /// leaves out (`misfit`).
    #[inline]
    pub(super) fn occluded_column(&self, k: usize) -> f32 {
        model::columns(self.rho[k], 1.0 - self.c, 0.0).0
    }
}

/// Model columns and observation of one usable pixel in one channel.
#[derive(Clone, Copy, Debug)]
pub(super) struct Row {
    pub(super) a: f32,
    pub(super) b: f32,
    pub(super) y: f32,
    /// s max(0, n.l): how sunlit the pixel is (identifiability counts only clearly sunlit ones).
    pub(super) lit: f32,
}

/// Where a pixel falls in the confidence checks' `Parts`, packed (a `Row` stays 16 bytes for
/// the IRLS loops): bits 0-5 the jackknife tile (`JACKKNIFE_GRID`^2 = 64), 6-8 the dominant
/// axis of the normal (+X, -X, +Y, -Y, +Z, -Z), 9 within `EDGE_CHECK_RADIUS` of a sun-shadow
/// boundary. Packed captures carry none (0).
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Key(u16);

impl Key {
    pub(super) fn new(tile: u16, class: u8, edge: bool) -> Key {
        Key(tile | (class as u16) << 6 | (edge as u16) << 9)
    }
    pub(super) fn tile(self) -> usize {
        (self.0 & 63) as usize
    }
    pub(super) fn class(self) -> usize {
        (self.0 >> 6 & 7) as usize
    }
    pub(super) fn edge(self) -> bool {
        self.0 >> 9 & 1 == 1
    }
}

pub(super) fn check_sizes(inp: &EstimateInput<'_>) -> Result<(), EstimateError> {
    let want = inp.width as usize * inp.height as usize;
    let sizes: [(&'static str, usize); 5] = [
        ("albedo", inp.albedo.len()),
        ("normal", inp.normal.len()),
        ("shadow", inp.sun_shadow.len()),
        ("ambient", inp.sky_visibility.len()),
        ("radiance", inp.radiance.len()),
    ];
    let bounce = inp.terms.map(|b| [("bounce_sky", b.sky.len()), ("bounce_sun", b.sun.len())]);
    for (name, got) in
        sizes.into_iter().chain(inp.depth.map(|d| ("depth", d.len()))).chain(bounce.into_iter().flatten())
    {
        if got != want {
            return Err(EstimateError::Size { name, got, want, w: inp.width, h: inp.height });
        }
    }
    Ok(())
}

/// A pixel's side of s = 0.5 for `shadow_edges`: 0 background (`foreground`'s normal test), 1
/// lit, 2 not lit (NaN visibility too: `!(s >= 0.5)`).
#[inline]
pub(super) fn side(n: [f32; 3], s: f32) -> u8 {
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    let unlit = !(s >= 0.5);
    (((n[0] != 0.0) | (n[1] != 0.0) | (n[2] != 0.0)) as u8) << unlit as u8
}

/// Whether pixel i of a slice input is foreground: a non-zero normal, and a finite depth where
/// depth is given (`pack_surface` packs the others as background).
#[inline]
pub(super) fn foreground(inp: &EstimateInput<'_>, i: usize) -> bool {
    let n = inp.normal[i];
    (n[0] != 0.0 || n[1] != 0.0 || n[2] != 0.0) && inp.depth.is_none_or(|d| d[i].is_finite())
}

/// Why a slice input has too few usable pixels, said as what it is: no foreground, or which
/// texture holds non-finite values (an all-NaN camera view is named, not just counted). Runs
/// only on the failure path.
pub(super) fn diagnose_unusable(inp: &EstimateInput<'_>, opt: &EstimateOptions) -> String {
    let n = inp.normal.len();
    let fg: Vec<usize> = (0..n).filter(|&i| foreground(inp, i)).collect();
    if fg.is_empty() {
        return format!("no foreground pixel among {n} (every normal is zero or depth infinite)");
    }
    let bad = |f: &dyn Fn(usize) -> bool| fg.iter().filter(|&&i| f(i)).count();
    let fin3 = |v: [f32; 3]| v.iter().all(|x| x.is_finite());
    let mut why = vec![];
    for (name, count) in [
        ("radiance", bad(&|i| !fin3(inp.radiance[i]))),
        ("albedo", bad(&|i| !fin3(inp.albedo[i]))),
        ("normal", bad(&|i| !fin3(inp.normal[i]))),
        ("sun shadow", bad(&|i| !inp.sun_shadow[i].is_finite())),
        ("sky visibility", bad(&|i| !inp.sky_visibility[i].is_finite())),
    ] {
        if count > 0 {
            why.push(format!("{count} a non-finite {name} (NaN or inf)"));
        }
    }
    if let Some(clip) = opt.clip_level {
        let clipped = bad(&|i| inp.radiance[i].iter().any(|&r| r >= clip));
        if clipped > 0 {
            why.push(format!("{clipped} a clipped radiance (>= {clip})"));
        }
    }
    let dark = bad(&|i| fin3(inp.albedo[i]) && inp.albedo[i].iter().any(|&a| a < opt.albedo_floor));
    if dark > 0 {
        why.push(format!("{dark} an albedo below the albedo floor {} (--albedo-floor) in a channel", opt.albedo_floor));
    }
    if why.is_empty() {
        return format!("{} foreground pixels, too few of them usable", fg.len());
    }
    format!("of {} foreground pixels, {}", fg.len(), why.join(", "))
}

/// Everything the slice path's passes need to turn pixel i into model rows.
pub(super) struct Ctx<'a> {
    pub(super) inp: &'a EstimateInput<'a>,
    pub(super) opt: &'a EstimateOptions,
    /// Unit vector towards the sun.
    pub(super) l: [f32; 3],
    /// `model::sun_up` of the sun and the input's `up`.
    pub(super) sun_up: bool,
    /// Pixels to drop near shadow edges (`drop_shadow_edges`), or None.
    pub(super) edges: Option<Vec<bool>>,
    /// Pixels near a shadow boundary (`EDGE_CHECK_RADIUS`), for the consistency check.
    pub(super) near_edge: Vec<bool>,
    /// Jackknife tile of each column, and of each row (times the grid): see `tiled`.
    pub(super) tile_cols: Vec<u16>,
    pub(super) tile_rows: Vec<u16>,
}

impl Ctx<'_> {
    /// Pixel i if usable, with its model terms: the usable-pixel rule (`Texel::usable`) with
    /// this layout's `foreground`, then the slice path's extra filter.
    #[inline]
    pub(super) fn usable(&self, i: usize) -> Option<Pixel> {
        let inp = self.inp;
        let (b_sky, b_sun) = inp.terms.map_or(([0.0; 3], [0.0; 3]), |b| (b.sky[i], b.sun[i]));
        let t = Texel {
            rho: inp.albedo[i],
            n: inp.normal[i],
            c: inp.sky_visibility[i],
            s: inp.sun_shadow[i],
            y: inp.radiance[i],
            b_sky,
            b_sun,
        };
        if !t.usable(foreground(inp, i), self.opt) {
            return None;
        }
        // Extra filter (slice path only, when asked): pixels near a sun-shadow edge.
        if self.edges.as_ref().is_some_and(|e| e[i]) {
            return None;
        }
        Some(t.pixel(model::cos_incidence(t.n, self.l), self.sun_up))
    }

    /// The confidence checks' key of pixel i, in jackknife tile `tile`.
    #[inline]
    pub(super) fn key(&self, i: usize, tile: u16) -> Key {
        Key::new(tile, normal_class(self.inp.normal[i]), self.near_edge[i])
    }

    /// The pixels of `range` with their jackknife tiles, walking the image without a division
    /// per pixel.
    pub(super) fn tiled(&self, range: std::ops::Range<usize>) -> impl Iterator<Item = (usize, u16)> + '_ {
        let w = self.tile_cols.len().max(1);
        let (mut x, mut y) = (range.start % w, range.start / w);
        range.map(move |i| {
            let t = self.tile_rows[y.min(self.tile_rows.len() - 1)] + self.tile_cols[x];
            x += 1;
            if x == w {
                (x, y) = (0, y + 1);
            }
            (i, t)
        })
    }

    /// Channel k's rows and their keys.
    pub(super) fn rows(&self, k: usize) -> (Vec<Row>, Vec<Key>) {
        let n = self.inp.albedo.len();
        let (mut rows, mut keys) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for (i, t) in self.tiled(0..n) {
            let Some(px) = self.usable(i) else { continue };
            if let Some(r) = px.row(k, self.opt) {
                rows.push(r);
                keys.push(self.key(i, t));
            }
        }
        (rows, keys)
    }
}

impl PackedInput<'_> {
    /// Pixels read at most: the shortest slice.
    pub(super) fn len(&self) -> usize {
        let n = self.surface.len().min(self.radiance.len()).min(self.sun_shadow.len());
        self.terms.map_or(n, |b| n.min(b.len() / 2))
    }

    /// Pixel i if usable, with its model terms: the usable-pixel rule (`Texel::usable`) with
    /// this layout's foreground (`c >= 0`; the GPU writes c = -1 for background). Always
    /// inlined: as an out-of-line call (which `#[inline]` left it) returning the pixel through
    /// memory it cost `estimate_packed` a third of its time.
    #[inline(always)]
    pub(super) fn usable(&self, opt: &EstimateOptions, i: usize) -> Option<Pixel> {
        let p = &self.surface[i];
        let r = &self.radiance[i];
        let t = Texel {
            rho: [p[0], p[1], p[2]],
            c: p[3],
            n: [p[4], p[5], p[6]],
            s: self.sun_shadow[i],
            y: [r[0], r[1], r[2]],
            b_sky: [0.0; 3],
            b_sun: [0.0; 3],
        };
        let t = match self.terms {
            Some(b) => {
                let (a, s) = (&b[2 * i], &b[2 * i + 1]);
                Texel { b_sky: [a[0], a[1], a[2]], b_sun: [s[0], s[1], s[2]], ..t }
            }
            None => t,
        };
        t.usable(p[3] >= 0.0, opt).then(|| t.pixel(model::cos_incidence_unit(t.n, self.sun_direction), self.sun_up))
    }
}

/// The jackknife grid cell of each of `n` columns (or rows), times `scale`.
pub(super) fn tile_cells(n: usize, scale: u16) -> Vec<u16> {
    (0..n.max(1)).map(|v| (v * JACKKNIFE_GRID / n.max(1)).min(JACKKNIFE_GRID - 1) as u16 * scale).collect()
}

/// The dominant axis of a normal, 0-5 for +X, -X, +Y, -Y, +Z, -Z (the consistency check fits
/// Ld on each orientation alone).
pub(super) fn normal_class(n: [f32; 3]) -> u8 {
    let a = n.map(f32::abs);
    let axis = if a[0] >= a[1] && a[0] >= a[2] {
        0
    } else if a[1] >= a[2] {
        1
    } else {
        2
    };
    (2 * axis + (n[axis] < 0.0) as usize) as u8
}
