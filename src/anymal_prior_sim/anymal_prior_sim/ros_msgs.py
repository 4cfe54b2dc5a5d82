"""Conversions between the ROS-free core's arrays and ROS messages (the only place both meet)."""

from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from sensor_msgs.msg import PointCloud2, PointField

CLOUD_DTYPE = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("ring", "<u2"), ("_pad", "<u2")])


def stamp(t: float) -> Time:
    sec = int(np.floor(t))
    return Time(sec=sec, nanosec=min(int(round((t - sec) * 1e9)), 999_999_999))


def to_seconds(t: Time) -> float:
    return t.sec + t.nanosec * 1e-9


def make_cloud(points: np.ndarray, rings: np.ndarray, frame: str, t: float) -> PointCloud2:
    """x, y, z (float32) and ring (uint16), 16 bytes a point, as Velodyne drivers lay it out."""
    arr = np.zeros(len(points), dtype=CLOUD_DTYPE)
    arr["x"], arr["y"], arr["z"] = points[:, 0], points[:, 1], points[:, 2]
    arr["ring"] = rings
    msg = PointCloud2()
    msg.header.frame_id, msg.header.stamp = frame, stamp(t)
    msg.height, msg.width = 1, len(points)
    msg.fields = [PointField(name="x", offset=0, datatype=PointField.FLOAT32, count=1),
                  PointField(name="y", offset=4, datatype=PointField.FLOAT32, count=1),
                  PointField(name="z", offset=8, datatype=PointField.FLOAT32, count=1),
                  PointField(name="ring", offset=12, datatype=PointField.UINT16, count=1)]
    msg.is_bigendian, msg.point_step = False, CLOUD_DTYPE.itemsize
    msg.row_step, msg.is_dense = CLOUD_DTYPE.itemsize * len(points), True
    msg.data = arr.tobytes()
    return msg


def read_cloud_xyz(msg: PointCloud2) -> np.ndarray:
    """xyz [N, 3] float32 of any PointCloud2 with float32 x, y, z fields (other fields skipped)."""
    offs = {f.name: f.offset for f in msg.fields if f.datatype == PointField.FLOAT32}
    missing = [k for k in "xyz" if k not in offs]
    if missing:
        raise ValueError(f"PointCloud2 lacks float32 field(s) {missing}")
    if msg.is_bigendian:
        raise ValueError("big-endian PointCloud2 is not supported")
    n = msg.width * msg.height
    dt = np.dtype({"names": list("xyz"), "formats": ["<f4"] * 3, "offsets": [offs[k] for k in "xyz"],
                   "itemsize": msg.point_step})
    buf = np.frombuffer(bytes(msg.data), dtype=dt, count=n)
    return np.stack([buf["x"], buf["y"], buf["z"]], -1)
