//! Wall descriptions of a scene's `[[walls]]` entries, turned into
//! [`Surface`]s for the compliant law or into boundary-particle positions on
//! the same surfaces, so both methods run the same scene.
//!
//! ```toml
//! [[walls]]
//! name = "tank"
//! kind = "box"                 # box | plane | cylinder | mesh
//! min = [0.0, 0.0, 0.0]
//! max = [1.0, 0.5, 0.6]
//! open_faces = ["+z"]
//! model = "compliant"          # compliant (default) | particles
//! k_s = 1.0e4                  # material keys, compliant only
//! b_s = 0.5
//! mu_k = 0.0
//! ```
//!
//! A compliant plane may move kinematically: `velocity = [vx, vy(, vz)]`
//! (m/s) translates it at constant velocity from its `point` at t = 0, and
//! its surface velocity enters the contact law (eq. 13, `ẋ = v − ṗ_c`).
//!
//! One surface per box face (a particle in a corner feels both faces), per
//! plane, per tube (plus one per cap), per mesh file. Fluid is inside boxes
//! and tubes; a plane's fluid is on its normal's side; a mesh's fluid is on
//! its triangles' counter-clockwise side.

use std::any::Any;
use std::path::{Path, PathBuf};

use crate::sim::boundary::compliant::CompliantMaterial;
use crate::sim::boundary::geometry::{SegmentSurface, Surface, SurfaceError, TriSurface};
use crate::sim::mesh_io::{MeshError, load_mesh};
use crate::sim::{Real, Vec3, VecD};

/// How a wall acts on the fluid.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WallModel {
    /// The paper's compliant polygons (section 3.2).
    #[default]
    Compliant,
    /// Classic boundary particles placed behind the surfaces.
    Particles,
}

/// A box face, written `"-x"`, `"+x"`, `"-y"`, `"+y"`, `"-z"`, `"+z"`: the
/// face at the box's minimum or maximum along that axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BoxFace {
    /// Axis 0, 1 or 2.
    pub axis: usize,
    /// Whether the face is at the maximum (`+`) side.
    pub max_side: bool,
}

impl std::str::FromStr for BoxFace {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let mut chars = s.chars();
        let max_side = match chars.next() {
            Some('+') => true,
            Some('-') => false,
            _ => return Err(format!("box face `{s}` must start with + or -")),
        };
        let axis = match (chars.next(), chars.next()) {
            (Some('x'), None) => 0,
            (Some('y'), None) => 1,
            (Some('z'), None) => 2,
            _ => return Err(format!("box face `{s}` must be one of -x +x -y +y -z +z")),
        };
        Ok(Self { axis, max_side })
    }
}

/// The geometry of a wall. Coordinates are lists of `D` numbers.
#[derive(Clone, Debug, PartialEq)]
pub enum WallShape {
    /// Axis-aligned box holding the fluid inside: one surface per face
    /// (segments in 2D), normals inward, `open_faces` left out.
    Box {
        /// Minimum corner (m).
        min: Vec<Real>,
        /// Maximum corner (m).
        max: Vec<Real>,
        /// Faces without wall.
        open_faces: Vec<BoxFace>,
    },
    /// A square (3D) or segment (2D) centred at `point`, fluid on the side
    /// `normal` points to.
    Plane {
        /// Centre (m).
        point: Vec<Real>,
        /// Normal towards the fluid (any length).
        normal: Vec<Real>,
        /// Half the side of the square or half the segment length (m).
        half_size: Real,
    },
    /// A tube around `axis` (3D only) holding the fluid inside, approximated
    /// by `segments` flat sides; open ends unless `capped`.
    Cylinder {
        /// Centre of the tube (m).
        centre: Vec3,
        /// Axis direction (any length).
        axis: Vec3,
        /// Radius (m).
        radius: Real,
        /// Length along the axis (m).
        length: Real,
        /// Number of flat sides around the axis (default 32).
        segments: u32,
        /// Whether both ends are closed by a disc (one surface each).
        capped: bool,
    },
    /// A triangle mesh file, OBJ or STL (3D only), relative to the scene
    /// file's directory, fluid on the triangles' counter-clockwise side.
    Mesh {
        /// The file.
        file: PathBuf,
        /// Uniform scale applied first (default 1).
        scale: Real,
        /// Translation applied after scaling (m, default 0).
        translate: Vec3,
        /// Reverse every triangle (fluid on the other side).
        flip_normals: bool,
    },
}

