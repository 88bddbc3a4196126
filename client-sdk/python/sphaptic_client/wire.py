"""The wire protocol: ctypes mirrors of the types, flags and limits of `proto/src/lib.rs`.

iceoryx2 matches a Python type to a Rust one by its `type_name()` (the Rust
`#[type_name]`), size and alignment, so each structure here mirrors its Rust
`#[repr(C)]` counterpart field for field; the Rust layout has no implicit
padding (explicit `_reserved` fields), so ctypes' natural alignment gives
the same offsets. This module needs nothing but the standard library: it
can be imported, and its layout checked, without iceoryx2.

The view types (`proto/src/view.rs`) are not mirrored here: only the viewer
(`viewer/sphaptic_view/wire.py`) reads them.
"""

import ctypes
import math
import enum

# proto::PROTOCOL_VERSION: carried by the type name of every versioned type.
PROTOCOL_VERSION = 4
# proto::HELLO_MAGIC: ASCII "SPHP", little-endian.
HELLO_MAGIC = int.from_bytes(b"SPHP", "little")

NAME_LEN = 32  # proto::NAME_LEN
MAX_EFFECTS = 16  # proto::MAX_EFFECTS
MAX_STAGES = 16  # proto::MAX_STAGES
CONTROL_KEY_LEN = 64  # proto::CONTROL_KEY_LEN
CONTROL_VALUE_LEN = 128  # proto::CONTROL_VALUE_LEN
CONTROL_MESSAGE_LEN = 248  # proto::CONTROL_MESSAGE_LEN
MIN_LIMIT = 1e-150  # proto::DeviceLimits::MIN_VALUE: the smallest stated device limit


class PoseFlags(enum.IntFlag):
    """Bits of `ProbePose.flags` (proto::pose_flags)."""

    # linear_velocity and angular_velocity hold device-measured values;
    # without this bit the server estimates velocity from the positions.
    HAS_VELOCITY = 1 << 0
    # max_force .. max_damping hold the device's own limits; the server
    # renders within the stricter of them and the scene's device profile.
    HAS_LIMITS = 1 << 1


class ForceFlags(enum.IntFlag):
    """Bits of `ContactForce.flags` (proto::force_flags)."""

    IN_CONTACT = 1 << 0  # the proxy touched the environment in this step
    CLAMPED = 1 << 1  # clamped to the device profile's force or force rate
    MODEL_STALE = 1 << 2  # the contact model is old: the force relaxes to zero
    SOLVER_BEHIND = 1 << 3  # the solver cannot keep sim time on wall time
    REJECTED = 1 << 4  # the pose was rejected (non-finite, outside, bad probe id): zero force
    PAUSED = 1 << 5  # the simulation is paused
    DIVERGED = 1 << 6  # the simulation diverged, stopped until a reset: zero force


class StatusFlags(enum.IntFlag):
    """Bits of `ServerStatus.flags` (proto::status_flags)."""

    PAUSED = 1 << 0
    SOLVER_BEHIND = 1 << 1
    DIVERGED = 1 << 2


class ControlCommand(enum.IntEnum):
    """`ControlRequest.command` (proto::ControlCommand)."""

    RESET = 1  # restore the scene's initial state
    PAUSE = 2  # stop advancing sim time (forces are still answered)
    RESUME = 3  # resume advancing sim time
    SET_PARAMETER = 4  # set the scene parameter `key` to `value`


class ControlStatus(enum.IntEnum):
    """`ControlReply.status` (proto::control_status)."""

    OK = 0
    UNKNOWN_COMMAND = 1
    REJECTED = 2  # the simulation refused the command (the message says why)
    TIMEOUT = 3  # the server could not apply it in time


