//! Errors the engine reports. The bindings turn each into a Python exception.

use std::fmt;

/// Everything that can go wrong inside the engine. Each variant carries a message that names
/// the offending parameter and its value, so the user can act on it.
#[derive(Debug, Clone, PartialEq)]
pub enum Error {
    /// A parameter is outside its domain (negative step, zero-size image, ...).
    InvalidArgument(String),
    /// The render was cancelled through its [`crate::progress::Progress`] handle.
    Cancelled,
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::InvalidArgument(m) => write!(f, "{m}"),
            Error::Cancelled => write!(f, "the render was cancelled"),
        }
    }
}

impl std::error::Error for Error {}

pub type Result<T> = std::result::Result<T, Error>;

/// Shorthand for returning an [`Error::InvalidArgument`].
pub(crate) fn invalid<T>(msg: impl Into<String>) -> Result<T> {
    Err(Error::InvalidArgument(msg.into()))
}
