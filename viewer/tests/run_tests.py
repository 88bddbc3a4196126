#!/usr/bin/env python3
"""The viewer's tests, without pytest: live (fake server -> .rrd) and convert.

    python viewer/tests/run_tests.py [--installed] [--server-bin PATH] [--only NAME ...] [--keep]

Runs with the Python it is started with (a venv holding rerun-sdk,
iceoryx2, numpy and, for convert, vtk) and tests the package next to this
file, or with `--installed` the `sphaptic-view` installed in that venv
(`pip install './viewer[convert]'`). Every process
gets a unique iceoryx2 prefix and a timeout; after each live test nothing
of that prefix may be left in /dev/shm or /tmp/iceoryx2 (but iceoryx2's own
`.global_mgmt` segment). Exits 0 if every test passed, 1 otherwise, and
prints one line per test.

Tests:
- live3d:   viewer first (it waits), then the fake server: 3D tank, body,
            2,000 fluid points, 1 probe -> check_rrd (counts, entities, series)
- live2d:   fake server first (late viewer: mesh from history), 2D scene,
            2 probes, a new mesh generation every second
- convert3d, convert2d: a series made with vtk's writers (make_series.py)
            -> convert -> check_rrd
- convert_server: `sphaptic-server simulate haptic_wcsph --end 0.2` (if
            the binary is found) -> convert -> check_rrd
- live_server: `sphaptic-server serve haptic_wcsph` + live --save ->
            check_rrd (fails if the server publishes no `view`)
"""

import argparse
import glob
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import uuid

HERE = os.path.dirname(os.path.abspath(__file__))
VIEWER = os.path.dirname(HERE)
REPO = os.path.dirname(VIEWER)
PY = sys.executable


INSTALLED = False  # --installed: the `sphaptic-view` script of this Python's environment


def env():
    e = dict(os.environ)
    if not INSTALLED:  # the package next to this file, whatever is installed
        e["PYTHONPATH"] = VIEWER + os.pathsep + e.get("PYTHONPATH", "")
    e.setdefault("IOX2_LOG_LEVEL", "Error")
    return e


def viewer_cmd():
    if INSTALLED:
        script = os.path.join(os.path.dirname(PY), "sphaptic-view")
        return [script] if os.path.exists(script) else ["sphaptic-view"]
    return [PY, "-m", "sphaptic_view"]


class Failed(Exception):
    pass


def run(cmd, timeout, what):
    t0 = time.monotonic()
    p = subprocess.run(cmd, env=env(), capture_output=True, text=True, timeout=timeout,
                       cwd=REPO)
    if p.returncode != 0:
        raise Failed(f"{what} exited {p.returncode}:\n{p.stdout}{p.stderr}")
    return p, time.monotonic() - t0


def check(path, *args):
    run([PY, os.path.join(HERE, "check_rrd.py"), path, "--blueprint", *args], 120, "check_rrd")


def leftovers(prefix):
    out = []
    for root in ("/dev/shm", "/tmp/iceoryx2"):
        for dirpath, _, files in os.walk(root):
            out += [os.path.join(dirpath, f) for f in files
                    if f.startswith(prefix) and not f.endswith(".global_mgmt")]
    return out


def remove_global_mgmt(prefix):
    for f in glob.glob(f"/dev/shm/{prefix}*.global_mgmt"):
        try:
            os.remove(f)
        except OSError:
            pass


