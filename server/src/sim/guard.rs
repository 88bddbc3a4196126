//! The divergence guard: what a world can check cheaply after every step
//! to tell a run that has gone wrong from one that is merely violent, so
//! that the tools and the daemon stop it with a reason instead of
//! writing, or serving, nonsense (or never ending).
//!
//! Checked every step, in one parallel pass over the fluid: every
//! particle's position, velocity and density finite; no particle faster
//! than the method's speed bound (for WCSPH the sound speed `c_s` of
//! eq. (8): beyond it the weakly compressible model no longer holds, and
//! the explicit step has lost stability); and the next time step not below
//! `solver.dt_min` (a step collapsing towards zero is how an unstable run
//! that slows itself down would otherwise never end).

use rayon::prelude::*;

use super::{Real, VecD};

/// Which bound set the time step (see [`Divergence::StepCollapsed`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StepBound {
    /// The fluid method's own limit (CFL on the signal speed, forces).
    Fluid,
    /// The penalty contacts of walls, probes and body surfaces.
    Contact,
    /// The boundary particles' repulsion at its stiffest pair.
    BoundaryParticles,
    /// A deformable body's contact with the walls.
    BodyWall,
    /// `solver.dt_max`.
    Maximum,
}

impl StepBound {
    /// The scene keys that govern this bound.
    pub fn keys(self) -> &'static str {
        match self {
            StepBound::Fluid => {
                "solver.cfl, solver.sound_speed, solver.alpha, solver.beta, fluid.spacing"
            }
            StepBound::Contact => "walls.*.k_s, probe.material.k_s, bodies.*.material.k_s",
            StepBound::BoundaryParticles => {
                "the particle walls' repulsion: solver.sound_speed, fluid.spacing"
            }
            StepBound::BodyWall => "bodies.*.material.k_s, bodies.*.vertex mass (bodies.*.density)",
            StepBound::Maximum => "solver.dt_max",
        }
    }
}

/// Why a run was stopped.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Divergence {
    /// A particle's state is not a finite number.
    #[error(
        "diverged at t = {time:.6} s (step {step}): fluid particle {particle} has a non-finite \
         {quantity}; governed by solver.cfl, solver.dt_max and the stiffness of what it touched"
    )]
    NonFinite {
        /// Simulated time (s).
        time: f64,
        /// Steps taken.
        step: u64,
        /// Index of the particle (in the fluid's current order).
        particle: usize,
        /// `position`, `velocity` or `density`.
        quantity: &'static str,
    },
    /// A particle moves faster than the method's speed bound.
    #[error(
        "diverged at t = {time:.6} s (step {step}): fluid particle {particle} at \
         ({x:.4}, {y:.4}, {z:.4}) m moves at {speed:.4e} m/s, above the bound {limit:.4e} m/s \
         (the sound speed of eq. 8: the weakly compressible model no longer holds); governed by \
         solver.cfl, solver.sound_speed, solver.alpha, solver.beta",
        x = position[0], y = position[1], z = position[2]
    )]
    Runaway {
        /// Simulated time (s).
        time: f64,
        /// Steps taken.
        step: u64,
        /// Index of the particle.
        particle: usize,
        /// Where it is (m; z = 0 in 2D).
        position: [f64; 3],
        /// Its speed (m/s).
        speed: f64,
        /// The bound (m/s).
        limit: f64,
    },
    /// The next time step fell below `solver.dt_min`.
    #[error(
        "diverged at t = {time:.6} s (step {step}): the time step collapsed to {dt:.3e} s, below \
         solver.dt_min = {dt_min:.3e} s, set by the {bound:?} bound; governed by {keys}",
        keys = bound.keys()
    )]
    StepCollapsed {
        /// Simulated time (s).
        time: f64,
        /// Steps taken.
        step: u64,
        /// The step (s).
        dt: f64,
        /// `solver.dt_min` (s).
        dt_min: f64,
        /// What set it.
        bound: StepBound,
    },
}

/// The first particle (lowest index) whose state is not finite, or that is
/// faster than `speed_limit` while `inside` its domain (a particle that left
/// the domain falls freely and is not held to the bound): its index, the
/// non-finite quantity (or `None` for a runaway) and its speed.
pub fn first_offender<const D: usize>(
    positions: &[VecD<D>],
    velocities: &[VecD<D>],
    densities: &[Real],
    speed_limit: Option<Real>,
    inside: impl Fn(&VecD<D>) -> bool + Sync,
) -> Option<(usize, Option<&'static str>, Real)> {
    let limit2 = speed_limit.map_or(Real::INFINITY, |v| v * v);
    (0..positions.len())
        .into_par_iter()
        .with_min_len(4096)
        .find_first(|&i| {
            let v2 = velocities[i].norm_squared();
            let finite = positions[i].iter().all(|x| x.is_finite())
                && v2.is_finite()
                && densities[i].is_finite();
            !finite || (v2 > limit2 && inside(&positions[i]))
        })
        .map(|i| {
            let quantity = if !positions[i].iter().all(|x| x.is_finite()) {
                Some("position")
            } else if !velocities[i].norm_squared().is_finite() {
                Some("velocity")
            } else if !densities[i].is_finite() {
                Some("density")
            } else {
                None
            };
            (i, quantity, velocities[i].norm())
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_non_finite_or_runaway_particle_is_found() {
        let mut x = vec![VecD::<2>::new(0.0, 0.0); 10_000];
        let mut v = vec![VecD::<2>::new(1.0, 0.0); 10_000];
        let mut rho = vec![1000.0; 10_000];
        let everywhere = |_: &VecD<2>| true;
        let below_one = |x: &VecD<2>| x.y < 1.0;
        assert_eq!(first_offender(&x, &v, &rho, Some(10.0), everywhere), None);
        v[7000] = VecD::<2>::new(20.0, 0.0);
        v[8000] = VecD::<2>::new(30.0, 0.0);
        assert_eq!(
            first_offender(&x, &v, &rho, Some(10.0), everywhere),
            Some((7000, None, 20.0))
        );
        // Outside the domain a fast particle is not held to the bound.
        x[7000].y = 2.0;
        assert_eq!(
            first_offender(&x, &v, &rho, Some(10.0), below_one),
            Some((8000, None, 30.0))
        );
        // No bound: only non-finite values count.
        assert_eq!(first_offender(&x, &v, &rho, None, everywhere), None);
        rho[6000] = Real::NAN;
        assert_eq!(
            first_offender(&x, &v, &rho, Some(10.0), below_one),
            Some((6000, Some("density"), 1.0))
        );
        v[5000] = VecD::<2>::new(Real::INFINITY, 0.0);
        x[5000].y = 5.0;
        assert_eq!(
            first_offender(&x, &v, &rho, None, below_one).map(|o| (o.0, o.1)),
            Some((5000, Some("velocity")))
        );
    }
}
