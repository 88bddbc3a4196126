"""The view wire layout: ctypes mirrors of `proto/src/view.rs` and `ServerStatus`.

iceoryx2 matches a Python type to a Rust one by its `type_name()` (the Rust
`#[type_name]`), size and alignment, so each structure here mirrors its Rust
counterpart field for field (`#[repr(C)]`). The numpy dtypes view a frame's
payload without per-element Python loops.
"""

import ctypes

import numpy as np

PROTOCOL_VERSION = 4
NAME_LEN = 32  # proto::NAME_LEN
MAX_EFFECTS = 16  # proto::MAX_EFFECTS
MAX_STAGES = 16  # proto::MAX_STAGES
MAX_VIEW_PROBES = 4  # proto::view::MAX_VIEW_PROBES
MAX_VIEW_PARTS = 32  # proto::view::MAX_VIEW_PARTS

PART_WALL = 0  # proto::view::part_kind::WALL
PART_BODY = 1  # proto::view::part_kind::BODY

NameBytes = ctypes.c_uint8 * NAME_LEN


def _type_name(name: str) -> str:
    return f"sphaptic_v{PROTOCOL_VERSION}_{name}"


def decode_name(raw) -> str:
    """A NUL-padded UTF-8 name (NameBytes) as str."""
    data = bytes(raw).split(b"\0", 1)[0]
    return data.decode("utf-8", errors="replace")


def encode_name(name: str):
    """A str as NUL-padded NameBytes (truncated to NAME_LEN bytes)."""
    data = name.encode("utf-8")[:NAME_LEN]
    return NameBytes(*data.ljust(NAME_LEN, b"\0"))


class ViewPoint(ctypes.Structure):
    """A fluid particle or surface vertex of a frame (proto::view::ViewPoint, 20 bytes)."""

    _fields_ = [
        ("position", ctypes.c_float * 3),
        ("speed", ctypes.c_float),
        ("pressure", ctypes.c_float),
    ]

    @staticmethod
    def type_name() -> str:
        return _type_name("ViewPoint")


