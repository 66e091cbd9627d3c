//! Property tests (proptest) of the readers a hostile file reaches: the scene parser (and its
//! `[sun]` / `[sky]` sections alone), the OBJ/MTL path, the capture reader and the photo reader
//! (PNG, JPEG, EXR bytes). Each input is a valid seed mutated by token edits
//! (hostile values: NaN, inf, huge, negative, paths, brackets) and byte edits; every outcome
//! must be `Ok` with the reader's guarantees, or an `Err`: never a panic, a hang or a value the
//! reader promises not to give.
//!
//! `./ci/test` runs 256 cases per target (`PROPTEST_CASES`, default here); a longer run:
//! `PROPTEST_CASES=20000 cargo test --release --test fuzz` (docs/hardening.md). What a run
//! finds goes beside the module it breaks as a named case (docs/hardening.md).

use proptest::prelude::*;
use sunsky_io::capture::Capture;
use sunsky_testkit::*;

const HOSTILE: &[&str] = &[
    "nan",
    "inf",
    "-inf",
    "-1",
    "0",
    "1e39",
    "3e38",
    "-0",
    "1e-45",
    "18446744073709551616",
    "\"\"",
    "\"../x\"",
    "\"/etc/passwd\"",
    "[]",
    "[1]",
    "[1, 2, 3, 4]",
    "{}",
    "true",
    "=",
    "[",
    "]",
    "\n",
    "[[mesh]]",
    "#",
    "/",
    "-",
    "//",
    "999999999",
    "null",
    "\"\\u0000\"",
];

fn cases() -> u32 {
    std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(256)
}

/// Token edits `(position, kind, hostile)`: replace, insert before, delete; then byte edits.
fn mutate(seed: &str, edits: &[(usize, u8, usize)], bytes: &[(usize, u8)]) -> Vec<u8> {
    // Tokens: runs of word characters, or single other characters (whitespace kept).
    let mut tokens: Vec<String> = vec![];
    for ch in seed.chars() {
        let word = ch.is_ascii_alphanumeric() || "._+-".contains(ch);
        match tokens.last_mut() {
            Some(t) if word && t.chars().all(|c| c.is_ascii_alphanumeric() || "._+-".contains(c)) => t.push(ch),
            _ => tokens.push(ch.to_string()),
        }
    }
    for &(pos, kind, h) in edits {
        if tokens.is_empty() {
            break;
        }
        let i = pos % tokens.len();
        let v = HOSTILE[h % HOSTILE.len()].to_string();
        match kind % 3 {
            0 => tokens[i] = v,
            1 => tokens.insert(i, v),
            _ => {
                tokens.remove(i);
            }
        }
    }
    let mut out = tokens.concat().into_bytes();
    for &(pos, b) in bytes {
        if !out.is_empty() {
            let i = pos % out.len();
            out[i] = b;
        }
    }
    out
}

/// Token edits `(position, kind, hostile)` and byte edits `(position, byte)`.
type Edits = (Vec<(usize, u8, usize)>, Vec<(usize, u8)>);

