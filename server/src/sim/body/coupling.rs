//! Two-way coupling of deformable simplex-mesh bodies with the fluid and the
//! probes (paper section 3.3).
//!
//! Each body's face triangles form a moving [`TriSurface`] that follows the
//! vertices (positions and velocities, so the surface velocity `ṗ_c` of
//! eq. 13 is interpolated at each contact). Fluid particles meet it through
//! the same contact law as the walls (eqs. 10-22, [`apply_contacts`]); the
//! opposite of every contact force is summed on the triangle it touched, and
//! [`SimplexBody::apply_triangle_forces`] turns each triangle's sum into a
//! border pressure (force over area) applied in thirds at its vertices. The
//! forces on the fluid and on the body are equal and opposite contact by
//! contact, so the coupling conserves linear momentum.
//!
//! Timing: in a world step the body is advanced over `dt` (in its own
//! sub-steps) under the loads of the previous evaluation, its surface is
//! moved, and the new loads are evaluated against the fluid at the end of the
//! step, to be held over the next one.
//!
//! Periodic domains: a body is not wrapped (its coordinates leave the
//! period as it drifts); each particle meets the body through its periodic
//! image nearest to the body's centre ([`DeformableBody::nearest_image`]),
//! which is exact while the body spans less than half a period plus the
//! contact reach.
//!
//! Probes press on bodies vertex by vertex: each vertex inside a probe's
//! reach is treated like a fluid particle of the vertex's mass
//! ([`Probe::press_points`]), and the probe takes the reaction. Walls push
//! on the vertices the same way ([`super::wall_contact`]); both go through
//! [`DeformableBody::load_vertices`].

use crate::sim::boundary::compliant::{
    CompliantMaterial, ContactLaw, ContactSurface, apply_contacts,
};
use crate::sim::boundary::geometry::{Surface, SurfaceError, TriSurface};
use crate::sim::guard::{first_behind, penetration_tolerance};
use crate::sim::probe::Probe;
use crate::sim::{Real, Vec3};

use super::mechanics::SimplexBody;

/// A deformable body in the world: its mechanics, its triangles as a
/// compliant surface for the fluid, and the loads of the last evaluation.
#[derive(Clone, Debug)]
pub struct DeformableBody {
    /// The simplex-mesh mechanics (section 3.1).
    pub body: SimplexBody,
    /// Contact law of the body's surface for fluid particles (eqs. 19-22).
    pub law: ContactLaw,
    /// Force of the fluid on the body in the last evaluation (N): minus the
    /// sum of its contact forces on the particles.
    pub fluid_force: Vec3,
    /// Fluid particles in contact with the body in the last evaluation.
    pub fluid_contacts: usize,
    /// Force of the probes on the body in the last evaluation (N).
    pub probe_force: Vec3,
    /// Force of the walls on the body's vertices in the last evaluation (N)
    /// ([`super::wall_contact`]).
    pub wall_force: Vec3,
    /// Vertex-wall contacts in the last evaluation.
    pub wall_contacts: usize,
    /// Contact distance `d_c` at which the body's vertices meet a wall (m):
    /// the body surface's own contact distance (`law.contact_distance`: its
    /// `contact_distance` key, by default half the fluid spacing, where fluid
    /// rests against a wall) or, when that is zero (no fluid), a tenth of the
    /// mean rest length of the simplex edges.
    pub wall_contact_distance: Real,
    /// Sub-steps the body took in the last world step.
    pub substeps: usize,
    /// The body is held (not advanced: it keeps its shape and place, at
    /// rest, and only measures its loads) while the simulated time is below
    /// this (s): a release time that lets the fluid settle around it first,
    /// or, infinite, an immersed obstacle and force gauge. Default 0.
    pub hold_until: f64,
    surface: TriSurface,
    triangle_forces: Vec<Vec3>,
    vertex_forces: Vec<Vec3>,
    /// Scratch of the wall contacts: shifted vertex positions and the
    /// accelerations [`apply_contacts`] writes.
    pub(super) wall_scratch: (Vec<Vec3>, Vec<Vec3>),
}

