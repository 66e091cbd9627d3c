//! The alignment on an analytic world: a ground plane and a wall with a sky above it, whose
//! columns are smooth patterns with sharp-ish shadow bands, seen by the twin's camera and by a
//! photo's camera moved by a known pose (both ray-cast exactly).

use super::*;

const W: usize = 160;
const H: usize = 120;
const FOV: f64 = 50.0;
const SHARP: f64 = 12.0;
const LA: [f64; 3] = [0.3, 0.33, 0.36];
const LD: [f64; 3] = [0.9, 0.85, 0.75];

/// The columns at a world point (twin camera frame): sky and sun per channel.
fn columns(x: [f64; 3]) -> ([f32; 3], [f32; 3]) {
    let albedo = [0.5, 0.45, 0.4].map(|a: f64| a * (0.75 + 0.25 * (2.1 * x[0]).sin() * (1.7 * x[2]).cos()));
    // Shadow bands: a steep logistic of a slanted stripe pattern.
    let s = 1.0 / (1.0 + (-SHARP * (1.3 * x[0] + 0.6 * x[2] + 0.4 * x[1]).sin()).exp());
    let sky = albedo.map(|a| (a / std::f64::consts::PI * 0.9) as f32);
    let sun = albedo.map(|a| (a / std::f64::consts::PI * 0.7 * s) as f32);
    (sky, sun)
}

/// Where the ray `o + l d` first meets the world: the ground (y = 1.5, below: y is down) or the
/// wall (z = 8, up to y = -2); None: the sky.
fn hit(o: [f64; 3], d: [f64; 3]) -> Option<[f64; 3]> {
    let mut best: Option<f64> = None;
    if d[1] > 1e-9 {
        best = Some((1.5 - o[1]) / d[1]);
    }
    if d[2] > 1e-9 {
        let l = (8.0 - o[2]) / d[2];
        let y = o[1] + l * d[1];
        if y >= -2.0 && best.is_none_or(|b| l < b) {
            best = Some(l);
        }
    }
    best.filter(|l| *l > 0.0).map(|l| std::array::from_fn(|a| o[a] + l * d[a]))
}

fn f0() -> f64 {
    (H as f64 / 2.0) / (FOV.to_radians() / 2.0).tan()
}

fn ray(px: usize, py: usize) -> [f64; 3] {
    let f = f0();
    [((px as f64 + 0.5) - W as f64 / 2.0) / f, ((py as f64 + 0.5) - H as f64 / 2.0) / f, 1.0]
}

/// The twin's view: depth and rows.
fn twin() -> (Vec<f32>, Vec<PoseRow>) {
    let mut depth = vec![f32::INFINITY; W * H];
    let mut rows = Vec::new();
    for py in 0..H {
        for px in 0..W {
            let i = py * W + px;
            if let Some(x) = hit([0.0; 3], ray(px, py)) {
                depth[i] = x[2] as f32;
                let (sky, sun) = columns(x);
                for k in 0..3 {
                    rows.push(PoseRow { pixel: i as u32, channel: k as u8, sky: sky[k], sun: sun[k] });
                }
            }
        }
    }
    (depth, rows)
}

/// The photo from the camera at `X' = R X + t` (`w` R's axis-angle).
fn photo(w: [f64; 3], t: [f64; 3]) -> Vec<[f32; 3]> {
    let r = rotation_matrix(w);
    let rt = |v: [f64; 3]| -> [f64; 3] { (r.transpose() * glam::DVec3::from(v)).to_array() };
    let o = rt(t).map(|v| -v);
    (0..W * H)
        .map(|i| {
            let d = rt(ray(i % W, i / W));
            match hit(o, d) {
                Some(x) => {
                    let (sky, sun) = columns(x);
                    std::array::from_fn(|k| (LA[k] * sky[k] as f64 + LD[k] * sun[k] as f64) as f32)
                }
                None => [1.0; 3],
            }
        })
        .collect()
}

fn run(img: &[[f32; 3]]) -> Result<PoseFit, PoseError> {
    let (depth, rows) = twin();
    let view = PoseView { width: W as u32, height: H as u32, fov_y_deg: FOV, depth: &depth };
    align(&view, &rows, img, LA.map(|v| 0.8 * v), LD.map(|v| 0.8 * v), &PoseSettings::default())
}

#[test]
fn rodrigues_round_trips() {
    for w in [[0.01, -0.02, 0.03], [0.5, 0.2, -0.1], [0.0, 0.0, 1e-14]] {
        let back = rotation_vector(&rotation_matrix(w));
        (0..3).for_each(|a| assert!((back[a] - w[a]).abs() < 1e-9, "{w:?} -> {back:?}"));
    }
}

