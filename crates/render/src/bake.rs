//! The twin bake: what a digital view (`photo::digital_view`) renders that depends on the twin and
//! its camera alone, kept in a cache (`sunsky_io::bake_cache`) so that another photo of the
//! same twin, or another sun, costs only what changed.
//!
//! A digital view is split in two parts, both at the footprint's samples (before the box
//! average, which runs on every call):
//! - `ViewBake`, the twin's: the G-buffer (albedo, normal, depth, position), the sky
//!   visibility `c` (with a shaped sky, each channel's difference to it) and the sky columns
//!   of each bounce order (`b_sky`). Keyed by the twin as loaded, the camera, the sizes,
//!   every render setting, the shaders and the device; under a shaped sky the sun too (the
//!   sky's shape follows the sun);
//! - `SunParts`, the sun's: the sun shadow `s` and the sun columns of each order (`b_sun`),
//!   keyed by the view's key and the sun's direction.
//!
//! A cold call renders both and writes both; a call with the view's entry renders only a
//! frame without sky visibility (the G-buffer and `s`) and the bounce light, and uses the
//! entry's `c` and `b_sky`; a call with both renders nothing. Whichever way, the same arrays
//! go into the same average, so a hit gives the cold run's bits (the harness checks it).
//! Keys hold floats by their bits: nothing near-equal is ever taken for equal.

use crate::timings::ms_since;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use sunsky_gpu::vk::VulkanCore;
use sunsky_io::bake_cache::{self, Arrays, Entry, KeyHasher};
use sunsky_io::capture::CaptureMeta;
use sunsky_io::scene::Scene;
use sunsky_model::sky::SkyModel;

/// What happened to one entry (reported in the photo JSON's `cache`).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct BakeEvent {
    /// "view" (`ViewBake`) or "sun" (`SunParts`).
    pub entry: &'static str,
    /// The key's first 16 hex digits (the file is `<key>.bake` in the cache).
    pub key: String,
    /// "hit", "miss" (rendered, then written), or "corrupt" (detected, rendered and written again).
    pub outcome: &'static str,
    /// Why it was corrupt, or why it could not be written.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
    pub bytes: u64,
    /// Time reading (hit) or writing (miss) it, ms.
    pub ms: f64,
}

/// Where bakes are kept (a folder, and the last twin parts of this process in memory, so that
/// many photos in one run render the twin's part once even without a folder), and what happened
/// to them. Clones share the log and the memory.
#[derive(Clone)]
pub struct BakeCache {
    dir: Option<PathBuf>,
    log: Arc<Mutex<Vec<BakeEvent>>>,
    /// Entries kept in memory (`remembering`): many photos in one run.
    keep: bool,
    memory: Arc<Mutex<Vec<Remembered>>>,
}

/// An entry kept in memory, by its key.
type Remembered = (String, Arc<Entry>);

/// Entries kept in memory: the twin's and the sun's parts of the estimate's view and of the
/// coarse check's, of a sky or two.
const IN_MEMORY: usize = 8;

impl std::fmt::Debug for BakeCache {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.dir {
            Some(d) => write!(f, "BakeCache({})", d.display()),
            None => write!(f, "BakeCache(in memory)"),
        }
    }
}

impl PartialEq for BakeCache {
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.log, &other.log)
    }
}

impl BakeCache {
    /// A cache in `dir`.
    pub fn new(dir: impl Into<PathBuf>) -> BakeCache {
        BakeCache { dir: Some(dir.into()), log: Arc::default(), keep: false, memory: Arc::default() }
    }

    /// A cache in memory only (`--no-cache` with many photos: nothing is written).
    pub fn in_memory() -> BakeCache {
        BakeCache { dir: None, log: Arc::default(), keep: true, memory: Arc::default() }
    }

