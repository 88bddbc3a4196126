//! The haptic probe inside the simulation: a kinematic rigid sphere or
//! capsule driven along the proxy's path. Under the paper's WCSPH its
//! surface pushes fluid particles through the same compliant contact law as
//! a wall (eqs. 10-22), and the opposite of all those forces is the fluid's
//! force on the probe; an implicit method holds it instead as a moving
//! boundary in its pressure solve ([`Probe::boundary_samples`]). Body
//! vertices meet its surface law under either.

use super::boundary::compliant::{CompliantMaterial, ContactLaw, ContactResponse};
use super::dfsph::BOUNDARY_LAYERS;
use super::{Real, VecD};
use nalgebra::SMatrix;
use rayon::prelude::*;
use serde::Deserialize;

/// Shape of the probe tip.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ProbeShape {
    /// A ball of the probe's radius around its position.
    #[default]
    Sphere,
    /// A tool: the segment of length `length` along `axis` through the
    /// probe's position, swept by the radius.
    Capsule,
}

/// The `[probe]` section of a scene.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ProbeSpec {
    /// Tip shape. Default sphere.
    pub shape: ProbeShape,
    /// Radius (m). Default 0.01.
    pub radius: f64,
    /// Capsule segment length (m). Default 0.05.
    pub length: f64,
    /// Capsule axis (unit vector after normalisation). Default +z (last axis).
    pub axis: Option<Vec<f64>>,
    /// Where probes start and where a released probe is parked (m); the
    /// parked probe touches nothing as long as this is outside the fluid.
    pub rest_position: Vec<f64>,
    /// How many probes (clients) may touch the scene at once. Default 2.
    pub count: usize,
    /// Speed limit of the kinematic probe (m/s): a target that jumps is
    /// approached at this speed instead of teleporting through the fluid.
    /// Default 2.
    pub max_speed: f64,
    /// Surface material of the probe (k_s, b_s, μ_k, contact distance).
    pub material: CompliantMaterial,
}

impl Default for ProbeSpec {
    fn default() -> Self {
        Self {
            shape: ProbeShape::Sphere,
            radius: 0.01,
            length: 0.05,
            axis: None,
            rest_position: vec![0.0, 0.0, 0.5],
            count: 2,
            max_speed: 2.0,
            material: CompliantMaterial::default(),
        }
    }
}

/// The fluid's action on a probe in the last step, and its linearisation
/// for the haptic contact model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProbeContact<const D: usize> {
    /// Force of the fluid (and the bodies) on the probe (N; N/m in 2D).
    pub force: VecD<D>,
    /// `Σ k_s N` over the penalty contacts (N/m): symmetric PSD. A probe
    /// held in an implicit method's pressure solve has none with the fluid.
    pub stiffness: SMatrix<Real, D, D>,
    /// `Σ b_s N` over the penalty contacts (N·s/m): symmetric PSD.
    pub damping: SMatrix<Real, D, D>,
    /// Number of fluid particles within the surface's contact distance
    /// (and body vertices in contact).
    pub contacts: usize,
    /// Added mass of the fluid around the probe (kg; kg/m in 2D) that the
    /// haptic proxy carries: for a probe held in an implicit method's
    /// pressure solve, whose answer reaches the proxy a long step late, the
    /// probe's [`Probe::added_mass`] times its immersed fraction
    /// `min(1, contacts / Probe::immersed_contacts)`; 0 under an explicit
    /// method, whose steps are a fraction of the contact's period.
    pub added_mass: Real,
}

impl<const D: usize> Default for ProbeContact<D> {
    fn default() -> Self {
        Self {
            force: VecD::<D>::zeros(),
            stiffness: SMatrix::zeros(),
            damping: SMatrix::zeros(),
            contacts: 0,
            added_mass: 0.0,
        }
    }
}

