//! The alignment's solver (`super`): the residuals and their Jacobian at a level, the
//! robust normal equations with the prior, and Levenberg-Marquardt coarse to fine from a grid
//! of starts.

// The normal equations index small matrices as the formulas write them.
#![allow(clippy::needless_range_loop)]

use super::pyramid::{Level, TILES};
use super::rotation::{rotation_matrix, rotation_vector};
use super::types::{PoseError, PoseSettings, MIN_PIXELS};
use glam::{DMat3, DVec3};

/// The photo's robust scale never goes below this fraction of its mean value (a tenth of an
/// 8-bit step at mid-grey: a floor against a scale of 0 on an exact render, not a noise
/// model).
const SCALE_FLOOR: f64 = 2e-3;

/// Huber's and Tukey's constants on the residual's robust scale (as the light's robust fit).
const HUBER: f64 = 1.345;
pub(super) const TUKEY: f64 = 4.685;

/// Steps a level re-estimates the robust scale over (Huber's), before Tukey's at that scale.
const SCALE_STEPS: usize = 3;

/// A row whose point leaves the photo costs a residual of this many robust scales under
/// Huber's weights; under Tukey's, what any outlier costs (its saturation).
const OUTSIDE: f64 = 3.0;

/// The pose and light being fitted.
#[derive(Clone, Copy)]
pub(super) struct State {
    pub(super) r: DMat3,
    pub(super) t: DVec3,
    pub(super) la: [f64; 3],
    pub(super) ld: [f64; 3],
}

impl State {
    /// A point of the twin camera's frame in the photo camera's: `R X + t`.
    pub(super) fn apply(&self, x: [f64; 3]) -> [f64; 3] {
        (self.r * DVec3::from(x) + self.t).to_array()
    }

    /// The state moved by `d` (rotation first: a left perturbation of the pose, then the light).
    pub(super) fn moved(&self, d: &[f64; 12]) -> State {
        let dr = rotation_matrix([d[0], d[1], d[2]]);
        State {
            r: dr * self.r,
            t: dr * self.t + DVec3::new(d[3], d[4], d[5]),
            la: std::array::from_fn(|k| self.la[k] + d[6 + k]),
            ld: std::array::from_fn(|k| self.ld[k] + d[9 + k]),
        }
    }
}

/// What one pass over a level's points gives.
pub(super) struct Pass {
    pub(super) h: [[f64; 12]; 12],
    pub(super) g: [f64; 12],
    pub(super) cost: f64,
    pub(super) wrr: f64,
    pub(super) used: usize,
    pub(super) tiles: usize,
}

impl Level {
    /// Each residual of `s` with its Jacobian: `each(Some((residual, jacobian)), tile)`; a row
    /// whose point leaves the photo or passes behind its camera gives `each(None, tile)`.
    pub(super) fn residuals(&self, s: &State, mut each: impl FnMut(Option<(f64, &[f64; 12])>, u16)) {
        for p in &self.points {
            let xp = s.apply(p.x);
            if xp[2] <= 1e-6 {
                (0..3).filter(|k| p.channels & (1 << k) != 0).for_each(|_| each(None, p.tile));
                continue;
            }
            let iz = 1.0 / xp[2];
            let (u, v) = (self.cx + self.f * xp[0] * iz, self.cy + self.f * xp[1] * iz);
            // d(u, v) / dX'.
            let du = [self.f * iz, 0.0, -self.f * xp[0] * iz * iz];
            let dv = [0.0, self.f * iz, -self.f * xp[1] * iz * iz];
            for k in 0..3 {
                if p.channels & (1 << k) == 0 {
                    continue;
                }
                let Some((val, gu, gv)) = self.photo.sample(u, v, k) else {
                    each(None, p.tile);
                    continue;
                };
                // dI/dX' = gu du + gv dv; dX'/d(rotation) = -[X']x, dX'/d(translation) = I.
                let di: [f64; 3] = std::array::from_fn(|a| gu * du[a] + gv * dv[a]);
                let mut j = [0.0f64; 12];
                // (di . (w x X')) = w . (X' x di).
                j[0] = xp[1] * di[2] - xp[2] * di[1];
                j[1] = xp[2] * di[0] - xp[0] * di[2];
                j[2] = xp[0] * di[1] - xp[1] * di[0];
                j[3..6].copy_from_slice(&di);
                j[6 + k] = -(p.sky[k] as f64);
                j[9 + k] = -(p.sun[k] as f64);
                let r = val - s.la[k] * p.sky[k] as f64 - s.ld[k] * p.sun[k] as f64;
                each(Some((r, &j)), p.tile);
            }
        }
    }

