//! One error type for the CLI, each kind with its own exit code (see the README).

use std::fmt;

/// Exit codes. 1 and 2 are the golden check's warning and failure (as idiff's); 1 is also
/// a batch with a failed asset and a farm plan with frames missing.
pub mod exit {
    pub const OK: i32 = 0;
    pub const GOLDEN_WARNING: i32 = 1;
    pub const BATCH_FAILURE: i32 = 1;
    pub const GOLDEN_FAILURE: i32 = 2;
    pub const BAD_INPUT: i32 = 3;
    pub const DEVICE: i32 = 4;
    pub const OUTPUT: i32 = 5;
    pub const TOOL: i32 = 6;
    pub const USAGE: i32 = 64;
    /// A bug: Rust's own code for a panicking main.
    pub const PANIC: i32 = 101;
}

#[derive(Debug)]
pub enum CliError {
    /// The asset (or a file it references) cannot be read or makes no sense.
    Input(String),
    /// No GPU device or a failure on it.
    Device(String),
    /// Writing results failed.
    Output(String),
    /// An external tool (idiff) is missing or failed.
    Tool(String),
    /// Arguments that make no sense together.
    Usage(String),
}

impl CliError {
    pub fn exit_code(&self) -> i32 {
        match self {
            CliError::Input(_) => exit::BAD_INPUT,
            CliError::Device(_) => exit::DEVICE,
            CliError::Output(_) => exit::OUTPUT,
            CliError::Tool(_) => exit::TOOL,
            CliError::Usage(_) => exit::USAGE,
        }
    }
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CliError::Input(m) | CliError::Device(m) | CliError::Output(m) | CliError::Tool(m) | CliError::Usage(m) => {
                f.write_str(m)
            }
        }
    }
}

impl std::error::Error for CliError {}

impl From<lacquer_importer::ImportError> for CliError {
    fn from(e: lacquer_importer::ImportError) -> Self {
        // Python / usd-core missing, or the USD bridge crashing: the tool's code, not the input's.
        if e.is_tool_failure() {
            CliError::Tool(e.to_string())
        } else {
            CliError::Input(e.to_string())
        }
    }
}

/// An I/O error on an output path, naming it.
pub fn output_error(path: &std::path::Path, e: impl fmt::Display) -> CliError {
    CliError::Output(format!("{}: {e}", path.display()))
}
