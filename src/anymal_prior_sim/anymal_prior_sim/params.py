"""Typed, range-checked configuration: one schema per node, defaults only in the YAML files.

Errors name the key, the expected type/range and the value received, for ROS parameter files and
plain training YAML alike.
"""

from __future__ import annotations

import pathlib
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import yaml


class ConfigError(ValueError):
    pass


@dataclass(frozen=True)
class Spec:
    """One parameter: its type, and optionally a closed numeric range or a set of choices."""

    type: type
    low: float | None = None
    high: float | None = None
    choices: Sequence[Any] | None = None
    doc: str = ""
    item: type | None = None     # element type when ``type`` is list (the range then applies to elements)
    min_len: int = 0

    def describe(self) -> str:
        s = self.type.__name__
        if self.item is not None:
            s = f"list of >= {self.min_len} {self.item.__name__}"
        if self.choices is not None:
            s += f" in {{{', '.join(map(str, self.choices))}}}"
        elif self.low is not None or self.high is not None:
            s += f" in [{self.low if self.low is not None else '-inf'}, {self.high if self.high is not None else 'inf'}]"
        return s

    def check(self, key: str, value: Any) -> Any:
        if self.item is not None:
            if not isinstance(value, (list, tuple)) or len(value) < self.min_len:
                raise ConfigError(f"parameter '{key}': expected {self.describe()}, got {value!r}")
            elem = Spec(self.item, self.low, self.high, self.choices)
            return [elem.check(f"{key}[{i}]", v) for i, v in enumerate(value)]
        t = self.type
        ok = isinstance(value, t) and not (t in (int, float) and isinstance(value, bool))
        if t is float and isinstance(value, int) and not isinstance(value, bool):
            value, ok = float(value), True
        if not ok:
            raise ConfigError(f"parameter '{key}': expected {self.describe()}, got {value!r} ({type(value).__name__})")
        if self.choices is not None and value not in self.choices:
            raise ConfigError(f"parameter '{key}': expected {self.describe()}, got {value!r}")
        if (self.low is not None and value < self.low) or (self.high is not None and value > self.high):
            raise ConfigError(f"parameter '{key}': expected {self.describe()}, got {value!r}")
        return value


def validate(values: Mapping[str, Any], schema: Mapping[str, Spec], where: str = "") -> dict[str, Any]:
    """Check every key against ``schema``; unknown and missing keys are errors too."""
    prefix = f"{where}: " if where else ""
    unknown = sorted(set(values) - set(schema))
    if unknown:
        raise ConfigError(f"{prefix}unknown parameter(s) {unknown}; known: {sorted(schema)}")
    missing = sorted(set(schema) - set(values))
    if missing:
        raise ConfigError(f"{prefix}missing parameter(s) {missing}")
    out = {}
    for k, spec in schema.items():
        try:
            out[k] = spec.check(k, values[k])
        except ConfigError as e:
            raise ConfigError(f"{prefix}{e}") from None
    return out


def read_yaml_mapping(path: str | pathlib.Path) -> dict[str, Any]:
    """A YAML file whose top level is a mapping, or ConfigError naming the file."""
    path = pathlib.Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as e:
        raise ConfigError(f"{path}: cannot read: {e}") from None
    if not isinstance(doc, dict):
        raise ConfigError(f"{path}: expected a mapping at the top level")
    return doc


def load_ros_params(path: str | pathlib.Path, node_name: str) -> dict[str, Any]:
    """The ``ros__parameters`` of ``node_name`` (or of ``/**``) in a ROS 2 parameter file."""
    doc = read_yaml_mapping(path)
    for key in (node_name, f"/{node_name}", "/**"):
        if key in doc:
            block = doc[key]
            if not isinstance(block, dict) or not isinstance(block.get("ros__parameters"), dict):
                raise ConfigError(f"{path}: '{key}' must contain a 'ros__parameters' mapping")
            return dict(block["ros__parameters"])
    raise ConfigError(f"{path}: no parameters for node '{node_name}' (keys: {sorted(doc)})")
