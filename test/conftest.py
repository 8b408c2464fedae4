"""Shared pytest set-up: one torch/BLAS thread, headless MuJoCo, offline text models."""
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")

try:  # torch is optional for tests that do not need it
    import torch

    torch.set_num_threads(1)
except ImportError:  # pragma: no cover
    pass


# ------------------------------------------------------------------------------------------------
# Runtime fixtures (runtime engineer): a real Zenoh router and node processes.

import signal as _signal
import socket as _socket
import subprocess as _subprocess
import sys as _sys
import tempfile as _tempfile
import time as _time
from pathlib import Path as _Path

import pytest as _pytest

REPO_ROOT = _Path(__file__).resolve().parents[1]


def free_port() -> int:
    with _socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_port(port: int, timeout: float, proc: "_subprocess.Popen | None" = None) -> bool:
    deadline = _time.monotonic() + timeout
    while _time.monotonic() < deadline:
        if proc is not None and proc.poll() is not None:
            return False
        try:
            with _socket.create_connection(("127.0.0.1", port), timeout=0.2):
                return True
        except OSError:
            _time.sleep(0.05)
    return False


class RouterProcess:
    """A `disco router` process on 127.0.0.1:<port>; `env` connects sessions to it."""

    def __init__(self, port: int | None = None):
        self.port = port or free_port()
        self.endpoint = f"tcp/127.0.0.1:{self.port}"
        self.log = _tempfile.NamedTemporaryFile(prefix="disco-router-", suffix=".log", delete=False)
        self.proc = _subprocess.Popen(
            [_sys.executable, "-m", "disco_ros", "router", "--listen", self.endpoint],
            stdout=self.log, stderr=_subprocess.STDOUT, cwd=REPO_ROOT)
        if not _wait_port(self.port, 20.0, self.proc):
            self.stop()
            raise RuntimeError(f"zenoh router did not start: {_Path(self.log.name).read_text()}")

    @property
    def env(self) -> dict[str, str]:
        return {"ZENOH_CONFIG_OVERRIDE": f'connect/endpoints=["{self.endpoint}"];'
                                         f'listen/endpoints=["tcp/127.0.0.1:0"]'}

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(_signal.SIGINT)
            try:
                self.proc.wait(5)
            except _subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


@_pytest.fixture(scope="session")
def _session_router():
    """One `disco router` process for the whole session (started by the first module needing it)."""
    router = RouterProcess()
    try:
        yield router
    finally:
        router.stop()


@_pytest.fixture(scope="module", autouse=True)
def _isolated_environ():
    """Restore os.environ after each test module.

    Several modules point the test process at a private router through ZENOH_CONFIG_OVERRIDE;
    without this a later module would inherit an override naming a router that is gone."""
    saved = dict(os.environ)
    try:
        yield
    finally:
        os.environ.clear()
        os.environ.update(saved)


@_pytest.fixture(scope="module")
def zenoh_router(_session_router):
    """The session-wide router on a free port; for this module os.environ is set so this process
    and every child process connects to it (ZENOH_CONFIG_OVERRIDE). Yields the RouterProcess."""
    os.environ.update(_session_router.env)
    os.environ.setdefault("DISCO_RUNTIME", "zenoh")
    yield _session_router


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
def start_node(zenoh_router):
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
