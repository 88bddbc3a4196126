"""`sphaptic-view live`: read a running server's view services, log to Rerun.

The reader never blocks the server: it only receives iceoryx2 samples
(safe-overflow services, the server overwrites what a slow reader has not
taken). It polls at `--poll-hz`, keeps only the newest frame, copies what it
needs out of shared memory and releases the sample before logging.
"""

import signal
import sys
import time

import numpy as np
import rerun as rr

from . import iox, scene, wire


class MeshPart:
    __slots__ = ("name", "kind", "first_vertex", "vertex_count", "cells", "moving", "logged")

    def __init__(self, part: wire.ViewPart, cells: np.ndarray):
        self.name = wire.decode_name(part.name) or f"part{part.first_cell}"
        self.kind = part.kind
        self.first_vertex = part.first_vertex
        self.vertex_count = part.vertex_count
        self.cells = cells
        self.moving = bool(part.moving) or part.kind == wire.PART_BODY
        self.logged = False

    @property
    def path(self):
        return ("bodies/" if self.kind == wire.PART_BODY else "walls/") + self.name


class Mesh:
    """A private copy of one `view_mesh` message."""

    def __init__(self, sample):
        header = iox.header_copy(sample, wire.ViewMeshHeader)
        payload = sample.payload()
        all_cells = wire.slice_array(payload.as_ptr(), payload.len(), wire.VIEW_CELL_DTYPE)
        self.generation = header.generation
        self.dimension = header.dimension
        self.parts = []
        for k in range(min(header.part_count, wire.MAX_VIEW_PARTS)):
            p = header.parts[k]
            end = min(p.first_cell + p.cell_count, all_cells.size)
            cells = np.array(all_cells["vertices"][p.first_cell:end], dtype=np.uint32)
            if cells.size and int(cells.max()) >= p.vertex_count:
                cells = cells[(cells < p.vertex_count).all(axis=1)]
            self.parts.append(MeshPart(p, cells))


class Stats:
    def __init__(self):
        self.frames = 0
        self.skipped = 0
        self.cpu_s = 0.0
        self.points = 0


