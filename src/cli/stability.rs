//! `sunsky stability`: degradation sweeps, breakdown points, the temporal filter on the loop.

use super::common::*;

#[derive(Args, Debug)]
pub struct StabilityArgs {
    /// Scene file (TOML). Default: scenes/wall_holes.toml.
    pub scene: Option<PathBuf>,
    /// Output folder: report.md, points.csv, degradation-*.svg/png, temporal-*.svg/png.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Degradations to sweep (repeatable). Default: all.
    #[arg(long = "degradation", value_name = "NAME")]
    pub degradations: Vec<sunsky_jobs::stability::Degradation>,
    /// Hemisphere lights of the digital view (the estimate's model).
    #[arg(long, value_name = "N", default_value_t = 64, allow_hyphen_values = true)]
    pub lights: u32,
    /// Hemisphere lights of the camera view (the truth's fidelity).
    #[arg(long, value_name = "M", default_value_t = 256, allow_hyphen_values = true)]
    pub ref_lights: u32,
    /// Image width in pixels.
    #[arg(long, default_value_t = 160, allow_hyphen_values = true)]
    pub width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 120, allow_hyphen_values = true)]
    pub height: u32,
    /// Shadow-map resolution of both views (the shadow-resolution sweep changes the digital view's).
    #[arg(long, value_name = "R", default_value_t = 512, allow_hyphen_values = true)]
    pub shadow_res: u32,
    /// Frames of the temporal study's day cycle (its loop runs the thesis's 9 lights); 0: no temporal study.
    #[arg(long, value_name = "F", default_value_t = 120, allow_hyphen_values = true)]
    pub cycle_frames: u32,
    /// Frames per sun-colour setting in the temporal study's step run.
    #[arg(long, value_name = "F", default_value_t = 20, allow_hyphen_values = true)]
    pub step_frames: u32,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    #[command(flatten)]
    pub device: DeviceArgs,
}

pub(super) fn stability(a: StabilityArgs) -> Result<()> {
    use sunsky_jobs::stability::render::{day_cycle, sun_colour_steps, RenderSetup};
    use sunsky_jobs::stability::report::{write_report, ReportHeader, TemporalSection};
    use sunsky_jobs::stability::{breakdowns, calibration, sweep, Degradation};
    check_lights("lights", a.lights)?;
    check_lights("ref_lights", a.ref_lights)?;
    if a.cycle_frames != 0 && a.cycle_frames < 16 {
        bail!("--cycle-frames {}: must be 0 (no temporal study) or at least 16", a.cycle_frames);
    }
    if a.cycle_frames != 0 && !(2..=1000).contains(&a.step_frames) {
        bail!("--step-frames {}: must be within 2..=1000", a.step_frames);
    }
    let scene_path = a.scene.clone().unwrap_or_else(default_scene);
    let scene = load_scene(&scene_path)?;
    let degradations: Vec<Degradation> =
        if a.degradations.is_empty() { Degradation::ALL.to_vec() } else { a.degradations.clone() };
    sunsky_jobs::eval::charts::ensure_font()?;
    sunsky_io::output::check_outputs("--out", &a.out, &[], &[])?;
    let config = RenderConfig {
        width: a.width,
        height: a.height,
        shadow_res: a.shadow_res,
        ref_shadow_res: a.shadow_res,
        ..Default::default()
    };
    let core = start_device(&a.device)?;
    let setup =
        RenderSetup { core: core.clone(), scene: scene.clone(), config, lights: a.lights, ref_lights: a.ref_lights };
    let total: u64 = degradations.iter().map(|d| d.magnitudes().len() as u64).sum::<u64>() + 1;
    let bar = progress_bar(a.quiet, total, "{spinner} [{elapsed_precise}] [{bar:30}] {pos}/{len} {msg}");
    bar.set_message("base capture");
    let mut renderer = setup.renderer()?;
    let base = setup.base(&mut renderer)?;
    bar.inc(1);
    let points = sweep(
        &base,
        scene.light.la,
        scene.light.ld,
        &degradations,
        &mut |d, m| setup.render_degraded(&mut renderer, &base, d, m),
        &mut |d, m| {
            bar.set_message(format!("{} {m}", d.name()));
            bar.inc(1);
        },
    )?;
    drop(renderer); // before the temporal study's loops make theirs
    let b = breakdowns(&points, &degradations);
    let cal = calibration(&points);
    let mut runs = vec![];
    if a.cycle_frames > 0 {
        // The thesis's 9 lights: their estimates jitter as the sun moves (what the filter is for).
        let temporal = RenderSetup { lights: 9, ..setup.clone() };
        let filter = sunsky_model::temporal::FilterSettings::default();
        bar.set_message("temporal: day cycle");
        let run = day_cycle(&temporal, a.cycle_frames, filter)?;
        runs.push(TemporalSection { stem: "temporal-day-cycle", title: "Day cycle, N = 9: Ld raw and filtered", run });
        bar.set_message("temporal: sun-colour steps");
        let run = sun_colour_steps(&temporal, a.step_frames, filter)?;
        let title = "Sun-colour steps, N = 9: Ld raw and filtered";
        runs.push(TemporalSection { stem: "temporal-sun-colour-steps", title, run });
    }
    bar.finish_and_clear();
    let header = ReportHeader {
        scene: scene_path.display().to_string(),
        lines: vec![
            format!(
                "capture: {}x{}, digital view N = {} lights, camera view M = {} lights, shadow maps {} texels",
                a.width, a.height, a.lights, a.ref_lights, a.shadow_res
            ),
            format!("true light: La = {:?}, Ld = {:?}", scene.light.la, scene.light.ld),
            format!("device: {}", core.device_name),
            format!("command: sunsky stability {} --out {}", scene_path.display(), a.out.display()),
        ],
    };
    let path = write_report(&a.out, &header, &points, &b, &cal, &runs)?;
    print!("{}", sunsky_jobs::stability::report::breakdown_table(&b));
    println!(
        "calibration: truth within 2 stderr {:.1} %; ok with error > 10 %: {}/{} ({}/{} without white balance and albedo scale)",
        100.0 * cal.within_2se,
        cal.ok_but_wrong,
        cal.ok_points,
        cal.ok_but_wrong_observable,
        cal.ok_points_observable
    );
    for TemporalSection { title, run, .. } in &runs {
        for k in 0..3 {
            let x = run.ld_summary(k);
            let (jr, jf) = (x.jitter_raw, x.jitter_filtered);
            println!(
                "{title}: Ld {} jitter {jr:.5} -> {jf:.5} ({:.1}x), worst lag {}",
                ["R", "G", "B"][k],
                jr / jf,
                x.lag
            );
        }
    }
    println!("report     {}", path.display());
    validation_clean(&core)
}
