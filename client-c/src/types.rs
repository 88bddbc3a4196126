//! The structs and constants of the C API and their conversions to and
//! from the SDK's wire types. They are the C ABI's own, not the wire's: a
//! protocol version that adds a field to the wire leaves them as they are.

use std::ffi::c_char;

use sphaptic_client::{ContactForce, ProbePose, ServerStatus, WaitMode};

use crate::error::{Failure, SphapticResult};

/// Bytes of `SphapticServerStatus::fluid_method`, its NUL included.
pub const SPHAPTIC_NAME_CAPACITY: usize = 33;
/// Bytes of `SphapticControlReply::message`, its NUL included.
pub const SPHAPTIC_MESSAGE_CAPACITY: usize = 249;

/// `SphapticPose::flags`: `linear_velocity` is measured and valid.
pub const SPHAPTIC_POSE_HAS_VELOCITY: u32 = 1 << 0;
/// `SphapticForce::flags`: the probe touches fluid, a body or a wall.
pub const SPHAPTIC_FORCE_IN_CONTACT: u32 = 1 << 0;
/// `SphapticForce::flags`: the force was clamped to the device's limit.
pub const SPHAPTIC_FORCE_CLAMPED: u32 = 1 << 1;
/// `SphapticForce::flags`: the contact model is older than expected.
pub const SPHAPTIC_FORCE_MODEL_STALE: u32 = 1 << 2;
/// `SphapticForce::flags`: the solver runs behind real time.
pub const SPHAPTIC_FORCE_SOLVER_BEHIND: u32 = 1 << 3;
/// `SphapticForce::flags`: the pose was rejected; the force is zero.
pub const SPHAPTIC_FORCE_REJECTED: u32 = 1 << 4;
/// `SphapticForce::flags`: the simulation is paused.
pub const SPHAPTIC_FORCE_PAUSED: u32 = 1 << 5;
/// `SphapticForce::flags`: the simulation diverged; zero force until a reset.
pub const SPHAPTIC_FORCE_DIVERGED: u32 = 1 << 6;
/// `SphapticForce::flags`, set by `sphaptic_render` only (never by the
/// server): the answer was late and this force is the newest answer's model
/// at this tick's pose; `seq` is that answer's.
pub const SPHAPTIC_FORCE_FROM_MODEL: u32 = 1 << 16;
/// `SphapticServerStatus::flags`: the simulation is paused.
pub const SPHAPTIC_STATUS_PAUSED: u32 = 1 << 0;
/// `SphapticServerStatus::flags`: the solver runs behind real time.
pub const SPHAPTIC_STATUS_SOLVER_BEHIND: u32 = 1 << 1;
/// `SphapticServerStatus::flags`: the simulation diverged.
pub const SPHAPTIC_STATUS_DIVERGED: u32 = 1 << 2;

/// How `sphaptic_exchange` waits for its answer (`SphapticOptions::wait_mode`).
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SphapticWaitMode {
    /// Poll until the answer or the deadline (lowest latency, burns the core
    /// for the round trip).
    Spin = 0,
    /// Sleep on the server's force event between polls.
    Event = 1,
}

impl SphapticWaitMode {
    /// The SDK's wait mode for the C value `mode`.
    pub(crate) fn decode(mode: u32) -> Result<WaitMode, Failure> {
        match mode {
            m if m == Self::Spin as u32 => Ok(WaitMode::Spin),
            m if m == Self::Event as u32 => Ok(WaitMode::Event),
            m => Err(Failure::new(
                SphapticResult::InvalidArgument,
                format!("wait_mode {m} is not a SphapticWaitMode"),
            )),
        }
    }
}

/// What `sphaptic_control` asks the server for; the values are the wire's.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SphapticControlCommand {
    /// Restore the scene's initial state.
    Reset = 1,
    /// Stop advancing sim time (forces are still answered).
    Pause = 2,
    /// Resume advancing sim time.
    Resume = 3,
    /// Set the scene parameter `key` to `value` (e.g. `solver.cfl`).
    SetParameter = 4,
}

/// `SphapticControlReply::status` values; the values are the wire's.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SphapticControlStatus {
    /// The command was applied.
    Ok = 0,
    /// The server does not know the command.
    UnknownCommand = 1,
    /// The simulation refused the command (the message says why).
    Rejected = 2,
    /// The server could not apply the command in time.
    Timeout = 3,
}

