"""One frame of a sphaptic recording (`sphaptic-server serve --record DIR` or `simulate --out DIR`)
rendered with ParaView: the tank surface (semi-transparent), the fluid points coloured by pressure,
the probe spheres and the fluid's force on each active probe as an arrow.

    xvfb-run -a -s "-screen 0 1280x800x24" pvpython viewer/tools/paraview_shot.py \
        DIR/haptic_wcsph.pvd docs/images/paraview_recording.png [--time T] [--size 1280x800]
        [--range LO HI] [--force-scale M_PER_N]

Needs Debian's `paraview` and `python3-paraview` (pvpython; ParaView 5.11) and, without a display,
`xvfb` (Debian's ParaView is built for X: `pvpython --force-offscreen-rendering` without an
X server crashes in vtkXRenderWindowInteractor::Initialize). About 20-30 s for a 2,400-frame series.

Before rendering it checks the series and prints what it found: the PVDReader's timesteps
(count, range, spacing), the parts by name (the `.pvd` `name` attributes become the block names)
with their point counts, and the track of each probe in the `probes` part (sampled over the
series: its range of motion and whether it moves). Without --time it renders the middle of the
longest stretch of frames in which probe 0 is active and under the fluid's surface (the highest
fluid point of the first frame), at the frame of its middle third whose probe force is nearest
--arrow-newtons (0.5 N: the force is noisy, and a short arrow hides inside the sphere); with no
such stretch, the middle of the series.
"""

import argparse
import math
import sys

from paraview import servermanager
from paraview.simple import (
    ColorBy, CreateView, ExtractBlock, GetColorTransferFunction, GetScalarBar, Glyph,
    PVDReader, Render, SaveScreenshot, Show, Text, _DisableFirstRenderCameraReset,
)
from vtkmodules.numpy_interface import dataset_adapter as dsa
import numpy as np


def parse():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("pvd")
    p.add_argument("out")
    p.add_argument("--time", type=float, help="simulated time to render (default: mid-stir)")
    p.add_argument("--size", default="1280x800")
    p.add_argument("--range", nargs=2, type=float, metavar=("LO", "HI"),
                   help="pressure colour range in Pa (default: 2nd..98th percentile of the frame)")
    p.add_argument("--force-scale", type=float, default=0.1, help="arrow length, m per N (0.1)")
    p.add_argument("--samples", type=int, default=300, help="frames sampled for the probe track")
    p.add_argument("--arrow-newtons", type=float, default=0.5,
                   help="without --time: pick the mid-stir frame whose probe force is nearest this")
    return p.parse_args()


def blocks(mb):
    """{name: [leaf datasets]} of the PVDReader's output (one block per part)."""
    out = {}
    for i in range(mb.GetNumberOfBlocks()):
        md = mb.GetMetaData(i) if mb.HasMetaData(i) else None
        name = md.Get(mb.NAME()) if md is not None and md.Has(mb.NAME()) else f"block{i}"
        leaves, stack = [], [mb.GetBlock(i)]
        while stack:
            b = stack.pop()
            if b is None:
                continue
            if b.IsA("vtkMultiBlockDataSet"):
                stack.extend(b.GetBlock(k) for k in range(b.GetNumberOfBlocks()))
            else:
                leaves.append(b)
        out[name] = leaves
    return out


def fetch(src, t):
    src.UpdatePipeline(t)
    return blocks(servermanager.Fetch(src))


def points_of(leaves):
    arrs = [dsa.WrapDataObject(b).Points for b in leaves if b.GetNumberOfPoints()]
    return np.concatenate([np.asarray(a) for a in arrs]) if arrs else np.zeros((0, 3))


def array_of(leaves, name):
    arrs = [dsa.WrapDataObject(b).PointData[name] for b in leaves if b.GetNumberOfPoints()]
    return np.concatenate([np.asarray(a) for a in arrs]) if arrs else np.zeros((0,))


def select(src, name):
    """ExtractBlock of one part by name (ParaView 5.10+ selectors)."""
    return ExtractBlock(Input=src, Selectors=[f"/Root/{name}"])


