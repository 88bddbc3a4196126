#!/usr/bin/env python3
"""A sphaptic client in Python, speaking the wire protocol directly.

Needs nothing of sphaptic: only iceoryx2's own Python package
(`pip install "iceoryx2==0.10.*"`) and ctypes structures that mirror the Rust
types of `proto/src/lib.rs` field for field. iceoryx2 matches a Python type to a
Rust one by its `type_name()` (the Rust `#[type_name]`), size and alignment.

    python3 sphaptic_client.py --instance lab --count 500 --z 0.04

does the handshake, then exchanges `--count` poses at about 1 kHz with the
probe held at height `--z`, and prints a summary line with the last force.
"""

import argparse
import ctypes
import os
import sys
import time

import iceoryx2 as iox2

PROTOCOL_VERSION = 2
HELLO_MAGIC = int.from_bytes(b"SPHP", "little")
FORCE_REJECTED = 1 << 4
POSE_HAS_VELOCITY = 1 << 0
MAX_CLIENTS = 16  # proto::qos


class ProbePose(ctypes.Structure):
    """Client -> server: the device pose (proto::ProbePose, 136 bytes)."""

    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("client_time_ns", ctypes.c_uint64),
        ("position", ctypes.c_double * 3),
        ("orientation", ctypes.c_double * 4),
        ("linear_velocity", ctypes.c_double * 3),
        ("angular_velocity", ctypes.c_double * 3),
        ("probe_id", ctypes.c_uint32),
        ("buttons", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
        ("_reserved", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return f"sphaptic_v{PROTOCOL_VERSION}_ProbePose"


class ContactForce(ctypes.Structure):
    """Server -> client: the force answering a pose (proto::ContactForce, 120 bytes)."""

    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("server_time_ns", ctypes.c_uint64),
        ("solver_step", ctypes.c_uint64),
        ("sim_time", ctypes.c_double),
        ("observer_energy", ctypes.c_double),
        ("force", ctypes.c_double * 3),
        ("torque", ctypes.c_double * 3),
        ("proxy_position", ctypes.c_double * 3),
        ("probe_id", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return f"sphaptic_v{PROTOCOL_VERSION}_ContactForce"


class HelloRequest(ctypes.Structure):
    """The version-neutral handshake (proto::HelloRequest, frozen)."""

    _fields_ = [
        ("magic", ctypes.c_uint32),
        ("protocol_version", ctypes.c_uint32),
        ("client_pid", ctypes.c_uint32),
        ("probe_id", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return "sphaptic_HelloRequest"


class HelloReply(ctypes.Structure):
    """The handshake answer (proto::HelloReply, frozen)."""

    _fields_ = [
        ("magic", ctypes.c_uint32),
        ("protocol_version", ctypes.c_uint32),
        ("accepted", ctypes.c_uint32),
        ("max_probes", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return "sphaptic_HelloReply"


class SphapticError(Exception):
    """The server is absent, refuses us, or does not answer."""


def service_name(instance: str, service: str):
    return iox2.ServiceName.new(f"sphaptic/{instance}/{service}")


class Client:
    """Handshake, then pose-for-force exchanges with one server instance."""

    def __init__(self, instance: str, probe_id: int = 0, timeout_s: float = 2.0):
        self.probe_id = probe_id
        self.seq = 0
        self.node = iox2.NodeBuilder.new().create(iox2.ServiceType.Ipc)
        self._handshake(instance, timeout_s)
        builder = lambda name: self.node.service_builder(service_name(instance, name))
        self.poses = builder("pose").publish_subscribe(ProbePose).open().publisher_builder().create()
        self.forces = builder("force").publish_subscribe(ContactForce).open().subscriber_builder().create()
        self.pose_event = builder("pose").event().open().notifier_builder().create()

    def _handshake(self, instance: str, timeout_s: float):
        try:
            hello = (
                self.node.service_builder(service_name(instance, "hello"))
                .request_response(HelloRequest, HelloReply)
                .open()
            )
        except iox2.RequestResponseOpenError as e:
            raise SphapticError(f"no sphaptic server on instance '{instance}' ({e})") from e
        client = hello.client_builder().create()
        pending = client.send_copy(
            HelloRequest(HELLO_MAGIC, PROTOCOL_VERSION, os.getpid(), self.probe_id)
        )
        until = time.monotonic() + timeout_s
        while time.monotonic() < until:
            response = pending.receive()
            if response is not None:
                reply = response.payload().contents
                version, accepted, probes = reply.protocol_version, reply.accepted, reply.max_probes
                break
            time.sleep(0.0005)
        else:
            raise SphapticError(f"no sphaptic server answers on instance '{instance}'")
        if version != PROTOCOL_VERSION:
            raise SphapticError(
                f"server speaks protocol v{version}, this client v{PROTOCOL_VERSION}"
            )
        if not accepted:
            raise SphapticError(f"probe {self.probe_id} refused: the server has {probes} probe(s)")

    def exchange(self, position, velocity=(0.0, 0.0, 0.0), deadline_s: float = 0.005):
        """Publishes one pose and returns the answering force fields, or None on timeout."""
        self.seq += 1
        pose = ProbePose()
        pose.seq = self.seq
        pose.client_time_ns = time.monotonic_ns()
        pose.position[:] = position
        pose.orientation[:] = (1.0, 0.0, 0.0, 0.0)
        pose.linear_velocity[:] = velocity
        pose.probe_id = self.probe_id
        pose.flags = POSE_HAS_VELOCITY
        self.poses.send_copy(pose)
        self.pose_event.notify()
        until = time.monotonic() + deadline_s
        while time.monotonic() < until:
            sample = self.forces.receive()
            if sample is None:
                continue
            f = sample.payload().contents  # a view into shared memory: copy out
            if f.probe_id == self.probe_id and f.seq == self.seq:
                return {
                    "seq": f.seq,
                    "force": tuple(f.force),
                    "flags": f.flags,
                    "round_trip_us": (time.monotonic_ns() - pose.client_time_ns) / 1e3,
                }
        return None


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--instance", default="default")
    parser.add_argument("--probe-id", type=int, default=0)
    parser.add_argument("--count", type=int, default=500)
    parser.add_argument("--z", type=float, default=0.05, help="probe height (m)")
    args = parser.parse_args()
    iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
    try:
        client = Client(args.instance, args.probe_id)
    except SphapticError as e:
        print(f"sphaptic_client.py: {e}", file=sys.stderr)
        return 2
    answered, last, trips = 0, None, []
    for _ in range(args.count):
        answer = client.exchange((0.0, 0.0, args.z))
        if answer is not None:
            answered += 1
            last = answer
            trips.append(answer["round_trip_us"])
        time.sleep(0.001)
    trips.sort()
    median = trips[len(trips) // 2] if trips else float("nan")
    force = last["force"] if last else (float("nan"),) * 3
    print(
        f"answered {answered}/{args.count}, median round trip {median:.1f} us, "
        f"last force {force[0]:.4f} {force[1]:.4f} {force[2]:.4f} N"
    )
    return 0 if answered == args.count else 1


if __name__ == "__main__":
    sys.exit(main())
