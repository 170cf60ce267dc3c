//! Typed errors of the library. Each names the offending input so that the binary can print a
//! message a user can act on; only the binary decides how to print them.

use thiserror::Error;

/// Every failure the library can report.
#[derive(Debug, Error)]
pub enum Error {
    /// A parameter is out of its physical range or not finite.
    #[error("invalid value for `{field}`: {value} ({reason})")]
    InvalidParameter {
        field: &'static str,
        value: String,
        reason: String,
    },
    /// A user's contact-normal list is malformed.
    #[error("invalid contact normals: {0}")]
    InvalidNormals(String),
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// A textual input (range, vector, file line) could not be parsed.
    #[error("cannot parse `{field}` from {input:?}: {reason}")]
    Parse {
        field: &'static str,
        input: String,
        reason: String,
    },
    /// A feature the lattice description asks for is not implemented yet.
    #[error("unsupported: {0}")]
    Unsupported(String),
    /// A numerical method failed (should not happen for valid input; reported, never hidden).
    #[error("numerical failure: {0}")]
    Numerical(String),
}

/// Shorthand for results of this crate.
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// Helper for [`Error::InvalidParameter`].
    pub fn invalid(
        field: &'static str,
        value: impl std::fmt::Display,
        reason: impl Into<String>,
    ) -> Self {
        Error::InvalidParameter {
            field,
            value: value.to_string(),
            reason: reason.into(),
        }
    }
}
