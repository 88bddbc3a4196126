//! Whole-run checks of the stability suite (issue 6, part 2): after every
//! solver step a [`Monitor`] asserts that the world is finite, contained and
//! not creating energy, and [`check_device_force`] asserts that what a
//! device is asked to render is finite and within its profile.
//!
//! **Energy bound.** With the uniform body acceleration `g` (gravity plus
//! body force), potential `Φ = −Σ m g·x`, and the Tait internal energy
//! `U = Σ m e(ρ)`, `e(ρ) = ∫_{ρ0}^{ρ} p/ρ'² dρ' ≥ 0` (eq. 8), the
//! semi-discrete SPH of eqs. (4)-(5) conserves `K + Φ + U`; artificial
//! viscosity (eq. 7), wall damping and friction only remove energy, and wall
//! springs only store it. So at every step
//! `K(t) + Φ(t) + U(t) ≤ Φ(0) + U(0) + K(0) + W(t) + ε·E_scale`,
//! where `W` is the work the probes did on the fluid, bounded above per step
//! by `dt·max(P_start, P_end)` (the power `−F_probe·v_probe` at both ends of
//! the step), and `ε = ENERGY_TOLERANCE` of the scale
//! `E_scale = Φ(0) − Φ_min + U(0) + K(0) + W(t)` (`Φ_min` with every
//! particle at the domain's lowest point) absorbs the integrator's
//! `O(dt²)` energy error. Kinetic energy is then bounded by the energy put
//! in: `K(t) ≤ Φ(0) − Φ(t) + U(0) + K(0) + W(t) + ε·E_scale`.
//!
//! **Containment.** Every particle lies in the neighbour grid's domain and
//! is not behind a closed face of a box wall (beyond its plane, within its
//! extent), nor inside a probe, by more than [`SEARCH_DISTANCE_FACTOR`]
//! contact distances: a particle deeper than that has left the surface for
//! good (compliant walls stop searching there). Checked every step, a
//! particle tunnelling through a face is caught while it is behind it.

use nalgebra::Vector3;
use sphaptic_server::haptics::contact::ContactModel;
use sphaptic_server::haptics::device::DeviceProfile;
use sphaptic_server::haptics::proxy::{Proxy, ProxyOutput};
use sphaptic_server::runtime::{SceneSimulation, Simulation};
use sphaptic_server::scene::LoadedScene;
use sphaptic_server::scene::WallShape;
use sphaptic_server::sim::boundary::compliant::SEARCH_DISTANCE_FACTOR;
use sphaptic_server::sim::world::World;
use sphaptic_server::sim::{Real, Vec3, VecD};

/// Checks between renewals of the bodies' reference shapes.
pub const REFERENCE_PERIOD: u64 = 10;

/// Relative energy tolerance `ε` of the bound (module docs).
pub const ENERGY_TOLERANCE: f64 = 0.02;

/// A box wall: its corners and closed faces `(axis, max_side, coordinate)`.
struct BoxWall<const D: usize> {
    min: VecD<D>,
    max: VecD<D>,
    faces: Vec<(usize, bool, Real)>,
}

/// Watches one world over its whole run.
pub struct Monitor<const D: usize> {
    domain_min: VecD<D>,
    domain_max: VecD<D>,
    boxes: Vec<BoxWall<D>>,
    /// How far behind a surface a particle may be before it counts as
    /// escaped (m).
    tolerance: Real,
    e0: f64,
    phi_min: f64,
    work: f64,
    last_power: Vec<f64>,
    /// Body shapes of a recent check, against which triangles must not
    /// have flipped.
    references: Vec<Vec<Vec3>>,
    /// Largest `K(t)` seen (J; J/m in 2D).
    pub peak_kinetic: f64,
    /// Largest `(E(t) − E(0) − W(t)) / E_scale` seen: how close the run came
    /// to the energy bound (≤ [`ENERGY_TOLERANCE`] while it holds).
    pub peak_energy_excess: f64,
    /// Number of checks made.
    pub checks: u64,
}

/// Kinetic, potential and internal energy of the world's fluid and bodies
/// (J; J/m in 2D), potential measured from the origin: the fluid's `K`,
/// `Φ`, `U`, plus each body's kinetic energy, its gravitational potential
/// and the energy stored in its springs and gas.
pub fn energies<const D: usize>(world: &World<D>) -> (f64, f64, f64) {
    let g = world.body_acceleration.unwrap_or(VecD::<D>::zeros());
    let (mut kinetic, mut potential, mut internal) = (0.0, 0.0, 0.0);
    if let Some(sph) = &world.fluid {
        let p = &sph.particles;
        let m = f64::from(p.mass);
        kinetic += p.kinetic_energy();
        potential += p
            .positions
            .iter()
            .map(|x| -m * f64::from(g.dot(x)))
            .sum::<f64>();
        internal += p
            .densities
            .iter()
            .map(|&rho| sph.eos().map_or(0.0, |eos| m * eos.internal_energy(rho)))
            .sum::<f64>();
    }
    for b in &world.bodies {
        let body = &b.body;
        kinetic += body.kinetic_energy();
        internal += body.potential_energy();
        potential += body
            .positions()
            .iter()
            .zip(body.masses())
            .map(|(x, &m)| -f64::from(m) * (0..D).map(|k| f64::from(g[k] * x[k])).sum::<f64>())
            .sum::<f64>();
    }
    (kinetic, potential, internal)
}

