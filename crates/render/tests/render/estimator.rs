//! The light estimator against truth: thesis protocols at equal fidelity (a round trip, exact
//! to f32 rounding: `ROUND_TRIP`), the error at reference fidelity (reported), degenerate cases
//! (status, never a confident wrong number), and robust vs plain on a capture corrupted by an
//! object missing from the digital view. Radiance the tests write comes from `sunsky_model::model`.

use sunsky_io::capture::Capture;
use sunsky_model::estimator::{estimate, EstimateInput, EstimateOptions, Fit, Method};
use sunsky_model::model;
use sunsky_render::renderer::{FrameParams, Renderer};
use sunsky_testkit::hostile::{synthetic, LA, LD, SUN};
use sunsky_testkit::*;

/// The thesis's lighting protocols (shared/reference/thesis-protocols.json): true (La, Ld).
fn protocols() -> Vec<(String, [f32; 3], [f32; 3])> {
    let sun_strength_ld = [[1.0, 0.85, 0.8], [0.8, 0.65, 0.6], [0.6, 0.45, 0.4], [0.4, 0.25, 0.2]];
    let sun_colour_ld = [[1.0, 0.85, 0.8], [0.8, 1.0, 0.6], [0.6, 0.8, 0.45], [0.85, 0.5, 1.0]];
    let hemi_la = [[0.3, 0.35, 0.4], [0.3, 0.3, 0.3], [0.3, 0.5, 0.35], [0.5, 0.5, 0.5]];
    let la0 = [0.3, 0.35, 0.4];
    let mut v = vec![];
    for (i, ld) in sun_strength_ld.iter().enumerate() {
        v.push((format!("sun_strength[{i}]"), la0, *ld));
    }
    for (i, ld) in sun_colour_ld.iter().enumerate() {
        v.push((format!("sun_colour[{i}]"), la0, *ld));
    }
    for (i, la) in hemi_la.iter().enumerate() {
        v.push((format!("hemisphere_colour[{i}]"), *la, [1.0, 0.85, 0.8]));
    }
    // Guard against drift from the reference file when it is there (it is on CI).
    let p = repo().join("../shared/reference/thesis-protocols.json");
    if let Ok(text) = std::fs::read_to_string(&p) {
        let j: serde_json::Value = serde_json::from_str(&text).unwrap();
        let rows = |k: &str, f: &str| -> Vec<[f32; 3]> {
            j[k][f].as_array().unwrap().iter().map(|r| std::array::from_fn(|c| r[c].as_f64().unwrap() as f32)).collect()
        };
        assert_eq!(rows("sun_strength", "true_Ld"), sun_strength_ld.to_vec());
        assert_eq!(rows("sun_colour", "true_Ld"), sun_colour_ld.to_vec());
        assert_eq!(rows("hemisphere_colour", "true_La"), hemi_la.to_vec());
    }
    v
}

/// Relative error bound of a round trip: a camera view that is the model on the digital view's
/// own textures (equal fidelity, or radiance rewritten with `model_radiance`), estimated back.
/// Only f32 rounding separates the estimate from the truth: the worst measured over every round
/// trip here (4 scenes x 12 protocols x 2 methods, NaN pixels, all in shadow, robust with a
/// missing object) is 5.9e-8 on lavapipe, the reference device. About 8x that: a solver bias of
/// 1e-6 fails (at the 1 % this used to be, a 0.1 % bias passed).
const ROUND_TRIP: f64 = 5e-7;

fn input(c: &Capture) -> EstimateInput<'_> {
    c.estimate_input()
}

fn opts(method: Method) -> EstimateOptions {
    EstimateOptions { method, ..Default::default() }
}

fn worst_rel(est: &sunsky_model::estimator::Estimate, la: [f32; 3], ld: [f32; 3]) -> f64 {
    let mut worst = 0.0f64;
    for k in 0..3 {
        let c = &est.channels[k];
        worst = worst.max((c.la.expect("La known") - la[k] as f64).abs() / la[k] as f64);
        worst = worst.max((c.ld.expect("Ld known") - ld[k] as f64).abs() / ld[k] as f64);
    }
    worst
}

