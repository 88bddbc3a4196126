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
//!
//! Also summed in the same pass, with the bodies' few vertices added after
//! it: the world's energy account ([`EnergyAccount`]). The energy
//! `E = K + Φ + U` is the kinetic energy of fluid particles and body
//! vertices, their potential `Φ = −Σ m g·x` in the uniform body
//! acceleration `g` (gravity plus body force; along a periodic axis, where
//! a particle wraps, the body force's power `Σ m g·v` is counted as work put
//! in instead), and the stored energy `U`: the Tait internal energy of a
//! weakly compressible fluid ([`Tait::internal_energy`]) and the bodies'
//! springs, gas and bending. The semi-discrete equations conserve it;
//! artificial viscosity, contact damping and friction only remove energy,
//! and the penalty contacts only store it (their springs are not counted,
//! so the account under-states `E` by what they hold). So
//! `E(t) − E(0) − W(t)`, with `W` the work put in by the probes and the
//! moving walls (their power `−F·v` on what they touch, the force being the
//! one they feel, where it is positive: what they take out, as from a
//! penalty spring compressed at the start, is not credited) and the periodic body force, stays below the integrator's
//! error; the guard stops the run ([`Divergence::EnergyGrowth`]) when it
//! exceeds [`ENERGY_TOLERANCE`] of the scene's energy scale `E(0) − Φ_min +
//! |W|` (`Φ_min`: every mass at the domain's lowest point).

use rayon::prelude::*;

use super::boundary::compliant::SEARCH_DISTANCE_FACTOR;
use super::boundary::geometry::Surface;
use super::eos::Tait;
use super::{Real, VecD};

/// Share of the energy scale by which `E − E(0) − W` may exceed zero before
/// the guard stops the run ([`EnergyAccount`]). Measured on every shipped
/// scene and the tests' scenes (README, "Stability guards at run time"):
/// the largest share a healthy run reached is listed there, against which
/// this leaves a margin.
pub const ENERGY_TOLERANCE: f64 = 0.1;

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
    /// The world's energy rose beyond the work put in by more than
    /// [`ENERGY_TOLERANCE`] of its scale ([`EnergyAccount`]).
    #[error(
        "diverged at t = {time:.6} s (step {step}): the energy K + Φ + U = {energy:.4e} J rose \
         above its budget E(0) + W + {tolerance} × scale = {budget:.4e} J (E(0) = {initial:.4e} J, \
         work put in W = {work:.4e} J, scale {scale:.4e} J): kinetic energy {fluid_kinetic:.4e} J \
         in the fluid, {body_kinetic:.4e} J in the bodies; created by a contact, friction or \
         the step, governed by walls.*.k_s, walls.*.b_s, walls.*.mu_k, bodies.*.k_s, \
         bodies.*.mu_k, bodies.*.edge_stiffness, solver.cfl, solver.dt_max",
        tolerance = ENERGY_TOLERANCE
    )]
    EnergyGrowth {
        /// Simulated time (s).
        time: f64,
        /// Steps taken.
        step: u64,
        /// `E = K + Φ + U` (J; J/m in 2D).
        energy: f64,
        /// `E(0)` (J).
        initial: f64,
        /// Work put in so far, `W` (J).
        work: f64,
        /// The account's scale (J).
        scale: f64,
        /// `E(0) + W + ENERGY_TOLERANCE·scale`, which `energy` exceeds (J).
        budget: f64,
        /// Kinetic energy of the fluid (J).
        fluid_kinetic: f64,
        /// Kinetic energy of the bodies' vertices (J).
        body_kinetic: f64,
    },
}

/// The energy account of a run ([`Divergence::EnergyGrowth`], module docs):
/// the energy at its start, the scale its excess is measured against, and
/// the work put in since.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnergyAccount {
    /// `E(0)` (J; J/m in 2D).
    pub initial: f64,
    /// `E(0) − Φ_min`: the energy the world holds above every mass at the
    /// domain's lowest point (J).
    pub releasable: f64,
    /// `W`: work put in so far (J).
    pub work: f64,
    /// Input power at the end of the last step (W).
    power: f64,
    /// Largest `(E − E(0) − W) / scale` seen.
    pub peak_excess: f64,
}