/// How to connect; `sphaptic_options_default()` (or zero-initialising)
/// gives the SDK's defaults.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct SphapticOptions {
    /// Server instance (`sphaptic-server serve --instance NAME`); NULL:
    /// `"default"`.
    pub instance: *const c_char,
    /// iceoryx2 file prefix, as the server's `--iox2-prefix`; NULL:
    /// iceoryx2's default.
    pub iceoryx2_prefix: *const c_char,
    /// The probe this client drives (0-based).
    pub probe_id: u32,
    /// A `SphapticWaitMode` (0: `SPHAPTIC_WAIT_MODE_SPIN`).
    pub wait_mode: u32,
    /// How long the handshake may take (µs); 0: the SDK's default (2 s).
    pub connect_timeout_us: u64,
    /// The device's own force limit (N), stated in every pose
    /// (`docs/protocol.md`, "Device limits"): the server renders within the
    /// stricter of these four and the scene's profile. All four zero: none
    /// stated; otherwise all four must be finite and at least 1e-150
    /// (`SPHAPTIC_RESULT_INVALID_ARGUMENT`).
    pub max_force: f64,
    /// The device's limit on the change of the force norm (N/s).
    pub max_force_rate: f64,
    /// The largest stiffness the device renders stably (N/m).
    pub max_stiffness: f64,
    /// The largest damping the device renders stably (N·s/m).
    pub max_damping: f64,
}

impl SphapticOptions {
    /// The device limits these options state (`None` when all four are
    /// zero).
    pub(crate) fn device_limits(&self) -> Option<sphaptic_client::DeviceLimits> {
        let limits = sphaptic_client::DeviceLimits {
            max_force: self.max_force,
            max_force_rate: self.max_force_rate,
            max_stiffness: self.max_stiffness,
            max_damping: self.max_damping,
        };
        let none = [
            limits.max_force,
            limits.max_force_rate,
            limits.max_stiffness,
            limits.max_damping,
        ]
        .iter()
        .all(|v| *v == 0.0);
        (!none).then_some(limits)
    }
}

impl Default for SphapticOptions {
    /// Everything NULL or zero: the SDK's defaults.
    fn default() -> Self {
        Self {
            instance: std::ptr::null(),
            iceoryx2_prefix: std::ptr::null(),
            probe_id: 0,
            wait_mode: SphapticWaitMode::Spin as u32,
            connect_timeout_us: 0,
            max_force: 0.0,
            max_force_rate: 0.0,
            max_stiffness: 0.0,
            max_damping: 0.0,
        }
    }
}

/// From a device's axes and units to the scene's (the Rust SDK's
/// `WorkspaceMap`): `x_scene = rotation · (scale · x_device) + offset`;
/// forces and torques come back by the inverse rotation alone. Fill it
/// yourself or take `sphaptic_map_identity()` /
/// `sphaptic_map_y_up_millimetres()`; the map calls refuse a `rotation`
/// that is not a proper rotation, a `scale` not finite and positive or an
/// `offset` not finite (`SPHAPTIC_RESULT_INVALID_ARGUMENT`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SphapticWorkspaceMap {
    /// The rotation, row-major (device → scene).
    pub rotation: [f64; 9],
    /// Scene metres per device unit (1e-3 for millimetres).
    pub scale: f64,
    /// Scene position of the device's origin (m).
    pub offset: [f64; 3],
}

impl SphapticWorkspaceMap {
    /// The C form of `map`.
    pub(crate) fn of(map: &sphaptic_client::WorkspaceMap) -> Self {
        let r = map.rotation();
        Self {
            rotation: std::array::from_fn(|i| r[i / 3][i % 3]),
            scale: map.scale(),
            offset: map.offset(),
        }
    }

    /// The SDK's map, checked.
    pub(crate) fn to_sdk(self) -> Result<sphaptic_client::WorkspaceMap, Failure> {
        let r = self.rotation;
        sphaptic_client::WorkspaceMap::new(
            [[r[0], r[1], r[2]], [r[3], r[4], r[5]], [r[6], r[7], r[8]]],
            self.scale,
            self.offset,
        )
        .map_err(|e| Failure::new(SphapticResult::InvalidArgument, format!("map: {e}")))
    }
}

