//! Surfaces a fluid particle can touch, and their closest-point queries.
//!
//! A surface answers, for a particle at `r`, its closest point `p_c` with the
//! unit normal `λ_N` of eq. (10) pointing to the fluid side, the surface
//! velocity `ṗ_c` there (eq. 13) and the element (triangle or segment) it
//! lies on, so the reaction can be returned to that element (section 3.3).
//! Element orientation defines the fluid side: a triangle's normal is
//! `(b − a) × (c − a)` (counter-clockwise seen from the fluid), a segment's
//! is its direction turned a quarter turn counter-clockwise, `(−t_y, t_x)`.
//!
//! The normal at a hit follows the signed distance field `s` of the surface,
//! eq. (10) `λ_N = ∇s/|∇s|`: on an element's interior it is the element
//! normal; on an edge or vertex it is the direction from the closest point
//! to the particle when the particle is on the fluid side (edges act
//! rounded, and the normal is continuous with the neighbouring faces), and
//! the edge's or vertex's angle-weighted pseudo-normal when the particle is
//! behind (Bærentzen and Aanæs 2005), so a particle that went through is
//! pushed back out. The signed normal distance `λ·(r − p_c)` is negative
//! behind the surface. Beyond an open boundary edge (the rim of a plane or
//! of an open box face) the normal switches from the rounded direction to
//! the face normal as a particle passes from the fluid side to behind; the
//! force there stays bounded by `k_s·d_c`, as at any face.

use crate::sim::{Real, Vec3, VecD};

/// The closest point of a surface to a particle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceHit<const D: usize> {
    /// Closest point `p_c` on the surface (m).
    pub point: VecD<D>,
    /// Unit normal `λ_N` at `p_c`, towards the fluid side (eq. 10).
    pub normal: VecD<D>,
    /// Signed normal distance `λ_N·(r − p_c)` (m), negative behind the surface.
    pub distance: Real,
    /// Surface velocity `ṗ_c` at the point (m/s), interpolated from the
    /// element's vertices.
    pub velocity: VecD<D>,
    /// Index of the element (triangle or segment) the point lies on.
    pub element: u32,
    /// Barycentric coordinates of `p_c` on the element's vertices
    /// (segments: `[1 − t, t, 0]`).
    pub barycentric: [Real; 3],
}

/// A surface made of elements (triangles in 3D, segments in 2D) that fluid
/// particles touch through the compliant contact law.
pub trait Surface<const D: usize>: Send + Sync {
    /// Closest point of the surface to `r`, if it lies within `max_dist` (m).
    /// Far particles are rejected from the bounding volumes alone.
    fn closest(&self, r: VecD<D>, max_dist: Real) -> Option<SurfaceHit<D>>;
    /// Number of elements.
    fn element_count(&self) -> usize;
    /// Area (3D, m²) or length (2D, m, per unit depth) of one element.
    fn element_area(&self, element: u32) -> Real;
    /// Total area (3D) or length (2D) of the surface.
    fn area(&self) -> Real;
    /// Axis-aligned bounding box `(min, max)` of the surface (m).
    fn bounds(&self) -> (VecD<D>, VecD<D>);
    /// Vertex positions (m).
    fn positions(&self) -> &[VecD<D>];
    /// The elements as vertex indices: triangles (3D) or segments (2D).
    fn cells(&self) -> Vec<Vec<u32>>;
    /// Moves or deforms the surface: new vertex positions (m) and velocities
    /// (m/s), same count and order as at construction.
    ///
    /// # Panics
    /// If either slice's length differs from the vertex count.
    fn update_vertices(&mut self, positions: &[VecD<D>], velocities: &[VecD<D>]);
}

/// A surface could not be built.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SurfaceError {
    /// The surface has no element.
    #[error("Empty: a surface needs at least one element")]
    Empty,
    /// An element refers to a vertex that does not exist.
    #[error("BadIndex: element {element} refers to vertex {index}, only {vertices} vertices")]
    BadIndex {
        /// The element.
        element: usize,
        /// The offending vertex index.
        index: u32,
        /// Number of vertices.
        vertices: usize,
    },
    /// An element has zero area (or length), so it has no normal.
    #[error("Degenerate: element {element} has zero area and no normal")]
    Degenerate {
        /// The element.
        element: usize,
    },
}

