#!/usr/bin/env python3
"""A stand-in for the sphaptic server's view services, for testing the viewer.

Publishes `sphaptic/<instance>/view_mesh`, `.../view` and `.../status` with
the exact wire layout of `proto/src/view.rs` (created with `open_or_create`
and the QoS of `proto/src/builders.rs`, as the server does):
- a box tank (6 quads = 12 triangles, one static wall part `tank`),
- a small moving cube body `blob` (12 triangles),
- `--fluid` points sloshing in the tank, `--probes` probes moving in circles
  with a force.
`--dimension 2` makes a 2D scene instead (segments [a, b, b], z = 0).

    python fake_server.py --instance fake --iox2-prefix test_x --duration 10
"""

import argparse
import ctypes
import math
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))  # the viewer package, installed or not

import iceoryx2 as iox2  # noqa: E402

from sphaptic_view import iox, wire  # noqa: E402

TANK = (0.2, 0.1, 0.15)


def box(lo, hi):
    """8 vertices and 12 outward triangles of an axis-aligned box."""
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    v = np.array(
        [[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
         [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]],
        dtype=np.float32,
    )
    quads = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (2, 3, 7, 6), (1, 2, 6, 5), (0, 4, 7, 3)]
    tris = []
    for a, b, c, d in quads:
        tris += [(a, b, c), (a, c, d)]
    return v, np.array(tris, dtype=np.uint32)


def rectangle(lo, hi):
    """4 vertices (z = 0) and 4 segments [a, b, b] of a rectangle."""
    (x0, y0), (x1, y1) = lo, hi
    v = np.array([[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0]], dtype=np.float32)
    segs = np.array([[0, 1, 1], [1, 2, 2], [2, 3, 3], [3, 0, 0]], dtype=np.uint32)
    return v, segs


