"""Process helpers for the cell's tests (executor, e2e, bags): a private ROS domain, node
processes with the right environment, and a fake arm/gripper controller.

Run as a script it is the fake controller node:
    python test/_cell_procs.py fake_controller LOG.jsonl [--object-width W] [--arm-fail]
It serves FollowJointTrajectory (jumps to each point in time, publishes /joint_states at 50 Hz)
and GripperCommand (position = width / 2 per finger as franka_gripper; closing stops at --object-width, i.e. an object of that width is between the
fingers; 0 = nothing), and appends every goal it receives to LOG.jsonl.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable


_DOMAIN_LOCKS: dict[int, object] = {}   # domain id -> open lock file, held while this process lives
_DOMAIN_START = os.getpid() % 200


def allocate_domain_id() -> int:
    """A ROS_DOMAIN_ID (1..200) that no other caller, in this process or another one on this
    machine (a second test run, a developer's own), holds: each id is claimed with an exclusive
    flock on /tmp/disco-ros-domain-<id>.lock, released when this process exits. Fast DDS allows
    domain ids up to 232."""
    import fcntl

    for k in range(200):
        domain = 1 + (_DOMAIN_START + len(_DOMAIN_LOCKS) + k) % 200
        if domain in _DOMAIN_LOCKS:
            continue
        f = open(f"/tmp/disco-ros-domain-{domain}.lock", "w")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        _DOMAIN_LOCKS[domain] = f
        return domain
    raise RuntimeError("no free ROS_DOMAIN_ID in 1..200 on this machine")


class Cell:
    """Node processes on a private ROS_DOMAIN_ID (localhost discovery); stop() ends them all."""

    def __init__(self, tmp: Path):
        self.tmp = Path(tmp)
        self.domain_id = allocate_domain_id()
        self.env = dict(os.environ)
        self.env["ROS_DOMAIN_ID"] = str(self.domain_id)
        self.env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        self.env.setdefault("OMP_NUM_THREADS", "1")
        self.env["PYTHONUNBUFFERED"] = "1"
        self.procs: dict = {}

    def start(self, name: str, cmd: list, extra_env: dict | None = None):
        log = open(self.tmp / f"{name}.log", "ab")
        env = dict(self.env, **(extra_env or {}))
        p = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        self.procs[name] = p
        return p

    def node(self, name: str, module: str, params: list | None = None, param_file: str | None = None):
        args = ["--ros-args"]
        if param_file:
            args += ["--params-file", param_file]
        for p in params or []:
            args += ["-p", p]
        return self.start(name, [PY, "-c", f"import sys; from {module} import main; sys.exit(main())", *args])

    def log(self, name: str) -> str:
        p = self.tmp / f"{name}.log"
        return p.read_text(errors="replace") if p.exists() else ""

    def kill(self, name: str, sig: int = 9) -> None:
        p = self.procs.get(name)
        if p and p.poll() is None:
            os.kill(p.pid, sig)
            p.wait(10)

    def stop(self) -> None:
        for name in reversed(list(self.procs)):
            p = self.procs[name]
            if p.poll() is None:
                p.terminate()
        for p in self.procs.values():
            try:
                p.wait(5)
            except subprocess.TimeoutExpired:
                p.kill()


def start_sim_cell(tmp: Path, client_name: str, orchestrator: dict | None = None) -> Cell:
    """The sim cell under `disco up` (use_sim_time, respawn on) on a private domain, with a ready
    CellClient as ``cell.client``; this process's os.environ is pointed at the domain. The caller
    ends it with ``stop_sim_cell(cell)``. `orchestrator`: parameter overrides for that node."""
    from disco_ros.client import CellClient, derived_cell

    c = Cell(tmp)
    os.environ["ROS_DOMAIN_ID"] = c.env["ROS_DOMAIN_ID"]
    desc = derived_cell(Path(tmp) / "sim.yaml", parameters={"use_sim_time": True},
                        node_parameters={"orchestrator": dict(orchestrator or {}),
                                         # any free ports: a cell already running here keeps 8080 / 8765
                                         "console": {"http_port": 0, "foxglove_port": 0}}, respawn=True)
    c.start("up", [PY, "-m", "disco_ros", "up", desc, "--no-color"])
    c.client = CellClient(client_name)
    assert c.client.wait_ready(240), c.log("up")[-3000:]
    assert wait_for(lambda: "grasp_sampler" in c.log("up") and "ready" in c.log("up"), 120), c.log("up")[-3000:]
    return c


def stop_sim_cell(c: Cell) -> None:
    try:
        c.client.close()
    finally:
        c.stop()


def wait_for(pred, timeout: float, step: float = 0.1):
    t0 = time.time()
    while time.time() - t0 < timeout:
        v = pred()
        if v is not None and v is not False and not (hasattr(v, "__len__") and not hasattr(v, "shape") and len(v) == 0):
            return v
        time.sleep(step)
    return None


# --------------------------------------------------------------------------------------------- fake
def fake_controller(log_path: str, object_width: float, arm_fail: bool) -> int:
    import threading

    import numpy as np

    from control_msgs.action import FollowJointTrajectory as FJT
    from control_msgs.action import GripperCommand as GC
    from rclpy.action import ActionServer
    from rclpy.callback_groups import ReentrantCallbackGroup
    from rclpy.node import Node
    from sensor_msgs.msg import JointState as JS

    from disco_ros import runtime as rt
    home = [0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398]
    names = [f"panda_joint{i}" for i in range(1, 8)] + ["panda_finger_joint1", "panda_finger_joint2"]

    class Fake(Node):
        def __init__(self):
            super().__init__("fake_controller")
            group = ReentrantCallbackGroup()
            self.q = list(home)
            self.w = 0.08
            self.lock = threading.Lock()
            self.pub = self.create_publisher(JS, "/joint_states", 10)
            ActionServer(self, FJT, "/panda_arm_controller/follow_joint_trajectory", self.on_fjt,
                         callback_group=group)
            ActionServer(self, GC, "/panda_gripper/gripper_action", self.on_grip, callback_group=group)
            self.create_timer(0.02, self.tick)

        def record(self, d):
            with open(log_path, "a") as f:
                f.write(json.dumps(d) + "\n")

        def tick(self):
            with self.lock:
                q, w = list(self.q), self.w
            self.pub.publish(JS(name=names, position=[float(v) for v in q] + [w / 2, w / 2]))

        def on_fjt(self, gh):
            tr = gh.request.trajectory
            pts = [[float(x) for x in np.asarray(p.positions)] for p in tr.points]
            ts = [p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in tr.points]
            self.record({"kind": "fjt", "joint_names": list(tr.joint_names), "positions": pts, "t": ts,
                         "velocities": [[float(x) for x in np.asarray(p.velocities)] for p in tr.points]})
            res = FJT.Result()
            if arm_fail:
                res.error_code, res.error_string = -4, "path tolerance violated (fake)"
                gh.abort()
                return res
            t0 = time.time()
            for t, p in zip(ts, pts):
                while time.time() - t0 < t * 0.2:      # 5x faster than real time
                    time.sleep(0.005)
                with self.lock:
                    self.q = p
            gh.succeed()
            return res

        def on_grip(self, gh):
            c = gh.request.command
            self.record({"kind": "gripper", "position": float(c.position), "max_effort": float(c.max_effort)})
            target = 2.0 * float(c.position)     # franka_gripper convention: position per finger
            with self.lock:
                self.w = max(target, object_width) if target < self.w else target
                w = self.w
            res = GC.Result(position=w / 2, effort=float(c.max_effort) if w > target + 1e-4 else 0.0,
                            stalled=w > target + 1e-4, reached_goal=abs(w - target) < 1e-4)
            gh.succeed()
            return res

    rt.spin_node(Fake, args=[])
    return 0


if __name__ == "__main__":
    if sys.argv[1] == "fake_controller":
        import argparse

        ap = argparse.ArgumentParser()
        ap.add_argument("cmd")
        ap.add_argument("log")
        ap.add_argument("--object-width", type=float, default=0.0)
        ap.add_argument("--arm-fail", action="store_true")
        a = ap.parse_args()
        sys.exit(fake_controller(a.log, a.object_width, a.arm_fail))