/// One `[[walls]]` entry: a named shape, the model that represents it and,
/// for compliant walls, its material.
#[derive(Clone, Debug, PartialEq, serde::Deserialize)]
#[serde(try_from = "RawWall")]
pub struct WallSpec {
    /// Name used in logs and per-wall output (force, pressure).
    pub name: String,
    /// Geometry (keys `kind` and the shape's own keys).
    pub shape: WallShape,
    /// Compliant polygons or boundary particles (default compliant).
    pub model: WallModel,
    /// Contact material (keys `k_s`, `b_s`, `mu_k`, `contact_distance`);
    /// only meaningful for compliant walls.
    pub material: CompliantMaterial,
    /// Constant translation velocity of a moving compliant plane (m/s, `D`
    /// components); `None` for a wall at rest.
    pub velocity: Option<Vec<Real>>,
}

/// Why a wall could not be turned into surfaces or particles.
#[derive(Debug, thiserror::Error)]
pub enum WallError {
    /// A coordinate list has the wrong number of components.
    #[error("Dimension: wall `{wall}`: `{key}` has {found} components, the scene is {expected}D")]
    Dimension {
        /// The wall.
        wall: String,
        /// The key.
        key: &'static str,
        /// Components given.
        found: usize,
        /// Scene dimension.
        expected: usize,
    },
    /// The shape exists only in 3D.
    #[error("Only3d: wall `{wall}`: a {kind} wall needs a 3D scene; use a box or a plane in 2D")]
    Only3d {
        /// The wall.
        wall: String,
        /// The shape kind.
        kind: &'static str,
    },
    /// A face name refers to an axis the scene does not have.
    #[error("BadFace: wall `{wall}`: face {face} does not exist in {dim}D")]
    BadFace {
        /// The wall.
        wall: String,
        /// The face, as written.
        face: String,
        /// Scene dimension.
        dim: usize,
    },
    /// A size, radius, normal or scale is zero, negative or not finite.
    #[error("BadGeometry: wall `{wall}`: {reason}")]
    BadGeometry {
        /// The wall.
        wall: String,
        /// What is wrong.
        reason: String,
    },
    /// The mesh file could not be loaded.
    #[error("Mesh: wall `{wall}`: {source}")]
    Mesh {
        /// The wall.
        wall: String,
        /// The loader's error.
        source: MeshError,
    },
    /// The mesh is unusable as a surface (degenerate triangle, bad index).
    #[error("Surface: wall `{wall}`: {source}")]
    Surface {
        /// The wall.
        wall: String,
        /// The surface builder's error.
        source: SurfaceError,
    },
    /// Scenes are 2D or 3D.
    #[error("UnsupportedDimension: walls exist in 2D and 3D, not {0}D")]
    UnsupportedDimension(usize),
}

/// Moves a value built for dimension `A` into the identical type for the
/// generic `D` of the caller, which the caller has checked equals `A`.
fn same_dim<T: 'static, U: 'static>(value: T) -> U {
    *(Box::new(value) as Box<dyn Any>)
        .downcast::<U>()
        .unwrap_or_else(|_| unreachable!("dimension checked by the caller"))
}

impl WallSpec {
    /// The surfaces of this wall in a `D`-dimensional scene (D = 2 or 3),
    /// at rest. Mesh files are resolved against `base_dir`.
    pub fn surfaces<const D: usize>(
        &self,
        base_dir: &Path,
    ) -> Result<Vec<Box<dyn Surface<D>>>, WallError> {
        self.surfaces_moving::<D>(base_dir, VecD::<D>::zeros())
    }

    /// The surfaces of this wall at time `time` (s): a moving plane
    /// (`velocity` set) is translated by `velocity · time` and every vertex
    /// carries that velocity; any other wall is at rest.
    pub fn surfaces_at<const D: usize>(
        &self,
        base_dir: &Path,
        time: f64,
    ) -> Result<Vec<Box<dyn Surface<D>>>, WallError> {
        let Some(v) = &self.velocity else {
            return self.surfaces::<D>(base_dir);
        };
        let v = self.vector::<D>("velocity", v)?;
        let mut moved = self.clone();
        if let WallShape::Plane { point, .. } = &mut moved.shape {
            for (p, vk) in point.iter_mut().zip(v.iter()) {
                *p += vk * time as Real;
            }
        }
        moved.surfaces_moving::<D>(base_dir, v)
    }