def live(tmp, name, server_args, viewer_first, duration, checks):
    prefix = f"sphv_{uuid.uuid4().hex[:10]}_"
    instance = f"view-test-{name}"
    rrd = os.path.join(tmp, f"{name}.rrd")
    frames_file = os.path.join(tmp, f"{name}.frames")
    server_cmd = [PY, os.path.join(HERE, "fake_server.py"), "--instance", instance,
                  "--iox2-prefix", prefix, "--duration", str(duration + 4),
                  "--frames-file", frames_file, *server_args]
    # A viewer started first waits 1.5 s for the server: give it that long more.
    live_cmd = [*viewer_cmd(), "live", "--instance", instance, "--iox2-prefix", prefix,
                "--save", rrd, "--duration", str(duration + (1.5 if viewer_first else 0))]
    procs = []
    try:
        first, second = (live_cmd, server_cmd) if viewer_first else (server_cmd, live_cmd)
        procs.append(subprocess.Popen(first, env=env(), stdout=subprocess.PIPE,
                                      stderr=subprocess.STDOUT, text=True, cwd=REPO))
        time.sleep(1.5)
        procs.append(subprocess.Popen(second, env=env(), stdout=subprocess.PIPE,
                                      stderr=subprocess.STDOUT, text=True, cwd=REPO))
        outputs = []
        for p in procs:
            out, _ = p.communicate(timeout=duration + 60)
            outputs.append(out)
            if p.returncode != 0:
                raise Failed(f"{p.args[1:3]} exited {p.returncode}:\n{out}")
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
    viewer_out = outputs[0] if viewer_first else outputs[1]
    summary = [line for line in viewer_out.splitlines() if "frames logged" in line]
    check(rrd, *checks)
    left = leftovers(prefix)
    remove_global_mgmt(prefix)
    if left:
        raise Failed(f"iceoryx2 files left behind: {left}")
    return summary[-1].replace("sphaptic-view: ", "") if summary else ""


def convert(tmp, name, make_args, checks):
    d = os.path.join(tmp, name)
    run([PY, os.path.join(HERE, "make_series.py"), d, *make_args], 120, "make_series")
    out = os.path.join(tmp, f"{name}.rrd")
    p, _ = run([*viewer_cmd(), "convert", d, "--out", out], 300, "convert")
    check(out, *checks)
    return p.stderr.strip().splitlines()[-1].replace("sphaptic-view convert: ", "")


