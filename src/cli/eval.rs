//! `sunsky eval`: the thesis's evaluation protocols.

use super::common::*;
use sunsky_render::photo::Footprint;

#[derive(Args, Debug)]
pub struct EvalArgs {
    /// Output folder (created): report.md, report.html, results.json, charts/, per-setting images.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Hemisphere lights of the digital view; one evaluation per value (comma-separated or repeated).
    #[arg(long, value_name = "N", value_delimiter = ',', default_values_t = [9u32, 256], allow_hyphen_values = true)]
    pub lights: Vec<u32>,
    /// Hemisphere lights of the camera view and the truth (reference fidelity; above every N, so
    /// the estimate meets honest discretisation error; equal to N is matched fidelity).
    #[arg(long, value_name = "M", default_value_t = 1024, allow_hyphen_values = true)]
    pub ref_lights: u32,
    /// Only these protocols (comma-separated or repeated; default: all four).
    #[arg(long, value_name = "NAME", value_delimiter = ',')]
    pub protocol: Vec<sunsky_jobs::eval::Protocol>,
    /// Only these scenes (wall_holes, statue, wall_roof, bricks; default: each protocol's).
    #[arg(long, value_name = "NAME", value_delimiter = ',')]
    pub scene: Vec<String>,
    /// Image width in pixels.
    #[arg(long, default_value_t = 320, allow_hyphen_values = true)]
    pub width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 240, allow_hyphen_values = true)]
    pub height: u32,
    /// Shadow-map resolution (both views).
    #[arg(long, value_name = "R", default_value_t = 512, allow_hyphen_values = true)]
    pub shadow_res: u32,
    /// Frames of the day cycle (the thesis: 400).
    #[arg(long, value_name = "F", default_value_t = 400, allow_hyphen_values = true)]
    pub day_frames: u32,
    /// Folder holding the scene files.
    #[arg(long, value_name = "DIR")]
    pub scenes: Option<PathBuf>,
    /// The second reference: a folder with one path-traced reference per scene
    /// (`DIR/<scene>/reference.json`, from `ci/path-traced-references`). Adds path-traced.md,
    /// path-traced.json and a section of report.md: the static protocols against the path tracer.
    #[arg(long, value_name = "DIR")]
    pub path_traced: Option<PathBuf>,
    /// With --path-traced: the digital view's samples per photo pixel, K x K box-averaged (1:
    /// pixel centre, as the own-model protocols use; auto: photo mode's default, 4 for photos up
    /// to 512x512).
    #[arg(long, value_name = "K|auto", default_value = "auto", requires = "path_traced", allow_hyphen_values = true)]
    pub footprint: Footprint,
    /// With --path-traced: bounces of light off the twin (docs/bounce-light.md): auto (0 to 3
    /// per photo, by held-out residual), or K (0: none; the baseline without bounce light).
    #[arg(long, value_name = "K|auto", default_value = "auto", requires = "path_traced", allow_hyphen_values = true)]
    pub bounces: sunsky_render::photo::Bounces,
    /// With --path-traced: only the comparison against the path tracer (no own-model protocols,
    /// no report.html).
    #[arg(long, requires = "path_traced")]
    pub path_traced_only: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    #[command(flatten)]
    pub device: DeviceArgs,
}

