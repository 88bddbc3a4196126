//! Closed 2-simplex meshes (paper section 3.1): every vertex has exactly
//! three neighbours. A 2-simplex mesh is the topological dual of a closed
//! triangulation: one simplex vertex per triangle, one simplex face per
//! triangulation vertex, one simplex edge across every triangulation edge.
//!
//! Each simplex face (a polygon, not planar in general) is split into
//! triangles without new vertices, so that every triangle can act as one
//! compliant surface (paper section 3.1, "each hexagon with four triangles").
//! A face `p_0 … p_{n−1}` (counter-clockwise seen from outside) is cut by
//! repeatedly clipping the ears `(p_0, p_1, p_2), (p_2, p_3, p_4), …` and
//! recursing on the remaining polygon `p_0, p_2, p_4, …` (plus `p_{n−1}` when
//! `n` is odd). This gives the paper's hexagon split
//! `(0,1,2), (2,3,4), (4,5,0), (0,2,4)`, the pentagon split
//! `(0,1,2), (2,3,4), (0,2,4)`, and `n − 2` triangles for any `n`.

use std::collections::{HashMap, HashSet};

use thiserror::Error;

use super::icosphere::icosphere;
use crate::sim::Vec3;

/// Largest icosphere subdivision level accepted by [`SimplexMesh::sphere`]
/// (5120 simplex vertices).
pub const MAX_SPHERE_SUBDIVISION: u32 = 4;

/// A closed 2-simplex mesh with its face triangulation.
#[derive(Clone, Debug)]
pub struct SimplexMesh {
    positions: Vec<Vec3>,
    neighbours: Vec<[u32; 3]>,
    edges: Vec<[u32; 2]>,
    face_offsets: Vec<u32>,
    face_vertices: Vec<u32>,
    triangles: Vec<[u32; 3]>,
    diagonals: Vec<[u32; 2]>,
}

/// Why [`SimplexMesh::sphere`] failed.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SphereError {
    /// The subdivision level exceeds [`MAX_SPHERE_SUBDIVISION`]; use a smaller one.
    #[error("SubdivisionTooHigh: subdivision {subdivision} exceeds the maximum {max}")]
    SubdivisionTooHigh {
        /// Requested level.
        subdivision: u32,
        /// Largest accepted level.
        max: u32,
    },
    /// The radius is not a positive finite number.
    #[error("InvalidRadius: radius {radius} m must be positive and finite")]
    InvalidRadius {
        /// Requested radius (m).
        radius: f32,
    },
}

/// Why [`SimplexMesh::dual_of`] rejected a triangle mesh. The input must be
/// closed (every edge shared by exactly two triangles), manifold (one fan of
/// triangles around every vertex) and consistently oriented.
#[derive(Debug, Error, Clone, PartialEq, Eq)]
pub enum DualError {
    /// There are no triangles.
    #[error("Empty: the triangle mesh has no triangles")]
    Empty,
    /// A triangle refers to a vertex that does not exist.
    #[error(
        "IndexOutOfRange: triangle {triangle} refers to vertex {index}, but there are only {vertex_count}"
    )]
    IndexOutOfRange {
        /// Offending triangle.
        triangle: usize,
        /// Offending vertex index.
        index: u32,
        /// Number of vertices given.
        vertex_count: usize,
    },
    /// A triangle uses the same vertex twice.
    #[error("DegenerateTriangle: triangle {triangle} repeats a vertex")]
    DegenerateTriangle {
        /// Offending triangle.
        triangle: usize,
    },
    /// An edge belongs to only one triangle: the mesh has a hole.
    #[error("OpenEdge: edge ({a}, {b}) belongs to one triangle only; close the mesh")]
    OpenEdge {
        /// First vertex of the edge.
        a: u32,
        /// Second vertex of the edge.
        b: u32,
    },
    /// An edge belongs to more than two triangles.
    #[error("NonManifoldEdge: edge ({a}, {b}) belongs to {count} triangles")]
    NonManifoldEdge {
        /// First vertex of the edge.
        a: u32,
        /// Second vertex of the edge.
        b: u32,
        /// Number of triangles sharing it.
        count: usize,
    },
    /// Two triangles traverse their shared edge in the same direction:
    /// their orientations disagree; reorient the mesh consistently.
    #[error("InconsistentOrientation: both triangles at edge ({a}, {b}) traverse it the same way")]
    InconsistentOrientation {
        /// First vertex of the edge.
        a: u32,
        /// Second vertex of the edge.
        b: u32,
    },
    /// The triangles around a vertex form more than one fan (surfaces touch at a point).
    #[error("NonManifoldVertex: the triangles around vertex {vertex} form more than one fan")]
    NonManifoldVertex {
        /// Offending vertex.
        vertex: u32,
    },
    /// A vertex has fewer than three triangles, so its dual face would be degenerate.
    #[error("DegenerateFace: vertex {vertex} has only {valence} triangles (needs at least 3)")]
    DegenerateFace {
        /// Offending vertex.
        vertex: u32,
        /// Its number of triangles.
        valence: usize,
    },
}

