//! `sunsky study`: the hemisphere light-count study and its shard merge.

use super::common::*;

#[derive(Args, Debug)]
#[command(args_conflicts_with_subcommands = true)]
pub struct StudyArgs {
    #[command(subcommand)]
    pub merge: Option<StudyCommand>,
    /// Scene files (TOML). Default: the four thesis scenes in scenes/.
    pub scenes: Vec<PathBuf>,
    /// Output folder: study.json, study.csv, report.md, charts/.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Hemisphere lights N to sweep (comma-separated).
    #[arg(long, value_name = "N,...", value_delimiter = ',', default_values_t = [1u32, 2, 4, 9, 16, 32, 64, 128, 256, 512], allow_hyphen_values = true)]
    pub lights: Vec<u32>,
    /// Shadow-map resolutions R to sweep (comma-separated).
    #[arg(long, value_name = "R,...", value_delimiter = ',', default_values_t = [256u32, 512, 1024], allow_hyphen_values = true)]
    pub shadow_res: Vec<u32>,
    /// Timing repeats per configuration (median, min, max).
    #[arg(long, value_name = "K", default_value_t = 3, allow_hyphen_values = true)]
    pub repeats: u32,
    /// Camera view and truth: M lights.
    #[arg(long, value_name = "M", default_value_t = 1024, allow_hyphen_values = true)]
    pub ref_lights: u32,
    /// Camera view, truth and c_hi shadow-map resolution.
    #[arg(long, value_name = "R", default_value_t = 1024, allow_hyphen_values = true)]
    pub ref_shadow_res: u32,
    /// Lights of the high-fidelity sky visibility c_hi (the reference of the c RMSE).
    #[arg(long, value_name = "L", default_value_t = 2048, allow_hyphen_values = true)]
    pub c_ref_lights: u32,
    /// Image width in pixels.
    #[arg(long, default_value_t = 320, allow_hyphen_values = true)]
    pub width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 240, allow_hyphen_values = true)]
    pub height: u32,
    /// Print the self-consistent pick per scene (made without the truth).
    #[arg(long)]
    pub auto: bool,
    /// Tolerance of the auto pick and the knee (fraction: 0.02 = 2%).
    #[arg(long, value_name = "T", default_value_t = 0.02, allow_hyphen_values = true)]
    pub tolerance: f64,
    /// Run only every n-th configuration from i (e.g. 0/4); combine with `sunsky study merge`.
    #[arg(long, value_name = "i/n")]
    pub shard: Option<String>,
    /// The bounces axis: path-traced reference folders (`./ci/path-traced-references DIR`),
    /// one per scene; each scene's photo is fitted with every K of --bounces at every (N, R).
    #[arg(long, value_name = "DIR")]
    pub path_traced: Option<PathBuf>,
    /// With --path-traced: the bounce counts K to compare (0..=3).
    #[arg(long, value_name = "K,...", value_delimiter = ',', default_values_t = [0u32, 1, 2, 3], requires = "path_traced", allow_hyphen_values = true)]
    pub bounces: Vec<u32>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    #[command(flatten)]
    pub device: DeviceArgs,
}

#[derive(Subcommand, Debug)]
pub enum StudyCommand {
    /// Combine shard folders (each with study.json) into one study.
    Merge {
        /// Shard folders.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Output folder for the combined study.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
    },
}

