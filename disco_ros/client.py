"""Client side of a running cell, shared by `disco demo`, the lab (`disco bench cell`, `disco eval cell`, `disco soak`) and the e2e tests:
reset the sim scene, ask for ground truth, send a language goal, and describe the result.

    c = CellClient()                       # rt.init() + an rclpy node spun in a thread
    c.reset_scene(seed=3, families=["bottle"])
    res = c.language_grasp("pick up the bottle", execute=True, seed=0)
    print(describe(res)); c.close()
"""
from __future__ import annotations

import json
import time

from disco_core.process_setup import configure_process


class CellClient:
    def __init__(self, name: str = "disco_cell_client", init: bool = True, joint_states: bool = True):
        """joint_states=False: no /joint_states subscription (arm_q() then returns None); a
        benchmark leaves it off, as 50 Hz of Python callbacks would load the cores it measures."""
        from rclpy.node import Node

        from disco_ros import runtime as rt

        self.rt = rt
        if init:
            rt.init(args=[])
        self._owns = init
        self.node = Node(name)
        self._spin = rt.background_spin(self.node)
        self.LG = rt.get_interface("disco_msgs/srv/LanguageGrasp")
        self.Reset = rt.get_interface("disco_msgs/srv/ResetScene")
        self.GT = rt.get_interface("disco_msgs/srv/GetGroundTruth")
        self.E = rt.get_interface("disco_msgs/msg/ErrorCode")
        self.lg = self.node.create_client(self.LG, "/disco/language_grasp")
        self.reset = self.node.create_client(self.Reset, "/sim_bridge/reset_scene")
        self.gt = self.node.create_client(self.GT, "/sim_bridge/ground_truth")
        self.Capture = rt.get_interface("disco_msgs/srv/Capture")
        self.capture = self.node.create_client(self.Capture, "/capture/capture")
        self.Exec = rt.get_interface("disco_msgs/srv/ExecuteGrasp")
        self.execute = self.node.create_client(self.Exec, "/executor/execute_grasp")
        self.status = []
        self.joints = None
        self.markers = []

        def on_js(m):
            if len(m.name) >= 7:
                self.joints = (time.time(), list(m.name), [float(x) for x in m.position])

        if joint_states:
            self.node.create_subscription(rt.get_interface("sensor_msgs/msg/JointState"), "/joint_states", on_js, 10)
        self.node.create_subscription(rt.get_interface("visualization_msgs/msg/MarkerArray"), "/disco/markers",
                                      lambda m: self.markers.append(m), 10)
        self.node.create_subscription(rt.get_interface("disco_msgs/msg/CellStatus"), "/disco/status",
                                      lambda m: self.status.append((time.time(), m.state, m.error_code, m.message)), 50)

    def wait_ready(self, timeout: float = 180.0) -> bool:
        t0 = time.time()
        for c in (self.lg, self.reset, self.gt):
            if not c.wait_for_service(timeout_sec=max(0.1, timeout - (time.time() - t0))):
                return False
        return True

    def reset_scene(self, seed: int = 0, families=None, num_objects: int = 1, spec: dict | None = None,
                    settle: float = 1.0, timeout: float = 60.0, wait_fresh: float = 60.0):
        d = dict(spec or {})
        if families is not None:
            d.setdefault("families", list(families))
            d.setdefault("num_objects", num_objects)
        r = self.rt.call_service(self.reset, self.Reset.Request(seed=int(seed), scene_spec=json.dumps(d) if d else ""),
                                 timeout_sec=timeout, node=self.node)
        if not r.success:
            raise RuntimeError(f"reset_scene failed: {r.message}")
        time.sleep(settle)
        if wait_fresh and not self.wait_fresh_capture(timeout=wait_fresh):
            raise RuntimeError(f"reset_scene: the capture node still shows the old scene after {wait_fresh:.0f} s")
        return r

    def wait_fresh_capture(self, timeout: float = 60.0, tol: float = 0.06, max_age: float = 10.0) -> bool:
        """Poll the capture node until its snapshot shows the ground-truth objects (every object
        centroid within `tol` of a true object position in x, y): the camera streams take a few
        frames to show the new scene after a reset. `max_age` (s) is passed to each capture: the
        object check already proves the frames are new, and on a loaded machine the simulated
        cameras deliver a set only every few seconds, beyond the capture node's default."""
        import numpy as np

        gt = self.ground_truth()
        true_xy = np.array([[o.pose.position.x, o.pose.position.y] for o in gt.objects])
        t0 = time.time()
        while time.time() - t0 < timeout:
            try:
                snap = self.rt.call_service(self.capture, self.Capture.Request(include_images=False, max_age=max_age),
                                             timeout_sec=30, node=self.node)
            except self.rt.RuntimeCallError:
                time.sleep(1.0)
                continue
            objs = snap.snapshot.objects.objects
            if snap.error_code == 0 and len(objs) == len(true_xy):
                xy = np.array([[o.centroid.x, o.centroid.y] for o in objs])
                d = np.linalg.norm(xy[:, None] - true_xy[None], axis=2).min(axis=1)
                if np.all(d < tol):
                    return True
            time.sleep(1.0)
        return False

    def ground_truth(self, timeout: float = 10.0):
        return self.rt.call_service(self.gt, self.GT.Request(), timeout_sec=timeout, node=self.node)

    def language_grasp(self, instruction: str, execute: bool = True, seed: int = 0, mode: str = "",
                       num_samples: int = 0, gamma: float = 0.0, timeout: float = 300.0):
        req = self.LG.Request(instruction=instruction, mode=mode, gamma=gamma, num_samples=num_samples,
                              execute=execute, seed=seed)
        return self.rt.call_service(self.lg, req, timeout_sec=timeout, node=self.node)

    def arm_q(self, fresh: float = 2.0):
        """Latest 7 arm joint positions from /joint_states (None if none within `fresh` s)."""
        import numpy as np

        j = self.joints
        if j is None or time.time() - j[0] > fresh:
            return None
        names, pos = j[1], j[2]
        return np.array([pos[names.index(f"panda_joint{i}")] for i in range(1, 8)])

    def close(self):
        try:
            self.node.destroy_node()
        finally:
            if self._owns:
                self.rt.shutdown()


