//! Where the sun is, from time and place: NREL's Solar Position Algorithm (Reda & Andreas
//! 2003, as the `solar-positioning` crate implements it; the crate named `spa` is another
//! algorithm), turned into a direction in the twin's frame by the twin's heading.
//!
//! SPA gives the apparent topocentric position: `azimuth_deg` clockwise from true north (N, E,
//! S, W = 0, 90, 180, 270) and `zenith_deg` corrected for refraction (SPA's formula, at
//! `pressure_mbar` and `temperature_c`; SPA applies it only while the sun is above
//! -(0.26667 + 0.5667) degrees, its sunrise angle). Defaults: 1013.25 mbar and 12 C (the
//! issue's choice, as pvlib's; the crate's `RefractionCorrection::standard()` takes 15 C) and
//! ΔT = TT - UT = 67 s, NREL's example's (about 69 s today; a second of ΔT moves the sun by
//! 0.004 degrees).
//!
//! The frame. The scene is right-handed with +Y up, and its azimuths (`azimuth_deg` of
//! `[sun]`) are measured from +Z towards +X. `north_deg` is the direction of true north in
//! those terms. Seen from above, +Z towards +X turns counter-clockwise and north towards east
//! clockwise (with +Y up and north at +Z, east is N x Up = -X), so the sun's azimuth in the
//! scene is `north_deg - azimuth_deg`. Example: a twin built from ENU map coordinates as
//! (x, y, z) = (east, up, -north) has north at -Z, `north_deg = 180`, and an eastern sun
//! (azimuth 90) at scene azimuth 90, +X.

use anyhow::{bail, Context, Result};
use glam::Vec3;
use serde::Serialize;

/// Sun direction from elevation above the horizon and azimuth (degrees). Azimuth 0 points to +Z,
/// 90 to +X: `d = (cos(el) sin(az), sin(el), cos(el) cos(az))`.
pub fn sun_direction_from_angles(elevation_deg: f32, azimuth_deg: f32) -> Vec3 {
    let (el, az) = (elevation_deg.to_radians(), azimuth_deg.to_radians());
    Vec3::new(el.cos() * az.sin(), el.sin(), el.cos() * az.cos())
}

/// The refraction's default atmosphere (1013.25 mbar, 12 C) and NREL's example's ΔT.
pub const STANDARD_PRESSURE_MBAR: f64 = 1013.25;
pub const STANDARD_TEMPERATURE_C: f64 = 12.0;
pub const DEFAULT_DELTA_T_S: f64 = 67.0;

/// A time and a place on Earth, and how the twin is turned against north.
#[derive(Clone, Debug, PartialEq)]
pub struct SunPlace {
    /// RFC 3339, with its offset ("2026-06-21T12:00:00+02:00", or "...Z").
    pub time: chrono::DateTime<chrono::FixedOffset>,
    /// Degrees, positive north.
    pub latitude: f64,
    /// Degrees, positive east.
    pub longitude: f64,
    /// Metres above sea level.
    pub height_m: f64,
    /// True north in scene coordinates, degrees from +Z towards +X (as `azimuth_deg`).
    pub north_deg: f64,
    /// TT - UT, seconds.
    pub delta_t_s: f64,
    pub pressure_mbar: f64,
    pub temperature_c: f64,
}

impl SunPlace {
    /// A place at sea level, the twin's north at +Z, the default atmosphere (1013.25 mbar, 12 C) and ΔT 67 s.
    pub fn new(time: &str, latitude: f64, longitude: f64) -> Result<SunPlace> {
        Ok(SunPlace {
            time: parse_time(time)?,
            latitude,
            longitude,
            height_m: 0.0,
            north_deg: 0.0,
            delta_t_s: DEFAULT_DELTA_T_S,
            pressure_mbar: STANDARD_PRESSURE_MBAR,
            temperature_c: STANDARD_TEMPERATURE_C,
        })
    }
}

/// Years SPA is valid for (NREL/TP-560-34302): the time's year must lie in this range.
pub const YEARS: std::ops::RangeInclusive<i32> = -2000..=6000;

