//! The simulated world and its step pipeline.
//!
//! [`World::step`] is a list of named stages, in this order:
//!
//! 1. **inputs**: kinematic probes follow their targets;
//! 2. **bodies** (3D): each deformable body is advanced over `dt` in its own
//!    sub-steps under the loads of the previous evaluation, held constant
//!    over the step;
//! 3. **walls placement**: moving walls are placed where they are at the end
//!    of the step;
//! 4. **fluid**: the fluid method ([`super::fluid::FluidMethod`]; the
//!    paper's WCSPH leapfrog, [`super::fluid::wcsph`]) advances the
//!    particles, asking the world's other effects for their accelerations
//!    ([`super::fluid::ExternalForces`]) at every force evaluation: body
//!    force, boundary particles, compliant walls (eqs. 10-22), the bodies'
//!    surfaces (section 3.3, [`super::body::coupling`]) and the probes, in
//!    that order, each recording its reaction. A method with a pressure
//!    solve holds the probes in it as moving boundaries instead (placed at
//!    each probe's pose before the stage, their forces read after it);
//!    those probes only count the particles around them then;
//! 5. **contacts** (3D): body vertices meet the walls
//!    ([`super::body::wall_contact`]) and the probes press the bodies, the
//!    loads held over the next step like the fluid's;
//! 6. **dt limit**: the next step is the largest every active effect accepts.
//!
//! The 3D-only stages are [`BodyStages`] of the world's dimension, picked by
//! the compiler in [`World::new`]: a 2D world has none.
//!
//! **Bodies and fluid**: the fluid takes each contact force in the two half
//! kicks around the evaluation, the body over the following step, so the
//! forces on fluid and body cancel in every evaluation. The world step
//! respects the body contact stiffness, not the body's springs.
//!
//! **Bodies and walls**: every body vertex meets every wall's surfaces
//! (compliant and boundary-particle walls alike) through the contact law,
//! evaluated with the other body loads and held over the next step, like the
//! probe's push; the reactions add to the walls' forces, and the step
//! respects the vertex-wall contact limit.

use super::Vec3;
use super::body::{BodyStages, BodyWall, CouplingScratch, DeformableBody, Dim};
use super::boundary::compliant::{
    Contact, ContactLaw, ContactSurface, SurfaceLoad, apply_contacts, reaction_totals,
};
use super::boundary::geometry::Surface;
use super::boundary::particles::BoundaryParticles;
use super::boundary::walls::MovingWall;
use super::fluid::{ExternalForces, Fluid, SolidPose};
use super::grid::GridSpec;
use super::guard::{
    self, Divergence, EnergyAccount, EnergyTerms, FluidEnergy, StepBound, scan_fluid,
};
use super::probe::Probe;
use super::timers::{Stage, StageTimers};
use super::{Real, VecD};
use rayon::prelude::*;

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
    pub motions: Vec<MovingWall<D>>,
    masses: Vec<Real>,
}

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

/// The world's energy as the guard's account sees it (`sim/guard.rs`), and
/// the power put in (J, W; per metre in 2D).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EnergyNow {
    /// The fluid's terms.
    pub fluid: FluidEnergy,
    /// Kinetic energy of the bodies' vertices.
    pub body_kinetic: f64,
    /// Potential of the bodies' vertices in the body acceleration, `−Σ m g·x`.
    pub body_potential: f64,
    /// Energy stored in the bodies' springs, gas and bending.
    pub body_stored: f64,
    /// Power put in by the probes and the moving walls (each at least zero)
    /// and by the periodic body force (W).
    pub power: f64,
}

impl EnergyNow {
    /// `E = K + Φ + U`.
    pub fn total(&self) -> f64 {
        self.fluid.kinetic
            + self.fluid.internal
            + self.body_kinetic
            + self.body_stored
            + self.potential()
    }

