//! `sphaptic-bridge`: a server instance's services carried over Zenoh, so a
//! device on another host than the server talks to it through its own
//! local iceoryx2 services, unchanged (`docs/architecture.md`, "The Zenoh
//! bridge").
//!
//! On the server's host, [`serve_side`] opens the instance's services as a
//! client does and forwards them to Zenoh key expressions of the same names
//! (`sphaptic/<instance>/pose`, `force`, `status`, `hello`, `control`); on
//! the device's host, [`device_side`] offers the same services again as
//! local iceoryx2 services and forwards them to Zenoh. Each sample is one
//! wire struct's bytes with its type name attached ([`wire::Wire`]);
//! `hello` and `control` become Zenoh queries. Every queue is bounded: the
//! local subscribers' buffers drop their oldest sample when full (a flood
//! after a stall reaches the clients as its newest samples only) and
//! Zenoh's transmit queue drops a sample rather than block.

pub mod wire;

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

use anyhow::{Context, anyhow};
use iceoryx2::port::client::Client as RequestClient;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::server::Server;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use sphaptic_client::time::monotonic_ns;
use sphaptic_proto::{ControlReply, ControlRequest, HelloReply, HelloRequest, builders, service};
use zenoh::handlers::FifoChannelHandler;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::query::{Query, Queryable, Reply};
use zenoh::sample::Sample;
use zenoh::{Session, Wait};

use wire::Wire;

/// The iceoryx2 service type of the bridge's ports: `ipc` made thread-safe
/// (the same shared memory, so local clients of plain `ipc` see them), so
/// Zenoh's receiving thread can publish directly.
type Ipc = iceoryx2::service::ipc_threadsafe::Service;

/// Longest a forwarding thread sleeps before it checks the stop flag again.
const WAKE: Duration = Duration::from_millis(20);
/// Interval between attempts to open a server's services that do not exist yet.
const RETRY: Duration = Duration::from_millis(200);
/// How long a `hello` may take across the bridge: the Rust SDK's connect timeout.
pub const HELLO_TIMEOUT: Duration = Duration::from_secs(2);
/// How long a `control` request may take across the bridge: the server's
/// own 2 s (`docs/protocol.md`, "Timeouts") and a margin for the network.
pub const CONTROL_TIMEOUT: Duration = Duration::from_millis(2500);

/// How this end reaches the other: the server's side listens, the device's
/// side connects (and reconnects after a loss).
#[derive(Debug, Clone)]
pub enum Endpoint {
    /// Listen on this Zenoh endpoint (`tcp/ADDR:PORT`).
    Listen(String),
    /// Connect to this Zenoh endpoint, retrying every 0.1 s to 1 s while it is unreachable.
    Connect(String),
}

/// A Zenoh peer session on exactly `endpoint`: peer mode, no multicast or
/// gossip scouting (the network is closed), no other listener, a 1 s link
/// lease so a silent link is declared lost within a second.
pub fn open_session(endpoint: &Endpoint) -> anyhow::Result<Session> {
    let mut config = zenoh::Config::default();
    let (listen, connect) = match endpoint {
        Endpoint::Listen(e) => (format!("[{e:?}]"), "[]".to_owned()),
        Endpoint::Connect(e) => ("[]".to_owned(), format!("[{e:?}]")),
    };
    for (key, value) in [
        ("mode", r#""peer""#),
        ("scouting/multicast/enabled", "false"),
        ("scouting/gossip/enabled", "false"),
        ("listen/endpoints", &listen),
        ("connect/endpoints", &connect),
        // No global connect timeout (-1) and no exit on failure: the
        // connector retries in the background from the start, also when
        // the far side is not up yet (a zero timeout tries only once).
        ("connect/timeout_ms", "-1"),
        ("connect/exit_on_failure", "false"),
        (
            "connect/retry",
            "{ period_init_ms: 100, period_max_ms: 1000, period_increase_factor: 2 }",
        ),
        ("transport/link/tx/lease", "1000"),
        ("transport/link/tx/keep_alive", "4"),
    ] {
        config
            .insert_json5(key, value)
            .map_err(|e| anyhow!("zenoh config {key} = {value}: {e}"))?;
    }
    zenoh::open(config)
        .wait()
        .map_err(|e| anyhow!("opening the Zenoh session on {endpoint:?}: {e}"))
}

/// An iceoryx2 node of `prefix` that leaves SIGINT and SIGTERM to the bridge.
fn node(prefix: Option<&str>) -> anyhow::Result<Node<Ipc>> {
    let config = builders::iceoryx_config(prefix)?;
    NodeBuilder::new()
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Ipc>()
        .map_err(|e| anyhow!("iceoryx2 node: {e:?}"))
}

/// The stop flag was set while a thread waited for the server's services:
/// a clean end, not a failure ([`stop_on_error`]).
#[derive(Debug)]
struct Stopped;

impl std::fmt::Display for Stopped {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("stopped while waiting for the server's services")
    }
}

