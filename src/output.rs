//! Output files: never half-written, never outside `--out` (docs/capture-format.md, "Atomic
//! output").
//!
//! Every file sunsky writes goes to a hidden temporary file in the same folder (`.partial-PID-NAME`,
//! so the extension still says the format) and is renamed over its name when complete: a kill, a
//! full disk or a failed step leaves the old file or none, never a mix. Names that come from
//! inputs (a scene's `name`) join the output folder through [`join_inside`], which refuses any
//! name that could leave it.

use anyhow::{bail, Context, Result};
use std::path::{Component, Path, PathBuf};

/// The temporary sibling a file is written to before it is renamed over `path`.
fn partial_path(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    path.with_file_name(format!(".partial-{}-{name}", std::process::id()))
}

/// Writes a file by `write(tmp)` into its temporary sibling, then renames it over `path`
/// (`rename_error` turns a failed rename into the caller's error). On an error the temporary
/// file is removed and `path` is left as it was.
pub fn write_with<E>(
    path: &Path,
    write: impl FnOnce(&Path) -> Result<(), E>,
    rename_error: impl FnOnce(std::io::Error) -> E,
) -> Result<(), E> {
    let tmp = partial_path(path);
    let done = write(&tmp).and_then(|()| std::fs::rename(&tmp, path).map_err(rename_error));
    if done.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    done
}

/// Writes `bytes` to `path` atomically (see [`write_with`]).
pub fn write_file(path: &Path, bytes: impl AsRef<[u8]>) -> std::io::Result<()> {
    write_with(path, |tmp| std::fs::write(tmp, bytes.as_ref()), |e| e)
}

/// [`write_file`] with the path named in the error.
pub fn write_file_named(path: &Path, bytes: impl AsRef<[u8]>) -> Result<()> {
    write_file(path, bytes).with_context(|| format!("writing {}", path.display()))
}

/// [`write_with`] for writers that take a path (image, plotters), with anyhow errors that name
/// the file.
pub fn write_named(path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    write_with(
        path,
        |tmp| write(tmp).with_context(|| format!("writing {}", path.display())),
        |e| anyhow::Error::new(e).context(format!("writing {}", path.display())),
    )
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
        let r: Result<(), std::io::Error> = write_with(
            &p,
            |tmp| {
                std::fs::write(tmp, "half")?;
                Err(std::io::Error::other("disk full"))
            },
            |e| e,
        );
        assert!(r.is_err());
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "old");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1, "temporary file left behind");
    }
}
