//! The Python example client (iceoryx2's own Python package and ctypes
//! mirrors of the wire types, no sphaptic code) against a real daemon:
//! handshake, every pose answered, the force of the spring wall. Skipped,
//! with the reason printed, when python3 or its iceoryx2 package is missing.

use std::process::Command;
use std::time::Duration;

use sphaptic_server::haptics::device::DeviceProfile;
use sphaptic_server::haptics::proxy::CouplingGains;
use sphaptic_tests::{ServerProcess, unique_name, within};

const FIXTURE: &str = env!("CARGO_BIN_EXE_sphaptic-fixture-server");
const CLIENT: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../client-sdk/python/sphaptic_client.py"
);

/// Why Python cannot run the example, if it cannot.
fn python_missing() -> Option<String> {
    match Command::new("python3")
        .args(["-c", "import iceoryx2"])
        .output()
    {
        Err(e) => Some(format!("python3 not runnable: {e}")),
        Ok(out) if !out.status.success() => Some(format!(
            "python3 lacks the iceoryx2 package (pip install \"iceoryx2==0.10.*\"): {}",
            String::from_utf8_lossy(&out.stderr)
                .lines()
                .last()
                .unwrap_or("")
        )),
        Ok(_) => None,
    }
}

#[test]
fn python_client_exchanges_poses_for_the_spring_wall_force() {
    if let Some(reason) = python_missing() {
        eprintln!("SKIPPED python_client_exchanges_poses_for_the_spring_wall_force: {reason}");
        return;
    }
    within(Duration::from_secs(60), || {
        // Python's iceoryx2 uses the default prefix: isolate by instance only.
        let server = ServerProcess::spawn(
            FIXTURE,
            &["--wall-z", "0.05", "--stiffness", "500", "--damping", "0"],
            &unique_name("py"),
            None,
            Duration::from_secs(10),
        );
        let out = Command::new("python3")
            .args([
                CLIENT,
                "--instance",
                &server.instance,
                "--count",
                "400",
                "--z",
                "0.045",
            ])
            .output()
            .expect("python3 runs");
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{stdout}{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(stdout.contains("answered 400/400"), "{stdout}");
        let fz: f64 = stdout
            .split_whitespace()
            .rev()
            .nth(1)
            .and_then(|s| s.parse().ok())
            .unwrap_or_else(|| panic!("no force in {stdout}"));
        // 5 mm into the wall: coupling and wall springs in series.
        let k_c = CouplingGains::for_device(&DeviceProfile::phantom_omni()).stiffness;
        let expected = k_c * 500.0 / (k_c + 500.0) * 0.005;
        assert!(
            (fz - expected).abs() < 0.05 * expected,
            "{fz} vs {expected}"
        );
    });
}

#[test]
fn python_client_of_another_protocol_version_is_refused() {
    if let Some(reason) = python_missing() {
        eprintln!("SKIPPED python_client_of_another_protocol_version_is_refused: {reason}");
        return;
    }
    within(Duration::from_secs(60), || {
        let server = ServerProcess::spawn(
            FIXTURE,
            &[],
            &unique_name("pyv"),
            None,
            Duration::from_secs(10),
        );
        // The same client, claiming the next protocol version.
        let script = format!(
            "import sys; sys.argv = ['x', '--instance', '{}']; sys.path.insert(0, '{}'); \
             import sphaptic_client as c; c.PROTOCOL_VERSION += 1; sys.exit(c.main())",
            server.instance,
            std::path::Path::new(CLIENT).parent().unwrap().display()
        );
        let out = Command::new("python3")
            .args(["-c", &script])
            .output()
            .expect("python3 runs");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{stderr}");
        assert!(
            stderr.contains("server speaks protocol v2, this client v3"),
            "{stderr}"
        );
    });
}
