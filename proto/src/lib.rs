//! Wire types and service names of the sphaptic protocol. The protocol as
//! a third party implements it (sizes, offsets, units, QoS limits,
//! handshake, event semantics, rejection rules, timeouts, versioning) is
//! `docs/protocol.md`; `proto/tests/protocol_doc.rs` checks its tables
//! against these types.
//!
//! Every type is `#[repr(C)]`, [`ZeroCopySend`] and made of fixed-size fields
//! only, so the C, C++ and Python bindings of iceoryx2 can speak it. The
//! iceoryx2 type name of every versioned type carries [`PROTOCOL_VERSION`]
//! (`sphaptic_v4_ProbePose`): a peer built against another version cannot
//! open the service at all (iceoryx2 answers `IncompatibleTypes`) and so can
//! never misread a sample. The handshake types [`HelloRequest`] and
//! [`HelloReply`] are the exception: their names and layouts are frozen across
//! versions, so a client learns the server's version before it opens anything
//! and both sides can report the mismatch in words.
//!
//! Field layout is explicit (largest alignment first, explicit `_reserved`
//! padding) so a C or ctypes mirror has no implicit padding to guess.

#[cfg(not(target_os = "linux"))]
compile_error!(
    "sphaptic runs on Linux only: its clock sleeps with clock_nanosleep on an absolute \
     CLOCK_MONOTONIC deadline, the haptic threads ask for SCHED_FIFO, the memory estimate \
     reads /proc, and only Linux is tested (README, Install)"
);

use iceoryx2::prelude::ZeroCopySend;

pub mod builders;
pub mod clock;
pub mod layout;
pub mod model;
pub mod passivity;
pub mod view;

/// Version of the versioned wire types. Bump it on any layout or meaning
/// change of a versioned type and change the `sphaptic_vN_` prefix of every
/// `#[type_name]` with it (the `type_names_carry_the_protocol_version` test
/// enforces the match).
pub const PROTOCOL_VERSION: u32 = 4;

/// Magic number in [`HelloRequest`] and [`HelloReply`]: ASCII `SPHP`.
pub const HELLO_MAGIC: u32 = u32::from_le_bytes(*b"SPHP");

/// Capacity of every fixed-size name field (bytes, UTF-8, NUL-padded).
pub const NAME_LEN: usize = 32;
/// Maximum number of active effects listed in [`ServerStatus`].
pub const MAX_EFFECTS: usize = 16;
/// Maximum number of timed stages listed in [`ServerStatus`].
pub const MAX_STAGES: usize = 16;
/// Capacity of [`ControlRequest::key`] (bytes).
pub const CONTROL_KEY_LEN: usize = 64;
/// Capacity of [`ControlRequest::value`] (bytes).
pub const CONTROL_VALUE_LEN: usize = 128;
/// Capacity of [`ControlReply::message`] (bytes).
pub const CONTROL_MESSAGE_LEN: usize = 248;

/// A fixed-size, NUL-padded UTF-8 name as it travels on the wire.
pub type NameBytes = [u8; NAME_LEN];

/// Bits of [`ProbePose::flags`].
pub mod pose_flags {
    /// `linear_velocity` and `angular_velocity` hold device-measured values;
    /// without this bit the server estimates velocity by finite differences.
    pub const HAS_VELOCITY: u32 = 1 << 0;
    /// `max_force`, `max_force_rate`, `max_stiffness` and `max_damping`
    /// hold the device's own limits ([`crate::DeviceLimits`]); the server
    /// renders within the stricter of them and the scene's device profile.
    /// Without this bit those fields are ignored.
    pub const HAS_LIMITS: u32 = 1 << 1;
}

