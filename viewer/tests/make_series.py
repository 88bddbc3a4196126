#!/usr/bin/env python3
"""Writes a small ParaView series like `sphaptic-server simulate --out DIR`, with vtk's writers.

For testing `sphaptic-view convert` without the server. Parts, as the server
names them: `fluid` (.vtu, velocity/density/pressure), `boundary` (.vtu,
static, `wall`), `wall_tank` (.vtp, static), `wall_paddle` (.vtp, moving),
`body_blob` (.vtp, velocity/pressure), `probes` (.vtu, force/proxy/device/
radius/active/contacts), `probe_0` (.vtp sphere), `wall_forces` (.vtu,
force/wall); plus `frames.csv`. `--dimension 2` writes line cells for the
walls and bodies and z = 0. Files: VTK XML, inline base64 binary, UInt64
headers, Float32 point data, Int64 connectivity/offsets.

    python make_series.py DIR --frames 5 --fluid 300
"""

import argparse
import math
import os
import sys

import numpy as np
from vtkmodules.util import numpy_support as nps
from vtkmodules.vtkCommonCore import vtkPoints
from vtkmodules.vtkCommonDataModel import (
    VTK_VERTEX, vtkCellArray, vtkPolyData, vtkUnstructuredGrid,
)
from vtkmodules.vtkFiltersSources import vtkSphereSource
from vtkmodules.vtkIOXML import vtkXMLPolyDataWriter, vtkXMLUnstructuredGridWriter


def _points(xyz):
    pts = vtkPoints()
    pts.SetData(nps.numpy_to_vtk(np.ascontiguousarray(xyz, dtype=np.float32), deep=True))
    return pts


def _arrays(target, arrays):
    for name, values in arrays.items():
        a = nps.numpy_to_vtk(np.ascontiguousarray(values, dtype=np.float32), deep=True)
        a.SetName(name)
        target.GetPointData().AddArray(a)


def _cells(cells):
    """A vtkCellArray of equal-size cells (rows of `cells`), Int64 offsets/connectivity."""
    cells = np.asarray(cells, dtype=np.int64)
    n, k = cells.shape if cells.size else (0, 1)
    ca = vtkCellArray()
    offsets = nps.numpy_to_vtkIdTypeArray(np.arange(0, (n + 1) * k, k, dtype=np.int64), deep=True)
    conn = nps.numpy_to_vtkIdTypeArray(cells.reshape(-1).astype(np.int64), deep=True)
    ca.SetData(offsets, conn)
    return ca


def _setup(writer, path):
    writer.SetFileName(path)
    writer.SetDataModeToBinary()  # inline base64
    writer.SetHeaderTypeToUInt64()
    writer.SetCompressorTypeToNone()


def write_points(path, xyz, arrays):
    grid = vtkUnstructuredGrid()
    grid.SetPoints(_points(xyz))
    n = len(xyz)
    grid.SetCells(VTK_VERTEX, _cells(np.arange(n).reshape(n, 1)))
    _arrays(grid, arrays)
    w = vtkXMLUnstructuredGridWriter()
    _setup(w, path)
    w.SetInputData(grid)
    assert w.Write() == 1, path


def write_surface(path, xyz, cells, arrays=None, lines=False):
    poly = vtkPolyData()
    poly.SetPoints(_points(xyz))
    if lines:
        poly.SetLines(_cells(cells))
    else:
        poly.SetPolys(_cells(cells))
    _arrays(poly, arrays or {})
    w = vtkXMLPolyDataWriter()
    _setup(w, path)
    w.SetInputData(poly)
    assert w.Write() == 1, path


def box(lo, hi):
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    v = np.array([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
                  [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]], dtype=np.float32)
    quads = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (2, 3, 7, 6), (1, 2, 6, 5), (0, 4, 7, 3)]
    return v, np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])


