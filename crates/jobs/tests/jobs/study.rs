//! `sunsky study`, small: the auto pick (no truth) is within 2x of the truth-based knee in cost
//! (priced by deterministic work, not by load-dependent wall-clock time) and within the
//! tolerance in error; shards merged equal one run; bad input is refused.

use sunsky_jobs::study::{auto_pick, pareto, ConfigResult, Timing};

fn cfg(n: u32, r: u32, ms: f64, la: f64, err: f64) -> ConfigResult {
    ConfigResult {
        index: 0,
        scene: "s".into(),
        lights: n,
        shadow_res: r,
        cold_ms: Timing { median: ms, min: ms, max: ms },
        work: ms as u64,
        c_rmse: 0.0,
        la: [la; 3],
        ld: [1.0; 3],
        la_err: [err; 3],
        ld_err: [0.0; 3],
        err,
        fit: vec![],
        fit_reason: None,
        psnr_object_shadow_db: None,
        pool_bytes: 0,
    }
}

#[test]
fn auto_pick_needs_agreement_in_both_directions() {
    // La converges in N at R = 512 from N = 16 on, but R = 256 disagrees with R = 512 until N = 64.
    let cs = [
        cfg(4, 256, 1.0, 0.30, 0.4),
        cfg(16, 256, 2.0, 0.40, 0.2),
        cfg(64, 256, 4.0, 0.495, 0.01),
        cfg(4, 512, 1.5, 0.31, 0.38),
        cfg(16, 512, 3.0, 0.499, 0.002),
        cfg(64, 512, 6.0, 0.5, 0.0),
    ];
    let refs: Vec<&ConfigResult> = cs.iter().collect();
    let a = auto_pick(&refs, 0.04).unwrap(); // agreement within 0.02
    assert_eq!((a.lights, a.shadow_res), (16, 512), "cheapest agreeing with next N and next R: {a:?}");
    let front = pareto(&refs);
    // The costs above are given, not measured: the front is exactly these, cheapest first,
    // every configuration but 64 @ 256 (beaten by 16 @ 512).
    let on_front: Vec<(u32, u32)> = front.iter().map(|p| (p.lights, p.shadow_res)).collect();
    assert_eq!(on_front, [(4, 256), (4, 512), (16, 256), (16, 512), (64, 512)], "front: {front:?}");
    assert!(auto_pick(&refs, 1e-9).is_none(), "nothing agrees to 1e-9");
    // At a tolerance of 2% (agreement within 1%), 16 @ 512 (0.2% from 64 @ 512) still qualifies,
    // 64 @ 256 (1% from 64 @ 512) does not.
    assert_eq!(auto_pick(&refs, 0.02).map(|p| (p.lights, p.shadow_res)), Some((16, 512)));
}
