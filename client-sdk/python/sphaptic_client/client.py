"""`Client`: the handshake, pose-for-force exchanges, status and control with
one server instance, over iceoryx2's Python package."""

import ctypes
import dataclasses
import os
import time

import iceoryx2 as iox2

from . import render as _render
from . import wire
from .render import Source, Tick, TickCounts
from .wire import ControlCommand, ControlStatus, Qos


class SphapticError(Exception):
    """Base of every error this client raises."""


class ServerNotFound(SphapticError):
    """No server of this instance (and iceoryx2 prefix) answered the handshake in time."""


class IncompatibleProtocol(SphapticError):
    """The server speaks another protocol version; nothing versioned was opened."""

    def __init__(self, server: int, client: int):
        super().__init__(f"server speaks protocol v{server}, this client v{client}")
        self.server = server
        self.client = client


class ProbeRefused(SphapticError):
    """The server's scene has no such probe."""

    def __init__(self, probe_id: int, max_probes: int):
        super().__init__(
            f"probe {probe_id} refused: the server has {max_probes} probe(s)"
        )
        self.probe_id = probe_id
        self.max_probes = max_probes


class ServerGone(SphapticError):
    """Nobody subscribes to poses any more: the server has shut down."""


class SphapticTimeout(SphapticError):
    """No status or control reply arrived within the timeout."""


class ControlRefused(SphapticError):
    """The server answered a control request with a status other than OK."""

    def __init__(self, reply: "ControlResult"):
        super().__init__(f"control refused ({reply.status.name}): {reply.message}")
        self.reply = reply


@dataclasses.dataclass(frozen=True)
class Force:
    """The server's answer to one pose (proto::ContactForce), in SI units."""

    seq: int
    probe_id: int
    force: tuple  # N
    torque: tuple  # N m
    proxy_position: tuple  # m
    flags: wire.ForceFlags
    solver_step: int
    sim_time: float  # s
    observer_energy: float  # J
    server_time_ns: int
    round_trip_s: float  # publication of the pose to reception of this answer
    max_force: float  # N: the force limit used (the scene's profile or the stated limit, the stricter)

    @classmethod
    def from_wire(cls, f: wire.ContactForce, round_trip_s: float) -> "Force":
        return cls(
            seq=f.seq,
            probe_id=f.probe_id,
            force=tuple(f.force),
            torque=tuple(f.torque),
            proxy_position=tuple(f.proxy_position),
            flags=wire.ForceFlags(f.flags),
            solver_step=f.solver_step,
            sim_time=f.sim_time,
            observer_energy=f.observer_energy,
            server_time_ns=f.server_time_ns,
            round_trip_s=round_trip_s,
            max_force=f.max_force,
        )


@dataclasses.dataclass(frozen=True)
class Status:
    """What the server publishes about once a second (proto::ServerStatus)."""

    server_time_ns: int
    particle_count: int
    solver_steps: int
    poses_answered: int
    rejected_poses: int
    stale_answers: int
    version_mismatches: int
    sim_time: float  # s
    solver_rate_hz: float
    haptic_rate_hz: float
    real_time_factor: float
    pressure_iterations: float
    density_error: float
    effects: tuple  # names of the active effects
    stages: dict  # stage name -> accumulated seconds
    fluid_method: str
    protocol_version: int
    connected_probes: int
    max_probes: int
    flags: wire.StatusFlags

    @property
    def paused(self) -> bool:
        return bool(self.flags & wire.StatusFlags.PAUSED)

    @classmethod
    def from_wire(cls, s: wire.ServerStatus) -> "Status":
        n_effects = min(s.effect_count, wire.MAX_EFFECTS)
        n_stages = min(s.stage_count, wire.MAX_STAGES)
        return cls(
            server_time_ns=s.server_time_ns,
            particle_count=s.particle_count,
            solver_steps=s.solver_steps,
            poses_answered=s.poses_answered,
            rejected_poses=s.rejected_poses,
            stale_answers=s.stale_answers,
            version_mismatches=s.version_mismatches,
            sim_time=s.sim_time,
            solver_rate_hz=s.solver_rate_hz,
            haptic_rate_hz=s.haptic_rate_hz,
            real_time_factor=s.real_time_factor,
            pressure_iterations=s.pressure_iterations,
            density_error=s.density_error,
            effects=tuple(wire.decode_str(s.effect_names[i]) for i in range(n_effects)),
            stages={
                wire.decode_str(s.stage_names[i]): s.stage_seconds[i] for i in range(n_stages)
            },
            fluid_method=wire.decode_str(s.fluid_method),
            protocol_version=s.protocol_version,
            connected_probes=s.connected_probes,
            max_probes=s.max_probes,
            flags=wire.StatusFlags(s.flags),
        )


