//! The daemon: creates the services, starts the solver and haptic threads,
//! answers the handshake and control requests, publishes [`ServerStatus`]
//! and a status line about once a second, cleans up after crashed
//! processes, and shuts down cleanly on SIGINT/SIGTERM.
//!
//! A [`Daemon`] is a value: [`Daemon::start`] creates everything or nothing
//! (on any error the threads already started are stopped and joined),
//! [`Daemon::poll`] serves one round, [`Daemon::shutdown`] (or dropping it)
//! stops and joins the threads and closes the services. The CLI's entry
//! points are [`serve`] (blocks until a termination signal) and
//! [`serve_until`] with a stop flag.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use crossbeam::channel::{Receiver, Sender, bounded};
use iceoryx2::node::{NodeCreationFailure, NodeView, NodeWaitFailure};
use iceoryx2::port::publisher::{Publisher, PublisherCreateError};
use iceoryx2::port::server::Server;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenOrCreateError;
use iceoryx2::service::builder::request_response::RequestResponseOpenOrCreateError;
use iceoryx2::service::port_factory::server::ServerCreateError;
use sphaptic_proto::builders::{InvalidPrefix, ServiceNameError};
use sphaptic_proto::service::InstanceNameError;
use sphaptic_proto::{
    ControlReply, ControlRequest, HelloReply, HelloRequest, PROTOCOL_VERSION, ServerStatus,
    builders, service,
};

use crate::haptics::proxy::{DeviceError, HapticsConfig};
use crate::recording::Recorder;
use crate::runtime::clock::{Clock, MonotonicClock};
use crate::runtime::handoff::Latest;
use crate::runtime::haptic::{HapticCore, HapticThreadConfig, run_haptic};
use crate::runtime::requests::{answer_control, answer_hello};
use crate::runtime::shared::{Counters, ProbeLink};
use crate::runtime::solver::{ControlJob, Simulation, SolverConfig, SolverLoop, SolverReport};
use crate::runtime::status::{StatusBuilder, status_line};
use crate::runtime::validate::Workspace;
use crate::runtime::view::{FrameFeed, ViewConfig, ViewSummary, frame_tap, run_view};
use crate::runtime::workers::{WorkerError, Workers};
use crate::sim::snapshot::Snapshot;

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
    /// Log the status line (at info level, target [`STATUS_TARGET`]).
    /// Default true.
    pub print_status: bool,
    /// iceoryx2 file prefix (see `sphaptic_proto::builders::iceoryx_config`);
    /// `None` keeps iceoryx2's configured prefix. Default `None`.
    pub iceoryx2_prefix: Option<String>,
    /// The `view` services' rate and decimation. Default 30 Hz.
    pub view: ViewConfig,
    /// Record the view's frames as a ParaView series `DIR/<name>.pvd`.
    /// Default `None`.
    pub record: Option<Recording>,
}

/// Where `serve --record` writes.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// Output directory.
    pub dir: std::path::PathBuf,
    /// Series name (`DIR/<name>.pvd`).
    pub name: String,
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
            view: ViewConfig::default(),
            record: None,
        }
    }
}

