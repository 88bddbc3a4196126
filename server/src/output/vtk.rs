//! VTK XML datasets: point clouds as UnstructuredGrid (`.vtu`, one
//! `VTK_VERTEX` cell per point) and surfaces as PolyData (`.vtp`), both
//! with named `Float32` point-data arrays in inline base64 "binary" format
//! (see the [`output`](super) module docs).

use std::fmt::Write as _;
use std::path::Path;

use nalgebra::SVector;

use super::base64;
use super::write::{WriteError, write_atomically};

/// VTK cell type of a single point.
const VTK_VERTEX: u8 = 1;

/// Pads `D`-dimensional points or vectors (D ≤ 3) to 3 components with
/// zeros, the form VTK wants for 2D data (z = 0).
pub fn to_xyz<const D: usize>(values: &[SVector<f32, D>]) -> Vec<[f32; 3]> {
    values
        .iter()
        .map(|v| {
            let mut xyz = [0.0; 3];
            for (out, c) in xyz.iter_mut().zip(v.iter()) {
                *out = *c;
            }
            xyz
        })
        .collect()
}

/// A named point-data array: one scalar or one 3-vector per point.
#[derive(Clone, Debug, PartialEq)]
pub struct PointArray {
    /// Array name shown in ParaView.
    pub name: String,
    /// Values per point: 1 (scalar) or 3 (vector).
    pub components: usize,
    /// `components` values per point, point after point.
    pub values: Vec<f32>,
}

impl PointArray {
    /// A scalar per point.
    pub fn scalars(name: impl Into<String>, values: Vec<f32>) -> Self {
        Self {
            name: name.into(),
            components: 1,
            values,
        }
    }

    /// A 3-vector per point.
    pub fn vectors(name: impl Into<String>, values: &[[f32; 3]]) -> Self {
        Self {
            name: name.into(),
            components: 3,
            values: values.iter().flatten().copied().collect(),
        }
    }

    /// Number of tuples (points) the array holds.
    pub fn len(&self) -> usize {
        self.values.len() / self.components.max(1)
    }

    /// Whether the array holds no tuple.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Geometry and point data of one part of a frame.
#[derive(Clone, Debug, PartialEq)]
pub enum Dataset {
    /// A point cloud (particles), written as `.vtu`.
    Points {
        /// Point positions (m).
        positions: Vec<[f32; 3]>,
        /// Point-data arrays, one tuple per point.
        arrays: Vec<PointArray>,
    },
    /// A polygon surface (walls, body meshes), written as `.vtp`.
    Poly {
        /// Vertex positions (m).
        positions: Vec<[f32; 3]>,
        /// Cells as lists of vertex indices: two make a line (a 2D wall
        /// segment), three or more a polygon.
        polys: Vec<Vec<u32>>,
        /// Point-data arrays, one tuple per vertex.
        arrays: Vec<PointArray>,
    },
}

impl Dataset {
    /// File extension ParaView expects for this dataset (`vtu` or `vtp`).
    pub fn extension(&self) -> &'static str {
        match self {
            Self::Points { .. } => "vtu",
            Self::Poly { .. } => "vtp",
        }
    }

    /// Serialises the dataset as a VTK XML document.
    pub fn to_xml(&self) -> Result<String, WriteError> {
        match self {
            Self::Points { positions, arrays } => vtu_xml(positions, arrays),
            Self::Poly {
                positions,
                polys,
                arrays,
            } => vtp_xml(positions, polys, arrays),
        }
    }

    /// Writes the dataset to `path` atomically; returns the bytes written.
    pub fn write(&self, path: &Path) -> Result<usize, WriteError> {
        let xml = self.to_xml()?;
        write_atomically(path, xml.as_bytes())?;
        Ok(xml.len())
    }
}

