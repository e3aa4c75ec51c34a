//! The crate's one atomic file writer: a set of files that lands wholly or not at all.
//!
//! Every file a command writes (results, pictures, series, reports) is first written to a
//! temporary sibling `.NAME.tmp-PID` in its own directory, flushed to the disk, and only when
//! the whole set is complete moved into place by [`AtomicFiles::commit`]. The guarantees:
//!
//! * **An error leaves the old files.** If a rename fails half-way, the files already
//!   replaced are restored from hard-linked backups (`.NAME.old-PID`), the new temporaries are
//!   removed, and the error says that nothing changed. A directory is wholly old or wholly new.
//! * **Interruption leaves the old files.** A front end that stops the process on a signal
//!   calls [`abandon_pending_writes`] first (the binary does so on Ctrl-C and `SIGTERM`): it
//!   waits for a commit in progress to finish (commits are renames, milliseconds), removes
//!   every temporary not yet committed and refuses every later write or commit with
//!   [`Error::Cancelled`]. Temporary files are created only under the same process-wide lock,
//!   so none can appear after the clean-up.
//! * **Stale temporaries are swept.** A process killed outright (`SIGKILL`, power loss) can
//!   leave temporaries behind; the next write into that directory removes those whose process
//!   no longer runs (on Linux, where `/proc` tells; elsewhere they are left alone).
//!
//! Directory-level atomicity (rename a staged directory over the old one) is not used: a result
//! directory may hold the user's own files, which a swap would drop.

use crate::error::{Error, Result};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};

/// Temporaries written but not yet committed or dropped, process-wide, and whether
/// [`abandon_pending_writes`] was called.
#[derive(Debug, Default)]
struct Registry {
    pending: Vec<PathBuf>,
    abandoned: bool,
}

static REGISTRY: Mutex<Registry> = Mutex::new(Registry { pending: Vec::new(), abandoned: false });

/// The registry, even if a thread panicked while holding it (its data stays consistent: every
/// update is a single push, retain or flag store).
fn registry() -> MutexGuard<'static, Registry> {
    REGISTRY.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Removes every temporary not yet committed and refuses all later writes and commits of this
/// process with [`Error::Cancelled`]; waits for a commit in progress to finish first.
///
/// Call it from a signal handler's thread (e.g. the `ctrlc` crate's) before exiting, so an
/// interrupted command leaves its result directory as it was. It is irreversible for the
/// process.
pub fn abandon_pending_writes() {
    let mut reg = registry();
    reg.abandoned = true;
    for tmp in reg.pending.drain(..) {
        let _ = std::fs::remove_file(tmp);
    }
}

/// The name of a temporary sibling of `path` of kind `kind` ("tmp" or "old") for process `pid`.
fn sibling(path: &Path, kind: &str, pid: u32) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    path.with_file_name(format!(".{name}.{kind}-{pid}"))
}

/// True when a file name is one of our temporaries or backups of a process that no longer runs.
fn is_stale(name: &str) -> bool {
    let Some(rest) = name.strip_prefix('.') else { return false };
    let Some((_, tail)) = rest.rsplit_once(".tmp-").or_else(|| rest.rsplit_once(".old-")) else {
        return false;
    };
    let Ok(pid) = tail.parse::<u32>() else { return false };
    let proc = Path::new("/proc");
    pid != std::process::id() && proc.join("self").exists() && !proc.join(pid.to_string()).exists()
}

/// Removes stale temporaries and backups (see [`is_stale`]) from `dir`; best effort.
fn sweep_stale(dir: &Path) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        if entry.file_name().to_str().is_some_and(is_stale) {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}

/// A set of files written under temporary names and moved into place together.
///
/// Dropping the set without [`commit`](AtomicFiles::commit) removes its temporaries and leaves
/// the targets untouched.
///
/// ```
/// # fn main() -> wsdensity::Result<()> {
/// let dir = std::env::temp_dir().join(format!("wsd-atomic-doc-{}", std::process::id()));
/// std::fs::create_dir_all(&dir).unwrap();
/// let mut files = wsdensity::output::AtomicFiles::new();
/// files.write(&dir.join("a.txt"), b"one")?;
/// files.write(&dir.join("b.txt"), b"two")?;
/// assert!(!dir.join("a.txt").exists()); // nothing lands before the commit
/// files.commit()?;
/// assert_eq!(std::fs::read(dir.join("b.txt")).unwrap(), b"two");
/// # std::fs::remove_dir_all(&dir).unwrap();
/// # Ok(())
/// # }
/// ```
#[derive(Debug, Default)]
pub struct AtomicFiles {
    /// `(temporary, target)` in the order written.
    pending: Vec<(PathBuf, PathBuf)>,
    /// Directories already swept of stale temporaries by this set (each is swept once).
    swept: Vec<PathBuf>,
}

