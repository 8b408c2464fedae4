"""capture node: N RGB-D cameras -> one consistent snapshot of the workspace.

Subscribes, per camera, to the realsense2_camera topics (colour, aligned depth, camera_info; names
from parameters, remappable) and to /tf_static + /tf for the optical frames; approximately
synchronises the 3N streams (``disco_core.perception.sync``); on ``~/capture`` back-projects and
fuses the synchronised frames in the base frame, downsamples, removes outliers, crops to the
workspace box, removes the table plane (RANSAC), clusters the objects and names their colours and
categories (``disco_core.perception``, ``disco_core.reasoning.categories``); publishes
``~/scene_cloud`` (PointCloud2) and ``~/objects`` (disco_msgs/ObjectArray) and answers with the
Snapshot (clouds, camera images and the paper's three calibrated views with their ROIs).
Missing or stale cameras, missing transforms, NaNs and empty clouds get error codes naming them.

Freshness heals itself (docs/faults.md): a clock that jumps back (the node clock, which follows
/clock with use_sim_time, or a stream's stamps) empties the synchroniser's buffers; frames stamped
more than ``max_future_stamp`` ahead of the node clock are dropped and counted; a message on
``scene_reset_topic`` (std_msgs/Header, stamp = the new scene's first time) makes every older frame
stale. A capture is never older than the last reset or clock jump: until fresh frames arrive it
answers STALE_CAMERA_DATA, and the next fresh frames serve again without a restart. A reset that
arrived but was not dispatched yet is taken before frames are chosen (``_take_pending_resets``),
so a Capture sent right after ResetScene answered never serves the previous scene.

The table plane is fitted once and reused while no camera pose changes (``PlaneCache``);
over-segmented parts of one object are fused before naming (``fuse_parts``, issue #13).

Trust (issue #25, docs/perception.md "Trust"): the cameras' extrinsics come from the cell's
calibration file (``calibration_file``), loaded at start-up; a /tf_static that disagrees with it is
ignored and logged once per source and frame pair; ``~/reload_calibration`` (std_srvs/Trigger)
re-reads the file and logs what changed. A scene reset stamped more than ``scene_reset_window``
ahead of the clock is ignored, and one far ahead of the frames' own stamps cannot hold them back.
The robot's own points (URDF collision geometry at /joint_states, padded) are removed before
segmentation (``disco_core.perception.self_filter``). Every numeric parameter has an rclpy range.
"""
from __future__ import annotations

import threading
import time
from collections import deque
from pathlib import Path

import numpy as np

from disco_msgs.msg import CameraView, ErrorCode, Object as ObjectMsg, ObjectArray, Snapshot
from disco_msgs.srv import Capture
from geometry_msgs.msg import PoseStamped, Vector3
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo, Image, JointState, PointCloud2, RegionOfInterest
from std_msgs.msg import Header
from std_srvs.srv import Trigger
from tf2_msgs.msg import TFMessage

from disco_core.perception.calibration import CalibrationError, describe_changes, disagreement, load_calibration
from disco_core.perception.fusion import PerceptionError, PlaneCache, SceneParams
from disco_core.perception.pipeline import VIEW_BOX, Frame, capture
from disco_core.perception.sync import ACCEPTED, DROPPED_FUTURE, ApproximateSync
from disco_core.text import log_safe
from disco_ros import convert
from disco_ros import runtime as rt


class CaptureError(Exception):
    def __init__(self, code: str, message: str):
        super().__init__(message)
        self.code, self.message = code, message


