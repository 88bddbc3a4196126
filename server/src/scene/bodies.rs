//! The `[[bodies]]` entries of a scene: deformable simplex-mesh bodies
//! (paper sections 3.1 and 3.3), a sphere or the dual of a mesh file.
//!
//! ```toml
//! [[bodies]]
//! name = "ball"
//! centre = [0.1, 0.1, 0.12]   # every key of SimplexBodyParams
//! radius = 0.04
//! subdivision = 2
//! mass = 0.13
//! k_s = 5.0e3                 # surface material for the fluid (CompliantMaterial)
//! b_s = 0.2
//! hold_until = 0.2           # held in place until t = 0.2 s (inf: always, a force gauge)
//! # mesh = "blob.obj"         # instead of radius/subdivision: the dual of a closed
//! #                           # triangle mesh, relative to the scene file, moved by `centre`
//! ```

use super::error::{SceneError, SceneText, invalid};
use super::rules::{Breach, Inert, Limits, Targets};
use crate::sim::body::{
    DeformableBody, SimplexBody, SimplexBodyParams, SimplexMesh, contact_dt_limit,
};
use crate::sim::boundary::compliant::CompliantMaterial;
use crate::sim::fluid::MethodKind;
use crate::sim::mesh_io::load_mesh;
use crate::sim::world::World;
use crate::sim::{Real, Vec3, VecD};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Keys of a `[[bodies]]` entry that belong to the surface material.
const MATERIAL_KEYS: [&str; 4] = ["k_s", "b_s", "mu_k", "contact_distance"];

/// One `[[bodies]]` entry.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(try_from = "toml::Table")]
pub struct BodySpec {
    /// Mechanics: every key of [`SimplexBodyParams`] (name, centre, radius,
    /// subdivision, mass, springs, gas, sub-steps).
    pub params: SimplexBodyParams,
    /// A closed, outward-oriented triangle mesh file (OBJ or STL), relative to
    /// the scene file's directory, whose dual simplex mesh is the body's rest
    /// shape, translated by `centre`; `radius` and `subdivision` are then
    /// not allowed. Default none: a sphere.
    pub mesh: Option<PathBuf>,
    /// Simulated time (s) until which the body is held in place at rest,
    /// so the fluid settles around it before it moves; `inf` holds it for
    /// good (an obstacle that measures the fluid's force). See
    /// `DeformableBody::hold_until`. Default 0.
    pub hold_until: f64,
    /// Surface material the fluid meets (keys `k_s`, `b_s`, `mu_k`,
    /// `contact_distance`, defaults of [`CompliantMaterial`]).
    pub material: CompliantMaterial,
}

impl TryFrom<toml::Table> for BodySpec {
    type Error = String;

    fn try_from(mut table: toml::Table) -> Result<Self, String> {
        let mut material = toml::Table::new();
        for key in MATERIAL_KEYS {
            if let Some(v) = table.remove(key) {
                material.insert(key.to_owned(), v);
            }
        }
        let mesh = match table.remove("mesh") {
            None => None,
            Some(toml::Value::String(s)) => Some(PathBuf::from(s)),
            Some(other) => return Err(format!("`mesh` must be a file name, got {other}")),
        };
        let hold_until = match table.remove("hold_until") {
            None => 0.0,
            Some(toml::Value::Float(t)) if t >= 0.0 => t,
            Some(toml::Value::Integer(t)) if t >= 0 => t as f64,
            Some(other) => {
                return Err(format!(
                    "`hold_until` must be a time ≥ 0 in seconds (or inf), got {other}"
                ));
            }
        };
        let shape_key = ["radius", "subdivision"]
            .into_iter()
            .find(|k| table.contains_key(*k));
        if let (Some(_), Some(key)) = (&mesh, shape_key) {
            return Err(format!(
                "`{key}` does not apply to a body given by `mesh` (its shape is the mesh's dual)"
            ));
        }
        let params = SimplexBodyParams::deserialize(toml::Value::Table(table))
            .map_err(|e| e.message().trim().to_owned())?;
        let material = CompliantMaterial::deserialize(toml::Value::Table(material))
            .map_err(|e| e.message().trim().to_owned())?;
        material.validate()?;
        Ok(Self {
            params,
            mesh,
            hold_until,
            material,
        })
    }
}

