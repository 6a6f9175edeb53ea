//! The one file-access policy: every file a stage opens because an asset (or the command
//! line) names it goes through [`Policy`]: glTF buffers and images, native documents'
//! textures, USD textures and dome textures, `--env`, and the asset itself. The USD bridge
//! applies the same rule to layers, sublayers, references and payloads before the stage is
//! composed (`access_refusal` in the bridge; `tests/usd.rs` holds both to the same cases).
//!
//! The rule, in order: the path resolves to a real path (`std::fs::canonicalize`: symbolic
//! links followed, then checked); it is a regular file (a FIFO, a device or a folder is
//! refused from its metadata, before it is opened, and again from the open handle); it lies
//! inside the asset's root (its folder, resolved) or a root the user allows (`--allow-root`),
//! checked on the path and again on the open handle ([`verify_opened`]), so that a file or
//! folder swapped between the check and the open cannot lead outside.

use std::io::Read;
use std::path::{Path, PathBuf};

/// Which files may be opened.
#[derive(Clone, Debug, PartialEq)]
pub struct Policy {
    /// Resolved folders a file must lie in; None: anywhere (`--allow-outside-textures`).
    roots: Option<Vec<PathBuf>>,
}

/// Why a file may not be opened.
#[derive(Debug)]
pub enum Refusal {
    /// It does not resolve (missing, a dangling link) or cannot be read.
    Io { path: PathBuf, error: std::io::Error },
    /// It resolves to something that is not a regular file.
    NotRegular { resolved: PathBuf, kind: &'static str },
    /// It resolves outside every allowed root.
    Outside { resolved: PathBuf },
    /// It holds more bytes than the limit allows (`flag` raises it).
    TooLarge { resolved: PathBuf, bytes: u64, limit: u64, flag: &'static str },
}

impl std::fmt::Display for Refusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Refusal::Io { path, error } => write!(f, "{error} ({})", path.display()),
            Refusal::NotRegular { resolved, kind } => {
                write!(f, "it resolves to {}, which is {kind}, not a regular file (refused)", resolved.display())
            }
            Refusal::Outside { resolved } => write!(
                f,
                "it resolves to {}, outside the asset's folder and every allowed root (refused; --allow-root DIR allows a folder, --allow-outside-textures everything)",
                resolved.display()
            ),
            Refusal::TooLarge { resolved, bytes, limit, flag } => write!(
                f,
                "{} holds {bytes} bytes, over the limit of {limit} (refused before reading; {flag} raises it)",
                resolved.display()
            ),
        }
    }
}

/// What a file's metadata says it is, when it is not a regular file.
fn special_kind(meta: &std::fs::Metadata) -> Option<&'static str> {
    let ft = meta.file_type();
    if ft.is_file() {
        return None;
    }
    if ft.is_dir() {
        return Some("a folder");
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if ft.is_fifo() {
            return Some("a FIFO");
        }
        if ft.is_char_device() || ft.is_block_device() {
            return Some("a device");
        }
        if ft.is_socket() {
            return Some("a socket");
        }
    }
    Some("not a file")
}

/// Whether `path` (resolved) lies inside one of `roots` (None: anywhere).
fn inside(roots: Option<&[PathBuf]>, path: &Path) -> bool {
    roots.is_none_or(|roots| roots.iter().any(|r| path.starts_with(r)))
}