    /// The robust scale of `s`'s residuals: 1.4826 median |r|.
    pub(super) fn scale(&self, s: &State) -> f64 {
        let mut a = Vec::with_capacity(self.points.len() * 3);
        self.residuals(s, |r, _| a.extend(r.map(|(r, _)| r.abs())));
        if a.is_empty() {
            return 0.0;
        }
        let k = a.len() / 2;
        1.4826 * *a.select_nth_unstable_by(k, |x, y| x.total_cmp(y)).1
    }

    /// The Huber-weighted normal equations and cost of `s` at `scale`, with the prior of
    /// widths `prior` (rotation per axis in radians, then translation) in the residual's units.
    pub(super) fn pass(&self, s: &State, scale: f64, prior: [f64; 6], tukey: bool) -> Pass {
        let mut p = Pass { h: [[0.0; 12]; 12], g: [0.0; 12], cost: 0.0, wrr: 0.0, used: 0, tiles: 0 };
        // The prior on the pose so far (its Jacobian taken as the identity: small angles).
        let w = rotation_vector(&s.r);
        let theta = [w[0], w[1], w[2], s.t.x, s.t.y, s.t.z];
        for a in 0..6 {
            let k = scale * scale / (prior[a] * prior[a]);
            p.h[a][a] += k;
            p.g[a] += k * theta[a];
            p.cost += 0.5 * k * theta[a] * theta[a];
        }
        let mut seen = [false; TILES * TILES];
        // A row outside the photo costs what a residual of `OUTSIDE` scales does: leaving the
        // picture is no way to lower the cost.
        let outside =
            if tukey { scale * scale * TUKEY * TUKEY / 6.0 } else { scale * scale * HUBER * (OUTSIDE - 0.5 * HUBER) };
        self.residuals(s, |row, tile| {
            let Some((r, j)) = row else {
                p.cost += outside;
                return;
            };
            let u = r.abs() / scale;
            let (w, rho) = if tukey {
                // Tukey's biweight: a row past TUKEY scales has no say (a point the photo shows
                // as sky, or hides), where Huber's still pulls with a constant force.
                let q = (u / TUKEY).min(1.0);
                let v = 1.0 - q * q;
                (v * v, scale * scale * TUKEY * TUKEY / 6.0 * (1.0 - v * v * v))
            } else if u <= HUBER {
                (1.0, 0.5 * r * r)
            } else {
                (HUBER / u, scale * scale * HUBER * (u - 0.5 * HUBER))
            };
            for a in 0..12 {
                if j[a] == 0.0 {
                    continue;
                }
                for b in a..12 {
                    p.h[a][b] += w * j[a] * j[b];
                }
                p.g[a] += w * j[a] * r;
            }
            p.cost += rho;
            p.wrr += w * r * r;
            p.used += 1;
            seen[tile as usize % (TILES * TILES)] = true;
        });
        for a in 0..12 {
            for b in 0..a {
                p.h[a][b] = p.h[b][a];
            }
        }
        p.tiles = seen.iter().filter(|s| **s).count();
        p
    }
}

/// `h + lambda diag(h)` solved for `-g`; None when singular. An unknown no row measures (a
/// channel with no rows: its diagonal 0) is pinned by a unit diagonal, so the rest still move.
pub(super) fn damped_step(h: &[[f64; 12]; 12], g: &[f64; 12], lambda: f64) -> Option<[f64; 12]> {
    let sys: Vec<Vec<f64>> = (0..12)
        .map(|a| {
            let mut row: Vec<f64> = (0..12)
                .map(|b| match (a == b, h[a][a] > 0.0) {
                    (false, _) => h[a][b],
                    (true, true) => h[a][a] * (1.0 + lambda),
                    (true, false) => 1.0,
                })
                .collect();
            row.push(-g[a]);
            row
        })
        .collect();
    let x = crate::response::solve_system(sys)?;
    x.iter().all(|v| v.is_finite()).then(|| std::array::from_fn(|a| x[a]))
}

