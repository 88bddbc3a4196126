//! Real-time scheduling for the haptic thread: SCHED_FIFO when the system
//! grants it. No core pinning: on the 2-vCPU VM it was measured to hurt
//! (../shared/reference/iceoryx2-notes.md, "Latency").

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
    // SAFETY: prctl(PR_SET_TIMERSLACK) takes an integer argument only.
    unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong) };
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: `param` is a valid sched_param; pthread_self is this thread.
    let rc = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
    if rc == 0 {
        Priority::Fifo(priority)
    } else {
        Priority::Normal(std::io::Error::from_raw_os_error(rc).to_string())
    }
}
