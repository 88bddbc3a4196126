//! The paper's compliant-surface contact law (section 3.2, eqs. 10-22) and
//! the batch that applies it to every fluid particle near a set of surfaces.
//!
//! A particle at `r` with velocity `v` whose closest point on a surface is
//! `p_c` (unit normal `λ_N` towards the fluid, surface velocity `ṗ_c`) has
//! `x = r − p_c`, `N = λλᵀ` (eqs. 10-12), `ẋ = v − ṗ_c`, `ẋ_N = Nẋ` (eq. 13)
//! and `T = I − N` (eqs. 15-18). It is in contact when its signed normal
//! distance `λ·x` is below the contact distance `d_c` (also when it is
//! behind the surface, `λ·x < 0`). With the deformation `δ = d_c − λ·x`:
//!
//! * normal force, eq. (20) with the contact offset:
//!   `f_d = λ (k_s δ − b_s λ·ẋ)`, set to zero when negative (a surface only
//!   pushes);
//! * Coulomb friction, eq. (22): `f_f = −μ_k |f_d| ẋ_T/|ẋ_T|`, capped so
//!   that within one step it can bring `ẋ_T` to zero but never reverse it
//!   (see [`ContactLaw::contact_force`]).
//!
//! The force returned is the force on the particle; the caller divides by the
//! particle mass for eq. (4) and applies the opposite force to the surface
//! element (section 3.3).

use nalgebra::SMatrix;
use rayon::prelude::*;

use crate::sim::boundary::geometry::Surface;
use crate::sim::{Real, VecD};

/// Fraction of the explicit stability limit `2·sqrt(m_p/k_s)` that
/// [`CompliantMaterial::max_stable_dt`] returns. At 0.25 the contact
/// half-period `π·sqrt(m_p/k_s)` spans at least six steps, so a bounce is
/// resolved, not merely stable.
pub const STABLE_DT_SAFETY: f64 = 0.25;

/// Damping ratio `ζ = b_s / (2·sqrt(k_s m_p))` above which
/// [`CompliantMaterial::check_damping`] warns: the paper asks for
/// `b_s ≪ 2·sqrt(k_s m_p)` (after eq. 20) so the wall does not absorb the
/// impact; at `ζ = 0.5` the restitution has already dropped to 0.16.
pub const DAMPING_RATIO_WARNING: f64 = 0.5;

/// How far, in contact distances, [`apply_contacts`] searches for a
/// surface's closest point: a particle up to `2·d_c` behind the surface
/// (deformation `3·d_c`) is still pushed out; one that got deeper within a
/// single step has left the wall for good.
pub const SEARCH_DISTANCE_FACTOR: Real = 2.0;

/// Material of a compliant wall, as written in a scene's `[[walls]]` entry.
/// In 2D scenes, forces and masses are per metre of depth.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CompliantMaterial {
    /// Surface stiffness `k_s` of eqs. (19)-(20) (N/m). Default `1.0e4`:
    /// a 1 g particle (1 cm spacing water) under 0.5 N (about 5 kPa, half a
    /// metre of water) penetrates 0.05 mm, a tenth of the default contact
    /// distance, and limits the step to 0.16 ms (see [`Self::max_stable_dt`]).
    pub k_s: Real,
    /// Artificial damping `b_s` of eqs. (19)-(20) (N·s/m). Default `0.5`:
    /// damping ratio 0.08 for a 1 g particle (restitution 0.78).
    pub b_s: Real,
    /// Kinetic friction coefficient `μ_k` of eq. (22) (dimensionless).
    /// Default `0.0`: free slip, and friction is not computed.
    pub mu_k: Real,
    /// Contact distance `d_c` (m): a particle feels the wall when its signed
    /// normal distance is below it. Default `None` = half the fluid particle
    /// spacing, the particle's own radius, so that fluid at rest sits half a
    /// spacing from the wall exactly like fluid next to a boundary-particle
    /// wall whose first layer is half a spacing behind the surface.
    pub contact_distance: Option<Real>,
}

impl Default for CompliantMaterial {
    fn default() -> Self {
        Self {
            k_s: 1.0e4,
            b_s: 0.5,
            mu_k: 0.0,
            contact_distance: None,
        }
    }
}