impl SimplexMesh {
    /// Simplex-mesh sphere of the given centre and radius (m): the dual of
    /// the icosphere at level `subdivision` (`20·4^k` vertices: 20, 80, 320,
    /// 1280, 5120), with vertices at the triangle centroids projected onto
    /// the sphere. Faces: 12 pentagons, the rest hexagons.
    pub fn sphere(centre: Vec3, radius: f32, subdivision: u32) -> Result<Self, SphereError> {
        if subdivision > MAX_SPHERE_SUBDIVISION {
            return Err(SphereError::SubdivisionTooHigh {
                subdivision,
                max: MAX_SPHERE_SUBDIVISION,
            });
        }
        if !(radius.is_finite() && radius > 0.0) {
            return Err(SphereError::InvalidRadius { radius });
        }
        let ico = icosphere(subdivision);
        let mut mesh = Self::dual_of(&ico.positions, &ico.triangles)
            .expect("the icosphere is a closed, manifold, consistently oriented mesh");
        for p in &mut mesh.positions {
            *p = centre + p.normalize() * radius;
        }
        Ok(mesh)
    }

    /// Dual 2-simplex mesh of a closed, manifold, consistently oriented
    /// triangle mesh: one vertex at each triangle's centroid, its three
    /// neighbours the triangles across its edges, and one face per (used)
    /// input vertex listing the triangles around it counter-clockwise as seen
    /// from the side the triangles face. Unused input vertices are ignored.
    pub fn dual_of(positions: &[[f32; 3]], triangles: &[[u32; 3]]) -> Result<Self, DualError> {
        if triangles.is_empty() {
            return Err(DualError::Empty);
        }
        let mut half_edges: HashMap<(u32, u32), u32> = HashMap::with_capacity(3 * triangles.len());
        let mut undirected: HashMap<(u32, u32), usize> =
            HashMap::with_capacity(2 * triangles.len());
        let mut valence = vec![0usize; positions.len()];
        let mut first_triangle = vec![u32::MAX; positions.len()];
        for (t, tri) in triangles.iter().enumerate() {
            for &index in tri {
                if index as usize >= positions.len() {
                    return Err(DualError::IndexOutOfRange {
                        triangle: t,
                        index,
                        vertex_count: positions.len(),
                    });
                }
            }
            if tri[0] == tri[1] || tri[1] == tri[2] || tri[2] == tri[0] {
                return Err(DualError::DegenerateTriangle { triangle: t });
            }
            for k in 0..3 {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                *undirected.entry((a.min(b), a.max(b))).or_insert(0) += 1;
                half_edges.insert((a, b), t as u32);
                valence[a as usize] += 1;
                if first_triangle[a as usize] == u32::MAX {
                    first_triangle[a as usize] = t as u32;
                }
            }
        }
        for (&(a, b), &count) in &undirected {
            match count {
                1 => return Err(DualError::OpenEdge { a, b }),
                2 => {
                    if !(half_edges.contains_key(&(a, b)) && half_edges.contains_key(&(b, a))) {
                        return Err(DualError::InconsistentOrientation { a, b });
                    }
                }
                _ => return Err(DualError::NonManifoldEdge { a, b, count }),
            }
        }

        let neighbours: Vec<[u32; 3]> = triangles
            .iter()
            .map(|&[a, b, c]| {
                [
                    half_edges[&(b, a)],
                    half_edges[&(c, b)],
                    half_edges[&(a, c)],
                ]
            })
            .collect();

        let mut face_offsets = vec![0u32];
        let mut face_vertices = Vec::with_capacity(3 * triangles.len());
        for (v, &start) in first_triangle.iter().enumerate() {
            if start == u32::MAX {
                continue;
            }
            let v = v as u32;
            if valence[v as usize] < 3 {
                return Err(DualError::DegenerateFace {
                    vertex: v,
                    valence: valence[v as usize],
                });
            }
            let mut t = start;
            let mut len = 0;
            loop {
                face_vertices.push(t);
                len += 1;
                let tri = triangles[t as usize];
                let k = tri
                    .iter()
                    .position(|&x| x == v)
                    .expect("t is incident to v");
                // In (v, a, b) the next triangle counter-clockwise around v owns (v, b).
                t = half_edges[&(v, tri[(k + 2) % 3])];
                if t == start {
                    break;
                }
            }
            if len != valence[v as usize] {
                return Err(DualError::NonManifoldVertex { vertex: v });
            }
            face_offsets.push(face_vertices.len() as u32);
        }

        let centroids = triangles
            .iter()
            .map(|t| {
                t.iter()
                    .map(|&i| Vec3::from(positions[i as usize]))
                    .sum::<Vec3>()
                    / 3.0
            })
            .collect();
        Ok(Self::assemble(
            centroids,
            neighbours,
            face_offsets,
            face_vertices,
        ))
    }

