//! Time-domain passivity observer and controller at the device port
//! (Hannaford & Ryu, "Time-domain passivity control of haptic interfaces",
//! IEEE Trans. Robotics and Automation 18(1), 2002).
//!
//! The observer integrates the energy the user puts into everything behind
//! the device port (coupling, proxy, environment model):
//! `E(n) = Σ_{k≤n} −F(k)·v_d(k) Δt`, where `F` is the force rendered on the
//! device and `v_d` the device velocity (the user pushes the network with
//! `−F`). A passive network never returns more energy than it received, so
//! `E ≥ 0`; `E < 0` means the network created energy. The controller then
//! adds a series damping `α = −E / (|v_d|² Δt)` for that tick, which
//! dissipates exactly the deficit (the paper's controller for an
//! impedance-causality port), bounded by the device's damping limit.
//!
//! With the damping bounded, the controller cannot dissipate a deficit
//! while the device barely moves or the force is saturated; `E` then dips
//! below zero and is brought back as soon as the device moves again.
//!
//! One implementation for both ends of the port: the server's proxy runs it
//! on every answer (`server/src/haptics/proxy.rs`), and the client runs it
//! again on every tick it hands the device (`client-sdk/src/passivity.rs`),
//! where answers that arrive late relative to the device's motion can make
//! the port active.

use nalgebra::Vector3;

/// Passivity observer with an optional passivity controller.
#[derive(Clone, Copy, Debug)]
pub struct PassivityObserver {
    /// Energy that has flowed into the network through the device port (J).
    energy: f64,
    /// Upper bound on the controller's damping (N·s/m).
    max_damping: f64,
    /// Whether the controller adds damping when `energy < 0`.
    control: bool,
}

impl PassivityObserver {
    /// An observer with zero energy; `control` enables the controller, whose
    /// damping never exceeds `max_damping` (N·s/m).
    pub fn new(max_damping: f64, control: bool) -> Self {
        Self {
            energy: 0.0,
            max_damping: max_damping.max(0.0),
            control,
        }
    }

    /// Bounds the controller's damping by `max_damping` (N·s/m) from now
    /// on; the observed energy is kept.
    pub fn set_max_damping(&mut self, max_damping: f64) {
        self.max_damping = max_damping.max(0.0);
    }

    /// Observed energy `E` (J): positive while the network has absorbed
    /// energy, negative if it has created some.
    pub fn energy(&self) -> f64 {
        self.energy
    }

    /// Forgets the energy history (a new connection or scene).
    pub fn reset(&mut self) {
        self.energy = 0.0;
    }

    /// Power flowing into the network when the device renders `force` while
    /// moving at `velocity`: `−F·v_d` (W).
    pub fn power_in(force: &Vector3<f64>, velocity: &Vector3<f64>) -> f64 {
        -force.dot(velocity)
    }

    /// Damping `α ≥ 0` (N·s/m) the controller adds to `force` this tick so
    /// that rendering `force − α v_d` leaves `E ≥ 0`:
    /// `α = −(E + (−F·v_d) Δt) / (|v_d|² Δt)` when that energy is negative,
    /// clamped to `max_damping`; zero with the controller off or the device
    /// at rest (no damping can dissipate energy then).
    pub fn damping(&self, force: &Vector3<f64>, velocity: &Vector3<f64>, dt: f64) -> f64 {
        if !self.control {
            return 0.0;
        }
        let predicted = self.energy + Self::power_in(force, velocity) * dt;
        let speed2_dt = velocity.norm_squared() * dt;
        if predicted >= 0.0 || speed2_dt <= 0.0 {
            return 0.0;
        }
        (-predicted / speed2_dt).min(self.max_damping)
    }

    /// Adds the energy of one tick in which `force` was rendered on the
    /// device moving at `velocity`: `E += −F·v_d Δt`.
    pub fn observe(&mut self, force: &Vector3<f64>, velocity: &Vector3<f64>, dt: f64) {
        self.energy += Self::power_in(force, velocity) * dt;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spring_compressed_and_released_returns_the_energy_it_stored() {
        // Device compresses a fixed spring F = −k x and lets it back out along
        // x = A sin(ωt) over one full period: the observed energy first equals
        // ½ k x² (stored), then returns to zero.
        let (k, a, omega, dt) = (500.0, 0.01, 2.0 * std::f64::consts::PI, 1e-5);
        let mut po = PassivityObserver::new(0.0, false);
        let steps = (1.0 / dt) as usize;
        for n in 0..steps {
            let t = (n as f64 + 0.5) * dt; // midpoint rule
            let x = a * (omega * t).sin();
            let v = a * omega * (omega * t).cos();
            po.observe(
                &Vector3::new(-k * x, 0.0, 0.0),
                &Vector3::new(v, 0.0, 0.0),
                dt,
            );
            if n == steps / 4 {
                assert!((po.energy() - 0.5 * k * a * a).abs() < 1e-3 * 0.5 * k * a * a);
            }
        }
        assert!(po.energy().abs() < 1e-6 * 0.5 * k * a * a);
    }

    #[test]
    fn controller_damping_cancels_exactly_the_energy_deficit() {
        let mut po = PassivityObserver::new(100.0, true);
        let v = Vector3::new(0.1, 0.0, 0.0);
        // An active force: pushes along the velocity, creating energy.
        let f = Vector3::new(0.5, 0.0, 0.0);
        let dt = 1e-3;
        let alpha = po.damping(&f, &v, dt);
        assert!(alpha > 0.0);
        po.observe(&(f - alpha * v), &v, dt);
        assert!(po.energy().abs() < 1e-15);
    }

    #[test]
    fn controller_damping_is_bounded_and_off_at_rest() {
        let po = PassivityObserver::new(2.0, true);
        let f = Vector3::new(100.0, 0.0, 0.0);
        assert_eq!(po.damping(&f, &Vector3::new(0.1, 0.0, 0.0), 1e-3), 2.0);
        assert_eq!(po.damping(&f, &Vector3::zeros(), 1e-3), 0.0);
        let off = PassivityObserver::new(2.0, false);
        assert_eq!(off.damping(&f, &Vector3::new(0.1, 0.0, 0.0), 1e-3), 0.0);
    }
}