class TransformBuffer:
    """Static + dynamic transforms; lookup(parent, child) chains through the tree (numpy 4x4).

    A frame first received as static (/tf_static) stays static: a /tf message for it is refused,
    as tf2 treats a frame as static or dynamic, never both, so a stray or spoofed /tf cannot move
    a camera (and with it the whole cloud). Transforms that do not convert (zero quaternion, NaN)
    are dropped. Both are counted for the node's rate-limited warnings.

    Calibrated frames (``set_calibration``: the cell's calibration file) are static from the start
    and only the calibration moves them: a /tf_static for one that disagrees with it beyond
    tol_m / tol_rad (``disco_core.perception.calibration.disagreement``) is refused; one that agrees
    changes nothing (the calibration stays the value used)."""

    def __init__(self, tol_m: float = 0.005, tol_rad: float = 0.01):
        self._lock = threading.Lock()
        self._parent: dict[str, tuple[str, np.ndarray]] = {}
        self._static: set[str] = set()
        self.calibration: dict = {}
        self.tol_m, self.tol_rad = float(tol_m), float(tol_rad)

    def set_calibration(self, calibration: dict) -> None:
        """{child frame: CameraExtrinsics}: these frames come from the calibration only."""
        with self._lock:
            for child in self.calibration:
                self._parent.pop(child, None)
                self._static.discard(child)
            self.calibration = dict(calibration)
            for child, e in self.calibration.items():
                self._parent[child] = (e.parent, e.T.copy())
                self._static.add(child)

    def add(self, msg, static: bool = False) -> tuple[list[str], list[str], list[tuple[str, str, str]]]:
        """Store msg's transforms; returns (refused frames: dynamic updates of static frames,
        malformed frames, [(parent, child, why)] of /tf_static transforms that disagree with the
        calibration)."""
        refused, malformed, disagree = [], [], []
        with self._lock:
            for t in msg.transforms:
                child, parent = t.child_frame_id.lstrip("/"), t.header.frame_id.lstrip("/")
                if not static and child in self._static:
                    refused.append(child)
                    continue
                try:
                    T = convert.transform_to_matrix(t.transform)
                except convert.ConversionError:
                    malformed.append(child)
                    continue
                if not np.all(np.isfinite(T)):
                    malformed.append(child)
                    continue
                if child in self.calibration:
                    why = disagreement(self.calibration[child], parent, T, self.tol_m, self.tol_rad)
                    if why:
                        disagree.append((parent, child, why))
                    continue
                self._parent[child] = (parent, T)
                if static:
                    self._static.add(child)
        return refused, malformed, disagree

    def lookup(self, base: str, frame: str) -> np.ndarray | None:
        """T_base_frame or None if the chain does not reach ``base``."""
        with self._lock:
            T = np.eye(4)
            f = frame
            for _ in range(64):
                if f == base:
                    return T
                if f not in self._parent:
                    return None
                p, Tpf = self._parent[f]
                T = Tpf @ T
                f = p
        return None


