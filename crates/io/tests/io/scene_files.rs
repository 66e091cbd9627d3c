//! Scene files: the shipped thesis scenes load (each with a textured surface), their assets are
//! exactly what the procedural generator makes, and bad files get errors naming file, line, field.

use sunsky_io::scene::{load_scene, parse_scene_str};
use sunsky_testkit::hostile::*;
use sunsky_testkit::*;

#[test]
fn shipped_scenes_load_with_textures() {
    for name in ["wall_holes", "statue", "wall_roof", "bricks"] {
        let s = shipped(name);
        assert_eq!(s.name, name);
        assert!(s.meshes.len() >= 2, "{name}: ground + object");
        assert!(s.materials.iter().any(|m| m.texture.is_some()), "{name}: needs a textured surface");
        assert!(s.sun_direction.y > 0.0);
        assert_eq!((s.light.la, s.light.ld), ([0.3, 0.35, 0.4], [1.0, 0.85, 0.8]));
        for m in &s.meshes {
            assert!(
                m.vertices.iter().all(|v| (glam::Vec3::from(v.normal).length() - 1.0).abs() < 1e-3),
                "{name}/{}: unit normals",
                m.name
            );
        }
    }
    assert!(shipped("statue").triangle_count() > 1000, "the statue is a real mesh");
}

#[test]
fn shipped_assets_are_what_the_generator_makes() {
    let dir = tempdir();
    let files = sunsky_io::scene::procedural::write_assets(dir.path()).unwrap();
    for f in files {
        let made = std::fs::read(dir.path().join(&f)).unwrap();
        let shipped = std::fs::read(repo().join("scenes/assets").join(&f))
            .unwrap_or_else(|_| panic!("scenes/assets/{f} missing"));
        assert!(made == shipped, "scenes/assets/{f} differs from `sunsky assets` output: regenerate it");
    }
}

fn err(toml: &str) -> String {
    parse_scene_str(toml, "bad.toml", &repo().join("scenes")).expect_err("should be rejected").to_string()
}

const HEAD: &str = "[camera]\nposition = [0.0, 1.0, 3.0]\nlook_at = [0.0, 0.0, 0.0]\n[sun]\nelevation_deg = 40\nirradiance = [1.0, 1.0, 1.0]\n";