/// Opens `resolved` (checked by [`Policy::check`]) for reading without blocking on a FIFO
/// (O_NONBLOCK on unix), then checks the open handle itself ([`verify_opened`]): the path
/// may have changed between the check and the open.
fn open_regular(resolved: &Path, roots: Option<&[PathBuf]>) -> Result<(std::fs::File, u64), Refusal> {
    let io = |error| Refusal::Io { path: resolved.to_path_buf(), error };
    let meta = std::fs::metadata(resolved).map_err(io)?;
    if let Some(kind) = special_kind(&meta) {
        return Err(Refusal::NotRegular { resolved: resolved.to_path_buf(), kind });
    }
    let mut options = std::fs::OpenOptions::new();
    options.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        // `resolved` is canonical (no links): one swapped in since for the file itself is
        // refused (ELOOP); a folder above it swapped for a link is caught by the check below.
        options.custom_flags(libc::O_NONBLOCK | libc::O_NOFOLLOW);
    }
    let file = options.open(resolved).map_err(io)?;
    let meta = verify_opened(&file, resolved, roots)?;
    Ok((file, meta.len()))
}

/// The check after opening, which closes the gap between checking a path and opening it: the
/// open handle must be a regular file and, when `roots` are given, the file it is must lie
/// inside them, refused with the same rule ([`Refusal::Outside`], naming where it really is).
/// Which file a handle is: on Linux the kernel's own answer, `/proc/self/fd/N`'s link; where
/// that cannot be read (no /proc) and on other unix systems, `opened` resolved again and
/// compared by device and inode with the handle (a file moved in from outside, or a folder
/// above swapped for a link, is another inode or resolves elsewhere; a swap back in the
/// instant between the open and this check is not seen there). Elsewhere (Windows) only the
/// regular-file check is made on the handle.
pub(crate) fn verify_opened(
    file: &std::fs::File,
    opened: &Path,
    roots: Option<&[PathBuf]>,
) -> Result<std::fs::Metadata, Refusal> {
    let meta = file.metadata().map_err(|error| Refusal::Io { path: opened.to_path_buf(), error })?;
    if let Some(kind) = special_kind(&meta) {
        return Err(Refusal::NotRegular { resolved: opened.to_path_buf(), kind });
    }
    if roots.is_none() {
        return Ok(meta);
    }
    #[cfg(target_os = "linux")]
    {
        use std::os::fd::AsRawFd;
        if let Ok(real) = std::fs::read_link(format!("/proc/self/fd/{}", file.as_raw_fd())) {
            return if inside(roots, &real) { Ok(meta) } else { Err(Refusal::Outside { resolved: real }) };
        }
    }
    #[cfg(unix)]
    same_file_inside(&meta, opened, roots)?;
    Ok(meta)
}

/// The portable unix fallback of [`verify_opened`]: `opened` resolved again lies inside
/// `roots` and is the handle's file (device and inode).
#[cfg(unix)]
fn same_file_inside(handle: &std::fs::Metadata, opened: &Path, roots: Option<&[PathBuf]>) -> Result<(), Refusal> {
    use std::os::unix::fs::MetadataExt;
    let outside = |resolved: PathBuf| Refusal::Outside { resolved };
    let real = std::fs::canonicalize(opened).map_err(|_| outside(opened.to_path_buf()))?;
    let now = std::fs::metadata(&real).map_err(|_| outside(real.clone()))?;
    if !inside(roots, &real) || (now.dev(), now.ino()) != (handle.dev(), handle.ino()) {
        return Err(outside(real));
    }
    Ok(())
}

impl Policy {
    /// Files anywhere (still regular files only).
    pub fn everywhere() -> Self {
        Self { roots: None }
    }

    /// Files inside `asset_dir` or one of `allow_roots` (each resolved; one that does not
    /// resolve allows nothing); `allow_everywhere` lifts the roots.
    pub fn new(asset_dir: &Path, allow_roots: &[PathBuf], allow_everywhere: bool) -> Self {
        if allow_everywhere {
            return Self::everywhere();
        }
        let dir = if asset_dir.as_os_str().is_empty() { Path::new(".") } else { asset_dir };
        let roots = std::iter::once(dir).chain(allow_roots.iter().map(PathBuf::as_path));
        Self { roots: Some(roots.filter_map(|r| std::fs::canonicalize(r).ok()).collect()) }
    }

