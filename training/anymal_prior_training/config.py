"""Plain-YAML training configs, checked against a schema (key, expected type/range on error)."""

from __future__ import annotations

import pathlib
from typing import Any, Mapping

from anymal_prior_sim.params import Spec, read_yaml_mapping, validate

CONFIG_DIR = pathlib.Path(__file__).resolve().parents[1] / "configs"


def load(path: str | pathlib.Path, schema: Mapping[str, Spec], overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    values = read_yaml_mapping(path)
    values.update(overrides or {})
    return validate(values, schema, where=str(path))


def set_override(raw: dict, item: str, expected: str, sections: tuple[str, ...] = ("env", "ppo")) -> None:
    """Apply one ``--set SECTION.KEY=VALUE`` (a section of ``sections``) to a raw config, the value
    read as YAML; anything else is refused with ``expected`` (what the command accepts)."""
    import yaml

    from anymal_prior_sim.params import ConfigError

    key, sep, value = item.partition("=")
    section, _, name = key.partition(".")
    if not sep or section not in sections or not name:
        raise ConfigError(f"--set {item!r}: expected {expected}")
    raw[section][name] = yaml.safe_load(value)