impl std::error::Error for Stopped {}

/// Opens the server's service `what` with `open` (a service builder's
/// `open()`), every [`RETRY`] until the server has created it; the first
/// failure is logged. [`Stopped`] once `stop` is set.
fn retry<T, E: std::fmt::Debug>(
    what: &str,
    stop: &AtomicBool,
    mut open: impl FnMut() -> anyhow::Result<Result<T, E>>,
) -> anyhow::Result<T> {
    let mut logged = false;
    while !stop.load(Ordering::Acquire) {
        match open()? {
            Ok(v) => {
                if logged {
                    log::info!("{what}: open");
                }
                return Ok(v);
            }
            Err(e) => {
                if !logged {
                    log::info!("{what}: not there yet ({e:?}); retrying");
                    logged = true;
                }
                std::thread::sleep(RETRY);
            }
        }
    }
    Err(Stopped.into())
}

fn ipc_err(what: &str) -> impl FnOnce(&dyn std::fmt::Debug) -> anyhow::Error + '_ {
    move |e| anyhow!("{what}: {e:?}")
}

/// A Zenoh publisher for samples of a servo-loop service: real-time
/// priority, sent at once (express, no batching), dropped rather than
/// blocking when the link's queue is full.
fn zenoh_publisher<'a>(
    session: &'a Session,
    key: &str,
) -> anyhow::Result<zenoh::pubsub::Publisher<'a>> {
    session
        .declare_publisher(key.to_owned())
        .priority(Priority::RealTime)
        .express(true)
        .congestion_control(CongestionControl::Drop)
        .wait()
        .map_err(|e| anyhow!("Zenoh publisher {key}: {e}"))
}

/// iceoryx2 → Zenoh until `stop`: after each wake-up (the `wake` listener's
/// event, or [`WAKE`] without one) every waiting sample of `subscriber` is
/// put on `publisher` with its type name attached.
fn local_to_zenoh<T: Wire>(
    subscriber: &Subscriber<Ipc, T, ()>,
    wake: Option<&Listener<Ipc>>,
    publisher: &zenoh::pubsub::Publisher<'_>,
    stop: &AtomicBool,
) {
    while !stop.load(Ordering::Acquire) {
        match wake {
            Some(listener) => {
                let _ = listener.timed_wait(|_| {}, WAKE);
            }
            None => std::thread::sleep(WAKE),
        }
        while let Ok(Some(sample)) = subscriber.receive() {
            if let Err(e) = publisher
                .put(sample.payload().as_bytes())
                .attachment(T::wire_name())
                .wait()
            {
                log::warn!("{}: Zenoh put failed: {e}", publisher.key_expr());
            }
        }
    }
}