#[test]
fn thesis_protocols_round_trip_at_equal_fidelity() {
    let core = core();
    for name in ["wall_holes", "statue", "wall_roof", "bricks"] {
        let scene = shipped(name);
        let mut r = Renderer::new(core.clone(), scene.clone(), config(96, 72, 512, 512)).unwrap();
        let mut p = FrameParams::from_scene(&scene, 64);
        p.lights = 64; // camera view at the digital view's fidelity
        for (proto, la, ld) in protocols() {
            p.light.la = la;
            p.light.ld = ld;
            let (cap, _) = render(&mut r, &p);
            for m in [Method::Plain, Method::Robust] {
                let est = estimate(&input(&cap), &opts(m)).unwrap();
                assert!(!est.degenerate, "{name} {proto}: {:?}", est.reason);
                let w = worst_rel(&est, la, ld);
                assert!(w < ROUND_TRIP, "{name} {proto} {m:?}: worst relative error {w:.3e}");
            }
        }
    }
    assert_clean(&core);
}

#[test]
fn reference_fidelity_error_is_reported() {
    let core = core();
    let mut table = vec![];
    let (mut worst_plain, mut worst_robust) = (0.0f64, 0.0f64);
    for name in ["wall_holes", "statue", "wall_roof", "bricks"] {
        let scene = shipped(name);
        let (la, ld) = (scene.light.la, scene.light.ld);
        let (cap, _) = render_scene(&core, scene, config(160, 120, 512, 1024), 64, 1024);
        for (m, edges) in [(Method::Plain, false), (Method::Robust, false), (Method::Robust, true)] {
            let est = estimate(&input(&cap), &EstimateOptions { drop_shadow_edges: edges, ..opts(m) }).unwrap();
            assert!(!est.degenerate, "{name}: {:?}", est.reason);
            let rel = |e: [Option<f64>; 3], t: [f32; 3]| -> Vec<String> {
                (0..3).map(|k| format!("{:5.2}%", 100.0 * (e[k].unwrap() - t[k] as f64).abs() / t[k] as f64)).collect()
            };
            let w = worst_rel(&est, la, ld);
            match (m, edges) {
                (Method::Plain, _) => worst_plain = worst_plain.max(w),
                (Method::Robust, false) => worst_robust = worst_robust.max(w),
                _ => {}
            }
            table.push(format!(
                "| {name:10} | {m:?}{} | {} | {} | {:.2}% |",
                if edges { " -edges" } else { "       " },
                rel(est.la(), la).join(" "),
                rel(est.ld(), ld).join(" "),
                100.0 * w
            ));
            // Digital view 64 lights at 512^2 against a camera view of 1024 lights at 1024^2:
            // the honest discretisation error stays within a few percent.
            assert!(w < 0.05, "{name} {m:?}: {w}");
        }
    }
    eprintln!("| scene | method | La rel. error R G B | Ld rel. error R G B | worst |");
    for row in table {
        eprintln!("{row}");
    }
    // Why robust is the default: its worst case over the four scenes is the smaller one.
    eprintln!("worst over scenes: plain {:.2}%, robust {:.2}%", 100.0 * worst_plain, 100.0 * worst_robust);
    assert!(worst_robust < worst_plain, "robust {worst_robust} vs plain {worst_plain}");
    assert_clean(&core);
}

fn base_capture() -> Capture {
    let core = core();
    let (cap, _) = render_scene(&core, shipped("wall_holes"), config(96, 72, 512, 512), 64, 64);
    assert_clean(&core);
    cap
}

