//! The one error type of the library.
//!
//! Every message names the file it is about and what is wrong with it, because
//! a user running an overnight campaign reads only the last line of a log.
//! [`Error::exit_code`] maps the error to the CLI's exit code: 2 for bad input
//! (the user can fix it), 1 for an internal failure (we have to).

use std::path::{Path, PathBuf};

/// Result alias used throughout the crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything that can go wrong in umbral.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// An operating-system I/O error on a named file.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file being read or written.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The input is malformed, inconsistent or unusable; `what` says why and,
    /// where it applies, where (line, point index, byte offset).
    #[error("{}: {what}", path.display())]
    BadInput {
        /// The offending file.
        path: PathBuf,
        /// A human sentence saying what is wrong.
        what: String,
    },
    /// A command-line usage problem that is not about one file.
    #[error("{0}")]
    Usage(String),
    /// A bug or an unexpected internal state.
    #[error("internal error: {0}")]
    Internal(String),
}

impl Error {
    /// Builds a [`Error::BadInput`] for `path`.
    pub fn bad_input(path: impl AsRef<Path>, what: impl Into<String>) -> Self {
        Error::BadInput {
            path: path.as_ref().to_path_buf(),
            what: what.into(),
        }
    }

    /// Builds a [`Error::Io`] for `path`.
    pub fn io(path: impl AsRef<Path>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.as_ref().to_path_buf(),
            source,
        }
    }

    /// The process exit code this error maps to: 2 for bad input or usage,
    /// 1 for internal failures.
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Io { .. } | Error::BadInput { .. } | Error::Usage(_) => 2,
            Error::Internal(_) => 1,
        }
    }
}
