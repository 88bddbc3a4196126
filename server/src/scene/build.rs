//! Building a [`World`] from a validated scene: each section's module
//! builds its effect, and only the effects the scene names are created.

use super::bodies::{build_bodies, fluid_contact};
use super::error::{SceneError, invalid};
use super::fluid::build_fluid;
use super::load::LoadedScene;
use super::probe::build_probes;
use super::registry::{check_stability_limits, inert_effects};
use super::walls::{build_wall_surfaces, build_walls, carving_warnings};
use super::{effects, solver};
use crate::sim::VecD;
use crate::sim::body::Dim;
use crate::sim::world::World;

/// A world of either dimension, as a scene file chooses.
pub enum AnyWorld {
    /// A 2D scene.
    Two(World<2>),
    /// A 3D scene.
    Three(World<3>),
}

/// Builds the world the scene describes, in its dimension.
pub fn build(loaded: &LoadedScene) -> Result<AnyWorld, SceneError> {
    match loaded.scene.dimension {
        2 => build_world::<2>(loaded).map(AnyWorld::Two),
        3 => build_world::<3>(loaded).map(AnyWorld::Three),
        d => Err(invalid(
            loaded.text(),
            "dimension",
            format!("must be 2 or 3, got {d}"),
        )),
    }
}

/// Builds the world of a `D`-dimensional scene: solver checks, body
/// accelerations, walls at rest, bodies, the fluid carved against both,
/// the walls' particles and contacts, probes; then the stability rules
/// and the inert-effect warnings (`scene/registry.rs`).
pub fn build_world<const D: usize>(loaded: &LoadedScene) -> Result<World<D>, SceneError>
where
    Dim<D>: super::Dimension<D>,
{
    let (scene, at) = (&loaded.scene, loaded.text());
    if scene.dimension != D {
        return Err(invalid(
            at,
            "dimension",
            format!(
                "this build needs a {D}D scene, the file is {}D",
                scene.dimension
            ),
        ));
    }
    solver::check(at, &scene.solver)?;
    let (gravity, body_acceleration) = effects::accelerations::<D>(at, &scene.effects)?;
    let mut world = World::<D>::new(scene.solver.dt_max);
    world.dt_min = scene.solver.dt_min;
    world.body_acceleration = body_acceleration;
    let base_dir = loaded.base_dir();
    let walls = build_wall_surfaces::<D>(at, &scene.walls, &base_dir)?;
    world.wall_names = scene.walls.iter().map(|w| w.name.clone()).collect();
    world.wall_forces = vec![VecD::<D>::zeros(); scene.walls.len()];
    let spacing = scene.fluid.as_ref().map(|f| f.spacing as crate::sim::Real);
    let bodies = build_bodies::<D>(at, &scene.bodies, &base_dir, spacing)?;
    if let Some(fluid) = &scene.fluid {
        let surfaces: Vec<_> = walls.iter().map(|w| &w.surfaces[..]).collect();
        let (mut sph, carved) = build_fluid(
            at,
            fluid,
            scene.solver,
            scene.domain.as_ref(),
            gravity,
            &surfaces,
            &bodies,
            probe_samples::<D>(scene),
        )?;
        world
            .warnings
            .extend(carving_warnings(loaded, &scene.walls, &carved));
        build_walls(&scene.walls, Some(&mut sph), walls, &mut world);
        fluid_contact(&scene.bodies, &bodies, sph.particles.mass, &mut world);
        world.fluid = Some(sph);
    } else if !bodies.is_empty() {
        build_walls(&scene.walls, None, walls, &mut world);
    }
    world.bodies = bodies;
    if let Some(spec) = &scene.probe {
        build_probes(at, spec, &mut world)?;
    }
    check_stability_limits(loaded, &world)?;
    let inert = inert_effects(loaded, &world);
    world.warnings.extend(inert);
    world.prepare();
    Ok(world)
}

/// Boundary particles the scene's probes add to the fluid (for its memory
/// estimate): a DFSPH pressure solve holds each sphere probe with
/// [`crate::sim::probe::boundary_sample_count`] of them; WCSPH none.
fn probe_samples<const D: usize>(scene: &super::Scene) -> f64 {
    match (&scene.probe, &scene.fluid) {
        (Some(p), Some(f))
            if scene.solver.method == crate::sim::fluid::MethodKind::Dfsph
                && p.shape == crate::sim::probe::ProbeShape::Sphere =>
        {
            p.count as f64 * crate::sim::probe::boundary_sample_count::<D>(p.radius, f.spacing)
        }
        _ => 0.0,
    }
}