    /// Derives edges, face triangulation and diagonals from the topology.
    fn assemble(
        positions: Vec<Vec3>,
        neighbours: Vec<[u32; 3]>,
        face_offsets: Vec<u32>,
        face_vertices: Vec<u32>,
    ) -> Self {
        let edges: Vec<[u32; 2]> = neighbours
            .iter()
            .enumerate()
            .flat_map(|(v, n)| {
                n.iter()
                    .filter(move |&&w| w > v as u32)
                    .map(move |&w| [v as u32, w])
            })
            .collect();
        let mut triangles = Vec::with_capacity(face_vertices.len());
        for f in face_offsets.windows(2) {
            triangulate_face(&face_vertices[f[0] as usize..f[1] as usize], &mut triangles);
        }
        let edge_set: HashSet<[u32; 2]> = edges.iter().copied().collect();
        let mut diagonal_set = HashSet::new();
        let mut diagonals = Vec::new();
        for t in &triangles {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                let e = [a.min(b), a.max(b)];
                if !edge_set.contains(&e) && diagonal_set.insert(e) {
                    diagonals.push(e);
                }
            }
        }
        Self {
            positions,
            neighbours,
            edges,
            face_offsets,
            face_vertices,
            triangles,
            diagonals,
        }
    }

    /// Number of simplex vertices.
    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    /// Vertex positions (m).
    pub fn positions(&self) -> &[Vec3] {
        &self.positions
    }

    /// The three neighbours of every vertex.
    pub fn neighbours(&self) -> &[[u32; 3]] {
        &self.neighbours
    }

    /// Simplex edges, each once with `a < b` (`3V/2` of them).
    pub fn edges(&self) -> &[[u32; 2]] {
        &self.edges
    }

    /// Number of faces (one per triangulation vertex of the primal mesh).
    pub fn face_count(&self) -> usize {
        self.face_offsets.len() - 1
    }

    /// Vertices of face `f`, counter-clockwise seen from outside.
    pub fn face(&self, f: usize) -> &[u32] {
        &self.face_vertices[self.face_offsets[f] as usize..self.face_offsets[f + 1] as usize]
    }

    /// All faces, in order.
    pub fn faces(&self) -> impl Iterator<Item = &[u32]> {
        (0..self.face_count()).map(|f| self.face(f))
    }

    /// The face triangulation (see the module documentation), counter-clockwise
    /// seen from outside: `Σ_f (n_f − 2) = 2V − 4` triangles.
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    /// Triangle edges that are not simplex edges (chords inside the faces),
    /// each once with `a < b`: `3V/2 − 6` of them for a sphere.
    pub fn diagonals(&self) -> &[[u32; 2]] {
        &self.diagonals
    }
}

/// Appends the ear-clipping triangulation of one face (module documentation).
fn triangulate_face(face: &[u32], out: &mut Vec<[u32; 3]>) {
    let mut polygon = face.to_vec();
    while polygon.len() >= 3 {
        let n = polygon.len();
        let mut rest = Vec::with_capacity(n / 2 + 1);
        let mut i = 0;
        while i + 1 < n {
            out.push([polygon[i], polygon[i + 1], polygon[(i + 2) % n]]);
            rest.push(polygon[i]);
            i += 2;
        }
        if n % 2 == 1 {
            rest.push(polygon[n - 1]);
        }
        polygon = rest;
    }
}

