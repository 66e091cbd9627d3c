//! `sunsky sun`: NREL's published SPA example through the command, and bad times and places
//! refused by name (the reference table and the scene files are the model's and io's harnesses').

use crate::runner::*;

fn sun_json(args: &[&str]) -> serde_json::Value {
    let out = sunsky().arg("sun").args(args).arg("--json").output().unwrap();
    assert!(out.status.success(), "sunsky sun {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

/// Angle difference in degrees, wrapped to [-180, 180).
fn wrap(d: f64) -> f64 {
    (d + 180.0).rem_euclid(360.0) - 180.0
}

/// NREL/TP-560-34302's example (spa_tester.c): 2003-10-17 12:30:30 at UTC-7, 39.742476 N
/// 105.1786 W, 1830.14 m, 820 mbar, 11 C, ΔT 67 s: zenith 50.11162, azimuth 194.34024.
#[test]
fn sun_command_reproduces_nrels_example() {
    let j = sun_json(&[
        "--time",
        "2003-10-17T12:30:30-07:00",
        "--lat",
        "39.742476",
        "--lon",
        "-105.1786",
        "--height",
        "1830.14",
        "--pressure",
        "820",
        "--temperature",
        "11",
        "--delta-t",
        "67",
    ]);
    let (z, a) = (j["zenith_deg"].as_f64().unwrap(), j["azimuth_deg"].as_f64().unwrap());
    eprintln!("NREL example: zenith {z:.6} (50.11162), azimuth {a:.6} (194.34024)");
    assert!((z - 50.11162).abs() < 1e-4, "zenith {z}");
    assert!(wrap(a - 194.34024).abs() < 1e-4, "azimuth {a}");
    assert!((j["elevation_deg"].as_f64().unwrap() - (90.0 - z)).abs() < 1e-9);
}

/// The twin's heading turns the direction: north at +Z puts an eastern sun at -X (right-handed,
/// +Y up: east = north x up), north at -Z (ENU as x, y, z = east, up, -north) at +X; a heading
/// of 90 (north at +X) puts it at +Z (X x Y). Elevation and SPA's azimuth do not change.
#[test]
fn north_deg_turns_the_sun_into_the_twins_frame() {
    let at =
        |north: &str| sun_json(&["--time", "2026-03-20T06:40:00Z", "--lat", "0", "--lon", "0", "--north-deg", north]);
    let d = |j: &serde_json::Value| -> [f64; 3] { std::array::from_fn(|k| j["direction"][k].as_f64().unwrap()) };
    let (a, b, c) = (at("0"), at("180"), at("90"));
    assert!(wrap(a["azimuth_deg"].as_f64().unwrap() - 90.0).abs() < 5.0, "an eastern sun: {a}");
    assert!(d(&a)[0] < -0.9 && d(&b)[0] > 0.9 && d(&c)[2] > 0.9, "{a}\n{b}\n{c}");
}

#[test]
fn bad_times_and_places_are_refused_by_name() {
    let t = ["--time", "2026-06-21T15:00:00+02:00"];
    assert_clear_errors(&[
        (vec!["sun", "--time", "2026-06-21 15:00", "--lat", "0", "--lon", "0"], "RFC 3339"),
        (vec!["sun", "--time", "2026-06-21T15:00:00", "--lat", "0", "--lon", "0"], "offset"),
        (vec!["sun", t[0], t[1], "--lat", "95", "--lon", "0"], "latitude"),
        (vec!["sun", t[0], t[1], "--lat", "0", "--lon", "200"], "longitude"),
        (vec!["sun", t[0], t[1], "--lat", "NaN", "--lon", "0"], "latitude"),
        (vec!["sun", t[0], t[1], "--lat", "0", "--lon", "0", "--pressure", "0"], "pressure"),
        (vec!["sun", t[0], t[1], "--lat", "0", "--lon", "0", "--height", "100000"], "height"),
        (vec!["sun", t[0], t[1], "--lat", "0", "--lon", "0", "--north-deg", "inf"], "north_deg"),
        (vec!["sun", "--time", "7000-01-01T00:00:00Z", "--lat", "0", "--lon", "0"], "7000"),
    ]);
}
