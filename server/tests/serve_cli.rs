//! `sphaptic-server serve --instance NAME` serves the default scene to a
//! client and shuts down cleanly on SIGTERM. (Also makes `cargo test` build
//! the binary for the process-level tests in `tests/`.)

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use sphaptic_client::{Client, ProbePose};

#[test]
fn serve_answers_a_client_and_exits_cleanly_on_sigterm() {
    let instance = format!("cli-{}", std::process::id());
    let mut child = Command::new(env!("CARGO_BIN_EXE_sphaptic-server"))
        .args(["serve", "--instance", &instance])
        .stdout(Stdio::null())
        .spawn()
        .expect("sphaptic-server starts");
    let until = Instant::now() + Duration::from_secs(30);
    let mut client = loop {
        match Client::builder()
            .instance(&instance)
            .connect_timeout(Duration::from_millis(200))
            .connect()
        {
            Ok(c) => break c,
            Err(e) if Instant::now() > until => {
                let _ = child.kill();
                let _ = child.wait();
                panic!("never served: {e}");
            }
            Err(_) => std::thread::sleep(Duration::from_millis(100)),
        }
    };
    let pose = ProbePose {
        position: [0.0, 0.0, 0.1],
        ..ProbePose::default()
    };
    for _ in 0..100 {
        let f = client
            .exchange(pose, Duration::from_millis(50))
            .expect("answered");
        assert!(f.force.iter().all(|c| c.is_finite()));
    }
    let status = client.fresh_status(Duration::from_secs(3)).expect("status");
    assert!(
        status.effects().any(|e| e == "fluid"),
        "{:?}",
        status.effects().collect::<Vec<_>>()
    );
    assert!(status.particle_count > 0);
    drop(client);
    // SAFETY: kill(2) on our own child.
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let until = Instant::now() + Duration::from_secs(10);
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if Instant::now() > until {
            let _ = child.kill();
            let _ = child.wait();
            panic!("no exit within 10 s of SIGTERM");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(status.success(), "{status}");
}
