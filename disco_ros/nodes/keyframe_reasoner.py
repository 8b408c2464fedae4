"""keyframe_reasoner node: instruction + snapshot -> target object and ordered 3D keyframes.

Serves ``~/reason`` (disco_msgs/srv/ReasonKeyframes). Backend by parameter ``backend``:
``offline`` (default; language rules + a small offline text embedder + cloud geometry, no network)
or ``openai`` (any OpenAI-compatible chat-completions endpoint with the paper's three prompts and
the three view images; ``openai.*`` parameters, API key from ``openai.api_key_env``). Both return
the same response: error_code/message, target, keyframes (TYPE_POSITION, all three axes
constrained), the key-step reasoning, a confidence and the backend name.

Bounded input (docs/faults.md): instructions longer than ``max_instruction_chars`` and object
hints longer than ``max_object_hint_chars``, non-finite camera poses and images larger than
``max_image_pixels`` or whose data does not match width x height x channels are INVALID_ARGUMENT
naming the field; malformed requests get a rate-limited warning, and every user-controlled text
reaches the log through ``disco_core.text.log_safe``.
"""
from __future__ import annotations

import numpy as np

from disco_msgs.msg import ErrorCode, Keyframe
from disco_msgs.srv import ReasonKeyframes
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node

from disco_core.perception.views import CalibratedView
from disco_core.process_setup import configure_process
from disco_core.reasoning.types import ReasonError, SceneInput, SceneObject
from disco_core.text import log_safe
from disco_ros import convert
from disco_ros import runtime as rt


MAX_IMAGE_PIXELS = 4096 * 4096


def _image(msg, field: str, max_pixels: int):
    """sensor_msgs/Image -> array, None when absent (no width or height); INVALID_ARGUMENT naming
    ``field`` when it claims more than ``max_pixels`` pixels or its data does not match its size."""
    w, h = int(msg.width), int(msg.height)
    if not w or not h:
        return None
    if w * h > max_pixels:
        raise ReasonError("INVALID_ARGUMENT", f"{field}: {w} x {h} pixels is more than max_image_pixels "
                          f"{max_pixels}")
    try:
        return convert.msg_to_image(msg)
    except Exception as e:
        raise ReasonError("INVALID_ARGUMENT", f"{field}: {log_safe(e, 200)}") from None


def _pose(pose, field: str) -> np.ndarray:
    p = pose.position
    if not np.all(np.isfinite([p.x, p.y, p.z])):
        raise ReasonError("INVALID_ARGUMENT", f"{field}.position is not finite")
    try:
        return convert.pose_to_matrix(pose)
    except Exception as e:
        raise ReasonError("INVALID_ARGUMENT", f"{field}: {log_safe(e, 200)}") from None


def snapshot_to_scene(snap, box_min=None, box_max=None, max_image_pixels: int = MAX_IMAGE_PIXELS) -> SceneInput:
    """disco_msgs/Snapshot -> SceneInput. Raises ReasonError(NO_OBJECTS | NAN_IN_INPUT | INVALID_ARGUMENT)."""
    objs = []
    for k, o in enumerate(snap.objects.objects):
        try:
            pts, cols = convert.msg_to_cloud(o.cloud, with_colors=True)
        except Exception as e:
            raise ReasonError("INVALID_ARGUMENT", f"snapshot.objects[{k}].cloud: {e}") from None
        if len(pts) == 0:
            raise ReasonError("INVALID_ARGUMENT", f"snapshot.objects[{k}].cloud is empty")
        if not np.all(np.isfinite(pts)):
            raise ReasonError("NAN_IN_INPUT", f"snapshot.objects[{k}].cloud has NaN/inf points")
        objs.append(SceneObject(int(o.id), pts, np.asarray(cols, float) / 255.0, str(o.label), str(o.color)))
    if not objs:
        raise ReasonError("NO_OBJECTS", "snapshot.objects is empty: capture found nothing on the table")
    views = {}
    for k, v in enumerate(snap.views):
        f = f"snapshot.views[{k}] ({log_safe(v.name, 40)})"
        try:
            K = convert.msg_to_intrinsics(v.camera_info)
        except Exception as e:
            raise ReasonError("INVALID_ARGUMENT", f"{f}.camera_info: {log_safe(e, 200)}") from None
        w, h = int(v.camera_info.width), int(v.camera_info.height)
        if w * h > max_image_pixels:
            raise ReasonError("INVALID_ARGUMENT", f"{f}.camera_info: {w} x {h} pixels is more than "
                              f"max_image_pixels {max_image_pixels}")
        T = _pose(v.camera_pose.pose, f"{f}.camera_pose.pose")
        rgb = _image(v.image, f"{f}.image", max_image_pixels)
        depth = _image(v.depth, f"{f}.depth", max_image_pixels)
        if rgb is not None and (rgb.ndim != 3 or rgb.shape[2] < 3):
            raise ReasonError("INVALID_ARGUMENT", f"{f}.image: encoding {log_safe(v.image.encoding, 40)} is not "
                              "a colour image")
        roi = (int(v.roi.x_offset), int(v.roi.y_offset), int(v.roi.width), int(v.roi.height))
        if roi[2] == 0 or roi[3] == 0:
            roi = None
        try:
            views[str(v.name)] = CalibratedView(str(v.name), K, T, w, h, roi, rgb, depth)
        except ValueError as e:
            raise ReasonError("INVALID_ARGUMENT", f"{f}: {log_safe(e, 200)}") from None
    kw = {}
    if box_min is not None:
        kw = dict(box_min=tuple(box_min), box_max=tuple(box_max))
    return SceneInput(objs, views, float(snap.table_height), **kw)


