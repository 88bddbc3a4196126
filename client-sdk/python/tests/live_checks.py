"""Checks of the installed client against a running server, driven by
`tests/tests/e2e_python.rs` (which starts the server and judges the numbers).

    python live_checks.py CHECK --instance NAME [--iox2-prefix P]

Each check prints one JSON line of what it measured on stdout and exits 0;
an exception (a refused connection, a timeout) exits non-zero with its
traceback on stderr.

- velocity: the probe moves at constant speed in free space in three
  phases: no velocity given (the server must estimate it from the
  positions), a declared velocity of zero while moving (what a client that
  always sets HAS_VELOCITY tells the server), the true velocity declared.
  Prints the mean proxy lag behind the device over the second half of each
  phase (m).
- status-control: status fields, then pause / resume / set_parameter /
  a refused parameter / reset through the control service, with the force
  and status flags seen after each.
- prefix: the same instance with the server's prefix, iceoryx2's default
  prefix and another prefix.
- connect: prints when it starts connecting, connects (the server may not
  exist yet) and exchanges a pose.
- limits: presses at z = 0 (the fixture's wall above, --wall-z 0.05) 600
  times without stated device limits and 600 times stating
  (1 N, 400 N/s, 800 N/m, 4 N s/m); prints the largest force norm and the
  last answer's max_force of each.
- render: with stated limits (3.3 N, 1000 N/s, 1000 N/m, 5 N s/m), 300
  `render` ticks 2 mm into the fixture's wall (--wall-z 0) with a 5 ms
  deadline; then, the server stopped with SIGSTOP (--server-pid), 40
  ticks 3 mm in without waiting; then, the server continued, 100 more with
  the deadline. Prints each phase's tick sources, the counts, the first
  model-rendered force against the kept model's own `force_at` at that
  pose (computed before the tick), that model's force, K_zz and age, and
  the largest force.
"""

import argparse
import json
import os
import signal
import sys
import time

from sphaptic_client import (
    Client,
    ControlRefused,
    ForceFlags,
    ServerNotFound,
    SphapticTimeout,
    StatusFlags,
)

SPEED = 0.1  # m/s, along x
Z = 0.02  # m: the fixture's wall lies below (--wall-z -0.05)


def hold(client, position, ticks, velocity=None):
    answer = None
    for _ in range(ticks):
        answer = client.exchange(position, velocity, deadline=0.05) or answer
        time.sleep(0.0005)
    return answer


def status_while_holding(client, position, timeout=3.0):
    """The first status published after this call, exchanging poses
    meanwhile (a probe silent for 0.5 s no longer counts as connected)."""
    since = time.monotonic_ns()
    until = time.monotonic() + timeout
    while time.monotonic() < until:
        client.exchange(position, deadline=0.05)
        time.sleep(0.0005)
        try:
            status = client.status(timeout=0.0)
        except SphapticTimeout:
            continue
        if status.server_time_ns >= since:
            return status
    raise SphapticTimeout(f"no fresh status within {timeout} s")


def move(client, x0, speed, duration, declare):
    """Moves along x at `speed` from x0 for `duration` s; the device is
    sampled at the pose's own client time, so the server's finite
    difference sees exactly `speed`. `declare` gives the velocity to send
    (None: none). Returns the mean of proxy_x - device_x over the second half."""
    t0 = time.monotonic_ns()
    lags, answered, ticks = [], 0, 0
    while True:
        now = time.monotonic_ns()
        t = (now - t0) * 1e-9
        if t > duration:
            break
        x = x0 + speed * t
        answer = client.exchange((x, 0.0, Z), declare, time_ns=now, deadline=0.05)
        ticks += 1
        if answer is not None:
            answered += 1
            if ForceFlags.REJECTED in answer.flags:
                raise RuntimeError(f"pose rejected: {answer}")
            if t > duration / 2:
                lags.append(answer.proxy_position[0] - x)
        time.sleep(0.0005)
    if not lags:
        raise RuntimeError("no answer in the second half of the move")
    return sum(lags) / len(lags), answered, ticks