impl DeformableBody {
    /// Couples `body` to the fluid through `law`; the surface is the body's
    /// face triangulation at its current shape.
    pub fn new(body: SimplexBody, law: ContactLaw) -> Result<Self, SurfaceError> {
        let mut surface = TriSurface::new(body.positions().to_vec(), body.triangles().to_vec())?;
        surface.update_vertices(body.positions(), body.velocities());
        let wall_contact_distance = if law.contact_distance > 0.0 {
            law.contact_distance
        } else {
            let rest = body.rest_positions();
            let edges = body.mesh().edges();
            let total: Real = edges
                .iter()
                .map(|&[a, b]| (rest[b as usize] - rest[a as usize]).norm())
                .sum();
            0.1 * total / edges.len() as Real
        };
        Ok(Self {
            triangle_forces: vec![Vec3::zeros(); body.triangles().len()],
            vertex_forces: vec![Vec3::zeros(); body.positions().len()],
            body,
            law,
            fluid_force: Vec3::zeros(),
            fluid_contacts: 0,
            probe_force: Vec3::zeros(),
            wall_force: Vec3::zeros(),
            wall_contacts: 0,
            wall_contact_distance,
            substeps: 0,
            hold_until: 0.0,
            surface,
            wall_scratch: Default::default(),
        })
    }

    /// The body's triangles as the fluid sees them.
    pub fn surface(&self) -> &TriSurface {
        &self.surface
    }

    /// Advances the body from simulated time `time` by `dt` (s) under the
    /// held loads and the uniform acceleration `acceleration` (m/s², gravity
    /// and scene body force) in its own stable sub-steps, then moves the
    /// surface to the new vertex positions and velocities. Returns the
    /// number of sub-steps (0 while held, see [`Self::hold_until`]).
    pub fn advance(&mut self, time: f64, dt: f64, acceleration: Vec3) -> usize {
        if time < self.hold_until {
            self.substeps = 0;
            return 0;
        }
        self.substeps = self.body.step(dt, acceleration);
        self.surface
            .update_vertices(self.body.positions(), self.body.velocities());
        self.substeps
    }

    /// Centre of the body's bounding box (m).
    pub fn centre(&self) -> Vec3 {
        let (lo, hi) = self.surface.bounds();
        (lo + hi) * 0.5
    }

    /// The periodic image of `r` nearest to the body's centre, along the
    /// axes where `period` (m) is positive (minimum-image convention).
    #[inline]
    pub fn nearest_image(&self, r: Vec3, period: Vec3) -> Vec3 {
        let c = self.centre();
        Vec3::from_fn(|k, _| {
            if period[k] > 0.0 {
                r[k] + period[k] * ((c[k] - r[k]) / period[k]).round()
            } else {
                r[k]
            }
        })
    }

    /// The shift (m) that brings the body's centre into the period starting
    /// at `origin` along the axes where `period` is positive (for drawing a
    /// drifting body inside the domain).
    pub fn home_shift(&self, origin: Vec3, period: Vec3) -> Vec3 {
        let c = self.centre();
        Vec3::from_fn(|k, _| {
            if period[k] > 0.0 {
                -period[k] * ((c[k] - origin[k]) / period[k]).floor()
            } else {
                0.0
            }
        })
    }

    /// Drops the held loads before a new evaluation.
    pub fn clear_loads(&mut self) {
        self.body.clear_forces();
        self.triangle_forces.fill(Vec3::zeros());
        self.fluid_force = Vec3::zeros();
        self.fluid_contacts = 0;
        self.probe_force = Vec3::zeros();
        self.wall_force = Vec3::zeros();
        self.wall_contacts = 0;
    }