    /// The policy for the files an asset at `asset` names: its folder and the allowed roots.
    pub fn for_asset(asset: &Path, opts: &crate::ImportOptions) -> Self {
        let dir = asset.parent().unwrap_or(Path::new("."));
        Self::new(dir, &opts.allow_roots, opts.allow_outside_textures)
    }

    /// The resolved roots (None: anywhere), as the USD bridge is sent them.
    pub fn roots(&self) -> Option<&[PathBuf]> {
        self.roots.as_deref()
    }

    /// `path` resolved and checked against the rule (without opening it).
    pub fn check(&self, path: &Path) -> Result<PathBuf, Refusal> {
        let resolved = match std::fs::canonicalize(path) {
            Ok(r) => r,
            // Missing: refused all the same when its folder lies outside (no oracle for which
            // files exist out there), else the read error.
            Err(error) => {
                let parent = path.parent().and_then(|p| std::fs::canonicalize(p).ok());
                let outside = match (&self.roots, parent, path.file_name()) {
                    (Some(roots), Some(p), Some(name)) if !roots.iter().any(|r| p.starts_with(r)) => Some(p.join(name)),
                    _ => None,
                };
                return Err(match outside {
                    Some(resolved) => Refusal::Outside { resolved },
                    None => Refusal::Io { path: path.to_path_buf(), error },
                });
            }
        };
        let meta = std::fs::metadata(&resolved).map_err(|error| Refusal::Io { path: resolved.clone(), error })?;
        if let Some(kind) = special_kind(&meta) {
            return Err(Refusal::NotRegular { resolved, kind });
        }
        if !inside(self.roots.as_deref(), &resolved) {
            return Err(Refusal::Outside { resolved });
        }
        Ok(resolved)
    }

    /// Reads the file at `path` under the rule, refusing it before reading when it holds
    /// more than `limit` bytes (`flag` names the limit's flag in the message).
    pub fn read(&self, path: &Path, limit: u64, flag: &'static str) -> Result<Vec<u8>, Refusal> {
        let resolved = self.check(path)?;
        read_bounded(&resolved, self.roots.as_deref(), limit, flag)
    }
}

/// Reads a file the user named directly (the asset itself, `--env`): the regular-file rule
/// and the byte limit, no roots (its own folder is its root).
pub fn read_named(path: &Path, limit: u64, flag: &'static str) -> Result<Vec<u8>, Refusal> {
    Policy::everywhere().read(path, limit, flag)
}

