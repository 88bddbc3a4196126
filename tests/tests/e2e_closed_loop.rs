//! Closed loop: a simulated hand pushing against a stiff wall through the
//! server at 1 kHz settles (its velocity decays) and the passivity
//! observer's energy never goes negative.

use std::time::Duration;

use sphaptic_client::{DeviceLoop, SimulatedHand};
use sphaptic_tests::{ServerProcess, unique_name, within};

const FIXTURE: &str = env!("CARGO_BIN_EXE_sphaptic-fixture-server");

#[test]
fn simulated_hand_on_a_stiff_wall_settles_and_stays_passive() {
    within(Duration::from_secs(30), || {
        // A wall ten times stiffer than the coupling spring.
        let server = ServerProcess::spawn(
            FIXTURE,
            &["--stiffness", "5000", "--damping", "0"],
            &unique_name("loop"),
            Some(&unique_name("sphx")),
            Duration::from_secs(10),
        );
        let mut client = server.client_builder(0).connect().unwrap();
        // The hand starts 1 cm above and aims 1 cm into the wall.
        let mut hand = SimulatedHand::new(0.3, 2.0, 200.0, |t| {
            [0.0, 0.0, if t < 0.2 { 0.01 } else { -0.01 }]
        });
        let mut min_energy = f64::INFINITY;
        let mut late_speed = 0.0f64;
        let mut touched = false;
        let stats = DeviceLoop::new(1000.0)
            .run(
                &mut client,
                &mut hand,
                Duration::from_millis(2500),
                |tick| {
                    if let Some(f) = tick.answer {
                        min_energy = min_energy.min(f.observer_energy);
                        touched |= f.force[2] > 0.5;
                        assert!(f.force.iter().all(|c| c.is_finite()));
                    }
                    if tick.t > 2.0 {
                        late_speed = late_speed.max(tick.pose.linear_velocity[2].abs());
                    }
                },
            )
            .unwrap();
        assert!(touched, "the hand reached the wall");
        assert!(
            min_energy >= 0.0,
            "observer energy went negative: {min_energy}"
        );
        assert!(late_speed < 5e-3, "hand still moving at {late_speed} m/s");
        assert!(hand.velocity()[2].abs() < 5e-3);
        // Resting on the wall: the hand's grip spring balances the force.
        assert!(hand.position()[2] < 0.0 && hand.position()[2] > -0.01);
        assert!(
            stats.deadline_misses < stats.ticks / 30,
            "{} misses",
            stats.deadline_misses
        );
    });
}
