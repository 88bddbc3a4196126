//! The client's clock: `CLOCK_MONOTONIC`, the same clock the server stamps
//! its answers with.

use std::time::Duration;

pub use sphaptic_proto::clock::{monotonic_ns, request_fifo, sleep_until_ns, tighten_timer_slack};

/// `d` in nanoseconds, saturating.
pub(crate) fn nanos(d: Duration) -> u64 {
    u64::try_from(d.as_nanos()).unwrap_or(u64::MAX)
}
