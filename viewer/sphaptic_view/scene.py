"""What the viewer logs to Rerun, shared by `live` and `convert` so that both
write the same entity paths:

- `fluid`                      Points3D, coloured by pressure or speed
- `walls/<name>`               Mesh3D (3D) or LineStrips3D (2D); static unless moving
- `bodies/<name>`              Mesh3D / LineStrips3D, every frame
- `probes/<i>`                 Ellipsoids3D, the probe body with its radius
- `probes/<i>/proxy`           Points3D, the haptic proxy
- `probes/<i>/device`          Points3D, the device position
- `probes/<i>/force`           Arrows3D from the probe surface, `force_scale` m per N
- `plots/force/<i>`            Scalars [|F|, Fx, Fy, Fz] (N)
- `plots/latency/mean_us`, `plots/latency/max_us`
- `plots/solver_rate_hz`, `plots/haptic_rate_hz`, `plots/real_time_factor`
- `legend`                     TextDocument: colormap, quantity and range (re-logged when it moves)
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
FORCE_COLOR = (255, 200, 0)  # yellow-orange: stands out against the red probe and viridis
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
    """The colour range: fixed if given (`--range`), else automatic and robust.

    Automatic: each frame's 10th..90th percentile (speed from 0) is the target.
    SPH pressures have heavy tails (haptic_wcsph: the hydrostatic 0..600 Pa in
    the middle half of the particles, but a 95th percentile of 1500-1800 Pa at
    the probe and in clumped pairs), so a wider percentile band would squeeze the
    hydrostatic field into the darkest colours; values outside are clamped. The
    range starts at the first frame's target, then follows it smoothly: 5 % of
    the way per frame when it widens, 2 % when it shrinks (a gap halves in about
    0.45 s and 1.1 s at 30 frames/s), so that brief peaks neither flicker the
    colours nor stretch them for good. The legend is re-logged when the range
    has moved by more than 5 % of its span since it was last stated.
    """

    PERCENTILES = (10.0, 90.0)
    GROW = 0.05
    SHRINK = 0.02
    RESTATE = 0.05

    def __init__(self, quantity: str, fixed=None):
        self.quantity = quantity
        self.fixed = fixed is not None
        self.lo, self.hi = (float(fixed[0]), float(fixed[1])) if fixed else (None, None)
        self.changed = True
        self._stated = (self.lo, self.hi)

    def _min_span(self, ref):
        return max(1e-6 * max(1.0, abs(ref)), 1.0 if self.quantity == "pressure" else 0.01)

    def update(self, values: np.ndarray):
        if self.fixed or values.size == 0:
            return
        sample = values if values.size <= 4096 else values[:: values.size // 4096]
        sample = sample[np.isfinite(sample)]
        if sample.size == 0:
            return
        p_lo, p_hi = (float(v) for v in np.percentile(sample, self.PERCENTILES))
        if self.quantity == "speed":
            p_lo = 0.0
        if p_hi - p_lo < self._min_span(p_hi):
            mid = 0.5 * (p_lo + p_hi)
            half = 0.5 * self._min_span(p_hi)
            p_lo, p_hi = (0.0, 2 * half) if self.quantity == "speed" else (mid - half, mid + half)
        if self.lo is None:
            self.lo, self.hi = p_lo, p_hi
            self._stated, self.changed = (p_lo, p_hi), True
            return
        self.lo += (self.GROW if p_lo < self.lo else self.SHRINK) * (p_lo - self.lo)
        self.hi += (self.GROW if p_hi > self.hi else self.SHRINK) * (p_hi - self.hi)
        s_lo, s_hi = self._stated
        if max(abs(self.lo - s_lo), abs(self.hi - s_hi)) > self.RESTATE * (self.hi - self.lo):
            self._stated, self.changed = (self.lo, self.hi), True

    def text(self) -> str:
        unit = UNITS.get(self.quantity, "")
        how = ("fixed (--range)" if self.fixed else
               "automatic: 10th-90th percentile, smoothed over frames; --range LO HI fixes it")
        return (
            f"**fluid colour**: {self.quantity} ({unit}), viridis colormap\n\n"
            f"**range**: {self.lo:.4g} to {self.hi:.4g} {unit} (dark purple to yellow; "
            f"values outside are clamped)\n\n{how}"
        )


def bounds_eye(lo, hi, dimension: int = 3, target=None):
    """A 3D eye for the axis-aligned box [lo, hi] (e.g. the walls' bounding box).

    3D (z up): from the front-right, above, at 1.25 box diagonals from the
    target (the box centre, or `target`, e.g. the fluid's centre), the whole box
    in view; the direction is the one of tools/shot_blueprint.py's fixed camera
    for haptic_wcsph. 2D (the x-y plane, y up): straight onto the plane from +z.
    Returns an `rrb.EyeControls3D`, or None for an empty or degenerate box.
    """
    lo = np.asarray(lo, dtype=np.float64).reshape(3)
    hi = np.asarray(hi, dtype=np.float64).reshape(3)
    if not (np.isfinite(lo).all() and np.isfinite(hi).all()):
        return None
    diag = float(np.linalg.norm(hi - lo))
    if not diag > 0:
        return None
    center = 0.5 * (lo + hi)
    look = center if target is None else np.clip(np.asarray(target, np.float64).reshape(3), lo, hi)
    if dimension == 2:
        position, up = look + np.array([0.0, 0.0, 1.3 * diag]), [0.0, 1.0, 0.0]
    else:
        direction = np.array([0.085, -0.13, 0.13])
        direction /= np.linalg.norm(direction)
        position, up = look + 1.25 * diag * direction, [0.0, 0.0, 1.0]
    return rrb.EyeControls3D(
        kind=rrb.Eye3DKind.Orbital, position=[float(v) for v in position],
        look_target=[float(v) for v in look], eye_up=up)


def blueprint(live: bool = False, eye=None) -> rrb.Blueprint:
    """The 3D scene on the left, the time series stacked on the right.

    `live`: without the wall-force and wall-pressure panels (only `convert`
    has that data) and the convert-only entities. `eye`: an
    `rrb.EyeControls3D` for the scene (see `bounds_eye`), else Rerun's automatic camera.
    """
    contents = ["+ /fluid", "+ /walls/**", "+ /bodies/**", "+ /probes/**"]
    if not live:
        contents += ["+ /boundary", "+ /wall_forces"]
    scene = rrb.Spatial3DView(
        name="scene",
        origin="/",
        contents=contents,
        overrides={} if live else {"boundary": rrb.EntityBehavior(visible=False)},
        eye_controls=eye,
    )
    views = [
        rrb.TimeSeriesView(name="probe force (N)", origin="/plots/force"),
        rrb.TimeSeriesView(name="answer latency (µs)", origin="/plots/latency"),
        rrb.TimeSeriesView(
            name="rates (Hz)", origin="/plots",
            contents=["+ /plots/solver_rate_hz", "+ /plots/haptic_rate_hz"],
        ),
        rrb.TimeSeriesView(
            name="real-time factor", origin="/plots", contents=["+ /plots/real_time_factor"]
        ),
    ]
    shares = [3, 2, 2, 2]
    if not live:
        views += [
            rrb.TimeSeriesView(name="wall forces (N)", origin="/plots/wall_force"),
            rrb.TimeSeriesView(name="wall pressure (Pa)", origin="/plots/wall_pressure"),
        ]
        shares += [2, 1]
    views.append(rrb.Tabs(
        rrb.TextDocumentView(name="legend", origin="/legend"),
        rrb.TextDocumentView(name="status", origin="/status"),
    ))
    shares.append(2)
    plots = rrb.Vertical(*views, row_shares=shares)
    return rrb.Blueprint(rrb.Horizontal(scene, plots, column_shares=[3, 2]), collapse_panels=True)


class SceneLogger:
    """Logs frames to the current Rerun recording under the paths above."""

    DEFAULT_RADIUS = 0.0025  # until `radius` is set (auto: from the first fluid frame)
    RADIUS_FACTOR = 0.25  # auto radius = RADIUS_FACTOR x the median nearest spacing

    def __init__(self, color="pressure", radius=None, force_scale=0.1, value_range=None):
        self.quantity = color
        self.radius = radius if radius is not None else self.DEFAULT_RADIUS
        self.line_radius = None  # 2D wall/body lines: 0.3 x the spacing (or 1.2 x a fixed radius)
        self.force_scale = force_scale
        self.range = ColorRange(color, value_range)
        self._series_named = set()
        self._probe_static = set()

    def set_spacing(self, spacing: float, auto_radius: bool) -> float:
        """The fluid's median particle spacing: sets the auto radius and the 2D line radius."""
        if auto_radius:
            self.radius = self.RADIUS_FACTOR * spacing
        self.line_radius = 0.3 * spacing
        return self.radius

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
                                         radii=np.array([self.line_radius or 1.2 * self.radius],
                                                        np.float32)),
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
        # The arrow starts on the probe's surface, where the force points out of
        # it, so that it is not hidden inside the (solid) sphere.
        magnitude = float(np.sqrt(force64 @ force64))
        origin = position.astype(np.float64).reshape(3)
        if magnitude > 0:
            origin = origin + radius * force64 / magnitude
        rr.log(f"probes/{i}/force", rr.Arrows3D.from_fields(
            origins=origin.astype(np.float32).reshape(1, 3),
            vectors=(force64 * self.force_scale).astype(np.float32).reshape(1, 3),
            radii=np.array([max(radius * 0.2, 1e-4)], dtype=np.float32)))
        rr.log(f"plots/force/{i}", rr.Scalars(np.array(
            [magnitude, force64[0], force64[1], force64[2]])))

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
