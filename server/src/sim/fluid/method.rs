//! The seam between a fluid time integrator and the rest of the world.
//!
//! A [`FluidMethod`] owns what its scheme needs between steps (neighbour
//! grid, per-particle arrays of its own, scratch memory) and advances the
//! shared [`FluidParticles`]; every force that is not the fluid's own
//! pressure or viscosity reaches it through [`ExternalForces`], which the
//! world implements with its other effects (see `sim/world.rs`). A method
//! that reorders the particles (by grid cell) permutes its own
//! per-particle arrays with them in the same place, so the world never sees
//! a half-reordered state: it only reads the particles between steps.

use super::particles::FluidParticles;
use crate::sim::grid::GridSpec;
use crate::sim::kernel::CubicSpline;
use crate::sim::timers::StageTimers;
use crate::sim::{Real, VecD};

/// Accelerations on the fluid from every effect other than its own pressure
/// and viscosity (gravity and body force, boundary-particle repulsion,
/// compliant walls, bodies, probes), evaluated when the fluid method asks
/// for them; implemented by the world's non-fluid effects, which record the
/// reactions of each call, replacing those of the previous one.
pub trait ExternalForces<const D: usize> {
    /// Adds to `accelerations` (m/s²) the accelerations on particles of mass
    /// `mass` (kg) at `positions` moving at `velocities` (the velocity at the
    /// evaluation time, which the contact damping sees); `dt` (s) is the step
    /// the forces act over (it caps Coulomb friction).
    fn add(
        &mut self,
        positions: &[VecD<D>],
        velocities: &[VecD<D>],
        mass: Real,
        dt: Real,
        accelerations: &mut [VecD<D>],
    );
}

/// No external force at all: a fluid alone in space.
impl<const D: usize> ExternalForces<D> for () {
    fn add(&mut self, _: &[VecD<D>], _: &[VecD<D>], _: Real, _: Real, _: &mut [VecD<D>]) {}
}

/// A fluid time integrator: the paper's WCSPH leapfrog
/// ([`super::wcsph::Wcsph`]) today, an implicit pressure solver beside it.
pub trait FluidMethod<const D: usize>: Send {
    /// Short stable name (logs, telemetry).
    fn name(&self) -> &'static str;

    /// The smoothing kernel the method sums with, eq. (6).
    fn kernel(&self) -> &CubicSpline<D>;

    /// The neighbour grid geometry (domain and periodic axes).
    fn grid_spec(&self) -> &GridSpec<D>;

    /// Evaluates the forces of the initial state (call once after building,
    /// and after editing the particles by hand); `dt` (s) is the step the
    /// contact forces will act over.
    fn prepare(
        &mut self,
        particles: &mut FluidParticles<D>,
        dt: Real,
        external: &mut dyn ExternalForces<D>,
        timers: &mut StageTimers,
    );

    /// Advances the particles by `dt` (s), calling `external` once per force
    /// evaluation.
    fn step(
        &mut self,
        particles: &mut FluidParticles<D>,
        dt: f64,
        external: &mut dyn ExternalForces<D>,
        timers: &mut StageTimers,
    );

    /// Largest stable time step of the fluid alone (s).
    fn dt_limit(&self, particles: &FluidParticles<D>) -> f64;

    /// The speed no particle of a sound run reaches (m/s), checked by the
    /// divergence guard (`sim/guard.rs`); `None`: the method has none.
    fn speed_limit(&self) -> Option<Real> {
        None
    }

    /// Pressure of every particle in the current order (Pa).
    fn pressures(&self, particles: &FluidParticles<D>) -> Vec<Real>;

    /// What the last step's pressure solve did; `None` for a method without
    /// one (WCSPH's pressure is explicit, eq. 8).
    fn pressure_solve(&self) -> Option<PressureSolve> {
        None
    }

    /// Adds to `forces` (N; N/m in 2D, indexed by wall) the force the fluid
    /// put in the last step on walls the method itself holds (an implicit
    /// method's boundary particles take part in its pressure solve, so only
    /// it knows their load). None for WCSPH, whose walls are external forces.
    fn add_wall_forces(&self, _forces: &mut [VecD<D>]) {}

    /// Boundary particles the method itself holds (an implicit method's
    /// walls); 0 for WCSPH, whose boundary particles are the world's.
    fn boundary_particles(&self) -> usize {
        0
    }

    /// Sets the pose over the next step of rigid solid `solid` that the
    /// method holds in its pressure solve (an implicit method's moving
    /// boundaries: the probes, numbered as the scene added them). Never
    /// called for a method that holds none (WCSPH, whose probes push the
    /// fluid as external forces).
    fn set_solid_pose(&mut self, _solid: usize, _pose: SolidPose<D>) {}

    /// Force (N; N/m in 2D) the fluid put on each solid the method holds
    /// over the last step; empty when it holds none.
    fn solid_forces(&self) -> &[VecD<D>] {
        &[]
    }
}

/// Position and velocity of a rigid solid's reference point (its centre)
/// that a fluid method holds in its pressure solve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolidPose<const D: usize> {
    /// Position (m).
    pub position: VecD<D>,
    /// Velocity (m/s); the solid translates without turning.
    pub velocity: VecD<D>,
}

/// One step of an implicit pressure solve: iterations and the density error
/// it left.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PressureSolve {
    /// Iterations of the divergence-free solve.
    pub divergence_iterations: u32,
    /// Iterations of the constant-density solve.
    pub density_iterations: u32,
    /// Mean compression `max(ρ_i/ρ0 − 1, 0)` after the step, over all
    /// particles.
    pub mean_density_error: Real,
    /// Largest compression `ρ_i/ρ0 − 1` after the step.
    pub max_density_error: Real,
}

/// [`PressureSolve`]s summed over steps: iterations and density error per
/// step on average, and the worst step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PressureSolveTally {
    /// Steps counted.
    pub steps: u64,
    /// Divergence-free iterations, all steps.
    pub divergence_iterations: u64,
    /// Constant-density iterations, all steps.
    pub density_iterations: u64,
    /// Sum of the steps' mean density errors.
    pub mean_density_error_sum: f64,
    /// Largest density error of any step.
    pub max_density_error: f64,
}

impl PressureSolveTally {
    /// Counts one step.
    pub fn add(&mut self, s: &PressureSolve) {
        self.steps += 1;
        self.divergence_iterations += u64::from(s.divergence_iterations);
        self.density_iterations += u64::from(s.density_iterations);
        self.mean_density_error_sum += f64::from(s.mean_density_error);
        self.max_density_error = self.max_density_error.max(f64::from(s.max_density_error));
    }

    /// Iterations of both solves per step, on average (0 before any step).
    pub fn iterations_per_step(&self) -> f64 {
        (self.divergence_iterations + self.density_iterations) as f64 / self.steps.max(1) as f64
    }

    /// The steps' mean density error, averaged over the steps.
    pub fn mean_density_error(&self) -> f64 {
        self.mean_density_error_sum / self.steps.max(1) as f64
    }
}
