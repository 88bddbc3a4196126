//! [`Client`]: connect to a server instance, exchange a pose for a force
//! within a deadline, read its status, send control requests.

use std::time::Duration;

use iceoryx2::port::client::Client as RequestClient;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError;
use iceoryx2::service::builder::request_response::RequestResponseOpenError;
use sphaptic_proto::{
    ContactForce, ControlReply, ControlRequest, DeviceLimits, HELLO_MAGIC, HelloReply,
    HelloRequest, PROTOCOL_VERSION, ProbePose, ServerStatus, builders, force_flags, service,
};

use crate::model::{ForceSource, LateAnswers, LatestModel, TickCounts, TickForce, rate_limited};
use crate::passivity::DevicePort;
use crate::time::{monotonic_ns, nanos};

/// How [`Client::exchange`] waits for the answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum WaitMode {
    /// Poll the force subscriber until the answer or the deadline (lowest
    /// latency; burns the core for the round trip, ~20 µs per tick).
    #[default]
    Spin,
    /// Sleep on the server's force event between polls.
    Event,
}

/// Why [`ClientBuilder::connect`] failed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ConnectError {
    /// The instance name or iceoryx2 prefix is unusable.
    #[error("invalid name: {0}")]
    InvalidName(String),
    /// No server of this instance answered the handshake in time. Start one
    /// (`sphaptic-server serve --instance NAME`) or check the instance name
    /// and iceoryx2 prefix.
    #[error(
        "no sphaptic server answers on instance '{instance}' (start `sphaptic-server serve --instance {instance}`)"
    )]
    ServerNotFound {
        /// The instance asked for.
        instance: String,
    },
    /// The server speaks another protocol version; nothing was opened.
    #[error("server speaks protocol v{server}, this client v{client}: use matching builds")]
    IncompatibleProtocol {
        /// The server's version (0 if it could not be learnt).
        server: u32,
        /// This client's version.
        client: u32,
    },
    /// The server has no such probe.
    #[error("the server has {max_probes} probe(s); probe {probe_id} does not exist")]
    ProbeRefused {
        /// The probe asked for.
        probe_id: u32,
        /// Probes the server's scene has.
        max_probes: u32,
    },
    /// The limits given to [`ClientBuilder::device_limits`] are not all
    /// finite and at least [`DeviceLimits::MIN_VALUE`] (the server would
    /// reject every pose).
    #[error("device limits must be finite and at least {min:e}, got {0}", min = DeviceLimits::MIN_VALUE)]
    InvalidLimits(String),
    /// An iceoryx2 node, service or port could not be created (names which).
    #[error("iceoryx2: {0}")]
    Ipc(String),
}

/// Why [`Client::exchange`] returned no force.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ExchangeError {
    /// No answer to `seq` arrived before the deadline.
    #[error("no answer to pose {seq} within {deadline:?}")]
    Timeout {
        /// The unanswered pose.
        seq: u64,
        /// The deadline that passed.
        deadline: Duration,
    },
    /// Nobody subscribes to poses any more: the server has shut down.
    #[error("no server is listening for poses")]
    ServerGone,
    /// iceoryx2 failed to send or receive (detail says which).
    #[error("iceoryx2: {0}")]
    Ipc(String),
}

/// Why [`Client::status`] returned nothing.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum StatusError {
    /// No status was published within the timeout.
    #[error("no server status within {0:?}")]
    Timeout(Duration),
    /// iceoryx2 failed to receive.
    #[error("iceoryx2: {0}")]
    Ipc(String),
}

/// Why [`Client::control`] returned no reply.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ControlError {
    /// No reply arrived within the timeout.
    #[error("no control reply within {0:?}")]
    Timeout(Duration),
    /// iceoryx2 failed to send or receive.
    #[error("iceoryx2: {0}")]
    Ipc(String),
}

/// Settings of a [`Client`]; see [`Client::builder`].
#[derive(Debug, Clone)]
pub struct ClientBuilder {
    instance: String,
    probe_id: u32,
    connect_timeout: Duration,
    wait_mode: WaitMode,
    iceoryx2_prefix: Option<String>,
    model_max_age: Duration,
    device_limits: Option<DeviceLimits>,
    passivity_control: bool,
}

