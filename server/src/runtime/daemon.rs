//! The daemon: creates the services, starts the solver and haptic threads,
//! answers the handshake and control requests, publishes [`ServerStatus`]
//! and a status line about once a second, cleans up after crashed
//! processes, and shuts down cleanly on SIGINT/SIGTERM.
//!
//! Entry point for the CLI: [`serve`] (blocks until a termination signal),
//! or [`serve_until`] with a stop flag.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread;
use std::time::Duration;

use crossbeam::channel::{Sender, bounded};
use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;
use sphaptic_proto::{
    ControlCommand, ControlReply, ControlRequest, HELLO_MAGIC, HelloReply, HelloRequest,
    MAX_EFFECTS, MAX_STAGES, PROTOCOL_VERSION, ServerStatus, builders, control_status,
    encode_str_truncated, service, status_flags,
};

use crate::haptics::proxy::HapticsConfig;
use crate::runtime::clock::{Clock, MonotonicClock};
use crate::runtime::handoff::Latest;
use crate::runtime::haptic::{HapticCore, HapticThreadConfig, run_haptic};
use crate::runtime::shared::{Counters, ProbeLink};
use crate::runtime::solver::{
    ControlJob, Simulation, SolverCommand, SolverConfig, SolverLoop, SolverReport,
};
use crate::runtime::validate::Workspace;

/// How to serve a simulation.
#[derive(Debug, Clone)]
pub struct ServeOptions {
    /// Instance name: services are `sphaptic/<instance>/...`. Default `"default"`.
    pub instance: String,
    /// Proxy, coupling and device profile settings (the scene's `[haptics]`).
    pub haptics: HapticsConfig,
    /// Accepted poses. Default: 2 m ball around the origin, 50 m/s.
    pub workspace: Workspace,
    /// Solver pacing. Default: real time, 50 ms catch-up.
    pub solver: SolverConfig,
    /// Haptic thread settings. Default: no spin, SCHED_FIFO 80 if granted.
    pub haptic_thread: HapticThreadConfig,
    /// A probe silent this long is released (s). Default 0.5 s.
    pub probe_timeout: f64,
    /// Period of [`ServerStatus`] and the status line (s). Default 1 s.
    pub status_period: f64,
    /// Period of the dead-node cleanup (s). Default 5 s.
    pub cleanup_period: f64,
    /// Print the status line to stdout. Default true.
    pub print_status: bool,
    /// iceoryx2 file prefix (see `sphaptic_proto::builders::iceoryx_config`);
    /// `None` keeps iceoryx2's configured prefix. Default `None`.
    pub iceoryx2_prefix: Option<String>,
}

impl Default for ServeOptions {
    fn default() -> Self {
        Self {
            instance: "default".into(),
            haptics: HapticsConfig::default(),
            workspace: Workspace::default(),
            solver: SolverConfig::default(),
            haptic_thread: HapticThreadConfig::default(),
            probe_timeout: 0.5,
            status_period: 1.0,
            cleanup_period: 5.0,
            print_status: true,
            iceoryx2_prefix: None,
        }
    }
}

/// Why the daemon could not start or had to stop.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// The instance name or iceoryx2 prefix is unusable.
    #[error("invalid name: {0}")]
    InvalidName(String),
    /// The haptics config names an unknown device profile.
    #[error("{0}")]
    UnknownDevice(String),
    /// An iceoryx2 node or service could not be created (message names it).
    /// Another server of the same instance with another protocol version
    /// shows up here as `IncompatibleTypes`.
    #[error("iceoryx2: {0}")]
    Ipc(String),
    /// A thread could not be started or died.
    #[error("thread: {0}")]
    Thread(String),
}

/// What the daemon did, returned on clean shutdown.
#[derive(Debug, Clone, PartialEq)]
pub struct ServeSummary {
    /// Poses answered.
    pub poses_answered: u64,
    /// Poses rejected.
    pub rejected_poses: u64,
    /// Solver steps taken.
    pub solver_steps: u64,
    /// Dead nodes whose resources were removed.
    pub stale_nodes_cleaned: u64,
}

/// Serves `sim` until SIGINT or SIGTERM, then shuts down cleanly.
pub fn serve(options: ServeOptions, sim: Box<dyn Simulation>) -> Result<ServeSummary, ServeError> {
    serve_until(options, sim, &AtomicBool::new(false))
}

