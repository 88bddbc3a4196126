//! End to end against the real daemon serving the default haptic scene (a
//! spherical probe of radius 3 cm above a DFSPH tank of water whose surface
//! is at z = 0.08 m): a dipped probe feels an upward force that grows with
//! depth (Archimedes' ρ g V when fully immersed), and a probe moved through
//! the water feels drag opposing its motion.

use std::time::Duration;

use sphaptic_client::script::{Script, Segment, Trajectory};
use sphaptic_client::{DeviceLoop, HapticDevice, ProbePose, pose_flags};
use sphaptic_tests::{ServerProcess, unique_name, within, workspace_bin};

const SURFACE_Z: f64 = 0.08;
const RADIUS: f64 = 0.03;
const ABOVE: [f64; 3] = [0.0, 0.0, 0.14];

/// One answered tick: (t, position, velocity, force).
type Sample = (f64, [f64; 3], [f64; 3], [f64; 3]);

/// A device following a trajectory exactly.
struct Follow(Trajectory);

impl HapticDevice for Follow {
    fn read_pose(&mut self, t: f64) -> ProbePose {
        ProbePose {
            position: self.0.position(t),
            linear_velocity: self.0.velocity(t),
            flags: pose_flags::HAS_VELOCITY,
            ..ProbePose::default()
        }
    }

    fn write_force(&mut self, _force: [f64; 3], _t: f64) {}
}

/// The tests of this file take turns: two real-time servers at once on a
/// 2-core machine each fall to about half of real time, and the probe's
/// force then lags the script it is checked against.
static ONE_SERVER_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn server() -> ServerProcess {
    let exe = workspace_bin("sphaptic-server");
    ServerProcess::spawn(
        exe.to_str().unwrap(),
        &["serve"],
        &unique_name("fluid"),
        None,
        Duration::from_secs(20),
    )
}

/// Runs `segments` from `ABOVE` at 1 kHz; (t, position, velocity, force) per answered tick.
fn run(server: &ServerProcess, segments: Vec<Segment>) -> Vec<Sample> {
    let trajectory = Script {
        start: ABOVE,
        segment: segments,
    }
    .compile()
    .unwrap();
    let duration = Duration::from_secs_f64(trajectory.duration());
    let mut client = server.client_builder(0).connect().unwrap();
    let mut log = vec![];
    DeviceLoop::new(1000.0)
        .deadline(Duration::from_millis(5))
        .run(&mut client, &mut Follow(trajectory), duration, |tick| {
            if let Some(f) = tick.answer {
                log.push((
                    tick.t,
                    tick.pose.position,
                    tick.pose.linear_velocity,
                    f.force,
                ));
            }
        })
        .unwrap();
    log
}

fn mean_fz(log: &[Sample], from: f64, to: f64) -> f64 {
    let window: Vec<f64> = log
        .iter()
        .filter(|s| s.0 >= from && s.0 < to)
        .map(|s| s.3[2])
        .collect();
    assert!(window.len() > 100, "too few answers in [{from}, {to})");
    window.iter().sum::<f64>() / window.len() as f64
}

#[test]
fn dipped_probe_feels_upward_force_growing_with_depth() {
    let _turn = ONE_SERVER_AT_A_TIME
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    within(Duration::from_secs(60), || {
        let server = server();
        let hold = |z: f64| {
            [
                Segment::Move {
                    to: [0.0, 0.0, z],
                    duration: 0.6,
                },
                Segment::Hold { duration: 2.0 },
            ]
        };
        // Hold above, half immersed (centre on the surface), fully immersed.
        let segments = [
            hold(ABOVE[2]),
            hold(SURFACE_Z),
            hold(SURFACE_Z - 1.5 * RADIUS),
        ]
        .concat();
        let log = run(&server, segments);
        // Average over the last 1.2 s of each hold (phase starts 0, 2.6,
        // 5.2 s): over the tank's slosh (period 0.45 s) after the entry.
        let above = mean_fz(&log, 1.4, 2.6);
        let half = mean_fz(&log, 4.0, 5.2);
        let full = mean_fz(&log, 6.6, 7.8);
        let buoyancy = 1000.0 * 9.81 * 4.0 / 3.0 * std::f64::consts::PI * RADIUS.powi(3);
        eprintln!("fz above {above:.4} N, half {half:.4} N, full {full:.4} N, ρgV {buoyancy:.4} N");
        assert!(above.abs() < 0.01, "no force in the air: {above}");
        assert!(half > 0.002, "half immersed pushes up: {half}");
        // Archimedes gives full = 2·half, and offline, held 1.5 s, the
        // default scene gives 0.51 N and 1.11 N (`physics_probe.rs` holds it
        // to 5 % of ρgV); served, each hold is measured within a second of
        // wall time after the probe arrives, which is within its entry's
        // slosh when the solver runs behind real time (at half real time:
        // 1.13 N and 1.68 N; README, "Fluid methods"), so this asserts the
        // growth with a margin above noise, not the ratio.
        assert!(
            full > 1.2 * half,
            "deeper pushes harder: {half} then {full}"
        );
        // Bounded by Archimedes plus the settling surge.
        assert!(full < 2.0 * buoyancy, "{full} vs ρgV {buoyancy}");
    });
}

#[test]
fn probe_moved_through_water_feels_drag_opposing_motion() {
    let _turn = ONE_SERVER_AT_A_TIME
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    within(Duration::from_secs(60), || {
        let server = server();
        let depth = SURFACE_Z - 1.5 * RADIUS;
        let segments = vec![
            Segment::Move {
                to: [0.0, 0.0, depth],
                duration: 0.8,
            },
            Segment::Hold { duration: 0.5 },
            // ±15 mm at 1 Hz: peak speed 9.4 cm/s.
            Segment::Sine {
                amplitude: [0.015, 0.0, 0.0],
                phase: [0.0; 3],
                frequency: 1.0,
                duration: 3.0,
            },
        ];
        let log = run(&server, segments);
        let moving: Vec<_> = log
            .iter()
            .filter(|s| s.0 > 1.5 && s.2[0].abs() > 0.04)
            .collect();
        assert!(moving.len() > 500, "{}", moving.len());
        // Drag opposes velocity: the force does negative work on the probe.
        let power = moving.iter().map(|s| s.3[0] * s.2[0]).sum::<f64>() / moving.len() as f64;
        let opposed =
            moving.iter().filter(|s| s.3[0] * s.2[0] < 0.0).count() as f64 / moving.len() as f64;
        eprintln!(
            "mean drag power {power:.5} W, opposing in {:.0} % of samples",
            100.0 * opposed
        );
        assert!(power < 0.0, "{power}");
        assert!(opposed > 0.7, "{opposed}");
    });
}
