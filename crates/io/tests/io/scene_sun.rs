//! Scene files that give the sun as a time and a place (`[sun] time, latitude, longitude,
//! north_deg`): placed as `sunsky_model::sun` places it, and refused by field when wrong.

use sunsky_io::scene::parse_scene_str;
use sunsky_model::sun::{solar_position, SunPlace};
use sunsky_testkit::repo;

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

/// `[sun] time, latitude, longitude, north_deg` places the sun as `sun::solar_position` does.
#[test]
fn scene_files_take_the_sun_from_time_and_place() {
    let toml = format!(
        "{SCENE_HEAD}[sun]\nirradiance = [1.0, 0.85, 0.8]\ntime = \"2026-06-21T15:00:00+02:00\"\nlatitude = 48.21\nlongitude = 16.37\nheight_m = 190\nnorth_deg = 180\n"
    );
    let s = parse_scene_str(&toml, "vienna.toml", &repo().join("scenes")).unwrap();
    let place = SunPlace {
        height_m: 190.0,
        north_deg: 180.0,
        ..SunPlace::new("2026-06-21T15:00:00+02:00", 48.21, 16.37).unwrap()
    };
    let p = solar_position(&place).unwrap();
    for k in 0..3 {
        assert!((s.sun_direction[k] - p.direction[k]).abs() < 1e-6, "{:?} vs {p:?}", s.sun_direction);
    }
    // Mid-afternoon in June at 48 N: high in the south-west; with north at -Z, west is -X.
    let el = p.elevation_deg;
    assert!(el > 40.0 && el < 60.0 && s.sun_direction.x < 0.0 && s.sun_direction.z > 0.0, "{p:?}");
    assert!(s.sun_place.is_some());
    // TOML's own offset date-time reads the same.
    let bare = toml.replace("\"2026-06-21T15:00:00+02:00\"", "2026-06-21T15:00:00+02:00");
    let t = parse_scene_str(&bare, "vienna.toml", &repo().join("scenes")).unwrap();
    assert_eq!(t.sun_direction, s.sun_direction);
}

/// A scene file's `[sun]` that cannot be a time and a place is refused, naming the field.
#[test]
fn bad_times_and_places_in_a_scene_file_name_the_field() {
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

/// The third round's `[sun]` cases: each error names its own field (the azimuth was named
/// `sun.elevation_deg`, a NaN temperature `sun.pressure_mbar`, a number as the time "untagged
/// enum TimeDesc"), a heading or an azimuth beyond a turn is refused (1e300 lost every bit of
/// the angle), and a direction with huge components is the direction it names.
#[test]
fn sun_fields_name_themselves_and_huge_values_are_caught() {
    let scene = |sun: &str| {
        parse_scene_str(&format!("{SCENE_HEAD}[sun]\nirradiance = [1, 1, 1]\n{sun}"), "t.toml", &repo().join("scenes"))
    };
    let place = "latitude = 48\nlongitude = 16\nnorth_deg = 0\n";
    for (sun, field, needle) in [
        ("elevation_deg = 30\nazimuth_deg = nan\n", "sun.azimuth_deg", "[-360, 360]"),
        ("elevation_deg = 30\nazimuth_deg = 1e30\n", "sun.azimuth_deg", "[-360, 360]"),
        ("elevation_deg = 95\nazimuth_deg = 10\n", "sun.elevation_deg", "[-90, 90]"),
        (&format!("time = \"2026-06-21T15:00:00Z\"\n{place}temperature_c = nan\n"), "sun.temperature_c", "finite"),
        (
            &format!("time = \"2026-06-21T15:00:00Z\"\n{place}temperature_c = -300\n"),
            "sun.temperature_c",
            "(-273, 100]",
        ),
        (&format!("time = \"2026-06-21T15:00:00Z\"\n{place}pressure_mbar = 0\n"), "sun.pressure_mbar", "(0, 2000]"),
        (&format!("time = 20260621\n{place}"), "sun.time", "20260621 (of type integer) is not a time"),
        (&format!("time = \"-2001-06-21T12:00:00Z\"\n{place}"), "sun.time", "year -2001 is outside -2000..=6000"),
        (&format!("time = \"6001-06-21T12:00:00Z\"\n{place}"), "sun.time", "year 6001"),
        (
            "time = \"2026-06-21T15:00:00Z\"\nlatitude = 48\nlongitude = 16\nnorth_deg = 1e300\n",
            "sun.north_deg",
            "[-360, 360]",
        ),
        ("direction = [1e-30, 1e-30, 0]\n", "sun.direction", "non-zero"),
        ("direction = [nan, 1, 0]\n", "sun.direction", "finite"),
    ] {
        let e = scene(sun).err().unwrap_or_else(|| panic!("{sun} should be refused")).to_string();
        assert!(e.contains(field) && e.contains(needle), "{sun}: {e}");
    }
    // [1e30, 1e30, 0]: 45 degrees up (its f32 length overflowed, and it normalised to zero).
    let s = scene("direction = [1e30, 1e30, 0]\n").unwrap();
    assert!((s.sun_direction.y - std::f32::consts::FRAC_1_SQRT_2).abs() < 1e-6, "{}", s.sun_direction);
    // Years before 0 take a sign, as docs/sun.md promises -2000..6000.
    let s = scene(&format!("time = \"-1000-03-20T12:00:00Z\"\n{place}")).unwrap();
    assert!(s.sun_direction.is_finite() && s.sun_place.is_some());
    assert!(sunsky_model::sun::parse_time("-2000-01-01T00:00:00+01:00").is_ok());
    assert!(sunsky_model::sun::parse_time("+2026-06-21T12:00:00Z").is_ok());
}