pub(super) fn eval(a: EvalArgs) -> Result<()> {
    use sunsky_jobs::eval::{report, run, validate, EvalSettings, Protocol};
    let scene_dir =
        a.scenes.clone().unwrap_or_else(|| default_scene().parent().map(Path::to_path_buf).unwrap_or_default());
    let s = EvalSettings {
        width: a.width,
        height: a.height,
        lights: a.lights.clone(),
        ref_lights: a.ref_lights,
        shadow_res: a.shadow_res,
        protocols: if a.protocol.is_empty() { Protocol::ALL.to_vec() } else { a.protocol.clone() },
        scenes: (!a.scene.is_empty()).then(|| a.scene.clone()),
        day_frames: a.day_frames,
        scene_dir,
    };
    validate(&s)?;
    if let Some(dir) = &a.path_traced {
        sunsky_jobs::eval::path_traced::check(&s, dir)?;
    }
    sunsky_jobs::eval::charts::ensure_font()?;
    sunsky_io::output::check_outputs("--out", &a.out, &[], &[])?;
    let core = start_device(&a.device)?;
    let bar = progress_bar(a.quiet, 1, "{spinner} [{elapsed_precise}] [{bar:30}] {percent}% eta {eta} {msg}");
    let mut files = vec![];
    if !a.path_traced_only {
        let res = run(&core, &s, &a.out, &mut |done, total, what| {
            bar.set_length(total.max(1));
            bar.set_position(done);
            bar.set_message(what.to_string());
        })?;
        bar.finish_and_clear();
        files = report::write(&res, &a.out)?;
        println!("eval       {} protocols on {} in {:.0} s", res.timings.len(), res.machine.device, res.seconds);
        println!(
            "{:<14} {:>5} {:>17} {:>17} {:>17} {:>17}",
            "protocol", "N", "sunsky La med/max", "sunsky Ld med/max", "thesis La med/max", "thesis Ld med/max"
        );
        let p = |x: f64| if x.is_finite() { format!("{:.2}%", 100.0 * x) } else { "missing".into() };
        let st = |s: Option<sunsky_jobs::eval::Stat>| {
            s.map_or("-".to_string(), |s| format!("{}/{}", p(s.median), p(s.worst)))
        };
        for r in &res.summary {
            println!(
                "{:<14} {:>5} {:>17} {:>17} {:>17} {:>17}",
                r.protocol.name(),
                r.lights,
                st(Some(r.sunsky_la)),
                st(Some(r.sunsky_ld)),
                st(r.thesis_la),
                st(r.thesis_ld)
            );
        }
    }
    if let Some(dir) = &a.path_traced {
        let n = *s.lights.iter().max().expect("validated: at least one");
        let bounce = sunsky_render::photo::BounceSettings { bounces: a.bounces, ..Default::default() };
        let (results, metas) =
            sunsky_jobs::eval::path_traced::run(&core, &s, dir, n, a.footprint, bounce, &mut |what| {
                bar.set_message(what.to_string())
            })?;
        let md = sunsky_jobs::eval::path_traced::table(&results, &metas);
        let fp = footprints(a.footprint, &metas);
        let b = a.bounces;
        println!("\nagainst the path tracer (digital view N={n}, footprint {fp}, bounces {b}):\n{md}");
        sunsky_io::output::write_file_named(
            &a.out.join("path-traced.md"),
            format!("# Against the path tracer (digital view N={n}, footprint {fp}, bounces {b})\n\n{md}"),
        )?;
        sunsky_io::output::write_file_named(
            &a.out.join("path-traced.json"),
            serde_json::to_string_pretty(
                &serde_json::json!({"lights": n, "footprint": fp, "bounces": b.to_string(), "references": metas, "results": results}),
            )?,
        )?;
        let report = a.out.join("report.md");
        if !a.path_traced_only {
            let mut text = sunsky_io::output::read_input_text(&report, sunsky_io::output::MAX_TEXT_BYTES)?;
            text.push_str(&format!(
                "\n## Against the path tracer (second reference; digital view N={n}, footprint {}, bounces {b})\n\n{md}",
                fp
            ));
            sunsky_io::output::write_file_named(&report, text)?;
        }
    }
    if !files.is_empty() {
        println!("wrote      {} ({} files)", a.out.join("report.html").display(), files.len());
    }
    validation_clean(&core)
}

/// The footprint as asked and as resolved for the references' sizes: "auto (4)", "1".
fn footprints(f: Footprint, metas: &[sunsky_jobs::eval::path_traced::ReferenceMeta]) -> String {
    let mut ks: Vec<u32> = metas.iter().map(|m| f.resolve(m.width, m.height)).collect();
    ks.sort_unstable();
    ks.dedup();
    let ks = ks.iter().map(|k| k.to_string()).collect::<Vec<_>>().join(", ");
    match f {
        Footprint::Auto => format!("auto ({ks})"),
        Footprint::Samples(_) => ks,
    }
}
