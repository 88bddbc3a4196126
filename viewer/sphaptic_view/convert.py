"""`sphaptic-view convert DIR`: a recording directory (ParaView series) to .rrd.

The series is what `sphaptic-server simulate --out DIR` or `serve --record
DIR` writes: `DIR/<name>.pvd` (a VTK Collection of `<DataSet timestep part
name file>` entries), the files under `DIR/frames/`, and `DIR/frames.csv`
with the per-frame server figures. The VTK files are read with the `vtk`
package (install `sphaptic-view[convert]`), independently of the server's
writer. The entity paths are the live viewer's (see `scene.py`).
"""

import csv
import os
import sys
import time
import xml.etree.ElementTree as ET

import numpy as np
import rerun as rr

from . import scene

CSV_COLUMNS = (
    "frame", "sim_time", "wall_time", "solver_rate_hz", "real_time_factor",
    "haptic_rate_hz", "answer_latency_mean_us", "answer_latency_max_us",
)


def _import_vtk():
    try:
        from vtkmodules.util import numpy_support
        from vtkmodules.vtkIOXML import vtkXMLPolyDataReader, vtkXMLUnstructuredGridReader
    except ImportError as e:
        raise SystemExit(
            "sphaptic-view convert needs the vtk package: pip install 'sphaptic-view[convert]' "
            f"(or pip install vtk) ({e})"
        )
    return numpy_support, vtkXMLUnstructuredGridReader, vtkXMLPolyDataReader


class Dataset:
    """Points, point arrays and cells of one VTK XML file."""

    def __init__(self, points, arrays, polys, lines):
        self.points = points  # (N, 3) float32
        self.arrays = arrays  # name -> ndarray (N,) or (N, k)
        self.polys = polys  # (T, 3) uint32 triangles
        self.lines = lines  # (S, 3) uint32 segments [a, b, b]

    def array(self, name, components=1):
        a = self.arrays.get(name)
        if a is None:
            return None
        if components > 1:
            return a.reshape(-1, components)
        return a.reshape(-1)


class VtkFiles:
    def __init__(self):
        self.np_support, ug, pd = _import_vtk()
        self.ug_reader = ug()
        self.pd_reader = pd()

    def _np(self, vtk_array):
        return self.np_support.vtk_to_numpy(vtk_array) if vtk_array is not None else None

    def _cells(self, cell_array, kind):
        if cell_array is None or cell_array.GetNumberOfCells() == 0:
            return np.zeros((0, 3), dtype=np.uint32)
        offsets = self._np(cell_array.GetOffsetsArray()).astype(np.int64)
        conn = self._np(cell_array.GetConnectivityArray()).astype(np.int64)
        sizes = np.diff(offsets)
        starts = offsets[:-1]
        out = []
        for size in np.unique(sizes):
            first = starts[sizes == size]
            if kind == "polys" and size >= 3:
                # fan triangulation of each polygon: (v0, vk, vk+1)
                for k in range(1, size - 1):
                    out.append(np.stack([conn[first], conn[first + k], conn[first + k + 1]], 1))
            elif kind == "lines" and size >= 2:
                for k in range(size - 1):
                    a, b = conn[first + k], conn[first + k + 1]
                    out.append(np.stack([a, b, b], 1))
        if not out:
            return np.zeros((0, 3), dtype=np.uint32)
        return np.concatenate(out).astype(np.uint32)

    def read(self, path) -> Dataset:
        poly = path.endswith(".vtp")
        reader = self.pd_reader if poly else self.ug_reader
        reader.SetFileName(path)
        reader.Update()
        data = reader.GetOutput()
        if data is None or data.GetNumberOfPoints() == 0:
            empty = np.zeros((0, 3), dtype=np.float32)
            return Dataset(empty, {}, np.zeros((0, 3), np.uint32), np.zeros((0, 3), np.uint32))
        points = self._np(data.GetPoints().GetData()).astype(np.float32, copy=True)
        pd = data.GetPointData()
        arrays = {}
        for k in range(pd.GetNumberOfArrays()):
            arr = pd.GetArray(k)
            if arr is not None:
                arrays[arr.GetName()] = np.array(self._np(arr))
        if poly:
            polys = self._cells(data.GetPolys(), "polys")
            lines = self._cells(data.GetLines(), "lines")
        else:
            polys = lines = np.zeros((0, 3), dtype=np.uint32)
        return Dataset(points, arrays, polys, lines)