impl CompliantMaterial {
    /// Checks `k_s > 0`, `b_s ≥ 0`, `μ_k ≥ 0` and `d_c > 0` (when given),
    /// all finite; the message names the offending key.
    pub fn validate(&self) -> Result<(), String> {
        let finite = |key: &str, v: Real| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(format!("`{key}` must be finite, got {v}"))
            }
        };
        finite("k_s", self.k_s)?;
        finite("b_s", self.b_s)?;
        finite("mu_k", self.mu_k)?;
        if self.k_s <= 0.0 {
            return Err(format!("`k_s` must be positive, got {}", self.k_s));
        }
        if self.b_s < 0.0 || self.mu_k < 0.0 {
            return Err(format!(
                "`b_s` and `mu_k` must not be negative, got {} and {}",
                self.b_s, self.mu_k
            ));
        }
        match self.contact_distance {
            Some(d) if !(d.is_finite() && d > 0.0) => Err(format!(
                "`contact_distance` must be positive and finite, got {d}"
            )),
            _ => Ok(()),
        }
    }

    /// The contact law for a fluid of the given particle spacing (m), which
    /// sets the contact distance when the scene leaves it out.
    pub fn law(&self, particle_spacing: Real) -> ContactLaw {
        ContactLaw {
            k_s: self.k_s,
            b_s: self.b_s,
            mu_k: self.mu_k,
            contact_distance: self.contact_distance.unwrap_or(0.5 * particle_spacing),
            implicit: false,
        }
    }

    /// Largest time step (s) for which explicit integration of a particle of
    /// mass `particle_mass` (kg) against this wall is stable and resolved:
    /// [`STABLE_DT_SAFETY`] times the smaller of the undamped limit
    /// `2·sqrt(m_p/k_s)` and the damping limit `2·m_p/b_s`.
    /// Infinite for a wall with neither stiffness nor damping.
    pub fn max_stable_dt(&self, particle_mass: f64) -> f64 {
        stable_dt(self.k_s, self.b_s, particle_mass)
    }

    /// Damping ratio `ζ = b_s / (2·sqrt(k_s m_p))` of a particle of mass
    /// `particle_mass` (kg) bouncing on this wall.
    pub fn damping_ratio(&self, particle_mass: f64) -> f64 {
        f64::from(self.b_s) / (2.0 * (f64::from(self.k_s) * particle_mass).sqrt())
    }

    /// A warning when `b_s` is not small against critical damping
    /// `2·sqrt(k_s m_p)`, i.e. when the damping ratio exceeds
    /// [`DAMPING_RATIO_WARNING`] (the paper requires `b_s ≪ 2·sqrt(k_s m_p)`,
    /// after eq. 20); `None` when the damping is acceptable.
    pub fn check_damping(&self, particle_mass: f64) -> Option<String> {
        let zeta = self.damping_ratio(particle_mass);
        (zeta > DAMPING_RATIO_WARNING).then(|| {
            let critical = 2.0 * (f64::from(self.k_s) * particle_mass).sqrt();
            format!(
                "wall damping b_s = {} N·s/m is {:.2} of critical damping 2·sqrt(k_s·m_p) = {:.4} N·s/m \
                 for particles of {:.3e} kg; the paper asks b_s ≪ 2·sqrt(k_s·m_p). \
                 Walls will absorb impacts (restitution {:.3}); lower b_s below {:.4}",
                self.b_s,
                zeta,
                critical,
                particle_mass,
                restitution(zeta),
                DAMPING_RATIO_WARNING * critical,
            )
        })
    }
}

/// [`STABLE_DT_SAFETY`] times the smaller of the explicit limits
/// `2·sqrt(m/k_s)` and `2·m/b_s` for a point of mass `mass` (kg) on a
/// spring-dashpot `k_s` (N/m), `b_s` (N·s/m); infinite without either.
fn stable_dt(k_s: Real, b_s: Real, mass: f64) -> f64 {
    let (k, b) = (f64::from(k_s), f64::from(b_s));
    let spring = if k > 0.0 {
        2.0 * (mass / k).sqrt()
    } else {
        f64::INFINITY
    };
    let damper = if b > 0.0 {
        2.0 * mass / b
    } else {
        f64::INFINITY
    };
    STABLE_DT_SAFETY * spring.min(damper)
}

/// Coefficient of restitution `e = exp(−ζπ/sqrt(1−ζ²))` of a linear damped
/// oscillator with damping ratio `ζ` after one half-period (zero when
/// `ζ ≥ 1`).
pub fn restitution(zeta: f64) -> f64 {
    if zeta >= 1.0 {
        0.0
    } else {
        (-zeta * std::f64::consts::PI / (1.0 - zeta * zeta).sqrt()).exp()
    }
}

/// Normal operator `N = λ_N λ_Nᵀ` of eq. (12), projecting on the unit
/// normal.
#[inline]
pub fn normal_operator<const D: usize>(normal: &VecD<D>) -> SMatrix<Real, D, D> {
    normal * normal.transpose()
}

/// Tangential operator `T = I − N` of eqs. (17)-(18), projecting on the
/// tangent plane (line in 2D).
#[inline]
pub fn tangential_operator<const D: usize>(normal: &VecD<D>) -> SMatrix<Real, D, D> {
    SMatrix::identity() - normal_operator(normal)
}

/// A resolved contact law: the material with its contact distance fixed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactLaw {
    /// Surface stiffness `k_s` (N/m).
    pub k_s: Real,
    /// Artificial damping `b_s` (N·s/m).
    pub b_s: Real,
    /// Kinetic friction coefficient `μ_k`.
    pub mu_k: Real,
    /// Contact distance `d_c` (m).
    pub contact_distance: Real,
    /// Integrate the contact over the caller's step by backward Euler
    /// ([`Self::implicit_contact_force`]) instead of the explicit law: set
    /// for an implicit fluid method, whose step is bounded by the flow speed
    /// and not by the penalty stiffness (`STABLE_DT_SAFETY·2·sqrt(m/k_s)`).
    pub implicit: bool,
}

/// The force a surface exerts on one particle in contact, with its local
/// linearisation for the haptic contact model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactResponse<const D: usize> {
    /// Total contact force on the particle `f_c = f_d + f_f` (N).
    pub force: VecD<D>,
    /// Magnitude of the normal force `|f_d|` (N), eq. (20).
    pub normal_force: Real,
    /// Normal stiffness contribution `k_s N` (N/m): `−∂f_c/∂r` of the normal
    /// part, for the haptic linearisation (friction is not linearised).
    pub stiffness: SMatrix<Real, D, D>,
    /// Normal damping contribution `b_s N` (N·s/m): `−∂f_c/∂v` of the normal
    /// part.
    pub damping: SMatrix<Real, D, D>,
}

impl ContactLaw {
    /// Largest stable and resolved time step (s) for a point of mass `mass`
    /// (kg) against a surface of this law, as
    /// [`CompliantMaterial::max_stable_dt`].
    pub fn max_stable_dt(&self, mass: f64) -> f64 {
        stable_dt(self.k_s, self.b_s, mass)
    }

