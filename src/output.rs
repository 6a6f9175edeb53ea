//! Writing output so that nothing partial is ever seen under its final name: a file is
//! written under a temporary name beside it and renamed into place (`write_atomic`,
//! `write_atomic_with`); a folder of files is written as a sibling folder and swapped in
//! (`replace_dir`). Every writer of the CLI goes through these, and every temporary name
//! they create is registered in `lacquer_schema::inflight` while it exists, so that an
//! interrupted run removes it (`interrupt`).

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use lacquer_schema::inflight;

use crate::error::{output_error, CliError};

/// A hidden name beside `path` for this process's work on it: `.NAME.PID.KIND`.
pub(crate) fn sibling(path: &Path, kind: &str) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    path.with_file_name(format!(".{name}.{}.{kind}", std::process::id()))
}

/// Writes `path` through `write` (buffered) under a temporary name, then renames it into
/// place; on failure the temporary file is removed and `path` is left as it was.
pub fn write_atomic_with(
    path: &Path,
    write: impl FnOnce(&mut BufWriter<std::fs::File>) -> std::io::Result<()>,
) -> std::io::Result<()> {
    let tmp = sibling(path, "tmp");
    let (file, in_flight) = inflight::create(&tmp, |p| std::fs::File::create(p))?;
    let mut w = BufWriter::new(file);
    // Flushed, not synced: the rename keeps readers from partial files; durability across
    // a crash is the file system's.
    let result = write(&mut w).and_then(|()| w.into_inner().map(drop).map_err(|e| e.into_error()));
    let result = result.and_then(|()| std::fs::rename(&tmp, path));
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    drop(in_flight);
    result
}

/// `write_atomic_with` of `bytes`, the error naming `path`.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), CliError> {
    write_atomic_with(path, |w| w.write_all(bytes)).map_err(|e| output_error(path, e))
}

/// Writes every file or none: all go to temporary names first, then are renamed into
/// place; a failure removes what this call wrote.
pub fn write_all_atomic(files: &[(std::path::PathBuf, Vec<u8>)]) -> Result<(), CliError> {
    let tmp: Vec<_> = files.iter().map(|(p, _)| sibling(p, "tmp")).collect();
    let cleanup = |renamed: &[std::path::PathBuf]| {
        for t in &tmp {
            let _ = std::fs::remove_file(t);
        }
        for p in renamed {
            let _ = std::fs::remove_file(p);
        }
    };
    let mut in_flight = Vec::new();
    for ((_, bytes), t) in files.iter().zip(&tmp) {
        let written = inflight::create(t, |p| std::fs::File::create(p)).and_then(|(mut f, guard)| {
            in_flight.push(guard);
            f.write_all(bytes)
        });
        if let Err(e) = written {
            cleanup(&[]);
            return Err(output_error(t, e));
        }
    }
    let mut renamed = Vec::new();
    for ((path, _), t) in files.iter().zip(&tmp) {
        if let Err(e) = std::fs::rename(t, path) {
            cleanup(&renamed);
            return Err(output_error(path, e));
        }
        renamed.push(path.clone());
    }
    Ok(())
}

/// Makes `dir` a folder holding exactly `files` (names and contents), all or none: they
/// are written into a sibling folder, the old `dir` (if any) is renamed aside, the new
/// one renamed to `dir`, and the old one removed; if the second rename fails the old one
/// is put back. An existing `dir` is replaced only if it is a folder (not a link) whose
/// every entry `ours` accepts: output of an earlier run, never a user's files.
pub fn replace_dir(dir: &Path, files: &[(String, Vec<u8>)], ours: impl Fn(&str) -> bool) -> Result<(), CliError> {
    replace_dir_with(dir, files, ours, &|from, to| std::fs::rename(from, to))
}

type Rename<'a> = &'a dyn Fn(&Path, &Path) -> std::io::Result<()>;