/// glam ↔ nalgebra conversion for parry3d (glam-based) queries, in one place.
mod glam_conv {
    use crate::sim::Vec3;
    use parry3d::math::Vector;

    #[inline]
    pub fn to_glam(v: &Vec3) -> Vector {
        Vector::new(v.x, v.y, v.z)
    }

    #[inline]
    pub fn from_glam(v: Vector) -> Vec3 {
        Vec3::new(v.x, v.y, v.z)
    }
}

/// Normal and signed distance at a hit on an element edge or vertex, from the
/// offset `x = r − p_c` and the feature's pseudo-normal (see module doc).
#[inline]
fn feature_normal<const D: usize>(x: VecD<D>, pseudo_normal: VecD<D>) -> (VecD<D>, Real) {
    let pn = pseudo_normal.try_normalize(0.0).unwrap_or_else(VecD::zeros);
    let length = x.norm();
    if x.dot(&pn) > 0.0 && length > 0.0 {
        return (x / length, length);
    }
    (pn, pn.dot(&x))
}

/// A triangle surface in 3D, backed by a parry3d [`TriMesh`] (BVH) for
/// max-distance point projection, with per-vertex velocities for moving or
/// deforming surfaces (rigid probe, deformable bodies).
///
/// [`TriMesh`]: parry3d::shape::TriMesh
#[derive(Clone)]
pub struct TriSurface {
    mesh: parry3d::shape::TriMesh,
    positions: Vec<Vec3>,
    velocities: Vec<Vec3>,
    normals: Vec<Vec3>,
    areas: Vec<Real>,
    area: Real,
    bounds: (Vec3, Vec3),
}

/// Whether `r` is within `max_dist` of the box `(lo, hi)`: the cheap test
/// that rejects far particles before any element is looked at.
#[inline]
fn near_box<const D: usize>(r: &VecD<D>, (lo, hi): &(VecD<D>, VecD<D>), max_dist: Real) -> bool {
    let outside = (lo - r).sup(&(r - hi)).sup(&VecD::zeros());
    outside.norm_squared() <= max_dist * max_dist
}

impl std::fmt::Debug for TriSurface {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TriSurface")
            .field("vertices", &self.positions.len())
            .field("triangles", &self.normals.len())
            .field("area", &self.area)
            .finish()
    }
}

impl TriSurface {
    /// A resting surface from vertex positions (m) and counter-clockwise
    /// triangles (normals towards the fluid).
    pub fn new(positions: Vec<Vec3>, triangles: Vec<[u32; 3]>) -> Result<Self, SurfaceError> {
        if triangles.is_empty() {
            return Err(SurfaceError::Empty);
        }
        for (element, t) in triangles.iter().enumerate() {
            if let Some(&index) = t.iter().find(|&&i| i as usize >= positions.len()) {
                return Err(SurfaceError::BadIndex {
                    element,
                    index,
                    vertices: positions.len(),
                });
            }
            let [a, b, c] = t.map(|i| positions[i as usize]);
            if (b - a).cross(&(c - a)).norm() == 0.0 {
                return Err(SurfaceError::Degenerate { element });
            }
        }
        let glam: Vec<_> = positions.iter().map(glam_conv::to_glam).collect();
        let mesh = parry3d::shape::TriMesh::with_flags(
            glam,
            triangles,
            parry3d::shape::TriMeshFlags::ORIENTED,
        )
        .map_err(|_| SurfaceError::Empty)?;
        let mut surface = Self {
            mesh,
            velocities: vec![Vec3::zeros(); positions.len()],
            positions,
            normals: Vec::new(),
            areas: Vec::new(),
            area: 0.0,
            bounds: (Vec3::zeros(), Vec3::zeros()),
        };
        surface.normals = vec![Vec3::zeros(); surface.mesh.indices().len()];
        surface.areas = vec![0.0; surface.normals.len()];
        surface.update_element_geometry();
        Ok(surface)
    }

    /// A resting surface from a loaded mesh file.
    pub fn from_mesh(mesh: &crate::sim::mesh_io::TriangleMesh) -> Result<Self, SurfaceError> {
        Self::new(
            mesh.positions.iter().map(|&p| Vec3::from(p)).collect(),
            mesh.triangles.clone(),
        )
    }

