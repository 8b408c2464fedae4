"""The simulated DISCO cell: Panda + table + objects + three RGB-D cameras (ROS-free)."""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from disco_core.geometry import make_transform, transform_points
from disco_core.robot_description import panda_description

from . import build
from .cameras import CAM_TO_OPTICAL, DEFAULT_CAMERAS, CameraConfig, depth_to_mm, noise_masks, realsense_noise
from .objects import ALL_FAMILIES, FAMILIES, PALETTE, make_object

TABLE_HEIGHT = 0.0
MAX_SETTLE_S = 10.0   # a reset runs settle_time of physics before it answers: keep it bounded


@dataclass
class SceneSpec:
    """What to put on the table.

    families: None = any (the first object is a graspable family: mug/bottle/hammer/fork, the
        rest of a clutter scene any family incl. distractors box/can), or a list of family
        names, one per object (len must equal num_objects) or a pool drawn from.
    num_objects: 1, or 2..4 for clutter.
    colors: None = drawn without repetition from the palette, or one colour name per object.
    region: (xmin, xmax, ymin, ymax) of object centres in panda_link0 (m).
    settle_time: s of physics after placement so poses are truly at rest (0..MAX_SETTLE_S).
    """
    families: list | None = None
    num_objects: int = 1
    colors: list | None = None
    region: tuple = (0.36, 0.70, -0.28, 0.28)
    settle_time: float = 0.3

    def validate(self) -> None:
        if not isinstance(self.num_objects, int) or not 1 <= self.num_objects <= 4:
            raise ValueError(f"num_objects: must be an int in 1..4, got {self.num_objects!r}")
        if self.families is not None:
            if isinstance(self.families, str):
                self.families = [self.families]
            if not isinstance(self.families, (list, tuple)):
                raise ValueError(f"families: must be a list of names, got {self.families!r}")
            bad = [f for f in self.families if f not in ALL_FAMILIES]
            if bad or not self.families:
                raise ValueError(f"families: unknown {bad or 'empty list'}; expected names from {ALL_FAMILIES}")
        if self.colors is not None:
            bad = [c for c in self.colors if c not in PALETTE]
            if bad or len(self.colors) != self.num_objects:
                raise ValueError(f"colors: need {self.num_objects} names from {tuple(PALETTE)}, got {self.colors!r}")
        try:
            x0, x1, y0, y1 = (float(v) for v in self.region)
        except (TypeError, ValueError):
            x0 = x1 = y0 = y1 = math.nan
        if not (math.isfinite(x0 + x1 + y0 + y1) and x0 <= x1 and y0 <= y1):
            raise ValueError(f"region: need finite (xmin, xmax, ymin, ymax) with min <= max, got {self.region!r}")
        t = self.settle_time
        if isinstance(t, bool) or not isinstance(t, (int, float)) or not 0 <= t <= MAX_SETTLE_S:
            raise ValueError(f"settle_time: must be a number of seconds in [0, {MAX_SETTLE_S:g}], got {t!r}")

    @classmethod
    def from_json(cls, text: str) -> "SceneSpec":
        """Parse the ResetScene.scene_spec string (JSON or YAML mapping); "" -> defaults."""
        if not text or not text.strip():
            return cls()
        try:
            d = json.loads(text)
        except json.JSONDecodeError:
            import yaml  # noqa: PLC0415

            try:
                d = yaml.safe_load(text)
            except yaml.YAMLError as exc:
                raise ValueError(f"scene_spec: neither JSON nor YAML: {exc}") from exc
        if not isinstance(d, dict):
            raise ValueError("scene_spec: must be a JSON/YAML mapping")
        unknown = set(d) - set(cls.__dataclass_fields__)
        if unknown:
            raise ValueError(f"scene_spec: unknown keys {sorted(unknown)}")
        s = cls(**d)
        s.validate()
        return s


@dataclass
class RGBDFrame:
    camera: str
    rgb: np.ndarray             # (H,W,3) uint8
    depth_mm: np.ndarray        # (H,W) uint16, 0 = invalid, aligned to rgb
    K: np.ndarray               # (3,3)
    T_base_optical: np.ndarray  # (4,4) pose of <camera>_color_optical_frame in panda_link0
    frame_id: str = ""


