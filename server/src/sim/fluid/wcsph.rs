//! The paper's weakly compressible SPH (eqs. 4-9) as a [`FluidMethod`]:
//! kick-drift-kick leapfrog with one force evaluation per step and the
//! adaptive time step.
//!
//! **Integrator**: with `a_n`, `(dρ/dt)_n` from the previous evaluation:
//! `v ← v + a_n dt/2`, `ρ ← ρ + (dρ/dt)_n dt/2`, `r ← r + v dt`; then the
//! forces are evaluated at the new positions with the predicted
//! `v* = v + a_n dt/2`, `ρ* = ρ + (dρ/dt)_n dt/2` (velocity-dependent
//! viscosity needs a velocity at the end of the step), and the second half
//! kick `v ← v + a_{n+1} dt/2`, `ρ ← ρ + (dρ/dt)_{n+1} dt/2` completes it.
//!
//! **Time step**: the smallest of the force, signal and viscous-diffusion
//! limits of [`super::time_step`] (the signal speed counts both terms of
//! eq. 7), from the last evaluation (external forces included); the world
//! bounds it further by every other effect's limit.

use super::interaction::{self, Derived, InteractionStats, PairScratch};
use super::method::{ExternalForces, FluidMethod};
use super::particles::{FluidParticles, Scratch};
use super::time_step::{StepInputs, StepLimits};
use crate::sim::eos::Tait;
use crate::sim::grid::{CellGrid, GridSpec};
use crate::sim::kernel::CubicSpline;
use crate::sim::timers::{Stage, StageTimers};
use crate::sim::{Real, VecD};
use rayon::prelude::*;
use serde::Deserialize;

/// The fluid's time integration, the scene's `solver.method`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MethodKind {
    /// The paper's weakly compressible SPH (eqs. 4-9), this module.
    #[default]
    Wcsph,
    /// Divergence-free SPH, an implicit pressure solver
    /// ([`crate::sim::dfsph`]).
    Dfsph,
}

/// Parameters of the SPH fluid and its integrator: the scene's `[solver]`
/// section. The keys after `sound_speed` are the implicit method's.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SphParameters {
    /// The time integration. Default `wcsph`, the paper's.
    pub method: MethodKind,
    /// Smoothing length over particle spacing, `h / Δx` (paper's `h`, half the
    /// support). Default 1.3.
    pub h_over_spacing: Real,
    /// Artificial viscosity `α` of eq. (7); the paper quotes 0.01-0.1. Default 0.1.
    /// A WCSPH scene needs `α ≥ 3.5·cfl³` (`scene/solver.rs`), so not 0.
    pub alpha: Real,
    /// Artificial viscosity `β` of eq. (7); 0 in the paper. Default 0.
    pub beta: Real,
    /// Exponent `γ` of eq. (8). Default 7.
    pub gamma: Real,
    /// Courant number of the adaptive time step. Default 0.2. A WCSPH
    /// scene is refused above `(α/3.5)^(1/3)` (0.306 at α = 0.1), where the
    /// leapfrog amplifies sound waves faster than `α` damps them
    /// (`scene/solver.rs`).
    pub cfl: Real,
    /// Upper bound on the time step (s). Default 1e-3.
    pub dt_max: f64,
    /// Smallest time step a scene may need (s): a scene whose walls, probe,
    /// body force or sound speed would force a step below it is rejected
    /// at load time, naming the limit and the value that would hold.
    /// Default 1e-6.
    pub dt_min: f64,
    /// Neighbour-grid cells per kernel support: 1 is the paper's grid of cell
    /// size `2h`, 2 halves the cells (fewer candidate pairs). Default 2.
    pub grid_reach: i32,
    /// Sound speed at rest (m/s); when absent, the rule under eq. (9):
    /// `c_s = 10·sqrt(2 g H)`.
    pub sound_speed: Option<Real>,
    /// DFSPH: mean density error at which the constant-density solve stops,
    /// as a fraction of `ρ0`. Default 1e-3 (0.1 %).
    pub density_tolerance: Real,
    /// DFSPH: mean compressive density rate at which the divergence-free
    /// solve stops, as a fraction of `ρ0` per step. Default 1e-3.
    pub divergence_tolerance: Real,
    /// DFSPH: most iterations of either solve per step. Default 100.
    pub max_iterations: u32,
    /// DFSPH: relaxation `ω` of the Jacobi update of both solves
    /// (`sim::dfsph::DfsphParameters::relaxation`, which says how to choose
    /// it). Default 0.3.
    pub relaxation: Real,
    /// DFSPH: `"half"` or `"full"` warm start of both solves
    /// (`sim::dfsph::WarmStart`). Default `"half"`.
    pub warm_start: crate::sim::dfsph::WarmStart,
    /// DFSPH: skin of its Verlet neighbour candidates, as a fraction of
    /// the kernel support (`sim::dfsph::DfsphParameters::neighbour_skin`).
    /// Default 0.2.
    pub neighbour_skin: Real,
    /// DFSPH: kinematic viscosity `ν` of its laminar viscosity (m²/s); the
    /// artificial viscosity `α`, `β` is WCSPH's. Default 1e-3.
    pub viscosity: Real,
}

