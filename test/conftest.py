"""Shared pytest set-up: one torch/BLAS thread, headless MuJoCo, offline text models."""
import os

from disco_core.process_setup import configure_process

# pytest is this process's entry point: one BLAS/OpenMP/torch thread, headless MuJoCo, offline
# text models, before any test module imports them (child processes inherit the variables)
configure_process(threads=1)


# ------------------------------------------------------------------------------------------------
# DDS fixtures: every test module runs on its own ROS_DOMAIN_ID with localhost-only discovery, so
# nodes left by one module (or by another test run on this machine) never reach the next.

import contextlib as _contextlib
import signal as _signal
import subprocess as _subprocess
import sys as _sys
import tempfile as _tempfile
import time as _time
from pathlib import Path as _Path

import pytest as _pytest

from _cell_procs import allocate_domain_id

REPO_ROOT = _Path(__file__).resolve().parents[1]


@_pytest.fixture(scope="module", autouse=True)
def ros_domain():
    """This module's ROS_DOMAIN_ID (also ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST), set in
    os.environ for this process and every child it starts; os.environ is restored afterwards."""
    saved = dict(os.environ)
    domain = allocate_domain_id()
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.pop("ROS_STATIC_PEERS", None)
    try:
        yield domain
    finally:
        try:  # a module that initialised rclpy in this process must not leak it into the next
            import rclpy

            rclpy.try_shutdown()
        except ImportError:  # pragma: no cover
            pass
        os.environ.clear()
        os.environ.update(saved)


class NodeProcess:
    """A node started as its own process: ``cmd ... --ros-args <ros_args>``; output in a file."""

    def __init__(self, cmd: list[str], ros_args: list[str] | None = None, env: dict | None = None,
                 name: str = "node"):
        self.name = name
        self.logfile = _tempfile.NamedTemporaryFile(prefix=f"disco-{name}-", suffix=".log", delete=False)
        full_env = dict(os.environ)
        full_env.update(env or {})
        full_env.setdefault("PYTHONUNBUFFERED", "1")
        argv = list(cmd) + (["--ros-args", *ros_args] if ros_args else [])
        self.proc = _subprocess.Popen(argv, stdout=self.logfile, stderr=_subprocess.STDOUT,
                                      env=full_env, cwd=REPO_ROOT)

    def output(self) -> str:
        return _Path(self.logfile.name).read_text(errors="replace")

    def alive(self) -> bool:
        return self.proc.poll() is None

    def wait_for_output(self, text: str, timeout: float = 20.0) -> bool:
        deadline = _time.monotonic() + timeout
        while _time.monotonic() < deadline:
            if text in self.output():
                return True
            if not self.alive():
                return text in self.output()
            _time.sleep(0.05)
        return False

    def stop(self, timeout: float = 5.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(_signal.SIGINT)
            try:
                self.proc.wait(timeout)
            except _subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        return self.proc.returncode


def start_node_process(module_or_script: str, *ros_args: str, env: dict | None = None,
                       args: list[str] | None = None, name: str | None = None) -> NodeProcess:
    """Start ``python -m <module>`` (or ``python <script.py>``) ``[args] --ros-args <ros_args>``."""
    if module_or_script.endswith(".py"):
        cmd = [_sys.executable, module_or_script]
    else:
        cmd = [_sys.executable, "-m", module_or_script]
    return NodeProcess(cmd + list(args or []), list(ros_args), env,
                       name or _Path(module_or_script).stem.split(".")[-1])


@_pytest.fixture
def start_node(ros_domain):
    """Factory fixture: ``start_node("disco_ros.nodes.capture", "-p", "x:=1")`` -> NodeProcess;
    every process it started is stopped (SIGINT, then kill) at teardown."""
    procs: list[NodeProcess] = []

    def _start(module_or_script: str, *ros_args: str, **kw) -> NodeProcess:
        p = start_node_process(module_or_script, *ros_args, **kw)
        procs.append(p)
        return p

    yield _start
    for p in procs:
        p.stop()


@_contextlib.contextmanager
def spun_client_node(name: str):
    """rclpy initialised on this module's domain and a client node spun in a background thread
    (the tests' side of a service or action call); destroyed and shut down afterwards."""
    import rclpy.node

    from disco_ros import runtime as rt

    rt.init(args=[])
    node = rclpy.node.Node(name)
    rt.background_spin(node)
    try:
        yield node
    finally:
        node.destroy_node()
        rt.shutdown()
