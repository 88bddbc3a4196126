//! DFSPH behind the fluid-method seam ([`FluidMethod`]): the world's other
//! effects reach it as the non-pressure accelerations of each step, and its
//! boundary particles' loads are the walls' forces.

use super::Dfsph;
use super::boundary::StaticBoundary;
use crate::sim::fluid::{ExternalForces, FluidMethod, FluidParticles, PressureSolve, SolidPose};
use crate::sim::grid::GridSpec;
use crate::sim::kernel::CubicSpline;
use crate::sim::timers::{Stage, StageTimers};
use crate::sim::{Real, VecD};
use std::time::Instant;

/// Layers of boundary particles a wall gets, at the fluid spacing.
pub const BOUNDARY_LAYERS: usize = 2;

/// The largest smoothing ratio `h/Δx` at which [`BOUNDARY_LAYERS`] layers
/// at [`BOUNDARY_GAP`] hold a fluid at rest near `ρ0`. Beyond it the
/// support (`2h`) reaches past the layers, whose Akinci volumes then
/// overcount: a resting lattice beside a wall sums (measured, the 2D dam
/// break at 5 mm and the 3D tank at 1.25 cm) 999.9 and 997.3 kg/m³ at 1.3,
/// 1017.6 and 1006.4 at 1.4, 1052.9 and 1049.3 at 1.5, 1225 and 1272 at 2,
/// and its first five steps throw particles at 3.5, 35 and 2,170 m/s (2D;
/// 0.05 m/s at 1.3).
pub const BOUNDARY_MAX_H_OVER_SPACING: Real = 1.3;

/// Distance (in fluid spacings) from the fluid's first layer to the first
/// boundary layer. Akinci volumes `V_k = 1/Σ_l W_kl` overcount in layered
/// walls (each wall particle about 1.3 Δx^D at h = 1.3 Δx), so the
/// lattice's own gap of one spacing sums 7 % over `ρ0` at the wall and the
/// first step throws the fluid off it; at 1.15 spacings a fluid at rest
/// sums 994.5 kg/m³ (2D) and 987.6 kg/m³ (3D) against 1000.
pub const BOUNDARY_GAP: Real = 1.15;

impl<const D: usize> Dfsph<D> {
    /// Replaces the static boundary with particles at `positions`, each on
    /// wall `wall[k] < wall_count` (their Akinci volumes computed here).
    pub fn set_boundary(&mut self, positions: Vec<VecD<D>>, wall: Vec<u16>, wall_count: usize) {
        assert!(
            wall.iter().all(|&w| (w as usize) < wall_count),
            "boundary wall index out of range"
        );
        let spec = *self.grid.spec();
        self.boundary = StaticBoundary::new(positions, wall, &self.kernel, spec);
        self.wall_forces = vec![VecD::<D>::zeros(); wall_count];
        // The boundary candidates of the last search are of the old walls.
        self.searched_at.clear();
    }
}

/// The external forces of a step, timed apart so that the method's own
/// stage does not count them twice (they time themselves).
struct Timed<'a, const D: usize> {
    inner: &'a mut dyn ExternalForces<D>,
    seconds: f64,
}

impl<const D: usize> ExternalForces<D> for Timed<'_, D> {
    fn add(
        &mut self,
        positions: &[VecD<D>],
        velocities: &[VecD<D>],
        mass: Real,
        dt: Real,
        accelerations: &mut [VecD<D>],
    ) {
        let t = Instant::now();
        self.inner
            .add(positions, velocities, mass, dt, accelerations);
        self.seconds += t.elapsed().as_secs_f64();
    }
}

impl<const D: usize> FluidMethod<D> for Dfsph<D> {
    fn name(&self) -> &'static str {
        "dfsph"
    }

    fn kernel(&self) -> &CubicSpline<D> {
        &self.kernel
    }

    fn grid_spec(&self) -> &GridSpec<D> {
        &self.spec
    }

    /// Neighbours, densities and factors of the start, and one evaluation of
    /// the external forces so the walls and probes report their reactions
    /// before the first step.
    fn prepare(
        &mut self,
        particles: &mut FluidParticles<D>,
        dt: Real,
        external: &mut dyn ExternalForces<D>,
        timers: &mut StageTimers,
    ) {
        timers.time(Stage::PressureSolve, || self.prepare(particles));
        particles.accelerations.fill(VecD::<D>::zeros());
        external.add(
            &particles.positions,
            &particles.velocities,
            particles.mass,
            dt,
            &mut particles.accelerations,
        );
    }

    fn step(
        &mut self,
        particles: &mut FluidParticles<D>,
        dt: f64,
        external: &mut dyn ExternalForces<D>,
        timers: &mut StageTimers,
    ) {
        let start = Instant::now();
        let mut timed = Timed {
            inner: external,
            seconds: 0.0,
        };
        self.step(particles, dt as Real, &mut timed);
        let own = start.elapsed().as_secs_f64() - timed.seconds;
        timers.record(Stage::PressureSolve, own);
    }

    fn dt_limit(&self, particles: &FluidParticles<D>) -> f64 {
        self.dt_limit(particles)
    }

    fn pressures(&self, particles: &FluidParticles<D>) -> Vec<Real> {
        self.pressures(particles)
    }

    fn pressure_solve(&self) -> Option<PressureSolve> {
        let s = self.last_step();
        Some(PressureSolve {
            divergence_iterations: s.divergence_iterations,
            density_iterations: s.density_iterations,
            mean_density_error: s.mean_density_error,
            max_density_error: s.max_density_error,
        })
    }

    fn boundary_particles(&self) -> usize {
        self.boundary().len()
    }

    fn add_wall_forces(&self, forces: &mut [VecD<D>]) {
        for (total, f) in forces.iter_mut().zip(self.wall_forces()) {
            *total += f;
        }
    }

    fn set_solid_pose(&mut self, solid: usize, pose: SolidPose<D>) {
        self.set_solid_pose(solid, pose);
    }

    fn solid_forces(&self) -> &[VecD<D>] {
        self.solid_forces()
    }
}