def main():
    a = parse()
    w, h = (int(v) for v in a.size.split("x"))
    reader = PVDReader(FileName=a.pvd)
    ts = list(reader.TimestepValues)
    if not ts:
        sys.exit(f"{a.pvd}: no timesteps")
    dts = np.diff(ts) if len(ts) > 1 else np.array([0.0])
    print(f"timesteps: {len(ts)}, t = {ts[0]:.4f} .. {ts[-1]:.4f} s, spacing median "
          f"{np.median(dts) * 1e3:.2f} ms (min {dts.min() * 1e3:.2f}, max {dts.max() * 1e3:.2f})")

    first = fetch(reader, ts[0])
    print("parts: " + ", ".join(f"{n} ({sum(b.GetNumberOfPoints() for b in l)} points, "
                                f"{l[0].GetClassName() if l else '-'})" for n, l in first.items()))
    for need in ("fluid", "probes"):
        if need not in first:
            sys.exit(f"{a.pvd}: no part named {need!r}")
    surface = float(points_of(first["fluid"])[:, 2].max())

    # The probe track in the `probes` part, sampled over the series.
    probes = select(reader, "probes")
    step = max(1, len(ts) // a.samples)
    track = []  # (t, positions (P, 3), active (P,), |force| of probe 0)
    for t in ts[::step]:
        leaves = fetch(probes, t).get("probes", [])
        f = array_of(leaves, "force").reshape(-1, 3)
        track.append((t, points_of(leaves), array_of(leaves, "active"),
                      float(np.linalg.norm(f[0])) if f.size else 0.0))
    count = max(p.shape[0] for _, p, _, _ in track)
    for i in range(count):
        pos = np.array([p[i] for _, p, _, _ in track if p.shape[0] > i])
        act = np.array([act[i] if act.size > i else 0 for _, p, act, _ in track if p.shape[0] > i])
        span = pos.max(axis=0) - pos.min(axis=0)
        path = float(np.linalg.norm(np.diff(pos, axis=0), axis=1).sum())
        moved = "moves" if span.max() > 1e-6 else "does not move"
        print(f"probe {i}: {len(pos)} sampled frames, active in {int((act > 0).sum())}, {moved}: "
              f"x {pos[:, 0].min():+.4f}..{pos[:, 0].max():+.4f}, y {pos[:, 1].min():+.4f}.."
              f"{pos[:, 1].max():+.4f}, z {pos[:, 2].min():+.4f}..{pos[:, 2].max():+.4f} m, "
              f"path {path:.3f} m")

    if a.time is not None:
        t_show = min(ts, key=lambda t: abs(t - a.time))
    else:
        under = [(t, bool(act.size and act[0] > 0 and p[0, 2] < surface)) for t, p, act, _ in track]
        best, run = (0, 0), None  # longest stretch of samples with probe 0 active and under water
        for k, (_, ok) in enumerate(under + [(None, False)]):
            if ok and run is None:
                run = k
            elif not ok and run is not None:
                best = max(best, (k - run, run))
                run = None
        if best[0]:
            # in the middle third of that stretch, the sampled frame whose force is nearest
            # a.arrow_newtons (the force is noisy frame to frame; the arrow starts at the
            # probe's centre and is hidden inside the sphere when short)
            n, k0 = best
            mids = range(k0 + n // 3, k0 + max(n // 3 + 1, 2 * n // 3))
            k = min(mids, key=lambda k: abs(track[k][3] - a.arrow_newtons))
            t_show = under[k][0]
            print(f"probe 0 under the surface (z < {surface:.4f} m) from t = {under[k0][0]:.3f} "
                  f"to {under[k0 + n - 1][0]:.3f} s; middle third: picked t = {t_show:.3f} s, "
                  f"|F| = {track[k][3]:.3f} N (nearest {a.arrow_newtons:g} N)")
        else:
            t_show = ts[len(ts) // 2]
            print("probe 0 never under the surface: rendering the middle of the series")
    now = fetch(reader, t_show)
    pressure = array_of(now["fluid"], "pressure")
    lo, hi = a.range if a.range else (float(v) for v in np.percentile(pressure, (2, 98)))
    ppos = points_of(now["probes"])
    force = array_of(now["probes"], "force").reshape(-1, 3)
    print(f"rendering t = {t_show:.4f} s: {pressure.size} fluid points, pressure "
          f"{pressure.min():.0f}..{pressure.max():.0f} Pa (colours {lo:.0f}..{hi:.0f}), probe 0 at "
          f"{np.round(ppos[0], 4).tolist()} m, force {np.round(force[0], 3).tolist()} N")

    _DisableFirstRenderCameraReset()
    view = CreateView("RenderView")
    view.ViewSize = [w, h]
    view.ViewTime = t_show
    view.OrientationAxesVisibility = 1
    view.Background = [1.0, 1.0, 1.0]
    try:  # ParaView >= 5.10 uses palettes; a plain white background needs this switched off
        view.UseColorPaletteForBackground = 0
    except AttributeError:
        pass

    walls = [n for n in now if n.startswith("wall_") and n != "wall_forces"]
    for name in walls:
        d = Show(select(reader, name), view)
        d.Representation = "Surface With Edges"
        d.DiffuseColor = [0.55, 0.6, 0.7]
        d.AmbientColor = [0.55, 0.6, 0.7]
        d.EdgeColor = [0.2, 0.22, 0.3]
        d.Opacity = 0.25
        d.ColorArrayName = ["POINTS", ""]

    fluid = Show(select(reader, "fluid"), view)
    fluid.Representation = "Points"
    fluid.RenderPointsAsSpheres = 1
    fluid.PointSize = 13
    ColorBy(fluid, ("POINTS", "pressure"))
    lut = GetColorTransferFunction("pressure")
    lut.ApplyPreset("Viridis (matplotlib)", True)
    lut.RescaleTransferFunction(lo, hi)
    lut.AutomaticRescaleRangeMode = "Never"
    bar = GetScalarBar(lut, view)
    bar.Title = "pressure (Pa)"
    bar.ComponentTitle = ""
    bar.TitleColor = bar.LabelColor = [0.1, 0.1, 0.1]
    bar.WindowLocation = "Any Location"
    bar.Position = [0.88, 0.25]
    bar.ScalarBarLength = 0.5
    bar.HorizontalTitle = 1
    bar.RangeLabelFormat = "%-.0f"
    bar.LabelFormat = "%-.0f"
    fluid.SetScalarBarVisibility(view, True)

    for name in sorted(n for n in now if n.startswith("probe_")):
        i = int(name.split("_")[1])
        active = i < force.shape[0] and bool(array_of(now["probes"], "active")[i] > 0)
        d = Show(select(reader, name), view)
        d.ColorArrayName = ["POINTS", ""]
        d.DiffuseColor = [0.85, 0.2, 0.2] if active else [0.6, 0.6, 0.6]
        d.Opacity = 0.55 if active else 0.35
        d.Specular = 0.3

    arrows = Glyph(Input=probes, GlyphType="Arrow")
    arrows.OrientationArray = ["POINTS", "force"]
    arrows.ScaleArray = ["POINTS", "force"]
    arrows.ScaleFactor = a.force_scale
    arrows.GlyphMode = "All Points"
    d = Show(arrows, view)
    d.ColorArrayName = ["POINTS", ""]
    d.DiffuseColor = [0.9, 0.1, 0.1]

    label = Text(Text=f"haptic_wcsph, serve --record: t = {t_show:.2f} s (simulated); "
                      f"force arrow {a.force_scale:g} m/N")
    d = Show(label, view)
    d.Color = [0.1, 0.1, 0.1]
    d.FontSize = 14
    d.WindowLocation = "Upper Left Corner"

    view.CameraFocalPoint = [0.0, 0.0, 0.05]
    view.CameraPosition = [0.19, -0.26, 0.19]
    view.CameraViewUp = [0.0, 0.0, 1.0]
    view.CameraViewAngle = 30.0
    view.CameraParallelProjection = 0
    Render(view)
    SaveScreenshot(a.out, view, ImageResolution=[w, h])
    print(f"saved {a.out}")


if __name__ == "__main__":
    main()
