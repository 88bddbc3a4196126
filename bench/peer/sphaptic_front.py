#!/usr/bin/env python3
"""Surge front of a sphaptic 3D dam-break run against Martin & Moyce (1952),
in the convention of splishsplash_dam_break.py (and server/src/validation.rs):
Z = (max x of the fluid within 4 dx of the floor + dx/2) / a, T = t sqrt(2g/a),
the error the largest |Z - Z_ref| / Z_ref over the reference points with
1 <= T <= 3. Reads the ParaView series `simulate` writes (run it with
--frame-rate 100 or so); needs numpy (the peer venv has it).

    python3 bench/peer/sphaptic_front.py OUT_DIR [--a 0.146] [--dx 0.00635]
"""
import argparse
import base64
import glob
import importlib.util
import json
import math
import pathlib
import re
import struct

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
_spec = importlib.util.spec_from_file_location("peer", HERE / "splishsplash_dam_break.py")
peer = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(peer)


def points(vtu):
    """Fluid positions of one `simulate` frame (binary VTU: a base64 UInt64
    byte count, then the base64 Float32 data)."""
    text = pathlib.Path(vtu).read_text()
    block = re.search(r"<Points>\s*<DataArray[^>]*format=\"binary\">([^<]+)<", text, re.S)
    data = block.group(1).strip()
    count = struct.unpack("<Q", base64.b64decode(data[:12]))[0]
    return np.frombuffer(base64.b64decode(data[12:])[:count], dtype="<f4").reshape(-1, 3)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out_dir")
    parser.add_argument("--a", type=float, default=0.146, help="column length a (m)")
    parser.add_argument("--dx", type=float, default=0.00635, help="particle spacing (m)")
    args = parser.parse_args()
    out = pathlib.Path(args.out_dir)
    pvd = next(iter(glob.glob(str(out / "*.pvd"))))
    frames = re.findall(r'timestep="([^"]+)"[^>]*file="([^"]*fluid_[^"]*)"', pathlib.Path(pvd).read_text())
    scale = math.sqrt(2 * 9.81 / args.a)
    series = []
    for t, name in frames:
        p = points(out / name)
        near = p[:, 2] < 4 * args.dx
        front = float(p[near, 0].max()) + 0.5 * args.dx if near.any() else 0.0
        series.append((float(t) * scale, front / args.a))
    error, pts = peer.max_front_error(series, peer.martin_moyce())
    print(json.dumps({"front_error_max": error, "front_error_points": pts}, indent=1))


if __name__ == "__main__":
    main()
