"""keyframe_reasoner node: instruction + snapshot -> target object and ordered 3D keyframes.

Serves ``~/reason`` (disco_msgs/srv/ReasonKeyframes). Backend by parameter ``backend``:
``offline`` (default; language rules + a small offline text embedder + cloud geometry, no network)
or ``openai`` (any OpenAI-compatible chat-completions endpoint with the paper's three prompts and
the three view images; ``openai.*`` parameters, API key from ``openai.api_key_env``). Both return
the same response: error_code/message, target, keyframes (TYPE_POSITION, all three axes
constrained), the key-step reasoning, a confidence and the backend name.
"""
from __future__ import annotations

import numpy as np

from disco_msgs.msg import ErrorCode, Keyframe
from disco_msgs.srv import ReasonKeyframes
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node

from disco_core.perception.views import CalibratedView
from disco_core.reasoning.types import ReasonError, SceneInput, SceneObject
from disco_ros import convert
from disco_ros import runtime as rt


def snapshot_to_scene(snap, box_min=None, box_max=None) -> SceneInput:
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
        try:
            K = convert.msg_to_intrinsics(v.camera_info)
        except Exception as e:
            raise ReasonError("INVALID_ARGUMENT", f"snapshot.views[{k}] ({v.name}).camera_info: {e}") from None
        T = convert.pose_to_matrix(v.camera_pose.pose)
        rgb = convert.msg_to_image(v.image) if v.image.width and v.image.height else None
        depth = convert.msg_to_image(v.depth) if v.depth.width and v.depth.height else None
        w, h = int(v.camera_info.width), int(v.camera_info.height)
        roi = (int(v.roi.x_offset), int(v.roi.y_offset), int(v.roi.width), int(v.roi.height))
        if roi[2] == 0 or roi[3] == 0:
            roi = None
        views[str(v.name)] = CalibratedView(str(v.name), K, T, w, h, roi, rgb, depth)
    kw = {}
    if box_min is not None:
        kw = dict(box_min=tuple(box_min), box_max=tuple(box_max))
    return SceneInput(objs, views, float(snap.table_height), **kw)


class KeyframeReasonerNode(Node):
    def __init__(self):
        super().__init__("keyframe_reasoner")
        # one reentrant group: callbacks may block on nested calls, and the
        # MultiThreadedExecutor of rt.spin runs the responses meanwhile
        self.group = ReentrantCallbackGroup()
        # read once at start: read-only for `ros2 param set`
        d = lambda name, value: rt.declare_read_only(self, name, value)  # noqa: E731
        d("backend", "offline")
        d("base_frame", "panda_link0")
        d("use_embedder", True)
        d("box_min", [0.20, -0.45, -0.03])
        d("box_max", [0.85, 0.45, 0.50])
        d("openai.base_url", "http://127.0.0.1:8000/v1")
        d("openai.model", "gpt-4o")
        d("openai.api_key_env", "OPENAI_API_KEY")
        d("openai.timeout", 60.0)
        d("openai.max_retries", 2)
        d("openai.backoff", 0.5)
        d("openai.coord_convention", "auto")
        d("openai.structured", "json_schema")
        d("openai.near_object_tol", 0.06)
        g = lambda n: self.get_parameter(n).value  # noqa: E731
        self.base_frame = g("base_frame")
        self.box = (list(g("box_min")), list(g("box_max")))
        backend = str(g("backend"))
        from disco_core.reasoning.offline import OfflineReasoner

        self.offline = OfflineReasoner(use_embedder=bool(g("use_embedder")))
        if backend == "offline":
            self.backend = self.offline
        elif backend == "openai":
            from disco_core.reasoning.openai_backend import OpenAIConfig, OpenAIReasoner

            cfg = OpenAIConfig(base_url=g("openai.base_url"), model=g("openai.model"),
                               api_key_env=g("openai.api_key_env"), timeout=float(g("openai.timeout")),
                               max_retries=int(g("openai.max_retries")), backoff=float(g("openai.backoff")),
                               coord_convention=g("openai.coord_convention"), structured=g("openai.structured"),
                               near_object_tol=float(g("openai.near_object_tol")))
            self.backend = OpenAIReasoner(cfg)
        else:
            raise ValueError(f"parameter backend: {backend!r} is not 'offline' or 'openai'")
        self.create_service(ReasonKeyframes, "~/reason", self.on_reason, callback_group=self.group)
        self.get_logger().info(f"keyframe_reasoner ready (backend {backend})")

    def on_reason(self, req, res):
        res.backend = self.backend.name
        try:
            if not str(req.instruction).strip():
                raise ReasonError("INVALID_ARGUMENT", "instruction is empty")
            scene = snapshot_to_scene(req.snapshot, *self.box)
            self.offline.label_objects(scene)  # category from geometry where capture left it empty
            r = self.backend.reason(str(req.instruction), scene, str(req.object_hint))
        except ReasonError as e:
            res.error_code = int(getattr(ErrorCode, e.code))
            res.message = e.message
            self.get_logger().warn(f"reason: {e.code}: {e.message}")
            return res
        except Exception as e:
            res.error_code = int(ErrorCode.INTERNAL_ERROR)
            res.message = f"reasoner failed: {type(e).__name__}: {e}"
            self.get_logger().error(res.message)
            return res
        res.error_code = int(getattr(ErrorCode, r.error_code))
        res.message = r.message
        res.reasoning = r.reasoning
        res.confidence = float(r.confidence)
        if r.raw_reply:
            self.get_logger().info(f"raw VLM reply: {r.raw_reply}")
        if not r.ok:
            self.get_logger().warn(f"reason {req.instruction!r}: {r.error_code}: {r.message}")
            return res
        for o in req.snapshot.objects.objects:
            if int(o.id) == int(r.target.id):
                res.target = o
                if not o.label:
                    res.target.label = r.target.label
                break
        stamp = self.get_clock().now().nanoseconds
        kfs = []
        for kf in r.keyframes:
            m = Keyframe(type=int(kf.type), part=kf.part, description=kf.description,
                         axis_mask=[bool(b) for b in kf.axis_mask])
            m.header = convert.make_header(self.base_frame, stamp)
            m.position = convert.array_to_point(np.asarray(kf.position, float))
            kfs.append(m)
        res.keyframes = kfs
        self.get_logger().info(f"reason {req.instruction!r}: {r.message}, keyframe "
                               f"{np.round(r.keyframes[0].position, 3).tolist()}")
        return res


def main(args=None):
    rt.spin_node(KeyframeReasonerNode, args)


if __name__ == "__main__":
    main()