def read_pvd(path):
    """[(time, [(part name, absolute file)])] in the order of the collection."""
    root = ET.parse(path).getroot()
    base = os.path.dirname(os.path.abspath(path))
    frames, index = [], {}
    for ds in root.iter("DataSet"):
        t = float(ds.get("timestep", "0") or 0)
        name = ds.get("name") or ds.get("part") or ""
        file = ds.get("file")
        if not file:
            continue
        if t not in index:
            index[t] = len(frames)
            frames.append((t, []))
        frames[index[t]][1].append((name, os.path.join(base, file)))
    return frames


def read_csv(path):
    rows = []
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            parsed = {}
            for key, value in row.items():
                if key is None:
                    continue
                try:
                    parsed[key.strip()] = float(value)
                except (TypeError, ValueError):
                    parsed[key.strip()] = None
            rows.append(parsed)
    return rows


class Converter:
    def __init__(self, args):
        self.logger = scene.SceneLogger(
            color=args.color, radius=args.radius, force_scale=args.force_scale,
            value_range=args.range,
        )
        self.auto_radius = args.radius is None
        self.files = VtkFiles()
        self.logged_static = {}  # part -> file logged static
        self.counts = {}
        self.have_probes_part = False
        self.walls_csv = False

    def part(self, name, file, static):
        if static and self.logged_static.get(name) == file:
            return
        if name.startswith("probe_") and self.have_probes_part:
            return  # drawn from `probes` (a sphere of its radius)
        if not os.path.exists(file):
            print(f"sphaptic-view convert: {file} is missing, skipped", file=sys.stderr)
            return
        d = self.files.read(file)
        self.counts[name] = self.counts.get(name, 0) + 1
        lg = self.logger
        if name == "fluid":
            vel = d.array("velocity", 3)
            speed = (np.linalg.norm(vel, axis=1).astype(np.float32) if vel is not None
                     else np.zeros(d.points.shape[0], np.float32))
            pressure = d.array("pressure")
            if pressure is None:
                pressure = np.zeros(d.points.shape[0], np.float32)
            lg.fluid(d.points, speed, pressure)
        elif name == "boundary":
            wall = d.array("wall")
            class_ids = wall.astype(np.uint16) if wall is not None else None
            rr.log("boundary", rr.Points3D(d.points, radii=lg.radius * 0.5, class_ids=class_ids),
                   static=static)
        elif name.startswith("wall_forces"):
            force = d.array("force", 3)
            if force is None:
                return
            rr.log("wall_forces", rr.Arrows3D(origins=d.points, vectors=force * lg.force_scale,
                                              colors=[scene.FORCE_COLOR]))
            if self.walls_csv:
                return  # plotted from walls.csv, by wall name
            wall = d.array("wall")
            for k in range(force.shape[0]):
                label = int(wall[k]) if wall is not None else k
                rr.log(f"plots/wall_force/{label}", rr.Scalars(float(np.linalg.norm(force[k]))))
        elif name.startswith("wall_") or name.startswith("body_"):
            is_body = name.startswith("body_")
            short = name[5:]
            cells, dim = (d.polys, 3) if d.polys.shape[0] or not d.lines.shape[0] else (d.lines, 2)
            if d.polys.shape[0] and d.lines.shape[0]:
                cells = d.polys
            if is_body:
                lg.body(short, d.points, cells, dim)
            else:
                lg.wall(short, d.points, cells, dim, static)
        elif name == "probes":
            n = d.points.shape[0]
            zeros = np.zeros((n, 3))
            force = d.array("force", 3)
            proxy = d.array("proxy", 3)
            device = d.array("device", 3)
            radius = d.array("radius")
            active = d.array("active")
            for i in range(n):
                lg.probe(
                    i, d.points[i],
                    (proxy if proxy is not None else d.points)[i],
                    (device if device is not None else d.points)[i],
                    (force if force is not None else zeros)[i],
                    float(radius[i]) if radius is not None else 0.005,
                    bool(active[i]) if active is not None else True,
                )
        elif name.startswith("probe_"):
            i = name[len("probe_"):]
            lg.surface(f"probes/{i}", d.points, d.polys, 3, static, scene.PROBE_COLOR)
        else:
            path = f"other/{name}"
            if d.polys.shape[0]:
                lg.surface(path, d.points, d.polys, 3, static, scene.WALL_COLOR)
            elif d.lines.shape[0]:
                lg.surface(path, d.points, d.lines, 2, static, scene.WALL_COLOR)
            else:
                rr.log(path, rr.Points3D(d.points, radii=lg.radius), static=static)
        if static:
            self.logged_static[name] = file