    /// Contact force on a particle of mass `mass` (kg) at offset
    /// `x = r − p_c` (m) from its closest surface point, where the unit
    /// normal towards the fluid is `normal` (`λ_N`) and the relative velocity
    /// is `ẋ = v − ṗ_c` (m/s); `None` when the particle is out of contact
    /// (`λ·x ≥ d_c`) or the surface would pull (`k_s δ < b_s λ·ẋ`).
    ///
    /// Normal force eq. (20) with the contact offset, `f_d = λ (k_s δ − b_s λ·ẋ)`,
    /// `δ = d_c − λ·x`; friction eq. (22), `f_f = −μ_k |f_d| ẋ_T/|ẋ_T|` with
    /// `ẋ_T = (I − N) ẋ` (eqs. 14-18). Coulomb friction is discontinuous at
    /// `ẋ_T = 0`, so its magnitude is capped at `m |ẋ_T| / dt`: the impulse
    /// over the step `dt` (s) the caller integrates with can stop the
    /// tangential motion but never reverse it, so a particle at rest does
    /// not chatter and a sliding one decelerates at exactly `μ_k |f_d| / m`
    /// until it stops. `dt = 0` disables the cap (pure eq. 22). A particle
    /// with other accelerations over the step goes through [`Self::respond`],
    /// whose cap counts them.
    #[inline]
    pub fn contact_force<const D: usize>(
        &self,
        x: &VecD<D>,
        normal: &VecD<D>,
        relative_velocity: &VecD<D>,
        mass: Real,
        dt: Real,
    ) -> Option<ContactResponse<D>> {
        let push = self.explicit_push(x, normal, relative_velocity)?;
        let held = VecD::<D>::zeros();
        Some(self.response(normal, relative_velocity, &held, push, mass, dt))
    }

    /// The normal push `k_s δ − b_s λ·ẋ` (N) of eq. (20), `None` out of
    /// contact or where it would pull ([`Self::contact_force`]).
    #[inline]
    fn explicit_push<const D: usize>(
        &self,
        x: &VecD<D>,
        normal: &VecD<D>,
        relative_velocity: &VecD<D>,
    ) -> Option<Real> {
        let deformation = self.contact_distance - normal.dot(x);
        let push = self.k_s * deformation - self.b_s * normal.dot(relative_velocity);
        (deformation > 0.0 && push > 0.0).then_some(push)
    }

    /// The contact force on a particle over a step `dt` (s), explicit
    /// ([`Self::contact_force`]) or, when [`Self::implicit`], backward Euler
    /// ([`Self::implicit_contact_force`]), with the particle's other
    /// accelerations over the step `held` (m/s²; the contacts of surfaces
    /// met before this one among them) in the friction cap of either: what
    /// they already take off the sliding speed over the step, friction does
    /// not take again, so it never reverses the motion. A particle pressed
    /// between two frictional surfaces is stopped by both together, not
    /// thrown back by the second after the first has stopped it.
    #[inline]
    pub fn respond<const D: usize>(
        &self,
        x: &VecD<D>,
        normal: &VecD<D>,
        relative_velocity: &VecD<D>,
        held: &VecD<D>,
        mass: Real,
        dt: Real,
    ) -> Option<ContactResponse<D>> {
        let push = if self.implicit {
            self.implicit_push(x, normal, relative_velocity, held, mass, dt)
        } else {
            self.explicit_push(x, normal, relative_velocity)
        }?;
        Some(self.response(normal, relative_velocity, held, push, mass, dt))
    }

    /// Contact force held over a step `dt` (s) too long for the explicit law
    /// ([`Self::max_stable_dt`]): the normal force of eq. (20) evaluated at
    /// the end of the step by backward Euler, as the haptic proxy steps its
    /// coupling spring (`haptics/proxy.rs`): stable for any stiffness. The particle is
    /// integrated by the caller with the semi-implicit Euler step
    /// `v' = v + dt (a + f/m)`, `r' = r + dt v'`, where `a` (`held`, m/s²)
    /// is every other acceleration on it over the step; along the normal
    /// that gives the relative normal speed
    /// `u' = (u + dt a_N + dt k_s δ/m) / (1 + dt b_s/m + dt² k_s/m)` and the
    /// deformation `δ' = δ − dt u'` (`δ = d_c − λ·x`), and the force is
    /// `f_d = λ (k_s δ' − b_s u')`, released (`None`) when it would pull or
    /// the particle ends the step out of contact. A particle at rest on the
    /// surface under `a` is in exact equilibrium whatever `dt`, and the
    /// contact cannot gain energy (backward Euler is dissipative).
    /// Friction is eq. (22) on the tangential velocity, capped as in
    /// [`Self::respond`].
    #[inline]
    pub fn implicit_contact_force<const D: usize>(
        &self,
        x: &VecD<D>,
        normal: &VecD<D>,
        relative_velocity: &VecD<D>,
        held: &VecD<D>,
        mass: Real,
        dt: Real,
    ) -> Option<ContactResponse<D>> {
        let push = self.implicit_push(x, normal, relative_velocity, held, mass, dt)?;
        Some(self.response(normal, relative_velocity, held, push, mass, dt))
    }

    /// The normal push (N) of [`Self::implicit_contact_force`], `None` where
    /// it releases.
    #[inline]
    fn implicit_push<const D: usize>(
        &self,
        x: &VecD<D>,
        normal: &VecD<D>,
        relative_velocity: &VecD<D>,
        held: &VecD<D>,
        mass: Real,
        dt: Real,
    ) -> Option<Real> {
        let deformation = self.contact_distance - normal.dot(x);
        let normal_speed = normal.dot(relative_velocity);
        let (k, b) = (self.k_s / mass, self.b_s / mass);
        let speed_end = (normal_speed + dt * normal.dot(held) + dt * k * deformation)
            / (1.0 + dt * b + dt * dt * k);
        let deformation_end = deformation - dt * speed_end;
        let push = self.k_s * deformation_end - self.b_s * speed_end;
        (deformation_end > 0.0 && push > 0.0).then_some(push)
    }

