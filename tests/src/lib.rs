//! Helpers for the cross-crate and cross-process tests: a spring-wall
//! fixture [`Simulation`], a server process guard, unique names, and a
//! watchdog so a hung test fails instead of hanging CI.

pub mod dam_break;
pub mod fuzz_paths;
pub mod python;
pub mod stability;

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::Duration;

use nalgebra::{Matrix3, Vector3};
use sphaptic_server::haptics::contact::ContactModel;
use sphaptic_server::runtime::Simulation;

/// An analytic environment: a plane `z = wall_z` (normal +z) with a linear
/// spring-damper contact law `F = k d ẑ − b v_z ẑ` at penetration
/// `d = wall_z − z > 0`, probes kinematic at their targets. The contact
/// model is exact: `K = k ẑẑᵀ`, `B = b ẑẑᵀ` in contact, zero outside.
#[derive(Debug, Clone)]
pub struct SpringWall {
    /// Wall height (m).
    pub wall_z: f64,
    /// Contact stiffness (N/m).
    pub stiffness: f64,
    /// Contact damping (N·s/m).
    pub damping: f64,
    /// Solver step (s).
    pub dt: f64,
    /// Wall time each step burns, to emulate a heavy scene (s).
    pub step_cost: f64,
    /// Sim time from which the fixture reports itself diverged (until a
    /// reset), to exercise the daemon's divergence handling (s).
    pub diverge_at: Option<f64>,
    t: f64,
    steps: u64,
    probes: Vec<Option<(Vector3<f64>, Vector3<f64>)>>,
    contact_seconds: f64,
}

impl SpringWall {
    /// A wall at `wall_z` with `probes` probes, 1 ms steps.
    pub fn new(wall_z: f64, stiffness: f64, damping: f64, probes: usize) -> Self {
        Self {
            wall_z,
            stiffness,
            damping,
            dt: 1e-3,
            step_cost: 0.0,
            diverge_at: None,
            t: 0.0,
            steps: 0,
            probes: vec![None; probes],
            contact_seconds: 0.0,
        }
    }
}

impl Simulation for SpringWall {
    fn step(&mut self) -> f64 {
        if self.step_cost > 0.0 {
            std::thread::sleep(Duration::from_secs_f64(self.step_cost));
        }
        self.t += self.dt;
        self.steps += 1;
        self.dt
    }

    fn sim_time(&self) -> f64 {
        self.t
    }

    fn set_probe_target(&mut self, probe: usize, position: Vector3<f64>, velocity: Vector3<f64>) {
        self.probes[probe] = Some((position, velocity));
    }

    fn release_probe(&mut self, probe: usize) {
        self.probes[probe] = None;
    }

    fn contact_model(&self, probe: usize) -> ContactModel {
        let Some((x0, v0)) = self.probes[probe] else {
            return ContactModel {
                sim_time: self.t,
                step: self.steps,
                ..ContactModel::default()
            };
        };
        let depth = self.wall_z - x0.z;
        let in_contact = depth > 0.0;
        let zz = Matrix3::from_diagonal(&Vector3::z());
        let (k, b) = if in_contact {
            (self.stiffness * zz, self.damping * zz)
        } else {
            (Matrix3::zeros(), Matrix3::zeros())
        };
        let f0 = if in_contact {
            Vector3::z() * (self.stiffness * depth - self.damping * v0.z)
        } else {
            Vector3::zeros()
        };
        ContactModel {
            x0,
            v0,
            f0,
            k,
            b,
            sim_time: self.t,
            step: self.steps,
            in_contact,
            ..ContactModel::default()
        }
    }

    fn max_probes(&self) -> usize {
        self.probes.len()
    }

    fn diverged(&self) -> Option<String> {
        self.diverge_at
            .filter(|&at| self.t >= at)
            .map(|at| format!("fixture diverged on purpose at t = {at} s"))
    }

    fn reset(&mut self) {
        self.t = 0.0;
        self.steps = 0;
        self.probes.iter_mut().for_each(|p| *p = None);
    }

    fn set_parameter(&mut self, key: &str, value: &str) -> Result<(), String> {
        let v: f64 = value
            .parse()
            .map_err(|_| format!("{key}: {value:?} is not a number"))?;
        match key {
            "wall.z" => self.wall_z = v,
            "wall.stiffness" if v >= 0.0 => self.stiffness = v,
            "wall.damping" if v >= 0.0 => self.damping = v,
            _ => return Err(format!("unknown or invalid parameter {key}={value}")),
        }
        Ok(())
    }

    fn particle_count(&self) -> usize {
        0
    }

    fn active_effects(&self) -> Vec<String> {
        vec!["spring_wall".into()]
    }

    fn stage_seconds(&self) -> Vec<(String, f64)> {
        vec![("contact".into(), self.contact_seconds)]
    }
}