/// The sun term `model::sun_term` of pixel i of a capture (0 on background, whose normal is 0),
/// with the sun up or not as `sun_up` says.
fn sun_term(c: &Capture, i: usize, l: glam::Vec3, sun_up: bool) -> f32 {
    let cos = if c.is_foreground(i) { model::cos_incidence(c.normal[i], l.into()) } else { 0.0 };
    model::sun_term(c.sun_shadow[i], cos, sun_up)
}

/// Rewrites the radiance from the model (`model::radiance`) with the capture's own textures.
fn model_radiance(c: &mut Capture, la: [f32; 3], ld: [f32; 3]) {
    let l = glam::Vec3::from(c.meta.sun_direction).normalize();
    let up = model::sun_up(l, glam::Vec3::from(c.meta.up.unwrap_or(model::UP.into())));
    for i in 0..c.radiance.len() {
        let sun = sun_term(c, i, l, up);
        c.radiance[i] =
            model::radiance_direct(c.albedo[i], &sunsky_model::Light::new(la, ld), c.sky_visibility[i], sun);
    }
}

#[test]
fn all_pixels_in_shadow_gives_sky_only_fit_and_no_ld() {
    let mut c = base_capture();
    c.sun_shadow.iter_mut().for_each(|s| *s = 0.0);
    model_radiance(&mut c, [0.3, 0.35, 0.4], [1.0, 0.85, 0.8]);
    let est = estimate(&input(&c), &opts(Method::Robust)).unwrap();
    assert!(est.degenerate);
    assert_eq!(est.status(), "degenerate");
    for ch in &est.channels {
        assert_eq!(ch.fit, Fit::SkyOnly);
        assert!(ch.ld.is_none() && ch.ld_stderr.is_none(), "Ld must not be printed as known");
        assert!(ch.reason.as_deref().unwrap().contains("sunlit"));
    }
    let la = est.la();
    for (k, want) in [0.3, 0.35, 0.4].iter().enumerate() {
        assert!((la[k].unwrap() - want).abs() < ROUND_TRIP * want, "sky-only La {la:?}");
    }
}

#[test]
fn sun_below_horizon_is_degenerate() {
    let mut c = base_capture();
    // Radiance as a renderer that ignored the horizon would make it (sun term kept): the
    // estimator must still refuse Ld, whatever the pixels say.
    let l = glam::Vec3::new(0.3, -0.5, 0.2).normalize();
    c.meta.sun_direction = l.into();
    for i in 0..c.radiance.len() {
        let sun = sun_term(&c, i, l, true);
        c.radiance[i] = model::radiance_direct(
            c.albedo[i],
            &sunsky_model::Light::new([0.3; 3], [0.9; 3]),
            c.sky_visibility[i],
            sun,
        );
    }
    for m in [Method::Plain, Method::Robust] {
        let est = estimate(&input(&c), &opts(m)).unwrap();
        assert!(
            est.degenerate && est.reason.as_deref().unwrap().contains("below the horizon"),
            "{m:?}: {:?}",
            est.reason
        );
        assert!(est.ld().iter().all(|x| x.is_none()));
        assert!(est.channels.iter().all(|ch| ch.fit == Fit::SkyOnly));
    }
    // "Below" is relative to the capture's up: with up = -Y the same sun is above the horizon.
    let mut flipped = input(&c);
    flipped.up = [0.0, -1.0, 0.0];
    let est = estimate(&flipped, &opts(Method::Plain)).unwrap();
    assert!(!est.reason.unwrap_or_default().contains("below the horizon"));
}

