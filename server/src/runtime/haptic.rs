//! The haptic thread (docs/architecture.md, "Processes and threads"): wakes
//! on each incoming pose, steps that probe's proxy, publishes the answering
//! force tagged with the pose's sequence number. [`HapticCore`] is the
//! per-pose work without any IPC; [`run_haptic`] wraps it in iceoryx2 ports
//! owned by the thread.
//!
//! Inside the loop: no allocation, no locks, no waiting on the solver. The
//! thread waits on the pose event's listener directly rather than through a
//! `WaitSet`: with a single event source the WaitSet adds nothing but a
//! `Vec` allocation per wake-up (iceoryx2 0.10 `wait_and_process_once`).

use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;

use iceoryx2::port::listener::ListenerWaitError;
use iceoryx2::prelude::*;
use nalgebra::Vector3;
use sphaptic_proto::{
    ContactForce, DeviceLimits, ProbePose, builders, force_flags, pose_flags, service,
};

use crate::haptics::contact::ContactModel;
use crate::haptics::device::DeviceProfile;
use crate::haptics::proxy::{HapticsConfig, Proxy};
use crate::runtime::clock::Clock;
use crate::runtime::priority::{Priority, request_realtime};
use crate::runtime::shared::{Counters, ProbeLink, ProbeTarget};
use crate::runtime::validate::Workspace;

/// Nominal device period assumed for a probe's first pose (s).
const FIRST_DT: f64 = 1e-3;
/// Range a per-pose dt is clamped to (s).
const DT_RANGE: (f64, f64) = (1e-5, 1e-2);
/// Cut-off of the finite-difference velocity filter (Hz).
const VELOCITY_CUTOFF_HZ: f64 = 200.0;

/// Per-pose work of the haptic thread, without IPC.
pub struct HapticCore {
    probes: Vec<ProbeState>,
    /// The scene's device profile; each pose's stated limits make it
    /// stricter for that pose's probe.
    profile: DeviceProfile,
    links: Arc<[ProbeLink]>,
    counters: Arc<Counters>,
    workspace: Workspace,
    probe_timeout_ns: u64,
}

struct ProbeState {
    proxy: Proxy,
    model: ContactModel,
    last: Option<LastPose>,
    velocity: Vector3<f64>,
}

#[derive(Clone, Copy)]
struct LastPose {
    server_ns: u64,
    client_ns: u64,
    position: Vector3<f64>,
}

impl HapticCore {
    /// One proxy per link (probe), all built before the loop starts.
    /// A probe silent for `probe_timeout` seconds is released.
    pub fn new(
        haptics: &HapticsConfig,
        profile: DeviceProfile,
        workspace: Workspace,
        probe_timeout: f64,
        links: Arc<[ProbeLink]>,
        counters: Arc<Counters>,
    ) -> Self {
        let probes = links
            .iter()
            .map(|_| ProbeState {
                proxy: Proxy::new(haptics, profile),
                model: ContactModel::default(),
                last: None,
                velocity: Vector3::zeros(),
            })
            .collect();
        Self {
            probes,
            profile,
            links,
            counters,
            workspace,
            probe_timeout_ns: (probe_timeout * 1e9) as u64,
        }
    }