/// UnstructuredGrid document: the points, one `VTK_VERTEX` cell each.
fn vtu_xml(positions: &[[f32; 3]], arrays: &[PointArray]) -> Result<String, WriteError> {
    check_arrays(positions.len(), arrays)?;
    let n = positions.len();
    let mut xml = header("UnstructuredGrid");
    let _ = writeln!(
        xml,
        "    <Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{n}\">"
    );
    point_data(&mut xml, arrays);
    points(&mut xml, positions);
    xml.push_str("      <Cells>\n");
    let ids: Vec<i64> = (0..n as i64).collect();
    let offsets: Vec<i64> = (1..=n as i64).collect();
    data_array(
        &mut xml,
        "Int64",
        Some("connectivity"),
        1,
        &int64_bytes(&ids),
    );
    data_array(
        &mut xml,
        "Int64",
        Some("offsets"),
        1,
        &int64_bytes(&offsets),
    );
    data_array(&mut xml, "UInt8", Some("types"), 1, &vec![VTK_VERTEX; n]);
    xml.push_str("      </Cells>\n");
    footer(&mut xml, "UnstructuredGrid");
    Ok(xml)
}

/// PolyData document: the vertices and their polygons.
fn vtp_xml(
    positions: &[[f32; 3]],
    polys: &[Vec<u32>],
    arrays: &[PointArray],
) -> Result<String, WriteError> {
    check_arrays(positions.len(), arrays)?;
    for (p, poly) in polys.iter().enumerate() {
        if let Some(&index) = poly.iter().find(|&&i| i as usize >= positions.len()) {
            return Err(WriteError::PolyIndex {
                poly: p,
                index,
                points: positions.len(),
            });
        }
    }
    // Two-index cells (2D walls) are lines, larger ones polygons.
    let (lines, polys): (Vec<&Vec<u32>>, Vec<&Vec<u32>>) = polys.iter().partition(|c| c.len() == 2);
    let mut xml = header("PolyData");
    let _ = writeln!(
        xml,
        "    <Piece NumberOfPoints=\"{}\" NumberOfVerts=\"0\" NumberOfLines=\"{}\" \
         NumberOfStrips=\"0\" NumberOfPolys=\"{}\">",
        positions.len(),
        lines.len(),
        polys.len()
    );
    point_data(&mut xml, arrays);
    points(&mut xml, positions);
    if !lines.is_empty() {
        cell_block(&mut xml, "Lines", &lines);
    }
    cell_block(&mut xml, "Polys", &polys);
    footer(&mut xml, "PolyData");
    Ok(xml)
}

/// A `<Lines>` or `<Polys>` block: connectivity and end offsets.
fn cell_block(xml: &mut String, tag: &str, cells: &[&Vec<u32>]) {
    let _ = writeln!(xml, "      <{tag}>");
    let connectivity: Vec<i64> = cells
        .iter()
        .copied()
        .flatten()
        .map(|&i| i64::from(i))
        .collect();
    let offsets: Vec<i64> = cells
        .iter()
        .scan(0i64, |end, cell| {
            *end += cell.len() as i64;
            Some(*end)
        })
        .collect();
    data_array(
        xml,
        "Int64",
        Some("connectivity"),
        1,
        &int64_bytes(&connectivity),
    );
    data_array(xml, "Int64", Some("offsets"), 1, &int64_bytes(&offsets));
    let _ = writeln!(xml, "      </{tag}>");
}

fn check_arrays(points: usize, arrays: &[PointArray]) -> Result<(), WriteError> {
    for array in arrays {
        let whole = array.components > 0 && array.values.len() % array.components == 0;
        if !whole || array.len() != points {
            return Err(WriteError::ArrayLength {
                array: array.name.clone(),
                expected: points,
                found: array.values.len() / array.components.max(1),
            });
        }
    }
    Ok(())
}

fn header(kind: &str) -> String {
    format!(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"{kind}\" version=\"1.0\" \
         byte_order=\"LittleEndian\" header_type=\"UInt64\">\n  <{kind}>\n"
    )
}

fn footer(xml: &mut String, kind: &str) {
    let _ = write!(xml, "    </Piece>\n  </{kind}>\n</VTKFile>\n");
}

fn point_data(xml: &mut String, arrays: &[PointArray]) {
    xml.push_str("      <PointData>\n");
    for array in arrays {
        data_array(
            xml,
            "Float32",
            Some(&array.name),
            array.components,
            &float32_bytes(&array.values),
        );
    }
    xml.push_str("      </PointData>\n");
}

fn points(xml: &mut String, positions: &[[f32; 3]]) {
    xml.push_str("      <Points>\n");
    let flat: Vec<f32> = positions.iter().flatten().copied().collect();
    data_array(xml, "Float32", None, 3, &float32_bytes(&flat));
    xml.push_str("      </Points>\n");
}

