//! The twin-bake cache's files (photo mode's `sunsky_render::bake`): one file per key, holding named
//! f32 arrays bit for bit, checked by a BLAKE3 checksum before anything in it is used.
//!
//! A key is a BLAKE3 hash (`KeyHasher`) of everything the bake's bits depend on: the twin as
//! loaded from its files (`KeyHasher::scene`), the camera, the sizes, every setting that
//! changes the render, the shaders and the device. An entry of another key is never read, so
//! a stale entry cannot be used: it is simply not found. A file that fails its checks
//! (truncated, a flipped bit, another format) is reported as `CacheError::Corrupt`; the caller
//! rebuilds it, never uses it.
//!
//! Layout of `<dir>/<key>.bake`: the line `sunsky-bake/1`, a little-endian u64 header length, a
//! JSON header (`Header`: the key, what it describes, each array's name and length, the
//! payload's checksum), then the arrays' f32s, little-endian, in the header's order. Written to a
//! temporary file in `dir` and renamed, so a reader never sees half an entry.

use crate::scene::Scene;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

pub const FORMAT: &str = "sunsky-bake/1";
const MAGIC: &[u8] = b"sunsky-bake/1\n";

#[derive(Debug, thiserror::Error)]
pub enum CacheError {
    #[error("the twin-bake cache entry {path} is corrupt ({why})")]
    Corrupt { path: PathBuf, why: String },
    #[error("the twin-bake cache {path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
}

/// The key's material, hashed field by field (each labelled and length-prefixed, so two
/// different sequences of fields never hash alike).
pub struct KeyHasher {
    hasher: blake3::Hasher,
    /// What went into the key, readable (kept in the entry's header, for people).
    described: Vec<String>,
}

impl Default for KeyHasher {
    fn default() -> Self {
        Self::new()
    }
}

impl KeyHasher {
    pub fn new() -> KeyHasher {
        let mut k = KeyHasher { hasher: blake3::Hasher::new(), described: vec![] };
        k.str("format", FORMAT);
        k
    }

    fn field(&mut self, label: &str, bytes: &[u8]) {
        self.hasher.update(&(label.len() as u64).to_le_bytes());
        self.hasher.update(label.as_bytes());
        self.hasher.update(&(bytes.len() as u64).to_le_bytes());
        self.hasher.update(bytes);
    }

    pub fn str(&mut self, label: &str, v: &str) {
        self.field(label, v.as_bytes());
        self.described.push(format!("{label}={v}"));
    }

    pub fn u32(&mut self, label: &str, v: u32) {
        self.field(label, &v.to_le_bytes());
        self.described.push(format!("{label}={v}"));
    }

    /// Floats by their bits (0.1 and 0.1 + 1 ulp are different keys).
    pub fn f32s(&mut self, label: &str, v: &[f32]) {
        self.field(label, bytemuck::cast_slice(v));
        self.described.push(format!("{label}={v:?}"));
    }

    /// Bytes too many to describe (a mesh, a texture): hashed, and described by their count.
    pub fn bytes(&mut self, label: &str, v: &[u8]) {
        self.field(label, v);
        self.described.push(format!("{label}=<{} bytes>", v.len()));
    }

    /// The twin as its files loaded: every mesh's vertices, indices and material, every
    /// material's colour and texture texels, and the camera. Not the scene's name, light,
    /// sun, sky or object spot: the caller adds what its bake depends on.
    pub fn scene(&mut self, scene: &Scene) {
        let mut h = blake3::Hasher::new();
        for m in &scene.meshes {
            h.update(&(m.vertices.len() as u64).to_le_bytes());
            h.update(bytemuck::cast_slice(&m.vertices));
            h.update(&(m.indices.len() as u64).to_le_bytes());
            h.update(bytemuck::cast_slice(&m.indices));
            h.update(&(m.material as u64).to_le_bytes());
        }
        for mat in &scene.materials {
            h.update(bytemuck::cast_slice(&mat.colour));
            match &mat.texture {
                Some(t) => {
                    h.update(&[1]);
                    h.update(&t.width.to_le_bytes());
                    h.update(&t.height.to_le_bytes());
                    h.update(&t.rgba8_srgb);
                }
                None => {
                    h.update(&[0]);
                }
            }
        }
        let twin = h.finalize();
        self.field("twin", twin.as_bytes());
        self.described.push(format!(
            "twin={} ({} meshes, {} materials)",
            &twin.to_hex()[..16],
            scene.meshes.len(),
            scene.materials.len()
        ));
        let c = &scene.camera;
        let cam = [c.position.to_array(), c.look_at.to_array(), c.up.to_array()].concat();
        self.f32s("camera", &[cam.as_slice(), &[c.fov_y_deg]].concat());
    }

