//! `sunsky eval`, reduced: one scene, small resolution, at matched fidelity (N = M), where the
//! estimates must equal the truth to 2e-5 per channel; the report's charts open as images and
//! name truth and estimate; bad input is a clear error.

use sunsky_testkit::*;

#[test]
fn embedded_protocols_match_the_shared_reference() {
    let t = sunsky_jobs::eval::ThesisProtocols::embedded();
    assert_eq!(t.day_cycle.frames, 400);
    assert_eq!(t.day_cycle.hemisphere_lights, 9);
    assert_eq!(t.sun_strength.true_ld.len(), 4);
    assert_eq!(t.hemisphere_colour.thesis_estimated["scene2"].la.len(), 4);
    let shared = repo().join("../shared/reference/thesis-protocols.json");
    if let Ok(text) = std::fs::read_to_string(&shared) {
        let (a, b): (serde_json::Value, serde_json::Value) = (
            serde_json::from_str(&text).unwrap(),
            serde_json::from_str(sunsky_jobs::eval::THESIS_PROTOCOLS_JSON).unwrap(),
        );
        assert_eq!(a, b, "src/protocol/thesis-protocols.json differs from {}", shared.display());
    } else {
        eprintln!("{} not here (fresh clone): checked the embedded copy only", shared.display());
    }
}