impl<const D: usize> ProbeContact<D> {
    /// Adds the reaction of one penalty contact whose point stays where it
    /// is until the next model (a body vertex; a fluid particle under an
    /// explicit method, whose step the contact itself bounds to a fraction
    /// of its period `2π sqrt(m/k_s)`): its force on the touched point is
    /// `c.force`, and its stiffness and damping enter the linearisation.
    #[inline]
    fn add(&mut self, c: &ContactResponse<D>) {
        self.force -= c.force;
        self.stiffness += c.stiffness;
        self.damping += c.damping;
        self.contacts += 1;
    }
}

/// One kinematic probe.
#[derive(Clone, Debug, PartialEq)]
pub struct Probe<const D: usize> {
    /// Shape.
    pub shape: ProbeShape,
    /// Radius (m).
    pub radius: Real,
    /// Half the capsule segment, along the axis (m); zero for a sphere.
    pub half_axis: VecD<D>,
    /// Contact law of its surface.
    pub law: ContactLaw,
    /// Position (m).
    pub position: VecD<D>,
    /// Velocity (m/s).
    pub velocity: VecD<D>,
    /// Added mass of the probe fully immersed, `C_m ρ0 V` (kg; kg/m in
    /// 2D): `C_m = 1/2` for a sphere (and, a bound, for a capsule), 1 for
    /// a disc in 2D; 0 without fluid.
    pub added_mass: Real,
    /// Fluid contacts of a fully immersed probe: one layer of particles at
    /// the fluid's spacing over its surface swollen by half the contact
    /// distance (measured around a 3-spacing sphere at rest in
    /// `haptic_default` 8 cm deep: 168 contacts against this count's 133,
    /// so a probe deep in the water counts as fully immersed).
    pub immersed_contacts: Real,
    /// Where it heads (the proxy position) (m); its velocity is that of
    /// reaching the target ([`Probe::advance`]).
    pub target: VecD<D>,
    /// Parking position (m).
    pub rest_position: VecD<D>,
    /// Speed limit (m/s).
    pub max_speed: Real,
    /// Whether a client drives it.
    pub active: bool,
    /// Whether the fluid method holds the probe in its pressure solve as a
    /// moving boundary ([`Probe::boundary_samples`]; an implicit method):
    /// the fluid's force on it is then the solve's pressure, which carries
    /// buoyancy and drag, and its surface law presses only body vertices.
    /// Otherwise the surface law pushes the fluid particles too.
    pub pressure_solved: bool,
    /// Result of the last step.
    pub contact: ProbeContact<D>,
}

impl<const D: usize> Probe<D> {
    /// The closest point of the probe's core (its centre, or the capsule
    /// segment) to `r`.
    #[inline]
    fn core_point(&self, r: &VecD<D>) -> VecD<D> {
        match self.shape {
            ProbeShape::Sphere => self.position,
            ProbeShape::Capsule => {
                let a = self.position - self.half_axis;
                let ab = self.half_axis * 2.0;
                let t =
                    ((r - a).dot(&ab) / ab.norm_squared().max(Real::MIN_POSITIVE)).clamp(0.0, 1.0);
                a + ab * t
            }
        }
    }

    /// Moves the probe toward its target over `dt` (s): it takes the
    /// velocity that would reach the target in one step, limited to
    /// `max_speed`, so it follows a smooth proxy exactly and a jumping one
    /// at bounded speed.
    pub fn advance(&mut self, dt: f64) {
        let dt = dt as Real;
        let to_target = self.target - self.position;
        let mut v = to_target / dt;
        let speed = v.norm();
        if speed > self.max_speed {
            v *= self.max_speed / speed;
        }
        self.velocity = v;
        self.position += v * dt;
    }

    /// The probe surface's contact response (eqs. 10-22) on a point of mass
    /// `mass` (kg) at `r` moving at `v` under its other accelerations `held`
    /// ([`ContactLaw::respond`]), `None` out of reach.
    #[inline]
    fn contact_on(
        &self,
        r: &VecD<D>,
        v: &VecD<D>,
        held: &VecD<D>,
        mass: Real,
        dt: Real,
    ) -> Option<ContactResponse<D>> {
        let reach = self.radius + self.law.contact_distance;
        let core = self.core_point(r);
        let d = r - core;
        let d2 = d.norm_squared();
        if d2 >= reach * reach {
            return None;
        }
        let dist = d2.sqrt();
        let normal = if dist > 0.0 {
            d / dist
        } else {
            let mut up = VecD::<D>::zeros();
            up[D - 1] = 1.0;
            up
        };
        let surface_point = core + normal * self.radius;
        self.law.respond(
            &(r - surface_point),
            &normal,
            &(v - self.velocity),
            held,
            mass,
            dt,
        )
    }

