//! [`SimulatedHand`]: an operator's hand as a [`HapticDevice`], for closed
//! loop tests without hardware.

use sphaptic_proto::{ProbePose, pose_flags};

use crate::device::HapticDevice;

/// A point mass `mass` held by a spring `stiffness` and damper `damping` to
/// a target trajectory (the operator's intent), pushed by the rendered force:
/// `m ẍ = k (x_target(t) − x) − b ẋ + F`.
/// Stepped with semi-implicit Euler at each [`HapticDevice::read_pose`].
pub struct SimulatedHand {
    /// Hand plus handle mass (kg).
    pub mass: f64,
    /// Hand damping (N·s/m).
    pub damping: f64,
    /// Grip stiffness towards the target (N/m).
    pub stiffness: f64,
    target: Box<dyn FnMut(f64) -> [f64; 3] + Send>,
    position: [f64; 3],
    velocity: [f64; 3],
    force: [f64; 3],
    t: Option<f64>,
    /// Sub-steps per device tick, so stiff grips stay stable.
    substeps: u32,
}

impl SimulatedHand {
    /// A hand starting at rest on `target(0)`.
    pub fn new(
        mass: f64,
        damping: f64,
        stiffness: f64,
        mut target: impl FnMut(f64) -> [f64; 3] + Send + 'static,
    ) -> Self {
        let position = target(0.0);
        Self {
            mass,
            damping,
            stiffness,
            target: Box::new(target),
            position,
            velocity: [0.0; 3],
            force: [0.0; 3],
            t: None,
            substeps: 10,
        }
    }

    /// Hand position (m).
    pub fn position(&self) -> [f64; 3] {
        self.position
    }

    /// Hand velocity (m/s).
    pub fn velocity(&self) -> [f64; 3] {
        self.velocity
    }

    /// Kinetic energy of the hand (J).
    pub fn kinetic_energy(&self) -> f64 {
        0.5 * self.mass * self.velocity.iter().map(|v| v * v).sum::<f64>()
    }

    fn advance(&mut self, t: f64) {
        let t0 = self.t.unwrap_or(t);
        self.t = Some(t);
        let dt = (t - t0).max(0.0) / f64::from(self.substeps);
        if dt == 0.0 {
            return;
        }
        let goal = (self.target)(t);
        for _ in 0..self.substeps {
            for (i, g) in goal.iter().enumerate() {
                let f = self.stiffness * (g - self.position[i]) - self.damping * self.velocity[i]
                    + self.force[i];
                self.velocity[i] += dt * f / self.mass;
                self.position[i] += dt * self.velocity[i];
            }
        }
    }
}

impl HapticDevice for SimulatedHand {
    fn read_pose(&mut self, t: f64) -> ProbePose {
        self.advance(t);
        ProbePose {
            position: self.position,
            linear_velocity: self.velocity,
            flags: pose_flags::HAS_VELOCITY,
            ..ProbePose::default()
        }
    }

    fn write_force(&mut self, force: [f64; 3], _t: f64) {
        self.force = force;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn free_hand_settles_on_target_at_spring_equilibrium() {
        // Critically damped-ish grip: b = 2 sqrt(k m).
        let (m, k) = (0.5, 200.0);
        let mut hand = SimulatedHand::new(m, 2.0 * (k * m).sqrt(), k, |_| [0.0, 0.0, 0.1]);
        hand.write_force([0.0, 0.0, -2.0], 0.0);
        for i in 0..2000 {
            hand.read_pose(i as f64 * 1e-3);
        }
        // Static equilibrium k Δx = F.
        assert!((hand.position()[2] - (0.1 - 2.0 / k)).abs() < 1e-6);
        assert!(hand.velocity()[2].abs() < 1e-6);
    }
}