/// Bits of [`ContactForce::flags`].
pub mod force_flags {
    /// The proxy touched the environment in this step.
    pub const IN_CONTACT: u32 = 1 << 0;
    /// The force was clamped to the device profile's maximum force or rate
    /// (the profile made stricter by the pose's stated limits).
    pub const CLAMPED: u32 = 1 << 1;
    /// The solver's contact model is older than the haptics `stale_after`:
    /// the force is relaxing towards zero.
    pub const MODEL_STALE: u32 = 1 << 2;
    /// The solver cannot keep sim time on wall time (real-time factor < 1).
    pub const SOLVER_BEHIND: u32 = 1 << 3;
    /// The pose was rejected (non-finite, unknown probe id, outside the
    /// workspace, too fast, stated limits not finite or below
    /// [`DeviceLimits::MIN_VALUE`]); the
    /// force is zero.
    pub const REJECTED: u32 = 1 << 4;
    /// The simulation is paused; the proxy holds the last model.
    pub const PAUSED: u32 = 1 << 5;
    /// The simulation diverged and is stopped until a reset: the force is
    /// zero (see [`status_flags::DIVERGED`]).
    pub const DIVERGED: u32 = 1 << 6;
}

/// Bits of [`ServerStatus::flags`].
pub mod status_flags {
    /// The simulation is paused by a control request.
    pub const PAUSED: u32 = 1 << 0;
    /// The solver cannot keep sim time on wall time.
    pub const SOLVER_BEHIND: u32 = 1 << 1;
    /// The simulation diverged and is stopped until a reset (the server's
    /// log says why); every force is zero meanwhile.
    pub const DIVERGED: u32 = 1 << 2;
}

/// Client → server, once per device tick: the device's pose.
///
/// Size 168 bytes, alignment 8.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("sphaptic_v4_ProbePose")]
pub struct ProbePose {
    /// Client sequence number; the answering [`ContactForce`] carries it back.
    pub seq: u64,
    /// Client monotonic clock (`CLOCK_MONOTONIC`) at publication (ns). The
    /// server takes the difference to the probe's previous pose as the
    /// proxy's time step (when in (0, 50 ms); clamped to [10 µs, 10 ms]) and
    /// measures the answer latency from it; 0 means unknown.
    pub client_time_ns: u64,
    /// Device tip position in the scene frame (m).
    pub position: [f64; 3],
    /// Device orientation as a unit quaternion `[w, x, y, z]`; checked for
    /// finiteness, otherwise unused by point probes.
    pub orientation: [f64; 4],
    /// Device-measured linear velocity (m/s); used only with
    /// [`pose_flags::HAS_VELOCITY`], but checked against the speed limit
    /// either way.
    pub linear_velocity: [f64; 3],
    /// Device-measured angular velocity (rad/s); checked for finiteness,
    /// otherwise unused.
    pub angular_velocity: [f64; 3],
    /// Largest force magnitude the device may be asked for (N); used only
    /// with [`pose_flags::HAS_LIMITS`] (then finite and at least
    /// [`DeviceLimits::MIN_VALUE`], or the pose is rejected), like the
    /// three limits after it.
    pub max_force: f64,
    /// Largest change of the force magnitude per second (N/s).
    pub max_force_rate: f64,
    /// Largest stiffness the device renders stably (N/m).
    pub max_stiffness: f64,
    /// Largest viscous damping the device renders stably (N·s/m).
    pub max_damping: f64,
    /// Which probe of the scene this device drives (0-based).
    pub probe_id: u32,
    /// Device button bitmask; the server ignores it today.
    pub buttons: u32,
    /// [`pose_flags`] bits.
    pub flags: u32,
    /// Explicit padding to a multiple of 8 bytes; always zero.
    pub _reserved: u32,
}

impl Default for ProbePose {
    /// Identity pose at the origin, at rest, `seq` 0, probe 0, no limits
    /// stated.
    fn default() -> Self {
        Self {
            seq: 0,
            client_time_ns: 0,
            position: [0.0; 3],
            orientation: [1.0, 0.0, 0.0, 0.0],
            linear_velocity: [0.0; 3],
            angular_velocity: [0.0; 3],
            max_force: 0.0,
            max_force_rate: 0.0,
            max_stiffness: 0.0,
            max_damping: 0.0,
            probe_id: 0,
            buttons: 0,
            flags: 0,
            _reserved: 0,
        }
    }
}