    /// Moves or deforms the surface: new vertex positions (m) and velocities
    /// (m/s), same count and order as at construction. Refits the BVH and
    /// recomputes normals, areas and pseudo-normals. A triangle that becomes
    /// degenerate keeps its previous normal.
    ///
    /// # Panics
    /// If either slice's length differs from the vertex count.
    pub fn update_vertices(&mut self, positions: &[Vec3], velocities: &[Vec3]) {
        assert_eq!(
            positions.len(),
            self.positions.len(),
            "vertex count changed"
        );
        assert_eq!(velocities.len(), self.positions.len(), "velocity count");
        self.positions.copy_from_slice(positions);
        self.velocities.copy_from_slice(velocities);
        self.mesh.update_vertices(|glam| {
            for (g, p) in glam.iter_mut().zip(positions) {
                *g = glam_conv::to_glam(p);
            }
        });
        self.update_element_geometry();
    }

    /// Recomputes per-triangle unit normals, areas, the total area and the
    /// bounding box.
    fn update_element_geometry(&mut self) {
        let aabb = self.mesh.local_aabb();
        self.bounds = (
            glam_conv::from_glam(aabb.mins),
            glam_conv::from_glam(aabb.maxs),
        );
        for (k, t) in self.mesh.indices().iter().enumerate() {
            let [a, b, c] = t.map(|i| self.positions[i as usize]);
            let scaled = (b - a).cross(&(c - a));
            let norm = scaled.norm();
            if norm > 0.0 {
                self.normals[k] = scaled / norm;
            }
            self.areas[k] = 0.5 * norm;
        }
        self.area = self.areas.iter().sum();
    }

    /// Vertex positions (m).
    pub fn positions(&self) -> &[Vec3] {
        &self.positions
    }

    /// Vertex velocities (m/s).
    pub fn velocities(&self) -> &[Vec3] {
        &self.velocities
    }

    /// Triangles as vertex indices.
    pub fn triangles(&self) -> &[[u32; 3]] {
        self.mesh.indices()
    }

    /// Unit normal of a triangle, towards the fluid.
    pub fn normal(&self, triangle: u32) -> Vec3 {
        self.normals[triangle as usize]
    }
}

impl Surface<3> for TriSurface {
    fn closest(&self, r: Vec3, max_dist: Real) -> Option<SurfaceHit<3>> {
        use parry3d::query::PointQueryWithLocation;
        use parry3d::shape::TrianglePointLocation as Loc;
        if !near_box(&r, &self.bounds, max_dist) {
            return None;
        }
        let (proj, (tri, location)) = self
            .mesh
            .project_local_point_and_get_location_with_max_dist(
                glam_conv::to_glam(&r),
                false,
                max_dist,
            )?;
        let point = glam_conv::from_glam(proj.point);
        let x = r - point;
        let idx = self.mesh.indices()[tri as usize];
        let pseudo = self.mesh.pseudo_normals();
        let (normal, distance) = match (location, pseudo) {
            (Loc::OnEdge(i, _), Some(pn)) => feature_normal(
                x,
                glam_conv::from_glam(pn.edges_pseudo_normal[tri as usize][i as usize]),
            ),
            (Loc::OnVertex(i), Some(pn)) => feature_normal(
                x,
                glam_conv::from_glam(pn.vertices_pseudo_normal[idx[i as usize] as usize]),
            ),
            _ => {
                let n = self.normals[tri as usize];
                (n, n.dot(&x))
            }
        };
        let barycentric = location.barycentric_coordinates().unwrap_or([1.0 / 3.0; 3]);
        let velocity = (0..3)
            .map(|k| self.velocities[idx[k] as usize] * barycentric[k])
            .sum();
        Some(SurfaceHit {
            point,
            normal,
            distance,
            velocity,
            element: tri,
            barycentric,
        })
    }

    fn element_count(&self) -> usize {
        self.areas.len()
    }

    fn element_area(&self, element: u32) -> Real {
        self.areas[element as usize]
    }

    fn area(&self) -> Real {
        self.area
    }

    fn bounds(&self) -> (Vec3, Vec3) {
        self.bounds
    }

    fn positions(&self) -> &[Vec3] {
        TriSurface::positions(self)
    }

