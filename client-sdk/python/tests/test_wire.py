"""Unit tests of the wire module and of what `Client.exchange` publishes.

    python -m unittest discover -s client-sdk/python/tests -v

Need the package importable (installed, or client-sdk/python on sys.path)
and iceoryx2's Python package; no server. `cargo test -p sphaptic-tests
--test e2e_python` runs them with the Python of the environment it
provisions under target/.
"""

import ctypes
import math
import struct
import unittest

from sphaptic_client import client as client_module
from sphaptic_client import wire

# proto::ProbePose as bytes: seq, client_time_ns, position[3], orientation[4],
# linear_velocity[3], angular_velocity[3], max_force, max_force_rate,
# max_stiffness, max_damping, probe_id, buttons, flags, _reserved.
POSE_FORMAT = "<QQ3d4d3d3d4dIIII"


def unpack_pose(pose):
    raw = bytes(pose)
    assert len(raw) == struct.calcsize(POSE_FORMAT) == 168
    v = struct.unpack(POSE_FORMAT, raw)
    return {
        "seq": v[0],
        "client_time_ns": v[1],
        "position": v[2:5],
        "orientation": v[5:9],
        "linear_velocity": v[9:12],
        "angular_velocity": v[12:15],
        "limits": v[15:19],
        "probe_id": v[19],
        "buttons": v[20],
        "flags": v[21],
        "reserved": v[22],
    }


class Layout(unittest.TestCase):
    def test_sizes_and_alignments_are_protos(self):
        expected = {
            "ProbePose": (168, 8),
            "ContactForce": (328, 8),
            "ServerStatus": (1312, 8),
            "ControlRequest": (200, 4),
            "ControlReply": (256, 4),
            "HelloRequest": (16, 4),
            "HelloReply": (16, 4),
        }
        for name, ctype in wire.TYPES.items():
            self.assertEqual(
                (ctypes.sizeof(ctype), ctypes.alignment(ctype)), expected[name], name
            )

    def test_the_struct_format_agrees_with_the_ctypes_offsets(self):
        self.assertEqual(wire.ProbePose.flags.offset, 160)
        self.assertEqual(wire.ProbePose.linear_velocity.offset, 72)
        self.assertEqual(wire.ProbePose.max_force.offset, 120)
        self.assertEqual(struct.calcsize("<QQ3d4d3d3d4dII"), wire.ProbePose.flags.offset)

    def test_type_names_carry_the_protocol_version_but_the_handshakes_do_not(self):
        prefix = f"sphaptic_v{wire.PROTOCOL_VERSION}_"
        for name, ctype in wire.TYPES.items():
            if name.startswith("Hello"):
                self.assertEqual(ctype.type_name(), f"sphaptic_{name}")
            else:
                self.assertEqual(ctype.type_name(), prefix + name)

    def test_hello_magic_is_sphp(self):
        self.assertEqual(struct.pack("<I", wire.HELLO_MAGIC), b"SPHP")