    /// Generalised winding number of the closed surface around `r`: the sum
    /// of the triangles' signed solid angles over `4π` (Van Oosterom and
    /// Strackee 1983); 1 inside, 0 outside, whatever the shape.
    pub fn winding_number(&self, r: Vec3) -> Real {
        let p = self.surface.positions();
        let mut omega = 0.0f64;
        for t in self.surface.triangles() {
            let [a, b, c] = t.map(|i| (p[i as usize] - r).cast::<f64>());
            let (la, lb, lc) = (a.norm(), b.norm(), c.norm());
            let numerator = a.dot(&b.cross(&c));
            let denominator = la * lb * lc + a.dot(&b) * lc + b.dot(&c) * la + c.dot(&a) * lb;
            omega += 2.0 * numerator.atan2(denominator);
        }
        (omega / (4.0 * std::f64::consts::PI)) as Real
    }

    /// Whether `r` is inside the body.
    pub fn contains(&self, r: Vec3) -> bool {
        let (lo, hi) = self.surface.bounds();
        let in_box = (0..3).all(|k| r[k] >= lo[k] && r[k] <= hi[k]);
        in_box && self.winding_number(r) > 0.5
    }

    /// The first fluid particle (lowest index) inside the body deeper than
    /// its surface's contact reaches ([`penetration_tolerance`] of its
    /// contact distance): its index, depth (m) and that tolerance (m). Only
    /// particles inside the body's bounding box are queried, and a particle
    /// found behind the surface is confirmed by the winding number. Each
    /// particle is seen through its image nearest to the body along the
    /// axes where `period` (m) is positive.
    pub fn first_inside(&self, positions: &[Vec3], period: Vec3) -> Option<(usize, Real, Real)> {
        let tolerance = penetration_tolerance(self.law.contact_distance);
        let (lo, hi) = self.surface.bounds();
        let periodic = period.iter().any(|&p| p > 0.0);
        first_behind(
            positions,
            &self.surface,
            tolerance,
            Real::INFINITY,
            |&r| {
                let r = if periodic {
                    self.nearest_image(r, period)
                } else {
                    r
                };
                (0..3).all(|k| r[k] > lo[k] && r[k] < hi[k]).then_some(r)
            },
            |&r| self.winding_number(r) > 0.5,
        )
        .map(|(i, depth)| (i, depth, tolerance))
    }

    /// Whether a fluid particle at `r` would start inside the body or in
    /// contact with it (signed distance below the contact distance): the
    /// test that carves the initial fluid around bodies.
    pub fn overlaps(&self, r: Vec3) -> bool {
        let d = self.law.contact_distance;
        self.contains(r)
            || self
                .surface
                .closest(r, d)
                .is_some_and(|hit| hit.distance < d)
    }

    /// Adds the probe's push on every vertex within its reach (the contact
    /// law of the probe applied to the vertex as to a particle of the
    /// vertex's mass, [`Probe::press_points`]); the probe records the
    /// reaction in its contact.
    pub fn press(&mut self, probe: &mut Probe<3>, dt: Real) {
        let force = self.load_vertices(|x, v, m, forces| probe.press_points(x, v, m, dt, forces));
        self.probe_force += force;
    }

    /// Loads the vertices with point contacts: `contact` gets the vertex
    /// positions (m), velocities (m/s) and masses (kg) and adds a force (N)
    /// per vertex to the zeroed slice it is given; every non-zero force is
    /// held on its vertex over the next step. Returns the forces' sum (N).
    pub(super) fn load_vertices(
        &mut self,
        contact: impl FnOnce(&[Vec3], &[Vec3], &[Real], &mut [Vec3]),
    ) -> Vec3 {
        self.vertex_forces.fill(Vec3::zeros());
        contact(
            self.body.positions(),
            self.body.velocities(),
            self.body.masses(),
            &mut self.vertex_forces,
        );
        let mut total = Vec3::zeros();
        for (i, f) in self.vertex_forces.iter().enumerate() {
            if *f != Vec3::zeros() {
                self.body.add_vertex_force(i, *f);
                total += f;
            }
        }
        total
    }
}

/// Scratch memory of [`couple_fluid`], kept between steps.
#[derive(Clone, Debug, Default)]
pub struct CouplingScratch {
    masses: Vec<Real>,
    images: Vec<Vec3>,
}