/// The limits a client states for its device, carried in every
/// [`ProbePose`] with [`pose_flags::HAS_LIMITS`]; the server renders within
/// the stricter of these and the scene's device profile, and answers the
/// force limit it used in [`ContactForce::max_force`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeviceLimits {
    /// Largest force magnitude (N).
    pub max_force: f64,
    /// Largest change of the force magnitude per second (N/s).
    pub max_force_rate: f64,
    /// Largest stiffness rendered stably (N/m).
    pub max_stiffness: f64,
    /// Largest viscous damping rendered stably (N·s/m).
    pub max_damping: f64,
}

impl DeviceLimits {
    /// The smallest value a stated limit may have (in its own unit): a
    /// force limit is compared with forces through their squared
    /// magnitudes, and below 1e-150 N those squares (< 1e-300) fall towards
    /// f64's subnormal range, where they lose the precision the comparison
    /// needs (the pose fuzzer found a stated 1.7e-158 N answered with a
    /// force 2.6e-9 of itself above it). No device's limit is near it.
    pub const MIN_VALUE: f64 = 1e-150;

    /// Whether every limit is finite and at least [`Self::MIN_VALUE`]
    /// (what the server accepts).
    pub fn is_valid(&self) -> bool {
        [
            self.max_force,
            self.max_force_rate,
            self.max_stiffness,
            self.max_damping,
        ]
        .iter()
        .all(|v| v.is_finite() && *v >= Self::MIN_VALUE)
    }

    /// The limits `pose` states (`None` without [`pose_flags::HAS_LIMITS`]).
    pub fn of(pose: &ProbePose) -> Option<Self> {
        (pose.flags & pose_flags::HAS_LIMITS != 0).then_some(Self {
            max_force: pose.max_force,
            max_force_rate: pose.max_force_rate,
            max_stiffness: pose.max_stiffness,
            max_damping: pose.max_damping,
        })
    }

    /// Writes these limits into `pose` and sets [`pose_flags::HAS_LIMITS`].
    pub fn state_in(&self, pose: &mut ProbePose) {
        pose.max_force = self.max_force;
        pose.max_force_rate = self.max_force_rate;
        pose.max_stiffness = self.max_stiffness;
        pose.max_damping = self.max_damping;
        pose.flags |= pose_flags::HAS_LIMITS;
    }
}

/// Server → client, one per received pose (rejected ones included): the
/// force to render, and the model of that force a client renders from when
/// a later answer is late (`docs/protocol.md`, "The answer model").
///
/// The model is the linearisation of the answered force in the device's
/// position and velocity about the answered pose:
/// `F(x, v) = force − stiffness (x − device_position) − damping (v − device_velocity)`,
/// `|F|` clamped to `max_force`, usable for `model_valid_s` seconds.
/// `stiffness` and `damping` are row-major 3×3, symmetric positive
/// semidefinite: the law is a conservative spring field plus a damper, so
/// rendering it adds no energy.
///
/// Size 328 bytes, alignment 8.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("sphaptic_v4_ContactForce")]
pub struct ContactForce {
    /// `seq` of the [`ProbePose`] this answers.
    pub seq: u64,
    /// Server monotonic clock (`CLOCK_MONOTONIC`) at publication (ns).
    pub server_time_ns: u64,
    /// Index of the solver step whose contact model produced the force.
    pub solver_step: u64,
    /// Simulated time of that step (s).
    pub sim_time: f64,
    /// The proxy's passivity observer energy (J): energy the coupling has
    /// absorbed from the device; non-negative while the coupling is passive.
    pub observer_energy: f64,
    /// Force to apply on the device (N), finite, within the device profile.
    pub force: [f64; 3],
    /// Torque to apply on the device (N·m); always zero for today's point
    /// probes.
    pub torque: [f64; 3],
    /// Proxy (virtual tool) position in the scene frame (m).
    pub proxy_position: [f64; 3],
    /// Device position the force was answered at (m): the pose's position
    /// (zero for a rejected pose).
    pub device_position: [f64; 3],
    /// Device velocity the force was answered at (m/s): the pose's measured
    /// velocity, or the server's filtered finite difference without
    /// [`pose_flags::HAS_VELOCITY`].
    pub device_velocity: [f64; 3],
    /// `−∂force/∂device_position` (N/m), row-major 3×3, symmetric PSD.
    pub stiffness: [f64; 9],
    /// `−∂force/∂device_velocity` (N·s/m), row-major 3×3, symmetric PSD.
    pub damping: [f64; 9],
    /// Largest force magnitude the server renders to this device (N): the
    /// stricter of the scene's device profile and the limit the pose
    /// stated; a force rendered from the model is clamped to it.
    pub max_force: f64,
    /// How long after its arrival the model may be rendered from (s); zero
    /// for a rejected pose (nothing to render).
    pub model_valid_s: f64,
    /// Probe id of the answered pose.
    pub probe_id: u32,
    /// [`force_flags`] bits.
    pub flags: u32,
}

