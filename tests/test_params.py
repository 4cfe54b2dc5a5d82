"""Configuration errors name the key and the expected type/range; shipped YAML is valid."""

import os

import pytest
from ament_index_python.packages import get_package_share_directory

from anymal_prior_sim.bridge_node import NODE_NAME, SCHEMA
from anymal_prior_sim.params import ConfigError, Spec, load_ros_params, validate


def test_shipped_bridge_yaml_is_valid():
    path = os.path.join(get_package_share_directory("anymal_prior_sim"), "config", "bridge.yaml")
    values = validate(load_ros_params(path, NODE_NAME), SCHEMA)
    assert values["mode"] in ("realtime", "fast", "lockstep") and values["terrain"] == "mixed"
    # gains and rates are robot.Actuation / robot.Timing only: no second copy in the node's YAML
    assert not {"kp", "kd", "physics_rate_hz", "control_decimation", "effort_limit"} & set(values)


@pytest.mark.parametrize("key, value, match", [
    ("difficulty", 1.5, r"'difficulty': expected float in \[0.0, 1.0\], got 1.5"),
    ("mode", "turbo", r"'mode': expected str in \{realtime, fast, lockstep\}"),
    ("seed", "7", r"'seed': expected int .* got '7' \(str\)"),
    ("lidar_enabled", 1, r"'lidar_enabled': expected bool"),
])
def test_errors_name_key_and_expectation(key, value, match):
    path = os.path.join(get_package_share_directory("anymal_prior_sim"), "config", "bridge.yaml")
    values = load_ros_params(path, NODE_NAME)
    values[key] = value
    with pytest.raises(ConfigError, match=match):
        validate(values, SCHEMA)


def test_unknown_and_missing_keys():
    schema = {"a": Spec(float, 0, 1)}
    with pytest.raises(ConfigError, match="unknown parameter"):
        validate({"a": 0.5, "b": 1}, schema)
    with pytest.raises(ConfigError, match="missing parameter"):
        validate({}, schema)
    assert validate({"a": 1}, schema) == {"a": 1.0}  # ints are fine where floats are expected


def test_parameter_file_problems_are_reported(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text("other_node:\n  ros__parameters: {a: 1}\n")
    with pytest.raises(ConfigError, match="no parameters for node 'n'"):
        load_ros_params(f, "n")
    f.write_text("n: [1, 2\n")
    with pytest.raises(ConfigError, match="cannot read"):
        load_ros_params(f, "n")
