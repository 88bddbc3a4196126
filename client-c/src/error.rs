//! Result codes, the thread-local last error message, and the guard every
//! exported function runs its body in (no panic crosses the boundary).

use std::borrow::Cow;
use std::cell::RefCell;
use std::ffi::c_char;
use std::panic::{AssertUnwindSafe, catch_unwind};

use sphaptic_client::{ConnectError, ControlError, ExchangeError, StatusError};

/// What a `sphaptic_*` call returns. Every code but `SPHAPTIC_RESULT_OK`
/// leaves a message for `sphaptic_last_error_message()`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SphapticResult {
    /// Success.
    Ok = 0,
    /// A required pointer argument was NULL (the message names it).
    NullPointer = 1,
    /// An argument is unusable: a string that is not UTF-8 or does not fit
    /// its field, an unknown enum value.
    InvalidArgument = 2,
    /// The instance name or iceoryx2 prefix is unusable.
    InvalidName = 3,
    /// No server of this instance answered the handshake in time.
    ServerNotFound = 4,
    /// The server speaks another protocol version.
    IncompatibleProtocol = 5,
    /// The server's scene has no such probe.
    ProbeRefused = 6,
    /// No answer (force, status or control reply) before the deadline.
    Timeout = 7,
    /// Nobody subscribes to poses any more: the server has shut down.
    ServerGone = 8,
    /// `sphaptic_latest_force`: no answer arrived since the previous call.
    /// Not a failure: render the last force (or pass NULL to the watchdog).
    NoNewForce = 9,
    /// The server answered a control request with a status other than OK
    /// (the message is the server's).
    ControlRefused = 10,
    /// The server's answer held a non-finite force or torque; the force
    /// written out is zero.
    NonFiniteAnswer = 11,
    /// The client was used on a thread other than the one that connected it
    /// (iceoryx2's ports are single-threaded).
    WrongThread = 12,
    /// iceoryx2 failed (the message says where).
    Ipc = 13,
    /// An internal error (a Rust panic) was caught at the boundary.
    Internal = 14,
}

/// A failed call: its code and message.
#[derive(Debug)]
pub(crate) struct Failure {
    pub(crate) code: SphapticResult,
    pub(crate) message: Cow<'static, str>,
}

impl Failure {
    /// A failure with `code` and `message`.
    pub(crate) fn new(code: SphapticResult, message: impl Into<Cow<'static, str>>) -> Self {
        Self {
            code,
            message: message.into(),
        }
    }

    /// A NULL `what` argument.
    pub(crate) fn null(what: &'static str) -> Self {
        Self::new(SphapticResult::NullPointer, what)
    }
}

impl From<ConnectError> for Failure {
    fn from(e: ConnectError) -> Self {
        let code = match e {
            ConnectError::InvalidName(_) => SphapticResult::InvalidName,
            ConnectError::InvalidLimits(_) => SphapticResult::InvalidArgument,
            ConnectError::ServerNotFound { .. } => SphapticResult::ServerNotFound,
            ConnectError::IncompatibleProtocol { .. } => SphapticResult::IncompatibleProtocol,
            ConnectError::ProbeRefused { .. } => SphapticResult::ProbeRefused,
            ConnectError::Ipc(_) => SphapticResult::Ipc,
        };
        Self::new(code, e.to_string())
    }
}

impl From<ExchangeError> for Failure {
    fn from(e: ExchangeError) -> Self {
        let code = match e {
            ExchangeError::Timeout { .. } => SphapticResult::Timeout,
            ExchangeError::ServerGone => SphapticResult::ServerGone,
            ExchangeError::Ipc(_) => SphapticResult::Ipc,
        };
        Self::new(code, e.to_string())
    }
}

impl From<StatusError> for Failure {
    fn from(e: StatusError) -> Self {
        let code = match e {
            StatusError::Timeout(_) => SphapticResult::Timeout,
            StatusError::Ipc(_) => SphapticResult::Ipc,
        };
        Self::new(code, e.to_string())
    }
}

impl From<ControlError> for Failure {
    fn from(e: ControlError) -> Self {
        let code = match e {
            ControlError::Timeout(_) => SphapticResult::Timeout,
            ControlError::Ipc(_) => SphapticResult::Ipc,
        };
        Self::new(code, e.to_string())
    }
}

thread_local! {
    /// The last failure's message on this thread, NUL-terminated. Its buffer
    /// is reused, so a failing call in a device loop does not allocate once
    /// the buffer has grown to its messages.
    static LAST_ERROR: RefCell<Vec<u8>> = const { RefCell::new(Vec::new()) };
}

/// Stores `message` (interior NULs dropped) as this thread's last error.
fn set_last_error(message: &str) {
    LAST_ERROR.with_borrow_mut(|buf| {
        buf.clear();
        buf.extend(message.bytes().filter(|&b| b != 0));
        buf.push(0);
    });
}

/// This thread's last error message ("" before any failure); valid until
/// the next `sphaptic_*` call on this thread.
pub(crate) fn last_error_ptr() -> *const c_char {
    LAST_ERROR.with_borrow_mut(|buf| {
        if buf.is_empty() {
            buf.push(0);
        }
        buf.as_ptr().cast()
    })
}

/// Runs `body`, turning its failure or panic into a code and this thread's
/// last error message.
pub(crate) fn guard(body: impl FnOnce() -> Result<(), Failure>) -> SphapticResult {
    let failure = match catch_unwind(AssertUnwindSafe(body)) {
        Ok(Ok(())) => return SphapticResult::Ok,
        Ok(Err(failure)) => failure,
        Err(panic) => {
            let detail = panic
                .downcast_ref::<&str>()
                .map(|s| (*s).to_owned())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_default();
            Failure::new(
                SphapticResult::Internal,
                format!("internal error (caught a panic): {detail}"),
            )
        }
    };
    set_last_error(&failure.message);
    failure.code
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::ffi::CStr;

    fn last_error() -> String {
        // SAFETY: last_error_ptr returns this thread's NUL-terminated buffer.
        unsafe { CStr::from_ptr(last_error_ptr()) }
            .to_string_lossy()
            .into_owned()
    }

    #[test]
    fn a_panic_is_caught_and_reported_as_internal() {
        assert_eq!(guard(|| panic!("boom")), SphapticResult::Internal);
        assert_eq!(last_error(), "internal error (caught a panic): boom");
    }

    #[test]
    fn the_last_error_is_per_thread_and_kept_across_successes() {
        let code = guard(|| Err(Failure::new(SphapticResult::Timeout, "late\0r")));
        assert_eq!(code, SphapticResult::Timeout);
        assert_eq!(guard(|| Ok(())), SphapticResult::Ok);
        assert_eq!(last_error(), "later");
        std::thread::spawn(|| assert_eq!(last_error(), ""))
            .join()
            .unwrap();
    }
}
