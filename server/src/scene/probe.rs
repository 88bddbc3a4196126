//! The `[probe]` section: kinematic haptic probes (the spec is
//! [`ProbeSpec`]), their contact stability limits and the rule for a probe
//! with nothing to touch.

use super::error::{SceneError, SceneText, invalid, positive, vec_d};
use super::rules::{Breach, Inert, Limits, Targets};
use crate::sim::boundary::compliant::ContactLaw;
use crate::sim::probe::{Probe, ProbeContact, ProbeShape, ProbeSpec};
use crate::sim::world::World;
use crate::sim::{Real, VecD};

/// The probe slots of `[probe]`, parked at their rest position.
pub(super) fn build_probes<const D: usize>(
    at: SceneText<'_>,
    spec: &ProbeSpec,
    world: &mut World<D>,
) -> Result<(), SceneError> {
    positive(at, "probe.radius", spec.radius)?;
    positive(at, "probe.max_speed", spec.max_speed)?;
    positive(at, "probe.material.k_s", spec.material.k_s as f64)?;
    spec.material
        .validate()
        .map_err(|e| invalid(at, "probe.material", e))?;
    if spec.count == 0 || spec.count > 16 {
        return Err(invalid(
            at,
            "probe.count",
            format!("must be 1 to 16, got {}", spec.count),
        ));
    }
    let rest = vec_d::<D>(at, "probe.rest_position", &spec.rest_position)?;
    let mut axis = VecD::<D>::zeros();
    axis[D - 1] = 1.0;
    if let Some(a) = &spec.axis {
        axis = vec_d::<D>(at, "probe.axis", a)?;
    }
    if spec.shape == ProbeShape::Capsule {
        positive(at, "probe.length", spec.length)?;
        if axis.norm() == 0.0 {
            return Err(invalid(at, "probe.axis", "must not be zero".into()));
        }
    }
    let half_axis = match spec.shape {
        ProbeShape::Sphere => VecD::<D>::zeros(),
        ProbeShape::Capsule => axis.normalize() * (0.5 * spec.length as Real),
    };
    let (spacing, mass) = world
        .fluid
        .as_ref()
        .map_or((spec.radius as Real, Real::INFINITY), |f| {
            (f.spacing, f.particles.mass)
        });
    // An implicit fluid method integrates the probe's contacts by backward
    // Euler: they do not bound its step.
    let implicit = world.fluid.as_ref().is_some_and(|f| f.eos().is_none());
    if mass.is_finite() && !implicit {
        world.contact_dt_limit = world
            .contact_dt_limit
            .min(spec.material.max_stable_dt(mass as f64));
    }
    // Probes press on body vertices too (kinematic probe: the vertex mass
    // alone sets the contact's stability limit).
    for b in &world.bodies {
        let vertex_mass = b.body.lightest_vertex_mass();
        world.contact_dt_limit = world
            .contact_dt_limit
            .min(spec.material.max_stable_dt(vertex_mass as f64));
    }
    let law = ContactLaw {
        implicit,
        ..spec.material.law(spacing)
    };
    world.probes = (0..spec.count)
        .map(|_| Probe {
            shape: spec.shape,
            radius: spec.radius as Real,
            half_axis,
            law,
            position: rest,
            velocity: VecD::<D>::zeros(),
            target: rest,
            target_velocity: VecD::<D>::zeros(),
            rest_position: rest,
            max_speed: spec.max_speed as Real,
            active: false,
            contact: ProbeContact::default(),
        })
        .collect();
    Ok(())
}

/// The probe's contact limit on the bodies' lightest vertex (a kinematic
/// probe: the vertex mass alone).
pub(super) fn on_bodies(probe: Option<&ProbeSpec>, l: &Limits) -> Option<Breach> {
    l.contact("probe.material", &probe?.material, l.vertex_mass()?)
}

/// The probe's contact limit on a fluid particle.
pub(super) fn on_fluid(probe: Option<&ProbeSpec>, l: &Limits) -> Option<Breach> {
    l.contact("probe.material", &probe?.material, l.explicit_contact_mass?)
}

/// A probe with neither fluid nor bodies to press: it renders zero force.
pub(super) fn probe_with_nothing_to_touch(t: &Targets) -> Vec<Inert> {
    if !t.probe || t.fluid || t.bodies {
        return Vec::new();
    }
    vec![Inert {
        key: "probe".into(),
        message: "the probe touches nothing, so it renders zero force: it presses fluid \
                  particles and body surfaces, and the scene has neither; add a `[fluid]` or \
                  a `[[bodies]]` entry"
            .into(),
    }]
}