impl<const D: usize> Monitor<D> {
    /// A monitor for `world`, freshly built from `loaded`; takes the
    /// closed faces of the scene's box walls for the containment check.
    pub fn new(loaded: &LoadedScene, world: &World<D>) -> Self {
        let (domain_min, domain_max, spacing, particles, mass) = match &world.fluid {
            Some(sph) => {
                let spec = sph.grid_spec();
                let max = spec.origin
                    + VecD::<D>::from_fn(|k, _| spec.dims[k] as Real * spec.cell_size[k]);
                let p = &sph.particles;
                (spec.origin, max, sph.spacing, p.len(), f64::from(p.mass))
            }
            None => (
                VecD::<D>::repeat(Real::NEG_INFINITY),
                VecD::<D>::repeat(Real::INFINITY),
                0.0,
                0,
                0.0,
            ),
        };
        let boxes = loaded
            .scene
            .walls
            .iter()
            .filter_map(|w| match &w.shape {
                WallShape::Box {
                    min,
                    max,
                    open_faces,
                } => Some(BoxWall {
                    min: VecD::<D>::from_fn(|k, _| min[k]),
                    max: VecD::<D>::from_fn(|k, _| max[k]),
                    faces: (0..D)
                        .flat_map(|axis| [(axis, false, min[axis]), (axis, true, max[axis])])
                        .filter(|(axis, side, _)| {
                            !open_faces
                                .iter()
                                .any(|f| f.axis == *axis && f.max_side == *side)
                        })
                        .collect(),
                }),
                _ => None,
            })
            .collect();
        let (k, phi, u) = energies(world);
        let g = world.body_acceleration.unwrap_or(VecD::<D>::zeros());
        // Lowest potential of one particle anywhere in the domain (zero
        // without fluid or gravity).
        let corner_min = if particles == 0 || g == VecD::<D>::zeros() {
            0.0
        } else {
            (0..1usize << D)
                .map(|c| {
                    let x = VecD::<D>::from_fn(|i, _| {
                        if c >> i & 1 == 1 {
                            domain_max[i]
                        } else {
                            domain_min[i]
                        }
                    });
                    -f64::from(g.dot(&x))
                })
                .fold(f64::INFINITY, f64::min)
        };
        Self {
            domain_min,
            domain_max,
            boxes,
            tolerance: SEARCH_DISTANCE_FACTOR * 0.5 * spacing,
            e0: k + phi + u,
            phi_min: corner_min * mass * particles as f64,
            work: 0.0,
            last_power: world.probes.iter().map(probe_power).collect(),
            references: world
                .bodies
                .iter()
                .map(|b| b.body.positions().to_vec())
                .collect(),
            peak_kinetic: k,
            peak_energy_excess: f64::NEG_INFINITY,
            checks: 0,
        }
    }

    /// Work the probes have done on the fluid so far (J; J/m in 2D).
    pub fn work(&self) -> f64 {
        self.work
    }

    /// Accounts for the step of `dt` seconds just taken (probe work), then
    /// checks the world; panics with the first violation, naming the time.
    pub fn after_step(&mut self, world: &World<D>, dt: f64) {
        for (probe, last) in world.probes.iter().zip(&mut self.last_power) {
            let now = probe_power(probe);
            self.work += dt * now.max(*last).max(0.0);
            *last = now;
        }
        if let Err(e) = self.check(world) {
            panic!("t = {:.6} s, step {}: {e}", world.time, world.steps);
        }
    }

    /// Every whole-run condition at the current state, or the first one
    /// broken.
    pub fn check(&mut self, world: &World<D>) -> Result<(), String> {
        self.checks += 1;
        self.check_bodies(world)?;
        let finite = |v: &VecD<D>| v.iter().all(|c| c.is_finite());
        self.check_probes(world)?;
        if world.wall_forces.iter().any(|f| !finite(f)) {
            return Err("a wall force is not finite".into());
        }
        if let Some(sph) = &world.fluid {
            self.check_particles(world, &sph.particles)?;
        }
        self.check_energy(world)
    }

