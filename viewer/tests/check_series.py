#!/usr/bin/env python3
"""Checks a ParaView series written by `sphaptic-server simulate` or
`serve --record` with VTK's own XML readers (not sphaptic's writer).

    python check_series.py DIR/scene.pvd --fluid 384 --min-frames 30 \
        --wall tank=4 --probe-hold 0.01,0,0.03 --hold-from 2.0

asserts:
- the collection parses and its timesteps increase; at least `--min-frames`;
- every `fluid` file holds `--fluid N` points with `velocity`, `density`,
  `pressure` (if given);
- every `--wall NAME=E` surface exists (`wall_NAME`) and, with coincident
  vertices merged, has exactly E boundary edges (0: closed; an open-topped
  box 4; a tube open at both ends twice its segments);
- every `--body NAME` surface exists (`body_NAME`), is closed and has
  `velocity` and `pressure`;
- with `--probe-hold X,Y,Z`: at least `--hold-frames` (default 30) frames
  have probe 0 active with its `device` array at the held pose (1e-5 m)
  (a released probe is parked, its last pose kept), and in those
  from `--settle` seconds (default 0.5) after the first of them the probe
  body lies within `--probe-tolerance` (default 5 mm) of it;
- `frames.csv` (if `--csv`) has one row per frame listed in the collection.
Exits 0 if all hold, 1 with one line per failure.
"""

import argparse
import csv
import os
import sys
import xml.etree.ElementTree as ET

import numpy as np
import vtk
from vtk.util.numpy_support import vtk_to_numpy


def read(path):
    reader = vtk.vtkXMLPolyDataReader() if path.endswith(".vtp") else vtk.vtkXMLUnstructuredGridReader()
    reader.SetFileName(path)
    reader.Update()
    if reader.GetErrorCode() != 0:
        raise RuntimeError(f"VTK cannot read {path}")
    return reader.GetOutput()


def arrays(data):
    pd = data.GetPointData()
    return {pd.GetArrayName(i): vtk_to_numpy(pd.GetArray(i)) for i in range(pd.GetNumberOfArrays())}


def boundary_edges(poly):
    clean = vtk.vtkCleanPolyData()
    clean.SetInputData(poly)
    clean.SetTolerance(1e-6)
    clean.Update()
    edges = vtk.vtkFeatureEdges()
    edges.SetInputData(clean.GetOutput())
    edges.BoundaryEdgesOn()
    edges.NonManifoldEdgesOn()
    edges.FeatureEdgesOff()
    edges.ManifoldEdgesOff()
    edges.Update()
    return edges.GetOutput().GetNumberOfLines()


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("pvd")
    ap.add_argument("--fluid", type=int)
    ap.add_argument("--min-frames", type=int, default=1)
    ap.add_argument("--wall", action="append", default=[], metavar="NAME=EDGES")
    ap.add_argument("--body", action="append", default=[])
    ap.add_argument("--probe-hold")
    ap.add_argument("--hold-frames", type=int, default=30)
    ap.add_argument("--settle", type=float, default=0.5)
    ap.add_argument("--probe-tolerance", type=float, default=0.005)
    ap.add_argument("--csv", action="store_true")
    args = ap.parse_args()

    failures = []
    root = ET.parse(args.pvd).getroot()
    base = os.path.dirname(args.pvd)
    entries = [(float(d.get("timestep")), d.get("name") or d.get("part"), os.path.join(base, d.get("file")))
               for d in root.iter("DataSet")]
    times = sorted({t for t, _, _ in entries})
    by_part = {}
    for t, name, path in entries:
        by_part.setdefault(name, []).append((t, path))
    if len(times) < args.min_frames:
        failures.append(f"{len(times)} timesteps, expected at least {args.min_frames}")
    if any(b <= a for a, b in zip(times, times[1:])):
        failures.append("timesteps do not increase")

    if args.fluid is not None:
        for t, path in by_part.get("fluid", []):
            data = read(path)
            a = arrays(data)
            if data.GetNumberOfPoints() != args.fluid:
                failures.append(f"fluid at t={t}: {data.GetNumberOfPoints()} points, expected {args.fluid}")
            missing = {"velocity", "density", "pressure"} - set(a)
            if missing:
                failures.append(f"fluid at t={t}: no {sorted(missing)}")
        if "fluid" not in by_part:
            failures.append("no fluid part")

    for spec in args.wall:
        name, edges = spec.split("=")
        files = by_part.get(f"wall_{name}")
        if not files:
            failures.append(f"no wall_{name} part (parts: {sorted(by_part)})")
            continue
        poly = read(files[-1][1])
        found = boundary_edges(poly)
        if poly.GetNumberOfCells() == 0:
            failures.append(f"wall_{name} has no cells")
        if found != int(edges):
            failures.append(f"wall_{name}: {found} boundary edges, expected {edges}")

    for name in args.body:
        files = by_part.get(f"body_{name}")
        if not files:
            failures.append(f"no body_{name} part")
            continue
        poly = read(files[-1][1])
        if boundary_edges(poly) != 0:
            failures.append(f"body_{name} is not closed")
        missing = {"velocity", "pressure"} - set(arrays(poly))
        if missing:
            failures.append(f"body_{name}: no {sorted(missing)}")

    if args.probe_hold:
        hold = np.array([float(x) for x in args.probe_hold.split(",")])
        held = []
        for t, path in sorted(by_part.get("probes", [])):
            data = read(path)
            a = arrays(data)
            for key in ("device", "force", "proxy", "radius", "active", "contacts"):
                if key not in a:
                    failures.append(f"t={t}: probes lack `{key}`")
            active = "active" in a and a["active"][0] == 1.0
            if active and "device" in a and np.abs(a["device"][0] - hold).max() <= 1e-5:
                held.append((t, vtk_to_numpy(data.GetPoints().GetData())[0]))
        if len(held) < args.hold_frames:
            failures.append(f"{len(held)} frames with the device at {hold}, expected {args.hold_frames}")
        settled = [(t, p) for t, p in held if t >= held[0][0] + args.settle] if held else []
        for t, position in settled:
            gap = np.linalg.norm(position - hold)
            if gap > args.probe_tolerance:
                failures.append(f"t={t}: probe body {position} is {gap * 1e3:.2f} mm from the pose")
        if held:
            print(f"check_series: {len(held)} frames held, {len(settled)} settled, largest gap "
                  f"{max((np.linalg.norm(p - hold) for _, p in settled), default=0) * 1e3:.2f} mm")

    if args.csv:
        path = os.path.join(base, "frames.csv")
        with open(path) as f:
            rows = list(csv.DictReader(f))
        if len(rows) != len(times):
            failures.append(f"frames.csv has {len(rows)} rows for {len(times)} frames")
        for column in ("sim_time", "solver_rate_hz", "real_time_factor", "answer_latency_mean_us"):
            if rows and column not in rows[0]:
                failures.append(f"frames.csv has no `{column}`")

    for f in failures:
        print(f"check_series: {f}", file=sys.stderr)
    if not failures:
        print(f"check_series: ok: {len(times)} frames, parts {sorted(by_part)}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
