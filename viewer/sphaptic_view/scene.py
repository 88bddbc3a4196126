"""What the viewer logs to Rerun, shared by `live` and `convert` so that both
write the same entity paths:

- `fluid`                      Points3D, coloured by pressure or speed
- `walls/<name>`               Mesh3D (3D) or LineStrips3D (2D); static unless moving
- `bodies/<name>`              Mesh3D / LineStrips3D, every frame
- `probes/<i>`                 Ellipsoids3D, the probe body with its radius
- `probes/<i>/proxy`           Points3D, the haptic proxy
- `probes/<i>/device`          Points3D, the device position
- `probes/<i>/force`           Arrows3D from the probe position, `force_scale` m per N
- `plots/force/<i>`            Scalars [|F|, Fx, Fy, Fz] (N)
- `plots/latency/mean_us`, `plots/latency/max_us`
- `plots/solver_rate_hz`, `plots/haptic_rate_hz`, `plots/real_time_factor`
- `legend`                     TextDocument: colormap, quantity and range
- `status`                     TextDocument: the server status (live only)
- `boundary`                   Points3D, boundary particles (convert only, hidden)
- `wall_forces`                Arrows3D, force on each wall (convert only)
- `plots/wall_force/<wall>`    Scalars [|F|, Fx, Fy(, Fz)] (convert only: walls.csv, by
                               name, or the `wall_forces` part, by index)
- `plots/wall_pressure/<wall>` Scalars, mean pressure on a compliant wall (walls.csv)

Timeline: `sim_time` (a duration in seconds).
"""

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

TIMELINE = "sim_time"

# Viridis, sampled at 9 points (matplotlib's), interpolated to 256 entries.
_VIRIDIS = np.array(
    [
        (68, 1, 84), (71, 44, 122), (59, 81, 139), (44, 113, 142), (33, 144, 141),
        (39, 173, 129), (92, 200, 99), (170, 220, 50), (253, 231, 37),
    ],
    dtype=np.float64,
)
_X = np.linspace(0.0, 1.0, len(_VIRIDIS))
_T = np.linspace(0.0, 1.0, 256)
LUT = np.stack([np.interp(_T, _X, _VIRIDIS[:, c]) for c in range(3)], axis=1).round().astype(np.uint8)
# The same as packed 0xRRGGBBAA, the cheapest colour form for Rerun.
LUT32 = ((LUT[:, 0].astype(np.uint32) << 24) | (LUT[:, 1].astype(np.uint32) << 16)
         | (LUT[:, 2].astype(np.uint32) << 8) | np.uint32(255))


def packed(color) -> np.ndarray:
    """One colour (r, g, b[, a]) as a packed uint32 array of length 1."""
    r, g, b, a = (tuple(color) + (255,))[:4]
    return np.array([(r << 24) | (g << 16) | (b << 8) | a], dtype=np.uint32)

UNITS = {"pressure": "Pa", "speed": "m/s"}
WALL_COLOR = (170, 175, 190, 70)
BODY_COLOR = (230, 140, 60, 255)
PROBE_COLOR = (220, 60, 60, 160)
PARKED_COLOR = (140, 140, 140, 120)
PROXY_COLOR = (60, 200, 255)
DEVICE_COLOR = (255, 255, 255)
FORCE_COLOR = (255, 70, 70)
_PROBE, _PARKED = packed(PROBE_COLOR), packed(PARKED_COLOR)
_PROXY, _DEVICE, _FORCE = packed(PROXY_COLOR), packed(DEVICE_COLOR), packed(FORCE_COLOR)


