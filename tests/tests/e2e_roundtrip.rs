//! End to end against the fixture server (an analytic spring wall in a real
//! daemon process): pose in, force out, sequence numbers matched; the force
//! pressing into the wall matches the coupling and wall springs in series;
//! control requests and status.

use std::time::Duration;

use sphaptic_client::{ControlCommand, ControlRequest, ProbePose, force_flags};
use sphaptic_proto::{control_status, status_flags};
use sphaptic_server::haptics::device::DeviceProfile;
use sphaptic_server::haptics::proxy::CouplingGains;
use sphaptic_tests::{ServerProcess, unique_name, within};

const FIXTURE: &str = env!("CARGO_BIN_EXE_sphaptic-fixture-server");
const WALL_K: f64 = 500.0;

fn fixture(extra: &[&str]) -> ServerProcess {
    let mut args = vec!["--stiffness", "500", "--damping", "0"];
    args.extend_from_slice(extra);
    ServerProcess::spawn(
        FIXTURE,
        &args,
        &unique_name("e2e"),
        Some(&unique_name("sphx")),
        Duration::from_secs(10),
    )
}

fn at(z: f64) -> ProbePose {
    ProbePose {
        position: [0.0, 0.0, z],
        ..ProbePose::default()
    }
}

/// Runs `n` 1 kHz exchanges at height `z`; the last answer.
fn hold(client: &mut sphaptic_client::Client, z: f64, n: usize) -> sphaptic_client::ContactForce {
    let mut last = None;
    for _ in 0..n {
        let f = client
            .exchange(at(z), Duration::from_millis(50))
            .expect("answer");
        last = Some(f);
        std::thread::sleep(Duration::from_millis(1));
    }
    last.unwrap()
}

