//! The simulated world and its step pipeline (DESIGN.md, "One solver step").
//!
//! **Integrator**: kick-drift-kick leapfrog with one force evaluation per
//! step. With `a_n`, `(dρ/dt)_n` from the previous evaluation:
//! `v ← v + a_n dt/2`, `ρ ← ρ + (dρ/dt)_n dt/2`, `r ← r + v dt`; then the
//! forces are evaluated at the new positions with the predicted
//! `v* = v + a_n dt/2`, `ρ* = ρ + (dρ/dt)_n dt/2` (velocity-dependent
//! viscosity needs a velocity at the end of the step), and the second half
//! kick `v ← v + a_{n+1} dt/2`, `ρ ← ρ + (dρ/dt)_{n+1} dt/2` completes it.
//!
//! **Time step**: `dt = cfl · min(sqrt(h/max|a|), h/max(c_i + max_j|μ_ij|))`
//! (force and viscous-CFL criteria of Monaghan 1994 as used by SPHysics),
//! bounded by the scene's `dt_max` and by every active effect's own limit.
//!
//! **Deformable bodies** (3D): after the drift each body is advanced over
//! `dt` in its own sub-steps under the loads of the previous evaluation
//! (held constant over the step), and the evaluation at the new positions
//! loads it again through the contact law (section 3.3, see
//! [`super::body::coupling`]). The fluid takes each contact force in the two
//! half kicks around the evaluation, the body over the following step, so
//! the forces on fluid and body cancel in every evaluation. The world step
//! respects the body contact stiffness, not the body's springs.
//!
//! **Bodies and walls**: every body vertex meets every wall's surfaces
//! (compliant and boundary-particle walls alike) through the contact law,
//! evaluated with the other body loads and held over the next step, like the
//! probe's push ([`super::body::wall_contact`]); the reactions add to the
//! walls' forces, and the step respects the vertex-wall contact limit.

use super::Vec3;
use super::body::{BodyWall, CouplingScratch, DeformableBody, couple_fluid};
use super::boundary::compliant::{
    Contact, ContactLaw, ContactSurface, SurfaceLoad, apply_contacts, reaction_totals,
};
use super::boundary::geometry::Surface;
use super::boundary::particles::BoundaryParticles;
use super::eos::Tait;
use super::fluid::{self, Derived, FluidParticles, PairScratch, Scratch, SphParameters};
use super::grid::{CellGrid, GridSpec};
use super::kernel::CubicSpline;
use super::probe::Probe;
use super::timers::{Stage, StageTimers};
use super::{Real, VecD};
use rayon::prelude::*;
use std::any::Any;

/// The weakly compressible SPH fluid effect: parameters, particles and the
/// scratch memory of its pipeline.
#[derive(Clone, Debug)]
pub struct Sph<const D: usize> {
    /// Solver parameters.
    pub params: SphParameters,
    /// Smoothing kernel, eq. (6).
    pub kernel: CubicSpline<D>,
    /// Equation of state, eq. (8).
    pub eos: Tait,
    /// The particles.
    pub particles: FluidParticles<D>,
    /// Initial particle spacing `Δx` (m).
    pub spacing: Real,
    grid: CellGrid<D>,
    derived: Derived<D>,
    scratch: Scratch<D>,
    pairs: PairScratch<D>,
    max_signal_speed: Real,
}

impl<const D: usize> Sph<D> {
    /// A fluid of initial spacing `spacing` (m) in the neighbour grid `spec`.
    pub fn new(
        params: SphParameters,
        kernel: CubicSpline<D>,
        eos: Tait,
        particles: FluidParticles<D>,
        spacing: Real,
        spec: GridSpec<D>,
    ) -> Self {
        Self {
            params,
            kernel,
            eos,
            particles,
            spacing,
            grid: CellGrid::new(spec),
            derived: Derived::default(),
            scratch: Scratch::default(),
            pairs: PairScratch::default(),
            max_signal_speed: 0.0,
        }
    }

    /// The neighbour grid geometry (domain and periodic axes).
    pub fn grid_spec(&self) -> &GridSpec<D> {
        self.grid.spec()
    }

    /// Pressure of every particle by eq. (8), in the current order (Pa).
    pub fn pressures(&self) -> Vec<Real> {
        self.particles
            .densities
            .iter()
            .map(|&rho| self.eos.pressure(rho))
            .collect()
    }

