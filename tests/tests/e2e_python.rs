//! The Python client package (`client-sdk/python`, iceoryx2's own Python
//! package and ctypes mirrors of the wire types, no sphaptic code),
//! installed with pip into an environment under `target/`
//! ([`sphaptic_tests::python::CLIENT`]), against real fixture daemons: its
//! unit tests, its wire layout against `proto`'s, the console script's
//! exchanges with the spring wall, the handshake's version check and its
//! wait for a server still starting, the velocity flag as the server sees
//! it, status and control, and the iceoryx2 prefix. When the environment
//! cannot be made, every test fails naming what is missing.

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, Read};
use std::path::PathBuf;
use std::process::{Command, Output, Stdio};
use std::sync::Mutex;
use std::time::Duration;

use serde_json::Value;
use sphaptic_proto::clock::monotonic_ns;
use sphaptic_server::haptics::device::DeviceProfile;
use sphaptic_server::haptics::proxy::CouplingGains;
use sphaptic_tests::python::{CLIENT, python_of, repo, venv_of};
use sphaptic_tests::{ServerProcess, unique_name, within};

const FIXTURE: &str = env!("CARGO_BIN_EXE_sphaptic-fixture-server");

/// The tests of this file take turns: each runs a real-time daemon and a
/// spinning Python client, and the velocity check measures the proxy's
/// tracking, which a second pair on the same two cores would disturb.
static ONE_SERVER_AT_A_TIME: Mutex<()> = Mutex::new(());

fn turn() -> std::sync::MutexGuard<'static, ()> {
    ONE_SERVER_AT_A_TIME
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

fn python() -> PathBuf {
    python_of(&CLIENT)
}

fn checks_script() -> PathBuf {
    repo().join("client-sdk/python/tests/live_checks.py")
}

/// A unique iceoryx2 prefix, so the test's files are its own.
fn prefix(tag: &str) -> String {
    format!("{}_", unique_name(tag).replace('-', "_"))
}