class Scene:
    def __init__(self, fluid, probes, dimension):
        self.dimension = dimension
        self.n_probes = probes
        if dimension == 3:
            self.tank_v, self.tank_c = box((0, 0, 0), TANK)
            self.blob_v0, self.blob_c = box((-0.01, -0.01, -0.01), (0.01, 0.01, 0.01))
            side = int(math.ceil(fluid ** (1 / 3)))
            g = np.stack(np.meshgrid(*(np.arange(side),) * 3, indexing="ij"), -1).reshape(-1, 3)
            self.base = (g[:fluid] + 0.5) * np.array([TANK[0], TANK[1], TANK[2] * 0.5]) / side
        else:
            self.tank_v, self.tank_c = rectangle((0, 0), (TANK[0], TANK[2]))
            self.blob_v0, self.blob_c = rectangle((-0.01, -0.01), (0.01, 0.01))
            side = int(math.ceil(fluid ** 0.5))
            g = np.stack(np.meshgrid(np.arange(side), np.arange(side), indexing="ij"), -1)
            g = g.reshape(-1, 2)[:fluid]
            self.base = np.zeros((fluid, 3))
            self.base[:, :2] = (g + 0.5) * np.array([TANK[0], TANK[2] * 0.5]) / side
        self.base = self.base.astype(np.float32)
        self.fluid = fluid

    def parts(self):
        """(name, kind, vertices, cells, moving) of the mesh, walls first."""
        return [
            ("tank", wire.PART_WALL, self.tank_v, self.tank_c, 0),
            ("blob", wire.PART_BODY, self.blob_v0, self.blob_c, 1),
        ]

    def fluid_at(self, t):
        pos = self.base.copy()
        up = 1 if self.dimension == 2 else 2
        wave = 0.01 * np.sin(2 * math.pi * (0.8 * t) + 30.0 * pos[:, 0])
        pos[:, up] += wave
        speed = np.abs(0.01 * 2 * math.pi * 0.8 * np.cos(2 * math.pi * 0.8 * t + 30.0 * pos[:, 0]))
        pressure = 1000.0 * 9.81 * np.clip(TANK[2] * 0.5 - pos[:, up], 0, None)
        return pos, speed.astype(np.float32), pressure.astype(np.float32)

    def blob_at(self, t):
        centre = np.array([0.1, 0.05, 0.1 + 0.02 * math.sin(t)], dtype=np.float32)
        if self.dimension == 2:
            centre = np.array([0.1, 0.1 + 0.02 * math.sin(t), 0], dtype=np.float32)
        return self.blob_v0 * (1.0 + 0.2 * math.sin(3 * t)) + centre

    def probe_at(self, i, t):
        a = 2 * math.pi * (0.25 * t + i / max(self.n_probes, 1))
        z = 0.05 if self.dimension == 3 else 0.0
        pos = np.array([0.1 + 0.05 * math.cos(a), 0.05 + 0.03 * math.sin(a), z])
        if self.dimension == 2:
            pos = np.array([0.1 + 0.05 * math.cos(a), 0.05 + 0.03 * math.sin(a), 0.0])
        force = np.array([0.0, 0.0, 0.5 + 0.3 * math.sin(3 * t)])
        if self.dimension == 2:
            force = np.array([0.0, 0.5 + 0.3 * math.sin(3 * t), 0.0])
        return pos, force


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--instance", default="fake")
    ap.add_argument("--iox2-prefix", default=None)
    ap.add_argument("--fluid", type=int, default=2000, help="fluid points per frame")
    ap.add_argument("--probes", type=int, default=1)
    ap.add_argument("--dimension", type=int, choices=(2, 3), default=3)
    ap.add_argument("--rate", type=float, default=30.0, help="frames per second")
    ap.add_argument("--duration", type=float, default=10.0, help="seconds (0: forever)")
    ap.add_argument("--regen-every", type=float, default=0.0,
                    help="republish the mesh with a new generation every S seconds")
    ap.add_argument("--no-update-connections", action="store_true",
                    help="never call update_connections() on the mesh publisher (to test "
                         "what a late viewer gets then)")
    ap.add_argument("--frames-file", help="write the number of frames sent here at the end")
    args = ap.parse_args()

    scene = Scene(args.fluid, min(args.probes, wire.MAX_VIEW_PROBES), args.dimension)
    parts = scene.parts()
    mesh_points = sum(len(p[2]) for p in parts)
    n_cells = sum(len(p[3]) for p in parts)

    node = iox.make_node(args.iox2_prefix, name="fake-sphaptic-server")
    mesh_svc = iox.view_mesh_builder(node, args.instance).open_or_create()
    view_svc = iox.view_builder(node, args.instance).open_or_create()
    status_svc = iox.status_builder(node, args.instance).open_or_create()
    mesh_pub = mesh_svc.publisher_builder().initial_max_slice_len(n_cells).create()
    view_pub = (view_svc.publisher_builder()
                .initial_max_slice_len(args.fluid + mesh_points).create())
    status_pub = status_svc.publisher_builder().create()

    generation = 1

    def send_mesh():
        sample = mesh_pub.loan_slice_uninit(n_cells)
        h = wire.ViewMeshHeader()
        h.generation = generation
        h.part_count = len(parts)
        h.dimension = args.dimension
        first_vertex = first_cell = 0
        out = np.frombuffer((ctypes.c_char * (n_cells * 12)).from_address(sample.payload_ptr),
                            dtype=np.uint32).reshape(n_cells, 3)
        for k, (name, kind, verts, cl, moving) in enumerate(parts):
            p = h.parts[k]
            p.name = wire.encode_name(name)
            p.kind, p.first_vertex, p.vertex_count = kind, first_vertex, len(verts)
            p.first_cell, p.cell_count, p.moving = first_cell, len(cl), moving
            out[first_cell:first_cell + len(cl)] = cl
            first_vertex += len(verts)
            first_cell += len(cl)
        ctypes.memmove(sample.user_header_ptr, ctypes.byref(h), ctypes.sizeof(h))
        sample.assume_init().send()

    send_mesh()
    period = 1.0 / args.rate
    start = time.monotonic()
    next_frame = start
    next_status = start
    next_regen = start + args.regen_every if args.regen_every else None
    frame = 0
    n = args.fluid + mesh_points
    try:
        while not args.duration or time.monotonic() - start < args.duration:
            now = time.monotonic()
            t = now - start
            if next_regen is not None and now >= next_regen:
                generation += 1
                send_mesh()
                next_regen += args.regen_every
            if not args.no_update_connections:
                mesh_pub.update_connections()  # deliver the mesh history to late viewers
            pos, speed, pressure = scene.fluid_at(t)
            sample = view_pub.loan_slice_uninit(n)
            out = np.frombuffer(
                (ctypes.c_char * (n * wire.VIEW_POINT_DTYPE.itemsize)).from_address(sample.payload_ptr),
                dtype=wire.VIEW_POINT_DTYPE,
            )
            out["position"][: args.fluid] = pos
            out["speed"][: args.fluid] = speed
            out["pressure"][: args.fluid] = pressure
            k = args.fluid
            for name, kind, verts, _, _ in parts:
                v = scene.blob_at(t) if kind == wire.PART_BODY else verts
                out["position"][k:k + len(v)] = v
                out["speed"][k:k + len(v)] = 0
                out["pressure"][k:k + len(v)] = 0
                k += len(v)
            h = wire.ViewHeader()
            h.frame = frame
            h.server_time_ns = time.monotonic_ns()
            h.mesh_generation = generation
            h.sim_time = t
            h.solver_rate_hz = 400.0 + 10 * math.sin(t)
            h.real_time_factor = 0.9
            h.haptic_rate_hz = 1000.0
            h.answer_latency_mean_us = 40.0 + 5 * math.sin(t)
            h.answer_latency_max_us = 120.0
            h.fluid_total = args.fluid
            h.fluid_points = args.fluid
            h.stride = 1
            h.mesh_points = mesh_points
            h.probe_count = scene.n_probes
            h.dimension = args.dimension
            for i in range(scene.n_probes):
                ppos, force = scene.probe_at(i, t)
                p = h.probes[i]
                p.position[:] = ppos
                p.proxy[:] = ppos + np.array([0.0, 0.0, 0.002])
                p.device[:] = ppos + np.array([0.0, 0.0, 0.004])
                p.force[:] = force
                p.radius = 0.01
                p.contacts = 12
                p.active = 1
            ctypes.memmove(sample.user_header_ptr, ctypes.byref(h), ctypes.sizeof(h))
            sample.assume_init().send()
            frame += 1
            if now >= next_status:
                s = wire.ServerStatus()
                s.server_time_ns = time.monotonic_ns()
                s.particle_count = args.fluid
                s.sim_time = t
                s.solver_rate_hz = 400.0
                s.haptic_rate_hz = 1000.0
                s.real_time_factor = 0.9
                s.fluid_method = wire.encode_name("fake")
                s.protocol_version = wire.PROTOCOL_VERSION
                s.max_probes = scene.n_probes
                status_pub.send_copy(s)
                next_status += 1.0
            next_frame += period
            iox.sleep_until(next_frame)
    except KeyboardInterrupt:
        pass
    if args.frames_file:
        with open(args.frames_file, "w") as f:
            f.write(f"{frame}\n")
    print(f"fake_server: sent {frame} frames of {args.fluid} fluid points", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
