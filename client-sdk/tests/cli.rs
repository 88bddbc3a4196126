//! The command-line tools start, refuse bad input with a clear message, and
//! report an absent server as such. (Also makes `cargo test` build them for
//! the process-level tests in `tests/`.)

use std::process::Command;

fn run(exe: &str, args: &[&str]) -> (bool, String) {
    let out = Command::new(exe).args(args).output().expect("binary runs");
    let text =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    (out.status.success(), text)
}

#[test]
fn probe_refuses_unknown_preset_and_reports_absent_server() {
    let probe = env!("CARGO_BIN_EXE_sphaptic-probe");
    let (ok, text) = run(probe, &["--preset", "swim"]);
    assert!(!ok && text.contains("unknown preset 'swim'"), "{text}");
    let instance = format!("absent-cli-{}", std::process::id());
    let (ok, text) = run(probe, &["--preset", "dip", "--instance", &instance]);
    assert!(
        !ok && text.contains(&format!(
            "no sphaptic server answers on instance '{instance}'"
        )),
        "{text}"
    );
    let (ok, text) = run(probe, &["--preset", "dip", "--origin", "1,2"]);
    assert!(!ok && text.contains("--origin takes three"), "{text}");
}

#[test]
fn bench_documents_its_command_line() {
    let (ok, text) = run(env!("CARGO_BIN_EXE_sphaptic-bench"), &["--help"]);
    assert!(ok, "{text}");
    for flag in [
        "--instance",
        "--spawn-server",
        "--rate",
        "--duration",
        "--json",
        "--hgrm",
    ] {
        assert!(text.contains(flag), "{flag} missing from\n{text}");
    }
    assert!(
        !text.contains("--echo-peer"),
        "the echo peer mode is internal"
    );
}
