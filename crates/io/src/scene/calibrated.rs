//! The calibrated twin as a scene file (`estimate --write-twin` writes `scene.toml` beside
//! the `sunsky-twin/1` files): the twin's own scene file with each `[[mesh]]`'s colour gains
//! (`gain`, docs/scene-format.md) and its paths made absolute, so that every command, the study
//! and the C ABI (`sunsky_scene_load`) load the twin as calibrated. Loaded, its colours are
//! those `photo::calibrated_scene` gives, to the bit.

use super::Scene;
use std::path::{Path, PathBuf};

/// The file name in the calibrated twin's folder.
pub const SCENE_FILE: &str = "scene.toml";

/// Writes `scene` (as loaded from its scene file) with `gain(material)` on each material into
/// `dir/scene.toml`; returns the file. A mesh that already has gains gets their product.
pub fn write_calibrated_scene(scene: &Scene, gain: &dyn Fn(usize) -> [f32; 3], dir: &Path) -> Result<PathBuf, String> {
    let source = scene.source.as_ref().ok_or("the scene was not loaded from a scene file")?;
    let text = std::fs::read_to_string(source).map_err(|e| format!("{}: {e}", source.display()))?;
    let mut table: toml::Table = toml::from_str(&text).map_err(|e| format!("{}: {e}", source.display()))?;
    // A bare file name's parent is "": the current folder.
    let parent = source.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let base = parent.canonicalize().map_err(|e| format!("{}: {e}", parent.display()))?;
    let Some(toml::Value::Array(entries)) = table.get_mut("mesh") else {
        return Err(format!("{}: no [[mesh]]", source.display()));
    };
    // The loader pushes each entry's parts in order: `name`, then `name#1`, `name#2`...
    let mut next = 0usize;
    for (i, entry) in entries.iter_mut().enumerate() {
        let toml::Value::Table(e) = entry else { return Err(format!("mesh[{i}] is not a table")) };
        let text_of = |e: &toml::Table, k: &str| e.get(k).and_then(|v| v.as_str()).map(str::to_string);
        let name = text_of(e, "name").or_else(|| text_of(e, "obj")).or_else(|| text_of(e, "shape")).unwrap_or_default();
        let parts = scene.meshes[next..]
            .iter()
            .enumerate()
            .take_while(|(j, m)| if *j == 0 { m.name == name } else { m.name == format!("{name}#{j}") })
            .count();
        if parts == 0 {
            return Err(format!("mesh[{i}] ({name}) is not the loaded scene's next mesh"));
        }
        let old: Vec<[f32; 3]> = match e.get("gain") {
            None => vec![[1.0; 3]; parts],
            Some(v) => gains_of(v, parts).ok_or_else(|| format!("mesh[{i}].gain: unreadable"))?,
        };
        let new: Vec<[f32; 3]> = (0..parts)
            .map(|j| {
                let g = gain(scene.meshes[next + j].material);
                std::array::from_fn(|k| old[j][k] * g[k])
            })
            .collect();
        if let Some(g) = new.iter().flatten().find(|g| !(g.is_finite() && **g > 0.0 && **g <= super::file::MAX_GAIN)) {
            return Err(format!("mesh[{i}] ({name}): its gain {g} would pass what a scene file takes"));
        }
        // Its name stays what it was, not the absolute path below.
        e.entry("name").or_insert_with(|| toml::Value::String(name.clone()));
        let value = |g: &[f32; 3]| toml::Value::Array(g.iter().map(|&x| toml::Value::Float(x as f64)).collect());
        let written = if new.iter().all(|g| g == &new[0]) {
            value(&new[0])
        } else {
            toml::Value::Array(new.iter().map(value).collect())
        };
        e.insert("gain".into(), written);
        for key in ["obj", "texture"] {
            if let Some(p) = text_of(e, key) {
                e.insert(key.into(), toml::Value::String(base.join(p).display().to_string()));
            }
        }
        next += parts;
    }
    if next != scene.meshes.len() {
        return Err(format!(
            "{}: its meshes are not the loaded scene's ({next} of {})",
            source.display(),
            scene.meshes.len()
        ));
    }
    let body = toml::to_string(&table).map_err(|e| e.to_string())?;
    let out = dir.join(SCENE_FILE);
    let header = format!(
        "# The calibrated twin of {}, written by `sunsky estimate --write-twin`: each [[mesh]]'s\n# `gain` is its materials' colour gains as the photo recovered them.\n\n",
        source.display().to_string().replace(['\n', '\r'], " ")
    );
    crate::output::write_file(&out, header + &body).map_err(|e| format!("{}: {e}", out.display()))?;
    Ok(out)
}

