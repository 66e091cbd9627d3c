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
    /// The file is there but cannot be read or written (permissions, a folder where the
    /// file goes, a full disk): not corrupt, and not used.
    #[error("the twin-bake cache entry {path} cannot be read or written: {source}")]
    Io { path: PathBuf, source: std::io::Error },
}

/// Every mesh's vertices, indices and material into `h`, each length-prefixed: the twin's
/// geometry, for keys (`KeyHasher::scene`) and for what is kept per twin in memory (photo
/// mode's BVH for shadow rays).
pub fn hash_meshes(h: &mut blake3::Hasher, scene: &Scene) {
    for m in &scene.meshes {
        h.update(&(m.vertices.len() as u64).to_le_bytes());
        h.update(bytemuck::cast_slice(&m.vertices));
        h.update(&(m.indices.len() as u64).to_le_bytes());
        h.update(bytemuck::cast_slice(&m.indices));
        h.update(&(m.material as u64).to_le_bytes());
    }
}

/// The key's material, hashed field by field (each labelled and length-prefixed, so two
/// different sequences of fields never hash alike). Cloned, a common prefix is hashed once
/// for several keys.
#[derive(Clone)]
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
        hash_meshes(&mut h, scene);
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
    /// What the caller keeps beside its arrays (e.g. the capture's metadata), as the JSON text
    /// it was written as: the checksum covers these bytes (a float re-printed after parsing
    /// need not be the same text).
    pub meta: String,
    /// Each array's name and length (f32s), in payload order.
    pub arrays: Vec<(String, u64)>,
    /// BLAKE3 of `meta`, the array list and the payload, hex.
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