/// Reads at most `limit` bytes of a regular file inside `roots`, the size checked before
/// reading and the read itself bounded (a file that grows meanwhile is still refused).
fn read_bounded(resolved: &Path, roots: Option<&[PathBuf]>, limit: u64, flag: &'static str) -> Result<Vec<u8>, Refusal> {
    let (file, len) = open_regular(resolved, roots)?;
    let too_large = |bytes| Refusal::TooLarge { resolved: resolved.to_path_buf(), bytes, limit, flag };
    if len > limit {
        return Err(too_large(len));
    }
    let mut bytes = Vec::with_capacity(len as usize);
    file.take(limit.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|error| Refusal::Io { path: resolved.to_path_buf(), error })?;
    if bytes.len() as u64 > limit {
        return Err(too_large(bytes.len() as u64));
    }
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dot_dot_that_stays_inside_is_allowed_and_a_folder_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("sub")).unwrap();
        std::fs::write(dir.path().join("a.bin"), b"x").unwrap();
        let policy = Policy::new(dir.path(), &[], false);
        assert!(policy.check(&dir.path().join("sub/../a.bin")).is_ok());
        std::fs::create_dir(dir.path().join("t.png")).unwrap();
        let e = policy.check(&dir.path().join("t.png")).unwrap_err();
        assert!(matches!(e, Refusal::NotRegular { kind: "a folder", .. }), "{e}");
    }

    /// A file opened outside the roots is refused from its handle with the rule's message,
    /// naming where it is; inside them, or with no roots, it passes.
    #[cfg(unix)]
    #[test]
    fn the_open_handle_is_checked_against_the_roots() {
        let (asset, elsewhere) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
        let secret = elsewhere.path().join("secret.bin");
        std::fs::write(&secret, b"s").unwrap();
        let roots = [std::fs::canonicalize(asset.path()).unwrap()];
        let file = std::fs::File::open(&secret).unwrap();
        let e = verify_opened(&file, &secret, Some(&roots)).unwrap_err();
        let real = std::fs::canonicalize(&secret).unwrap();
        assert!(matches!(&e, Refusal::Outside { resolved } if *resolved == real), "{e:?}");
        assert!(e.to_string().contains("outside the asset's folder and every allowed root"), "{e}");
        // The fallback without /proc says the same.
        let e = same_file_inside(&file.metadata().unwrap(), &secret, Some(&roots)).unwrap_err();
        assert!(matches!(&e, Refusal::Outside { resolved } if *resolved == real), "{e:?}");
        let both = [roots[0].clone(), std::fs::canonicalize(elsewhere.path()).unwrap()];
        assert!(verify_opened(&file, &secret, Some(&both)).is_ok());
        assert!(same_file_inside(&file.metadata().unwrap(), &secret, Some(&both)).is_ok());
        assert!(verify_opened(&file, &secret, None).is_ok());
    }

    /// The race itself: a path checked inside the folder whose folder is then swapped for a
    /// link out of it before the open. The check passed; the open handle is refused, naming
    /// the file outside. A file moved in over the checked one from outside is still inside
    /// (it is a file of the folder now), but the fallback sees that it is another file.
    #[cfg(unix)]
    #[test]
    fn a_folder_swapped_for_a_link_between_check_and_open_is_refused() {
        let (asset, elsewhere) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
        std::fs::create_dir(asset.path().join("tex")).unwrap();
        std::fs::write(asset.path().join("tex/a.png"), b"mine").unwrap();
        std::fs::write(elsewhere.path().join("a.png"), b"secret").unwrap();
        let policy = Policy::new(asset.path(), &[], false);
        let checked = policy.check(&asset.path().join("tex/a.png")).unwrap();
        std::fs::rename(asset.path().join("tex"), asset.path().join("tex-old")).unwrap();
        std::os::unix::fs::symlink(elsewhere.path(), asset.path().join("tex")).unwrap();
        let e = read_bounded(&checked, policy.roots(), 1 << 20, "--flag").unwrap_err();
        let real = std::fs::canonicalize(elsewhere.path().join("a.png")).unwrap();
        assert!(matches!(&e, Refusal::Outside { resolved } if *resolved == real), "{e:?}");
        // Unswapped, the same read passes.
        std::fs::remove_file(asset.path().join("tex")).unwrap();
        std::fs::rename(asset.path().join("tex-old"), asset.path().join("tex")).unwrap();
        assert_eq!(read_bounded(&checked, policy.roots(), 1 << 20, "--flag").unwrap(), b"mine");

        // The fallback on its own: metadata taken from one file, the path now another.
        let before = std::fs::File::open(&checked).unwrap().metadata().unwrap();
        std::fs::rename(elsewhere.path().join("a.png"), &checked).unwrap();
        let e = same_file_inside(&before, &checked, policy.roots()).unwrap_err();
        assert!(matches!(e, Refusal::Outside { .. }), "{e:?}");
    }

    #[test]
    fn a_read_over_the_limit_is_refused_before_reading() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("a.bin"), [0u8; 100]).unwrap();
        let policy = Policy::new(dir.path(), &[], false);
        assert_eq!(policy.read(&dir.path().join("a.bin"), 100, "--flag").unwrap().len(), 100);
        let e = policy.read(&dir.path().join("a.bin"), 99, "--flag").unwrap_err();
        assert!(e.to_string().contains("over the limit of 99") && e.to_string().contains("--flag"), "{e}");
    }
}
