//! Wall geometry: checked shapes turned into [`Surface`]s for the compliant
//! law, boundary-particle positions behind the same surfaces (so both
//! methods run the same scene), and kinematically moving walls.
//!
//! The shapes arrive typed and checked (the scene's `[[walls]]` entries are
//! read and validated in `scene/walls.rs`): points are `D`-vectors, normals
//! unit, sizes positive. One surface per box face (a particle in a corner
//! feels both faces), per plane, per tube (plus one per cap), per mesh.
//! Fluid is inside boxes and tubes; a plane's fluid is on its normal's side;
//! a mesh's fluid is on its triangles' counter-clockwise side.

use crate::sim::boundary::geometry::{SegmentSurface, Surface, SurfaceError, TriSurface};
use crate::sim::{Real, Vec3, VecD};
use nalgebra::SMatrix;

/// A box face: the face at the box's minimum or maximum along an axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BoxFace {
    /// Axis 0, 1 or 2.
    pub axis: usize,
    /// Whether the face is at the maximum (`+`) side.
    pub max_side: bool,
}

/// A wall shape that exists in 2D (segments) and 3D (rectangles).
#[derive(Clone, Debug, PartialEq)]
pub enum FlatShape<const D: usize> {
    /// Axis-aligned box holding the fluid inside: one surface per closed
    /// face, normals inward.
    Box {
        /// Minimum corner (m), below `max` on every axis.
        min: VecD<D>,
        /// Maximum corner (m).
        max: VecD<D>,
        /// Faces that carry a wall, in axis order, minimum side first.
        closed_faces: Vec<BoxFace>,
    },
    /// A square (3D) or segment (2D) centred at `point`, fluid on the side
    /// `normal` points to.
    Plane {
        /// Centre (m).
        point: VecD<D>,
        /// Unit normal towards the fluid.
        normal: VecD<D>,
        /// Half the side of the square or half the segment length (m), > 0.
        half_size: Real,
    },
}

/// A polygonal tube: `segments` flat sides around the last frame axis,
/// holding the fluid inside (3D only).
#[derive(Clone, Debug, PartialEq)]
pub struct Tube {
    /// Centre of the tube (m).
    pub centre: Vec3,
    /// Orthonormal right-handed frame whose last column is the axis.
    pub frame: nalgebra::Matrix3<Real>,
    /// Radius (m), > 0.
    pub radius: Real,
    /// Length along the axis (m), > 0.
    pub length: Real,
    /// Number of flat sides around the axis, ≥ 3.
    pub segments: u32,
    /// Whether both ends are closed by a disc (one surface each).
    pub capped: bool,
}

/// A wall shape of a 3D scene.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape3 {
    /// A box or a plane.
    Flat(FlatShape<3>),
    /// A tube.
    Tube(Tube),
    /// A triangle mesh, fluid on the triangles' counter-clockwise side.
    Mesh {
        /// Vertex positions (m).
        positions: Vec<Vec3>,
        /// Triangles as vertex indices.
        triangles: Vec<[u32; 3]>,
    },
}

/// The lattice boundary particles of a wall sit on: `origin + axes · (i + ½) · spacing`.
pub type LatticeFrame<const D: usize> = (VecD<D>, SMatrix<Real, D, D>);

impl<const D: usize> FlatShape<D> {
    /// The boundary-particle lattice: aligned with the box corner `min` or
    /// with the plane's frame (last axis the normal).
    pub fn lattice(&self) -> LatticeFrame<D> {
        match self {
            FlatShape::Box { min, .. } => (*min, SMatrix::identity()),
            FlatShape::Plane { point, normal, .. } => (*point, frame_with_last_axis(*normal)),
        }
    }
}

impl FlatShape<2> {
    /// The segments of the shape, at rest.
    pub fn surfaces(&self) -> Result<Vec<Box<dyn Surface<2>>>, SurfaceError> {
        let segment = |centre: VecD<2>, normal: VecD<2>, half: Real| {
            // Fluid on the left of a → b: direction (n_y, −n_x).
            let t = VecD::<2>::new(normal.y, -normal.x) * half;
            let s = SegmentSurface::new(vec![centre - t, centre + t], vec![[0, 1]])?;
            Ok(Box::new(s) as Box<dyn Surface<2>>)
        };
        match self {
            FlatShape::Box {
                min,
                max,
                closed_faces,
            } => {
                let mid = (min + max) * 0.5;
                closed_faces
                    .iter()
                    .map(|f| {
                        let mut centre = mid;
                        centre[f.axis] = if f.max_side { max[f.axis] } else { min[f.axis] };
                        let mut normal = VecD::<2>::zeros();
                        normal[f.axis] = if f.max_side { -1.0 } else { 1.0 };
                        let other = 1 - f.axis;
                        segment(centre, normal, 0.5 * (max[other] - min[other]))
                    })
                    .collect()
            }
            FlatShape::Plane {
                point,
                normal,
                half_size,
            } => Ok(vec![segment(*point, *normal, *half_size)?]),
        }
    }
}

