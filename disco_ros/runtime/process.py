"""A node process's life: init with the cell's Fast DDS profile, spin, clean shutdown."""
from __future__ import annotations

import functools
import threading
from typing import Any, Callable

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor

from . import fastdds

# Enough worker threads that a service callback blocked on a nested call (orchestrator ->
# sampler) still leaves threads for the nested call's response and for a concurrent request
# (answered BUSY) on a 2-core machine, where rclpy's default (the core count) would not.
EXECUTOR_THREADS = 8


def release_freed_memory() -> None:
    """Give the heap pages this process has freed back to the OS (glibc ``malloc_trim(0)``,
    every arena). A node whose executor threads free large blocks of varying size (a simulator
    rebuilding its scene, trajectory goals as rclpy messages) otherwise keeps them in per-thread
    malloc arenas, and its RSS climbs for a hundred goals before it levels off. A no-op where the
    C library has no malloc_trim (not glibc)."""
    trim = _malloc_trim()
    if trim is not None:
        trim(0)


@functools.cache
def _malloc_trim():
    """glibc's ``malloc_trim``, or None where the C library has none (looked up once)."""
    import ctypes
    import ctypes.util

    for name in ("libc.so.6", ctypes.util.find_library("c")):
        try:
            return ctypes.CDLL(name).malloc_trim
        except (OSError, AttributeError, TypeError):
            continue
    return None


def init(args: list[str] | None = None, **kwargs: Any) -> None:
    """``rclpy.init`` after pointing Fast DDS at the cell's profile (config/fastdds_profile.xml,
    unless the user set their own; see docs/transport.md). Safe to call when already initialised."""
    fastdds.apply_profile()
    if not rclpy.ok(context=kwargs.get("context")):
        rclpy.init(args=args, **kwargs)


def shutdown() -> None:
    """``rclpy.try_shutdown``: after Ctrl-C rclpy's signal handler may have shut down already,
    or be doing so on its own thread (then rcl reports "rcl_shutdown already called": done)."""
    try:
        rclpy.try_shutdown()
    except RuntimeError as e:   # rclpy's RCLError
        if "already called" not in str(e):
            raise


def spin(node: Any, executor: Any = None) -> None:
    """Spin `node` on a MultiThreadedExecutor until shutdown; Ctrl-C / SIGTERM return normally."""
    executor = executor or MultiThreadedExecutor(num_threads=EXECUTOR_THREADS)
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.remove_node(node)
        executor.shutdown(timeout_sec=1.0)


def background_spin(node: Any) -> threading.Thread:
    """Spin `node` in a daemon thread (for scripts and CLI tools that block on calls)."""
    thread = threading.Thread(target=spin, args=(node,), daemon=True, name=f"spin-{node.get_name()}")
    thread.start()
    return thread


def spin_node(node_type: Callable[[], Any], args: list[str] | None = None) -> None:
    """The whole ``main()`` of a node process::

        init(args); node = node_type()
        try: spin(node)              # until Ctrl-C / SIGTERM
        finally: node.destroy_node(); shutdown()

    ``shutdown()`` also runs when the node's constructor raises (the error propagates). A Ctrl-C
    / SIGINT while the node is still being built is a normal stop too (``disco up`` sends one to
    restart a node whose transport failed at start-up).
    """
    init(args=args)
    try:
        try:
            node = node_type()
        except KeyboardInterrupt:
            return
        try:
            spin(node)
        finally:
            node.destroy_node()
    finally:
        shutdown()


def declare_read_only(node: Any, name: str, value: Any) -> Any:
    """``declare_parameter`` for a parameter the node reads once, at start-up: declared
    read-only, so ``ros2 param set`` is refused with a reason instead of storing a value the node
    would silently ignore. Params files and ``-p`` overrides still apply."""
    return node.declare_parameter(name, value, ParameterDescriptor(read_only=True))