    /// This cache, its entries kept in memory too (the newest `IN_MEMORY`, the sun's parts
    /// dropped before the twin's): many photos in one run read no file twice. One photo need
    /// not hold them (an entry at 320x240 is 50-100 MiB).
    pub fn remembering(mut self) -> BakeCache {
        self.keep = true;
        self
    }

    pub fn dir(&self) -> Option<&Path> {
        self.dir.as_deref()
    }

    /// Every entry looked up so far, in order.
    pub fn events(&self) -> Vec<BakeEvent> {
        self.log.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }

    /// The entries looked up from the `from`-th on (`events().len()` before a request: its own).
    pub fn events_since(&self, from: usize) -> Vec<BakeEvent> {
        self.log.lock().unwrap_or_else(|p| p.into_inner()).get(from..).map_or(vec![], <[_]>::to_vec)
    }

    fn note(&self, e: BakeEvent) {
        self.log.lock().unwrap_or_else(|p| p.into_inner()).push(e);
    }

    /// The entry of `key`, logged as a hit; None (logged as a miss, or as corrupt with why)
    /// where there is none to use.
    fn load(&self, which: &'static str, key: &str) -> Option<Entry> {
        let t0 = std::time::Instant::now();
        // Keys are `KeyHasher`'s 64 hex digits.
        let short = key.get(..16).unwrap_or(key).to_string();
        let kept = {
            // A hit is the newest: it goes last in line to be dropped.
            let mut m = self.memory.lock().unwrap_or_else(|p| p.into_inner());
            let name = format!("{which}:{key}");
            m.iter().position(|(k, _)| *k == name).map(|i| {
                let e = m.remove(i);
                m.push(e.clone());
                e.1
            })
        };
        if let Some(e) = kept {
            let bytes = e.arrays.0.iter().map(|(_, v)| 4 * v.len() as u64).sum();
            let note = Some("in memory (this run)".to_string());
            let e = (*e).clone();
            self.note(BakeEvent { entry: which, key: short, outcome: "hit", note, bytes, ms: ms_since(t0) });
            return Some(e);
        }
        let Some(dir) = &self.dir else {
            self.note(BakeEvent { entry: which, key: short, outcome: "miss", note: None, bytes: 0, ms: 0.0 });
            return None;
        };
        match bake_cache::read_entry(dir, key) {
            Ok(Some(e)) => {
                let bytes = e.arrays.0.iter().map(|(_, v)| 4 * v.len() as u64).sum();
                self.note(BakeEvent { entry: which, key: short, outcome: "hit", note: None, bytes, ms: ms_since(t0) });
                Some(e)
            }
            Ok(None) => {
                self.note(BakeEvent { entry: which, key: short, outcome: "miss", note: None, bytes: 0, ms: 0.0 });
                None
            }
            Err(err) => {
                let outcome = match err {
                    bake_cache::CacheError::Corrupt { .. } => "corrupt",
                    bake_cache::CacheError::Io { .. } => "unreadable",
                };
                let note = Some(err.to_string());
                self.note(BakeEvent { entry: which, key: short, outcome, note, bytes: 0, ms: 0.0 });
                None
            }
        }
    }

    /// Keeps an entry in memory when this cache remembers (the newest `IN_MEMORY`; a sun's part
    /// goes before any twin's part: a new sun costs the sun's part, a lost twin's part all).
    fn remember(&self, which: &'static str, key: &str, entry: &Entry) {
        if !self.keep {
            return;
        }
        let mut m = self.memory.lock().unwrap_or_else(|p| p.into_inner());
        let name = format!("{which}:{key}");
        m.retain(|(k, _)| *k != name);
        m.push((name, Arc::new(entry.clone())));
        while m.len() > IN_MEMORY {
            let i = m.iter().position(|(k, _)| k.starts_with("sun:")).unwrap_or(0);
            m.remove(i);
        }
    }

