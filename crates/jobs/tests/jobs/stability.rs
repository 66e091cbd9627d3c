//! Degradation sweeps on a rendered capture (CPU degradations and rendered ones): the
//! undegraded point is right, deliberately degenerate captures (near-total overcast, a sun on
//! the horizon) are not "ok", breakdown points and calibration are computed (and printed), and
//! the temporal filter follows the sun-colour steps within 5 frames on the real loop.

use sunsky_jobs::stability::render::{sun_colour_steps, RenderSetup};
use sunsky_jobs::stability::{breakdowns, calibration, sweep, Degradation, BREAKDOWN};
use sunsky_model::estimator::Method;
use sunsky_model::temporal::FilterSettings;
use sunsky_testkit::*;

fn setup(core: &std::sync::Arc<sunsky_gpu::vk::VulkanCore>, lights: u32) -> RenderSetup {
    RenderSetup {
        core: core.clone(),
        scene: shipped("wall_holes"),
        config: config(96, 72, 512, 512),
        lights,
        ref_lights: 256,
    }
}

#[test]
fn degradation_sweeps_find_breakdowns_and_flag_degenerate_captures() {
    let core = core();
    let s = setup(&core, 64);
    let (la, ld) = (s.scene.light.la, s.scene.light.ld);
    let mut r = s.renderer().unwrap();
    let cap = s.base(&mut r).unwrap();
    let all = Degradation::ALL;
    let points = sweep(&cap, la, ld, &all, &mut |d, m| s.render_degraded(&mut r, &cap, d, m), &mut |_, _| {}).unwrap();
    assert_clean(&core);
    assert_eq!(points.len(), 2 * all.iter().map(|d| d.magnitudes().len()).sum::<usize>());
    let neutral = |p: &&sunsky_jobs::stability::Point| match p.degradation {
        Degradation::Ldr => p.magnitude == 0.5,
        Degradation::GrazingSun => p.magnitude == 10.0,
        Degradation::ShadowResolution => p.magnitude == 512.0,
        Degradation::ShadowBias => p.magnitude == 1.0,
        _ => p.magnitude == 0.0,
    };
    for p in points.iter().filter(neutral) {
        assert!(p.la_err < 0.03 && p.ld_err < 0.03, "{p:?}: the undegraded capture is right");
        assert_eq!(p.status, "ok", "{p:?}");
    }
    // Deliberately degenerate captures: the sun hidden by clouds, the sun on the horizon.
    for (d, m) in [(Degradation::Overcast, 0.99), (Degradation::GrazingSun, 0.0)] {
        for method in [Method::Plain, Method::Robust] {
            let p = points.iter().find(|p| p.degradation == d && p.magnitude == m && p.method == method).unwrap();
            assert_ne!(p.status, "ok", "{method:?}: {} at {m} must not be ok: {p:?}", d.name());
        }
    }
    let b = breakdowns(&points, &all);
    eprint!("{}", sunsky_jobs::stability::report::breakdown_table(&b));
    assert!(b.iter().any(|x| x.plain.is_some()), "some degradation breaks the plain solver");
    let at = |d: Degradation| b.iter().find(|x| x.degradation == d).unwrap().clone();
    // The robust solver breaks later where outliers are the problem.
    let mo = at(Degradation::MissingObjects);
    assert!(mo.robust > mo.plain, "missing objects: robust {:?} vs plain {:?}", mo.robust, mo.plain);
    // The sun search (`--sun-search refine` from the wrong sun) recovers from the sun errors
    // that break the fixed-direction fit.
    let point = |d: Degradation, m: f64, method: Method| {
        points.iter().find(|p| p.degradation == d && p.magnitude == m && p.method == method).unwrap().clone()
    };
    for m in [10.0, 15.0] {
        for method in [Method::Plain, Method::Robust] {
            let p = point(Degradation::SunDirectionSearched, m, method);
            assert!(p.la_err.max(p.ld_err) < 0.03, "searched from {m} degrees off: {p:?}");
        }
    }
    let fixed = point(Degradation::SunDirection, 10.0, Method::Robust);
    assert!(fixed.la_err.max(fixed.ld_err) > BREAKDOWN, "the fixed-direction fit at 10 degrees off: {fixed:?}");
    let c = calibration(&points);
    eprintln!("calibration: {c:?}");
    for p in points.iter().filter(|p| p.status == "ok" && p.la_err.max(p.ld_err) > BREAKDOWN) {
        eprintln!(
            "  ok but wrong: {} {} {:?} La {:.3} Ld {:.3}",
            p.degradation.name(),
            p.magnitude,
            p.method,
            p.la_err,
            p.ld_err
        );
    }
    // Outliers, noise, clipping, misregistered edges, a shadowless or grazing sun: where the
    // capture shows the damage, "ok" never comes with an error above 10 %.
    let visible = [
        Degradation::GaussianNoise,
        Degradation::PoissonNoise,
        Degradation::Ldr,
        Degradation::Misregistration,
        Degradation::MissingObjects,
        Degradation::Overcast,
        Degradation::GrazingSun,
        Degradation::ShadowResolution,
        Degradation::ShadowBias,
        Degradation::SunDirectionSearched,
    ];
    for p in points.iter().filter(|p| visible.contains(&p.degradation) && p.status == "ok") {
        assert!(p.la_err.max(p.ld_err) <= BREAKDOWN, "ok but wrong: {p:?}");
    }
    assert!(c.within_2se.is_finite() && c.ok_points > 0);
    assert!(
        (c.ok_but_wrong_observable as f64) <= 0.15 * c.ok_points_observable as f64,
        "ok but wrong (observable): {}/{}",
        c.ok_but_wrong_observable,
        c.ok_points_observable
    );
}

/// The filter on the real loop with the thesis's 9 lights: the sun-colour protocol's steps (10
/// frames each) while the sun moves. After each step the filtered Ld is within 5 % of the new
/// truth in at most 5 frames; between steps it jitters at most half as much as the raw estimate.
#[test]
fn temporal_filter_follows_sun_colour_steps_within_five_frames() {
    let core = core();
    let s = RenderSetup { config: config(96, 72, 256, 256), ..setup(&core, 9) };
    let run = sun_colour_steps(&s, 10, FilterSettings::default()).unwrap();
    assert_clean(&core);
    assert_eq!(run.steps.len(), 3, "three steps in four settings: {:?}", run.steps);
    for k in 0..6 {
        let lag = run.worst_lag(k, 0.05);
        let (jr, jf) = run.jitter(k, 3);
        eprintln!("component {k}: worst lag {lag:?}, jitter {jr:.5} -> {jf:.5}");
        assert!(lag.is_some_and(|l| l <= 5), "component {k}: lag {lag:?}");
        if k >= 3 {
            assert!(jf * 2.0 <= jr, "Ld component {k}: jitter {jr:.5} -> {jf:.5}");
        }
    }
}