/// Applies every body's surface to every fluid particle through its contact
/// law (eqs. 10-22) and loads the bodies with the reactions (section 3.3):
/// `f_c / m` is added to `accelerations[i]`, `−f_c` is summed on the
/// triangle of the contact, and each body's triangle sums go through
/// [`SimplexBody::apply_triangle_forces`]. Call after
/// [`DeformableBody::clear_loads`]. Particles of mass `mass` (kg) meet each
/// body through their image nearest to it along the axes where `period`
/// (m) is positive. `velocities` are the particle velocities the contact
/// damping sees; `dt` (s) the step the accelerations act over (friction
/// cap). Returns the number of contacts.
#[allow(clippy::too_many_arguments)]
pub fn couple_fluid(
    bodies: &mut [DeformableBody],
    positions: &[Vec3],
    velocities: &[Vec3],
    mass: Real,
    period: Vec3,
    dt: Real,
    accelerations: &mut [Vec3],
    scratch: &mut CouplingScratch,
) -> usize {
    scratch.masses.resize(positions.len(), mass);
    let periodic = period.iter().any(|&p| p > 0.0);
    let mut count = 0;
    for b in bodies.iter_mut() {
        let seen = if periodic {
            scratch.images.clear();
            scratch
                .images
                .extend(positions.iter().map(|&r| b.nearest_image(r, period)));
            &scratch.images
        } else {
            positions
        };
        let surface = [ContactSurface {
            surface: &b.surface,
            law: b.law,
        }];
        let contacts = apply_contacts(
            &surface,
            seen,
            velocities,
            &scratch.masses,
            dt,
            accelerations,
        );
        for c in &contacts {
            b.triangle_forces[c.element as usize] -= c.force;
            b.fluid_force -= c.force;
        }
        b.fluid_contacts = contacts.len();
        count += contacts.len();
        b.body
            .apply_triangle_forces(&b.triangle_forces)
            .expect("one force per triangle by construction");
    }
    count
}