    /// `Φ`, fluid and bodies.
    pub fn potential(&self) -> f64 {
        self.fluid.potential + self.body_potential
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
    /// The fluid (absent in a scene without fluid).
    pub fluid: Option<Fluid<D>>,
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
    /// and a 2D world runs no body stage.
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
    /// A step below this means the run has diverged (`solver.dt_min`, s).
    pub dt_min: f64,
    /// Why the run diverged, once the guard has seen it (`sim/guard.rs`).
    diverged: Option<Divergence>,
    /// The guard's energy account, opened by [`World::prepare`].
    energy: Option<EnergyAccount>,
    /// Wall-clock seconds per stage.
    pub timers: StageTimers,
    /// Warnings found while building (printed by the tools at start).
    pub warnings: Vec<String>,
    coupling_scratch: CouplingScratch,
    body_stages: &'static dyn BodyStages<D>,
}

/// A fluid stage: [`Fluid::prepare`] or [`Fluid::step`].
type FluidStage<const D: usize> =
    fn(&mut Fluid<D>, f64, &mut dyn ExternalForces<D>, &mut StageTimers);

impl<const D: usize> World<D> {
    /// An empty world of dimension `D`, whose body stages are those of
    /// [`Dim<D>`]; add effects, then call [`World::prepare`].
    pub fn new(dt_max: f64) -> Self
    where
        Dim<D>: BodyStages<D>,
    {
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
            dt_min: 0.0,
            diverged: None,
            energy: None,
            timers: StageTimers::default(),
            warnings: Vec::new(),
            coupling_scratch: CouplingScratch::default(),
            body_stages: &Dim::<D>,
        }
    }

    /// Evaluates the forces of the initial state and picks the first time
    /// step. Call once after building, and after editing state by hand.
    pub fn prepare(&mut self) {
        let dt = self.dt;
        self.fluid_stage(dt, Fluid::prepare);
        self.contact_stages(dt as Real);
        self.dt = self.dt_limit().0;
        let (_, now) = self.scan();
        self.energy = Some(EnergyAccount::new(
            now.total(),
            self.lowest_potential(),
            now.power,
        ));
    }

    /// Advances the world by one time step [`World::dt`] and returns it (s).
    /// After it, [`World::diverged`] says whether the guard found the run
    /// diverged (the world still steps; callers stop).
    pub fn step(&mut self) -> f64 {
        let dt = self.dt;
        self.inputs_stage(dt);
        self.bodies_stage(dt);
        self.place_walls(self.time + dt);
        self.fluid_stage(dt, Fluid::step);
        self.contact_stages(dt as Real);
        self.time += dt;
        self.steps += 1;
        let (next, bound) = self.dt_limit();
        self.dt = next;
        if self.diverged.is_none() {
            self.diverged = self.guard(bound, dt);
        }
        dt
    }

    /// The guard's energy account (`sim/guard.rs`), once [`World::prepare`]
    /// has opened it.
    pub fn energy_account(&self) -> Option<&EnergyAccount> {
        self.energy.as_ref()
    }

    /// Why the run diverged, if the guard found it so in some step.
    pub fn diverged(&self) -> Option<&Divergence> {
        self.diverged.as_ref()
    }

    /// [`World::step`], or the divergence once the guard has found one:
    /// what the offline tools call so that no run goes on after it.
    pub fn step_checked(&mut self) -> Result<f64, Divergence> {
        let dt = self.step();
        match &self.diverged {
            Some(d) => Err(d.clone()),
            None => Ok(dt),
        }
    }

