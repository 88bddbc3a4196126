"""The answer model, the rate limit and the device-side passivity observer
of `Client.render`, against what they must compute (the Rust SDK's tests,
client-sdk/src/passivity.rs and client-sdk/src/model.rs, state the same)."""

import math
import unittest

from sphaptic_client import render, wire

DT = 1e-3
TICKS = 2000
AMPLITUDE = 0.005
OMEGA = 2.0 * math.pi * 2.0
STIFFNESS = 1000.0


def stroke(delay, max_force, max_damping, control):
    """A device moving z = A sin(wt) at 1 kHz against a spring F = -k z of
    the position `delay` ticks old, through a DevicePort: (port, lowest
    energy, largest force, whether every force passed unchanged)."""
    port = render.DevicePort(max_damping, control)
    lowest, largest, untouched = 0.0, 0.0, True
    z = lambda n: AMPLITUDE * math.sin(OMEGA * n * DT)  # noqa: E731
    for n in range(TICKS + 1):
        spring = max(-max_force, min(max_force, -STIFFNESS * z(max(n - delay, 0))))
        out = port.tick((0.0, 0.0, z(n)), None, n * 1_000_000, (0.0, 0.0, spring), max_force)
        untouched = untouched and out.force == (0.0, 0.0, spring)
        lowest = min(lowest, out.energy)
        largest = max(largest, math.hypot(*out.force))
    return port, lowest, largest, untouched


class DevicePortTest(unittest.TestCase):
    def test_a_delayed_spring_creates_the_energy_its_delay_predicts(self):
        # Over whole periods the delay tau makes the spring book
        # -k A^2 w sin(w tau) T / 2 (T = 2 s), as the Rust test asserts;
        # with the positions' backward difference each force is booked
        # against its tick's displacement, on average half a tick after
        # the position it came from: tau = (delay - 1/2) dt.
        delay = 5
        port, _, _, untouched = stroke(delay, 10.0, 0.0, False)
        tau, period = (delay - 0.5) * DT, TICKS * DT
        predicted = -STIFFNESS * AMPLITUDE**2 * OMEGA * math.sin(OMEGA * tau) * period / 2.0
        self.assertTrue(untouched)
        self.assertLess(abs(port.observer.energy - predicted), 0.01 * abs(predicted))
        self.assertLess(port.observer.energy, 0.0)

    def test_the_controller_keeps_a_delayed_spring_passive_within_max_force(self):
        port, lowest, largest, _ = stroke(5, 4.0, 50.0, True)
        self.assertGreaterEqual(lowest, -1e-12)
        self.assertLessEqual(largest, 4.0 + 1e-12)
        self.assertGreater(port.damped_ticks, 0)

    def test_a_fresh_spring_is_left_untouched(self):
        port, lowest, _, untouched = stroke(0, 10.0, 50.0, True)
        self.assertTrue(untouched)
        self.assertEqual(port.damped_ticks, 0)
        self.assertGreaterEqual(lowest, 0.0)

    def test_the_first_tick_and_a_pause_book_nothing(self):
        port = render.DevicePort(5.0, False)
        port.tick((0.0, 0.0, 0.0), None, 0, (1.0, 0.0, 0.0), 3.0)
        self.assertEqual(port.observer.energy, 0.0)
        # 0.2 s later: outside the integrated range, only restarts.
        port.tick((0.01, 0.0, 0.0), None, 200_000_000, (1.0, 0.0, 0.0), 3.0)
        self.assertEqual(port.observer.energy, 0.0)
        # 1 ms later, 1 mm along +x with a force along +x: -F.dx.
        port.tick((0.011, 0.0, 0.0), None, 201_000_000, (1.0, 0.0, 0.0), 3.0)
        self.assertAlmostEqual(port.observer.energy, -1e-3, places=12)
        # With the controller, the same tick is damped to zero energy.
        active = render.DevicePort(5.0, True)
        for x, t in ((0.0, 0), (0.001, 1_000_000)):
            out = active.tick((x, 0.0, 0.0), None, t, (1.0, 0.0, 0.0), 3.0)
        self.assertAlmostEqual(out.damping, 1.0, places=9)
        self.assertAlmostEqual(active.observer.energy, 0.0, places=15)
        self.assertEqual(active.damped_ticks, 1)