    /// The response of a normal push `push` (N) along `normal`, with the
    /// Coulomb friction of eq. (22) on the tangential part of
    /// `relative_velocity`, capped at `m max(0, |ẋ_T| + min(0, dt a·t̂)) / dt`
    /// for the particle's other accelerations `a` = `held` over the step
    /// (`t̂ = ẋ_T/|ẋ_T|`): what those accelerations already take off the
    /// sliding speed is not stopped twice (what they add is not counted, so
    /// the cap is never above eq. (22)'s `m |ẋ_T| / dt`), and the
    /// linearisation `k_s N`, `b_s N`.
    #[inline]
    fn response<const D: usize>(
        &self,
        normal: &VecD<D>,
        relative_velocity: &VecD<D>,
        held: &VecD<D>,
        push: Real,
        mass: Real,
        dt: Real,
    ) -> ContactResponse<D> {
        let mut force = normal * push;
        if self.mu_k > 0.0 {
            let tangential = relative_velocity - normal * normal.dot(relative_velocity);
            let speed = tangential.norm();
            if speed > 0.0 {
                let coulomb = self.mu_k * push;
                let stopping = if dt > 0.0 {
                    let slowing = (dt * held.dot(&tangential) / speed).min(0.0);
                    mass * (speed + slowing).max(0.0) / dt
                } else {
                    Real::INFINITY
                };
                force -= tangential * (coulomb.min(stopping) / speed);
            }
        }
        let n = normal_operator(normal);
        ContactResponse {
            force,
            normal_force: push,
            stiffness: n * self.k_s,
            damping: n * self.b_s,
        }
    }
}

/// A surface with the contact law it applies, as handed to [`apply_contacts`].
#[derive(Clone, Copy)]
pub struct ContactSurface<'a, const D: usize> {
    /// The geometry.
    pub surface: &'a dyn Surface<D>,
    /// Its resolved contact law.
    pub law: ContactLaw,
}

/// One active particle-surface contact of a step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact<const D: usize> {
    /// Particle index.
    pub particle: u32,
    /// Index of the surface in the slice given to [`apply_contacts`].
    pub surface: u32,
    /// Element (triangle or segment) of the surface touched.
    pub element: u32,
    /// Barycentric coordinates of the contact point on the element.
    pub barycentric: [Real; 3],
    /// Contact force on the particle (N); the element receives its opposite
    /// (section 3.3).
    pub force: VecD<D>,
    /// Unit normal at the contact, towards the fluid.
    pub normal: VecD<D>,
    /// Contact point on the surface (m).
    pub point: VecD<D>,
}

/// Applies every surface's contact law to every particle (section 3.2):
/// for particle `i` and each surface, the closest point within
/// [`SEARCH_DISTANCE_FACTOR`] times the law's contact distance is found (particles further away cost one
/// bounding-volume test per surface), and `f_c / m_i` is added to
/// `accelerations[i]` (eq. 4). Each particle meets each surface at most once.
///
/// Returns the active contacts ordered by particle, then surface, whatever
/// the thread scheduling, so the caller can return reactions to elements
/// and sum wall loads ([`reaction_totals`]). `dt` (s) is the step the
/// accelerations will be integrated over (friction cap, see
/// [`ContactLaw::contact_force`]). Runs in parallel over particles; no
/// allocation per particle.
///
/// # Panics
/// If the particle slices differ in length.
pub fn apply_contacts<const D: usize>(
    surfaces: &[ContactSurface<'_, D>],
    positions: &[VecD<D>],
    velocities: &[VecD<D>],
    masses: &[Real],
    dt: Real,
    accelerations: &mut [VecD<D>],
) -> Vec<Contact<D>> {
    assert_eq!(positions.len(), velocities.len(), "velocities length");
    assert_eq!(positions.len(), masses.len(), "masses length");
    assert_eq!(positions.len(), accelerations.len(), "accelerations length");
    accelerations
        .par_iter_mut()
        .enumerate()
        .flat_map_iter(|(i, acceleration)| {
            let (r, v, m) = (positions[i], velocities[i], masses[i]);
            surfaces.iter().enumerate().filter_map(move |(s, cs)| {
                let hit = cs
                    .surface
                    .closest(r, SEARCH_DISTANCE_FACTOR * cs.law.contact_distance)?;
                let response = cs.law.respond(
                    &(r - hit.point),
                    &hit.normal,
                    &(v - hit.velocity),
                    acceleration,
                    m,
                    dt,
                )?;
                *acceleration += response.force / m;
                Some(Contact {
                    particle: i as u32,
                    surface: s as u32,
                    element: hit.element,
                    barycentric: hit.barycentric,
                    force: response.force,
                    normal: hit.normal,
                    point: hit.point,
                })
            })
        })
        .collect()
}

/// Load the fluid puts on one surface in a step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceLoad<const D: usize> {
    /// Total force on the surface (N): the opposite of the sum of its
    /// contact forces on particles.
    pub force: VecD<D>,
    /// Total normal force pushing the surface away from the fluid (N),
    /// `Σ f·λ` over its contacts.
    pub normal_force: Real,
    /// Number of contacts.
    pub contacts: usize,
}

impl<const D: usize> SurfaceLoad<D> {
    /// Mean pressure (Pa in 3D, N/m in 2D): normal force over the surface's
    /// area (length in 2D).
    pub fn mean_pressure(&self, area: Real) -> Real {
        self.normal_force / area
    }
}