    /// Answers one pose received at server time `now_ns`: validates it,
    /// steps its probe's proxy against the newest contact model and hands
    /// the proxy state to the solver, rendering within the stricter of the
    /// scene's device profile and the limits the pose states
    /// ([`DeviceProfile::stricter`]). A rejected pose gets a zero force
    /// flagged `REJECTED` and leaves the proxy untouched.
    pub fn answer(&mut self, pose: &ProbePose, now_ns: u64) -> ContactForce {
        let mut reply = ContactForce {
            seq: pose.seq,
            server_time_ns: now_ns,
            probe_id: pose.probe_id,
            ..ContactForce::default()
        };
        if self.workspace.check(pose, self.probes.len()).is_err() {
            self.counters.rejected_poses.fetch_add(1, Ordering::Relaxed);
            reply.flags = force_flags::REJECTED;
            return reply;
        }
        let id = pose.probe_id as usize;
        let link = &self.links[id];
        let probe = &mut self.probes[id];
        let now = now_ns as f64 * 1e-9;
        let position = Vector3::from(pose.position);
        let measured = (pose.flags & pose_flags::HAS_VELOCITY != 0)
            .then(|| Vector3::from(pose.linear_velocity));
        let dt = match probe.last {
            None => {
                probe.proxy.reset(position);
                probe.velocity = measured.unwrap_or_else(Vector3::zeros);
                self.counters
                    .connected_probes
                    .fetch_add(1, Ordering::Relaxed);
                FIRST_DT
            }
            Some(last) => {
                let client_dt = pose.client_time_ns.wrapping_sub(last.client_ns) as f64 * 1e-9;
                let server_dt = now_ns.saturating_sub(last.server_ns) as f64 * 1e-9;
                let dt = if client_dt > 0.0 && client_dt < DT_RANGE.1 * 5.0 {
                    client_dt
                } else {
                    server_dt
                }
                .clamp(DT_RANGE.0, DT_RANGE.1);
                probe.velocity = match measured {
                    Some(v) => v,
                    None => {
                        let raw = (position - last.position) / dt;
                        let alpha = 1.0 - (-dt * std::f64::consts::TAU * VELOCITY_CUTOFF_HZ).exp();
                        probe.velocity + alpha * (raw - probe.velocity)
                    }
                };
                dt
            }
        };
        probe
            .proxy
            .limit_to(DeviceLimits::of(pose).map_or(self.profile, |l| self.profile.stricter(&l)));
        if let Some(model) = link.model.take() {
            probe.proxy.set_model(model, now);
            probe.model = model;
        }
        probe.last = Some(LastPose {
            server_ns: now_ns,
            client_ns: pose.client_time_ns,
            position,
        });
        let out = probe.proxy.step(&position, &probe.velocity, now, dt);
        link.target.publish(ProbeTarget {
            position: out.proxy_position,
            velocity: out.proxy_velocity,
            active: true,
            device: position,
        });
        let c = &self.counters;
        let mut flags = 0;
        let set = |flags: &mut u32, bit, on| {
            if on {
                *flags |= bit;
            }
        };
        set(&mut flags, force_flags::IN_CONTACT, out.in_contact);
        set(&mut flags, force_flags::CLAMPED, out.clamped);
        set(&mut flags, force_flags::MODEL_STALE, out.model_stale);
        set(
            &mut flags,
            force_flags::SOLVER_BEHIND,
            c.solver_behind.load(Ordering::Relaxed),
        );
        set(
            &mut flags,
            force_flags::PAUSED,
            c.paused.load(Ordering::Relaxed),
        );
        set(
            &mut flags,
            force_flags::DIVERGED,
            c.diverged.load(Ordering::Relaxed),
        );
        if out.model_stale {
            c.stale_answers.fetch_add(1, Ordering::Relaxed);
        }
        c.poses_answered.fetch_add(1, Ordering::Relaxed);
        reply.flags = flags;
        reply.force = out.force.into();
        reply.proxy_position = out.proxy_position.into();
        reply.observer_energy = out.observer_energy;
        reply.solver_step = probe.model.step;
        reply.sim_time = probe.model.sim_time;
        // The answer's model: what this force becomes as the device moves
        // on, for a client whose next answer is late.
        let (stiffness, damping) = probe.proxy.device_gains();
        reply.device_position = pose.position;
        reply.device_velocity = probe.velocity.into();
        reply.stiffness = row_major(&stiffness);
        reply.damping = row_major(&damping);
        reply.max_force = probe.proxy.profile().max_force;
        reply.model_valid_s = probe.proxy.stale_after();
        reply
    }