impl Default for ContactForce {
    /// Zero force answering `seq` 0 of probe 0, with a zero model valid for
    /// no time.
    fn default() -> Self {
        Self {
            seq: 0,
            server_time_ns: 0,
            solver_step: 0,
            sim_time: 0.0,
            observer_energy: 0.0,
            force: [0.0; 3],
            torque: [0.0; 3],
            proxy_position: [0.0; 3],
            device_position: [0.0; 3],
            device_velocity: [0.0; 3],
            stiffness: [0.0; 9],
            damping: [0.0; 9],
            max_force: 0.0,
            model_valid_s: 0.0,
            probe_id: 0,
            flags: 0,
        }
    }
}

/// Server → anyone, about once a second: what the server is doing.
///
/// Size 1312 bytes, alignment 8.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("sphaptic_v4_ServerStatus")]
pub struct ServerStatus {
    /// Server monotonic clock at publication (ns).
    pub server_time_ns: u64,
    /// Number of particles in the simulation.
    pub particle_count: u64,
    /// Solver steps taken since start.
    pub solver_steps: u64,
    /// Accepted poses answered since start (rejected ones are counted in
    /// `rejected_poses` only).
    pub poses_answered: u64,
    /// Poses rejected since start (non-finite, bad id, outside the
    /// workspace, too fast).
    pub rejected_poses: u64,
    /// Answers flagged [`force_flags::MODEL_STALE`] since start.
    pub stale_answers: u64,
    /// Hello requests refused because of another protocol version.
    pub version_mismatches: u64,
    /// Simulated time (s).
    pub sim_time: f64,
    /// Solver steps per wall-clock second over the last report period (Hz).
    pub solver_rate_hz: f64,
    /// Poses answered per wall-clock second over the last report period (Hz).
    pub haptic_rate_hz: f64,
    /// Simulated seconds per wall-clock second over the last report period.
    pub real_time_factor: f64,
    /// Pressure-solver iterations per solver step over the last report
    /// period (divergence-free and constant-density solves together); zero
    /// for a method without a pressure solve (WCSPH).
    pub pressure_iterations: f64,
    /// Mean relative density error `(ρ − ρ0)/ρ0` of the fluid after the
    /// newest step (compression only, as the pressure solve measures it);
    /// zero for WCSPH.
    pub density_error: f64,
    /// Accumulated seconds per stage, parallel to `stage_names`.
    pub stage_seconds: [f64; MAX_STAGES],
    /// Names of the active effects (first `effect_count` entries).
    pub effect_names: [NameBytes; MAX_EFFECTS],
    /// Names of the timed stages (first `stage_count` entries).
    pub stage_names: [NameBytes; MAX_STAGES],
    /// The fluid's time integration (`wcsph`, `dfsph`; empty without fluid).
    pub fluid_method: NameBytes,
    /// [`PROTOCOL_VERSION`] of the server.
    pub protocol_version: u32,
    /// Probes with an accepted pose within the probe timeout (0.5 s).
    pub connected_probes: u32,
    /// Number of probes the scene has.
    pub max_probes: u32,
    /// Valid entries in `effect_names`.
    pub effect_count: u32,
    /// Valid entries in `stage_names` and `stage_seconds`.
    pub stage_count: u32,
    /// [`status_flags`] bits.
    pub flags: u32,
}