#[test]
fn bad_scene_files_name_file_line_and_field() {
    let sky = "[sky]\nirradiance = [0.3, 0.3, 0.3]\n";
    let mesh = "[[mesh]]\nshape = \"plane\"\nsize = [2.0, 2.0]\n";

    let e = err(&format!("{HEAD}{sky}{mesh}colour = [0.5, 0.5\n"));
    assert!(e.starts_with("bad.toml:12"), "malformed TOML: {e}");

    let e = err(&format!("{HEAD}{sky}{mesh}colr = [0.5, 0.5, 0.5]\n"));
    assert!(e.starts_with("bad.toml:") && e.contains("colr"), "unknown field: {e}");

    let e = err(&format!("{HEAD}[sky]\nirradiance = [0.3, -1.0, 0.3]\n{mesh}"));
    assert!(e.starts_with("bad.toml:8") && e.contains("sky.irradiance"), "negative La names its own line: {e}");

    let e = err(&format!("{HEAD}[sky]\nirradiance = [nan, 0.3, 0.3]\n{mesh}"));
    assert!(e.contains("sky.irradiance") && e.contains("finite"), "NaN La: {e}");

    let e = err(&format!("{HEAD}[sky]\nirradiance = [0.3, 0.3, 0.3]\nlights = 0\n{mesh}"));
    assert!(e.starts_with("bad.toml:9") && e.contains("sky.lights"), "zero lights: {e}");

    let e = err(&format!("{HEAD}{sky}[[mesh]]\nobj = \"nope/missing.obj\"\n"));
    assert!(e.starts_with("bad.toml:10") && e.contains("mesh[0].obj") && e.contains("missing.obj"), "missing OBJ: {e}");

    let e = err(&format!("{HEAD}{sky}{mesh}texture = \"nope.png\"\n"));
    assert!(
        e.starts_with("bad.toml:12") && e.contains("mesh[0].texture") && e.contains("nope.png"),
        "missing texture: {e}"
    );

    let e = err(&format!("{HEAD}{sky}{mesh}[[mesh]]\nshape = \"cone\"\n"));
    assert!(e.starts_with("bad.toml:13") && e.contains("mesh[1].shape") && e.contains("cone"), "unknown shape: {e}");

    let e = err(&format!("{HEAD}{sky}{mesh}scale = 0.0\n"));
    assert!(e.starts_with("bad.toml:12") && e.contains("mesh[0].scale"), "zero scale: {e}");

    let e = err(&format!("{HEAD}{sky}[[mesh]]\nshape = \"sphere\"\nsize = [1.0]\nsegments = 4000000000\n"));
    assert!(e.starts_with("bad.toml:12") && e.contains("mesh[0].segments"), "absurd segments: {e}");

    let e = err(&format!("{HEAD}{sky}{mesh}[object]\nposition = [0.0, 0.5, 0.0]\nradius = -1.0\n"));
    assert!(e.starts_with("bad.toml:14") && e.contains("object.radius"), "negative radius: {e}");

    let rest = format!("{sky}{mesh}");
    let e = err(&(HEAD.replace("elevation_deg = 40", "elevation_deg = 40\ndirection = [0.0, 1.0, 0.0]") + &rest));
    assert!(e.contains("sun.direction"), "both sun forms: {e}");

    let e = err(&(HEAD.replace("elevation_deg = 40", "elevation_deg = 120") + &rest));
    assert!(e.starts_with("bad.toml:5") && e.contains("sun.elevation_deg"), "impossible elevation: {e}");

    let e = err(&format!("{HEAD}{sky}"));
    assert!(e.contains("mesh"), "no meshes: {e}");

    let e = err(&(HEAD.replace("look_at = [0.0, 0.0, 0.0]", "look_at = [0.0, 1.0, 3.0]") + &rest));

    let e2 = err(HEAD);
    assert!(e2.contains("sky"), "missing table names it: {e2}");
    assert!(e.contains("camera.look_at"), "degenerate camera: {e}");

    // The sky's shape: a model it knows, with a turbidity in the model's range.
    let e = err(&format!("{HEAD}[sky]\nirradiance = [0.3, 0.3, 0.3]\nmodel = \"perez\"\n{mesh}"));
    assert!(e.starts_with("bad.toml:") && e.contains("sky.model") && e.contains("perez"), "unknown sky: {e}");
    let e = err(&format!("{HEAD}[sky]\nirradiance = [0.3, 0.3, 0.3]\nmodel = \"hosek-wilkie\"\n{mesh}"));
    assert!(e.contains("sky.turbidity") && e.contains("needs"), "no turbidity: {e}");
    let e =
        err(&format!("{HEAD}[sky]\nirradiance = [0.3, 0.3, 0.3]\nmodel = \"hosek-wilkie\"\nturbidity = 12.0\n{mesh}"));
    assert!(e.contains("sky.turbidity") && e.contains("1..=10"), "turbidity out of range: {e}");
    let e = err(&format!("{HEAD}[sky]\nirradiance = [0.3, 0.3, 0.3]\nturbidity = 3.0\n{mesh}"));
    assert!(e.contains("sky.turbidity") && e.contains("hosek-wilkie"), "turbidity without the model: {e}");

    let e = load_scene(std::path::Path::new("/no/such/scene.toml")).err().unwrap().to_string();
    assert!(e.contains("/no/such/scene.toml"), "missing file: {e}");
}

#[test]
fn malformed_obj_is_an_error_naming_the_file() {
    let dir = tempdir();
    std::fs::write(dir.path().join("broken.obj"), "v 0 0 0\nv 1 0 0\nf 1 2 9\n").unwrap();
    let toml = format!("{HEAD}[sky]\nirradiance = [0.3, 0.3, 0.3]\n[[mesh]]\nobj = \"broken.obj\"\n");
    let e = parse_scene_str(&toml, "s.toml", dir.path()).expect_err("rejected").to_string();
    assert!(e.contains("broken.obj"), "{e}");
}

