//! The gain fit on synthetic photos of known light and known colour errors.

use super::*;

use crate::rng::Lcg;

const LA: [f64; 3] = [0.30, 0.35, 0.40];
const LD: [f64; 3] = [1.00, 0.85, 0.80];

/// Pixels of `gains.len()` materials (material i: `counts[i]` pixels, true gain `gains[i]`),
/// half of them sunlit, c spread over [0.3, 1], noise `noise` relative.
fn photo(gains: &[[f64; 3]], counts: &[usize], noise: f64, seed: u64) -> Vec<GainSample> {
    photo_lit(gains, counts, noise, seed, LA, LD)
}

/// `photo` under another light.
fn photo_lit(
    gains: &[[f64; 3]],
    counts: &[usize],
    noise: f64,
    seed: u64,
    la: [f64; 3],
    ld: [f64; 3],
) -> Vec<GainSample> {
    let mut r = Lcg(seed);
    let mut out = vec![];
    for (m, (g, &n)) in gains.iter().zip(counts).enumerate() {
        let rho = [0.3 + 0.1 * m as f64, 0.4, 0.5 - 0.05 * m as f64];
        for _ in 0..n {
            let c = 0.3 + 0.7 * r.next();
            let sun = if r.next() < 0.5 { 0.0 } else { 0.2 + 0.8 * r.next() };
            for k in 0..3 {
                let (x, z) = (rho[k] / std::f64::consts::PI * c, rho[k] / std::f64::consts::PI * sun);
                let y = g[k] * (la[k] * x + ld[k] * z) * (1.0 + noise * (2.0 * r.next() - 1.0));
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

#[test]
fn two_photos_sharing_the_gains_beat_either_alone() {
    // A noon and an evening photo of one twin (another light, another noise), few pixels each.
    let gains = [[0.88, 0.92, 1.1], [1.12, 1.05, 0.9], [0.95, 1.0, 1.08], [1.07, 0.86, 0.97]];
    let counts = [400, 300, 250, 150];
    let (eve_la, eve_ld) = ([0.28, 0.3, 0.4], [0.9, 0.65, 0.45]);
    let noon = photo(&gains, &counts, 0.06, 11);
    let eve = photo_lit(&gains, &counts, 0.1, 12, eve_la, eve_ld);
    let truth = conventional(&gains, &counts, &[true; 4]);
    // The RMS gain error over materials and channels, and the worst stderr.
    let error = |g: &[MaterialGain]| {
        let e: Vec<f64> = g.iter().zip(&truth).flat_map(|(g, t)| (0..3).map(move |k| g.gain[k] / t[k] - 1.0)).collect();
        (
            (e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt(),
            g.iter().flat_map(|g| g.stderr).fold(0.0, f64::max),
        )
    };
    let (a, b) = (fit_gains(&noon).unwrap(), fit_gains(&eve).unwrap());
    let shared = fit_gains_shared(&[GainSums::of(&noon), GainSums::of(&eve)]).unwrap();
    let (ea, eb, es) = (error(&a.gains), error(&b.gains), error(&shared.gains));
    eprintln!("gain error (RMS, worst stderr): noon {ea:.4?}, evening {eb:.4?}, shared {es:.4?}");
    assert!(shared.gains.iter().all(|g| g.fitted == [true; 3]));
    assert!(es.0 < ea.0.min(eb.0), "shared {:.4} against {:.4} and {:.4}", es.0, ea.0, eb.0);
    assert!(es.1 < ea.1.min(eb.1), "the shared stderrs are the smaller: {:.4} against {:.4}, {:.4}", es.1, ea.1, eb.1);
    // Each photo keeps its own light (times the convention's common scale).
    for (p, (la, ld)) in [(LA, LD), (eve_la, eve_ld)].into_iter().enumerate() {
        for k in 0..3 {
            let scale = gains.iter().zip(&counts).map(|(g, &n)| g[k] * n as f64).sum::<f64>() / 1100.0;
            assert!((shared.la[p][k] / (la[k] * scale) - 1.0).abs() < 0.03, "photo {p} La {k}: {}", shared.la[p][k]);
            assert!((shared.ld[p][k] / (ld[k] * scale) - 1.0).abs() < 0.03, "photo {p} Ld {k}: {}", shared.ld[p][k]);
        }
    }
    // One photo "shared" is that photo's own fit, to the bit.
    let one = fit_gains_shared(&[GainSums::of(&noon)]).unwrap().for_photo(0);
    assert_eq!((one.gains, one.la, one.ld), (a.gains, a.la, a.ld));
    // A photo without a labelled sample in a channel is an error, not a fit.
    assert_eq!(fit_gains_shared(&[GainSums::of(&noon), GainSums::of(&[])]).unwrap_err(), GainError::NoSamples(0));
    assert_eq!(fit_gains_shared(&[]).unwrap_err(), GainError::NoSamples(0));
}