    /// The surfaces with every vertex moving at `velocity` (m/s).
    fn surfaces_moving<const D: usize>(
        &self,
        base_dir: &Path,
        velocity: VecD<D>,
    ) -> Result<Vec<Box<dyn Surface<D>>>, WallError> {
        match D {
            2 => Ok(same_dim(self.surfaces_2d(same_dim(velocity))?)),
            3 => Ok(same_dim(self.surfaces_3d(base_dir, same_dim(velocity))?)),
            d => Err(WallError::UnsupportedDimension(d)),
        }
    }

    /// Boundary-particle positions (m) for `model = "particles"`: lattice
    /// points of spacing `spacing` lying behind this wall's surfaces by
    /// less than `layers · spacing` (see [`sample_behind`]). The lattice is
    /// aligned with the box corner `min`, the plane's frame, the tube's
    /// axis or, for meshes, the mesh's bounding box, and offset half a
    /// spacing, so its first layer sits half a spacing behind the surface
    /// like the fluid sits half a spacing in front.
    pub fn sample_points<const D: usize>(
        &self,
        base_dir: &Path,
        spacing: Real,
        layers: usize,
    ) -> Result<Vec<VecD<D>>, WallError> {
        let surfaces = self.surfaces::<D>(base_dir)?;
        let (origin, frame) = match &self.shape {
            WallShape::Box { min, .. } => {
                (self.vector::<D>("min", min)?, nalgebra::SMatrix::identity())
            }
            WallShape::Plane { point, normal, .. } => {
                let n = self.unit::<D>("normal", normal)?;
                (self.vector::<D>("point", point)?, frame_with_last_axis(n))
            }
            WallShape::Cylinder {
                centre,
                axis,
                length,
                ..
            } => {
                let a = axis.normalize();
                let base = centre - a * (0.5 * length);
                (same_dim(base), same_dim(frame_with_last_axis(a)))
            }
            WallShape::Mesh { .. } => {
                let lo = surfaces
                    .iter()
                    .map(|s| s.bounds().0)
                    .fold(VecD::<D>::repeat(Real::INFINITY), |a, b| a.inf(&b));
                (lo, nalgebra::SMatrix::identity())
            }
        };
        Ok(sample_behind(&surfaces, origin, &frame, spacing, layers))
    }

    /// Checks that a coordinate list has `D` components.
    fn vector<const D: usize>(&self, key: &'static str, v: &[Real]) -> Result<VecD<D>, WallError> {
        if v.len() != D {
            return Err(WallError::Dimension {
                wall: self.name.clone(),
                key,
                found: v.len(),
                expected: D,
            });
        }
        Ok(VecD::from_column_slice(v))
    }

    /// A `D`-component direction, normalised.
    fn unit<const D: usize>(&self, key: &'static str, v: &[Real]) -> Result<VecD<D>, WallError> {
        self.vector::<D>(key, v)?
            .try_normalize(0.0)
            .filter(|n| n.iter().all(|c| c.is_finite()))
            .ok_or_else(|| self.bad(format!("`{key}` must be a non-zero finite vector")))
    }

    fn bad(&self, reason: String) -> WallError {
        WallError::BadGeometry {
            wall: self.name.clone(),
            reason,
        }
    }

    /// Box corners, checked `min < max` on every axis.
    fn corners<const D: usize>(
        &self,
        min: &[Real],
        max: &[Real],
    ) -> Result<(VecD<D>, VecD<D>), WallError> {
        let (lo, hi) = (self.vector::<D>("min", min)?, self.vector::<D>("max", max)?);
        if (0..D).any(|k| lo[k] >= hi[k] || !lo[k].is_finite() || !hi[k].is_finite()) {
            return Err(self.bad(format!(
                "box needs min < max on every axis, got {min:?} and {max:?}"
            )));
        }
        Ok((lo, hi))
    }

    /// Faces of a `D`-dimensional box that carry a wall.
    fn closed_faces(&self, open: &[BoxFace], dim: usize) -> Result<Vec<BoxFace>, WallError> {
        if let Some(f) = open.iter().find(|f| f.axis >= dim) {
            return Err(WallError::BadFace {
                wall: self.name.clone(),
                face: format!(
                    "{}{}",
                    if f.max_side { '+' } else { '-' },
                    ['x', 'y', 'z'][f.axis]
                ),
                dim,
            });
        }
        Ok((0..dim)
            .flat_map(|axis| [false, true].map(|max_side| BoxFace { axis, max_side }))
            .filter(|f| !open.contains(f))
            .collect())
    }