    /// Largest stable time step of the fluid alone (s).
    fn dt_limit(&self) -> f64 {
        let h = self.kernel.h();
        let a_max = self
            .particles
            .accelerations
            .par_iter()
            .map(|a| a.norm_squared())
            .reduce(|| 0.0, Real::max)
            .sqrt();
        let dt_f = if a_max > 0.0 {
            (h / a_max).sqrt()
        } else {
            Real::INFINITY
        };
        let signal = self.max_signal_speed.max(self.eos.sound_speed_at_rest());
        let dt_cv = h / signal;
        (self.params.cfl * dt_f.min(dt_cv)) as f64
    }
}

/// The paper's compliant polygon walls (section 3.2): surfaces, each with
/// its contact law and the wall it belongs to, and the last step's contacts.
pub struct CompliantWalls<const D: usize> {
    /// The surfaces (a box wall has one per face).
    pub surfaces: Vec<Box<dyn Surface<D>>>,
    /// Contact law of each surface.
    pub laws: Vec<ContactLaw>,
    /// Index into [`World::wall_names`] of each surface.
    pub wall_of: Vec<usize>,
    /// Active contacts of the last step, ordered by particle then surface.
    pub contacts: Vec<Contact<D>>,
    /// Load on each surface in the last step.
    pub loads: Vec<SurfaceLoad<D>>,
    /// Kinematically moving walls, re-placed before every force evaluation.
    pub motions: Vec<SurfaceMotion<D>>,
    masses: Vec<Real>,
}

/// A kinematically moving wall, its surfaces indexed into
/// [`CompliantWalls::surfaces`].
pub type SurfaceMotion<const D: usize> = super::boundary::walls::MovingWall<D>;

impl<const D: usize> CompliantWalls<D> {
    /// Walls from their surfaces, laws and wall indices.
    pub fn new(
        surfaces: Vec<Box<dyn Surface<D>>>,
        laws: Vec<ContactLaw>,
        wall_of: Vec<usize>,
    ) -> Self {
        Self {
            surfaces,
            laws,
            wall_of,
            contacts: Vec::new(),
            loads: Vec::new(),
            motions: Vec::new(),
            masses: Vec::new(),
        }
    }

    /// Places every moving wall's surfaces where they are at `time` (s).
    fn move_surfaces(&mut self, time: f64) {
        for motion in &self.motions {
            motion.place(&mut self.surfaces, time);
        }
    }

    /// Applies eqs. (10)-(22) to every fluid particle and records the
    /// reactions (section 3.3).
    fn apply(
        &mut self,
        positions: &[VecD<D>],
        velocities: &[VecD<D>],
        mass: Real,
        dt: Real,
        acc: &mut [VecD<D>],
    ) {
        self.masses.resize(positions.len(), mass);
        let surfaces: Vec<ContactSurface<'_, D>> = self
            .surfaces
            .iter()
            .zip(&self.laws)
            .map(|(s, law)| ContactSurface {
                surface: s.as_ref(),
                law: *law,
            })
            .collect();
        self.contacts = apply_contacts(&surfaces, positions, velocities, &self.masses, dt, acc);
        self.loads = reaction_totals(&self.contacts, self.surfaces.len());
    }

    /// Mean pressure on each wall in the last step: its total normal force
    /// over its total area (Pa in 3D, N/m in 2D), indexed like the walls.
    pub fn wall_pressures(&self, wall_count: usize) -> Vec<Real> {
        let mut force = vec![0.0; wall_count];
        let mut area = vec![0.0; wall_count];
        for (s, load) in self.loads.iter().enumerate() {
            force[self.wall_of[s]] += load.normal_force;
            area[self.wall_of[s]] += self.surfaces[s].area();
        }
        force
            .iter()
            .zip(&area)
            .map(|(f, a)| if *a > 0.0 { f / a } else { 0.0 })
            .collect()
    }
}

/// Lower corner of a grid and its periods (zero on non-periodic axes) as
/// 3-vectors (m).
fn periodic_box<const D: usize>(spec: &GridSpec<D>) -> (Vec3, Vec3) {
    let period = spec.period();
    let lift = |v: &dyn Fn(usize) -> Real| Vec3::from_fn(|k, _| if k < D { v(k) } else { 0.0 });
    (
        lift(&|k| spec.origin[k]),
        lift(&|k| if spec.periodic[k] { period[k] } else { 0.0 }),
    )
}

