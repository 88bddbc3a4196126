//! Triangle meshes from files: Wavefront OBJ and STL (ASCII and binary).
//!
//! Walls given as `kind = "mesh"` and the body helper's simplex-mesh duals
//! start from a [`TriangleMesh`]. Triangle orientation is kept as written:
//! the counter-clockwise side (right-hand rule) is the side the normal
//! points to.

use std::collections::HashMap;
use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};

/// An indexed triangle mesh: shared vertex positions (m) and triangles as
/// three indices into `positions`, counter-clockwise seen from the side the
/// normal points to.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TriangleMesh {
    /// Vertex positions (m).
    pub positions: Vec<[f32; 3]>,
    /// Triangles, each three indices into `positions`.
    pub triangles: Vec<[u32; 3]>,
}

/// Why a mesh file could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    /// The file could not be opened or read.
    #[error("Io: cannot read mesh file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating-system error.
        source: std::io::Error,
    },
    /// The file name ends neither in `.obj` nor in `.stl` (case-insensitive).
    #[error("UnsupportedFormat: {path}: mesh files must end in .obj or .stl")]
    UnsupportedFormat {
        /// The file.
        path: PathBuf,
    },
    /// An OBJ line could not be parsed (bad number, too few face indices,
    /// unknown statement, index out of range).
    #[error("ObjSyntax: {path}:{line}: {reason}")]
    ObjSyntax {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong with the line.
        reason: String,
    },
    /// An ASCII STL line could not be parsed.
    #[error("StlSyntax: {path}:{line}: {reason}")]
    StlSyntax {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong with the line.
        reason: String,
    },
    /// A binary STL file is shorter than its triangle count says.
    #[error("StlTruncated: {path}: header announces {expected} triangles, file holds {found}")]
    StlTruncated {
        /// The file.
        path: PathBuf,
        /// Triangles announced in the header.
        expected: usize,
        /// Complete triangles present.
        found: usize,
    },
    /// The file holds no (non-degenerate) triangle.
    #[error("Empty: {path} contains no triangle")]
    Empty {
        /// The file.
        path: PathBuf,
    },
}

/// Relative tolerance used by [`load_mesh`] to merge STL vertices: a fraction
/// of the bounding-box diagonal.
pub const STL_MERGE_RELATIVE_TOLERANCE: f32 = 1e-6;

/// Loads an OBJ or STL file, chosen by its extension. STL vertices closer
/// than [`STL_MERGE_RELATIVE_TOLERANCE`] times the bounding-box diagonal are
/// merged.
pub fn load_mesh(path: &Path) -> Result<TriangleMesh, MeshError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let bytes = std::fs::read(path).map_err(|source| MeshError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    match ext.as_deref() {
        Some("obj") => parse_obj(bytes.as_slice(), path),
        Some("stl") => parse_stl(&bytes, path, None),
        _ => Err(MeshError::UnsupportedFormat {
            path: path.to_path_buf(),
        }),
    }
}