# proto::service: the services of one instance are `sphaptic/<instance>/<service>`.
MAX_INSTANCE_LEN = 64
SERVICE_POSE = "pose"  # ProbePose, plus an event the client notifies after each pose
SERVICE_FORCE = "force"  # ContactForce, plus an event the server notifies
SERVICE_STATUS = "status"  # ServerStatus, about once a second
SERVICE_CONTROL = "control"  # request-response ControlRequest -> ControlReply
SERVICE_HELLO = "hello"  # request-response HelloRequest -> HelloReply


class Qos:
    """proto::qos and proto/src/builders.rs: the limits every service is made
    with. iceoryx2 treats what an opener asks for as minimums, so a client
    asks for exactly these (asking for more fails to open)."""

    MAX_CLIENTS = 16  # publishers of poses, subscribers of forces and status, control/hello clients
    MAX_NODES = 32
    POSE_BUFFER = 16
    FORCE_BUFFER = 16
    STATUS_HISTORY = 1
    # The server side of each service: one subscriber of poses (2 allowed),
    # one publisher of forces and status, one server of hello and control.
    SERVER_PORTS = 2
    # Notifiers and listeners of the pose and force events.
    EVENT_PORTS = MAX_CLIENTS + 2


def _versioned(name: str) -> str:
    return f"sphaptic_v{PROTOCOL_VERSION}_{name}"


Vec3 = ctypes.c_double * 3
Mat3 = ctypes.c_double * 9  # row-major 3x3
NameBytes = ctypes.c_uint8 * NAME_LEN


class ProbePose(ctypes.Structure):
    """Client -> server, once per device tick (proto::ProbePose, 168 bytes, align 8)."""

    _fields_ = [
        ("seq", ctypes.c_uint64),  # echoed by the answering ContactForce
        ("client_time_ns", ctypes.c_uint64),  # CLOCK_MONOTONIC at publication (ns)
        ("position", Vec3),  # device tip in the scene frame (m)
        ("orientation", ctypes.c_double * 4),  # unit quaternion [w, x, y, z]
        ("linear_velocity", Vec3),  # m/s, valid with PoseFlags.HAS_VELOCITY
        ("angular_velocity", Vec3),  # rad/s, valid with PoseFlags.HAS_VELOCITY
        ("max_force", ctypes.c_double),  # N, valid with PoseFlags.HAS_LIMITS
        ("max_force_rate", ctypes.c_double),  # N/s, with HAS_LIMITS
        ("max_stiffness", ctypes.c_double),  # N/m, with HAS_LIMITS
        ("max_damping", ctypes.c_double),  # N*s/m, with HAS_LIMITS
        ("probe_id", ctypes.c_uint32),
        ("buttons", ctypes.c_uint32),  # passed through
        ("flags", ctypes.c_uint32),  # PoseFlags
        ("_reserved", ctypes.c_uint32),  # always zero
    ]

    @staticmethod
    def type_name() -> str:
        return _versioned("ProbePose")


class ContactForce(ctypes.Structure):
    """Server -> client, one per received pose (proto::ContactForce, 328 bytes, align 8).

    From `device_position` to `model_valid_s`: the answer model, the force's
    linearisation about the answered pose (docs/protocol.md, "The answer model")."""

    _fields_ = [
        ("seq", ctypes.c_uint64),  # seq of the answered pose
        ("server_time_ns", ctypes.c_uint64),  # server CLOCK_MONOTONIC (ns)
        ("solver_step", ctypes.c_uint64),  # step whose contact model made the force
        ("sim_time", ctypes.c_double),  # simulated time of that step (s)
        ("observer_energy", ctypes.c_double),  # passivity observer energy (J)
        ("force", Vec3),  # force to apply on the device (N)
        ("torque", Vec3),  # torque to apply on the device (N m)
        ("proxy_position", Vec3),  # proxy position in the scene frame (m)
        ("device_position", Vec3),  # device position answered at (m)
        ("device_velocity", Vec3),  # device velocity answered at (m/s)
        ("stiffness", Mat3),  # -dforce/dposition, row-major, symmetric PSD (N/m)
        ("damping", Mat3),  # -dforce/dvelocity, row-major, symmetric PSD (N s/m)
        ("max_force", ctypes.c_double),  # clamp of a model-rendered force (N)
        ("model_valid_s", ctypes.c_double),  # how long the model may be rendered (s)
        ("probe_id", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),  # ForceFlags
    ]

    @staticmethod
    def type_name() -> str:
        return _versioned("ContactForce")


