"""A node process's life: init with the cell's Fast DDS profile, spin, clean shutdown."""
from __future__ import annotations

import functools
import signal
import threading
from typing import Any, Callable

import rclpy
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from disco_core.process_setup import configure_process

from . import fastdds

# Enough worker threads that a service callback blocked on a nested call (orchestrator ->
# sampler) still leaves threads for the nested call's response and for a concurrent request
# (answered BUSY) on a 2-core machine, where rclpy's default (the core count) would not.
EXECUTOR_THREADS = 8

# How long the main thread's spin may stay inside rcl_wait: Python runs a signal handler (the
# KeyboardInterrupt of a Ctrl-C) only between bytecodes, never while rcl_wait blocks in C.
SIGNAL_POLL_S = 0.1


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


def init_node_process(args: list[str] | None = None) -> None:
    """``init`` for a node's own process, after ``disco_core.process_setup.configure_process()``
    (the rendering back-end and the offline flags, where the environment does not set them; thread
    counts stay the node's own parameters): every node process is set up here, before its node
    imports mujoco, torch or a text model. Ctrl-C / SIGINT and SIGTERM raise KeyboardInterrupt in
    the main thread, and nothing else happens on a signal.

    rclpy's own handlers (``SignalHandlerOptions.ALL``) also shut the context down, from rclpy's
    signal thread, while the main thread goes on stopping the node: ``destroy_node()`` can then
    run concurrently with ``rcl_shutdown`` (a node killed by SIGSEGV on SIGINT, once in a CI run).
    Without them the main thread alone stops the process, in order: ``spin`` returns, the node
    is destroyed, rclpy shuts down. CLI tools keep rclpy's handlers (``init``): their loops
    notice a Ctrl-C by the context going down (``cli/_introspect.interrupted``).
    """
    configure_process()
    if threading.current_thread() is threading.main_thread():
        # SIGINT too: a process started in the background by a shell inherits it ignored, and
        # Python then installs no KeyboardInterrupt for it (rclpy's handler used to override that)
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.default_int_handler)
    init(args=args, signal_handler_options=SignalHandlerOptions.NO)


def shutdown() -> None:
    """``rclpy.try_shutdown``: after Ctrl-C rclpy's signal handler may have shut down already,
    or be doing so on its own thread (then rcl reports "rcl_shutdown already called": done)."""
    try:
        rclpy.try_shutdown()
    except RuntimeError as e:   # rclpy's RCLError
        if "already called" not in str(e):
            raise


def spin(node: Any, executor: Any = None) -> None:
    """Spin `node` on a MultiThreadedExecutor until its context shuts down; Ctrl-C / SIGTERM
    return normally. In the main thread it leaves rcl_wait every SIGNAL_POLL_S, so that the
    KeyboardInterrupt of a signal (``init_node_process``) is raised within that time."""
    executor = executor or MultiThreadedExecutor(num_threads=EXECUTOR_THREADS)
    executor.add_node(node)
    try:
        if threading.current_thread() is threading.main_thread():
            while rclpy.ok(context=executor.context):
                executor.spin_once(timeout_sec=SIGNAL_POLL_S)
        else:
            executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        # rclpy's RCLError "the given context is not valid": another thread shut the context
        # down between the executor's check and its next wait set. That is the end of the spin.
        if rclpy.ok(context=executor.context):
            raise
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

        init_node_process(args); node = node_type()
        try: spin(node)              # until Ctrl-C / SIGTERM
        finally: node.destroy_node(); shutdown()

    ``shutdown()`` also runs when the node's constructor raises (the error propagates). A Ctrl-C
    / SIGINT while the node is still being built is a normal stop too (``disco up`` sends one to
    restart a node whose transport failed at start-up).
    """
    init_node_process(args=args)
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