    /// Every body finite, no triangle flipped since the last reference
    /// shape (renewed every [`REFERENCE_PERIOD`] checks, so a rolling body
    /// is not mistaken for an inverted one).
    fn check_bodies(&mut self, world: &World<D>) -> Result<(), String> {
        for (b, reference) in world.bodies.iter().zip(&mut self.references) {
            let body = &b.body;
            let finite = |v: &Vec3| v.iter().all(|c| c.is_finite());
            if !(body.positions().iter().all(finite) && body.velocities().iter().all(finite)) {
                return Err(format!("body `{}` is not finite", body.name()));
            }
            if !body.volume().is_finite() || body.volume() <= 0.0 {
                return Err(format!(
                    "body `{}` has volume {}",
                    body.name(),
                    body.volume()
                ));
            }
            if body.has_inverted_triangle(reference) {
                return Err(format!("body `{}` has an inverted triangle", body.name()));
            }
            if self.checks.is_multiple_of(REFERENCE_PERIOD) {
                reference.copy_from_slice(body.positions());
            }
        }
        Ok(())
    }

    /// Every probe finite and within its speed limit.
    fn check_probes(&self, world: &World<D>) -> Result<(), String> {
        let finite = |v: &VecD<D>| v.iter().all(|c| c.is_finite());
        for (i, probe) in world.probes.iter().enumerate() {
            if !(finite(&probe.position) && finite(&probe.velocity) && finite(&probe.contact.force))
            {
                return Err(format!("probe {i} is not finite"));
            }
            let speed = probe.velocity.norm();
            if speed > probe.max_speed * (1.0 + 1e-5) {
                return Err(format!(
                    "probe {i} moves at {speed} m/s, above its limit {}",
                    probe.max_speed
                ));
            }
        }
        Ok(())
    }

    /// Every particle finite, with positive density, in the domain, not
    /// behind a box face and not inside a probe.
    fn check_particles(
        &self,
        world: &World<D>,
        p: &sphaptic_server::sim::fluid::FluidParticles<D>,
    ) -> Result<(), String> {
        let finite = |v: &VecD<D>| v.iter().all(|c| c.is_finite());
        for i in 0..p.len() {
            if !(finite(&p.positions[i])
                && finite(&p.velocities[i])
                && finite(&p.accelerations[i])
                && p.densities[i].is_finite()
                && p.density_rates[i].is_finite())
            {
                return Err(format!("particle {} is not finite", p.ids[i]));
            }
            if p.densities[i] <= 0.0 {
                return Err(format!(
                    "particle {} has density {}",
                    p.ids[i], p.densities[i]
                ));
            }
        }
        let tol = self.tolerance;
        for (x, id) in p.positions.iter().zip(&p.ids) {
            if (0..D).any(|k| x[k] < self.domain_min[k] || x[k] > self.domain_max[k]) {
                return Err(format!("particle {id} at {x:?} left the domain"));
            }
            for b in &self.boxes {
                for &(axis, max_side, at) in &b.faces {
                    let behind = if max_side { x[axis] - at } else { at - x[axis] };
                    // Behind the face itself, not beside the box (splashed
                    // over an open side).
                    let on_face = (0..D)
                        .filter(|&k| k != axis)
                        .all(|k| x[k] >= b.min[k] - tol && x[k] <= b.max[k] + tol);
                    if behind > tol && on_face {
                        return Err(format!(
                            "particle {id} at {x:?} is {behind} m behind the box face {}{} at {at}",
                            if max_side { '+' } else { '-' },
                            ['x', 'y', 'z'][axis]
                        ));
                    }
                }
            }
            for (i, probe) in world.probes.iter().enumerate() {
                let inside = probe.radius - (x - probe.position).norm();
                if probe.half_axis == VecD::<D>::zeros() && inside > tol {
                    return Err(format!("particle {id} is {inside} m inside probe {i}"));
                }
            }
        }
        Ok(())
    }

    /// The energy bound of the module docs.
    fn check_energy(&mut self, world: &World<D>) -> Result<(), String> {
        let (k, phi, u) = energies(world);
        self.peak_kinetic = self.peak_kinetic.max(k);
        let scale = (self.e0 - self.phi_min) + self.work;
        let excess = (k + phi + u - self.e0 - self.work) / scale.max(f64::MIN_POSITIVE);
        self.peak_energy_excess = self.peak_energy_excess.max(excess);
        if excess > ENERGY_TOLERANCE {
            return Err(format!(
                "energy grew beyond what was put in: K + Φ + U = {:.4e} J > E(0) + W = {:.4e} J \
                 by {:.2} % of the scale {scale:.4e} J (K = {k:.4e} J)",
                k + phi + u,
                self.e0 + self.work,
                100.0 * excess
            ));
        }
        Ok(())
    }
}

