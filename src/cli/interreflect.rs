//! `sunsky interreflect`: photo mode on path-traced photos of the scenes that bounce far more
//! light than the thesis's (`sunsky_jobs::interreflect`; `ci/interreflection-references`
//! renders the references).

use super::common::*;
use super::imperfect::{run_table, scene_list, TableArgs};

/// The interreflection scenes (`scenes/interreflection/`), and those held aside.
const SCENES: [&str; 6] = ["canyon", "canyon_open", "courtyard", "courtyard_open", "arcade", "arcade_open"];
const HELD_ASIDE: [&str; 2] = ["niche", "niche_open"];

#[derive(Args, Debug)]
pub struct InterreflectArgs {
    #[command(flatten)]
    pub table: TableArgs,
}

pub(super) fn interreflect(args: InterreflectArgs) -> Result<()> {
    let a = &args.table;
    use sunsky_jobs::interreflect::{convergence, run, table, write, InterreflectSettings};
    check_lights("--lights", a.lights)?;
    let scenes = scene_list("interreflection", (&SCENES, &HELD_ASIDE), &a.scenes, &a.held_aside)?;
    let s =
        InterreflectSettings { scenes, references: a.references.clone(), lights: a.lights, shadow_res: a.shadow_res };
    sunsky_io::output::check_outputs("--out", &a.out, &["interreflect.md", "interreflect.json"], &[])?;
    let (rows, machine) = run_table(a, |core, progress| run(core, &s, progress))?;
    let mut converged = vec![];
    for c in &s.scenes {
        let scene = sunsky_io::scene::load_scene(&c.path)?;
        if let Some((mean, abs)) = convergence(&s.references, &scene)? {
            converged.push((scene.name.clone(), mean, abs));
        }
    }
    let files = write(&rows, &s, &converged, &machine, &a.out)?;
    print!("{}", table(&rows, &machine));
    for f in files {
        eprintln!("wrote {}", f.display());
    }
    Ok(())
}
