//! Typed errors of the library and the exit codes they map to (DESIGN.md, CLI contract):
//! 2 = bad input or usage, 3 = solver failure or infeasible problem. The binary only
//! formats these; nothing in the library prints or exits.

use std::path::{Path, PathBuf};

/// Every failure a lapmcap stage can report.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A file is not a readable MCAP file.
    #[error("{}: not a readable MCAP file: {source}", path.display())]
    Mcap {
        path: PathBuf,
        #[source]
        source: mcap::McapError,
    },
    /// A file was read but its content is wrong: `field` names what is wrong in it.
    #[error("{}: {field}: {msg}", path.display())]
    Input {
        path: PathBuf,
        field: String,
        msg: String,
    },
    /// The MCAP file holds no channel that the channel map resolves to telemetry.
    #[error("{}: no telemetry channel found: {msg}", path.display())]
    NoTelemetry { path: PathBuf, msg: String },
    /// Inconsistent arguments, independent of any file.
    #[error("{0}")]
    Usage(String),
    /// The optimisation problem has no solution; `family` names the constraint set at fault.
    #[error("infeasible problem: {family}: {msg}")]
    Infeasible { family: String, msg: String },
    /// The solver did not reach a valid optimum.
    #[error("solver failure: {0}")]
    Solver(String),
}

/// Result alias used across the library.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// The process exit code of the CLI contract for this error.
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Infeasible { .. } | Error::Solver(_) => 3,
            _ => 2,
        }
    }

    /// Shorthand for [`Error::Input`].
    pub fn input(path: impl AsRef<Path>, field: impl Into<String>, msg: impl Into<String>) -> Self {
        Error::Input {
            path: path.as_ref().to_path_buf(),
            field: field.into(),
            msg: msg.into(),
        }
    }

    /// Shorthand for [`Error::Io`].
    pub fn io(path: impl AsRef<Path>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.as_ref().to_path_buf(),
            source,
        }
    }
}
