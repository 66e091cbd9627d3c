//! `sunsky study`, small: the auto pick (no truth) is within 2x of the truth-based knee in cost
//! (priced by deterministic work, not by load-dependent wall-clock time) and within the
//! tolerance in error; shards merged equal one run; bad input is refused.

use crate::runner::*;
use sunsky_jobs::study::{auto_pick, ConfigResult, StudyResults, Timing};

const SWEEP: [&str; 16] = [
    "--lights",
    "1,4,16,32,64,96,128",
    "--shadow-res",
    "256,512",
    "--repeats",
    "3",
    "--width",
    "96",
    "--height",
    "72",
    "--ref-lights",
    "256",
    "--ref-shadow-res",
    "512",
    "--c-ref-lights",
    "512",
];

fn study(out: &std::path::Path, extra: &[&str]) -> StudyResults {
    let o = sunsky()
        .args(["study", "scenes/statue.toml", "--out", out.to_str().unwrap(), "--quiet", "--auto", "--validation"])
        .args(SWEEP)
        .args(extra)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_str(&std::fs::read_to_string(out.join("study.json")).unwrap()).unwrap()
}

/// The fields that do not depend on timing noise.
fn deterministic(r: &StudyResults) -> Vec<(usize, String, u32, u32, String)> {
    r.configs
        .iter()
        .map(|c| {
            (
                c.index,
                c.scene.clone(),
                c.lights,
                c.shadow_res,
                format!("{:.9} {:?} {:?} {:?}", c.c_rmse, c.la, c.ld, c.pool_bytes),
            )
        })
        .collect()
}

