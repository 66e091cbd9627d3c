//! `sunsky imperfect`: photo mode on tone-mapped path-traced photos of the claim scenes, without
//! and with calibration (`sunsky_jobs::imperfect`; `ci/imperfect-twins` renders the references
//! and runs it).

use super::common::*;

/// The claim scenes (`scenes/claims/`), and the one held aside.
const CLAIM_SCENES: [&str; 3] = ["plaza", "steps", "kiosk"];
const HELD_ASIDE: [&str; 1] = ["fence"];

/// What a table against path-traced references takes (`imperfect`, `interreflect`).
#[derive(Args, Debug)]
pub struct TableArgs {
    /// Path-traced references, one per scene (`DIR/<scene name>/reference.json`), as the
    /// command's `ci/` script renders them (`ci/imperfect-twins`, `ci/interreflection-references`).
    #[arg(long, value_name = "DIR")]
    pub references: PathBuf,
    /// Scene files. Default: the command's own (scenes/claims/{plaza,steps,kiosk}.toml with
    /// fence.toml held aside; scenes/interreflection/ with niche{,_open}.toml held aside).
    pub scenes: Vec<PathBuf>,
    /// Scene names (of those given) to hold aside: reported apart, never tuned on.
    #[arg(long, value_name = "NAME,...", value_delimiter = ',')]
    pub held_aside: Vec<String>,
    /// Output folder: the command's .md and .json.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Hemisphere lights of the digital view.
    #[arg(long, value_name = "N", default_value_t = 256, allow_hyphen_values = true)]
    pub lights: u32,
    /// Shadow-map resolution of the digital view.
    #[arg(long, value_name = "R", default_value_t = 1024, allow_hyphen_values = true)]
    pub shadow_res: u32,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    #[command(flatten)]
    pub device: DeviceArgs,
}

#[derive(Args, Debug)]
pub struct ImperfectArgs {
    #[command(flatten)]
    pub table: TableArgs,
    /// The digital view's sun visibility (as `estimate --sun-visibility`).
    #[arg(long, value_name = "rays|shadow-map", default_value = "rays")]
    pub sun_visibility: sunsky_render::renderer::SunVisibility,
}

pub(super) fn imperfect(args: ImperfectArgs) -> Result<()> {
    let a = &args.table;
    use sunsky_jobs::imperfect::{run, table, write, ImperfectSettings};
    check_lights("--lights", a.lights)?;
    let scenes = scene_list("claims", (&CLAIM_SCENES, &HELD_ASIDE), &a.scenes, &a.held_aside)?;
    let s = ImperfectSettings {
        scenes,
        references: a.references.clone(),
        lights: a.lights,
        shadow_res: a.shadow_res,
        sun_visibility: args.sun_visibility,
    };
    sunsky_io::output::check_outputs("--out", &a.out, &["imperfect.md", "imperfect.json"], &[])?;
    let (rows, machine) = run_table(a, |core, progress| run(core, &s, progress))?;
    let files = write(&rows, &s, &machine, &a.out)?;
    print!("{}", table(&rows, &machine));
    for f in files {
        eprintln!("wrote {}", f.display());
    }
    Ok(())
}

/// The scenes of a table: `given` (each held aside where its file stem is in `held_aside`), or
/// by default `scenes/<folder>/` with `tuned` and `held` (held aside); each checked to exist.
pub(super) fn scene_list(
    folder: &str,
    (tuned, held): (&[&str], &[&str]),
    given: &[PathBuf],
    held_aside: &[String],
) -> Result<Vec<sunsky_jobs::imperfect::ClaimScene>> {
    use sunsky_jobs::imperfect::ClaimScene;
    let dir = default_scene().parent().map(Path::to_path_buf).unwrap_or_default().join(folder);
    let scenes: Vec<ClaimScene> = if given.is_empty() {
        let named = |n: &&str, held_aside| ClaimScene { path: dir.join(format!("{n}.toml")), held_aside };
        tuned.iter().map(|n| named(n, false)).chain(held.iter().map(|n| named(n, true))).collect()
    } else {
        let stem = |p: &Path| p.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        given.iter().map(|p| ClaimScene { path: p.clone(), held_aside: held_aside.contains(&stem(p)) }).collect()
    };
    for c in &scenes {
        if !c.path.exists() {
            bail!("{}: no such scene file", c.path.display());
        }
    }
    Ok(scenes)
}

/// Starts the device of `a` and runs `job` on it with a progress bar (`a.quiet`: none);
/// returns what it returned and the machine in words.
pub(super) fn run_table<R>(
    a: &TableArgs,
    job: impl FnOnce(&std::sync::Arc<sunsky_gpu::vk::VulkanCore>, &mut dyn FnMut(u64, u64, &str)) -> Result<R>,
) -> Result<(R, String)> {
    let core = start_device(&a.device)?;
    let machine = sunsky_jobs::eval::Machine::here(&core.describe());
    let machine = format!("{} ({} cores), {}", machine.cpu, machine.cores, machine.device);
    let bar = progress_bar(a.quiet, 1, "{spinner} [{elapsed_precise}] [{bar:30}] {pos}/{len} eta {eta} {msg}");
    let out = job(&core, &mut |done, total, what| {
        bar.set_length(total.max(1));
        bar.set_position(done);
        bar.set_message(what.to_string());
    })?;
    bar.finish_and_clear();
    Ok((out, machine))
}
