//! A Python environment for the tests that run Python code (the viewer,
//! its checks with Rerun's and VTK's own readers): a virtual environment
//! under the build's target directory holding the viewer package and its
//! pinned dependencies, made once and reused while the pins are unchanged.
//! A test that needs it fails, naming what is missing, when it cannot be
//! made: it never passes without having run.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The repository root.
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ lies in the repository")
        .to_path_buf()
}

/// What the environment holds; changing it rebuilds the environment.
fn requirements() -> String {
    let pyproject = std::fs::read_to_string(repo().join("viewer/pyproject.toml"))
        .expect("viewer/pyproject.toml is readable");
    format!("viewer[convert]\n{pyproject}")
}

/// Runs `command`, panicking with its output if it fails.
fn run(command: &mut Command, what: &str) {
    let out = command
        .output()
        .unwrap_or_else(|e| panic!("{what}: cannot run {command:?}: {e}"));
    assert!(
        out.status.success(),
        "{what} failed ({}):\n{}{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The environment's directory, `target/py-venv`, made (`python3 -m venv`,
/// `pip install ./viewer[convert]`) if it is missing or its requirements
/// changed. Several test processes may ask at once: an exclusive lock on
/// `target/py-venv.lock` lets one make it while the others wait.
pub fn venv() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let target = exe
        .ancestors()
        .nth(3)
        .expect("target/<profile>/deps/<test>")
        .to_path_buf();
    let dir = target.join("py-venv");
    let lock = File::create(target.join("py-venv.lock")).expect("lock file in target/");
    // SAFETY: flock on a file descriptor we own; released when `lock` closes.
    let locked = unsafe { libc::flock(std::os::fd::AsRawFd::as_raw_fd(&lock), libc::LOCK_EX) };
    assert_eq!(
        locked,
        0,
        "cannot lock {}",
        target.join("py-venv.lock").display()
    );
    let marker = dir.join("sphaptic-requirements");
    let wanted = requirements();
    if std::fs::read_to_string(&marker).ok().as_deref() == Some(wanted.as_str()) {
        return dir;
    }
    let _ = std::fs::remove_dir_all(&dir);
    run(
        Command::new("python3").args(["-m", "venv"]).arg(&dir),
        "making the tests' Python environment (needs python3 with its venv module)",
    );
    run(
        Command::new(dir.join("bin/pip"))
            .args(["install", "--quiet", "--disable-pip-version-check"])
            .arg(format!("{}[convert]", repo().join("viewer").display())),
        "installing the viewer and its pinned packages from PyPI (needs network access to PyPI)",
    );
    std::fs::write(&marker, wanted).expect("marker written");
    dir
}

/// The environment's `python`.
pub fn python() -> PathBuf {
    venv().join("bin/python")
}