impl Default for ServerStatus {
    /// All counters zero, no effects or stages, this crate's protocol version.
    fn default() -> Self {
        Self {
            server_time_ns: 0,
            particle_count: 0,
            solver_steps: 0,
            poses_answered: 0,
            rejected_poses: 0,
            stale_answers: 0,
            version_mismatches: 0,
            sim_time: 0.0,
            solver_rate_hz: 0.0,
            haptic_rate_hz: 0.0,
            real_time_factor: 0.0,
            pressure_iterations: 0.0,
            density_error: 0.0,
            stage_seconds: [0.0; MAX_STAGES],
            effect_names: [[0; NAME_LEN]; MAX_EFFECTS],
            stage_names: [[0; NAME_LEN]; MAX_STAGES],
            fluid_method: [0; NAME_LEN],
            protocol_version: PROTOCOL_VERSION,
            connected_probes: 0,
            max_probes: 0,
            effect_count: 0,
            stage_count: 0,
            flags: 0,
        }
    }
}

impl ServerStatus {
    /// The active effect names as string slices.
    pub fn effects(&self) -> impl Iterator<Item = &str> {
        self.effect_names[..(self.effect_count as usize).min(MAX_EFFECTS)]
            .iter()
            .map(|n| decode_str(n))
    }

    /// `(stage name, accumulated seconds)` pairs.
    pub fn stages(&self) -> impl Iterator<Item = (&str, f64)> {
        let n = (self.stage_count as usize).min(MAX_STAGES);
        self.stage_names[..n]
            .iter()
            .zip(&self.stage_seconds[..n])
            .map(|(name, s)| (decode_str(name), *s))
    }
}

/// What a [`ControlRequest`] asks for (the value of [`ControlRequest::command`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum ControlCommand {
    /// Restore the scene's initial state.
    Reset = 1,
    /// Stop advancing sim time (the haptic loop keeps answering).
    Pause = 2,
    /// Resume advancing sim time.
    Resume = 3,
    /// Set the parameter `key` to `value` (scene keys such as `solver.cfl`).
    SetParameter = 4,
}

impl ControlCommand {
    /// Decodes the wire value; `None` for unknown commands.
    pub fn from_u32(value: u32) -> Option<Self> {
        match value {
            1 => Some(Self::Reset),
            2 => Some(Self::Pause),
            3 => Some(Self::Resume),
            4 => Some(Self::SetParameter),
            _ => None,
        }
    }
}

/// Client → server control command (request-response service `control`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("sphaptic_v4_ControlRequest")]
pub struct ControlRequest {
    /// A [`ControlCommand`] as `u32`.
    pub command: u32,
    /// Explicit padding; always zero.
    pub _reserved: u32,
    /// Parameter key for [`ControlCommand::SetParameter`] (NUL-padded UTF-8).
    pub key: [u8; CONTROL_KEY_LEN],
    /// Parameter value for [`ControlCommand::SetParameter`] (NUL-padded UTF-8).
    pub value: [u8; CONTROL_VALUE_LEN],
}

impl ControlRequest {
    /// A request without key or value.
    pub fn new(command: ControlCommand) -> Self {
        Self {
            command: command as u32,
            _reserved: 0,
            key: [0; CONTROL_KEY_LEN],
            value: [0; CONTROL_VALUE_LEN],
        }
    }

    /// A [`ControlCommand::SetParameter`] request. Fails if `key` or `value`
    /// does not fit its field.
    pub fn set_parameter(key: &str, value: &str) -> Result<Self, StringTooLong> {
        let mut request = Self::new(ControlCommand::SetParameter);
        request.key = encode_str(key)?;
        request.value = encode_str(value)?;
        Ok(request)
    }