impl BodySpec {
    /// The body's mechanics: the sphere of the parameters, or the dual of
    /// the mesh file (resolved against `base_dir`) moved by `centre`.
    fn simplex_body(&self, base_dir: &Path) -> Result<SimplexBody, String> {
        let Some(file) = &self.mesh else {
            return SimplexBody::new(&self.params).map_err(|e| e.to_string());
        };
        let path = base_dir.join(file);
        let triangles = load_mesh(&path).map_err(|e| e.to_string())?;
        let c = self.params.centre.map(|x| x as f32);
        let positions: Vec<[f32; 3]> = triangles
            .positions
            .iter()
            .map(|p| [p[0] + c[0], p[1] + c[1], p[2] + c[2]])
            .collect();
        let mesh = SimplexMesh::dual_of(&positions, &triangles.triangles)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        SimplexBody::from_mesh(mesh, &self.params).map_err(|e| e.to_string())
    }
}

/// Builds the scene's bodies for a `D`-dimensional world whose fluid has
/// particle spacing `spacing` (m), which sets the default contact distance
/// (without fluid the contact law is unused and the distance is the
/// material's, or 0).
pub(super) fn build_bodies<const D: usize>(
    at: SceneText<'_>,
    specs: &[BodySpec],
    base_dir: &Path,
    spacing: Option<Real>,
) -> Result<Vec<DeformableBody>, SceneError> {
    if D != 3 && !specs.is_empty() {
        return Err(invalid(
            at,
            "bodies",
            "deformable bodies need a 3D scene".into(),
        ));
    }
    for (i, spec) in specs.iter().enumerate() {
        let name = &spec.params.name;
        let valid = !name.is_empty()
            && name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
        if !valid || specs[..i].iter().any(|s| &s.params.name == name) {
            return Err(invalid(
                at,
                &format!("bodies.{i}.name"),
                format!(
                    "`{name}` must be unique and made of ASCII letters, digits, _ and - (it names output files)"
                ),
            ));
        }
    }
    specs
        .iter()
        .enumerate()
        .map(|(i, spec)| {
            let key = format!("bodies.{i}");
            let body = spec
                .simplex_body(base_dir)
                .map_err(|e| invalid(at, &key, format!("body `{}`: {e}", spec.params.name)))?;
            let law = spec.material.law(spacing.unwrap_or(0.0));
            let mut body = DeformableBody::new(body, law)
                .map_err(|e| invalid(at, &key, format!("body `{}`: {e}", spec.params.name)))?;
            body.hold_until = spec.hold_until;
            Ok(body)
        })
        .collect()
}

/// Whether a fluid particle at `x` starts clear of every body (not inside,
/// not within the contact distance), for carving the initial fluid.
pub(super) fn clear_of_bodies<const D: usize>(bodies: &[DeformableBody], x: &VecD<D>) -> bool {
    let r = Vec3::from_fn(|k, _| if k < D { x[k] } else { 0.0 });
    !bodies.iter().any(|b| b.overlaps(r))
}

/// The fluid-body contact of every body with fluid particles of mass
/// `fluid_mass` (kg): its damping warning and its stability limit on the
/// world's step.
pub(super) fn fluid_contact<const D: usize>(
    specs: &[BodySpec],
    bodies: &[DeformableBody],
    fluid_mass: Real,
    world: &mut World<D>,
) {
    for (body, spec) in bodies.iter().zip(specs) {
        let vertex_mass = body.body.lightest_vertex_mass();
        if let Some(w) = spec.material.check_damping(fluid_mass as f64) {
            world
                .warnings
                .push(format!("body `{}`: {w}", spec.params.name));
        }
        world.contact_dt_limit = world.contact_dt_limit.min(contact_dt_limit(
            &spec.material,
            fluid_mass as f64,
            vertex_mass as f64,
        ));
    }
}