/// Zenoh → iceoryx2: declares a subscriber on `key` whose callback (on
/// Zenoh's receiving thread, no hand-over to another) publishes each sample
/// whose type name and size are `T`'s on `publisher` and notifies
/// `notifier`, if any. Samples of another type are dropped and logged. The
/// forwarding lasts as long as the returned subscriber; the only queue is
/// the local subscribers' buffer, which drops its oldest sample when full.
fn zenoh_to_local<T: Wire>(
    session: &Session,
    key: &str,
    publisher: Publisher<Ipc, T, ()>,
    notifier: Option<Notifier<Ipc>>,
) -> anyhow::Result<zenoh::pubsub::Subscriber<()>> {
    let refused = AtomicU64::new(0);
    session
        .declare_subscriber(key.to_owned())
        .callback(move |sample: Sample| {
            let name = sample.attachment().map(|a| a.to_bytes().into_owned());
            match T::from_wire(
                name.as_deref().unwrap_or_default(),
                &sample.payload().to_bytes(),
            ) {
                Some(value) => {
                    let _ = publisher.send_copy(value);
                    if let Some(notifier) = &notifier {
                        let _ = notifier.notify();
                    }
                }
                None => {
                    let n = refused.fetch_add(1, Ordering::Relaxed) + 1;
                    if n.is_power_of_two() {
                        log::warn!(
                            "{}: {n} sample(s) refused: not {} of {} bytes (another protocol version?)",
                            sample.key_expr(),
                            T::wire_name(),
                            size_of::<T>()
                        );
                    }
                }
            }
        })
        .wait()
        .map_err(|e| anyhow!("Zenoh subscriber {key}: {e}"))
}

/// Holds `forwarding` until `stop` is set.
fn hold_until<F>(stop: &AtomicBool, forwarding: F) {
    while !stop.load(Ordering::Acquire) {
        std::thread::sleep(WAKE);
    }
    drop(forwarding);
}

/// The server's side of one request-response service: each Zenoh query is
/// sent to the server as a request, and the server's response, if it comes
/// within `timeout`, is the query's reply.
struct QueryToRequest<Req: Wire, Resp: Wire> {
    queryable: Queryable<FifoChannelHandler<Query>>,
    client: RequestClient<Ipc, Req, (), Resp, ()>,
    #[allow(clippy::type_complexity)]
    pending: Vec<(
        Query,
        iceoryx2::pending_response::PendingResponse<Ipc, Req, (), Resp, ()>,
        u64,
    )>,
    timeout: Duration,
}

impl<Req: Wire, Resp: Wire> QueryToRequest<Req, Resp> {
    /// Takes the new queries, replies to those whose response came, and
    /// forgets those past their timeout (their asker's query times out).
    fn poll(&mut self) {
        while let Ok(Some(query)) = self.queryable.try_recv() {
            let request = query
                .payload()
                .zip(query.attachment())
                .and_then(|(p, a)| Req::from_wire(&a.to_bytes(), &p.to_bytes()));
            let Some(request) = request else {
                log::warn!(
                    "{}: query refused: not {} (another protocol version?)",
                    query.key_expr(),
                    Req::wire_name()
                );
                continue;
            };
            match self.client.send_copy(request) {
                Ok(pending) => self.pending.push((
                    query,
                    pending,
                    monotonic_ns() + self.timeout.as_nanos() as u64,
                )),
                Err(e) => log::warn!("{}: request not sent: {e:?}", query.key_expr()),
            }
        }
        let now = monotonic_ns();
        self.pending
            .retain(|(query, pending, deadline)| match pending.receive() {
                Ok(Some(response)) => {
                    let _ = query
                        .reply(query.key_expr().clone(), response.payload().as_bytes())
                        .attachment(Resp::wire_name())
                        .wait();
                    false
                }
                Ok(None) => now < *deadline,
                Err(_) => false,
            });
    }
}

