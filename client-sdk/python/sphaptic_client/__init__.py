"""sphaptic-client: the Python client of a sphaptic server.

    from sphaptic_client import Client
    with Client("lab") as client:
        answer = client.exchange((0.0, 0.0, 0.04))
        print(answer.force)

The wire types are ctypes mirrors of `proto/src/lib.rs` (`sphaptic_client.wire`);
iceoryx2's own Python package carries them over shared memory.
"""

__version__ = "0.1.0"

from .client import (  # noqa: F401  (the public API)
    Client,
    ControlRefused,
    ControlResult,
    Force,
    IncompatibleProtocol,
    ProbeRefused,
    ServerGone,
    ServerNotFound,
    SphapticError,
    SphapticTimeout,
    Status,
)
from .render import Source, Tick, TickCounts  # noqa: F401
from .wire import (  # noqa: F401
    PROTOCOL_VERSION,
    ControlCommand,
    ControlStatus,
    ForceFlags,
    InvalidName,
    PoseFlags,
    StatusFlags,
)
