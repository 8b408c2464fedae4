"""The one Franka Panda description shared by MuJoCo (sim_bridge) and Pinocchio (executor).

    from disco_core.robot_description import panda_description
    d = panda_description()
    model = pin.buildModelFromUrdf(d.urdf)                       # kinematics only
    model, cm, vm = pin.buildModelsFromUrdf(d.urdf, d.package_dir)  # with meshes
    d.tcp_frame == "panda_hand_tcp"; d.arm_joints == ("panda_joint1", ..., "panda_joint7")
    lim = d.joint_limits()  # lim.lower, lim.upper, lim.velocity, lim.effort: (7,) from the URDF

The URDF is example-robot-data 6.0's `panda.urdf` (collision meshes are STL, visual DAE; its
`package://example-robot-data/...` URIs resolve against `package_dir`). Frames follow the team
brief: base `panda_link0` (table top is z = 0 in it), hand `panda_hand`, TCP `panda_hand_tcp`
0.1034 m along the hand's z (z = approach axis, y = finger closing axis).
"""
from __future__ import annotations

import os
import sysconfig
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import lru_cache
from typing import NamedTuple

import numpy as np

_REL = os.path.join("cmeel.prefix", "share")
_URDF = os.path.join("example-robot-data", "robots", "panda_description", "urdf", "panda.urdf")


class JointLimits(NamedTuple):
    """Per-joint URDF `<limit>` values, each (J,) in the order asked for."""

    lower: np.ndarray      # rad
    upper: np.ndarray      # rad
    velocity: np.ndarray   # rad/s
    effort: np.ndarray     # N m


@dataclass(frozen=True)
class PandaDescription:
    urdf: str                    # absolute path of panda.urdf
    package_dir: str             # directory that `package://` URIs resolve against
    mesh_dir: str                # .../panda_description/meshes (collision/*.stl, visual/*.dae)
    base_frame: str = "panda_link0"
    flange_frame: str = "panda_link8"
    hand_frame: str = "panda_hand"
    tcp_frame: str = "panda_hand_tcp"
    arm_joints: tuple = tuple(f"panda_joint{i}" for i in range(1, 8))
    finger_joints: tuple = ("panda_finger_joint1", "panda_finger_joint2")
    finger_links: tuple = ("panda_leftfinger", "panda_rightfinger")
    tcp_offset: float = 0.1034   # m, panda_hand -> panda_hand_tcp along hand z
    max_width: float = 0.08      # m, fully open (each finger joint 0..0.04)
    # A comfortable ready pose (franka_ros "ready"): TCP about 0.3 m in front of the base, pointing down.
    home: tuple = (0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398)

    def joint_limits(self, joints: tuple | None = None) -> JointLimits:
        """The URDF's limits of `joints` (default: the arm joints), so no copy of them drifts."""
        return _urdf_limits(self.urdf, tuple(self.arm_joints if joints is None else joints))


@lru_cache(maxsize=8)
def _urdf_limits(urdf: str, joints: tuple) -> JointLimits:
    found = {j.get("name"): j.find("limit") for j in ET.parse(urdf).getroot().iter("joint")}
    rows = []
    for name in joints:
        lim = found.get(name)
        if lim is None:
            raise KeyError(f"joints: {name!r} has no <limit> in {urdf}")
        rows.append([float(lim.get(k, "nan")) for k in ("lower", "upper", "velocity", "effort")])
    cols = np.asarray(rows, dtype=float).reshape(-1, 4).T
    for c in cols:
        c.flags.writeable = False  # cached: shared by every caller
    return JointLimits(*cols)


def _candidates():
    for key in ("purelib", "platlib"):
        yield os.path.join(sysconfig.get_paths()[key], _REL)
    import site  # noqa: PLC0415

    for p in site.getsitepackages() + [site.getusersitepackages()]:
        yield os.path.join(p, _REL)


@lru_cache(maxsize=1)
def panda_description() -> PandaDescription:
    """Paths and names of the example-robot-data Panda. Raises FileNotFoundError if not installed."""
    env = os.environ.get("DISCO_PANDA_SHARE")  # optional override: a dir holding example-robot-data/
    for share in ([env] if env else []) + list(_candidates()):
        urdf = os.path.join(share, _URDF)
        if os.path.isfile(urdf):
            mesh = os.path.join(os.path.dirname(os.path.dirname(urdf)), "meshes")
            return PandaDescription(urdf=urdf, package_dir=share, mesh_dir=mesh)
    raise FileNotFoundError("example-robot-data Panda URDF not found: pip install example-robot-data==6.0.0")
