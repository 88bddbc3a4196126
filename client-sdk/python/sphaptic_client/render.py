"""Rendering every tick without waiting on the network: the answer model,
the force-rate limit and the device-side passivity observer and controller.

The Python counterpart of the Rust SDK's `Client::render`
(client-sdk/src/model.rs, client-sdk/src/passivity.rs and
proto/src/model.rs, proto/src/passivity.rs), following the protocol
document (docs/protocol.md, "The answer model"): a late tick renders the
newest answer's linearisation

    F(x, v) = force - K_d (x - device_position) - B_d (v - device_velocity),   |F| <= max_force,

at the tick's pose, as long as that answer is younger than its
`model_valid_s` and the client's own bound; every tick's force then passes
the passivity observer of the device's port (Hannaford & Ryu 2002), which
adds series damping bounded by the stated `max_damping` when the port has
created energy. Pure Python, no dependency: vectors are 3-tuples, matrices
row-major 9-tuples."""

import dataclasses
import enum
import math

from . import wire

# Shortest and longest time between two ticks (s) over which the port's
# observer integrates (client-sdk/src/passivity.rs, TICK_DT_RANGE).
TICK_DT_RANGE = (1e-5, 5e-2)
# Tolerance of the positive-semidefinite check of a model's matrices,
# relative to their largest entry.
PSD_TOLERANCE = 1e-9


def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _norm(a):
    return math.sqrt(_dot(a, a))


def _scale(a, s):
    return (a[0] * s, a[1] * s, a[2] * s)


def _mul(m, v):
    return tuple(m[3 * r] * v[0] + m[3 * r + 1] * v[1] + m[3 * r + 2] * v[2] for r in range(3))


def _finite(values):
    return all(math.isfinite(c) for c in values)


def symmetric_psd(m):
    """The symmetric part of the row-major 3x3 `m` if it is positive
    semidefinite (every principal minor at least zero, within
    PSD_TOLERANCE of the largest entry's scale), else None.

    The server sends symmetric positive semidefinite gains; the Rust SDK
    projects anything else onto the nearest such matrix
    (proto/src/model.rs, `psd_part`), this client refuses the model
    instead (the tick is then stale, never active)."""
    if not _finite(m):
        return None
    s = tuple(0.5 * (m[3 * r + c] + m[3 * c + r]) for r in range(3) for c in range(3))
    scale = max(abs(c) for c in s)
    if scale == 0.0:
        return s
    tol = PSD_TOLERANCE * scale
    a = lambda r, c: s[3 * r + c]  # noqa: E731
    minors = [a(0, 0), a(1, 1), a(2, 2)]
    for i, j in ((0, 1), (0, 2), (1, 2)):
        minors.append((a(i, i) * a(j, j) - a(i, j) ** 2) / scale)
    det = (
        a(0, 0) * (a(1, 1) * a(2, 2) - a(1, 2) * a(2, 1))
        - a(0, 1) * (a(1, 0) * a(2, 2) - a(1, 2) * a(2, 0))
        + a(0, 2) * (a(1, 0) * a(2, 1) - a(1, 1) * a(2, 0))
    )
    minors.append(det / scale**2)
    return s if all(x >= -tol for x in minors) else None


@dataclasses.dataclass(frozen=True)
class AnswerModel:
    """The linearisation an answer carries (docs/protocol.md, "The answer model")."""

    seq: int
    force: tuple  # N
    torque: tuple  # N m
    position: tuple  # m, the device position answered at
    velocity: tuple  # m/s, the device velocity answered at
    stiffness: tuple  # N/m, row-major 3x3, symmetric PSD
    damping: tuple  # N s/m, row-major 3x3, symmetric PSD
    max_force: float  # N
    valid_s: float  # s after arrival

    @classmethod
    def of(cls, f: wire.ContactForce):
        """The model of the wire answer `f`, or None when it has none
        (rejected, no validity, a non-finite field, gains not PSD)."""
        usable = (
            f.flags & wire.ForceFlags.REJECTED == 0
            and math.isfinite(f.model_valid_s)
            and f.model_valid_s > 0.0
            and math.isfinite(f.max_force)
            and f.max_force > 0.0
            and _finite(f.force)
            and _finite(f.torque)
            and _finite(f.device_position)
            and _finite(f.device_velocity)
        )
        if not usable:
            return None
        stiffness = symmetric_psd(tuple(f.stiffness))
        damping = symmetric_psd(tuple(f.damping))
        if stiffness is None or damping is None:
            return None
        return cls(
            seq=f.seq,
            force=tuple(f.force),
            torque=tuple(f.torque),
            position=tuple(f.device_position),
            velocity=tuple(f.device_velocity),
            stiffness=stiffness,
            damping=damping,
            max_force=f.max_force,
            valid_s=f.model_valid_s,
        )

    def force_at(self, x, v):
        """`F(x, v)` (N), scaled down to `max_force`; zero if not finite."""
        kx = _mul(self.stiffness, _sub(x, self.position))
        bv = _mul(self.damping, _sub(v, self.velocity))
        f = _sub(_sub(self.force, kx), bv)
        magnitude = _norm(f)
        if not math.isfinite(magnitude):
            return (0.0, 0.0, 0.0)
        if magnitude > self.max_force:
            f = _scale(f, self.max_force / magnitude)
        return f