    /// The key (64 hex digits) and what went into it.
    pub fn finish(self) -> (String, Vec<String>) {
        (self.hasher.finalize().to_hex().to_string(), self.described)
    }
}

/// An entry's header (the JSON after the magic line).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Header {
    pub format: String,
    pub key: String,
    /// What went into the key (`KeyHasher`), for people reading the cache.
    pub described: Vec<String>,
    /// What the caller keeps beside its arrays (e.g. the capture's metadata).
    pub meta: serde_json::Value,
    /// Each array's name and length (f32s), in payload order.
    pub arrays: Vec<(String, u64)>,
    /// BLAKE3 of `meta` (as compact JSON) and then the payload, hex.
    pub checksum: String,
}

/// The named arrays of one entry.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Arrays(pub Vec<(String, Vec<f32>)>);

/// What an entry holds: the caller's JSON and its arrays.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Entry {
    pub meta: serde_json::Value,
    pub arrays: Arrays,
}

fn checksum(meta: &serde_json::Value, arrays: &[&[f32]]) -> String {
    let mut hasher = blake3::Hasher::new();
    hasher.update(meta.to_string().as_bytes());
    for v in arrays {
        hasher.update(bytemuck::cast_slice(v));
    }
    hasher.finalize().to_hex().to_string()
}

impl Arrays {
    pub fn push(&mut self, name: &str, v: Vec<f32>) {
        self.0.push((name.to_string(), v));
    }

    /// Takes the array `name` out (None where absent).
    pub fn take(&mut self, name: &str) -> Option<Vec<f32>> {
        let i = self.0.iter().position(|(n, _)| n == name)?;
        Some(self.0.swap_remove(i).1)
    }
}

/// Where the cache lives unless `--cache` says: `$SUNSKY_CACHE_DIR`, else the user's cache
/// directory's `sunsky/bakes` (`~/.cache/sunsky/bakes` on Linux), else None.
pub fn default_dir() -> Option<PathBuf> {
    if let Some(d) = std::env::var_os("SUNSKY_CACHE_DIR").filter(|d| !d.is_empty()) {
        return Some(PathBuf::from(d));
    }
    dirs::cache_dir().map(|d| d.join("sunsky").join("bakes"))
}

/// The file of `key` in `dir`.
pub fn entry_path(dir: &Path, key: &str) -> PathBuf {
    dir.join(format!("{key}.bake"))
}

/// Writes the entry of `key` (atomically: a temporary file renamed), creating `dir`. Returns
/// its path and size in bytes.
pub fn write_entry(dir: &Path, key: &str, described: Vec<String>, entry: &Entry) -> Result<(PathBuf, u64), CacheError> {
    let arrays = &entry.arrays;
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| CacheError::Io { path, source }
    };
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let slices: Vec<&[f32]> = arrays.0.iter().map(|(_, v)| v.as_slice()).collect();
    let header = Header {
        format: FORMAT.into(),
        key: key.into(),
        described,
        meta: entry.meta.clone(),
        arrays: arrays.0.iter().map(|(n, v)| (n.clone(), v.len() as u64)).collect(),
        checksum: checksum(&entry.meta, &slices),
    };
    let json = serde_json::to_vec(&header).expect("a header serialises");
    let path = entry_path(dir, key);
    let tmp = dir.join(format!(".{key}.{}.tmp", std::process::id()));
    let write = || -> std::io::Result<u64> {
        let mut f = std::io::BufWriter::new(std::fs::File::create(&tmp)?);
        f.write_all(MAGIC)?;
        f.write_all(&(json.len() as u64).to_le_bytes())?;
        f.write_all(&json)?;
        let mut bytes = (MAGIC.len() + 8 + json.len()) as u64;
        for (_, v) in &arrays.0 {
            // The bits as they are in memory: f32 little-endian on every target sunsky builds for.
            f.write_all(bytemuck::cast_slice(v))?;
            bytes += 4 * v.len() as u64;
        }
        f.into_inner().map_err(|e| e.into_error())?.sync_all()?;
        std::fs::rename(&tmp, &path)?;
        Ok(bytes)
    };
    let bytes = write().map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        CacheError::Io { path: path.clone(), source: e }
    })?;
    Ok((path, bytes))
}

