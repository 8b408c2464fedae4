"""grasp_sampler node: diffusion grasp sampling steered by keyframes (DISCO inpainting).

Serves ``~/sample_grasps`` (disco_msgs/srv/SampleGrasps): object cloud (base frame) + keyframes
-> GraspArray in the base frame, ranked by the model's score, each with its D_key. The model loads
once at start-up (``model_path``); ``torch_threads`` and ``device`` (cpu | cuda) are parameters.
Mode ``goaldiff`` (the paper's GoalDiff baseline, for comparisons) samples the goal-conditioned
model of ``goal_model_path`` with the first position keyframe as its goal.
Bad input never raises: empty / NaN / too-small clouds, frames other than the base frame and bad
keyframes answer with a disco_msgs/ErrorCode and a message naming the field. Every numeric
request field is range-checked (docs/faults.md): num_samples (1..max_num_samples after the
default), gamma (finite, 0..max_gamma; 0 = the per-type default), seed (any int64: < 0 random),
keyframe positions (finite), approach directions (TYPE_APPROACH: finite, unit; INVALID_ARGUMENT
naming keyframes[k].direction otherwise) and the cloud's claimed size (max_cloud_points). Malformed requests
get a rate-limited warning; user-controlled text reaches logs and messages through log_safe.
"""
from __future__ import annotations

import os
import threading
import time

import numpy as np

from disco_msgs.msg import ErrorCode, GraspArray, GraspCandidate
from disco_msgs.srv import SampleGrasps
from geometry_msgs.msg import PoseStamped
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node

from disco_core import inpainting as ip
from disco_core.text import log_safe
from disco_ros import convert
from disco_ros import runtime as rt


# read once at start-up (read-only for `ros2 param set`)
START_PARAMETERS = {
    "model_path": "",
    "goal_model_path": "",           # GoalDiff checkpoint for mode goaldiff ("" = mode goaldiff off)
    "device": "cpu",
    "torch_threads": 1,
    "min_points": 32,                # object clouds with fewer points are BAD_OBJECT_CLOUD
}
# a request's bounds, also read once at start-up: no process on the domain may loosen them
BOUND_PARAMETERS = {
    "max_num_samples": 512,
    "max_gamma": 1e6,                # request gamma above this is INVALID_ARGUMENT
    "max_cloud_points": 1_000_000,   # object_cloud width*height above this is BAD_OBJECT_CLOUD
}
# read per request: `ros2 param set` applies to the next one
REQUEST_PARAMETERS = {
    "base_frame": "panda_link0",
    "default_mode": "disco",
    "default_num_samples": 32,
    "bound": "excess",               # excess | nll
    "center": "sample",              # sample | mean (excess only)
    "gamma_position": ip.GAMMA_DEFAULTS["position"],
    "gamma_velocity": ip.GAMMA_DEFAULTS["velocity"],
    "gamma_joint": ip.GAMMA_DEFAULTS["joint"],
    "gamma_approach": ip.GAMMA_DEFAULTS["approach"],   # TYPE_APPROACH keyframes (approach axis dims)
    "sample_steps": 0,               # 0: all diffusion steps; < N: strided (DDIM-style)
    "noise_known": True,
    "table_height": 0.0,
    "table_clearance": 0.005,
    "use_table_constraint": True,
    "workspace": [0.25, 0.80, -0.40, 0.40, 0.0, 0.50],   # xmin xmax ymin ymax zmin zmax
    "use_workspace_constraint": False,
}
# every numeric parameter's range (rclpy refuses a set outside it: docs/runtime.md)
PARAMETER_RANGES = {
    "torch_threads": (1, 256),
    "min_points": (1, 1_000_000),
    "max_num_samples": (1, 4096),
    "max_gamma": (0.0, 1e12),
    "max_cloud_points": (1, 100_000_000),
    "default_num_samples": (1, 4096),
    "gamma_position": (0.0, 1e6),
    "gamma_velocity": (0.0, 1e6),
    "gamma_joint": (0.0, 1e6),
    "gamma_approach": (0.0, 1e6),
    "sample_steps": (0, 100_000),
    "table_height": (-1.0, 2.0),
    "table_clearance": (0.0, 0.2),
}


def default_model_path() -> str:
    here = os.path.dirname(os.path.abspath(__file__))
    for cand in (os.path.join(here, "..", "..", "models", "grasp_diffusion"),
                 os.path.join(os.getcwd(), "models", "grasp_diffusion")):
        if os.path.exists(os.path.join(cand, "model.pt")):
            return os.path.normpath(cand)
    return "models/grasp_diffusion"


def sample_options(p: dict) -> dict:
    """The request parameters -> GraspSampler.sample's keyword arguments besides the request's."""
    return dict(gamma_by_type={"position": float(p["gamma_position"]), "velocity": float(p["gamma_velocity"]),
                               "joint": float(p["gamma_joint"]), "approach": float(p["gamma_approach"])},
                bound=str(p["bound"]), center=str(p["center"]), steps=int(p["sample_steps"]) or None,
                noise_known=bool(p["noise_known"]),
                table_z=float(p["table_height"]) if bool(p["use_table_constraint"]) else None,
                clearance=float(p["table_clearance"]),
                workspace=np.asarray(p["workspace"], float).reshape(3, 2) if bool(p["use_workspace_constraint"])
                else None)