    /// The sun's part was not looked up (the twin's part missed): logged as the miss it is, so
    /// that its write is reported on this lookup, not an earlier one of the same key.
    pub fn skip_sun(&self, k: &BakeKeys) {
        let short = k.sun.0[..16].to_string();
        let note = Some("not looked up: the twin's part missed".to_string());
        self.note(BakeEvent { entry: "sun", key: short, outcome: "miss", note, bytes: 0, ms: 0.0 });
    }

    /// Writes `entry` under `key`; a failure to write is logged (the result is right anyway).
    fn store(&self, which: &'static str, key: &str, described: Vec<String>, entry: &Entry) {
        let t0 = std::time::Instant::now();
        self.remember(which, key, entry);
        let Some(dir) = &self.dir else { return };
        let written = bake_cache::write_entry(dir, key, described, entry).map(|(path, bytes)| {
            // The folder stays within its budget, this entry kept.
            (bytes, bake_cache::prune(dir, bake_cache::max_bytes(), &[path.as_path()]).len())
        });
        // The lookup this write follows (`load`, or `skip_sun`) logged it: its event gets the
        // write's size, time and any note.
        let mut log = self.log.lock().unwrap_or_else(|p| p.into_inner());
        let Some(ev) = log.iter_mut().rev().find(|e| e.entry == which && key.starts_with(&e.key)) else { return };
        match written {
            Ok((bytes, removed)) => {
                ev.bytes = bytes;
                if removed > 0 {
                    ev.note = Some(format!("{removed} older entries removed (SUNSKY_CACHE_MAX_MB)"));
                }
                ev.ms = ms_since(t0);
            }
            Err(e) => ev.note = Some(format!("not written: {e}")),
        }
    }
}

/// The twin's part of a digital view, at its samples (module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct ViewBake {
    /// Each sample's material label (`sunsky_model::materials`).
    pub material: Vec<u16>,
    pub albedo: Vec<[f32; 3]>,
    pub normal: Vec<[f32; 3]>,
    pub depth: Vec<f32>,
    pub position: Vec<[f32; 3]>,
    /// c (under a shaped sky green's, within [0, 1]: `model::channel_sky`).
    pub sky_visibility: Vec<f32>,
    /// Under a shaped sky: each channel's sky column beyond c.
    pub channel_sky: Option<Vec<[f32; 3]>>,
    /// b_sky of each order (element K' - 1: bounces 1 to K'), before the channels' shapes.
    pub bounce_sky: Vec<Vec<[f32; 3]>>,
}

/// The sun's part of a digital view, at its samples (module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct SunParts {
    pub sun_shadow: Vec<f32>,
    /// b_sun of each order.
    pub bounce_sun: Vec<Vec<[f32; 3]>>,
    /// The frame's capture.json (its sun, fidelity, scene name).
    pub meta: CaptureMeta,
}

fn flat3(v: &[[f32; 3]]) -> Vec<f32> {
    v.as_flattened().to_vec()
}

fn unflat3(v: Vec<f32>, n: usize) -> Option<Vec<[f32; 3]>> {
    (v.len() == 3 * n).then(|| v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect())
}

impl ViewBake {
    fn to_entry(&self) -> Entry {
        let mut a = Arrays::default();
        a.push("albedo", flat3(&self.albedo));
        // Labels below 2^16 are exact in f32.
        a.push("material", self.material.iter().map(|&m| m as f32).collect());
        a.push("normal", flat3(&self.normal));
        a.push("depth", self.depth.clone());
        a.push("position", flat3(&self.position));
        a.push("sky_visibility", self.sky_visibility.clone());
        if let Some(c) = &self.channel_sky {
            a.push("channel_sky", flat3(c));
        }
        for (k, o) in self.bounce_sky.iter().enumerate() {
            a.push(&format!("bounce_sky_{}", k + 1), flat3(o));
        }
        let meta = serde_json::json!({ "samples": self.depth.len(), "orders": self.bounce_sky.len() });
        Entry { meta, arrays: a }
    }