/// Largest stable world step (s) for fluid particles of mass
/// `particle_mass` (kg) against a body surface of `material` whose lightest
/// vertex weighs `vertex_mass` (kg): the wall limit
/// [`CompliantMaterial::max_stable_dt`] for the reduced mass
/// `m_p m_v / (m_p + m_v)`, since both sides of the contact move. The body's
/// internal springs do not enter: the body sub-steps them.
pub fn contact_dt_limit(material: &CompliantMaterial, particle_mass: f64, vertex_mass: f64) -> f64 {
    let reduced = particle_mass * vertex_mass / (particle_mass + vertex_mass);
    material.max_stable_dt(reduced)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::body::SimplexBodyParams;

    fn ball(subdivision: u32) -> DeformableBody {
        let body = SimplexBody::new(&SimplexBodyParams {
            radius: 0.05,
            subdivision,
            ..SimplexBodyParams::default()
        })
        .unwrap();
        DeformableBody::new(body, CompliantMaterial::default().law(0.01)).unwrap()
    }

    #[test]
    fn winding_number_is_one_inside_and_zero_outside() {
        let b = ball(1);
        assert!((b.winding_number(Vec3::zeros()) - 1.0).abs() < 1e-4);
        assert!((b.winding_number(Vec3::new(0.03, -0.02, 0.01)) - 1.0).abs() < 1e-4);
        assert!(b.winding_number(Vec3::new(0.2, 0.0, 0.0)).abs() < 1e-4);
        // The faceted surface's top along z (a face, or the vertices around it).
        let top = b.surface().bounds().1.z;
        assert!(b.contains(Vec3::new(0.0, 0.0, 0.9 * top)));
        assert!(!b.contains(Vec3::new(0.0, 0.0, 1.1 * top)));
        // Just outside, within the contact distance (half of 1 cm).
        assert!(b.overlaps(Vec3::new(0.0, 0.0, top + 0.004)));
        assert!(!b.overlaps(Vec3::new(0.0, 0.0, top + 0.006)));
    }

    #[test]
    fn fluid_and_body_forces_are_opposite_contact_by_contact() {
        let mut bodies = vec![ball(2)];
        // A shell of particles just inside the contact distance, moving in.
        let mut positions = Vec::new();
        for i in 0..200 {
            let z = 1.0 - 2.0 * (i as f32 + 0.5) / 200.0;
            let phi = i as f32 * 2.399_963;
            let s = (1.0 - z * z).sqrt();
            positions.push(Vec3::new(s * phi.cos(), s * phi.sin(), z) * 0.053);
        }
        let velocities: Vec<Vec3> = positions.iter().map(|x| -x * 2.0).collect();
        let mut acc = vec![Vec3::zeros(); positions.len()];
        bodies[0].clear_loads();
        let n = couple_fluid(
            &mut bodies,
            &positions,
            &velocities,
            1e-3,
            Vec3::zeros(),
            1e-4,
            &mut acc,
            &mut CouplingScratch::default(),
        );
        assert!(n > 150, "{n} contacts");
        let on_fluid: Vec3 = acc.iter().map(|a| a * 1e-3).sum();
        let b = &bodies[0];
        let scale: Real = acc.iter().map(|a| a.norm() * 1e-3).sum();
        assert!((on_fluid + b.fluid_force).norm() <= 1e-5 * scale);
        // The particles push inward: the body's vertex pressure is positive.
        let p = b.body.vertex_pressure();
        assert!(p.iter().sum::<f32>() > 0.0);
    }

    #[test]
    fn probe_press_on_vertices_is_opposite_to_its_reaction() {
        use crate::sim::probe::{Probe, ProbeContact, ProbeShape};
        let mut b = ball(1);
        let top = *b
            .body
            .positions()
            .iter()
            .max_by(|p, q| p.z.total_cmp(&q.z))
            .unwrap();
        let law = CompliantMaterial::default().law(0.01);
        // A 1 cm probe sunk 2 mm into the highest vertex, moving down.
        let centre = top + Vec3::z() * (0.01 + law.contact_distance - 0.002);
        let mut probe = Probe::<3> {
            shape: ProbeShape::Sphere,
            radius: 0.01,
            half_axis: Vec3::zeros(),
            law,
            position: centre,
            velocity: Vec3::new(0.0, 0.0, -0.1),
            target: centre,
            added_mass: 0.0,
            immersed_contacts: Real::INFINITY,
            rest_position: centre,
            max_speed: 1.0,
            active: true,
            pressure_solved: false,
            contact: ProbeContact::default(),
        };
        b.clear_loads();
        b.press(&mut probe, 1e-4);
        assert!(probe.contact.contacts > 0);
        assert!(b.probe_force.z < 0.0, "the probe pushes the ball down");
        assert!((b.probe_force + probe.contact.force).norm() <= 1e-6 * b.probe_force.norm());
    }

    #[test]
    fn periodic_image_is_the_one_nearest_the_body() {
        let b = ball(0);
        let period = Vec3::new(0.24, 0.0, 0.0);
        let r = Vec3::new(0.2, 0.3, 0.0);
        assert_eq!(b.nearest_image(r, period), Vec3::new(0.2 - 0.24, 0.3, 0.0));
        assert_eq!(b.nearest_image(r, Vec3::zeros()), r);
        let shift = b.home_shift(Vec3::new(0.1, 0.0, 0.0), period);
        assert!((shift.x - 0.24).abs() < 1e-6 && shift.y == 0.0);
    }

    #[test]
    fn reduced_mass_lowers_the_contact_step() {
        let m = CompliantMaterial::default();
        let wall = m.max_stable_dt(1e-3);
        assert!((contact_dt_limit(&m, 1e-3, 1e-3) - wall / 2f64.sqrt()).abs() < 1e-12);
        assert!(contact_dt_limit(&m, 1e-3, 1e6) <= wall);
    }
}
