//! [`Watchdog`]: commands zero force and torque when no fresh answer
//! arrives in time.

use std::time::Duration;

use sphaptic_proto::{ContactForce, force_flags};

use crate::device::Wrench;
use crate::time::nanos;

/// Holds the last good wrench (force and torque) while answers are late,
/// and commands zero once no fresh answer has arrived for `timeout`. A
/// `REJECTED` answer is not fresh. It re-arms on the next fresh answer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Watchdog {
    timeout_ns: u64,
    last_fresh_ns: Option<u64>,
    last: Wrench,
    tripped: bool,
    trips: u64,
}

impl Watchdog {
    /// A watchdog with the given timeout, armed from the first fresh answer.
    pub fn new(timeout: Duration) -> Self {
        Self {
            timeout_ns: nanos(timeout),
            last_fresh_ns: None,
            last: Wrench::ZERO,
            tripped: false,
            trips: 0,
        }
    }

    /// The wrench to command at `now_ns` given this tick's answer (or
    /// none): the answer's force and torque if it is fresh, else the last
    /// fresh ones until the timeout has passed, then zero.
    pub fn filter(&mut self, answer: Option<&ContactForce>, now_ns: u64) -> Wrench {
        match answer {
            Some(f) if f.flags & force_flags::REJECTED == 0 => self.fresh(
                Wrench {
                    force: f.force,
                    torque: f.torque,
                },
                now_ns,
            ),
            _ => {
                let silent = self
                    .last_fresh_ns
                    .is_none_or(|t| now_ns.saturating_sub(t) > self.timeout_ns);
                if silent {
                    if !self.tripped && self.last_fresh_ns.is_some() {
                        self.trips += 1;
                    }
                    self.tripped = true;
                    self.last = Wrench::ZERO;
                }
                self.last
            }
        }
    }

    /// A wrench from the server's newest answer arrived at `arrived_ns`
    /// (this tick's answer, or the model of an earlier one rendered at this
    /// tick's pose): re-arms the watchdog from then, holds `wrench` and
    /// returns it.
    pub fn fresh(&mut self, wrench: Wrench, arrived_ns: u64) -> Wrench {
        self.last_fresh_ns = Some(self.last_fresh_ns.map_or(arrived_ns, |t| t.max(arrived_ns)));
        self.last = wrench;
        self.tripped = false;
        wrench
    }

    /// Whether the watchdog currently commands zero for lack of answers.
    pub fn tripped(&self) -> bool {
        self.tripped
    }

    /// How often it tripped after having had a fresh answer, since it was
    /// made.
    pub fn trips(&self) -> u64 {
        self.trips
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn holds_last_wrench_until_timeout_then_commands_zero() {
        let mut w = Watchdog::new(Duration::from_millis(5));
        let good = ContactForce {
            force: [0.0, 0.0, 2.0],
            torque: [0.0, 0.1, 0.0],
            ..ContactForce::default()
        };
        let held = Wrench {
            force: [0.0, 0.0, 2.0],
            torque: [0.0, 0.1, 0.0],
        };
        assert_eq!(w.filter(Some(&good), 0), held);
        assert_eq!(w.filter(None, 4_000_000), held);
        assert!(!w.tripped());
        assert_eq!(w.filter(None, 5_000_001), Wrench::ZERO);
        assert!(w.tripped());
        assert_eq!(w.trips(), 1);
        let rejected = ContactForce {
            flags: force_flags::REJECTED,
            ..good
        };
        assert_eq!(w.filter(Some(&rejected), 6_000_000), Wrench::ZERO);
        assert_eq!(w.filter(Some(&good), 7_000_000), held);
        assert!(!w.tripped());
    }
}
