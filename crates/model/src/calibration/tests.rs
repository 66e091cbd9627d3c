//! The choice on synthetic photos of known light: a twin of 4 materials over a 96 x 72 image,
//! its photo through a tone curve or the twin's colours off, each pixel's radiance off the
//! model by a relative 2 % (a path tracer's noise and what the model leaves out).

use super::*;

use crate::response::tone;
use crate::rng::Lcg;

const LA: [f64; 3] = [0.30, 0.35, 0.40];
const LD: [f64; 3] = [1.00, 0.85, 0.80];
const W: usize = 96;
const H: usize = 72;

/// The rows of a photo through tone curve `curve` (None: linear radiance) of a twin whose
/// material m's true colour is its own times `gains[m]`.
fn rows(curve: Option<&str>, gains: [[f64; 3]; 4], seed: u64) -> Vec<CalibrationRow> {
    rows_with(curve, gains, 0.02, seed)
}

/// `rows`, each pixel off the model by a relative `misfit`.
fn rows_with(curve: Option<&str>, gains: [[f64; 3]; 4], misfit: f64, seed: u64) -> Vec<CalibrationRow> {
    let mut r = Lcg(seed);
    let albedo = [[0.6, 0.5, 0.4], [0.2, 0.5, 0.2], [0.7, 0.7, 0.7], [0.4, 0.3, 0.5]];
    let mut out = vec![];
    for i in 0..W * H {
        let (x, y) = (i % W, i / W);
        // Materials in patches that cross the tiles; sun and shade on each.
        let m = ((x / 20) + (y / 15)) % 4;
        let c = 0.3 + 0.7 * r.next();
        let sun = if (x / 7 + y / 5) % 2 == 0 { 0.0 } else { 0.2 + 0.8 * r.next() };
        for k in 0..3 {
            let col = albedo[m][k] / std::f64::consts::PI;
            let truth = gains[m][k] * col * (LA[k] * c + LD[k] * sun) * (1.0 + misfit * (2.0 * r.next() - 1.0));
            let value = match curve {
                Some(name) => ((tone::forward(name, 0.9 * truth).unwrap() * 255.0).round() / 255.0) as f32,
                None => truth as f32,
            };
            out.push(CalibrationRow {
                tile: tile_of(i, W, H),
                channel: k as u8,
                value,
                sky: col * c,
                sun: col * sun,
                material: m as u16,
            });
        }
    }
    out
}

const EXACT: [[f64; 3]; 4] = [[1.0; 3]; 4];
const OFF: [[f64; 3]; 4] = [[1.12, 0.95, 1.0], [0.9, 1.08, 1.1], [1.0, 1.0, 0.88], [0.94, 1.1, 1.05]];
const BOTH: Candidate = Candidate { response: true, materials: true };

fn codes() -> Observed {
    Observed::Codes(InverseResponse::srgb())
}

#[test]
fn an_srgb_photo_of_an_exact_twin_needs_nothing() {
    let ch = choose(&rows(Some("srgb"), EXACT, 1), &codes(), Candidate::NONE, BOTH);
    assert_eq!(ch.chosen, Candidate::NONE, "{}", ch.reason);
    assert_eq!(ch.scores.len(), 4);
}

#[test]
fn a_tone_curve_needs_the_response() {
    for curve in ["filmic", "gamma2.6", "s-curve"] {
        let ch = choose(&rows(Some(curve), EXACT, 2), &codes(), Candidate::NONE, BOTH);
        assert_eq!(ch.chosen, Candidate { response: true, materials: false }, "{curve}: {}", ch.reason);
    }
}

#[test]
fn colours_off_need_the_materials() {
    let ch = choose(&rows(None, OFF, 3), &Observed::Radiance, Candidate::NONE, BOTH);
    assert_eq!(ch.chosen, Candidate { response: false, materials: true }, "{}", ch.reason);
    // A linear photo has no response to fit: two candidates.
    assert_eq!(ch.scores.len(), 2, "{:?}", ch.scores);
    let ch = choose(&rows(None, EXACT, 3), &Observed::Radiance, Candidate::NONE, BOTH);
    assert_eq!(ch.chosen, Candidate::NONE, "{}", ch.reason);
}

#[test]
fn both_where_both_are_off() {
    let ch = choose(&rows(Some("filmic"), OFF, 4), &codes(), Candidate::NONE, BOTH);
    assert_eq!(ch.chosen, BOTH, "{}", ch.reason);
}

#[test]
fn a_calibration_not_allowed_is_not_compared() {
    let only = Candidate { response: false, materials: true };
    let ch = choose(&rows(Some("filmic"), EXACT, 5), &codes(), Candidate::NONE, only);
    assert!(ch.scores.iter().all(|s| !s.candidate.response), "{:?}", ch.scores);
}

#[test]
fn too_few_rows_choose_nothing() {
    let few: Vec<CalibrationRow> = rows(Some("filmic"), EXACT, 6).into_iter().take(30).collect();
    let ch = choose(&few, &codes(), Candidate::NONE, BOTH);
    assert_eq!(ch.chosen, Candidate::NONE, "{}", ch.reason);
}

#[test]
fn folds_cover_every_tile_once() {
    let mut seen = [0usize; FOLDS];
    for t in 0..(GRID * GRID) as u8 {
        seen[fold(t)] += 1;
    }
    assert_eq!(seen, [16; FOLDS]);
    assert_eq!(tile_of(W * H - 1, W, H) as usize, GRID * GRID - 1);
}

#[test]
fn a_calibration_asked_for_is_on_in_every_candidate() {
    let response = Candidate { response: true, materials: false };
    let only = Candidate { response: false, materials: true };
    let ch = choose(&rows(Some("filmic"), OFF, 7), &codes(), response, only);
    assert!(ch.scores.iter().all(|s| s.candidate.response), "{:?}", ch.scores);
    assert_eq!(ch.scores.len(), 2);
    assert_eq!(ch.chosen, BOTH, "{}", ch.reason);
}