pub(super) fn study(a: StudyArgs) -> Result<()> {
    use sunsky_jobs::study::{load_scenes, merge, parse_shard, report, run, validate, write_data, StudySettings};
    if let Some(StudyCommand::Merge { dirs, out }) = &a.merge {
        let r = merge(dirs)?;
        let mut files = write_data(&r, out)?;
        files.extend(report::write(&r, out)?);
        println!("merged     {} shards, {} configurations into {}", dirs.len(), r.configs.len(), out.display());
        return Ok(());
    }
    let Some(out) = a.out.clone() else { bail!("study: --out DIR is required") };
    let s = StudySettings {
        width: a.width,
        height: a.height,
        lights: a.lights.clone(),
        shadow_res: a.shadow_res.clone(),
        repeats: a.repeats,
        ref_lights: a.ref_lights,
        ref_shadow_res: a.ref_shadow_res,
        c_ref_lights: a.c_ref_lights,
        tolerance: a.tolerance,
        shard: a.shard.as_deref().map(parse_shard).transpose()?,
    };
    validate(&s)?;
    let scenes: Vec<PathBuf> = if a.scenes.is_empty() {
        let dir = default_scene().parent().map(Path::to_path_buf).unwrap_or_default();
        ["wall_holes", "statue", "wall_roof", "bricks"].iter().map(|n| dir.join(format!("{n}.toml"))).collect()
    } else {
        a.scenes.clone()
    };
    for p in &scenes {
        if !p.exists() {
            bail!("{}: no such scene file", p.display());
        }
    }
    // Every scene before the output folder and the device: a bad one fails at once.
    let scenes = load_scenes(&scenes)?;
    if let Some(refs) = &a.path_traced {
        if s.shard.is_some() {
            bail!("--path-traced: the bounces axis does not shard (run it without --shard)");
        }
        sunsky_jobs::study::bounces::check(refs, &a.bounces, &scenes)?;
    }
    sunsky_jobs::eval::charts::ensure_font()?;
    sunsky_io::output::check_outputs("--out", &out, &[], &[])?;
    let core = start_device(&a.device)?;
    let bar = progress_bar(a.quiet, 1, "{spinner} [{elapsed_precise}] [{bar:30}] {pos}/{len} eta {eta} {msg}");
    let r = run(&core, &scenes, &s, &mut |done, total, what| {
        bar.set_length(total.max(1));
        bar.set_position(done);
        bar.set_message(what.to_string());
    })?;
    bar.finish_and_clear();
    write_data(&r, &out)?;
    if s.shard.is_none() {
        report::write(&r, &out)?;
    }
    let bounce_study = match &a.path_traced {
        Some(refs) => {
            let picks: Vec<(String, u32, u32)> = r
                .summaries
                .iter()
                .filter_map(|sm| sm.auto.map(|p| (sm.scene.clone(), p.lights, p.shadow_res)))
                .collect();
            let b = sunsky_jobs::study::bounces::run(
                &core,
                &scenes,
                &s,
                refs,
                &a.bounces,
                &picks,
                &mut |done, total, what| {
                    bar.set_length(total.max(1));
                    bar.set_position(done);
                    bar.set_message(what.to_string());
                },
            )?;
            bar.finish_and_clear();
            let (_, section) = sunsky_jobs::study::bounces::write(&b, &out, s.tolerance)?;
            let report = out.join("report.md");
            let mut text = std::fs::read_to_string(&report).with_context(|| report.display().to_string())?;
            text.push_str(&section);
            sunsky_io::output::write_file_named(&report, text)?;
            Some(b)
        }
        None => None,
    };
    println!("study      {} configurations on {} in {:.0} s", r.configs.len(), r.device, r.seconds);
    let p = |k: &Option<sunsky_jobs::study::Pick>| {
        k.map_or("none within tolerance".to_string(), |k| {
            format!("N = {}, R = {}: {:.1} ms, error {:.2}%", k.lights, k.shadow_res, k.cold_ms, 100.0 * k.err)
        })
    };
    for sm in &r.summaries {
        if a.auto {
            println!("{:<12} auto pick  {}", sm.scene, p(&sm.auto));
        }
        println!("{:<12} knee       {}", sm.scene, p(&sm.knee));
    }
    for sm in bounce_study.iter().flat_map(|b| &b.summaries) {
        let q = |x: Option<(u32, u32, u32, f64, f64)>| {
            x.map_or("none within tolerance".to_string(), |(n, r, k, ms, e)| {
                format!("N = {n}, R = {r}, K = {k}: {ms:.0} ms, error {:.2}%", 100.0 * e)
            })
        };
        let auto = sm.auto.as_ref().map(|a| (a.lights, a.shadow_res, a.bounces, a.cost_ms, a.err));
        let knee = sm.knee.as_ref().map(|k| (k.lights, k.shadow_res, k.bounces, k.cost_ms, k.err));
        println!("{:<12} bounces    auto {}; knee {}", sm.scene, q(auto), q(knee));
    }
    println!("wrote      {}", out.display());
    validation_clean(&core)
}
