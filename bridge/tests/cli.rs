//! The `sphaptic-bridge` binary refuses a malformed Zenoh endpoint at start,
//! naming the key and the endpoint, on either side. (As this package's
//! integration test it also has `cargo test --workspace` build the binary
//! that `tests/tests/e2e_bridge.rs` runs between two network namespaces.)

use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Runs the bridge with `args`, failing the test if it is still running
/// after 20 s (a malformed endpoint must end it at once).
fn run(args: &[&str]) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_sphaptic-bridge"))
        .args(args)
        .env("RUST_BACKTRACE", "0")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("sphaptic-bridge starts");
    let start = Instant::now();
    while child.try_wait().expect("wait").is_none() {
        if start.elapsed() > Duration::from_secs(20) {
            let _ = child.kill();
            panic!("sphaptic-bridge {args:?} still running after 20 s");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().expect("output")
}

#[test]
fn a_malformed_endpoint_is_refused_naming_it() {
    for (side, flag, key) in [
        ("server", "--listen", "listen/endpoints"),
        ("device", "--connect", "connect/endpoints"),
    ] {
        let out = run(&[side, "--instance", "cli_test", flag, "notanendpoint"]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{side}: exited {:?}", out.status);
        assert!(
            stderr.contains(key) && stderr.contains("notanendpoint"),
            "{side}: {stderr}"
        );
    }
}
