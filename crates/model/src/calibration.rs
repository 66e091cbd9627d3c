//! Which calibrations a photo needs (`--calibrate auto`, issue 34): the camera's response
//! (`response`) and the materials' gains (`materials`) are each a model larger than the one
//! without it, and each is taken only where the photo's held-out residual over image tiles
//! says so. (The camera's pose has its own held-out test, `pose::held_out`: it needs the
//! depth, not these rows.)
//!
//! The rows are the photo's usable pixel-channels with the model's columns (bounce light
//! included: a calibration must not be chosen to stand in for bounce light the model lacks)
//! and the material there. The image's 8 x 8 tiles fall into 4 folds (a tile's column and
//! row parity); per fold, each candidate is fitted to the other folds' rows and predicts the
//! fold's values: through the candidate's curve back into the photo's codes for an 8-bit
//! photo (the residual is in the space the photo was measured in, the same for every
//! candidate), as radiance for a linear one. The residuals are scored robustly (Tukey's
//! biweight at one scale for every candidate): a pixel no candidate explains, such as a sun
//! shadow's edge where the digital view and the photo disagree, counts alike for all. The
//! fewest calibrations whose summed held-out residual is within `CALIBRATION_MARGIN` of the
//! best win.

use crate::materials::{fit_gains, GainSample};
use crate::response::{fit_light, fit_response, ForwardCurve, InverseResponse, ResponseSample, MIN_CODE};
use serde::Serialize;

/// Tiles per side of the held-out test (as the estimator's jackknife and the pose's).
pub const GRID: usize = 8;
/// Folds of the held-out test: the tiles by column parity and row parity.
pub const FOLDS: usize = 4;
/// A candidate with more calibrations must lower the held-out residual by more than this
/// fraction of the best to be chosen over one with fewer (as `--bounces auto` and `--sky auto`
/// choose).
pub const CALIBRATION_MARGIN: f64 = 0.02;

/// One usable pixel-channel: its tile (`GRID` x `GRID`, row-major), channel, the photo's value
/// there (an 8-bit photo's code, or a linear photo's radiance), the model's columns (rho/pi
/// included) and its material label.
#[derive(Clone, Copy, Debug)]
pub struct CalibrationRow {
    pub tile: u8,
    pub channel: u8,
    pub value: f32,
    pub sky: f64,
    pub sun: f64,
    pub material: u16,
}

/// How the rows' values were measured.
#[derive(Clone, Debug)]
pub enum Observed {
    /// An 8-bit photo's codes, read through this curve unless the response is fitted.
    Codes(InverseResponse),
    /// A linear photo's radiance (no response to fit).
    Radiance,
}

/// A set of calibrations.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Candidate {
    pub response: bool,
    pub materials: bool,
}

impl Candidate {
    pub const NONE: Candidate = Candidate { response: false, materials: false };

    /// Its name in reports: `none`, `response`, `materials`, `response+materials`.
    pub fn name(&self) -> String {
        match (self.response, self.materials) {
            (false, false) => "none".into(),
            (true, false) => "response".into(),
            (false, true) => "materials".into(),
            (true, true) => "response+materials".into(),
        }
    }

    /// How many calibrations it makes.
    fn size(&self) -> usize {
        self.response as usize + self.materials as usize
    }
}

/// One candidate's held-out residual (None: it could not be fitted on some fold).
#[derive(Clone, Debug, Serialize)]
pub struct CandidateScore {
    pub candidate: Candidate,
    pub held_out: Option<f64>,
}

/// The candidates compared, and the choice with its reason.
#[derive(Clone, Debug, Serialize)]
pub struct Choice {
    pub scores: Vec<CandidateScore>,
    pub chosen: Candidate,
    pub reason: String,
}

/// The fold of a tile: its column's parity and its row's.
fn fold(tile: u8) -> usize {
    let (x, y) = (tile as usize % GRID, tile as usize / GRID);
    x % 2 + 2 * (y % 2)
}

/// The tile of pixel `i` of a `w` x `h` image.
pub fn tile_of(i: usize, w: usize, h: usize) -> u8 {
    let (x, y) = (i % w.max(1), i / w.max(1));
    let tx = (x * GRID / w.max(1)).min(GRID - 1);
    let ty = (y * GRID / h.max(1)).min(GRID - 1);
    (ty * GRID + tx) as u8
}