/// The coarse-to-fine descent over the levels with enough to align (finest first).
pub(super) struct Descent<'a> {
    pub(super) levels: Vec<&'a Level>,
    pub(super) prior: [f64; 6],
    pub(super) floor: f64,
    pub(super) iterations: usize,
    /// The pose held where it starts (the light alone fitted): the held-out test's "no
    /// correction". Its steps then end on the light's convergence, not the pose's.
    pub(super) pinned: bool,
}

/// Starts the descent keeps of the coarse grid (besides no correction).
pub(super) const STARTS: usize = 3;

impl<'a> Descent<'a> {
    /// The descent over `levels` (finest first; those with too few points to align left out)
    /// with `settings`' prior and iterations, its scale floor from `photo`'s mean value.
    pub(super) fn new(levels: Vec<&'a Level>, photo: &[[f32; 3]], settings: &PoseSettings) -> Descent<'a> {
        let finite = photo.iter().flatten().filter(|v| v.is_finite());
        let (sum, n) = finite.fold((0.0, 0usize), |(s, n), v| (s + v.abs() as f64, n + 1));
        let (pr, pt) = (settings.prior_deg.to_radians(), settings.prior_distance);
        Descent {
            levels: levels.into_iter().filter(|l| l.points.len() >= MIN_PIXELS).collect(),
            prior: [pr, pr, pr, pt, pt, pt],
            floor: SCALE_FLOOR * sum / n.max(1) as f64,
            iterations: settings.iterations,
            pinned: false,
        }
    }

    /// This descent with the pose held at its start.
    pub(super) fn pinned(self) -> Descent<'a> {
        Descent { pinned: true, ..self }
    }

    /// From `start` and the best few of a grid of starts at the coarsest level (a periodic
    /// texture, bricks, has minima a period apart), the state that ends with the lowest cost at
    /// the finest level, and the iterations over all starts.
    pub(super) fn fit(&self, start: &State, prior_deg: f64) -> Result<(State, usize), PoseError> {
        let Some(&finest) = self.levels.first() else { return Err(PoseError::Degenerate) };
        let mut iterations = 0;
        let mut ends = vec![];
        for s0 in self.starts(start, prior_deg) {
            // A start that fails (a zero robust scale) is one fewer candidate, not the end.
            if let Ok((s, its)) = self.descend(s0) {
                iterations += its;
                ends.push(s);
            }
        }
        let common = ends.iter().map(|s| finest.scale(s)).fold(f64::INFINITY, f64::min).max(self.floor);
        let cost = |s: &State| finest.pass(s, common, self.prior, true).cost;
        let best = ends.iter().min_by(|a, b| cost(a).total_cmp(&cost(b))).ok_or(PoseError::Degenerate)?;
        Ok((*best, iterations))
    }

    /// The starts: no correction, and the best `STARTS` of a grid of rotations (tilt, pan and
    /// roll, 7 x 7 x 7 over the prior's width, steps of a third of it), each with its light
    /// refitted, scored by the robust cost at the coarsest level. Roll matters: over a ground
    /// plane a roll and a sideways move shift the near and the far rows alike, and a texture
    /// puts minima along that valley.
    pub(super) fn starts(&self, start: &State, prior_deg: f64) -> Vec<State> {
        let coarsest = *self.levels.last().expect("a level");
        let scale = coarsest.scale(start).max(self.floor);
        let step = (prior_deg / 3.0).to_radians();
        let grid = || -3..=3i32;
        let mut scored: Vec<(f64, State)> = grid()
            .flat_map(|i| grid().flat_map(move |j| grid().map(move |k| (i, j, k))))
            .filter(|&c| c != (0, 0, 0))
            .map(|(i, j, k)| {
                let w = [i as f64 * step, j as f64 * step, k as f64 * step];
                let s = coarsest.refit_light(&State { r: rotation_matrix(w), ..*start });
                (coarsest.pass(&s, scale, self.prior, true).cost, s)
            })
            .collect();
        scored.sort_by(|a, b| a.0.total_cmp(&b.0));
        std::iter::once(*start).chain(scored.into_iter().take(STARTS).map(|(_, s)| s)).collect()
    }