fn replace_dir_with(
    dir: &Path,
    files: &[(String, Vec<u8>)],
    ours: impl Fn(&str) -> bool,
    rename: Rename,
) -> Result<(), CliError> {
    let exists = match std::fs::symlink_metadata(dir) {
        Ok(m) if m.is_dir() => true,
        Ok(m) if m.file_type().is_symlink() => {
            return Err(output_error(dir, "a symbolic link, not a folder: give the folder itself"))
        }
        Ok(_) => return Err(output_error(dir, "exists and is not a folder")),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => false,
        Err(e) => return Err(output_error(dir, e)),
    };
    if exists {
        let entries = std::fs::read_dir(dir).map_err(|e| output_error(dir, e))?;
        for entry in entries {
            let name = entry.map_err(|e| output_error(dir, e))?.file_name().to_string_lossy().into_owned();
            if !ours(&name) {
                return Err(output_error(
                    dir,
                    format!("holds `{name}`, which this command does not write: not replacing the folder (give a new or empty one)"),
                ));
            }
        }
    }
    // Siblings, so that the renames stay on one file system.
    if let Some(parent) = dir.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| output_error(parent, e))?;
    }
    let new = sibling(dir, "new");
    let old = sibling(dir, "old");
    let _ = std::fs::remove_dir_all(&new);
    // Registered while it is written, not during the swap (two renames): an interrupt
    // between them must not remove the new folder while the old one is moved aside.
    let mut in_flight = None;
    let written =
        inflight::create(&new, |p| std::fs::create_dir(p)).map_err(|e| output_error(&new, e)).and_then(|((), guard)| {
            in_flight = Some(guard);
            files.iter().try_for_each(|(name, bytes)| {
                let path = new.join(name);
                std::fs::write(&path, bytes).map_err(|e| output_error(&path, e))
            })
        });
    let discard_new = || {
        let _ = std::fs::remove_dir_all(&new);
    };
    if let Err(e) = written {
        discard_new();
        return Err(e);
    }
    drop(in_flight);
    if exists {
        if let Err(e) = rename(dir, &old) {
            discard_new();
            return Err(output_error(dir, format!("cannot move the old folder aside: {e}")));
        }
    }
    if let Err(e) = rename(&new, dir) {
        let restored = !exists || rename(&old, dir).is_ok();
        discard_new();
        let what = if restored { "left as it was" } else { "not restored: the old folder is" };
        let old_name = if restored { String::new() } else { format!(" {}", old.display()) };
        return Err(output_error(dir, format!("cannot move the new folder in: {e}; {what}{old_name}")));
    }
    if exists {
        if let Err(e) = std::fs::remove_dir_all(&old) {
            eprintln!("warning: {}: the old output, moved aside, could not be removed: {e}", old.display());
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn listing(dir: &Path) -> Vec<(String, Vec<u8>)> {
        let mut v: Vec<_> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| {
                let e = e.unwrap();
                (e.file_name().to_string_lossy().into_owned(), std::fs::read(e.path()).unwrap_or_default())
            })
            .collect();
        v.sort();
        v
    }

    fn files(names: &[&str], content: &str) -> Vec<(String, Vec<u8>)> {
        names.iter().map(|n| (n.to_string(), content.as_bytes().to_vec())).collect()
    }

    #[test]
    fn a_folder_is_replaced_whole_or_left_as_it_was() {
        let root = tempfile::tempdir().unwrap();
        let dir = root.path().join("out");
        let ours = |n: &str| n.ends_with(".txt");
        replace_dir(&dir, &files(&["a.txt", "b.txt"], "one"), ours).unwrap();
        assert_eq!(listing(&dir), files(&["a.txt", "b.txt"], "one"));
        // A second run replaces the folder: b.txt, no longer written, is gone.
        replace_dir(&dir, &files(&["a.txt", "c.txt"], "two"), ours).unwrap();
        assert_eq!(listing(&dir), files(&["a.txt", "c.txt"], "two"));
        assert_eq!(listing(root.path()).len(), 1, "nothing left beside it: {:?}", listing(root.path()));

        // The rename that moves the new folder in fails: the old one is put back.
        let calls = std::cell::Cell::new(0);
        let second_fails = |from: &Path, to: &Path| {
            calls.set(calls.get() + 1);
            if calls.get() == 2 {
                Err(std::io::Error::other("injected"))
            } else {
                std::fs::rename(from, to)
            }
        };
        let e = replace_dir_with(&dir, &files(&["x.txt"], "three"), ours, &second_fails).unwrap_err();
        assert_eq!(calls.get(), 3, "moved aside, failed to move in, moved back");
        assert!(e.to_string().contains("injected") && e.to_string().contains("left as it was"), "{e}");
        assert_eq!(listing(&dir), files(&["a.txt", "c.txt"], "two"));
        assert_eq!(listing(root.path()).len(), 1, "nothing partial left: {:?}", listing(root.path()));
        // The first rename fails: nothing moved, nothing left.
        let e =
            replace_dir_with(&dir, &files(&["x.txt"], "four"), ours, &|_, _| Err(std::io::Error::other("first"))).unwrap_err();
        assert!(e.to_string().contains("first"), "{e}");
        assert_eq!(listing(&dir), files(&["a.txt", "c.txt"], "two"));
        assert_eq!(listing(root.path()).len(), 1, "{:?}", listing(root.path()));
    }

    #[test]
    fn foreign_files_links_and_files_are_not_replaced() {
        let root = tempfile::tempdir().unwrap();
        let dir = root.path().join("out");
        std::fs::create_dir(&dir).unwrap();
        std::fs::write(dir.join("notes.md"), "mine").unwrap();
        let e = replace_dir(&dir, &files(&["a.txt"], "x"), |n| n.ends_with(".txt")).unwrap_err();
        assert!(e.to_string().contains("notes.md"), "{e}");
        assert_eq!(listing(&dir), files(&["notes.md"], "mine"));
        let file = root.path().join("file");
        std::fs::write(&file, "f").unwrap();
        assert!(replace_dir(&file, &[], |_| true).unwrap_err().to_string().contains("not a folder"));
        assert_eq!(std::fs::read(&file).unwrap(), b"f");
        #[cfg(unix)]
        {
            let link = root.path().join("link");
            std::os::unix::fs::symlink(&dir, &link).unwrap();
            assert!(replace_dir(&link, &[], |_| true).unwrap_err().to_string().contains("symbolic link"));
        }
        assert_eq!(listing(root.path()).len(), 2 + usize::from(cfg!(unix)), "{:?}", listing(root.path()));
    }

    #[test]
    fn a_file_is_written_whole_or_not_at_all() {
        let root = tempfile::tempdir().unwrap();
        let path = root.path().join("a.bin");
        write_atomic(&path, b"first").unwrap();
        let e = write_atomic_with(&path, |w| {
            w.write_all(b"partial")?;
            Err(std::io::Error::other("failed half way"))
        })
        .unwrap_err();
        assert_eq!(e.to_string(), "failed half way");
        assert_eq!(std::fs::read(&path).unwrap(), b"first");
        assert_eq!(listing(root.path()).len(), 1, "{:?}", listing(root.path()));
    }
}
