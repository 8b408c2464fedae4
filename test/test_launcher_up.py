"""`disco up` for real: a small test cell of two tiny node processes (test/fixtures/cell_nodes.py).

Shows: logs of both nodes (stdout and stderr) come prefixed with the node name; parameters,
params files and remaps reach the node; killing a respawn node brings it back while the other
keeps running; killing a non-respawn node leaves it dead and the rest running; Ctrl-C (SIGINT)
and SIGTERM stop every node; a `required` node's exit stops the cell; a missing parameter file
is a clear error before anything starts.
"""
from __future__ import annotations

import json
import os
import queue
import re
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = ROOT / "test" / "fixtures"
WAIT = 20.0  # generous failure deadline on a loaded 2-core machine; not a timing assertion


class Up:
    """A running `disco up` process whose output lines are collected by a thread."""

    def __init__(self, cell: Path, *extra: str, env: dict | None = None):
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "disco_ros", "up", str(cell), "--no-color",
             "--stop-timeout", "3", *extra],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT,
            env={**os.environ, "PYTHONUNBUFFERED": "1", **(env or {})})
        self.lines: list[str] = []
        self._q: queue.Queue[str] = queue.Queue()
        self._t = threading.Thread(target=self._read, daemon=True)
        self._t.start()
        self._seen = 0

    def _read(self):
        for line in self.proc.stdout:
            self._q.put(line.rstrip("\n"))

    def expect(self, pattern: str, timeout: float = WAIT, *, anywhere: bool = False,
               accept=lambda m: True) -> re.Match:
        """Next line (after the last one matched, or any line with `anywhere`) matching the
        regex and `accept`; fails with the log so far."""
        rx = re.compile(pattern)
        deadline = time.monotonic() + timeout
        i = 0 if anywhere else self._seen
        while True:
            while i < len(self.lines):
                line = self.lines[i]
                i += 1
                m = rx.search(line)
                if m and accept(m):
                    if not anywhere:
                        self._seen = i
                    return m
            left = deadline - time.monotonic()
            if left <= 0:
                pytest.fail(f"no line matching {pattern!r}; output so far:\n" + "\n".join(self.lines))
            try:
                self.lines.append(self._q.get(timeout=min(left, 0.5)))
            except queue.Empty:
                if self.proc.poll() is not None and self._q.empty() and not self._t.is_alive():
                    pytest.fail(f"disco up exited ({self.proc.returncode}) before {pattern!r}:\n"
                                + "\n".join(self.lines))

    def ready(self, name: str, not_pid: int | None = None) -> dict:
        """The READY record of node `name` (any order), skipping an earlier incarnation."""
        m = self.expect(rf"^\[{name}\]\s+READY (\{{.*\}})$", anywhere=True,
                        accept=lambda m: json.loads(m.group(1))["pid"] != not_pid)
        return json.loads(m.group(1))

    def wait(self, timeout: float = WAIT) -> int:
        rc = self.proc.wait(timeout=timeout)
        self._t.join(timeout=5)
        while not self._q.empty():
            self.lines.append(self._q.get())
        return rc

    def kill(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie of an exited child of disco up still "exists": check its state
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


def _write_cell(tmp_path: Path, nodes: str) -> Path:
    (tmp_path / "alpha.yaml").write_text("alpha:\n  ros__parameters:\n    rate: 1.0\n    label: hi\n")
    cell = tmp_path / "cell.yaml"
    cell.write_text(textwrap.dedent(f"""\
        cell: testcell
        base_dir: .
        pythonpath: [{FIXTURES}]
        nodes:
        """) + textwrap.indent(textwrap.dedent(nodes), "  "))
    return cell


TWO_NODES = """\
- name: alpha
  executable: ticker
  entry: cell_nodes:ticker
  params: [alpha.yaml]
  parameters: {rate: 5.0, tags: [a, b]}
  remaps: {/in: /remapped/in, ~/out: /alpha_out}
  respawn: true
  respawn_delay: 0.2
- name: beta
  executable: chatter
  entry: cell_nodes:chatter
"""


def test_up_prefixes_logs_respawns_and_stops_all_on_ctrl_c(tmp_path):
    up = Up(_write_cell(tmp_path, TWO_NODES))
    try:
        a = up.ready("alpha")
        b = up.ready("beta")
        # what the launcher passed reached the node: name, params file, -p overrides, remaps
        assert a["name"] == "alpha" and a["argv0"] == "ticker"
        assert a["file_params"] == {"rate": 1.0, "label": "hi"}
        assert a["cli_params"] == {"rate": "5.0", "tags": "[a, b]"}
        assert a["remaps"] == {"/in": "/remapped/in", "~/out": "/alpha_out"}
        assert b["name"] == "beta" and b["kind"] == "chatter"
        up.expect(r"^\[beta\]\s+chatter tick \d+$")  # stderr of a node is streamed, prefixed
        up.expect(r"^\[alpha\]\s+ticker tick \d+$")

        # kill the respawn node: it comes back with a new pid, beta keeps running meanwhile
        os.kill(a["pid"], signal.SIGKILL)
        up.expect(r"^\[disco up\]\s+alpha exited \(killed by SIGKILL\); respawning in 0.2 s$")
        a2 = up.ready("alpha", not_pid=a["pid"])
        assert a2["pid"] != a["pid"] and a2["file_params"] == a["file_params"]
        assert not _alive(a["pid"]) and _alive(b["pid"])
        up.expect(r"^\[beta\]\s+chatter tick \d+$")

        # Ctrl-C: every node gets SIGINT, says BYE, and disco up exits 0
        up.proc.send_signal(signal.SIGINT)
        up.expect(r"^\[disco up\]\s+stopping ")
        rc = up.wait()
        text = "\n".join(up.lines)
        assert rc == 0, text
        assert re.search(r"^\[alpha\]\s+BYE alpha$", text, re.M), text
        assert re.search(r"^\[beta\]\s+BYE beta$", text, re.M), text
        assert "alpha stopped (exit code 0)" in text and "beta stopped (exit code 0)" in text
        assert not _alive(a2["pid"]) and not _alive(b["pid"])
    finally:
        up.kill()


def test_killing_a_non_respawn_node_leaves_the_others_and_sigterm_stops_all(tmp_path):
    up = Up(_write_cell(tmp_path, TWO_NODES))
    try:
        a = up.ready("alpha")
        b = up.ready("beta")
        os.kill(b["pid"], signal.SIGTERM)
        up.expect(r"^\[beta\]\s+BYE beta$")
        up.expect(r"^\[disco up\]\s+beta exited \(exit code 0\); not respawned \(respawn: false\)$")
        up.expect(r"^\[alpha\]\s+ticker tick \d+$")  # alpha is still working
        assert _alive(a["pid"])
        up.proc.send_signal(signal.SIGTERM)
        assert up.wait() == 0, "\n".join(up.lines)
        assert not _alive(a["pid"])
        assert not any(re.match(r"^\[beta\]\s+READY", ln) for ln in up.lines[up.lines.index(
            next(ln for ln in up.lines if "beta exited" in ln)):])
    finally:
        up.kill()


def test_nodes_do_not_outlive_a_killed_launcher(tmp_path):
    """SIGKILL gives `disco up` no chance to stop its nodes; they must still go (PDEATHSIG), or
    they would keep serving goals on the domain with nobody to stop them."""
    up = Up(_write_cell(tmp_path, TWO_NODES))
    try:
        pids = [up.ready("alpha")["pid"], up.ready("beta")["pid"]]
        up.proc.kill()
        up.proc.wait(10)
        deadline = time.monotonic() + 10
        while any(_alive(p) for p in pids) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not any(_alive(p) for p in pids), [p for p in pids if _alive(p)]
    finally:
        up.kill()


def test_required_node_exit_stops_the_cell_with_its_code(tmp_path):
    cell = _write_cell(tmp_path, """\
        - name: alpha
          executable: ticker
          entry: cell_nodes:ticker
        - name: gamma
          executable: crasher
          entry: cell_nodes:crasher
          required: true
        """)
    up = Up(cell)
    try:
        up.expect(r"^\[gamma\]\s+crasher: giving up$")
        up.expect(r"^\[disco up\]\s+gamma exited \(exit code 3\) and is required: stopping the cell$")
        assert up.wait() == 3, "\n".join(up.lines)
        assert "alpha stopped (exit code 0)" in "\n".join(up.lines)
    finally:
        up.kill()


def test_a_respawn_node_that_keeps_crashing_at_start_is_given_up(tmp_path):
    cell = _write_cell(tmp_path, """\
        - name: alpha
          executable: ticker
          entry: cell_nodes:ticker
        - name: gamma
          executable: crasher
          entry: cell_nodes:crasher
          respawn: true
          respawn_delay: 0.05
        """)
    up = Up(cell)
    try:
        a = up.ready("alpha")
        up.expect(r"^\[disco up\]\s+gamma exited \(exit code 3\) 5 times in a row within 5 s of "
                  r"starting: not respawning it again", timeout=60)
        starts = [ln for ln in up.lines if re.match(r"^\[disco up\]\s+gamma (started|respawned)", ln)]
        assert len(starts) == 5, "\n".join(up.lines)
        up.expect(r"^\[alpha\]\s+ticker tick \d+$")  # the rest of the cell is unaffected
        assert _alive(a["pid"])
        up.proc.send_signal(signal.SIGINT)
        assert up.wait() == 0
    finally:
        up.kill()


def test_a_respawn_node_whose_fast_dds_cannot_open_a_shm_port_is_restarted_once(tmp_path):
    # Fast DDS 2.14 after a peer's kill -9 (eProsima/Fast-DDS#5053): the node logs the failure and
    # never hears that peer again, so disco up restarts it; a node without respawn is only reported
    marker_a, marker_b = tmp_path / "alpha.once", tmp_path / "beta.once"
    cell = _write_cell(tmp_path, f"""\
        - name: alpha
          executable: shm_broken
          entry: cell_nodes:shm_broken
          args: ["{marker_a}"]
          respawn: true
          respawn_delay: 0.2
        - name: beta
          executable: shm_broken
          entry: cell_nodes:shm_broken
          args: ["{marker_b}"]
        """)
    up = Up(cell)
    try:
        first = int(up.expect(r"^\[disco up\]\s+alpha started, pid (\d+)$", anywhere=True).group(1))
        up.expect(r"^\[disco up\]\s+alpha: Fast DDS could not open the shared-memory port fastrtps_port27163 "
                  r"\(.*\): restarting it$", anywhere=True)
        up.expect(r"^\[disco up\]\s+alpha exited \(exit code 0\); respawning in 0.2 s$", anywhere=True)
        second = up.ready("alpha", not_pid=first)
        up.expect(r"^\[disco up\]\s+beta: Fast DDS could not open .*; not restarting it", anywhere=True)
        up.expect(r"^\[alpha\]\s+shm_broken tick 3$")    # the second start runs on
        # once: the second start logged nothing; beta was reported, never stopped
        assert sum(ln.endswith(": restarting it") for ln in up.lines) == 1, "\n".join(up.lines)
        assert not any(re.match(r"^\[disco up\]\s+beta (exited|respawned)", ln) for ln in up.lines)
        assert _alive(second["pid"]) and not _alive(first)
        up.proc.send_signal(signal.SIGINT)
        assert up.wait() == 0
    finally:
        up.kill()


def test_missing_params_file_is_a_clear_error_before_anything_starts(tmp_path):
    cell = _write_cell(tmp_path, """\
        - name: alpha
          executable: ticker
          entry: cell_nodes:ticker
          params: [alpha.yaml, config/not_there.yaml]
        """)
    r = subprocess.run([sys.executable, "-m", "disco_ros", "up", str(cell)], cwd=ROOT,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert "nodes[0] (alpha): params[1]: parameter file 'config/not_there.yaml' does not exist" \
        in r.stderr, r.stderr
    assert "READY" not in r.stdout


def test_dry_run_of_the_sim_cell_names_every_node_entry_point():
    """`disco up sim --dry-run` resolves each node's console entry point from setup.py's metadata."""
    from disco_ros.cell import load_cell, resolve_entry

    cell = load_cell("sim", check_files=False)
    entries = {n.name: resolve_entry(n) for n in cell.nodes}
    assert entries["capture"] == "disco_ros.nodes.capture:main"
    assert entries["sim_bridge"] == "sim_bridge.node:main"
    assert set(entries) == {"sim_bridge", "capture", "keyframe_reasoner", "grasp_sampler",
                            "executor", "orchestrator", "console"}


def test_runtime_node_gets_name_params_and_remaps_from_disco_up(tmp_path):
    """The argument contract between disco up and rclpy: a real rclpy node started from a cell
    description sees its name, params file values, -p overrides, remaps and the domain id."""
    (tmp_path / "probe.yaml").write_text(
        "probe:\n  ros__parameters:\n    rate: 2.5\n    label: from-file\n    ids: [1, 2, 3]\n")
    cell = tmp_path / "cell.yaml"
    cell.write_text(textwrap.dedent(f"""\
        base_dir: .
        pythonpath: [{FIXTURES}]
        nodes:
          - name: probe
            executable: cell_rt_node
            entry: cell_rt_node:main
            params: [probe.yaml]
            parameters: {{label: from-cell, arm: {{action: /fr3_arm_controller/follow_joint_trajectory}}}}
            remaps: {{chatter: /remapped/chatter, ~/ping: /probe_ping}}
        """))
    domain = os.environ["ROS_DOMAIN_ID"]
    up = Up(cell)
    try:
        m = up.expect(r"^\[probe\]\s+READY (\{.*\})$", timeout=40)
        got = json.loads(m.group(1))
        assert got["name"] == "/probe"
        assert got["params"] == {"rate": 2.5, "label": "from-cell", "ids": [1, 2, 3],
                                 "arm.action": "/fr3_arm_controller/follow_joint_trajectory"}
        assert got["topic"] == "/remapped/chatter" and got["service"] == "/probe_ping"
        assert got["domain"] == int(domain) and got["env_domain"] == domain
        assert any(f"ROS_DOMAIN_ID={domain}, discovery LOCALHOST" in ln for ln in up.lines)
        up.proc.send_signal(signal.SIGINT)
        assert up.wait(30) == 0, "\n".join(up.lines)
        assert any(re.match(r"^\[probe\]\s+BYE$", ln) for ln in up.lines), "\n".join(up.lines)
    finally:
        up.kill()