/// Sums the reactions of a step's contacts per surface (section 3.3);
/// `surface_count` is the length of the surface slice given to
/// [`apply_contacts`].
pub fn reaction_totals<const D: usize>(
    contacts: &[Contact<D>],
    surface_count: usize,
) -> Vec<SurfaceLoad<D>> {
    let mut loads = vec![
        SurfaceLoad {
            force: VecD::zeros(),
            normal_force: 0.0,
            contacts: 0,
        };
        surface_count
    ];
    for c in contacts {
        let load = &mut loads[c.surface as usize];
        load.force -= c.force;
        load.normal_force += c.force.dot(&c.normal);
        load.contacts += 1;
    }
    loads
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::Vec3;

    const G: Real = 9.81;

    /// A 1 g particle on a floor at z = 0 (normal +z), stepped with
    /// symplectic Euler under gravity and the contact law.
    struct Drop {
        law: ContactLaw,
        mass: Real,
        r: Vec3,
        v: Vec3,
        dt: Real,
    }

    impl Drop {
        /// One step; returns whether the particle was in contact.
        fn step(&mut self) -> bool {
            let normal = Vec3::z();
            let x = Vec3::new(self.r.x, self.r.y, self.r.z);
            let contact = self
                .law
                .contact_force(&x, &normal, &self.v, self.mass, self.dt);
            let force = contact.map_or(Vec3::zeros(), |c| c.force);
            self.v += (force / self.mass - Vec3::new(0.0, 0.0, G)) * self.dt;
            self.r += self.v * self.dt;
            contact.is_some()
        }
    }

    fn material(zeta: f64, mass: f64, mu_k: Real) -> CompliantMaterial {
        let k_s = 1.0e4;
        CompliantMaterial {
            k_s: k_s as Real,
            b_s: (2.0 * zeta * (k_s * mass).sqrt()) as Real,
            mu_k,
            contact_distance: Some(0.005),
        }
    }

    /// Exact bounce of a linear spring-dashpot that cannot pull (the force
    /// `k δ + b δ̇` is released when it reaches zero, before `δ` does):
    /// penetration `δ(t) = A e^{−ζωt} sin(ω_d t)`, released at
    /// `tan(ω_d t) = −2ζ sqrt(1−ζ²)/(1−2ζ²)`. Returns (restitution, contact
    /// time · ω_d).
    fn no_tension_bounce(zeta: f64) -> (f64, f64) {
        let s = (1.0 - zeta * zeta).sqrt();
        let phase = std::f64::consts::PI - (2.0 * zeta * s / (1.0 - 2.0 * zeta * zeta)).atan();
        let decay = (-zeta * phase / s).exp();
        (decay * (phase.cos() - zeta / s * phase.sin()).abs(), phase)
    }

    #[test]
    fn bounce_restitution_and_contact_time_match_damped_oscillator() {
        let mass = 1.0e-3;
        for zeta in [0.02, 0.05, 0.1] {
            let mat = material(zeta, mass, 0.0);
            let omega = (f64::from(mat.k_s) / mass).sqrt();
            let omega_d = omega * (1.0 - zeta * zeta).sqrt();
            let half_period = std::f64::consts::PI / omega_d;
            let dt = (half_period / 400.0) as Real;
            // Impact at 2 m/s: gravity changes the speed by g·t_c ≈ 0.5 %.
            let mut drop = Drop {
                law: mat.law(0.01),
                mass: mass as Real,
                r: Vec3::new(0.0, 0.0, 0.005 + 1e-4),
                v: Vec3::new(0.0, 0.0, -2.0),
                dt,
            };
            while !drop.step() {}
            let v_in = drop.v.z;
            let mut steps = 1;
            while drop.step() {
                steps += 1;
            }
            let e = f64::from(-drop.v.z / v_in);
            let t_contact = f64::from(dt) * f64::from(steps);
            // Classical half-period oscillator: e = exp(−ζπ/sqrt(1−ζ²)), t = π/ω_d.
            let classical = restitution(zeta);
            assert!(
                (e / classical - 1.0).abs() < 0.05,
                "ζ = {zeta}: e = {e}, exp(−ζπ/sqrt(1−ζ²)) = {classical}"
            );
            assert!(
                (t_contact / half_period - 1.0).abs() < 0.07,
                "ζ = {zeta}: contact {t_contact} s, π/ω_d = {half_period} s"
            );
            // Tension-free release, the exact solution of this law.
            let (e_exact, phase) = no_tension_bounce(zeta);
            assert!(
                (e / e_exact - 1.0).abs() < 0.01,
                "ζ = {zeta}: e = {e}, tension-free {e_exact}"
            );
            assert!(
                (t_contact * omega_d / phase - 1.0).abs() < 0.01,
                "ζ = {zeta}: contact {t_contact} s, tension-free {} s",
                phase / omega_d
            );
        }
    }

    /// A particle of mass `mass` falling on the floor `z = 0` under gravity
    /// with the implicit law over steps of `dt`, integrated as
    /// [`ContactLaw::implicit_contact_force`] assumes; returns its vertical
    /// velocity after every step and the last contact force.
    fn implicit_drop(
        law: &ContactLaw,
        mass: Real,
        z0: Real,
        vz0: Real,
        dt: Real,
        steps: usize,
    ) -> (Vec<Real>, Vec3) {
        let g = Vec3::new(0.0, 0.0, -G);
        let (mut r, mut v) = (Vec3::new(0.0, 0.0, z0), Vec3::new(0.0, 0.0, vz0));
        let mut force = Vec3::zeros();
        let mut speeds = Vec::with_capacity(steps);
        for _ in 0..steps {
            force = law
                .implicit_contact_force(&r, &Vec3::z(), &v, &g, mass, dt)
                .map_or(Vec3::zeros(), |c| c.force);
            v += (g + force / mass) * dt;
            r += v * dt;
            speeds.push(v.z);
        }
        (speeds, force)
    }

    #[test]
    fn implicit_contact_rests_at_weight_for_steps_far_beyond_the_explicit_limit() {
        let mass = 1.0e-3;
        let law = material(0.05, mass, 0.0).law(0.01);
        let explicit = law.max_stable_dt(mass) as Real;
        for factor in [1.0, 10.0, 40.0] {
            let dt = explicit * factor;
            let steps = (2.0 / dt) as usize;
            let (speeds, force) = implicit_drop(&law, mass as Real, 0.02, 0.0, dt, steps);
            // Weight carried exactly, at rest, whatever the step.
            let weight = mass as Real * G;
            assert!(
                (force.z / weight - 1.0).abs() < 1e-3,
                "dt = {factor}×: force {} N, weight {weight} N",
                force.z
            );
            assert!(
                speeds.last().unwrap().abs() < 1e-4,
                "dt = {factor}×: still moving"
            );
            // Falling 15 mm reaches v = sqrt(2 g h) ≈ 0.54 m/s; no rebound may
            // be faster than the impact (the contact creates no energy).
            let impact = speeds.iter().cloned().fold(0.0, Real::min).abs();
            let rebound = speeds.iter().cloned().fold(0.0, Real::max);
            assert!(
                rebound < impact,
                "dt = {factor}×: rebound {rebound} m/s after impact {impact} m/s"
            );
        }
    }

    #[test]
    fn implicit_contact_converges_to_the_exact_bounce_when_resolved() {
        let mass = 1.0e-3;
        let zeta = 0.05;
        let law = material(zeta, mass, 0.0).law(0.01);
        let omega_d = (f64::from(law.k_s) / mass).sqrt() * (1.0 - zeta * zeta).sqrt();
        let dt = (std::f64::consts::PI / omega_d / 400.0) as Real;
        // Impact at 2 m/s from just above the contact distance.
        let (speeds, _) = implicit_drop(&law, mass as Real, 0.005 + 1e-4, -2.0, dt, 2000);
        let rebound = speeds.iter().cloned().fold(0.0, Real::max);
        let (e_exact, _) = no_tension_bounce(zeta);
        let e = f64::from(rebound / 2.0);
        // Backward Euler loses about ω²dt²/2 per step: 1.2 % over 400 steps.
        assert!(
            e < e_exact && e > 0.97 * e_exact,
            "e = {e}, exact {e_exact}"
        );
    }

    #[test]
    fn sliding_particle_decelerates_at_mu_g_and_stops_without_reversing() {
        let mass = 1.0e-3;
        let mu = 0.3;
        let mat = material(0.05, mass, mu);
        let law = mat.law(0.01);
        let dt = mat.max_stable_dt(mass) as Real;
        // Resting at the equilibrium deformation, normal force = m g.
        let z = law.contact_distance - mass as Real * G / law.k_s;
        let v0 = 1.0;
        let mut drop = Drop {
            law,
            mass: mass as Real,
            r: Vec3::new(0.0, 0.0, z),
            v: Vec3::new(v0, 0.0, 0.0),
            dt,
        };
        let mut steps = 0usize;
        while drop.v.x > 0.0 {
            drop.step();
            steps += 1;
        }
        let t_stop = f64::from(dt) * steps as f64;
        let expected = f64::from(v0) / f64::from(mu * G);
        assert!(
            (t_stop / expected - 1.0).abs() < 0.02,
            "stopped after {t_stop} s, v0/(μ g) = {expected} s"
        );
        let distance = f64::from(drop.r.x);
        let expected_distance = f64::from(v0 * v0 / (2.0 * mu * G));
        assert!((distance / expected_distance - 1.0).abs() < 0.02);
        for _ in 0..2000 {
            assert!(drop.step());
            assert!(drop.v.x.abs() < 1e-6, "chatter: v_x = {}", drop.v.x);
        }
        assert!((f64::from(drop.r.x) - distance).abs() < 1e-6);
    }

    #[test]
    fn surface_never_pulls_a_separating_particle() {
        let mat = CompliantMaterial {
            mu_k: 0.5,
            contact_distance: Some(0.005),
            ..CompliantMaterial::default()
        };
        let law = mat.law(0.01);
        let normal = Vec3::z();
        let x = Vec3::new(0.0, 0.0, 0.0045);
        // k δ = 1e4 · 5e-4 = 5 N; b v = 0.5 · 20 = 10 N: would pull.
        let leaving = Vec3::new(1.0, 0.0, 20.0);
        assert_eq!(law.contact_force(&x, &normal, &leaving, 1e-3, 1e-4), None);
        // Out of contact (above d_c) even when approaching.
        let above = Vec3::new(0.0, 0.0, 0.0051);
        let approaching = Vec3::new(0.0, 0.0, -1.0);
        assert_eq!(
            law.contact_force(&above, &normal, &approaching, 1e-3, 1e-4),
            None
        );
        // Behind the surface the deformation exceeds d_c and pushes outwards.
        let behind = Vec3::new(0.0, 0.0, -0.001);
        let c = law
            .contact_force(&behind, &normal, &Vec3::zeros(), 1e-3, 1e-4)
            .unwrap();
        assert!((c.force.z - law.k_s * 0.006).abs() < 1e-3);
    }

    #[test]
    fn linearisation_is_k_and_b_times_normal_operator_of_eq_12() {
        let law = CompliantMaterial::default().law(0.01);
        let normal = Vec3::new(1.0, 2.0, 2.0) / 3.0;
        let c = law
            .contact_force(&(normal * 0.001), &normal, &Vec3::zeros(), 1e-3, 0.0)
            .unwrap();
        let n = normal_operator(&normal);
        assert!((c.stiffness - n * law.k_s).norm() < 1e-3);
        assert!((c.damping - n * law.b_s).norm() < 1e-6);
        // Eq. (17): N T = 0, N + T = I; eq. (18): T = −[λ×]².
        let t = tangential_operator(&normal);
        assert!((n * t).norm() < 1e-6 && (n + t - SMatrix::<Real, 3, 3>::identity()).norm() < 1e-6);
        let cross = normal.cross_matrix();
        assert!((t + cross * cross).norm() < 1e-6);
        // Frictionless, the force is k_s δ along λ.
        assert!((c.force - normal * law.k_s * 0.004).norm() < 1e-3);
    }

    #[test]
    fn stability_limit_and_damping_warning_follow_critical_damping() {
        let mass = 1.0e-3;
        let mat = CompliantMaterial::default();
        let dt = mat.max_stable_dt(mass);
        assert!((dt - STABLE_DT_SAFETY * 2.0 * (mass / 1.0e4).sqrt()).abs() < 1e-12);
        assert!(mat.check_damping(mass).is_none());
        let heavy = material(0.8, mass, 0.0);
        let warning = heavy.check_damping(mass).expect("ζ = 0.8 must warn");
        assert!(warning.contains("critical damping"), "{warning}");
    }
}