    /// The key as a string slice.
    pub fn key_str(&self) -> &str {
        decode_str(&self.key)
    }

    /// The value as a string slice.
    pub fn value_str(&self) -> &str {
        decode_str(&self.value)
    }
}

/// Result codes of [`ControlReply::status`].
pub mod control_status {
    /// The command was applied.
    pub const OK: u32 = 0;
    /// The command number is not a [`super::ControlCommand`].
    pub const UNKNOWN_COMMAND: u32 = 1;
    /// The simulation refused the command (message says why).
    pub const REJECTED: u32 = 2;
    /// The server could not apply the command in time.
    pub const TIMEOUT: u32 = 3;
}

/// Server → client answer to a [`ControlRequest`].
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("sphaptic_v4_ControlReply")]
pub struct ControlReply {
    /// A [`control_status`] code.
    pub status: u32,
    /// Explicit padding; always zero.
    pub _reserved: u32,
    /// Human-readable detail (NUL-padded UTF-8), truncated to fit.
    pub message: [u8; CONTROL_MESSAGE_LEN],
}

impl ControlReply {
    /// A reply with `status` and `message` (truncated at a character
    /// boundary if too long).
    pub fn new(status: u32, message: &str) -> Self {
        Self {
            status,
            _reserved: 0,
            message: encode_str_truncated(message),
        }
    }

    /// The message as a string slice.
    pub fn message_str(&self) -> &str {
        decode_str(&self.message)
    }
}

/// Client → server handshake (request-response service `hello`). Frozen
/// across protocol versions: its type name carries no version.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("sphaptic_HelloRequest")]
pub struct HelloRequest {
    /// [`HELLO_MAGIC`].
    pub magic: u32,
    /// The client's [`PROTOCOL_VERSION`].
    pub protocol_version: u32,
    /// The client's process id (for the server's log).
    pub client_pid: u32,
    /// The probe the client intends to drive.
    pub probe_id: u32,
}

impl HelloRequest {
    /// The handshake of this crate's protocol version.
    pub fn new(probe_id: u32) -> Self {
        Self {
            magic: HELLO_MAGIC,
            protocol_version: PROTOCOL_VERSION,
            client_pid: std::process::id(),
            probe_id,
        }
    }
}

/// Server → client handshake answer. Frozen across protocol versions.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("sphaptic_HelloReply")]
pub struct HelloReply {
    /// [`HELLO_MAGIC`].
    pub magic: u32,
    /// The server's [`PROTOCOL_VERSION`].
    pub protocol_version: u32,
    /// 1 if the client may proceed (same version, valid probe id), else 0.
    pub accepted: u32,
    /// Number of probes the scene has.
    pub max_probes: u32,
}

/// A string did not fit its fixed-size wire field.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("string of {len} bytes does not fit a {capacity}-byte field")]
pub struct StringTooLong {
    /// Byte length of the string.
    pub len: usize,
    /// Capacity of the field.
    pub capacity: usize,
}

/// Copies `s` into a NUL-padded field of `N` bytes; fails if it is longer.
pub fn encode_str<const N: usize>(s: &str) -> Result<[u8; N], StringTooLong> {
    if s.len() > N {
        return Err(StringTooLong {
            len: s.len(),
            capacity: N,
        });
    }
    let mut out = [0; N];
    out[..s.len()].copy_from_slice(s.as_bytes());
    Ok(out)
}

/// Copies as much of `s` as fits (cut at a character boundary) into a
/// NUL-padded field of `N` bytes.
pub fn encode_str_truncated<const N: usize>(s: &str) -> [u8; N] {
    let mut end = s.len().min(N);
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    let mut out = [0; N];
    out[..end].copy_from_slice(&s.as_bytes()[..end]);
    out
}

/// The UTF-8 text of a NUL-padded field, up to the first NUL; invalid UTF-8
/// yields the longest valid prefix.
pub fn decode_str(bytes: &[u8]) -> &str {
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    match std::str::from_utf8(&bytes[..end]) {
        Ok(s) => s,
        Err(e) => std::str::from_utf8(&bytes[..e.valid_up_to()]).unwrap_or_default(),
    }
}

