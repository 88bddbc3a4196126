//! C API of the sphaptic client SDK (`include/sphaptic.h`): connect to a
//! server, exchange a pose for a force within a deadline, or send poses and
//! read the latest force without blocking, read the status, send control
//! requests, and hold or zero the force with the SDK's watchdog.
//!
//! Every function is a thin layer over [`sphaptic_client::Client`] and
//! [`sphaptic_client::Watchdog`]: it checks its pointers, runs the SDK call
//! inside `catch_unwind` (no panic crosses into C), returns a
//! [`SphapticResult`] and leaves the failure's message for
//! [`sphaptic_last_error_message`]. Forces written out are always finite.
//!
//! A client is single-threaded, as iceoryx2's ports are: use and close it on
//! the thread that connected it (other threads get
//! `SPHAPTIC_RESULT_WRONG_THREAD`).

mod error;
mod types;

use std::ffi::{CStr, c_char};
use std::thread::ThreadId;
use std::time::Duration;

use sphaptic_client::{
    Client, ControlCommand, ControlRequest, ForceSource, PROTOCOL_VERSION, ProbePose, Watchdog,
};
use sphaptic_proto::control_status;

pub use error::SphapticResult;
pub use types::*;

use error::{Failure, guard};

/// A connection to one server instance driving one probe (opaque).
pub struct SphapticClient {
    client: Client,
    thread: ThreadId,
}

/// The SDK's watchdog (opaque): holds the last good force while answers are
/// late and commands zero once none has come for its timeout.
pub struct SphapticWatchdog(Watchdog);

/// `*ptr` as a reference, or a `NullPointer` failure naming `what`.
///
/// # Safety
/// `ptr` is NULL or valid for reads for the returned lifetime.
unsafe fn input<'a, T>(ptr: *const T, what: &'static str) -> Result<&'a T, Failure> {
    // SAFETY: the caller's contract.
    unsafe { ptr.as_ref() }.ok_or_else(|| Failure::null(what))
}

/// `*ptr` as a mutable reference, or a `NullPointer` failure naming `what`.
///
/// # Safety
/// `ptr` is NULL or valid for reads and writes for the returned lifetime.
unsafe fn output<'a, T>(ptr: *mut T, what: &'static str) -> Result<&'a mut T, Failure> {
    // SAFETY: the caller's contract.
    unsafe { ptr.as_mut() }.ok_or_else(|| Failure::null(what))
}

/// The UTF-8 string at `ptr` (`None` if NULL).
///
/// # Safety
/// `ptr` is NULL or a NUL-terminated string valid for the returned lifetime.
unsafe fn optional_str<'a>(ptr: *const c_char, what: &str) -> Result<Option<&'a str>, Failure> {
    if ptr.is_null() {
        return Ok(None);
    }
    // SAFETY: non-NULL, NUL-terminated by the caller's contract.
    let s = unsafe { CStr::from_ptr(ptr) };
    s.to_str().map(Some).map_err(|_| {
        Failure::new(
            SphapticResult::InvalidArgument,
            format!("{what} is not UTF-8"),
        )
    })
}

/// The client at `ptr`, if it is on its own thread.
///
/// # Safety
/// `ptr` is NULL or a client from `sphaptic_connect` not yet closed.
unsafe fn client<'a>(ptr: *mut SphapticClient) -> Result<&'a mut Client, Failure> {
    // SAFETY: the caller's contract.
    let c = unsafe { output(ptr, "client is NULL") }?;
    if c.thread != std::thread::current().id() {
        return Err(Failure::new(
            SphapticResult::WrongThread,
            "the client was connected on another thread; use it only there",
        ));
    }
    Ok(&mut c.client)
}

/// The SDK's defaults: every pointer NULL, every number zero.
#[unsafe(no_mangle)]
pub extern "C" fn sphaptic_options_default() -> SphapticOptions {
    SphapticOptions::default()
}

/// A pose at the origin with the identity orientation, at rest, no flags.
#[unsafe(no_mangle)]
pub extern "C" fn sphaptic_pose_default() -> SphapticPose {
    SphapticPose::from(&ProbePose::default())
}

