//! The server's diagnostics go through `log` under `RUST_LOG`, to stderr:
//! the real `sphaptic-server serve` logs that it serves and a status line
//! per status period (target `sphaptic::status`, at info), `RUST_LOG`
//! silences the status line alone, and the shutdown summary is the
//! command's output on stdout, as text for a person.

use std::io::{BufRead, BufReader, Read};
use std::process::{Command, Stdio};
use std::sync::mpsc::{Receiver, channel};
use std::time::{Duration, Instant};

use sphaptic_tests::{ServerProcess, unique_name, within, workspace_bin};

/// `sphaptic-server serve haptic_wcsph` under `rust_log`, its stderr
/// lines sent to the receiver as they come.
fn serve(rust_log: &str) -> (ServerProcess, Receiver<String>) {
    let mut command = Command::new(workspace_bin("sphaptic-server"));
    command
        .args(["serve", "haptic_wcsph"])
        .env("RUST_LOG", rust_log)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let mut server =
        ServerProcess::spawn_command(command, &unique_name("log"), None, Duration::from_secs(20));
    let stderr = server.child.stderr.take().unwrap();
    let (lines, received) = channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if lines.send(line).is_err() {
                break;
            }
        }
    });
    (server, received)
}

/// SIGINT, the clean exit, and the child's stdout.
fn interrupt(mut server: ServerProcess) -> String {
    server.signal(libc::SIGINT);
    let status = server
        .wait_exit(Duration::from_secs(10))
        .expect("the server exits on SIGINT");
    assert!(status.success(), "{status}");
    let mut stdout = String::new();
    server
        .child
        .stdout
        .take()
        .unwrap()
        .read_to_string(&mut stdout)
        .unwrap();
    stdout
}

fn is_status_line(line: &str) -> bool {
    line.contains("sphaptic::status") && line.contains("RTF")
}

#[test]
fn status_lines_are_logged_at_info_and_rust_log_silences_them_alone() {
    within(Duration::from_secs(90), || {
        let (server, lines) = serve("info");
        let until = Instant::now() + Duration::from_secs(20);
        let mut seen = vec![];
        while !seen.iter().any(|l: &String| is_status_line(l)) {
            let left = until.saturating_duration_since(Instant::now());
            match lines.recv_timeout(left) {
                Ok(line) => seen.push(line),
                Err(_) => panic!("no status line within 20 s; stderr: {seen:#?}"),
            }
        }
        assert!(
            seen.iter()
                .any(|l| l.contains("INFO") && l.contains("serving")),
            "{seen:#?}"
        );
        let stdout = interrupt(server);
        assert!(stdout.contains("shut down after"), "{stdout}");
        assert!(!stdout.contains("ServeSummary"), "{stdout}");

        // The status line off, the rest of the info log on: three status
        // periods pass (read back as three `ServerStatus` samples, which
        // the daemon publishes where it logs the line) without one.
        let (server, lines) = serve("info,sphaptic::status=off");
        let mut client = server.client_builder(0).connect().unwrap();
        let mut times = vec![];
        while times.len() < 3 {
            let s = client.status(Duration::from_secs(5)).unwrap();
            if times.last() != Some(&s.sim_time) {
                times.push(s.sim_time);
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        drop(client);
        interrupt(server);
        // The reader ends at the exited child's end of file.
        let seen: Vec<String> = lines.iter().collect();
        assert!(seen.iter().any(|l| l.contains("serving")), "{seen:#?}");
        assert!(!seen.iter().any(|l| is_status_line(l)), "{seen:#?}");
    });
}
