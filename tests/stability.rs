//! Degradation sweeps on a rendered capture: the undegraded point is right, a near-total
//! overcast is not "ok", breakdown points and calibration are computed (and printed).

mod common;
use common::*;
use sunsky::estimator::Method;
use sunsky::stability::{breakdowns, calibration, sweep, Degradation};

#[test]
fn degradation_sweeps_find_breakdowns_and_flag_degenerate_captures() {
    let core = core();
    let scene = shipped("wall_holes");
    let (la, ld) = (scene.la, scene.ld);
    let (cap, _) = render_scene(&core, scene, config(96, 72, 512, 512), 64, 256);
    assert_clean(&core);
    let all = Degradation::ALL;
    let points = sweep(&cap, la, ld, &all).unwrap();
    assert_eq!(points.len(), 2 * all.iter().map(|d| d.magnitudes().len()).sum::<usize>());
    for p in points.iter().filter(|p| p.magnitude == 0.0) {
        assert!(p.la_err < 0.03 && p.ld_err < 0.03, "{p:?}: the undegraded capture is right");
    }
    for m in [Method::Plain, Method::Robust] {
        let p = points
            .iter()
            .find(|p| p.degradation == Degradation::Overcast && p.magnitude == 0.99 && p.method == m)
            .unwrap();
        assert_ne!(p.status, "ok", "{m:?}: 99% overcast must not be ok: {p:?}");
    }
    let b = breakdowns(&points, &all);
    eprintln!("| degradation | unit | plain breakdown | robust breakdown |");
    for x in &b {
        let f = |v: Option<f64>| v.map_or("none".to_string(), |v| format!("{v}"));
        eprintln!("| {} | {} | {} | {} |", x.degradation.name(), x.degradation.unit(), f(x.plain), f(x.robust));
    }
    assert!(b.iter().any(|x| x.plain.is_some()), "some degradation breaks the plain solver");
    let c = calibration(&points);
    eprintln!("calibration: {c:?}");
    assert!(c.within_2se.is_finite() && c.ok_points > 0);
}
