//! The response fit on synthetic photos of known light: each tone curve's codes (8-bit) of
//! `La sky + Ld sun` over a spread of albedos, sky visibilities and sun terms.

use super::*;

use crate::rng::Lcg;

const LA: [f64; 3] = [0.30, 0.35, 0.40];
const LD: [f64; 3] = [1.00, 0.85, 0.80];

/// Forward tone curves: linear radiance (exposed, ~[0, 1]) to a code in [0, 1].
fn curve(name: &str, l: f64) -> f64 {
    tone::forward(name, l).expect("a known curve")
}

/// `n` pixels: per channel (code, sky, sun), exposed so that the brightest is about 0.9 before
/// the curve, codes quantised to 8 bits; crushed, blown and near-black codes left out.
fn photo(name: &str, n: usize, seed: u64) -> Vec<ResponseSample> {
    photo_exposed(name, n, seed, 0.9, 0.0)
}

/// `photo` with the brightest at `peak` before the curve, and each pixel's radiance off the
/// model by a relative `misfit` (uniform in +-misfit: a path tracer's noise and the light the
/// model leaves out).
fn photo_exposed(name: &str, n: usize, seed: u64, peak_at: f64, misfit: f64) -> Vec<ResponseSample> {
    let mut r = Lcg(seed);
    let mut px = vec![];
    for _ in 0..n {
        let rho: [f64; 3] = std::array::from_fn(|_| 0.08 + 0.72 * r.next());
        let c = 0.15 + 0.85 * r.next();
        let sun = if r.next() < 0.5 { 0.0 } else { 0.1 + 0.9 * r.next() };
        px.push((rho, c, sun));
    }
    let lin =
        |(rho, c, sun): &([f64; 3], f64, f64), k: usize| rho[k] / std::f64::consts::PI * (LA[k] * c + LD[k] * sun);
    let peak = px.iter().flat_map(|p| (0..3).map(move |k| lin(p, k))).fold(0.0f64, f64::max);
    let exposure = peak_at / peak;
    let mut out = vec![];
    for p in &px {
        for k in 0..3 {
            let off = 1.0 + misfit * (2.0 * r.next() - 1.0);
            let code = (curve(name, lin(p, k) * off * exposure) * 255.0).round() / 255.0;
            if code > MIN_CODE as f64 && code < 1.0 {
                let (rho, c, sun) = p;
                let col = rho[k] / std::f64::consts::PI;
                let tile = (out.len() / 48) as u32;
                out.push(ResponseSample { channel: k, code: code as f32, sky: col * c, sun: col * sun, tile });
            }
        }
    }
    out
}

/// The worst error of the six after the one common gain that best fits them (geometric mean).
fn worst_after_gain(la: [f64; 3], ld: [f64; 3]) -> f64 {
    let ratios: Vec<f64> = la.iter().zip(LA).chain(ld.iter().zip(LD)).map(|(e, t)| e / t).collect();
    let gain = (ratios.iter().map(|r| r.ln()).sum::<f64>() / 6.0).exp();
    ratios.iter().map(|r| (r / gain - 1.0).abs()).fold(0.0, f64::max)
}

#[test]
fn the_fit_recovers_the_light_through_every_tone_curve() {
    for (i, name) in ["srgb", "gamma1.8", "gamma2.6", "filmic", "s-curve"].iter().enumerate() {
        let samples = photo(name, 4000, 7 + i as u64);
        let fit = fit_response(samples.iter().copied()).expect("the fit runs");
        let err = worst_after_gain(fit.la, fit.ld);
        // Read through the sRGB curve instead (what photo mode did).
        let srgb = fit_light(&InverseResponse::srgb(), samples.iter().copied()).unwrap();
        let srgb_err = worst_after_gain(srgb.0, srgb.1);
        eprintln!(
            "{name}: worst {:.2} % (through sRGB {:.2} %), coefs {:?}",
            100.0 * err,
            100.0 * srgb_err,
            fit.response.coefs
        );
        assert!(err < 0.03, "{name}: La/Ld {:.2} % off after one common gain", 100.0 * err);
        if *name != "srgb" {
            assert!(srgb_err > 2.0 * err, "{name}: the sRGB curve alone is not worse ({srgb_err} vs {err})");
        }
        // Increasing and g(1) = 1, whatever the data.
        let t = fit.response.table(256);
        assert!(t.windows(2).all(|w| w[1][1] >= w[0][1]), "{name}: the curve decreases somewhere");
        assert!((fit.response.eval(1.0) - 1.0).abs() < 1e-9, "{name}: g(1) = {}", fit.response.eval(1.0));
        assert!(fit.response.coefs.iter().all(|&a| a >= 0.0));
    }
}