/// The device's side of one request-response service: each local request
/// becomes a Zenoh query with `timeout`; its first reply of the right type
/// is the response. No reply (no server, link down) means no response, and
/// the client times out as it would locally.
struct RequestToQuery<Req: Wire, Resp: Wire> {
    server: Server<Ipc, Req, (), Resp, ()>,
    key: String,
    #[allow(clippy::type_complexity)]
    pending: Vec<(
        iceoryx2::active_request::ActiveRequest<Ipc, Req, (), Resp, ()>,
        FifoChannelHandler<Reply>,
    )>,
    timeout: Duration,
}

impl<Req: Wire, Resp: Wire> RequestToQuery<Req, Resp> {
    /// Sends the new requests as queries and answers those whose reply came.
    fn poll(&mut self, session: &Session) {
        while let Ok(Some(active)) = self.server.receive() {
            let request = *active.payload();
            match session
                .get(self.key.as_str())
                .payload(request.as_bytes())
                .attachment(Req::wire_name())
                .timeout(self.timeout)
                .wait()
            {
                Ok(replies) => self.pending.push((active, replies)),
                Err(e) => log::warn!("{}: query not sent: {e}", self.key),
            }
        }
        self.pending
            .retain(|(active, replies)| match replies.try_recv() {
                Ok(Some(reply)) => {
                    let response = reply.result().ok().and_then(|sample| {
                        let name = sample.attachment().map(|a| a.to_bytes().into_owned());
                        Resp::from_wire(
                            name.as_deref().unwrap_or_default(),
                            &sample.payload().to_bytes(),
                        )
                    });
                    match response {
                        Some(response) => {
                            let _ = active.send_copy(response);
                            false
                        }
                        None => true,
                    }
                }
                Ok(None) => true,
                Err(_) => false,
            });
    }
}

/// Interval of the request-response threads' polls (the server's own main
/// thread answers after 2 ms waits).
const REQUEST_POLL: Duration = Duration::from_millis(1);

/// The Zenoh key of `svc` of `instance`: the iceoryx2 service name.
pub fn key(instance: &str, svc: &str) -> String {
    service::name(instance, svc)
}

/// Where the server's side bridges: the server's instance and iceoryx2
/// prefix on this host.
#[derive(Debug, Clone)]
pub struct Local {
    /// The instance (`sphaptic/<instance>/...`, locally and on Zenoh).
    pub instance: String,
    /// The iceoryx2 prefix (`None`: iceoryx2's default).
    pub prefix: Option<String>,
}

