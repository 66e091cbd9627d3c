//! The sun from time and place (`sun`) against NREL's reference table: 12 of its positions
//! (spa.c's output; tests/data/spa_reference.csv). NREL's published example, the twin's heading
//! and bad places are the module's unit tests; `sunsky sun` is the command line harness's.

use sunsky_model::sun::{solar_position, SunPlace};

/// Angle difference in degrees, wrapped to [-180, 180).
fn wrap(d: f64) -> f64 {
    (d + 180.0).rem_euclid(360.0) - 180.0
}

/// 12 of NREL's reference positions (spa.c's output; tests/data/spa_reference.csv), four
/// places, 1910-2110, day and night: within 1e-4 degrees.
#[test]
fn spa_matches_nrels_reference_table() {
    let table = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/spa_reference.csv")).unwrap();
    let mut worst: f64 = 0.0;
    let mut rows = 0;
    for line in table.lines().filter(|l| !l.starts_with('#') && !l.trim().is_empty()) {
        let f: Vec<&str> = line.split(',').collect();
        let place = SunPlace {
            delta_t_s: 0.0,
            pressure_mbar: 1000.0,
            temperature_c: 10.0,
            ..SunPlace::new(f[0], f[1].parse().unwrap(), f[2].parse().unwrap()).unwrap()
        };
        let p = solar_position(&place).unwrap();
        let (az, zen): (f64, f64) = (f[3].parse().unwrap(), f[4].parse().unwrap());
        let da = wrap(p.azimuth_deg - az).abs();
        let dz = (p.zenith_deg - zen).abs();
        worst = worst.max(da).max(dz);
        assert!(da < 1e-4 && dz < 1e-4, "{line}: azimuth off {da:e}, zenith off {dz:e}: {p:?}");
        rows += 1;
    }
    eprintln!("{rows} NREL reference positions: worst difference {worst:.2e} degrees");
    assert_eq!(rows, 12);
}
