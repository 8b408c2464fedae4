"""Free-floating Franka Hand grasp trials (ROS-free, no arm, no cameras): the grasp label oracle.

    from sim_bridge.trial import GraspTrialRunner, run_grasp_trial
    runner = GraspTrialRunner(obj)                 # compiles hand + obj + table once
    r = runner.run(T_base_tcp, width, seed=0)      # -> TrialResult
    rs = runner.run_many(T (N,4,4), widths (N,), seeds=None | (N,), progress=True)

A trial (sim time ~1.6 s, dt 2 ms, ~800 steps): the hand starts at the pre-grasp, backed off
`pregrasp_dist` (0.10 m) along the TCP z (approach) axis with the fingers open to
min(width + 0.01, 0.08); approaches along z; closes (70 N per finger, force-limited position
servo on the finger sum, fingers coupled); lifts 10 cm; shakes (vertical +-1.5 cm at 4 Hz, then
a twist of +-0.3 rad about the approach axis at 3 Hz, signs and phases drawn from the seed).

TrialResult.success = object still lifted >= 7 cm after the shake, moved with the hand during the
shake (< 3 cm relative drift), the approach did not touch the table or another object, in free
space the approach did not push the held object more than ``MAX_HOLD_PUSH``, and MuJoCo raised no
warning. Physical details are reported separately (held, lift_height, ...).

Two environments (``GraspTrialRunner(..., free_space=...)``):

- tabletop (default): the object rests on the table plane, as in the cell;
- free space (``free_space=True``): as in SE(3)-DiffusionFields' evaluator, which the paper's
  grasp-pose table uses, there is no table (grasps from below exist there); under the strict
  protocol the object is held in space at its pose (a weld to the world, gravity compensated)
  while the hand approaches and closes, then released under gravity when the fingers have closed,
  lifted and shaken, which is stricter than that evaluator (see the protocols below).
  The hold is a soft constraint and the hand's servo pushes with up to 300 N, so a hand that runs
  into the object on its way in shoves it aside (by up to 9 cm) and may then close on it anyway.
  An object held in space would have stopped the hand there, and the paper's evaluator places the
  hand at the grasp pose without an approach: a free-space trial whose approach moved the held
  object more than ``MAX_HOLD_PUSH`` is a failure (``pushed_held_object``).

Two protocols (``GraspTrialRunner(..., protocol=...)``, :data:`PROTOCOLS`):

- ``strict`` (default): the trial above: approach from the pre-grasp, the object under gravity
  once the fingers close, lift and shake, the success rule above;
- ``se3dif``: the grasp evaluator of SE(3)-DiffusionFields (robotgradient/grasp_diffusion,
  ``isaac_evaluation/grasp_sim``), which the paper's grasp-pose table used, in free space: the
  object's gravity is off for the whole trial (it floats where it is), the hand is placed at the
  grasp pose (no approach, so nothing can be pushed on the way in), closes, holds, and pulls up by
  ``SE3DIF_PULL``; success = the object is within ``SE3DIF_RADIUS`` (0.3 m) of the hand after the
  pull (and MuJoCo raised no warning). The evaluator counts 700 control steps (300 squeeze, 100
  hold, 300 lift towards z = 2 m from the object's 0.9 m); its physics step is set by its Isaac Gym
  wrapper, not read here, so the seconds are not claimed equal: ours keeps its order of phases in
  ~1.6 s of sim time (~800 steps of 2 ms: close 0.25 s, hold 0.12 s, a 1.1 m pull in 1.2 s, peak
  acceleration ~4.4 m/s^2). An object that is not held is left behind by the 1.1 m pull, so it
  ends > 0.3 m away whatever its offset from the hand. A grip too weak to hold against gravity
  passes ``se3dif`` and fails ``strict`` (test_sim_trial).

The hand is a 6-DoF chain (slide x, y, z; hinge x, y, z intrinsic) rooted at the TCP, so a grasp
pose is reached exactly by joint targets; the hand bodies are gravity-compensated like an arm.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import mujoco
import numpy as np

from disco_core.geometry import make_transform
from disco_core.robot_description import panda_description

from . import build
from .objects import ObjectInstance

DT = 0.002
PREGRASP_DIST = 0.10
LIFT = 0.10
# free space: how far the approach may move the held object (m) before it counts as the hand
# running into it (a clean grasp moves it < 2 mm: test_sim_trial)
MAX_HOLD_PUSH = 0.005
PROTOCOLS = ("strict", "se3dif")
SE3DIF_PULL = 1.1          # m the hand rises (the evaluator pulls from z 0.9 m to 2 m)
SE3DIF_RADIUS = 0.3        # m: success = object origin within this of the hand after the pull
T_SE3DIF_PULL = 1.2        # s of the pull (smooth: peak acceleration 5.77 * 1.1 / 1.2^2 = 4.4 m/s^2)


def approach_opening(width: float) -> float:
    """The finger opening (m) the hand approaches with for a grasp of ``width``: 1 cm wider, at
    most the hand's 8 cm (also what a screen of the approach must assume)."""
    return float(min(width + 0.01, 0.08))