class LiveReader:
    def __init__(self, args, sink=None):
        self.args = args
        self.sink = sink if sink is not None else Sink(args)
        self.logger = scene.SceneLogger(
            color=args.color, radius=args.radius, force_scale=args.force_scale,
            value_range=args.range,
        )
        self.node = iox.make_node(args.iox2_prefix)
        self.view_sub = self.mesh_sub = self.status_sub = None
        self._next_status_try = 0.0
        self.mesh = None
        self.pending_mesh = None
        self.waiting_said = set()
        self.last_frame = None
        self.probes_shown = 0
        self.stats = Stats()
        self.auto_radius = args.radius is None
        self.spacing_known = False
        self.eye_sent = False
        self.fluid_bounds = None  # (lo, hi) of the first frame's fluid
        self.first_frame_at = None

    # -- connecting ---------------------------------------------------------
    def _say_once(self, key, text):
        if key not in self.waiting_said:
            self.waiting_said.add(key)
            print(f"sphaptic-view: {text}", file=sys.stderr, flush=True)

    def connect(self):
        """Opens what exists of the three services; True once `view` and `view_mesh` are open."""
        inst = self.args.instance
        if self.view_sub is None:
            svc = iox.try_open(iox.view_builder(self.node, inst))
            if svc is None:
                self._say_once("view", f"waiting for sphaptic/{inst}/view ...")
            else:
                self.view_sub = svc.subscriber_builder().create()
                self._view_service = svc
        if self.mesh_sub is None:
            svc = iox.try_open(iox.view_mesh_builder(self.node, inst))
            if svc is None:
                self._say_once("mesh", f"waiting for sphaptic/{inst}/view_mesh ...")
            else:
                self.mesh_sub = svc.subscriber_builder().create()
                self._mesh_service = svc
        if self.status_sub is None and time.monotonic() >= self._next_status_try:
            self._next_status_try = time.monotonic() + 1.0  # optional: look once a second
            try:
                svc = iox.try_open(iox.status_builder(self.node, inst))
            except iox.OpenFailed as e:  # optional: go on without it
                self._say_once("status", f"not reading sphaptic/{inst}/status: {e}")
                self._next_status_try = float("inf")
                svc = None
            if svc is not None:
                self.status_sub = svc.subscriber_builder().create()
                self._status_service = svc
        ok = self.view_sub is not None and self.mesh_sub is not None
        if ok and "connected" not in self.waiting_said:
            self._say_once("connected", f"reading sphaptic/{inst}/view")
        return ok

    # -- one poll -----------------------------------------------------------
    def poll(self):
        if self.status_sub is not None:
            sample = iox.newest(self.status_sub)
            if sample is not None:
                status = iox.payload_copy(sample, wire.ServerStatus)
                sample.delete()
                self.log_status(status)
        if self.mesh_sub is not None:
            sample = iox.newest(self.mesh_sub)
            if sample is not None:
                mesh = Mesh(sample)
                sample.delete()
                self.pending_mesh = mesh
        if self.view_sub is None:
            return
        sample = iox.newest(self.view_sub)
        if sample is None:
            return
        t0 = time.thread_time()
        self.log_frame(sample)
        self.stats.cpu_s += time.thread_time() - t0

    def log_status(self, s: wire.ServerStatus):
        effects = ", ".join(wire.decode_name(n) for n in s.effect_names[: min(s.effect_count, 16)])
        stages = ", ".join(
            f"{wire.decode_name(n)} {t:.3g} s"
            for n, t in zip(s.stage_names[: min(s.stage_count, 16)], s.stage_seconds)
        )
        text = (
            f"**sim time** {s.sim_time:.4f} s, **particles** {s.particle_count}, "
            f"**method** {wire.decode_name(s.fluid_method) or '-'}\n\n"
            f"solver {s.solver_rate_hz:.1f} Hz, real-time factor {s.real_time_factor:.3f}, "
            f"haptic {s.haptic_rate_hz:.1f} Hz\n\n"
            f"probes connected {s.connected_probes}/{s.max_probes}, poses answered "
            f"{s.poses_answered}, rejected {s.rejected_poses}, stale {s.stale_answers}\n\n"
            f"pressure iterations {s.pressure_iterations:.2f}, density error "
            f"{s.density_error:.3g}, flags {s.flags:#x}\n\n"
            f"effects: {effects or '-'}\n\nstages: {stages or '-'}"
        )
        self.logger.set_time(s.sim_time)
        rr.log("status", rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN))

    def log_frame(self, sample):
        h = iox.header_copy(sample, wire.ViewHeader)
        payload = sample.payload()
        n = payload.len()
        points = wire.slice_array(payload.as_ptr(), n, wire.VIEW_POINT_DTYPE)
        nf = min(h.fluid_points, n)
        fluid = points[:nf]
        if self.args.max_points and nf > self.args.max_points:
            fluid = fluid[:: -(-nf // self.args.max_points)]
        # Copy out of shared memory, then give the sample back at once.
        fluid_pos = np.array(fluid["position"])
        fluid_speed = np.array(fluid["speed"])
        fluid_pressure = np.array(fluid["pressure"])
        nm = min(h.mesh_points, n - nf)
        mesh_pos = np.array(points["position"][nf:nf + nm])
        sample.delete()

        if self.last_frame is not None and h.frame != self.last_frame + 1 and h.frame > self.last_frame:
            self.stats.skipped += h.frame - self.last_frame - 1
        self.last_frame = h.frame
        self.stats.frames += 1
        self.stats.points = fluid_pos.shape[0]

        self.logger.set_time(h.sim_time)
        if not self.spacing_known and fluid_pos.shape[0] > 1:
            spacing = particle_spacing(fluid_pos)
            self.logger.set_spacing(spacing, self.auto_radius)
            self.spacing_known = True
            self.fluid_bounds = (fluid_pos.min(axis=0), fluid_pos.max(axis=0))
            if self.auto_radius:
                print(f"sphaptic-view: point radius {self.logger.radius:.4g} m "
                      f"({scene.SceneLogger.RADIUS_FACTOR} x the particle spacing "
                      f"{spacing:.4g} m)", file=sys.stderr, flush=True)
        self.logger.fluid(fluid_pos, fluid_speed, fluid_pressure)
        self.log_surfaces(h, mesh_pos)
        if not self.eye_sent:
            if self.first_frame_at is None:
                self.first_frame_at = time.monotonic()
            elif time.monotonic() - self.first_frame_at > self.MESH_WAIT_S:
                self.send_camera(None, None, h.dimension or 3)  # no mesh: frame the fluid
        probes = min(h.probe_count, wire.MAX_VIEW_PROBES)
        for i in range(probes):
            p = h.probes[i]
            self.logger.probe(i, tuple(p.position), tuple(p.proxy), tuple(p.device),
                              tuple(p.force), p.radius, p.active)
        for i in range(probes, self.probes_shown):  # probes gone (a rebuilt scene)
            self.logger.clear(f"probes/{i}", static=False)
        self.probes_shown = probes
        self.logger.rates(h.solver_rate_hz, h.real_time_factor, h.haptic_rate_hz,
                          h.answer_latency_mean_us, h.answer_latency_max_us)

    def log_surfaces(self, h, mesh_pos):
        pending = self.pending_mesh
        if pending is not None:
            if self.mesh is not None and pending.generation == self.mesh.generation:
                self.pending_mesh = None  # the same mesh again
            elif pending.generation == h.mesh_generation:
                self.switch_mesh(pending)
        mesh = self.mesh
        if mesh is None or mesh.generation != h.mesh_generation:
            self._say_once(f"gen{h.mesh_generation}",
                           f"waiting for the mesh of generation {h.mesh_generation}")
            return
        dim = h.dimension or mesh.dimension
        if not self.eye_sent:
            self.send_camera(mesh, mesh_pos, dim)
        for part in mesh.parts:
            end = part.first_vertex + part.vertex_count
            if end > mesh_pos.shape[0]:
                continue
            if part.moving or not part.logged:
                pos = mesh_pos[part.first_vertex:end]
                static = not part.moving
                if part.kind == wire.PART_BODY:
                    self.logger.body(part.name, pos, part.cells, dim)
                else:
                    self.logger.wall(part.name, pos, part.cells, dim, static)
                part.logged = True

    MESH_WAIT_S = 10.0  # frames without a mesh for this long: frame the fluid instead

    def send_camera(self, mesh, mesh_pos, dim):
        """Once, with the first mesh: the blueprint, its 3D eye framing the walls'
        bounding box (the fluid's if there are no walls), looking at the fluid's centre
        (see `Sink`)."""
        self.eye_sent = True
        boxes = []
        for want in (lambda p: p.kind != wire.PART_BODY, lambda p: True):
            for part in (mesh.parts if mesh is not None else []):
                end = part.first_vertex + part.vertex_count
                if want(part) and part.vertex_count and end <= mesh_pos.shape[0]:
                    pos = mesh_pos[part.first_vertex:end]
                    boxes.append((pos.min(axis=0), pos.max(axis=0)))
            if boxes:
                break
        if not boxes and self.fluid_bounds is not None:
            boxes.append(self.fluid_bounds)
        if not boxes:
            self.sink.send_blueprint(None)
            return
        lo = np.min([b[0] for b in boxes], axis=0)
        hi = np.max([b[1] for b in boxes], axis=0)
        target = None
        if self.fluid_bounds is not None:
            target = 0.5 * (self.fluid_bounds[0] + self.fluid_bounds[1])
        self.sink.send_blueprint(scene.bounds_eye(lo, hi, dim, target))

    def switch_mesh(self, mesh):
        """A new generation: clear the surfaces that are gone, re-log static ones."""
        new_paths = {p.path for p in mesh.parts}
        old = self.mesh.parts if self.mesh is not None else []
        for part in old:
            if part.path not in new_paths:
                self.logger.clear(part.path, static=not part.moving)
        self.mesh = mesh
        self.pending_mesh = None


def median_spacing(pos: np.ndarray, samples: int = 256) -> float:
    """Median nearest-neighbour distance of up to `samples` points against all (brute force, chunked)."""
    n = pos.shape[0]
    rng = np.random.default_rng(0)
    pick = rng.choice(n, size=min(samples, n), replace=False)
    best = np.full(pick.size, np.inf)
    p = pos.astype(np.float32)
    for start in range(0, n, 8192):
        block = p[start:start + 8192]
        d2 = ((p[pick, None, :] - block[None, :, :]) ** 2).sum(axis=2)
        own = (pick[:, None] - start) == np.arange(block.shape[0])[None, :]
        d2[own] = np.inf
        d2[d2 == 0] = np.inf
        best = np.minimum(best, d2.min(axis=1))
    finite = best[np.isfinite(best)]
    return float(np.sqrt(np.median(finite))) if finite.size else 0.004


# An .rrd file is read back later: batch into fewer, larger chunks than the
# default (a flush every 200 ms makes one chunk per entity each time, thousands per
# minute, which the web viewer ingests slowly). Live sinks keep Rerun's defaults.
FILE_BATCHER = dict(flush_tick=2.0, flush_num_bytes=8 << 20)


def file_recording():
    """The global recording, for a file sink: like `rr.init`, with `FILE_BATCHER`'s batching."""
    cfg = rr.ChunkBatcherConfig(**FILE_BATCHER)
    return rr.RecordingStream("sphaptic", make_default=True, batcher_config=cfg)


def density_spacing(pos: np.ndarray) -> float:
    """The mean spacing of the points from their number density: (volume / N)^(1/d) over the
    2nd..98th percentile box, d the number of axes the points extend along (2 in a 2D scene)."""
    if pos.shape[0] < 2:
        return 0.0
    lo, hi = np.percentile(pos, (2.0, 98.0), axis=0)
    ext = hi - lo
    big = ext[ext > 1e-6 * max(float(ext.max()), 1e-30)]
    if big.size == 0:
        return 0.0
    return float((np.prod(big) / pos.shape[0]) ** (1.0 / big.size))


def particle_spacing(pos: np.ndarray) -> float:
    """The fluid's particle spacing: the median nearest-neighbour distance, but not less
    than the spacing from the number density. SPH particles are often clumped in pairs
    or small groups (haptic_wcsph: a median nearest distance of 2.6 mm on a 8.7 mm
    mean spacing), which would make the points far too small."""
    return max(median_spacing(pos), density_spacing(pos))


class Sink:
    """Where the log goes, and its one blueprint.

    The blueprint (`scene.blueprint(live=True)`) is sent once, with the camera,
    when the first mesh arrives (`send_blueprint`), on this recording stream: a
    blueprint from a separate `rr.init` made the web viewer switch to an empty
    recording, and a second blueprint on the same stream (an eyeless default at
    the start, then one with the eye) was not reliably the one a web viewer
    showed when it loaded the file. So `--save` opens the file only then (Rerun
    buffers what is logged before in memory and writes it first), and the live
    sinks connect without a blueprint and get it then.
    """

    def __init__(self, args):
        self.args = args
        self.sent = False
        if args.save:
            self.recording = file_recording()
            self.where = args.save
        else:
            rr.init("sphaptic", spawn=False)
            self.recording = rr.get_global_data_recording()
            if args.connect:
                rr.connect_grpc(args.connect)
                self.where = args.connect
            elif args.web:
                serve = getattr(rr, "serve_relay", None) or rr.serve_grpc
                url = serve()
                rr.serve_web_viewer(connect_to=url, open_browser=False, web_port=args.web_port)
                self.where = (f"a web viewer: open http://127.0.0.1:{args.web_port}/?url={url} "
                              f"(relay {url})")
            else:
                rr.spawn()
                self.where = "a spawned Rerun viewer"
        print(f"sphaptic-view: logging to {self.where}", file=sys.stderr, flush=True)

    def send_blueprint(self, eye=None):
        """The blueprint with the 3D eye `eye` (None: Rerun's automatic camera), once."""
        if self.sent:
            return
        self.sent = True
        blueprint = scene.blueprint(live=True, eye=eye)
        if self.args.save:
            rr.save(self.args.save, default_blueprint=blueprint)
        else:
            rr.send_blueprint(blueprint, make_active=True, make_default=True)


def _terminate(signum, frame):
    raise KeyboardInterrupt


def run(args) -> int:
    signal.signal(signal.SIGTERM, _terminate)
    signal.signal(signal.SIGINT, _terminate)  # also when started in the background
    sink = Sink(args)
    start = time.monotonic()
    stop_at = start + args.duration if args.duration else None
    period = 1.0 / max(args.poll_hz, 1.0)
    reader = None
    code = 0
    cpu0 = time.process_time()
    try:
        reader = LiveReader(args, sink)
        next_poll = time.monotonic()
        while stop_at is None or time.monotonic() < stop_at:
            if reader.connect():
                reader.poll()
                next_poll += period
            else:
                next_poll += max(period, 0.25)
            now = time.monotonic()
            if next_poll < now:  # late: don't try to catch up
                next_poll = now
            if stop_at is not None:
                next_poll = min(next_poll, stop_at)
            iox.sleep_until(next_poll)
    except KeyboardInterrupt:
        print("sphaptic-view: interrupted", file=sys.stderr, flush=True)
    except iox.OpenFailed as e:
        print(f"sphaptic-view: cannot open the view services: {e}", file=sys.stderr, flush=True)
        code = 2
    finally:
        sink.send_blueprint(None)  # no mesh came: the file is opened now (no-op if sent)
        recording = rr.get_global_data_recording()
        if recording is not None:
            try:
                recording.flush(timeout_sec=30.0)
            except RuntimeError as e:  # e.g. no viewer at the --connect URL
                print(f"sphaptic-view: could not deliver everything: {e}", file=sys.stderr,
                      flush=True)
                code = code or 3
        rr.disconnect()
    if reader is not None:
        s = reader.stats
        frames = max(s.frames, 1)
        loop_cpu = time.process_time() - cpu0
        print(
            f"sphaptic-view: {s.frames} frames logged ({s.skipped} skipped by the reader), "
            f"{s.points} fluid points in the last; CPU per frame: reader thread "
            f"{s.cpu_s / frames * 1e3:.2f} ms, whole process (Rerun's threads too) "
            f"{loop_cpu / frames * 1e3:.2f} ms; {time.monotonic() - start:.1f} s",
            file=sys.stderr, flush=True,
        )
        if args.duration and s.frames == 0:
            code = code or 1
    return code
