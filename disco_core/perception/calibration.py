"""The cell's camera calibration: the extrinsics capture trusts, and the check of heard transforms.

A real cell's extrinsics come from its hand-eye calibration, published by one
``static_transform_publisher`` per camera (realsense2_camera publishes only the camera's internal
frames). Anyone on the ROS domain can publish ``/tf_static`` too, and a latched message is kept by
every late joiner: so capture loads the calibration from a file at start-up and holds every
``/tf_static`` it hears against it (``disagreement``). A change of calibration is an explicit act
(a restart with a new file, or capture's ``~/reload_calibration``), never a message.

File layout (config/calibration/<cell>.yaml; quaternions in ROS order x, y, z, w)::

    cameras:
      front:
        parent: panda_link0
        child: front_color_optical_frame
        translation: [1.25, 0.0, 0.55]        # m, child origin in parent
        rotation: [qx, qy, qz, qw]            # unit quaternion, child orientation in parent
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from disco_core.geometry import make_transform, matrix_to_quat, quat_to_matrix


class CalibrationError(ValueError):
    """A calibration file that cannot be used; the message names the file and the field."""


@dataclass(frozen=True)
class CameraExtrinsics:
    camera: str
    parent: str
    child: str
    T: np.ndarray            # (4, 4) T_parent_child


def _vector(entry: dict, key: str, n: int, where: str) -> np.ndarray:
    v = entry.get(key)
    try:
        a = np.asarray(v, dtype=float).reshape(n)
    except (TypeError, ValueError):
        raise CalibrationError(f"{where}.{key}: expected {n} numbers, got {v!r}") from None
    if not np.all(np.isfinite(a)):
        raise CalibrationError(f"{where}.{key}: not finite: {a.tolist()}")
    return a


def parse_calibration(data: dict, source: str = "calibration") -> dict[str, CameraExtrinsics]:
    """``{"cameras": {name: {parent, child, translation, rotation}}}`` -> {child frame: CameraExtrinsics}."""
    cams = data.get("cameras") if isinstance(data, dict) else None
    if not isinstance(cams, dict) or not cams:
        raise CalibrationError(f"{source}: no 'cameras' mapping")
    out = {}
    for name, e in cams.items():
        where = f"{source}: cameras.{name}"
        if not isinstance(e, dict):
            raise CalibrationError(f"{where}: expected a mapping")
        parent, child = str(e.get("parent", "")).lstrip("/"), str(e.get("child", "")).lstrip("/")
        if not parent or not child:
            raise CalibrationError(f"{where}: 'parent' and 'child' frames are required")
        t = _vector(e, "translation", 3, where)
        q = _vector(e, "rotation", 4, where)
        if abs(np.linalg.norm(q) - 1.0) > 1e-3:
            raise CalibrationError(f"{where}.rotation: not a unit quaternion (norm {np.linalg.norm(q):.6f})")
        if child in out:
            raise CalibrationError(f"{where}: frame {child!r} calibrated twice")
        out[child] = CameraExtrinsics(str(name), parent, child, make_transform(quat_to_matrix(q / np.linalg.norm(q)), t))
    return out


def load_calibration(path: str | Path) -> dict[str, CameraExtrinsics]:
    """Read a calibration YAML (layout in the module docstring); CalibrationError names what is wrong."""
    import yaml

    p = Path(path)
    try:
        data = yaml.safe_load(p.read_text())
    except OSError as e:
        raise CalibrationError(f"calibration file {str(p)!r}: {e.strerror or e}") from None
    except yaml.YAMLError as e:
        raise CalibrationError(f"calibration file {str(p)!r}: not YAML: {e}") from None
    return parse_calibration(data, str(p))


def calibration_yaml(extrinsics: list[CameraExtrinsics]) -> str:
    """The YAML text of a calibration (what ``load_calibration`` reads back)."""
    lines = ["cameras:"]
    for e in extrinsics:
        t, q = e.T[:3, 3], matrix_to_quat(e.T[:3, :3])
        lines += [f"  {e.camera}:", f"    parent: {e.parent}", f"    child: {e.child}",
                  f"    translation: [{', '.join(f'{v:.6f}' for v in t)}]",
                  f"    rotation: [{', '.join(f'{v:.8f}' for v in q)}]"]
    return "\n".join(lines) + "\n"


def pose_difference(A: np.ndarray, B: np.ndarray) -> tuple[float, float]:
    """(translation distance m, rotation angle rad) between two (4, 4) poses."""
    dt = float(np.linalg.norm(A[:3, 3] - B[:3, 3]))
    c = (np.trace(A[:3, :3].T @ B[:3, :3]) - 1.0) / 2.0
    return dt, float(math.acos(min(1.0, max(-1.0, c))))


def disagreement(cal: CameraExtrinsics, parent: str, T: np.ndarray, tol_m: float, tol_rad: float) -> str:
    """'' when a heard transform parent -> cal.child (4, 4) agrees with the calibration within
    tol_m / tol_rad, else why it does not (a different parent, or how far it is off)."""
    if parent != cal.parent:
        return f"parent {parent!r} instead of the calibrated {cal.parent!r}"
    dt, dr = pose_difference(cal.T, T)
    if dt > tol_m or dr > tol_rad:
        return f"{dt * 100:.1f} cm and {math.degrees(dr):.2f} deg from the calibration"
    return ""


def describe_changes(old: dict, new: dict) -> list[str]:
    """Lines saying how calibration `new` differs from `old` (both {child: CameraExtrinsics})."""
    lines = []
    for child in sorted(set(old) | set(new)):
        a, b = old.get(child), new.get(child)
        if a is None:
            lines.append(f"{child}: added (parent {b.parent})")
        elif b is None:
            lines.append(f"{child}: removed")
        elif a.parent != b.parent:
            lines.append(f"{child}: parent {a.parent} -> {b.parent}")
        else:
            dt, dr = pose_difference(a.T, b.T)
            if dt > 1e-6 or dr > 1e-6:
                lines.append(f"{child}: moved {dt * 1000:.1f} mm, turned {math.degrees(dr):.3f} deg")
    return lines
