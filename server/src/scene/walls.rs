//! The `[[walls]]` entries of a scene: the spec as written, its key-by-kind
//! checks, its typed geometry (`sim::boundary::walls`), the walls' surfaces,
//! boundary particles and moving walls in the world, their contact
//! stability limits and their inert-effect rules.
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
//! One surface per box face, per plane, per tube (plus one per cap), per
//! mesh file (see `sim::boundary::walls`).

use super::error::{SceneError, SceneText, invalid};
use super::fluid::{Carved, FAR_SPACINGS};
use super::rules::{Breach, Inert, Limits, Targets};
use crate::sim::body::Dim;
use crate::sim::boundary::compliant::{CompliantMaterial, ContactLaw};
use crate::sim::boundary::geometry::{Surface, SurfaceError};
use crate::sim::boundary::particles::{BoundaryParticles, Repulsion};
pub use crate::sim::boundary::walls::BoxFace;
use crate::sim::boundary::walls::{
    FlatShape, LatticeFrame, MovingWall, Shape3, Tube, frame_with_last_axis, sample_behind,
};
use crate::sim::dfsph::{BOUNDARY_GAP, BOUNDARY_LAYERS};
use crate::sim::fluid::{Fluid, Method};
use crate::sim::mesh_io::{MeshError, load_mesh};
use crate::sim::world::{CompliantWalls, World};
use crate::sim::{Real, Vec3, VecD};
use std::path::{Path, PathBuf};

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

/// A box face as written: `"-x"`, `"+x"`, `"-y"`, `"+y"`, `"-z"`, `"+z"`,
/// the face at the box's minimum or maximum along that axis.
fn parse_face(s: &str) -> Result<BoxFace, String> {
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
    Ok(BoxFace { axis, max_side })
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
}

/// The wall geometry of a dimension: flat shapes (segments) in 2D, solids
/// (triangle meshes) in 3D. The world's dimension picks it at compile time
/// ([`super::Dimension`]).
pub trait WallGeometry<const D: usize> {
    /// The surfaces of `spec` at rest and the lattice its boundary particles
    /// sit on; mesh files are resolved against `base_dir`.
    fn surfaces(
        spec: &WallSpec,
        base_dir: &Path,
    ) -> Result<(Vec<Box<dyn Surface<D>>>, LatticeFrame<D>), WallError>;
}

impl WallGeometry<2> for Dim<2> {
    fn surfaces(
        spec: &WallSpec,
        _: &Path,
    ) -> Result<(Vec<Box<dyn Surface<2>>>, LatticeFrame<2>), WallError> {
        let flat = spec.flat::<2>()?;
        let surfaces = flat.surfaces().map_err(|e| spec.surface_error(e))?;
        Ok((surfaces, flat.lattice()))
    }
}

impl WallGeometry<3> for Dim<3> {
    fn surfaces(
        spec: &WallSpec,
        base_dir: &Path,
    ) -> Result<(Vec<Box<dyn Surface<3>>>, LatticeFrame<3>), WallError> {
        let shape = spec.shape3(base_dir)?;
        let surfaces = shape.surfaces().map_err(|e| spec.surface_error(e))?;
        let lattice = shape.lattice(&surfaces);
        Ok((surfaces, lattice))
    }
}

/// A wall's surfaces at rest in a `D`-dimensional world, with the lattice
/// its boundary particles sit on and its velocity if it moves.
pub struct BuiltWall<const D: usize> {
    /// The surfaces (one per box face, plane, tube side or cap, mesh).
    pub surfaces: Vec<Box<dyn Surface<D>>>,
    /// The boundary-particle lattice.
    pub lattice: LatticeFrame<D>,
    /// Constant velocity of a moving wall (m/s).
    pub velocity: Option<VecD<D>>,
}

impl WallSpec {
    /// The wall in a `D`-dimensional scene (D = 2 or 3), checked and at
    /// rest. Mesh files are resolved against `base_dir`.
    pub fn build<const D: usize>(&self, base_dir: &Path) -> Result<BuiltWall<D>, WallError>
    where
        Dim<D>: WallGeometry<D>,
    {
        let velocity = match &self.velocity {
            Some(v) => Some(self.vector::<D>("velocity", v)?),
            None => None,
        };
        let (surfaces, lattice) = Dim::<D>::surfaces(self, base_dir)?;
        Ok(BuiltWall {
            surfaces,
            lattice,
            velocity,
        })
    }

