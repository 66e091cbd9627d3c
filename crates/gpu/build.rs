//! Compiles every GLSL file in the workspace's `shaders/` to SPIR-V with shaderc at build time.
//! The SPIR-V lands in `$OUT_DIR/shaders/<file>.spv` and is embedded with `include_bytes!`.
//!
//! Linking: Debian's `libshaderc_combined.a` lacks glslang; the build-dependency
//! `ci/shaderc-link` links glslang's pieces into this build script (a build script cannot add
//! link flags to itself).
use std::path::{Path, PathBuf};
use sunsky_shaderc_link as _;

/// The shaders' folder: the workspace root's `shaders/` (one file per stage and pass).
fn shader_dir() -> PathBuf {
    PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap()).join("../../shaders")
}

fn main() {
    let out = PathBuf::from(std::env::var("OUT_DIR").unwrap()).join("shaders");
    std::fs::create_dir_all(&out).unwrap();
    let dir = shader_dir();
    println!("cargo:rerun-if-changed={}", dir.display());
    let compiler = shaderc::Compiler::new().expect("shaderc compiler");
    let mut entries: Vec<_> = std::fs::read_dir(&dir)
        .expect("shaders/ directory")
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "vert" || e == "frag" || e == "comp"))
        .collect();
    entries.sort();
    for path in entries {
        compile(&compiler, &path, &out);
    }
}

fn compile(compiler: &shaderc::Compiler, path: &Path, out: &Path) {
    println!("cargo:rerun-if-changed={}", path.display());
    let src = std::fs::read_to_string(path).unwrap();
    let kind = match path.extension().unwrap().to_str().unwrap() {
        "vert" => shaderc::ShaderKind::Vertex,
        "frag" => shaderc::ShaderKind::Fragment,
        _ => shaderc::ShaderKind::Compute,
    };
    let mut opts = shaderc::CompileOptions::new().unwrap();
    opts.set_target_env(shaderc::TargetEnv::Vulkan, shaderc::EnvVersion::Vulkan1_2 as u32);
    opts.set_optimization_level(shaderc::OptimizationLevel::Performance);
    // `#include "common_*.glsl"` resolves next to the including file in shaders/.
    opts.set_include_callback(|name, _ty, _from, _depth| {
        let p = shader_dir().join(name);
        std::fs::read_to_string(&p)
            .map(|content| shaderc::ResolvedInclude { resolved_name: p.display().to_string(), content })
            .map_err(|e| format!("{}: {e}", p.display()))
    });
    let name = path.file_name().unwrap().to_str().unwrap();
    let art = compiler
        .compile_into_spirv(&src, kind, name, "main", Some(&opts))
        .unwrap_or_else(|e| panic!("shader {}: {e}", path.display()));
    std::fs::write(out.join(format!("{name}.spv")), art.as_binary_u8()).unwrap();
}
