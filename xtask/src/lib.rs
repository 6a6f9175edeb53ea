//! Developer tasks, kept out of the shipped `lacquer` binary: `cargo xtask
//! generate-samples DIR` (the alias is in `.cargo/config.toml`) writes the sample assets
//! of `samples/` and their USD versions. The tests call the library directly.

pub mod samples;
pub mod samples_usd;

use std::fmt;
use std::path::Path;

/// What went wrong, with the file or the step it happened in.
#[derive(Debug)]
pub struct Error(pub String);

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Error {}

impl From<lacquer_importer::ImportError> for Error {
    fn from(e: lacquer_importer::ImportError) -> Self {
        Error(e.to_string())
    }
}

/// An I/O failure on `path`.
pub(crate) fn output_error(path: &Path, e: std::io::Error) -> Error {
    Error(format!("{}: {e}", path.display()))
}
