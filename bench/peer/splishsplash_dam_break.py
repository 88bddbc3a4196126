#!/usr/bin/env python3
"""SPlisHSPlasH 2.19 (pysplishsplash) 3D dam break: the peer measurement of issue 12.

A water column a x a x 2a (a = 0.146 m, length x, width z, height y; SPlisHSPlasH's
gravity is along -y) collapses along a 4a x a x 3a tank at particle radius 0.003175 m
(spacing dx = 6.35 mm, 23 x 46 x 23 = 24,334 fluid particles), headless, with DFSPH or
WCSPH. Prints one JSON object (or writes it to --json FILE): the cost of the stepping
loop and the surge front against Martin & Moyce (1952) in the repository's convention
(server/src/validation.rs): Z = x_front / a, T = t sqrt(2g/a), the front being the
largest x of the fluid within 4 dx of the floor plus half a spacing, measured from the
wall behind the column; the error is the largest |Z - Z_ref| / Z_ref over the reference
points with 1 <= T <= 3 of server/data/dam-break-data.csv, the simulated series
linearly interpolated at each.

Run with the venv that has the bindings:  .venv-peer/bin/python bench/peer/splishsplash_dam_break.py (see README.md)
The script re-executes itself with the system libGLdispatch in LD_PRELOAD (the wheel's
import segfaults on this Debian without it) and OMP_NUM_THREADS=2 unless they are set.
"""

import argparse
import ctypes.util
import json
import math
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

G = 9.81
A = 0.146
RADIUS = 0.003175
DX = 2.0 * RADIUS
TANK = (4 * A, 3 * A, A)  # x (length), y (height), z (width)
FRONT_BAND_SPACINGS = 4.0
MM_SOURCE = "martin_moyce_n2_2_a1.125in"
MM_WINDOW = (1.0, 3.0)
REPO = Path(__file__).resolve().parents[2]
REFERENCE_CSV = REPO / "server" / "data" / "dam-break-data.csv"
SERIES_DT = 0.01

# Default fixed time step (s) of each method (issue 12's peer rows).
DEFAULT_DT = {"dfsph": 1e-3, "wcsph": 2e-4}

# A unit cube centred at the origin, faces wound outward (as the package's UnitBox.obj).
UNIT_BOX_OBJ = """v -0.5 -0.5 0.5
v 0.5 -0.5 0.5
v -0.5 0.5 0.5
v 0.5 0.5 0.5
v -0.5 0.5 -0.5
v 0.5 0.5 -0.5
v -0.5 -0.5 -0.5
v 0.5 -0.5 -0.5
f 1 2 3
f 3 2 4
f 3 4 5
f 5 4 6
f 5 6 7
f 7 6 8
f 7 8 1
f 1 8 2
f 2 8 4
f 4 8 6
f 7 1 5
f 5 1 3
"""


def glvnd_dispatch_library():
    """Path of the system libGLdispatch.so.0 (Debian package libglvnd0), or None."""
    for candidate in (
        "/usr/lib/x86_64-linux-gnu/libGLdispatch.so.0",
        "/usr/lib64/libGLdispatch.so.0",
        "/usr/lib/libGLdispatch.so.0",
    ):
        if os.path.exists(candidate):
            return candidate
    return ctypes.util.find_library("GLdispatch")


def reexec_with_environment(threads):
    """Re-executes this script with libGLdispatch preloaded and OMP_NUM_THREADS set,
    both of which must be in place before the process loads the extension."""
    env = dict(os.environ)
    changed = False
    if "libGLdispatch" not in env.get("LD_PRELOAD", ""):
        lib = glvnd_dispatch_library()
        if lib is None:
            sys.exit("libGLdispatch.so.0 not found: apt-get install -y libglvnd0")
        env["LD_PRELOAD"] = ":".join(p for p in (lib, env.get("LD_PRELOAD", "")) if p)
        changed = True
    if env.get("OMP_NUM_THREADS") != str(threads):
        env["OMP_NUM_THREADS"] = str(threads)
        changed = True
    if changed:
        os.execve(sys.executable, [sys.executable] + sys.argv, env)