/// The folder's byte budget: `SUNSKY_CACHE_MAX_MB` (MiB), else 2 GiB.
pub fn max_bytes() -> u64 {
    let mb = std::env::var("SUNSKY_CACHE_MAX_MB").ok().and_then(|v| v.trim().parse::<u64>().ok()).unwrap_or(2048);
    mb.saturating_mul(1 << 20)
}

/// Removes the least recently used entries (by modification time: a hit touches its entry)
/// until the folder's `.bake` files take at most `max_bytes`, never `keep`. Returns the files
/// removed. Errors removing one are skipped (another process may hold or have removed it).
pub fn prune(dir: &Path, max_bytes: u64, keep: &[&Path]) -> Vec<PathBuf> {
    let Ok(rd) = std::fs::read_dir(dir) else { return vec![] };
    let mut entries: Vec<(std::time::SystemTime, u64, PathBuf)> = rd
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "bake"))
        .filter_map(|p| {
            let m = std::fs::metadata(&p).ok()?;
            Some((m.modified().ok()?, m.len(), p))
        })
        .collect();
    let mut total: u64 = entries.iter().map(|e| e.1).sum();
    entries.sort();
    let mut removed = vec![];
    for (_, len, p) in entries {
        if total <= max_bytes {
            break;
        }
        if keep.contains(&p.as_path()) {
            continue;
        }
        if std::fs::remove_file(&p).is_ok() {
            total -= len;
            removed.push(p);
        }
    }
    removed
}

