//! Single-slot latest-value hand-off between the haptic and solver threads
//! (docs/architecture.md, "Hand-offs"): the writer overwrites, the reader
//! takes the newest.
//!
//! Wait-free (a triple buffer): neither side ever waits for the other, even
//! when the other was preempted half-way through its call. That matters here
//! because the haptic thread runs SCHED_FIFO: a lock-free queue whose `pop`
//! waits for a concurrent `push` to finish (crossbeam's `ArrayQueue` does)
//! lets a preempted solver thread stall the haptic thread, which then holds
//! the core the solver needs — measured as missed 1 ms deadlines that grew
//! with the solver's step rate. Allocation-free after construction (values
//! that own heap memory are dropped by the writer when overwritten).

use std::cell::UnsafeCell;
use std::sync::atomic::{AtomicBool, AtomicU8, Ordering};

/// Bit of [`Latest::middle`] set while the middle slot holds an unread value.
const FRESH: u8 = 0b100;
/// Bits of [`Latest::middle`] holding the middle slot's index.
const INDEX: u8 = 0b011;

/// Holds at most one value; a newer write replaces an unread older one.
/// One writer and one reader at a time (any threads); a second concurrent
/// writer or reader panics instead of racing.
#[derive(Debug)]
pub struct Latest<T> {
    /// The three buffers: the writer's back, the shared middle, the
    /// reader's front.
    slots: [UnsafeCell<Option<T>>; 3],
    /// Index of the middle slot, with [`FRESH`] when it holds a value not
    /// yet taken. Swapped atomically by both sides.
    middle: AtomicU8,
    /// Index of the writer's slot (only the writer touches it).
    back: AtomicU8,
    /// Index of the reader's slot (only the reader touches it).
    front: AtomicU8,
    /// A publish is in progress.
    writing: AtomicBool,
    /// A take is in progress.
    reading: AtomicBool,
}

// SAFETY: each slot is accessed by one side at a time: the writer only its
// `back` slot, the reader only its `front` slot, and ownership of a slot
// passes between them only through the acquire/release swap of `middle`.
// The `writing`/`reading` flags make a second concurrent writer or reader
// panic before touching a slot.
unsafe impl<T: Send> Sync for Latest<T> {}

impl<T> Default for Latest<T> {
    fn default() -> Self {
        Self {
            slots: [
                UnsafeCell::new(None),
                UnsafeCell::new(None),
                UnsafeCell::new(None),
            ],
            middle: AtomicU8::new(1),
            back: AtomicU8::new(0),
            front: AtomicU8::new(2),
            writing: AtomicBool::new(false),
            reading: AtomicBool::new(false),
        }
    }
}

/// Marks one side busy for the duration of a call.
struct Claim<'a>(&'a AtomicBool);

impl<'a> Claim<'a> {
    fn new(flag: &'a AtomicBool, side: &str) -> Self {
        assert!(
            !flag.swap(true, Ordering::Acquire),
            "Latest: two threads {side} at once (one writer and one reader only)"
        );
        Self(flag)
    }
}

impl Drop for Claim<'_> {
    fn drop(&mut self) {
        self.0.store(false, Ordering::Release);
    }
}

impl<T> Latest<T> {
    /// Stores `value`, dropping an unread older one.
    pub fn publish(&self, value: T) {
        let _claim = Claim::new(&self.writing, "publishing");
        let back = usize::from(self.back.load(Ordering::Relaxed));
        // SAFETY: the back slot belongs to the writer until the swap below.
        unsafe { *self.slots[back].get() = Some(value) };
        let old = self.middle.swap(back as u8 | FRESH, Ordering::AcqRel);
        self.back.store(old & INDEX, Ordering::Relaxed);
    }

    /// Takes the newest unread value, if any.
    pub fn take(&self) -> Option<T> {
        let _claim = Claim::new(&self.reading, "taking");
        if self.middle.load(Ordering::Relaxed) & FRESH == 0 {
            return None;
        }
        let front = self.front.load(Ordering::Relaxed);
        // Only the reader clears FRESH, so the slot obtained is fresh.
        let fresh = self.middle.swap(front, Ordering::AcqRel) & INDEX;
        self.front.store(fresh, Ordering::Relaxed);
        // SAFETY: the slot obtained from the swap now belongs to the reader.
        unsafe { (*self.slots[usize::from(fresh)].get()).take() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    #[test]
    fn reader_sees_only_the_newest_value_once() {
        let latest = Latest::default();
        assert_eq!(latest.take(), None);
        latest.publish(1);
        latest.publish(2);
        assert_eq!(latest.take(), Some(2));
        assert_eq!(latest.take(), None);
        latest.publish(3);
        assert_eq!(latest.take(), Some(3));
    }

    #[test]
    fn values_from_another_thread_arrive_in_order_and_the_last_one_arrives() {
        let latest = Arc::new(Latest::default());
        let n = 200_000u64;
        let writer = {
            let latest = Arc::clone(&latest);
            std::thread::spawn(move || {
                for i in 1..=n {
                    latest.publish(vec![i; 4]);
                }
            })
        };
        let mut last = 0;
        while last < n {
            if let Some(v) = latest.take() {
                assert!(v.iter().all(|&x| x == v[0]), "torn value {v:?}");
                assert!(v[0] > last, "{} after {last}", v[0]);
                last = v[0];
            }
        }
        writer.join().unwrap();
        assert_eq!(latest.take(), None);
    }
}