/// An RFC 3339 time with an offset; the error names the input and what is missing. Years
/// before 0 (and after 9999) carry a sign, as ISO 8601's expanded years do:
/// `-1000-06-21T12:00:00Z` is 1001 BC (astronomical year numbering, year 0 = 1 BC).
pub fn parse_time(s: &str) -> Result<chrono::DateTime<chrono::FixedOffset>> {
    let t = s.trim();
    let bad = || {
        format!(
            "time '{s}': not an RFC 3339 time with an offset (for example 2026-06-21T12:00:00+02:00 or \
             2026-06-21T10:00:00Z; years before 0 with a sign: -1000-06-21T12:00:00Z)"
        )
    };
    let parsed = if t.starts_with(['-', '+']) {
        // chrono's %Y takes a signed year; RFC 3339's `Z` is the offset +00:00.
        let z = t.strip_suffix(['Z', 'z']).map(|head| format!("{head}+00:00"));
        chrono::DateTime::parse_from_str(z.as_deref().unwrap_or(t), "%Y-%m-%dT%H:%M:%S%.f%:z").with_context(bad)?
    } else {
        chrono::DateTime::parse_from_rfc3339(t).with_context(bad)?
    };
    use chrono::Datelike;
    if !YEARS.contains(&parsed.year()) {
        bail!(
            "time '{s}': year {} is outside {}..={}, the years the solar position algorithm (NREL SPA) is valid for",
            parsed.year(),
            YEARS.start(),
            YEARS.end()
        );
    }
    Ok(parsed)
}

/// An azimuth or heading in degrees: within one turn either way. Beyond it f32/f64 keep
/// too few of the angle's bits (`1e300` degrees has none), so it is a mistake, not a turn.
pub fn check_azimuth(deg: f64) -> std::result::Result<(), String> {
    if deg.is_finite() && (-360.0..=360.0).contains(&deg) {
        Ok(())
    } else {
        Err(format!("{} degrees must be within [-360, 360]", shown(deg)))
    }
}

/// A number as a person reads it: 1e300 in exponent form, not its 301 digits.
pub fn shown(v: f64) -> String {
    if v.is_finite() && v != 0.0 && !(1e-4..1e9).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// Where the sun is (degrees) and its unit direction towards the sun in the scene's frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SunPosition {
    /// Apparent elevation above the horizon, 90 - `zenith_deg`.
    pub elevation_deg: f64,
    /// Clockwise from true north, as SPA gives it.
    pub azimuth_deg: f64,
    /// Apparent (refraction-corrected) topocentric zenith angle.
    pub zenith_deg: f64,
    /// The sun's azimuth in the scene, from +Z towards +X: `north_deg - azimuth_deg`, in [0, 360).
    pub scene_azimuth_deg: f64,
    /// Unit, towards the sun, scene frame.
    pub direction: [f32; 3],
}

