"""Conversions between ROS messages and numpy arrays, identical on both runtime backends.

Nodes stay thin by calling these instead of touching message bytes:

- ``cloud_to_msg`` / ``msg_to_cloud``: (N, 3) float points (+ (N, 3) uint8 colours) <-> PointCloud2
  with x, y, z float32 and the PCL-packed ``rgb`` float32 field. ``msg_to_cloud`` reads any
  PointCloud2 that has x, y, z fields (e.g. from realsense2_camera), whatever its layout.
- ``image_to_msg`` / ``msg_to_image``: rgb8, bgr8, mono8, 16UC1, 32FC1 images.
- ``camera_info_to_msg`` / ``msg_to_intrinsics``.
- ``matrix_to_pose`` / ``pose_to_matrix``, ``matrix_to_transform`` / ``transform_to_matrix``.
- ``stamp_from_ns`` / ``ns_from_stamp`` for builtin_interfaces/Time.

rclpy gives numeric sequences as ``array.array`` (fixed-size arrays as numpy arrays); readers go
through ``np.frombuffer``/``np.asarray`` (no copy), and byte payloads are handed to the message as
``array.array`` (a memcpy; assigning a numpy array makes rclpy convert element by element, ~90 ms
for 1 MB).
"""
from __future__ import annotations

from array import array as _array

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Pose, Quaternion, Transform, Vector3
from sensor_msgs.msg import CameraInfo, Image, PointCloud2, PointField
from std_msgs.msg import Header

from disco_core.geometry import make_transform, matrix_to_quat, quat_to_matrix

# sensor_msgs/PointField datatypes -> numpy dtypes (little endian).
_POINTFIELD_DTYPES = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}
_FLOAT32 = 7
_IMAGE_ENCODINGS = {  # encoding -> (dtype, channels)
    "rgb8": ("u1", 3),
    "bgr8": ("u1", 3),
    "rgba8": ("u1", 4),
    "bgra8": ("u1", 4),
    "mono8": ("u1", 1),
    "8UC1": ("u1", 1),
    "8UC3": ("u1", 3),
    "mono16": ("<u2", 1),
    "16UC1": ("<u2", 1),
    "32FC1": ("<f4", 1),
}


class ConversionError(ValueError):
    """A message could not be converted; the text names the field at fault."""


def _byte_seq(a: np.ndarray) -> _array:
    """A numpy array's bytes as the ``array.array('B')`` rclpy stores uint8[] fields in."""
    seq = _array("B")
    seq.frombytes(np.ascontiguousarray(a).tobytes())
    return seq


def _byte_array(data) -> np.ndarray:
    """A uint8 view of a message's byte sequence (array.array, bytes or a list)."""
    if isinstance(data, (bytes, bytearray, memoryview)):
        return np.frombuffer(data, dtype=np.uint8)
    return np.asarray(data, dtype=np.uint8)


# --- time --------------------------------------------------------------------------------------


