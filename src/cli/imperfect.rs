//! `sunsky imperfect`: photo mode on tone-mapped path-traced photos of the claim scenes, without
//! and with calibration (`sunsky_jobs::imperfect`; `ci/imperfect-twins` renders the references
//! and runs it).

use super::common::*;

/// The claim scenes (`scenes/claims/`), and the one held aside.
const CLAIM_SCENES: [&str; 3] = ["plaza", "steps", "kiosk"];
const HELD_ASIDE: [&str; 1] = ["fence"];

#[derive(Args, Debug)]
pub struct ImperfectArgs {
    /// Path-traced references, one per scene (`DIR/<scene name>/reference.json`), as
    /// `ci/imperfect-twins` renders them.
    #[arg(long, value_name = "DIR")]
    pub references: PathBuf,
    /// Scene files. Default: scenes/claims/{plaza,steps,kiosk}.toml, and fence.toml held aside.
    pub scenes: Vec<PathBuf>,
    /// Scene names (of those given) to hold aside: reported apart, never tuned on.
    #[arg(long, value_name = "NAME,...", value_delimiter = ',')]
    pub held_aside: Vec<String>,
    /// Output folder: imperfect.md, imperfect.json.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Hemisphere lights of the digital view.
    #[arg(long, value_name = "N", default_value_t = 256, allow_hyphen_values = true)]
    pub lights: u32,
    /// Shadow-map resolution of the digital view.
    #[arg(long, value_name = "R", default_value_t = 1024, allow_hyphen_values = true)]
    pub shadow_res: u32,
    /// The digital view's sun visibility (as `estimate --sun-visibility`).
    #[arg(long, value_name = "rays|shadow-map", default_value = "rays")]
    pub sun_visibility: sunsky_render::renderer::SunVisibility,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    #[command(flatten)]
    pub device: DeviceArgs,
}

pub(super) fn imperfect(a: ImperfectArgs) -> Result<()> {
    use sunsky_jobs::imperfect::{run, table, write, ClaimScene, ImperfectSettings};
    check_lights("--lights", a.lights)?;
    let dir = default_scene().parent().map(Path::to_path_buf).unwrap_or_default().join("claims");
    let scenes: Vec<ClaimScene> = if a.scenes.is_empty() {
        let named = |n: &&str, held_aside| ClaimScene { path: dir.join(format!("{n}.toml")), held_aside };
        CLAIM_SCENES.iter().map(|n| named(n, false)).chain(HELD_ASIDE.iter().map(|n| named(n, true))).collect()
    } else {
        let stem = |p: &Path| p.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        a.scenes.iter().map(|p| ClaimScene { path: p.clone(), held_aside: a.held_aside.contains(&stem(p)) }).collect()
    };
    for c in &scenes {
        if !c.path.exists() {
            bail!("{}: no such scene file", c.path.display());
        }
    }
    let s = ImperfectSettings {
        scenes,
        references: a.references.clone(),
        lights: a.lights,
        shadow_res: a.shadow_res,
        sun_visibility: a.sun_visibility,
    };
    sunsky_io::output::check_outputs("--out", &a.out, &["imperfect.md", "imperfect.json"], &[])?;
    let core = start_device(&a.device)?;
    let machine = sunsky_jobs::eval::Machine::here(&core.describe());
    let machine = format!("{} ({} cores), {}", machine.cpu, machine.cores, machine.device);
    let bar = progress_bar(a.quiet, 1, "{spinner} [{elapsed_precise}] [{bar:30}] {pos}/{len} eta {eta} {msg}");
    let rows = run(&core, &s, &mut |done, total, what| {
        bar.set_length(total.max(1));
        bar.set_position(done);
        bar.set_message(what.to_string());
    })?;
    bar.finish_and_clear();
    let files = write(&rows, &s, &machine, &a.out)?;
    print!("{}", table(&rows, &machine));
    for f in files {
        eprintln!("wrote {}", f.display());
    }
    Ok(())
}
