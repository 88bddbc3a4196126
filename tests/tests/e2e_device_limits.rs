//! End to end against the fixture server (a spring wall, the default
//! Phantom Omni profile of 3.3 N): a client that states its device's
//! limits in every pose (`ClientBuilder::device_limits`, protocol v4) is
//! rendered within the stricter of them and the scene's profile while
//! pressing deep into the wall, each answer's `max_force` is the limit used;
//! limits that are not finite and positive are rejected like a bad pose; and
//! a device loop driven one `DeviceLoop::step` at a time through the
//! OpenHaptics workspace map (y up, millimetres) gets the force on the
//! device's up axis, in newtons. `sphaptic-probe --max-force 1` states the
//! limit the same way; and a scene served by `sphaptic-server serve` with
//! `[haptics] device = "custom"` renders within its `[haptics.profile]`.

use std::time::Duration;

use sphaptic_client::{
    DeviceLimits, DeviceLoop, HapticDevice, ProbePose, WorkspaceMap, Wrench, force_flags,
    pose_flags,
};
use sphaptic_server::haptics::device::DeviceProfile;
use sphaptic_tests::{ServerProcess, unique_name, within, workspace_bin};

const FIXTURE: &str = env!("CARGO_BIN_EXE_sphaptic-fixture-server");

/// The wall's surface is 5 cm above the probe: unclamped, the coupling
/// (510 N/m for the Omni) in series with the 500 N/m wall would ask for
/// 12.6 N, far above every limit here.
fn pressed_wall() -> ServerProcess {
    ServerProcess::spawn(
        FIXTURE,
        &["--wall-z", "0.05", "--stiffness", "500", "--damping", "0"],
        &unique_name("limits"),
        Some(&unique_name("sphx")),
        Duration::from_secs(10),
    )
}

/// A lighter device than the Omni: 1 N, 400 N/s, 800 N/m, 4 N·s/m.
const LIGHT: DeviceLimits = DeviceLimits {
    max_force: 1.0,
    max_force_rate: 400.0,
    max_stiffness: 800.0,
    max_damping: 4.0,
};

fn at(z: f64) -> ProbePose {
    ProbePose {
        position: [0.0, 0.0, z],
        ..ProbePose::default()
    }
}

fn norm(v: &[f64; 3]) -> f64 {
    v.iter().map(|c| c * c).sum::<f64>().sqrt()
}

/// 600 exchanges at 1 kHz pressing at `z = 0`: every answer.
fn press(client: &mut sphaptic_client::Client) -> Vec<sphaptic_client::ContactForce> {
    (0..600)
        .map(|_| {
            let f = client
                .exchange(at(0.0), Duration::from_millis(50))
                .expect("answer");
            std::thread::sleep(Duration::from_millis(1));
            f
        })
        .collect()
}

#[test]
fn a_client_stating_a_lower_max_force_never_receives_more() {
    within(Duration::from_secs(40), || {
        let server = pressed_wall();
        let omni = DeviceProfile::phantom_omni().max_force;

        // Without stated limits the scene's 3.3 N applies: the press
        // reaches it, so the client's limit below is what holds the force.
        let mut unlimited = server.client_builder(0).connect().unwrap();
        let answers = press(&mut unlimited);
        let last = answers.last().unwrap();
        assert!((norm(&last.force) - omni).abs() < 1e-9, "{:?}", last.force);
        assert_eq!(last.max_force, omni);
        drop(unlimited);

        let mut light = server
            .client_builder(0)
            .device_limits(LIGHT)
            .connect()
            .unwrap();
        assert_eq!(light.device_limits(), Some(LIGHT));
        let answers = press(&mut light);
        for a in &answers {
            assert_eq!(a.flags & force_flags::REJECTED, 0, "{a:?}");
            assert!(
                norm(&a.force) <= LIGHT.max_force * (1.0 + 1e-12),
                "answer {}: |F| = {} N above the stated 1 N",
                a.seq,
                norm(&a.force)
            );
            assert_eq!(a.max_force, LIGHT.max_force, "the limit used is answered");
        }
        let last = answers.last().unwrap();
        assert!(
            (norm(&last.force) - LIGHT.max_force).abs() < 1e-9 && last.force[2] > 0.0,
            "held on the stated clamp: {:?}",
            last.force
        );
        assert_ne!(last.flags & force_flags::CLAMPED, 0);
    });
}