class ViewProbe(ctypes.Structure):
    """One probe of a frame (proto::view::ViewProbe, 112 bytes)."""

    _fields_ = [
        ("position", ctypes.c_double * 3),
        ("proxy", ctypes.c_double * 3),
        ("device", ctypes.c_double * 3),
        ("force", ctypes.c_double * 3),
        ("radius", ctypes.c_double),
        ("contacts", ctypes.c_uint32),
        ("active", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return _type_name("ViewProbe")


class ViewHeader(ctypes.Structure):
    """User header of a `view` frame (proto::view::ViewHeader, 544 bytes)."""

    _fields_ = [
        ("frame", ctypes.c_uint64),
        ("server_time_ns", ctypes.c_uint64),
        ("mesh_generation", ctypes.c_uint64),
        ("sim_time", ctypes.c_double),
        ("solver_rate_hz", ctypes.c_double),
        ("real_time_factor", ctypes.c_double),
        ("haptic_rate_hz", ctypes.c_double),
        ("answer_latency_mean_us", ctypes.c_double),
        ("answer_latency_max_us", ctypes.c_double),
        ("fluid_total", ctypes.c_uint32),
        ("fluid_points", ctypes.c_uint32),
        ("stride", ctypes.c_uint32),
        ("mesh_points", ctypes.c_uint32),
        ("probe_count", ctypes.c_uint32),
        ("dimension", ctypes.c_uint32),
        ("probes", ViewProbe * MAX_VIEW_PROBES),
    ]

    @staticmethod
    def type_name() -> str:
        return _type_name("ViewHeader")


class ViewPart(ctypes.Structure):
    """One surface of the mesh (proto::view::ViewPart, 56 bytes)."""

    _fields_ = [
        ("name", NameBytes),
        ("kind", ctypes.c_uint32),
        ("first_vertex", ctypes.c_uint32),
        ("vertex_count", ctypes.c_uint32),
        ("first_cell", ctypes.c_uint32),
        ("cell_count", ctypes.c_uint32),
        ("moving", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return _type_name("ViewPart")


class ViewMeshHeader(ctypes.Structure):
    """User header of a `view_mesh` message (proto::view::ViewMeshHeader, 1808 bytes)."""

    _fields_ = [
        ("generation", ctypes.c_uint64),
        ("part_count", ctypes.c_uint32),
        ("dimension", ctypes.c_uint32),
        ("parts", ViewPart * MAX_VIEW_PARTS),
    ]

    @staticmethod
    def type_name() -> str:
        return _type_name("ViewMeshHeader")


class ViewCell(ctypes.Structure):
    """A triangle, or a 2D segment [a, b, b]; indices local to the part (12 bytes)."""

    _fields_ = [("vertices", ctypes.c_uint32 * 3)]

    @staticmethod
    def type_name() -> str:
        return _type_name("ViewCell")


class ServerStatus(ctypes.Structure):
    """Server -> anyone, about once a second (proto::ServerStatus)."""

    _fields_ = [
        ("server_time_ns", ctypes.c_uint64),
        ("particle_count", ctypes.c_uint64),
        ("solver_steps", ctypes.c_uint64),
        ("poses_answered", ctypes.c_uint64),
        ("rejected_poses", ctypes.c_uint64),
        ("stale_answers", ctypes.c_uint64),
        ("version_mismatches", ctypes.c_uint64),
        ("sim_time", ctypes.c_double),
        ("solver_rate_hz", ctypes.c_double),
        ("haptic_rate_hz", ctypes.c_double),
        ("real_time_factor", ctypes.c_double),
        ("pressure_iterations", ctypes.c_double),
        ("density_error", ctypes.c_double),
        ("stage_seconds", ctypes.c_double * MAX_STAGES),
        ("effect_names", NameBytes * MAX_EFFECTS),
        ("stage_names", NameBytes * MAX_STAGES),
        ("fluid_method", NameBytes),
        ("protocol_version", ctypes.c_uint32),
        ("connected_probes", ctypes.c_uint32),
        ("max_probes", ctypes.c_uint32),
        ("effect_count", ctypes.c_uint32),
        ("stage_count", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return _type_name("ServerStatus")


# numpy views of the payload elements (same layout as the ctypes structures).
VIEW_POINT_DTYPE = np.dtype(
    [("position", "<f4", (3,)), ("speed", "<f4"), ("pressure", "<f4")], align=False
)
VIEW_CELL_DTYPE = np.dtype([("vertices", "<u4", (3,))])

assert ctypes.sizeof(ViewPoint) == 20 and ctypes.alignment(ViewPoint) == 4
assert VIEW_POINT_DTYPE.itemsize == 20
assert ctypes.sizeof(ViewProbe) == 112 and ctypes.alignment(ViewProbe) == 8
assert ctypes.sizeof(ViewHeader) == 9 * 8 + 6 * 4 + MAX_VIEW_PROBES * 112
assert ctypes.sizeof(ViewPart) == 56
assert ctypes.sizeof(ViewMeshHeader) == 16 + MAX_VIEW_PARTS * 56
assert ctypes.alignment(ViewMeshHeader) == 8
assert ctypes.sizeof(ViewCell) == 12 and ctypes.alignment(ViewCell) == 4
assert VIEW_CELL_DTYPE.itemsize == 12


def slice_array(ptr: int, count: int, dtype: np.dtype) -> np.ndarray:
    """A numpy array viewing `count` elements of `dtype` at address `ptr` (no copy).

    The array is only valid while the sample owning the memory is alive;
    copy what must outlive it.
    """
    if count == 0:
        return np.zeros(0, dtype=dtype)
    buf = (ctypes.c_char * (count * dtype.itemsize)).from_address(ptr)
    return np.frombuffer(buf, dtype=dtype, count=count)