/// The wire protocol version this library speaks.
#[unsafe(no_mangle)]
pub extern "C" fn sphaptic_protocol_version() -> u32 {
    PROTOCOL_VERSION
}

/// `CLOCK_MONOTONIC` now (ns): the clock of `SphapticPose::client_time_ns`
/// and of `sphaptic_watchdog_filter`.
#[unsafe(no_mangle)]
pub extern "C" fn sphaptic_now_ns() -> u64 {
    sphaptic_client::time::monotonic_ns()
}

/// The message of the last failed call on this thread ("" if none failed
/// yet). The string belongs to the library and stays valid until the next
/// `sphaptic_*` call on this thread.
#[unsafe(no_mangle)]
pub extern "C" fn sphaptic_last_error_message() -> *const c_char {
    error::last_error_ptr()
}

/// Connects to a server: handshake (the protocol version is checked before
/// anything versioned is opened), then opens the pose, force, status and
/// control services. `options` may be NULL (the SDK's defaults). On success
/// `*client_out` is the client (close it with `sphaptic_close`); on failure
/// it is NULL.
///
/// # Safety
/// `options` is NULL or points to a `SphapticOptions` whose strings are
/// NULL or NUL-terminated; `client_out` is NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sphaptic_connect(
    options: *const SphapticOptions,
    client_out: *mut *mut SphapticClient,
) -> SphapticResult {
    guard(|| {
        // SAFETY: the caller's contract.
        let out = unsafe { output(client_out, "client_out is NULL") }?;
        *out = std::ptr::null_mut();
        // SAFETY: the caller's contract.
        let o = unsafe { options.as_ref() }.copied().unwrap_or_default();
        // SAFETY: the caller's contract on the option strings.
        let instance = unsafe { optional_str(o.instance, "options.instance") }?;
        // SAFETY: as above.
        let prefix = unsafe { optional_str(o.iceoryx2_prefix, "options.iceoryx2_prefix") }?;
        let mut builder = Client::builder()
            .probe_id(o.probe_id)
            .wait_mode(SphapticWaitMode::decode(o.wait_mode)?)
            .iceoryx2_prefix(prefix);
        if let Some(instance) = instance {
            builder = builder.instance(instance);
        }
        if o.connect_timeout_us > 0 {
            builder = builder.connect_timeout(Duration::from_micros(o.connect_timeout_us));
        }
        if let Some(limits) = o.device_limits() {
            builder = builder.device_limits(limits);
        }
        let client = builder.connect()?;
        *out = Box::into_raw(Box::new(SphapticClient {
            client,
            thread: std::thread::current().id(),
        }));
        Ok(())
    })
}

/// Closes the client and frees it; NULL is a no-op. Call it on the thread
/// that connected (otherwise `SPHAPTIC_RESULT_WRONG_THREAD` and nothing is
/// freed).
///
/// # Safety
/// `client` is NULL or a client from `sphaptic_connect` not yet closed; it
/// is invalid after a successful call.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sphaptic_close(client: *mut SphapticClient) -> SphapticResult {
    guard(|| {
        if client.is_null() {
            return Ok(());
        }
        // SAFETY: the caller's contract.
        unsafe { self::client(client) }?;
        // SAFETY: from Box::into_raw in sphaptic_connect, checked above.
        drop(unsafe { Box::from_raw(client) });
        Ok(())
    })
}

/// Sends `pose`, wakes the server and waits up to `deadline_us` for the
/// force answering it, written to `*force_out`. An answer that comes later
/// is dropped (and counted stale). `SPHAPTIC_RESULT_TIMEOUT` when it did not
/// come in time: pass NULL to the watchdog for this tick.
///
/// # Safety
/// `client` is NULL or a live client; `pose` is NULL or readable;
/// `force_out` is NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sphaptic_exchange(
    client: *mut SphapticClient,
    pose: *const SphapticPose,
    deadline_us: u64,
    force_out: *mut SphapticForce,
) -> SphapticResult {
    guard(|| {
        // SAFETY: the caller's contract, for all three pointers.
        let (client, pose, out) = unsafe {
            (
                self::client(client)?,
                input(pose, "pose is NULL")?,
                output(force_out, "force_out is NULL")?,
            )
        };
        let answer = client.exchange(pose.into(), Duration::from_micros(deadline_us))?;
        SphapticForce::write_checked(&answer, out)
    })
}

