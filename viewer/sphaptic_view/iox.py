"""iceoryx2 plumbing: the node, the service builders with the agreed QoS.

The QoS values mirror `proto/src/builders.rs` and `proto::qos`: iceoryx2
treats them as minimums on `open`, so a reader asking for exactly what the
server creates with always opens.
"""

import ctypes
import time

import iceoryx2 as iox2

from . import wire

MAX_CLIENTS = 16  # proto::qos::MAX_CLIENTS
MAX_NODES = 32  # proto::qos::MAX_NODES
STATUS_HISTORY = 1  # proto::qos::STATUS_HISTORY
MAX_VIEWERS = 8  # proto::qos::MAX_VIEWERS
VIEW_BUFFER = 2  # proto::qos::VIEW_BUFFER


class OpenFailed(Exception):
    """A service exists but cannot be opened with our types or QoS."""


def make_node(prefix=None, name="sphaptic-view"):
    """An IPC node on the shared iceoryx2 config, its file prefix replaced by `prefix`.

    Mirrors `proto::builders::iceoryx_config`: processes only see each other
    when they use the same prefix. Python keeps its own SIGINT/SIGTERM
    handling (KeyboardInterrupt), iceoryx2's is disabled.
    """
    iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
    config = iox2.config.global_config()
    if prefix:
        config.global_cfg.prefix = iox2.FileName.new(prefix)
    return (
        iox2.NodeBuilder.new()
        .name(iox2.NodeName.new(name))
        .config(config)
        .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
        .create(iox2.ServiceType.Ipc)
    )


def service_name(instance: str, service: str):
    return iox2.ServiceName.new(f"sphaptic/{instance}/{service}")


def view_builder(node, instance):
    """`sphaptic/<instance>/view`: Slice[ViewPoint] with a ViewHeader (proto::builders::view)."""
    return (
        node.service_builder(service_name(instance, "view"))
        .publish_subscribe(iox2.Slice[wire.ViewPoint])
        .user_header(wire.ViewHeader)
        .max_publishers(2)
        .max_subscribers(MAX_VIEWERS)
        .max_nodes(MAX_NODES)
        .subscriber_max_buffer_size(VIEW_BUFFER)
        .history_size(VIEW_BUFFER)
        .enable_safe_overflow(True)
    )


def view_mesh_builder(node, instance):
    """`sphaptic/<instance>/view_mesh`: Slice[ViewCell] with a ViewMeshHeader."""
    return (
        node.service_builder(service_name(instance, "view_mesh"))
        .publish_subscribe(iox2.Slice[wire.ViewCell])
        .user_header(wire.ViewMeshHeader)
        .max_publishers(2)
        .max_subscribers(MAX_VIEWERS)
        .max_nodes(MAX_NODES)
        .subscriber_max_buffer_size(1)
        .history_size(1)
        .enable_safe_overflow(True)
    )


def status_builder(node, instance):
    """`sphaptic/<instance>/status`: ServerStatus (proto::builders::status)."""
    return (
        node.service_builder(service_name(instance, "status"))
        .publish_subscribe(wire.ServerStatus)
        .max_publishers(2)
        .max_subscribers(MAX_CLIENTS)
        .max_nodes(MAX_NODES)
        .subscriber_max_buffer_size(STATUS_HISTORY)
        .history_size(STATUS_HISTORY)
        .enable_safe_overflow(True)
    )


# Open errors after which waiting may help (the server is not there yet, or
# is just creating or removing the service).
_TRANSIENT = ("DoesNotExist", "InCreation", "HangsInCreation", "IsMarkedForDestruction",
              "ServiceInCorruptedState", "InsufficientPermissions")


def try_open(builder):
    """The opened service, or None if it does not exist (yet); OpenFailed if it is incompatible."""
    try:
        return builder.open()
    except iox2.PublishSubscribeOpenError as e:
        text = f"{e!r} {e}"
        if any(word in text for word in _TRANSIENT):
            return None
        raise OpenFailed(text) from e


def newest(subscriber):
    """Receives everything buffered and returns only the newest sample (or None).

    At most two samples are borrowed at any time; older ones are released
    at once.
    """
    last = None
    while True:
        sample = subscriber.receive()
        if sample is None:
            return last
        if last is not None:
            last.delete()
        last = sample


def header_copy(sample, ctype):
    """A private copy of a sample's user header (independent of the sample's life)."""
    out = ctype()
    ctypes.memmove(ctypes.byref(out), sample.user_header_ptr, ctypes.sizeof(ctype))
    return out


def payload_copy(sample, ctype):
    """A private copy of a fixed-size payload."""
    out = ctype()
    ctypes.memmove(ctypes.byref(out), sample.payload_ptr, ctypes.sizeof(ctype))
    return out


def sleep_until(deadline):
    delay = deadline - time.monotonic()
    if delay > 0:
        time.sleep(delay)