impl Default for ClientBuilder {
    fn default() -> Self {
        Self {
            instance: "default".into(),
            probe_id: 0,
            connect_timeout: Duration::from_secs(2),
            wait_mode: WaitMode::default(),
            iceoryx2_prefix: None,
            model_max_age: Client::MODEL_MAX_AGE,
            device_limits: None,
            passivity_control: true,
        }
    }
}

impl ClientBuilder {
    /// Server instance to connect to (default `"default"`).
    pub fn instance(mut self, instance: &str) -> Self {
        self.instance = instance.to_owned();
        self
    }

    /// Probe this client drives (default 0).
    pub fn probe_id(mut self, probe_id: u32) -> Self {
        self.probe_id = probe_id;
        self
    }

    /// How long the handshake may take (default 2 s).
    pub fn connect_timeout(mut self, timeout: Duration) -> Self {
        self.connect_timeout = timeout;
        self
    }

    /// How [`Client::exchange`] waits (default [`WaitMode::Spin`]).
    pub fn wait_mode(mut self, mode: WaitMode) -> Self {
        self.wait_mode = mode;
        self
    }

    /// Oldest answer model [`Client::render`] renders from when an answer is
    /// late (default [`Client::MODEL_MAX_AGE`]); the answer's own
    /// `model_valid_s` bounds it too.
    pub fn model_max_age(mut self, max_age: Duration) -> Self {
        self.model_max_age = max_age;
        self
    }

    /// The device's own limits, stated in every pose this client sends
    /// (`docs/protocol.md`, "Device limits"): the server renders within the
    /// stricter of these and the scene's device profile, and each answer's
    /// `max_force` is the force limit it used. Default: none stated (the
    /// scene's profile alone). [`ClientBuilder::connect`] refuses limits
    /// that are not all finite and at least [`DeviceLimits::MIN_VALUE`].
    pub fn device_limits(mut self, limits: DeviceLimits) -> Self {
        self.device_limits = Some(limits);
        self
    }

    /// Whether [`Client::render`]'s device-side passivity controller adds
    /// damping when the device's port has created energy (default true).
    /// Its damping is bounded by the stated
    /// [`DeviceLimits::max_damping`]: without
    /// [`ClientBuilder::device_limits`] the device's damping limit is not
    /// known on this side (answers carry only the force limit) and the
    /// observer only observes. Off, it observes either way. Each
    /// connection starts the observer at zero energy.
    pub fn passivity_control(mut self, on: bool) -> Self {
        self.passivity_control = on;
        self
    }

    /// iceoryx2 file prefix; must match the server's (default: iceoryx2's).
    pub fn iceoryx2_prefix(mut self, prefix: Option<&str>) -> Self {
        self.iceoryx2_prefix = prefix.map(str::to_owned);
        self
    }

    /// Handshakes with the server (learning its protocol version before
    /// opening anything versioned), then opens the pose, force, status and
    /// control services.
    pub fn connect(self) -> Result<Client, ConnectError> {
        if let Some(limits) = self.device_limits.filter(|l| !l.is_valid()) {
            return Err(ConnectError::InvalidLimits(format!("{limits:?}")));
        }
        let instance = self.instance.as_str();
        service::validate_instance(instance)
            .map_err(|e| ConnectError::InvalidName(e.to_string()))?;
        let config = builders::iceoryx_config(self.iceoryx2_prefix.as_deref())
            .map_err(|e| ConnectError::InvalidName(e.to_string()))?;
        let ipc = |what: &str, e: &dyn std::fmt::Debug| ConnectError::Ipc(format!("{what}: {e:?}"));
        let node = NodeBuilder::new()
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| ipc("node", &e))?;
        let not_found = || ConnectError::ServerNotFound {
            instance: instance.to_owned(),
        };

