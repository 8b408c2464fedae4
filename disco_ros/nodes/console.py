"""console node: the operator console in the browser and the Foxglove live view of the cell.

Serves the console page on ``http_host:http_port`` (localhost by default; elsewhere every request
needs the token, disco_ros/console/access.py) and, unless ``foxglove_enabled`` is false, the
Foxglove WebSocket protocol on ``foxglove_host:foxglove_port``. Offers exactly the cell's own
services: the language goal (the console sends the LanguageGrasp action, for its per-stage
feedback; Foxglove calls the service) and ``/disco/stop``. Subscribes to /disco/status,
/disco/markers, /tf_static and the cameras' camera_info; the camera images and the Foxglove
topics only while a browser or a Foxglove client looks at them (raw CDR, never deserialised to be
forwarded). The logic lives in disco_ros/console/; docs/console.md.
"""
from __future__ import annotations

import threading
import time

import numpy as np

from disco_msgs.action import LanguageGrasp as LanguageGraspAction
from disco_msgs.msg import CellStatus, ErrorCode
from disco_msgs.srv import LanguageGrasp as LanguageGraspSrv
from rclpy.action import ActionClient
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import CameraInfo, Image
from std_srvs.srv import Trigger
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import MarkerArray

from disco_core.text import log_safe
from disco_ros import convert
from disco_ros import runtime as rt
from disco_ros.client import error_name
from disco_ros.console import access, views
from disco_ros.console.foxglove_bridge import FoxgloveBridge, ServiceSpec, parse_forward_specs
from disco_ros.console.http import ConsoleHTTPServer
from disco_ros.console.state import ConsoleState

RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)

FOXGLOVE_TOPICS = ("/{camera}/color/image_raw sensor_msgs/msg/Image 2.0", "/capture/scene_cloud sensor_msgs/msg/PointCloud2 1.0",
                   "/tf tf2_msgs/msg/TFMessage 10.0", "/tf_static tf2_msgs/msg/TFMessage 0",
                   "/joint_states sensor_msgs/msg/JointState 10.0", "/disco/markers visualization_msgs/msg/MarkerArray 5.0",
                   "/disco/status disco_msgs/msg/CellStatus 0")
# all read once at start (config/console.yaml says what each does)
PARAMETERS = {
    "http_enabled": True, "http_host": "127.0.0.1", "http_port": 8080, "token_env": "DISCO_CONSOLE_TOKEN",
    "token_file": "", "max_event_hz": 5.0, "jpeg_quality": 75,
    "foxglove_enabled": True, "foxglove_host": "127.0.0.1", "foxglove_allow_remote": False, "foxglove_port": 8765,
    "foxglove_backlog": 32, "foxglove_max_bytes": 4_000_000, "foxglove_topics": list(FOXGLOVE_TOPICS),
    "cameras": ["front", "left", "top"], "color_topic": "/{camera}/color/image_raw",
    "info_topic": "/{camera}/color/camera_info", "goal_action": "/disco/language_grasp",
    "goal_service": "/disco/language_grasp", "stop_service": "/disco/stop", "goal_timeout": 300.0, "goal_seed": -1,
    "markers_topic": "/disco/markers", "status_topic": "/disco/status", "tf_static_topic": "/tf_static",
    "base_frame": "panda_link0", "expected_nodes": ["capture", "keyframe_reasoner", "grasp_sampler", "executor",
                                                    "orchestrator"],
    "history_size": 10, "max_instruction_chars": 1000}