# per-phase durations (s)
T_SETTLE, T_APPROACH, T_CLOSE, T_HOLD, T_LIFT, T_LIFT_HOLD, T_SHAKE_Z, T_SHAKE_R = (
    0.04, 0.25, 0.25, 0.12, 0.30, 0.08, 0.25, 0.33)
CONTROL_PERIOD = 0.01  # s between hand set-point updates and contact scans

# geom classes
_OTHER, _PALM, _LEFT, _RIGHT, _TABLE, _TARGET, _OBSTACLE = range(7)


@dataclass
class TrialResult:
    success: bool
    held: bool                       # physically held after lift and shake
    lift_height: float               # m, object rise at the end of the lift (before shake)
    final_height: float              # m, object rise at the end of the shake
    parts_touched: dict              # {"left": [parts], "right": [parts]} of the target
    approach_collision: bool         # hand touched the table or another object before closing
    collided_with: list              # names: "table" / "obj<id>:<family>"
    pregrasp_in_contact: bool        # hand already touching something at the pre-grasp pose
    pregrasp_penetration: float      # m, deepest overlap of the open hand with anything there
    approach_displacement: float     # m the target was pushed before the fingers closed
    pushed_held_object: bool         # free space: the approach moved the held target > MAX_HOLD_PUSH
    width_closed: float              # m, finger opening when the lift starts
    warnings: list = field(default_factory=list)   # MuJoCo mjtWarning names raised
    wall_time: float = 0.0           # s
    sim_time: float = 0.0            # s


def warning_names(d: mujoco.MjData) -> list:
    """Names of the MuJoCo warnings (mjtWarning) raised since the last reset of `d`."""
    return [mujoco.mjtWarning(i).name for i in range(len(d.warning)) if d.warning[i].number > 0]


def _smooth(s):
    s = np.clip(s, 0.0, 1.0)
    return s * s * s * (10 - 15 * s + 6 * s * s)


def euler_xyz(R) -> np.ndarray:
    """Intrinsic x-y-z Euler angles (a, b, c) with R = Rx(a) Ry(b) Rz(c)."""
    b = math.asin(max(-1.0, min(1.0, R[0, 2])))
    if abs(R[0, 2]) < 1 - 1e-9:
        a = math.atan2(-R[1, 2], R[2, 2])
        c = math.atan2(-R[0, 1], R[0, 0])
    else:  # gimbal lock: put everything on a
        c = 0.0
        a = math.atan2(R[2, 1], R[1, 1])
    return np.array([a, b, c])


HOLD_WELD = "hold_target"   # free space: the equality that holds the target until the fingers close