    /// The divergence guard's checks after a step of `dt` (s)
    /// (`sim/guard.rs`): the fluid's state finite and, inside the fluid's
    /// domain, below the method's speed bound; no particle inside a body or
    /// behind a wall; the energy within the work put in; the next step (set
    /// by `bound`) not below `dt_min`.
    fn guard(&mut self, bound: StepBound, dt: f64) -> Option<Divergence> {
        let (time, step) = (self.time, self.steps);
        let (offender, now) = self.scan();
        if let (Some((particle, quantity, speed)), Some(f)) = (offender, &self.fluid) {
            return Some(match quantity {
                Some(quantity) => Divergence::NonFinite {
                    time,
                    step,
                    particle,
                    quantity,
                },
                None => Divergence::Runaway {
                    time,
                    step,
                    particle,
                    position: guard::position_3d(&f.particles.positions[particle]),
                    speed: f64::from(speed),
                    limit: f64::from(f.method.get().speed_limit().unwrap_or(Real::INFINITY)),
                },
            });
        }
        if let Some(d) = self.guard_placement() {
            return Some(d);
        }
        if let Some(account) = &mut self.energy {
            let energy = now.total();
            let excess = account.book(dt, energy, now.power);
            if excess > guard::ENERGY_TOLERANCE {
                let scale = account.scale();
                return Some(Divergence::EnergyGrowth {
                    time,
                    step,
                    energy,
                    initial: account.initial,
                    work: account.work,
                    scale,
                    budget: account.initial + account.work + guard::ENERGY_TOLERANCE * scale,
                    fluid_kinetic: now.fluid.kinetic,
                    body_kinetic: now.body_kinetic,
                });
            }
        }
        (self.dt < self.dt_min).then_some(Divergence::StepCollapsed {
            time,
            step,
            dt: self.dt,
            dt_min: self.dt_min,
            bound,
        })
    }

    /// The body acceleration split into its part along the fluid's
    /// non-periodic axes (a potential) and along its periodic ones (a
    /// drive) (m/s²; zero without one).
    fn split_acceleration(&self) -> (VecD<D>, VecD<D>) {
        let g = self.body_acceleration.unwrap_or_else(VecD::<D>::zeros);
        let periodic = self
            .fluid
            .as_ref()
            .map_or([false; D], |f| f.grid_spec().periodic);
        (
            VecD::<D>::from_fn(|k, _| if periodic[k] { 0.0 } else { g[k] }),
            VecD::<D>::from_fn(|k, _| if periodic[k] { g[k] } else { 0.0 }),
        )
    }

    /// One pass over the world for the guard: the fluid's first offender
    /// ([`scan_fluid`]: not finite, or faster than the method's bound
    /// inside the domain) and the energy account's terms now.
    fn scan(&self) -> (Option<guard::Offender>, EnergyNow) {
        let (potential_g, drive_g) = self.split_acceleration();
        let mut now = EnergyNow::default();
        let mut offender = None;
        if let Some(f) = &self.fluid {
            let p = &f.particles;
            let g = f.grid_spec();
            let size = g
                .cell_size
                .component_mul(&VecD::<D>::from_fn(|k, _| g.dims[k] as Real));
            let inside =
                |x: &VecD<D>| (0..D).all(|k| x[k] >= g.origin[k] && x[k] <= g.origin[k] + size[k]);
            let terms = EnergyTerms {
                mass: p.mass,
                potential_g,
                drive_g,
                eos: f.eos(),
            };
            let limit = f.method.get().speed_limit();
            (offender, now.fluid) = scan_fluid(
                &p.positions,
                &p.velocities,
                &p.densities,
                limit,
                inside,
                &terms,
            );
        }
        let g = self.body_acceleration.unwrap_or_else(VecD::<D>::zeros);
        for b in &self.bodies {
            let body = &b.body;
            now.body_kinetic += body.kinetic_energy();
            now.body_stored += body.potential_energy();
            now.body_potential -= body
                .positions()
                .iter()
                .zip(body.masses())
                .map(|(x, &m)| f64::from(m) * (0..D).map(|k| f64::from(g[k] * x[k])).sum::<f64>())
                .sum::<f64>();
        }
        // Only what a probe or a moving wall puts in is booked, not what it
        // takes out: the penalty springs the account does not count may
        // start compressed (a probe parked against a body) and give their
        // energy back to the source that moves out of them.
        let power =
            |force: &VecD<D>, velocity: &VecD<D>| (-f64::from(force.dot(velocity))).max(0.0);
        now.power = now.fluid.drive_power
            + self
                .probes
                .iter()
                .map(|p| power(&p.contact.force, &p.velocity))
                .sum::<f64>();
        if let Some(c) = &self.compliant {
            for motion in &c.motions {
                let wall = c.wall_of[motion.surfaces[0]];
                now.power += power(&self.wall_forces[wall], &motion.velocity);
            }
        }
        (offender, now)
    }