/// The device's pose, in the scene frame (z up, metres).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SphapticPose {
    /// Tip position (m).
    pub position: [f64; 3],
    /// Orientation as a unit quaternion `[w, x, y, z]`.
    pub orientation: [f64; 4],
    /// Measured linear velocity (m/s); used only with
    /// `SPHAPTIC_POSE_HAS_VELOCITY` in `flags`.
    pub linear_velocity: [f64; 3],
    /// Measured angular velocity (rad/s).
    pub angular_velocity: [f64; 3],
    /// `CLOCK_MONOTONIC` at the reading (ns, `sphaptic_now_ns()`); 0: the
    /// time of sending.
    pub client_time_ns: u64,
    /// Device button bitmask.
    pub buttons: u32,
    /// `SPHAPTIC_POSE_*` bits.
    pub flags: u32,
}

impl From<&ProbePose> for SphapticPose {
    fn from(p: &ProbePose) -> Self {
        Self {
            position: p.position,
            orientation: p.orientation,
            linear_velocity: p.linear_velocity,
            angular_velocity: p.angular_velocity,
            client_time_ns: p.client_time_ns,
            buttons: p.buttons,
            flags: p.flags,
        }
    }
}

impl From<&SphapticPose> for ProbePose {
    /// The wire pose; `seq` and `probe_id` are the client's to set.
    fn from(p: &SphapticPose) -> Self {
        Self {
            position: p.position,
            orientation: p.orientation,
            linear_velocity: p.linear_velocity,
            angular_velocity: p.angular_velocity,
            client_time_ns: p.client_time_ns,
            buttons: p.buttons,
            flags: p.flags,
            ..ProbePose::default()
        }
    }
}

/// The server's answer to one pose: the force to render.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SphapticForce {
    /// Force to apply on the device (N, scene frame); always finite.
    pub force: [f64; 3],
    /// Torque to apply on the device (N·m); always finite.
    pub torque: [f64; 3],
    /// The proxy (virtual tool) position (m).
    pub proxy_position: [f64; 3],
    /// Simulated time of the solver step behind the force (s).
    pub sim_time: f64,
    /// The coupling's passivity observer energy (J).
    pub observer_energy: f64,
    /// The `seq` of the pose this answers (`sphaptic_send_pose`'s).
    pub seq: u64,
    /// Server `CLOCK_MONOTONIC` at publication (ns).
    pub server_time_ns: u64,
    /// Solver step whose contact model produced the force.
    pub solver_step: u64,
    /// The probe answered.
    pub probe_id: u32,
    /// `SPHAPTIC_FORCE_*` bits.
    pub flags: u32,
}

impl SphapticForce {
    /// The C form of the wire answer `f`, field by field.
    pub(crate) fn from_wire(f: &ContactForce) -> Self {
        Self {
            force: f.force,
            torque: f.torque,
            proxy_position: f.proxy_position,
            sim_time: f.sim_time,
            observer_energy: f.observer_energy,
            seq: f.seq,
            server_time_ns: f.server_time_ns,
            solver_step: f.solver_step,
            probe_id: f.probe_id,
            flags: f.flags,
        }
    }

    /// Writes the C form of `f` to `out`; a non-finite force or torque is
    /// written as zero and fails with `NonFiniteAnswer`.
    pub(crate) fn write_checked(f: &ContactForce, out: &mut Self) -> Result<(), Failure> {
        *out = Self::from_wire(f);
        if out.is_finite() {
            return Ok(());
        }
        out.force = [0.0; 3];
        out.torque = [0.0; 3];
        Err(Failure::new(
            SphapticResult::NonFiniteAnswer,
            format!(
                "the answer to pose {} held a non-finite force {:?} or torque {:?}; zero written",
                f.seq, f.force, f.torque
            ),
        ))
    }

    /// Whether force and torque are finite.
    pub(crate) fn is_finite(&self) -> bool {
        self.force.iter().chain(&self.torque).all(|c| c.is_finite())
    }

    /// The wire answer the SDK's watchdog judges (force, torque, seq, flags).
    pub(crate) fn to_wire(self) -> ContactForce {
        ContactForce {
            seq: self.seq,
            server_time_ns: self.server_time_ns,
            solver_step: self.solver_step,
            sim_time: self.sim_time,
            observer_energy: self.observer_energy,
            force: self.force,
            torque: self.torque,
            proxy_position: self.proxy_position,
            probe_id: self.probe_id,
            flags: self.flags,
            ..ContactForce::default()
        }
    }
}