impl Shape3 {
    /// The triangle surfaces of the shape, at rest.
    pub fn surfaces(&self) -> Result<Vec<Box<dyn Surface<3>>>, SurfaceError> {
        let surface = |(positions, triangles): (Vec<Vec3>, Vec<[u32; 3]>)| {
            Ok(Box::new(TriSurface::new(positions, triangles)?) as Box<dyn Surface<3>>)
        };
        match self {
            Shape3::Flat(FlatShape::Box {
                min,
                max,
                closed_faces,
            }) => {
                let mid = (min + max) * 0.5;
                closed_faces
                    .iter()
                    .map(|f| {
                        let mut centre = mid;
                        centre[f.axis] = if f.max_side { max[f.axis] } else { min[f.axis] };
                        // u × v = +axis; swapped for the inward normal of a max face.
                        let (mut a, mut b) = ((f.axis + 1) % 3, (f.axis + 2) % 3);
                        if f.max_side {
                            std::mem::swap(&mut a, &mut b);
                        }
                        let u = Vec3::ith(a, 0.5 * (max[a] - min[a]));
                        let v = Vec3::ith(b, 0.5 * (max[b] - min[b]));
                        surface(rectangle(centre, u, v))
                    })
                    .collect()
            }
            Shape3::Flat(FlatShape::Plane {
                point,
                normal,
                half_size,
            }) => {
                let frame = frame_with_last_axis(*normal);
                let u = frame.column(0) * *half_size;
                let v = frame.column(1) * *half_size;
                Ok(vec![surface(rectangle(*point, u, v))?])
            }
            Shape3::Tube(tube) => {
                let mut out = vec![surface(tube.side())?];
                if tube.capped {
                    out.push(surface(tube.cap(false))?);
                    out.push(surface(tube.cap(true))?);
                }
                Ok(out)
            }
            Shape3::Mesh {
                positions,
                triangles,
            } => Ok(vec![surface((positions.clone(), triangles.clone()))?]),
        }
    }

    /// The boundary-particle lattice: the flat shape's, the tube's axis from
    /// its bottom end, or the mesh's bounding box corner (from `surfaces`).
    pub fn lattice(&self, surfaces: &[Box<dyn Surface<3>>]) -> LatticeFrame<3> {
        match self {
            Shape3::Flat(flat) => flat.lattice(),
            Shape3::Tube(tube) => {
                let a = tube.frame.column(2).into_owned();
                (tube.centre - a * (0.5 * tube.length), tube.frame)
            }
            Shape3::Mesh { .. } => {
                let lo = surfaces
                    .iter()
                    .map(|s| s.bounds().0)
                    .fold(Vec3::repeat(Real::INFINITY), |a, b| a.inf(&b));
                (lo, SMatrix::identity())
            }
        }
    }
}

/// An orthonormal, right-handed frame whose last column is `n` (unit).
pub fn frame_with_last_axis<const D: usize>(n: VecD<D>) -> SMatrix<Real, D, D> {
    let mut frame = SMatrix::<Real, D, D>::identity();
    if D == 2 {
        // (n_y, −n_x) then n: determinant n_y² + n_x² = 1.
        frame[(0, 0)] = n[1];
        frame[(1, 0)] = -n[0];
    } else {
        let n3 = Vec3::new(n[0], n[1], n[2]);
        let helper = if n3.x.abs() < 0.9 {
            Vec3::x()
        } else {
            Vec3::y()
        };
        let u = helper.cross(&n3).normalize();
        let v = n3.cross(&u);
        for k in 0..3 {
            frame[(k, 0)] = u[k];
            frame[(k, 1)] = v[k];
        }
    }
    frame.set_column(D - 1, &n);
    frame
}

/// Two triangles covering the rectangle `centre ± u ± v`, normal along
/// `u × v`.
fn rectangle(centre: Vec3, u: Vec3, v: Vec3) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    (
        vec![
            centre - u - v,
            centre + u - v,
            centre + u + v,
            centre - u + v,
        ],
        vec![[0, 1, 2], [0, 2, 3]],
    )
}

impl Tube {
    /// Vertex `i` of the ring at the bottom (`top = false`) or top end.
    fn ring(&self, i: u32, top: bool) -> Vec3 {
        let theta = std::f32::consts::TAU * (i % self.segments) as Real / self.segments as Real;
        let (u, w, a) = (
            self.frame.column(0),
            self.frame.column(1),
            self.frame.column(2),
        );
        let end = if top { 0.5 } else { -0.5 } * self.length;
        self.centre + (u * theta.cos() + w * theta.sin()) * self.radius + a * end
    }