def stamp_from_ns(ns: int):
    """builtin_interfaces/Time from integer nanoseconds."""
    return Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def ns_from_stamp(stamp) -> int:
    """Integer nanoseconds of a builtin_interfaces/Time."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def make_header(frame_id: str, stamp_ns: int = 0):
    """std_msgs/Header with the given frame and stamp (nanoseconds)."""
    return Header(stamp=stamp_from_ns(stamp_ns), frame_id=frame_id)


# --- point clouds ------------------------------------------------------------------------------


def _pack_rgb(colors: np.ndarray) -> np.ndarray:
    """(N, 3) uint8 -> (N,) float32 holding 0x00RRGGBB, as PCL and RViz expect."""
    c = np.asarray(colors, dtype=np.uint32)
    return ((c[:, 0] << 16) | (c[:, 1] << 8) | c[:, 2]).astype(np.uint32).view(np.float32)


def _unpack_rgb(packed: np.ndarray) -> np.ndarray:
    """(N,) float32 or uint32 packed rgb -> (N, 3) uint8."""
    v = np.ascontiguousarray(packed).view(np.uint32)
    return np.stack([(v >> 16) & 255, (v >> 8) & 255, v & 255], axis=-1).astype(np.uint8)


def cloud_to_msg(points: np.ndarray, colors: np.ndarray | None = None, frame_id: str = "panda_link0",
                 stamp_ns: int = 0):
    """PointCloud2 (unordered, height 1) from (N, 3) points in metres and optional (N, 3) uint8 colours.

    (..., 3) arrays (e.g. an organised (H, W, 3) cloud) are flattened to (N, 3).
    """
    points = np.asarray(points, dtype=np.float32)
    if points.size and (points.ndim == 0 or points.shape[-1] != 3):  # [] is an empty cloud
        raise ConversionError(f"points: need (N, 3) coordinates, got shape {points.shape}")
    points = points.reshape(-1, 3)
    names = ["x", "y", "z"] + (["rgb"] if colors is not None else [])
    fields = [PointField(name=n, offset=4 * i, datatype=_FLOAT32, count=1) for i, n in enumerate(names)]
    columns = [points]
    if colors is not None:
        colors = np.asarray(colors)
        if colors.size and (colors.ndim == 0 or colors.shape[-1] != 3):
            raise ConversionError(f"colors: need (N, 3) RGB, got shape {colors.shape}")
        colors = colors.reshape(-1, 3)
        if len(colors) != len(points):
            raise ConversionError(f"colors has {len(colors)} rows but points has {len(points)}")
        columns.append(_pack_rgb(colors)[:, None])
    data = np.ascontiguousarray(np.hstack(columns).astype(np.float32)).view(np.uint8).reshape(-1)
    step = 4 * len(names)
    return PointCloud2(
        header=make_header(frame_id, stamp_ns), height=1, width=len(points), fields=fields,
        is_bigendian=False, point_step=step, row_step=step * len(points), data=_byte_seq(data), is_dense=True,
    )


def msg_to_cloud(msg, with_colors: bool = False):
    """Points (N, 3) float64 of a PointCloud2 (and (N, 3) uint8 colours, zeros if it has none).

    Points with a non-finite coordinate are kept: callers decide (and report) what to do with NaNs.
    Raises ConversionError naming the field when the layout is inconsistent.
    """
    if msg.is_bigendian:
        raise ConversionError("PointCloud2.is_bigendian: big-endian clouds are not supported")
    n = int(msg.width) * int(msg.height)
    step = int(msg.point_step)
    raw = _byte_array(msg.data)
    if n == 0:
        pts = np.zeros((0, 3))
        return (pts, np.zeros((0, 3), np.uint8)) if with_colors else pts
    if step <= 0 or raw.size < n * step:
        raise ConversionError(
            f"PointCloud2.data has {raw.size} bytes, expected width*height*point_step = {n * step}")
    fields = {f.name: f for f in msg.fields}
    for axis in "xyz":
        if axis not in fields:
            raise ConversionError(f"PointCloud2.fields has no '{axis}' field")
    rows = raw[: n * step].reshape(n, step)

    def column(name: str) -> np.ndarray:
        f = fields[name]
        if int(f.datatype) not in _POINTFIELD_DTYPES:
            raise ConversionError(f"PointCloud2.fields['{name}'].datatype {f.datatype} is not a PointField type")
        dt = np.dtype(_POINTFIELD_DTYPES[int(f.datatype)]).newbyteorder("<")
        off = int(f.offset)
        if off + dt.itemsize > step:
            raise ConversionError(f"PointCloud2.fields['{name}'].offset {off} exceeds point_step {step}")
        return np.ascontiguousarray(rows[:, off: off + dt.itemsize]).view(dt).reshape(n)

    pts = np.stack([column(a) for a in "xyz"], axis=-1).astype(np.float64)
    if not with_colors:
        return pts
    key = "rgb" if "rgb" in fields else ("rgba" if "rgba" in fields else None)
    cols = _unpack_rgb(column(key)) if key else np.zeros((n, 3), np.uint8)
    return pts, cols


# --- images ------------------------------------------------------------------------------------


def image_to_msg(array: np.ndarray, encoding: str, frame_id: str = "", stamp_ns: int = 0):
    """sensor_msgs/Image from an (H, W) or (H, W, C) array in the given encoding."""
    if encoding not in _IMAGE_ENCODINGS:
        raise ConversionError(f"Image.encoding '{encoding}' is not supported")
    dtype, ch = _IMAGE_ENCODINGS[encoding]
    a = np.ascontiguousarray(np.asarray(array).astype(np.dtype(dtype), copy=False))
    if a.ndim not in (2, 3) or a.ndim == 2 and ch != 1 or a.ndim == 3 and a.shape[2] != ch:
        raise ConversionError(f"Image array shape {a.shape} does not match encoding '{encoding}'")
    h, w = a.shape[:2]
    return Image(
        header=make_header(frame_id, stamp_ns), height=h, width=w, encoding=encoding,
        is_bigendian=False, step=w * ch * a.dtype.itemsize, data=_byte_seq(a),
    )


def msg_to_image(msg) -> np.ndarray:
    """(H, W) or (H, W, C) array of a sensor_msgs/Image (a copy, owned by the caller)."""
    if msg.encoding not in _IMAGE_ENCODINGS:
        raise ConversionError(f"Image.encoding '{msg.encoding}' is not supported")
    dtype, ch = _IMAGE_ENCODINGS[msg.encoding]
    dt = np.dtype(dtype)
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    raw = _byte_array(msg.data)
    row_bytes = w * ch * dt.itemsize
    if step < row_bytes or raw.size < h * step:
        raise ConversionError(
            f"Image.data has {raw.size} bytes, expected height*step = {h * step} (step >= {row_bytes})")
    rows = raw[: h * step].reshape(h, step)[:, :row_bytes]
    img = np.ascontiguousarray(rows).view(dt).reshape((h, w, ch) if ch > 1 else (h, w))
    return img.copy()


def camera_info_to_msg(K: np.ndarray, width: int, height: int, frame_id: str = "", stamp_ns: int = 0):
    """sensor_msgs/CameraInfo of an undistorted pinhole camera with (3, 3) intrinsics K."""
    K = np.asarray(K, dtype=float).reshape(3, 3)
    P = np.hstack([K, np.zeros((3, 1))])
    return CameraInfo(
        header=make_header(frame_id, stamp_ns), height=int(height), width=int(width),
        distortion_model="plumb_bob", d=np.zeros(5), k=K.reshape(-1), r=np.eye(3).reshape(-1),
        p=P.reshape(-1),
    )


def msg_to_intrinsics(msg) -> np.ndarray:
    """(3, 3) intrinsics matrix K of a CameraInfo; raises ConversionError if it is unset."""
    K = np.asarray(msg.k, dtype=float).reshape(3, 3)
    if not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise ConversionError("CameraInfo.k has no valid focal length")
    return K


# --- poses and transforms ----------------------------------------------------------------------


def matrix_to_pose(T: np.ndarray):
    """geometry_msgs/Pose of a (4, 4) transform."""
    T = np.asarray(T, dtype=float)
    q = matrix_to_quat(T[:3, :3])
    return Pose(
        position=Point(x=T[0, 3], y=T[1, 3], z=T[2, 3]),
        orientation=Quaternion(x=q[0], y=q[1], z=q[2], w=q[3]),
    )


def _rotation(o, field: str) -> np.ndarray:
    """(3, 3) rotation of a geometry_msgs/Quaternion; a zero or non-finite one is an error naming
    `field` (normalising it would silently give NaNs)."""
    q = np.array([o.x, o.y, o.z, o.w], dtype=float)
    if not np.all(np.isfinite(q)) or np.linalg.norm(q) < 1e-9:
        raise ConversionError(f"{field} is not a valid quaternion")
    return quat_to_matrix(q)


def pose_to_matrix(pose) -> np.ndarray:
    """(4, 4) transform of a geometry_msgs/Pose."""
    p = pose.position
    return make_transform(_rotation(pose.orientation, "Pose.orientation"), [p.x, p.y, p.z])


def matrix_to_transform(T: np.ndarray):
    """geometry_msgs/Transform of a (4, 4) transform."""
    pose = matrix_to_pose(T)
    return Transform(
        translation=Vector3(x=pose.position.x, y=pose.position.y, z=pose.position.z),
        rotation=pose.orientation,
    )


def transform_to_matrix(tf) -> np.ndarray:
    """(4, 4) transform of a geometry_msgs/Transform."""
    t = tf.translation
    return make_transform(_rotation(tf.rotation, "Transform.rotation"), [t.x, t.y, t.z])


def point_to_array(p) -> np.ndarray:
    """(3,) array of a geometry_msgs/Point or Vector3."""
    return np.array([p.x, p.y, p.z], dtype=float)


def array_to_point(a: np.ndarray):
    """geometry_msgs/Point of a (3,) array."""
    return Point(x=float(a[0]), y=float(a[1]), z=float(a[2]))