    /// Levenberg-Marquardt from `s`, coarse to fine; the state and the iterations taken.
    pub(super) fn descend(&self, mut s: State) -> Result<(State, usize), PoseError> {
        let mut iterations = 0;
        for level in self.levels.iter().rev() {
            let mut lambda = 1e-4;
            let mut scale = 0.0;
            for it in 0..self.iterations {
                iterations += 1;
                // The robust scale re-estimated over the first steps (Huber's), then held
                // (Tukey's): re-estimated as the residuals shrink it makes every row an outlier
                // and the steps an L1 crawl. Never below the floor (`SCALE_FLOOR`).
                let tukey = it >= SCALE_STEPS;
                if !tukey {
                    scale = level.scale(&s).max(self.floor);
                }
                // `!(x > y)`: a NaN fails too.
                #[allow(clippy::neg_cmp_op_on_partial_ord)]
                if !(scale > 0.0) {
                    return Err(PoseError::Degenerate);
                }
                let mut here = level.pass(&s, scale, self.prior, tukey);
                if self.pinned {
                    // The pose's unknowns out of the step: it solves for the light alone.
                    for a in 0..6 {
                        here.g[a] = 0.0;
                        for b in 0..12 {
                            here.h[a][b] = 0.0;
                            here.h[b][a] = 0.0;
                        }
                        here.h[a][a] = 1.0;
                    }
                }
                let mut moved = None;
                for _ in 0..8 {
                    let Some(d) = damped_step(&here.h, &here.g, lambda) else {
                        lambda *= 10.0;
                        continue;
                    };
                    let cand = s.moved(&d);
                    let there = level.pass(&cand, scale, self.prior, tukey);
                    if there.used > 0 && there.cost < here.cost {
                        moved = Some((cand, d));
                        lambda = (lambda / 3.0).max(1e-9);
                        break;
                    }
                    lambda *= 4.0;
                }
                let Some((cand, d)) = moved else { break };
                s = cand;
                let depth = level.points[0].x[2].abs().max(1.0);
                let light = s.la.iter().chain(&s.ld).fold(0.0f64, |m, v| m.max(v.abs())).max(1e-12);
                let done = if self.pinned {
                    d[6..12].iter().all(|v| v.abs() < 1e-9 * light)
                } else {
                    DVec3::from_slice(&d[0..3]).length() < 1e-7 && DVec3::from_slice(&d[3..6]).length() < 1e-7 * depth
                };
                if done {
                    break;
                }
            }
        }
        Ok((s, iterations))
    }
}

impl Level {
    /// `s` with the light refitted by plain least squares at its pose (each channel's La, Ld).
    pub(super) fn refit_light(&self, s: &State) -> State {
        let mut xx = [[[0.0f64; 2]; 2]; 3];
        let mut xy = [[0.0f64; 2]; 3];
        for p in &self.points {
            let xp = s.apply(p.x);
            if xp[2] <= 1e-6 {
                continue;
            }
            let (u, v) = (self.cx + self.f * xp[0] / xp[2], self.cy + self.f * xp[1] / xp[2]);
            for k in 0..3 {
                if p.channels & (1 << k) == 0 {
                    continue;
                }
                let Some((val, _, _)) = self.photo.sample(u, v, k) else { continue };
                let x = [p.sky[k] as f64, p.sun[k] as f64];
                for a in 0..2 {
                    for b in 0..2 {
                        xx[k][a][b] += x[a] * x[b];
                    }
                    xy[k][a] += x[a] * val;
                }
            }
        }
        let mut out = *s;
        for k in 0..3 {
            let m = xx[k];
            let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
            if det > 1e-12 * (m[0][0] * m[1][1]).max(f64::MIN_POSITIVE) {
                out.la[k] = (m[1][1] * xy[k][0] - m[0][1] * xy[k][1]) / det;
                out.ld[k] = (m[0][0] * xy[k][1] - m[1][0] * xy[k][0]) / det;
            }
        }
        out
    }
}
