//! The sun from time and place (issue 18, part 1): `sunsky sun` against NREL's published SPA
//! example and a table of NREL's reference positions, the twin's heading, scene files with
//! `[sun] time`, and bad input refused by name.

mod common;
use common::*;
use sunsky::scene::parse_scene_str;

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

/// 12 of NREL's reference positions (spa.c's output; tests/data/spa_reference.csv), four
/// places, 1910-2110, day and night: within 1e-4 degrees.
#[test]
fn sun_command_matches_nrels_reference_table() {
    let table = std::fs::read_to_string(repo().join("tests/data/spa_reference.csv")).unwrap();
    let mut worst: f64 = 0.0;
    let mut rows = 0;
    for line in table.lines().filter(|l| !l.starts_with('#') && !l.trim().is_empty()) {
        let f: Vec<&str> = line.split(',').collect();
        let j = sun_json(&[
            "--time",
            f[0],
            "--lat",
            f[1],
            "--lon",
            f[2],
            "--delta-t",
            "0",
            "--pressure",
            "1000",
            "--temperature",
            "10",
        ]);
        let (az, zen): (f64, f64) = (f[3].parse().unwrap(), f[4].parse().unwrap());
        let da = wrap(j["azimuth_deg"].as_f64().unwrap() - az).abs();
        let dz = (j["zenith_deg"].as_f64().unwrap() - zen).abs();
        worst = worst.max(da).max(dz);
        assert!(da < 1e-4 && dz < 1e-4, "{line}: azimuth off {da:e}, zenith off {dz:e}: {j}");
        rows += 1;
    }
    eprintln!("{rows} NREL reference positions: worst difference {worst:.2e} degrees");
    assert_eq!(rows, 12);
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

const SCENE_HEAD: &str = r#"
[camera]
position = [0.0, 1.6, 3.2]
look_at = [0.0, 0.1, 0.0]
[sky]
irradiance = [0.3, 0.35, 0.4]
[[mesh]]
name = "ground"
shape = "plane"
size = [4.0, 4.0]
"#;

/// `[sun] time, latitude, longitude, north_deg` places the sun as `sunsky sun` does.
#[test]
fn scene_files_take_the_sun_from_time_and_place() {
    let toml = format!(
        "{SCENE_HEAD}[sun]\nirradiance = [1.0, 0.85, 0.8]\ntime = \"2026-06-21T15:00:00+02:00\"\nlatitude = 48.21\nlongitude = 16.37\nheight_m = 190\nnorth_deg = 180\n"
    );
    let s = parse_scene_str(&toml, "vienna.toml", &repo().join("scenes")).unwrap();
    let j = sun_json(&[
        "--time",
        "2026-06-21T15:00:00+02:00",
        "--lat",
        "48.21",
        "--lon",
        "16.37",
        "--height",
        "190",
        "--north-deg",
        "180",
    ]);
    for k in 0..3 {
        assert!(
            (s.sun_direction[k] as f64 - j["direction"][k].as_f64().unwrap()).abs() < 1e-6,
            "{:?} vs {j}",
            s.sun_direction
        );
    }
    // Mid-afternoon in June at 48 N: high in the south-west; with north at -Z, west is -X.
    let el = j["elevation_deg"].as_f64().unwrap();
    assert!(el > 40.0 && el < 60.0 && s.sun_direction.x < 0.0 && s.sun_direction.z > 0.0, "{j}");
    assert!(s.sun_place.is_some());
    // TOML's own offset date-time reads the same.
    let bare = toml.replace("\"2026-06-21T15:00:00+02:00\"", "2026-06-21T15:00:00+02:00");
    let t = parse_scene_str(&bare, "vienna.toml", &repo().join("scenes")).unwrap();
    assert_eq!(t.sun_direction, s.sun_direction);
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
    let scene = |sun: &str| {
        parse_scene_str(&format!("{SCENE_HEAD}[sun]\nirradiance = [1, 1, 1]\n{sun}"), "t.toml", &repo().join("scenes"))
    };
    for (sun, field, needle) in [
        ("time = \"2026-06-21T15:00:00Z\"\nlatitude = 48\nlongitude = 16\n", "sun.north_deg", "heading"),
        ("time = \"2026-06-21T15:00:00Z\"\nlongitude = 16\nnorth_deg = 0\n", "sun.latitude", "latitude"),
        ("time = \"noon\"\nlatitude = 48\nlongitude = 16\nnorth_deg = 0\n", "sun.time", "RFC 3339"),
        (
            "time = \"2026-06-21T15:00:00Z\"\nlatitude = 148\nlongitude = 16\nnorth_deg = 0\n",
            "sun.latitude",
            "[-90, 90]",
        ),
        (
            "time = \"2026-06-21T15:00:00Z\"\nlatitude = 48\nlongitude = 16\nnorth_deg = 0\nheight_m = 1e6\n",
            "sun.height_m",
            "metres",
        ),
        ("time = 2026-06-21T15:00:00\nlatitude = 48\nlongitude = 16\nnorth_deg = 0\n", "sun.time", "offset"),
        (
            "time = \"2026-06-21T15:00:00Z\"\nlatitude = 48\nlongitude = 16\nnorth_deg = 0\nelevation_deg = 30\n",
            "sun.time",
            "not two",
        ),
        ("elevation_deg = 30\nlatitude = 48\n", "sun.time", "only with sun.time"),
    ] {
        let e = scene(sun).err().unwrap_or_else(|| panic!("{sun} should be refused")).to_string();
        assert!(e.contains(field) && e.contains(needle), "{sun}: {e}");
    }
}
