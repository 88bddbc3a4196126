//! Real-time scheduling for the haptic thread: SCHED_FIFO when the system
//! grants it. No core pinning: on the 2-vCPU VM it was measured to hurt
//! (a client paced at 1 kHz against a SCHED_FIFO server: round-trip p50
//! 20 µs unpinned, 53-74 µs with both pinned to separate cores).

/// What [`request_realtime`] obtained.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Priority {
    /// SCHED_FIFO at this priority.
    Fifo(i32),
    /// The normal scheduler; the string says why (errno text).
    Normal(String),
}

/// Asks for SCHED_FIFO at `priority` (1-99) for the calling thread and, in
/// either case, sets its timer slack to 1 ns so sleeps wake on time.
pub fn request_realtime(priority: i32) -> Priority {
    sphaptic_proto::clock::tighten_timer_slack();
    match sphaptic_proto::clock::request_fifo(priority) {
        Ok(()) => Priority::Fifo(priority),
        Err(e) => Priority::Normal(e.to_string()),
    }
}
