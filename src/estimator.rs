//! The light estimator: La (sky) and Ld (sun) per RGB channel from the digital view's textures
//! and the camera view's radiance, by linear least squares on the model
//!
//! ```text
//! radiance_k = [rho_k/pi * c,  rho_k/pi * s * max(0, n.l)] . [La_k, Ld_k]
//! ```
//!
//! Plain Rust on the CPU, on in-memory slices (no file I/O here: the real-time loop and the C ABI
//! call it on mapped readback memory).
//!
//! Numerics. The solve uses the 2x2 normal equations accumulated in f64 in one pass. For two
//! columns this is safe: the relative error of the normal-equation solution is about
//! cond(A)^2 * eps_f64 = cond(A)^2 * 1.1e-16, and we refuse to call a fit identifiable once the
//! (column-scaled) condition number passes `collinear_condition` (default 100), so the worst
//! case stays near 1e-12, far below the f32 noise of the inputs (~6e-8). QR would buy nothing
//! measurable and needs the whole matrix (or a second pass); normal equations stream and merge
//! across threads by adding seven sums.
//!
//! Honesty. Each channel reports its estimate, standard errors (residual variance times the
//! normal-equation inverse), residual RMS, pixel count and condition number. A term that the data
//! cannot determine (no sunlit pixels, sun below the horizon, collinear columns, too few pixels,
//! no sky-lit pixels) is `None` with a reason; the other may be reported as a one-parameter fit,
//! labelled as such.

use std::fmt;

/// The textures of one capture, as slices of `width * height` pixels.
#[derive(Clone, Copy)]
pub struct EstimateInput<'a> {
    pub width: u32,
    pub height: u32,
    pub albedo: &'a [[f32; 3]],
    pub normal: &'a [[f32; 3]],
    pub shadow: &'a [f32],
    pub ambient: &'a [f32],
    pub radiance: &'a [[f32; 3]],
    /// View depth; non-finite marks background. Optional (normal (0,0,0) marks it too).
    pub depth: Option<&'a [f32]>,
    /// Unit vector towards the sun.
    pub sun_direction: [f32; 3],
    /// The world's up (capture.json `up`; sunsky writes +Y). A sun with l.up <= 0 is below the
    /// horizon and lights nothing.
    pub up: [f32; 3],
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Ordinary least squares.
    Plain,
    /// Iteratively reweighted least squares: Huber iterations, then Tukey's biweight, which
    /// gives zero weight to pixels far outside the model (specular spots, missing objects).
    Robust,
}

#[derive(Clone, Debug)]
pub struct EstimateOptions {
    pub method: Method,
    /// Pixels whose albedo (in a channel) is below this are unusable in that channel.
    pub albedo_floor: f32,
    /// Radiance at or above this is clipped (LDR inputs); `None` for HDR.
    pub clip_level: Option<f32>,
    /// Drop pixels within `shadow_edge_radius` of a sun-shadow boundary.
    pub drop_shadow_edges: bool,
    pub shadow_edge_radius: u32,
    /// Fewer usable pixels than this: nothing is identifiable.
    pub min_pixels: usize,
    /// Fewer sunlit (resp. sky-lit) pixels than this: Ld (resp. La) is not identifiable.
    pub min_lit_pixels: usize,
    /// Column-scaled condition number above which the two terms are called collinear. Model
    /// error (a digital-view c off by 0.1 %) is amplified by about this factor, so the cut is
    /// set where that amplification stays near the accuracy the thesis scenes reach (~1 %).
    pub collinear_condition: f64,
    /// Status "uncertain" when any estimated term's standard error exceeds this fraction of its
    /// value: "ok" then promises that the error is below about 2x this (10 %), model error
    /// included as far as the jackknife and the consistency checks see it.
    pub max_relative_stderr: f64,
    /// Status "uncertain" when the robust fit leaves less than this fraction of the weight on
    /// the pixels: the model then explains a minority of the image (an object the digital view
    /// lacks may be the majority).
    pub min_inlier_fraction: f64,
    /// Worker threads (0: all available cores).
    pub threads: usize,
}