def hand_spec(objects: list, table_height: float | None = 0.0, timestep: float = DT,
              hold: str | None = None) -> mujoco.MjSpec:
    """The trial model: the floating hand, the objects at their poses, the table plane at
    ``table_height`` (None: no table) and, with ``hold`` = an object body name, a weld
    (HOLD_WELD) of that body to the world at its pose."""
    d = panda_description()
    spec = mujoco.MjSpec()
    spec.modelname = "disco_hand_trial"
    build.set_options(spec, timestep)
    mesh = spec.add_mesh()
    mesh.name = "hand"
    mesh.file = f"{d.mesh_dir}/collision/hand.stl"
    if table_height is not None:
        t = spec.worldbody.add_geom()
        t.name = "table"
        t.type = mujoco.mjtGeom.mjGEOM_PLANE
        t.size = [0, 0, 1]
        t.pos = [0, 0, table_height]
        t.friction = [0.5, 0.005, 0.0001]
    root = spec.worldbody.add_body()
    root.name = "hand_root"
    root.mass = 0.01
    root.inertia = [1e-5, 1e-5, 1e-5]
    root.explicitinertial = True
    root.gravcomp = 1.0
    names = ["x", "y", "z", "rx", "ry", "rz"]
    axes = np.eye(3).tolist() * 2
    for i, (n, ax) in enumerate(zip(names, axes)):
        j = root.add_joint()
        j.name = f"hand_{n}"
        j.type = mujoco.mjtJoint.mjJNT_SLIDE if i < 3 else mujoco.mjtJoint.mjJNT_HINGE
        j.axis = ax
        j.armature = 0.5 if i < 3 else 0.02
        a = spec.add_actuator()
        a.name = f"hand_{n}"
        a.target = j.name
        a.trntype = mujoco.mjtTrn.mjTRN_JOINT
        a.set_to_position(kp=20000.0 if i < 3 else 600.0, dampratio=1.0)
        a.forcerange = [-300.0, 300.0] if i < 3 else [-40.0, 40.0]
        a.forcelimited = True
    hand = root.add_body()
    hand.name = "panda_hand"
    hand.pos = [0, 0, -d.tcp_offset]
    hand.gravcomp = 1.0
    g = hand.add_geom()
    g.name = "hand:palm"
    g.type = mujoco.mjtGeom.mjGEOM_MESH
    g.meshname = "hand"
    g.mass = 0.73
    g.rgba = [0.9, 0.9, 0.9, 1]
    boxes = build.finger_boxes()
    for side, sgn, jname, lname in ((0, 1.0, d.finger_joints[0], d.finger_links[0]),
                                    (1, -1.0, d.finger_joints[1], d.finger_links[1])):
        f = hand.add_body()
        f.name = lname
        f.pos = [0, 0, 0.0584]
        f.gravcomp = 1.0
        j = f.add_joint()
        j.name = jname
        j.type = mujoco.mjtJoint.mjJNT_SLIDE
        j.axis = [0, sgn, 0]
        j.range = [0.0, 0.04]
        j.damping = [0.3, 0.0, 0.0]
        j.armature = 0.01
        for k, (size, xyz, rpy) in enumerate(boxes):
            bg = f.add_geom()
            bg.name = f"{lname}:{k}"
            bg.type = mujoco.mjtGeom.mjGEOM_BOX
            bg.size = [s / 2 for s in size]
            bg.pos = [xyz[0], sgn * xyz[1], xyz[2]]
            bg.quat = build.mat2quat(_rpy(sgn * rpy[0], rpy[1], rpy[2]))
            bg.mass = 0.015 / len(boxes)
            bg.rgba = [0.2, 0.2, 0.2, 1]
        build._finger_geoms(f)
    ex = spec.add_exclude()
    ex.bodyname1, ex.bodyname2 = d.finger_links
    build._finger_setup(spec, *d.finger_joints)
    for o in objects:
        build.add_object(spec, o)
    if hold is not None:
        # relpose left at its default: the weld keeps the body where the model puts it (qpos0),
        # which add_object sets to the object's pose; stiff, so the approaching hand cannot push it
        w = spec.add_equality()
        w.name = HOLD_WELD
        w.type = mujoco.mjtEq.mjEQ_WELD
        w.objtype = mujoco.mjtObj.mjOBJ_BODY
        w.name1 = hold
        w.solref = [0.004, 1.0]
    return spec