        let hello_service = match builders::hello(&node, instance)
            .map_err(|e| ipc("hello name", &e))?
            .open()
        {
            Ok(s) => s,
            Err(RequestResponseOpenError::DoesNotExist) => return Err(not_found()),
            Err(RequestResponseOpenError::IncompatibleRequestOrResponseType) => {
                return Err(ConnectError::IncompatibleProtocol {
                    server: 0,
                    client: PROTOCOL_VERSION,
                });
            }
            Err(e) => return Err(ipc("hello service", &e)),
        };
        let hello_client = hello_service
            .client_builder()
            .create()
            .map_err(|e| ipc("hello client", &e))?;
        let reply =
            handshake(&hello_client, self.probe_id, self.connect_timeout)?.ok_or_else(not_found)?;
        check_hello(&reply, self.probe_id)?;

        let incompatible = |e: PublishSubscribeOpenError, what: &str| match e {
            PublishSubscribeOpenError::IncompatibleTypes => ConnectError::IncompatibleProtocol {
                server: reply.protocol_version,
                client: PROTOCOL_VERSION,
            },
            PublishSubscribeOpenError::DoesNotExist => not_found(),
            e => ConnectError::Ipc(format!("{what}: {e:?}")),
        };
        let name_err = |e: builders::ServiceNameError| ConnectError::InvalidName(e.to_string());
        let pose = builders::pose(&node, instance)
            .map_err(name_err)?
            .open()
            .map_err(|e| incompatible(e, "pose service"))?;
        let force = builders::force(&node, instance)
            .map_err(name_err)?
            .open()
            .map_err(|e| incompatible(e, "force service"))?;
        let status = builders::status(&node, instance)
            .map_err(name_err)?
            .open()
            .map_err(|e| incompatible(e, "status service"))?;
        let pose_event = builders::wakeup(&node, instance, service::POSE)
            .map_err(name_err)?
            .open()
            .map_err(|e| ipc("pose event", &e))?;
        let force_event = builders::wakeup(&node, instance, service::FORCE)
            .map_err(name_err)?
            .open()
            .map_err(|e| ipc("force event", &e))?;
        let control = match builders::control(&node, instance).map_err(name_err)?.open() {
            Ok(s) => s,
            Err(RequestResponseOpenError::IncompatibleRequestOrResponseType) => {
                return Err(ConnectError::IncompatibleProtocol {
                    server: reply.protocol_version,
                    client: PROTOCOL_VERSION,
                });
            }
            Err(e) => return Err(ipc("control service", &e)),
        };
        Ok(Client {
            forces: force
                .subscriber_builder()
                .create()
                .map_err(|e| ipc("force subscriber", &e))?,
            poses: pose
                .publisher_builder()
                .create()
                .map_err(|e| ipc("pose publisher", &e))?,
            pose_notifier: pose_event
                .notifier_builder()
                .create()
                .map_err(|e| ipc("pose notifier", &e))?,
            force_listener: force_event
                .listener_builder()
                .create()
                .map_err(|e| ipc("force listener", &e))?,
            status: status
                .subscriber_builder()
                .create()
                .map_err(|e| ipc("status subscriber", &e))?,
            control: control
                .client_builder()
                .create()
                .map_err(|e| ipc("control client", &e))?,
            last_status: None,
            next_seq: 1,
            stale_answers: 0,
            model: LatestModel::new(self.model_max_age),
            counts: TickCounts::default(),
            late: LateAnswers::default(),
            last_rendered: None,
            port: DevicePort::new(
                self.device_limits.map_or(0.0, |l| l.max_damping),
                self.passivity_control,
            ),
            probe_id: self.probe_id,
            device_limits: self.device_limits,
            max_probes: reply.max_probes,
            wait_mode: self.wait_mode,
            instance: self.instance,
            _node: node,
        })
    }
}

/// Sends the hello and waits up to `timeout` for the reply (`None`: no server answered).
fn handshake(
    client: &RequestClient<ipc::Service, HelloRequest, (), HelloReply, ()>,
    probe_id: u32,
    timeout: Duration,
) -> Result<Option<HelloReply>, ConnectError> {
    let pending = client
        .send_copy(HelloRequest::new(probe_id))
        .map_err(|e| ConnectError::Ipc(format!("hello request: {e:?}")))?;
    let until = monotonic_ns() + nanos(timeout);
    while monotonic_ns() < until {
        match pending.receive() {
            Ok(Some(reply)) => return Ok(Some(*reply.payload())),
            Ok(None) => std::thread::sleep(Duration::from_micros(200)),
            Err(e) => return Err(ConnectError::Ipc(format!("hello reply: {e:?}"))),
        }
    }
    Ok(None)
}

