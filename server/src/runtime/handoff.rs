//! Single-slot latest-value hand-off between the haptic and solver threads
//! (DESIGN.md, "Threads"): the writer overwrites, the reader takes the newest.
//! Lock-free and allocation-free after construction.

use crossbeam::queue::ArrayQueue;

/// Holds at most one value; a newer write replaces an unread older one.
#[derive(Debug)]
pub struct Latest<T> {
    slot: ArrayQueue<T>,
}

impl<T> Default for Latest<T> {
    fn default() -> Self {
        Self {
            slot: ArrayQueue::new(1),
        }
    }
}

impl<T> Latest<T> {
    /// Stores `value`, dropping an unread older one.
    pub fn publish(&self, value: T) {
        self.slot.force_push(value);
    }

    /// Takes the newest unread value, if any.
    pub fn take(&self) -> Option<T> {
        self.slot.pop()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reader_sees_only_the_newest_value_once() {
        let latest = Latest::default();
        assert_eq!(latest.take(), None);
        latest.publish(1);
        latest.publish(2);
        assert_eq!(latest.take(), Some(2));
        assert_eq!(latest.take(), None);
    }
}
