//! Building a [`World`] from a validated scene: only the effects the scene
//! names are created.

use super::bodies::{build_bodies, clear_of_bodies};
use super::effects_check::inert_effects;
use super::load::{LoadedScene, SceneError, line_of_key};
use crate::sim::body::{BodyStages, DeformableBody, Dim, contact_dt_limit};
use crate::sim::boundary::compliant::{CompliantMaterial, STABLE_DT_SAFETY};
use crate::sim::boundary::geometry::Surface;
use crate::sim::boundary::particles::{BoundaryParticles, Repulsion};
use crate::sim::boundary::walls::WallModel;
use crate::sim::eos::Tait;
use crate::sim::fluid::{Fluid, FluidParticles, Method};
use crate::sim::grid::GridSpec;
use crate::sim::kernel::CubicSpline;
use crate::sim::probe::{Probe, ProbeContact, ProbeShape, ProbeSpec};
use crate::sim::world::{CompliantWalls, SurfaceMotion, World};
use crate::sim::{Real, VecD};
use std::path::{Path, PathBuf};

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
            loaded,
            "dimension",
            format!("must be 2 or 3, got {d}"),
        )),
    }
}

/// A [`SceneError::Invalid`] for `key`, located in the scene's source.
pub(super) fn invalid(loaded: &LoadedScene, key: &str, message: String) -> SceneError {
    SceneError::Invalid {
        file: loaded.origin.clone(),
        line: line_of_key(&loaded.source, key),
        key: key.to_string(),
        message,
    }
}

/// A `D`-vector from a scene list, checking its length and finiteness.
pub(super) fn vec_d<const D: usize>(
    loaded: &LoadedScene,
    key: &str,
    v: &[f64],
) -> Result<VecD<D>, SceneError> {
    if v.len() != D {
        return Err(invalid(
            loaded,
            key,
            format!("expected {D} components for a {D}D scene, got {}", v.len()),
        ));
    }
    if v.iter().any(|x| !x.is_finite()) {
        return Err(invalid(loaded, key, "components must be finite".into()));
    }
    Ok(VecD::<D>::from_fn(|k, _| v[k] as Real))
}

fn positive(loaded: &LoadedScene, key: &str, x: f64) -> Result<(), SceneError> {
    if x.is_finite() && x > 0.0 {
        Ok(())
    } else {
        Err(invalid(
            loaded,
            key,
            format!("must be positive and finite, got {x}"),
        ))
    }
}