impl Default for EstimateOptions {
    fn default() -> Self {
        EstimateOptions {
            method: Method::Robust,
            albedo_floor: 0.02,
            clip_level: None,
            drop_shadow_edges: false,
            shadow_edge_radius: 1,
            min_pixels: 16,
            min_lit_pixels: 8,
            collinear_condition: 100.0,
            max_relative_stderr: 0.05,
            min_inlier_fraction: 0.5,
            threads: 0,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum EstimateError {
    #[error("{name} has {got} pixels, expected {want} ({w}x{h})")]
    Size { name: &'static str, got: usize, want: usize, w: u32, h: u32 },
    #[error("sun direction {0:?} is not a finite non-zero vector")]
    SunDirection([f32; 3]),
}

/// Which terms a channel's numbers come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Fit {
    /// Both La and Ld fitted.
    Both,
    /// Ld not identifiable: La from a one-parameter fit (radiance = La * rho/pi * c).
    SkyOnly,
    /// La not identifiable: Ld from a one-parameter fit.
    SunOnly,
    /// Nothing identifiable.
    None,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct ChannelEstimate {
    pub la: Option<f64>,
    pub ld: Option<f64>,
    /// Standard errors as reported: the larger of the model's (independent pixel noise) and the
    /// tile jackknife's (`la_stderr_jackknife`), which also sees spatially coherent model error,
    /// with the inconsistency (`la_inconsistency`) added in quadrature.
    pub la_stderr: Option<f64>,
    pub ld_stderr: Option<f64>,
    pub la_stderr_jackknife: Option<f64>,
    pub ld_stderr_jackknife: Option<f64>,
    /// Model inconsistency: the largest of |La from shadowed pixels alone - La|, the deviation of
    /// Ld fitted on one normal orientation (La fixed) from Ld, and the shift of the fit without
    /// the pixels near shadow edges. A wrong sun direction, baked-in shading or a misregistered
    /// shadow makes the parts of the image disagree, which pixel noise alone does not.
    pub la_inconsistency: Option<f64>,
    pub ld_inconsistency: Option<f64>,
    /// Weight the robust fit left on the pixels, as a fraction of them (1 for plain).
    pub inlier_fraction: Option<f64>,
    pub residual_rms: Option<f64>,
    pub pixels: usize,
    pub sunlit_pixels: usize,
    /// Condition number of the design matrix A (2-norm), as fitted.
    pub condition: Option<f64>,
    /// Condition number with unit-norm columns (scale-free collinearity measure).
    pub condition_scaled: Option<f64>,
    pub fit: Fit,
    /// Why a term is missing (None when both are identified).
    pub reason: Option<String>,
    /// IRLS iterations (0 for plain), and whether they converged.
    pub iterations: u32,
    pub converged: bool,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct Estimate {
    pub channels: [ChannelEstimate; 3],
    /// Usable pixels (foreground, finite, unclipped in every channel).
    pub pixels: usize,
    pub method: Method,
    pub degenerate: bool,
    /// Every term estimated, but not trustworthy: a standard error above `max_relative_stderr` of
    /// its value, a negative term, or a robust fit with less than `min_inlier_fraction` inliers.
    pub uncertain: bool,
    pub reason: Option<String>,
}

impl Estimate {
    pub fn la(&self) -> [Option<f64>; 3] {
        self.channels.clone().map(|c| c.la)
    }
    pub fn ld(&self) -> [Option<f64>; 3] {
        self.channels.clone().map(|c| c.ld)
    }
    pub fn status(&self) -> &'static str {
        if self.degenerate {
            "degenerate"
        } else if self.uncertain {
            "uncertain"
        } else {
            "ok"
        }
    }
}

/// Sums of the weighted normal equations for one channel.
#[derive(Clone, Copy, Debug, Default)]
struct Sums {
    aa: f64,
    ab: f64,
    bb: f64,
    ay: f64,
    by: f64,
    /// Sum of w y^2: the residual sum of squares in closed form (one pass, `estimate_packed`).
    yy: f64,
    /// Sum of the weights (the pixel count when unweighted).
    wsum: f64,
    n: usize,
    sunlit: usize,
    skylit: usize,
}

impl Sums {
    /// The sums without the pixels of `o` (a subset of these).
    fn without(&self, o: &Sums) -> Sums {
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

    fn add(&mut self, o: &Sums) {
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
}

/// Model columns and observation of one usable pixel in one channel.
#[derive(Clone, Copy, Debug)]
struct Row {
    a: f32,
    b: f32,
    y: f32,
    /// s max(0, n.l): how sunlit the pixel is (identifiability counts only clearly sunlit ones).
    lit: f32,
}

/// Where a pixel falls in the confidence checks' `Parts`, packed (a `Row` stays 16 bytes for
/// the IRLS loops): bits 0-5 the jackknife tile (`JACKKNIFE_GRID`^2 = 64), 6-8 the dominant
/// axis of the normal (+X, -X, +Y, -Y, +Z, -Z), 9 within `EDGE_CHECK_RADIUS` of a sun-shadow
/// boundary. Packed captures carry none (0).
#[derive(Clone, Copy, Debug, Default)]
struct Key(u16);

impl Key {
    fn new(tile: u16, class: u8, edge: bool) -> Key {
        Key(tile | (class as u16) << 6 | (edge as u16) << 9)
    }
    fn tile(self) -> usize {
        (self.0 & 63) as usize
    }
    fn class(self) -> usize {
        (self.0 >> 6 & 7) as usize
    }
    fn edge(self) -> bool {
        self.0 >> 9 & 1 == 1
    }
}

/// Pixels this close to a shadow boundary are refitted without, for the consistency check: a
/// misregistered or mis-rendered shadow edge moves the fit, pixel noise does not.
pub const EDGE_CHECK_RADIUS: u32 = 2;

/// The jackknife's tiles: a `JACKKNIFE_GRID` x `JACKKNIFE_GRID` grid over the image.
pub const JACKKNIFE_GRID: usize = 8;

/// A pixel counts as sunlit for identifiability when s max(0, n.l) exceeds this: under an overcast
/// sky (s near 0 everywhere) or a grazing sun on flat ground (n.l near 0) the sun column carries
/// no information, however many pixels have a tiny non-zero value in it.
pub const SUNLIT_MIN: f32 = 0.05;

fn threads(opt: usize) -> usize {
    if opt > 0 {
        opt
    } else {
        std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)
    }
}

/// Runs `f` over `n` items in contiguous chunks on up to `t` threads and merges the results.
fn par_chunks<T: Send, F: Fn(std::ops::Range<usize>) -> T + Sync>(n: usize, t: usize, f: F) -> Vec<T> {
    par_chunks_of(n, 1, t, f)
}

/// `par_chunks` over `n` items of `size` pixels each.
fn par_chunks_of<T: Send, F: Fn(std::ops::Range<usize>) -> T + Sync>(n: usize, size: usize, t: usize, f: F) -> Vec<T> {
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

fn check_sizes(inp: &EstimateInput<'_>) -> Result<(), EstimateError> {
    let want = inp.width as usize * inp.height as usize;
    let sizes: [(&'static str, usize); 5] = [
        ("albedo", inp.albedo.len()),
        ("normal", inp.normal.len()),
        ("shadow", inp.shadow.len()),
        ("ambient", inp.ambient.len()),
        ("radiance", inp.radiance.len()),
    ];
    for (name, got) in sizes.into_iter().chain(inp.depth.map(|d| ("depth", d.len()))) {
        if got != want {
            return Err(EstimateError::Size { name, got, want, w: inp.width, h: inp.height });
        }
    }
    Ok(())
}

/// Pixels within `radius` of a sun-shadow boundary (fractional `s`, or a foreground pixel on
/// the other side of s = 0.5 in the (2 radius + 1)^2 square around it). Separable: the
/// foreground pixels of each side are dilated by the square, row then column, in O(pixels).
fn shadow_edges(inp: &EstimateInput<'_>, radius: u32) -> Vec<bool> {
    let (w, h, r) = (inp.width as usize, inp.height as usize, radius as usize);
    let s = inp.shadow;
    let fg = |j: usize| inp.normal[j].iter().any(|&v| v != 0.0);
    let lit: Vec<bool> = (0..s.len()).map(|j| fg(j) && s[j] >= 0.5).collect();
    let unlit: Vec<bool> = (0..s.len()).map(|j| fg(j) && !(s[j] >= 0.5)).collect();
    let (lit, unlit) = (dilate(&lit, w, h, r), dilate(&unlit, w, h, r));
    (0..s.len()).map(|i| (s[i] > 0.02 && s[i] < 0.98) || if s[i] >= 0.5 { unlit[i] } else { lit[i] }).collect()
}

/// `m` dilated by a (2r + 1)^2 square (w x h, row-major): a running count along each row, then
/// along each column.
fn dilate(m: &[bool], w: usize, h: usize, r: usize) -> Vec<bool> {
    let pass = |src: &[bool], len: usize, lines: usize, at: &dyn Fn(usize, usize) -> usize| {
        let mut out = vec![false; src.len()];
        for line in 0..lines {
            // Set pixels in the window [i - r, i + r], kept as it slides.
            let mut count = (0..r.min(len)).filter(|&i| src[at(line, i)]).count();
            for i in 0..len {
                if i + r < len && src[at(line, i + r)] {
                    count += 1;
                }
                if i > r && src[at(line, i - r - 1)] {
                    count -= 1;
                }
                out[at(line, i)] = count > 0;
            }
        }
        out
    };
    let rows = pass(m, w, h, &|y, x| y * w + x);
    pass(&rows, h, w, &|x, y| y * w + x)
}

const INV_PI: f32 = std::f32::consts::FRAC_1_PI;

/// The channel-independent terms of a usable pixel.
struct Pixel {
    /// s max(0, n.l) (0 with the sun below the horizon).
    sun: f32,
    c: f32,
    key: Key,
}

/// Everything the passes need to turn pixel i into model rows.
struct Ctx<'a> {
    inp: &'a EstimateInput<'a>,
    opt: &'a EstimateOptions,
    l: [f32; 3],
    sun_up: bool,
    edges: Option<Vec<bool>>,
    /// Pixels near a shadow boundary (`EDGE_CHECK_RADIUS`), for the consistency check.
    near_edge: Vec<bool>,
    /// Jackknife tile of each column, and of each row (times the grid): see `tiled`.
    tile_cols: Vec<u16>,
    tile_rows: Vec<u16>,
}

impl Ctx<'_> {
    /// Whether pixel i is usable at all (foreground, finite, unclipped, off shadow edges).
    #[inline]
    fn usable(&self, i: usize) -> bool {
        let inp = self.inp;
        let nrm = inp.normal[i];
        let fg = (nrm[0] != 0.0 || nrm[1] != 0.0 || nrm[2] != 0.0) && inp.depth.is_none_or(|d| d[i].is_finite());
        let finite3 = |v: &[f32; 3]| v[0].is_finite() && v[1].is_finite() && v[2].is_finite();
        fg && finite3(&nrm)
            && finite3(&inp.albedo[i])
            && finite3(&inp.radiance[i])
            && inp.shadow[i].is_finite()
            && inp.ambient[i].is_finite()
            && self.opt.clip_level.is_none_or(|c| inp.radiance[i].iter().all(|&r| r < c))
            && self.edges.as_ref().is_none_or(|e| !e[i])
    }

    /// The pixels of `range` with their jackknife tiles, walking the image without a division
    /// per pixel.
    fn tiled(&self, range: std::ops::Range<usize>) -> impl Iterator<Item = (usize, u16)> + '_ {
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

    /// s max(0, n.l) (0 with the sun below the horizon) and c of pixel i.
    #[inline]
    fn sun_and_c(&self, i: usize) -> (f32, f32) {
        let inp = self.inp;
        let n = inp.normal[i];
        let l = self.l;
        // Normals from other writers may be off unit length: use the direction only.
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        let ndl = ((n[0] * l[0] + n[1] * l[1] + n[2] * l[2]) / len).max(0.0);
        let sun = if self.sun_up { inp.shadow[i].clamp(0.0, 1.0) * ndl } else { 0.0 };
        (sun, inp.ambient[i].clamp(0.0, 1.0))
    }

    /// What the rows of usable pixel i (in jackknife tile `tile`) share across channels.
    #[inline]
    fn pixel(&self, i: usize, tile: u16) -> Pixel {
        let (sun, c) = self.sun_and_c(i);
        Pixel { sun, c, key: Key::new(tile, normal_class(self.inp.normal[i]), self.near_edge[i]) }
    }

    /// The model row of usable pixel i (`px = pixel(i)`) in channel k, or None below the
    /// albedo floor.
    #[inline]
    fn row(&self, px: &Pixel, i: usize, k: usize) -> Option<Row> {
        let rho = self.inp.albedo[i][k];
        if rho < self.opt.albedo_floor {
            return None;
        }
        Some(Row { a: rho * INV_PI * px.c, b: rho * INV_PI * px.sun, y: self.inp.radiance[i][k], lit: px.sun })
    }

    /// Channel k's rows and their keys.
    fn rows(&self, k: usize) -> (Vec<Row>, Vec<Key>) {
        let n = self.inp.albedo.len();
        let (mut rows, mut keys) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for (i, t) in self.tiled(0..n) {
            if !self.usable(i) {
                continue;
            }
            let px = self.pixel(i, t);
            if let Some(r) = self.row(&px, i, k) {
                rows.push(r);
                keys.push(px.key);
            }
        }
        (rows, keys)
    }
}

impl Sums {
    #[inline]
    fn push_unweighted(&mut self, r: Row) {
        let (a, b, y) = (r.a as f64, r.b as f64, r.y as f64);
        self.aa += a * a;
        self.ab += a * b;
        self.bb += b * b;
        self.ay += a * y;
        self.by += b * y;
        self.yy += y * y;
        self.wsum += 1.0;
        self.n += 1;
        self.sunlit += (r.lit > SUNLIT_MIN) as usize;
        self.skylit += (r.a > 1e-6) as usize;
    }

    fn push(&mut self, r: Row, w: f64) {
        let (a, b, y) = (r.a as f64, r.b as f64, r.y as f64);
        self.aa += w * a * a;
        self.ab += w * a * b;
        self.bb += w * b * b;
        self.ay += w * a * y;
        self.by += w * b * y;
        self.yy += w * y * y;
        self.wsum += w;
        self.n += 1;
        self.sunlit += (r.lit > SUNLIT_MIN) as usize;
        self.skylit += (r.a > 1e-6) as usize;
    }
}

/// One channel's sums split the ways the confidence checks need (`apply_checks`): by image tile
/// (the jackknife; the tiles add up to the fit's sums), and among those pixels the fully
/// shadowed ones, the clearly sunlit ones per normal orientation, and the ones near a shadow
/// edge. Plain fits fill it in the fused pass; robust fits from their rows and final weights.
#[derive(Clone)]
struct Parts {
    tiles: [Sums; JACKKNIFE_GRID * JACKKNIFE_GRID],
    shade: Sums,
    sunlit: [Sums; 6],
    edge: Sums,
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
    fn push(&mut self, r: Row, key: Key, w: f64) {
        self.tiles[key.tile()].push(r, w);
        if r.lit == 0.0 {
            // Fully in shadow (or facing away from the sun): La alone.
            self.shade.push(r, w);
        } else if r.lit > SUNLIT_MIN {
            self.sunlit[key.class()].push(r, w);
        }
        if key.edge() {
            self.edge.push(r, w);
        }
    }

    /// From rows, their keys (none: all 0, packed captures) and weights.
    fn from_rows(rows: &[Row], keys: &[Key], w: &[f32]) -> Parts {
        let mut p = Parts::default();
        for (i, (r, &w)) in rows.iter().zip(w).enumerate() {
            p.push(*r, keys.get(i).copied().unwrap_or_default(), w as f64);
        }
        p
    }

    fn add(&mut self, o: &Parts) {
        self.tiles.iter_mut().zip(&o.tiles).for_each(|(a, b)| a.add(b));
        self.sunlit.iter_mut().zip(&o.sunlit).for_each(|(a, b)| a.add(b));
        self.shade.add(&o.shade);
        self.edge.add(&o.edge);
    }

    /// All the pixels' sums.
    fn total(&self) -> Sums {
        let mut t = Sums::default();
        self.tiles.iter().for_each(|x| t.add(x));
        t
    }
}

/// One fused pass over the pixels: the normal-equation sums of all three channels (split into `Parts`), and the
/// count of usable pixels. Threads take contiguous pixel ranges; their sums are added.
fn accumulate_pixels(ctx: &Ctx<'_>, t: usize) -> ([Parts; 3], usize) {
    let parts = par_chunks(ctx.inp.albedo.len(), t, |range| {
        let mut s: [Parts; 3] = Default::default();
        let mut usable = 0usize;
        for (i, tile) in ctx.tiled(range) {
            if !ctx.usable(i) {
                continue;
            }
            usable += 1;
            let px = ctx.pixel(i, tile);
            for (k, sk) in s.iter_mut().enumerate() {
                if let Some(r) = ctx.row(&px, i, k) {
                    sk.push(r, px.key, 1.0);
                }
            }
        }
        (s, usable)
    });
    let mut total: [Parts; 3] = Default::default();
    let mut usable = 0;
    for (p, u) in &parts {
        for k in 0..3 {
            total[k].add(&p[k]);
        }
        usable += u;
    }
    (total, usable)
}

/// Second fused pass: residual sums of squares per channel for the fitted (La, Ld).
fn residual_pixels(ctx: &Ctx<'_>, fits: &[(f64, f64); 3], t: usize) -> [f64; 3] {
    let parts = par_chunks(ctx.inp.albedo.len(), t, |range| {
        let mut rss = [0.0f64; 3];
        for i in range {
            if !ctx.usable(i) {
                continue;
            }
            let (sun, c) = ctx.sun_and_c(i);
            let px = Pixel { sun, c, key: Key::default() };
            for k in 0..3 {
                if let Some(r) = ctx.row(&px, i, k) {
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

fn accumulate(rows: &[Row], weights: &[f32], t: usize) -> Sums {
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
fn eig2(p: f64, q: f64, r: f64) -> (f64, f64) {
    let m = 0.5 * (p + r);
    let d = (0.25 * (p - r) * (p - r) + q * q).sqrt();
    (m + d, (m - d).max(0.0))
}

fn residuals_into(rows: &[Row], la: f64, ld: f64, out: &mut Vec<f32>) {
    out.clear();
    out.extend(rows.iter().map(|r| (r.y as f64 - la * r.a as f64 - ld * r.b as f64) as f32));
}

fn median(v: &mut [f32]) -> f32 {
    if v.is_empty() {
        return 0.0;
    }
    let k = v.len() / 2;
    *v.select_nth_unstable_by(k, |a, b| a.total_cmp(b)).1
}

/// The fit as (La, Ld) for `fit`, from weighted sums.
fn solve(s: &Sums, fit: Fit) -> Option<(f64, f64)> {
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

fn empty_channel(s0: &Sums) -> ChannelEstimate {
    ChannelEstimate {
        la: None,
        ld: None,
        la_stderr: None,
        ld_stderr: None,
        la_stderr_jackknife: None,
        ld_stderr_jackknife: None,
        la_inconsistency: None,
        ld_inconsistency: None,
        inlier_fraction: None,
        residual_rms: None,
        pixels: s0.n,
        sunlit_pixels: s0.sunlit,
        condition: None,
        condition_scaled: None,
        fit: Fit::None,
        reason: None,
        iterations: 0,
        converged: true,
    }
}

/// Decides what the unweighted sums can identify; fills condition numbers and reasons.
fn identify(s0: &Sums, opt: &EstimateOptions, sun_up: bool, out: &mut ChannelEstimate) -> Fit {
    if s0.n < opt.min_pixels {
        out.reason = Some(format!("too few usable pixels ({} < {})", s0.n, opt.min_pixels));
        return Fit::None;
    }
    let (l1, l2) = eig2(s0.aa, s0.ab, s0.bb);
    out.condition = Some(if l2 > 0.0 { (l1 / l2).sqrt() } else { f64::INFINITY });
    let corr = if s0.aa > 0.0 && s0.bb > 0.0 { (s0.ab / (s0.aa * s0.bb).sqrt()).abs().min(1.0) } else { 1.0 };
    let cs = if corr < 1.0 { ((1.0 + corr) / (1.0 - corr)).sqrt() } else { f64::INFINITY };
    out.condition_scaled = Some(cs);
    let no_sun = if !sun_up {
        Some("sun below the horizon: Ld is not identifiable".to_string())
    } else if s0.sunlit < opt.min_lit_pixels {
        Some(format!("no sunlit pixels ({} < {}): Ld is not identifiable", s0.sunlit, opt.min_lit_pixels))
    } else {
        None
    };
    let no_sky = s0.skylit < opt.min_lit_pixels;
    match (no_sun, no_sky) {
        (Some(r), true) => {
            out.reason = Some(format!("{r}; no sky-lit pixels either"));
            Fit::None
        }
        (Some(r), false) => {
            out.reason = Some(format!("{r} (La from a sky-only fit)"));
            Fit::SkyOnly
        }
        (None, true) => {
            out.reason = Some(format!(
                "no sky-lit pixels ({} < {}): La is not identifiable (Ld from a sun-only fit)",
                s0.skylit, opt.min_lit_pixels
            ));
            Fit::SunOnly
        }
        (None, false) if cs > opt.collinear_condition => {
            out.reason = Some(format!(
                "sky and sun columns nearly collinear (scaled condition {cs:.3e} > {:.0e}): La and Ld cannot be separated",
                opt.collinear_condition
            ));
            Fit::None
        }
        (None, false) => Fit::Both,
    }
}

/// Fills estimate, standard errors and residual RMS from a solution and its sums.
/// `wrss`/`wsum`: weighted residual sum of squares and weight sum; `rss`: unweighted.
fn finish(out: &mut ChannelEstimate, fit: Fit, (la, ld): (f64, f64), s: &Sums, wrss: f64, wsum: f64, rss: f64) {
    let params = if fit == Fit::Both { 2.0 } else { 1.0 };
    let sigma2 = wrss / (wsum - params).max(1.0);
    out.fit = fit;
    out.residual_rms = Some((rss / s.n.max(1) as f64).sqrt());
    match fit {
        Fit::Both => {
            let det = s.aa * s.bb - s.ab * s.ab;
            out.la = Some(la);
            out.ld = Some(ld);
            out.la_stderr = Some((sigma2 * s.bb / det).sqrt());
            out.ld_stderr = Some((sigma2 * s.aa / det).sqrt());
        }
        Fit::SkyOnly => {
            out.la = Some(la);
            out.la_stderr = Some((sigma2 / s.aa).sqrt());
        }
        Fit::SunOnly => {
            out.ld = Some(ld);
            out.ld_stderr = Some((sigma2 / s.bb).sqrt());
        }
        Fit::None => {}
    }
}

const HUBER_STEPS: u32 = 6;
const MAX_IRLS: u32 = 40;

/// IRLS on one channel's rows: Huber (k = 1.345) iterations to get near the bulk of the data,
/// then Tukey's biweight (c = 4.685), which gives zero weight to pixels the model cannot
/// explain. Scale: 1.4826 * median |residual|.
fn robust_channel(rows: &[Row], keys: &[Key], fit: Fit, start: (f64, f64), out: &mut ChannelEstimate, t: usize) {
    let (mut la, mut ld) = start;
    let mut w = vec![1.0f32; rows.len()];
    let mut r = Vec::with_capacity(rows.len());
    let mut absr = Vec::with_capacity(rows.len());
    let mean_y = rows.iter().map(|r| r.y.abs() as f64).sum::<f64>() / rows.len().max(1) as f64;
    // Scale and rule of the last weights, for the sandwich below (None: weights all 1).
    let mut last: Option<(f64, bool)> = None;
    let mut scale = 0.0f64;
    for it in 0..MAX_IRLS {
        residuals_into(rows, la, ld, &mut r);
        let tukey = it >= HUBER_STEPS;
        // The scale follows the Huber steps, then stays fixed for Tukey's (as an MM-estimator
        // does): Tukey's weights then converge without a median per iteration.
        if !tukey {
            absr.clear();
            absr.extend(r.iter().map(|x| x.abs()));
            scale = 1.4826 * median(&mut absr) as f64;
        }
        // Residuals at float-noise level: the model explains every pixel; weights stay 1.
        if scale <= 1e-6 * mean_y {
            break;
        }
        last = Some((scale, tukey));
        for (wi, &ri) in w.iter_mut().zip(&r) {
            let u = ri.abs() as f64 / scale;
            *wi = if tukey {
                let q = 1.0 - (u / 4.685).powi(2);
                if q > 0.0 {
                    (q * q) as f32
                } else {
                    0.0
                }
            } else if u <= 1.345 {
                1.0
            } else {
                (1.345 / u) as f32
            };
        }
        let s = accumulate(rows, &w, t);
        let Some((nla, nld)) = solve(&s, fit) else { break };
        let change = (nla - la).abs() + (nld - ld).abs();
        la = nla;
        ld = nld;
        out.iterations = it + 1;
        // f32 residuals and weights: 1e-6 relative is as tight as the data allow.
        if tukey && change <= 1e-6 * (la.abs() + ld.abs()).max(1e-12) {
            break;
        }
    }
    out.converged = out.iterations < MAX_IRLS;
    residuals_into(rows, la, ld, &mut r);
    let s = accumulate(rows, &w, t);
    // The weighted fit must still identify what the unweighted one did: Tukey may have rejected
    // (nearly) all sunlit or all sky-lit pixels.
    let lit = |f: fn(&Row) -> bool| rows.iter().zip(&w).filter(|(r, _)| f(r)).map(|(_, &w)| w as f64).sum::<f64>();
    let sun_mass = lit(|r| r.lit > SUNLIT_MIN);
    let sky_mass = lit(|r| r.a > 1e-6);
    let det = s.aa * s.bb - s.ab * s.ab;
    let lost = match fit {
        Fit::Both => sun_mass < 8.0 || sky_mass < 8.0 || !(det > 0.0),
        Fit::SkyOnly => sky_mass < 8.0 || !(s.aa > 0.0),
        Fit::SunOnly => sun_mass < 8.0 || !(s.bb > 0.0),
        Fit::None => true,
    };
    if lost {
        out.fit = Fit::None;
        out.reason = Some(format!(
            "the robust fit rejected the pixels it needs (weight left on sunlit {sun_mass:.1}, sky-lit {sky_mass:.1}): try --plain or check the inputs"
        ));
        return;
    }
    // Standard errors: the M-estimator sandwich B^-1 M B^-1 with B = sum psi'(u) x x^T and
    // M = sum psi(u)^2 scale^2 x x^T = sum (w r)^2 x x^T (HC1 scale). sigma^2 (A^T W A)^-1
    // understates the scatter once Tukey down-weights pixels (tests/estimator.rs measures it).
    let dpsi = |ri: f32, wi: f32| -> f64 {
        match last {
            None => wi as f64,
            Some((scale, tukey)) => {
                let u = ri.abs() as f64 / scale;
                if tukey {
                    let q = (u / 4.685).powi(2);
                    if q < 1.0 {
                        (1.0 - q) * (1.0 - 5.0 * q)
                    } else {
                        0.0
                    }
                } else if u <= 1.345 {
                    1.0
                } else {
                    0.0
                }
            }
        }
    };
    let (mut rss, mut m_aa, mut m_ab, mut m_bb) = (0.0, 0.0, 0.0, 0.0);
    let (mut b_aa, mut b_ab, mut b_bb) = (0.0, 0.0, 0.0);
    for (row, (&ri, &wi)) in rows.iter().zip(r.iter().zip(&w)) {
        let e = ri as f64;
        rss += e * e;
        let k = (wi as f64 * e).powi(2);
        let d = dpsi(ri, wi);
        let (a, b) = (row.a as f64, row.b as f64);
        m_aa += k * a * a;
        m_ab += k * a * b;
        m_bb += k * b * b;
        b_aa += d * a * a;
        b_ab += d * a * b;
        b_bb += d * b * b;
    }
    let n = out.pixels;
    finish(out, fit, (la, ld), &Sums { n, ..s }, 0.0, 0.0, rss);
    // If psi' makes B indefinite (many residuals far out), fall back to A^T W A.
    let bdet = b_aa * b_bb - b_ab * b_ab;
    let (b_aa, b_ab, b_bb, bdet) =
        if bdet > 0.0 && b_aa > 0.0 { (b_aa, b_ab, b_bb, bdet) } else { (s.aa, s.ab, s.bb, det) };
    let p = if fit == Fit::Both { 2.0 } else { 1.0 };
    let hc1 = n as f64 / (n as f64 - p).max(1.0);
    match fit {
        Fit::Both => {
            let (i_aa, i_ab, i_bb) = (b_bb / bdet, -b_ab / bdet, b_aa / bdet);
            let v_la = i_aa * (m_aa * i_aa + m_ab * i_ab) + i_ab * (m_ab * i_aa + m_bb * i_ab);
            let v_ld = i_ab * (m_aa * i_ab + m_ab * i_bb) + i_bb * (m_ab * i_ab + m_bb * i_bb);
            out.la_stderr = Some((hc1 * v_la).max(0.0).sqrt());
            out.ld_stderr = Some((hc1 * v_ld).max(0.0).sqrt());
        }
        Fit::SkyOnly => out.la_stderr = Some((hc1 * m_aa).sqrt() / if b_aa > 0.0 { b_aa } else { s.aa }),
        Fit::SunOnly => out.ld_stderr = Some((hc1 * m_bb).sqrt() / if b_bb > 0.0 { b_bb } else { s.bb }),
        Fit::None => {}
    }
    apply_checks(out, &Parts::from_rows(rows, keys, &w), fit);
    if !out.converged {
        out.reason = Some(format!("IRLS did not converge in {MAX_IRLS} iterations (estimate kept)"));
    }
}

/// Estimates La and Ld per channel. Errors only for malformed input (sizes, sun direction);
/// everything the data cannot determine is reported in the result's status and reasons.
pub fn estimate(inp: &EstimateInput<'_>, opt: &EstimateOptions) -> Result<Estimate, EstimateError> {
    check_sizes(inp)?;
    let l = glam::Vec3::from(inp.sun_direction);
    if !l.is_finite() || l.length() < 1e-6 {
        return Err(EstimateError::SunDirection(inp.sun_direction));
    }
    let l = l.normalize();
    let t = threads(opt.threads);
    let ctx = Ctx {
        inp,
        opt,
        l: l.into(),
        // A sun at or below the horizon lights nothing.
        sun_up: l.dot(glam::Vec3::from(inp.up).normalize_or_zero()) > 0.0,
        edges: opt.drop_shadow_edges.then(|| shadow_edges(inp, opt.shadow_edge_radius)),
        near_edge: shadow_edges(inp, EDGE_CHECK_RADIUS),
        tile_cols: tile_cells(inp.width as usize, 1),
        tile_rows: tile_cells(inp.height as usize, JACKKNIFE_GRID as u16),
    };
    let (parts, pixels) = accumulate_pixels(&ctx, t);
    let sums: [Sums; 3] = std::array::from_fn(|k| parts[k].total());
    let mut channels: [ChannelEstimate; 3] = std::array::from_fn(|k| empty_channel(&sums[k]));
    let fits: [Fit; 3] = std::array::from_fn(|k| identify(&sums[k], opt, ctx.sun_up, &mut channels[k]));
    let starts: [Option<(f64, f64)>; 3] = std::array::from_fn(|k| solve(&sums[k], fits[k]));
    match opt.method {
        Method::Plain => {
            let sol = starts.map(|s| s.unwrap_or((0.0, 0.0)));
            let rss = residual_pixels(&ctx, &sol, t);
            for k in 0..3 {
                if starts[k].is_some() {
                    finish(&mut channels[k], fits[k], sol[k], &sums[k], rss[k], sums[k].n as f64, rss[k]);
                    apply_checks(&mut channels[k], &parts[k], fits[k]);
                } else if fits[k] != Fit::None {
                    channels[k].reason = Some("singular normal equations".into());
                }
            }
        }
        Method::Robust => {
            for k in 0..3 {
                if let Some(start) = starts[k] {
                    let (rows, keys) = ctx.rows(k);
                    robust_channel(&rows, &keys, fits[k], start, &mut channels[k], t);
                } else if fits[k] != Fit::None {
                    channels[k].reason = Some("singular normal equations".into());
                }
            }
        }
    }
    Ok(assemble(channels, pixels, opt))
}

/// The estimate from its channels: degenerate unless every channel fits both terms.
fn assemble(mut channels: [ChannelEstimate; 3], pixels: usize, opt: &EstimateOptions) -> Estimate {
    let degenerate = channels.iter().any(|c| c.fit != Fit::Both);
    let mut uncertain = false;
    for c in channels.iter_mut() {
        let mut loose: Vec<String> = [("La", c.la, c.la_stderr), ("Ld", c.ld, c.ld_stderr)]
            .into_iter()
            .filter_map(|(name, v, se)| {
                let (v, se) = (v?, se?);
                let rel = se / v.abs().max(1e-12);
                (!(rel <= opt.max_relative_stderr)).then(|| {
                    format!(
                        "{name} stderr {:.1} % of its value (> {:.0} %)",
                        100.0 * rel,
                        100.0 * opt.max_relative_stderr
                    )
                })
            })
            .collect();
        for (name, v) in [("La", c.la), ("Ld", c.ld)] {
            if v.is_some_and(|v| v < 0.0) {
                loose.push(format!("{name} is negative (no light is): the model does not explain the image"));
            }
        }
        if let Some(f) = c.inlier_fraction.filter(|&f| f < opt.min_inlier_fraction) {
            loose.push(format!("the fit explains {:.0} % of the pixels", 100.0 * f));
        }
        if !loose.is_empty() {
            uncertain = true;
            let msg = format!("uncertain: {}", loose.join(", "));
            c.reason = Some(c.reason.take().map_or(msg.clone(), |r| format!("{r}; {msg}")));
        }
    }
    let reason = channels
        .iter()
        .enumerate()
        .filter_map(|(k, c)| c.reason.as_ref().map(|r| format!("{}: {r}", ["R", "G", "B"][k])))
        .collect::<Vec<_>>();
    Estimate {
        channels,
        pixels,
        method: opt.method,
        degenerate,
        uncertain: uncertain && !degenerate,
        reason: (!reason.is_empty()).then(|| reason.join("; ")),
    }
}

/// The jackknife grid cell of each of `n` columns (or rows), times `scale`.
fn tile_cells(n: usize, scale: u16) -> Vec<u16> {
    (0..n.max(1)).map(|v| (v * JACKKNIFE_GRID / n.max(1)).min(JACKKNIFE_GRID - 1) as u16 * scale).collect()
}

/// Delete-one-tile jackknife of the fit: the standard errors of (La, Ld) from how much the
/// solution moves when each image tile is left out. Unlike the model's standard error, which
/// assumes independent pixel noise, it grows with model error that is coherent in space (a
/// misregistered edge, an object the digital view lacks, shading baked into the albedo).
/// None with fewer than 8 tiles holding pixels (packed captures carry no tiles).
fn jackknife(parts: &Parts, total: &Sums, fit: Fit) -> (Option<f64>, Option<f64>) {
    let sols: Vec<(f64, f64)> =
        parts.tiles.iter().filter(|t| t.n > 0).filter_map(|t| solve(&total.without(t), fit)).collect();
    let g = sols.len();
    if g < 8 {
        return (None, None);
    }
    let sd = |f: fn(&(f64, f64)) -> f64| {
        let mean = sols.iter().map(f).sum::<f64>() / g as f64;
        Some(((g - 1) as f64 / g as f64 * sols.iter().map(|s| (f(s) - mean).powi(2)).sum::<f64>()).sqrt())
    };
    match fit {
        Fit::Both => (sd(|s| s.0), sd(|s| s.1)),
        Fit::SkyOnly => (sd(|s| s.0), None),
        Fit::SunOnly => (None, sd(|s| s.1)),
        Fit::None => (None, None),
    }
}

fn normal_class(n: [f32; 3]) -> u8 {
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

/// The consistency check of a two-term fit (see `ChannelEstimate::la_inconsistency`). Parts
/// with less than 5 % of the weight are left out: their own noise would dominate.
fn inconsistency(parts: &Parts, total: &Sums, (la, ld): (f64, f64)) -> (Option<f64>, Option<f64>) {
    let shade = &parts.shade;
    let mut la_inc = (shade.wsum >= 8.0 && shade.aa > 0.0).then(|| (shade.ay / shade.aa - la).abs());
    // Ld of one orientation with La fixed: sum w b (y - La a) / sum w b^2.
    let sun_mass: f64 = parts.sunlit.iter().map(|p| p.wsum).sum();
    let mut ld_inc = parts
        .sunlit
        .iter()
        .filter(|p| p.wsum >= 8.0 && p.wsum >= 0.05 * sun_mass && p.bb > 0.0)
        .map(|p| ((p.by - la * p.ab) / p.bb - ld).abs())
        .reduce(f64::max);
    // Refit without the pixels near shadow edges (when they are a minority).
    let off_edge = total.without(&parts.edge);
    if off_edge.n >= total.n / 2 {
        if let Some((a, b)) = solve(&off_edge, Fit::Both) {
            la_inc = Some(la_inc.unwrap_or(0.0).max((a - la).abs()));
            ld_inc = Some(ld_inc.unwrap_or(0.0).max((b - ld).abs()));
        }
    }
    (la_inc, ld_inc)
}

/// Reported standard error of each term: the larger of the model's and the jackknife's, with
/// the inconsistency added in quadrature; and the fraction of the weight left on the pixels.
fn apply_checks(out: &mut ChannelEstimate, parts: &Parts, fit: Fit) {
    let total = parts.total();
    let (jk_la, jk_ld) = jackknife(parts, &total, fit);
    out.la_stderr_jackknife = jk_la;
    out.ld_stderr_jackknife = jk_ld;
    if let (Fit::Both, Some(la), Some(ld)) = (fit, out.la, out.ld) {
        (out.la_inconsistency, out.ld_inconsistency) = inconsistency(parts, &total, (la, ld));
    }
    out.inlier_fraction = Some(total.wsum / total.n.max(1) as f64);
    let combine = |model: Option<f64>, jk: Option<f64>, inc: Option<f64>| {
        let stat = match (model, jk) {
            (Some(a), Some(b)) => Some(a.max(b)),
            (a, None) => a,
            (None, b) => b,
        };
        stat.map(|s| (s * s + inc.unwrap_or(0.0).powi(2)).sqrt())
    };
    if out.la.is_some() {
        out.la_stderr = combine(out.la_stderr, jk_la, out.la_inconsistency);
    }
    if out.ld.is_some() {
        out.ld_stderr = combine(out.ld_stderr, jk_ld, out.ld_inconsistency);
    }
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
}

/// One usable pixel of a packed capture: albedo, c, s max(0, n.l), radiance.
struct PackedTexel {
    rho: [f32; 3],
    c: f32,
    sun: f32,
    y: [f32; 3],
}

impl PackedInput<'_> {
    fn len(&self) -> usize {
        self.surface.len().min(self.radiance.len()).min(self.sun_shadow.len())
    }

    /// The pixels read, as spans: (span length, stride, number of spans). Without row
    /// subsampling the spans are consecutive blocks (the unit of work of a thread).
    fn spans(&self) -> (usize, usize, usize) {
        let (span, stride) = if self.width > 0 && self.row_step > 1 {
            (self.width, self.width.saturating_mul(self.row_step))
        } else {
            (4096, 4096)
        };
        (span, stride, self.len().div_ceil(stride))
    }

    /// Span `j` of `spans`.
    fn span(&self, j: usize) -> std::ops::Range<usize> {
        let (span, stride, _) = self.spans();
        let a = j * stride;
        a..(a + span).min(self.len())
    }

    /// Every pixel index read, in order.
    fn read(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.spans().2).flat_map(|j| self.span(j))
    }

    /// Pixel i if usable (foreground, finite, unclipped), with its sun term.
    #[inline]
    fn texel(&self, opt: &EstimateOptions, i: usize) -> Option<PackedTexel> {
        let p = &self.surface[i];
        let (r, s) = (&self.radiance[i], self.sun_shadow[i]);
        // One test for all twelve values: a NaN or infinity anywhere makes the sum non-finite
        // (so does an overflowing sum of values near f32::MAX, which no capture holds).
        let finite = (p.iter().sum::<f32>() + r[0] + r[1] + r[2] + s).is_finite();
        if !(p[3] >= 0.0 && finite && opt.clip_level.is_none_or(|c| r[..3].iter().all(|&x| x < c))) {
            return None;
        }
        let l = &self.sun_direction;
        let ndl = (p[4] * l[0] + p[5] * l[1] + p[6] * l[2]).max(0.0);
        let sun = if self.sun_up { s.clamp(0.0, 1.0) * ndl } else { 0.0 };
        Some(PackedTexel { rho: [p[0], p[1], p[2]], c: p[3].clamp(0.0, 1.0), sun, y: [r[0], r[1], r[2]] })
    }

    #[inline]
    fn row(t: &PackedTexel, opt: &EstimateOptions, k: usize) -> Option<Row> {
        let rho = t.rho[k];
        if rho < opt.albedo_floor {
            return None;
        }
        Some(Row { a: rho * INV_PI * t.c, b: rho * INV_PI * t.sun, y: t.y[k], lit: t.sun })
    }
}

/// `estimate` on a packed capture: the same model, tests and reports (shadow-edge dropping
/// needs the image neighbourhood and is not offered here).
pub fn estimate_packed(inp: &PackedInput<'_>, opt: &EstimateOptions) -> Estimate {
    let t = threads(opt.threads);
    let (span, _, count) = inp.spans();
    let parts = par_chunks_of(count, span, t, |spans| {
        let mut s = [Sums::default(); 3];
        let mut usable = 0usize;
        for i in spans.flat_map(|j| inp.span(j)) {
            let Some(tx) = inp.texel(opt, i) else { continue };
            usable += 1;
            for (k, sk) in s.iter_mut().enumerate() {
                if let Some(r) = PackedInput::row(&tx, opt, k) {
                    sk.push_unweighted(r);
                }
            }
        }
        (s, usable)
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
        inp.read().filter_map(|i| inp.texel(opt, i)).filter_map(|tx| PackedInput::row(&tx, opt, k)).collect()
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

/// The static surface of an estimator input as `capture_surface.comp` packs it (tests and the
/// C ABI use it to compare the two paths); radiance and sun shadow are taken as they are.
pub fn pack_surface(inp: &EstimateInput<'_>) -> Vec<[f32; 8]> {
    (0..inp.albedo.len())
        .map(|i| {
            let n = glam::Vec3::from(inp.normal[i]);
            let bg = n == glam::Vec3::ZERO || inp.depth.is_some_and(|d| !d[i].is_finite());
            if bg {
                return [0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0];
            }
            let (r, c, n) = (inp.albedo[i], inp.ambient[i].clamp(0.0, 1.0), n.normalize());
            [r[0], r[1], r[2], c, n.x, n.y, n.z, 0.0]
        })
        .collect()
}

impl fmt::Display for Estimate {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let v = |x: Option<f64>| x.map_or("     n/a".to_string(), |x| format!("{x:8.4}"));
        let e = |x: Option<f64>| x.map_or("      n/a".to_string(), |x| format!("±{x:8.2e}"));
        writeln!(f, "channel       La   ±stderr        Ld   ±stderr   resid.rms  pixels  cond(A)  fit")?;
        for (k, c) in self.channels.iter().enumerate() {
            writeln!(
                f,
                "{:>7} {} {} {} {} {:>10} {:>7} {:>8} {:?}",
                ["R", "G", "B"][k],
                v(c.la),
                e(c.la_stderr),
                v(c.ld),
                e(c.ld_stderr),
                c.residual_rms.map_or("n/a".into(), |x| format!("{x:.2e}")),
                c.pixels,
                c.condition.map_or("n/a".into(), |x| if x.is_finite() { format!("{x:.1}") } else { "inf".into() }),
                c.fit
            )?;
        }
        write!(f, "status: {} ({:?}, {} usable pixels)", self.status(), self.method, self.pixels)?;
        if let Some(r) = &self.reason {
            write!(f, "\nreason: {r}")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The separable `shadow_edges` marks exactly what the direct (2r + 1)^2 neighbourhood scan
    /// marks, on a pattern with background, fractional and NaN visibility, for several radii.
    #[test]
    fn shadow_edges_match_the_direct_neighbourhood_scan() {
        let (w, h) = (23usize, 17usize);
        let mut seed = 9u64;
        let mut next = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 33) as u32
        };
        let shadow: Vec<f32> = (0..w * h)
            .map(|i| match next() % 11 {
                0 => 0.5,
                1 => f32::NAN,
                _ => ((i % w) / 5 + (i / w) / 4) as f32 % 2.0,
            })
            .collect();
        let normal: Vec<[f32; 3]> =
            (0..w * h).map(|_| if next() % 7 == 0 { [0.0; 3] } else { [0.0, 1.0, 0.0] }).collect();
        let (albedo, radiance, ambient) = (vec![[0.5f32; 3]; w * h], vec![[0.1f32; 3]; w * h], vec![1.0f32; w * h]);
        let inp = EstimateInput {
            width: w as u32,
            height: h as u32,
            albedo: &albedo,
            normal: &normal,
            shadow: &shadow,
            ambient: &ambient,
            radiance: &radiance,
            depth: None,
            sun_direction: [0.0, 1.0, 0.0],
            up: [0.0, 1.0, 0.0],
        };
        for r in 0..4i64 {
            let direct: Vec<bool> = (0..w * h)
                .map(|i| {
                    let s = &shadow;
                    if s[i] > 0.02 && s[i] < 0.98 {
                        return true;
                    }
                    let (x, y) = ((i % w) as i64, (i / w) as i64);
                    (-r..=r).any(|dy| {
                        (-r..=r).any(|dx| {
                            let (xx, yy) = (x + dx, y + dy);
                            let j = (yy * w as i64 + xx) as usize;
                            xx >= 0
                                && yy >= 0
                                && xx < w as i64
                                && yy < h as i64
                                && (s[j] >= 0.5) != (s[i] >= 0.5)
                                && normal[j].iter().any(|&v| v != 0.0)
                        })
                    })
                })
                .collect();
            assert_eq!(shadow_edges(&inp, r as u32), direct, "radius {r}");
        }
    }
}
