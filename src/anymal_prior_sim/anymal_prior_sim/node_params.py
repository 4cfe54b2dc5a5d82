"""Declare a node's parameters from its package's YAML defaults and validate them against a schema."""

from __future__ import annotations

import os
from typing import Any, Mapping

from ament_index_python.packages import get_package_share_directory
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node

from .params import ConfigError, Spec, load_ros_params, validate


def declare_validated(node: Node, package: str, filename: str, schema: Mapping[str, Spec]) -> dict[str, Any]:
    """Defaults come from share/<package>/config/<filename>; overrides from --ros-args win.

    Raises ConfigError naming the key and expected type/range; the node should log it and exit.
    """
    path = os.path.join(get_package_share_directory(package), "config", filename)
    defaults = load_ros_params(path, node.get_name())
    validate(defaults, schema, where=path)  # the shipped file itself must be valid
    values = {}
    for key, default in defaults.items():
        desc = ParameterDescriptor(description=schema[key].doc or schema[key].describe(), dynamic_typing=True)
        values[key] = node.declare_parameter(key, default, desc).value
    return validate(values, schema, where=f"node '{node.get_name()}'")


__all__ = ["declare_validated", "ConfigError"]
