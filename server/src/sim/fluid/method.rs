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

    /// Pressure of every particle in the current order (Pa).
    fn pressures(&self, particles: &FluidParticles<D>) -> Vec<Real>;
}
