//! The device's side of the time-domain passivity observer and controller
//! (Hannaford & Ryu 2002; the one implementation is
//! [`sphaptic_proto::passivity::PassivityObserver`], which the server's proxy
//! runs too): [`DevicePort`] observes the energy of every force
//! [`crate::Client::render`] hands the device, answered or rendered from the
//! answer model, and adds the controller's series damping when the port has
//! created energy. Across a network the answers arrive late relative to the
//! device's motion (a force computed from an old position), which is what
//! makes the port active even though each answer was passive where it was
//! computed.

use nalgebra::Vector3;
use sphaptic_proto::passivity::PassivityObserver;
use sphaptic_proto::{ProbePose, pose_flags};

/// Shortest and longest time between two ticks (s) over which the observer
/// integrates: outside it (the first tick, a tick repeated at once, a caller
/// that paused) the tick only restarts the velocity estimate. The upper end
/// is the 50 ms up to which the server takes a pose's `client_time_ns`
/// difference as the proxy's time step (`docs/protocol.md`).
const TICK_DT_RANGE: (f64, f64) = (1e-5, 5e-2);

/// What [`DevicePort::tick`] handed the device.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PortTick {
    /// Force for the device (N), within the tick's `max_force`.
    pub force: [f64; 3],
    /// Series damping the controller added this tick (N·s/m); zero if the
    /// port's energy stayed non-negative.
    pub damping: f64,
    /// The observer's energy after this tick (J).
    pub energy: f64,
}

/// The passivity observer at the device's port, fed one tick at a time with
/// the device's pose and the force it is about to render.
///
/// The device velocity `v_d` is the pose's measured one when it carries
/// [`pose_flags::HAS_VELOCITY`], otherwise the backward difference of the
/// positions of this tick and the previous one over the ticks' real time
/// step `Δt`; then `−F·v_d Δt = −F·Δx`, the work of the force over the
/// tick's displacement, and a fresh spring `F = −k x` is booked
/// `E = ½ k x² + ½ k Σ |Δx|² ≥ 0` exactly (never acted on).
#[derive(Debug, Clone, Copy)]
pub struct DevicePort {
    observer: PassivityObserver,
    /// Time (ns) and position (m) of the previous tick.
    last: Option<(u64, Vector3<f64>)>,
    damped_ticks: u64,
}

impl DevicePort {
    /// A port with zero energy; `control` enables the controller, whose
    /// damping never exceeds `max_damping` (N·s/m; zero leaves only the
    /// observer).
    pub fn new(max_damping: f64, control: bool) -> Self {
        Self {
            observer: PassivityObserver::new(max_damping, control),
            last: None,
            damped_ticks: 0,
        }
    }

    /// Observed energy `E` (J) since the port was made.
    pub fn energy(&self) -> f64 {
        self.observer.energy()
    }

    /// Ticks on which the controller added damping.
    pub fn damped_ticks(&self) -> u64 {
        self.damped_ticks
    }

    /// One tick at `now_ns` with the device at `pose`, about to render
    /// `force`: adds the controller's damping `α` (Hannaford & Ryu's
    /// `α = −E / (|v_d|² Δt)` for the energy this tick would leave,
    /// [`PassivityObserver::damping`]) as `force − α v_d`, scales the
    /// result down to `max_force` (N) if longer, passes it through `limit`
    /// (the caller's own limit, e.g. the force-rate limit) and books the
    /// force that comes out, `E += −F·v_d Δt`. The controller does not act
    /// with `max_force ≤ 0` (a stale or rejected tick: nothing to render).
    /// On a tick outside [`TICK_DT_RANGE`] of the previous one nothing is
    /// booked.
    pub fn tick(
        &mut self,
        pose: &ProbePose,
        now_ns: u64,
        force: [f64; 3],
        max_force: f64,
        limit: impl FnOnce([f64; 3]) -> [f64; 3],
    ) -> PortTick {
        let motion = self.motion(pose, now_ns);
        let position = Vector3::from(pose.position);
        self.last = position
            .iter()
            .all(|c| c.is_finite())
            .then_some((now_ns, position));
        let desired = Vector3::from(force);
        let alpha = match motion {
            Some((v, dt)) if max_force > 0.0 => self.observer.damping(&desired, &v, dt),
            _ => 0.0,
        };
        let mut controlled = match motion {
            Some((v, _)) if alpha > 0.0 => desired - v * alpha,
            _ => desired,
        };
        let magnitude = controlled.norm();
        if magnitude > max_force.max(0.0) {
            controlled *= max_force.max(0.0) / magnitude;
        }
        let rendered = limit(controlled.into());
        if let Some((v, dt)) = motion {
            self.observer.observe(&Vector3::from(rendered), &v, dt);
        }
        if alpha > 0.0 {
            self.damped_ticks += 1;
        }
        PortTick {
            force: rendered,
            damping: alpha,
            energy: self.observer.energy(),
        }
    }