    fn positive(&self, key: &str, value: Real) -> Result<(), WallError> {
        if value > 0.0 && value.is_finite() {
            Ok(())
        } else {
            Err(self.bad(format!("`{key}` must be positive, got {value}")))
        }
    }

    fn surfaces_2d(&self, velocity: VecD<2>) -> Result<Vec<Box<dyn Surface<2>>>, WallError> {
        let segment = |centre: VecD<2>, normal: VecD<2>, half: Real| {
            // Fluid on the left of a → b: direction (n_y, −n_x).
            let t = VecD::<2>::new(normal.y, -normal.x) * half;
            let ends = vec![centre - t, centre + t];
            let mut s = SegmentSurface::new(ends.clone(), vec![[0, 1]]).map_err(|source| {
                WallError::Surface {
                    wall: self.name.clone(),
                    source,
                }
            })?;
            if velocity != VecD::<2>::zeros() {
                s.update_vertices(&ends, &[velocity; 2]);
            }
            Ok(Box::new(s) as Box<dyn Surface<2>>)
        };
        match &self.shape {
            WallShape::Box {
                min,
                max,
                open_faces,
            } => {
                let (lo, hi) = self.corners::<2>(min, max)?;
                let mid = (lo + hi) * 0.5;
                self.closed_faces(open_faces, 2)?
                    .into_iter()
                    .map(|f| {
                        let mut centre = mid;
                        centre[f.axis] = if f.max_side { hi[f.axis] } else { lo[f.axis] };
                        let mut normal = VecD::<2>::zeros();
                        normal[f.axis] = if f.max_side { -1.0 } else { 1.0 };
                        let other = 1 - f.axis;
                        segment(centre, normal, 0.5 * (hi[other] - lo[other]))
                    })
                    .collect()
            }
            WallShape::Plane {
                point,
                normal,
                half_size,
            } => {
                self.positive("half_size", *half_size)?;
                Ok(vec![segment(
                    self.vector::<2>("point", point)?,
                    self.unit::<2>("normal", normal)?,
                    *half_size,
                )?])
            }
            WallShape::Cylinder { .. } => Err(WallError::Only3d {
                wall: self.name.clone(),
                kind: "cylinder",
            }),
            WallShape::Mesh { .. } => Err(WallError::Only3d {
                wall: self.name.clone(),
                kind: "mesh",
            }),
        }
    }

    fn surfaces_3d(
        &self,
        base_dir: &Path,
        velocity: Vec3,
    ) -> Result<Vec<Box<dyn Surface<3>>>, WallError> {
        let surface = |(positions, triangles): (Vec<Vec3>, Vec<[u32; 3]>)| {
            let vertices = positions.clone();
            let mut s =
                TriSurface::new(positions, triangles).map_err(|source| WallError::Surface {
                    wall: self.name.clone(),
                    source,
                })?;
            if velocity != Vec3::zeros() {
                s.update_vertices(&vertices, &vec![velocity; vertices.len()]);
            }
            Ok(Box::new(s) as Box<dyn Surface<3>>)
        };
        match &self.shape {
            WallShape::Box {
                min,
                max,
                open_faces,
            } => {
                let (lo, hi) = self.corners::<3>(min, max)?;
                let mid = (lo + hi) * 0.5;
                self.closed_faces(open_faces, 3)?
                    .into_iter()
                    .map(|f| {
                        let mut centre = mid;
                        centre[f.axis] = if f.max_side { hi[f.axis] } else { lo[f.axis] };
                        // u × v = +axis; swapped for the inward normal of a max face.
                        let (mut a, mut b) = ((f.axis + 1) % 3, (f.axis + 2) % 3);
                        if f.max_side {
                            std::mem::swap(&mut a, &mut b);
                        }
                        let u = Vec3::ith(a, 0.5 * (hi[a] - lo[a]));
                        let v = Vec3::ith(b, 0.5 * (hi[b] - lo[b]));
                        surface(rectangle(centre, u, v))
                    })
                    .collect()
            }
            WallShape::Plane {
                point,
                normal,
                half_size,
            } => {
                self.positive("half_size", *half_size)?;
                let n = self.unit::<3>("normal", normal)?;
                let frame = frame_with_last_axis(n);
                let u = frame.column(0) * *half_size;
                let v = frame.column(1) * *half_size;
                Ok(vec![surface(rectangle(
                    self.vector::<3>("point", point)?,
                    u,
                    v,
                ))?])
            }
            WallShape::Cylinder {
                centre,
                axis,
                radius,
                length,
                segments,
                capped,
            } => {
                self.positive("radius", *radius)?;
                self.positive("length", *length)?;
                if *segments < 3 {
                    return Err(self.bad(format!("`segments` must be at least 3, got {segments}")));
                }
                let a = axis
                    .try_normalize(0.0)
                    .ok_or_else(|| self.bad("`axis` must be non-zero".into()))?;
                let tube = Tube {
                    centre: *centre,
                    frame: frame_with_last_axis(a),
                    radius: *radius,
                    length: *length,
                    segments: *segments,
                };
                let mut out = vec![surface(tube.side())?];
                if *capped {
                    out.push(surface(tube.cap(false))?);
                    out.push(surface(tube.cap(true))?);
                }
                Ok(out)
            }
            WallShape::Mesh {
                file,
                scale,
                translate,
                flip_normals,
            } => {
                self.positive("scale", *scale)?;
                let mesh = load_mesh(&base_dir.join(file)).map_err(|source| WallError::Mesh {
                    wall: self.name.clone(),
                    source,
                })?;
                let positions = mesh
                    .positions
                    .iter()
                    .map(|&p| Vec3::from(p) * *scale + translate)
                    .collect();
                let triangles = mesh
                    .triangles
                    .iter()
                    .map(|&[a, b, c]| if *flip_normals { [a, c, b] } else { [a, b, c] })
                    .collect();
                Ok(vec![surface((positions, triangles))?])
            }
        }
    }
}

