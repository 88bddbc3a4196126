//! Python environments for the tests that run Python code (the viewer, its
//! checks with Rerun's and VTK's own readers; the Python client package):
//! one virtual environment per package under the build's target directory,
//! holding the package installed with pip as a user installs it and its
//! pinned dependencies, made once and reused while they are unchanged. A
//! test that needs one fails, naming what is missing, when it cannot be
//! made: it never passes without having run.

use std::fs::File;
use std::hash::{Hash, Hasher};
use std::path::{Path, PathBuf};
use std::process::Command;

/// A pip-installable package of the repository and the environment it is
/// tested in.
#[derive(Debug, Clone, Copy)]
pub struct Package {
    /// Its directory (holding `pyproject.toml`), relative to the repository.
    pub dir: &'static str,
    /// The import package inside `dir` whose files pip installs.
    pub module: &'static str,
    /// Extras to install (`"[convert]"`, or `""`).
    pub extras: &'static str,
    /// The environment's directory name under `target/`.
    pub venv: &'static str,
}

/// The viewer (`viewer/`, with the converter's `vtk`), in `target/py-venv`.
pub const VIEWER: Package = Package {
    dir: "viewer",
    module: "sphaptic_view",
    extras: "[convert]",
    venv: "py-venv",
};

/// The Python client (`client-sdk/python/`), in `target/py-client-venv`.
pub const CLIENT: Package = Package {
    dir: "client-sdk/python",
    module: "sphaptic_client",
    extras: "",
    venv: "py-client-venv",
};

/// The repository root.
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ lies in the repository")
        .to_path_buf()
}

/// What the environment's dependencies are; changing it rebuilds the
/// environment.
fn requirements(package: &Package) -> String {
    let path = repo().join(package.dir).join("pyproject.toml");
    let pyproject = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{} is not readable: {e}", path.display()));
    format!("{}{}\n{pyproject}", package.dir, package.extras)
}

/// A digest of what pip installs of the package itself (its pyproject,
/// README and the import package's Python files); changing it reinstalls
/// the package into the environment, so a test never runs stale code.
fn sources(package: &Package) -> String {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            if path.is_dir() {
                if path.file_name().is_some_and(|n| n != "__pycache__") {
                    walk(&path, out);
                }
            } else if path.extension().is_some_and(|e| e == "py") {
                out.push(path);
            }
        }
    }
    let root = repo().join(package.dir);
    let mut files = vec![root.join("pyproject.toml"), root.join("README.md")];
    walk(&root.join(package.module), &mut files);
    files.sort();
    let mut hasher = std::collections::hash_map::DefaultHasher::new();
    for file in &files {
        file.hash(&mut hasher);
        std::fs::read(file).unwrap_or_default().hash(&mut hasher);
    }
    format!("{} files, {:016x}", files.len(), hasher.finish())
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

/// `pip install` of the package (with its extras) into `dir`.
fn pip_install(dir: &Path, package: &Package, extra_args: &[&str]) {
    run(
        Command::new(dir.join("bin/pip"))
            .args(["install", "--quiet", "--disable-pip-version-check"])
            .args(extra_args)
            .arg(format!(
                "{}{}",
                repo().join(package.dir).display(),
                package.extras
            )),
        &format!(
            "installing {} and its pinned packages from PyPI (needs network access to PyPI)",
            package.dir
        ),
    );
}

/// The environment of `package`, `target/<venv>`: made (`python3 -m venv`,
/// `pip install ./<dir><extras>`) if it is missing or the package's
/// dependencies changed; the package alone reinstalled if only its files
/// changed. Several test processes may ask at once: an exclusive lock on
/// `target/<venv>.lock` lets one make it while the others wait.
pub fn venv_of(package: &Package) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let target = exe
        .ancestors()
        .nth(3)
        .expect("target/<profile>/deps/<test>")
        .to_path_buf();
    let dir = target.join(package.venv);
    let lock_path = target.join(format!("{}.lock", package.venv));
    let lock = File::create(&lock_path).expect("lock file in target/");
    // SAFETY: flock on a file descriptor we own; released when `lock` closes.
    let locked = unsafe { libc::flock(std::os::fd::AsRawFd::as_raw_fd(&lock), libc::LOCK_EX) };
    assert_eq!(locked, 0, "cannot lock {}", lock_path.display());
    let deps_marker = dir.join("sphaptic-requirements");
    let sources_marker = dir.join("sphaptic-sources");
    let (wanted_deps, wanted_sources) = (requirements(package), sources(package));
    let read = |path: &Path| std::fs::read_to_string(path).ok();
    if read(&deps_marker).as_deref() != Some(wanted_deps.as_str()) {
        let _ = std::fs::remove_dir_all(&dir);
        run(
            Command::new("python3").args(["-m", "venv"]).arg(&dir),
            "making the tests' Python environment (needs python3 >= 3.10 with its venv module)",
        );
        pip_install(&dir, package, &[]);
        std::fs::write(&deps_marker, wanted_deps).expect("marker written");
        std::fs::write(&sources_marker, &wanted_sources).expect("marker written");
    } else if read(&sources_marker).as_deref() != Some(wanted_sources.as_str()) {
        pip_install(&dir, package, &["--no-deps", "--force-reinstall"]);
        std::fs::write(&sources_marker, &wanted_sources).expect("marker written");
    }
    dir
}

/// The viewer's environment, `target/py-venv`.
pub fn venv() -> PathBuf {
    venv_of(&VIEWER)
}

/// The viewer environment's `python`.
pub fn python() -> PathBuf {
    venv().join("bin/python")
}

/// The `python` of `package`'s environment.
pub fn python_of(package: &Package) -> PathBuf {
    venv_of(package).join("bin/python")
}