/// Maps a handshake reply to the connect outcome.
pub fn check_hello(reply: &HelloReply, probe_id: u32) -> Result<(), ConnectError> {
    if reply.magic != HELLO_MAGIC || reply.protocol_version != PROTOCOL_VERSION {
        return Err(ConnectError::IncompatibleProtocol {
            server: reply.protocol_version,
            client: PROTOCOL_VERSION,
        });
    }
    if reply.accepted == 0 || probe_id >= reply.max_probes {
        return Err(ConnectError::ProbeRefused {
            probe_id,
            max_probes: reply.max_probes,
        });
    }
    Ok(())
}

/// A connection to one server instance, driving one probe.
///
/// ```no_run
/// use std::time::Duration;
/// use sphaptic_client::{Client, ProbePose};
/// let mut client = Client::builder().instance("lab").probe_id(0).connect()?;
/// let force = client.exchange(ProbePose::default(), Duration::from_millis(1))?;
/// println!("{:?}", force.force);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub struct Client {
    poses: Publisher<ipc::Service, ProbePose, ()>,
    pose_notifier: Notifier<ipc::Service>,
    forces: Subscriber<ipc::Service, ContactForce, ()>,
    force_listener: Listener<ipc::Service>,
    status: Subscriber<ipc::Service, ServerStatus, ()>,
    control: RequestClient<ipc::Service, ControlRequest, (), ControlReply, ()>,
    last_status: Option<ServerStatus>,
    next_seq: u64,
    stale_answers: u64,
    model: LatestModel,
    counts: TickCounts,
    late: LateAnswers,
    /// When the previous [`Client::render`] tick ended and the force it
    /// rendered: where the device's force-rate limit starts from.
    last_rendered: Option<(u64, [f64; 3])>,
    /// The device-side passivity observer over every rendered tick, from
    /// connecting.
    port: DevicePort,
    probe_id: u32,
    device_limits: Option<DeviceLimits>,
    max_probes: u32,
    wait_mode: WaitMode,
    instance: String,
    _node: Node<ipc::Service>,
}

impl Client {
    /// Default of [`ClientBuilder::model_max_age`]: 10 ms, the
    /// [`crate::DeviceLoop`]'s default watchdog timeout at 1 kHz, so a model
    /// is rendered no longer than the watchdog would hold a force.
    pub const MODEL_MAX_AGE: Duration = Duration::from_millis(10);

    /// Starts configuring a client.
    pub fn builder() -> ClientBuilder {
        ClientBuilder::default()
    }

    /// The instance connected to.
    pub fn instance(&self) -> &str {
        &self.instance
    }

    /// The probe this client drives.
    pub fn probe_id(&self) -> u32 {
        self.probe_id
    }

    /// The device limits stated in every pose
    /// ([`ClientBuilder::device_limits`]), if any.
    pub fn device_limits(&self) -> Option<DeviceLimits> {
        self.device_limits
    }

    /// Probes the server's scene has.
    pub fn max_probes(&self) -> u32 {
        self.max_probes
    }

    /// Answers [`Client::exchange`] discarded: ones that arrived after their
    /// exchange had timed out, or that answer a pose of
    /// [`Client::send_pose`] not yet read by [`Client::latest_force`].
    pub fn stale_answers(&self) -> u64 {
        self.stale_answers
    }