    /// `Φ_min` of the energy account: the potential of every mass (fluid
    /// and bodies) at the lowest corner of the fluid's domain (J); without
    /// fluid, the current potential (nothing is known to lie below).
    fn lowest_potential(&self) -> f64 {
        let (potential_g, _) = self.split_acceleration();
        let body_mass: f64 = self
            .bodies
            .iter()
            .flat_map(|b| b.body.masses())
            .map(|&m| f64::from(m))
            .sum();
        let Some(f) = &self.fluid else {
            return self.scan().1.potential();
        };
        let spec = f.grid_spec();
        let lowest = (0..1usize << D)
            .map(|c| {
                let corner = VecD::<D>::from_fn(|k, _| {
                    spec.origin[k]
                        + if c >> k & 1 == 1 {
                            spec.dims[k] as Real * spec.cell_size[k]
                        } else {
                            0.0
                        }
                });
                -f64::from(potential_g.dot(&corner))
            })
            .fold(f64::INFINITY, f64::min);
        let mass = f64::from(f.particles.mass) * f.particles.len() as f64 + body_mass;
        lowest * mass
    }

    /// The guard's placement checks (`sim/guard.rs`): no fluid particle
    /// inside a deformable body, or behind a compliant wall's surface,
    /// deeper than that surface's contact reaches
    /// ([`guard::penetration_tolerance`]).
    fn guard_placement(&self) -> Option<Divergence> {
        let f = self.fluid.as_ref()?;
        let positions = &f.particles.positions;
        let (time, step) = (self.time, self.steps);
        let at = |i: usize| guard::position_3d(&positions[i]);
        let (_, period) = self.periodic_box();
        if let Some((body, particle, depth, tolerance)) =
            self.body_stages
                .first_inside(&self.bodies, positions, period)
        {
            return Some(Divergence::InsideBody {
                time,
                step,
                particle,
                position: at(particle),
                body: self.bodies[body].body.name().to_owned(),
                index: body,
                depth: f64::from(depth),
                tolerance: f64::from(tolerance),
            });
        }
        let walls = self.compliant.as_ref()?;
        walls
            .surfaces
            .iter()
            .zip(&walls.laws)
            .zip(&walls.wall_of)
            .find_map(|((surface, law), &wall)| {
                let tolerance = guard::penetration_tolerance(law.contact_distance);
                let reach = tolerance + law.contact_distance;
                let (lo, hi) = surface.bounds();
                let near = |x: &VecD<D>| {
                    (0..D)
                        .all(|k| x[k] > lo[k] - reach && x[k] < hi[k] + reach)
                        .then_some(*x)
                };
                guard::first_behind(positions, surface.as_ref(), tolerance, reach, near, |_| {
                    true
                })
                .map(|(particle, depth)| Divergence::BehindWall {
                    time,
                    step,
                    particle,
                    position: at(particle),
                    wall: self.wall_names[wall].clone(),
                    index: wall,
                    depth: f64::from(depth),
                    tolerance: f64::from(tolerance),
                })
            })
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

    /// Number of boundary particles: the world's and the fluid method's own.
    pub fn boundary_particle_count(&self) -> usize {
        self.boundary.as_ref().map_or(0, |b| b.len())
            + self
                .fluid
                .as_ref()
                .map_or(0, |f| f.method.get().boundary_particles())
    }

    /// Inputs: every kinematic probe moves toward its target over `dt` (s).
    fn inputs_stage(&mut self, dt: f64) {
        if self.probes.is_empty() {
            return;
        }
        let probes = &mut self.probes;
        self.timers.time(Stage::Inputs, || {
            probes.iter_mut().for_each(|p| p.advance(dt));
        });
    }

    /// Bodies: each is advanced from the current time by `dt` (s) under the
    /// loads held from the last evaluation ([`BodyStages::advance`]).
    fn bodies_stage(&mut self, dt: f64) {
        if self.bodies.is_empty() {
            return;
        }
        let (stages, bodies, time, g) = (
            self.body_stages,
            &mut self.bodies,
            self.time,
            self.body_acceleration,
        );
        self.timers
            .time(Stage::Bodies, || stages.advance(bodies, time, dt, g));
    }

    /// Walls placement: every moving wall where it is at `time` (s), where
    /// the next force evaluation meets it.
    fn place_walls(&mut self, time: f64) {
        if let Some(walls) = &mut self.compliant {
            walls.move_surfaces(time);
        }
    }

    /// Fluid: `stage` runs the fluid method over `dt` (s) with the world's
    /// other effects as its [`ExternalForces`], then adds the loads on the
    /// walls the method holds itself; without fluid, those effects only
    /// drop the reactions of the last evaluation.
    fn fluid_stage(&mut self, dt: f64, stage: FluidStage<D>) {
        let (fluid, mut around, timers) = self.split_fluid();
        match fluid {
            Some(fluid) => {
                let method = fluid.method.get_mut();
                for (k, p) in around.probes.iter().enumerate() {
                    if p.pressure_solved {
                        let (position, velocity) = (p.position, p.velocity);
                        method.set_solid_pose(k, SolidPose { position, velocity });
                    }
                }
                stage(fluid, dt, &mut around, timers);
                let method = fluid.method.get();
                method.add_wall_forces(around.wall_forces);
                for (p, f) in around.probes.iter_mut().zip(method.solid_forces()) {
                    p.contact.force += f;
                }
            }
            None => around.clear_reactions(),
        }
        timers.add(&around.timers);
    }

    /// The fluid, the world's other effects as its external forces, and the
    /// world's stage timers, borrowed apart.
    fn split_fluid(&mut self) -> (Option<&mut Fluid<D>>, Surroundings<'_, D>, &mut StageTimers) {
        let (_, period) = self.periodic_box();
        let around = Surroundings {
            body_acceleration: self.body_acceleration,
            boundary: self.boundary.as_mut(),
            compliant: self.compliant.as_mut(),
            bodies: &mut self.bodies,
            probes: &mut self.probes,
            wall_forces: &mut self.wall_forces,
            coupling: &mut self.coupling_scratch,
            period,
            body_stages: self.body_stages,
            timers: StageTimers::default(),
        };
        (self.fluid.as_mut(), around, &mut self.timers)
    }

    /// Contacts (3D): body vertices meet the walls, then the probes press
    /// the bodies; `dt` (s) is the step the forces act over.
    fn contact_stages(&mut self, dt: Real) {
        if self.bodies.is_empty() {
            return;
        }
        self.bodies_meet_walls(dt);
        self.probes_press_bodies(dt);
    }

    /// Every body vertex against every wall surface, compliant and
    /// boundary-particle walls alike ([`BodyStages::meet_walls`]); the
    /// reactions add to [`Self::wall_forces`].
    fn bodies_meet_walls(&mut self, dt: Real) {
        let home = self.periodic_box();
        let mut walls: Vec<BodyWall<'_, D>> = Vec::new();
        if let Some(c) = &self.compliant {
            walls.extend(c.surfaces.iter().zip(&c.laws).zip(&c.wall_of).map(
                |((surface, law), &wall)| BodyWall {
                    surface: surface.as_ref(),
                    material: Some(*law),
                    wall,
                },
            ));
        }
        walls.extend(self.particle_walls.iter().map(|(wall, surface)| BodyWall {
            surface: surface.as_ref(),
            material: None,
            wall: *wall,
        }));
        if walls.is_empty() {
            return;
        }
        let (stages, bodies, forces) = (self.body_stages, &mut self.bodies, &mut self.wall_forces);
        self.timers.time(Stage::Bodies, || {
            stages.meet_walls(bodies, &walls, home, dt, forces);
        });
    }

    /// Every probe presses every body ([`BodyStages::press_probes`]).
    fn probes_press_bodies(&mut self, dt: Real) {
        if self.probes.is_empty() {
            return;
        }
        let (stages, bodies, probes) = (self.body_stages, &mut self.bodies, &mut self.probes);
        self.timers.time(Stage::Probe, || {
            stages.press_probes(bodies, probes, dt);
        });
    }

    /// The largest time step every active effect accepts (s), the
    /// body vertices' wall contacts included, and which bound set it.
    fn dt_limit(&self) -> (f64, StepBound) {
        let mut limit = (self.dt_max, StepBound::Maximum);
        let mut bound = |dt: f64, by: StepBound| {
            if dt < limit.0 {
                limit = (dt, by);
            }
        };
        bound(self.contact_dt_limit, StepBound::Contact);
        if let Some(f) = &self.fluid {
            bound(f.dt_limit(), StepBound::Fluid);
        }
        if let Some(b) = &self.boundary {
            bound(b.dt_limit(), StepBound::BoundaryParticles);
        }
        let compliant = self.compliant.iter().flat_map(|c| c.laws.iter().copied());
        let particles = (!self.particle_walls.is_empty()).then_some(None);
        for b in &self.bodies {
            bound(
                b.wall_dt_limit(compliant.clone().map(Some).chain(particles)),
                StepBound::BodyWall,
            );
        }
        limit
    }
}

/// The world's effects other than the fluid, borrowed for one fluid stage:
/// the fluid method's [`ExternalForces`]. Each evaluation replaces the
/// reactions of the previous one on the walls, bodies and probes.
struct Surroundings<'w, const D: usize> {
    body_acceleration: Option<VecD<D>>,
    boundary: Option<&'w mut BoundaryParticles<D>>,
    compliant: Option<&'w mut CompliantWalls<D>>,
    bodies: &'w mut [DeformableBody],
    probes: &'w mut [Probe<D>],
    wall_forces: &'w mut [VecD<D>],
    coupling: &'w mut CouplingScratch,
    /// Periods of the fluid domain (zero on non-periodic axes) (m).
    period: Vec3,
    body_stages: &'static dyn BodyStages<D>,
    /// Seconds of these effects' stages, added to the world's after the
    /// fluid stage.
    timers: StageTimers,
}