#[test]
fn an_srgb_photo_keeps_the_srgb_curve() {
    let fit = fit_response(photo("srgb", 4000, 3)).unwrap();
    let worst = (1..100).map(|j| j as f64 / 100.0).map(|i| (fit.response.eval(i) - srgb_decode(i as f32) as f64).abs());
    let worst = worst.fold(0.0, f64::max);
    assert!(worst < 0.01, "the fitted curve is {worst} from sRGB's");
}

#[test]
fn the_forward_curve_inverts_the_fitted_one() {
    let fit = fit_response(photo("filmic", 4000, 5)).unwrap();
    for j in 1..50 {
        let i = j as f64 / 50.0;
        let back = fit.response.forward(fit.response.eval(i));
        assert!((back - i).abs() < 1e-6, "code {i}: forward(g) = {back}");
    }
    assert_eq!(fit.response.forward(-1.0), fit.response.forward(0.0));
    assert!((fit.response.forward(5.0) - 1.0).abs() < 1e-9, "radiance past white is white");
}

#[test]
fn too_few_or_uninformative_samples_are_refused() {
    let few = photo("srgb", 10, 1);
    assert!(matches!(fit_response(few), Err(ResponseError::TooFew { .. })));
    // Every pixel alike: the two columns do not vary.
    let same: Vec<ResponseSample> =
        (0..600).map(|i| ResponseSample { channel: i % 3, code: 0.5, sky: 0.1, sun: 0.2, tile: 0 }).collect();
    assert_eq!(fit_response(same).unwrap_err(), ResponseError::Degenerate);
    // Non-finite samples are skipped, not fitted.
    let mut s = photo("gamma2.6", 4000, 9);
    s.push(ResponseSample { channel: 0, code: f32::NAN, sky: 0.1, sun: 0.1, tile: 0 });
    s.push(ResponseSample { channel: 1, code: 0.5, sky: f64::INFINITY, sun: 0.1, tile: 0 });
    let fit = fit_response(s).unwrap();
    assert!(fit.la.iter().chain(&fit.ld).all(|v| v.is_finite()));
}

/// A photo whose codes stay well below white (the brightest pixel at 0.4 before the curve),
/// off the model by a few percent as a path-traced photo is. With the scale fixed at g(1) = 1
/// the fit chose I^8, near 0 over every code the photo has, and the light 48 % off on a
/// path-traced photo (docs/response.md); fixed on the data's mean it cannot collapse.
#[test]
fn a_photo_below_white_with_misfit_keeps_its_curve() {
    for (i, name) in ["srgb", "filmic", "gamma2.6"].iter().enumerate() {
        let fit = fit_response(photo_exposed(name, 4000, 21 + i as u64, 0.4, 0.04)).unwrap();
        let err = worst_after_gain(fit.la, fit.ld);
        eprintln!("{name} below white, 4 % misfit: worst {:.2} %, coefs {:?}", 100.0 * err, fit.response.coefs);
        assert!(err < 0.04, "{name}: La/Ld {:.2} % off after one common gain", 100.0 * err);
        if *name == "srgb" {
            let off =
                (1..100).map(|j| j as f64 / 100.0).map(|i| (fit.response.eval(i) - srgb_decode(i as f32) as f64).abs());
            let off = off.fold(0.0, f64::max);
            assert!(off < 0.03, "the sRGB photo's curve is {off} from sRGB's: {:?}", fit.response.coefs);
        }
    }
}

/// `extrapolated_sun`: a channel whose sunlit codes all lie above every other sample's is
/// named; one whose sunlit codes the others overlap is not.
#[test]
fn a_sun_above_every_other_code_is_called_extrapolated() {
    let fit = ResponseFit { response: InverseResponse::srgb(), la: [0.3; 3], ld: [0.9; 3], rss: 0.0, samples: [0; 3] };
    let mut samples = vec![];
    for i in 0..400 {
        let t = i as f32 / 400.0;
        for c in 0..3 {
            // Shade everywhere at codes 0.2..0.4; sun at 0.45..0.55, but channel 1's at 0.7..0.8.
            samples.push(ResponseSample { channel: c, code: 0.2 + 0.2 * t, sky: 1.0, sun: 0.0, tile: 0 });
            let code = if c == 1 { 0.7 + 0.1 * t } else { 0.45 + 0.1 * t };
            samples.push(ResponseSample { channel: c, code, sky: 0.2, sun: 1.0, tile: 0 });
        }
    }
    let far = extrapolated_sun(&samples, &fit);
    assert!(far[0].is_none() && far[2].is_none(), "{far:?}");
    let (median, p95) = far[1].expect("channel 1's sun is beyond the rest");
    assert!((median - 0.75).abs() < 0.01 && p95 < 0.56, "{median} {p95}");
}

