//! The view and the recordings between real processes, read back by
//! independent readers: `sphaptic-server serve --record` with a scripted
//! probe held in the water and `sphaptic-view live --save` watching; the
//! saved view file read by Rerun's own SDK reader (entities, particle
//! counts, time series), the recorded series by VTK's own XML readers
//! (walls present and closed where they should be, probe at the pose sent);
//! a `simulate` run with a body converted to a view file; and the viewer's
//! own tests against its fake publisher. Runs Python from the environment
//! `sphaptic_tests::python` provisions under `target/`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::Duration;

use sphaptic_tests::python::{python, repo, venv};
use sphaptic_tests::{ServerProcess, leftover_files, unique_name, within, workspace_bin};

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(unique_name(tag));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn check(out: Output, what: &str) -> String {
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        out.status.success(),
        "{what} failed ({}):\n{text}",
        out.status
    );
    text
}

fn viewer_script(name: &str) -> PathBuf {
    repo().join("viewer/tests").join(name)
}

fn sphaptic_view() -> PathBuf {
    venv().join("bin/sphaptic-view")
}

/// The probe moves into the water of `haptic_wcsph` and holds still there.
const HOLD_SCRIPT: &str = r#"
start = [0.01, 0.0, 0.09]
[[segment]]
kind = "move"
to = [0.01, 0.0, 0.03]
duration = 1.0
[[segment]]
kind = "hold"
duration = 6.0
"#;

#[test]
fn served_scene_is_viewed_live_and_recorded_whole() {
    let python = python();
    within(Duration::from_secs(240), move || {
        let dir = temp_dir("view");
        let prefix = format!("{}_", unique_name("sphv").replace('-', "_"));
        let script = dir.join("hold.toml");
        std::fs::write(&script, HOLD_SCRIPT).unwrap();
        let record = dir.join("record");
        let server_bin = workspace_bin("sphaptic-server");
        let server = ServerProcess::spawn(
            server_bin.to_str().unwrap(),
            &[
                "serve",
                "haptic_wcsph",
                "--record",
                record.to_str().unwrap(),
            ],
            &unique_name("view"),
            Some(&prefix),
            Duration::from_secs(20),
        );
        let viewer = Command::new(sphaptic_view())
            .args([
                "live",
                "--instance",
                &server.instance,
                "--iox2-prefix",
                &prefix,
            ])
            .arg("--save")
            .arg(dir.join("live.rrd"))
            .args(["--duration", "6"])
            .spawn()
            .expect("sphaptic-view runs");
        let probe = Command::new(workspace_bin("sphaptic-probe"))
            .arg(&script)
            .args(["--instance", &server.instance, "--iox2-prefix", &prefix])
            .output()
            .expect("sphaptic-probe runs");
        check(probe, "sphaptic-probe");
        let viewed = viewer.wait_with_output().expect("viewer ends");
        assert!(
            viewed.status.success(),
            "sphaptic-view live: {}",
            viewed.status
        );
        let mut server = server;
        server.signal(libc::SIGINT);
        let status = server
            .wait_exit(Duration::from_secs(20))
            .expect("server exits on SIGINT");
        assert!(status.success(), "server: {status}");

        // The view file, read with Rerun's reader: the tank, 384 particles
        // per frame, the probe with proxy, device and force, the series.
        check(
            Command::new(&python)
                .arg(viewer_script("check_rrd.py"))
                .arg(dir.join("live.rrd"))
                .args([
                    "--blueprint",
                    "--fluid",
                    "384",
                    "--min-frames",
                    "60",
                    "--probes",
                    "1",
                ])
                .args([
                    "--entities",
                    "fluid",
                    "walls/tank",
                    "--cells",
                    "walls/tank=10",
                ])
                .output()
                .unwrap(),
            "check_rrd on the live view",
        );
        // The recording, read with VTK's readers: the open-topped tank (4
        // rim edges once its faces' corners are merged), every frame's 384
        // particles, the device at the pose sent in the hold's frames and
        // the probe body on it once settled.
        check(
            Command::new(&python)
                .arg(viewer_script("check_series.py"))
                .arg(record.join("haptic_wcsph.pvd"))
                .args([
                    "--fluid",
                    "384",
                    "--wall",
                    "tank=4",
                    "--min-frames",
                    "60",
                    "--csv",
                ])
                .args(["--probe-hold", "0.01,0,0.03", "--hold-frames", "60"])
                .output()
                .unwrap(),
            "check_series on the recording",
        );
        assert_eq!(leftover_files(&prefix), Vec::<String>::new());
        std::fs::remove_dir_all(&dir).unwrap();
    });
}

#[test]
fn a_simulated_run_with_a_body_converts_to_a_view_file() {
    let python = python();
    within(Duration::from_secs(240), move || {
        let dir = temp_dir("convert");
        let out = dir.join("run");
        check(
            Command::new(workspace_bin("sphaptic-server"))
                .args([
                    "simulate",
                    "tube_sphere",
                    "--end",
                    "0.03",
                    "--frame-rate",
                    "100",
                ])
                .arg("--out")
                .arg(&out)
                .output()
                .unwrap(),
            "simulate tube_sphere",
        );
        // The tube is open at both ends: two rims of its 32 sides.
        check(
            Command::new(&python)
                .arg(viewer_script("check_series.py"))
                .arg(out.join("tube_sphere.pvd"))
                .args(["--fluid", "6052", "--wall", "tube=64", "--body", "sphere"])
                .args(["--min-frames", "3", "--csv"])
                .output()
                .unwrap(),
            "check_series on the simulate run",
        );
        let rrd = dir.join("run.rrd");
        check(
            Command::new(sphaptic_view())
                .arg("convert")
                .arg(&out)
                .arg("--out")
                .arg(&rrd)
                .output()
                .unwrap(),
            "sphaptic-view convert",
        );
        check(
            Command::new(&python)
                .arg(viewer_script("check_rrd.py"))
                .arg(&rrd)
                .args(["--blueprint", "--fluid", "6052", "--min-frames", "3"])
                .args(["--entities", "fluid", "walls/tube", "bodies/sphere"])
                .args(["--cells", "walls/tube=64", "bodies/sphere=636"])
                .args(["--series", "plots/solver_rate_hz", "plots/real_time_factor"])
                .output()
                .unwrap(),
            "check_rrd on the converted run",
        );
        std::fs::remove_dir_all(&dir).unwrap();
    });
}

#[test]
fn viewer_reads_its_fake_publisher_and_converts_vtk_series() {
    let python = python();
    within(Duration::from_secs(300), move || {
        let text = check(
            Command::new(&python)
                .arg(viewer_script("run_tests.py"))
                .arg("--installed")
                .args(["--only", "live3d", "live2d", "convert3d", "convert2d"])
                .current_dir(Path::new(&repo()))
                .output()
                .unwrap(),
            "viewer/tests/run_tests.py",
        );
        assert!(text.contains("all passed"), "{text}");
    });
}