def parse_args():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--method", choices=["dfsph", "wcsph"], default="dfsph")
    p.add_argument("--end", type=float, default=0.4, help="simulated seconds (default 0.4)")
    p.add_argument("--dt", type=float, help="time step (s); default 1e-3 (dfsph), 2e-4 (wcsph)")
    p.add_argument(
        "--cfl",
        type=float,
        default=0.0,
        help="CFL factor of SPlisHSPlasH's standard CFL step, bounded by --dt; 0 (default): fixed dt",
    )
    p.add_argument("--threads", type=int, default=2, help="OpenMP threads (default 2)")
    p.add_argument(
        "--viscosity",
        type=float,
        default=1e-6,
        help="kinematic viscosity of SPlisHSPlasH's 'Standard' viscosity, m^2/s; default 1e-6 "
        "(water; DamBreakModel.json's 0.01, meant for its 2.5 m tank, blows this scene up)",
    )
    p.add_argument(
        "--boundary",
        choices=["bender2019", "akinci2012"],
        default="bender2019",
        help="boundary handling: volume maps (default, as DamBreakModel.json) or boundary particles",
    )
    p.add_argument(
        "--wall-offset",
        type=float,
        default=1.0,
        help="tank mesh faces this many spacings outside the column's faces (default 1; see README)",
    )
    p.add_argument("--max-error", type=float, default=0.05, help="DFSPH density error, percent (default 0.05)")
    p.add_argument("--max-error-v", type=float, default=0.1, help="DFSPH divergence error, percent (default 0.1)")
    p.add_argument("--stiffness", type=float, default=50000.0, help="WCSPH stiffness (default 50000)")
    p.add_argument("--exponent", type=float, default=7.0, help="WCSPH exponent (default 7)")
    p.add_argument("--json", type=Path, help="write the JSON here instead of stdout")
    p.add_argument(
        "--work-dir",
        type=Path,
        default=Path(tempfile.gettempdir()) / "splishsplash_dam_break",
        help="scene, output and SPlisHSPlasH's volume-map cache (kept between runs)",
    )
    return p.parse_args()


def scene_json(args, dt):
    """The SPlisHSPlasH scene of the dam break (package example DamBreakModel.json
    resized to the issue's geometry)."""
    method = {"wcsph": 0, "dfsph": 4}[args.method]
    boundary = {"akinci2012": 0, "bender2019": 2}[args.boundary]
    support = 4.0 * RADIUS
    # The volume map's wall density reaches half a support (one spacing) outside the
    # mesh, so the mesh sits --wall-offset spacings outside the column's faces.
    mesh = [s + 2.0 * args.wall_offset * DX for s in TANK]
    config = {
        "particleRadius": RADIUS,
        "simulationMethod": method,
        "gravitation": [0.0, -G, 0.0],
        "timeStepSize": dt,
        "cflMethod": 1 if args.cfl > 0 else 0,
        "cflFactor": args.cfl if args.cfl > 0 else 1.0,
        "cflMaxTimeStepSize": dt,
        "boundaryHandlingMethod": boundary,
        "stopAt": args.end,
        "DFSPH": {
            "minIterations": 2,
            "maxIterations": 100,
            "maxError": args.max_error,
            "maxIterationsV": 100,
            "maxErrorV": args.max_error_v,
            "enableDivergenceSolver": True,
        },
        "WCSPH": {"stiffness": args.stiffness, "exponent": args.exponent},
    }
    # Fluid blocks (denseMode 0) put particles from min + 2r to max - 2r at spacing 2r:
    # a block from -r to a + r fills [0, a] with particles r, r + dx, ..., a - r.
    block_min = [-RADIUS, -RADIUS, -RADIUS]
    block_max = [A + RADIUS, 2 * A + RADIUS, A + RADIUS]
    return {
        "Configuration": config,
        "Materials": [
            {
                "id": "Fluid",
                "density0": 1000,
                "viscosityMethod": 1,
                "Standard viscosity": {"viscosity": args.viscosity},
            }
        ],
        "RigidBodies": [
            {
                "geometryFile": "UnitBox.obj",
                "translation": [TANK[0] / 2, TANK[1] / 2, TANK[2] / 2],
                "rotationAxis": [1, 0, 0],
                "rotationAngle": 0,
                "scale": mesh,
                "isDynamic": False,
                "isWall": True,
                "mapInvert": True,
                "mapThickness": 0.0,
                # one volume-map cell per support radius, as DamBreakModel.json
                "mapResolution": [math.ceil(s / support) for s in mesh],
            }
        ],
        "FluidBlocks": [{"denseMode": 0, "start": block_min, "end": block_max}],
    }


def martin_moyce():
    """(T, Z) reference points of Martin & Moyce's n^2 = 2 column, from the repository's CSV."""
    points = []
    for line in REFERENCE_CSV.read_text().splitlines():
        if line.startswith("#"):
            continue
        fields = line.split(",")
        if len(fields) == 3 and fields[0] == MM_SOURCE:
            points.append((float(fields[1]), float(fields[2])))
    return sorted(points)


def interpolate(series, t):
    """Linear interpolation of [(T, Z)] at T = t; None outside the series."""
    for (t0, z0), (t1, z1) in zip(series, series[1:]):
        if t0 <= t <= t1:
            return z0 + (t - t0) / max(t1 - t0, sys.float_info.min) * (z1 - z0)
    return None


