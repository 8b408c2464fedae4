"""The console node's Foxglove WebSocket server, spoken to by a small protocol client
(``websockets``): it advertises the cell's topics as ROS 2 CDR channels with their ros2msg
schemas, a subscription to a camera and to the markers delivers those messages, and the language
goal is a protocol service call that reaches /disco/language_grasp and answers its response.

A fake cell in this process publishes the camera and the markers and serves the goal and stop.
"""
import json
import os
import struct
import sys
import threading

import pytest

sys.path.insert(0, os.path.dirname(__file__))
from conftest import NodeProcess  # noqa: E402
from _console_net import free_port  # noqa: E402
from _polling import wait_until  # noqa: E402

websockets_sync = pytest.importorskip("websockets.sync.client")
pytest.importorskip("foxglove")

PY = sys.executable
SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]


@pytest.fixture(scope="module")
def fake_cell():
    """Publishes /front/color/image_raw and /disco/markers at 10 Hz; serves /disco/language_grasp
    (NO_SUCH_OBJECT naming the instruction) and /disco/stop."""
    from disco_msgs.msg import ErrorCode
    from disco_msgs.srv import LanguageGrasp
    from rclpy.node import Node
    from rclpy.qos import qos_profile_sensor_data
    from std_srvs.srv import Trigger
    from visualization_msgs.msg import Marker, MarkerArray

    from disco_ros import convert
    from disco_ros import runtime as rt

    rt.init(args=[])
    node = Node("fake_cell")
    calls = []
    img = convert.image_to_msg(__import__("numpy").full((48, 64, 3), 90, "uint8"), "rgb8", "front_color_optical_frame")
    pub_img = node.create_publisher(type(img), "/front/color/image_raw", qos_profile_sensor_data)
    pub_mk = node.create_publisher(MarkerArray, "/disco/markers", 10)
    marker = Marker(ns="chosen", id=0, type=5, action=0)
    marker.header.frame_id = "panda_link0"

    def tick():
        pub_img.publish(img)
        pub_mk.publish(MarkerArray(markers=[marker]))

    def on_goal(req, res):
        calls.append(req.instruction)
        res.success, res.error_code = False, ErrorCode.NO_SUCH_OBJECT
        res.message = f"no such object: '{req.instruction}'"
        return res

    from geometry_msgs.msg import TransformStamped
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from tf2_msgs.msg import TFMessage

    static = node.create_publisher(TFMessage, "/tf_static", QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    cam_tf = TransformStamped(child_frame_id="front_color_optical_frame")
    cam_tf.header.frame_id, cam_tf.transform.rotation.w = "panda_link0", 1.0
    static.publish(TFMessage(transforms=[cam_tf]))
    node.create_timer(0.1, tick)
    node.create_service(LanguageGrasp, "/disco/language_grasp", on_goal)
    node.create_service(Trigger, "/disco/stop", lambda req, res: Trigger.Response(success=True, message="held"))
    rt.background_spin(node)
    yield calls
    node.destroy_node()
    rt.shutdown()


@pytest.fixture(scope="module")
def console(fake_cell):
    port = free_port()
    node = NodeProcess([PY, "-m", "disco_ros.nodes.console"],
                       ["--params-file", "config/console.yaml", "-p", f"foxglove_port:={port}",
                        "-p", "http_enabled:=false"], name="console")
    assert wait_until(lambda: "Foxglove WebSocket server on" in node.output(), 60), node.output()
    yield port, node
    node.proc.terminate()
    node.proc.wait(10)


class FoxgloveClient:
    """Just enough of the Foxglove WebSocket protocol: advertisements, subscribe, message data
    (opcode 1), service call request (2) / response (3)."""

    def __init__(self, port):
        self.ws = websockets_sync.connect(f"ws://127.0.0.1:{port}", subprotocols=SUBPROTOCOLS, max_size=None,
                                          open_timeout=10)
        self.channels, self.services, self.messages, self.responses, self.failures = {}, {}, [], {}, []
        self.subs = {}
        self._t = threading.Thread(target=self._read, daemon=True)
        self._t.start()

    def _read(self):
        try:
            for frame in self.ws:
                if isinstance(frame, str):
                    m = json.loads(frame)
                    if m.get("op") == "advertise":
                        self.channels.update({c["topic"]: c for c in m["channels"]})
                    elif m.get("op") == "advertiseServices":
                        self.services.update({s["name"]: s for s in m["services"]})
                    elif m.get("op") == "serviceCallFailure":
                        self.failures.append(m)
                elif frame[0] == 1:
                    sub, _t = struct.unpack_from("<IQ", frame, 1)
                    self.messages.append((self.subs[sub], bytes(frame[13:])))
                elif frame[0] == 3:
                    _sid, call, n = struct.unpack_from("<III", frame, 1)
                    self.responses[call] = (frame[13:13 + n].decode(), bytes(frame[13 + n:]))
        except Exception:  # noqa: BLE001 - closed
            pass

    def subscribe(self, topic, sub_id):
        self.subs[sub_id] = topic
        self.ws.send(json.dumps({"op": "subscribe",
                                 "subscriptions": [{"id": sub_id, "channelId": self.channels[topic]["id"]}]}))

    def call(self, name, call_id, payload):
        head = struct.pack("<III", self.services[name]["id"], call_id, 3) + b"cdr"
        self.ws.send(b"\x02" + head + payload)

    def close(self):
        self.ws.close()


def test_channels_carry_the_cell_topics_with_their_ros2_schemas(console):
    port, _ = console
    c = FoxgloveClient(port)
    try:
        want = {"/front/color/image_raw": "sensor_msgs/msg/Image", "/left/color/image_raw": "sensor_msgs/msg/Image",
                "/top/color/image_raw": "sensor_msgs/msg/Image", "/capture/scene_cloud": "sensor_msgs/msg/PointCloud2",
                "/tf": "tf2_msgs/msg/TFMessage", "/tf_static": "tf2_msgs/msg/TFMessage",
                "/joint_states": "sensor_msgs/msg/JointState", "/disco/markers": "visualization_msgs/msg/MarkerArray",
                "/disco/status": "disco_msgs/msg/CellStatus"}
        assert wait_until(lambda: set(want) <= set(c.channels), 10), c.channels.keys()
        for topic, typ in want.items():
            ch = c.channels[topic]
            assert (ch["schemaName"], ch["encoding"], ch["schemaEncoding"]) == (typ, "cdr", "ros2msg"), ch
        assert "uint32 height" in c.channels["/front/color/image_raw"]["schema"]
        assert "MSG: std_msgs/Header" in c.channels["/front/color/image_raw"]["schema"]
        assert "MSG: visualization_msgs/Marker" in c.channels["/disco/markers"]["schema"]
    finally:
        c.close()


def test_subscribed_camera_and_markers_arrive_as_cdr_messages(console):
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import Image
    from visualization_msgs.msg import MarkerArray

    port, _ = console
    c = FoxgloveClient(port)
    try:
        assert wait_until(lambda: "/disco/markers" in c.channels, 10)
        c.subscribe("/front/color/image_raw", 1)
        c.subscribe("/disco/markers", 2)
        got = lambda topic: [d for t, d in c.messages if t == topic]  # noqa: E731
        # the node subscribes to a topic once a client does (within its 0.5 s reconcile)
        assert wait_until(lambda: got("/front/color/image_raw") and got("/disco/markers"), 20), len(c.messages)
        im = deserialize_message(got("/front/color/image_raw")[0], Image)
        assert (im.width, im.height, im.encoding, im.header.frame_id) == (64, 48, "rgb8", "front_color_optical_frame")
        ma = deserialize_message(got("/disco/markers")[0], MarkerArray)
        assert [m.ns for m in ma.markers] == ["chosen"]
        # bounded: the camera channel forwards at most 2 Hz although it is published at 10 Hz
        n0 = len(got("/front/color/image_raw"))
        assert not wait_until(lambda: len(got("/front/color/image_raw")) > n0 + 4, 1.5)
    finally:
        c.close()


def test_language_goal_is_a_protocol_service_call(console, fake_cell):
    from disco_msgs.msg import ErrorCode
    from disco_msgs.srv import LanguageGrasp
    from rclpy.serialization import deserialize_message, serialize_message

    port, _ = console
    c = FoxgloveClient(port)
    try:
        assert wait_until(lambda: {"/disco/language_grasp", "/disco/stop"} <= set(c.services), 10), c.services
        svc = c.services["/disco/language_grasp"]
        assert svc["type"] == "disco_msgs/srv/LanguageGrasp"
        assert svc["request"]["schemaName"] == "disco_msgs/srv/LanguageGrasp_Request"
        assert "string instruction" in svc["request"]["schema"] and "MSG: disco_msgs/Object" in svc["response"]["schema"]
        req = LanguageGrasp.Request(instruction="grasp the banana", execute=True, seed=0)
        c.call("/disco/language_grasp", 7, serialize_message(req))
        assert wait_until(lambda: 7 in c.responses or c.failures, 30), c.failures
        encoding, payload = c.responses[7]
        res = deserialize_message(payload, LanguageGrasp.Response)
        assert encoding == "cdr" and res.error_code == ErrorCode.NO_SUCH_OBJECT, res
        assert "grasp the banana" in res.message
        assert fake_cell[-1] == "grasp the banana"
    finally:
        c.close()


def test_layout_shows_what_the_node_serves():
    """config/foxglove/cell.json: three cameras, a 3D panel with the cloud and the markers, the
    status and the two services, all named as the node advertises them."""
    import yaml

    from disco_ros.console.foxglove_bridge import parse_forward_specs

    root = os.path.join(os.path.dirname(__file__), "..")
    layout = json.load(open(os.path.join(root, "config", "foxglove", "cell.json")))
    p = yaml.safe_load(open(os.path.join(root, "config", "console.yaml")))["console"]["ros__parameters"]
    served = {s.topic for s in parse_forward_specs(p["foxglove_topics"], p["cameras"])}
    panels = layout["configById"]
    images = {c["imageMode"]["imageTopic"] for k, c in panels.items() if k.startswith("Image!")}
    assert images == {"/front/color/image_raw", "/left/color/image_raw", "/top/color/image_raw"}
    three_d = [c for k, c in panels.items() if k.startswith("3D!")][0]["topics"]
    assert {"/capture/scene_cloud", "/disco/markers"} <= set(three_d)
    used = images | set(three_d) | {c["topicPath"] for k, c in panels.items() if k.startswith("RawMessages!")}
    assert used <= served, used - served
    assert {c["serviceName"] for k, c in panels.items() if k.startswith("CallService!")} == \
        {p["goal_service"], p["stop_service"]}
    referenced = json.dumps(layout["layout"])
    assert all(k in referenced for k in panels), [k for k in panels if k not in referenced]


def test_a_client_joining_later_still_gets_the_latched_tf_static(console):
    """/tf_static is published once (transient local); the node's subscription to it gets it once,
    so a second Foxglove client is sent the kept copy when it subscribes."""
    from rclpy.serialization import deserialize_message
    from tf2_msgs.msg import TFMessage

    port, _ = console
    first, second = FoxgloveClient(port), FoxgloveClient(port)
    try:
        for c in (first, second):
            assert wait_until(lambda: "/tf_static" in c.channels, 10)
        got = lambda c: [d for t, d in c.messages if t == "/tf_static"]  # noqa: E731
        first.subscribe("/tf_static", 1)
        assert wait_until(lambda: got(first), 20), first.messages[:3]
        second.subscribe("/tf_static", 1)
        assert wait_until(lambda: got(second), 10), "the second client never got /tf_static"
        tf = deserialize_message(got(second)[0], TFMessage)
        assert tf.transforms[0].child_frame_id == "front_color_optical_frame"
    finally:
        first.close()
        second.close()