impl Default for SphParameters {
    fn default() -> Self {
        Self {
            h_over_spacing: 1.3,
            alpha: 0.1,
            beta: 0.0,
            gamma: 7.0,
            cfl: 0.2,
            dt_max: 1e-3,
            dt_min: 1e-6,
            grid_reach: 2,
            sound_speed: None,
            method: MethodKind::Wcsph,
            density_tolerance: 1e-3,
            divergence_tolerance: 1e-3,
            max_iterations: 100,
            relaxation: 0.3,
            warm_start: crate::sim::dfsph::WarmStart::Half,
            neighbour_skin: 0.2,
            viscosity: 1e-3,
        }
    }
}

/// The WCSPH method: parameters, equation of state, neighbour grid and the
/// scratch memory of its pipeline.
#[derive(Clone, Debug)]
pub struct Wcsph<const D: usize> {
    /// Solver parameters.
    pub params: SphParameters,
    /// Smoothing kernel, eq. (6).
    pub kernel: CubicSpline<D>,
    /// Equation of state, eq. (8).
    pub eos: Tait,
    grid: CellGrid<D>,
    derived: Derived<D>,
    scratch: Scratch<D>,
    pairs: PairScratch<D>,
    stats: InteractionStats,
}

impl<const D: usize> Wcsph<D> {
    /// The method for a fluid in the neighbour grid `spec`.
    pub fn new(
        params: SphParameters,
        kernel: CubicSpline<D>,
        eos: Tait,
        spec: GridSpec<D>,
    ) -> Self {
        Self {
            params,
            kernel,
            eos,
            grid: CellGrid::new(spec),
            derived: Derived::default(),
            scratch: Scratch::default(),
            pairs: PairScratch::default(),
            stats: InteractionStats::default(),
        }
    }

    /// The force, signal and viscous-diffusion limits of the next step
    /// ([`super::time_step`]) from the last evaluation.
    pub fn step_limits(&self, particles: &FluidParticles<D>) -> StepLimits {
        let largest = |v: &[VecD<D>]| {
            v.par_iter()
                .map(|x| x.norm_squared())
                .reduce(|| 0.0, Real::max)
                .sqrt()
        };
        let (a_max, v_max) = (
            largest(&particles.accelerations),
            largest(&particles.velocities),
        );
        StepLimits::new::<D>(&self.step_inputs(), &self.stats, a_max, v_max)
    }

    /// The step limits of the fluid at rest (sound speed `c_s`, nothing
    /// approaching, no acceleration): what the scene validator holds
    /// against `solver.dt_min`.
    pub fn rest_step_limits(&self) -> StepLimits {
        let rest = InteractionStats {
            max_sound_speed: self.eos.sound_speed_at_rest(),
            max_approach_speed: 0.0,
        };
        StepLimits::new::<D>(&self.step_inputs(), &rest, 0.0, 0.0)
    }

    fn step_inputs(&self) -> StepInputs {
        StepInputs {
            h: self.kernel.h(),
            spacing: self.kernel.h() / self.params.h_over_spacing,
            cfl: self.params.cfl,
            alpha: self.params.alpha,
            beta: self.params.beta,
            sound_speed_at_rest: self.eos.sound_speed_at_rest(),
        }
    }

    /// Neighbours (counting sort and reorder), then the accelerations of
    /// eq. (4) and the density rate of eq. (5) at the current positions with
    /// velocities and densities predicted `half_dt` ahead, then the external
    /// forces at the same state; `dt` (s) is the step they act over.
    fn evaluate(
        &mut self,
        particles: &mut FluidParticles<D>,
        half_dt: Real,
        dt: Real,
        external: &mut dyn ExternalForces<D>,
        timers: &mut StageTimers,
    ) {
        timers.time(Stage::Neighbours, || {
            self.grid.rebuild(&particles.positions);
            particles.reorder(self.grid.order(), &mut self.scratch);
        });
        timers.time(Stage::FluidForces, || {
            interaction::predict(&self.eos, particles, half_dt, &mut self.derived);
            self.stats = interaction::interact(
                &self.grid,
                &self.kernel,
                &self.params,
                particles.mass,
                &particles.positions,
                &self.derived,
                &mut self.pairs,
                &mut particles.accelerations,
                &mut particles.density_rates,
            );
        });
        external.add(
            &particles.positions,
            &self.derived.velocity,
            particles.mass,
            dt,
            &mut particles.accelerations,
        );
    }
}

/// Half kick of the leapfrog: `v ← v + a·half_dt`, `ρ ← ρ + dρ/dt·half_dt`.
fn kick<const D: usize>(p: &mut FluidParticles<D>, half_dt: Real) {
    p.velocities
        .par_iter_mut()
        .zip(p.accelerations.par_iter())
        .with_min_len(4096)
        .for_each(|(v, a)| *v += a * half_dt);
    p.densities
        .par_iter_mut()
        .zip(p.density_rates.par_iter())
        .with_min_len(4096)
        .for_each(|(rho, drho)| *rho += drho * half_dt);
}

