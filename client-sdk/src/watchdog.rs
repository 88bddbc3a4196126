//! [`Watchdog`]: commands zero force when no fresh answer arrives in time.

use std::time::Duration;

use sphaptic_proto::{ContactForce, force_flags};

use crate::time::nanos;

/// Holds the last good force while answers are late, and commands zero once
/// no fresh answer has arrived for `timeout`. A `REJECTED` answer is not
/// fresh. It re-arms on the next fresh answer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Watchdog {
    timeout_ns: u64,
    last_fresh_ns: Option<u64>,
    last_force: [f64; 3],
    tripped: bool,
    trips: u64,
}

impl Watchdog {
    /// A watchdog with the given timeout, armed from the first fresh answer.
    pub fn new(timeout: Duration) -> Self {
        Self {
            timeout_ns: nanos(timeout),
            last_fresh_ns: None,
            last_force: [0.0; 3],
            tripped: false,
            trips: 0,
        }
    }

    /// The force to command at `now_ns` given this tick's answer (or none).
    pub fn filter(&mut self, answer: Option<&ContactForce>, now_ns: u64) -> [f64; 3] {
        match answer {
            Some(f) if f.flags & force_flags::REJECTED == 0 => self.fresh(f.force, now_ns),
            _ => {
                let silent = self
                    .last_fresh_ns
                    .is_none_or(|t| now_ns.saturating_sub(t) > self.timeout_ns);
                if silent {
                    if !self.tripped && self.last_fresh_ns.is_some() {
                        self.trips += 1;
                    }
                    self.tripped = true;
                    self.last_force = [0.0; 3];
                }
                self.last_force
            }
        }
    }

    /// A force from the server's newest answer arrived at `arrived_ns`
    /// (this tick's answer, or the model of an earlier one rendered at this
    /// tick's pose): re-arms the watchdog from then, holds `force` and
    /// returns it.
    pub fn fresh(&mut self, force: [f64; 3], arrived_ns: u64) -> [f64; 3] {
        self.last_fresh_ns = Some(self.last_fresh_ns.map_or(arrived_ns, |t| t.max(arrived_ns)));
        self.last_force = force;
        self.tripped = false;
        force
    }

    /// Whether the watchdog currently commands zero force for lack of answers.
    pub fn tripped(&self) -> bool {
        self.tripped
    }

    /// How often it tripped after having had a fresh answer.
    pub fn trips(&self) -> u64 {
        self.trips
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn holds_last_force_until_timeout_then_commands_zero() {
        let mut w = Watchdog::new(Duration::from_millis(5));
        let good = ContactForce {
            force: [0.0, 0.0, 2.0],
            ..ContactForce::default()
        };
        assert_eq!(w.filter(Some(&good), 0), [0.0, 0.0, 2.0]);
        assert_eq!(w.filter(None, 4_000_000), [0.0, 0.0, 2.0]);
        assert!(!w.tripped());
        assert_eq!(w.filter(None, 5_000_001), [0.0; 3]);
        assert!(w.tripped());
        assert_eq!(w.trips(), 1);
        let rejected = ContactForce {
            flags: force_flags::REJECTED,
            ..good
        };
        assert_eq!(w.filter(Some(&rejected), 6_000_000), [0.0; 3]);
        assert_eq!(w.filter(Some(&good), 7_000_000), [0.0, 0.0, 2.0]);
        assert!(!w.tripped());
    }
}
