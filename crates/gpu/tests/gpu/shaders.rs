//! Every SPIR-V module that build.rs compiled parses and validates with naga, and with the
//! Khronos validator (spirv-val) as well.
//!
//! One known naga limitation: its IR has no `Layer` built-in, so `shadow_layered.vert` and
//! `bounce_surfel.vert` (gl_Layer from the vertex shader) parse but fails naga's validator on exactly that output.
//! The test checks that this is the only failure, and spirv-val (plus the Vulkan validation layer
//! at pipeline creation, in every render test) validates those modules fully.

use std::io::Write;

const NAGA_HAS_NO_LAYER_BUILTIN: &[&str] = &["shadow_layered.vert", "bounce_surfel.vert"];

#[test]
fn every_shader_module_parses_and_validates_with_naga() {
    assert!(sunsky_gpu::shaders::ALL.len() >= 8);
    // Every GLSL stage file in shaders/ is embedded (no file forgotten in shaders.rs).
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shaders");
    let mut files: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".vert") || n.ends_with(".frag") || n.ends_with(".comp"))
        .collect();
    files.sort();
    let mut embedded: Vec<String> = sunsky_gpu::shaders::ALL.iter().map(|(n, _)| n.to_string()).collect();
    embedded.sort();
    assert_eq!(files, embedded, "shaders/ and sunsky_gpu::shaders::ALL disagree");

    for (name, spv) in sunsky_gpu::shaders::ALL {
        // naga's front end lists the capabilities it knows; ShaderLayer is not among them.
        let opts = naga::front::spv::Options { strict_capabilities: false, ..Default::default() };
        let module = naga::front::spv::parse_u8_slice(spv, &opts)
            .unwrap_or_else(|e| panic!("{name}: naga cannot parse the SPIR-V: {e:?}"));
        assert_eq!(module.entry_points.len(), 1, "{name}: one entry point");
        let mut v = naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::all());
        match v.validate(&module) {
            Ok(_) => assert!(
                !NAGA_HAS_NO_LAYER_BUILTIN.contains(name),
                "{name} now validates: drop it from the exception list"
            ),
            Err(e) => {
                let text = format!("{e:?}");
                assert!(
                    NAGA_HAS_NO_LAYER_BUILTIN.contains(name) && text.contains("MemberMissingBinding"),
                    "{name}: naga validation failed: {text}"
                );
            }
        }
    }
}

#[test]
fn every_shader_module_passes_spirv_val() {
    let Ok(out) = std::process::Command::new("spirv-val").arg("--version").output() else {
        // ci/test installs spirv-tools; fail loudly there rather than skip silently.
        assert!(
            std::env::var("CI").unwrap_or_default().is_empty(),
            "spirv-val missing on CI (apt install spirv-tools)"
        );
        eprintln!("spirv-val not installed: skipped");
        return;
    };
    assert!(out.status.success());
    let dir = tempfile::tempdir().unwrap();
    for (name, spv) in sunsky_gpu::shaders::ALL {
        let p = dir.path().join(format!("{name}.spv"));
        std::fs::File::create(&p).unwrap().write_all(spv).unwrap();
        let r = std::process::Command::new("spirv-val").args(["--target-env", "vulkan1.2"]).arg(&p).output().unwrap();
        assert!(r.status.success(), "{name}: spirv-val: {}", String::from_utf8_lossy(&r.stderr));
    }
}