    /// The box or plane of this wall in `D` dimensions; a tube or a mesh
    /// exists only in 3D.
    fn flat<const D: usize>(&self) -> Result<FlatShape<D>, WallError> {
        match &self.shape {
            WallShape::Box {
                min,
                max,
                open_faces,
            } => {
                let (min, max) = self.corners::<D>(min, max)?;
                Ok(FlatShape::Box {
                    min,
                    max,
                    closed_faces: self.closed_faces(open_faces, D)?,
                })
            }
            WallShape::Plane {
                point,
                normal,
                half_size,
            } => {
                self.positive("half_size", *half_size)?;
                Ok(FlatShape::Plane {
                    point: self.vector::<D>("point", point)?,
                    normal: self.unit::<D>("normal", normal)?,
                    half_size: *half_size,
                })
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

    /// The shape of this wall in a 3D scene, mesh files loaded from
    /// `base_dir`.
    fn shape3(&self, base_dir: &Path) -> Result<Shape3, WallError> {
        match &self.shape {
            WallShape::Box { .. } | WallShape::Plane { .. } => Ok(Shape3::Flat(self.flat::<3>()?)),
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
                Ok(Shape3::Tube(Tube {
                    centre: *centre,
                    frame: frame_with_last_axis(a),
                    radius: *radius,
                    length: *length,
                    segments: *segments,
                    capped: *capped,
                }))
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
                Ok(Shape3::Mesh {
                    positions: mesh
                        .positions
                        .iter()
                        .map(|&p| Vec3::from(p) * *scale + translate)
                        .collect(),
                    triangles: mesh
                        .triangles
                        .iter()
                        .map(|&[a, b, c]| if *flip_normals { [a, c, b] } else { [a, b, c] })
                        .collect(),
                })
            }
        }
    }

    /// Checks that a coordinate list has `D` components.
    /// A surface builder's error, naming this wall.
    fn surface_error(&self, source: SurfaceError) -> WallError {
        WallError::Surface {
            wall: self.name.clone(),
            source,
        }
    }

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
                    .map(|f| parse_face(f).map_err(|e| format!("wall `{name}`: {e}")))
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

/// Wall names name the wall in errors, warnings, `summary.json` and the
/// recordings' part files (`wall_<name>.vtp`), so each must be non-empty,
/// made of ASCII letters, digits, `-` and `_` only (a file name on every
/// system, unchanged by the recording), and different from every other
/// wall's; the error names `walls.N.name`.
fn check_names(at: SceneText<'_>, walls: &[WallSpec]) -> Result<(), SceneError> {
    for (i, wall) in walls.iter().enumerate() {
        let key = format!("walls.{i}.name");
        let name = &wall.name;
        if name.is_empty() {
            return Err(invalid(at, &key, "a wall needs a non-empty name".into()));
        }
        if let Some(c) = name
            .chars()
            .find(|c| !(c.is_ascii_alphanumeric() || *c == '-' || *c == '_'))
        {
            return Err(invalid(
                at,
                &key,
                format!(
                    "wall name `{name}` has {c:?}; use ASCII letters, digits, `-` and `_` \
                     (the name is a file name in recordings)"
                ),
            ));
        }
        if let Some(first) = walls[..i].iter().position(|w| w.name == *name) {
            return Err(invalid(
                at,
                &key,
                format!("wall name `{name}` is already the name of walls.{first}"),
            ));
        }
    }
    Ok(())
}

/// Every wall of the scene in a `D`-dimensional world, at rest; an error
/// names the wall's key (`walls.N`).
pub(super) fn build_wall_surfaces<const D: usize>(
    at: SceneText<'_>,
    walls: &[WallSpec],
    base_dir: &Path,
) -> Result<Vec<BuiltWall<D>>, SceneError>
where
    Dim<D>: WallGeometry<D>,
{
    check_names(at, walls)?;
    walls
        .iter()
        .enumerate()
        .map(|(i, wall)| {
            wall.build::<D>(base_dir)
                .map_err(|e| invalid(at, &format!("walls.{i}"), e.to_string()))
        })
        .collect()
}

/// Puts the walls in `world`: boundary particles (with the fluid `sph`)
/// and surfaces for `model = "particles"` walls, compliant surfaces for the
/// others (without fluid they act on the bodies alone), moving walls placed
/// at t = 0.
pub(super) fn build_walls<const D: usize>(
    walls: &[WallSpec],
    sph: Option<&mut Fluid<D>>,
    built: Vec<BuiltWall<D>>,
    world: &mut World<D>,
) {
    let dx = sph.as_ref().map_or(0.0, |f| f.spacing);
    let mass = sph.as_ref().map(|f| f.particles.mass);
    // An implicit method's step is bounded by the flow, not by the penalty
    // stiffness: its contacts are integrated by backward Euler.
    let implicit = sph.as_ref().is_some_and(|f| f.eos().is_none());
    let mut points = Vec::new();
    let mut point_wall = Vec::new();
    let (mut comp_surfaces, mut laws, mut wall_of) = (Vec::new(), Vec::new(), Vec::new());
    let mut motions = Vec::new();
    for (i, (wall, built)) in walls.iter().zip(built).enumerate() {
        match wall.model {
            WallModel::Particles => {
                // One layer at half the fluid spacing (Monaghan 1994), so no
                // fluid particle nests between wall particles; it lies a
                // quarter spacing behind the surface, and fluid at rest half
                // a spacing in front sits at the zero-force distance r0.
                if sph.is_some() {
                    let p = if implicit {
                        akinci_layers(&built, dx)
                    } else {
                        sample_behind(&built.surfaces, &built.lattice, 0.5 * dx, 1)
                    };
                    point_wall.extend(std::iter::repeat_n(i as u16, p.len()));
                    points.extend(p);
                }
                world
                    .particle_walls
                    .extend(built.surfaces.into_iter().map(|s| (i, s)));
            }
            WallModel::Compliant => {
                if let Some(mass) = mass {
                    if let Some(w) = wall.material.check_damping(mass as f64) {
                        world.warnings.push(format!("wall `{}`: {w}", wall.name));
                    }
                    if !implicit {
                        world.contact_dt_limit = world
                            .contact_dt_limit
                            .min(wall.material.max_stable_dt(mass as f64));
                    }
                }
                let first = comp_surfaces.len();
                let count = built.surfaces.len();
                comp_surfaces.extend(built.surfaces);
                let law = ContactLaw {
                    implicit,
                    ..wall.material.law(dx)
                };
                laws.extend(std::iter::repeat_n(law, count));
                wall_of.extend(std::iter::repeat_n(i, count));
                if let Some(velocity) = built.velocity {
                    let motion = MovingWall::new(&comp_surfaces, first, velocity);
                    motion.place(&mut comp_surfaces, 0.0);
                    motions.push(motion);
                }
            }
        }
    }
    match sph.map(|f| (f.eos().copied(), *f.grid_spec(), &mut f.method)) {
        Some((_, _, Method::Dfsph(dfsph))) => dfsph.set_boundary(points, point_wall, walls.len()),
        Some((Some(eos), spec, _)) if !points.is_empty() => {
            let v_max = eos.sound_speed_at_rest() / 10.0;
            let repulsion = Repulsion {
                r0: 0.75 * dx,
                strength: 2.5 * v_max * v_max,
            };
            world.boundary = Some(BoundaryParticles::new(points, point_wall, spec, repulsion));
        }
        _ => {}
    }
    if !comp_surfaces.is_empty() {
        let mut walls = CompliantWalls::new(comp_surfaces, laws, wall_of);
        walls.motions = motions;
        world.compliant = Some(walls);
    }
}

/// The boundary particles of a wall for the implicit method's pressure
/// solve (Akinci et al. 2012): [`BOUNDARY_LAYERS`] lattice layers at the
/// fluid spacing `dx` behind the surfaces, moved back along each point's
/// nearest surface normal so that the first layer lies [`BOUNDARY_GAP`]
/// spacings from the fluid's first layer (half a spacing in front of the
/// surface), where a fluid at rest sums to `ρ0` (`sim/dfsph/method.rs`).
fn akinci_layers<const D: usize>(built: &BuiltWall<D>, dx: Real) -> Vec<VecD<D>> {
    let shift = (BOUNDARY_GAP - 1.0) * dx;
    let depth = (BOUNDARY_LAYERS as Real + 1.0) * dx;
    sample_behind(&built.surfaces, &built.lattice, dx, BOUNDARY_LAYERS)
        .into_iter()
        .map(|p| {
            let normal = built
                .surfaces
                .iter()
                .filter_map(|s| s.closest(p, depth))
                .min_by(|a, b| {
                    (p - a.point)
                        .norm_squared()
                        .total_cmp(&(p - b.point).norm_squared())
                })
                .map_or(VecD::<D>::zeros(), |hit| hit.normal);
            p - normal * shift
        })
        .collect()
}

/// The compliant walls' contact limit on the bodies' lightest vertex.
pub(super) fn compliant_on_bodies(walls: &[WallSpec], l: &Limits) -> Option<Breach> {
    compliant_on(walls, l, l.vertex_mass()?)
}

/// The compliant walls' contact limit on a fluid particle.
pub(super) fn compliant_on_fluid(walls: &[WallSpec], l: &Limits) -> Option<Breach> {
    compliant_on(walls, l, l.explicit_contact_mass?)
}

/// The first compliant wall whose material breaks the contact limit on
/// `mass` (kg).
fn compliant_on(walls: &[WallSpec], l: &Limits, mass: f64) -> Option<Breach> {
    walls
        .iter()
        .enumerate()
        .filter(|(_, w)| w.model == WallModel::Compliant)
        .find_map(|(i, w)| l.contact(&format!("walls.{i}"), &w.material, mass))
}

/// Whether some wall is made of boundary particles.
pub(super) fn any_particle_wall(walls: &[WallSpec]) -> bool {
    walls.iter().any(|w| w.model == WallModel::Particles)
}

/// Per wall: whether it is in `world` (compliant surfaces, boundary
/// particles or, for bodies, particle-wall surfaces) and the world has
/// fluid or bodies to meet it.
pub(super) fn wall_acts<const D: usize>(count: usize, world: &World<D>) -> Vec<bool> {
    let something = world.fluid.is_some() || !world.bodies.is_empty();
    (0..count)
        .map(|i| {
            let compliant = world
                .compliant
                .as_ref()
                .is_some_and(|c| c.wall_of.contains(&i));
            let particles = world
                .boundary
                .as_ref()
                .is_some_and(|b| b.wall.iter().any(|&w| usize::from(w) == i))
                || world.particle_walls.iter().any(|(w, _)| *w == i);
            something && (compliant || particles)
        })
        .collect()
}

/// Whether some boundary-particle wall acts.
pub(super) fn particle_wall_acts(walls: &[WallSpec], acts: &[bool]) -> bool {
    walls
        .iter()
        .zip(acts)
        .any(|(w, &acts)| acts && w.model == WallModel::Particles)
}

/// `[[walls]]` entries with nothing to act on, with their index.
fn idle_walls<'a>(walls: &'a [WallSpec], t: &Targets) -> Vec<(usize, &'a WallSpec)> {
    (0..walls.len())
        .filter(|&i| !t.wall_acts[i])
        .map(|i| (i, &walls[i]))
        .collect()
}

/// What a scene lacks for a wall to act: fluid (and bodies) to contain.
fn wall_remedy(t: &Targets) -> &'static str {
    if !t.fluid && !t.bodies {
        "the scene has no `[fluid]` and no `[[bodies]]` for it to contain; \
         add a `[fluid]` with a block inside the wall"
    } else {
        "it has no surface in the world (a box with every face in `open_faces`?); \
         close a face or remove the wall"
    }
}

/// A warning for every wall that removed lattice points of a block farther
/// than [`FAR_SPACINGS`] spacings from its surface, or, for a plane, more
/// than a tenth of the block's points: a plane carves everything behind its
/// infinite extension, not only behind its square, so planes that make an
/// obstacle empty most of a column far from it. A box, tube or mesh that
/// clips a block near its surface is how a block fills that shape
/// (`tube_sphere` loses 21 % of its box to the tube) and is not reported. Each names the wall, its kind, the
/// counts and why, as `file:line: `walls.N`: …`.
pub(super) fn carving_warnings(
    loaded: &super::load::LoadedScene,
    walls: &[WallSpec],
    carved: &[Carved],
) -> Vec<String> {
    carved
        .iter()
        .filter(|c| {
            let plane = matches!(walls[c.wall].shape, WallShape::Plane { .. });
            c.far > 0 || (plane && 10 * c.removed > c.lattice)
        })
        .map(|c| {
            let wall = &walls[c.wall];
            let (kind, why) = match wall.shape {
                WallShape::Plane { .. } => (
                    "plane",
                    "a plane carves everything behind its infinite extension, not only behind \
                     its square; use a box or a mesh for an obstacle",
                ),
                WallShape::Box { .. } => ("box", "the block reaches behind the box's faces"),
                WallShape::Cylinder { .. } => ("cylinder", "the block reaches outside the tube"),
                WallShape::Mesh { .. } => ("mesh", "the block reaches behind the mesh"),
            };
            let key = format!("walls.{}", c.wall);
            let message = format!(
                "wall `{}` ({kind}) removed {} of block {}'s {} lattice points, {} of them more \
                 than {FAR_SPACINGS} spacings from its surface: {why}",
                wall.name, c.removed, c.block, c.lattice, c.far
            );
            super::error::located(&loaded.origin, &loaded.places.place(&key), &key, &message)
        })
        .collect()
}

/// A wall (either model) that is not in the world or has no fluid or body
/// to meet.
pub(super) fn walls_with_nothing_to_contain(walls: &[WallSpec], t: &Targets) -> Vec<Inert> {
    idle_walls(walls, t)
        .into_iter()
        .map(|(i, wall)| Inert {
            key: format!("walls.{i}"),
            message: format!(
                "wall `{}` has nothing to act on: {}",
                wall.name,
                wall_remedy(t)
            ),
        })
        .collect()
}

/// Coulomb friction (eq. 22, `mu_k > 0`) on a compliant wall with nothing
/// to act on.
pub(super) fn wall_friction_with_nothing_to_rub(walls: &[WallSpec], t: &Targets) -> Vec<Inert> {
    idle_walls(walls, t)
        .into_iter()
        .filter(|(_, w)| w.model == WallModel::Compliant && w.material.mu_k > 0.0)
        .map(|(i, wall)| Inert {
            key: format!("walls.{i}.mu_k"),
            message: format!(
                "friction μ_k = {} of wall `{}` (eq. 22, on fluid sliding along the wall) \
                 has nothing to rub: {}",
                wall.material.mu_k,
                wall.name,
                wall_remedy(t)
            ),
        })
        .collect()
}

/// A moving compliant wall (`velocity`) with nothing to act on.
pub(super) fn wall_motion_with_nothing_to_move(walls: &[WallSpec], t: &Targets) -> Vec<Inert> {
    idle_walls(walls, t)
        .into_iter()
        .filter(|(_, w)| {
            w.velocity
                .as_ref()
                .is_some_and(|v| v.iter().any(|&x| x != 0.0))
        })
        .map(|(i, wall)| Inert {
            key: format!("walls.{i}.velocity"),
            message: format!(
                "wall `{}` moves but pushes nothing: {}",
                wall.name,
                wall_remedy(t)
            ),
        })
        .collect()
}
#[cfg(test)]
mod tests {
    use super::*;