def max_front_error(series, reference):
    """Largest relative error over the reference points with 1 <= T <= 3 and the
    per-point errors; None if the series does not cover them."""
    points = []
    for t, z_ref in reference:
        if MM_WINDOW[0] <= t <= MM_WINDOW[1]:
            z = interpolate(series, t)
            if z is None:
                return None, []
            points.append({"T": t, "Z": z, "Z_ref": z_ref, "rel_error": (z - z_ref) / z_ref})
    return max(abs(p["rel_error"]) for p in points), points


def log_totals(log_file):
    """SPlisHSPlasH's own counters from its log: the summed 'SimStep' timer (ms) and the
    summed iteration counters."""
    totals = {}
    if not log_file.exists():
        return totals
    for line in log_file.read_text().splitlines():
        for key, label in (
            ("sim_step_ms", "Time sum: SimStep:"),
            ("iterations", "Total number: DFSPH - iterations:"),
            ("iterations_v", "Total number: DFSPH - iterationsV:"),
        ):
            if label in line:
                totals[key] = float(line.split(label)[1].split()[0])
    return totals


class Recorder:
    """The time-step callback: per-step iteration counts and the surge front, and the
    wall time between callbacks (the steps themselves, the callback's own work left
    out). The first step is not timed: SPlisHSPlasH builds the wall's volume map in the
    deferred initialisation that runSimulation does just before it."""

    def __init__(self, sph, np, fluid, time_step, time_manager, method, wall_offset):
        self.np = np
        self.wall_offset = wall_offset
        self.fluid = fluid
        self.time_step = time_step
        self.time_manager = time_manager
        self.iters = None
        if method == "dfsph":
            self.iters = (sph.TimeStepDFSPH.SOLVER_ITERATIONS, sph.TimeStepDFSPH.SOLVER_ITERATIONS_V)
        self.t_scale = math.sqrt(2.0 * G / A)
        self.steps = 0
        self.dt_sum = 0.0
        self.pressure_iterations = []
        self.divergence_iterations = []
        self.series = []  # (T, Z) every step
        self.coarse = []  # about every SERIES_DT of simulated time
        self.next_coarse = 0.0
        self.first_time = None  # simulated time after the first step
        self.first_entry = None  # wall clock when the first step's callback ran
        self.previous_exit = None
        self.timed_wall = 0.0  # wall seconds of steps 2..N, callback excluded
        self.max_escaped = 0

    def __call__(self):
        entered = time.perf_counter()
        t = self.time_manager.getTime()
        if self.previous_exit is None:
            self.first_time = t
            self.first_entry = entered
        else:
            self.timed_wall += entered - self.previous_exit
        self.steps += 1
        self.dt_sum += self.time_manager.getTimeStepSize()
        if self.iters is not None:
            self.pressure_iterations.append(self.time_step.getValueUInt(self.iters[0]))
            self.divergence_iterations.append(self.time_step.getValueUInt(self.iters[1]))
        n = self.fluid.numActiveParticles()
        x = self.np.asarray(self.fluid.getFieldBuffer("position"))[:n]
        near_floor = x[:, 1] < FRONT_BAND_SPACINGS * DX
        front = float(x[near_floor, 0].max()) + 0.5 * DX if near_floor.any() else 0.0
        z = front / A
        self.series.append((t * self.t_scale, z))
        if t >= self.next_coarse - 1e-9:
            self.coarse.append({"t": t, "T": t * self.t_scale, "front_m": front, "Z": z})
            self.next_coarse += SERIES_DT
            print(f"t = {t:.3f} s, step {self.steps}, Z = {z:.3f}", file=sys.stderr, flush=True)
        outside = (x < -self.wall_offset) | (x > self.np.array(TANK) + self.wall_offset)
        self.max_escaped = max(self.max_escaped, int(outside.any(axis=1).sum()))
        self.previous_exit = time.perf_counter()