    /// The bake of an entry with `n` samples and `orders` orders; None where it is not one.
    fn from_entry(e: Entry, n: usize, orders: usize, shaped: bool) -> Option<ViewBake> {
        let mut a = e.arrays;
        let mut v3 = |name: &str| a.take(name).and_then(|v| unflat3(v, n));
        let (albedo, normal, position) = (v3("albedo")?, v3("normal")?, v3("position")?);
        let channel_sky = if shaped { Some(v3("channel_sky")?) } else { None };
        let bounce_sky = (1..=orders).map(|k| v3(&format!("bounce_sky_{k}"))).collect::<Option<Vec<_>>>()?;
        let depth = a.take("depth").filter(|v| v.len() == n)?;
        let sky_visibility = a.take("sky_visibility").filter(|v| v.len() == n)?;
        let material = a.take("material").filter(|v| v.len() == n)?.into_iter().map(|m| m as u16).collect();
        Some(ViewBake { material, albedo, normal, depth, position, sky_visibility, channel_sky, bounce_sky })
    }
}

impl SunParts {
    fn to_entry(&self) -> Entry {
        let mut a = Arrays::default();
        a.push("sun_shadow", self.sun_shadow.clone());
        for (k, o) in self.bounce_sun.iter().enumerate() {
            a.push(&format!("bounce_sun_{}", k + 1), flat3(o));
        }
        Entry { meta: serde_json::to_value(&self.meta).expect("capture metadata serialises"), arrays: a }
    }

    fn from_entry(e: Entry, n: usize, orders: usize) -> Option<SunParts> {
        let meta: CaptureMeta = serde_json::from_value(e.meta).ok()?;
        let mut a = e.arrays;
        let sun_shadow = a.take("sun_shadow").filter(|v| v.len() == n)?;
        let bounce_sun = (1..=orders)
            .map(|k| a.take(&format!("bounce_sun_{k}")).and_then(|v| unflat3(v, n)))
            .collect::<Option<Vec<_>>>()?;
        Some(SunParts { sun_shadow, bounce_sun, meta })
    }
}

/// What a digital view's bits depend on besides the twin and the device: its size at its
/// samples and every render setting (`photo::digital_view` fills it from its `RenderConfig`).
#[derive(Clone, Copy, Debug)]
pub struct ViewSettings {
    pub width: u32,
    pub height: u32,
    pub footprint: u32,
    pub lights: u32,
    pub shadow_res: u32,
    pub ref_shadow_res: u32,
    pub batch_layers: u32,
    pub shadow_bias: f32,
    /// The bounce light's directions, map resolution and orders (None: none).
    pub bounce: Option<(u32, u32, u32)>,
    /// The sun visibility by shadow rays (`SunVisibility::Rays`), not the shadow map: the sun
    /// part's key only.
    pub sun_rays: bool,
    /// The bounce maps' surfels' sun visibility by shadow rays (`BounceConfig::sun_visibility`):
    /// the sun part's key only (the sky's bounce light does not depend on it).
    pub surfel_sun_rays: bool,
}

/// The keys of one digital view's two entries.
pub struct BakeKeys {
    view: (String, Vec<String>),
    sun: (String, Vec<String>),
    samples: usize,
    orders: usize,
    shaped: bool,
}

/// Everything the views' bits depend on (module docs).
pub fn keys(core: &VulkanCore, scene: &Scene, v: &ViewSettings) -> BakeKeys {
    keys_for_skies(core, scene, v, &[scene.sky]).pop().expect("one sky, one key")
}