fn edits() -> impl Strategy<Value = Edits> {
    (
        prop::collection::vec((any::<usize>(), any::<u8>(), any::<usize>()), 1..6),
        prop::collection::vec(any::<(usize, u8)>(), 0..3),
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), failure_persistence: None, ..ProptestConfig::default() })]

    /// The scene parser: a scene it accepts keeps the format's promises.
    #[test]
    fn scene_parser_never_panics_and_keeps_its_promises(seed in 0usize..4, (e, b) in edits()) {
        let names = ["wall_holes", "statue", "wall_roof", "bricks"];
        let text = std::fs::read_to_string(repo().join("scenes").join(format!("{}.toml", names[seed]))).unwrap();
        let mutated = String::from_utf8_lossy(&mutate(&text, &e, &b)).into_owned();
        if let Ok(s) = sunsky_io::scene::parse_scene_str(&mutated, "fuzz.toml", &repo().join("scenes")) {
            prop_assert!(sunsky_io::scene::file::is_scene_name(&s.name), "name {:?}", s.name);
            for v in s.light.la.iter().chain(&s.light.ld) {
                prop_assert!(v.is_finite() && (0.0..=sunsky_io::settings::MAX_IRRADIANCE).contains(v));
            }
            prop_assert!(s.sun_direction.is_finite() && (s.sun_direction.length() - 1.0).abs() < 1e-4);
            prop_assert!(!s.meshes.is_empty() && (1..=sunsky_model::hemisphere::MAX_LIGHTS).contains(&s.lights));
            for m in &s.meshes {
                prop_assert!(m.vertices.iter().all(|v| v.position.iter().all(|x| x.is_finite())));
                prop_assert!(m.indices.iter().all(|&i| (i as usize) < m.vertices.len()));
            }
            for m in &s.materials {
                prop_assert!(m.colour.iter().all(|c| c.is_finite() && (0.0..=1.0).contains(c)), "{:?}", m.colour);
            }
        }
        no_caught_panics()?;
    }

    /// The OBJ/MTL path: accepted meshes have finite positions, indices in range, and
    /// reflectances in [0, 1].
    #[test]
    fn obj_and_mtl_never_panic_and_keep_their_promises(which in 0u8..3, (e, b) in edits()) {
        const OBJ: &str = "mtllib m.mtl\no tri\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nvn 0 0 1\n\
                           usemtl red\nf 1/1/1 2/2/1 3/3/1\nf 2/2/1 4/1/1 3/3/1\nusemtl tex\nf -1/-1/-1 -2/-2/-1 -3/-3/-1\n";
        const MTL: &str = "newmtl red\nKd 0.8 0.2 0.2\nnewmtl tex\nKd 1 1 1\nmap_Kd t.png\n";
        let dir = tempdir();
        let d = dir.path();
        image::save_buffer(d.join("t.png"), &[128u8; 2 * 2 * 3], 2, 2, image::ExtendedColorType::Rgb8).unwrap();
        let (obj, mtl) = match which {
            0 => (mutate(OBJ, &e, &b), MTL.as_bytes().to_vec()),
            1 => (OBJ.as_bytes().to_vec(), mutate(MTL, &e, &b)),
            _ => (mutate(OBJ, &e, &[]), mutate(MTL, &e, &b)),
        };
        std::fs::write(d.join("m.obj"), obj).unwrap();
        std::fs::write(d.join("m.mtl"), mtl).unwrap();
        if let Ok(parts) = sunsky_io::scene::file::load_obj(&d.join("m.obj")) {
            for (m, mat) in &parts {
                prop_assert!(m.vertices.iter().all(|v| v.position.iter().chain(&v.normal).all(|x| x.is_finite())));
                prop_assert!(m.indices.iter().all(|&i| (i as usize) < m.vertices.len()));
                prop_assert!(mat.colour.iter().all(|c| c.is_finite() && (0.0..=1.0).contains(c)), "{:?}", mat.colour);
            }
        }
        no_caught_panics()?;
    }

    /// The capture reader: a mutated capture.json, or mutated texture bytes (without the file
    /// list, so the decoder is reached), read as a capture or refused.
    #[test]
    fn capture_reader_never_panics(target in 0usize..4, drop_list in any::<bool>(), (e, b) in edits(), cut in any::<usize>()) {
        let dir = tempdir();
        let d = dir.path();
        seed_capture().write_folder(d).unwrap();
        let jp = d.join("capture.json");
        if drop_list {
            let mut m: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&jp).unwrap()).unwrap();
            m.as_object_mut().unwrap().remove("files");
            std::fs::write(&jp, m.to_string()).unwrap();
        }
        let file = ["capture.json", "radiance.exr", "shadow.exr", "normal.exr"][target];
        let p = d.join(file);
        let original = std::fs::read(&p).unwrap();
        let mutated = if target == 0 {
            mutate(&String::from_utf8_lossy(&original), &e, &b)
        } else {
            // Byte edits anywhere, and sometimes a truncation.
            let mut v = original.clone();
            for &(pos, byte) in &b {
                let i = pos % v.len();
                v[i] = byte;
            }
            for &(pos, _, _) in &e {
                let i = pos % v.len();
                v[i] = v[i].wrapping_add(1);
            }
            if cut % 3 == 0 {
                v.truncate(cut % v.len().max(1));
            }
            v
        };
        std::fs::write(&p, mutated).unwrap();
        if let Ok(c) = Capture::read_folder(d) {
            let n = (c.width * c.height) as usize;
            prop_assert!(c.radiance.len() == n && c.normal.len() == n && c.sun_shadow.len() == n && c.sky_visibility.len() == n);
        }
        let opts = sunsky_io::estimate_io::InputOptions { sun_dir: None, radiance: None, exposure: 1.0, linear: false, srgb: false };
        if let Ok(l) = sunsky_io::estimate_io::load(d, &opts) {
            let _ = sunsky_model::estimator::estimate(&l.capture.estimate_input(), &Default::default());
        }
        no_caught_panics()?;
    }
}