/// The server's side until `stop`: opens `local`'s services as a client
/// would (waiting for the server to create them), and forwards poses from
/// Zenoh to the server, forces and status from the server to Zenoh, and
/// hello and control queries to the server's request-response services.
/// Four threads: poses in, forces out, status out, requests.
pub fn serve_side(session: &Session, local: &Local, stop: &AtomicBool) -> anyhow::Result<()> {
    let instance = local.instance.as_str();
    service::validate_instance(instance)?;
    let prefix = local.prefix.as_deref();
    std::thread::scope(|scope| -> anyhow::Result<()> {
        let poses = scope.spawn(|| {
            stop_on_error(stop, || {
                let node = node(prefix)?;
                let pose = retry("pose service", stop, || {
                    Ok(builders::pose(&node, instance)?.open())
                })?;
                let event = retry("pose event", stop, || {
                    Ok(builders::wakeup(&node, instance, service::POSE)?.open())
                })?;
                let publisher = pose
                    .publisher_builder()
                    .create()
                    .map_err(|e| ipc_err("pose publisher")(&e))?;
                let notifier = event
                    .notifier_builder()
                    .create()
                    .map_err(|e| ipc_err("pose notifier")(&e))?;
                hold_until(
                    stop,
                    zenoh_to_local(
                        session,
                        &key(instance, service::POSE),
                        publisher,
                        Some(notifier),
                    )?,
                );
                Ok(())
            })
        });
        let forces = scope.spawn(|| {
            stop_on_error(stop, || {
                let node = node(prefix)?;
                let outgoing = zenoh_publisher(session, &key(instance, service::FORCE))?;
                let force = retry("force service", stop, || {
                    Ok(builders::force(&node, instance)?.open())
                })?;
                let event = retry("force event", stop, || {
                    Ok(builders::wakeup(&node, instance, service::FORCE)?.open())
                })?;
                let subscriber = force
                    .subscriber_builder()
                    .create()
                    .map_err(|e| ipc_err("force subscriber")(&e))?;
                let listener = event
                    .listener_builder()
                    .create()
                    .map_err(|e| ipc_err("force listener")(&e))?;
                local_to_zenoh(&subscriber, Some(&listener), &outgoing, stop);
                Ok(())
            })
        });
        let status = scope.spawn(|| {
            stop_on_error(stop, || {
                let node = node(prefix)?;
                let outgoing = zenoh_publisher(session, &key(instance, service::STATUS))?;
                let status = retry("status service", stop, || {
                    Ok(builders::status(&node, instance)?.open())
                })?;
                let subscriber = status
                    .subscriber_builder()
                    .create()
                    .map_err(|e| ipc_err("status subscriber")(&e))?;
                local_to_zenoh(&subscriber, None, &outgoing, stop);
                Ok(())
            })
        });
        let requests = scope.spawn(|| {
            stop_on_error(stop, || {
                let node = node(prefix)?;
                let queryable = |svc: &str| {
                    session
                        .declare_queryable(key(instance, svc))
                        .wait()
                        .map_err(|e| anyhow!("Zenoh queryable {svc}: {e}"))
                };
                let (hello_q, control_q) =
                    (queryable(service::HELLO)?, queryable(service::CONTROL)?);
                let hello = retry("hello service", stop, || {
                    Ok(builders::hello(&node, instance)?.open())
                })?;
                let control = retry("control service", stop, || {
                    Ok(builders::control(&node, instance)?.open())
                })?;
                let mut hello = QueryToRequest::<HelloRequest, HelloReply> {
                    queryable: hello_q,
                    client: hello
                        .client_builder()
                        .create()
                        .map_err(|e| ipc_err("hello client")(&e))?,
                    pending: Vec::new(),
                    timeout: HELLO_TIMEOUT,
                };
                let mut control = QueryToRequest::<ControlRequest, ControlReply> {
                    queryable: control_q,
                    client: control
                        .client_builder()
                        .create()
                        .map_err(|e| ipc_err("control client")(&e))?,
                    pending: Vec::new(),
                    timeout: CONTROL_TIMEOUT,
                };
                while !stop.load(Ordering::Acquire) {
                    hello.poll();
                    control.poll();
                    std::thread::sleep(REQUEST_POLL);
                }
                Ok(())
            })
        });
        join_all(stop, [poses, forces, status, requests])
    })
}

