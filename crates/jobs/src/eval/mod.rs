//! `sunsky eval`: the thesis's four evaluation protocols on its four scenes, against the truth
//! and against the thesis's published estimates, written as a report with charts.
//!
//! Protocols (settings from `protocol/thesis-protocols.json`, a copy of
//! `shared/reference/thesis-protocols.json`; `tests/eval.rs` checks the copy):
//! - `day-cycle`: the real-time loop (`frame_loop`) over one day, every frame captured and
//!   estimated; scenes wall_holes, statue, wall_roof, bricks;
//! - `sun-strength`, `sun-colour`, `sky-colour`: four light settings each; one insertion
//!   (`insert::run`: views, estimate, composite, truth) per setting; scenes wall_holes, statue,
//!   wall_roof.
//!
//! Each runs once per number of hemisphere lights N (`--lights`, default 9, the thesis's, and
//! 256). The camera view is rendered at the reference fidelity (`--ref-lights`, default 1024), so
//! every N meets honest discretisation error; with N equal to it the fit is at matched fidelity.
//! The thesis's scene names map as scene1 = wall_holes, scene2 = statue, scene3 = wall_roof,
//! brick = bricks.

pub mod charts;
pub mod path_traced;
pub mod report;

use anyhow::{bail, Context, Result};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;
use sunsky_gpu::vk::VulkanCore;
use sunsky_io::protocol::DayCycle;
use sunsky_io::scene::{load_scene, Scene};
use sunsky_render::frame_loop::{CapturePolicy, FrameLoop, LoopSettings};
use sunsky_render::insert::{object_mesh, InsertSettings, ObjectKind};
use sunsky_render::renderer::{InsertObject, RenderConfig};

pub use sunsky_io::protocol::thesis::{
    DayCycleRef, MinMax, StaticProtocolRef, ThesisEstimates, ThesisProtocols, THESIS_PROTOCOLS_JSON,
};

type Rgb = [f64; 3];