/// BLAKE3 of an entry's meta text, its array list (names and lengths) and its payload bytes.
fn checksum<'a>(meta: &str, list: &[(String, u64)], payload: impl IntoIterator<Item = &'a [u8]>) -> String {
    let mut hasher = blake3::Hasher::new();
    hasher.update(&(meta.len() as u64).to_le_bytes());
    hasher.update(meta.as_bytes());
    for (name, n) in list {
        hasher.update(&(name.len() as u64).to_le_bytes());
        hasher.update(name.as_bytes());
        hasher.update(&n.to_le_bytes());
    }
    for bytes in payload {
        hasher.update(bytes);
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
    let meta = entry.meta.to_string();
    let list: Vec<(String, u64)> = arrays.0.iter().map(|(n, v)| (n.clone(), v.len() as u64)).collect();
    let payload = arrays.0.iter().map(|(_, v)| bytemuck::cast_slice::<f32, u8>(v));
    let checksum = checksum(&meta, &list, payload);
    let header = Header { format: FORMAT.into(), key: key.into(), described, meta, arrays: list, checksum };
    let json = serde_json::to_vec(&header).expect("a header serialises");
    let path = entry_path(dir, key);
    let write = || -> std::io::Result<u64> {
        // A temporary file of a unique name in the folder (two writers of one key never share
        // one), renamed over the entry: a reader sees the old entry or the new, never half.
        let tmp = tempfile::Builder::new().prefix(TMP_PREFIX).suffix(".tmp").tempfile_in(dir)?;
        let mut f = std::io::BufWriter::new(tmp);
        f.write_all(MAGIC)?;
        f.write_all(&(json.len() as u64).to_le_bytes())?;
        f.write_all(&json)?;
        let mut bytes = (MAGIC.len() + 8 + json.len()) as u64;
        for (_, v) in &arrays.0 {
            // The bits as they are in memory: f32 little-endian on every target sunsky builds for.
            f.write_all(bytemuck::cast_slice(v))?;
            bytes += 4 * v.len() as u64;
        }
        let tmp = f.into_inner().map_err(|e| e.into_error())?;
        tmp.as_file().sync_all()?;
        tmp.persist(&path).map_err(|e| e.error)?;
        Ok(bytes)
    };
    let bytes = write().map_err(|e| CacheError::Io { path: path.clone(), source: e })?;
    Ok((path, bytes))
}

/// The folder's byte budget: `SUNSKY_CACHE_MAX_MB` (MiB), else 2 GiB.
pub fn max_bytes() -> u64 {
    let mb = std::env::var("SUNSKY_CACHE_MAX_MB").ok().and_then(|v| v.trim().parse::<u64>().ok()).unwrap_or(2048);
    mb.saturating_mul(1 << 20)
}

/// Temporary files of writes under way (`write_entry`): `.sunsky-bake-*.tmp`.
const TMP_PREFIX: &str = ".sunsky-bake-";

/// A temporary file this old was left by a write that never finished (a crash).
const STALE_TMP: std::time::Duration = std::time::Duration::from_secs(3600);

/// Removes the least recently used entries (by modification time: a hit touches its entry)
/// until the folder's entries take at most `max_bytes`, never `keep`, and the temporary files
/// of writes that never finished (over an hour old). Only files named as this module names
/// them (`<64 hex digits>.bake`, `.sunsky-bake-*.tmp`) are touched. Returns the files removed.
/// Errors removing one are skipped (another process may hold or have removed it).
pub fn prune(dir: &Path, max_bytes: u64, keep: &[&Path]) -> Vec<PathBuf> {
    let Ok(rd) = std::fs::read_dir(dir) else { return vec![] };
    let paths: Vec<PathBuf> = rd.filter_map(|e| e.ok()).map(|e| e.path()).collect();
    let mut removed = vec![];
    let now = std::time::SystemTime::now();
    for p in paths.iter().filter(|p| is_named(p, TMP_PREFIX, ".tmp")) {
        let old = std::fs::metadata(p)
            .and_then(|m| m.modified())
            .is_ok_and(|t| now.duration_since(t).is_ok_and(|age| age > STALE_TMP));
        if old && std::fs::remove_file(p).is_ok() {
            removed.push(p.clone());
        }
    }
    let mut entries: Vec<(std::time::SystemTime, u64, PathBuf)> = paths
        .into_iter()
        .filter(|p| is_entry_name(p))
        .filter_map(|p| {
            let m = std::fs::metadata(&p).ok()?;
            Some((m.modified().ok()?, m.len(), p))
        })
        .collect();
    let mut total: u64 = entries.iter().map(|e| e.1).sum();
    entries.sort();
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

fn is_named(p: &Path, prefix: &str, suffix: &str) -> bool {
    p.file_name().and_then(|n| n.to_str()).is_some_and(|n| n.starts_with(prefix) && n.ends_with(suffix))
}

/// `<64 hex digits>.bake`: an entry's name (`entry_path` of a `KeyHasher` key).
fn is_entry_name(p: &Path) -> bool {
    p.file_name()
        .and_then(|n| n.to_str())
        .and_then(|n| n.strip_suffix(".bake"))
        .is_some_and(|k| k.len() == 64 && k.bytes().all(|b| b.is_ascii_hexdigit()))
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
    let want = header.arrays.iter().try_fold(0u64, |t, (_, n)| n.checked_mul(4).and_then(|b| t.checked_add(b)));
    match want {
        Some(w) if w == payload.len() as u64 => {}
        _ => {
            let says = want.map_or("more than can be".to_string(), |w| w.to_string());
            return Err(corrupt(format!("{} payload bytes, its header says {says}", payload.len())));
        }
    }
    let sum = checksum(&header.meta, &header.arrays, [payload]);
    if sum != header.checksum {
        let said = header.checksum.get(..16).unwrap_or(&header.checksum);
        return Err(corrupt(format!("checksum {} where its header says {said}", &sum[..16])));
    }
    let meta: serde_json::Value =
        serde_json::from_str(&header.meta).map_err(|e| corrupt(format!("its metadata: {e}")))?;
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
    Ok(Some(Entry { meta, arrays }))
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
        // Floats whose shortest f64 text does not parse back to the same bits without
        // serde_json's float_roundtrip: the checksum covers the text as written.
        let meta = serde_json::json!({"width": 3, "sun": [0.912_068_5_f32, 0.1f32, -0.408_248_3_f32], "x": 0.9120685458183289f64});
        let entry = Entry { meta, arrays: a.clone() };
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

    /// Entries another program wrote: lengths that overflow, a short checksum, metadata that is
    /// not JSON. Each is `corrupt`, none panics.
    #[test]
    fn hostile_headers_are_corrupt_not_panics() {
        let dir = tempfile::tempdir().unwrap();
        let key = "a".repeat(64);
        let write = |header: serde_json::Value, payload: &[u8]| {
            let json = header.to_string();
            let mut raw = MAGIC.to_vec();
            raw.extend((json.len() as u64).to_le_bytes());
            raw.extend(json.as_bytes());
            raw.extend(payload);
            std::fs::write(entry_path(dir.path(), &key), raw).unwrap();
        };
        let header = |arrays: serde_json::Value, checksum: &str, meta: &str| serde_json::json!({"format": FORMAT, "key": key, "described": [], "meta": meta, "arrays": arrays, "checksum": checksum});
        let valid = checksum("{", &[("x".into(), 2)], [&[0u8; 8][..]]);
        for (h, why) in [
            (header(serde_json::json!([["x", u64::MAX / 2], ["y", u64::MAX / 2]]), "00", "null"), "payload bytes"),
            (header(serde_json::json!([["x", 2]]), "short", "null"), "checksum"),
            (header(serde_json::json!([["x", 2]]), &valid, "{"), "metadata"),
        ] {
            write(h, &[0u8; 8]);
            let e = read_entry(dir.path(), &key).unwrap_err();
            assert!(matches!(e, CacheError::Corrupt { .. }) && e.to_string().contains(why), "{e}");
        }
    }

    #[test]
    fn pruning_removes_the_least_recently_used_first() {
        let dir = tempfile::tempdir().unwrap();
        let mut a = Arrays::default();
        a.push("x", vec![0.0; 1000]);
        let e = Entry { meta: serde_json::Value::Null, arrays: a };
        let t0 = std::time::SystemTime::now();
        let mut paths = vec![];
        // Entry names: 64 hex digits (prune touches nothing else).
        let keys = ["0".repeat(64), "1".repeat(64), "2".repeat(64)];
        for (i, k) in keys.iter().enumerate() {
            let (p, _) = write_entry(dir.path(), k, vec![], &e).unwrap();
            let f = std::fs::File::options().append(true).open(&p).unwrap();
            f.set_modified(t0 - std::time::Duration::from_secs(100 - 10 * i as u64)).unwrap();
            paths.push(p);
        }
        // Reading "old" makes it the most recent: "mid" goes first.
        read_entry(dir.path(), &keys[0]).unwrap().unwrap();
        let one = std::fs::metadata(&paths[0]).unwrap().len();
        let removed = prune(dir.path(), 2 * one, &[]);
        assert_eq!(removed, vec![paths[1].clone()]);
        let removed = prune(dir.path(), 0, &[paths[0].as_path()]);
        assert_eq!(removed, vec![paths[2].clone()], "a kept entry stays whatever the budget");
        // Files it did not name are never removed; a temporary file an hour old is.
        let theirs = [dir.path().join("notes.bake"), dir.path().join("photo.exr")];
        theirs.iter().for_each(|p| std::fs::write(p, b"x").unwrap());
        let stale = dir.path().join(format!("{TMP_PREFIX}crashed.tmp"));
        std::fs::write(&stale, b"half").unwrap();
        let f = std::fs::File::options().append(true).open(&stale).unwrap();
        f.set_modified(t0 - std::time::Duration::from_secs(7200)).unwrap();
        let removed = prune(dir.path(), 0, &[]);
        assert!(removed.contains(&stale) && removed.contains(&paths[0]), "{removed:?}");
        assert!(theirs.iter().all(|p| p.exists()), "only the cache's own files are removed");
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