/// Builds the world of a `D`-dimensional scene.
pub fn build_world<const D: usize>(loaded: &LoadedScene) -> Result<World<D>, SceneError>
where
    Dim<D>: BodyStages<D>,
{
    let scene = &loaded.scene;
    if scene.dimension != D {
        return Err(invalid(
            loaded,
            "dimension",
            format!(
                "this build needs a {D}D scene, the file is {}D",
                scene.dimension
            ),
        ));
    }
    let p = scene.solver;
    positive(loaded, "solver.dt_max", p.dt_max)?;
    positive(loaded, "solver.cfl", p.cfl as f64)?;
    positive(loaded, "solver.h_over_spacing", p.h_over_spacing as f64)?;
    positive(loaded, "solver.gamma", p.gamma as f64)?;
    if p.cfl > 1.0 {
        return Err(invalid(
            loaded,
            "solver.cfl",
            format!(
                "{} exceeds 1; the leapfrog is unstable beyond it, use ≤ 0.4",
                p.cfl
            ),
        ));
    }
    if !(0.0..=10.0).contains(&p.alpha) || !(0.0..=10.0).contains(&p.beta) {
        return Err(invalid(
            loaded,
            "solver.alpha",
            "α and β must lie in [0, 10]".into(),
        ));
    }
    let gravity = match &scene.effects.gravity {
        Some(g) => Some(vec_d::<D>(loaded, "effects.gravity", g)?),
        None => None,
    };
    let body_force = match &scene.effects.body_force {
        Some(b) => Some(vec_d::<D>(loaded, "effects.body_force", b)?),
        None => None,
    };
    let mut world = World::<D>::new(p.dt_max);
    world.body_acceleration = match (gravity, body_force) {
        (None, None) => None,
        (g, b) => Some(g.unwrap_or(VecD::<D>::zeros()) + b.unwrap_or(VecD::<D>::zeros())),
    };
    let base_dir = loaded_dir(loaded);
    let mut surfaces: Vec<Vec<Box<dyn Surface<D>>>> = Vec::new();
    for (i, wall) in scene.walls.iter().enumerate() {
        let s = wall
            .surfaces_at::<D>(&base_dir, 0.0)
            .map_err(|e| invalid(loaded, &format!("walls.{i}"), e.to_string()))?;
        surfaces.push(s);
    }
    world.wall_names = scene.walls.iter().map(|w| w.name.clone()).collect();
    world.wall_forces = vec![VecD::<D>::zeros(); scene.walls.len()];
    let spacing = scene.fluid.as_ref().map(|f| f.spacing as Real);
    let bodies = build_bodies::<D>(loaded, &base_dir, spacing)?;
    if let Some(fluid) = &scene.fluid {
        let sph = build_fluid(loaded, fluid, gravity, &surfaces, &bodies)?;
        build_walls(loaded, Some(&sph), surfaces, &mut world)?;
        for (body, spec) in bodies.iter().zip(&scene.bodies) {
            let vertex_mass = body.body.lightest_vertex_mass();
            if let Some(w) = spec.material.check_damping(sph.particles.mass as f64) {
                world
                    .warnings
                    .push(format!("body `{}`: {w}", spec.params.name));
            }
            world.contact_dt_limit = world.contact_dt_limit.min(contact_dt_limit(
                &spec.material,
                sph.particles.mass as f64,
                vertex_mass as f64,
            ));
        }
        world.fluid = Some(sph);
    } else if !bodies.is_empty() {
        build_walls(loaded, None, surfaces, &mut world)?;
    }
    world.bodies = bodies;
    if let Some(spec) = &scene.probe {
        build_probes(loaded, spec, &mut world)?;
    }
    check_stability_limits(loaded, &world)?;
    let inert = inert_effects(loaded, &world);
    world.warnings.extend(inert);
    world.prepare();
    Ok(world)
}