/// SPA at `p`; every input checked, the error naming it.
pub fn solar_position(p: &SunPlace) -> Result<SunPosition> {
    use solar_positioning::{Location, RefractionCorrection, SolarPositions};
    let finite = |name: &str, v: f64| -> Result<()> {
        if !v.is_finite() {
            bail!("{name} {}: must be finite", shown(v));
        }
        Ok(())
    };
    finite("latitude", p.latitude)?;
    finite("longitude", p.longitude)?;
    finite("height", p.height_m)?;
    check_azimuth(p.north_deg).map_err(|e| anyhow::anyhow!("north_deg {e}"))?;
    finite("delta_t", p.delta_t_s)?;
    finite("pressure", p.pressure_mbar)?;
    finite("temperature", p.temperature_c)?;
    if !(-90.0..=90.0).contains(&p.latitude) {
        bail!("latitude {}: must be in [-90, 90] degrees (positive north)", shown(p.latitude));
    }
    if !(-180.0..=180.0).contains(&p.longitude) {
        bail!("longitude {}: must be in [-180, 180] degrees (positive east)", shown(p.longitude));
    }
    // The Dead Sea shore to above Everest: anything else is a unit mistake.
    if !(-500.0..=10_000.0).contains(&p.height_m) {
        bail!("height {} m: must be in [-500, 10000] metres above sea level", shown(p.height_m));
    }
    // ΔT is about a minute now; SPA's range of years allows a few hours.
    if p.delta_t_s.abs() > 8000.0 {
        bail!("delta_t {} s: must be within +-8000 s (TT - UT; 67 s is today's order)", shown(p.delta_t_s));
    }
    // Each named alone: the error's first word says which field it is.
    if !(p.pressure_mbar > 0.0 && p.pressure_mbar <= 2000.0) {
        bail!("pressure {} mbar: must be in (0, 2000] mbar", shown(p.pressure_mbar));
    }
    if !(p.temperature_c > -273.0 && p.temperature_c <= 100.0) {
        bail!("temperature {} C: must be in (-273, 100] degrees C", shown(p.temperature_c));
    }
    let refraction = RefractionCorrection::new(p.pressure_mbar, p.temperature_c)
        .map_err(|e| anyhow::anyhow!("pressure {} mbar / temperature {} C: {e}", p.pressure_mbar, p.temperature_c))?;
    let location = Location { latitude: p.latitude, longitude: p.longitude };
    let pos = SolarPositions::new().at(&p.time, location, p.height_m, p.delta_t_s, Some(refraction)).map_err(|e| {
        anyhow::anyhow!("solar position at {} ({}, {}): {e}", p.time.to_rfc3339(), p.latitude, p.longitude)
    })?;
    let (zenith, azimuth) = (pos.zenith_angle(), pos.azimuth());
    let scene_az = (p.north_deg - azimuth).rem_euclid(360.0);
    let (el, az) = ((90.0 - zenith).to_radians(), scene_az.to_radians());
    let d = Vec3::new((el.cos() * az.sin()) as f32, el.sin() as f32, (el.cos() * az.cos()) as f32).normalize();
    Ok(SunPosition {
        elevation_deg: 90.0 - zenith,
        azimuth_deg: azimuth,
        zenith_deg: zenith,
        scene_azimuth_deg: scene_az,
        direction: d.to_array(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// NREL's published example (spa_tester.c, SPA report NREL/TP-560-34302): 2003-10-17
    /// 12:30:30 at UTC-7, 39.742476 N 105.1786 W, 1830.14 m, 820 mbar, 11 C, ΔT 67 s:
    /// topocentric zenith 50.11162, azimuth 194.34024 degrees.
    #[test]
    fn nrel_example() {
        let p = SunPlace {
            height_m: 1830.14,
            pressure_mbar: 820.0,
            temperature_c: 11.0,
            ..SunPlace::new("2003-10-17T12:30:30-07:00", 39.742476, -105.1786).unwrap()
        };
        let s = solar_position(&p).unwrap();
        assert!((s.zenith_deg - 50.11162).abs() < 1e-4, "zenith {}", s.zenith_deg);
        assert!((s.azimuth_deg - 194.34024).abs() < 1e-4, "azimuth {}", s.azimuth_deg);
    }

    #[test]
    fn north_turns_the_scene_direction() {
        // Near the equinox at noon on the equator the sun is high; at 06:30 local solar time
        // it is low in the east. With north at +Z the east is -X; with north at -Z, +X.
        let east = |north: f64| {
            let p = SunPlace { north_deg: north, ..SunPlace::new("2026-03-20T06:40:00Z", 0.0, 0.0).unwrap() };
            solar_position(&p).unwrap()
        };
        let (a, b) = (east(0.0), east(180.0));
        assert!((a.azimuth_deg - 90.0).abs() < 5.0 && a.elevation_deg > 0.0, "{a:?}");
        assert!(a.direction[0] < -0.9, "north +Z: the eastern sun is at -X: {a:?}");
        assert!(b.direction[0] > 0.9, "north -Z: the eastern sun is at +X: {b:?}");
        let len = Vec3::from(a.direction).length();
        assert!((len - 1.0).abs() < 1e-6);
        assert!(((a.direction[1] as f64).asin().to_degrees() - a.elevation_deg).abs() < 1e-4);
    }

    #[test]
    fn bad_places_are_refused_by_name() {
        let p = SunPlace::new("2026-03-20T06:40:00Z", 0.0, 0.0).unwrap();
        for (q, what) in [
            (SunPlace { latitude: 91.0, ..p.clone() }, "latitude"),
            (SunPlace { longitude: f64::NAN, ..p.clone() }, "longitude"),
            (SunPlace { height_m: 1e6, ..p.clone() }, "height"),
            (SunPlace { pressure_mbar: -1.0, ..p.clone() }, "pressure"),
            (SunPlace { delta_t_s: 1e9, ..p.clone() }, "delta_t"),
        ] {
            let e = solar_position(&q).unwrap_err().to_string();
            assert!(e.contains(what), "{what}: {e}");
        }
        let e = parse_time("2026-03-20 06:40").unwrap_err().to_string();
        assert!(e.contains("RFC 3339") && e.contains("2026-03-20 06:40"), "{e}");
        assert!(parse_time("2026-03-20T06:40:00").is_err(), "a time without an offset is refused");
    }
}
