//! The `[probe]` section: kinematic haptic probes (the spec is
//! [`ProbeSpec`]), their contact stability limits and the rule for a probe
//! with nothing to touch.

use super::error::{SceneError, SceneText, invalid, positive, vec_d};
use super::rules::{Breach, Inert, Limits, Targets};
use crate::sim::boundary::compliant::ContactLaw;
use crate::sim::fluid::{Fluid, Method, SolidPose};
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
    let (added_mass, immersed_contacts) = match &world.fluid {
        Some(f) => immersion::<D>(
            spec,
            f.particles.mass / f.spacing.powi(D as i32),
            f.spacing,
            law.contact_distance,
        ),
        None => (0.0, Real::INFINITY),
    };
    if implicit && spec.shape == ProbeShape::Capsule {
        return Err(invalid(
            at,
            "probe.shape",
            "a capsule probe is not supported with an implicit solver.method (\"dfsph\" holds \
             the probe in its pressure solve as boundary particles on spheres): use \
             shape = \"sphere\", or solver.method = \"wcsph\""
                .into(),
        ));
    }
    world.probes = (0..spec.count)
        .map(|_| Probe {
            shape: spec.shape,
            radius: spec.radius as Real,
            half_axis,
            law,
            position: rest,
            velocity: VecD::<D>::zeros(),
            added_mass,
            immersed_contacts,
            target: rest,
            rest_position: rest,
            max_speed: spec.max_speed as Real,
            active: false,
            pressure_solved: implicit,
            contact: ProbeContact::default(),
        })
        .collect();
    if let Some(Fluid {
        method: Method::Dfsph(dfsph),
        ..
    }) = &mut world.fluid
    {
        for probe in &world.probes {
            let pose = SolidPose {
                position: probe.position,
                velocity: probe.velocity,
            };
            dfsph.add_solid(probe.boundary_samples(spacing), pose);
        }
    }
    Ok(())
}

/// The fully immersed probe's added mass `C_m ρ0 V` (kg; kg/m in 2D) in
/// a fluid of rest density `rho0` (kg/m^D), and its contacts with particles
/// of spacing `spacing` (m): one layer over the surface at radius
/// `R + c/2`, `c` the contact distance (m). `C_m` is 1/2 for a sphere
/// (potential flow), 1 for a disc in 2D; a capsule takes its ends' value
/// for its whole volume, at most its broadside value (1 per unit length).
fn immersion<const D: usize>(
    spec: &ProbeSpec,
    rho0: Real,
    spacing: Real,
    contact_distance: Real,
) -> (Real, Real) {
    use std::f64::consts::PI;
    let r = spec.radius;
    let swollen = r + 0.5 * f64::from(contact_distance);
    let length = match spec.shape {
        ProbeShape::Sphere => 0.0,
        ProbeShape::Capsule => spec.length,
    };
    let (c_m, volume, surface) = if D == 3 {
        (
            0.5,
            4.0 / 3.0 * PI * r.powi(3) + PI * r * r * length,
            4.0 * PI * swollen * swollen + 2.0 * PI * swollen * length,
        )
    } else {
        (
            1.0,
            PI * r * r + 2.0 * r * length,
            2.0 * PI * swollen + 2.0 * length,
        )
    };
    let layer = surface / f64::from(spacing).powi(D as i32 - 1);
    (
        (c_m * f64::from(rho0) * volume) as Real,
        layer.max(1.0) as Real,
    )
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