_SCENE = SceneParams()
# all read once at start-up: read-only for `ros2 param set`
PARAMETERS = {
    "cameras": ["front", "left", "top"],
    "color_topic": "/{camera}/color/image_raw",
    "depth_topic": "/{camera}/aligned_depth_to_color/image_raw",
    "info_topic": "/{camera}/color/camera_info",
    "base_frame": "panda_link0",
    "sync_slop": 0.05,
    "max_age": 2.0,
    "age_from": "receipt",            # receipt | stamp
    "clock_jump_threshold": 1.0,      # s: a clock or stamp this far back empties the buffers
    "max_future_stamp": 1.0,          # s: frames stamped further ahead of the node clock are dropped (0: off)
    "scene_reset_topic": "/sim_bridge/scene_reset",   # std_msgs/Header; "" = none
    "scene_reset_window": 5.0,        # s: a reset stamped further ahead of the node clock is ignored
    "calibration_file": "",           # the cell's camera extrinsics (YAML); "" = trust /tf_static
    "calibration_tolerance": 0.005,   # m: a /tf_static this far from the calibration is ignored
    "calibration_rotation_tolerance": 0.01,   # rad: likewise for its rotation
    "self_filter": True,              # drop the points on the robot (/joint_states + URDF geometry)
    "self_filter_padding": 0.01,      # m around every link and the hand
    "joint_states_topic": "/joint_states",
    "depth_scale": 0.001,
    "stride": 2,
    "voxel_size": _SCENE.voxel_size,
    "box_min": list(_SCENE.box_min),
    "box_max": list(_SCENE.box_max),
    "view_box_min": list(VIEW_BOX[0]),
    "view_box_max": list(VIEW_BOX[1]),
    "outlier_neighbors": _SCENE.outlier_neighbors,
    "outlier_std": _SCENE.outlier_std,
    "plane_distance": _SCENE.plane_distance,
    "table_clearance": _SCENE.table_clearance,
    "cluster_eps": _SCENE.cluster_eps,
    "min_object_points": _SCENE.min_object_points,
    "plane_sample": _SCENE.plane_sample,
    "fuse_parts": _SCENE.fuse_parts,
    "fuse_gap": _SCENE.fuse_gap,
    "support_gap": _SCENE.support_gap,
    "label_objects": True,
}
# rclpy refuses a value outside these (params file, -p, any set) with a reason naming the parameter;
# the arrays (box_min ...) can have no range in rclpy and are checked by SceneParams' users
RANGES = {
    "sync_slop": (0.0, 1.0), "max_age": (0.0, 3600.0), "clock_jump_threshold": (0.001, 3600.0),
    "max_future_stamp": (0.0, 3600.0), "scene_reset_window": (0.0, 60.0),
    "calibration_tolerance": (0.0001, 0.1), "calibration_rotation_tolerance": (0.0001, 0.2),
    "self_filter_padding": (0.0, 0.05), "depth_scale": (1e-6, 1.0), "stride": (1, 16),
    "voxel_size": (0.0005, 0.05), "outlier_neighbors": (0, 256), "outlier_std": (0.1, 10.0),
    "plane_distance": (0.0005, 0.05), "table_clearance": (0.0, 0.05), "cluster_eps": (0.001, 0.1),
    "min_object_points": (1, 100000), "plane_sample": (0, 1000000), "fuse_gap": (0.0, 0.2),
    "support_gap": (0.0, 0.2),
}


def resolve_path(path: str) -> Path:
    """A parameter's file path: absolute, or relative to the working directory, else to the
    source tree's root (where config/ lives), else to the installed share directory (a colcon
    install); the source-tree path when none has it (the load error then names it)."""
    p = Path(path)
    if p.is_absolute() or p.exists():
        return p
    source = Path(__file__).resolve().parents[2] / p
    if source.exists():
        return source
    try:  # a colcon install on a ROS 2 machine
        from ament_index_python.packages import get_package_share_directory

        shared = Path(get_package_share_directory("disco_ros")) / p
        return shared if shared.exists() else source
    except Exception:  # noqa: BLE001 - ament_index missing or package not installed
        return source


def scene_params(p: dict) -> SceneParams:
    """The node's fusion and segmentation parameters -> disco_core's SceneParams."""
    return SceneParams(voxel_size=float(p["voxel_size"]), box_min=tuple(p["box_min"]), box_max=tuple(p["box_max"]),
                       outlier_neighbors=int(p["outlier_neighbors"]), outlier_std=float(p["outlier_std"]),
                       plane_distance=float(p["plane_distance"]), table_clearance=float(p["table_clearance"]),
                       cluster_eps=float(p["cluster_eps"]), min_object_points=int(p["min_object_points"]),
                       plane_sample=int(p["plane_sample"]), fuse_parts=bool(p["fuse_parts"]),
                       fuse_gap=float(p["fuse_gap"]), support_gap=float(p["support_gap"]))


