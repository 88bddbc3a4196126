//! Triangle meshes from files: Wavefront OBJ (read by `tobj`) and STL,
//! ASCII and binary (read by `stl_io`).
//!
//! Walls given as `kind = "mesh"` and the body helper's simplex-mesh duals
//! start from a [`TriangleMesh`]. Triangle orientation is kept as written:
//! the counter-clockwise side (right-hand rule) is the side the normal
//! points to. The readers give triangles; one vertex merge welds their
//! corners into shared vertices (STL is a triangle soup, and `tobj` splits
//! an OBJ into one mesh per group, object and material).

use std::collections::HashMap;
use std::io::{BufReader, Cursor, Read, Write};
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
    /// The OBJ reader rejected the file (bad number, face index out of
    /// range, not UTF-8 text), or a vertex coordinate is not finite.
    #[error("ObjSyntax: {path}: {reason}")]
    ObjSyntax {
        /// The file.
        path: PathBuf,
        /// What is wrong, as the reader reports it.
        reason: String,
    },
    /// An ASCII STL facet could not be parsed, or a coordinate is not finite.
    #[error("StlSyntax: {path}: facet {facet}: {reason}")]
    StlSyntax {
        /// The file.
        path: PathBuf,
        /// 1-based number of the facet being read.
        facet: usize,
        /// What is wrong with it.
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

/// Relative tolerance used by [`load_mesh`] to merge vertices (of STL and
/// OBJ files alike): a fraction of the bounding-box diagonal.
pub const STL_MERGE_RELATIVE_TOLERANCE: f32 = 1e-6;

/// Loads an OBJ or STL file, chosen by its extension. Vertices closer than
/// [`STL_MERGE_RELATIVE_TOLERANCE`] times the bounding-box diagonal are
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

/// A triangle soup: three corner positions per triangle.
type Soup = Vec<[[f32; 3]; 3]>;

/// Parses Wavefront OBJ text with `tobj`: the faces of every group, object
/// and material, polygons fan-triangulated from their first vertex
/// (`i`, `i/t`, `i/t/n`, `i//n`, negative indices relative to the last
/// vertex), then vertices merged as in [`parse_stl`] with the default
/// tolerance. Texture coordinates, normals, smoothing, materials (a
/// `mtllib` is not opened), lines, points and unknown statements are
/// ignored. `path` only names the source in errors.
pub fn parse_obj(reader: impl Read, path: &Path) -> Result<TriangleMesh, MeshError> {
    let err = |reason: String| MeshError::ObjSyntax {
        path: path.to_path_buf(),
        reason,
    };
    let options = tobj::LoadOptions {
        triangulate: true,
        ignore_points: true,
        ignore_lines: true,
        ..Default::default()
    };
    // Materials are never loaded: the loader fails and the (ignored)
    // material result carries the failure, so a missing .mtl is harmless.
    let (models, _materials) = tobj::load_obj_buf(&mut BufReader::new(reader), &options, |_| {
        Err(tobj::LoadError::OpenFileFailed)
    })
    .map_err(|e| match e {
        tobj::LoadError::ReadError => err("read error (is it UTF-8 text?)".into()),
        other => err(other.to_string()),
    })?;
    let mut soup = Soup::new();
    for model in &models {
        let m = &model.mesh;
        let corner = |i: u32| -> [f32; 3] {
            let i = 3 * i as usize;
            [m.positions[i], m.positions[i + 1], m.positions[i + 2]]
        };
        soup.extend(
            m.indices
                .chunks_exact(3)
                .map(|t| [corner(t[0]), corner(t[1]), corner(t[2])]),
        );
    }
    if let Some(t) = first_non_finite(&soup) {
        return Err(err(format!(
            "triangle {} has a non-finite coordinate",
            t + 1
        )));
    }
    indexed(&soup, None, path)
}

/// Parses an STL file with `stl_io` and merges vertices closer than
/// `merge_tolerance` (m; `None` = [`STL_MERGE_RELATIVE_TOLERANCE`] times the
/// bounding-box diagonal). Triangles that collapse after merging are
/// dropped. `path` only names the source in errors.
///
/// The file is binary when its size is the binary layout's `84 + 50·n`
/// bytes for the count `n` in its header, or when it does not begin with
/// `solid`, or when it holds a NUL byte (no ASCII STL does); ASCII
/// otherwise. So a binary file whose 80-byte header begins with `solid`
/// (which `stl_io` alone would take for ASCII) is read as binary.
pub fn parse_stl(
    bytes: &[u8],
    path: &Path,
    merge_tolerance: Option<f32>,
) -> Result<TriangleMesh, MeshError> {
    let soup = if is_binary_stl(bytes) {
        read_stl_binary(bytes, path)?
    } else {
        read_stl_ascii(bytes, path)?
    };
    if let Some(t) = first_non_finite(&soup) {
        return Err(MeshError::StlSyntax {
            path: path.to_path_buf(),
            facet: t + 1,
            reason: "non-finite coordinate".into(),
        });
    }
    indexed(&soup, merge_tolerance, path)
}

/// Whether an STL file's bytes are binary (see [`parse_stl`]).
fn is_binary_stl(bytes: &[u8]) -> bool {
    let sized_as_binary = bytes.len() >= 84 && {
        let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as usize;
        bytes.len() == 84 + 50 * n
    };
    sized_as_binary || !bytes.starts_with(b"solid") || bytes.contains(&0)
}

/// Triangles of a binary STL, its length checked against the header's count.
fn read_stl_binary(bytes: &[u8], path: &Path) -> Result<Soup, MeshError> {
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
    // The header is free text that `stl_io` would probe for `solid `: blank
    // it so the binary reader is the one chosen.
    let mut data = bytes.to_vec();
    data[..80].fill(0);
    read_stl_triangles(&mut Cursor::new(data), path)
}

/// Triangles of an ASCII STL. `stl_io` wants `solid ` with a space, so a
/// nameless `solid` line is given one.
fn read_stl_ascii(bytes: &[u8], path: &Path) -> Result<Soup, MeshError> {
    let mut data = bytes.to_vec();
    if data.get(5) != Some(&b' ') {
        data.insert(5, b' ');
    }
    read_stl_triangles(&mut Cursor::new(data), path)
}

/// Reads every triangle `stl_io` finds in `data`.
fn read_stl_triangles(data: &mut Cursor<Vec<u8>>, path: &Path) -> Result<Soup, MeshError> {
    let syntax = |facet: usize, e: std::io::Error| MeshError::StlSyntax {
        path: path.to_path_buf(),
        facet,
        reason: e.to_string(),
    };
    let reader = stl_io::create_stl_reader(data).map_err(|e| syntax(1, e))?;
    let mut soup = Soup::new();
    for triangle in reader {
        let triangle = triangle.map_err(|e| syntax(soup.len() + 1, e))?;
        soup.push(triangle.vertices.map(<[f32; 3]>::from));
    }
    Ok(soup)
}

/// Index of the first triangle with a NaN or infinite coordinate.
fn first_non_finite(soup: &[[[f32; 3]; 3]]) -> Option<usize> {
    soup.iter()
        .position(|t| t.iter().flatten().any(|c| !c.is_finite()))
}

/// [`merge_vertices`], failing with [`MeshError::Empty`] when no triangle
/// is left.
fn indexed(
    soup: &[[[f32; 3]; 3]],
    tolerance: Option<f32>,
    path: &Path,
) -> Result<TriangleMesh, MeshError> {
    let mesh = merge_vertices(soup, tolerance);
    if mesh.triangles.is_empty() {
        return Err(MeshError::Empty {
            path: path.to_path_buf(),
        });
    }
    Ok(mesh)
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
                    let Some(list) = grid.get(&[
                        c[0].saturating_add(dx),
                        c[1].saturating_add(dy),
                        c[2].saturating_add(dz),
                    ]) else {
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

    /// A fresh directory for one test's fixture files.
    fn scratch(test: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("sphaptic-mesh-io-{}-{test}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    /// The cube as binary STL whose 80-byte header begins with a line
    /// `solid cube`, as some exporters write it.
    fn cube_binary_stl_with_solid_header() -> Vec<u8> {
        let mut bytes = Vec::new();
        cube().write_stl_binary(&mut bytes).unwrap();
        let header = b"solid cube\nexported by a CAD tool";
        bytes[..80].fill(b' ');
        bytes[..header.len()].copy_from_slice(header);
        bytes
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

    /// Closed and consistently oriented: every directed edge once, and its
    /// reverse once.
    fn assert_closed_oriented(mesh: &TriangleMesh) {
        let mut edges = HashMap::new();
        for t in &mesh.triangles {
            for k in 0..3 {
                *edges.entry((t[k], t[(k + 1) % 3])).or_insert(0) += 1;
            }
        }
        for (&(a, b), &n) in &edges {
            assert_eq!(n, 1, "edge {a}->{b} used {n} times");
            assert_eq!(edges.get(&(b, a)), Some(&1), "edge {a}->{b} has no twin");
        }
    }

    #[test]
    fn binary_stl_with_solid_header_is_read_as_binary() {
        let bytes = cube_binary_stl_with_solid_header();
        assert_eq!(bytes.len(), 84 + 50 * 12);
        // stl_io alone probes the first line, finds `solid ` and fails to
        // read it as ASCII: the size check is what reads it.
        assert!(stl_io::read_stl(&mut Cursor::new(bytes.clone())).is_err());
        let dir = scratch("binary-solid");
        let file = dir.join("cube.stl");
        std::fs::write(&file, &bytes).unwrap();
        let mesh = load_mesh(&file).unwrap();
        assert_eq!(mesh.triangles.len(), 12);
        assert_eq!(mesh.positions.len(), 8);
        assert_same_triangles(&mesh, &cube());
        assert_closed_oriented(&mesh);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn ascii_stl_is_read_and_merged() {
        let dir = scratch("ascii");
        let mut text = Vec::new();
        cube().write_stl_ascii(&mut text).unwrap();
        // A nameless `solid` line and CRLF line ends load too.
        let nameless = String::from_utf8(text.clone())
            .unwrap()
            .replacen("solid sphaptic", "solid", 1)
            .replace('\n', "\r\n");
        for (name, bytes) in [("cube.stl", text), ("nameless.STL", nameless.into_bytes())] {
            let file = dir.join(name);
            std::fs::write(&file, bytes).unwrap();
            let mesh = load_mesh(&file).unwrap();
            assert_eq!(mesh.triangles.len(), 12, "{name}");
            assert_eq!(mesh.positions.len(), 8, "{name}");
            assert_same_triangles(&mesh, &cube());
        }
        std::fs::remove_dir_all(&dir).unwrap();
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

    /// The cube as six quads over two objects, three groups and two
    /// materials whose library does not exist, with normals, texture
    /// coordinates, smoothing groups, comments and statements no reader here
    /// knows.
    const CUBE_OBJ: &str = "\
# cube in quads
mtllib missing.mtl
o cube
v 0 0 0
v 1 0 0
v 0 1 0
v 1 1 0
v 0 0 1
v 1 0 1
v 0 1 1
v 1 1 1
vt 0 0
vt 1 0
vt 1 1
vt 0 1
vn 0 0 -1
vn 0 0 1
vn 0 -1 0
vn 0 1 0
vn -1 0 0
vn 1 0 0
cstype bspline
frobnicate 1 2 3
g bottom top
usemtl steel
s 1
f 1/1/1 3/4/1 4/3/1 2/2/1
f 5/1/2 6/2/2 8/3/2 7/4/2
g sides
usemtl glass
s off
f 1//3 2//3 6//3 5//3
f 3/1 7/2 8/3 4/4
o rest
f 1 5 7 3
f 2 4 8 6
";

    #[test]
    fn obj_with_groups_materials_and_unknown_keywords_loads() {
        let dir = scratch("obj");
        let file = dir.join("cube.obj");
        std::fs::write(&file, CUBE_OBJ).unwrap();
        let mesh = load_mesh(&file).unwrap();
        assert_eq!(mesh.triangles.len(), 12);
        // The groups' shared corners are one vertex each again.
        assert_eq!(mesh.positions.len(), 8);
        assert_closed_oriented(&mesh);
        // Outward: the signed volume is +1.
        let volume: f32 = mesh
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| nalgebra::Vector3::from(mesh.positions[i as usize]));
                a.dot(&b.cross(&c)) / 6.0
            })
            .sum();
        assert!((volume - 1.0).abs() < 1e-6, "{volume}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn obj_round_trip_preserves_cube() {
        let mut text = Vec::new();
        cube().write_obj(&mut text).unwrap();
        let mesh = parse_obj(text.as_slice(), Path::new("cube.obj")).unwrap();
        assert_eq!(mesh.positions.len(), 8);
        assert_same_triangles(&mesh, &cube());
    }

    #[test]
    fn obj_polygons_are_fan_triangulated() {
        let text = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv -1 1 0\nvt 0 0\nvn 0 0 1\n\
                    f 1/1/1 2/1/1 3//1 -2\nf 1 3 4 5 -5\n";
        let mesh = parse_obj(text.as_bytes(), Path::new("q.obj")).unwrap();
        // A quad in two; a pentagon whose last corner repeats its first
        // (`-5` is vertex 1) in three, of which the last collapses.
        assert_eq!(
            mesh.triangles,
            vec![[0, 1, 2], [0, 2, 3], [0, 2, 3], [0, 3, 4]]
        );
    }

    #[test]
    fn bad_files_give_errors_naming_the_file() {
        let dir = scratch("bad");
        let named = |file: &Path, e: &MeshError| {
            assert!(e.to_string().contains(&file.display().to_string()), "{e}");
        };
        // Binary STL cut short, with and without a `solid` header.
        let mut plain = Vec::new();
        cube().write_stl_binary(&mut plain).unwrap();
        for (name, bytes) in [
            ("cut.stl", plain),
            ("cut-solid.stl", cube_binary_stl_with_solid_header()),
        ] {
            let file = dir.join(name);
            std::fs::write(&file, &bytes[..84 + 50 * 7 + 20]).unwrap();
            let e = load_mesh(&file).unwrap_err();
            assert!(
                matches!(
                    e,
                    MeshError::StlTruncated {
                        expected: 12,
                        found: 7,
                        ..
                    }
                ),
                "{e}"
            );
            named(&file, &e);
        }
        // ASCII STL with a bad number: the facet is named.
        let file = dir.join("bad-ascii.stl");
        let mut text = Vec::new();
        cube().write_stl_ascii(&mut text).unwrap();
        let text = String::from_utf8(text)
            .unwrap()
            .replacen("vertex 1 1 0", "vertex 1 x 0", 1);
        std::fs::write(&file, text).unwrap();
        let e = load_mesh(&file).unwrap_err();
        assert!(matches!(e, MeshError::StlSyntax { facet: 2, .. }), "{e}");
        named(&file, &e);
        // Garbage OBJ: a vertex of two coordinates, words that make no
        // face, bytes that are no text, an index past the vertices.
        for (name, bytes) in [
            ("short-vertex.obj", &b"v 0 0 0\nv 1 0\nf 1 2 3\n"[..]),
            ("prose.obj", b"Lorem ipsum dolor sit amet.\n"),
            ("binary.obj", &[0xff, 0xfe, 0x00, 0x9c, 0x10, b'\n', 0xc3]),
            ("out-of-range.obj", b"v 0 0 0\nv 1 0 0\nf 1 2 3\n"),
        ] {
            let file = dir.join(name);
            std::fs::write(&file, bytes).unwrap();
            let e = load_mesh(&file).unwrap_err();
            assert!(
                matches!(e, MeshError::ObjSyntax { .. } | MeshError::Empty { .. }),
                "{e}"
            );
            named(&file, &e);
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn every_prefix_of_a_mesh_file_loads_or_fails_without_panicking() {
        let mut ascii = Vec::new();
        cube().write_stl_ascii(&mut ascii).unwrap();
        let binary = cube_binary_stl_with_solid_header();
        for bytes in [&ascii, &binary] {
            for n in 0..bytes.len() {
                let _ = parse_stl(&bytes[..n], Path::new("p.stl"), None);
            }
        }
        for n in 0..CUBE_OBJ.len() {
            let _ = parse_obj(&CUBE_OBJ.as_bytes()[..n], Path::new("p.obj"));
        }
    }

    #[test]
    fn load_mesh_reads_files_by_extension() {
        let dir = scratch("ext");
        let obj = dir.join("cube.OBJ");
        cube()
            .write_obj(std::fs::File::create(&obj).unwrap())
            .unwrap();
        assert_same_triangles(&load_mesh(&obj).unwrap(), &cube());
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
