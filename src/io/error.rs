//! The error every reader and writer returns: the file and what is wrong with it.

use crate::volume::VolumeError;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// A read or write failure, naming the file.
#[derive(Debug, Error)]
#[error("{}: {problem}", path.display())]
pub struct FileError {
    /// The file concerned.
    pub path: PathBuf,
    /// What is wrong with it.
    pub problem: Problem,
}

impl FileError {
    /// Attaches a path to a problem.
    pub fn new(path: impl AsRef<Path>, problem: impl Into<Problem>) -> Self {
        Self {
            path: path.as_ref().to_path_buf(),
            problem: problem.into(),
        }
    }
}

/// What is wrong with a file.
#[derive(Debug, Error)]
pub enum Problem {
    /// The operating system refused (missing file, permission…).
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// A header field is missing or malformed.
    #[error("header field `{field}`: {message}")]
    Field {
        /// The field name as written in the format.
        field: String,
        /// What was expected.
        message: String,
    },
    /// The file is not in the format its name or magic says.
    #[error("not a valid {format} file: {message}")]
    Format {
        /// Format name.
        format: &'static str,
        /// What was found.
        message: String,
    },
    /// A feature of the format that rhinomorph does not read.
    #[error("unsupported: {0}")]
    Unsupported(String),
    /// The header claims more samples than the configured limit allows.
    #[error(
        "header claims {claimed} samples, more than the limit of {limit} \
         (raise it with --max-voxels if the file is genuine)"
    )]
    TooLarge {
        /// Samples the header claims.
        claimed: u128,
        /// The configured limit.
        limit: u64,
    },
    /// The data end before the header's sizes are filled.
    #[error("data are truncated: the header needs {expected} bytes, only {actual} present")]
    Truncated {
        /// Bytes the header needs.
        expected: u64,
        /// Bytes present.
        actual: u64,
    },
    /// There are more data than the header's sizes account for.
    #[error("the data hold more than the {expected} bytes the header's sizes need")]
    TooMuchData {
        /// Bytes the header needs.
        expected: u64,
    },
    /// A compressed stream is corrupt.
    #[error("corrupt compressed data: {0}")]
    Compression(String),
    /// The geometry is invalid.
    #[error("{0}")]
    Geometry(#[from] VolumeError),
    /// Any other content problem.
    #[error("{0}")]
    Content(String),
}

/// Result of reading or writing one file.
pub type FileResult<T> = Result<T, FileError>;