class GraspSamplerNode(Node):
    def __init__(self):
        super().__init__("grasp_sampler")
        # one reentrant group: callbacks may block on nested calls, and the
        # MultiThreadedExecutor of rt.spin runs the responses meanwhile
        self.group = ReentrantCallbackGroup()
        start = rt.declare_parameters(self, START_PARAMETERS, read_only=True, ranges=PARAMETER_RANGES)
        self.bounds = rt.declare_parameters(self, BOUND_PARAMETERS, read_only=True, ranges=PARAMETER_RANGES)
        rt.declare_parameters(self, REQUEST_PARAMETERS, ranges=PARAMETER_RANGES)
        from disco_core.grasps import sampler as gs   # torch: imported by the node, not its module

        self.gs = gs
        self.load_error = ""
        self.sampler, self.goal_sampler = self._load_models(start)
        self.lock = threading.Lock()
        self.create_service(SampleGrasps, "~/sample_grasps", self.on_sample, callback_group=self.group)
        self.get_logger().info("ready")

    def _load_models(self, start: dict):
        """(sampler or None, GoalDiff sampler or None) from the start-up parameters; a model that
        does not load is logged (and, for model_path, reported on every request), never raised."""
        import torch

        torch.set_num_threads(max(1, int(start["torch_threads"])))
        device = str(start["device"])
        if device.startswith("cuda") and not torch.cuda.is_available():
            self.get_logger().warning("device cuda requested but not available; using cpu")
            device = "cpu"
        options = dict(device=device, min_points=int(start["min_points"]))
        path = str(start["model_path"]) or default_model_path()
        sampler = goal_sampler = None
        try:
            sampler = self.gs.GraspSampler.load(path, **options)
            self.get_logger().info(f"loaded grasp model {path} on {device}")
        except Exception as e:  # reported on every request, never raised
            self.load_error = f"model_path: cannot load '{path}': {e}"
            self.get_logger().error(self.load_error)
        goal_path = str(start["goal_model_path"])
        if goal_path:
            try:
                goal_sampler = self.gs.GraspSampler.load(goal_path, **options)
                if goal_sampler.condition != "goal":
                    raise ValueError(f"its condition is {goal_sampler.condition!r}, not 'goal'")
            except Exception as e:
                goal_sampler = None
                self.get_logger().error(f"goal_model_path: cannot use '{goal_path}': {e}")
        return sampler, goal_sampler

    # ------------------------------------------------------------------------------------
    def _keyframes(self, req, base: str):
        out = []
        for k, kf in enumerate(req.keyframes):
            fid = kf.header.frame_id
            if fid and fid != base:
                raise self.gs.SamplerInputError(
                    "INVALID_KEYFRAME", f"keyframes[{k}].header.frame_id: '{log_safe(fid, 80)}', expected '{base}'")
            mask = [bool(v) for v in np.asarray(kf.axis_mask).tolist()]
            if len(mask) != 3:
                raise self.gs.SamplerInputError("INVALID_KEYFRAME", f"keyframes[{k}].axis_mask: need 3 entries")
            pos = np.array([kf.position.x, kf.position.y, kf.position.z], float)
            if int(kf.type) == ip.TYPE_APPROACH:      # a direction; its position is not used
                d = self.gs.validate_direction([kf.direction.x, kf.direction.y, kf.direction.z],
                                               f"keyframes[{k}].direction")
                out.append(self.gs.KeyframeSpec(pos, tuple(mask), int(kf.type), str(kf.part), direction=d))
                continue
            if not np.all(np.isfinite(pos)):
                raise self.gs.SamplerInputError("INVALID_KEYFRAME", f"keyframes[{k}].position: not finite "
                                                f"({pos.tolist()})")
            out.append(self.gs.KeyframeSpec(pos, tuple(mask), int(kf.type), str(kf.part)))
        return out

    def on_sample(self, req, res):
        t0 = time.perf_counter()
        try:
            with self.lock:
                self._sample(req, res)
            rt.guard_success(res, ErrorCode.MODEL_FAILURE, "sample_grasps")
        except Exception as e:  # never let a request crash the node
            res.error_code, res.message = ErrorCode.MODEL_FAILURE, f"sampling failed: {log_safe(repr(e), 300)}"
            self.get_logger().error(res.message, throttle_duration_sec=1.0)
        else:
            if res.error_code != ErrorCode.SUCCESS:
                self.get_logger().warn(f"sample_grasps: error {res.error_code}: {log_safe(res.message, 300)}",
                                       throttle_duration_sec=1.0)
        res.seconds = time.perf_counter() - t0
        return res

    def check_request(self, req, p: dict) -> tuple[str, int, float]:
        """Range checks of the request's scalar fields against the request parameters `p` ->
        (mode, num_samples, gamma); raises SamplerInputError(INVALID_ARGUMENT) naming the field."""
        err = self.gs.SamplerInputError
        mode = str(req.mode) or str(p["default_mode"])
        if mode not in self.gs.SAMPLING_MODES:
            raise err("INVALID_ARGUMENT", f"mode: '{log_safe(mode, 40)}' is not one of {list(self.gs.SAMPLING_MODES)}")
        if mode == self.gs.GOAL_MODE and self.goal_sampler is None:
            raise err("MODEL_FAILURE", f"mode: {mode} needs goal_model_path (a GoalDiff checkpoint); none is loaded")
        n = int(req.num_samples) or int(p["default_num_samples"])
        if n <= 0:
            raise err("INVALID_ARGUMENT", f"num_samples: {n} (default_num_samples {p['default_num_samples']}) "
                      "must be >= 1")
        if n > int(p["max_num_samples"]):
            raise err("INVALID_ARGUMENT", f"num_samples: {n} > max_num_samples {p['max_num_samples']}")
        gamma = float(req.gamma)
        if not np.isfinite(gamma):
            raise err("INVALID_ARGUMENT", f"gamma: not finite ({gamma})")
        if gamma < 0:
            raise err("INVALID_ARGUMENT", f"gamma: {gamma:g} is negative (0 = the per-keyframe-type default)")
        if gamma > float(p["max_gamma"]):
            raise err("INVALID_ARGUMENT", f"gamma: {gamma:g} > max_gamma {float(p['max_gamma']):g}")
        seed = int(req.seed)
        if not -2**63 <= seed < 2**63:   # the int64 field cannot carry more; in-process callers might
            raise err("INVALID_ARGUMENT", f"seed: {seed} is outside int64")
        return mode, n, gamma

    def _object_cloud(self, req, p: dict) -> np.ndarray:
        """The request's object cloud (K, 3); SamplerInputError(BAD_OBJECT_CLOUD) when it claims
        more than max_cloud_points or does not convert."""
        npts = int(req.object_cloud.width) * int(req.object_cloud.height)
        if npts > int(p["max_cloud_points"]):
            raise self.gs.SamplerInputError("BAD_OBJECT_CLOUD", f"object_cloud: width x height = {npts} points > "
                                            f"max_cloud_points {p['max_cloud_points']}")
        try:
            return convert.msg_to_cloud(req.object_cloud)
        except convert.ConversionError as e:
            raise self.gs.SamplerInputError("BAD_OBJECT_CLOUD", f"object_cloud: {log_safe(e, 300)}") from None

    def _sample(self, req, res):
        p = {**rt.parameter_values(self, REQUEST_PARAMETERS), **self.bounds}
        base = str(p["base_frame"])
        res.grasps = GraspArray()
        res.grasps.header.frame_id = base
        err = self.gs.SamplerInputError
        try:
            if self.sampler is None:
                raise err("MODEL_FAILURE", self.load_error)
            fid = req.object_cloud.header.frame_id
            if fid and fid != base:
                raise err("INVALID_ARGUMENT", f"object_cloud.header.frame_id: '{log_safe(fid, 80)}', expected '{base}'")
            mode, n, gamma = self.check_request(req, p)
            cloud = self._object_cloud(req, p)
            kfs = self._keyframes(req, base)
            goal, sampler, run_mode = {}, self.sampler, mode
            if mode == self.gs.GOAL_MODE:   # the baseline: its goal is the keyframe, nothing is inpainted
                goal, sampler, run_mode = dict(condition=self.gs.goal_from_keyframes(kfs)), self.goal_sampler, "none"
            out = sampler.sample(cloud, kfs, mode=run_mode, n=n, seed=int(req.seed),
                                 gamma=gamma if gamma > 0 else None, **goal, **sample_options(p))
        except err as e:
            res.error_code, res.message = getattr(ErrorCode, e.code, ErrorCode.INVALID_ARGUMENT), str(e)
            return
        res.grasps.header.stamp = req.object_cloud.header.stamp
        res.grasps.grasps = grasp_candidates(out, kfs, res.grasps.header)
        res.fallback_steps = int(out.fallback_steps)
        res.error_code = ErrorCode.SUCCESS
        res.message = f"{len(res.grasps.grasps)} grasps ({mode}, seed {out.stats['seed']})"


def grasp_candidates(out, keyframes, header) -> list:
    """A SampleResult (n grasps) -> n disco_msgs/GraspCandidate, their poses stamped `header`,
    each naming the part of the keyframe that steered it."""
    grasps = []
    for k in range(len(out.T)):
        ps = PoseStamped(pose=convert.matrix_to_pose(out.T[k]))
        ps.header.frame_id = header.frame_id
        ps.header.stamp = header.stamp
        j = int(out.keyframe_index[k])
        part = keyframes[j].part if j >= 0 else ""
        grasps.append(GraspCandidate(pose=ps, width=float(out.widths[k]), score=float(out.scores[k]),
                                     keyframe_deviation=float(out.dkey[k]), part=part))
    return grasps

def main(args=None):
    rt.spin_node(GraspSamplerNode, args)


if __name__ == "__main__":
    main()