/// The services of one server instance: `sphaptic/<instance>/<service>`.
pub mod service {
    /// Longest accepted instance name (bytes).
    pub const MAX_INSTANCE_LEN: usize = 64;

    /// Publish-subscribe [`crate::ProbePose`] plus an event of the same name
    /// the client notifies after each pose (the server's haptic thread
    /// sleeps on it, then drains every waiting pose).
    pub const POSE: &str = "pose";
    /// Publish-subscribe [`crate::ContactForce`] plus an event of the same
    /// name the server notifies once per drained batch of poses (after a
    /// wake-up in which it answered at least one), not after each force:
    /// a listener reads every force waiting in its subscriber.
    pub const FORCE: &str = "force";
    /// Publish-subscribe [`crate::ServerStatus`].
    pub const STATUS: &str = "status";
    /// Request-response [`crate::ControlRequest`] → [`crate::ControlReply`].
    pub const CONTROL: &str = "control";
    /// Request-response [`crate::HelloRequest`] → [`crate::HelloReply`]
    /// (version-neutral handshake).
    pub const HELLO: &str = "hello";
    /// Publish-subscribe of view frames ([`crate::view::ViewHeader`] over
    /// `[`[`crate::view::ViewPoint`]`]`).
    pub const VIEW: &str = "view";
    /// Publish-subscribe of the view's surface connectivity
    /// ([`crate::view::ViewMeshHeader`] over `[`[`crate::view::ViewCell`]`]`).
    pub const VIEW_MESH: &str = "view_mesh";

    /// The instance name is not usable in a service name.
    #[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
    pub enum InstanceNameError {
        /// The name is empty.
        #[error("instance name is empty")]
        Empty,
        /// The name is longer than [`MAX_INSTANCE_LEN`] bytes.
        #[error("instance name {0:?} is longer than {MAX_INSTANCE_LEN} bytes")]
        TooLong(String),
        /// The name holds a character other than ASCII letters, digits, `-`, `_` and `.`.
        #[error("instance name {0:?} may only hold ASCII letters, digits, '-', '_' and '.'")]
        InvalidCharacter(String),
    }

    /// Checks an instance name: 1-64 ASCII letters, digits, `-`, `_`, `.`.
    pub fn validate_instance(instance: &str) -> Result<(), InstanceNameError> {
        if instance.is_empty() {
            return Err(InstanceNameError::Empty);
        }
        if instance.len() > MAX_INSTANCE_LEN {
            return Err(InstanceNameError::TooLong(instance.to_owned()));
        }
        if !instance
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_' || b == b'.')
        {
            return Err(InstanceNameError::InvalidCharacter(instance.to_owned()));
        }
        Ok(())
    }

    /// `sphaptic/<instance>/<service>` (call [`validate_instance`] first).
    pub fn name(instance: &str, service: &str) -> String {
        format!("sphaptic/{instance}/{service}")
    }
}

/// Quality-of-service limits both sides use, so `open_or_create` on either
/// side asks for the same (iceoryx2 treats them as minimums on open).
pub mod qos {
    /// Maximum clients (publishers of poses, subscribers of forces) per instance.
    pub const MAX_CLIENTS: usize = 16;
    /// Maximum iceoryx2 nodes attached to one service.
    pub const MAX_NODES: usize = 32;
    /// Buffered poses in the server's subscriber (oldest dropped on overflow).
    pub const POSE_BUFFER: usize = 16;
    /// Buffered forces in a client's subscriber (oldest dropped on overflow).
    pub const FORCE_BUFFER: usize = 16;
    /// Status history kept for late subscribers.
    pub const STATUS_HISTORY: usize = 1;
    /// Maximum viewers (subscribers of `view` and `view_mesh`) per instance.
    pub const MAX_VIEWERS: usize = 8;
    /// View frames buffered per viewer (oldest dropped on overflow) and
    /// kept as history; the mesh keeps one.
    pub const VIEW_BUFFER: usize = 2;
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::mem::{align_of, size_of};

