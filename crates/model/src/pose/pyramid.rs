//! The alignment's pyramid (`super`): the digital view's points and the photo, each level
//! half the last's size after a binomial low-pass.

// The taps and sums index small arrays as the formulas write them.
#![allow(clippy::needless_range_loop)]

use super::types::{PoseRow, PoseSettings, PoseView};

/// A pyramid level under this many pixels a side is not made.
const MIN_SIDE: usize = 12;

/// Tiles per side whose pixels count as one independent unit in the uncertainty.
pub(super) const TILES: usize = 8;

/// A point of the digital view at one level: where it is, its columns, which channels it has.
#[derive(Clone, Copy)]
pub(super) struct Point {
    pub(super) x: [f64; 3],
    pub(super) sky: [f32; 3],
    pub(super) sun: [f32; 3],
    pub(super) channels: u8,
    pub(super) tile: u16,
}

/// One level of the photo: its size and values.
#[derive(Clone)]
pub(super) struct PhotoLevel {
    pub(super) w: usize,
    pub(super) h: usize,
    pub(super) value: Vec<[f32; 3]>,
}

/// One level of both images and its intrinsics.
pub(super) struct Level {
    pub(super) photo: PhotoLevel,
    pub(super) points: Vec<Point>,
    pub(super) f: f64,
    pub(super) cx: f64,
    pub(super) cy: f64,
}

impl Level {
    /// This level with only the points of the tiles `keep` takes (the held-out test's
    /// folds), the photo whole.
    pub(super) fn split(&self, keep: impl Fn(u16) -> bool) -> Level {
        Level {
            photo: self.photo.clone(),
            points: self.points.iter().filter(|p| keep(p.tile)).copied().collect(),
            f: self.f,
            cx: self.cx,
            cy: self.cy,
        }
    }
}

/// Per-pixel twin data at one level (before points are made of it).
#[derive(Clone)]
pub(super) struct TwinImage {
    pub(super) w: usize,
    pub(super) h: usize,
    pub(super) depth: Vec<f32>,
    pub(super) sky: Vec<[f32; 3]>,
    pub(super) sun: Vec<[f32; 3]>,
    pub(super) channels: Vec<u8>,
}

impl TwinImage {
    pub(super) fn new(view: &PoseView<'_>, rows: &[PoseRow]) -> TwinImage {
        let (w, h) = (view.width as usize, view.height as usize);
        let mut t = TwinImage {
            w,
            h,
            depth: view.depth.to_vec(),
            sky: vec![[0.0; 3]; w * h],
            sun: vec![[0.0; 3]; w * h],
            channels: vec![0; w * h],
        };
        for r in rows {
            let (i, k) = (r.pixel as usize, r.channel as usize);
            if i < w * h && k < 3 && r.sky.is_finite() && r.sun.is_finite() {
                t.sky[i][k] = r.sky;
                t.sun[i][k] = r.sun;
                t.channels[i] |= 1 << k;
            }
        }
        for i in 0..w * h {
            let d = t.depth[i];
            if !(d.is_finite() && d > 0.0) {
                t.channels[i] = 0;
            }
        }
        t
    }

    /// Whether pixel i has geometry, and so do its 8 neighbours, with no depth edge between
    /// them: on a plane the inverse depth is affine in the image, so its second difference
    /// across i (each axis and diagonal) stays within 5 % of i's own. A point by a silhouette or
    /// a depth edge would be compared with the photo's values across the edge (the sky, a
    /// farther surface) that its model does not predict, and those pull the pose towards
    /// hiding them.
    pub(super) fn interior(&self, i: usize) -> bool {
        let (x, y) = (i % self.w, i / self.w);
        if self.channels[i] == 0 || x == 0 || y == 0 || x + 1 >= self.w || y + 1 >= self.h {
            return false;
        }
        let at = |dx: isize, dy: isize| (y as isize + dy) as usize * self.w + (x as isize + dx) as usize;
        if (0..9).any(|k| self.channels[at(k % 3 - 1, k / 3 - 1)] == 0) {
            return false;
        }
        let inv = |j: usize| 1.0 / self.depth[j] as f64;
        let c = inv(i);
        [(1, 0), (0, 1), (1, 1), (1, -1)]
            .iter()
            .all(|&(dx, dy)| (inv(at(dx, dy)) + inv(at(-dx, -dy)) - 2.0 * c).abs() <= 0.05 * c)
    }

    /// Half the size through `taps2` (16 taps), where all 16 have the channel (a depth edge's
    /// average is a point on neither side: `interior` leaves it out at the next level).
    pub(super) fn half(&self) -> TwinImage {
        let (w, h) = (self.w / 2, self.h / 2);
        let mut t = TwinImage {
            w,
            h,
            depth: vec![0.0; w * h],
            sky: vec![[0.0; 3]; w * h],
            sun: vec![[0.0; 3]; w * h],
            channels: vec![0; w * h],
        };
        for y in 0..h {
            for x in 0..w {
                let taps = taps2(x, y, self.w, self.h);
                let mut ch = 0x7u8;
                taps.iter().for_each(|&(j, _)| ch &= self.channels[j]);
                if ch == 0 {
                    continue;
                }
                let i = y * w + x;
                t.channels[i] = ch;
                t.depth[i] = taps.iter().map(|&(j, wt)| wt * self.depth[j]).sum();
                for k in 0..3 {
                    t.sky[i][k] = taps.iter().map(|&(j, wt)| wt * self.sky[j][k]).sum();
                    t.sun[i][k] = taps.iter().map(|&(j, wt)| wt * self.sun[j][k]).sum();
                }
            }
        }
        t
    }
}