impl<const D: usize> Surroundings<'_, D> {
    /// Drops the reactions of the last evaluation: the wall forces, the
    /// bodies' held loads and the probes' contacts.
    fn clear_reactions(&mut self) {
        self.wall_forces.fill(VecD::<D>::zeros());
        if !self.bodies.is_empty() {
            let bodies = &mut *self.bodies;
            self.timers.time(Stage::Bodies, || {
                bodies.iter_mut().for_each(DeformableBody::clear_loads);
            });
        }
        for probe in self.probes.iter_mut() {
            probe.contact = Default::default();
        }
    }
}

impl<const D: usize> ExternalForces<D> for Surroundings<'_, D> {
    fn add(
        &mut self,
        positions: &[VecD<D>],
        velocities: &[VecD<D>],
        mass: Real,
        dt: Real,
        acc: &mut [VecD<D>],
    ) {
        self.clear_reactions();
        let timers = &mut self.timers;
        // ---- Body force: gravity and the scene's body force ---------------
        if let Some(g) = self.body_acceleration {
            timers.time(Stage::FluidForces, || {
                acc.par_iter_mut().for_each(|a| *a += g);
            });
        }
        // ---- Boundary particles ---------------------------------------------
        if let Some(b) = self.boundary.as_deref_mut() {
            let forces = timers.time(Stage::BoundaryParticles, || {
                b.add_accelerations(positions, mass, acc)
            });
            for (total, f) in self.wall_forces.iter_mut().zip(forces) {
                *total += f;
            }
        }
        // ---- Compliant walls, eqs. (10)-(22), and their reactions ------------
        if let Some(walls) = &mut self.compliant {
            timers.time(Stage::CompliantWalls, || {
                walls.apply(positions, velocities, mass, dt, acc);
            });
            for (s, load) in walls.loads.iter().enumerate() {
                self.wall_forces[walls.wall_of[s]] += load.force;
            }
        }
        // ---- Deformable bodies: contact law and reactions (section 3.3) ----
        if !self.bodies.is_empty() {
            let (stages, bodies, coupling) =
                (self.body_stages, &mut *self.bodies, &mut *self.coupling);
            let period = self.period;
            timers.time(Stage::Bodies, || {
                stages.couple_fluid(
                    bodies, positions, velocities, mass, period, dt, acc, coupling,
                );
            });
        }
        // ---- Probe surfaces ---------------------------------------------------
        if !self.probes.is_empty() {
            let probes = &mut *self.probes;
            timers.time(Stage::Probe, || {
                for probe in probes.iter_mut() {
                    if probe.pressure_solved {
                        probe.count_immersion(positions);
                    } else {
                        probe.push_particles(positions, velocities, mass, dt, acc);
                    }
                }
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::body::{SimplexBody, SimplexBodyParams};
    use crate::sim::boundary::compliant::CompliantMaterial;

    fn ball() -> DeformableBody {
        let params = SimplexBodyParams {
            radius: 0.05,
            subdivision: 1,
            ..SimplexBodyParams::default()
        };
        let body = SimplexBody::new(&params).unwrap();
        DeformableBody::new(body, CompliantMaterial::default().law(0.01)).unwrap()
    }

    /// Mean height (last axis) of a body's vertices (m).
    fn height(b: &DeformableBody) -> Real {
        let p = b.body.positions();
        p.iter().map(|x| x.z).sum::<Real>() / p.len() as Real
    }

    /// A body under gravity falls in a 3D world, where [`Dim<3>`] advances
    /// it; in a 2D world, which has no body stage, the same body is never
    /// advanced nor loaded.
    #[test]
    fn bodies_move_in_a_3d_world_and_not_in_a_2d_one() {
        let mut three = World::<3>::new(1e-3);
        three.body_acceleration = Some(Vec3::new(0.0, 0.0, -9.81));
        three.bodies.push(ball());
        let mut two = World::<2>::new(1e-3);
        two.body_acceleration = Some(VecD::<2>::new(0.0, -9.81));
        two.bodies.push(ball());
        let start = height(&three.bodies[0]);
        three.prepare();
        two.prepare();
        for _ in 0..20 {
            three.step();
            two.step();
        }
        // Free fall over the 20 steps: z drops by g t² / 2.
        let t = three.time as Real;
        let fall = start - height(&three.bodies[0]);
        assert!(
            (fall - 0.5 * 9.81 * t * t).abs() < 0.05 * fall,
            "fell {fall} m in {t} s"
        );
        assert_eq!(height(&two.bodies[0]), start);
        assert_eq!(two.bodies[0].substeps, 0);
        assert_eq!(two.time, three.time);
    }

    /// The world's effects as the fluid's external forces: on a 2D column of
    /// water collapsing in a compliant tank, the force they put on the fluid,
    /// `Σ m a`, is gravity on every particle minus the reactions recorded on
    /// the walls (Newton's third law, contact by contact); and a second
    /// evaluation of the same state records the same reactions, not twice
    /// them (a method that evaluates several times per step sees the last).
    #[test]
    fn external_forces_record_the_reactions_of_the_last_evaluation() {
        let set = [
            "fluid.spacing=0.02".to_string(),
            "walls.0.model=compliant".to_string(),
        ];
        let loaded = crate::scene::builtin("dam_break_2d", &set).unwrap();
        let mut world = crate::scene::build_world::<2>(&loaded).unwrap();
        for _ in 0..50 {
            world.step();
        }
        let g = world.body_acceleration.unwrap();
        let (fluid, mut around, _) = world.split_fluid();
        let p = &fluid.unwrap().particles;
        let mut first = vec![VecD::<2>::zeros(); p.len()];
        around.add(&p.positions, &p.velocities, p.mass, 1e-4, &mut first);
        let reactions = around.wall_forces.to_vec();
        let mut second = vec![VecD::<2>::zeros(); p.len()];
        around.add(&p.positions, &p.velocities, p.mass, 1e-4, &mut second);
        assert_eq!(first, second);
        assert_eq!(around.wall_forces, reactions.as_slice());
        let on_fluid: VecD<2> = first.iter().map(|a| a * p.mass).sum();
        let weight = g * (p.mass * p.len() as Real);
        let on_walls: VecD<2> = reactions.iter().sum();
        assert!(
            on_walls.norm() > 0.05 * weight.norm(),
            "the walls are loaded: {on_walls:?}"
        );
        let scale: Real = first.iter().map(|a| a.norm() * p.mass).sum();
        assert!((on_fluid - (weight - on_walls)).norm() < 1e-5 * scale);
    }
}