    /// The wall's surfaces at rest in `D` dimensions.
    fn surfaces_of<const D: usize>(
        wall: &WallSpec,
        dir: &Path,
    ) -> Result<Vec<Box<dyn Surface<D>>>, WallError>
    where
        Dim<D>: WallGeometry<D>,
    {
        wall.build::<D>(dir).map(|b| b.surfaces)
    }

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
            open_faces: open.iter().map(|f| parse_face(f).unwrap()).collect(),
        })
    }

    #[test]
    fn box_faces_point_inside_with_expected_counts_and_area() {
        let centre = Vec3::new(0.5, 1.0, 1.5);
        let surfaces = surfaces_of::<3>(&unit_box(&["+z"]), Path::new(".")).unwrap();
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
            open_faces: vec![parse_face("+y").unwrap()],
        });
        let segs = surfaces_of::<2>(&flat2, Path::new(".")).unwrap();
        assert_eq!(segs.len(), 3);
        let c2 = VecD::<2>::new(0.5, 1.0);
        for s in &segs {
            assert!(s.closest(c2, 10.0).unwrap().distance > 0.0);
        }
        assert!((segs.iter().map(|s| s.area()).sum::<Real>() - 5.0).abs() < 1e-5);
        assert!(matches!(
            surfaces_of::<2>(&unit_box(&["+z"]), Path::new(".")),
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
        let surfaces = surfaces_of::<3>(&wall, Path::new(".")).unwrap();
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
        let capped = surfaces_of::<3>(
            &spec(WallShape::Cylinder {
                centre: Vec3::zeros(),
                axis: Vec3::z(),
                radius,
                length,
                segments: n,
                capped: true,
            }),
            Path::new("."),
        )
        .unwrap();
        assert_eq!(capped.len(), 3);
        for cap in &capped[1..] {
            assert_eq!(cap.element_count(), n as usize);
            assert!(cap.closest(Vec3::zeros(), 10.0).unwrap().distance > 0.0);
        }
        assert!(matches!(
            surfaces_of::<2>(&wall, Path::new(".")),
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
        let surfaces = surfaces_of::<3>(&wall, &dir).unwrap();
        assert_eq!(surfaces[0].element_count(), 12);
        assert!((surfaces[0].area() - 24.0).abs() < 1e-4);
        let hit = surfaces[0].closest(Vec3::new(1.0, 1.0, 0.1), 0.5).unwrap();
        assert!((hit.normal - Vec3::z()).norm() < 1e-5 && (hit.distance - 0.1).abs() < 1e-5);
        let missing =
            parse("[[walls]]\nname = \"m\"\nkind = \"mesh\"\nfile = \"nope.stl\"\n").unwrap();
        assert!(matches!(
            surfaces_of::<3>(&missing, &dir),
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
    fn moving_plane_is_built_at_rest_carrying_its_velocity() {
        let wall = parse(
            "[[walls]]\nname = \"plate\"\nkind = \"plane\"\npoint = [0.5, 0.0]\nnormal = [-1, 0]\nhalf_size = 1.0\nvelocity = [-2.0, 0.0]\n",
        )
        .unwrap();
        let built = wall.build::<2>(Path::new(".")).unwrap();
        assert_eq!(built.velocity, Some(VecD::<2>::new(-2.0, 0.0)));
        let hit = built.surfaces[0]
            .closest(VecD::<2>::new(-0.5, 0.1), 10.0)
            .unwrap();
        assert!((hit.distance - 1.0).abs() < 1e-5);
        let wrong = parse(
            "[[walls]]\nname = \"p\"\nkind = \"plane\"\npoint = [0, 0]\nnormal = [1, 0]\nhalf_size = 1\nvelocity = [1, 0, 0]\n",
        )
        .unwrap();
        assert!(matches!(
            wrong.build::<2>(Path::new(".")),
            Err(WallError::Dimension {
                key: "velocity",
                found: 3,
                ..
            })
        ));
        let particles = parse(
            "[[walls]]\nname = \"p\"\nkind = \"plane\"\npoint = [0, 0]\nnormal = [1, 0]\nhalf_size = 1\nvelocity = [1, 0]\nmodel = \"particles\"\n",
        )
        .unwrap_err();
        assert!(particles.contains("moving wall"), "{particles}");
    }

    #[test]
    fn stiff_wall_breaks_the_contact_limit_naming_k_s_and_the_stiffness_that_holds() {
        // m_p = 0.1 kg, dt_min = 1 µs: k_s ≤ m_p (2·0.25/dt_min)² = 2.5e10 N/m,
        // b_s ≤ 2·0.25·m_p/dt_min = 5e4 N·s/m.
        let limits = Limits {
            dt_min: 1e-6,
            fluid_mass: Some(0.1),
            explicit_contact_mass: Some(0.1),
            ..Limits::default()
        };
        let breach = |wall: &WallSpec| {
            compliant_on_fluid(std::slice::from_ref(wall), &limits)
                .map(|b| (b.key.clone(), b.message()))
        };
        let mut wall = unit_box(&[]);
        wall.material.k_s = 2.4e10;
        assert_eq!(breach(&wall), None);
        wall.material.k_s = 2.6e10;
        let (key, message) = breach(&wall).unwrap();
        assert_eq!(key, "walls.0.k_s");
        assert!(
            message.contains("k_s ≤ 2.5000e10 N/m would hold"),
            "{message}"
        );
        wall.material.k_s = 1.0e4;
        wall.material.b_s = 6.0e4;
        let (key, message) = breach(&wall).unwrap();
        assert_eq!(key, "walls.0.b_s");
        assert!(message.contains("b_s ≤ 5.0000e4 N·s/m"), "{message}");
        // Boundary-particle walls have no compliant contact; without bodies
        // there is no vertex limit.
        wall.model = WallModel::Particles;
        assert_eq!(breach(&wall), None);
        assert_eq!(
            compliant_on_bodies(std::slice::from_ref(&wall), &limits),
            None
        );
    }
}