/// A `gain` value read back: one triple for every part, or one per part.
fn gains_of(v: &toml::Value, parts: usize) -> Option<Vec<[f32; 3]>> {
    let triple = |v: &toml::Value| -> Option<[f32; 3]> {
        let a = v.as_array()?;
        (a.len() == 3).then_some(())?;
        let x = |k: usize| a[k].as_float().or_else(|| a[k].as_integer().map(|i| i as f64)).map(|f| f as f32);
        Some([x(0)?, x(1)?, x(2)?])
    };
    match triple(v) {
        Some(g) => Some(vec![g; parts]),
        None => v.as_array()?.iter().map(triple).collect::<Option<Vec<_>>>().filter(|g| g.len() == parts),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_calibrated_scene_loads_with_its_colours_times_the_gains() {
        let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let source = repo.join("scenes/claims/plaza.toml");
        let scene = super::super::load_scene(&source).unwrap();
        let gains = |m: usize| [1.0 + 0.01 * m as f32, 0.93, 1.07];
        let dir = tempfile::tempdir().unwrap();
        let file = write_calibrated_scene(&scene, &gains, dir.path()).unwrap();
        let back = super::super::load_scene(&file).unwrap();
        assert_eq!(back.meshes.len(), scene.meshes.len());
        for (m, (a, b)) in scene.materials.iter().zip(&back.materials).enumerate() {
            let want: [f32; 3] = std::array::from_fn(|k| (a.colour[k] * gains(m)[k]).clamp(0.0, 1.0));
            assert_eq!(b.colour, want, "material {m} ({})", a.name);
            assert_eq!(a.texture.is_some(), b.texture.is_some(), "the texture found from the new folder");
        }
        // Calibrated again: the gains multiply.
        let other = tempfile::tempdir().unwrap();
        let again = write_calibrated_scene(&back, &gains, other.path()).unwrap();
        let twice = super::super::load_scene(&again).unwrap();
        let m = 2;
        let want: [f32; 3] =
            std::array::from_fn(|k| (scene.materials[m].colour[k] * (gains(m)[k] * gains(m)[k])).clamp(0.0, 1.0));
        assert_eq!(twice.materials[m].colour, want);
    }

    #[test]
    fn bad_gains_are_named() {
        let base = Path::new(".");
        let scene = |gain: &str| {
            let text = format!(
                "[camera]\nposition = [0, 1, 3]\nlook_at = [0, 0, 0]\n[sun]\nelevation_deg = 40\nazimuth_deg = 0\nirradiance = [1, 1, 1]\n[sky]\nirradiance = [0.3, 0.3, 0.3]\n[[mesh]]\nshape = \"plane\"\nsize = [2, 2]\ngain = {gain}\n"
            );
            super::super::parse_scene_str(&text, "t.toml", base).map(|_| ()).map_err(|e| e.to_string())
        };
        assert!(scene("[1.1, 0.9, 1.0]").is_ok());
        assert!(scene("[[1.1, 0.9, 1.0]]").is_ok());
        for (bad, needle) in [
            ("[0.0, 1, 1]", "> 0"),
            ("[1, 1, 17]", "<= 16"),
            ("[[1, 1, 1], [1, 1, 1]]", "2 gains for the mesh's 1 parts"),
            ("[[1, 1, 1, 9]]", "three numbers"),
            ("[1, 1]", "gain"),
        ] {
            let e = scene(bad).unwrap_err();
            assert!(e.contains("mesh[0].gain") || e.contains("gain"), "{bad}: {e}");
            assert!(e.contains(needle), "{bad}: {e}");
        }
    }
}