/// `keys` of `scene` under each of `skies` (`--sky auto`'s candidates): the twin, the device
/// and the settings, which all share, hashed once.
pub fn keys_for_skies(core: &VulkanCore, scene: &Scene, v: &ViewSettings, skies: &[SkyModel]) -> Vec<BakeKeys> {
    let mut k = KeyHasher::new();
    k.str("entry", "digital view");
    k.str("sunsky", env!("CARGO_PKG_VERSION"));
    // Every source the bits can depend on (build.rs): a development build that changes the
    // model, a pass or a shader never reads another build's entries.
    k.str("sources", env!("SUNSKY_SOURCE_HASH"));
    // A run with a synchronisation canary (`passes::sync`) renders wrong bits on purpose.
    if let Ok(canary) = std::env::var("SUNSKY_SYNC_CANARY") {
        k.str("sync_canary", &canary);
    }
    let mut shaders = KeyHasher::new();
    for (name, spv) in sunsky_gpu::shaders::ALL {
        shaders.bytes(name, spv);
    }
    k.str("shaders", &shaders.finish().0[..32]);
    k.str("device", &core.device_name);
    k.u32("driver", core.driver_version);
    k.u32("api", core.api_version);
    k.scene(scene);
    k.str("scene_name", &scene.name);
    for (label, x) in [
        ("width", v.width),
        ("height", v.height),
        ("footprint", v.footprint),
        ("lights", v.lights),
        ("shadow_res", v.shadow_res),
        ("ref_shadow_res", v.ref_shadow_res),
        ("batch_layers", v.batch_layers),
    ] {
        k.u32(label, x);
    }
    k.f32s("shadow_bias", &[v.shadow_bias]);
    match v.bounce {
        Some((directions, res, bounces)) => {
            k.u32("bounce_directions", directions);
            k.u32("bounce_res", res);
            k.u32("bounces", bounces);
        }
        None => k.str("bounce", "none"),
    }
    let sun = scene.sun_direction.normalize().to_array();
    skies
        .iter()
        .map(|sky| {
            let mut k = k.clone();
            k.str("sky", &format!("{sky:?}"));
            let shaped = *sky != SkyModel::Uniform;
            if shaped {
                // The shape follows the sun: c and b_sky are the sun's too.
                k.f32s("sky_sun", &sun);
            }
            let view = k.finish();
            let mut s = KeyHasher::new();
            s.str("entry", "sun parts");
            s.str("view", &view.0);
            s.f32s("sun", &sun);
            if v.sun_rays {
                s.str("sun_visibility", "rays");
            }
            if v.surfel_sun_rays {
                s.str("surfel_sun_visibility", "rays");
            }
            BakeKeys {
                sun: s.finish(),
                view,
                samples: (v.width * v.height) as usize,
                orders: v.bounce.map_or(0, |b| b.2 as usize),
                shaped,
            }
        })
        .collect()
}

impl BakeCache {
    pub fn load_view(&self, k: &BakeKeys) -> Option<ViewBake> {
        let e = self.load("view", &k.view.0)?;
        let bake = ViewBake::from_entry(e, k.samples, k.orders, k.shaped);
        if bake.is_none() {
            self.mark_corrupt("view", "its arrays are not this view's");
        }
        bake
    }

    pub fn load_sun(&self, k: &BakeKeys) -> Option<SunParts> {
        let e = self.load("sun", &k.sun.0)?;
        let parts = SunParts::from_entry(e, k.samples, k.orders);
        if parts.is_none() {
            self.mark_corrupt("sun", "its arrays are not this view's");
        }
        parts
    }

    /// The last hit of `which` was unusable after all: corrupt (it is rebuilt).
    fn mark_corrupt(&self, which: &'static str, why: &str) {
        let mut log = self.log.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(e) = log.iter_mut().rev().find(|e| e.entry == which) {
            e.outcome = "corrupt";
            e.note = Some(why.into());
        }
    }

    pub fn store_view(&self, k: &BakeKeys, bake: &ViewBake) {
        self.store("view", &k.view.0, k.view.1.clone(), &bake.to_entry());
    }

    pub fn store_sun(&self, k: &BakeKeys, parts: &SunParts) {
        self.store("sun", &k.sun.0, k.sun.1.clone(), &parts.to_entry());
    }
}
