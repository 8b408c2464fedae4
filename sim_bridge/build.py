"""MjSpec builders shared by the full cell scene and the grasp-trial model.

- `panda_spec()`: the example-robot-data Panda URDF (collision STLs, fusestatic off so
  panda_link8 / panda_hand / panda_hand_tcp keep their names), with gravity compensation,
  position actuators on panda_joint1..7 and a Franka Hand actuator (70 N continuous per the
  datasheet: one position actuator on the finger tendon, force clamped to +-70 N, fingers coupled).
- `add_table`, `add_object`, `add_camera`, `add_lights`, `set_options`.
"""
from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET

import mujoco
import numpy as np

from disco_core.geometry import matrix_to_quat
from disco_core.robot_description import panda_description

from .objects import ObjectInstance, object_rgba

GRIP_FORCE = 70.0          # N, Franka Hand continuous grasp force
GRIP_FORCE_PEAK = 140.0    # N, its short-term maximum (the most a GripperCommand may ask for)
FINGER_SPEED = 0.05        # m/s per finger (Franka Hand max)
# Arm position-servo gains (like the menagerie Panda); torque limits are the URDF efforts.
ARM_KP = (4500.0, 4500.0, 3500.0, 3500.0, 2000.0, 2000.0, 2000.0)
ARM_KV = (450.0, 450.0, 350.0, 350.0, 200.0, 200.0, 200.0)
OBJECT_CONDIM = 4


def set_options(spec: mujoco.MjSpec, timestep: float = 0.002) -> None:
    o = spec.option
    o.timestep = timestep
    o.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    o.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    o.impratio = 10.0
    o.noslip_iterations = 0


def _panda_urdf_text() -> str:
    d = panda_description()
    text = open(d.urdf, encoding="utf-8").read()
    pre = "package://example-robot-data/robots/panda_description/meshes/"
    text = re.sub(re.escape(pre) + r"visual/(\w+)\.dae", d.mesh_dir + r"/collision/\1.stl", text)
    text = text.replace(pre, d.mesh_dir + "/")
    ext = '<mujoco><compiler fusestatic="false" discardvisual="true" strippath="false"/></mujoco>'
    return text.replace("</robot>", ext + "</robot>")


def finger_boxes() -> list:
    """The URDF's collision boxes of panda_leftfinger: list of (size_full(3), xyz(3), rpy(3))."""
    root = ET.fromstring(open(panda_description().urdf, encoding="utf-8").read())
    link = [l for l in root.iter("link") if l.get("name") == "panda_leftfinger"][0]
    out = []
    for c in link.iter("collision"):
        o, b = c.find("origin"), c.find("geometry/box")
        out.append((tuple(float(v) for v in b.get("size").split()),
                    tuple(float(v) for v in o.get("xyz").split()),
                    tuple(float(v) for v in o.get("rpy").split())))
    return out


def _finger_setup(spec, j1: str, j2: str, prefix: str = "") -> None:
    """Couple the fingers (finger2 = finger1) and drive their sum (= opening width, m) with one
    position actuator whose force is clamped to GRIP_FORCE per finger."""
    for e in list(spec.equalities):
        spec.delete(e)
    eq = spec.add_equality()
    eq.type = mujoco.mjtEq.mjEQ_JOINT
    eq.name1, eq.name2 = j1, j2
    eq.name = prefix + "finger_coupling"
    eq.data = np.array([0, 1, 0, 0, 0] + [0] * 7, float)
    eq.solref = [0.005, 1.0]
    t = spec.add_tendon()
    t.name = prefix + "finger_width"
    t.wrap_joint(j1, 1.0)
    t.wrap_joint(j2, 1.0)
    a = spec.add_actuator()
    a.name = prefix + "gripper"
    a.target = prefix + "finger_width"
    a.trntype = mujoco.mjtTrn.mjTRN_TENDON
    kp = 5000.0
    a.set_to_position(kp=kp, dampratio=1.0)
    a.ctrlrange = [0.0, panda_description().max_width]
    a.ctrllimited = True
    a.forcerange = [-GRIP_FORCE, GRIP_FORCE]
    a.forcelimited = True


def _finger_geoms(body) -> None:
    for g in body.geoms:
        g.condim = OBJECT_CONDIM
        g.friction = [1.0, 0.01, 0.0001]   # rubber pads (objects carry priority 2: theirs wins)
        g.solref = [0.004, 1.0]
        g.priority = 1