def _checked_pose(T_base_tcp, width: float) -> np.ndarray:
    """T_base_tcp as a (4, 4) float array; ValueError naming the field if it or width is bad."""
    T = np.asarray(T_base_tcp, float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise ValueError("T_base_tcp: must be a finite (4,4) matrix")
    R = T[:3, :3]
    if np.abs(R.T @ R - np.eye(3)).max() > 1e-4 or np.linalg.det(R) < 0:
        raise ValueError("T_base_tcp: rotation block is not a proper rotation")
    if not np.isfinite(width) or width < 0:
        raise ValueError(f"width: must be >= 0, got {width}")
    return T


def _rpy(r, p, y):
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


class GraspTrialRunner:
    """Compiled hand + objects + table; reused for any number of trials on the same objects.

    objects: one ObjectInstance, or a list (the target plus obstacles); target_id picks the
    target (default: the first object). Object poses come from each obj.pose (resting pose).
    free_space: no table; the target is held at its pose until the fingers have closed, then
    released under gravity (see the module docstring).
    protocol: "strict" (approach, gravity, lift, shake) or "se3dif" (SE(3)-DiffusionFields'
    evaluator: gravity off, placed at the grasp, close, pull; free space only).
    """

    def __init__(self, objects, target_id: int | None = None, table_height: float = 0.0,
                 timestep: float = DT, pregrasp_dist: float = PREGRASP_DIST, free_space: bool = False,
                 protocol: str = "strict"):
        if isinstance(objects, ObjectInstance):
            objects = [objects]
        self.objects = list(objects)
        if not self.objects:
            raise ValueError("objects: need at least one object")
        self.target = next((o for o in self.objects if o.id == target_id), None) if target_id is not None else self.objects[0]
        if self.target is None:
            raise ValueError(f"target_id: {target_id} is not among object ids {[o.id for o in self.objects]}")
        if protocol not in PROTOCOLS:
            raise ValueError(f"protocol: unknown {protocol!r}; choose from {PROTOCOLS}")
        if protocol == "se3dif" and not free_space:
            raise ValueError("protocol: se3dif is a free-space protocol (the evaluator's object floats); "
                             "use free_space=True")
        self.protocol = protocol
        self.table_height = table_height
        self.pregrasp_dist = pregrasp_dist
        self.free_space = bool(free_space)
        self.model = hand_spec(self.objects, None if free_space else table_height, timestep,
                               hold=self.target.name if free_space else None).compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.hand_q = np.array([m.jnt_qposadr[m.joint(f"hand_{n}").id] for n in ("x", "y", "z", "rx", "ry", "rz")])
        self.hand_act = np.array([m.actuator(f"hand_{n}").id for n in ("x", "y", "z", "rx", "ry", "rz")])
        self.grip_act = m.actuator("gripper").id
        d = panda_description()
        self.finger_q = np.array([m.jnt_qposadr[m.joint(j).id] for j in d.finger_joints])
        self.cls = np.zeros(m.ngeom, np.int32)
        self.geom_part = np.array([""] * m.ngeom, dtype=object)
        self.geom_owner = np.array([""] * m.ngeom, dtype=object)
        left, right = (m.body(n).id for n in d.finger_links)
        for g in range(m.ngeom):
            b = m.geom_bodyid[g]
            name = m.geom(g).name
            if name == "table":
                self.cls[g], self.geom_owner[g] = _TABLE, "table"
            elif b == left:
                self.cls[g] = _LEFT
            elif b == right:
                self.cls[g] = _RIGHT
            elif name == "hand:palm":
                self.cls[g] = _PALM
        for o in self.objects:
            for k in range(len(o.prims)):
                g = m.geom(o.geom_name(k)).id
                self.cls[g] = _TARGET if o is self.target else _OBSTACLE
                self.geom_part[g] = o.prims[k].part
                self.geom_owner[g] = o.name
        self._is_hand = np.isin(self.cls, (_PALM, _LEFT, _RIGHT))
        self._is_env = np.isin(self.cls, (_TABLE, _OBSTACLE))
        self._is_target = self.cls == _TARGET
        self._side = np.array([{_LEFT: "left", _RIGHT: "right"}.get(c, "") for c in self.cls], dtype=object)
        self.obj_qadr = {o.id: m.jnt_qposadr[m.joint(o.name + ":free").id] for o in self.objects}
        self.target_body = m.body(self.target.name).id
        self.hand_body = m.body("panda_hand").id
        self.dt = m.opt.timestep
        self.chunk = max(1, int(round(CONTROL_PERIOD / self.dt)))
        self.hold_eq = m.equality(HOLD_WELD).id if free_space else None

    @classmethod
    def from_scene(cls, scene, target_id: int, obstacles: bool = True, **kw) -> "GraspTrialRunner":
        """Runner for one object of a SimScene at its current pose (the others as obstacles)."""
        import copy  # noqa: PLC0415

        objs = []
        for o in scene.objects:
            if o.id == target_id or obstacles:
                c = copy.deepcopy(o)
                c.pose = scene.object_pose(o.id)
                objs.append(c)
        return cls(objs, target_id=target_id, table_height=scene.table_height, **kw)

    # --------------------------------------------------------------------------------------
    def _set_hand(self, p, euler):
        self.data.ctrl[self.hand_act[:3]] = p
        self.data.ctrl[self.hand_act[3:]] = euler

    def run(self, T_base_tcp, width: float, seed: int = 0, early_exit: bool = True) -> TrialResult:
        """One trial. T_base_tcp (4,4) grasp pose of panda_hand_tcp; width (m) grasp opening.
        early_exit: skip the shake when the object did not rise 3 cm in the lift (it cannot end
        up held; final_height is then the lift height)."""
        t0 = time.perf_counter()
        T = _checked_pose(T_base_tcp, width)
        if self.protocol == "se3dif":
            return self._run_se3dif(T, float(width), t0)
        rng = np.random.default_rng(seed)
        m, d = self.model, self.data
        R = T[:3, :3]
        eul = euler_xyz(R)
        z = R[:, 2]
        p_grasp = T[:3, 3]
        p_pre = p_grasp - self.pregrasp_dist * z
        open_w = approach_opening(width)
        pre_contact, pre_pen = self._reset(p_pre, eul, open_w)
        self._hold(True)
        z0 = float(d.xpos[self.target_body][2])
        p_obj0 = d.xpos[self.target_body].copy()

        collided = set()
        touched = {"left": set(), "right": set()}
        run_phase = self._phase_runner(touched, collided)

        run_phase(T_SETTLE, lambda s: None, coll=True)
        run_phase(T_APPROACH, lambda s: self._set_hand(p_pre + _smooth(s) * (p_grasp - p_pre), eul), coll=True)
        pushed = float(np.linalg.norm(d.xpos[self.target_body] - p_obj0))
        run_phase(T_CLOSE, lambda s: d.ctrl.__setitem__(self.grip_act, open_w * (1 - s)), parts=True)
        self._hold(False)   # free space: from here on only the fingers hold it, against gravity
        run_phase(T_HOLD, lambda s: None, parts=True)
        width_closed = float(d.qpos[self.finger_q].sum())
        up = np.array([0.0, 0.0, 1.0])
        run_phase(T_LIFT, lambda s: self._set_hand(p_grasp + _smooth(s) * LIFT * up, eul), parts=True)
        run_phase(T_LIFT_HOLD, lambda s: None, parts=True)
        lift_h = float(d.xpos[self.target_body][2]) - z0
        p_top = p_grasp + LIFT * up
        rel0 = self._rel()
        if early_exit and lift_h < 0.03:   # not coming up: the shake cannot make it held
            return self._result(False, lift_h, lift_h, touched, collided, (pre_contact, pre_pen), width_closed, t0, pushed)
        sz, ph = rng.choice([-1.0, 1.0]), rng.uniform(0, 0.5)
        run_phase(T_SHAKE_Z, lambda s: self._set_hand(p_top + sz * 0.015 * math.sin(2 * math.pi * (4 * T_SHAKE_Z * s + ph)) * up
                                                      * math.sin(math.pi * s), eul))
        sr = rng.choice([-1.0, 1.0])

        def twist(s):
            e = eul.copy()
            e[2] += sr * 0.3 * math.sin(2 * math.pi * 3 * T_SHAKE_R * s) * math.sin(math.pi * s)
            self._set_hand(p_top, e)

        run_phase(T_SHAKE_R, twist)
        run_phase(0.05, lambda s: self._set_hand(p_top, eul))
        final_h = float(d.xpos[self.target_body][2]) - z0
        drift = float(np.linalg.norm(self._rel() - rel0))
        held = final_h >= 0.07 and drift < 0.03
        return self._result(held, lift_h, final_h, touched, collided, (pre_contact, pre_pen), width_closed, t0, pushed)

    def _reset(self, p_hand, eul, open_w: float) -> tuple:
        """Objects at their poses, the hand at p_hand / eul with the fingers open to open_w;
        returns (the open hand touches something, its deepest overlap in m)."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        for o in self.objects:
            a = self.obj_qadr[o.id]
            d.qpos[a:a + 3] = o.pose[:3, 3]
            d.qpos[a + 3:a + 7] = build.mat2quat(o.pose[:3, :3])
        d.qpos[self.hand_q[:3]] = p_hand
        d.qpos[self.hand_q[3:]] = eul
        d.qpos[self.finger_q] = open_w / 2
        self._set_hand(p_hand, eul)
        d.ctrl[self.grip_act] = open_w
        mujoco.mj_forward(m, d)
        g0 = d.contact.geom[:d.ncon]
        hand_rows = self._is_hand[g0].any(axis=1) if d.ncon else np.zeros(0, bool)
        pre_contact = bool(hand_rows.any())
        pre_pen = float(max(0.0, -d.contact.dist[:d.ncon][hand_rows].min())) if pre_contact else 0.0
        return pre_contact, pre_pen

    def _phase_runner(self, touched: dict, collided: set):
        """run_phase(duration, ctrl_fn, parts, coll): step the model for ``duration`` s, calling
        ctrl_fn(progress in (0, 1]) every control period and recording, from the contacts, the
        target's parts each finger touches (parts) and what else the hand hits (coll)."""
        m, d = self.model, self.data
        is_hand, is_env, is_target = self._is_hand, self._is_env, self._is_target

        def scan(track_parts, track_collision):
            n = d.ncon
            if n == 0:
                return
            g = d.contact.geom[:n]
            hand = is_hand[g]
            hrow = hand[:, 0] | hand[:, 1]
            if not hrow.any():
                return
            if track_collision:
                env = is_env[g]
                hit = hrow & (env[:, 0] | env[:, 1])
                for row in np.nonzero(hit)[0]:
                    collided.add(self.geom_owner[g[row][env[row]][0]])
            if track_parts:
                tg = is_target[g]
                for row in np.nonzero(hrow & (tg[:, 0] | tg[:, 1]))[0]:
                    a, b = g[row]
                    f, o = (a, b) if hand[row, 0] else (b, a)
                    side = self._side[f]
                    if side:
                        touched[side].add(self.geom_part[o])

        def run_phase(duration, ctrl_fn, parts=False, coll=False):
            n = max(1, int(round(duration / (self.dt * self.chunk))))
            for i in range(n):
                ctrl_fn((i + 1) / n)
                mujoco.mj_step(m, d, nstep=self.chunk)
                scan(parts, coll)

        return run_phase

    def _run_se3dif(self, T, width: float, t0: float) -> TrialResult:
        """SE(3)-DiffusionFields' evaluator (module docstring): gravity off for the whole trial, the
        hand placed at the grasp, close, hold, pull up SE3DIF_PULL; success = the object within
        SE3DIF_RADIUS of the hand after the pull. lift/final_height: the object's rise."""
        d = self.data
        eul = euler_xyz(T[:3, :3])
        p_grasp = T[:3, 3]
        open_w = approach_opening(width)
        pre = self._reset(p_grasp, eul, open_w)
        self.data.eq_active[self.hold_eq] = 0                  # nothing holds it ...
        self.model.body_gravcomp[self.target_body] = 1.0       # ... and nothing pulls it down
        z0 = float(d.xpos[self.target_body][2])
        touched, collided = {"left": set(), "right": set()}, set()
        run_phase = self._phase_runner(touched, collided)
        run_phase(T_SETTLE, lambda s: None, coll=True)
        run_phase(T_CLOSE, lambda s: d.ctrl.__setitem__(self.grip_act, open_w * (1 - s)), parts=True)
        run_phase(T_HOLD, lambda s: None, parts=True)
        width_closed = float(d.qpos[self.finger_q].sum())
        up = np.array([0.0, 0.0, 1.0])
        run_phase(T_SE3DIF_PULL, lambda s: self._set_hand(p_grasp + _smooth(s) * SE3DIF_PULL * up, eul), parts=True)
        rise = float(d.xpos[self.target_body][2]) - z0
        held = float(np.linalg.norm(d.xpos[self.target_body] - d.xpos[self.hand_body])) < SE3DIF_RADIUS
        return self._result(held, rise, rise, touched, collided, pre, width_closed, t0, 0.0)

    def _hold(self, on: bool) -> None:
        """Free space: hold (weld + gravity compensation) or release the target; no-op on a table."""
        if self.hold_eq is None:
            return
        self.data.eq_active[self.hold_eq] = int(on)
        self.model.body_gravcomp[self.target_body] = 1.0 if on else 0.0

    def _result(self, held, lift_h, final_h, touched, collided, pre, width_closed, t0, pushed) -> TrialResult:
        warns = warning_names(self.data)
        pre_contact, pre_pen = pre
        approach_collision = bool(collided)
        pushed_held = bool(self.free_space and pushed > MAX_HOLD_PUSH)
        return TrialResult(
            success=bool(held and not approach_collision and not pushed_held and not warns), held=bool(held),
            lift_height=lift_h, final_height=final_h,
            parts_touched={k: sorted(v) for k, v in touched.items()},
            approach_collision=approach_collision, collided_with=sorted(collided),
            pregrasp_in_contact=pre_contact, pregrasp_penetration=pre_pen, approach_displacement=pushed, pushed_held_object=pushed_held, width_closed=width_closed, warnings=warns,
            wall_time=time.perf_counter() - t0, sim_time=float(self.data.time))

    def _rel(self):
        """Target position in the hand frame (m)."""
        d = self.data
        Rh = d.xmat[self.hand_body].reshape(3, 3)
        return Rh.T @ (d.xpos[self.target_body] - d.xpos[self.hand_body])

    def run_many(self, T_base_tcp, widths, seeds=None, progress: bool = False) -> list:
        """Trials for T (N,4,4), widths (N,) or scalar; seeds (N,) or None (= 0..N-1)."""
        Ts = np.asarray(T_base_tcp, float)
        if Ts.shape[-2:] != (4, 4):
            raise ValueError(f"T_base_tcp: need (N,4,4) or (4,4) poses, got shape {Ts.shape}")
        Ts = Ts.reshape(-1, 4, 4)
        try:
            w = np.broadcast_to(np.asarray(widths, float), (len(Ts),))
        except ValueError:
            raise ValueError(f"widths: need a scalar or {len(Ts)} values, got shape {np.shape(widths)}") from None
        try:
            s = np.arange(len(Ts)) if seeds is None else np.broadcast_to(np.asarray(seeds), (len(Ts),))
        except ValueError:
            raise ValueError(f"seeds: need None, a scalar or {len(Ts)} values, got shape {np.shape(seeds)}") from None
        it = range(len(Ts))
        if progress:
            from tqdm import tqdm  # noqa: PLC0415

            it = tqdm(it, desc="grasp trials", unit="trial")
        return [self.run(Ts[i], float(w[i]), int(s[i])) for i in it]


def run_grasp_trial(obj, T_base_tcp, width: float, seed: int = 0, target_id=None) -> TrialResult:
    """One-off trial (compiles a model; use GraspTrialRunner for batches)."""
    return GraspTrialRunner(obj, target_id).run(T_base_tcp, width, seed)


def run_grasp_trials(obj, T_base_tcp, widths, seeds=None, target_id=None, progress=False) -> list:
    return GraspTrialRunner(obj, target_id).run_many(T_base_tcp, widths, seeds, progress)


# ------------------------------------------------------------------------ scripted grasps
def top_grasp(obj: ObjectInstance, part: str | None = None) -> tuple:
    """A scripted top-down grasp (T_base_tcp (4,4), width) for the families' natural parts:
    bottle -> neck/cap from above; mug -> rim wall from above (one finger inside);
    can/box -> body from above; hammer/fork -> handle from above."""
    P = obj.params
    T_obj = np.asarray(obj.pose, float)
    R = np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])  # tcp z down, closing along obj y
    if obj.family == "bottle":
        p = np.array([0, 0, P["height"] - 0.022])
        w = 2 * P["neck_radius"] + 0.02
    elif obj.family == "mug":
        # fingers close (along obj y) across the wall at -y, away from the handle at +x
        p = np.array([0, -(P["radius"] - P["wall"] / 2), P["height"] - 0.012])
        w = P["wall"] + 0.03
    elif obj.family == "can":
        p = np.array([0, 0, P["height"] - 0.02])
        w = 0.08
    elif obj.family == "box":
        p = np.array([0, 0, P["sz"] - min(0.02, P["sz"] / 2)])
        w = min(0.08, P["sy"] + 0.01)
        if P["sy"] > 0.07:
            R = np.array([[0, 1.0, 0], [1.0, 0, 0], [0, 0, -1.0]])
            w = min(0.08, P["sx"] + 0.01)
    elif obj.family == "hammer":
        p = np.array([-0.02, 0, 2 * P["handle_radius"] + 0.002 - 0.012])
        p[2] = max(p[2], 0.010)
        w = 2 * P["handle_radius"] + 0.02
    elif obj.family == "fork":
        x = -0.25 * P["handle_length"]
        p = np.array([x, 0, P["arch"] * (1 + x / P["handle_length"]) + P["thickness"] - 0.0])
        p[2] = max(p[2], 0.009)
        w = P["width"] + 0.02
    else:
        raise ValueError(f"family: no scripted grasp for {obj.family!r}")
    return T_obj @ make_transform(R, p), float(w)


def handle_grasp(obj: ObjectInstance, from_side: bool = True) -> tuple:
    """Scripted mug handle grasp: approach the handle's outer bar horizontally towards the mug
    (from_side) or from above onto the top of the handle loop; fingers close across the bar."""
    if obj.family != "mug":
        raise ValueError(f"family: handle_grasp needs a mug, got {obj.family!r}")
    P = obj.params
    T_obj = np.asarray(obj.pose, float)
    if from_side:
        # tcp z along -x (towards the mug), y (closing) along obj y, x = y cross z
        R = np.array([[0, 0, -1.0], [0, 1.0, 0], [1.0, 0, 0]])
        p = np.array([P["handle_x"] - 0.002, 0.0, P["handle_z"]])
    else:
        R = np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])
        p = np.array([P["handle_x"] - P["handle_depth"] * 0.5, 0.0, P["handle_z"] + P["handle_half_height"] - 0.004])
    return T_obj @ make_transform(R, p), 2 * P["handle_radius"] + 0.025
