//! Crashes: a client killed with SIGKILL mid-stream does not disturb the
//! server or other clients, and a new client takes its probe; a server
//! killed with SIGKILL makes the client's watchdog command zero force within
//! its timeout, and a restarted server cleans up and serves again; a
//! server stopped (SIGSTOP, as a debugger or job control stops it) and
//! continued answers again.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use sphaptic_client::{DeviceLoop, HapticDevice, ProbePose};
use sphaptic_tests::{ServerProcess, leftover_files, unique_name, within, workspace_bin};

const FIXTURE: &str = env!("CARGO_BIN_EXE_sphaptic-fixture-server");

fn at(z: f64) -> ProbePose {
    ProbePose {
        position: [0.0, 0.0, z],
        ..ProbePose::default()
    }
}

/// A device held still at height `z`.
struct Still(f64);

impl HapticDevice for Still {
    fn read_pose(&mut self, _t: f64) -> ProbePose {
        at(self.0)
    }

    fn write_force(&mut self, _force: [f64; 3], _t: f64) {}
}

#[test]
fn client_killed_mid_stream_leaves_others_served_and_its_probe_reusable() {
    within(Duration::from_secs(40), || {
        let server = ServerProcess::spawn(
            FIXTURE,
            &["--probes", "2"],
            &unique_name("crash-c"),
            Some(&unique_name("sphx")),
            Duration::from_secs(10),
        );
        let mut probe = Command::new(workspace_bin("sphaptic-probe"))
            .args(["--preset", "stir", "--probe-id", "1", "--loop-for", "30"])
            .args([
                "--instance",
                &server.instance,
                "--iox2-prefix",
                server.prefix.as_deref().unwrap(),
            ])
            .stdout(Stdio::null())
            .spawn()
            .expect("sphaptic-probe starts");
        let mut client = server.client_builder(0).connect().unwrap();
        let started = Instant::now();
        let mut answered = 0;
        let mut serve_until = |t: Duration| {
            while started.elapsed() < t {
                let f = client
                    .exchange(at(0.01), Duration::from_millis(20))
                    .expect("still served");
                assert!(f.force.iter().all(|c| c.is_finite()));
                answered += 1;
                std::thread::sleep(Duration::from_millis(1));
            }
        };
        serve_until(Duration::from_millis(500));
        probe.kill().unwrap(); // SIGKILL mid-stream
        probe.wait().unwrap();
        serve_until(Duration::from_millis(1500));
        assert!(answered > 500, "{answered}");
        let mut successor = server
            .client_builder(1)
            .connect()
            .expect("probe 1 is free again");
        for _ in 0..50 {
            successor
                .exchange(at(0.01), Duration::from_millis(20))
                .unwrap();
        }
    });
}

/// The haptic thread waits for poses on an event whose timed receive
/// returns EINTR when the stopped process is continued; it took that for a
/// failure and stopped answering (found by the Python client's render
/// test), while the daemon ran on.
#[test]
fn server_stopped_and_continued_answers_again() {
    within(Duration::from_secs(40), || {
        let server = ServerProcess::spawn(
            FIXTURE,
            &[],
            &unique_name("crash-stop"),
            Some(&unique_name("sphs")),
            Duration::from_secs(10),
        );
        let mut client = server.client_builder(0).connect().unwrap();
        let pid = server.child.id().to_string();
        let signal = |name: &str| {
            let status = Command::new("kill")
                .args([name, &pid])
                .status()
                .expect("kill runs");
            assert!(status.success(), "kill {name}");
        };
        for round in 0..3 {
            for _ in 0..100 {
                let f = client
                    .exchange(at(-0.002), Duration::from_millis(50))
                    .unwrap_or_else(|e| panic!("round {round}: not answered: {e}"));
                assert!(f.force.iter().all(|c| c.is_finite()));
                std::thread::sleep(Duration::from_millis(1));
            }
            signal("-STOP");
            // A signal is delivered asynchronously: wait until the kernel
            // reports the process stopped (state `T` in /proc/<pid>/stat).
            let stat = format!("/proc/{pid}/stat");
            let since = Instant::now();
            while !std::fs::read_to_string(&stat)
                .unwrap()
                .rsplit_once(") ")
                .is_some_and(|(_, rest)| rest.starts_with('T'))
            {
                assert!(since.elapsed() < Duration::from_secs(5), "not stopped");
                std::thread::sleep(Duration::from_millis(1));
            }
            // Poses sent to the stopped server go unanswered.
            for _ in 0..20 {
                assert!(
                    client
                        .exchange(at(-0.002), Duration::from_millis(2))
                        .is_err()
                );
            }
            signal("-CONT");
        }
    });
}

#[test]
fn server_killed_trips_watchdog_within_timeout_and_restart_serves_again() {
    within(Duration::from_secs(40), || {
        let instance = unique_name("crash-s");
        let prefix = unique_name("sphx");
        // The wall is above the probe: a steady upward force while served.
        let args = ["--wall-z", "0.05", "--stiffness", "500"];
        let mut server = ServerProcess::spawn(
            FIXTURE,
            &args,
            &instance,
            Some(&prefix),
            Duration::from_secs(10),
        );
        let mut client = server.client_builder(0).connect().unwrap();
        let timeout = Duration::from_millis(20);
        let mut killed_at = None;
        let mut zero_at = None;
        let mut pressed = 0.0f64;
        let stats = DeviceLoop::new(1000.0)
            .watchdog_timeout(timeout)
            .run(
                &mut client,
                &mut Still(0.04),
                Duration::from_millis(900),
                |tick| {
                    let now = Instant::now();
                    match killed_at {
                        None if tick.t > 0.5 => {
                            pressed = tick.commanded[2];
                            server.signal(libc::SIGKILL);
                            killed_at = Some(now);
                        }
                        Some(_) if zero_at.is_none() && tick.commanded == [0.0; 3] => {
                            zero_at = Some(now)
                        }
                        _ => {}
                    }
                },
            )
            .unwrap();
        assert!(pressed > 1.0, "force before the kill: {pressed}");
        let latency = zero_at.expect("watchdog commanded zero") - killed_at.unwrap();
        // Within the timeout, plus the tick it is noticed on and scheduling
        // slack on a loaded 2-core machine.
        assert!(
            latency <= timeout + Duration::from_millis(10),
            "{latency:?}"
        );
        assert_eq!(stats.watchdog_trips, 1);
        server.wait_exit(Duration::from_secs(2)).expect("killed");
        drop(client);

        let mut restarted = ServerProcess::spawn(
            FIXTURE,
            &args,
            &instance,
            Some(&prefix),
            Duration::from_secs(10),
        );
        let mut fresh = restarted
            .client_builder(0)
            .connect()
            .expect("restarted server serves");
        let mut last = None;
        for _ in 0..300 {
            last = Some(fresh.exchange(at(0.04), Duration::from_millis(20)).unwrap());
            std::thread::sleep(Duration::from_millis(1));
        }
        assert!(last.unwrap().force[2] > 1.0);
        // The restarted server removed what the killed one left: after its
        // clean shutdown nothing of either remains.
        drop(fresh);
        restarted.signal(libc::SIGTERM);
        assert!(
            restarted
                .wait_exit(Duration::from_secs(5))
                .expect("exits")
                .success()
        );
        assert_eq!(leftover_files(&prefix), Vec::<String>::new());
    });
}
