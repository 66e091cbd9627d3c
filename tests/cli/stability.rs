//! Degradation sweeps on a rendered capture (CPU degradations and rendered ones): the
//! undegraded point is right, deliberately degenerate captures (near-total overcast, a sun on
//! the horizon) are not "ok", breakdown points and calibration are computed (and printed), and
//! the temporal filter follows the sun-colour steps within 5 frames on the real loop.

use crate::runner::*;

/// `sunsky stability` writes the report (breakdown table, calibration, one SVG + PNG chart per
/// degradation) and rejects bad input with errors that name it.
#[test]
fn stability_command_writes_report_and_charts() {
    let dir = tempdir();
    let out = dir.path().join("stab");
    let o = out.to_str().unwrap();
    let args =
        ["stability", "--out", o, "--degradation", "overcast", "--degradation", "grazing-sun", "--cycle-frames", "0"];
    let run =
        sunsky().args(args).args(["--width", "64", "--height", "48", "--quiet", "--validation"]).output().unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    for needle in
        ["| overcast |", "| grazing-sun |", "Status \"ok\" with an error above 10 %", "degradation-overcast.svg"]
    {
        assert!(md.contains(needle), "report.md lacks {needle}:\n{md}");
    }
    for f in ["degradation-overcast.svg", "degradation-overcast.png", "degradation-grazing-sun.png", "points.csv"] {
        assert!(out.join(f).metadata().is_ok_and(|m| m.len() > 0), "{f} missing");
    }
    assert_clear_errors(&[
        (vec!["stability", "--out", o, "--degradation", "fog"], "fog"),
        (vec!["stability", "--out", o, "--cycle-frames", "5"], "--cycle-frames"),
        (vec!["stability", "--out", o, "--lights", "0"], "--lights"),
        (vec!["stability", "no/such.toml", "--out", o], "no/such.toml"),
    ]);
}