/// An orthonormal, right-handed frame whose last column is `n` (unit).
fn frame_with_last_axis<const D: usize>(n: VecD<D>) -> nalgebra::SMatrix<Real, D, D> {
    let mut frame = nalgebra::SMatrix::<Real, D, D>::identity();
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

/// A polygonal tube: `segments` flat sides around the last frame axis.
struct Tube {
    centre: Vec3,
    frame: nalgebra::Matrix3<Real>,
    radius: Real,
    length: Real,
    segments: u32,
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
    origin: VecD<D>,
    frame: &nalgebra::SMatrix<Real, D, D>,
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

/// Flat `[[walls]]` entry as written; [`WallSpec`]'s `try_from` checks that
/// only keys of the entry's `kind` (and, for compliant walls, material
/// keys) are present.
#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct RawWall {
    name: String,
    kind: ShapeKind,
    #[serde(default)]
    model: WallModel,
    k_s: Option<Real>,
    b_s: Option<Real>,
    mu_k: Option<Real>,
    contact_distance: Option<Real>,
    velocity: Option<Vec<Real>>,
    min: Option<Vec<Real>>,
    max: Option<Vec<Real>>,
    open_faces: Option<Vec<String>>,
    point: Option<Vec<Real>>,
    normal: Option<Vec<Real>>,
    half_size: Option<Real>,
    centre: Option<[Real; 3]>,
    axis: Option<[Real; 3]>,
    radius: Option<Real>,
    length: Option<Real>,
    segments: Option<u32>,
    capped: Option<bool>,
    file: Option<PathBuf>,
    scale: Option<Real>,
    translate: Option<[Real; 3]>,
    flip_normals: Option<bool>,
}

#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
enum ShapeKind {
    Box,
    Plane,
    Cylinder,
    Mesh,
}

impl TryFrom<RawWall> for WallSpec {
    type Error = String;

    fn try_from(raw: RawWall) -> Result<Self, String> {
        let name = raw.name.clone();
        let present = [
            ("min", raw.min.is_some()),
            ("max", raw.max.is_some()),
            ("open_faces", raw.open_faces.is_some()),
            ("point", raw.point.is_some()),
            ("normal", raw.normal.is_some()),
            ("half_size", raw.half_size.is_some()),
            ("velocity", raw.velocity.is_some()),
            ("centre", raw.centre.is_some()),
            ("axis", raw.axis.is_some()),
            ("radius", raw.radius.is_some()),
            ("length", raw.length.is_some()),
            ("segments", raw.segments.is_some()),
            ("capped", raw.capped.is_some()),
            ("file", raw.file.is_some()),
            ("scale", raw.scale.is_some()),
            ("translate", raw.translate.is_some()),
            ("flip_normals", raw.flip_normals.is_some()),
        ];
        let material_given = raw.k_s.is_some()
            || raw.b_s.is_some()
            || raw.mu_k.is_some()
            || raw.contact_distance.is_some();
        let (kind_name, allowed): (&str, &[&str]) = match raw.kind {
            ShapeKind::Box => ("box", &["min", "max", "open_faces"]),
            ShapeKind::Plane => ("plane", &["point", "normal", "half_size", "velocity"]),
            ShapeKind::Cylinder => (
                "cylinder",
                &["centre", "axis", "radius", "length", "segments", "capped"],
            ),
            ShapeKind::Mesh => ("mesh", &["file", "scale", "translate", "flip_normals"]),
        };
        for (key, given) in present {
            if given && !allowed.contains(&key) {
                return Err(format!(
                    "wall `{name}`: key `{key}` does not apply to a {kind_name} wall (its keys: {})",
                    allowed.join(", ")
                ));
            }
        }
        if raw.model == WallModel::Particles && material_given {
            return Err(format!(
                "wall `{name}`: material keys k_s, b_s, mu_k, contact_distance apply only to model = \"compliant\""
            ));
        }
        if raw.model == WallModel::Particles && raw.velocity.is_some() {
            return Err(format!(
                "wall `{name}`: a moving wall (`velocity`) must be model = \"compliant\""
            ));
        }
        let need = |key: &str| format!("wall `{name}`: a {kind_name} wall needs `{key}`");
        let shape = match raw.kind {
            ShapeKind::Box => WallShape::Box {
                min: raw.min.ok_or_else(|| need("min"))?,
                max: raw.max.ok_or_else(|| need("max"))?,
                open_faces: raw
                    .open_faces
                    .unwrap_or_default()
                    .iter()
                    .map(|f| f.parse().map_err(|e| format!("wall `{name}`: {e}")))
                    .collect::<Result<_, _>>()?,
            },
            ShapeKind::Plane => WallShape::Plane {
                point: raw.point.ok_or_else(|| need("point"))?,
                normal: raw.normal.ok_or_else(|| need("normal"))?,
                half_size: raw.half_size.ok_or_else(|| need("half_size"))?,
            },
            ShapeKind::Cylinder => WallShape::Cylinder {
                centre: Vec3::from(raw.centre.ok_or_else(|| need("centre"))?),
                axis: Vec3::from(raw.axis.ok_or_else(|| need("axis"))?),
                radius: raw.radius.ok_or_else(|| need("radius"))?,
                length: raw.length.ok_or_else(|| need("length"))?,
                segments: raw.segments.unwrap_or(32),
                capped: raw.capped.unwrap_or(false),
            },
            ShapeKind::Mesh => WallShape::Mesh {
                file: raw.file.ok_or_else(|| need("file"))?,
                scale: raw.scale.unwrap_or(1.0),
                translate: Vec3::from(raw.translate.unwrap_or_default()),
                flip_normals: raw.flip_normals.unwrap_or(false),
            },
        };
        let defaults = CompliantMaterial::default();
        let material = CompliantMaterial {
            k_s: raw.k_s.unwrap_or(defaults.k_s),
            b_s: raw.b_s.unwrap_or(defaults.b_s),
            mu_k: raw.mu_k.unwrap_or(defaults.mu_k),
            contact_distance: raw.contact_distance.or(defaults.contact_distance),
        };
        material
            .validate()
            .map_err(|e| format!("wall `{name}`: {e}"))?;
        Ok(WallSpec {
            name: raw.name,
            shape,
            model: raw.model,
            material,
            velocity: raw.velocity,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<WallSpec, String> {
        #[derive(serde::Deserialize)]
        struct Scene {
            walls: Vec<WallSpec>,
        }
        toml::from_str::<Scene>(text)
            .map(|s| s.walls.into_iter().next().unwrap())
            .map_err(|e| e.to_string())
    }

    fn spec(shape: WallShape) -> WallSpec {
        WallSpec {
            name: "w".into(),
            shape,
            model: WallModel::Compliant,
            material: CompliantMaterial::default(),
            velocity: None,
        }
    }

    fn unit_box(open: &[&str]) -> WallSpec {
        spec(WallShape::Box {
            min: vec![0.0, 0.0, 0.0],
            max: vec![1.0, 2.0, 3.0],
            open_faces: open.iter().map(|f| f.parse().unwrap()).collect(),
        })
    }

    #[test]
    fn box_faces_point_inside_with_expected_counts_and_area() {
        let centre = Vec3::new(0.5, 1.0, 1.5);
        let surfaces = unit_box(&["+z"]).surfaces::<3>(Path::new(".")).unwrap();
        assert_eq!(surfaces.len(), 5);
        let mut area = 0.0;
        for s in &surfaces {
            assert_eq!(s.element_count(), 2);
            area += s.area();
            // The centre is on the fluid side of every face.
            let hit = s.closest(centre, 10.0).unwrap();
            assert!(hit.distance > 0.0);
            assert!((hit.normal.dot(&(centre - hit.point)) - hit.distance).abs() < 1e-5);
        }
        // 2·(1·2 + 1·3 + 2·3) minus the open 1·2 top.
        assert!((area - (22.0 - 2.0)).abs() < 1e-5);
        let flat = unit_box(&[]);
        let WallShape::Box { min, max, .. } = &flat.shape else {
            unreachable!()
        };
        let flat2 = spec(WallShape::Box {
            min: min[..2].to_vec(),
            max: max[..2].to_vec(),
            open_faces: vec!["+y".parse().unwrap()],
        });
        let segs = flat2.surfaces::<2>(Path::new(".")).unwrap();
        assert_eq!(segs.len(), 3);
        let c2 = VecD::<2>::new(0.5, 1.0);
        for s in &segs {
            assert!(s.closest(c2, 10.0).unwrap().distance > 0.0);
        }
        assert!((segs.iter().map(|s| s.area()).sum::<Real>() - 5.0).abs() < 1e-5);
        assert!(matches!(
            unit_box(&["+z"]).surfaces::<2>(Path::new(".")),
            Err(WallError::Dimension { .. })
        ));
    }

    #[test]
    fn tube_normals_point_to_axis_and_area_matches_polygonal_2_pi_r_l() {
        let (radius, length, n) = (0.3, 2.0, 48u32);
        let wall = spec(WallShape::Cylinder {
            centre: Vec3::new(1.0, 0.0, 0.0),
            axis: Vec3::new(0.0, 2.0, 0.0),
            radius,
            length,
            segments: n,
            capped: false,
        });
        let surfaces = wall.surfaces::<3>(Path::new(".")).unwrap();
        assert_eq!(surfaces.len(), 1);
        let tube = &surfaces[0];
        assert_eq!(tube.element_count(), 2 * n as usize);
        let polygon = n as Real * 2.0 * radius * (std::f32::consts::PI / n as Real).sin() * length;
        assert!((tube.area() - polygon).abs() < 1e-4 * polygon);
        let exact = std::f32::consts::TAU * radius * length;
        // Inscribed polygon: relative deficit ≈ π²/(6n²).
        let deficit = 1.0 - tube.area() / exact;
        assert!(
            deficit > 0.0 && deficit < 1.1 * std::f32::consts::PI.powi(2) / (6.0 * (n * n) as Real)
        );
        // Points near the wall inside see a normal towards the axis.
        for k in 0..16 {
            let theta = k as Real * 0.39;
            let radial = Vec3::new(theta.cos(), 0.0, theta.sin());
            let r = Vec3::new(1.0, 0.3 * (k as Real - 8.0) / 8.0, 0.0) + radial * 0.28;
            let hit = tube.closest(r, 0.1).unwrap();
            assert!(hit.normal.dot(&radial) < -0.99, "{k}: {:?}", hit.normal);
            assert!(hit.distance > 0.0);
        }
        let capped = spec(WallShape::Cylinder {
            centre: Vec3::zeros(),
            axis: Vec3::z(),
            radius,
            length,
            segments: n,
            capped: true,
        })
        .surfaces::<3>(Path::new("."))
        .unwrap();
        assert_eq!(capped.len(), 3);
        for cap in &capped[1..] {
            assert_eq!(cap.element_count(), n as usize);
            assert!(cap.closest(Vec3::zeros(), 10.0).unwrap().distance > 0.0);
        }
        assert!(matches!(
            wall.surfaces::<2>(Path::new(".")),
            Err(WallError::Only3d { .. })
        ));
    }

    #[test]
    fn mesh_wall_loads_file_scales_and_flips() {
        let dir = std::env::temp_dir().join(format!("sphaptic-walls-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        // Outward unit cube; flipped, the fluid is inside.
        let cube = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nv 0 0 1\nv 1 0 1\nv 0 1 1\nv 1 1 1\n\
            f 1 3 2\nf 2 3 4\nf 5 6 7\nf 6 8 7\nf 1 2 5\nf 2 6 5\nf 3 7 4\nf 4 7 8\nf 1 5 3\nf 3 5 7\nf 2 4 6\nf 4 8 6\n";
        std::fs::write(dir.join("cube.obj"), cube).unwrap();
        let wall = parse(
            "[[walls]]\nname = \"tank\"\nkind = \"mesh\"\nfile = \"cube.obj\"\nscale = 2.0\nflip_normals = true\n",
        )
        .unwrap();
        let surfaces = wall.surfaces::<3>(&dir).unwrap();
        assert_eq!(surfaces[0].element_count(), 12);
        assert!((surfaces[0].area() - 24.0).abs() < 1e-4);
        let hit = surfaces[0].closest(Vec3::new(1.0, 1.0, 0.1), 0.5).unwrap();
        assert!((hit.normal - Vec3::z()).norm() < 1e-5 && (hit.distance - 0.1).abs() < 1e-5);
        let missing =
            parse("[[walls]]\nname = \"m\"\nkind = \"mesh\"\nfile = \"nope.stl\"\n").unwrap();
        assert!(matches!(
            missing.surfaces::<3>(&dir),
            Err(WallError::Mesh { .. })
        ));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn scene_keys_are_checked_per_kind() {
        let ok = parse(
            "[[walls]]\nname = \"tank\"\nkind = \"box\"\nmin = [0, 0]\nmax = [1, 1]\nopen_faces = [\"+y\"]\nk_s = 2e4\n",
        )
        .unwrap();
        assert_eq!(ok.model, WallModel::Compliant);
        assert_eq!(ok.material.k_s, 2e4);
        assert_eq!(ok.material.b_s, CompliantMaterial::default().b_s);
        let wrong_kind = parse(
            "[[walls]]\nname = \"t\"\nkind = \"box\"\nmin = [0, 0]\nmax = [1, 1]\nradius = 1\n",
        )
        .unwrap_err();
        assert!(
            wrong_kind.contains("`radius` does not apply to a box"),
            "{wrong_kind}"
        );
        let unknown = parse("[[walls]]\nname = \"t\"\nkind = \"plane\"\ncolour = 1\n").unwrap_err();
        assert!(unknown.contains("colour"), "{unknown}");
        let missing =
            parse("[[walls]]\nname = \"t\"\nkind = \"plane\"\npoint = [0, 0]\nhalf_size = 1\n")
                .unwrap_err();
        assert!(missing.contains("needs `normal`"), "{missing}");
        let particles = parse(
            "[[walls]]\nname = \"t\"\nkind = \"box\"\nmin = [0, 0]\nmax = [1, 1]\nmodel = \"particles\"\nb_s = 1\n",
        )
        .unwrap_err();
        assert!(particles.contains("only to model"), "{particles}");
        let negative = parse(
            "[[walls]]\nname = \"t\"\nkind = \"box\"\nmin = [0, 0]\nmax = [1, 1]\nk_s = -1\n",
        )
        .unwrap_err();
        assert!(negative.contains("`k_s` must be positive"), "{negative}");
        let face = parse("[[walls]]\nname = \"t\"\nkind = \"box\"\nmin = [0, 0]\nmax = [1, 1]\nopen_faces = [\"up\"]\n")
            .unwrap_err();
        assert!(face.contains("box face `up`"), "{face}");
    }

    #[test]
    fn sampled_particles_fill_layers_behind_the_surfaces_on_the_lattice() {
        let (s, layers) = (0.1, 3);
        let wall = spec(WallShape::Box {
            min: vec![0.0, 0.0],
            max: vec![1.0, 0.5],
            open_faces: vec!["+y".parse().unwrap()],
        });
        let points = wall.sample_points::<2>(Path::new("."), s, layers).unwrap();
        let surfaces = wall.surfaces::<2>(Path::new(".")).unwrap();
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
        let plane = spec(WallShape::Plane {
            point: vec![0.0, 0.0, 0.0],
            normal: vec![0.0, 0.0, 1.0],
            half_size: 0.5,
        });
        let pts = plane.sample_points::<3>(Path::new("."), s, 2).unwrap();
        let under = pts
            .iter()
            .filter(|p| p.x.abs() < 0.5 && p.y.abs() < 0.5)
            .count();
        assert_eq!(under, 200);
        assert!(pts.iter().all(|p| p.z < 0.0 && p.z > -0.2));
    }
}