/// A name unique to this process and call: `<tag>-<pid>-<n>`.
pub fn unique_name(tag: &str) -> String {
    static N: AtomicU32 = AtomicU32::new(0);
    format!(
        "{tag}-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    )
}

/// A server child process, shut down when dropped.
pub struct ServerProcess {
    /// The child.
    pub child: Child,
    /// Its instance name.
    pub instance: String,
    /// Its iceoryx2 prefix (`None`: iceoryx2's default).
    pub prefix: Option<String>,
}

impl ServerProcess {
    /// Spawns `exe` with `args` plus `--instance` (and `--iox2-prefix` if
    /// given), then waits until a client can connect (up to `ready_within`).
    /// The child's stdout (its shutdown summary) is discarded, stderr (its
    /// log) inherited at `RUST_LOG=warn` (its status lines are at info)
    /// unless the test's own `RUST_LOG` says otherwise.
    pub fn spawn(
        exe: &str,
        args: &[&str],
        instance: &str,
        prefix: Option<&str>,
        ready_within: Duration,
    ) -> Self {
        let mut command = Command::new(exe);
        command.args(args);
        if std::env::var_os("RUST_LOG").is_none() {
            command.env("RUST_LOG", "warn");
        }
        command.stdout(Stdio::null()).stderr(Stdio::inherit());
        Self::spawn_command(command, instance, prefix, ready_within)
    }

    /// Spawns `command` (its arguments, environment and standard streams
    /// as the caller set them) plus `--instance` (and `--iox2-prefix` if
    /// given), then waits until a client can connect (up to `ready_within`).
    pub fn spawn_command(
        mut command: Command,
        instance: &str,
        prefix: Option<&str>,
        ready_within: Duration,
    ) -> Self {
        command.args(["--instance", instance]);
        if let Some(prefix) = prefix {
            command.args(["--iox2-prefix", prefix]);
        }
        let child = command
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {:?}: {e}", command.get_program()));
        let mut server = Self {
            child,
            instance: instance.to_owned(),
            prefix: prefix.map(str::to_owned),
        };
        server.wait_ready(ready_within);
        server
    }

    /// Waits until a client connects.
    pub fn wait_ready(&mut self, within: Duration) {
        let until = std::time::Instant::now() + within;
        loop {
            match self
                .client_builder(0)
                .connect_timeout(Duration::from_millis(200))
                .connect()
            {
                Ok(_) => return,
                Err(e) if std::time::Instant::now() > until => {
                    panic!("server never became ready: {e}")
                }
                Err(_) => {
                    if let Ok(Some(status)) = self.child.try_wait() {
                        panic!("server exited at start: {status}");
                    }
                    std::thread::sleep(Duration::from_millis(50));
                }
            }
        }
    }

    /// A client builder for this server's instance and prefix.
    pub fn client_builder(&self, probe_id: u32) -> sphaptic_client::ClientBuilder {
        sphaptic_client::Client::builder()
            .instance(&self.instance)
            .iceoryx2_prefix(self.prefix.as_deref())
            .probe_id(probe_id)
    }

    /// Sends `signal` (e.g. `libc::SIGTERM`) to the child.
    pub fn signal(&self, signal: i32) {
        // SAFETY: kill(2) on our own child's pid.
        unsafe { libc::kill(self.child.id() as i32, signal) };
    }

    /// Waits up to `within` for the child to exit; its exit status.
    pub fn wait_exit(&mut self, within: Duration) -> Option<std::process::ExitStatus> {
        let until = std::time::Instant::now() + within;
        while std::time::Instant::now() < until {
            if let Ok(Some(status)) = self.child.try_wait() {
                return Some(status);
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        None
    }
}

impl Drop for ServerProcess {
    /// SIGTERM and a short wait for a clean exit, SIGKILL if it hangs.
    fn drop(&mut self) {
        self.signal(libc::SIGTERM);
        if self.wait_exit(Duration::from_secs(3)).is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// Runs `body` on a thread and panics if it does not finish within
/// `limit`, so a hung test fails instead of hanging CI.
pub fn within<T: Send + 'static>(limit: Duration, body: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = std::sync::mpsc::channel();
    let handle = std::thread::spawn(move || {
        let _ = tx.send(body());
    });
    match rx.recv_timeout(limit) {
        Ok(v) => {
            let _ = handle.join();
            v
        }
        Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => match handle.join() {
            Err(panic) => std::panic::resume_unwind(panic),
            Ok(()) => unreachable!("the body sent no result"),
        },
        Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
            panic!("test watchdog: not done within {limit:?}")
        }
    }
}

/// Path of a binary built next to the test executable (`target/<profile>/<name>`).
pub fn workspace_bin(name: &str) -> PathBuf {
    workspace_artifact(name)
}

/// Path of a file cargo built next to the test executable
/// (`target/<profile>/<file_name>`: a binary, or a library such as
/// `libsphaptic_client_c.so`).
pub fn workspace_artifact(file_name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let dir = exe
        .parent()
        .and_then(|d| d.parent())
        .expect("target/<profile>");
    let path = dir.join(file_name);
    assert!(
        path.exists(),
        "{} is not built; run `cargo build --workspace` (or `cargo test --workspace`) first",
        path.display()
    );
    path
}

/// Files left in /dev/shm and under /tmp/iceoryx2 whose name starts with
/// `prefix`, except the domain's `.global_mgmt` segment: iceoryx2 keeps that
/// one (a node counter shared by every process of the domain) on purpose
/// and only removes it when the whole domain is known to be idle.
pub fn leftover_files(prefix: &str) -> Vec<String> {
    fn walk(dir: &std::path::Path, prefix: &str, out: &mut Vec<String>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for entry in entries.flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            let path = entry.path();
            if path.is_dir() {
                walk(&path, prefix, out);
            } else if name.starts_with(prefix) && !name.ends_with(".global_mgmt") {
                out.push(path.display().to_string());
            }
        }
    }
    let mut out = vec![];
    walk(std::path::Path::new("/dev/shm"), prefix, &mut out);
    walk(std::path::Path::new("/tmp/iceoryx2"), prefix, &mut out);
    out
}
