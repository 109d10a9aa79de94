//! Why a reference could not be built: the error every reference kind's construction returns.

use std::path::PathBuf;

use sbw_config::FieldError;
use thiserror::Error;

/// Why a reference could not be built.
#[derive(Debug, Error)]
pub enum ReferenceError {
    /// A parameter is outside its range or not finite (its path is relative to the reference
    /// table: `omega`, `transition.rate`, `steps[2]`).
    #[error("reference: {0}")]
    Field(#[from] FieldError),
    /// A line of a CSV reference could not be used.
    #[error("reference CSV, line {line}: {message}")]
    Csv {
        /// 1-based line number in the file.
        line: usize,
        /// What is wrong with it.
        message: String,
    },
    /// The CSV file could not be read.
    #[error("reference CSV {}: {source}", path.display())]
    Io {
        /// The path as configured.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
}