#[cfg(test)]
mod tests {
    use super::super::measure::{area_vector, enclosed_volume, surface_area};
    use super::*;
    use std::f64::consts::PI;

    fn spheres() -> impl Iterator<Item = (u32, SimplexMesh)> {
        (0..=MAX_SPHERE_SUBDIVISION).map(|k| {
            (
                k,
                SimplexMesh::sphere(Vec3::new(0.1, -0.2, 0.3), 0.5, k).unwrap(),
            )
        })
    }

    #[test]
    fn sphere_vertex_count_is_20_times_4_to_the_k() {
        for (k, m) in spheres() {
            assert_eq!(m.vertex_count(), 20 * 4usize.pow(k));
        }
    }

    #[test]
    fn every_vertex_has_exactly_three_distinct_neighbours() {
        for (_, m) in spheres() {
            for (v, n) in m.neighbours().iter().enumerate() {
                assert!(n[0] != n[1] && n[1] != n[2] && n[2] != n[0]);
                for &w in n {
                    assert_ne!(w as usize, v);
                    assert!(
                        m.neighbours()[w as usize].contains(&(v as u32)),
                        "symmetric"
                    );
                }
            }
        }
    }

    #[test]
    fn euler_characteristic_is_two_and_edges_are_three_halves_of_vertices() {
        for (_, m) in spheres() {
            let (v, e, f) = (m.vertex_count(), m.edges().len(), m.face_count());
            assert_eq!(2 * e, 3 * v);
            assert_eq!(v as i64 - e as i64 + f as i64, 2);
            assert_eq!(m.triangles().len(), 2 * v - 4);
            // A triangulated sphere has 3V − 6 edges: simplex edges plus diagonals.
            assert_eq!(e + m.diagonals().len(), 3 * v - 6);
        }
    }

    #[test]
    fn faces_are_twelve_pentagons_and_the_rest_hexagons() {
        for (_, m) in spheres() {
            let pentagons = m.faces().filter(|f| f.len() == 5).count();
            assert_eq!(pentagons, 12);
            assert!(m.faces().all(|f| f.len() == 5 || f.len() == 6));
        }
    }

    #[test]
    fn consecutive_face_vertices_are_neighbours() {
        for (_, m) in spheres() {
            for f in m.faces() {
                for k in 0..f.len() {
                    let (a, b) = (f[k], f[(k + 1) % f.len()]);
                    assert!(m.neighbours()[a as usize].contains(&b));
                }
            }
        }
    }

    #[test]
    fn hexagon_and_pentagon_split_as_documented() {
        let mut out = Vec::new();
        triangulate_face(&[0, 1, 2, 3, 4, 5], &mut out);
        assert_eq!(out, vec![[0, 1, 2], [2, 3, 4], [4, 5, 0], [0, 2, 4]]);
        out.clear();
        triangulate_face(&[0, 1, 2, 3, 4], &mut out);
        assert_eq!(out, vec![[0, 1, 2], [2, 3, 4], [0, 2, 4]]);
        out.clear();
        triangulate_face(&[0, 1, 2, 3, 4, 5, 6], &mut out);
        assert_eq!(out.len(), 5);
    }

    #[test]
    fn area_and_volume_converge_to_four_pi_r_squared_and_four_thirds_pi_r_cubed() {
        let r = 0.5f64;
        let (area, volume) = (4.0 * PI * r * r, 4.0 / 3.0 * PI * r.powi(3));
        let mut previous = (f64::INFINITY, f64::INFINITY);
        for (k, m) in spheres() {
            let ea = (surface_area(m.positions(), m.triangles()) / area - 1.0).abs();
            let ev = (enclosed_volume(m.positions(), m.triangles()) / volume - 1.0).abs();
            assert!(ea < previous.0 && ev < previous.1, "level {k}: {ea} {ev}");
            previous = (ea, ev);
        }
        assert!(previous.0 < 2e-3 && previous.1 < 3e-3, "{previous:?}");
    }