def log_walls_csv(path, logger) -> int:
    """`walls.csv` (time, `<wall>.fx`, `.fy`[, `.fz`][, `.p`]): the interval-mean force of
    the fluid on each wall -> `plots/wall_force/<wall>` [|F|, Fx, Fy(, Fz)] (N; N/m in 2D),
    and the mean pressure of a compliant wall -> `plots/wall_pressure/<wall>` (Pa)."""
    if not os.path.exists(path):
        return 0
    rows = read_csv(path)
    if not rows:
        return 0
    walls = []
    for key in rows[0]:
        wall, dot, q = key.rpartition(".")
        if dot and wall not in walls and q in ("fx", "fy", "fz", "p"):
            walls.append(wall)
    for wall in walls:
        axes = [q for q in ("fx", "fy", "fz") if f"{wall}.{q}" in rows[0]]
        names = ["|F|"] + [f"F{q[1]}" for q in axes]
        rr.log(f"plots/wall_force/{wall}",
               rr.SeriesLines(names=[f"{n} {wall}" for n in names]), static=True)
    count = 0
    for row in rows:
        t = row.get("time")
        if t is None:
            continue
        logger.set_time(t)
        count += 1
        for wall in walls:
            f = [row.get(f"{wall}.{q}") for q in ("fx", "fy", "fz") if f"{wall}.{q}" in row]
            if f and all(v is not None for v in f):
                f = np.array(f, dtype=np.float64)
                rr.log(f"plots/wall_force/{wall}",
                       rr.Scalars(np.concatenate([[np.sqrt(f @ f)], f])))
            p = row.get(f"{wall}.p")
            if p is not None:
                rr.log(f"plots/wall_pressure/{wall}", rr.Scalars(p))
    return count


def first_look(frames, files, auto_radius, logger):
    """Before logging: the first fluid file's median spacing (sets the auto radius and the
    2D line radius) and a 3D eye for the blueprint, framing the bounding box of the
    first frame's walls (else of the fluid), looking at the fluid's centre."""
    from .live import particle_spacing

    fluid_file = next((f for _, parts in frames for n, f in parts
                       if n == "fluid" and os.path.exists(f)), None)
    fluid_box = None
    if fluid_file is not None:
        pts = files.read(fluid_file).points
        if pts.shape[0] > 1:
            logger.set_spacing(particle_spacing(pts), auto_radius)
        if pts.shape[0]:
            fluid_box = (pts.min(axis=0), pts.max(axis=0))
    boxes, dims = [], set()
    for name, file in (frames[0][1] if frames else []):
        if name.startswith("wall_") and name != "wall_forces" and os.path.exists(file):
            d = files.read(file)
            if d.points.shape[0]:
                boxes.append((d.points.min(axis=0), d.points.max(axis=0)))
                dims.add(3 if d.polys.shape[0] or not d.lines.shape[0] else 2)
    if not boxes and fluid_box is not None:
        boxes.append(fluid_box)
    if not boxes:
        return None
    lo = np.min([b[0] for b in boxes], axis=0)
    hi = np.max([b[1] for b in boxes], axis=0)
    dim = 2 if dims == {2} or (not dims and abs(hi[2] - lo[2]) == 0) else 3
    target = None if fluid_box is None else 0.5 * (fluid_box[0] + fluid_box[1])
    return scene.bounds_eye(lo, hi, dim, target)