/// As `sphaptic_exchange`, but a tick whose answer is late still gets a
/// force: the newest answer's model rendered at `pose` (clamped to the
/// server's force limit, finite), written to `*force_out` with
/// `SPHAPTIC_FORCE_FROM_MODEL` set and that answer's `seq`, as long as the
/// model is younger than 10 ms and its own validity (`docs/protocol.md`,
/// "The answer model"). `SPHAPTIC_RESULT_TIMEOUT` (and `*force_out`
/// untouched) only when there is no such model: pass NULL to the watchdog
/// for this tick. Counted in `sphaptic_tick_counts`. Answered or from the
/// model, the force has passed the device-side passivity observer and
/// controller of the Rust `Client::render` (with stated device limits, it
/// adds damping bounded by their `max_damping` when the device's port has
/// created energy).
///
/// # Safety
/// `client` is NULL or a live client; `pose` is NULL or readable;
/// `force_out` is NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sphaptic_render(
    client: *mut SphapticClient,
    pose: *const SphapticPose,
    deadline_us: u64,
    force_out: *mut SphapticForce,
) -> SphapticResult {
    guard(|| {
        // SAFETY: the caller's contract, for all three pointers.
        let (client, pose, out) = unsafe {
            (
                self::client(client)?,
                input(pose, "pose is NULL")?,
                output(force_out, "force_out is NULL")?,
            )
        };
        let deadline = Duration::from_micros(deadline_us);
        let tick = client.render(pose.into(), deadline)?;
        match (tick.source, tick.answer) {
            // The answer with the force render passed on (the device-side
            // passivity controller may have damped it).
            (ForceSource::Answered, Some(answer)) => SphapticForce::write_checked(
                &sphaptic_client::ContactForce {
                    force: tick.force,
                    ..answer
                },
                out,
            ),
            (ForceSource::Model { seq, .. }, _) => {
                let rendered = sphaptic_client::ContactForce {
                    seq,
                    force: tick.force,
                    torque: tick.torque,
                    probe_id: client.probe_id(),
                    ..sphaptic_client::ContactForce::default()
                };
                SphapticForce::write_checked(&rendered, out)?;
                out.flags = SPHAPTIC_FORCE_FROM_MODEL;
                Ok(())
            }
            _ => Err(Failure::new(
                SphapticResult::Timeout,
                format!("no answer within {deadline:?} and no answer model young enough"),
            )),
        }
    })
}

/// The client's tick counts of `sphaptic_render` (answered in time,
/// rendered from the model, stale; and damped by the device-side
/// passivity controller), written to `*counts_out`.
///
/// # Safety
/// `client` is NULL or a live client; `counts_out` is NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sphaptic_tick_counts(
    client: *mut SphapticClient,
    counts_out: *mut SphapticTickCounts,
) -> SphapticResult {
    guard(|| {
        // SAFETY: the caller's contract, for both pointers.
        let (client, out) = unsafe {
            (
                self::client(client)?,
                output(counts_out, "counts_out is NULL")?,
            )
        };
        *out = client.tick_counts().into();
        Ok(())
    })
}

/// Sends `pose` and wakes the server without waiting for the answer (read
/// it later with `sphaptic_latest_force`). `*seq_out`, if not NULL, is the
/// sequence number the answer will carry.
///
/// # Safety
/// `client` is NULL or a live client; `pose` is NULL or readable; `seq_out`
/// is NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sphaptic_send_pose(
    client: *mut SphapticClient,
    pose: *const SphapticPose,
    seq_out: *mut u64,
) -> SphapticResult {
    guard(|| {
        // SAFETY: the caller's contract, for all three pointers.
        let (client, pose, seq_out) = unsafe {
            (
                self::client(client)?,
                input(pose, "pose is NULL")?,
                seq_out.as_mut(),
            )
        };
        let seq = client.send_pose(pose.into())?;
        if let Some(out) = seq_out {
            *out = seq;
        }
        Ok(())
    })
}

