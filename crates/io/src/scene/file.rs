//! The TOML scene format (`docs/scene-format.md`). Errors name the file, the line and the field.

use super::{procedural, transform_mesh, Camera, Material, Mesh, ObjectSpot, Scene, Texture, Vertex};
use glam::{EulerRot, Mat4, Quat, Vec3};
use serde::Deserialize;
use std::path::{Path, PathBuf};
use toml::Spanned;

#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    // Not `source`: anyhow's `{:#}` would print the I/O error twice.
    #[error("{file}: cannot read: {error}")]
    Io { file: String, error: std::io::Error },
    #[error("{file}:{line}: {message}")]
    Parse { file: String, line: usize, message: String },
    #[error("{file}:{line}: field `{field}`: {message}")]
    Field { file: String, line: usize, field: String, message: String },
}

/// A 3-vector in a scene file: exactly three numbers (serde's fixed-size arrays would take the
/// first three of a longer list and ignore the rest, `nan` included).
fn exactly3<'de, D: serde::Deserializer<'de>>(d: D) -> Result<[f32; 3], D::Error> {
    let v = Vec::<f32>::deserialize(d)?;
    let n = v.len();
    v.try_into().map_err(|_| serde::de::Error::invalid_length(n, &"exactly three numbers"))
}

fn exactly3_opt<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<[f32; 3]>, D::Error> {
    exactly3(d).map(Some)
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    name: Option<String>,
    camera: Spanned<CameraDesc>,
    sun: Spanned<SunDesc>,
    sky: Spanned<SkyDesc>,
    #[serde(default)]
    mesh: Vec<Spanned<MeshDesc>>,
    object: Option<Spanned<ObjectDesc>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ObjectDesc {
    #[serde(deserialize_with = "exactly3")]
    position: [f32; 3],
    radius: Option<f32>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraDesc {
    #[serde(deserialize_with = "exactly3")]
    position: [f32; 3],
    #[serde(deserialize_with = "exactly3")]
    look_at: [f32; 3],
    #[serde(default, deserialize_with = "exactly3_opt")]
    up: Option<[f32; 3]>,
    fov_y_deg: Option<f32>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SunDesc {
    elevation_deg: Option<f32>,
    azimuth_deg: Option<f32>,
    #[serde(default, deserialize_with = "exactly3_opt")]
    direction: Option<[f32; 3]>,
    #[serde(deserialize_with = "exactly3")]
    irradiance: [f32; 3],
    /// Time and place instead of a direction (`sunsky_model::sun`): RFC 3339 with offset, quoted or
    /// as a TOML offset date-time.
    time: Option<TimeDesc>,
    latitude: Option<f64>,
    longitude: Option<f64>,
    height_m: Option<f64>,
    north_deg: Option<f64>,
    delta_t_s: Option<f64>,
    pressure_mbar: Option<f64>,
    temperature_c: Option<f64>,
}

/// `sun.time`: a string, or TOML's own date-time (`time = 2026-06-21T15:00:00+02:00`).
enum TimeDesc {
    Text(String),
    Toml(toml::value::Datetime),
}

/// By hand, not `untagged`: a number or table given as the time is named as what it is (serde's
/// untagged error says only "did not match any variant").
impl<'de> Deserialize<'de> for TimeDesc {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        match toml::Value::deserialize(d)? {
            toml::Value::String(s) => Ok(TimeDesc::Text(s)),
            toml::Value::Datetime(t) => Ok(TimeDesc::Toml(t)),
            other => Err(serde::de::Error::custom(format!(
                "{} (of type {}) is not a time: give an RFC 3339 time with an offset, quoted (\"2026-06-21T12:00:00+02:00\") or as a TOML date-time",
                other,
                other.type_str()
            ))),
        }
    }
}

impl TimeDesc {
    fn text(&self) -> String {
        match self {
            TimeDesc::Text(s) => s.clone(),
            TimeDesc::Toml(d) => d.to_string(),
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SkyDesc {
    #[serde(deserialize_with = "exactly3")]
    irradiance: [f32; 3],
    lights: Option<i64>,
    /// `uniform` (default) or `hosek-wilkie` (with `turbidity`).
    model: Option<String>,
    turbidity: Option<f32>,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum ScaleDesc {
    Uniform(f32),
    Axes(#[serde(deserialize_with = "exactly3")] [f32; 3]),
}

#[derive(Deserialize)]
#[serde(untagged)]
enum GainDesc {
    One(#[serde(deserialize_with = "exactly3")] [f32; 3]),
    /// Checked to be triples by the loader (a fixed array would drop a fourth number).
    Parts(Vec<Vec<f32>>),
}

/// The largest colour gain a scene file takes (a calibration's gains are near 1).
pub const MAX_GAIN: f32 = 16.0;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MeshDesc {
    name: Option<String>,
    obj: Option<String>,
    shape: Option<String>,
    size: Option<Vec<f32>>,
    segments: Option<u32>,
    #[serde(default, deserialize_with = "exactly3_opt")]
    colour: Option<[f32; 3]>,
    /// A calibrated twin's colour gains (`estimate --write-twin`): one for the mesh, or one
    /// per material an OBJ gives it.
    gain: Option<GainDesc>,
    texture: Option<String>,
    uv_scale: Option<f32>,
    #[serde(default, deserialize_with = "exactly3_opt")]
    translate: Option<[f32; 3]>,
    #[serde(default, deserialize_with = "exactly3_opt")]
    rotate_deg: Option<[f32; 3]>,
    scale: Option<ScaleDesc>,
}

/// Default hemisphere light count of the digital view when the scene does not say.
pub const DEFAULT_LIGHTS: u32 = 64;

pub fn load_scene(path: &Path) -> Result<Scene, SceneError> {
    let text = crate::output::read_input_text(path, crate::output::MAX_TEXT_BYTES)
        .map_err(|error| SceneError::Io { file: path.display().to_string(), error })?;
    parse_scene_str(&text, &path.display().to_string(), path.parent().unwrap_or(Path::new(".")))
}

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].bytes().filter(|&b| b == b'\n').count() + 1
}

/// The dotted name of the field whose `key = value` line holds `offset`: the key, after the
/// last `[table]` / `[[array]]` header above it (`mesh[2].scale` for the third `[[mesh]]`).
fn field_at(text: &str, offset: usize) -> Option<String> {
    let offset = offset.min(text.len());
    let plain = |k: &str| !k.is_empty() && k.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    // The line of the offset, or (inside a value written over several lines) the nearest line
    // above it that starts `key =`, stopping at a table header.
    let mut start = text[..offset].rfind('\n').map_or(0, |i| i + 1);
    let key = loop {
        let line = text[start..].lines().next().unwrap_or("");
        if line.trim_start().starts_with('[') && !line.contains('=') {
            return None;
        }
        if let Some(k) = line.split_once('=').map(|(k, _)| k.trim()).filter(|k| plain(k)) {
            break k;
        }
        if start == 0 {
            return None;
        }
        start = text[..start - 1].rfind('\n').map_or(0, |i| i + 1);
    };
    let mut table: Option<String> = None;
    let mut arrays: Vec<(String, usize)> = vec![];
    for l in text[..start].lines() {
        let t = l.trim();
        if let Some(name) = t.strip_prefix("[[").and_then(|r| r.split_once("]]")).map(|(n, _)| n.trim().to_string()) {
            let n = arrays.iter().filter(|(a, _)| *a == name).count();
            arrays.push((name.clone(), n));
            table = Some(format!("{name}[{n}]"));
        } else if let Some(name) = t.strip_prefix('[').and_then(|r| r.split_once(']')).map(|(n, _)| n.trim()) {
            table = Some(name.to_string());
        }
    }
    Some(table.map_or(key.to_string(), |t| format!("{t}.{key}")))
}

/// The line of `key = ...` inside a table's span (the key is the last part of `field`, e.g.
/// `irradiance` of `sky.irradiance`); the table's first line when the key is not written there.
fn field_line(text: &str, span: std::ops::Range<usize>, field: &str) -> usize {
    let key = field.rsplit('.').next().unwrap_or(field);
    // A table's span may cover only its header: search from there to the next header.
    let mut offset = span.start.min(text.len());
    for (n, line) in text[offset..].split_inclusive('\n').enumerate() {
        let t = line.trim_start();
        if n > 0 && t.starts_with('[') {
            break;
        }
        if let Some(rest) = t.strip_prefix(key) {
            if rest.trim_start().starts_with('=') {
                return line_of(text, offset);
            }
        }
        offset += line.len();
    }
    line_of(text, span.start)
}

/// Parses a scene from text; `file` names it in errors and `base` resolves relative paths.
pub fn parse_scene_str(text: &str, file: &str, base: &Path) -> Result<Scene, SceneError> {
    let sf: SceneFile = toml::from_str(text).map_err(|e| {
        let (line, message) = (e.span().map(|s| line_of(text, s.start)).unwrap_or(0), e.message().trim().to_string());
        // A type error points at a value: name the field it belongs to (`sun.irradiance`).
        match e.span().and_then(|s| field_at(text, s.start)) {
            Some(field) => SceneError::Field { file: file.into(), line, field, message },
            None => SceneError::Parse { file: file.into(), line, message },
        }
    })?;
    let field = |span: std::ops::Range<usize>, field: &str, message: String| SceneError::Field {
        file: file.into(),
        line: field_line(text, span, field),
        field: field.into(),
        message,
    };
    let finite3 = |v: [f32; 3]| v.iter().all(|x| x.is_finite());
    let nonneg3 = |v: [f32; 3]| finite3(v) && v.iter().all(|&x| x >= 0.0);

    // Camera.
    let cspan = sf.camera.span();
    let c = sf.camera.into_inner();
    let position = Vec3::from(c.position);
    let look_at = Vec3::from(c.look_at);
    let up = Vec3::from(c.up.unwrap_or([0.0, 1.0, 0.0]));
    if !finite3(c.position) || !finite3(c.look_at) || !up.is_finite() {
        return Err(field(cspan, "camera", "position, look_at and up must be finite".into()));
    }
    if (look_at - position).length() < 1e-6 {
        return Err(field(cspan, "camera.look_at", "must differ from camera.position".into()));
    }
    if up.length() < 1e-6 || (look_at - position).normalize().cross(up.normalize()).length() < 1e-4 {
        return Err(field(cspan, "camera.up", "must be non-zero and not parallel to the view direction".into()));
    }
    let fov = c.fov_y_deg.unwrap_or(50.0);
    if !(fov > 1.0 && fov < 179.0) {
        return Err(field(cspan, "camera.fov_y_deg", format!("{fov} is not in (1, 179) degrees")));
    }
    let camera = Camera { position, look_at, up: up.normalize(), fov_y_deg: fov };

    // Sun.
    let sspan = sf.sun.span();
    let s = sf.sun.into_inner();
    let place_given = s.latitude.is_some() || s.longitude.is_some() || s.north_deg.is_some() || s.height_m.is_some();
    let atmosphere_given = s.delta_t_s.is_some() || s.pressure_mbar.is_some() || s.temperature_c.is_some();
    let sun_place = match &s.time {
        Some(t) => {
            if s.direction.is_some() || s.elevation_deg.is_some() || s.azimuth_deg.is_some() {
                return Err(field(
                    sspan,
                    "sun.time",
                    "give either time (with latitude, longitude, north_deg) or direction or elevation_deg/azimuth_deg, not two of them".into(),
                ));
            }
            let need = |v: Option<f64>, name: &str, what: &str| {
                v.ok_or_else(|| field(sspan.clone(), name, format!("missing: with sun.time give {what}")))
            };
            let place = sunsky_model::sun::SunPlace {
                latitude: need(s.latitude, "sun.latitude", "the latitude, degrees north")?,
                longitude: need(s.longitude, "sun.longitude", "the longitude, degrees east")?,
                north_deg: need(
                    s.north_deg,
                    "sun.north_deg",
                    "the twin's heading: true north in scene coordinates, degrees from +Z towards +X",
                )?,
                height_m: s.height_m.unwrap_or(0.0),
                delta_t_s: s.delta_t_s.unwrap_or(sunsky_model::sun::DEFAULT_DELTA_T_S),
                pressure_mbar: s.pressure_mbar.unwrap_or(sunsky_model::sun::STANDARD_PRESSURE_MBAR),
                temperature_c: s.temperature_c.unwrap_or(sunsky_model::sun::STANDARD_TEMPERATURE_C),
                time: sunsky_model::sun::parse_time(&t.text()).map_err(|e| field(sspan.clone(), "sun.time", format!("{e:#}")))?,
            };
            let position = sunsky_model::sun::solar_position(&place).map_err(|e| {
                // The error starts with the input's name: point at its field.
                let m = format!("{e:#}");
                let name = match m.split_whitespace().next().unwrap_or("") {
                    "latitude" => "sun.latitude",
                    "longitude" => "sun.longitude",
                    "height" => "sun.height_m",
                    "north_deg" => "sun.north_deg",
                    "delta_t" => "sun.delta_t_s",
                    "pressure" => "sun.pressure_mbar",
                    "temperature" => "sun.temperature_c",
                    _ => "sun.time",
                };
                field(sspan.clone(), name, m)
            })?;
            Some((place, position))
        }
        None if place_given || atmosphere_given => {
            return Err(field(
                sspan,
                "sun.time",
                "missing: latitude, longitude, north_deg, height_m, delta_t_s, pressure_mbar and temperature_c place the sun only with sun.time".into(),
            ))
        }
        None => None,
    };
    let sun_direction = match (&sun_place, s.direction, s.elevation_deg, s.azimuth_deg) {
        (Some((_, pos)), ..) => Vec3::from(pos.direction),
        (None, Some(d), None, None) => match sunsky_model::model::unit_direction(d) {
            Some(v) => v,
            None => return Err(field(sspan, "sun.direction", format!("{d:?} must be a finite non-zero vector"))),
        },
        (None, None, Some(el), az) => {
            let az = az.unwrap_or(0.0);
            if !(-90.0..=90.0).contains(&el) {
                return Err(field(sspan, "sun.elevation_deg", format!("{el} is not in [-90, 90]")));
            }
            if let Err(e) = sunsky_model::sun::check_azimuth(az as f64) {
                return Err(field(sspan, "sun.azimuth_deg", e));
            }
            sunsky_model::sun::sun_direction_from_angles(el, az)
        }
        (None, Some(_), _, _) => {
            return Err(field(
                sspan,
                "sun.direction",
                "give either direction or elevation_deg/azimuth_deg, not both".into(),
            ))
        }
        (None, None, None, _) => {
            return Err(field(
                sspan,
                "sun.elevation_deg",
                "missing (or give sun.direction, or sun.time with the place)".into(),
            ))
        }
    };
    if let Err(e) = crate::settings::irradiance("ld", s.irradiance) {
        return Err(field(sspan, "sun.irradiance", e.message));
    }

    // Sky.
    let kspan = sf.sky.span();
    let k = sf.sky.into_inner();
    if let Err(e) = crate::settings::irradiance("la", k.irradiance) {
        return Err(field(kspan, "sky.irradiance", e.message));
    }
    let lights = k.lights.unwrap_or(DEFAULT_LIGHTS as i64);
    if lights < 1 || lights > sunsky_model::hemisphere::MAX_LIGHTS as i64 {
        return Err(field(
            kspan,
            "sky.lights",
            format!("{lights} is not in 1..={}", sunsky_model::hemisphere::MAX_LIGHTS),
        ));
    }
    let sky = match (k.model.as_deref(), k.turbidity) {
        (None | Some("uniform"), None) => sunsky_model::sky::SkyModel::Uniform,
        (None | Some("uniform"), Some(_)) => {
            return Err(field(kspan, "sky.turbidity", "applies to model = \"hosek-wilkie\" only".into()))
        }
        (Some("hosek-wilkie"), Some(t)) => {
            sunsky_model::sky::SkyModel::hosek_wilkie(t).map_err(|e| field(kspan.clone(), "sky.turbidity", e))?
        }
        (Some("hosek-wilkie"), None) => {
            return Err(field(kspan, "sky.turbidity", "model = \"hosek-wilkie\" needs a turbidity (1..=10)".into()))
        }
        (Some(m), _) => return Err(field(kspan, "sky.model", format!("{m:?} is not uniform or hosek-wilkie"))),
    };

    // The name goes into output file names (charts, report folders): plain characters only.
    let name = match sf.name {
        Some(n) if is_scene_name(&n) => n,
        Some(n) => {
            return Err(field(
                0..0,
                "name",
                format!("{n:?}: a scene name is 1 to 64 ASCII letters, digits, '_' or '-' (it names output files)"),
            ))
        }
        // From the file's stem, with anything else made '_'.
        None => {
            let stem = Path::new(file).file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
            let clean: String =
                stem.chars().take(64).map(|c| if c.is_ascii_alphanumeric() || c == '-' { c } else { '_' }).collect();
            if clean.is_empty() {
                "scene".into()
            } else {
                clean
            }
        }
    };
    let mut scene = Scene {
        name,
        source: Some(PathBuf::from(file)),
        camera,
        sun_direction,
        sun_place: sun_place.map(|(place, _)| place),
        light: sunsky_model::Light::new(k.irradiance, s.irradiance),
        lights: lights as u32,
        sky,
        meshes: vec![],
        materials: vec![],
        object: None,
    };
    if let Some(o) = sf.object {
        let span = o.span();
        let o = o.into_inner();
        if !finite3(o.position) {
            return Err(field(span, "object.position", "must be finite".into()));
        }
        let radius = o.radius.unwrap_or(ObjectSpot::DEFAULT.radius);
        if !(radius.is_finite() && radius > 0.0) {
            return Err(field(span, "object.radius", format!("{radius} must be finite and > 0")));
        }
        scene.object = Some(ObjectSpot { position: Vec3::from(o.position), radius });
    }

    for (i, m) in sf.mesh.into_iter().enumerate() {
        let span = m.span();
        let m = m.into_inner();
        let err = |f: &str, msg: String| field(span.clone(), &format!("mesh[{i}].{f}"), msg);
        let transform = mesh_transform(&m).map_err(|(f, msg)| err(f, msg))?;
        let texture = match &m.texture {
            Some(t) => Some(load_texture(&base.join(t)).map_err(|msg| err("texture", msg))?),
            None => None,
        };
        if let Some(col) = m.colour {
            if !nonneg3(col) || col.iter().any(|&x| x > 1.0) {
                return Err(err("colour", format!("{col:?} must be linear reflectance in [0, 1]")));
            }
        }
        let mut loaded: Vec<(Mesh, Material)> = match (&m.obj, &m.shape) {
            (Some(obj), None) => load_obj(&base.join(obj)).map_err(|msg| err("obj", msg))?,
            (None, Some(shape)) => {
                vec![(
                    builtin_shape(shape, &m).map_err(|(f, msg)| err(f, msg))?,
                    Material { name: shape.clone(), colour: [0.8, 0.8, 0.8], texture: None },
                )]
            }
            (Some(_), Some(_)) => return Err(err("obj", "give either obj or shape, not both".into())),
            (None, None) => {
                return Err(err("obj", "missing: each mesh needs obj = \"FILE\" or shape = \"...\"".into()))
            }
        };
        let name = m.name.clone().unwrap_or_else(|| m.obj.clone().or(m.shape.clone()).unwrap_or_default());
        let gains: Vec<[f32; 3]> = match &m.gain {
            None => vec![[1.0; 3]; loaded.len()],
            Some(GainDesc::One(g)) => vec![*g; loaded.len()],
            Some(GainDesc::Parts(g)) if g.iter().any(|x| x.len() != 3) => {
                return Err(err("gain", "each gain is [r, g, b]: three numbers".into()))
            }
            Some(GainDesc::Parts(g)) if g.len() == loaded.len() => g.iter().map(|x| [x[0], x[1], x[2]]).collect(),
            Some(GainDesc::Parts(g)) => {
                return Err(err("gain", format!("{} gains for the mesh's {} parts", g.len(), loaded.len())))
            }
        };
        if let Some(g) = gains.iter().flatten().find(|g| !(g.is_finite() && **g > 0.0 && **g <= MAX_GAIN)) {
            return Err(err("gain", format!("{g} must be finite, > 0 and <= {MAX_GAIN}")));
        }
        for (j, ((mut mesh, mut mat), gain)) in loaded.drain(..).zip(gains).enumerate() {
            if let Some(col) = m.colour {
                mat.colour = col;
            }
            // As `photo::calibrated_scene` scales a twin: clamped to a reflectance's range.
            (0..3).for_each(|k| mat.colour[k] = (mat.colour[k] * gain[k]).clamp(0.0, 1.0));
            if texture.is_some() {
                mat.texture = texture.clone();
            }
            transform_mesh(&mut mesh, transform);
            scene.materials.push(mat);
            mesh.material = scene.materials.len() - 1;
            mesh.name = if j == 0 { name.clone() } else { format!("{name}#{j}") };
            scene.meshes.push(mesh);
        }
    }
    if scene.meshes.is_empty() {
        return Err(SceneError::Field {
            file: file.into(),
            line: 1,
            field: "mesh".into(),
            message: "the scene has no [[mesh]]".into(),
        });
    }
    Ok(scene)
}

/// A scene name: 1 to 64 ASCII letters, digits, `_` or `-` (docs/scene-format.md).
pub fn is_scene_name(n: &str) -> bool {
    (1..=64).contains(&n.len()) && n.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
}

fn mesh_transform(m: &MeshDesc) -> Result<Mat4, (&'static str, String)> {
    let t = Vec3::from(m.translate.unwrap_or([0.0; 3]));
    let r = m.rotate_deg.unwrap_or([0.0; 3]);
    let s = match &m.scale {
        None => Vec3::ONE,
        Some(ScaleDesc::Uniform(u)) => Vec3::splat(*u),
        Some(ScaleDesc::Axes(a)) => Vec3::from(*a),
    };
    if !t.is_finite() {
        return Err(("translate", "must be finite".into()));
    }
    if !r.iter().all(|x| x.is_finite()) {
        return Err(("rotate_deg", "must be finite".into()));
    }
    if !s.is_finite() || s.min_element() <= 0.0 {
        return Err(("scale", format!("{s} must be finite and > 0")));
    }
    // Rotations apply about X, then Y, then Z (extrinsic), after scaling.
    let q = Quat::from_euler(EulerRot::ZYX, r[2].to_radians(), r[1].to_radians(), r[0].to_radians());
    Ok(Mat4::from_scale_rotation_translation(s, q, t))
}

fn builtin_shape(shape: &str, m: &MeshDesc) -> Result<Mesh, (&'static str, String)> {
    let size = m.size.clone().unwrap_or_default();
    let uv = m.uv_scale.unwrap_or(1.0);
    if !(uv.is_finite() && uv > 0.0) {
        return Err(("uv_scale", format!("{uv} must be > 0")));
    }
    if size.iter().any(|x| !x.is_finite() || *x <= 0.0) {
        return Err(("size", format!("{size:?}: every entry must be finite and > 0")));
    }
    match (shape, size.len()) {
        ("plane", 2) => Ok(procedural::plane(size[0], size[1], uv)),
        ("box", 3) => Ok(procedural::cuboid(Vec3::new(size[0], size[1], size[2]), uv)),
        ("sphere", 1) => match m.segments.unwrap_or(48) {
            seg @ 6..=1024 => Ok(procedural::sphere(size[0], seg)),
            seg => Err(("segments", format!("{seg} is not in 6..=1024"))),
        },
        ("plane", _) => Err(("size", "a plane needs size = [width, depth]".into())),
        ("box", _) => Err(("size", "a box needs size = [x, y, z]".into())),
        ("sphere", _) => Err(("size", "a sphere needs size = [radius]".into())),
        _ => Err(("shape", format!("unknown shape '{shape}' (plane, box, sphere)"))),
    }
}

/// Largest texture side accepted (every Vulkan 1.2 device supports 4096; lavapipe 16384).
pub const MAX_TEXTURE_SIZE: u32 = 8192;

fn load_texture(path: &Path) -> Result<Texture, String> {
    let e = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let bytes = crate::output::read_input(path, crate::output::MAX_IMAGE_BYTES).map_err(|x| e(&x))?;
    let reader = || image::ImageReader::new(std::io::Cursor::new(&bytes)).with_guessed_format();
    let (w, h) = reader().map_err(|x| e(&x))?.into_dimensions().map_err(|x| e(&x))?;
    if w == 0 || h == 0 || w > MAX_TEXTURE_SIZE || h > MAX_TEXTURE_SIZE {
        return Err(format!("{}: {w}x{h} texture; each side must be within 1..={MAX_TEXTURE_SIZE}", path.display()));
    }
    let img = reader().map_err(|x| e(&x))?.decode().map_err(|x| e(&x))?;
    let rgba = img.to_rgba8();
    Ok(Texture { width: rgba.width(), height: rgba.height(), rgba8_srgb: rgba.into_raw() })
}

/// Checks an OBJ's face indices (`v/vt/vn`, negative ones too) against the file's lists, with
/// the line named (tobj refuses some without a line and accepts others). With `materials`,
/// also that every `usemtl` names one of them (tobj falls back to grey without a word).
fn check_obj_text(path: &Path, text: &str, materials: Option<&[tobj::Material]>) -> Result<(), String> {
    let kinds = ["v", "vt", "vn"];
    let total = kinds.map(|k| text.lines().filter(|l| l.split_whitespace().next() == Some(k)).count() as i64);
    let mut seen = [0i64; 3];
    for (i, line) in text.lines().enumerate() {
        let at = || format!("{}:{}", path.display(), i + 1);
        let mut words = line.split_whitespace();
        match words.next() {
            Some(k @ ("v" | "vt" | "vn")) => seen[kinds.iter().position(|x| *x == k).unwrap()] += 1,
            Some("f") => {
                for vertex in words {
                    let parts: Vec<&str> = vertex.split('/').collect();
                    if parts.len() > 3 {
                        return Err(format!("{}: face vertex '{vertex}' has more than v/vt/vn", at()));
                    }
                    for (k, part) in parts.iter().enumerate().filter(|(_, p)| !p.is_empty()) {
                        let idx: i64 =
                            part.parse().map_err(|_| format!("{}: face index '{part}' is not a number", at()))?;
                        // Positive: 1-based into the whole file's list; negative: back from here.
                        let ok =
                            if idx > 0 { idx <= total[k] } else { idx < 0 && idx.unsigned_abs() <= seen[k] as u64 };
                        if !ok {
                            let what = ["vertex", "texture coordinate", "normal"][k];
                            return Err(format!(
                                "{}: face refers to {what} {idx}, but the file defines {} ({} before this line)",
                                at(),
                                total[k],
                                seen[k]
                            ));
                        }
                    }
                }
            }
            Some("usemtl") if materials.is_some() => {
                let materials = materials.unwrap_or_default();
                let name = line.trim_start()["usemtl".len()..].trim();
                if !materials.iter().any(|m| m.name == name) {
                    let known: Vec<&str> = materials.iter().map(|m| m.name.as_str()).collect();
                    return Err(format!(
                        "{}: usemtl '{name}' is not defined by its MTL files (they define {known:?})",
                        at()
                    ));
                }
            }
            _ => {}
        }
    }
    Ok(())
}

/// `FILE:LINE` of `key` in material `name`'s block of the OBJ's MTL files (`mtllib`), for
/// errors; the MTL file names alone when the line is not found.
fn mtl_line(dir: &Path, obj_text: &str, name: &str, key: &str) -> String {
    let libs: Vec<PathBuf> = mtl_libs(dir, obj_text).into_iter().map(|(_, l)| l).collect();
    for lib in &libs {
        let Ok(text) = crate::output::read_input_text(lib, crate::output::MAX_MESH_BYTES) else { continue };
        let mut inside = false;
        for (i, line) in text.lines().enumerate() {
            let mut words = line.split_whitespace();
            match words.next() {
                Some("newmtl") => inside = line.trim_start()["newmtl".len()..].trim() == name,
                Some(k) if inside && k == key => return format!("{}:{}", lib.display(), i + 1),
                _ => {}
            }
        }
    }
    libs.iter().map(|l| l.display().to_string()).collect::<Vec<_>>().join(", ")
}

/// The MTL files an OBJ names (`mtllib`, relative to its folder), with their lines.
fn mtl_libs(dir: &Path, obj_text: &str) -> Vec<(usize, PathBuf)> {
    obj_text
        .lines()
        .enumerate()
        .filter_map(|(i, l)| l.trim_start().strip_prefix("mtllib").map(|r| (i + 1, dir.join(r.trim()))))
        .collect()
}

/// Checks an MTL where tobj would panic (a colour `Ka`, `Kd`, `Ks`, `Ke` with fewer than three
/// numbers: found by tests/fuzz.rs) or refuse without a line ("material parse error": a missing
/// number, texture path or material name). Errors name the file and line.
fn check_mtl_text(lib: &Path, text: &str) -> Result<(), String> {
    for (i, line) in text.lines().enumerate() {
        let at = || format!("{}:{}", lib.display(), i + 1);
        let mut words = line.split_whitespace();
        let Some(key) = words.next() else { continue };
        let rest: Vec<&str> = words.collect();
        match key {
            "Ka" | "Kd" | "Ks" | "Ke" if rest.iter().take(3).filter(|w| w.parse::<f32>().is_ok()).count() < 3 => {
                return Err(format!("{}: {key} needs three numbers (r g b): '{}'", at(), line.trim()));
            }
            "Ns" | "Ni" | "d" if rest.first().is_none_or(|w| w.parse::<f32>().is_err()) => {
                return Err(format!("{}: {key} needs a number: '{}'", at(), line.trim()));
            }
            "illum" if rest.first().is_none_or(|w| w.parse::<u8>().is_err()) => {
                return Err(format!("{}: illum needs a model number 0-255: '{}'", at(), line.trim()));
            }
            "newmtl" if rest.is_empty() => return Err(format!("{}: newmtl needs a material name", at())),
            "map_Ka" | "map_Kd" | "map_Ks" | "map_Bump" | "map_bump" | "map_Ns" | "map_ns" | "map_NS" | "bump"
            | "map_d"
                if rest.is_empty() =>
            {
                return Err(format!("{}: {key} needs an image path", at()));
            }
            _ => {}
        }
    }
    Ok(())
}

pub fn load_obj(path: &Path) -> Result<Vec<(Mesh, Material)>, String> {
    let text = crate::output::read_input_text(path, crate::output::MAX_MESH_BYTES)
        .map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    let dir = path.parent().unwrap_or(Path::new("."));
    check_obj_text(path, &text, None)?;
    for (line, lib) in mtl_libs(dir, &text) {
        // Readable, a regular file of bounded size, and what tobj would panic on checked first.
        let mtl = crate::output::read_input_text(&lib, crate::output::MAX_MESH_BYTES)
            .map_err(|e| format!("{}:{line}: mtllib {}: cannot read: {e}", path.display(), lib.display()))?;
        check_mtl_text(&lib, &mtl)?;
    }
    // tobj panics on some malformed input (more may be found): a panic is an error naming the file.
    let loaded = crate::output::catch_quietly(|| tobj::load_obj(path, &tobj::GPU_LOAD_OPTIONS))
        .ok_or_else(|| format!("{}: not a readable OBJ/MTL (the parser gave up on it)", path.display()))?;
    let (models, mats) = loaded.map_err(|e| format!("{}: {e}", path.display()))?;
    let mats = mats.map_err(|e| format!("{}: materials: {e}", path.display()))?;
    check_obj_text(path, &text, Some(&mats))?;
    for m in &mats {
        if let Some(kd) = m.diffuse.filter(|kd| !kd.iter().all(|x| x.is_finite() && (0.0..=1.0).contains(x))) {
            return Err(format!(
                "{}: material '{}': Kd {kd:?} must be linear reflectance in [0, 1]",
                mtl_line(dir, &text, &m.name, "Kd"),
                m.name
            ));
        }
    }
    let mut out = Vec::new();
    for model in models {
        let mesh = &model.mesh;
        if mesh.positions.is_empty() || mesh.indices.is_empty() {
            continue;
        }
        let n = mesh.positions.len() / 3;
        let mut vertices: Vec<Vertex> = (0..n)
            .map(|i| Vertex {
                position: [mesh.positions[3 * i], mesh.positions[3 * i + 1], mesh.positions[3 * i + 2]],
                normal: if mesh.normals.len() == 3 * n {
                    [mesh.normals[3 * i], mesh.normals[3 * i + 1], mesh.normals[3 * i + 2]]
                } else {
                    [0.0; 3]
                },
                // OBJ's v runs up the image; Vulkan's runs down.
                uv: if mesh.texcoords.len() == 2 * n {
                    [mesh.texcoords[2 * i], 1.0 - mesh.texcoords[2 * i + 1]]
                } else {
                    [0.0; 2]
                },
            })
            .collect();
        if vertices.iter().any(|v| !v.position.iter().all(|x| x.is_finite())) {
            return Err(format!("{}: object '{}' has non-finite positions", path.display(), model.name));
        }
        if mesh.indices.iter().any(|&i| i as usize >= n) {
            return Err(format!("{}: object '{}' has out-of-range indices", path.display(), model.name));
        }
        let bad_normals = mesh.normals.len() != 3 * n
            || vertices.iter().any(|v| {
                let l = glam::Vec3::from(v.normal).length();
                !l.is_finite() || l < 1e-6
            });
        if bad_normals {
            // No (or zero / non-finite) normals in the file: area-weighted vertex normals.
            let mut acc = vec![Vec3::ZERO; n];
            for t in mesh.indices.chunks(3) {
                let p = |k: u32| Vec3::from(vertices[k as usize].position);
                let fnrm = (p(t[1]) - p(t[0])).cross(p(t[2]) - p(t[0]));
                for &k in t {
                    acc[k as usize] += fnrm;
                }
            }
            for (v, a) in vertices.iter_mut().zip(acc) {
                v.normal = a.normalize_or_zero().into();
            }
        }
        let material = match mesh.material_id.and_then(|id| mats.get(id)) {
            Some(m) => {
                let kd = m.diffuse.unwrap_or([0.8, 0.8, 0.8]);
                let texture = match &m.diffuse_texture {
                    Some(t) => Some(load_texture(&dir.join(t)).map_err(|e| {
                        format!("{}: material '{}': map_Kd: {e}", mtl_line(dir, &text, &m.name, "map_Kd"), m.name)
                    })?),
                    None => None,
                };
                Material { name: m.name.clone(), colour: kd, texture }
            }
            None => Material { name: "default".into(), colour: [0.8, 0.8, 0.8], texture: None },
        };
        out.push((Mesh { name: model.name.clone(), vertices, indices: mesh.indices.clone(), material: 0 }, material));
    }
    if out.is_empty() {
        return Err(format!("{}: no triangles", path.display()));
    }
    Ok(out)
}
