//! The fluid: its particles and the method that advances them.
//!
//! - [`particles`]: [`FluidParticles`], the shared particle arrays (struct of
//!   arrays) every method reads and writes.
//! - [`method`]: the seam, [`FluidMethod`] (a time integrator) and
//!   [`ExternalForces`] (every other effect, as the method sees it).
//! - [`wcsph`]: the paper's weakly compressible SPH and its leapfrog;
//!   [`interaction`]: its neighbour sums, eqs. (4), (5), (7), (8);
//!   [`time_step`]: its step limits.

pub mod interaction;
pub mod method;
pub mod particles;
pub mod time_step;
pub mod wcsph;

pub use method::{ExternalForces, FluidMethod, PressureSolve, PressureSolveTally, SolidPose};
pub use particles::{FluidParticles, Scratch};
pub use wcsph::{MethodKind, SphParameters, Wcsph};

use super::Real;
use super::grid::GridSpec;
use super::kernel::CubicSpline;
use super::timers::StageTimers;

/// The fluid methods a world can run. An enum rather than a trait object so
/// that a method's own parameters stay reachable: code that needs them
/// matches on the method (`let Method::Wcsph(wcsph) = &fluid.method;`
/// stops compiling when a second method arrives, so every such place gets
/// revisited); every step goes through [`FluidMethod`].
#[derive(Clone, Debug)]
// One per fluid, built once and never moved in a loop: the variants' size
// difference costs nothing.
#[allow(clippy::large_enum_variant)]
pub enum Method<const D: usize> {
    /// The paper's weakly compressible SPH, eqs. (4)-(9).
    Wcsph(Wcsph<D>),
    /// Divergence-free SPH, an implicit pressure solver
    /// ([`crate::sim::dfsph`]).
    Dfsph(crate::sim::dfsph::Dfsph<D>),
}

impl<const D: usize> Method<D> {
    /// The method behind the seam.
    pub fn get(&self) -> &dyn FluidMethod<D> {
        match self {
            Method::Wcsph(m) => m,
            Method::Dfsph(m) => m,
        }
    }

    /// The method behind the seam, mutably.
    pub fn get_mut(&mut self) -> &mut dyn FluidMethod<D> {
        match self {
            Method::Wcsph(m) => m,
            Method::Dfsph(m) => m,
        }
    }
}

/// The fluid effect: the particles, their initial spacing and the method
/// that advances them.
#[derive(Clone, Debug)]
pub struct Fluid<const D: usize> {
    /// The particles.
    pub particles: FluidParticles<D>,
    /// Initial particle spacing `Δx` (m).
    pub spacing: Real,
    /// Volume (m³; m² in 2D) of the boxes the fluid was built from, to set
    /// against what it holds, `N Δx^D` ([`Fluid::volume`]); the particles'
    /// own volume when it was not built from boxes.
    pub block_volume: Real,
    /// The time integrator.
    pub method: Method<D>,
}

impl<const D: usize> Fluid<D> {
    /// A fluid of initial spacing `spacing` (m) advanced by `method`.
    pub fn new(particles: FluidParticles<D>, spacing: Real, method: Method<D>) -> Self {
        let block_volume = particles.len() as Real * spacing.powi(D as i32);
        Self {
            particles,
            spacing,
            block_volume,
            method,
        }
    }

    /// Volume the particles hold, `N Δx^D` (m³; m² in 2D).
    pub fn volume(&self) -> Real {
        self.particles.len() as Real * self.spacing.powi(D as i32)
    }

    /// A WCSPH fluid (the paper's method) of initial spacing `spacing` (m)
    /// in the neighbour grid `spec`.
    pub fn wcsph(
        params: SphParameters,
        kernel: CubicSpline<D>,
        eos: super::eos::Tait,
        particles: FluidParticles<D>,
        spacing: Real,
        spec: GridSpec<D>,
    ) -> Self {
        let method = Method::Wcsph(Wcsph::new(params, kernel, eos, spec));
        Self::new(particles, spacing, method)
    }

    /// The smoothing kernel, eq. (6).
    pub fn kernel(&self) -> &CubicSpline<D> {
        self.method.get().kernel()
    }

    /// The equation of state (eq. 8) of a weakly compressible method;
    /// `None` for a method without one.
    pub fn eos(&self) -> Option<&super::eos::Tait> {
        match &self.method {
            Method::Wcsph(m) => Some(&m.eos),
            Method::Dfsph(_) => None,
        }
    }

    /// The neighbour grid geometry (domain and periodic axes).
    pub fn grid_spec(&self) -> &GridSpec<D> {
        self.method.get().grid_spec()
    }

    /// Pressure of every particle in the current order (Pa).
    pub fn pressures(&self) -> Vec<Real> {
        self.method.get().pressures(&self.particles)
    }

    /// Largest stable time step of the fluid alone (s).
    pub fn dt_limit(&self) -> f64 {
        self.method.get().dt_limit(&self.particles)
    }

    /// Evaluates the forces of the initial state ([`FluidMethod::prepare`]).
    pub fn prepare(
        &mut self,
        dt: f64,
        external: &mut dyn ExternalForces<D>,
        timers: &mut StageTimers,
    ) {
        let method = self.method.get_mut();
        method.prepare(&mut self.particles, dt as Real, external, timers);
    }

    /// Advances the fluid by `dt` (s) ([`FluidMethod::step`]).
    pub fn step(
        &mut self,
        dt: f64,
        external: &mut dyn ExternalForces<D>,
        timers: &mut StageTimers,
    ) {
        self.method
            .get_mut()
            .step(&mut self.particles, dt, external, timers);
    }
}
