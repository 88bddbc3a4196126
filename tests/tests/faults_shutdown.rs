//! Clean shutdown: SIGTERM and SIGINT end the daemon with exit status 0
//! and leave nothing of it in /dev/shm or under /tmp/iceoryx2 (the
//! domain-wide `.global_mgmt` counter excepted, see `leftover_files`).

use std::time::Duration;

use sphaptic_client::ProbePose;
use sphaptic_tests::{ServerProcess, leftover_files, unique_name, within};

const FIXTURE: &str = env!("CARGO_BIN_EXE_sphaptic-fixture-server");

fn shutdown_leaves_no_shared_memory(signal: i32) {
    let prefix = unique_name("sphq");
    let mut server = ServerProcess::spawn(
        FIXTURE,
        &[],
        &unique_name("down"),
        Some(&prefix),
        Duration::from_secs(10),
    );
    {
        let mut client = server.client_builder(0).connect().unwrap();
        for _ in 0..50 {
            client
                .exchange(ProbePose::default(), Duration::from_millis(20))
                .unwrap();
        }
        assert!(
            !leftover_files(&prefix).is_empty(),
            "the server's files carry the prefix"
        );
    }
    server.signal(signal);
    let status = server
        .wait_exit(Duration::from_secs(5))
        .expect("exits on the signal");
    assert!(status.success(), "{status}");
    assert_eq!(leftover_files(&prefix), Vec::<String>::new());
}

#[test]
fn sigterm_shuts_down_cleanly_leaving_no_shared_memory() {
    within(Duration::from_secs(30), || {
        shutdown_leaves_no_shared_memory(libc::SIGTERM)
    });
}

#[test]
fn sigint_shuts_down_cleanly_leaving_no_shared_memory() {
    within(Duration::from_secs(30), || {
        shutdown_leaves_no_shared_memory(libc::SIGINT)
    });
}