# all read once at start-up: read-only for `ros2 param set`
PARAMETERS = {
    "backend": "offline",
    "base_frame": "panda_link0",
    "use_embedder": True,
    "box_min": [0.20, -0.45, -0.03],
    "box_max": [0.85, 0.45, 0.50],
    "openai.base_url": "http://127.0.0.1:8000/v1",
    "openai.model": "gpt-4o",
    "openai.api_key_env": "OPENAI_API_KEY",
    "max_instruction_chars": 1000,
    "max_object_hint_chars": 200,
    "max_image_pixels": MAX_IMAGE_PIXELS,
    "openai.timeout": 60.0,
    "openai.connect_timeout": 10.0,
    "openai.deadline": 55.0,
    "openai.max_reply_bytes": 4_000_000,
    "openai.max_retries": 2,
    "openai.backoff": 0.5,
    "openai.coord_convention": "auto",
    "openai.structured": "json_schema",
    "openai.near_object_tol": 0.06,
}
# every numeric parameter's range (rclpy refuses a value outside it, at start-up too: docs/runtime.md)
PARAMETER_RANGES = {
    "max_instruction_chars": (1, 100_000),
    "max_object_hint_chars": (0, 10_000),
    "max_image_pixels": (1, 2**28),
    "openai.timeout": (0.1, 600.0),
    "openai.connect_timeout": (0.1, 120.0),
    "openai.deadline": (-1.0, 600.0),        # <= 0: no bound on one reason call
    "openai.max_reply_bytes": (1, 2**30),
    "openai.max_retries": (0, 20),
    "openai.backoff": (0.0, 60.0),
    "openai.near_object_tol": (0.0, 1.0),
}


def openai_config(p: dict):
    """The node's ``openai.*`` parameters -> disco_core's OpenAIConfig."""
    from disco_core.reasoning.openai_backend import OpenAIConfig

    return OpenAIConfig(base_url=p["openai.base_url"], model=p["openai.model"], api_key_env=p["openai.api_key_env"],
                        timeout=float(p["openai.timeout"]), connect_timeout=float(p["openai.connect_timeout"]),
                        deadline=float(p["openai.deadline"]), max_reply_bytes=int(p["openai.max_reply_bytes"]),
                        max_retries=int(p["openai.max_retries"]), backoff=float(p["openai.backoff"]),
                        coord_convention=p["openai.coord_convention"], structured=p["openai.structured"],
                        near_object_tol=float(p["openai.near_object_tol"]))


