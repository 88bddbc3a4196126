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
//!
//! Also checked every step: no fluid particle inside a closed deformable
//! body, or behind a compliant wall's surface, deeper than the
//! [`SEARCH_DISTANCE_FACTOR`] contact distances within which the contact
//! law still finds it and pushes it out (a particle deeper than that has
//! been lost by the contact for good). The test ([`first_behind`]) costs
//! one bounding-box test per particle and surface, and a closest-point
//! query only for the particles inside a body's box or within reach of a
//! wall; a particle moves less than a contact distance per step (the
//! advection limit of the step), so a particle tunnelling through a wall
//! is caught in the band behind it.

use rayon::prelude::*;

use super::boundary::compliant::SEARCH_DISTANCE_FACTOR;
use super::boundary::geometry::Surface;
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
    /// A particle is inside a closed deformable body, deeper than its
    /// surface's contact still reaches.
    #[error(
        "diverged at t = {time:.6} s (step {step}): fluid particle {particle} at \
         ({x:.4}, {y:.4}, {z:.4}) m is {depth:.3e} m inside body `{body}` (bodies.{index}), beyond \
         the {tolerance:.3e} m from which its surface's contact pushes a particle out; governed by \
         bodies.{index}.k_s, bodies.{index}.contact_distance, bodies.{index}.bending_stiffness, \
         solver.dt_max",
        x = position[0], y = position[1], z = position[2]
    )]
    InsideBody {
        /// Simulated time (s).
        time: f64,
        /// Steps taken.
        step: u64,
        /// Index of the particle.
        particle: usize,
        /// Where it is (m).
        position: [f64; 3],
        /// The body's name.
        body: String,
        /// Index of the body in the scene's `[[bodies]]`.
        index: usize,
        /// Depth behind the body's surface (m).
        depth: f64,
        /// The depth allowed ([`penetration_tolerance`]) (m).
        tolerance: f64,
    },
    /// A particle is behind a compliant wall's surface, deeper than the
    /// wall's contact still reaches.
    #[error(
        "diverged at t = {time:.6} s (step {step}): fluid particle {particle} at \
         ({x:.4}, {y:.4}, {z:.4}) m is {depth:.3e} m behind wall `{wall}` (walls.{index}), beyond \
         the {tolerance:.3e} m from which its contact pushes a particle out; governed by \
         walls.{index}.k_s, walls.{index}.contact_distance, solver.dt_max, solver.cfl",
        x = position[0], y = position[1], z = position[2]
    )]
    BehindWall {
        /// Simulated time (s).
        time: f64,
        /// Steps taken.
        step: u64,
        /// Index of the particle.
        particle: usize,
        /// Where it is (m; z = 0 in 2D).
        position: [f64; 3],
        /// The wall's name.
        wall: String,
        /// Index of the wall in the scene's `[[walls]]`.
        index: usize,
        /// Depth behind the wall's surface (m).
        depth: f64,
        /// The depth allowed ([`penetration_tolerance`]) (m).
        tolerance: f64,
    },
}

/// A position as the 3 coordinates an error names (m; z = 0 in 2D).
pub fn position_3d<const D: usize>(x: &VecD<D>) -> [f64; 3] {
    std::array::from_fn(|k| if k < D { f64::from(x[k]) } else { 0.0 })
}

/// How deep (m) behind a surface of contact distance `contact_distance` a
/// particle may be before the guard stops the run: the depth down to which
/// the contact law still finds it ([`SEARCH_DISTANCE_FACTOR`] contact
/// distances).
pub fn penetration_tolerance(contact_distance: Real) -> Real {
    SEARCH_DISTANCE_FACTOR * contact_distance
}

/// The first particle (lowest index) more than `depth` (m) behind
/// `surface`: seen by the surface at `seen(x)` (its periodic image; `None`
/// skips it, the cheap filter such as a body's bounding box), with its
/// closest point within `reach` (m) at a signed distance below `−depth`
/// (the surface's pseudo-normals), and `confirm` holding there (the exact
/// test on the few found, such as a body's winding number). Returns its
/// index and its depth behind the surface (m).
pub fn first_behind<const D: usize>(
    positions: &[VecD<D>],
    surface: &dyn Surface<D>,
    depth: Real,
    reach: Real,
    seen: impl Fn(&VecD<D>) -> Option<VecD<D>> + Sync,
    confirm: impl Fn(&VecD<D>) -> bool + Sync,
) -> Option<(usize, Real)> {
    (0..positions.len())
        .into_par_iter()
        .with_min_len(4096)
        .filter_map(|i| {
            let x = seen(&positions[i])?;
            let hit = surface.closest(x, reach)?;
            (hit.distance < -depth && confirm(&x)).then_some((i, -hit.distance))
        })
        .min_by_key(|&(i, _)| i)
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