fn text(out: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// Runs one check of `live_checks.py` against `server` and returns its JSON.
fn live_check(python: &PathBuf, check: &str, server: &ServerProcess) -> Value {
    let mut command = Command::new(python);
    command
        .arg(checks_script())
        .arg(check)
        .args(["--instance", &server.instance])
        .args(["--server-pid", &server.child.id().to_string()]);
    if let Some(p) = &server.prefix {
        command.args(["--iox2-prefix", p]);
    }
    let out = command.output().expect("the venv's python runs");
    assert!(out.status.success(), "live check {check}:\n{}", text(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let line = stdout.lines().last().unwrap_or_default();
    serde_json::from_str(line).unwrap_or_else(|e| panic!("{check}: {e}: {stdout}"))
}

fn spring_wall(args: &[&str], tag: &str) -> ServerProcess {
    ServerProcess::spawn(
        FIXTURE,
        args,
        &unique_name(tag),
        Some(&prefix(tag)),
        Duration::from_secs(10),
    )
}

#[test]
fn python_unit_tests_pass() {
    let python = python();
    let out = Command::new(&python)
        .args(["-m", "unittest", "discover", "-v", "-s"])
        .arg(repo().join("client-sdk/python/tests"))
        .output()
        .expect("the venv's python runs");
    let text = text(&out);
    assert!(out.status.success(), "{text}");
    let ran: usize = text
        .lines()
        .find_map(|l| {
            l.strip_prefix("Ran ")?
                .split_whitespace()
                .next()?
                .parse()
                .ok()
        })
        .unwrap_or_else(|| panic!("no test count in:\n{text}"));
    assert!(ran >= 15, "only {ran} Python tests ran:\n{text}");
    assert!(text.lines().any(|l| l == "OK"), "{text}");
}

/// Size, alignment, iceoryx2 type name and field offsets of a Rust wire type.
#[test]
fn python_wire_layout_and_constants_match_protos() {
    let python = python();
    let out = Command::new(&python)
        .args(["-m", "sphaptic_client.layout"])
        .output()
        .expect("the venv's python runs");
    assert!(out.status.success(), "{}", text(&out));
    let all: Value = serde_json::from_slice(&out.stdout).expect("layout JSON");
    let py = &all["types"];
    // The types the Python client mirrors, their layout from proto.
    let mirrored = [
        "ProbePose",
        "ContactForce",
        "ServerStatus",
        "ControlRequest",
        "ControlReply",
        "HelloRequest",
        "HelloReply",
    ];
    let rust: Vec<_> = sphaptic_proto::layout::wire_types()
        .into_iter()
        .filter(|t| mirrored.contains(&t.name))
        .collect();
    assert_eq!(rust.len(), mirrored.len(), "proto has every mirrored type");
    let py_types = py.as_object().expect("an object of types");
    assert_eq!(py_types.len(), rust.len(), "the types Python mirrors: {py}");
    for t in rust {
        let name = t.name;
        let fields: BTreeMap<String, usize> = t
            .fields
            .iter()
            .map(|f| (f.name.to_owned(), f.offset))
            .collect();
        let p = &py[name];
        assert_eq!(p["type_name"], t.type_name, "{name}");
        assert_eq!(p["size"], t.size, "{name} size");
        assert_eq!(p["align"], t.align, "{name} alignment");
        let py_fields: BTreeMap<String, usize> = serde_json::from_value(p["fields"].clone())
            .unwrap_or_else(|e| panic!("{name} fields: {e}"));
        assert_eq!(py_fields, fields, "{name} field offsets");
    }

    use sphaptic_proto::{
        ControlCommand, control_status, force_flags, pose_flags, qos, service, status_flags,
    };
    let number = |v: u64| Value::from(v);
    let rust: BTreeMap<&str, Value> = [
        (
            "PROTOCOL_VERSION",
            number(sphaptic_proto::PROTOCOL_VERSION.into()),
        ),
        ("HELLO_MAGIC", number(sphaptic_proto::HELLO_MAGIC.into())),
        ("NAME_LEN", number(sphaptic_proto::NAME_LEN as u64)),
        ("MAX_EFFECTS", number(sphaptic_proto::MAX_EFFECTS as u64)),
        ("MAX_STAGES", number(sphaptic_proto::MAX_STAGES as u64)),
        (
            "CONTROL_KEY_LEN",
            number(sphaptic_proto::CONTROL_KEY_LEN as u64),
        ),
        (
            "CONTROL_VALUE_LEN",
            number(sphaptic_proto::CONTROL_VALUE_LEN as u64),
        ),
        (
            "CONTROL_MESSAGE_LEN",
            number(sphaptic_proto::CONTROL_MESSAGE_LEN as u64),
        ),
        (
            "DeviceLimits::MIN_VALUE",
            Value::from(sphaptic_proto::DeviceLimits::MIN_VALUE),
        ),
        (
            "service::MAX_INSTANCE_LEN",
            number(service::MAX_INSTANCE_LEN as u64),
        ),
        ("service::POSE", service::POSE.into()),
        ("service::FORCE", service::FORCE.into()),
        ("service::STATUS", service::STATUS.into()),
        ("service::CONTROL", service::CONTROL.into()),
        ("service::HELLO", service::HELLO.into()),
        ("qos::MAX_CLIENTS", number(qos::MAX_CLIENTS as u64)),
        ("qos::MAX_NODES", number(qos::MAX_NODES as u64)),
        ("qos::POSE_BUFFER", number(qos::POSE_BUFFER as u64)),
        ("qos::FORCE_BUFFER", number(qos::FORCE_BUFFER as u64)),
        ("qos::STATUS_HISTORY", number(qos::STATUS_HISTORY as u64)),
        (
            "pose_flags::HAS_VELOCITY",
            number(pose_flags::HAS_VELOCITY.into()),
        ),
        (
            "pose_flags::HAS_LIMITS",
            number(pose_flags::HAS_LIMITS.into()),
        ),
        (
            "force_flags::IN_CONTACT",
            number(force_flags::IN_CONTACT.into()),
        ),
        ("force_flags::CLAMPED", number(force_flags::CLAMPED.into())),
        (
            "force_flags::MODEL_STALE",
            number(force_flags::MODEL_STALE.into()),
        ),
        (
            "force_flags::SOLVER_BEHIND",
            number(force_flags::SOLVER_BEHIND.into()),
        ),
        (
            "force_flags::REJECTED",
            number(force_flags::REJECTED.into()),
        ),
        ("force_flags::PAUSED", number(force_flags::PAUSED.into())),
        (
            "force_flags::DIVERGED",
            number(force_flags::DIVERGED.into()),
        ),
        ("status_flags::PAUSED", number(status_flags::PAUSED.into())),
        (
            "status_flags::SOLVER_BEHIND",
            number(status_flags::SOLVER_BEHIND.into()),
        ),
        (
            "status_flags::DIVERGED",
            number(status_flags::DIVERGED.into()),
        ),
        ("control_status::OK", number(control_status::OK.into())),
        (
            "control_status::UNKNOWN_COMMAND",
            number(control_status::UNKNOWN_COMMAND.into()),
        ),
        (
            "control_status::REJECTED",
            number(control_status::REJECTED.into()),
        ),
        (
            "control_status::TIMEOUT",
            number(control_status::TIMEOUT.into()),
        ),
        (
            "ControlCommand::RESET",
            number(ControlCommand::Reset as u64),
        ),
        (
            "ControlCommand::PAUSE",
            number(ControlCommand::Pause as u64),
        ),
        (
            "ControlCommand::RESUME",
            number(ControlCommand::Resume as u64),
        ),
        (
            "ControlCommand::SET_PARAMETER",
            number(ControlCommand::SetParameter as u64),
        ),
    ]
    .into();
    let py: BTreeMap<&str, Value> = all["constants"]
        .as_object()
        .expect("an object of constants")
        .iter()
        .map(|(k, v)| (k.as_str(), v.clone()))
        .collect();
    assert_eq!(py, rust, "the constants Python mirrors");
}

#[test]
fn console_script_exchanges_poses_for_the_spring_wall_force() {
    let script = venv_of(&CLIENT).join("bin/sphaptic-client");
    let _turn = turn();
    within(Duration::from_secs(60), move || {
        let server = spring_wall(
            &["--wall-z", "0.05", "--stiffness", "500", "--damping", "0"],
            "py",
        );
        let out = Command::new(&script)
            .args([
                "--instance",
                &server.instance,
                "--count",
                "400",
                "--z",
                "0.045",
                // Every pose answered, not each within the 5 ms default: on
                // this shared VM 5 of 400 missed it at a 211 µs median.
                "--deadline",
                "0.05",
            ])
            .args(["--iox2-prefix", server.prefix.as_deref().unwrap()])
            .output()
            .expect("sphaptic-client runs");
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "{}", text(&out));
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
    let python = python();
    let _turn = turn();
    within(Duration::from_secs(60), move || {
        let server = spring_wall(&[], "pyv");
        // The installed client, claiming the next protocol version.
        let script = format!(
            "import sys; import sphaptic_client.wire as w; w.PROTOCOL_VERSION += 1; \
             from sphaptic_client import cli; \
             sys.exit(cli.main(['--instance', '{}', '--iox2-prefix', '{}']))",
            server.instance,
            server.prefix.as_deref().unwrap(),
        );
        let out = Command::new(&python)
            .args(["-c", &script])
            .output()
            .expect("python runs");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{}", text(&out));
        assert!(
            stderr.contains(&format!(
                "server speaks protocol v{}, this client v{}",
                sphaptic_proto::PROTOCOL_VERSION,
                sphaptic_proto::PROTOCOL_VERSION + 1
            )),
            "{stderr}"
        );
    });
}

#[test]
fn python_client_waits_for_a_server_still_starting() {
    let python = python();
    let _turn = turn();
    within(Duration::from_secs(60), move || {
        let (instance, prefix) = (unique_name("pyw"), prefix("pyw"));
        // The client first: the hello service does not exist yet.
        let mut client = Command::new(&python)
            .arg(checks_script())
            .arg("connect")
            .args(["--instance", &instance, "--iox2-prefix", &prefix])
            .args(["--connect-timeout", "20"])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("python runs");
        let mut stdout = BufReader::new(client.stdout.take().unwrap());
        let mut first = String::new();
        stdout.read_line(&mut first).unwrap();
        let connecting: Value = match serde_json::from_str(&first) {
            Ok(v) => v,
            Err(e) => panic!("{e}: {first:?}; {:?}", client.wait_with_output()),
        };
        let spawned_ns = monotonic_ns();
        let _server = ServerProcess::spawn(
            FIXTURE,
            &[],
            &instance,
            Some(&prefix),
            Duration::from_secs(10),
        );
        let mut rest = String::new();
        stdout.read_to_string(&mut rest).unwrap();
        let out = client.wait_with_output().expect("the client ends");
        assert!(out.status.success(), "{rest}{}", text(&out));
        let result: Value = serde_json::from_str(rest.trim()).expect("connect JSON");
        assert_eq!(result["answered"], true, "{result}");
        // It was trying before the server existed and connected after.
        let connecting_ns = connecting["connecting_ns"].as_u64().unwrap();
        let connected_ns = result["connected_ns"].as_u64().unwrap();
        assert!(
            connecting_ns < spawned_ns && spawned_ns < connected_ns,
            "{connecting} {spawned_ns} {result}"
        );
    });
}

/// The server estimates the velocity of a pose that carries none, so a
/// client that gives none must not claim a measured one: moving at constant
/// speed in free space, the proxy tracks the device when the server knows
/// its velocity (estimated or declared) and lags by `b_c v / k_c` behind it
/// when told the device is at rest.
#[test]
fn velocity_flag_is_set_only_with_a_velocity() {
    let python = python();
    let _turn = turn();
    within(Duration::from_secs(60), move || {
        let server = spring_wall(&["--wall-z", "-0.05"], "pyvel");
        let r = live_check(&python, "velocity", &server);
        let gains = CouplingGains::for_device(&DeviceProfile::phantom_omni());
        let speed = r["speed"].as_f64().unwrap();
        let at_rest_lag = gains.damping * speed / gains.stiffness;
        let lag = |key: &str| r[key].as_f64().unwrap_or_else(|| panic!("{key}: {r}"));
        // Told it is at rest while moving at -speed, the proxy trails by +b v / k.
        assert!(
            (lag("lag_declared_zero") - at_rest_lag).abs() < 0.2 * at_rest_lag,
            "declared zero velocity: lag {} m vs {at_rest_lag} m; {r}",
            lag("lag_declared_zero")
        );
        for key in ["lag_estimated", "lag_declared_true"] {
            assert!(
                lag(key).abs() < 0.1 * at_rest_lag,
                "{key}: lag {} m, at-rest lag {at_rest_lag} m; {r}",
                lag(key)
            );
        }
        let (answered, ticks) = (
            r["answered"].as_u64().unwrap(),
            r["ticks"].as_u64().unwrap(),
        );
        assert!(answered > 0 && answered + ticks / 100 >= ticks, "{r}");
    });
}

#[test]
fn python_client_stating_device_limits_is_rendered_within_them() {
    let python = python();
    let _turn = turn();
    within(Duration::from_secs(60), move || {
        let server = spring_wall(
            &["--wall-z", "0.05", "--stiffness", "500", "--damping", "0"],
            "pylim",
        );
        let r = live_check(&python, "limits", &server);
        let get = |a: &str, b: &str| r[a][b].as_f64().unwrap_or_else(|| panic!("{a}.{b}: {r}"));
        let omni = DeviceProfile::phantom_omni().max_force;
        // Without limits the press reaches the scene's 3.3 N; stating 1 N
        // holds every answer to it, and the answers say which limit held.
        assert!((get("unlimited", "largest") - omni).abs() < 1e-9, "{r}");
        assert_eq!(get("unlimited", "max_force"), omni, "{r}");
        assert!(get("limited", "largest") <= 1.0 * (1.0 + 1e-12), "{r}");
        assert!(
            get("limited", "largest") > 0.99,
            "the press reaches the limit: {r}"
        );
        assert_eq!(get("limited", "max_force"), 1.0, "{r}");
        assert_eq!(r["zero_refused"], Value::Bool(true), "{r}");
    });
}

/// `Client.render` against the fixture wall (500 N/m at z < 0): with a 5 ms
/// deadline every tick is answered; with the server stopped (SIGSTOP) the
/// ticks are rendered from the newest answer's model, the first exactly
/// the kept model's linearisation at the new pose (`F = force − K_d Δx`,
/// one millimetre deeper: a larger push), until the model is older than
/// the client's `model_max_age` (40 ms here; each tick's age is checked,
/// not a count of ticks, which a loaded machine's late wake-ups change),
/// then stale (zero force); with the server continued the ticks are
/// answered again, 100 of them within 3 s (the server's haptic thread took
/// the continued process's interrupted event wait for a failure and
/// stopped answering for good before: found by this test). All within the
/// stated 3.3 N; a wall
/// answered at the pose it was asked for is passive at the device's port,
/// so the device-side controller damps no tick.
#[test]
fn python_client_renders_late_ticks_from_the_answer_model() {
    let python = python();
    let _turn = turn();
    within(Duration::from_secs(60), move || {
        let server = spring_wall(
            &["--wall-z", "0", "--stiffness", "500", "--damping", "0"],
            "pyrender",
        );
        let r = live_check(&python, "render", &server);
        let sources = |phase: &str, source: &str| {
            r[phase]
                .as_array()
                .unwrap_or_else(|| panic!("{phase}: {r}"))
                .iter()
                .filter(|s| s.as_str() == Some(source))
                .count()
        };
        assert!(sources("held", "answered") >= 290, "{r}");
        assert_eq!(sources("held", "stale"), 0, "{r}");
        // Once stopped (the check waits for that), ticks from the model
        // while it is younger than the client's model_max_age, then stale
        // (the check goes on 30 ms past the first), in that order.
        let max_age = r["max_age_s"].as_f64().unwrap();
        let stopped: Vec<&str> = r["stopped"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s.as_str().unwrap())
            .collect();
        let ages: Vec<f64> = r["stopped_ages_s"]
            .as_array()
            .unwrap()
            .iter()
            .map(|a| a.as_f64().unwrap())
            .collect();
        let model = stopped.iter().take_while(|s| **s == "model").count();
        assert!(model >= 1, "{r}");
        assert!(stopped[model..].iter().all(|s| *s == "stale"), "{r}");
        assert!(stopped.len() - model >= 5, "{r}");
        // A model tick's age is the rendered model's; a stale tick's, taken
        // just after it, is at least the age the client refused.
        assert!(ages[..model].iter().all(|a| *a <= max_age), "{r}");
        assert!(ages[model..].iter().all(|a| *a > max_age), "{r}");
        let resumed = r["resumed"].as_array().unwrap().len();
        assert_eq!(sources("resumed", "answered"), 100, "{r}");
        let counts = &r["counts"];
        let count = |key: &str| counts[key].as_u64().unwrap_or_else(|| panic!("{key}: {r}"));
        assert_eq!(
            count("answered") + count("model_rendered") + count("stale"),
            (300 + stopped.len() + resumed) as u64,
            "{r}"
        );
        assert_eq!(
            count("model_rendered") as usize,
            sources("held", "model") + model + sources("resumed", "model"),
            "{r}"
        );
        assert_eq!(count("damped"), 0, "{r}");
        let first = &r["first_model_tick"];
        let v = |key: &str| -> Vec<f64> {
            first[key]
                .as_array()
                .unwrap_or_else(|| panic!("{key}: {r}"))
                .iter()
                .map(|c| c.as_f64().unwrap())
                .collect()
        };
        let (force, expected, held) = (v("force"), v("expected"), v("model_force"));
        for k in 0..3 {
            assert!((force[k] - expected[k]).abs() < 1e-9, "{r}");
        }
        let k_zz = first["k_zz"].as_f64().unwrap();
        assert!(k_zz > 0.0, "the wall's answers carry its stiffness: {r}");
        assert!(
            force[2] > held[2] + 0.5 * k_zz * 0.001,
            "deeper pushes harder: {r}"
        );
        assert!(first["age_s"].as_f64().unwrap() <= max_age, "{r}");
        assert!(r["largest"].as_f64().unwrap() <= 3.3 + 1e-9, "{r}");
    });
}

#[test]
fn python_client_reads_status_and_controls_the_server() {
    let python = python();
    let _turn = turn();
    within(Duration::from_secs(60), move || {
        let server = spring_wall(
            &["--wall-z", "0.0", "--stiffness", "500", "--damping", "0"],
            "pyctl",
        );
        let r = live_check(&python, "status-control", &server);
        let s = &r["status"];
        assert_eq!(
            s["protocol_version"],
            sphaptic_proto::PROTOCOL_VERSION,
            "{r}"
        );
        assert_eq!(s["max_probes"], 1, "{r}");
        assert_eq!(s["connected_probes"], 1, "{r}");
        assert_eq!(s["effects"], serde_json::json!(["spring_wall"]), "{r}");
        assert_eq!(s["stages"], serde_json::json!(["contact"]), "{r}");
        assert!(s["poses_answered"].as_u64().unwrap() >= 200, "{r}");
        assert!(s["solver_steps"].as_u64().unwrap() > 0, "{r}");
        assert_eq!(s["paused"], false, "{r}");
        assert_eq!(r["paused_status"], true, "{r}");
        assert_eq!(r["paused_force_flag"], true, "{r}");
        assert_eq!(r["paused_sim_time_advance"], 0.0, "{r}");
        assert_eq!(r["resumed_force_flag"], false, "{r}");
        let before = r["force_before_set"].as_f64().unwrap();
        let after = r["force_after_set"].as_f64().unwrap();
        assert!(before.abs() < 1e-6, "above the wall: {r}");
        // The raised wall 1 cm into the probe: springs in series, 1 cm.
        let k_c = CouplingGains::for_device(&DeviceProfile::phantom_omni()).stiffness;
        let expected = k_c * 500.0 / (k_c + 500.0) * 0.01;
        assert!(
            (after - expected).abs() < 0.05 * expected,
            "{after} vs {expected}: {r}"
        );
        assert_eq!(r["refused"]["status"], "REJECTED", "{r}");
        assert!(
            r["refused"]["message"]
                .as_str()
                .unwrap()
                .contains("wall.colour"),
            "{r}"
        );
        // Sim time restarts at the reset.
        let (before, after) = (
            r["sim_time_before_reset"].as_f64().unwrap(),
            r["sim_time_after_reset"].as_f64().unwrap(),
        );
        // Without a reset it only grows.
        assert!(after < before, "{r}");
    });
}

#[test]
fn python_clients_see_only_the_servers_of_their_iceoryx2_prefix() {
    let python = python();
    let _turn = turn();
    within(Duration::from_secs(60), move || {
        let server = spring_wall(&[], "pypre");
        let r = live_check(&python, "prefix", &server);
        assert_eq!(r["same_prefix_answered"], true, "{r}");
        for label in ["default_prefix", "other_prefix"] {
            assert!(
                r[label].as_str().unwrap().starts_with("ServerNotFound"),
                "{label}: {r}"
            );
        }
    });
}