#[test]
fn limits_that_are_not_finite_and_positive_are_rejected_like_a_bad_pose() {
    within(Duration::from_secs(30), || {
        let server = pressed_wall();
        let mut client = server.client_builder(0).connect().unwrap();
        let before = client.fresh_status(Duration::from_secs(3)).unwrap();
        for bad in [f64::NAN, 0.0, -1.0, f64::INFINITY] {
            let mut pose = at(0.0);
            DeviceLimits {
                max_stiffness: bad,
                ..LIGHT
            }
            .state_in(&mut pose);
            assert_ne!(pose.flags & pose_flags::HAS_LIMITS, 0);
            let f = client.exchange(pose, Duration::from_millis(50)).unwrap();
            assert_eq!(f.flags, force_flags::REJECTED, "{bad}: {f:?}");
            assert_eq!(f.force, [0.0; 3]);
        }
        // The same fields without HAS_LIMITS are ignored.
        let ignored = ProbePose {
            max_force: f64::NAN,
            ..at(0.0)
        };
        let f = client.exchange(ignored, Duration::from_millis(50)).unwrap();
        assert_eq!(f.flags & force_flags::REJECTED, 0, "{f:?}");
        let after = client.fresh_status(Duration::from_secs(3)).unwrap();
        assert_eq!(after.rejected_poses - before.rejected_poses, 4);
    });
}

/// An OpenHaptics-style device: y up, millimetres, held 50 mm below the
/// wall (scene z = 0); records what it was commanded.
#[derive(Default)]
struct YUpMillimetres {
    commanded: Vec<Wrench>,
}

impl HapticDevice for YUpMillimetres {
    fn read_pose(&mut self, _t: f64) -> ProbePose {
        ProbePose {
            position: [0.0, 0.0, 0.0],
            ..ProbePose::default()
        }
    }

    fn write_force(&mut self, _force: [f64; 3], _t: f64) {
        unreachable!("the loop commands the wrench")
    }

    fn write_wrench(&mut self, wrench: Wrench, _t: f64) {
        self.commanded.push(wrench);
    }
}

#[test]
fn stepping_a_mapped_device_commands_the_limited_force_on_its_up_axis() {
    within(Duration::from_secs(40), || {
        let server = pressed_wall();
        let mut client = server
            .client_builder(0)
            .device_limits(LIGHT)
            .connect()
            .unwrap();
        let mut device = YUpMillimetres::default();
        let mut device_loop = DeviceLoop::new(1000.0)
            .deadline(Duration::from_millis(20))
            .watchdog_timeout(Duration::from_millis(100))
            .map(WorkspaceMap::y_up_millimetres());
        let start = std::time::Instant::now();
        let mut ticks = Vec::new();
        // The caller's own scheduler: one step per millisecond.
        for n in 0..600u32 {
            let due = Duration::from_millis(n.into());
            if let Some(wait) = due.checked_sub(start.elapsed()) {
                std::thread::sleep(wait);
            }
            ticks.push(
                device_loop
                    .step(&mut client, &mut device, start.elapsed().as_secs_f64())
                    .unwrap(),
            );
        }
        assert_eq!(device.commanded.len(), ticks.len(), "one write per step");
        for (tick, wrench) in ticks.iter().zip(&device.commanded) {
            // Sent in the scene frame: 0 mm on the device is scene z = 0.
            assert_eq!(tick.pose.position, [0.0; 3]);
            assert!(
                norm(&wrench.force) <= LIGHT.max_force * (1.0 + 1e-12),
                "{wrench:?}"
            );
            // The device got the scene's force rotated into its frame: the
            // scene's +z is the device's +y, and newtons stay newtons.
            let [fx, fy, fz] = tick.commanded;
            let rotated = [fx, fz, -fy];
            assert!(
                wrench
                    .force
                    .iter()
                    .zip(rotated)
                    .all(|(a, b)| (a - b).abs() <= 1e-12),
                "{wrench:?} vs {rotated:?}"
            );
        }
        let last = device.commanded.last().unwrap();
        assert!(
            (last.force[1] - LIGHT.max_force).abs() < 1e-6
                && last.force[0].abs() < 1e-9
                && last.force[2].abs() < 1e-9,
            "pushed up (device +y) at the stated 1 N: {last:?}"
        );
        assert_eq!(device_loop.watchdog().trips(), 0);
    });
}

