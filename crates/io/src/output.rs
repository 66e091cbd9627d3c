//! Files in and out: outputs never half-written and never outside `--out`, inputs read only
//! when they are regular files of a bounded size (docs/hardening.md, docs/capture-format.md
//! "Atomic output").
//!
//! Every file sunsky writes is encoded in memory, written to a new hidden temporary file in the
//! same folder (`.partial-PID-N-NAME`, opened with `create_new`, so a planted file or symlink
//! of that name is an error, not a way out of the folder) and renamed over its name: a kill, a
//! full disk or a failed step leaves the old file or none, never a mix. Names that come from
//! inputs (a scene's `name`) join the output folder through [`join_inside`].

use anyhow::{bail, Context, Result};
use std::cell::Cell;
use std::io::{Read, Write};
use std::path::{Component, Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// A new temporary sibling of `path`: unique within this process, and created here.
fn create_partial(path: &Path) -> std::io::Result<(PathBuf, std::fs::File)> {
    static NEXT: AtomicU64 = AtomicU64::new(0);
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let n = NEXT.fetch_add(1, Ordering::Relaxed);
    let tmp = path.with_file_name(format!(".partial-{}-{n}-{name}", std::process::id()));
    let file = std::fs::OpenOptions::new().write(true).create_new(true).open(&tmp)?;
    Ok((tmp, file))
}

/// Writes `bytes` to `path` atomically: a new temporary sibling, then a rename over `path`. On
/// an error the temporary file is removed and `path` is left as it was.
pub fn write_file(path: &Path, bytes: impl AsRef<[u8]>) -> std::io::Result<()> {
    let (tmp, mut file) = create_partial(path)?;
    // No fsync: the promise is about kills, errors and full disks, not power loss.
    let done = file.write_all(bytes.as_ref()).and_then(|()| {
        drop(file);
        std::fs::rename(&tmp, path)
    });
    if done.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    done
}

/// [`write_file`] with the path named in the error.
pub fn write_file_named(path: &Path, bytes: impl AsRef<[u8]>) -> Result<()> {
    write_file(path, bytes).with_context(|| format!("writing {}", path.display()))
}

/// An 8-bit RGB (or RGBA) image encoded as PNG in memory.
pub fn png_bytes(w: u32, h: u32, pixels: &[u8], colour: image::ExtendedColorType) -> image::ImageResult<Vec<u8>> {
    let mut out = std::io::Cursor::new(Vec::new());
    image::write_buffer_with_format(&mut out, pixels, w, h, colour, image::ImageFormat::Png)?;
    Ok(out.into_inner())
}

/// Writes an 8-bit RGB image as a PNG file, atomically.
pub fn write_png(path: &Path, w: u32, h: u32, rgb: &[u8]) -> Result<()> {
    let bytes =
        png_bytes(w, h, rgb, image::ExtendedColorType::Rgb8).with_context(|| format!("encoding {}", path.display()))?;
    write_file_named(path, bytes)
}

/// Creates the output folder `dir` (and its parents), or says plainly why it cannot be one (the
/// caller names the folder: `--out DIR`, or the path).
pub fn create_dir(dir: &Path) -> Result<()> {
    if dir.exists() && !dir.is_dir() {
        bail!("exists and is not a folder");
    }
    std::fs::create_dir_all(dir).context("cannot create the folder")
}

/// Before any work: `out` (named by `flag`) is a folder sunsky can write (made if missing: a
/// read-only one was found only after the render), and none of the files it will write there
/// (`names`, relative to `out`) is one of `inputs` (each with its flag): not the same file, by
/// device and inode, which the same path, a hard link and a symlink at the output's name all
/// share (canonical paths where there are no inodes). Writing
/// `--out DIR` over `--photo DIR/composite.exr` would lose the photo, and a rerun would
/// composite into a composite.
pub fn check_outputs(flag: &str, out: &Path, names: &[&str], inputs: &[(&str, &Path)]) -> Result<()> {
    let named = || format!("{flag} {}", out.display());
    create_dir(out).with_context(named)?;
    let probe = out.join(format!(".sunsky-probe-{}", std::process::id()));
    match std::fs::OpenOptions::new().write(true).create_new(true).open(&probe) {
        Ok(_) => std::fs::remove_file(&probe).with_context(named)?,
        Err(e) => bail!("{}: cannot write there: {e}", named()),
    }
    // Every output path can be written: no folder where a file goes, no file where a folder
    // (`preview/`) goes (each was found only when the write came, after the render).
    for name in names {
        let p = out.join(name);
        if p.is_dir() {
            bail!("{}: {name} there is a folder, where sunsky writes a file", named());
        }
        let mut dir = p.parent();
        while let Some(d) = dir.filter(|d| *d != out) {
            if d.exists() && !d.is_dir() {
                bail!("{}: {} there is a file, where sunsky writes a folder", named(), d.display());
            }
            dir = d.parent();
        }
    }
    for (input_flag, input) in inputs {
        // A missing input is its reader's error, said there.
        let Ok(meta) = std::fs::metadata(input) else { continue };
        for name in names {
            let p = out.join(name);
            if std::fs::metadata(&p).is_ok_and(|m| same_file(&m, &meta, &p, input)) {
                bail!(
                    "{input_flag} {} is {name} in {}: sunsky would write its output over its own input (write to \
                     another folder, or move the input)",
                    input.display(),
                    named()
                );
            }
        }
    }
    Ok(())
}

#[cfg(unix)]
fn same_file(a: &std::fs::Metadata, b: &std::fs::Metadata, _: &Path, _: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    a.dev() == b.dev() && a.ino() == b.ino()
}

#[cfg(not(unix))]
fn same_file(_: &std::fs::Metadata, _: &std::fs::Metadata, a: &Path, b: &Path) -> bool {
    matches!((a.canonicalize(), b.canonicalize()), (Ok(a), Ok(b)) if a == b)
}

/// [`create_dir`] with the path named in the error.
pub fn create_dir_named(dir: &Path) -> Result<()> {
    create_dir(dir).with_context(|| dir.display().to_string())
}

/// Reads an input file of at most `max_bytes`: only a regular file (not a folder, a FIFO or a
/// device such as /dev/zero, which would hang or exhaust memory), and never more than the bound.
pub fn read_input(path: &Path, max_bytes: u64) -> std::io::Result<Vec<u8>> {
    let meta = std::fs::metadata(path)?;
    if !meta.is_file() {
        let what = if meta.is_dir() { "a folder" } else { "not a regular file" };
        return Err(std::io::Error::other(format!("is {what}, not a file")));
    }
    if meta.len() > max_bytes {
        return Err(std::io::Error::other(format!("is {} bytes; at most {max_bytes} are read", meta.len())));
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    // The bound holds even if the file grows while it is read.
    std::fs::File::open(path)?.take(max_bytes + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > max_bytes {
        return Err(std::io::Error::other(format!("grew past {max_bytes} bytes while read")));
    }
    Ok(bytes)
}

/// [`read_input`] of a text file.
pub fn read_input_text(path: &Path, max_bytes: u64) -> std::io::Result<String> {
    String::from_utf8(read_input(path, max_bytes)?).map_err(|_| std::io::Error::other("is not UTF-8 text"))
}

/// Bounds on input files: a scene or capture.json (text), an OBJ or MTL, an image or EXR.
pub const MAX_TEXT_BYTES: u64 = 16 << 20;
pub const MAX_MESH_BYTES: u64 = 1 << 30;
pub const MAX_IMAGE_BYTES: u64 = 2 << 30;

thread_local! {
    static QUIET: Cell<bool> = const { Cell::new(false) };
}
static CAUGHT: AtomicU64 = AtomicU64::new(0);

/// Runs `f`, turning a panic inside it (a third-party parser's, on malformed input) into `None`
/// without printing it: the caller reports the input as unreadable. Each one is counted
/// ([`caught_panics`]), so the fuzz tests see them.
pub fn catch_quietly<R>(f: impl FnOnce() -> R + std::panic::UnwindSafe) -> Option<R> {
    static HOOK: std::sync::Once = std::sync::Once::new();
    HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !QUIET.with(Cell::get) {
                previous(info);
            }
        }));
    });
    let was = QUIET.with(|q| q.replace(true));
    let r = std::panic::catch_unwind(f);
    QUIET.with(|q| q.set(was));
    r.map_err(|_| CAUGHT.fetch_add(1, Ordering::Relaxed)).ok()
}