/// One `<DataArray>` in inline binary format: base64 of the `UInt64` byte
/// count, then base64 of the bytes.
fn data_array(xml: &mut String, kind: &str, name: Option<&str>, components: usize, bytes: &[u8]) {
    let _ = write!(xml, "        <DataArray type=\"{kind}\"");
    if let Some(name) = name {
        let _ = write!(xml, " Name=\"{}\"", escape(name));
    }
    let _ = write!(
        xml,
        " NumberOfComponents=\"{components}\" format=\"binary\">"
    );
    base64::encode_into(&(bytes.len() as u64).to_le_bytes(), xml);
    base64::encode_into(bytes, xml);
    xml.push_str("</DataArray>\n");
}

fn float32_bytes(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

fn int64_bytes(values: &[i64]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// Escapes the XML special characters of an attribute value.
pub(crate) fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            _ => out.push(c),
        }
    }
    out
}

/// Minimal reader for the files written here, for tests: tag balance and
/// the decoded payload of named arrays.
#[cfg(test)]
pub(crate) mod read_back {
    use crate::output::base64;

    /// Checks that every element opened is closed in order (comments,
    /// declarations and self-closing tags aside); panics otherwise.
    pub(crate) fn assert_well_formed(xml: &str) {
        let mut stack: Vec<String> = Vec::new();
        let mut rest = xml;
        while let Some(start) = rest.find('<') {
            let end = rest[start..].find('>').expect("unterminated tag") + start;
            let tag = &rest[start + 1..end];
            rest = &rest[end + 1..];
            if tag.starts_with('?') || tag.starts_with('!') || tag.ends_with('/') {
                continue;
            }
            if let Some(name) = tag.strip_prefix('/') {
                assert_eq!(stack.pop().as_deref(), Some(name), "mismatched </{name}>");
            } else {
                stack.push(tag.split_whitespace().next().unwrap().to_owned());
            }
        }
        assert!(stack.is_empty(), "unclosed elements {stack:?}");
    }