    /// Publishes `pose` (its `seq` and `probe_id` are set by the client,
    /// `client_time_ns` too if zero), wakes the server, and waits until the
    /// force answering this `seq` arrives or `deadline` passes. Answers to
    /// earlier poses (timed out, or sent by [`Client::send_pose`]) are
    /// discarded and counted as stale. A zero `deadline` reads the answers
    /// waiting for earlier poses, sends the pose and times out at once: its
    /// answer is read by the next exchange, late, and with [`Client::render`] each tick is
    /// then rendered from the previous answer's model at the current pose.
    pub fn exchange(
        &mut self,
        pose: ProbePose,
        deadline: Duration,
    ) -> Result<ContactForce, ExchangeError> {
        let start = monotonic_ns();
        if deadline.is_zero() {
            // No wait for this pose's answer: read the earlier poses'
            // answers that have come (late), then send (the servo-callback
            // pattern, see `Client::render`).
            self.drain_late(self.next_seq)?;
            let seq = self.send_pose(pose)?;
            return Err(ExchangeError::Timeout { seq, deadline });
        }
        let seq = self.send_pose(pose)?;
        let until = start + nanos(deadline);
        loop {
            if let Some(force) = self.drain_late(seq)? {
                return Ok(force);
            }
            let now = monotonic_ns();
            if now >= until {
                return Err(ExchangeError::Timeout { seq, deadline });
            }
            match self.wait_mode {
                WaitMode::Spin => std::hint::spin_loop(),
                WaitMode::Event => {
                    let _ = self
                        .force_listener
                        .timed_wait(|_| {}, Duration::from_nanos(until - now));
                }
            }
        }
    }

    /// One tick that always has a force: [`Client::exchange`]s `pose`, and
    /// when the answer does not come within `deadline` (or no server
    /// listens), renders the newest answer's model (an earlier answer, in
    /// time or late) at `pose` instead, as long as that model is younger
    /// than [`ClientBuilder::model_max_age`] and its `model_valid_s`
    /// (`docs/protocol.md`, "The answer model"); otherwise the tick is
    /// [`ForceSource::Stale`] with zero force, for the caller's
    /// [`crate::Watchdog`] to hold or zero. Counted in
    /// [`Client::tick_counts`]. Only iceoryx2 failures are errors.
    ///
    /// A model-rendered force is within the answer's `max_force` (the
    /// stricter of the scene's profile and the stated
    /// [`ClientBuilder::device_limits`]); with stated limits its change
    /// from the previous tick's force is also limited to
    /// `max_force_rate · dt` ([`rate_limited`]), as the server limits its
    /// answers.
    ///
    /// Every tick's force, answered or model-rendered, then passes the
    /// device-side passivity observer ([`DevicePort`]: the server proxy's
    /// observer, `proto/src/passivity.rs`, on the device's side of the
    /// port). Each answer is passive where the server computed it, but it
    /// was computed for where the device was a round trip ago, and across a
    /// network that delay can make the port active. When the device's port
    /// has created energy, the controller adds series damping bounded by the
    /// stated `max_damping` ([`ClientBuilder::passivity_control`], on by
    /// default), and the force is kept within the tick's `max_force` (and
    /// the rate limit, for a model-rendered tick). The device velocity is
    /// the pose's measured one with [`sphaptic_proto::pose_flags::HAS_VELOCITY`],
    /// else the difference of successive ticks' positions over their real
    /// time step (the pose's `client_time_ns`, or the time of the call if
    /// zero). The energy and the damping are in the [`TickForce`], the
    /// damped ticks in [`TickCounts::damped`].
    pub fn render(
        &mut self,
        pose: ProbePose,
        deadline: Duration,
    ) -> Result<TickForce, ExchangeError> {
        let tick_ns = match pose.client_time_ns {
            0 => monotonic_ns(),
            t => t,
        };
        let pose = ProbePose {
            seq: self.next_seq,
            probe_id: self.probe_id,
            client_time_ns: tick_ns,
            ..pose
        };
        let answered = self.exchange(pose, deadline);
        let now = monotonic_ns();
        let mut tick = match answered {
            Ok(answer) => TickForce {
                seq: pose.seq,
                force: answer.force,
                torque: answer.torque,
                source: ForceSource::Answered,
                answer: Some(answer),
                max_force: if answer.flags & force_flags::REJECTED == 0 {
                    answer.max_force
                } else {
                    0.0
                },
                damping: 0.0,
                observer_energy: 0.0,
            },
            Err(ExchangeError::Timeout { .. } | ExchangeError::ServerGone) => {
                self.model.render(&pose, now)
            }
            Err(e) => return Err(e),
        };
        let rate_limit = match (tick.source, self.device_limits, self.last_rendered) {
            (ForceSource::Model { .. }, Some(limits), Some((then, previous))) => {
                let dt = (now.saturating_sub(then) as f64 * 1e-9).clamp(1e-5, 1e-2);
                Some((previous, limits.max_force_rate * dt))
            }
            _ => None,
        };
        let port =
            self.port.tick(
                &pose,
                tick_ns,
                tick.force,
                tick.max_force,
                |force| match rate_limit {
                    Some((previous, max_change)) => rate_limited(previous, force, max_change),
                    None => force,
                },
            );
        tick.force = port.force;
        tick.damping = port.damping;
        tick.observer_energy = port.energy;
        self.last_rendered = Some((monotonic_ns(), tick.force));
        self.counts.count(&tick.source);
        if port.damping > 0.0 {
            self.counts.damped += 1;
        }
        Ok(tick)
    }

