//! The twin-bake cache's build id (`sunsky_render::bake`): a BLAKE3 hash of every source file a
//! digital view's bits can depend on (the model, io, gpu and render crates and the shaders),
//! so that a build that changes any of them never reads another build's entries, whatever
//! the version number says.

use std::path::{Path, PathBuf};

fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else { return };
    for e in rd.flatten() {
        let p = e.path();
        if p.is_dir() {
            files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs" || x == "glsl" || x == "vert" || x == "frag" || x == "comp") {
            out.push(p);
        }
    }
}

fn main() {
    let here = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"));
    let crates = here.parent().expect("crates/render has a parent").to_path_buf();
    let roots = [
        crates.join("model/src"),
        crates.join("io/src"),
        crates.join("gpu/src"),
        crates.join("gpu/build.rs"),
        here.join("src"),
        crates.join("../shaders"),
    ];
    let mut all = vec![];
    for r in &roots {
        println!("cargo:rerun-if-changed={}", r.display());
        if r.is_file() {
            all.push(r.clone());
        } else {
            files(r, &mut all);
        }
    }
    // Sorted by path relative to the workspace: the same sources give the same id anywhere.
    let rel = |p: &PathBuf| p.strip_prefix(&crates).map(Path::to_path_buf).unwrap_or_else(|_| p.clone());
    all.sort_by_key(&rel);
    let mut h = blake3::Hasher::new();
    for p in &all {
        let bytes = std::fs::read(p).unwrap_or_default();
        let name = rel(p).to_string_lossy().into_owned();
        h.update(&(name.len() as u64).to_le_bytes());
        h.update(name.as_bytes());
        h.update(&(bytes.len() as u64).to_le_bytes());
        h.update(&bytes);
    }
    println!("cargo:rustc-env=SUNSKY_SOURCE_HASH={}", &h.finalize().to_hex()[..32]);
}