    /// The side: two triangles per flat side, normals towards the axis.
    /// Vertices `2i` (bottom) and `2i + 1` (top).
    fn side(&self) -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let n = self.segments;
        let positions = (0..n)
            .flat_map(|i| [self.ring(i, false), self.ring(i, true)])
            .collect();
        let triangles = (0..n)
            .flat_map(|i| {
                let (b0, t0) = (2 * i, 2 * i + 1);
                let (b1, t1) = (2 * ((i + 1) % n), 2 * ((i + 1) % n) + 1);
                [[b0, t1, b1], [b0, t0, t1]]
            })
            .collect();
        (positions, triangles)
    }

    /// A disc closing one end, fanned from its centre, normal into the tube.
    fn cap(&self, top: bool) -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let n = self.segments;
        let end = if top { 0.5 } else { -0.5 } * self.length;
        let mut positions = vec![self.centre + self.frame.column(2) * end];
        positions.extend((0..n).map(|i| self.ring(i, top)));
        let triangles = (0..n)
            .map(|i| {
                let (p, q) = (1 + i, 1 + (i + 1) % n);
                if top { [0, q, p] } else { [0, p, q] }
            })
            .collect();
        (positions, triangles)
    }
}

/// Lattice points `origin + frame · (i + ½) · spacing` (integer `i`) lying
/// behind `surfaces` by less than `layers · spacing`: each point is given to
/// its nearest surface (lowest index on ties) and kept when its signed
/// distance to it is in `[−layers·spacing, 0)`. Deterministic order.
pub fn sample_behind<const D: usize>(
    surfaces: &[Box<dyn Surface<D>>],
    (origin, frame): &LatticeFrame<D>,
    spacing: Real,
    layers: usize,
) -> Vec<VecD<D>> {
    let depth = layers as Real * spacing;
    let mut points = Vec::new();
    for (owner, surface) in surfaces.iter().enumerate() {
        // Lattice index range covering this surface's bounds, inflated.
        let (lo, hi) = surface.bounds();
        let mut first = [i64::MAX; D];
        let mut last = [i64::MIN; D];
        for corner in 0..(1usize << D) {
            let p = VecD::<D>::from_fn(|k, _| if corner >> k & 1 == 1 { hi[k] } else { lo[k] });
            let local = frame.transpose() * (p - origin) / spacing;
            for k in 0..D {
                let margin = layers as Real + 1.0;
                first[k] = first[k].min((local[k] - margin).floor() as i64);
                last[k] = last[k].max((local[k] + margin).ceil() as i64);
            }
        }
        let mut index = first;
        'lattice: loop {
            let local = VecD::<D>::from_fn(|k, _| (index[k] as Real + 0.5) * spacing);
            let p = origin + frame * local;
            let nearest = surfaces
                .iter()
                .enumerate()
                .filter_map(|(j, s)| s.closest(p, depth).map(|h| (j, h)))
                .min_by(|a, b| {
                    let da = (p - a.1.point).norm_squared();
                    let db = (p - b.1.point).norm_squared();
                    da.total_cmp(&db).then(a.0.cmp(&b.0))
                });
            if nearest
                .is_some_and(|(j, hit)| j == owner && hit.distance < 0.0 && hit.distance >= -depth)
            {
                points.push(p);
            }
            for k in 0..D {
                index[k] += 1;
                if index[k] <= last[k] {
                    continue 'lattice;
                }
                index[k] = first[k];
            }
            break;
        }
    }
    points
}

/// A wall translating at constant velocity: its surfaces' rest vertices
/// and the velocity, placed at any time by moving the vertices (the
/// surface velocity enters the contact law, eq. 13, `ẋ = v − ṗ_c`).
#[derive(Clone, Debug, PartialEq)]
pub struct MovingWall<const D: usize> {
    /// Indices of the wall's surfaces in the list they are placed in.
    pub surfaces: Vec<usize>,
    /// Vertex positions at t = 0 of each of those surfaces (m).
    pub rest: Vec<Vec<VecD<D>>>,
    /// Velocity of every vertex (m/s).
    pub velocity: VecD<D>,
}

impl<const D: usize> MovingWall<D> {
    /// The wall made of the surfaces `all[first..]`, at rest, moving at
    /// `velocity`.
    pub fn new(all: &[Box<dyn Surface<D>>], first: usize, velocity: VecD<D>) -> Self {
        let surfaces: Vec<usize> = (first..all.len()).collect();
        let rest = surfaces
            .iter()
            .map(|&k| all[k].positions().to_vec())
            .collect();
        Self {
            surfaces,
            rest,
            velocity,
        }
    }