def panda_spec(timestep: float = 0.002) -> mujoco.MjSpec:
    """The Panda from the URDF with actuators; bodies keep URDF names."""
    spec = mujoco.MjSpec.from_string(_panda_urdf_text())
    set_options(spec, timestep)
    spec.modelname = "disco_cell"
    d = panda_description()
    effort = d.joint_limits().effort
    for b in spec.bodies:
        if b.name.startswith("panda_"):
            b.gravcomp = 1.0
    for i, jn in enumerate(d.arm_joints):
        j = spec.joint(jn)
        j.armature = 0.1
        j.damping = [1.0, 0.0, 0.0]
        a = spec.add_actuator()
        a.name = f"{jn}_pos"
        a.target = jn
        a.trntype = mujoco.mjtTrn.mjTRN_JOINT
        a.set_to_position(kp=ARM_KP[i], kv=ARM_KV[i])
        a.ctrlrange = list(j.range)
        a.ctrllimited = True
        a.forcerange = [-effort[i], effort[i]]
        a.forcelimited = True
    _finger_setup(spec, *d.finger_joints)
    for n in d.finger_links:
        _finger_geoms(spec.body(n))
    return spec


def add_table(spec, size=(0.8, 0.9), center=(0.45, 0.0), height: float = 0.0, thickness: float = 0.04):
    """Table top surface at z = height; a wood-coloured box beneath it."""
    g = spec.worldbody.add_geom()
    g.name = "table"
    g.type = mujoco.mjtGeom.mjGEOM_BOX
    g.size = [size[0] / 2, size[1] / 2, thickness / 2]
    g.pos = [center[0], center[1], height - thickness / 2]
    g.rgba = [0.62, 0.50, 0.38, 1.0]
    g.friction = [0.5, 0.005, 0.0001]
    g.condim = 3
    f = spec.worldbody.add_geom()
    f.name = "floor"
    f.type = mujoco.mjtGeom.mjGEOM_PLANE
    f.size = [3, 3, 0.1]
    f.pos = [0, 0, height - 0.75]
    f.rgba = [0.35, 0.35, 0.38, 1]
    f.contype = f.conaffinity = 0
    return g


_KIND = {"box": mujoco.mjtGeom.mjGEOM_BOX, "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
         "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE}


def add_object(spec, obj: ObjectInstance, free: bool = True):
    """Add `obj` as a body named obj.name (free joint `<name>:free`) at obj.pose."""
    b = spec.worldbody.add_body()
    b.name = obj.name
    T = np.asarray(obj.pose, float)
    b.pos = T[:3, 3]
    b.quat = mat2quat(T[:3, :3])
    if free:
        j = b.add_freejoint()
        j.name = obj.name + ":free"
    for k, (p, m) in enumerate(zip(obj.prims, obj.prim_masses())):
        g = b.add_geom()
        g.name = obj.geom_name(k)
        g.type = _KIND[p.kind]
        sz = list(p.size) + [0.0] * (3 - len(p.size))
        g.size = sz
        g.pos = list(p.pos)
        g.quat = list(p.quat)
        g.mass = float(m)
        g.rgba = list(object_rgba(obj, p))
        g.friction = [obj.friction, 0.01, 0.0001]
        g.condim = OBJECT_CONDIM
        g.solref = [0.004, 1.0]
        g.priority = 2   # the object's friction governs its contacts (pads and table)
    return b


def look_at_quat(pos, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """MuJoCo camera quaternion (camera looks along -z, y up) looking from pos at target."""
    f = np.asarray(target, float) - np.asarray(pos, float)
    f /= np.linalg.norm(f)
    r = np.cross(f, up)
    if np.linalg.norm(r) < 1e-6:
        r = np.cross(f, (1.0, 0.0, 0.0))
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    return mat2quat(np.stack([r, u, -f], 1))


def add_camera(spec, name, pos, target, fovy_deg, up=(0.0, 0.0, 1.0)):
    c = spec.worldbody.add_camera()
    c.name = name
    c.pos = list(pos)
    c.quat = look_at_quat(pos, target, up)
    c.fovy = float(fovy_deg)
    return c


def add_lights(spec):
    l = spec.worldbody.add_light()
    l.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    l.dir = [-0.3, 0.2, -1.0]
    l.pos = [0.5, 0, 2.0]
    l.diffuse = [0.45, 0.45, 0.45]
    l.specular = [0.1, 0.1, 0.1]
    l.castshadow = False
    l2 = spec.worldbody.add_light()
    l2.pos = [1.2, -0.6, 1.5]
    l2.dir = [-0.6, 0.4, -0.8]
    l2.diffuse = [0.25, 0.25, 0.25]
    l2.castshadow = False
    spec.visual.headlight.ambient = [0.30, 0.30, 0.30]
    spec.visual.headlight.diffuse = [0.12, 0.12, 0.12]
    spec.visual.map.znear = 0.01
    spec.visual.map.zfar = 50.0


def mat2quat(R) -> np.ndarray:
    """(4,) MuJoCo-order quaternion (w, x, y, z) of a (3, 3) rotation."""
    x, y, z, w = matrix_to_quat(R)
    return np.array([w, x, y, z])


def rot_z(a) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