    fn cells(&self) -> Vec<Vec<u32>> {
        self.triangles().iter().map(|t| t.to_vec()).collect()
    }

    fn update_vertices(&mut self, positions: &[Vec3], velocities: &[Vec3]) {
        TriSurface::update_vertices(self, positions, velocities);
    }
}

/// A set of segments in 2D (a polyline or polygon), queried by brute force
/// behind a bounding-box test; segment `a → b` has the fluid on its left.
#[derive(Clone, Debug)]
pub struct SegmentSurface {
    positions: Vec<VecD<2>>,
    velocities: Vec<VecD<2>>,
    segments: Vec<[u32; 2]>,
    normals: Vec<VecD<2>>,
    lengths: Vec<Real>,
    vertex_pseudo_normals: Vec<VecD<2>>,
    bounds: (VecD<2>, VecD<2>),
}

impl SegmentSurface {
    /// A resting surface from vertex positions (m) and segments `[a, b]`
    /// with the fluid on their left.
    pub fn new(positions: Vec<VecD<2>>, segments: Vec<[u32; 2]>) -> Result<Self, SurfaceError> {
        if segments.is_empty() {
            return Err(SurfaceError::Empty);
        }
        for (element, s) in segments.iter().enumerate() {
            if let Some(&index) = s.iter().find(|&&i| i as usize >= positions.len()) {
                return Err(SurfaceError::BadIndex {
                    element,
                    index,
                    vertices: positions.len(),
                });
            }
            if positions[s[0] as usize] == positions[s[1] as usize] {
                return Err(SurfaceError::Degenerate { element });
            }
        }
        let n = positions.len();
        let mut surface = Self {
            velocities: vec![VecD::zeros(); n],
            positions,
            normals: vec![VecD::zeros(); segments.len()],
            lengths: vec![0.0; segments.len()],
            vertex_pseudo_normals: vec![VecD::zeros(); n],
            segments,
            bounds: (VecD::zeros(), VecD::zeros()),
        };
        surface.update_element_geometry();
        Ok(surface)
    }

    /// Moves or deforms the surface (see [`TriSurface::update_vertices`]).
    ///
    /// # Panics
    /// If either slice's length differs from the vertex count.
    pub fn update_vertices(&mut self, positions: &[VecD<2>], velocities: &[VecD<2>]) {
        assert_eq!(
            positions.len(),
            self.positions.len(),
            "vertex count changed"
        );
        assert_eq!(velocities.len(), self.positions.len(), "velocity count");
        self.positions.copy_from_slice(positions);
        self.velocities.copy_from_slice(velocities);
        self.update_element_geometry();
    }

    /// Recomputes segment normals and lengths, vertex pseudo-normals (sum of
    /// the incident segments' normals) and the bounding box.
    fn update_element_geometry(&mut self) {
        self.vertex_pseudo_normals.fill(VecD::zeros());
        for (k, s) in self.segments.iter().enumerate() {
            let t = self.positions[s[1] as usize] - self.positions[s[0] as usize];
            let length = t.norm();
            if length > 0.0 {
                self.normals[k] = VecD::<2>::new(-t.y, t.x) / length;
            }
            self.lengths[k] = length;
            for &v in s {
                self.vertex_pseudo_normals[v as usize] += self.normals[k];
            }
        }
        let mut lo = VecD::<2>::repeat(Real::INFINITY);
        let mut hi = VecD::<2>::repeat(Real::NEG_INFINITY);
        for s in &self.segments {
            for &v in s {
                lo = lo.inf(&self.positions[v as usize]);
                hi = hi.sup(&self.positions[v as usize]);
            }
        }
        self.bounds = (lo, hi);
    }

    /// Vertex positions (m).
    pub fn positions(&self) -> &[VecD<2>] {
        &self.positions
    }

    /// Segments as vertex indices.
    pub fn segments(&self) -> &[[u32; 2]] {
        &self.segments
    }
}