    #[test]
    fn all_triangle_normals_point_outward() {
        for (_, m) in spheres() {
            let centre = Vec3::new(0.1, -0.2, 0.3);
            for &t in m.triangles() {
                let c = t.iter().map(|&i| m.positions()[i as usize]).sum::<Vec3>() / 3.0;
                assert!(area_vector(m.positions(), t).dot(&(c - centre)) > 0.0);
            }
        }
    }

    #[test]
    fn dual_of_icosphere_has_the_same_counts_as_the_sphere() {
        for k in 0..=3 {
            let ico = icosphere(k);
            let dual = SimplexMesh::dual_of(&ico.positions, &ico.triangles).unwrap();
            let sphere = SimplexMesh::sphere(Vec3::zeros(), 1.0, k).unwrap();
            assert_eq!(dual.vertex_count(), sphere.vertex_count());
            assert_eq!(dual.edges().len(), sphere.edges().len());
            assert_eq!(dual.face_count(), ico.positions.len());
            assert_eq!(dual.triangles().len(), sphere.triangles().len());
        }
    }

    #[test]
    fn dual_of_a_cube_is_a_closed_simplex_mesh() {
        // 8 corners, 12 triangles: the dual has 12 vertices and 8 triangular-fan faces.
        let p = [
            [0., 0., 0.],
            [1., 0., 0.],
            [1., 1., 0.],
            [0., 1., 0.],
            [0., 0., 1.],
            [1., 0., 1.],
            [1., 1., 1.],
            [0., 1., 1.],
        ];
        let t = [
            [0, 2, 1],
            [0, 3, 2],
            [4, 5, 6],
            [4, 6, 7],
            [0, 1, 5],
            [0, 5, 4],
            [1, 2, 6],
            [1, 6, 5],
            [2, 3, 7],
            [2, 7, 6],
            [3, 0, 4],
            [3, 4, 7],
        ];
        let m = SimplexMesh::dual_of(&p, &t).unwrap();
        assert_eq!(m.vertex_count(), 12);
        assert_eq!(m.edges().len(), 18);
        assert_eq!(m.face_count(), 8);
        assert!(enclosed_volume(m.positions(), m.triangles()) > 0.0);
    }

    #[test]
    fn dual_of_rejects_open_flipped_and_non_manifold_meshes() {
        let ico = icosphere(0);
        let open = &ico.triangles[1..];
        assert!(matches!(
            SimplexMesh::dual_of(&ico.positions, open),
            Err(DualError::OpenEdge { .. })
        ));
        let mut flipped = ico.triangles.clone();
        flipped[0].swap(1, 2);
        assert!(matches!(
            SimplexMesh::dual_of(&ico.positions, &flipped),
            Err(DualError::InconsistentOrientation { .. })
        ));
        let mut tripled = ico.triangles.clone();
        tripled.push(ico.triangles[0]);
        assert!(matches!(
            SimplexMesh::dual_of(&ico.positions, &tripled),
            Err(DualError::NonManifoldEdge { count: 3, .. })
        ));
        // Two icosahedra sharing one vertex: every edge is fine, the vertex is not.
        let mut positions = ico.positions.clone();
        positions.extend(ico.positions[1..].iter().map(|p| [p[0] + 2.0, p[1], p[2]]));
        let shift = |i: u32| if i == 0 { 0 } else { i + 11 };
        let mut pinched = ico.triangles.clone();
        pinched.extend(ico.triangles.iter().map(|t| t.map(shift)));
        assert!(matches!(
            SimplexMesh::dual_of(&positions, &pinched),
            Err(DualError::NonManifoldVertex { vertex: 0 })
        ));
        assert_eq!(
            SimplexMesh::dual_of(&[], &[]).unwrap_err(),
            DualError::Empty
        );
        assert!(matches!(
            SimplexMesh::dual_of(&ico.positions[..5], &ico.triangles),
            Err(DualError::IndexOutOfRange { .. })
        ));
    }

    #[test]
    fn sphere_rejects_bad_arguments() {
        assert!(matches!(
            SimplexMesh::sphere(Vec3::zeros(), 1.0, 5),
            Err(SphereError::SubdivisionTooHigh { .. })
        ));
        assert!(matches!(
            SimplexMesh::sphere(Vec3::zeros(), -1.0, 1),
            Err(SphereError::InvalidRadius { .. })
        ));
    }
}