    /// Releases every probe whose last pose is older than the probe timeout
    /// at server time `now_ns`: the solver parks it and its next pose starts
    /// afresh.
    pub fn expire(&mut self, now_ns: u64) {
        for (probe, link) in self.probes.iter_mut().zip(self.links.iter()) {
            let Some(last) = probe.last else { continue };
            if now_ns.saturating_sub(last.server_ns) > self.probe_timeout_ns {
                probe.last = None;
                self.counters
                    .connected_probes
                    .fetch_sub(1, Ordering::Relaxed);
                link.target.publish(ProbeTarget {
                    position: last.position,
                    velocity: Vector3::zeros(),
                    active: false,
                    device: last.position,
                });
            }
        }
    }
}

/// A 3×3 matrix as the wire's row-major nine numbers.
fn row_major(m: &nalgebra::Matrix3<f64>) -> [f64; 9] {
    std::array::from_fn(|i| m[(i / 3, i % 3)])
}

/// Haptic thread settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HapticThreadConfig {
    /// After answering, keep polling for the next pose this long before
    /// sleeping on the event (lower latency, burns CPU). Default 0.
    pub spin: Duration,
    /// Spin-before-arrival margin. When non-zero and the poses come in a
    /// regular rhythm (interval deviation below half this margin), the
    /// thread predicts the next pose ([`ArrivalPredictor`]), sleeps on the
    /// clock until this long before it is due and then polls until it lands
    /// (at most twice this long; a miss falls back to event waits), so a
    /// periodic client is answered without the event wake-up latency, for
    /// up to `2·anticipate/period` of a core. Default 0 (off).
    pub anticipate: Duration,
    /// Longest sleep on the pose event before checking for shutdown and
    /// silent probes. Default 20 ms.
    pub wake_timeout: Duration,
    /// SCHED_FIFO priority to ask for; `None` stays on the normal scheduler.
    /// Default `Some(80)`.
    pub realtime_priority: Option<i32>,
}

impl Default for HapticThreadConfig {
    fn default() -> Self {
        Self {
            spin: Duration::ZERO,
            anticipate: Duration::ZERO,
            wake_timeout: Duration::from_millis(20),
            realtime_priority: Some(80),
        }
    }
}

/// Runs the haptic loop on the calling thread until [`Counters::stop`]:
/// creates this thread's node and ports (ipc ports are not `Send`), reports
/// readiness (or the failure) on `ready`, then answers poses.
pub fn run_haptic(
    mut core: HapticCore,
    clock: &dyn Clock,
    iceoryx: &Config,
    instance: &str,
    config: HapticThreadConfig,
    ready: crossbeam::channel::Sender<Result<(), String>>,
) {
    let ports = match HapticPorts::create(iceoryx, instance) {
        Ok(p) => p,
        Err(e) => {
            let _ = ready.send(Err(e));
            return;
        }
    };
    if let Some(priority) = config.realtime_priority {
        match request_realtime(priority) {
            Priority::Fifo(p) => log::info!("haptic thread runs SCHED_FIFO priority {p}"),
            Priority::Normal(why) => log::warn!(
                "haptic thread real-time priority not granted ({why}); running on the \
                 normal scheduler, expect more latency jitter (grant CAP_SYS_NICE or rtprio)"
            ),
        }
    }
    let _ = ready.send(Ok(()));
    let counters = Arc::clone(&core.counters);
    let anticipate = config.anticipate.as_nanos() as u64;
    let mut arrivals = ArrivalPredictor::new(config.wake_timeout.as_nanos() as u64);
    while !counters.stopping() {
        let poll_from = arrivals
            .next_due(anticipate / 2)
            .filter(|_| anticipate > 0)
            .map(|due| due.saturating_sub(anticipate));
        match poll_from {
            // The event wait's timeout is only as fine as the kernel's
            // socket timeout (a scheduler tick), so the predicted wake-up
            // uses the clock's precise sleep.
            Some(from) => clock.sleep_until_ns(from),
            // Wake-ups are only a hint: the subscriber is drained below.
            None => match ports.listener.timed_wait(|_| {}, config.wake_timeout) {
                // A signal ended the wait early: a stopped and continued
                // process (SIGSTOP/SIGCONT, a debugger) gets EINTR from the
                // event socket's timed receive, which is no reason to stop
                // answering.
                Ok(_) | Err(ListenerWaitError::InterruptSignal) => {}
                Err(e) => {
                    log::error!("haptic thread: waiting on the pose event failed ({e}); stopping");
                    break;
                }
            },
        }
        let mut answered = ports.drain(&mut core, clock);
        if let Some(from) = poll_from.filter(|_| !answered) {
            let until = from + 2 * anticipate;
            while !answered && clock.now_ns() < until {
                answered = ports.drain(&mut core, clock);
            }
            if !answered {
                arrivals.missed();
            }
        }
        if answered {
            arrivals.arrived(clock.now_ns());
        }
        if !config.spin.is_zero() {
            let until = clock.now_ns() + config.spin.as_nanos() as u64;
            while clock.now_ns() < until {
                answered |= ports.drain(&mut core, clock);
            }
        }
        if answered {
            // A client that missed this wake-up still polls its subscriber.
            let _ = ports.notifier.notify();
        }
        core.expire(clock.now_ns());
    }
}