def run(args):
    import numpy as np
    import pysplishsplash as sph

    dt = args.dt if args.dt is not None else DEFAULT_DT[args.method]
    work = args.work_dir
    work.mkdir(parents=True, exist_ok=True)
    (work / "UnitBox.obj").write_text(UNIT_BOX_OBJ)
    scene_file = work / f"scene-{args.method}-{os.getpid()}.json"
    scene_file.write_text(json.dumps(scene_json(args, dt), indent=1))
    out_dir = work / f"output-{os.getpid()}"

    base = sph.Exec.SimulatorBase()
    setup_start = time.perf_counter()
    base.init(["splishsplash_dam_break", "--no-gui", "--no-initial-pause", "--output-dir", str(out_dir), str(scene_file)], "dam break")
    base.initSimulation()
    setup_seconds = time.perf_counter() - setup_start

    sim = sph.Simulation.getCurrent()
    fluid = sim.getFluidModel(0)
    time_step = sim.getTimeStep()
    time_manager = sph.TimeManager.getCurrent()
    kernel = sim.getValueInt(sph.Simulation.KERNEL_METHOD)
    grad_kernel = sim.getValueInt(sph.Simulation.GRAD_KERNEL_METHOD)
    kernel_names = {
        sph.Simulation.ENUM_KERNEL_CUBIC: "cubic spline",
        sph.Simulation.ENUM_KERNEL_PRECOMPUTED_CUBIC: "precomputed (tabulated) cubic spline",
    }
    n_fluid = fluid.numActiveParticles()
    recorder = Recorder(sph, np, fluid, time_step, time_manager, args.method, args.wall_offset * DX)
    base.setTimeStepCB(recorder)
    # The loop steps while time <= stopAt: stop half a step early so the last step ends at --end.
    base.setValueFloat(sph.Exec.SimulatorBase.STOP_AT, args.end - 0.5 * dt)
    loop_start = time.perf_counter()
    base.runSimulation()
    sim_seconds = time_manager.getTime()
    deferred_init_and_first_step = recorder.first_entry - loop_start
    base.cleanup()  # writes SPlisHSPlasH's timers and counters to its log
    totals = log_totals(out_dir / "log" / "SPH_log.txt")
    shutil.rmtree(out_dir, ignore_errors=True)
    scene_file.unlink()

    error, points = max_front_error(recorder.series, martin_moyce())
    steps = recorder.steps
    timed_steps = steps - 1
    timed_sim = sim_seconds - recorder.first_time
    wall = recorder.timed_wall
    result = {
        "solver": "SPlisHSPlasH 2.19.0 (pysplishsplash)",
        "method": args.method,
        "time_step": (f"CFL factor {args.cfl}, max {dt} s" if args.cfl > 0 else f"fixed {dt} s"),
        "threads": int(os.environ.get("OMP_NUM_THREADS", "0")),
        "boundary": args.boundary,
        "kernel": kernel_names.get(kernel, str(kernel)),
        "grad_kernel": kernel_names.get(grad_kernel, str(grad_kernel)),
        "viscosity_standard_m2_s": args.viscosity,
        "dfsph_max_error_percent": args.max_error if args.method == "dfsph" else None,
        "dfsph_max_error_v_percent": args.max_error_v if args.method == "dfsph" else None,
        "wcsph_stiffness": args.stiffness if args.method == "wcsph" else None,
        "wcsph_exponent": args.exponent if args.method == "wcsph" else None,
        "wall_offset_spacings": args.wall_offset,
        "tank_mesh_m": [s + 2.0 * args.wall_offset * DX for s in TANK],
        "a_m": A,
        "particle_radius_m": RADIUS,
        "spacing_m": DX,
        "fluid_particles": n_fluid,
        "steps": steps,
        "mean_dt_s": recorder.dt_sum / steps,
        "sim_seconds": sim_seconds,
        "setup_seconds": setup_seconds,
        "deferred_init_and_first_step_seconds": deferred_init_and_first_step,
        "timed_steps": timed_steps,
        "timed_sim_seconds": timed_sim,
        "wall_seconds": wall,
        "sim_seconds_per_wall_second": timed_sim / wall,
        "particle_steps_per_second": n_fluid * timed_steps / wall,
        "splishsplash_simstep_timer_seconds_all_steps": totals.get("sim_step_ms", float("nan")) / 1000.0,
        "mean_pressure_iterations": (
            sum(recorder.pressure_iterations) / steps if recorder.pressure_iterations else None
        ),
        "mean_divergence_iterations": (
            sum(recorder.divergence_iterations) / steps if recorder.divergence_iterations else None
        ),
        "max_particles_outside_tank_mesh": recorder.max_escaped,
        "front_convention": "Z = (max x within 4 dx of the floor + dx/2 - 0) / a, x = 0 the column back face; T = t sqrt(2g/a)",
        "front_error_max": error,
        "front_error_window_T": list(MM_WINDOW),
        "front_error_points": points,
        "front_series": recorder.coarse,
    }
    return result


def main():
    args = parse_args()
    reexec_with_environment(args.threads)
    # SPlisHSPlasH logs to the C stdout: send it to stderr so stdout holds only the JSON.
    json_fd = os.dup(1)
    os.dup2(2, 1)
    try:
        result = run(args)
    finally:
        sys.stdout.flush()
        os.dup2(json_fd, 1)
    text = json.dumps(result, indent=2)
    if args.json:
        args.json.write_text(text + "\n")
    else:
        print(text)


if __name__ == "__main__":
    main()