/// The taps of output pixel x of a half-size level: inputs 2x - 1 ..= 2x + 2 weighted 1, 3,
/// 3, 1 (/ 8), clamped at the borders. A binomial low-pass before the decimation: a 2x2 box
/// lets a periodic texture (bricks) alias, and an aliased pattern has minima a period apart.
pub(super) fn taps(x: usize, n: usize) -> [(usize, f32); 4] {
    let at = |d: isize| (2 * x as isize + d).clamp(0, n as isize - 1) as usize;
    [(at(-1), 0.125), (at(0), 0.375), (at(1), 0.375), (at(2), 0.125)]
}

/// `taps` in both axes: 16 (index, weight) pairs into a `w` x `h` image.
pub(super) fn taps2(x: usize, y: usize, w: usize, h: usize) -> Vec<(usize, f32)> {
    let (tx, ty) = (taps(x, w), taps(y, h));
    ty.iter().flat_map(|&(yy, wy)| tx.iter().map(move |&(xx, wx)| (yy * w + xx, wy * wx))).collect()
}

impl PhotoLevel {
    pub(super) fn new(w: usize, h: usize, value: Vec<[f32; 3]>) -> PhotoLevel {
        PhotoLevel { w, h, value }
    }

    pub(super) fn half(&self) -> PhotoLevel {
        let (w, h) = (self.w / 2, self.h / 2);
        let v = (0..w * h)
            .map(|i| {
                // A value that is not finite (a clipped pixel: the caller's NaN) is left out and
                // the rest renormalised; with none left the coarse pixel is NaN too.
                let taps = taps2(i % w, i / w, self.w, self.h);
                std::array::from_fn(|k| {
                    let (sum, wsum) = taps
                        .iter()
                        .filter(|&&(j, _)| self.value[j][k].is_finite())
                        .fold((0.0f32, 0.0f32), |(s, n), &(j, wt)| (s + wt * self.value[j][k], n + wt));
                    if wsum > 0.0 {
                        sum / wsum
                    } else {
                        f32::NAN
                    }
                })
            })
            .collect();
        PhotoLevel::new(w, h, v)
    }

    /// Value and gradient of channel `k` at continuous `(u, v)` (pixel i's centre at i + 0.5),
    /// bilinear; None outside the image's centres or where a tap is not finite (clipped).
    pub(super) fn sample(&self, u: f64, v: f64, k: usize) -> Option<(f64, f64, f64)> {
        let (x, y) = (u - 0.5, v - 0.5);
        // In floating point first: a huge or infinite coordinate must not reach the cast.
        if !(x >= 0.0 && y >= 0.0 && x < (self.w as f64 - 1.0) && y < (self.h as f64 - 1.0)) {
            return None;
        }
        let (x0, y0) = (x.floor() as usize, y.floor() as usize);
        if x0 + 1 >= self.w || y0 + 1 >= self.h {
            return None;
        }
        let (fx, fy) = (x - x0 as f64, y - y0 as f64);
        let i = y0 * self.w + x0;
        let (a, b, c, d) = (
            self.value[i][k] as f64,
            self.value[i + 1][k] as f64,
            self.value[i + self.w][k] as f64,
            self.value[i + self.w + 1][k] as f64,
        );
        if !(a.is_finite() && b.is_finite() && c.is_finite() && d.is_finite()) {
            return None;
        }
        let val = (a * (1.0 - fx) + b * fx) * (1.0 - fy) + (c * (1.0 - fx) + d * fx) * fy;
        // The interpolant's own derivatives: the Jacobian of the residual that is evaluated.
        let gu = (b - a) * (1.0 - fy) + (d - c) * fy;
        let gv = (c - a) * (1.0 - fx) + (d - b) * fx;
        Some((val, gu, gv))
    }
}

/// Both images' pyramids, finest first, down to `MIN_SIDE`.
pub(super) fn pyramid(
    view: &PoseView<'_>,
    rows: &[PoseRow],
    photo: &[[f32; 3]],
    settings: &PoseSettings,
) -> Vec<Level> {
    let (w, h) = (view.width as usize, view.height as usize);
    let f0 = (h as f64 / 2.0) / (view.fov_y_deg.to_radians() / 2.0).tan();
    // Non-finite values (clipped pixels, as the caller marks them) stay NaN: no tap takes them.
    let clean: Vec<[f32; 3]> = photo.iter().map(|p| p.map(|v| if v.is_finite() { v } else { f32::NAN })).collect();
    let mut levels: Vec<Level> = Vec::new();
    let (mut twin, mut img) = (TwinImage::new(view, rows), PhotoLevel::new(w, h, clean));
    for l in 0..settings.levels.max(1) {
        let scale = (1u32 << l) as f64;
        let (f, cx, cy) = (f0 / scale, w as f64 / 2.0 / scale, h as f64 / 2.0 / scale);
        let points = (0..twin.w * twin.h)
            .filter(|&i| twin.interior(i))
            .map(|i| {
                let (px, py) = ((i % twin.w) as f64 + 0.5, (i / twin.w) as f64 + 0.5);
                let d = twin.depth[i] as f64;
                let tx = (((i % twin.w) * TILES) / twin.w).min(TILES - 1);
                let ty = (((i / twin.w) * TILES) / twin.h).min(TILES - 1);
                Point {
                    x: [(px - cx) / f * d, (py - cy) / f * d, d],
                    sky: twin.sky[i],
                    sun: twin.sun[i],
                    channels: twin.channels[i],
                    tile: (ty * TILES + tx) as u16,
                }
            })
            .collect();
        let next = (twin.half(), img.half());
        levels.push(Level { photo: img, points, f, cx, cy });
        if next.0.w < MIN_SIDE || next.0.h < MIN_SIDE {
            break;
        }
        (twin, img) = next;
    }
    levels
}
