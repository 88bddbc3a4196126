//! No tick without a fresh force: a client whose every answer is late (a
//! zero deadline: it never waits, the server's answers arrive a tick later
//! for real) renders each tick from the newest answer's model. Pressed
//! slowly into the fixture's spring wall, every tick is model-rendered
//! (none stale), every commanded force is finite and within the answer's
//! `max_force`, and the model-rendered force is close to the answer to the
//! same pose that arrived later, and closer than holding the last answer.

use std::time::Duration;

use sphaptic_client::model::ModelErrorMeter;
use sphaptic_client::{DeviceLoop, HapticDevice, ProbePose, pose_flags};
use sphaptic_server::haptics::device::DeviceProfile;
use sphaptic_tests::{ServerProcess, unique_name, within};

const FIXTURE: &str = env!("CARGO_BIN_EXE_sphaptic-fixture-server");

/// Pressed from 2 mm above the wall (z = 0) to 8 mm into it and back, a
/// raised cosine of period 4 s (at most 7.9 mm/s), the velocity sent.
struct SlowPress;

impl SlowPress {
    const TOP: f64 = 0.002;
    const DEPTH: f64 = 0.010;
    const PERIOD: f64 = 4.0;
}

impl HapticDevice for SlowPress {
    fn read_pose(&mut self, t: f64) -> ProbePose {
        let omega = std::f64::consts::TAU / Self::PERIOD;
        ProbePose {
            position: [
                0.0,
                0.0,
                Self::TOP - 0.5 * Self::DEPTH * (1.0 - (omega * t).cos()),
            ],
            linear_velocity: [0.0, 0.0, -0.5 * Self::DEPTH * omega * (omega * t).sin()],
            flags: pose_flags::HAS_VELOCITY,
            ..ProbePose::default()
        }
    }

    fn write_force(&mut self, _force: [f64; 3], _t: f64) {}
}

#[test]
fn late_answers_are_rendered_from_the_answer_model() {
    within(Duration::from_secs(30), || {
        let server = ServerProcess::spawn(
            FIXTURE,
            &["--wall-z", "0.0", "--stiffness", "500", "--damping", "2"],
            &unique_name("model"),
            Some(&unique_name("sphx")),
            Duration::from_secs(10),
        );
        let mut client = server.client_builder(0).connect().unwrap();
        let mut meter = ModelErrorMeter::new();
        // The fixture serves the default device profile.
        let max_force = DeviceProfile::phantom_omni().max_force;
        let mut deepest_force = 0.0f64;
        let stats = DeviceLoop::new(1000.0)
            .deadline(Duration::ZERO)
            .run(
                &mut client,
                &mut SlowPress,
                Duration::from_secs(4),
                |tick| {
                    meter.tick(tick);
                    let norm = tick.commanded.iter().map(|c| c * c).sum::<f64>().sqrt();
                    assert!(
                        norm.is_finite(),
                        "tick {}: {:?}",
                        tick.pose.seq,
                        tick.commanded
                    );
                    assert!(
                        norm <= max_force * (1.0 + 1e-12),
                        "{norm} N over {max_force} N"
                    );
                    deepest_force = deepest_force.max(tick.commanded[2]);
                },
            )
            .unwrap();
        assert_eq!(client.tick_counts().model_rendered, stats.model_rendered);
        let error = meter.result();
        eprintln!(
            "ticks {}: answered {}, model {}, stale {}; error {error:?}; deepest force {deepest_force:.3} N",
            stats.ticks, stats.answered, stats.model_rendered, stats.stale_ticks
        );
        assert_eq!(
            stats.answered + stats.model_rendered + stats.stale_ticks,
            stats.ticks
        );
        assert!(
            stats.model_rendered > stats.ticks * 9 / 10,
            "model-rendered {} of {}",
            stats.model_rendered,
            stats.ticks
        );
        // At most the first tick (no answer yet) and a VM stall of over
        // 10 ms (the model's age bound) may be stale.
        assert!(
            stats.stale_ticks < stats.ticks / 100,
            "{} stale",
            stats.stale_ticks
        );
        // 8 mm into a 500 N/m wall behind the coupling: over a newton.
        assert!(deepest_force > 1.0, "deepest force {deepest_force} N");
        assert!(error.n > stats.model_rendered / 2, "{error:?}");
        assert!(error.relative < 0.05, "{error:?}");
        assert!(error.rms < 0.5 * error.hold_rms, "{error:?}");
    });
}