/// Ticks of `sphaptic_render` by where their force came from, since
/// connecting.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SphapticTickCounts {
    /// Ticks answered within their deadline.
    pub answered: u64,
    /// Late ticks rendered from the newest answer's model.
    pub model_rendered: u64,
    /// Late ticks without a young enough model (`SPHAPTIC_RESULT_TIMEOUT`).
    pub stale: u64,
    /// Ticks (of any source) on which the device-side passivity controller
    /// added damping (only with stated device limits: it is bounded by
    /// their `max_damping`).
    pub damped: u64,
}

impl From<sphaptic_client::TickCounts> for SphapticTickCounts {
    fn from(c: sphaptic_client::TickCounts) -> Self {
        Self {
            answered: c.answered,
            model_rendered: c.model_rendered,
            stale: c.stale,
            damped: c.damped,
        }
    }
}

/// What the server reports about once a second (the effect and stage
/// tables of the wire's status are not carried).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SphapticServerStatus {
    /// Server `CLOCK_MONOTONIC` at publication (ns).
    pub server_time_ns: u64,
    /// Particles in the simulation.
    pub particle_count: u64,
    /// Solver steps since start.
    pub solver_steps: u64,
    /// Accepted poses answered since start.
    pub poses_answered: u64,
    /// Poses rejected since start.
    pub rejected_poses: u64,
    /// Answers flagged `SPHAPTIC_FORCE_MODEL_STALE` since start.
    pub stale_answers: u64,
    /// Handshakes refused for another protocol version.
    pub version_mismatches: u64,
    /// Simulated time (s).
    pub sim_time: f64,
    /// Solver steps per wall-clock second (Hz).
    pub solver_rate_hz: f64,
    /// Poses answered per wall-clock second (Hz).
    pub haptic_rate_hz: f64,
    /// Simulated seconds per wall-clock second.
    pub real_time_factor: f64,
    /// Pressure-solver iterations per step (0 without a pressure solve).
    pub pressure_iterations: f64,
    /// Mean relative density error of the fluid (0 for WCSPH).
    pub density_error: f64,
    /// The server's protocol version.
    pub protocol_version: u32,
    /// Probes with an accepted pose within the last 0.5 s.
    pub connected_probes: u32,
    /// Probes the scene has.
    pub max_probes: u32,
    /// `SPHAPTIC_STATUS_*` bits.
    pub flags: u32,
    /// The fluid's method (`wcsph`, `dfsph`; empty without fluid),
    /// NUL-terminated.
    pub fluid_method: [c_char; SPHAPTIC_NAME_CAPACITY],
}

impl From<&ServerStatus> for SphapticServerStatus {
    fn from(s: &ServerStatus) -> Self {
        Self {
            server_time_ns: s.server_time_ns,
            particle_count: s.particle_count,
            solver_steps: s.solver_steps,
            poses_answered: s.poses_answered,
            rejected_poses: s.rejected_poses,
            stale_answers: s.stale_answers,
            version_mismatches: s.version_mismatches,
            sim_time: s.sim_time,
            solver_rate_hz: s.solver_rate_hz,
            haptic_rate_hz: s.haptic_rate_hz,
            real_time_factor: s.real_time_factor,
            pressure_iterations: s.pressure_iterations,
            density_error: s.density_error,
            protocol_version: s.protocol_version,
            connected_probes: s.connected_probes,
            max_probes: s.max_probes,
            flags: s.flags,
            fluid_method: c_string(sphaptic_proto::decode_str(&s.fluid_method)),
        }
    }
}

/// The server's reply to `sphaptic_control`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SphapticControlReply {
    /// A `SphapticControlStatus` value.
    pub status: u32,
    /// The server's detail, NUL-terminated.
    pub message: [c_char; SPHAPTIC_MESSAGE_CAPACITY],
}