def error_name(code: int) -> str:
    from disco_ros import runtime as rt

    E = rt.get_interface("disco_msgs/msg/ErrorCode")
    for k in dir(E):
        if k.isupper() and getattr(E, k) == code:
            return k
    return str(code)


def describe(res) -> str:
    """Human summary of a LanguageGrasp response."""
    lines = [f"{'OK' if res.success else 'FAILED'} [{error_name(res.error_code)}] {res.message}"]
    if res.target.id or res.target.label:
        c = res.target.centroid
        lines.append(f"  target: {res.target.color} {res.target.label} (id {res.target.id}) at "
                     f"({c.x:.3f}, {c.y:.3f}, {c.z:.3f})")
    for i, k in enumerate(res.keyframes):
        p = k.position
        lines.append(f"  keyframe {i}: {k.part or '-'} at ({p.x:.3f}, {p.y:.3f}, {p.z:.3f})  {k.description}")
    if res.reasoning:
        lines.append("  reasoning: " + res.reasoning.replace("\n", "\n             "))
    if res.candidates.grasps:
        lines.append(f"  candidates: {len(res.candidates.grasps)}")
    if res.chosen.width > 0:
        p = res.chosen.pose.pose.position
        lines.append(f"  chosen grasp: ({p.x:.3f}, {p.y:.3f}, {p.z:.3f}), width {res.chosen.width * 1000:.1f} mm, "
                     f"D_key {res.chosen.keyframe_deviation * 100:.1f} cm, part '{res.chosen.part}'")
    if res.stage_times:
        lines.append("  stages: " + ", ".join(f"{s.stage} {s.seconds:.2f} s" for s in res.stage_times))
    return "\n".join(lines)


def derived_cell(out_path, base: str = "sim", parameters: dict | None = None, node_parameters: dict | None = None,
                 drop_nodes=(), respawn: bool | None = None) -> str:
    """Write a copy of config/cells/<base>.yaml with extra parameters (every node / per node).

    The sim cell's nodes must follow the simulator's /clock (use_sim_time) for camera frame ages to
    mean anything; this adds it when the committed description does not. Returns the file path.
    """
    from pathlib import Path

    import yaml

    from disco_ros.cell import SOURCE_ROOT

    src = SOURCE_ROOT / "config" / "cells" / f"{base}.yaml"
    d = yaml.safe_load(src.read_text())
    d["base_dir"] = str(SOURCE_ROOT)
    d.setdefault("defaults", {})
    if parameters:
        d["defaults"].setdefault("parameters", {}).update(parameters)
    if respawn is not None:
        d["defaults"]["respawn"] = respawn
    d["nodes"] = [n for n in d["nodes"] if n["name"] not in set(drop_nodes)]
    for n in d["nodes"]:
        if node_parameters and n["name"] in node_parameters:
            n.setdefault("parameters", {}).update(node_parameters[n["name"]])
    out = Path(out_path)
    out.write_text(yaml.safe_dump(d, sort_keys=False))
    return str(out)