/// Everything that is simulated. Only the effects a scene asks for are
/// present; an absent effect allocates nothing and costs nothing per step.
pub struct World<const D: usize> {
    /// The SPH fluid (absent in a scene without fluid).
    pub fluid: Option<Sph<D>>,
    /// Boundary particles (absent when no wall uses `model = "particles"`).
    pub boundary: Option<BoundaryParticles<D>>,
    /// Compliant polygon walls (absent when no wall uses `model = "compliant"`).
    pub compliant: Option<CompliantWalls<D>>,
    /// Uniform body acceleration: gravity plus any scene body force (m/s²).
    pub body_acceleration: Option<VecD<D>>,
    /// Kinematic haptic probes (empty when the scene has no `[probe]`).
    pub probes: Vec<Probe<D>>,
    /// Deformable simplex-mesh bodies, two-way coupled with the fluid
    /// (section 3.3). 3D worlds only: the scene builder rejects bodies in 2D,
    /// and a 2D world ignores any.
    pub bodies: Vec<DeformableBody>,
    /// Smallest stable time step of the penalty contacts (walls, probe,
    /// body surfaces with the reduced mass of particle and vertex):
    /// `dt < 2·sqrt(m/k_s)` with a safety factor (s). The body vertices'
    /// wall contacts are bounded separately, from the current bodies and
    /// walls, in every step.
    pub contact_dt_limit: f64,
    /// Surfaces of the boundary-particle walls (`model = "particles"`, at
    /// rest), each with the index of its wall in [`World::wall_names`]: the
    /// fluid meets their particles, deformable bodies these surfaces.
    pub particle_walls: Vec<(usize, Box<dyn Surface<D>>)>,
    /// Names of the walls, indexing [`World::wall_forces`].
    pub wall_names: Vec<String>,
    /// Force of the fluid and the bodies on each wall in the last step (N;
    /// N/m in 2D).
    pub wall_forces: Vec<VecD<D>>,
    /// Simulated time (s).
    pub time: f64,
    /// Steps taken.
    pub steps: u64,
    /// Time step the next step will take (s).
    pub dt: f64,
    /// Upper bound on the time step from the scene (s).
    pub dt_max: f64,
    /// Wall-clock seconds per stage.
    pub timers: StageTimers,
    /// Warnings found while building (printed by the tools at start).
    pub warnings: Vec<String>,
    coupling_scratch: CouplingScratch,
}

impl<const D: usize> World<D> {
    /// An empty world; add effects, then call [`World::prepare`].
    pub fn new(dt_max: f64) -> Self {
        Self {
            fluid: None,
            boundary: None,
            compliant: None,
            body_acceleration: None,
            probes: Vec::new(),
            bodies: Vec::new(),
            contact_dt_limit: f64::INFINITY,
            particle_walls: Vec::new(),
            wall_names: Vec::new(),
            wall_forces: Vec::new(),
            time: 0.0,
            steps: 0,
            dt: dt_max,
            dt_max,
            timers: StageTimers::default(),
            warnings: Vec::new(),
            coupling_scratch: CouplingScratch::default(),
        }
    }

    /// Evaluates the forces of the initial state and picks the first time
    /// step. Call once after building, and after editing state by hand.
    pub fn prepare(&mut self) {
        self.evaluate(0.0, self.dt as Real);
        self.dt = self.dt_limit();
    }

