//! Time series as CSV: a header line naming the columns, then one line of
//! numbers per row.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Writing a CSV time series failed.
#[derive(Debug, thiserror::Error)]
pub enum CsvError {
    /// The file could not be created or written.
    #[error("cannot write `{}`: {source}", path.display())]
    Io {
        /// The CSV file.
        path: PathBuf,
        /// Underlying I/O error.
        source: std::io::Error,
    },
    /// A row does not have one value per column.
    #[error("row has {found} values but the header names {expected} columns")]
    ColumnCount {
        /// Number of columns in the header.
        expected: usize,
        /// Number of values in the row.
        found: usize,
    },
}

/// A buffered CSV writer with a fixed set of columns.
#[derive(Debug)]
pub struct CsvWriter {
    path: PathBuf,
    out: BufWriter<File>,
    columns: usize,
}

impl CsvWriter {
    /// Creates (truncates) `path` and writes the header `columns`.
    pub fn create(path: impl AsRef<Path>, columns: &[&str]) -> Result<Self, CsvError> {
        let path = path.as_ref().to_path_buf();
        let file = File::create(&path).map_err(|source| CsvError::Io {
            path: path.clone(),
            source,
        })?;
        let mut writer = Self {
            path,
            out: BufWriter::new(file),
            columns: columns.len(),
        };
        let header = columns.join(",");
        writer.line(format_args!("{header}"))?;
        Ok(writer)
    }

    /// Appends one row; each value is written in Rust's shortest
    /// round-trip form.
    pub fn row(&mut self, values: &[f64]) -> Result<(), CsvError> {
        if values.len() != self.columns {
            return Err(CsvError::ColumnCount {
                expected: self.columns,
                found: values.len(),
            });
        }
        let line = values
            .iter()
            .map(f64::to_string)
            .collect::<Vec<_>>()
            .join(",");
        self.line(format_args!("{line}"))
    }

    /// Flushes buffered rows to the file.
    pub fn flush(&mut self) -> Result<(), CsvError> {
        self.out.flush().map_err(|source| CsvError::Io {
            path: self.path.clone(),
            source,
        })
    }

    fn line(&mut self, text: std::fmt::Arguments<'_>) -> Result<(), CsvError> {
        writeln!(self.out, "{text}").map_err(|source| CsvError::Io {
            path: self.path.clone(),
            source,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_round_trip_through_the_file() {
        let path = std::env::temp_dir().join(format!("sphaptic-csv-{}.csv", std::process::id()));
        let mut csv = CsvWriter::create(&path, &["time", "force"]).unwrap();
        csv.row(&[0.0, 1.5]).unwrap();
        csv.row(&[0.001, -2.25e-9]).unwrap();
        assert!(matches!(
            csv.row(&[1.0]),
            Err(CsvError::ColumnCount {
                expected: 2,
                found: 1
            })
        ));
        csv.flush().unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "time,force");
        let parsed: Vec<f64> = lines[2].split(',').map(|v| v.parse().unwrap()).collect();
        assert_eq!(parsed, vec![0.001, -2.25e-9]);
        assert_eq!(lines.len(), 3);
        std::fs::remove_file(path).unwrap();
    }
}