class RunningCell:
    """`disco up` of the sim cell as child processes (demo, bench).

        with RunningCell(out_dir) as cell:      # sets ROS_DOMAIN_ID for this process
            client = CellClient()

    The cell runs on the caller's ROS_DOMAIN_ID if one is set, else on a private one (printed in
    the log) with localhost-only discovery, so a demo never talks to another cell on the network.
    """

    def __init__(self, out_dir, node_parameters: dict | None = None, quiet: bool = True, drop_nodes=()):
        import os
        import subprocess
        import sys
        from pathlib import Path

        self.out = Path(out_dir)
        self.out.mkdir(parents=True, exist_ok=True)
        if not os.environ.get("ROS_DOMAIN_ID"):
            os.environ["ROS_DOMAIN_ID"] = str(100 + os.getpid() % 100)
            os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        self.domain_id = int(os.environ["ROS_DOMAIN_ID"])
        configure_process(threads=1)   # the cell's processes inherit it: one BLAS thread each, headless, offline
        self.log_path = self.out / "cell.log"
        self._log = open(self.log_path, "w")
        desc = derived_cell(self.out / "sim_cell.yaml", parameters={"use_sim_time": True},
                            node_parameters=node_parameters, drop_nodes=drop_nodes)
        self.up = subprocess.Popen([sys.executable, "-m", "disco_ros", "up", desc, "--no-color"],
                                   stdout=self._log, stderr=subprocess.STDOUT, start_new_session=True)

    def log(self) -> str:
        self._log.flush()
        return self.log_path.read_text(errors="replace")

    def pid(self, node: str):
        return node_pid(self.log(), node)

    def restart(self, node: str, timeout: float = 120.0) -> bool:
        """Kill a node; `disco up` respawns it (respawn: true in the cell description)."""
        return restart_node(self.log, node, timeout)

    def stop(self) -> None:
        import signal
        import subprocess

        for p in (self.up,):
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
                try:
                    p.wait(15)
                except subprocess.TimeoutExpired:
                    p.kill()
        self._log.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()
        return False


def draw_views(path, snapshot, keyframes, grasps, chosen=None, title: str = "", views=("front", "left")) -> None:
    """PNG of the snapshot's camera views with keyframes (magenta), candidate grasps (blue) and the
    chosen grasp (green). keyframes: [(xyz, label)], grasps: [(T, width)], chosen: (T, width) or None."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from disco_core.markers import gripper_outline
    from disco_core.perception.camera import project
    from disco_ros import convert

    vs = [v for name in views for v in snapshot.views if v.name == name and v.image.width > 0]
    fig, axes = plt.subplots(1, max(1, len(vs)), figsize=(5.5 * max(1, len(vs)), 4.4), squeeze=False)
    for ax, v in zip(axes[0], vs):
        img = convert.msg_to_image(v.image)
        K = convert.msg_to_intrinsics(v.camera_info)
        T = convert.pose_to_matrix(v.camera_pose.pose)
        ax.imshow(img)
        ax.set_axis_off()
        ax.set_title(v.name, fontsize=9)

        def outline(Tg, w, color, lw):
            uv = project(gripper_outline(Tg, w).reshape(-1, 3), K, T)[0].reshape(-1, 2, 2)
            for s in uv:
                ax.plot(s[:, 0], s[:, 1], "-", color=color, lw=lw)

        for Tg, w in list(grasps)[:16][::-1]:
            outline(Tg, w, "deepskyblue", 0.8)
        if chosen is not None:
            outline(chosen[0], chosen[1], "lime", 2.5)
        for p, label in keyframes:
            uv = project(np.asarray(p, float)[None], K, T)[0]
            ax.plot(uv[:, 0], uv[:, 1], "o", ms=10, mfc="none", mec="magenta", mew=2)
            if label:
                ax.annotate(label, uv[0], color="magenta", xytext=(7, -7), textcoords="offset points")
        ax.set_xlim(0, img.shape[1])
        ax.set_ylim(img.shape[0], 0)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def node_pid(log_text: str, node: str):
    """Latest pid `disco up` reported for a node (started or respawned), or None."""
    import re

    pids = re.findall(rf"{node} (?:started|respawned \(start #\d+\)), pid (\d+)", log_text)
    return int(pids[-1]) if pids else None


def restart_node(log_fn, node: str, timeout: float = 120.0) -> bool:
    """SIGTERM the node's current process and wait until `disco up` reports a new one."""
    import os
    import signal

    old = node_pid(log_fn(), node)
    if old is None:
        return False
    try:
        os.kill(old, signal.SIGTERM)
    except ProcessLookupError:
        pass
    t0 = time.time()
    while time.time() - t0 < timeout:
        new = node_pid(log_fn(), node)
        if new is not None and new != old:
            time.sleep(3.0)
            return True
        time.sleep(0.5)
    return False