class ServerStatus(ctypes.Structure):
    """Server -> anyone, about once a second (proto::ServerStatus, 1312 bytes, align 8)."""

    _fields_ = [
        ("server_time_ns", ctypes.c_uint64),
        ("particle_count", ctypes.c_uint64),
        ("solver_steps", ctypes.c_uint64),
        ("poses_answered", ctypes.c_uint64),
        ("rejected_poses", ctypes.c_uint64),
        ("stale_answers", ctypes.c_uint64),
        ("version_mismatches", ctypes.c_uint64),
        ("sim_time", ctypes.c_double),  # s
        ("solver_rate_hz", ctypes.c_double),
        ("haptic_rate_hz", ctypes.c_double),
        ("real_time_factor", ctypes.c_double),
        ("pressure_iterations", ctypes.c_double),
        ("density_error", ctypes.c_double),
        ("stage_seconds", ctypes.c_double * MAX_STAGES),
        ("effect_names", NameBytes * MAX_EFFECTS),
        ("stage_names", NameBytes * MAX_STAGES),
        ("fluid_method", NameBytes),
        ("protocol_version", ctypes.c_uint32),
        ("connected_probes", ctypes.c_uint32),
        ("max_probes", ctypes.c_uint32),
        ("effect_count", ctypes.c_uint32),
        ("stage_count", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),  # StatusFlags
    ]

    @staticmethod
    def type_name() -> str:
        return _versioned("ServerStatus")


class ControlRequest(ctypes.Structure):
    """Client -> server control command (proto::ControlRequest, 200 bytes, align 4)."""

    _fields_ = [
        ("command", ctypes.c_uint32),  # ControlCommand
        ("_reserved", ctypes.c_uint32),
        ("key", ctypes.c_uint8 * CONTROL_KEY_LEN),  # NUL-padded UTF-8
        ("value", ctypes.c_uint8 * CONTROL_VALUE_LEN),  # NUL-padded UTF-8
    ]

    @staticmethod
    def type_name() -> str:
        return _versioned("ControlRequest")


class ControlReply(ctypes.Structure):
    """Server -> client answer to a ControlRequest (proto::ControlReply, 256 bytes, align 4)."""

    _fields_ = [
        ("status", ctypes.c_uint32),  # ControlStatus
        ("_reserved", ctypes.c_uint32),
        ("message", ctypes.c_uint8 * CONTROL_MESSAGE_LEN),  # NUL-padded UTF-8
    ]

    @staticmethod
    def type_name() -> str:
        return _versioned("ControlReply")


