"""The launch files (for a stock Jazzy install; `launch` is not on PyPI): they parse, are installed,
and describe the executables and parameters scripts/demo.py starts.

They are evaluated here against small stand-ins for launch / launch_ros that record what each file
asks for; substitutions are resolved as launch_ros does (YAML-parsed unless a ParameterValue says str).
"""

import ast
import importlib.util
import os
import pathlib
import sys
import types

import pytest
import yaml
from ament_index_python.packages import get_package_share_directory

from anymal_prior_policy.perception_node import SCHEMA as PERCEPTION_SCHEMA
from anymal_prior_policy.policy_node import SCHEMA as POLICY_SCHEMA
from anymal_prior_sim.bridge_node import SCHEMA as BRIDGE_SCHEMA

ROOT = pathlib.Path(__file__).resolve().parents[1]
FILES = {"anymal_prior_sim": "sim.launch.py", "anymal_prior_policy": "stack.launch.py"}
SCHEMAS = {"bridge": BRIDGE_SCHEMA, "perception": PERCEPTION_SCHEMA, "policy": POLICY_SCHEMA}


# --- stand-ins for launch / launch_ros ----------------------------------------------------------
class _Rec:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


class LaunchDescription(_Rec):
    pass


class DeclareLaunchArgument(_Rec):
    pass


class LaunchConfiguration(_Rec):
    pass


class Node(_Rec):
    pass


class ParameterValue(_Rec):
    pass


class IncludeLaunchDescription(_Rec):
    pass


class PythonLaunchDescriptionSource(_Rec):
    pass


class IfCondition(_Rec):
    pass


class SetEnvironmentVariable(_Rec):
    pass


class EnvironmentVariable(_Rec):
    pass


STUBS = {
    "launch": {"LaunchDescription": LaunchDescription},
    "launch.actions": {"DeclareLaunchArgument": DeclareLaunchArgument, "IncludeLaunchDescription": IncludeLaunchDescription,
                       "SetEnvironmentVariable": SetEnvironmentVariable},
    "launch.substitutions": {"LaunchConfiguration": LaunchConfiguration, "EnvironmentVariable": EnvironmentVariable},
    "launch.conditions": {"IfCondition": IfCondition},
    "launch.launch_description_sources": {"PythonLaunchDescriptionSource": PythonLaunchDescriptionSource},
    "launch_ros": {},
    "launch_ros.actions": {"Node": Node},
    "launch_ros.parameter_descriptions": {"ParameterValue": ParameterValue},
}


@pytest.fixture()
def stub_launch(monkeypatch):
    for name, attrs in STUBS.items():
        mod = types.ModuleType(name)
        for k, v in attrs.items():
            setattr(mod, k, v)
        monkeypatch.setitem(sys.modules, name, mod)


