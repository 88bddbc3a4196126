//! State shared between the daemon's threads: lock-free counters and flags,
//! and the per-probe hand-off slots.

use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};

use nalgebra::Vector3;

use crate::haptics::contact::ContactModel;
use crate::runtime::handoff::Latest;

/// Counters and flags every thread may read; each is written by one thread.
#[derive(Debug, Default)]
pub struct Counters {
    /// Poses answered (haptic thread).
    pub poses_answered: AtomicU64,
    /// Poses rejected by validation (haptic thread).
    pub rejected_poses: AtomicU64,
    /// Answers flagged `MODEL_STALE` (haptic thread).
    pub stale_answers: AtomicU64,
    /// Forces the force publisher could not send (haptic thread, which
    /// counts them instead of printing inside its real-time loop; the
    /// daemon thread logs the count when it grows).
    pub unpublished_forces: AtomicU64,
    /// Answers whose latency was measured (haptic thread): those whose pose
    /// carried a `client_time_ns` less than a second old.
    pub answers_timed: AtomicU64,
    /// Sum of the measured answer latencies, from the pose's
    /// `client_time_ns` to the force's publication (ns) (haptic thread).
    pub answer_latency_sum_ns: AtomicU64,
    /// Largest answer latency since the view thread last took it (ns):
    /// raised by the haptic thread, taken (swapped to zero) by the view
    /// thread.
    pub answer_latency_max_ns: AtomicU64,
    /// Hello requests refused for another protocol version (daemon thread).
    pub version_mismatches: AtomicU64,
    /// Probes that sent a pose within the probe timeout (haptic thread).
    pub connected_probes: AtomicU32,
    /// Solver steps taken (solver thread).
    pub solver_steps: AtomicU64,
    /// Simulated time as `f64::to_bits` (solver thread).
    sim_time_bits: AtomicU64,
    /// The solver cannot keep sim time on wall time (solver thread).
    pub solver_behind: AtomicBool,
    /// The simulation is paused (solver thread).
    pub paused: AtomicBool,
    /// The simulation diverged and is stopped until a reset (solver thread).
    pub diverged: AtomicBool,
    /// Every thread ends its loop when set (daemon thread).
    pub stop: AtomicBool,
}

impl Counters {
    /// Simulated time (s).
    pub fn sim_time(&self) -> f64 {
        f64::from_bits(self.sim_time_bits.load(Ordering::Relaxed))
    }

    /// Records the simulated time (s).
    pub fn set_sim_time(&self, t: f64) {
        self.sim_time_bits.store(t.to_bits(), Ordering::Relaxed);
    }

    /// Records the latency of an answer to a pose sent at `client_ns` and
    /// published at `now_ns` (both monotonic); a pose without a plausible
    /// send time (zero, in the future, older than a second) is not timed.
    pub fn time_answer(&self, client_ns: u64, now_ns: u64) {
        let latency = now_ns.wrapping_sub(client_ns);
        if client_ns == 0 || latency >= 1_000_000_000 {
            return;
        }
        self.answers_timed.fetch_add(1, Ordering::Relaxed);
        self.answer_latency_sum_ns
            .fetch_add(latency, Ordering::Relaxed);
        self.answer_latency_max_ns
            .fetch_max(latency, Ordering::Relaxed);
    }

    /// Whether threads should end.
    pub fn stopping(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }
}

/// Where the haptic thread wants a probe: the proxy's state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProbeTarget {
    /// Proxy position (m).
    pub position: Vector3<f64>,
    /// Proxy velocity (m/s).
    pub velocity: Vector3<f64>,
    /// False once the probe's client went silent: park the probe.
    pub active: bool,
    /// The device position of the newest pose (m), for the view.
    pub device: Vector3<f64>,
}

/// The two hand-off slots of one probe.
#[derive(Debug, Default)]
pub struct ProbeLink {
    /// Haptic → solver: newest proxy state.
    pub target: Latest<ProbeTarget>,
    /// Solver → haptic: newest contact model.
    pub model: Latest<ContactModel>,
}