#[test]
fn sphaptic_probe_stating_max_force_1_never_commands_more() {
    within(Duration::from_secs(40), || {
        let server = pressed_wall();
        let dir = std::env::temp_dir().join(unique_name("sphaptic-probe-limits"));
        std::fs::create_dir_all(&dir).unwrap();
        // Held 5 cm inside the wall: the scene's Omni profile would give 3.3 N.
        let script = dir.join("press.toml");
        std::fs::write(
            &script,
            "start = [0.0, 0.0, 0.0]\n[[segment]]\nkind = \"hold\"\nduration = 1.0\n",
        )
        .unwrap();
        let csv = dir.join("log.csv");
        let out = std::process::Command::new(workspace_bin("sphaptic-probe"))
            .arg(&script)
            .args(["--instance", &server.instance])
            .args(["--iox2-prefix", server.prefix.as_deref().unwrap()])
            .args(["--max-force", "1", "--csv"])
            .arg(&csv)
            .output()
            .expect("run sphaptic-probe");
        assert!(
            out.status.success(),
            "sphaptic-probe: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let text = std::fs::read_to_string(&csv).unwrap();
        let forces: Vec<f64> = text
            .lines()
            .skip(1)
            .map(|row| {
                let cols: Vec<f64> = row.split(',').take(7).map(|c| c.parse().unwrap()).collect();
                norm(&[cols[4], cols[5], cols[6]])
            })
            .collect();
        assert!(forces.len() > 500, "{} ticks", forces.len());
        // The CSV has six decimals.
        for (n, f) in forces.iter().enumerate() {
            assert!(
                *f <= 1.0 + 1e-6,
                "tick {n}: |F| = {f} N above the stated 1 N"
            );
        }
        let peak = forces.iter().cloned().fold(0.0, f64::max);
        assert!(
            (peak - 1.0).abs() < 1e-5,
            "the press reaches the stated clamp: peak {peak} N"
        );
        let _ = std::fs::remove_dir_all(&dir);
    });
}

/// `server/scenes/probe_ball.toml` with its ball held in place for good
/// (an obstacle the probe presses), served for a custom device of 1.5 N.
const CUSTOM_SCENE: &str = r#"
name = "custom_profile_ball"
dimension = 3

[solver]
dt_max = 1.0e-3

[[bodies]]
name = "ball"
centre = [0.0, 0.0, 0.0]
radius = 0.04
subdivision = 2
mass = 0.1
edge_stiffness = 200.0
face_stiffness = 200.0
overpressure = 200.0
hold_until = inf
k_s = 600.0
b_s = 0.1

[probe]
shape = "sphere"
radius = 0.015
rest_position = [0.0, 0.0, 0.05]
count = 1
material = { k_s = 600.0, b_s = 0.1 }

[haptics]
device = "custom"

[haptics.profile]
max_force = 1.5
max_force_rate = 1000.0
max_stiffness = 800.0
max_damping = 4.0
workspace_radius = 0.2

[output]
end_time = 1.0
frame_rate = 30.0
"#;

#[test]
fn a_served_scene_with_a_custom_profile_renders_within_its_max_force() {
    within(Duration::from_secs(60), || {
        let dir = std::env::temp_dir().join(unique_name("sphaptic-custom-scene"));
        std::fs::create_dir_all(&dir).unwrap();
        let scene = dir.join("custom.toml");
        std::fs::write(&scene, CUSTOM_SCENE).unwrap();
        let server = ServerProcess::spawn(
            workspace_bin("sphaptic-server").to_str().unwrap(),
            &["serve", scene.to_str().unwrap()],
            &unique_name("custom"),
            Some(&unique_name("sphcu")),
            Duration::from_secs(20),
        );
        let mut client = server.client_builder(0).connect().unwrap();
        // Lowered at 10 cm/s from 7 cm (the probe clear of the ball) to 2 cm
        // above its centre, the probe's surface 3.5 cm inside it, and held:
        // far past 1.5 N of coupling, so the profile's limit is what holds
        // the force.
        let mut answers = Vec::new();
        for n in 0..1500 {
            let z = (0.07 - 1e-4 * f64::from(n)).max(0.02);
            let a = client
                .exchange(at(z), Duration::from_millis(50))
                .expect("answer");
            answers.push(a);
            std::thread::sleep(Duration::from_millis(1));
        }
        for a in &answers {
            assert_eq!(a.flags & force_flags::REJECTED, 0, "{a:?}");
            assert_eq!(a.max_force, 1.5, "the custom profile's limit: {a:?}");
            assert!(
                norm(&a.force) <= 1.5 * (1.0 + 1e-12),
                "answer {}: |F| = {} N above the profile's 1.5 N",
                a.seq,
                norm(&a.force)
            );
        }
        let last = answers.last().unwrap();
        assert!(
            (norm(&last.force) - 1.5).abs() < 1e-9 && last.force[2] > 0.0,
            "pushed up on the profile's clamp: {:?}",
            last.force
        );
        drop(server);
        let _ = std::fs::remove_dir_all(&dir);
    });
}
