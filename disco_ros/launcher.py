"""`disco up`: run every node of a cell description as its own process, without ROS 2 launch.

What it does, in the spirit of ``ros2 launch``:

- starts the nodes in the order of the description, each as ``python -c <boot> module:function
  [args] --ros-args -r __node:=NAME --params-file F ... -p k:=v ... -r from:=to`` (the
  console entry point ``ros2 run`` would use, looked up from the package's metadata);
- streams stdout and stderr of every node line by line, prefixed ``[name]``;
- restarts a node that exits when the description says ``respawn`` (after ``respawn_delay``;
  not again after 5 exits in a row each within 5 s of starting), stops the whole cell when a
  ``required`` node exits, and otherwise keeps the others running;
- restarts a ``respawn`` node whose Fast DDS logs that it could not open a shared-memory port
  (``SHM_PORT_FAILURE``): after a peer was SIGKILLed, Fast DDS 2.14 can start a participant that
  never hears that peer again, and only a fresh start recovers (see the constant);
- on Ctrl-C / SIGTERM sends SIGINT to every node, then SIGTERM and SIGKILL to those still alive
  after ``stop_timeout`` seconds (a second Ctrl-C kills at once);
- passes every node this process's environment (``ROS_DOMAIN_ID``,
  ``ROS_AUTOMATIC_DISCOVERY_RANGE``, ``ROS_STATIC_PEERS``, the Fast DDS profile, ...) plus the
  description's ``env``, so DDS discovery works as it does under ``ros2 launch``.

Each node runs in its own session (process group), so a Ctrl-C in the terminal reaches only the
launcher, which then stops the nodes in order and reports how each one ended.
"""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import IO, Callable

from disco_ros.cell import Cell, CellError, NodeSpec, resolve_entry, ros_arguments
from disco_ros.security import enclave_for
from disco_ros.security.probe import security_preflight

# Runs one node's entry point in a fresh interpreter: argv[1] is "module:function", the rest is
# what the entry point sees as sys.argv[1:] (ros2 run passes the same).
BOOT = (
    "import sys, importlib\n"
    "mod, fn = sys.argv[1].split(':')\n"
    "sys.argv = [sys.argv[2]] + sys.argv[3:]\n"
    "sys.exit(getattr(importlib.import_module(mod), fn)())\n"
)
# Crash-loop guard: a respawn node that dies this soon after starting, this many times in a row,
# is not restarted again (a missing dependency would otherwise flood the log forever).
QUICK_EXIT_S = 5.0
QUICK_EXITS_MAX = 5
# Fast DDS 2.14 (Jazzy's) can leave a participant started after another process was SIGKILLed
# unable to open a peer's shared-memory port (eProsima/Fast-DDS#5053, "cannot communicate after
# restarting the process"); it logs this line and never hears that peer over SHM again. Measured
# with `disco up sim` and kill -9 of the capture node: 5 of about 140 respawns logged it; without
# this rule their capture service never answered, and the next start always did (docs/cell.md).
# So a respawn node that logs it is stopped (SIGINT, SIGKILL after stop_timeout) and started afresh.
SHM_PORT_FAILURE = re.compile(r"RTPS_TRANSPORT_SHM Error\].*Failed init_port ([^\s:]+)")
# Fast DDS colours its log lines even into a pipe: matched without the escape sequences
_ANSI_SGR = re.compile(r"\x1b\[[0-9;]*m")
_COLORS = ["36", "32", "33", "35", "34", "96", "92", "93", "95", "94"]


def node_command(node: NodeSpec, python: str = sys.executable) -> list[str]:
    """The command line that starts one node (raises CellError if its entry point is unknown)."""
    entry = resolve_entry(node)
    return [python, "-u", "-c", BOOT, entry, node.executable, *node.args, *ros_arguments(node)]


@dataclass
class _Proc:
    name: str
    cmd: list[str]
    spec: NodeSpec | None = None
    popen: subprocess.Popen | None = None
    reader: threading.Thread | None = None
    starts: int = 0
    restart_at: float | None = None
    done: bool = False  # exited and won't be restarted
    returncode: int | None = None
    color: str = ""
    history: list[int] = field(default_factory=list)
    started_at: float = 0.0
    quick_exits: int = 0  # consecutive exits within QUICK_EXIT_S of starting
    transport_restart: bool = False  # this start is being stopped for SHM_PORT_FAILURE
    kill_at: float | None = None     # SIGKILL it then if the SIGINT has not stopped it