impl AtomicFiles {
    /// No files yet.
    pub fn new() -> AtomicFiles {
        AtomicFiles::default()
    }

    /// Writes the temporary of `path` with `write` (given the temporary's path), under the
    /// process-wide lock so that [`abandon_pending_writes`] never misses a file.
    ///
    /// # Errors
    /// [`Error::Cancelled`] after [`abandon_pending_writes`]; otherwise what `write` returns
    /// (the temporary is removed then).
    pub fn write_with(&mut self, path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
        let mut reg = registry();
        if reg.abandoned {
            return Err(Error::Cancelled);
        }
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        if !self.swept.iter().any(|d| d == dir) {
            sweep_stale(dir);
            self.swept.push(dir.to_path_buf());
        }
        let tmp = sibling(path, "tmp", std::process::id());
        reg.pending.push(tmp.clone());
        self.pending.push((tmp.clone(), path.to_path_buf()));
        write(&tmp)
    }

    /// Writes bytes to (the temporary of) `path`, flushed to the disk.
    ///
    /// # Errors
    /// [`Error::Io`] naming `path` when the temporary cannot be written; [`Error::Cancelled`]
    /// after [`abandon_pending_writes`].
    pub fn write(&mut self, path: &Path, bytes: &[u8]) -> Result<()> {
        self.write_with(path, |tmp| {
            let write = || -> std::io::Result<()> {
                let mut f = std::fs::File::create(tmp)?;
                std::io::Write::write_all(&mut f, bytes)?;
                f.sync_all()
            };
            write().map_err(|e| Error::io(path, e))
        })
    }

    #[cfg(feature = "plots")]
    /// Writes a picture rendered by [`crate::render`] to (the temporary of) `path`; a render
    /// error is returned naming `path`.
    ///
    /// # Errors
    /// The render error ([`Error::Render`] with `path`), or [`Error::Io`].
    pub fn write_picture(&mut self, path: &Path, png: Result<Vec<u8>>) -> Result<()> {
        let bytes = png.map_err(|e| match e {
            Error::Render { message, .. } => Error::Render { path: path.to_path_buf(), message },
            other => other,
        })?;
        self.write(path, &bytes)
    }

    /// Moves every temporary into place; on failure restores the files already replaced, so
    /// the targets are either all new or all as before.
    ///
    /// # Errors
    /// [`Error::Io`] naming the target that could not be replaced (or backed up), after the
    /// roll-back; [`Error::Cancelled`] after [`abandon_pending_writes`].
    pub fn commit(mut self) -> Result<()> {
        let mut reg = registry();
        if reg.abandoned {
            return Err(Error::Cancelled);
        }
        let pending = std::mem::take(&mut self.pending);
        let outcome = commit_all(&pending);
        // Whatever happened, no temporary of this set is left to clean up.
        reg.pending.retain(|p| !pending.iter().any(|(tmp, _)| tmp == p));
        for (tmp, _) in &pending {
            let _ = std::fs::remove_file(tmp);
        }
        outcome
    }
}

/// The renames of [`AtomicFiles::commit`], with backups and roll-back.
fn commit_all(pending: &[(PathBuf, PathBuf)]) -> Result<()> {
    let pid = std::process::id();
    // 1. Back up every target that exists (a hard link: no copy, same file system).
    let mut backups: Vec<Option<PathBuf>> = Vec::with_capacity(pending.len());
    let remove_backups = |backups: &[Option<PathBuf>]| {
        for b in backups.iter().flatten() {
            let _ = std::fs::remove_file(b);
        }
    };
    for (_, path) in pending {
        let backup = match std::fs::symlink_metadata(path) {
            Ok(m) if m.is_file() => {
                let b = sibling(path, "old", pid);
                let _ = std::fs::remove_file(&b);
                if let Err(e) = std::fs::hard_link(path, &b) {
                    remove_backups(&backups);
                    return Err(Error::io(path, unchanged(e)));
                }
                Some(b)
            }
            _ => None,
        };
        backups.push(backup);
    }
    // 2. Rename; on the first failure undo the renames already done, newest first.
    for (k, (tmp, path)) in pending.iter().enumerate() {
        if let Err(e) = std::fs::rename(tmp, path) {
            for ((_, done), backup) in pending[..k].iter().zip(&backups).rev() {
                match backup {
                    Some(b) => {
                        let _ = std::fs::rename(b, done);
                    }
                    None => {
                        let _ = std::fs::remove_file(done);
                    }
                }
            }
            remove_backups(&backups);
            return Err(Error::io(path, unchanged(e)));
        }
    }
    remove_backups(&backups);
    Ok(())
}

