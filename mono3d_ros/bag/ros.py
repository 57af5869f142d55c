"""rclpy plumbing shared by replay and record: message classes by type name, a node with its own context,
and a stop flag set by SIGINT/SIGTERM (rclpy's own handlers are off so both commands can finish cleanly)."""
from __future__ import annotations

import importlib
import os
import signal
import tempfile
import threading
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

import rclpy
from rclpy.context import Context
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from mono3d_ros.errors import UserError


def message_class(msgtype: str) -> type:
    """The rclpy message class of ``pkg/msg/Name`` (imported from ``pkg.msg``)."""
    parts = msgtype.split("/")
    if len(parts) != 3 or not all(parts):
        raise UserError(f"bad message type {msgtype!r} (expected pkg/msg/Name)")
    package, kind, name = parts
    try:
        module = importlib.import_module(f"{package}.{kind}")
        return getattr(module, name)
    except (ImportError, AttributeError):
        raise UserError(f"message type {msgtype} is not installed (no Python module {package}.{kind}"
                        f" with {name})") from None


@contextmanager
def ros_node(name: str) -> Iterator[Node]:
    """A node in a fresh rclpy context, shut down on exit; does not touch signal handling."""
    context = Context()
    # args=[]: otherwise rcl parses sys.argv and would take our own ``--remap a:=b`` values as remap rules
    rclpy.init(args=[], context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(name, context=context, start_parameter_services=False)
    try:
        yield node
    finally:
        node.destroy_node()
        context.try_shutdown()


# Fast DDS writers announce what they sent (heartbeat) every 3 s by default, and reliable readers
# acknowledge only then, so a publisher waiting for acknowledgements before it exits waits up to 3 s.
_FAST_HEARTBEAT_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="mono3d_fast_heartbeat" is_default_profile="true">
    <times><heartbeatPeriod><sec>0</sec><nanosec>50000000</nanosec></heartbeatPeriod></times>
  </data_writer>
</profiles>
"""
_FASTDDS_PROFILES_VARIABLE = "FASTRTPS_DEFAULT_PROFILES_FILE"  # the name Fast DDS 2.x reads


@contextmanager
def fast_heartbeat() -> Iterator[None]:
    """Nodes created inside use a 50 ms Fast DDS heartbeat (unless the user set a profiles file already)."""
    if os.environ.get(_FASTDDS_PROFILES_VARIABLE):
        yield
        return
    with tempfile.TemporaryDirectory(prefix="mono3d_dds_") as tmp:
        profile = Path(tmp) / "fast_heartbeat.xml"
        profile.write_text(_FAST_HEARTBEAT_PROFILE)
        os.environ[_FASTDDS_PROFILES_VARIABLE] = str(profile)
        try:
            yield
        finally:
            os.environ.pop(_FASTDDS_PROFILES_VARIABLE, None)


@contextmanager
def stop_on_signals() -> Iterator[threading.Event]:
    """An event set by SIGINT or SIGTERM while the block runs (previous handlers restored afterwards)."""
    stop = threading.Event()
    if threading.current_thread() is not threading.main_thread():  # signals only reach the main thread
        yield stop
        return
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