    /// Adds the probe surface's contact acceleration (eqs. 10-22, divided by
    /// the particle mass for eq. 4) to every fluid particle within reach, and
    /// records the reaction on the probe with its linearisation (replacing
    /// the last step's contact).
    pub fn push_particles(
        &mut self,
        positions: &[VecD<D>],
        velocities: &[VecD<D>],
        mass: Real,
        dt: Real,
        accelerations: &mut [VecD<D>],
    ) {
        let probe = &*self;
        let zero = ProbeContact::<D>::default;
        self.contact = accelerations
            .par_iter_mut()
            .zip(positions.par_iter().zip(velocities.par_iter()))
            .with_min_len(1024)
            .fold(zero, |mut acc, (a, (r, v))| {
                if let Some(c) = probe.contact_on(r, v, a, mass, dt) {
                    *a += c.force / mass;
                    acc.add(&c);
                }
                acc
            })
            .reduce(zero, |mut a, b| {
                a.force += b.force;
                a.stiffness += b.stiffness;
                a.damping += b.damping;
                a.contacts += b.contacts;
                a
            });
    }

    /// Presses the probe on a set of points (the vertices of a deformable
    /// body), each treated as a particle of its own mass (kg): adds the
    /// contact force (N) on every point within reach to `forces` and adds
    /// the reactions to the probe's current contact (after
    /// [`Self::push_particles`] or [`Self::count_immersion`], or after
    /// resetting [`Self::contact`] when there is no fluid). Serial: a body has few vertices.
    ///
    /// # Panics
    /// If the slices differ in length.
    pub fn press_points(
        &mut self,
        positions: &[VecD<D>],
        velocities: &[VecD<D>],
        masses: &[Real],
        dt: Real,
        forces: &mut [VecD<D>],
    ) {
        assert_eq!(positions.len(), velocities.len(), "velocities length");
        assert_eq!(positions.len(), masses.len(), "masses length");
        assert_eq!(positions.len(), forces.len(), "forces length");
        for (((r, v), &m), f) in positions.iter().zip(velocities).zip(masses).zip(forces) {
            if let Some(c) = self.contact_on(r, v, &VecD::<D>::zeros(), m, dt) {
                *f += c.force;
                self.contact.add(&c);
            }
        }
    }

    /// For a probe held in the fluid method's pressure solve
    /// ([`Self::pressure_solved`]): counts the fluid particles at `positions`
    /// within the surface's contact distance, and sets the contact's added
    /// mass from the immersed fraction they give (replacing the last
    /// step's contact; the solve's force is added after the step).
    pub fn count_immersion(&mut self, positions: &[VecD<D>]) {
        let reach = self.radius + self.law.contact_distance;
        let probe = &*self;
        let contacts = positions
            .par_iter()
            .with_min_len(1024)
            .filter(|r| (*r - probe.core_point(r)).norm_squared() < reach * reach)
            .count();
        let immersed = (contacts as Real / self.immersed_contacts).min(1.0);
        self.contact = ProbeContact {
            contacts,
            added_mass: self.added_mass * immersed,
            ..ProbeContact::default()
        };
    }