#[test]
fn a_known_pose_is_recovered() {
    // 2.7 degrees and 0.18 m; then the bounds' corner: 3 degrees and 0.2 m.
    let cases = [([1.5f64, -2.0, 1.0], [0.1, -0.05, 0.15]), ([-2.1, 1.5, 1.2], [-0.12, 0.1, -0.12])];
    for (deg, t) in cases {
        let w = deg.map(|d| d.to_radians());
        let fit = run(&photo(w, t)).expect("aligned");
        let err_r = (0..3).map(|a| (fit.rotation[a] - w[a]).powi(2)).sum::<f64>().sqrt().to_degrees();
        let err_t = (0..3).map(|a| (fit.translation[a] - t[a]).powi(2)).sum::<f64>().sqrt();
        assert!(err_r < 0.03, "rotation off by {err_r} deg: {:?} against {w:?}", fit.rotation);
        assert!(err_t < 0.005, "translation off by {err_t}: {:?} against {t:?}", fit.translation);
        for k in 0..3 {
            assert!((fit.la[k] / LA[k] - 1.0).abs() < 0.01 && (fit.ld[k] / LD[k] - 1.0).abs() < 0.01, "{fit:?}");
        }
        // The uncertainty is finite and small where the photo determines the pose.
        assert!(fit.angle_sigma_deg().is_finite() && fit.angle_sigma_deg() < 0.2, "{}", fit.angle_sigma_deg());
    }
}

#[test]
fn no_correction_where_there_is_none() {
    let fit = run(&photo([0.0; 3], [0.0; 3])).expect("aligned");
    assert!(fit.angle_deg() < 1e-3 && fit.distance() < 1e-4, "{fit:?}");
}

#[test]
fn a_photo_without_texture_determines_nothing() {
    let flat = vec![[0.2f32; 3]; W * H];
    match run(&flat) {
        Err(_) => {}
        Ok(fit) => assert!(fit.angle_sigma_deg() > 1.0 || !fit.angle_sigma_deg().is_finite(), "{fit:?}"),
    }
}

#[test]
fn a_photo_of_another_size_is_refused() {
    let (depth, rows) = twin();
    let view = PoseView { width: W as u32, height: H as u32, fov_y_deg: FOV, depth: &depth };
    let err = align(&view, &rows, &[[0.0; 3]; 10], LA, LD, &PoseSettings::default()).unwrap_err();
    assert!(matches!(err, PoseError::Size { .. }), "{err}");
}

/// A channel no row measures (every albedo under the estimator's floor there) pins its light
/// and leaves the pose to the others; clipped photo pixels (NaN) take no part.
#[test]
fn a_missing_channel_and_clipped_pixels_leave_the_pose_to_the_rest() {
    let w = [1.0f64, -1.5, 0.5].map(|d| d.to_radians());
    let t = [0.05, 0.03, -0.08];
    let mut img = photo(w, t);
    // A block of the photo clipped.
    for y in 40..60 {
        for x in 60..90 {
            img[y * W + x] = [f32::NAN; 3];
        }
    }
    let (depth, rows) = twin();
    let rows: Vec<PoseRow> = rows.into_iter().filter(|r| r.channel != 2).collect();
    let view = PoseView { width: W as u32, height: H as u32, fov_y_deg: FOV, depth: &depth };
    let fit =
        align(&view, &rows, &img, LA.map(|v| 0.8 * v), LD.map(|v| 0.8 * v), &PoseSettings::default()).expect("aligned");
    let err_r = (0..3).map(|a| (fit.rotation[a] - w[a]).powi(2)).sum::<f64>().sqrt().to_degrees();
    assert!(err_r < 0.05, "rotation off by {err_r} deg");
    assert!(fit.angle_sigma_deg().is_finite() && fit.angle_sigma_deg() < 0.2, "{fit:?}");
}

/// The prior bounds the uncertainty where the photo says nothing: a flat photo's rotation
/// error is about the prior's width (3 degrees per axis), not beyond it.
#[test]
fn a_flat_photos_uncertainty_is_the_priors() {
    let fit = run(&vec![[0.2f32; 3]; W * H]);
    if let Ok(fit) = fit {
        let prior = 3.0f64 * 3.0f64.sqrt();
        assert!(fit.angle_sigma_deg() > 1.0 && fit.angle_sigma_deg() <= prior * 1.01, "{fit:?}");
    }
}

/// The held-out test (`held_out`) of the pose `align` finds, on the analytic world.
fn test(img: &[[f32; 3]]) -> PoseHeldOut {
    let (depth, rows) = twin();
    let view = PoseView { width: W as u32, height: H as u32, fov_y_deg: FOV, depth: &depth };
    let (la, ld) = (LA.map(|v| 0.8 * v), LD.map(|v| 0.8 * v));
    let fit = align(&view, &rows, img, la, ld, &PoseSettings::default()).expect("aligned");
    held_out(&view, &rows, img, &fit, la, ld, &PoseSettings::default()).expect("tested")
}

#[test]
fn the_held_out_test_wants_a_pose_that_is_off() {
    // 1 degree and 5 cm, then the bounds' corner.
    for (deg, t) in [([0.6f64, -0.5, 0.6], [0.03, -0.02, 0.03]), ([-2.1, 1.5, 1.2], [-0.12, 0.1, -0.12])] {
        let h = test(&photo(deg.map(|d| d.to_radians()), t));
        assert!(h.ratio() < 0.5, "{h:?}");
        let want = deg.iter().map(|d| d * d).sum::<f64>().sqrt();
        assert!((h.angle_deg - want).abs() < 0.05, "{h:?} against {want} degrees");
    }
}

#[test]
fn the_held_out_test_wants_no_pose_where_there_is_none() {
    let h = test(&photo([0.0; 3], [0.0; 3]));
    assert!(h.ratio() > 0.99, "{h:?}");
}