    /// Ticks of [`Client::render`] by where their force came from, since
    /// connecting.
    pub fn tick_counts(&self) -> TickCounts {
        self.counts
    }

    /// The answers [`Client::exchange`] received for earlier poses since
    /// the previous call (at most the force buffer's 16), and forgets them:
    /// what a late tick's model-rendered force can be compared with.
    pub fn take_late_answers(&mut self) -> LateAnswers {
        std::mem::take(&mut self.late)
    }

    /// Publishes `pose` as [`Client::exchange`] does (setting `seq`,
    /// `probe_id`, `client_time_ns` if zero, and the
    /// [`ClientBuilder::device_limits`] if any) and wakes the server, without
    /// waiting for the answer; the `seq` it was sent with. For a servo
    /// callback that must not block: send the pose each tick and render
    /// [`Client::latest_force`].
    pub fn send_pose(&mut self, mut pose: ProbePose) -> Result<u64, ExchangeError> {
        let seq = self.next_seq;
        self.next_seq += 1;
        pose.seq = seq;
        pose.probe_id = self.probe_id;
        if pose.client_time_ns == 0 {
            pose.client_time_ns = monotonic_ns();
        }
        if let Some(limits) = &self.device_limits {
            limits.state_in(&mut pose);
        }
        let delivered = self
            .poses
            .send_copy(pose)
            .map_err(|e| ExchangeError::Ipc(format!("pose send: {e:?}")))?;
        if delivered == 0 {
            return Err(ExchangeError::ServerGone);
        }
        self.pose_notifier
            .notify()
            .map_err(|e| ExchangeError::Ipc(format!("pose notify: {e:?}")))?;
        Ok(seq)
    }

    /// The newest answer for this probe that arrived since the previous
    /// call (older ones of the same batch are dropped), without waiting;
    /// `None` if none arrived. Its `seq` says which pose it answers. Pass
    /// the result to a [`crate::Watchdog`] to hold the last force while
    /// answers are late and command zero once they stop.
    pub fn latest_force(&mut self) -> Result<Option<ContactForce>, ExchangeError> {
        let mut latest = None;
        while let Some(force) = self.receive_force()? {
            latest = Some(force);
        }
        Ok(latest)
    }

    /// Reads every waiting answer until the one to `seq` (returned); the
    /// others answer earlier poses: counted stale and kept as late.
    fn drain_late(&mut self, seq: u64) -> Result<Option<ContactForce>, ExchangeError> {
        while let Some(force) = self.receive_force()? {
            if force.seq == seq {
                return Ok(Some(force));
            }
            self.stale_answers += 1;
            self.late.push(force.seq, force.force);
        }
        Ok(None)
    }

    /// The next received answer for this probe, without waiting; its model
    /// becomes the newest if it answers a later pose.
    fn receive_force(&mut self) -> Result<Option<ContactForce>, ExchangeError> {
        while let Some(sample) = self
            .forces
            .receive()
            .map_err(|e| ExchangeError::Ipc(format!("force receive: {e:?}")))?
        {
            if sample.probe_id == self.probe_id {
                self.model.offer(&sample, monotonic_ns());
                return Ok(Some(*sample));
            }
        }
        Ok(None)
    }