#[test]
fn zero_normals_are_repaired_and_huge_textures_refused() {
    let dir = tempdir();
    std::fs::write(dir.path().join("zn.obj"), "v 0 0 0\nv 1 0 0\nv 0 0 -1\nvn 0 0 0\nf 1//1 2//1 3//1\n").unwrap();
    let toml = format!("{HEAD}[sky]\nirradiance = [0.3, 0.3, 0.3]\n[[mesh]]\nobj = \"zn.obj\"\n");
    let s = parse_scene_str(&toml, "s.toml", dir.path()).expect("loads");
    for v in &s.meshes[0].vertices {
        assert!((glam::Vec3::from(v.normal).length() - 1.0).abs() < 1e-5, "normal repaired: {:?}", v.normal);
    }
    image::save_buffer(dir.path().join("big.png"), &vec![0u8; 9000 * 3], 9000, 1, image::ExtendedColorType::Rgb8)
        .unwrap();
    let toml = format!("{HEAD}[sky]\nirradiance = [0.3, 0.3, 0.3]\n[[mesh]]\nshape = \"plane\"\nsize = [1.0, 1.0]\ntexture = \"big.png\"\n");
    let e = parse_scene_str(&toml, "s.toml", dir.path()).expect_err("refused").to_string();
    assert!(e.contains("big.png") && e.contains("9000x1"), "{e}");
}

#[test]
fn shipped_scenes_have_an_object_spot() {
    for name in ["wall_holes", "statue", "wall_roof", "bricks"] {
        let o = shipped(name).object.unwrap_or_else(|| panic!("{name}: [object] missing"));
        assert!(o.radius > 0.0 && o.position.y >= o.radius * 0.99, "{name}: the sphere rests on or above the ground");
    }
}

#[test]
fn the_sky_model_comes_from_the_sky_table() {
    let mesh = "[[mesh]]\nshape = \"plane\"\nsize = [2.0, 2.0]\n";
    let base = std::path::Path::new(".");
    let s = parse_scene_str(&format!("{HEAD}[sky]\nirradiance = [0.3, 0.3, 0.3]\n{mesh}"), "a.toml", base).unwrap();
    assert_eq!(s.sky, sunsky_model::sky::SkyModel::Uniform, "uniform unless the file says");
    let s = parse_scene_str(
        &format!("{HEAD}[sky]\nirradiance = [0.3, 0.3, 0.3]\nmodel = \"hosek-wilkie\"\nturbidity = 3.0\n{mesh}"),
        "b.toml",
        base,
    )
    .unwrap();
    assert_eq!(s.sky, sunsky_model::sky::SkyModel::HosekWilkie { turbidity: 3.0 });
}

// Hostile scene files (issue 15; docs/hardening.md): names that would be paths, vectors that are
// not three numbers, OBJ/MTL values, type errors naming the field.

#[test]
fn a_scene_name_cannot_name_a_path() {
    let base = repo().join("scenes");
    for bad in ["\"../../../trav/PWNED\"", "\"/tmp/abs\"", "\"a/b\"", "\"..\"", "\"\"", "\"a\\\\b\"", "\"x\\ny\""] {
        let e = parse_scene(&scene_text(bad, "[1, 1, 1]"), &base).unwrap_err();
        assert!(e.contains("field `name`") && e.contains("hostile.toml:1"), "{bad}: {e}");
    }
    assert_eq!(parse_scene(&scene_text("\"wall-2_b\"", "[1, 1, 1]"), &base).unwrap().name, "wall-2_b");
    // Without a name, the file's stem, made plain.
    let s = sunsky_io::scene::parse_scene_str(
        &scene_text("\"x\"", "[1, 1, 1]").replacen("name = \"x\"\n", "", 1),
        "../evil dir/my scene.v2.toml",
        &base,
    )
    .unwrap();
    assert_eq!(s.name, "my_scene_v2");
}