class HelloRequest(ctypes.Structure):
    """The handshake (proto::HelloRequest, 16 bytes): frozen across protocol versions."""

    _fields_ = [
        ("magic", ctypes.c_uint32),  # HELLO_MAGIC
        ("protocol_version", ctypes.c_uint32),
        ("client_pid", ctypes.c_uint32),
        ("probe_id", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return "sphaptic_HelloRequest"


class HelloReply(ctypes.Structure):
    """The handshake answer (proto::HelloReply, 16 bytes): frozen across protocol versions."""

    _fields_ = [
        ("magic", ctypes.c_uint32),
        ("protocol_version", ctypes.c_uint32),  # the server's
        ("accepted", ctypes.c_uint32),  # 1: same version and a valid probe id
        ("max_probes", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return "sphaptic_HelloReply"


# Every wire type, by its proto name.
TYPES = {
    "ProbePose": ProbePose,
    "ContactForce": ContactForce,
    "ServerStatus": ServerStatus,
    "ControlRequest": ControlRequest,
    "ControlReply": ControlReply,
    "HelloRequest": HelloRequest,
    "HelloReply": HelloReply,
}

# The layout proto documents and tests (proto/src/lib.rs,
# `layouts_match_the_documented_c_layout`); the Rust test e2e_python checks
# every field offset and constant against the Rust ones
# (`python -m sphaptic_client.layout`).
assert (ctypes.sizeof(ProbePose), ctypes.alignment(ProbePose)) == (168, 8)
assert (ctypes.sizeof(ContactForce), ctypes.alignment(ContactForce)) == (328, 8)
assert ctypes.sizeof(ServerStatus) == (
    13 * 8 + MAX_STAGES * 8 + (MAX_EFFECTS + MAX_STAGES + 1) * NAME_LEN + 6 * 4
)
assert ctypes.sizeof(ControlRequest) == 200
assert ctypes.sizeof(ControlReply) == 256
assert ctypes.sizeof(HelloRequest) == 16 and ctypes.sizeof(HelloReply) == 16


class StringTooLong(ValueError):
    """A string does not fit its fixed-size wire field (proto::StringTooLong)."""


def encode_str(text: str, capacity: int) -> bytes:
    """`text` as UTF-8, NUL-padded to `capacity` bytes; StringTooLong if longer."""
    data = text.encode("utf-8")
    if len(data) > capacity:
        raise StringTooLong(
            f"string of {len(data)} bytes does not fit a {capacity}-byte field"
        )
    return data.ljust(capacity, b"\0")


def decode_str(raw) -> str:
    """The UTF-8 text of a NUL-padded field up to its first NUL; invalid UTF-8
    yields the longest valid prefix (as proto::decode_str)."""
    data = bytes(raw).split(b"\0", 1)[0]
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        return data[: e.start].decode("utf-8")


class InvalidName(ValueError):
    """An instance name or iceoryx2 prefix that cannot be used."""


def validate_instance(instance: str) -> None:
    """proto::service::validate_instance: 1-64 ASCII letters, digits, '-', '_', '.'."""
    if not instance:
        raise InvalidName("instance name is empty")
    if len(instance.encode("utf-8")) > MAX_INSTANCE_LEN:
        raise InvalidName(f"instance name {instance!r} is longer than {MAX_INSTANCE_LEN} bytes")
    if not all(c.isascii() and (c.isalnum() or c in "-_.") for c in instance):
        raise InvalidName(
            f"instance name {instance!r} may only hold ASCII letters, digits, '-', '_' and '.'"
        )


def service_name(instance: str, service: str) -> str:
    """`sphaptic/<instance>/<service>` (proto::service::name)."""
    return f"sphaptic/{instance}/{service}"


def _vector(values, n: int, what: str):
    values = tuple(float(v) for v in values)
    if len(values) != n:
        raise ValueError(f"{what} needs {n} components, got {len(values)}")
    return values


def pose_message(
    seq: int,
    probe_id: int,
    position,
    velocity=None,
    *,
    orientation=(1.0, 0.0, 0.0, 0.0),
    angular_velocity=None,
    buttons: int = 0,
    client_time_ns: int = 0,
    limits=None,
) -> ProbePose:
    """The ProbePose a client publishes.

    `velocity` (m/s) is the device-measured linear velocity: given, the pose
    carries it with PoseFlags.HAS_VELOCITY set; None (the default) leaves the
    flag clear and the velocity fields zero, so the server estimates the
    velocity from successive positions instead of taking the probe to be at
    rest. `angular_velocity` (rad/s) travels only with a `velocity`.
    `limits`, if given, is the device's own (max_force N, max_force_rate N/s,
    max_stiffness N/m, max_damping N*s/m), each finite and at least
    MIN_LIMIT (1e-150, proto's DeviceLimits::MIN_VALUE), sent
    with PoseFlags.HAS_LIMITS: the server renders within the stricter of
    them and the scene's profile.
    """
    pose = ProbePose()
    pose.seq = seq
    pose.client_time_ns = client_time_ns
    pose.position[:] = _vector(position, 3, "position")
    pose.orientation[:] = _vector(orientation, 4, "orientation")
    pose.probe_id = probe_id
    pose.buttons = buttons
    if velocity is not None:
        pose.linear_velocity[:] = _vector(velocity, 3, "velocity")
        if angular_velocity is not None:
            pose.angular_velocity[:] = _vector(angular_velocity, 3, "angular_velocity")
        pose.flags = PoseFlags.HAS_VELOCITY
    elif angular_velocity is not None:
        raise ValueError("angular_velocity needs a velocity: HAS_VELOCITY covers both")
    if limits is not None:
        values = _vector(limits, 4, "limits")
        if not all(math.isfinite(v) and v >= MIN_LIMIT for v in values):
            raise ValueError(f"limits must be finite and at least {MIN_LIMIT}, got {values}")
        pose.max_force, pose.max_force_rate, pose.max_stiffness, pose.max_damping = values
        pose.flags |= PoseFlags.HAS_LIMITS
    return pose


def control_request(command: ControlCommand, key: str = "", value: str = "") -> ControlRequest:
    """A ControlRequest; StringTooLong if `key` or `value` does not fit."""
    request = ControlRequest()
    request.command = int(command)
    request.key[:] = encode_str(key, CONTROL_KEY_LEN)
    request.value[:] = encode_str(value, CONTROL_VALUE_LEN)
    return request


def layout() -> dict:
    """Size, alignment, type name and field offsets of every wire type (for
    checking them against the Rust types)."""
    out = {}
    for name, ctype in TYPES.items():
        out[name] = {
            "type_name": ctype.type_name(),
            "size": ctypes.sizeof(ctype),
            "align": ctypes.alignment(ctype),
            "fields": {f: getattr(ctype, f).offset for f, _ in ctype._fields_},
        }
    return out


def constants() -> dict:
    """Every constant of the protocol this module mirrors, by its proto path
    (for checking them against the Rust values)."""
    out = {
        "PROTOCOL_VERSION": PROTOCOL_VERSION,
        "HELLO_MAGIC": HELLO_MAGIC,
        "NAME_LEN": NAME_LEN,
        "MAX_EFFECTS": MAX_EFFECTS,
        "MAX_STAGES": MAX_STAGES,
        "CONTROL_KEY_LEN": CONTROL_KEY_LEN,
        "CONTROL_VALUE_LEN": CONTROL_VALUE_LEN,
        "CONTROL_MESSAGE_LEN": CONTROL_MESSAGE_LEN,
        "DeviceLimits::MIN_VALUE": MIN_LIMIT,
        "service::MAX_INSTANCE_LEN": MAX_INSTANCE_LEN,
        "service::POSE": SERVICE_POSE,
        "service::FORCE": SERVICE_FORCE,
        "service::STATUS": SERVICE_STATUS,
        "service::CONTROL": SERVICE_CONTROL,
        "service::HELLO": SERVICE_HELLO,
        "qos::MAX_CLIENTS": Qos.MAX_CLIENTS,
        "qos::MAX_NODES": Qos.MAX_NODES,
        "qos::POSE_BUFFER": Qos.POSE_BUFFER,
        "qos::FORCE_BUFFER": Qos.FORCE_BUFFER,
        "qos::STATUS_HISTORY": Qos.STATUS_HISTORY,
    }
    for prefix, flags in (
        ("pose_flags", PoseFlags),
        ("force_flags", ForceFlags),
        ("status_flags", StatusFlags),
        ("control_status", ControlStatus),
        ("ControlCommand", ControlCommand),
    ):
        for member in flags:
            out[f"{prefix}::{member.name}"] = int(member)
    return out