/// A scene under light (`la`, `ld`) through `curve_name`, auto-exposed as a phone does (the
/// brightest radiance at 0.9 before the curve): random albedos and visibilities, and a fifth
/// of the pixels a green lawn, open to the sky and mostly sunlit, whose sunlit green under a
/// strong sun lies above every other code (the path-traced fence's, docs/response.md). Each
/// pixel `misfit` off the model (uniform, relative).
fn lawn_photo(curve_name: &str, la: [f64; 3], ld: [f64; 3], seed: u64, misfit: f64) -> Vec<ResponseSample> {
    let mut r = Lcg(seed);
    let px: Vec<([f64; 3], f64, f64)> = (0..4000)
        .map(|i| {
            if i % 5 == 0 {
                let sun = if r.next() < 0.85 { 0.85 + 0.15 * r.next() } else { 0.0 };
                ([0.08, 0.50 + 0.1 * r.next(), 0.06], 0.85 + 0.15 * r.next(), sun)
            } else {
                let rho = std::array::from_fn(|_| 0.08 + 0.32 * r.next());
                let sun = if r.next() < 0.4 { 0.1 + 0.6 * r.next() } else { 0.0 };
                (rho, 0.2 + 0.6 * r.next(), sun)
            }
        })
        .collect();
    let lin =
        |(rho, c, sun): &([f64; 3], f64, f64), k: usize| rho[k] / std::f64::consts::PI * (la[k] * c + ld[k] * sun);
    let peak = px.iter().flat_map(|p| (0..3).map(move |k| lin(p, k))).fold(0.0f64, f64::max);
    let mut out = vec![];
    for (i, p) in px.iter().enumerate() {
        for k in 0..3 {
            let off = 1.0 + misfit * (2.0 * r.next() - 1.0);
            let code = (curve(curve_name, lin(p, k) * off * 0.9 / peak) * 255.0).round() / 255.0;
            if code > MIN_CODE as f64 && code < 1.0 {
                let col = p.0[k] / std::f64::consts::PI;
                let tile = (i / 16) as u32;
                out.push(ResponseSample { channel: k, code: code as f32, sky: col * p.1, sun: col * p.2, tile });
            }
        }
    }
    out
}

/// The worst error of the six against (`la`, `ld`) after one common gain.
fn worst_against(fit: &ResponseFit, la: [f64; 3], ld: [f64; 3]) -> f64 {
    let ratios: Vec<f64> = fit.la.iter().zip(la).chain(fit.ld.iter().zip(ld)).map(|(e, t)| e / t).collect();
    let gain = (ratios.iter().map(|r| r.ln()).sum::<f64>() / 6.0).exp();
    ratios.iter().map(|r| (r / gain - 1.0).abs()).fold(0.0, f64::max)
}

#[test]
fn two_photos_sharing_the_curve_beat_either_alone() {
    // Noon: a strong sun, the sunlit lawn's green the brightest code by far. Evening: a weaker,
    // redder sun under a bluer sky, so that the rest of the scene reaches the codes where
    // noon's lawn sits. Both auto-exposed, each pixel 3 % off the model.
    let (noon_la, noon_ld) = ([0.30, 0.35, 0.42], [1.10, 1.00, 0.90]);
    let (eve_la, eve_ld) = ([0.25, 0.28, 0.36], [0.50, 0.38, 0.25]);
    for name in ["filmic", "gamma2.6", "s-curve"] {
        let noon = lawn_photo(name, noon_la, noon_ld, 3, 0.03);
        let eve = lawn_photo(name, eve_la, eve_ld, 4, 0.03);
        let alone = [
            worst_against(&fit_response(noon.iter().copied()).unwrap(), noon_la, noon_ld),
            worst_against(&fit_response(eve.iter().copied()).unwrap(), eve_la, eve_ld),
        ];
        let shared = fit_response_shared(&[&noon, &eve]).expect("the shared fit runs");
        assert_eq!(shared[0].response, shared[1].response, "{name}: one curve");
        assert!(
            shared[0].response.coefs.iter().all(|&a| a >= 0.0) && (shared[0].response.eval(1.0) - 1.0).abs() < 1e-9
        );
        let both = [worst_against(&shared[0], noon_la, noon_ld), worst_against(&shared[1], eve_la, eve_ld)];
        eprintln!(
            "{name}: alone {:.2} % / {:.2} %, shared {:.2} % / {:.2} %",
            100.0 * alone[0],
            100.0 * alone[1],
            100.0 * both[0],
            100.0 * both[1]
        );
        let worst = |v: [f64; 2]| v[0].max(v[1]);
        assert!(worst(both) < worst(alone), "{name}: shared {both:?} against alone {alone:?}");
        assert!(worst(both) < 0.01, "{name}: shared {both:?}");
    }
    // Too few samples in one photo is an error, not a curve fitted to the other alone.
    let noon = lawn_photo("filmic", noon_la, noon_ld, 3, 0.03);
    let few: Vec<ResponseSample> = noon.iter().copied().take(30).collect();
    assert!(matches!(fit_response_shared(&[&noon, &few]), Err(ResponseError::TooFew { .. })));
}