#[test]
fn single_pixel_and_collinear_data_identify_nothing() {
    let mut c = base_capture();
    let keep = (0..c.normal.len()).find(|&i| c.is_foreground(i)).unwrap();
    for i in 0..c.normal.len() {
        if i != keep {
            c.normal[i] = [0.0; 3];
        }
    }
    let est = estimate(&input(&c), &opts(Method::Robust)).unwrap();
    assert_eq!(est.pixels, 1);
    assert!(est.degenerate && est.la().iter().chain(est.ld().iter()).all(|x| x.is_none()));
    assert!(est.reason.unwrap().contains("too few usable pixels"));

    // Open ground only: c = 1 and s * n.l constant everywhere, so La and Ld are collinear.
    let core = core();
    let s = scene(
        "[camera]\nposition = [0.0, 3.0, 4.0]\nlook_at = [0.0, 0.0, 0.0]\n[sun]\nelevation_deg = 50\nirradiance = [1.0, 0.85, 0.8]\n\
         [sky]\nirradiance = [0.3, 0.35, 0.4]\n[[mesh]]\nshape = \"plane\"\nsize = [8.0, 8.0]\ntexture = \"assets/ground.png\"\n",
    );
    let (cap, _) = render_scene(&core, s, config(64, 48, 256, 256), 64, 64);
    let est = estimate(&input(&cap), &opts(Method::Plain)).unwrap();
    assert!(est.degenerate && est.reason.as_deref().unwrap().contains("collinear"), "{:?}", est.reason);
    assert!(est.la().iter().chain(est.ld().iter()).all(|x| x.is_none()), "no number for an unseparable pair");
    assert_clean(&core);
}

#[test]
fn nan_pixels_are_excluded_and_sizes_are_checked() {
    let mut c = base_capture();
    let n = c.albedo.len();
    for i in (0..n).step_by(7) {
        c.albedo[i] = [f32::NAN; 3];
    }
    for i in (3..n).step_by(11) {
        c.radiance[i][1] = f32::INFINITY;
    }
    let est = estimate(&input(&c), &opts(Method::Plain)).unwrap();
    assert!(!est.degenerate);
    let w = worst_rel(&est, [0.3, 0.35, 0.4], [1.0, 0.85, 0.8]);
    assert!(w < ROUND_TRIP, "worst relative error {w:.3e} with NaN pixels excluded");
    assert!(est.channels.iter().all(|ch| ch.la.unwrap().is_finite() && ch.ld.unwrap().is_finite()));

    // NaN everywhere in one texture: nothing usable, nothing claimed.
    c.sky_visibility.iter_mut().for_each(|a| *a = f32::NAN);
    let est = estimate(&input(&c), &opts(Method::Robust)).unwrap();
    assert!(est.degenerate && est.pixels == 0 && est.la().iter().all(|x| x.is_none()));

    let short = &c.sun_shadow[..10];
    let bad = EstimateInput { sun_shadow: short, ..input(&c) };
    let e = estimate(&bad, &opts(Method::Plain)).expect_err("size mismatch").to_string();
    assert!(e.contains("shadow") && e.contains("10"), "{e}");
    let e = estimate(&EstimateInput { sun_direction: [f32::NAN, 1.0, 0.0], ..input(&c) }, &opts(Method::Plain))
        .unwrap_err();
    assert!(e.to_string().contains("sun direction"));
}

#[test]
fn robust_beats_plain_on_a_bright_object_missing_from_the_digital_view() {
    let mut c = base_capture();
    let (la, ld) = ([0.3f32, 0.35, 0.4], [1.0f32, 0.85, 0.8]);
    // A bright, specular-ish object (a white van) standing on the ground in front of the wall,
    // present in the camera view only: 8% of the foreground.
    let fg = (0..c.radiance.len()).filter(|&i| c.is_foreground(i)).count();
    let mut hit = 0;
    for y in 45..70u32 {
        for x in 10..40u32 {
            let i = c.index(x, y);
            if c.is_foreground(i) && hit * 100 < fg * 8 {
                c.radiance[i] = [1.6, 1.55, 1.5];
                hit += 1;
            }
        }
    }
    assert!(hit * 100 >= fg * 5, "corrupted {hit} of {fg}");
    let plain = estimate(&input(&c), &opts(Method::Plain)).unwrap();
    let robust = estimate(&input(&c), &opts(Method::Robust)).unwrap();
    let (wp, wr) = (worst_rel(&plain, la, ld), worst_rel(&robust, la, ld));
    eprintln!("bright object on {hit}/{fg} pixels: worst relative error plain {:.2}%, robust {wr:.2e}", 100.0 * wp);
    assert!(wp > 0.10, "the corruption should hurt plain least squares: {wp}");
    // Tukey gives the object's pixels zero weight: on the rest the fit is a round trip.
    assert!(wr < ROUND_TRIP, "robust {wr:.3e} vs plain {wp}");
    // Default is robust (it wins here and ties on clean data).
    assert_eq!(EstimateOptions::default().method, Method::Robust);
}

