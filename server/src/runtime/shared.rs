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
}

/// The two hand-off slots of one probe.
#[derive(Debug, Default)]
pub struct ProbeLink {
    /// Haptic → solver: newest proxy state.
    pub target: Latest<ProbeTarget>,
    /// Solver → haptic: newest contact model.
    pub model: Latest<ContactModel>,
}