def check_velocity(args):
    with Client(args.instance, iox2_prefix=args.iox2_prefix) as client:
        duration = 0.6
        x0 = -SPEED * duration / 2
        hold(client, (x0, 0.0, Z), 100)
        estimated = move(client, x0, SPEED, duration, None)
        hold(client, (-x0, 0.0, Z), 100)
        declared_zero = move(client, -x0, -SPEED, duration, (0.0, 0.0, 0.0))
        hold(client, (x0, 0.0, Z), 100)
        declared_true = move(client, x0, SPEED, duration, (SPEED, 0.0, 0.0))
    return {
        "speed": SPEED,
        "lag_estimated": estimated[0],
        "lag_declared_zero": declared_zero[0],
        "lag_declared_true": declared_true[0],
        "answered": estimated[1] + declared_zero[1] + declared_true[1],
        "ticks": estimated[2] + declared_zero[2] + declared_true[2],
    }


def check_status_control(args):
    out = {}
    with Client(args.instance, iox2_prefix=args.iox2_prefix) as client:
        hold(client, (0.0, 0.0, 0.01), 200)
        s = status_while_holding(client, (0.0, 0.0, 0.01))
        out["status"] = {
            "protocol_version": s.protocol_version,
            "max_probes": s.max_probes,
            "connected_probes": s.connected_probes,
            "effects": list(s.effects),
            "stages": sorted(s.stages),
            "poses_answered": s.poses_answered,
            "solver_steps": s.solver_steps,
            "sim_time": s.sim_time,
            "paused": s.paused,
        }
        client.pause()
        out["paused_status"] = bool(client.fresh_status().flags & StatusFlags.PAUSED)
        answer = client.exchange((0.0, 0.0, 0.01), deadline=0.05)
        out["paused_force_flag"] = bool(answer.flags & ForceFlags.PAUSED)
        sim_a = client.fresh_status().sim_time
        sim_b = client.fresh_status().sim_time
        out["paused_sim_time_advance"] = sim_b - sim_a
        client.resume()
        answer = client.exchange((0.0, 0.0, 0.01), deadline=0.05)
        out["resumed_force_flag"] = bool(answer.flags & ForceFlags.PAUSED)
        out["force_before_set"] = hold(client, (0.0, 0.0, 0.04), 300).force[2]
        # Raising the wall above the held probe puts it in contact.
        client.set_parameter("wall.z", 0.05)
        out["force_after_set"] = hold(client, (0.0, 0.0, 0.04), 300).force[2]
        try:
            client.set_parameter("wall.colour", "red")
            out["refused"] = None
        except ControlRefused as e:
            out["refused"] = {"status": e.reply.status.name, "message": e.reply.message}
        out["sim_time_before_reset"] = client.fresh_status().sim_time
        client.reset()
        # The fixture's reset keeps its parameters but restarts sim time.
        out["sim_time_after_reset"] = client.fresh_status().sim_time
    return out


def check_prefix(args):
    out = {}
    with Client(args.instance, iox2_prefix=args.iox2_prefix) as client:
        answer = client.exchange((0.0, 0.0, 0.01), deadline=0.05)
        out["same_prefix_answered"] = answer is not None
    for label, prefix in (("default_prefix", None), ("other_prefix", args.iox2_prefix + "x_")):
        started = time.monotonic()
        try:
            Client(args.instance, iox2_prefix=prefix, connect_timeout=0.5).close()
            out[label] = "connected"
        except ServerNotFound as e:
            out[label] = f"ServerNotFound: {e}"
        out[label + "_seconds"] = time.monotonic() - started
    return out


def check_connect(args):
    # A first line before connecting, so the caller may start the server
    # once the client is trying (CLOCK_MONOTONIC, as the server's clock).
    print(json.dumps({"connecting_ns": time.monotonic_ns()}), flush=True)
    with Client(args.instance, iox2_prefix=args.iox2_prefix, connect_timeout=args.connect_timeout) as client:
        connected_ns = time.monotonic_ns()
        answer = client.exchange((0.0, 0.0, 0.01), deadline=0.05)
    return {"connected_ns": connected_ns, "answered": answer is not None}


def check_limits(args):
    out = {}
    for key, limits in (("unlimited", None), ("limited", (1.0, 400.0, 800.0, 4.0))):
        with Client(args.instance, iox2_prefix=args.iox2_prefix, device_limits=limits) as client:
            largest, last = 0.0, None
            for _ in range(600):
                answer = client.exchange((0.0, 0.0, 0.0), deadline=0.05)
                if answer is not None:
                    largest = max(largest, sum(c * c for c in answer.force) ** 0.5)
                    last = answer
                time.sleep(0.001)
        out[key] = {"largest": largest, "max_force": last.max_force}
    try:
        Client(args.instance, iox2_prefix=args.iox2_prefix, device_limits=(1.0, 0.0, 800.0, 4.0))
        out["zero_refused"] = False
    except ValueError:
        out["zero_refused"] = True
    return out