    /// Names of the active effects, in step order.
    pub fn active_effects(&self) -> Vec<&'static str> {
        let mut out = Vec::new();
        if self.fluid.is_some() {
            out.push("fluid");
        }
        if self.body_acceleration.is_some() {
            out.push("body_force");
        }
        if self.boundary.is_some() {
            out.push("boundary_particles");
        }
        if let Some(c) = &self.compliant {
            out.push("compliant_walls");
            if c.laws.iter().any(|l| l.mu_k > 0.0) {
                out.push("friction");
            }
        }
        if !self.bodies.is_empty() {
            out.push("deformable_bodies");
        }
        if !self.probes.is_empty() {
            out.push("probe");
        }
        out
    }

    /// Lower corner of the fluid domain and its period along each periodic
    /// axis (zero on the others, and everywhere without fluid) as 3-vectors
    /// (m): where drifting bodies are drawn and how particles meet them.
    pub fn periodic_box(&self) -> (Vec3, Vec3) {
        self.fluid
            .as_ref()
            .map_or((Vec3::zeros(), Vec3::zeros()), |f| {
                periodic_box(f.grid_spec())
            })
    }

    /// Number of fluid particles.
    pub fn fluid_particle_count(&self) -> usize {
        self.fluid.as_ref().map_or(0, |f| f.particles.len())
    }

    /// Number of boundary particles.
    pub fn boundary_particle_count(&self) -> usize {
        self.boundary.as_ref().map_or(0, |b| b.len())
    }

    /// The largest time step every active effect accepts (s), the
    /// body vertices' wall contacts included.
    fn dt_limit(&self) -> f64 {
        let mut dt = self.dt_max.min(self.contact_dt_limit);
        if let Some(f) = &self.fluid {
            dt = dt.min(f.dt_limit());
        }
        let compliant = self.compliant.iter().flat_map(|c| c.laws.iter().copied());
        let particles = (!self.particle_walls.is_empty()).then_some(None);
        for b in &self.bodies {
            dt = dt.min(b.wall_dt_limit(compliant.clone().map(Some).chain(particles)));
        }
        dt
    }

    /// Advances the world by one time step [`World::dt`] and returns it (s).
    pub fn step(&mut self) -> f64 {
        let dt = self.dt;
        let half = 0.5 * dt as Real;
        // ---- Inputs: kinematic probes follow their targets ---------------
        if !self.probes.is_empty() {
            self.timers.time(Stage::Inputs, || {
                self.probes.iter_mut().for_each(|p| p.advance(dt));
            });
        }
        // ---- Integrate: first half kick and drift -------------------------
        if let Some(sph) = &mut self.fluid {
            self.timers.time(Stage::Integrate, || {
                let spec = *sph.grid.spec();
                let p = &mut sph.particles;
                p.velocities
                    .par_iter_mut()
                    .zip(p.accelerations.par_iter())
                    .zip(p.positions.par_iter_mut())
                    .with_min_len(4096)
                    .for_each(|((v, a), x)| {
                        *v += a * half;
                        *x += *v * (dt as Real);
                        spec.wrap(x);
                    });
                p.densities
                    .par_iter_mut()
                    .zip(p.density_rates.par_iter())
                    .with_min_len(4096)
                    .for_each(|(rho, drho)| *rho += drho * half);
            });
        }
        // ---- Bodies: sub-stepped over dt under the held loads --------------
        if !self.bodies.is_empty() {
            let g = self.body_acceleration.map_or(Vec3::zeros(), |a| {
                Vec3::from_fn(|k, _| if k < D { a[k] } else { 0.0 })
            });
            let time = self.time;
            self.timers.time(Stage::Bodies, || {
                self.bodies.iter_mut().for_each(|b| {
                    b.advance(time, dt, g);
                });
            });
        }
        // ---- Forces at the new positions, moving walls placed there -------
        if let Some(walls) = &mut self.compliant {
            walls.move_surfaces(self.time + dt);
        }
        self.evaluate(half, dt as Real);
        // ---- Integrate: second half kick ----------------------------------
        if let Some(sph) = &mut self.fluid {
            self.timers.time(Stage::Integrate, || {
                let p = &mut sph.particles;
                p.velocities
                    .par_iter_mut()
                    .zip(p.accelerations.par_iter())
                    .with_min_len(4096)
                    .for_each(|(v, a)| *v += a * half);
                p.densities
                    .par_iter_mut()
                    .zip(p.density_rates.par_iter())
                    .with_min_len(4096)
                    .for_each(|(rho, drho)| *rho += drho * half);
            });
        }
        self.time += dt;
        self.steps += 1;
        self.dt = self.dt_limit();
        dt
    }

    /// Neighbours, then every force of eq. (4) and the density rate of
    /// eq. (5), evaluated at the current positions with velocities and
    /// densities predicted `half_dt` ahead; `dt` is the step the contact
    /// forces will act over (it caps Coulomb friction).
    fn evaluate(&mut self, half_dt: Real, dt: Real) {
        for f in &mut self.wall_forces {
            *f = VecD::<D>::zeros();
        }
        self.evaluate_fluid(half_dt, dt);
        // ---- Deformable bodies: contact law and reactions (section 3.3) ----
        if !self.bodies.is_empty() {
            let bodies = &mut self.bodies;
            let fluid = &mut self.fluid;
            let scratch = &mut self.coupling_scratch;
            self.timers.time(Stage::Bodies, || {
                bodies.iter_mut().for_each(DeformableBody::clear_loads);
                let fluid_3d = fluid
                    .as_mut()
                    .and_then(|f| (f as &mut dyn Any).downcast_mut::<Sph<3>>());
                if let Some(sph) = fluid_3d {
                    let (_, period) = periodic_box(sph.grid.spec());
                    let p = &mut sph.particles;
                    couple_fluid(
                        bodies,
                        &p.positions,
                        &sph.derived.velocity,
                        p.mass,
                        period,
                        dt,
                        &mut p.accelerations,
                        scratch,
                    );
                }
            });
            self.bodies_meet_walls(dt);
        }
        // ---- Probe surfaces: on the fluid, then on the bodies ---------------
        if !self.probes.is_empty() {
            let probes = &mut self.probes;
            let fluid = &mut self.fluid;
            let bodies = &mut self.bodies;
            self.timers.time(Stage::Probe, || {
                for probe in probes.iter_mut() {
                    match fluid {
                        Some(sph) => {
                            let p = &mut sph.particles;
                            let v = &sph.derived.velocity;
                            probe.push_particles(&p.positions, v, p.mass, dt, &mut p.accelerations);
                        }
                        None => probe.contact = Default::default(),
                    }
                }
                let probes_3d = (probes as &mut dyn Any).downcast_mut::<Vec<Probe<3>>>();
                if let Some(probes) = probes_3d {
                    for body in bodies.iter_mut() {
                        for probe in probes.iter_mut() {
                            body.press(probe, dt);
                        }
                    }
                }
            });
        }
    }

    /// Every body vertex against every wall surface, compliant and
    /// boundary-particle walls alike ([`DeformableBody::meet_walls`]), each
    /// body seen at its periodic home; the reactions add to
    /// [`Self::wall_forces`]. `dt` (s) is the step the forces act over.
    fn bodies_meet_walls(&mut self, dt: Real) {
        let (origin, period) = self.periodic_box();
        let compliant = (&self.compliant as &dyn Any).downcast_ref::<Option<CompliantWalls<3>>>();
        let particle_walls =
            (&self.particle_walls as &dyn Any).downcast_ref::<Vec<(usize, Box<dyn Surface<3>>)>>();
        let forces = (&mut self.wall_forces as &mut dyn Any).downcast_mut::<Vec<Vec3>>();
        let (Some(compliant), Some(particle_walls), Some(forces)) =
            (compliant, particle_walls, forces)
        else {
            return;
        };
        let mut walls: Vec<BodyWall<'_>> = Vec::new();
        if let Some(c) = compliant {
            walls.extend(c.surfaces.iter().zip(&c.laws).zip(&c.wall_of).map(
                |((surface, law), &wall)| BodyWall {
                    surface: surface.as_ref(),
                    material: Some(*law),
                    wall,
                },
            ));
        }
        walls.extend(particle_walls.iter().map(|(wall, surface)| BodyWall {
            surface: surface.as_ref(),
            material: None,
            wall: *wall,
        }));
        if walls.is_empty() {
            return;
        }
        let bodies = &mut self.bodies;
        self.timers.time(Stage::Bodies, || {
            for b in bodies.iter_mut() {
                let shift = b.home_shift(origin, period);
                b.meet_walls(&walls, shift, dt, forces);
            }
        });
    }

    /// The fluid part of [`Self::evaluate`]: neighbours, eqs. (4)-(8), boundary
    /// particles and compliant walls.
    fn evaluate_fluid(&mut self, half_dt: Real, dt: Real) {
        let Some(sph) = &mut self.fluid else {
            return;
        };
        let timers = &mut self.timers;
        // ---- Neighbours: counting sort and reorder -------------------------
        timers.time(Stage::Neighbours, || {
            sph.grid.rebuild(&sph.particles.positions);
            sph.particles.reorder(sph.grid.order(), &mut sph.scratch);
        });
        // ---- Density rate (5), pressure (8), accelerations (4), (7) --------
        timers.time(Stage::FluidForces, || {
            fluid::predict(&sph.eos, &sph.particles, half_dt, &mut sph.derived);
            let p = &mut sph.particles;
            let stats = fluid::interact(
                &sph.grid,
                &sph.kernel,
                &sph.params,
                p.mass,
                &p.positions,
                &sph.derived,
                &mut sph.pairs,
                &mut p.accelerations,
                &mut p.density_rates,
            );
            sph.max_signal_speed = stats.max_signal_speed;
            if let Some(g) = self.body_acceleration {
                p.accelerations.par_iter_mut().for_each(|a| *a += g);
            }
        });
        // ---- Boundary particles ---------------------------------------------
        if let Some(b) = &self.boundary {
            let p = &mut sph.particles;
            let forces = timers.time(Stage::BoundaryParticles, || {
                b.add_accelerations(&p.positions, p.mass, &mut p.accelerations)
            });
            for (total, f) in self.wall_forces.iter_mut().zip(forces) {
                *total += f;
            }
        }
        // ---- Compliant walls, eqs. (10)-(22), and their reactions ------------
        if let Some(walls) = &mut self.compliant {
            let p = &mut sph.particles;
            let v = &sph.derived.velocity;
            timers.time(Stage::CompliantWalls, || {
                walls.apply(&p.positions, v, p.mass, dt, &mut p.accelerations);
            });
            for (s, load) in walls.loads.iter().enumerate() {
                self.wall_forces[walls.wall_of[s]] += load.force;
            }
        }
    }
}