/// Serves `sim` until SIGINT, SIGTERM or `stop` is set.
pub fn serve_until(
    options: ServeOptions,
    mut sim: Box<dyn Simulation>,
    stop: &AtomicBool,
) -> Result<ServeSummary, ServeError> {
    service::validate_instance(&options.instance)
        .map_err(|e| ServeError::InvalidName(e.to_string()))?;
    let iceoryx = builders::iceoryx_config(options.iceoryx2_prefix.as_deref())
        .map_err(|e| ServeError::InvalidName(e.to_string()))?;
    let profile = options
        .haptics
        .profile()
        .map_err(|e| ServeError::UnknownDevice(e.to_string()))?;
    let mut cleaned = remove_dead_nodes(&iceoryx);

    let ipc = |what: &str, e: &dyn std::fmt::Debug| ServeError::Ipc(format!("{what}: {e:?}"));
    let instance = options.instance.as_str();
    let node_name = NodeName::new(&format!("sphaptic-{instance}-daemon"))
        .map_err(|e| ServeError::InvalidName(format!("{e:?}")))?;
    let node = NodeBuilder::new()
        .name(&node_name)
        .config(&iceoryx)
        .create::<ipc::Service>()
        .map_err(|e| ipc("node", &e))?;
    let status_service = builders::status(&node, instance)
        .map_err(|e| ipc("status name", &e))?
        .open_or_create()
        .map_err(|e| ipc("status service", &e))?;
    let status_publisher = status_service
        .publisher_builder()
        .create()
        .map_err(|e| ipc("status publisher", &e))?;
    let control_service = builders::control(&node, instance)
        .map_err(|e| ipc("control name", &e))?
        .open_or_create()
        .map_err(|e| ipc("control service", &e))?;
    let control_server = control_service
        .server_builder()
        .create()
        .map_err(|e| ipc("control server", &e))?;

    let max_probes = sim.max_probes();
    let links: Arc<[ProbeLink]> = (0..max_probes).map(|_| ProbeLink::default()).collect();
    let counters = Arc::new(Counters::default());
    let reports = Arc::new(Latest::<SolverReport>::default());
    let (jobs, job_queue) = bounded::<ControlJob>(8);
    let effects = sim.active_effects();
    let particles = sim.particle_count();

    let solver_thread = {
        let (counters, links, reports) = (counters.clone(), links.clone(), reports.clone());
        let config = options.solver;
        thread::Builder::new()
            .name("sphaptic-solver".into())
            .spawn(move || {
                let clock = MonotonicClock;
                SolverLoop::new(
                    sim.as_mut(),
                    &clock,
                    &counters,
                    &links,
                    job_queue,
                    &reports,
                    config,
                )
                .run();
            })
            .map_err(|e| ServeError::Thread(format!("solver: {e}")))?
    };
    let core = HapticCore::new(
        &options.haptics,
        profile,
        options.workspace,
        options.probe_timeout,
        links.clone(),
        counters.clone(),
    );
    let (ready_tx, ready_rx) = bounded(1);
    let haptic_thread = {
        let (iceoryx, instance, config) = (
            iceoryx.clone(),
            options.instance.clone(),
            options.haptic_thread,
        );
        thread::Builder::new()
            .name("sphaptic-haptic".into())
            .spawn(move || run_haptic(core, &MonotonicClock, &iceoryx, &instance, config, ready_tx))
            .map_err(|e| ServeError::Thread(format!("haptic: {e}")))?
    };
    let joined = |counters: &Counters| {
        counters.stop.store(true, Ordering::Relaxed);
    };
    match ready_rx.recv() {
        Ok(Ok(())) => {}
        Ok(Err(e)) => {
            joined(&counters);
            let _ = solver_thread.join();
            let _ = haptic_thread.join();
            return Err(ServeError::Ipc(e));
        }
        Err(_) => {
            joined(&counters);
            let _ = solver_thread.join();
            return Err(ServeError::Thread("haptic thread died at start".into()));
        }
    }
    // The handshake comes last: a client that got its hello answered finds
    // the pose subscriber already connected.
    let hello_service = builders::hello(&node, instance)
        .map_err(|e| ipc("hello name", &e))?
        .open_or_create()
        .map_err(|e| ipc("hello service", &e))?;
    let hello_server = hello_service
        .server_builder()
        .create()
        .map_err(|e| ipc("hello server", &e))?;
    println!(
        "sphaptic: serving instance '{instance}' (protocol v{PROTOCOL_VERSION}) on sphaptic/{instance}/*: \
         {max_probes} probe(s), {particles} particles, device '{}', effects: {}",
        profile.name,
        effects.join(", ")
    );

    let clock = MonotonicClock;
    let mut status = StatusBuilder::new(clock.now_s(), max_probes);
    let mut next_status = clock.now_s() + options.status_period;
    let mut next_cleanup = clock.now_s() + options.cleanup_period;
    while !stop.load(Ordering::Relaxed) && node.wait(Duration::from_millis(2)).is_ok() {
        while let Ok(Some(request)) = hello_server.receive() {
            let reply = answer_hello(request.payload(), max_probes, &counters);
            let _ = request.send_copy(reply);
        }
        while let Ok(Some(request)) = control_server.receive() {
            let reply = answer_control(request.payload(), &jobs);
            let _ = request.send_copy(reply);
        }
        let now = clock.now_s();
        if now >= next_status {
            next_status = now + options.status_period;
            if let Some(report) = reports.take() {
                status.report = report;
            }
            let s = status.build(now, &counters);
            let _ = status_publisher.send_copy(s);
            if options.print_status {
                println!("{}", status_line(&s));
            }
        }
        if now >= next_cleanup {
            next_cleanup = now + options.cleanup_period;
            cleaned += node.try_cleanup_dead_nodes().cleanups;
        }
    }
    joined(&counters);
    let solver_ok = solver_thread.join().is_ok();
    let haptic_ok = haptic_thread.join().is_ok();
    let summary = ServeSummary {
        poses_answered: counters.poses_answered.load(Ordering::Relaxed),
        rejected_poses: counters.rejected_poses.load(Ordering::Relaxed),
        solver_steps: counters.solver_steps.load(Ordering::Relaxed),
        stale_nodes_cleaned: cleaned,
    };
    println!(
        "sphaptic: instance '{instance}' shut down: {} poses answered, {} rejected, {} solver steps",
        summary.poses_answered, summary.rejected_poses, summary.solver_steps
    );
    match (solver_ok, haptic_ok) {
        (true, true) => Ok(summary),
        (false, _) => Err(ServeError::Thread("solver thread panicked".into())),
        (_, false) => Err(ServeError::Thread("haptic thread panicked".into())),
    }
}