/// Without waiting: the newest answer that arrived since the previous call,
/// written to `*force_out`; `SPHAPTIC_RESULT_NO_NEW_FORCE` (and `*force_out`
/// untouched) if none did.
///
/// # Safety
/// `client` is NULL or a live client; `force_out` is NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sphaptic_latest_force(
    client: *mut SphapticClient,
    force_out: *mut SphapticForce,
) -> SphapticResult {
    guard(|| {
        // SAFETY: the caller's contract, for both pointers.
        let (client, out) = unsafe {
            (
                self::client(client)?,
                output(force_out, "force_out is NULL")?,
            )
        };
        match client.latest_force()? {
            Some(answer) => SphapticForce::write_checked(&answer, out),
            None => Err(Failure::new(
                SphapticResult::NoNewForce,
                "no answer arrived since the previous call",
            )),
        }
    })
}

/// The newest server status, waiting up to `timeout_us` if none has been
/// received yet, written to `*status_out`.
///
/// # Safety
/// `client` is NULL or a live client; `status_out` is NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sphaptic_status(
    client: *mut SphapticClient,
    timeout_us: u64,
    status_out: *mut SphapticServerStatus,
) -> SphapticResult {
    guard(|| {
        // SAFETY: the caller's contract, for both pointers.
        let (client, out) = unsafe {
            (
                self::client(client)?,
                output(status_out, "status_out is NULL")?,
            )
        };
        *out = (&client.status(Duration::from_micros(timeout_us))?).into();
        Ok(())
    })
}

/// Sends a control request (`command`: a `SphapticControlCommand`; `key`
/// and `value` are needed by `SPHAPTIC_CONTROL_COMMAND_SET_PARAMETER` only)
/// and waits up to `timeout_us` for the reply, written to `*reply_out` if
/// not NULL. A reply whose status is not OK returns
/// `SPHAPTIC_RESULT_CONTROL_REFUSED` with the server's message.
///
/// # Safety
/// `client` is NULL or a live client; `key` and `value` are NULL or
/// NUL-terminated; `reply_out` is NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sphaptic_control(
    client: *mut SphapticClient,
    command: u32,
    key: *const c_char,
    value: *const c_char,
    timeout_us: u64,
    reply_out: *mut SphapticControlReply,
) -> SphapticResult {
    guard(|| {
        // SAFETY: the caller's contract.
        let client = unsafe { self::client(client) }?;
        let request = match ControlCommand::from_u32(command) {
            Some(ControlCommand::SetParameter) => {
                // SAFETY: the caller's contract, for both strings.
                let (key, value) =
                    unsafe { (optional_str(key, "key")?, optional_str(value, "value")?) };
                let key = key.ok_or_else(|| Failure::null("key is NULL"))?;
                let value = value.ok_or_else(|| Failure::null("value is NULL"))?;
                ControlRequest::set_parameter(key, value)
                    .map_err(|e| Failure::new(SphapticResult::InvalidArgument, e.to_string()))?
            }
            Some(command) => ControlRequest::new(command),
            None => {
                return Err(Failure::new(
                    SphapticResult::InvalidArgument,
                    format!("command {command} is not a SphapticControlCommand"),
                ));
            }
        };
        let reply = client.control(request, Duration::from_micros(timeout_us))?;
        // SAFETY: the caller's contract.
        if let Some(out) = unsafe { reply_out.as_mut() } {
            *out = SphapticControlReply {
                status: reply.status,
                message: c_string(reply.message_str()),
            };
        }
        if reply.status != control_status::OK {
            return Err(Failure::new(
                SphapticResult::ControlRefused,
                format!(
                    "the server refused the request (status {}): {}",
                    reply.status,
                    reply.message_str()
                ),
            ));
        }
        Ok(())
    })
}