/// Parses Wavefront OBJ text: `v x y z [w]` vertices and `f` faces
/// (`i`, `i/t`, `i/t/n`, `i//n`, negative indices relative to the last
/// vertex); polygons are fan-triangulated from their first vertex. Texture
/// coordinates, normals, groups, objects, smoothing, materials, lines and
/// points are ignored. `path` only names the source in errors.
pub fn parse_obj(reader: impl Read, path: &Path) -> Result<TriangleMesh, MeshError> {
    let err = |line: usize, reason: String| MeshError::ObjSyntax {
        path: path.to_path_buf(),
        line,
        reason,
    };
    let mut mesh = TriangleMesh::default();
    let mut face: Vec<u32> = Vec::new();
    for (number, text) in BufReader::new(reader).lines().enumerate() {
        let line = number + 1;
        let text = text.map_err(|source| MeshError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let text = text.split('#').next().unwrap_or("");
        let mut words = text.split_whitespace();
        let Some(keyword) = words.next() else {
            continue;
        };
        match keyword {
            "v" => {
                let mut p = [0.0f32; 3];
                for (k, c) in p.iter_mut().enumerate() {
                    let word = words
                        .next()
                        .ok_or_else(|| err(line, format!("vertex needs 3 coordinates, got {k}")))?;
                    *c = word
                        .parse()
                        .map_err(|_| err(line, format!("`{word}` is not a number")))?;
                }
                mesh.positions.push(p);
            }
            "f" => {
                face.clear();
                for word in words {
                    let index = word.split('/').next().unwrap_or("");
                    let i: i64 = index
                        .parse()
                        .map_err(|_| err(line, format!("`{word}` is not a vertex index")))?;
                    let n = mesh.positions.len() as i64;
                    let resolved = if i > 0 { i - 1 } else { n + i };
                    if i == 0 || resolved < 0 || resolved >= n {
                        return Err(err(
                            line,
                            format!("vertex index {i} out of range (1..={n} defined so far)"),
                        ));
                    }
                    face.push(resolved as u32);
                }
                if face.len() < 3 {
                    return Err(err(
                        line,
                        format!("face needs at least 3 vertices, got {}", face.len()),
                    ));
                }
                for k in 1..face.len() - 1 {
                    mesh.triangles.push([face[0], face[k], face[k + 1]]);
                }
            }
            "vt" | "vn" | "vp" | "g" | "o" | "s" | "usemtl" | "mtllib" | "l" | "p" => {}
            other => return Err(err(line, format!("unknown statement `{other}`"))),
        }
    }
    if mesh.triangles.is_empty() {
        return Err(MeshError::Empty {
            path: path.to_path_buf(),
        });
    }
    Ok(mesh)
}

/// Parses an STL file (binary when its size matches the binary layout
/// `84 + 50·n` bytes, ASCII otherwise) and merges vertices closer than
/// `merge_tolerance` (m; `None` = [`STL_MERGE_RELATIVE_TOLERANCE`] times the
/// bounding-box diagonal). Triangles that collapse after merging are dropped.
/// `path` only names the source in errors.
pub fn parse_stl(
    bytes: &[u8],
    path: &Path,
    merge_tolerance: Option<f32>,
) -> Result<TriangleMesh, MeshError> {
    let soup = if is_binary_stl(bytes) {
        parse_stl_binary(bytes, path)?
    } else {
        parse_stl_ascii(bytes, path)?
    };
    let mesh = merge_vertices(&soup, merge_tolerance);
    if mesh.triangles.is_empty() {
        return Err(MeshError::Empty {
            path: path.to_path_buf(),
        });
    }
    Ok(mesh)
}

/// Whether `bytes` has exactly the size a binary STL with the triangle count
/// in its header would have.
fn is_binary_stl(bytes: &[u8]) -> bool {
    if bytes.len() < 84 {
        return false;
    }
    let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as usize;
    bytes.len() == 84 + 50 * n || !bytes.starts_with(b"solid")
}

/// Triangles of a binary STL, as a soup of corner positions.
fn parse_stl_binary(bytes: &[u8], path: &Path) -> Result<Vec<[[f32; 3]; 3]>, MeshError> {
    let truncated = |expected, found| MeshError::StlTruncated {
        path: path.to_path_buf(),
        expected,
        found,
    };
    if bytes.len() < 84 {
        return Err(truncated(0, 0));
    }
    let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as usize;
    let found = (bytes.len() - 84) / 50;
    if found < n {
        return Err(truncated(n, found));
    }
    let f = |o: usize| f32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]);
    Ok((0..n)
        .map(|t| {
            // 12 bytes of facet normal, then three corners of 12 bytes.
            let base = 84 + 50 * t + 12;
            std::array::from_fn(|c| std::array::from_fn(|k| f(base + 12 * c + 4 * k)))
        })
        .collect())
}

