//! The daemon's worker threads (solver, haptic) as one value that stops and
//! joins them when it is dropped, so no error path can leave one running.

use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::thread::{self, JoinHandle};

use crate::runtime::shared::Counters;

/// A worker thread could not be started, or ended badly.
#[derive(Debug, thiserror::Error)]
pub enum WorkerError {
    /// The operating system refused to start the thread.
    #[error("{role}: {source}")]
    Spawn {
        /// Which thread (`"solver"`, `"haptic"`).
        role: &'static str,
        /// Why it could not be started.
        source: std::io::Error,
    },
    /// The thread ended before it reported ready.
    #[error("{0} thread died at start")]
    DiedAtStart(&'static str),
    /// The thread panicked.
    #[error("{0} thread panicked")]
    Panicked(&'static str),
    /// The thread returned before it was asked to stop (it logged why).
    #[error("{0} thread ended before it was stopped (the log says why)")]
    Ended(&'static str),
}

/// Threads that run until [`Counters::stop`] is set. Dropping a `Workers`
/// sets the flag and joins every thread.
#[derive(Debug)]
pub struct Workers {
    counters: Arc<Counters>,
    threads: Vec<(&'static str, JoinHandle<()>)>,
}

impl Workers {
    /// No threads yet; `counters.stop` is the flag every thread watches.
    pub fn new(counters: Arc<Counters>) -> Self {
        Self {
            counters,
            threads: Vec::new(),
        }
    }

    /// The counters whose `stop` flag ends the threads.
    pub fn counters(&self) -> Arc<Counters> {
        Arc::clone(&self.counters)
    }

    /// Starts `body` on a thread named `sphaptic-<role>`. `body` must return
    /// once [`Counters::stop`] is set.
    pub fn spawn(
        &mut self,
        role: &'static str,
        body: impl FnOnce() + Send + 'static,
    ) -> Result<(), WorkerError> {
        let handle = thread::Builder::new()
            .name(format!("sphaptic-{role}"))
            .spawn(body)
            .map_err(|source| WorkerError::Spawn { role, source })?;
        self.threads.push((role, handle));
        Ok(())
    }

    /// The first thread (in the order they were started) that has ended
    /// although [`Counters::stop`] is not set: a panic, or a thread that
    /// gave up (the haptic thread when it can no longer wait for poses).
    /// The daemon stops serving then instead of answering nothing.
    pub fn ended(&self) -> Option<&'static str> {
        if self.counters.stopping() {
            return None;
        }
        self.threads
            .iter()
            .find(|(_, handle)| handle.is_finished())
            .map(|(role, _)| *role)
    }

    /// Sets [`Counters::stop`] and joins every thread, in the order they were
    /// started; the first that panicked is the error, else the first that
    /// had [`Self::ended`] on its own.
    pub fn stop(&mut self) -> Result<(), WorkerError> {
        let ended = self.ended();
        self.counters.stop.store(true, Ordering::Relaxed);
        let mut outcome = Ok(());
        for (role, handle) in self.threads.drain(..) {
            if handle.join().is_err() && outcome.is_ok() {
                outcome = Err(WorkerError::Panicked(role));
            }
        }
        match (outcome, ended) {
            (Ok(()), Some(role)) => Err(WorkerError::Ended(role)),
            (outcome, _) => outcome,
        }
    }
}

impl Drop for Workers {
    fn drop(&mut self) {
        // A panic was already reported on the thread's stderr; dropping has
        // no one to return it to.
        let _ = self.stop();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn until_stopped(counters: &Arc<Counters>) -> impl FnOnce() + Send + 'static {
        let counters = Arc::clone(counters);
        move || {
            while !counters.stopping() {
                thread::yield_now();
            }
        }
    }

    #[test]
    fn dropping_stops_and_joins_every_thread() {
        let counters = Arc::new(Counters::default());
        let mut workers = Workers::new(Arc::clone(&counters));
        workers.spawn("a", until_stopped(&counters)).unwrap();
        workers.spawn("b", until_stopped(&counters)).unwrap();
        drop(workers);
        assert!(counters.stopping());
        // Only this test's handle is left: both threads ended and dropped
        // their clones.
        assert_eq!(Arc::strong_count(&counters), 1);
    }

    #[test]
    fn a_thread_that_returns_on_its_own_is_named_and_is_the_error() {
        let counters = Arc::new(Counters::default());
        let mut workers = Workers::new(Arc::clone(&counters));
        workers.spawn("calm", until_stopped(&counters)).unwrap();
        workers.spawn("quitter", || {}).unwrap();
        let started = std::time::Instant::now();
        while workers.ended().is_none() {
            assert!(started.elapsed().as_secs() < 10, "never seen ended");
            thread::yield_now();
        }
        assert_eq!(workers.ended(), Some("quitter"));
        assert!(matches!(workers.stop(), Err(WorkerError::Ended("quitter"))));
        // Stopped threads are not "ended": a normal stop is no error.
        let mut normal = Workers::new(Arc::new(Counters::default()));
        let c = normal.counters();
        normal.spawn("calm", until_stopped(&c)).unwrap();
        assert_eq!(normal.ended(), None);
        assert!(normal.stop().is_ok());
    }

    #[test]
    fn stop_names_the_first_thread_that_panicked() {
        let counters = Arc::new(Counters::default());
        let mut workers = Workers::new(Arc::clone(&counters));
        workers.spawn("calm", until_stopped(&counters)).unwrap();
        workers.spawn("broken", || panic!("test panic")).unwrap();
        let outcome = workers.stop();
        assert!(
            matches!(outcome, Err(WorkerError::Panicked("broken"))),
            "{outcome:?}"
        );
        // This test's handle and the one `workers` keeps.
        assert_eq!(Arc::strong_count(&counters), 2);
    }
}