    /// Places the wall's surfaces in `all` where they are at `time` (s):
    /// every vertex at `rest + velocity · time`, moving at `velocity`.
    pub fn place(&self, all: &mut [Box<dyn Surface<D>>], time: f64) {
        let shift = self.velocity * time as Real;
        for (&k, rest) in self.surfaces.iter().zip(&self.rest) {
            let positions: Vec<VecD<D>> = rest.iter().map(|p| p + shift).collect();
            all[k].update_vertices(&positions, &vec![self.velocity; rest.len()]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The box [0,1]×[0,0.5] with its top open, in 2D.
    fn open_tank() -> FlatShape<2> {
        let faces = [(0, false), (0, true), (1, false)];
        FlatShape::Box {
            min: VecD::<2>::new(0.0, 0.0),
            max: VecD::<2>::new(1.0, 0.5),
            closed_faces: faces
                .map(|(axis, max_side)| BoxFace { axis, max_side })
                .to_vec(),
        }
    }

    #[test]
    fn moving_wall_places_vertices_at_rest_plus_velocity_times_time() {
        let plate = FlatShape::Plane {
            point: VecD::<2>::new(0.5, 0.0),
            normal: VecD::<2>::new(-1.0, 0.0),
            half_size: 1.0,
        };
        let mut surfaces = open_tank().surfaces().unwrap();
        let first = surfaces.len();
        surfaces.extend(plate.surfaces().unwrap());
        let wall = MovingWall::new(&surfaces, first, VecD::<2>::new(-2.0, 0.0));
        assert_eq!(wall.surfaces, vec![3]);
        let r = VecD::<2>::new(-0.5, 0.1);
        wall.place(&mut surfaces, 0.0);
        let hit0 = surfaces[3].closest(r, 10.0).unwrap();
        assert!((hit0.distance - 1.0).abs() < 1e-5);
        assert_eq!(hit0.velocity, VecD::<2>::new(-2.0, 0.0));
        wall.place(&mut surfaces, 0.25);
        // 0.25 s at 2 m/s towards the particle: half a metre closer.
        let hit = surfaces[3].closest(r, 10.0).unwrap();
        assert!((hit.distance - 0.5).abs() < 1e-5, "{}", hit.distance);
        assert_eq!(hit.velocity, VecD::<2>::new(-2.0, 0.0));
        assert_eq!(surfaces[3].positions()[0].x, 0.0);
        // The tank is not moved.
        assert_eq!(
            surfaces[0].positions(),
            open_tank().surfaces().unwrap()[0].positions()
        );
    }

    #[test]
    fn sampled_particles_fill_layers_behind_the_surfaces_on_the_lattice() {
        let (s, layers) = (0.1, 3);
        let tank = open_tank();
        let surfaces = tank.surfaces().unwrap();
        let points = sample_behind(&surfaces, &tank.lattice(), s, layers);
        let mut keys = std::collections::HashSet::new();
        for p in &points {
            // On the lattice min + (i + ½) s, outside the fluid region, never twice.
            let i = p.map(|c| c / s - 0.5);
            assert!(i.iter().all(|c| (c - c.round()).abs() < 1e-3), "{p:?}");
            assert!(keys.insert(i.map(|c| c.round() as i64)), "duplicate {p:?}");
            assert!(
                !(p.x > 0.0 && p.x < 1.0 && p.y > 0.0),
                "inside the box: {p:?}"
            );
            let depth = surfaces
                .iter()
                .filter_map(|w| w.closest(*p, 1.0))
                .map(|h| (*p - h.point).norm())
                .fold(Real::INFINITY, Real::min);
            assert!(depth <= layers as Real * s + 1e-5);
        }
        // Under the floor: 3 full rows across x ∈ (0, 1), at y = −0.05, −0.15, −0.25.
        for row in 0..3 {
            let y = -(row as Real + 0.5) * s;
            let n = points
                .iter()
                .filter(|p| (p.y - y).abs() < 1e-4 && p.x > 0.0 && p.x < 1.0)
                .count();
            assert_eq!(n, 10, "row {row}");
        }
        // Beside each side wall: 3 columns over the wall height y ∈ (0, 0.5).
        let left = points
            .iter()
            .filter(|p| p.x < 0.0 && p.y > 0.0 && p.y < 0.5)
            .count();
        assert_eq!(left, 15);
        // 3D: a floor plane of half size 0.5 gives 10 × 10 per layer.
        let plane = Shape3::Flat(FlatShape::Plane {
            point: Vec3::zeros(),
            normal: Vec3::z(),
            half_size: 0.5,
        });
        let floor = plane.surfaces().unwrap();
        let pts = sample_behind(&floor, &plane.lattice(&floor), s, 2);
        let under = pts
            .iter()
            .filter(|p| p.x.abs() < 0.5 && p.y.abs() < 0.5)
            .count();
        assert_eq!(under, 200);
        assert!(pts.iter().all(|p| p.z < 0.0 && p.z > -0.2));
    }
}
