//! Temporary files in flight: every file (or folder) Lacquer writes under a temporary name
//! and then renames into place (`.frame_NNNN.exr.PID.tmp`, the pipeline cache's `.tmp`, an
//! output folder's `.new`) is created through [`create`], which registers it while it
//! exists. An interrupted process (SIGINT, SIGTERM: the CLI's signal handler) calls
//! [`remove_all`] before it exits, so that nothing partial is left behind. One registry for
//! the process, in the lowest crate, so that the renderer's writers use it too.
//!
//! Creating a path and registering it happen under one lock, and [`remove_all`] closes the
//! registry: a path is either created and registered before the removal (and removed by it)
//! or never created. A writer renames its file into place while registered: a rename that
//! comes first leaves a complete file (the removal finds nothing), one that comes after fails
//! (the temporary file is gone), so no half-written file ever gets the final name.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};

struct Registry {
    next: u64,
    paths: BTreeMap<u64, PathBuf>,
    /// The process is ending: nothing new may be created.
    closed: bool,
}

static REGISTRY: Mutex<Registry> = Mutex::new(Registry { next: 0, paths: BTreeMap::new(), closed: false });

fn registry() -> MutexGuard<'static, Registry> {
    REGISTRY.lock().unwrap_or_else(|p| p.into_inner())
}

/// A registered temporary path. Dropping it unregisters the path (the writer has renamed or
/// removed it by then); it does not remove anything itself.
#[must_use = "the path is unregistered when this is dropped"]
#[derive(Debug)]
pub struct InFlight {
    id: u64,
}

impl Drop for InFlight {
    fn drop(&mut self) {
        registry().paths.remove(&self.id);
    }
}

/// Creates the temporary `path` with `make` (`File::create`, `create_dir`, ...) and
/// registers it, both under the registry's lock. Fails without calling `make` once the
/// process is being interrupted.
pub fn create<T>(path: &Path, make: impl FnOnce(&Path) -> std::io::Result<T>) -> std::io::Result<(T, InFlight)> {
    let mut r = registry();
    if r.closed {
        return Err(std::io::Error::new(std::io::ErrorKind::Interrupted, "interrupted: no new temporary file is created"));
    }
    let made = make(path)?;
    let id = r.next;
    r.next += 1;
    r.paths.insert(id, path.to_path_buf());
    Ok((made, InFlight { id }))
}

/// Removes every registered path (a file, or a folder with what it holds) and closes the
/// registry: the process is about to exit. Returns the paths removed.
pub fn remove_all() -> Vec<PathBuf> {
    let mut r = registry();
    r.closed = true;
    let mut removed = Vec::new();
    for path in std::mem::take(&mut r.paths).into_values() {
        let gone = match std::fs::symlink_metadata(&path) {
            Ok(m) if m.is_dir() => std::fs::remove_dir_all(&path).is_ok(),
            Ok(_) => std::fs::remove_file(&path).is_ok(),
            Err(_) => false,
        };
        if gone {
            removed.push(path);
        }
    }
    removed
}

/// The paths registered now.
pub fn registered() -> Vec<PathBuf> {
    registry().paths.values().cloned().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    // One test: the registry is the process's, and `remove_all` closes it for good.
    #[test]
    fn registered_paths_are_removed_and_nothing_is_created_after() {
        let dir = std::env::temp_dir().join(format!("lacquer-inflight-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join(".a.tmp");
        let folder = dir.join(".b.new");
        let done = dir.join(".c.tmp");
        let (mut f, _a) = create(&file, |p| std::fs::File::create(p)).unwrap();
        std::io::Write::write_all(&mut f, b"partial").unwrap();
        let ((), _b) = create(&folder, |p| std::fs::create_dir(p)).unwrap();
        std::fs::write(folder.join("x"), b"x").unwrap();
        // Written, renamed and dropped: no longer registered, and the final file stays.
        let ((), c) = create(&done, |p| std::fs::write(p, b"whole")).unwrap();
        std::fs::rename(&done, dir.join("c")).unwrap();
        drop(c);
        assert_eq!(registered(), [file.clone(), folder.clone()]);
        assert_eq!(remove_all(), [file.clone(), folder.clone()]);
        assert!(!file.exists() && !folder.exists());
        assert_eq!(std::fs::read(dir.join("c")).unwrap(), b"whole");
        let e = create(&dir.join(".d.tmp"), |p| std::fs::File::create(p)).unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::Interrupted);
        assert!(!dir.join(".d.tmp").exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
