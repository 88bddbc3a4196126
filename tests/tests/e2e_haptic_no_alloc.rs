//! The haptic thread's per-pose work allocates nothing: a counting global
//! allocator watches `HapticCore::answer` and `expire` over a thousand poses
//! while a "solver" keeps handing over contact models.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use nalgebra::{Matrix3, Vector3};
use sphaptic_proto::ProbePose;
use sphaptic_server::haptics::contact::ContactModel;
use sphaptic_server::haptics::proxy::HapticsConfig;
use sphaptic_server::runtime::Workspace;
use sphaptic_server::runtime::haptic::HapticCore;
use sphaptic_server::runtime::shared::{Counters, ProbeLink};

/// Counts allocations made while the current thread is watched.
struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);
thread_local! {
    static WATCHED: Cell<bool> = const { Cell::new(false) };
}

// SAFETY: defers to the system allocator; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if WATCHED.with(Cell::get) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn answering_poses_allocates_nothing() {
    let config = HapticsConfig::default();
    let links: Arc<[ProbeLink]> = (0..2).map(|_| ProbeLink::default()).collect();
    let counters = Arc::new(Counters::default());
    let mut core = HapticCore::new(
        &config,
        config.profile().unwrap(),
        Workspace::default(),
        0.5,
        links.clone(),
        counters.clone(),
    );
    let model = |step: u64| ContactModel {
        f0: Vector3::new(0.0, 0.0, 1.0),
        k: Matrix3::identity() * 300.0,
        b: Matrix3::identity(),
        step,
        in_contact: true,
        ..ContactModel::default()
    };
    let pose = |seq: u64, probe: u32| ProbePose {
        seq,
        client_time_ns: seq * 1_000_000,
        probe_id: probe,
        position: [0.0, 0.0, -0.001 * (seq % 7) as f64],
        ..ProbePose::default()
    };
    // Warm-up outside the watch (first pose of each probe, lazy statics).
    for seq in 1..10 {
        core.answer(&pose(seq, 0), seq * 1_000_000);
    }
    WATCHED.with(|w| w.set(true));
    for seq in 10..1010 {
        links[0].model.publish(model(seq));
        let f = core.answer(&pose(seq, (seq % 2) as u32), seq * 1_000_000);
        assert!(f.force.iter().all(|c| c.is_finite()));
        let mut bad = pose(seq, 0);
        bad.position[0] = f64::NAN;
        core.answer(&bad, seq * 1_000_000);
        core.expire(seq * 1_000_000);
    }
    WATCHED.with(|w| w.set(false));
    assert_eq!(ALLOCATIONS.load(Ordering::Relaxed), 0);
    assert_eq!(counters.rejected_poses.load(Ordering::Relaxed), 1000);
}