class LatestModel:
    """The newest answer's model and when it arrived (client-sdk/src/model.rs,
    `LatestModel`), rendered only while younger than both `max_age` (s) and
    the answer's own `model_valid_s`."""

    def __init__(self, max_age: float):
        self.max_age = max_age
        self.newest = None  # (AnswerModel, arrival ns)

    def offer(self, f: wire.ContactForce, now_ns: int):
        """Keeps `f`'s model, received at `now_ns`, if it answers a later
        pose than the kept one and has a usable model."""
        if self.newest is not None and self.newest[0].seq >= f.seq:
            return
        model = AnswerModel.of(f)
        if model is not None:
            self.newest = (model, now_ns)

    def render(self, position, velocity, now_ns):
        """`(model, age_s, force)` of the kept model at `position` and
        `velocity` (the answer's when None: no damping change), or None if
        there is none or it is too old."""
        if self.newest is None:
            return None
        model, received = self.newest
        age = (now_ns - received) * 1e-9
        if age > min(self.max_age, model.valid_s):
            return None
        v = model.velocity if velocity is None else tuple(velocity)
        return model, age, model.force_at(tuple(position), v)


def rate_limited(previous, force, max_change):
    """`force` with its change from `previous` limited to `max_change` (N),
    the server's force-rate limit applied to a model-rendered tick."""
    change = _sub(force, previous)
    norm = _norm(change)
    if norm <= max_change or not math.isfinite(norm):
        return tuple(force)
    return tuple(p + c * max(max_change, 0.0) / norm for p, c in zip(previous, change))


class PassivityObserver:
    """The time-domain passivity observer and controller
    (proto/src/passivity.rs): the energy `E = -sum F . v dt` the port has
    absorbed, and the series damping `alpha = -E' / (|v|^2 dt)` (at most
    `max_damping`) that keeps `E'`, the energy this tick would leave, at
    zero when it would turn negative."""

    def __init__(self, max_damping: float, control: bool):
        self.energy = 0.0
        self.max_damping = max(max_damping, 0.0)
        self.control = control

    def damping(self, force, velocity, dt) -> float:
        if not self.control:
            return 0.0
        predicted = self.energy - _dot(force, velocity) * dt
        speed2_dt = _dot(velocity, velocity) * dt
        if predicted >= 0.0 or speed2_dt <= 0.0:
            return 0.0
        return min(-predicted / speed2_dt, self.max_damping)

    def observe(self, force, velocity, dt):
        self.energy -= _dot(force, velocity) * dt


@dataclasses.dataclass(frozen=True)
class PortTick:
    force: tuple  # N, within the tick's max_force
    damping: float  # N s/m added this tick
    energy: float  # J, the observer's energy after this tick


class DevicePort:
    """The passivity observer at the device's port (client-sdk/src/passivity.rs,
    `DevicePort`), fed one tick at a time with the device's pose and the
    force it is about to render. The device velocity is the pose's
    measured one when given, else the backward difference of this tick's
    position and the previous one over the ticks' time step."""

    def __init__(self, max_damping: float, control: bool):
        self.observer = PassivityObserver(max_damping, control)
        self._last = None  # (time ns, position)
        self.damped_ticks = 0

    def _motion(self, position, velocity, now_ns):
        if self._last is None:
            return None
        then, previous = self._last
        dt = (now_ns - then) * 1e-9
        if not TICK_DT_RANGE[0] <= dt <= TICK_DT_RANGE[1]:
            return None
        v = tuple(velocity) if velocity is not None else _scale(_sub(position, previous), 1.0 / dt)
        return (v, dt) if _finite(v) else None

    def tick(self, position, velocity, now_ns, force, max_force, limit=None) -> PortTick:
        """Adds the controller's damping to `force` when the port would
        create energy, scales it to `max_force`, passes it through `limit`
        (a function of the force, e.g. the rate limit) and books it."""
        motion = self._motion(position, velocity, now_ns)
        self._last = (now_ns, tuple(position)) if _finite(position) else None
        alpha = 0.0
        if motion is not None and max_force > 0.0:
            alpha = self.observer.damping(force, motion[0], motion[1])
        controlled = _sub(force, _scale(motion[0], alpha)) if alpha > 0.0 else tuple(force)
        magnitude = _norm(controlled)
        if magnitude > max(max_force, 0.0):
            controlled = _scale(controlled, max(max_force, 0.0) / magnitude)
        rendered = limit(controlled) if limit is not None else controlled
        if motion is not None:
            self.observer.observe(rendered, motion[0], motion[1])
        if alpha > 0.0:
            self.damped_ticks += 1
        return PortTick(force=tuple(rendered), damping=alpha, energy=self.observer.energy)


class Source(enum.Enum):
    """Where a rendered tick's force came from."""

    ANSWERED = "answered"  # the answer to this tick's pose came within the deadline
    MODEL = "model"  # late: the newest answer's model at this tick's pose
    STALE = "stale"  # late, no model young enough: zero force, for the watchdog


@dataclasses.dataclass(frozen=True)
class Tick:
    """One tick of `Client.render`."""

    seq: int  # seq the tick's pose was sent with
    force: tuple  # N, what the device gets
    torque: tuple  # N m, zero when stale
    source: Source
    model_seq: int  # seq of the answer whose force or model was rendered (0 when stale)
    model_age_s: float  # age of that model at this tick (0 when answered or stale)
    max_force: float  # N, this tick's limit (0 when stale or rejected)
    damping: float  # N s/m the device-side passivity controller added
    observer_energy: float  # J, the device-side observer's energy after this tick


@dataclasses.dataclass
class TickCounts:
    """Ticks of `Client.render` by source, and those the controller damped."""

    answered: int = 0
    model_rendered: int = 0
    stale: int = 0
    damped: int = 0