def colormap(values: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """(N,) packed uint32 (0xRRGGBBAA) viridis colours of `values` over [lo, hi] (clamped)."""
    span = hi - lo if hi > lo else 1.0
    idx = values.astype(np.float32, copy=True)
    idx -= np.float32(lo)
    idx *= np.float32(255.0 / span)
    np.clip(idx, 0, 255, out=idx)
    return LUT32.take(idx.astype(np.uint8))


class ColorRange:
    """The colour range: fixed if given, else automatic and grow-only.

    Automatic: starts from the 1st..99th percentile of the first frame with a
    spread (speed from 0) and widens when a frame's percentile leaves it by
    more than 10 % of the span, so colours stay comparable between frames.
    """

    def __init__(self, quantity: str, fixed=None):
        self.quantity = quantity
        self.fixed = fixed is not None
        self.lo, self.hi = (float(fixed[0]), float(fixed[1])) if fixed else (None, None)
        self.changed = True

    def update(self, values: np.ndarray):
        if self.fixed or values.size == 0:
            return
        sample = values if values.size <= 4096 else values[:: values.size // 4096]
        p_lo, p_hi = (float(v) for v in np.percentile(sample, (1.0, 99.0)))
        if self.quantity == "speed":
            p_lo = 0.0
        if self.lo is None:
            if p_hi - p_lo <= 1e-9 * max(1.0, abs(p_hi)):
                p_hi = p_lo + (1.0 if self.quantity == "pressure" else 0.1)
            self.lo, self.hi, self.changed = p_lo, p_hi, True
            return
        margin = 0.1 * (self.hi - self.lo)
        if p_hi > self.hi + margin:
            self.hi, self.changed = p_hi, True
        if p_lo < self.lo - margin:
            self.lo, self.changed = p_lo, True

    def text(self) -> str:
        unit = UNITS.get(self.quantity, "")
        how = "fixed (--range)" if self.fixed else "automatic, grow-only"
        return (
            f"**fluid colour**: {self.quantity} ({unit}), viridis colormap\n\n"
            f"dark purple = {self.lo:.4g} {unit}, yellow = {self.hi:.4g} {unit} ({how})"
        )


def blueprint() -> rrb.Blueprint:
    """The 3D scene on the left, the time series stacked on the right."""
    scene = rrb.Spatial3DView(
        name="scene",
        origin="/",
        contents=[
            "+ /fluid", "+ /walls/**", "+ /bodies/**", "+ /probes/**",
            "+ /boundary", "+ /wall_forces",
        ],
        overrides={"boundary": rrb.EntityBehavior(visible=False)},
    )
    plots = rrb.Vertical(
        rrb.TimeSeriesView(name="probe force (N)", origin="/plots/force"),
        rrb.TimeSeriesView(name="answer latency (µs)", origin="/plots/latency"),
        rrb.TimeSeriesView(
            name="rates (Hz)", origin="/plots",
            contents=["+ /plots/solver_rate_hz", "+ /plots/haptic_rate_hz"],
        ),
        rrb.TimeSeriesView(
            name="real-time factor", origin="/plots", contents=["+ /plots/real_time_factor"]
        ),
        rrb.TimeSeriesView(name="wall forces (N)", origin="/plots/wall_force"),
        rrb.TimeSeriesView(name="wall pressure (Pa)", origin="/plots/wall_pressure"),
        rrb.Tabs(
            rrb.TextDocumentView(name="legend", origin="/legend"),
            rrb.TextDocumentView(name="status", origin="/status"),
        ),
        row_shares=[3, 2, 2, 2, 2, 1, 2],
    )
    return rrb.Blueprint(rrb.Horizontal(scene, plots, column_shares=[3, 2]), collapse_panels=True)


class SceneLogger:
    """Logs frames to the current Rerun recording under the paths above."""

    def __init__(self, color="pressure", radius=0.004, force_scale=0.02, value_range=None):
        self.quantity = color
        self.radius = radius
        self.force_scale = force_scale
        self.range = ColorRange(color, value_range)
        self._series_named = set()
        self._probe_static = set()

    # -- time ---------------------------------------------------------------
    def set_time(self, sim_time: float):
        rr.set_time(TIMELINE, duration=float(sim_time))

    # -- fluid --------------------------------------------------------------
    def fluid(self, positions: np.ndarray, speed: np.ndarray, pressure: np.ndarray):
        values = pressure if self.quantity == "pressure" else speed
        self.range.update(values)
        if self.range.changed:
            rr.log("legend", rr.TextDocument(self.range.text(), media_type=rr.MediaType.MARKDOWN))
            self.range.changed = False
        colors = colormap(values, self.range.lo, self.range.hi)
        rr.log("fluid", rr.Points3D(np.ascontiguousarray(positions, dtype=np.float32), colors=colors,
                                    radii=np.array([self.radius], dtype=np.float32)))

    # -- surfaces -----------------------------------------------------------
    def surface(self, path: str, positions, cells, dimension: int, static: bool, color):
        """A wall or body surface: triangles (3D) or segments [a, b, b] (2D)."""
        positions = np.ascontiguousarray(positions, dtype=np.float32)
        cells = np.ascontiguousarray(cells, dtype=np.uint32).reshape(-1, 3)
        if dimension == 2:
            strips = positions[cells[:, :2]]  # (n, 2, 3)
            rr.log(path, rr.LineStrips3D(strips, colors=packed(color[:3]),
                                         radii=np.array([self.radius * 0.3], np.float32)),
                   static=static)
        else:
            rr.log(
                path,
                rr.Mesh3D(vertex_positions=positions, triangle_indices=cells,
                          albedo_factor=packed(color)[0]),
                static=static,
            )

    def wall(self, name, positions, cells, dimension, static):
        self.surface(f"walls/{name}", positions, cells, dimension, static, WALL_COLOR)

    def body(self, name, positions, cells, dimension):
        self.surface(f"bodies/{name}", positions, cells, dimension, False, BODY_COLOR)

    def clear(self, path: str, static: bool):
        rr.log(path, rr.Clear(recursive=True), static=static)

    # -- probes -------------------------------------------------------------
    def probe(self, i: int, position, proxy, device, force, radius, active):
        position = np.asarray(position, dtype=np.float32).reshape(1, 3)
        force64 = np.asarray(force, dtype=np.float64).reshape(3)
        color = _PROBE if active else _PARKED
        if i not in self._probe_static:
            rr.log(f"probes/{i}", rr.Ellipsoids3D.from_fields(fill_mode=rr.components.FillMode.Solid),
                   static=True)
            rr.log(f"probes/{i}/proxy", rr.Points3D.from_fields(colors=_PROXY), static=True)
            rr.log(f"probes/{i}/device", rr.Points3D.from_fields(colors=_DEVICE), static=True)
            rr.log(f"probes/{i}/force", rr.Arrows3D.from_fields(colors=_FORCE), static=True)
            rr.log(f"plots/force/{i}", rr.SeriesLines(names=[f"|F| {i}", f"Fx {i}", f"Fy {i}",
                                                              f"Fz {i}"]), static=True)
            self._probe_static.add(i)
        half = np.full((1, 3), radius, dtype=np.float32)
        rr.log(f"probes/{i}", rr.Ellipsoids3D.from_fields(centers=position, half_sizes=half,
                                                          colors=color))
        small = np.array([max(radius * 0.25, 1e-4)], dtype=np.float32)
        rr.log(f"probes/{i}/proxy", rr.Points3D.from_fields(
            positions=np.asarray(proxy, dtype=np.float32).reshape(1, 3), radii=small))
        rr.log(f"probes/{i}/device", rr.Points3D.from_fields(
            positions=np.asarray(device, dtype=np.float32).reshape(1, 3), radii=small * 0.6))
        rr.log(f"probes/{i}/force", rr.Arrows3D.from_fields(
            origins=position, vectors=(force64 * self.force_scale).astype(np.float32).reshape(1, 3),
            radii=small * 0.5))
        rr.log(f"plots/force/{i}", rr.Scalars(np.array(
            [np.sqrt(force64 @ force64), force64[0], force64[1], force64[2]])))

    # -- time series --------------------------------------------------------
    def scalars(self, path: str, values, names=None):
        if names is not None and path not in self._series_named:
            rr.log(path, rr.SeriesLines(names=names), static=True)
            self._series_named.add(path)
        rr.log(path, rr.Scalars(values))

    def rates(self, solver_rate_hz, real_time_factor, haptic_rate_hz, latency_mean_us,
              latency_max_us):
        """The per-frame server figures (NaN ones are skipped)."""
        for path, value in (
            ("plots/solver_rate_hz", solver_rate_hz),
            ("plots/real_time_factor", real_time_factor),
            ("plots/haptic_rate_hz", haptic_rate_hz),
            ("plots/latency/mean_us", latency_mean_us),
            ("plots/latency/max_us", latency_max_us),
        ):
            if value is not None and np.isfinite(value):
                rr.log(path, rr.Scalars(float(value)))