/// Power the probe puts into the fluid, `−F_fluid→probe · v_probe` (W).
fn probe_power<const D: usize>(probe: &sphaptic_server::sim::probe::Probe<D>) -> f64 {
    -f64::from(probe.contact.force.dot(&probe.velocity))
}

/// The force a device is asked to render is finite and within its
/// profile's `max_force`.
pub fn check_device_force(force: &Vector3<f64>, profile: &DeviceProfile) -> Result<(), String> {
    if !force.iter().all(|c| c.is_finite()) {
        return Err(format!("device force {force:?} is not finite"));
    }
    let f = force.norm();
    if f > profile.max_force * (1.0 + 1e-12) {
        return Err(format!(
            "device force {f} N exceeds the {} limit {} N",
            profile.name, profile.max_force
        ));
    }
    Ok(())
}

/// A served scene without IPC: a [`Proxy`] ticked at the haptic rate and a
/// [`SceneSimulation`] stepped when the caller says, the probe following
/// the proxy and the proxy getting the probe's contact model, the way the
/// runtime's haptic and solver threads hand them over. Every device force
/// and every solver step is checked.
pub struct HapticRig {
    /// The simulation being served.
    pub sim: SceneSimulation,
    /// The proxy of probe 0.
    pub proxy: Proxy,
    /// Whole-run checks of the world.
    pub monitor: Monitor<3>,
    /// Haptic clock (s).
    pub now: f64,
    /// Haptic tick (s).
    pub tick: f64,
    /// Largest device force seen (N).
    pub peak_force: f64,
    /// Largest change of the device force between two ticks (N).
    pub peak_force_change: f64,
    last_force: Vector3<f64>,
    /// The model of the last step, for [`Self::solve_late`].
    pending: Option<ContactModel>,
}

impl HapticRig {
    /// The rig for a 3D scene with a `[probe]`, the proxy reset onto the
    /// device at `device` (m), ticking at 1 kHz.
    pub fn new(loaded: LoadedScene, device: Vector3<f64>) -> Self {
        let profile = loaded.scene.haptics.profile().expect("known device");
        let mut proxy = Proxy::new(&loaded.scene.haptics, profile);
        proxy.reset(device);
        let sim = SceneSimulation::new(loaded.clone()).expect("scene builds");
        let monitor = Monitor::new(&loaded, sim.world());
        Self {
            sim,
            proxy,
            monitor,
            now: 0.0,
            tick: 1e-3,
            peak_force: 0.0,
            peak_force_change: 0.0,
            last_force: Vector3::zeros(),
            pending: None,
        }
    }

    /// One haptic tick with the device at `device` moving at `velocity`;
    /// panics if the device force is not finite or above `max_force`.
    pub fn tick(&mut self, device: Vector3<f64>, velocity: Vector3<f64>) -> ProxyOutput {
        self.now += self.tick;
        let out = self.proxy.step(&device, &velocity, self.now, self.tick);
        if let Err(e) = check_device_force(&out.force, &self.proxy.profile()) {
            panic!("haptic t = {:.4} s: {e}", self.now);
        }
        self.peak_force = self.peak_force.max(out.force.norm());
        self.peak_force_change = self
            .peak_force_change
            .max((out.force - self.last_force).norm());
        self.last_force = out.force;
        out
    }

    /// Hands the proxy state to probe 0, steps the solver until its time
    /// reaches the haptic clock (at most `max_steps` steps, so a solver
    /// that falls behind can be staged), checks every step, and installs
    /// the new contact model in the proxy.
    pub fn solve(&mut self, max_steps: usize) {
        self.sim
            .set_probe_target(0, self.proxy.position(), self.proxy.velocity());
        for _ in 0..max_steps {
            if self.sim.sim_time() >= self.now {
                break;
            }
            let dt = self.sim.step();
            self.monitor.after_step(self.sim.world(), dt);
        }
        self.proxy.set_model(self.sim.contact_model(0), self.now);
    }

    /// One solver step when the solver's time is behind the haptic clock,
    /// with the runtime's pipelining: the proxy gets the model of the step
    /// before while the solver computes the next one from the proxy state
    /// at its start, so every model reaches the proxy a step late.
    pub fn solve_late(&mut self) {
        if self.sim.sim_time() >= self.now {
            return;
        }
        if let Some(model) = self.pending.take() {
            self.proxy.set_model(model, self.now);
        }
        self.sim
            .set_probe_target(0, self.proxy.position(), self.proxy.velocity());
        let dt = self.sim.step();
        self.monitor.after_step(self.sim.world(), dt);
        self.pending = Some(self.sim.contact_model(0));
    }
}
