//! Stopping a client cleanly on SIGINT (Ctrl-C) or SIGTERM:
//! [`stop_on_termination_signals`] installs a handler that only sets a flag,
//! which a loop checks each tick ([`crate::DeviceLoop::run_until`]); the
//! loop then ends, commands zero force, and the program reports and flushes
//! as after a normal end.
//!
//! The handler is `sigaction` with `SA_RESETHAND`: it runs once per signal
//! number and then restores the default action, so a second Ctrl-C ends a
//! process that does not stop at once. `SA_RESTART` keeps file writes from
//! failing with `EINTR`; sleeps (`clock_nanosleep`) still return early,
//! which is what lets the loop notice the flag without waiting out a tick.
//! The client's iceoryx2 node does not handle signals itself
//! (`SignalHandlingMode::Disabled`), so this is the only handler.

use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};

static STOP: AtomicBool = AtomicBool::new(false);
static SIGNAL: AtomicI32 = AtomicI32::new(0);

extern "C" fn on_signal(signal: libc::c_int) {
    // Async-signal-safe: two lock-free atomic stores, nothing else.
    SIGNAL.store(signal, Ordering::Relaxed);
    STOP.store(true, Ordering::Release);
}

/// Installs the flag-setting handler for SIGINT and SIGTERM and returns the
/// flag (set once either arrives). Calling it again re-arms both signals and
/// returns the same flag.
pub fn stop_on_termination_signals() -> std::io::Result<&'static AtomicBool> {
    for signal in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: `action` is fully initialised (zeroed, then the handler,
        // flags and an empty mask set); `on_signal` is async-signal-safe.
        let rc = unsafe {
            let mut action: libc::sigaction = std::mem::zeroed();
            action.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
            action.sa_flags = libc::SA_RESETHAND | libc::SA_RESTART;
            libc::sigemptyset(&mut action.sa_mask);
            libc::sigaction(signal, &action, std::ptr::null_mut())
        };
        if rc != 0 {
            return Err(std::io::Error::last_os_error());
        }
    }
    Ok(&STOP)
}

/// The signal that set the flag (`libc::SIGINT` or `libc::SIGTERM`), if one has.
pub fn received_signal() -> Option<i32> {
    STOP.load(Ordering::Acquire)
        .then(|| SIGNAL.load(Ordering::Relaxed))
}

/// `"SIGINT"`, `"SIGTERM"`, or `"signal N"`.
pub fn signal_name(signal: i32) -> String {
    match signal {
        libc::SIGINT => "SIGINT".into(),
        libc::SIGTERM => "SIGTERM".into(),
        n => format!("signal {n}"),
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_termination_signal_sets_the_stop_flag() {
        let stop = super::stop_on_termination_signals().unwrap();
        assert_eq!(super::received_signal(), None);
        // SAFETY: raise(3) on this thread; the handler is installed above,
        // so SIGTERM sets the flag instead of ending the test process.
        unsafe { libc::raise(libc::SIGTERM) };
        assert!(stop.load(std::sync::atomic::Ordering::Acquire));
        assert_eq!(super::received_signal(), Some(libc::SIGTERM));
    }
}