impl Surface<2> for SegmentSurface {
    fn closest(&self, r: VecD<2>, max_dist: Real) -> Option<SurfaceHit<2>> {
        if !near_box(&r, &self.bounds, max_dist) {
            return None;
        }
        let mut best: Option<(Real, u32, Real)> = None;
        for (k, s) in self.segments.iter().enumerate() {
            let a = self.positions[s[0] as usize];
            let ab = self.positions[s[1] as usize] - a;
            let t = ((r - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
            let d2 = (r - a - ab * t).norm_squared();
            if d2 <= max_dist * max_dist && best.is_none_or(|(b, _, _)| d2 < b) {
                best = Some((d2, k as u32, t));
            }
        }
        let (_, element, t) = best?;
        let [ia, ib] = self.segments[element as usize].map(|i| i as usize);
        let point = self.positions[ia] * (1.0 - t) + self.positions[ib] * t;
        let x = r - point;
        let (normal, distance) = if t <= 0.0 || t >= 1.0 {
            let vertex = if t <= 0.0 { ia } else { ib };
            feature_normal(x, self.vertex_pseudo_normals[vertex])
        } else {
            let n = self.normals[element as usize];
            (n, n.dot(&x))
        };
        Some(SurfaceHit {
            point,
            normal,
            distance,
            velocity: self.velocities[ia] * (1.0 - t) + self.velocities[ib] * t,
            element,
            barycentric: [1.0 - t, t, 0.0],
        })
    }

    fn element_count(&self) -> usize {
        self.segments.len()
    }

    fn element_area(&self, element: u32) -> Real {
        self.lengths[element as usize]
    }

    fn area(&self) -> Real {
        self.lengths.iter().sum()
    }

    fn bounds(&self) -> (VecD<2>, VecD<2>) {
        self.bounds
    }

    fn positions(&self) -> &[VecD<2>] {
        SegmentSurface::positions(self)
    }

    fn cells(&self) -> Vec<Vec<u32>> {
        self.segments.iter().map(|s| s.to_vec()).collect()
    }

    fn update_vertices(&mut self, positions: &[VecD<2>], velocities: &[VecD<2>]) {
        SegmentSurface::update_vertices(self, positions, velocities);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Deterministic xorshift generator in [0, 1).
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> Real {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 40) as Real / (1u64 << 24) as Real
        }
        fn vec3(&mut self, lo: Real, hi: Real) -> Vec3 {
            Vec3::new(self.next(), self.next(), self.next()) * (hi - lo) + Vec3::repeat(lo)
        }
    }

    /// Closest point on triangle `abc` to `p` (Ericson, Real-Time Collision
    /// Detection, 5.1.5), the reference for the BVH query.
    fn closest_on_triangle(p: Vec3, a: Vec3, b: Vec3, c: Vec3) -> Vec3 {
        let (ab, ac, ap) = (b - a, c - a, p - a);
        let (d1, d2) = (ab.dot(&ap), ac.dot(&ap));
        if d1 <= 0.0 && d2 <= 0.0 {
            return a;
        }
        let bp = p - b;
        let (d3, d4) = (ab.dot(&bp), ac.dot(&bp));
        if d3 >= 0.0 && d4 <= d3 {
            return b;
        }
        let vc = d1 * d4 - d3 * d2;
        if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
            return a + ab * (d1 / (d1 - d3));
        }
        let cp = p - c;
        let (d5, d6) = (ab.dot(&cp), ac.dot(&cp));
        if d6 >= 0.0 && d5 <= d6 {
            return c;
        }
        let vb = d5 * d2 - d1 * d6;
        if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
            return a + ac * (d2 / (d2 - d6));
        }
        let va = d3 * d6 - d5 * d4;
        if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
            return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
        }
        let denom = 1.0 / (va + vb + vc);
        a + ab * (vb * denom) + ac * (vc * denom)
    }

    /// Whether `r` is inside a closed triangle mesh: total solid angle of the
    /// triangles seen from `r` (Van Oosterom and Strackee 1983) is ±4π
    /// inside, 0 outside.
    fn winding_inside(tris: &[[Vec3; 3]], r: Vec3) -> bool {
        let omega: Real = tris
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|p| p - r);
                let (la, lb, lc) = (a.norm(), b.norm(), c.norm());
                let num = a.dot(&b.cross(&c));
                let den = la * lb * lc + a.dot(&b) * lc + a.dot(&c) * lb + b.dot(&c) * la;
                2.0 * num.atan2(den)
            })
            .sum();
        omega.abs() > std::f32::consts::TAU
    }

    /// A bumpy closed surface: an octahedron subdivided twice, vertices
    /// pushed to random radii, outward normals.
    fn bumpy_sphere(rng: &mut Rng) -> TriSurface {
        let mut positions = vec![
            Vec3::x(),
            -Vec3::x(),
            Vec3::y(),
            -Vec3::y(),
            Vec3::z(),
            -Vec3::z(),
        ];
        let mut triangles: Vec<[u32; 3]> = vec![
            [0, 2, 4],
            [2, 1, 4],
            [1, 3, 4],
            [3, 0, 4],
            [2, 0, 5],
            [1, 2, 5],
            [3, 1, 5],
            [0, 3, 5],
        ];
        for _ in 0..2 {
            let mut midpoint = std::collections::HashMap::new();
            let mut mid = |i: u32, j: u32, positions: &mut Vec<Vec3>| {
                *midpoint.entry((i.min(j), i.max(j))).or_insert_with(|| {
                    positions
                        .push(((positions[i as usize] + positions[j as usize]) * 0.5).normalize());
                    positions.len() as u32 - 1
                })
            };
            triangles = triangles
                .iter()
                .flat_map(|&[a, b, c]| {
                    let (ab, bc, ca) = (
                        mid(a, b, &mut positions),
                        mid(b, c, &mut positions),
                        mid(c, a, &mut positions),
                    );
                    [[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]
                })
                .collect();
        }
        for p in &mut positions {
            *p *= 0.8 + 0.4 * rng.next();
        }
        TriSurface::new(positions, triangles).unwrap()
    }

    #[test]
    fn trisurface_closest_matches_brute_force_over_all_triangles() {
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        let surface = bumpy_sphere(&mut rng);
        let tris: Vec<[Vec3; 3]> = surface
            .triangles()
            .iter()
            .map(|t| t.map(|i| surface.positions()[i as usize]))
            .collect();
        let max_dist = 0.3;
        let (mut hits, mut misses) = (0, 0);
        for _ in 0..2000 {
            let r = rng.vec3(-1.5, 1.5);
            let best = tris
                .iter()
                .map(|[a, b, c]| (r - closest_on_triangle(r, *a, *b, *c)).norm())
                .fold(Real::INFINITY, Real::min);
            match surface.closest(r, max_dist) {
                Some(hit) => {
                    hits += 1;
                    assert!(best < max_dist + 1e-5);
                    assert!(((r - hit.point).norm() - best).abs() < 1e-5, "at {r:?}");
                    assert!((hit.normal.norm() - 1.0).abs() < 1e-5);
                    // |λ·x| is the distance, or less behind an edge (pseudo-normal).
                    assert!(hit.distance.abs() <= best + 1e-5);
                    // The point lies on the reported triangle, at its barycentric coordinates.
                    let [a, b, c] = tris[hit.element as usize];
                    let p =
                        a * hit.barycentric[0] + b * hit.barycentric[1] + c * hit.barycentric[2];
                    assert!((p - hit.point).norm() < 1e-5);
                    // Behind (negative) exactly when inside the closed surface.
                    if best > 1e-3 {
                        assert_eq!(hit.distance < 0.0, winding_inside(&tris, r), "at {r:?}");
                    }
                }
                None => {
                    misses += 1;
                    assert!(best > max_dist - 1e-5, "missed a hit at {best} from {r:?}");
                }
            }
        }
        assert!(hits > 200 && misses > 200, "hits {hits}, misses {misses}");
    }

    /// A 2 m square plate in z = 0, normal +z, vertex velocities given.
    fn plate(velocities: [Vec3; 4]) -> TriSurface {
        let positions = vec![
            Vec3::new(-1.0, -1.0, 0.0),
            Vec3::new(1.0, -1.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(-1.0, 1.0, 0.0),
        ];
        let mut s = TriSurface::new(positions.clone(), vec![[0, 1, 2], [0, 2, 3]]).unwrap();
        s.update_vertices(&positions, &velocities);
        s
    }

    #[test]
    fn plate_normal_distance_is_signed_and_edges_are_rounded() {
        let s = plate([Vec3::zeros(); 4]);
        assert!((s.area() - 4.0).abs() < 1e-6);
        let front = s.closest(Vec3::new(0.3, 0.2, 0.01), 0.1).unwrap();
        assert_eq!(front.normal, Vec3::z());
        assert!((front.distance - 0.01).abs() < 1e-7);
        let behind = s.closest(Vec3::new(0.3, 0.2, -0.01), 0.1).unwrap();
        assert_eq!(behind.normal, Vec3::z());
        assert!((behind.distance + 0.01).abs() < 1e-7);
        // Beyond the edge on the fluid side: normal from the edge to the particle.
        let r = Vec3::new(1.03, 0.0, 0.04);
        let edge = s.closest(r, 0.1).unwrap();
        assert!((edge.normal - Vec3::new(0.6, 0.0, 0.8)).norm() < 1e-5);
        assert!((edge.distance - 0.05).abs() < 1e-6);
        // Beyond the edge behind the plate: pushed along the edge pseudo-normal.
        let e = s.closest(Vec3::new(1.03, 0.0, -0.04), 0.1).unwrap();
        assert!((e.normal - Vec3::z()).norm() < 1e-5);
        assert!((e.distance + 0.04).abs() < 1e-6);
        assert!(s.closest(Vec3::new(0.0, 0.0, 0.2), 0.1).is_none());
    }

    #[test]
    fn hit_velocity_interpolates_vertex_velocities_barycentrically() {
        let v = [Vec3::x(), Vec3::y(), Vec3::z(), Vec3::zeros()];
        let s = plate(v);
        let r = Vec3::new(0.5, -0.5, 0.01);
        let hit = s.closest(r, 0.1).unwrap();
        let expected: Vec3 = s.triangles()[hit.element as usize]
            .iter()
            .zip(hit.barycentric)
            .map(|(&i, w)| v[i as usize] * w)
            .sum();
        assert!((hit.velocity - expected).norm() < 1e-6);
        // Triangle 0 at (0.5, −0.5): weights 0.25 (a), 0.5 (b), 0.25 (c).
        assert!((hit.velocity - Vec3::new(0.25, 0.5, 0.25)).norm() < 1e-5);
    }

    #[test]
    fn segment_surface_normals_and_corner_pseudo_normals() {
        // An L: floor (0,0)→(1,0) and right wall (1,0)→(1,1), fluid above-left.
        let s = SegmentSurface::new(
            vec![
                VecD::<2>::new(0.0, 0.0),
                VecD::<2>::new(1.0, 0.0),
                VecD::<2>::new(1.0, 1.0),
            ],
            vec![[0, 1], [1, 2]],
        )
        .unwrap();
        assert!((s.area() - 2.0).abs() < 1e-6);
        let floor = s.closest(VecD::<2>::new(0.5, 0.01), 0.1).unwrap();
        assert_eq!((floor.normal, floor.element), (VecD::<2>::new(0.0, 1.0), 0));
        let wall = s.closest(VecD::<2>::new(0.98, 0.5), 0.1).unwrap();
        assert_eq!((wall.normal, wall.element), (VecD::<2>::new(-1.0, 0.0), 1));
        assert!((wall.distance - 0.02).abs() < 1e-6);
        // Outside the corner: pushed back in along the corner's pseudo-normal.
        let out = s.closest(VecD::<2>::new(1.02, -0.02), 0.1).unwrap();
        let pn = VecD::<2>::new(-1.0, 1.0).normalize();
        assert!((out.normal - pn).norm() < 1e-5);
        assert!(out.distance < 0.0);
        // Far away: rejected by the bounding box.
        assert!(s.closest(VecD::<2>::new(3.0, 3.0), 0.1).is_none());
    }

    #[test]
    fn surfaces_reject_bad_elements() {
        let p = vec![Vec3::zeros(), Vec3::x(), Vec3::x() * 2.0];
        assert_eq!(
            TriSurface::new(p.clone(), vec![[0, 1, 2]]).unwrap_err(),
            SurfaceError::Degenerate { element: 0 }
        );
        assert!(matches!(
            TriSurface::new(p, vec![[0, 1, 5]]),
            Err(SurfaceError::BadIndex { index: 5, .. })
        ));
        assert_eq!(
            SegmentSurface::new(vec![], vec![]).unwrap_err(),
            SurfaceError::Empty
        );
    }
}