/// A watchdog that commands zero force once no fresh answer has arrived for
/// `timeout_us`, written to `*watchdog_out` (free it with
/// `sphaptic_watchdog_free`).
///
/// # Safety
/// `watchdog_out` is NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sphaptic_watchdog_new(
    timeout_us: u64,
    watchdog_out: *mut *mut SphapticWatchdog,
) -> SphapticResult {
    guard(|| {
        // SAFETY: the caller's contract.
        let out = unsafe { output(watchdog_out, "watchdog_out is NULL") }?;
        let watchdog = Watchdog::new(Duration::from_micros(timeout_us));
        *out = Box::into_raw(Box::new(SphapticWatchdog(watchdog)));
        Ok(())
    })
}

/// The force and torque to command at `now_ns` (`sphaptic_now_ns()`),
/// written to the three doubles at `force_out` and, if `torque_out` is not
/// NULL, the three at `torque_out`: this tick's `answer` if it is fresh
/// (not NULL, not rejected, finite), else the last fresh ones until the
/// timeout has passed, then zero.
///
/// # Safety
/// `watchdog` is NULL or from `sphaptic_watchdog_new` and not freed;
/// `answer` is NULL or readable; `force_out` is NULL or writable for three
/// doubles; `torque_out` is NULL or writable for three doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sphaptic_watchdog_filter(
    watchdog: *mut SphapticWatchdog,
    answer: *const SphapticForce,
    now_ns: u64,
    force_out: *mut f64,
    torque_out: *mut f64,
) -> SphapticResult {
    guard(|| {
        // SAFETY: the caller's contract, for all four pointers.
        let (watchdog, answer, out, torque) = unsafe {
            (
                output(watchdog, "watchdog is NULL")?,
                answer.as_ref(),
                output(force_out.cast::<[f64; 3]>(), "force_out is NULL")?,
                torque_out.cast::<[f64; 3]>().as_mut(),
            )
        };
        let fresh = answer.filter(|a| a.is_finite()).map(|a| a.to_wire());
        let wrench = watchdog.0.filter(fresh.as_ref(), now_ns);
        *out = wrench.force;
        if let Some(torque) = torque {
            *torque = wrench.torque;
        }
        Ok(())
    })
}

/// Whether the watchdog commands zero force for lack of answers (false for
/// NULL).
///
/// # Safety
/// `watchdog` is NULL or from `sphaptic_watchdog_new` and not freed.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sphaptic_watchdog_tripped(watchdog: *const SphapticWatchdog) -> bool {
    // SAFETY: the caller's contract.
    unsafe { watchdog.as_ref() }.is_some_and(|w| w.0.tripped())
}

/// How often the watchdog tripped after a fresh answer (0 for NULL).
///
/// # Safety
/// `watchdog` is NULL or from `sphaptic_watchdog_new` and not freed.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sphaptic_watchdog_trips(watchdog: *const SphapticWatchdog) -> u64 {
    // SAFETY: the caller's contract.
    unsafe { watchdog.as_ref() }.map_or(0, |w| w.0.trips())
}

/// Frees the watchdog; NULL is a no-op.
///
/// # Safety
/// `watchdog` is NULL or from `sphaptic_watchdog_new` and not freed; it is
/// invalid afterwards.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sphaptic_watchdog_free(watchdog: *mut SphapticWatchdog) {
    if !watchdog.is_null() {
        // SAFETY: from Box::into_raw in sphaptic_watchdog_new.
        drop(unsafe { Box::from_raw(watchdog) });
    }
}

/// The map under which device coordinates are scene coordinates.
#[unsafe(no_mangle)]
pub extern "C" fn sphaptic_map_identity() -> SphapticWorkspaceMap {
    SphapticWorkspaceMap::of(&sphaptic_client::WorkspaceMap::identity())
}

/// OpenHaptics' frame (x right, y up, z towards the user, millimetres) to
/// the scenes' z-up metres: device x → scene x, y → z, z → −y, × 1e-3.
#[unsafe(no_mangle)]
pub extern "C" fn sphaptic_map_y_up_millimetres() -> SphapticWorkspaceMap {
    SphapticWorkspaceMap::of(&sphaptic_client::WorkspaceMap::y_up_millimetres())
}

