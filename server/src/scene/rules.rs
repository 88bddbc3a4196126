//! The two kinds of rule each section module owns, and what they look at.
//! `scene/registry.rs` lists every rule of every section.
//!
//! * A **stability rule** rejects, before anything runs, a value whose
//!   explicit integration would need a step below `solver.dt_min` or could
//!   not be stable at any step, or at the step it takes: it returns a [`Breach`] naming the key it
//!   guards, the limit broken and the value that would hold.
//! * An **inert-effect rule** warns about an effect with nothing to act on
//!   in the built world ([`Inert`]); the scene still builds and runs.
//!
//! Rules see the built world through [`Limits`] and [`Targets`]: plain
//! numbers and facts, so no section module depends on another's spec.

use crate::sim::boundary::compliant::{CompliantMaterial, STABLE_DT_SAFETY};
use crate::sim::fluid::Method;
use crate::sim::fluid::time_step::StepLimits;
use crate::sim::world::World;

/// A key whose value breaks a stability limit.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Breach {
    /// Dotted key path (`walls.0.k_s`).
    pub key: String,
    /// The value and the limit it breaks.
    pub limit: String,
    /// The value that would hold, when there is one to suggest.
    pub holds: Option<String>,
}

impl Breach {
    /// The error message: the limit, then the value that would hold.
    pub fn message(&self) -> String {
        match &self.holds {
            Some(holds) => format!("{}; {holds}", self.limit),
            None => self.limit.clone(),
        }
    }
}

/// What the stability rules compare against: the step bounds and the
/// masses and speeds of the built world.
#[derive(Clone, Debug, Default, PartialEq)]
pub(super) struct Limits {
    /// `solver.dt_min` (s).
    pub dt_min: f64,
    /// `solver.cfl`.
    pub cfl: f64,
    /// Fluid particle mass (kg), if there is fluid.
    pub fluid_mass: Option<f64>,
    /// Fluid particle mass (kg) when the fluid's contacts with walls and
    /// probes are explicit (WCSPH); `None` without fluid or for an implicit
    /// method, whose contacts are backward Euler and bound no step.
    pub explicit_contact_mass: Option<f64>,
    /// Smoothing length `h` (m), if there is fluid.
    pub h: Option<f64>,
    /// Sound speed at rest `c_s` (m/s), if there is fluid.
    pub sound_speed: Option<f64>,
    /// The WCSPH step limits of the fluid at rest (signal and viscous
    /// diffusion at `c_s`), if the fluid is WCSPH's.
    pub rest_step: Option<StepLimits>,
    /// `|g|` of the world's uniform body acceleration (m/s²), if any.
    pub body_acceleration: Option<f64>,
    /// Lightest vertex mass of each body (kg), in scene order.
    pub body_vertex_masses: Vec<f64>,
}

impl Limits {
    /// The limits of `world` for a step bounded below by `dt_min` (s) at
    /// Courant number `cfl`.
    pub fn of<const D: usize>(world: &World<D>, dt_min: f64, cfl: f64) -> Self {
        let sph = world.fluid.as_ref();
        Self {
            dt_min,
            cfl,
            fluid_mass: sph.map(|f| f64::from(f.particles.mass)),
            explicit_contact_mass: sph
                .filter(|f| f.eos().is_some())
                .map(|f| f64::from(f.particles.mass)),
            h: sph.map(|f| f64::from(f.kernel().h())),
            sound_speed: sph
                .and_then(|f| f.eos())
                .map(|e| f64::from(e.sound_speed_at_rest())),
            rest_step: sph.and_then(|f| match &f.method {
                Method::Wcsph(w) => Some(w.rest_step_limits()),
                Method::Dfsph(_) => None,
            }),
            body_acceleration: world.body_acceleration.map(|g| f64::from(g.norm())),
            body_vertex_masses: world
                .bodies
                .iter()
                .map(|b| f64::from(b.body.lightest_vertex_mass()))
                .collect(),
        }
    }

    /// Mass of the lightest vertex of all the bodies (kg), if any.
    pub fn vertex_mass(&self) -> Option<f64> {
        self.body_vertex_masses.iter().copied().reduce(f64::min)
    }

    /// The contact limit of `material` (under `key`) on a mass `mass` (kg):
    /// `dt < 0.25·2·sqrt(m_p/k_s)` and `dt < 0.25·2·m_p/b_s`
    /// ([`STABLE_DT_SAFETY`]) above `dt_min`, so `k_s ≤ m_p (0.5/dt_min)²`,
    /// `b_s ≤ 0.5 m_p/dt_min`.
    pub fn contact(&self, key: &str, material: &CompliantMaterial, mass: f64) -> Option<Breach> {
        let dt_min = self.dt_min;
        let k_max = mass * (2.0 * STABLE_DT_SAFETY / dt_min).powi(2);
        if f64::from(material.k_s) > k_max {
            return Some(Breach {
                key: format!("{key}.k_s"),
                limit: format!(
                    "k_s = {} N/m needs a step below solver.dt_min = {dt_min:e} s: the contact limit \
                     dt < {STABLE_DT_SAFETY}·2·sqrt(m_p/k_s) = {:.3e} s for m_p = {mass:.3e} kg",
                    material.k_s,
                    2.0 * STABLE_DT_SAFETY * (mass / f64::from(material.k_s)).sqrt()
                ),
                holds: Some(format!(
                    "k_s ≤ {k_max:.4e} N/m would hold (or lower solver.dt_min)"
                )),
            });
        }
        let b_max = 2.0 * STABLE_DT_SAFETY * mass / dt_min;
        if f64::from(material.b_s) > b_max {
            return Some(Breach {
                key: format!("{key}.b_s"),
                limit: format!(
                    "b_s = {} N·s/m needs a step below solver.dt_min = {dt_min:e} s: the damping limit \
                     dt < {STABLE_DT_SAFETY}·2·m_p/b_s = {:.3e} s for m_p = {mass:.3e} kg",
                    material.b_s,
                    2.0 * STABLE_DT_SAFETY * mass / f64::from(material.b_s)
                ),
                holds: Some(format!(
                    "b_s ≤ {b_max:.4e} N·s/m would hold (or lower solver.dt_min)"
                )),
            });
        }
        None
    }
}

/// A key whose effect has nothing to act on.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Inert {
    /// Dotted key path as `--set` and the scene errors write it
    /// (`walls.1.mu_k`).
    pub key: String,
    /// Why it has no effect and what would give it one.
    pub message: String,
}

/// What the built world holds for the scene's effects to act on.
#[derive(Clone, Debug, Default, PartialEq)]
pub(super) struct Targets {
    /// The world has a fluid (`[fluid]`).
    pub fluid: bool,
    /// The scene has `[[bodies]]`.
    pub bodies: bool,
    /// Some body is released at a finite time (gravity can move it).
    pub movable_bodies: bool,
    /// The scene has a `[probe]`.
    pub probe: bool,
    /// The source text writes a `[haptics]` section.
    pub haptics_written: bool,
    /// Per `[[walls]]` entry: it is in the world (has compliant surfaces
    /// or boundary particles) and there is fluid or a body to meet it.
    pub wall_acts: Vec<bool>,
    /// Some boundary-particle wall acts (it meets bodies with the bodies'
    /// own material).
    pub particle_wall_acts: bool,
    /// Per `[[fluid.blocks]]` entry: fluid particles lie inside its box.
    pub block_filled: Vec<bool>,
}