def _load(path: pathlib.Path):
    spec = importlib.util.spec_from_file_location(f"launch_file_{path.stem.replace('.', '_')}", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.generate_launch_description()


def _text(value, config: dict) -> str:
    if isinstance(value, LaunchConfiguration):
        return config[value.args[0]]
    if isinstance(value, EnvironmentVariable):
        return os.environ.get(value.args[0], value.kwargs.get("default_value", ""))
    assert isinstance(value, str), value
    return value


def _param(value, config: dict):
    """A parameter value as launch_ros evaluates it."""
    if isinstance(value, ParameterValue):
        typ = value.kwargs.get("value_type")
        text = _text(value.args[0], config)
        return typ(text) if typ else yaml.safe_load(text)
    if isinstance(value, LaunchConfiguration):
        out = yaml.safe_load(config[value.args[0]])
        assert type(out) in (bool, int, float, str), f"launch_ros would refuse {value.args[0]}={out!r}"
        return out
    return value


def evaluate(path: pathlib.Path, overrides: dict[str, str], env: dict[str, str] | None = None) -> list[dict]:
    """The nodes a launch file starts: package, executable, parameters (evaluated), arguments, and
    ``env`` (the environment variables set before it: the node's 'env')."""
    env = {} if env is None else env
    desc = _load(path)
    config: dict[str, str] = {}
    nodes = []
    for e in desc.args[0]:
        if isinstance(e, DeclareLaunchArgument):
            config[e.args[0]] = overrides.get(e.args[0], e.kwargs["default_value"])
        elif isinstance(e, IncludeLaunchDescription):
            sub = {k: _text(v, config) for k, v in e.kwargs["launch_arguments"]}
            nodes += evaluate(pathlib.Path(e.args[0].args[0]), sub, env)
        elif isinstance(e, SetEnvironmentVariable):
            env[e.args[0]] = _text(e.args[1], config)
        elif isinstance(e, Node):
            cond = e.kwargs.get("condition")
            if cond is not None and not yaml.safe_load(_text(cond.args[0], config)):
                continue
            params = {}
            for block in e.kwargs.get("parameters", []):
                params.update({k: _param(v, config) for k, v in block.items()})
            nodes.append({"package": e.kwargs["package"], "executable": e.kwargs["executable"], "parameters": params,
                          "arguments": [_text(a, config) for a in e.kwargs.get("arguments", [])], "env": dict(env)})
        else:
            raise AssertionError(f"{path}: unexpected entity {type(e).__name__}")
    return nodes


# --- what scripts/demo.py starts ----------------------------------------------------------------
def demo_processes(**kwargs) -> dict[str, dict]:
    """executable -> {'package', 'parameters' ({key: value} of its -p key:=value, YAML-parsed as the ROS
    command line does), 'arguments'} from demo.py's own stack_commands()."""
    spec = importlib.util.spec_from_file_location("demo_script", ROOT / "scripts" / "demo.py")
    demo = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(demo)
    out = {}
    for cmd in demo.stack_commands(**kwargs).values():
        path = pathlib.Path(cmd[0])
        params, args, k = {}, [], 1
        while k < len(cmd):
            if cmd[k] == "-p":
                key, _, value = cmd[k + 1].partition(":=")
                params[key] = yaml.safe_load(value)
                k += 2
                continue
            if cmd[k] != "--ros-args":
                args.append(cmd[k])
            k += 1
        out[path.name] = {"package": path.parent.name, "parameters": params, "arguments": args}
    return out


def test_launch_files_parse_and_are_installed():
    for pkg, name in FILES.items():
        src = ROOT / "src" / pkg / "launch" / name
        ast.parse(src.read_text(), filename=str(src))
        installed = pathlib.Path(get_package_share_directory(pkg)) / "launch" / name
        assert installed.is_file(), f"{installed}: not installed by {pkg}'s setup.py"
        assert installed.read_text() == src.read_text()


def test_stack_starts_what_the_demo_starts(stub_launch, tmp_path):
    bag = str(tmp_path / "bag")
    for student in ("", "/some/student"):
        demo = demo_processes(out=tmp_path, lowlevel="/some/lowlevel", student=student, terrain="stairs_up")
        stack = pathlib.Path(get_package_share_directory("anymal_prior_policy")) / "launch" / FILES["anymal_prior_policy"]
        overrides = {"terrain": "stairs_up", "record": "true", "bag": bag, "lowlevel_path": "/some/lowlevel",
                     "student_path": student, "control": "goal" if student else "motion",
                     "video_path": str(tmp_path / "run.mp4")}
        nodes = {n["executable"]: n for n in evaluate(stack, overrides)}
        assert set(demo) == set(nodes) == {"record_bag", "bridge", "perception", "policy"}
        for exe, d in demo.items():
            n = nodes[exe]
            assert n["package"] == d["package"], exe
            for key, value in d["parameters"].items():
                if key == "video_fps":  # the demo's video is coarser than the launch's default
                    assert key in n["parameters"] or key in SCHEMAS[exe], exe
                    continue
                assert n["parameters"].get(key) == value, f"{exe}: {key} is {n['parameters'].get(key)!r}, the demo's {value!r}"
            assert d["arguments"] == n["arguments"], exe
    assert nodes["bridge"]["parameters"]["use_sim_time"] is False  # the bridge makes the simulation time
    # every parameter a launch sets is one the node declares, with a value its schema accepts
    for exe, n in nodes.items():
        for key, value in n["parameters"].items():
            if exe in SCHEMAS and key != "use_sim_time":
                assert key in SCHEMAS[exe], f"{exe}: launch sets unknown parameter {key!r}"
                SCHEMAS[exe][key].check(key, value)
    without = {n["executable"] for n in evaluate(stack, {})}
    assert "record_bag" not in without and {"bridge", "perception", "policy"} <= without


def test_sim_launch_sets_only_bridge_parameters_with_valid_defaults(stub_launch):
    sim = pathlib.Path(get_package_share_directory("anymal_prior_sim")) / "launch" / FILES["anymal_prior_sim"]
    [bridge] = evaluate(sim, {})
    assert (bridge["package"], bridge["executable"]) == ("anymal_prior_sim", "bridge")
    from anymal_prior_sim.params import load_ros_params

    defaults = load_ros_params(ROOT / "src" / "anymal_prior_sim" / "config" / "bridge.yaml", "anymal_prior_sim_bridge")
    for key, value in bridge["parameters"].items():
        if key == "use_sim_time":
            continue
        assert BRIDGE_SCHEMA[key].check(key, value) == defaults[key], f"{key}: launch default differs from bridge.yaml"
    [lock] = evaluate(sim, {"mode": "lockstep", "difficulty": "1", "video_path": "1"})
    assert lock["parameters"]["mode"] == "lockstep" and lock["parameters"]["video_path"] == "1"  # a string stays one
    assert BRIDGE_SCHEMA["difficulty"].check("difficulty", lock["parameters"]["difficulty"]) == 1.0


def test_every_process_runs_on_the_stacks_dds_profile(stub_launch, tmp_path, monkeypatch):
    """As make demo (scripts/demo.py's stack_env): the shipped Fast DDS profile, its 8 MiB segment, for
    every process; one already named in FASTRTPS_DEFAULT_PROFILES_FILE is kept."""
    spec = importlib.util.spec_from_file_location("demo_script", ROOT / "scripts" / "demo.py")
    demo = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(demo)
    monkeypatch.delenv("FASTRTPS_DEFAULT_PROFILES_FILE", raising=False)
    profile = demo.stack_env(0)["FASTRTPS_DEFAULT_PROFILES_FILE"]
    assert pathlib.Path(profile).is_file()
    for pkg, name in FILES.items():
        path = pathlib.Path(get_package_share_directory(pkg)) / "launch" / name
        nodes = evaluate(path, {"record": "true"})
        assert nodes and all(n["env"].get("FASTRTPS_DEFAULT_PROFILES_FILE") == profile for n in nodes), (name, nodes)
        monkeypatch.setenv("FASTRTPS_DEFAULT_PROFILES_FILE", str(tmp_path / "mine.xml"))
        assert all(n["env"]["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(tmp_path / "mine.xml") for n in evaluate(path, {}))
        monkeypatch.delenv("FASTRTPS_DEFAULT_PROFILES_FILE")