/// Drift: `r ← r + v·dt`, wrapped into the periodic axes of `spec`.
fn drift<const D: usize>(p: &mut FluidParticles<D>, dt: Real, spec: &GridSpec<D>) {
    p.positions
        .par_iter_mut()
        .zip(p.velocities.par_iter())
        .with_min_len(4096)
        .for_each(|(x, v)| {
            *x += *v * dt;
            spec.wrap(x);
        });
}

impl<const D: usize> FluidMethod<D> for Wcsph<D> {
    fn name(&self) -> &'static str {
        "wcsph"
    }

    fn kernel(&self) -> &CubicSpline<D> {
        &self.kernel
    }

    fn grid_spec(&self) -> &GridSpec<D> {
        self.grid.spec()
    }

    fn prepare(
        &mut self,
        particles: &mut FluidParticles<D>,
        dt: Real,
        external: &mut dyn ExternalForces<D>,
        timers: &mut StageTimers,
    ) {
        self.evaluate(particles, 0.0, dt, external, timers);
    }

    fn step(
        &mut self,
        particles: &mut FluidParticles<D>,
        dt: f64,
        external: &mut dyn ExternalForces<D>,
        timers: &mut StageTimers,
    ) {
        let half = 0.5 * dt as Real;
        let spec = *self.grid.spec();
        timers.time(Stage::Integrate, || {
            kick(particles, half);
            drift(particles, dt as Real, &spec);
        });
        self.evaluate(particles, half, dt as Real, external, timers);
        timers.time(Stage::Integrate, || kick(particles, half));
    }

    fn dt_limit(&self, particles: &FluidParticles<D>) -> f64 {
        f64::from(self.step_limits(particles).dt())
    }

    /// The sound speed `c_s` of eq. (8): a weakly compressible fluid is
    /// only weakly compressed while its particles stay well below it.
    fn speed_limit(&self) -> Option<Real> {
        Some(self.eos.sound_speed_at_rest())
    }

    /// Pressure by eq. (8) of the current densities.
    fn pressures(&self, particles: &FluidParticles<D>) -> Vec<Real> {
        particles
            .densities
            .iter()
            .map(|&rho| self.eos.pressure(rho))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 12 × 12 block of water at 1 cm spacing with a shear and a
    /// compression in its velocity field, advanced by the method alone.
    fn stirred_block() -> (Wcsph<2>, FluidParticles<2>) {
        let dx = 0.01;
        let params = SphParameters::default();
        let kernel = CubicSpline::<2>::new(params.h_over_spacing * dx);
        let eos = Tait::from_sound_speed(1000.0, params.gamma, 10.0);
        let spec = GridSpec::new(
            VecD::<2>::repeat(-0.1),
            VecD::<2>::repeat(0.22),
            kernel.support(),
            [false, false],
            params.grid_reach,
        );
        let mut particles = FluidParticles::<2> {
            mass: 1000.0 * dx * dx,
            ..Default::default()
        };
        for i in 0..144 {
            let x = VecD::<2>::new((i % 12) as Real + 0.5, (i / 12) as Real + 0.5) * dx;
            particles.push(x, 1000.0);
        }
        for (v, x) in particles.velocities.iter_mut().zip(&particles.positions) {
            *v = VecD::<2>::new(3.0 * x.y, -2.0 * x.x + 0.1);
        }
        (Wcsph::new(params, kernel, eos, spec), particles)
    }

    /// Without external forces the pressure and viscosity terms of eq. (4)
    /// act pair by pair with opposite signs, and both half kicks use the
    /// same accelerations for every particle, so `Σ m v` is conserved to
    /// f32 rounding through the leapfrog while the block deforms.
    #[test]
    fn leapfrog_conserves_momentum_without_external_forces() {
        let (mut method, mut p) = stirred_block();
        let mut timers = StageTimers::default();
        let dt = 1e-4;
        method.prepare(&mut p, dt as Real, &mut (), &mut timers);
        let start = p.momentum();
        let scale: Real = p.velocities.iter().map(|v| v.norm() * p.mass).sum();
        let mut moved: Real = 0.0;
        for _ in 0..200 {
            method.step(&mut p, dt, &mut (), &mut timers);
        }
        for (id, x) in p.ids.iter().zip(&p.positions) {
            let i = *id as usize;
            let x0 = VecD::<2>::new((i % 12) as Real + 0.5, (i / 12) as Real + 0.5) * 0.01;
            moved = moved.max((x - x0).norm());
        }
        let drift = (p.momentum() - start).norm();
        assert!(moved > 0.001, "the block deformed: {moved} m");
        assert!(
            drift < 1e-5 * scale,
            "momentum drift {drift:e} of {scale:e}"
        );
        assert!(method.dt_limit(&p) > 0.0 && method.dt_limit(&p).is_finite());
    }
}