@dataclasses.dataclass(frozen=True)
class ControlResult:
    """The server's reply to a control request (proto::ControlReply)."""

    status: ControlStatus
    message: str

    @property
    def ok(self) -> bool:
        return self.status == ControlStatus.OK


def _copy(sample, ctype):
    """A private copy of a fixed-size payload; the sample is released."""
    out = ctype()
    ctypes.memmove(ctypes.byref(out), sample.payload_ptr, ctypes.sizeof(ctype))
    sample.delete()
    return out


def make_node(iox2_prefix=None, name="sphaptic-client"):
    """An iceoryx2 IPC node on iceoryx2's global config (its config file if
    any), with the file prefix of every shared-memory and node file replaced
    by `iox2_prefix` when given, as `proto::builders::iceoryx_config` does:
    processes only see each other when they use the same prefix. Python
    keeps its own SIGINT handling (KeyboardInterrupt); iceoryx2's is off."""
    iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
    config = iox2.config.global_config()  # a copy
    if iox2_prefix is not None:
        try:
            config.global_cfg.prefix = iox2.FileName.new(iox2_prefix)
        except iox2.SemanticStringError as e:
            raise wire.InvalidName(
                f"iceoryx2 prefix {iox2_prefix!r} is not a valid file name "
                "(ASCII letters, digits, '-', '_', '.')"
            ) from e
    return (
        iox2.NodeBuilder.new()
        .name(iox2.NodeName.new(name))
        .config(config)
        .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
        .create(iox2.ServiceType.Ipc)
    )


# Open errors after which waiting may help: the server is not there yet, or
# is creating or removing the service.
_TRANSIENT = (
    "DoesNotExist",
    "InCreation",
    "HangsInCreation",
    "IsMarkedForDestruction",
    "ServiceInCorruptedState",
    "InsufficientPermissions",
)


def _is_transient(error: Exception) -> bool:
    text = f"{error!r}"
    return any(word in text for word in _TRANSIENT)