/// Why the daemon could not start or ended badly. Each iceoryx2 variant
/// names the port it failed on and carries iceoryx2's own error.
#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    /// The instance name is not usable in a service name.
    #[error("invalid name: {0}")]
    InvalidInstance(#[from] InstanceNameError),
    /// The iceoryx2 prefix is not a valid file name.
    #[error("invalid name: {0}")]
    InvalidPrefix(#[from] InvalidPrefix),
    /// iceoryx2 refused the daemon's node name (given).
    #[error("invalid name: node name {0:?}")]
    InvalidNodeName(String),
    /// The haptics config states no usable device profile.
    #[error("{key}: {error}", key = .0.key(), error = .0)]
    Device(#[from] DeviceError),
    /// The daemon's iceoryx2 node could not be created.
    #[error("iceoryx2: node: {0:?}")]
    Node(NodeCreationFailure),
    /// The name of service `service` could not be formed.
    #[error("iceoryx2: {service} name: {source:?}")]
    ServiceName {
        /// `"status"`, `"control"` or `"hello"`.
        service: &'static str,
        /// Why.
        source: ServiceNameError,
    },
    /// The status service could not be opened or created.
    #[error("iceoryx2: status service: {0:?}")]
    StatusService(PublishSubscribeOpenOrCreateError),
    /// The status publisher could not be created.
    #[error("iceoryx2: status publisher: {0:?}")]
    StatusPublisher(PublisherCreateError),
    /// The control service could not be opened or created.
    #[error("iceoryx2: control service: {0:?}")]
    ControlService(RequestResponseOpenOrCreateError),
    /// The control server could not be created.
    #[error("iceoryx2: control server: {0:?}")]
    ControlServer(ServerCreateError),
    /// The hello service could not be opened or created. Another server of
    /// the same instance with another protocol version shows up here as
    /// incompatible request or response types.
    #[error("iceoryx2: hello service: {0:?}")]
    HelloService(RequestResponseOpenOrCreateError),
    /// The hello server could not be created.
    #[error("iceoryx2: hello server: {0:?}")]
    HelloServer(ServerCreateError),
    /// The haptic thread could not create its node or ports (the message
    /// names which; the pose service of another protocol version shows up
    /// here as `IncompatibleTypes`).
    #[error("iceoryx2: {0}")]
    HapticPorts(String),
    /// The view thread could not create its node or ports.
    #[error("iceoryx2: {0}")]
    ViewPorts(String),
    /// The recording could not be started (the message names the cause),
    /// or was asked for with the view off.
    #[error("recording: {0}")]
    Record(String),
    /// A worker thread could not be started, died at start or panicked.
    #[error("thread: {0}")]
    Worker(#[from] WorkerError),
}

/// What the daemon did, returned on clean shutdown; its `Display` is the
/// text `sphaptic-server serve` prints then, one line per subject.
#[derive(Debug, Clone, PartialEq)]
pub struct ServeSummary {
    /// The instance served.
    pub instance: String,
    /// Wall-clock time from start to shutdown (s).
    pub served_s: f64,
    /// Simulated time reached (s).
    pub sim_time_s: f64,
    /// Poses answered.
    pub poses_answered: u64,
    /// Poses rejected.
    pub rejected_poses: u64,
    /// Answers flagged `MODEL_STALE`.
    pub stale_answers: u64,
    /// Hello requests refused for another protocol version.
    pub version_mismatches: u64,
    /// Forces the haptic thread could not publish.
    pub unpublished_forces: u64,
    /// Solver steps taken.
    pub solver_steps: u64,
    /// Dead nodes whose resources were removed.
    pub stale_nodes_cleaned: u64,
    /// What the view thread published and recorded.
    pub view: ViewSummary,
}

impl std::fmt::Display for ServeSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let v = &self.view;
        writeln!(
            f,
            "sphaptic: instance '{}' shut down after {:.1} s of wall time",
            self.instance, self.served_s
        )?;
        writeln!(
            f,
            "  solver: {} steps, {:.3} s simulated",
            self.solver_steps, self.sim_time_s
        )?;
        writeln!(
            f,
            "  haptics: {} poses answered ({} with a stale model), {} rejected, {} forces \
             could not be published",
            self.poses_answered, self.stale_answers, self.rejected_poses, self.unpublished_forces
        )?;
        writeln!(
            f,
            "  clients: {} hellos refused for another protocol version, {} dead nodes cleaned",
            self.version_mismatches, self.stale_nodes_cleaned
        )?;
        write!(
            f,
            "  view: {} frames published, {} dropped by the solver's tap; recording: {} frames \
             written, {} dropped",
            v.published, v.dropped_by_tap, v.recorded, v.dropped_by_recording
        )
    }
}

/// The `log` target of the daemon's status line, so that `RUST_LOG`
/// can silence it alone (`RUST_LOG=info,sphaptic::status=off`).
pub const STATUS_TARGET: &str = "sphaptic::status";

/// How long [`serve_until`] waits for iceoryx2 events per [`Daemon::poll`].
const POLL_WAIT: Duration = Duration::from_millis(2);

/// Serves `sim` until SIGINT or SIGTERM, then shuts down cleanly.
pub fn serve(options: ServeOptions, sim: Box<dyn Simulation>) -> Result<ServeSummary, DaemonError> {
    serve_until(options, sim, &AtomicBool::new(false))
}

/// Serves `sim` until SIGINT, SIGTERM or `stop` is set.
pub fn serve_until(
    options: ServeOptions,
    sim: Box<dyn Simulation>,
    stop: &AtomicBool,
) -> Result<ServeSummary, DaemonError> {
    let mut daemon = Daemon::start(options, sim)?;
    while !stop.load(Ordering::Relaxed) && daemon.serving() && daemon.poll(POLL_WAIT).is_ok() {}
    daemon.shutdown()
}

/// A running daemon: its solver and haptic threads and its iceoryx2 node
/// and ports. Dropping it stops and joins the threads, then closes the
/// services; [`Daemon::shutdown`] does the same and reports.
pub struct Daemon {
    // Declared first so it is dropped first: the threads stop before the
    // ports they are served through close.
    workers: Workers,
    counters: Arc<Counters>,
    reports: Arc<Latest<SolverReport>>,
    jobs: Sender<ControlJob>,
    view_summary: Option<Receiver<Result<ViewSummary, String>>>,
    node: Node<ipc::Service>,
    status_publisher: Publisher<ipc::Service, ServerStatus, ()>,
    control_server: Server<ipc::Service, ControlRequest, (), ControlReply, ()>,
    hello_server: Server<ipc::Service, HelloRequest, (), HelloReply, ()>,
    status: StatusBuilder,
    status_due: Every,
    cleanup_due: Every,
    print_status: bool,
    instance: String,
    max_probes: usize,
    stale_nodes_cleaned: u64,
    /// [`Counters::unpublished_forces`] when it was last logged.
    unpublished_forces_logged: u64,
    /// Monotonic time of the start (s).
    started_s: f64,
}

impl Daemon {
    /// Cleans up dead nodes, creates the status and control services,
    /// starts the solver thread on `sim` and the haptic thread (which opens
    /// the pose and force services), and last the hello service, so a
    /// client whose hello is answered finds the pose subscriber connected.
    /// On any error, threads already started are stopped and joined.
    pub fn start(options: ServeOptions, sim: Box<dyn Simulation>) -> Result<Self, DaemonError> {
        service::validate_instance(&options.instance)?;
        let iceoryx = builders::iceoryx_config(options.iceoryx2_prefix.as_deref())?;
        let profile = options.haptics.profile()?;
        let stale_nodes_cleaned = remove_dead_nodes(&iceoryx);

        let instance = options.instance.as_str();
        let node_name = format!("sphaptic-{instance}-daemon");
        let node = NodeBuilder::new()
            .name(&NodeName::new(&node_name).map_err(|_| DaemonError::InvalidNodeName(node_name))?)
            .config(&iceoryx)
            .create::<ipc::Service>()
            .map_err(DaemonError::Node)?;
        let name_error = |service| move |source| DaemonError::ServiceName { service, source };
        let status_publisher = builders::status(&node, instance)
            .map_err(name_error("status"))?
            .open_or_create()
            .map_err(DaemonError::StatusService)?
            .publisher_builder()
            .create()
            .map_err(DaemonError::StatusPublisher)?;
        let control_server = builders::control(&node, instance)
            .map_err(name_error("control"))?
            .open_or_create()
            .map_err(DaemonError::ControlService)?
            .server_builder()
            .create()
            .map_err(DaemonError::ControlServer)?;

        let max_probes = sim.max_probes();
        let links: Arc<[ProbeLink]> = (0..max_probes).map(|_| ProbeLink::default()).collect();
        let counters = Arc::new(Counters::default());
        let reports = Arc::new(Latest::<SolverReport>::default());
        let (jobs, job_queue) = bounded::<ControlJob>(8);
        let effects = sim.active_effects();
        let particles = sim.particle_count();

        let view_period = (options.view.rate_hz > 0.0)
            .then(|| Duration::from_secs_f64(1.0 / options.view.rate_hz));
        let tap = view_period.and_then(|period| frame_tap(sim.as_ref(), period));
        let recorder = match (&options.record, &tap) {
            (None, _) => None,
            (Some(_), None) => {
                return Err(DaemonError::Record(
                    "a recording needs the view on (view rate > 0) and a scene that offers \
                     snapshots"
                        .into(),
                ));
            }
            (Some(r), Some(_)) => Some(start_recording(sim.as_ref(), r)?),
        };
        let (tap, feed) = tap.unzip();

        let mut workers = Workers::new(counters.clone());
        spawn_solver(
            &mut workers,
            sim,
            &links,
            &reports,
            job_queue,
            options.solver,
            tap,
        )?;
        let core = HapticCore::new(
            &options.haptics,
            profile,
            options.workspace,
            options.probe_timeout,
            links,
            counters.clone(),
        );
        spawn_haptic(&mut workers, core, &iceoryx, &options)?;
        let view_summary = match feed {
            Some(feed) => Some(spawn_view(
                &mut workers,
                feed,
                recorder,
                &iceoryx,
                &options,
            )?),
            None => None,
        };
        let hello_server = builders::hello(&node, instance)
            .map_err(name_error("hello"))?
            .open_or_create()
            .map_err(DaemonError::HelloService)?
            .server_builder()
            .create()
            .map_err(DaemonError::HelloServer)?;
        log::info!(
            "serving instance '{instance}' (protocol v{PROTOCOL_VERSION}) on sphaptic/{instance}/*: \
             {max_probes} probe(s), {particles} particles, device '{}', effects: {}",
            profile.name,
            effects.join(", ")
        );

        let now = MonotonicClock.now_s();
        Ok(Self {
            workers,
            counters,
            reports,
            jobs,
            view_summary,
            node,
            status_publisher,
            control_server,
            hello_server,
            status: StatusBuilder::new(now, max_probes),
            status_due: Every::new(now, options.status_period),
            cleanup_due: Every::new(now, options.cleanup_period),
            print_status: options.print_status,
            instance: options.instance,
            max_probes,
            stale_nodes_cleaned,
            unpublished_forces_logged: 0,
            started_s: now,
        })
    }

    /// Whether the solver and haptic threads still run: `false` once one
    /// has ended on its own (logged; [`Daemon::shutdown`] then returns
    /// [`WorkerError::Ended`]), so the daemon stops instead of publishing
    /// status while no pose is answered.
    pub fn serving(&self) -> bool {
        match self.workers.ended() {
            None => true,
            Some(role) => {
                log::error!("{role} thread ended; stopping the daemon");
                false
            }
        }
    }

    /// One round of service: waits up to `wait` for an iceoryx2 event, then
    /// answers every waiting hello and control request, publishes the
    /// status (and prints the status line) when its period has passed, and
    /// removes dead nodes when theirs has. `Err` when the wait was ended by
    /// SIGINT or SIGTERM; nothing is served then.
    pub fn poll(&mut self, wait: Duration) -> Result<(), NodeWaitFailure> {
        self.node.wait(wait)?;
        while let Ok(Some(request)) = self.hello_server.receive() {
            let reply = answer_hello(request.payload(), self.max_probes, &self.counters);
            let _ = request.send_copy(reply);
        }
        while let Ok(Some(request)) = self.control_server.receive() {
            let reply = answer_control(request.payload(), &self.jobs);
            let _ = request.send_copy(reply);
        }
        let now = MonotonicClock.now_s();
        if self.status_due.due(now) {
            if let Some(report) = self.reports.take() {
                self.status.report = report;
            }
            let s = self.status.build(now, &self.counters);
            let _ = self.status_publisher.send_copy(s);
            if self.print_status {
                log::info!(target: STATUS_TARGET, "{}", status_line(&s));
            }
            let unpublished = self.counters.unpublished_forces.load(Ordering::Relaxed);
            if unpublished > self.unpublished_forces_logged {
                log::warn!(
                    "haptic thread: {} forces could not be published since the last status",
                    unpublished - self.unpublished_forces_logged
                );
                self.unpublished_forces_logged = unpublished;
            }
        }
        if self.cleanup_due.due(now) {
            self.stale_nodes_cleaned += self.node.try_cleanup_dead_nodes().cleanups;
        }
        Ok(())
    }

    /// Stops and joins the threads, returns what the daemon did and closes
    /// the services. `Err` names the first thread that panicked, or that
    /// ended before it was stopped.
    pub fn shutdown(mut self) -> Result<ServeSummary, DaemonError> {
        let joined = self.workers.stop();
        let view = match self.view_summary.as_ref().map(|r| r.try_recv()) {
            Some(Ok(Err(e))) => {
                log::error!("view thread: {e}");
                ViewSummary::default()
            }
            Some(Ok(Ok(v))) => v,
            _ => ViewSummary::default(),
        };
        let c = &self.counters;
        let summary = ServeSummary {
            instance: self.instance.clone(),
            served_s: MonotonicClock.now_s() - self.started_s,
            sim_time_s: c.sim_time(),
            poses_answered: c.poses_answered.load(Ordering::Relaxed),
            rejected_poses: c.rejected_poses.load(Ordering::Relaxed),
            stale_answers: c.stale_answers.load(Ordering::Relaxed),
            unpublished_forces: c.unpublished_forces.load(Ordering::Relaxed),
            version_mismatches: c.version_mismatches.load(Ordering::Relaxed),
            solver_steps: c.solver_steps.load(Ordering::Relaxed),
            stale_nodes_cleaned: self.stale_nodes_cleaned,
            view,
        };
        joined?;
        Ok(summary)
    }
}

/// Starts the solver thread: [`SolverLoop::run`] on `sim`, fed by `jobs`,
/// until [`Counters::stop`] is set.
fn spawn_solver(
    workers: &mut Workers,
    mut sim: Box<dyn Simulation>,
    links: &Arc<[ProbeLink]>,
    reports: &Arc<Latest<SolverReport>>,
    jobs: Receiver<ControlJob>,
    config: SolverConfig,
    tap: Option<crate::runtime::view::FrameTap>,
) -> Result<(), WorkerError> {
    let (counters, links, reports) = (workers.counters(), links.clone(), reports.clone());
    workers.spawn("solver", move || {
        crate::runtime::pool::on_worker_pool(|| {
            let mut solver = SolverLoop::new(
                sim.as_mut(),
                &MonotonicClock,
                &counters,
                &links,
                jobs,
                &reports,
                config,
            );
            if let Some(tap) = tap {
                solver = solver.with_frames(tap);
            }
            solver.run();
        })
    })
}

/// Starts the recording of `serve --record` with the simulation's first
/// state.
fn start_recording(sim: &dyn Simulation, r: &Recording) -> Result<Recorder, DaemonError> {
    let layout = sim
        .snapshot_layout()
        .ok_or_else(|| DaemonError::Record("the simulation offers no snapshots".into()))?;
    let mut first = Snapshot::default();
    sim.snapshot(&mut first);
    Recorder::create(&r.dir, &r.name, layout, &first, sim.boundary_snapshot())
        .map_err(|e| DaemonError::Record(format!("{e:#}")))
}

/// Starts the view thread on `feed` and waits until it has opened its
/// ports; its summary arrives on the returned channel when it ends.
fn spawn_view(
    workers: &mut Workers,
    feed: FrameFeed,
    recorder: Option<Recorder>,
    iceoryx: &Config,
    options: &ServeOptions,
) -> Result<Receiver<Result<ViewSummary, String>>, DaemonError> {
    let (ready_tx, ready_rx) = bounded(1);
    let (done_tx, done_rx) = bounded(1);
    let publish = Some((iceoryx.clone(), options.instance.clone()));
    let (config, counters) = (options.view.clone(), workers.counters());
    workers.spawn("view", move || {
        let outcome = run_view(feed, publish, recorder, config, counters, ready_tx);
        let _ = done_tx.send(outcome);
    })?;
    match ready_rx.recv() {
        Ok(Ok(())) => Ok(done_rx),
        Ok(Err(e)) => Err(DaemonError::ViewPorts(e)),
        Err(_) => Err(WorkerError::DiedAtStart("view").into()),
    }
}

/// Starts the haptic thread on `core` and waits until it has opened its
/// node and the pose and force services.
fn spawn_haptic(
    workers: &mut Workers,
    core: HapticCore,
    iceoryx: &Config,
    options: &ServeOptions,
) -> Result<(), DaemonError> {
    let (ready_tx, ready_rx) = bounded(1);
    let (iceoryx, instance, config) = (
        iceoryx.clone(),
        options.instance.clone(),
        options.haptic_thread,
    );
    workers.spawn("haptic", move || {
        run_haptic(core, &MonotonicClock, &iceoryx, &instance, config, ready_tx)
    })?;
    match ready_rx.recv() {
        Ok(Ok(())) => Ok(()),
        Ok(Err(e)) => Err(DaemonError::HapticPorts(e)),
        Err(_) => Err(WorkerError::DiedAtStart("haptic").into()),
    }
}

/// A task due once per `period` seconds.
#[derive(Debug, Clone, Copy)]
struct Every {
    period: f64,
    next: f64,
}

impl Every {
    /// First due one period after `now` (s).
    fn new(now: f64, period: f64) -> Self {
        Self {
            period,
            next: now + period,
        }
    }

    /// Whether the task is due at `now` (s); if so, the next is one period later.
    fn due(&mut self, now: f64) -> bool {
        let due = now >= self.next;
        if due {
            self.next = now + self.period;
        }
        due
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
        log::warn!("could not list iceoryx2 nodes for cleanup: {e:?}");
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
                log::info!("removed stale resources of dead node '{name}'");
                cleaned += 1;
            }
            Err(e) => log::warn!("could not clean dead node '{name}': {e:?}"),
        }
    }
    cleaned
}