    /// The device velocity `v_d` (m/s) at `pose` and the time step `Δt` (s)
    /// since the previous tick; `None` on the first tick, outside
    /// [`TICK_DT_RANGE`], or if either is not finite.
    fn motion(&self, pose: &ProbePose, now_ns: u64) -> Option<(Vector3<f64>, f64)> {
        let (then, previous) = self.last?;
        let dt = now_ns.checked_sub(then)? as f64 * 1e-9;
        if !(TICK_DT_RANGE.0..=TICK_DT_RANGE.1).contains(&dt) {
            return None;
        }
        let velocity = if pose.flags & pose_flags::HAS_VELOCITY != 0 {
            Vector3::from(pose.linear_velocity)
        } else {
            (Vector3::from(pose.position) - previous) / dt
        };
        velocity
            .iter()
            .all(|c| c.is_finite())
            .then_some((velocity, dt))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 1e-3;
    /// Four periods of a 2 Hz, 5 mm stroke at 1 kHz.
    const TICKS: usize = 2000;
    const AMPLITUDE: f64 = 0.005;
    const OMEGA: f64 = 2.0 * std::f64::consts::PI * 2.0;
    const STIFFNESS: f64 = 1000.0;

    /// What a run of [`stroke`] saw.
    struct Run {
        port: DevicePort,
        /// Lowest energy after any tick (J).
        lowest: f64,
        /// Largest force handed out (N).
        largest: f64,
        /// Whether every force handed out was the spring's own.
        untouched: bool,
    }

    /// 1 kHz ticks of a device moving `x = A sin ωt` along z against a
    /// spring `F = −k x` computed from the position `delay` ticks old and
    /// clamped to `max_force`, on a port with `max_damping` and the
    /// controller on or off. The poses carry the velocity `A ω cos ωt` if
    /// `measured`, else positions only (the port differentiates them).
    fn stroke(
        delay: usize,
        max_force: f64,
        max_damping: f64,
        control: bool,
        measured: bool,
    ) -> Run {
        let x = |n: usize| AMPLITUDE * (OMEGA * n as f64 * DT).sin();
        let mut run = Run {
            port: DevicePort::new(max_damping, control),
            lowest: 0.0,
            largest: 0.0,
            untouched: true,
        };
        for n in 0..=TICKS {
            let t = n as f64 * DT;
            let pose = ProbePose {
                position: [0.0, 0.0, x(n)],
                linear_velocity: [0.0, 0.0, AMPLITUDE * OMEGA * (OMEGA * t).cos()],
                flags: if measured {
                    pose_flags::HAS_VELOCITY
                } else {
                    0
                },
                ..ProbePose::default()
            };
            let spring = (-STIFFNESS * x(n.saturating_sub(delay))).clamp(-max_force, max_force);
            let now_ns = n as u64 * 1_000_000;
            let tick = run
                .port
                .tick(&pose, now_ns, [0.0, 0.0, spring], max_force, |f| f);
            run.lowest = run.lowest.min(tick.energy);
            run.largest = run.largest.max(Vector3::from(tick.force).norm());
            run.untouched &= tick.force == [0.0, 0.0, spring] && tick.damping == 0.0;
        }
        run
    }

    #[test]
    fn a_delayed_spring_creates_the_energy_its_delay_predicts() {
        // Unclamped (kA = 5 N < 8 N), controller off. Per period a spring
        // acting on the position τ old gives back k A² ω sin(ωτ) π/ω more
        // than it took, so over whole periods E = −k A² ω sin(ωτ) T / 2.
        // With the measured velocity τ is the delay; with the positions'
        // backward difference the port books each force against the
        // displacement of its tick, on average half a tick after the
        // position it was computed from, so τ = (delay − ½) Δt. The 1 %
        // covers the sampled sum against the integral.
        let delay = 5;
        let duration = TICKS as f64 * DT;
        for (measured, tau) in [
            (true, delay as f64 * DT),
            (false, (delay as f64 - 0.5) * DT),
        ] {
            let run = stroke(delay, 8.0, 50.0, false, measured);
            let expected =
                -STIFFNESS * AMPLITUDE.powi(2) * OMEGA * (OMEGA * tau).sin() * duration / 2.0;
            let energy = run.port.energy();
            assert!(expected < -0.017, "{expected}");
            assert!(
                (energy - expected).abs() < 0.01 * expected.abs(),
                "measured velocity {measured}: observed {energy} J, expected {expected} J"
            );
            assert_eq!(run.port.damped_ticks(), 0, "controller off");
        }
    }

    #[test]
    fn the_controller_keeps_a_delayed_spring_passive_within_max_force() {
        // The same 5-tick delay, the spring clamped to 4 N (it saturates at
        // the ends of the stroke), the controller's damping bounded by
        // 50 N·s/m. Each half period the delay's excess equals what the
        // spring still stores, ½ k x², at |x| ≈ A √(π ω τ) ≈ 2.1 mm, where
        // the damping that cancels the deficit, k |x| / |v|, is about
        // 34 N·s/m: within the bound, so from there on the controller
        // dissipates the whole deficit every tick and E stays at zero up to
        // rounding (terms of at most 1e-4 J at 1e-16 relative over 2,000
        // ticks: far below the 1e-12 J allowed).
        let max_force = 4.0;
        for measured in [false, true] {
            let open = stroke(5, max_force, 50.0, false, measured);
            assert!(open.port.energy() < -0.01, "{}", open.port.energy());
            let run = stroke(5, max_force, 50.0, true, measured);
            assert!(run.lowest >= -1e-12, "lowest energy {} J", run.lowest);
            assert!(run.port.energy() >= -1e-12, "{}", run.port.energy());
            assert!(run.largest <= max_force * (1.0 + 1e-12), "{}", run.largest);
            let damped = run.port.damped_ticks();
            assert!(damped > 100 && damped < TICKS as u64 / 2, "{damped} ticks");
        }
    }

    #[test]
    fn a_fresh_spring_is_left_untouched() {
        // With the force computed from the tick's own position, the port
        // books F·Δx = U(x_n) − U(x_{n−1}) + (a non-negative convexity
        // term) for the spring's potential U, clamped or not, so E ≥ 0 on
        // every tick and the controller never acts.
        for max_force in [8.0, 4.0] {
            let run = stroke(0, max_force, 50.0, true, false);
            assert!(run.untouched, "max_force {max_force}");
            assert_eq!(run.port.damped_ticks(), 0);
            assert!(run.lowest >= 0.0, "{}", run.lowest);
        }
    }

    #[test]
    fn the_first_tick_and_a_pause_book_nothing() {
        let mut port = DevicePort::new(0.0, false);
        let at = |z: f64| ProbePose {
            position: [0.0, 0.0, z],
            ..ProbePose::default()
        };
        let push = [0.0, 0.0, 1.0];
        port.tick(&at(0.0), 5_000_000_000, push, 3.0, |f| f);
        assert_eq!(port.energy(), 0.0, "first tick");
        // A second later, 10 cm away: no velocity is made of it.
        port.tick(&at(0.1), 6_000_000_000, push, 3.0, |f| f);
        assert_eq!(port.energy(), 0.0, "after a pause");
        // A millisecond later, 0.1 mm further along the force: −F·Δx.
        let t = port.tick(&at(0.1001), 6_001_000_000, push, 3.0, |f| f);
        assert!((t.energy + 1e-4).abs() < 1e-12, "{}", t.energy);
        assert_eq!((t.force, t.damping), (push, 0.0));
    }
}