/// Predicts when the next pose arrives from the spacing of the recent ones:
/// exponential averages (weight [`ArrivalPredictor::WEIGHT`]) of the
/// intervals between answered wake-ups shorter than `max_gap` and of their
/// deviation from that mean. Several unsynchronised clients make the
/// intervals irregular, and the prediction then stays off.
#[derive(Debug, Clone, Copy)]
struct ArrivalPredictor {
    /// Intervals at least this long (ns) reset the prediction.
    max_gap: u64,
    /// Time of the last answered wake-up (ns).
    last: Option<u64>,
    /// Mean interval and mean absolute deviation from it (ns).
    interval: Option<(f64, f64)>,
}

impl ArrivalPredictor {
    /// Weight of the newest interval in the averages.
    const WEIGHT: f64 = 0.1;

    fn new(max_gap: u64) -> Self {
        Self {
            max_gap,
            last: None,
            interval: None,
        }
    }

    /// A pose was answered at `now` (ns).
    fn arrived(&mut self, now: u64) {
        if let Some(last) = self.last {
            let gap = now.saturating_sub(last) as f64;
            self.interval = (gap < self.max_gap as f64).then(|| match self.interval {
                Some((mean, deviation)) => (
                    mean + Self::WEIGHT * (gap - mean),
                    deviation + Self::WEIGHT * ((gap - mean).abs() - deviation),
                ),
                // The first interval is trusted only once later ones confirm it.
                None => (gap, 0.25 * gap),
            });
        }
        self.last = Some(now);
    }

    /// No pose came while polling: stop predicting until two poses arrive
    /// again and the interval deviation has decayed back below tolerance
    /// (from a quarter of the mean interval: about fifteen regular poses).
    fn missed(&mut self) {
        self.last = None;
        if let Some((mean, deviation)) = self.interval {
            self.interval = Some((mean, deviation.max(0.25 * mean)));
        }
    }

    /// When the next pose is expected (ns), if the rhythm is known and its
    /// intervals deviate less than `tolerance` (ns) on average.
    fn next_due(&self, tolerance: u64) -> Option<u64> {
        let (last, (mean, deviation)) = (self.last?, self.interval?);
        (deviation < tolerance as f64).then(|| last + mean as u64)
    }
}

/// The haptic thread's iceoryx2 node and ports.
struct HapticPorts {
    _node: Node<ipc::Service>,
    poses: iceoryx2::port::subscriber::Subscriber<ipc::Service, ProbePose, ()>,
    listener: iceoryx2::port::listener::Listener<ipc::Service>,
    forces: iceoryx2::port::publisher::Publisher<ipc::Service, ContactForce, ()>,
    notifier: iceoryx2::port::notifier::Notifier<ipc::Service>,
}