#[test]
fn auto_pick_is_near_the_knee_and_shards_merge_to_one_run() {
    let dir = tempfile::tempdir().unwrap();
    let one = study(&dir.path().join("one"), &[]);
    assert_eq!(one.configs.len(), 14);
    let sm = &one.summaries[0];
    let tol = one.settings.tolerance;
    let knee = sm.knee.expect("some configuration is within the tolerance of the truth");
    let auto = sm.auto.expect("a self-consistent configuration exists");
    assert!(
        auto.err <= tol,
        "auto pick N = {} R = {}: error {} > tolerance {tol}",
        auto.lights,
        auto.shadow_res,
        auto.err
    );
    eprintln!("by cold time: auto {auto:?}\nknee {knee:?}");
    // The pick rule decides by cost, and wall-clock cost depends on the machine's load (a fresh
    // clone once measured 2.08x here). So the test prices the configurations by their
    // deterministic work (texels rendered + shadow lookups, the same on every run) and checks
    // the rule on that; the wall-clock comparison is the study report's (`sunsky study`).
    let priced: Vec<ConfigResult> = one
        .configs
        .iter()
        .map(|c| ConfigResult {
            cold_ms: Timing { median: c.work as f64, min: c.work as f64, max: c.work as f64 },
            ..c.clone()
        })
        .collect();
    let refs: Vec<&ConfigResult> = priced.iter().collect();
    let (auto_w, knee_w) = (
        auto_pick(&refs, tol).expect("auto pick by work"),
        sunsky_jobs::study::knee(&refs, tol).expect("knee by work"),
    );
    eprintln!("by work: auto {auto_w:?}\nknee {knee_w:?}");
    assert!(auto_w.err <= tol, "auto pick by work: error {} > tolerance {tol}", auto_w.err);
    // Compared by the picked configurations' work counts, not by any clock.
    let work_of = |p: &sunsky_jobs::study::Pick| {
        one.configs
            .iter()
            .find(|c| c.lights == p.lights && c.shadow_res == p.shadow_res)
            .expect("picked from the sweep")
            .work
    };
    let (auto_work, knee_work) = (work_of(&auto_w), work_of(&knee_w));
    assert!(
        auto_work <= 2 * knee_work,
        "auto pick work {auto_work} vs knee work {knee_work} ({auto_w:?} vs {knee_w:?})"
    );
    // Work grows with N at a fixed R and with R at a fixed N.
    let w = |n: u32, r: u32| one.configs.iter().find(|c| c.lights == n && c.shadow_res == r).unwrap().work;
    assert!(w(1, 256) < w(4, 256) && w(4, 256) < w(128, 256) && w(64, 256) < w(64, 512), "work");
    // The errors fall with N at a fixed resolution (the sweep measures something).
    let e = |n: u32| one.configs.iter().find(|c| c.lights == n && c.shadow_res == 512).unwrap().c_rmse;
    assert!(e(128) < e(4) && e(4) < e(1), "c RMSE falls with N");
    for f in ["study.json", "study.csv", "report.md", "charts/statue_pareto.png", "charts/statue_time_vs_n.svg"] {
        assert!(dir.path().join("one").join(f).exists(), "{f} written");
    }
    let csv = std::fs::read_to_string(dir.path().join("one/study.csv")).unwrap();
    assert_eq!(csv.lines().count(), 15, "header + one line per configuration");

    // Two shards and a merge: the same configurations and results.
    let a = study(&dir.path().join("s0"), &["--shard", "0/2"]);
    let b = study(&dir.path().join("s1"), &["--shard", "1/2"]);
    assert_eq!(a.configs.len() + b.configs.len(), 14);
    assert!(a.configs.iter().all(|c| c.index % 2 == 0) && b.configs.iter().all(|c| c.index % 2 == 1));
    let merged_dir = dir.path().join("merged");
    let o = sunsky()
        .args(["study", "merge"])
        .args([dir.path().join("s0"), dir.path().join("s1")])
        .args(["--out", merged_dir.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let merged: StudyResults =
        serde_json::from_str(&std::fs::read_to_string(merged_dir.join("study.json")).unwrap()).unwrap();
    assert_eq!(deterministic(&merged), deterministic(&one), "merged shards = one run");
    assert_eq!(merged.extras.len(), 1);
    assert!(merged_dir.join("report.md").exists());
    // Merging a shard twice is refused.
    let o = sunsky()
        .args(["study", "merge"])
        .args([dir.path().join("s0"), dir.path().join("s0")])
        .args(["--out", dir.path().join("bad").to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("two shards"));
    // Merging with a shard missing is refused, and names the missing shard (issue 15).
    let o = sunsky()
        .args(["study", "merge"])
        .arg(dir.path().join("s0"))
        .args(["--out", dir.path().join("bad").to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("missing shards 1/2"), "{err}");
    assert!(!dir.path().join("bad").join("study.json").exists());
    // A study.json is input: a hostile shard count is refused by the settings check, not
    // allocated (it used to make 4 billion "missing" entries).
    let hostile = dir.path().join("hostile");
    std::fs::create_dir_all(&hostile).unwrap();
    let mut j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("s0/study.json")).unwrap()).unwrap();
    j["settings"]["shard"] = serde_json::json!([0, 4294967295u32]);
    std::fs::write(hostile.join("study.json"), j.to_string()).unwrap();
    let o = sunsky()
        .args(["study", "merge"])
        .arg(&hostile)
        .args(["--out", dir.path().join("bad").to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("hostile/study.json: settings") && err.contains("4096"), "{err}");
}

#[test]
fn study_rejects_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let o = dir.path().to_str().unwrap().to_string();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["study", "--out", &o, "--lights", "0"], "lights 0"),
        (vec!["study", "--out", &o, "--shadow-res", "8"], "shadow resolution 8"),
        (vec!["study", "--out", &o, "--repeats", "0"], "--repeats"),
        (vec!["study", "--out", &o, "--tolerance", "-1"], "--tolerance"),
        (vec!["study", "--out", &o, "--shard", "2/2"], "--shard 2/2"),
        (vec!["study", "--out", &o, "--shard", "x"], "--shard x"),
        (vec!["study", "scenes/nope.toml", "--out", &o], "scenes/nope.toml"),
        (vec!["study", "scenes/statue.toml"], "--out"),
        (vec!["study", "merge", "/no/such/dir", "--out", &o], "/no/such/dir"),
        (vec!["study", "scenes/statue.toml", "--out", &o, "--path-traced", "/no/refs"], "/no/refs"),
        (vec!["study", "scenes/statue.toml", "--out", &o, "--path-traced", "scenes", "--bounces", "5"], "--bounces 5"),
        (vec!["study", "scenes/statue.toml", "--out", &o, "--bounces", "1"], "--path-traced"),
    ];
    assert_clear_errors(&cases);
}