/// Whether a row takes part: an 8-bit value neither crushed nor blown (the response's own
/// rule), any finite radiance.
fn usable(r: &CalibrationRow, observed: &Observed) -> bool {
    let finite = r.value.is_finite() && r.sky.is_finite() && r.sun.is_finite();
    finite
        && match observed {
            Observed::Codes(_) => r.value > MIN_CODE && r.value < 1.0,
            Observed::Radiance => true,
        }
}

/// The candidate fitted to `train`: per row, the predicted value.
struct Fitted {
    curve: Option<InverseResponse>,
    gains: Option<crate::materials::GainFit>,
    la: [f64; 3],
    ld: [f64; 3],
}

impl Fitted {
    fn new(train: &[CalibrationRow], observed: &Observed, c: Candidate) -> Option<Fitted> {
        let sample = |r: &CalibrationRow| ResponseSample {
            channel: r.channel as usize,
            code: r.value,
            sky: r.sky,
            sun: r.sun,
            tile: r.tile as u32,
        };
        let curve = match (observed, c.response) {
            (Observed::Radiance, true) => return None,
            (Observed::Radiance, false) => None,
            (Observed::Codes(_), true) => Some(fit_response(train.iter().map(sample)).ok()?.response),
            (Observed::Codes(g), false) => Some(g.clone()),
        };
        let y = |r: &CalibrationRow| curve.as_ref().map_or(r.value as f64, |g| g.eval(r.value as f64));
        if c.materials {
            let samples: Vec<GainSample> = train
                .iter()
                .map(|r| GainSample {
                    material: r.material,
                    channel: r.channel as usize,
                    y: y(r),
                    sky: r.sky,
                    sun: r.sun,
                })
                .collect();
            let fit = fit_gains(&samples).ok()?;
            return Some(Fitted { curve, la: fit.la, ld: fit.ld, gains: Some(fit) });
        }
        // A linear photo's values through the identity: the plain fit of the values themselves.
        let g = curve.clone().unwrap_or_else(InverseResponse::linear);
        let (la, ld) = fit_light(&g, train.iter().map(sample)).ok()?;
        Some(Fitted { curve, gains: None, la, ld })
    }

    /// The residuals of `test` in the photo's own values.
    fn residuals(&self, test: &[CalibrationRow]) -> Vec<f64> {
        let forward = self.curve.as_ref().map(ForwardCurve::new);
        test.iter()
            .map(|r| {
                let k = r.channel as usize;
                let gain = self.gains.as_ref().map_or(1.0, |g| g.gain(r.material)[k]);
                let y = gain * (self.la[k] * r.sky + self.ld[k] * r.sun);
                let v = forward.as_ref().map_or(y, |f| f.code(y));
                r.value as f64 - v
            })
            .collect()
    }
}

/// Tukey's biweight constant on the robust scale (as the estimator's and the pose's).
const TUKEY: f64 = 4.685;

/// Twice Tukey's biweight loss of `r` at `scale`: `r^2` for a small residual, a constant past
/// `TUKEY` scales (a pixel no candidate explains, a shadow edge the views disagree on, counts
/// alike for every candidate).
fn loss(r: f64, scale: f64) -> f64 {
    let c = TUKEY * scale;
    let q = (r / c).clamp(-1.0, 1.0);
    let v = 1.0 - q * q;
    c * c / 3.0 * (1.0 - v * v * v)
}

/// 1.4826 times the median absolute value.
fn robust_scale(r: &[f64]) -> f64 {
    let mut a: Vec<f64> = r.iter().map(|v| v.abs()).collect();
    if a.is_empty() {
        return 0.0;
    }
    let k = a.len() / 2;
    1.4826 * *a.select_nth_unstable_by(k, |x, y| x.total_cmp(y)).1
}

/// The rows that take part (`usable`).
fn usable_rows(rows: &[CalibrationRow], observed: &Observed) -> Vec<CalibrationRow> {
    rows.iter().filter(|r| usable(r, observed)).copied().collect()
}