/// The thesis's name of a sunsky scene.
pub fn thesis_scene_name(scene: &str) -> Option<&'static str> {
    match scene {
        "wall_holes" => Some("scene1"),
        "statue" => Some("scene2"),
        "wall_roof" => Some("scene3"),
        "bricks" => Some("brick"),
        _ => None,
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum Protocol {
    DayCycle,
    SunStrength,
    SunColour,
    SkyColour,
}

impl Protocol {
    pub const ALL: [Protocol; 4] =
        [Protocol::DayCycle, Protocol::SunStrength, Protocol::SunColour, Protocol::SkyColour];

    pub fn name(self) -> &'static str {
        match self {
            Protocol::DayCycle => "day-cycle",
            Protocol::SunStrength => "sun-strength",
            Protocol::SunColour => "sun-colour",
            Protocol::SkyColour => "sky-colour",
        }
    }

    /// The thesis's scenes for this protocol.
    pub fn scenes(self) -> &'static [&'static str] {
        match self {
            Protocol::DayCycle => &["wall_holes", "statue", "wall_roof", "bricks"],
            _ => &["wall_holes", "statue", "wall_roof"],
        }
    }

    fn reference(self, t: &ThesisProtocols) -> Option<&StaticProtocolRef> {
        match self {
            Protocol::DayCycle => None,
            Protocol::SunStrength => Some(&t.sun_strength),
            Protocol::SunColour => Some(&t.sun_colour),
            Protocol::SkyColour => Some(&t.hemisphere_colour),
        }
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct EvalSettings {
    pub width: u32,
    pub height: u32,
    /// Hemisphere lights of the digital view, one evaluation each.
    pub lights: Vec<u32>,
    /// Hemisphere lights of the camera view and the truth.
    pub ref_lights: u32,
    pub shadow_res: u32,
    pub protocols: Vec<Protocol>,
    /// Only these scenes (default: each protocol's thesis scenes).
    pub scenes: Option<Vec<String>>,
    /// Frames of the day cycle.
    pub day_frames: u32,
    /// Folder holding `<scene>.toml`.
    #[serde(skip)]
    pub scene_dir: PathBuf,
}

impl Default for EvalSettings {
    fn default() -> Self {
        EvalSettings {
            width: 320,
            height: 240,
            lights: vec![9, 256],
            ref_lights: 1024,
            shadow_res: 512,
            protocols: Protocol::ALL.to_vec(),
            scenes: None,
            day_frames: 400,
            scene_dir: PathBuf::from("scenes"),
        }
    }
}

/// The evaluation's day cycle of `frames` frames: the thesis's sun and sky colours.
pub fn thesis_day_cycle(thesis: &ThesisProtocols, frames: u32) -> DayCycle {
    let d = &thesis.day_cycle;
    DayCycle {
        frames,
        sun_start_rgb8: d.sun_colour_start_rgb8,
        sun_end_rgb8: d.sun_colour_end_rgb8,
        sky_rgb8: d.hemisphere_colour_rgb8,
        ..Default::default()
    }
}

/// Relative error |e - t| / |t| per channel (NaN where the estimate is missing).
pub fn rel_err(e: Rgb, t: Rgb) -> Rgb {
    std::array::from_fn(|k| if t[k] == 0.0 { (e[k] - t[k]).abs() } else { (e[k] - t[k]).abs() / t[k].abs() })
}

/// One light setting of a static protocol on one scene at one N.
#[derive(Clone, Debug, Serialize)]
pub struct SettingResult {
    pub protocol: Protocol,
    pub scene: String,
    /// 1-based, as in the thesis's tables.
    pub setting: usize,
    pub lights: u32,
    pub true_la: Rgb,
    pub true_ld: Rgb,
    pub sunsky_la: Rgb,
    pub sunsky_ld: Rgb,
    pub thesis_la: Option<Rgb>,
    pub thesis_ld: Option<Rgb>,
    pub sunsky_err_la: Rgb,
    pub sunsky_err_ld: Rgb,
    pub thesis_err_la: Option<Rgb>,
    pub thesis_err_ld: Option<Rgb>,
    /// PSNR (dB) of the composite over the object and its shadow against the truth.
    pub psnr_object_shadow_db: Option<f64>,
    /// The same for the thesis's model with the thesis's estimate.
    pub thesis_psnr_object_shadow_db: Option<f64>,
    /// `compare.png` of this setting, relative to the report folder.
    pub compare_png: String,
    pub seconds: f64,
}

/// The day cycle on one scene at one N.
#[derive(Clone, Debug, Serialize)]
pub struct DayCycleResult {
    pub scene: String,
    pub lights: u32,
    pub frames: Vec<u64>,
    pub sunsky_la: Vec<Rgb>,
    pub sunsky_ld: Vec<Rgb>,
    pub true_la: Vec<Rgb>,
    pub true_ld: Vec<Rgb>,
    /// Captures rendered, estimates made, estimates superseded by newer ones.
    pub captures: u64,
    pub estimates: u64,
    pub superseded: u64,
    /// max - min over the day per channel: sunsky's estimate, the truth, the thesis's.
    pub spread_la: Spread,
    pub spread_ld: Spread,
    pub thesis_min_max: Option<MinMax>,
    /// Median and worst relative error over frames and channels.
    pub err_la: Stat,
    pub err_ld: Stat,
    pub fps: f64,
    pub seconds: f64,
}

#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct Spread {
    pub sunsky: Rgb,
    pub truth: Rgb,
    pub thesis: Option<Rgb>,
}

#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct Stat {
    pub median: f64,
    pub worst: f64,
}

