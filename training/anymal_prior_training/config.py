"""Plain-YAML training configs, checked against a schema (key, expected type/range on error)."""

from __future__ import annotations

import pathlib
from typing import Any, Mapping

import yaml

from anymal_prior_sim.params import ConfigError, Spec, validate

CONFIG_DIR = pathlib.Path(__file__).resolve().parents[1] / "configs"


def load(path: str | pathlib.Path, schema: Mapping[str, Spec], overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    path = pathlib.Path(path)
    try:
        values = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as e:
        raise ConfigError(f"{path}: cannot read ({e})") from None
    if not isinstance(values, dict):
        raise ConfigError(f"{path}: expected a mapping of keys")
    values.update(overrides or {})
    return validate(values, schema, where=str(path))