    /// Attribute `key` of the first tag that contains `marker`.
    pub(crate) fn attribute<'a>(xml: &'a str, marker: &str, key: &str) -> &'a str {
        let at = xml.find(marker).expect("marker present");
        let tag_end = xml[at..].find('>').unwrap() + at;
        let tag_start = xml[..at].rfind('<').unwrap();
        let tag = &xml[tag_start..tag_end];
        let pattern = format!(" {key}=\"");
        let value_start = tag.find(&pattern).expect("attribute present") + pattern.len();
        let value_end = tag[value_start..].find('"').unwrap() + value_start;
        &tag[value_start..value_end]
    }

    /// Decoded bytes of the first `<DataArray>` whose opening tag contains
    /// `marker`, checking that the `UInt64` header holds their count.
    pub(crate) fn payload(xml: &str, marker: &str) -> Vec<u8> {
        let at = xml.find(marker).expect("array present");
        let open_end = xml[at..].find('>').unwrap() + at + 1;
        let close = xml[open_end..].find("</DataArray>").unwrap() + open_end;
        let text = &xml[open_end..close];
        // An 8-byte header encodes to 12 characters on its own.
        let header = base64::decode(&text[..12]).unwrap();
        let count = u64::from_le_bytes(header.try_into().unwrap()) as usize;
        let data = base64::decode(&text[12..]).unwrap();
        assert_eq!(data.len(), count, "header byte count");
        data
    }

    pub(crate) fn floats(xml: &str, marker: &str) -> Vec<f32> {
        payload(xml, marker)
            .chunks(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
            .collect()
    }

    pub(crate) fn int64s(xml: &str, marker: &str) -> Vec<i64> {
        payload(xml, marker)
            .chunks(8)
            .map(|c| i64::from_le_bytes(c.try_into().unwrap()))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::read_back::*;
    use super::*;
    use nalgebra::Vector2;

    fn temp_dir(test: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("sphaptic-vtk-{test}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn vtu_round_trips_positions_and_point_data() {
        let positions = vec![[0.0, 1.0, 2.0], [-1.5, 0.25, 1e-7], [3.0, -4.0, 5.5]];
        let density = vec![1000.0, 1000.5, 999.25];
        let velocity = [[1.0, 0.0, 0.0], [0.0, -2.0, 0.0], [0.5, 0.5, f32::MAX]];
        let dataset = Dataset::Points {
            positions: positions.clone(),
            arrays: vec![
                PointArray::scalars("density", density.clone()),
                PointArray::vectors("velocity", &velocity),
            ],
        };
        let dir = temp_dir("vtu");
        let path = dir.join("fluid.vtu");
        dataset.write(&path).unwrap();
        let xml = std::fs::read_to_string(&path).unwrap();
        assert_well_formed(&xml);
        assert_eq!(attribute(&xml, "<Piece", "NumberOfPoints"), "3");
        assert_eq!(
            attribute(&xml, "Name=\"velocity\"", "NumberOfComponents"),
            "3"
        );
        let flat: Vec<f32> = positions.iter().flatten().copied().collect();
        let velocity_flat: Vec<f32> = velocity.iter().flatten().copied().collect();
        assert_eq!(floats(&xml, "Name=\"velocity\""), velocity_flat);
        let points_at = xml.find("<Points>").unwrap();
        assert_eq!(floats(&xml[points_at..], "<DataArray"), flat);
        assert_eq!(floats(&xml, "Name=\"density\""), density);
        assert_eq!(int64s(&xml, "Name=\"connectivity\""), vec![0, 1, 2]);
        assert_eq!(int64s(&xml, "Name=\"offsets\""), vec![1, 2, 3]);
        assert_eq!(payload(&xml, "Name=\"types\""), vec![VTK_VERTEX; 3]);
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn vtp_round_trips_mixed_polygons() {
        let positions = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
        ];
        let polys = vec![vec![0, 1, 2], vec![0, 2, 3], vec![0, 1, 2, 3]];
        let dataset = Dataset::Poly {
            positions: positions.clone(),
            polys,
            arrays: vec![PointArray::scalars("pressure", vec![1.0, 2.0, 3.0, 4.0])],
        };
        let xml = dataset.to_xml().unwrap();
        assert_well_formed(&xml);
        assert_eq!(attribute(&xml, "<Piece", "NumberOfPolys"), "3");
        assert_eq!(
            int64s(&xml, "Name=\"connectivity\""),
            vec![0, 1, 2, 0, 2, 3, 0, 1, 2, 3]
        );
        assert_eq!(int64s(&xml, "Name=\"offsets\""), vec![3, 6, 10]);
        assert_eq!(floats(&xml, "Name=\"pressure\""), vec![1.0, 2.0, 3.0, 4.0]);
        let points_at = xml.find("<Points>").unwrap();
        let flat: Vec<f32> = positions.iter().flatten().copied().collect();
        assert_eq!(floats(&xml[points_at..], "<DataArray"), flat);
    }

    #[test]
    fn two_dimensional_data_is_written_with_zero_z() {
        let xyz = to_xyz(&[Vector2::new(1.0f32, 2.0), Vector2::new(-3.0, 4.0)]);
        assert_eq!(xyz, vec![[1.0, 2.0, 0.0], [-3.0, 4.0, 0.0]]);
    }

    #[test]
    fn inconsistent_datasets_are_rejected() {
        let short = Dataset::Points {
            positions: vec![[0.0; 3]; 2],
            arrays: vec![PointArray::scalars("density", vec![1.0])],
        };
        assert!(matches!(
            short.to_xml(),
            Err(WriteError::ArrayLength {
                expected: 2,
                found: 1,
                ..
            })
        ));
        let dangling = Dataset::Poly {
            positions: vec![[0.0; 3]; 3],
            polys: vec![vec![0, 1, 3]],
            arrays: vec![],
        };
        assert!(matches!(
            dangling.to_xml(),
            Err(WriteError::PolyIndex { index: 3, .. })
        ));
    }

    #[test]
    fn array_names_are_escaped() {
        let dataset = Dataset::Points {
            positions: vec![[0.0; 3]],
            arrays: vec![PointArray::scalars("a<b & \"c\"", vec![1.0])],
        };
        let xml = dataset.to_xml().unwrap();
        assert_well_formed(&xml);
        assert!(xml.contains("Name=\"a&lt;b &amp; &quot;c&quot;\""));
    }
}
