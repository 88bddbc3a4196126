//! Bad input: NaN, infinite and absurdly distant poses are rejected and
//! counted; the force stays finite and the probe keeps working.

use std::time::Duration;

use sphaptic_client::{ProbePose, force_flags};
use sphaptic_tests::{ServerProcess, unique_name, within};

const FIXTURE: &str = env!("CARGO_BIN_EXE_sphaptic-fixture-server");

#[test]
fn nan_infinite_and_distant_poses_are_rejected_counted_and_force_stays_finite() {
    within(Duration::from_secs(30), || {
        let server = ServerProcess::spawn(
            FIXTURE,
            &["--wall-z", "0.05"],
            &unique_name("bad"),
            Some(&unique_name("sphx")),
            Duration::from_secs(10),
        );
        let mut client = server.client_builder(0).connect().unwrap();
        let good = ProbePose {
            position: [0.0, 0.0, 0.045],
            ..ProbePose::default()
        };
        for _ in 0..200 {
            client.exchange(good, Duration::from_millis(20)).unwrap();
            std::thread::sleep(Duration::from_millis(1));
        }
        let bad = [
            [f64::NAN, 0.0, 0.0],
            [0.0, f64::INFINITY, 0.0],
            [0.0, 0.0, f64::NEG_INFINITY],
            [1e6, 0.0, 0.0],
        ];
        for position in bad {
            let f = client
                .exchange(ProbePose { position, ..good }, Duration::from_millis(20))
                .unwrap();
            assert!(f.flags & force_flags::REJECTED != 0, "{position:?}");
            assert_eq!(f.force, [0.0; 3]);
        }
        let mut quaternion = good;
        quaternion.orientation[0] = f64::NAN;
        assert!(
            client
                .exchange(quaternion, Duration::from_millis(20))
                .unwrap()
                .flags
                & force_flags::REJECTED
                != 0
        );
        // The probe carries on from where it was: finite, still pressed.
        let f = client.exchange(good, Duration::from_millis(20)).unwrap();
        assert_eq!(f.flags & force_flags::REJECTED, 0);
        assert!(
            f.force.iter().all(|c| c.is_finite()) && f.force[2] > 0.5,
            "{f:?}"
        );
        let since = sphaptic_client::time::monotonic_ns();
        let status = loop {
            client.exchange(good, Duration::from_millis(20)).unwrap();
            let s = client.status(Duration::from_secs(2)).unwrap();
            if s.server_time_ns > since {
                break s;
            }
            std::thread::sleep(Duration::from_millis(1));
        };
        assert_eq!(status.rejected_poses, 5);
    });
}