class PoseMessage(unittest.TestCase):
    def test_without_velocity_the_flag_is_clear_and_the_velocity_zero(self):
        pose = unpack_pose(wire.pose_message(7, 1, (0.01, -0.02, 0.03), client_time_ns=99))
        self.assertEqual(pose["flags"], 0)
        self.assertEqual(pose["flags"] & wire.PoseFlags.HAS_VELOCITY, 0)
        self.assertEqual(pose["linear_velocity"], (0.0, 0.0, 0.0))
        self.assertEqual(pose["angular_velocity"], (0.0, 0.0, 0.0))
        self.assertEqual(pose["position"], (0.01, -0.02, 0.03))
        self.assertEqual(pose["orientation"], (1.0, 0.0, 0.0, 0.0))
        self.assertEqual((pose["seq"], pose["probe_id"], pose["client_time_ns"]), (7, 1, 99))
        self.assertEqual(pose["reserved"], 0)

    def test_a_given_velocity_sets_the_flag_and_travels(self):
        pose = unpack_pose(
            wire.pose_message(
                1, 0, (0, 0, 0), (0.1, 0.0, -0.2), angular_velocity=(0, 3.0, 0), buttons=5
            )
        )
        self.assertEqual(pose["flags"], wire.PoseFlags.HAS_VELOCITY)
        self.assertEqual(pose["linear_velocity"], (0.1, 0.0, -0.2))
        self.assertEqual(pose["angular_velocity"], (0.0, 3.0, 0.0))
        self.assertEqual(pose["buttons"], 5)

    def test_a_zero_velocity_is_still_a_measured_velocity(self):
        pose = unpack_pose(wire.pose_message(1, 0, (0, 0, 0), (0, 0, 0)))
        self.assertEqual(pose["flags"], wire.PoseFlags.HAS_VELOCITY)

    def test_angular_velocity_alone_and_wrong_lengths_are_refused(self):
        with self.assertRaises(ValueError):
            wire.pose_message(1, 0, (0, 0, 0), angular_velocity=(0, 0, 1))
        with self.assertRaises(ValueError):
            wire.pose_message(1, 0, (0, 0))
        with self.assertRaises(ValueError):
            wire.pose_message(1, 0, (0, 0, 0), (1, 2))

    def test_stated_limits_set_their_flag_and_travel(self):
        pose = unpack_pose(wire.pose_message(1, 0, (0, 0, 0), limits=(1.5, 300.0, 800.0, 4.0)))
        self.assertEqual(pose["flags"], wire.PoseFlags.HAS_LIMITS)
        self.assertEqual(pose["limits"], (1.5, 300.0, 800.0, 4.0))
        self.assertEqual(unpack_pose(wire.pose_message(1, 0, (0, 0, 0)))["limits"], (0.0,) * 4)
        for bad in ((0, 1, 1, 1), (1, -1, 1, 1), (1, 1, math.inf, 1), (1, 1, 1)):
            with self.assertRaises(ValueError):
                wire.pose_message(1, 0, (0, 0, 0), limits=bad)

    def test_non_finite_positions_are_sent_for_the_server_to_reject(self):
        pose = unpack_pose(wire.pose_message(1, 0, (math.nan, 0, 0)))
        self.assertTrue(math.isnan(pose["position"][0]))


class _Port:
    """Stands in for the iceoryx2 ports the client uses."""

    def __init__(self):
        self.sent = []

    def send_copy(self, pose):
        self.sent.append(bytes(pose))
        return 1

    def notify(self):
        return 1

    def receive(self):
        return None


class ExchangePublishes(unittest.TestCase):
    """What Client.exchange hands to iceoryx2, without a server."""

    def client(self):
        c = client_module.Client.__new__(client_module.Client)
        c.probe_id, c._seq, c.late_answers = 2, 0, 0
        c.device_limits = None
        c._poses, c._pose_event, c._forces = _Port(), _Port(), _Port()
        return c

    def test_stated_device_limits_travel_in_every_pose(self):
        c = self.client()
        c.device_limits = (1.0, 400.0, 800.0, 4.0)
        c.exchange((0.0, 0.0, 0.04), deadline=0.0)
        c.exchange((0.0, 0.0, 0.05), (0.0, 0.0, 0.3), deadline=0.0)
        first, second = (unpack_pose(p) for p in c._poses.sent)
        self.assertEqual(first["flags"], wire.PoseFlags.HAS_LIMITS)
        self.assertEqual(second["flags"], wire.PoseFlags.HAS_LIMITS | wire.PoseFlags.HAS_VELOCITY)
        self.assertEqual(second["limits"], (1.0, 400.0, 800.0, 4.0))

    def test_exchange_without_velocity_publishes_no_velocity_flag(self):
        c = self.client()
        self.assertIsNone(c.exchange((0.0, 0.0, 0.04), deadline=0.0))
        self.assertIsNone(c.exchange((0.0, 0.0, 0.05), (0.0, 0.0, 0.3), deadline=0.0))
        first, second = (unpack_pose(p) for p in c._poses.sent)
        self.assertEqual(first["flags"], 0)
        self.assertEqual(first["linear_velocity"], (0.0, 0.0, 0.0))
        self.assertEqual(second["flags"], wire.PoseFlags.HAS_VELOCITY)
        self.assertEqual(second["linear_velocity"], (0.0, 0.0, 0.3))
        self.assertEqual((first["seq"], second["seq"]), (1, 2))
        self.assertEqual((first["probe_id"], second["probe_id"]), (2, 2))
        self.assertGreater(second["client_time_ns"], first["client_time_ns"])

    def test_time_ns_is_the_poses_client_time(self):
        c = self.client()
        c.exchange((0, 0, 0), time_ns=123456789, deadline=0.0)
        self.assertEqual(unpack_pose(c._poses.sent[0])["client_time_ns"], 123456789)

    def test_a_server_gone_is_reported(self):
        c = self.client()
        c._poses.send_copy = lambda pose: 0
        with self.assertRaises(client_module.ServerGone):
            c.exchange((0, 0, 0))