class CaptureNode(Node):
    def __init__(self):
        super().__init__("capture")
        # one reentrant group: callbacks may block on nested calls, and the
        # MultiThreadedExecutor of rt.spin runs the responses meanwhile
        self.group = ReentrantCallbackGroup()
        p = rt.declare_parameters(self, PARAMETERS, read_only=True, ranges=RANGES)
        self.cameras = [str(c) for c in p["cameras"]]
        if not self.cameras:
            raise ValueError("parameter cameras: empty list")
        self.base_frame = p["base_frame"]
        self.max_age = float(p["max_age"])
        self.age_from = str(p["age_from"])
        if self.age_from not in ("receipt", "stamp"):
            raise ValueError(f"parameter age_from: {self.age_from!r} is not 'receipt' or 'stamp'")
        self.depth_scale = float(p["depth_scale"])
        self.stride = int(p["stride"])
        self.label = bool(p["label_objects"])
        self.params = scene_params(p)
        # the table plane of the last capture, reused while no camera pose changed (issue #14)
        self.plane_cache = PlaneCache()
        self.view_box = (tuple(p["view_box_min"]), tuple(p["view_box_max"]))
        streams = [f"{c}/{k}" for c in self.cameras for k in ("color", "depth", "info")]
        self.sync = ApproximateSync(streams, slop=float(p["sync_slop"]), queue_size=5,
                                    jump_threshold=float(p["clock_jump_threshold"]),
                                    max_future=float(p["max_future_stamp"]),
                                    max_reset_lead=float(p["scene_reset_window"]))
        self._lock = threading.Lock()
        self._seen: set[str] = set()     # streams that delivered at least once (NO_CAMERA_DATA vs STALE)
        self._resets_logged = 0
        self._setup_trust(p)
        self._subscribe(p)
        self.pub_cloud = self.create_publisher(PointCloud2, "~/scene_cloud", 1)
        self.pub_objects = self.create_publisher(ObjectArray, "~/objects", 1)
        self.create_service(Capture, "~/capture", self.on_capture, callback_group=self.group)
        self.create_service(Trigger, "~/reload_calibration", self.on_reload_calibration, callback_group=self.group)
        cal = f"calibration {self.calibration_file} ({len(self.tf.calibration)} frames)" if self.calibration_file \
            else "no calibration file: camera poses from /tf_static"
        self.get_logger().info(f"capture ready: cameras {self.cameras}, base {self.base_frame}, {cal}, "
                               f"self-filter {'on' if self.self_filter else 'off'}")

    def _setup_trust(self, p: dict) -> None:
        """What capture believes (docs/perception.md "Trust"): the calibration file for the
        cameras, the reset window, the robot self-filter."""
        self.reset_window = float(p["scene_reset_window"])
        self.tf = TransformBuffer(float(p["calibration_tolerance"]), float(p["calibration_rotation_tolerance"]))
        self.calibration_file = str(p["calibration_file"])
        self._spoofs_logged: set = set()   # (source, parent, child, why) already warned about
        if self.calibration_file:
            self.tf.set_calibration(load_calibration(resolve_path(self.calibration_file)))
        # recent /joint_states as (stamp s, {name: position}), newest last: the self-filter takes
        # the one nearest the frames' stamp (the arm may have moved since they were taken)
        self._joints: deque = deque(maxlen=256)
        self.self_filter = None
        if p["self_filter"]:
            from disco_core.perception.self_filter import RobotSelfFilter

            self.self_filter = RobotSelfFilter(padding=float(p["self_filter_padding"]))

    def _subscribe(self, p: dict) -> None:
        """The camera streams (sensor-data QoS), /tf_static + /tf, and the scene reset topic."""
        for c in self.cameras:
            for kind, typ, topic in (("color", Image, p["color_topic"]), ("depth", Image, p["depth_topic"]),
                                     ("info", CameraInfo, p["info_topic"])):
                self.create_subscription(typ, topic.format(camera=c), self._on_stream(f"{c}/{kind}"),
                                         qos_profile_sensor_data, callback_group=self.group)
        tf_static_qos = QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                                   reliability=ReliabilityPolicy.RELIABLE)
        self.create_subscription(TFMessage, "/tf_static", lambda m, info: self._on_tf(m, True, info), tf_static_qos,
                                 callback_group=self.group)
        if p["self_filter"]:
            self.create_subscription(JointState, str(p["joint_states_topic"]), self._on_joint_states,
                                     qos_profile_sensor_data, callback_group=self.group)
        self.create_subscription(TFMessage, "/tf", lambda m: self._on_tf(m, False), 100, callback_group=self.group)
        reset_topic = str(p["scene_reset_topic"])
        self._reset_sub = None
        if reset_topic:
            reset_qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                                   reliability=ReliabilityPolicy.RELIABLE)
            self._reset_sub = self.create_subscription(Header, reset_topic, self._on_scene_reset, reset_qos,
                                                       callback_group=self.group)

    def _now(self) -> float | None:
        """The node clock in seconds; None while use_sim_time has not received /clock yet (0)."""
        ns = self.get_clock().now().nanoseconds
        return ns * 1e-9 if ns > 0 else None

    def _log_resets(self) -> None:
        """Called with self._lock held: one info line per batch of buffer resets (rate-limited)."""
        if self.sync.resets != self._resets_logged:
            self._resets_logged = self.sync.resets
            self.get_logger().info(f"camera buffers reset ({self.sync.resets} so far): "
                                   f"{log_safe(self.sync.last_reset)}", throttle_duration_sec=1.0)

    def _on_stream(self, stream: str):
        def cb(msg):
            try:
                stamp = convert.ns_from_stamp(msg.header.stamp) * 1e-9
            except Exception as e:  # malformed header: drop with a log line
                self.get_logger().warn(f"{stream}: bad header: {log_safe(e)}", throttle_duration_sec=2.0)
                return
            now = self._now()
            with self._lock:
                status = self.sync.push(stream, stamp, (msg, time.monotonic()), now)
                if status == ACCEPTED:
                    self._seen.add(stream)
                self._log_resets()
                summary = self.sync.dropped_summary() if status != ACCEPTED else ""
            if status == DROPPED_FUTURE:
                self.get_logger().warn(f"{stream}: frame stamped {stamp:.3f} s is more than {self.sync.max_future:g} s "
                                       f"ahead of the clock ({now:.3f} s), dropped; {summary}",
                                       throttle_duration_sec=2.0)
            elif status != ACCEPTED:
                self.get_logger().warn(f"{stream}: frame stamped {stamp:.3f} s dropped ({status}); {summary}",
                                       throttle_duration_sec=2.0)
        return cb

    def _on_joint_states(self, msg) -> None:
        if len(msg.name) != len(msg.position):
            return
        try:
            stamp = convert.ns_from_stamp(msg.header.stamp) * 1e-9
        except Exception:
            return
        with self._lock:
            last = self._joints[-1][1] if self._joints else {}
            # arm and gripper may come in separate messages: each adds to the previous state
            self._joints.append((stamp, {**last, **dict(zip(msg.name, msg.position))}))

    def _joints_at(self, stamp: float) -> dict | None:
        """The joint state stamped nearest `stamp` (s), or None before any."""
        with self._lock:
            if not self._joints:
                return None
            return min(self._joints, key=lambda e: abs(e[0] - stamp))[1]

    def _on_tf(self, msg, static: bool, info=None) -> None:
        refused, malformed, disagree = self.tf.add(msg, static)
        if disagree:
            self._log_spoofs(disagree, info)
        if refused:
            self.get_logger().warning(f"/tf: ignored transforms of static frame(s) "
                                      f"{log_safe(', '.join(sorted(set(refused))), 200)} (they come from "
                                      f"/tf_static only)", throttle_duration_sec=5.0)
        if malformed:
            self.get_logger().warning(f"{'/tf_static' if static else '/tf'}: dropped malformed transform(s) of "
                                      f"{log_safe(', '.join(sorted(set(malformed))), 200)}", throttle_duration_sec=5.0)

    def _tf_static_sources(self, info) -> str:
        """Who published: the writer's gid where rmw gives it, else the nodes publishing /tf_static
        (rclpy's message info has no publisher id on Fast DDS)."""
        gid = info.get("publisher_gid") if isinstance(info, dict) else None
        if gid is not None:
            return "publisher " + bytes(gid["data"] if isinstance(gid, dict) else gid).hex()[:24]
        try:
            names = sorted({f"{i.node_namespace.rstrip('/')}/{i.node_name}"
                            for i in self.get_publishers_info_by_topic("/tf_static")})
        except Exception:  # graph query failed (shutdown): say so rather than guess
            names = []
        return "one of the publishers " + (log_safe(", ".join(names), 300) if names else "(unknown)")

    def _log_spoofs(self, disagree: list, info) -> None:
        """One warning per source, frame pair and disagreement: a /tf_static that disagrees with
        the calibration (a repeat of the same latched message is not logged again)."""
        source = self._tf_static_sources(info)
        for parent, child, why in disagree:
            key = (source, parent, child, why)
            if key in self._spoofs_logged:
                continue
            if len(self._spoofs_logged) > 1000:   # a storm of distinct spoofs: bounded memory, logs resume
                self._spoofs_logged.clear()
            self._spoofs_logged.add(key)
            self.get_logger().warning(f"/tf_static: ignored {log_safe(parent, 100)} -> {log_safe(child, 100)} from "
                                      f"{source}: {why} (the cell's calibration "
                                      f"{log_safe(self.calibration_file, 200)} is kept; a calibration change is a "
                                      f"restart or ~/reload_calibration)")

    def on_reload_calibration(self, req, res):
        """std_srvs/Trigger: read calibration_file again; the answer and a log line say what changed."""
        if not self.calibration_file:
            res.success, res.message = False, "no calibration_file: camera poses come from /tf_static"
            return res
        try:
            new = load_calibration(resolve_path(self.calibration_file))
        except CalibrationError as e:
            res.success, res.message = False, f"calibration not reloaded (the old one is kept): {e}"
            self.get_logger().error(res.message)
            return res
        changes = describe_changes(self.tf.calibration, new)
        self.tf.set_calibration(new)
        self.plane_cache = PlaneCache()
        self._spoofs_logged.clear()
        res.success = True
        res.message = f"calibration {self.calibration_file} reloaded: " + ("; ".join(changes) or "no change")
        self.get_logger().warning(res.message)
        return res

    def _on_scene_reset(self, msg) -> None:
        try:
            since = convert.ns_from_stamp(msg.stamp) * 1e-9
        except Exception:
            since = 0.0
        now = self._now()
        if since > 0 and now is not None and since > now + self.reset_window:
            self.get_logger().warning(f"scene reset stamped {since:.3f} s ignored: more than {self.reset_window:g} s "
                                      f"ahead of the clock ({now:.3f} s)", throttle_duration_sec=2.0)
            return
        if since > 0 and now is None:
            # no clock yet to judge the stamp by: empty the buffers without a floor, so a stamp
            # far in the future cannot hold every later frame back
            since = 0.0
        with self._lock:
            self.sync.reset(since if since > 0 else None,
                            reason=f"scene reset at {since:.3f} s" if since > 0 else "scene reset")
            self._log_resets()

    def _take_pending_resets(self) -> int:
        """Apply scene resets that reached this node but were not dispatched yet; returns how many.

        The simulator publishes the reset Header before it answers ResetScene, so by the time a
        client's Capture request (sent after that answer) is served, the Header has arrived, but
        the executor may run the request first (or concurrently): the capture would then serve
        the previous scene's frames. Taking the reset here, before choosing frames, makes the
        capture's stamps check see it; frames of the old scene are then refused (stamped before
        the reset) and the answer is STALE_CAMERA_DATA until the new scene's frames arrive."""
        sub, n = self._reset_sub, 0
        if sub is None:
            return 0
        for _ in range(8):   # depth 1: one is all there is; a bound against a storm of resets
            try:
                with sub.handle:
                    got = sub.handle.take_message(sub.msg_type, sub.raw)
            except Exception:  # handle gone (shutdown) or an rclpy without take_message
                return n
            if got is None:
                return n
            self._on_scene_reset(got[0])
            n += 1
        return n

    # ------------------------------------------------------------------ snapshot
    def frames(self, max_age: float):
        now_clock = self._now()
        with self._lock:
            if now_clock is not None:
                self.sync.observe_clock(now_clock)
            self._log_resets()
            missing = self.sync.missing()
            synced = self.sync.latest()
            seen = set(self._seen)
            summary = self.sync.dropped_summary()
        note = f" [{summary}]" if summary else ""
        if missing:
            cams = sorted({m.split("/")[0] for m in missing})
            if all(m in seen for m in missing):  # they did deliver, but nothing since the last reset
                raise CaptureError("STALE_CAMERA_DATA", f"no fresh frames from camera(s) {cams} since the buffers "
                                   f"were reset (streams {missing}){note}")
            raise CaptureError("NO_CAMERA_DATA", f"no data yet from camera(s) {cams} (streams {missing}){note}")
        if synced is None:
            raise CaptureError("STALE_CAMERA_DATA", f"camera streams are not synchronised within "
                               f"{self.sync.slop:.3f} s{note}")
        # age: header stamps against the node clock (use_sim_time follows /clock), or, by default,
        # the time since the frames arrived, which needs no shared clock between camera and node
        if self.age_from == "stamp":
            now = self.get_clock().now().nanoseconds * 1e-9
            ages = {s: now - t for s, t in synced.stamps.items()}
        else:
            now = time.monotonic()
            ages = {s: now - it[1] for s, it in synced.items.items()}
        age = max(ages.values())
        if max_age > 0 and age > max_age:
            old = [s for s, a in ages.items() if a > max_age]
            raise CaptureError("STALE_CAMERA_DATA", f"camera frames are {age:.2f} s old (max_age {max_age:.2f} s): "
                               f"{sorted(old)}{note}")
        frames, msgs = [], {}
        for c in self.cameras:
            msgs[c] = tuple(synced.items[f"{c}/{k}"][0] for k in ("color", "depth", "info"))
            frames.append(self._frame(c, *msgs[c], synced.stamps[f"{c}/color"]))
        return frames, msgs, synced, summary

    def _frame(self, c: str, cm, dm, im, stamp: float) -> Frame:
        """One camera's synchronised colour, depth and camera_info -> a perception Frame in the
        base frame (depth as uint16 mm); CaptureError naming the camera when they do not convert."""
        try:
            rgb = convert.msg_to_image(cm)
            depth = convert.msg_to_image(dm)
            K = convert.msg_to_intrinsics(im)
        except Exception as e:
            raise CaptureError("INVALID_ARGUMENT", f"camera {c}: {log_safe(e, 300)}") from None
        if cm.encoding == "bgr8":
            rgb = rgb[..., ::-1].copy()
        if rgb.ndim != 3 or depth.ndim != 2 or rgb.shape[:2] != depth.shape:
            raise CaptureError("INVALID_ARGUMENT", f"camera {c}: colour {rgb.shape} and depth {depth.shape} "
                               "are not aligned")
        if not np.all(np.isfinite(K)):
            raise CaptureError("NAN_IN_INPUT", f"camera {c}: camera_info.k has NaN/inf")
        if depth.dtype.kind == "f":
            if np.isnan(depth).all():
                raise CaptureError("NAN_IN_INPUT", f"camera {c}: depth image is all NaN")
            depth = np.nan_to_num(depth / self.depth_scale * 1e-3 if self.depth_scale != 1e-3 else depth * 1000.0)
            depth = np.clip(depth, 0, 65535).astype(np.uint16)
        frame = dm.header.frame_id.lstrip("/") or im.header.frame_id.lstrip("/") or f"{c}_color_optical_frame"
        T = self.tf.lookup(self.base_frame, frame)
        if T is None:
            raise CaptureError("NO_CAMERA_DATA", f"camera {c}: no transform {self.base_frame} -> "
                               f"{log_safe(frame, 100)} on /tf_static or /tf")
        return Frame(c, rgb[..., :3], depth, K, T, stamp)

    def on_capture(self, req, res):
        try:
            max_age = float(req.max_age) if req.max_age > 0 else self.max_age
            if not np.isfinite(max_age):
                raise CaptureError("INVALID_ARGUMENT", "max_age is not finite")
            self._take_pending_resets()
            frames, msgs, synced, summary = self.frames(max_age)
            body_filter, robot_note = self._body_filter(synced.stamp)
            summary = "; ".join(x for x in (summary, robot_note) if x)
            try:
                scene, views = capture(frames, self.params, self.stride, self.view_box, plane_cache=self.plane_cache,
                                       body_filter=body_filter)
            except PerceptionError as e:
                raise CaptureError(e.code, str(e)) from None
            snap = self.snapshot(scene, views, msgs, synced, bool(req.include_images))
            if not scene.objects:
                raise CaptureError("NO_OBJECTS", "no objects above the table in the workspace box")
        except CaptureError as e:
            res.error_code = int(getattr(ErrorCode, e.code))
            res.message = e.message
            self.get_logger().warn(f"capture: {e.code}: {log_safe(e.message, 500)}", throttle_duration_sec=1.0)
            return res
        except Exception as e:  # never crash the node on one bad capture
            res.error_code = int(ErrorCode.INTERNAL_ERROR)
            res.message = f"capture failed: {type(e).__name__}: {log_safe(e, 500)}"
            self.get_logger().error(res.message)
            return res
        self.pub_cloud.publish(snap.scene_cloud)
        self.pub_objects.publish(snap.objects)
        res.error_code = int(ErrorCode.SUCCESS)
        res.message = f"{len(snap.objects.objects)} object(s), {len(scene.points)} points, table z={scene.table_height:+.4f}"
        if summary:
            res.message += f" [{summary}]"
        res.snapshot = snap
        return res

    def _body_filter(self, stamp: float):
        """(the robot self-filter at the joint state of the frames' `stamp` or None, a note when
        it cannot run)."""
        if self.self_filter is None:
            return None, ""
        joints = self._joints_at(stamp)
        if joints is None:
            return None, "no /joint_states yet: the robot's own points are not filtered"
        try:
            self.self_filter.configuration(joints)
        except (KeyError, ValueError) as e:
            return None, f"robot not filtered: {log_safe(e, 200)}"
        return (lambda pts: self.self_filter.keep_mask(pts, joints)), ""

    def snapshot(self, scene, views, msgs, synced, include_images: bool):
        from disco_core.reasoning.categories import recognise

        stamp_ns = int(round(synced.stamp * 1e9))
        hdr = convert.make_header(self.base_frame, stamp_ns)
        cloud = convert.cloud_to_msg(scene.points, (np.clip(scene.colors, 0, 1) * 255).astype(np.uint8),
                                     self.base_frame, stamp_ns)
        objs = []
        for o in scene.objects:
            label = recognise(o.points, scene.table_height)[0] if self.label else ""
            m = ObjectMsg(id=int(o.id), label=label, color=o.color, num_points=int(len(o.points)))
            m.centroid = convert.array_to_point(o.centroid)
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = o.box_rotation, o.box_center
            m.box_pose = convert.matrix_to_pose(T)
            m.box_size = Vector3(x=float(o.box_size[0]), y=float(o.box_size[1]), z=float(o.box_size[2]))
            m.cloud = convert.cloud_to_msg(o.points, (np.clip(o.colors, 0, 1) * 255).astype(np.uint8),
                                           self.base_frame, stamp_ns)
            objs.append(m)
        arr = ObjectArray(objects=objs)
        arr.header = hdr
        vmsgs = []
        for name, v in views.items():
            cm, dm, im = msgs[name]
            cv = CameraView(name=name)
            if include_images:
                cv.image, cv.depth = cm, dm
            cv.camera_info = im
            ps = PoseStamped()
            ps.header = convert.make_header(self.base_frame, stamp_ns)
            ps.pose = convert.matrix_to_pose(v.T_base_optical)
            cv.camera_pose = ps
            x0, y0, w, h = v.roi
            cv.roi = RegionOfInterest(x_offset=int(x0), y_offset=int(y0), width=int(w), height=int(h), do_rectify=False)
            vmsgs.append(cv)
        snap = Snapshot(scene_cloud=cloud, objects=arr, views=vmsgs, table_height=float(scene.table_height))
        snap.header = hdr
        return snap


def main(args=None):
    rt.spin_node(CaptureNode, args)


if __name__ == "__main__":
    main()