@dataclass
class GroundTruth:
    id: int
    family: str
    color: str
    mass: float
    T_base_obj: np.ndarray          # (4,4)
    part_points: dict               # part -> (K,3) surface samples in the base frame
    part_centroids: dict            # part -> (3,)
    part_names: tuple = field(default_factory=tuple)


def draw_objects(seed: int, spec: SceneSpec) -> list:
    """Draw the objects of a scene and their resting poses (no physics)."""
    spec.validate()
    rng = np.random.default_rng(seed)
    n = spec.num_objects
    if spec.families is None:
        fams = [str(rng.choice(FAMILIES))] + [str(rng.choice(ALL_FAMILIES)) for _ in range(n - 1)]
    elif len(spec.families) == n:
        fams = list(spec.families)
    else:
        fams = [str(rng.choice(spec.families)) for _ in range(n)]
    colors = list(spec.colors) if spec.colors else [str(c) for c in rng.choice(list(PALETTE), n, replace=False)]
    objs = [make_object(f, rng, i + 1, c) for i, (f, c) in enumerate(zip(fams, colors))]
    x0, x1, y0, y1 = spec.region
    # Non-overlap on an occupancy grid of the footprints (elongated hammers and forks pack far
    # better than with bounding circles); 2 cm clearance between objects.
    cell, margin = 0.005, 0.02
    gx0, gy0 = x0 - 0.35, y0 - 0.35
    occ = np.zeros((int((x1 - x0 + 0.7) / cell) + 1, int((y1 - y0 + 0.7) / cell) + 1), bool)
    r_cells = int(np.ceil(margin / cell))
    disk = np.add.outer(np.arange(-r_cells, r_cells + 1) ** 2, np.arange(-r_cells, r_cells + 1) ** 2) <= r_cells ** 2
    for o in sorted(objs, key=lambda o: -o.radius):
        fp = np.concatenate(list(o.surface_points(128, seed=o.id).values()))[:, :2]
        for _ in range(800):
            x, y, yaw = rng.uniform(x0, x1), rng.uniform(y0, y1), rng.uniform(-math.pi, math.pi)
            xy = fp @ build.rot_z(yaw)[:2, :2].T + (x, y)
            if xy[:, 0].min() < 0.12 or xy[:, 0].max() > 0.82 or np.abs(xy[:, 1]).max() > 0.42:
                continue   # stays on the table, clear of the robot base
            ij = np.unique(np.floor((xy - (gx0, gy0)) / cell).astype(int), axis=0)
            if not occ[ij[:, 0], ij[:, 1]].any():
                break
        else:
            raise RuntimeError(f"could not place {o.name} without overlap (seed {seed}); use fewer objects")
        for i, j in ij:   # mark the footprint dilated by the clearance
            occ[max(i - r_cells, 0):i + r_cells + 1, max(j - r_cells, 0):j + r_cells + 1] |= \
                disk[max(r_cells - i, 0):, max(r_cells - j, 0):][:occ.shape[0] - max(i - r_cells, 0),
                                                                 :occ.shape[1] - max(j - r_cells, 0)]
        o.pose = make_transform(build.rot_z(yaw), (x, y, TABLE_HEIGHT + 0.0005))
    return objs


def cell_spec(objects: list, cameras=DEFAULT_CAMERAS, timestep: float = 0.002) -> mujoco.MjSpec:
    spec = build.panda_spec(timestep)
    build.add_table(spec, height=TABLE_HEIGHT)
    build.add_lights(spec)
    for c in cameras:
        build.add_camera(spec, c.name, c.pos, c.target, c.fovy_deg)
    for o in objects:
        build.add_object(spec, o)
    spec.visual.global_.offwidth = max(c.width for c in cameras)
    spec.visual.global_.offheight = max(c.height for c in cameras)
    return spec


