"""rosbag2 files through ``rosbags``: a Jazzy typestore that also knows our own message types.

Custom types are registered from the installed ``.msg`` text, which gives the same RIHS01 hashes
rosidl generates, so ``ros2 bag info/play`` on a real install reads these bags.
"""

from __future__ import annotations

import importlib
import pathlib

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore


def typestore_for(msgtypes: list[str]) -> Typestore:
    """Jazzy's standard types plus any ``pkg/msg/Name`` found in an installed package share."""
    store = get_typestore(Stores.ROS2_JAZZY)
    extra: dict = {}
    for t in msgtypes:
        if t in store.fielddefs:
            continue
        pkg, _, name = t.split("/")
        try:
            path = pathlib.Path(get_package_share_directory(pkg), "msg", f"{name}.msg")
        except PackageNotFoundError:
            raise ValueError(f"message type {t}: package '{pkg}' is not in the ament index") from None
        extra.update(get_types_from_msg(path.read_text(), t))
    store.register(extra)
    return store


def import_msg_type(name: str) -> type:
    """'sensor_msgs/msg/JointState' -> the rclpy message class."""
    parts = name.split("/")
    if len(parts) != 3:
        raise ValueError(f"message type '{name}': expected 'package/msg/Name'")
    return getattr(importlib.import_module(f"{parts[0]}.{parts[1]}"), parts[2])


def bag_qos(reliable: bool, depth: int = 10) -> Qos:
    zero = QosTime(0, 0)
    return Qos(QosHistory.KEEP_LAST, depth, QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
               QosDurability.VOLATILE, zero, zero, QosLiveliness.AUTOMATIC, zero, False)