    /// The newest [`ServerStatus`], waiting up to `timeout` if none has
    /// been received yet.
    pub fn status(&mut self, timeout: Duration) -> Result<ServerStatus, StatusError> {
        let until = monotonic_ns() + nanos(timeout);
        loop {
            while let Some(sample) = self
                .status
                .receive()
                .map_err(|e| StatusError::Ipc(format!("{e:?}")))?
            {
                self.last_status = Some(*sample);
            }
            if let Some(s) = self.last_status {
                return Ok(s);
            }
            if monotonic_ns() >= until {
                return Err(StatusError::Timeout(timeout));
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// Waits up to `timeout` for a status published after this call.
    pub fn fresh_status(&mut self, timeout: Duration) -> Result<ServerStatus, StatusError> {
        let since = monotonic_ns();
        let until = since + nanos(timeout);
        loop {
            let s = self.status(Duration::from_nanos(until.saturating_sub(monotonic_ns())))?;
            if s.server_time_ns >= since {
                return Ok(s);
            }
            if monotonic_ns() >= until {
                return Err(StatusError::Timeout(timeout));
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Sends a control request and waits up to `timeout` for the reply.
    pub fn control(
        &mut self,
        request: ControlRequest,
        timeout: Duration,
    ) -> Result<ControlReply, ControlError> {
        let pending = self
            .control
            .send_copy(request)
            .map_err(|e| ControlError::Ipc(format!("{e:?}")))?;
        let until = monotonic_ns() + nanos(timeout);
        loop {
            if let Some(reply) = pending
                .receive()
                .map_err(|e| ControlError::Ipc(format!("{e:?}")))?
            {
                return Ok(*reply.payload());
            }
            if monotonic_ns() >= until {
                return Err(ControlError::Timeout(timeout));
            }
            std::thread::sleep(Duration::from_micros(500));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reply(version: u32, accepted: u32) -> HelloReply {
        HelloReply {
            magic: HELLO_MAGIC,
            protocol_version: version,
            accepted,
            max_probes: 2,
        }
    }

    #[test]
    fn hello_of_another_version_maps_to_incompatible_protocol() {
        assert_eq!(check_hello(&reply(PROTOCOL_VERSION, 1), 1), Ok(()));
        let e = check_hello(&reply(PROTOCOL_VERSION + 1, 0), 0).unwrap_err();
        assert_eq!(
            e,
            ConnectError::IncompatibleProtocol {
                server: PROTOCOL_VERSION + 1,
                client: PROTOCOL_VERSION
            }
        );
        assert_eq!(
            e.to_string(),
            format!(
                "server speaks protocol v{}, this client v{PROTOCOL_VERSION}: use matching builds",
                PROTOCOL_VERSION + 1
            )
        );
        assert_eq!(
            check_hello(&reply(PROTOCOL_VERSION, 0), 5),
            Err(ConnectError::ProbeRefused {
                probe_id: 5,
                max_probes: 2
            })
        );
    }

    #[test]
    fn limits_that_are_not_finite_and_positive_are_refused_before_connecting() {
        let bad = DeviceLimits {
            max_force: 2.0,
            max_force_rate: f64::NAN,
            max_stiffness: 500.0,
            max_damping: 3.0,
        };
        let err = Client::builder()
            .instance(&format!("absent-limits-{}", std::process::id()))
            .device_limits(bad)
            .connect()
            .err()
            .unwrap();
        assert!(
            matches!(&err, ConnectError::InvalidLimits(l) if l.contains("max_force_rate: NaN")),
            "{err}"
        );
    }

    #[test]
    fn connecting_to_an_absent_instance_reports_server_not_found() {
        let name = format!("absent-{}", std::process::id());
        let err = Client::builder()
            .instance(&name)
            .connect_timeout(Duration::from_millis(100))
            .connect()
            .err()
            .unwrap();
        assert_eq!(err, ConnectError::ServerNotFound { instance: name });
    }
}