impl EnergyAccount {
    /// The account of a run starting with energy `energy` (J), whose masses
    /// all at the domain's lowest point would hold `lowest` (J), with input
    /// power `power` (W).
    pub fn new(energy: f64, lowest: f64, power: f64) -> Self {
        Self {
            initial: energy,
            releasable: (energy - lowest).max(0.0),
            work: 0.0,
            power,
            peak_excess: f64::NEG_INFINITY,
        }
    }

    /// The scale the excess is measured against, `E(0) − Φ_min + |W|` (J).
    pub fn scale(&self) -> f64 {
        self.releasable + self.work.abs()
    }

    /// Books a step of `dt` (s) ending at energy `energy` (J) and input
    /// power `power` (W): the work over it is bounded above by
    /// `dt·max(P_start, P_end)`. Returns the excess `E − E(0) − W` as a
    /// share of [`Self::scale`].
    pub fn book(&mut self, dt: f64, energy: f64, power: f64) -> f64 {
        self.work += dt * self.power.max(power);
        self.power = power;
        let excess = (energy - self.initial - self.work) / self.scale().max(f64::MIN_POSITIVE);
        self.peak_excess = self.peak_excess.max(excess);
        excess
    }
}

/// The fluid's terms of the energy account (module docs), summed in the
/// guard's pass over the particles ([`scan_fluid`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FluidEnergy {
    /// `Σ ½ m v²` (J; J/m in 2D).
    pub kinetic: f64,
    /// `−Σ m g·x` along the non-periodic axes (J).
    pub potential: f64,
    /// `Σ m e(ρ)`, the Tait internal energy (J; zero without an EOS).
    pub internal: f64,
    /// `Σ m g·v` along the periodic axes: the body force's power (W).
    pub drive_power: f64,
}

impl FluidEnergy {
    fn add(self, o: Self) -> Self {
        Self {
            kinetic: self.kinetic + o.kinetic,
            potential: self.potential + o.potential,
            internal: self.internal + o.internal,
            drive_power: self.drive_power + o.drive_power,
        }
    }
}

/// What the fluid's energy terms need: the particle mass (kg), the body
/// acceleration split into its non-periodic part (a potential) and its
/// periodic part (a drive) (m/s²), and the equation of state, if any.
#[derive(Clone, Copy, Debug)]
pub struct EnergyTerms<'a, const D: usize> {
    /// Particle mass (kg).
    pub mass: Real,
    /// `g` along the non-periodic axes, zero along the others (m/s²).
    pub potential_g: VecD<D>,
    /// `g` along the periodic axes, zero along the others (m/s²).
    pub drive_g: VecD<D>,
    /// The weakly compressible fluid's EOS (eq. 8).
    pub eos: Option<&'a Tait>,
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