def answer(**fields):
    f = wire.ContactForce()
    f.seq = 7
    f.max_force = 3.0
    f.model_valid_s = 0.1
    for key, value in fields.items():
        if key in ("force", "device_position", "device_velocity"):
            for i, c in enumerate(value):
                getattr(f, key)[i] = c
        elif key in ("stiffness", "damping"):
            for i, c in enumerate(value):
                getattr(f, key)[i] = c
        else:
            setattr(f, key, value)
    return f


class AnswerModelTest(unittest.TestCase):
    def test_the_linearisation_about_the_answered_pose(self):
        k = (200.0, 0.0, 0.0, 0.0, 300.0, 0.0, 0.0, 0.0, 400.0)
        b = (1.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 3.0)
        m = render.AnswerModel.of(
            answer(force=(0.1, 0.2, 0.3), device_position=(0.0, 0.0, -0.001),
                   device_velocity=(0.0, 0.0, 0.01), stiffness=k, damping=b)
        )
        f = m.force_at((0.001, 0.0, -0.002), (0.0, 0.0, 0.0))
        # F = f0 - K dx - B dv
        expected = (0.1 - 0.2, 0.2, 0.3 + 0.4 + 0.03)
        for got, want in zip(f, expected):
            self.assertAlmostEqual(got, want, places=12)

    def test_the_force_is_clamped_to_max_force_along_its_direction(self):
        m = render.AnswerModel.of(
            answer(stiffness=(1000.0, 0, 0, 0, 1000.0, 0, 0, 0, 1000.0))
        )
        f = m.force_at((-0.003, -0.004, 0.0), (0.0, 0.0, 0.0))  # 5 N along (3, 4)/5
        self.assertAlmostEqual(math.hypot(*f), 3.0, places=12)
        self.assertAlmostEqual(f[0] / f[1], 0.75, places=12)

    def test_unusable_answers_carry_no_model(self):
        self.assertIsNone(render.AnswerModel.of(answer(flags=wire.ForceFlags.REJECTED)))
        self.assertIsNone(render.AnswerModel.of(answer(model_valid_s=0.0)))
        self.assertIsNone(render.AnswerModel.of(answer(force=(math.nan, 0.0, 0.0))))
        # A negative eigenvalue (an active gain) is refused, never rendered.
        self.assertIsNone(
            render.AnswerModel.of(answer(stiffness=(100.0, 0, 0, 0, -1.0, 0, 0, 0, 100.0)))
        )
        # An asymmetric gain's symmetric part is used.
        m = render.AnswerModel.of(answer(stiffness=(100.0, 40.0, 0, 0, 100.0, 0, 0, 0, 100.0)))
        self.assertEqual(m.stiffness[1], 20.0)
        self.assertEqual(m.stiffness[3], 20.0)

    def test_the_newest_model_is_kept_and_rendered_only_while_young(self):
        latest = render.LatestModel(0.010)
        self.assertIsNone(latest.render((0.0, 0.0, 0.0), None, 0))
        latest.offer(answer(seq=7, force=(0.0, 0.0, 1.0)), 0)
        latest.offer(answer(seq=6, force=(0.0, 0.0, 2.0)), 1_000_000)  # older pose: ignored
        model, age, force = latest.render((0.0, 0.0, 0.0), None, 4_000_000)
        self.assertEqual((model.seq, force), (7, (0.0, 0.0, 1.0)))
        self.assertAlmostEqual(age, 0.004, places=12)
        self.assertIsNone(latest.render((0.0, 0.0, 0.0), None, 10_000_001))

    def test_the_rate_limit_moves_at_most_max_change_towards_the_force(self):
        limited = render.rate_limited((0.0, 0.0, 0.0), (3.0, 4.0, 0.0), 1.0)
        for got, want in zip(limited, (0.6, 0.8, 0.0)):
            self.assertAlmostEqual(got, want, places=12)
        self.assertEqual(render.rate_limited((0.0, 0.0, 0.0), (0.3, 0.4, 0.0), 1.0), (0.3, 0.4, 0.0))


if __name__ == "__main__":
    unittest.main()