/// The `[sun]` and `[sky]` sections (a direction, angles, or a time and a place; a uniform or a
/// Hosek-Wilkie sky), mutated alone under a fixed camera and mesh: a scene accepted has a unit
/// sun, a place SPA accepts, a turbidity in 1..=10 and a light in range.
const SUN_SKY_SEEDS: [&str; 3] = [
    "[sun]\nirradiance = [1.0, 0.85, 0.8]\ntime = \"2026-06-21T15:00:00+02:00\"\nlatitude = 48.21\nlongitude = 16.37\n\
     height_m = 190\nnorth_deg = 180\ndelta_t_s = 69\npressure_mbar = 990\ntemperature_c = 25\n\
     [sky]\nirradiance = [0.3, 0.35, 0.4]\nlights = 64\nmodel = \"hosek-wilkie\"\nturbidity = 3\n",
    "[sun]\nirradiance = [1, 1, 1]\nelevation_deg = 35\nazimuth_deg = 200\n[sky]\nirradiance = [0.3, 0.3, 0.3]\nmodel = \"uniform\"\n",
    "[sun]\nirradiance = [2, 1.5, 1]\ndirection = [0.3, 0.8, 0.5]\n[sky]\nirradiance = [0.1, 0.2, 0.3]\nlights = 9\n",
];

/// A photo of each kind the reader takes, 24x16: 8- and 16-bit PNG, JPEG (with an EXIF
/// orientation or without), RGB float EXR.
fn photo_seeds() -> Vec<Vec<u8>> {
    use image::{ExtendedColorType as C, ImageEncoder};
    let (w, h) = (24u32, 16u32);
    let rgb: Vec<u8> = (0..w * h).flat_map(|i| [10 + (i % 200) as u8, 60, 30 + (i / 24) as u8 * 9]).collect();
    let rgb16: Vec<u8> = rgb.iter().flat_map(|&v| (v as u16 * 257).to_ne_bytes()).collect();
    let png = |data: &[u8], ct| {
        let mut out = Vec::new();
        image::codecs::png::PngEncoder::new(&mut out).write_image(data, w, h, ct).unwrap();
        out
    };
    let jpeg = |exif: Option<Vec<u8>>| {
        let mut out = Vec::new();
        let mut enc = image::codecs::jpeg::JpegEncoder::new(&mut out);
        if let Some(e) = exif {
            enc.set_exif_metadata(e).unwrap();
        }
        enc.write_image(&rgb, w, h, C::Rgb8).unwrap();
        out
    };
    let ch = |k: usize| (0..(w * h) as usize).map(|i| 0.1 + 0.01 * ((i + k) % 50) as f32).collect::<Vec<f32>>();
    let exr = sunsky_io::capture::encode_exr_channels(
        w,
        h,
        vec![("R", ch(0)), ("G", ch(1)), ("B", ch(2))],
        exr::prelude::Compression::ZIP16,
    )
    .unwrap();
    vec![png(&rgb, C::Rgb8), png(&rgb16, C::Rgb16), jpeg(None), jpeg(Some(hostile::exif_orientation(6))), exr]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), failure_persistence: None, ..ProptestConfig::default() })]

    /// `[sun]` and `[sky]` alone: accepted ones keep the scene's promises for the sun and sky.
    #[test]
    fn sun_and_sky_sections_never_panic_and_keep_their_promises(seed in 0usize..3, (e, b) in edits()) {
        let head = "name = \"fuzz\"\n[camera]\nposition = [0.0, 1.6, 3.2]\nlook_at = [0.0, 0.1, 0.0]\n\
                    [[mesh]]\nshape = \"plane\"\nsize = [4.0, 4.0]\n";
        let sections = String::from_utf8_lossy(&mutate(SUN_SKY_SEEDS[seed], &e, &b)).into_owned();
        if let Ok(s) = sunsky_io::scene::parse_scene_str(&format!("{head}{sections}"), "fuzz.toml", &repo().join("scenes")) {
            prop_assert!(s.sun_direction.is_finite() && (s.sun_direction.length() - 1.0).abs() < 1e-4, "{}", s.sun_direction);
            if let Some(p) = &s.sun_place {
                prop_assert!(sunsky_model::sun::solar_position(p).is_ok(), "{p:?}");
                prop_assert!((-360.0..=360.0).contains(&p.north_deg) && p.temperature_c.is_finite());
                // Its year within SPA's (parse_time refuses others).
                prop_assert!(sunsky_model::sun::parse_time(&p.time.to_rfc3339()).is_ok(), "{}", p.time);
            }
            if let sunsky_model::sky::SkyModel::HosekWilkie { turbidity } = s.sky {
                prop_assert!((1.0..=10.0).contains(&turbidity), "turbidity {turbidity}");
            }
            for v in s.light.la.iter().chain(&s.light.ld) {
                prop_assert!(v.is_finite() && (0.0..=sunsky_io::settings::MAX_IRRADIANCE).contains(v));
            }
            prop_assert!((1..=sunsky_model::hemisphere::MAX_LIGHTS).contains(&s.lights));
        }
        no_caught_panics()?;
    }

    /// The photo reader on mutated PNG, JPEG and EXR bytes (byte edits, sometimes a
    /// truncation): a photo accepted has its size's pixels, none negative, and a clip mask of
    /// its size; a refusal is an error, never a panic (caught or not).
    #[test]
    fn photo_reader_never_panics_and_keeps_its_promises(
        seed in 0usize..5,
        edits in prop::collection::vec(any::<(usize, u8)>(), 1..8),
        cut in any::<usize>(),
    ) {
        let mut v = photo_seeds().swap_remove(seed);
        for &(pos, byte) in &edits {
            let i = pos % v.len();
            v[i] = byte;
        }
        if cut % 3 == 0 {
            v.truncate(cut % v.len().max(1));
        }
        let dir = tempdir();
        let p = dir.path().join("photo");
        std::fs::write(&p, &v).unwrap();
        if let Ok(ph) = sunsky_io::photo::read_photo(&p, 1.0) {
            let n = (ph.width * ph.height) as usize;
            prop_assert!(n > 0 && ph.radiance.len() == n && ph.clipped.len() == n);
            prop_assert!(sunsky_io::photo::negative_pixels(&ph.radiance).is_none());
            prop_assert!(["png", "jpeg", "exr"].contains(&ph.kind));
        }
        no_caught_panics()?;
    }
}