class Launcher:
    """Runs a cell; ``run()`` blocks until every node has ended or a stop was requested."""

    def __init__(self, cell: Cell, *, out: IO[str] | None = None,
                 color: bool | None = None, stop_timeout: float = 5.0,
                 python: str = sys.executable, only: list[str] | None = None,
                 skip: list[str] | None = None):
        self.cell = cell
        self.out = out or sys.stdout
        self.stop_timeout = stop_timeout
        self.python = python
        self.color = self.out.isatty() if color is None else color
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._kill_now = False
        nodes = list(cell.nodes)
        names = {n.name for n in nodes}
        for sel in (only or []) + (skip or []):
            if sel not in names:
                raise CellError(f"cell {cell.name!r} has no node {sel!r}; nodes: {sorted(names)}")
        if only:
            nodes = [n for n in nodes if n.name in only]
        if skip:
            nodes = [n for n in nodes if n.name not in skip]
        problem = security_preflight([enclave_for(n) for n in nodes])  # ROS_SECURITY_* set
        if problem:
            raise CellError(problem)
        self.procs = [_Proc(n.name, node_command(n, python), spec=n,
                            color=_COLORS[i % len(_COLORS)]) for i, n in enumerate(nodes)]
        self.width = max([len(p.name) for p in self.procs] + [len("disco up")])

    # -- output ----------------------------------------------------------------------------------
    def log(self, name: str, line: str, color: str = "1") -> None:
        prefix = f"[{name}]".ljust(self.width + 2)
        if self.color:
            prefix = f"\033[{color}m{prefix}\033[0m"
        with self._lock:
            self.out.write(f"{prefix} {line}\n")
            self.out.flush()

    def say(self, line: str) -> None:
        self.log("disco up", line)

    def _pump(self, proc: _Proc, stream: IO[bytes], popen: subprocess.Popen) -> None:
        for raw in iter(stream.readline, b""):
            line = raw.decode("utf-8", "replace").rstrip("\r\n")
            self.log(proc.name, line, proc.color)
            # (the last lines of a start already replaced must not restart its successor)
            if not proc.transport_restart and popen is proc.popen:
                m = SHM_PORT_FAILURE.search(_ANSI_SGR.sub("", line))
                if m:
                    self._on_shm_port_failure(proc, m.group(1))
        stream.close()

    def _on_shm_port_failure(self, proc: _Proc, port: str) -> None:
        """A node's Fast DDS could not open a peer's shared-memory port (SHM_PORT_FAILURE): a
        ``respawn`` node is restarted (once per start), any other is only reported."""
        proc.transport_restart = True
        why = (f"{proc.name}: Fast DDS could not open the shared-memory port {port} "
               "(eProsima/Fast-DDS#5053: such a participant does not hear that peer again)")
        if proc.spec is None or not proc.spec.respawn or proc.spec.required:
            self.say(f"{why}; not restarting it (respawn: false or required): restart it by hand "
                     "if it stops hearing its peers")
            return
        self.say(f"{why}: restarting it")
        proc.kill_at = time.monotonic() + self.stop_timeout
        self._signal(proc, signal.SIGINT)

    # -- processes -------------------------------------------------------------------------------
    def _env(self, spec: NodeSpec | None) -> dict[str, str]:
        env = dict(os.environ)
        env["PYTHONUNBUFFERED"] = "1"
        extra = [str(p) for p in self.cell.pythonpath]
        if extra:
            env["PYTHONPATH"] = os.pathsep.join(extra + [env["PYTHONPATH"]] if env.get("PYTHONPATH")
                                                else extra)
        env.update(self.cell.env)
        if spec is not None:
            env.update(spec.env)
        return env

    def _spawn(self, proc: _Proc) -> None:
        proc.popen = subprocess.Popen(
            proc.cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            env=self._env(proc.spec), start_new_session=True, cwd=str(self.cell.base_dir),
            preexec_fn=_die_with_launcher,
        )
        proc.starts += 1
        proc.started_at = time.monotonic()
        proc.restart_at = None
        proc.transport_restart, proc.kill_at = False, None
        proc.reader = threading.Thread(target=self._pump, args=(proc, proc.popen.stdout, proc.popen),
                                       name=f"log-{proc.name}", daemon=True)
        proc.reader.start()
        what = "started" if proc.starts == 1 else f"respawned (start #{proc.starts})"
        self.say(f"{proc.name} {what}, pid {proc.popen.pid}")

    def _signal(self, proc: _Proc, sig: int) -> None:
        if proc.popen is None or proc.popen.poll() is not None:
            return
        try:
            os.killpg(proc.popen.pid, sig)
        except (ProcessLookupError, PermissionError):
            pass

    def request_stop(self, *_args) -> None:
        if self._stop.is_set():
            self._kill_now = True
        self._stop.set()

    def stop(self) -> None:
        """Stop every node (SIGINT, then SIGTERM, then SIGKILL)."""
        alive = [p for p in self.procs if p.popen is not None and p.popen.poll() is None]
        if alive:
            self.say(f"stopping {', '.join(p.name for p in alive)}")
        for sig, wait in ((signal.SIGINT, self.stop_timeout), (signal.SIGTERM, 2.0),
                          (signal.SIGKILL, 2.0)):
            if self._kill_now:
                sig = signal.SIGKILL
            alive = [p for p in self.procs if p.popen is not None and p.popen.poll() is None]
            if not alive:
                break
            if sig != signal.SIGINT:
                self.say(f"{', '.join(p.name for p in alive)} still running: sending "
                         f"{signal.Signals(sig).name}")
            for p in alive:
                self._signal(p, sig)
            deadline = time.monotonic() + wait
            while time.monotonic() < deadline and any(p.popen.poll() is None for p in alive):
                time.sleep(0.05)
        for p in self.procs:
            if p.popen is not None and p.returncode is None:
                p.returncode = p.popen.wait()
                self.say(f"{p.name} stopped ({_describe(p.returncode)})")
            if p.reader is not None:
                p.reader.join(timeout=1.0)
    def _check(self, proc: _Proc) -> int | None:
        """Handle one node's exit; returns an exit code when the whole cell must stop."""
        if proc.done or proc.popen is None or proc.restart_at is not None:
            return None
        code = proc.popen.poll()
        if code is None:
            return None
        if proc.reader is not None:
            proc.reader.join(timeout=1.0)  # print its last lines before the verdict
        proc.history.append(code)
        spec = proc.spec
        if spec.required:
            self.say(f"{proc.name} exited ({_describe(code)}) and is required: stopping the cell")
            proc.returncode, proc.done = code, True
            return code if code else 1
        quick = time.monotonic() - proc.started_at < QUICK_EXIT_S
        proc.quick_exits = proc.quick_exits + 1 if quick else 0
        if spec.respawn and proc.quick_exits >= QUICK_EXITS_MAX:
            self.say(f"{proc.name} exited ({_describe(code)}) {proc.quick_exits} times in a row "
                     f"within {QUICK_EXIT_S:g} s of starting: not respawning it again "
                     f"(see its log above)")
            proc.returncode, proc.done = code, True
            return None
        if spec.respawn:
            self.say(f"{proc.name} exited ({_describe(code)}); respawning in "
                     f"{spec.respawn_delay:g} s")
            proc.restart_at = time.monotonic() + spec.respawn_delay
            return None
        self.say(f"{proc.name} exited ({_describe(code)}); not respawned (respawn: false)")
        proc.returncode, proc.done = code, True
        return None

    def run(self, install_signals: bool = True) -> int:
        if install_signals and threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGINT, self.request_stop)
            signal.signal(signal.SIGTERM, self.request_stop)
        for w in self.cell.warnings:
            self.say(f"warning: {w}")
        rc = 0
        try:
            names = ", ".join(p.name for p in self.procs)
            self.say(f"cell {self.cell.name!r}: starting {len(self.procs)} node(s): {names} "
                     f"({discovery_summary()})")
            for p in self.procs:
                if self._stop.is_set():
                    break
                self._spawn(p)
            while not self._stop.is_set():
                now = time.monotonic()
                for p in self.procs:
                    code = self._check(p)
                    if code is not None:
                        rc = code
                        self._stop.set()
                        break
                    if p.restart_at is not None and now >= p.restart_at and not self._stop.is_set():
                        self._spawn(p)
                    if p.kill_at is not None and now >= p.kill_at and p.restart_at is None:
                        p.kill_at = None
                        self._signal(p, signal.SIGKILL)   # the SIGINT of a restart did not stop it
                if all(p.done for p in self.procs):
                    codes = [p.returncode for p in self.procs]
                    self.say("all nodes have exited")
                    rc = 0 if all(c == 0 for c in codes) else 1
                    break
                self._stop.wait(0.05)
        finally:
            self.stop()
        return rc