    /// Boundary particles that stand for the probe in a pressure solve
    /// (offsets from its position, m), at the fluid spacing `spacing` (m):
    /// [`BOUNDARY_LAYERS`] spherical shells (circles in 2D) a spacing apart,
    /// the outermost [`PROBE_SHELL_DEPTH`] spacings inside the surface.
    /// Each shell holds one sample per `spacing^(D−1)` of its area (a
    /// Fibonacci lattice on a sphere, equal angles on a circle); a probe
    /// too small for a shell is its centre alone.
    ///
    /// # Panics
    /// For a capsule (scenes reject it with an implicit method).
    pub fn boundary_samples(&self, spacing: Real) -> Vec<VecD<D>> {
        assert_eq!(self.shape, ProbeShape::Sphere, "sphere probes only");
        let mut out = Vec::new();
        for r in shell_radii(self.radius, spacing) {
            shell(r, spacing, &mut out);
        }
        if out.is_empty() {
            out.push(VecD::<D>::zeros());
        }
        out
    }
}

/// How many points [`Probe::boundary_samples`] gives a sphere probe of
/// `radius` at the fluid spacing `spacing` (m), counted in `f64` without
/// building them (the scene's memory estimate, `scene/memory.rs`).
pub fn boundary_sample_count<const D: usize>(radius: f64, spacing: f64) -> f64 {
    let (r, dx) = (radius as Real, spacing as Real);
    let n: f64 = shell_radii(r, dx)
        .map(|r| shell_points::<D>(f64::from(r), spacing))
        .sum();
    n.max(1.0)
}

/// The radii of a sphere probe's boundary shells (m): [`BOUNDARY_LAYERS`]
/// a spacing apart from [`PROBE_SHELL_DEPTH`] spacings below its surface,
/// down to a quarter spacing from the centre.
fn shell_radii(radius: Real, spacing: Real) -> impl Iterator<Item = Real> {
    (0..BOUNDARY_LAYERS)
        .map(move |layer| radius - (PROBE_SHELL_DEPTH + layer as Real) * spacing)
        .take_while(move |&r| r >= 0.25 * spacing)
}

/// Points on one shell of radius `r` at spacing `dx` (m): `2πr/Δx` on a
/// circle, `4πr²/Δx²` on a sphere, rounded, at least one.
fn shell_points<const D: usize>(r: f64, dx: f64) -> f64 {
    use std::f64::consts::PI;
    let n = if D == 2 {
        2.0 * PI * r / dx
    } else {
        4.0 * PI * r * r / (dx * dx)
    };
    n.round().max(1.0)
}

/// Depth (in fluid spacings) below a probe's surface of the outermost
/// shell of its boundary particles ([`Probe::boundary_samples`]), which
/// sets where the fluid stops, and so the volume it displaces: the fluid
/// settles where its summed density is `ρ0`, closer to a convex shell than
/// to a flat wall's first layer ([`super::dfsph::BOUNDARY_GAP`] − 1/2 =
/// 0.65 spacings behind the wall). Measured on the 3 cm probe held 3.5 cm
/// deep in `haptic_default` (1 cm spacing, `h = Δx`), the fluid's force
/// over ρ0 g V: 0.85 at 0.65, 1.13 at 0.35, 1.48 at 0.05; 1.00 at this
/// depth (1.075 for a 2 cm probe, two spacings).
pub const PROBE_SHELL_DEPTH: Real = 0.49;

/// Appends points on the sphere (circle in 2D) of radius `r` (m) about the
/// origin, one per `spacing^(D−1)` of its area: a Fibonacci lattice in 3D
/// (rows of equal area, the golden angle between successive points), equal
/// angles in 2D.
fn shell<const D: usize>(r: Real, spacing: Real, out: &mut Vec<VecD<D>>) {
    use std::f64::consts::PI;
    let (r, dx) = (f64::from(r), f64::from(spacing));
    let n = shell_points::<D>(r, dx) as usize;
    if D == 2 {
        out.extend((0..n).map(|i| {
            let a = 2.0 * PI * i as f64 / n as f64;
            VecD::<D>::from_fn(|k, _| (r * if k == 0 { a.cos() } else { a.sin() }) as Real)
        }));
    } else {
        let golden = PI * (3.0 - 5f64.sqrt());
        out.extend((0..n).map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let rho = (1.0 - z * z).sqrt();
            let a = golden * i as f64;
            let p = [rho * a.cos(), rho * a.sin(), z];
            VecD::<D>::from_fn(|k, _| (r * p[k]) as Real)
        }));
    }
}