#[cfg(test)]
mod batch_tests {
    use super::*;
    use crate::sim::Vec3;
    use crate::sim::boundary::geometry::{SegmentSurface, TriSurface};

    fn square(z: Real, half: Real) -> Vec<Vec3> {
        vec![
            Vec3::new(-half, -half, z),
            Vec3::new(half, -half, z),
            Vec3::new(half, half, z),
            Vec3::new(-half, half, z),
        ]
    }

    #[test]
    fn moving_plate_pushes_resting_particle_ahead_without_crossing() {
        let speed = 2.0;
        let mass = 1.0e-3;
        let material = CompliantMaterial::default();
        let law = material.law(0.01);
        let dt = material.max_stable_dt(f64::from(mass)) as Real;
        let mut plate = TriSurface::new(square(0.0, 0.5), vec![[0, 1, 2], [0, 2, 3]]).unwrap();
        let velocity = vec![Vec3::new(0.0, 0.0, speed); 4];
        let (mut r, mut v) = (vec![Vec3::new(0.1, -0.2, 0.02)], vec![Vec3::zeros()]);
        let mut touched = false;
        for step in 1..=400 {
            let mut a = vec![Vec3::zeros()];
            let surfaces = [ContactSurface {
                surface: &plate,
                law,
            }];
            touched |= !apply_contacts(&surfaces, &r, &v, &[mass], dt, &mut a).is_empty();
            v[0] += a[0] * dt;
            r[0] += v[0] * dt;
            let z = speed * dt * step as Real;
            plate.update_vertices(&square(z, 0.5), &velocity);
            assert!(r[0].z > z, "particle crossed the plate at step {step}");
        }
        assert!(touched);
        // Bounced off a wall moving at V: leaves at V (1 + e), e ≤ 1.
        assert!(v[0].z > speed && v[0].z <= 2.0 * speed, "v = {}", v[0].z);
        assert!(v[0].xy().norm() < 1e-6);
    }