/// Triangles of an ASCII STL (`vertex x y z` lines grouped by three within
/// `facet`/`endfacet`), as a soup of corner positions.
fn parse_stl_ascii(bytes: &[u8], path: &Path) -> Result<Vec<[[f32; 3]; 3]>, MeshError> {
    let err = |line: usize, reason: String| MeshError::StlSyntax {
        path: path.to_path_buf(),
        line,
        reason,
    };
    let mut soup = Vec::new();
    let mut corners: Vec<[f32; 3]> = Vec::with_capacity(3);
    for (number, text) in bytes.lines().enumerate() {
        let line = number + 1;
        let text = text.map_err(|source| MeshError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let mut words = text.split_whitespace();
        match words.next() {
            Some("vertex") => {
                let mut p = [0.0f32; 3];
                for c in p.iter_mut() {
                    let word = words
                        .next()
                        .ok_or_else(|| err(line, "vertex needs 3 coordinates".into()))?;
                    *c = word
                        .parse()
                        .map_err(|_| err(line, format!("`{word}` is not a number")))?;
                }
                corners.push(p);
            }
            Some("endloop") => {
                if corners.len() != 3 {
                    return Err(err(
                        line,
                        format!("facet has {} vertices, expected 3", corners.len()),
                    ));
                }
                soup.push([corners[0], corners[1], corners[2]]);
                corners.clear();
            }
            Some("solid" | "facet" | "outer" | "endfacet" | "endsolid") | None => {}
            Some(other) => return Err(err(line, format!("unknown keyword `{other}`"))),
        }
    }
    Ok(soup)
}

/// Indexes a triangle soup, merging corners closer than `tolerance` (m;
/// `None` = relative default) and dropping triangles that collapse.
fn merge_vertices(soup: &[[[f32; 3]; 3]], tolerance: Option<f32>) -> TriangleMesh {
    let tolerance = tolerance.unwrap_or_else(|| {
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        for p in soup.iter().flatten() {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let diagonal = (0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum::<f32>().sqrt();
        (diagonal * STL_MERGE_RELATIVE_TOLERANCE).max(f32::MIN_POSITIVE)
    });
    let cell = |p: &[f32; 3]| p.map(|c| (c / tolerance).floor() as i64);
    let mut grid: HashMap<[i64; 3], Vec<u32>> = HashMap::new();
    let mut mesh = TriangleMesh::default();
    let mut index_of = |p: [f32; 3], mesh: &mut TriangleMesh| -> u32 {
        let c = cell(&p);
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let Some(list) = grid.get(&[c[0] + dx, c[1] + dy, c[2] + dz]) else {
                        continue;
                    };
                    for &i in list {
                        let q = mesh.positions[i as usize];
                        let d2: f32 = (0..3).map(|k| (p[k] - q[k]).powi(2)).sum();
                        if d2 <= tolerance * tolerance {
                            return i;
                        }
                    }
                }
            }
        }
        let i = mesh.positions.len() as u32;
        mesh.positions.push(p);
        grid.entry(c).or_default().push(i);
        i
    };
    for tri in soup {
        let t = tri.map(|p| index_of(p, &mut mesh));
        if t[0] != t[1] && t[1] != t[2] && t[0] != t[2] {
            mesh.triangles.push(t);
        }
    }
    mesh
}

impl TriangleMesh {
    /// Writes the mesh as Wavefront OBJ (`v` and `f` lines, 1-based).
    pub fn write_obj(&self, mut out: impl Write) -> std::io::Result<()> {
        for p in &self.positions {
            writeln!(out, "v {} {} {}", p[0], p[1], p[2])?;
        }
        for t in &self.triangles {
            writeln!(out, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1)?;
        }
        Ok(())
    }

    /// Writes the mesh as binary STL (80-byte header, count, 50 bytes per
    /// triangle with its unit normal).
    pub fn write_stl_binary(&self, mut out: impl Write) -> std::io::Result<()> {
        let mut header = [0u8; 80];
        header[..8].copy_from_slice(b"sphaptic");
        out.write_all(&header)?;
        out.write_all(&(self.triangles.len() as u32).to_le_bytes())?;
        for t in &self.triangles {
            out.write_all(&self.unit_normal(t).map(f32::to_le_bytes).concat())?;
            for &i in t {
                out.write_all(&self.positions[i as usize].map(f32::to_le_bytes).concat())?;
            }
            out.write_all(&[0, 0])?;
        }
        Ok(())
    }

    /// Writes the mesh as ASCII STL.
    pub fn write_stl_ascii(&self, mut out: impl Write) -> std::io::Result<()> {
        writeln!(out, "solid sphaptic")?;
        for t in &self.triangles {
            let n = self.unit_normal(t);
            writeln!(out, "  facet normal {} {} {}", n[0], n[1], n[2])?;
            writeln!(out, "    outer loop")?;
            for &i in t {
                let p = self.positions[i as usize];
                writeln!(out, "      vertex {} {} {}", p[0], p[1], p[2])?;
            }
            writeln!(out, "    endloop")?;
            writeln!(out, "  endfacet")?;
        }
        writeln!(out, "endsolid sphaptic")
    }