class ConsoleNode(Node):
    def __init__(self):
        super().__init__("console")
        self.group = ReentrantCallbackGroup()
        p = self.p = rt.declare_parameters(self, PARAMETERS, read_only=True)
        self.state = ConsoleState(error_name=error_name, history_size=p["history_size"])
        self.cams = {c: {"image": p["color_topic"].format(camera=c), "K": None, "frame": "", "size": (0, 0),
                         "raw": None, "seq": 0, "jpeg": (0, None)} for c in p["cameras"]}
        self.image_topics = {v["image"]: c for c, v in self.cams.items()}
        for c in self.cams:             # the page shows the cameras in this order
            self.state.set_camera(c, 0, 0, 0)
        self.tf = views.StaticFrames()
        self.scene = None
        self.lock = threading.Lock()
        self.viewer_count = 0
        self.fox_demand: dict = {}
        self.raw_subs: dict = {}
        self.latched: list = []          # the /tf_static messages seen, for Foxglove clients that join later
        self.resend_latched = False
        self.goal_client = ActionClient(self, LanguageGraspAction, p["goal_action"], callback_group=self.group)
        self.lg_client = self.create_client(LanguageGraspSrv, p["goal_service"], callback_group=self.group)
        self.stop_client = self.create_client(Trigger, p["stop_service"], callback_group=self.group)
        self.create_subscription(CellStatus, p["status_topic"], self.on_status, RELIABLE, callback_group=self.group)
        self.create_subscription(MarkerArray, p["markers_topic"], self.on_markers, RELIABLE, callback_group=self.group)
        self.create_subscription(TFMessage, p["tf_static_topic"], self.on_tf_static, LATCHED, callback_group=self.group)
        for c in self.cams:
            self.create_subscription(CameraInfo, p["info_topic"].format(camera=c), lambda m, c=c: self.on_info(c, m),
                                     qos_profile_sensor_data, callback_group=self.group)
        self.fox = self._start_foxglove() if p["foxglove_enabled"] else None
        self.http = self._start_http() if p["http_enabled"] else None
        # wall-clock timer: with use_sim_time a paused simulator would stop a ROS-time one
        self.create_timer(0.5, self.reconcile, callback_group=self.group, clock=Clock(clock_type=ClockType.STEADY_TIME))

    # ------------------------------------------------------------------ servers
    def _start_foxglove(self):
        p = self.p
        if not access.is_loopback(p["foxglove_host"]) and not p["foxglove_allow_remote"]:
            raise ValueError(f"foxglove_host '{p['foxglove_host']}' is not localhost and the Foxglove protocol has no "
                             f"token: set foxglove_allow_remote true to serve it anyway (docs/console.md)")
        specs = parse_forward_specs([s for s in p["foxglove_topics"] if s], p["cameras"])
        services = [ServiceSpec(p["goal_service"], "disco_msgs/srv/LanguageGrasp", self.fox_language_grasp),
                    ServiceSpec(p["stop_service"], "std_srvs/srv/Trigger", self.fox_stop)]
        try:
            fox = FoxgloveBridge(p["foxglove_host"], p["foxglove_port"], specs, services, p["foxglove_backlog"],
                                 p["foxglove_max_bytes"], on_demand=self.on_fox_demand)
        except RuntimeError as e:
            raise RuntimeError(f"foxglove_host:foxglove_port {p['foxglove_host']}:{p['foxglove_port']} cannot be "
                               f"served: {e} (foxglove_port 0 = any free port)") from None
        self.get_logger().info(f"Foxglove WebSocket server on ws://{p['foxglove_host']}:{fox.port} "
                               f"({len(specs)} channels, layout config/foxglove/cell.json)")
        return fox

    def _start_http(self):
        p = self.p
        policy = access.AccessPolicy(p["http_host"], access.load_token(p["token_env"], p["token_file"]))
        try:
            srv = ConsoleHTTPServer(p["http_host"], p["http_port"], self, policy, p["max_event_hz"],
                                    p["max_instruction_chars"], log=lambda t: self.get_logger().warning(t))
        except OSError as e:
            raise RuntimeError(f"http_host:http_port {p['http_host']}:{p['http_port']} cannot be served: {e} "
                               f"(another console or program listens there? http_port 0 = any free port)") from None
        srv.start()
        log = self.get_logger().error if policy.refuse_all else self.get_logger().info
        log(f"console on http://{p['http_host']}:{srv.server_address[1]}/ {policy.describe()}")
        return srv

    def destroy_node(self):
        for s in (self.http, self.fox):
            if s is not None:
                s.close()
        super().destroy_node()

    # ------------------------------------------------------------------ subscriptions
    def on_status(self, m):
        if m.state == "capture" and self.state.snapshot()["status"]["state"] != "capture":
            # a new goal: the last goal's markers would be drawn on the new scene until its own arrive
            self.scene = views.marker_scene([])
            self._update_overlays()
        self.state.set_status(m.state, m.instruction, m.error_code, m.message)

    def on_tf_static(self, m):
        self.tf.add(m.transforms)
        self._update_overlays()

    def on_info(self, cam, m):
        c = self.cams[cam]
        if c["K"] is None:
            c["K"], c["frame"], c["size"] = convert.msg_to_intrinsics(m), m.header.frame_id, (m.width, m.height)
            self._update_overlays()

    def on_markers(self, m):
        self.scene = views.marker_scene(m.markers)
        self._update_overlays()

    def _update_overlays(self):
        if self.scene is None:
            return
        out = {}
        for name, c in self.cams.items():
            T = self.tf.lookup(self.p["base_frame"], c["frame"]) if c["K"] is not None else None
            if T is not None:
                out[name] = views.project_scene(self.scene, c["K"], T, *c["size"])
        self.state.set_overlays(out)

    def on_raw(self, topic, data):
        if topic == self.p["tf_static_topic"]:
            with self.lock:
                self.latched = (self.latched + [bytes(data)])[-10:]
        if self.fox is not None:
            self.fox.forward(topic, data, time.time_ns())
        cam = self.image_topics.get(topic)
        if cam is not None and self.viewer_count > 0:
            c = self.cams[cam]
            with self.lock:
                c["raw"], c["seq"] = data, c["seq"] + 1
            self.state.set_camera(cam, c["seq"], *c["size"])

    # ------------------------------------------------------------------ demand (timer: subscribe / unsubscribe)
    def on_fox_demand(self, topic, n):
        with self.lock:
            # a client joining while the latched topic is subscribed already would never get it
            if topic == self.p["tf_static_topic"] and n > self.fox_demand.get(topic, 0) and topic in self.raw_subs:
                self.resend_latched = True
            self.fox_demand[topic] = n

    def viewers(self, delta):
        with self.lock:
            self.viewer_count = max(0, self.viewer_count + delta)

    def reconcile(self):
        """Subscribe to what a browser or a Foxglove client looks at now, drop what nobody does;
        and say which of the cell's nodes are missing."""
        with self.lock:
            wanted = {t for t, n in self.fox_demand.items() if n > 0}
            if self.viewer_count > 0:
                wanted |= set(self.image_topics)
        types = {s.topic: s.type for s in self.fox.specs.values()} if self.fox else {}
        for topic in wanted - set(self.raw_subs):
            typename = types.get(topic, "sensor_msgs/msg/Image")
            qos = LATCHED if topic == self.p["tf_static_topic"] else (
                RELIABLE if topic in (self.p["markers_topic"], self.p["status_topic"]) else qos_profile_sensor_data)
            self.raw_subs[topic] = self.create_subscription(rt.get_interface(typename), topic,
                                                            lambda d, t=topic: self.on_raw(t, d), qos, raw=True,
                                                            callback_group=self.group)
        for topic in set(self.raw_subs) - wanted:
            self.destroy_subscription(self.raw_subs.pop(topic))
        with self.lock:
            latched, self.resend_latched = (self.latched if self.resend_latched else []), False
        for data in latched:
            self.fox.forward(self.p["tf_static_topic"], data, time.time_ns())
        names = set(self.get_node_names())
        self.state.set_missing([n for n in self.p["expected_nodes"] if n and n not in names])

    # ------------------------------------------------------------------ the console's backend
    def camera_jpeg(self, name):
        import cv2

        c = self.cams.get(name)
        if c is None:
            return None
        with self.lock:
            raw, seq = c["raw"], c["seq"]
            if raw is None or c["jpeg"][0] == seq:
                return c["jpeg"][1]
        img = convert.msg_to_image(deserialize_message(raw, Image))
        if img.ndim == 3 and img.shape[2] >= 3:
            img = np.ascontiguousarray(img[:, :, 2::-1])           # rgb -> bgr for OpenCV
        ok, buf = cv2.imencode(".jpg", img, [int(cv2.IMWRITE_JPEG_QUALITY), int(self.p["jpeg_quality"])])
        with self.lock:
            c["jpeg"] = (seq, buf.tobytes() if ok else None)
            return c["jpeg"][1]

    def submit_goal(self, instruction, execute):
        if self.state.goal_running():
            return 409, {"error": "a goal from this console is still running: wait for it or press STOP"}
        if not self.goal_client.server_is_ready():
            return 503, {"error": f"the orchestrator's {self.p['goal_action']} action is not available"}
        gid = self.state.goal_started(instruction, execute)
        goal = LanguageGraspAction.Goal(instruction=instruction, execute=bool(execute), seed=int(self.p["goal_seed"]))
        self.get_logger().info(f"goal {gid}: '{log_safe(instruction, 120)}' execute={execute}")
        fut = self.goal_client.send_goal_async(
            goal, feedback_callback=lambda f: self.state.goal_feedback(gid, f.feedback.stage, f.feedback.detail,
                                                                         f.feedback.elapsed))
        fut.add_done_callback(lambda f: self._accepted(gid, f))
        return 202, {"accepted": True, "id": gid}

    def _accepted(self, gid, fut):
        handle = fut.result() if fut.exception() is None else None
        if handle is None or not handle.accepted:
            return self.state.goal_finished(gid, False, ErrorCode.INTERNAL_ERROR, "the orchestrator rejected the goal")

        def done(rf):
            if rf.exception() is not None:
                return self.state.goal_finished(gid, False, ErrorCode.INTERNAL_ERROR, f"no result: {rf.exception()!r}")
            r = rf.result().result
            self.state.goal_finished(gid, r.success, r.error_code, r.message)

        handle.get_result_async().add_done_callback(done)

    def stop(self):
        try:
            r = rt.call_service(self.stop_client, Trigger.Request(), timeout_sec=5.0)
            return {"success": bool(r.success), "message": r.message}
        except rt.RuntimeCallError as e:
            return {"success": False, "message": str(e)}

    # ------------------------------------------------------------------ Foxglove services (SDK threads)
    def fox_language_grasp(self, payload: bytes) -> bytes:
        req = deserialize_message(payload, LanguageGraspSrv.Request)
        self.get_logger().info(f"Foxglove goal: '{log_safe(req.instruction, 120)}' execute={req.execute}")
        res = rt.call_service(self.lg_client, req, timeout_sec=float(self.p["goal_timeout"]))
        return serialize_message(res)

    def fox_stop(self, payload: bytes) -> bytes:
        res = rt.call_service(self.stop_client, deserialize_message(payload, Trigger.Request), timeout_sec=5.0)
        return serialize_message(res)


def main(args=None):
    rt.spin_node(ConsoleNode, args)


if __name__ == "__main__":
    main()
