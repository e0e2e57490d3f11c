//! The library's error type: one enum whose variants carry the context a user needs to fix the input.

use std::path::PathBuf;

/// Result alias used throughout the library.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Every way the library can fail. Each message names the file or value, the place and the fix.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Reading or writing a file failed.
    #[error("{path}: {error}")]
    Io {
        /// The file involved.
        path: PathBuf,
        /// The underlying error (shown in the message, so not chained again).
        error: std::io::Error,
    },
    /// A mesh file could not be read or is not a valid closed solid.
    #[error("{path}: {message}")]
    Mesh {
        /// The mesh file.
        path: PathBuf,
        /// What is wrong and how to fix it.
        message: String,
    },
    /// A command-line value or option combination is invalid.
    #[error("{0}")]
    Invalid(String),
    /// The request is well formed but no design meets it (`PATH: no design: why`); its own
    /// variant so callers tell it from a bad value without reading the text.
    #[error("{0}")]
    Infeasible(String),
    /// A serial port could not be opened or failed.
    #[error("serial port {port}: {message}")]
    Port {
        /// The device path (or `sim`).
        port: String,
        /// What went wrong and what to check.
        message: String,
    },
    /// Streaming to the controller stopped: an error, alarm, interrupt or lost link. The message
    /// names the line, GRBL's meaning and how to resume.
    #[error("{0}")]
    Stream(String),
    /// An invariant of buoyant's own geometry failed: buoyant's fault, not the input's. The
    /// message says where, and asks for the input so the case can be fixed.
    #[error(
        "internal error in buoyant ({stage}): {message}. This is a fault in buoyant, not in \
         your file: please report it to the buoyant developers with the mesh file and the \
         command line"
    )]
    Internal {
        /// The stage that failed (e.g. "slicing layer 12").
        stage: String,
        /// What failed.
        message: String,
    },
    /// The caller asked the work to stop (a design cancelled from the web page).
    #[error("{0} cancelled")]
    Cancelled(&'static str),
}

impl Error {
    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            error: source,
        }
    }
    /// An internal error in `stage` (buoyant's fault; see [`Error::Internal`]).
    pub fn internal(stage: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Internal {
            stage: stage.into(),
            message: message.into(),
        }
    }
    /// A mesh error on `path`.
    pub fn mesh(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Error::Mesh {
            path: path.into(),
            message: message.into(),
        }
    }
}