/// Deterministic pseudo-random numbers for synthetic captures.
struct Lcg(u64);
impl Lcg {
    fn uniform(&mut self) -> f32 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((self.0 >> 40) as f32) / (1u64 << 24) as f32
    }
    fn normal(&mut self) -> f32 {
        let (u1, u2) = (self.uniform().max(1e-7), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos()
    }
}

struct Synth {
    w: u32,
    albedo: Vec<[f32; 3]>,
    normal: Vec<[f32; 3]>,
    shadow: Vec<f32>,
    ambient: Vec<f32>,
    radiance: Vec<[f32; 3]>,
}

/// n pixels: ground (up) and wall (+Z) mixed, sun visibility in patches, c in [lo, hi],
/// radiance from the model times (1 + noise * N(0,1)).
fn synth(n: usize, c_range: (f32, f32), wall: bool, noise: f32, seed: u64) -> Synth {
    let mut r = Lcg(seed);
    let l = glam::Vec3::new(0.3, 0.7, 0.5).normalize();
    let mut s =
        Synth { w: n as u32, albedo: vec![], normal: vec![], shadow: vec![], ambient: vec![], radiance: vec![] };
    for i in 0..n {
        let nrm = if wall && i % 3 == 0 { glam::Vec3::Z } else { glam::Vec3::Y };
        let rho = [0.3 + 0.4 * r.uniform(), 0.4, 0.3];
        let sh = if wall { (r.uniform() > 0.3) as u32 as f32 } else { 1.0 };
        let c = c_range.0 + (c_range.1 - c_range.0) * r.uniform();
        let sun = model::sun_term(sh, model::cos_incidence(nrm.into(), l.into()), model::sun_up(l, model::UP));
        let k = 1.0 + noise * r.normal();
        s.radiance.push(
            model::radiance_direct(rho, &sunsky_model::Light::new([0.3, 0.35, 0.4], [1.0, 0.85, 0.8]), c, sun)
                .map(|x| k * x),
        );
        s.albedo.push(rho);
        s.normal.push(nrm.into());
        s.shadow.push(sh);
        s.ambient.push(c);
    }
    s
}

fn synth_input(s: &Synth) -> EstimateInput<'_> {
    EstimateInput {
        width: s.w,
        height: 1,
        albedo: &s.albedo,
        normal: &s.normal,
        sun_shadow: &s.shadow,
        sky_visibility: &s.ambient,
        radiance: &s.radiance,
        depth: None,
        terms: None,
        sun_direction: glam::Vec3::new(0.3, 0.7, 0.5).normalize().into(),
        up: [0.0, 1.0, 0.0],
    }
}

#[test]
fn nearly_collinear_columns_are_degenerate_not_confident() {
    // Sunlit ground only with c in [0.79, 0.81]: the columns differ by 1 %; a 0.1 % model error
    // would move La by ~10 %. That must not be reported as known.
    let s = synth(20000, (0.79, 0.81), false, 0.001, 7);
    for m in [Method::Plain, Method::Robust] {
        let est = estimate(&synth_input(&s), &opts(m)).unwrap();
        assert!(est.degenerate && est.reason.as_deref().unwrap().contains("collinear"), "{m:?}: {:?}", est.reason);
        assert!(est.la().iter().chain(est.ld().iter()).all(|x| x.is_none()));
        let cs = est.channels[0].condition_scaled.unwrap();
        assert!(cs > 100.0 && cs < 1e4, "scaled condition {cs}");
    }
    // A well-posed mix (walls, shadows, c spread) is fine.
    let s = synth(20000, (0.4, 1.0), true, 0.001, 8);
    let est = estimate(&synth_input(&s), &opts(Method::Plain)).unwrap();
    assert!(!est.degenerate && est.channels[0].condition_scaled.unwrap() < 20.0, "{:?}", est.reason);
}

