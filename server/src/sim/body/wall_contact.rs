//! Deformable bodies meet the walls directly (paper sections 3.2-3.3): every
//! vertex is pushed out of every wall surface by the compliant contact law
//! the fluid meets (eqs. 10-22: normal spring-dashpot and Coulomb friction),
//! treated like a fluid particle of the vertex's mass, exactly as a probe
//! presses the vertices ([`DeformableBody::load_vertices`]).
//!
//! - Geometry: the wall's own surfaces (box faces, planes, tubes, meshes),
//!   whatever model the fluid meets it through, so boundary-particle walls
//!   stop bodies at the same place as compliant ones. A moving wall's
//!   surfaces carry its velocity, which enters the relative velocity
//!   `ẋ = v − ṗ_c` (eq. 13).
//! - Material: a compliant wall's `k_s`, `b_s`, `μ_k`; a boundary-particle
//!   wall has no contact material, so each body meets it with its own
//!   surface material (the `k_s`, `b_s`, `μ_k` the fluid meets on the body).
//! - Contact distance: [`DeformableBody::wall_contact_distance`].
//! - Timing: as for the probe, the forces are evaluated at the end of a world
//!   step and held over the next one (all its body sub-steps); the world step
//!   is bounded by [`DeformableBody::wall_dt_limit`], the explicit limit of
//!   the contact for the lightest vertex (walls are kinematic, so the vertex
//!   mass alone), which keeps the held contact force stable and resolved
//!   (six steps per half-period of a vertex on the wall). Like any explicit
//!   penalty contact it is not exactly energy-conserving at contact onset
//!   and release: a ball thrown at a nearly undamped wall (`b_s = 0.01`,
//!   damping ratio 0.003 for its vertices) came back 1 % faster than it
//!   hit; at the default `b_s = 0.5` (ratio 0.14) its restitution is 0.95.
//! - Reaction: walls are kinematic (infinitely massive); the opposite of
//!   every contact force is added to its wall's force.

use super::coupling::DeformableBody;
use crate::sim::boundary::compliant::{ContactLaw, ContactSurface, apply_contacts};
use crate::sim::boundary::geometry::Surface;
use crate::sim::{Real, Vec3};

/// A wall surface as the vertices of deformable bodies meet it (in a
/// `D`-dimensional world; bodies meet walls only in 3D).
#[derive(Clone, Copy)]
pub struct BodyWall<'a, const D: usize> {
    /// The wall's geometry, where the wall is now, with its velocity.
    pub surface: &'a dyn Surface<D>,
    /// The wall's material (its `contact_distance` is not used); `None` for
    /// a boundary-particle wall: each body meets it with its own surface
    /// material.
    pub material: Option<ContactLaw>,
    /// Index of the wall that takes the reaction in the `wall_forces` given
    /// to [`DeformableBody::meet_walls`].
    pub wall: usize,
}

impl DeformableBody {
    /// The contact law between this body's vertices and a wall of
    /// `material` (`None`: the body's own surface material): its `k_s`,
    /// `b_s`, `μ_k` at the body's [`Self::wall_contact_distance`].
    pub fn wall_law(&self, material: Option<ContactLaw>) -> ContactLaw {
        ContactLaw {
            contact_distance: self.wall_contact_distance,
            implicit: false,
            ..material.unwrap_or(self.law)
        }
    }

    /// Largest stable world step (s) for the body's lightest vertex against
    /// walls of `materials` (see [`Self::wall_law`]):
    /// [`ContactLaw::max_stable_dt`] of the vertex mass alone, since walls
    /// are kinematic. Infinite without walls.
    pub fn wall_dt_limit(&self, materials: impl IntoIterator<Item = Option<ContactLaw>>) -> f64 {
        let vertex_mass = self.body.lightest_vertex_mass();
        materials
            .into_iter()
            .map(|m| self.wall_law(m).max_stable_dt(f64::from(vertex_mass)))
            .fold(f64::INFINITY, f64::min)
    }

