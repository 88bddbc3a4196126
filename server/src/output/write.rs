//! Atomic file writes and the error every output writer reports.

use std::io;
use std::path::{Path, PathBuf};

/// Writing an output file failed.
#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    /// The file or its directory could not be created, written or renamed.
    #[error("cannot write `{}`: {source}", path.display())]
    Io {
        /// File (or directory) being written.
        path: PathBuf,
        /// Underlying I/O error.
        source: io::Error,
    },
    /// A point-data array does not have one value (or vector) per point.
    #[error("array `{array}` has {found} values but the dataset has {expected} points")]
    ArrayLength {
        /// Name of the array.
        array: String,
        /// Number of points.
        expected: usize,
        /// Number of tuples in the array.
        found: usize,
    },
    /// A polygon refers to a point that does not exist.
    #[error("polygon {poly} refers to point {index} but the dataset has {points} points")]
    PolyIndex {
        /// Index of the polygon.
        poly: usize,
        /// Offending point index.
        index: u32,
        /// Number of points.
        points: usize,
    },
    /// Two parts of one frame (or two static parts) share a name.
    #[error("part name `{name}` is used twice; part names must be unique")]
    DuplicatePart {
        /// The repeated name.
        name: String,
    },
    /// A part or series name would not make a plain file name (use ASCII
    /// letters, digits, `_` and `-`).
    #[error("`{name}` is not a valid part or series name; use ASCII letters, digits, `_` and `-`")]
    InvalidName {
        /// The rejected name.
        name: String,
    },
    /// A frame's row of `frames.csv` could not be written.
    #[error(transparent)]
    Csv(Box<super::csv::CsvError>),
}

impl WriteError {
    /// Wraps an I/O error with the path it concerns.
    pub fn io(path: &Path, source: io::Error) -> Self {
        Self::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// Writes `bytes` to `path` through a temporary file in the same directory
/// and a rename, so readers see either the old file or the whole new one.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
    let mut tmp_name = path.file_name().unwrap_or_default().to_os_string();
    tmp_name.push(".tmp");
    let tmp = path.with_file_name(tmp_name);
    std::fs::write(&tmp, bytes).map_err(|e| WriteError::io(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| WriteError::io(path, e))
}

/// Checks that `name` is usable inside a file name: non-empty ASCII
/// letters, digits, `_` and `-`.
pub fn check_name(name: &str) -> Result<(), WriteError> {
    let valid = !name.is_empty()
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
    if valid {
        Ok(())
    } else {
        Err(WriteError::InvalidName {
            name: name.to_owned(),
        })
    }
}