def check_render(args):
    limits = (3.3, 1000.0, 1000.0, 5.0)
    # The kept model is rendered for 40 ms (the client's model_max_age,
    # below the server's 0.1 s model_valid_s): long enough that a loaded
    # machine's late wake-ups while the check confirms the stop do not use
    # it all up before the first stopped tick.
    max_age = 0.040
    with Client(
        args.instance, iox2_prefix=args.iox2_prefix, device_limits=limits, model_max_age=max_age
    ) as client:
        largest = 0.0

        def phase(z, deadline, ticks=None, answered=None, stale_for=None, within=None):
            """Ticks at height z: `ticks` of them, or until `answered` were
            answered (at most `within` s), or until `stale_for` s after the
            first stale tick. Each tick's source and age (s): the rendered
            model's, otherwise the kept model's just after the tick."""
            nonlocal largest
            sources, ages, first = [], [], None
            since, first_stale = time.monotonic(), None
            while True:
                if ticks is not None and len(sources) >= ticks:
                    break
                if answered is not None and (
                    sources.count("answered") >= answered or time.monotonic() - since > within
                ):
                    break
                if first_stale is not None and time.monotonic() - first_stale > stale_for:
                    break
                kept = client._model.newest[0] if client._model.newest is not None else None
                tick = client.render((0.0, 0.0, z), deadline=deadline)
                newest = client._model.newest
                if tick.source.value == "model":
                    ages.append(tick.model_age_s)
                else:
                    ages.append(None if newest is None else (time.monotonic_ns() - newest[1]) * 1e-9)
                sources.append(tick.source.value)
                if tick.source.value == "stale" and first_stale is None:
                    first_stale = time.monotonic()
                largest = max(largest, sum(c * c for c in tick.force) ** 0.5)
                if first is None and tick.source.value == "model" and kept is not None:
                    first = {
                        "force": list(tick.force),
                        "expected": list(kept.force_at((0.0, 0.0, z), kept.velocity)),
                        "model_force": list(kept.force),
                        "k_zz": kept.stiffness[8],
                        "age_s": tick.model_age_s,
                    }
                time.sleep(0.001)
            return sources, ages, first

        held, _, _ = phase(-0.002, 0.005, ticks=300)
        # The server stopped (SIGSTOP): no answer comes; the kept model is
        # rendered until it is older than model_max_age, then stale.
        os.kill(args.server_pid, signal.SIGSTOP)
        try:
            # A signal is delivered asynchronously: wait until the kernel
            # reports the process stopped (state T in /proc/<pid>/stat).
            since = time.monotonic()
            while True:
                with open(f"/proc/{args.server_pid}/stat") as f:
                    if f.read().rsplit(") ", 1)[1].startswith("T"):
                        break
                if time.monotonic() - since > 5.0:
                    raise RuntimeError("the server did not stop")
                time.sleep(0.001)
            stopped, stopped_ages, first = phase(-0.003, 0.0, stale_for=0.030)
        finally:
            os.kill(args.server_pid, signal.SIGCONT)
        # Continued, the server answers again: 100 answers, within 3 s on a
        # loaded machine.
        resumed, _, _ = phase(-0.003, 0.005, answered=100, within=3.0)
        return {
            "max_age_s": max_age,
            "held": held,
            "stopped": stopped,
            "stopped_ages_s": stopped_ages,
            "resumed": resumed,
            "counts": vars(client.tick_counts),
            "first_model_tick": first,
            "largest": largest,
        }


CHECKS = {
    "render": check_render,
    "limits": check_limits,
    "velocity": check_velocity,
    "status-control": check_status_control,
    "prefix": check_prefix,
    "connect": check_connect,
}


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("check", choices=sorted(CHECKS))
    parser.add_argument("--instance", required=True)
    parser.add_argument("--iox2-prefix", default=None)
    parser.add_argument("--connect-timeout", type=float, default=2.0)
    parser.add_argument("--server-pid", type=int, default=None)
    args = parser.parse_args()
    print(json.dumps(CHECKS[args.check](args)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