def find_server(explicit):
    if explicit:
        return explicit
    for build in ("release", "debug"):
        path = os.path.join(REPO, "target", build, "sphaptic-server")
        if os.path.exists(path):
            return path
    return None


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--server-bin", help="sphaptic-server for convert_server (default: target/*/)")
    ap.add_argument("--only", nargs="*", help="run only these tests")
    ap.add_argument("--duration", type=float, default=3.0, help="seconds of each live test")
    ap.add_argument("--installed", action="store_true",
                    help="test the installed `sphaptic-view` (script next to this Python) "
                         "instead of the source next to this file")
    ap.add_argument("--keep", action="store_true", help="keep the temporary directory")
    args = ap.parse_args()
    global INSTALLED
    INSTALLED = args.installed

    tmp = tempfile.mkdtemp(prefix="sphaptic-view-tests-")
    d = args.duration
    k = str(max(int(d * 30 * 0.3), 5))  # at least 30 % of the frames at 30 Hz
    tests = {
        "live3d": lambda: live(tmp, "live3d", ["--fluid", "2000", "--probes", "1"], True, d, [
            "--fluid", "2000", "--min-frames", k, "--probes", "1",
            "--entities", "fluid", "walls/tank", "bodies/blob", "legend", "status",
            "--static", "walls/tank", "--cells", "walls/tank=12", "bodies/blob=12"]),
        "live2d": lambda: live(tmp, "live2d", ["--dimension", "2", "--fluid", "1500", "--probes",
                                               "2", "--regen-every", "1"], False, d, [
            "--fluid", "1500", "--min-frames", k, "--probes", "2",
            "--entities", "walls/tank", "bodies/blob",
            "--static", "walls/tank", "--cells", "walls/tank=4", "bodies/blob=4"]),
        "convert3d": lambda: convert(tmp, "convert3d", ["--frames", "6", "--fluid", "500"], [
            "--fluid", "500", "--min-frames", "6", "--probes", "1",
            "--entities", "fluid", "boundary", "walls/tank", "walls/paddle", "bodies/blob",
            "wall_forces", "plots/wall_force/*",
            "--static", "walls/tank", "boundary",
            "--cells", "walls/tank=12", "walls/paddle=12", "bodies/blob=12"]),
        "convert2d": lambda: convert(tmp, "convert2d", ["--frames", "4", "--fluid", "300",
                                                        "--dimension", "2"], [
            "--fluid", "300", "--min-frames", "4", "--probes", "1",
            "--static", "walls/tank", "--cells", "walls/tank=4", "bodies/blob=4"]),
    }
    server = find_server(args.server_bin)

    def convert_server():
        if server is None:
            return "SKIP: no sphaptic-server binary (pass --server-bin)"
        out_dir = os.path.join(tmp, "server_series")
        run([server, "simulate", "haptic_wcsph", "--out", out_dir, "--end", "0.2"], 300,
            "sphaptic-server simulate")
        out = os.path.join(tmp, "server.rrd")
        p, _ = run([*viewer_cmd(), "convert", out_dir, "--out", out], 300, "convert")
        # Whatever the scene holds: the fluid, and if recorded its walls and probes.
        check(out, "--entities", "fluid", "--min-frames", "2", "--series")
        walls = {re.sub(r"_\d{6}$", "", os.path.basename(f)[len("wall_"):-len(".vtp")])
                 for f in glob.glob(os.path.join(out_dir, "frames", "wall_*.vtp"))}
        if walls:
            check(out, "--cells", *[f"walls/{w}=+" for w in sorted(walls)])
        if glob.glob(os.path.join(out_dir, "frames", "probes_*.vtu")):
            check(out, "--entities", "probes/0", "probes/0/force", "plots/force/0", "--series")
        if os.path.exists(os.path.join(out_dir, "frames.csv")):
            check(out, "--min-frames", "2")
        return p.stderr.strip().splitlines()[-1].replace("sphaptic-view convert: ", "")

    tests["convert_server"] = convert_server

    def live_server():
        if server is None:
            return "SKIP: no sphaptic-server binary (pass --server-bin)"
        prefix = f"sphv_{uuid.uuid4().hex[:10]}_"
        instance = "view-test-server"
        rrd = os.path.join(tmp, "live_server.rrd")
        srv = subprocess.Popen([server, "serve", "haptic_wcsph", "--instance", instance,
                                "--iox2-prefix", prefix], env=env(), cwd=REPO,
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            p = subprocess.run([*viewer_cmd(), "live", "--instance", instance, "--iox2-prefix",
                                prefix, "--save", rrd, "--duration", str(d + 2)], env=env(),
                               cwd=REPO, capture_output=True, text=True, timeout=d + 60)
        finally:
            srv.terminate()
            try:
                srv_out, _ = srv.communicate(timeout=15)
            except subprocess.TimeoutExpired:
                srv.kill()
                srv_out, _ = srv.communicate()
        summary = [line for line in p.stderr.splitlines() if "frames logged" in line]
        if "reading sphaptic/" not in p.stderr and "waiting for sphaptic/" in p.stderr:
            remove_global_mgmt(prefix)
            raise Failed(f"the server published no view service:\n{p.stderr}\nserver:\n{srv_out}")
        if p.returncode != 0:
            raise Failed(f"live exited {p.returncode}:\n{p.stderr}\nserver:\n{srv_out}")
        check(rrd, "--entities", "fluid", "walls/*", "probes/0", "--min-frames", "10",
              "--probes", "1", "--cells", "walls/tank=+")
        left = leftovers(prefix)
        remove_global_mgmt(prefix)
        if left:
            raise Failed(f"iceoryx2 files left behind: {left}")
        return summary[-1].replace("sphaptic-view: ", "") if summary else ""

    tests["live_server"] = live_server

    failed = 0
    for name, test in tests.items():
        if args.only and name not in args.only:
            continue
        t0 = time.monotonic()
        try:
            note = test()
            word = "skip" if note.startswith("SKIP") else "ok  "
            print(f"{word} {name} ({time.monotonic() - t0:.1f} s) {note}", flush=True)
        except (Failed, subprocess.TimeoutExpired) as e:
            failed += 1
            print(f"FAIL {name} ({time.monotonic() - t0:.1f} s): {e}", flush=True)
    if args.keep:
        print(f"kept {tmp}")
    else:
        shutil.rmtree(tmp, ignore_errors=True)
    print("run_tests: all passed" if not failed else f"run_tests: {failed} failed", flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