    /// Unit normal `(b − a) × (c − a) / |…|` of a triangle (zero if degenerate).
    fn unit_normal(&self, t: &[u32; 3]) -> [f32; 3] {
        let [a, b, c] = t.map(|i| nalgebra::Vector3::from(self.positions[i as usize]));
        let n = (b - a).cross(&(c - a));
        n.try_normalize(0.0).unwrap_or_default().into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Unit cube, 8 vertices, 12 outward triangles.
    fn cube() -> TriangleMesh {
        let positions = (0..8)
            .map(|i| [(i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32])
            .collect();
        let triangles = vec![
            [0, 2, 1],
            [1, 2, 3],
            [4, 5, 6],
            [5, 7, 6],
            [0, 1, 4],
            [1, 5, 4],
            [2, 6, 3],
            [3, 6, 7],
            [0, 4, 2],
            [2, 4, 6],
            [1, 3, 5],
            [3, 7, 5],
        ];
        TriangleMesh {
            positions,
            triangles,
        }
    }

    /// Same set of triangles as `reference` up to vertex renumbering (by position).
    fn assert_same_triangles(mesh: &TriangleMesh, reference: &TriangleMesh) {
        let key = |m: &TriangleMesh| {
            let mut tris: Vec<Vec<[i32; 3]>> = m
                .triangles
                .iter()
                .map(|t| {
                    // Rotate so the smallest corner is first, keeping orientation.
                    let c: Vec<[i32; 3]> = t
                        .iter()
                        .map(|&i| m.positions[i as usize].map(|x| (x * 1000.0).round() as i32))
                        .collect();
                    let k = (0..3).min_by_key(|&k| c[k]).unwrap();
                    (0..3).map(|j| c[(k + j) % 3]).collect()
                })
                .collect();
            tris.sort();
            tris
        };
        assert_eq!(key(mesh), key(reference));
    }

    #[test]
    fn obj_round_trip_preserves_cube() {
        let mut text = Vec::new();
        cube().write_obj(&mut text).unwrap();
        let mesh = parse_obj(text.as_slice(), Path::new("cube.obj")).unwrap();
        assert_eq!(mesh, cube());
    }

    #[test]
    fn stl_binary_and_ascii_round_trip_merge_to_eight_vertices() {
        let mut binary = Vec::new();
        cube().write_stl_binary(&mut binary).unwrap();
        assert_eq!(binary.len(), 84 + 50 * 12);
        let mut ascii = Vec::new();
        cube().write_stl_ascii(&mut ascii).unwrap();
        for bytes in [binary, ascii] {
            let mesh = parse_stl(&bytes, Path::new("cube.stl"), None).unwrap();
            assert_eq!(mesh.positions.len(), 8);
            assert_eq!(mesh.triangles.len(), 12);
            assert_same_triangles(&mesh, &cube());
        }
    }

    #[test]
    fn stl_merge_tolerance_joins_nearby_vertices() {
        let mut mesh = cube();
        // Duplicate vertex 0 with a 1e-5 m offset and use it in one triangle.
        mesh.positions.push([1e-5, 0.0, 0.0]);
        mesh.triangles[0][0] = 8;
        let mut bytes = Vec::new();
        mesh.write_stl_binary(&mut bytes).unwrap();
        let loose = parse_stl(&bytes, Path::new("x.stl"), Some(1e-4)).unwrap();
        assert_eq!(loose.positions.len(), 8);
        let strict = parse_stl(&bytes, Path::new("x.stl"), Some(1e-7)).unwrap();
        assert_eq!(strict.positions.len(), 9);
    }

    #[test]
    fn obj_polygons_are_fan_triangulated_and_extras_ignored() {
        let text = "# quad\nmtllib a.mtl\no q\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\ng top\ns off\nf 1/1/1 2/1/1 3//1 -1\n";
        let mesh = parse_obj(text.as_bytes(), Path::new("q.obj")).unwrap();
        assert_eq!(mesh.triangles, vec![[0, 1, 2], [0, 2, 3]]);
    }

    #[test]
    fn obj_bad_line_reports_file_and_line_number() {
        let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\n\nv 1 x 0\nf 1 2 3\n";
        let e = parse_obj(text.as_bytes(), Path::new("bad.obj")).unwrap_err();
        match &e {
            MeshError::ObjSyntax { line, path, .. } => {
                assert_eq!(*line, 5);
                assert_eq!(path, Path::new("bad.obj"));
            }
            other => panic!("unexpected error {other}"),
        }
        assert!(e.to_string().contains("bad.obj:5"), "{e}");
        let out_of_range = "v 0 0 0\nf 1 2 3\n";
        let e = parse_obj(out_of_range.as_bytes(), Path::new("r.obj")).unwrap_err();
        assert!(matches!(e, MeshError::ObjSyntax { line: 2, .. }), "{e}");
    }

    #[test]
    fn load_mesh_reads_files_by_extension() {
        let dir = std::env::temp_dir().join(format!("sphaptic-mesh-io-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let obj = dir.join("cube.OBJ");
        cube()
            .write_obj(std::fs::File::create(&obj).unwrap())
            .unwrap();
        assert_eq!(load_mesh(&obj).unwrap(), cube());
        let stl = dir.join("cube.stl");
        cube()
            .write_stl_ascii(std::fs::File::create(&stl).unwrap())
            .unwrap();
        assert_eq!(load_mesh(&stl).unwrap().triangles.len(), 12);
        assert!(matches!(
            load_mesh(&dir.join("cube.ply")),
            Err(MeshError::Io { .. })
        ));
        std::fs::write(dir.join("cube.ply"), b"ply").unwrap();
        assert!(matches!(
            load_mesh(&dir.join("cube.ply")),
            Err(MeshError::UnsupportedFormat { .. })
        ));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