/// A particle the guard stops the run for: its index, its non-finite
/// quantity (`None`: it is faster than the speed bound) and its speed (m/s).
pub type Offender = (usize, Option<&'static str>, Real);

/// One parallel pass over the fluid: the first particle (lowest index)
/// whose state is not finite, or that is faster than `speed_limit` while
/// `inside` its domain (a particle that left the domain falls freely and is
/// not held to the bound), as its index, the non-finite quantity (or `None`
/// for a runaway) and its speed; and the fluid's energy terms.
pub fn scan_fluid<const D: usize>(
    positions: &[VecD<D>],
    velocities: &[VecD<D>],
    densities: &[Real],
    speed_limit: Option<Real>,
    inside: impl Fn(&VecD<D>) -> bool + Sync,
    terms: &EnergyTerms<'_, D>,
) -> (Option<Offender>, FluidEnergy) {
    let limit2 = speed_limit.map_or(Real::INFINITY, |v| v * v);
    let m = f64::from(terms.mass);
    let (first, energy) = (0..positions.len())
        .into_par_iter()
        .with_min_len(4096)
        .fold(
            || (None::<usize>, FluidEnergy::default()),
            |(first, e), i| {
                let (x, v, rho) = (&positions[i], &velocities[i], densities[i]);
                let v2 = v.norm_squared();
                let finite = x.iter().all(|c| c.is_finite()) && v2.is_finite() && rho.is_finite();
                let offends = !finite || (v2 > limit2 && inside(x));
                let here = FluidEnergy {
                    kinetic: 0.5 * m * f64::from(v2),
                    potential: -m * f64::from(terms.potential_g.dot(x)),
                    internal: terms.eos.map_or(0.0, |eos| m * eos.internal_energy(rho)),
                    drive_power: m * f64::from(terms.drive_g.dot(v)),
                };
                (first.or(offends.then_some(i)), e.add(here))
            },
        )
        .reduce(
            || (None, FluidEnergy::default()),
            |(a, ea), (b, eb)| {
                let first = match (a, b) {
                    (Some(a), Some(b)) => Some(a.min(b)),
                    (a, b) => a.or(b),
                };
                (first, ea.add(eb))
            },
        );
    let offender = first.map(|i| {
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
    });
    (offender, energy)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// No drive, no EOS: the pass over the fluid counts only offenders
    /// (its energy terms are checked in `energy_terms_sum_k_phi_u_and_drive_power`).
    fn first_offender(
        x: &[VecD<2>],
        v: &[VecD<2>],
        rho: &[Real],
        limit: Option<Real>,
        inside: impl Fn(&VecD<2>) -> bool + Sync,
    ) -> Option<Offender> {
        let terms = EnergyTerms {
            mass: 1.0,
            potential_g: VecD::<2>::zeros(),
            drive_g: VecD::<2>::zeros(),
            eos: None,
        };
        scan_fluid(x, v, rho, limit, inside, &terms).0
    }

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

    /// The pass sums `K = Σ ½ m v²`, `Φ = −Σ m g·x` along the non-periodic
    /// axes, `U = Σ m e(ρ)` and the drive power `Σ m g·v` along the
    /// periodic ones, whatever the threads' split (20,000 particles).
    #[test]
    fn energy_terms_sum_k_phi_u_and_drive_power() {
        let n = 20_000;
        let x: Vec<VecD<2>> = (0..n)
            .map(|i| VecD::<2>::new(0.0, i as Real * 1e-4))
            .collect();
        let v = vec![VecD::<2>::new(3.0, 4.0); n];
        let eos = Tait::from_sound_speed(1000.0, 7.0, 20.0);
        let rho = vec![1010.0; n];
        let terms = EnergyTerms {
            mass: 0.5,
            potential_g: VecD::<2>::new(0.0, -10.0),
            drive_g: VecD::<2>::new(2.0, 0.0),
            eos: Some(&eos),
        };
        let (offender, e) = scan_fluid(&x, &v, &rho, None, |_| true, &terms);
        assert_eq!(offender, None);
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-5 * b.abs();
        assert!(close(e.kinetic, n as f64 * 0.5 * 0.5 * 25.0), "{e:?}");
        // Σ m g y = 0.5 · 10 · 1e-4 · Σ i.
        let sum_i = (n * (n - 1) / 2) as f64;
        assert!(close(e.potential, 0.5 * 10.0 * 1e-4 * sum_i), "{e:?}");
        assert!(close(e.drive_power, n as f64 * 0.5 * 2.0 * 3.0), "{e:?}");
        // e(ρ) ≈ c² (δρ/ρ0)² / 2 for a small compression.
        let small = 0.5 * 400.0 * 1e-4;
        assert!(
            (e.internal / (n as f64 * 0.5) - small).abs() < 0.05 * small,
            "{e:?}"
        );
    }

    /// The account books `dt·max(P_start, P_end)` as work and measures the
    /// excess against `E(0) − Φ_min + |W|`.
    #[test]
    fn the_account_books_the_larger_power_of_a_step() {
        let mut account = EnergyAccount::new(10.0, 2.0, 1.0);
        assert_eq!(account.scale(), 8.0);
        // 0.1 s at up to 3 W: W = 0.3 J, E rose by 0.5 J, 0.2 J too much.
        let excess = account.book(0.1, 10.5, 3.0);
        assert!((account.work - 0.3).abs() < 1e-12);
        assert!((excess - 0.2 / 8.3).abs() < 1e-12);
        // Power taken out (a probe held against the flow) counts as negative work.
        account.book(0.1, 10.0, -2.0);
        assert!((account.work - 0.6).abs() < 1e-12);
        account.book(0.1, 10.0, -2.0);
        assert!((account.work - 0.4).abs() < 1e-12);
        assert!(account.peak_excess > 0.02 && account.peak_excess < 0.03);
    }
}