/// Body vertices meet a boundary-particle wall with the body's own
/// material: its contact limit on the lightest vertex.
pub(super) fn on_particle_walls(
    specs: &[BodySpec],
    particle_walls: bool,
    l: &Limits,
) -> Option<Breach> {
    let vertex_mass = l.vertex_mass().filter(|_| particle_walls)?;
    specs
        .iter()
        .enumerate()
        .find_map(|(j, body)| l.contact(&format!("bodies.{j}"), &body.material, vertex_mass))
}

/// Deformable bodies need the explicit fluid method: their coupling with the
/// fluid (section 3.3) is a penalty contact stepped with the world, which
/// the implicit method's long step would not resolve.
pub(super) fn need_explicit_fluid(bodies: &[BodySpec], method: MethodKind) -> Option<Breach> {
    (method == MethodKind::Dfsph && !bodies.is_empty()).then(|| Breach {
        key: "solver.method".into(),
        limit: "\"dfsph\" does not couple deformable bodies yet: their fluid contact is \
                explicit, bounded by the penalty stiffness, not by the implicit step"
            .into(),
        holds: Some("use method = \"wcsph\" for scenes with [[bodies]]".into()),
    })
}

/// The fluid-body contact limit: both sides move, so the reduced mass of a
/// fluid particle and the body's lightest vertex.
pub(super) fn on_fluid(specs: &[BodySpec], l: &Limits) -> Option<Breach> {
    let mass = l.fluid_mass?;
    specs
        .iter()
        .zip(&l.body_vertex_masses)
        .enumerate()
        .find_map(|(i, (spec, &vertex_mass))| {
            let reduced = mass * vertex_mass / (mass + vertex_mass);
            l.contact(&format!("bodies.{i}"), &spec.material, reduced)
        })
}

/// Whether some body is released at a finite time (a body force moves it).
pub(super) fn any_movable(specs: &[BodySpec]) -> bool {
    specs.iter().any(|b| b.hold_until.is_finite())
}

/// Friction (`mu_k > 0`) on a body's surface with neither fluid to slide on
/// it nor a boundary-particle wall (which meets bodies with the body's own
/// material; compliant walls use theirs).
pub(super) fn body_friction_without_fluid(specs: &[BodySpec], t: &Targets) -> Vec<Inert> {
    if t.fluid || t.particle_wall_acts {
        return Vec::new();
    }
    specs
        .iter()
        .enumerate()
        .filter(|(_, b)| b.material.mu_k > 0.0)
        .map(|(i, body)| Inert {
            key: format!("bodies.{i}.mu_k"),
            message: format!(
                "friction μ_k = {} of body `{}` (eq. 22) acts on fluid sliding along its \
                 surface and on boundary-particle walls, and the scene has neither; add a \
                 `[fluid]`",
                body.material.mu_k, body.params.name
            ),
        })
        .collect()
}

/// A body held past `end_time` (`output.end_time`): `simulate` ends before
/// it moves. `hold_until = inf` (a force gauge held for good) is deliberate
/// and not reported.
pub(super) fn body_released_after_end_time(specs: &[BodySpec], end: f64) -> Vec<Inert> {
    specs
        .iter()
        .enumerate()
        .filter(|(_, b)| b.hold_until.is_finite() && b.hold_until >= end)
        .map(|(i, body)| Inert {
            key: format!("bodies.{i}.hold_until"),
            message: format!(
                "body `{}` is held until {} s, not before output.end_time = {end} s, so \
                 `simulate` ends before it moves; lower `hold_until` below {end} s or raise \
                 output.end_time (`hold_until = inf` holds it for good as a force gauge)",
                body.params.name, body.hold_until
            ),
        })
        .collect()
}