impl HapticPorts {
    fn create(iceoryx: &Config, instance: &str) -> Result<Self, String> {
        let name = NodeName::new(&format!("sphaptic-{instance}-haptic"))
            .map_err(|e| format!("node name: {e:?}"))?;
        let node = NodeBuilder::new()
            .name(&name)
            .config(iceoryx)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| format!("haptic node: {e:?}"))?;
        let err = |what: &str, e: &dyn std::fmt::Debug| format!("{what}: {e:?}");
        let pose = builders::pose(&node, instance)
            .map_err(|e| err("pose service name", &e))?
            .open_or_create()
            .map_err(|e| err("pose service", &e))?;
        let pose_event = builders::wakeup(&node, instance, service::POSE)
            .map_err(|e| err("pose event name", &e))?
            .open_or_create()
            .map_err(|e| err("pose event", &e))?;
        let force = builders::force(&node, instance)
            .map_err(|e| err("force service name", &e))?
            .open_or_create()
            .map_err(|e| err("force service", &e))?;
        let force_event = builders::wakeup(&node, instance, service::FORCE)
            .map_err(|e| err("force event name", &e))?
            .open_or_create()
            .map_err(|e| err("force event", &e))?;
        Ok(Self {
            poses: pose
                .subscriber_builder()
                .create()
                .map_err(|e| err("pose subscriber", &e))?,
            listener: pose_event
                .listener_builder()
                .create()
                .map_err(|e| err("pose listener", &e))?,
            forces: force
                .publisher_builder()
                .create()
                .map_err(|e| err("force publisher", &e))?,
            notifier: force_event
                .notifier_builder()
                .create()
                .map_err(|e| err("force notifier", &e))?,
            _node: node,
        })
    }

    /// Answers every pose waiting in the subscriber; true if there was any.
    fn drain(&self, core: &mut HapticCore, clock: &dyn Clock) -> bool {
        let mut any = false;
        while let Ok(Some(sample)) = self.poses.receive() {
            let pose = *sample;
            drop(sample);
            let force = core.answer(&pose, clock.now_ns());
            if self.forces.send_copy(force).is_err() {
                core.counters
                    .unpublished_forces
                    .fetch_add(1, Ordering::Relaxed);
            }
            core.counters
                .time_answer(pose.client_time_ns, clock.now_ns());
            any = true;
        }
        any
    }
}

#[cfg(test)]
mod tests {
    use super::ArrivalPredictor;

    #[test]
    fn arrival_predictor_learns_a_periodic_client_and_forgets_it() {
        let tolerance = 75_000;
        let mut p = ArrivalPredictor::new(20_000_000);
        assert_eq!(p.next_due(tolerance), None);
        p.arrived(1_000_000);
        assert_eq!(p.next_due(tolerance), None, "one arrival gives no rhythm");
        // A 1 kHz client with ±20 µs jitter.
        for k in 2..200u64 {
            let jitter = if k % 2 == 0 { 20_000 } else { 0 };
            p.arrived(k * 1_000_000 + jitter);
        }
        let due = p.next_due(tolerance).unwrap();
        let expected = 199 * 1_000_000 + 1_000_000;
        assert!(
            due.abs_diff(expected) < 25_000,
            "due {due}, expected {expected}"
        );
        p.missed();
        assert_eq!(p.next_due(tolerance), None);
        // Re-learnt from regular poses after the miss.
        for k in 0..40u64 {
            p.arrived(250_000_000 + k * 1_000_000);
        }
        assert!(p.next_due(tolerance).is_some());
        p.arrived(300_000_000);
        p.arrived(400_000_000);
        assert_eq!(p.next_due(tolerance), None, "a 100 ms gap is no rhythm");
    }

    #[test]
    fn arrival_predictor_stays_off_for_two_unsynchronised_clients() {
        let mut p = ArrivalPredictor::new(20_000_000);
        // Two 1 kHz clients, 300 µs apart: intervals 300 and 700 µs.
        for k in 0..200u64 {
            p.arrived(k * 1_000_000);
            p.arrived(k * 1_000_000 + 300_000);
        }
        assert_eq!(p.next_due(75_000), None);
    }
}