class Strings(unittest.TestCase):
    def test_control_request_fields(self):
        request = wire.control_request(wire.ControlCommand.SET_PARAMETER, "solver.cfl", "0.4")
        self.assertEqual(request.command, 4)
        self.assertEqual(wire.decode_str(request.key), "solver.cfl")
        self.assertEqual(wire.decode_str(request.value), "0.4")
        wire.control_request(wire.ControlCommand.SET_PARAMETER, "k" * 64, "v" * 128)
        with self.assertRaises(wire.StringTooLong):
            wire.control_request(wire.ControlCommand.SET_PARAMETER, "k" * 65)
        with self.assertRaises(wire.StringTooLong):
            wire.control_request(wire.ControlCommand.SET_PARAMETER, "k", "é" * 65)

    def test_decode_stops_at_nul_and_keeps_the_valid_prefix(self):
        self.assertEqual(wire.decode_str(b"cfl\0junk"), "cfl")
        self.assertEqual(wire.decode_str("aé".encode() + b"\xc3"), "aé")
        self.assertEqual(wire.decode_str(b"full"), "full")

    def test_instance_names_are_validated_as_proto_does(self):
        wire.validate_instance("lab-1.test_x")
        for bad in ("", "a/b", "x" * 65, "é"):
            with self.assertRaises(wire.InvalidName, msg=bad):
                wire.validate_instance(bad)
        self.assertEqual(wire.service_name("lab", wire.SERVICE_POSE), "sphaptic/lab/pose")


class Conversions(unittest.TestCase):
    def test_status_lists_only_the_valid_effects_and_stages(self):
        s = wire.ServerStatus()
        s.effect_names[0][:] = wire.encode_str("spring_wall", wire.NAME_LEN)
        s.effect_names[1][:] = wire.encode_str("stale", wire.NAME_LEN)
        s.effect_count = 1
        s.stage_names[0][:] = wire.encode_str("contact", wire.NAME_LEN)
        s.stage_seconds[0] = 1.5
        s.stage_count = 1
        s.fluid_method[:] = wire.encode_str("dfsph", wire.NAME_LEN)
        s.flags = wire.StatusFlags.PAUSED
        status = client_module.Status.from_wire(s)
        self.assertEqual(status.effects, ("spring_wall",))
        self.assertEqual(status.stages, {"contact": 1.5})
        self.assertEqual(status.fluid_method, "dfsph")
        self.assertTrue(status.paused)

    def test_force_flags_decode(self):
        f = wire.ContactForce()
        f.flags = wire.ForceFlags.IN_CONTACT | wire.ForceFlags.PAUSED
        f.force[:] = (0.0, 0.0, 1.25)
        force = client_module.Force.from_wire(f, 1e-4)
        self.assertIn(wire.ForceFlags.PAUSED, force.flags)
        self.assertNotIn(wire.ForceFlags.REJECTED, force.flags)
        self.assertEqual(force.force, (0.0, 0.0, 1.25))


if __name__ == "__main__":
    unittest.main()