/// The entry of `key` in `dir`: None where there is none; `CacheError::Corrupt` where the file
/// is there but fails a check (magic, header, key, sizes, checksum): never a partial entry.
pub fn read_entry(dir: &Path, key: &str) -> Result<Option<Entry>, CacheError> {
    let path = entry_path(dir, key);
    let bytes = match std::fs::read(&path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(source) => return Err(CacheError::Io { path, source }),
    };
    let corrupt = |why: String| CacheError::Corrupt { path: path.clone(), why };
    let rest = bytes.strip_prefix(MAGIC).ok_or_else(|| corrupt(format!("it does not start with {FORMAT}")))?;
    let (len, rest) = rest.split_at_checked(8).ok_or_else(|| corrupt("no header length".into()))?;
    let len = u64::from_le_bytes(len.try_into().expect("8 bytes")) as usize;
    let (json, payload) = rest.split_at_checked(len).ok_or_else(|| corrupt("its header is cut short".into()))?;
    let header: Header = serde_json::from_slice(json).map_err(|e| corrupt(format!("its header: {e}")))?;
    if header.format != FORMAT || header.key != key {
        return Err(corrupt(format!("its header names {} key {}", header.format, header.key)));
    }
    let want: u64 = header.arrays.iter().map(|(_, n)| 4 * n).sum();
    if want != payload.len() as u64 {
        return Err(corrupt(format!("{} payload bytes, its header says {want}", payload.len())));
    }
    let mut hasher = blake3::Hasher::new();
    hasher.update(header.meta.to_string().as_bytes());
    hasher.update(payload);
    let sum = hasher.finalize().to_hex().to_string();
    if sum != header.checksum {
        return Err(corrupt(format!("checksum {} where its header says {}", &sum[..16], &header.checksum[..16])));
    }
    let mut arrays = Arrays::default();
    let mut at = 0usize;
    for (name, n) in header.arrays {
        let end = at + 4 * n as usize;
        // Copied out: the file's bytes need not be aligned for f32.
        let v: Vec<f32> =
            payload[at..end].chunks_exact(4).map(|b| f32::from_le_bytes(b.try_into().expect("4 bytes"))).collect();
        arrays.push(&name, v);
        at = end;
    }
    // Used now: the last to go when the folder is pruned.
    if let Ok(f) = std::fs::File::options().append(true).open(&path) {
        let _ = f.set_modified(std::time::SystemTime::now());
    }
    Ok(Some(Entry { meta: header.meta, arrays }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn entries_read_back_bit_for_bit_and_corruption_is_caught() {
        let dir = tempfile::tempdir().unwrap();
        let mut a = Arrays::default();
        a.push("c", vec![0.1, f32::from_bits(1), -0.0, 1e30]);
        a.push("empty", vec![]);
        let entry = Entry { meta: serde_json::json!({"width": 3}), arrays: a.clone() };
        let (path, bytes) = write_entry(dir.path(), "k1", vec!["x=1".into()], &entry).unwrap();
        assert_eq!(std::fs::metadata(&path).unwrap().len(), bytes);
        let back = read_entry(dir.path(), "k1").unwrap().unwrap();
        assert_eq!(back.meta, entry.meta);
        let back = back.arrays;
        let bits = |a: &Arrays| {
            a.0.iter().map(|(n, v)| (n.clone(), v.iter().map(|x| x.to_bits()).collect::<Vec<_>>())).collect::<Vec<_>>()
        };
        assert_eq!(bits(&back), bits(&a));
        assert!(read_entry(dir.path(), "k2").unwrap().is_none(), "another key is not found");
        // A flipped bit in the payload, then a cut file: both corrupt, neither read.
        let mut raw = std::fs::read(&path).unwrap();
        let last = raw.len() - 1;
        raw[last] ^= 1;
        std::fs::write(&path, &raw).unwrap();
        let e = read_entry(dir.path(), "k1").unwrap_err().to_string();
        assert!(e.contains("corrupt") && e.contains("checksum"), "{e}");
        std::fs::write(&path, &raw[..raw.len() - 4]).unwrap();
        let e = read_entry(dir.path(), "k1").unwrap_err().to_string();
        assert!(e.contains("payload bytes"), "{e}");
    }

    #[test]
    fn pruning_removes_the_least_recently_used_first() {
        let dir = tempfile::tempdir().unwrap();
        let mut a = Arrays::default();
        a.push("x", vec![0.0; 1000]);
        let e = Entry { meta: serde_json::Value::Null, arrays: a };
        let t0 = std::time::SystemTime::now();
        let mut paths = vec![];
        for (i, k) in ["old", "mid", "new"].iter().enumerate() {
            let (p, _) = write_entry(dir.path(), k, vec![], &e).unwrap();
            let f = std::fs::File::options().append(true).open(&p).unwrap();
            f.set_modified(t0 - std::time::Duration::from_secs(100 - 10 * i as u64)).unwrap();
            paths.push(p);
        }
        // Reading "old" makes it the most recent: "mid" goes first.
        read_entry(dir.path(), "old").unwrap().unwrap();
        let one = std::fs::metadata(&paths[0]).unwrap().len();
        let removed = prune(dir.path(), 2 * one, &[]);
        assert_eq!(removed, vec![paths[1].clone()]);
        let removed = prune(dir.path(), 0, &[paths[0].as_path()]);
        assert_eq!(removed, vec![paths[2].clone()], "a kept entry stays whatever the budget");
    }

    #[test]
    fn keys_differ_by_any_field() {
        let key = |f: &dyn Fn(&mut KeyHasher)| {
            let mut k = KeyHasher::new();
            f(&mut k);
            k.finish().0
        };
        let a = key(&|k| k.u32("lights", 256));
        assert_eq!(a, key(&|k| k.u32("lights", 256)));
        assert_ne!(a, key(&|k| k.u32("lights", 257)));
        assert_ne!(a, key(&|k| k.u32("light", 256)), "the label is part of the key");
        assert_ne!(key(&|k| k.f32s("sun", &[0.1])), key(&|k| k.f32s("sun", &[f32::from_bits(0.1f32.to_bits() + 1)])));
    }
}