#[test]
fn three_vectors_in_a_scene_file_are_exactly_three_numbers() {
    let base = repo().join("scenes");
    let t = scene_text("\"t\"", "[1, 1, 1]");
    for (from, to, field) in [
        ("position = [0, 2, 6]", "position = [0, 2, 6, \"junk\", 99]", "camera.position"),
        ("[0.3, 0.35, 0.4]", "[0.3, 0.35, 0.4, nan]", "sky.irradiance"),
        ("translate = [0, 0.5, 0]", "translate = [0, 0.5]", "mesh[1].translate"),
        // A value over several lines names its field too.
        ("[0.3, 0.35, 0.4]", "[\n  0.3,\n  \"x\",\n  0.4,\n]", "sky.irradiance"),
    ] {
        assert!(t.contains(from));
        let e = parse_scene(&t.replacen(from, to, 1), &base).unwrap_err();
        assert!(e.contains(&format!("field `{field}`")), "{to}: {e}");
    }
}

#[test]
fn obj_and_mtl_values_are_checked_with_file_and_line() {
    let dir = tempdir();
    let d = dir.path();
    obj_scene(d, OBJ, MTL).expect("the good OBJ loads");
    let cases = [
        (OBJ, "newmtl red\n# comment\nKd -1 5 nan\n", "m.mtl:3", "Kd"),
        (OBJ, "newmtl red\nKd 0.5 0.5 inf\n", "m.mtl:2", "Kd"),
        // Found by tests/fuzz.rs: tobj 4.0.5 panicked on a colour of fewer than three numbers.
        (OBJ, "newmtl red\nKd 1\n", "m.mtl:2", "three numbers"),
        (OBJ, "newmtl red\nKs 1 x 2\n", "m.mtl:2", "three numbers"),
        // tobj's "material parse error" had no line.
        (OBJ, "newmtl red\nKd 0.5 0.5 0.5\nNs\n", "m.mtl:3", "Ns needs a number"),
        (OBJ, "newmtl red\nKd 0.5 0.5 0.5\nillum x\n", "m.mtl:3", "illum"),
        (OBJ, "newmtl red\nKd 0.5 0.5 0.5\nmap_Kd\n", "m.mtl:3", "map_Kd needs an image path"),
        (OBJ, "newmtl red\nKd 0.5 0.5 0.5\nmap_Kd missing.png\n", "m.mtl:3", "missing.png"),
        (&OBJ.replace("f 1/1/1 2/2/1 3/3/1", "f 1/1/1 2/7/1 3/3/1"), MTL, "m.obj:10", "texture coordinate 7"),
        (&OBJ.replace("f 1/1/1 2/2/1 3/3/1", "f 1/1/1 2/2/1 9/3/1"), MTL, "m.obj:10", "vertex 9"),
        (&OBJ.replace("f 1/1/1 2/2/1 3/3/1", "f 1/1/1 2/2/-4 3/3/1"), MTL, "m.obj:10", "normal -4"),
        (&OBJ.replace("usemtl red", "usemtl blue"), MTL, "m.obj:9", "usemtl 'blue'"),
    ];
    for (obj, mtl, at, what) in cases {
        let e = obj_scene(d, obj, mtl).unwrap_err();
        assert!(e.contains(at) && e.contains(what), "expected {at} and {what}: {e}");
    }
}

#[test]
fn type_errors_in_a_scene_file_name_the_field() {
    let base = repo().join("scenes");
    let e = parse_scene(&scene_text("\"t\"", "\"bright\""), &base).unwrap_err();
    assert!(e.contains("hostile.toml:7") && e.contains("field `sun.irradiance`"), "{e}");
    let e = parse_scene(&scene_text("\"t\"", "[1, 1, 1]").replace("size = [1, 1, 1]", "size = \"big\""), &base)
        .unwrap_err();
    assert!(e.contains("field `mesh[1].size`"), "{e}");
    let e = parse_scene(&scene_text("\"t\"", "[1, 1, 1]").replace("[camera]\n", "[camera]\nfov_y_deg = true\n"), &base)
        .unwrap_err();
    assert!(e.contains("field `camera.fov_y_deg`"), "{e}");
}