/// The readers turn a third-party parser's panic into an error (`output::catch_quietly`), so
/// "never panics" is checked on the count of those caught, not on the outcome alone.
fn no_caught_panics() -> Result<(), TestCaseError> {
    prop_assert_eq!(
        sunsky_io::output::caught_panics(),
        0,
        "a parser panicked (caught): find the input and check for it first"
    );
    Ok(())
}

/// A small valid capture (the model's own radiance over a few normals).
fn seed_capture() -> Capture {
    let (w, h) = (16u32, 12u32);
    let n = (w * h) as usize;
    let normal: Vec<[f32; 3]> = (0..n).map(|i| if i % 3 == 0 { [0.0, 1.0, 0.0] } else { [0.0, 0.6, 0.8] }).collect();
    let shadow: Vec<f32> = (0..n).map(|i| (i % 2) as f32).collect();
    let ambient: Vec<f32> = (0..n).map(|i| 0.4 + 0.5 * (i % 5) as f32 / 4.0).collect();
    let l = [0.3f32, 0.8, 0.5];
    let radiance = (0..n)
        .map(|i| {
            let sun = sunsky_model::model::sun_term(shadow[i], sunsky_model::model::cos_incidence(normal[i], l), true);
            sunsky_model::model::radiance_direct(
                [0.5; 3],
                &sunsky_model::Light::new([0.3; 3], [1.0; 3]),
                ambient[i],
                sun,
            )
        })
        .collect();
    Capture {
        width: w,
        height: h,
        radiance,
        albedo: vec![[0.5; 3]; n],
        normal,
        sun_shadow: shadow,
        sky_visibility: ambient,
        depth: vec![1.0; n],
        terms: None,
        material: vec![],
        meta: test_meta(w, h, l, [0.3; 3], [1.0; 3]),
    }
}

#[test]
fn the_mutator_changes_its_seed() {
    let s = "a = 1\nb = [2, 3]\n";
    assert_ne!(mutate(s, &[(2, 0, 0)], &[]), s.as_bytes());
    assert_eq!(mutate(s, &[], &[]), s.as_bytes());
}