def rect(lo, hi):
    (x0, y0), (x1, y1) = lo, hi
    v = np.array([[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0]], dtype=np.float32)
    return v, np.array([[0, 1], [1, 2], [2, 3], [3, 0]])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir")
    ap.add_argument("--name", default="series")
    ap.add_argument("--frames", type=int, default=5)
    ap.add_argument("--fluid", type=int, default=300)
    ap.add_argument("--dt", type=float, default=0.01)
    ap.add_argument("--dimension", type=int, choices=(2, 3), default=3)
    args = ap.parse_args()

    d2 = args.dimension == 2
    frames_dir = os.path.join(args.dir, "frames")
    os.makedirs(frames_dir, exist_ok=True)
    rng = np.random.default_rng(1)
    fluid0 = rng.uniform((0, 0, 0), (0.2, 0.1, 0.07), size=(args.fluid, 3)).astype(np.float32)
    if d2:
        fluid0[:, 2] = 0
    entries = []  # (time, part, file)

    if d2:
        tank_v, tank_c = rect((0, 0), (0.2, 0.15))
        blob_v, blob_c = rect((-0.01, -0.01), (0.01, 0.01))
        paddle_v, paddle_c = rect((0.0, 0.0), (0.01, 0.05))
    else:
        tank_v, tank_c = box((0, 0, 0), (0.2, 0.1, 0.15))
        blob_v, blob_c = box((-0.01, -0.01, -0.01), (0.01, 0.01, 0.01))
        paddle_v, paddle_c = box((0, 0, 0), (0.01, 0.1, 0.05))
    boundary = np.concatenate([tank_v, tank_v * 0.98]).astype(np.float32)
    write_points(os.path.join(frames_dir, "boundary.vtu"), boundary,
                 {"wall": np.zeros(len(boundary))})
    write_surface(os.path.join(frames_dir, "wall_tank.vtp"), tank_v, tank_c, lines=d2)

    rows = []
    for f in range(args.frames):
        t = f * args.dt
        tag = f"{f:06d}"

        def add(part, ext):
            file = f"frames/{part}_{tag}.{ext}"
            entries.append((t, part, file))
            return os.path.join(args.dir, file)

        pos = fluid0.copy()
        pos[:, 1 if d2 else 2] += 0.005 * math.sin(10 * t)
        vel = np.zeros_like(pos)
        vel[:, 1 if d2 else 2] = 0.05 * math.cos(10 * t)
        pressure = 1000 * 9.81 * np.clip(0.07 - pos[:, 1 if d2 else 2], 0, None)
        write_points(add("fluid", "vtu"), pos,
                     {"velocity": vel, "density": np.full(len(pos), 1000.0), "pressure": pressure})
        shift = np.array([0.02 * math.sin(5 * t) + 0.01, 0, 0], dtype=np.float32)
        write_surface(add("wall_paddle", "vtp"), paddle_v + shift, paddle_c, lines=d2)
        centre = np.array([0.1, 0.1 if d2 else 0.05, 0 if d2 else 0.1 + 0.01 * t], np.float32)
        write_surface(add("body_blob", "vtp"), blob_v + centre, blob_c,
                      {"velocity": np.zeros((len(blob_v), 3)),
                       "pressure": np.full(len(blob_v), 50.0)}, lines=d2)
        probe = np.array([[0.1 + 0.03 * math.cos(t), 0.05, 0 if d2 else 0.05]], np.float32)
        write_points(add("probes", "vtu"), probe, {
            "force": [[0, 0, 0.5 + t]], "proxy": probe + [0, 0, 0.001],
            "device": probe + [0, 0, 0.002], "radius": [0.01], "active": [1], "contacts": [7],
        })
        sphere = vtkSphereSource()
        sphere.SetRadius(0.01)
        sphere.SetCenter(*map(float, probe[0]))
        sphere.Update()
        w = vtkXMLPolyDataWriter()
        _setup(w, add("probe_0", "vtp"))
        w.SetInputData(sphere.GetOutput())
        w.Write()
        write_points(add("wall_forces", "vtu"), np.array([[0.1, 0.05, 0.0], [0.02, 0.05, 0.02]]),
                     {"force": [[0, 0, -3.0 - t], [1.0, 0, 0]], "wall": [0, 1]})
        for part, file in (("boundary", "frames/boundary.vtu"), ("wall_tank", "frames/wall_tank.vtp")):
            entries.append((t, part, file))
        rows.append((f, t, 0.1 * f, 400.0, 0.9, 1000.0, 40.0, 120.0))

    parts = []
    for _, part, _ in entries:
        if part not in parts:
            parts.append(part)
    with open(os.path.join(args.dir, f"{args.name}.pvd"), "w") as out:
        out.write('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1" '
                  'byte_order="LittleEndian">\n  <Collection>\n')
        for t, part, file in entries:
            out.write(f'    <DataSet timestep="{t}" group="" part="{parts.index(part)}" '
                      f'name="{part}" file="{file}"/>\n')
        out.write("  </Collection>\n</VTKFile>\n")
    with open(os.path.join(args.dir, "frames.csv"), "w") as out:
        out.write("frame,sim_time,wall_time,solver_rate_hz,real_time_factor,haptic_rate_hz,"
                  "answer_latency_mean_us,answer_latency_max_us\n")
        for r in rows:
            out.write(",".join(str(v) for v in r) + "\n")
    print(f"make_series: {args.frames} frames of {args.fluid} fluid points in {args.dir}",
          file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