/// `s` cut to fit `N - 1` bytes (at a character boundary) and NUL-terminated.
pub(crate) fn c_string<const N: usize>(s: &str) -> [c_char; N] {
    let mut end = s.len().min(N - 1);
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    let mut out = [0; N];
    for (o, &b) in out.iter_mut().zip(&s.as_bytes()[..end]) {
        *o = b as c_char;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use sphaptic_client::{ControlCommand, force_flags, pose_flags};
    use sphaptic_proto::{CONTROL_MESSAGE_LEN, NAME_LEN, control_status, status_flags};

    #[test]
    fn constants_match_the_wire() {
        assert_eq!(SPHAPTIC_NAME_CAPACITY, NAME_LEN + 1);
        assert_eq!(SPHAPTIC_MESSAGE_CAPACITY, CONTROL_MESSAGE_LEN + 1);
        assert_eq!(SPHAPTIC_POSE_HAS_VELOCITY, pose_flags::HAS_VELOCITY);
        let force = [
            (SPHAPTIC_FORCE_IN_CONTACT, force_flags::IN_CONTACT),
            (SPHAPTIC_FORCE_CLAMPED, force_flags::CLAMPED),
            (SPHAPTIC_FORCE_MODEL_STALE, force_flags::MODEL_STALE),
            (SPHAPTIC_FORCE_SOLVER_BEHIND, force_flags::SOLVER_BEHIND),
            (SPHAPTIC_FORCE_REJECTED, force_flags::REJECTED),
            (SPHAPTIC_FORCE_PAUSED, force_flags::PAUSED),
            (SPHAPTIC_FORCE_DIVERGED, force_flags::DIVERGED),
            (SPHAPTIC_STATUS_PAUSED, status_flags::PAUSED),
            (SPHAPTIC_STATUS_SOLVER_BEHIND, status_flags::SOLVER_BEHIND),
            (SPHAPTIC_STATUS_DIVERGED, status_flags::DIVERGED),
        ];
        for (c, wire) in force {
            assert_eq!(c, wire);
        }
        for (c, wire) in [
            (SphapticControlCommand::Reset, ControlCommand::Reset),
            (SphapticControlCommand::Pause, ControlCommand::Pause),
            (SphapticControlCommand::Resume, ControlCommand::Resume),
            (
                SphapticControlCommand::SetParameter,
                ControlCommand::SetParameter,
            ),
        ] {
            assert_eq!(ControlCommand::from_u32(c as u32), Some(wire));
        }
        for (c, wire) in [
            (SphapticControlStatus::Ok, control_status::OK),
            (
                SphapticControlStatus::UnknownCommand,
                control_status::UNKNOWN_COMMAND,
            ),
            (SphapticControlStatus::Rejected, control_status::REJECTED),
            (SphapticControlStatus::Timeout, control_status::TIMEOUT),
        ] {
            assert_eq!(c as u32, wire);
        }
    }

    #[test]
    fn poses_and_forces_convert_field_by_field() {
        let wire = ProbePose {
            position: [1.0, 2.0, 3.0],
            orientation: [0.0, 1.0, 0.0, 0.0],
            linear_velocity: [4.0, 5.0, 6.0],
            angular_velocity: [7.0, 8.0, 9.0],
            client_time_ns: 10,
            buttons: 11,
            flags: pose_flags::HAS_VELOCITY,
            ..ProbePose::default()
        };
        assert_eq!(ProbePose::from(&SphapticPose::from(&wire)), wire);
        let answer = ContactForce {
            seq: 1,
            server_time_ns: 2,
            solver_step: 3,
            sim_time: 4.0,
            observer_energy: 5.0,
            force: [6.0, 7.0, 8.0],
            torque: [9.0, 10.0, 11.0],
            proxy_position: [12.0, 13.0, 14.0],
            probe_id: 15,
            flags: 16,
            ..ContactForce::default()
        };
        let mut out = SphapticForce::from_wire(&ContactForce::default());
        SphapticForce::write_checked(&answer, &mut out).unwrap();
        // The answer's model stays with the SDK (`sphaptic_render` renders it).
        assert_eq!(out.to_wire(), answer);
    }

    #[test]
    fn a_non_finite_answer_is_written_as_zero_force() {
        let answer = ContactForce {
            force: [1.0, f64::NAN, 0.0],
            torque: [f64::INFINITY, 0.0, 0.0],
            seq: 7,
            ..ContactForce::default()
        };
        let mut out = SphapticForce::from_wire(&ContactForce::default());
        let failure = SphapticForce::write_checked(&answer, &mut out).unwrap_err();
        assert_eq!(failure.code, SphapticResult::NonFiniteAnswer);
        assert_eq!((out.force, out.torque, out.seq), ([0.0; 3], [0.0; 3], 7));
    }

    #[test]
    fn c_strings_are_cut_at_a_character_and_terminated() {
        let s: [c_char; 4] = c_string("aé€");
        assert_eq!(s.map(|c| c as u8), [b'a', 0xc3, 0xa9, 0]);
        assert_eq!(c_string::<4>("ab").map(|c| c as u8), [b'a', b'b', 0, 0]);
    }
}