    /// Pushes every vertex out of every wall: the contact law
    /// ([`Self::wall_law`], eqs. 10-22) on each vertex within reach of a
    /// surface, as on a particle of the vertex's mass at the vertex position
    /// shifted by `shift` (m; the periodic shift that brings the body home
    /// into the walls' domain, zero otherwise), held on the vertex over the
    /// next step `dt` (s; friction cap). The opposite of every contact force
    /// is added to `wall_forces[wall]` of its surface; the sum of the
    /// forces on the body is [`Self::wall_force`]. Call after
    /// [`Self::clear_loads`]. Returns the number of contacts.
    pub fn meet_walls(
        &mut self,
        walls: &[BodyWall<'_, 3>],
        shift: Vec3,
        dt: Real,
        wall_forces: &mut [Vec3],
    ) -> usize {
        let surfaces: Vec<ContactSurface<'_, 3>> = walls
            .iter()
            .map(|w| ContactSurface {
                surface: w.surface,
                law: self.wall_law(w.material),
            })
            .collect();
        let (mut shifted, mut accelerations) = std::mem::take(&mut self.wall_scratch);
        let mut count = 0;
        let force = self.load_vertices(|x, v, m, forces| {
            shifted.clear();
            shifted.extend(x.iter().map(|r| r + shift));
            accelerations.clear();
            accelerations.resize(x.len(), Vec3::zeros());
            let contacts = apply_contacts(&surfaces, &shifted, v, m, dt, &mut accelerations);
            for c in &contacts {
                forces[c.particle as usize] += c.force;
                wall_forces[walls[c.surface as usize].wall] -= c.force;
            }
            count = contacts.len();
        });
        self.wall_force += force;
        self.wall_contacts += count;
        self.wall_scratch = (shifted, accelerations);
        count
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::body::{SimplexBody, SimplexBodyParams};
    use crate::sim::boundary::compliant::CompliantMaterial;
    use crate::sim::boundary::geometry::TriSurface;

    /// A 2 m square floor at height `z`, normal +z, moving at `velocity`.
    fn floor(z: Real, velocity: Vec3) -> TriSurface {
        let corners = vec![
            Vec3::new(-1.0, -1.0, z),
            Vec3::new(1.0, -1.0, z),
            Vec3::new(1.0, 1.0, z),
            Vec3::new(-1.0, 1.0, z),
        ];
        let mut s = TriSurface::new(corners.clone(), vec![[0, 1, 2], [0, 2, 3]]).unwrap();
        s.update_vertices(&corners, &[velocity; 4]);
        s
    }

    /// Height of the body's lowest vertex (m).
    fn lowest(b: &DeformableBody) -> Real {
        b.body
            .positions()
            .iter()
            .map(|x| x.z)
            .fold(Real::INFINITY, Real::min)
    }

    fn ball(contact_distance: Real) -> DeformableBody {
        let body = SimplexBody::new(&SimplexBodyParams {
            radius: 0.05,
            subdivision: 1,
            ..SimplexBodyParams::default()
        })
        .unwrap();
        DeformableBody::new(
            body,
            CompliantMaterial::default().law(2.0 * contact_distance),
        )
        .unwrap()
    }

    #[test]
    fn vertices_below_a_floor_are_pushed_up_by_k_s_times_depth_and_the_wall_takes_minus_it() {
        let mut b = ball(0.0);
        let edge = b.wall_contact_distance;
        assert!(edge > 0.0 && edge < 0.01, "a tenth of the edges: {edge}");
        let low = lowest(&b);
        // The floor 1 mm above the lowest vertices.
        let s = floor(low + 1e-3, Vec3::zeros());
        let material = CompliantMaterial {
            k_s: 2e3,
            b_s: 0.0,
            ..CompliantMaterial::default()
        }
        .law(0.01);
        let walls = [BodyWall {
            surface: &s,
            material: Some(material),
            wall: 1,
        }];
        let mut forces = vec![Vec3::zeros(); 2];
        b.clear_loads();
        let n = b.meet_walls(&walls, Vec3::zeros(), 1e-4, &mut forces);
        assert!(n > 0 && n == b.wall_contacts);
        // At rest, frictionless: k_s (d_c + depth) straight up per vertex.
        let expected: Real = b
            .body
            .positions()
            .iter()
            .map(|x| material.k_s * (edge - (x.z - low - 1e-3)).max(0.0))
            .sum();
        assert!((b.wall_force.z - expected).abs() < 1e-4 * expected);
        assert!(b.wall_force.xy().norm() < 1e-4 * expected);
        assert_eq!(forces[0], Vec3::zeros());
        assert!((forces[1] + b.wall_force).norm() < 1e-5 * expected);
        // The contact distance is the body surface's when it has one.
        assert_eq!(ball(0.003).wall_contact_distance, 0.003);
    }

    #[test]
    fn moving_wall_velocity_and_periodic_shift_enter_the_contact() {
        let mut b = ball(0.002);
        let low = lowest(&b);
        // A floor level with the lowest vertex, rising at 1 m/s.
        let s = floor(low, Vec3::new(0.0, 0.0, 1.0));
        let law = CompliantMaterial::default().law(0.01);
        let walls = [BodyWall {
            surface: &s,
            material: None,
            wall: 0,
        }];
        let mut moving = [Vec3::zeros()];
        b.clear_loads();
        b.meet_walls(&walls, Vec3::zeros(), 1e-4, &mut moving);
        // At rest on a rising floor: the dashpot adds b_s · 1 m/s per vertex in contact.
        let n = b.wall_contacts as Real;
        let spring: Real = b
            .body
            .positions()
            .iter()
            .map(|x| law.k_s * (0.002 - (x.z - low)).max(0.0))
            .sum();
        assert!((b.wall_force.z - (spring + n * law.b_s)).abs() < 1e-4 * b.wall_force.z);
        assert!((moving[0] + b.wall_force).norm() < 1e-5 * b.wall_force.norm());
        // Seen shifted 1 m up (a periodic image away from the floor): no contact.
        let mut none = [Vec3::zeros()];
        b.clear_loads();
        assert_eq!(
            b.meet_walls(&walls, Vec3::new(0.0, 0.0, 1.0), 1e-4, &mut none),
            0
        );
        assert_eq!(b.wall_force, Vec3::zeros());
    }

    #[test]
    fn wall_step_limit_is_the_vertex_mass_alone() {
        let b = ball(0.002);
        let m = f64::from(b.body.masses()[0]);
        let stiff = CompliantMaterial {
            k_s: 4e4,
            ..CompliantMaterial::default()
        };
        let limit = b.wall_dt_limit([None, Some(stiff.law(0.01))]);
        assert_eq!(limit, stiff.max_stable_dt(m));
        assert_eq!(b.wall_dt_limit([]), f64::INFINITY);
        assert_eq!(
            b.wall_dt_limit([None]),
            CompliantMaterial::default().max_stable_dt(m)
        );
    }
}