/// `*pose` read in the device's frame and units, written to `*scene_out` in
/// the scene's: position `R (s x) + o`, velocity `R s v`, angular velocity
/// `R ω`, orientation `q_R ⊗ q`; time, buttons and flags kept. `pose` and
/// `scene_out` may be the same.
///
/// # Safety
/// `map` and `pose` are NULL or readable; `scene_out` is NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sphaptic_map_pose_to_scene(
    map: *const SphapticWorkspaceMap,
    pose: *const SphapticPose,
    scene_out: *mut SphapticPose,
) -> SphapticResult {
    guard(|| {
        // SAFETY: the caller's contract, for all three pointers.
        let (map, pose) = unsafe { (input(map, "map is NULL")?, *input(pose, "pose is NULL")?) };
        let map = map.to_sdk()?;
        // SAFETY: as above.
        let out = unsafe { output(scene_out, "scene_out is NULL") }?;
        *out = SphapticPose::from(&map.pose_to_scene(&ProbePose::from(&pose)));
        Ok(())
    })
}

/// The three doubles at `scene` (a force N or torque N·m in the scene
/// frame) written to the three at `device_out` in the device's frame:
/// rotated by `Rᵀ`, not scaled. `scene` and `device_out` may be the same.
///
/// # Safety
/// `map` is NULL or readable; `scene` is NULL or readable for three
/// doubles; `device_out` is NULL or writable for three doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn sphaptic_map_vector_to_device(
    map: *const SphapticWorkspaceMap,
    scene: *const f64,
    device_out: *mut f64,
) -> SphapticResult {
    guard(|| {
        // SAFETY: the caller's contract, for all three pointers.
        let (map, scene) = unsafe {
            (
                input(map, "map is NULL")?,
                *input(scene.cast::<[f64; 3]>(), "scene is NULL")?,
            )
        };
        let map = map.to_sdk()?;
        // SAFETY: as above.
        let out = unsafe { output(device_out.cast::<[f64; 3]>(), "device_out is NULL") }?;
        *out = map.vector_to_device(&scene);
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn last_error() -> String {
        // SAFETY: the library's NUL-terminated buffer.
        unsafe { CStr::from_ptr(sphaptic_last_error_message()) }
            .to_string_lossy()
            .into_owned()
    }

    #[test]
    fn null_pointers_are_refused_with_their_name() {
        let pose = sphaptic_pose_default();
        let mut force = std::mem::MaybeUninit::<SphapticForce>::uninit();
        // SAFETY: every pointer is NULL or valid.
        let code =
            unsafe { sphaptic_exchange(std::ptr::null_mut(), &pose, 1000, force.as_mut_ptr()) };
        assert_eq!(code, SphapticResult::NullPointer);
        assert_eq!(last_error(), "client is NULL");
        // SAFETY: NULL out pointer.
        let code = unsafe { sphaptic_connect(std::ptr::null(), std::ptr::null_mut()) };
        assert_eq!(code, SphapticResult::NullPointer);
        assert_eq!(last_error(), "client_out is NULL");
        // SAFETY: NULL is a no-op.
        assert_eq!(
            unsafe { sphaptic_close(std::ptr::null_mut()) },
            SphapticResult::Ok
        );
    }

    #[test]
    fn connecting_to_an_absent_instance_reports_server_not_found() {
        let instance = std::ffi::CString::new(format!("absent-c-{}", std::process::id())).unwrap();
        let options = SphapticOptions {
            instance: instance.as_ptr(),
            connect_timeout_us: 100_000,
            ..sphaptic_options_default()
        };
        let mut client = std::ptr::dangling_mut::<SphapticClient>();
        // SAFETY: valid options and out pointer.
        let code = unsafe { sphaptic_connect(&options, &mut client) };
        assert_eq!(code, SphapticResult::ServerNotFound);
        assert!(client.is_null());
        assert!(
            last_error().contains("no sphaptic server answers"),
            "{}",
            last_error()
        );
        let bad = SphapticOptions {
            wait_mode: 7,
            ..options
        };
        // SAFETY: as above.
        let code = unsafe { sphaptic_connect(&bad, &mut client) };
        assert_eq!(code, SphapticResult::InvalidArgument);
        assert_eq!(last_error(), "wait_mode 7 is not a SphapticWaitMode");
        // Device limits: all four zero is none stated; one set alone leaves
        // the others zero, which no device has.
        assert_eq!(options.device_limits(), None);
        let partial = SphapticOptions {
            max_force: 2.0,
            ..options
        };
        // SAFETY: as above.
        let code = unsafe { sphaptic_connect(&partial, &mut client) };
        assert_eq!(code, SphapticResult::InvalidArgument);
        assert!(last_error().starts_with("device limits must be finite and at least 1e-150"));
    }

    #[test]
    fn the_map_sends_openhaptics_millimetres_up_as_scene_metres_up_and_forces_back() {
        let map = sphaptic_map_y_up_millimetres();
        let mut pose = SphapticPose {
            position: [5.0, 10.0, 20.0],
            ..sphaptic_pose_default()
        };
        let mut force = [0.0, 0.0, 2.0];
        // SAFETY: valid pointers; in and out may alias.
        unsafe {
            assert_eq!(
                sphaptic_map_pose_to_scene(&map, &pose, &mut pose),
                SphapticResult::Ok
            );
            assert_eq!(
                sphaptic_map_vector_to_device(&map, force.as_ptr(), force.as_mut_ptr()),
                SphapticResult::Ok
            );
        }
        assert_eq!(pose.position, [0.005, -0.02, 0.01]);
        assert_eq!(
            force,
            [0.0, 2.0, 0.0],
            "rotated to the device's up, not scaled"
        );
        let mirror = SphapticWorkspaceMap {
            scale: 1.0,
            rotation: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, -1.0],
            ..sphaptic_map_identity()
        };
        // SAFETY: valid pointers.
        let code = unsafe { sphaptic_map_pose_to_scene(&mirror, &pose, &mut pose) };
        assert_eq!(code, SphapticResult::InvalidArgument);
        assert!(
            last_error().contains("not a proper rotation"),
            "{}",
            last_error()
        );
    }

    #[test]
    fn watchdog_holds_then_zeroes_and_ignores_non_finite_answers() {
        let mut w = std::ptr::null_mut();
        // SAFETY: valid pointers throughout; the watchdog is freed at the end.
        unsafe {
            assert_eq!(sphaptic_watchdog_new(5_000, &mut w), SphapticResult::Ok);
            let good = SphapticForce::from_wire(&sphaptic_client::ContactForce {
                force: [0.0, 0.0, 2.0],
                torque: [0.0, 0.05, 0.0],
                ..Default::default()
            });
            let mut out = [9.0; 3];
            let mut torque = [9.0; 3];
            let mut filter = |answer: Option<&SphapticForce>, t: u64, out: &mut [f64; 3]| {
                let answer = answer.map_or(std::ptr::null(), |a| a as *const _);
                sphaptic_watchdog_filter(w, answer, t, out.as_mut_ptr(), torque.as_mut_ptr())
            };
            assert_eq!(filter(Some(&good), 0, &mut out), SphapticResult::Ok);
            assert_eq!(out, [0.0, 0.0, 2.0]);
            let nan = SphapticForce {
                force: [f64::NAN; 3],
                ..good
            };
            filter(Some(&nan), 4_000_000, &mut out);
            assert_eq!(out, [0.0, 0.0, 2.0], "held, the NaN ignored");
            filter(None, 5_000_001, &mut out);
            assert_eq!(out, [0.0; 3]);
            assert_eq!(torque, [0.0; 3], "the torque is zeroed with the force");
            assert!(sphaptic_watchdog_tripped(w));
            assert_eq!(sphaptic_watchdog_trips(w), 1);
            // The torque is optional; the force is not.
            let mut out = [9.0; 3];
            let no_torque = std::ptr::null_mut();
            assert_eq!(
                sphaptic_watchdog_filter(w, &good, 6_000_000, out.as_mut_ptr(), no_torque),
                SphapticResult::Ok
            );
            assert_eq!(out, [0.0, 0.0, 2.0]);
            assert_eq!(
                sphaptic_watchdog_filter(w, &good, 7_000_000, std::ptr::null_mut(), no_torque),
                SphapticResult::NullPointer
            );
            sphaptic_watchdog_free(w);
        }
    }
}