/// The device's side until `stop`: creates `local`'s services (as a server
/// would, so local clients connect to it) and forwards poses to Zenoh,
/// forces and status from Zenoh, and hello and control requests as Zenoh
/// queries to `remote_instance`. Four threads: poses out, forces in, status
/// in, requests.
pub fn device_side(
    session: &Session,
    remote_instance: &str,
    local: &Local,
    stop: &AtomicBool,
) -> anyhow::Result<()> {
    service::validate_instance(remote_instance)?;
    let instance = local.instance.as_str();
    service::validate_instance(instance)?;
    let prefix = local.prefix.as_deref();
    std::thread::scope(|scope| -> anyhow::Result<()> {
        let poses = scope.spawn(|| {
            stop_on_error(stop, || {
                let node = node(prefix)?;
                let outgoing = zenoh_publisher(session, &key(remote_instance, service::POSE))?;
                let subscriber = builders::pose(&node, instance)?
                    .open_or_create()
                    .map_err(|e| ipc_err("pose service")(&e))?
                    .subscriber_builder()
                    .create()
                    .map_err(|e| ipc_err("pose subscriber")(&e))?;
                let listener = builders::wakeup(&node, instance, service::POSE)?
                    .open_or_create()
                    .map_err(|e| ipc_err("pose event")(&e))?
                    .listener_builder()
                    .create()
                    .map_err(|e| ipc_err("pose listener")(&e))?;
                local_to_zenoh(&subscriber, Some(&listener), &outgoing, stop);
                Ok(())
            })
        });
        let forces = scope.spawn(|| {
            stop_on_error(stop, || {
                let node = node(prefix)?;
                let publisher = builders::force(&node, instance)?
                    .open_or_create()
                    .map_err(|e| ipc_err("force service")(&e))?
                    .publisher_builder()
                    .create()
                    .map_err(|e| ipc_err("force publisher")(&e))?;
                let notifier = builders::wakeup(&node, instance, service::FORCE)?
                    .open_or_create()
                    .map_err(|e| ipc_err("force event")(&e))?
                    .notifier_builder()
                    .create()
                    .map_err(|e| ipc_err("force notifier")(&e))?;
                hold_until(
                    stop,
                    zenoh_to_local(
                        session,
                        &key(remote_instance, service::FORCE),
                        publisher,
                        Some(notifier),
                    )?,
                );
                Ok(())
            })
        });
        let status = scope.spawn(|| {
            stop_on_error(stop, || {
                let node = node(prefix)?;
                let publisher = builders::status(&node, instance)?
                    .open_or_create()
                    .map_err(|e| ipc_err("status service")(&e))?
                    .publisher_builder()
                    .create()
                    .map_err(|e| ipc_err("status publisher")(&e))?;
                hold_until(
                    stop,
                    zenoh_to_local(
                        session,
                        &key(remote_instance, service::STATUS),
                        publisher,
                        None,
                    )?,
                );
                Ok(())
            })
        });
        let requests = scope.spawn(|| {
            stop_on_error(stop, || {
                let node = node(prefix)?;
                let mut hello = RequestToQuery::<HelloRequest, HelloReply> {
                    server: builders::hello(&node, instance)?
                        .open_or_create()
                        .map_err(|e| ipc_err("hello service")(&e))?
                        .server_builder()
                        .create()
                        .map_err(|e| ipc_err("hello server")(&e))?,
                    key: key(remote_instance, service::HELLO),
                    pending: Vec::new(),
                    timeout: HELLO_TIMEOUT,
                };
                let mut control = RequestToQuery::<ControlRequest, ControlReply> {
                    server: builders::control(&node, instance)?
                        .open_or_create()
                        .map_err(|e| ipc_err("control service")(&e))?
                        .server_builder()
                        .create()
                        .map_err(|e| ipc_err("control server")(&e))?,
                    key: key(remote_instance, service::CONTROL),
                    pending: Vec::new(),
                    timeout: CONTROL_TIMEOUT,
                };
                while !stop.load(Ordering::Acquire) {
                    hello.poll(session);
                    control.poll(session);
                    std::thread::sleep(REQUEST_POLL);
                }
                Ok(())
            })
        });
        join_all(stop, [poses, forces, status, requests])
    })
}

/// Runs one bridge thread's `body`; if it fails, sets `stop` so that the
/// other threads end too.
fn stop_on_error(
    stop: &AtomicBool,
    body: impl FnOnce() -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    match body() {
        Err(e) if e.is::<Stopped>() => Ok(()),
        Err(e) => {
            stop.store(true, Ordering::Release);
            Err(e)
        }
        ok => ok,
    }
}

/// Joins the threads; the first error, if any.
fn join_all<const N: usize>(
    stop: &AtomicBool,
    threads: [std::thread::ScopedJoinHandle<'_, anyhow::Result<()>>; N],
) -> anyhow::Result<()> {
    let mut first = Ok(());
    for thread in threads {
        let outcome = thread.join().unwrap_or_else(|_| {
            stop.store(true, Ordering::Release);
            Err(anyhow!("a bridge thread panicked"))
        });
        if first.is_ok() {
            first = outcome;
        }
    }
    first.context("bridge")
}