    fn type_name<T: ZeroCopySend>() -> &'static str {
        // SAFETY: type_name only returns a static string.
        unsafe { <T as ZeroCopySend>::type_name() }
    }

    #[test]
    fn type_names_carry_the_protocol_version() {
        let prefix = format!("sphaptic_v{PROTOCOL_VERSION}_");
        for name in [
            type_name::<ProbePose>(),
            type_name::<ContactForce>(),
            type_name::<ServerStatus>(),
            type_name::<ControlRequest>(),
            type_name::<ControlReply>(),
        ] {
            assert!(name.starts_with(&prefix), "{name} lacks {prefix}");
        }
    }

    #[test]
    fn handshake_type_names_are_version_neutral() {
        assert_eq!(type_name::<HelloRequest>(), "sphaptic_HelloRequest");
        assert_eq!(type_name::<HelloReply>(), "sphaptic_HelloReply");
    }

    #[test]
    fn layouts_match_the_documented_c_layout() {
        assert_eq!((size_of::<ProbePose>(), align_of::<ProbePose>()), (168, 8));
        assert_eq!(
            (size_of::<ContactForce>(), align_of::<ContactForce>()),
            (328, 8)
        );
        assert_eq!(
            size_of::<ServerStatus>(),
            13 * 8 + MAX_STAGES * 8 + (MAX_EFFECTS + MAX_STAGES + 1) * NAME_LEN + 6 * 4
        );
        assert_eq!(size_of::<ControlRequest>(), 200);
        assert_eq!(size_of::<ControlReply>(), 256);
        assert_eq!(size_of::<HelloRequest>(), 16);
        assert_eq!(size_of::<HelloReply>(), 16);
    }

    #[test]
    fn strings_round_trip_and_overflow_is_reported() {
        let key: [u8; 8] = encode_str("cfl").unwrap();
        assert_eq!(decode_str(&key), "cfl");
        assert_eq!(
            encode_str::<4>("too long"),
            Err(StringTooLong {
                len: 8,
                capacity: 4
            })
        );
        let cut: [u8; 4] = encode_str_truncated("aéé");
        assert_eq!(decode_str(&cut), "aé");
    }

    #[test]
    fn stated_limits_must_be_finite_and_at_least_the_floor() {
        let ok = DeviceLimits {
            max_force: 1.0,
            max_force_rate: 400.0,
            max_stiffness: 800.0,
            max_damping: 4.0,
        };
        assert!(ok.is_valid());
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY, 1.7e-158, 0.99e-150] {
            assert!(
                !DeviceLimits {
                    max_force: bad,
                    ..ok
                }
                .is_valid(),
                "{bad}"
            );
            assert!(
                !DeviceLimits {
                    max_damping: bad,
                    ..ok
                }
                .is_valid(),
                "{bad}"
            );
        }
        assert!(
            DeviceLimits {
                max_force: DeviceLimits::MIN_VALUE,
                ..ok
            }
            .is_valid()
        );
    }

    #[test]
    fn control_commands_round_trip_through_u32() {
        for c in [
            ControlCommand::Reset,
            ControlCommand::Pause,
            ControlCommand::Resume,
            ControlCommand::SetParameter,
        ] {
            assert_eq!(ControlCommand::from_u32(c as u32), Some(c));
        }
        assert_eq!(ControlCommand::from_u32(99), None);
    }

    #[test]
    fn instance_names_are_validated() {
        assert!(service::validate_instance("lab-1.test_x").is_ok());
        assert_eq!(
            service::validate_instance(""),
            Err(service::InstanceNameError::Empty)
        );
        assert!(service::validate_instance("a/b").is_err());
        assert!(service::validate_instance(&"x".repeat(65)).is_err());
        assert_eq!(service::name("lab", service::POSE), "sphaptic/lab/pose");
    }
}