#[test]
fn standard_errors_match_the_scatter_of_repeated_estimates() {
    // 40 noisy captures (2 % noise on every pixel): the reported stderr should match the
    // empirical standard deviation of the estimates, for both methods.
    for m in [Method::Plain, Method::Robust] {
        let (mut la, mut se) = (vec![], vec![]);
        for seed in 0..40 {
            let s = synth(20000, (0.4, 1.0), true, 0.02, 100 + seed);
            let est = estimate(&synth_input(&s), &opts(m)).unwrap();
            assert!(!est.degenerate);
            la.push(est.channels[0].ld.unwrap());
            se.push(est.channels[0].ld_stderr.unwrap());
        }
        let mean = la.iter().sum::<f64>() / la.len() as f64;
        let sd = (la.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (la.len() - 1) as f64).sqrt();
        let rep = se.iter().sum::<f64>() / se.len() as f64;
        eprintln!("{m:?}: Ld sd over 40 runs {sd:.3e}, mean reported stderr {rep:.3e}");
        assert!(rep > sd / 1.6 && rep < sd * 1.6, "{m:?}: reported {rep:.3e} vs actual {sd:.3e}");
    }
}

#[test]
fn robust_never_reports_ok_with_non_finite_errors() {
    // Few sunlit pixels, all badly wrong: Tukey may reject them all.
    let mut s = synth(4000, (0.4, 1.0), true, 0.001, 9);
    let mut lit = 0;
    for i in 0..s.shadow.len() {
        if s.shadow[i] > 0.5 && s.normal[i][2] > 0.5 {
            lit += 1;
            if lit > 20 {
                s.shadow[i] = 0.0;
            } else {
                let k = if lit % 2 == 0 { 1.6 } else { 0.4 };
                s.radiance[i] = s.radiance[i].map(|x| x * k);
            }
        } else if s.normal[i][1] > 0.5 {
            s.shadow[i] = 0.0;
        }
    }
    // The ground is in shadow now: radiance is sky only there.
    for i in 0..s.radiance.len() {
        if s.normal[i][1] > 0.5 {
            s.radiance[i] = model::radiance_direct(
                s.albedo[i],
                &sunsky_model::Light::new([0.3, 0.35, 0.4], [1.0, 0.85, 0.8]),
                s.ambient[i],
                0.0,
            );
        }
    }
    let est = estimate(&synth_input(&s), &opts(Method::Robust)).unwrap();
    // What the name says: "ok" promises every term of every channel, each with a finite value
    // and a finite standard error. Anything missing or non-finite must not be "ok".
    let complete = est
        .channels
        .iter()
        .all(|ch| [ch.la, ch.ld, ch.la_stderr, ch.ld_stderr].iter().all(|v| v.is_some_and(f64::is_finite)));
    assert!(complete || est.status() != "ok", "status ok with a missing or non-finite number: {est:?}");
    for ch in &est.channels {
        for v in [ch.la, ch.ld, ch.la_stderr, ch.ld_stderr].into_iter().flatten() {
            assert!(v.is_finite(), "non-finite number reported: {ch:?}");
        }
        if ch.fit == Fit::Both {
            assert!(ch.la_stderr.is_some() && ch.ld_stderr.is_some());
        }
    }
    // And here it is not ok: the 20 sunlit pixels are all off by 40-60 %, Tukey gives every one
    // of them zero weight, and with no sunlit weight left Ld is not identifiable. The estimate
    // says so (degenerate, no Ld, the reason) instead of fitting Ld on nothing.
    assert_eq!(est.status(), "degenerate", "{est}");
    for ch in &est.channels {
        assert!(ch.ld.is_none() && ch.ld_stderr.is_none(), "no Ld from rejected pixels: {est}");
        let reason = ch.reason.as_deref().unwrap_or_default();
        assert!(reason.contains("rejected the pixels it needs"), "{est}");
    }
}