/// Panics caught by [`catch_quietly`] in this process so far.
pub fn caught_panics() -> u64 {
    CAUGHT.load(Ordering::Relaxed)
}

/// Whether `name` is safe as one file-name part inside an output folder: not empty, no path
/// separator, no `..`, no leading `.` (hidden, or a temporary of ours), no control characters.
pub fn is_plain_name(name: &str) -> bool {
    !name.is_empty()
        && name.len() <= 128
        && !name.starts_with('.')
        && !name.chars().any(|c| c == '/' || c == '\\' || c.is_control() || c == ':')
}

/// `out` joined with `rel`, refused unless `rel` is relative and made of plain names only: the
/// result is inside `out` whatever `rel` says.
pub fn join_inside(out: &Path, rel: impl AsRef<Path>) -> Result<PathBuf> {
    let rel = rel.as_ref();
    let plain = rel.components().all(|c| matches!(c, Component::Normal(n) if n.to_str().is_some_and(is_plain_name)));
    if !plain || rel.as_os_str().is_empty() {
        bail!("output name {:?} would leave the output folder {} (names must be plain file names)", rel, out.display());
    }
    Ok(out.join(rel))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_that_leave_the_folder_are_refused() {
        let out = Path::new("/tmp/out");
        for bad in ["../x", "/etc/passwd", "a/../../b", "..", ".", "", ".hidden", "a\\b", "c:x"] {
            assert!(join_inside(out, bad).is_err(), "{bad:?} accepted");
        }
        assert_eq!(join_inside(out, "charts/wall_holes_cold.svg").unwrap(), out.join("charts/wall_holes_cold.svg"));
    }

    #[test]
    fn a_failed_write_leaves_the_old_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.txt");
        write_file(&p, "old").unwrap();
        // The rename cannot replace a non-empty folder: the write fails after its data.
        let blocked = dir.path().join("b.txt");
        std::fs::create_dir_all(blocked.join("x")).unwrap();
        assert!(write_file(&blocked, "new").is_err());
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "old");
        let names: Vec<String> =
            std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into()).collect();
        assert!(!names.iter().any(|n| n.starts_with(".partial")), "temporary file left behind: {names:?}");
    }

    #[test]
    fn a_planted_symlink_is_not_followed() {
        let dir = tempfile::tempdir().unwrap();
        let outside = dir.path().join("outside.txt");
        std::fs::write(&outside, "mine").unwrap();
        let out = dir.path().join("out");
        std::fs::create_dir(&out).unwrap();
        // A symlink at the final name is replaced, not written through.
        std::os::unix::fs::symlink(&outside, out.join("report.md")).unwrap();
        write_file(&out.join("report.md"), "report").unwrap();
        assert_eq!(std::fs::read_to_string(&outside).unwrap(), "mine");
        assert_eq!(std::fs::read_to_string(out.join("report.md")).unwrap(), "report");
    }

    #[test]
    fn inputs_must_be_bounded_regular_files() {
        let dir = tempfile::tempdir().unwrap();
        assert!(read_input(dir.path(), 10).unwrap_err().to_string().contains("folder"));
        assert!(read_input(Path::new("/dev/zero"), 10).unwrap_err().to_string().contains("not a regular file"));
        let p = dir.path().join("f");
        std::fs::write(&p, "0123456789a").unwrap();
        assert!(read_input(&p, 10).unwrap_err().to_string().contains("11 bytes"));
        assert_eq!(read_input(&p, 11).unwrap().len(), 11);
    }

    #[test]
    fn a_caught_panic_is_counted_and_quiet() {
        let before = caught_panics();
        assert_eq!(catch_quietly(|| 1), Some(1));
        assert_eq!(catch_quietly(|| -> i32 { panic!("a parser gave up") }), None);
        assert_eq!(caught_panics(), before + 1);
    }
}