/// `e` with a note that the file set was left as it was.
fn unchanged(e: std::io::Error) -> std::io::Error {
    std::io::Error::new(e.kind(), format!("{e} (no file of this result was changed)"))
}

impl Drop for AtomicFiles {
    fn drop(&mut self) {
        if self.pending.is_empty() {
            return;
        }
        let mut reg = registry();
        for (tmp, _) in &self.pending {
            let _ = std::fs::remove_file(tmp);
        }
        reg.pending.retain(|p| !self.pending.iter().any(|(tmp, _)| tmp == p));
    }
}

/// Writes one file atomically: a temporary sibling, flushed, renamed over `path`.
///
/// # Errors
/// [`Error::Io`] naming `path`; [`Error::Cancelled`] after [`abandon_pending_writes`].
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    let mut files = AtomicFiles::new();
    files.write(path, bytes)?;
    files.commit()
}

#[cfg(feature = "plots")]
/// Writes one rendered picture atomically (as [`write_file`]); a render error names `path`.
///
/// # Errors
/// As [`AtomicFiles::write_picture`].
pub fn write_file_picture(path: &Path, png: Result<Vec<u8>>) -> Result<()> {
    let mut files = AtomicFiles::new();
    files.write_picture(path, png)?;
    files.commit()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> =
            std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        v.sort();
        v
    }

    #[test]
    fn a_failed_rename_restores_every_file_already_replaced() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        std::fs::write(d.join("a"), "old a").unwrap();
        std::fs::write(d.join("b"), "old b").unwrap();
        // `c` is a non-empty directory: renaming a file over it fails after `a` and `b` moved.
        std::fs::create_dir(d.join("c")).unwrap();
        std::fs::write(d.join("c").join("keep"), "x").unwrap();
        let mut files = AtomicFiles::new();
        files.write(&d.join("a"), b"new a").unwrap();
        files.write(&d.join("new"), b"new file").unwrap();
        files.write(&d.join("b"), b"new b").unwrap();
        files.write(&d.join("c"), b"new c").unwrap();
        let err = files.commit().unwrap_err().to_string();
        assert!(err.contains("no file of this result was changed"), "{err}");
        assert!(err.contains(&d.join("c").display().to_string()), "{err}");
        assert_eq!(std::fs::read_to_string(d.join("a")).unwrap(), "old a");
        assert_eq!(std::fs::read_to_string(d.join("b")).unwrap(), "old b");
        assert_eq!(names(d), ["a", "b", "c"], "no new file, temporary or backup is left");
    }

    #[test]
    fn a_commit_replaces_all_and_leaves_no_temporaries() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        std::fs::write(d.join("a"), "old").unwrap();
        let mut files = AtomicFiles::new();
        files.write(&d.join("a"), b"new").unwrap();
        files.write(&d.join("b"), b"b").unwrap();
        files.commit().unwrap();
        assert_eq!(std::fs::read_to_string(d.join("a")).unwrap(), "new");
        assert_eq!(names(d), ["a", "b"]);
    }

    #[test]
    fn stale_temporaries_of_dead_processes_are_swept() {
        if !Path::new("/proc/self").exists() {
            return; // the sweep only runs where /proc tells which processes live
        }
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        // A pid above Linux's maximum (2^22) never runs; our own pid always does.
        let dead = 4_194_304 + 17;
        let own = std::process::id();
        for name in [
            format!(".density.npy.tmp-{dead}"),
            format!(".xy.png.old-{dead}"),
            format!(".density.json.tmp-{own}"),
            ".notes.tmp-abc".into(),
            "user-file.tmp-1".into(),
        ] {
            std::fs::write(d.join(name), "x").unwrap();
        }
        write_file(&d.join("r"), b"r").unwrap();
        assert_eq!(
            names(d),
            [format!(".density.json.tmp-{own}"), ".notes.tmp-abc".into(), "r".into(), "user-file.tmp-1".into()]
        );
    }
}
