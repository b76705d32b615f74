//! Typed errors of the library, one family per stage, and the exit codes they map to
//! (DESIGN.md, CLI contract): 1 = a check failed (comparison threshold, plausibility),
//! 2 = bad input, bad model data or usage, or an output that cannot be written,
//! 3 = solver failure or infeasible problem. The binary only formats these; nothing in
//! the library prints or exits.

use std::path::{Path, PathBuf};

/// Every failure a lapmcap stage can report.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    // --- input: files that cannot be read or whose content is wrong (exit 2) ---
    /// A file could not be read or written; the OS error keeps its own wording.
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
    /// A file that is neither MCAP nor a logger export lapmcap knows (`known` lists the
    /// formats); `first_line` quotes its start (printable, truncated).
    #[error("{}: not an MCAP file, nor a logger export lapmcap knows ({known}); first line: \"{first_line}\"", path.display())]
    Unrecognised {
        path: PathBuf,
        known: String,
        first_line: String,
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

    // --- model: data handed to a stage that it cannot use (exit 2) ---
    /// The data of a model (grid profile, vehicle, envelope, fit points, options) are
    /// inconsistent: `item` names the offending quantity, `msg` says what is wrong with
    /// its value.
    #[error("{item}: {msg}")]
    Model { item: String, msg: String },

    // --- solver (exit 3) ---
    /// The optimisation problem has no solution; `family` names the constraint set at fault.
    #[error("infeasible problem: {family}: {msg}")]
    Infeasible { family: String, msg: String },
    /// The solver did not reach a valid optimum.
    #[error("solver failure: {0}")]
    Solver(String),

    // --- output (exit 2) ---
    /// An output could not be encoded (the file system error itself is [`Error::Io`]).
    #[error("{}: cannot encode the output: {msg}", path.display())]
    Output { path: PathBuf, msg: String },

    // --- checks (exit 1) ---
    /// A check of the data or of a comparison did not hold; the run itself worked.
    #[error("check failed: {0}")]
    Check(String),
}

/// Result alias used across the library.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// The process exit code of the CLI contract for this error.
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Check(_) => 1,
            Error::Infeasible { .. } | Error::Solver(_) => 3,
            Error::Io { .. }
            | Error::Mcap { .. }
            | Error::Unrecognised { .. }
            | Error::Input { .. }
            | Error::NoTelemetry { .. }
            | Error::Usage(_)
            | Error::Model { .. }
            | Error::Output { .. } => 2,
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

    /// An error of the MCAP writer on the output `path`: an OS error keeps its own wording
    /// (a full disk says so), anything else is an [`Error::Output`]. (A writer's error is
    /// never "not a readable MCAP file".)
    pub fn mcap_write(path: impl AsRef<Path>, e: mcap::McapError) -> Self {
        match e {
            mcap::McapError::Io(source) => Error::io(path, source),
            e => Error::output(path, e.to_string()),
        }
    }

    /// Shorthand for [`Error::Model`].
    pub fn model(item: impl Into<String>, msg: impl Into<String>) -> Self {
        Error::Model {
            item: item.into(),
            msg: msg.into(),
        }
    }

    /// Shorthand for [`Error::Output`].
    pub fn output(path: impl AsRef<Path>, msg: impl Into<String>) -> Self {
        Error::Output {
            path: path.as_ref().to_path_buf(),
            msg: msg.into(),
        }
    }

    /// This error with a file named in it, for model faults found in data that came from
    /// `path` (a fit of a GL table, a solve of a curvature file): they become
    /// [`Error::Input`] so the user learns which file to fix. Other errors are unchanged.
    pub fn in_file(self, path: impl AsRef<Path>) -> Self {
        match self {
            Error::Model { item, msg } => Error::input(path, item, msg),
            e => e,
        }
    }
}