/// Keeps every client exchanging at its height (so its probe stays
/// connected) until a status published after the call arrives.
fn status_while_exchanging(
    clients: &mut [(&mut sphaptic_client::Client, f64)],
) -> sphaptic_proto::ServerStatus {
    let since = sphaptic_client::time::monotonic_ns();
    for _ in 0..3000 {
        for (client, z) in clients.iter_mut() {
            client
                .exchange(at(*z), Duration::from_millis(50))
                .expect("answer");
        }
        if let Ok(s) = clients[0].0.status(Duration::ZERO)
            && s.server_time_ns > since
        {
            return s;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    panic!("no status within 3000 exchanges");
}

#[test]
fn pose_in_force_out_sequence_numbers_match() {
    within(Duration::from_secs(30), || {
        let server = fixture(&[]);
        let mut client = server.client_builder(0).connect().unwrap();
        let mut seqs = vec![];
        for i in 0..200 {
            let mut pose = at(0.01);
            pose.seq = 999; // overwritten by the client
            let f = client.exchange(pose, Duration::from_millis(50)).unwrap();
            assert_eq!(f.probe_id, 0);
            assert!(f.force.iter().all(|c| c.is_finite()));
            assert_eq!(f.flags & force_flags::REJECTED, 0);
            seqs.push(f.seq);
            if i % 10 == 0 {
                std::thread::sleep(Duration::from_millis(1));
            }
        }
        assert_eq!(seqs, (1..=200).collect::<Vec<u64>>());
        assert_eq!(client.stale_answers(), 0);
    });
}

#[test]
fn send_pose_does_not_wait_and_latest_force_returns_the_newest_answer() {
    within(Duration::from_secs(30), || {
        let server = fixture(&[]);
        let mut client = server.client_builder(0).connect().unwrap();
        // Nothing sent yet: nothing to return, and no waiting for it.
        assert_eq!(client.latest_force().unwrap(), None);
        // Three poses in a row; once all three are answered (the fixture
        // answers within microseconds), one call returns only the newest.
        let seqs: Vec<u64> = (0..3)
            .map(|_| client.send_pose(at(-0.002)).unwrap())
            .collect();
        assert_eq!(seqs, [1, 2, 3]);
        std::thread::sleep(Duration::from_millis(200));
        let newest = client
            .latest_force()
            .unwrap()
            .expect("an answer within 0.2 s");
        assert_eq!((newest.seq, newest.probe_id), (3, 0));
        assert!(newest.force.iter().all(|c| c.is_finite()));
        // Each answer is returned once; later calls return none until the next pose.
        assert_eq!(client.latest_force().unwrap(), None);
        // An exchange after them is answered by its own seq, and the answers
        // to the non-blocking poses are not counted as stale.
        assert_eq!(
            client
                .exchange(at(-0.002), Duration::from_millis(50))
                .unwrap()
                .seq,
            4
        );
        assert_eq!(client.stale_answers(), 0);
    });
}

#[test]
fn pressing_into_the_wall_feels_coupling_and_wall_springs_in_series() {
    within(Duration::from_secs(30), || {
        let server = fixture(&[]);
        let mut client = server.client_builder(0).connect().unwrap();
        // Free space above the wall: no force.
        let free = hold(&mut client, 0.02, 200);
        assert!(free.force.iter().all(|c| c.abs() < 1e-6), "{free:?}");
        assert_eq!(free.flags & force_flags::IN_CONTACT, 0);
        // 2 mm into the wall, at rest: F = k_c k / (k_c + k) · d, upward.
        let depth = 0.002;
        let f = hold(&mut client, -depth, 600);
        let k_c = CouplingGains::for_device(&DeviceProfile::phantom_omni()).stiffness;
        let expected = k_c * WALL_K / (k_c + WALL_K) * depth;
        assert!(f.flags & force_flags::IN_CONTACT != 0, "{f:?}");
        assert!(
            (f.force[2] - expected).abs() < 0.05 * expected,
            "{} vs {expected}",
            f.force[2]
        );
        assert!(f.force[0].abs() < 1e-9 && f.force[1].abs() < 1e-9);
        assert!(f.proxy_position[2] > -depth && f.proxy_position[2] < 0.0);
        assert!(f.solver_step > 0 && f.sim_time > 0.0);
    });
}

#[test]
fn control_requests_pause_resume_and_set_parameters() {
    within(Duration::from_secs(30), || {
        let server = fixture(&[]);
        let mut client = server.client_builder(0).connect().unwrap();
        let t = Duration::from_secs(3);
        let ok = |r: sphaptic_client::ControlReply| {
            assert_eq!(r.status, control_status::OK, "{}", r.message_str());
        };
        ok(client
            .control(ControlRequest::new(ControlCommand::Pause), t)
            .unwrap());
        let paused = client.fresh_status(t).unwrap();
        assert!(paused.flags & status_flags::PAUSED != 0);
        let f = client
            .exchange(at(0.01), Duration::from_millis(50))
            .unwrap();
        assert!(f.flags & force_flags::PAUSED != 0);
        ok(client
            .control(ControlRequest::new(ControlCommand::Resume), t)
            .unwrap());
        // Raising the wall above the probe puts it in contact.
        ok(client
            .control(ControlRequest::set_parameter("wall.z", "0.05").unwrap(), t)
            .unwrap());
        let f = hold(&mut client, 0.04, 300);
        assert!(f.force[2] > 0.5, "{f:?}");
        let refused = client
            .control(
                ControlRequest::set_parameter("wall.colour", "red").unwrap(),
                t,
            )
            .unwrap();
        assert_eq!(refused.status, control_status::REJECTED);
        assert!(refused.message_str().contains("wall.colour"));
        ok(client
            .control(ControlRequest::new(ControlCommand::Reset), t)
            .unwrap());
        // The first status may still carry the solver report of the window
        // that spanned the pause; the second covers a full unpaused window.
        status_while_exchanging(&mut [(&mut client, 0.04)]);
        let status = status_while_exchanging(&mut [(&mut client, 0.04)]);
        assert_eq!(status.connected_probes, 1);
        assert_eq!(status.max_probes, 1);
        assert!(status.solver_rate_hz > 500.0, "{status:?}");
        assert!((status.real_time_factor - 1.0).abs() < 0.2, "{status:?}");
        assert_eq!(status.effects().collect::<Vec<_>>(), ["spring_wall"]);
        assert!(status.poses_answered >= 301);
    });
}

#[test]
fn two_probes_are_answered_independently() {
    within(Duration::from_secs(30), || {
        let server = fixture(&["--probes", "2"]);
        let mut a = server.client_builder(0).connect().unwrap();
        let mut b = server.client_builder(1).connect().unwrap();
        let (mut fa, mut fb) = (None, None);
        for _ in 0..400 {
            fa = Some(a.exchange(at(0.01), Duration::from_millis(50)).unwrap());
            fb = Some(b.exchange(at(-0.003), Duration::from_millis(50)).unwrap());
            std::thread::sleep(Duration::from_millis(1));
        }
        let (fa, fb) = (fa.unwrap(), fb.unwrap());
        assert_eq!((fa.probe_id, fb.probe_id), (0, 1));
        assert!(
            fa.force[2].abs() < 1e-6,
            "probe 0 is above the wall: {fa:?}"
        );
        assert!(fb.force[2] > 0.3, "probe 1 is in the wall: {fb:?}");
        let status = status_while_exchanging(&mut [(&mut a, 0.01), (&mut b, -0.003)]);
        assert_eq!(status.connected_probes, 2);
        let refused = server.client_builder(2).connect().err().unwrap();
        assert_eq!(
            refused,
            sphaptic_client::ConnectError::ProbeRefused {
                probe_id: 2,
                max_probes: 2
            }
        );
    });
}

/// With spin-before-arrival (`--anticipate-us`) the haptic thread sleeps on
/// the clock, not the event, between a periodic client's poses: every pose
/// must still be answered with its own sequence number, for one 1 kHz client
/// and for two unsynchronised ones (where the prediction must turn itself
/// off rather than make one client wait).
#[test]
fn anticipating_server_answers_periodic_and_unsynchronised_clients() {
    within(Duration::from_secs(60), || {
        let server = fixture(&["--probes", "2", "--anticipate-us", "150"]);
        let mut first = server.client_builder(0).connect().unwrap();
        let mut second = server.client_builder(1).connect().unwrap();
        let period = Duration::from_millis(1);
        let mut due = std::time::Instant::now();
        for i in 0..1500 {
            let f = first.exchange(at(0.01), Duration::from_millis(20));
            let f = f.unwrap_or_else(|e| panic!("pose {i} of the lone client: {e}"));
            assert_eq!(f.seq, i + 1);
            due += period;
            std::thread::sleep(due.saturating_duration_since(std::time::Instant::now()));
        }
        for i in 0..1500u64 {
            let client = if i % 3 == 0 { &mut second } else { &mut first };
            client
                .exchange(at(0.01), Duration::from_millis(20))
                .unwrap_or_else(|e| panic!("pose {i} of two clients: {e}"));
            due += Duration::from_micros(if i % 3 == 0 { 300 } else { 700 });
            std::thread::sleep(due.saturating_duration_since(std::time::Instant::now()));
        }
    });
}