def _die_with_launcher() -> None:
    """In the child, before exec: SIGTERM it when `disco up` dies, even by SIGKILL (Linux
    PR_SET_PDEATHSIG). Each node has its own session, so nothing else would stop an orphaned
    node from holding its DDS participant and answering goals after its launcher is gone."""
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # 1 = PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # not Linux: the launcher's own stop() still applies
        pass


def discovery_summary(env: dict | None = None) -> str:
    """How the nodes will find each other, from the ROS 2 discovery variables."""
    env = os.environ if env is None else env
    parts = [f"ROS_DOMAIN_ID={env.get('ROS_DOMAIN_ID', '') or '0'}",
             f"discovery {env.get('ROS_AUTOMATIC_DISCOVERY_RANGE', '') or 'SUBNET'}"]
    if env.get("ROS_STATIC_PEERS"):
        parts.append(f"static peers {env['ROS_STATIC_PEERS']}")
    return ", ".join(parts)


def _describe(code: int | None) -> str:
    if code is None:
        return "running"
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


def run_cell(cell: Cell, **kwargs) -> int:
    return Launcher(cell, **kwargs).run()


def format_commands(cell: Cell, python: str = sys.executable,
                    quote: Callable[[str], str] | None = None) -> list[str]:
    """One shell line per node, as ``disco up --dry-run`` prints them."""
    import shlex

    q = quote or shlex.quote
    lines = []
    for n in cell.nodes:
        entry = resolve_entry(n)
        lines.append(f"[{n.name}] {q(python)} -c <boot> {q(entry)} "
                     + " ".join(q(a) for a in (*n.args, *ros_arguments(n)))
                     + ("   (respawn)" if n.respawn else "") + ("   (required)" if n.required else ""))
    return lines
