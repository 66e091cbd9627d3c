//! `sunsky sun`: where the sun is at a time and place (NREL SPA, `sunsky_model::sun`), and its
//! direction in the twin's frame. No device: it is arithmetic.

use anyhow::Result;
use clap::Args;
use sunsky_model::sun::{solar_position, SunPlace, DEFAULT_DELTA_T_S, STANDARD_PRESSURE_MBAR, STANDARD_TEMPERATURE_C};

#[derive(Args, Debug)]
pub struct SunArgs {
    /// RFC 3339 time with its offset: 2026-06-21T12:00:00+02:00, or ...Z for UTC.
    /// Years before 0 take a sign (-1000-06-21T12:00:00Z); SPA is valid for -2000..=6000.
    #[arg(long, value_name = "T", allow_hyphen_values = true)]
    pub time: String,
    /// Latitude, degrees north (negative: south).
    #[arg(long, value_name = "DEG", allow_hyphen_values = true)]
    pub lat: f64,
    /// Longitude, degrees east (negative: west).
    #[arg(long, value_name = "DEG", allow_hyphen_values = true)]
    pub lon: f64,
    /// Height above sea level, metres.
    #[arg(long, value_name = "M", default_value_t = 0.0, allow_hyphen_values = true)]
    pub height: f64,
    /// The twin's heading: true north in scene coordinates, degrees from +Z towards +X (as a
    /// scene's `azimuth_deg`); the scene azimuth of the sun is north_deg - SPA's azimuth.
    #[arg(long, value_name = "H", default_value_t = 0.0, allow_hyphen_values = true)]
    pub north_deg: f64,
    /// ΔT = TT - UT, seconds.
    #[arg(long, value_name = "S", default_value_t = DEFAULT_DELTA_T_S, allow_hyphen_values = true)]
    pub delta_t: f64,
    /// Air pressure for the refraction correction, mbar.
    #[arg(long, value_name = "MBAR", default_value_t = STANDARD_PRESSURE_MBAR, allow_hyphen_values = true)]
    pub pressure: f64,
    /// Air temperature for the refraction correction, degrees C.
    #[arg(long, value_name = "C", default_value_t = STANDARD_TEMPERATURE_C, allow_hyphen_values = true)]
    pub temperature: f64,
    /// Print one JSON object instead of the text.
    #[arg(long)]
    pub json: bool,
}

pub(super) fn sun(a: SunArgs) -> Result<()> {
    let place = SunPlace {
        height_m: a.height,
        north_deg: a.north_deg,
        delta_t_s: a.delta_t,
        pressure_mbar: a.pressure,
        temperature_c: a.temperature,
        ..SunPlace::new(&a.time, a.lat, a.lon).map_err(|e| anyhow::anyhow!("--{e:#}"))?
    };
    // The error's first word is the input's name: say it as its flag.
    let p = solar_position(&place).map_err(|e| {
        let m = format!("{e:#}");
        let flag = match m.split_whitespace().next().unwrap_or("") {
            "north_deg" => "--north-deg",
            "delta_t" => "--delta-t",
            "latitude" => "--lat",
            "longitude" => "--lon",
            "height" => "--height",
            "pressure" => "--pressure",
            "temperature" => "--temperature",
            _ => "--time",
        };
        anyhow::anyhow!("{flag}: {m}")
    })?;
    if a.json {
        let j = serde_json::json!({
            "time": place.time.to_rfc3339(),
            "latitude": place.latitude,
            "longitude": place.longitude,
            "height_m": place.height_m,
            "north_deg": place.north_deg,
            "delta_t_s": place.delta_t_s,
            "pressure_mbar": place.pressure_mbar,
            "temperature_c": place.temperature_c,
            "algorithm": "NREL SPA (solar-positioning crate), apparent topocentric, refraction-corrected",
            "elevation_deg": p.elevation_deg,
            "azimuth_deg": p.azimuth_deg,
            "zenith_deg": p.zenith_deg,
            "scene_azimuth_deg": p.scene_azimuth_deg,
            "direction": p.direction,
            "above_horizon": p.elevation_deg > 0.0,
        });
        println!("{}", serde_json::to_string_pretty(&j)?);
    } else {
        println!(
            "sun at {} ({:.6} N, {:.6} E, {} m; NREL SPA, refraction at {} mbar, {} C, ΔT {} s)",
            place.time.to_rfc3339(),
            place.latitude,
            place.longitude,
            place.height_m,
            place.pressure_mbar,
            place.temperature_c,
            place.delta_t_s
        );
        println!("  elevation {:9.5} deg  (zenith {:.5})", p.elevation_deg, p.zenith_deg);
        println!("  azimuth   {:9.5} deg  clockwise from true north", p.azimuth_deg);
        println!(
            "  scene     azimuth {:.5} deg from +Z towards +X (north at {} deg), direction [{:.6}, {:.6}, {:.6}]",
            p.scene_azimuth_deg, place.north_deg, p.direction[0], p.direction[1], p.direction[2]
        );
        if p.elevation_deg <= 0.0 {
            println!("  the sun is below the horizon: no sunlight (an estimate would find La only)");
        }
    }
    Ok(())
}
