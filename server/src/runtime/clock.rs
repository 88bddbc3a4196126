//! Time for the haptic and solver loops, injected so tests can drive them
//! tick by tick on a [`MockClock`].

use std::sync::atomic::{AtomicU64, Ordering};

/// A monotonic time source the loops read and sleep on.
pub trait Clock: Send + Sync {
    /// Nanoseconds since an arbitrary fixed origin, never decreasing.
    fn now_ns(&self) -> u64;
    /// Blocks until [`Clock::now_ns`] reaches `deadline_ns` (returns at once
    /// if it already has).
    fn sleep_until_ns(&self, deadline_ns: u64);
    /// [`Clock::now_ns`] in seconds.
    fn now_s(&self) -> f64 {
        self.now_ns() as f64 * 1e-9
    }
}

/// `CLOCK_MONOTONIC`: the same clock a client on this machine stamps its
/// poses with, so server and client times are comparable.
#[derive(Debug, Clone, Copy, Default)]
pub struct MonotonicClock;

impl Clock for MonotonicClock {
    fn now_ns(&self) -> u64 {
        monotonic_ns()
    }

    fn sleep_until_ns(&self, deadline_ns: u64) {
        sphaptic_proto::clock::sleep_until_ns(deadline_ns)
    }
}

pub use sphaptic_proto::clock::monotonic_ns;

/// A clock that only moves when told to: [`MockClock::advance_ns`], or a
/// sleep, which jumps straight to its deadline.
#[derive(Debug, Default)]
pub struct MockClock {
    ns: AtomicU64,
}

impl MockClock {
    /// A mock clock reading `start_ns`.
    pub fn new(start_ns: u64) -> Self {
        Self {
            ns: AtomicU64::new(start_ns),
        }
    }

    /// Moves the clock forward by `delta_ns`.
    pub fn advance_ns(&self, delta_ns: u64) {
        self.ns.fetch_add(delta_ns, Ordering::SeqCst);
    }
}

impl Clock for MockClock {
    fn now_ns(&self) -> u64 {
        self.ns.load(Ordering::SeqCst)
    }

    fn sleep_until_ns(&self, deadline_ns: u64) {
        self.ns.fetch_max(deadline_ns, Ordering::SeqCst);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn monotonic_clock_never_goes_back_and_sleeps_at_least_until_deadline() {
        let clock = MonotonicClock;
        let t0 = clock.now_ns();
        clock.sleep_until_ns(t0 + 2_000_000);
        let t1 = clock.now_ns();
        assert!(t1 >= t0 + 2_000_000);
    }

    #[test]
    fn mock_clock_moves_only_by_advance_and_sleep() {
        let clock = MockClock::new(5);
        assert_eq!(clock.now_ns(), 5);
        clock.advance_ns(10);
        assert_eq!(clock.now_ns(), 15);
        clock.sleep_until_ns(100);
        assert_eq!(clock.now_ns(), 100);
        clock.sleep_until_ns(50);
        assert_eq!(clock.now_ns(), 100);
    }
}