def run(args) -> int:
    t_start = time.monotonic()
    directory = args.dir
    pvds = sorted(f for f in os.listdir(directory) if f.endswith(".pvd")) if os.path.isdir(directory) else []
    if not pvds:
        print(f"sphaptic-view convert: no .pvd in {directory}", file=sys.stderr)
        return 2
    if len(pvds) > 1:
        print(f"sphaptic-view convert: several .pvd in {directory}, converting {pvds[0]}",
              file=sys.stderr)
    pvd = os.path.join(directory, pvds[0])
    frames = read_pvd(pvd)
    out = args.out or os.path.join(directory, os.path.splitext(pvds[0])[0] + ".rrd")

    # A part is static when every entry lists the same file: walls and the
    # boundary particles (written once, listed at every time); a part seen
    # once is static only if it is a wall or the boundary.
    files_of, entries_of = {}, {}
    for _, parts in frames:
        for name, file in parts:
            files_of.setdefault(name, set()).add(file)
            entries_of[name] = entries_of.get(name, 0) + 1
    wall_like = lambda n: n == "boundary" or (n.startswith("wall_") and n != "wall_forces")
    static = {
        name for name, files in files_of.items()
        if len(files) == 1 and (entries_of[name] > 1 or wall_like(name)) and name != "wall_forces"
    }

    converter = Converter(args)
    converter.have_probes_part = "probes" in files_of
    converter.walls_csv = os.path.exists(os.path.join(directory, "walls.csv"))
    eye = first_look(frames, converter.files, converter.auto_radius, converter.logger)
    from .live import file_recording

    recording = file_recording()  # noqa: F841 - the global recording, batched for a file
    rr.set_log_time_enabled(False)
    rr.set_log_tick_enabled(False)
    rr.save(out, default_blueprint=scene.blueprint(eye=eye))
    try:
        for t, parts in frames:
            converter.logger.set_time(t)
            for name, file in parts:
                converter.part(name, file, name in static)
        csv_path = os.path.join(directory, "frames.csv")
        rows = read_csv(csv_path) if os.path.exists(csv_path) else []
        for row in rows:
            if row.get("sim_time") is None:
                continue
            converter.logger.set_time(row["sim_time"])
            converter.logger.rates(
                row.get("solver_rate_hz"), row.get("real_time_factor"), row.get("haptic_rate_hz"),
                row.get("answer_latency_mean_us"), row.get("answer_latency_max_us"),
            )
        walls_rows = log_walls_csv(os.path.join(directory, "walls.csv"), converter.logger)
    finally:
        recording = rr.get_global_data_recording()
        if recording is not None:
            recording.flush(timeout_sec=60.0)
        rr.disconnect()
    parts = ", ".join(f"{k} {v}" for k, v in sorted(converter.counts.items()))
    print(
        f"sphaptic-view convert: {len(frames)} frames, {len(rows)} frames.csv rows, "
        f"{walls_rows} walls.csv rows -> {out} "
        f"({os.path.getsize(out)} bytes, {time.monotonic() - t_start:.2f} s); files read: {parts}",
        file=sys.stderr,
    )
    return 0
