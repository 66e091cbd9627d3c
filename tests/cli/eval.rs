//! `sunsky eval`, reduced: one scene, small resolution, at matched fidelity (N = M), where the
//! estimates must equal the truth to 2e-5 per channel; the report's charts open as images and
//! name truth and estimate; bad input is a clear error.

use crate::runner::*;

#[test]
fn reduced_eval_is_exact_at_matched_fidelity_and_charts_open() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path();
    let run = sunsky()
        .args(["eval", "--out", out.to_str().unwrap(), "--protocol", "sun-colour,day-cycle", "--scene", "statue"])
        .args(["--width", "96", "--height", "72", "--lights", "32", "--ref-lights", "32", "--shadow-res", "256"])
        .args(["--day-frames", "40", "--quiet", "--validation"])
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(stdout.contains("sun-colour") && stdout.contains("day-cycle"), "{stdout}");

    let res: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("results.json")).unwrap()).unwrap();
    let statics = res["static_results"].as_array().unwrap();
    assert_eq!(statics.len(), 4, "four sun-colour settings on one scene");
    let within = |e: &serde_json::Value, t: &serde_json::Value, what: &str| {
        for k in 0..3 {
            let (e, t) = (e[k].as_f64().unwrap(), t[k].as_f64().unwrap());
            // Matched fidelity (N = M): the same model and maps on both sides, so the estimate
            // is the truth to f32 rendering noise (measured worst 2.1e-7 relative on lavapipe).
            // A solver bias of 0.01 % fails.
            assert!((e - t).abs() <= 2e-5 * t, "{what} channel {k}: {e} vs truth {t}");
        }
    };
    for r in statics {
        within(&r["sunsky_la"], &r["true_la"], "La");
        within(&r["sunsky_ld"], &r["true_ld"], "Ld");
        assert!(r["thesis_la"].is_array(), "statue is the thesis's scene2");
        assert!(out.join(r["compare_png"].as_str().unwrap()).exists());
    }
    let days = res["day_cycles"].as_array().unwrap();
    assert_eq!(days.len(), 1);
    let d = &days[0];
    let frames = d["frames"].as_array().unwrap();
    assert!(frames.len() >= 30, "nearly every frame estimated: {}", frames.len());
    for (e, t) in d["sunsky_ld"].as_array().unwrap().iter().zip(d["true_ld"].as_array().unwrap()) {
        within(e, t, "day-cycle Ld");
    }
    for (e, t) in d["sunsky_la"].as_array().unwrap().iter().zip(d["true_la"].as_array().unwrap()) {
        within(e, t, "day-cycle La");
    }
    assert!(res["summary"].as_array().unwrap().len() == 2);

    // Charts: PNG decodes at its size, SVG names truth and estimate, axes are labelled.
    let charts: Vec<_> = std::fs::read_dir(out.join("charts")).unwrap().map(|e| e.unwrap().path()).collect();
    let pngs: Vec<_> = charts.iter().filter(|p| p.extension().unwrap() == "png").collect();
    let svgs: Vec<_> = charts.iter().filter(|p| p.extension().unwrap() == "svg").collect();
    assert_eq!(pngs.len(), 3, "day-cycle La, Ld and one error chart: {charts:?}");
    assert_eq!(svgs.len(), pngs.len());
    for p in &pngs {
        let img = image::open(p).unwrap().to_rgb8();
        assert!(img.width() >= 800 && img.height() >= 400);
        let distinct: std::collections::HashSet<_> = img.pixels().map(|p| p.0).collect();
        assert!(distinct.len() > 20, "{} is not a blank image", p.display());
    }
    let day_svg = std::fs::read_to_string(svgs.iter().find(|p| p.to_string_lossy().contains("_Ld")).unwrap()).unwrap();
    for needle in ["Ld R truth", "Ld B sunsky estimate", "frame (sunrise to sunset)", "linear irradiance"] {
        assert!(day_svg.contains(needle), "day-cycle chart lacks '{needle}'");
    }
    let bar_svg =
        std::fs::read_to_string(svgs.iter().find(|p| p.to_string_lossy().contains("error")).unwrap()).unwrap();
    for needle in ["sunsky La", "thesis Ld", "relative error, %", "setting 4"] {
        assert!(bar_svg.contains(needle), "error chart lacks '{needle}'");
    }
    // Reports: the markdown links the charts, the HTML embeds them, both state the machine.
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("## Summary") && md.contains("charts/day_cycle_statue_n32_Ld.png") && md.contains("Machine"));
    assert!(md.contains("96x72"), "the report states its resolution");
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.matches("data:image/png;base64,").count() >= 3 + 4);
}

#[test]
fn eval_rejects_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let o = dir.path().to_str().unwrap().to_string();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["eval", "--out", &o, "--lights", "0"], "lights 0"),
        (vec!["eval", "--out", &o, "--ref-lights", "9000"], "lights 9000"),
        (vec!["eval", "--out", &o, "--scene", "moon"], "--scene moon"),
        (vec!["eval", "--out", &o, "--protocol", "moonlight"], "moonlight"),
        (vec!["eval", "--out", &o, "--scene", "bricks", "--protocol", "sun-strength"], "bricks"),
        (vec!["eval", "--out", &o, "--day-frames", "2"], "--day-frames"),
        (vec!["eval", "--out", "/proc/no/such"], "/proc/no/such"),
        (
            vec!["eval", "--out", &o, "--scenes", "/no/scenes", "--scene", "statue", "--protocol", "sun-colour"],
            "/no/scenes",
        ),
        (vec!["eval"], "--out"),
    ];
    assert_clear_errors(&cases);
}