impl Stat {
    /// Median and maximum of the finite values; a missing (NaN) value makes `worst` infinite.
    pub fn of(values: impl IntoIterator<Item = f64>) -> Stat {
        let mut v: Vec<f64> = values.into_iter().collect();
        if v.is_empty() {
            return Stat { median: f64::NAN, worst: f64::NAN };
        }
        let missing = v.iter().any(|x| !x.is_finite());
        v.retain(|x| x.is_finite());
        v.sort_by(|a, b| a.total_cmp(b));
        let median = if v.is_empty() { f64::INFINITY } else { v[v.len() / 2] };
        Stat { median, worst: if missing { f64::INFINITY } else { *v.last().unwrap_or(&f64::INFINITY) } }
    }
}

/// One row of the summary: a protocol at one N, sunsky against the thesis.
#[derive(Clone, Debug, Serialize)]
pub struct SummaryRow {
    pub protocol: Protocol,
    pub lights: u32,
    pub sunsky_la: Stat,
    pub sunsky_ld: Stat,
    /// The thesis's (for the day cycle: its min and max against the true min and max).
    pub thesis_la: Option<Stat>,
    pub thesis_ld: Option<Stat>,
}

#[derive(Clone, Debug, Serialize)]
pub struct ProtocolTiming {
    pub protocol: Protocol,
    pub seconds: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct Machine {
    pub host: String,
    pub cpu: String,
    pub cores: usize,
    pub device: String,
}

impl Machine {
    pub fn here(device: &str) -> Machine {
        let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_default().trim().to_string();
        let cpu = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|s| {
                s.lines()
                    .find(|l| l.starts_with("model name"))
                    .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
            })
            .unwrap_or_else(|| "unknown".into());
        Machine {
            host,
            cpu,
            cores: std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
            device: device.to_string(),
        }
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct EvalResults {
    pub settings: EvalSettings,
    pub machine: Machine,
    pub static_results: Vec<SettingResult>,
    pub day_cycles: Vec<DayCycleResult>,
    pub summary: Vec<SummaryRow>,
    pub timings: Vec<ProtocolTiming>,
    pub seconds: f64,
}

/// Progress of a long evaluation: units done, units in all, what is running.
pub type Progress<'a> = dyn FnMut(u64, u64, &str) + 'a;

fn scene_list(s: &EvalSettings, p: Protocol) -> Vec<String> {
    let thesis: Vec<String> = p.scenes().iter().map(|x| x.to_string()).collect();
    match &s.scenes {
        Some(only) => thesis.into_iter().filter(|x| only.contains(x)).collect(),
        None => thesis,
    }
}

/// Checks the settings before anything is rendered.
pub fn validate(s: &EvalSettings) -> Result<()> {
    if s.lights.is_empty() {
        bail!("--lights: give at least one number of hemisphere lights");
    }
    for &n in s.lights.iter().chain([&s.ref_lights]) {
        if !(1..=sunsky_model::hemisphere::MAX_LIGHTS).contains(&n) {
            bail!("lights {n}: must be within 1..={}", sunsky_model::hemisphere::MAX_LIGHTS);
        }
    }
    if s.day_frames < 8 {
        bail!("--day-frames {}: must be at least 8", s.day_frames);
    }
    if let Some(only) = &s.scenes {
        for name in only {
            if thesis_scene_name(name).is_none() {
                bail!("--scene {name}: not one of the thesis's scenes (wall_holes, statue, wall_roof, bricks)");
            }
        }
        if s.protocols.iter().all(|&p| scene_list(s, p).is_empty()) {
            bail!("--scene {}: none of the chosen protocols uses it (bricks is day-cycle only)", only.join(","));
        }
    }
    // Every scene file up front: a bad one fails now, not after minutes of rendering.
    let mut names: Vec<String> = s.protocols.iter().flat_map(|&p| scene_list(s, p)).collect();
    names.sort();
    names.dedup();
    for name in &names {
        load(s, name)?;
    }
    Ok(())
}

fn load(s: &EvalSettings, name: &str) -> Result<Scene> {
    let path = s.scene_dir.join(format!("{name}.toml"));
    load_scene(&path).with_context(|| format!("scene {name} ({})", path.display()))
}

/// Runs the evaluation, writing per-setting images under `out`.
pub fn run(core: &Arc<VulkanCore>, s: &EvalSettings, out: &Path, progress: &mut Progress<'_>) -> Result<EvalResults> {
    validate(s)?;
    let thesis = ThesisProtocols::embedded();
    let t0 = Instant::now();
    // Units: one per static setting, one per day-cycle frame.
    let mut total = 0u64;
    for &p in &s.protocols {
        let per = if p == Protocol::DayCycle { s.day_frames as u64 } else { 4 };
        total += per * scene_list(s, p).len() as u64 * s.lights.len() as u64;
    }
    let mut done = 0u64;
    let mut static_results = vec![];
    let mut day_cycles = vec![];
    let mut timings = vec![];
    for &p in &s.protocols {
        let tp = Instant::now();
        for scene_name in scene_list(s, p) {
            let scene = load(s, &scene_name)?;
            for &n in &s.lights {
                if p == Protocol::DayCycle {
                    let label = format!("{} {scene_name} N={n}", p.name());
                    let r = day_cycle(core, s, &thesis, &scene, n, &mut |f| progress(done + f, total, &label))?;
                    done += s.day_frames as u64;
                    day_cycles.push(r);
                } else {
                    let reference = p.reference(&thesis).expect("static protocol");
                    for k in 0..reference.true_la.len() {
                        progress(done, total, &format!("{} {scene_name} setting {} N={n}", p.name(), k + 1));
                        static_results.push(setting(core, s, p, reference, &scene, k, n, out)?);
                        done += 1;
                    }
                }
            }
        }
        timings.push(ProtocolTiming { protocol: p, seconds: tp.elapsed().as_secs_f64() });
    }
    progress(total, total, "report");
    let summary = summarise(s, &static_results, &day_cycles);
    Ok(EvalResults {
        settings: s.clone(),
        machine: Machine::here(&core.device_name),
        static_results,
        day_cycles,
        summary,
        timings,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

fn to3(v: [f32; 3]) -> Rgb {
    v.map(|x| x as f64)
}

#[allow(clippy::too_many_arguments)]
fn setting(
    core: &Arc<VulkanCore>,
    s: &EvalSettings,
    p: Protocol,
    reference: &StaticProtocolRef,
    scene: &Scene,
    k: usize,
    lights: u32,
    out: &Path,
) -> Result<SettingResult> {
    let t0 = Instant::now();
    let mut scene = scene.clone();
    scene.light.la = reference.true_la[k].map(|x| x as f32);
    scene.light.ld = reference.true_ld[k].map(|x| x as f32);
    let spot = scene.object.with_context(|| format!("scene {} has no [object] spot", scene.name))?;
    let settings = InsertSettings {
        config: RenderConfig {
            width: s.width,
            height: s.height,
            shadow_res: s.shadow_res,
            ref_shadow_res: s.shadow_res,
            batch_layers: 32,
            ..Default::default()
        },
        lights,
        ref_lights: s.ref_lights,
        object: ObjectKind::Sphere,
        at: spot.position,
        radius: spot.radius,
        albedo: [0.8; 3],
        estimate: Default::default(),
    };
    let res = sunsky_render::insert::run(core, &scene, &settings, &mut |_| {})
        .with_context(|| format!("{} on {}, setting {}", p.name(), scene.name, k + 1))?;
    let rel = format!("{}/{}/setting{}_n{lights}", p.name(), scene.name, k + 1);
    let files = res.write(&sunsky_io::output::join_inside(out, &rel)?)?;
    let compare = files.iter().find(|f| f.ends_with("compare.png")).context("compare.png written")?;
    let compare_png = compare.strip_prefix(out).unwrap_or(compare).display().to_string();
    let m = &res.metrics;
    let thesis = thesis_scene_name(&scene.name).and_then(|t| reference.thesis_estimated.get(t));
    let (tl, tla, tld) = (to3(scene.light.la), m.estimate.la, m.estimate.ld);
    let td = to3(scene.light.ld);
    Ok(SettingResult {
        protocol: p,
        scene: scene.name.clone(),
        setting: k + 1,
        lights,
        true_la: tl,
        true_ld: td,
        sunsky_la: tla,
        sunsky_ld: tld,
        thesis_la: thesis.map(|t| t.la[k]),
        thesis_ld: thesis.map(|t| t.ld[k]),
        sunsky_err_la: rel_err(tla, tl),
        sunsky_err_ld: rel_err(tld, td),
        thesis_err_la: thesis.map(|t| rel_err(t.la[k], tl)),
        thesis_err_ld: thesis.map(|t| rel_err(t.ld[k], td)),
        psnr_object_shadow_db: m.psnr_db.object_and_shadow,
        thesis_psnr_object_shadow_db: m.psnr_db_thesis_model.object_and_shadow,
        compare_png,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

fn day_cycle(
    core: &Arc<VulkanCore>,
    s: &EvalSettings,
    thesis: &ThesisProtocols,
    scene: &Scene,
    lights: u32,
    progress: &mut dyn FnMut(u64),
) -> Result<DayCycleResult> {
    let t0 = Instant::now();
    let d = &thesis.day_cycle;
    let cycle = thesis_day_cycle(thesis, s.day_frames);
    let spot = scene.object.with_context(|| format!("scene {} has no [object] spot", scene.name))?;
    let object = InsertObject { mesh: object_mesh(&ObjectKind::Sphere, spot.position, spot.radius)?, albedo: [0.8; 3] };
    let warm = 4u32;
    let settings = LoopSettings {
        config: RenderConfig {
            width: s.width,
            height: s.height,
            shadow_res: s.shadow_res,
            ref_shadow_res: s.shadow_res,
            ..Default::default()
        },
        lights,
        ref_lights: s.ref_lights,
        cycle,
        // Every frame's capture is estimated: the chart has no gaps from skipped captures.
        policy: CapturePolicy::Wait,
        warmup_frames: warm,
        history: s.day_frames as usize,
        ..Default::default()
    };
    let mut lp = FrameLoop::new(core.clone(), scene.clone(), object, settings)
        .with_context(|| format!("day cycle on {}", scene.name))?;
    let report = lp.run((s.day_frames - warm) as u64, 1, None, &mut |f| progress(f + warm as u64))?;
    let hist = lp.history();
    let frames: Vec<u64> = hist.iter().map(|e| e.frame).collect();
    let truth: Vec<_> = frames.iter().map(|&f| lp.light_of(f)).collect();
    drop(lp);
    let true_la: Vec<Rgb> = truth.iter().map(|l| to3(l.light.la)).collect();
    let true_ld: Vec<Rgb> = truth.iter().map(|l| to3(l.light.ld)).collect();
    let sunsky_la: Vec<Rgb> = hist.iter().map(|e| e.light.la).collect();
    let sunsky_ld: Vec<Rgb> = hist.iter().map(|e| e.light.ld).collect();
    let spread = |v: &[Rgb]| -> Rgb {
        std::array::from_fn(|k| {
            let it = v.iter().map(|x| x[k]).filter(|x| x.is_finite());
            it.clone().fold(f64::MIN, f64::max) - it.fold(f64::MAX, f64::min)
        })
    };
    let mm = thesis_scene_name(&scene.name).and_then(|t| d.thesis_estimated_min_max.get(t)).cloned();
    let sub = |a: Rgb, b: Rgb| -> Rgb { std::array::from_fn(|k| a[k] - b[k]) };
    let errs = |e: &[Rgb], t: &[Rgb]| Stat::of(e.iter().zip(t).flat_map(|(e, t)| rel_err(*e, *t)));
    Ok(DayCycleResult {
        scene: scene.name.clone(),
        lights,
        captures: report.captures_done + (warm as u64),
        estimates: hist.len() as u64,
        superseded: report.captures_superseded,
        spread_la: Spread {
            sunsky: spread(&sunsky_la),
            truth: spread(&true_la),
            thesis: mm.as_ref().map(|m| sub(m.la_max, m.la_min)),
        },
        spread_ld: Spread {
            sunsky: spread(&sunsky_ld),
            truth: spread(&true_ld),
            thesis: mm.as_ref().map(|m| sub(m.ld_max, m.ld_min)),
        },
        thesis_min_max: mm,
        err_la: errs(&sunsky_la, &true_la),
        err_ld: errs(&sunsky_ld, &true_ld),
        frames,
        sunsky_la,
        sunsky_ld,
        true_la,
        true_ld,
        fps: report.fps,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

fn summarise(s: &EvalSettings, st: &[SettingResult], dc: &[DayCycleResult]) -> Vec<SummaryRow> {
    let mut rows = vec![];
    for &p in &s.protocols {
        for &n in &s.lights {
            if p == Protocol::DayCycle {
                let runs: Vec<&DayCycleResult> = dc.iter().filter(|r| r.lights == n).collect();
                if runs.is_empty() {
                    continue;
                }
                let all = |f: fn(&DayCycleResult) -> (&[Rgb], &[Rgb])| {
                    Stat::of(runs.iter().flat_map(|r| {
                        let (e, t) = f(r);
                        e.iter().zip(t).flat_map(|(e, t)| rel_err(*e, *t)).collect::<Vec<_>>()
                    }))
                };
                // The thesis published only each day's min and max: compare those with the true ones.
                let thesis = |la: bool| -> Option<Stat> {
                    let v: Vec<f64> = runs
                        .iter()
                        .filter_map(|r| {
                            let m = r.thesis_min_max.as_ref()?;
                            let t = if la { &r.true_la } else { &r.true_ld };
                            let tmin: Rgb = std::array::from_fn(|k| t.iter().map(|x| x[k]).fold(f64::MAX, f64::min));
                            let tmax: Rgb = std::array::from_fn(|k| t.iter().map(|x| x[k]).fold(f64::MIN, f64::max));
                            let (emin, emax) = if la { (m.la_min, m.la_max) } else { (m.ld_min, m.ld_max) };
                            Some([rel_err(emin, tmin), rel_err(emax, tmax)].concat())
                        })
                        .flatten()
                        .collect();
                    (!v.is_empty()).then(|| Stat::of(v))
                };
                rows.push(SummaryRow {
                    protocol: p,
                    lights: n,
                    sunsky_la: all(|r| (&r.sunsky_la, &r.true_la)),
                    sunsky_ld: all(|r| (&r.sunsky_ld, &r.true_ld)),
                    thesis_la: thesis(true),
                    thesis_ld: thesis(false),
                });
            } else {
                let runs: Vec<&SettingResult> = st.iter().filter(|r| r.protocol == p && r.lights == n).collect();
                if runs.is_empty() {
                    continue;
                }
                let thesis = |f: fn(&SettingResult) -> Option<Rgb>| -> Option<Stat> {
                    let v: Vec<f64> = runs.iter().filter_map(|r| f(r)).flatten().collect();
                    (!v.is_empty()).then(|| Stat::of(v))
                };
                rows.push(SummaryRow {
                    protocol: p,
                    lights: n,
                    sunsky_la: Stat::of(runs.iter().flat_map(|r| r.sunsky_err_la)),
                    sunsky_ld: Stat::of(runs.iter().flat_map(|r| r.sunsky_err_ld)),
                    thesis_la: thesis(|r| r.thesis_err_la),
                    thesis_ld: thesis(|r| r.thesis_err_ld),
                });
            }
        }
    }
    rows
}
