//! The gain fit on synthetic photos of known light and known colour errors.

use super::*;

use crate::test_rng::Lcg;

const LA: [f64; 3] = [0.30, 0.35, 0.40];
const LD: [f64; 3] = [1.00, 0.85, 0.80];

/// Pixels of `gains.len()` materials (material i: `counts[i]` pixels, true gain `gains[i]`),
/// half of them sunlit, c spread over [0.3, 1], noise `noise` relative.
fn photo(gains: &[[f64; 3]], counts: &[usize], noise: f64, seed: u64) -> Vec<GainSample> {
    let mut r = Lcg(seed);
    let mut out = vec![];
    for (m, (g, &n)) in gains.iter().zip(counts).enumerate() {
        let rho = [0.3 + 0.1 * m as f64, 0.4, 0.5 - 0.05 * m as f64];
        for _ in 0..n {
            let c = 0.3 + 0.7 * r.next();
            let sun = if r.next() < 0.5 { 0.0 } else { 0.2 + 0.8 * r.next() };
            for k in 0..3 {
                let (x, z) = (rho[k] / std::f64::consts::PI * c, rho[k] / std::f64::consts::PI * sun);
                let y = g[k] * (LA[k] * x + LD[k] * z) * (1.0 + noise * (2.0 * r.next() - 1.0));
                out.push(GainSample { material: m as u16, channel: k, y, sky: x, sun: z });
            }
        }
    }
    out
}

/// The true gains under the fit's convention (pixel-weighted mean 1 over `fitted`), per channel.
fn conventional(gains: &[[f64; 3]], counts: &[usize], fitted: &[bool]) -> Vec<[f64; 3]> {
    let w: f64 = counts.iter().zip(fitted).filter(|(_, &f)| f).map(|(&n, _)| n as f64).sum();
    let mean: [f64; 3] = std::array::from_fn(|k| {
        gains.iter().zip(counts).zip(fitted).filter(|(_, &f)| f).map(|((g, &n), _)| g[k] * n as f64).sum::<f64>() / w
    });
    gains.iter().zip(fitted).map(|(g, &f)| if f { std::array::from_fn(|k| g[k] / mean[k]) } else { *g }).collect()
}

#[test]
fn the_gains_and_the_light_are_recovered() {
    let gains = [[0.88, 0.92, 1.1], [1.12, 1.05, 0.9], [0.95, 1.0, 1.08], [1.07, 0.86, 0.97]];
    let counts = [3000, 2000, 1500, 800];
    let fit = fit_gains(&photo(&gains, &counts, 0.01, 3)).unwrap();
    let truth = conventional(&gains, &counts, &[true; 4]);
    for (g, t) in fit.gains.iter().zip(&truth) {
        for k in 0..3 {
            let err = (g.gain[k] / t[k] - 1.0).abs();
            eprintln!(
                "material {} channel {k}: gain {:.4} (truth {:.4}) +- {:.4}",
                g.material, g.gain[k], t[k], g.stderr[k]
            );
            assert!(err < 0.01, "material {} channel {k}: {:.4} against {:.4}", g.material, g.gain[k], t[k]);
            assert!(g.fitted[k] && g.stderr[k] > 0.0 && g.stderr[k] < 0.01);
            assert!((g.gain[k] - t[k]).abs() < 4.0 * g.stderr[k] + 1e-3, "the stderr {} covers the error", g.stderr[k]);
        }
    }
    // The light carries the common scale: La k_mean, Ld k_mean.
    for k in 0..3 {
        let scale = gains.iter().zip(&counts).map(|(g, &n)| g[k] * n as f64).sum::<f64>() / 7300.0;
        assert!((fit.la[k] / (LA[k] * scale) - 1.0).abs() < 0.01, "La {k}: {}", fit.la[k]);
        assert!((fit.ld[k] / (LD[k] * scale) - 1.0).abs() < 0.01, "Ld {k}: {}", fit.ld[k]);
    }
    assert_eq!(fit.gain(99), [1.0; 3], "a material the fit has not seen keeps 1");
}

#[test]
fn what_the_photo_does_not_support_keeps_gain_one() {
    // Material 2 has 20 pixels: too few, held at 1 (and left out of the convention).
    let gains = [[0.9, 0.9, 0.9], [1.1, 1.1, 1.1], [1.3, 1.3, 1.3]];
    let counts = [3000, 3000, 20];
    let fit = fit_gains(&photo(&gains, &counts, 0.01, 5)).unwrap();
    let g2 = &fit.gains[2];
    assert_eq!((g2.gain, g2.fitted, g2.stderr), ([1.0; 3], [false; 3], [0.0; 3]));
    let truth = conventional(&gains, &counts, &[true, true, false]);
    assert!((fit.gains[0].gain[0] / truth[0][0] - 1.0).abs() < 0.01);
    // One material alone: its gain is the light's scale, fixed by the convention to 1.
    let fit = fit_gains(&photo(&[[0.8; 3]], &[3000], 0.01, 7)).unwrap();
    assert_eq!((fit.gains[0].gain, fit.gains[0].fitted, fit.gains[0].stderr), ([1.0; 3], [false; 3], [0.0; 3]));
    assert!((fit.la[0] / (0.8 * LA[0]) - 1.0).abs() < 0.01);
    // Nothing labelled: an error, not a fit.
    let none: Vec<GainSample> =
        photo(&[[1.0; 3]], &[100], 0.0, 1).into_iter().map(|s| GainSample { material: NO_LABEL, ..s }).collect();
    assert_eq!(fit_gains(&none).unwrap_err(), GainError::NoSamples(0));
}

#[test]
fn labels_round_trip_through_the_alpha() {
    for m in [0usize, 1, 7, 100, 2046] {
        assert_eq!(label_of(label_alpha(m)), m as u16);
    }
    assert_eq!(label_of(label_alpha(5000)), (LABELS - 1) as u16);
    assert_eq!(label_of(0.0), NO_LABEL);
    assert_eq!(label_of(2.0), NO_LABEL, "the inserted object");
}