/// Removes what dead nodes (crashed processes) left behind; returns how many
/// were cleaned.
pub fn remove_dead_nodes(iceoryx: &Config) -> u64 {
    let mut dead = vec![];
    let listed = Node::<ipc::Service>::list(iceoryx, |state| {
        if let NodeState::Dead(view) = state {
            dead.push(view);
        }
        CallbackProgression::Continue
    });
    if let Err(e) = listed {
        eprintln!("sphaptic: could not list iceoryx2 nodes for cleanup: {e:?}");
    }
    let mut cleaned = 0;
    for view in dead {
        let name = view
            .details()
            .as_ref()
            .map(|d| d.name().to_string())
            .unwrap_or_default();
        // Another process (a client opening a service) may be cleaning the
        // same node: wait briefly for it instead of failing.
        match view.blocking_remove_stale_resources(Duration::from_millis(500)) {
            Ok(()) => {
                println!("sphaptic: removed stale resources of dead node '{name}'");
                cleaned += 1;
            }
            Err(e) => eprintln!("sphaptic: could not clean dead node '{name}': {e:?}"),
        }
    }
    cleaned
}

/// The handshake: accepts a client of this protocol version with a valid
/// probe id; counts and logs clients of other versions.
fn answer_hello(request: &HelloRequest, max_probes: usize, counters: &Counters) -> HelloReply {
    let same_version = request.magic == HELLO_MAGIC && request.protocol_version == PROTOCOL_VERSION;
    if !same_version {
        counters.version_mismatches.fetch_add(1, Ordering::Relaxed);
        println!(
            "sphaptic: refused client pid {}: it speaks protocol v{}, this server v{PROTOCOL_VERSION}",
            request.client_pid, request.protocol_version
        );
    } else if request.probe_id as usize >= max_probes {
        println!(
            "sphaptic: refused client pid {}: probe {} does not exist ({max_probes} probe(s))",
            request.client_pid, request.probe_id
        );
    }
    HelloReply {
        magic: HELLO_MAGIC,
        protocol_version: PROTOCOL_VERSION,
        accepted: u32::from(same_version && (request.probe_id as usize) < max_probes),
        max_probes: max_probes as u32,
    }
}

/// How long a control request may wait for the solver thread.
const CONTROL_TIMEOUT: Duration = Duration::from_secs(2);

/// Forwards a control request to the solver thread and waits for the outcome.
fn answer_control(request: &ControlRequest, jobs: &Sender<ControlJob>) -> ControlReply {
    let command = match ControlCommand::from_u32(request.command) {
        None => {
            return ControlReply::new(
                control_status::UNKNOWN_COMMAND,
                &format!("unknown control command {}", request.command),
            );
        }
        Some(ControlCommand::Reset) => SolverCommand::Reset,
        Some(ControlCommand::Pause) => SolverCommand::Pause,
        Some(ControlCommand::Resume) => SolverCommand::Resume,
        Some(ControlCommand::SetParameter) => SolverCommand::SetParameter {
            key: request.key_str().to_owned(),
            value: request.value_str().to_owned(),
        },
    };
    let label = format!("{command:?}");
    let (reply, outcome) = bounded(1);
    if jobs.send(ControlJob { command, reply }).is_err() {
        return ControlReply::new(control_status::TIMEOUT, "solver thread is gone");
    }
    match outcome.recv_timeout(CONTROL_TIMEOUT) {
        Ok(Ok(())) => {
            println!("sphaptic: control: {label} applied");
            ControlReply::new(control_status::OK, "ok")
        }
        Ok(Err(why)) => ControlReply::new(control_status::REJECTED, &why),
        Err(_) => ControlReply::new(
            control_status::TIMEOUT,
            "the solver did not apply the command within 2 s",
        ),
    }
}