/// The held-out residual of each of `candidates` over `rows` (module docs): per fold, twice
/// Tukey's loss of each residual at one scale for all (the smallest candidate's robust scale
/// there), summed. None for a candidate that cannot be fitted on some fold (too few samples,
/// no material to tell apart, a linear photo's response).
pub fn held_out(rows: &[CalibrationRow], observed: &Observed, candidates: &[Candidate]) -> Vec<Option<f64>> {
    let rows = usable_rows(rows, observed);
    let mut score: Vec<Option<f64>> = vec![Some(0.0); candidates.len()];
    for f in 0..FOLDS {
        let (test, train): (Vec<CalibrationRow>, Vec<CalibrationRow>) = rows.iter().partition(|r| fold(r.tile) == f);
        if test.is_empty() {
            return vec![None; candidates.len()];
        }
        let res: Vec<Option<Vec<f64>>> =
            candidates.iter().map(|&c| Fitted::new(&train, observed, c).map(|m| m.residuals(&test))).collect();
        let mean = test.iter().map(|r| (r.value as f64).abs()).sum::<f64>() / test.len() as f64;
        // The smallest candidate's scale: what the others are asked to explain is inside it
        // (the smallest scale of all would make their misfit outliers). Never below a
        // millionth of the mean value: an exact fit has no scale of its own.
        let Some(first) = res.first().and_then(|r| r.as_ref()) else { return vec![None; candidates.len()] };
        let scale = robust_scale(first).max(1e-6 * mean);
        for (s, r) in score.iter_mut().zip(&res) {
            *s = match (*s, r) {
                (Some(acc), Some(r)) => Some(acc + r.iter().map(|&v| loss(v, scale)).sum::<f64>()),
                _ => None,
            };
        }
    }
    score
}

/// The candidates compared on `rows`, and the choice (module docs): each calibration of
/// `forced` on in every candidate (asked for by its own flag), each of `allowed` on or off. A
/// response is no candidate for a linear photo.
pub fn choose(rows: &[CalibrationRow], observed: &Observed, forced: Candidate, allowed: Candidate) -> Choice {
    let linear = matches!(observed, Observed::Radiance);
    let may = |on: bool, forced: bool, allowed: bool| forced == on || (allowed && !forced);
    let mut candidates: Vec<Candidate> = Vec::new();
    for materials in [false, true] {
        for response in [false, true] {
            let c = Candidate { response, materials };
            let fits = may(response, forced.response, allowed.response && !linear)
                && may(materials, forced.materials, allowed.materials);
            if fits {
                candidates.push(c);
            }
        }
    }
    candidates.sort_by_key(|c| c.size());
    let scores: Vec<CandidateScore> = candidates
        .iter()
        .zip(held_out(rows, observed, &candidates))
        .map(|(&candidate, held_out)| CandidateScore { candidate, held_out })
        .collect();
    let best = scores.iter().filter_map(|s| s.held_out).fold(f64::INFINITY, f64::min);
    let slack = CALIBRATION_MARGIN * best;
    let space = if linear { "radiance" } else { "the photo's codes" };
    let list = |best: f64| {
        scores
            .iter()
            .map(|s| match s.held_out {
                Some(h) if best > 0.0 => format!("{} {:.4}", s.candidate.name(), h / best),
                Some(h) => format!("{} {h:.3e}", s.candidate.name()),
                None => format!("{} n/a", s.candidate.name()),
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
    let (chosen, reason) = if !best.is_finite() {
        (Candidate::NONE, "no candidate could be fitted on every fold of the tiles: none".to_string())
    } else {
        let pick = scores
            .iter()
            .find(|s| s.held_out.is_some_and(|h| h <= best + slack))
            .map_or(Candidate::NONE, |s| s.candidate);
        let why = format!(
            "robust held-out residual in {space} over {GRID}x{GRID} image tiles in {FOLDS} folds, relative to the best ({}): the fewest calibrations within {:.0} % of the best",
            list(best),
            100.0 * CALIBRATION_MARGIN
        );
        (pick, why)
    };
    Choice { scores, chosen, reason }
}

#[cfg(test)]
mod tests;
