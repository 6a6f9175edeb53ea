//! The one file-access policy: every file a stage opens because an asset (or the command
//! line) names it goes through [`Policy`]: glTF buffers and images, native documents'
//! textures, USD textures and dome textures, `--env`, and the asset itself. The USD bridge
//! applies the same rule to layers, sublayers, references and payloads before the stage is
//! composed (`access_refusal` in the bridge; `tests/usd.rs` holds both to the same cases).
//!
//! The rule, in order: the path resolves to a real path (`std::fs::canonicalize`: symbolic
//! links followed, then checked); it is a regular file (a FIFO, a device or a folder is
//! refused from its metadata, before it is opened, and again from the open handle); it lies
//! inside the asset's root (its folder, resolved) or a root the user allows (`--allow-root`).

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

/// Opens `resolved` for reading without blocking on a FIFO (O_NONBLOCK on unix), then
/// checks the handle itself is a regular file (the path may have changed since).
fn open_regular(resolved: &Path) -> Result<(std::fs::File, u64), Refusal> {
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
        // `resolved` is canonical (no links): one swapped in since is refused (ELOOP).
        options.custom_flags(libc::O_NONBLOCK | libc::O_NOFOLLOW);
    }
    let file = options.open(resolved).map_err(io)?;
    let meta = file.metadata().map_err(io)?;
    if let Some(kind) = special_kind(&meta) {
        return Err(Refusal::NotRegular { resolved: resolved.to_path_buf(), kind });
    }
    Ok((file, meta.len()))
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
        if let Some(roots) = &self.roots {
            if !roots.iter().any(|r| resolved.starts_with(r)) {
                return Err(Refusal::Outside { resolved });
            }
        }
        Ok(resolved)
    }

    /// Reads the file at `path` under the rule, refusing it before reading when it holds
    /// more than `limit` bytes (`flag` names the limit's flag in the message).
    pub fn read(&self, path: &Path, limit: u64, flag: &'static str) -> Result<Vec<u8>, Refusal> {
        let resolved = self.check(path)?;
        read_bounded(&resolved, limit, flag)
    }
}

/// Reads a file the user named directly (the asset itself, `--env`): the regular-file rule
/// and the byte limit, no roots (its own folder is its root).
pub fn read_named(path: &Path, limit: u64, flag: &'static str) -> Result<Vec<u8>, Refusal> {
    Policy::everywhere().read(path, limit, flag)
}

/// Reads at most `limit` bytes of a regular file, the size checked before reading and the
/// read itself bounded (a file that grows meanwhile is still refused).
fn read_bounded(resolved: &Path, limit: u64, flag: &'static str) -> Result<Vec<u8>, Refusal> {
    let (file, len) = open_regular(resolved)?;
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