/// Builds [`ServerStatus`] from the counters and the newest solver report.
struct StatusBuilder {
    report: SolverReport,
    last_wall: f64,
    last_answered: u64,
    max_probes: usize,
}

impl StatusBuilder {
    fn new(now: f64, max_probes: usize) -> Self {
        Self {
            report: SolverReport::default(),
            last_wall: now,
            last_answered: 0,
            max_probes,
        }
    }

    fn build(&mut self, now: f64, c: &Counters) -> ServerStatus {
        let answered = c.poses_answered.load(Ordering::Relaxed);
        let elapsed = (now - self.last_wall).max(1e-9);
        let haptic_rate_hz = (answered - self.last_answered) as f64 / elapsed;
        self.last_wall = now;
        self.last_answered = answered;
        let r = &self.report;
        let mut s = ServerStatus {
            server_time_ns: MonotonicClock.now_ns(),
            particle_count: r.particle_count as u64,
            solver_steps: c.solver_steps.load(Ordering::Relaxed),
            poses_answered: answered,
            rejected_poses: c.rejected_poses.load(Ordering::Relaxed),
            stale_answers: c.stale_answers.load(Ordering::Relaxed),
            version_mismatches: c.version_mismatches.load(Ordering::Relaxed),
            sim_time: c.sim_time(),
            solver_rate_hz: r.solver_rate_hz,
            haptic_rate_hz,
            real_time_factor: r.real_time_factor,
            connected_probes: c.connected_probes.load(Ordering::Relaxed),
            max_probes: self.max_probes as u32,
            effect_count: r.effects.len().min(MAX_EFFECTS) as u32,
            stage_count: r.stages.len().min(MAX_STAGES) as u32,
            ..ServerStatus::default()
        };
        for (slot, name) in s.effect_names.iter_mut().zip(&r.effects) {
            *slot = encode_str_truncated(name);
        }
        for ((slot, seconds), (name, t)) in s
            .stage_names
            .iter_mut()
            .zip(s.stage_seconds.iter_mut())
            .zip(&r.stages)
        {
            *slot = encode_str_truncated(name);
            *seconds = *t;
        }
        if c.paused.load(Ordering::Relaxed) {
            s.flags |= status_flags::PAUSED;
        }
        if c.solver_behind.load(Ordering::Relaxed) {
            s.flags |= status_flags::SOLVER_BEHIND;
        }
        s
    }
}

/// The once-a-second stdout line.
pub fn status_line(s: &ServerStatus) -> String {
    let mut line = format!(
        "sphaptic: t={:.2}s haptic {:.0} Hz | solver {:.0} Hz | RTF {:.2} | probes {}/{} | rejected {} | stale {}",
        s.sim_time,
        s.haptic_rate_hz,
        s.solver_rate_hz,
        s.real_time_factor,
        s.connected_probes,
        s.max_probes,
        s.rejected_poses,
        s.stale_answers
    );
    if s.flags & status_flags::PAUSED != 0 {
        line.push_str(" | PAUSED");
    }
    if s.flags & status_flags::SOLVER_BEHIND != 0 {
        line.push_str(" | SOLVER BEHIND");
    }
    line
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hello_of_another_version_is_refused_and_counted() {
        let counters = Counters::default();
        let mut request = HelloRequest::new(0);
        assert_eq!(answer_hello(&request, 1, &counters).accepted, 1);
        request.protocol_version = PROTOCOL_VERSION + 1;
        let reply = answer_hello(&request, 1, &counters);
        assert_eq!(reply.accepted, 0);
        assert_eq!(reply.protocol_version, PROTOCOL_VERSION);
        assert_eq!(counters.version_mismatches.load(Ordering::Relaxed), 1);
        let reply = answer_hello(&HelloRequest::new(3), 1, &counters);
        assert_eq!(reply.accepted, 0);
        assert_eq!(counters.version_mismatches.load(Ordering::Relaxed), 1);
    }

    #[test]
    fn unknown_control_command_is_answered_without_the_solver() {
        let (jobs, _queue) = bounded(1);
        let mut request = ControlRequest::new(ControlCommand::Reset);
        request.command = 42;
        let reply = answer_control(&request, &jobs);
        assert_eq!(reply.status, control_status::UNKNOWN_COMMAND);
    }
}