/// A photo of `materials` plain regions, each in sun and in shade, through a filmic curve:
/// `texture` 0 gives every pixel of a region one code (a flat material, as a path tracer's
/// plain colours give), more spreads its albedo by that much (a textured one, many codes).
/// `bits` 8 or 16; `pixels` per region and lighting.
fn regions_photo(materials: usize, texture: f64, bits: u32, pixels: usize, seed: u64) -> Vec<ResponseSample> {
    let mut r = Lcg(seed);
    let top = ((1u64 << bits) - 1) as f64;
    let mut out = vec![];
    for m in 0..materials {
        let rho: [f64; 3] = std::array::from_fn(|_| 0.15 + 0.6 * r.next());
        let c = 0.4 + 0.6 * r.next();
        let cos = 0.3 + 0.7 * r.next();
        for lit in [false, true] {
            let sun = if lit { cos } else { 0.0 };
            for p in 0..pixels {
                let tex = 1.0 + texture * (2.0 * r.next() - 1.0);
                for k in 0..3 {
                    let col = rho[k] * tex / std::f64::consts::PI;
                    let lin = col * (LA[k] * c + LD[k] * sun) * 0.9;
                    let code = (curve("filmic", lin) * top).round() / top;
                    if code > MIN_CODE as f64 && code < 1.0 {
                        let tile = (2 * m + lit as usize) as u32 * 8 + p as u32 / 40;
                        out.push(ResponseSample { channel: k, code: code as f32, sky: col * c, sun: col * sun, tile });
                    }
                }
            }
        }
    }
    out
}

#[test]
fn the_rounding_of_flat_regions_codes_joins_the_spread() {
    let worst = |v: [f64; 3], w: [f64; 3]| v.iter().chain(&w).copied().fold(0.0f64, f64::max);
    // 12800 samples a channel: the draws run on a third of them (`ROUNDING_SAMPLES`).
    let flat = regions_photo(8, 0.0, 8, 800, 11);
    assert!(flat.len() > 3 * rounding::ROUNDING_SAMPLES);
    let (fit, mut spread) = fit_response_spread(flat.iter().copied(), 32).unwrap();
    assert_eq!(spread.rounding, None, "made once, for the curve kept");
    let t0 = std::time::Instant::now();
    spread.rounding = rounding_spread(&flat, ROUNDING_DRAWS);
    let took = t0.elapsed();
    let rounding = spread.rounding.clone().expect("8-bit codes have a rounding spread");
    let (la, ld) = spread.total();
    let err = worst_after_gain(fit.la, fit.ld);
    eprintln!(
        "flat: {:.2} % off; tiles' spread {:.2} %, rounding's {:.2} % ({} codes, {} draws in {took:?}), total {:.2} %",
        100.0 * err,
        100.0 * worst(spread.la, spread.ld),
        100.0 * worst(rounding.la, rounding.ld),
        rounding.codes,
        rounding.draws,
        100.0 * worst(la, ld)
    );
    assert_eq!(rounding.draws, ROUNDING_DRAWS, "every draw fitted");
    assert!(worst(rounding.la, rounding.ld).is_finite());
    // Every tile of a region has its code: the tiles cannot see the rounding.
    assert!(worst(rounding.la, rounding.ld) > 3.0 * worst(spread.la, spread.ld));
    assert!(worst(la, ld) >= worst(rounding.la, rounding.ld));
    // The spread is the size of the error the rounding made: neither far below it nor far above.
    assert!(err < 3.0 * worst(la, ld), "{:.2} % off with a spread of {:.2} %", 100.0 * err, 100.0 * worst(la, ld));
    assert!(
        worst(rounding.la, rounding.ld) < 3.0 * err,
        "a spread of {:.2} % for {:.2} % off",
        100.0 * worst(la, ld),
        100.0 * err
    );
    // Textured regions spread over many codes, whose roundings average out.
    let t = rounding_spread(&regions_photo(8, 0.25, 8, 800, 11), ROUNDING_DRAWS).expect("8-bit codes");
    eprintln!("textured: rounding's spread {:.2} % ({} codes)", 100.0 * worst(t.la, t.ld), t.codes);
    assert_eq!(t.draws, ROUNDING_DRAWS);
    assert!(worst(t.la, t.ld) < worst(rounding.la, rounding.ld) / 3.0);
    // 16-bit codes round 256 times finer: no rounding spread (the fit itself runs).
    let fine = regions_photo(8, 0.0, 16, 800, 11);
    assert!(fit_response(fine.iter().copied()).is_ok());
    assert_eq!(rounding_spread(&fine, ROUNDING_DRAWS), None);
}