    /// Particles on a jittered lattice filling the unit cube, some outside.
    fn cloud(n_side: usize) -> (Vec<Vec3>, Vec<Vec3>, Vec<Real>) {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut rand = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 40) as Real / (1u64 << 24) as Real - 0.5
        };
        let h = 1.0 / n_side as Real;
        let mut r = Vec::new();
        for i in 0..n_side {
            for j in 0..n_side {
                for k in 0..n_side {
                    let base = Vec3::new(i as Real, j as Real, k as Real).add_scalar(0.5) * h;
                    r.push(base + Vec3::new(rand(), rand(), rand()) * h);
                }
            }
        }
        let v = r.iter().map(|p| (p - Vec3::repeat(0.5)) * 0.3).collect();
        let m = vec![1.0e-3; r.len()];
        (r, v, m)
    }

    /// The six inward faces of the unit cube.
    fn box_faces() -> Vec<Box<dyn Surface<3>>> {
        let faces = (0..3).flat_map(|axis| {
            [false, true].map(|max_side| crate::sim::boundary::walls::BoxFace { axis, max_side })
        });
        crate::sim::boundary::walls::Shape3::Flat(crate::sim::boundary::walls::FlatShape::Box {
            min: Vec3::zeros(),
            max: Vec3::repeat(1.0),
            closed_faces: faces.collect(),
        })
        .surfaces()
        .unwrap()
    }

    #[test]
    fn contacts_are_deterministic_ordered_and_sum_to_accelerations() {
        let (r, v, m) = cloud(24);
        let faces = box_faces();
        let law = CompliantMaterial {
            mu_k: 0.2,
            ..CompliantMaterial::default()
        }
        .law(1.0 / 24.0);
        let surfaces: Vec<_> = faces
            .iter()
            .map(|s| ContactSurface {
                surface: s.as_ref(),
                law,
            })
            .collect();
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let mut a = vec![Vec3::zeros(); r.len()];
                let c = apply_contacts(&surfaces, &r, &v, &m, 1e-4, &mut a);
                (a, c)
            })
        };
        let (a1, c1) = run(1);
        let (a4, c4) = run(4);
        assert_eq!(c1, c4);
        assert_eq!(a1, a4);
        assert!(c1.len() > 100, "{} contacts", c1.len());
        assert!(
            c1.windows(2)
                .all(|w| (w[0].particle, w[0].surface) < (w[1].particle, w[1].surface))
        );
        // Corner particles touch several faces; accelerations are Σ f / m.
        let mut sum = vec![Vec3::zeros(); r.len()];
        for c in &c1 {
            sum[c.particle as usize] += c.force / m[c.particle as usize];
            // Only particles within the contact distance of the face are touched.
            assert!(c.normal.dot(&(r[c.particle as usize] - c.point)) < law.contact_distance);
        }
        for (s, a) in sum.iter().zip(&a1) {
            assert!((s - a).norm() <= 1e-4 * a.norm().max(1.0));
        }
        assert!(c1.iter().any(|c| {
            c1.iter()
                .any(|d| d.particle == c.particle && d.surface != c.surface)
        }));
    }

    /// A 2 m floor along x at y = 0, the fluid above it.
    fn floor_2d() -> SegmentSurface {
        SegmentSurface::new(
            vec![VecD::<2>::new(0.0, 0.0), VecD::<2>::new(2.0, 0.0)],
            vec![[0, 1]],
        )
        .unwrap()
    }

    /// A particle pressed between a floor and a ceiling, both frictional,
    /// sliding at 1 cm/s: each surface's friction alone could stop it
    /// within the step (μ_k |f_d| dt = 9e-4 N·s against m|v| = 1e-5 N·s),
    /// so each caps at the stopping impulse; the second surface's cap must
    /// count the first's, or the two together throw the particle back at
    /// −1 cm/s, creating energy every step (the fluid wedged between a
    /// ball and a floor).
    #[test]
    fn a_particle_pressed_between_two_frictional_surfaces_is_stopped_not_thrown_back() {
        let gap = 0.004;
        let floor = floor_2d();
        let ceiling = SegmentSurface::new(
            vec![VecD::<2>::new(2.0, gap), VecD::<2>::new(0.0, gap)],
            vec![[0, 1]],
        )
        .unwrap();
        let law = CompliantMaterial {
            mu_k: 0.3,
            ..CompliantMaterial::default()
        }
        .law(0.01);
        let surfaces = [
            ContactSurface {
                surface: &floor as &dyn Surface<2>,
                law,
            },
            ContactSurface {
                surface: &ceiling as &dyn Surface<2>,
                law,
            },
        ];
        let (m, dt, v) = (1e-3, 1e-4, VecD::<2>::new(0.01, 0.0));
        let mut a = vec![VecD::<2>::zeros()];
        let r = [VecD::<2>::new(1.0, 0.5 * gap)];
        let contacts = apply_contacts(&surfaces, &r, &[v], &[m], dt, &mut a);
        assert_eq!(contacts.len(), 2);
        let v_end = v + a[0] * dt;
        assert!(
            v_end.x.abs() < 1e-6,
            "tangential velocity after the step {v_end:?}"
        );
    }

    #[test]
    fn resting_particles_load_the_floor_with_their_weight() {
        let g = 9.81;
        let floor = floor_2d();
        let law = CompliantMaterial::default().law(0.01);
        let m: Vec<Real> = (0..50).map(|i| 1e-3 * (1.0 + i as Real / 50.0)).collect();
        // Each at its equilibrium deformation m g / k_s.
        let r: Vec<VecD<2>> = m
            .iter()
            .enumerate()
            .map(|(i, &mi)| {
                VecD::<2>::new(
                    0.02 + 0.04 * i as Real,
                    law.contact_distance - mi * g / law.k_s,
                )
            })
            .collect();
        let v = vec![VecD::<2>::zeros(); r.len()];
        let mut a = vec![VecD::<2>::zeros(); r.len()];
        let surfaces = [ContactSurface {
            surface: &floor as &dyn Surface<2>,
            law,
        }];
        let contacts = apply_contacts(&surfaces, &r, &v, &m, 1e-4, &mut a);
        assert_eq!(contacts.len(), 50);
        for ai in &a {
            assert!((ai.y - g).abs() < 1e-3 * g && ai.x.abs() < 1e-6);
        }
        let loads = reaction_totals(&contacts, 1);
        let weight: Real = m.iter().sum::<Real>() * g;
        assert_eq!(loads[0].contacts, 50);
        assert!((loads[0].normal_force - weight).abs() < 1e-3 * weight);
        assert!((loads[0].force - VecD::<2>::new(0.0, -weight)).norm() < 1e-3 * weight);
        let pressure = loads[0].mean_pressure(floor.area());
        assert!((pressure - weight / 2.0).abs() < 1e-3 * weight);
    }

    #[test]
    fn hundred_thousand_particles_far_from_walls_are_cheap() {
        let (r, v, m) = cloud(47); // 103 823 particles
        let faces = box_faces();
        let law = CompliantMaterial::default().law(1.0 / 47.0);
        let surfaces: Vec<_> = faces
            .iter()
            .map(|s| ContactSurface {
                surface: s.as_ref(),
                law,
            })
            .collect();
        let mut a = vec![Vec3::zeros(); r.len()];
        let start = std::time::Instant::now();
        let mut contacts = 0;
        for _ in 0..5 {
            contacts = apply_contacts(&surfaces, &r, &v, &m, 1e-4, &mut a).len();
        }
        let per_call = start.elapsed().as_secs_f64() / 5.0;
        let start = std::time::Instant::now();
        for _ in 0..5 {
            apply_contacts(&[], &r, &v, &m, 1e-4, &mut a);
        }
        let baseline = start.elapsed().as_secs_f64() / 5.0;
        println!(
            "apply_contacts with no surface: {:.2} ms per call",
            baseline * 1e3
        );
        println!(
            "apply_contacts: {} particles, 6 faces, {contacts} contacts: {:.2} ms per call",
            r.len(),
            per_call * 1e3
        );
        assert!(contacts > 0 && per_call < 0.5);
    }
}