class KeyframeReasonerNode(Node):
    def __init__(self):
        super().__init__("keyframe_reasoner")
        # one reentrant group: callbacks may block on nested calls, and the
        # MultiThreadedExecutor of rt.spin runs the responses meanwhile
        self.group = ReentrantCallbackGroup()
        p = rt.declare_parameters(self, PARAMETERS, read_only=True, ranges=PARAMETER_RANGES)
        self.base_frame = p["base_frame"]
        self.box = (list(p["box_min"]), list(p["box_max"]))
        self.max_instruction_chars = int(p["max_instruction_chars"])
        self.max_object_hint_chars = int(p["max_object_hint_chars"])
        self.max_image_pixels = int(p["max_image_pixels"])
        from disco_core.reasoning.offline import OfflineReasoner

        # the offline reasoner also names objects capture left unlabelled, whatever the backend
        self.offline = OfflineReasoner(use_embedder=bool(p["use_embedder"]))
        backend = str(p["backend"])
        if backend == "offline":
            self.backend = self.offline
        elif backend == "openai":
            from disco_core.reasoning.openai_backend import OpenAIReasoner

            self.backend = OpenAIReasoner(openai_config(p))
        else:
            raise ValueError(f"parameter backend: {backend!r} is not 'offline' or 'openai'")
        self.create_service(ReasonKeyframes, "~/reason", self.on_reason, callback_group=self.group)
        self.get_logger().info(f"keyframe_reasoner ready (backend {backend})")

    def check_request(self, req) -> None:
        """Bounds on the request's text; ReasonError(INVALID_ARGUMENT) naming the field."""
        instruction, hint = str(req.instruction), str(req.object_hint)
        if len(instruction) > self.max_instruction_chars:
            raise ReasonError("INVALID_ARGUMENT", f"instruction: {len(instruction)} characters, more than "
                              f"max_instruction_chars {self.max_instruction_chars}")
        if not instruction.strip():
            raise ReasonError("INVALID_ARGUMENT", "instruction is empty")
        if len(hint) > self.max_object_hint_chars:
            raise ReasonError("INVALID_ARGUMENT", f"object_hint: {len(hint)} characters, more than "
                              f"max_object_hint_chars {self.max_object_hint_chars}")

    def on_reason(self, req, res):
        res.backend = self.backend.name
        try:
            self.check_request(req)
            scene = snapshot_to_scene(req.snapshot, *self.box, max_image_pixels=self.max_image_pixels)
            self.offline.label_objects(scene)  # category from geometry where capture left it empty
            r = self.backend.reason(str(req.instruction), scene, str(req.object_hint))
        except ReasonError as e:
            res.error_code = int(getattr(ErrorCode, e.code))
            res.message = e.message
            self.get_logger().warn(f"reason: {e.code}: {log_safe(e.message, 300)}", throttle_duration_sec=1.0)
            return res
        except Exception as e:
            res.error_code = int(ErrorCode.INTERNAL_ERROR)
            res.message = f"reasoner failed: {type(e).__name__}: {log_safe(e, 300)}"
            self.get_logger().error(res.message, throttle_duration_sec=1.0)
            return res
        res.error_code = int(getattr(ErrorCode, r.error_code))
        res.message = r.message
        res.reasoning = r.reasoning
        res.confidence = float(r.confidence)
        res.excluded_ids = [int(i) for i in r.excluded]
        res.excluded_reasons = [str(why) for why in r.excluded.values()]
        if r.raw_reply:
            self.get_logger().info(f"raw VLM reply: {log_safe(r.raw_reply, 4000)}")
        if not r.ok:
            self.get_logger().warn(f"reason '{log_safe(req.instruction, 120)}': {r.error_code}: "
                                   f"{log_safe(r.message, 300)}", throttle_duration_sec=1.0)
            return res
        for o in req.snapshot.objects.objects:
            if int(o.id) == int(r.target.id):
                res.target = o
                if not o.label:
                    res.target.label = r.target.label
                break
        res.keyframes = keyframe_msgs(r.keyframes, self.base_frame, self.get_clock().now().nanoseconds)
        self.get_logger().info(f"reason '{log_safe(req.instruction, 120)}': {log_safe(r.message, 300)}, keyframe "
                               f"{np.round(r.keyframes[0].position, 3).tolist()}")
        return res


def keyframe_msgs(keyframes, frame_id: str, stamp_ns: int) -> list:
    """disco_core keyframes -> disco_msgs/Keyframe list in `frame_id`, stamped `stamp_ns`."""
    out = []
    for kf in keyframes:
        m = Keyframe(type=int(kf.type), part=kf.part, description=kf.description,
                     axis_mask=[bool(b) for b in kf.axis_mask])
        m.header = convert.make_header(frame_id, stamp_ns)
        m.position = convert.array_to_point(np.asarray(kf.position, float))
        if kf.direction is not None:
            m.direction.x, m.direction.y, m.direction.z = (float(v) for v in kf.direction)
        out.append(m)
    return out


def main(args=None):
    # One torch thread for the text embedder: one short sentence per goal gains nothing from more,
    # and on a 2-core cell more would compete with the grasp sampler. Set before torch is imported.
    configure_process(threads=1)
    rt.spin_node(KeyframeReasonerNode, args)


if __name__ == "__main__":
    main()
