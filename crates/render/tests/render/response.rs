//! `--response auto` (issue 34): sunsky's own camera view, exposed and encoded to 8 bits
//! through a filmic tone curve as an engine or a phone delivers it, estimated through the sRGB
//! curve and with the response fitted. The light is known up to the exposure.

use sunsky_render::photo::{BounceSettings, Bounces, Footprint, PhotoRequest, ResponseArg};
use sunsky_testkit::*;

fn filmic(l: f64) -> f64 {
    sunsky_model::response::tone::forward("filmic", l).expect("a known curve")
}

#[test]
fn a_tone_mapped_photo_is_estimated_through_its_fitted_response() {
    let core = core();
    let scene = shipped("wall_holes");
    let (w, h) = (128, 96);
    let (cap, _) = own_photo(&core, &scene, w, h);
    // Exposed as a camera's auto-exposure would: the mean foreground value to mid-grey (0.18),
    // the highlights into the curve's shoulder.
    let lit: Vec<f64> = cap.radiance.iter().flatten().filter(|&&v| v > 0.0).map(|&v| v as f64).collect();
    let exposure = 0.18 / (lit.iter().sum::<f64>() / lit.len() as f64);
    let codes: Vec<[f32; 3]> = cap
        .radiance
        .iter()
        .map(|p| p.map(|v| ((filmic(v as f64 * exposure) * 255.0).round() / 255.0) as f32))
        .collect();
    let photo = sunsky_io::photo::Photo {
        radiance: codes.iter().map(|c| c.map(sunsky_model::colour::srgb_decode)).collect(),
        clipped: codes.iter().map(|c| c.iter().any(|&v| v == 0.0 || v == 1.0)).collect(),
        clip_level: Some(1.0),
        kind: "png",
        codes: Some(codes),
        ..sunsky_io::photo::Photo::linear(w, h, vec![])
    };
    let request = |response| PhotoRequest {
        config: config(w, h, 1024, 1024),
        lights: 256,
        footprint: Footprint::Samples(1),
        // The camera view has no bounce light: the base model is exact.
        bounce: BounceSettings { bounces: Bounces::Fixed(0), coarse_check: false, ..Default::default() },
        response,
        ..Default::default()
    };
    let (tla, tld) = (scene.light.la, scene.light.ld);
    let srgb = request(ResponseArg::Srgb).estimate(&core, &scene, &photo, &mut |_| {}).expect("estimate");
    let auto = request(ResponseArg::Auto).estimate(&core, &scene, &photo, &mut |_| {}).expect("estimate");
    let e_srgb = worst_after_gain(srgb.estimate.la(), srgb.estimate.ld(), tla, tld);
    let e_auto = worst_after_gain(auto.estimate.la(), auto.estimate.ld(), tla, tld);
    eprintln!("filmic 8-bit: through sRGB {:.2} %, fitted {:.2} %", 100.0 * e_srgb, 100.0 * e_auto);
    assert!(e_auto < 0.03, "with the fitted response: {:.2} % off after one common gain", 100.0 * e_auto);
    assert!(e_srgb > 3.0 * e_auto, "through sRGB: {:.2} %, not clearly worse", 100.0 * e_srgb);
    let report = auto.response.as_ref().expect("the fitted curve is reported");
    assert_eq!(report.curve.len(), 17);
    assert!(report.curve.windows(2).all(|p| p[1][1] >= p[0][1]), "the curve is increasing");
    assert_eq!(report.srgb_la, srgb.estimate.la(), "the light through sRGB, reported");
    // 8-bit codes: the rounding's spread is measured. The samples (3 a pixel) are kept only
    // where a curve shared with other photos needs them (`keep_response_samples`).
    assert!(report.spread.as_ref().and_then(|s| s.rounding.as_ref()).is_some_and(|r| r.draws > 1));
    assert!(report.fitted.is_empty() && report.own_fit.is_some(), "{} samples kept", report.fitted.len());
    assert!(srgb.response.is_none());
    // A linear photo has no codes to fit: a clear error, naming the flag.
    let linear = sunsky_io::photo::Photo { kind: "exr", ..sunsky_io::photo::Photo::linear(w, h, cap.radiance.clone()) };
    let Err(err) = request(ResponseArg::Auto).estimate(&core, &scene, &linear, &mut |_| {}) else {
        panic!("--response auto on a linear photo must fail")
    };
    assert!(format!("{err:#}").contains("--response: auto") && format!("{err:#}").contains("linear (exr)"), "{err:#}");
    assert_clean(&core);
}