class Client:
    """A connection to one server instance, driving one probe.

        with Client("lab", probe_id=0) as client:
            answer = client.exchange((0.0, 0.0, 0.04))      # velocity estimated by the server
            answer = client.exchange((0.0, 0.0, 0.04), velocity=(0.0, 0.0, -0.1))
            print(answer.force, client.status().real_time_factor)
            client.set_parameter("solver.cfl", "0.4")

    Connecting does the version-neutral handshake first (the server's
    protocol version is learnt before anything versioned is opened), then
    opens the pose, force, status and control services with the QoS the
    server creates them with. The server creates the hello service last, so
    while it does not exist yet (a server still starting) the client keeps
    retrying until `connect_timeout` (s) has passed.

    `device_limits`, if given, is the device's own (max_force N,
    max_force_rate N/s, max_stiffness N/m, max_damping N*s/m), each finite
    and positive (ValueError otherwise), stated in every pose: the server
    renders within the stricter of them and the scene's device profile.
    """

    def __init__(
        self,
        instance: str = "default",
        probe_id: int = 0,
        *,
        iox2_prefix=None,
        connect_timeout: float = 2.0,
        node_name: str = "sphaptic-client",
        device_limits=None,
        model_max_age: float = 0.010,
        passivity_control: bool = True,
    ):
        wire.validate_instance(instance)
        # Checked before connecting: a pose carrying them raises if they are bad.
        wire.pose_message(0, probe_id, (0.0, 0.0, 0.0), limits=device_limits)
        self.device_limits = device_limits
        self.instance = instance
        self.probe_id = probe_id
        self.iox2_prefix = iox2_prefix
        self.late_answers = 0  # answers that arrived after their exchange had timed out
        self.tick_counts = TickCounts()
        self._model = _render.LatestModel(model_max_age)
        max_damping = device_limits[3] if device_limits is not None else 0.0
        self._port = _render.DevicePort(max_damping, passivity_control)
        self._last_rendered = None  # (ns, force) of the previous render tick
        self._seq = 0
        self._last_status = None
        self._node = make_node(iox2_prefix, node_name)
        self.max_probes = self._handshake(connect_timeout)
        self._open_services()

    def __enter__(self):
        return self

    def __exit__(self, *_):
        self.close()

    def close(self):
        """Releases the ports and the node (also done when the client is garbage collected)."""
        for name in ("_poses", "_forces", "_pose_event", "_status", "_control", "_node"):
            port = self.__dict__.pop(name, None)
            if port is not None and hasattr(port, "delete"):
                port.delete()

    def _builder(self, service: str):
        return self._node.service_builder(
            iox2.ServiceName.new(wire.service_name(self.instance, service))
        )

    def _handshake(self, timeout: float) -> int:
        until = time.monotonic() + timeout
        where = f"instance '{self.instance}'" + (
            f" (iceoryx2 prefix '{self.iox2_prefix}')" if self.iox2_prefix is not None else ""
        )
        hello = None
        while hello is None:
            try:
                hello = (
                    self._builder(wire.SERVICE_HELLO)
                    .request_response(wire.HelloRequest, wire.HelloReply)
                    .max_clients(Qos.MAX_CLIENTS)
                    .max_servers(Qos.SERVER_PORTS)
                    .max_nodes(Qos.MAX_NODES)
                    .open()
                )
            except iox2.RequestResponseOpenError as e:
                if "IncompatibleRequestOrResponseType" in repr(e) or "IncompatibleTypes" in repr(e):
                    raise IncompatibleProtocol(0, wire.PROTOCOL_VERSION) from e
                if not _is_transient(e):
                    raise SphapticError(f"cannot open the hello service of {where}: {e!r}") from e
                if time.monotonic() >= until:
                    serve = f"sphaptic-server serve --instance {self.instance}" + (
                        f" --iox2-prefix {self.iox2_prefix}" if self.iox2_prefix is not None else ""
                    )
                    raise ServerNotFound(f"no sphaptic server on {where} (start `{serve}`)") from e
                time.sleep(0.01)
        client = hello.client_builder().create()
        request = wire.HelloRequest(
            wire.HELLO_MAGIC, wire.PROTOCOL_VERSION, os.getpid(), self.probe_id
        )
        pending = client.send_copy(request)
        reply = None
        while reply is None:
            response = pending.receive()
            if response is not None:
                reply = _copy(response, wire.HelloReply)
            elif time.monotonic() >= until:
                raise ServerNotFound(f"no sphaptic server answers the handshake on {where}")
            else:
                time.sleep(0.0002)
        pending.delete()
        client.delete()
        if reply.magic != wire.HELLO_MAGIC or reply.protocol_version != wire.PROTOCOL_VERSION:
            raise IncompatibleProtocol(reply.protocol_version, wire.PROTOCOL_VERSION)
        if not reply.accepted or self.probe_id >= reply.max_probes:
            raise ProbeRefused(self.probe_id, reply.max_probes)
        return reply.max_probes

    def _open_services(self):
        def pubsub(service, ctype, subscribers, buffer, history):
            try:
                return (
                    self._builder(service)
                    .publish_subscribe(ctype)
                    .max_publishers(Qos.MAX_CLIENTS if ctype is wire.ProbePose else Qos.SERVER_PORTS)
                    .max_subscribers(subscribers)
                    .max_nodes(Qos.MAX_NODES)
                    .subscriber_max_buffer_size(buffer)
                    .history_size(history)
                    .enable_safe_overflow(True)
                    .open()
                )
            except iox2.PublishSubscribeOpenError as e:
                if "IncompatibleTypes" in repr(e):
                    raise SphapticError(
                        f"the {service} service's types differ from this client's although "
                        f"the protocol versions match (a wire layout mismatch): {e!r}"
                    ) from e
                raise SphapticError(f"cannot open the {service} service: {e!r}") from e

        poses = pubsub(wire.SERVICE_POSE, wire.ProbePose, Qos.SERVER_PORTS, Qos.POSE_BUFFER, 0)
        forces = pubsub(wire.SERVICE_FORCE, wire.ContactForce, Qos.MAX_CLIENTS, Qos.FORCE_BUFFER, 0)
        status = pubsub(
            wire.SERVICE_STATUS,
            wire.ServerStatus,
            Qos.MAX_CLIENTS,
            Qos.STATUS_HISTORY,
            Qos.STATUS_HISTORY,
        )
        pose_event = (
            self._builder(wire.SERVICE_POSE)
            .event()
            .max_notifiers(Qos.EVENT_PORTS)
            .max_listeners(Qos.EVENT_PORTS)
            .max_nodes(Qos.MAX_NODES)
            .open()
        )
        control = (
            self._builder(wire.SERVICE_CONTROL)
            .request_response(wire.ControlRequest, wire.ControlReply)
            .max_clients(Qos.MAX_CLIENTS)
            .max_servers(Qos.SERVER_PORTS)
            .max_nodes(Qos.MAX_NODES)
            .open()
        )
        self._poses = poses.publisher_builder().create()
        self._forces = forces.subscriber_builder().create()
        self._pose_event = pose_event.notifier_builder().create()
        self._status = status.subscriber_builder().create()
        self._control = control.client_builder().create()

    def exchange(
        self,
        position,
        velocity=None,
        *,
        orientation=(1.0, 0.0, 0.0, 0.0),
        angular_velocity=None,
        buttons: int = 0,
        time_ns=None,
        deadline: float = 0.005,
    ):
        """Publishes one pose and waits up to `deadline` (s) for the force answering it.

        `position` (m) is the device tip in the scene frame. `velocity`
        (m/s) is the device-measured velocity: only when it is given does
        the pose carry it (PoseFlags.HAS_VELOCITY); without it the server
        estimates the velocity from successive positions and their
        `time_ns`. `time_ns` is the CLOCK_MONOTONIC time (ns) at which the
        device was sampled (default: now); the server takes its time step
        from the difference between successive poses'.

        Returns a `Force`, or None if no answer came in time (the late
        answer is discarded and counted in `late_answers`; its model is
        kept for `render`). Raises `ServerGone` when no server subscribes
        to poses any more.
        """
        start = time.monotonic_ns()
        answer = self._exchange_wire(
            position,
            velocity,
            orientation,
            angular_velocity,
            buttons,
            start if time_ns is None else time_ns,
            deadline,
        )
        if answer is None:
            return None
        return Force.from_wire(answer, (time.monotonic_ns() - start) * 1e-9)

    def _exchange_wire(
        self, position, velocity, orientation, angular_velocity, buttons, time_ns, deadline
    ):
        """One pose out; the wire answer to it within `deadline` (s), or
        None. Every answer to this probe received meanwhile (in time or
        late) is offered to the answer model."""
        self._seq += 1
        start = time.monotonic_ns()
        pose = wire.pose_message(
            self._seq,
            self.probe_id,
            position,
            velocity,
            orientation=orientation,
            angular_velocity=angular_velocity,
            buttons=buttons,
            client_time_ns=time_ns,
            limits=self.device_limits,
        )
        delivered = self._poses.send_copy(pose)
        if delivered == 0:
            raise ServerGone("no sphaptic server is listening for poses")
        self._pose_event.notify()
        until = start + int(deadline * 1e9)
        while True:
            sample = self._forces.receive()
            if sample is not None:
                f = _copy(sample, wire.ContactForce)
                if f.probe_id != self.probe_id:
                    continue
                self._model.offer(f, time.monotonic_ns())
                if f.seq == self._seq:
                    return f
                self.late_answers += 1
                continue
            if time.monotonic_ns() >= until:
                return None

    def render(
        self,
        position,
        velocity=None,
        *,
        orientation=(1.0, 0.0, 0.0, 0.0),
        angular_velocity=None,
        buttons: int = 0,
        time_ns=None,
        deadline: float = 0.0005,
    ) -> Tick:
        """One device tick that never waits on the network beyond `deadline`
        (s), as the Rust SDK's `Client::render`: publishes the pose and, if
        its answer comes within `deadline`, renders it; otherwise renders
        the newest answer's model at this pose (docs/protocol.md, "The
        answer model"), as long as it is younger than `model_max_age` and
        its own `model_valid_s`, within its `max_force` and, with stated
        device limits, its change from the previous tick within
        `max_force_rate * dt`; otherwise the tick is stale (zero force, for
        the caller's watchdog). Every tick's force then passes the
        device-side passivity observer, which with stated limits and
        `passivity_control` adds series damping (at most their
        `max_damping`) when the device's port has created energy. The
        velocity is `velocity` when given, else the difference of
        successive ticks' positions. Counted in `tick_counts`. A pose no
        server took (the server gone, or stalled with its queue full) is a
        late tick like any other: the model renders it until it is too old,
        then the tick is stale.
        """
        tick_ns = time.monotonic_ns() if time_ns is None else time_ns
        try:
            answer = self._exchange_wire(
                position, velocity, orientation, angular_velocity, buttons, tick_ns, deadline
            )
        except ServerGone:
            # No server took the pose (gone, or its queue full while it
            # stalls): a late tick like any other, for the model or the
            # watchdog, as the Rust SDK's render.
            answer = None
        now = time.monotonic_ns()
        seq = self._seq
        if answer is not None:
            rejected = answer.flags & wire.ForceFlags.REJECTED != 0
            force, torque = tuple(answer.force), tuple(answer.torque)
            source, model_seq, age = Source.ANSWERED, answer.seq, 0.0
            max_force = 0.0 if rejected else answer.max_force
        else:
            rendered = self._model.render(position, velocity, now)
            if rendered is None:
                force, torque = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
                source, model_seq, age, max_force = Source.STALE, 0, 0.0, 0.0
            else:
                model, age, force = rendered
                torque = model.torque
                source, model_seq, max_force = Source.MODEL, model.seq, model.max_force
        limit = None
        if (
            source is Source.MODEL
            and self.device_limits is not None
            and self._last_rendered is not None
        ):
            then, previous = self._last_rendered
            dt = min(max((now - then) * 1e-9, 1e-5), 1e-2)
            max_change = self.device_limits[1] * dt
            limit = lambda f: _render.rate_limited(previous, f, max_change)  # noqa: E731
        port = self._port.tick(tuple(position), velocity, tick_ns, force, max_force, limit)
        self._last_rendered = (time.monotonic_ns(), port.force)
        counts = self.tick_counts
        if source is Source.ANSWERED:
            counts.answered += 1
        elif source is Source.MODEL:
            counts.model_rendered += 1
        else:
            counts.stale += 1
        if port.damping > 0.0:
            counts.damped += 1
        return Tick(
            seq=seq,
            force=port.force,
            torque=torque,
            source=source,
            model_seq=model_seq,
            model_age_s=age,
            max_force=max_force,
            damping=port.damping,
            observer_energy=port.energy,
        )

    def status(self, timeout: float = 2.0) -> Status:
        """The newest ServerStatus, waiting up to `timeout` (s) if none has been received yet."""
        until = time.monotonic() + timeout
        while True:
            while True:
                sample = self._status.receive()
                if sample is None:
                    break
                self._last_status = _copy(sample, wire.ServerStatus)
            if self._last_status is not None:
                return Status.from_wire(self._last_status)
            if time.monotonic() >= until:
                raise SphapticTimeout(f"no server status within {timeout} s")
            time.sleep(0.005)

    def fresh_status(self, timeout: float = 3.0) -> Status:
        """The first ServerStatus published after this call (waits up to `timeout` s)."""
        since = time.monotonic_ns()
        until = time.monotonic() + timeout
        while True:
            s = self.status(max(0.0, until - time.monotonic()))
            if s.server_time_ns >= since:
                return s
            if time.monotonic() >= until:
                raise SphapticTimeout(f"no fresh server status within {timeout} s")
            time.sleep(0.01)

    def control(self, command, key: str = "", value: str = "", timeout: float = 3.0):
        """Sends a control request and returns the server's `ControlResult`.

        The server waits up to 2 s for the solver to apply the command
        (ControlStatus.TIMEOUT after that); `timeout` (s) bounds the wait
        here (SphapticTimeout).
        """
        request = wire.control_request(ControlCommand(command), key, value)
        pending = self._control.send_copy(request)
        until = time.monotonic() + timeout
        while True:
            response = pending.receive()
            if response is not None:
                reply = _copy(response, wire.ControlReply)
                pending.delete()
                return ControlResult(ControlStatus(reply.status), wire.decode_str(reply.message))
            if time.monotonic() >= until:
                pending.delete()
                raise SphapticTimeout(f"no control reply within {timeout} s")
            time.sleep(0.0005)

    def _control_ok(self, command, key="", value="", timeout=3.0) -> ControlResult:
        result = self.control(command, key, value, timeout)
        if not result.ok:
            raise ControlRefused(result)
        return result

    def reset(self, timeout: float = 3.0) -> ControlResult:
        """Restores the scene's initial state (ControlRefused if refused)."""
        return self._control_ok(ControlCommand.RESET, timeout=timeout)

    def pause(self, timeout: float = 3.0) -> ControlResult:
        """Stops sim time; forces are still answered, flagged PAUSED."""
        return self._control_ok(ControlCommand.PAUSE, timeout=timeout)

    def resume(self, timeout: float = 3.0) -> ControlResult:
        """Resumes sim time."""
        return self._control_ok(ControlCommand.RESUME, timeout=timeout)

    def set_parameter(self, key: str, value, timeout: float = 3.0) -> ControlResult:
        """Sets the scene parameter `key` (e.g. `solver.cfl`) to `value`
        (sent as text); ControlRefused with the server's reason if refused."""
        return self._control_ok(ControlCommand.SET_PARAMETER, key, str(value), timeout)