/// Overcast: sun visibility near zero everywhere (s = 0.02). The sun column is tiny but not
/// zero; the status must not be "ok", because no pixel is clearly sunlit and Ld carries no information.
#[test]
fn overcast_capture_is_not_ok() {
    let mut c = base_capture();
    c.sun_shadow.iter_mut().for_each(|s| *s *= 0.02);
    model_radiance(&mut c, [0.3, 0.35, 0.4], [1.0, 0.85, 0.8]);
    for method in [Method::Plain, Method::Robust] {
        let est = estimate(&input(&c), &opts(method)).unwrap();
        assert_ne!(est.status(), "ok", "{method:?}: {est}");
        assert!(est.channels.iter().all(|ch| ch.fit == Fit::SkyOnly && ch.ld.is_none()), "{method:?}: {est}");
        let la = est.la();
        // The sky-only model absorbs the faint 2% sun term: La is biased by a few percent, no more.
        assert!((la[0].unwrap() - 0.3).abs() < 0.05 * 0.3, "La still near right from the sky: {la:?}");
    }
}

/// A grazing sun (elevation 2 degrees) over open ground: n.l = 0.035 everywhere lit, so the
/// sun column says nothing; the status is not "ok".
#[test]
fn grazing_sun_on_open_ground_is_not_ok() {
    let core = core();
    let s = scene(
        "[camera]\nposition = [0.0, 3.0, 4.0]\nlook_at = [0.0, 0.0, 0.0]\n[sun]\nelevation_deg = 2\nirradiance = [1.0, 0.85, 0.8]\n\
         [sky]\nirradiance = [0.3, 0.35, 0.4]\n[[mesh]]\nshape = \"plane\"\nsize = [8.0, 8.0]\ntexture = \"assets/ground.png\"\n",
    );
    let (cap, _) = render_scene(&core, s, config(64, 48, 256, 256), 64, 64);
    for method in [Method::Plain, Method::Robust] {
        let est = estimate(&input(&cap), &opts(method)).unwrap();
        assert_ne!(est.status(), "ok", "{method:?}: {est}");
        assert!(est.ld().iter().all(|x| x.is_none()), "{method:?}: no Ld printed as known: {est}");
    }
    assert_clean(&core);
}

/// A black or NaN camera view gets an honest status, never `ok` (issue 15; docs/hardening.md).
#[test]
fn black_and_nan_camera_views_get_an_honest_status() {
    let opts = EstimateOptions { method: Method::Plain, ..Default::default() };
    let mut cap = synthetic(LA, LD, SUN);
    let e = estimate(&cap.estimate_input(), &opts).unwrap();
    assert_eq!(e.status(), "ok", "{e}");
    cap.radiance.iter_mut().for_each(|p| *p = [0.0; 3]);
    let e = estimate(&cap.estimate_input(), &opts).unwrap();
    assert_ne!(e.status(), "ok", "{e}");
    assert!(e.reason.clone().unwrap_or_default().contains("black"), "{e}");
    cap.radiance.iter_mut().for_each(|p| *p = [f32::NAN; 3]);
    let e = estimate(&cap.estimate_input(), &opts).unwrap();
    assert_eq!(e.status(), "degenerate");
    let why = e.reason.clone().unwrap_or_default();
    assert!(why.contains("1536 a non-finite radiance"), "{why}");
}
