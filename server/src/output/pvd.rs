//! ParaView `.pvd` collections: which file holds which part at which time.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::vtk::escape;
use super::write::{WriteError, write_atomically};

/// One dataset of the series.
#[derive(Clone, Debug, PartialEq)]
pub struct PvdEntry {
    /// Simulated time of the frame (s).
    pub time: f64,
    /// Part name (shown as the block name in ParaView).
    pub part: String,
    /// File, relative to the `.pvd`'s directory, with `/` separators.
    pub file: String,
}

/// A `.pvd` collection file and its entries. Each part gets a stable
/// integer `part` index (its order of first appearance) as the reader
/// requires, and its name in the `name` attribute.
#[derive(Clone, Debug)]
pub struct PvdCollection {
    path: PathBuf,
    entries: Vec<PvdEntry>,
    parts: Vec<String>,
}

impl PvdCollection {
    /// An empty collection to be written at `path`.
    pub fn new(path: impl Into<PathBuf>) -> Self {
        Self {
            path: path.into(),
            entries: Vec::new(),
            parts: Vec::new(),
        }
    }

    /// Path of the `.pvd` file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Entries in the order they were added.
    pub fn entries(&self) -> &[PvdEntry] {
        &self.entries
    }

    /// Adds an entry (written by the next [`PvdCollection::write`]).
    pub fn push(&mut self, entry: PvdEntry) {
        if !self.parts.contains(&entry.part) {
            self.parts.push(entry.part.clone());
        }
        self.entries.push(entry);
    }

    /// The collection as XML.
    pub fn to_xml(&self) -> String {
        let mut xml = String::from(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" \
             byte_order=\"LittleEndian\">\n  <Collection>\n",
        );
        for entry in &self.entries {
            let part = self
                .parts
                .iter()
                .position(|p| *p == entry.part)
                .unwrap_or(0);
            let _ = writeln!(
                xml,
                "    <DataSet timestep=\"{}\" group=\"\" part=\"{part}\" name=\"{}\" file=\"{}\"/>",
                entry.time,
                escape(&entry.part),
                escape(&entry.file)
            );
        }
        xml.push_str("  </Collection>\n</VTKFile>\n");
        xml
    }

    /// Rewrites the whole `.pvd` atomically (temporary file + rename), so a
    /// reader of a running series always sees a complete collection.
    pub fn write(&self) -> Result<(), WriteError> {
        write_atomically(&self.path, self.to_xml().as_bytes())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::vtk::read_back::assert_well_formed;

    #[test]
    fn collection_lists_every_entry_with_stable_part_indices() {
        let mut pvd = PvdCollection::new("unused.pvd");
        for (time, part) in [
            (0.0, "fluid"),
            (0.0, "wall"),
            (0.01, "fluid"),
            (0.01, "wall"),
        ] {
            pvd.push(PvdEntry {
                time,
                part: part.to_owned(),
                file: format!("frames/{part}_{time}.vtu"),
            });
        }
        let xml = pvd.to_xml();
        assert_well_formed(&xml);
        assert_eq!(xml.matches("<DataSet ").count(), 4);
        assert_eq!(xml.matches("part=\"0\" name=\"fluid\"").count(), 2);
        assert_eq!(xml.matches("part=\"1\" name=\"wall\"").count(), 2);
        assert!(xml.contains("timestep=\"0.01\""));
    }
}
