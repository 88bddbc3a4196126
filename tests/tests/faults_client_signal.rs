//! A client stops cleanly on SIGINT and SIGTERM: `sphaptic-probe --loop-for
//! 30 --csv FILE`, pressed into the fixture's spring wall, gets the real
//! signal after it has logged about a second of ticks, and must exit 0
//! within a short bound, print its summary, leave a CSV whose every row is
//! complete and whose row count is the summary's tick count, and have
//! commanded zero force last although the wall was pushing back.

use std::io::Read;
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use sphaptic_tests::{ServerProcess, unique_name, within, workspace_bin};

const FIXTURE: &str = env!("CARGO_BIN_EXE_sphaptic-fixture-server");

/// The two tests take turns: each runs a 1 kHz client against its own
/// server, and on 2 cores side by side they would slow each other down.
static TURNS: Mutex<()> = Mutex::new(());

/// Rows (ticks) logged before the signal is sent: about a second at 1 kHz.
const ROWS_BEFORE_SIGNAL: usize = 800;
/// Fields of a CSV row: t, x, y, z, fx, fy, fz, round_trip_us, flags.
const FIELDS: usize = 9;

fn rows_in(path: &std::path::Path) -> usize {
    std::fs::read(path)
        .map(|b| b.iter().filter(|&&c| c == b'\n').count().saturating_sub(1))
        .unwrap_or(0)
}

/// All that is left in a child's captured pipe.
fn drain(pipe: Option<impl Read>) -> String {
    let mut text = String::new();
    pipe.expect("captured")
        .read_to_string(&mut text)
        .expect("pipe reads");
    text
}

fn probe_stops_cleanly_on(signal: i32, name: &str) {
    let _turn = TURNS.lock().unwrap_or_else(|e| e.into_inner());
    let prefix = unique_name("sphsig");
    let server = ServerProcess::spawn(
        FIXTURE,
        &["--wall-z", "0.0", "--stiffness", "500"],
        &unique_name("sig"),
        Some(&prefix),
        Duration::from_secs(10),
    );
    let dir = std::env::temp_dir().join(unique_name("sphaptic-probe-signal"));
    std::fs::create_dir_all(&dir).unwrap();
    // Held 4 mm inside the wall: the fixture pushes back with about 2 N, so
    // a zero final force is the release, not the scene.
    let script = dir.join("press.toml");
    std::fs::write(
        &script,
        "start = [0.0, 0.0, -0.004]\n[[segment]]\nkind = \"hold\"\nduration = 60.0\n",
    )
    .unwrap();
    let csv = dir.join("log.csv");
    let mut probe = Command::new(workspace_bin("sphaptic-probe"))
        .arg(&script)
        .args(["--instance", &server.instance, "--iox2-prefix", &prefix])
        .args(["--loop-for", "30", "--csv"])
        .arg(&csv)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start sphaptic-probe");

    // Evidence it runs: the CSV grows to about a second of ticks.
    let until = Instant::now() + Duration::from_secs(20);
    while rows_in(&csv) < ROWS_BEFORE_SIGNAL {
        if let Some(status) = probe.try_wait().unwrap() {
            let err = drain(probe.stderr.take());
            panic!("sphaptic-probe exited before the signal: {status}; stderr: {err}");
        }
        assert!(
            Instant::now() < until,
            "the CSV never reached {ROWS_BEFORE_SIGNAL} rows ({} so far)",
            rows_in(&csv)
        );
        std::thread::sleep(Duration::from_millis(20));
    }

    // SAFETY: kill(2) on our own child's pid.
    unsafe { libc::kill(probe.id() as i32, signal) };
    let sent = Instant::now();
    let status = loop {
        if let Some(status) = probe.try_wait().unwrap() {
            break status;
        }
        if sent.elapsed() > Duration::from_secs(3) {
            let _ = probe.kill();
            let _ = probe.wait();
            panic!("sphaptic-probe did not exit within 3 s of {name}");
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let out = drain(probe.stdout.take());
    let err = drain(probe.stderr.take());
    assert!(
        status.success(),
        "exit status after {name}: {status}; stdout: {out}; stderr: {err}"
    );
    assert!(
        out.contains(&format!("sphaptic-probe: stopped by {name} after ")),
        "no stop line for {name} in: {out}"
    );

    // The summary's tick count and final force.
    let summary = out
        .lines()
        .find(|l| l.starts_with("sphaptic-probe: ") && l.contains(" ticks at "))
        .unwrap_or_else(|| panic!("no summary in: {out}"));
    let ticks: usize = summary["sphaptic-probe: ".len()..]
        .split(' ')
        .next()
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no tick count in: {summary}"));
    let final_force = summary
        .split("final force [")
        .nth(1)
        .and_then(|rest| rest.split(']').next())
        .unwrap_or_else(|| panic!("no final force in: {summary}"));
    let final_force: Vec<f64> = final_force
        .split(',')
        .map(|c| c.trim().parse().unwrap())
        .collect();
    assert_eq!(
        final_force,
        [0.0, 0.0, 0.0],
        "final force commanded: {summary}"
    );

    // Stopped by the signal, not by --loop-for 30.
    assert!(
        (ROWS_BEFORE_SIGNAL..10_000).contains(&ticks),
        "{ticks} ticks: the loop did not stop on {name}"
    );

    // The CSV is complete: a header, one full row per tick, a final newline.
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(text.ends_with('\n'), "the CSV ends mid-row");
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("t,x,y,z,fx,fy,fz,round_trip_us,flags"));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    for (i, row) in rows.iter().enumerate() {
        assert_eq!(row.len(), FIELDS, "CSV row {i} is incomplete: {row:?}");
        for cell in [0, 1, 2, 3, 4, 5, 6] {
            row[cell]
                .parse::<f64>()
                .unwrap_or_else(|_| panic!("CSV row {i}: {:?} is not a number", row[cell]));
        }
    }
    assert_eq!(rows.len(), ticks, "CSV rows vs the summary's tick count");
    // The wall was pushing back until the end: the last ticks commanded a
    // clear upward force, so the zero above is the release.
    let fz: f64 = rows.last().unwrap()[6].parse().unwrap();
    assert!(
        fz > 0.5,
        "last logged force fz = {fz} N: the probe was not pressed into the wall"
    );

    drop(server);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn probe_stops_cleanly_on_sigint() {
    within(Duration::from_secs(60), || {
        probe_stops_cleanly_on(libc::SIGINT, "SIGINT")
    });
}

#[test]
fn probe_stops_cleanly_on_sigterm() {
    within(Duration::from_secs(60), || {
        probe_stops_cleanly_on(libc::SIGTERM, "SIGTERM")
    });
}