class SimScene:
    """A compiled cell. Attributes: model, data, objects (list[ObjectInstance]), cameras
    (dict name -> CameraConfig), table_height, seed, spec (SceneSpec)."""

    def __init__(self, objects: list, seed: int = 0, spec: SceneSpec | None = None,
                 cameras=DEFAULT_CAMERAS, timestep: float = 0.002):
        self.objects, self.seed, self.scene_spec = objects, seed, spec or SceneSpec()
        self.cameras = {c.name: c for c in cameras}
        self.table_height = TABLE_HEIGHT
        self.desc = panda_description()
        self.mjspec = cell_spec(objects, cameras, timestep)
        self.model = self.mjspec.compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.arm_qadr = np.array([m.jnt_qposadr[m.joint(j).id] for j in self.desc.arm_joints])
        self.arm_dadr = np.array([m.jnt_dofadr[m.joint(j).id] for j in self.desc.arm_joints])
        self.finger_qadr = np.array([m.jnt_qposadr[m.joint(j).id] for j in self.desc.finger_joints])
        self.arm_act = np.array([m.actuator(f"{j}_pos").id for j in self.desc.arm_joints])
        self.grip_act = m.actuator("gripper").id
        self.obj_body = {o.id: m.body(o.name).id for o in objects}
        self.geom_obj = np.full(m.ngeom, -1, np.int32)
        self.geom_part = {}
        for o in objects:
            for k in range(len(o.prims)):
                gid = m.geom(o.geom_name(k)).id
                self.geom_obj[gid] = o.id
                self.geom_part[gid] = (o.id, o.prims[k].part)
        self._points_obj = {o.id: o.surface_points(256, seed=o.id) for o in objects}
        self._renderers = {}
        self.rng = np.random.default_rng(seed + 7919)
        self.reset_robot()
        self.settle(self.scene_spec.settle_time)

    # ------------------------------------------------------------------ robot state
    def reset_robot(self, q=None, width: float = 0.08) -> None:
        q = np.asarray(self.desc.home if q is None else q, float)
        self.data.qpos[self.arm_qadr] = q
        self.data.qpos[self.finger_qadr] = width / 2
        self.data.qvel[:] = 0
        self.data.ctrl[self.arm_act] = q
        self.data.ctrl[self.grip_act] = width
        mujoco.mj_forward(self.model, self.data)

    def settle(self, seconds: float) -> None:
        n = int(round(seconds / self.model.opt.timestep))
        for _ in range(n):
            mujoco.mj_step(self.model, self.data)
        for o in self.objects:
            o.pose = self.object_pose(o.id)

    def step(self, n: int = 1) -> None:
        for _ in range(n):
            mujoco.mj_step(self.model, self.data)

    def arm_q(self) -> np.ndarray:
        return self.data.qpos[self.arm_qadr].copy()

    def arm_dq(self) -> np.ndarray:
        return self.data.qvel[self.arm_dadr].copy()

    def gripper_width(self) -> float:
        return float(self.data.qpos[self.finger_qadr].sum())

    def body_pose(self, name: str) -> np.ndarray:
        return self.body_id_pose(self.model.body(name).id)

    def body_id_pose(self, b: int) -> np.ndarray:
        """(4,4) T_world_body of body id `b` (world = panda_link0) in the current state."""
        return make_transform(self.data.xmat[b].reshape(3, 3), self.data.xpos[b])

    def tcp_pose(self) -> np.ndarray:
        return self.body_pose(self.desc.tcp_frame)

    def object_pose(self, obj_id: int) -> np.ndarray:
        return self.body_id_pose(self.obj_body[obj_id])

    def warnings(self) -> list:
        """Names of MuJoCo warnings raised since the last reset (e.g. mjWARN_BADQVEL)."""
        return [mujoco.mjtWarning(i).name for i in range(len(self.data.warning)) if self.data.warning[i].number > 0]

    # ------------------------------------------------------------------ cameras
    def camera_pose(self, camera: str) -> np.ndarray:
        """(4,4) T_base_optical of <camera>_color_optical_frame (z forward, x right, y down)."""
        c = self.model.camera(camera).id
        return make_transform(self.data.cam_xmat[c].reshape(3, 3) @ CAM_TO_OPTICAL, self.data.cam_xpos[c])

    def _renderer(self, camera: str):
        cfg = self._cam(camera)
        key = (cfg.height, cfg.width)
        if key not in self._renderers:
            self._renderers[key] = mujoco.Renderer(self.model, cfg.height, cfg.width)
        return self._renderers[key]

    def _cam(self, camera: str) -> CameraConfig:
        if camera not in self.cameras:
            raise ValueError(f"camera: unknown {camera!r}; expected one of {tuple(self.cameras)}")
        return self.cameras[camera]

    def render_rgb(self, camera: str, data=None) -> np.ndarray:
        r = self._renderer(camera)
        r.update_scene(self.data if data is None else data, camera=camera)
        return r.render().copy()

    def render_depth_m(self, camera: str, data=None) -> np.ndarray:
        """(H,W) float32 z-depth in metres along the optical axis (exact)."""
        r = self._renderer(camera)
        r.enable_depth_rendering()
        try:
            r.update_scene(self.data if data is None else data, camera=camera)
            return r.render().copy()
        finally:
            r.disable_depth_rendering()

    def render_segmentation(self, camera: str, geoms: bool = False, data=None) -> np.ndarray:
        """(H,W) int32 object id, -1 where no object (table, robot, background).
        geoms=True returns MuJoCo geom ids instead (-1 = background)."""
        r = self._renderer(camera)
        r.enable_segmentation_rendering()
        try:
            r.update_scene(self.data if data is None else data, camera=camera)
            s = r.render()
        finally:
            r.disable_segmentation_rendering()
        gid = np.where(s[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), s[..., 0], -1).astype(np.int32)
        if geoms:
            return gid
        out = np.full(gid.shape, -1, np.int32)
        ok = gid >= 0
        out[ok] = self.geom_obj[gid[ok]]
        return out

    def render_rgbd(self, camera: str, noise: bool = True, data=None, renders: dict | None = None) -> RGBDFrame:
        """One aligned RGB-D frame. data: an MjData of this model to render instead of
        self.data (e.g. a snapshot taken under a lock while physics runs in another thread).
        renders: a dict this call fills with the frame's noise-free renders and noise masks and
        reuses when it already holds them (only the depth noise is drawn again); the caller
        passes the same dict back only while the rendered state is unchanged."""
        cfg = self._cam(camera)
        if renders is None or renders.get("noise") != noise:
            renders = {} if renders is None else renders
            renders.clear()
            renders.update(noise=noise, rgb=self.render_rgb(camera, data), z=self.render_depth_m(camera, data))
            if noise:
                seg = self.render_segmentation(camera, geoms=True, data=data)
                # thin-part test per object (and robot / table as one surface each)
                surf = np.where(seg >= 0, self.geom_obj[np.maximum(seg, 0)], -1)
                body = self.model.geom_bodyid[np.maximum(seg, 0)]
                surf = np.where((seg >= 0) & (surf < 0) & (body > 0), 1000 + body, surf)  # robot links; table never thin
                renders["masks"] = noise_masks(renders["z"], surf)
        z = renders["z"]
        depth = realsense_noise(z, None, self.rng, masks=renders["masks"]) if noise else depth_to_mm(z)
        return RGBDFrame(camera, renders["rgb"], depth, cfg.K, self.camera_pose(camera), cfg.frame_id)

    # ------------------------------------------------------------------ ground truth
    def ground_truth(self) -> list:
        out = []
        for o in self.objects:
            T = self.object_pose(o.id)
            pts = {p: transform_points(T, v) for p, v in self._points_obj[o.id].items()}
            out.append(GroundTruth(o.id, o.family, o.color, o.mass, T, pts,
                                   {p: v.mean(0) for p, v in pts.items()}, o.part_names))
        return out

    def describe(self) -> list:
        """JSON-friendly summary of the objects (id, family, colour, mass, friction, params)."""
        return [dict(id=o.id, family=o.family, color=o.color, mass=round(o.mass, 4),
                     friction=round(o.friction, 3), parts=list(o.part_names),
                     params={k: round(v, 4) for k, v in o.params.items()}) for o in self.objects]

    def close(self) -> None:
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()


def make_scene(seed: int = 0, spec: SceneSpec | None = None, **kw) -> SimScene:
    """Build a reproducible scene: same seed + spec -> same objects, poses and noise stream."""
    spec = spec or SceneSpec()
    spec.validate()
    return SimScene(draw_objects(seed, spec), seed, spec, **kw)


__all__ = ["SceneSpec", "SimScene", "RGBDFrame", "GroundTruth", "make_scene", "draw_objects"]