/// Rejects, before anything runs, a scene whose explicit integration
/// would need a step below `solver.dt_min` or could not be stable at any
/// step; each error names the key, the limit it breaks and the value that
/// would hold:
///
/// * a compliant wall's, the probe's or a body surface's `k_s` and `b_s`
///   against the contact limit `dt < 0.25·2·sqrt(m_p/k_s)` and
///   `dt < 0.25·2·m_p/b_s` ([`STABLE_DT_SAFETY`]), so
///   `k_s ≤ m_p (0.5/dt_min)²`, `b_s ≤ 0.5 m_p/dt_min`, with `m_p` the
///   fluid particle mass, the lightest body vertex (probe on a body) or
///   their reduced mass (fluid on a body);
/// * the body acceleration `|g|` against the force criterion
///   `dt = cfl·sqrt(h/|g|)`, so `|g| ≤ h (cfl/dt_min)²`;
/// * the sound speed against the signal criterion `dt = cfl·h/c_s`, so
///   `c_s ≤ cfl·h/dt_min`, and from below against the free-fall speed of
///   the fluid column, `c_s > sqrt(2 g H)` (the flow must stay subsonic for
///   the weakly compressible model of eq. 9);
/// * the haptic timing `stale_after ≥ 0`, `relax_time ≥ 0` (a negative
///   time constant makes the proxy's fade weight diverge).
fn check_stability_limits<const D: usize>(
    loaded: &LoadedScene,
    world: &World<D>,
) -> Result<(), SceneError> {
    let scene = &loaded.scene;
    let p = scene.solver;
    positive(loaded, "solver.dt_min", p.dt_min)?;
    if p.dt_min > p.dt_max {
        return Err(invalid(
            loaded,
            "solver.dt_min",
            format!(
                "{} s exceeds solver.dt_max = {} s; use at most dt_max",
                p.dt_min, p.dt_max
            ),
        ));
    }
    for (key, value) in [
        ("haptics.stale_after", scene.haptics.stale_after),
        ("haptics.relax_time", scene.haptics.relax_time),
    ] {
        if !(value.is_finite() && value >= 0.0) {
            return Err(invalid(
                loaded,
                key,
                format!("must be finite and not negative, got {value} s"),
            ));
        }
    }
    let dt_min = p.dt_min;
    let contact = |key: &str, material: &CompliantMaterial, mass: f64| -> Result<(), SceneError> {
        let k_max = mass * (2.0 * STABLE_DT_SAFETY / dt_min).powi(2);
        if f64::from(material.k_s) > k_max {
            return Err(invalid(
                loaded,
                &format!("{key}.k_s"),
                format!(
                    "k_s = {} N/m needs a step below solver.dt_min = {dt_min:e} s: the contact limit \
                     dt < {STABLE_DT_SAFETY}·2·sqrt(m_p/k_s) = {:.3e} s for m_p = {mass:.3e} kg; \
                     k_s ≤ {k_max:.4e} N/m would hold (or lower solver.dt_min)",
                    material.k_s,
                    2.0 * STABLE_DT_SAFETY * (mass / f64::from(material.k_s)).sqrt()
                ),
            ));
        }
        let b_max = 2.0 * STABLE_DT_SAFETY * mass / dt_min;
        if f64::from(material.b_s) > b_max {
            return Err(invalid(
                loaded,
                &format!("{key}.b_s"),
                format!(
                    "b_s = {} N·s/m needs a step below solver.dt_min = {dt_min:e} s: the damping limit \
                     dt < {STABLE_DT_SAFETY}·2·m_p/b_s = {:.3e} s for m_p = {mass:.3e} kg; \
                     b_s ≤ {b_max:.4e} N·s/m would hold (or lower solver.dt_min)",
                    material.b_s,
                    2.0 * STABLE_DT_SAFETY * mass / f64::from(material.b_s)
                ),
            ));
        }
        Ok(())
    };
    if let Some(vertex_mass) = lightest_vertex(world) {
        if let Some(probe) = &scene.probe {
            contact("probe.material", &probe.material, vertex_mass)?;
        }
        // Body vertices meet every wall: a compliant one with its material,
        // a boundary-particle one with the body's own.
        for (i, wall) in scene.walls.iter().enumerate() {
            if wall.model == WallModel::Compliant {
                contact(&format!("walls.{i}"), &wall.material, vertex_mass)?;
            }
        }
        if scene.walls.iter().any(|w| w.model == WallModel::Particles) {
            for (j, body) in scene.bodies.iter().enumerate() {
                contact(&format!("bodies.{j}"), &body.material, vertex_mass)?;
            }
        }
    }
    let Some(sph) = &world.fluid else {
        return Ok(());
    };
    let mass = f64::from(sph.particles.mass);
    for (i, wall) in scene.walls.iter().enumerate() {
        if wall.model == WallModel::Compliant {
            contact(&format!("walls.{i}"), &wall.material, mass)?;
        }
    }
    if let Some(probe) = &scene.probe {
        contact("probe.material", &probe.material, mass)?;
    }
    for (i, (spec, body)) in scene.bodies.iter().zip(&world.bodies).enumerate() {
        let vertex_mass = f64::from(body.body.lightest_vertex_mass());
        // Both sides of a fluid-body contact move: the reduced mass.
        let reduced = mass * vertex_mass / (mass + vertex_mass);
        contact(&format!("bodies.{i}"), &spec.material, reduced)?;
    }
    let h = f64::from(sph.kernel().h());
    let cfl = f64::from(p.cfl);
    if let Some(g) = world.body_acceleration {
        let g = f64::from(g.norm());
        let g_max = h * (cfl / dt_min).powi(2);
        if g > g_max {
            let key = if scene.effects.body_force.is_some() {
                "effects.body_force"
            } else {
                "effects.gravity"
            };
            return Err(invalid(
                loaded,
                key,
                format!(
                    "a body acceleration of {g:.4e} m/s² needs a step below solver.dt_min = {dt_min:e} s: \
                     the force criterion dt = cfl·sqrt(h/|g|) = {:.3e} s; |g| ≤ {g_max:.4e} m/s² would hold",
                    cfl * (h / g).sqrt()
                ),
            ));
        }
    }
    let Method::Wcsph(wcsph) = &sph.method;
    let c = f64::from(wcsph.eos.sound_speed_at_rest());
    let c_max = cfl * h / dt_min;
    if c > c_max {
        return Err(invalid(
            loaded,
            "solver.sound_speed",
            format!(
                "c_s = {c:.4e} m/s needs a step below solver.dt_min = {dt_min:e} s: the signal criterion \
                 dt = cfl·h/c_s = {:.3e} s; c_s ≤ {c_max:.4e} m/s would hold",
                cfl * h / c
            ),
        ));
    }
    if let (Some(g), Some(fluid)) = (&scene.effects.gravity, &scene.fluid) {
        let g_norm = g.iter().map(|x| x * x).sum::<f64>().sqrt();
        if g_norm > 0.0 {
            let height = fluid
                .blocks
                .iter()
                .map(|b| {
                    (0..D)
                        .map(|k| ((b.max[k] - b.min[k]) * g[k] / g_norm).abs())
                        .sum::<f64>()
                })
                .fold(0.0, f64::max);
            let v_fall = (2.0 * g_norm * height).sqrt();
            if c <= v_fall {
                return Err(invalid(
                    loaded,
                    "solver.sound_speed",
                    format!(
                        "c_s = {c:.4} m/s does not exceed the free-fall speed sqrt(2gH) = {v_fall:.4} m/s \
                         of the {height} m fluid column, so the flow would be supersonic for the weakly \
                         compressible model; c_s ≥ {:.4} m/s (10·sqrt(2gH), eq. 9) keeps density \
                         variations near 1 %, anything above {v_fall:.4} m/s at least keeps it subsonic",
                        10.0 * v_fall
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// Mass of the lightest vertex of all the world's bodies (kg), if any.
fn lightest_vertex<const D: usize>(world: &World<D>) -> Option<f64> {
    world
        .bodies
        .iter()
        .map(|b| b.body.lightest_vertex_mass())
        .reduce(Real::min)
        .map(f64::from)
}

/// Directory that relative paths in the scene (mesh files) resolve against.
fn loaded_dir(loaded: &LoadedScene) -> PathBuf {
    Path::new(&loaded.origin)
        .parent()
        .filter(|_| !loaded.origin.starts_with("builtin:"))
        .map_or_else(|| PathBuf::from("."), Path::to_path_buf)
}

/// Boundary particles (with the fluid `sph`) and surfaces for
/// `model = "particles"` walls, compliant surfaces for the others (without
/// fluid they act on the bodies alone).
fn build_walls<const D: usize>(
    loaded: &LoadedScene,
    sph: Option<&Fluid<D>>,
    surfaces: Vec<Vec<Box<dyn Surface<D>>>>,
    world: &mut World<D>,
) -> Result<(), SceneError> {
    let scene = &loaded.scene;
    let dx = sph.map_or(0.0, |f| f.spacing);
    let mass = sph.map(|f| f.particles.mass);
    let mut points = Vec::new();
    let mut point_wall = Vec::new();
    let (mut comp_surfaces, mut laws, mut wall_of) = (Vec::new(), Vec::new(), Vec::new());
    let mut motions = Vec::new();
    for (i, (wall, surfs)) in scene.walls.iter().zip(surfaces).enumerate() {
        match wall.model {
            WallModel::Particles => {
                // One layer at half the fluid spacing (Monaghan 1994), so no
                // fluid particle nests between wall particles; it lies a
                // quarter spacing behind the surface, and fluid at rest half
                // a spacing in front sits at the zero-force distance r0.
                if sph.is_some() {
                    let p = wall
                        .sample_points::<D>(&loaded_dir(loaded), 0.5 * dx, 1)
                        .map_err(|e| invalid(loaded, &format!("walls.{i}"), e.to_string()))?;
                    point_wall.extend(std::iter::repeat_n(i as u16, p.len()));
                    points.extend(p);
                }
                world
                    .particle_walls
                    .extend(surfs.into_iter().map(|s| (i, s)));
            }
            WallModel::Compliant => {
                if let Some(mass) = mass {
                    if let Some(w) = wall.material.check_damping(mass as f64) {
                        world.warnings.push(format!("wall `{}`: {w}", wall.name));
                    }
                    world.contact_dt_limit = world
                        .contact_dt_limit
                        .min(wall.material.max_stable_dt(mass as f64));
                }
                if wall.velocity.is_some() {
                    let (spec, dir) = (wall.clone(), loaded_dir(loaded));
                    let first = comp_surfaces.len();
                    motions.push(SurfaceMotion {
                        surfaces: (first..first + surfs.len()).collect(),
                        at: Box::new(move |t| {
                            spec.surfaces_at::<D>(&dir, t)
                                .expect("a wall that built at t = 0 builds at any time")
                        }),
                    });
                }
                for s in surfs {
                    comp_surfaces.push(s);
                    laws.push(wall.material.law(dx));
                    wall_of.push(i);
                }
            }
        }
    }
    if let (Some(sph), false) = (sph, points.is_empty()) {
        let Method::Wcsph(wcsph) = &sph.method;
        let v_max = wcsph.eos.sound_speed_at_rest() / 10.0;
        let repulsion = Repulsion {
            r0: 0.75 * dx,
            strength: 2.5 * v_max * v_max,
        };
        world.boundary = Some(BoundaryParticles::new(
            points,
            point_wall,
            *sph.grid_spec(),
            repulsion,
        ));
    }
    if !comp_surfaces.is_empty() {
        let mut walls = CompliantWalls::new(comp_surfaces, laws, wall_of);
        walls.motions = motions;
        world.compliant = Some(walls);
    }
    Ok(())
}

/// Moves a lattice point may make away from walls before it is left out.
const PLACEMENT_MOVES: usize = 8;

fn build_fluid<const D: usize>(
    loaded: &LoadedScene,
    spec: &super::schema::FluidSpec,
    gravity: Option<VecD<D>>,
    walls: &[Vec<Box<dyn Surface<D>>>],
    bodies: &[DeformableBody],
) -> Result<Fluid<D>, SceneError> {
    let scene = &loaded.scene;
    let params = scene.solver;
    positive(loaded, "fluid.spacing", spec.spacing)?;
    positive(loaded, "fluid.density", spec.density)?;
    if !(spec.pressure.is_finite() && spec.pressure >= 0.0) {
        return Err(invalid(
            loaded,
            "fluid.pressure",
            format!("must be finite and ≥ 0, got {}", spec.pressure),
        ));
    }
    if spec.blocks.is_empty() {
        return Err(invalid(
            loaded,
            "fluid.blocks",
            "a fluid needs at least one block".into(),
        ));
    }
    let dx = spec.spacing as Real;
    let rho0 = spec.density as Real;
    let mut blocks = Vec::new();
    for (i, b) in spec.blocks.iter().enumerate() {
        let min = vec_d::<D>(loaded, &format!("fluid.blocks.{i}.min"), &b.min)?;
        let max = vec_d::<D>(loaded, &format!("fluid.blocks.{i}.max"), &b.max)?;
        if (0..D).any(|k| max[k] - min[k] < dx) {
            return Err(invalid(
                loaded,
                &format!("fluid.blocks.{i}"),
                format!("every side must be at least one spacing ({dx} m)"),
            ));
        }
        blocks.push((min, max));
    }
    let g_norm = gravity.map_or(0.0, |g| g.norm());
    let g_dir = gravity.filter(|_| g_norm > 0.0).map(|g| g / g_norm);
    // Fluid height H along gravity, for the rule under eq. (9).
    let height = blocks
        .iter()
        .map(|(min, max)| g_dir.map_or(0.0, |d| (max - min).abs().dot(&d.abs())))
        .fold(0.0, Real::max);
    let eos = match params.sound_speed {
        Some(c) => {
            positive(loaded, "solver.sound_speed", c as f64)?;
            Tait::from_sound_speed(rho0, params.gamma, c)
        }
        None if g_norm > 0.0 => Tait::from_rule(rho0, params.gamma, g_norm, height),
        None => {
            return Err(invalid(loaded, "solver.sound_speed", "without gravity the rule under eq. (9) has no fluid height to work from: set solver.sound_speed (m/s), about 10× the fastest expected flow".into()));
        }
    };
    let h = params.h_over_spacing * dx;
    let kernel = CubicSpline::<D>::new(h);
    let mut particles = FluidParticles::<D> {
        mass: rho0 * dx.powi(D as i32),
        ..Default::default()
    };
    for (min, max) in &blocks {
        let counts: [usize; D] =
            std::array::from_fn(|k| ((max[k] - min[k]) / dx + 1e-4).floor() as usize);
        // The block's top along gravity, for hydrostatic initial density.
        let top = g_dir.map_or(0.0, |d| {
            (0..1usize << D)
                .map(|corner| {
                    let c = VecD::<D>::from_fn(
                        |k, _| if corner >> k & 1 == 1 { max[k] } else { min[k] },
                    );
                    c.dot(&d)
                })
                .fold(Real::INFINITY, Real::min)
        });
        let total: usize = counts.iter().product();
        // Lattice points behind a wall are left out, so a box block fills a
        // tube or clips to a mesh; points less than half a spacing in front
        // of a wall (where the contact law would start compressed) move out
        // along its normal to half a spacing, where fluid rests against a
        // wall, and again from the next wall that is then too close (a
        // polygon's corner: dropping such points left a 32-sided tube's fill
        // 7 % short of its volume, which a pressurised fluid expands into),
        // and are left out only if that does not settle in a few moves.
        let reach = (max - min).norm() + dx;
        let too_close = |x: &VecD<D>| {
            walls
                .iter()
                .flatten()
                .find_map(|s| s.closest(*x, reach).filter(|hit| hit.distance < 0.499 * dx))
        };
        let place = |mut x: VecD<D>| {
            for moves in 0..=PLACEMENT_MOVES {
                match too_close(&x) {
                    None => return Some(x),
                    Some(hit) if hit.distance < 0.0 && moves == 0 => return None,
                    Some(hit) => x += hit.normal * (0.5 * dx - hit.distance),
                }
            }
            None
        };
        for n in 0..total {
            let mut rem = n;
            let lattice = VecD::<D>::from_fn(|k, _| {
                let i = rem % counts[k];
                rem /= counts[k];
                min[k] + (i as Real + 0.5) * dx
            });
            let Some(x) = place(lattice) else {
                continue;
            };
            if !clear_of_bodies(bodies, &x) {
                continue;
            }
            let depth = g_dir.map_or(0.0, |d| x.dot(&d) - top).max(0.0);
            particles.push(
                x,
                eos.density_at_pressure(spec.pressure as Real + rho0 * g_norm * depth),
            );
        }
    }
    let mut bounds = blocks.clone();
    bounds.extend(walls.iter().flatten().map(|s| s.bounds()));
    let (dmin, dmax, periodic) = domain::<D>(loaded, &bounds, kernel.support())?;
    check_periodic_tiling(loaded, &blocks, dx, (dmin, dmax), periodic)?;
    let grid = GridSpec::new(dmin, dmax, kernel.support(), periodic, params.grid_reach);
    Ok(Fluid::wcsph(params, kernel, eos, particles, dx, grid))
}

/// Rejects a fluid block that spans a periodic axis with a lattice that does
/// not tile the period: the `floor(period / Δx)` layers would leave a gap at
/// the seam (or, rounded up, an overlap), and the fluid would expand into it
/// within a few sound crossings, losing its `fluid.pressure` (and with it the
/// walls' Coulomb grip) and disturbing the flow at the seam.
fn check_periodic_tiling<const D: usize>(
    loaded: &LoadedScene,
    blocks: &[(VecD<D>, VecD<D>)],
    dx: Real,
    (dmin, dmax): (VecD<D>, VecD<D>),
    periodic: [bool; D],
) -> Result<(), SceneError> {
    for k in (0..D).filter(|&k| periodic[k]) {
        let period = dmax[k] - dmin[k];
        let layers = (period / dx).round();
        let spans = |(min, max): &(VecD<D>, VecD<D>)| max[k] - min[k] > period - 0.5 * dx;
        if blocks.iter().any(spans) && (period - layers * dx).abs() > 1e-3 * dx {
            let axis = ["x", "y", "z"][k];
            return Err(invalid(
                loaded,
                "fluid.spacing",
                format!(
                    "{dx} m does not tile the periodic {axis} period of {period} m ({:.2} spacings): \
                     the fluid would expand into the gap at the seam and lose its pressure; \
                     use {} m ({layers} layers) or make the period a multiple of the spacing",
                    period / dx,
                    period / layers.max(1.0)
                ),
            ));
        }
    }
    Ok(())
}

/// The simulation box: the scene's `[domain]`, or the bounds of the fluid
/// blocks and walls with a margin of four supports.
fn domain<const D: usize>(
    loaded: &LoadedScene,
    blocks: &[(VecD<D>, VecD<D>)],
    support: Real,
) -> Result<(VecD<D>, VecD<D>, [bool; D]), SceneError> {
    let mut periodic = [false; D];
    match &loaded.scene.domain {
        Some(d) => {
            let min = vec_d::<D>(loaded, "domain.min", &d.min)?;
            let max = vec_d::<D>(loaded, "domain.max", &d.max)?;
            for axis in &d.periodic {
                let k = match axis.as_str() {
                    "x" => 0,
                    "y" => 1,
                    "z" if D == 3 => 2,
                    other => {
                        return Err(invalid(
                            loaded,
                            "domain.periodic",
                            format!(
                                "unknown axis `{other}` (use x, y{})",
                                if D == 3 { ", z" } else { "" }
                            ),
                        ));
                    }
                };
                if max[k] - min[k] < 3.0 * support {
                    return Err(invalid(
                        loaded,
                        "domain.periodic",
                        format!(
                            "a periodic axis needs a length of at least 3 kernel supports ({} m)",
                            3.0 * support
                        ),
                    ));
                }
                periodic[k] = true;
            }
            Ok((min, max, periodic))
        }
        None => {
            let mut min = VecD::<D>::repeat(Real::INFINITY);
            let mut max = VecD::<D>::repeat(Real::NEG_INFINITY);
            for (a, b) in blocks {
                min = min.inf(a);
                max = max.sup(b);
            }
            let margin = VecD::<D>::repeat(4.0 * support);
            Ok((min - margin, max + margin, periodic))
        }
    }
}

/// The probe slots of `[probe]`, parked at their rest position.
fn build_probes<const D: usize>(
    loaded: &LoadedScene,
    spec: &ProbeSpec,
    world: &mut World<D>,
) -> Result<(), SceneError> {
    positive(loaded, "probe.radius", spec.radius)?;
    positive(loaded, "probe.max_speed", spec.max_speed)?;
    positive(loaded, "probe.material.k_s", spec.material.k_s as f64)?;
    spec.material
        .validate()
        .map_err(|e| invalid(loaded, "probe.material", e))?;
    if spec.count == 0 || spec.count > 16 {
        return Err(invalid(
            loaded,
            "probe.count",
            format!("must be 1 to 16, got {}", spec.count),
        ));
    }
    let rest = vec_d::<D>(loaded, "probe.rest_position", &spec.rest_position)?;
    let mut axis = VecD::<D>::zeros();
    axis[D - 1] = 1.0;
    if let Some(a) = &spec.axis {
        axis = vec_d::<D>(loaded, "probe.axis", a)?;
    }
    if spec.shape == ProbeShape::Capsule {
        positive(loaded, "probe.length", spec.length)?;
        if axis.norm() == 0.0 {
            return Err(invalid(loaded, "probe.axis", "must not be zero".into()));
        }
    }
    let half_axis = match spec.shape {
        ProbeShape::Sphere => VecD::<D>::zeros(),
        ProbeShape::Capsule => axis.normalize() * (0.5 * spec.length as Real),
    };
    let (spacing, mass) = world
        .fluid
        .as_ref()
        .map_or((spec.radius as Real, Real::INFINITY), |f| {
            (f.spacing, f.particles.mass)
        });
    if mass.is_finite() {
        world.contact_dt_limit = world
            .contact_dt_limit
            .min(spec.material.max_stable_dt(mass as f64));
    }
    // Probes press on body vertices too (kinematic probe: the vertex mass
    // alone sets the contact's stability limit).
    for b in &world.bodies {
        let vertex_mass = b.body.lightest_vertex_mass();
        world.contact_dt_limit = world
            .contact_dt_limit
            .min(spec.material.max_stable_dt(vertex_mass as f64));
    }
    let law = spec.material.law(spacing);
    world.probes = (0..spec.count)
        .map(|_| Probe {
            shape: spec.shape,
            radius: spec.radius as Real,
            half_axis,
            law,
            position: rest,
            velocity: VecD::<D>::zeros(),
            target: rest,
            target_velocity: VecD::<D>::zeros(),
            rest_position: rest,
            max_speed: spec.max_speed as Real,
            active: false,
            contact: ProbeContact::default(),
        })
        .collect();
    Ok(())
}
